//! The sparse matrix on the free nodes and its solvers: the pattern, IC(0) and Jacobi
//! preconditioners, preconditioned CG and BiCGStab.

use super::*;

// ---------------------------------------------------------------------------------------------------------
// Sparse matrix on the free nodes.

/// Symmetric sparsity pattern (both triangles and the diagonal, columns sorted in each row).
pub(super) struct Pattern {
    pub(super) row_ptr: Vec<usize>,
    pub(super) col: Vec<u32>,
    pub(super) diag: Vec<usize>,
    /// Rows `0..a` and `a..b` share no entry (two halves), rows `b..` join them (see
    /// `split_in_two`); `None` for a network solved in one piece.
    pub(super) split: Option<(usize, usize)>,
}

impl Pattern {
    pub(super) fn rows(&self) -> usize {
        self.diag.len()
    }

    pub(super) fn find(&self, r: usize, c: u32) -> usize {
        let s = self.row_ptr[r];
        let row = &self.col[s..self.row_ptr[r + 1]];
        s + row.binary_search(&c).expect("entry in pattern")
    }

    /// Row `r` of `A x`, summed in a fixed order.
    #[inline]
    fn row_times(&self, val: &[f64], x: &[f64], r: usize) -> f64 {
        let mut s = 0.0;
        for k in self.row_ptr[r]..self.row_ptr[r + 1] {
            s += val[k] * x[self.col[k] as usize];
        }
        s
    }

    /// `y = A x` with `A` given by `val` on this pattern; each row summed in a fixed order.
    pub(super) fn spmv(&self, val: &[f64], x: &[f64], y: &mut [f64]) {
        if y.len() >= PARALLEL_ROWS {
            y.par_iter_mut().enumerate().with_min_len(4096).for_each(|(r, yr)| *yr = self.row_times(val, x, r));
        } else {
            for (r, yr) in y.iter_mut().enumerate() {
                *yr = self.row_times(val, x, r);
            }
        }
    }

    /// `y = A x` as [`Pattern::spmv`], and `x · y` as [`dot`] gives it (the same chunks, each summed
    /// in the same order), in one pass: each chunk's products are summed while it is in cache.
    pub(super) fn spmv_dot(&self, val: &[f64], x: &[f64], y: &mut [f64]) -> f64 {
        let chunk = |(c, y): (usize, &mut [f64])| -> f64 {
            let first = c * DOT_CHUNK;
            for (k, yr) in y.iter_mut().enumerate() {
                *yr = self.row_times(val, x, first + k);
            }
            x[first..first + y.len()].iter().zip(y.iter()).map(|(p, q)| p * q).sum::<f64>()
        };
        if y.len() >= PARALLEL_ROWS {
            let parts: Vec<f64> = y.par_chunks_mut(DOT_CHUNK).enumerate().map(chunk).collect();
            parts.iter().sum()
        } else {
            y.chunks_mut(DOT_CHUNK).enumerate().map(chunk).sum()
        }
    }
}

/// `x += α p`, `r −= α q`, and `‖r‖` as [`norm`] gives it, in one pass.
fn update_norm(alpha: f64, x: &mut [f64], r: &mut [f64], p: &[f64], q: &[f64]) -> f64 {
    let chunk = |(x, r, p, q): (&mut [f64], &mut [f64], &[f64], &[f64])| -> f64 {
        for k in 0..x.len() {
            x[k] += alpha * p[k];
            r[k] -= alpha * q[k];
        }
        r.iter().map(|v| v * v).sum::<f64>()
    };
    let rr: f64 = if x.len() >= PARALLEL_ROWS {
        let parts: Vec<f64> = (
            x.par_chunks_mut(DOT_CHUNK),
            r.par_chunks_mut(DOT_CHUNK),
            p.par_chunks(DOT_CHUNK),
            q.par_chunks(DOT_CHUNK),
        )
            .into_par_iter()
            .map(chunk)
            .collect();
        parts.iter().sum()
    } else {
        x.chunks_mut(DOT_CHUNK)
            .zip(r.chunks_mut(DOT_CHUNK))
            .zip(p.chunks(DOT_CHUNK).zip(q.chunks(DOT_CHUNK)))
            .map(|((x, r), (p, q))| chunk((x, r, p, q)))
            .sum()
    };
    rr.sqrt()
}

pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let chunk = |(x, y): (&[f64], &[f64])| x.iter().zip(y).map(|(p, q)| p * q).sum::<f64>();
    if a.len() >= PARALLEL_ROWS {
        let parts: Vec<f64> = a.par_chunks(DOT_CHUNK).zip(b.par_chunks(DOT_CHUNK)).map(chunk).collect();
        parts.iter().sum()
    } else {
        a.chunks(DOT_CHUNK).zip(b.chunks(DOT_CHUNK)).map(chunk).sum()
    }
}

pub(super) fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// The preconditioner actually built.
pub(super) enum Precond {
    Jacobi(Vec<f64>),
    /// Lower factor `L` (rows, sorted columns, diagonal last) with `L Lᵀ ≈ A`.
    Ic0 {
        row_ptr: Vec<usize>,
        col: Vec<u32>,
        val: Vec<f64>,
        /// The pattern's two halves (solved side by side) and separator.
        split: Option<(usize, usize)>,
    },
}

impl Precond {
    pub(super) fn build(kind: Preconditioner, pat: &Pattern, val: &[f64]) -> Precond {
        if kind == Preconditioner::Ic0 {
            for shift in [0.0, 1e-6, 1e-3, 1e-1] {
                if let Some(p) = ic0(pat, val, shift) {
                    return p;
                }
            }
        }
        Precond::Jacobi(pat.diag.iter().map(|&d| 1.0 / val[d]).collect())
    }

    pub(super) fn is_ic0(&self) -> bool {
        matches!(self, Precond::Ic0 { .. })
    }

    /// `z = M⁻¹ r`.
    pub(super) fn apply(&self, r: &[f64], z: &mut [f64]) {
        match self {
            Precond::Jacobi(inv) => {
                for ((zi, ri), di) in z.iter_mut().zip(r).zip(inv) {
                    *zi = ri * di;
                }
            }
            Precond::Ic0 { row_ptr, col, val, split } => {
                let n = z.len();
                // L y = r over rows `rows`; `z` holds rows and columns from `offset` on.
                let forward = |rows: std::ops::Range<usize>, z: &mut [f64], offset: usize| {
                    for i in rows {
                        let (s, e) = (row_ptr[i], row_ptr[i + 1]);
                        let mut acc = r[i];
                        for k in s..e - 1 {
                            acc -= val[k] * z[col[k] as usize - offset];
                        }
                        z[i - offset] = acc / val[e - 1];
                    }
                };
                // Lᵀ z = y, column by column from the last of `rows`.
                let backward = |rows: std::ops::Range<usize>, z: &mut [f64], offset: usize| {
                    for i in rows.rev() {
                        let (s, e) = (row_ptr[i], row_ptr[i + 1]);
                        let zi = z[i - offset] / val[e - 1];
                        z[i - offset] = zi;
                        for k in s..e - 1 {
                            z[col[k] as usize - offset] -= val[k] * zi;
                        }
                    }
                };
                match *split {
                    // The halves side by side, the separator after them (forward) and before
                    // them (backward): the same operations in the same order as one sweep.
                    Some((a, b)) => {
                        {
                            let (za, zb) = z[..b].split_at_mut(a);
                            rayon::join(|| forward(0..a, za, 0), || forward(a..b, zb, a));
                        }
                        forward(b..n, z, 0);
                        backward(b..n, z, 0);
                        let (za, zb) = z[..b].split_at_mut(a);
                        rayon::join(|| backward(0..a, za, 0), || backward(a..b, zb, a));
                    }
                    None => {
                        forward(0..n, z, 0);
                        backward(0..n, z, 0);
                    }
                }
            }
        }
    }
}

/// IC(0) of the symmetric matrix `val` (diagonal multiplied by `1 + shift`); `None` on a non-positive pivot.
pub(super) fn ic0(pat: &Pattern, val: &[f64], shift: f64) -> Option<Precond> {
    let n = pat.rows();
    let mut row_ptr = Vec::with_capacity(n + 1);
    row_ptr.push(0);
    // The lower triangle and the diagonal, sized once (grown by doubling, a large network's factor
    // touched about twice its memory for the first time and copied it).
    let entries: usize = (0..n).map(|r| pat.diag[r] + 1 - pat.row_ptr[r]).sum();
    let mut col = Vec::with_capacity(entries);
    let mut lv = Vec::with_capacity(entries);
    for r in 0..n {
        for k in pat.row_ptr[r]..=pat.diag[r] {
            col.push(pat.col[k]);
            lv.push(if k == pat.diag[r] { val[k] * (1.0 + shift) } else { val[k] });
        }
        row_ptr.push(col.len());
    }
    // The rows of `rows`, whose factor entries lie in `lv` from entry `offset` on; false on a
    // non-positive pivot.
    let factor = |rows: std::ops::Range<usize>, lv: &mut [f64], offset: usize| -> bool {
        for i in rows {
            let (si, ei) = (row_ptr[i], row_ptr[i + 1]);
            for a in si..ei - 1 {
                let k = col[a] as usize;
                let (sk, ek) = (row_ptr[k], row_ptr[k + 1]);
                // Σ_{m<k} L_im L_km over the common columns (both rows sorted).
                let (mut p, mut q, mut s) = (si, sk, 0.0);
                while p < a && q < ek - 1 {
                    match col[p].cmp(&col[q]) {
                        std::cmp::Ordering::Less => p += 1,
                        std::cmp::Ordering::Greater => q += 1,
                        std::cmp::Ordering::Equal => {
                            s += lv[p - offset] * lv[q - offset];
                            p += 1;
                            q += 1;
                        }
                    }
                }
                lv[a - offset] = (lv[a - offset] - s) / lv[ek - 1 - offset];
            }
            let s: f64 = lv[si - offset..ei - 1 - offset].iter().map(|x| x * x).sum();
            let d = lv[ei - 1 - offset] - s;
            if !(d > 0.0 && d.is_finite()) {
                return false;
            }
            lv[ei - 1 - offset] = d.sqrt();
        }
        true
    };
    let sound = match pat.split {
        // The two halves reference only their own rows: factored side by side (the same
        // operations on each row as in one sweep), then the separator.
        Some((a, b)) => {
            let (la, lb) = lv[..row_ptr[b]].split_at_mut(row_ptr[a]);
            let (ok_a, ok_b) = rayon::join(|| factor(0..a, la, 0), || factor(a..b, lb, row_ptr[a]));
            ok_a && ok_b && factor(b..n, &mut lv, 0)
        }
        None => factor(0..n, &mut lv, 0),
    };
    sound.then_some(Precond::Ic0 { row_ptr, col, val: lv, split: pat.split })
}

/// Preconditioned CG on the symmetric positive definite `val`; stops when the recursive residual
/// `‖r‖ ≤ target`. Returns (iterations, reached).
pub(super) fn pcg(
    pat: &Pattern,
    val: &[f64],
    pre: &Precond,
    b: &[f64],
    x: &mut [f64],
    target: f64,
    max_it: usize,
) -> (usize, bool) {
    let n = b.len();
    let mut r = residual(pat, val, x, b);
    if norm(&r) <= target {
        return (0, true);
    }
    let mut z = vec![0.0; n];
    pre.apply(&r, &mut z);
    let mut p = z.clone();
    let mut q = vec![0.0; n];
    let mut rz = dot(&r, &z);
    for it in 1..=max_it {
        // The product and its dot, the updates and the residual's norm: two passes, not four.
        let pq = pat.spmv_dot(val, &p, &mut q);
        if !(pq > 0.0) {
            return (it, false);
        }
        let alpha = rz / pq;
        if update_norm(alpha, x, &mut r, &p, &q) <= target {
            return (it, true);
        }
        pre.apply(&r, &mut z);
        let rz_new = dot(&r, &z);
        let beta = rz_new / rz;
        rz = rz_new;
        if n >= PARALLEL_ROWS {
            p.par_chunks_mut(DOT_CHUNK).zip(z.par_chunks(DOT_CHUNK)).for_each(|(p, z)| {
                for k in 0..p.len() {
                    p[k] = z[k] + beta * p[k];
                }
            });
        } else {
            for k in 0..n {
                p[k] = z[k] + beta * p[k];
            }
        }
    }
    (max_it, false)
}

/// Right-hand-side residual `b − A x` and its norm.
pub(super) fn true_residual(pat: &Pattern, val: &[f64], b: &[f64], x: &[f64]) -> f64 {
    let mut r = vec![0.0; b.len()];
    pat.spmv(val, x, &mut r);
    r.iter().zip(b).map(|(ax, bi)| (bi - ax) * (bi - ax)).sum::<f64>().sqrt()
}

/// PCG with restarts until the true residual meets `tol ‖b‖`. Returns (iterations, relative residual).
pub(super) fn solve_spd(
    pat: &Pattern,
    val: &[f64],
    pre: &Precond,
    b: &[f64],
    x: &mut [f64],
    tol: f64,
    max_it: usize,
) -> Result<(usize, f64), (usize, f64)> {
    let bn = norm(b);
    if bn == 0.0 {
        x.iter_mut().for_each(|v| *v = 0.0);
        return Ok((0, 0.0));
    }
    let mut total = 0;
    let mut best = f64::INFINITY;
    for _restart in 0..4 {
        let (it, _) = pcg(pat, val, pre, b, x, tol * bn, max_it - total.min(max_it));
        total += it;
        let rel = true_residual(pat, val, b, x) / bn;
        if rel <= tol {
            return Ok((total, rel));
        }
        if total >= max_it || rel > 0.5 * best {
            return Err((total, rel));
        }
        best = rel;
    }
    Err((total, true_residual(pat, val, b, x) / bn))
}

/// The residual b − A x.
fn residual(pat: &Pattern, val: &[f64], x: &[f64], b: &[f64]) -> Vec<f64> {
    let mut r = vec![0.0; b.len()];
    pat.spmv(val, x, &mut r);
    for (ri, bi) in r.iter_mut().zip(b) {
        *ri = bi - *ri;
    }
    r
}

/// Preconditioned BiCGStab for the (non-symmetric) Newton system; stops at `‖r‖ ≤ target`.
pub(super) fn bicgstab(
    pat: &Pattern,
    val: &[f64],
    pre: &Precond,
    b: &[f64],
    x: &mut [f64],
    target: f64,
    max_it: usize,
) -> (usize, bool) {
    let n = b.len();
    let mut r = residual(pat, val, x, b);
    if norm(&r) <= target {
        return (0, true);
    }
    let rhat = r.clone();
    let (mut rho, mut alpha, mut omega) = (1.0, 1.0, 1.0);
    let mut v = vec![0.0; n];
    let mut p = vec![0.0; n];
    let mut y = vec![0.0; n];
    let mut s = vec![0.0; n];
    let mut z = vec![0.0; n];
    let mut t = vec![0.0; n];
    for it in 1..=max_it {
        let rho_new = dot(&rhat, &r);
        if rho_new == 0.0 || !rho_new.is_finite() {
            return (it, false);
        }
        let beta = (rho_new / rho) * (alpha / omega);
        for k in 0..n {
            p[k] = r[k] + beta * (p[k] - omega * v[k]);
        }
        pre.apply(&p, &mut y);
        pat.spmv(val, &y, &mut v);
        let rv = dot(&rhat, &v);
        if rv == 0.0 || !rv.is_finite() {
            return (it, false);
        }
        alpha = rho_new / rv;
        for k in 0..n {
            x[k] += alpha * y[k];
            s[k] = r[k] - alpha * v[k];
        }
        if norm(&s) <= target {
            return (it, true);
        }
        pre.apply(&s, &mut z);
        pat.spmv(val, &z, &mut t);
        let tt = dot(&t, &t);
        if tt == 0.0 {
            return (it, false);
        }
        omega = dot(&t, &s) / tt;
        if omega == 0.0 || !omega.is_finite() {
            return (it, false);
        }
        for k in 0..n {
            x[k] += omega * z[k];
            r[k] = s[k] - omega * t[k];
        }
        if norm(&r) <= target {
            return (it, true);
        }
        rho = rho_new;
    }
    (max_it, false)
}

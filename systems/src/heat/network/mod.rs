//! The conductance network of a frozen bed and its steady state (PHYSICS.md §3–§4).
//!
//! Nodes are particles with temperatures `T_i` [K]. Three kinds of terms act on a node:
//!
//! - **linear links** `(i, j, G_ij)`, `G_ij ≥ 0` [W/K]: heat into `i` is `G_ij (T_j − T_i)`;
//! - **radiation links** `(i, j, w_ij)`, `w_ij ≥ 0` [W/K⁴]: heat into `i` is `w_ij (T_j⁴ − T_i⁴)`;
//! - **sources** `q_i` [W] (positive heats the node).
//!
//! Some nodes are **Dirichlet** nodes (`fixed[i] = Some(T)`): their temperature is imposed and their heat
//! balance is not an equation. Links may repeat a pair (they add), come in any order and in any number of
//! named [`LinkSet`]s (so a caller can keep contact, gas-gap, … paths apart and read the share of each);
//! a link from a node to itself is invalid.
//!
//! The steady state of the free nodes solves `Σ_j G_ij (T_j − T_i) + Σ_j w_ij (T_j⁴ − T_i⁴) + q_i = 0`.
//! Without radiation this is `A T = b` with `A` symmetric positive definite (a weighted graph Laplacian
//! plus the conductances to Dirichlet nodes on the diagonal, the Dirichlet values moved into `b`), solved
//! by preconditioned conjugate gradients ([`Preconditioner::Ic0`] or [`Preconditioner::Jacobi`]). With
//! radiation it is solved by Newton's method ([`solve_steady`] documents the details).
//!
//! Measured (`cargo test --release -p thermobed-systems --test heat_network -- --ignored --nocapture
//! bench_solver`, 6,700-node random geometric graph, 7.7 links per node, contact links ~1e3–1e4× gas
//! links): IC(0) converges to 1e-10 in 121 iterations against Jacobi's 816, 3× faster; see
//! [`Preconditioner`] for the table. IC(0) is the default.
//!
//! Every result is independent of the number of rayon threads: the matrix–vector product sums each row
//! in a fixed order and dot products are summed over fixed chunks in a fixed order.

// `!(x > 0.0)` is deliberate: it also rejects NaN. Index loops mirror the CSR formulas.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

use rayon::prelude::*;
use std::fmt;

mod sparse;
use sparse::*;

const NONE: u32 = u32::MAX;
/// Rows below which every kernel runs sequentially (a rayon wake-up costs more than the work).
const PARALLEL_ROWS: usize = 1 << 16;
/// Fixed chunk length of the deterministic dot product.
const DOT_CHUNK: usize = 8192;

/// A named set of links `(i[k], j[k], g[k])`.
///
/// For a linear set `g` is a conductance [W/K]; for the radiation set it is the exchange coefficient
/// `w` [W/K⁴] of `Q_{j→i} = w (T_j⁴ − T_i⁴)`. Indices are node numbers `0..n`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LinkSet {
    /// Name of the path (e.g. `"contact"`, `"gas"`), carried into [`HeatBalance::sets`].
    pub name: String,
    /// First node of each link.
    pub i: Vec<u32>,
    /// Second node of each link.
    pub j: Vec<u32>,
    /// Coefficient of each link: [W/K] for a linear set, [W/K⁴] for the radiation set.
    pub g: Vec<f64>,
}

impl LinkSet {
    /// An empty set with a name.
    pub fn new(name: impl Into<String>) -> Self {
        LinkSet { name: name.into(), ..Default::default() }
    }

    /// Appends the link `(i, j, g)` (`g` in [W/K] or [W/K⁴]).
    pub fn push(&mut self, i: usize, j: usize, g: f64) {
        self.i.push(i as u32);
        self.j.push(j as u32);
        self.g.push(g);
    }

    /// Room for `additional` more links without regrowing.
    pub fn reserve(&mut self, additional: usize) {
        self.i.reserve(additional);
        self.j.reserve(additional);
        self.g.reserve(additional);
    }

    /// Number of links.
    pub fn len(&self) -> usize {
        self.g.len()
    }

    /// True if the set has no link.
    pub fn is_empty(&self) -> bool {
        self.g.is_empty()
    }
}

/// A steady-state problem on `n` nodes.
#[derive(Clone, Copy, Debug)]
pub struct SteadyProblem<'a> {
    /// Number of nodes.
    pub n: usize,
    /// Linear link sets, conductances in [W/K].
    pub linear: &'a [LinkSet],
    /// Radiation links, `w` in [W/K⁴]; heat into `i` is `w (T_j⁴ − T_i⁴)`.
    pub radiation: Option<&'a LinkSet>,
    /// Imposed temperature [K] of each Dirichlet node, `None` for a free node; length `n`.
    pub fixed: &'a [Option<f64>],
    /// Heat source of each node [W] (ignored at Dirichlet nodes); length `n`.
    pub source: Option<&'a [f64]>,
}

/// Preconditioner of the conjugate-gradient solves.
///
/// Measured with `bench_solver` in `tests/heat_network.rs` (release build, minimum of 10 runs, on a shared
/// 2-core machine at load ≈ 4.7, so absolute times are ~2× pessimistic): 6,700 points uniform in a
/// 40×40×60 box (laterally periodic), pairs closer than 3.0 linked (7.7 links per node; also each point
/// to its nearest neighbour), "contact" links (centres closer than 2.5) `c × U(0.5, 1.5)` and "gas" links
/// `1/(gap + 0.05)` ∈ [1.8, 20] W/K, the layers within 5 (two diameters) of the bottom and the top fixed
/// (~1,070 nodes), solution of the linear problem from `T = 0`:
///
/// | contrast `c` | tolerance | Jacobi: iterations, time | IC(0): iterations, time |
/// |---|---|---|---|
/// | 1e4 | 1e-10 | 816, 170 ms  | 121, 51 ms  |
/// | 1e4 | 1e-12 | 858, 161 ms  | 134, 53 ms  |
/// | 1e6 | 1e-10 | 1607, 376 ms | 188, 108 ms |
/// | 1e6 | 1e-12 | 1796, 420 ms | 213, 137 ms |
///
/// (setup — validation, connectivity, assembly and preconditioner — 4 ms with Jacobi, 6 ms with IC(0)).
/// IC(0) needs 6.5–8.5× fewer iterations and is 3–3.5× faster, so it is the default. With radiation on
/// every link (Newton) IC(0) took 2 Newton steps and 185 BiCGStab iterations at c = 1e4, 1 step and 342 at
/// c = 1e6, while Jacobi-preconditioned BiCGStab stagnated at c = 1e6 (thousands of iterations, Picard
/// fallback). On an M-matrix such as these networks IC(0) cannot break down in exact arithmetic; if a
/// pivot is not positive in floating point the factorisation is retried with a diagonal shift and then
/// replaced by Jacobi (reported in [`SteadySolution::method`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Preconditioner {
    /// Diagonal scaling.
    Jacobi,
    /// Incomplete Cholesky with zero fill (the pattern of the matrix), in the given node order; a
    /// network of 65,536 free nodes or more is first renumbered as two halves and the nodes joining
    /// them, whose triangular solves run side by side.
    #[default]
    Ic0,
}

/// Options of [`solve_steady`].
#[derive(Clone, Debug)]
pub struct SolverOptions {
    /// Preconditioner of every linear solve.
    pub preconditioner: Preconditioner,
    /// Relative tolerance: the linear solve stops at `‖b − A T‖₂ ≤ tolerance ‖b‖₂`; with radiation the
    /// Newton iteration stops at `‖r‖₂ ≤ tolerance ‖d‖₂`, `r` the heat imbalance [W] of the free nodes and
    /// `d_i = |q_i| + Σ_{j fixed} (G_ij T_j + w_ij T_j⁴)` the heat scale set by the boundary.
    pub tolerance: f64,
    /// Maximum number of Krylov iterations of one linear solve.
    pub max_iterations: usize,
    /// Maximum number of Newton (or fallback Picard) steps with radiation.
    pub max_outer_iterations: usize,
    /// Initial temperatures [K] of all `n` nodes (values at Dirichlet nodes are ignored).
    pub initial: Option<Vec<f64>>,
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            preconditioner: Preconditioner::Ic0,
            tolerance: 1e-12,
            max_iterations: 100_000,
            max_outer_iterations: 50,
            initial: None,
        }
    }
}

/// The steady state returned by [`solve_steady`].
#[derive(Clone, Debug)]
pub struct SteadySolution {
    /// Temperature [K] of every node (Dirichlet nodes hold their imposed value).
    pub temperature: Vec<f64>,
    /// Krylov iterations, summed over every linear solve.
    pub iterations: usize,
    /// Newton/Picard steps (0 without radiation).
    pub outer_iterations: usize,
    /// Steps that fell back from Newton to a Picard (secant) step.
    pub fallback_steps: usize,
    /// Final relative residual as defined at [`SolverOptions::tolerance`] (recomputed from the solution).
    pub residual: f64,
    /// `"pcg-ic0"`, `"pcg-jacobi"`, `"newton-bicgstab-ic0"`, `"newton-bicgstab-jacobi"`, or `"direct"`
    /// when there is no free node.
    pub method: &'static str,
}

/// Why [`solve_steady`] (or a helper) failed.
#[derive(Clone, Debug, PartialEq)]
pub enum SolveError {
    /// A link with an index out of range, a self link, or a negative or non-finite coefficient.
    InvalidLink {
        /// Name of the link set.
        set: String,
        /// Position of the link in the set.
        index: usize,
        /// Its first node.
        i: u32,
        /// Its second node.
        j: u32,
        /// What is wrong.
        reason: &'static str,
    },
    /// Inconsistent input (lengths, non-finite or non-positive temperatures, capacities).
    InvalidInput(String),
    /// Free nodes not connected (through links with a positive coefficient) to any Dirichlet node: the
    /// system is singular.
    Singular {
        /// Number of such free nodes.
        nodes: usize,
        /// Number of connected components they form.
        components: usize,
        /// The smallest node number among them.
        first: usize,
    },
    /// The iteration stopped before reaching the tolerance.
    NotConverged {
        /// Krylov iterations spent.
        iterations: usize,
        /// Newton/Picard steps spent (0 for a linear problem).
        outer_iterations: usize,
        /// Relative residual reached.
        residual: f64,
        /// Tolerance asked for.
        tolerance: f64,
    },
}

impl fmt::Display for SolveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SolveError::InvalidLink { set, index, i, j, reason } => {
                write!(f, "invalid link {index} ({i}, {j}) in set \"{set}\": {reason}")
            }
            SolveError::InvalidInput(s) => write!(f, "invalid input: {s}"),
            SolveError::Singular { nodes, components, first } => write!(
                f,
                "singular network: {nodes} free node(s) in {components} component(s) without a fixed-temperature \
                 node (first: node {first})"
            ),
            SolveError::NotConverged { iterations, outer_iterations, residual, tolerance } => write!(
                f,
                "not converged: relative residual {residual:.3e} > tolerance {tolerance:.1e} after {iterations} \
                 Krylov and {outer_iterations} outer iterations"
            ),
        }
    }
}

impl std::error::Error for SolveError {}

// ---------------------------------------------------------------------------------------------------------
// The network: validation, connectivity, pattern and assembly.

struct Network<'a> {
    p: &'a SteadyProblem<'a>,
    /// Free index → node.
    free: Vec<u32>,
    /// Node → free index, or `NONE` for a Dirichlet node.
    index: Vec<u32>,
    pat: Pattern,
    /// Per linear set, per link: positions of (a, b) and (b, a) in the pattern, or `NONE`.
    lin_pos: Vec<Vec<(u32, u32)>>,
    rad_pos: Vec<(u32, u32)>,
}

/// Renumber the free nodes of a large network as two halves that no link joins, then the nodes
/// that join them: the free nodes in their order are cut in the middle; those of the first half
/// with a link into the second are moved to the end (the separator). The IC(0) triangular solves
/// then run the halves side by side (the factor of a half has no entry in the other), the
/// separator before or after them; the numbering, and so every result, does not depend on the
/// number of threads. Returns where the second half and the separator start.
fn split_in_two(p: &SteadyProblem, index: &mut [u32], free: &mut Vec<u32>) -> (usize, usize) {
    let nf = free.len();
    let half = (nf / 2) as u32;
    let mut separator = vec![false; nf];
    for set in p.linear.iter().chain(p.radiation) {
        for k in 0..set.len() {
            let (a, b) = (index[set.i[k] as usize], index[set.j[k] as usize]);
            if a != NONE && b != NONE && (a < half) != (b < half) {
                separator[a.min(b) as usize] = true;
            }
        }
    }
    let first: Vec<u32> = (0..half).filter(|&f| !separator[f as usize]).collect();
    let order: Vec<u32> =
        first.iter().copied().chain(half..nf as u32).chain((0..half).filter(|&f| separator[f as usize])).collect();
    let renumbered: Vec<u32> = order.iter().map(|&f| free[f as usize]).collect();
    for (f, &node) in renumbered.iter().enumerate() {
        index[node as usize] = f as u32;
    }
    *free = renumbered;
    (first.len(), first.len() + (nf - half as usize))
}

fn validate_set(set: &LinkSet, n: usize) -> Result<(), SolveError> {
    if set.i.len() != set.g.len() || set.j.len() != set.g.len() {
        return Err(SolveError::InvalidInput(format!(
            "link set \"{}\": i, j, g have lengths {}, {}, {}",
            set.name,
            set.i.len(),
            set.j.len(),
            set.g.len()
        )));
    }
    for k in 0..set.len() {
        let (i, j, g) = (set.i[k], set.j[k], set.g[k]);
        let reason = if i as usize >= n || j as usize >= n {
            Some("node index out of range")
        } else if i == j {
            Some("link from a node to itself")
        } else if !g.is_finite() || g < 0.0 {
            Some("coefficient negative or not finite")
        } else {
            None
        };
        if let Some(reason) = reason {
            return Err(SolveError::InvalidLink { set: set.name.clone(), index: k, i, j, reason });
        }
    }
    Ok(())
}

fn validate(p: &SteadyProblem) -> Result<(), SolveError> {
    if p.fixed.len() != p.n {
        return Err(SolveError::InvalidInput(format!("fixed has length {}, n = {}", p.fixed.len(), p.n)));
    }
    if let Some(q) = p.source {
        if q.len() != p.n {
            return Err(SolveError::InvalidInput(format!("source has length {}, n = {}", q.len(), p.n)));
        }
        if let Some(k) = q.iter().position(|v| !v.is_finite()) {
            return Err(SolveError::InvalidInput(format!("source of node {k} is not finite")));
        }
    }
    for set in p.linear.iter().chain(p.radiation) {
        validate_set(set, p.n)?;
    }
    for (k, f) in p.fixed.iter().enumerate() {
        if let Some(t) = f {
            if !t.is_finite() || (p.radiation.is_some() && *t <= 0.0) {
                return Err(SolveError::InvalidInput(format!(
                    "fixed temperature {t} of node {k} (must be finite, and > 0 K with radiation)"
                )));
            }
        }
    }
    Ok(())
}

fn find_root(parent: &mut [u32], mut a: u32) -> u32 {
    while parent[a as usize] != a {
        let g = parent[parent[a as usize] as usize];
        parent[a as usize] = g;
        a = g;
    }
    a
}

/// Every free node must reach a Dirichlet node through links with a positive coefficient.
fn check_connected(p: &SteadyProblem) -> Result<(), SolveError> {
    let mut parent: Vec<u32> = (0..p.n as u32).collect();
    for set in p.linear.iter().chain(p.radiation) {
        for k in 0..set.len() {
            if set.g[k] > 0.0 {
                let (a, b) = (find_root(&mut parent, set.i[k]), find_root(&mut parent, set.j[k]));
                if a != b {
                    parent[a.max(b) as usize] = a.min(b);
                }
            }
        }
    }
    let mut anchored = vec![false; p.n];
    for k in 0..p.n {
        if p.fixed[k].is_some() {
            let r = find_root(&mut parent, k as u32);
            anchored[r as usize] = true;
        }
    }
    let (mut nodes, mut first) = (0, usize::MAX);
    let mut roots = Vec::new();
    for k in 0..p.n {
        let r = find_root(&mut parent, k as u32) as usize;
        if !anchored[r] {
            nodes += 1;
            first = first.min(k);
            roots.push(r);
        }
    }
    if nodes > 0 {
        roots.sort_unstable();
        roots.dedup();
        return Err(SolveError::Singular { nodes, components: roots.len(), first });
    }
    Ok(())
}

impl<'a> Network<'a> {
    fn new(p: &'a SteadyProblem<'a>) -> Result<Self, SolveError> {
        validate(p)?;
        check_connected(p)?;
        let mut index = vec![NONE; p.n];
        let mut free = Vec::new();
        for k in 0..p.n {
            if p.fixed[k].is_none() {
                index[k] = free.len() as u32;
                free.push(k as u32);
            }
        }
        let nf = free.len();
        let split = if nf >= PARALLEL_ROWS { Some(split_in_two(p, &mut index, &mut free)) } else { None };
        // The pattern row by row: the diagonal and both ends of every link between free nodes
        // (counted, placed, then each row sorted and its repeats dropped, in parallel stretches of
        // rows), the same rows a sort of all the entries would give.
        let both_free = |set: &'a LinkSet| {
            let index = &index;
            (0..set.len()).filter_map(move |k| {
                let (a, b) = (index[set.i[k] as usize], index[set.j[k] as usize]);
                (a != NONE && b != NONE).then_some((a, b))
            })
        };
        let mut ptr = vec![0usize; nf + 1];
        for r in 0..nf {
            ptr[r + 1] = 1;
        }
        for set in p.linear.iter().chain(p.radiation) {
            for (a, b) in both_free(set) {
                ptr[a as usize + 1] += 1;
                ptr[b as usize + 1] += 1;
            }
        }
        for r in 0..nf {
            ptr[r + 1] += ptr[r];
        }
        let mut raw = vec![0u32; ptr[nf]];
        let mut fill: Vec<usize> = ptr[..nf].to_vec();
        for r in 0..nf {
            raw[fill[r]] = r as u32;
            fill[r] += 1;
        }
        for set in p.linear.iter().chain(p.radiation) {
            for (a, b) in both_free(set) {
                raw[fill[a as usize]] = b;
                fill[a as usize] += 1;
                raw[fill[b as usize]] = a;
                fill[b as usize] += 1;
            }
        }
        drop(fill);
        // Stretches of rows, each a slice of `raw`; a row's distinct columns, sorted, at its front.
        const ROWS: usize = 4096;
        let mut stretches: Vec<(usize, &mut [u32])> = Vec::with_capacity(nf.div_ceil(ROWS));
        let mut rest: &mut [u32] = &mut raw;
        for r0 in (0..nf).step_by(ROWS) {
            let r1 = (r0 + ROWS).min(nf);
            let (head, tail) = std::mem::take(&mut rest).split_at_mut(ptr[r1] - ptr[r0]);
            stretches.push((r0, head));
            rest = tail;
        }
        let mut unique = vec![0u32; nf];
        stretches.par_iter_mut().zip(unique.par_chunks_mut(ROWS)).for_each(|((r0, cols), unique)| {
            let base = ptr[*r0];
            for (o, u) in unique.iter_mut().enumerate() {
                let row = &mut cols[ptr[*r0 + o] - base..ptr[*r0 + o + 1] - base];
                row.sort_unstable();
                let mut m = 0;
                for k in 0..row.len() {
                    if k == 0 || row[k] != row[m - 1] {
                        row[m] = row[k];
                        m += 1;
                    }
                }
                *u = m as u32;
            }
        });
        drop(stretches);
        let mut row_ptr = vec![0usize; nf + 1];
        for r in 0..nf {
            row_ptr[r + 1] = row_ptr[r] + unique[r] as usize;
        }
        let mut col = Vec::with_capacity(row_ptr[nf]);
        for r in 0..nf {
            col.extend_from_slice(&raw[ptr[r]..ptr[r] + unique[r] as usize]);
        }
        drop(raw);
        let mut pat = Pattern { row_ptr, col, diag: vec![0; nf], split };
        for r in 0..nf {
            pat.diag[r] = pat.find(r, r as u32);
        }
        let positions = |set: &LinkSet| -> Vec<(u32, u32)> {
            (0..set.len())
                .into_par_iter()
                .with_min_len(4096)
                .map(|k| {
                    let (a, b) = (index[set.i[k] as usize], index[set.j[k] as usize]);
                    if a != NONE && b != NONE {
                        (pat.find(a as usize, b) as u32, pat.find(b as usize, a) as u32)
                    } else {
                        (NONE, NONE)
                    }
                })
                .collect()
        };
        let lin_pos = p.linear.iter().map(positions).collect();
        let rad_pos = p.radiation.map(positions).unwrap_or_default();
        Ok(Network { p, free, index, pat, lin_pos, rad_pos })
    }

    /// Adds a symmetric conductance-like term `h` [W/K] between `a` and `b` (node numbers) to `val` and,
    /// for a Dirichlet end, `h T_fixed` to the right-hand side.
    #[inline]
    fn add_sym(&self, val: &mut [f64], rhs: &mut [f64], pos: (u32, u32), a: usize, b: usize, h: f64) {
        let (ha, hb) = (h, h);
        let (fa, fb) = (self.index[a], self.index[b]);
        match (fa != NONE, fb != NONE) {
            (true, true) => {
                val[self.pat.diag[fa as usize]] += ha;
                val[self.pat.diag[fb as usize]] += hb;
                val[pos.0 as usize] -= ha;
                val[pos.1 as usize] -= hb;
            }
            (true, false) => {
                val[self.pat.diag[fa as usize]] += ha;
                rhs[fa as usize] += ha * self.p.fixed[b].unwrap();
            }
            (false, true) => {
                val[self.pat.diag[fb as usize]] += hb;
                rhs[fb as usize] += hb * self.p.fixed[a].unwrap();
            }
            (false, false) => {}
        }
    }

    /// Matrix and right-hand side of the linear links and the sources.
    fn assemble_linear(&self) -> (Vec<f64>, Vec<f64>) {
        let mut val = vec![0.0; self.pat.col.len()];
        let mut rhs: Vec<f64> = match self.p.source {
            Some(q) => self.free.iter().map(|&k| q[k as usize]).collect(),
            None => vec![0.0; self.free.len()],
        };
        for (set, pos) in self.p.linear.iter().zip(&self.lin_pos) {
            for k in 0..set.len() {
                let g = set.g[k];
                self.add_sym(&mut val, &mut rhs, pos[k], set.i[k] as usize, set.j[k] as usize, g);
            }
        }
        (val, rhs)
    }

    /// Adds the radiation links linearised with the symmetric conductance `h(T_a, T_b)` [W/K].
    fn add_radiation_sym(&self, val: &mut [f64], rhs: &mut [f64], t: &[f64], h: impl Fn(f64, f64, f64) -> f64) {
        if let Some(set) = self.p.radiation {
            for k in 0..set.len() {
                let (a, b) = (set.i[k] as usize, set.j[k] as usize);
                let hk = h(set.g[k], t[a], t[b]);
                self.add_sym(val, rhs, self.rad_pos[k], a, b, hk);
            }
        }
    }

    /// Exact Newton Jacobian of the radiation terms added to `jac`, and its symmetrised version added to
    /// `sym` (off-diagonal `2 w (T_a³ + T_b³)`, exact for links to Dirichlet nodes).
    fn add_radiation_jacobian(&self, jac: &mut [f64], sym: &mut [f64], t: &[f64]) {
        let Some(set) = self.p.radiation else { return };
        for k in 0..set.len() {
            let (a, b, w) = (set.i[k] as usize, set.j[k] as usize, set.g[k]);
            let (fa, fb) = (self.index[a], self.index[b]);
            let (da, db) = (4.0 * w * t[a].powi(3), 4.0 * w * t[b].powi(3));
            if fa != NONE {
                jac[self.pat.diag[fa as usize]] += da;
            }
            if fb != NONE {
                jac[self.pat.diag[fb as usize]] += db;
            }
            if fa != NONE && fb != NONE {
                let pos = self.rad_pos[k];
                // Row a: ∂F_a/∂T_b = −4 w T_b³; row b: ∂F_b/∂T_a = −4 w T_a³.
                jac[pos.0 as usize] -= db;
                jac[pos.1 as usize] -= da;
                let h = 0.5 * (da + db);
                sym[self.pat.diag[fa as usize]] += h;
                sym[self.pat.diag[fb as usize]] += h;
                sym[pos.0 as usize] -= h;
                sym[pos.1 as usize] -= h;
            } else if fa != NONE {
                sym[self.pat.diag[fa as usize]] += da;
            } else if fb != NONE {
                sym[self.pat.diag[fb as usize]] += db;
            }
        }
    }

    /// Heat imbalance `F_f = −(net heat into free node f)` [W] of every free node at `t`.
    fn imbalance(&self, t: &[f64], out: &mut [f64]) {
        let net = net_heat(self.p, t);
        for (o, &k) in out.iter_mut().zip(&self.free) {
            *o = -net[k as usize];
        }
    }

    /// `d_f = |q_f| + Σ_{j fixed} (G T_j + w T_j⁴)`, the heat scale of the residual.
    fn boundary_scale(&self) -> Vec<f64> {
        let mut d: Vec<f64> = match self.p.source {
            Some(q) => self.free.iter().map(|&k| q[k as usize].abs()).collect(),
            None => vec![0.0; self.free.len()],
        };
        let mut add = |set: &LinkSet, rad: bool| {
            for k in 0..set.len() {
                let (a, b) = (set.i[k] as usize, set.j[k] as usize);
                for (x, y) in [(a, b), (b, a)] {
                    if self.index[x] != NONE {
                        if let Some(ty) = self.p.fixed[y] {
                            d[self.index[x] as usize] += set.g[k] * if rad { ty.powi(4) } else { ty };
                        }
                    }
                }
            }
        };
        for set in self.p.linear {
            add(set, false);
        }
        if let Some(set) = self.p.radiation {
            add(set, true);
        }
        d
    }

    fn full(&self, tf: &[f64]) -> Vec<f64> {
        let mut t: Vec<f64> = self.p.fixed.iter().map(|f| f.unwrap_or(0.0)).collect();
        for (f, &k) in self.free.iter().enumerate() {
            t[k as usize] = tf[f];
        }
        t
    }

    fn initial_free(&self, o: &SolverOptions) -> Result<Option<Vec<f64>>, SolveError> {
        match &o.initial {
            None => Ok(None),
            Some(v) if v.len() != self.p.n => {
                Err(SolveError::InvalidInput(format!("initial has length {}, n = {}", v.len(), self.p.n)))
            }
            Some(v) => Ok(Some(self.free.iter().map(|&k| v[k as usize]).collect())),
        }
    }
}

/// Net heat [W] into every node at temperatures `t`: links plus the node's source (sources counted at
/// Dirichlet nodes too). At a steady state this is ≈ 0 at every free node.
fn net_heat(p: &SteadyProblem, t: &[f64]) -> Vec<f64> {
    let mut net: Vec<f64> = match p.source {
        Some(q) => q.to_vec(),
        None => vec![0.0; p.n],
    };
    for set in p.linear {
        for k in 0..set.len() {
            let (a, b) = (set.i[k] as usize, set.j[k] as usize);
            let q = set.g[k] * (t[a] - t[b]);
            net[a] -= q;
            net[b] += q;
        }
    }
    if let Some(set) = p.radiation {
        for k in 0..set.len() {
            let (a, b) = (set.i[k] as usize, set.j[k] as usize);
            let q = set.g[k] * (t[a].powi(4) - t[b].powi(4));
            net[a] -= q;
            net[b] += q;
        }
    }
    net
}

fn method_name(radiation: bool, ic0: bool) -> &'static str {
    match (radiation, ic0) {
        (false, true) => "pcg-ic0",
        (false, false) => "pcg-jacobi",
        (true, true) => "newton-bicgstab-ic0",
        (true, false) => "newton-bicgstab-jacobi",
    }
}

/// Solves the steady state of the network.
///
/// Without radiation: one preconditioned-CG solve of `A T = b` (restarted from its own result if the
/// recomputed residual misses the tolerance, which happens only near the rounding floor).
///
/// With radiation: Newton's method on the free-node heat balance. The exact Jacobian (`4 w T³` per end of
/// every radiation link) is not symmetric, so each Newton step is solved by BiCGStab, preconditioned by
/// IC(0) (or Jacobi) of the symmetrised Jacobian (off-diagonal `2 w (T_i³ + T_j³)`, an M-matrix), to a
/// relative tolerance `min(0.01, current residual)` (inexact Newton, quadratic at the end). A step that
/// would make a temperature ≤ 0 K or does not lower the residual is halved up to 8 times; if that fails,
/// or BiCGStab breaks down, the step is a Picard step instead: the radiation links are replaced by their
/// secant conductance `w (T_i + T_j)(T_i² + T_j²)` (exact at the fixed point) and the SPD system is solved
/// by PCG; that step is counted in [`SteadySolution::fallback_steps`]. The first iterate (unless
/// [`SolverOptions::initial`] is given) is the linear solve with the radiation links as conductances
/// `4 w T̄³`, `T̄` the mean imposed temperature. Temperatures that are not > 0 K end the solve with
/// [`SolveError::NotConverged`].
pub fn solve_steady(p: &SteadyProblem, o: &SolverOptions) -> Result<SteadySolution, SolveError> {
    if !(o.tolerance > 0.0) {
        return Err(SolveError::InvalidInput(format!("tolerance {} must be > 0", o.tolerance)));
    }
    let net = Network::new(p)?;
    let nf = net.free.len();
    if nf == 0 {
        let temperature = p.fixed.iter().map(|f| f.unwrap()).collect();
        return Ok(SteadySolution {
            temperature,
            iterations: 0,
            outer_iterations: 0,
            fallback_steps: 0,
            residual: 0.0,
            method: "direct",
        });
    }
    let (val_lin, rhs_lin) = net.assemble_linear();
    let has_rad = p.radiation.is_some_and(|s| !s.is_empty());
    if !has_rad {
        let pre = Precond::build(o.preconditioner, &net.pat, &val_lin);
        let mut x = net.initial_free(o)?.unwrap_or_else(|| vec![0.0; nf]);
        return match solve_spd(&net.pat, &val_lin, &pre, &rhs_lin, &mut x, o.tolerance, o.max_iterations) {
            Ok((iterations, residual)) => Ok(SteadySolution {
                temperature: net.full(&x),
                iterations,
                outer_iterations: 0,
                fallback_steps: 0,
                residual,
                method: method_name(false, pre.is_ic0()),
            }),
            Err((iterations, residual)) => {
                Err(SolveError::NotConverged { iterations, outer_iterations: 0, residual, tolerance: o.tolerance })
            }
        };
    }
    solve_radiation(&net, o, &val_lin, &rhs_lin)
}

fn solve_radiation(
    net: &Network,
    o: &SolverOptions,
    val_lin: &[f64],
    rhs_lin: &[f64],
) -> Result<SteadySolution, SolveError> {
    let p = net.p;
    let nf = net.free.len();
    let (mut iterations, mut outer, mut fallback) = (0usize, 0usize, 0usize);
    let fail = |iterations, outer, residual| SolveError::NotConverged {
        iterations,
        outer_iterations: outer,
        residual,
        tolerance: o.tolerance,
    };
    let fixed: Vec<f64> = p.fixed.iter().flatten().copied().collect();
    let tbar = fixed.iter().sum::<f64>() / fixed.len() as f64;
    let mut ic0_used = o.preconditioner == Preconditioner::Ic0;

    // Picard (secant) step from `t`: returns the free temperatures.
    let picard = |t: &[f64], x0: &[f64], h: &dyn Fn(f64, f64, f64) -> f64, tol: f64| {
        let mut val = val_lin.to_vec();
        let mut rhs = rhs_lin.to_vec();
        net.add_radiation_sym(&mut val, &mut rhs, t, h);
        let pre = Precond::build(o.preconditioner, &net.pat, &val);
        let mut x = x0.to_vec();
        let r = solve_spd(&net.pat, &val, &pre, &rhs, &mut x, tol, o.max_iterations);
        (x, r, pre.is_ic0())
    };

    let mut tf = match net.initial_free(o)? {
        Some(v) => v,
        None => {
            let t = net.full(&vec![tbar; nf]);
            let (x, r, _) = picard(&t, &vec![tbar; nf], &|w, _, _| 4.0 * w * tbar.powi(3), 1e-8);
            iterations += match r {
                Ok((it, _)) | Err((it, _)) => it,
            };
            x
        }
    };
    if tf.iter().any(|v| !(*v > 0.0)) {
        tf.iter_mut().for_each(|v| *v = tbar);
    }
    let dn = norm(&net.boundary_scale());
    let mut t = net.full(&tf);
    let mut f = vec![0.0; nf];
    net.imbalance(&t, &mut f);
    let mut fnorm = norm(&f);
    let scale = if dn > 0.0 { dn } else { 1.0 };
    loop {
        let rel = fnorm / scale;
        if rel <= o.tolerance {
            return Ok(SteadySolution {
                temperature: t,
                iterations,
                outer_iterations: outer,
                fallback_steps: fallback,
                residual: rel,
                method: method_name(true, ic0_used),
            });
        }
        if outer >= o.max_outer_iterations {
            return Err(fail(iterations, outer, rel));
        }
        outer += 1;
        // Newton step.
        let mut jac = val_lin.to_vec();
        let mut sym = val_lin.to_vec();
        net.add_radiation_jacobian(&mut jac, &mut sym, &t);
        let pre = Precond::build(o.preconditioner, &net.pat, &sym);
        ic0_used &= pre.is_ic0();
        let minus_f: Vec<f64> = f.iter().map(|v| -v).collect();
        let mut delta = vec![0.0; nf];
        let eta = rel.min(0.01);
        let target = (eta * fnorm).max(0.1 * o.tolerance * scale);
        let (it, ok) = bicgstab(&net.pat, &jac, &pre, &minus_f, &mut delta, target, o.max_iterations);
        iterations += it;
        let mut accepted = false;
        if ok {
            let mut lambda = 1.0;
            for _ in 0..9 {
                let trial: Vec<f64> = tf.iter().zip(&delta).map(|(x, d)| x + lambda * d).collect();
                if trial.iter().all(|v| *v > 0.0) {
                    let tt = net.full(&trial);
                    let mut ft = vec![0.0; nf];
                    net.imbalance(&tt, &mut ft);
                    let fnt = norm(&ft);
                    if fnt < fnorm {
                        tf = trial;
                        t = tt;
                        f = ft;
                        fnorm = fnt;
                        accepted = true;
                        break;
                    }
                }
                lambda *= 0.5;
            }
        }
        if !accepted {
            fallback += 1;
            let secant = |w: f64, a: f64, b: f64| w * (a + b) * (a * a + b * b);
            let (x, r, _) = picard(&t, &tf, &secant, (0.01 * rel).max(o.tolerance));
            iterations += match r {
                Ok((it, _)) | Err((it, _)) => it,
            };
            if x.iter().any(|v| !(*v > 0.0)) {
                return Err(fail(iterations, outer, rel));
            }
            tf = x;
            t = net.full(&tf);
            net.imbalance(&t, &mut f);
            let fnt = norm(&f);
            if !(fnt < fnorm) && fnorm / scale < 1e3 * o.tolerance.max(1e-13) {
                // At the rounding floor: neither step lowers the residual any more.
                return Err(fail(iterations, outer, fnt / scale));
            }
            fnorm = fnt;
        }
    }
}

// ---------------------------------------------------------------------------------------------------------
// Heat balance.

/// Heat flows of one link set at a solution.
#[derive(Clone, Debug, PartialEq)]
pub struct SetFlows {
    /// Name of the set.
    pub name: String,
    /// Heat [W] flowing from `i[k]` to `j[k]` through each link: `G (T_i − T_j)` or `w (T_i⁴ − T_j⁴)`.
    pub flow: Vec<f64>,
    /// Heat [W] leaving the hot Dirichlet set through this set's links.
    pub out_of_hot: f64,
    /// Heat [W] entering the cold Dirichlet set through this set's links.
    pub into_cold: f64,
}

/// Node and link heat balance of a temperature field, from [`heat_balance`].
#[derive(Clone, Debug, PartialEq)]
pub struct HeatBalance {
    /// One entry per linear set in order, then the radiation set if any.
    pub sets: Vec<SetFlows>,
    /// Net heat [W] into each node from all links plus its source; the residual imbalance at free nodes,
    /// minus the heat the reservoir supplies at Dirichlet nodes.
    pub net_in: Vec<f64>,
    /// Largest `|net_in|` [W] over the free nodes.
    pub max_free_imbalance: f64,
    /// Sum of `net_in` [W] over the free nodes.
    pub free_imbalance_sum: f64,
    /// Heat [W] leaving the hot Dirichlet set (sum over all sets).
    pub out_of_hot: f64,
    /// Heat [W] entering the cold Dirichlet set (sum over all sets).
    pub into_cold: f64,
}

/// Link flows, per-node imbalance and boundary heat of temperatures `t` [K] (length `n`).
///
/// `hot` marks the hot Dirichlet nodes (`hot[k]` is only read where `fixed[k]` is `Some`); the other
/// Dirichlet nodes form the cold set. With `None` the hot set is the Dirichlet nodes at or above the mid
/// temperature `(min + max)/2` of the imposed values. Links inside one set do not count; sources at Dirichlet
/// nodes are not counted in `out_of_hot`/`into_cold`. At a steady state `out_of_hot + Σ_free q = into_cold`.
pub fn heat_balance(p: &SteadyProblem, t: &[f64], hot: Option<&[bool]>) -> Result<HeatBalance, SolveError> {
    validate(p)?;
    if t.len() != p.n || hot.is_some_and(|h| h.len() != p.n) {
        return Err(SolveError::InvalidInput("temperature and hot mask must have length n".into()));
    }
    let (lo, hi) = p.fixed.iter().flatten().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    let mid = 0.5 * (lo + hi);
    // 1 hot, -1 cold, 0 free.
    let side: Vec<i8> = (0..p.n)
        .map(|k| match p.fixed[k] {
            None => 0,
            Some(v) => {
                let is_hot = hot.map_or(v >= mid, |h| h[k]);
                if is_hot {
                    1
                } else {
                    -1
                }
            }
        })
        .collect();
    let flows = |set: &LinkSet, rad: bool| -> SetFlows {
        let flow: Vec<f64> = (0..set.len())
            .map(|k| {
                let (a, b) = (t[set.i[k] as usize], t[set.j[k] as usize]);
                if rad {
                    set.g[k] * (a.powi(4) - b.powi(4))
                } else {
                    set.g[k] * (a - b)
                }
            })
            .collect();
        let (mut out_of_hot, mut into_cold) = (0.0, 0.0);
        for k in 0..set.len() {
            let (si, sj) = (side[set.i[k] as usize], side[set.j[k] as usize]);
            if si == 1 && sj != 1 {
                out_of_hot += flow[k];
            } else if sj == 1 && si != 1 {
                out_of_hot -= flow[k];
            }
            if sj == -1 && si != -1 {
                into_cold += flow[k];
            } else if si == -1 && sj != -1 {
                into_cold -= flow[k];
            }
        }
        SetFlows { name: set.name.clone(), flow, out_of_hot, into_cold }
    };
    let mut sets: Vec<SetFlows> = p.linear.iter().map(|s| flows(s, false)).collect();
    if let Some(r) = p.radiation {
        sets.push(flows(r, true));
    }
    let net_in = net_heat(p, t);
    let free = (0..p.n).filter(|&k| p.fixed[k].is_none());
    let max_free_imbalance = free.clone().map(|k| net_in[k].abs()).fold(0.0, f64::max);
    let free_imbalance_sum = free.map(|k| net_in[k]).sum();
    let out_of_hot = sets.iter().map(|s| s.out_of_hot).sum();
    let into_cold = sets.iter().map(|s| s.into_cold).sum();
    Ok(HeatBalance { sets, net_in, max_free_imbalance, free_imbalance_sum, out_of_hot, into_cold })
}

// ---------------------------------------------------------------------------------------------------------
// Explicit integration (validation).

/// Forward-Euler integration of `C_i dT_i/dt = net heat into i` on the same network (Dirichlet nodes held).
pub struct ExplicitIntegrator<'a> {
    p: SteadyProblem<'a>,
    capacity: Vec<f64>,
    /// Σ_j G_ij [W/K] and Σ_j w_ij [W/K⁴] of each node.
    g_sum: Vec<f64>,
    w_sum: Vec<f64>,
}

impl<'a> ExplicitIntegrator<'a> {
    /// Checks the problem and the heat capacities `capacity` [J/K] (finite and > 0 at free nodes).
    pub fn new(p: &SteadyProblem<'a>, capacity: &[f64]) -> Result<Self, SolveError> {
        validate(p)?;
        if capacity.len() != p.n {
            return Err(SolveError::InvalidInput(format!("capacity has length {}, n = {}", capacity.len(), p.n)));
        }
        for k in 0..p.n {
            if p.fixed[k].is_none() && !(capacity[k] > 0.0 && capacity[k].is_finite()) {
                return Err(SolveError::InvalidInput(format!("capacity {} of free node {k}", capacity[k])));
            }
        }
        let mut g_sum = vec![0.0; p.n];
        let mut w_sum = vec![0.0; p.n];
        for set in p.linear {
            for k in 0..set.len() {
                g_sum[set.i[k] as usize] += set.g[k];
                g_sum[set.j[k] as usize] += set.g[k];
            }
        }
        if let Some(set) = p.radiation {
            for k in 0..set.len() {
                w_sum[set.i[k] as usize] += set.g[k];
                w_sum[set.j[k] as usize] += set.g[k];
            }
        }
        Ok(ExplicitIntegrator { p: *p, capacity: capacity.to_vec(), g_sum, w_sum })
    }

    /// Stable time step bound [s]: `min_i C_i / (Σ_j G_ij + 4 T_max³ Σ_j w_ij)` over the free nodes, the
    /// radiation linearised at the largest temperature `T_max` of `t` (forward Euler is stable below it,
    /// by Gershgorin's theorem, while temperatures stay below `T_max`).
    pub fn stable_time_step(&self, t: &[f64]) -> f64 {
        let tmax = t.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
        (0..self.p.n)
            .filter(|&k| self.p.fixed[k].is_none())
            .map(|k| self.capacity[k] / (self.g_sum[k] + 4.0 * tmax.powi(3) * self.w_sum[k]))
            .fold(f64::INFINITY, f64::min)
    }

    /// Net heat [W] into every node at `t` (links plus sources).
    pub fn net_heat(&self, t: &[f64]) -> Vec<f64> {
        net_heat(&self.p, t)
    }

    /// `steps` forward-Euler steps of `dt` [s] on `t` [K] (length `n`; Dirichlet entries are set to their
    /// imposed value first).
    pub fn run(&self, t: &mut [f64], dt: f64, steps: usize) {
        for (tk, f) in t.iter_mut().zip(self.p.fixed) {
            if let Some(v) = f {
                *tk = *v;
            }
        }
        for _ in 0..steps {
            let q = net_heat(&self.p, t);
            for k in 0..self.p.n {
                if self.p.fixed[k].is_none() {
                    t[k] += dt * q[k] / self.capacity[k];
                }
            }
        }
    }
}

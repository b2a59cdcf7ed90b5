//! Warm-started ellipsoid pairs in batches.
//!
//! In a slowly moving bed most ellipsoid pairs within the recorded gap start the common-normal
//! solve of [`ellipsoid_pair_lean_seeded`](super::ellipsoid_pair_lean_seeded) from last step's
//! normal and stop there: the support-distance bound along it, one Hessian, a Newton step short
//! enough to stop at once, the midpoint test of overlap and the curvature tensors. [`EllipsoidBatch`]
//! does exactly that straight-line part, and one Newton step where the warm normal is not close
//! enough, for [`PROLATE_BATCH`] pairs at once, one array per quantity, in a branch-free lane loop that compiles to packed
//! arithmetic (AVX2 where the processor has it, checked at run time). Each lane performs the
//! operations of the scalar path in the same order (no fused multiply-adds; square roots and
//! divisions are correctly rounded), so its results are the same bits. A lane that would leave that
//! part (a Newton step to take, a Levenberg shift, a midpoint outside either body, a deep overlap)
//! reports [`LaneStatus::Scalar`] and the caller solves that pair by the scalar path.
//!
//! The two bodies of a pair have the same form ([`LaneForm`]): both prolate spheroids in the axial
//! form [`Axial`] ([`ProlateBatch`]), or both with general support and shape matrices
//! ([`Matrices`]: oblate spheroids, triaxial ellipsoids; [`GeneralBatch`]), as the scalar path
//! takes them.

use glam::{DMat3, DQuat, DVec3};

use super::{clearly_negative_definite, normalize_near_unit, sym2_values, tangent_form, tangent_form_axial, Axial};

/// Pairs per [`EllipsoidBatch`].
pub const PROLATE_BATCH: usize = 8;

type Lanes = [f64; PROLATE_BATCH];

/// What a lane found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LaneStatus {
    /// Out of range by the support-distance bound along the warm normal: `bound` ≥ max(near, 0).
    Rejected,
    /// Solved without a Newton step: `bound` is the gap g, and `solved_normal`, `lever`, `rel`,
    /// `surf` are set.
    Solved,
    /// Solved after one Newton step (the same outputs).
    Stepped,
    /// Not decided here: solve the pair by the scalar path.
    Scalar,
}

/// The support and shape matrices of a body, for [`LaneForm`] (see [`super::ShapeMatrices`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Matrices {
    pub q: DMat3,
    pub m: DMat3,
}

/// A form of the two bodies of a batched pair: the support function's square and Q n, the tangent
/// form of Q and the interior test, by the operations of the scalar path for that form.
pub trait LaneForm: Copy {
    /// The forms of both bodies of every lane, one array per quantity.
    type Lanes: Clone + std::fmt::Debug;
    /// Lanes of two harmless bodies (for unused lanes): two spheroids of semi-axes 2, 1, 1 (or the
    /// matrices of such a spheroid along x).
    fn default_lanes() -> Self::Lanes;
    fn put(lanes: &mut Self::Lanes, l: usize, i: &Self, j: &Self);
    fn get(lanes: &Self::Lanes, l: usize) -> (Self, Self);
    /// (h(n)², Q n) along the unit `n`.
    fn support_squared(&self, n: DVec3) -> (f64, DVec3);
    /// (t1ᵀQt1, t1ᵀQt2, t2ᵀQt2).
    fn tangent_q(&self, t1: DVec3, t2: DVec3) -> (f64, f64, f64);
    /// pᵀ M p < 1 (`p` from the body's centre).
    fn inside(&self, p: DVec3) -> bool;
}

/// [`Axial`] forms of both bodies: axes, (b², a² − b²) and (b⁻², a⁻² − b⁻²).
#[derive(Clone, Debug)]
pub struct AxialLanes {
    pub u: [[Lanes; 3]; 2],
    pub q: [[Lanes; 2]; 2],
    pub m: [[Lanes; 2]; 2],
}

impl LaneForm for Axial {
    type Lanes = AxialLanes;
    fn default_lanes() -> AxialLanes {
        let (z, one) = ([0.0; PROLATE_BATCH], [1.0; PROLATE_BATCH]);
        AxialLanes { u: [[one, z, z]; 2], q: [[one, [3.0; PROLATE_BATCH]]; 2], m: [[one, [-0.75; PROLATE_BATCH]]; 2] }
    }
    #[inline(always)]
    fn put(lanes: &mut AxialLanes, l: usize, i: &Axial, j: &Axial) {
        for (b, x) in [i, j].into_iter().enumerate() {
            for a in 0..3 {
                lanes.u[b][a][l] = x.u[a];
            }
            lanes.q[b][0][l] = x.q_iso;
            lanes.q[b][1][l] = x.q_ax;
            lanes.m[b][0][l] = x.m_iso;
            lanes.m[b][1][l] = x.m_ax;
        }
    }
    #[inline(always)]
    fn get(lanes: &AxialLanes, l: usize) -> (Axial, Axial) {
        let body = |b: usize| Axial {
            u: DVec3::new(lanes.u[b][0][l], lanes.u[b][1][l], lanes.u[b][2][l]),
            axis: 0,
            q_iso: lanes.q[b][0][l],
            q_ax: lanes.q[b][1][l],
            m_iso: lanes.m[b][0][l],
            m_ax: lanes.m[b][1][l],
        };
        (body(0), body(1))
    }
    #[inline(always)]
    fn support_squared(&self, n: DVec3) -> (f64, DVec3) {
        Axial::support_squared(self, n)
    }
    #[inline(always)]
    fn tangent_q(&self, t1: DVec3, t2: DVec3) -> (f64, f64, f64) {
        tangent_form_axial(self.u, self.q_iso, self.q_ax, t1, t2)
    }
    #[inline(always)]
    fn inside(&self, p: DVec3) -> bool {
        let uv = self.u.dot(p);
        self.m_iso * p.length_squared() + self.m_ax * uv * uv < 1.0
    }
}

/// [`Matrices`] of both bodies, column-major.
#[derive(Clone, Debug)]
pub struct MatrixLanes {
    pub q: [[Lanes; 9]; 2],
    pub m: [[Lanes; 9]; 2],
}

impl LaneForm for Matrices {
    type Lanes = MatrixLanes;
    fn default_lanes() -> MatrixLanes {
        let (z, one) = ([0.0; PROLATE_BATCH], [1.0; PROLATE_BATCH]);
        let diag = |a: [f64; PROLATE_BATCH]| [a, z, z, z, one, z, z, z, one];
        MatrixLanes { q: [diag([4.0; PROLATE_BATCH]); 2], m: [diag([0.25; PROLATE_BATCH]); 2] }
    }
    #[inline(always)]
    fn put(lanes: &mut MatrixLanes, l: usize, i: &Matrices, j: &Matrices) {
        for (b, x) in [i, j].into_iter().enumerate() {
            for (k, (q, m)) in x.q.to_cols_array().into_iter().zip(x.m.to_cols_array()).enumerate() {
                lanes.q[b][k][l] = q;
                lanes.m[b][k][l] = m;
            }
        }
    }
    #[inline(always)]
    fn get(lanes: &MatrixLanes, l: usize) -> (Matrices, Matrices) {
        let mat = |a: &[Lanes; 9]| DMat3::from_cols_array(&std::array::from_fn(|k| a[k][l]));
        let body = |b: usize| Matrices { q: mat(&lanes.q[b]), m: mat(&lanes.m[b]) };
        (body(0), body(1))
    }
    #[inline(always)]
    fn support_squared(&self, n: DVec3) -> (f64, DVec3) {
        let qn = self.q * n;
        (n.dot(qn), qn)
    }
    #[inline(always)]
    fn tangent_q(&self, t1: DVec3, t2: DVec3) -> (f64, f64, f64) {
        tangent_form(&self.q, t1, t2)
    }
    #[inline(always)]
    fn inside(&self, p: DVec3) -> bool {
        p.dot(self.m * p) < 1.0
    }
}

/// Batches of prolate-spheroid pairs.
pub type ProlateBatch = EllipsoidBatch<Axial>;
/// Batches of pairs of ellipsoids with general matrices (oblate spheroids, triaxial ellipsoids).
pub type GeneralBatch = EllipsoidBatch<Matrices>;

/// Inputs and outputs of [`PROLATE_BATCH`] ellipsoid pairs i, j in the frame of centre i, each
/// solved from its warm normal. Unused lanes hold harmless values (the default: two spheroids of
/// semi-axes 2, 1, 1 side by side).
#[derive(Clone, Debug)]
#[repr(C, align(64))]
pub struct EllipsoidBatch<F: LaneForm> {
    /// In: the warm unit normal from i to j.
    pub normal: [Lanes; 3],
    /// In: the branch vector c_j − c_i.
    pub branch: [Lanes; 3],
    /// In: the forms of i and of j.
    pub forms: F::Lanes,
    /// In: the largest semi-axis of i and of j (the bounding radii).
    pub ri: Lanes,
    pub rj: Lanes,
    /// In: the smallest semi-axis of the two bodies.
    pub min_axis: Lanes,
    /// In: the orientations of i and j (x, y, z, w of the unit quaternions).
    pub orient_i: [Lanes; 4],
    pub orient_j: [Lanes; 4],
    /// Out: the support-distance bound n·d − h_i − h_j along the warm normal (the gap g where solved).
    pub bound: Lanes,
    /// Out (solved): the common normal.
    pub solved_normal: [Lanes; 3],
    /// Out: |d| + h_i + h_j along the warm normal (the scale of the bound's round-off).
    pub scale: Lanes,
    /// Out (solved): the lever of the contact point from c_i, x_i + g n / 2.
    pub lever: [Lanes; 3],
    /// Out (solved): the contact point in the body frames of i and of j, q_i⁻¹ lever and
    /// q_j⁻¹ (lever − d).
    pub anchor_i: [Lanes; 3],
    pub anchor_j: [Lanes; 3],
    /// Out (solved): the principal relative curvatures of the gap, ascending [1/m].
    pub rel: [Lanes; 2],
    /// Out (solved): √(Gaussian curvature) of surface i and of surface j [1/m].
    pub surf: [Lanes; 2],
    /// Out: 0 rejected, 1 solved, 3 solved after one Newton step, 2 scalar (see
    /// [`ProlateBatch::status`]).
    code: [u64; PROLATE_BATCH],
}

impl<F: LaneForm> Default for EllipsoidBatch<F> {
    fn default() -> Self {
        let z = [0.0; PROLATE_BATCH];
        let one = [1.0; PROLATE_BATCH];
        EllipsoidBatch {
            normal: [z, z, one],
            branch: [z, z, [4.0; PROLATE_BATCH]],
            forms: F::default_lanes(),
            ri: [2.0; PROLATE_BATCH],
            rj: [2.0; PROLATE_BATCH],
            min_axis: one,
            orient_i: [z, z, z, one],
            orient_j: [z, z, z, one],
            anchor_i: [z; 3],
            anchor_j: [z; 3],
            bound: z,
            scale: z,
            solved_normal: [z; 3],
            lever: [z; 3],
            rel: [z; 2],
            surf: [z; 2],
            code: [2; PROLATE_BATCH],
        }
    }
}

impl<F: LaneForm> EllipsoidBatch<F> {
    /// Set lane `l`'s inputs: the pair's warm unit normal, branch vector, the two bodies' axial
    /// forms, their largest and smallest semi-axes and their orientations.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn set(
        &mut self,
        l: usize,
        normal: DVec3,
        branch: DVec3,
        (fi, qi): (&F, DQuat),
        (fj, qj): (&F, DQuat),
        ri: f64,
        rj: f64,
        min_axis: f64,
    ) {
        for (a, (x, y)) in qi.to_array().into_iter().zip(qj.to_array()).enumerate() {
            self.orient_i[a][l] = x;
            self.orient_j[a][l] = y;
        }
        for a in 0..3 {
            self.normal[a][l] = normal[a];
            self.branch[a][l] = branch[a];
        }
        F::put(&mut self.forms, l, fi, fj);
        self.ri[l] = ri;
        self.rj[l] = rj;
        self.min_axis[l] = min_axis;
    }

    /// The outcome of lane `l` after [`ProlateBatch::run`].
    #[inline]
    pub fn status(&self, l: usize) -> LaneStatus {
        match self.code[l] {
            0 => LaneStatus::Rejected,
            1 => LaneStatus::Solved,
            3 => LaneStatus::Stepped,
            _ => LaneStatus::Scalar,
        }
    }

    /// Run every lane: `near` is the recorded gap [m], `step_tol` the normal tolerance [rad] (see
    /// `ascend_from`).
    pub fn run(&mut self, near: f64, step_tol: f64) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2 (checked just above).
            unsafe { self.run_avx2(near, step_tol) };
            return;
        }
        self.lanes(near, step_tol);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_avx2(&mut self, near: f64, step_tol: f64) {
        self.lanes(near, step_tol);
    }

    #[inline(always)]
    fn lanes(&mut self, near: f64, step_tol: f64) {
        let near0 = near.max(0.0);
        for l in 0..PROLATE_BATCH {
            let v = |a: &[Lanes; 3]| DVec3::new(a[0][l], a[1][l], a[2][l]);
            let (n, d) = (v(&self.normal), v(&self.branch));
            let (ai, aj) = F::get(&self.forms, l);
            let dl = d.length();
            let scale = dl + self.ri[l] + self.rj[l];
            let tol = 1e-12 * scale;
            let p0 = pass(&ai, &aj, d, n, tol, step_tol);
            let rejected = p0.g >= near0;
            // One Newton step where the first pass did not stop: taken as `ascend_from` takes it
            // when it is finite, no longer than the clamp (|s|² ≤ 0.48) and not lowering g
            // (the first trial of the backtracking); then the stopping test at the new normal.
            let l2 = p0.s1 * p0.s1 + p0.s2 * p0.s2;
            let plain = p0.s1.is_finite() & p0.s2.is_finite() & (l2 <= 0.48);
            let alpha = 1.0;
            let cand = normalize_near_unit(p0.n + alpha * (p0.s1 * p0.t1 + p0.s2 * p0.t2));
            let p1 = pass(&ai, &aj, d, cand, tol, step_tol);
            let slack = 4.0 * f64::EPSILON * scale;
            let stepped = !p0.done & plain & (p1.g >= p0.g - slack) & p1.done;
            let converged = p0.done | stepped;
            let e = if p0.done { p0 } else { p1 };
            // Overlap certified by a separating plane or the midpoint (the first two tests of
            // `ellipsoid_pair_lean_seeded`; a lane needing the others goes to the scalar path).
            let g = e.g;
            let mid = 0.5 * (e.xi + e.xj);
            let certified = (g > 0.0) | (ai.inside(mid - DVec3::ZERO) & aj.inside(mid - d));
            let deep = g < -0.5 * self.min_axis[l];
            // The curvature tensors: the inverses of the two radii tensors.
            let (ci, cj) = (e.ci, e.cj);
            let det_i = ci.0 * ci.2 - ci.1 * ci.1;
            let det_j = cj.0 * cj.2 - cj.1 * cj.1;
            let p = 1.0 / (det_i * det_j);
            let (id_i, id_j) = (det_j * p, det_i * p);
            let rel = sym2_values(ci.2 * id_i + cj.2 * id_j, -ci.1 * id_i + -cj.1 * id_j, ci.0 * id_i + cj.0 * id_j);
            let lever = e.xi + 0.5 * g * e.n;
            let quat = |a: &[Lanes; 4]| DQuat::from_xyzw(a[0][l], a[1][l], a[2][l], a[3][l]);
            let anchor_i = quat(&self.orient_i).inverse() * lever;
            let anchor_j = quat(&self.orient_j).inverse() * (lever - d);
            // The bound along the warm normal (the gap where solved).
            self.bound[l] = if rejected { p0.g } else { g };
            self.scale[l] = dl + p0.hi + p0.hj;
            for a in 0..3 {
                self.lever[a][l] = lever[a];
                self.anchor_i[a][l] = anchor_i[a];
                self.anchor_j[a][l] = anchor_j[a];
                self.solved_normal[a][l] = e.n[a];
            }
            self.rel[0][l] = rel[0];
            self.rel[1][l] = rel[1];
            self.surf[0][l] = id_i.sqrt();
            self.surf[1][l] = id_j.sqrt();
            let solved = converged & certified & !deep;
            self.code[l] = if rejected {
                0
            } else if solved {
                if p0.done {
                    1
                } else {
                    3
                }
            } else {
                2
            };
        }
    }
}

/// One evaluation of `ascend_from`'s loop at the unit normal n for the pair (i, j) at branch d:
/// g(n) and the support points (`SupportSeed::of`, `eval_with`), the tangent gradient, the support
/// Hessians and the Newton step, with its stopping test (gradient `tol`, step `step_tol`).
#[inline(always)]
fn pass<F: LaneForm>(ai: &F, aj: &F, d: DVec3, n: DVec3, tol: f64, step_tol: f64) -> Pass {
    let support = |a: &F| {
        let (h2, qn) = a.support_squared(n);
        let h = h2.sqrt();
        (h, qn, h * (1.0 / h2))
    };
    let ((hi, qni, ihi), (hj, qnj, ihj)) = (support(ai), support(aj));
    let g = n.dot(d) - hi - hj;
    let (si, sj) = (qni * ihi, qnj * ihj);
    let (xi, xj) = (si, d - sj);
    let (t1, t2) = n.any_orthonormal_pair();
    let r = xj - xi;
    let (g1, g2) = (r.dot(t1), r.dot(t2));
    let hess = |a: &F, ih: f64, s: DVec3| {
        let (s1, s2) = (s.dot(t1), s.dot(t2));
        let (q11, q12, q22) = a.tangent_q(t1, t2);
        ((q11 - s1 * s1) * ih, (q12 - s1 * s2) * ih, (q22 - s2 * s2) * ih)
    };
    let ci = hess(ai, ihi, si);
    let cj = hess(aj, ihj, sj);
    let h11 = -(ci.0 + cj.0) - g;
    let h12 = -(ci.1 + cj.1);
    let h22 = -(ci.2 + cj.2) - g;
    let clear = clearly_negative_definite(h11, h12, h22);
    let flat = g1 * g1 + g2 * g2 <= tol * tol;
    let idet = 1.0 / (h11 * h22 - h12 * h12);
    let (s1, s2) = (-(h22 * g1 - h12 * g2) * idet, -(-h12 * g1 + h11 * g2) * idet);
    let short = s1 * s1 + s2 * s2 <= step_tol * step_tol;
    Pass { n, g, hi, hj, xi, xj, t1, t2, ci, cj, done: clear & (flat | short), s1, s2 }
}

/// One evaluation of the ascent in a lane (see [`ProlateBatch::lanes`]).
#[derive(Clone, Copy)]
struct Pass {
    n: DVec3,
    g: f64,
    hi: f64,
    hj: f64,
    xi: DVec3,
    xj: DVec3,
    t1: DVec3,
    t2: DVec3,
    /// The support Hessians (radii tensors) of i and j in the basis (t1, t2).
    ci: (f64, f64, f64),
    cj: (f64, f64, f64),
    /// The stopping test holds here (the Hessian clearly negative definite, and the gradient
    /// below the strict bound or the Newton step within the normal tolerance).
    done: bool,
    /// The Newton step.
    s1: f64,
    s2: f64,
}

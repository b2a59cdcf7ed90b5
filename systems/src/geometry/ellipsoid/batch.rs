//! Warm-started pairs of prolate spheroids in batches.
//!
//! In a slowly moving bed most ellipsoid pairs within the recorded gap start the common-normal
//! solve of [`ellipsoid_pair_lean_seeded`](super::ellipsoid_pair_lean_seeded) from last step's
//! normal and stop there: the support-distance bound along it, one Hessian, a Newton step short
//! enough to stop at once, the midpoint test of overlap and the curvature tensors. [`ProlateBatch`]
//! does exactly that straight-line part for [`PROLATE_BATCH`] pairs of prolate spheroids (the axial
//! form [`Axial`]) at once, one array per quantity, in a branch-free lane loop that compiles to packed
//! arithmetic (AVX2 where the processor has it, checked at run time). Each lane performs the
//! operations of the scalar path in the same order (no fused multiply-adds; square roots and
//! divisions are correctly rounded), so its results are the same bits. A lane that would leave that
//! part (a Newton step to take, a Levenberg shift, a midpoint outside either body, a deep overlap)
//! reports [`LaneStatus::Scalar`] and the caller solves that pair by the scalar path.

use glam::{DQuat, DVec3};

use super::{clearly_negative_definite, normalize_near_unit, sym2_values, tangent_form_axial, Axial};

/// Pairs per [`ProlateBatch`].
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

/// Inputs and outputs of [`PROLATE_BATCH`] pairs of prolate spheroids i, j in the frame of centre i,
/// each solved from its warm normal. Unused lanes hold harmless values (the default: two unit
/// spheroids of aspect ratio 2 side by side).
#[derive(Clone, Debug)]
#[repr(C, align(64))]
pub struct ProlateBatch {
    /// In: the warm unit normal from i to j.
    pub normal: [Lanes; 3],
    /// In: the branch vector c_j − c_i.
    pub branch: [Lanes; 3],
    /// In: the axes u of i and j (unit, world frame).
    pub ui: [Lanes; 3],
    pub uj: [Lanes; 3],
    /// In: (b², a² − b²) and (b⁻², a⁻² − b⁻²) of i and of j (see [`Axial`]).
    pub qi: [Lanes; 2],
    pub qj: [Lanes; 2],
    pub mi: [Lanes; 2],
    pub mj: [Lanes; 2],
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

impl Default for ProlateBatch {
    fn default() -> Self {
        let z = [0.0; PROLATE_BATCH];
        let one = [1.0; PROLATE_BATCH];
        ProlateBatch {
            normal: [z, z, one],
            branch: [z, z, [4.0; PROLATE_BATCH]],
            ui: [one, z, z],
            uj: [one, z, z],
            qi: [one, [3.0; PROLATE_BATCH]],
            qj: [one, [3.0; PROLATE_BATCH]],
            mi: [one, [-0.75; PROLATE_BATCH]],
            mj: [one, [-0.75; PROLATE_BATCH]],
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

impl ProlateBatch {
    /// Set lane `l`'s inputs: the pair's warm unit normal, branch vector, the two bodies' axial
    /// forms, their largest and smallest semi-axes and their orientations.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn set(
        &mut self,
        l: usize,
        normal: DVec3,
        branch: DVec3,
        (ai, qi): (&Axial, DQuat),
        (aj, qj): (&Axial, DQuat),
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
            self.ui[a][l] = ai.u[a];
            self.uj[a][l] = aj.u[a];
        }
        self.qi[0][l] = ai.q_iso;
        self.qi[1][l] = ai.q_ax;
        self.qj[0][l] = aj.q_iso;
        self.qj[1][l] = aj.q_ax;
        self.mi[0][l] = ai.m_iso;
        self.mi[1][l] = ai.m_ax;
        self.mj[0][l] = aj.m_iso;
        self.mj[1][l] = aj.m_ax;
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
            let axial = |u: DVec3, q: &[Lanes; 2], m: &[Lanes; 2]| Axial {
                u,
                axis: 0,
                q_iso: q[0][l],
                q_ax: q[1][l],
                m_iso: m[0][l],
                m_ax: m[1][l],
            };
            let ai = axial(v(&self.ui), &self.qi, &self.mi);
            let aj = axial(v(&self.uj), &self.qj, &self.mj);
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
            let inside = |a: &Axial, p: DVec3| {
                let uv = a.u.dot(p);
                a.m_iso * p.length_squared() + a.m_ax * uv * uv < 1.0
            };
            let g = e.g;
            let mid = 0.5 * (e.xi + e.xj);
            let certified = (g > 0.0) | (inside(&ai, mid - DVec3::ZERO) & inside(&aj, mid - d));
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
fn pass(ai: &Axial, aj: &Axial, d: DVec3, n: DVec3, tol: f64, step_tol: f64) -> Pass {
    let support = |a: &Axial| {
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
    let hess = |a: &Axial, ih: f64, s: DVec3| {
        let (s1, s2) = (s.dot(t1), s.dot(t2));
        let (q11, q12, q22) = tangent_form_axial(a.u, a.q_iso, a.q_ax, t1, t2);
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

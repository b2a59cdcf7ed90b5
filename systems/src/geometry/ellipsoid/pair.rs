//! Contact of two ellipsoids by the common normal: the shape matrices, the warm-started Newton
//! ascent on the normal, the lean and full contact records (PHYSICS.md §2).

use super::*;

/// World-frame matrices of an oriented ellipsoid: the support matrix Q = R S² Rᵀ and the shape
/// matrix M = R S⁻² Rᵀ (zero for a sphere, whose radius is kept instead, and for a prolate
/// spheroid, whose axial form [`Axial`] is kept instead). Computed once per body and step by the narrowphase and
/// shared by all its pairs. Read them through the methods, which take each form.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeMatrices {
    pub q: DMat3,
    pub m: DMat3,
    pub sphere: Option<f64>,
    pub axial: Option<Axial>,
}

/// (t1ᵀAt1, t1ᵀAt2, t2ᵀAt2) of a symmetric matrix A.
#[inline(always)]
pub(super) fn tangent_form(a: &DMat3, t1: DVec3, t2: DVec3) -> (f64, f64, f64) {
    let (a1, a2) = (*a * t1, *a * t2);
    (t1.dot(a1), t1.dot(a2), t2.dot(a2))
}

/// The same for A = iso·I + ax·uuᵀ (t1, t2 orthonormal).
#[inline(always)]
pub(super) fn tangent_form_axial(u: DVec3, iso: f64, ax: f64, t1: DVec3, t2: DVec3) -> (f64, f64, f64) {
    let (u1, u2) = (u.dot(t1), u.dot(t2));
    let (w1, w2) = (ax * u1, ax * u2);
    (iso + w1 * u1, w1 * u2, iso + w2 * u2)
}

/// A prolate spheroid (two equal semi-axes b, the third a > b along the unit world axis `u`):
/// Q = b² I + (a² − b²) u uᵀ and M = b⁻² I + (a⁻² − b⁻²) u uᵀ. Quadratic forms in an orthonormal
/// basis then take a dot product with u each instead of a matrix product.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Axial {
    pub u: DVec3,
    /// Which body axis (0, 1, 2) `u` is.
    pub axis: usize,
    /// b², a² − b² [m²].
    pub q_iso: f64,
    pub q_ax: f64,
    /// b⁻², a⁻² − b⁻² [1/m²].
    pub m_iso: f64,
    pub m_ax: f64,
}

impl Axial {
    /// (h(n), Q n) for a unit `n`: h² = b² + (a² − b²)(u·n)², a sum of positive terms (prolate).
    #[inline(always)]
    fn support(&self, n: DVec3) -> (f64, DVec3) {
        let (h2, qn) = self.support_squared(n);
        (h2.sqrt(), qn)
    }
    /// (h(n)², Q n).
    #[inline(always)]
    pub(super) fn support_squared(&self, n: DVec3) -> (f64, DVec3) {
        let un = self.u.dot(n);
        let w = self.q_ax * un;
        (self.q_iso + w * un, self.q_iso * n + w * self.u)
    }
}

/// Column `k` of the rotation matrix of the unit quaternion `q`: the same operations as
/// `DMat3::from_quat(q).col(k)` (bit for bit), without the other two columns.
#[inline(always)]
pub(super) fn rotation_column(q: DQuat, k: usize) -> DVec3 {
    let (x2, y2, z2) = (q.x + q.x, q.y + q.y, q.z + q.z);
    match k {
        0 => DVec3::new(1.0 - (q.y * y2 + q.z * z2), q.x * y2 + q.w * z2, q.x * z2 - q.w * y2),
        1 => DVec3::new(q.x * y2 - q.w * z2, 1.0 - (q.x * x2 + q.z * z2), q.y * z2 + q.w * x2),
        _ => DVec3::new(q.x * z2 + q.w * y2, q.y * z2 - q.w * x2, 1.0 - (q.x * x2 + q.y * y2)),
    }
}

impl ShapeMatrices {
    pub fn of(e: &Ellipsoid) -> Self {
        let sphere = e.is_sphere().then_some(e.semi_axes.x);
        if sphere.is_some() {
            return ShapeMatrices { q: DMat3::ZERO, m: DMat3::ZERO, sphere, axial: None };
        }
        let s = e.semi_axes;
        let unique = if s.y == s.z {
            Some((0, s.x, s.y))
        } else if s.x == s.z {
            Some((1, s.y, s.x))
        } else if s.x == s.y {
            Some((2, s.z, s.x))
        } else {
            None
        };
        // Prolate only: for an oblate spheroid b² + (a² − b²)(u·n)² would cancel near the axis.
        if let Some((k, a, b)) = unique.filter(|&(_, a, b)| a > b) {
            let u = rotation_column(e.orientation, k);
            let (a2, b2) = (a * a, b * b);
            let axial = Axial { u, axis: k, q_iso: b2, q_ax: a2 - b2, m_iso: 1.0 / b2, m_ax: 1.0 / a2 - 1.0 / b2 };
            return ShapeMatrices { q: DMat3::ZERO, m: DMat3::ZERO, sphere, axial: Some(axial) };
        }
        // Q = Σ s_k² r_k r_kᵀ, M = Σ r_k r_kᵀ / s_k² over the body axes r_k (columns of R).
        let r = DMat3::from_quat(e.orientation);
        let s2 = e.semi_axes * e.semi_axes;
        // R·diag(s): the columns scaled (a full product with the diagonal matrix would multiply and
        // add its zeros too).
        let scale = |d: DVec3| DMat3::from_cols(r.x_axis * d.x, r.y_axis * d.y, r.z_axis * d.z);
        let (q, m) = (scale(s2), scale(s2.recip()));
        ShapeMatrices { q: q * r.transpose(), m: m * r.transpose(), sphere, axial: None }
    }

    /// `ShapeMatrices::of(e)` for matrices that were made for `e`'s shape (semi-axes) at another
    /// orientation: the same values; a spheroid's axial constants are kept, only its axis turns.
    #[inline]
    pub fn reorient(&mut self, e: &Ellipsoid) {
        match &mut self.axial {
            Some(a) => a.u = rotation_column(e.orientation, a.axis),
            None => *self = ShapeMatrices::of(e),
        }
    }

    /// (h(n)², Q n) along unit `n` (not for a sphere).
    #[inline(always)]
    pub fn support_squared_and_q_mul(&self, n: DVec3) -> (f64, DVec3) {
        match &self.axial {
            Some(a) => a.support_squared(n),
            None => {
                let qn = self.q * n;
                (n.dot(qn), qn)
            }
        }
    }

    /// (h(n), Q n) along unit `n` (not for a sphere).
    #[inline(always)]
    pub fn support_and_q_mul(&self, n: DVec3) -> (f64, DVec3) {
        match &self.axial {
            Some(a) => a.support(n),
            None => {
                let qn = self.q * n;
                (n.dot(qn).sqrt(), qn)
            }
        }
    }

    /// Support distance h(n) = √(nᵀQn) along unit `n` [m].
    #[inline]
    pub fn support_distance(&self, n: DVec3) -> f64 {
        match self.sphere {
            Some(r) => r,
            None => self.support_and_q_mul(n).0,
        }
    }
}

/// A body in the frame of centre i: support matrix, shape matrix (borrowed from the caller's
/// [`ShapeMatrices`], not copied), centre offset.
pub(super) struct Body<'a> {
    pub(super) q: &'a DMat3,
    pub(super) m: &'a DMat3,
    pub(super) c: DVec3,
    pub(super) sphere: Option<f64>,
    pub(super) axial: Option<&'a Axial>,
}

/// A support evaluation: (H(n), Q n / H, 1/H) (1/H unused for a sphere).
pub(super) type Support = (f64, DVec3, f64);

impl<'a> Body<'a> {
    #[inline]
    fn with(m: &'a ShapeMatrices, c: DVec3) -> Self {
        Body { q: &m.q, m: &m.m, c, sphere: m.sphere, axial: m.axial.as_ref() }
    }
    /// (H(n), Q n / H, 1/H).
    #[inline(always)]
    fn support(&self, n: DVec3) -> Support {
        match self.sphere {
            Some(r) => (r, r * n, 0.0),
            None => {
                let (h2, qn) = match self.axial {
                    Some(a) => a.support_squared(n),
                    None => {
                        let qn = *self.q * n;
                        (n.dot(qn), qn)
                    }
                };
                // 1/H = H · (1/H²): the square root and the division side by side, not one after
                // the other.
                let (h, ih2) = (h2.sqrt(), 1.0 / h2);
                let ih = h * ih2;
                (h, qn * ih, ih)
            }
        }
    }
    /// ∇²H restricted to the tangent basis: (t1ᵀ·t1, t1ᵀ·t2, t2ᵀ·t2) of Q/H − s sᵀ/H, with
    /// `ih` = 1/H as the support evaluation computed it.
    #[inline(always)]
    fn hess(&self, ih: f64, s: DVec3, t1: DVec3, t2: DVec3) -> (f64, f64, f64) {
        match self.sphere {
            Some(r) => (r, 0.0, r),
            None => {
                let (s1, s2) = (s.dot(t1), s.dot(t2));
                // (t1ᵀQt1, t1ᵀQt2, t2ᵀQt2); for a spheroid from t·u (t1, t2 orthonormal).
                let (q11, q12, q22) = match self.axial {
                    Some(a) => tangent_form_axial(a.u, a.q_iso, a.q_ax, t1, t2),
                    None => tangent_form(self.q, t1, t2),
                };
                ((q11 - s1 * s1) * ih, (q12 - s1 * s2) * ih, (q22 - s2 * s2) * ih)
            }
        }
    }
    /// Principal curvatures at the support point of outward normal `n` (support value `h`):
    /// eigen-pairs of S = h · Tᵀ M T.
    #[inline]
    fn curvature(&self, n: DVec3, h: f64) -> PrincipalCurvatures {
        let (t1, t2) = n.any_orthonormal_pair();
        match self.sphere {
            Some(r) => {
                let k = 1.0 / r;
                PrincipalCurvatures { normal: n, k: [k, k], dirs: [t1, t2] }
            }
            None => {
                let (m11, m12, m22) = match self.axial {
                    Some(a) => tangent_form_axial(a.u, a.m_iso, a.m_ax, t1, t2),
                    None => tangent_form(self.m, t1, t2),
                };
                let (k, c, sn) = sym2_eigen(h * m11, h * m12, h * m22);
                PrincipalCurvatures { normal: n, k, dirs: [-sn * t1 + c * t2, c * t1 + sn * t2] }
            }
        }
    }
    #[inline]
    fn inside(&self, p: DVec3) -> bool {
        let v = p - self.c;
        match self.sphere {
            Some(r) => v.length_squared() < r * r,
            None => match self.axial {
                Some(a) => {
                    let uv = a.u.dot(v);
                    a.m_iso * v.length_squared() + a.m_ax * uv * uv < 1.0
                }
                None => v.dot(*self.m * v) < 1.0,
            },
        }
    }
}

#[derive(Clone, Copy)]
pub(super) struct Eval {
    pub(super) n: DVec3,
    pub(super) g: f64,
    /// x_i − c_i, x_j − c_i.
    pub(super) xi: DVec3,
    pub(super) xj: DVec3,
    pub(super) hi: f64,
    pub(super) si: DVec3,
    /// 1/h_i (unused for a sphere).
    pub(super) ihi: f64,
    pub(super) hj: f64,
    pub(super) sj: DVec3,
    pub(super) ihj: f64,
}

#[inline(always)]
pub(super) fn eval(bi: &Body, bj: &Body, n: DVec3) -> Eval {
    eval_with(bi.support(n), bj, bj.support(n), n)
}

#[inline(always)]
pub(super) fn eval_with((hi, si, ihi): Support, bj: &Body, (hj, sj, ihj): Support, n: DVec3) -> Eval {
    let xi = si;
    let xj = bj.c - sj;
    Eval { n, g: n.dot(bj.c) - hi - hj, xi, xj, hi, si, ihi, hj, sj, ihj }
}

/// True only if the symmetric 2×2 matrix [[h11, h12], [h12, h22]] has both eigenvalues below
/// 2e-3 · tr (tr = h11 + h22 < 0) — by a margin far beyond round-off, so then the larger eigenvalue
/// as `sym2_values` computes it is below −1e-3 (|λ₀| + |λ₁|) too (negative definite, no Levenberg
/// shift). Two products and no square root; false does not mean the opposite (the caller then
/// takes the eigenvalues).
#[inline(always)]
pub(super) fn clearly_negative_definite(h11: f64, h12: f64, h22: f64) -> bool {
    let tr = h11 + h22;
    let f = -2e-3 * tr;
    tr < 0.0 && (h11 + f) * (h22 + f) > h12 * h12
}

pub(super) struct Ascent {
    pub(super) e: Eval,
    pub(super) iterations: u32,
    pub(super) converged: bool,
    /// At a converged point: the tangent basis and the support Hessians of i and j restricted to it
    /// (the radii-of-curvature tensors, (t1·t1, t1·t2, t2·t2)).
    pub(super) hess: Option<(DVec3, DVec3, (f64, f64, f64), (f64, f64, f64))>,
}

/// Damped Newton ascent of g on the unit sphere from `n0`, to the strict criterion (tangential
/// gradient at most 1e-12 `scale`).
pub(super) fn ascend(bi: &Body, bj: &Body, n0: DVec3, max_iter: u32, scale: f64) -> Ascent {
    ascend_from(bi, bj, eval(bi, bj, n0), max_iter, scale, 0.0)
}

/// [`ascend`] from the evaluation at the start. It stops at an iterate whose tangential gradient is
/// at most 1e-12 `scale`, or, for `step_tol` > 0, at one where the Hessian is clearly negative
/// definite and the Newton step it would take is at most `step_tol` [rad] long. Newton's step is the
/// first-order distance to the maximiser, so that iterate's normal is within about `step_tol` of the
/// common normal and its g within ½ |H| `step_tol`² (|H| ≲ the radii of curvature plus |g|) of the
/// separation; the support points and the curvature tensors are those of that normal. A warm start
/// from last step's normal in a slowly moving bed is mostly such an iterate already.
pub(super) fn ascend_from(bi: &Body, bj: &Body, e0: Eval, max_iter: u32, scale: f64, step_tol: f64) -> Ascent {
    let tol = 1e-12 * scale;
    let mut e = e0;
    let mut iterations = 0;
    let mut converged = false;
    let mut hess = None;
    while iterations < max_iter {
        let (t1, t2) = e.n.any_orthonormal_pair();
        let r = e.xj - e.xi;
        let (g1, g2) = (r.dot(t1), r.dot(t2));
        let (ai, bi_, ci) = bi.hess(e.ihi, e.si, t1, t2);
        let (aj, bj_, cj) = bj.hess(e.ihj, e.sj, t1, t2);
        // Riemannian Hessian of g: −(C_i + C_j) − g I.
        let mut h11 = -(ai + aj) - e.g;
        let h12 = -(bi_ + bj_);
        let mut h22 = -(ci + cj) - e.g;
        // The eigenvalues (a square root) only where the Hessian is not clearly negative definite;
        // the decisions below are those the eigenvalues would give.
        let clear = clearly_negative_definite(h11, h12, h22);
        if g1 * g1 + g2 * g2 <= tol * tol {
            converged = clear || sym2_values(h11, h12, h22)[1] < 0.0;
            if converged {
                hess = Some((t1, t2, (ai, bi_, ci), (aj, bj_, cj)));
            }
            break;
        }
        // Levenberg shift where the Hessian is not negative definite.
        if !clear {
            let eig = sym2_values(h11, h12, h22);
            let floor = 1e-3 * (eig[0].abs() + eig[1].abs()) + 1e-300;
            if eig[1] > -floor {
                let mu = eig[1] + floor;
                h11 -= mu;
                h22 -= mu;
            }
        }
        let idet = 1.0 / (h11 * h22 - h12 * h12);
        let (mut s1, mut s2) = (-(h22 * g1 - h12 * g2) * idet, -(-h12 * g1 + h11 * g2) * idet);
        // (Not shifted where clear: the plain Newton step. False for a NaN step.)
        if clear && s1 * s1 + s2 * s2 <= step_tol * step_tol {
            converged = true;
            hess = Some((t1, t2, (ai, bi_, ci), (aj, bj_, cj)));
            break;
        }
        iterations += 1;
        if !(s1.is_finite() && s2.is_finite()) {
            // Gradient step scaled by the length scale.
            s1 = g1 / scale;
            s2 = g2 / scale;
        }
        // |s| > 0.7 only if |s|² > 0.48 (the square root only then).
        let l2 = s1 * s1 + s2 * s2;
        if l2 > 0.48 {
            let len = l2.sqrt();
            if len > 0.7 {
                s1 *= 0.7 / len;
                s2 *= 0.7 / len;
            }
        }
        // Backtracking: accept any step that does not lower g beyond round-off.
        let slack = 4.0 * f64::EPSILON * scale;
        let mut alpha = 1.0;
        let mut accepted = None;
        for _ in 0..40 {
            let cand = normalize_near_unit(e.n + alpha * (s1 * t1 + s2 * t2));
            let ec = eval(bi, bj, cand);
            if ec.g >= e.g - slack {
                accepted = Some(ec);
                break;
            }
            alpha *= 0.5;
        }
        match accepted {
            Some(ec) => e = ec,
            None => break,
        }
    }
    if !converged && iterations >= max_iter {
        // Final check of the last iterate.
        let (t1, t2) = e.n.any_orthonormal_pair();
        let r = e.xj - e.xi;
        let (g1, g2) = (r.dot(t1), r.dot(t2));
        converged = g1 * g1 + g2 * g2 <= tol * tol;
    }
    Ascent { e, iterations, converged, hess }
}

/// The parts of an ellipsoid–ellipsoid contact the engine's contact record needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LeanContact {
    pub touching: bool,
    /// As [`EllipsoidContact::gap`].
    pub gap: f64,
    pub normal: DVec3,
    pub lever_i: DVec3,
    /// Principal relative curvatures of the gap, ascending [1/m].
    pub relative_curvature: [f64; 2],
    /// √(Gaussian curvature) of surface i and of surface j [1/m].
    pub surface_curvature: [f64; 2],
    pub iterations: u32,
    pub fallback: bool,
    pub converged: bool,
}

/// [`ellipsoid_ellipsoid_with`] reduced to what the engine records, and cheaper when the
/// warm-started Newton converges: the curvature tensors then come from the support Hessians the
/// iteration already has (the radii-of-curvature tensor of a convex surface is the Hessian of its
/// support function on the tangent plane; the gap's curvature tensor is the sum of the inverses,
/// whose eigenvalues are Johnson's A, B). Otherwise (fallback) the full solve runs.
pub fn ellipsoid_pair_lean(
    ei: &Ellipsoid,
    mi: &ShapeMatrices,
    ej: &Ellipsoid,
    mj: &ShapeMatrices,
    d: DVec3,
    warm: Option<DVec3>,
) -> LeanContact {
    ellipsoid_pair_lean_seeded(ei, mi, ej, mj, d, warm, None, 0.0)
}

/// Support values of two bodies along a unit normal n (from i to j): h_i(n), Q_i n, h_j(n), Q_j n
/// (Q n unused for a sphere), as a caller that has evaluated the support-distance bound along n
/// already has them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SupportSeed {
    pub normal: DVec3,
    pub hi: f64,
    pub qni: DVec3,
    pub hj: f64,
    pub qnj: DVec3,
    /// 1/h_i, 1/h_j (0 for a sphere).
    pub ihi: f64,
    pub ihj: f64,
}

impl SupportSeed {
    /// The support values of the two bodies along the unit `normal`.
    #[inline]
    pub fn of(mi: &ShapeMatrices, mj: &ShapeMatrices, normal: DVec3) -> Self {
        #[inline(always)]
        fn part(m: &ShapeMatrices, normal: DVec3) -> (f64, DVec3, f64) {
            match m.sphere {
                Some(r) => (r, DVec3::ZERO, 0.0),
                None => {
                    // 1/h = h · (1/h²): the square root and the division side by side.
                    let (h2, qn) = m.support_squared_and_q_mul(normal);
                    let h = h2.sqrt();
                    (h, qn, h * (1.0 / h2))
                }
            }
        }
        let ((hi, qni, ihi), (hj, qnj, ihj)) = (part(mi, normal), part(mj, normal));
        SupportSeed { normal, hi, qni, hj, qnj, ihi, ihj }
    }
}

/// [`ellipsoid_pair_lean`] started from `seed` (its normal is the warm start, used as given) when
/// given: the first evaluation of the iteration is taken from it. `normal_tolerance` [rad] > 0 lets
/// the Newton iteration stop where its next step would be at most that long (see `ascend_from`); 0
/// keeps the strict gradient criterion. The fallback solve is always strict.
#[allow(clippy::too_many_arguments)]
pub fn ellipsoid_pair_lean_seeded(
    ei: &Ellipsoid,
    mi: &ShapeMatrices,
    ej: &Ellipsoid,
    mj: &ShapeMatrices,
    d: DVec3,
    warm: Option<DVec3>,
    seed: Option<&SupportSeed>,
    normal_tolerance: f64,
) -> LeanContact {
    let full = |c: EllipsoidContact| LeanContact {
        touching: c.touching,
        gap: c.gap,
        normal: c.normal,
        lever_i: c.lever_i,
        relative_curvature: c.relative_curvature,
        surface_curvature: [c.curvature_i.gaussian().sqrt(), c.curvature_j.gaussian().sqrt()],
        iterations: c.iterations,
        fallback: c.fallback,
        converged: c.converged,
    };
    if ei.is_sphere() && ej.is_sphere() {
        return full(sphere_pair(ei, ej, d));
    }
    let bi = Body::with(mi, DVec3::ZERO);
    let bj = Body::with(mj, d);
    let scale = d.length() + ei.bounding_radius() + ej.bounding_radius();
    let first = match seed {
        Some(s) => {
            let part = |b: &Body, h: f64, qn: DVec3, ih: f64| match b.sphere {
                Some(r) => (r, r * s.normal, 0.0),
                None => (h, qn * ih, ih),
            };
            let e0 = eval_with(part(&bi, s.hi, s.qni, s.ihi), &bj, part(&bj, s.hj, s.qnj, s.ihj), s.normal);
            ascend_from(&bi, &bj, e0, 30, scale, normal_tolerance)
        }
        None => {
            let dl = d.length();
            let n0 = match warm {
                Some(w) if w.is_finite() && w.length_squared() > 0.0 => w.normalize(),
                _ if dl > 0.0 => d / dl,
                _ => ei.orientation * DVec3::Z,
            };
            ascend_from(&bi, &bj, eval(&bi, &bj, n0), 30, scale, normal_tolerance)
        }
    };
    let e = &first.e;
    // (In order, each point only if the ones before did not prove it.)
    #[inline(always)]
    fn common(bi: &Body, bj: &Body, p: DVec3) -> bool {
        bi.inside(p) && bj.inside(p)
    }
    let certified = e.g > 0.0
        || common(&bi, &bj, 0.5 * (e.xi + e.xj))
        || common(&bi, &bj, e.xi)
        || common(&bi, &bj, e.xj)
        || common(&bi, &bj, DVec3::ZERO)
        || common(&bi, &bj, d);
    let deep = e.g < -0.5 * ei.semi_axes.min_element().min(ej.semi_axes.min_element());
    match first.hess {
        Some((_, _, hi, hj)) if first.converged && certified && !deep => {
            // Curvature tensors K = R⁻¹ of the two 2×2 radii tensors (symmetric positive definite),
            // both inverse determinants from one division: 1/det_i = det_j / (det_i det_j).
            let det = |(a, b, c): (f64, f64, f64)| a * c - b * b;
            let (det_i, det_j) = (det(hi), det(hj));
            let p = 1.0 / (det_i * det_j);
            let (id_i, id_j) = (det_j * p, det_i * p);
            let adj = |(a, b, c): (f64, f64, f64), id: f64| (c * id, -b * id, a * id);
            let (ka, kb, kc) = adj(hi, id_i);
            let (la, lb, lc) = adj(hj, id_j);
            let rel = sym2_values(ka + la, kb + lb, kc + lc);
            LeanContact {
                touching: e.g <= 0.0,
                gap: e.g,
                normal: e.n,
                lever_i: e.xi + 0.5 * e.g * e.n,
                relative_curvature: rel,
                // √(det K) = √(1/det R).
                surface_curvature: [id_i.sqrt(), id_j.sqrt()],
                iterations: first.iterations,
                fallback: false,
                converged: true,
            }
        }
        _ => full(ellipsoid_ellipsoid_with(ei, mi, ej, mj, d, warm)),
    }
}

/// Perram–Wertheim contact function of two ellipsoids: max over λ ∈ [0, 1] of
/// F(λ) = λ(1−λ) dᵀ[(1−λ)Q_i + λQ_j]⁻¹d (d = c_j − c_i, Q = M⁻¹). The bodies overlap iff the
/// maximum is < 1. Returns (F_max, λ*, unit normal of i at the contact point x(λ*)).
pub fn perram_wertheim(ei: &Ellipsoid, ej: &Ellipsoid) -> (f64, f64, DVec3) {
    let d = ej.center - ei.center;
    let (qi, qj) = (ei.support_matrix(), ej.support_matrix());
    let f = |l: f64| -> (f64, DVec3) {
        let c = (1.0 - l) * qi + l * qj;
        let y = c.inverse() * d;
        (l * (1.0 - l) * d.dot(y), y)
    };
    // F is concave on [0, 1]: golden-section search.
    let gr = 0.5 * (5f64.sqrt() - 1.0);
    let (mut lo, mut hi) = (0.0, 1.0);
    let mut x1 = hi - gr * (hi - lo);
    let mut x2 = lo + gr * (hi - lo);
    let (mut f1, mut f2) = (f(x1).0, f(x2).0);
    for _ in 0..80 {
        if f1 < f2 {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + gr * (hi - lo);
            f2 = f(x2).0;
        } else {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - gr * (hi - lo);
            f1 = f(x1).0;
        }
    }
    let l = 0.5 * (lo + hi);
    let (fm, y) = f(l);
    // Contact point x − c_i = (1−λ) Q_i y; its normal for i is ∝ M_i (x − c_i) = (1−λ) y.
    let n = if y.length_squared() > 0.0 { y.normalize() } else { DVec3::Z };
    (fm, l, n)
}

/// Contact geometry of ellipsoids i and j (see the module notes), warm-started from `warm` (last
/// step's normal from i to j) when given, else from the centre-to-centre direction.
pub fn ellipsoid_ellipsoid(ei: &Ellipsoid, ej: &Ellipsoid, warm: Option<DVec3>) -> EllipsoidContact {
    ellipsoid_ellipsoid_branch(ei, ej, ej.center - ei.center, warm)
}

/// [`ellipsoid_ellipsoid`] with the branch vector d = x_j − x_i given (e.g. the minimum image in a
/// periodic box); `ej.center` is not used. The points returned are relative to `ei.center`
/// (`point_j` = `ei.center` + offset), so with the engine's branch vector the sphere limit is
/// `sphere_sphere` to the bit.
pub fn ellipsoid_ellipsoid_branch(ei: &Ellipsoid, ej: &Ellipsoid, d: DVec3, warm: Option<DVec3>) -> EllipsoidContact {
    ellipsoid_ellipsoid_with(ei, &ShapeMatrices::of(ei), ej, &ShapeMatrices::of(ej), d, warm)
}

/// [`ellipsoid_ellipsoid_branch`] with the bodies' matrices given (`mi` = `ShapeMatrices::of(ei)`,
/// likewise `mj`), as the narrowphase caches them per body.
pub fn ellipsoid_ellipsoid_with(
    ei: &Ellipsoid,
    mi: &ShapeMatrices,
    ej: &Ellipsoid,
    mj: &ShapeMatrices,
    d: DVec3,
    warm: Option<DVec3>,
) -> EllipsoidContact {
    if ei.is_sphere() && ej.is_sphere() {
        return sphere_pair(ei, ej, d);
    }
    let bi = Body::with(mi, DVec3::ZERO);
    let bj = Body::with(mj, d);
    let scale = d.length() + ei.bounding_radius() + ej.bounding_radius();
    let dl = d.length();
    let default_n = if dl > 0.0 { d / dl } else { ei.orientation * DVec3::Z };
    let n0 = match warm {
        Some(w) if w.is_finite() && w.length_squared() > 0.0 => w.normalize(),
        _ => default_n,
    };
    // A common interior point proves overlap: try the midpoint, the two surface points and the
    // two centres (deep overlaps of thin bodies fail the first ones).
    let certified = |e: &Eval| {
        e.g > 0.0 || [0.5 * (e.xi + e.xj), e.xi, e.xj, DVec3::ZERO, d].iter().any(|&p| bi.inside(p) && bj.inside(p))
    };
    let first = ascend(&bi, &bj, n0, 30, scale);
    let mut iterations = first.iterations;
    let mut best = first.e;
    let mut converged = first.converged;
    // A deep overlap (more than half the smaller semi-axis, beyond any DEM contact) can sit at a
    // local maximum of g that is not the global one (g is not concave there): search from all
    // starts too. It counts as a fallback only if the search finds a better answer.
    let deep = first.e.g < -0.5 * ei.semi_axes.min_element().min(ej.semi_axes.min_element());
    let mut fallback = !(first.converged && certified(&first.e));
    let mut touching = best.g <= 0.0;
    if fallback || deep {
        let (fpw, _, npw) = perram_wertheim(ei, ej);
        let (ri, rj) = (ei.rotation(), ej.rotation());
        let mut starts = vec![default_n, npw];
        for k in 0..3 {
            for s in [1.0, -1.0] {
                starts.push(s * ri.col(k));
                starts.push(s * rj.col(k));
            }
        }
        for s in starts {
            // A converged g > 0 is the global maximum (for g > 0 the superlevel sets of g on the
            // sphere are geodesically convex, so there is one such maximum): stop there.
            if converged && best.g > 0.0 {
                break;
            }
            let a = ascend(&bi, &bj, s, 60, scale);
            iterations += a.iterations;
            // Prefer converged answers; among those, the largest g (the global maximum).
            let better = match (a.converged, converged) {
                (true, false) => true,
                (false, true) => false,
                _ => a.e.g > best.g,
            };
            if better {
                // A deep overlap's first answer was a local maximum: the robust path mattered.
                fallback |= deep && a.e.g > best.g + 1e-9 * scale;
                best = a.e;
                converged = a.converged;
            }
        }
        touching = if best.g > 0.0 {
            false
        } else if certified(&best) {
            true
        } else {
            fpw < 1.0
        };
    }
    finish(ei, &bi, &bj, &best, touching, iterations, fallback, converged)
}

#[allow(clippy::too_many_arguments)]
pub(super) fn finish(
    ei: &Ellipsoid,
    bi: &Body,
    bj: &Body,
    e: &Eval,
    touching: bool,
    iterations: u32,
    fallback: bool,
    converged: bool,
) -> EllipsoidContact {
    let n = e.n;
    let curvature_i = bi.curvature(n, e.hi);
    let curvature_j = bj.curvature(-n, e.hj);
    let c = curvature_i.dirs[0].dot(curvature_j.dirs[0]).abs().min(1.0);
    let relative_curvature = johnson_cos(curvature_i.k, curvature_j.k, c);
    // Midway between the surface points along the common normal (x_j − x_i = g n at convergence).
    let lever_i = e.xi + 0.5 * e.g * n;
    EllipsoidContact {
        touching,
        gap: e.g,
        normal: n,
        point_i: ei.center + e.xi,
        point_j: ei.center + e.xj,
        contact_point: ei.center + lever_i,
        lever_i,
        curvature_i,
        curvature_j,
        cos_angle: c,
        relative_curvature,
        r_eff: 1.0 / (relative_curvature[0] * relative_curvature[1]).sqrt(),
        iterations,
        fallback,
        converged,
    }
}

/// Both bodies spheres: the formulas of `sphere_sphere`, exactly.
pub(super) fn sphere_pair(ei: &Ellipsoid, ej: &Ellipsoid, d: DVec3) -> EllipsoidContact {
    let (ri, rj) = (ei.semi_axes.x, ej.semi_axes.x);
    let dist = d.length();
    let n = if dist > 0.0 { d / dist } else { DVec3::Z };
    let gap = dist - ri - rj;
    let lever_i = (ri + 0.5 * gap) * n;
    let curvature_i = ei.curvature_for_normal(n);
    let curvature_j = ej.curvature_for_normal(-n);
    let k = 1.0 / (ri * rj / (ri + rj));
    EllipsoidContact {
        touching: gap < 0.0,
        gap,
        normal: n,
        point_i: ei.center + ri * n,
        point_j: ei.center + (d - rj * n),
        contact_point: ei.center + lever_i,
        lever_i,
        curvature_i,
        curvature_j,
        cos_angle: 1.0,
        relative_curvature: [k, k],
        r_eff: ri * rj / (ri + rj),
        iterations: 0,
        fallback: false,
        converged: true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_column_is_the_matrix_column_bit_for_bit() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for _ in 0..10_000 {
            let q = DQuat::from_xyzw(next(), next(), next(), next()).normalize();
            let m = DMat3::from_quat(q);
            for k in 0..3 {
                let (a, b) = (rotation_column(q, k), m.col(k));
                assert_eq!(a.to_array().map(f64::to_bits), b.to_array().map(f64::to_bits), "{q:?} column {k}");
            }
        }
    }
}

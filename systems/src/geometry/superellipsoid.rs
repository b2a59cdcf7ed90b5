//! The superellipsoid |x/a|ᵖ + |y/b|ᵖ + |z/c|ᵖ ≤ 1 (body frame, centre at the origin), with
//! semi-axes (a, b, c) [m] and one exponent 2 ≤ p ≤ 10: p = 2 is the ellipsoid, larger p a box with
//! rounded edges and corners (Barr, IEEE CG&A 1 (1981) 11; for DEM, Podlozhnyuk, Pirker & Kloss,
//! Comp. Part. Mech. 4 (2017) 101, whose "blockiness" is this p in all three directions).
//!
//! Everything a contact needs follows from the support function. With the dual exponent
//! q = p/(p − 1) ∈ (1, 2] (Hölder: the polar of the p-norm ball is the q-norm ball) and u_i = |a_i n_i|:
//! - support distance h(n) = (Σ u_iᵠ)^{1/q} (the q-norm of S n, S = diag(a, b, c));
//! - support point x_i = ∂h/∂n_i = a_i sign(n_i) (u_i/h)^{q−1}, on the surface because (q − 1) p = q;
//! - radii-of-curvature tensor, the Hessian of h (the derivative of the support map):
//!   ∂x_i/∂n_j = (q − 1)/h · [a_i² (u_i/h)^{q−2} δ_ij − x_i x_j] (at p = 2 the ellipsoid's
//!   (S² − x xᵀ)/|S n|; the radii of curvature are the eigenvalues of the Hessian of the support
//!   function on the tangent plane: Schneider, *Convex Bodies: the Brunn–Minkowski Theory*, 2nd ed.
//!   (2014) §2.5).
//!
//! For p > 2 the faces are flat at their centres: (u_i/h)^{q−2} = (|x_i|/a_i)^{2−p} is infinite on
//! the planes x_i = 0. The tensor caps that factor at [`RADIUS_CAP`] (see there), which keeps it
//! finite and well conditioned.
//!
//! Mass properties are Dirichlet integrals (∫ over Σ|x_i|ᵖ ≤ 1, x ≥ 0, of Π x_i^{α_i−1} equals
//! Π Γ(α_i/p) / (p³ Γ(1 + Σα_i/p))): V = 8abc Γ(1 + 1/p)³ / Γ(1 + 3/p) and ⟨x_i²⟩ = a_i² K with
//! K = Γ(3/p) Γ(1 + 3/p) / (Γ(1/p) Γ(1 + 5/p)) (K = 1/5 at p = 2).
//!
//! At p = 2 every method returns [`EllipsoidGeometry`]'s value, except the surface area, which is
//! this file's quadrature (accurate to 1e-10) where the ellipsoid gives Thomsen's approximation.

use std::f64::consts::{FRAC_PI_2, PI};
use std::sync::OnceLock;

use glam::DVec3;

use super::convex::{ConvexShape, Drawing, EllipsoidGeometry};

/// The cap on the factor (u_i/h)^{q−2} = (|x_i|/a_i)^{2−p} of the radii-of-curvature tensor (a floor
/// u_i/h ≥ RADIUS_CAP^{1/(q−2)} = 1e6^{−(p−1)/(p−2)}). The exact factor grows without bound towards
/// the face centre line x_i = 0 and is infinite on it (a zero principal curvature), where t ᵀ D t
/// would give ∞ · 0 = NaN. The cap makes the radius along axis i at most 1e6 (q − 1) a_i²/h (at least
/// 1e5 times the size for p ≤ 10: flat for any contact) and keeps the tensor well conditioned: its
/// finite eigenvalues, computed in any tangent basis, lose at most 6 of the 16 digits. It changes
/// the tensor only for normals within u_i/h < 1e6^{−(p−1)/(p−2)} of the plane n_i = 0 (1e-18 at
/// p = 2.5, 1e-9 at p = 4, 2e-7 at p = 10), whose support points lie within
/// 1e6^{−1/(p−2)} a_i of the face centre line (1e-12 a_i at p = 2.5, 1e-3 a_i at p = 4, 0.18 a_i at
/// p = 10, where the exact radius already exceeds the cap).
pub const RADIUS_CAP: f64 = 1e6;

/// The largest exponent a scenario or packing file may give. The geometry holds to p = 10, but the
/// common-normal solve (`convex_contact`) stalls near the flat face centres of boxier shapes: of 200
/// near face-to-face pairs, 199 converge at p = 4 and 90 at p = 8, whose contact points along the
/// face are then not resolved (`cargo test --release -p thermobed-systems --test superellipsoid --
/// --nocapture`).
pub const MAX_EXPONENT: f64 = 4.0;

/// Gauss–Legendre points per angle of [`SuperellipsoidGeometry::surface_area`].
pub const AREA_POINTS: usize = 24;

/// A superellipsoid |x/a|ᵖ + |y/b|ᵖ + |z/c|ᵖ ≤ 1 with semi-axes (a, b, c) [m] along the body axes and
/// exponent p (2 ≤ p ≤ 10). Drawn as the ellipsoid with the same semi-axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SuperellipsoidGeometry {
    /// (a, b, c) [m].
    pub semi_axes: DVec3,
    /// p (dimensionless), 2 ≤ p ≤ 10.
    pub exponent: f64,
}

impl SuperellipsoidGeometry {
    /// The same shape as an ellipsoid when p = 2 exactly.
    fn as_ellipsoid(&self) -> Option<EllipsoidGeometry> {
        (self.exponent == 2.0).then_some(EllipsoidGeometry(self.semi_axes))
    }

    /// Dual exponent q = p/(p − 1).
    fn dual(&self) -> f64 {
        self.exponent / (self.exponent - 1.0)
    }

    /// The support distance h(n) [m], the ratios w_i = u_i/h and the support point x [m] of the
    /// normal `n` (any length > 0; the support map is 0-homogeneous, h 1-homogeneous).
    fn support_parts(&self, n: DVec3) -> (f64, DVec3, DVec3) {
        let q = self.dual();
        let u = (self.semi_axes * n).abs();
        let m = u.max_element();
        if m == 0.0 {
            return (0.0, DVec3::ZERO, DVec3::ZERO);
        }
        let r = u / m;
        let sum = r.x.powf(q) + r.y.powf(q) + r.z.powf(q);
        let norm = sum.powf(1.0 / q);
        let h = m * norm;
        let w = r / norm;
        let e = q - 1.0;
        let x = self.semi_axes * n.signum() * DVec3::new(w.x.powf(e), w.y.powf(e), w.z.powf(e));
        // signum(±0) is ±1, but w = 0 there gives x_i = 0.
        (h, w, x)
    }

    /// The gauge N(x) = (Σ |x_i/a_i|ᵖ)^{1/p} (a norm; the surface is N = 1) and its gradient [1/m].
    fn gauge(&self, x: DVec3) -> (f64, DVec3) {
        let p = self.exponent;
        let z = x / self.semi_axes;
        let za = z.abs();
        let m = za.max_element();
        if m == 0.0 {
            return (0.0, DVec3::ZERO);
        }
        let y = za / m;
        let yp1 = DVec3::new(y.x.powf(p - 1.0), y.y.powf(p - 1.0), y.z.powf(p - 1.0));
        let sum = (yp1 * y).element_sum();
        let norm = sum.powf(1.0 / p);
        // ∂N/∂x_i = sign(x_i) |z_i|^{p−1} / N^{p−1} / a_i = sign(x_i) y_i^{p−1} / S^{(p−1)/p} / a_i.
        let grad = z.signum() * yp1 / (norm.powf(p - 1.0)) / self.semi_axes;
        (m * norm, grad)
    }

    /// The smallest eigenvalue of the radii-of-curvature tensor at the normal `n` [m].
    fn smallest_radius(&self, n: DVec3) -> f64 {
        let (t1, t2) = n.any_orthonormal_pair();
        let (c11, c12, c22) = self.radii_of_curvature(n, t1, t2);
        0.5 * (c11 + c22) - (0.25 * (c11 - c22).powi(2) + c12 * c12).sqrt()
    }

    /// Surface area [m²] by `n` × `n` Gauss–Legendre points on each of the three patches of one
    /// octant (see [`ConvexShape::surface_area`]).
    pub fn surface_area_quadrature(&self, n: usize) -> f64 {
        let p = self.exponent;
        // Lengths in units of the largest semi-axis.
        let l = self.semi_axes.max_element();
        let a = self.semi_axes / l;
        let rule = gauss_legendre_01(n);
        // Sidi's sin² map s = ψ(τ) = τ − sin(2πτ)/(2π), ψ'(τ) = 1 − cos(2πτ); per node: (s, weight,
        // sᵖ, s^{p−1}).
        let nodes: Vec<(f64, f64, f64, f64)> = rule
            .iter()
            .map(|&(t, w)| {
                let s = t - (2.0 * PI * t).sin() / (2.0 * PI);
                let sp1 = s.powf(p - 1.0);
                (s, w * (1.0 - (2.0 * PI * t).cos()), sp1 * s, sp1)
            })
            .collect();
        let inv2 = 1.0 / (a * a);
        let mut sum = 0.0;
        for &(_, ws, sp, sp1) in &nodes {
            let mut row = 0.0;
            for &(_, wt, tp, tp1) in &nodes {
                let rho = (1.0 + sp + tp).powf(-(p + 2.0) / p);
                let (s2, t2) = (sp1 * sp1, tp1 * tp1);
                // Patch k: the face whose outward axis is k, (s, t) along the next two axes.
                let g = (inv2.x + s2 * inv2.y + t2 * inv2.z).sqrt()
                    + (inv2.y + s2 * inv2.z + t2 * inv2.x).sqrt()
                    + (inv2.z + s2 * inv2.x + t2 * inv2.y).sqrt();
                row += wt * rho * g;
            }
            sum += ws * row;
        }
        8.0 * a.x * a.y * a.z * sum * l * l
    }
}

/// Gauss–Legendre points and weights on [0, 1] (cached for [`AREA_POINTS`]).
fn gauss_legendre_01(n: usize) -> std::borrow::Cow<'static, [(f64, f64)]> {
    let make =
        |n| crate::heat::gas_gap::gauss_legendre(n).into_iter().map(|(x, w)| (0.5 * (x + 1.0), 0.5 * w)).collect();
    if n == AREA_POINTS {
        static T: OnceLock<Vec<(f64, f64)>> = OnceLock::new();
        std::borrow::Cow::Borrowed(T.get_or_init(|| make(AREA_POINTS)))
    } else {
        std::borrow::Cow::Owned(make(n))
    }
}

impl ConvexShape for SuperellipsoidGeometry {
    /// V = 8abc Γ(1 + 1/p)³ / Γ(1 + 3/p) [m³].
    fn volume(&self) -> f64 {
        if let Some(e) = self.as_ellipsoid() {
            return e.volume();
        }
        let p = self.exponent;
        let s = self.semi_axes;
        8.0 * s.x * s.y * s.z * libm::tgamma(1.0 + 1.0 / p).powi(3) / libm::tgamma(1.0 + 3.0 / p)
    }
    /// ((b² + c²) K, (a² + c²) K, (a² + b²) K) [m²], K = Γ(3/p) Γ(1 + 3/p) / (Γ(1/p) Γ(1 + 5/p)).
    fn inertia_per_mass(&self) -> DVec3 {
        if let Some(e) = self.as_ellipsoid() {
            return e.inertia_per_mass();
        }
        let p = self.exponent;
        let k =
            libm::tgamma(3.0 / p) * libm::tgamma(1.0 + 3.0 / p) / (libm::tgamma(1.0 / p) * libm::tgamma(1.0 + 5.0 / p));
        let s2 = self.semi_axes * self.semi_axes;
        DVec3::new(s2.y + s2.z, s2.x + s2.z, s2.x + s2.y) * k
    }
    /// The largest |x| on the surface [m]. With y_i = |x_i/a_i|ᵖ on the simplex Σ y_i = 1, |x|² =
    /// Σ a_i² y_i^{2/p} is concave for p > 2 and its maximum (Lagrange) has y_i ∝ a_i^s,
    /// s = 2p/(p − 2), which gives |x|max = (Σ a_iˢ)^{1/s} (the s-norm of the semi-axes; the largest
    /// semi-axis at p = 2).
    fn bounding_radius(&self) -> f64 {
        let a = self.semi_axes;
        let m = a.max_element();
        if self.exponent == 2.0 {
            return m;
        }
        let s = 2.0 * self.exponent / (self.exponent - 2.0);
        if !s.is_finite() {
            return m;
        }
        let r = a / m;
        m * (r.x.powf(s) + r.y.powf(s) + r.z.powf(s)).powf(1.0 / s)
    }
    /// (3V/4π)^{1/3} [m].
    fn equivalent_radius(&self) -> f64 {
        if let Some(e) = self.as_ellipsoid() {
            return e.equivalent_radius();
        }
        (3.0 * self.volume() / (4.0 * PI)).cbrt()
    }
    /// Surface area [m²] (no closed form). In units z = x/a the surface is the unit p-ball; one
    /// octant is three patches, the projections onto it of the faces of the unit cube (as the faces
    /// of a cube-sphere): on the face of axis 1, z = ρ (1, s, t), ρ = (1 + sᵖ + tᵖ)^{−1/p},
    /// (s, t) ∈ [0, 1]². Then ∂z/∂s × ∂z/∂t = ρ^{p+2} (1, s^{p−1}, t^{p−1}), and with x = S z,
    /// (S u) × (S v) = abc S⁻¹ (u × v), so
    /// dA = abc (1 + sᵖ + tᵖ)^{−(p+2)/p} (1/a² + s^{2p−2}/b² + t^{2p−2}/c²)^{1/2} ds dt
    /// (axes permuted cyclically on the other two patches). The integrand behaves as a power of s
    /// and t at 0 (non-integer p) and varies fast near s, t = 1 (the rounded edges, for large p), so
    /// each variable is mapped by Sidi's sin² transformation s = τ − sin(2πτ)/(2π) (Sidi, Numerical
    /// Integration IV, 1993), which clusters the points at both ends, before [`AREA_POINTS`]-point
    /// Gauss–Legendre: 576 points, one power each. Relative error below 1e-7 for 2 ≤ p ≤ 10 and
    /// axis ratios up to 3 (the tests). At p = 2 this is the exact ellipsoid area, not
    /// [`EllipsoidGeometry`]'s Thomsen approximation.
    fn surface_area(&self) -> f64 {
        self.surface_area_quadrature(AREA_POINTS)
    }
    /// The smallest eigenvalue of the radii-of-curvature tensor over all normals [m] (no closed form
    /// for p > 2): the normals of one octant (the shape has the three mirror symmetries) on a
    /// 24 × 24 grid of polar angles, then Nelder–Mead on the best three grid points.
    fn min_curvature_radius(&self) -> f64 {
        if let Some(e) = self.as_ellipsoid() {
            return e.min_curvature_radius();
        }
        let f = |th: f64, ph: f64| {
            let (th, ph) = (th.clamp(0.0, FRAC_PI_2), ph.clamp(0.0, FRAC_PI_2));
            let (st, ct) = th.sin_cos();
            let (sp, cp) = ph.sin_cos();
            self.smallest_radius(DVec3::new(st * cp, st * sp, ct))
        };
        const G: usize = 24;
        let step = FRAC_PI_2 / (G - 1) as f64;
        let mut grid: Vec<(f64, f64, f64)> = Vec::with_capacity(G * G);
        for i in 0..G {
            for j in 0..G {
                let (th, ph) = (i as f64 * step, j as f64 * step);
                grid.push((f(th, ph), th, ph));
            }
        }
        grid.sort_by(|x, y| x.0.total_cmp(&y.0));
        let mut best = grid[0].0;
        for &(_, th, ph) in grid.iter().take(3) {
            best = best.min(nelder_mead_2d(&f, [th, ph], 0.5 * step, 400));
        }
        best
    }
    /// At p = 2 the ellipsoid's (b c / a at the tip of the shortest axis a); for p > 2 the face
    /// centres are flat (R₁ = R₂ = ∞): `f64::INFINITY` (callers cap it).
    fn max_contact_radius(&self) -> f64 {
        match self.as_ellipsoid() {
            Some(e) => e.max_contact_radius(),
            None => f64::INFINITY,
        }
    }
    /// The smallest semi-axis [m] (h(n) = |S n|_q ≥ |S n|₂ ≥ min a_i for q ≤ 2).
    fn min_half_width(&self) -> f64 {
        self.semi_axes.min_element()
    }
    /// x_i = a_i sign(n_i) (|a_i n_i| / h)^{q−1}, h = (Σ |a_i n_i|^q)^{1/q}, q = p/(p − 1) [m].
    fn support(&self, n: DVec3) -> DVec3 {
        if let Some(e) = self.as_ellipsoid() {
            return e.support(n);
        }
        self.support_parts(n).2
    }
    /// D_ij = (q − 1)/h · [a_i² (u_i/h)^{q−2} δ_ij − x_i x_j] in the tangent basis:
    /// (t1ᵀ D t1, t1ᵀ D t2, t2ᵀ D t2) [m], with (u_i/h)^{q−2} capped at [`RADIUS_CAP`].
    fn radii_of_curvature(&self, n: DVec3, t1: DVec3, t2: DVec3) -> (f64, f64, f64) {
        if let Some(e) = self.as_ellipsoid() {
            return e.radii_of_curvature(n, t1, t2);
        }
        let q = self.dual();
        let (h, w, x) = self.support_parts(n);
        let f = |w: f64| w.powf(q - 2.0).min(RADIUS_CAP);
        let s2 = self.semi_axes * self.semi_axes;
        let diag = s2 * DVec3::new(f(w.x), f(w.y), f(w.z));
        let k = (q - 1.0) / h;
        let c = |u: DVec3, v: DVec3| k * ((diag * u).dot(v) - x.dot(u) * x.dot(v));
        (c(t1, t1), c(t1, t2), c(t2, t2))
    }
    /// First root t ≥ 0 of f(t) = N(o + t u) − 1, N the gauge (a norm, so f is convex). From
    /// outside (f(0) > 0) Newton's method from t = 0 increases monotonically to the first root (the
    /// tangent of a convex function lies below it), and a slope f′ ≥ 0 before reaching it means a
    /// miss; from inside, Newton from a point beyond the bounding sphere decreases monotonically to
    /// the exit.
    fn ray_intersection(&self, origin: DVec3, dir: DVec3) -> Option<f64> {
        if let Some(e) = self.as_ellipsoid() {
            return e.ray_intersection(origin, dir);
        }
        if dir.length_squared() == 0.0 {
            return None;
        }
        let scale = self.semi_axes.length();
        let f = |t: f64| {
            let (n, g) = self.gauge(origin + t * dir);
            (n - 1.0, g.dot(dir))
        };
        let (f0, _) = f(0.0);
        let inside = f0 <= 0.0;
        let mut t = if inside { origin.length() + 1.01 * scale } else { 0.0 };
        for _ in 0..200 {
            let (ft, dft) = f(t);
            if ft == 0.0 {
                break;
            }
            if !inside && dft >= 0.0 {
                return None;
            }
            let dt = -ft / dft;
            t += dt;
            if dt.abs() <= 1e-15 * (t.abs() + scale) {
                break;
            }
        }
        if inside {
            Some(t.max(0.0))
        } else {
            Some(t)
        }
    }
    /// The ellipsoid with the same semi-axes (the recorder has no superellipsoid archetype).
    fn drawing(&self) -> Drawing {
        Drawing::Ellipsoid { half_size: self.semi_axes }
    }
}

/// The minimum of `f` over the plane by the Nelder–Mead simplex (reflection 1, expansion 2,
/// contraction ½, shrink ½), from `x0` with a simplex of size `size`, at most `iters` steps.
fn nelder_mead_2d(f: &impl Fn(f64, f64) -> f64, x0: [f64; 2], size: f64, iters: usize) -> f64 {
    let eval = |x: [f64; 2]| f(x[0], x[1]);
    let mut s = [x0, [x0[0] + size, x0[1]], [x0[0], x0[1] + size]];
    let mut v = s.map(eval);
    for _ in 0..iters {
        let mut idx = [0, 1, 2];
        idx.sort_by(|&i, &j| v[i].total_cmp(&v[j]));
        let (b, m, w) = (idx[0], idx[1], idx[2]);
        let spread = (v[w] - v[b]).abs();
        if spread <= 1e-13 * v[b].abs() && (s[w][0] - s[b][0]).abs().max((s[w][1] - s[b][1]).abs()) < 1e-10 {
            break;
        }
        let c = [0.5 * (s[b][0] + s[m][0]), 0.5 * (s[b][1] + s[m][1])];
        let at = |k: f64| [c[0] + k * (s[w][0] - c[0]), c[1] + k * (s[w][1] - c[1])];
        let r = at(-1.0);
        let fr = eval(r);
        if fr < v[b] {
            let e = at(-2.0);
            let fe = eval(e);
            if fe < fr {
                (s[w], v[w]) = (e, fe);
            } else {
                (s[w], v[w]) = (r, fr);
            }
        } else if fr < v[m] {
            (s[w], v[w]) = (r, fr);
        } else {
            let k = if fr < v[w] { -0.5 } else { 0.5 };
            let cpt = at(k);
            let fc = eval(cpt);
            if fc < v[w].min(fr) {
                (s[w], v[w]) = (cpt, fc);
            } else {
                for i in [m, w] {
                    s[i] = [0.5 * (s[i][0] + s[b][0]), 0.5 * (s[i][1] + s[b][1])];
                    v[i] = eval(s[i]);
                }
            }
        }
    }
    v.into_iter().fold(f64::INFINITY, f64::min)
}

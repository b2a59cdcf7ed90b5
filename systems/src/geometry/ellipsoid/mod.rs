//! Ellipsoid geometry and contact detection.
//!
//! An ellipsoid is its centre, a body→world orientation R and semi-axes D = diag(a, b, c) in the
//! body frame. In world coordinates, with p = x − centre:
//!
//! * shape matrix M = R D⁻² Rᵀ: the surface is pᵀ M p = 1 (implicit function f = pᵀMp − 1);
//! * support matrix Q = M⁻¹ = R D² Rᵀ: the support function is H(n) = max over the body of p·n
//!   = √(nᵀQn), reached at the surface point p(n) = Q n / H(n), whose outward normal is n;
//! * the shape operator at p(n), in the tangent plane of n, is S = H(n) · P M P (P = I − nnᵀ):
//!   its eigenvalues are the principal curvatures (positive: convex).
//!
//! ## Ellipsoid–ellipsoid: the common normal as a maximisation over the normal
//!
//! For a unit direction n (from i to j) let x_i = c_i + Q_i n/H_i(n) (the point of i with outward
//! normal n) and x_j = c_j − Q_j n/H_j(n) (the point of j with outward normal −n), and
//! g(n) = n·(x_j − x_i) = n·d − H_i(n) − H_j(n), d = c_j − c_i.
//! The gradient of g on the unit sphere is the part of x_j − x_i perpendicular to n, so its
//! stationary points are exactly the common-normal pairs (n_i = −n_j ∥ x_j − x_i). Its maximum is
//! the signed distance of the two bodies: the surface gap when they are apart (a positive g(n)
//! means the plane of normal n separates them) and minus the penetration depth (the minimum
//! translation distance, along n) when they overlap. The Riemannian Hessian is
//! −(C_i + C_j) − g I, where C = ∇²H restricted to the tangent plane is the tensor of principal
//! *radii* at the support point: negative definite whenever the bodies are apart or overlap less
//! than the smaller sum of radii, so Newton converges quadratically and a line search on g makes
//! every step an ascent. Two unknowns (the tangent components of the normal), warm-started from
//! the previous normal.
//!
//! The touching/not answer is certified: g(n) > 0 is a separating plane; a common interior point
//! (the midpoint of x_i and x_j, either surface point or either centre) proves overlap. A solve
//! that does not converge, or whose answer is not certified, falls back to damped Newton from 14 starts (the branch vector, the body axes
//! of both, the Perram–Wertheim normal) keeping the best g, and settles touching/not by the
//! Perram–Wertheim contact function if still needed. No NaN is possible: H > 0 always and every
//! normal is renormalised.

use glam::{DMat3, DQuat, DVec3};

use super::PairGeometry;
use crate::walls::Wall;

pub mod batch;
mod pair;
pub use batch::{EllipsoidBatch, GeneralBatch, LaneForm, LaneStatus, Matrices, ProlateBatch, PROLATE_BATCH};
pub use pair::*;

/// An ellipsoid: centre, body→world orientation and semi-axes (a, b, c) along the body x, y, z.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ellipsoid {
    pub center: DVec3,
    /// Body → world rotation (unit quaternion).
    pub orientation: DQuat,
    /// Semi-axes (a, b, c) [m], all > 0.
    pub semi_axes: DVec3,
}

/// Principal curvatures at a surface point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PrincipalCurvatures {
    /// Outward unit normal.
    pub normal: DVec3,
    /// Principal curvatures [1/m], ascending (`k[0] ≤ k[1]`), positive for the convex surface.
    pub k: [f64; 2],
    /// Unit principal directions (tangent, orthogonal), `dirs[m]` belonging to `k[m]`.
    pub dirs: [DVec3; 2],
}

impl PrincipalCurvatures {
    /// Gaussian curvature k₀k₁.
    pub fn gaussian(&self) -> f64 {
        self.k[0] * self.k[1]
    }
    /// Mean curvature (k₀ + k₁)/2.
    pub fn mean(&self) -> f64 {
        0.5 * (self.k[0] + self.k[1])
    }
}

impl Ellipsoid {
    pub fn new(center: DVec3, orientation: DQuat, semi_axes: DVec3) -> Self {
        Self { center, orientation, semi_axes }
    }

    /// A sphere of radius `r` as an ellipsoid.
    pub fn sphere(center: DVec3, r: f64) -> Self {
        Self { center, orientation: DQuat::IDENTITY, semi_axes: DVec3::splat(r) }
    }

    /// All three semi-axes equal (exactly): the sphere paths are taken.
    #[inline]
    pub fn is_sphere(&self) -> bool {
        self.semi_axes.x == self.semi_axes.y && self.semi_axes.y == self.semi_axes.z
    }

    /// Body → world rotation matrix R.
    #[inline]
    pub fn rotation(&self) -> DMat3 {
        DMat3::from_quat(self.orientation)
    }

    /// M = R D⁻² Rᵀ: the surface is (x − c)ᵀ M (x − c) = 1.
    #[inline]
    pub fn shape_matrix(&self) -> DMat3 {
        let r = self.rotation();
        let s = self.semi_axes;
        r * DMat3::from_diagonal(DVec3::new(1.0 / (s.x * s.x), 1.0 / (s.y * s.y), 1.0 / (s.z * s.z))) * r.transpose()
    }

    /// Q = M⁻¹ = R D² Rᵀ: the support function is √(nᵀQn).
    #[inline]
    pub fn support_matrix(&self) -> DMat3 {
        let r = self.rotation();
        r * DMat3::from_diagonal(self.semi_axes * self.semi_axes) * r.transpose()
    }

    /// Implicit function f(x) = (x − c)ᵀ M (x − c) − 1 (< 0 inside, 0 on, > 0 outside), evaluated
    /// in the body frame.
    #[inline]
    pub fn implicit(&self, x: DVec3) -> f64 {
        let p = self.orientation.inverse() * (x - self.center);
        let q = p / self.semi_axes;
        q.length_squared() - 1.0
    }

    /// Outward unit normal at a surface point `x` (the normalised gradient of the implicit
    /// function; defined off the surface too, for the level set through `x`).
    pub fn normal_at(&self, x: DVec3) -> DVec3 {
        let p = self.orientation.inverse() * (x - self.center);
        let s2 = self.semi_axes * self.semi_axes;
        let g = p / s2;
        let n = self.orientation * g;
        let l = n.length();
        if l > 0.0 {
            n / l
        } else {
            self.orientation * DVec3::X
        }
    }

    /// Support function H(n) = max over the body of (x − c)·n for a unit `n`.
    #[inline]
    pub fn support_distance(&self, n: DVec3) -> f64 {
        if self.is_sphere() {
            return self.semi_axes.x;
        }
        let nb = self.orientation.inverse() * n;
        (nb * self.semi_axes).length()
    }

    /// The surface point whose outward normal is the unit vector `n` (support map n ↦ x).
    pub fn point_with_normal(&self, n: DVec3) -> DVec3 {
        if self.is_sphere() {
            return self.center + self.semi_axes.x * n;
        }
        let nb = self.orientation.inverse() * n;
        let dn = nb * self.semi_axes;
        let h = dn.length();
        self.center + self.orientation * (dn * self.semi_axes / h)
    }

    /// Principal curvatures and directions at the surface point with outward unit normal `n`.
    pub fn curvature_for_normal(&self, n: DVec3) -> PrincipalCurvatures {
        let (t1, t2) = n.any_orthonormal_pair();
        if self.is_sphere() {
            let k = 1.0 / self.semi_axes.x;
            return PrincipalCurvatures { normal: n, k: [k, k], dirs: [t1, t2] };
        }
        // S = H · Tᵀ M T, in the body frame.
        let inv = self.orientation.inverse();
        let (nb, b1, b2) = (inv * n, inv * t1, inv * t2);
        let s = self.semi_axes;
        let h = (nb * s).length();
        let ia = DVec3::new(1.0 / (s.x * s.x), 1.0 / (s.y * s.y), 1.0 / (s.z * s.z));
        let s11 = h * (b1 * b1).dot(ia);
        let s12 = h * (b1 * b2).dot(ia);
        let s22 = h * (b2 * b2).dot(ia);
        let (k, c, sn) = sym2_eigen(s11, s12, s22);
        // Eigenvector of the larger eigenvalue, (cos φ, sin φ) in the basis (t1, t2).
        let e_max = c * t1 + sn * t2;
        let e_min = -sn * t1 + c * t2;
        PrincipalCurvatures { normal: n, k, dirs: [e_min, e_max] }
    }

    /// Principal curvatures and directions at the surface point `x` (closed form from the shape
    /// operator of the quadric; `x` is taken on the level set through it).
    pub fn curvature_at(&self, x: DVec3) -> PrincipalCurvatures {
        // The normal of the level set through x is that of the surface point with the same
        // normal; for x on the surface (to round-off) that is x itself.
        self.curvature_for_normal(self.normal_at(x))
    }

    /// Volume 4/3 π a b c.
    pub fn volume(&self) -> f64 {
        4.0 / 3.0 * std::f64::consts::PI * self.semi_axes.x * self.semi_axes.y * self.semi_axes.z
    }

    /// Radius of the smallest centred bounding sphere (the largest semi-axis).
    pub fn bounding_radius(&self) -> f64 {
        self.semi_axes.max_element()
    }
}

/// `v` normalised, for a `v` whose length is already close to 1 (a Newton step of a unit normal, a
/// single-precision unit normal): then 1/|v| = (1 + e)^(-1/2) ≈ 1 − e/2 + 3e²/8, e = |v|² − 1, whose
/// truncation error 5|e|³/16 < 3e-19 for |e| < 1e-6 is below round-off (no square root, no
/// division); otherwise `v.normalize()`.
#[inline(always)]
pub fn normalize_near_unit(v: DVec3) -> DVec3 {
    let e = v.length_squared() - 1.0;
    if e.abs() < 1e-6 {
        v * (1.0 - 0.5 * e + 0.375 * (e * e))
    } else {
        v.normalize()
    }
}

/// √(x² + y²) without `f64::hypot` (a slow libm call; the arguments here are well scaled).
#[inline]
fn norm2(x: f64, y: f64) -> f64 {
    (x * x + y * y).sqrt()
}

/// Eigenvalues, ascending, of the symmetric 2×2 matrix [[s11, s12], [s12, s22]].
#[inline]
fn sym2_values(s11: f64, s12: f64, s22: f64) -> [f64; 2] {
    let m = 0.5 * (s11 + s22);
    let r = norm2(0.5 * (s11 - s22), s12);
    [m - r, m + r]
}

/// Eigen-decomposition of the symmetric 2×2 matrix [[s11, s12], [s12, s22]]: the eigenvalues
/// ascending and (cos φ, sin φ) of the unit eigenvector of the larger one (no trigonometry: the
/// better conditioned of the two rows of A − λI; (1, 0) when the eigenvalues coincide).
#[inline]
fn sym2_eigen(s11: f64, s12: f64, s22: f64) -> ([f64; 2], f64, f64) {
    let k = sym2_values(s11, s12, s22);
    let h = 0.5 * (s11 - s22);
    // Eigenvector of the larger eigenvalue: (r + h, s12) or (s12, r − h), r = √(h² + s12²).
    let r = norm2(h, s12);
    let (x, y) = if h >= 0.0 { (r + h, s12) } else { (s12, r - h) };
    let l = norm2(x, y);
    if l > 0.0 {
        (k, x / l, y / l)
    } else {
        (k, 1.0, 0.0)
    }
}

/// Relative curvatures (k₁, k₂) of the gap between two convex surfaces touching with a common
/// tangent plane, by Johnson's formula (Contact Mechanics §4.1; PHYSICS.md §2): principal
/// curvatures `ki`, `kj` of the two surfaces and the angle θ between the directions of `ki[0]`
/// and `kj[0]`. Returns A·2 and B·2 (ascending): h ≈ gap + (k₁x² + k₂y²)/2.
pub fn johnson_relative_curvature(ki: [f64; 2], kj: [f64; 2], theta: f64) -> [f64; 2] {
    johnson_cos(ki, kj, theta.cos())
}

/// [`johnson_relative_curvature`] from cos θ.
#[inline]
fn johnson_cos(ki: [f64; 2], kj: [f64; 2], ct: f64) -> [f64; 2] {
    let sum = ki[0] + ki[1] + kj[0] + kj[1];
    let di = ki[0] - ki[1];
    let dj = kj[0] - kj[1];
    // di² + dj² + 2 di dj cos 2θ written as a sum of non-negative terms (di dj ≥ 0 with the
    // curvatures ascending), accurate where the two eigenvalues meet.
    let d2 = (di - dj) * (di - dj) + 4.0 * di * dj * ct * ct;
    let diff = d2.max(0.0).sqrt();
    [0.5 * (sum - diff), 0.5 * (sum + diff)]
}

/// Ellipsoid–plane contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneContact {
    /// Signed gap [m] between the plane and the deepest point (negative: overlap).
    pub gap: f64,
    /// Unit normal from the ellipsoid to the plane (= −plane normal), as in `sphere_wall`.
    pub normal: DVec3,
    /// The ellipsoid's deepest point (outward normal = `normal`).
    pub surface_point: DVec3,
    /// Contact point: midway between the deepest point and the plane.
    pub contact_point: DVec3,
    /// Contact point − centre.
    pub lever: DVec3,
    /// Principal curvatures of the ellipsoid at the deepest point.
    pub curvature: PrincipalCurvatures,
    /// Relative curvatures of the gap (the plane is flat: those of the ellipsoid).
    pub relative_curvature: [f64; 2],
    /// 1/√(k₁k₂), uncapped.
    pub r_eff: f64,
}

impl PlaneContact {
    /// The engine's pair record; `r_eff` capped at `r_eff_cap`.
    pub fn pair_geometry(&self, r_eff_cap: f64) -> PairGeometry {
        PairGeometry {
            normal: self.normal,
            gap: self.gap,
            lever_i: self.lever,
            r_eff: self.r_eff.min(r_eff_cap),
            relative_curvature: self.relative_curvature,
            surface_curvature: [self.curvature.gaussian().sqrt(), 0.0],
        }
    }
}

/// Contact of an ellipsoid with the plane through `point` of unit normal `normal` (pointing to the
/// side where the ellipsoid is meant to be). Exact: the deepest point is the one with outward
/// normal −`normal`.
pub fn ellipsoid_plane(e: &Ellipsoid, point: DVec3, normal: DVec3) -> PlaneContact {
    let out = -normal;
    let h = e.support_distance(out);
    let gap = (e.center - point).dot(normal) - h;
    let offset = if e.is_sphere() { h * out } else { e.point_with_normal(out) - e.center };
    let lever = if e.is_sphere() { (h + 0.5 * gap) * out } else { offset + 0.5 * gap * out };
    let curvature = e.curvature_for_normal(out);
    let relative_curvature = curvature.k;
    PlaneContact {
        gap,
        normal: out,
        surface_point: e.center + offset,
        contact_point: e.center + lever,
        lever,
        curvature,
        relative_curvature,
        r_eff: if e.is_sphere() { h } else { 1.0 / (relative_curvature[0] * relative_curvature[1]).sqrt() },
    }
}

/// [`ellipsoid_plane`] for a domain wall.
pub fn ellipsoid_wall(e: &Ellipsoid, wall: &Wall) -> PlaneContact {
    ellipsoid_plane(e, wall.point, wall.normal)
}

/// Ellipsoid–ellipsoid contact geometry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EllipsoidContact {
    /// The bodies overlap (certified: a common interior point or the Perram–Wertheim function).
    pub touching: bool,
    /// Signed separation along `normal` [m]: the surface gap when apart (> 0), minus the
    /// penetration depth (minimum translation distance) when overlapping (< 0).
    pub gap: f64,
    /// Unit common normal from i to j (outward normal of i at `point_i`, inward of j at `point_j`).
    pub normal: DVec3,
    /// Surface point of i (outward normal `normal`).
    pub point_i: DVec3,
    /// Surface point of j (outward normal −`normal`). point_j − point_i = gap · normal.
    pub point_j: DVec3,
    /// Midway between the two surface points.
    pub contact_point: DVec3,
    /// contact_point − centre of i.
    pub lever_i: DVec3,
    pub curvature_i: PrincipalCurvatures,
    pub curvature_j: PrincipalCurvatures,
    /// cos θ, θ ∈ [0, π/2] the angle between the principal directions of the smaller curvatures of
    /// i and j.
    pub cos_angle: f64,
    /// Relative curvatures (k₁, k₂) of the gap, ascending (Johnson's formula).
    pub relative_curvature: [f64; 2],
    /// 1/√(k₁k₂), uncapped.
    pub r_eff: f64,
    /// Newton iterations used (all starts, the fallback included).
    pub iterations: u32,
    /// The primary warm-started solve did not converge to a certified answer and the fallback ran.
    pub fallback: bool,
    /// The final answer is a converged stationary point (gradient below tolerance).
    pub converged: bool,
}

impl EllipsoidContact {
    /// The engine's pair record; `r_eff` capped at `r_eff_cap`.
    pub fn pair_geometry(&self, r_eff_cap: f64) -> PairGeometry {
        PairGeometry {
            normal: self.normal,
            gap: self.gap,
            lever_i: self.lever_i,
            r_eff: self.r_eff.min(r_eff_cap),
            relative_curvature: self.relative_curvature,
            surface_curvature: [self.curvature_i.gaussian().sqrt(), self.curvature_j.gaussian().sqrt()],
        }
    }
}

//! One door for particle shapes: the convex-shape interface.
//!
//! Every particle shape implements [`ConvexShape`] in its body frame (centre at the origin): the
//! mass properties (volume, inertia, area, equivalent and bounding radii), the curvature bounds that
//! set the time step, the support map and its radii of curvature (what a contact needs), a ray
//! intersection, and how the recorder draws it. `crate::shape::Shape` reaches the implementations
//! through one table, the macro `each_shape!` in `shape.rs`: adding a shape is one geometry file
//! implementing the trait, one `Shape` variant and its line in that table (docs/shapes.md gives
//! the steps). This file depends on no shape but the two it defines.
//!
//! [`convex_contact`] is the narrowphase of any two convex shapes through the interface alone: the
//! common normal that maximises the support-function separation g(n) = n·d − h_i(n) − h_j(−n)
//! (PHYSICS.md §2), by Newton's method on the unit sphere with the radii of curvature as the
//! Hessian. Pairs of spheres and of ellipsoids keep their closed-form and specialised paths
//! (`narrowphase::pair_geometry`); every other pair takes this one.

use glam::{DQuat, DVec3};

/// How the recorder draws a shape (rerun archetypes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Drawing {
    /// An ellipsoid with these half sizes along the body axes (a sphere: all equal).
    Ellipsoid { half_size: DVec3 },
}

/// A convex particle shape in its body frame (centre of mass at the origin). Lengths in metres.
pub trait ConvexShape {
    /// Volume [m³].
    fn volume(&self) -> f64;
    /// Principal moments of inertia divided by the mass [m²], body axes.
    fn inertia_per_mass(&self) -> DVec3;
    /// Radius of the smallest centred sphere that contains the shape [m].
    fn bounding_radius(&self) -> f64;
    /// Radius of the sphere of equal volume [m].
    fn equivalent_radius(&self) -> f64;
    /// Surface area [m²].
    fn surface_area(&self) -> f64;
    /// Smallest radius of curvature anywhere on the surface [m] (the contact time scale).
    fn min_curvature_radius(&self) -> f64;
    /// Largest Gaussian radius of curvature √(R₁R₂) on the surface [m] (the stiffest Hertz
    /// contact against a flat wall).
    fn max_contact_radius(&self) -> f64;
    /// Half the smallest width [m] (the Rayleigh wave time).
    fn min_half_width(&self) -> f64;
    /// The surface point whose outward unit normal is `n` (body frame) [m].
    fn support(&self, n: DVec3) -> DVec3;
    /// The radii-of-curvature tensor at the support point of `n` (the derivative of the support
    /// point with respect to the normal), in the tangent basis (t1, t2) of `n`: (C₁₁, C₁₂, C₂₂) [m].
    fn radii_of_curvature(&self, n: DVec3, t1: DVec3, t2: DVec3) -> (f64, f64, f64);
    /// Distance t ≥ 0 along the unit direction `dir` from `origin` to the first surface point
    /// (body frame); `None` if the ray misses. From inside, the exit point.
    fn ray_intersection(&self, origin: DVec3, dir: DVec3) -> Option<f64>;
    /// How the recorder draws it.
    fn drawing(&self) -> Drawing;
}

/// A sphere of radius `r`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SphereGeometry(pub f64);

/// An ellipsoid with semi-axes (a, b, c) along the body x, y, z axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EllipsoidGeometry(pub DVec3);

impl ConvexShape for SphereGeometry {
    fn volume(&self) -> f64 {
        4.0 / 3.0 * std::f64::consts::PI * self.0.powi(3)
    }
    fn inertia_per_mass(&self) -> DVec3 {
        DVec3::splat(0.4 * self.0 * self.0)
    }
    fn bounding_radius(&self) -> f64 {
        self.0
    }
    fn equivalent_radius(&self) -> f64 {
        self.0
    }
    fn surface_area(&self) -> f64 {
        4.0 * std::f64::consts::PI * self.0 * self.0
    }
    fn min_curvature_radius(&self) -> f64 {
        self.0
    }
    fn max_contact_radius(&self) -> f64 {
        self.0
    }
    fn min_half_width(&self) -> f64 {
        self.0
    }
    fn support(&self, n: DVec3) -> DVec3 {
        self.0 * n
    }
    fn radii_of_curvature(&self, _n: DVec3, _t1: DVec3, _t2: DVec3) -> (f64, f64, f64) {
        (self.0, 0.0, self.0)
    }
    fn ray_intersection(&self, origin: DVec3, dir: DVec3) -> Option<f64> {
        quadric_ray(origin, dir, DVec3::splat(self.0))
    }
    fn drawing(&self) -> Drawing {
        Drawing::Ellipsoid { half_size: DVec3::splat(self.0) }
    }
}

impl ConvexShape for EllipsoidGeometry {
    fn volume(&self) -> f64 {
        let s = self.0;
        // Equal axes: the sphere formula exactly (the sphere limit is bit for bit).
        if s.x == s.y && s.y == s.z {
            return SphereGeometry(s.x).volume();
        }
        4.0 / 3.0 * std::f64::consts::PI * s.x * s.y * s.z
    }
    fn inertia_per_mass(&self) -> DVec3 {
        let s = self.0;
        if s.x == s.y && s.y == s.z {
            return SphereGeometry(s.x).inertia_per_mass();
        }
        let (a2, b2, c2) = (s.x * s.x, s.y * s.y, s.z * s.z);
        DVec3::new(b2 + c2, a2 + c2, a2 + b2) * 0.2
    }
    fn bounding_radius(&self) -> f64 {
        self.0.max_element()
    }
    fn equivalent_radius(&self) -> f64 {
        let s = self.0;
        if s.x == s.y && s.y == s.z {
            return s.x;
        }
        (s.x * s.y * s.z).cbrt()
    }
    /// Knud Thomsen's approximation (p = 1.6075, within 0.75 % for spheroids of α 0.2–5).
    fn surface_area(&self) -> f64 {
        let s = self.0;
        crate::heat::radiation::ellipsoid_area_thomsen(s.x, s.y, s.z)
    }
    fn min_curvature_radius(&self) -> f64 {
        let s = self.0;
        // At the tip of axis k the principal radii are (other axis)² / (axis k).
        let r = [s.y * s.y / s.x, s.z * s.z / s.x, s.x * s.x / s.y, s.z * s.z / s.y, s.x * s.x / s.z, s.y * s.y / s.z];
        r.into_iter().fold(f64::INFINITY, f64::min)
    }
    /// At the tip of the shortest axis: (product of the other two axes) / that axis.
    fn max_contact_radius(&self) -> f64 {
        let s = self.0;
        (s.y * s.z / s.x).max(s.x * s.z / s.y).max(s.x * s.y / s.z)
    }
    fn min_half_width(&self) -> f64 {
        self.0.min_element()
    }
    /// x(n) = S² n / |S n|, S = diag(a, b, c).
    fn support(&self, n: DVec3) -> DVec3 {
        let s = self.0;
        s * s * n / (s * n).length()
    }
    /// dx/dn = (S² − x xᵀ) / |S n| on the tangent plane.
    fn radii_of_curvature(&self, n: DVec3, t1: DVec3, t2: DVec3) -> (f64, f64, f64) {
        let s = self.0;
        let h = (s * n).length();
        let x = s * s * n / h;
        let c = |u: DVec3, v: DVec3| ((s * s * u).dot(v) - x.dot(u) * x.dot(v)) / h;
        (c(t1, t1), c(t1, t2), c(t2, t2))
    }
    fn ray_intersection(&self, origin: DVec3, dir: DVec3) -> Option<f64> {
        quadric_ray(origin, dir, self.0)
    }
    fn drawing(&self) -> Drawing {
        Drawing::Ellipsoid { half_size: self.0 }
    }
}

/// First t ≥ 0 with |(o + t u) / s| = 1 (the exit point from inside).
fn quadric_ray(o: DVec3, u: DVec3, s: DVec3) -> Option<f64> {
    let (oo, uu) = (o / s, u / s);
    let a = uu.length_squared();
    let b = oo.dot(uu);
    let c = oo.length_squared() - 1.0;
    let disc = b * b - a * c;
    if a <= 0.0 || disc < 0.0 {
        return None;
    }
    let r = disc.sqrt();
    let (t0, t1) = ((-b - r) / a, (-b + r) / a);
    if t0 >= 0.0 {
        Some(t0)
    } else if t1 >= 0.0 {
        Some(t1)
    } else {
        None
    }
}

/// A body placed in the world: a shape, its orientation (body to world) and its centre.
#[derive(Clone, Copy)]
pub struct Placed<'a> {
    pub shape: &'a dyn ConvexShape,
    pub orientation: DQuat,
    pub center: DVec3,
}

impl Placed<'_> {
    /// World support point of the world normal `n`, relative to the centre.
    pub fn support(&self, n: DVec3) -> DVec3 {
        self.orientation * self.shape.support(self.orientation.inverse() * n)
    }
    /// Radii-of-curvature tensor at the support point of the world normal `n`, world tangents.
    fn radii(&self, n: DVec3, t1: DVec3, t2: DVec3) -> (f64, f64, f64) {
        let q = self.orientation.inverse();
        self.shape.radii_of_curvature(q * n, q * t1, q * t2)
    }
}

/// The contact of two convex bodies along their common normal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConvexContact {
    /// Unit common normal from i to j.
    pub normal: DVec3,
    /// Signed separation along the normal [m]: the gap (> 0) or minus the overlap (< 0).
    pub gap: f64,
    /// Surface points of i and j relative to the centre of i [m]; point_j − point_i = gap · normal.
    pub point_i: DVec3,
    pub point_j: DVec3,
    /// 1/√(det K) of the relative curvature K = C_i⁻¹ + C_j⁻¹ of the gap [m] (Hertz's R*).
    pub r_eff: f64,
    /// Principal values of K, ascending [1/m].
    pub relative_curvature: [f64; 2],
    /// √(Gaussian curvature) = 1/√(det C) of surface i and of surface j [1/m] (0 for a plane).
    pub surface_curvature: [f64; 2],
    pub iterations: u32,
    /// The tangential gradient reached 1e-12 of the pair's size.
    pub converged: bool,
}

/// Common-normal contact of two convex bodies through [`ConvexShape`] alone: Newton's method for
/// the maximum of g(n) = n·d − h_i(n) − h_j(−n) on the unit sphere (Riemannian Hessian
/// −(C_i + C_j) − g I), from `start` (for example last step's normal) or the centre line, with a
/// Levenberg shift where the Hessian is not negative definite and halving of a step that lowers g.
/// Valid for strictly convex bodies that are apart or overlap by less than their smallest radius
/// of curvature (a DEM contact). It stops where the tangential gradient is at round-off (1e-12 of
/// the pair's size); [`convex_contact_with`] may stop earlier.
pub fn convex_contact(i: &Placed, j: &Placed, start: Option<DVec3>) -> ConvexContact {
    convex_contact_with(i, j, start, 0.0)
}

/// [`convex_contact`] that also stops where the Hessian is negative definite without a shift and
/// the next Newton step s would turn the normal by at most `normal_tolerance` [rad] and raise the
/// separation by at most 1e-14 of the pair's size (the Newton decrement ½ ∇g·s, the first-order
/// distance to the maximum): the gap is then within about that of the separation and the normal
/// within the tolerance (the narrowphase passes `contact.normal_tolerance`). The step is not taken;
/// the support points then differ by the gap along the normal plus the tangential gradient ∇g.
/// `normal_tolerance` = 0 keeps the round-off criterion alone.
pub fn convex_contact_with(i: &Placed, j: &Placed, start: Option<DVec3>, normal_tolerance: f64) -> ConvexContact {
    let d = j.center - i.center;
    let scale = d.length() + i.shape.bounding_radius() + j.shape.bounding_radius();
    let tol = 1e-12 * scale;
    let mut n = match start {
        Some(s) if s.length_squared() > 0.0 => s.normalize(),
        _ if d.length_squared() > 0.0 => d.normalize(),
        _ => DVec3::Z,
    };
    let eval = |n: DVec3| {
        let (xi, xj) = (i.support(n), d + j.support(-n));
        (n.dot(xj - xi), xi, xj)
    };
    let (mut g, mut xi, mut xj) = eval(n);
    let mut iterations = 0;
    let mut converged = false;
    while iterations < 100 {
        let (t1, t2) = n.any_orthonormal_pair();
        let r = xj - xi;
        let (g1, g2) = (r.dot(t1), r.dot(t2));
        if (g1 * g1 + g2 * g2).sqrt() <= tol {
            converged = true;
            break;
        }
        iterations += 1;
        let (a1, b1, c1) = i.radii(n, t1, t2);
        let (a2, b2, c2) = j.radii(-n, t1, t2);
        // Minus the Hessian: C_i + C_j + g I, made positive definite if it is not.
        let (mut h11, h12, mut h22) = (a1 + a2 + g, b1 + b2, c1 + c2 + g);
        let lam_min = 0.5 * (h11 + h22) - (0.25 * (h11 - h22).powi(2) + h12 * h12).sqrt();
        let shifted = lam_min <= 1e-9 * scale;
        if shifted {
            let shift = 1e-3 * scale - lam_min.min(0.0);
            h11 += shift;
            h22 += shift;
        }
        let det = h11 * h22 - h12 * h12;
        let (mut s1, mut s2) = ((h22 * g1 - h12 * g2) / det, (h11 * g2 - h12 * g1) / det);
        if normal_tolerance > 0.0
            && !shifted
            && s1 * s1 + s2 * s2 <= normal_tolerance * normal_tolerance
            && 0.5 * (g1 * s1 + g2 * s2) <= 1e-14 * scale
        {
            converged = true;
            break;
        }
        loop {
            let m = (n + s1 * t1 + s2 * t2).normalize();
            let (gm, xim, xjm) = eval(m);
            if gm >= g - 1e-15 * scale || (s1 * s1 + s2 * s2) < 1e-30 {
                n = m;
                (g, xi, xj) = (gm, xim, xjm);
                break;
            }
            s1 *= 0.5;
            s2 *= 0.5;
        }
    }
    let (t1, t2) = n.any_orthonormal_pair();
    let (a1, b1, c1) = i.radii(n, t1, t2);
    let (a2, b2, c2) = j.radii(-n, t1, t2);
    let inv = |a: f64, b: f64, c: f64| {
        let det = a * c - b * b;
        (c / det, -b / det, a / det)
    };
    let (p1, q1, r1) = inv(a1, b1, c1);
    let (p2, q2, r2) = inv(a2, b2, c2);
    let (k11, k12, k22) = (p1 + p2, q1 + q2, r1 + r2);
    let r_eff = 1.0 / (k11 * k22 - k12 * k12).sqrt();
    ConvexContact {
        normal: n,
        gap: g,
        point_i: xi,
        point_j: xj,
        r_eff,
        relative_curvature: eigenvalues_2x2(k11, k12, k22),
        surface_curvature: [(p1 * r1 - q1 * q1).max(0.0).sqrt(), (p2 * r2 - q2 * q2).max(0.0).sqrt()],
        iterations,
        converged,
    }
}

/// Eigenvalues of the symmetric 2×2 matrix ((a, b), (b, c)), ascending.
fn eigenvalues_2x2(a: f64, b: f64, c: f64) -> [f64; 2] {
    let m = 0.5 * (a + c);
    let r = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    [m - r, m + r]
}

/// Contact of a convex body with the plane through `point` of unit normal `normal` (pointing to the
/// side where the body is meant to be), through [`ConvexShape`] alone. Exact: the deepest point is
/// the support point of −`normal`. In the result the plane is body j: `normal` is −`normal` (from
/// the body to the plane), `point_i` the body's surface point and `point_j` = `point_i` + gap ·
/// normal, both relative to the body's centre; the relative curvature is the body's own (C⁻¹), and
/// `r_eff` = √(det C).
pub fn convex_plane_contact(body: &Placed, point: DVec3, normal: DVec3) -> ConvexContact {
    let out = -normal;
    let x = body.support(out);
    let gap = (body.center - point).dot(normal) - out.dot(x);
    let (t1, t2) = out.any_orthonormal_pair();
    let (a, b, c) = body.radii(out, t1, t2);
    let det = a * c - b * b;
    let (p, q, r) = (c / det, -b / det, a / det);
    ConvexContact {
        normal: out,
        gap,
        point_i: x,
        point_j: x + gap * out,
        r_eff: det.sqrt(),
        relative_curvature: eigenvalues_2x2(p, q, r),
        surface_curvature: [(1.0 / det).sqrt(), 0.0],
        iterations: 0,
        converged: true,
    }
}

/// The conformance check a shape implementation must pass (the shape recipe's test, docs/shapes.md),
/// through the interface alone, on `n` quasi-random directions:
/// - the support point of n lies on the surface with outward normal n: a ray from x + L n along
///   −n hits at L, and no other support point lies beyond x along n;
/// - the radii of curvature equal the derivative of the support map (central differences at two
///   steps, Richardson-extrapolated), except at directions where the two steps disagree by more
///   than the tolerance (the support map is not differentiable there at the step's scale: a zero
///   curvature, as at the flat face centres of a superellipsoid), which may be at most 1 % of them;
/// - volume, inertia and the equivalent radius match the integrals over directions of the ray
///   distance from the centre (r³/3 and r⁵/5 per unit solid angle);
/// - the bounding radius bounds every support point, and the drawing's half sizes are positive.
///
/// Returns the first failure, with its numbers.
pub fn check_convex_shape(shape: &dyn ConvexShape, n_dirs: usize) -> Result<(), String> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let dirs: Vec<DVec3> = (0..n_dirs)
        .map(|k| {
            let z = 1.0 - (2.0 * k as f64 + 1.0) / n_dirs as f64;
            let rho = (1.0 - z * z).sqrt();
            let phi = golden * k as f64;
            DVec3::new(rho * phi.cos(), rho * phi.sin(), z)
        })
        .collect();
    let size = shape.bounding_radius();
    let supports: Vec<DVec3> = dirs.iter().map(|&n| shape.support(n)).collect();
    let mut not_differentiable = 0;
    for (k, (&n, &x)) in dirs.iter().zip(&supports).enumerate() {
        if x.length() > size * (1.0 + 1e-12) {
            return Err(format!(
                "support point {k} at {:e} m from the centre, beyond the bounding radius {size:e}",
                x.length()
            ));
        }
        let l = 2.0 * size;
        match shape.ray_intersection(x + l * n, -n) {
            Some(t) if (t - l).abs() <= 1e-9 * size => {}
            hit => {
                return Err(format!("a ray along −n onto the support point of n = {n} hits at {hit:?}, expected {l:e}"))
            }
        }
        let h = n.dot(x);
        if let Some(m) = supports.iter().position(|y| n.dot(*y) > h + 1e-12 * size) {
            return Err(format!("the support point of direction {m} lies beyond that of n = {n} along n"));
        }
        let (t1, t2) = n.any_orthonormal_pair();
        let (c11, c12, c22) = shape.radii_of_curvature(n, t1, t2);
        let fd = |e: f64| {
            let dx = |t: DVec3| {
                (shape.support((n + e * t).normalize()) - shape.support((n - e * t).normalize())) / (2.0 * e)
            };
            let (d1, d2) = (dx(t1), dx(t2));
            [d1.dot(t1), 0.5 * (d1.dot(t2) + d2.dot(t1)), d2.dot(t2)]
        };
        // Central differences at steps e and e/2 and their Richardson extrapolation (error O(e⁴)).
        let (f1, f2) = (fd(1e-5), fd(0.5e-5));
        let rich = [0, 1, 2].map(|k| (4.0 * f2[k] - f1[k]) / 3.0);
        let tol = 1e-5 * size.max(c11.abs()).max(c22.abs());
        let spread = (0..3).map(|k| (f2[k] - f1[k]).abs()).fold(0.0, f64::max);
        if spread > tol {
            // The two steps disagree: the support map is not differentiable at this scale (a zero
            // curvature, i.e. an infinite radius, as at the centre of a flat face), so no finite
            // difference can test the radii here.
            not_differentiable += 1;
            continue;
        }
        let err = (rich[0] - c11).abs().max((rich[1] - c12).abs()).max((rich[2] - c22).abs());
        if err > tol {
            return Err(format!(
                "radii of curvature at n = {n}: ({c11:e}, {c12:e}, {c22:e}), from the support map ({:e}, {:e}, {:e})",
                rich[0], rich[1], rich[2]
            ));
        }
    }
    if not_differentiable * 100 > n_dirs {
        return Err(format!(
            "the support map is not differentiable (by finite differences) at {not_differentiable} of {n_dirs} directions"
        ));
    }
    // Integrals over directions (the shape is star-shaped from its centre, being convex around it).
    let w = 4.0 * std::f64::consts::PI / n_dirs as f64;
    let (mut v, mut j) = (0.0, DVec3::ZERO);
    for &u in &dirs {
        let Some(r) = shape.ray_intersection(DVec3::ZERO, u) else {
            return Err(format!("a ray from the centre along {u} does not leave the shape"));
        };
        v += w * r.powi(3) / 3.0;
        let u2 = u * u;
        j += w * r.powi(5) / 5.0 * DVec3::new(u2.y + u2.z, u2.x + u2.z, u2.x + u2.y);
    }
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    let tol = 20.0 / n_dirs as f64; // the quadrature's error
    if rel(v, shape.volume()) > tol {
        return Err(format!("volume {:e} m³, the ray integral gives {v:e}", shape.volume()));
    }
    let ipm = shape.inertia_per_mass();
    for (a, b) in [(ipm.x, j.x / v), (ipm.y, j.y / v), (ipm.z, j.z / v)] {
        if rel(a, b) > tol {
            return Err(format!("inertia per mass {ipm} m², the ray integral gives {}", j / v));
        }
    }
    let r_eq = (3.0 * shape.volume() / (4.0 * std::f64::consts::PI)).cbrt();
    if rel(shape.equivalent_radius(), r_eq) > 1e-12 {
        return Err(format!("equivalent radius {:e} m, from the volume {r_eq:e}", shape.equivalent_radius()));
    }
    let Drawing::Ellipsoid { half_size } = shape.drawing();
    if half_size.min_element() <= 0.0 {
        return Err(format!("drawing half sizes {half_size} must be positive"));
    }
    Ok(())
}

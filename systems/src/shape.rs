//! Particle shapes. `Shape` is an enum so that every particle shares one ECS table; each variant's
//! geometry is a [`ConvexShape`] implementation (`crate::geometry`), reached through the dispatch
//! table `each_shape!` at the end of this file.

use bevy_ecs::prelude::*;
use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::geometry::convex::{ConvexShape, Drawing, EllipsoidGeometry, SphereGeometry};
use crate::geometry::superellipsoid::SuperellipsoidGeometry;

/// Geometry of a particle in its body frame.
#[derive(Component, Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Shape {
    /// A sphere of the given radius [m].
    Sphere { radius: f64 },
    /// An ellipsoid with semi-axes (a, b, c) [m] along the body x, y, z axes.
    Ellipsoid { semi_axes: DVec3 },
    /// A superellipsoid |x/a|^p + |y/b|^p + |z/c|^p ≤ 1 with semi-axes (a, b, c) [m] along the body
    /// x, y, z axes and exponent p, 2 ≤ p ≤ 4 in scenarios [-] (2: the ellipsoid; larger: more box-like, with
    /// rounded edges). It goes through the generic convex-shape paths only
    /// ([`crate::geometry::superellipsoid`]).
    /// The exponent is kept in single precision, so that a `Shape` stays 32 bytes like the others
    /// (the geometry takes it as the f64 of that value).
    Superellipsoid { semi_axes: DVec3, exponent: f32 },
}

// Every pair loop reads shapes: keep them at four words.
const _: () = assert!(std::mem::size_of::<Shape>() == 32);

impl Shape {
    // The shape's properties come from its `ConvexShape` implementation, through the dispatch
    // table `each_shape!` below; these are shorthands so that callers need not import the trait.

    /// Volume [m³].
    pub fn volume(&self) -> f64 {
        ConvexShape::volume(self)
    }

    /// Principal moments of inertia divided by the mass [m²], body frame.
    pub fn inertia_per_mass(&self) -> DVec3 {
        ConvexShape::inertia_per_mass(self)
    }

    /// Radius of the smallest centred sphere that contains the shape [m].
    pub fn bounding_radius(&self) -> f64 {
        ConvexShape::bounding_radius(self)
    }

    /// Radius of the sphere of equal volume [m].
    pub fn equivalent_radius(&self) -> f64 {
        ConvexShape::equivalent_radius(self)
    }

    /// Smallest radius of curvature anywhere on the surface [m] (sets the contact time scale).
    pub fn min_curvature_radius(&self) -> f64 {
        ConvexShape::min_curvature_radius(self)
    }

    /// Half the smallest width [m] (the smallest semi-axis; the radius for a sphere): sets the
    /// Rayleigh wave time.
    pub fn min_semi_axis(&self) -> f64 {
        ConvexShape::min_half_width(self)
    }

    /// Largest Gaussian radius of curvature √(R₁R₂) anywhere on the surface [m]: the stiffest Hertz
    /// contact against a flat wall.
    pub fn max_contact_radius(&self) -> f64 {
        ConvexShape::max_contact_radius(self)
    }

    /// Mobility factors (f_n, f_t) of a contact on this body: the largest, over surface points r
    /// with outward normal n and tangents t, of 1 + m (r×n)ᵀ I⁻¹ (r×n) and 1 + m (r×t)ᵀ I⁻¹ (r×t)
    /// (body frame). A contact force along that direction accelerates the contact point f/m times
    /// faster than it would a point mass, which shortens the stable step. Spheres: exactly (1, 3.5);
    /// other shapes: sampled on 2,000 normals × 12 tangents (a few per cent below the true maximum at
    /// worst, which the safety factor of the automatic step covers).
    pub fn mobility_factors(&self) -> (f64, f64) {
        if self.is_sphere() {
            return (1.0, 3.5);
        }
        let ipm = self.inertia_per_mass();
        let w = |v: DVec3| (v * v / ipm).element_sum();
        let n_dirs = 2000;
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        let (mut f_n, mut f_t) = (1.0f64, 1.0f64);
        for k in 0..n_dirs {
            let z = 1.0 - (2.0 * k as f64 + 1.0) / n_dirs as f64;
            let rho = (1.0 - z * z).sqrt();
            let phi = golden * k as f64;
            let n = DVec3::new(rho * phi.cos(), rho * phi.sin(), z);
            // The surface point of outward normal n.
            let r = ConvexShape::support(self, n);
            f_n = f_n.max(1.0 + w(r.cross(n)));
            let (t1, t2) = n.any_orthonormal_pair();
            for m in 0..12 {
                let a = std::f64::consts::PI * m as f64 / 12.0;
                f_t = f_t.max(1.0 + w(r.cross(a.cos() * t1 + a.sin() * t2)));
            }
        }
        (f_n, f_t)
    }

    /// Surface area [m²]: exact for spheres, Knud Thomsen's approximation (p = 1.6075, within 0.75 %
    /// for spheroids of α 0.2–5) for ellipsoids.
    pub fn surface_area(&self) -> f64 {
        ConvexShape::surface_area(self)
    }

    /// The sphere radius, or `None` for other shapes.
    pub fn sphere_radius(&self) -> Option<f64> {
        match *self {
            Shape::Sphere { radius } => Some(radius),
            _ => None,
        }
    }

    pub fn is_sphere(&self) -> bool {
        matches!(self, Shape::Sphere { .. })
    }

    /// The shape with every length multiplied by `f`.
    pub fn scaled(&self, f: f64) -> Shape {
        match *self {
            Shape::Sphere { radius } => Shape::Sphere { radius: radius * f },
            Shape::Ellipsoid { semi_axes } => Shape::Ellipsoid { semi_axes: semi_axes * f },
            Shape::Superellipsoid { semi_axes, exponent } => {
                Shape::Superellipsoid { semi_axes: semi_axes * f, exponent }
            }
        }
    }

    /// A sphere or an ellipsoid: the shapes with the specialised ellipsoid paths (narrowphase
    /// solver, gas-gap surface forms). Other shapes take the generic [`ConvexShape`] paths.
    pub fn is_quadric(&self) -> bool {
        matches!(self, Shape::Sphere { .. } | Shape::Ellipsoid { .. })
    }

    /// The shape up to size, for grouping particles of one kind: `None` for a sphere; else the
    /// semi-axes over the largest one and the exponent (2 for an ellipsoid), each times
    /// `resolution` and rounded.
    pub fn proportions(&self, resolution: f64) -> Option<[i64; 4]> {
        let (a, p) = match *self {
            Shape::Sphere { .. } => return None,
            Shape::Ellipsoid { semi_axes } => (semi_axes, 2.0),
            Shape::Superellipsoid { semi_axes, exponent } => (semi_axes, exponent as f64),
        };
        let m = a.max_element();
        let r = |x: f64| (x * resolution).round() as i64;
        Some([r(a.x / m), r(a.y / m), r(a.z / m), r(p)])
    }
}

/// The dispatch table: `each_shape!(shape, g => expr)` evaluates `expr` with `g` bound to the
/// shape's [`ConvexShape`] implementation. A new shape adds its line here.
macro_rules! each_shape {
    ($shape:expr, $g:ident => $e:expr) => {
        match *$shape {
            Shape::Sphere { radius } => {
                let $g = SphereGeometry(radius);
                $e
            }
            Shape::Ellipsoid { semi_axes } => {
                let $g = EllipsoidGeometry(semi_axes);
                $e
            }
            Shape::Superellipsoid { semi_axes, exponent } => {
                let $g = SuperellipsoidGeometry { semi_axes, exponent: exponent as f64 };
                $e
            }
        }
    };
}

impl ConvexShape for Shape {
    fn volume(&self) -> f64 {
        each_shape!(self, g => g.volume())
    }
    fn inertia_per_mass(&self) -> DVec3 {
        each_shape!(self, g => g.inertia_per_mass())
    }
    fn bounding_radius(&self) -> f64 {
        each_shape!(self, g => g.bounding_radius())
    }
    fn equivalent_radius(&self) -> f64 {
        each_shape!(self, g => g.equivalent_radius())
    }
    fn surface_area(&self) -> f64 {
        each_shape!(self, g => g.surface_area())
    }
    fn min_curvature_radius(&self) -> f64 {
        each_shape!(self, g => g.min_curvature_radius())
    }
    fn max_contact_radius(&self) -> f64 {
        each_shape!(self, g => g.max_contact_radius())
    }
    fn min_half_width(&self) -> f64 {
        each_shape!(self, g => g.min_half_width())
    }
    fn support(&self, n: DVec3) -> DVec3 {
        each_shape!(self, g => g.support(n))
    }
    fn radii_of_curvature(&self, n: DVec3, t1: DVec3, t2: DVec3) -> (f64, f64, f64) {
        each_shape!(self, g => g.radii_of_curvature(n, t1, t2))
    }
    fn ray_intersection(&self, origin: DVec3, dir: DVec3) -> Option<f64> {
        each_shape!(self, g => g.ray_intersection(origin, dir))
    }
    fn drawing(&self) -> Drawing {
        each_shape!(self, g => g.drawing())
    }
}

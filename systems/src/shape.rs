//! Particle shapes. `Shape` is an enum so that spheres and ellipsoids share one ECS table.

use bevy_ecs::prelude::*;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Geometry of a particle in its body frame.
#[derive(Component, Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Shape {
    /// A sphere of the given radius [m].
    Sphere { radius: f64 },
    /// An ellipsoid with semi-axes (a, b, c) [m] along the body x, y, z axes.
    Ellipsoid { semi_axes: DVec3 },
}

impl Shape {
    /// Volume [m³].
    pub fn volume(&self) -> f64 {
        match *self {
            Shape::Sphere { radius } => 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3),
            // Equal axes: the sphere formula exactly (the sphere limit is bit for bit).
            Shape::Ellipsoid { semi_axes: s } if s.x == s.y && s.y == s.z => Shape::Sphere { radius: s.x }.volume(),
            Shape::Ellipsoid { semi_axes: s } => 4.0 / 3.0 * std::f64::consts::PI * s.x * s.y * s.z,
        }
    }

    /// Principal moments of inertia divided by the mass [m²], body frame.
    pub fn inertia_per_mass(&self) -> DVec3 {
        match *self {
            Shape::Sphere { radius } => DVec3::splat(0.4 * radius * radius),
            Shape::Ellipsoid { semi_axes: s } if s.x == s.y && s.y == s.z => {
                Shape::Sphere { radius: s.x }.inertia_per_mass()
            }
            Shape::Ellipsoid { semi_axes: s } => {
                let (a2, b2, c2) = (s.x * s.x, s.y * s.y, s.z * s.z);
                DVec3::new(b2 + c2, a2 + c2, a2 + b2) * 0.2
            }
        }
    }

    /// Radius of the smallest centred sphere that contains the shape [m].
    pub fn bounding_radius(&self) -> f64 {
        match *self {
            Shape::Sphere { radius } => radius,
            Shape::Ellipsoid { semi_axes: s } => s.max_element(),
        }
    }

    /// Radius of the sphere of equal volume [m].
    pub fn equivalent_radius(&self) -> f64 {
        match *self {
            Shape::Sphere { radius } => radius,
            Shape::Ellipsoid { semi_axes: s } if s.x == s.y && s.y == s.z => s.x,
            Shape::Ellipsoid { semi_axes: s } => (s.x * s.y * s.z).cbrt(),
        }
    }

    /// Smallest radius of curvature anywhere on the surface [m] (sets the contact time scale).
    pub fn min_curvature_radius(&self) -> f64 {
        match *self {
            Shape::Sphere { radius } => radius,
            Shape::Ellipsoid { semi_axes: s } => {
                // At the tip of axis k the principal radii are (other axis)² / (axis k).
                let r = [
                    s.y * s.y / s.x,
                    s.z * s.z / s.x,
                    s.x * s.x / s.y,
                    s.z * s.z / s.y,
                    s.x * s.x / s.z,
                    s.y * s.y / s.z,
                ];
                r.into_iter().fold(f64::INFINITY, f64::min)
            }
        }
    }

    /// Smallest semi-axis [m] (the radius for a sphere): sets the Rayleigh wave time.
    pub fn min_semi_axis(&self) -> f64 {
        match *self {
            Shape::Sphere { radius } => radius,
            Shape::Ellipsoid { semi_axes: s } => s.min_element(),
        }
    }

    /// Largest Gaussian radius of curvature √(R₁R₂) anywhere on the surface [m]: the stiffest Hertz
    /// contact against a flat wall. For an ellipsoid it sits at the tip of the shortest axis
    /// (√(R₁R₂) = (product of the other two axes) / that axis).
    pub fn max_contact_radius(&self) -> f64 {
        match *self {
            Shape::Sphere { radius } => radius,
            Shape::Ellipsoid { semi_axes: s } => (s.y * s.z / s.x).max(s.x * s.z / s.y).max(s.x * s.y / s.z),
        }
    }

    /// Mobility factors (f_n, f_t) of a contact on this body: the largest, over surface points r
    /// with outward normal n and tangents t, of 1 + m (r×n)ᵀ I⁻¹ (r×n) and 1 + m (r×t)ᵀ I⁻¹ (r×t)
    /// (body frame). A contact force along that direction accelerates the contact point f/m times
    /// faster than it would a point mass, which shortens the stable step. Spheres: exactly (1, 3.5);
    /// ellipsoids: sampled on 2,000 normals × 12 tangents (a few per cent below the true maximum at
    /// worst, which the safety factor of the automatic step covers).
    pub fn mobility_factors(&self) -> (f64, f64) {
        let Shape::Ellipsoid { semi_axes: s } = *self else { return (1.0, 3.5) };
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
            // Support point of outward normal n: r = S² n / |S n|.
            let r = s * s * n / (s * n).length();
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
        match *self {
            Shape::Sphere { radius } => 4.0 * std::f64::consts::PI * radius * radius,
            Shape::Ellipsoid { semi_axes: s } => crate::heat::radiation::ellipsoid_area_thomsen(s.x, s.y, s.z),
        }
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
}

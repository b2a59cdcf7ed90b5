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
            Shape::Ellipsoid { semi_axes: s } => 4.0 / 3.0 * std::f64::consts::PI * s.x * s.y * s.z,
        }
    }

    /// Principal moments of inertia divided by the mass [m²], body frame.
    pub fn inertia_per_mass(&self) -> DVec3 {
        match *self {
            Shape::Sphere { radius } => DVec3::splat(0.4 * radius * radius),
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

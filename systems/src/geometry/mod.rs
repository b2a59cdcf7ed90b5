//! Exact geometry of particles (pure functions, no ECS).
//!
//! [`convex`]: the convex-shape interface every particle shape implements, the dispatch table
//! from `Shape` to the implementations, and a narrowphase for any two convex shapes through it.
//! [`ellipsoid`]: the ellipsoid itself (implicit function, normals, support map, principal
//! curvatures), ellipsoid–plane contact and ellipsoid–ellipsoid contact by the common normal
//! (PHYSICS.md §2).
//! [`superellipsoid`]: the superellipsoid |x/a|ᵖ + |y/b|ᵖ + |z/c|ᵖ ≤ 1 through the convex-shape
//! interface (support map, radii of curvature, mass properties, ray intersection).

use glam::DVec3;

pub mod convex;
pub mod ellipsoid;
pub mod superellipsoid;

pub use ellipsoid::{
    ellipsoid_ellipsoid, ellipsoid_ellipsoid_branch, ellipsoid_ellipsoid_with, ellipsoid_pair_lean,
    ellipsoid_pair_lean_seeded, ellipsoid_plane, ellipsoid_wall, johnson_relative_curvature, normalize_near_unit,
    perram_wertheim, Ellipsoid, EllipsoidContact, LeanContact, PlaneContact, PrincipalCurvatures, ShapeMatrices,
    SupportSeed,
};

/// Geometry of a pair of surfaces: what every contact path (the narrowphase's records, the wall
/// contacts, the heat paths) takes from the exact geometry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairGeometry {
    pub normal: DVec3,
    pub gap: f64,
    pub lever_i: DVec3,
    pub r_eff: f64,
    pub relative_curvature: [f64; 2],
    /// √(Gaussian curvature) of surface i and of surface j (0 for a plane) [1/m].
    pub surface_curvature: [f64; 2],
}

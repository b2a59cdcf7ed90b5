//! The contact list: the one table of pair geometry that mechanics and every heat path read.
//!
//! The narrowphase writes one [`Contact`] for every candidate pair whose surfaces are closer than
//! the recorded range (touching pairs, and near pairs within the gap cut-off that gas-gap
//! conduction, radiation and van der Waals need). The contact force system fills in the force
//! fields. Heat models never recompute geometry; they read these records.

use bevy_ecs::prelude::*;
use glam::DVec3;

use crate::components::Pose;
use crate::walls::Domain;

/// Geometry (and, after the contact force stage, forces) of one near or touching pair.
///
/// 96 bytes: the record is kept small on purpose (the pair loops are limited by memory traffic, and
/// the list is the largest per-particle store of a bed). The centre-to-centre vector is not stored
/// ([`Contact::branch`] recomputes it from the positions, bit for bit as the narrowphase had it), and
/// the curvatures, which only set radii for the heat paths, are single precision.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Contact {
    /// Dense indices of the two bodies, `i < j`.
    pub i: u32,
    pub j: u32,
    /// Index of the pair's slot in the neighbour list (where its history lives between steps).
    pub slot: u32,
    /// Unit contact normal, from i to j.
    pub normal: DVec3,
    /// Surface separation [m]: positive gap, negative overlap (δ_n = −gap).
    pub gap: f64,
    /// Contact point relative to the centre of i [m] (midway through the overlap or gap).
    pub lever_i: DVec3,
    /// Effective radius of curvature R* for Hertz and the heat paths [m]; for a touching pair in a
    /// bed with non-spherical particles, the value held over the contact patch (see
    /// [`crate::narrowphase`]).
    pub r_eff: f64,
    /// Principal relative curvatures (k₁, k₂) [1/m] of the gap at the contact point: near it the
    /// surface separation is h(x, y) ≈ gap + (k₁x² + k₂y²)/2 in the principal directions (Johnson's
    /// A = k₁/2, B = k₂/2, so R_eff = 1/√(k₁k₂) before capping). Spheres: k₁ = k₂ = 1/R_i + 1/R_j.
    pub relative_curvature: [f32; 2],
    /// √(Gaussian curvature) [1/m] of surface i and of surface j at the contact point (1/R for
    /// spheres): with `relative_curvature` it sets the equivalent spheres of the gas-gap models.
    pub surface_curvature: [f32; 2],
    /// Normal force on the pair [N] (elastic + damping, ≥ 0; minus the van der Waals pull if
    /// enabled), filled by the contact force stage, single precision (for models and output that
    /// read it; the mechanics does not). The tangential history lives in the pair's neighbour slot;
    /// the full force vector goes straight into the per-particle sums.
    pub normal_force: f32,
}

impl Contact {
    /// Overlap δ_n [m] (0 when apart).
    #[inline]
    pub fn overlap(&self) -> f64 {
        (-self.gap).max(0.0)
    }

    #[inline]
    pub fn touching(&self) -> bool {
        self.gap < 0.0
    }

    /// Centre-to-centre vector x_j − x_i [m], minimum image, from the body positions of this step
    /// (the same expression the narrowphase evaluated, so the same bits).
    #[inline]
    pub fn branch(&self, poses: &[Pose], domain: &Domain) -> DVec3 {
        domain.min_image(poses[self.j as usize].position - poses[self.i as usize].position)
    }

    /// Contact point relative to the centre of j [m], given the [`Contact::branch`] vector.
    #[inline]
    pub fn lever_j(&self, branch: DVec3) -> DVec3 {
        self.lever_i - branch
    }

    /// (k₁, k₂) of `relative_curvature` in double precision [1/m].
    #[inline]
    pub fn relative_curvature(&self) -> [f64; 2] {
        self.relative_curvature.map(f64::from)
    }

    /// `surface_curvature` of i and j in double precision [1/m].
    #[inline]
    pub fn surface_curvature(&self) -> [f64; 2] {
        self.surface_curvature.map(f64::from)
    }
}

/// All near and touching pairs of this step, in neighbour-slot order (resource).
///
/// Stored as fixed chunks: chunk c holds the contacts of neighbour slots
/// `c·SLOT_CHUNK .. (c+1)·SLOT_CHUNK`. The narrowphase fills the chunks in parallel without copying,
/// and consumers that sum per particle can process whole chunks in a fixed order, which keeps results
/// independent of the thread count. Use [`ContactList::iter`] for a flat view.
#[derive(Resource, Default, Clone, Debug)]
pub struct ContactList {
    pub chunks: Vec<Vec<Contact>>,
}

/// Neighbour slots per contact-list chunk.
pub const SLOT_CHUNK: usize = 2048;

impl ContactList {
    /// All contacts, in slot order.
    pub fn iter(&self) -> impl Iterator<Item = &Contact> + '_ {
        self.chunks.iter().flatten()
    }

    /// All contacts, mutable, in slot order.
    pub fn iter_mut(&mut self) -> impl Iterator<Item = &mut Contact> + '_ {
        self.chunks.iter_mut().flatten()
    }

    /// Number of recorded pairs.
    pub fn len(&self) -> usize {
        self.chunks.iter().map(Vec::len).sum()
    }

    pub fn is_empty(&self) -> bool {
        self.chunks.iter().all(Vec::is_empty)
    }

    /// Number of touching pairs.
    pub fn touching(&self) -> usize {
        self.iter().filter(|c| c.touching()).count()
    }
}

/// A particle near or touching a plane wall.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WallContact {
    pub particle: u32,
    /// Index into [`crate::walls::Domain::walls`].
    pub wall: u16,
    /// Unit normal from the particle into the wall.
    pub normal: DVec3,
    /// Surface separation [m], negative when overlapping.
    pub gap: f64,
    /// Contact point relative to the particle centre [m].
    pub lever: DVec3,
    /// Effective radius [m] (the particle's radius of curvature there; the wall is flat), held
    /// while the contact point stays within the contact diameter of `anchor` (see
    /// [`crate::narrowphase`]).
    pub r_eff: f64,
    /// Contact point in the particle's body frame when `r_eff` was taken [m].
    pub anchor: [f32; 3],
    pub history: DVec3,
    /// Force on the particle [N].
    pub force: DVec3,
    pub rolling_torque: DVec3,
    pub normal_force: f64,
}

/// Particle–wall contacts of this step, sorted by (particle, wall) (resource).
#[derive(Resource, Default, Clone, Debug)]
pub struct WallContactList {
    pub contacts: Vec<WallContact>,
}

/// Carry state from `old` to `new`, both sorted by `key`: for every element of `new` whose key is
/// also in `old`, `carry(new_element, old_element)`. Linear in the two lengths. Used for contact
/// history across neighbour-list rebuilds and from one step's wall contacts to the next.
pub fn carry_over<T, K: Ord>(new: &mut [T], old: &[T], key: impl Fn(&T) -> K, carry: impl Fn(&mut T, &T)) {
    let mut k = 0;
    for n in new.iter_mut() {
        let kn = key(n);
        while k < old.len() && key(&old[k]) < kn {
            k += 1;
        }
        if k < old.len() && key(&old[k]) == kn {
            carry(n, &old[k]);
        }
    }
}

//! Observation: bed statistics every few steps, and a guard against non-finite or runaway states.

use bevy_ecs::prelude::*;

use crate::bodies::Bodies;
use crate::components::{MassProps, ParticleIndex, Pose, Velocity};
use crate::contacts::{ContactList, WallContactList};
use crate::kernels::rotation::rotational_energy;
use crate::timestep::SimClock;

/// Statistics of the bed, refreshed every `every` steps (resource).
#[derive(Resource, Clone, Debug, Default)]
pub struct BedStats {
    /// Observe every this many steps (≥ 1).
    pub every: u64,
    /// Step of the last observation.
    pub step: u64,
    /// Total kinetic energy, translation + rotation [J].
    pub kinetic_energy: f64,
    /// Mean kinetic energy per particle [J].
    pub mean_kinetic_energy: f64,
    /// Largest overlap over the smaller radius of its pair (walls included) [-].
    pub max_overlap_ratio: f64,
    /// Touching particle pairs and particle–wall contacts.
    pub touching_pairs: usize,
    pub touching_walls: usize,
    /// First particle found with a non-finite position or velocity, if any.
    pub nonfinite: Option<u32>,
}

impl BedStats {
    pub fn new(every: u64) -> Self {
        BedStats { every: every.max(1), ..Default::default() }
    }
}

/// Kinetic energy of a body, translation + rotation [J].
pub fn kinetic_energy(mass: &MassProps, pose: &Pose, vel: &Velocity) -> f64 {
    0.5 * mass.mass * vel.linear.length_squared() + rotational_energy(pose.orientation, mass.inertia, vel.angular)
}

/// Compute [`BedStats`] every `every` steps (sequential sums in storage order: deterministic).
pub fn observe_bed(
    clock: Res<SimClock>,
    bodies: Res<Bodies>,
    contacts: Res<ContactList>,
    walls: Res<WallContactList>,
    q: Query<(&ParticleIndex, &MassProps, &Pose, &Velocity)>,
    mut stats: ResMut<BedStats>,
) {
    if clock.step % stats.every != 0 {
        return;
    }
    let n = bodies.len();
    let mut ke = 0.0;
    let mut nonfinite = None;
    for (idx, mass, pose, vel) in q.iter() {
        let k = kinetic_energy(mass, pose, vel);
        if !(k.is_finite() && pose.position.is_finite()) {
            nonfinite = Some(nonfinite.map_or(idx.0, |f: u32| f.min(idx.0)));
        }
        ke += k;
    }
    let mut max_ratio: f64 = 0.0;
    let mut touching = 0;
    for c in contacts.iter() {
        if c.touching() {
            touching += 1;
            let r = bodies.radius[c.i as usize].min(bodies.radius[c.j as usize]);
            max_ratio = max_ratio.max(c.overlap() / r);
        }
    }
    let mut touching_walls = 0;
    for c in &walls.contacts {
        if c.gap < 0.0 {
            touching_walls += 1;
            max_ratio = max_ratio.max(-c.gap / bodies.radius[c.particle as usize]);
        }
    }
    let s = stats.as_mut();
    s.step = clock.step;
    s.kinetic_energy = ke;
    s.mean_kinetic_energy = if n > 0 { ke / n as f64 } else { 0.0 };
    s.max_overlap_ratio = max_ratio;
    s.touching_pairs = touching;
    s.touching_walls = touching_walls;
    s.nonfinite = nonfinite;
}

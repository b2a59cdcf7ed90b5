//! Per-particle ECS components. A particle is an entity with (at least) [`Shape`], [`Pose`],
//! [`Velocity`], [`Temperature`], [`MaterialId`], [`MassProps`], [`Accumulators`] and a dense
//! [`ParticleIndex`]; see `spawn_particle` in [`crate::bodies`].

use bevy_ecs::prelude::*;
use glam::{DQuat, DVec3};

pub use crate::shape::Shape;

/// Position of the centre [m] and orientation (body frame to world frame) of a particle.
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Centre of mass, world frame [m]. Wrapped into the box along periodic axes.
    pub position: DVec3,
    /// Rotation from the body frame (principal axes) to the world frame; unit quaternion.
    pub orientation: DQuat,
}

impl Default for Pose {
    /// At the origin, body frame aligned with the world frame.
    fn default() -> Self {
        Pose { position: DVec3::ZERO, orientation: DQuat::IDENTITY }
    }
}

/// Linear velocity of the centre [m/s] and angular velocity [rad/s], both in the world frame.
#[derive(Component, Clone, Copy, Debug, Default, PartialEq)]
pub struct Velocity {
    pub linear: DVec3,
    pub angular: DVec3,
}

/// Particle temperature [K] (uniform inside the particle: Biot number ≪ 1).
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub struct Temperature(pub f64);

impl Default for Temperature {
    fn default() -> Self {
        Temperature(300.0)
    }
}

/// Index of the particle's material in [`crate::material::MaterialTable`].
#[derive(Component, Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct MaterialId(pub u16);

/// Dense index of the particle, 0..N, fixed at spawn. Resource arrays ([`crate::bodies::Bodies`],
/// the contact list) are addressed by it, which keeps per-pair work in plain slices.
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ParticleIndex(pub u32);

impl ParticleIndex {
    /// Whether `idx` (a table's index column) is the run `first, first + 1, …` — then the table's
    /// other columns can be addressed by index directly.
    pub fn is_run(idx: &[ParticleIndex], first: usize) -> bool {
        idx.iter().enumerate().all(|(k, i)| i.0 as usize == first + k)
    }

    /// From the per-table (indices, data) pairs of a contiguous query: the data of the one table
    /// that holds all `n` particles in index order (other tables empty), or `None` (the particles
    /// are spread over tables, or out of order). This is how systems read a component column in
    /// place, indexed by particle.
    pub fn single_run<'a, D>(tables: impl IntoIterator<Item = (&'a [ParticleIndex], D)>, n: usize) -> Option<D> {
        let mut tables = tables.into_iter().filter(|(idx, _)| !idx.is_empty());
        let (idx, data) = tables.next()?;
        (idx.len() == n && Self::is_run(idx, 0) && tables.next().is_none()).then_some(data)
    }
}

/// Mass [kg] and principal moments of inertia [kg m²] (body frame). The inverses are computed
/// where needed (not stored: 32 B less per particle, and the same bits as a stored `1/m`).
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub struct MassProps {
    pub mass: f64,
    /// Principal moments of inertia about the body axes [kg m²].
    pub inertia: DVec3,
}

impl MassProps {
    pub fn new(mass: f64, inertia: DVec3) -> Self {
        MassProps { mass, inertia }
    }

    /// 1/m [1/kg].
    #[inline]
    pub fn inv_mass(&self) -> f64 {
        1.0 / self.mass
    }

    /// Inverse principal moments [1/(kg m²)], body frame.
    #[inline]
    pub fn inv_inertia(&self) -> DVec3 {
        DVec3::ONE / self.inertia
    }

    /// Mass properties of a homogeneous body of `shape` and `density` [kg/m³].
    pub fn of(shape: &Shape, density: f64) -> Self {
        let mass = density * shape.volume();
        MassProps::new(mass, shape.inertia_per_mass() * mass)
    }
}

/// What acts on the particle this step, summed over all contacts, fields and plug-ins: force [N]
/// and torque [N m] in the world frame. Refilled every step. (Heat rates live in
/// `thermal::HeatRates`.)
#[derive(Component, Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)] // laid out as [force, torque]: the contact force stage sums into the column directly
pub struct Accumulators {
    pub force: DVec3,
    pub torque: DVec3,
}

/// Marker for particles held fixed: not moved by the integrator (walls made of particles, frozen
/// layers).
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct Fixed;

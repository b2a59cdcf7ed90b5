//! # thermobed-systems
//!
//! The physics model of thermobed, free of I/O and of rerun so that it compiles and tests fast:
//! ECS components and resources, the step's system sets, particle geometry, the contact and
//! integration kernels (pure functions, called directly by the physics tests) and the systems that
//! feed them.
//!
//! Units are SI throughout: metres, kilograms, seconds, kelvin, newtons, joules, watts.
//! Every value is `f64`.

pub mod bodies;
pub mod broadphase;
pub mod components;
pub mod contact_force;
pub mod contacts;
pub mod geometry;
pub mod heat;
pub mod integrate;
pub mod kernels;
pub mod material;
pub mod narrowphase;
pub mod observe;
pub mod schedule;
pub mod shape;
pub mod thermal;
pub mod timestep;
pub mod timings;
pub mod walls;
pub mod warm;

pub use bevy_ecs;
pub use glam;

/// Commonly used items.
pub mod prelude {
    pub use crate::bodies::Bodies;
    pub use crate::components::*;
    pub use crate::contacts::{Contact, ContactList, WallContact, WallContactList};
    pub use crate::material::{ContactLaw, Damping, Material, MaterialTable, VanDerWaals};
    pub use crate::schedule::{build_step_schedule, StepOptions, StepSet};
    pub use crate::shape::Shape;
    pub use crate::timings::{Stage, StageTimings};
    pub use crate::walls::{Domain, Wall};
    pub use glam::{DMat3, DQuat, DVec3};
}

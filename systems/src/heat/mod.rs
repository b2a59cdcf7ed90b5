//! Heat transfer (PHYSICS.md §3–§4): pure kernels for each path, the built-in material library,
//! reference correlations, and the conductance network with its steady-state solver.
//!
//! The kernels are pure functions so that the physics tests call them directly; the ECS systems that
//! apply them to the contact list live in [`crate::thermal`].

pub mod conduction;
pub mod correlations;
pub mod gas_gap;
pub mod library;
pub mod network;
pub mod prism;
pub mod radiation;
pub mod tessellation;

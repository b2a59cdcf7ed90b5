//! # thermobed
//!
//! Scenario files → ECS world → phases → results. The physics model (components, systems,
//! kernels) is the crate `thermobed-systems`, re-exported here as [`systems`].

pub mod cli;
pub mod estimate;
pub mod files;
pub mod interrupt;
pub mod memory;
pub mod models;
pub mod packing;
pub mod phases;
pub mod plot;
pub mod record;
pub mod results;
pub mod run;
pub mod scenario;
pub mod sim;
pub mod slurm;
pub mod sweep;
pub mod thermal;
pub mod tradeoffs;
pub mod validate;

pub use thermobed_systems as systems;

//! The phases of a run, one file each, each a type implementing [`PhaseRun`]: what it is called, how `check`
//! describes it, and how it runs on the simulation and reports itself in `results.json`. The
//! scenario's [`Phase`] (the schema) becomes one of them through [`of`], the one place that
//! matches on it for running; the checks of a phase's fields are the scenario's
//! ([`crate::scenario::validate`]), so that a file is refused before anything is built.

mod coupled;
mod export;
mod freeze;
mod import;
mod pack;
mod run;
mod thermal;

use std::path::Path;

use anyhow::Result;

use crate::models::ModelRegistry;
use crate::results::{PhaseOutputs, PhaseResult};
use crate::scenario::{LoadedScenario, Phase};
use crate::sim::Simulation;

pub use coupled::Coupled;
pub use export::Export;
pub use freeze::Freeze;
pub use import::Import;
pub use pack::Pack;
pub use run::Run;
pub use thermal::Thermal;

/// What a phase sees of the run around it.
pub struct Context<'a> {
    pub ls: &'a LoadedScenario,
    /// The phase's index in `phases` (for messages: `phases[k]...`).
    pub index: usize,
    /// The run's output folder.
    pub out_dir: &'a Path,
    pub registry: &'a ModelRegistry,
    /// Top-level entries of `results.json` a phase sets (the Thermal phase: the ETC, the path
    /// shares; its variants under `variants`).
    pub results: &'a mut PhaseOutputs,
}

/// One phase of a run.
pub trait PhaseRun {
    /// Its name in logs and in `results.json` (`Pack`, `Thermal`, ...).
    fn name(&self) -> &'static str;
    /// One line for `thermobed check`.
    fn describe(&self, ls: &LoadedScenario) -> String;
    /// Run it on `sim`; returns its entry of `results.json`'s `phases`.
    fn run(&self, sim: &mut Simulation, cx: &mut Context) -> Result<PhaseResult>;
    /// Whether it builds the bed (Pack, Import): `bench` stops after the first.
    fn builds_bed(&self) -> bool {
        false
    }
}

/// The phase type of a scenario's phase.
pub fn of(phase: &Phase) -> Box<dyn PhaseRun + '_> {
    match phase {
        Phase::Pack { region, velocity, settle } => Box::new(Pack { region, velocity, settle }),
        Phase::Import { file, material, temperature } => Box::new(Import { file, material, temperature }),
        Phase::Run { steps } => Box::new(Run { steps: *steps }),
        Phase::Export { file } => Box::new(Export { file }),
        Phase::Freeze => Box::new(Freeze),
        Phase::Coupled { steps } => Box::new(Coupled { steps: *steps }),
        Phase::Thermal { hot, cold, layers, method, heat, label, .. } => {
            Box::new(Thermal { hot: *hot, cold: *cold, layers: *layers, method, heat, label })
        }
    }
}

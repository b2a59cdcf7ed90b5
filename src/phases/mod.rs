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

/// Check the bed-building phase as far as it can go without a pour, as `run` would: an `Import`'s
/// packing is read and placed (every row, the box, deep overlaps) and the time step chosen for it;
/// for a `Pack`, a fixed `time_step` is checked against the stability bound `run` applies once the
/// bed exists, from one particle of each set at the smallest and one at the largest size factor the
/// insertion draws (the bound takes the lightest, the smallest and the stiffest particle of each
/// material), at the impact speed of the pour. The errors are the ones `run` gives.
pub fn check_bed(ls: &LoadedScenario) -> Result<(), crate::scenario::ScenarioError> {
    use thermobed_systems::prelude::DVec3;
    let s = &ls.scenario;
    let Some((k, bed)) =
        s.phases.iter().enumerate().find(|(_, p)| matches!(p, Phase::Pack { .. } | Phase::Import { .. }))
    else {
        return Ok(());
    };
    let fixed = matches!(s.time_step, crate::scenario::TimeStepSpec::Fixed(_));
    if matches!(bed, Phase::Pack { .. }) && !fixed {
        return Ok(());
    }
    let mut probe = s.clone();
    probe.particles.iter_mut().for_each(|p| p.count = 0);
    let mut sim = Simulation::new(&probe, false);
    let centre = DVec3::from_array(s.domain.size) * 0.5;
    let v_ref = match bed {
        Phase::Pack { region, velocity, .. } => {
            for (set, range) in crate::packing::drawn_size_range(&s.particles, s.seed).into_iter().enumerate() {
                if let Some((lo, hi)) = range {
                    crate::packing::spawn_probe(&mut sim.world, s, set, lo, centre);
                    crate::packing::spawn_probe(&mut sim.world, s, set, hi, centre);
                }
            }
            let top = region.as_ref().map_or(s.domain.size[2], |r| r.max[2]);
            let g = DVec3::from_array(s.gravity).length();
            DVec3::from_array(*velocity).length() + (2.0 * g * top).sqrt()
        }
        Phase::Import { file, material, temperature } => {
            let path = ls.resolve(file);
            let rows = crate::packing::read_packing(&path)
                .map_err(|e| ls.annotate(&format!("phases[{k}].Import.file: {e:#}")))?;
            let mat = s.materials.iter().position(|m| &m.name == material).unwrap_or(0);
            crate::packing::import_packing(
                &mut sim.world,
                &rows,
                mat as u16,
                s.materials[mat].density,
                *temperature,
                &path,
            )
            .map_err(|e| ls.annotate(&format!("phases[{k}].Import.file: {e:#}")))?;
            0.0
        }
        _ => return Ok(()),
    };
    sim.set_time_step(s, v_ref).map_err(|e| ls.annotate(&format!("{e:#}")))
}

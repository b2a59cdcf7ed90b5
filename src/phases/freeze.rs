//! `Freeze`: every velocity set to zero.

use crate::results::*;
use anyhow::Result;

use super::{Context, PhaseRun};
use crate::scenario::LoadedScenario;
use crate::sim::Simulation;

/// Set every velocity to zero.
pub struct Freeze;

impl PhaseRun for Freeze {
    fn name(&self) -> &'static str {
        "Freeze"
    }

    fn describe(&self, _: &LoadedScenario) -> String {
        "Freeze: all velocities set to zero".to_string()
    }

    fn run(&self, sim: &mut Simulation, _: &mut Context) -> Result<PhaseResult> {
        let mut q = sim.world.query::<&mut thermobed_systems::components::Velocity>();
        for mut v in q.iter_mut(&mut sim.world) {
            *v = Default::default();
        }
        Ok(PhaseResult::Freeze)
    }
}

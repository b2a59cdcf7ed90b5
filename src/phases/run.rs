//! `Run`: more steps of mechanics.

use crate::results::*;
use anyhow::Result;

use super::{Context, PhaseRun};
use crate::scenario::LoadedScenario;
use crate::sim::Simulation;

/// More steps of mechanics.
pub struct Run {
    pub steps: u64,
}

impl PhaseRun for Run {
    fn name(&self) -> &'static str {
        "Run"
    }

    fn describe(&self, _: &LoadedScenario) -> String {
        format!("Run {} steps", self.steps)
    }

    fn run(&self, sim: &mut Simulation, _: &mut Context) -> Result<PhaseResult> {
        let done = sim.run("run", self.steps, 100, |_| false)?;
        Ok(PhaseResult::Run { steps: done })
    }
}

//! `Run`: more steps of mechanics.

use anyhow::Result;
use serde_json::{json, Value};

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

    fn run(&self, sim: &mut Simulation, _: &mut Context) -> Result<Value> {
        let done = sim.run("run", self.steps, 100, |_| false)?;
        Ok(json!({"phase": "Run", "steps": done}))
    }
}

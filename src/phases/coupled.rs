//! `Coupled`: mechanics with the heat paths integrated alongside.

use crate::results::*;
use anyhow::Result;

use super::{Context, PhaseRun};
use crate::packing::packing_stats;
use crate::scenario::LoadedScenario;
use crate::sim::{refresh_contacts, Simulation};

/// Steps of mechanics with the heat paths integrated alongside.
pub struct Coupled {
    pub steps: u64,
}

impl PhaseRun for Coupled {
    fn name(&self) -> &'static str {
        "Coupled"
    }

    fn describe(&self, _: &LoadedScenario) -> String {
        format!("Coupled: {} steps of mechanics with heat transfer", self.steps)
    }

    fn run(&self, sim: &mut Simulation, cx: &mut Context) -> Result<PhaseResult> {
        refresh_contacts(&mut sim.world);
        let st = packing_stats(&mut sim.world);
        crate::thermal::install_coupled(sim, &cx.ls.scenario, 1.0 - st.packing_fraction, cx.registry)
            .map_err(|e| anyhow::anyhow!("phases[{}].Coupled: {e:#}", cx.index))?;
        let done = sim.run("coupled", self.steps, 100, |_| false)?;
        let b = sim.world.resource::<thermobed_systems::bodies::Bodies>();
        let n = b.len().max(1) as f64;
        let mean_t = b.temperature.iter().sum::<f64>() / n;
        let (lo, hi) = b.temperature.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, c), &t| (a.min(t), c.max(t)));
        Ok(PhaseResult::Coupled(CoupledResult {
            steps: done,
            mean_temperature_k: mean_t,
            min_temperature_k: lo,
            max_temperature_k: hi,
            thermal_time_step_s: sim.world.resource::<thermobed_systems::thermal::ThermalClock>().dt,
        }))
    }
}

//! The `Thermal` phase as a phase of a run: the measurement itself is [`crate::thermal`]; this
//! puts its results into `results.json` (the main phase at the top level, a labelled variant under
//! `variants`) and its state into the recording.

use crate::results::{PhaseResult, ThermalEntry, ThermalEntryResults, ThermalSummary};
use anyhow::Result;

use super::{Context, PhaseRun};
use crate::scenario::{HeatSpec, LoadedScenario, ThermalMethod};
use crate::sim::Simulation;

/// Hold a hot and a cold layer and measure the ETC of the frozen bed between them.
pub struct Thermal<'a> {
    pub hot: f64,
    pub cold: f64,
    pub layers: f64,
    pub method: &'a ThermalMethod,
    /// A variant's own heat settings.
    pub heat: &'a Option<HeatSpec>,
    pub label: &'a Option<String>,
}

impl PhaseRun for Thermal<'_> {
    fn name(&self) -> &'static str {
        "Thermal"
    }

    fn describe(&self, _: &LoadedScenario) -> String {
        format!(
            "Thermal: frozen bed, hot layer {} K, cold layer {} K ({} diameters each), {}",
            self.hot,
            self.cold,
            self.layers,
            match self.method {
                ThermalMethod::Steady => "steady-state network solve".to_string(),
                ThermalMethod::Transient { steps, .. } =>
                    format!("explicit integration (at most {steps} thermal steps)"),
            }
        )
    }

    fn run(&self, sim: &mut Simulation, cx: &mut Context) -> Result<PhaseResult> {
        let s = &cx.ls.scenario;
        // Porosity of the frozen bed (central region) for the Voronoi cone.
        let (st, _) = crate::packing::bed_statistics(&mut sim.world);
        // A variant's heat settings, its own profile file.
        let variant = self.heat.as_ref().map(|h| {
            let mut v = s.clone();
            v.heat = Some(h.clone());
            (v, self.label.clone().unwrap_or_default())
        });
        let profile = match &variant {
            Some((_, l)) => cx.out_dir.join(format!("profile_{l}.csv")),
            None => cx.out_dir.join("profile.csv"),
        };
        let r = crate::thermal::run_thermal_with(
            sim,
            variant.as_ref().map(|v| &v.0).unwrap_or(s),
            self.hot,
            self.cold,
            self.layers,
            self.method,
            1.0 - st.packing_fraction,
            Some(&profile),
            cx.registry,
        )
        .map_err(|e| anyhow::anyhow!("phases[{}].{e:#}", cx.index))?;
        let results = ThermalEntryResults::of(&r)?;
        if let Some((_, l)) = &variant {
            let v = &mut cx.results.variants;
            v.insert(format!("{l}_etc_w_per_m_k"), r.etc_w_per_m_k.into());
            v.insert(format!("{l}_etc_gradient_w_per_m_k"), r.etc_gradient_w_per_m_k.into());
            for (p, x) in &r.path_fractions {
                v.insert(format!("{l}_{p}_share"), x.clone());
            }
            return Ok(PhaseResult::Thermal(ThermalEntry { label: Some(l.clone()), results }));
        }
        crate::thermal::record_state(&mut sim.world, &r);
        cx.results.thermal_summary = Some(ThermalSummary::of(&r));
        Ok(PhaseResult::Thermal(ThermalEntry { label: None, results }))
    }
}

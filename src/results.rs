//! The contents of `results.json`, as types: [`RunResults`] for the run, [`PhaseResult`] for each
//! entry of its `phases`. Units are in the field names (`_s`, `_j`, `_w_per_m_k`, `_k`, `_m`).
//! Optional parts (ellipsoid contact statistics, the thermal summary, an interruption, stage
//! timings, the recording) are left out of the file when they do not apply.

use std::collections::BTreeMap;

use serde::Serialize;
use serde_json::Value;

use crate::packing::PackingStats;
use crate::sim::TimeStepInfo;
use crate::thermal::ThermalResults;

/// `results.json` of one run.
#[derive(Clone, Debug, Serialize)]
pub struct RunResults {
    /// The scenario's `name`.
    pub scenario: String,
    /// The scenario file as given.
    pub scenario_file: String,
    pub seed: u64,
    /// Worker threads of the run.
    pub threads: usize,
    pub particles: usize,
    /// Packing fraction of the bed's central region [-] (also in `packing`).
    pub packing_fraction: f64,
    /// Touching contacts per particle [-] (also in `packing`).
    pub coordination_number: f64,
    pub packing: PackingStats,
    /// Mechanical steps of the whole run.
    pub steps: u64,
    pub simulated_time_s: f64,
    pub time_step: TimeStepInfo,
    pub neighbor_rebuilds: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ellipsoid_contacts: Option<EllipsoidContacts>,
    /// The stiffness behind the contact path: E simulated, E real, the factor applied (scenarios
    /// with heat transfer).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub contact_stiffness: Option<Value>,
    pub phases: Vec<PhaseEntry>,
    /// False when the run was stopped by a signal before its last phase ended.
    pub complete: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub interrupted: Option<Interrupted>,
    pub wall_time_s: f64,
    /// Wall time per step stage [s] (`run --timings`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stage_timings: Option<BTreeMap<String, f64>>,
    /// Path of the recording (`bed.rrd`), when one was written.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recording: Option<String>,
    /// The last unlabelled thermal phase's results, at the top level.
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub thermal_summary: Option<ThermalSummary>,
    /// Labelled thermal phases (model-choice variants on the same bed): `<label>_etc_w_per_m_k`,
    /// `<label>_etc_gradient_w_per_m_k`, `<label>_<path>_share`.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub variants: BTreeMap<String, Value>,
}

/// Where a run stopped on a signal.
#[derive(Clone, Debug, Serialize)]
pub struct Interrupted {
    pub phase_index: usize,
    pub phase: &'static str,
    /// Mechanical steps done when it stopped.
    pub step: u64,
    /// `before the phase` or `during the phase (stopped at the step boundary)`.
    pub at: &'static str,
}

/// Statistics of the ellipsoid contact detection over the run.
#[derive(Clone, Debug, Serialize)]
pub struct EllipsoidContacts {
    pub solves: u64,
    pub rejected_by_support_bound: u64,
    pub skipped_by_standing_proof: u64,
    pub fallbacks: u64,
    pub fallback_fraction: f64,
    pub unconverged: u64,
    pub newton_iterations_per_solve: f64,
    pub r_eff_capped: u64,
    pub normal_tolerance_rad: f64,
}

/// The top-level copy of a thermal phase's main results, and all of them under `thermal`.
#[derive(Clone, Debug, Serialize)]
pub struct ThermalSummary {
    pub etc_w_per_m_k: f64,
    pub etc_gradient_w_per_m_k: f64,
    pub etc_over_k_fluid: f64,
    pub path_fractions: serde_json::Map<String, Value>,
    pub energy_imbalance: f64,
    pub solver: String,
    pub solver_iterations: usize,
    pub thermal: ThermalResults,
}

impl ThermalSummary {
    pub fn of(r: &ThermalResults) -> Self {
        ThermalSummary {
            etc_w_per_m_k: r.etc_w_per_m_k,
            etc_gradient_w_per_m_k: r.etc_gradient_w_per_m_k,
            etc_over_k_fluid: r.etc_over_k_fluid,
            path_fractions: r.path_fractions.clone(),
            energy_imbalance: r.energy_imbalance,
            solver: r.solver.clone(),
            solver_iterations: r.iterations,
            thermal: r.clone(),
        }
    }
}

/// One entry of `results.json`'s `phases`: what the phase reports (tagged by `"phase"`) and how
/// long it took.
#[derive(Clone, Debug, Serialize)]
pub struct PhaseEntry {
    #[serde(flatten)]
    pub result: PhaseResult,
    /// Wall time of the phase [s].
    pub wall_time_s: f64,
}

/// What a phase reports, tagged by `"phase"`.
#[derive(Clone, Debug, Serialize)]
#[serde(tag = "phase")]
pub enum PhaseResult {
    Pack(PackResult),
    Import { file: String, particles: usize },
    Run { steps: u64 },
    Export { file: String },
    Freeze,
    Coupled(CoupledResult),
    Thermal(ThermalEntry),
}

/// A pour.
#[derive(Clone, Debug, Serialize)]
pub struct PackResult {
    pub inserted: usize,
    pub steps: u64,
    /// Kinetic energy below the threshold after `min_steps`, resting on contacts (at least one per
    /// particle on average).
    pub settled: bool,
    pub contacts_per_particle: f64,
    pub mean_translational_kinetic_energy_j: f64,
    pub mean_rotational_kinetic_energy_j: f64,
    pub kinetic_energy_threshold_j: f64,
}

/// Coupled mechanics and heat transfer.
#[derive(Clone, Debug, Serialize)]
pub struct CoupledResult {
    pub steps: u64,
    pub mean_temperature_k: f64,
    pub min_temperature_k: f64,
    pub max_temperature_k: f64,
    pub thermal_time_step_s: f64,
}

/// A thermal phase: its label (variants), and its results without the layer geometry (which is
/// under the top-level `thermal`).
#[derive(Clone, Debug, Serialize)]
pub struct ThermalEntry {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    #[serde(flatten)]
    pub results: ThermalEntryResults,
}

/// [`ThermalResults`] without `layers`, as a JSON object.
#[derive(Clone, Debug, Serialize)]
#[serde(transparent)]
pub struct ThermalEntryResults(pub serde_json::Map<String, Value>);

impl ThermalEntryResults {
    pub fn of(r: &ThermalResults) -> anyhow::Result<Self> {
        let Value::Object(mut m) = serde_json::to_value(r)? else { anyhow::bail!("thermal results are not an object") };
        m.remove("layers");
        Ok(ThermalEntryResults(m))
    }
}

/// What the phases add to the run's top level while they run.
#[derive(Clone, Debug, Default)]
pub struct PhaseOutputs {
    pub thermal_summary: Option<ThermalSummary>,
    pub variants: BTreeMap<String, Value>,
}

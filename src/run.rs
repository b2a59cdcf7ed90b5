//! Running a scenario's phases and collecting the results.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use serde_json::{Map, Value};

use thermobed_systems::broadphase::NeighborList;
use thermobed_systems::timings::StageTimings;

use crate::packing::PackingStats;
use crate::scenario::LoadedScenario;
use crate::sim::Simulation;

/// Options of a run.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Output folder (created if missing).
    pub out_dir: PathBuf,
    /// Collect per-stage timings.
    pub timings: bool,
    /// Stop after the first bed-building phase (Pack or Import, with its settling): for `bench`.
    pub bed_only: bool,
}

/// What a run produced. `sim` holds the contact list of the run's last contact pass: after a
/// steady thermal phase that ends an unrecorded run, whose solve frees the list and whose bed's
/// closing statistics are those of its start, that list is empty (`refresh_contacts` gives the
/// current one).
pub struct RunOutcome {
    pub sim: Simulation,
    pub results: Map<String, Value>,
    pub stats: PackingStats,
}

pub use crate::sim::refresh_contacts;

/// Run every phase of the scenario (built-in heat models).
pub fn run_scenario(ls: &LoadedScenario, opts: &RunOptions) -> Result<RunOutcome> {
    run_scenario_with(ls, opts, &crate::models::ModelRegistry::builtin())
}

/// Run every phase of the scenario with the heat models of `registry`.
pub fn run_scenario_with(
    ls: &LoadedScenario,
    opts: &RunOptions,
    registry: &crate::models::ModelRegistry,
) -> Result<RunOutcome> {
    run_scenario_recorded(ls, opts, registry, false)
}

/// [`run_scenario_with`], recording into `out_dir/bed.rrd` when `record` is set.
pub fn run_scenario_recorded(
    ls: &LoadedScenario,
    opts: &RunOptions,
    registry: &crate::models::ModelRegistry,
    record: bool,
) -> Result<RunOutcome> {
    let s = &ls.scenario;
    let start = Instant::now();
    // Refused before anything is allocated: a bed beyond the machine's memory (`check` says the same).
    let est = crate::estimate::estimate(ls);
    crate::estimate::check_memory(ls, &est).map_err(|e| anyhow::anyhow!("{}", e.what()))?;
    if record {
        crate::estimate::check_recording(ls, &est, &opts.out_dir).map_err(|e| anyhow::anyhow!("{}", e.what()))?;
    }
    let mut sim = Simulation::new(s, opts.timings);
    if record {
        crate::record::start(&mut sim, s, &opts.out_dir)
            .with_context(|| format!("cannot record into {}", opts.out_dir.join(crate::record::RECORDING).display()))?;
    }
    let mut outputs = crate::results::PhaseOutputs::default();
    let mut phases_out: Vec<crate::results::PhaseEntry> = Vec::new();
    let mut interrupted: Option<crate::results::Interrupted> = None;
    for (k, phase) in s.phases.iter().enumerate() {
        if crate::interrupt::requested() {
            interrupted = Some(crate::results::Interrupted {
                phase_index: k,
                phase: crate::phases::of(phase).name(),
                step: sim.steps,
                at: "before the phase",
            });
            break;
        }
        let phase = crate::phases::of(phase);
        crate::record::log(&mut sim.world, &format!("phase {k}: {}", phase.name()));
        let mut cx = crate::phases::Context { ls, index: k, out_dir: &opts.out_dir, registry, results: &mut outputs };
        let phase_start = Instant::now();
        let result = phase.run(&mut sim, &mut cx)?;
        phases_out.push(crate::results::PhaseEntry { result, wall_time_s: phase_start.elapsed().as_secs_f64() });
        if crate::interrupt::requested() {
            interrupted = Some(crate::results::Interrupted {
                phase_index: k,
                phase: phase.name(),
                step: sim.steps,
                at: "during the phase (stopped at the step boundary)",
            });
            break;
        }
        // A phase's transient buffers (a pour's wide neighbour list, its collision contacts) are
        // freed by now; hand their pages back so a long run holds what the next phase needs.
        release_free_memory();
        if opts.bed_only && phase.builds_bed() {
            break;
        }
    }
    // The statistics of the final bed: those of its last look if it has not moved since (a frozen
    // bed after a thermal phase, whose steady solve has freed the contact list).
    let (stats, refreshed) = crate::packing::bed_statistics(&mut sim.world);
    if record && !refreshed {
        // The final frame draws the contact network.
        refresh_contacts(&mut sim.world);
    }
    let wall = start.elapsed().as_secs_f64();
    let np = *sim.world.resource::<thermobed_systems::narrowphase::NarrowphaseStats>();
    let ellipsoid_contacts =
        (np.solves + np.rejected + np.capped + np.skipped > 0).then(|| crate::results::EllipsoidContacts {
            solves: np.solves as u64,
            rejected_by_support_bound: np.rejected as u64,
            skipped_by_standing_proof: np.skipped as u64,
            fallbacks: np.fallbacks as u64,
            fallback_fraction: np.fallbacks as f64 / np.solves.max(1) as f64,
            unconverged: np.unconverged as u64,
            newton_iterations_per_solve: np.iterations as f64 / np.solves.max(1) as f64,
            r_eff_capped: np.capped as u64,
            normal_tolerance_rad: sim
                .world
                .resource::<thermobed_systems::narrowphase::NarrowphaseSettings>()
                .normal_tolerance,
        });
    let mut typed = crate::results::RunResults {
        scenario: s.name.clone(),
        scenario_file: ls.path.display().to_string(),
        seed: s.seed,
        threads: rayon::current_num_threads(),
        particles: sim.particle_count(),
        packing_fraction: stats.packing_fraction,
        coordination_number: stats.coordination_number,
        packing: stats.clone(),
        steps: sim.steps,
        simulated_time_s: sim.steps as f64 * sim.time_step.time_step_s,
        time_step: sim.time_step,
        neighbor_rebuilds: sim.world.resource::<NeighborList>().builds as u64,
        ellipsoid_contacts,
        contact_stiffness: s.heat.is_some().then(|| crate::thermal::contact_stiffness_report(s)),
        phases: phases_out,
        complete: interrupted.is_none(),
        interrupted,
        wall_time_s: wall,
        stage_timings: opts.timings.then(|| stage_timings(sim.world.resource::<StageTimings>())),
        recording: None,
        thermal_summary: outputs.thermal_summary,
        variants: outputs.variants,
    };
    crate::record::frame(&mut sim.world);
    crate::record::results_document(&mut sim.world, &as_map(&typed)?);
    crate::record::log(
        &mut sim.world,
        &format!("end: {} steps, packing fraction {:.4}", sim.steps, stats.packing_fraction),
    );
    crate::record::finish(&mut sim.world, &opts.out_dir)?;
    if record {
        typed.recording = Some(opts.out_dir.join(crate::record::RECORDING).display().to_string());
    }
    let results = as_map(&typed)?;
    Ok(RunOutcome { sim, results, stats })
}

fn stage_timings(t: &StageTimings) -> std::collections::BTreeMap<String, f64> {
    thermobed_systems::timings::Stage::ALL
        .iter()
        .map(|&st| (st.name().to_string(), t.total[st as usize].as_secs_f64()))
        .collect()
}

/// The results as the JSON object written to `results.json`.
fn as_map(r: &crate::results::RunResults) -> Result<Map<String, Value>> {
    match serde_json::to_value(r)? {
        Value::Object(m) => Ok(m),
        _ => anyhow::bail!("results are not a JSON object"),
    }
}

/// Create the output folder and check that it is writable, before anything runs.
pub fn prepare_out_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create output folder {}", dir.display()))?;
    let probe = dir.join(".thermobed-write-test");
    std::fs::write(&probe, b"").with_context(|| format!("output folder {} is not writable", dir.display()))?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}

/// Remove what an earlier run left in `dir` that this run writes again — `results.json`, the
/// recording (complete or partial), the profiles, the scenario's own exports — so that a folder
/// never mixes two runs' files (a failed rerun, or one with other options such as `--no-record`).
/// Returns the files removed.
pub fn clear_previous_outputs(ls: &LoadedScenario, dir: &Path) -> Result<Vec<PathBuf>> {
    let mut removed = Vec::new();
    let mut remove = |p: PathBuf| -> Result<()> {
        if p.is_file() {
            std::fs::remove_file(&p).with_context(|| format!("cannot remove the earlier run's {}", p.display()))?;
            removed.push(p);
        }
        Ok(())
    };
    for name in crate::scenario::RUN_OUTPUTS.iter().filter(|n| **n != "sweep.csv") {
        remove(dir.join(name))?;
    }
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            if name.starts_with("profile_") && name.ends_with(".csv") {
                remove(e.path())?;
            }
        }
    }
    for ph in &ls.scenario.phases {
        if let crate::scenario::Phase::Export { file } = ph {
            if file.is_relative() {
                remove(dir.join(file))?;
            }
        }
    }
    Ok(removed)
}

/// Write `results.json` atomically (a temporary file renamed into place).
pub fn write_results(dir: &Path, results: &Map<String, Value>) -> Result<PathBuf> {
    let path = dir.join("results.json");
    let tmp = dir.join("results.json.tmp");
    std::fs::write(&tmp, serde_json::to_string_pretty(results)? + "\n")
        .with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, &path).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(path)
}

pub use crate::memory::{
    heap_bytes, peak_rss_bytes, release_free_memory, reset_heap_peak, reset_peak_rss, rss_anon_bytes, rss_bytes,
    rss_file_bytes, CountingAlloc,
};

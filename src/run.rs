//! Running a scenario's phases and collecting the results.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use serde_json::{json, Map, Value};

use thermobed_systems::broadphase::NeighborList;
use thermobed_systems::prelude::DVec3;
use thermobed_systems::timings::StageTimings;

use crate::packing::{export_packing, import_packing, insert_random, packing_stats, read_packing, PackingStats};
use crate::scenario::{LoadedScenario, Phase, Region};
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

/// What a run produced.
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
    let mut sim = Simulation::new(s, opts.timings);
    if record {
        crate::record::start(&mut sim, s, &opts.out_dir)
            .with_context(|| format!("cannot record into {}", opts.out_dir.join(crate::record::RECORDING).display()))?;
    }
    let mut results = Map::new();
    let mut phases_out: Vec<Value> = Vec::new();
    for (k, phase) in s.phases.iter().enumerate() {
        crate::record::log(&mut sim.world, &format!("phase {k}: {}", phase_name(phase)));
        match phase {
            Phase::Pack { region, velocity, settle } => {
                let region = region.clone().unwrap_or(Region { min: [0.0; 3], max: s.domain.size });
                let v0 = DVec3::from_array(*velocity);
                let n = insert_random(&mut sim.world, s, &s.particles, &region, v0, s.seed)
                    .map_err(|e| anyhow::anyhow!("phases[{k}].{e:#}"))?;
                let g = DVec3::from_array(s.gravity).length();
                let v_ref = v0.length() + (2.0 * g * region.max[2]).sqrt();
                sim.set_time_step(s, v_ref)?;
                // Settled when the mean translational kinetic energy per particle is below
                // ratio · m̄ |g| d̄. Rotation is left out: the Hertz–Mindlin law has no twisting
                // resistance, so a sphere resting in a hole can spin about the vertical for ever
                // in a bed that is otherwise at rest.
                let (mut m_sum, mut d_sum) = (0.0, 0.0);
                {
                    let mut q = sim
                        .world
                        .query::<(&thermobed_systems::components::MassProps, &thermobed_systems::components::Shape)>();
                    for (m, sh) in q.iter(&sim.world) {
                        m_sum += m.mass;
                        d_sum += 2.0 * sh.equivalent_radius();
                    }
                }
                let g_ref = if g > 0.0 { g } else { 9.81 };
                let threshold = settle.kinetic_energy_ratio * (m_sum / n as f64) * g_ref * (d_sum / n as f64);
                let mut settled = false;
                let mut last_ke = f64::NAN;
                let mut last_rot = f64::NAN;
                let min_steps = settle.min_steps;
                if min_steps > settle.max_steps {
                    eprintln!(
                        "warning: phases[{k}].Pack.settle: min_steps ({min_steps}) is above max_steps ({}); the pour runs max_steps and cannot count as settled",
                        settle.max_steps
                    );
                }
                let steps_before = sim.steps;
                let done = sim.run("pack", settle.max_steps, settle.check_every, |sim| {
                    let (ke, rot) = sim.mean_kinetic_energy();
                    last_ke = ke;
                    last_rot = rot;
                    if sim.steps - steps_before >= min_steps && ke < threshold {
                        settled = true;
                        return true;
                    }
                    false
                })?;
                if !settled && done % settle.check_every.max(1) != 0 {
                    // The last steps were not checked (max_steps is not a multiple of check_every).
                    let (ke, rot) = sim.mean_kinetic_energy();
                    last_ke = ke;
                    last_rot = rot;
                    settled = done >= min_steps && ke < threshold;
                }
                if !settled {
                    eprintln!(
                        "warning: phases[{k}] Pack: not settled after {done} steps (mean translational kinetic energy {last_ke:.3e} J per particle, threshold {threshold:.3e} J); results describe the bed as it is"
                    );
                }
                phases_out.push(json!({"phase": "Pack", "inserted": n, "steps": done, "settled": settled,
                    "mean_translational_kinetic_energy_j": last_ke, "mean_rotational_kinetic_energy_j": last_rot, "kinetic_energy_threshold_j": threshold}));
            }
            Phase::Import { file, material, temperature } => {
                let path = ls.resolve(file);
                let rows = read_packing(&path).with_context(|| format!("phases[{k}].Import.file"))?;
                let mat = s.materials.iter().position(|m| &m.name == material).unwrap_or(0);
                import_packing(&mut sim.world, &rows, mat as u16, s.materials[mat].density, *temperature, &path)?;
                sim.set_time_step(s, 0.0)?;
                phases_out
                    .push(json!({"phase": "Import", "file": path.display().to_string(), "particles": rows.len()}));
            }
            Phase::Run { steps } => {
                let done = sim.run("run", *steps, 100, |_| false)?;
                phases_out.push(json!({"phase": "Run", "steps": done}));
            }
            Phase::Thermal { hot, cold, layers, method, heat, label, .. } => {
                // Porosity of the frozen bed (central region) for the Voronoi cone.
                refresh_contacts(&mut sim.world);
                let st = packing_stats(&mut sim.world);
                // A variant's heat settings, its own profile file.
                let variant = heat.as_ref().map(|h| {
                    let mut v = s.clone();
                    v.heat = Some(h.clone());
                    (v, label.clone().unwrap_or_default())
                });
                let profile = match &variant {
                    Some((_, l)) => opts.out_dir.join(format!("profile_{l}.csv")),
                    None => opts.out_dir.join("profile.csv"),
                };
                let r = crate::thermal::run_thermal_with(
                    &mut sim,
                    variant.as_ref().map(|v| &v.0).unwrap_or(s),
                    *hot,
                    *cold,
                    *layers,
                    method,
                    1.0 - st.packing_fraction,
                    Some(&profile),
                    registry,
                )
                .map_err(|e| anyhow::anyhow!("phases[{k}].{e:#}"))?;
                let v = serde_json::to_value(&r)?;
                if let Some((_, l)) = &variant {
                    let entry = results.entry("variants").or_insert_with(|| Value::Object(Map::new()));
                    if let Value::Object(m) = entry {
                        m.insert(format!("{l}_etc_w_per_m_k"), json!(r.etc_w_per_m_k));
                        m.insert(format!("{l}_etc_gradient_w_per_m_k"), json!(r.etc_gradient_w_per_m_k));
                        for (p, x) in &r.path_fractions {
                            m.insert(format!("{l}_{p}_share"), x.clone());
                        }
                    }
                    let mut ph = json!({"phase": "Thermal", "label": l});
                    if let (Value::Object(p), Value::Object(m)) = (&mut ph, &v) {
                        for (key, x) in m {
                            if key != "layers" {
                                p.insert(key.clone(), x.clone());
                            }
                        }
                    }
                    phases_out.push(ph);
                    continue;
                }
                crate::thermal::record_state(&mut sim.world, &r);
                if let Value::Object(m) = &v {
                    for key in [
                        "etc_w_per_m_k",
                        "etc_gradient_w_per_m_k",
                        "etc_over_k_fluid",
                        "path_fractions",
                        "energy_imbalance",
                    ] {
                        if let Some(x) = m.get(key) {
                            results.insert(key.into(), x.clone());
                        }
                    }
                    results.insert("solver".into(), json!(r.solver));
                    results.insert("solver_iterations".into(), json!(r.iterations));
                }
                results.insert("thermal".into(), v.clone());
                let mut ph = json!({"phase": "Thermal"});
                if let (Value::Object(p), Value::Object(m)) = (&mut ph, &v) {
                    for (key, x) in m {
                        if key != "layers" {
                            p.insert(key.clone(), x.clone());
                        }
                    }
                }
                phases_out.push(ph);
            }
            Phase::Freeze => {
                let mut q = sim.world.query::<&mut thermobed_systems::components::Velocity>();
                for mut v in q.iter_mut(&mut sim.world) {
                    *v = Default::default();
                }
                phases_out.push(json!({"phase": "Freeze"}));
            }
            Phase::Coupled { steps } => {
                refresh_contacts(&mut sim.world);
                let st = packing_stats(&mut sim.world);
                crate::thermal::install_coupled(&mut sim, s, 1.0 - st.packing_fraction, registry)
                    .map_err(|e| anyhow::anyhow!("phases[{k}].Coupled: {e:#}"))?;
                let done = sim.run("coupled", *steps, 100, |_| false)?;
                let b = sim.world.resource::<thermobed_systems::bodies::Bodies>();
                let n = b.len().max(1) as f64;
                let mean_t = b.temperature.iter().sum::<f64>() / n;
                let (lo, hi) =
                    b.temperature.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, c), &t| (a.min(t), c.max(t)));
                phases_out.push(json!({"phase": "Coupled", "steps": done, "mean_temperature_k": mean_t,
                    "min_temperature_k": lo, "max_temperature_k": hi,
                    "thermal_time_step_s": sim.world.resource::<thermobed_systems::thermal::ThermalClock>().dt}));
            }
            Phase::Export { file } => {
                let path = if file.is_absolute() { file.clone() } else { opts.out_dir.join(file) };
                export_packing(&mut sim.world, &path)?;
                phases_out.push(json!({"phase": "Export", "file": path.display().to_string()}));
            }
        }
        // A phase's transient buffers (a pour's wide neighbour list, its collision contacts) are
        // freed by now; hand their pages back so a long run holds what the next phase needs.
        release_free_memory();
        if opts.bed_only && matches!(phase, Phase::Pack { .. } | Phase::Import { .. }) {
            break;
        }
    }
    refresh_contacts(&mut sim.world);
    let stats = packing_stats(&mut sim.world);
    let wall = start.elapsed().as_secs_f64();
    results.insert("scenario".into(), json!(s.name));
    results.insert("scenario_file".into(), json!(ls.path.display().to_string()));
    results.insert("seed".into(), json!(s.seed));
    results.insert("threads".into(), json!(rayon::current_num_threads()));
    results.insert("particles".into(), json!(sim.particle_count()));
    results.insert("packing_fraction".into(), json!(stats.packing_fraction));
    results.insert("coordination_number".into(), json!(stats.coordination_number));
    results.insert("packing".into(), serde_json::to_value(&stats)?);
    results.insert("steps".into(), json!(sim.steps));
    results.insert("simulated_time_s".into(), json!(sim.steps as f64 * sim.time_step.time_step_s));
    results.insert("time_step".into(), serde_json::to_value(sim.time_step)?);
    results.insert("neighbor_rebuilds".into(), json!(sim.world.resource::<NeighborList>().builds));
    let np = *sim.world.resource::<thermobed_systems::narrowphase::NarrowphaseStats>();
    if np.solves + np.rejected + np.capped + np.skipped > 0 {
        results.insert(
            "ellipsoid_contacts".into(),
            json!({"solves": np.solves, "rejected_by_support_bound": np.rejected,
                "skipped_by_standing_proof": np.skipped, "fallbacks": np.fallbacks,
                "fallback_fraction": np.fallbacks as f64 / np.solves.max(1) as f64, "unconverged": np.unconverged,
                "newton_iterations_per_solve": np.iterations as f64 / np.solves.max(1) as f64, "r_eff_capped": np.capped,
                "normal_tolerance_rad": sim.world.resource::<thermobed_systems::narrowphase::NarrowphaseSettings>().normal_tolerance}),
        );
    }
    if s.heat.is_some() {
        results.insert("contact_stiffness".into(), crate::thermal::contact_stiffness_report(s));
    }
    results.insert("phases".into(), Value::Array(phases_out));
    results.insert("wall_time_s".into(), json!(wall));
    if opts.timings {
        results.insert("stage_timings".into(), stage_timings_json(sim.world.resource::<StageTimings>()));
    }
    crate::record::frame(&mut sim.world);
    crate::record::log(
        &mut sim.world,
        &format!("end: {} steps, packing fraction {:.4}", sim.steps, stats.packing_fraction),
    );
    crate::record::finish(&mut sim.world, &opts.out_dir)?;
    if record {
        results.insert("recording".into(), json!(opts.out_dir.join(crate::record::RECORDING).display().to_string()));
    }
    Ok(RunOutcome { sim, results, stats })
}

fn stage_timings_json(t: &StageTimings) -> Value {
    let mut m = Map::new();
    for st in thermobed_systems::timings::Stage::ALL {
        m.insert(st.name().into(), json!(t.total[st as usize].as_secs_f64()));
    }
    Value::Object(m)
}

/// Create the output folder and check that it is writable, before anything runs.
pub fn prepare_out_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create output folder {}", dir.display()))?;
    let probe = dir.join(".thermobed-write-test");
    std::fs::write(&probe, b"").with_context(|| format!("output folder {} is not writable", dir.display()))?;
    let _ = std::fs::remove_file(probe);
    Ok(())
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
    peak_rss_bytes, release_free_memory, reset_peak_rss, rss_anon_bytes, rss_bytes, rss_file_bytes,
};

fn phase_name(p: &Phase) -> &'static str {
    match p {
        Phase::Pack { .. } => "Pack",
        Phase::Import { .. } => "Import",
        Phase::Run { .. } => "Run",
        Phase::Export { .. } => "Export",
        Phase::Thermal { .. } => "Thermal",
        Phase::Freeze => "Freeze",
        Phase::Coupled { .. } => "Coupled",
    }
}

/// A global allocator that counts the live heap bytes (and their high-water mark) on top of the
/// system allocator. The `thermobed` binary installs it so that `bench` can report heap use next
/// to RSS (RSS also holds freed-but-kept allocator pages, touched code pages and thread stacks).
pub struct CountingAlloc;

static HEAP_LIVE: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
static HEAP_PEAK: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
static HEAP_COUNTING: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

impl CountingAlloc {
    #[inline]
    fn grew(by: usize) {
        use std::sync::atomic::Ordering::Relaxed;
        let now = HEAP_LIVE.fetch_add(by, Relaxed) + by;
        if now > HEAP_PEAK.load(Relaxed) {
            HEAP_PEAK.fetch_max(now, Relaxed);
        }
    }
}

// SAFETY: every call is forwarded to the system allocator unchanged; only counters are updated.
unsafe impl std::alloc::GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, l: std::alloc::Layout) -> *mut u8 {
        let p = unsafe { std::alloc::System.alloc(l) };
        if !p.is_null() {
            Self::grew(l.size());
        }
        p
    }
    unsafe fn alloc_zeroed(&self, l: std::alloc::Layout) -> *mut u8 {
        let p = unsafe { std::alloc::System.alloc_zeroed(l) };
        if !p.is_null() {
            Self::grew(l.size());
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: std::alloc::Layout) {
        unsafe { std::alloc::System.dealloc(p, l) };
        HEAP_LIVE.fetch_sub(l.size(), std::sync::atomic::Ordering::Relaxed);
    }
    unsafe fn realloc(&self, p: *mut u8, l: std::alloc::Layout, new: usize) -> *mut u8 {
        let q = unsafe { std::alloc::System.realloc(p, l, new) };
        if !q.is_null() {
            if new >= l.size() {
                Self::grew(new - l.size());
            } else {
                HEAP_LIVE.fetch_sub(l.size() - new, std::sync::atomic::Ordering::Relaxed);
            }
        }
        q
    }
}

impl CountingAlloc {
    /// Mark the counters as meaningful (call once from `main` of a binary that installs it).
    pub fn enable() {
        HEAP_COUNTING.store(true, std::sync::atomic::Ordering::Relaxed);
    }
}

/// Live heap bytes and their high-water mark since the last [`reset_heap_peak`], if the binary
/// installed [`CountingAlloc`].
pub fn heap_bytes() -> Option<(usize, usize)> {
    use std::sync::atomic::Ordering::Relaxed;
    HEAP_COUNTING.load(Relaxed).then(|| (HEAP_LIVE.load(Relaxed), HEAP_PEAK.load(Relaxed)))
}

/// Restart the heap high-water mark from the live bytes now.
pub fn reset_heap_peak() {
    use std::sync::atomic::Ordering::Relaxed;
    HEAP_PEAK.store(HEAP_LIVE.load(Relaxed), Relaxed);
}

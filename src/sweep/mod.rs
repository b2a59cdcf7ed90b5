//! Parameter sweeps: every combination of the listed values of some fields of a scenario, each run
//! as its own case.
//!
//! ```ron
//! sweep: Some((parameters: [
//!     (path: "materials[0].conductivity", values: [10.0, 38.0, 100.0]),
//!     (path: "phases[2].Thermal.hot", values: [310.0, 400.0]),
//! ])),
//! ```
//!
//! A case is the scenario's text with the value of each swept field replaced by the case's value
//! text (and `sweep: None`), parsed and validated like any scenario file, so a swept value is
//! written exactly as it would be in the file. A field must be written in the scenario to be swept.
//! A value of a field written `Some(x)` replaces `x` (a value `None` or `Some(..)` replaces the
//! whole `Some(x)`), and a value of a field written `None` becomes `Some(value)`. The first
//! parameter varies slowest: cases are numbered as nested loops in the order the parameters are
//! written.
//!
//! Output: `<out>/case_NNN/` per case (its `results.json`, `profile.csv`, exports, and `case.ron`,
//! the case as a scenario of its own), `<out>/sweep.csv` (one row per case: the values as written
//! and the scalar results) and `<out>/plots/*.png` (each main result against each numeric
//! parameter, one line per combination of the other parameters). `<out>/sweep.json` describes the
//! sweep (the scenario file, the swept paths, each case's folder and values) for [`gather`], and a
//! failed case leaves its error in `case_NNN/error.txt`.
//!
//! A sweep is three steps, which the local sweep runs one after the other and `thermobed submit`
//! (crate::slurm) runs as Slurm jobs: [`write_cases`], [`run_bed`] and [`run_case`] for each case,
//! then [`gather`], which builds `sweep.csv` and the plots from the case folders alone.
//!
//! When every swept field is thermal-only (under `heat`, inside a `Thermal` phase, a material's
//! `conductivity`, `heat_capacity`, `emissivity`, `real_youngs_modulus` or `library`, or an initial
//! temperature), the phases before the first `Thermal` phase run once, into `<out>/bed/`, and each
//! case starts from an `Import` of that bed instead.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::{anyhow, Context, Result};
use serde_json::{json, Map, Value};

use crate::models::ModelRegistry;
use crate::run::{prepare_out_dir, run_scenario_with, write_results, RunOptions};
use crate::scenario::{self, LoadedScenario, Phase, Scenario, ScenarioError};

pub use crate::scenario::{SweepParameter, SweepSpec};

mod gather;
mod plan;
pub use gather::*;
pub use plan::*;

/// Most cases a sweep may have.
pub const MAX_CASES: usize = 10_000;

/// Name of the bed's packing in `<out>/bed/` when the bed is shared.
pub const BED_PACKING: &str = "bed_packing.txt";

/// One case of a sweep.
#[derive(Clone, Debug)]
pub struct SweepCase {
    /// From 0, in the order of nested loops over the parameters (the last one fastest).
    pub index: usize,
    /// Index into each parameter's values.
    pub choice: Vec<usize>,
    /// Each parameter's value text, as written in the sweep.
    pub values: Vec<String>,
    /// The case as a scenario file: the original text with the values substituted, `sweep: None`.
    pub text: String,
    /// The parsed, validated case (path and base folder those of the sweep's scenario).
    pub scenario: LoadedScenario,
}

impl SweepCase {
    /// `path = value, path = value`.
    pub fn describe(&self, paths: &[String]) -> String {
        paths.iter().zip(&self.values).map(|(p, v)| format!("{p} = {}", one_line(v))).collect::<Vec<_>>().join(", ")
    }

    /// `case_NNN`.
    pub fn folder_name(&self) -> String {
        format!("case_{:03}", self.index)
    }
}

/// How the bed is shared between cases.
#[derive(Clone, Debug)]
pub struct BedReuse {
    /// The leading phases (before the first `Thermal`) that build the bed, run once.
    pub phases: usize,
    /// The bed's material (single-material beds only).
    pub material: String,
}

/// An expanded, checked sweep.
#[derive(Clone, Debug)]
pub struct SweepPlan {
    /// The swept paths, in the order written.
    pub paths: Vec<String>,
    pub cases: Vec<SweepCase>,
    /// Set when only thermal fields vary and the bed can be shared.
    pub bed: Option<BedReuse>,
    /// Why the bed is not shared although only thermal fields vary.
    pub note: Option<String>,
}

/// Where and how to run a sweep.
#[derive(Clone, Debug, Default)]
pub struct SweepOptions {
    /// Output folder (created if missing).
    pub out_dir: PathBuf,
    /// Worker threads [default: rayon's global pool size, i.e. all cores or RAYON_NUM_THREADS].
    pub threads: Option<usize>,
    /// Collect per-stage timings in each case.
    pub timings: bool,
}

/// What one case produced.
#[derive(Clone, Debug)]
pub struct CaseOutcome {
    pub index: usize,
    pub folder: PathBuf,
    /// The case's `results.json`, or the error that stopped it.
    pub results: Result<Map<String, Value>, String>,
}

/// What a sweep produced.
#[derive(Clone, Debug)]
pub struct SweepOutcome {
    pub plan: SweepPlan,
    pub cases: Vec<CaseOutcome>,
    /// `<out>/bed/` when the bed was shared.
    pub bed_dir: Option<PathBuf>,
    pub csv: PathBuf,
    pub plots: Vec<PathBuf>,
    pub wall_time_s: f64,
}

// ---------------------------------------------------------------------------------------------
// Running.

/// Check what the cases need from outside their text before anything runs: `Import` files, heat
/// models.
pub fn check_cases(ls: &LoadedScenario, plan: &SweepPlan, registry: &ModelRegistry) -> Result<()> {
    let in_case = |mut e: ScenarioError, c: &SweepCase| {
        e.message += &format!(" (in sweep case {}: {})", c.index, c.describe(&plan.paths));
        e
    };
    for c in &plan.cases {
        scenario::preflight(&c.scenario)?;
        crate::estimate::check_memory(&c.scenario, &crate::estimate::estimate(&c.scenario))
            .map_err(|e| in_case(e, c))?;
        if c.scenario.scenario.heat.is_some() {
            crate::thermal::heat_models(&c.scenario.scenario, registry)
                .map_err(|e| in_case(ls.annotate(&format!("{e:#}")), c))?;
        }
    }
    Ok(())
}

/// Name of the sweep's description in its output folder: the scenario file, the swept paths, each
/// case's folder and values, whether the bed is shared. `gather` reads it.
pub const MANIFEST: &str = "sweep.json";

/// Name of the file a failed case (or a failed shared bed) leaves in its folder: the error.
pub const ERROR_FILE: &str = "error.txt";

/// One case as `sweep.json` lists it.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct ManifestCase {
    pub index: usize,
    /// `case_NNN`, relative to the sweep's folder.
    pub folder: String,
    /// Each parameter's value text, as written in the sweep.
    pub values: Vec<String>,
    /// Index into each parameter's values.
    pub choice: Vec<usize>,
}

/// The contents of `sweep.json`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Manifest {
    /// The scenario's name.
    pub scenario: String,
    /// The scenario file, absolute.
    pub scenario_file: PathBuf,
    /// The swept paths, in the order written.
    pub paths: Vec<String>,
    /// Whether the cases start from the shared bed in `bed/`.
    pub bed_shared: bool,
    pub cases: Vec<ManifestCase>,
}

impl Manifest {
    fn of(ls: &LoadedScenario, plan: &SweepPlan) -> Manifest {
        Manifest {
            scenario: ls.scenario.name.clone(),
            scenario_file: std::path::absolute(&ls.path).unwrap_or_else(|_| ls.path.clone()),
            paths: plan.paths.clone(),
            bed_shared: plan.bed.is_some(),
            cases: plan
                .cases
                .iter()
                .map(|c| ManifestCase {
                    index: c.index,
                    folder: c.folder_name(),
                    values: c.values.clone(),
                    choice: c.choice.clone(),
                })
                .collect(),
        }
    }

    /// `path = value, ...` of case `index`.
    pub fn describe(&self, index: usize) -> String {
        self.paths
            .iter()
            .zip(&self.cases[index].values)
            .map(|(p, v)| format!("{p} = {}", one_line(v)))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Read `<dir>/sweep.json`.
    pub fn read(dir: &Path) -> Result<Manifest> {
        let path = dir.join(MANIFEST);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(anyhow!(
                "{} is not a sweep's folder: it has no {MANIFEST} (written by `thermobed run` or `thermobed submit` \
                     of a scenario with a sweep)",
                dir.display()
            ))
            }
            Err(e) => return Err(anyhow!("cannot read {}: {e}", path.display())),
        };
        serde_json::from_str(&text).map_err(|e| anyhow!("{}: not a sweep description: {e}", path.display()))
    }
}

/// The first line of a case's `case.ron` (a comment), then the case's text.
fn case_file_text(ls: &LoadedScenario, plan: &SweepPlan, case: &SweepCase) -> String {
    format!("// Sweep case {} of {}: {}\n", case.index, ls.path.display(), one_line(&case.describe(&plan.paths)))
        + &case.text
}

/// The case text of a `case.ron` (without its first line).
fn case_file_body(text: &str) -> &str {
    text.split_once('\n').map(|x| x.1).unwrap_or("")
}

/// Write the sweep's folder: `sweep.json` and each case's folder with its `case.ron`. A case whose
/// `case.ron` held another text (the scenario was edited) loses its earlier `results.json` and
/// `error.txt`, so that nothing of the earlier case is taken for this one. Returns the folder,
/// absolute.
pub fn write_cases(ls: &LoadedScenario, plan: &SweepPlan, out: &Path) -> Result<PathBuf> {
    prepare_out_dir(out)?;
    let out = std::fs::canonicalize(out).with_context(|| format!("cannot resolve {}", out.display()))?;
    let manifest = Manifest::of(ls, plan);
    crate::files::write_atomic(&out.join(MANIFEST), serde_json::to_string_pretty(&manifest)? + "\n")?;
    for case in &plan.cases {
        let folder = out.join(case.folder_name());
        prepare_out_dir(&folder)?;
        let file = folder.join("case.ron");
        let text = case_file_text(ls, plan, case);
        let before = std::fs::read_to_string(&file).ok();
        if before.as_deref().map(case_file_body) != Some(case.text.as_str()) {
            for f in ["results.json", ERROR_FILE] {
                let p = folder.join(f);
                if p.is_file() {
                    std::fs::remove_file(&p).with_context(|| format!("cannot remove {}", p.display()))?;
                }
            }
        }
        if before.as_deref() != Some(text.as_str()) {
            crate::files::write_atomic(&file, text)?;
        }
    }
    Ok(out)
}

/// The state of a folder's run: its `results.json` if complete, else why not.
pub fn run_state(folder: &Path) -> Result<Map<String, Value>, String> {
    let name = folder.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
    if let Ok(e) = std::fs::read_to_string(folder.join(ERROR_FILE)) {
        return Err(e.trim_end().to_string());
    }
    let path = folder.join("results.json");
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(format!("missing: {name} has no results.json (not run yet, still running, or killed)"))
        }
        Err(e) => return Err(format!("cannot read {}: {e}", path.display())),
    };
    let r: Map<String, Value> =
        serde_json::from_str(&text).map_err(|e| format!("{}: not a results file: {e}", path.display()))?;
    if r.get("complete") == Some(&Value::Bool(true)) {
        return Ok(r);
    }
    Err(match r.get("interrupted") {
        Some(i) => format!(
            "incomplete: stopped in phases[{}] {} at step {} ({})",
            i["phase_index"],
            i["phase"].as_str().unwrap_or(""),
            i["step"],
            i["at"].as_str().unwrap_or("")
        ),
        None => format!("incomplete: {} does not say \"complete\": true", path.display()),
    })
}

/// Whether a run's state is "never ran to the end" (as opposed to a failure with an error).
pub fn is_missing(state: &Result<Map<String, Value>, String>) -> bool {
    state.as_ref().err().is_some_and(|e| e.starts_with("missing: "))
}

/// The shared bed's folder and packing, in a sweep's folder `out`.
pub fn bed_packing(out: &Path) -> PathBuf {
    out.join("bed").join(BED_PACKING)
}

/// Whether the shared bed of `out` is built: its `results.json` complete and its packing there.
pub fn bed_is_complete(out: &Path) -> bool {
    run_state(&out.join("bed")).is_ok() && bed_packing(out).is_file()
}

/// Build the bed shared by the cases into `<out>/bed/` (phases before the first `Thermal`, then an
/// `Export` of the packing) on `threads` threads. On failure the error is also written to
/// `<out>/bed/error.txt`. Returns the packing.
pub fn run_bed(
    ls: &LoadedScenario,
    plan: &SweepPlan,
    out: &Path,
    threads: usize,
    timings: bool,
    registry: &ModelRegistry,
) -> Result<PathBuf> {
    let Some(b) = &plan.bed else {
        return Err(anyhow!("the sweep of {} does not share a bed", ls.path.display()));
    };
    let dir = out.join("bed");
    prepare_out_dir(&dir)?;
    let dir = std::fs::canonicalize(&dir).with_context(|| format!("cannot resolve {}", dir.display()))?;
    let mut bed = ls.clone();
    bed.scenario.sweep = None;
    bed.scenario.phases.truncate(b.phases);
    bed.scenario.phases.push(Phase::Export { file: PathBuf::from(BED_PACKING) });
    for f in [ERROR_FILE, "results.json", BED_PACKING] {
        let p = dir.join(f);
        if p.is_file() {
            std::fs::remove_file(&p).with_context(|| format!("cannot remove {}", p.display()))?;
        }
    }
    let run = || -> Result<PathBuf> {
        let o = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.max(1))
            .build()
            .context("cannot start the thread pool")?
            .install(|| {
                run_scenario_with(&bed, &RunOptions { out_dir: dir.clone(), timings, bed_only: false }, registry)
            })
            .map_err(|e| {
                anyhow!("{} (building the bed shared by the sweep's cases)", ls.annotate(&format!("{e:#}")))
            })?;
        let mut r = o.results;
        r.insert(
            "sweep_bed".into(),
            json!({"phases": b.phases, "packing": dir.join(BED_PACKING).display().to_string()}),
        );
        write_results(&dir, &r)?;
        if r.get("complete") != Some(&Value::Bool(true)) {
            return Err(anyhow!(
                "the bed shared by the sweep's cases was interrupted ({}); its cases cannot run",
                dir.join("results.json").display()
            ));
        }
        eprintln!(
            "sweep: bed built once ({} particles, packing fraction {:.4}, {:.1} s) in {}",
            o.sim.particle_count(),
            o.stats.packing_fraction,
            r["wall_time_s"].as_f64().unwrap_or(0.0),
            dir.display()
        );
        Ok(dir.join(BED_PACKING))
    };
    run().inspect_err(|e| {
        let _ = crate::files::write_atomic(&dir.join(ERROR_FILE), format!("{e:#}\n"));
    })
}

/// Run a planned sweep: write the case folders, build the shared bed (if any), run the cases,
/// `min(threads, cases)` at a time, each in its own rayon pool (of one thread when there are at
/// least as many cases as threads); then gather `sweep.csv` and the plots from the case folders.
pub fn run_sweep(
    ls: &LoadedScenario,
    plan: SweepPlan,
    opts: &SweepOptions,
    registry: &ModelRegistry,
) -> Result<SweepOutcome> {
    let start = Instant::now();
    let threads = opts.threads.unwrap_or_else(rayon::current_num_threads).max(1);
    let out = write_cases(ls, &plan, &opts.out_dir)?;
    let mut bed_dir = None;
    if plan.bed.is_some() {
        run_bed(ls, &plan, &out, threads, opts.timings, registry)?;
        bed_dir = Some(out.join("bed"));
    }
    let n = plan.cases.len();
    let workers = threads.min(n).max(1);
    let per_pool = (threads / workers).max(1);
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    std::thread::scope(|sc| {
        for _ in 0..workers {
            sc.spawn(|| {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(per_pool).build();
                loop {
                    // SIGINT/SIGTERM: no new case starts (a running one stops at its step boundary).
                    if crate::interrupt::requested() {
                        break;
                    }
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    if i >= n {
                        break;
                    }
                    let case = &plan.cases[i];
                    let t0 = Instant::now();
                    let results = match &pool {
                        Ok(p) => p.install(|| run_case(ls, &plan, case, &out, opts.timings, registry)),
                        Err(e) => Err(format!("cannot start the thread pool: {e}")),
                    };
                    let k = done.fetch_add(1, Ordering::SeqCst) + 1;
                    match &results {
                        Ok(r) => eprintln!(
                            "sweep: case {i} done ({k}/{n}; {}): {}{:.1} s",
                            case.describe(&plan.paths),
                            r.get("etc_w_per_m_k")
                                .and_then(Value::as_f64)
                                .map(|x| format!("ETC {x:.5} W/(m K), "))
                                .unwrap_or_default(),
                            t0.elapsed().as_secs_f64()
                        ),
                        Err(e) => eprintln!("sweep: case {i} failed ({k}/{n}; {}): {e}", case.describe(&plan.paths)),
                    }
                }
            });
        }
    });
    let g = gather(&out)?;
    Ok(SweepOutcome {
        plan,
        cases: g.cases,
        bed_dir,
        csv: g.csv,
        plots: g.plots,
        wall_time_s: start.elapsed().as_secs_f64(),
    })
}

/// Run one case into `<out>/case_NNN/` (written by [`write_cases`]), from the shared bed
/// `<out>/bed/` when the plan shares it. The earlier run's files in the folder are removed first;
/// the results are written to `results.json`, or the error to `error.txt`. Returns the results or
/// the error (the case's description appended).
pub fn run_case(
    ls: &LoadedScenario,
    plan: &SweepPlan,
    case: &SweepCase,
    out: &Path,
    timings: bool,
    registry: &ModelRegistry,
) -> Result<Map<String, Value>, String> {
    let folder = out.join(case.folder_name());
    let r = run_case_in(ls, plan, case, out, &folder, timings, registry)
        .map_err(|e| format!("{e} (in sweep case {}: {})", case.index, case.describe(&plan.paths)));
    if let Err(e) = &r {
        let _ = crate::files::write_atomic(&folder.join(ERROR_FILE), format!("{e}\n"));
    }
    r
}

fn run_case_in(
    ls: &LoadedScenario,
    plan: &SweepPlan,
    case: &SweepCase,
    out: &Path,
    folder: &Path,
    timings: bool,
    registry: &ModelRegistry,
) -> Result<Map<String, Value>, String> {
    prepare_out_dir(folder).map_err(|e| format!("{e:#}"))?;
    let file = folder.join("case.ron");
    match std::fs::read_to_string(&file) {
        Ok(t) if case_file_body(&t) == case.text => {}
        Ok(_) => {
            return Err(format!(
                "{} is not this case of {} any more (the scenario was edited after the case folders were written); \
                 write them again (`thermobed submit` or `thermobed run`)",
                file.display(),
                ls.path.display()
            ))
        }
        Err(e) => return Err(format!("cannot read {}: {e}", file.display())),
    }
    let mut cs = case.scenario.clone();
    for f in [ERROR_FILE] {
        let p = folder.join(f);
        if p.is_file() {
            std::fs::remove_file(&p).map_err(|e| format!("cannot remove {}: {e}", p.display()))?;
        }
    }
    crate::run::clear_previous_outputs(&cs, folder).map_err(|e| format!("{e:#}"))?;
    // Exports into sub-folders of the case folder: the folders are new.
    for p in &cs.scenario.phases {
        if let Phase::Export { file } = p {
            if let Some(parent) = file.parent().filter(|d| file.is_relative() && !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(folder.join(parent))
                    .map_err(|e| format!("cannot create {}: {e}", parent.display()))?;
            }
        }
    }
    let bed_file = plan.bed.as_ref().map(|_| bed_packing(out));
    if let (Some(b), Some(file)) = (&plan.bed, &bed_file) {
        if !file.is_file() {
            return Err(format!(
                "the shared bed {} is missing: the bed has not been built (or its run failed: see {})",
                file.display(),
                out.join("bed").display()
            ));
        }
        let temperature = bed_temperature(&cs.scenario, b.phases).unwrap_or(300.0);
        let import = Phase::Import { file: file.clone(), material: b.material.clone(), temperature };
        cs.scenario.phases.splice(..b.phases, [import]);
    }
    let o = run_scenario_with(&cs, &RunOptions { out_dir: folder.to_path_buf(), timings, bed_only: false }, registry)
        .map_err(|e| ls.annotate(&format!("{e:#}")).to_string())?;
    let mut r = o.results;
    let values: Map<String, Value> =
        plan.paths.iter().zip(&case.values).map(|(p, v)| (p.clone(), Value::String(v.clone()))).collect();
    r.insert(
        "sweep".into(),
        json!({
            "case": case.index,
            "values": values,
            "bed_reused": bed_file.is_some(),
            "bed_packing": bed_file.map(|f| f.display().to_string()),
            "case_scenario": file.display().to_string(),
        }),
    );
    write_results(folder, &r).map_err(|e| format!("{e:#}"))?;
    Ok(r)
}

/// What `gather` found and wrote.

/// The `run` command for a scenario with a sweep: check every case, run them into `out_dir`, and
/// print a summary. Nothing is written before every case has been checked.
pub fn run_sweep_cli(
    ls: &LoadedScenario,
    out_dir: &Path,
    threads: Option<usize>,
    registry: &ModelRegistry,
) -> Result<()> {
    let plan = plan(ls)?;
    check_cases(ls, &plan, registry)?;
    if let Some(n) = &plan.note {
        eprintln!("note: {n}");
    }
    let t = threads.unwrap_or_else(rayon::current_num_threads).max(1);
    let n = plan.cases.len();
    eprintln!(
        "sweep: {n} cases of {} ({}), {} at a time{}",
        ls.scenario.name,
        plan.paths.join(" × "),
        t.min(n),
        if plan.bed.is_some() { "; only thermal fields vary: the bed is built once and shared" } else { "" }
    );
    // Ctrl-C or SIGTERM from here on: the running cases stop at their next step boundary (their
    // results.json marked "complete": false), no further case starts, sweep.csv is gathered from
    // what there is, and the command exits 130.
    crate::interrupt::install();
    let r = run_sweep(ls, plan, &SweepOptions { out_dir: out_dir.to_path_buf(), threads, timings: false }, registry);
    if crate::interrupt::requested() {
        let g = gather(out_dir);
        let (done, stopped, not_run) = match &g {
            Ok(g) => (
                g.cases.iter().filter(|c| c.results.is_ok()).count(),
                g.cases
                    .iter()
                    .filter(|c| c.results.as_ref().is_err_and(|e| e.starts_with("incomplete: ")))
                    .map(|c| c.index.to_string())
                    .collect::<Vec<_>>(),
                g.missing().iter().map(|c| c.index.to_string()).collect::<Vec<_>>(),
            ),
            Err(_) => (0, Vec::new(), (0..n).map(|i| i.to_string()).collect()),
        };
        eprintln!(
            "interrupted: {done} of {n} cases complete; stopped during the case (results.json \"complete\": false): {}; \
             not run: {}; {}",
            if stopped.is_empty() { "none".to_string() } else { stopped.join(", ") },
            if not_run.is_empty() { "none".to_string() } else { not_run.join(", ") },
            match &g {
                Ok(g) => format!("wrote {} (the cases not complete have their state in its `error` column)", g.csv.display()),
                Err(e) => format!("no sweep.csv: {e:#}"),
            }
        );
        std::process::exit(130);
    }
    let o = r?;
    let failed: Vec<&CaseOutcome> = o.cases.iter().filter(|c| c.results.is_err()).collect();
    let mut stdout = std::io::stdout();
    let _ = writeln!(
        stdout,
        "{}: {} cases ({} failed){} in {:.1} s",
        ls.scenario.name,
        o.cases.len(),
        failed.len(),
        if o.bed_dir.is_some() { ", bed shared" } else { "" },
        o.wall_time_s
    );
    let _ = writeln!(stdout, "wrote {}", o.csv.display());
    if !o.plots.is_empty() {
        let _ = writeln!(stdout, "wrote {} plots in {}", o.plots.len(), out_dir.join("plots").display());
    }
    if let Some(c) = failed.first() {
        return Err(anyhow!(
            "{}; {} of {} cases failed (see {})",
            c.results.as_ref().err().cloned().unwrap_or_default(),
            failed.len(),
            o.cases.len(),
            o.csv.display()
        ));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// The steps of a sweep run one at a time (a Slurm job each), and the gathering by hand.

/// The sweep of a folder written by [`write_cases`]: its description, and the plan made again
/// from the scenario file it names, checked to be the same sweep.
fn plan_of_folder(out: &Path, registry: &ModelRegistry) -> Result<(Manifest, LoadedScenario, SweepPlan)> {
    let m = Manifest::read(out)?;
    let ls = scenario::load(&m.scenario_file)?;
    let plan = plan(&ls)?;
    check_cases(&ls, &plan, registry)?;
    if plan.paths != m.paths || plan.cases.len() != m.cases.len() || plan.bed.is_some() != m.bed_shared {
        return Err(anyhow!(
            "{} no longer has the sweep of {} (its swept fields or cases changed); write the folder again \
             (`thermobed submit` or `thermobed run`)",
            m.scenario_file.display(),
            out.join(MANIFEST).display()
        ));
    }
    Ok((m, ls, plan))
}

/// Build the shared bed of the sweep folder `out` (what the Slurm bed job runs).
pub fn run_bed_task(out: &Path, threads: usize, registry: &ModelRegistry) -> Result<()> {
    let (_, ls, plan) = plan_of_folder(out, registry).inspect_err(|e| {
        if out.join(MANIFEST).is_file() && std::fs::create_dir_all(out.join("bed")).is_ok() {
            let _ = crate::files::write_atomic(&out.join("bed").join(ERROR_FILE), format!("{e:#}\n"));
        }
    })?;
    crate::interrupt::install();
    let p = run_bed(&ls, &plan, out, threads, false, registry)?;
    println!("wrote {}", p.display());
    Ok(())
}

/// Run case `index` of the sweep folder `out` (what a task of the Slurm array runs). An error is
/// also written to the case's `error.txt`, so that `gather` lists it.
pub fn run_case_task(out: &Path, index: usize, threads: usize, registry: &ModelRegistry) -> Result<()> {
    let m = Manifest::read(out)?;
    let Some(mc) = m.cases.get(index) else {
        return Err(anyhow!(
            "{} has cases 0 to {}; there is no case {index}",
            out.display(),
            m.cases.len().saturating_sub(1)
        ));
    };
    let folder = out.join(&mc.folder);
    let (_, ls, plan) = plan_of_folder(out, registry).inspect_err(|e| {
        let _ = crate::files::write_atomic(
            &folder.join(ERROR_FILE),
            format!("{e:#} (in sweep case {index}: {})\n", m.describe(index)),
        );
    })?;
    crate::interrupt::install();
    let case = &plan.cases[index];
    let t0 = Instant::now();
    let pool =
        rayon::ThreadPoolBuilder::new().num_threads(threads.max(1)).build().context("cannot start the thread pool")?;
    let r = pool.install(|| run_case(&ls, &plan, case, out, false, registry)).map_err(|e| anyhow!(e))?;
    let mut stdout = std::io::stdout();
    if r.get("complete") != Some(&Value::Bool(true)) {
        let _ = writeln!(
            stdout,
            "case {index} ({}) interrupted; wrote {}",
            case.describe(&plan.paths),
            folder.join("results.json").display()
        );
        std::process::exit(130);
    }
    let _ = writeln!(
        stdout,
        "case {index} ({}): {}{:.1} s; wrote {}",
        case.describe(&plan.paths),
        r.get("etc_w_per_m_k").and_then(Value::as_f64).map(|x| format!("ETC {x:.5} W/(m K), ")).unwrap_or_default(),
        t0.elapsed().as_secs_f64(),
        folder.join("results.json").display()
    );
    Ok(())
}

/// The `gather` command: gather `out`, list the cases that failed or are missing, and fail if any.
pub fn gather_cli(out: &Path) -> Result<()> {
    let g = gather(out)?;
    let mut stdout = std::io::stdout();
    let (failed, missing) = (g.failed(), g.missing());
    let n = g.cases.len();
    let _ = writeln!(
        stdout,
        "{}: {n} cases, {} complete, {} failed, {} missing",
        g.manifest.scenario,
        n - failed.len() - missing.len(),
        failed.len(),
        missing.len()
    );
    if let Some(e) = &g.bed_error {
        let _ = writeln!(stdout, "shared bed {}: {e}", out.join("bed").display());
    }
    for c in failed.iter().chain(&missing) {
        let _ = writeln!(
            stdout,
            "case {} ({}): {}",
            c.index,
            g.manifest.describe(c.index),
            c.results.as_ref().err().cloned().unwrap_or_default()
        );
    }
    let _ = writeln!(stdout, "wrote {}", g.csv.display());
    if !g.plots.is_empty() {
        let _ = writeln!(stdout, "wrote {} plots in {}", g.plots.len(), out.join("plots").display());
    }
    if !failed.is_empty() || !missing.is_empty() {
        return Err(anyhow!(
            "{} of {n} cases failed and {} are missing (listed above; a failed case's error is also in its folder's \
             error.txt, and the Slurm logs are in slurm/logs/); `thermobed submit {} --out {}` runs them again and \
             skips the complete ones",
            failed.len(),
            missing.len(),
            g.manifest.scenario_file.display(),
            out.display()
        ));
    }
    Ok(())
}

/// A description of the sweep for the `check` command, after checking every case.
pub fn check_sweep(ls: &LoadedScenario, registry: &ModelRegistry) -> Result<String> {
    let plan = plan(ls)?;
    check_cases(ls, &plan, registry)?;
    let mut s = format!("sweep: {} cases over {}", plan.cases.len(), plan.paths.join(" × "));
    if plan.bed.is_some() {
        s += "; only thermal fields vary: the bed is built once and shared";
    }
    if let Some(n) = &plan.note {
        s += &format!("\nnote: {n}");
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_ends() {
        let t = "(a: 1.0, b: Some((x: [1, 2], y: \"a,)\")) /* c, */ , c: 'x')";
        let s = t.find("1.0").unwrap();
        assert_eq!(&t[s..value_end(t, s)], "1.0");
        let s = t.find("Some").unwrap();
        assert_eq!(&t[s..value_end(t, s)], "Some((x: [1, 2], y: \"a,)\"))");
        let s = t.find("'x'").unwrap();
        assert_eq!(&t[s..value_end(t, s)], "'x'");
        let t = "(a: r#\"q\"),\"#, // x, y\n b: 1)";
        assert_eq!(&t[4..value_end(t, 4)], "r#\"q\"),\"#");
        let t = "(a: Thermal(hot: 1) // note\n)";
        assert_eq!(&t[4..value_end(t, 4)], "Thermal(hot: 1)");
    }

    #[test]
    fn some_wrappers() {
        let t = "(k: Some( 38.0 ), e: Some(x))";
        let s = t.find("38").unwrap();
        assert_eq!(some_start(t, s), Some(4));
        assert_eq!(some_start(t, t.find("x)").unwrap()), Some(t.find("Some(x").unwrap()));
        assert!(is_option_literal("None") && is_option_literal("Some((a: 1))") && !is_option_literal("Something"));
    }

    #[test]
    fn thermal_only_paths() {
        for p in ["heat.gas", "heat", "materials[0].conductivity", "phases[2].Thermal.hot", "particles[1].temperature"]
        {
            assert!(is_thermal_only(p), "{p}");
        }
        for p in ["materials[0].density", "phases[0].Pack.settle.max_steps", "seed", "heating", "particles[0].count"] {
            assert!(!is_thermal_only(p), "{p}");
        }
    }

    #[test]
    fn repeats_are_merged_into_mean_and_scatter() {
        let m = mean_over_repeats(&[(1.0, 2.0), (2.0, 5.0), (1.0, 4.0), (2.0, 5.0), (1.0, 3.0), (3.0, 7.0)]);
        assert_eq!(m.len(), 3);
        assert_eq!((m[0].0, m[0].1, m[0].3), (1.0, 3.0, 3));
        assert!((m[0].2 - 1.0).abs() < 1e-15, "sample s.d. of 2, 4, 3 is 1: {}", m[0].2);
        assert_eq!((m[1].1, m[1].2, m[1].3), (5.0, 0.0, 2));
        assert_eq!((m[2].1, m[2].2, m[2].3), (7.0, 0.0, 1));
        assert!(is_seed_path("seed") && !is_seed_path("particles[0].seed_offset"));
    }

    #[test]
    fn numbers() {
        assert_eq!(numeric_value("38.0"), Some(38.0));
        assert_eq!(numeric_value("Some(1e5)"), Some(1e5));
        assert_eq!(numeric_value("\"air\""), None);
        assert_eq!(file_stem("phases[2].Thermal.hot"), "phases_2_Thermal_hot");
    }
}

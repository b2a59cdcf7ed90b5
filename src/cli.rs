//! The `thermobed` command line, as a library function so that programs with plug-in heat models
//! get the same CLI: `fn main() -> ExitCode { crate::cli::main_with(registry) }`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{anyhow, Context, Result};
use clap::{Parser, Subcommand};

use crate::models::ModelRegistry;
use crate::run::{peak_rss_bytes, prepare_out_dir, rss_bytes, run_scenario_with, write_results, RunOptions};
use crate::scenario::{self, Phase};

static REGISTRY: std::sync::OnceLock<ModelRegistry> = std::sync::OnceLock::new();

fn registry() -> &'static ModelRegistry {
    REGISTRY.get_or_init(ModelRegistry::builtin)
}

#[derive(Parser)]
#[command(
    name = "thermobed",
    version,
    about = "DEM simulation of packed beds of spheres and ellipsoids with heat transfer"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario; writes results.json (and what its phases export) into the output folder.
    Run {
        /// Scenario file (RON).
        scenario: PathBuf,
        /// Output folder [default: out/<scenario name>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads [default: all cores].
        #[arg(long)]
        threads: Option<usize>,
        /// Print per-stage timings at the end.
        #[arg(long)]
        timings: bool,
        /// Do not write the rerun recording `bed.rrd`.
        #[arg(long)]
        no_record: bool,
    },
    /// Run a sweep's cases on a Slurm cluster: write the case folders, then submit an array job (one
    /// task per case not complete yet), a job for the shared bed the cases wait for, and a job that
    /// gathers sweep.csv and the plots after them. Prints the job ids and where the logs go.
    Submit {
        /// Scenario file (RON) with a sweep.
        scenario: PathBuf,
        /// The sweep's folder [default: out/<scenario name>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Slurm partition of the jobs [default: the cluster's default].
        #[arg(long)]
        partition: Option<String>,
        /// Time limit of each job, in Slurm's format (30, 2:00:00, 1-00:00:00) [default: the partition's].
        #[arg(long)]
        time: Option<String>,
        /// CPUs of each case (the case runs on that many threads).
        #[arg(long, default_value_t = 1)]
        cpus_per_case: usize,
        /// Write the case folders and the job scripts (and slurm/submit.sh), submit nothing.
        #[arg(long)]
        dry_run: bool,
    },
    /// Gather a sweep's folder: sweep.csv and the plots from its case folders (after a Slurm array,
    /// or a local sweep); lists the failed and missing cases, and exits 2 if there are any.
    Gather {
        /// The sweep's folder (the one holding sweep.json).
        dir: PathBuf,
    },
    /// One case of a sweep folder written by `submit` (what a task of its array job runs).
    #[command(hide = true)]
    SweepCase {
        dir: PathBuf,
        index: usize,
        #[arg(long, default_value_t = 1)]
        threads: usize,
    },
    /// The shared bed of a sweep folder written by `submit` (what its bed job runs).
    #[command(hide = true)]
    SweepBed {
        dir: PathBuf,
        #[arg(long, default_value_t = 1)]
        threads: usize,
    },
    /// Build the scenario's bed (pack and settle, or import), then time steps of the settled bed.
    /// Last line: `particle_steps_per_s=X particles=N threads=T peak_rss_bytes=M`.
    Bench {
        scenario: PathBuf,
        #[arg(long)]
        threads: Option<usize>,
        /// Steps to time.
        #[arg(long, default_value_t = 10_000)]
        steps: u64,
        /// Print per-stage timings of the timed steps.
        #[arg(long)]
        timings: bool,
    },
    /// Parse and validate a scenario and print its phases and estimates (memory, steps, time,
    /// recording); refuses what `run` would refuse before it starts. Runs nothing.
    Check {
        scenario: PathBuf,
        /// Output folder the run would write into, for the disk-space check of the recording
        /// [default: out/<scenario name>].
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Compare the ETC of the validation beds with measured data and with ZBS: runs every
    /// scenario of the folder, writes validation.{csv,json,md} and parity.png.
    /// What each approximation of a scene costs and buys: a ladder of settings per knob against
    /// its reference, with wall time and ETC error (tradeoffs.csv, .json, .md, .png).
    Tradeoffs {
        scenario: PathBuf,
        /// Output folder (default: out/<scenario name>_tradeoffs).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Relative ETC error acceptable: the cheapest setting within it is picked per knob.
        #[arg(long, default_value_t = 0.02)]
        tolerance: f64,
        /// Only these knobs (comma-separated; default: every one that applies).
        #[arg(long, value_delimiter = ',')]
        knobs: Option<Vec<String>>,
        /// Wall-time budget [s]: pours estimated to exceed it are skipped and listed.
        #[arg(long, default_value_t = 600.0)]
        budget: f64,
        /// Seeds of the reference pour for the seed-to-seed scatter.
        #[arg(long, default_value_t = 3)]
        seeds: usize,
        #[arg(long)]
        threads: Option<usize>,
    },
    Validate {
        /// Folder of validation scenarios (with `reference` rows).
        #[arg(long, default_value = "scenarios/validation")]
        dir: PathBuf,
        /// Output folder.
        #[arg(long, default_value = "out/validation")]
        out: PathBuf,
        /// Smoke version: each bed a quarter of its particles in a box half as wide.
        #[arg(long)]
        quick: bool,
        /// One gas-gap model (RON, as `heat.gas_gap` takes it, e.g. "FluidLens()") for every bed.
        #[arg(long)]
        gas_gap: Option<String>,
        #[arg(long)]
        threads: Option<usize>,
    },
}

/// `println!` that ignores a closed stdout (`thermobed check x.ron | head -1`) instead of panicking.
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

/// Run `f` on a worker of a pool of `n` threads: the step loop itself then runs inside the pool,
/// so each parallel loop starts without a hand-off from an outside thread.
fn in_pool<T: Send>(n: Option<usize>, f: impl FnOnce() -> Result<T> + Send) -> Result<T> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = n {
        anyhow::ensure!(n >= 1, "--threads must be at least 1");
        b = b.num_threads(n);
    }
    b.build().context("cannot start the thread pool")?.install(f)
}

/// Run the command line with the heat models of `registry` (built-ins plus plug-ins).
pub fn main_with(registry: ModelRegistry) -> ExitCode {
    let _ = REGISTRY.set(registry);
    let cli = Cli::parse();
    match real_main(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One paragraph: the causes joined by ": ".
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn real_main(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Check { scenario, out } => {
            for line in check(&scenario, out.as_deref(), registry())? {
                say!("{line}");
            }
            Ok(())
        }
        Command::Run { scenario, out, threads: t, timings, no_record } => {
            run_command(&scenario, out, t, timings, no_record)
        }
        Command::Submit { scenario, out, partition, time, cpus_per_case, dry_run } => {
            let ls = load_for_run(&scenario)?;
            let out_dir = out.unwrap_or_else(|| PathBuf::from("out").join(&ls.scenario.name));
            let o = crate::slurm::SubmitOptions { out_dir, partition, time, cpus_per_case, dry_run };
            crate::slurm::submit_cli(&ls, &o, registry())
        }
        Command::Gather { dir } => crate::sweep::gather_cli(&dir),
        Command::SweepCase { dir, index, threads } => {
            check_threads(Some(threads))?;
            crate::sweep::run_case_task(&dir, index, threads, registry())
        }
        Command::SweepBed { dir, threads } => {
            check_threads(Some(threads))?;
            crate::sweep::run_bed_task(&dir, threads, registry())
        }
        Command::Tradeoffs { scenario, out, tolerance, knobs, budget, seeds, threads: t } => {
            check_threads(t)?;
            let o = crate::tradeoffs::TradeoffOptions {
                out_dir: PathBuf::new(),
                tolerance,
                knobs,
                budget_s: budget,
                seeds,
            };
            crate::tradeoffs::check_options(&o)?;
            let ls = scenario::load(&scenario)?;
            let out = out.unwrap_or_else(|| PathBuf::from("out").join(format!("{}_tradeoffs", ls.scenario.name)));
            let o = crate::tradeoffs::TradeoffOptions { out_dir: out.clone(), ..o };
            // Ctrl-C or SIGTERM: stop at the next case (a pour at its next step), write what there
            // is with "complete": false, exit 130.
            crate::interrupt::install();
            let r = in_pool(t, || crate::tradeoffs::tradeoffs(&ls, &o, registry()))?;
            if !r.complete {
                eprintln!(
                    "interrupted: {} cases done; not run: {}; wrote {} (tradeoffs.json \"complete\": false)",
                    r.cases.len(),
                    r.skipped.iter().filter(|x| x.contains("interrupted")).cloned().collect::<Vec<_>>().join("; "),
                    out.display()
                );
                std::process::exit(130);
            }
            say!("{}", crate::tradeoffs::markdown(&r).trim_end());
            say!(
                "wrote {} (tradeoffs.csv, tradeoffs.json, tradeoffs.md, tradeoffs.png) in {:.0} s",
                out.display(),
                r.wall_time_s
            );
            Ok(())
        }
        Command::Validate { dir, out, quick, gas_gap, threads: t } => {
            check_threads(t)?;
            let gas_gap = gas_gap
                .map(|g| ron::from_str::<thermobed_systems::thermal::GasGapModel>(&g))
                .transpose()
                .map_err(|e| anyhow!("--gas-gap: {e}"))?;
            let o = crate::validate::ValidateOptions { dir, out_dir: out.clone(), quick, gas_gap };
            // Ctrl-C or SIGTERM: stop at the next bed or row (a pour at its next step), write what
            // there is with "complete": false, exit 130.
            crate::interrupt::install();
            let r = in_pool(t, || crate::validate::validate(&o, registry()))?;
            if !r.complete {
                eprintln!(
                    "interrupted: {} rows done; not run: {}; wrote {} (validation.json \"complete\": false)",
                    r.rows.len(),
                    r.not_run.join(", "),
                    out.display()
                );
                std::process::exit(130);
            }
            say!("{}", crate::validate::markdown(&r).trim_end());
            say!(
                "wrote {} (validation.csv, validation.json, validation.md, parity.png) in {:.0} s",
                out.display(),
                r.wall_time_s
            );
            Ok(())
        }
        Command::Bench { scenario, threads: t, steps, timings } => {
            check_threads(t)?;
            let ls = scenario::load(&scenario)?;
            scenario::preflight(&ls)?;
            check_models(&ls)?;
            in_pool(t, || bench(&ls, steps, timings).map_err(|e| ls.annotate(&format!("{e:#}")).into()))
        }
    }
}

/// `thermobed run`: check everything that can be checked, then run the scenario (or its sweep)
/// into its output folder and print the summary.
fn run_command(scenario: &Path, out: Option<PathBuf>, t: Option<usize>, timings: bool, no_record: bool) -> Result<()> {
    // Everything that can be checked is checked before the output folder is touched.
    check_threads(t)?;
    let ls = load_for_run(scenario)?;
    let out_dir = out.unwrap_or_else(|| PathBuf::from("out").join(&ls.scenario.name));
    let est = crate::estimate::estimate(&ls);
    crate::estimate::check_memory(&ls, &est)?;
    if !no_record && ls.scenario.sweep.is_none() {
        crate::estimate::check_recording(&ls, &est, &out_dir)?;
    }
    if ls.scenario.sweep.is_some() {
        return crate::sweep::run_sweep_cli(&ls, &out_dir, t, registry());
    }
    // Ctrl-C or SIGTERM from here on stops at the next step boundary, with the outputs
    // written and marked incomplete.
    crate::interrupt::install();
    let created = first_missing_ancestor(&out_dir);
    prepare_out_dir(&out_dir)
        .map_err(|e| anyhow!("{}: {e:#}; choose another output folder with --out", scenario.display()))?;
    let o = check_export_folders(&ls, &out_dir)
        .and_then(|()| {
            let removed = crate::run::clear_previous_outputs(&ls, &out_dir)?;
            if !removed.is_empty() {
                eprintln!(
                    "note: removed the earlier run's {} from {}",
                    removed
                        .iter()
                        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().to_string()))
                        .collect::<Vec<_>>()
                        .join(", "),
                    out_dir.display()
                );
            }
            Ok(())
        })
        .and_then(|()| {
            in_pool(t, || {
                crate::run::run_scenario_recorded(
                    &ls,
                    &RunOptions { out_dir: out_dir.clone(), timings, bed_only: false },
                    registry(),
                    !no_record,
                )
                .map_err(|e| ls.annotate(&format!("{e:#}")).into())
            })
        })
        .inspect_err(|_| {
            crate::record::discard(&out_dir);
            remove_if_empty(&out_dir, created.as_deref())
        })?;
    let path = write_results(&out_dir, &o.results)?;
    if let Some(i) = o.results.get("interrupted") {
        eprintln!(
            "interrupted: phases[{}] {} at step {} ({}); wrote {} with \"complete\": false{}",
            i["phase_index"],
            i["phase"].as_str().unwrap_or(""),
            i["step"],
            i["at"].as_str().unwrap_or(""),
            path.display(),
            if no_record {
                String::new()
            } else {
                format!(" and the recording {}", out_dir.join(crate::record::RECORDING).display())
            }
        );
        std::process::exit(130);
    }
    say!(
        "{}: {} particles, packing fraction {:.4}, coordination number {:.3}, {} steps in {:.1} s",
        ls.scenario.name,
        o.sim.particle_count(),
        o.stats.packing_fraction,
        o.stats.coordination_number,
        o.sim.steps,
        o.results["wall_time_s"].as_f64().unwrap_or(0.0)
    );
    if let Some(k) = o.results.get("etc_w_per_m_k").and_then(|v| v.as_f64()) {
        // Every path the run had, plug-ins included, as results.json names them.
        let shares = o.results["path_fractions"]
            .as_object()
            .map(|m| {
                m.iter()
                    .map(|(p, x)| format!("{} {:.1}%", p.replace('_', " "), 100.0 * x.as_f64().unwrap_or(0.0)))
                    .collect::<Vec<_>>()
                    .join(", ")
            })
            .unwrap_or_default();
        say!(
            "effective thermal conductivity {k:.4} W/(m K) ({:.2} × k_fluid); heat carried by {shares}",
            o.results["etc_over_k_fluid"].as_f64().unwrap_or(f64::NAN),
        );
    }
    say!("wrote {}", path.display());
    if timings {
        say!("{}", o.sim.world.resource::<thermobed_systems::timings::StageTimings>().report().trim_end());
    }
    Ok(())
}

/// The outermost folder of `dir` that does not exist yet (what `create_dir_all` will create).
fn first_missing_ancestor(dir: &std::path::Path) -> Option<PathBuf> {
    dir.ancestors().take_while(|a| !a.as_os_str().is_empty() && !a.exists()).last().map(std::path::Path::to_path_buf)
}

/// After a failed run, remove the output folders this run created if they are still empty.
fn remove_if_empty(dir: &std::path::Path, created: Option<&std::path::Path>) {
    let Some(top) = created else { return };
    for a in dir.ancestors() {
        if std::fs::remove_dir(a).is_err() || a == top {
            break;
        }
    }
}

/// What `thermobed check` does: load and validate the scenario, check what the run needs from
/// outside it (import files, heat models, the sweep's cases), the fixed time step against the
/// stability bound, the memory and the recording against the machine; returns the lines it prints
/// (warnings first). Builds no bed.
pub fn check(
    path: &std::path::Path,
    out: Option<&std::path::Path>,
    registry: &ModelRegistry,
) -> Result<Vec<String>, scenario::ScenarioError> {
    let ls = scenario::load(path)?;
    scenario::preflight(&ls)?;
    let s = &ls.scenario;
    let est = crate::estimate::estimate(&ls);
    crate::estimate::check_memory(&ls, &est)?;
    let out_dir = out.map(PathBuf::from).unwrap_or_else(|| PathBuf::from("out").join(&s.name));
    crate::estimate::check_recording(&ls, &est, &out_dir)?;
    if s.heat.is_some() {
        crate::thermal::heat_models(s, registry).map_err(|e| ls.annotate(&format!("{e:#}")))?;
    }
    crate::phases::check_bed(&ls)?;
    let mut lines = Vec::new();
    for w in scenario::physics_warnings(s) {
        lines.push(format!("warning: {w}"));
    }
    let sweep = match &s.sweep {
        Some(_) => Some(crate::sweep::check_sweep(&ls, registry).map_err(|e| scenario_error(&ls, e))?),
        None => None,
    };
    lines.push(format!("scenario {} ({}): valid", s.name, path.display()));
    if let Some(d) = sweep {
        lines.push(d);
    }
    let n: usize = s.particles.iter().map(|p| p.count).sum();
    lines.push(format!("particle sets: {} ({} particles)", s.particles.len(), n));
    for (k, p) in s.phases.iter().enumerate() {
        let d = crate::phases::of(p).describe(&ls);
        lines.push(format!("phase {k}: {d}"));
    }
    lines.extend(est.lines());
    if let Some(h) = &s.heat {
        let report = crate::thermal::contact_stiffness_report(s);
        for p in report["pairs"].as_array().into_iter().flatten() {
            lines.push(format!(
                "contact radius of {} × {:.4} ({} correction: E* {:.3e} Pa simulated, {:.3e} Pa real)",
                p["materials"]
                    .as_array()
                    .map(|m| m.iter().filter_map(|x| x.as_str()).collect::<Vec<_>>().join("–"))
                    .unwrap_or_default(),
                p["radius_factor"].as_f64().unwrap_or(f64::NAN),
                report["correction"].as_str().unwrap_or(""),
                p["e_star_sim_pa"].as_f64().unwrap_or(f64::NAN),
                p["e_star_real_pa"].as_f64().unwrap_or(f64::NAN)
            ));
        }
        if let Some(g) = h.gas_gap {
            let shapes: Vec<_> = s.particles.iter().map(|p| p.shape.shape()).collect();
            lines.push(format!("gas gap as run: {:?}", g.resolved(&shapes)));
        }
    }
    // A world without the particles (their storage is reserved by count): the schedules only.
    let mut probe = s.clone();
    probe.particles.iter_mut().for_each(|p| p.count = 0);
    let mut sim = crate::sim::Simulation::new(&probe, false);
    let systems = sim.scheduled_systems();
    lines.push(format!("step systems, in order: {}", systems.join(", ")));
    if s.phases.iter().any(|p| matches!(p, Phase::Thermal { .. })) {
        let models = crate::thermal::install_heat_with(&mut sim, s, 0.4, registry)
            .map_err(|e| ls.annotate(&format!("{e:#}")))?;
        let mut sch = crate::thermal::thermal_schedule(&models);
        let names = crate::sim::system_names(&mut sch, &mut sim.world);
        lines.push(format!("thermal-phase systems, in order: {}", names.join(", ")));
    }
    Ok(lines)
}

/// An error of a scenario as a [`scenario::ScenarioError`]: itself when it is one, else placed in
/// the scenario's file.
fn scenario_error(ls: &scenario::LoadedScenario, e: anyhow::Error) -> scenario::ScenarioError {
    match e.downcast::<scenario::ScenarioError>() {
        Ok(se) => se,
        Err(e) => ls.annotate(&format!("{e:#}")),
    }
}

fn check_threads(t: Option<usize>) -> Result<()> {
    anyhow::ensure!(t != Some(0), "--threads must be at least 1");
    Ok(())
}

/// Every `Export` goes into a folder that exists (they are written at the end of the run).
fn check_export_folders(ls: &scenario::LoadedScenario, out_dir: &std::path::Path) -> Result<()> {
    for (k, p) in ls.scenario.phases.iter().enumerate() {
        if let Phase::Export { file } = p {
            let path = if file.is_absolute() { file.clone() } else { out_dir.join(file) };
            let dir = path.parent().map(std::path::Path::to_path_buf).unwrap_or_default();
            if !dir.as_os_str().is_empty() && !dir.is_dir() {
                return Err(ls
                    .error_at(
                        &format!("phases[{k}].Export.file"),
                        format_args!(
                            "the folder {} to export into does not exist (a relative path is relative to the output folder)",
                            dir.display()
                        ),
                    )
                    .into());
            }
        }
    }
    Ok(())
}

fn bench(ls: &scenario::LoadedScenario, steps: u64, timings: bool) -> Result<()> {
    {
        {
            let rss0 = rss_bytes().unwrap_or(0);
            let heap0 = crate::run::heap_bytes();
            let (anon0, file0) = (crate::run::rss_anon_bytes().unwrap_or(0), crate::run::rss_file_bytes().unwrap_or(0));
            let mut o =
                run_scenario_with(ls, &RunOptions { out_dir: PathBuf::new(), timings, bed_only: true }, registry())?;
            let n = o.sim.particle_count();
            eprintln!(
                "bed: {n} particles, packing fraction {:.4}, coordination {:.3}, dt {:.3e} s; timing {steps} steps",
                o.stats.packing_fraction, o.stats.coordination_number, o.sim.time_step.time_step_s
            );
            *o.sim.world.resource_mut::<thermobed_systems::timings::StageTimings>() = Default::default();
            let bed_heap = crate::run::heap_bytes();
            crate::run::reset_heap_peak();
            // The peak while the bed was made, then the peak of the timed steps alone.
            let bed_peak = peak_rss_bytes().unwrap_or(0);
            let timing_peak_known = crate::run::reset_peak_rss();
            let start = Instant::now();
            o.sim.run("bench", steps, 100, |_| false)?;
            let secs = start.elapsed().as_secs_f64();
            if timings {
                eprint!("{}", o.sim.world.resource::<thermobed_systems::timings::StageTimings>().report());
            }
            let slots = o.sim.world.resource::<thermobed_systems::broadphase::NeighborList>().slots.len();
            let cl = o.sim.world.resource::<thermobed_systems::contacts::ContactList>();
            eprintln!("neighbour pairs {slots}, recorded contacts {}, touching {}", cl.len(), cl.touching());
            let timing_peak = peak_rss_bytes().unwrap_or(0);
            let peak = bed_peak.max(timing_peak);
            let now = rss_bytes().unwrap_or(0);
            let (anon, file) = (crate::run::rss_anon_bytes().unwrap_or(0), crate::run::rss_file_bytes().unwrap_or(0));
            if let (Some((h0, _)), Some((h, hpeak))) = (heap0, crate::run::heap_bytes()) {
                let per = |b: usize| b as f64 / n.max(1) as f64;
                let (hb, hbpeak) = bed_heap.unwrap_or_default();
                eprintln!(
                    "heap: settled {:.0} B/particle above the start, high-water {:.0} B/particle while the bed was \
                     made, {:.0} while timing",
                    per(h.saturating_sub(h0)),
                    per(hbpeak.saturating_sub(h0)),
                    per(hpeak.saturating_sub(h0))
                );
                let _ = hb;
                let report = o.sim.heap_report();
                let (mut tu, mut tc) = (0, 0);
                for (name, u, c) in &report {
                    eprintln!("  {name:<38} {:>7.1} B/particle in use, {:>7.1} allocated", per(*u), per(*c));
                    tu += u;
                    tc += c;
                }
                eprintln!(
                    "  {:<38} {:>7.1} B/particle in use, {:>7.1} allocated; other heap {:.1}",
                    "listed total",
                    per(tu),
                    per(tc),
                    per(h.saturating_sub(h0)) - per(tc)
                );
            }
            // Per particle: the anonymous resident memory (heap and stacks) gained since before the
            // bed was made. The binary's code pages touched meanwhile (RssFile, ~1.2 MB whatever the
            // bed size) are not counted; VmRSS, which holds them, is printed as well. The peak of
            // the timed steps less the file-backed pages (which only grow) bounds their anonymous
            // peak from above. A fixed overhead is in all of these; `benches/memory.sh` takes the
            // slope against bed size, which is the memory per particle without it.
            let per = |b: u64, b0: u64| b.saturating_sub(b0) as f64 / n.max(1) as f64;
            let timing_peak_anon = if timing_peak_known { timing_peak.saturating_sub(file) } else { 0 };
            eprintln!(
                "seconds={secs:.3} steps={steps} rss_before_bed_bytes={rss0} rss_settled_bytes={now} \
                 rss_anon_before_bed_bytes={anon0} rss_anon_settled_bytes={anon} code_pages_touched_bytes={} \
                 peak_rss_bed_bytes={bed_peak} peak_rss_timing_bytes={} \
                 settled_bytes_per_particle={:.0} settled_rss_bytes_per_particle={:.0} \
                 timing_peak_anon_bytes_per_particle={:.0} peak_rss_bytes_per_particle={:.0}",
                file.saturating_sub(file0),
                if timing_peak_known { timing_peak } else { 0 },
                per(anon, anon0),
                per(now, rss0),
                per(timing_peak_anon, anon0),
                per(peak, rss0)
            );
            say!(
                "particle_steps_per_s={:.4e} particles={n} threads={} peak_rss_bytes={peak}",
                n as f64 * steps as f64 / secs,
                rayon::current_num_threads()
            );
            Ok(())
        }
    }
}

/// Load a scenario to run or submit: every check that needs no output folder (the file, the
/// pre-flight checks, the heat models' parameters), then its physics warnings on stderr.
fn load_for_run(scenario: &Path) -> Result<scenario::LoadedScenario> {
    let ls = scenario::load(scenario)?;
    scenario::preflight(&ls)?;
    check_models(&ls)?;
    for w in scenario::physics_warnings(&ls.scenario) {
        eprintln!("warning: {w}");
    }
    Ok(ls)
}

/// Every heat model the scenario names is registered and its parameters parse.
fn check_models(ls: &scenario::LoadedScenario) -> Result<()> {
    if ls.scenario.heat.is_some() {
        crate::thermal::heat_models(&ls.scenario, registry()).map_err(|e| ls.annotate(&format!("{e:#}")))?;
    }
    Ok(())
}

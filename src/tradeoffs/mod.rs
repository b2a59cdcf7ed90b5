//! `thermobed tradeoffs`: what each approximation of a scene costs and buys. For every knob that
//! applies to the scenario, a ladder of settings runs against that knob's reference setting, and
//! each row reports its wall time and the relative change of the ETC (and of φ, Z and the path
//! shares) against the reference.
//!
//! * **Thermal knobs** reuse the reference pour: each setting is one more thermal phase on the same
//!   bed, timed alone.
//! * **Pour knobs** pour the bed again with the setting: their time is the pour plus the thermal
//!   phase. The stiffness ladder keeps the contact correction on (the default) and takes the
//!   stiffest modulus it can afford as its reference, and says which.
//! * The reference pour is repeated with other seeds: the seed-to-seed scatter of the ETC is
//!   printed beside the errors, so that a reader sees which errors stand above noise.
//! * `tolerance` picks, per knob, the cheapest setting within it, with the scenario field to paste
//!   and the predicted saving; a path carrying less than half the tolerance is named as one to
//!   switch off.
//!
//! Output in the output folder: `tradeoffs.csv`, `tradeoffs.json`, `tradeoffs.md` (the table) and
//! `tradeoffs.png` (|error| against wall time, one colour per knob, the Pareto front).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use serde::Serialize;

use thermobed_systems::thermal::{EllipsoidGasGap, GasGapModel, VoronoiFaces};

use crate::models::ModelRegistry;
use crate::run::{prepare_out_dir, run_scenario_with, RunOptions};
use crate::scenario::{
    edit_distance, HeatSpec, LoadedScenario, Phase, Scenario, ShapeSpec, ThermalMethod, TimeStepSpec,
};
use crate::sim::Simulation;

mod ladders;
use ladders::*;

/// Every knob, in the order they run.
pub const KNOBS: [&str; 17] = [
    "gas_gap_model",
    "ellipsoid_method",
    "faces",
    "radiation_neighbourhood",
    "radiation_solid_resistance",
    "method",
    "solver_tolerance",
    "layers",
    "paths",
    "skin",
    "time_step",
    "settle",
    "normal_tolerance",
    "bed_size",
    "lateral_size",
    // Last: its stiffest pour is the most expensive of all, and the budget picks how stiff.
    "stiffness",
    "seeds",
];

/// Options of a tradeoffs run.
#[derive(Clone, Debug)]
pub struct TradeoffOptions {
    pub out_dir: PathBuf,
    /// Largest acceptable relative ETC error (0.02: 2 %).
    pub tolerance: f64,
    /// The knobs to run (`None`: every one that applies).
    pub knobs: Option<Vec<String>>,
    /// Wall-time budget [s]: a pour case whose estimated time would exceed what is left is skipped
    /// (and listed).
    pub budget_s: f64,
    /// Seeds of the reference pour for the scatter (at least 1; the scenario's seed is the first).
    pub seeds: usize,
}

/// One row: a knob at one setting.
#[derive(Clone, Debug, Serialize)]
pub struct Case {
    pub knob: String,
    pub setting: String,
    /// Whether this is the knob's reference row.
    pub reference: bool,
    /// Whether the setting pours the bed again (else it reuses the reference pour).
    pub repour: bool,
    /// The scenario text that selects it.
    pub paste: String,
    /// Wall time of what the setting changes [s]: the thermal phase, or pour + thermal phase.
    pub wall_s: f64,
    pub etc_w_per_m_k: f64,
    /// (ETC − reference ETC) / reference ETC.
    pub etc_error: f64,
    pub packing_fraction: f64,
    pub packing_fraction_error: f64,
    pub coordination_number: f64,
    pub coordination_error: f64,
    /// Path shares of the mid-plane heat flow, and their change against the reference (absolute).
    pub shares: serde_json::Map<String, serde_json::Value>,
    pub share_changes: serde_json::Map<String, serde_json::Value>,
    /// For a knob that must not change the result (the neighbour skin): whether ETC, φ and Z are
    /// bit-identical to the reference's.
    pub bit_identical: Option<bool>,
    pub note: String,
}

/// A knob's pick at the tolerance.
#[derive(Clone, Debug, Serialize)]
pub struct Pick {
    pub knob: String,
    pub setting: String,
    pub paste: String,
    pub etc_error: f64,
    pub wall_s: f64,
    pub reference_wall_s: f64,
    /// 1 − wall / reference wall.
    pub saving: f64,
}

/// The whole report.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub scenario: String,
    pub tolerance: f64,
    pub budget_s: f64,
    pub cases: Vec<Case>,
    /// Seed-to-seed scatter of the reference pour: relative standard deviation of the ETC, φ, Z
    /// (NaN with fewer than two seeds).
    pub seed_scatter_etc: f64,
    pub seed_scatter_packing_fraction: f64,
    pub seed_scatter_coordination: f64,
    pub seeds_run: usize,
    pub picks: Vec<Pick>,
    /// Paths whose share is below half the tolerance: candidates to switch off.
    pub paths_to_switch_off: Vec<String>,
    /// Knobs (or settings) not run, and why.
    pub skipped: Vec<String>,
    pub wall_time_s: f64,
    /// False when SIGINT or SIGTERM stopped it: the cases are those done, the rest are in `skipped`
    /// as interrupted.
    pub complete: bool,
}

/// What one measurement gave.
#[derive(Clone)]
struct Measure {
    /// The pour settled (thermal-only measures: true).
    settled: bool,
    wall_s: f64,
    etc: f64,
    phi: f64,
    z: f64,
    shares: serde_json::Map<String, serde_json::Value>,
}

fn porosity_and_z(sim: &mut Simulation) -> (f64, f64) {
    crate::sim::refresh_contacts(&mut sim.world);
    let st = crate::packing::packing_stats(&mut sim.world);
    (st.packing_fraction, st.coordination_number)
}

fn thermal(
    sim: &mut Simulation,
    s: &Scenario,
    t: &ThermalSpec,
    method: &ThermalMethod,
    layers: f64,
    registry: &ModelRegistry,
) -> Result<Measure> {
    let (phi, z) = porosity_and_z(sim);
    // A short phase is timed as the fastest of up to five runs (a single run of a few
    // milliseconds is mostly noise); the results of every run are the same.
    let mut best = f64::INFINITY;
    let mut spent = 0.0;
    let mut r = None;
    for _ in 0..5 {
        let start = Instant::now();
        r = Some(crate::thermal::run_thermal_with(sim, s, t.hot, t.cold, layers, method, 1.0 - phi, None, registry)?);
        let dt = start.elapsed().as_secs_f64();
        best = best.min(dt);
        spent += dt;
        if spent > 0.5 {
            break;
        }
    }
    let r = r.expect("ran");
    Ok(Measure { settled: true, wall_s: best, etc: r.etc_w_per_m_k, phi, z, shares: r.path_fractions })
}

/// Pour `s` (its bed-building phases) and measure it.
fn pour(
    ls: &LoadedScenario,
    s: Scenario,
    t: &ThermalSpec,
    dir: PathBuf,
    registry: &ModelRegistry,
) -> Result<(Simulation, Measure)> {
    prepare_out_dir(&dir)?;
    let case = LoadedScenario { scenario: s, ..ls.clone() };
    let start = Instant::now();
    let o = run_scenario_with(&case, &RunOptions { out_dir: dir, timings: false, bed_only: true }, registry)?;
    anyhow::ensure!(o.results.get("complete") == Some(&serde_json::Value::Bool(true)), "the pour was interrupted");
    let pour_s = start.elapsed().as_secs_f64();
    let settled = o.results["phases"]
        .as_array()
        .into_iter()
        .flatten()
        .all(|p| p["phase"] != "Pack" || p["settled"].as_bool() == Some(true));
    let mut sim = o.sim;
    let mut m = thermal(&mut sim, &case.scenario, t, &t.method, t.layers, registry)?;
    m.wall_s += pour_s;
    m.settled = settled;
    Ok((sim, m))
}

fn rel(a: f64, b: f64) -> f64 {
    if b == 0.0 {
        if a == 0.0 {
            0.0
        } else {
            f64::INFINITY
        }
    } else {
        (a - b) / b
    }
}

fn case_of(knob: &str, st: &str, paste: &str, reference: bool, repour: bool, m: &Measure, r: &Measure) -> Case {
    let mut changes = serde_json::Map::new();
    for (p, v) in &m.shares {
        let a = v.as_f64().unwrap_or(0.0);
        let b = r.shares.get(p).and_then(|x| x.as_f64()).unwrap_or(0.0);
        changes.insert(p.clone(), serde_json::json!(a - b));
    }
    Case {
        knob: knob.to_string(),
        setting: st.to_string(),
        reference,
        repour,
        paste: paste.to_string(),
        wall_s: m.wall_s,
        etc_w_per_m_k: m.etc,
        etc_error: rel(m.etc, r.etc),
        packing_fraction: m.phi,
        packing_fraction_error: rel(m.phi, r.phi),
        coordination_number: m.z,
        coordination_error: rel(m.z, r.z),
        shares: m.shares.clone(),
        share_changes: changes,
        bit_identical: None,
        note: String::new(),
    }
}

/// Check the options and the knob names before anything runs.
pub fn check_options(o: &TradeoffOptions) -> Result<()> {
    if !(o.tolerance.is_finite() && o.tolerance > 0.0 && o.tolerance < 1.0) {
        bail!("--tolerance: the relative ETC error must be in (0, 1), e.g. 0.02 for 2 %; got {}", o.tolerance);
    }
    if !(o.budget_s.is_finite() && o.budget_s > 0.0) {
        bail!("--budget: must be a positive number of seconds; got {}", o.budget_s);
    }
    anyhow::ensure!(o.seeds >= 1, "--seeds: at least 1");
    if let Some(k) = &o.knobs {
        for (i, name) in k.iter().enumerate() {
            if !KNOBS.contains(&name.as_str()) {
                let near = KNOBS.iter().min_by_key(|x| edit_distance(x, name)).copied().unwrap_or("");
                bail!(
                    "--knobs: item {} `{name}` is not a knob{}; the knobs: {}",
                    i + 1,
                    if edit_distance(near, name) <= 3 { format!(" (did you mean `{near}`?)") } else { String::new() },
                    KNOBS.join(", ")
                );
            }
        }
    }
    Ok(())
}

/// Run the tradeoffs of `ls`.
pub fn tradeoffs(ls: &LoadedScenario, o: &TradeoffOptions, registry: &ModelRegistry) -> Result<Report> {
    check_options(o)?;
    let s = &ls.scenario;
    anyhow::ensure!(s.heat.is_some(), "{}: tradeoffs needs `heat` settings and a Thermal phase", ls.path.display());
    let t = thermal_spec(s)
        .with_context(|| format!("{}: tradeoffs needs a Thermal phase (without its own `heat`)", ls.path.display()))?;
    anyhow::ensure!(
        s.sweep.is_none(),
        "{}: tradeoffs runs one scene; remove `sweep` (or run it on one case of the sweep)",
        ls.path.display()
    );
    // The scene's heat models that carry heat between particles: (model, path), from the registry.
    let paths: Vec<(String, &'static str)> = s
        .heat
        .as_ref()
        .expect("checked")
        .enabled_models()?
        .into_iter()
        .filter_map(|(m, _)| registry.path_of(&m).map(|p| (m, p)))
        .collect();
    prepare_out_dir(&o.out_dir)?;
    let start = Instant::now();
    let wanted = |k: &str| o.knobs.as_ref().is_none_or(|v| v.iter().any(|x| x == k));
    let mut skipped = Vec::new();
    let mut cases: Vec<Case> = Vec::new();
    let progress = |cases: &[Case], c: &Case| {
        eprintln!(
            "tradeoffs [{}] {} = {}: ETC {:.5} W/(m K), error {:+.2} %, {:.2} s{}",
            cases.len() + 1,
            c.knob,
            c.setting,
            c.etc_w_per_m_k,
            100.0 * c.etc_error,
            c.wall_s,
            if c.reference { " (reference)" } else { "" }
        );
    };

    eprintln!("tradeoffs: {}: the reference pour", s.name);
    let (mut sim, base) = match pour(ls, s.clone(), &t, o.out_dir.join("cases").join("reference"), registry) {
        Err(_) if crate::interrupt::requested() => {
            let report = Report {
                scenario: s.name.clone(),
                tolerance: o.tolerance,
                budget_s: o.budget_s,
                cases: Vec::new(),
                seed_scatter_etc: f64::NAN,
                seed_scatter_packing_fraction: f64::NAN,
                seed_scatter_coordination: f64::NAN,
                seeds_run: 0,
                picks: Vec::new(),
                paths_to_switch_off: Vec::new(),
                skipped: vec!["every knob: interrupted during the reference pour".into()],
                wall_time_s: start.elapsed().as_secs_f64(),
                complete: false,
            };
            write_outputs(&report, o)?;
            return Ok(report);
        }
        r => r?,
    };
    let pour_s = base.wall_s;

    // Seeds.
    let mut seed_etc = vec![base.etc];
    let mut seed_phi = vec![base.phi];
    let mut seed_z = vec![base.z];
    if has_pack(s) && wanted("seeds") {
        for k in 1..o.seeds {
            if crate::interrupt::requested() {
                skipped.push(format!("seeds: seed {} and later (interrupted)", s.seed + k as u64));
                break;
            }
            if start.elapsed().as_secs_f64() + pour_s > o.budget_s {
                skipped.push(format!("seeds: seed {} and later (budget)", s.seed + k as u64));
                break;
            }
            let mut v = s.clone();
            v.seed = s.seed + k as u64;
            let (_, m) = match pour(ls, v, &t, o.out_dir.join("cases").join(format!("seed_{k}")), registry) {
                Err(_) if crate::interrupt::requested() => {
                    skipped.push(format!("seeds: seed {} and later (interrupted)", s.seed + k as u64));
                    break;
                }
                r => r?,
            };
            eprintln!("tradeoffs: seed {}: ETC {:.5} W/(m K), φ {:.4}, Z {:.3}", s.seed + k as u64, m.etc, m.phi, m.z);
            seed_etc.push(m.etc);
            seed_phi.push(m.phi);
            seed_z.push(m.z);
        }
    }
    let scatter = |v: &[f64]| {
        if v.len() < 2 {
            return f64::NAN;
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        var.sqrt() / mean
    };

    // Thermal knobs on the reference pour.
    for knob in KNOBS {
        if !wanted(knob) {
            continue;
        }
        let ladder = thermal_ladder(knob, s, &paths);
        let phases = phase_ladder(knob, &t);
        if ladder.is_empty() && phases.is_empty() {
            continue;
        }
        let mut rows: Vec<(String, String, bool, Measure)> = Vec::new();
        if crate::interrupt::requested() {
            skipped.push(format!("{knob}: interrupted"));
            continue;
        }
        for st in &ladder {
            let mut v = s.clone();
            (st.apply)(&mut v);
            let m = thermal(&mut sim, &v, &t, &t.method, t.layers, registry)
                .with_context(|| format!("tradeoffs: {knob} = {}", st.label))?;
            rows.push((st.label.clone(), st.paste.clone(), st.reference, m));
        }
        for (label, paste, reference, method, layers) in &phases {
            let m = thermal(&mut sim, s, &t, method, *layers, registry)
                .with_context(|| format!("tradeoffs: {knob} = {label}"))?;
            rows.push((label.clone(), paste.clone(), *reference, m));
        }
        let r = rows.iter().find(|x| x.2).map(|x| x.3.clone()).expect("every ladder has a reference");
        for (label, paste, reference, m) in &rows {
            let mut c = case_of(knob, label, paste, *reference, false, m, &r);
            if knob == "paths" && !reference {
                let off = paths.iter().map(|p| p.1).find(|p| *label == without_label(p));
                let share = off.and_then(|p| r.shares.get(p)).and_then(|x| x.as_f64()).unwrap_or(0.0);
                c.note = format!("the path carries {:.2} % of the reference's heat", 100.0 * share);
            }
            progress(&cases, &c);
            cases.push(c);
        }
    }

    // Pour knobs.
    for knob in KNOBS {
        if !wanted(knob) {
            continue;
        }
        let ladder = pour_ladder(knob, s);
        if ladder.is_empty() {
            continue;
        }
        if crate::interrupt::requested() {
            skipped.push(format!("{knob} (pours): interrupted"));
            continue;
        }
        let mut rows: Vec<(String, String, bool, Measure, bool)> = Vec::new();
        for (k, st) in ladder.iter().enumerate() {
            let m = if st.is_scenario {
                base.clone()
            } else {
                let estimate = pour_s * st.cost;
                if start.elapsed().as_secs_f64() + estimate > o.budget_s {
                    skipped.push(format!(
                        "{knob} = {}: estimated {estimate:.0} s, over the budget of {:.0} s",
                        st.label, o.budget_s
                    ));
                    continue;
                }
                let mut v = s.clone();
                (st.apply)(&mut v);
                match pour(ls, v, &t, o.out_dir.join("cases").join(format!("{knob}_{k}")), registry) {
                    Ok((_, m)) => m,
                    Err(_) if crate::interrupt::requested() => {
                        skipped.push(format!("{knob} = {} and later: interrupted", st.label));
                        break;
                    }
                    Err(e) => {
                        eprintln!("tradeoffs: {knob} = {}: cannot run: {e:#}", st.label);
                        skipped.push(format!("{knob} = {}: cannot run: {e:#}", st.label));
                        continue;
                    }
                }
            };
            rows.push((st.label.clone(), st.paste.clone(), st.reference, m, st.is_scenario));
        }
        // The reference: the marked row if it ran, else (a ladder cut by the budget) the first row
        // that ran, which is the most expensive one left.
        // A pour that did not settle cannot be a reference.
        let Some(ri) = rows
            .iter()
            .position(|x| x.2 && x.3.settled)
            .or_else(|| rows.iter().position(|x| x.3.settled))
            .or(if rows.is_empty() { None } else { Some(0) })
        else {
            continue;
        };
        let r = rows[ri].3.clone();
        for (k, (label, paste, _, m, is_scenario)) in rows.iter().enumerate() {
            let mut c = case_of(knob, label, paste, k == ri, true, m, &r);
            if knob == "skin" {
                c.bit_identical = Some((m.etc, m.phi, m.z) == (r.etc, r.phi, r.z));
                c.note = if c.bit_identical == Some(false) {
                    "NOT bit-identical to the reference: the skin must not change results".into()
                } else {
                    "bit-identical ETC, φ and Z".into()
                };
            }
            if knob == "stiffness" && k == ri {
                c.note = "the stiffest modulus run (contact correction on): the reference".into();
            }
            let mut add = |x: &str| c.note = format!("{}{}{x}", c.note, if c.note.is_empty() { "" } else { "; " });
            if *is_scenario {
                add("the scenario's pour");
            }
            if !m.settled {
                add("NOT settled within its step limit: the bed was still moving");
            }
            progress(&cases, &c);
            cases.push(c);
        }
    }

    // Picks at the tolerance.
    let mut picks = Vec::new();
    let mut knobs_seen: Vec<String> = cases.iter().map(|c| c.knob.clone()).collect();
    knobs_seen.dedup();
    for knob in knobs_seen.iter().filter(|k| *k != "paths") {
        let rows: Vec<&Case> = cases.iter().filter(|c| &c.knob == knob).collect();
        let Some(r) = rows.iter().find(|c| c.reference) else { continue };
        if let Some(best) = rows
            .iter()
            .filter(|c| c.etc_error.abs() <= o.tolerance && c.bit_identical != Some(false))
            .min_by(|a, b| a.wall_s.total_cmp(&b.wall_s))
        {
            picks.push(Pick {
                knob: knob.clone(),
                setting: best.setting.clone(),
                paste: if best.paste.is_empty() { "(as the scenario)".into() } else { best.paste.clone() },
                etc_error: best.etc_error,
                wall_s: best.wall_s,
                reference_wall_s: r.wall_s,
                saving: 1.0 - best.wall_s / r.wall_s,
            });
        }
    }
    let enabled = |p: &str| paths.iter().any(|x| x.1 == p);
    let paths_to_switch_off: Vec<String> = base
        .shares
        .iter()
        .filter(|(p, v)| enabled(p) && v.as_f64().unwrap_or(0.0).abs() < 0.5 * o.tolerance)
        .map(|(p, v)| format!("{p} (carries {:.2} %)", 100.0 * v.as_f64().unwrap_or(0.0)))
        .collect();
    let report = Report {
        scenario: s.name.clone(),
        tolerance: o.tolerance,
        budget_s: o.budget_s,
        cases,
        seed_scatter_etc: scatter(&seed_etc),
        seed_scatter_packing_fraction: scatter(&seed_phi),
        seed_scatter_coordination: scatter(&seed_z),
        seeds_run: seed_etc.len(),
        picks,
        paths_to_switch_off,
        skipped,
        wall_time_s: start.elapsed().as_secs_f64(),
        complete: !crate::interrupt::requested(),
    };
    write_outputs(&report, o)?;
    Ok(report)
}

fn write_outputs(r: &Report, o: &TradeoffOptions) -> Result<()> {
    let dir = &o.out_dir;
    crate::files::write_atomic(&dir.join("tradeoffs.json"), serde_json::to_string_pretty(r)? + "\n")?;
    let mut csv = String::from(
        "knob,setting,reference,repour,wall_s,etc_w_per_m_k,etc_error,packing_fraction,packing_fraction_error,coordination_number,coordination_error,bit_identical,paste,note\n",
    );
    let q = |s: &str| format!("\"{}\"", s.replace('"', "\"\""));
    for c in &r.cases {
        writeln!(
            csv,
            "{},{},{},{},{:.6},{:.8e},{:.6e},{:.6},{:.6e},{:.6},{:.6e},{},{},{}",
            q(&c.knob),
            q(&c.setting),
            c.reference,
            c.repour,
            c.wall_s,
            c.etc_w_per_m_k,
            c.etc_error,
            c.packing_fraction,
            c.packing_fraction_error,
            c.coordination_number,
            c.coordination_error,
            c.bit_identical.map(|b| b.to_string()).unwrap_or_default(),
            q(&c.paste),
            q(&c.note)
        )?;
    }
    crate::files::write_atomic(&dir.join("tradeoffs.csv"), csv)?;
    let mut md = markdown(r);
    if !r.complete {
        md += "\n**Incomplete**: interrupted; what was not run is listed as skipped.\n";
    }
    crate::files::write_atomic(&dir.join("tradeoffs.md"), md)?;
    plot(r, &dir.join("tradeoffs.png"))?;
    Ok(())
}

/// The table and the picks, as printed on the terminal and written to `tradeoffs.md`.
pub fn markdown(r: &Report) -> String {
    let mut s = String::new();
    let pct = |x: f64| if x.is_finite() { format!("{:+.2} %", 100.0 * x) } else { "—".into() };
    let _ = writeln!(s, "| knob | setting | ETC [W/(m K)] | ETC error | φ error | Z error | wall [s] | note |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for c in &r.cases {
        let _ = writeln!(
            s,
            "| {} | {}{} | {:.5} | {} | {} | {} | {:.2}{} | {} |",
            c.knob,
            c.setting,
            if c.reference { " **(ref.)**" } else { "" },
            c.etc_w_per_m_k,
            pct(c.etc_error),
            pct(c.packing_fraction_error),
            pct(c.coordination_error),
            c.wall_s,
            if c.repour { " (pour)" } else { "" },
            c.note
        );
    }
    let _ = writeln!(
        s,
        "\nSeed-to-seed scatter of the reference pour ({} seeds): ETC {}, φ {}, Z {} (relative standard deviation).",
        r.seeds_run,
        if r.seed_scatter_etc.is_finite() { format!("{:.2} %", 100.0 * r.seed_scatter_etc) } else { "—".into() },
        if r.seed_scatter_packing_fraction.is_finite() {
            format!("{:.2} %", 100.0 * r.seed_scatter_packing_fraction)
        } else {
            "—".into()
        },
        if r.seed_scatter_coordination.is_finite() {
            format!("{:.2} %", 100.0 * r.seed_scatter_coordination)
        } else {
            "—".into()
        },
    );
    let _ = writeln!(s, "\nWithin ±{:.1} % of each knob's reference, the cheapest setting:\n", 100.0 * r.tolerance);
    for p in &r.picks {
        let _ = writeln!(
            s,
            "- {}: {} — paste `{}`; error {}, {:.2} s against {:.2} s ({:.0} % saved)",
            p.knob,
            p.setting,
            p.paste,
            pct(p.etc_error),
            p.wall_s,
            p.reference_wall_s,
            100.0 * p.saving
        );
    }
    if !r.paths_to_switch_off.is_empty() {
        let _ = writeln!(
            s,
            "\nPaths carrying less than half the tolerance (model only what the scene needs: switch off): {}",
            r.paths_to_switch_off.join(", ")
        );
    }
    if !r.skipped.is_empty() {
        let _ = writeln!(s, "\nSkipped: {}", r.skipped.join("; "));
    }
    s
}

fn plot(r: &Report, path: &std::path::Path) -> Result<()> {
    let mut knobs: Vec<String> = r.cases.iter().map(|c| c.knob.clone()).collect();
    knobs.dedup();
    let floor = 1e-6;
    let series = knobs
        .iter()
        .map(|k| crate::plot::Series {
            label: k.replace('_', " "),
            points: r
                .cases
                .iter()
                .filter(|c| &c.knob == k && c.etc_error.is_finite())
                .map(|c| (c.wall_s.max(1e-4), c.etc_error.abs().max(floor)))
                .collect(),
            errors: Vec::new(),
        })
        .collect();
    crate::plot::ScatterPlot {
        title: format!("{}: what each setting costs and buys", r.scenario),
        x_label: "wall time of what the setting changes [s]".into(),
        y_label: format!("|ETC error| against the knob's reference (references at {floor:e})"),
        series,
        tolerance: Some(r.tolerance),
    }
    .write_png(path)
}

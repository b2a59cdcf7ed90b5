//! `thermobed validate`: every scenario of a folder (default `scenarios/validation/`) that carries
//! `reference` data is poured once, then each reference row is a steady thermal phase on that bed
//! at the row's conditions (temperature, gas, pressure, k_s), compared with the row's value and
//! with Zehner–Bauer–Schlünder (radiation and the Knudsen term, flattening 0.0077) at the row's
//! measured porosity.
//!
//! Output in the output folder (default `out/validation/`): `validation.csv` and
//! `validation.json` (one row per reference point), `validation.md` (the table), `parity.png`
//! (predicted against reference k_e/k_f, ±20 % lines, ZBS beside), and one folder per scenario
//! with its `results.json`. The score is the mean |ln(predicted/reference)| over the rows that are
//! measurements (or correlations fitted to measurements), for thermobed and for ZBS. thermobed's
//! prediction is its bulk ETC (`etc_gradient_w_per_m_k`, from the temperature gradient in the
//! central half of the bed), as a measurement of a deep bed sees it; the ETC from the heat through
//! the held layers (which includes the looser packing at their faces) is reported beside it.
//!
//! `--quick` is the smoke version: each bed a quarter of the particles in a box half as wide.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use serde::Serialize;

use thermobed_systems::heat::correlations::zbs_rarefied;

use crate::models::ModelRegistry;
use crate::run::{prepare_out_dir, run_scenario_with, write_results, RunOptions};
use crate::scenario::{self, LoadedScenario, Measured, Phase, ReferenceKind, ThermalMethod};

/// The contact-flattening fraction of ZBS for spheres (VDI Heat Atlas D6.3).
pub const ZBS_FLATTENING: f64 = 0.0077;

/// One compared point.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    pub scenario: String,
    pub source: String,
    pub label: String,
    pub kind: ReferenceKind,
    pub gas: String,
    pub gas_pressure_pa: f64,
    pub temperature_k: f64,
    pub particle_diameter_m: f64,
    pub k_solid_w_per_m_k: f64,
    pub k_fluid_w_per_m_k: f64,
    pub porosity_measured: f64,
    pub porosity_simulated: f64,
    /// The reference, as k_e [W/(m K)] (a ratio given by the source times this k_f).
    pub measured_w_per_m_k: f64,
    pub measured_over_k_fluid: f64,
    /// thermobed: from the heat through the layers, and from the central gradient (bulk).
    pub thermobed_layers_w_per_m_k: f64,
    pub thermobed_bulk_w_per_m_k: f64,
    pub zbs_w_per_m_k: f64,
    /// thermobed (bulk) / reference, thermobed (layers) / reference, ZBS / reference.
    pub ratio_thermobed: f64,
    pub ratio_thermobed_layers: f64,
    pub ratio_zbs: f64,
    pub contact_share: f64,
    pub gas_gap_share: f64,
    pub radiation_share: f64,
    pub note: String,
}

/// The whole comparison.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub quick: bool,
    /// The gas-gap model given for every bed (`--gas-gap`), if any.
    pub gas_gap_override: Option<String>,
    pub rows: Vec<Row>,
    /// Mean |ln(predicted/reference)| over the measured rows: thermobed bulk, layers; ZBS.
    pub score_thermobed: f64,
    pub score_thermobed_layers: f64,
    pub score_zbs: f64,
    pub measured_rows: usize,
    pub rows_within_30_percent: usize,
    pub wall_time_s: f64,
    /// False when SIGINT or SIGTERM stopped it: the rows are those done; `not_run` names the rest.
    pub complete: bool,
    /// The beds (or rows of a bed, `name row k`) not validated because of the interruption.
    pub not_run: Vec<String>,
}

/// Options of a validation run.
#[derive(Clone, Debug)]
pub struct ValidateOptions {
    pub dir: PathBuf,
    pub out_dir: PathBuf,
    pub quick: bool,
    /// One gas-gap model for every bed instead of each file's (to score a model choice on the same
    /// data).
    pub gas_gap: Option<thermobed_systems::thermal::GasGapModel>,
}

/// The smoke version of a bed: a quarter of the particles in a box half as wide (x and y).
fn shrink(s: &mut scenario::Scenario) {
    for a in 0..2 {
        s.domain.size[a] *= 0.5;
    }
    for p in &mut s.particles {
        p.count = (p.count / 4).max(20);
    }
    for ph in &mut s.phases {
        if let Phase::Pack { region: Some(r), .. } = ph {
            for a in 0..2 {
                r.min[a] *= 0.5;
                r.max[a] *= 0.5;
            }
        }
    }
}

/// The scenario files of `dir` with reference data, sorted by name.
pub fn reference_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read the validation folder {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ron"))
        .collect();
    v.sort();
    if v.is_empty() {
        bail!("{}: no scenario files (*.ron)", dir.display());
    }
    Ok(v)
}

/// Run the validation and write its outputs.
pub fn validate(o: &ValidateOptions, registry: &ModelRegistry) -> Result<Report> {
    let start = Instant::now();
    let files = reference_files(&o.dir)?;
    let mut loaded = Vec::new();
    for f in &files {
        let ls = scenario::load(f)?;
        if ls.scenario.reference.is_none() {
            bail!("{}: no `reference` data to validate against", f.display());
        }
        if ls.scenario.sweep.is_some() {
            bail!("{}: a validation scenario has reference rows instead of a sweep", f.display());
        }
        scenario::preflight(&ls)?;
        loaded.push(ls);
    }
    prepare_out_dir(&o.out_dir)?;
    let mut rows = Vec::new();
    let mut not_run = Vec::new();
    for ls in &loaded {
        // SIGINT/SIGTERM: the beds from here on are not run (a running pour stops at a step).
        if crate::interrupt::requested() {
            not_run.push(ls.scenario.name.clone());
            continue;
        }
        let (done, left) = validate_one(ls, o, registry)?;
        rows.extend(done);
        not_run.extend(left);
    }
    let measured: Vec<&Row> = rows.iter().filter(|r| r.kind != ReferenceKind::Model).collect();
    let mean =
        |f: &dyn Fn(&Row) -> f64| measured.iter().map(|r| f(r).ln().abs()).sum::<f64>() / measured.len().max(1) as f64;
    let report = Report {
        quick: o.quick,
        gas_gap_override: o.gas_gap.map(|g| format!("{g:?}")),
        score_thermobed: mean(&|r| r.ratio_thermobed),
        score_thermobed_layers: mean(&|r| r.ratio_thermobed_layers),
        score_zbs: mean(&|r| r.ratio_zbs),
        measured_rows: measured.len(),
        rows_within_30_percent: measured.iter().filter(|r| (r.ratio_thermobed - 1.0).abs() <= 0.3).count(),
        wall_time_s: start.elapsed().as_secs_f64(),
        rows,
        complete: not_run.is_empty(),
        not_run,
    };
    write_outputs(&report, &o.out_dir)?;
    Ok(report)
}

/// The rows of one bed, and what was not run of it when interrupted.
fn validate_one(ls: &LoadedScenario, o: &ValidateOptions, registry: &ModelRegistry) -> Result<(Vec<Row>, Vec<String>)> {
    let mut ls = ls.clone();
    if o.quick {
        shrink(&mut ls.scenario);
    }
    if let (Some(g), Some(h)) = (o.gas_gap, ls.scenario.heat.as_mut()) {
        h.gas_gap = Some(g);
    }
    let s = &ls.scenario;
    let reference = s.reference.clone().expect("checked");
    let dir = o.out_dir.join(&s.name);
    prepare_out_dir(&dir)?;
    eprintln!("validate: {} ({} rows): pouring the bed", s.name, reference.rows.len());
    let run = run_scenario_with(&ls, &RunOptions { out_dir: dir.clone(), timings: false, bed_only: true }, registry)
        .with_context(|| format!("{}", ls.path.display()))?;
    write_results(&dir, &run.results)?;
    if run.results.get("complete") != Some(&serde_json::Value::Bool(true)) {
        return Ok((Vec::new(), vec![format!("{} (its pour was interrupted)", s.name)]));
    }
    let mut sim = run.sim;
    let porosity_sim = 1.0 - crate::packing::bed_statistics(&mut sim.world).0.packing_fraction;
    let layers = s
        .phases
        .iter()
        .find_map(|p| if let Phase::Thermal { layers, .. } = p { Some(*layers) } else { None })
        .unwrap_or(2.0);
    let diameter = {
        let b = sim.world.resource::<thermobed_systems::bodies::Bodies>();
        let mut d: Vec<f64> = b.shape.iter().map(|x| 2.0 * x.equivalent_radius()).collect();
        d.sort_by(f64::total_cmp);
        d[d.len() / 2]
    };
    let mut out = Vec::new();
    for (k, row) in reference.rows.iter().enumerate() {
        if crate::interrupt::requested() {
            let left: Vec<String> = (k..reference.rows.len()).map(|j| format!("{} row {j}", s.name)).collect();
            return Ok((out, left));
        }
        let mut case = s.clone();
        let h = case.heat.as_mut().context("validation scenarios need `heat`")?;
        if let Some(g) = &row.gas {
            h.gas = g.clone();
            h.gas_conductivity = None;
        }
        if let Some(p) = row.gas_pressure {
            h.gas_pressure = p;
        }
        if let Some(k_s) = row.conductivity {
            case.materials[0].conductivity = Some(k_s);
            case.materials[0].conductivity_law = None;
        }
        let t = row.temperature;
        let r = crate::thermal::run_thermal_with(
            &mut sim,
            &case,
            t + 5.0,
            t - 5.0,
            layers,
            &ThermalMethod::Steady,
            porosity_sim,
            None,
            registry,
        )
        .with_context(|| format!("{}: reference.rows[{k}] ({})", ls.path.display(), row.label))?;
        let h = case.heat.as_ref().expect("set");
        let table = crate::thermal::thermal_table(&case, h, sim.world.resource())?;
        let k_s = table.solid_conductivity(0, t);
        let k_f = r.k_fluid_w_per_m_k;
        let emissivity = table.emissivity[0];
        let knudsen = crate::thermal::rarefaction(h).map(|x| 2.0 * x.jump_distance(t)).unwrap_or(0.0);
        let radiation = h.radiation.is_some();
        let zbs = zbs_rarefied(
            row.porosity,
            k_s,
            k_f,
            ZBS_FLATTENING,
            t,
            diameter,
            if radiation { emissivity.max(1e-12) } else { 1e-12 },
            knudsen,
        );
        let measured = match row.measured {
            Measured::Conductivity(v) => v,
            Measured::RatioToGas(q) => q * k_f,
            Measured::Zbs => zbs,
        };
        let share = |p: &str| r.path_fractions.get(p).and_then(|v| v.as_f64()).unwrap_or(0.0);
        eprintln!(
            "validate: {}: {}: reference {measured:.4}, thermobed {:.4} (layers {:.4}), ZBS {zbs:.4} W/(m K)",
            s.name, row.label, r.etc_gradient_w_per_m_k, r.etc_w_per_m_k
        );
        out.push(Row {
            scenario: s.name.clone(),
            source: reference.source.clone(),
            label: row.label.clone(),
            kind: row.kind,
            gas: h.gas.clone(),
            gas_pressure_pa: h.gas_pressure,
            temperature_k: t,
            particle_diameter_m: diameter,
            k_solid_w_per_m_k: k_s,
            k_fluid_w_per_m_k: k_f,
            porosity_measured: row.porosity,
            porosity_simulated: porosity_sim,
            measured_w_per_m_k: measured,
            measured_over_k_fluid: measured / k_f,
            thermobed_layers_w_per_m_k: r.etc_w_per_m_k,
            thermobed_bulk_w_per_m_k: r.etc_gradient_w_per_m_k,
            zbs_w_per_m_k: zbs,
            ratio_thermobed: r.etc_gradient_w_per_m_k / measured,
            ratio_thermobed_layers: r.etc_w_per_m_k / measured,
            ratio_zbs: zbs / measured,
            contact_share: share("contact"),
            gas_gap_share: share("gas_gap"),
            radiation_share: share("radiation"),
            note: row.note.clone(),
        });
    }
    Ok((out, Vec::new()))
}

fn kind_name(k: ReferenceKind) -> &'static str {
    match k {
        ReferenceKind::Measurement => "measurement",
        ReferenceKind::FittedToMeasurements => "fit to measurements",
        ReferenceKind::Model => "model",
    }
}

fn write_outputs(r: &Report, dir: &Path) -> Result<()> {
    let csv_path = dir.join("validation.csv");
    let mut csv = String::from(
        "scenario,label,kind,gas,gas_pressure_pa,temperature_k,particle_diameter_m,k_solid_w_per_m_k,k_fluid_w_per_m_k,\
         porosity_measured,porosity_simulated,measured_w_per_m_k,thermobed_layers_w_per_m_k,thermobed_bulk_w_per_m_k,\
         zbs_w_per_m_k,ratio_thermobed,ratio_thermobed_layers,ratio_zbs,contact_share,gas_gap_share,radiation_share,source,note\n",
    );
    let q = |s: &str| format!("\"{}\"", s.replace('"', "\"\""));
    for x in &r.rows {
        writeln!(
            csv,
            "{},{},{},{},{},{},{:.6e},{:.6},{:.6},{:.4},{:.4},{:.6},{:.6},{:.6},{:.6},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{},{}",
            q(&x.scenario),
            q(&x.label),
            kind_name(x.kind),
            x.gas,
            x.gas_pressure_pa,
            x.temperature_k,
            x.particle_diameter_m,
            x.k_solid_w_per_m_k,
            x.k_fluid_w_per_m_k,
            x.porosity_measured,
            x.porosity_simulated,
            x.measured_w_per_m_k,
            x.thermobed_layers_w_per_m_k,
            x.thermobed_bulk_w_per_m_k,
            x.zbs_w_per_m_k,
            x.ratio_thermobed,
            x.ratio_thermobed_layers,
            x.ratio_zbs,
            x.contact_share,
            x.gas_gap_share,
            x.radiation_share,
            q(&x.source),
            q(&x.note)
        )?;
    }
    crate::files::write_atomic(&csv_path, csv)?;
    let json_path = dir.join("validation.json");
    crate::files::write_atomic(&json_path, serde_json::to_string_pretty(r)?)?;
    let mut md = markdown(r);
    if !r.complete {
        md += &format!("\n**Incomplete**: interrupted; not run: {}.\n", r.not_run.join(", "));
    }
    crate::files::write_atomic(&dir.join("validation.md"), md)?;
    let pts = |f: &dyn Fn(&Row) -> f64| -> Vec<(f64, f64)> {
        r.rows.iter().map(|x| (x.measured_over_k_fluid, f(x) / x.k_fluid_w_per_m_k)).collect()
    };
    crate::plot::ParityPlot {
        title: "Effective conductivity: predicted against reference".into(),
        x_label: "reference k_e/k_f".into(),
        y_label: "predicted k_e/k_f".into(),
        band: 0.2,
        series: vec![
            crate::plot::Series {
                label: "thermobed (bulk)".into(),
                points: pts(&|x| x.thermobed_bulk_w_per_m_k),
                ..Default::default()
            },
            crate::plot::Series {
                label: "ZBS (VDI D6.3)".into(),
                points: pts(&|x| x.zbs_w_per_m_k),
                ..Default::default()
            },
        ],
    }
    .write_png(&dir.join("parity.png"))?;
    Ok(())
}

/// The table of the report as Markdown.
pub fn markdown(r: &Report) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| bed | row | kind | T [K] | p [Pa] | ε meas./sim. | reference k_e [W/(m K)] | thermobed bulk / layers | ZBS | thermobed/ref. | ZBS/ref. | contact / gas / radiation share |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for x in &r.rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.0} | {:.3e} | {:.3} / {:.3} | {:.4} | {:.4} / {:.4} | {:.4} | {:.3} | {:.3} | {:.1} / {:.1} / {:.1} % |",
            x.scenario,
            x.label,
            kind_name(x.kind),
            x.temperature_k,
            x.gas_pressure_pa,
            x.porosity_measured,
            x.porosity_simulated,
            x.measured_w_per_m_k,
            x.thermobed_bulk_w_per_m_k,
            x.thermobed_layers_w_per_m_k,
            x.zbs_w_per_m_k,
            x.ratio_thermobed,
            x.ratio_zbs,
            100.0 * x.contact_share,
            100.0 * x.gas_gap_share,
            100.0 * x.radiation_share
        );
    }
    let _ = writeln!(
        s,
        "\nMean |ln(predicted/reference)| over the {} measured rows: thermobed {:.3} (bulk; layers {:.3}), ZBS {:.3}; thermobed within ±30 %: {} of {}.",
        r.measured_rows, r.score_thermobed, r.score_thermobed_layers, r.score_zbs, r.rows_within_30_percent, r.measured_rows
    );
    s
}

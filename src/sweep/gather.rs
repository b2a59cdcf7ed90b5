//! Gathering a sweep: `sweep.csv` and the plots from the case folders alone.

use super::*;

#[derive(Clone, Debug)]
pub struct Gathered {
    pub manifest: Manifest,
    /// Every case, in order: its results if complete, else why not (`missing: ...`,
    /// `incomplete: ...`, or the error it failed with).
    pub cases: Vec<CaseOutcome>,
    /// Why the shared bed is not there, when it is shared and not built.
    pub bed_error: Option<String>,
    pub csv: PathBuf,
    pub plots: Vec<PathBuf>,
}

impl Gathered {
    /// Cases that never ran to the end (no `results.json`).
    pub fn missing(&self) -> Vec<&CaseOutcome> {
        self.cases.iter().filter(|c| is_missing(&c.results)).collect()
    }

    /// Cases that failed or were interrupted.
    pub fn failed(&self) -> Vec<&CaseOutcome> {
        self.cases.iter().filter(|c| c.results.is_err() && !is_missing(&c.results)).collect()
    }
}

/// Gather a sweep's folder (after a local sweep, or the cases of a Slurm array): read each case's
/// `results.json` (or `error.txt`) and write `sweep.csv` and the plots from them.
pub fn gather(out: &Path) -> Result<Gathered> {
    let manifest = Manifest::read(out)?;
    let cases: Vec<CaseOutcome> = manifest
        .cases
        .iter()
        .map(|c| {
            let folder = out.join(&c.folder);
            CaseOutcome { index: c.index, results: run_state(&folder), folder }
        })
        .collect();
    let bed_error = (manifest.bed_shared && !bed_is_complete(out)).then(|| match run_state(&out.join("bed")) {
        Err(e) => e,
        Ok(_) => format!("{} is missing", bed_packing(out).display()),
    });
    let csv = out.join("sweep.csv");
    write_csv(&csv, &manifest, &cases)?;
    let plots = write_plots(&out.join("plots"), &manifest, &cases)?;
    Ok(Gathered { manifest, cases, bed_error, csv, plots })
}
/// The scalar results in `sweep.csv`, in order (`path_fractions.*` expands to every path).
pub(super) const CSV_RESULTS: [&str; 10] = [
    "etc_w_per_m_k",
    "etc_gradient_w_per_m_k",
    "etc_over_k_fluid",
    "path_fractions.*",
    "variants.*",
    "energy_imbalance",
    "packing_fraction",
    "coordination_number",
    "particles",
    "wall_time_s",
];

/// The path-fraction names of the cases: the built-in paths first, in the registry's order, then
/// any others.
pub(super) fn fraction_names(cases: &[CaseOutcome]) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for c in cases {
        if let Ok(r) = &c.results {
            if let Some(Value::Object(m)) = r.get("path_fractions") {
                for k in m.keys() {
                    if !names.contains(k) {
                        names.push(k.clone());
                    }
                }
            }
        }
    }
    let builtin = crate::models::ModelRegistry::builtin().paths();
    let rank = |n: &str| builtin.iter().position(|x| *x == n).unwrap_or(builtin.len());
    names.sort_by_key(|n| rank(n));
    names
}

/// The result at `key` (`a.b` for a field of an object), if a case has it.
pub(super) fn result_value<'a>(r: &'a Map<String, Value>, key: &str) -> Option<&'a Value> {
    match key.split_once('.') {
        Some((a, b)) => r.get(a)?.as_object()?.get(b),
        None => r.get(key),
    }
}

pub(super) fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The result columns present in any case.
pub(super) fn result_columns(cases: &[CaseOutcome]) -> Vec<String> {
    let mut cols = Vec::new();
    for key in CSV_RESULTS {
        let keys: Vec<String> = if key == "path_fractions.*" {
            fraction_names(cases).into_iter().map(|n| format!("path_fractions.{n}")).collect()
        } else if key == "variants.*" {
            let mut names: Vec<String> = Vec::new();
            for c in cases {
                if let Ok(r) = &c.results {
                    if let Some(Value::Object(m)) = r.get("variants") {
                        names.extend(m.keys().filter(|k| !names.contains(k)).cloned().collect::<Vec<_>>());
                    }
                }
            }
            names.into_iter().map(|n| format!("variants.{n}")).collect()
        } else {
            vec![key.to_string()]
        };
        for k in keys {
            if cases.iter().any(|c| c.results.as_ref().is_ok_and(|r| result_value(r, &k).is_some())) {
                cols.push(k);
            }
        }
    }
    cols
}

pub(super) fn write_csv(path: &Path, plan: &Manifest, cases: &[CaseOutcome]) -> Result<()> {
    let bed_reused = plan.bed_shared;
    let cols = result_columns(cases);
    let errors = cases.iter().any(|c| c.results.is_err());
    let mut header: Vec<String> = vec!["case".into(), "folder".into()];
    header.extend(plan.paths.iter().cloned());
    header.push("bed_reused".into());
    header.extend(cols.iter().cloned());
    if errors {
        header.push("error".into());
    }
    let mut out = header.iter().map(|h| csv_field(h)).collect::<Vec<_>>().join(",") + "\n";
    for c in cases {
        let case = &plan.cases[c.index];
        let mut row: Vec<String> = vec![c.index.to_string(), case.folder.clone()];
        row.extend(case.values.iter().map(|v| one_line(v)));
        row.push(bed_reused.to_string());
        for k in &cols {
            let v = c.results.as_ref().ok().and_then(|r| result_value(r, k));
            row.push(match v {
                Some(Value::String(s)) => s.clone(),
                Some(v) => v.to_string(),
                None => String::new(),
            });
        }
        if errors {
            row.push(c.results.as_ref().err().cloned().unwrap_or_default());
        }
        out += &(row.iter().map(|f| csv_field(f)).collect::<Vec<_>>().join(",") + "\n");
    }
    crate::files::write_atomic(path, out)
}

/// The number a swept value stands for, if it is one (`38.0`, `Some(38.0)`).
pub fn numeric_value(v: &str) -> Option<f64> {
    let v = v.trim();
    let v = v.strip_prefix("Some(").and_then(|r| r.strip_suffix(')')).map(str::trim).unwrap_or(v);
    v.replace('_', "").parse::<f64>().ok().filter(|x| x.is_finite())
}

/// File-name form of a path: `materials[0].conductivity` → `materials_0_conductivity`.
pub(super) fn file_stem(s: &str) -> String {
    let mut out = String::new();
    for ch in s.chars() {
        if ch.is_ascii_alphanumeric() {
            out.push(ch);
        } else if !out.ends_with('_') {
            out.push('_');
        }
    }
    out.trim_matches('_').to_string()
}

/// The plotted results and their axis labels.
pub(super) fn plotted(cases: &[CaseOutcome]) -> Vec<(String, String)> {
    let mut v = vec![("etc_w_per_m_k".to_string(), "effective thermal conductivity [W/(m K)]".to_string())];
    for n in fraction_names(cases) {
        v.push((format!("path_fractions.{n}"), format!("{} share of the heat flow [-]", n.replace('_', " "))));
    }
    v
}

/// A swept field in words with its unit, for plot axes and legends, and whether its natural scale
/// is logarithmic (ratios such as the aspect ratio; conductivities and pressures spanning decades).
pub fn parameter_words(path: &str) -> (String, bool) {
    let last = path.rsplit(['.', ']']).next().unwrap_or(path);
    let (words, log) = match last {
        "conductivity" => ("solid conductivity k_s [W/(m K)]", false),
        "length_scale" => ("length scale (sizes relative to the scenario's) [-]", true),
        "aspect_ratio" => ("aspect ratio α = a/b [-]", true),
        "exponent" if path.contains("Superellipsoid") => ("superellipsoid exponent p (blockiness) [-]", false),
        "temperature" if path.contains("Thermal") => ("mean bed temperature [K]", false),
        "temperature" => ("initial temperature [K]", false),
        "hot" => ("hot layer temperature [K]", false),
        "cold" => ("cold layer temperature [K]", false),
        "gas_pressure" => ("gas pressure [Pa]", true),
        "accommodation" => ("accommodation coefficient [-]", false),
        "emissivity" => ("emissivity [-]", false),
        "friction" => ("friction coefficient [-]", false),
        "youngs_modulus" => ("Young's modulus (simulated) [Pa]", true),
        "radius" => ("particle radius [m]", false),
        "diameter" => ("equivalent diameter [m]", false),
        "count" => ("particle count [-]", false),
        "seed" => ("seed [-]", false),
        _ => ("", false),
    };
    if words.is_empty() {
        (path.to_string(), false)
    } else {
        (words.to_string(), log)
    }
}

/// A parameter's value in a legend: its words without the unit, and the value without `Some(..)`.
pub(super) fn legend_entry(path: &str, value: &str) -> String {
    let (w, _) = parameter_words(path);
    let name = w.split(" [").next().unwrap_or(&w).to_string();
    let v = one_line(value);
    let v = v.strip_prefix("Some(").and_then(|x| x.strip_suffix(')')).map(str::to_string).unwrap_or(v);
    format!("{name} = {v}")
}

/// Whether a swept path is the scenario's random seed (its cases are repeats, not a parameter).
pub fn is_seed_path(path: &str) -> bool {
    path == "seed"
}

/// Points of repeated runs merged by x: per distinct x (in order of first appearance), the mean of
/// the y values, their sample standard deviation (0 for a single value) and their count.
pub fn mean_over_repeats(points: &[(f64, f64)]) -> Vec<(f64, f64, f64, usize)> {
    let mut xs: Vec<f64> = Vec::new();
    for p in points {
        if !xs.contains(&p.0) {
            xs.push(p.0);
        }
    }
    xs.into_iter()
        .map(|x| {
            let ys: Vec<f64> = points.iter().filter(|p| p.0 == x).map(|p| p.1).collect();
            let n = ys.len();
            let mean = ys.iter().sum::<f64>() / n as f64;
            let sd =
                if n > 1 { (ys.iter().map(|y| (y - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt() } else { 0.0 };
            (x, mean, sd, n)
        })
        .collect()
}

/// One PNG per (main result, numeric parameter) into `dir`: the result against the parameter,
/// one line per combination of the other parameters' values. When `seed` is swept too, the
/// repeats are merged: each marker is the mean over the seeds with an error bar of ± one sample
/// standard deviation (seed-to-seed scatter), and no plot is drawn against the seed itself.
pub(super) fn write_plots(dir: &Path, plan: &Manifest, cases: &[CaseOutcome]) -> Result<Vec<PathBuf>> {
    let seed = plan.paths.iter().position(|p| is_seed_path(p));
    let numeric: Vec<usize> = (0..plan.paths.len())
        .filter(|&k| Some(k) != seed || plan.paths.len() == 1)
        .filter(|&k| plan.cases.iter().all(|c| numeric_value(&c.values[k]).is_some()))
        .collect();
    let grouped = |j: usize, k: usize| j != k && Some(j) != seed;
    let ok: Vec<(&ManifestCase, &Map<String, Value>)> =
        cases.iter().filter_map(|c| c.results.as_ref().ok().map(|r| (&plan.cases[c.index], r))).collect();
    let mut written = Vec::new();
    if numeric.is_empty() || ok.is_empty() {
        return Ok(written);
    }
    for (key, label) in plotted(cases) {
        if !ok.iter().any(|(_, r)| result_value(r, &key).and_then(Value::as_f64).is_some()) {
            continue;
        }
        for &k in &numeric {
            let mut series: Vec<(Vec<usize>, crate::plot::Series)> = Vec::new();
            for (c, r) in &ok {
                let Some(y) = result_value(r, &key).and_then(Value::as_f64) else { continue };
                let x = numeric_value(&c.values[k]).unwrap_or(f64::NAN);
                let others: Vec<usize> =
                    (0..plan.paths.len()).filter(|&j| grouped(j, k)).map(|j| c.choice[j]).collect();
                let idx = match series.iter().position(|s| s.0 == others) {
                    Some(i) => i,
                    None => {
                        let label = (0..plan.paths.len())
                            .filter(|&j| grouped(j, k))
                            .map(|j| legend_entry(&plan.paths[j], &c.values[j]))
                            .collect::<Vec<_>>()
                            .join(", ");
                        series.push((others, crate::plot::Series { label, ..Default::default() }));
                        series.len() - 1
                    }
                };
                series[idx].1.points.push((x, y));
            }
            if seed.is_some_and(|s| s != k) {
                let seeds = plan.cases.iter().map(|c| c.choice[seed.unwrap_or(0)]).max().map_or(0, |m| m + 1);
                for (_, s) in &mut series {
                    let merged = mean_over_repeats(&s.points);
                    s.points = merged.iter().map(|m| (m.0, m.1)).collect();
                    s.errors = merged.iter().map(|m| m.2).collect();
                    let what = format!("mean ± s.d. over {seeds} seeds");
                    s.label = if s.label.is_empty() { what } else { format!("{}; {what}", s.label) };
                }
            }
            std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
            let mut name = format!("{}_vs_{}", file_stem(&key), file_stem(&plan.paths[k]));
            if written.iter().any(|p: &PathBuf| p.file_stem().is_some_and(|s| s == name.as_str())) {
                name += &format!("_{k}");
            }
            let path = dir.join(format!("{name}.png"));
            let (x_words, log) = parameter_words(&plan.paths[k]);
            let xs: Vec<f64> = series.iter().flat_map(|s| s.1.points.iter().map(|p| p.0)).collect();
            let positive = xs.iter().all(|&x| x > 0.0);
            let (lo, hi) = xs.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
            let x_log = positive && (log || hi >= 20.0 * lo);
            let plot = crate::plot::LinePlot {
                title: format!(
                    "{} against {}",
                    label.split(" [").next().unwrap_or(&label),
                    x_words.split(" [").next().unwrap_or(&x_words)
                ),
                x_label: x_words.clone(),
                y_label: label.clone(),
                series: series.into_iter().map(|s| s.1).collect(),
                x_log,
            };
            plot.write_png(&path)?;
            written.push(path);
        }
    }
    Ok(written)
}

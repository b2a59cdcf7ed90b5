//! Parameter sweeps: expansion, the case folders, sweep.csv, the plots, the shared bed, and the
//! bad sweeps of tests/inputs/bad (checked here through the library as well).

mod common;

use std::path::{Path, PathBuf};

use thermobed::models::ModelRegistry;
use thermobed::run::{run_scenario_with, RunOptions};
use thermobed::scenario;
use thermobed::sweep::{self, SweepOptions, SweepOutcome};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("thermobed-sweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// 150 spheres (d = 1 mm) poured into a 6 × 6 mm periodic column; thermal-only parameters swept.
const POURED: &str = r#"// Sweep test: thermal parameters of a poured bed.
Scenario(
    name: "sweep_poured",
    seed: 3,
    domain: (size: (0.006, 0.006, 0.03), periodic: (true, true)),
    materials: [
        (name: "glass", density: 2500.0, youngs_modulus: 5e7, poisson_ratio: 0.3, conductivity: Some(1.0)),
    ],
    contact: (damping: Restitution(0.3), friction: 0.5),
    particles: [(material: "glass", shape: Sphere(radius: 0.0005), count: 150)],
    heat: Some((gas: "air")),
    phases: [
        Pack(
            region: Some((min: (0.0, 0.0, 0.0), max: (0.006, 0.006, 0.015))),
            settle: (kinetic_energy_ratio: 1e-5, min_steps: 2000, max_steps: 60000),
        ),
        Thermal(hot: 310.0, cold: 300.0, layers: 1.0),
    ],
    sweep: Some((parameters: [
        (path: "materials[0].conductivity", values: [1.0, 10.0]), // slowest
        (path: "phases[1].Thermal.hot", values: [
            310.0,
            330.0, /* a comment, with a comma */
        ]),
    ])),
)
"#;

fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(b.len() > 2000, "{}: only {} bytes", path.display(), b.len());
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{}: not a PNG", path.display());
    assert_eq!(&b[12..16], b"IHDR", "{}", path.display());
    let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    (be(16), be(20))
}

fn column(header: &[String], name: &str) -> usize {
    header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

fn run(text: &str, name: &str, threads: usize) -> (PathBuf, scenario::LoadedScenario, SweepOutcome) {
    let dir = scratch(name);
    let file = dir.join(format!("{name}.ron"));
    std::fs::write(&file, text).unwrap();
    let ls = scenario::load(&file).unwrap_or_else(|e| panic!("{e}"));
    let reg = ModelRegistry::builtin();
    let plan = sweep::plan(&ls).unwrap_or_else(|e| panic!("{e}"));
    sweep::check_cases(&ls, &plan, &reg).unwrap();
    let out = dir.join("out");
    let t = std::time::Instant::now();
    let o = sweep::run_sweep(
        &ls,
        plan,
        &SweepOptions { out_dir: out.clone(), threads: Some(threads), timings: false },
        &reg,
    )
    .unwrap();
    eprintln!("{name}: {} cases in {:.1} s", o.cases.len(), t.elapsed().as_secs_f64());
    (out, ls, o)
}

#[test]
fn thermal_sweep_shares_the_bed() {
    let (out, _ls, o) = run(POURED, "poured", 2);
    assert!(o.plan.bed.is_some(), "the bed should be shared: {:?}", o.plan.note);
    assert!(out.join("bed").join(sweep::BED_PACKING).is_file());
    assert!(out.join("bed/results.json").is_file());
    assert_eq!(o.cases.len(), 4);
    for c in &o.cases {
        let r = c.results.as_ref().unwrap_or_else(|e| panic!("{e}"));
        let dir = out.join(format!("case_{:03}", c.index));
        for f in ["results.json", "profile.csv", "case.ron"] {
            assert!(dir.join(f).is_file(), "{} missing", dir.join(f).display());
        }
        assert_eq!(r["sweep"]["bed_reused"], serde_json::json!(true));
        // The case file is a scenario of its own, without the sweep.
        let ls = scenario::load(&dir.join("case.ron")).unwrap_or_else(|e| panic!("{e}"));
        assert!(ls.scenario.sweep.is_none());
    }
    // Values: the first parameter varies slowest.
    let want = [("1.0", "310.0"), ("1.0", "330.0"), ("10.0", "310.0"), ("10.0", "330.0")];
    let (h, rows) = common::read_csv(&out.join("sweep.csv"));
    assert_eq!(rows.len(), 4, "{rows:?}");
    let (kc, hc) = (column(&h, "materials[0].conductivity"), column(&h, "phases[1].Thermal.hot"));
    let (etc, pf) = (column(&h, "etc_w_per_m_k"), column(&h, "packing_fraction"));
    for name in
        ["path_fractions.contact", "path_fractions.gas_gap", "path_fractions.radiation", "bed_reused", "wall_time_s"]
    {
        column(&h, name);
    }
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row[0], i.to_string());
        assert_eq!((row[kc].as_str(), row[hc].as_str()), want[i]);
        assert_eq!(row[column(&h, "bed_reused")], "true");
        assert_eq!(row[pf], rows[0][pf], "the cases share the bed: identical packing fractions");
        let cs = o.cases[i].results.as_ref().unwrap();
        assert_eq!(row[etc].parse::<f64>().unwrap(), cs["etc_w_per_m_k"].as_f64().unwrap());
        let k: f64 = cs["thermal"]["layers"]["hot_particles"].as_f64().unwrap();
        assert!(k > 0.0);
    }
    let e: Vec<f64> = rows.iter().map(|r| r[etc].parse().unwrap()).collect();
    assert!(e[2] > e[0] && e[3] > e[1], "ETC rises with the solid conductivity: {e:?}");
    // Plots: each main result against each parameter.
    let plots = out.join("plots");
    for r in ["etc_w_per_m_k", "path_fractions_contact", "path_fractions_gas_gap", "path_fractions_radiation"] {
        for p in ["materials_0_conductivity", "phases_1_Thermal_hot"] {
            let f = plots.join(format!("{r}_vs_{p}.png"));
            assert_eq!(png_size(&f), thermobed::plot::SIZE, "{}", f.display());
        }
    }
    assert_eq!(o.plots.len(), 8);
    // The last case run on its own (pour and all) gives the same results.
    let alone = scenario::load(&out.join("case_003/case.ron")).unwrap();
    let dir = out.parent().unwrap().join("alone");
    std::fs::create_dir_all(&dir).unwrap();
    let t = std::time::Instant::now();
    let r = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| {
            run_scenario_with(&alone, &RunOptions { out_dir: dir, ..Default::default() }, &ModelRegistry::builtin())
        })
        .unwrap()
        .results;
    eprintln!("case 3 alone: {:.1} s", t.elapsed().as_secs_f64());
    let s = o.cases[3].results.as_ref().unwrap();
    let (a, b) = (r["etc_w_per_m_k"].as_f64().unwrap(), s["etc_w_per_m_k"].as_f64().unwrap());
    eprintln!("ETC alone {a:.17e}, in the sweep {b:.17e}, relative difference {:.2e}", (a - b).abs() / a);
    assert!((a - b).abs() <= 1e-9 * a, "alone {a} vs sweep {b}");
    // The import renumbers the particles in spatial order: sums differ in the last bits.
    for key in ["packing_fraction", "coordination_number"] {
        let (a, b) = (r[key].as_f64().unwrap(), s[key].as_f64().unwrap());
        eprintln!("{key} alone {a:.17e}, in the sweep {b:.17e}");
        assert!((a - b).abs() <= 1e-12 * a.abs(), "{key}: alone {a} vs sweep {b}");
    }
    let _ = std::fs::remove_dir_all(out.parent().unwrap());
}

/// 128 spheres on a slightly overlapping simple-cubic lattice (written by the test), imported.
fn lattice(dir: &Path) -> PathBuf {
    let mut t = String::from("# id x y z radius\n");
    let (r, a) = (0.0005, 0.000995);
    let mut id = 1;
    for k in 0..8 {
        for j in 0..4 {
            for i in 0..4 {
                let p = [(i as f64 + 0.5) * a, (j as f64 + 0.5) * a, r + k as f64 * a];
                t += &format!("{id} {:e} {:e} {:e} {r:e}\n", p[0], p[1], p[2]);
                id += 1;
            }
        }
    }
    let f = dir.join("lattice.txt");
    std::fs::write(&f, t).unwrap();
    f
}

#[test]
fn mechanical_and_text_parameters_run_every_case_in_full() {
    let dir = scratch("import-src");
    let file = lattice(&dir);
    let text = format!(
        r#"Scenario(
    name: "sweep_import",
    domain: (size: (0.00398, 0.00398, 0.01)),
    materials: [(name: "glass", density: 2500.0, youngs_modulus: 5e7, poisson_ratio: 0.3)],
    contact: (damping: Restitution(0.3), friction: 0.5),
    heat: Some((gas: "air", radiation: None)),
    phases: [
        Import(file: {file:?}, material: "glass"),
        Run(steps: 100),
        Thermal(hot: 310.0, layers: 1.0),
    ],
    sweep: Some((parameters: [
        (path: "contact.friction", values: [0.2, 0.6]),
        (path: "heat.gas", values: ["air", "helium"]),
        (path: "heat.radiation", values: [None, Some((neighbourhood: 1.5))]),
    ])),
)
"#
    );
    let (out, _ls, o) = run(&text, "import", 3);
    assert!(o.plan.bed.is_none() && o.plan.note.is_none());
    assert_eq!(o.cases.len(), 8);
    let (h, rows) = common::read_csv(&out.join("sweep.csv"));
    assert_eq!(rows.len(), 8);
    let g = column(&h, "heat.gas");
    let rad = column(&h, "heat.radiation");
    assert_eq!(rows[0][g], "\"air\"");
    assert_eq!(rows[2][g], "\"helium\"");
    assert_eq!(rows[1][rad], "Some((neighbourhood: 1.5))");
    assert!(rows.iter().all(|r| r[column(&h, "bed_reused")] == "false"));
    let e = column(&h, "etc_w_per_m_k");
    let etc: Vec<f64> = rows.iter().map(|r| r[e].parse().unwrap()).collect();
    assert!(etc[2] > etc[0], "helium conducts better than air: {etc:?}");
    let fr = column(&h, "path_fractions.radiation");
    assert_eq!(rows[0][fr].parse::<f64>().unwrap(), 0.0);
    assert!(rows[1][fr].parse::<f64>().unwrap() > 0.0);
    // Only the friction is numeric: one plot per result, with 4 series (gas × radiation).
    assert_eq!(o.plots.len(), 4, "{:?}", o.plots);
    for p in &o.plots {
        assert_eq!(png_size(p), thermobed::plot::SIZE);
    }
    // The radiation case's scenario has the whole option replaced.
    let c1 = std::fs::read_to_string(out.join("case_001/case.ron")).unwrap();
    assert!(c1.contains("radiation: Some((neighbourhood: 1.5))") && c1.contains("sweep: None"), "{c1}");
    let _ = std::fs::remove_dir_all(out.parent().unwrap());
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn cases_do_not_depend_on_the_number_of_threads() {
    let dir = scratch("threads-src");
    let file = lattice(&dir);
    let text = format!(
        r#"Scenario(
    name: "sweep_threads",
    domain: (size: (0.00398, 0.00398, 0.01)),
    materials: [(name: "glass", density: 2500.0, youngs_modulus: 5e7, poisson_ratio: 0.3)],
    contact: (damping: Restitution(0.3), friction: 0.5),
    heat: Some((gas: "air")),
    phases: [Import(file: {file:?}, material: "glass"), Run(steps: 300), Thermal(hot: 310.0, layers: 1.0)],
    sweep: Some((parameters: [(path: "contact.friction", values: [0.1, 0.3, 0.5])])),
)
"#
    );
    let (out1, _, one) = run(&text, "threads1", 1);
    let (out2, _, two) = run(&text, "threads2", 2);
    for (a, b) in one.cases.iter().zip(&two.cases) {
        let (a, b) = (a.results.as_ref().unwrap(), b.results.as_ref().unwrap());
        assert_eq!(a["etc_w_per_m_k"], b["etc_w_per_m_k"]);
        assert_eq!(a["packing_fraction"], b["packing_fraction"]);
    }
    for d in [out1.parent().unwrap(), out2.parent().unwrap(), &dir] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// Each `bad_sweep_*.ron` of tests/inputs/bad is rejected by the sweep planning with the message
/// it expects (the same the `run` command prints).
#[test]
fn bad_sweeps_are_rejected_before_anything_runs() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/inputs/bad");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().unwrap().to_string_lossy().starts_with("bad_sweep_"))
        .collect();
    files.sort();
    assert!(files.len() >= 5, "{files:?}");
    let reg = ModelRegistry::builtin();
    let mut failures = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let expect: Vec<&str> = text.lines().filter_map(|l| l.strip_prefix("// expect: ")).collect();
        assert!(!expect.is_empty(), "{}", f.display());
        let ls = scenario::load(f).unwrap_or_else(|e| panic!("{e}"));
        let err = match sweep::plan(&ls) {
            Err(e) => e.to_string(),
            Ok(p) => match sweep::check_cases(&ls, &p, &reg) {
                Err(e) => format!("{e:#}"),
                Ok(()) => "accepted".into(),
            },
        };
        eprintln!("{}", err);
        for x in expect {
            if !err.contains(x) {
                failures.push(format!("{}:\n  expected {x}\n  got      {err}", f.display()));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn an_interrupted_sweep_writes_the_cases_it_has_and_exits_130() {
    // Four cases of a pour that never ends, one at a time: SIGINT during the first stops it at a
    // step boundary, no further case starts, sweep.csv lists every case with its state.
    let dir = scratch("interrupted-sweep");
    let file = dir.join("endless_sweep.ron");
    std::fs::write(
        &file,
        r#"Scenario(
    name: "endless_sweep",
    domain: (size: (0.02, 0.02, 0.04)),
    materials: [(name: "glass", density: 2500.0, youngs_modulus: 5e7, poisson_ratio: 0.3)],
    contact: (damping: Restitution(0.3), friction: 0.5),
    particles: [(material: "glass", shape: Sphere(radius: 0.001), count: 500)],
    phases: [Pack(settle: (min_steps: 100000000, max_steps: 100000000))],
    sweep: Some((parameters: [(path: "contact.friction", values: [0.1, 0.2, 0.3, 0.4])])),
)"#,
    )
    .unwrap();
    let out = dir.join("out");
    let start = std::time::Instant::now();
    let child = common::start_when_ready(
        std::process::Command::new(env!("CARGO_BIN_EXE_thermobed"))
            .arg("run")
            .arg(&file)
            .args(["--threads", "1", "--out"])
            .arg(&out),
        &out.join("case_000").join("case.ron"),
    );
    // SAFETY: kill only sends a signal to the child started above.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) }, 0);
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(start.elapsed().as_secs() < 120, "the sweep took {:?} to stop", start.elapsed());
    assert_eq!(o.status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains(
            "interrupted: 0 of 4 cases complete; stopped during the case (results.json \"complete\": false): 0; not run: 1, 2, 3; wrote"
        ),
        "{stderr}"
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("case_000/results.json")).unwrap()).unwrap();
    assert_eq!(r["complete"], false);
    assert_eq!(r["interrupted"]["phase"], "Pack");
    for k in 1..4 {
        assert!(!out.join(format!("case_{k:03}/results.json")).exists(), "case {k} ran");
    }
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 5, "{csv}");
    assert!(lines[0].ends_with(",error"), "{csv}");
    assert!(lines[1].contains("incomplete: stopped in phases[0] Pack at step"), "{csv}");
    for l in &lines[2..] {
        assert!(l.contains("missing: "), "{csv}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

//! `thermobed validate --quick` on the shipped validation beds (the smoke version of the
//! comparison with measurements in docs/validation.md), and Thermal phases with a heat variant.

mod common;

use std::path::PathBuf;
use std::process::Command;

use thermobed::run::{run_scenario, RunOptions};
use thermobed::scenario;

const BIN: &str = env!("CARGO_BIN_EXE_thermobed");

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("thermobed-validation-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Every reference row of scenarios/validation comes out as a row of validation.csv and .json,
/// with finite positive values, the parity plot is drawn, and the scores are the mean
/// |ln(predicted/reference)| of the measured rows as printed in the json.
#[test]
fn validate_quick_writes_every_row() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = root.join("scenarios/validation");
    let out = scratch("quick").join("out");
    let o = Command::new(BIN).args(["validate", "--quick", "--dir"]).arg(&dir).arg("--out").arg(&out).output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "validate failed:\n{}\n{}", stdout, String::from_utf8_lossy(&o.stderr));
    println!("{stdout}");
    // The rows the files hold.
    let mut expected = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "ron") {
            let ls = scenario::load(&p).unwrap();
            expected += ls.scenario.reference.as_ref().expect("reference rows").rows.len();
        }
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("validation.json")).unwrap()).unwrap();
    let rows = json["rows"].as_array().unwrap();
    assert_eq!(rows.len(), expected);
    let csv = std::fs::read_to_string(out.join("validation.csv")).unwrap();
    assert_eq!(csv.lines().count(), expected + 1);
    let mut score = (0.0, 0.0, 0usize);
    for r in rows {
        for key in ["measured_w_per_m_k", "thermobed_layers_w_per_m_k", "thermobed_bulk_w_per_m_k", "zbs_w_per_m_k"] {
            let v = r[key].as_f64().unwrap();
            assert!(v.is_finite() && v > 0.0, "{}: {key} = {v}", r["label"]);
        }
        let q = r["ratio_thermobed"].as_f64().unwrap();
        if r["kind"] != "Model" {
            // A smoke bound on the measured rows: the quick beds are small, but a factor of 3 off
            // means something broke. (Model rows may be further off: ZBS in a vacuum keeps its
            // fitted contact flattening, which real Hertz contacts do not have.)
            assert!(q > 1.0 / 3.0 && q < 3.0, "{}: thermobed/reference {q}", r["label"]);
            score.0 += q.ln().abs();
            score.1 += r["ratio_zbs"].as_f64().unwrap().ln().abs();
            score.2 += 1;
        }
    }
    let n = score.2 as f64;
    assert!((json["score_thermobed"].as_f64().unwrap() - score.0 / n).abs() < 1e-12);
    assert!((json["score_zbs"].as_f64().unwrap() - score.1 / n).abs() < 1e-12);
    let png = std::fs::metadata(out.join("parity.png")).unwrap();
    assert!(png.len() > 10_000, "parity.png is {} bytes", png.len());
    assert!(out.join("validation.md").exists());
}

/// A folder holding a scenario without reference data is refused before anything runs.
#[test]
fn validate_refuses_a_scenario_without_reference() {
    let dir = scratch("noref");
    std::fs::copy(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/quickstart.ron"), dir.join("q.ron"))
        .unwrap();
    let o = Command::new(BIN).args(["validate", "--dir"]).arg(&dir).arg("--out").arg(dir.join("out")).output().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no `reference` data to validate against"), "{err}");
    assert!(!dir.join("out").exists(), "nothing may be written");
}

/// A Thermal phase with its own heat settings reports under `variants.<label>_*` and leaves the
/// scenario's own results as they are without it.
#[test]
fn thermal_variant_phase() {
    let text = |variant: bool| {
        format!(
            r#"Scenario(
    name: "variant",
    seed: 4,
    domain: (size: (0.005, 0.005, 0.02), periodic: (true, true)),
    materials: [(name: "glass", density: 2500.0, youngs_modulus: 5e7, poisson_ratio: 0.3)],
    contact: (damping: Restitution(0.3), friction: 0.5),
    particles: [(material: "glass", shape: Sphere(radius: 0.0005), count: 120)],
    heat: Some((gas: "air")),
    phases: [
        Pack(settle: (kinetic_energy_ratio: 1e-5, min_steps: 2000, max_steps: 60000)),
        Thermal(layers: 1.0),
        {}
    ],
)"#,
            if variant {
                r#"Thermal(layers: 1.0, label: Some("lens"), heat: Some((gas: "air", gas_gap: Some(FluidLens())))),"#
            } else {
                ""
            }
        )
    };
    let dir = scratch("variant");
    let run = |variant: bool| {
        let path = dir.join(format!("v{variant}.ron"));
        std::fs::write(&path, text(variant)).unwrap();
        let ls = scenario::load(&path).unwrap();
        let out = dir.join(format!("out{variant}"));
        std::fs::create_dir_all(&out).unwrap();
        let o = run_scenario(&ls, &RunOptions { out_dir: out.clone(), ..Default::default() }).unwrap();
        (o.results, out)
    };
    let (plain, _) = run(false);
    let (with, out) = run(true);
    let own = plain["etc_w_per_m_k"].as_f64().unwrap();
    assert_eq!(with["etc_w_per_m_k"].as_f64().unwrap(), own, "the variant changed the scenario's own result");
    let lens = with["variants"]["lens_etc_w_per_m_k"].as_f64().unwrap();
    println!("own settings {own:.5}, lens variant {lens:.5} W/(m K)");
    assert!(
        lens.is_finite() && lens > 1.2 * own,
        "the lens conducts more than the default Voronoi model in air: {lens} vs {own}"
    );
    assert!(with["variants"]["lens_gas_gap_share"].as_f64().unwrap() > 0.5);
    assert!(out.join("profile_lens.csv").exists());
    let phases = with["phases"].as_array().unwrap();
    assert_eq!(phases.last().unwrap()["label"], "lens");
    // A variant needs a label, and a label a variant.
    let bad = text(true).replace(r#"label: Some("lens"), "#, "");
    let e = scenario::from_text(&bad, "bad.ron").unwrap_err().to_string();
    assert!(e.contains("phases[2].Thermal.label") && e.contains("needs a `label`"), "{e}");
    let bad = text(true).replace(
        r#"Thermal(layers: 1.0, label: Some("lens"), heat: Some((gas: "air", gas_gap: Some(FluidLens())))),"#,
        r#"Thermal(label: Some("x")),"#,
    );
    let e = scenario::from_text(&bad, "bad.ron").unwrap_err().to_string();
    assert!(e.contains("a label names a variant"), "{e}");
    // The variant's heat settings are validated as the scenario's.
    let bad = text(true).replace(r#"gas_gap: Some(FluidLens())"#, r#"gas_pressure: -1.0"#);
    let e = scenario::from_text(&bad, "bad.ron").unwrap_err().to_string();
    assert!(e.contains("phases[2].Thermal.heat.gas_pressure"), "{e}");
}

/// `check` warns when the contact path would follow a softened stiffness, and not with the default.
#[test]
fn check_warns_about_an_uncorrected_softened_contact() {
    let dir = scratch("warn");
    let text = |contact: &str| {
        format!(
            r#"Scenario(
    name: "warn",
    domain: (size: (0.01, 0.01, 0.03)),
    materials: [(name: "glass", density: 2500.0, youngs_modulus: 5e7, poisson_ratio: 0.3)],
    contact: (damping: Restitution(0.3), friction: 0.5),
    particles: [(material: "glass", shape: Sphere(radius: 0.001), count: 50)],
    heat: Some((gas: "air"{contact})),
    phases: [Pack(settle: (max_steps: 10)), Thermal()],
)"#
        )
    };
    let check = |name: &str, contact: &str| {
        let path = dir.join(name);
        std::fs::write(&path, text(contact)).unwrap();
        let o = Command::new(BIN).arg("check").arg(&path).output().unwrap();
        assert!(o.status.success());
        String::from_utf8_lossy(&o.stdout).to_string()
    };
    let raw = check("raw.ron", ", contact_conduction: Some((stiffness_correction: None))");
    assert!(
        raw.contains("warning: materials[0] \"glass\": heat.contact_conduction.stiffness_correction is None")
            && raw.contains("contact radii about 11.19x too wide"),
        "{raw}"
    );
    let default = check("default.ron", "");
    assert!(!default.contains("warning"), "{default}");
}

#[test]
fn an_interrupted_validation_writes_what_it_has_and_exits_130() {
    // A folder of one validation bed whose pour never settles: SIGINT stops it; validation.json says
    // "complete": false and names the bed not validated.
    let dir = std::env::temp_dir().join(format!("thermobed-validate-interrupted-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let beds = dir.join("beds");
    std::fs::create_dir_all(&beds).unwrap();
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("scenarios/validation/zbs_reference.ron"))
        .unwrap()
        .replace("min_steps: 2000, max_steps: 600000", "min_steps: 100000000, max_steps: 100000000");
    assert!(text.contains("max_steps: 100000000"));
    std::fs::write(beds.join("endless.ron"), text).unwrap();
    let out = dir.join("out");
    let start = std::time::Instant::now();
    let child = common::start_when_ready(
        Command::new(env!("CARGO_BIN_EXE_thermobed")).args(["validate", "--dir"]).arg(&beds).arg("--out").arg(&out),
        &out.join("zbs_reference"),
    );
    // SAFETY: kill only sends a signal to the child started above.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) }, 0);
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(start.elapsed().as_secs() < 120, "took {:?} to stop", start.elapsed());
    assert_eq!(o.status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains("interrupted: 0 rows done; not run: zbs_reference (its pour was interrupted); wrote"),
        "{stderr}"
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("validation.json")).unwrap()).unwrap();
    assert_eq!(r["complete"], false);
    assert_eq!(r["not_run"][0], "zbs_reference (its pour was interrupted)");
    let bed: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("zbs_reference/results.json")).unwrap()).unwrap();
    assert_eq!(bed["complete"], false);
    let _ = std::fs::remove_dir_all(&dir);
}

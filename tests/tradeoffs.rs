//! `thermobed tradeoffs` on a tiny scene: every knob run has one reference row with zero error,
//! every row a wall time and an error, the skin rows are bit-identical to the reference (and say so),
//! the outputs are written, and bad options are errors that name the option and the item.

mod common;

use std::path::PathBuf;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_thermobed");

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("thermobed-tradeoffs-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The quickstart shrunk to 120 spheres in a 6 mm column.
fn tiny(dir: &std::path::Path) -> PathBuf {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("scenarios/quickstart.ron"))
        .unwrap()
        .replace("count: 600", "count: 120")
        .replace("size: (0.012, 0.012, 0.06)", "size: (0.006, 0.006, 0.06)")
        .replace("max: (0.012, 0.012, 0.06)", "max: (0.006, 0.006, 0.06)")
        .replace("name: \"quickstart\"", "name: \"tiny\"");
    assert!(text.contains("count: 120") && text.contains("(0.006, 0.006, 0.06)"));
    let path = dir.join("tiny.ron");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn tradeoffs_on_a_tiny_scene() {
    let dir = scratch("tiny");
    let scenario = tiny(&dir);
    let out = dir.join("out");
    let o = Command::new(BIN)
        .arg("tradeoffs")
        .arg(&scenario)
        .args([
            "--knobs",
            "faces,paths,method,solver_tolerance,skin,seeds",
            "--seeds",
            "2",
            "--tolerance",
            "0.05",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "tradeoffs failed:\n{stdout}\n{stderr}");
    println!("{stdout}");
    // A progress line per case.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("tradeoffs.json")).unwrap()).unwrap();
    let cases = json["cases"].as_array().unwrap();
    assert_eq!(stderr.matches("tradeoffs [").count(), cases.len(), "{stderr}");
    let mut knobs: Vec<&str> = cases.iter().map(|c| c["knob"].as_str().unwrap()).collect();
    knobs.dedup();
    assert_eq!(knobs, ["faces", "method", "solver_tolerance", "paths", "skin"]);
    for k in &knobs {
        let rows: Vec<&serde_json::Value> = cases.iter().filter(|c| c["knob"] == *k).collect();
        assert!(rows.len() >= 2, "{k}: a ladder");
        let refs: Vec<_> = rows.iter().filter(|c| c["reference"] == true).collect();
        assert_eq!(refs.len(), 1, "{k}: one reference");
        assert_eq!(refs[0]["etc_error"].as_f64(), Some(0.0), "{k}: the reference has zero error");
        for c in &rows {
            let (w, e) = (c["wall_s"].as_f64().unwrap(), c["etc_error"].as_f64().unwrap());
            assert!(w > 0.0 && w.is_finite() && e.is_finite(), "{c}");
            assert!(c["etc_w_per_m_k"].as_f64().unwrap() > 0.0, "{c}");
        }
    }
    // The skin changes only the speed: every skin row has the reference's ETC, φ and Z to the
    // last bit, and the report says so.
    for c in cases.iter().filter(|c| c["knob"] == "skin") {
        let same = c["etc_error"].as_f64() == Some(0.0)
            && c["packing_fraction_error"].as_f64() == Some(0.0)
            && c["coordination_error"].as_f64() == Some(0.0);
        assert!(same, "the neighbour skin changed a result: {c}");
        assert_eq!(c["bit_identical"].as_bool(), Some(true), "{c}");
        assert!(!c["note"].as_str().unwrap().starts_with("NOT"), "{c}");
    }
    // The steady solve's tolerance: the tightest is the reference; a looser one is faster or as
    // fast and its error is what the tolerance lets through (well below 1 % at 1e-8).
    let tol: Vec<_> = cases.iter().filter(|c| c["knob"] == "solver_tolerance").collect();
    assert_eq!(tol.len(), 3, "{tol:?}");
    assert!(tol[0]["reference"] == true && tol[0]["setting"].as_str().unwrap().starts_with("1e-12"), "{:?}", tol[0]);
    let at_1e8 = tol.iter().find(|c| c["setting"] == "1e-8").unwrap();
    assert!(at_1e8["etc_error"].as_f64().unwrap().abs() < 1e-3, "{at_1e8}");
    // Leaving out the gas gap, which carries almost all the heat in air, is a large error.
    let no_gas = cases.iter().find(|c| c["setting"] == "without gas gap").unwrap();
    assert!(no_gas["etc_error"].as_f64().unwrap() < -0.5, "{no_gas}");
    // Two seeds give a scatter; radiation is off, so no path is named to switch off but contact
    // carries ~1 %: within half of 5 % it is named.
    assert_eq!(json["seeds_run"], 2);
    assert!(json["seed_scatter_etc"].as_f64().unwrap().is_finite());
    let off: Vec<&str> = json["paths_to_switch_off"].as_array().unwrap().iter().map(|x| x.as_str().unwrap()).collect();
    assert!(off.iter().any(|p| p.starts_with("contact")) && !off.iter().any(|p| p.starts_with("radiation")), "{off:?}");
    for f in ["tradeoffs.csv", "tradeoffs.md", "tradeoffs.png"] {
        assert!(std::fs::metadata(out.join(f)).unwrap().len() > 100, "{f}");
    }
    let csv = std::fs::read_to_string(out.join("tradeoffs.csv")).unwrap();
    assert_eq!(csv.lines().count(), cases.len() + 1);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_options_are_located_errors() {
    let dir = scratch("bad");
    let scenario = tiny(&dir);
    let run = |args: &[&str]| {
        let o = Command::new(BIN).arg("tradeoffs").arg(&scenario).args(args).output().unwrap();
        assert!(!o.status.success(), "{args:?} must fail");
        assert!(o.stdout.is_empty());
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    let e = run(&["--knobs", "faces,fces"]);
    assert!(e.contains("--knobs: item 2 `fces` is not a knob (did you mean `faces`?)"), "{e}");
    let e = run(&["--tolerance", "0"]);
    assert!(e.contains("--tolerance") && e.contains("(0, 1)"), "{e}");
    let e = run(&["--tolerance", "1.5"]);
    assert!(e.contains("--tolerance"), "{e}");
    let e = run(&["--budget=-3"]);
    assert!(e.contains("--budget"), "{e}");
    // Nothing was poured.
    assert!(!PathBuf::from("out/tiny_tradeoffs").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Start `args`, send SIGINT once `ready` exists and two more seconds have passed, and return the
/// exit code and stderr.
fn interrupt_when(args: &[&std::ffi::OsStr], ready: &std::path::Path) -> (Option<i32>, String) {
    let start = std::time::Instant::now();
    let child = common::start_when_ready(Command::new(BIN).args(args), ready);
    // SAFETY: kill only sends a signal to the child started above.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) }, 0);
    let o = child.wait_with_output().unwrap();
    assert!(start.elapsed().as_secs() < 120, "took {:?} to stop", start.elapsed());
    (o.status.code(), String::from_utf8_lossy(&o.stderr).to_string())
}

#[test]
fn an_interrupted_tradeoffs_writes_what_it_has_and_exits_130() {
    // The reference pour never settles: SIGINT stops it; the outputs say that nothing was compared.
    let dir = scratch("interrupted");
    let scenario = tiny(&dir);
    let text = std::fs::read_to_string(&scenario)
        .unwrap()
        .replace("min_steps: 2000, max_steps: 60000", "min_steps: 100000000, max_steps: 100000000");
    assert!(text.contains("max_steps: 100000000"));
    std::fs::write(&scenario, text).unwrap();
    let out = dir.join("out");
    let (code, stderr) = interrupt_when(
        &["tradeoffs".as_ref(), scenario.as_os_str(), "--out".as_ref(), out.as_os_str()],
        &out.join("cases").join("reference"),
    );
    assert_eq!(code, Some(130), "{stderr}");
    assert!(
        stderr.contains("interrupted: 0 cases done; not run: every knob: interrupted during the reference pour; wrote"),
        "{stderr}"
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("tradeoffs.json")).unwrap()).unwrap();
    assert_eq!(r["complete"], false);
    assert_eq!(r["cases"].as_array().map(Vec::len), Some(0));
    assert!(std::fs::read_to_string(out.join("tradeoffs.md")).unwrap().contains("**Incomplete**"));
    let _ = std::fs::remove_dir_all(&dir);
}

//! A run records `bed.rrd`: a small oblate-ellipsoid bed in nitrogen at 600 K with radiation (the
//! README's acceptance case) is poured, recorded and heated; the recording is decoded from Rust
//! (entity paths, instance counts, both timelines) and checked by the real rerun CLI
//! (`rerun rrd verify`, found via THERMOBED_RERUN or PATH; required when THERMOBED_REQUIRE_RERUN=1).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use thermobed::models::ModelRegistry;
use thermobed::run::{run_scenario_recorded, RunOptions};

const SCENARIO: &str = r#"
Scenario(
    name: "oblate_nitrogen_600k",
    seed: 4,
    domain: (size: (0.006, 0.006, 0.02), periodic: (true, true)),
    materials: [(name: "alumina", density: 3900.0, youngs_modulus: 1e8, poisson_ratio: 0.25)],
    contact: (damping: Restitution(0.3), friction: 0.4),
    particles: [(material: "alumina", shape: Spheroid(diameter: 0.001, aspect_ratio: 0.5), count: 150, temperature: 600.0)],
    heat: Some((gas: "nitrogen", radiation: Some((neighbourhood: 1.5)))),
    phases: [
        Pack(region: Some((min: (0.0, 0.0, 0.0), max: (0.006, 0.006, 0.008))), settle: (max_steps: 3000)),
        Thermal(temperature: Some(600.0)),
    ],
    output: (record_every: 500),
)
"#;

fn rerun_cli() -> Option<PathBuf> {
    let cand = match std::env::var_os("THERMOBED_RERUN") {
        Some(p) if !p.is_empty() => Some(PathBuf::from(p)),
        _ => std::env::split_paths(&std::env::var_os("PATH").unwrap_or_default())
            .map(|d| d.join("rerun"))
            .find(|p| p.is_file()),
    };
    let ok = cand.as_ref().is_some_and(|c| {
        Command::new(c)
            .arg("--version")
            .output()
            .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).contains("rerun-cli 0.36.3"))
    });
    if ok {
        return cand;
    }
    if std::env::var("THERMOBED_REQUIRE_RERUN").as_deref() == Ok("1") {
        panic!("THERMOBED_REQUIRE_RERUN=1 but no rerun-cli 0.36.3 (run .ci/rerun-cli.sh)");
    }
    eprintln!("skipped the rerun CLI check: no rerun-cli 0.36.3");
    None
}

#[test]
fn run_records_a_verified_rrd() {
    let dir = std::env::temp_dir().join(format!("thermobed-rec-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("scenario.ron");
    std::fs::write(&file, SCENARIO).unwrap();
    let ls = thermobed::scenario::load(&file).unwrap();
    let o = run_scenario_recorded(
        &ls,
        &RunOptions { out_dir: dir.clone(), timings: false, bed_only: false },
        &ModelRegistry::builtin(),
        true,
    )
    .unwrap();
    let k = o.results["etc_w_per_m_k"].as_f64().unwrap();
    assert!(k.is_finite() && k > 0.0, "ETC {k}");
    let rrd = dir.join("bed.rrd");
    let sum = thermobed_record::summarize(&rrd).unwrap();
    for tl in ["step", "sim_time"] {
        assert!(sum.timelines.contains_key(tl), "timeline {tl} missing: {:?}", sum.timelines);
    }
    let particles = sum.entity("bed/particles").expect("bed/particles");
    assert!(particles.temporal_rows >= 3, "frames: {}", particles.temporal_rows);
    let centers = particles.components.iter().find(|(k, _)| k.contains("centers")).expect("Ellipsoids3D centers").1;
    println!(
        "bed/particles: {} rows, components {:?}",
        particles.temporal_rows,
        particles.components.keys().collect::<Vec<_>>()
    );
    assert!(
        !centers.instances.is_empty() && centers.instances.iter().all(|&n| n == 150),
        "instance counts {:?}",
        centers.instances
    );
    let temps = &particles.components["temperature"];
    assert!(temps.instances.iter().all(|&n| n == 150), "temperature values {:?}", temps.instances);
    // The pour is at one temperature: those frames are coloured by contacts per particle, which are
    // logged with them; the layout (blueprint) and the results document go with the recording.
    let contacts = particles.components.get("contacts").expect("contacts per particle in the isothermal frames");
    assert!(!contacts.instances.is_empty() && contacts.instances.iter().all(|&n| n == 150), "{:?}", contacts.instances);
    assert!(contacts.instances.len() < temps.instances.len(), "thermal frames are coloured by temperature");
    assert!(sum.blueprint_chunks > 0, "no viewer layout in the recording");
    assert!(sum.entity("results").is_some(), "no results document");
    // Frames on both timelines: the step numbers of the frames are distinct.
    assert!(particles.times.get("step").is_some_and(|t| t.len() >= 3), "{:?}", particles.times);
    for e in ["bed/layers", "bed/heat_network", "thermal/etc_w_per_m_k", "stats/kinetic_energy_j", "log"] {
        assert!(
            sum.entity(e).is_some() || sum.entities.keys().any(|k| k.starts_with(&format!("/{e}"))),
            "entity {e} missing: {:?}",
            sum.entities.keys().collect::<Vec<_>>()
        );
    }
    if let Some(cli) = rerun_cli() {
        let out = Command::new(cli).args(["rrd", "verify"]).arg(&rrd).output().unwrap();
        assert!(
            out.status.success(),
            "rerun rrd verify: {}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let _ = Path::new(&dir);
    std::fs::remove_dir_all(&dir).ok();
}

/// A `thermobed run` of the quickstart's pour made endless (10⁷ steps), in a fresh folder
/// `thermobed-{tag}-PID`; returns the child once its recording has started and the pour has run
/// for two more seconds, with the folder and the run's output folder.
fn start_endless_pour(tag: &str) -> (std::process::Child, PathBuf, PathBuf) {
    let dir = std::env::temp_dir().join(format!("thermobed-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("scenarios/quickstart.ron"))
        .unwrap()
        .replace("min_steps: 2000, max_steps: 60000", "min_steps: 10000000, max_steps: 10000000");
    // 10^7 steps: far more than the test waits for, with a recording estimate (0.6 GB) that a
    // small disk still has room for (`run` refuses a recording beyond the free space).
    assert!(text.contains("max_steps: 10000000"));
    let file = dir.join("endless.ron");
    std::fs::write(&file, text).unwrap();
    let out = dir.join("out");
    // Until the recording has started and the pour is under way.
    let child = common::start_when_ready(
        Command::new(env!("CARGO_BIN_EXE_thermobed")).arg("run").arg(&file).arg("--out").arg(&out),
        &out.join("bed.rrd.partial"),
    );
    (child, dir, out)
}

/// Wait up to `secs` for the child to end.
fn wait_for(child: &mut std::process::Child, secs: f64, what: &str) -> std::process::ExitStatus {
    let start = std::time::Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed().as_secs_f64() > secs {
            let _ = child.kill();
            panic!("the run did not stop within {secs} s after {what}");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// No file in the run's folder looks like the output of a complete run: no `bed.rrd` or
/// `packing.txt`, and a `results.json`, if there is one, says `"complete": false`.
fn assert_nothing_looks_complete(out: &Path) {
    for name in ["bed.rrd", "packing.txt"] {
        assert!(!out.join(name).exists(), "{name} after a run that did not end");
    }
    if let Ok(text) = std::fs::read_to_string(out.join("results.json")) {
        let r: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(r["complete"], false, "{text}");
    }
}

/// SIGINT during a pour that would not end by itself: the run stops at a step boundary, exits with
/// 130, and leaves a closed, readable recording and a `results.json` that says it is incomplete and
/// where it stopped.
#[test]
fn an_interrupted_run_leaves_readable_outputs() {
    let (mut child, dir, out) = start_endless_pour("interrupt");
    let kill = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
    let status = wait_for(&mut child, 120.0, "SIGINT");
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("interrupted: phases[0] Pack at step"), "{stderr}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    assert_eq!(r["complete"], false);
    assert_eq!(r["interrupted"]["phase"], "Pack");
    let steps = r["interrupted"]["step"].as_u64().unwrap();
    assert!(steps > 0 && steps < 10_000_000 && r["steps"].as_u64() == Some(steps), "{}", r["interrupted"]);
    assert!(r.get("etc_w_per_m_k").is_none(), "no Thermal phase ran");
    let rrd = out.join("bed.rrd");
    assert!(rrd.is_file() && !out.join("bed.rrd.partial").exists());
    let sum = thermobed_record::summarize(&rrd).unwrap();
    assert!(!sum.entities.is_empty());
    if let Some(cli) = rerun_cli() {
        let v = Command::new(cli).args(["rrd", "verify"]).arg(&rrd).output().unwrap();
        assert!(v.status.success(), "rerun rrd verify: {}", String::from_utf8_lossy(&v.stderr));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// SIGTERM stops a run as SIGINT does: at a step boundary, exit 130, an incomplete
/// `results.json` that says where.
#[test]
fn sigterm_stops_a_run_as_sigint_does() {
    let (mut child, dir, out) = start_endless_pour("sigterm");
    // SAFETY: kill only sends a signal to the child started above.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) }, 0);
    let status = wait_for(&mut child, 120.0, "SIGTERM");
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(status.code(), Some(130), "{stderr}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    assert_eq!(r["complete"], false);
    assert_eq!(r["interrupted"]["phase"], "Pack");
    assert!(out.join("bed.rrd").is_file() && !out.join("bed.rrd.partial").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A second signal ends the process at once (exit 130), before the run reaches its next step
/// boundary, and what it leaves does not look like a complete run. The run is stopped (SIGSTOP)
/// while SIGINT and SIGTERM are sent, so that both are pending and delivered together when it
/// continues (two SIGINTs would merge into one).
#[test]
fn a_second_signal_ends_a_run_at_once() {
    let (mut child, dir, out) = start_endless_pour("second-signal");
    let pid = child.id() as libc::pid_t;
    // SAFETY: kill only sends signals to the child started above.
    unsafe {
        assert_eq!(libc::kill(pid, libc::SIGSTOP), 0);
        std::thread::sleep(std::time::Duration::from_millis(200));
        assert_eq!(libc::kill(pid, libc::SIGINT), 0);
        assert_eq!(libc::kill(pid, libc::SIGTERM), 0);
        assert_eq!(libc::kill(pid, libc::SIGCONT), 0);
    }
    let status = wait_for(&mut child, 5.0, "SIGINT and SIGTERM");
    assert_eq!(status.code(), Some(130));
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!stderr.contains("interrupted: phases[0]"), "the run stopped at a step boundary: {stderr}");
    assert_nothing_looks_complete(&out);
    let _ = std::fs::remove_dir_all(&dir);
}

/// SIGKILL cannot be caught: the run's outputs are written to temporary names and renamed only
/// when complete, so what it leaves does not look like a complete run.
#[test]
fn sigkill_leaves_no_file_that_looks_complete() {
    let (mut child, dir, out) = start_endless_pour("sigkill");
    child.kill().unwrap();
    let status = wait_for(&mut child, 10.0, "SIGKILL");
    assert!(!status.success());
    assert!(out.join("bed.rrd.partial").exists(), "the recording under its temporary name");
    assert_nothing_looks_complete(&out);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_recording_and_time_estimates_match_a_recorded_pour() {
    // The figures `check` uses (thermobed::estimate): bytes of the recording per particle and
    // frame, and the time of a pour as an order, against a 1,000-sphere pour of 8,000 steps
    // recorded every 100 steps.
    let dir = std::env::temp_dir().join(format!("thermobed-estimate-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("pour.ron");
    std::fs::write(
        &file,
        r#"Scenario(
    name: "pour",
    domain: (size: (0.02, 0.02, 0.04)),
    materials: [(name: "glass", density: 2500.0, youngs_modulus: 5e7, poisson_ratio: 0.3)],
    contact: (damping: Restitution(0.3), friction: 0.5),
    particles: [(material: "glass", shape: Sphere(radius: 0.001), count: 1000)],
    phases: [Pack(settle: (min_steps: 8000, max_steps: 8000))],
    output: (record_every: 100),
)"#,
    )
    .unwrap();
    let ls = thermobed::scenario::load(&file).unwrap();
    let est = thermobed::estimate::estimate(&ls);
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let t0 = std::time::Instant::now();
    let o = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| {
            run_scenario_recorded(
                &ls,
                &RunOptions { out_dir: out.clone(), ..Default::default() },
                &ModelRegistry::builtin(),
                true,
            )
        })
        .unwrap();
    let wall = t0.elapsed().as_secs_f64();
    assert_eq!(o.sim.steps, 8000);
    let size = std::fs::metadata(out.join("bed.rrd")).unwrap().len() as f64;
    let per = size / (est.frames as f64 * 1000.0);
    println!(
        "recording {size} B for {} frames × 1000 particles: {per:.1} B per particle and frame (estimate {} B); \
         pour {wall:.2} s on one thread (estimate {:.2} s)",
        est.frames,
        thermobed::estimate::RECORD_BYTES,
        est.phases[0].seconds
    );
    let ratio = size / est.recording_bytes;
    assert!((0.7..=1.3).contains(&ratio), "recording {size} B, estimated {} B", est.recording_bytes);
    // An order of magnitude: within a factor of 10 either way.
    let r = wall / est.phases[0].seconds;
    assert!((0.1..=10.0).contains(&r), "pour took {wall:.2} s, estimated {:.2} s", est.phases[0].seconds);
    let _ = std::fs::remove_dir_all(&dir);
}

//! Sweeps on Slurm (`thermobed submit`, `thermobed gather`), through the binary: the job scripts of
//! `--dry-run`, a rerun that skips complete cases, `gather` listing failed and missing cases and
//! reproducing a local sweep's `sweep.csv`, the option errors, and a real submission to a Slurm
//! cluster (`sbatch` on PATH and a controller answering `sinfo`; required when
//! THERMOBED_REQUIRE_SLURM=1, as `.ci/run` sets after starting a single-node cluster) whose
//! `sweep.csv` must equal the local sweep's, case for case.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

const EXE: &str = env!("CARGO_BIN_EXE_thermobed");

/// 60 spheres (d = 1 mm) poured into a 3 × 3 mm periodic column, then heated; `SWEEP` is replaced.
const TINY: &str = r#"Scenario(
    name: "cluster_tiny",
    seed: 5,
    domain: (size: (0.003, 0.003, 0.03), periodic: (true, true)),
    materials: [
        (name: "glass", density: 2500.0, youngs_modulus: 5e7, poisson_ratio: 0.3, conductivity: Some(1.0)),
    ],
    contact: (damping: Restitution(0.3), friction: 0.5),
    particles: [(material: "glass", shape: Sphere(radius: 0.0005), count: 60)],
    heat: Some((gas: "air")),
    phases: [
        Pack(
            region: Some((min: (0.0, 0.0, 0.0), max: (0.003, 0.003, 0.02))),
            settle: (kinetic_energy_ratio: 1e-4, min_steps: 1000, max_steps: 80000),
        ),
        Thermal(hot: 310.0, cold: 300.0, layers: 1.0),
    ],
    sweep: Some((parameters: [SWEEP])),
)
"#;

/// Only thermal fields vary: the bed is shared.
const CONDUCTIVITY: &str = r#"(path: "materials[0].conductivity", values: [1.0, 10.0, 100.0])"#;
/// Case 1's layers leave no room in the bed (6.6 mm high): it fails when it runs.
const LAYERS: &str = r#"(path: "phases[1].Thermal.layers", values: [1.0, 6.0, 1.5])"#;

fn scratch(base: &Path, name: &str) -> PathBuf {
    let dir = base.join(format!("thermobed-cluster-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn scenario(dir: &Path, sweep: &str) -> PathBuf {
    let f = dir.join("tiny.ron");
    std::fs::write(&f, TINY.replace("SWEEP", sweep)).unwrap();
    f
}

fn thermobed(args: &[&str]) -> Output {
    let o = Command::new(EXE).args(args).output().unwrap();
    eprintln!(
        "$ thermobed {}\n{}{}(exit {:?})",
        args.join(" "),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
        o.status.code()
    );
    o
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).to_string()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn dry_run_writes_the_job_scripts() {
    let dir = scratch(&std::env::temp_dir(), "dry");
    let file = scenario(&dir, CONDUCTIVITY);
    // A space in the folder: the scripts quote it.
    let out = dir.join("sweep 1");
    let o = thermobed(&[
        "submit",
        s(&file),
        "--out",
        s(&out),
        "--dry-run",
        "--partition",
        "debug",
        "--time",
        "0:10:00",
        "--cpus-per-case",
        "2",
    ]);
    assert!(o.status.success());
    assert!(stdout(&o).contains("nothing submitted"), "{}", stdout(&o));
    let out = std::fs::canonicalize(&out).unwrap();
    for c in 0..3 {
        assert!(out.join(format!("case_{c:03}/case.ron")).is_file());
        assert!(!out.join(format!("case_{c:03}/results.json")).exists());
    }
    assert!(out.join("sweep.json").is_file());
    assert!(out.join("slurm/logs").is_dir());
    let exe = std::fs::canonicalize(EXE).unwrap();
    let bed = read(&out.join("slurm/bed.sbatch"));
    let cases = read(&out.join("slurm/cases.sbatch"));
    let gather = read(&out.join("slurm/gather.sbatch"));
    let submit = read(&out.join("slurm/submit.sh"));
    for (name, t) in [("bed", &bed), ("cases", &cases), ("gather", &gather)] {
        assert!(t.starts_with("#!/bin/bash\n"), "{name}: {t}");
        assert!(t.contains("#SBATCH --partition=debug\n") && t.contains("#SBATCH --time=0:10:00\n"), "{name}: {t}");
        assert!(t.contains(&format!("#SBATCH --output={}/slurm/logs/", out.display())), "{name}: {t}");
        assert!(t.contains(&format!("\ncd '{}'\n", out.display())), "{name}: {t}");
        assert!(t.contains(&format!("exec {} ", exe.display())), "{name}: the binary by absolute path: {t}");
    }
    assert!(bed.contains("#SBATCH --cpus-per-task=2\n") && bed.contains("sweep-bed") && bed.contains("--threads 2"));
    assert!(cases.contains("#SBATCH --array=0-2\n"), "{cases}");
    assert!(cases.contains("#SBATCH --cpus-per-task=2\n") && cases.contains("--threads 2"), "{cases}");
    assert!(cases.contains("sweep-case") && cases.contains("$SLURM_ARRAY_TASK_ID"), "{cases}");
    assert!(
        cases.contains("#SBATCH --kill-on-invalid-dep=yes\n") && gather.contains("#SBATCH --kill-on-invalid-dep=yes\n")
    );
    assert!(gather.contains(&format!(" gather '{}'\n", out.display())), "{gather}");
    for f in ["bed.sbatch", "cases.sbatch", "gather.sbatch", "submit.sh"] {
        let o = Command::new("bash").arg("-n").arg(out.join("slurm").join(f)).output().unwrap();
        assert!(o.status.success(), "{f}: {}", stderr(&o));
    }
    // The chain: the array after the bed, the gather after the array.
    let lines: Vec<&str> = submit.lines().filter(|l| l.contains("sbatch")).collect();
    assert_eq!(lines.len(), 3, "{submit}");
    assert!(lines[0].starts_with("bed=$(sbatch --parsable ") && lines[0].contains("bed.sbatch"), "{submit}");
    assert!(lines[1].contains("--dependency=afterok:$bed ") && lines[1].contains("cases.sbatch"), "{submit}");
    assert!(lines[2].contains("--dependency=afterok:$cases ") && lines[2].contains("gather.sbatch"), "{submit}");
    // A sweep that moves the bed: no bed job, the array depends on nothing.
    let file = scenario(&dir, r#"(path: "contact.friction", values: [0.2, 0.4])"#);
    let o = thermobed(&["submit", s(&file), "--out", s(&dir.join("moving")), "--dry-run"]);
    assert!(o.status.success());
    let m = std::fs::canonicalize(dir.join("moving")).unwrap();
    assert!(!m.join("slurm/bed.sbatch").exists());
    let cases = read(&m.join("slurm/cases.sbatch"));
    assert!(cases.contains("#SBATCH --array=0-1\n") && cases.contains("--threads 1") && !cases.contains("--partition"));
    assert!(!read(&m.join("slurm/submit.sh")).contains("afterok:$bed"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_rerun_of_submit_skips_complete_cases() {
    let dir = scratch(&std::env::temp_dir(), "rerun");
    let file = scenario(&dir, CONDUCTIVITY);
    let out = dir.join("sweep");
    assert!(thermobed(&["submit", s(&file), "--out", s(&out), "--dry-run"]).status.success());
    // What the bed job and case 0's task run.
    assert!(thermobed(&["sweep-bed", s(&out)]).status.success());
    let o = thermobed(&["sweep-case", s(&out), "1"]);
    assert!(o.status.success());
    assert!(stdout(&o).contains("ETC"), "{}", stdout(&o));
    let r1 = read(&out.join("case_001/results.json"));
    let o = thermobed(&["submit", s(&file), "--out", s(&out), "--dry-run"]);
    assert!(o.status.success());
    assert!(stdout(&o).contains("1 complete already, skipped: 1\n"), "{}", stdout(&o));
    let cases = read(&out.join("slurm/cases.sbatch"));
    assert!(cases.contains("#SBATCH --array=0,2\n"), "{cases}");
    // The bed is built: no bed job, and the array waits for nothing.
    assert!(!out.join("slurm/bed.sbatch").exists());
    let submit = read(&out.join("slurm/submit.sh"));
    assert!(!submit.contains("bed.sbatch") && !submit.contains("afterok:$bed"), "{submit}");
    assert_eq!(read(&out.join("case_001/results.json")), r1, "the complete case is left as it was");
    // Once every case is complete, only the gather is left.
    for c in ["0", "2"] {
        assert!(thermobed(&["sweep-case", s(&out), c]).status.success());
    }
    let o = thermobed(&["submit", s(&file), "--out", s(&out), "--dry-run"]);
    assert!(stdout(&o).contains("every case is complete"), "{}", stdout(&o));
    assert!(!out.join("slurm/cases.sbatch").exists());
    let submit = read(&out.join("slurm/submit.sh"));
    assert_eq!(submit.lines().filter(|l| l.contains("sbatch")).count(), 1, "{submit}");
    // An edited case is not complete any more: its old results are removed and it is run again.
    let edited = read(&file).replace("values: [1.0, 10.0, 100.0]", "values: [1.0, 10.0, 50.0]");
    std::fs::write(&file, edited).unwrap();
    let o = thermobed(&["submit", s(&file), "--out", s(&out), "--dry-run"]);
    assert!(stdout(&o).contains("skipped: 0-1"), "{}", stdout(&o));
    assert!(read(&out.join("slurm/cases.sbatch")).contains("#SBATCH --array=2\n"));
    assert!(!out.join("case_002/results.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn gather_lists_failed_and_missing_cases() {
    let dir = scratch(&std::env::temp_dir(), "gather");
    let file = scenario(&dir, LAYERS);
    let out = dir.join("sweep");
    assert!(thermobed(&["submit", s(&file), "--out", s(&out), "--dry-run"]).status.success());
    assert!(thermobed(&["sweep-bed", s(&out)]).status.success());
    assert!(thermobed(&["sweep-case", s(&out), "0"]).status.success());
    let o = thermobed(&["sweep-case", s(&out), "1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("too shallow"), "{}", stderr(&o));
    // Case 2 never ran.
    let o = thermobed(&["gather", s(&out)]);
    assert_eq!(o.status.code(), Some(2), "failed and missing cases: exit 2");
    let text = stdout(&o);
    assert!(text.contains("3 cases, 1 complete, 1 failed, 1 missing"), "{text}");
    let line = |c: &str| text.lines().find(|l| l.starts_with(c)).unwrap_or_else(|| panic!("no `{c}` in {text}"));
    assert!(line("case 1 (phases[1].Thermal.layers = 6.0): ").contains("too shallow"), "{text}");
    line("case 2 (phases[1].Thermal.layers = 1.5): missing: case_002 has no results.json");
    assert!(!text.contains("case 0 ("), "{text}");
    assert!(stderr(&o).contains("1 of 3 cases failed and 1 are missing"), "{}", stderr(&o));
    let (h, rows) = common::read_csv(&out.join("sweep.csv"));
    assert_eq!(rows.len(), 3);
    let (e, err) = (h.iter().position(|x| x == "etc_w_per_m_k").unwrap(), h.iter().position(|x| x == "error").unwrap());
    assert!(rows[0][e].parse::<f64>().unwrap() > 0.0 && rows[0][err].is_empty());
    assert!(rows[1][e].is_empty() && rows[1][err].contains("too shallow"), "{:?}", rows[1]);
    assert!(rows[2][err].starts_with("missing: "), "{:?}", rows[2]);
    // A missing shared bed is named.
    std::fs::remove_file(out.join("bed/bed_packing.txt")).unwrap();
    let o = thermobed(&["sweep-case", s(&out), "2"]);
    assert_eq!(o.status.code(), Some(2));
    let o = thermobed(&["gather", s(&out)]);
    assert!(stdout(&o).contains("shared bed"), "{}", stdout(&o));
    assert!(stdout(&o).contains("case 2 (phases[1].Thermal.layers = 1.5): the shared bed"), "{}", stdout(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn gather_after_a_local_sweep_writes_the_same_sweep_csv() {
    let dir = scratch(&std::env::temp_dir(), "local");
    let file = scenario(&dir, CONDUCTIVITY);
    let out = dir.join("sweep");
    assert!(thermobed(&["run", s(&file), "--out", s(&out), "--threads", "2"]).status.success());
    let local = read(&out.join("sweep.csv"));
    let plots = std::fs::read_dir(out.join("plots")).unwrap().count();
    assert!(plots >= 1);
    std::fs::remove_file(out.join("sweep.csv")).unwrap();
    std::fs::remove_dir_all(out.join("plots")).unwrap();
    let o = thermobed(&["gather", s(&out)]);
    assert!(o.status.success());
    assert!(stdout(&o).contains("3 cases, 3 complete, 0 failed, 0 missing"), "{}", stdout(&o));
    assert_eq!(read(&out.join("sweep.csv")), local);
    assert_eq!(std::fs::read_dir(out.join("plots")).unwrap().count(), plots);
    let o = thermobed(&["gather", s(&dir)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("is not a sweep's folder: it has no sweep.json"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn submit_errors_are_clear() {
    let dir = scratch(&std::env::temp_dir(), "errors");
    let file = scenario(&dir, CONDUCTIVITY);
    let out = dir.join("sweep");
    let err = |args: &[&str]| {
        let mut a = vec!["submit", s(&file), "--out", s(&out)];
        a.extend_from_slice(args);
        let o = thermobed(&a);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        stderr(&o)
    };
    for t in ["abc", "1:2:3:4", "1-", "-5", "0", "0:00"] {
        let e = err(&[&format!("--time={t}"), "--dry-run"]);
        assert!(e.contains(&format!("--time {t:?}")) && !e.contains("panicked"), "{e}");
    }
    for t in ["30", "2:00:00", "1-12", "1-12:00:00", "UNLIMITED"] {
        let o = thermobed(&["submit", s(&file), "--out", s(&out), "--dry-run", "--time", t]);
        assert!(o.status.success(), "--time {t}");
    }
    assert!(err(&["--cpus-per-case", "0", "--dry-run"]).contains("--cpus-per-case must be at least 1"));
    assert!(err(&["--partition", "a b", "--dry-run"]).contains("--partition \"a b\": not a partition name"));
    // No sbatch on PATH, no --dry-run: what to install.
    let o = Command::new(EXE).args(["submit", s(&file), "--out", s(&out)]).env("PATH", s(&dir)).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("`sbatch` is not on PATH") && e.contains("apt-get install slurm-client"), "{e}");
    // A scenario without a sweep.
    let plain = dir.join("plain.ron");
    std::fs::write(&plain, read(&file).replace(&format!("Some((parameters: [{CONDUCTIVITY}]))"), "None")).unwrap();
    let o = thermobed(&["submit", s(&plain), "--out", s(&out), "--dry-run"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("plain.ron") && stderr(&o).contains("the scenario has no sweep"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A Slurm controller answers, or why the test cannot run.
fn slurm_available() -> Result<(), String> {
    if let Err(e) = Command::new("sbatch").arg("--version").output() {
        return Err(format!("no `sbatch` on PATH ({e}); install slurm-wlm and start a cluster"));
    }
    let sinfo = Command::new("sinfo").args(["-h", "-o", "%P %a %T"]).output();
    match sinfo {
        Err(e) => Err(format!("no Slurm (sinfo: {e}); install slurm-wlm and start a cluster")),
        Ok(o) if !o.status.success() => {
            Err(format!("no Slurm controller answers: sinfo: {}", String::from_utf8_lossy(&o.stderr).trim()))
        }
        Ok(o) => {
            eprintln!("sinfo: {}", String::from_utf8_lossy(&o.stdout).trim());
            Ok(())
        }
    }
}

/// Wait until none of the jobs is in the queue.
fn wait_for(jobs: &[String], timeout: Duration) {
    let t = Instant::now();
    loop {
        let o = Command::new("squeue").args(["-h", "-o", "%i %T", "-j", &jobs.join(",")]).output().unwrap();
        let q = String::from_utf8_lossy(&o.stdout).trim().to_string();
        if q.is_empty() {
            return;
        }
        assert!(t.elapsed() < timeout, "jobs still queued after {timeout:?}: {q}");
        std::thread::sleep(Duration::from_millis(500));
    }
}

fn job_state(id: &str) -> String {
    let o = Command::new("scontrol").args(["show", "job", id]).output().unwrap();
    let t = String::from_utf8_lossy(&o.stdout).to_string();
    t.split_whitespace().find_map(|w| w.strip_prefix("JobState=")).unwrap_or("").to_string()
}

#[test]
fn slurm_sweep_equals_the_local_sweep() {
    if let Err(why) = slurm_available() {
        if std::env::var("THERMOBED_REQUIRE_SLURM").as_deref() == Ok("1") {
            panic!("THERMOBED_REQUIRE_SLURM=1 but {why}");
        }
        eprintln!("skipped the Slurm submission: {why}");
        return;
    }
    // Under the target folder: the jobs must see it (on one node any folder would do).
    let dir = scratch(Path::new(env!("CARGO_TARGET_TMPDIR")), "slurm");
    let file = scenario(&dir, CONDUCTIVITY);
    let local = dir.join("local");
    assert!(thermobed(&["run", s(&file), "--out", s(&local), "--threads", "2"]).status.success());
    let out = dir.join("slurm");
    let t = Instant::now();
    let o = thermobed(&["submit", s(&file), "--out", s(&out), "--time", "10:00", "--cpus-per-case", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let job = |step: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(&format!("{step} job: ")))
            .unwrap_or_else(|| panic!("no {step} job in {text}"))
            .to_string()
    };
    let jobs = vec![job("bed"), job("cases"), job("gather")];
    assert!(text.contains(&format!("follow: squeue -j {}", jobs.join(","))), "{text}");
    wait_for(&jobs, Duration::from_secs(300));
    eprintln!("jobs {jobs:?} done in {:.1} s", t.elapsed().as_secs_f64());
    let out = std::fs::canonicalize(&out).unwrap();
    let logs = out.join("slurm/logs");
    let gather_log = logs.join(format!("gather.{}.out", jobs[2]));
    let state = job_state(&jobs[2]);
    assert!(
        out.join("sweep.csv").is_file(),
        "no sweep.csv; gather job {state}; logs: {:?}",
        std::fs::read_dir(&logs).map(|d| d.flatten().map(|e| e.file_name()).collect::<Vec<_>>())
    );
    assert!(state.is_empty() || state == "COMPLETED", "gather job {state}");
    assert!(read(&gather_log).contains("3 cases, 3 complete, 0 failed, 0 missing"));
    assert!(read(&logs.join(format!("bed.{}.out", jobs[0]))).contains("bed built once"));
    for c in 0..3 {
        let log = read(&logs.join(format!("case_{c:03}.{}.out", jobs[1])));
        assert!(log.contains(&format!("case {c} (")) && log.contains("ETC"), "{log}");
    }
    // Case for case, field for field: everything but the wall time is identical.
    let (hl, rl) = common::read_csv(&local.join("sweep.csv"));
    let (hs, rs) = common::read_csv(&out.join("sweep.csv"));
    assert_eq!(hl, hs);
    assert_eq!(rl.len(), 3);
    assert_eq!(rs.len(), 3);
    let wall = hl.iter().position(|h| h == "wall_time_s").unwrap();
    let etc = hl.iter().position(|h| h == "etc_w_per_m_k").unwrap();
    for (a, b) in rl.iter().zip(&rs) {
        for (k, h) in hl.iter().enumerate() {
            if k == wall {
                continue;
            }
            match (a[k].parse::<f64>(), b[k].parse::<f64>()) {
                (Ok(x), Ok(y)) => assert_eq!(x.to_bits(), y.to_bits(), "case {}: {h}: local {x} vs Slurm {y}", a[0]),
                _ => assert_eq!(a[k], b[k], "case {}: {h}", a[0]),
            }
        }
        eprintln!("case {}: ETC {} W/(m K) locally and on Slurm", a[0], a[etc]);
    }
    assert!(rl[2][etc].parse::<f64>().unwrap() > rl[0][etc].parse::<f64>().unwrap());
    assert!(out.join("plots/etc_w_per_m_k_vs_materials_0_conductivity.png").is_file());
    // Submitted again: every case is complete, only the gather runs.
    let o = thermobed(&["submit", s(&file), "--out", s(&out)]);
    assert!(o.status.success());
    let text = stdout(&o);
    assert!(text.contains("skipped: 0-2") && text.contains("every case is complete"), "{text}");
    assert!(!text.contains("cases job: ") && !text.contains("bed job: "), "{text}");
    let g = text.lines().find_map(|l| l.strip_prefix("gather job: ")).unwrap().to_string();
    wait_for(std::slice::from_ref(&g), Duration::from_secs(120));
    assert!(read(&logs.join(format!("gather.{g}.out"))).contains("3 complete"));
    let _ = std::fs::remove_dir_all(&dir);
}

//! Input handling of the `thermobed` binary, in the style of lumol's `tests/{good,bad}`.
//!
//! Every `*.ron` file in `tests/inputs/good/` and `tests/inputs/bad/` is a case: adding a file adds
//! a case. The binary is run on it (`thermobed check <file>` unless the file says otherwise), with
//! a fresh scratch folder as the working directory, `RUST_BACKTRACE=1`, and for `run` the options
//! `--out <scratch>/out --threads 1` unless the file gives its own.
//!
//! # Annotations
//!
//! The leading `//` comment lines of a case may hold directives, one per line:
//!
//! ```text
//! // command: run                  `check` (default) or `run`
//! // args: --out {tmp}/blocker/out  extra arguments after the scenario file
//! // touch: blocker                create an empty regular file at {tmp}/blocker first
//! // expect: bad_x.ron:12:9: contact: unknown field `colour`
//! ```
//!
//! Every bad case has at least one `expect:` line; each must occur in the error the binary prints
//! (as a substring of one line of stderr). In `args` and `expect`, `{tmp}` stands for the case's
//! scratch folder and `{dir}` for the folder of the case file; in `expect`, `{num}` matches a
//! number (`1.591e-5`, `0.02`, `-3`) and `{*}` any text within the line. For RON syntax and type
//! errors the fragment starts with `file.ron:line:column: `, the exact position reported; for
//! errors found by validation it gives the position of the offending value, or names the field
//! path when the value is not in the file.
//!
//! A bad case passes when the binary exits with a non-zero code (not a signal), stdout is empty,
//! stderr holds exactly one line starting with `error: `, that line starts with the path of the
//! case file and contains every expected fragment, stderr has no `panicked`, no backtrace and no
//! `caused by:` continuation lines, and nothing was written into the scratch folder (in
//! particular no `results.json`, and no empty output folder left behind).
//!
//! A good case passes when the binary exits with 0 and stderr has no `error`, `panicked` or
//! backtrace; a good `run` case must also write `results.json` into its output folder.
//!
//! All cases run, and the test reports every failing case before failing.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_thermobed");

/// Longest a case may take (a bad case that starts simulating would show up here).
const TIMEOUT: Duration = Duration::from_secs(120);

#[derive(Debug, Default)]
struct Case {
    path: PathBuf,
    command: String,
    args: Vec<String>,
    touch: Vec<String>,
    expect: Vec<String>,
}

fn parse_case(path: &Path) -> Result<Case, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read: {e}"))?;
    let text = String::from_utf8_lossy(&bytes);
    let mut case = Case { path: path.to_path_buf(), command: "check".into(), ..Default::default() };
    for line in text.lines() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let Some(comment) = line.strip_prefix("//") else { break };
        let comment = comment.trim_start();
        let Some((key, value)) = comment.split_once(':') else { continue };
        let value = value.strip_prefix(' ').unwrap_or(value).to_string();
        match key {
            "command" => {
                let v = value.trim();
                if v != "check" && v != "run" {
                    return Err(format!("unknown command `{v}` (check or run)"));
                }
                case.command = v.to_string();
            }
            "args" => case.args.extend(value.split_whitespace().map(String::from)),
            "touch" => case.touch.push(value.trim().to_string()),
            "expect" => case.expect.push(value.trim_end().to_string()),
            _ => {}
        }
    }
    Ok(case)
}

fn cases(kind: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/inputs").join(kind);
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "ron"))
        .collect();
    v.sort();
    v
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("thermobed-inputs-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Every file and folder below `dir`, relative to it.
fn tree(dir: &Path) -> BTreeSet<PathBuf> {
    let mut out = BTreeSet::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            out.insert(p.strip_prefix(dir).unwrap().to_path_buf());
            if e.file_type().map(|t| t.is_dir()).unwrap_or(false) {
                todo.push(p);
            }
        }
    }
    out
}

struct Output {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

fn run_bin(args: &[String], cwd: &Path) -> Result<Output, String> {
    let mut child = Command::new(BIN)
        .args(args)
        .current_dir(cwd)
        .env("RUST_BACKTRACE", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start {BIN}: {e}"))?;
    let start = Instant::now();
    loop {
        if child.try_wait().map_err(|e| e.to_string())?.is_some() {
            break;
        }
        if start.elapsed() > TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("timed out after {} s", TIMEOUT.as_secs()));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().map_err(|e| e.to_string())?;
    Ok(Output {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    })
}

/// A piece of an expected fragment.
#[derive(Debug)]
enum Part {
    Lit(String),
    Num,
    Any,
}

fn pattern(s: &str) -> Vec<Part> {
    let mut parts = Vec::new();
    let mut rest = s;
    while !rest.is_empty() {
        let next = [("{num}", 0), ("{*}", 1)].iter().filter_map(|(tok, k)| rest.find(tok).map(|i| (i, *tok, *k))).min();
        match next {
            Some((i, tok, k)) => {
                if i > 0 {
                    parts.push(Part::Lit(rest[..i].to_string()));
                }
                parts.push(if k == 0 { Part::Num } else { Part::Any });
                rest = &rest[i + tok.len()..];
            }
            None => {
                parts.push(Part::Lit(rest.to_string()));
                rest = "";
            }
        }
    }
    parts
}

/// Byte lengths of the numbers at the start of `s` (each prefix that is a number).
fn number_lengths(s: &str) -> Vec<usize> {
    let b = s.as_bytes();
    let mut i = 0;
    let mut ends = Vec::new();
    if i < b.len() && (b[i] == b'-' || b[i] == b'+') {
        i += 1;
    }
    let digits = |i: &mut usize| {
        let s = *i;
        while *i < b.len() && b[*i].is_ascii_digit() {
            *i += 1;
        }
        *i > s
    };
    if !digits(&mut i) {
        return ends;
    }
    ends.push(i);
    if i < b.len() && b[i] == b'.' {
        let mut j = i + 1;
        if digits(&mut j) {
            i = j;
            ends.push(i);
        }
    }
    if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
        let mut j = i + 1;
        if j < b.len() && (b[j] == b'-' || b[j] == b'+') {
            j += 1;
        }
        if digits(&mut j) {
            ends.push(j);
        }
    }
    ends
}

fn matches_here(s: &str, parts: &[Part]) -> bool {
    match parts.first() {
        None => true,
        Some(Part::Lit(l)) => s.starts_with(l.as_str()) && matches_here(&s[l.len()..], &parts[1..]),
        Some(Part::Num) => number_lengths(s).into_iter().rev().any(|n| matches_here(&s[n..], &parts[1..])),
        Some(Part::Any) => {
            s.char_indices().map(|(i, _)| i).chain([s.len()]).any(|i| matches_here(&s[i..], &parts[1..]))
        }
    }
}

fn line_matches(line: &str, fragment: &str) -> bool {
    let parts = pattern(fragment);
    line.char_indices().map(|(i, _)| i).chain([line.len()]).any(|i| matches_here(&line[i..], &parts))
}

fn substitute(s: &str, tmp: &Path, dir: &Path) -> String {
    s.replace("{tmp}", &tmp.display().to_string()).replace("{dir}", &dir.display().to_string())
}

fn arguments(case: &Case, tmp: &Path, dir: &Path) -> Vec<String> {
    let mut args = vec![case.command.clone(), case.path.display().to_string()];
    let extra: Vec<String> = case.args.iter().map(|a| substitute(a, tmp, dir)).collect();
    if case.command == "run" {
        if !extra.iter().any(|a| a == "--out") {
            args.extend(["--out".to_string(), tmp.join("out").display().to_string()]);
        }
        if !extra.iter().any(|a| a == "--threads") {
            args.extend(["--threads".to_string(), "1".to_string()]);
        }
    }
    args.extend(extra);
    args
}

fn no_crash(stderr: &str, problems: &mut Vec<String>) {
    for bad in ["panicked", "stack backtrace", "RUST_BACKTRACE", "Stack backtrace"] {
        if stderr.contains(bad) {
            problems.push(format!("stderr contains `{bad}`"));
        }
    }
}

/// Run one bad case; the problems found (empty: passed).
fn check_bad(case: &Case) -> Vec<String> {
    let mut problems = Vec::new();
    let name = case.path.file_stem().unwrap().to_string_lossy().into_owned();
    let dir = case.path.parent().unwrap().to_path_buf();
    let tmp = scratch(&format!("bad-{name}"));
    for t in &case.touch {
        std::fs::write(tmp.join(t), b"").unwrap();
    }
    let before = tree(&tmp);
    if case.expect.is_empty() {
        problems.push("no `// expect:` line".into());
    }
    let args = arguments(case, &tmp, &dir);
    let out = match run_bin(&args, &tmp) {
        Ok(o) => o,
        Err(e) => {
            problems.push(e);
            return problems;
        }
    };
    match out.code {
        None => problems.push("killed by a signal".into()),
        Some(0) => problems.push("exit code 0, expected a failure".into()),
        Some(_) => {}
    }
    if !out.stdout.trim().is_empty() {
        problems.push(format!("stdout is not empty: {:?}", out.stdout));
    }
    no_crash(&out.stderr, &mut problems);
    if out.stderr.lines().any(|l| l.trim_start().starts_with("caused by")) {
        problems.push("the error is not one paragraph (`caused by:` lines)".into());
    }
    let errors: Vec<&str> = out.stderr.lines().filter(|l| l.starts_with("error: ")).collect();
    if errors.len() != 1 {
        problems.push(format!("expected exactly one `error: ` line, got {}", errors.len()));
    }
    if let Some(e) = errors.first() {
        let file = case.path.display().to_string();
        if !e["error: ".len()..].starts_with(&file) {
            problems.push(format!("the error does not start with the file name {file}"));
        }
    }
    for x in &case.expect {
        let x = substitute(x, &tmp, &dir);
        if !errors.iter().any(|l| line_matches(l, &x)) {
            problems.push(format!("expected fragment not found: {x}"));
        }
    }
    let after = tree(&tmp);
    let written: Vec<_> = after.difference(&before).collect();
    if !written.is_empty() {
        problems.push(format!("wrote into the scratch folder: {written:?}"));
    }
    if after.iter().any(|p| p.file_name().is_some_and(|n| n == "results.json")) {
        problems.push("results.json was written".into());
    }
    if !problems.is_empty() {
        problems.push(format!("command: thermobed {}", args.join(" ")));
        problems.push(format!("stderr: {}", out.stderr.trim_end()));
    }
    let _ = std::fs::remove_dir_all(&tmp);
    problems
}

/// Run one good case; the problems found (empty: passed).
fn check_good(case: &Case) -> Vec<String> {
    let mut problems = Vec::new();
    let name = case.path.file_stem().unwrap().to_string_lossy().into_owned();
    let dir = case.path.parent().unwrap().to_path_buf();
    let tmp = scratch(&format!("good-{name}"));
    let args = arguments(case, &tmp, &dir);
    let out = match run_bin(&args, &tmp) {
        Ok(o) => o,
        Err(e) => return vec![e],
    };
    if out.code != Some(0) {
        problems.push(format!("exit code {:?}, expected 0", out.code));
    }
    no_crash(&out.stderr, &mut problems);
    if out.stderr.contains("error") {
        problems.push("stderr mentions an error".into());
    }
    if case.command == "run" && !tmp.join("out/results.json").is_file() {
        problems.push("no results.json in the output folder".into());
    }
    if !problems.is_empty() {
        problems.push(format!("command: thermobed {}", args.join(" ")));
        problems.push(format!("stderr: {}", out.stderr.trim_end()));
    }
    let _ = std::fs::remove_dir_all(&tmp);
    problems
}

fn report(failures: Vec<(PathBuf, Vec<String>)>, total: usize, kind: &str) {
    if failures.is_empty() {
        eprintln!("{total} {kind} cases passed");
        return;
    }
    let mut msg = format!("{} of {total} {kind} cases failed:\n", failures.len());
    for (p, probs) in &failures {
        msg += &format!("\n{}:\n", p.display());
        for x in probs {
            msg += &format!("    {x}\n");
        }
    }
    panic!("{msg}");
}

fn run_cases(kind: &str, check: fn(&Case) -> Vec<String>) {
    let files = cases(kind);
    assert!(!files.is_empty(), "no cases in tests/inputs/{kind}");
    let mut failures = Vec::new();
    for f in &files {
        let problems = match parse_case(f) {
            Ok(c) => check(&c),
            Err(e) => vec![format!("bad annotation: {e}")],
        };
        if !problems.is_empty() {
            failures.push((f.clone(), problems));
        }
    }
    report(failures, files.len(), kind);
}

#[test]
fn bad_inputs_are_rejected_with_a_clear_message() {
    run_cases("bad", check_bad);
}

#[test]
fn good_inputs_are_accepted() {
    run_cases("good", check_good);
}

#[test]
fn shipped_scenarios_pass_check() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "ron"))
        .collect();
    files.sort();
    assert!(!files.is_empty(), "no scenarios in {}", dir.display());
    let mut failures = Vec::new();
    for f in &files {
        let case = Case { path: f.clone(), command: "check".into(), ..Default::default() };
        let problems = check_good(&case);
        if !problems.is_empty() {
            failures.push((f.clone(), problems));
        }
    }
    report(failures, files.len(), "scenarios/");
}

#[test]
fn missing_scenario_file_is_reported() {
    let tmp = scratch("missing-scenario");
    let missing = tmp.join("no_such_scenario.ron");
    for cmd in ["check", "run"] {
        let out = run_bin(&[cmd.to_string(), missing.display().to_string()], &tmp).unwrap();
        assert!(out.code.is_some_and(|c| c != 0), "{cmd}: exit code {:?}", out.code);
        let want = format!("error: {}: cannot read the scenario file: No such file or directory", missing.display());
        assert!(out.stderr.contains(&want), "{cmd}: stderr {:?} lacks {want:?}", out.stderr);
        assert!(!out.stderr.contains("panicked"), "{cmd}: {}", out.stderr);
    }
    assert!(tree(&tmp).is_empty(), "wrote {:?}", tree(&tmp));
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn zero_threads_is_rejected_before_anything_is_written() {
    let tmp = scratch("zero-threads");
    let good = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/inputs/good/minimal.ron");
    let args: Vec<String> =
        ["run", &good.display().to_string(), "--threads", "0", "--out", &tmp.join("out").display().to_string()]
            .iter()
            .map(|s| s.to_string())
            .collect();
    let out = run_bin(&args, &tmp).unwrap();
    assert!(out.code.is_some_and(|c| c != 0), "exit code {:?}", out.code);
    assert!(out.stderr.contains("error: --threads must be at least 1"), "{}", out.stderr);
    assert!(tree(&tmp).is_empty(), "wrote {:?}", tree(&tmp));
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn pattern_matching_of_expectations() {
    assert!(line_matches("a: bound 1.591e-5 s of", "bound {num} s"));
    assert!(line_matches("x -3 y", "x {num} y"));
    assert!(!line_matches("bound abc s", "bound {num} s"));
    assert!(line_matches("file.ron:3:4: oh no", "file.ron:{num}:{num}: {*}no"));
    assert!(!line_matches("file.ron:3:4: oh", "ron:3:5"));
}

#[test]
fn closed_stdout_is_not_a_panic() {
    // `thermobed check x.ron | head -1`: the reader goes away before the output is written.
    let tmp = scratch("closed-stdout");
    let good = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/inputs/good/minimal.ron");
    let mut child = Command::new(BIN)
        .args(["check", &good.display().to_string()])
        .current_dir(&tmp)
        .env("RUST_BACKTRACE", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    let _ = std::fs::remove_dir_all(&tmp);
}

/// The error of a scenario is typed: file, position, field path and kind, for programs that place
/// it themselves (an editor, the sweep); its text is the one the binary prints.
#[test]
fn scenario_errors_are_typed() {
    use thermobed::scenario::{from_text, ErrorKind};
    let good = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/quickstart.ron")).unwrap();
    assert!(from_text(&good, "q.ron").is_ok());
    let bad = good.replacen("friction: ", "friction: -", 1);
    let e = from_text(&bad, "q.ron").unwrap_err();
    assert_eq!(e.kind, ErrorKind::Invalid);
    assert_eq!(e.field.as_deref(), Some("contact.friction"));
    let p = e.position.expect("a position");
    let line = bad.lines().nth(p.line - 1).unwrap();
    assert!(line.contains("friction"), "line {}: {line}", p.line);
    assert_eq!(e.to_string(), format!("q.ron:{}:{}: contact.friction: {}", p.line, p.col, e.message));
    let syntax = from_text(&good.replacen("friction:", "fricton:", 1), "q.ron").unwrap_err();
    assert_eq!(syntax.kind, ErrorKind::Syntax);
    assert!(syntax.position.is_some() && syntax.to_string().contains("fricton"), "{syntax}");
    let missing = thermobed::scenario::load(std::path::Path::new("no/such/file.ron")).unwrap_err();
    assert_eq!((missing.kind, missing.position), (ErrorKind::Read, None));
}

/// A rerun into a folder that holds an earlier run's files removes those first: a rerun without the
/// recording leaves no old `bed.rrd`, and a rerun that fails leaves no old `results.json`.
#[test]
fn a_rerun_never_mixes_two_runs() {
    let dir = scratch("rerun");
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("scenarios/quickstart.ron"))
        .unwrap()
        .replace("count: 600", "count: 120")
        .replace("size: (0.012, 0.012, 0.06)", "size: (0.006, 0.006, 0.06)")
        .replace("max: (0.012, 0.012, 0.06)", "max: (0.006, 0.006, 0.06)");
    let good = dir.join("rerun.ron");
    std::fs::write(&good, &text).unwrap();
    let out = dir.join("out");
    let run = |scenario: &std::path::Path, extra: &[&str]| {
        Command::new(BIN).arg("run").arg(scenario).arg("--out").arg(&out).args(extra).output().unwrap()
    };
    let o = run(&good, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["results.json", "bed.rrd", "profile.csv", "packing.txt"] {
        assert!(out.join(f).is_file(), "{f} after the first run");
    }
    let o = run(&good, &["--no-record"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("note: removed the earlier run's results.json, bed.rrd"), "{stderr}");
    assert!(!out.join("bed.rrd").exists(), "the earlier recording must not stay beside the new results");
    assert!(out.join("results.json").is_file());
    // A rerun that fails after the pour (layers of 10 diameters in a bed about 9 high).
    let bad = dir.join("rerun_bad.ron");
    std::fs::write(
        &bad,
        text.replace("Thermal(hot: 310.0, cold: 300.0)", "Thermal(hot: 310.0, cold: 300.0, layers: 10.0)"),
    )
    .unwrap();
    let o = run(&bad, &[]);
    assert!(!o.status.success());
    assert!(!out.join("results.json").exists(), "a failed rerun must not leave the earlier results.json");
    assert!(!out.join("bed.rrd").exists() && !out.join("bed.rrd.partial").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn check_estimates_long_phases_and_their_recording() {
    // A Coupled phase of 10^12 steps, recorded every 10^9 steps: `check` accepts it and gives the
    // steps, an order of the time and the recording's size, each with its basis.
    let tmp = scratch("estimates");
    let file = tmp.join("long.ron");
    std::fs::write(
        &file,
        r#"Scenario(
    name: "long",
    domain: (size: (0.03, 0.03, 0.06)),
    materials: [(name: "glass", density: 2500.0, youngs_modulus: 5e7, poisson_ratio: 0.3)],
    contact: (damping: Restitution(0.3), friction: 0.5),
    heat: Some((gas: "air")),
    particles: [(material: "glass", shape: Sphere(radius: 0.001), count: 1000)],
    phases: [Pack(settle: (max_steps: 50000)), Coupled(steps: 1000000000000)],
    output: (record_every: 1000000000),
)"#,
    )
    .unwrap();
    let out = run_bin(&["check".to_string(), file.display().to_string()], &tmp).unwrap();
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    for want in [
        "estimate: memory about 12.5 MB (1000 particles from the counts of `particles` × about 2500 B per particle for spheres with heat links, plus 10.0 MB): from measured beds (docs/scenarios.md, Estimates)",
        "estimate: phases[0] Pack: at most 50000 steps × 1000 particles: of order 10^1 s (seconds) at about 5.0e6 particle-steps/s (sphere mechanics, one thread)",
        "estimate: phases[1] Coupled: 1000000000000 steps × 1000 particles: of order 10^10 s (about 10^2 years) at about 2.9e5 particle-steps/s (mechanics with the heat links rebuilt every step, one thread)",
        "estimate: recording bed.rrd about 20.1 MB (1003 frames × 1000 particles × about 20 B; `run --no-record` writes none)",
    ] {
        assert!(out.stdout.lines().any(|l| l == want), "no line {want:?} in\n{}", out.stdout);
    }
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn check_and_run_agree_on_the_stability_bound_at_its_edge() {
    // Two materials, size distributions, a spheroid set and an initial velocity: `check` takes the
    // bound from probe particles, `run` from the poured bed; a step just below it passes both, one
    // just above is refused by both with the same message.
    let tmp = scratch("step-edge");
    let scenario = |dt: &str| {
        format!(
            r#"Scenario(
    name: "edge",
    seed: 3,
    time_step: Fixed({dt}),
    domain: (size: (0.02, 0.02, 0.04)),
    materials: [
        (name: "glass", density: 2500.0, youngs_modulus: 5e7, poisson_ratio: 0.3),
        (name: "steel", density: 7800.0, youngs_modulus: 2e8, poisson_ratio: 0.3),
    ],
    contact: (damping: Restitution(0.3), friction: 0.5),
    particles: [
        (material: "glass", shape: Sphere(radius: 0.001), count: 200, size: LogNormal(sigma: 0.3)),
        (material: "steel", shape: Spheroid(diameter: 0.0015, aspect_ratio: 2.0), count: 50, size: Normal(std: 0.2)),
    ],
    phases: [Pack(velocity: (0.0, 0.0, -0.5), settle: (min_steps: 10, max_steps: 20, check_every: 10))],
)"#
        )
    };
    let file = tmp.join("edge.ron");
    let arg = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let f = file.display().to_string();
    std::fs::write(&file, scenario("1e-3")).unwrap();
    let out = run_bin(&arg(&["check", &f]), &tmp).unwrap();
    let bound: f64 = out
        .stderr
        .split("above the stability bound ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("no bound in {:?}", out.stderr));
    let run_out = tmp.join("out").display().to_string();
    for (factor, ok) in [(1.0 - 1e-3, true), (1.0 + 1e-3, false)] {
        let dt = format!("{:e}", bound * factor);
        std::fs::write(&file, scenario(&dt)).unwrap();
        let c = run_bin(&arg(&["check", &f]), &tmp).unwrap();
        let r = run_bin(&arg(&["run", &f, "--out", &run_out, "--threads", "1", "--no-record"]), &tmp).unwrap();
        assert_eq!(c.code == Some(0), ok, "check, dt {dt}: {}", c.stderr);
        assert_eq!(r.code == Some(0), ok, "run, dt {dt}: {}", r.stderr);
        if !ok {
            let line = |s: &str| s.lines().find(|l| l.starts_with("error: ")).unwrap_or("").to_string();
            assert_eq!(line(&c.stderr), line(&r.stderr));
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
}

//! Sweeps on a Slurm cluster: `thermobed submit` writes a sweep's case folders as a local sweep
//! does, then one job script per step into `<out>/slurm/` and submits them:
//!
//! - `bed.sbatch` (only when the bed is shared and not built yet): builds `<out>/bed/`;
//! - `cases.sbatch`: an array job, one task per case not complete yet (task id = case index),
//!   after the bed job (`afterok`);
//! - `gather.sbatch`: `thermobed gather <out>` after the array (`afterok`): `sweep.csv`, plots.
//!
//! `submit.sh` holds the `sbatch` commands that chain them (what `submit` runs, and what a user
//! runs after `--dry-run`). Logs go to `<out>/slurm/logs/`.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{anyhow, Context, Result};

use crate::models::ModelRegistry;
use crate::scenario::LoadedScenario;
use crate::sweep;

/// Where and how to submit a sweep.
#[derive(Clone, Debug)]
pub struct SubmitOptions {
    /// The sweep's folder (created if missing).
    pub out_dir: PathBuf,
    /// `--partition` of every job [default: the cluster's default partition].
    pub partition: Option<String>,
    /// `--time` of every job, in Slurm's format [default: the partition's limit].
    pub time: Option<String>,
    /// CPUs of each case's task (and the bed's job); the case runs on that many threads.
    pub cpus_per_case: usize,
    /// Write the scripts, submit nothing.
    pub dry_run: bool,
}

/// What `submit` wrote and submitted.
#[derive(Clone, Debug)]
pub struct Submitted {
    /// The sweep's folder, absolute.
    pub out_dir: PathBuf,
    pub cases: usize,
    /// Cases skipped because they are complete already.
    pub skipped: Vec<usize>,
    /// Cases in the array.
    pub array: Vec<usize>,
    /// Whether a bed job is part of the submission.
    pub bed_job: bool,
    /// The scripts written (`submit.sh` last).
    pub scripts: Vec<PathBuf>,
    /// (step, job id) of the jobs submitted: `bed`, `cases`, `gather` (empty with `--dry-run`).
    pub jobs: Vec<(String, String)>,
}

/// Check a `--time` value against Slurm's formats: `M`, `M:S`, `H:M:S`, `D-H`, `D-H:M`,
/// `D-H:M:S`, or `UNLIMITED`/`INFINITE`.
pub fn check_time(t: &str) -> Result<()> {
    let bad = || {
        anyhow!(
            "--time {t:?}: not a Slurm time limit; give MINUTES, MINUTES:SECONDS, HOURS:MINUTES:SECONDS, DAYS-HOURS, \
             DAYS-HOURS:MINUTES or DAYS-HOURS:MINUTES:SECONDS (e.g. 30, 2:00:00, 1-12:00:00), or UNLIMITED"
        )
    };
    if t.eq_ignore_ascii_case("unlimited") || t.eq_ignore_ascii_case("infinite") {
        return Ok(());
    }
    let num = |s: &str| !s.is_empty() && s.len() <= 9 && s.bytes().all(|b| b.is_ascii_digit());
    let (days, rest) = match t.split_once('-') {
        Some((d, r)) => (Some(d), r),
        None => (None, t),
    };
    let parts: Vec<&str> = rest.split(':').collect();
    if !(days.is_none_or(num) && parts.iter().all(|p| num(p)) && parts.len() <= 3) {
        return Err(bad());
    }
    if days.into_iter().chain(parts.iter().copied()).all(|p| p.bytes().all(|b| b == b'0')) {
        return Err(anyhow!("--time {t:?}: a time limit of zero; give at least a minute, e.g. --time 30"));
    }
    Ok(())
}

/// A partition name goes into the scripts: letters, digits, `_`, `-`, `.`, and `,` between names.
pub fn check_partition(p: &str) -> Result<()> {
    let ok = !p.is_empty()
        && p.split(',').all(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_alphanumeric() || b"_-.".contains(&b)));
    anyhow::ensure!(
        ok,
        "--partition {p:?}: not a partition name (letters, digits, `_`, `-`, `.`; several joined by `,`)"
    );
    Ok(())
}

fn check_options(o: &SubmitOptions) -> Result<()> {
    anyhow::ensure!(o.cpus_per_case >= 1, "--cpus-per-case must be at least 1");
    if let Some(t) = &o.time {
        check_time(t)?;
    }
    if let Some(p) = &o.partition {
        check_partition(p)?;
    }
    Ok(())
}

/// `program` found on PATH.
fn on_path(program: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).map(|d| d.join(program)).find(|p| {
        use std::os::unix::fs::PermissionsExt as _;
        p.metadata().is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
    })
}

/// A word for a POSIX shell, single-quoted when it needs to be.
pub fn sh_quote(s: &str) -> String {
    if !s.is_empty() && s.bytes().all(|b| b.is_ascii_alphanumeric() || b"/._-+=:,@%".contains(&b)) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

fn path_word(p: &Path) -> String {
    sh_quote(&p.display().to_string())
}

/// `0-3`, `1,3-5`: the indices as Slurm's `--array` takes them (sorted, no repeats).
pub fn array_spec(indices: &[usize]) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < indices.len() {
        let mut j = i;
        while j + 1 < indices.len() && indices[j + 1] == indices[j] + 1 {
            j += 1;
        }
        out.push(if i == j { indices[i].to_string() } else { format!("{}-{}", indices[i], indices[j]) });
        i = j + 1;
    }
    out.join(",")
}

/// A job name from the scenario's name (Slurm shows it in `squeue`).
fn job_name(scenario: &str, step: &str) -> String {
    let s: String =
        scenario.chars().map(|c| if c.is_ascii_alphanumeric() || "_-.".contains(c) { c } else { '_' }).collect();
    format!("{}-{step}", if s.is_empty() { "thermobed" } else { &s })
}

/// One job script.
#[allow(clippy::too_many_arguments)]
fn script(
    o: &SubmitOptions,
    name: &str,
    log: &Path,
    cpus: usize,
    extra: &[String],
    what: &str,
    out: &Path,
    command: &str,
) -> String {
    let mut s = String::from("#!/bin/bash\n");
    s += &format!("#SBATCH --job-name={name}\n");
    s += &format!("#SBATCH --output={}\n", log.display());
    s += "#SBATCH --ntasks=1\n";
    s += &format!("#SBATCH --cpus-per-task={cpus}\n");
    if let Some(p) = &o.partition {
        s += &format!("#SBATCH --partition={p}\n");
    }
    if let Some(t) = &o.time {
        s += &format!("#SBATCH --time={t}\n");
    }
    for e in extra {
        s += &format!("#SBATCH {e}\n");
    }
    s += &format!("# {what}\nset -eu\ncd {}\nexec {command}\n", path_word(out));
    s
}

/// Write the case folders and the job scripts for the sweep of `ls`, and submit them unless
/// `dry_run`. Cases whose `results.json` says `"complete": true` are skipped.
pub fn submit(ls: &LoadedScenario, o: &SubmitOptions, registry: &ModelRegistry) -> Result<Submitted> {
    check_options(o)?;
    let sbatch = if o.dry_run {
        None
    } else {
        Some(on_path("sbatch").ok_or_else(|| {
            anyhow!(
                "`sbatch` is not on PATH: `thermobed submit` needs Slurm's client commands (Debian and Ubuntu: \
                 `apt-get install slurm-client`, or `slurm-wlm` for a whole single-node cluster; on a cluster, \
                 `module load slurm` or run it on a login node); --dry-run writes the scripts without submitting"
            )
        })?)
    };
    let exe = std::env::current_exe().context("cannot find the thermobed program's own path")?;
    let exe = std::fs::canonicalize(&exe).unwrap_or(exe);
    if ls.scenario.sweep.is_none() {
        return Err(ls
            .error_at("sweep", "the scenario has no sweep; `thermobed submit` runs a sweep's cases as a Slurm array (give `sweep: Some((parameters: [...]))`, or run it with `thermobed run`)")
            .into());
    }
    let scenario_file = std::path::absolute(&ls.path).unwrap_or_else(|_| ls.path.clone());
    let plan = sweep::plan(ls)?;
    sweep::check_cases(ls, &plan, registry)?;
    let out = sweep::write_cases(ls, &plan, &o.out_dir)?;
    let n = plan.cases.len();
    let (mut skipped, mut array) = (Vec::new(), Vec::new());
    for c in &plan.cases {
        if sweep::run_state(&out.join(c.folder_name())).is_ok() {
            skipped.push(c.index);
        } else {
            array.push(c.index);
        }
    }
    let bed_job = plan.bed.is_some() && !array.is_empty() && !sweep::bed_is_complete(&out);
    let dir = out.join("slurm");
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let exe_w = path_word(&exe);
    let out_w = path_word(&out);
    let cpus = o.cpus_per_case;
    let name = &ls.scenario.name;
    let mut scripts = Vec::new();
    // (step, script, dependency on an earlier step)
    let mut steps: Vec<(&str, PathBuf, Option<&str>)> = Vec::new();
    let bed_script = dir.join("bed.sbatch");
    if bed_job {
        let s = script(
            o,
            &job_name(name, "bed"),
            &logs.join("bed.%j.out"),
            cpus,
            &[],
            &format!("The bed shared by the cases of the sweep of {}.", scenario_file.display()),
            &out,
            &format!("{exe_w} sweep-bed {out_w} --threads {cpus}"),
        );
        crate::files::write_atomic(&bed_script, s)?;
        scripts.push(bed_script.clone());
        steps.push(("bed", bed_script, None));
    } else if bed_script.is_file() {
        std::fs::remove_file(&bed_script).with_context(|| format!("cannot remove {}", bed_script.display()))?;
    }
    let cases_script = dir.join("cases.sbatch");
    if !array.is_empty() {
        let s = script(
            o,
            &job_name(name, "cases"),
            &logs.join("case_%3a.%A.out"),
            cpus,
            &[format!("--array={}", array_spec(&array)), "--kill-on-invalid-dep=yes".into()],
            &format!(
                "One task per case of the sweep of {} (task id = case index; case folders {}/case_NNN).",
                scenario_file.display(),
                out.display()
            ),
            &out,
            &format!("{exe_w} sweep-case {out_w} \"$SLURM_ARRAY_TASK_ID\" --threads {cpus}"),
        );
        crate::files::write_atomic(&cases_script, s)?;
        scripts.push(cases_script.clone());
        steps.push(("cases", cases_script, bed_job.then_some("bed")));
    } else if cases_script.is_file() {
        std::fs::remove_file(&cases_script).with_context(|| format!("cannot remove {}", cases_script.display()))?;
    }
    let gather_script = dir.join("gather.sbatch");
    let s = script(
        o,
        &job_name(name, "gather"),
        &logs.join("gather.%j.out"),
        1,
        &["--kill-on-invalid-dep=yes".into()],
        "sweep.csv and the plots from the case folders.",
        &out,
        &format!("{exe_w} gather {out_w}"),
    );
    crate::files::write_atomic(&gather_script, s)?;
    scripts.push(gather_script.clone());
    steps.push(("gather", gather_script, (!array.is_empty()).then_some("cases")));
    // submit.sh: the same sbatch commands.
    let mut sh = format!(
        "#!/bin/bash\n# Submits the sweep of {} ({} of {n} cases; the others are complete). Written by \
         `thermobed submit`, which runs these same commands unless given --dry-run.\nset -euo pipefail\ncd {}\n",
        scenario_file.display(),
        array.len(),
        path_word(&dir)
    );
    for (step, file, dep) in &steps {
        let dep = dep.map(|d| format!("--dependency=afterok:${d} ")).unwrap_or_default();
        sh += &format!(
            "{step}=$(sbatch --parsable {dep}{} | cut -d';' -f1)\necho \"{step} job: ${step}\"\n",
            path_word(file)
        );
    }
    let submit_sh = dir.join("submit.sh");
    crate::files::write_atomic(&submit_sh, sh)?;
    scripts.push(submit_sh);
    let mut jobs: Vec<(String, String)> = Vec::new();
    if let Some(sbatch) = sbatch {
        for (step, file, dep) in &steps {
            let mut cmd = Command::new(&sbatch);
            cmd.arg("--parsable").current_dir(&dir);
            if let Some(d) = dep {
                let id = &jobs.iter().find(|j| j.0 == *d).expect("dependency submitted first").1;
                cmd.arg(format!("--dependency=afterok:{id}"));
            }
            cmd.arg(file);
            let submitted = || {
                if jobs.is_empty() {
                    String::new()
                } else {
                    format!(
                        "; already submitted: {} (cancel with `scancel {}`)",
                        jobs.iter().map(|j| format!("{} job {}", j.0, j.1)).collect::<Vec<_>>().join(", "),
                        jobs.iter().map(|j| j.1.as_str()).collect::<Vec<_>>().join(" ")
                    )
                }
            };
            let r = cmd.output().with_context(|| format!("cannot run {}{}", sbatch.display(), submitted()))?;
            let stdout = String::from_utf8_lossy(&r.stdout).trim().to_string();
            let id = stdout.split(';').next().unwrap_or("").trim().to_string();
            if !r.status.success() || id.is_empty() || !id.bytes().all(|b| b.is_ascii_digit()) {
                return Err(anyhow!(
                    "sbatch {} failed ({}): {}{}",
                    file.display(),
                    r.status,
                    String::from_utf8_lossy(&r.stderr).trim(),
                    submitted()
                ));
            }
            jobs.push((step.to_string(), id));
        }
    }
    Ok(Submitted { out_dir: out, cases: n, skipped, array, bed_job, scripts, jobs })
}

/// The `submit` command: submit and print what was written and how to follow the jobs.
pub fn submit_cli(ls: &LoadedScenario, o: &SubmitOptions, registry: &ModelRegistry) -> Result<()> {
    let s = submit(ls, o, registry)?;
    let mut w = std::io::stdout();
    let dir = s.out_dir.join("slurm");
    let logs = dir.join("logs");
    let _ = writeln!(
        w,
        "{}: {} cases in {}{}",
        ls.scenario.name,
        s.cases,
        s.out_dir.display(),
        if s.skipped.is_empty() {
            String::new()
        } else {
            format!("; {} complete already, skipped: {}", s.skipped.len(), array_spec(&s.skipped))
        }
    );
    if s.array.is_empty() {
        let _ = writeln!(w, "every case is complete; nothing to run");
    } else {
        let _ = writeln!(
            w,
            "array of {} task{} (cases {}), {} CPU{} each{}",
            s.array.len(),
            if s.array.len() == 1 { "" } else { "s" },
            array_spec(&s.array),
            o.cpus_per_case,
            if o.cpus_per_case == 1 { "" } else { "s" },
            if s.bed_job { ", after the job that builds the shared bed" } else { "" }
        );
    }
    let _ = writeln!(
        w,
        "wrote {} in {}",
        s.scripts
            .iter()
            .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().to_string()))
            .collect::<Vec<_>>()
            .join(", "),
        dir.display()
    );
    if o.dry_run {
        let _ = writeln!(w, "dry run: nothing submitted; submit with `bash {}`", path_word(&dir.join("submit.sh")));
        return Ok(());
    }
    for (step, id) in &s.jobs {
        let _ = writeln!(w, "{step} job: {id}");
    }
    let ids: Vec<&str> = s.jobs.iter().map(|j| j.1.as_str()).collect();
    let _ = writeln!(w, "follow: squeue -j {}", ids.join(","));
    let _ = writeln!(w, "logs: {}/ (bed.JOBID.out, case_NNN.JOBID.out, gather.JOBID.out)", logs.display());
    let _ = writeln!(
        w,
        "when the gather job has run: {}; if it was cancelled (a case failed), `thermobed gather {}` lists the failed and missing cases",
        s.out_dir.join("sweep.csv").display(),
        path_word(&s.out_dir)
    );
    Ok(())
}

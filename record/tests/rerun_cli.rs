//! The real rerun CLI (PyPI `rerun-sdk`, same version as the crate) accepts our recordings:
//! `rerun rrd verify`. The CLI is found via `THERMOBED_RERUN` (path of the executable) or as
//! `rerun` on PATH (`.ci/rerun-cli.sh` installs it). Without it the test is skipped, unless
//! `THERMOBED_REQUIRE_RERUN=1`, when it fails.

mod common;

use std::path::PathBuf;
use std::process::Command;

const VERSION: &str = "0.36.3";

/// Path of a rerun CLI of the right version, or why there is none.
fn find_cli() -> Result<PathBuf, String> {
    let candidate = match std::env::var_os("THERMOBED_RERUN") {
        Some(p) if !p.is_empty() => PathBuf::from(p),
        _ => {
            let path = std::env::var_os("PATH").unwrap_or_default();
            std::env::split_paths(&path)
                .map(|d| d.join("rerun"))
                .find(|p| p.is_file())
                .ok_or("no THERMOBED_RERUN and no `rerun` on PATH")?
        }
    };
    let out =
        Command::new(&candidate).arg("--version").output().map_err(|e| format!("{}: {e}", candidate.display()))?;
    let v = String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    // PyPI also has an unrelated `rerun` (a file watcher): insist on rerun's own CLI.
    if !out.status.success() || !v.contains(&format!("rerun-cli {VERSION}")) {
        return Err(format!("{} is not rerun-cli {VERSION}: {}", candidate.display(), v.trim()));
    }
    Ok(candidate)
}

fn cli_or_skip() -> Option<PathBuf> {
    match find_cli() {
        Ok(p) => Some(p),
        Err(why) => {
            if std::env::var("THERMOBED_REQUIRE_RERUN").as_deref() == Ok("1") {
                panic!("THERMOBED_REQUIRE_RERUN=1 but the rerun CLI is missing: {why} (run .ci/rerun-cli.sh)");
            }
            eprintln!("skipped: {why}");
            None
        }
    }
}

#[test]
fn rerun_rrd_verify_accepts_the_recording() {
    let Some(cli) = cli_or_skip() else { return };
    let path = common::write_reference("cli.rrd");
    let out = Command::new(&cli).args(["rrd", "verify"]).arg(&path).output().unwrap();
    let log = String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "rerun rrd verify failed ({}):\n{log}", out.status);

    // The CLI's own dump names our entities.
    let out = Command::new(&cli).args(["rrd", "print"]).arg(&path).output().unwrap();
    let dump = String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "rerun rrd print failed:\n{dump}");
    for e in ["/bed/particles", "/domain/box", "/layers/hot", "/stats/heat_flux", "/log"] {
        assert!(dump.contains(e), "{e} missing from `rerun rrd print`:\n{dump}");
    }
}

#[test]
fn rerun_rrd_verify_rejects_a_truncated_file() {
    let Some(cli) = cli_or_skip() else { return };
    let path = common::write_reference("cli-truncated.rrd");
    let bytes = std::fs::read(&path).unwrap();
    let cut = common::scratch("cli-cut.rrd");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out = Command::new(&cli).args(["rrd", "verify"]).arg(&cut).output().unwrap();
    assert!(!out.status.success(), "rerun rrd verify accepted a truncated file");
}

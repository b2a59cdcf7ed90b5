//! Contact-conduction ETC of the same geometry as the peers: the sphere packing settled by LIGGGHTS
//! (peers/liggghts/run.sh, `packing.dump`) imported into thermobed, contact conduction only
//! (Batchelor–O'Brien, no stiffness correction, k_s = 1.0, E = 5e7, ν = 0.3, layers of 2 diameters
//! as in peers/lammps/etc.sh), against LAMMPS's `pair granular ... heat radius` on the same file:
//! they must agree within 0.5 %.
//!
//! The peers' outputs are looked up in `THERMOBED_PEER_CACHE` (default
//! `${XDG_CACHE_HOME:-$HOME/.cache}/thermobed-peers`): `liggghts/packing.dump` and `lammps_etc.txt`
//! (the last line of `etc.sh PACKING 0.04 0.04 1.0 2`); `tests/heat/peer_setup.sh` produces them.
//! Missing peers skip the test, unless `THERMOBED_REQUIRE_PEERS=1`, which makes it fail.

use std::path::PathBuf;

use thermobed::run::{run_scenario, RunOptions};
use thermobed::scenario;

fn cache_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("THERMOBED_PEER_CACHE") {
        return PathBuf::from(d);
    }
    let base = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(std::env::temp_dir);
    base.join("thermobed-peers")
}

/// The value of `key=` in a line like `lammps etc_w_per_m_k=X q_hot_w=Q steps=S seconds=T`.
fn field(line: &str, key: &str) -> Option<f64> {
    line.split_whitespace()
        .find_map(|t| t.strip_prefix(key).and_then(|v| v.strip_prefix('=')).and_then(|v| v.parse().ok()))
}

#[test]
fn contact_etc_matches_lammps_on_the_liggghts_packing() {
    let dir = cache_dir();
    let packing = dir.join("liggghts/packing.dump");
    let lammps = dir.join("lammps_etc.txt");
    let required = std::env::var("THERMOBED_REQUIRE_PEERS").is_ok_and(|v| v == "1");
    if !packing.is_file() || !lammps.is_file() {
        let msg = format!(
            "peers missing: {} and {} (run tests/heat/peer_setup.sh; set THERMOBED_PEER_CACHE to look elsewhere)",
            packing.display(),
            lammps.display()
        );
        if required {
            panic!("THERMOBED_REQUIRE_PEERS=1: {msg}");
        }
        eprintln!("skipped: {msg}");
        return;
    }
    let line = std::fs::read_to_string(&lammps).unwrap();
    let line = line.lines().rev().find(|l| l.starts_with("lammps ")).expect("no `lammps ...` line").to_string();
    let k_lammps = field(&line, "etc_w_per_m_k").expect("no etc_w_per_m_k");
    let lammps_s = field(&line, "seconds").unwrap_or(f64::NAN);
    let lammps_steps = field(&line, "steps").unwrap_or(f64::NAN);

    let work = std::env::temp_dir().join(format!("thermobed-heat-peer-{}", std::process::id()));
    std::fs::create_dir_all(&work).unwrap();
    // The bed of peers/liggghts/bench.in: 0.04 × 0.04 m periodic; the Import needs only the box.
    let text = format!(
        "Scenario(
    name: \"heat-peer\",
    domain: (size: (0.04, 0.04, 0.06), periodic: (true, true), lid: false),
    materials: [(name: \"glass\", density: 2500.0, youngs_modulus: 5e7, poisson_ratio: 0.3, conductivity: Some(1.0),
                 heat_capacity: Some(840.0))],
    contact: (damping: Restitution(0.3), friction: 0.5, rolling_friction: 0.0),
    time_step: Fixed(1e-5),
    heat: Some((gas: \"air\", contact_conduction: Some((stiffness_correction: None)), gas_gap: None, radiation: None)),
    phases: [
        Import(file: {:?}, material: \"glass\"),
        Thermal(hot: 310.0, cold: 300.0, layers: 2.0),
    ],
)",
        packing.display().to_string()
    );
    let path = work.join("peer.ron");
    std::fs::write(&path, &text).unwrap();
    let ls = scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let t = std::time::Instant::now();
    let out = run_scenario(&ls, &RunOptions { out_dir: work.clone(), timings: false, bed_only: false }).unwrap();
    let secs = t.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&work);
    let th = &out.results["thermal"];
    let k_mid = th["etc_w_per_m_k"].as_f64().unwrap();
    let k_hot = th["etc_hot_layer_w_per_m_k"].as_f64().unwrap();
    let lay = &th["layers"];
    println!(
        "peer geometry: {} spheres, layers {} hot / {} cold, z [{:.6}, {:.6}] m, d {:.6} m, contact links {}",
        out.sim.particle_count(),
        lay["hot_particles"],
        lay["cold_particles"],
        lay["z_min"].as_f64().unwrap(),
        lay["z_max"].as_f64().unwrap(),
        lay["diameter"].as_f64().unwrap(),
        th["links"]["contact"]
    );
    println!(
        "thermobed ETC: mid-plane {k_mid:.8} W/mK, hot layer {k_hot:.8} W/mK (steady solve {:.3} s, whole run {secs:.2} s); \
         LAMMPS {k_lammps:.8} W/mK ({lammps_steps} explicit steps, {lammps_s} s); ratio hot-layer/LAMMPS {:.8}, mid/LAMMPS {:.8}",
        th["solve_time_s"].as_f64().unwrap(),
        k_hot / k_lammps,
        k_mid / k_lammps
    );
    assert!((k_hot / k_lammps - 1.0).abs() < 0.005, "hot-layer ETC {k_hot} vs LAMMPS {k_lammps}");
    assert!((k_mid / k_lammps - 1.0).abs() < 0.005, "mid-plane ETC {k_mid} vs LAMMPS {k_lammps}");
}

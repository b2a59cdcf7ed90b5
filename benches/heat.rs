//! Heat-transfer benchmark (a program, not a test): `cargo bench --bench heat`
//!
//! On the settled 5,000-sphere bed of `scenarios/bench_heat.ron` (poured and settled once, cached in
//! `out/bench_heat/packing.txt`; `THERMOBED_BENCH_HEAT_PACKING` points at another packing):
//! - time to an ETC within 1 % of the converged value (contact + Voronoi gas gap, air, 305/295 K)
//!   by the steady network solve (`Thermal(method: Steady)`) and by explicit integration from the
//!   cold start (0.9 of the stability bound; ETC checked every 100 steps), and their ratio;
//! - the cost per thermal step of each path system (contact, gas gap, radiation) timed separately
//!   with unfrozen links (as in a moving bed), and of the sum + temperature step;
//! - LAMMPS's time on the same bed (peers/lammps/etc.sh, contact only) if its venv exists.

use std::path::{Path, PathBuf};
use std::time::Instant;

use thermobed::packing::{export_packing, import_packing, packing_stats, read_packing};
use thermobed::run::{refresh_contacts, run_scenario, RunOptions};
use thermobed::scenario::{self, Phase, Scenario, ThermalMethod};
use thermobed::sim::Simulation;
use thermobed::systems::bevy_ecs::prelude::*;
use thermobed::systems::bevy_ecs::schedule::SingleThreadedExecutor;
use thermobed::systems::bodies::{snapshot_bodies, Bodies};
use thermobed::systems::broadphase::NeighborList;
use thermobed::systems::thermal::*;
use thermobed::thermal::{
    install_heat, layers, run_thermal, set_temperatures, thermal_schedule, thermal_step_bound_in,
};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The settled bed: from the cache, or poured now (Pack + Export of the scenario).
fn packing(ls: &scenario::LoadedScenario) -> PathBuf {
    if let Some(p) = std::env::var_os("THERMOBED_BENCH_HEAT_PACKING") {
        return PathBuf::from(p);
    }
    let out = root().join("out/bench_heat");
    let file = out.join("packing.txt");
    if file.is_file() {
        return file;
    }
    let mut ls = ls.clone();
    ls.scenario.phases.retain(|p| matches!(p, Phase::Pack { .. } | Phase::Export { .. }));
    std::fs::create_dir_all(&out).unwrap();
    let t = Instant::now();
    let r = run_scenario(&ls, &RunOptions { out_dir: out.clone(), timings: false, bed_only: false }).unwrap();
    println!(
        "settled the bed: {} particles, {} steps in {:.1} s, φ = {:.4}",
        r.sim.particle_count(),
        r.sim.steps,
        t.elapsed().as_secs_f64(),
        r.stats.packing_fraction
    );
    file
}

fn bed(s: &Scenario, file: &Path) -> Simulation {
    let rows = read_packing(file).unwrap();
    let mut sim = Simulation::new(s, false);
    import_packing(&mut sim.world, &rows, 0, s.materials[0].density, 300.0, file).unwrap();
    sim.set_time_step(s, 0.0).unwrap();
    sim
}

fn porosity(sim: &mut Simulation) -> f64 {
    refresh_contacts(&mut sim.world);
    1.0 - packing_stats(&mut sim.world).packing_fraction
}

fn with_paths(s: &Scenario, contact: bool, gas: bool, rad: bool) -> Scenario {
    let mut s = s.clone();
    let h = s.heat.as_mut().unwrap();
    if !contact {
        h.contact_conduction = None;
    }
    if !gas {
        h.gas_gap = None;
    }
    if !rad {
        h.radiation = None;
    }
    s
}

/// Mid-plane ETC of the current temperatures (the definition of the Thermal phase).
fn etc_now(b: &Bodies, zs: &[f64], links: &HeatLinks, z: f64, h: f64, area: f64, dt: f64) -> f64 {
    let t = &b.temperature;
    let mut q = 0.0;
    for s in &links.sets {
        for k in 0..s.len() {
            let (i, j) = (s.i[k] as usize, s.j[k] as usize);
            let (zi, zj) = (zs[i], zs[j]);
            let c = if zi < z && zj >= z {
                1.0
            } else if zj < z && zi >= z {
                -1.0
            } else {
                0.0
            };
            q += c * s.g[k] * (t[i] - t[j]);
        }
    }
    q * h / (area * dt)
}

fn time_system<M>(
    sim: &mut Simulation,
    sys: impl IntoScheduleConfigs<bevy_ecs::system::ScheduleSystem, M>,
    reps: usize,
) -> f64 {
    let mut s = Schedule::default();
    s.set_executor(SingleThreadedExecutor::new());
    s.add_systems(sys);
    s.run(&mut sim.world); // warm up
    let t = Instant::now();
    for _ in 0..reps {
        sim.world.resource_mut::<HeatLinks>().frozen = false;
        s.run(&mut sim.world);
    }
    t.elapsed().as_secs_f64() / reps as f64
}

use thermobed::systems::bevy_ecs;

fn main() {
    let path = root().join("scenarios/bench_heat.ron");
    let ls = scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let file = packing(&ls);
    let s_all = ls.scenario.clone();
    let (hot, cold) = (305.0, 295.0);
    // Constant k_f (air at 300 K) and no temperature jump (its distance grows with T) for the race:
    // both methods then solve the same linear network (with links that depend on T the steady solve
    // adds Picard passes that rebuild them, while the explicit run keeps the links of its start).
    let mut s = with_paths(&s_all, true, true, false);
    s.heat.as_mut().unwrap().gas_conductivity =
        Some(thermobed::systems::heat::library::GasConductivity::Constant(0.0263));
    s.heat.as_mut().unwrap().gas_pressure = 1e12;
    println!("bed: {} (threads {})", file.display(), rayon::current_num_threads());

    // Steady solve.
    let mut sim = bed(&s, &file);
    let eps = porosity(&mut sim);
    let t = Instant::now();
    let r = run_thermal(&mut sim, &s, hot, cold, 2.0, &ThermalMethod::Steady, eps, None).unwrap();
    let steady_s = t.elapsed().as_secs_f64();
    let k_conv = r.etc_w_per_m_k;
    println!(
        "steady (contact + Voronoi gas gap): {} particles, ETC {k_conv:.6} W/mK, {steady_s:.3} s total (links {:.3} s, solve {:.3} s, {} PCG iterations), links {:?}",
        sim.particle_count(),
        r.link_time_s,
        r.solve_time_s,
        r.iterations,
        r.links
    );

    // Explicit integration from the cold start.
    let mut sim = bed(&s, &file);
    let eps = porosity(&mut sim);
    let t_all = Instant::now();
    let models = install_heat(&mut sim, &s, eps).unwrap();
    refresh_contacts(&mut sim.world);
    let gap = 2.0 * sim.world.resource::<Bodies>().shape.iter().map(|s| s.equivalent_radius()).fold(0.0, f64::max);
    {
        let mut l = sim.world.resource_mut::<NeighborList>();
        l.near_gap = l.near_gap.max(gap);
    }
    refresh_contacts(&mut sim.world);
    let b = thermobed::systems::bodies::with_poses(&sim.world);
    let zs: Vec<f64> = b.poses.iter().map(|p| p.position.z).collect();
    let lay = layers(&b, 2.0);
    let fixed = lay.fixed_temperatures(&b, hot, cold);
    set_temperatures(&mut sim.world, &fixed.iter().map(|f| f.unwrap_or(cold)).collect::<Vec<_>>());
    sim.world.resource_mut::<FixedTemperatures>().value = fixed;
    let mut sch = thermal_schedule(&models);
    sim.world.resource_mut::<ThermalClock>().dt = 0.0;
    sch.run(&mut sim.world);
    sim.world.resource_mut::<HeatLinks>().frozen = true;
    let bound = thermal_step_bound_in(&sim.world);
    sim.world.resource_mut::<ThermalClock>().dt = 0.9 * bound;
    let size = sim.world.resource::<thermobed::systems::walls::Domain>().size;
    let area = size.x * size.y;
    let h = lay.z_max - lay.z_min - 4.0 * lay.diameter;
    let zm = 0.5 * (lay.z_hot + lay.z_cold);
    let mut steps = 0u64;
    let mut stepping = 0.0;
    let mut k_now = 0.0;
    let max_steps = 400_000u64;
    // Time (total, since the links were started) and steps to within 1 %, 1e-3 and 1e-6.
    let targets = [1e-2, 1e-3, 1e-6];
    let mut reached: Vec<Option<(u64, f64)>> = vec![None; targets.len()];
    while steps < max_steps {
        let t = Instant::now();
        for _ in 0..100 {
            sch.run(&mut sim.world);
        }
        stepping += t.elapsed().as_secs_f64();
        steps += 100;
        // The snapshot holds the temperatures of the last step's start; one zero step refreshes it.
        let b = sim.world.resource::<Bodies>();
        k_now = etc_now(b, &zs, sim.world.resource::<HeatLinks>(), zm, h, area, hot - cold);
        for (k, tol) in targets.iter().enumerate() {
            if reached[k].is_none() && (k_now - k_conv).abs() <= tol * k_conv {
                reached[k] = Some((steps, t_all.elapsed().as_secs_f64()));
            }
        }
        if reached.iter().all(|r| r.is_some()) {
            break;
        }
    }
    let explicit_s = reached[0].map(|r| r.1).unwrap_or(f64::NAN);
    for (k, tol) in targets.iter().enumerate() {
        match reached[k] {
            Some((n, t)) => {
                println!("explicit: within {tol:e} after {n} steps, {t:.3} s (steady: {:.1}× faster)", t / steady_s)
            }
            None => println!("explicit: not within {tol:e} after {max_steps} steps"),
        }
    }
    println!(
        "explicit: stopped after {steps} steps (dt {:.4e} s = 0.9 × bound, simulated {:.1} s): ETC {k_now:.6}; \
         {stepping:.3} s stepping ({:.1} µs/step, {:.2e} particle-steps/s)",
        0.9 * bound,
        steps as f64 * 0.9 * bound,
        1e6 * stepping / steps as f64,
        steps as f64 * b.len() as f64 / stepping
    );
    println!(
        "time to ETC within 1 %: steady {steady_s:.3} s, explicit {explicit_s:.3} s, ratio explicit/steady {:.1}",
        explicit_s / steady_s
    );

    // Cost per thermal step of each path (links rebuilt every step, as in a moving bed).
    let mut sim = bed(&s_all, &file);
    let eps = porosity(&mut sim);
    let _ = run_thermal(&mut sim, &s_all, hot, cold, 2.0, &ThermalMethod::Steady, eps, None).unwrap();
    let mut snap = Schedule::default();
    snap.add_systems(snapshot_bodies);
    snap.run(&mut sim.world);
    let links = sim.world.resource::<HeatLinks>().clone();
    let n_links = |name: &str| links.set(name).map(|s| s.len()).unwrap_or(0);
    let reps = 20;
    let c = time_system(&mut sim, contact_conduction, reps);
    let g = time_system(&mut sim, gas_gap_conduction, reps);
    let rr = time_system(&mut sim, radiation_exchange, reps);
    sim.world.resource_mut::<HeatLinks>().frozen = true;
    sim.world.resource_mut::<ThermalClock>().dt = 0.0;
    let sum = time_system(&mut sim, (heat_rates, integrate_temperature).chain(), reps);
    sim.world.resource_mut::<HeatLinks>().frozen = true;
    println!(
        "per thermal step ({} particles): contact {:.3} ms ({} links), gas gap {:.3} ms ({} links), radiation {:.3} ms ({} links), \
         sum + temperature step {:.3} ms",
        sim.particle_count(),
        1e3 * c,
        n_links(CONTACT),
        1e3 * g,
        n_links(GAS_GAP),
        1e3 * rr,
        links.radiation.as_ref().map(|s| s.len()).unwrap_or(0),
        1e3 * sum
    );

    // LAMMPS on the same bed (contact only; etc.sh runs 40,000 explicit steps).
    let venv = std::env::var_os("LAMMPS_VENV").map(PathBuf::from).unwrap_or_else(|| {
        let base = std::env::var_os("XDG_CACHE_HOME")
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from(std::env::var_os("HOME").unwrap_or_default()).join(".cache"));
        base.join("thermobed-peers/lammps-venv")
    });
    let etc_sh = std::env::var_os("THERMOBED_PEERS_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/work/shared/peers"))
        .join("lammps/etc.sh");
    if std::env::var_os("THERMOBED_BENCH_NO_LAMMPS").is_some() {
        println!("LAMMPS: skipped (THERMOBED_BENCH_NO_LAMMPS)");
    } else if venv.join("bin/lmp").exists() && etc_sh.is_file() {
        // LAMMPS takes the contact radius of the overlap as simulated: the same kernel here.
        let mut s_c = with_paths(&s_all, true, false, false);
        s_c.heat.as_mut().unwrap().contact_conduction = Some(thermobed::systems::thermal::ContactConduction {
            stiffness_correction: thermobed::systems::heat::conduction::StiffnessCorrection::None,
        });
        let mut sim = bed(&s_c, &file);
        let eps = porosity(&mut sim);
        let t = Instant::now();
        let r = run_thermal(&mut sim, &s_c, 310.0, 300.0, 2.0, &ThermalMethod::Steady, eps, None).unwrap();
        let ours = t.elapsed().as_secs_f64();
        let tmp = std::env::temp_dir().join(format!("bench-heat-{}.txt", std::process::id()));
        export_packing(&mut sim.world, &tmp).unwrap();
        let out = std::process::Command::new("bash")
            .arg(&etc_sh)
            .arg(&tmp)
            .arg(format!("{}", size.x))
            .arg(format!("{}", size.y))
            .arg("1.0")
            .arg("2")
            .env("LAMMPS_VENV", &venv)
            .output()
            .unwrap();
        let _ = std::fs::remove_file(&tmp);
        let text = String::from_utf8_lossy(&out.stdout);
        let line = text.lines().last().unwrap_or("").to_string();
        let secs = line
            .split_whitespace()
            .find_map(|t| t.strip_prefix("seconds=").and_then(|v| v.parse::<f64>().ok()))
            .unwrap_or(f64::NAN);
        println!(
            "contact only: thermobed steady {:.6} W/mK (hot layer {:.6}) in {ours:.3} s; {line}; LAMMPS/thermobed time {:.0}",
            r.etc_w_per_m_k,
            r.etc_hot_layer_w_per_m_k,
            secs / ours
        );
    } else {
        println!("LAMMPS: no venv at {} (tests/heat/peer_setup.sh creates it)", venv.display());
    }
}

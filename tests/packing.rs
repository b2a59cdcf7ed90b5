//! Packing: thread-count determinism, a poured bed against the literature (PHYSICS.md §5), and hard
//! cases (stiff glass with the automatic step, a 5:1 size mixture, a drop from 50 diameters) checked
//! for health all along the run.

mod common;

use std::path::PathBuf;

use common::*;
use thermobed::packing::{insert_random, packing_stats};
use thermobed::run::{refresh_contacts, run_scenario, RunOptions};
use thermobed::scenario::{Region, Scenario};
use thermobed::sim::Simulation;
use thermobed::systems::contacts::WallContactList;
use thermobed::systems::material::MaterialTable;
use thermobed::systems::prelude::DVec3;

fn pack_phase(
    region: Option<([f64; 3], [f64; 3])>,
    velocity: [f64; 3],
    min_steps: u64,
    max_steps: u64,
    ke_ratio: f64,
) -> String {
    let region = match region {
        Some((a, b)) => {
            format!("Some((min: ({:?}, {:?}, {:?}), max: ({:?}, {:?}, {:?})))", a[0], a[1], a[2], b[0], b[1], b[2])
        }
        None => "None".into(),
    };
    format!(
        "[Pack(region: {region}, velocity: ({:?}, {:?}, {:?}), settle: (kinetic_energy_ratio: {ke_ratio:?}, min_steps: {min_steps}, \
         max_steps: {max_steps}, check_every: 100))]",
        velocity[0], velocity[1], velocity[2]
    )
}

/// 6. The same scenario gives bit-identical states with 1 and 2 threads.
#[test]
fn determinism_across_thread_counts() {
    // 1,500 spheres thrown down onto the floor: after 2,500 steps well over 1,024 pairs touch, so
    // the parallel loops over particles, pairs and neighbour slots (minimum chunk lengths of
    // 512-1,024 items) are split between the two threads.
    let n = 1500;
    let o = ScenarioOpts {
        name: "determinism".into(),
        seed: 11,
        size: [0.03, 0.03, 0.04],
        sets: vec![(1e-3, n)],
        phases: pack_phase(Some(([0.0; 3], [0.03, 0.03, 0.023])), [0.0, 0.0, -1.0], 2500, 2500, 1e-6),
        ..Default::default()
    };
    let ls = load(&o);
    let run = |threads: usize| {
        let ls = ls.clone();
        in_pool(threads, move || {
            assert_eq!(rayon::current_num_threads(), threads);
            let mut out =
                run_scenario(&ls, &RunOptions { out_dir: PathBuf::new(), timings: false, bed_only: false }).unwrap();
            let touching = out.sim.world.resource::<thermobed::systems::contacts::ContactList>().touching();
            (particles(&mut out.sim.world), out.sim.steps, touching)
        })
    };
    let (a, steps_a, touching) = run(1);
    let (b, steps_b, _) = run(2);
    assert_eq!(steps_a, 2500);
    assert_eq!(steps_a, steps_b);
    assert_eq!(a.len(), n);
    assert_eq!(a.len(), b.len());
    println!("determinism: {} particles, {steps_a} steps, {touching} touching pairs at the end", a.len());
    assert!(touching > 1100, "too few contacts ({touching}) for the test to exercise the pair loops");
    let bits = |v: DVec3| v.to_array().map(f64::to_bits);
    let mut differ = 0;
    for (p, q) in a.iter().zip(&b) {
        assert_eq!(p.index, q.index);
        let same = bits(p.position) == bits(q.position)
            && bits(p.linear) == bits(q.linear)
            && bits(p.angular) == bits(q.angular)
            && p.orientation.to_array().map(f64::to_bits) == q.orientation.to_array().map(f64::to_bits);
        if !same {
            if differ < 5 {
                eprintln!("particle {}: 1 thread {:?} / 2 threads {:?}", p.index, p.position, q.position);
            }
            differ += 1;
        }
    }
    assert_eq!(differ, 0, "{differ} of {} particles differ between 1 and 2 threads", a.len());
}

/// Bed measurements made here from the particle positions (independent of `packing_stats`).
#[derive(Debug)]
struct Bed {
    packing_fraction: f64,
    coordination: f64,
    region: [f64; 2],
    max_pair_overlap_ratio: f64,
    max_wall_overlap_ratio: f64,
    lowest_bottom: f64,
    highest_top: f64,
}

/// Volume of a sphere between heights a and b.
fn slab_volume(z: f64, r: f64, a: f64, b: f64) -> f64 {
    let lo = (a - z).max(-r);
    let hi = (b - z).min(r);
    if hi <= lo {
        return 0.0;
    }
    std::f64::consts::PI * (r * r * (hi - lo) - (hi.powi(3) - lo.powi(3)) / 3.0)
}

fn measure_bed(ps: &[P], size: [f64; 3]) -> Bed {
    let d = 2.0 * ps.iter().map(|p| p.radius).sum::<f64>() / ps.len() as f64;
    let mut tops: Vec<f64> = ps.iter().map(|p| p.position.z + p.radius).collect();
    tops.sort_by(f64::total_cmp);
    let surface = tops[(0.99 * ps.len() as f64) as usize];
    let (a, b) = (3.0 * d, surface - 3.0 * d);
    assert!(b - a > 2.0 * d, "bed too shallow for a central region");
    let solid: f64 = ps.iter().map(|p| slab_volume(p.position.z, p.radius, a, b)).sum();
    let pairs = touching_pairs(ps, size);
    let inside = |k: usize| (a..=b).contains(&ps[k].position.z);
    let n_in = (0..ps.len()).filter(|&k| inside(k)).count();
    let contacts: usize = pairs.iter().map(|&(i, j, _)| inside(i) as usize + inside(j) as usize).sum();
    let max_pair = pairs.iter().map(|&(i, j, ov)| ov / ps[i].radius.min(ps[j].radius)).fold(0.0, f64::max);
    let max_wall = ps.iter().map(|p| (p.radius - p.position.z) / p.radius).fold(f64::NEG_INFINITY, f64::max);
    Bed {
        packing_fraction: solid / (size[0] * size[1] * (b - a)),
        coordination: contacts as f64 / n_in as f64,
        region: [a, b],
        max_pair_overlap_ratio: max_pair,
        max_wall_overlap_ratio: max_wall,
        lowest_bottom: ps.iter().map(|p| p.position.z - p.radius).fold(f64::INFINITY, f64::min),
        highest_top: tops[tops.len() - 1],
    }
}

/// 7. A pour of 2,000 frictional spheres settles into a random packing with the literature's
/// packing fraction and coordination number.
#[test]
fn pour_2000_spheres() {
    let size = [0.02, 0.02, 0.08];
    let n = 2000;
    let o = ScenarioOpts {
        name: "pour2000".into(),
        seed: 2024,
        size,
        lid: true,
        sets: vec![(1e-3, n)],
        damping: "Restitution(0.3)".into(),
        friction: 0.5,
        phases: pack_phase(None, [0.0; 3], 2000, 60_000, 1e-6),
        ..Default::default()
    };
    let ls = load(&o);
    let start = std::time::Instant::now();
    let mut out = in_pool(2, || {
        run_scenario(&ls, &RunOptions { out_dir: PathBuf::new(), timings: false, bed_only: false }).unwrap()
    });
    let secs = start.elapsed().as_secs_f64();
    let phase = &out.results["phases"][0];
    let settled = phase["settled"].as_bool().unwrap();
    let ps = particles(&mut out.sim.world);
    let bed = measure_bed(&ps, size);
    let st = &out.stats;
    let outside: Vec<u32> = ps
        .iter()
        .filter(|p| {
            !p.position.is_finite()
                || p.position.z < 0.0
                || p.position.z > size[2]
                || !(0.0..size[0]).contains(&p.position.x)
                || !(0.0..size[1]).contains(&p.position.y)
        })
        .map(|p| p.index)
        .collect();
    println!(
        "pour: {} particles, {} steps (dt {:.3e} s) in {secs:.1} s, settled {settled}; own: φ {:.4}, Z {:.3} in z ∈ [{:.4}, {:.4}] m, \
         max overlap pair {:.2e} R / wall {:.2e} R, lowest bottom {:.3e} m, highest top {:.4} m; packing_stats: φ {:.4}, Z {:.3}, \
         max overlap {:.2e}",
        ps.len(),
        out.sim.steps,
        out.sim.time_step.time_step_s,
        bed.packing_fraction,
        bed.coordination,
        bed.region[0],
        bed.region[1],
        bed.max_pair_overlap_ratio,
        bed.max_wall_overlap_ratio,
        bed.lowest_bottom,
        bed.highest_top,
        st.packing_fraction,
        st.coordination_number,
        st.max_overlap_ratio
    );
    // Report every failed expectation at once.
    let mut fail: Vec<String> = Vec::new();
    let mut expect = |ok: bool, msg: String| {
        if !ok {
            fail.push(msg);
        }
    };
    expect(ps.len() == n, format!("{} particles instead of {n}", ps.len()));
    expect(outside.is_empty(), format!("particles outside the box: {outside:?}"));
    expect(bed.highest_top <= size[2], format!("a particle pokes through the lid: top at {} m", bed.highest_top));
    expect(settled, format!("the pour did not settle: {phase}{}", spinners(&ps)));
    expect(
        (0.57..=0.64).contains(&bed.packing_fraction),
        format!("packing fraction {:.4} outside 0.57-0.64", bed.packing_fraction),
    );
    expect(
        (4.5..=6.5).contains(&bed.coordination),
        format!("coordination number {:.3} outside 4.5-6.5", bed.coordination),
    );
    expect(
        bed.max_pair_overlap_ratio < 0.01,
        format!("largest pair overlap {:.3e} R at rest", bed.max_pair_overlap_ratio),
    );
    expect(
        bed.max_wall_overlap_ratio < 0.01,
        format!("largest wall overlap {:.3e} R at rest", bed.max_wall_overlap_ratio),
    );
    // packing_stats measures the same quantities with the same region definition.
    expect(
        (st.packing_fraction - bed.packing_fraction).abs() < 1e-9,
        format!("packing_stats φ {} vs {}", st.packing_fraction, bed.packing_fraction),
    );
    expect(
        (st.coordination_number - bed.coordination).abs() < 1e-9,
        format!("packing_stats Z {} vs {}", st.coordination_number, bed.coordination),
    );
    expect(
        (st.max_overlap_ratio - bed.max_pair_overlap_ratio).abs() < 1e-9,
        format!("packing_stats max overlap {} vs {}", st.max_overlap_ratio, bed.max_pair_overlap_ratio),
    );
    assert!(fail.is_empty(), "pour of {n} spheres:\n{}", fail.join("\n"));
}

/// The particles that hold most of the kinetic energy (for the failure message).
fn spinners(ps: &[P]) -> String {
    let m = sphere_mass(1e-3, SOFT_GLASS.density);
    let ke = |p: &P| 0.5 * m * p.linear.length_squared() + 0.2 * m * p.radius * p.radius * p.angular.length_squared();
    let total: f64 = ps.iter().map(ke).sum();
    let mut v: Vec<&P> = ps.iter().collect();
    v.sort_by(|a, b| ke(b).total_cmp(&ke(a)));
    let mut out = format!("; total kinetic energy {total:.3e} J, of which");
    for p in v.iter().take(3) {
        out += &format!(
            "\n  particle {} ({:.1}%): z = {:.6} m, v = {:?} m/s, ω = {:?} rad/s",
            p.index,
            100.0 * ke(p) / total,
            p.position.z,
            p.linear.to_array(),
            p.angular.to_array()
        );
    }
    out
}

/// Health of a bed during a run.
#[derive(Debug, Default)]
struct Health {
    checks: usize,
    max_pair_overlap_ratio: f64,
    max_wall_overlap_ratio: f64,
    max_speed: f64,
    /// Mechanical energy Σ (½ m v² + ½ I ω² − m g·x) at the first check, and the largest ratio
    /// to it seen since (contacts only dissipate: it must not grow).
    energy0: f64,
    max_energy_ratio: f64,
    errors: Vec<String>,
}

fn check_health(sim: &mut Simulation, s: &Scenario, n: usize, pair_tol: f64, wall_tol: f64, h: &mut Health) {
    h.checks += 1;
    let size = s.domain.size;
    let step = sim.steps;
    let ps = particles(&mut sim.world);
    let mut err = |m: String| {
        if h.errors.len() < 20 {
            h.errors.push(format!("step {step}: {m}"));
        }
    };
    if ps.len() != n || ps.iter().enumerate().any(|(k, p)| p.index as usize != k) {
        err(format!("{} particles with indices not 0..{n}", ps.len()));
    }
    for p in &ps {
        if !(p.position.is_finite() && p.linear.is_finite() && p.angular.is_finite() && p.orientation.is_finite()) {
            err(format!("particle {} non-finite: x {:?} v {:?} ω {:?}", p.index, p.position, p.linear, p.angular));
            continue;
        }
        if !(0.0..size[0]).contains(&p.position.x) || !(0.0..size[1]).contains(&p.position.y) {
            err(format!("particle {} outside the periodic box: {:?}", p.index, p.position));
        }
        let wall = (p.radius - p.position.z) / p.radius;
        h.max_wall_overlap_ratio = h.max_wall_overlap_ratio.max(wall);
        if wall > wall_tol {
            err(format!(
                "particle {} (r {:.1e}) at z {:.4e}: floor overlap {:.3} r",
                p.index, p.radius, p.position.z, wall
            ));
        }
        if s.domain.lid && p.position.z + p.radius > size[2] * (1.0 + 1e-9) + wall_tol * p.radius {
            err(format!("particle {} through the lid: z {:.4e}", p.index, p.position.z));
        }
        if p.position.z > 10.0 * size[2] {
            err(format!("particle {} escaped upwards: z {:.4e}", p.index, p.position.z));
        }
        h.max_speed = h.max_speed.max(p.linear.length());
    }
    let rho = s.materials[0].density;
    let g = DVec3::from_array(s.gravity);
    let energy: f64 = ps
        .iter()
        .map(|p| {
            let m = sphere_mass(p.radius, rho);
            0.5 * m * p.linear.length_squared() + 0.2 * m * p.radius * p.radius * p.angular.length_squared()
                - m * g.dot(p.position)
        })
        .sum();
    if h.checks == 1 {
        h.energy0 = energy;
    }
    let ratio = energy / h.energy0;
    h.max_energy_ratio = h.max_energy_ratio.max(ratio);
    if !(ratio <= 1.0 + 1e-3) {
        err(format!("mechanical energy grew to {ratio:.6} of its initial value"));
    }
    if ps.iter().all(|p| p.position.is_finite()) {
        for (i, j, ov) in touching_pairs(&ps, size) {
            let ratio = ov / ps[i].radius.min(ps[j].radius);
            h.max_pair_overlap_ratio = h.max_pair_overlap_ratio.max(ratio);
            if ratio > pair_tol {
                err(format!(
                    "pair ({i}, {j}), radii {:.1e}/{:.1e}: overlap {ratio:.3} of the smaller radius",
                    ps[i].radius, ps[j].radius
                ));
            }
        }
    }
}

/// Insert and pour like the Pack phase (same insertion, same automatic step), stepping by hand
/// with a health check every `every` steps.
#[allow(clippy::too_many_arguments)]
fn checked_pour(
    o: &ScenarioOpts,
    region: Region,
    v0: DVec3,
    steps: u64,
    every: u64,
    pair_tol: f64,
    wall_tol: f64,
) -> (Simulation, Scenario, Health) {
    let ls = load(o);
    let s = ls.scenario.clone();
    let mut sim = Simulation::new(&s, false);
    let n = insert_random(&mut sim.world, &s, &s.particles, &region, v0, s.seed).unwrap();
    let g = DVec3::from_array(s.gravity).length();
    sim.set_time_step(&s, v0.length() + (2.0 * g * region.max[2]).sqrt()).unwrap();
    let mut h = Health::default();
    check_health(&mut sim, &s, n, pair_tol, wall_tol, &mut h);
    for k in 1..=steps {
        if let Err(e) = sim.step() {
            h.errors.push(format!("step {k}: the engine stopped: {e}"));
            break;
        }
        if k % every == 0 {
            check_health(&mut sim, &s, n, pair_tol, wall_tol, &mut h);
            if h.errors.len() >= 20 {
                break;
            }
        }
    }
    (sim, s, h)
}

/// 8a. Stiff glass (E = 70 GPa) with the automatic step.
#[test]
fn hard_stiff_glass_pour() {
    let size = [0.01, 0.01, 0.03];
    let o = ScenarioOpts {
        name: "stiff".into(),
        seed: 5,
        size,
        lid: true,
        mat: STIFF_GLASS,
        sets: vec![(1e-3, 150)],
        phases: pack_phase(None, [0.0; 3], 1000, 1000, 1e-6),
        ..Default::default()
    };
    let region = Region { min: [0.0; 3], max: [0.01, 0.01, 0.02] };
    let start = std::time::Instant::now();
    let (mut sim, _s, h) = checked_pour(&o, region, DVec3::new(0.0, 0.0, -1.0), 100_000, 250, 0.05, 0.1);
    let (ke_t, ke_r) = sim.mean_kinetic_energy();
    let ke = ke_t + ke_r;
    println!(
        "stiff glass: dt {:.3e} s (Rayleigh {:.3e} s, stable {:.3e} s), {} steps in {:.1} s, {} checks, max overlap pair {:.2e} r, \
         wall {:.2e} r, max speed {:.3} m/s, energy: max {:.6} of initial, final mean KE {ke:.2e} J",
        sim.time_step.time_step_s,
        sim.time_step.rayleigh_time_s,
        sim.time_step.stable_step_s,
        sim.steps,
        start.elapsed().as_secs_f64(),
        h.checks,
        h.max_pair_overlap_ratio,
        h.max_wall_overlap_ratio,
        h.max_speed,
        h.max_energy_ratio
    );
    assert!(h.errors.is_empty(), "stiff glass pour unhealthy:\n{}", h.errors.join("\n"));
}

/// 8b. A 5:1 size mixture (radii 1 mm and 0.2 mm) poured.
#[test]
fn hard_size_mixture_pour() {
    let size = [0.012, 0.012, 0.03];
    let o = ScenarioOpts {
        name: "mixture".into(),
        seed: 17,
        size,
        lid: false,
        // E = 0.5 GPa: a large sphere landing on a small one that rests on the floor compresses it
        // by up to ~12% of its radius at E = 50 MPa (Hertz, two contacts in series at 0.44 m/s);
        // at 0.5 GPa that worst case is ~5% and typical impacts stay well below.
        mat: Mat { density: 2500.0, youngs: 5e8, poisson: 0.3 },
        sets: vec![(1e-3, 100), (2e-4, 500)],
        phases: pack_phase(None, [0.0; 3], 1000, 1000, 1e-6),
        ..Default::default()
    };
    // Inserted at a volume fraction of 0.30 in the lowest 10 mm: falls of at most 10 mm (0.44 m/s).
    let region = Region { min: [0.0; 3], max: [0.012, 0.012, 0.010] };
    let start = std::time::Instant::now();
    let (mut sim, _s, h) = checked_pour(&o, region, DVec3::ZERO, 100_000, 500, 0.05, 0.1);
    let ps = particles(&mut sim.world);
    let lowest = ps.iter().map(|p| (p.position.z - p.radius) / p.radius).fold(f64::INFINITY, f64::min);
    println!(
        "mixture: dt {:.3e} s (Rayleigh {:.3e} s, stable {:.3e} s), {} steps in {:.1} s, {} checks, max overlap pair {:.3} of smaller r, \
         wall {:.3} r, max speed {:.3} m/s, energy: max {:.6} of initial, lowest (z−r)/r at the end {lowest:.3e}",
        sim.time_step.time_step_s,
        sim.time_step.rayleigh_time_s,
        sim.time_step.stable_step_s,
        sim.steps,
        start.elapsed().as_secs_f64(),
        h.checks,
        h.max_pair_overlap_ratio,
        h.max_wall_overlap_ratio,
        h.max_speed,
        h.max_energy_ratio
    );
    assert!(h.errors.is_empty(), "size mixture pour unhealthy:\n{}", h.errors.join("\n"));
}

/// 8c. Spheres dropped from 50 diameters onto the floor: no tunnelling, the impact overlap stays
/// below the undamped Hertz maximum for the impact speed, and the rebound is close to e.
#[test]
fn hard_drop_from_50_diameters() {
    let size = [0.01, 0.01, 0.2];
    let r = 1e-3;
    let e = 0.5;
    let o = ScenarioOpts {
        name: "drop".into(),
        seed: 3,
        size,
        sets: vec![(r, 3)],
        damping: format!("Restitution({e:?})"),
        phases: pack_phase(None, [0.0; 3], 1000, 1000, 1e-6),
        ..Default::default()
    };
    let h0 = 50.0 * 2.0 * r;
    // Centres at exactly h0 + r: the lowest point starts 50 diameters above the floor.
    let region = Region { min: [0.0, 0.0, h0], max: [0.01, 0.01, h0 + 2.0 * r] };
    let ls = load(&o);
    let s = ls.scenario.clone();
    let mut sim = Simulation::new(&s, false);
    let n = insert_random(&mut sim.world, &s, &s.particles, &region, DVec3::ZERO, s.seed).unwrap();
    let g = 9.81;
    sim.set_time_step(&s, (2.0 * g * region.max[2]).sqrt()).unwrap();
    let dt = sim.time_step.time_step_s;
    let v_impact = (2.0 * g * h0).sqrt();
    let m = sphere_mass(r, s.materials[0].density);
    let e_star = sim.world.resource::<MaterialTable>().wall(0).e_star;
    assert!((e_star - e_star_same(&SOFT_GLASS)).abs() < 1e-6 * e_star);
    let delta_max = hertz_delta_max(m, r, e_star_same(&SOFT_GLASS), v_impact);
    let t_fall = (2.0 * h0 / g).sqrt();
    let steps = ((t_fall + 0.01) / dt) as u64;
    let mut h = Health::default();
    let mut max_ov: f64 = 0.0;
    let mut v_min: f64 = 0.0;
    let mut v_up: f64 = 0.0;
    let mut errors = Vec::new();
    for k in 1..=steps {
        if let Err(err) = sim.step() {
            errors.push(format!("step {k}: {err}"));
            break;
        }
        let ps = particles(&mut sim.world);
        for p in &ps {
            max_ov = max_ov.max(r - p.position.z);
            v_min = v_min.min(p.linear.z);
            // Rebound speed: once the floor is left behind (gap > 0), before gravity slows it much.
            let wl = sim.world.resource::<WallContactList>();
            let touching = wl.contacts.iter().any(|c| c.particle == p.index && c.gap < 0.0);
            if !touching && p.position.z > r && p.linear.z > 0.0 && v_up == 0.0 {
                v_up = p.linear.z;
            }
        }
        if k % 100 == 0 {
            check_health(&mut sim, &s, n, 0.05, 0.1, &mut h);
        }
    }
    errors.extend(h.errors.iter().cloned());
    let e_meas = v_up / v_impact;
    println!(
        "drop: dt {dt:.3e} s (Hertz contact {:.3e} s = {:.1} steps), impact speed {:.4} m/s (analytic {v_impact:.4}), max overlap {max_ov:.4e} m \
         = {:.4} r (undamped Hertz {delta_max:.4e} m = {:.4} r), rebound {v_up:.4} m/s → e {e_meas:.4} (requested {e})",
        hertz_time_constant() * delta_max / v_impact,
        hertz_time_constant() * delta_max / v_impact / dt,
        -v_min,
        max_ov / r,
        delta_max / r
    );
    assert!(errors.is_empty(), "drop unhealthy:\n{}", errors.join("\n"));
    assert!(((-v_min - v_impact) / v_impact).abs() < 0.01, "impact speed {} vs free fall {v_impact}", -v_min);
    assert!(
        max_ov > 0.5 * delta_max,
        "the impact barely compressed the contact: {max_ov:e} m vs Hertz {delta_max:e} m"
    );
    assert!(
        max_ov <= 1.01 * delta_max,
        "impact overlap {max_ov:.4e} m above the undamped Hertz maximum {delta_max:.4e} m"
    );
    assert!(v_up > 0.0, "no rebound");
    assert!(((e_meas - e) / e).abs() < 0.05, "rebound restitution {e_meas:.4} vs requested {e}");
}

/// `refresh_contacts` + `packing_stats` on a hand-placed lattice: simple cubic touching spheres give
/// φ = π/6 and Z = 6 in the central region.
#[test]
fn packing_stats_simple_cubic() {
    let r = 1e-3;
    let nxy = 6;
    let nz = 14;
    // Spacing a little under 2r (overlap 1e-6 r) so that neighbours count as touching; the periodic
    // box matches the lattice.
    let a = 2.0 * r * (1.0 - 5e-7);
    let size = [nxy as f64 * a, nxy as f64 * a, 0.05];
    let o = ScenarioOpts { name: "cubic".into(), size, gravity: [0.0; 3], ..Default::default() };
    let s = parse(&o);
    let mut sim = Simulation::new(&s, false);
    for k in 0..nz {
        for j in 0..nxy {
            for i in 0..nxy {
                let x = DVec3::new((i as f64 + 0.5) * a, (j as f64 + 0.5) * a, r + k as f64 * a);
                thermobed::systems::bodies::spawn_particle(
                    &mut sim.world,
                    thermobed::systems::components::Shape::Sphere { radius: r },
                    thermobed::systems::components::Pose { position: x, orientation: Default::default() },
                    Default::default(),
                    0,
                    2500.0,
                    300.0,
                );
            }
        }
    }
    sim.set_fixed_step(1e-6, 2e-4);
    refresh_contacts(&mut sim.world);
    let st = packing_stats(&mut sim.world);
    let phi = std::f64::consts::PI / 6.0;
    println!(
        "simple cubic: packing_stats φ {:.6} (π/6 = {phi:.6}), Z {:.4}, region {:?} ({})",
        st.packing_fraction, st.coordination_number, st.region_z, st.region_kind
    );
    // The slab cuts spheres arbitrarily: φ of an infinite lattice is π/6 only for whole layers;
    // a slab of several layers is within a few per cent.
    assert!(((st.packing_fraction - phi) / phi).abs() < 0.03, "φ {} vs π/6", st.packing_fraction);
    assert!((st.coordination_number - 6.0).abs() < 1e-12, "Z {} vs 6", st.coordination_number);
}

/// At rest is not settled: without gravity the inserted particles never fall, their kinetic
/// energy is below the threshold from the start, and the bed must be reported as not settled
/// (with its contacts per particle), not as a packing.
#[test]
fn a_bed_that_never_fell_is_not_settled() {
    let o = ScenarioOpts {
        name: "no-gravity".into(),
        size: [0.01, 0.01, 0.05],
        gravity: [0.0; 3],
        sets: vec![(1e-3, 60)],
        phases: pack_phase(None, [0.0; 3], 200, 2_000, 1e-6),
        ..Default::default()
    };
    let ls = load(&o);
    let out = run_scenario(&ls, &RunOptions { out_dir: PathBuf::new(), timings: false, bed_only: false }).unwrap();
    let phase = &out.results["phases"][0];
    println!("{phase}");
    assert_eq!(phase["settled"], false, "{phase}");
    assert!(phase["contacts_per_particle"].as_f64().unwrap() < 1.0, "{phase}");
    assert!(out.stats.packing_fraction < 0.2);
}

/// A LAMMPS/LIGGGHTS dump imports as the rows of its ATOMS section, by the columns its header
/// names: the TIMESTEP, NUMBER OF ATOMS and BOX BOUNDS items are not particle rows.
#[test]
fn a_lammps_dump_imports_its_atoms_section() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/inputs/good/import_dump.txt");
    let rows = thermobed::packing::read_packing(&path).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(rows.len(), 4);
    assert_eq!(rows[1].position.x, 0.009);
    assert_eq!(rows[1].position.y, 0.003);
    assert_eq!(rows[1].position.z, 0.0015);
    assert!(rows.iter().all(|r| r.radius == 0.001));
}

/// A packing file longer than the reader's parallel stretches: the rows after a header in the
/// middle are read by its columns, comments and blank lines anywhere are skipped, and an error is
/// the first in the file (a bad row before a bad header, a bad header before a bad row).
#[test]
fn a_long_packing_file_is_read_in_order_with_its_headers() {
    let dir = std::env::temp_dir().join(format!("thermobed_long_packing_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let row = |k: usize, size: f64| format!("{k} {} {} {} {size}\n", k as f64 * 1e-3, 2.0 * k as f64 * 1e-3, 3e-3);
    let mut text = String::from("# a long file\n");
    for k in 1..=20_000 {
        text += &row(k, 1e-3);
        if k % 7_000 == 0 {
            text += "\n# a comment between the rows\n";
        }
    }
    text += "id x y z diameter\n";
    for k in 20_001..=30_000 {
        text += &row(k, 4e-3);
    }
    let path = dir.join("long.txt");
    std::fs::write(&path, &text).unwrap();
    let rows = thermobed::packing::read_packing(&path).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(rows.len(), 30_000);
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r.id, k as i64 + 1);
        assert_eq!(r.position.x, (k + 1) as f64 * 1e-3);
        assert_eq!(r.radius, if k < 20_000 { 1e-3 } else { 2e-3 }, "row {}", k + 1);
    }
    // The line numbers of the file written above: line 1 the comment, then the rows with two lines
    // after rows 7,000 and 14,000, the header at line 20,006.
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[20_005], "id x y z diameter");
    let with = |changes: &[(usize, &str)]| {
        let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
        for (at, s) in changes {
            l[at - 1] = s.to_string();
        }
        let p = dir.join("bad.txt");
        std::fs::write(&p, l.join("\n")).unwrap();
        format!("{:#}", thermobed::packing::read_packing(&p).unwrap_err())
    };
    let bad_row = "17 0.1 0.2";
    let bad_header = "id x y z";
    let e = with(&[(15_000, bad_row), (25_000, bad_header)]);
    assert!(e.contains(":15000:") && e.contains("columns"), "{e}");
    let e = with(&[(15_000, bad_header), (25_000, bad_row)]);
    assert!(e.contains(":15000:") && e.contains("header"), "{e}");
    let e = with(&[(9_000, bad_row), (25_000, bad_row)]);
    assert!(e.contains(":9000:"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

//! Beds of spheroids and ellipsoids (PHYSICS.md §2, §5): pours at several aspect ratios (packing
//! fraction and coordination number against the sphere bed), hard cases checked for health all along
//! the run (flat discs stacking face to face, needles, a triaxial bed, stiff glass with the
//! automatic step), and the packing export/import round trip with orientations.
//!
//! The full pours of 2,000 particles per aspect ratio take about three to seven minutes on a 2-core
//! machine.

mod common;

use common::*;
use thermobed::packing::{insert_random, PackingStats};
use thermobed::run::{run_scenario, RunOptions};
use thermobed::scenario::{Region, Scenario};
use thermobed::sim::Simulation;
use thermobed::systems::bodies::spawn_particle;
use thermobed::systems::components::{Pose, Shape, Velocity};
use thermobed::systems::contacts::ContactList;
use thermobed::systems::prelude::{DQuat, DVec3};

const D_EQ: f64 = 2e-3;

/// A particle set of the scenario text.
fn set_text(shape: &str, count: usize, orientation: &str) -> String {
    format!("(material: \"m\", shape: {shape}, count: {count}, temperature: 300.0, orientation: {orientation})")
}

fn spheroid_text(alpha: f64) -> String {
    format!("Spheroid(diameter: {D_EQ:?}, aspect_ratio: {alpha:?})")
}

/// The scenario of `o` with the given particle sets (`o.sets` is ignored).
fn text_with_sets(o: &ScenarioOpts, sets: &[String]) -> String {
    let o = ScenarioOpts { sets: vec![], ..o.clone() };
    let t = scenario_text(&o);
    assert!(t.contains("particles: [],"));
    t.replace("particles: [],", &format!("particles: [{}],", sets.join(", ")))
}

/// A Pack phase inserting below `top` (the whole box if None) with downward speed `v0`.
fn pack_phase(size: [f64; 3], top: Option<f64>, v0: f64, min_steps: u64, max_steps: u64) -> String {
    let region = match top {
        Some(t) => format!("Some((min: (0.0, 0.0, 0.0), max: ({:?}, {:?}, {t:?})))", size[0], size[1]),
        None => "None".into(),
    };
    format!(
        "[Pack(region: {region}, velocity: (0.0, 0.0, {:?}), settle: (kinetic_energy_ratio: 1e-6, min_steps: {min_steps}, \
         max_steps: {max_steps}, check_every: 100))]",
        -v0
    )
}

/// Half-height of a shape with orientation q: support distance along z [m].
fn half_height(shape: &Shape, q: DQuat) -> f64 {
    match *shape {
        Shape::Sphere { radius } => radius,
        Shape::Ellipsoid { semi_axes } => ((q.inverse() * DVec3::Z) * semi_axes).length(),
        _ => unreachable!("these beds have spheres and ellipsoids"),
    }
}

/// Health of a bed during a run (exact shape geometry: the lowest and highest points from the
/// support function; pair overlaps from the engine's contact list).
#[derive(Debug, Default)]
struct Health {
    checks: usize,
    /// Deepest floor (or lid) penetration over the smallest semi-axis.
    max_wall_overlap_ratio: f64,
    /// Deepest pair overlap over the smaller smallest semi-axis.
    max_pair_overlap_ratio: f64,
    max_speed: f64,
    errors: Vec<String>,
}

fn check_health(sim: &mut Simulation, s: &Scenario, n: usize, pair_tol: f64, wall_tol: f64, h: &mut Health) {
    h.checks += 1;
    let size = s.domain.size;
    let step = sim.steps;
    let ps = bed(sim);
    let mut err = |m: String| {
        if h.errors.len() < 20 {
            h.errors.push(format!("step {step}: {m}"));
        }
    };
    if ps.len() != n || ps.iter().enumerate().any(|(k, p)| p.0 as usize != k) {
        err(format!("{} particles with indices not 0..{n}", ps.len()));
    }
    let mut min_axis = vec![0.0; ps.len()];
    for (k, (i, p, v, shape)) in ps.iter().enumerate() {
        min_axis[k] = shape.min_semi_axis();
        let finite =
            p.position.is_finite() && p.orientation.is_finite() && v.linear.is_finite() && v.angular.is_finite();
        if !finite {
            err(format!(
                "particle {i} non-finite: x {:?} q {:?} v {:?} ω {:?}",
                p.position, p.orientation, v.linear, v.angular
            ));
            continue;
        }
        if !(0.0..size[0]).contains(&p.position.x) || !(0.0..size[1]).contains(&p.position.y) {
            err(format!("particle {i} outside the periodic box: {:?}", p.position));
        }
        let hz = half_height(shape, p.orientation);
        let floor = (hz - p.position.z) / min_axis[k];
        let lid = if s.domain.lid { (p.position.z + hz - size[2]) / min_axis[k] } else { f64::NEG_INFINITY };
        let wall = floor.max(lid);
        h.max_wall_overlap_ratio = h.max_wall_overlap_ratio.max(wall);
        if wall > wall_tol {
            err(format!(
                "particle {i} ({shape:?}) at z {:.5e}, half-height {hz:.4e}: wall penetration {wall:.3} of its smallest semi-axis",
                p.position.z
            ));
        }
        if p.position.z > 10.0 * size[2] {
            err(format!("particle {i} escaped upwards: z {:.4e}", p.position.z));
        }
        h.max_speed = h.max_speed.max(v.linear.length());
    }
    let cl = sim.world.resource::<ContactList>();
    let mut worst = Vec::new();
    for c in cl.iter().filter(|c| c.touching()) {
        let (i, j) = (c.i as usize, c.j as usize);
        if i >= min_axis.len() || j >= min_axis.len() {
            continue;
        }
        let ratio = c.overlap() / min_axis[i].min(min_axis[j]);
        h.max_pair_overlap_ratio = h.max_pair_overlap_ratio.max(ratio);
        if ratio > pair_tol {
            worst.push(format!(
                "pair ({i}, {j}): overlap {:.3e} m = {ratio:.3} of the smaller smallest semi-axis",
                c.overlap()
            ));
        }
    }
    for w in worst.into_iter().take(3) {
        err(w);
    }
}

/// Insert like the Pack phase (same insertion, same automatic step), step by hand with a health
/// check every `every` steps. Returns the simulation, the scenario, the health record and the
/// wall-clock seconds.
#[allow(clippy::too_many_arguments)]
fn checked_pour(
    name: &str,
    text: &str,
    region: Region,
    v0: DVec3,
    steps: u64,
    every: u64,
    pair_tol: f64,
    wall_tol: f64,
) -> (Simulation, Scenario, Health, f64) {
    let (ls, dir) = load_text(name, text);
    let _ = std::fs::remove_dir_all(dir);
    let s = ls.scenario.clone();
    let start = std::time::Instant::now();
    in_pool(2, || {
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
        let secs = start.elapsed().as_secs_f64();
        (sim, s, h, secs)
    })
}

fn np_summary(sim: &Simulation) -> String {
    let np = *sim.world.resource::<thermobed::systems::narrowphase::NarrowphaseStats>();
    format!(
        "{} solves, {} fallbacks ({:.1e}), {} unconverged, {:.2} Newton iterations/solve, {} capped",
        np.solves,
        np.fallbacks,
        np.fallbacks as f64 / np.solves.max(1) as f64,
        np.unconverged,
        np.iterations as f64 / np.solves.max(1) as f64,
        np.capped
    )
}

fn report(label: &str, sim: &mut Simulation, h: &Health, secs: f64) {
    let (kt, kr) = sim.mean_kinetic_energy();
    println!(
        "{label}: {} particles, dt {:.3e} s (Rayleigh {:.3e} s, stable {:.3e} s), {} steps in {secs:.1} s, {} checks, max \
         overlap pair {:.3e} / wall {:.3e} of the smallest semi-axis, max speed {:.3} m/s, final mean KE {:.2e} J; narrowphase: {}",
        sim.particle_count(),
        sim.time_step.time_step_s,
        sim.time_step.rayleigh_time_s,
        sim.time_step.stable_step_s,
        sim.steps,
        h.checks,
        h.max_pair_overlap_ratio,
        h.max_wall_overlap_ratio,
        h.max_speed,
        kt + kr,
        np_summary(sim)
    );
}

// ---------------------------------------------------------------------------------------------
// Pours at four aspect ratios.

/// What a pour gave.
#[derive(Debug)]
struct Pour {
    alpha: f64,
    stats: PackingStats,
    steps: u64,
    settled: bool,
    secs: f64,
    errors: Vec<String>,
}

/// Pour `n` spheroids of aspect ratio α (d_eq = 2 mm, μ = 0.5, e = 0.3) into a lidded periodic box
/// of cross-section `side` × `side`, inserted below `top` (the whole box if None) at downward speed
/// `v0`; settle to 1e-6 of m g d.
fn pour(alpha: f64, n: usize, side: f64, height: f64, top: Option<f64>, v0: f64, max_steps: u64) -> Pour {
    let size = [side, side, height];
    let o = ScenarioOpts {
        name: format!("pour-{alpha}-{n}"),
        seed: 2024,
        size,
        lid: true,
        damping: "Restitution(0.3)".into(),
        friction: 0.5,
        phases: pack_phase(size, top, v0, 2000, max_steps),
        ..Default::default()
    };
    let text = text_with_sets(&o, &[set_text(&spheroid_text(alpha), n, "Random")]);
    let (ls, dir) = load_text(&o.name, &text);
    let start = std::time::Instant::now();
    let mut out = in_pool(2, || {
        run_scenario(&ls, &RunOptions { out_dir: dir.clone(), timings: false, bed_only: false }).unwrap()
    });
    let _ = std::fs::remove_dir_all(&dir);
    let secs = start.elapsed().as_secs_f64();
    let phase = &out.results["phases"][0];
    let settled = phase["settled"].as_bool().unwrap();
    let ps = bed(&mut out.sim);
    let mut errors = Vec::new();
    if ps.len() != n {
        errors.push(format!("{} particles instead of {n}", ps.len()));
    }
    for (i, p, v, shape) in &ps {
        let hz = half_height(shape, p.orientation);
        let ok = p.position.is_finite()
            && v.linear.is_finite()
            && v.angular.is_finite()
            && p.orientation.is_finite()
            && (0.0..size[0]).contains(&p.position.x)
            && (0.0..size[1]).contains(&p.position.y)
            && p.position.z - hz > -0.1 * shape.min_semi_axis()
            && p.position.z + hz < size[2] + 0.1 * shape.min_semi_axis();
        if !ok && errors.len() < 10 {
            errors.push(format!(
                "particle {i} lost or through a wall: x {:?}, half-height {hz:e}, v {:?}",
                p.position, v.linear
            ));
        }
    }
    let st = out.stats.clone();
    let np = out.results.get("ellipsoid_contacts").cloned().unwrap_or_default();
    println!(
        "pour α = {alpha}: {n} particles, {} steps (dt {:.3e} s) in {secs:.1} s, settled {settled}; φ {:.4}, Z {:.3} in z ∈ \
         [{:.4}, {:.4}] m ({} particles, {}), nematic S {:.3}, ⟨P2(u·z)⟩ {:.3}, max overlap {:.2e}, bed height {:.4} m; \
         ellipsoid contacts {np}",
        out.sim.steps,
        out.sim.time_step.time_step_s,
        st.packing_fraction,
        st.coordination_number,
        st.region_z[0],
        st.region_z[1],
        st.region_particles,
        st.region_kind,
        st.nematic_order,
        st.vertical_order,
        st.max_overlap_ratio,
        st.bed_height,
    );
    Pour { alpha, stats: st, steps: out.sim.steps, settled, secs, errors }
}

/// The expectations of the pour series: healthy beds; φ at α = 1.8 and 0.5 above the spheres'
/// (`phi_order`), Z rising as α leaves 1 (`z_order`).
fn check_pours(pours: &[Pour], phi_order: bool, z_order: bool, require_settled: bool) {
    let total: f64 = pours.iter().map(|p| p.secs).sum();
    println!("pour series: {total:.1} s in all");
    for p in pours {
        println!(
            "  α = {:>3}: φ {:.4}, Z {:.3}, S {:.3}, ⟨P2⟩ {:+.3}, {} steps, settled {}, {:.1} s",
            p.alpha,
            p.stats.packing_fraction,
            p.stats.coordination_number,
            p.stats.nematic_order,
            p.stats.vertical_order,
            p.steps,
            p.settled,
            p.secs
        );
    }
    let mut fail: Vec<String> = Vec::new();
    for p in pours {
        fail.extend(p.errors.iter().map(|e| format!("α = {}: {e}", p.alpha)));
        if require_settled && !p.settled {
            fail.push(format!("α = {}: did not settle in {} steps", p.alpha, p.steps));
        }
        if !(0.45..0.80).contains(&p.stats.packing_fraction) {
            fail.push(format!("α = {}: implausible φ {:.4}", p.alpha, p.stats.packing_fraction));
        }
        if p.stats.max_overlap_ratio > 0.05 {
            fail.push(format!(
                "α = {}: largest overlap {:.3} of the smallest semi-axis",
                p.alpha, p.stats.max_overlap_ratio
            ));
        }
    }
    let at = |a: f64| pours.iter().find(|p| p.alpha == a).map(|p| &p.stats).unwrap();
    let (s05, s1, s18, s3) = (at(0.5), at(1.0), at(1.8), at(3.0));
    if phi_order {
        for (a, st) in [(1.8, s18), (0.5, s05)] {
            if st.packing_fraction <= s1.packing_fraction {
                fail.push(format!(
                    "φ at α = {a} ({:.4}) not above the spheres' ({:.4})",
                    st.packing_fraction, s1.packing_fraction
                ));
            }
        }
    }
    if z_order {
        for (lo, hi, a, b) in [(s1, s18, 1.0, 1.8), (s18, s3, 1.8, 3.0), (s1, s05, 1.0, 0.5)] {
            if hi.coordination_number <= lo.coordination_number {
                fail.push(format!(
                    "Z does not rise from α = {a} ({:.3}) to α = {b} ({:.3})",
                    lo.coordination_number, hi.coordination_number
                ));
            }
        }
    }
    assert!(fail.is_empty(), "pour series:\n{}", fail.join("\n"));
}

/// About 2,000 spheroids poured at α = 0.5, 1.0, 1.8 and 3 with the same friction, each until it
/// settles: φ at α = 1.8 and 0.5 exceeds the spheres', and Z rises as α leaves 1. The oblate bed
/// settles slowest (about 62,000 steps; `-- --nocapture` prints each pour's count), hence the budget.
#[test]
fn pour_2000_spheroids_four_aspect_ratios() {
    let pours: Vec<Pour> = [0.5, 1.0, 1.8, 3.0].iter().map(|&a| pour(a, 2000, 0.02, 0.08, None, 0.0, 90_000)).collect();
    check_pours(&pours, true, true, true);
}

/// Smoke version of the pours: 300 particles per aspect ratio thrown down at 0.3 m/s from at most
/// 35 mm, 20,000 steps at most. Checks that nothing is lost or non-finite or through a wall,
/// plausible φ, and the coordination number ordering at the ends (α = 3 and 0.5 above the spheres).
#[test]
fn pour_smoke_four_aspect_ratios() {
    let pours: Vec<Pour> =
        [0.5, 1.0, 1.8, 3.0].iter().map(|&a| pour(a, 300, 0.012, 0.04, Some(0.035), 0.3, 20_000)).collect();
    check_pours(&pours, false, false, false);
    let at = |a: f64| pours.iter().find(|p| p.alpha == a).map(|p| &p.stats).unwrap();
    for a in [3.0, 0.5] {
        assert!(
            at(a).coordination_number > at(1.0).coordination_number,
            "Z at α = {a} ({:.3}) not above the spheres' ({:.3})",
            at(a).coordination_number,
            at(1.0).coordination_number
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Hard cases: health all along the run.

/// A column of eight α = 0.2 discs (d_eq 2 mm: faces of radius 1.71 mm, half-thickness 0.34 mm)
/// dropped flat (symmetry axis vertical, 0.5° off, a little offset sideways) onto the floor: they
/// stack face to face. No NaN, nobody below the floor or through a neighbour (the order along z is
/// kept and centres stay at least 1.8 half-thicknesses apart), the stack ends near 8 thicknesses
/// high. Automatic step (the stiffest contact is the face-to-face one with the capped radius).
#[test]
fn hard_disc_column_face_to_face() {
    let o = ScenarioOpts { name: "discs".into(), size: [0.012, 0.012, 0.03], ..Default::default() };
    let s = thermobed::scenario::parse(&scenario_text(&o), "discs").unwrap();
    let alpha = 0.2;
    let b = 0.5 * D_EQ * f64::powf(alpha, -1.0 / 3.0);
    let a = alpha * b;
    let axes = DVec3::new(a, b, b);
    let mut sim = Simulation::new(&s, false);
    let n = 8;
    for k in 0..n {
        // Symmetry axis (body x) to world z, tilted 0.5° about an axis that turns with k.
        let tilt = DQuat::from_axis_angle(DVec3::new((k as f64).cos(), (k as f64).sin(), 0.0), 0.5f64.to_radians());
        let q = tilt * DQuat::from_rotation_arc(DVec3::X, DVec3::Z);
        let off = 0.05 * b * DVec3::new((1.7 * k as f64).cos(), (1.7 * k as f64).sin(), 0.0);
        let x = DVec3::new(0.006, 0.006, 0.0) + off + DVec3::Z * (a * 1.2 + k as f64 * 2.6 * a);
        spawn_particle(
            &mut sim.world,
            Shape::Ellipsoid { semi_axes: axes },
            Pose { position: x, orientation: q },
            Velocity::default(),
            0,
            2500.0,
            300.0,
        );
    }
    sim.set_time_step(&s, (2.0 * 9.81 * 0.01f64).sqrt()).unwrap();
    let dt = sim.time_step.time_step_s;
    let steps = (0.06 / dt) as u64;
    let mut h = Health::default();
    let mut order_errors: Vec<String> = Vec::new();
    let mut min_spacing = f64::INFINITY;
    let start = std::time::Instant::now();
    for k in 1..=steps {
        if let Err(e) = sim.step() {
            h.errors.push(format!("step {k}: the engine stopped: {e}"));
            break;
        }
        if k % 100 == 0 {
            check_health(&mut sim, &s, n, 0.1, 0.1, &mut h);
            let ps = bed(&mut sim);
            for w in ps.windows(2) {
                let dz = w[1].1.position.z - w[0].1.position.z;
                min_spacing = min_spacing.min(dz);
                if dz < 1.8 * a && order_errors.len() < 10 {
                    order_errors.push(format!(
                        "step {k}: discs {} and {} only {dz:.4e} m apart along z (2a = {:.4e} m)",
                        w[0].0,
                        w[1].0,
                        2.0 * a
                    ));
                }
            }
        }
    }
    let secs = start.elapsed().as_secs_f64();
    let ps = bed(&mut sim);
    let top = ps.iter().map(|p| p.1.position.z + half_height(&p.3, p.1.orientation)).fold(0.0, f64::max);
    let axes_z: Vec<f64> = ps.iter().map(|p| (p.1.orientation * DVec3::X).z.abs()).collect();
    report("disc column", &mut sim, &h, secs);
    println!(
        "disc column: stack top {top:.4e} m vs {n} × 2a = {:.4e} m; smallest centre spacing {min_spacing:.4e} m (2a = {:.4e}); \
         |axis·z| min {:.5}",
        n as f64 * 2.0 * a,
        2.0 * a,
        axes_z.iter().cloned().fold(1.0, f64::min)
    );
    let mut errors = h.errors.clone();
    errors.extend(order_errors);
    assert!(errors.is_empty(), "disc column unhealthy:\n{}", errors.join("\n"));
    assert!(
        (top - n as f64 * 2.0 * a).abs() < 0.1 * n as f64 * 2.0 * a,
        "the stack is {top:e} m high, {n} discs are {:e} m",
        n as f64 * 2.0 * a
    );
}

fn hard_pour(label: &str, shape: &str, count: usize, size: [f64; 3], top: f64, mat: Mat, steps: u64) {
    let o = ScenarioOpts {
        name: label.into(),
        seed: 5,
        size,
        lid: true,
        mat,
        phases: pack_phase(size, None, 0.0, 1000, 1000),
        ..Default::default()
    };
    let text = text_with_sets(&o, &[set_text(shape, count, "Random")]);
    let region = Region { min: [0.0; 3], max: [size[0], size[1], top] };
    let (mut sim, _s, h, secs) = checked_pour(label, &text, region, DVec3::new(0.0, 0.0, -1.0), steps, 250, 0.1, 0.1);
    report(label, &mut sim, &h, secs);
    assert!(h.errors.is_empty(), "{label} unhealthy:\n{}", h.errors.join("\n"));
}

/// α = 5 needles (semi-axes 2.92 × 0.58 × 0.58 mm) thrown down at 1 m/s.
#[test]
fn hard_needles_pour() {
    hard_pour("needles", &spheroid_text(5.0), 200, [0.016, 0.016, 0.04], 0.03, SOFT_GLASS, 8000);
}

/// A triaxial 1.25 : 1 : 0.8 bed.
#[test]
fn hard_triaxial_pour() {
    hard_pour(
        "triaxial",
        "Ellipsoid(semi_axes: (0.00125, 0.001, 0.0008))",
        250,
        [0.012, 0.012, 0.035],
        0.025,
        SOFT_GLASS,
        8000,
    );
}

/// α = 0.2 discs poured with random orientations.
#[test]
fn hard_discs_pour() {
    hard_pour("discs-pour", &spheroid_text(0.2), 200, [0.012, 0.012, 0.035], 0.025, SOFT_GLASS, 8000);
}

/// Stiff glass (E = 70 GPa) prolate spheroids (α = 2) with the automatic step.
#[test]
fn hard_stiff_prolate_pour() {
    hard_pour("stiff", &spheroid_text(2.0), 120, [0.012, 0.012, 0.03], 0.025, STIFF_GLASS, 60_000);
}

// ---------------------------------------------------------------------------------------------
// Export / import round trip.

/// A bed of prolate spheroids, triaxial ellipsoids and spheres is packed and exported; a second
/// scenario imports the file: every particle comes back with its position, semi-axes and
/// orientation bit for bit (matched by position: the import renumbers in spatial order).
#[test]
fn export_import_round_trip_with_orientation() {
    let size = [0.012, 0.012, 0.03];
    let o = ScenarioOpts {
        name: "roundtrip".into(),
        seed: 9,
        size,
        lid: true,
        phases: "[Pack(settle: (min_steps: 300, max_steps: 300)), Export(file: \"bed.txt\")]".into(),
        ..Default::default()
    };
    let sets = [
        set_text(&spheroid_text(2.0), 30, "Random"),
        set_text("Ellipsoid(semi_axes: (0.00125, 0.001, 0.0008))", 30, "Random"),
        set_text(&spheroid_text(0.5), 10, "Quaternion((0.8, 0.0, 0.6, 0.0))"),
        set_text("Sphere(radius: 0.001)", 10, "Random"),
    ];
    let (ls, dir) = load_text("roundtrip", &text_with_sets(&o, &sets));
    let mut first = run_scenario(&ls, &RunOptions { out_dir: dir.clone(), timings: false, bed_only: false }).unwrap();
    let file = dir.join("bed.txt");
    let text = std::fs::read_to_string(&file).unwrap();
    let rows = text.lines().filter(|l| !l.starts_with('#')).count();
    assert_eq!(rows, 80, "the export has {rows} rows");
    let o2 = ScenarioOpts {
        name: "roundtrip-import".into(),
        size,
        lid: true,
        phases: format!("[Import(file: {:?}, material: \"m\")]", file.display().to_string()),
        ..Default::default()
    };
    let (ls2, dir2) = load_text("roundtrip-import", &scenario_text(&o2));
    let mut second =
        run_scenario(&ls2, &RunOptions { out_dir: dir2.clone(), timings: false, bed_only: false }).unwrap();
    let (a, b) = (bed(&mut first.sim), bed(&mut second.sim));
    let _ = std::fs::remove_dir_all(dir);
    let _ = std::fs::remove_dir_all(dir2);
    assert_eq!(a.len(), b.len());
    let bits = |v: DVec3| v.to_array().map(f64::to_bits);
    let (mut pos_ok, mut axes_ok, mut q_ok, mut q_close, mut sphere_variant) = (0, 0, 0, 0, 0);
    let mut bad = Vec::new();
    for (i, p, _, shape) in &a {
        let Some((_, pb, _, sb)) = b.iter().find(|r| bits(r.1.position) == bits(p.position)) else {
            bad.push(format!("particle {i} at {:?} not found after the import", p.position));
            continue;
        };
        pos_ok += 1;
        let axes = |s: &Shape| match *s {
            Shape::Sphere { radius } => DVec3::splat(radius),
            Shape::Ellipsoid { semi_axes } => semi_axes,
            _ => unreachable!("this bed has spheres and ellipsoids"),
        };
        if bits(axes(shape)) == bits(axes(sb)) {
            axes_ok += 1;
        } else {
            bad.push(format!("particle {i}: semi-axes {:?} → {:?}", axes(shape), axes(sb)));
        }
        match shape {
            Shape::Sphere { .. } => sphere_variant += sb.is_sphere() as usize,
            Shape::Ellipsoid { .. } => {
                let (qa, qb) = (p.orientation.to_array(), pb.orientation.to_array());
                if qa.map(f64::to_bits) == qb.map(f64::to_bits) {
                    q_ok += 1;
                } else {
                    if (p.orientation.dot(pb.orientation).abs() - 1.0).abs() < 1e-15 {
                        q_close += 1;
                    }
                    if bad.len() < 10 {
                        bad.push(format!("particle {i}: orientation {qa:?} → {qb:?}"));
                    }
                }
            }
            _ => unreachable!("this bed has spheres and ellipsoids"),
        }
    }
    println!(
        "round trip: {} particles; positions {pos_ok} bitwise, semi-axes {axes_ok} bitwise, ellipsoid orientations {q_ok} \
         of 70 bitwise ({q_close} others equal to 1e-15); spheres imported as Sphere: {sphere_variant} of 10",
        a.len()
    );
    assert!(bad.is_empty(), "round trip not exact:\n{}", bad.join("\n"));
}

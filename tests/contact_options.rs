//! The optional parts of the contact law against analytic values: rolling friction (a rolling
//! sphere decelerates at (5/7) μ_r g) and van der Waals adhesion (the rest overlap balances Hertz
//! against the Hamaker force), and near-pair recording.

use thermobed::scenario::parse;
use thermobed::sim::Simulation;
use thermobed::systems::bodies::spawn_particle;
use thermobed::systems::components::{Pose, Shape, Velocity};
use thermobed::systems::contacts::ContactList;
use thermobed::systems::prelude::{DQuat, DVec3};

const E: f64 = 5e7;
const NU: f64 = 0.3;
const RHO: f64 = 2500.0;

fn scenario(gravity: f64, damping: &str, rolling: f64, vdw: &str, record_gap: f64) -> thermobed::scenario::Scenario {
    let text = format!(
        "Scenario(name: \"t\", domain: (size: (0.2, 0.2, 0.2)), gravity: (0.0, 0.0, {gravity:?}),
         materials: [(name: \"g\", density: {RHO:?}, youngs_modulus: {E:?}, poisson_ratio: {NU:?})],
         contact: (damping: {damping}, friction: 0.5, rolling_friction: {rolling:?}, van_der_waals: {vdw}),
         neighbor: (record_gap: {record_gap:?}),
         phases: [Run(steps: 1)])"
    );
    parse(&text, "t").expect("test scenario parses")
}

/// Spawn a sphere of radius `r` [m] of the test material at `position` with `velocity`.
fn sphere(sim: &mut Simulation, r: f64, position: DVec3, velocity: Velocity) {
    let pose = Pose { position, orientation: DQuat::IDENTITY };
    spawn_particle(&mut sim.world, Shape::Sphere { radius: r }, pose, velocity, 0, RHO, 300.0);
}

fn velocities(sim: &mut Simulation) -> Vec<Velocity> {
    let mut q = sim.world.query::<&Velocity>();
    q.iter(&sim.world).copied().collect()
}

#[test]
fn rolling_friction_decelerates_a_rolling_sphere_at_five_sevenths_mu_r_g() {
    let (r, mu_r, g, v0): (f64, f64, f64, f64) = (1e-3, 0.05, 9.81, 0.05);
    let s = scenario(-g, "Restitution(0.3)", mu_r, "None", 0.0);
    let mut sim = Simulation::new(&s, false);
    // Start resting on the floor at (about) its static overlap, rolling without slip along +x.
    let m = RHO * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let e_star = E / (2.0 * (1.0 - NU * NU));
    let delta = (3.0 * m * g / (4.0 * e_star * r.sqrt())).powf(2.0 / 3.0);
    sphere(
        &mut sim,
        r,
        DVec3::new(0.1, 0.1, r - delta),
        Velocity { linear: DVec3::new(v0, 0.0, 0.0), angular: DVec3::new(0.0, v0 / r, 0.0) },
    );
    let dt = 2e-6;
    sim.set_fixed_step(dt, 2e-4);
    // Let the contact settle in, then measure the deceleration over a window.
    for _ in 0..5000 {
        sim.step().unwrap();
    }
    let v1 = velocities(&mut sim)[0].linear.x;
    let n = 20_000;
    for _ in 0..n {
        sim.step().unwrap();
    }
    let v2 = velocities(&mut sim)[0].linear.x;
    let a = (v1 - v2) / (n as f64 * dt);
    let expected = 5.0 / 7.0 * mu_r * g;
    assert!(v2 > 0.0, "the sphere stopped too early to measure (v = {v2})");
    let rel = (a - expected).abs() / expected;
    assert!(rel < 0.03, "deceleration {a:.5} m/s², expected (5/7) μ_r g = {expected:.5} (rel. error {rel:.2e})");
    // Still rolling without slip.
    let w = velocities(&mut sim)[0].angular.y;
    assert!((w * r - v2).abs() / v2 < 0.01, "ω R = {} vs v = {v2}", w * r);
}

#[test]
fn van_der_waals_adhesion_rest_overlap_balances_hertz() {
    // Two spheres without gravity, held together by van der Waals only: at rest the Hertz force
    // K δ^{3/2} equals the Hamaker force at contact A R*/(6 h_min²).
    let (r, a_h, h_min): (f64, f64, f64) = (1e-4, 1e-19, 4e-10);
    let s = scenario(0.0, "Restitution(0.2)", 0.0, "Some((hamaker: 1e-19, min_gap: 4e-10, cutoff: 1e-6))", 0.0);
    let mut sim = Simulation::new(&s, false);
    for x in [0.1 - r - 2e-8, 0.1 + r + 2e-8] {
        sphere(&mut sim, r, DVec3::new(x, 0.1, 0.1), Velocity::default());
    }
    sim.set_fixed_step(2e-8, 2e-6);
    for _ in 0..200_000 {
        sim.step().unwrap();
    }
    let contacts = sim.world.resource::<ContactList>();
    assert_eq!(contacts.len(), 1, "the two spheres should be one recorded pair");
    let delta = contacts.iter().next().unwrap().overlap();
    let r_eff = r / 2.0;
    let e_star = E / (2.0 * (1.0 - NU * NU));
    let k = 4.0 / 3.0 * e_star * r_eff.sqrt();
    let expected = (a_h * r_eff / (6.0 * h_min * h_min) / k).powf(2.0 / 3.0);
    let rel = (delta - expected).abs() / expected;
    assert!(rel < 0.01, "rest overlap {delta:.4e} m, expected {expected:.4e} m (rel. error {rel:.2e})");
    let v = velocities(&mut sim);
    assert!(v.iter().all(|v| v.linear.length() < 1e-4), "not at rest: {v:?}");
}

#[test]
fn near_pairs_are_recorded_with_their_gap() {
    let r = 1e-3;
    let s = scenario(0.0, "Restitution(0.3)", 0.0, "None", 2e-4);
    let mut sim = Simulation::new(&s, false);
    // Three spheres on a line: gaps 1e-4 (recorded), 3e-4 (beyond the record gap, not recorded).
    for x in [0.05, 0.05 + 2.0 * r + 1e-4, 0.05 + 4.0 * r + 4e-4] {
        sphere(&mut sim, r, DVec3::new(x, 0.1, 0.1), Velocity::default());
    }
    sim.set_fixed_step(1e-6, 5e-4);
    sim.step().unwrap();
    let contacts = sim.world.resource::<ContactList>();
    assert_eq!(contacts.len(), 1, "{:?}", contacts.chunks);
    let c = contacts.iter().next().unwrap();
    assert_eq!((c.i, c.j), (0, 1));
    assert!((c.gap - 1e-4).abs() < 1e-12, "gap {}", c.gap);
    assert!((c.normal - DVec3::X).length() < 1e-12);
    assert_eq!(c.normal_force, 0.0, "no force across a gap without van der Waals");
}

#[test]
fn rolling_friction_stops_a_spinning_sphere_pressed_into_a_corner() {
    // Floor and the x = 0 wall both resist the spin (ω along y is tangential to both). Without
    // sliding friction only rolling friction acts; with two contacts each limited to stopping the
    // spin alone, the spin would flip sign every step for ever instead of coming to rest.
    let text = format!(
        "Scenario(name: \"t\", domain: (size: (0.01, 0.01, 0.01), periodic: (false, true)),
         gravity: (-5.0, 0.0, -9.81),
         materials: [(name: \"g\", density: {RHO:?}, youngs_modulus: {E:?}, poisson_ratio: {NU:?})],
         contact: (damping: Restitution(0.3), friction: 0.0, rolling_friction: 0.1),
         phases: [Run(steps: 1)])"
    );
    let s = parse(&text, "t").unwrap();
    let mut sim = Simulation::new(&s, false);
    let r = 1e-3;
    sphere(&mut sim, r, DVec3::new(r, 0.005, r), Velocity { linear: DVec3::ZERO, angular: DVec3::new(0.0, 2.0, 0.0) });
    sim.set_fixed_step(2e-6, 2e-4);
    for _ in 0..20_000 {
        sim.step().unwrap();
    }
    let mut last = Vec::new();
    for _ in 0..10 {
        sim.step().unwrap();
        last.push(velocities(&mut sim)[0].angular.y);
    }
    let walls = sim.world.resource::<thermobed::systems::contacts::WallContactList>();
    assert_eq!(walls.contacts.iter().filter(|c| c.gap < 0.0).count(), 2, "should touch floor and wall");
    assert!(last.iter().all(|w| w.abs() < 1e-6), "spin did not come to rest: {last:?}");
}

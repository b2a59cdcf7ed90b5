//! Contact mechanics and rigid-body motion against analytic results (PHYSICS.md §1):
//! Hertz contact time and energy conservation, restitution of the damped Hertz contact, the Hertz
//! static overlap, sliding-to-rolling transition, and torque-free motion of an asymmetric body.
//!
//! Every reference value is computed here from the textbook formula; nothing is compared with the
//! crate's own helper functions.

mod common;

use common::*;
use thermobed::sim::Simulation;
use thermobed::systems::bevy_ecs::entity::Entity;
use thermobed::systems::bodies::spawn_particle;
use thermobed::systems::components::{MassProps, Pose, Shape, Velocity};
use thermobed::systems::contacts::{ContactList, WallContactList};
use thermobed::systems::prelude::{DQuat, DVec3};
use thermobed::systems::timestep::SimClock;

const R: f64 = 1e-3;

/// Steps per analytic contact time in the undamped (energy) tests. The leapfrog energy error of a
/// Hertz collision converges as Δt^{5/2} (the force δ^{3/2} is not smooth at first touch): measured
/// |ΔE|/E ≈ 1e-5 at 100 steps, ≈ 2e-6 at 200, ≈ 3e-7 at 400 and ≈ 8e-8 at 800 steps per contact.
/// 400 steps resolves the collision well enough for the 1e-6 target with margin.
const STEPS_PER_CONTACT: f64 = 400.0;

fn spawn_sphere(sim: &mut Simulation, m: &Mat, r: f64, x: DVec3, v: DVec3, w: DVec3) -> Entity {
    spawn_particle(
        &mut sim.world,
        Shape::Sphere { radius: r },
        Pose { position: x, orientation: DQuat::IDENTITY },
        Velocity { linear: v, angular: w },
        0,
        m.density,
        300.0,
    )
}

fn vel(sim: &Simulation, e: Entity) -> Velocity {
    *sim.world.get::<Velocity>(e).unwrap()
}

fn pose(sim: &Simulation, e: Entity) -> Pose {
    *sim.world.get::<Pose>(e).unwrap()
}

/// Time of the positions the contact list of the last step was computed from.
fn contact_time(sim: &Simulation) -> f64 {
    let c = sim.world.resource::<SimClock>();
    c.time - c.dt
}

/// Linear interpolation of the zero crossing between (t0, g0) and (t1, g1).
fn crossing(t0: f64, g0: f64, t1: f64, g1: f64) -> f64 {
    t0 + (t1 - t0) * g0 / (g0 - g1)
}

/// What a measured collision gave.
#[derive(Debug, Default)]
struct Collision {
    /// Contact duration from the interpolated gap crossings [s].
    duration: f64,
    /// Largest sampled overlap [m].
    max_overlap: f64,
    /// Normal relative speed before (approach, > 0) and after (separation, > 0) [m/s].
    v_in: f64,
    v_out: f64,
    /// Kinetic energy before and after [J].
    ke_in: f64,
    ke_out: f64,
    steps: u64,
}

fn kinetic(m: f64, r: f64, v: &Velocity) -> f64 {
    0.5 * m * v.linear.length_squared() + 0.5 * (0.4 * m * r * r) * v.angular.length_squared()
}

/// Track a gap signal `gap(sim)` through one collision: returns (entry, exit) times and max overlap.
fn track(
    sim: &mut Simulation,
    max_steps: u64,
    mut gap: impl FnMut(&Simulation) -> Option<f64>,
) -> (f64, f64, f64, u64) {
    let mut prev: Option<(f64, f64)> = None;
    let (mut t_in, mut t_out) = (f64::NAN, f64::NAN);
    let mut max_ov: f64 = 0.0;
    let mut steps = 0;
    while steps < max_steps {
        sim.step().unwrap();
        steps += 1;
        let t = contact_time(sim);
        let Some(g) = gap(sim) else {
            assert!(t_in.is_nan() || !t_out.is_nan(), "pair left the recorded range while touching");
            continue;
        };
        max_ov = max_ov.max(-g);
        if let Some((t0, g0)) = prev {
            if g0 >= 0.0 && g < 0.0 && t_in.is_nan() {
                t_in = crossing(t0, g0, t, g);
            }
            if g0 < 0.0 && g >= 0.0 && !t_in.is_nan() {
                t_out = crossing(t0, g0, t, g);
            }
        }
        prev = Some((t, g));
        // Run on until the pair is clearly apart (no force) for a few steps.
        if !t_out.is_nan() && g > 0.0 && t - t_out > 20.0 * sim.world.resource::<SimClock>().dt {
            break;
        }
    }
    assert!(
        !t_in.is_nan() && !t_out.is_nan(),
        "collision not completed in {max_steps} steps (entry {t_in}, exit {t_out})"
    );
    (t_in, t_out, max_ov, steps)
}

/// Two equal spheres (radius R) collide head on along an oblique direction, relative speed `v_rel`,
/// no gravity; `steps_per_contact` steps per analytic Hertz contact time.
fn sphere_sphere_collision(damping: &str, v_rel: f64, steps_per_contact: f64) -> Collision {
    let mat = SOFT_GLASS;
    let o = ScenarioOpts {
        gravity: [0.0; 3],
        damping: damping.into(),
        friction: 0.5,
        record_gap: 2e-4,
        ..Default::default()
    };
    let s = parse(&o);
    let m = sphere_mass(R, mat.density);
    let t_c = hertz_time_constant() * hertz_delta_max(0.5 * m, 0.5 * R, e_star_same(&mat), v_rel) / v_rel;
    let dt = t_c / steps_per_contact;
    let mut sim = Simulation::new(&s, false);
    let n = DVec3::new(1.0, 2.0, 2.0) / 3.0;
    let x1 = DVec3::new(0.02, 0.02, 0.02);
    let x2 = x1 + (2.0 * R + 1e-4) * n;
    let a = spawn_sphere(&mut sim, &mat, R, x1, 0.5 * v_rel * n, DVec3::ZERO);
    let b = spawn_sphere(&mut sim, &mat, R, x2, -0.5 * v_rel * n, DVec3::ZERO);
    sim.set_fixed_step(dt, 2e-4);
    let ke_in = kinetic(m, R, &vel(&sim, a)) + kinetic(m, R, &vel(&sim, b));
    let v_in = -(vel(&sim, b).linear - vel(&sim, a).linear).dot(n);
    let (t_in, t_out, max_ov, steps) = track(&mut sim, 100_000, |sim| {
        let cl = sim.world.resource::<ContactList>();
        cl.iter().find(|c| c.i == 0 && c.j == 1).map(|c| c.gap)
    });
    // After separation: the pair is force free.
    let (va, vb) = (vel(&sim, a), vel(&sim, b));
    let n_now = (pose(&sim, b).position - pose(&sim, a).position).normalize();
    Collision {
        duration: t_out - t_in,
        max_overlap: max_ov,
        v_in,
        v_out: (vb.linear - va.linear).dot(n_now),
        ke_in,
        ke_out: kinetic(m, R, &va) + kinetic(m, R, &vb),
        steps,
    }
}

/// A sphere hits the floor at normal speed `v`, no gravity.
fn sphere_wall_collision(damping: &str, v: f64, steps_per_contact: f64) -> Collision {
    let mat = SOFT_GLASS;
    let o = ScenarioOpts { gravity: [0.0; 3], damping: damping.into(), record_gap: 2e-4, ..Default::default() };
    let s = parse(&o);
    let m = sphere_mass(R, mat.density);
    let t_c = hertz_time_constant() * hertz_delta_max(m, R, e_star_same(&mat), v) / v;
    let mut sim = Simulation::new(&s, false);
    let a = spawn_sphere(&mut sim, &mat, R, DVec3::new(0.02, 0.02, R + 1e-4), DVec3::new(0.0, 0.0, -v), DVec3::ZERO);
    sim.set_fixed_step(t_c / steps_per_contact, 2e-4);
    let ke_in = kinetic(m, R, &vel(&sim, a));
    let (t_in, t_out, max_ov, steps) = track(&mut sim, 100_000, |sim| {
        let wl = sim.world.resource::<WallContactList>();
        wl.contacts.iter().find(|c| c.particle == 0 && c.wall == 0).map(|c| c.gap)
    });
    let va = vel(&sim, a);
    Collision {
        duration: t_out - t_in,
        max_overlap: max_ov,
        v_in: v,
        v_out: va.linear.z,
        ke_in,
        ke_out: kinetic(m, R, &va),
        steps,
    }
}

#[test]
fn hertz_time_constant_quadrature() {
    // Sanity of the quadrature against the tabulated 2.9432 (Johnson, Contact Mechanics §11.4).
    let c = hertz_time_constant();
    assert!((c - 2.9432).abs() < 1e-4, "2∫(1−x^5/2)^-1/2 = {c}");
}

/// 1. Undamped head-on collision: Hertz contact time and energy conservation.
#[test]
fn hertz_collision_undamped() {
    let mat = SOFT_GLASS;
    let v_rel = 1.0;
    let m = sphere_mass(R, mat.density);
    let (m_eff, r_eff, e_star) = (0.5 * m, 0.5 * R, e_star_same(&mat));
    let delta_max = hertz_delta_max(m_eff, r_eff, e_star, v_rel);
    let t_c = hertz_time_constant() * delta_max / v_rel;
    let c = sphere_sphere_collision("Coefficient(0.0)", v_rel, STEPS_PER_CONTACT);
    let dur_err = (c.duration - t_c) / t_c;
    let ov_err = (c.max_overlap - delta_max) / delta_max;
    let ke_err = (c.ke_out - c.ke_in) / c.ke_in;
    println!(
        "undamped: t_c measured {:.6e} s, Hertz {:.6e} s (rel. {:+.2e}); max overlap {:.6e} m, Hertz {:.6e} m (rel. {:+.2e}); \
         KE in {:.9e} J out {:.9e} J (rel. {:+.2e}); v_out/v_in {:.8}; {} steps",
        c.duration, t_c, dur_err, c.max_overlap, delta_max, ov_err, c.ke_in, c.ke_out, ke_err, c.v_out / c.v_in, c.steps
    );
    assert!(
        dur_err.abs() < 0.02,
        "contact duration {:.6e} s vs Hertz {t_c:.6e} s ({:+.3}%)",
        c.duration,
        100.0 * dur_err
    );
    assert!(
        ov_err.abs() < 0.02,
        "max overlap {:.6e} m vs Hertz {delta_max:.6e} m ({:+.3}%)",
        c.max_overlap,
        100.0 * ov_err
    );
    assert!(
        ke_err.abs() < 1e-6,
        "kinetic energy not conserved: before {:.12e} J, after {:.12e} J (rel. {ke_err:+.3e})",
        c.ke_in,
        c.ke_out
    );
}

/// 1b. The contact time scales as v^{-1/5}: check at a second speed.
#[test]
fn hertz_collision_undamped_speed_scaling() {
    let mat = SOFT_GLASS;
    let m = sphere_mass(R, mat.density);
    for v_rel in [0.1, 3.0] {
        let t_c = hertz_time_constant() * hertz_delta_max(0.5 * m, 0.5 * R, e_star_same(&mat), v_rel) / v_rel;
        let c = sphere_sphere_collision("Coefficient(0.0)", v_rel, STEPS_PER_CONTACT);
        let err = (c.duration - t_c) / t_c;
        let ke_err = (c.ke_out - c.ke_in) / c.ke_in;
        println!(
            "v_rel {v_rel}: t_c measured {:.6e} s, Hertz {t_c:.6e} s (rel. {err:+.2e}); KE rel. change {ke_err:+.2e}",
            c.duration
        );
        assert!(err.abs() < 0.02, "v_rel {v_rel}: contact duration {:.6e} s vs Hertz {t_c:.6e} s", c.duration);
        assert!(ke_err.abs() < 1e-6, "v_rel {v_rel}: kinetic energy changed by {ke_err:+.3e}");
    }
}

/// 2. Damped collisions: the measured restitution equals the requested one.
#[test]
fn restitution_sphere_sphere() {
    let mut failures = Vec::new();
    for e in [0.1, 0.3, 0.5, 0.7, 0.9] {
        let c = sphere_sphere_collision(&format!("Restitution({e:?})"), 1.0, 200.0);
        let e_meas = c.v_out / c.v_in;
        let err = (e_meas - e) / e;
        println!("sphere-sphere e = {e}: measured {e_meas:.5} (rel. {err:+.3e}), contact {:.4e} s", c.duration);
        if err.abs() >= 0.02 {
            failures.push(format!("e = {e}: measured {e_meas:.5} ({:+.2}%)", 100.0 * err));
        }
    }
    assert!(failures.is_empty(), "restitution off by more than 2%: {}", failures.join("; "));
}

#[test]
fn restitution_sphere_wall() {
    let mut failures = Vec::new();
    for e in [0.1, 0.5, 0.9] {
        let c = sphere_wall_collision(&format!("Restitution({e:?})"), 1.0, 200.0);
        let e_meas = c.v_out / c.v_in;
        let err = (e_meas - e) / e;
        println!("sphere-wall e = {e}: measured {e_meas:.5} (rel. {err:+.3e}), contact {:.4e} s", c.duration);
        if err.abs() >= 0.02 {
            failures.push(format!("e = {e}: measured {e_meas:.5} ({:+.2}%)", 100.0 * err));
        }
    }
    assert!(failures.is_empty(), "wall restitution off by more than 2%: {}", failures.join("; "));
}

/// 1c. Sphere–wall without damping: Hertz contact time with m* = m, R* = R.
#[test]
fn hertz_wall_undamped() {
    let mat = SOFT_GLASS;
    let v = 1.0;
    let m = sphere_mass(R, mat.density);
    let t_c = hertz_time_constant() * hertz_delta_max(m, R, e_star_same(&mat), v) / v;
    let c = sphere_wall_collision("Coefficient(0.0)", v, STEPS_PER_CONTACT);
    let err = (c.duration - t_c) / t_c;
    let ke_err = (c.ke_out - c.ke_in) / c.ke_in;
    println!(
        "wall undamped: t_c {:.6e} s vs Hertz {t_c:.6e} s (rel. {err:+.2e}); KE rel. change {ke_err:+.2e}",
        c.duration
    );
    assert!(err.abs() < 0.02, "wall contact duration {:.6e} s vs Hertz {t_c:.6e} s ({:+.3}%)", c.duration, 100.0 * err);
    assert!(ke_err.abs() < 1e-6, "wall collision changed the kinetic energy by {ke_err:+.3e}");
}

/// 3. A sphere at rest on the floor sits at the Hertz static overlap.
#[test]
fn rest_overlap_on_floor() {
    let mat = SOFT_GLASS;
    let g = 9.81;
    let o = ScenarioOpts { gravity: [0.0, 0.0, -g], damping: "Restitution(0.3)".into(), ..Default::default() };
    let s = parse(&o);
    let m = sphere_mass(R, mat.density);
    let delta = hertz_static_overlap(m * g, R, e_star_same(&mat));
    let mut sim = Simulation::new(&s, false);
    let a = spawn_sphere(&mut sim, &mat, R, DVec3::new(0.02, 0.02, R), DVec3::ZERO, DVec3::ZERO);
    sim.set_fixed_step(2e-6, 2e-4);
    for _ in 0..40_000 {
        sim.step().unwrap();
    }
    let wl = sim.world.resource::<WallContactList>();
    let c = wl.contacts.iter().find(|c| c.particle == 0 && c.wall == 0).expect("the sphere is not touching the floor");
    let measured = -c.gap;
    let from_pose = R - pose(&sim, a).position.z;
    let v = vel(&sim, a).linear.length();
    let err = (measured - delta) / delta;
    println!("rest overlap: measured {measured:.6e} m (pose {from_pose:.6e} m), Hertz {delta:.6e} m (rel. {err:+.2e}), |v| {v:.2e} m/s");
    assert!(v < 1e-6, "the sphere has not come to rest: |v| = {v:e} m/s");
    assert!(err.abs() < 0.01, "rest overlap {measured:.6e} m vs Hertz static {delta:.6e} m ({:+.3}%)", 100.0 * err);
    assert!(
        ((from_pose - delta) / delta).abs() < 0.01,
        "rest overlap from the pose {from_pose:.6e} m vs {delta:.6e} m"
    );
}

/// 4. A sphere launched along the floor without spin ends rolling at v = ωR = 5/7 v0.
#[test]
fn sliding_to_rolling() {
    let mat = SOFT_GLASS;
    let (g, mu, v0) = (9.81, 0.5, 0.2);
    let o = ScenarioOpts {
        gravity: [0.0, 0.0, -g],
        damping: "Restitution(0.5)".into(),
        friction: mu,
        rolling_friction: 0.0,
        ..Default::default()
    };
    let s = parse(&o);
    let m = sphere_mass(R, mat.density);
    let delta = hertz_static_overlap(m * g, R, e_star_same(&mat));
    let mut sim = Simulation::new(&s, false);
    // Start at the static overlap so that it does not bounce.
    let a = spawn_sphere(&mut sim, &mat, R, DVec3::new(0.01, 0.02, R - delta), DVec3::new(v0, 0.0, 0.0), DVec3::ZERO);
    let dt = 2e-6;
    sim.set_fixed_step(dt, 2e-4);
    // Sliding phase: t = 2 v0 / (7 μ g); run three times as long.
    let t_roll = 2.0 * v0 / (7.0 * mu * g);
    let steps = (3.0 * t_roll / dt) as u64;
    let mut t_rolling = f64::NAN;
    for k in 0..steps {
        sim.step().unwrap();
        let v = vel(&sim, a);
        if t_rolling.is_nan() && (v.linear.x - v.angular.y * R).abs() < 1e-3 * v0 {
            t_rolling = (k + 1) as f64 * dt;
        }
    }
    let v = vel(&sim, a);
    let target = 5.0 / 7.0 * v0;
    let (ev, ew) = ((v.linear.x - target) / target, (v.angular.y * R - target) / target);
    println!(
        "rolling: v = {:.6} m/s, ωR = {:.6} m/s, target 5/7 v0 = {target:.6} (rel. {ev:+.2e}, {ew:+.2e}); rolling from t = {t_rolling:.4e} s \
         (analytic {t_roll:.4e} s); v_y {:.2e}, v_z {:.2e}, ω = {:?}",
        v.linear.x,
        v.angular.y * R,
        v.linear.y,
        v.linear.z,
        v.angular
    );
    assert!(ev.abs() < 0.02, "final speed {:.6} m/s vs 5/7 v0 = {target:.6} m/s", v.linear.x);
    assert!(ew.abs() < 0.02, "final ωR {:.6} m/s vs 5/7 v0 = {target:.6} m/s", v.angular.y * R);
    assert!(
        ((t_rolling - t_roll) / t_roll).abs() < 0.05,
        "rolling starts at {t_rolling:.4e} s, Coulomb sliding predicts {t_roll:.4e} s"
    );
}

/// Body-frame Euler equations I ω' = (I ω) × ω, by classic RK4 (the independent reference).
fn euler_rk4(inertia: DVec3, mut w: DVec3, t: f64, n: usize) -> DVec3 {
    let f = |w: DVec3| (inertia * w).cross(w) / inertia;
    let h = t / n as f64;
    for _ in 0..n {
        let k1 = f(w);
        let k2 = f(w + 0.5 * h * k1);
        let k3 = f(w + 0.5 * h * k2);
        let k4 = f(w + h * k3);
        w += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }
    w
}

/// 5. Torque-free tumbling of a triaxial ellipsoid: kinetic energy and world angular momentum are
/// conserved, and the body-frame angular velocity follows Euler's equations.
#[test]
fn torque_free_asymmetric_body() {
    let mat = SOFT_GLASS;
    let o = ScenarioOpts { gravity: [0.0; 3], size: [0.1, 0.1, 0.1], ..Default::default() };
    let s = parse(&o);
    let axes = DVec3::new(1.0e-3, 0.7e-3, 0.4e-3);
    let mass = mat.density * 4.0 / 3.0 * std::f64::consts::PI * axes.x * axes.y * axes.z;
    let inertia = mass / 5.0
        * DVec3::new(
            axes.y * axes.y + axes.z * axes.z,
            axes.x * axes.x + axes.z * axes.z,
            axes.x * axes.x + axes.y * axes.y,
        );
    let q0 = DQuat::from_axis_angle(DVec3::new(1.0, 1.0, 0.3).normalize(), 0.9);
    let wb0 = DVec3::new(20.0, 50.0, 30.0);
    let mut sim = Simulation::new(&s, false);
    let e = spawn_particle(
        &mut sim.world,
        Shape::Ellipsoid { semi_axes: axes },
        Pose { position: DVec3::splat(0.05), orientation: q0 },
        Velocity { linear: DVec3::ZERO, angular: q0 * wb0 },
        0,
        mat.density,
        300.0,
    );
    let mp = *sim.world.get::<MassProps>(e).unwrap();
    assert!(((mp.mass - mass) / mass).abs() < 1e-12, "mass {} vs {mass}", mp.mass);
    assert!(((mp.inertia - inertia) / inertia).abs().max_element() < 1e-12, "inertia {:?} vs {inertia:?}", mp.inertia);
    let dt = 1e-4;
    sim.set_fixed_step(dt, 1e-4);
    let state = |sim: &Simulation| {
        let p = pose(sim, e);
        let w = vel(sim, e).angular;
        let wb = p.orientation.inverse() * w;
        let energy = 0.5 * (inertia * wb).dot(wb);
        let l = p.orientation * (inertia * wb);
        (wb, energy, l)
    };
    let (_, e0, l0) = state(&sim);
    let (mut max_de, mut max_dl, mut min_cos, mut max_dev): (f64, f64, f64, f64) = (0.0, 0.0, 1.0, 0.0);
    let steps = 10_000;
    for k in 1..=steps {
        sim.step().unwrap();
        let (wb, en, l) = state(&sim);
        max_de = max_de.max(((en - e0) / e0).abs());
        max_dl = max_dl.max((l - l0).length() / l0.length());
        min_cos = min_cos.min(wb.normalize().dot(wb0.normalize()));
        if k % 1000 == 0 {
            let reference = euler_rk4(inertia, wb0, k as f64 * dt, 20 * k);
            max_dev = max_dev.max((wb - reference).length() / wb0.length());
        }
    }
    let p = pose(&sim, e);
    println!(
        "torque-free: max |ΔE|/E {max_de:.2e}, max |ΔL|/|L| {max_dl:.2e}, smallest cos(ω_b, ω_b0) {min_cos:.3}, \
         max deviation from RK4 Euler {max_dev:.2e}, centre moved {:.1e} m",
        (p.position - DVec3::splat(0.05)).length()
    );
    assert!(
        min_cos < 0.0,
        "the body does not tumble (body-frame ω stayed within {:.0}° of its start)",
        min_cos.acos().to_degrees()
    );
    assert!(max_de < 1e-6, "kinetic energy drifts by {max_de:.3e}");
    assert!(max_dl < 1e-6, "world angular momentum drifts by {max_dl:.3e}");
    assert!(max_dev < 1e-2, "body-frame ω departs from Euler's equations by {max_dev:.3e} of |ω|");
    assert!((p.position - DVec3::splat(0.05)).length() < 1e-15, "the free body moved");
}

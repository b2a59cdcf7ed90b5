//! Ellipsoid mechanics against the sphere path and analytic results (PHYSICS.md §1–§2): the sphere
//! limit to round-off, the stable resting orientation of spheroids with the Hertz static overlap of
//! the curvature radius at the lowest point, the torque of an off-centre normal force (a prolate
//! spheroid dropped tip first), and energy conservation of an undamped off-centre collision of two
//! randomly oriented ellipsoids.
//!
//! Reference values (curvature radii, masses, inertia, Hertz overlaps, contact times) are derived
//! here from the textbook formulas, never taken from the crate.

mod common;

use common::*;
use thermobed::scenario::Scenario;
use thermobed::sim::Simulation;
use thermobed::systems::bevy_ecs::entity::Entity;
use thermobed::systems::components::{Accumulators, MassProps, Pose, Shape, Velocity};
use thermobed::systems::contacts::{ContactList, WallContactList};
use thermobed::systems::material::MaterialTable;
use thermobed::systems::prelude::{DQuat, DVec3};

/// Equivalent-volume radius of every body here [m].
const R: f64 = 1e-3;

/// Semi-axes (a, b, b) of a spheroid of equivalent radius `r` and aspect ratio α = a/b (symmetry
/// axis body x).
fn spheroid(r: f64, alpha: f64) -> DVec3 {
    let b = r * alpha.powf(-1.0 / 3.0);
    DVec3::new(alpha * b, b, b)
}

fn spawn(sim: &mut Simulation, shape: Shape, x: DVec3, q: DQuat, v: DVec3, w: DVec3) -> Entity {
    spawn_body(sim, shape, SOFT_GLASS.density, x, q, v, w)
}

fn vel(sim: &Simulation, e: Entity) -> Velocity {
    *sim.world.get::<Velocity>(e).unwrap()
}

fn pose(sim: &Simulation, e: Entity) -> Pose {
    *sim.world.get::<Pose>(e).unwrap()
}

/// Mass and body-frame principal moments of a homogeneous ellipsoid, from first principles.
fn ellipsoid_mass(s: DVec3, rho: f64) -> (f64, DVec3) {
    let m = rho * 4.0 / 3.0 * std::f64::consts::PI * s.x * s.y * s.z;
    (m, m / 5.0 * DVec3::new(s.y * s.y + s.z * s.z, s.x * s.x + s.z * s.z, s.x * s.x + s.y * s.y))
}

/// Kinetic energy, translation + rotation (½ ω_bᵀ I ω_b in the body frame) [J].
fn kinetic(m: f64, inertia: DVec3, p: &Pose, v: &Velocity) -> (f64, f64) {
    let wb = p.orientation.inverse() * v.angular;
    (0.5 * m * v.linear.length_squared(), 0.5 * (inertia * wb).dot(wb))
}

/// Angular momentum about the origin: x × m v + R I ω_b [kg m²/s].
fn angular_momentum(m: f64, inertia: DVec3, p: &Pose, v: &Velocity) -> DVec3 {
    let wb = p.orientation.inverse() * v.angular;
    p.position.cross(m * v.linear) + p.orientation * (inertia * wb)
}

/// A scenario for hand-built worlds; `walls_x` closes the x axis with two walls.
fn scene(o: &ScenarioOpts, walls_x: bool) -> Scenario {
    let mut text = scenario_text(o);
    if walls_x {
        text = text.replace("periodic: (true, true)", "periodic: (false, true)");
    }
    thermobed::scenario::parse(&text, &o.name).unwrap_or_else(|e| panic!("scenario does not parse: {e}\n{text}"))
}

// ---------------------------------------------------------------------------------------------
// 1. The sphere limit.

/// Everything the comparison looks at, per particle and per contact, in a fixed order:
/// (quantity, label, value).
fn state_vector(sim: &mut Simulation) -> Vec<(&'static str, String, f64)> {
    let mut out = Vec::new();
    let mut q = sim.world.query::<(&thermobed::systems::components::ParticleIndex, &Pose, &Velocity, &Accumulators)>();
    let mut rows: Vec<_> = q.iter(&sim.world).map(|(i, p, v, a)| (i.0, *p, *v, *a)).collect();
    rows.sort_by_key(|r| r.0);
    for (i, p, v, a) in rows {
        for (name, x) in [
            ("position", p.position),
            ("velocity", v.linear),
            ("angular velocity", v.angular),
            ("force", a.force),
            ("torque", a.torque),
        ] {
            for (k, c) in x.to_array().into_iter().enumerate() {
                out.push((name, format!("particle {i} {name}[{k}]"), c));
            }
        }
        for (k, c) in p.orientation.to_array().into_iter().enumerate() {
            out.push(("orientation", format!("particle {i} orientation[{k}]"), c));
        }
    }
    let cl = sim.world.resource::<ContactList>();
    // (The record's normal force is a single-precision copy for output; the forces themselves are
    // compared in full precision through the particles' accumulators above.)
    let mut pairs: Vec<_> = cl.iter().map(|c| (c.i, c.j, c.gap, c.r_eff, c.lever_i)).collect();
    pairs.sort_by_key(|p| (p.0, p.1));
    for (i, j, gap, r_eff, lever) in pairs {
        out.push(("gap", format!("pair ({i},{j}) gap"), gap));
        out.push(("r_eff", format!("pair ({i},{j}) r_eff"), r_eff));
        for (k, c) in lever.to_array().into_iter().enumerate() {
            out.push(("lever", format!("pair ({i},{j}) lever[{k}]"), c));
        }
    }
    let wl = sim.world.resource::<WallContactList>();
    for c in &wl.contacts {
        let (p, w) = (c.particle, c.wall);
        out.push(("gap", format!("wall ({p},{w}) gap"), c.gap));
        out.push(("r_eff", format!("wall ({p},{w}) r_eff"), c.r_eff));
        out.push(("normal force", format!("wall ({p},{w}) normal force"), c.normal_force));
        for (k, x) in c.force.to_array().into_iter().enumerate() {
            out.push(("force", format!("wall ({p},{w}) force[{k}]"), x));
        }
        for (k, x) in c.lever.to_array().into_iter().enumerate() {
            out.push(("lever", format!("wall ({p},{w}) lever[{k}]"), x));
        }
    }
    out
}

/// Largest difference between two state vectors, each value relative to the largest magnitude of
/// its quantity seen so far in the run (`scale`, updated here; so that a force that is zero up to
/// 1e-21 N does not count as 100% off): (difference, label, values), and the number of values that are not bitwise equal.
fn compare(
    sa: &[(&'static str, String, f64)],
    sb: &[(&'static str, String, f64)],
    scale: &mut std::collections::HashMap<&'static str, f64>,
) -> (f64, String, usize) {
    assert_eq!(
        sa.iter().map(|x| &x.1).collect::<Vec<_>>(),
        sb.iter().map(|x| &x.1).collect::<Vec<_>>(),
        "the two runs record different contacts"
    );
    for (q, _, x) in sa.iter().chain(sb) {
        let s = scale.entry(*q).or_insert(0.0);
        *s = s.max(x.abs());
    }
    let (mut worst, mut label, mut bits) = (0.0f64, String::new(), 0);
    for ((q, name, x), (_, _, y)) in sa.iter().zip(sb) {
        bits += (x.to_bits() != y.to_bits()) as usize;
        let d = (x - y).abs() / scale[q].max(1e-300);
        if d > worst {
            worst = d;
            label = format!("{name}: sphere {x:e}, ellipsoid {y:e}");
        }
    }
    (worst, label, bits)
}

/// An ellipsoid with a = b = c gives the sphere path's positions, velocities, forces, torques and
/// gaps: the same scene (particles in contact with each other, with the floor and a side wall;
/// friction, rolling friction, initial spins, two radii) built once with `Shape::Sphere` and once
/// with `Shape::Ellipsoid { semi_axes: splat(r) }`.
///
/// Three checks: (1) the mass properties agree bitwise; (2) from the same state, one step of each
/// path gives the same forces, torques, gaps, levers and radii to round-off (1e-15 of each
/// quantity's scale); (3) over 4,000 steps the trajectories stay together (round-off amplified by
/// the contacts: 1e-9 of each quantity's scale).
#[test]
fn sphere_limit_matches_sphere_path() {
    let o = ScenarioOpts {
        name: "sphere-limit".into(),
        size: [0.012, 0.012, 0.02],
        lid: true,
        damping: "Restitution(0.5)".into(),
        friction: 0.5,
        rolling_friction: 0.05,
        record_gap: 1e-4,
        ..Default::default()
    };
    let s = scene(&o, true);
    let mm = 1e-3;
    let r1 = 0.8 * R;
    // (radius, position, velocity, spin): 0 and 1 on the floor and touching; 2 resting on 0; 3
    // pressed into the side wall x = 0 and touching 4; everything spinning or sliding.
    let bodies: Vec<(f64, DVec3, DVec3, DVec3)> = vec![
        (R, DVec3::new(4.0, 6.0, 0.999) * mm, DVec3::new(0.05, 0.0, 0.0), DVec3::new(0.0, 30.0, 5.0)),
        (r1, DVec3::new(5.785, 6.0, 0.7995) * mm, DVec3::new(-0.1, 0.02, 0.0), DVec3::ZERO),
        (R, DVec3::new(4.9, 6.0, 2.7765) * mm, DVec3::new(0.0, 0.0, -0.05), DVec3::new(40.0, 0.0, 0.0)),
        (r1, DVec3::new(0.7995, 3.0, 4.0) * mm, DVec3::new(-0.05, 0.0, 0.0), DVec3::new(0.0, 0.0, -20.0)),
        (R, DVec3::new(2.598, 3.03, 4.0) * mm, DVec3::new(0.03, 0.01, 0.0), DVec3::new(-10.0, 15.0, 0.0)),
    ];
    let orient = |k: usize| DQuat::from_axis_angle(DVec3::new(1.0, k as f64, 2.0).normalize(), 0.7 + k as f64);
    let build = |ellipsoid: bool| {
        let mut sim = Simulation::new(&s, false);
        let mut ents = Vec::new();
        for (k, &(r, x, v, w)) in bodies.iter().enumerate() {
            let shape =
                if ellipsoid { Shape::Ellipsoid { semi_axes: DVec3::splat(r) } } else { Shape::Sphere { radius: r } };
            ents.push(spawn(&mut sim, shape, x, orient(k), v, w));
        }
        sim.set_fixed_step(5e-7, 2e-4);
        (sim, ents)
    };
    let ((mut a, ea), (mut b, eb)) = (build(false), build(true));
    // (1) Mass properties.
    let mut mass_diffs = Vec::new();
    for (k, (x, y)) in ea.iter().zip(&eb).enumerate() {
        let (ma, mb) = (*a.world.get::<MassProps>(*x).unwrap(), *b.world.get::<MassProps>(*y).unwrap());
        let rel =
            ((ma.mass - mb.mass) / ma.mass).abs().max(((ma.inertia - mb.inertia) / ma.inertia).abs().max_element());
        assert!(rel <= 1e-15, "particle {k}: mass properties differ by {rel:e}: {ma:?} vs {mb:?}");
        if ma != mb {
            mass_diffs.push(format!(
                "particle {k}: sphere m {:e} I {:e}, ellipsoid m {:e} I {:?}",
                ma.mass, ma.inertia.x, mb.mass, mb.inertia
            ));
        }
    }
    // (2) One step from the same state, repeated along the sphere trajectory: copy the sphere run's
    // poses and velocities into the ellipsoid world, step both once, compare.
    // (3) Free-running trajectories.
    let (mut c, ec) = build(true);
    let (mut scale_one, mut scale_traj) = (Default::default(), Default::default());
    let steps = 4000;
    let (mut one_step, mut one_label, mut one_bits) = (0.0f64, String::new(), 0usize);
    let (mut traj, mut traj_label, mut traj_bits) = (0.0f64, String::new(), 0usize);
    let mut compared = 0;
    let (mut max_pairs, mut max_walls) = (0usize, 0usize);
    for step in 1..=steps {
        // Same state in c as in a (c's history of tangential displacements follows its own steps;
        // it starts equal and the paths share the contact law, so it stays equal to round-off).
        for (x, y) in ea.iter().zip(&ec) {
            let (p, v) = (pose(&a, *x), vel(&a, *x));
            *c.world.get_mut::<Pose>(*y).unwrap() = p;
            *c.world.get_mut::<Velocity>(*y).unwrap() = v;
        }
        a.step().unwrap();
        b.step().unwrap();
        c.step().unwrap();
        let (sa, sb, sc) = (state_vector(&mut a), state_vector(&mut b), state_vector(&mut c));
        let (d, l, n) = compare(&sa, &sc, &mut scale_one);
        if d > one_step {
            (one_step, one_label) = (d, format!("step {step}: {l}"));
        }
        one_bits += n;
        let (d, l, n) = compare(&sa, &sb, &mut scale_traj);
        if d > traj {
            (traj, traj_label) = (d, format!("step {step}: {l}"));
        }
        traj_bits += n;
        compared += sa.len();
        max_pairs = max_pairs.max(a.world.resource::<ContactList>().touching());
        max_walls =
            max_walls.max(a.world.resource::<WallContactList>().contacts.iter().filter(|c| c.gap < 0.0).count());
    }
    println!(
        "sphere limit: {steps} steps, {compared} values per run, up to {max_pairs} touching pairs and {max_walls} touching \
        wall contacts; mass properties: {}; one step from the same state: largest difference {one_step:.2e} of scale \
        ({one_label}), {one_bits} values not bitwise equal; free trajectories: largest {traj:.2e} ({traj_label}), \
        {traj_bits} not bitwise equal",
        if mass_diffs.is_empty() { "bitwise equal".to_string() } else { mass_diffs.join("; ") }
    );
    assert!(
        max_pairs >= 3 && max_walls >= 3,
        "the scene does not exercise contacts: {max_pairs} pairs, {max_walls} walls"
    );
    assert!(
        one_step <= 1e-15,
        "one step of the ellipsoid path departs from the sphere path: {one_label} ({one_step:.3e})"
    );
    assert!(traj <= 1e-9, "the ellipsoid trajectory departs from the sphere's: {traj_label} ({traj:.3e})");
}

// ---------------------------------------------------------------------------------------------
// 2. Resting orientation and Hertz static overlap.

/// A spheroid released tilted just above the floor; returns (final pose, velocity, the wall
/// contact's overlap and r_eff, steps run).
fn settle_on_floor(alpha: f64, q0: DQuat, steps: u64) -> (Pose, Velocity, f64, f64, f64) {
    let o = ScenarioOpts {
        name: format!("rest-{alpha}"),
        damping: "Restitution(0.2)".into(),
        friction: 0.5,
        // Rocking and rolling on a contact that does not slip dissipate almost nothing; a little
        // rolling resistance stops them. It can hold a residual tilt of at most about
        // μ_r R_e / (ρ_meridian − centre height) ≈ 0.7 μ_r (prolate) or 1.3 μ_r (oblate) rad: 0.014 and 0.027 rad here.
        rolling_friction: 0.02,
        ..Default::default()
    };
    let s = scene(&o, false);
    let axes = spheroid(R, alpha);
    let mut sim = Simulation::new(&s, false);
    // Lowest point 0.05 R above the floor.
    let h = ((q0.inverse() * DVec3::Z) * axes).length();
    let e = spawn(
        &mut sim,
        Shape::Ellipsoid { semi_axes: axes },
        DVec3::new(0.02, 0.02, h + 0.05 * R),
        q0,
        DVec3::ZERO,
        DVec3::ZERO,
    );
    sim.set_fixed_step(2e-6, 2e-4);
    // Until at rest (checked every 1,000 steps), at most `steps`.
    for k in 1..=steps {
        sim.step().unwrap();
        if k % 1000 == 0 {
            let v = vel(&sim, e);
            if v.linear.length() < 1e-7 && v.angular.length() < 1e-4 {
                break;
            }
        }
    }
    let wl = sim.world.resource::<WallContactList>();
    let c = wl.contacts.iter().find(|c| c.particle == 0 && c.wall == 0).expect("the spheroid is not on the floor");
    let e_star = sim.world.resource::<MaterialTable>().wall(0).e_star;
    (pose(&sim, e), vel(&sim, e), -c.gap, c.r_eff, e_star)
}

fn check_rest(alpha: f64, tilt_deg: f64) {
    let axes = spheroid(R, alpha);
    let (a, b) = (axes.x, axes.y);
    // Stable orientation: the lowest point where the centre is lowest. Prolate: on the equator
    // (symmetry axis horizontal), principal radii a²/b (meridian) and b (parallel): R_e = a.
    // Oblate: the pole (symmetry axis vertical), both radii b²/a: R_e = b²/a.
    let r_e = if alpha > 1.0 { a } else { b * b / a };
    let e_star = e_star_same(&SOFT_GLASS);
    let (m, _) = ellipsoid_mass(axes, SOFT_GLASS.density);
    let g = 9.81;
    let delta = hertz_static_overlap(m * g, r_e, e_star);
    // Start: the symmetry axis tilted out of its stable orientation by tilt_deg (prolate: from the
    // horizontal x axis toward z; oblate: from vertical).
    let base = if alpha > 1.0 { DQuat::IDENTITY } else { DQuat::from_rotation_y(-std::f64::consts::FRAC_PI_2) };
    let q0 = DQuat::from_rotation_y(-tilt_deg.to_radians()) * base;
    let u0 = q0 * DVec3::X;
    let start = std::time::Instant::now();
    let (p, v, overlap, r_eff, e_star_table) = settle_on_floor(alpha, q0, 400_000);
    // At most 0.8 s of simulated time.
    let u = p.orientation * DVec3::X;
    let err = (overlap - delta) / delta;
    // From the pose: the half-height (support distance along z) minus the centre height.
    let pose_overlap = ((p.orientation.inverse() * DVec3::Z) * axes).length() - p.position.z;
    println!(
        "rest α = {alpha}: start axis·z {:.4}, final axis·z {:.3e}; overlap {overlap:.6e} m (from the centre height \
         {pose_overlap:.6e} m), Hertz static with R_e = {r_e:.6e} m: {delta:.6e} m (rel. {err:+.2e}); wall r_eff \
         {r_eff:.6e} m; |v| {:.2e} m/s, |ω| {:.2e} rad/s; {:.1} s",
        u0.z,
        u.z,
        v.linear.length(),
        v.angular.length(),
        start.elapsed().as_secs_f64()
    );
    assert!((e_star_table - e_star).abs() < 1e-9 * e_star, "wall E* {e_star_table} vs {e_star}");
    if alpha > 1.0 {
        assert!(u.z.abs() < 0.02, "prolate α = {alpha}: the long axis is not horizontal (axis·z = {})", u.z);
    } else {
        assert!(u.z.abs() > 0.999, "oblate α = {alpha}: the symmetry axis is not vertical (axis·z = {})", u.z);
    }
    assert!(v.linear.length() < 1e-5 && v.angular.length() < 1e-2, "not at rest: v {:?}, ω {:?}", v.linear, v.angular);
    assert!(((r_eff - r_e) / r_e).abs() < 0.01, "wall contact r_eff {r_eff:e} vs the curvature radius {r_e:e}");
    assert!(err.abs() < 0.02, "rest overlap {overlap:.6e} m vs Hertz static {delta:.6e} m ({:+.3}%)", 100.0 * err);
    assert!(
        ((pose_overlap - delta) / delta).abs() < 0.02,
        "overlap from the pose {pose_overlap:.6e} m vs {delta:.6e} m"
    );
}

/// A prolate spheroid (α = 2) released tilted settles with its long axis horizontal, at the Hertz
/// static overlap of R_e = a.
#[test]
fn prolate_rests_on_its_side() {
    check_rest(2.0, 20.0);
}

/// An oblate spheroid (α = 0.5) released tilted settles flat (symmetry axis vertical), at the Hertz
/// static overlap of R_e = b²/a.
#[test]
fn oblate_rests_flat() {
    check_rest(0.5, 20.0);
}

// ---------------------------------------------------------------------------------------------
// 3. Tip-first drop: the off-centre normal force turns the body.

/// A prolate spheroid (α = 2) falls tip first onto the floor, its axis `tilt_deg` off vertical;
/// friction off so the normal force is the only contact force. Returns (largest |ω| before the first
/// contact, ω_y after the bounce, the lever's x at first contact).
fn tip_drop(tilt_deg: f64) -> (f64, DVec3, f64) {
    let o = ScenarioOpts {
        name: "tip".into(),
        gravity: [0.0; 3],
        damping: "Restitution(0.5)".into(),
        friction: 0.0,
        ..Default::default()
    };
    let s = scene(&o, false);
    let axes = spheroid(R, 2.0);
    // Body x (the symmetry axis) to world z, then tilted about y toward +x at the top.
    let q = DQuat::from_rotation_y(tilt_deg.to_radians()) * DQuat::from_rotation_arc(DVec3::X, DVec3::Z);
    let h = ((q.inverse() * DVec3::Z) * axes).length();
    let mut sim = Simulation::new(&s, false);
    let e = spawn(
        &mut sim,
        Shape::Ellipsoid { semi_axes: axes },
        DVec3::new(0.02, 0.02, h + 1e-4),
        q,
        DVec3::new(0.0, 0.0, -0.5),
        DVec3::ZERO,
    );
    sim.set_fixed_step(2e-7, 2e-4);
    let (mut w_before, mut lever_x, mut touched, mut left) = (0.0f64, f64::NAN, false, 0);
    for _ in 0..40_000 {
        sim.step().unwrap();
        let wl = sim.world.resource::<WallContactList>();
        let c = wl.contacts.iter().find(|c| c.wall == 0 && c.gap < 0.0).copied();
        match c {
            Some(c) if !touched => {
                touched = true;
                lever_x = c.lever.x;
            }
            Some(_) => {}
            None if !touched => w_before = w_before.max(vel(&sim, e).angular.length()),
            None => {
                left += 1;
                if left > 100 {
                    break;
                }
            }
        }
    }
    assert!(touched && left > 100, "the spheroid did not hit the floor and leave it (touched {touched})");
    (w_before, vel(&sim, e).angular, lever_x)
}

#[test]
fn tip_first_drop_turns_the_body() {
    let (w0, w, lever_x) = tip_drop(5.0);
    let (w0_v, w_v, lever_x_v) = tip_drop(0.0);
    // Analytic sign: the axis tilted toward +x at the top puts the lowest point at x < 0 (for a
    // prolate the point with normal −z lies between the tip and the lower side), the upward force
    // there gives a torque +y: the body turns further over.
    let axes = spheroid(R, 2.0);
    let t = 5f64.to_radians();
    let (a2, b2) = (axes.x * axes.x, axes.y * axes.y);
    let h = (a2 * t.cos().powi(2) + b2 * t.sin().powi(2)).sqrt();
    let x_contact = -(a2 - b2) * t.sin() * t.cos() / h;
    println!(
        "tip drop: tilted 5°: |ω| before contact {w0:.2e}, after {:?} rad/s, lever x at first contact {lever_x:.4e} m \
         (analytic {x_contact:.4e} m); vertical: |ω| before {w0_v:.2e}, after {:.2e} rad/s, lever x {lever_x_v:.2e} m",
        w.to_array(),
        w_v.length()
    );
    assert_eq!(w0, 0.0, "the free fall turned the body");
    assert!(((lever_x - x_contact) / x_contact).abs() < 0.02, "contact point x {lever_x:e} vs analytic {x_contact:e}");
    assert!(w.y > 10.0, "the off-centre impact does not turn the body over (ω = {w:?} rad/s)");
    assert!(w.x.abs() < 1e-6 * w.y && w.z.abs() < 1e-6 * w.y, "rotation outside the plane of tilt: ω = {w:?}");
    assert!(w_v.length() < 1e-6 * w.y, "an axial impact turned the body: |ω| = {:e} rad/s", w_v.length());
}

// ---------------------------------------------------------------------------------------------
// 4. Undamped ellipsoid–ellipsoid collision conserves energy.

/// What an undamped ellipsoid collision gave.
struct EllCollision {
    /// Relative change of the kinetic energy (translation + rotation) over the collision.
    energy: f64,
    /// |ΔL|/|L| and |Δp|/(m v).
    angular_momentum: f64,
    momentum: f64,
    /// Share of the final kinetic energy in rotation.
    rotation_share: f64,
    /// Range of the contact's r_eff while touching [m].
    r_eff: [f64; 2],
}

/// A prolate spheroid and a triaxial ellipsoid, fixed "random" orientations, meeting off centre
/// without damping or friction; `r_eff_cap` overrides the scenario's cap of the effective radius.
fn ellipsoid_collision(label: &str, r_eff_cap: Option<f64>, steps_per_contact: f64) -> EllCollision {
    let qi = DQuat::from_axis_angle(DVec3::new(0.3, -0.8, 0.5).normalize(), 1.1);
    let qj = DQuat::from_axis_angle(DVec3::new(-0.6, 0.2, 0.9).normalize(), 2.3);
    ellipsoid_collision_with(label, r_eff_cap, steps_per_contact, qi, qj, DVec3::new(3.0e-3, 0.8e-3, 0.3e-3), 0.5)
}

/// The collision of [`ellipsoid_collision`] with given orientations, offset x_j − x_i and closing speed.
fn ellipsoid_collision_with(
    label: &str,
    r_eff_cap: Option<f64>,
    steps_per_contact: f64,
    qi: DQuat,
    qj: DQuat,
    offset: DVec3,
    v_rel: f64,
) -> EllCollision {
    let mat = SOFT_GLASS;
    let o = ScenarioOpts {
        name: "ell-energy".into(),
        gravity: [0.0; 3],
        size: [0.05, 0.05, 0.05],
        damping: "Coefficient(0.0)".into(),
        friction: 0.0,
        record_gap: 5e-4,
        ..Default::default()
    };
    let mut s = scene(&o, false);
    if let Some(c) = r_eff_cap {
        s.contact.r_eff_cap = c;
    }
    let ax_i = spheroid(R, 2.0);
    let ax_j = DVec3::new(1.25e-3, 1.0e-3, 0.8e-3);
    let (mi, ii) = ellipsoid_mass(ax_i, mat.density);
    let (mj, ij) = ellipsoid_mass(ax_j, mat.density);
    // Contact time of the equivalent spheres; the curvature radii here are within a factor of ~3
    // of R and t_c ∝ R*^(−1/5): 2,000 steps of it is ≥ 1,000 steps of any real contact time.
    let m_eff = mi * mj / (mi + mj);
    let t_c = hertz_time_constant() * hertz_delta_max(m_eff, 0.5 * R, e_star_same(&mat), v_rel) / v_rel;
    let dt = t_c / steps_per_contact;
    let mut sim = Simulation::new(&s, false);
    let xi = DVec3::new(0.02, 0.025, 0.025);
    let xj = xi + offset;
    let a =
        spawn(&mut sim, Shape::Ellipsoid { semi_axes: ax_i }, xi, qi, DVec3::new(0.5 * v_rel, 0.0, 0.0), DVec3::ZERO);
    let b =
        spawn(&mut sim, Shape::Ellipsoid { semi_axes: ax_j }, xj, qj, DVec3::new(-0.5 * v_rel, 0.0, 0.0), DVec3::ZERO);
    sim.set_fixed_step(dt, 2e-4);
    let mp = *sim.world.get::<MassProps>(b).unwrap();
    assert!(((mp.mass - mj) / mj).abs() < 1e-12 && ((mp.inertia - ij) / ij).abs().max_element() < 1e-12);
    let energy = |sim: &Simulation| {
        let (ta, ra) = kinetic(mi, ii, &pose(sim, a), &vel(sim, a));
        let (tb, rb) = kinetic(mj, ij, &pose(sim, b), &vel(sim, b));
        (ta + tb, ra + rb)
    };
    let momentum = |sim: &Simulation| {
        let (pa, va, pb, vb) = (pose(sim, a), vel(sim, a), pose(sim, b), vel(sim, b));
        (mi * va.linear + mj * vb.linear, angular_momentum(mi, ii, &pa, &va) + angular_momentum(mj, ij, &pb, &vb))
    };
    let (t0, r0) = energy(&sim);
    let e0 = t0 + r0;
    let (p0, l0) = momentum(&sim);
    let (mut touched, mut apart_steps, mut steps, mut max_ov, mut min_e) = (0u64, 0u64, 0u64, 0.0f64, f64::INFINITY);
    let mut r_eff = [f64::INFINITY, 0.0f64];
    let start = std::time::Instant::now();
    while steps < 2_000_000 {
        sim.step().unwrap();
        steps += 1;
        let cl = sim.world.resource::<ContactList>();
        let gap = cl.iter().find(|c| c.i == 0 && c.j == 1).map(|c| (c.gap, c.r_eff));
        match gap {
            Some((g, r)) if g < 0.0 => {
                touched += 1;
                r_eff = [r_eff[0].min(r), r_eff[1].max(r)];
                max_ov = max_ov.max(-g);
                let (t, r) = energy(&sim);
                min_e = min_e.min(t + r);
            }
            _ if touched > 0 => {
                apart_steps += 1;
                if apart_steps > 50 {
                    break;
                }
            }
            _ => {}
        }
    }
    let (t1, r1) = energy(&sim);
    let e1 = t1 + r1;
    let (p1, l1) = momentum(&sim);
    let np = *sim.world.resource::<thermobed::systems::narrowphase::NarrowphaseStats>();
    let err = (e1 - e0) / e0;
    let dl = (l1 - l0).length() / l0.length();
    let dp = (p1 - p0).length() / (mi + mj) / v_rel;
    println!(
        "undamped ellipsoid collision ({label}): {touched} steps in contact ({:.2} of the sphere estimate {t_c:.3e} s), max \
         overlap {max_ov:.3e} m; KE before {e0:.9e} J (rotation {r0:.1e}), after {e1:.9e} J (rotation {r1:.3e} J, \
         {:.1}%), lowest during contact {min_e:.3e} J; r_eff {:.4e}..{:.4e} m; rel. change {err:+.2e}; |ΔL|/|L| {dl:.2e}, |Δp|/(m v) {dp:.2e}; \
         narrowphase: {} solves, {} fallbacks, {:.2} iterations/solve; {steps} steps in {:.1} s",
        touched as f64 * dt / t_c,
        100.0 * r1 / e1,
        r_eff[0],
        r_eff[1],
        np.solves,
        np.fallbacks,
        np.iterations as f64 / np.solves.max(1) as f64,
        start.elapsed().as_secs_f64()
    );
    assert!(touched > 200 && apart_steps > 50, "no complete collision ({touched} steps in contact)");
    EllCollision { energy: err, angular_momentum: dl, momentum: dp, rotation_share: r1 / e1, r_eff }
}

/// Momentum and angular momentum are conserved to round-off, a good share of the energy goes into
/// rotation, and the kinetic energy after separation recovers the initial within 1e-4, with the
/// default (curvature-based, capped at 10 R_eq) effective radius. 2,000 steps per contact time.
/// With R* re-taken from the curvatures every step this collision gained 1.5e-3 (R* varies by ~1%
/// over the contact and F = (4/3)E*√R*(q)δ^{3/2} is then not a gradient); the narrowphase now holds
/// R* over the contact patch (see `thermobed_systems::narrowphase`).
#[test]
fn undamped_ellipsoid_collision_conserves_energy() {
    let c = ellipsoid_collision("curvature r_eff", None, 2000.0);
    assert!(c.rotation_share > 0.01, "the off-centre impact put almost no energy into rotation");
    assert!(c.angular_momentum < 1e-9, "angular momentum not conserved: |ΔL|/|L| = {:.3e}", c.angular_momentum);
    assert!(c.momentum < 1e-12, "linear momentum not conserved: {:.3e}", c.momentum);
    assert!(
        c.energy.abs() < 1e-4,
        "kinetic energy not recovered: relative change {:+.3e} (r_eff varied over {:.4e}..{:.4e} m during the contact)",
        c.energy,
        c.r_eff[0],
        c.r_eff[1]
    );
}

/// More undamped collisions, not chosen by hand: seeded random orientations of both bodies, random
/// off-centre offsets across the line of approach (up to 1.2 mm) and closing speeds 0.1–2 m/s. Each
/// recovers its kinetic energy within 1e-4.
#[test]
fn undamped_ellipsoid_collisions_random_conserve_energy() {
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut u = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let quat = |u: &mut dyn FnMut() -> f64| {
        let axis = DVec3::new(u() - 0.5, u() - 0.5, u() - 0.5);
        DQuat::from_axis_angle(axis.try_normalize().unwrap_or(DVec3::Z), std::f64::consts::TAU * u())
    };
    let mut worst = 0.0f64;
    let mut failed = Vec::new();
    for case in 0..10 {
        let qi = quat(&mut u);
        let qj = quat(&mut u);
        let offset = DVec3::new(3.2e-3, 2.4e-3 * (u() - 0.5), 2.4e-3 * (u() - 0.5));
        let v = 0.1 + 1.9 * u();
        let c = ellipsoid_collision_with(&format!("random case {case}, v {v:.2} m/s"), None, 1500.0, qi, qj, offset, v);
        assert!(c.momentum < 1e-12, "case {case}: linear momentum not conserved: {:.3e}", c.momentum);
        if c.energy.abs() >= 1e-4 {
            failed.push(format!(
                "case {case}: relative change {:+.3e} (r_eff {:.4e}..{:.4e} m)",
                c.energy, c.r_eff[0], c.r_eff[1]
            ));
        }
        worst = worst.max(c.energy.abs());
    }
    println!("worst relative energy change over the random collisions: {worst:.2e}");
    assert!(failed.is_empty(), "kinetic energy not recovered within 1e-4: {failed:?}");
}

/// The same collision with the effective radius held constant (capped at 0.3 R_eq, below every
/// curvature radius of the pair): the contact geometry (overlap, normal, lever) and the integrator
/// are conservative to 1e-6. (With a configuration-dependent R the Hertz force
/// (4/3) E* √R(q) δ^{3/2} is not the gradient of a potential; this separates that from the rest.)
#[test]
fn undamped_ellipsoid_collision_constant_radius_conserves_energy() {
    let c = ellipsoid_collision("r_eff capped constant", Some(0.3), 1000.0);
    assert!(c.rotation_share > 0.01, "the off-centre impact put almost no energy into rotation");
    assert!((c.r_eff[1] - c.r_eff[0]) <= 1e-12 * c.r_eff[1], "r_eff not constant: {:?}", c.r_eff);
    assert!(c.angular_momentum < 1e-9, "angular momentum not conserved: |ΔL|/|L| = {:.3e}", c.angular_momentum);
    assert!(c.energy.abs() < 1e-6, "kinetic energy not recovered: relative change {:+.3e}", c.energy);
}

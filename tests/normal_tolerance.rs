//! The narrowphase's Newton solve stops where its next step would turn the common normal by at most
//! `normal_tolerance` (`NarrowphaseSettings`, default 1e-6 rad). This checks what that promises:
//! in a moving bed of prolate, oblate, triaxial, needle (α = 5) and disc (α = 0.2) ellipsoids and
//! spheres that falls, collides and comes to rest on the floor, every recorded contact of a pair
//! with an ellipsoid is compared, every few steps, with the strict solve of the same configuration
//! (gradient at round-off): normal within 1.5 ε, gap within (R_i + R_j) ε² (R the largest radius
//! of curvature, a_max²/a_min) plus round-off, contact point within (R_i + |g|) 1.5 ε plus round-off,
//! relative curvatures within 1e-4 (they are stored in single precision); and the shortcut must
//! actually be taken (fewer Newton steps than solves).

mod common;

use common::*;
use thermobed::sim::Simulation;
use thermobed::systems::bodies::{poses_of, Bodies};
use thermobed::systems::components::Shape;
use thermobed::systems::contacts::ContactList;
use thermobed::systems::geometry::{ellipsoid_ellipsoid_branch, Ellipsoid};
use thermobed::systems::narrowphase::{NarrowphaseSettings, NarrowphaseStats};
use thermobed::systems::prelude::{DQuat, DVec3};
use thermobed::systems::walls::Domain;

fn world() -> Simulation {
    let o = ScenarioOpts {
        name: "normal-tolerance".into(),
        size: [0.0136, 0.0136, 0.06],
        damping: "Restitution(0.3)".into(),
        friction: 0.5,
        ..Default::default()
    };
    let text = scenario_text(&o);
    let s =
        thermobed::scenario::parse(&text, &o.name).unwrap_or_else(|e| panic!("scenario does not parse: {e}\n{text}"));
    let mut sim = Simulation::new(&s, false);
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    let shapes = [
        Shape::Ellipsoid { semi_axes: DVec3::new(1.587e-3, 0.794e-3, 0.794e-3) },
        Shape::Ellipsoid { semi_axes: DVec3::new(1.2e-3, 1.2e-3, 0.6e-3) },
        Shape::Ellipsoid { semi_axes: DVec3::new(1.4e-3, 1.0e-3, 0.7e-3) },
        Shape::Ellipsoid { semi_axes: DVec3::new(2.5e-3, 0.5e-3, 0.5e-3) },
        Shape::Ellipsoid { semi_axes: DVec3::new(1.6e-3, 1.6e-3, 0.32e-3) },
        Shape::Sphere { radius: 1.0e-3 },
    ];
    let mut k = 0;
    for layer in 0..8 {
        for iy in 0..3 {
            for ix in 0..3 {
                let x =
                    DVec3::new((ix as f64 + 0.1) * 4.5e-3, (iy as f64 + 0.1) * 4.5e-3, 2.6e-3 + layer as f64 * 5.2e-3);
                let shape = shapes[k % 6];
                k += 1;
                let axis = DVec3::new(rng.sym(), rng.sym(), rng.sym()).normalize();
                let q = DQuat::from_axis_angle(axis, std::f64::consts::PI * rng.next());
                let v = 0.3 * DVec3::new(rng.sym(), rng.sym(), rng.sym()) - DVec3::new(0.0, 0.0, 0.5);
                let w = 100.0 * DVec3::new(rng.sym(), rng.sym(), rng.sym());
                spawn_body(&mut sim, shape, SOFT_GLASS.density, x, q, v, w);
            }
        }
    }
    sim.set_fixed_step(1e-5, 2.5e-4);
    sim
}

/// Largest radius of curvature of the surface, a_max² / a_min (the sphere's radius) [m].
fn max_radius_of_curvature(s: &Shape) -> f64 {
    match *s {
        Shape::Sphere { radius } => radius,
        Shape::Ellipsoid { semi_axes } => semi_axes.max_element().powi(2) / semi_axes.min_element(),
        _ => unreachable!("this bed has spheres and ellipsoids"),
    }
}

fn ellipsoid(s: &Shape, c: DVec3, q: DQuat) -> Ellipsoid {
    match *s {
        Shape::Sphere { radius } => Ellipsoid::sphere(c, radius),
        Shape::Ellipsoid { semi_axes } => Ellipsoid::new(c, q, semi_axes),
        _ => unreachable!("this bed has spheres and ellipsoids"),
    }
}

#[test]
fn loose_normal_tolerance_keeps_its_promise() {
    let mut sim = world();
    let eps = sim.world.resource::<NarrowphaseSettings>().normal_tolerance;
    assert!(eps > 0.0, "the default tolerance is the one to test");
    let (mut checked, mut worst_angle, mut worst_gap, mut worst_lever, mut worst_k) =
        (0usize, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let steps = 20_000;
    let mut at_rest = NarrowphaseStats::default();
    for step in 0..steps {
        if step == 15_000 {
            at_rest = *sim.world.resource::<NarrowphaseStats>();
        }
        if step % 20 != 19 {
            sim.step().unwrap();
            continue;
        }
        // The poses the step's narrowphase sees (integration comes after it in the step).
        let poses = poses_of(&sim.world).into_owned();
        sim.step().unwrap();
        let bodies = sim.world.resource::<Bodies>();
        let domain = sim.world.resource::<Domain>();
        for c in sim.world.resource::<ContactList>().iter() {
            let (i, j) = (c.i as usize, c.j as usize);
            let (si, sj) = (&bodies.shape[i], &bodies.shape[j]);
            if si.is_sphere() && sj.is_sphere() {
                continue;
            }
            let d = c.branch(&poses, domain);
            let ei = ellipsoid(si, DVec3::ZERO, poses[i].orientation);
            let ej = ellipsoid(sj, d, poses[j].orientation);
            let strict = ellipsoid_ellipsoid_branch(&ei, &ej, d, Some(c.normal));
            assert!(strict.converged && !strict.fallback, "step {step}: the strict reference did not converge");
            let scale = d.length() + ei.bounding_radius() + ej.bounding_radius();
            let (ri, rj) = (max_radius_of_curvature(si), max_radius_of_curvature(sj));
            let angle = c.normal.cross(strict.normal).length();
            let dg = (c.gap - strict.gap).abs();
            let dl = (c.lever_i - strict.lever_i).length();
            let dk = (0..2)
                .map(|k| {
                    (c.relative_curvature()[k] - strict.relative_curvature[k]).abs() / strict.relative_curvature[k]
                })
                .fold(0.0, f64::max);
            let (gap_bound, lever_bound) =
                ((ri + rj) * eps * eps + 1e-13 * scale, (ri + c.gap.abs()) * 1.5 * eps + 1e-12 * scale);
            assert!(angle <= 1.5 * eps, "step {step}, pair ({i}, {j}): normal {angle:e} rad from the strict solve");
            assert!(
                dg <= gap_bound,
                "step {step}, pair ({i}, {j}): gap {dg:e} m from the strict solve (bound {gap_bound:e})"
            );
            assert!(
                dl <= lever_bound,
                "step {step}, pair ({i}, {j}): contact point {dl:e} m off (bound {lever_bound:e})"
            );
            assert!(dk <= 1e-4, "step {step}, pair ({i}, {j}): relative curvature {dk:e} off");
            checked += 1;
            worst_angle = worst_angle.max(angle / eps);
            worst_gap = worst_gap.max(dg / gap_bound);
            worst_lever = worst_lever.max(dl / lever_bound);
            worst_k = worst_k.max(dk);
        }
    }
    let st = *sim.world.resource::<NarrowphaseStats>();
    let per_solve = st.iterations as f64 / st.solves as f64;
    // The last quarter, with the bed at rest on the floor.
    let rest = (st.iterations - at_rest.iterations) as f64 / (st.solves - at_rest.solves) as f64;
    println!(
        "{checked} contacts checked; worst: normal {worst_angle:.3} ε, gap {worst_gap:.3} of its bound, contact point \
         {worst_lever:.3} of its bound, relative curvature {worst_k:.2e}; {} solves, {per_solve:.3} Newton steps per solve ({rest:.3} in the last quarter)",
        st.solves
    );
    assert!(checked > 5_000, "too few contacts to test anything ({checked})");
    assert!(rest < 0.8, "the tolerance hardly shortened any solve of the bed at rest ({rest:.3} steps per solve)");
}

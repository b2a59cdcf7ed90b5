//! The adaptive Verlet skin (`thermobed_systems::broadphase`) never loses a pair: a pour of a
//! two-size sphere mixture through the periodic boundaries, from fast fall to rest, checked every
//! step against an all-pairs search. The skin must have shrunk for the test to count.

mod common;

use std::collections::HashSet;

use common::*;
use thermobed::sim::Simulation;
use thermobed::systems::broadphase::NeighborList;
use thermobed::systems::components::Shape;
use thermobed::systems::contacts::ContactList;
use thermobed::systems::prelude::{DQuat, DVec3};
use thermobed::systems::walls::Domain;

fn world(record_gap: f64) -> Simulation {
    let o = ScenarioOpts {
        name: "adaptive-skin".into(),
        size: [0.012, 0.012, 0.05],
        damping: "Restitution(0.1)".into(),
        friction: 0.5,
        record_gap,
        ..Default::default()
    };
    let s = parse(&o);
    let mut sim = Simulation::new(&s, false);
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    for layer in 0..8 {
        for iy in 0..5 {
            for ix in 0..5 {
                let x =
                    DVec3::new((ix as f64 + 0.3) * 2.4e-3, (iy as f64 + 0.3) * 2.4e-3, 1.2e-3 + layer as f64 * 2.2e-3);
                let r = if (ix + iy + layer) % 3 == 0 { 0.5e-3 } else { 1.0e-3 };
                let v = 0.3 * DVec3::new(rng.sym(), rng.sym(), rng.sym()) - DVec3::new(0.0, 0.0, 0.3);
                spawn_body(
                    &mut sim,
                    Shape::Sphere { radius: r },
                    SOFT_GLASS.density,
                    x,
                    DQuat::IDENTITY,
                    v,
                    DVec3::ZERO,
                );
            }
        }
    }
    // Skin from 0.02 to 0.25 of the smallest diameter (the scenario defaults).
    sim.set_fixed_step(1e-5, 0.25e-3);
    sim.world.resource_mut::<NeighborList>().set_skin(0.02e-3, 0.25e-3);
    sim
}

fn run(record_gap: f64, steps: usize) {
    let mut sim = world(record_gap);
    let mut smallest = f64::INFINITY;
    let mut checked = 0usize;
    for step in 0..steps {
        // The poses the step's contact detection sees: those at its start.
        let poses = thermobed::systems::bodies::poses_of(&sim.world).into_owned();
        sim.step().unwrap();
        let b = sim.world.resource::<thermobed::systems::bodies::Bodies>();
        let d = sim.world.resource::<Domain>();
        let list = sim.world.resource::<NeighborList>();
        let slots: HashSet<(u32, u32)> = list.slots.iter().map(|s| (s.i, s.j)).collect();
        let recorded: HashSet<(u32, u32)> = sim.world.resource::<ContactList>().iter().map(|c| (c.i, c.j)).collect();
        let n = b.len();
        for i in 0..n {
            for j in i + 1..n {
                let gap = d.min_image(poses[j].position - poses[i].position).length() - b.radius[i] - b.radius[j];
                if gap < list.near_gap {
                    let key = (i as u32, j as u32);
                    assert!(slots.contains(&key), "step {step}: pair {key:?} (gap {gap:.3e} m) missing from the list");
                    assert!(recorded.contains(&key), "step {step}: pair {key:?} (gap {gap:.3e} m) not recorded");
                    checked += 1;
                }
            }
        }
        assert!(list.skin >= list.skin_min && list.skin <= list.skin_max, "step {step}: skin {:e} m", list.skin);
        smallest = smallest.min(list.skin);
    }
    let list = sim.world.resource::<NeighborList>();
    println!(
        "record gap {record_gap:e}: {steps} steps, {} rebuilds, skin now {:.3e} m (smallest {smallest:.3e}), \
         {checked} pair-steps in range checked",
        list.builds, list.skin
    );
    assert!(checked > 10_000, "too few pairs in range to test anything ({checked})");
    assert!(smallest < 0.3 * list.skin_max, "the skin never shrank (smallest {smallest:e} m)");
    assert!(list.builds > 10, "too few rebuilds to test anything ({})", list.builds);
}

/// Falling, colliding, coming to rest: the skin follows, no pair is lost.
#[test]
fn adaptive_skin_loses_no_pair() {
    run(0.0, 20_000);
}

/// Same with near pairs recorded out to a gap (the heat paths' range).
#[test]
fn adaptive_skin_loses_no_pair_with_record_gap() {
    run(1e-4, 20_000);
}

/// Poses (position and orientation bits) after a 3,000-step pour of 1,152 particles of two sizes
/// (several chunks of the neighbour list, so the force sum runs in more than one group), with the
/// neighbour skin between `skin_min` and `skin_max` [m]; and the number of candidate pairs at the
/// end. `shape` gives the particle of radius class `r` [m].
fn pour_with_skin(shape: fn(f64) -> Shape, skin_min: f64, skin_max: f64) -> (Vec<[u64; 7]>, usize) {
    let o = ScenarioOpts {
        name: "skin-neutral".into(),
        size: [0.0288, 0.0288, 0.05],
        damping: "Restitution(0.1)".into(),
        friction: 0.5,
        ..Default::default()
    };
    let s = parse(&o);
    let mut sim = Simulation::new(&s, false);
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    for layer in 0..8 {
        for iy in 0..12 {
            for ix in 0..12 {
                let x =
                    DVec3::new((ix as f64 + 0.3) * 2.4e-3, (iy as f64 + 0.3) * 2.4e-3, 1.2e-3 + layer as f64 * 2.2e-3);
                let r = if (ix + iy + layer) % 3 == 0 { 0.5e-3 } else { 1.0e-3 };
                let v = 0.3 * DVec3::new(rng.sym(), rng.sym(), rng.sym()) - DVec3::new(0.0, 0.0, 0.3);
                let q = DQuat::from_axis_angle(DVec3::new(rng.sym(), rng.sym(), 1.0).normalize(), 3.0 * rng.sym());
                spawn_body(&mut sim, shape(r), SOFT_GLASS.density, x, q, v, DVec3::ZERO);
            }
        }
    }
    sim.set_fixed_step(1e-5, 0.25e-3);
    sim.world.resource_mut::<NeighborList>().set_skin(skin_min, skin_max);
    for _ in 0..3000 {
        sim.step().unwrap();
    }
    let slots = sim.world.resource::<NeighborList>().slots.len();
    let poses = thermobed::systems::bodies::poses_of(&sim.world).into_owned();
    // A difference in any bit of any force on the way would have grown into the poses.
    let state = poses
        .iter()
        .map(|p| {
            let (x, q) = (p.position, p.orientation);
            [x.x, x.y, x.z, q.x, q.y, q.z, q.w].map(f64::to_bits)
        })
        .collect();
    (state, slots)
}

/// The skin changes only which candidate pairs are tested, never the result: the same pour with
/// the default adaptive skin, a fixed small one and a large one ends with the same poses to the
/// last bit.
fn same_with_any_skin(shape: fn(f64) -> Shape) {
    let (reference, slots_ref) = pour_with_skin(shape, 0.02e-3, 0.25e-3);
    for (lo, hi) in [(0.1e-3, 0.1e-3), (0.02e-3, 1.0e-3)] {
        let (state, slots) = pour_with_skin(shape, lo, hi);
        println!("skin {lo:e}–{hi:e} m: {slots} candidate pairs at the end (default skin: {slots_ref})");
        assert!(slots != slots_ref, "the skins must give different candidate lists to test anything");
        let differ = state.iter().zip(&reference).filter(|(a, b)| a != b).count();
        assert_eq!(differ, 0, "skin {lo:e}–{hi:e} m: {differ} of {} particles differ", state.len());
    }
}

#[test]
fn a_sphere_pour_is_the_same_with_any_skin() {
    same_with_any_skin(|r| Shape::Sphere { radius: r });
}

#[test]
fn an_ellipsoid_pour_is_the_same_with_any_skin() {
    same_with_any_skin(|r| Shape::Ellipsoid { semi_axes: DVec3::new(1.05 * r, 0.9 * r, 0.75 * r) });
}

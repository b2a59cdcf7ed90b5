//! The systems read the pose, velocity and accumulator columns of the ECS in place when the
//! particles sit in one table in index order, and fall back to gathered copies otherwise. Both
//! layouts must give the same bits: the same pour, once as spawned and once with a user marker
//! component on every other particle (which splits them over two tables).

mod common;

use common::*;
use thermobed::sim::Simulation;
use thermobed::systems::bevy_ecs::prelude::*;
use thermobed::systems::bodies::{poses_of, Bodies};
use thermobed::systems::components::{ParticleIndex, Shape, Velocity};
use thermobed::systems::prelude::{DQuat, DVec3};

/// A component a user might add to some particles.
#[derive(Component)]
struct Marker;

fn pour(split: bool) -> Simulation {
    let o = ScenarioOpts {
        name: "layout".into(),
        size: [0.012, 0.012, 0.04],
        damping: "Restitution(0.3)".into(),
        friction: 0.5,
        rolling_friction: 0.05,
        ..Default::default()
    };
    let mut sim = Simulation::new(&parse(&o), false);
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for layer in 0..6 {
        for iy in 0..4 {
            for ix in 0..4 {
                let x =
                    DVec3::new((ix as f64 + 0.4) * 3.0e-3, (iy as f64 + 0.4) * 3.0e-3, 1.5e-3 + layer as f64 * 3.0e-3);
                let shape = if (ix + iy + layer) % 4 == 0 {
                    Shape::Ellipsoid { semi_axes: DVec3::new(1.2e-3, 0.7e-3, 0.6e-3) }
                } else {
                    Shape::Sphere { radius: 0.8e-3 }
                };
                let v = 0.2 * DVec3::new(rng.sym(), rng.sym(), rng.sym()) - DVec3::new(0.0, 0.0, 0.2);
                let q = DQuat::from_axis_angle(DVec3::new(rng.sym(), rng.sym(), 1.0).normalize(), 3.0 * rng.sym());
                spawn_body(&mut sim, shape, SOFT_GLASS.density, x, q, v, DVec3::ZERO);
            }
        }
    }
    if split {
        let every_other: Vec<Entity> = sim
            .world
            .query::<(Entity, &ParticleIndex)>()
            .iter(&sim.world)
            .filter(|(_, i)| i.0 % 2 == 1)
            .map(|(e, _)| e)
            .collect();
        for e in every_other {
            sim.world.entity_mut(e).insert(Marker);
        }
    }
    sim.set_fixed_step(1e-5, 0.3e-3);
    sim
}

fn velocities(sim: &mut Simulation) -> Vec<Velocity> {
    let mut q = sim.world.query::<(&ParticleIndex, &Velocity)>();
    let mut v: Vec<(u32, Velocity)> = q.iter(&sim.world).map(|(i, v)| (i.0, *v)).collect();
    v.sort_by_key(|p| p.0);
    v.into_iter().map(|p| p.1).collect()
}

#[test]
fn split_tables_give_the_same_bits_as_one_table() {
    let (mut a, mut b) = (pour(false), pour(true));
    for step in 0..15000 {
        a.step().unwrap();
        b.step().unwrap();
        if step == 0 {
            // The layouts really differ: one reads the columns, the other gathered copies.
            assert!(a.world.resource::<Bodies>().poses.is_empty(), "one table: poses read in place");
            assert_eq!(b.world.resource::<Bodies>().poses.len(), 96, "two tables: poses gathered");
        }
        if step % 2500 == 2499 {
            assert!(poses_of(&a.world) == poses_of(&b.world), "step {step}: poses differ");
            assert!(velocities(&mut a) == velocities(&mut b), "step {step}: velocities differ");
        }
    }
    // The bed has come together: contacts were exercised.
    let touching = a.world.resource::<thermobed::systems::contacts::ContactList>().touching();
    assert!(touching > 40, "only {touching} touching pairs");
}

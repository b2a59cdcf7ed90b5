//! The narrowphase's far-pair skip (`thermobed_systems::narrowphase`, "far-pair skip") is exact:
//! a moving bed of ellipsoids (prolate, oblate, triaxial) and spheres, colliding, falling onto the
//! floor and crossing the periodic boundaries, gives bit-identical contacts, wall contacts, slot
//! memories and body states with the skip on and off, every step, while the skip does fire.

mod common;

use common::*;
use thermobed::sim::Simulation;
use thermobed::systems::bodies::poses_of;
use thermobed::systems::broadphase::NeighborList;
use thermobed::systems::components::{ParticleIndex, Shape, Velocity};
use thermobed::systems::contacts::{ContactList, WallContactList};
use thermobed::systems::narrowphase::{FarPairSkip, NarrowphaseStats};
use thermobed::systems::prelude::{DQuat, DVec3};

fn world(skip: bool, record_gap: f64) -> Simulation {
    let o = ScenarioOpts {
        name: "ell-skip".into(),
        size: [0.0136, 0.0136, 0.06],
        damping: "Restitution(0.3)".into(),
        friction: 0.5,
        record_gap,
        ..Default::default()
    };
    let text = scenario_text(&o);
    let s =
        thermobed::scenario::parse(&text, &o.name).unwrap_or_else(|e| panic!("scenario does not parse: {e}\n{text}"));
    let mut sim = Simulation::new(&s, false);
    sim.world.insert_resource(FarPairSkip(skip));
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let shapes = [
        Shape::Ellipsoid { semi_axes: DVec3::new(1.587e-3, 0.794e-3, 0.794e-3) },
        Shape::Ellipsoid { semi_axes: DVec3::new(1.2e-3, 1.2e-3, 0.6e-3) },
        Shape::Ellipsoid { semi_axes: DVec3::new(1.4e-3, 1.0e-3, 0.7e-3) },
        Shape::Sphere { radius: 1.0e-3 },
    ];
    let h = 3.3e-3;
    let mut k = 0;
    for layer in 0..10 {
        for iy in 0..4 {
            for ix in 0..4 {
                // Offset by a third of a cell so that columns straddle the periodic boundaries.
                let x = DVec3::new((ix as f64 + 0.1) * 3.4e-3, (iy as f64 + 0.1) * 3.4e-3, 1.7e-3 + layer as f64 * h);
                let shape = shapes[k % 7 % 4];
                k += 1;
                let axis = DVec3::new(rng.sym(), rng.sym(), rng.sym()).normalize();
                let q = DQuat::from_axis_angle(axis, std::f64::consts::PI * rng.next());
                let v = 0.4 * DVec3::new(rng.sym(), rng.sym(), rng.sym()) - DVec3::new(0.0, 0.0, 0.8);
                let w = 200.0 * DVec3::new(rng.sym(), rng.sym(), rng.sym());
                spawn_body(&mut sim, shape, SOFT_GLASS.density, x, q, v, w);
            }
        }
    }
    sim.set_fixed_step(1e-5, 2.5e-4);
    sim
}

fn run(record_gap: f64, steps: usize) {
    let (mut a, mut b) = (world(true, record_gap), world(false, record_gap));
    let (mut touching, mut recorded_apart) = (0usize, 0usize);
    for step in 0..steps {
        a.step().unwrap();
        b.step().unwrap();
        let (ca, cb) = (a.world.resource::<ContactList>(), b.world.resource::<ContactList>());
        let (va, vb): (Vec<_>, Vec<_>) = (ca.iter().copied().collect(), cb.iter().copied().collect());
        assert!(va == vb, "step {step}: contact lists differ ({} and {} contacts)", va.len(), vb.len());
        touching += va.iter().filter(|c| c.gap < 0.0).count();
        recorded_apart += va.iter().filter(|c| c.gap >= 0.0).count();
        let (wa, wb) = (a.world.resource::<WallContactList>(), b.world.resource::<WallContactList>());
        assert!(wa.contacts == wb.contacts, "step {step}: wall contacts differ");
        let (la, lb) = (a.world.resource::<NeighborList>(), b.world.resource::<NeighborList>());
        assert!(la.slots == lb.slots, "step {step}: neighbour slots differ");
        assert_eq!(la.warm.len(), lb.warm.len());
        for (k, (x, y)) in la.warm.iter().zip(lb.warm.iter()).enumerate() {
            let same = x.hertz_radius.to_bits() == y.hertz_radius.to_bits()
                && x.normal == y.normal
                && x.anchor_i == y.anchor_i
                && x.anchor_j == y.anchor_j;
            assert!(same, "step {step}: slot {k} memory differs: {x:?} against {y:?}");
        }
        let (ba, bb) = (poses_of(&a.world), poses_of(&b.world));
        assert!(ba == bb, "step {step}: poses differ");
        let vel = |s: &mut Simulation| -> Vec<(u32, Velocity)> {
            let mut v: Vec<_> =
                s.world.query::<(&ParticleIndex, &Velocity)>().iter(&s.world).map(|(i, v)| (i.0, *v)).collect();
            v.sort_by_key(|x| x.0);
            v
        };
        assert!(vel(&mut a) == vel(&mut b), "step {step}: velocities differ");
    }
    let (sa, sb) = (*a.world.resource::<NarrowphaseStats>(), *b.world.resource::<NarrowphaseStats>());
    let (la, lb) = (a.world.resource::<NeighborList>(), b.world.resource::<NeighborList>());
    println!(
        "record gap {record_gap:e}: {steps} steps, {} rebuilds, {} slots; touching {touching}, recorded apart \
         {recorded_apart} (contact-steps); skip on: {} skipped, {} rejected, {} solves; skip off: {} rejected, {} solves",
        la.builds,
        la.slots.len(),
        sa.skipped,
        sa.rejected,
        sa.solves,
        sb.rejected,
        sb.solves
    );
    assert_eq!(la.builds, lb.builds);
    assert_eq!(sb.skipped, 0);
    assert!(touching > 20_000, "too few contacts to test anything ({touching})");
    if record_gap > 0.0 {
        assert!(recorded_apart > 100, "too few recorded non-touching pairs ({recorded_apart})");
    }
    assert!(sa.skipped as f64 > 0.2 * (sb.rejected as f64), "the skip hardly fired ({} skipped)", sa.skipped);
    assert!(sa.solves <= sb.solves);
}

#[test]
fn far_pair_skip_is_exact() {
    run(0.0, 2500);
}

#[test]
fn far_pair_skip_is_exact_with_record_gap() {
    run(1e-4, 2500);
}

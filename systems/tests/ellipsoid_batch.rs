//! The batched warm-started solve of ellipsoid pairs (`ProlateBatch` for prolate spheroids,
//! `GeneralBatch` for oblate spheroids and triaxial ellipsoids) against the scalar solve it
//! stands in for (`ellipsoid_pair_lean_seeded` from the same warm normal, as the
//! narrowphase calls it): every lane it decides must give the same bits, and it must decide the
//! common cases (rejected, solved at the warm normal, solved after one Newton step).

mod common;

use common::Rng;
use thermobed_systems::geometry::ellipsoid::{Axial, EllipsoidBatch, LaneForm, LaneStatus, Matrices, PROLATE_BATCH};
use thermobed_systems::geometry::{
    ellipsoid_pair_lean, ellipsoid_pair_lean_seeded, Ellipsoid, ShapeMatrices, SupportSeed,
};
use thermobed_systems::glam::{DQuat, DVec3};

/// A random pair of ellipsoids of one kind (aspect ratios 1.2–4, sizes within a factor 2) in the
/// frame of centre i, from overlapping to a little beyond the recorded gap, with a warm normal turned away
/// from the common normal by 1e-10 to 1e-2 rad.
struct Case {
    ei: Ellipsoid,
    ej: Ellipsoid,
    d: DVec3,
    warm: DVec3,
}

#[derive(Clone, Copy)]
enum Kind {
    Prolate,
    Oblate,
    Triaxial,
}

fn semi_axes(rng: &mut Rng, kind: Kind) -> DVec3 {
    let b = 0.5e-3 * (1.0 + rng.next());
    let ratio = 1.2 + 2.8 * rng.next();
    let a = match kind {
        Kind::Prolate => b * ratio,
        Kind::Oblate => b / ratio,
        Kind::Triaxial => {
            let c = b * (1.0 + 0.8 * rng.next());
            return DVec3::new(b / ratio, b, c);
        }
    };
    // The long axis along a random body axis (the axial form takes any).
    match (3.0 * rng.next()) as usize {
        0 => DVec3::new(a, b, b),
        1 => DVec3::new(b, a, b),
        _ => DVec3::new(b, b, a),
    }
}

fn case(rng: &mut Rng, kind: Kind) -> Case {
    let (si, sj) = (semi_axes(rng, kind), semi_axes(rng, kind));
    let (qi, qj): (DQuat, DQuat) = (rng.quat(), rng.quat());
    let dir = rng.unit();
    // Centre distance between the smallest and the largest sum of semi-axes, and a bit beyond.
    let lo = si.min_element() + sj.min_element();
    let hi = si.max_element() + sj.max_element();
    let t = lo * 0.9 + (hi * 1.1 - lo * 0.9) * rng.next();
    let d = dir * t;
    let ei = Ellipsoid::new(DVec3::ZERO, qi, si);
    let ej = Ellipsoid::new(d, qj, sj);
    // The common normal from the centre line, then turned.
    let n = ellipsoid_pair_lean(&ei, &ShapeMatrices::of(&ei), &ej, &ShapeMatrices::of(&ej), d, None).normal;
    let angle = 10f64.powf(-10.0 + 8.0 * rng.next());
    let (t1, t2) = n.any_orthonormal_pair();
    let phi = std::f64::consts::TAU * rng.next();
    let warm = (n + angle * (phi.cos() * t1 + phi.sin() * t2)).normalize();
    Case { ei, ej, d, warm }
}

/// Run `rounds` batches of random pairs of `kind` through the batch of form `F` (`form` takes it
/// from the shape matrices) and check every lane against the scalar solve; the counts of the
/// outcomes (rejected, solved, solved after one step, left to the scalar path).
fn check<F: LaneForm>(kind: Kind, seed: u64, form: impl Fn(&ShapeMatrices) -> Option<F>) -> [usize; 4] {
    let mut rng = Rng(seed);
    let tolerance = 1e-6;
    let near = 0.05e-3;
    let mut counts = [0usize; 4];
    for _ in 0..400 {
        let cases: Vec<Case> = (0..PROLATE_BATCH).map(|_| case(&mut rng, kind)).collect();
        let mut batch = EllipsoidBatch::<F>::default();
        let mats: Vec<(ShapeMatrices, ShapeMatrices)> =
            cases.iter().map(|c| (ShapeMatrices::of(&c.ei), ShapeMatrices::of(&c.ej))).collect();
        for (l, (c, (mi, mj))) in cases.iter().zip(&mats).enumerate() {
            let (fi, fj) = (form(mi).expect("the batch's form"), form(mj).expect("the batch's form"));
            let min_axis = c.ei.semi_axes.min_element().min(c.ej.semi_axes.min_element());
            let (bi, bj) = ((&fi, c.ei.orientation), (&fj, c.ej.orientation));
            batch.set(l, c.warm, c.d, bi, bj, c.ei.bounding_radius(), c.ej.bounding_radius(), min_axis);
        }
        batch.run(near, tolerance);
        for (l, (c, (mi, mj))) in cases.iter().zip(&mats).enumerate() {
            let seed = SupportSeed::of(mi, mj, c.warm);
            let bound = c.warm.dot(c.d) - seed.hi - seed.hj;
            let status = batch.status(l);
            match status {
                LaneStatus::Rejected => {
                    counts[0] += 1;
                    assert!(bound >= near, "lane {l}: rejected with bound {bound:e} below the recorded gap");
                    assert_eq!(batch.bound[l].to_bits(), bound.to_bits());
                    let scale = c.d.length() + seed.hi + seed.hj;
                    assert_eq!(batch.scale[l].to_bits(), scale.to_bits());
                }
                LaneStatus::Solved | LaneStatus::Stepped => {
                    assert!(bound < near, "lane {l}: solved a pair that the bound rejects");
                    counts[if status == LaneStatus::Solved { 1 } else { 2 }] += 1;
                    let s = ellipsoid_pair_lean_seeded(&c.ei, mi, &c.ej, mj, c.d, Some(c.warm), Some(&seed), tolerance);
                    assert!(s.converged && !s.fallback, "lane {l}: the scalar solve fell back ({s:?})");
                    assert_eq!(s.iterations, (status == LaneStatus::Stepped) as u32, "lane {l}: Newton steps");
                    let v = |a: &[[f64; PROLATE_BATCH]; 3]| DVec3::new(a[0][l], a[1][l], a[2][l]);
                    let bits = |v: DVec3| v.to_array().map(f64::to_bits);
                    assert_eq!(batch.bound[l].to_bits(), s.gap.to_bits(), "lane {l}: gap");
                    assert_eq!(s.touching, s.gap <= 0.0);
                    assert_eq!(bits(v(&batch.solved_normal)), bits(s.normal), "lane {l}: normal");
                    assert_eq!(bits(v(&batch.lever)), bits(s.lever_i), "lane {l}: lever");
                    let anchor_i = c.ei.orientation.inverse() * s.lever_i;
                    let anchor_j = c.ej.orientation.inverse() * (s.lever_i - c.d);
                    assert_eq!(bits(v(&batch.anchor_i)), bits(anchor_i), "lane {l}: anchor in i");
                    assert_eq!(bits(v(&batch.anchor_j)), bits(anchor_j), "lane {l}: anchor in j");
                    for k in 0..2 {
                        assert_eq!(batch.rel[k][l].to_bits(), s.relative_curvature[k].to_bits(), "lane {l}: curvature");
                        assert_eq!(batch.surf[k][l].to_bits(), s.surface_curvature[k].to_bits(), "lane {l}: surface");
                    }
                }
                LaneStatus::Scalar => {
                    counts[3] += 1;
                    assert!(bound < near, "lane {l}: left a pair to the scalar path that the bound rejects");
                }
            }
        }
    }
    counts
}

/// Each outcome occurs often: the cases span them (a guard against a batch that decides nothing).
fn assert_spread(what: &str, counts: [usize; 4]) {
    println!(
        "{what}: rejected {}, solved {}, after one step {}, left to the scalar path {}",
        counts[0], counts[1], counts[2], counts[3]
    );
    for (k, outcome) in ["rejected", "solved", "solved after one step", "left to the scalar path"].iter().enumerate() {
        assert!(counts[k] >= 100, "{what}: only {} lanes {outcome} of {}", counts[k], 400 * PROLATE_BATCH);
    }
}

#[test]
fn batched_prolate_pairs_match_the_scalar_solve_bit_for_bit() {
    let counts = check::<Axial>(Kind::Prolate, 0x5eed_ba7c, |m| m.axial);
    assert_spread("prolate", counts);
}

#[test]
fn batched_oblate_and_triaxial_pairs_match_the_scalar_solve_bit_for_bit() {
    let general = |m: &ShapeMatrices| (m.sphere.is_none() && m.axial.is_none()).then_some(Matrices { q: m.q, m: m.m });
    assert_spread("oblate", check::<Matrices>(Kind::Oblate, 0x0b1a_7e5e, general));
    assert_spread("triaxial", check::<Matrices>(Kind::Triaxial, 0x7a1a_c5a1, general));
}

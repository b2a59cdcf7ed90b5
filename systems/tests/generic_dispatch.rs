//! The narrowphase's generic arm: a shape that is not a quadric takes the convex-shape paths
//! (`convex_contact` for pairs, the support point for walls) through the same dispatch as spheres
//! and ellipsoids. A superellipsoid of exponent 2 is an ellipsoid, so through the generic arm it
//! must give what the specialised ellipsoid solver gives for the same pair.

use thermobed_systems::glam::{DQuat, DVec3};
use thermobed_systems::narrowphase::{pair_geometry, wall_geometry, PairGeometry, DEFAULT_NORMAL_TOLERANCE};
use thermobed_systems::shape::Shape;
use thermobed_systems::walls::Wall;

mod common;
use common::Rng;

/// Semi-axes from 0.4 to 1.6 mm.
fn axes(rng: &mut Rng) -> DVec3 {
    DVec3::new(0.4 + 1.2 * rng.next(), 0.4 + 1.2 * rng.next(), 0.4 + 1.2 * rng.next()) * 1e-3
}

fn superellipsoid(semi_axes: DVec3) -> Shape {
    Shape::Superellipsoid { semi_axes, exponent: 2.0 }
}

/// Largest differences (normal, gap / size, r_eff relative, lever / size, curvatures relative).
fn compare(a: &PairGeometry, b: &PairGeometry, size: f64) -> [f64; 5] {
    let rel = |x: f64, y: f64| (x - y).abs() / y.abs().max(1e-300);
    [
        (a.normal - b.normal).length(),
        (a.gap - b.gap).abs() / size,
        rel(a.r_eff, b.r_eff),
        (a.lever_i - b.lever_i).length() / size,
        rel(a.relative_curvature[0], b.relative_curvature[0])
            .max(rel(a.relative_curvature[1], b.relative_curvature[1]))
            .max(rel(a.surface_curvature[0], b.surface_curvature[0]))
            .max(rel(a.surface_curvature[1], b.surface_curvature[1])),
    ]
}

#[test]
fn a_p2_superellipsoid_through_the_generic_arm_matches_the_ellipsoid_solver() {
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    let mut worst = [0.0f64; 5];
    let (mut near, mut far) = (0, 0);
    for k in 0..300 {
        let (si, sj) = (axes(&mut rng), axes(&mut rng));
        let (qi, qj) = (rng.quat(), rng.quat());
        // Every third pair has a sphere for j: the mixed pair takes the generic arm too.
        let (ell_j, sup_j) = if k % 3 == 2 {
            let r = sj.x;
            (Shape::Sphere { radius: r }, Shape::Sphere { radius: r })
        } else {
            (Shape::Ellipsoid { semi_axes: sj }, superellipsoid(sj))
        };
        // Centre distance from a little overlap to a gap of a fifth of the smaller semi-axis.
        let u = rng.unit();
        let reach = (qi * (si * si * (qi.inverse() * u))).dot(u) / (si * (qi.inverse() * u)).length()
            + (qj * (sj * sj * (qj.inverse() * u))).dot(u) / (sj * (qj.inverse() * u)).length();
        let branch = u * (reach + (-0.02 + 0.22 * rng.next()) * si.min_element().min(sj.min_element()));
        let near_gap = 0.1 * si.min_element();
        let cap = 1e9;
        let fast = pair_geometry(&Shape::Ellipsoid { semi_axes: si }, &ell_j, qi, qj, branch, None, near_gap, cap);
        let generic = pair_geometry(&superellipsoid(si), &sup_j, qi, qj, branch, None, near_gap, cap);
        match (fast, generic) {
            (Some(a), Some(b)) => {
                near += 1;
                let d = compare(&b, &a, si.max_element() + sj.max_element());
                // The ellipsoid solver stops once its next step would turn the normal by at most
                // DEFAULT_NORMAL_TOLERANCE (1e-6 rad): its normal, contact point and curvatures are
                // that close, its gap second-order closer; the generic solve goes to round-off.
                let eps = 3.0 * DEFAULT_NORMAL_TOLERANCE;
                assert!(
                    d[0] < eps && d[1] < 1e-11 && d[2] < eps && d[3] < eps && d[4] < eps,
                    "pair {k}: generic {b:?}\nellipsoid {a:?}\ndifferences {d:?}"
                );
                for (w, x) in worst.iter_mut().zip(d) {
                    *w = w.max(x);
                }
            }
            (None, None) => far += 1,
            (a, b) => panic!("pair {k}: the ellipsoid solver gives {a:?}, the generic arm {b:?}"),
        }
    }
    println!(
        "{near} pairs in range, {far} out of range; worst: normal {:.1e}, gap {:.1e} of the size, r_eff {:.1e}, \
         lever {:.1e} of the size, curvatures {:.1e}",
        worst[0], worst[1], worst[2], worst[3], worst[4]
    );
    assert!(near > 60 && far > 60, "both branches are exercised ({near} near, {far} far)");
}

#[test]
fn a_p2_superellipsoid_on_a_wall_matches_the_ellipsoid() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let wall = Wall { point: DVec3::ZERO, normal: DVec3::Z };
    for k in 0..200 {
        let s = axes(&mut rng);
        let q = rng.quat();
        let x = DVec3::new(0.3e-3, -0.2e-3, s.max_element() * (0.2 + 1.0 * rng.next()));
        let cap = 10.0;
        let (a, ca) = wall_geometry(&Shape::Ellipsoid { semi_axes: s }, x, q, &wall, cap);
        let (b, cb) = wall_geometry(&superellipsoid(s), x, q, &wall, cap);
        let d = compare(&b, &a, s.max_element());
        assert!(
            d[0] < 1e-12 && d[1] < 1e-12 && d[2] < 1e-9 && d[3] < 1e-12 && d[4] < 1e-9 && ca == cb,
            "wall {k}: generic {b:?}\nellipsoid {a:?}\ndifferences {d:?}"
        );
    }
}

/// Superellipsoid pairs through the narrowphase (the generic arm, stopping at the default normal
/// tolerance) against the common-normal solve to round-off: the same normal within a few times the
/// tolerance and the same gap to 1e-12 of the size.
#[test]
fn superellipsoid_pairs_through_the_narrowphase_match_the_solve_to_round_off() {
    use thermobed_systems::geometry::convex::{convex_contact, ConvexShape, Placed};
    let mut rng = Rng(0x1234_5678_9abc_def1);
    let (mut worst_n, mut worst_g, mut near) = (0.0f64, 0.0f64, 0);
    for k in 0..300 {
        let p = [2.5, 3.0, 4.0][k % 3];
        let (si, sj) = (axes(&mut rng), axes(&mut rng));
        let (shi, shj) = (
            Shape::Superellipsoid { semi_axes: si, exponent: p as f32 },
            Shape::Superellipsoid { semi_axes: sj, exponent: p as f32 },
        );
        let (qi, qj) = (rng.quat(), rng.quat());
        let u = rng.unit();
        let h = |s: &Shape, q: DQuat, n: DVec3| n.dot(q * s.support(q.inverse() * n));
        let reach = h(&shi, qi, u) + h(&shj, qj, -u);
        let branch = u * (reach + (-0.02 + 0.12 * rng.next()) * si.min_element().min(sj.min_element()));
        let near_gap = 0.2 * si.max_element().max(sj.max_element());
        let Some(g) = pair_geometry(&shi, &shj, qi, qj, branch, None, near_gap, 1e9) else { continue };
        let c = convex_contact(
            &Placed { shape: &shi, orientation: qi, center: DVec3::ZERO },
            &Placed { shape: &shj, orientation: qj, center: branch },
            None,
        );
        if !c.converged {
            continue;
        }
        near += 1;
        let size = si.max_element() + sj.max_element();
        let (dn, dg) = ((g.normal - c.normal).length(), (g.gap - c.gap).abs() / size);
        assert!(dn < 5e-6 && dg < 1e-12, "pair {k} (p = {p}): normal off by {dn:e}, gap by {dg:e} of the size");
        worst_n = worst_n.max(dn);
        worst_g = worst_g.max(dg);
    }
    println!("{near} superellipsoid pairs in range: worst normal {worst_n:.1e}, gap {worst_g:.1e} of the size");
    assert!(near > 200, "{near} pairs compared");
}

//! The convex-shape interface: every shape passes the conformance check, and the narrowphase
//! through the interface alone agrees with the specialised sphere and ellipsoid paths.

use thermobed_systems::geometry::convex::{
    check_convex_shape, convex_contact, ConvexShape, EllipsoidGeometry, Placed, SphereGeometry,
};
use thermobed_systems::geometry::{ellipsoid_ellipsoid_branch, Ellipsoid};
use thermobed_systems::glam::{DQuat, DVec3};
use thermobed_systems::shape::Shape;

mod common;
use common::Rng;

#[test]
fn every_shape_passes_the_conformance_check() {
    let shapes: Vec<Box<dyn ConvexShape>> = vec![
        Box::new(SphereGeometry(1e-3)),
        Box::new(EllipsoidGeometry(DVec3::new(1e-3, 1e-3, 1e-3))),
        Box::new(EllipsoidGeometry(DVec3::new(2e-3, 1e-3, 1e-3))),
        Box::new(EllipsoidGeometry(DVec3::new(1e-3, 1e-3, 0.25e-3))),
        Box::new(EllipsoidGeometry(DVec3::new(1.5e-3, 0.7e-3, 0.4e-3))),
        Box::new(Shape::Ellipsoid { semi_axes: DVec3::new(0.6e-3, 0.9e-3, 0.5e-3) }),
        Box::new(Shape::Sphere { radius: 0.5e-3 }),
    ];
    for s in &shapes {
        check_convex_shape(s.as_ref(), 4000).unwrap_or_else(|e| panic!("{:?}: {e}", s.drawing()));
    }
}

/// A shape whose support map is wrong (a sphere's support scaled by 1.01) fails the check: the check
/// can fail.
#[test]
fn a_wrong_support_map_fails_the_conformance_check() {
    struct Bad;
    impl ConvexShape for Bad {
        fn volume(&self) -> f64 {
            SphereGeometry(1.0).volume()
        }
        fn inertia_per_mass(&self) -> DVec3 {
            SphereGeometry(1.0).inertia_per_mass()
        }
        fn bounding_radius(&self) -> f64 {
            1.02
        }
        fn equivalent_radius(&self) -> f64 {
            1.0
        }
        fn surface_area(&self) -> f64 {
            SphereGeometry(1.0).surface_area()
        }
        fn min_curvature_radius(&self) -> f64 {
            1.0
        }
        fn max_contact_radius(&self) -> f64 {
            1.0
        }
        fn min_half_width(&self) -> f64 {
            1.0
        }
        fn support(&self, n: DVec3) -> DVec3 {
            1.01 * n
        }
        fn radii_of_curvature(&self, n: DVec3, t1: DVec3, t2: DVec3) -> (f64, f64, f64) {
            SphereGeometry(1.0).radii_of_curvature(n, t1, t2)
        }
        fn ray_intersection(&self, o: DVec3, u: DVec3) -> Option<f64> {
            SphereGeometry(1.0).ray_intersection(o, u)
        }
        fn drawing(&self) -> thermobed_systems::geometry::convex::Drawing {
            SphereGeometry(1.0).drawing()
        }
    }
    assert!(check_convex_shape(&Bad, 500).is_err());
}

#[test]
fn the_generic_narrowphase_agrees_with_the_ellipsoid_solver() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut worst = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..400 {
        let si = DVec3::new(0.4 + 1.2 * rng.next(), 0.4 + 1.2 * rng.next(), 0.4 + 1.2 * rng.next()) * 1e-3;
        let sj = DVec3::new(0.4 + 1.2 * rng.next(), 0.4 + 1.2 * rng.next(), 0.4 + 1.2 * rng.next()) * 1e-3;
        let (qi, qj) = (rng.quat(), rng.quat());
        let u = rng.unit();
        let ei = Ellipsoid::new(DVec3::ZERO, qi, si);
        let ej0 = Ellipsoid::new(DVec3::ZERO, qj, sj);
        // Place j along u at a centre distance that gives a gap from −2 % to +20 % of the smaller
        // semi-axis (a DEM contact or a near neighbour).
        let reach = ei.support_distance(u) + ej0.support_distance(-u);
        let target = (-0.02 + 0.22 * rng.next()) * si.min_element().min(sj.min_element());
        let d = u * (reach + target);
        let ej = Ellipsoid::new(d, qj, sj);
        let fast = ellipsoid_ellipsoid_branch(&ei, &ej, d, None);
        let (gi, gj) = (EllipsoidGeometry(si), EllipsoidGeometry(sj));
        let pi = Placed { shape: &gi, orientation: qi, center: DVec3::ZERO };
        let pj = Placed { shape: &gj, orientation: qj, center: d };
        let c = convex_contact(&pi, &pj, None);
        assert!(c.converged, "pair {k}: not converged after {} iterations", c.iterations);
        let scale = si.max_element() + sj.max_element();
        let dn = (c.normal - fast.normal).length();
        let dg = (c.gap - fast.gap).abs() / scale;
        let dr = (c.r_eff - fast.r_eff).abs() / fast.r_eff;
        assert!(
            dn < 1e-8 && dg < 1e-11 && dr < 1e-7,
            "pair {k}: normal off by {dn:e}, gap by {dg:e} of the size, r_eff by {dr:e}"
        );
        assert!(((c.point_j - c.point_i) - c.gap * c.normal).length() < 1e-9 * scale);
        worst = (worst.0.max(dn), worst.1.max(dg), worst.2.max(dr));
    }
    println!(
        "400 pairs: worst normal {:.1e}, gap {:.1e} of the size, r_eff {:.1e} relative",
        worst.0, worst.1, worst.2
    );
}

#[test]
fn the_generic_narrowphase_gives_the_sphere_pair_in_closed_form() {
    let (a, b) = (SphereGeometry(1e-3), SphereGeometry(0.5e-3));
    let d = DVec3::new(0.3e-3, -0.9e-3, 1.1e-3);
    let pi = Placed { shape: &a, orientation: DQuat::IDENTITY, center: DVec3::ZERO };
    let pj = Placed { shape: &b, orientation: DQuat::from_rotation_y(0.7), center: d };
    let c = convex_contact(&pi, &pj, None);
    assert!((c.gap - (d.length() - 1.5e-3)).abs() < 1e-18);
    assert!((c.normal - d.normalize()).length() < 1e-14);
    assert!((c.r_eff - 1e-3 * 0.5e-3 / 1.5e-3).abs() < 1e-15);
}

#[test]
fn rays_find_the_surface() {
    let e = EllipsoidGeometry(DVec3::new(3.0, 2.0, 1.0));
    assert!((e.ray_intersection(DVec3::ZERO, DVec3::X).unwrap() - 3.0).abs() < 1e-15);
    assert!((e.ray_intersection(DVec3::new(0.0, 0.0, 5.0), -DVec3::Z).unwrap() - 4.0).abs() < 1e-15);
    assert_eq!(e.ray_intersection(DVec3::new(0.0, 0.0, 5.0), DVec3::Z), None);
    assert_eq!(e.ray_intersection(DVec3::new(4.0, 0.0, 0.0), DVec3::Y), None);
}

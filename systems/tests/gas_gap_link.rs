//! The gas-gap system's per-contact link for ellipsoid pairs (`thermal::gas_gap_link`) against the
//! numerical integrals over the true surfaces: the contact record (branch vector, normal, lever,
//! gap, curvatures) and the bodies' orientations must rebuild the same geometry, anywhere in space.

use std::f64::consts::PI;

use thermobed_systems::contacts::Contact;
use thermobed_systems::geometry::{ellipsoid_ellipsoid, Ellipsoid};
use thermobed_systems::glam::{DQuat, DVec3};
use thermobed_systems::heat::conduction::hertz_contact_ellipse;
use thermobed_systems::heat::gas_gap::*;
use thermobed_systems::shape::Shape;
use thermobed_systems::thermal::{gas_gap_link, EllipsoidGasGap, GasGap, GasGapModel};

/// SplitMix64.
struct Rng(u64);
impl Rng {
    fn f(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.f()
    }
    fn quat(&mut self) -> DQuat {
        let (u1, u2, u3) = (self.f(), self.f(), self.f());
        let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
        let (t2, t3) = (2.0 * PI * u2, 2.0 * PI * u3);
        DQuat::from_xyzw(a * t2.sin(), a * t2.cos(), b * t3.sin(), b * t3.cos()).normalize()
    }
}

#[test]
fn ellipsoid_links_match_true_surface_integrals() {
    let mut rng = Rng(77);
    let (kf, ks, req) = (0.026, 1.0, 0.5e-3);
    let lens = GasGap {
        model: GasGapModel::FluidLens { shell_thickness: 0.4, min_gap: 27.5e-9, ellipsoids: Default::default() },
        bed_porosity: 0.4,
    };
    let cone = GasGap {
        model: GasGapModel::VoronoiCone {
            porosity: Some(0.4),
            cutoff_gap: 0.4,
            ellipsoids: Default::default(),
            faces: Default::default(),
            tubes: Default::default(),
        },
        bed_porosity: 0.4,
    };
    let mut worst: (f64, f64) = (0.0, 0.0);
    for _ in 0..100 {
        let axes = |al: f64| {
            let b = req / al.cbrt();
            DVec3::new(al * b, b, b)
        };
        let (si, sj) = (axes(4f64.powf(rng.range(-1.0, 1.0))), axes(4f64.powf(rng.range(-1.0, 1.0))));
        let (qi, qj) = (rng.quat(), rng.quat());
        let dir = rng.quat() * DVec3::X;
        let smin = si.min_element().min(sj.min_element());
        let target = if rng.f() < 0.3 {
            -smin * 10f64.powf(rng.range(-5.0, -3.0))
        } else {
            smin * 10f64.powf(rng.range(-6.0, -0.5))
        };
        // Body i away from the origin: the link must not depend on where the pair is.
        let xi = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)) * 1e-2;
        let ei = Ellipsoid::new(xi, qi, si);
        let mut dist = ei.support_distance(dir) + Ellipsoid::new(DVec3::ZERO, qj, sj).support_distance(-dir) + target;
        let mut c = ellipsoid_ellipsoid(&ei, &Ellipsoid::new(xi + dist * dir, qj, sj), None);
        for _ in 0..6 {
            dist += target - c.gap;
            c = ellipsoid_ellipsoid(&ei, &Ellipsoid::new(xi + dist * dir, qj, sj), Some(c.normal));
        }
        let ej = Ellipsoid::new(xi + dist * dir, qj, sj);
        let record = Contact {
            i: 0,
            j: 1,
            slot: 0,
            normal: c.normal,
            gap: c.gap,
            lever_i: c.lever_i,
            r_eff: c.r_eff,
            relative_curvature: c.relative_curvature.map(|k| k as f32),
            surface_curvature: [c.curvature_i.gaussian().sqrt() as f32, c.curvature_j.gaussian().sqrt() as f32],
            normal_force: 0.0,
        };
        let branch = ej.center - ei.center;
        // The contact radius as the link takes it: from the record's (single-precision) curvatures.
        let rc = if c.gap < 0.0 {
            let (a, b) = hertz_contact_ellipse(-c.gap, record.relative_curvature());
            (a * b).sqrt()
        } else {
            0.0
        };
        let (shi, shj) = (Shape::Ellipsoid { semi_axes: si }, Shape::Ellipsoid { semi_axes: sj });
        let gl = gas_gap_link(&record, branch, &shi, &shj, qi, qj, ks, ks, kf, &lens, 1.0);
        let gv = gas_gap_link(&record, branch, &shi, &shj, qi, qj, ks, ks, kf, &cone, 1.0);
        // Equal volumes: the shell (0.4 R_eq) goes on whichever equivalent radius rounds larger.
        let on_i = shi.equivalent_radius() >= shj.equivalent_radius();
        let lr = fluid_lens_ellipsoid_reference(&ei, &ej, &c, rc, kf, 0.4 * req, 27.5e-9, on_i, 24);
        let local = LocalPair::from_contact(&c, rc);
        let vr = voronoi_cone_ellipsoid_reference(&ei, &ej, &c, &local, ks, ks, kf, 0.4, 24);
        let e = |a: f64, b: f64| if b > 0.0 { ((a - b) / b).abs() } else { a };
        worst = (worst.0.max(e(gl, lr)), worst.1.max(e(gv, vr)));
        // `ellipsoids: EquivalentSpheres` is the local form (to round-off: the link rebuilds the local
        // pair from the contact record).
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
        let (lens_eq, cone_eq) = (
            with_ellipsoids(&lens, EllipsoidGasGap::EquivalentSpheres),
            with_ellipsoids(&cone, EllipsoidGasGap::EquivalentSpheres),
        );
        let shell = 0.4 * shi.equivalent_radius().max(shj.equivalent_radius());
        // The local pair as the link rebuilds it from the record.
        let [gi, gj] = record.surface_curvature();
        let local_rec = LocalPair {
            gap: c.gap,
            contact_radius: rc,
            relative_curvature: record.relative_curvature(),
            curvature_i: [gi; 2],
            curvature_j: [gj; 2],
        };
        let (a, b) = (
            gas_gap_link(&record, branch, &shi, &shj, qi, qj, ks, ks, kf, &lens_eq, 1.0),
            fluid_lens_local(&local_rec, kf, shell, 27.5e-9, on_i),
        );
        assert!(close(a, b), "lens, equivalent spheres: {a} vs {b}");
        let eq = local_rec.equivalent_spheres();
        let expect_cone =
            if eq.gap() > 0.4 * 0.5 * (eq.r1 + eq.r2) { 0.0 } else { voronoi_cone_local(&local_rec, ks, ks, kf, 0.4) };
        let a = gas_gap_link(&record, branch, &shi, &shj, qi, qj, ks, ks, kf, &cone_eq, 1.0);
        assert!(close(a, expect_cone), "cone, equivalent spheres: {a} vs {expect_cone}");
    }
    println!(
        "gas_gap_link vs true-surface references (100 pairs): lens worst {:.2} %, cone worst {:.2} %",
        100.0 * worst.0,
        100.0 * worst.1
    );
    assert!(worst.0 < 0.05 && worst.1 < 0.05, "{worst:?}");
}

fn with_ellipsoids(g: &GasGap, e: EllipsoidGasGap) -> GasGap {
    let model = match g.model {
        GasGapModel::VoronoiCone { porosity, cutoff_gap, .. } => GasGapModel::VoronoiCone {
            porosity,
            cutoff_gap,
            ellipsoids: e,
            faces: Default::default(),
            tubes: Default::default(),
        },
        GasGapModel::FluidLens { shell_thickness, min_gap, .. } => {
            GasGapModel::FluidLens { shell_thickness, min_gap, ellipsoids: e }
        }
    };
    GasGap { model, ..*g }
}

/// Spheres take the sphere forms whatever `ellipsoids` says.
#[test]
fn sphere_links_ignore_the_ellipsoid_option() {
    let (si, sj) = (Shape::Sphere { radius: 1e-3 }, Shape::Sphere { radius: 0.7e-3 });
    for gap in [-1e-6, 1e-6, 1e-4] {
        let n = DVec3::new(0.3, -0.2, 0.9).normalize();
        let d = 1.7e-3 + gap;
        let record = Contact {
            i: 0,
            j: 1,
            slot: 0,
            normal: n,
            gap,
            lever_i: (1e-3 + 0.5 * gap) * n,
            r_eff: 0.7e-3 / 1.7,
            relative_curvature: [(1.7 / 0.7e-3) as f32; 2],
            surface_curvature: [1e3, (1.0 / 0.7e-3) as f32],
            normal_force: 0.0,
        };
        for model in [
            GasGapModel::FluidLens { shell_thickness: 0.4, min_gap: 27.5e-9, ellipsoids: EllipsoidGasGap::Surface },
            GasGapModel::VoronoiCone {
                porosity: None,
                cutoff_gap: 0.4,
                ellipsoids: EllipsoidGasGap::Surface,
                faces: Default::default(),
                tubes: Default::default(),
            },
        ] {
            let g = GasGap { model, bed_porosity: 0.4 };
            let a = gas_gap_link(&record, d * n, &si, &sj, DQuat::IDENTITY, DQuat::IDENTITY, 1.0, 1.0, 0.026, &g, 1.0);
            let b = gas_gap_link(
                &record,
                d * n,
                &si,
                &sj,
                DQuat::IDENTITY,
                DQuat::IDENTITY,
                1.0,
                1.0,
                0.026,
                &with_ellipsoids(&g, EllipsoidGasGap::EquivalentSpheres),
                1.0,
            );
            assert!(a > 0.0 && a == b, "{model:?} gap {gap}: {a} vs {b}");
        }
    }
}

//! The Voronoi prism gas-gap kernel: fast form against its adaptive reference, the uniform-medium
//! limit, and the exact conduction of a simple-cubic cell.

use std::f64::consts::PI;

use thermobed_systems::heat::gas_gap::{GapGas, SpherePair};
use thermobed_systems::heat::prism::{voronoi_prism, voronoi_prism_reference, DEFAULT_SPREADING};

/// SplitMix64, so the tests need no extra crate.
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
}

fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

/// Random sphere pairs: touching (with a contact disc up to 0.1 of the smaller radius) and apart
/// (gaps up to one mean radius), radius ratio up to 3, faces from inside the contact to past the
/// larger sphere's rim, k_s/k_f from 0.5 to 1000, with and without a temperature jump.
fn random_cases(n: usize) -> Vec<(SpherePair, f64, f64, GapGas, f64, Option<f64>)> {
    let mut rng = Rng(7);
    (0..n)
        .map(|k| {
            let r1 = 1e-3 * rng.range(0.5, 1.5);
            let r2 = r1 * rng.range(1.0 / 3.0, 3.0);
            let touching = k % 2 == 0;
            let (d, rc) = if touching {
                let rc = 10f64.powf(rng.range(-4.0, -1.0)) * r1.min(r2);
                let delta = rc * rc * (r1 + r2) / (r1 * r2);
                (r1 + r2 - delta, rc)
            } else {
                (r1 + r2 + 0.5 * (r1 + r2) * 10f64.powf(rng.range(-5.0, 0.0)), 0.0)
            };
            let f = 0.5 * (r1 + r2) * rng.range(0.3, 1.6);
            let kf = 0.026;
            let gas = GapGas { k: kf, jump: if k % 3 == 0 { 1e-7 * rng.range(0.0, 3.0) } else { 0.0 } };
            let k1 = kf * 10f64.powf(rng.range(-0.3, 3.0));
            let k2 = kf * 10f64.powf(rng.range(-0.3, 3.0));
            let spreading = if k % 5 == 4 { None } else { Some(DEFAULT_SPREADING) };
            (SpherePair::new(r1, r2, d, rc), k1, k2, gas, f, spreading)
        })
        .collect()
}

#[test]
fn fast_form_follows_the_reference() {
    let mut worst = 0.0f64;
    for (p, k1, k2, gas, f, s) in random_cases(400) {
        let fast = voronoi_prism(&p, k1, k2, gas, f, s);
        let reference = voronoi_prism_reference(&p, k1, k2, gas, f, s);
        assert!(reference > 0.0 || f <= p.contact_radius, "{p:?} f {f}");
        if reference > 0.0 {
            worst = worst.max(rel(fast, reference));
        }
    }
    println!("worst fast/reference deviation over 400 pairs: {worst:.2e}");
    assert!(worst < 1e-5, "worst {worst:.2e}");
}

#[test]
fn the_pair_order_does_not_matter() {
    for (p, k1, k2, gas, f, s) in random_cases(60) {
        let q = SpherePair::new(p.r2, p.r1, p.distance, p.contact_radius);
        let a = voronoi_prism(&p, k1, k2, gas, f, s);
        let b = voronoi_prism(&q, k2, k1, gas, f, s);
        assert!(rel(a, b) < 1e-9, "{a} {b}");
    }
}

/// With solids as conductive as the gas every tube is uniform: G = k_f π (f² − r_c²)/(h₁ + h₂),
/// the two-point flux of the Voronoi face (h₁ + h₂ = d for a separated pair), whatever the
/// spreading constant.
#[test]
fn a_uniform_medium_gives_the_two_point_flux() {
    for (p, _, _, gas, f, s) in random_cases(200) {
        let kf = gas.k;
        let g = voronoi_prism(&p, kf, kf, kf, f, s);
        let (length, rin) = if p.touching() {
            let rc = p.contact_radius;
            ((p.r1 * p.r1 - rc * rc).sqrt() + (p.r2 * p.r2 - rc * rc).sqrt(), rc)
        } else {
            (p.distance, 0.0)
        };
        let expected = kf * PI * (f * f - rin * rin) / length;
        if f > rin {
            assert!(rel(g, expected) < 1e-9, "{p:?}: {g} against {expected}");
        }
    }
}

/// The spreading constant against the exact conduction of a simple-cubic cell of touching
/// spheres (point contacts, k_f = 1, heat along a lattice axis). The exact k_e/k_f are printed by
/// `python3 benches/cell_fd.py` (three grids, Richardson-extrapolated; ± is the spread of the
/// estimates). The cell's square face (side 2R) enters as the circle of its area.
#[test]
fn spreading_follows_the_exact_simple_cubic_cell() {
    let exact = [(10.0, 3.475), (38.0, 6.298), (100.0, 8.888), (1000.0, 16.148)];
    let r = 1.0;
    let pair = SpherePair::new(r, r, 2.0 * r * (1.0 - 1e-15), 0.0);
    let f = 2.0 * r / PI.sqrt();
    for (kappa, ke) in exact {
        let with = voronoi_prism(&pair, kappa, kappa, 1.0, f, Some(DEFAULT_SPREADING)) / (2.0 * r);
        let without = voronoi_prism(&pair, kappa, kappa, 1.0, f, None) / (2.0 * r);
        println!(
            "kappa {kappa}: exact {ke}, prism {without:.3} ({:.3}), with spreading {with:.3} ({:.3})",
            without / ke,
            with / ke
        );
        assert!(rel(with, ke) < 0.02, "kappa {kappa}: {with} against {ke}");
        // Plain tubes miss a large part of the heat near the point contact.
        assert!(without < 0.86 * ke);
    }
    // A wide contact disc (r_c = 0.05 R, the spheres flattened to it; the Batchelor–O'Brien
    // contact 2 k_s r_c beside the gas): the spreading limit then over-predicts the cell, as
    // documented (the disc's own constriction also feeds the gas beside it).
    let exact_disc = [(10.0, 3.509), (38.0, 6.651), (100.0, 10.678), (1000.0, 54.478)];
    let rc = 0.05 * r;
    let d = (r * r - rc * rc).sqrt();
    let disc = SpherePair::new(r, r, 2.0 * d, rc);
    let f = 2.0 * d / PI.sqrt();
    for (kappa, ke) in exact_disc {
        let g = voronoi_prism(&disc, kappa, kappa, 1.0, f, Some(DEFAULT_SPREADING)) + 2.0 * kappa * rc;
        let model = g / (2.0 * d);
        println!("r_c 0.05 R, kappa {kappa}: exact {ke}, prism + contact {model:.3} ({:.3})", model / ke);
        assert!(model > ke && model < 1.25 * ke, "kappa {kappa}: {model} against {ke}");
    }
}

/// The solid of a sphere inside a half-cylinder on its axis, against a direct quadrature, and the
/// sharing factor: 1 on the simple-cubic lattice (each half-cylinder holds a whole hemisphere),
/// below 1 where half-cylinders overlap inside the sphere.
#[test]
fn solid_in_half_cylinder_and_sharing() {
    use thermobed_systems::heat::prism::{prism_sharing, solid_in_half_cylinder};
    let r = 1.0;
    for (f, h) in [(0.3, 2.0), (0.7, 0.95), (0.7, 0.4), (1.3, 0.999), (2.0, 1.5), (0.9, 0.6)] {
        let n = 200_000;
        let a = f64::min(f, r);
        let direct: f64 = (0..n)
            .map(|k| {
                let rho = (k as f64 + 0.5) / n as f64 * a;
                2.0 * PI * rho * f64::min(((r * r - rho * rho) as f64).max(0.0).sqrt(), h) * a / n as f64
            })
            .sum();
        let closed = solid_in_half_cylinder(r, f, h);
        assert!(rel(closed, direct) < 1e-6, "f {f}, h {h}: {closed} against {direct}");
    }
    // Simple-cubic: six faces of side 2R at d = 2R.
    let f = 2.0 * r / PI.sqrt();
    let pairs: Vec<(usize, usize, f64, f64)> = (1..=6).map(|j| (0, j, 2.0 * r, f)).collect();
    let radius = vec![r; 7];
    let lambda = prism_sharing(&radius, pairs.iter().copied());
    assert!((lambda[0] - 1.0).abs() < 1e-12, "simple cubic: {}", lambda[0]);
    // Twelve close neighbours (face-centred cubic, d = 2R, rhombic-dodecahedron faces of area
    // 2√2 R²): the half-cylinders overlap, λ < 1.
    let f = (2.0 * 2f64.sqrt() * r * r / PI).sqrt();
    let pairs: Vec<(usize, usize, f64, f64)> = (1..=12).map(|j| (0, j, 2.0 * r, f)).collect();
    let radius = vec![r; 13];
    let lambda = prism_sharing(&radius, pairs);
    println!("fcc sharing factor {:.4}", lambda[0]);
    assert!(lambda[0] < 0.9 && lambda[0] > 0.5, "fcc: {}", lambda[0]);
}

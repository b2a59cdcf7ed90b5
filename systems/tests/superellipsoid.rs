//! The superellipsoid through the convex-shape interface: the conformance check, the mass
//! properties and curvature bounds against independent integrals and dense samplings, the p = 2
//! limit against the ellipsoid, and the generic narrowphase between superellipsoids against a
//! derivative-free maximisation of the separation over normals.

use std::time::Instant;

use thermobed_systems::geometry::convex::{check_convex_shape, convex_contact, ConvexShape, EllipsoidGeometry, Placed};
use thermobed_systems::geometry::superellipsoid::SuperellipsoidGeometry;
use thermobed_systems::glam::{DQuat, DVec3};
use thermobed_systems::heat::radiation::ellipsoid_area_numerical;

mod common;
use common::Rng;

fn se(a: f64, b: f64, c: f64, p: f64) -> SuperellipsoidGeometry {
    SuperellipsoidGeometry { semi_axes: DVec3::new(a, b, c), exponent: p }
}

/// `n` quasi-uniform unit vectors (the Fibonacci sphere).
fn fibonacci(n: usize) -> Vec<DVec3> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|k| {
            let z = 1.0 - (2.0 * k as f64 + 1.0) / n as f64;
            let rho = (1.0 - z * z).sqrt();
            let phi = golden * k as f64;
            DVec3::new(rho * phi.cos(), rho * phi.sin(), z)
        })
        .collect()
}

/// The surface point along the unit direction u from the centre (the star form).
fn star_point(g: &SuperellipsoidGeometry, u: DVec3) -> DVec3 {
    let p = g.exponent;
    let z = (u / g.semi_axes).abs();
    let f = z.x.powf(p) + z.y.powf(p) + z.z.powf(p);
    u * f.powf(-1.0 / p)
}

const AXES: [[f64; 3]; 2] = [[1e-3, 1e-3, 1e-3], [2e-3, 1e-3, 0.7e-3]];
const EXPONENTS: [f64; 6] = [2.0, 2.5, 3.0, 4.0, 8.0, 10.0];

#[test]
fn superellipsoids_pass_the_conformance_check() {
    for s in AXES {
        for p in EXPONENTS {
            let g = se(s[0], s[1], s[2], p);
            check_convex_shape(&g, 4000).unwrap_or_else(|e| panic!("p = {p}, semi-axes {s:?}: {e}"));
        }
    }
}

#[test]
fn at_p_2_it_is_the_ellipsoid() {
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    for s in [DVec3::splat(1e-3), DVec3::new(2e-3, 1e-3, 0.7e-3), DVec3::new(0.6e-3, 0.9e-3, 0.5e-3)] {
        let g = SuperellipsoidGeometry { semi_axes: s, exponent: 2.0 };
        let e = EllipsoidGeometry(s);
        assert_eq!(g.volume(), e.volume());
        assert_eq!(g.inertia_per_mass(), e.inertia_per_mass());
        assert_eq!(g.bounding_radius(), e.bounding_radius());
        assert_eq!(g.equivalent_radius(), e.equivalent_radius());
        assert_eq!(g.min_curvature_radius(), e.min_curvature_radius());
        assert_eq!(g.max_contact_radius(), e.max_contact_radius());
        assert_eq!(g.min_half_width(), e.min_half_width());
        for _ in 0..100 {
            let n = rng.unit();
            let (t1, t2) = n.any_orthonormal_pair();
            assert_eq!(g.support(n), e.support(n));
            assert_eq!(g.radii_of_curvature(n, t1, t2), e.radii_of_curvature(n, t1, t2));
            let o = 3e-3 * rng.unit();
            let u = rng.unit();
            assert_eq!(g.ray_intersection(o, u), e.ray_intersection(o, u));
        }
        // The area is the exact ellipsoid's, not Thomsen's approximation.
        let exact = ellipsoid_area_numerical(s.x, s.y, s.z, 128);
        let rel = (g.surface_area() - exact).abs() / exact;
        let thomsen = (e.surface_area() - exact) / exact;
        println!("p = 2, {s}: area off the exact ellipsoid by {rel:.1e}; Thomsen's by {thomsen:.1e}");
        assert!(rel < 1e-11);
    }
    // Just above p = 2 the general formulas approach the ellipsoid.
    let s = DVec3::new(2e-3, 1e-3, 0.7e-3);
    let (g, e) = (SuperellipsoidGeometry { semi_axes: s, exponent: 2.0 + 1e-9 }, EllipsoidGeometry(s));
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    assert!(rel(g.volume(), e.volume()) < 1e-8);
    assert!(rel(g.inertia_per_mass().x, e.inertia_per_mass().x) < 1e-8);
    assert!(rel(g.bounding_radius(), e.bounding_radius()) < 1e-8);
    assert!(rel(g.min_curvature_radius(), e.min_curvature_radius()) < 1e-6);
    let n = DVec3::new(0.3, -0.5, 0.8).normalize();
    assert!((g.support(n) - e.support(n)).length() < 1e-8 * s.x);
}

/// ∫₀¹ f by the midpoint rule on `n` cells after x = 1 − (1 − v)^k, which removes the endpoint
/// singularity (1 − x)^{1/p} of the cross-section integrals.
fn integral01(f: impl Fn(f64) -> f64, n: usize) -> f64 {
    let k = 4.0;
    (0..n)
        .map(|i| {
            let v = (i as f64 + 0.5) / n as f64;
            let x = 1.0 - (1.0 - v).powf(k);
            f(x) * k * (1.0 - v).powf(k - 1.0)
        })
        .sum::<f64>()
        / n as f64
}

#[test]
fn volume_and_inertia_match_the_cross_section_integrals() {
    for p in [2.5, 3.0, 4.0, 8.0, 10.0] {
        let g = se(2e-3, 1e-3, 0.7e-3, p);
        let s = g.semi_axes;
        // Unit octant: the section at height x is a 2-D superellipse of radius ρ = (1 − xᵖ)^{1/p},
        // area ρ² A₂ with A₂ = ∫₀¹ (1 − yᵖ)^{1/p} dy; ∫ x² over the octant = ∫ x² ρ² A₂ dx.
        let rho2 = |x: f64| (1.0 - x.powf(p)).max(0.0).powf(2.0 / p);
        let a2 = integral01(|y| (1.0 - y.powf(p)).max(0.0).powf(1.0 / p), 200_000);
        let iv = a2 * integral01(rho2, 200_000);
        let ix = a2 * integral01(|x| x * x * rho2(x), 200_000);
        let v = 8.0 * s.x * s.y * s.z * iv;
        let k = ix / iv;
        let j = DVec3::new(s.y * s.y + s.z * s.z, s.x * s.x + s.z * s.z, s.x * s.x + s.y * s.y) * k;
        let dv = (g.volume() - v).abs() / v;
        let dj = ((g.inertia_per_mass() - j) / j).abs().max_element();
        println!("p = {p}: volume off the integral by {dv:.1e}, inertia by {dj:.1e} (K = {k:.6})");
        assert!(dv < 1e-9 && dj < 1e-9);
    }
    // Towards the box: V → 8abc from below, increasing with p.
    let mut last = 0.0;
    for p in [2.0, 3.0, 10.0, 100.0, 1e4] {
        let g = se(2e-3, 1e-3, 0.7e-3, p);
        let ratio = g.volume() / (8.0 * 2e-3 * 1e-3 * 0.7e-3);
        assert!(ratio > last && ratio < 1.0, "p = {p}: V/8abc = {ratio}");
        last = ratio;
    }
    assert!(1.0 - last < 1e-6, "p = 1e4: V/8abc = {last}");
}

#[test]
fn bounding_radius_bounds_the_dense_support_points() {
    let dirs = fibonacci(400_000);
    for s in AXES {
        for p in [2.5, 3.0, 4.0, 8.0, 10.0] {
            let g = se(s[0], s[1], s[2], p);
            let r = g.bounding_radius();
            let far = dirs.iter().map(|&n| g.support(n).length()).fold(0.0, f64::max);
            println!("p = {p}, {s:?}: bounding radius {r:.9e}, densest support point {far:.9e}");
            assert!(far <= r * (1.0 + 1e-12) && far >= r * (1.0 - 1e-5));
        }
    }
}

/// The area of the octant's triangulated cube-sphere (`m` × `m` squares on each of the three cube
/// faces, vertices projected radially onto the surface) times 8.
fn mesh_area(g: &SuperellipsoidGeometry, m: usize) -> f64 {
    let mut total = 0.0;
    for face in 0..3 {
        let pt = |i: usize, j: usize| {
            let (s, t) = (i as f64 / m as f64, j as f64 / m as f64);
            let mut c = [0.0; 3];
            c[face] = 1.0;
            c[(face + 1) % 3] = s;
            c[(face + 2) % 3] = t;
            star_point(g, DVec3::from_array(c).normalize())
        };
        let rows: Vec<Vec<DVec3>> = (0..=m).map(|i| (0..=m).map(|j| pt(i, j)).collect()).collect();
        for i in 0..m {
            for j in 0..m {
                let (p00, p10, p01, p11) = (rows[i][j], rows[i + 1][j], rows[i][j + 1], rows[i + 1][j + 1]);
                total += 0.5 * (p10 - p00).cross(p11 - p00).length() + 0.5 * (p11 - p00).cross(p01 - p00).length();
            }
        }
    }
    8.0 * total
}

#[test]
fn surface_area_converges_and_matches_a_fine_mesh() {
    // The sphere, exactly.
    let g = se(1e-3, 1e-3, 1e-3, 2.0);
    let sphere = 4.0 * std::f64::consts::PI * 1e-6;
    assert!((g.surface_area() - sphere).abs() < 1e-13 * sphere);
    assert!((g.surface_area_quadrature(24) - sphere).abs() < 1e-13 * sphere);
    for s in AXES {
        for p in [2.5, 3.0, 4.0, 8.0, 10.0] {
            let g = se(s[0], s[1], s[2], p);
            let reference = g.surface_area_quadrature(160);
            let conv: Vec<String> = [8, 12, 16, 24, 32, 48]
                .iter()
                .map(|&n| format!("{n}: {:.1e}", (g.surface_area_quadrature(n) - reference).abs() / reference))
                .collect();
            let (m1, m2) = (mesh_area(&g, 400), mesh_area(&g, 800));
            let mesh = (4.0 * m2 - m1) / 3.0;
            let rel = (g.surface_area() - reference).abs() / reference;
            let vs_mesh = (reference - mesh).abs() / reference;
            println!(
                "p = {p}, {s:?}: area {:.10e} m², off N = 160 by {rel:.1e}, off the Richardson mesh by {vs_mesh:.1e} \
                 (mesh 800: {:.1e}); convergence {}",
                g.surface_area(),
                (reference - m2).abs() / reference,
                conv.join(", ")
            );
            assert!(rel < 1e-7, "p = {p}, {s:?}: off by {rel:e}");
            assert!(vs_mesh < 1e-6, "p = {p}, {s:?}: off the mesh by {vs_mesh:e}");
        }
    }
}

/// Principal radii from the implicit surface F = Σ|x_i/a_i|ᵖ = 1: the curvatures are the eigenvalues
/// of P ∇²F P / |∇F| on the tangent plane (∇²F diagonal, p(p−1)|x_i/a_i|^{p−2}/a_i²).
fn smallest_implicit_radius(g: &SuperellipsoidGeometry, x: DVec3) -> f64 {
    let p = g.exponent;
    let a = g.semi_axes;
    let z = x / a;
    let grad =
        p * z.signum() * DVec3::new(z.x.abs().powf(p - 1.0), z.y.abs().powf(p - 1.0), z.z.abs().powf(p - 1.0)) / a;
    let hess =
        p * (p - 1.0) * DVec3::new(z.x.abs().powf(p - 2.0), z.y.abs().powf(p - 2.0), z.z.abs().powf(p - 2.0)) / (a * a);
    let n = grad.normalize();
    let (t1, t2) = n.any_orthonormal_pair();
    let k = |u: DVec3, v: DVec3| (hess * u).dot(v) / grad.length();
    let (k11, k12, k22) = (k(t1, t1), k(t1, t2), k(t2, t2));
    let kmax = 0.5 * (k11 + k22) + (0.25 * (k11 - k22).powi(2) + k12 * k12).sqrt();
    1.0 / kmax
}

#[test]
fn min_curvature_radius_matches_dense_sampling() {
    let dirs = fibonacci(400_000);
    for s in AXES.iter().chain(&[[1e-3, 1e-3, 0.25e-3], [1.5e-3, 0.7e-3, 0.4e-3]]) {
        for p in [2.01, 2.5, 3.0, 4.0, 8.0, 10.0] {
            let g = se(s[0], s[1], s[2], p);
            let r = g.min_curvature_radius();
            let by_normals = dirs
                .iter()
                .map(|&n| {
                    let (t1, t2) = n.any_orthonormal_pair();
                    let (c11, c12, c22) = g.radii_of_curvature(n, t1, t2);
                    0.5 * (c11 + c22) - (0.25 * (c11 - c22).powi(2) + c12 * c12).sqrt()
                })
                .fold(f64::INFINITY, f64::min);
            let by_points =
                dirs.iter().map(|&u| smallest_implicit_radius(&g, star_point(&g, u))).fold(f64::INFINITY, f64::min);
            println!(
                "p = {p}, {s:?}: min radius {r:.8e}; dense normals {:+.1e}, dense surface points {:+.1e} relative",
                by_normals / r - 1.0,
                by_points / r - 1.0
            );
            // The samplings can only find larger minima; the search must not be above either.
            assert!(r <= by_normals * (1.0 + 1e-9) && r <= by_points * (1.0 + 1e-9));
            assert!(r >= by_normals.min(by_points) * (1.0 - 1e-3));
        }
    }
}

#[test]
fn timings_of_area_and_min_radius() {
    let g = se(2e-3, 1e-3, 0.7e-3, 4.0);
    let t = Instant::now();
    let mut acc = 0.0;
    for k in 0..2000 {
        acc += se(2e-3, 1e-3, 0.7e-3, 3.0 + k as f64 * 1e-4).surface_area();
    }
    let area_us = t.elapsed().as_secs_f64() / 2000.0 * 1e6;
    let t = Instant::now();
    for k in 0..50 {
        acc += se(2e-3, 1e-3, 0.7e-3, 3.0 + k as f64 * 1e-3).min_curvature_radius();
    }
    let radius_us = t.elapsed().as_secs_f64() / 50.0 * 1e6;
    println!("surface_area {area_us:.1} µs, min_curvature_radius {radius_us:.0} µs per call ({acc:e}, {g:?})");
}

#[test]
fn rays_find_the_surface() {
    let g = se(3.0, 2.0, 1.0, 4.0);
    assert!((g.ray_intersection(DVec3::ZERO, DVec3::X).unwrap() - 3.0).abs() < 1e-15);
    assert!((g.ray_intersection(DVec3::new(0.0, 0.0, 5.0), -DVec3::Z).unwrap() - 4.0).abs() < 1e-14);
    assert_eq!(g.ray_intersection(DVec3::new(0.0, 0.0, 5.0), DVec3::Z), None);
    assert_eq!(g.ray_intersection(DVec3::new(4.0, 0.0, 0.0), DVec3::Y), None);
    // Through the box-like corner region: a ray along the diagonal from outside and from inside.
    let d = DVec3::ONE.normalize();
    let corner = star_point(&g, d);
    let t = g.ray_intersection(-5.0 * d, d).unwrap();
    assert!((t - (5.0 - corner.length())).abs() < 1e-13 * 5.0);
    let t = g.ray_intersection(0.5 * corner, d).unwrap();
    assert!((t - 0.5 * corner.length()).abs() < 1e-14 * 5.0);
    // Random chords: the hit lies on the surface, and the ray misses exactly when a dense march
    // along it never enters.
    let mut rng = Rng(0xdead_beef_cafe_f00d);
    for p in [2.5, 4.0, 10.0] {
        let g = se(2.0, 1.0, 0.7, p);
        for _ in 0..2000 {
            let o = 3.0 * rng.unit();
            let u = rng.unit();
            let inside = |t: f64| {
                let z = ((o + t * u) / g.semi_axes).abs();
                z.x.powf(p) + z.y.powf(p) + z.z.powf(p) < 1.0
            };
            let first = (0..6000).map(|k| k as f64 * 1e-3).find(|&t| inside(t));
            match (g.ray_intersection(o, u), first) {
                (Some(t), Some(t0)) => {
                    assert!(t <= t0 + 1e-12 && t >= t0 - 1e-3 - 1e-12, "p = {p}: hit at {t}, march enters at {t0}");
                    let x = o + t * u;
                    let z = (x / g.semi_axes).abs();
                    let f = (z.x.powf(p) + z.y.powf(p) + z.z.powf(p)).powf(1.0 / p);
                    assert!((f - 1.0).abs() < 1e-13, "p = {p}: hit off the surface by {:e}", f - 1.0);
                }
                (None, None) => {}
                // A grazing chord shorter than the march step may be missed by the march.
                (Some(t), None) => {
                    let x = o + t * u;
                    assert!(!inside(t + 1e-3) && !inside(t - 1e-3), "p = {p}: a chord at {t} the march missed");
                    let _ = x;
                }
                (None, Some(t0)) => panic!("p = {p}: the ray misses but the march enters at {t0}"),
            }
        }
    }
}

/// The maximum over unit normals of g(n) = n·d − h_i(n) − h_j(−n), derivative-free: the best of
/// `samples` quasi-uniform normals, then Nelder–Mead on the sphere from the best four.
fn separation_by_search(i: &Placed, j: &Placed, samples: &[DVec3]) -> (f64, DVec3) {
    let d = j.center - i.center;
    let g = |n: DVec3| {
        let n = n.normalize();
        let hi = n.dot(i.orientation * i.shape.support(i.orientation.inverse() * n));
        let hj = (-n).dot(j.orientation * j.shape.support(j.orientation.inverse() * -n));
        n.dot(d) - hi - hj
    };
    let mut scored: Vec<(f64, DVec3)> = samples.iter().map(|&n| (g(n), n)).collect();
    scored.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut best = scored[0];
    for &(_, n0) in scored.iter().take(4) {
        let (t1, t2) = n0.any_orthonormal_pair();
        let at = |x: [f64; 2]| n0 + x[0] * t1 + x[1] * t2;
        let f = |x: [f64; 2]| -g(at(x));
        let size = 0.05;
        let mut s = [[0.0, 0.0], [size, 0.0], [0.0, size]];
        let mut v = s.map(f);
        for _ in 0..3000 {
            let mut idx = [0, 1, 2];
            idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
            let (b, m, w) = (idx[0], idx[1], idx[2]);
            let c = [0.5 * (s[b][0] + s[m][0]), 0.5 * (s[b][1] + s[m][1])];
            let pt = |k: f64| [c[0] + k * (s[w][0] - c[0]), c[1] + k * (s[w][1] - c[1])];
            let r = pt(-1.0);
            let fr = f(r);
            if fr < v[b] {
                let e = pt(-2.0);
                let fe = f(e);
                (s[w], v[w]) = if fe < fr { (e, fe) } else { (r, fr) };
            } else if fr < v[m] {
                (s[w], v[w]) = (r, fr);
            } else {
                let k = if fr < v[w] { -0.5 } else { 0.5 };
                let cc = pt(k);
                let fc = f(cc);
                if fc < v[w].min(fr) {
                    (s[w], v[w]) = (cc, fc);
                } else {
                    for q in [m, w] {
                        s[q] = [0.5 * (s[q][0] + s[b][0]), 0.5 * (s[q][1] + s[b][1])];
                        v[q] = f(s[q]);
                    }
                }
            }
            let width = (s[w][0] - s[b][0]).abs().max((s[w][1] - s[b][1]).abs());
            if width < 1e-15 {
                break;
            }
        }
        let k = (0..3).min_by(|&a, &b| v[a].total_cmp(&v[b])).unwrap();
        if -v[k] > best.0 {
            best = (-v[k], at(s[k]).normalize());
        }
    }
    best
}

struct Tally {
    pairs: usize,
    converged: usize,
    iterations: Vec<u32>,
    worst_gap: f64,
    worst_normal: f64,
    bad: usize,
    bad_converged: usize,
}

impl Tally {
    fn new() -> Self {
        Tally {
            pairs: 0,
            converged: 0,
            iterations: Vec::new(),
            worst_gap: 0.0,
            worst_normal: 0.0,
            bad: 0,
            bad_converged: 0,
        }
    }
    fn report(&self, what: &str) {
        let mut it = self.iterations.clone();
        it.sort_unstable();
        let mean = it.iter().map(|&k| k as f64).sum::<f64>() / it.len() as f64;
        println!(
            "{what}: {}/{} converged; iterations mean {mean:.1}, median {}, max {}; worst gap error {:.1e} of the \
             size, worst normal difference {:.1e}; {} pairs off the search by more than 1e-9",
            self.converged,
            self.pairs,
            it[it.len() / 2],
            it[it.len() - 1],
            self.worst_gap,
            self.worst_normal,
            self.bad
        );
    }
}

/// convex_contact against the derivative-free search for one pair; returns the gap error.
fn compare(ti: &mut Tally, pi: &Placed, pj: &Placed, samples: &[DVec3], label: &str) {
    let c = convex_contact(pi, pj, None);
    let (g_ref, n_ref) = separation_by_search(pi, pj, samples);
    let scale = pi.shape.bounding_radius() + pj.shape.bounding_radius();
    let dg = (c.gap - g_ref) / scale;
    ti.pairs += 1;
    ti.iterations.push(c.iterations);
    if c.converged {
        ti.converged += 1;
    }
    // The Newton answer must be at least as good as the search (it is the maximum), and close to it.
    if dg.abs() > 1e-9 || !c.converged {
        let ni = (pi.orientation.inverse() * c.normal).abs().min_element();
        let nj = (pj.orientation.inverse() * c.normal).abs().min_element();
        println!(
            "  {label}: converged {} after {} iterations, gap {:e} vs searched {g_ref:e} ({dg:+.1e} of the size), \
             normals differ by {:.1e}; smallest body-frame normal component {:.1e}",
            c.converged,
            c.iterations,
            c.gap,
            (c.normal - n_ref).length(),
            ni.min(nj)
        );
        ti.bad += 1;
        if c.converged {
            ti.bad_converged += 1;
        }
    }
    if c.converged {
        assert!(((c.point_j - c.point_i) - c.gap * c.normal).length() < 1e-9 * scale, "{label}");
    }
    ti.worst_gap = ti.worst_gap.max(dg.abs());
    ti.worst_normal = ti.worst_normal.max((c.normal - n_ref).length());
}

#[test]
fn the_generic_narrowphase_between_superellipsoids() {
    let samples = fibonacci(20_000);
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut tallies = Vec::new();
    for p in [3.0, 4.0, 8.0] {
        // Random orientations, gaps from −2 % to +20 % of the smaller semi-axis.
        let mut tally = Tally::new();
        for k in 0..200 {
            let si = DVec3::new(0.5 + rng.next(), 0.5 + rng.next(), 0.5 + rng.next()) * 1e-3;
            let sj = DVec3::new(0.5 + rng.next(), 0.5 + rng.next(), 0.5 + rng.next()) * 1e-3;
            let (gi, gj) = (
                SuperellipsoidGeometry { semi_axes: si, exponent: p },
                SuperellipsoidGeometry { semi_axes: sj, exponent: p },
            );
            let (qi, qj) = (rng.quat(), rng.quat());
            let u = rng.unit();
            let h = |g: &SuperellipsoidGeometry, q: DQuat, n: DVec3| n.dot(q * g.support(q.inverse() * n));
            let reach = h(&gi, qi, u) + h(&gj, qj, -u);
            let target = (-0.02 + 0.22 * rng.next()) * si.min_element().min(sj.min_element());
            let d = u * (reach + target);
            let pi = Placed { shape: &gi, orientation: qi, center: DVec3::ZERO };
            let pj = Placed { shape: &gj, orientation: qj, center: d };
            compare(&mut tally, &pi, &pj, &samples, &format!("p = {p}, random pair {k}"));
        }
        tally.report(&format!("p = {p}, 200 random pairs"));
        tallies.push(tally);

        // Near face to face: equal boxes stacked along z, lateral offsets up to half a semi-axis,
        // tilts up to 1e-2 rad (0 for the first quarter: exactly aligned).
        let mut tally = Tally::new();
        for k in 0..200 {
            let s = DVec3::new(1e-3, 0.8e-3, 0.6e-3);
            let g = SuperellipsoidGeometry { semi_axes: s, exponent: p };
            let tilt = if k < 50 { 0.0 } else { 1e-2 * rng.next() };
            let (qi, qj) = (DQuat::from_axis_angle(rng.unit(), tilt), DQuat::from_axis_angle(rng.unit(), tilt));
            let lateral = DVec3::new(s.x * (rng.next() - 0.5), s.y * (rng.next() - 0.5), 0.0);
            let gap = (-0.01 + 0.1 * rng.next()) * s.z;
            let d = lateral + DVec3::Z * (2.0 * s.z + gap);
            let pi = Placed { shape: &g, orientation: qi, center: DVec3::ZERO };
            let pj = Placed { shape: &g, orientation: qj, center: d };
            compare(&mut tally, &pi, &pj, &samples, &format!("p = {p}, face pair {k}"));
        }
        tally.report(&format!("p = {p}, 200 near face-to-face pairs"));
        tallies.push(tally);
    }
    // Every converged pair agrees with the search; at p = 3 and 4 at least 97 % converge. The
    // pairs that do not converge have their optimal normal close to a face centre plane n_k = 0 of
    // one body (a body-frame normal component of ~1e-4 at p = 3, 1e-8 to 1e-13 at p = 8), where the
    // support map is steep (x_k ∝ |n_k|^{q−1}) and the radii are large or capped; at p = 8 that is
    // most face-to-face pairs, whose gap still agrees to 1e-10 of the size (the separation is
    // flat-topped there), but whose contact point is not resolved to the tolerance.
    for (k, t) in tallies.iter().enumerate() {
        assert_eq!(t.bad_converged, 0);
        if k < 4 {
            assert!(t.converged * 100 >= 97 * t.pairs, "{} of {} converged", t.converged, t.pairs);
        } else {
            assert!(t.worst_gap < 1e-10, "worst gap error {:e}", t.worst_gap);
        }
    }
}

/// Why `check_convex_shape` extrapolates its finite differences and skips the non-differentiable
/// directions: a plain central difference at step 1e-5 cannot resolve the radii within ~1e-3 of a
/// plane n_i = 0 (they grow as |n_i|^{q−2}), Richardson's extrapolation can except at n_i = 0
/// exactly (the Fibonacci direction at φ = 0), where the radius is infinite.
#[test]
fn finite_differences_near_the_flat_face_centres() {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let n_dirs = 4000;
    let dirs: Vec<DVec3> = (0..n_dirs)
        .map(|k| {
            let z = 1.0 - (2.0 * k as f64 + 1.0) / n_dirs as f64;
            let rho = (1.0 - z * z).sqrt();
            let phi = golden * k as f64;
            DVec3::new(rho * phi.cos(), rho * phi.sin(), z)
        })
        .collect();
    for s in AXES {
        for p in EXPONENTS {
            let shape = se(s[0], s[1], s[2], p);
            let size = shape.bounding_radius();
            let (mut bad1, mut bad2, mut worst_n1, mut worst_n2) = (0, 0, 0.0f64, 0.0f64);
            for &n in &dirs {
                let (t1, t2) = n.any_orthonormal_pair();
                let (c11, c12, c22) = shape.radii_of_curvature(n, t1, t2);
                let fdd = |e: f64| {
                    let dx = |t: DVec3| {
                        (shape.support((n + e * t).normalize()) - shape.support((n - e * t).normalize())) / (2.0 * e)
                    };
                    let (d1, d2) = (dx(t1), dx(t2));
                    (d1.dot(t1), 0.5 * (d1.dot(t2) + d2.dot(t1)), d2.dot(t2))
                };
                let tol = 1e-5 * size.max(c11.abs()).max(c22.abs());
                let err = |fd: (f64, f64, f64)| (fd.0 - c11).abs().max((fd.1 - c12).abs()).max((fd.2 - c22).abs());
                let f1 = fdd(1e-5);
                let f2 = fdd(0.5e-5);
                let rich = ((4.0 * f2.0 - f1.0) / 3.0, (4.0 * f2.1 - f1.1) / 3.0, (4.0 * f2.2 - f1.2) / 3.0);
                let m = n.abs().min_element();
                if err(f1) > tol {
                    bad1 += 1;
                    worst_n1 = worst_n1.max(m);
                }
                if err(rich) > tol {
                    bad2 += 1;
                    worst_n2 = worst_n2.max(m);
                }
            }
            println!(
                "p = {p}, {s:?}: plain FD off at {bad1} of {n_dirs} (largest min|n_i| among them {worst_n1:.1e}); \
                 Richardson off at {bad2} ({worst_n2:.1e})"
            );
            assert!(bad2 <= 1 && worst_n2 == 0.0);
            if p == 2.0 {
                assert_eq!(bad1, 0);
            }
        }
    }
}

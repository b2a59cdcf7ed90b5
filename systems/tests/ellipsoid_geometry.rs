//! Ellipsoid geometry: support map, curvatures, ellipsoid–plane and ellipsoid–ellipsoid contact.
//! Every reference is computed independently of the code under test (closed forms, the sphere
//! kernels, brute-force sampling with a separate point-to-ellipsoid distance).
//!
//! Run with `--nocapture` to see the measured errors, fallback rate, iterations and cost.

use std::f64::consts::{FRAC_PI_2, PI};
use std::time::Instant;

use thermobed_systems::geometry::*;
use thermobed_systems::glam::{DMat3, DQuat, DVec3};
use thermobed_systems::narrowphase::{sphere_sphere, sphere_wall};
use thermobed_systems::walls::Wall;

// ---------- helpers ----------

struct Rng(u64);
impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.uniform()
    }
    fn log_range(&mut self, a: f64, b: f64) -> f64 {
        (a.ln() + (b.ln() - a.ln()) * self.uniform()).exp()
    }
    fn unit(&mut self) -> DVec3 {
        let z = self.range(-1.0, 1.0);
        let p = self.range(0.0, 2.0 * PI);
        let s = (1.0 - z * z).sqrt();
        DVec3::new(s * p.cos(), s * p.sin(), z)
    }
    /// Uniform random rotation (Shoemake).
    fn quat(&mut self) -> DQuat {
        let (u1, u2, u3) = (self.uniform(), self.uniform(), self.uniform());
        let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
        DQuat::from_xyzw(
            a * (2.0 * PI * u2).sin(),
            a * (2.0 * PI * u2).cos(),
            b * (2.0 * PI * u3).sin(),
            b * (2.0 * PI * u3).cos(),
        )
        .normalize()
    }
}

/// Fibonacci points on the unit sphere.
fn fibonacci(n: usize) -> Vec<DVec3> {
    let ga = PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|k| {
            let z = 1.0 - (2.0 * k as f64 + 1.0) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let p = ga * k as f64;
            DVec3::new(r * p.cos(), r * p.sin(), z)
        })
        .collect()
}

/// Independent surface parametrisation: u on the unit sphere ↦ c + R (D u).
fn surface(e: &Ellipsoid, u: DVec3) -> DVec3 {
    e.center + e.orientation * (e.semi_axes * u)
}

/// Distance from a point to an ellipsoid, for a point outside it (Eberly's secular equation by
/// bisection in the body frame); `None` if the point is inside or on it.
fn point_ellipsoid_distance(e: &Ellipsoid, y: DVec3) -> Option<f64> {
    let p = e.orientation.inverse() * (y - e.center);
    let s = e.semi_axes;
    let ys = DVec3::new(p.x.abs(), p.y.abs(), p.z.abs());
    let f = |t: f64| {
        let q = s * ys / (DVec3::splat(t) + s * s);
        q.length_squared() - 1.0
    };
    if f(0.0) <= 0.0 {
        return None;
    }
    let (mut lo, mut hi) = (0.0, (s * ys).length());
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if f(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let t = 0.5 * (lo + hi);
    let x = s * s * ys / (DVec3::splat(t) + s * s);
    Some((ys - x).length())
}

/// Brute-force minimum distance between two ellipsoids known to be apart: dense sampling of j's
/// surface against the exact distance to i, then pattern-search refinement from the best samples.
/// `None` if some sample of j is inside i.
fn brute_distance(ei: &Ellipsoid, ej: &Ellipsoid, samples: &[DVec3]) -> Option<f64> {
    let mut vals: Vec<(f64, DVec3)> = Vec::with_capacity(samples.len());
    for &u in samples {
        vals.push((point_ellipsoid_distance(ei, surface(ej, u))?, u));
    }
    vals.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap());
    let mut best = f64::INFINITY;
    for &(d0, u0) in vals.iter().take(4) {
        let (mut u, mut d) = (u0, d0);
        let mut h = 0.05;
        while h > 1e-11 {
            let (t1, t2) = u.any_orthonormal_pair();
            let mut improved = false;
            for dir in [t1, -t1, t2, -t2, t1 + t2, t1 - t2, -t1 + t2, -t1 - t2] {
                let c = (u + h * dir).normalize();
                if let Some(dc) = point_ellipsoid_distance(ei, surface(ej, c)) {
                    if dc < d {
                        d = dc;
                        u = c;
                        improved = true;
                    }
                } else {
                    return None;
                }
            }
            if !improved {
                h *= 0.5;
            }
        }
        best = best.min(d);
    }
    Some(best)
}

/// Dense-sampling overlap check: some sample of either surface inside the other body.
fn sampled_overlap(ei: &Ellipsoid, ej: &Ellipsoid, samples: &[DVec3]) -> bool {
    samples.iter().any(|&u| ei.implicit(surface(ej, u)) < 0.0 || ej.implicit(surface(ei, u)) < 0.0)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

// ---------- single ellipsoid ----------

#[test]
fn support_map_normals_volume() {
    let mut rng = Rng(1);
    let mut worst_f: f64 = 0.0;
    let mut worst_n: f64 = 0.0;
    for _ in 0..2000 {
        let e = Ellipsoid::new(
            DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)),
            rng.quat(),
            DVec3::new(rng.log_range(0.2, 5.0), rng.log_range(0.2, 5.0), rng.log_range(0.2, 5.0)),
        );
        let n = rng.unit();
        let x = e.point_with_normal(n);
        worst_f = worst_f.max(e.implicit(x).abs());
        worst_n = worst_n.max((e.normal_at(x) - n).length());
        // The support function is the extent along n: no sample of the surface goes further.
        let h = e.support_distance(n);
        assert!(rel((x - e.center).dot(n), h) < 1e-12);
        for u in fibonacci(200) {
            assert!((surface(&e, u) - e.center).dot(n) <= h * (1.0 + 1e-12));
        }
        // Independent normal: gradient of the implicit function by central differences.
        let p = rng.unit();
        let y = surface(&e, p);
        let step = 1e-6 * e.semi_axes.min_element();
        let fd = DVec3::new(
            e.implicit(y + step * DVec3::X) - e.implicit(y - step * DVec3::X),
            e.implicit(y + step * DVec3::Y) - e.implicit(y - step * DVec3::Y),
            e.implicit(y + step * DVec3::Z) - e.implicit(y - step * DVec3::Z),
        )
        .normalize();
        assert!((e.normal_at(y) - fd).length() < 1e-6, "normal {:?} vs fd {:?}", e.normal_at(y), fd);
    }
    println!("support map: |f(x(n))| ≤ {worst_f:.2e}, |n(x(n)) − n| ≤ {worst_n:.2e}");
    assert!(worst_f < 1e-13 && worst_n < 1e-12);
    let e = Ellipsoid::new(DVec3::ZERO, DQuat::from_rotation_y(0.3), DVec3::new(3.0, 2.0, 0.5));
    assert!(rel(e.volume(), 4.0 / 3.0 * PI * 3.0) < 1e-15);
    assert_eq!(e.bounding_radius(), 3.0);
    for u in fibonacci(1000) {
        assert!((surface(&e, u) - e.center).length() <= e.bounding_radius() * (1.0 + 1e-15));
    }
}

#[test]
fn curvature_closed_forms() {
    let check = |e: &Ellipsoid, body_point: DVec3, k: [f64; 2], dirs: Option<[DVec3; 2]>| {
        let x = e.center + e.orientation * body_point;
        let c = e.curvature_at(x);
        assert!(rel(c.k[0], k[0]) < 1e-12 && rel(c.k[1], k[1]) < 1e-12, "{:?} vs {k:?}", c.k);
        if let Some(d) = dirs {
            for (m, (got, body_dir)) in c.dirs.iter().zip(d).enumerate() {
                let want = e.orientation * body_dir;
                assert!(got.dot(want).abs() > 1.0 - 1e-12, "dir {m}: {got:?} vs {want:?}");
            }
        }
        assert!(c.dirs[0].dot(c.dirs[1]).abs() < 1e-14 && c.dirs[0].dot(c.normal).abs() < 1e-14);
    };
    let q = DQuat::from_euler(glam_euler(), 0.4, -1.1, 2.3);
    for orient in [DQuat::IDENTITY, q] {
        let c = DVec3::new(0.3, -2.0, 1.0);
        // Prolate a = 2 along x, b = c = 1: tip b²/a radius, equator radii b and a²/b.
        let (a, b) = (2.0, 1.0);
        let e = Ellipsoid::new(c, orient, DVec3::new(a, b, b));
        check(&e, DVec3::new(a, 0.0, 0.0), [a / (b * b); 2], None);
        check(&e, DVec3::new(-a, 0.0, 0.0), [a / (b * b); 2], None);
        check(&e, DVec3::new(0.0, b, 0.0), [b / (a * a), 1.0 / b], Some([DVec3::X, DVec3::Z]));
        check(&e, DVec3::new(0.0, 0.0, -b), [b / (a * a), 1.0 / b], Some([DVec3::X, DVec3::Y]));
        // Oblate a = 0.5 along x, b = c = 1.
        let (a, b) = (0.5, 1.0);
        let e = Ellipsoid::new(c, orient, DVec3::new(a, b, b));
        check(&e, DVec3::new(a, 0.0, 0.0), [a / (b * b); 2], None);
        check(&e, DVec3::new(0.0, b, 0.0), [1.0 / b, b / (a * a)], Some([DVec3::Z, DVec3::X]));
        // Triaxial 3 : 2 : 1 at its three tips.
        let e = Ellipsoid::new(c, orient, DVec3::new(3.0, 2.0, 1.0));
        check(&e, DVec3::new(3.0, 0.0, 0.0), [3.0 / 4.0, 3.0], Some([DVec3::Y, DVec3::Z]));
        check(&e, DVec3::new(0.0, 2.0, 0.0), [2.0 / 9.0, 2.0], Some([DVec3::X, DVec3::Z]));
        check(&e, DVec3::new(0.0, 0.0, 1.0), [1.0 / 9.0, 1.0 / 4.0], Some([DVec3::X, DVec3::Y]));
    }
    // Random points of random triaxial ellipsoids: Gaussian and mean curvature in closed form,
    // K = 1/(a²b²c² s²), H = (a²+b²+c² − |p|²)/(2a²b²c² s^{3/2}), s = Σ p_k²/e_k⁴.
    let mut rng = Rng(7);
    let (mut wk, mut wh): (f64, f64) = (0.0, 0.0);
    for _ in 0..5000 {
        let s = DVec3::new(rng.log_range(0.2, 5.0), rng.log_range(0.2, 5.0), rng.log_range(0.2, 5.0));
        let e = Ellipsoid::new(DVec3::ZERO, rng.quat(), s);
        let p = s * rng.unit(); // body frame surface point
        let c = e.curvature_at(e.orientation * p);
        let abc2 = (s.x * s.y * s.z).powi(2);
        let sig = (p * p / (s * s * s * s)).element_sum();
        let kg = 1.0 / (abc2 * sig * sig);
        let hm = ((s * s).element_sum() - p.length_squared()) / (2.0 * abc2 * sig.powf(1.5));
        wk = wk.max(rel(c.gaussian(), kg));
        wh = wh.max(rel(c.mean(), hm));
    }
    println!("curvature at random points: Gaussian rel err ≤ {wk:.2e}, mean ≤ {wh:.2e}");
    assert!(wk < 1e-11 && wh < 1e-11);
}

fn glam_euler() -> thermobed_systems::glam::EulerRot {
    thermobed_systems::glam::EulerRot::ZYX
}

// ---------- plane ----------

#[test]
fn ellipsoid_plane_contact() {
    // The sphere limit is sphere_wall exactly.
    let mut rng = Rng(3);
    for _ in 0..1000 {
        let wall = Wall { point: DVec3::new(rng.range(-1.0, 1.0), 0.2, 0.0), normal: rng.unit() };
        let x = DVec3::new(rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), rng.range(-2.0, 2.0));
        let r = rng.range(0.1, 2.0);
        let want = sphere_wall(r, x, &wall);
        let got = ellipsoid_wall(&Ellipsoid::new(x, rng.quat(), DVec3::splat(r)), &wall).pair_geometry(f64::INFINITY);
        assert_eq!(got, want);
    }
    // A prolate spheroid (a = 2 along its axis, b = 0.5) whose axis makes angle θ with the vertical,
    // above the floor z = 0: deepest point depth √(a²cos²θ + b²sin²θ).
    let (a, b) = (2.0, 0.5);
    let floor = Wall { point: DVec3::ZERO, normal: DVec3::Z };
    for k in 0..=18 {
        let th = k as f64 / 18.0 * FRAC_PI_2;
        // Body x → (sin θ, 0, cos θ).
        let q = DQuat::from_rotation_arc(DVec3::X, DVec3::new(th.sin(), 0.0, th.cos()));
        let zc = 1.3;
        let e = Ellipsoid::new(DVec3::new(0.2, -0.1, zc), q, DVec3::new(a, b, b));
        let c = ellipsoid_wall(&e, &floor);
        let depth = (a * a * th.cos().powi(2) + b * b * th.sin().powi(2)).sqrt();
        assert!((c.gap - (zc - depth)).abs() < 1e-14, "θ={th}: {} vs {}", c.gap, zc - depth);
        assert_eq!(c.normal, -DVec3::Z);
        assert!((c.surface_point.z - (zc - depth)).abs() < 1e-14);
        assert!((c.contact_point.z - 0.5 * (zc - depth)).abs() < 1e-14);
        // Independent: the deepest point is the lowest of dense surface samples.
        let zmin = fibonacci(20000).iter().map(|&u| surface(&e, u).z).fold(f64::INFINITY, f64::min);
        assert!(c.surface_point.z <= zmin + 1e-12 && zmin - c.surface_point.z < 1e-3 * b);
        // Curvature: Gaussian curvature in closed form at the deepest point.
        let p = q.inverse() * (c.surface_point - e.center);
        let s = e.semi_axes;
        let sig = (p * p / (s * s * s * s)).element_sum();
        assert!(rel(c.curvature.gaussian(), 1.0 / ((s.x * s.y * s.z).powi(2) * sig * sig)) < 1e-12);
        if k == 0 {
            assert!(
                rel(c.relative_curvature[0], a / (b * b)) < 1e-12 && rel(c.relative_curvature[1], a / (b * b)) < 1e-12
            );
            assert!(rel(c.r_eff, b * b / a) < 1e-12);
        }
        if k == 18 {
            assert!(rel(c.relative_curvature[0], b / (a * a)) < 1e-12 && rel(c.relative_curvature[1], 1.0 / b) < 1e-12);
            assert!(rel(c.r_eff, a) < 1e-12);
        }
    }
}

// ---------- pairs ----------

#[test]
fn sphere_limit() {
    let mut rng = Rng(11);
    let mut worst = [0.0f64; 5];
    for _ in 0..2000 {
        let (ri, rj) = (rng.range(0.1, 2.0), rng.range(0.1, 2.0));
        let ci = DVec3::new(rng.range(-3.0, 3.0), rng.range(-3.0, 3.0), rng.range(-3.0, 3.0));
        let dir = rng.unit();
        let gap_want = (ri + rj) * rng.range(0.01, 0.5) * if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
        let branch = (ri + rj + gap_want) * dir;
        let want = sphere_sphere(ri, rj, branch);
        // Exact spheres (any orientation): the sphere formulas to the bit.
        let ei = Ellipsoid::new(ci, rng.quat(), DVec3::splat(ri));
        let ej = Ellipsoid::new(ci + branch, rng.quat(), DVec3::splat(rj));
        let c = ellipsoid_ellipsoid_branch(&ei, &ej, branch, None);
        assert_eq!(c.gap, want.gap);
        assert_eq!(c.normal, want.normal);
        assert_eq!(c.lever_i, want.lever_i);
        assert_eq!(c.r_eff, want.r_eff);
        assert_eq!(c.relative_curvature, want.relative_curvature);
        assert_eq!(c.touching, want.gap < 0.0);
        // Near-spheres (one semi-axis off by an ulp, rotated) take the general ellipsoid path.
        let ni = Ellipsoid::new(ci, rng.quat(), DVec3::new(ri, ri, ri * (1.0 + f64::EPSILON)));
        let nj = Ellipsoid::new(ci + branch, rng.quat(), DVec3::new(rj * (1.0 - f64::EPSILON), rj, rj));
        for (a, b) in [(&ni, &nj), (&ei, &nj), (&ni, &ej)] {
            let c = ellipsoid_ellipsoid_branch(a, b, branch, None);
            assert!(!c.fallback && c.touching == (want.gap < 0.0));
            let e_gap = rel(c.gap, want.gap);
            let e_n = (c.normal - want.normal).length();
            // Lever and contact point relative to the pair's size (the lever itself can vanish).
            let e_l = (c.lever_i - want.lever_i).length() / (ri + rj);
            let e_k = rel(c.relative_curvature[0], want.relative_curvature[0])
                .max(rel(c.relative_curvature[1], want.relative_curvature[1]));
            let e_c = (c.contact_point - (ci + want.lever_i)).length() / (ri + rj);
            for (w, e) in worst.iter_mut().zip([e_gap, e_n, e_l, e_k, e_c]) {
                *w = w.max(e);
            }
        }
    }
    println!(
        "sphere limit through the ellipsoid path: worst relative error gap {:.2e}, normal {:.2e}, lever {:.2e}, relative curvature {:.2e}, contact point {:.2e}",
        worst[0], worst[1], worst[2], worst[3], worst[4]
    );
    assert!(worst.iter().all(|&w| w < 1e-12));
}

struct Aligned {
    name: &'static str,
    si: DVec3,
    sj: DVec3,
    /// Orientation of j (i is the identity), the direction of the branch vector, the expected sum of
    /// the extents along it, and the relative curvatures expected there.
    qj: DQuat,
    dir: DVec3,
    reach: f64,
    k: [f64; 2],
}

#[test]
fn aligned_analytic_pairs() {
    let (pa, pb) = (2.0, 1.0); // prolate a = 2 (x), b = c = 1
    let (oa, ob) = (0.5, 1.0); // oblate a = 0.5 (x), b = c = 1
    let prol = DVec3::new(pa, pb, pb);
    let obl = DVec3::new(oa, ob, ob);
    let about_z = DQuat::from_rotation_z(FRAC_PI_2); // j's axis along y
    let about_y = DQuat::from_rotation_y(FRAC_PI_2); // j's axis along z
    let cases = [
        Aligned {
            name: "prolate tip-tip",
            si: prol,
            sj: prol,
            qj: DQuat::IDENTITY,
            dir: DVec3::X,
            reach: 2.0 * pa,
            k: [2.0 * pa / (pb * pb); 2],
        },
        Aligned {
            name: "prolate side-side parallel",
            si: prol,
            sj: prol,
            qj: DQuat::IDENTITY,
            dir: DVec3::Y,
            reach: 2.0 * pb,
            k: [2.0 * pb / (pa * pa), 2.0 / pb],
        },
        Aligned {
            name: "prolate side-side crossed",
            si: prol,
            sj: prol,
            qj: about_y,
            dir: DVec3::Y,
            reach: 2.0 * pb,
            k: [1.0 / pb + pb / (pa * pa); 2],
        },
        Aligned {
            name: "prolate tip-side",
            si: prol,
            sj: prol,
            qj: about_z,
            dir: DVec3::X,
            reach: pa + pb,
            k: [pa / (pb * pb) + pb / (pa * pa), pa / (pb * pb) + 1.0 / pb],
        },
        Aligned {
            name: "oblate face-face",
            si: obl,
            sj: obl,
            qj: DQuat::IDENTITY,
            dir: DVec3::X,
            reach: 2.0 * oa,
            k: [2.0 * oa / (ob * ob); 2],
        },
        Aligned {
            name: "oblate rim-rim",
            si: obl,
            sj: obl,
            qj: DQuat::IDENTITY,
            dir: DVec3::Y,
            reach: 2.0 * ob,
            k: [2.0 / ob, 2.0 * ob / (oa * oa)],
        },
        Aligned {
            name: "oblate face-rim",
            si: obl,
            sj: obl,
            qj: about_z,
            dir: DVec3::X,
            reach: oa + ob,
            k: [oa / (ob * ob) + 1.0 / ob, oa / (ob * ob) + ob / (oa * oa)],
        },
        Aligned {
            name: "prolate tip-oblate face",
            si: prol,
            sj: obl,
            qj: DQuat::IDENTITY,
            dir: DVec3::X,
            reach: pa + oa,
            k: [pa / (pb * pb) + oa / (ob * ob); 2],
        },
        Aligned {
            name: "prolate side-oblate rim",
            si: prol,
            sj: obl,
            qj: DQuat::IDENTITY,
            dir: DVec3::Z,
            reach: pb + ob,
            k: [1.0 / pb + 1.0 / ob, pb / (pa * pa) + ob / (oa * oa)],
        },
        // Ellipsoid–sphere (radius 0.7, the exact sphere path for j).
        Aligned {
            name: "prolate tip-sphere",
            si: prol,
            sj: DVec3::splat(0.7),
            qj: about_y,
            dir: DVec3::X,
            reach: pa + 0.7,
            k: [pa / (pb * pb) + 1.0 / 0.7; 2],
        },
        Aligned {
            name: "prolate side-sphere",
            si: prol,
            sj: DVec3::splat(0.7),
            qj: DQuat::IDENTITY,
            dir: DVec3::Z,
            reach: pb + 0.7,
            k: [pb / (pa * pa) + 1.0 / 0.7, 1.0 / pb + 1.0 / 0.7],
        },
        Aligned {
            name: "oblate face-sphere",
            si: obl,
            sj: DVec3::splat(0.7),
            qj: DQuat::IDENTITY,
            dir: DVec3::X,
            reach: oa + 0.7,
            k: [oa / (ob * ob) + 1.0 / 0.7; 2],
        },
        Aligned {
            name: "oblate rim-sphere",
            si: obl,
            sj: DVec3::splat(0.7),
            qj: DQuat::IDENTITY,
            dir: DVec3::Y,
            reach: ob + 0.7,
            k: [1.0 / ob + 1.0 / 0.7, ob / (oa * oa) + 1.0 / 0.7],
        },
    ];
    let mut rng = Rng(5);
    let (mut wg, mut wn, mut wk): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for case in &cases {
        for gap_frac in [0.5, 0.1, 1e-3, -1e-3, -0.01, -0.05] {
            let gap = gap_frac * case.si.min_element().min(case.sj.min_element());
            for rotated in [false, true] {
                let (r, c0) = if rotated {
                    (rng.quat(), DVec3::new(rng.range(-5.0, 5.0), rng.range(-5.0, 5.0), rng.range(-5.0, 5.0)))
                } else {
                    (DQuat::IDENTITY, DVec3::ZERO)
                };
                let ei = Ellipsoid::new(c0, r, case.si);
                let ej = Ellipsoid::new(c0 + r * ((case.reach + gap) * case.dir), r * case.qj, case.sj);
                let want_n = r * case.dir;
                for (c, sign) in
                    [(ellipsoid_ellipsoid(&ei, &ej, None), 1.0), (ellipsoid_ellipsoid(&ej, &ei, None), -1.0)]
                {
                    assert_eq!(c.touching, gap < 0.0, "{}", case.name);
                    assert!(!c.fallback, "{}: fallback", case.name);
                    let eg = rel(c.gap, gap);
                    let en = (c.normal - sign * want_n).length();
                    let ek = rel(c.relative_curvature[0], case.k[0]).max(rel(c.relative_curvature[1], case.k[1]));
                    assert!(eg < 1e-9, "{} gap {gap}: got {} (rel {eg:.2e})", case.name, c.gap);
                    assert!(
                        if rotated { en < 1e-14 } else { en == 0.0 },
                        "{}: normal {:?} vs {:?}",
                        case.name,
                        c.normal,
                        sign * want_n
                    );
                    assert!(ek < 1e-9, "{}: k {:?} vs {:?}", case.name, c.relative_curvature, case.k);
                    // The contact point is midway between the two surface points.
                    let mid = ei.center + r * ((case.si.dot(case.dir) + 0.5 * gap) * case.dir);
                    if sign > 0.0 {
                        assert!((c.contact_point - mid).length() < 1e-12 * (1.0 + c0.length()));
                    }
                    wg = wg.max(eg);
                    wn = wn.max(en);
                    wk = wk.max(ek);
                }
            }
        }
    }
    println!("aligned pairs: gap rel err ≤ {wg:.2e}, |Δn| ≤ {wn:.2e}, relative curvature rel err ≤ {wk:.2e}");
}

#[test]
fn johnson_formula_matches_summed_shape_operators() {
    let mut rng = Rng(9);
    let mut worst: f64 = 0.0;
    for _ in 0..2000 {
        let n = rng.unit();
        let (t1, t2) = n.any_orthonormal_pair();
        let mk = |rng: &mut Rng| {
            let (k0, k1) = (rng.log_range(0.05, 20.0), rng.log_range(0.05, 20.0));
            let phi = rng.range(0.0, PI);
            ([k0.min(k1), k0.max(k1)], phi.cos() * t1 + phi.sin() * t2)
        };
        let ((ki, di), (kj, dj)) = (mk(&mut rng), mk(&mut rng));
        // Independent: eigenvalues of S_i + S_j in the basis (t1, t2), S = k0 e0e0ᵀ + k1 e1e1ᵀ.
        let op = |k: [f64; 2], d0: DVec3| {
            let d1 = n.cross(d0);
            DMat3::from_cols(d0, d1, n)
                * DMat3::from_diagonal(DVec3::new(k[0], k[1], 0.0))
                * DMat3::from_cols(d0, d1, n).transpose()
        };
        let s = op(ki, di) + op(kj, dj);
        let (a, b, c) = (t1.dot(s * t1), t1.dot(s * t2), t2.dot(s * t2));
        let m = 0.5 * (a + c);
        let r = (0.5 * (a - c)).hypot(b);
        let theta = di.dot(dj).abs().min(1.0).acos();
        let k = johnson_relative_curvature(ki, kj, theta);
        worst = worst.max((k[0] - (m - r)).abs().max((k[1] - (m + r)).abs()) / (m + r));
        assert!((k[0] - (m - r)).abs() < 1e-11 * (m + r) && (k[1] - (m + r)).abs() < 1e-11 * (m + r));
    }
    println!("Johnson vs summed shape operators: worst {worst:.2e}");
}

#[test]
fn random_pairs_against_brute_force() {
    let mut rng = Rng(2024);
    let npairs = 3000;
    let touch_samples = fibonacci(6000);
    let dist_samples = fibonacci(1500);
    let mut n_touch = 0;
    let mut n_apart = 0;
    let mut n_fallback = 0;
    let mut n_unconverged = 0;
    let mut undetected_shallow = 0; // computed overlap the sampling missed (all shallow)
    let mut worst_missed_depth: f64 = 0.0;
    let mut pw_disagree = 0;
    let mut worst_gap: f64 = 0.0; // |gap − brute| / smaller semi-axis
    let mut worst_sym: f64 = 0.0;
    let mut iters: Vec<u32> = Vec::new();
    let mut shallow_iters: Vec<u32> = Vec::new();
    let (mut n_shallow, mut n_fallback_shallow) = (0usize, 0usize);
    let mut pairs = Vec::with_capacity(npairs);
    for k in 0..npairs {
        let size = |rng: &mut Rng| -> DVec3 {
            let scale = rng.log_range(0.5, 2.0);
            if k % 3 == 2 {
                // Triaxial, ratio of longest to shortest at most 5.
                loop {
                    let s = DVec3::new(rng.log_range(0.2, 5.0), rng.log_range(0.2, 5.0), rng.log_range(0.2, 5.0));
                    if s.max_element() / s.min_element() <= 5.0 {
                        return scale * s / s.min_element().sqrt() / s.max_element().sqrt();
                    }
                }
            } else {
                let alpha = rng.log_range(0.2, 5.0);
                scale * DVec3::new(alpha, 1.0, 1.0)
            }
        };
        let (si, sj) = (size(&mut rng), size(&mut rng));
        let (qi, qj) = (rng.quat(), rng.quat());
        let dir = rng.unit();
        let ei0 = Ellipsoid::new(DVec3::ZERO, qi, si);
        let ej0 = Ellipsoid::new(DVec3::ZERO, qj, sj);
        // Along dir the supports touch at s = H_i + H_j: beyond it they are apart.
        let reach = ei0.support_distance(dir) + ej0.support_distance(dir);
        let s = reach * rng.range(0.3, 1.4);
        let ci = DVec3::new(rng.range(-3.0, 3.0), rng.range(-3.0, 3.0), rng.range(-3.0, 3.0));
        let ei = Ellipsoid::new(ci, qi, si);
        let ej = Ellipsoid::new(ci + s * dir, qj, sj);
        pairs.push((ei, ej));
        let c = ellipsoid_ellipsoid(&ei, &ej, None);
        let r = ellipsoid_ellipsoid(&ej, &ei, None);
        let fields = [
            c.gap,
            c.normal.x,
            c.normal.y,
            c.normal.z,
            c.contact_point.x,
            c.relative_curvature[0],
            c.relative_curvature[1],
            c.r_eff,
            c.cos_angle.acos(),
        ];
        assert!(fields.iter().all(|v| v.is_finite()), "non-finite result {c:?}");
        assert!((c.normal.length() - 1.0).abs() < 1e-14);
        assert!(((c.point_j - c.point_i) - c.gap * c.normal).length() < 1e-9 * (si.max_element() + sj.max_element()));
        iters.push(c.iterations);
        n_fallback += c.fallback as usize;
        let smin0 = si.min_element().min(sj.min_element());
        if c.gap > -0.5 * smin0 {
            n_shallow += 1;
            n_fallback_shallow += c.fallback as usize;
            shallow_iters.push(c.iterations);
        }
        if c.fallback && std::env::var("DEBUG_FALLBACK").is_ok() {
            println!(
                "fallback pair {k}: gap/smin {:.3} iters {} conv {} si {si:?} sj {sj:?}",
                c.gap / si.min_element().min(sj.min_element()),
                c.iterations,
                c.converged
            );
        }
        n_unconverged += (!c.converged) as usize;
        let smin = si.min_element().min(sj.min_element());
        // Symmetry.
        assert_eq!(c.touching, r.touching);
        let sym = ((c.gap - r.gap).abs() / smin).max((c.normal + r.normal).length());
        worst_sym = worst_sym.max(sym);
        // Perram–Wertheim (a separate algorithm) agrees except at tangency.
        let (fpw, _, _) = perram_wertheim(&ei, &ej);
        if (fpw < 1.0) != c.touching && c.gap.abs() > 1e-9 * smin {
            pw_disagree += 1;
        }
        let sampled = sampled_overlap(&ei, &ej, &touch_samples);
        if c.touching {
            n_touch += 1;
            if !sampled {
                undetected_shallow += 1;
                worst_missed_depth = worst_missed_depth.max(-c.gap / smin);
            }
        } else {
            n_apart += 1;
            assert!(!sampled, "pair {k}: computed apart (gap {}) but samples overlap", c.gap);
            assert!(c.gap > 0.0);
            let bf = brute_distance(&ei, &ej, &dist_samples).expect("apart");
            let err = (c.gap - bf).abs() / smin;
            assert!(err < 1e-3, "pair {k}: gap {} vs brute force {bf} (err {err:.2e} of the smaller semi-axis)", c.gap);
            // The brute force samples real distances: it can only overestimate the minimum.
            assert!(bf >= c.gap - 1e-9 * smin, "pair {k}: brute force {bf} below gap {}", c.gap);
            worst_gap = worst_gap.max(err);
        }
    }
    iters.sort();
    let mean = iters.iter().map(|&i| i as f64).sum::<f64>() / iters.len() as f64;
    println!(
        "random pairs: {npairs} ({n_touch} touching, {n_apart} apart); fallback {n_fallback} ({:.2}%), unconverged {n_unconverged}; \
         iterations mean {mean:.2}, median {}, 99th pct {}, max {}",
        100.0 * n_fallback as f64 / npairs as f64,
        iters[iters.len() / 2],
        iters[iters.len() * 99 / 100],
        iters[iters.len() - 1]
    );
    println!(
        "  gap of apart pairs vs brute force: worst {worst_gap:.2e} of the smaller semi-axis; symmetry worst {worst_sym:.2e}; \
         Perram–Wertheim disagreements {pw_disagree}; overlaps too shallow for the sampling {undetected_shallow} (deepest {worst_missed_depth:.2e} of the smaller semi-axis)"
    );
    assert!(worst_sym < 1e-9, "symmetry {worst_sym}");
    assert_eq!(pw_disagree, 0);
    assert!(
        worst_missed_depth < 0.02,
        "an overlap of {worst_missed_depth} of the smaller semi-axis escaped 6000 samples"
    );
    shallow_iters.sort();
    println!(
        "  pairs apart or overlapping less than half the smaller semi-axis: {n_shallow}, fallback {n_fallback_shallow}; \
         iterations mean {:.2}, max {}",
        shallow_iters.iter().map(|&i| i as f64).sum::<f64>() / shallow_iters.len() as f64,
        shallow_iters[shallow_iters.len() - 1]
    );
    assert_eq!(n_fallback_shallow, 0, "fallback in the DEM range of overlaps");
    assert!(n_fallback * 20 < npairs, "fallback rate above 5%");

    // Cost (minimum over 5 repetitions; the machine is shared): all pairs cold; pairs in the DEM
    // range (apart, or overlapping less than half the smaller semi-axis) cold, and warm-started
    // from the previous normal after a small step, which must reproduce the cold answer.
    let time = |f: &mut dyn FnMut() -> f64| -> f64 {
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let t = Instant::now();
            std::hint::black_box(f());
            best = best.min(t.elapsed().as_secs_f64());
        }
        best
    };
    let all =
        time(&mut || pairs.iter().map(|(ei, ej)| ellipsoid_ellipsoid(ei, ej, None).gap).sum()) / pairs.len() as f64;
    let dem: Vec<(Ellipsoid, Ellipsoid)> = pairs
        .iter()
        .filter(|(ei, ej)| {
            ellipsoid_ellipsoid(ei, ej, None).gap > -0.5 * ei.semi_axes.min_element().min(ej.semi_axes.min_element())
        })
        .copied()
        .collect();
    let cold = time(&mut || dem.iter().map(|(ei, ej)| ellipsoid_ellipsoid(ei, ej, None).gap).sum()) / dem.len() as f64;
    let prev: Vec<DVec3> = dem.iter().map(|(ei, ej)| ellipsoid_ellipsoid(ei, ej, None).normal).collect();
    let moved: Vec<(Ellipsoid, Ellipsoid)> = dem
        .iter()
        .map(|(ei, ej)| {
            let mut ej = *ej;
            ej.center += 1e-3 * ej.semi_axes.min_element() * rng.unit();
            ej.orientation = (DQuat::from_axis_angle(rng.unit(), 1e-3) * ej.orientation).normalize();
            (*ei, ej)
        })
        .collect();
    let mut warm_iters = 0u64;
    let mut worst_warm: f64 = 0.0;
    for ((ei, ej), n) in moved.iter().zip(&prev) {
        let w = ellipsoid_ellipsoid(ei, ej, Some(*n));
        let c = ellipsoid_ellipsoid(ei, ej, None);
        warm_iters += w.iterations as u64;
        worst_warm = worst_warm.max((w.gap - c.gap).abs() / ei.semi_axes.min_element().min(ej.semi_axes.min_element()));
        assert_eq!(w.touching, c.touching);
    }
    // A useless warm start (a random direction, or the reversed normal) still finds the answer.
    let (mut bad_fallback, mut bad_iters, mut worst_bad) = (0usize, 0u64, 0.0f64);
    for ((ei, ej), n) in dem.iter().zip(&prev) {
        let smin = ei.semi_axes.min_element().min(ej.semi_axes.min_element());
        let c = ellipsoid_ellipsoid(ei, ej, None);
        for w in [rng.unit(), -*n] {
            let b = ellipsoid_ellipsoid(ei, ej, Some(w));
            assert!(b.gap.is_finite() && b.touching == c.touching);
            bad_fallback += b.fallback as usize;
            bad_iters += b.iterations as u64;
            worst_bad = worst_bad.max((b.gap - c.gap).abs() / smin);
        }
    }
    println!(
        "  bad warm starts (random or reversed normal), {} solves: fallback {bad_fallback}, {:.2} iterations on average, \
         gap equal to the default start within {worst_bad:.1e} of the smaller semi-axis",
        2 * dem.len(),
        bad_iters as f64 / (2 * dem.len()) as f64
    );
    assert!(worst_bad < 1e-12);
    let warm =
        time(&mut || moved.iter().zip(&prev).map(|((ei, ej), n)| ellipsoid_ellipsoid(ei, ej, Some(*n)).gap).sum())
            / dem.len() as f64;
    let pw = time(&mut || dem.iter().map(|(ei, ej)| perram_wertheim(ei, ej).0).sum()) / dem.len() as f64;
    let plane = Wall { point: DVec3::ZERO, normal: DVec3::Z };
    let wall = time(&mut || dem.iter().map(|(ei, _)| ellipsoid_wall(ei, &plane).gap).sum()) / dem.len() as f64;
    let sph = time(&mut || {
        dem.iter().map(|(ei, ej)| sphere_sphere(ei.semi_axes.x, ej.semi_axes.y, ej.center - ei.center).gap).sum()
    }) / dem.len() as f64;
    let sphw = time(&mut || dem.iter().map(|(ei, _)| sphere_wall(ei.semi_axes.x, ei.center, &plane).gap).sum())
        / dem.len() as f64;
    println!("  same harness: sphere_sphere {:.1} ns, sphere_wall {:.1} ns per call", sph * 1e9, sphw * 1e9);
    println!(
        "  cost per call: all pairs cold {:.0} ns; DEM-range pairs ({}) cold {:.0} ns, warm-started after a small step {:.0} ns \
         ({:.2} iterations on average, gap equal to the cold solve within {worst_warm:.1e} of the smaller semi-axis); \
         Perram–Wertheim alone {:.0} ns; ellipsoid–plane {:.0} ns",
        all * 1e9,
        dem.len(),
        cold * 1e9,
        warm * 1e9,
        warm_iters as f64 / dem.len() as f64,
        pw * 1e9,
        wall * 1e9
    );
    assert!(worst_warm < 1e-12);
}

/// Brute-force signed separation of two convex bodies: max over unit n of the support gap
/// g(n) = n·d − h_i(n) − h_j(n) (the surface gap when apart, minus the penetration depth when
/// overlapping), by dense direction sampling and pattern-search refinement. Independent of the
/// Newton solver under test (no derivatives, no warm start).
fn brute_signed_gap(ei: &Ellipsoid, ej: &Ellipsoid, dirs: &[DVec3]) -> f64 {
    let d = ej.center - ei.center;
    let g = |n: DVec3| {
        let n = n.normalize();
        n.dot(d) - ei.support_distance(n) - ej.support_distance(n)
    };
    let mut best: Vec<(f64, DVec3)> = dirs.iter().map(|&n| (g(n), n)).collect();
    best.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut top = f64::NEG_INFINITY;
    for &(g0, n0) in best.iter().take(3) {
        let (mut gb, mut nb) = (g0, n0);
        let mut step = 0.05;
        while step > 1e-10 {
            let (t1, t2) = nb.any_orthonormal_pair();
            let mut improved = false;
            for (a, b) in
                [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (0.7, 0.7), (-0.7, 0.7), (0.7, -0.7), (-0.7, -0.7)]
            {
                let c = (nb + step * (a * t1 + b * t2)).normalize();
                let gc = g(c);
                if gc > gb {
                    gb = gc;
                    nb = c;
                    improved = true;
                }
            }
            if !improved {
                step *= 0.5;
            }
        }
        top = top.max(gb);
    }
    top
}

/// 10⁵ random pairs, spheroids α = 0.2–5 and triaxials, random orientations, from deep overlap to
/// beyond the cut-off: every result finite; touching or not agrees with Perram–Wertheim (a separate
/// algorithm); the signed gap (overlap or gap) within 1e-3 of the smaller semi-axis of the
/// derivative-free reference above; (i, j) and (j, i) give opposite normals and equal gaps.
#[test]
fn hundred_thousand_random_pairs() {
    let mut rng = Rng(99);
    let npairs = 100_000;
    let dirs = fibonacci(600);
    let (mut worst, mut worst_sym) = (0.0f64, 0.0f64);
    let (mut n_touch, mut n_fallback, mut pw_disagree) = (0usize, 0usize, 0usize);
    let t = Instant::now();
    for k in 0..npairs {
        let size = |rng: &mut Rng| -> DVec3 {
            let scale = rng.log_range(0.5, 2.0);
            if k % 4 == 3 {
                loop {
                    let s = DVec3::new(rng.log_range(0.2, 5.0), rng.log_range(0.2, 5.0), rng.log_range(0.2, 5.0));
                    if s.max_element() / s.min_element() <= 5.0 {
                        return scale * s / s.min_element().sqrt() / s.max_element().sqrt();
                    }
                }
            } else {
                scale * DVec3::new(rng.log_range(0.2, 5.0), 1.0, 1.0)
            }
        };
        let (si, sj) = (size(&mut rng), size(&mut rng));
        let (qi, qj) = (rng.quat(), rng.quat());
        let dir = rng.unit();
        let reach = Ellipsoid::new(DVec3::ZERO, qi, si).support_distance(dir)
            + Ellipsoid::new(DVec3::ZERO, qj, sj).support_distance(dir);
        // From deep overlap (centres 0.2 of the reach apart) to beyond a cut-off of half a reach.
        let s = reach * rng.range(0.2, 1.5);
        let ei = Ellipsoid::new(DVec3::ZERO, qi, si);
        let ej = Ellipsoid::new(s * dir, qj, sj);
        let c = ellipsoid_ellipsoid(&ei, &ej, None);
        let r = ellipsoid_ellipsoid(&ej, &ei, None);
        let smin = si.min_element().min(sj.min_element());
        for v in [
            c.gap,
            c.normal.x,
            c.normal.y,
            c.normal.z,
            c.lever_i.x,
            c.relative_curvature[0],
            c.relative_curvature[1],
            c.r_eff,
        ] {
            assert!(v.is_finite(), "pair {k}: non-finite {c:?}");
        }
        assert_eq!(c.touching, r.touching, "pair {k}: (i,j) and (j,i) disagree on touching");
        worst_sym = worst_sym.max(((c.gap - r.gap).abs() / smin).max((c.normal + r.normal).length()));
        let (fpw, _, _) = perram_wertheim(&ei, &ej);
        if (fpw < 1.0) != c.touching && c.gap.abs() > 1e-9 * smin {
            pw_disagree += 1;
        }
        let reference = brute_signed_gap(&ei, &ej, &dirs);
        let err = (c.gap - reference).abs() / smin;
        assert!(err < 1e-3, "pair {k}: gap {} vs reference {reference} ({err:.2e} of the smaller semi-axis)", c.gap);
        worst = worst.max(err);
        n_touch += c.touching as usize;
        n_fallback += c.fallback as usize;
    }
    println!(
        "10^5 random pairs ({n_touch} touching) in {:.1} s: worst |gap − reference| {worst:.2e} of the smaller semi-axis, \
         worst (i,j)/(j,i) asymmetry {worst_sym:.2e}, Perram–Wertheim disagreements {pw_disagree}, fallbacks {n_fallback}",
        t.elapsed().as_secs_f64()
    );
    assert_eq!(pw_disagree, 0);
    assert!(worst_sym < 1e-9, "asymmetry {worst_sym}");
}

/// The axial form of a prolate spheroid's matrices (Q = b²I + (a²−b²)uuᵀ, M likewise) against the
/// full matrices R S^±2 Rᵀ: the same support values, and over random pairs of spheroids (every
/// unique axis, prolate in the axial form against oblate ones in the matrix form, separated and
/// overlapping) the same contact as the matrix form to round-off.
#[test]
fn spheroid_axial_form_matches_the_matrix_form() {
    let mut rng = Rng(0xA11A1);
    let matrix_form =
        |e: &Ellipsoid| ShapeMatrices { q: e.support_matrix(), m: e.shape_matrix(), sphere: None, axial: None };
    let spheroid = |rng: &mut Rng| {
        let (a, b) = (rng.log_range(0.2e-3, 5e-3), rng.log_range(0.2e-3, 5e-3));
        let axes = match rng.next_u64() % 3 {
            0 => DVec3::new(a, b, b),
            1 => DVec3::new(b, a, b),
            _ => DVec3::new(b, b, a),
        };
        (Ellipsoid::new(DVec3::ZERO, rng.quat(), axes), a > b)
    };
    let mut worst = [0.0f64; 4];
    let mut worst_matrix_support = 0.0f64;
    for _ in 0..20_000 {
        let ((ei, pi), (mut ej, pj)) = (spheroid(&mut rng), spheroid(&mut rng));
        let (ai, aj) = (ShapeMatrices::of(&ei), ShapeMatrices::of(&ej));
        assert_eq!((ai.axial.is_some(), aj.axial.is_some()), (pi, pj));
        let n = rng.unit();
        let h = ei.support_distance(n);
        worst[0] = worst[0].max(rel(ai.support_distance(n), h));
        worst_matrix_support = worst_matrix_support.max(rel(matrix_form(&ei).support_distance(n), h));
        let reach = ei.bounding_radius() + ej.bounding_radius();
        let d = rng.unit() * reach * rng.range(0.3, 1.3);
        ej.center = d;
        let (mi, mj) = (matrix_form(&ei), matrix_form(&ej));
        let warm = Some((d + 0.3 * reach * rng.unit()).normalize());
        let x = ellipsoid_pair_lean(&ei, &ai, &ej, &aj, d, warm);
        let y = ellipsoid_pair_lean(&ei, &mi, &ej, &mj, d, warm);
        assert_eq!(x.touching, y.touching);
        let scale = d.length() + reach;
        worst[1] = worst[1].max((x.gap - y.gap).abs() / scale);
        worst[2] = worst[2].max((x.normal - y.normal).length());
        for k in 0..2 {
            worst[3] = worst[3].max(rel(x.relative_curvature[k], y.relative_curvature[k]));
            worst[3] = worst[3].max(rel(x.surface_curvature[k], y.surface_curvature[k]));
        }
    }
    println!(
        "axial form: support {:.1e} (matrix form {:.1e}) against the body frame; against the matrix form: gap {:.1e} \
         of the length scale, normal {:.1e}, curvatures {:.1e}",
        worst[0], worst_matrix_support, worst[1], worst[2], worst[3]
    );
    assert!(worst[0] <= worst_matrix_support.max(1e-15), "support distance {:e}", worst[0]);
    assert!(worst[1] < 1e-12 && worst[2] < 1e-9 && worst[3] < 1e-8, "{worst:?}");
}

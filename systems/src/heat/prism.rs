//! The Voronoi prism: particle–fluid–particle conduction of a sphere pair through the cylinder on
//! its Voronoi face, with a solid-side spreading term near the contact (docs/physics.md, "Gas gap:
//! the Voronoi prism").
//!
//! The pair's face (radius f: the circle of the face's area) is the base of a cylinder along the
//! line of centres, from the plane through centre 1 to the plane through centre 2 (heights h₁, h₂
//! from the centres to the face; h₁ + h₂ = d). Heat flows in tubes parallel to the axis; in the
//! tube at radius r the two solid chords s₁, s₂ and the gas between the surfaces are in series:
//!
//! G = ∫_{r_in}^{f} 2πr dr / [ l₁(r)/k₁ + l₂(r)/k₂ + (g(r) + j)/k_f ],
//!
//! s_i = √(R_i² − r²) (0 beyond the sphere), g = h₁ + h₂ − s₁ − s₂, j the temperature-jump distance
//! of the gas ([`GapGas`]). A separated pair's face is its radical plane, h₁ = (R₁² − R₂² + d²)/(2d);
//! a touching pair is taken as two spheres flattened to the contact disc of radius r_c = r_in (h_i =
//! √(R_i² − r_c²)), whose surfaces outside the disc keep their shape, as in the fluid lens.
//!
//! * **Consistency**: with k₁ = k₂ = k_f the tube is uniform, G = k_f π f²/d — the two-point flux
//!   of a Voronoi cell, exact for a uniform medium — so a bed of particles as conductive as the gas
//!   has k_e = k_f. The double cone ([`super::gas_gap::voronoi_cone`]) starts its tubes at the
//!   cone's surface, whose tubes shorten towards the face's edge; on a poured bed it gives
//!   k_e ≈ 1.3 k_f there.
//! * **Spreading**: the tubes forbid the solid to spread heat sideways, which near a point contact
//!   is where most of it crosses the gas (a solid chord of length ≈ R feeds a gas gap ≈ r²/R). The
//!   solid path of a tube is therefore limited to c·r, the size of the solid region that feeds it,
//!   weighted by the square of the contrast: l_i = s_i − w_i (s_i − c r)⁺, w_i = ((1 − k_f/k_i)⁺)².
//!   At k_i = k_f nothing changes (the uniform tube is exact), and the square keeps the limit out
//!   of the first order in k_i − k_f (below); for k_i ≫ k_f the solid path is min(s_i, c r). The
//!   one constant, c = 2.2 ([`DEFAULT_SPREADING`]), is fitted to the exact conduction of a
//!   simple-cubic cell with point contacts (`benches/cell_fd.py`): the model then follows it within
//!   1.3 % at k_s/k_f = 10–1000. With a wide contact disc (r_c = 0.05 R) it over-predicts the cell,
//!   because the disc's own constriction also feeds the gas near it; real-stiffness contacts in
//!   beds under gravity are far smaller (r_c/R ≈ 10⁻³).
//! * **Sharing** ([`prism_sharing`]): in a random bed the half-cylinders of a particle's 13–15
//!   pairs overlap inside it, so plain tubes count its solid more than once: to first order in
//!   δ = k_s/k_f − 1 the bed gives k_e/k_f = 1 + δ Σ_i Σ_j S_ij / (3 V) (S_ij the solid of i inside
//!   the half-cylinder of pair j, V the bed's volume), where the exact first order is
//!   1 + δ (1 − ε) — about 1.3 times less on a poured bed. The shared prism gives particle i's tubes
//!   the solid conductivity k_f + λ_i (k_i − k_f), λ_i = 3 V_i / Σ_j S_ij (at most 1), which makes
//!   the first order exact and leaves the uniform medium (k_i = k_f) and the isothermal-particle
//!   limit (k_i → ∞) as they were. On the simple-cubic cell every half-cylinder holds a whole
//!   hemisphere, λ = 1, and the fit of c stands. On a poured bed (`benches/bed_fd.sh`) the shared
//!   prism follows the bed's exact conduction within 4 % at k_s/k_f = 4.75 and 10, where the exact
//!   value is converged (without sharing: +16–18 %).
//!
//! A fast evaluation (Gauss–Legendre panels between the integrand's kinks, graded at the contact,
//! u = √(R_i² − r²) towards a sphere's rim) and an adaptive reference for the tests.

use std::f64::consts::PI;

use super::gas_gap::{cap, gl_graded, gl_panel, integrate_adaptive, GapGas, SpherePair};

/// The spreading constant c of the solid path limit c·r (dimensionless), fitted to the exact
/// conduction of a simple-cubic cell with point contacts (module notes).
pub const DEFAULT_SPREADING: f64 = 2.2;

/// Solid volume [m³] of a sphere of radius `r` inside the half-cylinder of radius `f` on the
/// pair's axis, from the centre plane to the face at height `h`:
/// ∫₀^{min(f,R)} 2πρ min(√(R² − ρ²), h) dρ.
pub fn solid_in_half_cylinder(r: f64, f: f64, h: f64) -> f64 {
    let a = f.min(r);
    let tail = |x: f64| ((r - x) * (r + x)).max(0.0).powf(1.5);
    if h >= r {
        return 2.0 * PI / 3.0 * (r * r * r - tail(a));
    }
    let rh = cap(r, h);
    if a <= rh {
        PI * h * a * a
    } else {
        PI * h * rh * rh + 2.0 * PI / 3.0 * (h * h * h - tail(a))
    }
}

/// The sharing factors λ_i (module notes) of particles of radii `radius` [m], from every pair
/// that conducts through a face: (i, j, centre distance [m], face radius [m]). λ_i = 3 V_i / Σ_j S_ij,
/// at most 1; a particle without pairs gets 1.
pub fn prism_sharing(radius: &[f64], pairs: impl IntoIterator<Item = (usize, usize, f64, f64)>) -> Vec<f64> {
    let mut sum = vec![0.0; radius.len()];
    for (i, j, d, f) in pairs {
        let (ri, rj) = (radius[i], radius[j]);
        let hi = ((ri * ri - rj * rj + d * d) / (2.0 * d)).clamp(0.0, d);
        sum[i] += solid_in_half_cylinder(ri, f, hi);
        sum[j] += solid_in_half_cylinder(rj, f, d - hi);
    }
    radius.iter().zip(&sum).map(|(&r, &s)| if s > 0.0 { (4.0 * PI * r * r * r / s).min(1.0) } else { 1.0 }).collect()
}

/// The solid's conductivity in a shared prism's tubes [W/(m K)]: k_f + λ (k − k_f).
#[inline]
pub fn shared_conductivity(k: f64, k_f: f64, lambda: f64) -> f64 {
    k_f + lambda * (k - k_f)
}

/// One pair's integrand, set up once.
struct Prism {
    r: [f64; 2],
    /// Centre-to-face heights [m].
    h: [f64; 2],
    /// Separated pair: surface gap d − R₁ − R₂ [m] (< 0 never); touching: None.
    h0: Option<f64>,
    rin: f64,
    face: f64,
    ik: [f64; 2],
    ikf: f64,
    jump: f64,
    /// Contrast weights (1 − k_f/k_i)⁺.
    w: [f64; 2],
    /// Spreading constant (∞: none).
    c: f64,
}

impl Prism {
    fn new(p: &SpherePair, k1: f64, k2: f64, gas: GapGas, face_radius: f64, spreading: Option<f64>) -> Option<Self> {
        let (r1, r2, d) = (p.r1, p.r2, p.distance);
        let (h, h0, rin) = if p.touching() {
            let rc = p.contact_radius.max(0.0).min(r1.min(r2));
            ([cap(r1, rc), cap(r2, rc)], None, rc)
        } else {
            let h1 = (r1 * r1 - r2 * r2 + d * d) / (2.0 * d);
            ([h1, d - h1], Some(d - r1 - r2), 0.0)
        };
        if face_radius <= rin || !(d > 0.0) {
            return None;
        }
        let w = |k: f64| (1.0 - gas.k / k).max(0.0).powi(2);
        Some(Prism {
            r: [r1, r2],
            h,
            h0,
            rin,
            face: face_radius,
            ik: [1.0 / k1, 1.0 / k2],
            ikf: 1.0 / gas.k,
            jump: gas.jump,
            w: [w(k1), w(k2)],
            c: spreading.unwrap_or(f64::INFINITY),
        })
    }

    /// Resistance × (area per 2πr) of the tube at radius r, with the chords q₁, q₂ given (so that
    /// a caller near a rim can pass them without cancellation).
    #[inline]
    fn den(&self, r: f64, q: [f64; 2]) -> f64 {
        let mut res = self.jump * self.ikf;
        for i in 0..2 {
            let s = if r < self.r[i] { q[i] } else { 0.0 };
            // Gas on side i: h_i − s_i, without cancellation where s_i ≈ h_i.
            let gas = if r >= self.r[i] {
                // Beyond the rim the tube is gas from the centre plane: R_i of it (h0 holds the
                // rest) for a separated pair, h_i for a touching one.
                if self.h0.is_some() {
                    self.r[i]
                } else {
                    self.h[i]
                }
            } else if self.h0.is_some() {
                r * r / (self.r[i] + s)
            } else {
                (r - self.rin) * (r + self.rin) / (self.h[i] + s)
            };
            let l = s - self.w[i] * (s - self.c * r).max(0.0);
            res += l * self.ik[i] + gas * self.ikf;
        }
        if let Some(h0) = self.h0 {
            res += h0 * self.ikf;
        }
        res
    }

    #[inline]
    fn f(&self, r: f64) -> f64 {
        2.0 * PI * r / self.den(r, [cap(self.r[0], r), cap(self.r[1], r)])
    }

    /// Radii in (r_in, f) where the integrand has a kink or a square-root end: the two rims and
    /// the two spreading limits s_i = c r; sorted, with r_in first and f last.
    fn breaks(&self) -> ([f64; 6], usize) {
        let mut b = [self.rin, f64::NAN, f64::NAN, f64::NAN, f64::NAN, self.face];
        let mut n = 1;
        for i in 0..2 {
            let rim = self.r[i];
            let kink =
                if self.c.is_finite() && self.w[i] > 0.0 { rim / (1.0 + self.c * self.c).sqrt() } else { f64::NAN };
            for x in [rim, kink] {
                if x > self.rin && x < self.face {
                    b[n] = x;
                    n += 1;
                }
            }
        }
        b[n] = self.face;
        n += 1;
        b[1..n - 1].sort_by(|x, y| x.total_cmp(y));
        (b, n)
    }
}

/// Voronoi-prism conductance [W/K] of a sphere pair (module notes), fast evaluation (≈ 1e-6
/// relative or better against [`voronoi_prism_reference`], see the tests). `k1`, `k2`: solid
/// conductivities of spheres `r1`, `r2` [W/(m K)]; `gas`: k_f [W/(m K)] and its jump distance;
/// `face_radius` [m]: radius of the circle of the pair's face area; `spreading`: the constant c
/// of the solid-path limit (`None`: plain tubes).
pub fn voronoi_prism(
    p: &SpherePair,
    k1: f64,
    k2: f64,
    gas: impl Into<GapGas>,
    face_radius: f64,
    spreading: Option<f64>,
) -> f64 {
    let Some(m) = Prism::new(p, k1, k2, gas.into(), face_radius, spreading) else { return 0.0 };
    let (b, n) = m.breaks();
    let rim = |x: f64| (0..2).find(|&i| x == m.r[i]);
    let rstar = m.r[0] * m.r[1] / (m.r[0] + m.r[1]);
    let mut total = 0.0;
    for k in 0..n - 1 {
        let (mut a, e) = (b[k], b[k + 1]);
        if e <= a {
            continue;
        }
        let rim_i = rim(e);
        if k == 0 {
            // Near panel, graded at the width where the resistance doubles, over the first half.
            let end = a + 0.5 * (e - a);
            let da = m.den(a, [cap(m.r[0], a), cap(m.r[1], a)]);
            let w = ((a * a + 2.0 * rstar * da / m.ikf).sqrt() - a).min(end - a).max(1e-6 * (end - a));
            total += gl_graded(a, end, w, |r| m.f(r));
            a = end;
            if a >= e {
                continue;
            }
        }
        match rim_i {
            Some(i) => {
                // u = √(R_i² − r²): smooth up to the rim, 2πr dr = −2πu du.
                let ri = m.r[i];
                total += gl_panel(0.0, cap(ri, a), |u| {
                    let r = cap(ri, u);
                    let mut q = [cap(m.r[0], r), cap(m.r[1], r)];
                    q[i] = u;
                    2.0 * PI * u / m.den(r, q)
                });
            }
            None => {
                let mid = 0.5 * (a + e);
                total += gl_panel(a, mid, |r| m.f(r)) + gl_panel(mid, e, |r| m.f(r));
            }
        }
    }
    total
}

/// Reference Voronoi-prism conductance [W/K] (same arguments as [`voronoi_prism`]): adaptive
/// Gauss–Kronrod on the literal integrand (chords by square roots, the gas as the difference
/// h₁ + h₂ − s₁ − s₂), split at its kinks and graded towards the contact, relative tolerance
/// 1e-12. Slow; for tests.
pub fn voronoi_prism_reference(
    p: &SpherePair,
    k1: f64,
    k2: f64,
    gas: impl Into<GapGas>,
    face_radius: f64,
    spreading: Option<f64>,
) -> f64 {
    let gas: GapGas = gas.into();
    let Some(m) = Prism::new(p, k1, k2, gas, face_radius, spreading) else { return 0.0 };
    let c = spreading.unwrap_or(f64::INFINITY);
    let f = |r: f64| {
        let mut den = gas.jump / gas.k;
        let mut solid_total = 0.0;
        for i in 0..2 {
            let s = (m.r[i] * m.r[i] - r * r).max(0.0).sqrt().min(m.h[i]);
            solid_total += s;
            let w = m.w[i];
            den += (s - w * (s - c * r).max(0.0)) * m.ik[i];
        }
        den += (m.h[0] + m.h[1] - solid_total).max(0.0) / gas.k;
        2.0 * PI * r / den
    };
    let mut pts: Vec<f64> = vec![m.rin, m.face, m.r[0], m.r[1]];
    if c.is_finite() {
        pts.extend([m.r[0] / (1.0 + c * c).sqrt(), m.r[1] / (1.0 + c * c).sqrt()]);
    }
    let scale = m.r[0].min(m.r[1]);
    pts.extend((1..=10).map(|k| m.rin + scale * 10f64.powi(-k)));
    pts.retain(|&x| x >= m.rin && x <= m.face);
    pts.sort_by(|x, y| x.total_cmp(y));
    pts.windows(2).map(|w| integrate_adaptive(f, w[0], w[1], 1e-12)).sum()
}

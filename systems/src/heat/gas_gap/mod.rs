//! Particle–fluid–particle (gas-gap) conduction between two near or touching bodies, stagnant gas
//! (PHYSICS.md §3). Two models:
//!
//! * **Voronoi double cone** (Cheng, Yu & Zulli, Chem. Eng. Sci. 54 (1999) 4199; the unequal-radius
//!   form of Gan, Zhou & Yu 2016): heat flows in the double cone whose apexes are the two centres
//!   and whose base is the shared Voronoi face; in each annulus the two solid paths and the gas
//!   path are in series. Particle 1 is the smaller one; D₁ = √(R₁² − r_c²) if touching, else
//!   (R₁² − R₂² + d²)/(2d) (the radical plane), D₂ = d − D₁; r₁ = 0.56 R̄ (1 − ε)^{−1/3} (R̄ the mean
//!   radius, ε the bed porosity); r_sf = R₁ r₁/√(r₁² + D₁²) (where the cone of 1 leaves its
//!   surface); r₂ = D₂ r_sf/√(R₂² − r_sf²) (the cone of 2 leaves its surface at the same radius);
//!   G = ∫_{r_in}^{r_sf} 2πr dr / [ (√(R₁²−r²) − rD₁/r₁)/k₁ + (√(R₂²−r²) − rD₂/r₂)/k₂ + g(r)/k_f ],
//!   g(r) = max(0, d − √(R₁²−r²) − √(R₂²−r²)), r_in = r_c if touching else 0.
//! * **Fluid lens** (Rong & Horio 1999; Zhou, Yu & Zulli, AIChE J. 55 (2009) 868): isothermal
//!   particles, gas only: G = k_f ∫_{r_in}^{r_sf} 2πr dr / max(l, g(r)).
//!   - r_sf: a fluid shell of thickness δ_f surrounds the *larger* particle (radius R_L = R_max + δ_f);
//!     r_sf is the radius (about the line of centres) of the circle where that shell meets the
//!     surface of the other particle: x = (R_L² − R_o² + d²)/(2d), r_sf = √(R_L² − x²); r_sf = R_o if
//!     the shell reaches past the other particle's equator (R_L² ≥ d² + R_o²), 0 if they do not meet.
//!     For equal touching spheres and δ_f = 0.4 R this gives r_sf = 0.650 R and reproduces the worked
//!     example of PHYSICS.md §3 to 0.1 %.
//!   - Touching pairs: the gap is measured from the contact disc, g(r) = [√(R₁²−r_c²) − √(R₁²−r²)]
//!     + [√(R₂²−r_c²) − √(R₂²−r²)] for r ≥ r_c (the surfaces outside the flattened contact keep their
//!     undeformed shape). It equals d − √(R₁²−r²) − √(R₂²−r²) when r_c is the radius of the
//!     geometric intersection circle, and is continuous at first touch. Taking that literal form
//!     with a Hertz radius r_c = √(R*δ) < r_x instead would count the overlapped annulus
//!     r_c < r < r_x at the minimum gap l, i.e. π(r_x² − r_c²)k_f/l = πR*δ k_f/l — several times the
//!     whole lens at l = 0.4 nm already for δ = 10⁻⁴ R: an artefact of overlapping rigid spheres.
//!
//! Both models have a fast evaluation (fixed-order Gauss–Legendre on panels with substitutions that
//! make the integrand smooth: an exponential grading r = r_a + w(e^τ − 1) resolving the near-contact
//! peak, of width w where the resistance doubles, and u = √(R₁² − r²) for the outer panel, which
//! removes the square-root end behaviour at the equator) and a reference evaluation (adaptive
//! Gauss–Kronrod 7/15 on the literal integrand, split at its kinks) for the tests.
//!
//! Ellipsoid pairs are integrated over their true surfaces. In the plane through the contact point
//! of i normal to the contact normal, a ray along the normal meets each ellipsoid where a quadratic
//! in its height has a root; its coefficients are linear and quadratic polynomials of the position,
//! so the gap h(x, y) (and the solid path lengths of the cone) cost a square root and a division
//! per body and point, and the shadow of each body is a closed-form ellipse. The integral is taken
//! in polar coordinates stretched by the gap's Hessian (measured on the true surfaces): with
//! x = ρ cos φ/λ₁^p, y = ρ sin φ/λ₂^p, p = ½, the near-contact peak h ≈ h₀ + ρ²/2 is the same in
//! every direction, so 8 trapezoid points in φ integrate it exactly and only the shape away from
//! the contact is sampled ([`fluid_lens_ellipsoid`]); the cone, whose edge is a circle of the
//! physical plane, uses p = ¼, which splits the anisotropy between the peak and the edge
//! ([`voronoi_cone_ellipsoid`]). Each direction is a radial integral in s = ρ²/2 with the panels
//! of the sphere forms (6 Gauss–Legendre points each), its edges (contact edge, the level h = l,
//! the lens shell, a silhouette) by regula falsi from the quadratic-gap guess. Two equal-axis
//! ellipsoids take the sphere formulas. The earlier two-equivalent-spheres form
//! ([`fluid_lens_local`], [`voronoi_cone_local`]: radii ∝ each surface's Gaussian radius of
//! curvature, 1/R₁ + 1/R₂ = √(k₁k₂)) is kept for comparison; it is exact only near the contact
//! (worst 39 % / 91 % over random pairs, see the tests). [`fluid_lens_ellipsoid_reference`] and
//! [`voronoi_cone_ellipsoid_reference`] integrate the same models adaptively with generic ray
//! casts and Euclidean distances (the test reference; it shares the models' constructions —
//! cone geometry, shell thickness — but no ray-cast, distance or quadrature code with the fast forms).

use crate::geometry::{Ellipsoid, EllipsoidContact};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::sync::OnceLock;

mod ellipsoid;
pub use ellipsoid::*;

/// The gas in a gap: its conductivity and the temperature-jump distance of its two walls.
///
/// Where the gap h is not large against the gas's mean free path, the temperature jump at each
/// wall (Smoluchowski) acts as an extra gap g per wall, so a gap conducts as k_f h/(h + 2g) per
/// unit area: every gas resistance of both models is taken as (h + `jump`)/k_f pointwise
/// (PHYSICS.md §3; [`crate::heat::library::Rarefaction`] gives `jump` = 2g). Every function that
/// takes a gas accepts a plain conductivity [W/(m K)] as well: that is the continuum gas, `jump` 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GapGas {
    /// Gas conductivity k_f [W/(m K)].
    pub k: f64,
    /// Temperature-jump distance of the two walls together, 2g [m] (0: continuum).
    pub jump: f64,
}

impl From<f64> for GapGas {
    fn from(k: f64) -> Self {
        GapGas { k, jump: 0.0 }
    }
}

/// Two spheres (or the equivalent spheres of an ellipsoid pair), all lengths [m].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpherePair {
    /// Radius of particle i [m].
    pub r1: f64,
    /// Radius of particle j [m].
    pub r2: f64,
    /// Centre distance d [m]; d < r1 + r2 when touching.
    pub distance: f64,
    /// Contact radius r_c [m] (Hertz √(R*δ), or 0 when apart; ignored when apart).
    pub contact_radius: f64,
}

impl SpherePair {
    /// Pair of radii `r1`, `r2` [m] at centre distance `distance` [m] with contact radius
    /// `contact_radius` [m].
    pub fn new(r1: f64, r2: f64, distance: f64, contact_radius: f64) -> Self {
        Self { r1, r2, distance, contact_radius }
    }

    /// Surface gap d − R₁ − R₂ [m] (negative: overlap).
    pub fn gap(&self) -> f64 {
        self.distance - self.r1 - self.r2
    }

    /// The spheres overlap (d < R₁ + R₂).
    pub fn touching(&self) -> bool {
        self.distance < self.r1 + self.r2
    }

    /// Contact radius used by the heat paths [m]: `contact_radius` when touching, else 0.
    fn r_in(&self) -> f64 {
        if self.touching() {
            self.contact_radius.max(0.0)
        } else {
            0.0
        }
    }
}

/// Parameters of the Voronoi double-cone model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VoronoiCone {
    /// Bed porosity ε (dimensionless) setting the Voronoi face radius 0.56 R̄ (1 − ε)^{−1/3};
    /// `None` = the measured porosity of the bed.
    pub porosity: Option<f64>,
    /// Largest surface gap at which a pair conducts through its cone, in units of the mean radius
    /// R̄ of the pair (dimensionless). Default 1.0 (pairs out to d = 3 R̄ for equal spheres: the
    /// Voronoi neighbours of a random packing; see [`crate::thermal::VoronoiFaces`]).
    pub cutoff_gap: f64,
}

impl Default for VoronoiCone {
    fn default() -> Self {
        Self { porosity: None, cutoff_gap: 1.0 }
    }
}

impl VoronoiCone {
    /// Conductance [W/K] of a sphere pair, 0 beyond the cut-off gap. `k1`, `k2`, `kf` [W/(m K)];
    /// `bed_porosity` (dimensionless) used when `porosity` is `None`.
    pub fn conductance(&self, pair: &SpherePair, k1: f64, k2: f64, kf: impl Into<GapGas>, bed_porosity: f64) -> f64 {
        if pair.gap() > self.cutoff_gap * 0.5 * (pair.r1 + pair.r2) {
            return 0.0;
        }
        voronoi_cone(pair, k1, k2, kf, self.porosity.unwrap_or(bed_porosity))
    }
}

/// Parameters of the fluid-lens model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FluidLens {
    /// Thickness δ_f of the fluid shell around the larger particle, in units of its radius
    /// (volume-equivalent radius for an ellipsoid) (dimensionless). Default 0.4 (codes use 0.2–0.4).
    pub shell_thickness: f64,
    /// Minimum gap l [m]. Default 27.5 nm, the middle of the range in use (0.4 nm–1 µm). The
    /// continuum law k_f/h fails below the gas mean free path (≈ 68 nm in air at 300 K, 1 atm):
    /// with the temperature-jump distance the conductance per area is k_f/(h + 2g), 2g ≈ 2–3 λ for
    /// air on glass, so a physical floor is of order 0.1–0.3 µm, and surface roughness of beads is
    /// similar. 27.5 nm keeps the lineage of the DEM papers; raise it (e.g. 0.2e-6) for
    /// Knudsen-consistent results — the lens conductance of equal touching spheres falls ~7 % per
    /// doubling of l.
    pub min_gap: f64,
}

impl Default for FluidLens {
    fn default() -> Self {
        Self { shell_thickness: 0.4, min_gap: 27.5e-9 }
    }
}

impl FluidLens {
    /// Absolute shell thickness δ_f [m] for a larger particle of radius `r_larger` [m].
    pub fn shell(&self, r_larger: f64) -> f64 {
        self.shell_thickness * r_larger
    }

    /// Conductance [W/K] of a sphere pair in gas `kf` (a conductivity [W/(m K)] or a [`GapGas`]).
    pub fn conductance(&self, pair: &SpherePair, kf: impl Into<GapGas>) -> f64 {
        fluid_lens(pair, kf, self.shell(pair.r1.max(pair.r2)), self.min_gap)
    }
}

// ---------------------------------------------------------------------------------------------
// Quadrature
// ---------------------------------------------------------------------------------------------

/// Gauss–Legendre nodes and weights on [−1, 1] for `n` points (Newton on Pₙ).
pub(crate) fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
            let dx = p1 / dp;
            x -= dx;
            if dx.abs() < 1e-16 {
                break;
            }
        }
        out.push((x, 2.0 / ((1.0 - x * x) * dp * dp)));
    }
    out
}

/// Points per fast panel.
const GL_N: usize = 12;

fn gl16() -> &'static [(f64, f64)] {
    static T: OnceLock<Vec<(f64, f64)>> = OnceLock::new();
    T.get_or_init(|| gauss_legendre(GL_N))
}

/// ∫_a^b f with the fixed 16-point Gauss–Legendre rule.
#[inline]
pub(crate) fn gl_panel(a: f64, b: f64, f: impl Fn(f64) -> f64) -> f64 {
    let h = 0.5 * (b - a);
    let c = 0.5 * (b + a);
    gl16().iter().map(|&(x, w)| w * f(c + h * x)).sum::<f64>() * h
}

/// Gauss–Legendre rule of `n` ≤ 24 points on [−1, 1], cached.
fn gl_rule(n: usize) -> &'static [(f64, f64)] {
    static T: OnceLock<Vec<Vec<(f64, f64)>>> = OnceLock::new();
    &T.get_or_init(|| (0..=24).map(gauss_legendre).collect())[n]
}

/// ∫_a^b f with the rule `rule`.
#[inline]
fn gl_panel_with(rule: &[(f64, f64)], a: f64, b: f64, f: impl Fn(f64) -> f64) -> f64 {
    let h = 0.5 * (b - a);
    let c = 0.5 * (b + a);
    rule.iter().map(|&(x, w)| w * f(c + h * x)).sum::<f64>() * h
}

/// [`gl_graded`] with the rule `rule`.
#[inline]
fn gl_graded_with(rule: &[(f64, f64)], a: f64, b: f64, w: f64, f: impl Fn(f64) -> f64) -> f64 {
    let tau = ((b - a) / w).ln_1p();
    gl_panel_with(rule, 0.0, tau, |t| {
        let et = t.exp();
        w * et * f(a + w * (et - 1.0))
    })
}

/// ∫_a^b f with the exponential grading x = a + w(e^τ − 1), τ ∈ [0, ln(1 + (b − a)/w)].
#[inline]
pub(crate) fn gl_graded(a: f64, b: f64, w: f64, f: impl Fn(f64) -> f64) -> f64 {
    let tau = ((b - a) / w).ln_1p();
    gl_panel(0.0, tau, |t| {
        let et = t.exp();
        w * et * f(a + w * (et - 1.0))
    })
}

const XGK: [f64; 8] = [
    0.991455371120812639206854697526329,
    0.949107912342758524526189684047851,
    0.864864423359769072789712788640926,
    0.741531185599394439863864773280788,
    0.586087235467691130294144845693013,
    0.405845151377397166906606412076961,
    0.207784955007898467600689403773245,
    0.0,
];
const WGK: [f64; 8] = [
    0.022935322010529224963732008058970,
    0.063092092629978553290700663189204,
    0.104790010322250183839876322541518,
    0.140653259715525918745189590510238,
    0.169004726639267902826583426598550,
    0.190350578064785409913256402421014,
    0.204432940075298892414161999234649,
    0.209482141084727828012999174891714,
];
const WG: [f64; 4] = [
    0.129484966168869693270611432679082,
    0.279705391489276667901467771423780,
    0.381830050505118944950369775488975,
    0.417959183673469387755102040816327,
];

/// Gauss–Kronrod 7/15 on one interval: (Kronrod estimate, |Kronrod − Gauss|).
fn gk15(f: &impl Fn(f64) -> f64, a: f64, b: f64) -> (f64, f64) {
    let c = 0.5 * (a + b);
    let h = 0.5 * (b - a);
    let fc = f(c);
    let mut rk = WGK[7] * fc;
    let mut rg = WG[3] * fc;
    for j in 0..7 {
        let x = h * XGK[j];
        let s = f(c - x) + f(c + x);
        rk += WGK[j] * s;
        if j % 2 == 1 {
            rg += WG[j / 2] * s;
        }
    }
    (rk * h, ((rk - rg) * h).abs())
}

/// Adaptive Gauss–Kronrod 7/15 quadrature of `f` over [a, b] [same units as the integral]:
/// global subdivision of the interval with the largest error estimate until the summed estimate
/// is below `rel_tol` × |integral| (or 1e-300), at most 5000 intervals. The test reference.
pub fn integrate_adaptive(f: impl Fn(f64) -> f64, a: f64, b: f64, rel_tol: f64) -> f64 {
    if b <= a {
        return 0.0;
    }
    let (v, e) = gk15(&f, a, b);
    let mut parts = vec![(a, b, v, e)];
    for _ in 0..5000 {
        let total: f64 = parts.iter().map(|p| p.2).sum();
        let err: f64 = parts.iter().map(|p| p.3).sum();
        if err <= rel_tol * total.abs() || err < 1e-300 {
            break;
        }
        let (k, _) = parts.iter().enumerate().fold((0, -1.0), |acc, (k, p)| if p.3 > acc.1 { (k, p.3) } else { acc });
        let (pa, pb, _, _) = parts.swap_remove(k);
        let m = 0.5 * (pa + pb);
        let (v1, e1) = gk15(&f, pa, m);
        let (v2, e2) = gk15(&f, m, pb);
        parts.push((pa, m, v1, e1));
        parts.push((m, pb, v2, e2));
    }
    parts.iter().map(|p| p.2).sum()
}

/// √((R − r)(R + r)) = √(R² − r²), clamped at 0.
#[inline]
pub(crate) fn cap(r_big: f64, r: f64) -> f64 {
    ((r_big - r) * (r_big + r)).max(0.0).sqrt()
}

// ---------------------------------------------------------------------------------------------
// Voronoi double cone
// ---------------------------------------------------------------------------------------------

/// Mean Voronoi face radius r_ij = 0.56 R̄ (1 − ε)^{−1/3} [m] (Yang, Zou & Yu, PRE 65 (2002)
/// 041302) for mean radius `r_mean` [m] and porosity `porosity` (dimensionless).
pub fn voronoi_face_radius(r_mean: f64, porosity: f64) -> f64 {
    0.56 * r_mean * (1.0 - porosity).cbrt().recip()
}

/// Geometry of the double cone, in the labelling of the caller (body 1 = `r1` of the pair).
#[derive(Clone, Copy, Debug)]
struct Cone {
    /// Distances of the two centres from the face plane [m].
    d1: f64,
    d2: f64,
    /// Cone face radii of 1 and 2 [m].
    f1: f64,
    f2: f64,
    /// Outer radius r_sf [m].
    rsf: f64,
    /// Inner radius r_in [m].
    rin: f64,
}

fn cone_geometry(p: &SpherePair, porosity: f64) -> Option<Cone> {
    cone_geometry_face(p, voronoi_face_radius(0.5 * (p.r1 + p.r2), porosity))
}

/// The double cone of a pair whose shared Voronoi face has radius `fs` [m] (in the cone of the
/// smaller sphere, at the face plane).
fn cone_geometry_face(p: &SpherePair, fs: f64) -> Option<Cone> {
    let (r1, r2, d) = (p.r1, p.r2, p.distance);
    let swap = r1 > r2;
    let (rs, rl) = if swap { (r2, r1) } else { (r1, r2) };
    let rin = p.r_in();
    let ds = if p.touching() { cap(rs, rin) } else { (rs * rs - rl * rl + d * d) / (2.0 * d) };
    let dl = d - ds;
    let rsf = rs * fs / (fs * fs + ds * ds).sqrt();
    if rsf <= rin || dl <= 0.0 {
        return None;
    }
    let fl = dl * rsf / cap(rl, rsf);
    Some(if swap {
        Cone { d1: dl, d2: ds, f1: fl, f2: fs, rsf, rin }
    } else {
        Cone { d1: ds, d2: dl, f1: fs, f2: fl, rsf, rin }
    })
}

/// Radius of the geometric intersection circle of two overlapping spheres [m], without cancellation.
fn intersection_radius(r1: f64, r2: f64, d: f64) -> f64 {
    let delta = r1 + r2 - d;
    if delta <= 0.0 {
        return 0.0;
    }
    // R₁ − x = δ (R₂ + d − R₁)/(2d), x the distance of the circle's plane from centre 1.
    let r1mx = delta * (r2 + d - r1) / (2.0 * d);
    (r1mx * (2.0 * r1 - r1mx)).max(0.0).sqrt()
}

/// Voronoi double-cone conductance [W/K] of a sphere pair (module notes; exactly the
/// unequal-radius formula of PHYSICS.md §3), fast evaluation (3–4 panels of 16-point
/// Gauss–Legendre; ~1e-9 relative, see the tests). `k1`, `k2`: solid conductivities of spheres
/// `r1`, `r2` [W/(m K)]; `kf` gas [W/(m K)]; `porosity` ε (dimensionless).
pub fn voronoi_cone(p: &SpherePair, k1: f64, k2: f64, kf: impl Into<GapGas>, porosity: f64) -> f64 {
    voronoi_cone_face(p, k1, k2, kf, voronoi_face_radius(0.5 * (p.r1 + p.r2), porosity))
}

/// [`voronoi_cone`] with the pair's own Voronoi face: `face_radius` [m] is the radius of the
/// circle of the face's area (e.g. from the radical tessellation of the bed,
/// [`crate::heat::tessellation`]) instead of the mean-face formula.
pub fn voronoi_cone_face(p: &SpherePair, k1: f64, k2: f64, kf: impl Into<GapGas>, face_radius: f64) -> f64 {
    let GapGas { k: kf, jump } = kf.into();
    let Some(c) = cone_geometry_face(p, face_radius) else { return 0.0 };
    let (r1, r2, d) = (p.r1, p.r2, p.distance);
    let h0 = d - r1 - r2;
    let (s1, s2) = (c.d1 / c.f1, c.d2 / c.f2);
    let (ik1, ik2, ikf) = (1.0 / k1, 1.0 / k2, 1.0 / kf);
    // Resistance × area-per-2πr: denominator of the integrand, from r and the two caps q₁, q₂.
    let den = |r: f64, q1: f64, q2: f64| {
        let s = r * r;
        let gas = (h0 + s / (r1 + q1) + s / (r2 + q2)).max(0.0) + jump;
        (q1 - r * s1).max(0.0) * ik1 + (q2 - r * s2).max(0.0) * ik2 + gas * ikf
    };
    let f_r = |r: f64| 2.0 * PI * r / den(r, cap(r1, r), cap(r2, r));
    let mut total = 0.0;
    let mut a = c.rin;
    let rx = intersection_radius(r1, r2, d).min(c.rsf);
    if rx > a {
        total += gl_panel(a, rx, f_r);
        a = rx;
    }
    if c.rsf <= a {
        return total;
    }
    // Outer panel in u = √(R_s² − r²) of the smaller sphere (smooth up to its equator).
    let rs = r1.min(r2);
    let m = a + 0.5 * (c.rsf - a);
    let f_u = |u: f64| {
        let r = cap(rs, u);
        let (q1, q2) = if r1 <= r2 { (u, cap(r2, r)) } else { (cap(r1, r), u) };
        2.0 * PI * u / den(r, q1, q2)
    };
    total += gl_panel(cap(rs, c.rsf), cap(rs, m), f_u);
    // Near panel, graded at the width where the resistance doubles.
    let rstar = r1 * r2 / (r1 + r2);
    let da = den(a, cap(r1, a), cap(r2, a));
    let w = ((a * a + 2.0 * rstar * kf * da).sqrt() - a).min(m - a).max(1e-6 * (m - a));
    total + gl_graded(a, m, w, f_r)
}

/// Reference Voronoi double-cone conductance [W/K] (same arguments as [`voronoi_cone`]): adaptive
/// Gauss–Kronrod on the literal integrand in r, split at the intersection circle, relative
/// tolerance 1e-12. Slow; for tests.
pub fn voronoi_cone_reference(p: &SpherePair, k1: f64, k2: f64, kf: impl Into<GapGas>, porosity: f64) -> f64 {
    let GapGas { k: kf, jump } = kf.into();
    let Some(c) = cone_geometry(p, porosity) else { return 0.0 };
    let (r1, r2, d) = (p.r1, p.r2, p.distance);
    let f = |r: f64| {
        let q1 = (r1 * r1 - r * r).max(0.0).sqrt();
        let q2 = (r2 * r2 - r * r).max(0.0).sqrt();
        let den = (q1 - r * c.d1 / c.f1).max(0.0) / k1
            + (q2 - r * c.d2 / c.f2).max(0.0) / k2
            + ((d - q1 - q2).max(0.0) + jump) / kf;
        2.0 * PI * r / den
    };
    let rx = intersection_radius(r1, r2, d).clamp(c.rin, c.rsf);
    integrate_adaptive(f, c.rin, rx, 1e-12) + integrate_adaptive(f, rx, c.rsf, 1e-12)
}

// ---------------------------------------------------------------------------------------------
// Fluid lens
// ---------------------------------------------------------------------------------------------

/// Outer radius r_sf [m] of the fluid lens: where the shell of thickness `shell` δ_f [m] around the
/// sphere of radius `r_shell` [m] meets the surface of the other sphere (radius `r_other` [m]) at
/// centre distance `d` [m] (module notes). 0 if they do not meet; `r_other` past its equator.
pub fn lens_outer_radius(r_shell: f64, r_other: f64, d: f64, shell: f64) -> f64 {
    let rl = r_shell + shell;
    if d >= rl + r_other {
        return 0.0;
    }
    if rl * rl >= d * d + r_other * r_other {
        return r_other;
    }
    let x = (rl * rl - r_other * r_other + d * d) / (2.0 * d);
    (rl * rl - x * x).max(0.0).sqrt().min(r_other)
}

/// Fluid-lens conductance [W/K] of a sphere pair (module notes), shell of thickness `shell` δ_f [m]
/// around the larger sphere, gas conductivity `kf` [W/(m K)], minimum gap `min_gap` l [m]. Fast
/// evaluation in s = r²: the part of the lens below l in closed form, the rest on an exponentially
/// graded panel and a panel in u = √(R_min² − s) (16 Gauss–Legendre points each).
pub fn fluid_lens(p: &SpherePair, kf: impl Into<GapGas>, shell: f64, min_gap: f64) -> f64 {
    let GapGas { k: kf, jump } = kf.into();
    let shell_on_1 = p.r1 >= p.r2;
    fluid_lens_shell(p, GapGas { k: kf, jump }, shell, min_gap, shell_on_1)
}

/// [`fluid_lens`] with the shell around sphere 1 (`shell_on_1`) or sphere 2, whichever is meant to
/// be the larger body (ellipsoid pairs mapped to equivalent spheres).
pub fn fluid_lens_shell(p: &SpherePair, kf: impl Into<GapGas>, shell: f64, min_gap: f64, shell_on_1: bool) -> f64 {
    let GapGas { k: kf, jump } = kf.into();
    let (r1, r2, d) = (p.r1, p.r2, p.distance);
    let rsf = if shell_on_1 { lens_outer_radius(r1, r2, d, shell) } else { lens_outer_radius(r2, r1, d, shell) };
    let rin = p.r_in();
    if rsf <= rin {
        return 0.0;
    }
    let l = min_gap;
    // g(s) = hb + (s − s0)(1/(q1₀ + q1) + 1/(q2₀ + q2)), qᵢ = √(Rᵢ² − s).
    let (s0, hb) = if p.touching() { (rin * rin, 0.0) } else { (0.0, d - r1 - r2) };
    let (q10, q20) = ((r1 * r1 - s0).max(0.0).sqrt(), (r2 * r2 - s0).max(0.0).sqrt());
    let qq = |s: f64| ((r1 * r1 - s).max(0.0).sqrt(), (r2 * r2 - s).max(0.0).sqrt());
    let gq = |s: f64, q1: f64, q2: f64| hb + (s - s0) * (1.0 / (q10 + q1) + 1.0 / (q20 + q2));
    let g = |s: f64| {
        let (q1, q2) = qq(s);
        gq(s, q1, q2)
    };
    let dg = |s: f64| {
        let (q1, q2) = qq(s);
        0.5 / q1.max(1e-300) + 0.5 / q2.max(1e-300)
    };
    let ssf = rsf * rsf;
    let mut total = 0.0;
    let mut sl = s0;
    if hb < l {
        if g(ssf) <= l {
            return PI * kf * (ssf - s0) / (l + jump);
        }
        // g convex increasing: Newton from the tangent point lies right of the root, converges
        // monotonically.
        let mut s = s0 + (l - hb) / dg(s0);
        for _ in 0..30 {
            let step = (g(s) - l) / dg(s);
            s -= step;
            if step.abs() <= 1e-15 * s {
                break;
            }
        }
        sl = s.clamp(s0, ssf);
        total += (sl - s0) / (l + jump);
    }
    let rmin = r1.min(r2);
    let sm = sl + 0.5 * (ssf - sl);
    // Outer panel in u = √(R_min² − s): ds = 2u du.
    let f_u = |u: f64| {
        let s = (rmin - u) * (rmin + u);
        let (q1, q2) = if r1 <= r2 { (u, (r2 * r2 - s).max(0.0).sqrt()) } else { ((r1 * r1 - s).max(0.0).sqrt(), u) };
        2.0 * u / (gq(s, q1, q2).max(l) + jump)
    };
    let u_sf = (rmin * rmin - ssf).max(0.0).sqrt();
    let u_m = (rmin * rmin - sm).max(0.0).sqrt();
    total += gl_panel(u_sf, u_m, f_u);
    // Near panel graded at the scale where g doubles.
    let gl_ = g(sl).max(l) + jump;
    let w = (gl_ / dg(sl)).min(sm - sl).max(1e-9 * (sm - sl));
    total += gl_graded(sl, sm, w, |s| 1.0 / (g(s).max(l) + jump));
    PI * kf * total
}

/// Reference fluid-lens conductance [W/K] (same arguments as [`fluid_lens_shell`]): adaptive
/// Gauss–Kronrod in r on the literal gap d − √(R₁²−r²) − √(R₂²−r²) (apart) or the contact-disc gap
/// (touching), split where the gap equals l (found by bisection), relative tolerance 1e-12.
pub fn fluid_lens_reference(p: &SpherePair, kf: impl Into<GapGas>, shell: f64, min_gap: f64, shell_on_1: bool) -> f64 {
    let GapGas { k: kf, jump } = kf.into();
    let (r1, r2, d) = (p.r1, p.r2, p.distance);
    let rsf = if shell_on_1 { lens_outer_radius(r1, r2, d, shell) } else { lens_outer_radius(r2, r1, d, shell) };
    let rin = p.r_in();
    if rsf <= rin {
        return 0.0;
    }
    let dd = if p.touching() { (r1 * r1 - rin * rin).sqrt() + (r2 * r2 - rin * rin).sqrt() } else { d };
    let g = |r: f64| dd - (r1 * r1 - r * r).max(0.0).sqrt() - (r2 * r2 - r * r).max(0.0).sqrt();
    let f = |r: f64| 2.0 * PI * r * kf / (g(r).max(min_gap) + jump);
    // Breakpoint where g = l.
    let mut rl = rin;
    if g(rin) < min_gap {
        let (mut lo, mut hi) = (rin, rsf);
        if g(rsf) <= min_gap {
            lo = rsf;
        } else {
            for _ in 0..200 {
                let m = 0.5 * (lo + hi);
                if g(m) < min_gap {
                    lo = m;
                } else {
                    hi = m;
                }
            }
        }
        rl = lo;
    }
    integrate_adaptive(f, rin, rl, 1e-12) + integrate_adaptive(f, rl, rsf, 1e-12)
}

/// Closed form for two equal spheres of radius `r` [m] just touching: G ≈ π k_f R [1 +
/// ln(r_sf²/(R l))] [W/K] (the gap taken as r²/R; `kf` [W/(m K)], `r_sf`, `min_gap` l [m]).
pub fn fluid_lens_equal_closed_form(r: f64, kf: f64, r_sf: f64, min_gap: f64) -> f64 {
    PI * kf * r * (1.0 + (r_sf * r_sf / (r * min_gap)).ln())
}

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

// ---------------------------------------------------------------------------------------------
// Ellipsoid pairs: local geometry
// ---------------------------------------------------------------------------------------------

/// Local geometry of an ellipsoid (or any convex) pair, as recorded in a contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalPair {
    /// Surface separation h₀ along the common normal [m]; negative: overlap.
    pub gap: f64,
    /// Contact radius r_c [m] (touching pairs; e.g. √(a_c b_c) of the Hertz ellipse).
    pub contact_radius: f64,
    /// Principal relative curvatures (k₁, k₂) of the gap [1/m] (h ≈ h₀ + (k₁x² + k₂y²)/2).
    pub relative_curvature: [f64; 2],
    /// Principal curvatures of surface i at its contact point [1/m].
    pub curvature_i: [f64; 2],
    /// Principal curvatures of surface j at its contact point [1/m].
    pub curvature_j: [f64; 2],
}

impl LocalPair {
    /// From an [`EllipsoidContact`] and a contact radius `contact_radius` [m].
    pub fn from_contact(c: &EllipsoidContact, contact_radius: f64) -> Self {
        Self {
            gap: c.gap,
            contact_radius,
            relative_curvature: c.relative_curvature,
            curvature_i: c.curvature_i.k,
            curvature_j: c.curvature_j.k,
        }
    }

    /// The two equivalent spheres (module notes): Rᵢ′ ∝ 1/√(κᵢ₁κᵢ₂), scaled so that
    /// 1/R₁′ + 1/R₂′ = √(k₁k₂); centre distance R₁′ + R₂′ + h₀. Two spheres give themselves back
    /// (to round-off).
    pub fn equivalent_spheres(&self) -> SpherePair {
        let gi = (self.curvature_i[0] * self.curvature_i[1]).sqrt();
        let gj = (self.curvature_j[0] * self.curvature_j[1]).sqrt();
        let ge = (self.relative_curvature[0] * self.relative_curvature[1]).sqrt();
        let lambda = (gi + gj) / ge;
        let (r1, r2) = (lambda / gi, lambda / gj);
        SpherePair { r1, r2, distance: r1 + r2 + self.gap, contact_radius: self.contact_radius }
    }
}

/// Fast fluid-lens conductance [W/K] of an ellipsoid pair from its local geometry: the sphere
/// formula on the [`LocalPair::equivalent_spheres`], shell `shell` δ_f [m] around body i if
/// `shell_on_i` else j, `kf` [W/(m K)], `min_gap` [m].
pub fn fluid_lens_local(local: &LocalPair, kf: impl Into<GapGas>, shell: f64, min_gap: f64, shell_on_i: bool) -> f64 {
    let GapGas { k: kf, jump } = kf.into();
    fluid_lens_shell(&local.equivalent_spheres(), GapGas { k: kf, jump }, shell, min_gap, shell_on_i)
}

/// Fast Voronoi-cone conductance [W/K] of an ellipsoid pair from its local geometry: the sphere
/// formula on the [`LocalPair::equivalent_spheres`] (R̄ their mean radius). `ki`, `kj`, `kf`
/// [W/(m K)], `porosity` dimensionless.
pub fn voronoi_cone_local(local: &LocalPair, ki: f64, kj: f64, kf: impl Into<GapGas>, porosity: f64) -> f64 {
    let GapGas { k: kf, jump } = kf.into();
    voronoi_cone(&local.equivalent_spheres(), ki, kj, GapGas { k: kf, jump }, porosity)
}

// ---------------------------------------------------------------------------------------------
// Ellipsoid pairs: reference integrals over the true surfaces
// ---------------------------------------------------------------------------------------------

/// Ray p(t) = o + t n against an ellipsoid: the two roots t₋ ≤ t₊, or None if it misses.
fn ray_ellipsoid(e: &Ellipsoid, o: DVec3, n: DVec3) -> Option<(f64, f64)> {
    let inv = e.orientation.inverse();
    let p = inv * (o - e.center) / e.semi_axes;
    let v = inv * n / e.semi_axes;
    let a = v.length_squared();
    let b = p.dot(v);
    let c = p.length_squared() - 1.0;
    let disc = b * b - a * c;
    if disc < 0.0 {
        return None;
    }
    let sq = disc.sqrt();
    // Stable roots.
    let qn = if b >= 0.0 { -(b + sq) } else { -b + sq };
    if qn == 0.0 {
        return Some((0.0, 0.0));
    }
    let (t1, t2) = (qn / a, c / qn);
    Some((t1.min(t2), t1.max(t2)))
}

/// Euclidean distance [m] from `x` to the surface of `e` for `x` outside (0 inside), by Newton on
/// Eberly's secular equation Σ (eᵢyᵢ/(t + eᵢ²))² = 1 (convex, decreasing: monotone from t = 0).
fn distance_to_ellipsoid(e: &Ellipsoid, x: DVec3) -> f64 {
    let y = (e.orientation.inverse() * (x - e.center)).abs();
    let s = e.semi_axes;
    if (y / s).length_squared() <= 1.0 {
        return 0.0;
    }
    let s2 = s * s;
    let mut t = 0.0;
    for _ in 0..100 {
        let r = s * y / (DVec3::splat(t) + s2);
        let f = r.length_squared() - 1.0;
        let df = -2.0 * (r * r / (DVec3::splat(t) + s2)).element_sum();
        let step = f / df;
        t -= step;
        if step.abs() <= 1e-15 * t.abs().max(s2.min_element()) {
            break;
        }
    }
    let xc = s2 * y / (DVec3::splat(t) + s2);
    (xc - y).length()
}

/// The frame of the reference integrals: origin at `c.point_i`, axis `c.normal`, tangents.
fn contact_frame(c: &EllipsoidContact) -> (DVec3, DVec3, DVec3, DVec3) {
    let (t1, t2) = c.normal.any_orthonormal_pair();
    (c.point_i, c.normal, t1, t2)
}

/// Along the ray at (x, y) of the frame: (t_i, t_j) = the exit point of i and the entry point of j
/// along the normal, relative to the origin [m]; None if the ray misses either body.
fn ray_heights(ei: &Ellipsoid, ej: &Ellipsoid, o: DVec3, n: DVec3) -> Option<(f64, f64)> {
    let (_, ti) = ray_ellipsoid(ei, o, n)?;
    let (tj, _) = ray_ellipsoid(ej, o, n)?;
    Some((ti, tj))
}

/// Reference fluid-lens conductance [W/K] of two ellipsoids over their true surfaces.
///
/// In the plane through `c.point_i` perpendicular to the normal, in polar coordinates (r, θ), the
/// gap h(r, θ) is ray-cast along the normal. The lens covers the rays whose point on the other
/// body lies within `shell` δ_f [m] (true Euclidean distance) of the shell body (i if `shell_on_i`);
/// touching pairs start at the contact boundary h + s = 0 with the shift s = −h₀ − r_c²/(2R_e)
/// (the area of {h + s ≤ 0} is π r_c² to leading order, as for the sphere's contact disc).
/// G = k_f Σ_θ Δθ ∫ r dr / max(l, h + s): `n_theta` trapezoid points in θ (periodic: spectral),
/// adaptive Gauss–Kronrod in r (1e-10) with a breakpoint where h + s = l. Slow; for tests.
#[allow(clippy::too_many_arguments)]
pub fn fluid_lens_ellipsoid_reference(
    ei: &Ellipsoid,
    ej: &Ellipsoid,
    c: &EllipsoidContact,
    contact_radius: f64,
    kf: impl Into<GapGas>,
    shell: f64,
    min_gap: f64,
    shell_on_i: bool,
    n_theta: usize,
) -> f64 {
    let GapGas { k: kf, jump } = kf.into();
    let (o, n, t1, t2) = contact_frame(c);
    let shift = if c.gap < 0.0 {
        let re = 1.0 / (c.relative_curvature[0] * c.relative_curvature[1]).sqrt();
        -c.gap - contact_radius * contact_radius / (2.0 * re)
    } else {
        0.0
    };
    let r_max = ei.semi_axes.max_element().max(ej.semi_axes.max_element()) * 2.0;
    let r_step = ei.semi_axes.min_element().min(ej.semi_axes.min_element()) / 128.0;
    let mut total = 0.0;
    for it in 0..n_theta {
        let th = 2.0 * PI * (it as f64 + 0.5) / n_theta as f64;
        let dir = th.cos() * t1 + th.sin() * t2;
        // Gap at radius r (None: outside the lens).
        let gap = |r: f64| -> Option<f64> {
            let oo = o + r * dir;
            let (ti, tj) = ray_heights(ei, ej, oo, n)?;
            let (shell_body, other_point) = if shell_on_i { (ei, oo + tj * n) } else { (ej, oo + ti * n) };
            if distance_to_ellipsoid(shell_body, other_point) > shell {
                return None;
            }
            Some(tj - ti + shift)
        };
        // Outer edge: march, then bisect.
        let mut r_out = 0.0;
        let mut r = 0.0;
        while r < r_max {
            let rn = r + r_step;
            if gap(rn).is_none() {
                let (mut lo, mut hi) = (r, rn);
                for _ in 0..60 {
                    let m = 0.5 * (lo + hi);
                    if gap(m).is_some() {
                        lo = m;
                    } else {
                        hi = m;
                    }
                }
                r_out = lo;
                break;
            }
            r = rn;
            r_out = r;
        }
        if gap(0.0).is_none() {
            continue;
        }
        // Inner edge (touching): h + s = 0.
        let hs = |r: f64| gap(r).unwrap_or(f64::INFINITY);
        let bisect_level = |level: f64, lo0: f64, hi0: f64| {
            let (mut lo, mut hi) = (lo0, hi0);
            for _ in 0..100 {
                let m = 0.5 * (lo + hi);
                if hs(m) < level {
                    lo = m;
                } else {
                    hi = m;
                }
            }
            lo
        };
        let r_in = if hs(0.0) < 0.0 { bisect_level(0.0, 0.0, r_out) } else { 0.0 };
        if r_out <= r_in {
            continue;
        }
        let r_l = if hs(r_in) < min_gap {
            if hs(r_out) < min_gap {
                r_out
            } else {
                bisect_level(min_gap, r_in, r_out)
            }
        } else {
            r_in
        };
        let f = |r: f64| r / (hs(r).max(min_gap) + jump);
        total += integrate_adaptive(f, r_in, r_l, 1e-10) + integrate_adaptive(f, r_l, r_out, 1e-10);
    }
    kf * total * 2.0 * PI / n_theta as f64
}

/// Reference Voronoi-cone conductance [W/K] of two ellipsoids over their true surfaces.
///
/// The cone (apexes, face radii, r_in, r_sf: the construction of the model) is that of the
/// equivalent spheres of `local` ([`LocalPair::equivalent_spheres`]); the gas gap and the solid
/// path lengths use the true surfaces ray-cast along the normal: solid_i = Rᵢ′ + t_i(r, θ) −
/// r D_i/r_i (t_i the height of surface i above `c.point_i`, so this is √(Rᵢ′² − r²) − r D_i/r_i
/// for a sphere), similarly for j, gas = max(0, t_j − t_i). A ray that misses a body carries nothing.
/// `n_theta` trapezoid points in θ, adaptive Gauss–Kronrod in r (1e-10). Slow; for tests.
#[allow(clippy::too_many_arguments)]
pub fn voronoi_cone_ellipsoid_reference(
    ei: &Ellipsoid,
    ej: &Ellipsoid,
    c: &EllipsoidContact,
    local: &LocalPair,
    ki: f64,
    kj: f64,
    kf: impl Into<GapGas>,
    porosity: f64,
    n_theta: usize,
) -> f64 {
    let GapGas { k: kf, jump } = kf.into();
    let sp = local.equivalent_spheres();
    let Some(cone) = cone_geometry(&sp, porosity) else { return 0.0 };
    let (o, n, t1, t2) = contact_frame(c);
    let (s1, s2) = (cone.d1 / cone.f1, cone.d2 / cone.f2);
    let (r1, r2, h0) = (sp.r1, sp.r2, c.gap);
    let rx = intersection_radius(r1, r2, sp.distance).clamp(cone.rin, cone.rsf);
    let mut total = 0.0;
    for it in 0..n_theta {
        let th = 2.0 * PI * (it as f64 + 0.5) / n_theta as f64;
        let dir = th.cos() * t1 + th.sin() * t2;
        let f = |r: f64| {
            let Some((ti, tj)) = ray_heights(ei, ej, o + r * dir, n) else { return 0.0 };
            let sol_i = (r1 + ti - r * s1).max(0.0);
            let sol_j = (h0 + r2 - r * s2 - tj).max(0.0);
            let gas = (tj - ti).max(0.0);
            r / (sol_i / ki + sol_j / kj + (gas + jump) / kf)
        };
        total += integrate_adaptive(f, cone.rin, rx, 1e-10) + integrate_adaptive(f, rx, cone.rsf, 1e-10);
    }
    total * 2.0 * PI / n_theta as f64
}

// ---------------------------------------------------------------------------------------------
// Ellipsoid pairs: fast form over the true surfaces
// ---------------------------------------------------------------------------------------------

/// Angular points of the fast ellipsoid forms (trapezoid, periodic) in the stretched coordinates.
pub const ELL_NPHI: usize = 8;
/// Gauss–Legendre points per radial panel of the fast ellipsoid forms.
pub const ELL_NGL: usize = 6;
/// Stretch exponent of the cone's coordinates (λ^¼: see [`voronoi_cone_ellipsoid_with`]).
const CONE_STRETCH: f64 = 0.25;

/// One body seen from the contact frame: a ray o + ρu + t n meets the ellipsoid where the
/// quadratic a t² + 2b t + c = 0 in the body's scaled coordinates, with b linear and c quadratic in ρ.
#[derive(Clone, Copy, Debug)]
struct BodyRays {
    /// Scaled body coordinates of the origin, of the two frame tangents and of the normal.
    p0: DVec3,
    t1: DVec3,
    t2: DVec3,
    v: DVec3,
    /// Semi-axes [m].
    s: DVec3,
}

impl BodyRays {
    fn new(e: &Ellipsoid, o: DVec3, t1: DVec3, t2: DVec3, n: DVec3) -> Self {
        let inv = e.orientation.inverse();
        let s = e.semi_axes;
        Self { p0: inv * (o - e.center) / s, t1: inv * t1 / s, t2: inv * t2 / s, v: inv * n / s, s }
    }

    /// The rays along the frame direction u = ux t₁ + uy t₂ (not necessarily unit).
    fn line(&self, ux: f64, uy: f64) -> Line {
        let u = ux * self.t1 + uy * self.t2;
        let a = self.v.length_squared();
        Line {
            p0: self.p0,
            u,
            v: self.v,
            s: self.s,
            a,
            b0: self.p0.dot(self.v),
            b1: u.dot(self.v),
            c0: self.p0.length_squared() - 1.0,
            c1: 2.0 * self.p0.dot(u),
            c2: u.length_squared(),
        }
    }
}

/// Ray heights along one direction of the contact plane: t(ρ) roots of a t² + 2b(ρ)t + c(ρ) = 0.
#[derive(Clone, Copy, Debug)]
struct Line {
    /// Scaled body coordinates of the origin, the direction and the normal; semi-axes [m].
    p0: DVec3,
    u: DVec3,
    v: DVec3,
    s: DVec3,
    a: f64,
    b0: f64,
    b1: f64,
    c0: f64,
    c1: f64,
    c2: f64,
}

impl Line {
    /// (entry, exit) heights at ρ (the discriminant clamped at 0 past the silhouette).
    /// Body-frame position [m] of the point at (ρ, t).
    #[inline]
    fn body_point(&self, r: f64, t: f64) -> DVec3 {
        self.s * (self.p0 + r * self.u + t * self.v)
    }

    /// Exit height at ρ (the larger root; one division).
    #[inline]
    fn exit(&self, r: f64) -> f64 {
        let b = self.b0 + self.b1 * r;
        let c = self.c0 + r * (self.c1 + r * self.c2);
        let sq = (b * b - self.a * c).max(0.0).sqrt();
        if b >= 0.0 {
            // Larger root −c/(b + √D): no cancellation.
            if b + sq == 0.0 {
                0.0
            } else {
                -c / (b + sq)
            }
        } else {
            (sq - b) / self.a
        }
    }

    /// Entry height at ρ (the smaller root; one division).
    #[inline]
    fn entry(&self, r: f64) -> f64 {
        let b = self.b0 + self.b1 * r;
        let c = self.c0 + r * (self.c1 + r * self.c2);
        let sq = (b * b - self.a * c).max(0.0).sqrt();
        if b >= 0.0 {
            -(b + sq) / self.a
        } else if sq - b == 0.0 {
            0.0
        } else {
            c / (sq - b)
        }
    }

    /// The ρ > 0 where the rays leave the body's shadow (discriminant (b₁² − a c₂)ρ² + (2b₀b₁ −
    /// a c₁)ρ + b₀² − a c₀ = 0, concave with a non-negative value at 0).
    fn silhouette(&self) -> f64 {
        let qa = (self.b1 * self.b1 - self.a * self.c2).min(-1e-300);
        let qb = 2.0 * self.b0 * self.b1 - self.a * self.c1;
        let qc = (self.b0 * self.b0 - self.a * self.c0).max(0.0);
        let sq = (qb * qb - 4.0 * qa * qc).max(0.0).sqrt();
        if qb >= 0.0 {
            (qb + sq) / (-2.0 * qa)
        } else {
            2.0 * qc / (sq - qb)
        }
    }
}

/// A pair of ellipsoids in the contact frame, in the *stretched* coordinates of the gap: near the
/// contact h ≈ h₀ + ρ²/2 in every direction φ (x = ρ cos φ/√λ₁ along e₁, y = ρ sin φ/√λ₂ along
/// e₂, λ the eigenvalues of the gap's Hessian measured on the true surfaces), so the near-contact
/// peak, which dominates, is isotropic and a few trapezoid points in φ integrate it exactly.
struct StretchedPair {
    i: BodyRays,
    j: BodyRays,
    /// Principal directions (frame components) and curvatures λ of the gap.
    e1: [f64; 2],
    e2: [f64; 2],
    lam: [f64; 2],
    /// Stretch factors λ₁^p, λ₂^p of the coordinates (p = ½: the gap is isotropic).
    st: [f64; 2],
}

impl StretchedPair {
    /// The pair seen from `point_i` along `normal`, coordinates stretched by λ^`p`.
    fn new(ei: &Ellipsoid, ej: &Ellipsoid, point_i: DVec3, normal: DVec3, p: f64) -> Self {
        let (t1, t2) = normal.any_orthonormal_pair();
        let bi = BodyRays::new(ei, point_i, t1, t2, normal);
        let bj = BodyRays::new(ej, point_i, t1, t2, normal);
        // Hessian of h = t_j,entry − t_i,exit at the origin by symmetric differences along three
        // directions (error O(ε²) relative).
        let eps = 1e-3 * ei.semi_axes.min_element().min(ej.semi_axes.min_element());
        let h = |ux: f64, uy: f64, r: f64| bj.line(ux, uy).entry(r) - bi.line(ux, uy).exit(r);
        let h00 = h(1.0, 0.0, 0.0);
        let d2 = |ux: f64, uy: f64| (h(ux, uy, eps) + h(ux, uy, -eps) - 2.0 * h00) / (eps * eps);
        let hxx = d2(1.0, 0.0);
        let hyy = d2(0.0, 1.0);
        let hxy = d2(std::f64::consts::FRAC_1_SQRT_2, std::f64::consts::FRAC_1_SQRT_2) - 0.5 * (hxx + hyy);
        let psi = 0.5 * (2.0 * hxy).atan2(hxx - hyy);
        let (s, c) = psi.sin_cos();
        let l1 = hxx * c * c + 2.0 * hxy * s * c + hyy * s * s;
        let l2 = hxx * s * s - 2.0 * hxy * s * c + hyy * c * c;
        let floor = 1e-6 * (l1.abs() + l2.abs());
        let lam = [l1.max(floor), l2.max(floor)];
        let st = if p == 0.5 { [lam[0].sqrt(), lam[1].sqrt()] } else { [lam[0].powf(p), lam[1].powf(p)] };
        Self { i: bi, j: bj, e1: [c, s], e2: [-s, c], lam, st }
    }

    /// Lines of i and j along the stretched direction φ, the length |u(φ)| of the frame direction
    /// per unit ρ, and the curvature k_φ of the gap in ρ (h ≈ h₀ + k_φρ²/2; 1 for p = ½).
    fn lines(&self, phi: f64) -> (Line, Line, f64, f64) {
        let (s, c) = phi.sin_cos();
        let (a, b) = (c / self.st[0], s / self.st[1]);
        let ux = a * self.e1[0] + b * self.e2[0];
        let uy = a * self.e1[1] + b * self.e2[1];
        let k = self.lam[0] * a * a + self.lam[1] * b * b;
        (self.i.line(ux, uy), self.j.line(ux, uy), (ux * ux + uy * uy).sqrt(), k)
    }

    /// Area per (ρ dρ dφ) [1].
    fn jacobian(&self) -> f64 {
        1.0 / (self.st[0] * self.st[1])
    }
}

/// Root of the increasing `f` on [lo, hi] (f(lo) < 0 < f(hi)), started from `guess`:
/// Illinois regula falsi, relative tolerance `tol` of the bracket.
fn root_increasing(f: impl Fn(f64) -> f64, lo: f64, hi: f64, guess: f64, tol: f64) -> f64 {
    let (mut a, mut b) = (lo, hi);
    let (mut fa, mut fb) = (f(a), f(b));
    // Tighten the bracket around the guess (usually excellent: the quadratic gap).
    if guess > a && guess < b {
        let dg = 1e-3 * (guess - a).max(1e-12 * (b - a)) * if tol > 1e-6 { 20.0 } else { 1.0 };
        for x in [guess - dg, guess + dg] {
            if x > a && x < b {
                let fx = f(x);
                if fx < 0.0 {
                    a = x;
                    fa = fx;
                } else {
                    b = x;
                    fb = fx;
                }
            }
        }
    }
    let mut side = 0;
    for _ in 0..60 {
        if b - a <= tol * b.abs().max(1e-300) {
            break;
        }
        let x = (a * fb - b * fa) / (fb - fa);
        let x = if x > a && x < b { x } else { 0.5 * (a + b) };
        let fx = f(x);
        if fx < 0.0 {
            a = x;
            fa = fx;
            if side == -1 {
                fb *= 0.5;
            }
            side = -1;
        } else {
            b = x;
            fb = fx;
            if side == 1 {
                fa *= 0.5;
            }
            side = 1;
        }
    }
    if fa.abs() < fb.abs() {
        a
    } else {
        b
    }
}

/// ∫_{ρ_a}^{ρ_b} f(ρ) ρ dρ for a panel that ends at a silhouette, where the heights behave like
/// √(ρ_b − ρ): in v with ρ = ρ_b − v², ∫ f 2vρ dv, smooth.
#[inline]
fn gl_silhouette(rule: &[(f64, f64)], rho_a: f64, rho_b: f64, f: impl Fn(f64) -> f64) -> f64 {
    let vmax = (rho_b - rho_a).max(0.0).sqrt();
    gl_panel_with(rule, 0.0, vmax, |v| {
        let r = rho_b - v * v;
        2.0 * v * r * f(r)
    })
}

/// Distance [m] of the body-frame point `y` [m] from the ellipsoid of semi-axes `s` [m] (0 inside):
/// Newton on Eberly's secular equation F(t) = Σ (sᵢyᵢ/(t + sᵢ²))² − 1, convex and decreasing for
/// t > −s_min², from the warm start `*t0` (clamped to ≥ 0; a start right of the root lands left of
/// it after one step, then converges monotonically), to 1e-8 relative; `*t0` is updated.
#[inline]
fn shell_distance(y: DVec3, s: DVec3, t0: &mut f64) -> f64 {
    let y = y.abs();
    if (y / s).length_squared() <= 1.0 {
        return 0.0;
    }
    let s2 = s * s;
    let mut t = t0.max(0.0);
    let sy = s * y;
    for _ in 0..40 {
        let inv = (DVec3::splat(t) + s2).recip();
        let r = sy * inv;
        let r2 = r * r;
        let f = r2.element_sum() - 1.0;
        let df = -2.0 * (r2 * inv).element_sum();
        let step = f / df;
        t = (t - step).max(0.0);
        if step.abs() <= 1e-8 * t.abs().max(s2.min_element()) {
            break;
        }
    }
    *t0 = t;
    let xc = s2 * y / (DVec3::splat(t) + s2);
    (xc - y).length()
}

/// Fast fluid-lens conductance [W/K] of two ellipsoids over their true surfaces (the model of
/// [`fluid_lens_ellipsoid_reference`], integrated by a fixed rule): the gap h(ρ, φ) by closed-form
/// ray casts along `normal` from `point_i` (the contact point on i), in the stretched coordinates
/// of [`StretchedPair`]; in each of [`ELL_NPHI`] directions φ the lens edge (the shell criterion,
/// or the silhouette of a body), the contact edge and the level h = l by a few regula-falsi steps,
/// and the radial integral in s = ρ²/2 (where h ≈ h₀ + s) as in the sphere form: the part below l
/// in closed form, a graded and an outer Gauss–Legendre panel ([`ELL_NGL`] points). `local`: the
/// contact's gap, relative curvatures (they set the touching shift) and contact radius; `kf`
/// [W/(m K)], `shell` δ_f [m] around i if `shell_on_i` else j, `min_gap` l [m]. Two spheres:
/// exactly [`fluid_lens_local`].
#[allow(clippy::too_many_arguments)]
pub fn fluid_lens_ellipsoid(
    ei: &Ellipsoid,
    ej: &Ellipsoid,
    point_i: DVec3,
    normal: DVec3,
    local: &LocalPair,
    kf: impl Into<GapGas>,
    shell: f64,
    min_gap: f64,
    shell_on_i: bool,
) -> f64 {
    let GapGas { k: kf, jump } = kf.into();
    if ei.is_sphere() && ej.is_sphere() {
        return fluid_lens_local(local, GapGas { k: kf, jump }, shell, min_gap, shell_on_i);
    }
    fluid_lens_ellipsoid_with(
        ei,
        ej,
        point_i,
        normal,
        local,
        GapGas { k: kf, jump },
        shell,
        min_gap,
        shell_on_i,
        ELL_NPHI,
        ELL_NGL,
    )
}

/// [`fluid_lens_ellipsoid`] with `n_phi` directions and `n_gl` points per panel, and no sphere
/// shortcut (convergence studies).
#[allow(clippy::too_many_arguments)]
pub fn fluid_lens_ellipsoid_with(
    ei: &Ellipsoid,
    ej: &Ellipsoid,
    point_i: DVec3,
    normal: DVec3,
    local: &LocalPair,
    kf: impl Into<GapGas>,
    shell: f64,
    min_gap: f64,
    shell_on_i: bool,
    n_phi: usize,
    n_gl: usize,
) -> f64 {
    let GapGas { k: kf, jump } = kf.into();
    let rule = gl_rule(n_gl);
    let sp = StretchedPair::new(ei, ej, point_i, normal, 0.5);
    // The lens edge of the equivalent spheres, in ρ (h − h₀ ≈ ρ²/2): the first guess.
    let eq = local.equivalent_spheres();
    let r_sf = if shell_on_i {
        lens_outer_radius(eq.r1, eq.r2, eq.distance, shell)
    } else {
        lens_outer_radius(eq.r2, eq.r1, eq.distance, shell)
    };
    let mut rho_guess = r_sf * (1.0 / eq.r1 + 1.0 / eq.r2).sqrt();
    let shift = if local.gap < 0.0 {
        let re = 1.0 / (local.relative_curvature[0] * local.relative_curvature[1]).sqrt();
        -local.gap - local.contact_radius * local.contact_radius / (2.0 * re)
    } else {
        0.0
    };
    let l = min_gap;
    let mut total = 0.0;
    let mut t_warm = 0.0;
    for m in 0..n_phi {
        let phi = 2.0 * PI * (m as f64 + 0.5) / n_phi as f64;
        let (li, lj, _, _) = sp.lines(phi);
        let rho_sil = li.silhouette().min(lj.silhouette());
        let g = |r: f64| lj.entry(r) - li.exit(r) + shift;
        // Shell criterion: distance of the other body's point from the shell body, minus δ_f.
        let warm = std::cell::Cell::new(t_warm);
        let excess = |r: f64| {
            let mut t = warm.get();
            let d = if shell_on_i {
                shell_distance(li.body_point(r, lj.entry(r)), li.s, &mut t)
            } else {
                shell_distance(lj.body_point(r, li.exit(r)), lj.s, &mut t)
            };
            warm.set(t);
            d - shell
        };
        // At ρ = 0 the other body's point is the closest point: its distance is the gap.
        if local.gap > shell {
            continue;
        }
        let (rho_out, at_sil) = if excess(rho_sil) <= 0.0 {
            (rho_sil, true)
        } else {
            (root_increasing(excess, 0.0, rho_sil, rho_guess, 1e-3), false)
        };
        rho_guess = rho_out;
        t_warm = warm.get();
        let s_out = 0.5 * rho_out * rho_out;
        // In s = ρ²/2: g ≈ g(0) + s.
        let gs = |s: f64| g((2.0 * s).sqrt());
        let g0 = g(0.0);
        let s_in = if g0 < 0.0 {
            if gs(s_out) <= 0.0 {
                continue;
            }
            root_increasing(gs, 0.0, s_out, -g0, 1e-9)
        } else {
            0.0
        };
        let mut sl = s_in;
        let g_in = gs(s_in).max(0.0);
        if g_in < l {
            if gs(s_out) <= l {
                total += (s_out - s_in) / (l + jump);
                continue;
            }
            sl = root_increasing(|s| gs(s) - l, s_in, s_out, s_in + l - g_in, 1e-9);
            total += (sl - s_in) / (l + jump);
        }
        let sm = sl + 0.5 * (s_out - sl);
        let w = (gs(sl).max(l) + jump).min(sm - sl).max(1e-9 * (sm - sl));
        total += gl_graded_with(rule, sl, sm, w, |s| 1.0 / (gs(s).max(l) + jump));
        let rho_m = (2.0 * sm).sqrt();
        total += if at_sil {
            gl_silhouette(rule, rho_m, rho_out, |r| 1.0 / (g(r).max(l) + jump))
        } else {
            gl_panel_with(rule, rho_m, rho_out, |r| r / (g(r).max(l) + jump))
        };
    }
    kf * total * sp.jacobian() * 2.0 * PI / n_phi as f64
}

/// Fast Voronoi-cone conductance [W/K] of two ellipsoids over their true surfaces (the model of
/// [`voronoi_cone_ellipsoid_reference`]: the cone of the [`LocalPair::equivalent_spheres`], the
/// gas gap and the solid path lengths of the true surfaces, nothing where a ray misses a body),
/// integrated by a fixed rule: in each of [`ELL_NPHI`] directions φ of the stretched coordinates
/// ([`StretchedPair`]) the radial integral in s = ρ²/2 on a panel over the overlap (touching), a
/// graded panel from the edge of the overlap and an outer panel to the cone edge or the
/// silhouette. `point_i`, `normal` as in [`fluid_lens_ellipsoid`]; `ki`, `kj`, `kf` [W/(m K)],
/// `porosity` dimensionless. Two spheres: exactly [`voronoi_cone_local`].
#[allow(clippy::too_many_arguments)]
pub fn voronoi_cone_ellipsoid(
    ei: &Ellipsoid,
    ej: &Ellipsoid,
    point_i: DVec3,
    normal: DVec3,
    local: &LocalPair,
    ki: f64,
    kj: f64,
    kf: impl Into<GapGas>,
    porosity: f64,
) -> f64 {
    let GapGas { k: kf, jump } = kf.into();
    if ei.is_sphere() && ej.is_sphere() {
        return voronoi_cone_local(local, ki, kj, GapGas { k: kf, jump }, porosity);
    }
    voronoi_cone_ellipsoid_with(
        ei,
        ej,
        point_i,
        normal,
        local,
        ki,
        kj,
        GapGas { k: kf, jump },
        porosity,
        ELL_NPHI,
        ELL_NGL,
    )
}

/// [`voronoi_cone_ellipsoid`] with `n_phi` directions and `n_gl` points per panel, and no sphere
/// shortcut (convergence studies).
#[allow(clippy::too_many_arguments)]
pub fn voronoi_cone_ellipsoid_with(
    ei: &Ellipsoid,
    ej: &Ellipsoid,
    point_i: DVec3,
    normal: DVec3,
    local: &LocalPair,
    ki: f64,
    kj: f64,
    kf: impl Into<GapGas>,
    porosity: f64,
    n_phi: usize,
    n_gl: usize,
) -> f64 {
    let GapGas { k: kf, jump } = kf.into();
    let rule = gl_rule(n_gl);
    let eq = local.equivalent_spheres();
    let Some(cone) = cone_geometry(&eq, porosity) else { return 0.0 };
    let (s1, s2) = (cone.d1 / cone.f1, cone.d2 / cone.f2);
    let (r1, r2, h0) = (eq.r1, eq.r2, local.gap);
    let (iki, ikj, ikf) = (1.0 / ki, 1.0 / kj, 1.0 / kf);
    // Half-stretched coordinates: the gap's anisotropy (near peak) and the cone's circular edge
    // are then equally anisotropic, by the square root of the curvature ratio each.
    let sp = StretchedPair::new(ei, ej, point_i, normal, CONE_STRETCH);
    let mut total = 0.0;
    for m in 0..n_phi {
        let phi = 2.0 * PI * (m as f64 + 0.5) / n_phi as f64;
        let (li, lj, un, kphi) = sp.lines(phi);
        let rho_sil = li.silhouette().min(lj.silhouette());
        let rho_sf = cone.rsf / un;
        let rho_in = cone.rin / un;
        let (rho_out, at_sil) = if rho_sil < rho_sf { (rho_sil, true) } else { (rho_sf, false) };
        if rho_out <= rho_in {
            continue;
        }
        let den = |r: f64| {
            let (ti, tj) = (li.exit(r), lj.entry(r));
            let x = r * un;
            let sol_i = (r1 + ti - x * s1).max(0.0);
            let sol_j = (h0 + r2 - x * s2 - tj).max(0.0);
            let gas = (tj - ti).max(0.0) + jump;
            sol_i * iki + sol_j * ikj + gas * ikf
        };
        let (s_in, s_out) = (0.5 * rho_in * rho_in, 0.5 * rho_out * rho_out);
        let gas_s = |s: f64| {
            let r = (2.0 * s).sqrt();
            lj.entry(r) - li.exit(r)
        };
        let fs = |s: f64| 1.0 / den((2.0 * s).sqrt());
        // Edge of the overlap (touching): the kink of max(0, gas).
        let mut a = s_in;
        if gas_s(s_in) < 0.0 {
            let s0 = if gas_s(s_out) <= 0.0 { s_out } else { root_increasing(gas_s, s_in, s_out, -h0 / kphi, 1e-9) };
            total += gl_panel_with(rule, s_in, s0, fs);
            a = s0;
        }
        if s_out > a {
            let sm = a + 0.5 * (s_out - a);
            let w = (kf * den((2.0 * a).sqrt()) / kphi).min(sm - a).max(1e-6 * (sm - a));
            total += gl_graded_with(rule, a, sm, w, fs);
            let rho_m = (2.0 * sm).sqrt();
            total += if at_sil {
                gl_silhouette(rule, rho_m, rho_out, |r| 1.0 / den(r))
            } else {
                gl_panel_with(rule, rho_m, rho_out, |r| r / den(r))
            };
        }
    }
    total * sp.jacobian() * 2.0 * PI / n_phi as f64
}

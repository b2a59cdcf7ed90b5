//! The gas-gap models for ellipsoid pairs: the local geometry of a contact, reference integrals
//! over the true surfaces, and the fast forms (docs/physics.md).

use super::*;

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
pub(super) fn ray_ellipsoid(e: &Ellipsoid, o: DVec3, n: DVec3) -> Option<(f64, f64)> {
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
pub(super) fn distance_to_ellipsoid(e: &Ellipsoid, x: DVec3) -> f64 {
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
pub(super) fn contact_frame(c: &EllipsoidContact) -> (DVec3, DVec3, DVec3, DVec3) {
    let (t1, t2) = c.normal.any_orthonormal_pair();
    (c.point_i, c.normal, t1, t2)
}

/// Along the ray at (x, y) of the frame: (t_i, t_j) = the exit point of i and the entry point of j
/// along the normal, relative to the origin [m]; None if the ray misses either body.
pub(super) fn ray_heights(ei: &Ellipsoid, ej: &Ellipsoid, o: DVec3, n: DVec3) -> Option<(f64, f64)> {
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
pub(super) const CONE_STRETCH: f64 = 0.25;

/// One body seen from the contact frame: a ray o + ρu + t n meets the ellipsoid where the
/// quadratic a t² + 2b t + c = 0 in the body's scaled coordinates, with b linear and c quadratic in ρ.
#[derive(Clone, Copy, Debug)]
pub(super) struct BodyRays {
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
pub(super) struct Line {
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
pub(super) struct StretchedPair {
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
pub(super) fn root_increasing(f: impl Fn(f64) -> f64, lo: f64, hi: f64, guess: f64, tol: f64) -> f64 {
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
pub(super) fn gl_silhouette(rule: &[(f64, f64)], rho_a: f64, rho_b: f64, f: impl Fn(f64) -> f64) -> f64 {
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
pub(super) fn shell_distance(y: DVec3, s: DVec3, t0: &mut f64) -> f64 {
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

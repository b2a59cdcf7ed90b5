//! Radiation (PHYSICS.md §3): the local-environment model of Zhou, Yu & Zulli (AIChE J. 55 (2009)
//! 868), Q_i = σ ε_i A_i (T⁴_local,i − T_i⁴), T⁴_local,i the mean of T_j⁴ over the n_i neighbours
//! within the neighbourhood radius, written as symmetric pair exchanges that conserve energy:
//! Q_ij = w_ij (T_j⁴ − T_i⁴) into i, w_ij = σ ½ (ε_i A_i/n_i + ε_j A_j/n_j). Summing over the
//! neighbours, Σ_j Q_ij = Σ_j w_ij (T_j⁴ − T_i⁴), which equals the model exactly when all particles
//! have the same ε A / n (a uniform bed) and is antisymmetric (Q_ij = −Q_ji) always.
//! Also the surface area of an ellipsoid, which has no elementary closed form.

use crate::heat::gas_gap::gauss_legendre;
use std::f64::consts::PI;

/// Stefan–Boltzmann constant σ [W m⁻² K⁻⁴] (CODATA 2018, exact in the SI).
pub const STEFAN_BOLTZMANN: f64 = 5.670_374_419e-8;

/// Knud Thomsen's approximation of the surface area of an ellipsoid of semi-axes `a`, `b`, `c`
/// [m]: 4π ((aᵖbᵖ + aᵖcᵖ + bᵖcᵖ)/3)^{1/p}, p = 1.6075, within 1.061 % [m²]; exact for a sphere.
pub fn ellipsoid_area_thomsen(a: f64, b: f64, c: f64) -> f64 {
    if a == b && b == c {
        return 4.0 * PI * a * a;
    }
    const P: f64 = 1.6075;
    let (ap, bp, cp) = (a.powf(P), b.powf(P), c.powf(P));
    4.0 * PI * ((ap * bp + ap * cp + bp * cp) / 3.0).powf(1.0 / P)
}

/// Accurate surface area of an ellipsoid [m²] by quadrature: with u = cos θ and the azimuth φ,
/// dA = √(b²c²(1−u²)cos²φ + a²c²(1−u²)sin²φ + a²b²u²) du dφ — analytic in both variables, so
/// Gauss–Legendre in u and the trapezoid rule in φ converge exponentially (`n` points each;
/// n = 128 gives < 1e-12 for axis ratios 0.2–5, n = 64 ~1e-8 at 0.2). Exact to round-off for a sphere.
pub fn ellipsoid_area_numerical(a: f64, b: f64, c: f64, n: usize) -> f64 {
    let gl = gauss_legendre(n);
    let (a2, b2, c2) = (a * a, b * b, c * c);
    let mut sum = 0.0;
    for k in 0..n {
        let ph = 2.0 * PI * (k as f64 + 0.5) / n as f64;
        let (s, co) = ph.sin_cos();
        let mut inner = 0.0;
        for &(u, w) in &gl {
            let t = 1.0 - u * u;
            inner += w * (b2 * c2 * t * co * co + a2 * c2 * t * s * s + a2 * b2 * u * u).sqrt();
        }
        sum += inner;
    }
    sum * 2.0 * PI / n as f64
}

/// Symmetric pair weight w_ij = σ ½ (ε_i A_i/n_i + ε_j A_j/n_j) [W/K⁴]: emissivities `eps_i`,
/// `eps_j` (dimensionless), surface areas `area_i`, `area_j` [m²], neighbour counts `n_i`, `n_j`
/// (≥ 1) within the neighbourhood radius. w_ij = w_ji.
pub fn pair_weight(eps_i: f64, area_i: f64, n_i: usize, eps_j: f64, area_j: f64, n_j: usize) -> f64 {
    0.5 * STEFAN_BOLTZMANN * (eps_i * area_i / n_i.max(1) as f64 + eps_j * area_j / n_j.max(1) as f64)
}

/// Heat into i [W] from the exchange with j: w (T_j⁴ − T_i⁴), `w` [W/K⁴], temperatures [K].
/// Antisymmetric: exchange(w, a, b) = −exchange(w, b, a).
#[inline]
pub fn exchange(w: f64, t_i: f64, t_j: f64) -> f64 {
    let (ti2, tj2) = (t_i * t_i, t_j * t_j);
    // T_j⁴ − T_i⁴ = (T_j² − T_i²)(T_j² + T_i²), without cancellation of the fourth powers.
    w * (tj2 - ti2) * (tj2 + ti2)
}

/// Linearisation for Newton: ∂Q/∂T = 4 w T³ [W/K] at temperature `t` [K]
/// (∂exchange/∂T_j = 4wT_j³, ∂exchange/∂T_i = −4wT_i³).
#[inline]
pub fn exchange_derivative(w: f64, t: f64) -> f64 {
    4.0 * w * t * t * t
}

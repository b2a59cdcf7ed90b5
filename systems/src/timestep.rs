//! The simulation clock and the mechanical time-step bounds.

use bevy_ecs::prelude::*;

/// Time step, step count and simulated time (resource).
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct SimClock {
    /// Mechanical time step [s].
    pub dt: f64,
    /// Steps taken so far.
    pub step: u64,
    /// Simulated time [s].
    pub time: f64,
}

impl SimClock {
    pub fn new(dt: f64) -> Self {
        SimClock { dt, step: 0, time: 0.0 }
    }
}

/// Advance the clock by one step (last system of the integrate stage).
pub fn advance_clock(mut clock: ResMut<SimClock>) {
    clock.step += 1;
    clock.time += clock.dt;
}

/// Rayleigh time T_R = π R √(ρ/G) / (0.1631 ν + 0.8766) [s] (PHYSICS.md §1).
pub fn rayleigh_time(radius: f64, density: f64, youngs_modulus: f64, poisson_ratio: f64) -> f64 {
    let g = youngs_modulus / (2.0 * (1.0 + poisson_ratio));
    std::f64::consts::PI * radius * (density / g).sqrt() / (0.1631 * poisson_ratio + 0.8766)
}

/// Largest Hertz overlap [m] of a collision at normal speed `v` [m/s]:
/// δ_max = (15 m* v² / (16 E* √R*))^{2/5}.
pub fn hertz_max_overlap(m_eff: f64, r_eff: f64, e_star: f64, v: f64) -> f64 {
    (15.0 * m_eff * v * v / (16.0 * e_star * r_eff.sqrt())).powf(0.4)
}

/// Hertz contact duration [s] at impact speed `v`: t_c = 2.9432 δ_max / v
/// (2 ∫₀¹ (1 − x^{5/2})^{-1/2} dx = 2.94320...).
pub fn hertz_contact_time(m_eff: f64, r_eff: f64, e_star: f64, v: f64) -> f64 {
    2.943_204_9 * hertz_max_overlap(m_eff, r_eff, e_star, v) / v
}

/// Stability limit of the explicit (leapfrog) step for one contact.
///
/// The contact is linearised at its stiffest expected state, the overlap δ_max of an impact at
/// `v_ref` [m/s]: normal stiffness k_n = 2 E* √(R* δ_max), tangential k_t = k_n · 2(1−ν)/(2−ν). The
/// normal mode has ω_n = √(k_n/m*); the tangential mode couples sliding with rolling, so its mass is
/// m*/`rot_factor` (rot_factor = 1 + m R²/I = 3.5 for solid spheres). A damped oscillator with damping
/// ratio ζ, integrated by leapfrog, is stable for ω Δt < 2(√(1+ζ²) − ζ); the normal damping ratio is
/// c_n, the tangential c_t √rot_factor. Returns the smaller of the two limits [s].
#[allow(clippy::too_many_arguments)]
pub fn stable_step(
    m_eff: f64,
    r_eff: f64,
    e_star: f64,
    poisson_ratio: f64,
    c_n: f64,
    c_t: f64,
    rot_factor: f64,
    v_ref: f64,
) -> f64 {
    let delta = hertz_max_overlap(m_eff, r_eff, e_star, v_ref);
    let k_n = 2.0 * e_star * (r_eff * delta).sqrt();
    let k_t = k_n * 2.0 * (1.0 - poisson_ratio) / (2.0 - poisson_ratio);
    let limit = |omega: f64, zeta: f64| 2.0 * ((1.0 + zeta * zeta).sqrt() - zeta) / omega;
    let normal = limit((k_n / m_eff).sqrt(), c_n);
    let tangential = limit((k_t * rot_factor / m_eff).sqrt(), c_t * rot_factor.sqrt());
    normal.min(tangential)
}

//! Hertz–Mindlin–Deresiewicz contact force with damping, Coulomb sliding, rolling friction and van
//! der Waals attraction (PHYSICS.md §1, the seed paper's Table 1).
//!
//! Conventions: `normal` is the unit vector from body i to body j; `v_rel` is the velocity of j's
//! surface relative to i's at the contact point; the force returned acts on i (j gets the opposite).

use glam::DVec3;

/// Contact parameters of one pair of materials (or a material and a wall).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairParams {
    /// Effective Young's modulus E* [Pa]: 1/E* = (1−ν_i²)/E_i + (1−ν_j²)/E_j.
    pub e_star: f64,
    /// Normal damping coefficient c_n (the damping ratio of the linearised contact).
    pub c_n: f64,
    /// Tangential damping coefficient c_t.
    pub c_t: f64,
    /// Sliding friction coefficient μ_s.
    pub friction: f64,
    /// Rolling friction coefficient μ_r (dimensionless: torque μ_r R* |f_n|).
    pub rolling_friction: f64,
    /// (2−ν)/(2(1−ν)): the tangential displacement at full sliding is δ_t,max = μ_s · this · δ_n.
    pub slip_factor: f64,
    /// √`slip_factor` (taken once here rather than in every contact).
    pub sqrt_slip_factor: f64,
    /// Van der Waals attraction, if enabled.
    pub vdw: Option<VdwParams>,
}

/// Van der Waals attraction between near surfaces, Hamaker form F = A R*/(6 h²).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VdwParams {
    /// Hamaker constant A [J].
    pub hamaker: f64,
    /// Separation at and below which the force is held constant (contact) [m].
    pub min_gap: f64,
    /// Separation beyond which the force is zero [m].
    pub cutoff: f64,
}

/// Kinematics of one contact for [`hertz_mindlin`].
#[derive(Clone, Copy, Debug)]
pub struct ContactKinematics {
    /// Unit normal from i to j.
    pub normal: DVec3,
    /// Overlap δ_n [m] (> 0).
    pub overlap: f64,
    /// Effective radius R* [m].
    pub r_eff: f64,
    /// Effective mass m* [kg].
    pub m_eff: f64,
    /// Velocity of j's surface relative to i's at the contact point [m/s].
    pub v_rel: DVec3,
    /// Relative angular velocity ω_i − ω_j [rad/s].
    pub omega_rel: DVec3,
    /// Effective moment of inertia for rolling, 1/I* = 1/I_i + 1/I_j [kg m²] (read only with
    /// rolling friction on).
    pub i_eff: f64,
    /// Time step [s].
    pub dt: f64,
}

/// Result of [`hertz_mindlin`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactForce {
    /// Total contact force on i [N] (normal + tangential), world frame.
    pub force: DVec3,
    /// Rolling-friction torque on i [N m] (j gets the opposite).
    pub rolling_torque: DVec3,
    /// Magnitude of the elastic normal force |f_cn| [N].
    pub normal_elastic: f64,
    /// Whether the contact slides (Coulomb limit reached).
    pub sliding: bool,
}

/// Hertz normal stiffness prefactor K = (4/3) E* √R*, so that f_cn = K δ^{3/2}.
#[inline]
pub fn hertz_k(e_star: f64, r_eff: f64) -> f64 {
    4.0 / 3.0 * e_star * r_eff.sqrt()
}

/// Contact force for an overlapping pair. `history` is the pair's tangential displacement δ_t [m],
/// kept across steps; it is rotated into the current tangent plane and updated here.
pub fn hertz_mindlin(p: &PairParams, k: &ContactKinematics, history: &mut DVec3) -> ContactForce {
    let n = k.normal;
    let delta = k.overlap;
    let sqrt_rd = (k.r_eff * delta).sqrt();
    // Normal: Hertz elastic + damping, clamped so the pair never pulls (f_n ≥ 0).
    // Damping η_n = c_n (8 m* E* √(R*δ))^{1/2} = 2 c_n √(m* k_n), k_n = 2 E* √(R*δ).
    let f_el = 4.0 / 3.0 * p.e_star * sqrt_rd * delta;
    let vn = k.v_rel.dot(n); // < 0 when approaching
    let sqrt_m_kn = (2.0 * k.m_eff * p.e_star * sqrt_rd).sqrt();
    let f_n = (f_el - 2.0 * p.c_n * sqrt_m_kn * vn).max(0.0);
    let mut force = -f_n * n;

    // Tangential: rotate the stored displacement into the current tangent plane, keeping its length.
    // The normal turns little per step, so the length correction 1/√(1 − c²), c = ξ̂·n, is taken from
    // its series when c² is small (error below 1e-12 relative).
    let mut xi = *history;
    let old2 = xi.length_squared();
    if old2 > 0.0 {
        let dn = xi.dot(n);
        xi -= dn * n;
        let c2 = dn * dn / old2;
        xi *= if c2 < 1e-6 { 1.0 + 0.5 * c2 + 0.375 * c2 * c2 } else { (1.0 / (1.0 - c2).max(1e-300)).sqrt() };
    }
    let v_t = k.v_rel - vn * n;
    xi += v_t * k.dt;
    let xi2 = xi.length_squared();
    let xi_max = p.friction * p.slip_factor * delta;
    let coulomb = p.friction * f_el;
    let mut sliding = false;
    if xi2 > 0.0 && xi_max > 0.0 {
        let len = xi2.sqrt();
        let inv_len = 1.0 / len;
        let ratio = len / xi_max; // |ξ| / ξ_max
        if ratio >= 1.0 {
            // Coulomb sliding: the displacement is held at the slip limit.
            sliding = true;
            let dir = xi * inv_len;
            xi = dir * xi_max;
            force += coulomb * dir;
        } else {
            let s = 1.0 - ratio;
            let sqrt_s = s.sqrt();
            let elastic = coulomb * (1.0 - s * sqrt_s);
            // Tangential stiffness dF/dξ = 1.5 μ f_cn √s / ξ_max = k_n √s / slip_factor; damping
            // η_t = 2 c_t √(m* k_t) = 2 c_t √(m* k_n) s^{1/4} / √slip_factor.
            let eta_t = 2.0 * p.c_t * sqrt_m_kn * sqrt_s.sqrt() / p.sqrt_slip_factor;
            let mut ft = (elastic * inv_len) * xi + eta_t * v_t;
            let mag2 = ft.length_squared();
            if mag2 > coulomb * coulomb {
                ft *= coulomb / mag2.sqrt();
                sliding = true;
            }
            force += ft;
        }
    } else if xi_max <= 0.0 {
        xi = DVec3::ZERO;
    }
    *history = xi;

    // Rolling friction: constant torque against the relative rolling, limited so that it can at most
    // stop the relative rotation within one step (otherwise it chatters at rest).
    let rolling_torque = rolling_torque(p, n, k.r_eff, f_n, k.omega_rel, k.i_eff, k.dt);

    ContactForce { force, rolling_torque, normal_elastic: f_el, sliding }
}

/// Rolling-friction torque on i [N m] for normal `n`, effective radius `r_eff`, clamped normal force
/// `f_n`, relative angular velocity ω_i − ω_j `omega_rel` and effective moment of inertia `i_eff`
/// (zero without rolling friction): μ_r R* f_n against the relative rolling, limited so that it can
/// at most stop the relative rotation within one step.
#[inline]
pub fn rolling_torque(p: &PairParams, n: DVec3, r_eff: f64, f_n: f64, omega_rel: DVec3, i_eff: f64, dt: f64) -> DVec3 {
    if p.rolling_friction > 0.0 {
        let w = omega_rel - omega_rel.dot(n) * n;
        let wl = w.length();
        if wl > 0.0 {
            let m = (p.rolling_friction * r_eff * f_n).min(wl * i_eff / dt);
            return -m * (w / wl);
        }
    }
    DVec3::ZERO
}

/// Magnitude of the van der Waals attraction [N] at surface gap `gap` (negative when overlapping)
/// with effective radius `r_eff`; zero beyond the cut-off.
#[inline]
pub fn van_der_waals(v: &VdwParams, gap: f64, r_eff: f64) -> f64 {
    if gap >= v.cutoff {
        return 0.0;
    }
    let h = gap.max(v.min_gap);
    v.hamaker * r_eff / (6.0 * h * h)
}

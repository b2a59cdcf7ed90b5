//! Rigid-body rotation with a body-frame inertia tensor.
//!
//! The free rotation over one step is the implicit midpoint rule applied to Euler's equations in the
//! body frame, dL_b/dt = L_b × I⁻¹L_b, paired with the orientation update R ← R·cay(Ω dt) (the Cayley
//! transform, i.e. the unit quaternion (1, Ω dt/2)/|·|). The midpoint rule conserves every quadratic
//! invariant, so |L_b| and the kinetic energy ½ L_b·I⁻¹L_b are exact to the solver tolerance, and
//! since cay(W)ᵀ = cay(−W) the world angular momentum R L_b is carried over exactly too. Torques are
//! applied as kicks to the world angular momentum before the free rotation (leapfrog, second order).

use glam::{DQuat, DVec3};

/// Quaternion of the Cayley rotation with rotation vector-like argument `w` (Gibbs vector w/2).
#[inline]
pub fn cayley_quat(w: DVec3) -> DQuat {
    let h = 0.5 * w;
    DQuat::from_xyzw(h.x, h.y, h.z, 1.0).normalize()
}

/// cay(w)⁻¹ v: the inverse of the rotation of quaternion (w/2, 1)/|·| applied to `v`, in closed form
/// (v − 2(h × v − h × (h × v))/(1 + |h|²), h = w/2: no normalisation, no square root). Equal to
/// `cayley_quat(w).inverse() * v` to round-off.
#[inline]
pub fn cayley_rotate_inverse(w: DVec3, v: DVec3) -> DVec3 {
    let h = 0.5 * w;
    let hv = h.cross(v);
    v + cayley_factor(h.length_squared()) * (h.cross(hv) - hv)
}

/// 2/(1 + s) for s = |h|² ≥ 0. Below s = 1e-6 by the series 2(1 − s + s²), no division: its
/// truncation error 2s³ ≤ 2e-18 is below round-off (and the factor multiplies terms of order |h|).
#[inline]
fn cayley_factor(s: f64) -> f64 {
    if s < 1e-6 {
        2.0 * (1.0 - s + s * s)
    } else {
        2.0 / (1.0 + s)
    }
}

/// Result of one free-rotation step.
#[derive(Clone, Copy, Debug)]
pub struct RotationStep {
    /// New orientation (body to world).
    pub orientation: DQuat,
    /// New angular velocity, world frame [rad/s].
    pub angular_velocity: DVec3,
    /// Fixed-point iterations used (1 for isotropic inertia).
    pub iterations: u32,
}

/// Free rotation over `dt` of a body with orientation `q`, world angular momentum `l_world`
/// [kg m²/s] and inverse principal inertia `inv_inertia` [1/(kg m²)].
pub fn rotate_free(q: DQuat, l_world: DVec3, inv_inertia: DVec3, dt: f64) -> RotationStep {
    rotate_free_body(q, q.inverse() * l_world, inv_inertia, dt)
}

/// [`rotate_free`] with the angular momentum given in the body frame, `lb` = q⁻¹ L (the caller
/// that has the body-frame momentum at hand saves a rotation).
#[inline]
pub fn rotate_free_body(q: DQuat, lb: DVec3, inv_inertia: DVec3, dt: f64) -> RotationStep {
    let isotropic = inv_inertia.x == inv_inertia.y && inv_inertia.y == inv_inertia.z;
    let mut w = dt * inv_inertia * lb;
    let mut iterations = 1;
    let lb_new = if isotropic {
        lb
    } else {
        // Start from the second-order predictor w ≈ Δt I⁻¹ (L_b − ½ w₀ × L_b) (cay(w)⁻¹ L_b =
        // L_b − w × L_b + O(w²)): its error is O(|w|³), as after one fixed-point iteration from w₀,
        // for a cross product instead of an iteration.
        w = dt * inv_inertia * (lb - 0.5 * w.cross(lb));
        // Contraction constant of the fixed-point map w ↦ Δt I⁻¹ (L_b + cay(w)⁻¹ L_b)/2, squared:
        // the derivative of cay(w)⁻¹ v in w is −[v]× at w = 0 and stays below 2|v| in norm for
        // |w| < 0.1, so c = Δt max(I⁻¹) |L_b| bounds it.
        let c2 = (dt * inv_inertia.max_element()).powi(2) * lb.length_squared();
        let mut lb_new = lb;
        for it in 0..100 {
            lb_new = cayley_rotate_inverse(w, lb);
            let w_new = dt * inv_inertia * (0.5 * (lb + lb_new));
            let change2 = (w_new - w).length_squared();
            w = w_new;
            iterations = it + 1;
            let w2 = w.length_squared();
            // Converged (squared, no square roots in the loop): |Δw| ≤ 1e-15 |w|; or, for a
            // contraction with c ≤ 1/2 and |w| < 0.01, the error c/(1 − c) |Δw| of the new iterate
            // is ≤ 1e-15 |w| and |Δw| ≤ 3e-17 (the body momentum below is then within 6e-17 |L_b|
            // of cay(w)⁻¹ L_b: below round-off). The second typically holds after one iteration
            // from the predictor, whose error is O(|w|³).
            if change2 <= 1e-30 * w2 || (c2 <= 0.25 && w2 < 1e-4 && change2 <= 1e-33 && c2 * change2 <= 0.25e-30 * w2) {
                break;
            }
        }
        // The body momentum rotated by the last iterate but one: it differs from cay(w)⁻¹ L_b by
        // at most 2 |Δw| |L_b| and ≤ 2e-15 |w| |L_b| (by the tests above), below round-off of L_b, and
        // is a rotation of L_b too (|L_b| is kept).
        lb_new
    };
    // q · (w/2, 1), normalised once (the Cayley quaternion need not be unit first): near unit length
    // by the series 1 − e/2 + 3e²/8 of (1 + e)^(-1/2) (truncation 5|e|³/16 below round-off for
    // |e| < 1e-6; no square root and division), else `normalize()`.
    let h = 0.5 * w;
    let p = q * DQuat::from_xyzw(h.x, h.y, h.z, 1.0);
    let e = p.length_squared() - 1.0;
    let orientation = if e.abs() < 1e-6 { p * (1.0 - 0.5 * e + 0.375 * (e * e)) } else { p.normalize() };
    let angular_velocity = orientation * (inv_inertia * lb_new);
    RotationStep { orientation, angular_velocity, iterations }
}

/// World angular momentum [kg m²/s] of a body with orientation `q`, principal inertia `inertia`
/// and world angular velocity `omega`.
#[inline]
pub fn angular_momentum(q: DQuat, inertia: DVec3, omega: DVec3) -> DVec3 {
    q * (inertia * (q.inverse() * omega))
}

/// Rotational kinetic energy [J].
#[inline]
pub fn rotational_energy(q: DQuat, inertia: DVec3, omega: DVec3) -> f64 {
    let wb = q.inverse() * omega;
    0.5 * (inertia * wb).dot(wb)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_form_cayley_rotation_matches_the_quaternion() {
        for k in 0..50 {
            let t = k as f64;
            let w = DVec3::new((1.3 * t).sin(), (0.7 * t + 1.0).cos(), (2.1 * t).sin()) * 10f64.powi(-(k % 7));
            let v = DVec3::new(0.3 + t.cos(), -1.2, 0.5 * t.sin());
            let a = cayley_rotate_inverse(w, v);
            let b = cayley_quat(w).inverse() * v;
            assert!((a - b).length() <= 4.0 * f64::EPSILON * v.length(), "{a:?} against {b:?}");
        }
    }
}

//! Normal damping coefficient from a coefficient of restitution, for the Hertz contact with the
//! damping of PHYSICS.md §1 (Tsuji-type, f_dn = −c_n (8 m* E* √(R* δ))^{1/2} v_n).
//!
//! With K = (4/3) E* √R* the normal force is F = K δ^{3/2} + c_n √(6 m* K) δ^{1/4} δ̇, clamped at
//! F ≥ 0 (the damping never pulls particles together). Scaling δ and t by the impact velocity turns
//! the collision into X'' = −max(0, X^{3/2} + √6 c_n X^{1/4} X'), X(0) = 0, X'(0) = 1: the restitution
//! is a function of c_n alone, independent of speed, size and stiffness. We integrate that equation
//! and invert it by bisection, so a requested restitution is met by the model itself rather than by
//! the linear-spring formula (which for Hertz contacts is off by several per cent at low e).

/// Restitution coefficient produced by damping coefficient `c_n` (the damping ratio of the
/// linearised contact) in a Hertz collision.
pub fn restitution_of(c_n: f64) -> f64 {
    let s6c = 6f64.sqrt() * c_n;
    let accel = |x: f64, v: f64| -> f64 {
        if x <= 0.0 {
            return 0.0;
        }
        let f = x * x.sqrt() + s6c * x.sqrt().sqrt() * v;
        -f.max(0.0)
    };
    // RK4 on (X, V); the collision lasts about 3.2 time units.
    let h = 2.5e-4;
    let (mut x, mut v) = (0.0f64, 1.0f64);
    for _ in 0..400_000 {
        let (k1x, k1v) = (v, accel(x, v));
        let (k2x, k2v) = (v + 0.5 * h * k1v, accel(x + 0.5 * h * k1x, v + 0.5 * h * k1v));
        let (k3x, k3v) = (v + 0.5 * h * k2v, accel(x + 0.5 * h * k2x, v + 0.5 * h * k2v));
        let (k4x, k4v) = (v + h * k3v, accel(x + h * k3x, v + h * k3v));
        let xn = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        let vn = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        if xn <= 0.0 && vn < 0.0 {
            // The last part of the step is force free or nearly so: the exit speed is vn.
            return -vn;
        }
        x = xn;
        v = vn;
    }
    0.0 // stuck: fully damped
}

/// Damping coefficient c_n giving restitution `e` in (0, 1]; `e = 1` gives 0. The bisection
/// integrates about fifty collisions (tens of milliseconds), so the values already found are kept
/// for the process (a world per sweep case or per `check` asks again for the same e).
pub fn damping_for_restitution(e: f64) -> f64 {
    static FOUND: std::sync::Mutex<Vec<(u64, f64)>> = std::sync::Mutex::new(Vec::new());
    if let Some(&(_, c)) = FOUND.lock().unwrap_or_else(|p| p.into_inner()).iter().find(|(k, _)| *k == e.to_bits()) {
        return c;
    }
    let c = solve_damping(e);
    let mut found = FOUND.lock().unwrap_or_else(|p| p.into_inner());
    if found.len() >= 64 {
        found.remove(0);
    }
    found.push((e.to_bits(), c));
    c
}

fn solve_damping(e: f64) -> f64 {
    assert!(e > 0.0 && e <= 1.0, "restitution must be in (0, 1], got {e}");
    if e >= 1.0 {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    while restitution_of(hi) > e {
        hi *= 2.0;
        if hi > 1e4 {
            break;
        }
    }
    for _ in 0..48 {
        let mid = 0.5 * (lo + hi);
        if restitution_of(mid) > e {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

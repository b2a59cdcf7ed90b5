//! [`hertz_mindlin`] for [`BATCH`] pairs at once, in structure-of-arrays form, for the vector units.
//!
//! The contact force stage gathers the pairs of a stretch of the contact list into a [`PairBatch`]
//! (one array per quantity), calls [`PairBatch::run`], and scatters the forces in contact order. The
//! lane loop is straight-line code (both sides of every branch of the scalar kernel are evaluated
//! and the lane's side selected), which the compiler turns into packed arithmetic: 4 lanes of f64
//! per instruction with AVX2 (selected at run time where the processor has it), 2 with the baseline
//! SSE2 otherwise. Every lane performs the operations of the scalar kernel in the same order, with
//! correctly rounded square roots and divisions and no fused multiply-adds, so each result is
//! bit-identical to [`hertz_mindlin`] (`tests` below).
//!
//! Covered here: Hertz normal force with damping, the no-pull clamp, the rotated tangential history,
//! Mindlin–Deresiewicz stick and Coulomb sliding, and the lever-arm torques. Rolling friction, which
//! needs the lane's normal force only, is added by the caller with [`rolling_torque`].
//!
//! [`hertz_mindlin`]: super::hertz_mindlin::hertz_mindlin
//! [`rolling_torque`]: super::hertz_mindlin::rolling_torque

use glam::DVec3;

use super::hertz_mindlin::PairParams;

/// Pairs per batch.
pub const BATCH: usize = 32;

type Lanes = [f64; BATCH];

/// Inputs and outputs of [`BATCH`] pair contacts, one array per quantity. Lanes past the ones the
/// caller filled hold whatever they held (any value is harmless; their results are not read).
#[derive(Clone, Debug)]
#[repr(C, align(64))]
pub struct PairBatch {
    /// Unit normal from i to j.
    pub n: [Lanes; 3],
    /// Surface separation [m] (negative: overlap); lanes with `gap ≥ 0` give zero force and history.
    pub gap: Lanes,
    /// Effective radius R* [m].
    pub r_eff: Lanes,
    /// 1/m_i + 1/m_j [1/kg] (> 0).
    pub inv_m: Lanes,
    /// Linear and angular velocity of i and of j.
    pub v_i: [Lanes; 3],
    pub w_i: [Lanes; 3],
    pub v_j: [Lanes; 3],
    pub w_j: [Lanes; 3],
    /// Contact point relative to the centre of i and of j [m].
    pub lever_i: [Lanes; 3],
    pub lever_j: [Lanes; 3],
    /// Tangential history δ_t [m] at the start of the step (zero if stale).
    pub history: [Lanes; 3],
    /// Contact parameters of the lane's pair of materials ([`PairParams`]).
    pub e_star: Lanes,
    pub c_n: Lanes,
    pub c_t: Lanes,
    pub friction: Lanes,
    pub slip_factor: Lanes,
    pub sqrt_slip_factor: Lanes,
    /// Out: the updated tangential history δ_t [m].
    pub history_out: [Lanes; 3],
    /// Out: force on i [N] (j gets the opposite).
    pub force: [Lanes; 3],
    /// Out: clamped normal force magnitude f_n ≥ 0 [N] (what rolling friction scales with).
    pub f_n: Lanes,
    /// Out: lever_i × force and lever_j × force [N m].
    pub torque_i: [Lanes; 3],
    pub torque_j: [Lanes; 3],
}

impl Default for PairBatch {
    fn default() -> Self {
        let z = [0.0; BATCH];
        let z3 = [z; 3];
        PairBatch {
            n: z3,
            gap: z,
            r_eff: z,
            inv_m: [1.0; BATCH],
            v_i: z3,
            w_i: z3,
            v_j: z3,
            w_j: z3,
            lever_i: z3,
            lever_j: z3,
            history: z3,
            history_out: z3,
            e_star: z,
            c_n: z,
            c_t: z,
            friction: z,
            slip_factor: z,
            sqrt_slip_factor: z,
            force: z3,
            f_n: z,
            torque_i: z3,
            torque_j: z3,
        }
    }
}

#[inline(always)]
fn get(a: &[Lanes; 3], k: usize) -> DVec3 {
    DVec3::new(a[0][k], a[1][k], a[2][k])
}

#[inline(always)]
fn put(a: &mut [Lanes; 3], k: usize, v: DVec3) {
    a[0][k] = v.x;
    a[1][k] = v.y;
    a[2][k] = v.z;
}

#[inline(always)]
fn select(c: bool, a: DVec3, b: DVec3) -> DVec3 {
    DVec3::new(if c { a.x } else { b.x }, if c { a.y } else { b.y }, if c { a.z } else { b.z })
}

impl PairBatch {
    /// Set lane `k`'s contact parameters.
    #[inline]
    pub fn set_params(&mut self, k: usize, p: &PairParams) {
        self.e_star[k] = p.e_star;
        self.c_n[k] = p.c_n;
        self.c_t[k] = p.c_t;
        self.friction[k] = p.friction;
        self.slip_factor[k] = p.slip_factor;
        self.sqrt_slip_factor[k] = p.sqrt_slip_factor;
    }

    /// Compute every lane (time step `dt`).
    pub fn run(&mut self, dt: f64) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2 (checked just above).
            unsafe { self.run_avx2(dt) };
            return;
        }
        self.run_portable(dt);
    }

    /// The loop compiled for AVX2 (4 f64 per instruction).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_avx2(&mut self, dt: f64) {
        if self.lanes::<false>(dt) {
            self.lanes::<true>(dt);
        }
    }

    /// The loop for the baseline instruction set.
    fn run_portable(&mut self, dt: f64) {
        if self.lanes::<false>(dt) {
            self.lanes::<true>(dt);
        }
    }

    /// The lane loop: [`hertz_mindlin`](super::hertz_mindlin::hertz_mindlin) (without rolling
    /// friction) and the relative velocity at the contact point, branch-free. Two rare branches
    /// cost a square root and a division each in every lane: the exact length correction of a
    /// history that is far out of the tangent plane, and the Coulomb cap of a sticking force.
    /// Without `FULL` they are left out, and the loop returns whether some lane needed one of them
    /// (its results are then incomplete: run again with `FULL`, which gives every lane in full).
    #[inline(always)]
    fn lanes<const FULL: bool>(&mut self, dt: f64) -> bool {
        // 1.0 where a lane needs a left-out branch (a mask the loop stores like its other results).
        let mut need = [0.0f64; BATCH];
        for k in 0..BATCH {
            let n = get(&self.n, k);
            let gap = self.gap[k];
            let touch = gap < 0.0;
            let delta = -gap;
            let r_eff = self.r_eff[k];
            let (e_star, c_n, c_t) = (self.e_star[k], self.c_n[k], self.c_t[k]);
            let (friction, slip_factor, sqrt_slip_factor) =
                (self.friction[k], self.slip_factor[k], self.sqrt_slip_factor[k]);
            let lever_i = get(&self.lever_i, k);
            let lever_j = get(&self.lever_j, k);
            let vi = get(&self.v_i, k) + get(&self.w_i, k).cross(lever_i);
            let vj = get(&self.v_j, k) + get(&self.w_j, k).cross(lever_j);
            let v_rel = vj - vi;
            let m_eff = 1.0 / self.inv_m[k];

            let sqrt_rd = (r_eff * delta).sqrt();
            let f_el = 4.0 / 3.0 * e_star * sqrt_rd * delta;
            let vn = v_rel.dot(n);
            let sqrt_m_kn = (2.0 * m_eff * e_star * sqrt_rd).sqrt();
            let f_n = (f_el - 2.0 * c_n * sqrt_m_kn * vn).max(0.0);
            let force_n = -f_n * n;

            // History rotated into the tangent plane, length kept.
            let hist = get(&self.history, k);
            let old2 = hist.length_squared();
            let dn = hist.dot(n);
            let rotated = hist - dn * n;
            let c2 = dn * dn / old2;
            let series = 1.0 + 0.5 * c2 + 0.375 * c2 * c2;
            let exact = if FULL { (1.0 / (1.0 - c2).max(1e-300)).sqrt() } else { series };
            let mut xi = select(old2 > 0.0, rotated * if c2 < 1e-6 { series } else { exact }, hist);
            let need_exact = old2 > 0.0 && !(c2 < 1e-6);

            let v_t = v_rel - vn * n;
            xi += v_t * dt;
            let xi2 = xi.length_squared();
            let xi_max = friction * slip_factor * delta;
            let coulomb = friction * f_el;
            let len = xi2.sqrt();
            let inv_len = 1.0 / len;
            let ratio = len / xi_max;
            // Sliding.
            let dir = xi * inv_len;
            let xi_slide = dir * xi_max;
            let f_slide = coulomb * dir;
            // Sticking, capped at the Coulomb limit.
            let s = 1.0 - ratio;
            let sqrt_s = s.sqrt();
            let elastic = coulomb * (1.0 - s * sqrt_s);
            let eta_t = 2.0 * c_t * sqrt_m_kn * sqrt_s.sqrt() / sqrt_slip_factor;
            let ft = (elastic * inv_len) * xi + eta_t * v_t;
            let mag2 = ft.length_squared();
            let capped = mag2 > coulomb * coulomb;
            let ft = if FULL { select(capped, ft * (coulomb / mag2.sqrt()), ft) } else { ft };

            let tangential = xi2 > 0.0 && xi_max > 0.0;
            let sliding = ratio >= 1.0;
            need[k] = if touch && (need_exact || (tangential && !sliding && capped)) { 1.0 } else { 0.0 };
            let force = select(tangential, force_n + select(sliding, f_slide, ft), force_n);
            let xi = select(tangential, select(sliding, xi_slide, xi), select(xi_max <= 0.0, DVec3::ZERO, xi));

            let force = select(touch, force, DVec3::ZERO);
            put(&mut self.history_out, k, select(touch, xi, DVec3::ZERO));
            put(&mut self.force, k, force);
            self.f_n[k] = if touch { f_n } else { 0.0 };
            put(&mut self.torque_i, k, lever_i.cross(force));
            put(&mut self.torque_j, k, lever_j.cross(force));
        }
        !FULL && need.iter().any(|&x| x != 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::hertz_mindlin::{hertz_mindlin, ContactKinematics};

    /// Every lane equals the scalar kernel bit for bit: overlapping and separated pairs, fresh and
    /// old history (tilted out of the tangent plane by small and large angles), sticking, capped and
    /// sliding contacts, zero friction.
    #[test]
    fn lanes_match_the_scalar_kernel_bit_for_bit() {
        let seed = std::cell::Cell::new(0x9e37_79b9_7f4a_7c15u64);
        let rnd = || {
            let mut x = seed.get();
            x ^= x >> 12;
            x ^= x << 25;
            x ^= x >> 27;
            seed.set(x);
            (x.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut checked = 0;
        let mut kinds = [0usize; 4];
        for round in 0..200 {
            let mut b = PairBatch::default();
            let mut expect = Vec::new();
            for k in 0..BATCH {
                let v3 = |s: f64| DVec3::new(rnd(), rnd(), rnd()) * s;
                let n = v3(1.0).normalize();
                let gap = if k % 7 == 3 { 1e-7 * (1.0 + rnd()) } else { -1e-6 * (1.5 + rnd()) };
                let r_eff = 5e-4 * (1.0 + 0.5 * rnd());
                let inv_m = 1e5 * (1.5 + rnd());
                let friction = if round % 9 == 4 { 0.0 } else { 0.5 };
                let nu = 0.3 + 0.1 * rnd();
                let slip_factor = (2.0 - nu) / (2.0 * (1.0 - nu));
                let p = PairParams {
                    e_star: 2.7e7 * (1.0 + 0.5 * rnd()),
                    c_n: 0.35,
                    c_t: 0.3,
                    friction,
                    rolling_friction: 0.0,
                    slip_factor,
                    sqrt_slip_factor: slip_factor.sqrt(),
                    vdw: None,
                };
                let (li, lj) = (-(5e-4) * n + v3(1e-6), 5e-4 * n + v3(1e-6));
                let speed = [1e-6, 1e-4, 1e-2, 1.0][k % 4];
                let (vi, wi, vj, wj) = (v3(speed), v3(speed * 1e3), v3(speed), v3(speed * 1e3));
                let tilt = [0.0, 1e-5, 0.3, 1.0][(k / 4) % 4];
                let hist = match k % 5 {
                    0 => DVec3::ZERO,
                    _ => (n.any_orthonormal_vector() + tilt * n) * 1e-8 * (1.0 + rnd()) * [1.0, 1e2, 1e4, 1.0][k % 4],
                };
                b.n[0][k] = n.x;
                b.n[1][k] = n.y;
                b.n[2][k] = n.z;
                b.gap[k] = gap;
                b.r_eff[k] = r_eff;
                b.inv_m[k] = inv_m;
                put(&mut b.v_i, k, vi);
                put(&mut b.w_i, k, wi);
                put(&mut b.v_j, k, vj);
                put(&mut b.w_j, k, wj);
                put(&mut b.lever_i, k, li);
                put(&mut b.lever_j, k, lj);
                put(&mut b.history, k, hist);
                b.set_params(k, &p);
                let v_rel = (vj + wj.cross(lj)) - (vi + wi.cross(li));
                let mut h = hist;
                let f = if gap < 0.0 {
                    let kin = ContactKinematics {
                        normal: n,
                        overlap: -gap,
                        r_eff,
                        m_eff: 1.0 / inv_m,
                        v_rel,
                        omega_rel: wi - wj,
                        i_eff: 0.0,
                        dt: 1e-5,
                    };
                    let f = hertz_mindlin(&p, &kin, &mut h);
                    kinds[if f.sliding {
                        1
                    } else if h == DVec3::ZERO {
                        2
                    } else {
                        0
                    }] += 1;
                    f.force
                } else {
                    kinds[3] += 1;
                    h = DVec3::ZERO;
                    DVec3::ZERO
                };
                expect.push((f, h, li.cross(f), lj.cross(f)));
            }
            // The dispatched loop (AVX2 where the processor has it) and the portable one.
            let mut portable = b.clone();
            portable.run_portable(1e-5);
            b.run(1e-5);
            for out in [&b, &portable] {
                for (k, (f, h, ti, tj)) in expect.iter().enumerate() {
                    let bits = |v: DVec3| v.to_array().map(f64::to_bits);
                    assert_eq!(bits(get(&out.force, k)), bits(*f), "force, round {round} lane {k}");
                    assert_eq!(bits(get(&out.history_out, k)), bits(*h), "history, round {round} lane {k}");
                    assert_eq!(bits(get(&out.torque_i, k)), bits(*ti), "torque i, round {round} lane {k}");
                    assert_eq!(bits(get(&out.torque_j, k)), bits(*tj), "torque j, round {round} lane {k}");
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 2 * 200 * BATCH);
        assert!(kinds.iter().all(|&c| c > 100), "every kind of contact is covered: {kinds:?}");
    }
}

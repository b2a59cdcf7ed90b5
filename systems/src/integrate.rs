//! Integration of motion: leapfrog in translation (v ← v + F/m Δt, x ← x + v Δt: second order,
//! symplectic), and for rotation a torque kick on the world angular momentum followed by the exact-
//! invariant free rotation of [`crate::kernels::rotation`] with the body-frame inertia (Euler's
//! equations). Spheres take the isotropic shortcut of the same scheme.

use bevy_ecs::prelude::*;

use crate::components::*;
use glam::{DQuat, DVec3};

use crate::kernels::rotation::{cayley_rotate_inverse, rotate_free_body};
use crate::timestep::SimClock;
use crate::walls::Domain;

/// Advance one particle by `dt` under force and torque `acc`.
#[inline]
pub fn step_particle(pose: &mut Pose, vel: &mut Velocity, mass: &MassProps, acc: &Accumulators, dt: f64) {
    vel.linear += acc.force * (mass.inv_mass() * dt);
    pose.position += vel.linear * dt;
    // Spheres: one division (the inverses are not stored; 1/I is the same bits as a stored one).
    let i = mass.inertia;
    let ii = if i.x == i.y && i.y == i.z { DVec3::splat(1.0 / i.x) } else { mass.inv_inertia() };
    if ii.x == ii.y && ii.y == ii.z {
        vel.angular += acc.torque * (ii.x * dt);
        // Cayley rotation (1, ω dt/2) applied on the world side; one normalisation.
        let h = vel.angular * (0.5 * dt);
        pose.orientation = (DQuat::from_xyzw(h.x, h.y, h.z, 1.0) * pose.orientation).normalize();
    } else {
        // Body-frame momentum I q⁻¹ω + q⁻¹(τ Δt) (the kick is linear: the same as q⁻¹ of the kicked
        // world momentum, one rotation fewer).
        let qc = pose.orientation.conjugate();
        let lb = mass.inertia * (qc * vel.angular) + qc * (acc.torque * dt);
        let r = rotate_free_body(pose.orientation, lb, ii, dt);
        pose.orientation = r.orientation;
        vel.angular = r.angular_velocity;
    }
}

/// Particles per [`SphereLanes`] batch.
const LANES: usize = 32;

/// The isotropic branch of [`step_particle`] for [`LANES`] particles at once, one array per
/// quantity: a loop the compiler turns into packed arithmetic (AVX2 where the processor has it,
/// checked at run time; SSE2 otherwise), with glam's own operations in the same order, so the same
/// bits (no fused multiply-adds; square roots and divisions are correctly rounded).
#[repr(C, align(64))]
struct SphereLanes {
    mo: Motion,
    inertia: [f64; LANES],
}

/// The state and loads of [`LANES`] particles, one array per quantity (the part every batch of
/// the integration has).
#[repr(C, align(64))]
struct Motion {
    position: [[f64; LANES]; 3],
    orientation: [[f64; LANES]; 4],
    linear: [[f64; LANES]; 3],
    angular: [[f64; LANES]; 3],
    force: [[f64; LANES]; 3],
    torque: [[f64; LANES]; 3],
    mass: [f64; LANES],
}

impl Motion {
    fn new() -> Self {
        let z = [0.0; LANES];
        Motion {
            position: [z; 3],
            orientation: [z; 4],
            linear: [z; 3],
            angular: [z; 3],
            force: [z; 3],
            torque: [z; 3],
            mass: z,
        }
    }

    /// Lane `k` from a particle.
    #[inline]
    fn load(&mut self, k: usize, pose: &Pose, vel: &Velocity, mp: &MassProps, acc: &Accumulators) {
        for d in 0..3 {
            self.position[d][k] = pose.position[d];
            self.linear[d][k] = vel.linear[d];
            self.angular[d][k] = vel.angular[d];
            self.force[d][k] = acc.force[d];
            self.torque[d][k] = acc.torque[d];
        }
        let q = pose.orientation;
        [self.orientation[0][k], self.orientation[1][k], self.orientation[2][k], self.orientation[3][k]] =
            [q.x, q.y, q.z, q.w];
        self.mass[k] = mp.mass;
    }

    /// Lane `k` back into the particle, its position wrapped into the periodic box.
    #[inline]
    fn store(&self, k: usize, pose: &mut Pose, vel: &mut Velocity, domain: &Domain) {
        let v3 = |a: &[[f64; LANES]; 3]| DVec3::new(a[0][k], a[1][k], a[2][k]);
        vel.linear = v3(&self.linear);
        vel.angular = v3(&self.angular);
        pose.orientation = DQuat::from_xyzw(
            self.orientation[0][k],
            self.orientation[1][k],
            self.orientation[2][k],
            self.orientation[3][k],
        );
        pose.position = domain.wrap(v3(&self.position));
    }
}

impl SphereLanes {
    fn run(&mut self, dt: f64) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2 (checked just above).
            unsafe { self.run_avx2(dt) };
            return;
        }
        self.lanes(dt);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_avx2(&mut self, dt: f64) {
        self.lanes(dt);
    }

    #[inline(always)]
    fn lanes(&mut self, dt: f64) {
        let v3 = |a: &[[f64; LANES]; 3], k: usize| DVec3::new(a[0][k], a[1][k], a[2][k]);
        for k in 0..LANES {
            let force = v3(&self.mo.force, k);
            let torque = v3(&self.mo.torque, k);
            let linear = v3(&self.mo.linear, k) + force * ((1.0 / self.mo.mass[k]) * dt);
            let position = v3(&self.mo.position, k) + linear * dt;
            let angular = v3(&self.mo.angular, k) + torque * ((1.0 / self.inertia[k]) * dt);
            let h = angular * (0.5 * dt);
            let q = DQuat::from_xyzw(
                self.mo.orientation[0][k],
                self.mo.orientation[1][k],
                self.mo.orientation[2][k],
                self.mo.orientation[3][k],
            );
            let q = (DQuat::from_xyzw(h.x, h.y, h.z, 1.0) * q).normalize();
            for a in 0..3 {
                self.mo.linear[a][k] = linear[a];
                self.mo.position[a][k] = position[a];
                self.mo.angular[a][k] = angular[a];
            }
            self.mo.orientation[0][k] = q.x;
            self.mo.orientation[1][k] = q.y;
            self.mo.orientation[2][k] = q.z;
            self.mo.orientation[3][k] = q.w;
        }
    }
}

/// The anisotropic branch of [`step_particle`] (the free rotation of [`rotate_free_body`] with
/// unequal principal moments) for [`LANES`] particles at once, one array per quantity, as
/// [`SphereLanes`] does the isotropic one: the same operations in the same order, so the same bits.
/// The fixed-point iteration of the rotation runs until every lane has met its stopping test; a lane
/// that has stopped keeps its values, so each takes the iterations the scalar path takes.
#[repr(C, align(64))]
struct AnisoLanes {
    mo: Motion,
    inertia: [[f64; LANES]; 3],
    /// The rotation's state: the Cayley vector w, the body-frame momentum before and after, the
    /// contraction bound c², and whether the iteration still runs.
    w: [[f64; LANES]; 3],
    lb: [[f64; LANES]; 3],
    lb_new: [[f64; LANES]; 3],
    c2: [f64; LANES],
    active: [bool; LANES],
}

impl AnisoLanes {
    fn new() -> Box<Self> {
        let z = [0.0; LANES];
        Box::new(AnisoLanes {
            mo: Motion::new(),
            inertia: [z; 3],
            w: [z; 3],
            lb: [z; 3],
            lb_new: [z; 3],
            c2: z,
            active: [false; LANES],
        })
    }

    fn run(&mut self, dt: f64) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2 (checked just above).
            unsafe { self.run_avx2(dt) };
            return;
        }
        self.start(dt);
        while self.iterate(dt) {}
        self.finish(dt);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_avx2(&mut self, dt: f64) {
        self.start(dt);
        while self.iterate(dt) {}
        self.finish(dt);
    }

    /// The translation, the torque kick and the predictor of the rotation (`step_particle` and
    /// `rotate_free_body` up to the fixed-point loop).
    #[inline(always)]
    fn start(&mut self, dt: f64) {
        let v3 = |a: &[[f64; LANES]; 3], k: usize| DVec3::new(a[0][k], a[1][k], a[2][k]);
        for k in 0..LANES {
            let linear = v3(&self.mo.linear, k) + v3(&self.mo.force, k) * ((1.0 / self.mo.mass[k]) * dt);
            let position = v3(&self.mo.position, k) + linear * dt;
            let q = DQuat::from_xyzw(
                self.mo.orientation[0][k],
                self.mo.orientation[1][k],
                self.mo.orientation[2][k],
                self.mo.orientation[3][k],
            );
            let inertia = v3(&self.inertia, k);
            let ii = DVec3::ONE / inertia;
            let qc = q.conjugate();
            let lb = inertia * (qc * v3(&self.mo.angular, k)) + qc * (v3(&self.mo.torque, k) * dt);
            let w0 = dt * ii * lb;
            let w = dt * ii * (lb - 0.5 * w0.cross(lb));
            self.c2[k] = (dt * ii.max_element()).powi(2) * lb.length_squared();
            for a in 0..3 {
                self.mo.linear[a][k] = linear[a];
                self.mo.position[a][k] = position[a];
                self.w[a][k] = w[a];
                self.lb[a][k] = lb[a];
                self.lb_new[a][k] = lb[a];
            }
            self.active[k] = true;
        }
    }

    /// One fixed-point iteration in every lane still running; true while some lane runs.
    #[inline(always)]
    fn iterate(&mut self, dt: f64) -> bool {
        let v3 = |a: &[[f64; LANES]; 3], k: usize| DVec3::new(a[0][k], a[1][k], a[2][k]);
        let mut running = false;
        for k in 0..LANES {
            let ii = DVec3::ONE / v3(&self.inertia, k);
            let (w, lb) = (v3(&self.w, k), v3(&self.lb, k));
            let lb_new = cayley_rotate_inverse(w, lb);
            let w_new = dt * ii * (0.5 * (lb + lb_new));
            let change2 = (w_new - w).length_squared();
            let w2 = w_new.length_squared();
            let c2 = self.c2[k];
            let stop =
                change2 <= 1e-30 * w2 || (c2 <= 0.25 && w2 < 1e-4 && change2 <= 1e-33 && c2 * change2 <= 0.25e-30 * w2);
            let active = self.active[k];
            for a in 0..3 {
                if active {
                    self.w[a][k] = w_new[a];
                    self.lb_new[a][k] = lb_new[a];
                }
            }
            self.active[k] = active & !stop;
            running |= active & !stop;
        }
        running
    }

    /// The new orientation and angular velocity (the end of `rotate_free_body`).
    #[inline(always)]
    fn finish(&mut self, _dt: f64) {
        let v3 = |a: &[[f64; LANES]; 3], k: usize| DVec3::new(a[0][k], a[1][k], a[2][k]);
        for k in 0..LANES {
            let ii = DVec3::ONE / v3(&self.inertia, k);
            let q = DQuat::from_xyzw(
                self.mo.orientation[0][k],
                self.mo.orientation[1][k],
                self.mo.orientation[2][k],
                self.mo.orientation[3][k],
            );
            let h = 0.5 * v3(&self.w, k);
            let p = q * DQuat::from_xyzw(h.x, h.y, h.z, 1.0);
            let e = p.length_squared() - 1.0;
            let orientation = if e.abs() < 1e-6 { p * (1.0 - 0.5 * e + 0.375 * (e * e)) } else { p.normalize() };
            let angular = orientation * (ii * v3(&self.lb_new, k));
            self.mo.orientation[0][k] = orientation.x;
            self.mo.orientation[1][k] = orientation.y;
            self.mo.orientation[2][k] = orientation.z;
            self.mo.orientation[3][k] = orientation.w;
            for a in 0..3 {
                self.mo.angular[a][k] = angular[a];
            }
        }
    }
}

/// [`step_particle`] and the periodic wrap for a stretch of particles: in [`SphereLanes`] batches
/// where every particle of the batch is isotropic (I_x = I_y = I_z), in [`AnisoLanes`] batches where
/// none is (nor its inverse moments), one by one otherwise.
fn step_stretch(p: &mut [Pose], v: &mut [Velocity], m: &[MassProps], a: &[Accumulators], dt: f64, domain: &Domain) {
    let mut lanes: Option<Box<SphereLanes>> = None;
    let mut aniso: Option<Box<AnisoLanes>> = None;
    // (Inverse moments equal to round-off although the moments differ take the isotropic branch
    // of `step_particle`: such a body is left to it.)
    let iso_inverse = |mp: &MassProps| {
        let ii = mp.inv_inertia();
        ii.x == ii.y && ii.y == ii.z
    };
    let mut start = 0;
    while start < p.len() {
        let end = (start + LANES).min(p.len());
        let iso = |mp: &MassProps| mp.inertia.x == mp.inertia.y && mp.inertia.y == mp.inertia.z;
        if end - start == LANES && m[start..end].iter().all(iso) {
            let b = lanes.get_or_insert_with(|| Box::new(SphereLanes { mo: Motion::new(), inertia: [0.0; LANES] }));
            for k in 0..LANES {
                b.mo.load(k, &p[start + k], &v[start + k], &m[start + k], &a[start + k]);
                b.inertia[k] = m[start + k].inertia.x;
            }
            b.run(dt);
            for k in 0..LANES {
                b.mo.store(k, &mut p[start + k], &mut v[start + k], domain);
            }
        } else if end - start == LANES && m[start..end].iter().all(|mp| !iso(mp) && !iso_inverse(mp)) {
            let b = aniso.get_or_insert_with(AnisoLanes::new);
            for k in 0..LANES {
                b.mo.load(k, &p[start + k], &v[start + k], &m[start + k], &a[start + k]);
                for d in 0..3 {
                    b.inertia[d][k] = m[start + k].inertia[d];
                }
            }
            b.run(dt);
            for k in 0..LANES {
                b.mo.store(k, &mut p[start + k], &mut v[start + k], domain);
            }
        } else {
            for k in start..end {
                step_particle(&mut p[k], &mut v[k], &m[k], &a[k], dt);
                p[k].position = domain.wrap(p[k].position);
            }
        }
        start = end;
    }
}

/// Particles per parallel task of the integration.
const INTEGRATE_CHUNK: usize = 1024;

/// Move every particle that is not [`Fixed`] and wrap positions into the periodic box.
///
/// In parallel over the component columns (each table's slices, `Query::contiguous_iter_mut`),
/// in chunks: each particle's update is independent, so the result does not depend on the
/// thread count. (With the other workers kept awake across the sequential part of the step,
/// `crate::warm`, the split pays; before, a worker woken for this light loop cost more than it
/// saved.)
#[allow(clippy::type_complexity)]
pub fn integrate_motion(
    clock: Res<SimClock>,
    domain: Res<Domain>,
    mut q: Query<(&mut Pose, &mut Velocity, &MassProps, &Accumulators), Without<Fixed>>,
) {
    use rayon::prelude::*;
    let dt = clock.dt;
    let domain = &*domain;
    let one = |pose: &mut Pose, vel: &mut Velocity, mass: &MassProps, acc: &Accumulators| {
        step_particle(pose, vel, mass, acc, dt);
        pose.position = domain.wrap(pose.position);
    };
    match q.contiguous_iter_mut() {
        Ok(tables) => {
            for (mut poses, mut vels, masses, accs) in tables {
                let (poses, vels): (&mut [Pose], &mut [Velocity]) = (&mut poses, &mut vels);
                poses
                    .par_chunks_mut(INTEGRATE_CHUNK)
                    .zip(vels.par_chunks_mut(INTEGRATE_CHUNK))
                    .zip(masses.par_chunks(INTEGRATE_CHUNK))
                    .zip(accs.par_chunks(INTEGRATE_CHUNK))
                    .for_each(|(((p, v), m), a)| step_stretch(p, v, m, a, dt, domain));
            }
        }
        Err(_) => {
            for (mut pose, mut vel, mass, acc) in q.iter_mut() {
                one(&mut pose, &mut vel, mass, acc);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The batched stretches give the bits of `step_particle` and the wrap, particle by particle:
    /// spheres (isotropic), spheroids and triaxial bodies (anisotropic, with spins from slow to a
    /// tenth of a radian per step), and a stretch mixing both (one by one).
    #[test]
    fn batched_stretches_give_the_bits_of_step_particle() {
        let mut seed = 0x1234_5678_9abc_def1u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let domain = Domain::new(DVec3::new(0.01, 0.01, 0.02), [true, true], false, DVec3::new(0.0, 0.0, -9.81));
        let dt = 1e-5;
        for kind in 0..4 {
            let n = 3 * LANES + 5;
            let (mut poses, mut vels, mut masses, mut accs) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for k in 0..n {
                let mut r = [0.0; 24];
                r.iter_mut().for_each(|x| *x = next());
                let v = |i: usize| DVec3::new(r[i] - 0.5, r[i + 1] - 0.5, r[i + 2] - 0.5);
                let axis = v(0).normalize();
                let q = DQuat::from_axis_angle(axis, 6.0 * r[3]);
                let position = DVec3::new(0.01 * r[4], 0.01 * r[5], 0.02 * r[6]);
                let moments = match (kind, k % 2) {
                    (0, _) | (3, 0) => DVec3::splat(1e-10),
                    (1, _) | (3, 1) => DVec3::new(0.4e-10, 1e-10, 1e-10),
                    _ => DVec3::new(0.4e-10, 0.7e-10, 1e-10),
                };
                let spin = 10f64.powf(-1.0 + 5.0 * r[7]);
                poses.push(Pose { position, orientation: q });
                vels.push(Velocity { linear: v(8), angular: spin * v(11) });
                masses.push(MassProps { mass: 1e-6 * (1.0 + r[14]), inertia: moments });
                accs.push(Accumulators { force: 1e-6 * v(15), torque: 1e-10 * v(18) });
            }
            let (mut p1, mut v1) = (poses.clone(), vels.clone());
            for k in 0..n {
                step_particle(&mut p1[k], &mut v1[k], &masses[k], &accs[k], dt);
                p1[k].position = domain.wrap(p1[k].position);
            }
            let (mut p2, mut v2) = (poses.clone(), vels.clone());
            step_stretch(&mut p2, &mut v2, &masses, &accs, dt, &domain);
            let bits = |v: DVec3| v.to_array().map(f64::to_bits);
            for k in 0..n {
                assert_eq!(bits(p1[k].position), bits(p2[k].position), "kind {kind}, particle {k}: position");
                assert_eq!(
                    p1[k].orientation.to_array().map(f64::to_bits),
                    p2[k].orientation.to_array().map(f64::to_bits),
                    "kind {kind}, particle {k}: orientation"
                );
                assert_eq!(bits(v1[k].linear), bits(v2[k].linear), "kind {kind}, particle {k}: velocity");
                assert_eq!(bits(v1[k].angular), bits(v2[k].angular), "kind {kind}, particle {k}: spin");
            }
        }
    }
}

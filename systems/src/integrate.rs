//! Integration of motion: leapfrog in translation (v ← v + F/m Δt, x ← x + v Δt: second order,
//! symplectic), and for rotation a torque kick on the world angular momentum followed by the exact-
//! invariant free rotation of [`crate::kernels::rotation`] with the body-frame inertia (Euler's
//! equations). Spheres take the isotropic shortcut of the same scheme.

use bevy_ecs::prelude::*;

use crate::components::*;
use glam::{DQuat, DVec3};

use crate::kernels::rotation::rotate_free_body;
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
    position: [[f64; LANES]; 3],
    orientation: [[f64; LANES]; 4],
    linear: [[f64; LANES]; 3],
    angular: [[f64; LANES]; 3],
    force: [[f64; LANES]; 3],
    torque: [[f64; LANES]; 3],
    mass: [f64; LANES],
    inertia: [f64; LANES],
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
            let force = v3(&self.force, k);
            let torque = v3(&self.torque, k);
            let linear = v3(&self.linear, k) + force * ((1.0 / self.mass[k]) * dt);
            let position = v3(&self.position, k) + linear * dt;
            let angular = v3(&self.angular, k) + torque * ((1.0 / self.inertia[k]) * dt);
            let h = angular * (0.5 * dt);
            let q = DQuat::from_xyzw(
                self.orientation[0][k],
                self.orientation[1][k],
                self.orientation[2][k],
                self.orientation[3][k],
            );
            let q = (DQuat::from_xyzw(h.x, h.y, h.z, 1.0) * q).normalize();
            for a in 0..3 {
                self.linear[a][k] = linear[a];
                self.position[a][k] = position[a];
                self.angular[a][k] = angular[a];
            }
            self.orientation[0][k] = q.x;
            self.orientation[1][k] = q.y;
            self.orientation[2][k] = q.z;
            self.orientation[3][k] = q.w;
        }
    }
}

/// [`step_particle`] and the periodic wrap for a stretch of particles: in [`SphereLanes`] batches
/// where every particle of the batch is isotropic (I_x = I_y = I_z), one by one otherwise.
fn step_stretch(p: &mut [Pose], v: &mut [Velocity], m: &[MassProps], a: &[Accumulators], dt: f64, domain: &Domain) {
    let mut lanes: Option<Box<SphereLanes>> = None;
    let mut start = 0;
    while start < p.len() {
        let end = (start + LANES).min(p.len());
        let iso = |mp: &MassProps| mp.inertia.x == mp.inertia.y && mp.inertia.y == mp.inertia.z;
        if end - start == LANES && m[start..end].iter().all(iso) {
            let b = lanes.get_or_insert_with(|| {
                let z = [0.0; LANES];
                Box::new(SphereLanes {
                    position: [z; 3],
                    orientation: [z; 4],
                    linear: [z; 3],
                    angular: [z; 3],
                    force: [z; 3],
                    torque: [z; 3],
                    mass: z,
                    inertia: z,
                })
            });
            for k in 0..LANES {
                let (pose, vel, mp, acc) = (&p[start + k], &v[start + k], &m[start + k], &a[start + k]);
                for d in 0..3 {
                    b.position[d][k] = pose.position[d];
                    b.linear[d][k] = vel.linear[d];
                    b.angular[d][k] = vel.angular[d];
                    b.force[d][k] = acc.force[d];
                    b.torque[d][k] = acc.torque[d];
                }
                let q = pose.orientation;
                [b.orientation[0][k], b.orientation[1][k], b.orientation[2][k], b.orientation[3][k]] =
                    [q.x, q.y, q.z, q.w];
                b.mass[k] = mp.mass;
                b.inertia[k] = mp.inertia.x;
            }
            b.run(dt);
            for k in 0..LANES {
                let (pose, vel) = (&mut p[start + k], &mut v[start + k]);
                let v3 = |a: &[[f64; LANES]; 3]| DVec3::new(a[0][k], a[1][k], a[2][k]);
                vel.linear = v3(&b.linear);
                vel.angular = v3(&b.angular);
                pose.orientation = DQuat::from_xyzw(
                    b.orientation[0][k],
                    b.orientation[1][k],
                    b.orientation[2][k],
                    b.orientation[3][k],
                );
                pose.position = domain.wrap(v3(&b.position));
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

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
                    .for_each(|(((p, v), m), a)| {
                        for k in 0..p.len() {
                            one(&mut p[k], &mut v[k], &m[k], &a[k]);
                        }
                    });
            }
        }
        Err(_) => {
            for (mut pose, mut vel, mass, acc) in q.iter_mut() {
                one(&mut pose, &mut vel, mass, acc);
            }
        }
    }
}

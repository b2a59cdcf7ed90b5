//! Integration of motion: leapfrog in translation (v ← v + F/m Δt, x ← x + v Δt: second order,
//! symplectic), and for rotation a torque kick on the world angular momentum followed by the exact-
//! invariant free rotation of [`crate::kernels::rotation`] with the body-frame inertia (Euler's
//! equations). Spheres take the isotropic shortcut of the same scheme.

use bevy_ecs::prelude::*;

use crate::components::*;
use glam::{DQuat, DVec3};

use crate::kernels::rotation::{angular_momentum, rotate_free};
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
        let l = angular_momentum(pose.orientation, mass.inertia, vel.angular) + acc.torque * dt;
        let r = rotate_free(pose.orientation, l, ii, dt);
        pose.orientation = r.orientation;
        vel.angular = r.angular_velocity;
    }
}

/// Move every particle that is not [`Fixed`] and wrap positions into the periodic box.
#[allow(clippy::type_complexity)]
pub fn integrate_motion(
    clock: Res<SimClock>,
    domain: Res<Domain>,
    mut q: Query<(&mut Pose, &mut Velocity, &MassProps, &Accumulators), Without<Fixed>>,
) {
    let dt = clock.dt;
    // Sequential: on this 2-core machine a rayon split of this light loop measured slower (the
    // collected items and the cache lines moving between cores cost more than the update).
    for (mut pose, mut vel, mass, acc) in q.iter_mut() {
        let (pose, vel) = (&mut *pose, &mut *vel);
        step_particle(pose, vel, mass, acc, dt);
        pose.position = domain.wrap(pose.position);
    }
}

//! Contact force stage: Hertz–Mindlin forces for every touching pair and wall contact, van der
//! Waals for near pairs if enabled, then a deterministic gather into each particle's
//! [`Accumulators`] (per-pair results in pair order, summed per particle in a fixed adjacency order).

use bevy_ecs::prelude::*;
use glam::DVec3;
use rayon::prelude::*;

use crate::bodies::Bodies;
use crate::broadphase::NeighborList;
use crate::components::{Accumulators, ParticleIndex};
use crate::contacts::{ContactList, WallContactList};
use crate::kernels::hertz_mindlin::{hertz_mindlin, van_der_waals, ContactKinematics, PairParams};
use crate::material::MaterialTable;
use crate::timestep::SimClock;
use crate::walls::Domain;

#[inline]
fn inv_mass(b: &Bodies, i: usize) -> f64 {
    if b.fixed[i] {
        0.0
    } else {
        b.mass[i].inv_mass
    }
}

#[inline]
fn inv_inertia(b: &Bodies, i: usize) -> f64 {
    if b.fixed[i] {
        0.0
    } else {
        b.mass[i].inv_inertia.element_sum() / 3.0
    }
}

/// Force of one pair (or particle–wall contact: `inv_m_j = 0`, `v_j = 0`).
#[allow(clippy::too_many_arguments)]
#[inline]
fn pair_force(
    p: &PairParams,
    normal: DVec3,
    gap: f64,
    r_eff: f64,
    inv_m: f64,
    inv_i: f64,
    v_rel: DVec3,
    omega_rel: DVec3,
    dt: f64,
    history: &mut DVec3,
) -> (DVec3, DVec3, f64) {
    let mut force = DVec3::ZERO;
    let mut torque = DVec3::ZERO;
    let mut fn_el = 0.0;
    if gap < 0.0 {
        let k = ContactKinematics {
            normal,
            overlap: -gap,
            r_eff,
            m_eff: 1.0 / inv_m,
            v_rel,
            omega_rel,
            i_eff: 1.0 / inv_i,
            dt,
        };
        let f = hertz_mindlin(p, &k, history);
        force = f.force;
        torque = f.rolling_torque;
        fn_el = f.normal_elastic;
    } else {
        *history = DVec3::ZERO;
    }
    if let Some(v) = &p.vdw {
        force += van_der_waals(v, gap, r_eff) * normal;
    }
    (force, torque, fn_el)
}

/// Compute contact forces for the contact list and the wall contacts.
pub fn contact_force(
    bodies: Res<Bodies>,
    table: Res<MaterialTable>,
    clock: Res<SimClock>,
    mut contacts: ResMut<ContactList>,
    mut walls: ResMut<WallContactList>,
    mut list: ResMut<NeighborList>,
) {
    let dt = clock.dt;
    let b = &*bodies;
    let contacts = contacts.bypass_change_detection();
    contacts.contacts.par_iter_mut().with_min_len(512).for_each(|c| {
        let (i, j) = (c.i as usize, c.j as usize);
        let p = table.pair(b.material[i], b.material[j]);
        let inv_m = inv_mass(b, i) + inv_mass(b, j);
        let inv_i = inv_inertia(b, i) + inv_inertia(b, j);
        let lever_j = c.lever_j();
        let vi = b.linear[i] + b.angular[i].cross(c.lever_i);
        let vj = b.linear[j] + b.angular[j].cross(lever_j);
        let (f, t, fnel) = pair_force(p, c.normal, c.gap, c.r_eff, inv_m, inv_i, vj - vi, b.angular[i] - b.angular[j], dt, &mut c.history);
        c.force = f;
        c.rolling_torque = t;
        c.normal_force = fnel;
    });
    // History back to the neighbour slots (zero for pairs not in contact).
    let list = list.bypass_change_detection();
    let cl = &contacts.contacts;
    list.slots.par_iter_mut().zip(contacts.slot_contact.par_iter()).with_min_len(1024).for_each(|(s, &k)| {
        s.history = if k == u32::MAX { DVec3::ZERO } else { cl[k as usize].history };
    });
    let walls = walls.bypass_change_detection();
    for c in walls.contacts.iter_mut() {
        let i = c.particle as usize;
        let p = table.wall(b.material[i]);
        let vi = b.linear[i] + b.angular[i].cross(c.lever);
        let (f, t, fnel) = pair_force(p, c.normal, c.gap, c.r_eff, inv_mass(b, i), inv_inertia(b, i), -vi, b.angular[i], dt, &mut c.history);
        c.force = f;
        c.rolling_torque = t;
        c.normal_force = fnel;
    }
}

/// Sum contact forces and gravity into each particle's [`Accumulators`] (overwriting them: this is
/// the first writer of the step). Heat rate is reset to zero for the heat stage.
pub fn gather_forces(
    bodies: Res<Bodies>,
    domain: Res<Domain>,
    contacts: Res<ContactList>,
    walls: Res<WallContactList>,
    list: Res<NeighborList>,
    mut q: Query<(&ParticleIndex, &mut Accumulators)>,
) {
    let g = domain.gravity;
    let cl = &contacts.contacts;
    let map = &contacts.slot_contact;
    let mut items: Vec<_> = q.iter_mut().collect();
    items.par_iter_mut().with_min_len(512).for_each(|(idx, acc)| {
        let i = idx.0 as usize;
        let mut f = g * bodies.mass[i].mass;
        let mut t = DVec3::ZERO;
        if i + 1 < list.adjacency_start.len() {
            for &s in list.slots_of(i) {
                let k = map[s as usize];
                if k == u32::MAX {
                    continue;
                }
                let c = &cl[k as usize];
                if c.i as usize == i {
                    f += c.force;
                    t += c.lever_i.cross(c.force) + c.rolling_torque;
                } else {
                    f -= c.force;
                    t -= c.lever_j().cross(c.force) + c.rolling_torque;
                }
            }
        }
        // Wall contacts are few and sorted by particle: a binary search finds this particle's.
        let wc = &walls.contacts;
        if !wc.is_empty() {
            let lo = wc.partition_point(|c| (c.particle as usize) < i);
            for c in wc[lo..].iter().take_while(|c| c.particle as usize == i) {
                f += c.force;
                t += c.lever.cross(c.force) + c.rolling_torque;
            }
        }
        let acc = acc.bypass_change_detection();
        acc.force = f;
        acc.torque = t;
        acc.heat_rate = 0.0;
    });
}

//! Contact force stage: Hertz–Mindlin forces for every touching pair and wall contact, van der
//! Waals for near pairs if enabled, and a deterministic sum into each particle's [`Accumulators`].
//!
//! Determinism without atomics: the contact list (in fixed pair order) is cut into `PARTS` groups
//! at row boundaries; each group computes its forces and adds them, in order, into its own
//! per-particle buffer; the gather then adds the buffers in group order. Group boundaries depend
//! on the contact list only — never on the thread count, the narrowphase's chunks or the neighbour
//! skin — so 1 and N threads, and any skin, give bit-identical sums for sphere beds.

use bevy_ecs::prelude::*;
use glam::DVec3;
use rayon::prelude::*;

use crate::bodies::{Bodies, Poses};
use crate::broadphase::{NeighborList, PairSlot};
use crate::components::{Accumulators, ParticleIndex, Velocity};
use crate::contacts::{ContactList, WallContactList};
use crate::kernels::hertz_mindlin::{hertz_mindlin, rolling_torque, van_der_waals, ContactKinematics, PairParams};
use crate::kernels::hertz_mindlin_batch::{PairBatch, BATCH};
use crate::material::MaterialTable;
use crate::timestep::SimClock;
use crate::walls::Domain;

/// Number of fixed chunks (and per-particle buffers) of the pair sum.
pub const PARTS: usize = 2;

/// Per-particle partial sums of force and torque, one buffer per chunk of the contact list.
///
/// Buffer k holds particles `offsets[k]..n` (entry `i - offsets[k]`): a chunk's contacts are in
/// slot order, so all its particles are at least the `i` of its first contact (`j > i` always).
/// The first buffer is full (walls and van der Waals add into it); the others cover about the upper
/// part of the index range only. When the particles' [`Accumulators`] column is in index order
/// (`direct`, the usual case) the first group sums straight into it and `parts[0]` stays empty.
#[derive(Resource, Default, Clone, Debug)]
pub struct ForceBuffers {
    pub parts: Vec<Vec<[DVec3; 2]>>,
    pub offsets: Vec<usize>,
    /// The first group's sums are in the particles' accumulators (not in `parts[0]`).
    pub direct: bool,
    /// Touching contacts per particle (only counted when rolling friction is on).
    pub touching: Vec<u32>,
}

/// Force of one pair (or particle–wall contact: `inv_m` and `inv_i` of the particle alone).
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
) -> (DVec3, DVec3) {
    let mut force = DVec3::ZERO;
    let mut torque = DVec3::ZERO;
    if gap < 0.0 {
        let k = ContactKinematics {
            normal,
            overlap: -gap,
            r_eff,
            m_eff: 1.0 / inv_m,
            v_rel,
            omega_rel,
            // Only rolling friction reads it: no division per contact without.
            i_eff: if p.rolling_friction > 0.0 { 1.0 / inv_i } else { 0.0 },
            dt,
        };
        let f = hertz_mindlin(p, &k, history);
        force = f.force;
        torque = f.rolling_torque;
    } else {
        *history = DVec3::ZERO;
    }
    (force, torque)
}

/// The particles' velocities indexed by [`ParticleIndex`]: the ECS column itself when the particles
/// sit in one table in index order (they are spawned in index order and never despawned, so this is
/// the usual case, and the velocities are not copied each step), else a copy gathered into `scratch`.
pub fn velocities_by_index<'a>(
    q: &'a Query<(&ParticleIndex, &Velocity)>,
    n: usize,
    scratch: &'a mut Vec<Velocity>,
) -> &'a [Velocity] {
    if let Some(v) = q.contiguous_iter().ok().and_then(|t| ParticleIndex::single_run(t, n)) {
        return v;
    }
    scratch.clear();
    scratch.resize(n, Velocity::default());
    for (idx, v) in q.iter() {
        scratch[idx.0 as usize] = *v;
    }
    scratch
}

/// The particles' accumulators as `[force, torque]` rows indexed by [`ParticleIndex`], if they sit
/// in one table in index order (see [`velocities_by_index`]); `None` otherwise.
pub fn accumulators_by_index<'a>(
    q: &'a mut Query<(&ParticleIndex, &mut Accumulators)>,
    n: usize,
) -> Option<&'a mut [[DVec3; 2]]> {
    const _: () = assert!(
        size_of::<Accumulators>() == size_of::<[DVec3; 2]>() && align_of::<Accumulators>() == align_of::<[DVec3; 2]>()
    );
    let acc = ParticleIndex::single_run(q.contiguous_iter_mut().ok()?, n)?;
    let (acc, _) = bevy_ecs::change_detection::ContiguousMut::bypass_change_detection_split(acc);
    // SAFETY: `Accumulators` is `repr(C)` with two `DVec3` fields: the same size, alignment and
    // layout as `[DVec3; 2]` (asserted above), plain f64 data with no invalid bit patterns.
    Some(unsafe { std::slice::from_raw_parts_mut(acc.as_mut_ptr().cast::<[DVec3; 2]>(), acc.len()) })
}

/// Raw access to the neighbour slots from the parallel chunks.
#[derive(Clone, Copy)]
struct Slots(*mut PairSlot);
// SAFETY: every contact refers to a distinct slot (the narrowphase records at most one contact per
// slot), so the chunks write disjoint slots; the slot vector is not resized meanwhile.
unsafe impl Send for Slots {}
unsafe impl Sync for Slots {}

/// Compute contact forces for the contact list and the wall contacts, and sum the pair forces into
/// the per-chunk buffers.
#[allow(clippy::too_many_arguments)]
pub fn contact_force(
    bodies: Res<Bodies>,
    poses: Poses,
    domain: Res<Domain>,
    table: Res<MaterialTable>,
    clock: Res<SimClock>,
    mut contacts: ResMut<ContactList>,
    mut walls: ResMut<WallContactList>,
    mut list: ResMut<NeighborList>,
    mut buffers: ResMut<ForceBuffers>,
    velocities: Query<(&ParticleIndex, &Velocity)>,
    mut accumulators: Query<(&ParticleIndex, &mut Accumulators)>,
) {
    let dt = clock.dt;
    let (stamp_now, stamp_prev) = crate::broadphase::stamps(clock.step);
    let b = &*bodies;
    let poses = poses.get();
    let n = b.len();
    let mut gathered = Vec::new();
    let vel = velocities_by_index(&velocities, n, &mut gathered);
    let contacts = contacts.bypass_change_detection();
    let buffers = buffers.bypass_change_detection();
    buffers.parts.resize_with(PARTS, Vec::new);
    let list = list.bypass_change_detection();
    let nslots = list.slots.len();
    let slots = Slots(list.slots.as_mut_ptr());
    // Rolling friction may at most stop a particle's relative rotation within one step; with z
    // contacts acting at once each gets 1/z of that budget (otherwise two limited contacts flip the
    // spin every step and three or more make it grow).
    let mut touching = std::mem::take(&mut buffers.touching);
    let rolling = table.law.rolling_friction > 0.0;
    if rolling {
        touching.clear();
        touching.resize(n, 0);
        for c in contacts.chunks.iter().flatten().filter(|c| c.gap < 0.0) {
            touching[c.i as usize] += 1;
            touching[c.j as usize] += 1;
        }
        for c in walls.contacts.iter().filter(|c| c.gap < 0.0) {
            touching[c.particle as usize] += 1;
        }
    }
    let share = |i: usize| -> f64 {
        if rolling {
            touching[i].max(1) as f64
        } else {
            1.0
        }
    };
    // PARTS contiguous groups of the contact list with about equal numbers of contacts, each
    // summed in order into its own buffer. A group ends where a row of the list (the contacts of
    // one particle i) begins, at the row of the contact at its share of the count: the split
    // depends on the contact list only (the touching and near pairs, in (i, j) order), not on the
    // thread count, nor on the chunks the narrowphase cut it into, nor on the neighbour skin, so
    // every particle's sum has the same terms in the same grouping whatever the skin.
    let total: usize = contacts.chunks.iter().map(Vec::len).sum();
    let mut groups: Vec<Vec<&mut [crate::contacts::Contact]>> = (0..PARTS).map(|_| Vec::new()).collect();
    {
        // Row (i) at which each group after the first starts.
        let mut starts = [u32::MAX; PARTS];
        // The contact at position k of the whole list, found from the chunk lengths.
        let at = |mut k: usize| {
            for c in &contacts.chunks {
                if k < c.len() {
                    return Some(&c[k]);
                }
                k -= c.len();
            }
            None
        };
        for (part, start) in starts.iter_mut().enumerate().skip(1) {
            if let Some(c) = at(total * part / PARTS) {
                *start = c.i;
            }
        }
        let mut part = 0usize;
        for chunk in contacts.chunks.iter_mut() {
            let mut rest: &mut [crate::contacts::Contact] = chunk;
            while !rest.is_empty() {
                while part + 1 < PARTS && rest[0].i >= starts[part + 1] {
                    part += 1;
                }
                let cut = if part + 1 < PARTS {
                    rest.iter().position(|c| c.i >= starts[part + 1]).unwrap_or(rest.len())
                } else {
                    rest.len()
                };
                let (head, tail) = std::mem::take(&mut rest).split_at_mut(cut);
                if !head.is_empty() {
                    groups[part].push(head);
                }
                rest = tail;
            }
        }
    }
    buffers.offsets.clear();
    for (k, g) in groups.iter().enumerate() {
        let lo = if k == 0 { 0 } else { g.iter().flat_map(|s| s.iter()).next().map_or(n, |c| c.i as usize) };
        buffers.offsets.push(lo);
    }
    let offsets = &buffers.offsets;
    // The first group sums into the accumulators themselves where it can (overwriting them: this is
    // the first writer of the step), the others into their buffers.
    let mut direct = accumulators_by_index(&mut accumulators, n);
    buffers.direct = direct.is_some();
    for (k, buf) in buffers.parts.iter_mut().enumerate() {
        let len = if k == 0 && direct.is_some() { 0 } else { n - offsets[k] };
        if buf.capacity() > len + len / 8 + 64 {
            buf.clear();
            buf.shrink_to(len + len / 16 + 16);
        }
        buf.resize(len, [DVec3::ZERO; 2]);
    }
    let mut dests: Vec<&mut [[DVec3; 2]]> = Vec::with_capacity(PARTS);
    {
        let (first, rest) = buffers.parts.split_first_mut().expect("PARTS > 0");
        dests.push(match direct.as_deref_mut() {
            Some(d) => d,
            None => first,
        });
        dests.extend(rest.iter_mut().map(|p| &mut p[..]));
    }
    groups.into_par_iter().zip(dests).zip(offsets.par_iter()).for_each(|((mut group, buf), &lo)| {
        buf.fill([DVec3::ZERO; 2]);
        let slots = slots;
        let mut batch = Box::<PairBatch>::default();
        // Contact (index in its chunk) of each filled lane.
        let mut lane_of = [0u32; BATCH];
        // Materials (i << 16 | j) whose parameters each lane holds.
        let mut lane_pair = [u32::MAX; BATCH];
        for chunk in group.iter_mut() {
            for stretch in chunk.chunks_mut(BATCH) {
                // Gather: one lane per contact with a moving body, in contact order.
                let mut lanes = 0;
                for (q, c) in stretch.iter_mut().enumerate() {
                    let (i, j) = (c.i as usize, c.j as usize);
                    let inv_m = b.inv_mass[i] + b.inv_mass[j];
                    if inv_m == 0.0 {
                        // Two fixed bodies: nothing moves, no force.
                        c.normal_force = 0.0;
                        continue;
                    }
                    assert!((c.slot as usize) < nslots);
                    // SAFETY: see `Slots`.
                    let slot = unsafe { &*slots.0.add(c.slot as usize) };
                    // History written at the previous step is live; older history means the pair
                    // separated.
                    let history = if slot.stamp == stamp_prev { slot.history } else { DVec3::ZERO };
                    let k = lanes;
                    lane_of[k] = q as u32;
                    lanes += 1;
                    let lever_j = c.lever_j(c.branch(poses, &domain));
                    let (ui, uj) = (&vel[i], &vel[j]);
                    let put = |a: &mut [[f64; BATCH]; 3], v: DVec3| {
                        a[0][k] = v.x;
                        a[1][k] = v.y;
                        a[2][k] = v.z;
                    };
                    put(&mut batch.n, c.normal);
                    put(&mut batch.lever_i, c.lever_i);
                    put(&mut batch.lever_j, lever_j);
                    put(&mut batch.v_i, ui.linear);
                    put(&mut batch.w_i, ui.angular);
                    put(&mut batch.v_j, uj.linear);
                    put(&mut batch.w_j, uj.angular);
                    put(&mut batch.history, history);
                    batch.gap[k] = c.gap;
                    batch.r_eff[k] = c.r_eff;
                    batch.inv_m[k] = inv_m;
                    // Lanes keep their parameters from stretch to stretch: set only on a change.
                    let pair = (b.material[i] as u32) << 16 | b.material[j] as u32;
                    if lane_pair[k] != pair {
                        batch.set_params(k, table.pair(b.material[i], b.material[j]));
                        lane_pair[k] = pair;
                    }
                }
                batch.run(dt);
                // Scatter, in contact order.
                for (k, &q) in lane_of[..lanes].iter().enumerate() {
                    let c = &mut stretch[q as usize];
                    let (i, j) = (c.i as usize, c.j as usize);
                    let (si, sj) = (i - lo, j - lo);
                    let get = |a: &[[f64; BATCH]; 3]| DVec3::new(a[0][k], a[1][k], a[2][k]);
                    let f = get(&batch.force);
                    let t = if rolling && c.gap < 0.0 {
                        let p = table.pair(b.material[i], b.material[j]);
                        let inv_i = (b.inv_inertia[i] + b.inv_inertia[j]) * share(i).max(share(j));
                        let i_eff = if p.rolling_friction > 0.0 { 1.0 / inv_i } else { 0.0 };
                        let omega_rel = vel[i].angular - vel[j].angular;
                        rolling_torque(p, c.normal, c.r_eff, batch.f_n[k], omega_rel, i_eff, dt)
                    } else {
                        DVec3::ZERO
                    };
                    c.normal_force = -f.dot(c.normal) as f32;
                    // SAFETY: see `Slots`.
                    let slot = unsafe { &mut *slots.0.add(c.slot as usize) };
                    slot.history = get(&batch.history_out);
                    slot.stamp = stamp_now;
                    let bi = &mut buf[si];
                    bi[0] += f;
                    bi[1] += get(&batch.torque_i) + t;
                    let bj = &mut buf[sj];
                    bj[0] -= f;
                    bj[1] -= get(&batch.torque_j) + t;
                }
            }
        }
    });
    // The narrowphase fills each chunk by push (growth by doubling, capacity kept from step to
    // step): give back capacity far above the current count (a realloc that shrinks in place).
    for ch in contacts.chunks.iter_mut() {
        let len = ch.len();
        if ch.capacity() > len + len / 32 + 64 {
            ch.shrink_to(len + len / 64 + 16);
        }
    }
    let walls = walls.bypass_change_detection();
    for c in walls.contacts.iter_mut() {
        let i = c.particle as usize;
        if b.inv_mass[i] == 0.0 {
            continue;
        }
        let p = table.wall(b.material[i]);
        let vi = vel[i].linear + vel[i].angular.cross(c.lever);
        let (f, t) = pair_force(
            p,
            c.normal,
            c.gap,
            c.r_eff,
            b.inv_mass[i],
            b.inv_inertia[i] * share(i),
            -vi,
            vel[i].angular,
            dt,
            &mut c.history,
        );
        c.force = f;
        c.rolling_torque = t;
        c.normal_force = -f.dot(c.normal);
        // Walls are few: summed in their fixed (sorted) order into the first buffer.
        let b0 = match direct.as_deref_mut() {
            Some(d) => &mut d[i],
            None => &mut buffers.parts[0][i],
        };
        b0[0] += f;
        b0[1] += c.lever.cross(f) + t;
    }
    buffers.touching = touching;
}

/// Van der Waals attraction (fine particles; scheduled only when the contact law has it): the
/// Hamaker force A R_eff/(6 h²) along the normal of every recorded pair and wall contact within the
/// cut-off (held at h = min_gap in contact), added to the first force buffer in contact order and
/// to the contacts' normal force.
pub fn van_der_waals_force(
    bodies: Res<Bodies>,
    poses: Poses,
    domain: Res<Domain>,
    table: Res<MaterialTable>,
    mut contacts: ResMut<ContactList>,
    mut walls: ResMut<WallContactList>,
    mut buffers: ResMut<ForceBuffers>,
    mut accumulators: Query<(&ParticleIndex, &mut Accumulators)>,
) {
    let b = &*bodies;
    let poses = poses.get();
    let buffers = buffers.bypass_change_detection();
    let n = b.len();
    let buf: &mut [[DVec3; 2]] = if buffers.direct {
        match accumulators_by_index(&mut accumulators, n) {
            Some(d) => d,
            None => return, // the layout cannot change between the two systems
        }
    } else {
        match buffers.parts.first_mut() {
            Some(p) => p,
            None => return,
        }
    };
    for c in contacts.bypass_change_detection().iter_mut() {
        let (i, j) = (c.i as usize, c.j as usize);
        if b.inv_mass[i] + b.inv_mass[j] == 0.0 {
            continue;
        }
        let Some(v) = &table.pair(b.material[i], b.material[j]).vdw else { continue };
        let f = van_der_waals(v, c.gap, c.r_eff) * c.normal;
        if f == DVec3::ZERO {
            continue;
        }
        c.normal_force -= f.dot(c.normal) as f32;
        let lever_j = c.lever_j(c.branch(poses, &domain));
        buf[i][0] += f;
        buf[i][1] += c.lever_i.cross(f);
        buf[j][0] -= f;
        buf[j][1] -= lever_j.cross(f);
    }
    for c in walls.bypass_change_detection().contacts.iter_mut() {
        let i = c.particle as usize;
        if b.inv_mass[i] == 0.0 {
            continue;
        }
        let Some(v) = &table.wall(b.material[i]).vdw else { continue };
        let f = van_der_waals(v, c.gap, c.r_eff) * c.normal;
        c.force += f;
        c.normal_force -= f.dot(c.normal);
        buf[i][0] += f;
        buf[i][1] += c.lever.cross(f);
    }
}

/// Sum contact forces and gravity into each particle's [`Accumulators`]: the first group's sum
/// (already in the accumulators when [`ForceBuffers::direct`], else in its buffer), then gravity,
/// then the other groups' buffers (overwriting what the accumulators held before the step). Each
/// particle's sum is its own, in that fixed order: in parallel over chunks of particles when the
/// accumulators are in index order, which does not change a bit.
pub fn gather_forces(
    bodies: Res<Bodies>,
    domain: Res<Domain>,
    buffers: Res<ForceBuffers>,
    mut q: Query<(&ParticleIndex, &mut Accumulators)>,
) {
    let g = domain.gravity;
    let parts = &buffers.parts;
    let offsets = &buffers.offsets;
    let direct = buffers.direct;
    let one = |i: usize, acc: &mut [DVec3; 2]| {
        let (mut f, mut t) = if direct {
            (acc[0], acc[1])
        } else {
            parts.first().and_then(|p| p.get(i)).map_or((DVec3::ZERO, DVec3::ZERO), |ft| (ft[0], ft[1]))
        };
        f += g * bodies.mass[i];
        for (part, &lo) in parts.iter().zip(offsets).skip(1) {
            if let Some(ft) = i.checked_sub(lo).and_then(|k| part.get(k)) {
                f += ft[0];
                t += ft[1];
            }
        }
        *acc = [f, t];
    };
    let n = bodies.len();
    if let Some(rows) = accumulators_by_index(&mut q, n) {
        rows.par_chunks_mut(GATHER_CHUNK).enumerate().for_each(|(c, rows)| {
            for (k, row) in rows.iter_mut().enumerate() {
                one(c * GATHER_CHUNK + k, row);
            }
        });
        return;
    }
    for (idx, mut acc) in q.iter_mut() {
        let acc = acc.bypass_change_detection();
        let mut row = [acc.force, acc.torque];
        one(idx.0 as usize, &mut row);
        [acc.force, acc.torque] = row;
    }
}

/// Particles per parallel task of [`gather_forces`].
const GATHER_CHUNK: usize = 2048;

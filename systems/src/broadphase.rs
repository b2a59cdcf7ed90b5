//! Broadphase: a uniform cell grid builds a Verlet neighbour list of candidate pairs (bounding
//! spheres closer than the recorded range plus a skin), periodic in x and y by minimum image.
//!
//! The list is rebuilt only when some particle has moved more than half the skin since the last
//! build (or particles were added), so the per-step cost is one O(N) displacement check; a rebuild
//! is O(N) too (counting sort into cells, 27-cell search). Pair order is fixed (by i, then j), which
//! keeps the force sums deterministic whatever the number of threads. Tangential history rides on
//! the pair slot and is carried over by a merge of the old and new sorted lists.

use bevy_ecs::prelude::*;
use glam::DVec3;
use rayon::prelude::*;

use crate::bodies::{Bodies, Poses};
use crate::components::Pose;
use crate::walls::Domain;

/// A candidate pair, i < j, and the state it carries between steps.
///
/// Packed to 4-byte alignment: 36 B instead of 40 (the u32 stamp would otherwise leave 4 B of
/// padding). Fields are read and written by value (no references into a packed struct).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, packed(4))]
pub struct PairSlot {
    pub i: u32,
    pub j: u32,
    /// Tangential displacement δ_t [m] at the end of step `stamp`.
    pub history: DVec3,
    /// Step at which `history` was written (low 32 bits); history from any earlier step is stale
    /// (the pair has separated since) and reads as zero. `u32::MAX`: never written.
    pub stamp: u32,
}

/// Per-slot state of a bed with non-spherical particles.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SlotMemory {
    /// Effective Hertz radius [m] taken when the contact formed (or last re-taken), used by the force
    /// while the pair keeps touching; [`NEAR_NOT_TOUCHING`] if the pair was within the recorded gap
    /// but not touching at the last step, 0 if it was farther. Only the pairs within the recorded
    /// gap at the last step start their Newton solve from the stored normal (the others from the
    /// centre line): every neighbour skin has those pairs in its list at every step, so the warm
    /// starts, and the results, do not depend on the skin. Holding the radius makes
    /// the normal force a function of the overlap alone during a contact, so an elastic collision
    /// conserves energy (a radius that follows the moving contact point is not the gradient of a
    /// potential). See [`crate::narrowphase`] for when it is re-taken.
    pub hertz_radius: f64,
    /// Last common normal (world frame, i to j; zero if none yet). Single precision: it only seeds a
    /// Newton iteration.
    pub normal: [f32; 3],
    /// Contact point in the body frames of i and of j [m] when `hertz_radius` was taken.
    pub anchor_i: [f32; 3],
    pub anchor_j: [f32; 3],
    /// The pair is proven to take the out-of-range branch of the narrowphase unchanged while the
    /// summed motion bounds of its two bodies stay below this value (0: no proof). Set and read by
    /// the narrowphase only (see its module documentation, "far-pair skip"); fills the struct's
    /// padding.
    pub clear_until: f32,
}

/// [`SlotMemory::hertz_radius`] of a pair within the recorded gap that does not touch.
pub const NEAR_NOT_TOUCHING: f64 = -1.0;

/// Verlet neighbour list (resource).
#[derive(Resource, Clone, Debug, Default)]
pub struct NeighborList {
    pub slots: Vec<PairSlot>,
    /// Positions at the last build, single precision (12 B instead of 24 per particle).
    reference: Vec<[f32; 3]>,
    /// Bound on how far a rounded reference lies from the true position [m].
    reference_error: f64,
    /// Skin [m] of the current list: extra range so the list stays valid while particles move less
    /// than skin/2. Chosen at each rebuild within [`NeighborList::skin_min`, `NeighborList::skin_max`]
    /// (see [`broadphase`]).
    pub skin: f64,
    /// Largest skin [m] (the scenario's `neighbor.skin`; every list built after `dirty` uses it).
    pub skin_max: f64,
    /// Smallest skin [m] the adaptive choice may take (`skin_max` for a fixed skin).
    pub skin_min: f64,
    /// Steps checked since the last rebuild.
    pub steps_since_build: u64,
    /// Surface separation out to which pairs are recorded as contacts [m] (≥ force range).
    pub near_gap: f64,
    /// `near_gap` when the list was built (a larger one needs a new list).
    built_near_gap: f64,
    /// Number of rebuilds so far.
    pub builds: u64,
    /// Force a rebuild at the next step.
    pub dirty: bool,
    /// What each slot remembers between steps in a bed with non-spherical particles (kept only when
    /// `track_normals` is set): the warm start of the iterative ellipsoid contact solve and the
    /// Hertz radius held for the life of a contact.
    pub warm: Vec<SlotMemory>,
    /// Keep `warm` (set by the simulation when the bed has non-spherical particles).
    pub track_normals: bool,
}

impl NeighborList {
    /// A list with a fixed skin [m].
    pub fn new(skin: f64, near_gap: f64) -> Self {
        NeighborList { skin, skin_max: skin, skin_min: skin, near_gap, dirty: true, ..Default::default() }
    }

    /// Set the skin range [m]: fixed if `min == max`, else adaptive (see [`broadphase`]). The next
    /// step rebuilds the list with `max`.
    pub fn set_skin(&mut self, min: f64, max: f64) {
        self.skin_max = max;
        self.skin_min = min.min(max);
        self.skin = max;
        self.dirty = true;
    }

    /// The skin for a list that should last about [`SKIN_TARGET_STEPS`] steps, given that the
    /// fastest particle moved `moved` [m] over the last `steps` steps.
    pub fn adapted_skin(&self, moved: f64, steps: u64) -> f64 {
        let rate = moved / steps.max(1) as f64;
        (2.0 * rate * SKIN_TARGET_STEPS as f64).clamp(self.skin_min, self.skin_max)
    }

    /// Heap held, as (name, bytes in use, bytes allocated) per vector.
    pub fn heap_report(&self) -> Vec<(&'static str, usize, usize)> {
        fn v<T>(name: &'static str, x: &Vec<T>) -> (&'static str, usize, usize) {
            (name, x.len() * size_of::<T>(), x.capacity() * size_of::<T>())
        }
        vec![
            v("neighbour slots", &self.slots),
            v("neighbour reference positions", &self.reference),
            v("slot memory (warm)", &self.warm),
        ]
    }
}

const CHUNK: usize = 512;

/// The adaptive skin aims at one rebuild per this many steps.
pub const SKIN_TARGET_STEPS: u64 = 100;

/// Slot stamps of step `step` and of the step before: the low 32 bits of the step, kept below
/// `u32::MAX` (which marks a slot never written). A slot left unwritten for 2^32 steps would read
/// as live again, far beyond any run.
#[inline]
pub fn stamps(step: u64) -> (u32, u32) {
    ((step as u32).min(u32::MAX - 1), (step.wrapping_sub(1) as u32).min(u32::MAX - 1))
}

/// Rebuild the neighbour list if needed.
///
/// The list is valid while no particle has moved more than half the skin since it was built. The
/// skin adapts to the motion (between `skin_min` and `skin_max`): each rebuild takes a skin that
/// the fastest particle's recent speed would take about [`SKIN_TARGET_STEPS`] steps to use up, and
/// a list whose skin is more than twice what the motion needs is rebuilt smaller (checked every
/// [`SKIN_TARGET_STEPS`] steps). A pouring bed keeps the large skin; a settled bed gets a thin one,
/// which is fewer candidate pairs to test each step (and less memory). A list built from scratch
/// (particles added, a larger recorded gap, `dirty`) takes the skin from the fastest particle's
/// current speed. The choice depends on positions and velocities only, so results stay independent
/// of the thread count.
pub fn broadphase(
    bodies: Res<Bodies>,
    poses: Poses,
    domain: Res<Domain>,
    clock: Option<Res<crate::timestep::SimClock>>,
    velocities: Query<&crate::components::Velocity>,
    mut list: ResMut<NeighborList>,
) {
    let list = list.bypass_change_detection();
    let n = bodies.len();
    let poses = poses.get();
    list.steps_since_build += 1;
    let fresh = list.dirty || list.reference.len() != n || list.near_gap.to_bits() != list.built_near_gap.to_bits();
    // In parallel chunks (the workers are kept awake across the step, `crate::warm`); a maximum is
    // exact in any order.
    let moved2 = if fresh {
        0.0
    } else {
        poses
            .par_chunks(4096)
            .zip(list.reference.par_chunks(4096))
            .map(|(ps, rs)| {
                ps.iter()
                    .zip(rs)
                    .map(|(p, r)| {
                        domain
                            .min_image(p.position - DVec3::new(r[0] as f64, r[1] as f64, r[2] as f64))
                            .length_squared()
                    })
                    .fold(0.0, f64::max)
            })
            .reduce(|| 0.0, f64::max)
    };
    // The largest displacement since the build, bounded from above (the references are rounded).
    let moved = if fresh { 0.0 } else { moved2.sqrt() + list.reference_error };
    let expired = moved > 0.5 * list.skin;
    let adaptive = list.skin_min < list.skin_max;
    // The skin the recent motion asks for (the current one for a fixed skin).
    let wanted = if adaptive { list.adapted_skin(moved, list.steps_since_build) } else { list.skin };
    let retune =
        adaptive && !fresh && !expired && list.steps_since_build % SKIN_TARGET_STEPS == 0 && wanted < 0.5 * list.skin;
    if fresh || expired || retune {
        list.skin = if !fresh {
            wanted
        } else if adaptive {
            // No motion history: the skin the fastest particle's speed uses up in the target number
            // of steps (a bed imported at rest gets the thin list at once; any skin is correct, the
            // list expires when some particle has moved half of it).
            let dt = clock.as_ref().map_or(0.0, |c| c.dt);
            let vmax = velocities.iter().map(|v| v.linear.length()).fold(0.0, f64::max);
            list.adapted_skin(vmax * dt, 1)
        } else {
            list.skin_max
        };
        build(&bodies, poses, &domain, list, clock.map(|c| stamps(c.step).1));
    }
}

/// Build the neighbour list from scratch (keeping the history of pairs that persist). `live_stamp`:
/// the stamp of history the next force stage reads as live (see [`stamps`]; `None`: the latest
/// stamp in the list).
pub fn build(bodies: &Bodies, poses: &[Pose], domain: &Domain, list: &mut NeighborList, live_stamp: Option<u32>) {
    let n = bodies.len();
    list.dirty = false;
    list.built_near_gap = list.near_gap;
    list.builds += 1;
    list.steps_since_build = 0;
    list.track_normals |= bodies.shape.iter().any(|s| !s.is_sphere());
    list.reference.clear();
    list.reference.reserve_exact(n);
    list.reference.extend(poses.iter().map(|p| p.position.as_vec3().to_array()));
    // Rounding to f32 moves a coordinate by at most |x|·2⁻²⁴; a vector by √3 times the largest.
    let largest = poses.iter().map(|p| p.position.abs().max_element()).fold(0.0, f64::max);
    list.reference_error = 3f64.sqrt() * largest * f64::powi(2.0, -24) * (1.0 + 1e-6);
    if n == 0 {
        list.slots.clear();
        list.warm.clear();
        return;
    }
    let rmax = bodies.max_radius();
    let extra = list.near_gap + list.skin;
    let cell = (2.0 * rmax + extra).max(1e-300);
    let pos = |i: usize| poses[i].position;
    let (zmin, zmax) =
        poses.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.position.z), b.max(p.position.z)));
    let size = domain.size;
    // Cell counts are capped in f64 before any integer cast; the z cells grow when the particles
    // spread over a tall range (one ejected particle must not allocate a huge grid).
    let nx = (size.x / cell).floor().clamp(1.0, 4096.0) as usize;
    let ny = (size.y / cell).floor().clamp(1.0, 4096.0) as usize;
    let zcap = ((4 * n + 64) / (nx * ny)).max(1) as f64;
    let span = (zmax - zmin).max(0.0);
    let nz = ((span / cell).floor() + 1.0).clamp(1.0, zcap) as usize;
    let dims = [nx, ny, nz];
    let csize = DVec3::new(size.x / nx as f64, size.y / ny as f64, (span / nz as f64).max(cell) * (1.0 + 1e-12));
    let cell_of = |p: DVec3| -> [usize; 3] {
        let cx = ((p.x / csize.x).floor() as i64).clamp(0, dims[0] as i64 - 1) as usize;
        let cy = ((p.y / csize.y).floor() as i64).clamp(0, dims[1] as i64 - 1) as usize;
        let cz = (((p.z - zmin) / csize.z).floor() as i64).clamp(0, dims[2] as i64 - 1) as usize;
        [cx, cy, cz]
    };
    let flat = |c: [usize; 3]| (c[2] * dims[1] + c[1]) * dims[0] + c[0];
    let ncell = dims[0] * dims[1] * dims[2];
    // Counting sort of particles into cells.
    let cells: Vec<u32> = poses.iter().map(|p| flat(cell_of(p.position)) as u32).collect();
    let mut start = vec![0u32; ncell + 1];
    for &c in &cells {
        start[c as usize + 1] += 1;
    }
    for k in 0..ncell {
        start[k + 1] += start[k];
    }
    let mut fill = start.clone();
    let mut sorted = vec![0u32; n];
    for (i, &c) in cells.iter().enumerate() {
        sorted[fill[c as usize] as usize] = i as u32;
        fill[c as usize] += 1;
    }
    // Neighbour cell offsets along each axis (wrapped on periodic axes, deduplicated when the grid
    // has fewer than three cells).
    let axis_neighbours = |axis: usize, c: usize| -> CellRow {
        let d = dims[axis] as i64;
        let periodic = axis < 2 && domain.periodic[axis];
        let mut v = CellRow::default();
        for o in -1i64..=1 {
            let k = c as i64 + o;
            let k = if periodic {
                k.rem_euclid(d)
            } else if k < 0 || k >= d {
                continue;
            } else {
                k
            };
            if !v.contains(&(k as usize)) {
                v.push(k as usize);
            }
        }
        v
    };
    let radius = &bodies.radius;
    // Each chunk of particles lists its partners compactly (4 B per pair, and a count per
    // particle); the 40 B slots are written once, into a list of exact size.
    let chunks: Vec<(Vec<u32>, Vec<u32>)> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|chunk| {
            let mut out = Vec::new();
            let mut counts = Vec::with_capacity(CHUNK);
            let mut mine: Vec<u32> = Vec::new();
            for i in chunk * CHUNK..((chunk + 1) * CHUNK).min(n) {
                let pi = pos(i);
                let c = cell_of(pi);
                mine.clear();
                let (nz, ny, nx) = (axis_neighbours(2, c[2]), axis_neighbours(1, c[1]), axis_neighbours(0, c[0]));
                for &cz in nz.as_slice() {
                    for &cy in ny.as_slice() {
                        for &cx in nx.as_slice() {
                            let f = flat([cx, cy, cz]);
                            for &j in &sorted[start[f] as usize..start[f + 1] as usize] {
                                if (j as usize) <= i {
                                    continue;
                                }
                                let range = radius[i] + radius[j as usize] + extra;
                                if domain.min_image(pos(j as usize) - pi).length_squared() < range * range {
                                    mine.push(j);
                                }
                            }
                        }
                    }
                }
                mine.sort_unstable();
                counts.push(mine.len() as u32);
                out.extend_from_slice(&mine);
            }
            (out, counts)
        })
        .collect();
    let total: usize = chunks.iter().map(|c| c.0.len()).sum();
    // Contacts address their slot by u32 (and the contact force stage relies on it being unique).
    assert!(total < u32::MAX as usize, "neighbour list of {total} pairs exceeds u32 indexing");
    // Only history stamped with the previous step is live (the force stage reads all older history,
    // and a fresh slot's, as zero).
    let mut old = std::mem::take(&mut list.slots);
    let latest = live_stamp.or_else(|| old.iter().map(|s| s.stamp).filter(|&s| s != u32::MAX).max());
    let new_pairs = || {
        chunks.iter().enumerate().flat_map(|(c, (js, counts))| {
            let mut at = 0;
            counts.iter().enumerate().flat_map(move |(o, &m)| {
                let i = (c * CHUNK + o) as u32;
                let s = &js[at..at + m as usize];
                at += m as usize;
                s.iter().map(move |&j| (i, j))
            })
        })
    };
    if list.track_normals {
        // Slot memory is carried for every old slot: keep the old list whole until the merge.
        let live: Vec<PairSlot> = match latest {
            Some(m) => old.iter().filter(|s| s.stamp == m).copied().collect(),
            None => Vec::new(),
        };
        let mut slots = Vec::with_capacity(total + total / 32);
        slots.extend(new_pairs().map(|(i, j)| PairSlot { i, j, history: DVec3::ZERO, stamp: u32::MAX }));
        drop(chunks);
        carry_live(&mut slots, &live);
        let old_warm = std::mem::take(&mut list.warm);
        let mut warm = vec![SlotMemory::default(); slots.len()];
        if old_warm.len() == old.len() {
            let mut k = 0;
            for (s, w) in slots.iter().zip(warm.iter_mut()) {
                while k < old.len() && (old[k].i, old[k].j) < (s.i, s.j) {
                    k += 1;
                }
                if k < old.len() && (old[k].i, old[k].j) == (s.i, s.j) {
                    *w = old_warm[k];
                }
            }
        }
        list.warm = warm;
        list.slots = slots;
        return;
    }
    // Spheres: merge in place, so that the old and the new list are never held at once. The live
    // slots are compacted to the front, moved to the top of a buffer of q + L + 1 slots (q pairs
    // new in this list, L live), and the new list is written from the bottom up while the live
    // slots are read ahead of it: the write index stays below the read index (see below).
    match latest {
        Some(m) => old.retain(|s| s.stamp == m),
        None => old.clear(),
    }
    let live = old.len();
    if live == 0 {
        // No history to carry (a bed's first list, a pour before its first contact): each chunk's
        // slots are written side by side, into the old list's memory where it is large enough
        // (fresh memory costs page faults; a new list's is first touched by the workers).
        let mut slots = old;
        slots.clear();
        slots.reserve_exact(total);
        {
            let mut rest = &mut slots.spare_capacity_mut()[..total];
            let mut parts = Vec::with_capacity(chunks.len());
            for (c, (js, _)) in chunks.iter().enumerate() {
                let (head, tail) = rest.split_at_mut(js.len());
                parts.push((c, head));
                rest = tail;
            }
            parts.into_par_iter().for_each(|(c, out)| {
                let (js, counts) = &chunks[c];
                let mut k = 0;
                for (o, &m) in counts.iter().enumerate() {
                    let i = (c * CHUNK + o) as u32;
                    for _ in 0..m {
                        out[k].write(PairSlot { i, j: js[k], history: DVec3::ZERO, stamp: u32::MAX });
                        k += 1;
                    }
                }
            });
        }
        // SAFETY: the chunks' parts cover the first `total` entries, and every entry of each part
        // was written above (a chunk's counts sum to the length of its partner list).
        unsafe { slots.set_len(total) };
        drop(chunks);
        list.warm.clear();
        list.slots = slots;
        return;
    }
    let persisting = {
        let (mut r, mut p) = (0, 0);
        for key in new_pairs() {
            while r < live && (old[r].i, old[r].j) < key {
                r += 1;
            }
            if r < live && (old[r].i, old[r].j) == key {
                p += 1;
            }
        }
        p
    };
    let cap = (total - persisting) + live + 1;
    old.reserve_exact(cap - live);
    old.resize(cap, PairSlot::default());
    old.copy_within(0..live, cap - live);
    let (mut r, mut k) = (cap - live, 0);
    for (i, j) in new_pairs() {
        while r < cap && (old[r].i, old[r].j) < (i, j) {
            r += 1;
        }
        let mut slot = PairSlot { i, j, history: DVec3::ZERO, stamp: u32::MAX };
        if r < cap && (old[r].i, old[r].j) == (i, j) {
            (slot.history, slot.stamp) = (old[r].history, old[r].stamp);
        }
        // New pairs written so far: k = p< + q< (persisting and new keys below (i, j)); live slots
        // consumed: r − (cap − L) ≥ p< + d< (d: live pairs no longer listed). So
        // r − k ≥ q + 1 + d< − q< ≥ 1: the write never reaches a slot not yet read.
        assert!(k < r || r == cap, "in-place neighbour merge overtook its input");
        old[k] = slot;
        k += 1;
    }
    drop(chunks);
    old.truncate(total);
    if old.capacity() > total + total / 8 + 64 {
        old.shrink_to(total + total / 32);
    }
    list.warm.clear();
    list.slots = old;
}

/// The distinct neighbouring cells of a cell along one axis (at most three).
#[derive(Default)]
struct CellRow {
    cells: [usize; 3],
    len: usize,
}

impl CellRow {
    fn contains(&self, c: &usize) -> bool {
        self.as_slice().contains(c)
    }

    fn push(&mut self, c: usize) {
        self.cells[self.len] = c;
        self.len += 1;
    }

    fn as_slice(&self) -> &[usize] {
        &self.cells[..self.len]
    }
}

/// Carry the tangential history of `live` slots into `slots` (both sorted by (i, j)).
fn carry_live(slots: &mut [PairSlot], live: &[PairSlot]) {
    crate::contacts::carry_over(
        slots,
        live,
        |s| (s.i, s.j),
        |s, o| {
            s.history = o.history;
            s.stamp = o.stamp;
        },
    );
}

//! Narrowphase: exact geometry of every candidate pair within the recorded range, and of every
//! particle near a wall. Writes [`ContactList`] and [`WallContactList`].

use bevy_ecs::prelude::*;
use glam::DVec3;
use rayon::prelude::*;

use crate::bodies::Bodies;
use crate::broadphase::NeighborList;
use crate::contacts::{Contact, ContactList, WallContact, WallContactList, SLOT_CHUNK};
use crate::shape::Shape;
use crate::walls::{Domain, Wall};

/// Geometry of a pair of surfaces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairGeometry {
    pub normal: DVec3,
    pub gap: f64,
    pub lever_i: DVec3,
    pub r_eff: f64,
    pub relative_curvature: [f64; 2],
}

/// Sphere–sphere geometry for radii `ri`, `rj` and branch vector `branch` = x_j − x_i.
#[inline]
pub fn sphere_sphere(ri: f64, rj: f64, branch: DVec3) -> PairGeometry {
    let dist = branch.length();
    let normal = if dist > 0.0 { branch / dist } else { DVec3::Z };
    let gap = dist - ri - rj;
    let r_eff = ri * rj / (ri + rj);
    let k = 1.0 / r_eff;
    PairGeometry { normal, gap, lever_i: (ri + 0.5 * gap) * normal, r_eff, relative_curvature: [k, k] }
}

/// Sphere–plane geometry for a sphere of radius `r` at `x`.
#[inline]
pub fn sphere_wall(r: f64, x: DVec3, wall: &Wall) -> PairGeometry {
    let dist = wall.distance(x);
    let normal = -wall.normal;
    let gap = dist - r;
    PairGeometry { normal, gap, lever_i: (r + 0.5 * gap) * normal, r_eff: r, relative_curvature: [1.0 / r, 1.0 / r] }
}

/// Geometry of bodies i and j; `None` if the pair's shapes have no contact model yet.
#[inline]
pub fn pair_geometry(si: &Shape, sj: &Shape, branch: DVec3) -> Option<PairGeometry> {
    match (si, sj) {
        (Shape::Sphere { radius: ri }, Shape::Sphere { radius: rj }) => Some(sphere_sphere(*ri, *rj, branch)),
        _ => None,
    }
}

fn unsupported(si: &Shape, sj: &Shape) -> ! {
    panic!("no contact model for the pair {si:?} / {sj:?} (ellipsoid contacts are not implemented yet; scenarios are checked for this before they run)")
}

/// Compute the contact list from the neighbour list.
pub fn narrowphase(
    bodies: Res<Bodies>,
    domain: Res<Domain>,
    list: Res<NeighborList>,
    mut contacts: ResMut<ContactList>,
    mut wall_contacts: ResMut<WallContactList>,
) {
    let contacts = contacts.bypass_change_detection();
    let near = list.near_gap;
    let pos = &bodies.position;
    let shape = &bodies.shape;
    // Fixed chunks of slots, filled in parallel, each into its own vector (no copies, slot order).
    let slots = &list.slots;
    let radius = &bodies.radius;
    // A pair is recorded when its bounding spheres are closer than the recorded gap (exact for
    // spheres).
    let branch_if_near = |k: usize| -> Option<DVec3> {
        let s = &slots[k];
        let (i, j) = (s.i as usize, s.j as usize);
        let branch = domain.min_image(pos[j] - pos[i]);
        let reach = radius[i] + radius[j] + near;
        (branch.length_squared() < reach * reach).then_some(branch)
    };
    let record = |k: usize, branch: DVec3| -> Contact {
        let s = &slots[k];
        let (i, j) = (s.i as usize, s.j as usize);
        let g = pair_geometry(&shape[i], &shape[j], branch).unwrap_or_else(|| unsupported(&shape[i], &shape[j]));
        Contact {
            i: s.i,
            j: s.j,
            slot: k as u32, // < u32::MAX: the broadphase refuses larger lists
            branch,
            normal: g.normal,
            gap: g.gap,
            lever_i: g.lever_i,
            r_eff: g.r_eff,
            relative_curvature: g.relative_curvature,
            normal_force: 0.0,
        }
    };
    // Walls first (sequential, O(N)), so the parallel pair loop below follows straight on into the
    // parallel force loop. History is kept by merging with last step's sorted list.
    let wall_contacts = wall_contacts.bypass_change_detection();
    let old = std::mem::take(&mut wall_contacts.contacts);
    let mut new: Vec<WallContact> = Vec::with_capacity(old.len() + 16);
    for i in 0..bodies.len() {
        let x = pos[i];
        let r = bodies.radius[i];
        for (w, wall) in domain.walls.iter().enumerate() {
            // Bounding-sphere reject.
            if wall.distance(x) - r >= near.max(0.0) {
                continue;
            }
            let g = match shape[i] {
                Shape::Sphere { radius } => sphere_wall(radius, x, wall),
                _ => unsupported(&shape[i], &shape[i]),
            };
            if g.gap >= near && g.gap >= 0.0 {
                continue;
            }
            new.push(WallContact {
                particle: i as u32,
                wall: w as u16,
                normal: g.normal,
                gap: g.gap,
                lever: g.lever_i,
                r_eff: g.r_eff,
                ..Default::default()
            });
        }
    }
    crate::contacts::carry_over(&mut new, &old, |c| (c.particle, c.wall), |c, o| c.history = o.history);
    wall_contacts.contacts = new;

    let nchunks = slots.len().div_ceil(SLOT_CHUNK);
    contacts.chunks.resize_with(nchunks, Vec::new);
    contacts.chunks.par_iter_mut().enumerate().for_each(|(c, out)| {
        out.clear();
        for k in c * SLOT_CHUNK..((c + 1) * SLOT_CHUNK).min(slots.len()) {
            if let Some(branch) = branch_if_near(k) {
                out.push(record(k, branch));
            }
        }
    });
}

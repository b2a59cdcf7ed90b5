//! The radical (Laguerre) Voronoi tessellation of a bed of spheres, for the Voronoi-cone gas-gap
//! model's faces (PHYSICS.md §3).
//!
//! The cone model sends heat between two particles through the double cone on their shared
//! Voronoi face. Its usual closure gives every pair the *mean* face radius 0.56 R̄ (1 − ε)^{−1/3}
//! (Yang, Zou & Yu, PRE 65 (2002) 041302) and leaves open which pairs have a face at all: a cut-off
//! gap decides. The tessellation of the actual packing answers both: a pair exchanges heat through
//! the gas if and only if its cells share a face, and the cone's base is the circle of that face's
//! area. The radical tessellation (power diagram) puts the face of two spheres of radii R₁, R₂ in
//! their radical plane, at D₁ = (R₁² − R₂² + d²)/(2d) from centre 1 — the plane the cone
//! construction already uses — and its cells tile the box exactly.
//!
//! Computed by voro++ (C. H. Rycroft, Chaos 19 (2009) 041111) through the `voro_rs` binding, with
//! the box's periodic axes periodic and the floor and the top as plane walls (faces on the walls
//! are dropped). Spheres only: ellipsoid beds need the navigation-map tessellation of the true
//! surfaces, which a radical tessellation of equivalent spheres does not approximate near contacts.

use std::collections::HashMap;

use glam::DVec3;
use rayon::prelude::*;
use voro_rs::prelude::*;

use crate::walls::Domain;

/// The shared faces of a tessellated bed: area [m²] per unordered pair (i < j) of particle indices.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Faces {
    pub area: HashMap<(u32, u32), f64>,
    /// Sum of the cell volumes [m³] (the box's volume when every particle got a cell).
    pub cell_volume: f64,
    /// Particles that got no cell (outside the box, or swallowed by overlapping neighbours).
    pub missing_cells: usize,
}

impl Faces {
    /// Face area [m²] of the pair (i, j), 0 if their cells do not touch.
    pub fn area(&self, i: u32, j: u32) -> f64 {
        let k = if i < j { (i, j) } else { (j, i) };
        self.area.get(&k).copied().unwrap_or(0.0)
    }

    /// Radius [m] of the circle with the face's area, √(A/π), 0 if there is no face.
    pub fn face_radius(&self, i: u32, j: u32) -> f64 {
        (self.area(i, j) / std::f64::consts::PI).sqrt()
    }

    /// The pairs (i < j) with a face, sorted (a deterministic order for the links).
    pub fn pairs(&self) -> Vec<((u32, u32), f64)> {
        let mut v: Vec<_> = self.area.iter().map(|(k, a)| (*k, *a)).collect();
        v.sort_by_key(|x| x.0);
        v
    }
}

/// One computed cell: the particle, its volume and its faces (neighbour id, area).
struct Cell {
    id: i32,
    volume: f64,
    faces: Vec<(i32, f64)>,
}

/// Radical tessellation of spheres at `centres` [m] with `radii` [m] in `domain` (periodic along
/// its periodic axes; along z from the lowest sphere bottom to the highest top, or the box if it
/// is larger). Each face's area is the mean of its two sides (they agree to round-off).
pub fn radical_faces(centres: &[DVec3], radii: &[f64], domain: &Domain) -> Faces {
    let n = centres.len();
    if n == 0 {
        return Faces::default();
    }
    let z_lo = centres.iter().zip(radii).map(|(c, r)| c.z - r).fold(0.0f64, f64::min);
    let z_hi = centres.iter().zip(radii).map(|(c, r)| c.z + r).fold(domain.size.z, f64::max);
    let lo = [0.0, 0.0, z_lo];
    let hi = [domain.size.x, domain.size.y, z_hi];
    // About five particles per block (voro++'s recommendation), blocks as cubic as the box allows.
    let vol = (hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]);
    let edge = (vol * 5.0 / n as f64).cbrt();
    let blocks = |a: usize| (((hi[a] - lo[a]) / edge).round() as i32).max(1);
    let periodic = [domain.periodic[0], domain.periodic[1], false];
    // Inserted in an order of the positions alone, so that the same bed numbered differently (an
    // exported and imported packing) gets the same cells to the last bit: voro++'s results depend
    // on the order particles sit in its blocks where faces are nearly degenerate.
    let wrapped: Vec<DVec3> = centres.iter().map(|c| domain.wrap(*c)).collect();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| {
        let (p, q) = (wrapped[a], wrapped[b]);
        p.z.total_cmp(&q.z).then(p.y.total_cmp(&q.y)).then(p.x.total_cmp(&q.x)).then(radii[a].total_cmp(&radii[b]))
    });
    let blocks = [blocks(0), blocks(1), blocks(2)];
    // The cells are computed in parallel: every worker fills its own container with the whole bed
    // (the same particles in the same order, so the same cells to the last bit) and computes the
    // cells of one contiguous stretch of voro++'s loop; the stretches are then merged in loop
    // order, so the sums below are those of one sequential loop, whatever the number of workers.
    let workers = if n < 4096 { 1 } else { rayon::current_num_threads().clamp(1, 64) };
    let stretches: Vec<Vec<Cell>> = (0..workers)
        .into_par_iter()
        .map(|w| {
            let mut con = ContainerRad::new(lo, hi, blocks, periodic);
            for &i in &order {
                let p = wrapped[i];
                con.put(i as i32, [p.x, p.y, p.z], radii[i]);
            }
            let (from, to) = (w * n / workers, (w + 1) * n / workers);
            let mut out = Vec::with_capacity(to - from);
            let mut lp = LoopAll::of_container_rad(&mut con);
            let mut k = 0usize;
            if lp.start() {
                loop {
                    if k >= from && k < to {
                        let id = lp.particle_id();
                        let cell: Option<VoroCellNbr> = con.compute_cell(&mut lp);
                        if let Some(mut c) = cell {
                            let faces: Vec<(i32, f64)> = c.neighbors().into_iter().zip(c.face_areas()).collect();
                            out.push(Cell { id, volume: c.volume(), faces });
                        }
                    }
                    k += 1;
                    if k >= to || !lp.inc() {
                        break;
                    }
                }
            }
            out
        })
        .collect();
    let mut twice: HashMap<(u32, u32), f64> = HashMap::new();
    let mut faces = Faces::default();
    let mut seen = vec![false; n];
    for c in stretches.into_iter().flatten() {
        let id = c.id;
        if let Some(s) = seen.get_mut(id as usize) {
            *s = true;
        }
        faces.cell_volume += c.volume;
        for (j, a) in c.faces {
            // Negative ids are the walls; a cell touching its own periodic image is not a pair.
            if j < 0 || j == id || a <= 0.0 {
                continue;
            }
            let (i, j) = (id as u32, j as u32);
            let k = if i < j { (i, j) } else { (j, i) };
            *twice.entry(k).or_default() += a;
        }
    }
    faces.missing_cells = seen.iter().filter(|s| !**s).count();
    faces.area = twice.into_iter().map(|(k, a)| (k, 0.5 * a)).collect();
    faces
}

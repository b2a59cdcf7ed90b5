//! Building a bed: seeded random insertion without overlap, import and export of sphere packings
//! (`id x y z radius`), and bed statistics (packing fraction in the central region, coordination
//! number).

use std::io::Write;
use std::path::Path;

use anyhow::{bail, Context, Result};
use bevy_ecs::world::World;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

use thermobed_systems::bodies::{spawn_particle, Bodies};
use thermobed_systems::components::*;
use thermobed_systems::contacts::ContactList;
use thermobed_systems::prelude::{DQuat, DVec3};
use thermobed_systems::walls::Domain;

use crate::scenario::{ParticleSet, Region, Scenario, ShapeSpec};

/// The shape of a particle set.
pub fn shape_of(spec: &ShapeSpec) -> Shape {
    match *spec {
        ShapeSpec::Sphere { radius } => Shape::Sphere { radius },
    }
}

fn material_index(s: &Scenario, name: &str) -> u16 {
    s.materials.iter().position(|m| m.name == name).unwrap_or(0) as u16
}

/// Insert the scenario's particle sets at random positions in `region` with no overlap (random
/// sequential addition, largest particles first), every particle entirely inside the region.
/// Returns the number inserted; an error if the region is too full.
pub fn insert_random(
    world: &mut World,
    s: &Scenario,
    sets: &[ParticleSet],
    region: &Region,
    velocity: DVec3,
    seed: u64,
) -> Result<usize> {
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let domain = world.resource::<Domain>().clone();
    let total: usize = sets.iter().fold(0usize, |a, p| a.saturating_add(p.count));
    if total > 100_000_000 {
        bail!("Pack: {total} particles is more than this build inserts in one phase (10^8)");
    }
    let mut todo: Vec<(usize, Shape)> = Vec::with_capacity(total);
    for (k, p) in sets.iter().enumerate() {
        let shape = shape_of(&p.shape);
        todo.extend(std::iter::repeat_n((k, shape), p.count));
    }
    todo.shuffle(&mut rng);
    todo.sort_by(|a, b| b.1.bounding_radius().total_cmp(&a.1.bounding_radius()));
    let rmax = todo.iter().map(|t| t.1.bounding_radius()).fold(0.0, f64::max);
    let lo = DVec3::from_array(region.min);
    let hi = DVec3::from_array(region.max);
    // Uniform grid over the region for the overlap test; it wraps along a periodic axis that the
    // region spans completely, and other periodic seams get a brute-force image check.
    let len = hi - lo;
    // Cells of one largest diameter, grown when the region is large for the particle count (at most
    // about 8 cells per particle).
    let cell = (2.0 * rmax).max((len.x * len.y * len.z / (8.0 * total.max(1) as f64)).cbrt());
    let full = |a: usize| a < 2 && domain.periodic[a] && len[a] >= domain.size[a] * (1.0 - 1e-12);
    // A periodic seam matters only when the region reaches within two radii of both ends.
    let seam =
        |a: usize| a < 2 && domain.periodic[a] && !full(a) && lo[a] < 2.0 * rmax && hi[a] > domain.size[a] - 2.0 * rmax;
    let n_of = |a: usize| ((len[a] / cell).floor() as usize).max(1);
    let (nx, ny, nz) = (n_of(0), n_of(1), n_of(2));
    if nx.saturating_mul(ny).saturating_mul(nz) > 200_000_000 {
        bail!("Pack.region: too large for the particle size ({nx}×{ny}×{nz} cells)");
    }
    let csize = DVec3::new(len.x / nx as f64, len.y / ny as f64, len.z / nz as f64);
    let mut grid: Vec<Vec<(DVec3, f64)>> = vec![Vec::new(); nx * ny * nz];
    let cell_of = |p: DVec3| -> [usize; 3] {
        let c = ((p - lo) / csize).floor();
        [(c.x.max(0.0) as usize).min(nx - 1), (c.y.max(0.0) as usize).min(ny - 1), (c.z.max(0.0) as usize).min(nz - 1)]
    };
    let neighbours = |a: usize, c: usize, n: usize| -> Vec<usize> {
        let mut v = Vec::with_capacity(3);
        for o in -1i64..=1 {
            let k = c as i64 + o;
            let k = if full(a) {
                k.rem_euclid(n as i64)
            } else if k < 0 || k >= n as i64 {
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
    let any_seam = seam(0) || seam(1);
    let mut placed = 0;
    let mut placements = Vec::with_capacity(todo.len());
    for (k, shape) in todo {
        let r = shape.bounding_radius();
        // Inside the region, except along a periodic axis it spans: particles may straddle the seam.
        let inset = DVec3::new(if full(0) { 0.0 } else { r }, if full(1) { 0.0 } else { r }, r);
        let (a, b) = (lo + inset, hi - inset);
        if a.cmpgt(b).any() {
            bail!("Pack.region: smaller than a particle of particles[{k}] (radius {r} m)");
        }
        let mut ok = None;
        for _ in 0..20_000 {
            let p = DVec3::new(rng.random_range(a.x..=b.x), rng.random_range(a.y..=b.y), rng.random_range(a.z..=b.z));
            let c = cell_of(p);
            let mut free = true;
            'search: for &z in &neighbours(2, c[2], nz) {
                for &y in &neighbours(1, c[1], ny) {
                    for &x in &neighbours(0, c[0], nx) {
                        for (q, rq) in &grid[(z * ny + y) * nx + x] {
                            if domain.min_image(*q - p).length() < r + rq {
                                free = false;
                                break 'search;
                            }
                        }
                    }
                }
            }
            if free && any_seam {
                free = !grid.iter().flatten().any(|(q, rq)| domain.min_image(*q - p).length() < r + rq);
            }
            if free {
                ok = Some(p);
                break;
            }
        }
        let Some(p) = ok else {
            bail!(
                "Pack: could only insert {placed} of the particles without overlap in the region; \
                 enlarge Pack.region or reduce the particle counts (random insertion jams near a volume fraction of 0.35)"
            );
        };
        let c = cell_of(p);
        grid[(c[2] * ny + c[1]) * nx + c[0]].push((p, r));
        placements.push((c, k, shape, p));
        placed += 1;
    }
    // Spawn in cell order (z, then y, then x) so that particles close in space are close in
    // memory: the pair loops then touch fewer cache lines.
    placements.sort_by_key(|(c, ..)| (c[2], c[1], c[0]));
    for (_, k, shape, p) in placements {
        let set = &sets[k];
        let mat = material_index(s, &set.material);
        let density = s.materials[mat as usize].density;
        let orientation = DQuat::IDENTITY;
        spawn_particle(
            world,
            shape,
            Pose { position: domain.wrap(p), orientation },
            Velocity { linear: velocity, angular: DVec3::ZERO },
            mat,
            density,
            set.temperature,
        );
    }
    Ok(placed)
}

/// One row of a packing table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PackingRow {
    pub id: i64,
    pub position: DVec3,
    pub radius: f64,
}

/// Read a packing table `id x y z radius` (whitespace or commas). Lines that do not start with
/// five numbers are skipped (headers, LIGGGHTS/LAMMPS dump items), and so are `#` comments. A header naming the columns —
/// `ITEM: ATOMS id type x y z radius` in a dump, or a line like `id,x,y,z,radius` — sets which
/// columns are read (`diameter` is accepted in place of `radius`). A file with several snapshots, a
/// repeated id or a bad radius is an error.
pub fn read_packing(path: &Path) -> Result<Vec<PackingRow>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read packing file {}", path.display()))?;
    let mut rows = Vec::new();
    // Column of id, x, y, z, radius; and whether the size column is a diameter.
    let mut cols = [0usize, 1, 2, 3, 4];
    let mut diameter = false;
    let mut timesteps = 0;
    for (ln, line) in text.lines().enumerate() {
        if line.trim_start().starts_with('#') {
            continue; // comment (our own export writes one)
        }
        let f: Vec<&str> = line.split(|c: char| c == ',' || c.is_whitespace()).filter(|t| !t.is_empty()).collect();
        if line.trim_start().starts_with("ITEM: TIMESTEP") {
            timesteps += 1;
            if timesteps > 1 {
                bail!(
                    "{}:{}: the file holds more than one snapshot; keep only the one to import",
                    path.display(),
                    ln + 1
                );
            }
            continue;
        }
        let names: Vec<String> = if line.trim_start().starts_with("ITEM: ATOMS") {
            f[2..].iter().map(|t| t.to_ascii_lowercase()).collect()
        } else if !f.is_empty()
            && f.iter().all(|t| t.parse::<f64>().is_err())
            && f.iter().any(|t| t.eq_ignore_ascii_case("x"))
        {
            f.iter().map(|t| t.to_ascii_lowercase()).collect()
        } else {
            Vec::new()
        };
        if !names.is_empty() {
            let find = |want: &[&str]| names.iter().position(|n| want.contains(&n.as_str()));
            let size = find(&["radius"]).or_else(|| find(&["diameter"]));
            match (find(&["id"]), find(&["x", "xu"]), find(&["y", "yu"]), find(&["z", "zu"]), size) {
                (Some(i), Some(x), Some(y), Some(z), Some(r)) => {
                    cols = [i, x, y, z, r];
                    diameter = find(&["radius"]).is_none();
                }
                _ => bail!(
                    "{}:{}: the header names columns `{}`, but id, x, y, z and radius (or diameter) are needed",
                    path.display(),
                    ln + 1,
                    names.join(" ")
                ),
            }
            continue;
        }
        let need = cols.iter().copied().max().unwrap_or(4) + 1;
        if f.len() < need.max(5) {
            continue;
        }
        let nums: Option<Vec<f64>> = cols.iter().map(|&c| f[c].parse::<f64>().ok()).collect();
        let Some(mut v) = nums else { continue };
        if !v.iter().all(|x| x.is_finite()) {
            bail!("{}:{}: non-finite value in packing row", path.display(), ln + 1);
        }
        if diameter {
            v[4] *= 0.5;
        }
        if v[4] <= 0.0 {
            bail!("{}:{}: radius must be positive, got {}", path.display(), ln + 1, v[4]);
        }
        rows.push(PackingRow { id: v[0] as i64, position: DVec3::new(v[1], v[2], v[3]), radius: v[4] });
    }
    if rows.is_empty() {
        bail!("{}: no particle rows found (expected lines `id x y z radius`)", path.display());
    }
    let mut ids: Vec<i64> = rows.iter().map(|r| r.id).collect();
    ids.sort_unstable();
    if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
        bail!("{}: particle id {} appears twice (several snapshots, or a merged file?)", path.display(), w[0]);
    }
    Ok(rows)
}

/// Spawn the spheres of a packing table; positions are wrapped into the periodic box. Errors if a
/// particle lies outside the box along a walled axis.
pub fn import_packing(
    world: &mut World,
    rows: &[PackingRow],
    material: u16,
    density: f64,
    temperature: f64,
    file: &Path,
) -> Result<()> {
    let domain = world.resource::<Domain>().clone();
    // Spawn in spatial order (cells of two largest diameters, z then y then x) so that neighbours are close
    // in memory; particle ids are renumbered in that order.
    let cell = 2.0 * 2.0 * rows.iter().map(|r| r.radius).fold(0.0, f64::max);
    let key = |r: &PackingRow| {
        let p = domain.wrap(r.position);
        ((p.z / cell).floor() as i64, (p.y / cell).floor() as i64, (p.x / cell).floor() as i64)
    };
    let mut order: Vec<&PackingRow> = rows.iter().collect();
    order.sort_by_key(|r| key(r));
    for r in order {
        for w in &domain.walls {
            if w.distance(r.position) < 0.0 {
                bail!(
                    "{}: particle {} at {:?} lies outside the box (behind a wall)",
                    file.display(),
                    r.id,
                    r.position.to_array()
                );
            }
        }
        spawn_particle(
            world,
            Shape::Sphere { radius: r.radius },
            Pose { position: domain.wrap(r.position), orientation: DQuat::IDENTITY },
            Velocity::default(),
            material,
            density,
            temperature,
        );
    }
    Ok(())
}

/// Write the packing as `id x y z radius` (sphere radius, or the equivalent-volume radius of other
/// shapes), ids from 1 in index order.
pub fn export_packing(world: &mut World, path: &Path) -> Result<()> {
    let mut rows: Vec<(u32, DVec3, f64)> = world
        .query::<(&ParticleIndex, &Pose, &Shape)>()
        .iter(world)
        .map(|(i, p, s)| (i.0, p.position, s.equivalent_radius()))
        .collect();
    rows.sort_by_key(|r| r.0);
    let mut out = String::with_capacity(rows.len() * 80);
    out += "# thermobed packing: id x y z radius [m]\n";
    for (i, p, r) in rows {
        out += &format!("{} {:.16e} {:.16e} {:.16e} {:.16e}\n", i + 1, p.x, p.y, p.z, r);
    }
    let tmp = path.with_extension("tmp");
    let mut f = std::fs::File::create(&tmp).with_context(|| format!("cannot write {}", tmp.display()))?;
    f.write_all(out.as_bytes())?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// Packing statistics of a bed.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct PackingStats {
    /// Solid volume fraction in the central region [-].
    pub packing_fraction: f64,
    /// Mean number of particle–particle contacts of particles whose centres are in the central region.
    pub coordination_number: f64,
    /// The central region's height range [m].
    pub region_z: [f64; 2],
    /// How the region was chosen: "central" (3 mean diameters from floor and free surface) or
    /// "whole bed" (shallow bed, 1 diameter margins).
    pub region_kind: String,
    /// Particles with centres in the region.
    pub region_particles: usize,
    /// Largest overlap over the smaller radius of the pair.
    pub max_overlap_ratio: f64,
    /// Height of the free surface (99th percentile of particle tops) [m].
    pub bed_height: f64,
}

/// Volume of a sphere (centre height z, radius r) between heights a and b [m³].
fn sphere_slab_volume(z: f64, r: f64, a: f64, b: f64) -> f64 {
    let lo = (a - z).max(-r);
    let hi = (b - z).min(r);
    if hi <= lo {
        return 0.0;
    }
    let prim = |s: f64| r * r * s - s * s * s / 3.0;
    std::f64::consts::PI * (prim(hi) - prim(lo))
}

/// Packing fraction and coordination number away from the floor and the free surface. Needs the
/// contact list of the current state (run at least one step after the last change).
pub fn packing_stats(world: &mut World) -> PackingStats {
    let bodies = world.resource::<Bodies>().clone();
    let domain = world.resource::<Domain>().clone();
    let contacts = world.resource::<ContactList>();
    let n = bodies.len();
    if n == 0 {
        return PackingStats::default();
    }
    let dmean = 2.0 * bodies.shape.iter().map(|s| s.equivalent_radius()).sum::<f64>() / n as f64;
    let mut tops: Vec<f64> = (0..n).map(|i| bodies.position[i].z + bodies.radius[i]).collect();
    tops.sort_by(f64::total_cmp);
    let surface = tops[((n as f64 * 0.99) as usize).min(n - 1)];
    let floor = 0.0;
    let (mut a, mut b, mut kind) = (floor + 3.0 * dmean, surface - 3.0 * dmean, "central");
    if b - a < 2.0 * dmean {
        a = floor + dmean;
        b = surface - dmean;
        kind = "whole bed";
    }
    if b <= a {
        a = floor;
        b = surface;
    }
    // Lateral margins along walled axes (3 diameters), by centre count there.
    // Lateral margins along walled axes: 3 diameters, 1 in narrow boxes (by centre count there).
    let margin: [f64; 2] = std::array::from_fn(|k| {
        let l = domain.size[k];
        if domain.periodic[k] {
            0.0
        } else if l > 12.0 * dmean {
            3.0 * dmean
        } else {
            dmean.min(0.25 * l)
        }
    });
    if margin.iter().zip(0..2).any(|(m, k)| !domain.periodic[k] && *m < 3.0 * dmean) {
        kind = "narrow box";
    }
    let lateral_ok = |p: DVec3| -> bool { (0..2).all(|k| p[k] > margin[k] && p[k] < domain.size[k] - margin[k]) };
    let mut area = 1.0;
    for k in 0..2 {
        area *= domain.size[k] - 2.0 * margin[k];
    }
    let mut solid = 0.0;
    let mut in_region = vec![false; n];
    let mut count = 0;
    for i in 0..n {
        let p = bodies.position[i];
        if !lateral_ok(p) {
            continue;
        }
        let r = bodies.shape[i].equivalent_radius();
        solid += sphere_slab_volume(p.z, r, a, b);
        if p.z >= a && p.z <= b {
            in_region[i] = true;
            count += 1;
        }
    }
    let mut coord = 0usize;
    let mut max_ratio: f64 = 0.0;
    for c in contacts.iter() {
        if c.touching() {
            coord += in_region[c.i as usize] as usize + in_region[c.j as usize] as usize;
            let r = bodies.radius[c.i as usize].min(bodies.radius[c.j as usize]);
            max_ratio = max_ratio.max(c.overlap() / r);
        }
    }
    PackingStats {
        packing_fraction: if area > 0.0 { solid / (area * (b - a)) } else { 0.0 },
        coordination_number: if count > 0 { coord as f64 / count as f64 } else { 0.0 },
        region_z: [a, b],
        region_kind: kind.to_string(),
        region_particles: count,
        max_overlap_ratio: max_ratio,
        bed_height: surface,
    }
}

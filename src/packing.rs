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
use rayon::prelude::*;

use thermobed_systems::bodies::{spawn_particle, spawn_particles, Bodies, NewParticle};
use thermobed_systems::components::*;
use thermobed_systems::contacts::ContactList;
use thermobed_systems::prelude::{DQuat, DVec3};
use thermobed_systems::shape::Shape;
use thermobed_systems::walls::Domain;

use crate::scenario::{ParticleSet, Region, Scenario, ShapeSpec};

/// The shape of a particle set.
pub fn shape_of(spec: &ShapeSpec) -> Shape {
    spec.shape()
}

/// `shape` with every length multiplied by `f`.
fn scaled(shape: Shape, f: f64) -> Shape {
    if f == 1.0 {
        return shape;
    }
    shape.scaled(f)
}

/// A uniformly distributed random rotation (Shoemake's method).
pub fn random_rotation(rng: &mut impl Rng) -> DQuat {
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    let tau = std::f64::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    DQuat::from_xyzw(a * (tau * u2).sin(), a * (tau * u2).cos(), b * (tau * u3).sin(), b * (tau * u3).cos()).normalize()
}

/// Whether two particles overlap (or come closer than `margin` [m]): exact for every shape pair.
fn too_close(si: &Shape, qi: DQuat, sj: &Shape, qj: DQuat, branch: DVec3, margin: f64) -> bool {
    let reach = si.bounding_radius() + sj.bounding_radius() + margin;
    if branch.length_squared() >= reach * reach {
        return false;
    }
    if si.is_sphere() && sj.is_sphere() {
        return true;
    }
    thermobed_systems::narrowphase::pair_geometry(si, sj, qi, qj, branch, None, margin, f64::INFINITY).is_some()
}

fn material_index(s: &Scenario, name: &str) -> u16 {
    s.materials.iter().position(|m| m.name == name).unwrap_or(0) as u16
}

/// Draw every particle's size factor, set by set, as `insert_random` does with `rng`.
fn draw_sizes(sets: &[ParticleSet], rng: &mut Pcg64Mcg, mut f: impl FnMut(usize, f64)) {
    for (k, p) in sets.iter().enumerate() {
        for _ in 0..p.count {
            // Mono draws nothing, so beds without a distribution keep their random stream.
            let x = if p.size == crate::scenario::SizeDistribution::Mono {
                1.0
            } else {
                p.size.draw(rng.random(), rng.random())
            };
            f(k, x);
        }
    }
}

/// The smallest and the largest size factor `insert_random` draws for each set with `seed`
/// (`None` for a set of no particles).
pub fn drawn_size_range(sets: &[ParticleSet], seed: u64) -> Vec<Option<(f64, f64)>> {
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let mut out = vec![None; sets.len()];
    draw_sizes(sets, &mut rng, |k, x| {
        let r: &mut Option<(f64, f64)> = &mut out[k];
        *r = Some(r.map_or((x, x), |(a, b)| (a.min(x), b.max(x))));
    });
    out
}

/// Spawn one particle of set `k` scaled by `f` at `position` at rest: for probing the time step
/// of a bed without building it.
pub fn spawn_probe(world: &mut World, s: &Scenario, k: usize, f: f64, position: DVec3) {
    let set = &s.particles[k];
    let mat = material_index(s, &set.material);
    spawn_particle(
        world,
        scaled(shape_of(&set.shape), f),
        Pose { position, orientation: DQuat::IDENTITY },
        Velocity { linear: DVec3::ZERO, angular: DVec3::ZERO },
        mat,
        s.materials[mat as usize].density,
        set.temperature,
    );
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
    draw_sizes(sets, &mut rng, |k, f| todo.push((k, scaled(shape_of(&sets[k].shape), f))));
    let orientation_of = |k: usize, rng: &mut Pcg64Mcg| -> DQuat {
        match sets[k].orientation {
            _ if sets[k].shape.shape().is_sphere() => DQuat::IDENTITY,
            crate::scenario::OrientationSpec::Random => random_rotation(rng),
            crate::scenario::OrientationSpec::Quaternion([w, x, y, z]) => DQuat::from_xyzw(x, y, z, w).normalize(),
        }
    };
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
    let mut grid: Vec<Vec<(DVec3, Shape, DQuat)>> = vec![Vec::new(); nx * ny * nz];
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
        // Non-spherical particles are kept a little apart at insertion (0.1% of the bounding radius)
        // so that none starts in contact.
        let margin = if shape.is_sphere() { 0.0 } else { 1e-3 * r };
        for _ in 0..20_000 {
            let p = DVec3::new(rng.random_range(a.x..=b.x), rng.random_range(a.y..=b.y), rng.random_range(a.z..=b.z));
            let q = orientation_of(k, &mut rng);
            let c = cell_of(p);
            let mut free = true;
            'search: for &z in &neighbours(2, c[2], nz) {
                for &y in &neighbours(1, c[1], ny) {
                    for &x in &neighbours(0, c[0], nx) {
                        for (pq, sq, qq) in &grid[(z * ny + y) * nx + x] {
                            if too_close(&shape, q, sq, *qq, domain.min_image(*pq - p), margin) {
                                free = false;
                                break 'search;
                            }
                        }
                    }
                }
            }
            if free && any_seam {
                free = !grid
                    .iter()
                    .flatten()
                    .any(|(pq, sq, qq)| too_close(&shape, q, sq, *qq, domain.min_image(*pq - p), margin));
            }
            if free {
                ok = Some((p, q));
                break;
            }
        }
        let Some((p, q)) = ok else {
            bail!(
                "Pack: could only insert {placed} of the particles without overlap in the region; \
                 enlarge Pack.region or reduce the particle counts (random insertion jams near a volume fraction of 0.35)"
            );
        };
        let c = cell_of(p);
        grid[(c[2] * ny + c[1]) * nx + c[0]].push((p, shape, q));
        placements.push((c, k, shape, p, q));
        placed += 1;
    }
    // Spawn in cell order (z, then y, then x) so that particles close in space are close in
    // memory: the pair loops then touch fewer cache lines.
    placements.sort_by_key(|(c, ..)| (c[2], c[1], c[0]));
    for (_, k, shape, p, orientation) in placements {
        let set = &sets[k];
        let mat = material_index(s, &set.material);
        let density = s.materials[mat as usize].density;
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
    /// Sphere radius, or the largest semi-axis of an ellipsoid [m].
    pub radius: f64,
    /// Ellipsoid semi-axes (a, b, c) [m] and orientation (body to world); `None` for a sphere.
    pub ellipsoid: Option<(DVec3, DQuat)>,
    /// Superellipsoid exponent p [-] of a row with semi-axes (column `p` or `exponent`); 2 (an
    /// ellipsoid) if the file has no such column.
    pub exponent: f64,
}

impl PackingRow {
    /// The particle's shape.
    pub fn shape(&self) -> Shape {
        match self.ellipsoid {
            Some((s, _)) if self.exponent != 2.0 => {
                Shape::Superellipsoid { semi_axes: s, exponent: self.exponent as f32 }
            }
            Some((s, _)) => Shape::Ellipsoid { semi_axes: s },
            None => Shape::Sphere { radius: self.radius },
        }
    }
}

/// How a line of a packing file is read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum LineKind {
    /// A comment (`#`) or a blank line.
    Skip,
    /// A line that changes how the rows after it are read: an `ITEM:` line, or a header naming
    /// the columns (no number in it, an `x` among its words).
    Structural,
    /// Anything else: a particle row (or an error).
    Row,
}

fn line_kind(line: &str) -> LineKind {
    let t = line.trim_start();
    if t.starts_with('#') || t.trim_end().is_empty() {
        return LineKind::Skip;
    }
    if t.starts_with("ITEM:") {
        return LineKind::Structural;
    }
    // A row starts with a number: the usual case, told from its first field alone.
    let first = line.split(|c: char| c == ',' || c.is_whitespace()).find(|t| !t.is_empty());
    if first.is_some_and(|t| t.parse::<f64>().is_ok()) {
        return LineKind::Row;
    }
    let mut f = Vec::new();
    split_fields(line, &mut f);
    let header =
        !f.is_empty() && f.iter().all(|t| t.parse::<f64>().is_err()) && f.iter().any(|t| t.eq_ignore_ascii_case("x"));
    if header {
        LineKind::Structural
    } else {
        LineKind::Row
    }
}

/// The fields of a line, separated by commas or white space, into `f` (cleared first).
fn split_fields<'a>(line: &'a str, f: &mut Vec<&'a str>) {
    f.clear();
    if line.is_ascii() {
        let b = line.as_bytes();
        let sep = |c: u8| matches!(c, b',' | b' ' | b'\t' | b'\n' | b'\x0b' | b'\x0c' | b'\r');
        let mut k = 0;
        while k < b.len() {
            while k < b.len() && sep(b[k]) {
                k += 1;
            }
            let s = k;
            while k < b.len() && !sep(b[k]) {
                k += 1;
            }
            if k > s {
                f.push(&line[s..k]);
            }
        }
    } else {
        f.extend(line.split(|c: char| c == ',' || c.is_whitespace()).filter(|t| !t.is_empty()));
    }
}

/// How the rows of a packing file are read at a point of it: set by its headers and `ITEM:` lines.
#[derive(Clone, Copy, Debug)]
struct ReadState {
    /// Column of id, x, y, z, radius; and whether the size column is a diameter.
    cols: [usize; 5],
    diameter: bool,
    /// Columns of a b c qw qx qy qz when a header names them; `headed` once any header was seen.
    ell: Option<[usize; 7]>,
    /// Column of the superellipsoid exponent p.
    pcol: Option<usize>,
    headed: bool,
    /// Inside a LAMMPS `ITEM:` section other than ATOMS (timestep, counts, box bounds).
    other_item: bool,
}

impl Default for ReadState {
    fn default() -> Self {
        ReadState { cols: [0, 1, 2, 3, 4], diameter: false, ell: None, pcol: None, headed: false, other_item: false }
    }
}

impl ReadState {
    /// Apply a [`LineKind::Structural`] line (number `ln`, from 0).
    fn apply(&mut self, line: &str, ln: usize, timesteps: &mut usize, path: &Path) -> Result<()> {
        if line.trim_start().starts_with("ITEM: TIMESTEP") {
            *timesteps += 1;
            if *timesteps > 1 {
                bail!(
                    "{}:{}: the file holds more than one snapshot; keep only the one to import",
                    path.display(),
                    ln + 1
                );
            }
        }
        if line.trim_start().starts_with("ITEM:") {
            self.other_item = !line.trim_start().starts_with("ITEM: ATOMS");
            if self.other_item {
                return Ok(()); // the item's own line (TIMESTEP, NUMBER OF ATOMS, BOX BOUNDS …)
            }
        } else if self.other_item {
            return Ok(());
        }
        let mut f = Vec::new();
        split_fields(line, &mut f);
        let names: Vec<String> = if line.trim_start().starts_with("ITEM: ATOMS") {
            f[2..].iter().map(|t| t.to_ascii_lowercase()).collect()
        } else {
            f.iter().map(|t| t.to_ascii_lowercase()).collect()
        };
        if names.is_empty() {
            return Ok(());
        }
        let find = |want: &[&str]| names.iter().position(|n| want.contains(&n.as_str()));
        self.headed = true;
        let e: Option<Vec<usize>> = ["a", "b", "c", "qw", "qx", "qy", "qz"].iter().map(|c| find(&[c])).collect();
        self.ell = e.map(|v| std::array::from_fn(|k| v[k]));
        self.pcol = self.ell.and(find(&["p", "exponent"]));
        let size = find(&["radius"]).or_else(|| find(&["diameter"])).or(self.ell.map(|e| e[0]));
        match (find(&["id"]), find(&["x", "xu"]), find(&["y", "yu"]), find(&["z", "zu"]), size) {
            (Some(i), Some(x), Some(y), Some(z), Some(r)) => {
                self.cols = [i, x, y, z, r];
                self.diameter = self.ell.is_none() && find(&["radius"]).is_none();
            }
            _ => bail!(
                "{}:{}: the header names columns `{}`, but id, x, y, z and radius (or diameter), or id, x, y, z, \
                 a, b, c, qw, qx, qy, qz are needed",
                path.display(),
                ln + 1,
                names.join(" ")
            ),
        }
        Ok(())
    }

    /// The particle of a [`LineKind::Row`] or [`LineKind::Skip`] line (number `ln`, from 0), if it is one;
    /// `f` is scratch space for its fields.
    fn row<'a>(&self, line: &'a str, ln: usize, f: &mut Vec<&'a str>, path: &Path) -> Result<Option<PackingRow>> {
        let t = line.trim_start();
        if self.other_item || t.starts_with('#') || t.trim_end().is_empty() {
            return Ok(None);
        }
        split_fields(line, f);
        // Headerless: eleven numbers are an ellipsoid row.
        // Headerless: twelve numbers are a superellipsoid row.
        let (row_ell, row_p) = match self.ell {
            Some(e) => (Some(e), self.pcol),
            None if !self.headed && (f.len() == 11 || f.len() == 12) && f.iter().all(|t| t.parse::<f64>().is_ok()) => {
                (Some([4, 5, 6, 7, 8, 9, 10]), (f.len() == 12).then_some(11))
            }
            None => (None, None),
        };
        let need = self.cols.iter().chain(row_ell.iter().flatten()).chain(row_p.iter()).copied().max().unwrap_or(4) + 1;
        let shown = || {
            let t = line.trim();
            if t.chars().count() > 60 {
                format!("{}…", t.chars().take(60).collect::<String>())
            } else {
                t.to_string()
            }
        };
        let expected = match (row_ell, row_p) {
            (Some(_), Some(_)) => "id x y z a b c qw qx qy qz p",
            (Some(_), None) => "id x y z a b c qw qx qy qz",
            _ => "id x y z radius",
        };
        if f.len() < need.max(5) {
            bail!(
                "{}:{}: a particle row needs {} columns (`{expected}`), this one has {}: `{}`",
                path.display(),
                ln + 1,
                need.max(5),
                f.len(),
                shown()
            );
        }
        // (In arrays: a row allocates nothing.)
        let numbers = |cols: &[usize], out: &mut [f64]| {
            cols.iter().zip(out.iter_mut()).all(|(&c, x)| f[c].parse::<f64>().map(|p| *x = p).is_ok())
        };
        let mut v = [0.0; 5];
        if !numbers(&self.cols, &mut v) {
            bail!(
                "{}:{}: not a particle row (`{expected}`, numbers) nor a header or comment (`# ...`): `{}`",
                path.display(),
                ln + 1,
                shown()
            );
        }
        if !v.iter().all(|x| x.is_finite()) {
            bail!("{}:{}: non-finite value in packing row", path.display(), ln + 1);
        }
        if self.diameter {
            v[4] *= 0.5;
        }
        let mut ellipsoid = None;
        let mut exponent = 2.0;
        if let Some(c) = row_p {
            exponent = f[c].parse::<f64>().ok().filter(|p| p.is_finite()).unwrap_or(f64::NAN);
            let max = thermobed_systems::geometry::superellipsoid::MAX_EXPONENT;
            if !(2.0..=max).contains(&exponent) {
                bail!(
                    "{}:{}: the superellipsoid exponent p must be in [2, {max}], got `{}`",
                    path.display(),
                    ln + 1,
                    f[c]
                );
            }
        }
        if let Some(e) = row_ell {
            let mut w = [0.0; 7];
            if !numbers(&e, &mut w) || !w.iter().all(|x| x.is_finite()) {
                bail!("{}:{}: an ellipsoid row needs finite numbers for a b c qw qx qy qz", path.display(), ln + 1);
            }
            let axes = DVec3::new(w[0], w[1], w[2]);
            if axes.min_element() <= 0.0 {
                bail!("{}:{}: semi-axes must be positive, got {:?}", path.display(), ln + 1, axes.to_array());
            }
            let q = DQuat::from_xyzw(w[4], w[5], w[6], w[3]);
            if (q.length() - 1.0).abs() > 1e-6 {
                bail!(
                    "{}:{}: the quaternion (qw qx qy qz) must have unit length, got {}",
                    path.display(),
                    ln + 1,
                    q.length()
                );
            }
            v[4] = axes.max_element();
            // Keep an exported (unit to round-off) quaternion bit for bit.
            let q = if (q.length_squared() - 1.0).abs() <= 8.0 * f64::EPSILON { q } else { q.normalize() };
            ellipsoid = Some((axes, q));
        }
        if v[4] <= 0.0 {
            bail!("{}:{}: radius must be positive, got {}", path.display(), ln + 1, v[4]);
        }
        Ok(Some(PackingRow {
            id: v[0] as i64,
            position: DVec3::new(v[1], v[2], v[3]),
            radius: v[4],
            ellipsoid,
            exponent,
        }))
    }
}

/// Read a packing table: spheres `id x y z radius`, ellipsoids `id x y z a b c qw qx qy qz`
/// (semi-axes [m] and the body-to-world unit quaternion), superellipsoids the same with their
/// exponent `p` last, whitespace or commas. Without a header, rows of 12 numbers are
/// superellipsoids, rows of 11 ellipsoids and rows of 5 spheres; other lines are skipped (LIGGGHTS/LAMMPS
/// dump items), and so are `#` comments. A header naming the columns — `ITEM: ATOMS id type x y z
/// radius` in a dump, or a line like `id,x,y,z,radius` or `id x y z a b c qw qx qy qz` — sets which
/// columns are read (`diameter` is accepted in place of `radius`). A file with several snapshots, a
/// repeated id, a bad size or a quaternion far from unit length is an error.
pub fn read_packing(path: &Path) -> Result<Vec<PackingRow>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read packing file {}", path.display()))?;
    let lines: Vec<&str> = text.lines().collect();
    // The lines that change how the following rows are read (headers, `ITEM:` lines) are found in
    // parallel and applied in order; the rows between two of them are then parsed in parallel
    // with the reading state the first one left. An error is the first one in file order.
    let structural: Vec<usize> = lines
        .par_iter()
        .enumerate()
        .with_min_len(4096)
        .filter(|(_, l)| line_kind(l) == LineKind::Structural)
        .map(|(ln, _)| ln)
        .collect();
    let mut state = ReadState::default();
    let mut states: Vec<ReadState> = Vec::with_capacity(structural.len());
    let mut timesteps = 0;
    let mut structural_error: Option<(usize, anyhow::Error)> = None;
    for &ln in &structural {
        match state.apply(lines[ln], ln, &mut timesteps, path) {
            Ok(()) => states.push(state),
            Err(e) => {
                structural_error = Some((ln, e));
                break;
            }
        }
    }
    let end = structural_error.as_ref().map_or(lines.len(), |e| e.0);
    const STRETCH: usize = 8192;
    let chunks: Vec<Result<Vec<PackingRow>>> = lines[..end]
        .par_chunks(STRETCH)
        .enumerate()
        .map(|(c, stretch)| {
            let first = c * STRETCH;
            let mut out = Vec::with_capacity(stretch.len());
            let mut f: Vec<&str> = Vec::new();
            // The reading state of the first line: the one the last structural line before it left.
            let mut seg = structural.partition_point(|&s| s < first);
            for (ln, line) in (first..).zip(stretch) {
                while seg < structural.len() && structural[seg] < ln {
                    seg += 1;
                }
                if seg < structural.len() && structural[seg] == ln {
                    continue;
                }
                let st = if seg == 0 { ReadState::default() } else { states[seg - 1] };
                if let Some(row) = st.row(line, ln, &mut f, path)? {
                    out.push(row);
                }
            }
            Ok(out)
        })
        .collect();
    let mut rows = Vec::with_capacity(lines.len());
    for c in chunks {
        rows.extend(c?);
    }
    if let Some((_, e)) = structural_error {
        return Err(e);
    }
    if rows.is_empty() {
        bail!("{}: no particle rows found (expected lines `id x y z radius`)", path.display());
    }
    let mut ids: Vec<i64> = rows.iter().map(|r| r.id).collect();
    ids.par_sort_unstable();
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
    order.par_sort_by_cached_key(|r| key(r));
    // Cells of the largest diameter: four times the largest distance the check looks for (about
    // one particle per cell).
    check_no_deep_overlap(&order, &domain, 0.5 * cell, file)?;
    // The first particle behind a wall, in spawning order.
    if let Some(r) = order.par_iter().find_first(|r| domain.walls.iter().any(|w| w.distance(r.position) < 0.0)) {
        bail!(
            "{}: particle {} at {:?} lies outside the box (behind a wall)",
            file.display(),
            r.id,
            r.position.to_array()
        );
    }
    let new: Vec<NewParticle> = order
        .par_iter()
        .map(|r| NewParticle {
            shape: r.shape(),
            pose: Pose {
                position: domain.wrap(r.position),
                orientation: r.ellipsoid.map(|e| e.1).unwrap_or(DQuat::IDENTITY),
            },
            velocity: Velocity::default(),
            material,
            density,
            temperature,
        })
        .collect();
    drop(order);
    spawn_particles(world, &new);
    Ok(())
}

/// Two particles whose centres are closer than half the smaller one's radius are not a packing (a
/// duplicated row, a wrong unit): an error naming both, found on a cell grid of side `cell` (at
/// least half the largest radius, the farthest such a pair can be) in the periodic box.
fn check_no_deep_overlap(rows: &[&PackingRow], domain: &Domain, cell: f64, file: &Path) -> Result<()> {
    if !(cell > 0.0) {
        return Ok(());
    }
    // Periodic axes: a whole number of cells (each at least `cell`) across the box.
    let n = |l: f64| ((l / cell).floor() as i64).max(1);
    let (nx, ny) = (n(domain.size.x), n(domain.size.y));
    let (wx, wy) = (
        if domain.periodic[0] { domain.size.x / nx as f64 } else { cell },
        if domain.periodic[1] { domain.size.y / ny as f64 } else { cell },
    );
    let key = |p: DVec3| {
        let (mut i, mut j) = ((p.x / wx).floor() as i64, (p.y / wy).floor() as i64);
        if domain.periodic[0] {
            i = i.clamp(0, nx - 1);
        }
        if domain.periodic[1] {
            j = j.clamp(0, ny - 1);
        }
        (i, j, (p.z / cell).floor() as i64)
    };
    let pos: Vec<DVec3> = rows.par_iter().map(|r| domain.wrap(r.position)).collect();
    // The particles by cell, on a dense grid over the cells the bed occupies (compressed rows:
    // `start[c]..start[c + 1]` of `members`); a bed too sparse for one (far-flung rows) is checked
    // pair by pair within sorted runs instead.
    let keys: Vec<(i64, i64, i64)> = pos.par_iter().map(|p| key(*p)).collect();
    let lo = keys.iter().fold((i64::MAX, i64::MAX, i64::MAX), |a, k| (a.0.min(k.0), a.1.min(k.1), a.2.min(k.2)));
    let hi = keys.iter().fold((i64::MIN, i64::MIN, i64::MIN), |a, k| (a.0.max(k.0), a.1.max(k.1), a.2.max(k.2)));
    // (Far-flung rows saturate the cell keys at the ends of i64: the extents are taken in i128.)
    let extent = |a: i64, b: i64| (b as i128 - a as i128 + 1).min(i64::MAX as i128) as i64;
    let dims = [extent(lo.0, hi.0), extent(lo.1, hi.1), extent(lo.2, hi.2)];
    let cells = dims.iter().try_fold(1i64, |a, &d| a.checked_mul(d)).unwrap_or(i64::MAX);
    let dense = cells <= 8 * pos.len() as i64 + 64;
    let cell_index = |c: (i64, i64, i64)| -> Option<usize> {
        let (x, y, z) = (c.0 - lo.0, c.1 - lo.1, c.2 - lo.2);
        (x >= 0 && y >= 0 && z >= 0 && x < dims[0] && y < dims[1] && z < dims[2])
            .then(|| ((x * dims[1] + y) * dims[2] + z) as usize)
    };
    let mut by_cell: Vec<usize> = (0..pos.len()).collect();
    let mut start: Vec<usize> = Vec::new();
    let mut sorted_keys: Vec<(i64, i64, i64)> = Vec::new();
    if dense {
        start = vec![0; cells as usize + 1];
        for k in &keys {
            start[cell_index(*k).unwrap_or(0) + 1] += 1;
        }
        for c in 0..cells as usize {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        for (k, key) in keys.iter().enumerate() {
            let c = cell_index(*key).unwrap_or(0);
            by_cell[fill[c]] = k;
            fill[c] += 1;
        }
    } else {
        by_cell.sort_unstable_by_key(|&k| (keys[k], k));
        sorted_keys = by_cell.iter().map(|&k| keys[k]).collect();
    }
    let cell_members = |c: (i64, i64, i64)| -> &[usize] {
        if dense {
            match cell_index(c) {
                Some(i) => &by_cell[start[i]..start[i + 1]],
                None => &[],
            }
        } else {
            let a = sorted_keys.partition_point(|&x| x < c);
            let b = a + sorted_keys[a..].partition_point(|&x| x == c);
            &by_cell[a..b]
        }
    };
    let neighbours = |c: (i64, i64, i64), d: (i64, i64, i64)| {
        let mut c = (c.0 + d.0, c.1 + d.1, c.2 + d.2);
        if domain.periodic[0] {
            c.0 = c.0.rem_euclid(nx);
        }
        if domain.periodic[1] {
            c.1 = c.1.rem_euclid(ny);
        }
        c
    };
    // Whether any pair is too close, cell by cell in memory order (the neighbouring cells of
    // consecutive cells share cache lines); only then the search below for the pair to report.
    if dense {
        let (d1, d2) = (dims[1] as usize, dims[2] as usize);
        // Positions and radii in cell order: a cell's particles are one stretch.
        let (sp, sr): (Vec<DVec3>, Vec<f64>) = by_cell.par_iter().map(|&k| (pos[k], rows[k].radius)).unzip();
        let clean = (0..cells as usize).into_par_iter().with_min_len(4096).all(|ci| {
            let (a0, a1) = (start[ci], start[ci + 1]);
            if a0 == a1 {
                return true;
            }
            let c = ((ci / (d1 * d2)) as i64 + lo.0, ((ci / d2) % d1) as i64 + lo.1, (ci % d2) as i64 + lo.2);
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        let Some(n) = cell_index(neighbours(c, (dx, dy, dz))) else { continue };
                        for a in a0..a1 {
                            for b in start[n]..start[n + 1] {
                                let r_small = sr[a].min(sr[b]);
                                if a != b && domain.min_image(sp[b] - sp[a]).length_squared() < 0.25 * r_small * r_small
                                {
                                    return false;
                                }
                            }
                        }
                    }
                }
            }
            true
        });
        if clean {
            return Ok(());
        }
    }
    // In parallel over the particles; the first offending pair in particle order is reported, as a
    // sequential scan would. Squared distances: the square root only for the message.
    let first = (0..pos.len()).into_par_iter().find_map_first(|k| {
        let p = pos[k];
        let (cx, cy, cz) = key(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let mut c = (cx + dx, cy + dy, cz + dz);
                    if domain.periodic[0] {
                        c.0 = c.0.rem_euclid(nx);
                    }
                    if domain.periodic[1] {
                        c.1 = c.1.rem_euclid(ny);
                    }
                    for &j in cell_members(c) {
                        if j <= k {
                            continue;
                        }
                        let d2 = domain.min_image(pos[j] - p).length_squared();
                        let r_small = rows[k].radius.min(rows[j].radius);
                        if d2 < 0.25 * r_small * r_small {
                            return Some((k, j, d2.sqrt(), r_small));
                        }
                    }
                }
            }
        }
        None
    });
    if let Some((k, j, d, r_small)) = first {
        bail!(
            "{}: particles {} and {} are {:.3e} m apart, less than half the smaller radius ({:.3e} m): \
             a duplicated row or a unit mismatch?",
            file.display(),
            rows[k].id,
            rows[j].id,
            d,
            r_small
        );
    }
    Ok(())
}

/// Write the packing: `id x y z radius` if every particle is a sphere, else
/// `id x y z a b c qw qx qy qz` (semi-axes and body-to-world quaternion; spheres as a = b = c), ids
/// from 1 in index order. Full precision, so an import reproduces the bed bit for bit.
pub fn export_packing(world: &mut World, path: &Path) -> Result<()> {
    let mut rows: Vec<(u32, DVec3, DQuat, Shape)> = world
        .query::<(&ParticleIndex, &Pose, &Shape)>()
        .iter(world)
        .map(|(i, p, s)| (i.0, p.position, p.orientation, *s))
        .collect();
    rows.sort_by_key(|r| r.0);
    let spheres = rows.iter().all(|r| r.3.is_sphere());
    let supers = rows.iter().any(|r| matches!(r.3, Shape::Superellipsoid { .. }));
    let mut out = String::with_capacity(rows.len() * 160);
    if spheres {
        out += "# thermobed packing: id x y z radius [m]\n";
    } else if supers {
        out += "# thermobed packing: position and semi-axes [m], body-to-world quaternion, superellipsoid exponent\n";
        out += "id x y z a b c qw qx qy qz p\n";
    } else {
        out +=
            "# thermobed packing: id x y z a b c qw qx qy qz (position and semi-axes [m], body-to-world quaternion)\n";
    }
    for (i, p, q, shape) in rows {
        match shape {
            Shape::Sphere { radius } if spheres => {
                out += &format!("{} {:.16e} {:.16e} {:.16e} {:.16e}\n", i + 1, p.x, p.y, p.z, radius)
            }
            _ => {
                let (a, q, e) = match shape {
                    Shape::Sphere { radius } => (DVec3::splat(radius), DQuat::IDENTITY, 2.0),
                    Shape::Ellipsoid { semi_axes } => (semi_axes, q, 2.0),
                    Shape::Superellipsoid { semi_axes, exponent } => (semi_axes, q, exponent as f64),
                };
                out += &format!(
                    "{} {:.16e} {:.16e} {:.16e} {:.16e} {:.16e} {:.16e} {:.16e} {:.16e} {:.16e} {:.16e}",
                    i + 1,
                    p.x,
                    p.y,
                    p.z,
                    a.x,
                    a.y,
                    a.z,
                    q.w,
                    q.x,
                    q.y,
                    q.z
                );
                if supers {
                    out += &format!(" {e:.16e}");
                }
                out.push('\n');
            }
        }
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
    /// Nematic order parameter S of the non-spherical particles in the region (largest eigenvalue
    /// of ⟨(3uuᵀ − I)/2⟩, u the symmetry axis of a spheroid or the longest axis of a triaxial
    /// ellipsoid): 0 isotropic, 1 all parallel. 0 for spheres.
    pub nematic_order: f64,
    /// ⟨P₂(u·z)⟩ = ⟨(3(u·z)² − 1)/2⟩ over the same particles: −1/2 all axes horizontal, 1 all vertical.
    pub vertical_order: f64,
    /// The same statistics per distinct shape, in order of first appearance.
    pub per_shape: Vec<ShapeStats>,
}

/// Statistics of the particles of one shape (central region).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct ShapeStats {
    /// The first particle's shape of the group, e.g. `Sphere(radius: 0.001)` or
    /// `Ellipsoid(semi_axes: (a, b, c))` [m]; a group holds the shapes equal up to size.
    pub shape: String,
    /// Particles of this shape in the whole bed.
    pub particles: usize,
    /// Of them, centres in the region.
    pub region_particles: usize,
    /// Volume fraction of this shape in the region [-] (they sum to `packing_fraction`).
    pub packing_fraction: f64,
    pub coordination_number: f64,
    pub nematic_order: f64,
    pub vertical_order: f64,
}

/// Volume of the body between heights a and b [m³]: a section of an ellipsoid at height t from its
/// centre has area A₀(1 − t²/h²), h its half-height (support distance along z), A₀ = 3V/(4h).
fn slab_volume(shape: &Shape, q: DQuat, z: f64, a: f64, b: f64) -> f64 {
    match *shape {
        Shape::Sphere { radius } => sphere_slab_volume(z, radius, a, b),
        Shape::Ellipsoid { semi_axes: s } => {
            let e = q.inverse() * DVec3::Z;
            let h = ((s.x * e.x).powi(2) + (s.y * e.y).powi(2) + (s.z * e.z).powi(2)).sqrt();
            let lo = (a - z).max(-h);
            let hi = (b - z).min(h);
            if hi <= lo {
                return 0.0;
            }
            let a0 = 0.75 * shape.volume() / h;
            let prim = |t: f64| t - t * t * t / (3.0 * h * h);
            a0 * (prim(hi) - prim(lo))
        }
        _ => convex_slab_volume(shape, q, z, a, b),
    }
}

/// [`slab_volume`] of any convex shape through its support map and ray intersection: the whole
/// volume if the slab holds the body; else 16-point Gauss–Legendre in height over the section areas,
/// each from 48 rays in the section's plane (the trapezoidal rule in angle, spectrally accurate for
/// a smooth section) from the point at that height on the segment between the lowest and highest
/// surface points (inside, by convexity).
#[allow(clippy::excessive_precision)]
fn convex_slab_volume(shape: &Shape, q: DQuat, z: f64, a: f64, b: f64) -> f64 {
    use thermobed_systems::geometry::convex::ConvexShape;
    let e = q.inverse() * DVec3::Z;
    let (top, bottom) = (ConvexShape::support(shape, e), ConvexShape::support(shape, -e));
    let (h_top, h_bot) = (e.dot(top), e.dot(bottom));
    let lo = (a - z).max(h_bot);
    let hi = (b - z).min(h_top);
    if hi <= lo {
        return 0.0;
    }
    if lo <= h_bot && hi >= h_top {
        return shape.volume();
    }
    let (u1, u2) = e.any_orthonormal_pair();
    const RAYS: usize = 48;
    let section = |t: f64| -> f64 {
        let s = ((t - h_bot) / (h_top - h_bot)).clamp(0.0, 1.0);
        let c = bottom + s * (top - bottom);
        let mut sum = 0.0;
        for k in 0..RAYS {
            let th = std::f64::consts::TAU * k as f64 / RAYS as f64;
            let r = ConvexShape::ray_intersection(shape, c, th.cos() * u1 + th.sin() * u2).unwrap_or(0.0);
            sum += r * r;
        }
        0.5 * sum * std::f64::consts::TAU / RAYS as f64
    };
    // 16-point Gauss–Legendre nodes (positive half) and weights on [−1, 1].
    const X: [f64; 8] = [
        0.0950125098376374,
        0.2816035507792589,
        0.4580167776572274,
        0.6178762444026438,
        0.7554044083550030,
        0.8656312023878318,
        0.9445750230732326,
        0.9894009349916499,
    ];
    const W: [f64; 8] = [
        0.1894506104550685,
        0.1826034150449236,
        0.1691565193950025,
        0.1495959888165767,
        0.1246289712555339,
        0.0951585116824928,
        0.0622535239386479,
        0.0271524594117541,
    ];
    let (m, r) = (0.5 * (hi + lo), 0.5 * (hi - lo));
    X.iter().zip(W).map(|(&x, w)| w * (section(m - r * x) + section(m + r * x))).sum::<f64>() * r
}

/// The orientation axis of a non-spherical shape in the body frame (the distinct axis of a
/// spheroid, else the longest).
fn order_axis(shape: &Shape) -> Option<DVec3> {
    let s = match *shape {
        Shape::Ellipsoid { semi_axes } | Shape::Superellipsoid { semi_axes, .. } => semi_axes,
        _ => return None,
    };
    let v = [s.x, s.y, s.z];
    let (lo, hi) = (s.min_element(), s.max_element());
    if hi - lo <= 1e-12 * hi {
        return None;
    }
    let distinct = (0..3).find(|&k| {
        (0..3).filter(|&m| m != k).all(|m| (v[m] - v[k]).abs() > 1e-12 * hi) && {
            let o: Vec<usize> = (0..3).filter(|&m| m != k).collect();
            (v[o[0]] - v[o[1]]).abs() <= 1e-12 * hi
        }
    });
    let k = distinct.unwrap_or_else(|| (0..3).max_by(|&x, &y| v[x].total_cmp(&v[y])).unwrap_or(0));
    Some(DVec3::AXES[k])
}

/// Largest eigenvalue of a symmetric 3×3 matrix (closed form, Smith 1961).
fn largest_eigenvalue(m: thermobed_systems::prelude::DMat3) -> f64 {
    let (a, b, c) = (m.x_axis, m.y_axis, m.z_axis);
    let p1 = a.y * a.y + a.z * a.z + b.z * b.z;
    let q = (a.x + b.y + c.z) / 3.0;
    if p1 <= 1e-300 {
        return a.x.max(b.y).max(c.z);
    }
    let p2 = (a.x - q).powi(2) + (b.y - q).powi(2) + (c.z - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    let bm = (m - thermobed_systems::prelude::DMat3::from_diagonal(DVec3::splat(q))) * (1.0 / p);
    let r = (bm.determinant() / 2.0).clamp(-1.0, 1.0);
    q + 2.0 * p * (r.acos() / 3.0).cos()
}

/// (S, ⟨P₂(u·z)⟩) of the axes `u`.
fn order_parameters(axes: &[DVec3]) -> (f64, f64) {
    if axes.is_empty() {
        return (0.0, 0.0);
    }
    let mut t = thermobed_systems::prelude::DMat3::ZERO;
    let mut pz = 0.0;
    for u in axes {
        t += thermobed_systems::prelude::DMat3::from_cols(u * u.x, u * u.y, u * u.z);
        pz += 1.5 * u.z * u.z - 0.5;
    }
    let n = axes.len() as f64;
    let q = t * (1.5 / n) - thermobed_systems::prelude::DMat3::from_diagonal(DVec3::splat(0.5));
    (largest_eigenvalue(q), pz / n)
}

/// RON-like name of a shape.
fn shape_name(shape: &Shape) -> String {
    match *shape {
        Shape::Sphere { radius } => format!("Sphere(radius: {radius:e})"),
        Shape::Ellipsoid { semi_axes: s } => format!("Ellipsoid(semi_axes: ({:e}, {:e}, {:e}))", s.x, s.y, s.z),
        Shape::Superellipsoid { semi_axes: s, exponent } => {
            format!("Superellipsoid(semi_axes: ({:e}, {:e}, {:e}), exponent: {exponent})", s.x, s.y, s.z)
        }
    }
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

/// The last statistics of [`bed_statistics`] and the fingerprint of the bed they describe.
#[derive(bevy_ecs::resource::Resource)]
struct StatsMemo {
    fingerprint: u64,
    stats: PackingStats,
}

/// A fingerprint of everything [`packing_stats`] reads, its contact list included (the touching
/// pairs are a function of the geometry): the box, and every particle's shape, bounding radius,
/// position and orientation, bit for bit, in index order. Equal fingerprints: the same bed (up to a
/// 64-bit hash collision).
fn bed_fingerprint(world: &World) -> u64 {
    // One round of a 64-bit multiply-xorshift mix per word, folded in order.
    fn mix(h: u64, x: u64) -> u64 {
        let v = (h ^ x).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        v ^ (v >> 29)
    }
    let bodies = world.resource::<Bodies>();
    let poses = thermobed_systems::bodies::poses_of(world);
    let domain = world.resource::<Domain>();
    let n = bodies.len();
    let mut h = mix(0x5eed, n as u64);
    for x in domain.size.to_array() {
        h = mix(h, x.to_bits());
    }
    h = mix(h, domain.periodic[0] as u64 | (domain.periodic[1] as u64) << 1);
    for w in &domain.walls {
        for x in w.point.to_array().into_iter().chain(w.normal.to_array()) {
            h = mix(h, x.to_bits());
        }
    }
    const CHUNK: usize = 8192;
    let parts: Vec<u64> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut h = c as u64;
            for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                let (kind, axes, p) = match bodies.shape[i] {
                    Shape::Sphere { radius } => (0, DVec3::splat(radius), 0.0),
                    Shape::Ellipsoid { semi_axes } => (1, semi_axes, 0.0),
                    Shape::Superellipsoid { semi_axes, exponent } => (2, semi_axes, exponent as f64),
                };
                h = mix(h, kind);
                let q = poses[i].orientation;
                for x in axes
                    .to_array()
                    .into_iter()
                    .chain([p, bodies.radius[i]])
                    .chain(poses[i].position.to_array())
                    .chain([q.x, q.y, q.z, q.w])
                {
                    h = mix(h, x.to_bits());
                }
            }
            h
        })
        .collect();
    parts.into_iter().fold(h, mix)
}

/// [`packing_stats`] of the bed as it is, with the contact list refreshed for them. A bed that has
/// not changed since the last call (the same fingerprint: a frozen bed between the start and the end
/// of a thermal phase) gets that call's statistics without the contact pass (a narrowphase of the
/// whole bed, into fresh memory once a steady solve has freed the list); the contact list is then
/// left as it is. Returns the statistics and whether the contact list was refreshed.
pub fn bed_statistics(world: &mut World) -> (PackingStats, bool) {
    // (The snapshot holds the shapes and radii the fingerprint reads: bring it up to date first.)
    crate::sim::refresh_snapshot(world);
    let fingerprint = bed_fingerprint(world);
    if let Some(m) = world.get_resource::<StatsMemo>() {
        if m.fingerprint == fingerprint {
            return (m.stats.clone(), false);
        }
    }
    crate::sim::refresh_contacts(world);
    let stats = packing_stats(world);
    world.insert_resource(StatsMemo { fingerprint, stats: stats.clone() });
    (stats, true)
}

/// Packing fraction and coordination number away from the floor and the free surface. Needs the
/// contact list of the current state (run at least one step after the last change).
pub fn packing_stats(world: &mut World) -> PackingStats {
    // Borrowed, not cloned: a copy of the snapshot was the largest transient allocation of a run.
    let world = &*world;
    let bodies = world.resource::<Bodies>();
    let poses = thermobed_systems::bodies::poses_of(world);
    let domain = world.resource::<Domain>();
    let contacts = world.resource::<ContactList>();
    let n = bodies.len();
    if n == 0 {
        return PackingStats::default();
    }
    let dmean = 2.0 * bodies.shape.iter().map(|s| s.equivalent_radius()).sum::<f64>() / n as f64;
    let mut tops: Vec<f64> = (0..n).map(|i| poses[i].position.z + bodies.radius[i]).collect();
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
    // Shape groups, in order of first appearance.
    // Shapes are grouped up to size (a size distribution is one group): by kind and axis ratios.
    let key = |s: &Shape| s.proportions(1e6);
    let mut shapes: Vec<Shape> = Vec::new();
    let mut keys: Vec<Option<[i64; 4]>> = Vec::new();
    let group: Vec<usize> = bodies
        .shape
        .iter()
        .map(|s| match keys.iter().position(|t| *t == key(s)) {
            Some(g) => g,
            None => {
                keys.push(key(s));
                shapes.push(*s);
                shapes.len() - 1
            }
        })
        .collect();
    let ng = shapes.len();
    let mut solid = 0.0;
    let mut solid_g = vec![0.0; ng];
    let mut in_region = vec![false; n];
    let mut count = 0;
    let mut count_g = vec![0usize; ng];
    let mut axes: Vec<DVec3> = Vec::new();
    let mut axes_g: Vec<Vec<DVec3>> = vec![Vec::new(); ng];
    for i in 0..n {
        let p = poses[i].position;
        if !lateral_ok(p) {
            continue;
        }
        let v = slab_volume(&bodies.shape[i], poses[i].orientation, p.z, a, b);
        solid += v;
        solid_g[group[i]] += v;
        if p.z >= a && p.z <= b {
            in_region[i] = true;
            count += 1;
            count_g[group[i]] += 1;
            if let Some(u) = order_axis(&bodies.shape[i]) {
                let w = poses[i].orientation * u;
                axes.push(w);
                axes_g[group[i]].push(w);
            }
        }
    }
    let mut coord = 0usize;
    let mut coord_g = vec![0usize; ng];
    let mut max_ratio: f64 = 0.0;
    for c in contacts.iter() {
        if c.touching() {
            let (i, j) = (c.i as usize, c.j as usize);
            coord += in_region[i] as usize + in_region[j] as usize;
            coord_g[group[i]] += in_region[i] as usize;
            coord_g[group[j]] += in_region[j] as usize;
            // Overlap over the smaller of the two smallest semi-axes (the radius for spheres).
            let r = bodies.shape[i].min_semi_axis().min(bodies.shape[j].min_semi_axis());
            max_ratio = max_ratio.max(c.overlap() / r);
        }
    }
    let slab = area * (b - a);
    let (nematic_order, vertical_order) = order_parameters(&axes);
    let per_shape = (0..ng)
        .map(|g| {
            let (s, v) = order_parameters(&axes_g[g]);
            ShapeStats {
                shape: shape_name(&shapes[g]),
                particles: group.iter().filter(|&&x| x == g).count(),
                region_particles: count_g[g],
                packing_fraction: if slab > 0.0 { solid_g[g] / slab } else { 0.0 },
                coordination_number: if count_g[g] > 0 { coord_g[g] as f64 / count_g[g] as f64 } else { 0.0 },
                nematic_order: s,
                vertical_order: v,
            }
        })
        .collect();
    PackingStats {
        packing_fraction: if area > 0.0 { solid / (area * (b - a)) } else { 0.0 },
        coordination_number: if count > 0 { coord as f64 / count as f64 } else { 0.0 },
        region_z: [a, b],
        region_kind: kind.to_string(),
        region_particles: count,
        max_overlap_ratio: max_ratio,
        bed_height: surface,
        nematic_order,
        vertical_order,
        per_shape,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The generic slab volume (sections by rays) against the ellipsoid's closed form, for slabs
    /// through the body at random orientations; and the whole body, and nothing, exactly.
    #[test]
    fn the_generic_slab_volume_matches_the_ellipsoid_closed_form() {
        let shape = Shape::Ellipsoid { semi_axes: DVec3::new(1.2e-3, 0.8e-3, 0.5e-3) };
        let mut worst: f64 = 0.0;
        for k in 0..40 {
            let t = k as f64 * 0.37;
            let q = DQuat::from_axis_angle(DVec3::new(t.cos(), t.sin(), 0.5).normalize(), 0.3 + 0.07 * k as f64);
            let z = 2e-3;
            for (a, b) in [(1.0e-3, 2.2e-3), (1.9e-3, 2.1e-3), (2.3e-3, 4.0e-3), (0.0, 1.7e-3)] {
                let exact = slab_volume(&shape, q, z, a, b);
                let generic = convex_slab_volume(&shape, q, z, a, b);
                let err = (generic - exact).abs() / shape.volume();
                worst = worst.max(err);
                assert!(err < 1e-6, "slab [{a}, {b}] at orientation {k}: {generic:e} against {exact:e} m³");
            }
            assert_eq!(convex_slab_volume(&shape, q, z, 0.0, 4e-3), shape.volume());
            assert_eq!(convex_slab_volume(&shape, q, z, 3.5e-3, 4e-3), 0.0);
        }
        println!("worst slab volume error {worst:.1e} of the body's volume");
    }
}

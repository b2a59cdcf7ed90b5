//! Dense per-step snapshot of the particles' state, addressed by [`ParticleIndex`].
//!
//! The ECS components are the source of truth. At the start of each step `snapshot_bodies` copies
//! what the pair loops need into plain arrays so that rayon can work on slices and pair kernels can
//! address both partners by index. Poses and velocities are not copied: systems read those ECS
//! columns directly in index order ([`Poses`]; `contact_force::velocities_by_index`), which holds
//! whenever the particles sit in one table in index order (the usual case: spawned in index order,
//! never despawned, none fixed); otherwise the snapshot gathers a copy of the poses. Static data
//! (shape, mass, material) is copied only when it has changed.

use bevy_ecs::prelude::*;
use glam::{DQuat, DVec3};

use crate::components::*;

/// Snapshot of all particles, indexed by [`ParticleIndex`] (resource).
#[derive(Resource, Default, Clone, Debug)]
pub struct Bodies {
    /// A copy of the poses in index order, kept only when the ECS column is not in index order
    /// (see [`Poses`], which systems read them through), or filled by code that builds a `Bodies`
    /// by hand (tests, tools); empty otherwise.
    pub poses: Vec<Pose>,
    pub shape: Vec<Shape>,
    /// Bounding radius of the shape [m].
    pub radius: Vec<f64>,
    /// Mass [kg].
    pub mass: Vec<f64>,
    pub material: Vec<u16>,
    /// 1/m [1/kg], 0 for fixed bodies (the mark of a [`Fixed`] body here).
    pub inv_mass: Vec<f64>,
    /// Mean of the inverse principal moments [1/(kg m²)] (rolling resistance), 0 for fixed bodies.
    pub inv_inertia: Vec<f64>,
    pub temperature: Vec<f64>,
}

impl Bodies {
    pub fn len(&self) -> usize {
        self.shape.len()
    }

    pub fn is_empty(&self) -> bool {
        self.shape.is_empty()
    }

    /// Largest bounding radius [m] (0 when empty).
    pub fn max_radius(&self) -> f64 {
        self.radius.iter().copied().fold(0.0, f64::max)
    }

    /// Heap held by the snapshot: (bytes in use, bytes allocated).
    pub fn heap_bytes(&self) -> (usize, usize) {
        fn v<T>(x: &Vec<T>) -> (usize, usize) {
            (x.len() * size_of::<T>(), x.capacity() * size_of::<T>())
        }
        [
            v(&self.poses),
            v(&self.shape),
            v(&self.radius),
            v(&self.mass),
            v(&self.material),
            v(&self.inv_mass),
            v(&self.inv_inertia),
            v(&self.temperature),
        ]
        .into_iter()
        .fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
    }

    fn resize(&mut self, n: usize) {
        // Exact capacity (growth by doubling would leave up to 2x; the snapshot is 74 B/particle).
        fn exact<T>(v: &mut Vec<T>, n: usize) {
            v.reserve_exact(n.saturating_sub(v.len()));
        }
        exact(&mut self.shape, n);
        exact(&mut self.radius, n);
        exact(&mut self.mass, n);
        exact(&mut self.material, n);
        exact(&mut self.inv_mass, n);
        exact(&mut self.inv_inertia, n);
        exact(&mut self.temperature, n);
        self.shape.resize(n, Shape::Sphere { radius: 0.0 });
        self.radius.resize(n, 0.0);
        self.mass.resize(n, 0.0);
        self.material.resize(n, 0);
        self.inv_mass.resize(n, 0.0);
        self.inv_inertia.resize(n, 0.0);
        self.temperature.resize(n, 0.0);
    }
}

/// Number of particles spawned so far; the next particle gets this as its [`ParticleIndex`].
#[derive(Resource, Default, Clone, Copy, Debug)]
pub struct ParticleCount(pub u32);

/// Everything a particle entity carries.
#[derive(Bundle, Clone)]
pub struct ParticleBundle {
    pub shape: Shape,
    pub pose: Pose,
    pub velocity: Velocity,
    pub temperature: Temperature,
    pub material: MaterialId,
    pub mass: MassProps,
    pub accumulators: Accumulators,
    pub index: ParticleIndex,
}

/// Reserve room for `additional` more particles in the ECS storage (the particle table, its
/// archetype and the entity metadata), so that spawning them one by one does not grow the storage by
/// doubling (which leaves up to 2x the component bytes allocated).
pub fn reserve_particles(world: &mut World, additional: usize) {
    /// Yields nothing but announces `additional` items: `spawn_batch` reserves exactly that much.
    struct Announce(usize);
    impl Iterator for Announce {
        type Item = ParticleBundle;
        fn next(&mut self) -> Option<ParticleBundle> {
            None
        }
        fn size_hint(&self) -> (usize, Option<usize>) {
            (0, Some(self.0))
        }
    }
    drop(world.spawn_batch(Announce(additional)));
}

/// Spawn one particle of `shape` made of material `material` with `density` [kg/m³]; returns its
/// entity. Particles are never despawned: indices stay dense.
pub fn spawn_particle(
    world: &mut World,
    shape: Shape,
    pose: Pose,
    velocity: Velocity,
    material: u16,
    density: f64,
    temperature: f64,
) -> Entity {
    // Positions live wrapped into the periodic box (minimum image and the cell grid rely on it).
    let pose = match world.get_resource::<crate::walls::Domain>() {
        Some(d) => Pose { position: d.wrap(pose.position), ..pose },
        None => pose,
    };
    let mut count = world.get_resource_or_insert_with(ParticleCount::default);
    let index = ParticleIndex(count.0);
    count.0 += 1;
    world
        .spawn(ParticleBundle {
            shape,
            pose,
            velocity,
            temperature: Temperature(temperature),
            material: MaterialId(material),
            mass: MassProps::of(&shape, density),
            accumulators: Accumulators::default(),
            index,
        })
        .id()
}

/// What [`spawn_particles`] spawns of one particle (the arguments of [`spawn_particle`]).
#[derive(Clone, Copy, Debug)]
pub struct NewParticle {
    pub shape: Shape,
    pub pose: Pose,
    pub velocity: Velocity,
    pub material: u16,
    /// [kg/m³]
    pub density: f64,
    /// [K]
    pub temperature: f64,
}

/// Spawn `particles` in their order, as [`spawn_particle`] one by one would (the same indices and
/// components), with the mass properties computed in parallel and the storage reserved once.
pub fn spawn_particles(world: &mut World, particles: &[NewParticle]) {
    use rayon::prelude::*;
    let domain = world.get_resource::<crate::walls::Domain>().cloned();
    reserve_particles(world, particles.len());
    // In chunks, so that the bundles waiting to be spawned stay small beside the table.
    for chunk in particles.chunks(1 << 16) {
        let first = world.get_resource_or_insert_with(ParticleCount::default).0;
        let bundles: Vec<ParticleBundle> = chunk
            .par_iter()
            .enumerate()
            .with_min_len(4096)
            .map(|(k, p)| ParticleBundle {
                shape: p.shape,
                pose: match &domain {
                    Some(d) => Pose { position: d.wrap(p.pose.position), ..p.pose },
                    None => p.pose,
                },
                velocity: p.velocity,
                temperature: Temperature(p.temperature),
                material: MaterialId(p.material),
                mass: MassProps::of(&p.shape, p.density),
                accumulators: Accumulators::default(),
                index: ParticleIndex(first + k as u32),
            })
            .collect();
        world.resource_mut::<ParticleCount>().0 += chunk.len() as u32;
        world.spawn_batch(bundles).for_each(drop);
    }
}

/// Particles per parallel task of the snapshot.
const SNAPSHOT_CHUNK: usize = 1024;

/// Copy the particles' state into [`Bodies`].
///
/// Velocities and poses are not copied when their columns are in index order (see [`Poses`]). The
/// temperature is copied in parallel straight from its column when a table holds a contiguous run of
/// particle indices; static data (shape, mass, material, fixed) only where it changed.
#[allow(clippy::type_complexity)]
pub fn snapshot_bodies(
    mut bodies: ResMut<Bodies>,
    q: Query<(&ParticleIndex, &Temperature, Ref<Shape>, Ref<MassProps>, Ref<MaterialId>, Has<Fixed>)>,
    dynamic: Query<(&ParticleIndex, &Temperature)>,
    poses: Query<(&ParticleIndex, &Pose)>,
) {
    use rayon::prelude::*;
    let bodies = bodies.bypass_change_detection();
    let n = q.iter().count();
    let grew = bodies.len() != n;
    if grew {
        bodies.resize(n);
    }
    // Temperatures: per table, in parallel where its indices are a contiguous run.
    let mut copied = false;
    if let Ok(tables) = dynamic.contiguous_iter() {
        copied = true;
        for (idx, temps) in tables {
            let first = idx.first().map_or(0, |i| i.0 as usize);
            if !ParticleIndex::is_run(idx, first) || first + idx.len() > n {
                copied = false;
                break;
            }
            bodies.temperature[first..first + idx.len()]
                .par_chunks_mut(SNAPSHOT_CHUNK)
                .zip(temps.par_chunks(SNAPSHOT_CHUNK))
                .for_each(|(t, tt)| {
                    for k in 0..t.len() {
                        t[k] = tt[k].0;
                    }
                });
        }
    }
    // Poses: read in place when the column is in index order, else gathered.
    if column_in_order(&poses, n).is_some() {
        bodies.poses = Vec::new();
    } else {
        bodies.poses.clear();
        bodies.poses.reserve_exact(n);
        bodies.poses.resize(n, Pose::default());
        for (idx, pose) in poses.iter() {
            bodies.poses[idx.0 as usize] = *pose;
        }
    }
    for (idx, temp, shape, mass, mat, fixed) in q.iter() {
        let i = idx.0 as usize;
        if !copied {
            bodies.temperature[i] = temp.0;
        }
        if grew || shape.is_changed() || mass.is_changed() || mat.is_changed() {
            bodies.shape[i] = *shape;
            bodies.radius[i] = shape.bounding_radius();
            bodies.mass[i] = mass.mass;
            bodies.material[i] = mat.0;
        }
        if grew || shape.is_changed() || mass.is_changed() || (bodies.inv_mass[i] == 0.0) != fixed {
            bodies.inv_mass[i] = if fixed { 0.0 } else { mass.inv_mass() };
            bodies.inv_inertia[i] = if fixed { 0.0 } else { mass.inv_inertia().element_sum() / 3.0 };
        }
    }
}

/// The pose column of `q` as one slice in [`ParticleIndex`] order, if the `n` particles sit in one table
/// in index order (other tables empty).
pub fn column_in_order<'a>(q: &'a Query<(&ParticleIndex, &Pose)>, n: usize) -> Option<&'a [Pose]> {
    ParticleIndex::single_run(q.contiguous_iter().ok()?, n)
}

/// The particles' poses in index order, for systems: the ECS [`Pose`] column itself when the
/// particles sit in one table in index order (the usual case), else the copy that
/// [`snapshot_bodies`] gathered at the start of the step.
#[derive(bevy_ecs::system::SystemParam)]
pub struct Poses<'w, 's> {
    query: Query<'w, 's, (&'static ParticleIndex, &'static Pose)>,
    bodies: Res<'w, Bodies>,
}

impl Poses<'_, '_> {
    /// All poses, indexed by [`ParticleIndex`].
    pub fn get(&self) -> &[Pose] {
        let n = self.bodies.len();
        if self.bodies.poses.len() == n && n > 0 {
            return &self.bodies.poses;
        }
        column_in_order(&self.query, n).unwrap_or_else(|| {
            assert!(n == 0, "particles were added or reordered since the step's snapshot");
            &[]
        })
    }
}

/// The poses of all particles of `world` in [`ParticleIndex`] order, for code outside the step's
/// systems: the ECS column itself when it is in index order, else a copy.
pub fn poses_of(world: &World) -> std::borrow::Cow<'_, [Pose]> {
    use std::borrow::Cow;
    let Some(mut q) = world.try_query::<(&ParticleIndex, &Pose)>() else {
        return Cow::Owned(Vec::new());
    };
    let n = q.iter(world).count();
    if let Some(v) = q.contiguous_iter(world).ok().and_then(|t| ParticleIndex::single_run(t, n)) {
        return Cow::Borrowed(v);
    }
    let mut out = vec![Pose::default(); n];
    for (idx, pose) in q.iter(world) {
        out[idx.0 as usize] = *pose;
    }
    Cow::Owned(out)
}

/// A copy of `world`'s [`Bodies`] with [`Bodies::poses`] filled (for analysis code outside the
/// step's systems that wants one self-contained snapshot).
pub fn with_poses(world: &World) -> Bodies {
    let mut b = world.resource::<Bodies>().clone();
    b.poses = poses_of(world).into_owned();
    b
}

/// The positions of a pose slice, indexed like it: `Positions(poses)[i] == poses[i].position`.
#[derive(Clone, Copy, Debug)]
pub struct Positions<'a>(pub &'a [Pose]);

impl std::ops::Index<usize> for Positions<'_> {
    type Output = DVec3;
    #[inline]
    fn index(&self, i: usize) -> &DVec3 {
        &self.0[i].position
    }
}

/// The orientations of a pose slice, indexed like it: `Orientations(poses)[i] == poses[i].orientation`.
#[derive(Clone, Copy, Debug)]
pub struct Orientations<'a>(pub &'a [Pose]);

impl std::ops::Index<usize> for Orientations<'_> {
    type Output = DQuat;
    #[inline]
    fn index(&self, i: usize) -> &DQuat {
        &self.0[i].orientation
    }
}

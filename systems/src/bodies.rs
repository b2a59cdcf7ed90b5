//! Dense per-step snapshot of the particles' state, addressed by [`ParticleIndex`].
//!
//! The ECS components are the source of truth. At the start of each step `snapshot_bodies` copies
//! what the pair loops need into plain arrays so that rayon can work on slices and pair kernels can
//! address both partners by index (velocities excepted: the contact force reads that column
//! directly). Static data (shape, mass, material) is copied only when it has changed.

use bevy_ecs::prelude::*;
use glam::{DQuat, DVec3};

use crate::components::*;

/// Snapshot of all particles, indexed by [`ParticleIndex`] (resource).
#[derive(Resource, Default, Clone, Debug)]
pub struct Bodies {
    pub position: Vec<DVec3>,
    pub orientation: Vec<DQuat>,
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
        self.position.len()
    }

    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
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
            v(&self.position),
            v(&self.orientation),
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
        // Exact capacity (growth by doubling would leave up to 2x; the snapshot is 130 B/particle).
        fn exact<T>(v: &mut Vec<T>, n: usize) {
            v.reserve_exact(n.saturating_sub(v.len()));
        }
        exact(&mut self.position, n);
        exact(&mut self.orientation, n);
        exact(&mut self.shape, n);
        exact(&mut self.radius, n);
        exact(&mut self.mass, n);
        exact(&mut self.material, n);
        exact(&mut self.inv_mass, n);
        exact(&mut self.inv_inertia, n);
        exact(&mut self.temperature, n);
        self.position.resize(n, DVec3::ZERO);
        self.orientation.resize(n, DQuat::IDENTITY);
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

/// Particles per parallel task of the snapshot.
const SNAPSHOT_CHUNK: usize = 1024;

/// Copy the particles' state into [`Bodies`].
///
/// Velocities are not copied: the one pair loop that needs them, the contact force, reads the ECS
/// column (`contact_force::velocities_by_index`). The pose and temperature are copied in parallel
/// straight from the component columns when a table holds a contiguous run of particle indices (the
/// usual case: particles are spawned in index order and never despawned); static data (shape, mass,
/// material, fixed) only where it changed.
#[allow(clippy::type_complexity)]
pub fn snapshot_bodies(
    mut bodies: ResMut<Bodies>,
    q: Query<(&ParticleIndex, &Pose, &Temperature, Ref<Shape>, Ref<MassProps>, Ref<MaterialId>, Has<Fixed>)>,
    dynamic: Query<(&ParticleIndex, &Pose, &Temperature)>,
) {
    use rayon::prelude::*;
    let bodies = bodies.bypass_change_detection();
    let n = q.iter().count();
    let grew = bodies.len() != n;
    if grew {
        bodies.resize(n);
    }
    // Moving state: per table, in parallel where its indices are a contiguous run.
    let mut copied = false;
    if let Ok(tables) = dynamic.contiguous_iter() {
        copied = true;
        for (idx, poses, temps) in tables {
            let first = idx.first().map_or(0, |i| i.0 as usize);
            if !ParticleIndex::is_run(idx, first) || first + idx.len() > n {
                copied = false;
                break;
            }
            let r = first..first + idx.len();
            bodies.position[r.clone()]
                .par_chunks_mut(SNAPSHOT_CHUNK)
                .zip(bodies.orientation[r.clone()].par_chunks_mut(SNAPSHOT_CHUNK))
                .zip(bodies.temperature[r].par_chunks_mut(SNAPSHOT_CHUNK))
                .zip(poses.par_chunks(SNAPSHOT_CHUNK).zip(temps.par_chunks(SNAPSHOT_CHUNK)))
                .for_each(|(((x, q), t), (p, tt))| {
                    for k in 0..x.len() {
                        x[k] = p[k].position;
                        q[k] = p[k].orientation;
                        t[k] = tt[k].0;
                    }
                });
        }
    }
    for (idx, pose, temp, shape, mass, mat, fixed) in q.iter() {
        let i = idx.0 as usize;
        if !copied {
            bodies.position[i] = pose.position;
            bodies.orientation[i] = pose.orientation;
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

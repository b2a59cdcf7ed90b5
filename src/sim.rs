//! A simulation: the ECS world with its resources, the step schedule, and the loop that runs it
//! with progress reporting and a health check (non-finite state, runaway overlaps, tunnelling).

use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use bevy_ecs::prelude::*;
use indicatif::{ProgressBar, ProgressStyle};

use bevy_ecs::schedule::SingleThreadedExecutor;
use thermobed_systems::bodies::{snapshot_bodies, Bodies, ParticleCount};
use thermobed_systems::broadphase::{broadphase, NeighborList};
use thermobed_systems::components::*;
use thermobed_systems::contacts::{ContactList, WallContactList};
use thermobed_systems::material::{ContactLaw, Material, MaterialTable};
use thermobed_systems::narrowphase::{narrowphase, NarrowphaseSettings, NarrowphaseStats};
use thermobed_systems::observe::BedStats;
use thermobed_systems::prelude::DVec3;
use thermobed_systems::schedule::{build_step_schedule, StepOptions};
use thermobed_systems::timestep::{rayleigh_time, stable_step, SimClock};
use thermobed_systems::timings::StageTimings;
use thermobed_systems::walls::Domain;

use crate::scenario::{Scenario, TimeStepSpec};

/// How the time step was chosen.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct TimeStepInfo {
    /// The step used [s].
    pub time_step_s: f64,
    /// Rayleigh time of the smallest particle [s].
    pub rayleigh_time_s: f64,
    /// Stability bound of the explicit step [s] (see `timestep::stable_step`).
    pub stable_step_s: f64,
    /// Impact speed the bound was evaluated at [m/s].
    pub reference_speed_m_per_s: f64,
}

/// Floor of the reference impact speed for the stability bound [m/s]: beds at rest still get a
/// bound for gentle rearrangements.
pub const MIN_REFERENCE_SPEED: f64 = 0.1;

/// The world, its step schedule and what the run has seen.
pub struct Simulation {
    pub world: World,
    pub schedule: Schedule,
    pub time_step: TimeStepInfo,
    /// Steps run, over all phases.
    pub steps: u64,
}

/// Steps between returns of free heap pages to the system in [`Simulation::run`].
pub const TRIM_EVERY: u64 = 500;

impl Simulation {
    /// A world with the scenario's resources and no particles yet.
    pub fn new(s: &Scenario, timings: bool) -> Self {
        let mut world = World::new();
        let materials: Vec<Material> = s
            .materials
            .iter()
            .map(|m| Material {
                name: m.name.clone(),
                density: m.density,
                youngs_modulus: m.youngs_modulus,
                poisson_ratio: m.poisson_ratio,
            })
            .collect();
        let wall_material =
            s.wall_material.as_ref().and_then(|w| s.materials.iter().position(|m| &m.name == w)).unwrap_or(0) as u16;
        let law = ContactLaw {
            damping: s.contact.damping,
            tangential_damping_ratio: s.contact.tangential_damping_ratio,
            friction: s.contact.friction,
            rolling_friction: s.contact.rolling_friction,
            van_der_waals: s.contact.van_der_waals,
        };
        let table = MaterialTable::new(materials, wall_material, law);
        let size = DVec3::from_array(s.domain.size);
        world.insert_resource(Domain::new(
            size,
            [s.domain.periodic.0, s.domain.periodic.1],
            s.domain.lid,
            DVec3::from_array(s.gravity),
        ));
        let near_gap = s.neighbor.record_gap.max(table.force_range());
        world.insert_resource(table);
        world.insert_resource(NeighborList::new(0.0, near_gap));
        // Keep the other rayon workers awake between steps (`THERMOBED_NO_SPIN=1` turns it off).
        world.insert_resource(thermobed_systems::warm::WarmWorkers::new(
            std::env::var_os("THERMOBED_NO_SPIN").is_none(),
        ));
        world.insert_resource(Bodies::default());
        world.insert_resource(ContactList::default());
        world.insert_resource(thermobed_systems::contact_force::ForceBuffers::default());
        world.insert_resource(WallContactList::default());
        world.insert_resource(SimClock::new(0.0));
        world.insert_resource(BedStats::new(s.output.observe_every));
        world.insert_resource(StageTimings::default());
        world.insert_resource(ParticleCount::default());
        // The scenario's particle counts (an import may differ; then the storage grows as usual).
        thermobed_systems::bodies::reserve_particles(&mut world, s.particles.iter().map(|p| p.count).sum());
        world.insert_resource(NarrowphaseSettings {
            r_eff_cap: s.contact.r_eff_cap,
            normal_tolerance: s.contact.normal_tolerance,
        });
        world.insert_resource(NarrowphaseStats::default());
        let mut schedule = build_step_schedule(StepOptions { mechanics: true, timings });
        // Van der Waals only when the scene has it (fine particles): its own system.
        if s.contact.van_der_waals.is_some() {
            use thermobed_systems::contact_force::{contact_force, gather_forces, van_der_waals_force};
            schedule.add_systems(
                van_der_waals_force
                    .after(contact_force)
                    .before(gather_forces)
                    .in_set(thermobed_systems::schedule::StepSet::ContactForce),
            );
        }
        Simulation { world, schedule, time_step: TimeStepInfo::default(), steps: 0 }
    }

    /// Heap held by the world's big containers, as (name, bytes in use, bytes allocated): the ECS
    /// tables (components with their change ticks and entity ids), the `Bodies` snapshot, the
    /// neighbour list, the contact lists and the force buffers. Smaller items (entity metadata,
    /// archetypes, schedule, system state) are not listed.
    pub fn heap_report(&self) -> Vec<(&'static str, usize, usize)> {
        let w = &self.world;
        let mut out = Vec::new();
        let (mut used, mut cap) = (0, 0);
        let mut seen = Vec::new();
        for a in w.archetypes().iter() {
            if seen.contains(&a.table_id()) {
                continue;
            }
            seen.push(a.table_id());
            let Some(t) = w.storages().tables.get(a.table_id()) else { continue };
            // Per entity: each component, its added and changed ticks (4 B each), the entity id.
            let per: usize = a
                .table_components()
                .map(|id| w.components().get_info(id).map_or(0, |i| i.layout().size()) + 8)
                .sum::<usize>()
                + 8;
            used += t.entity_count() as usize * per;
            cap += t.entity_capacity() * per;
        }
        out.push(("ECS tables (components + ticks + ids)", used, cap));
        let (u, c) = w.resource::<Bodies>().heap_bytes();
        out.push(("Bodies snapshot", u, c));
        out.extend(w.resource::<NeighborList>().heap_report());
        let cl = w.resource::<ContactList>();
        let sz = size_of::<thermobed_systems::contacts::Contact>();
        out.push((
            "contact list",
            cl.chunks.iter().map(|c| c.len() * sz).sum::<usize>() + cl.chunks.len() * 24,
            cl.chunks.iter().map(|c| c.capacity() * sz).sum::<usize>() + cl.chunks.capacity() * 24,
        ));
        let wl = &w.resource::<WallContactList>().contacts;
        let sz = size_of::<thermobed_systems::contacts::WallContact>();
        out.push(("wall contacts", wl.len() * sz, wl.capacity() * sz));
        let fb = w.resource::<thermobed_systems::contact_force::ForceBuffers>();
        let sz = size_of::<[DVec3; 2]>();
        out.push((
            "force buffers",
            fb.parts.iter().map(|p| p.len() * sz).sum::<usize>() + fb.touching.len() * 4,
            fb.parts.iter().map(|p| p.capacity() * sz).sum::<usize>() + fb.touching.capacity() * 4,
        ));
        out
    }

    pub fn particle_count(&self) -> usize {
        self.world.resource::<ParticleCount>().0 as usize
    }

    /// Choose (or check) the time step and the neighbour skin once the particles exist.
    /// `v_ref` is the largest expected impact speed [m/s].
    pub fn set_time_step(&mut self, s: &Scenario, v_ref: f64) -> Result<()> {
        let v_ref = v_ref.max(MIN_REFERENCE_SPEED);
        let table = self.world.resource::<MaterialTable>().clone();
        // Per material: the lightest particle, the smallest semi-axis (Rayleigh time), the largest
        // contact radius (stiffest contact; ellipsoids' curvature radius up to the narrowphase cap)
        // and the longest lever arm. For spheres these are all the smallest sphere.
        let cap = self.world.resource::<NarrowphaseSettings>().r_eff_cap;
        let nmat = table.materials.len();
        #[derive(Clone, Copy)]
        struct Extreme {
            mass: MassProps,
            r_min: f64,
            r_contact: f64,
            /// Mobility factors (normal, tangential) of its contacts; see `Shape::mobility_factors`.
            mob: (f64, f64),
        }
        let mut ext: Vec<Option<Extreme>> = vec![None; nmat];
        let mut q = self.world.query::<(&Shape, &MassProps, &MaterialId)>();
        let mut dmin = f64::INFINITY;
        let mut non_spherical = false;
        // Mobility factors do not depend on size (r scales with L, I/m with L²): cached by the axis
        // ratios, so a size distribution computes them once per shape kind.
        let mut mob_cache: Vec<(Option<[i64; 4]>, (f64, f64))> = Vec::new();
        for (shape, mass, mat) in q.iter(&self.world) {
            non_spherical |= !shape.is_sphere();
            let key = shape.proportions(1e9);
            let mob = match mob_cache.iter().find(|(k, _)| *k == key) {
                Some(&(_, m)) => m,
                None => {
                    let m = shape.mobility_factors();
                    mob_cache.push((key, m));
                    m
                }
            };
            dmin = dmin.min(2.0 * shape.equivalent_radius());
            let rc = shape.max_contact_radius().min(cap * shape.equivalent_radius());
            let e = &mut ext[mat.0 as usize];
            *e = Some(match *e {
                None => Extreme { mass: *mass, r_min: shape.min_semi_axis(), r_contact: rc, mob },
                Some(x) => Extreme {
                    mass: if mass.mass < x.mass.mass { *mass } else { x.mass },
                    r_min: x.r_min.min(shape.min_semi_axis()),
                    r_contact: x.r_contact.max(rc),
                    mob: (x.mob.0.max(mob.0), x.mob.1.max(mob.1)),
                },
            });
        }
        if !dmin.is_finite() {
            bail!("the bed has no particles");
        }
        self.world.resource_mut::<NeighborList>().track_normals = non_spherical;
        let mut rayleigh = f64::INFINITY;
        let mut stable = f64::INFINITY;
        let c_t = table.c_n * table.law.tangential_damping_ratio;
        let rebound = match table.law.damping {
            thermobed_systems::material::Damping::Restitution(e) => e,
            thermobed_systems::material::Damping::Coefficient(c) => {
                thermobed_systems::kernels::restitution::restitution_of(c)
            }
        };
        // A contact's normal and tangential modes see the inverse masses f_n/m and f_t/m of each
        // body (mobility factors: 1 and 3.5 for spheres); the step bound takes the effective mass of
        // the normal mode and the ratio of the two (PHYSICS.md §1, `stable_step`).
        for a in 0..nmat {
            let Some(xa) = ext[a] else { continue };
            let (ma, ra) = (xa.mass.mass, xa.r_contact);
            let mat = &table.materials[a];
            rayleigh = rayleigh.min(rayleigh_time(xa.r_min, mat.density, mat.youngs_modulus, mat.poisson_ratio));
            // Against the wall (infinite mass, flat).
            let pw = table.wall(a as u16);
            let nu = 0.5 * (mat.poisson_ratio + table.materials[table.wall_material as usize].poisson_ratio);
            let (fa_n, fa_t) = xa.mob;
            stable = stable.min(stable_step(ma / fa_n, ra, pw.e_star, nu, table.c_n, c_t, fa_t / fa_n, v_ref));
            for b in 0..nmat {
                let Some(xb) = ext[b] else { continue };
                let (mb, rb) = (xb.mass.mass, xb.r_contact);
                let (fb_n, fb_t) = xb.mob;
                let p = table.pair(a as u16, b as u16);
                let inv_n = fa_n / ma + fb_n / mb;
                let inv_t = fa_t / ma + fb_t / mb;
                let r_eff = ra * rb / (ra + rb);
                let nu = 0.5 * (mat.poisson_ratio + table.materials[b].poisson_ratio);
                // Two particles can meet head on: one falling at v_ref onto one rebounding at e·v_ref.
                let v_pair = v_ref * (1.0 + rebound);
                stable =
                    stable.min(stable_step(1.0 / inv_n, r_eff, p.e_star, nu, table.c_n, c_t, inv_t / inv_n, v_pair));
            }
        }
        let dt = match s.time_step {
            TimeStepSpec::Auto { fraction } => (fraction * rayleigh).min(0.5 * stable),
            TimeStepSpec::Fixed(dt) => {
                if dt > stable {
                    bail!(
                        "time_step.Fixed: {dt:e} s is above the stability bound {stable:.3e} s of the explicit step \
                         (stiffest contact at an impact speed of {v_ref:.3} m/s; the Rayleigh time is {rayleigh:.3e} s). \
                         Use a step of at most {stable:.3e} s, or time_step: Auto(fraction: 0.2)"
                    );
                }
                dt
            }
        };
        self.time_step = TimeStepInfo {
            time_step_s: dt,
            rayleigh_time_s: rayleigh,
            stable_step_s: stable,
            reference_speed_m_per_s: v_ref,
        };
        self.world.resource_mut::<SimClock>().dt = dt;
        let mut list = self.world.resource_mut::<NeighborList>();
        // (`set_skin` caps the smallest skin at the largest.)
        list.set_skin(s.neighbor.min_skin * dmin, s.neighbor.skin * dmin);
        // Minimum image needs every interaction range below half the periodic length.
        let rmax = self
            .world
            .resource::<Bodies>()
            .max_radius()
            .max(self.world.query::<&Shape>().iter(&self.world).map(|s| s.bounding_radius()).fold(0.0, f64::max));
        let list = self.world.resource::<NeighborList>();
        let range = 2.0 * rmax + list.near_gap + list.skin_max;
        let domain = self.world.resource::<Domain>();
        for (a, name) in [(0usize, "x"), (1, "y")] {
            if domain.periodic[a] && domain.size[a] < 2.0 * range {
                bail!(
                    "domain.size[{a}]: the periodic length along {name} ({:.4e} m) must be at least twice the pair range \
                     ({range:.4e} m = largest diameter + record gap + neighbour skin)",
                    domain.size[a]
                );
            }
        }
        Ok(())
    }

    /// Set the time step [s] and the neighbour skin [m] directly (for tests and hand-built worlds;
    /// scenarios go through [`Simulation::set_time_step`]).
    pub fn set_fixed_step(&mut self, dt: f64, skin: f64) {
        self.time_step.time_step_s = dt;
        self.world.resource_mut::<SimClock>().dt = dt;
        let mut list = self.world.resource_mut::<NeighborList>();
        list.set_skin(skin, skin);
    }

    /// Names of the systems in the step schedule, in execution order.
    pub fn scheduled_systems(&mut self) -> Vec<String> {
        system_names(&mut self.schedule, &mut self.world)
    }

    /// Run one step.
    pub fn step(&mut self) -> Result<()> {
        self.schedule.run(&mut self.world);
        self.steps += 1;
        let stats = self.world.resource::<BedStats>();
        let clock = self.world.resource::<SimClock>();
        if stats.step == clock.step {
            self.health()?;
        }
        Ok(())
    }

    fn health(&self) -> Result<()> {
        let stats = self.world.resource::<BedStats>();
        let clock = self.world.resource::<SimClock>();
        if let Some(i) = stats.nonfinite {
            bail!(
                "numerical instability at step {}: particle {i} has a non-finite position or velocity; \
                 reduce the time step (now {:.3e} s)",
                stats.step,
                clock.dt
            );
        }
        if stats.max_overlap_ratio > 0.5 {
            bail!(
                "numerical instability at step {}: an overlap reached {:.0}% of a particle radius; \
                 the contacts are too soft for the impact speeds or the time step ({:.3e} s) is too large",
                stats.step,
                100.0 * stats.max_overlap_ratio,
                clock.dt
            );
        }
        let poses = thermobed_systems::bodies::poses_of(&self.world);
        let domain = self.world.resource::<Domain>();
        for (i, p) in poses.iter().map(|p| &p.position).enumerate() {
            for w in &domain.walls {
                if w.distance(*p) < 0.0 {
                    bail!(
                        "particle {i} passed through a wall at step {} (position {p:?}); reduce the time step",
                        stats.step
                    );
                }
            }
        }
        Ok(())
    }

    /// Run `steps` steps (fewer if `stop` says so, asked every `check_every` steps), with a
    /// progress bar `label` on long runs. Every [`TRIM_EVERY`] steps the allocator's free pages go back to
    /// the system: the per-step temporaries otherwise spread over the holes a pour leaves in the
    /// heap and keep them resident.
    pub fn run(
        &mut self,
        label: &str,
        steps: u64,
        check_every: u64,
        mut stop: impl FnMut(&mut Simulation) -> bool,
    ) -> Result<u64> {
        // An idle rayon worker sleeps after some tens of microseconds and waking it costs 0.07–0.5 ms
        // on the 2-core test machine (`cargo bench --bench kernels`): the step is arranged to have
        // one sequential stretch, and `thermobed_systems::warm` keeps the workers awake across it.
        let progress = Progress::new(label, steps);
        let check_every = check_every.max(1);
        let mut done = 0;
        while done < steps {
            if crate::interrupt::requested() {
                break;
            }
            self.step()?;
            done += 1;
            if done % check_every == 0 {
                progress.set(done);
                if stop(self) {
                    break;
                }
            }
            if done % TRIM_EVERY == 0 {
                crate::memory::release_free_memory();
            }
        }
        progress.finish(done);
        if let Some(w) = self.world.get_resource::<thermobed_systems::warm::WarmWorkers>() {
            w.release();
        }
        Ok(done)
    }

    /// Mean translational and rotational kinetic energy per particle [J] (sequential sums in spawn
    /// order: deterministic).
    pub fn mean_kinetic_energy(&mut self) -> (f64, f64) {
        let mut q = self.world.query::<(&Velocity, &MassProps, &Pose)>();
        let (mut kt, mut kr) = (0.0, 0.0);
        let mut n = 0usize;
        for (v, m, p) in q.iter(&self.world) {
            kt += 0.5 * m.mass * v.linear.length_squared();
            kr += thermobed_systems::kernels::rotation::rotational_energy(p.orientation, m.inertia, v.angular);
            n += 1;
        }
        if n == 0 {
            (0.0, 0.0)
        } else {
            (kt / n as f64, kr / n as f64)
        }
    }
}

/// A progress bar on a terminal; plain lines every 10 s otherwise (logs, CI).
pub struct Progress {
    bar: Option<ProgressBar>,
    label: String,
    total: u64,
    start: Instant,
    last: std::cell::Cell<Instant>,
}

impl Progress {
    pub fn new(label: &str, total: u64) -> Self {
        use std::io::IsTerminal;
        let bar = if std::io::stderr().is_terminal() {
            let b = ProgressBar::new(total);
            b.set_style(
                ProgressStyle::with_template("{prefix:>8} [{bar:40}] {pos}/{len} steps {per_sec} eta {eta} {msg}")
                    .unwrap()
                    .progress_chars("=> "),
            );
            b.set_prefix(label.to_string());
            Some(b)
        } else {
            None
        };
        let now = Instant::now();
        Progress { bar, label: label.to_string(), total, start: now, last: std::cell::Cell::new(now) }
    }

    pub fn set(&self, done: u64) {
        if let Some(b) = &self.bar {
            b.set_position(done);
        } else if self.last.get().elapsed() > Duration::from_secs(10) {
            self.last.set(Instant::now());
            eprintln!("{}: step {done}/{} ({:.0} s)", self.label, self.total, self.start.elapsed().as_secs_f64());
        }
    }

    pub fn finish(&self, done: u64) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
        if self.start.elapsed() > Duration::from_secs(3) {
            eprintln!("{}: {done} steps in {:.1} s", self.label, self.start.elapsed().as_secs_f64());
        }
    }
}

/// Names of the systems in `schedule`, in execution order (last path segment of each function).
pub fn system_names(schedule: &mut Schedule, world: &mut World) -> Vec<String> {
    if schedule.initialize(world).is_err() {
        return Vec::new();
    }
    let Ok(systems) = schedule.systems() else { return Vec::new() };
    systems
        .map(|(_, sys)| {
            let name = format!("{}", sys.name());
            // Closures (the timing stamps) and paths: keep the last path segment of the function.
            name.rsplit("::").find(|p| !p.starts_with('{')).unwrap_or(&name).to_string()
        })
        .filter(|n| !n.starts_with("end_stage") && !n.starts_with("begin_step"))
        .collect()
}

/// Refresh the contact list for the current positions without moving anything. The neighbour list
/// is rebuilt only if it has to be (particles added, moved more than half the skin since it was
/// built, or a larger recorded gap); set `NeighborList::dirty` to force it. (Forcing it at the end
/// of every phase rebuilt a settled bed's list with the largest skin: 1.6x the pairs for the next
/// 100 steps, the peak memory of a run.)
pub fn refresh_contacts(world: &mut World) {
    let mut s = Schedule::default();
    s.set_executor(SingleThreadedExecutor::new());
    s.add_systems((snapshot_bodies, broadphase, narrowphase).chain());
    s.run(world);
}

/// Refresh the particles' snapshot ([`Bodies`]: temperatures, and static data where it changed)
/// without the contact list.
pub fn refresh_snapshot(world: &mut World) {
    let mut s = Schedule::default();
    s.set_executor(SingleThreadedExecutor::new());
    s.add_systems(snapshot_bodies);
    s.run(world);
}

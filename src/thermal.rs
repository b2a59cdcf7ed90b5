//! The `Thermal` phase: freeze the bed, hold a hot bottom layer and a cold top layer, reach the
//! steady state (network solve or explicit integration) and measure the effective thermal
//! conductivity and each path's share (PHYSICS.md §4).

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use bevy_ecs::prelude::{DetectChangesMut, Schedule, World};
use serde::Serialize;

use thermobed_systems::bodies::Bodies;
use thermobed_systems::broadphase::NeighborList;
use thermobed_systems::components::{ParticleIndex, Temperature};
use thermobed_systems::heat::library;
use thermobed_systems::heat::network::{solve_steady, SolverOptions, SteadyProblem};
use thermobed_systems::material::MaterialTable;
use thermobed_systems::schedule::{add_heat_core, build_step_schedule, StepOptions};

use crate::models::{BedInfo, HeatModel, ModelRegistry};
use thermobed_systems::thermal::*;
use thermobed_systems::walls::Domain;

use crate::scenario::{HeatSpec, Scenario, ThermalMethod};
use crate::sim::Simulation;

/// Which particles are held fixed, and the geometry of the measurement.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Layers {
    /// Lowest particle bottom and highest particle top [m].
    pub z_min: f64,
    pub z_max: f64,
    /// Inner faces of the hot and the cold layer [m]; H = z_cold − z_hot.
    pub z_hot: f64,
    pub z_cold: f64,
    /// Median equivalent diameter [m].
    pub diameter: f64,
    pub hot_particles: usize,
    pub cold_particles: usize,
}

/// Results of a thermal phase.
#[derive(Clone, Debug, Serialize)]
pub struct ThermalResults {
    pub etc_w_per_m_k: f64,
    pub etc_gradient_w_per_m_k: f64,
    /// From the heat leaving the hot layer (the LAMMPS etc.sh definition) [W/(m K)].
    pub etc_hot_layer_w_per_m_k: f64,
    pub etc_over_k_fluid: f64,
    /// Gas conductivity at the mean of the hot and cold temperatures [W/(m K)].
    pub k_fluid_w_per_m_k: f64,
    /// Share of the mid-plane heat flow by path.
    pub path_fractions: serde_json::Map<String, serde_json::Value>,
    /// Heat flow through the mid-plane [W].
    pub heat_flow_w: f64,
    /// (max − min)/mean of the heat flow over 21 planes between the layers.
    pub energy_imbalance: f64,
    /// Heat leaving the hot layer and entering the cold layer [W].
    pub heat_out_of_hot_w: f64,
    pub heat_into_cold_w: f64,
    pub solver: String,
    pub iterations: usize,
    pub outer_iterations: usize,
    pub residual: f64,
    pub thermal_steps: u64,
    pub thermal_time_step_s: f64,
    pub thermal_step_bound_s: f64,
    pub links: serde_json::Map<String, serde_json::Value>,
    /// Sum of the conductances [W/K] of each linear path's links (radiation: Σ 4 w T_m³, linearised
    /// at the pair's mean temperature).
    pub link_conductance_w_per_k: serde_json::Map<String, serde_json::Value>,
    /// Free particles with no conducting path to a layer, held at their initial temperature.
    pub isolated_particles: usize,
    pub layers: Layers,
    pub solve_time_s: f64,
    pub link_time_s: f64,
    /// Porosity used by the Voronoi cone [-].
    pub porosity: f64,
    /// The gas-gap model as run (`faces: Auto` resolved), or null.
    pub gas_gap_model: Option<String>,
    /// Mean free path of the gas [m] and the temperature-jump distance of a gap's two walls, 2g
    /// [m], at the mean of the hot and cold temperatures (null for a gas without molecular data).
    pub mean_free_path_m: Option<f64>,
    pub jump_distance_m: Option<f64>,
}

/// The thermal table of a scenario's materials and gas.
pub fn thermal_table(s: &Scenario, h: &HeatSpec, table: &MaterialTable) -> Result<ThermalTable> {
    let n = s.materials.len();
    let mut conductivity = Vec::with_capacity(n);
    let mut heat_capacity = Vec::with_capacity(n);
    let mut emissivity = Vec::with_capacity(n);
    let mut e_real = Vec::with_capacity(n);
    for m in &s.materials {
        let lib = m.library_solid();
        let get = |v: Option<f64>, l: Option<f64>, what: &str| -> Result<f64> {
            v.or(l).with_context(|| format!("material \"{}\": no {what} given and no library solid", m.name))
        };
        conductivity.push(match (&m.conductivity_law, m.conductivity) {
            (Some(law), _) => law.clone(),
            (None, Some(k)) => library::Conductivity::Constant(k),
            (None, None) => lib
                .as_ref()
                .map(|l| l.conductivity_law.clone())
                .with_context(|| format!("material \"{}\": no conductivity given and no library solid", m.name))?,
        });
        heat_capacity.push(get(m.heat_capacity, lib.as_ref().map(|l| l.heat_capacity), "heat_capacity")?);
        emissivity.push(m.emissivity.or(lib.as_ref().map(|l| l.emissivity)).unwrap_or(0.0));
        e_real.push(m.real_modulus().map(|r| r.0).unwrap_or(m.youngs_modulus));
    }
    let mut e_star_sim = vec![0.0; n * n];
    let mut e_star_real = vec![0.0; n * n];
    for a in 0..n {
        for b in 0..n {
            let (ma, mb) = (&s.materials[a], &s.materials[b]);
            e_star_sim[a * n + b] = e_star(ma, mb, ma.youngs_modulus, mb.youngs_modulus);
            e_star_real[a * n + b] = e_star(ma, mb, e_real[a], e_real[b]);
        }
    }
    let _ = table;
    let gas = match &h.gas_conductivity {
        Some(g) => g.clone(),
        None => library::gas(&h.gas).with_context(|| format!("heat.gas: unknown gas \"{}\"", h.gas))?.conductivity,
    };
    Ok(ThermalTable {
        conductivity,
        heat_capacity,
        emissivity,
        e_star_sim,
        e_star_real,
        gas,
        rarefaction: rarefaction(h),
    })
}

/// The gas's state for the temperature jump: pressure, accommodation and molecule (the scenario's,
/// else the library gas's); None for a gas with no molecular data (a continuum).
pub fn rarefaction(h: &HeatSpec) -> Option<library::Rarefaction> {
    let molecule = h.gas_molecule.or_else(|| library::gas(&h.gas).map(|g| g.molecule))?;
    Some(library::Rarefaction {
        pressure: h.gas_pressure,
        accommodation: h.accommodation.unwrap_or(molecule.accommodation),
        molecule,
    })
}

/// Effective contact modulus E* [Pa] of materials `a` and `b` (their Poisson ratios) at Young's
/// moduli `ea`, `eb` [Pa]: 1/E* = (1 − ν_a²)/E_a + (1 − ν_b²)/E_b.
fn e_star(a: &crate::scenario::MaterialSpec, b: &crate::scenario::MaterialSpec, ea: f64, eb: f64) -> f64 {
    1.0 / ((1.0 - a.poisson_ratio.powi(2)) / ea + (1.0 - b.poisson_ratio.powi(2)) / eb)
}

/// What the contact path does with each material's stiffness, for `results.json`: per material
/// the simulated and the real Young's modulus and where the real one comes from, per material
/// pair the effective moduli E*_sim, E*_real and the factor (E*_sim/E*_real)^p applied to the
/// contact radius (1 without correction). Null when contact conduction is off.
pub fn contact_stiffness_report(s: &Scenario) -> serde_json::Value {
    use serde_json::json;
    let Some(cc) = s.heat.as_ref().and_then(|h| h.contact_conduction) else { return serde_json::Value::Null };
    let corr = cc.stiffness_correction;
    let real = |m: &crate::scenario::MaterialSpec| {
        m.real_modulus().unwrap_or((m.youngs_modulus, "youngs_modulus (no real value known)".to_string()))
    };
    let materials: Vec<_> = s
        .materials
        .iter()
        .map(|m| {
            let (e, from) = real(m);
            json!({"material": m.name, "e_sim_pa": m.youngs_modulus, "e_real_pa": e, "e_real_from": from,
                "radius_factor": corr.radius_factor(m.youngs_modulus, e)})
        })
        .collect();
    let mut pairs = Vec::new();
    for (a, ma) in s.materials.iter().enumerate() {
        for mb in &s.materials[a..] {
            let (sim, re) =
                (e_star(ma, mb, ma.youngs_modulus, mb.youngs_modulus), e_star(ma, mb, real(ma).0, real(mb).0));
            pairs.push(json!({"materials": [ma.name, mb.name], "e_star_sim_pa": sim, "e_star_real_pa": re,
                "radius_factor": corr.radius_factor(sim, re)}));
        }
    }
    json!({"correction": format!("{corr:?}"), "exponent": corr.exponent(), "materials": materials, "pairs": pairs})
}

impl Layers {
    /// The held temperature of every particle (`bodies` with its poses, [`thermobed_systems::bodies::with_poses`]): `hot` below the hot layer's inner face, `cold` above
    /// the cold layer's, `None` (free) between.
    pub fn fixed_temperatures(&self, bodies: &Bodies, hot: f64, cold: f64) -> Vec<Option<f64>> {
        bodies
            .poses
            .iter()
            .map(|p| {
                if p.position.z < self.z_hot {
                    Some(hot)
                } else if p.position.z > self.z_cold {
                    Some(cold)
                } else {
                    None
                }
            })
            .collect()
    }
}

/// Stability bound of the explicit thermal step [s] for the links and held temperatures now in
/// `world` (see [`thermal_step_bound`]).
pub fn thermal_step_bound_in(world: &World) -> f64 {
    thermal_step_bound(
        world.resource::<Bodies>(),
        world.resource::<ThermalTable>(),
        world.resource::<HeatLinks>(),
        world.resource::<FixedTemperatures>(),
    )
}

/// Hot and cold layers (of `bodies` with its poses, [`thermobed_systems::bodies::with_poses`]) as LAMMPS' etc.sh
/// defines them: centres below z_min + L·d are hot, above
/// z_max − L·d cold; z_min/z_max the lowest bottom and the highest top; d the median diameter.
pub fn layers(bodies: &Bodies, layers_d: f64) -> Layers {
    let n = bodies.len();
    let half_height = |i: usize| -> f64 {
        match bodies.shape[i] {
            thermobed_systems::shape::Shape::Sphere { radius } => radius,
            thermobed_systems::shape::Shape::Ellipsoid { semi_axes: s } => {
                let e = bodies.poses[i].orientation.inverse() * glam_z();
                ((s.x * e.x).powi(2) + (s.y * e.y).powi(2) + (s.z * e.z).powi(2)).sqrt()
            }
            s => {
                let e = bodies.poses[i].orientation.inverse() * glam_z();
                e.dot(thermobed_systems::geometry::convex::ConvexShape::support(&s, e))
            }
        }
    };
    let z_min = (0..n).map(|i| bodies.poses[i].position.z - half_height(i)).fold(f64::INFINITY, f64::min);
    let z_max = (0..n).map(|i| bodies.poses[i].position.z + half_height(i)).fold(f64::NEG_INFINITY, f64::max);
    let mut d: Vec<f64> = bodies.shape.iter().map(|s| 2.0 * s.equivalent_radius()).collect();
    d.sort_by(f64::total_cmp);
    // Median as Python's statistics.median (mean of the middle two for an even count).
    let diameter = if n % 2 == 1 { d[n / 2] } else { 0.5 * (d[n / 2 - 1] + d[n / 2]) };
    let z_hot = z_min + layers_d * diameter;
    let z_cold = z_max - layers_d * diameter;
    let hot_particles = bodies.poses.iter().filter(|p| p.position.z < z_hot).count();
    let cold_particles = bodies.poses.iter().filter(|p| p.position.z > z_cold).count();
    Layers { z_min, z_max, z_hot, z_cold, diameter, hot_particles, cold_particles }
}

fn glam_z() -> thermobed_systems::prelude::DVec3 {
    thermobed_systems::prelude::DVec3::Z
}

/// Heat flow upwards [W] through the plane z = `z` by each link set (radiation last).
fn plane_flows(bodies: &Bodies, links: &HeatLinks, t: &[f64], z: f64) -> Vec<f64> {
    plane_flows_at(bodies, links, t, &[z]).pop().unwrap_or_default()
}

/// [`plane_flows`] through each of the planes `zs` (ascending), in one pass over the links: a link
/// from i to j crosses the planes z with min(z_i, z_j) < z ≤ max(z_i, z_j), counted upward when j is
/// above. Each plane's sums run over the links in their order, as one plane at a time would.
fn plane_flows_at(bodies: &Bodies, links: &HeatLinks, t: &[f64], zs: &[f64]) -> Vec<Vec<f64>> {
    debug_assert!(zs.windows(2).all(|w| w[0] <= w[1]), "planes must be ascending");
    let pz = |i: usize| bodies.poses[i].position.z;
    let nsets = links.sets.len() + usize::from(links.radiation.is_some());
    let mut out = vec![vec![0.0; nsets]; zs.len()];
    // Planes crossed by the link (i, j), and its sign: +1 when i is below.
    let crossed = |i: usize, j: usize| {
        let (zi, zj) = (pz(i), pz(j));
        let (lo, hi, sign) = if zi < zj { (zi, zj, 1.0) } else { (zj, zi, -1.0) };
        (zs.partition_point(|&z| z <= lo)..zs.partition_point(|&z| z <= hi), sign)
    };
    for (k_set, s) in links.sets.iter().enumerate() {
        for k in 0..s.len() {
            let (i, j) = (s.i[k] as usize, s.j[k] as usize);
            let (range, sign) = crossed(i, j);
            if !range.is_empty() {
                let q = sign * s.g[k] * (t[i] - t[j]);
                for plane in &mut out[range] {
                    plane[k_set] += q;
                }
            }
        }
    }
    if let Some(s) = &links.radiation {
        let k_set = nsets - 1;
        for k in 0..s.len() {
            let (i, j) = (s.i[k] as usize, s.j[k] as usize);
            let (range, sign) = crossed(i, j);
            if !range.is_empty() {
                let q = sign * s.g[k] * (t[i].powi(4) - t[j].powi(4));
                for plane in &mut out[range] {
                    plane[k_set] += q;
                }
            }
        }
    }
    out
}

fn set_names(links: &HeatLinks) -> Vec<String> {
    let mut v: Vec<String> = links.sets.iter().map(|s| s.name.clone()).collect();
    if links.radiation.is_some() {
        v.push(RADIATION.to_string());
    }
    v
}

/// The scenario's heat models, parsed through `registry`: the built-in paths from their fields of
/// `heat`, then `heat.models` by name. Errors name the field (`heat.models.<name>`).
pub fn heat_models(s: &Scenario, registry: &ModelRegistry) -> Result<Vec<Box<dyn HeatModel>>> {
    let h = s.heat.as_ref().context("heat: the scenario has no heat settings")?;
    for name in h.models.keys() {
        if crate::scenario::BUILTIN_MODELS.contains(&name.as_str()) {
            bail!("heat.models: `{name}` is a built-in path; set it with the `heat.{name}` field");
        }
    }
    let mut out: Vec<Box<dyn HeatModel>> = Vec::new();
    for (name, text) in h.enabled_models()? {
        let builtin = crate::scenario::BUILTIN_MODELS.contains(&name.as_str());
        let Some(r) = registry.get(&name) else {
            if builtin {
                bail!("heat: the model registry has no `{name}`");
            }
            bail!("heat.models: unknown heat model `{name}`; registered: {}", registry.names().join(", "));
        };
        let field = if builtin { format!("heat.{name}") } else { format!("heat.models: `{name}`") };
        out.push((r.parse)(&text).map_err(|e| anyhow::anyhow!("{field}: {e}"))?);
    }
    for m in &out {
        m.validate(s).map_err(|e| anyhow::anyhow!("heat.models: `{}`: {e:#}", m.name()))?;
    }
    Ok(out)
}

/// Set up heat transfer on the simulation's world (resources) for scenario `s` with the built-in
/// models; returns the installed models ([`thermal_schedule`] schedules their systems).
pub fn install_heat(sim: &mut Simulation, s: &Scenario, porosity: f64) -> Result<Vec<Box<dyn HeatModel>>> {
    install_heat_with(sim, s, porosity, &ModelRegistry::builtin())
}

/// [`install_heat`] with a model registry; returns the installed models (their systems still to be
/// added to a schedule with [`HeatModel::add_systems`]).
pub fn install_heat_with(
    sim: &mut Simulation,
    s: &Scenario,
    porosity: f64,
    registry: &ModelRegistry,
) -> Result<Vec<Box<dyn HeatModel>>> {
    let h = s.heat.as_ref().context("heat: the scenario has no heat settings")?;
    let table = thermal_table(s, h, sim.world.resource::<MaterialTable>())?;
    let models = heat_models(s, registry)?;
    let w = &mut sim.world;
    w.insert_resource(table);
    w.insert_resource(HeatLinks::default());
    w.insert_resource(HeatRates::default());
    w.insert_resource(FixedTemperatures::default());
    w.insert_resource(ThermalClock::default());
    let bed = BedInfo { porosity };
    for m in &models {
        m.install(w, &bed)?;
    }
    Ok(models)
}

/// Add heat transfer to the simulation's own step schedule (a `Coupled` phase): the models'
/// resources and systems, links rebuilt every step from the moving contacts, temperatures advanced
/// with the mechanical step. Errors if that step is above the thermal stability bound.
pub fn install_coupled(sim: &mut Simulation, s: &Scenario, porosity: f64, registry: &ModelRegistry) -> Result<()> {
    if sim.world.contains_resource::<HeatLinks>() && sim.world.resource::<ThermalClock>().dt > 0.0 {
        return Ok(()); // already coupled by an earlier phase
    }
    let models = install_heat_with(sim, s, porosity, registry)?;
    let r_max = sim.world.resource::<Bodies>().shape.iter().map(|s| s.equivalent_radius()).fold(0.0, f64::max);
    let gap = models.iter().map(|m| m.record_gap(r_max)).fold(0.0, f64::max);
    {
        let mut list = sim.world.resource_mut::<NeighborList>();
        list.near_gap = list.near_gap.max(gap);
        list.dirty = true;
    }
    crate::sim::refresh_contacts(&mut sim.world);
    // Build the links once to check the step against the thermal bound.
    let mut probe = thermal_schedule(&models);
    sim.world.resource_mut::<ThermalClock>().dt = 0.0;
    probe.run(&mut sim.world);
    let bound = thermal_step_bound_in(&sim.world);
    let dt = sim.time_step.time_step_s;
    if dt > bound {
        bail!("the mechanical step {dt:.3e} s is above the thermal stability bound {bound:.3e} s; use a smaller time_step");
    }
    sim.world.resource_mut::<ThermalClock>().dt = dt;
    add_heat_core(&mut sim.schedule);
    for m in &models {
        m.add_systems(&mut sim.schedule);
    }
    Ok(())
}

/// The thermal-phase schedule for `models`: snapshot, the models' path systems, the sum and the
/// temperature step.
pub fn thermal_schedule(models: &[Box<dyn HeatModel>]) -> Schedule {
    let mut schedule = build_step_schedule(StepOptions { mechanics: false, timings: false });
    add_heat_core(&mut schedule);
    for m in models {
        m.add_systems(&mut schedule);
    }
    schedule
}

/// Run a thermal phase on the frozen bed.
#[allow(clippy::too_many_arguments)]
pub fn run_thermal(
    sim: &mut Simulation,
    s: &Scenario,
    hot: f64,
    cold: f64,
    layers_d: f64,
    method: &ThermalMethod,
    porosity: f64,
    profile: Option<&Path>,
) -> Result<ThermalResults> {
    run_thermal_with(sim, s, hot, cold, layers_d, method, porosity, profile, &ModelRegistry::builtin())
}

/// [`run_thermal`] with a model registry (plug-in heat models).
#[allow(clippy::too_many_arguments)]
pub fn run_thermal_with(
    sim: &mut Simulation,
    s: &Scenario,
    hot: f64,
    cold: f64,
    layers_d: f64,
    method: &ThermalMethod,
    porosity: f64,
    profile: Option<&Path>,
    registry: &ModelRegistry,
) -> Result<ThermalResults> {
    let models = install_heat_with(sim, s, porosity, registry)?;
    // Record every pair the heat paths need, then freeze.
    crate::sim::refresh_contacts(&mut sim.world);
    let r_max = sim.world.resource::<Bodies>().shape.iter().map(|s| s.equivalent_radius()).fold(0.0, f64::max);
    let gap = models.iter().map(|m| m.record_gap(r_max)).fold(0.0, f64::max);
    let grew = {
        let mut list = sim.world.resource_mut::<NeighborList>();
        let before = list.near_gap;
        list.near_gap = list.near_gap.max(gap);
        list.near_gap > before
    };
    // A second pass only when the paths need pairs farther apart than the list records.
    if grew {
        crate::sim::refresh_contacts(&mut sim.world);
    }
    // The layers and the particles they hold fixed, from one look at the snapshot (the fixed
    // temperatures are read only once the layers are known to be sound).
    let (n, lay, fixed, profile_guess) = with_snapshot(&mut sim.world, |b, _| {
        let lay = layers(b, layers_d);
        let fixed = lay.fixed_temperatures(b, hot, cold);
        // The steady solve's first iterate: the straight profile between the layers' faces (a
        // uniform bed's solution), which the bed's structure only perturbs.
        let span = lay.z_cold - lay.z_hot;
        let guess: Vec<f64> = (0..b.len())
            .map(|i| {
                fixed[i].unwrap_or_else(|| {
                    let u = ((b.poses[i].position.z - lay.z_hot) / span).clamp(0.0, 1.0);
                    hot + (cold - hot) * u
                })
            })
            .collect();
        (b.len(), lay, fixed, guess)
    });
    if lay.z_cold <= lay.z_hot {
        bail!(
            "Thermal: the bed ({:.4e} m high) is too shallow for two layers of {layers_d} diameters ({:.4e} m each)",
            lay.z_max - lay.z_min,
            layers_d * lay.diameter
        );
    }
    if lay.hot_particles == 0 || lay.cold_particles == 0 {
        bail!("Thermal: the hot or the cold layer holds no particle");
    }
    let free_d = (lay.z_cold - lay.z_hot) / lay.diameter;
    if free_d < 1.0 {
        bail!(
            "Thermal: layers of {layers_d} diameters leave {free_d:.2} diameters of free bed between them (the bed is \
             {:.2} diameters high); at least 1 is needed: make `layers` thinner or the bed deeper",
            (lay.z_max - lay.z_min) / lay.diameter
        );
    }
    // Initial state: the layers at their temperatures, the rest at the cold temperature (as the
    // LAMMPS protocol); the steady solve does not depend on it.
    let initial: Vec<f64> = fixed.iter().map(|f| f.unwrap_or(cold)).collect();
    set_temperatures(&mut sim.world, &initial);
    sim.world.resource_mut::<FixedTemperatures>().value = fixed.clone();
    let mut schedule = thermal_schedule(&models);
    // Build the links once (temperatures as set).
    sim.world.resource_mut::<ThermalClock>().dt = 0.0;
    let t_links = Instant::now();
    schedule.run(&mut sim.world);
    let link_time = t_links.elapsed().as_secs_f64();
    // Links that depend on temperature, as each model declares (k_s(T), k_f(T), the mean free
    // path, radiation's solid-series weight, a plug-in's own).
    let gas_t_dependent = {
        let table = sim.world.resource::<ThermalTable>();
        models.iter().any(|m| m.links_depend_on_temperature(table))
    };
    // Particles with no conducting path to either layer (loose particles of an unsettled bed) are
    // held at their temperature and counted; they carry no heat.
    let mut fixed = fixed;
    let isolated = pin_isolated(sim.world.resource::<HeatLinks>(), &mut fixed, &initial);
    if isolated > 0 {
        eprintln!("warning: Thermal: {isolated} particle(s) have no conducting path to the hot or cold layer; held at their initial temperature");
        sim.world.resource_mut::<FixedTemperatures>().value = fixed.clone();
    }
    sim.world.resource_mut::<HeatLinks>().frozen = true;
    let bound = thermal_step_bound_in(&sim.world);
    let start = Instant::now();
    let mut res_solver = String::new();
    let (mut iterations, mut outer, mut residual, mut steps, mut dt_th) = (0usize, 0usize, 0.0, 0u64, 0.0);
    match method {
        ThermalMethod::Steady => {
            // Links that do not depend on temperature are built once: the frozen bed's contact
            // records are then not read while the network is solved (the measurement records them
            // again), and their memory serves the solver.
            if !gas_t_dependent {
                drop(std::mem::take(&mut sim.world.resource_mut::<thermobed_systems::contacts::ContactList>().chunks));
            }
            let solver_tolerance = s.heat.as_ref().map_or(1e-12, |h| h.solver_tolerance);
            let mut t_prev: Option<Vec<f64>> = Some(profile_guess);
            for picard in 0..20 {
                let sol = {
                    let links = sim.world.resource::<HeatLinks>();
                    let source = links.total_source(n);
                    let p = SteadyProblem {
                        n,
                        linear: &links.sets,
                        radiation: links.radiation.as_ref(),
                        fixed: &fixed,
                        source: (!links.sources.is_empty()).then_some(&source[..]),
                    };
                    // The straight profile starts a linear solve; with radiation, Newton's method
                    // starts from its own linearised solve.
                    let mut initial = t_prev.take();
                    if picard == 0 && p.radiation.is_some_and(|r| !r.is_empty()) {
                        initial = None;
                    }
                    let opts = SolverOptions { initial, tolerance: solver_tolerance, ..Default::default() };
                    let sol =
                        solve_steady(&p, &opts).map_err(|e| anyhow::anyhow!("Thermal: steady solve failed: {e}"))?;
                    t_prev = opts.initial;
                    sol
                };
                iterations += sol.iterations;
                outer += sol.outer_iterations.max(1);
                residual = sol.residual;
                res_solver = sol.method.to_string();
                set_temperatures(&mut sim.world, &sol.temperature);
                let change = match &t_prev {
                    Some(tp) if picard > 0 => {
                        tp.iter().zip(&sol.temperature).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max)
                    }
                    _ => f64::INFINITY,
                };
                t_prev = Some(sol.temperature);
                if !gas_t_dependent || change < solver_tolerance.max(1e-9) * (hot - cold) {
                    break;
                }
                // k_s(T), k_f(T): rebuild the links at the new temperatures (Picard).
                if picard == 19 {
                    eprintln!(
                        "warning: Thermal: the k(T) iteration did not settle in 20 passes (last change {change:.3e} K)"
                    );
                }
                rebuild_links(sim, &mut schedule);
                res_solver = format!("{res_solver}+picard-k(T)");
            }
        }
        ThermalMethod::Transient { steps: max_steps, fraction, tolerance } => {
            dt_th = fraction * bound;
            sim.world.resource_mut::<ThermalClock>().dt = dt_th;
            res_solver = "explicit-euler".to_string();
            let pb = crate::sim::Progress::new("thermal", *max_steps);
            let mut last_q = f64::NAN;
            let z_mid = 0.5 * (lay.z_hot + lay.z_cold);
            while steps < *max_steps {
                schedule.run(&mut sim.world);
                steps += 1;
                if gas_t_dependent && steps % 1000 == 0 {
                    rebuild_links(sim, &mut schedule);
                }
                if steps % 1000 == 0 {
                    pb.set(steps);
                    let recording = sim.world.contains_resource::<thermobed_record::Recorder>();
                    if *tolerance > 0.0 || recording {
                        let b = thermobed_systems::bodies::with_poses(&sim.world);
                        let q: f64 =
                            plane_flows(&b, sim.world.resource::<HeatLinks>(), &b.temperature, z_mid).iter().sum();
                        if recording {
                            // The running ETC estimate, on the `step` timeline after the mechanics'
                            // steps, and the thermal time on `sim_time`.
                            let (area, span) = (
                                sim.world.resource::<Domain>().size.x * sim.world.resource::<Domain>().size.y,
                                lay.z_max - lay.z_min - 2.0 * layers_d * lay.diameter,
                            );
                            let step0 = sim.world.resource::<thermobed_systems::timestep::SimClock>().step;
                            let etc = q * span / (area * (hot - cold));
                            let t_th = steps as f64 * dt_th;
                            crate::record::with(&mut sim.world, |rec, _| {
                                rec.set_time(step0 + steps, t_th);
                                rec.log_scalar("thermal/etc_estimate_w_per_m_k", etc)
                            });
                        }
                        if *tolerance > 0.0 && (q - last_q).abs() <= tolerance * q.abs() {
                            break;
                        }
                        last_q = q;
                    }
                }
            }
            pb.finish(steps);
            // Refresh the snapshot so the measurement sees the final temperatures.
            schedule.run(&mut sim.world);
            steps += 1;
        }
    }
    let solve_time = start.elapsed().as_secs_f64();
    // Measurement at the final temperatures (set into the snapshot by the solve, or by the last
    // thermal step). It reads the links and the snapshot, not the contact list: that is recorded
    // again by whatever reads it next (a run's closing statistics, the next phase).
    crate::sim::refresh_snapshot(&mut sim.world);
    let mut m =
        with_snapshot(&mut sim.world, |b, world| measure(b, world, &lay, &fixed, hot, cold, layers_d, profile))?;
    // Every registered path has a share, 0 where the scene does not have it.
    for p in registry.paths() {
        m.path_fractions.entry(p).or_insert(serde_json::json!(0.0));
    }
    Ok(ThermalResults {
        etc_w_per_m_k: m.etc,
        etc_gradient_w_per_m_k: m.etc_gradient,
        etc_hot_layer_w_per_m_k: m.etc_hot_layer,
        etc_over_k_fluid: m.etc / m.kf,
        k_fluid_w_per_m_k: m.kf,
        path_fractions: m.path_fractions,
        heat_flow_w: m.q_mid,
        energy_imbalance: m.energy_imbalance,
        heat_out_of_hot_w: m.out_hot,
        heat_into_cold_w: m.into_cold,
        solver: res_solver,
        iterations,
        outer_iterations: outer,
        residual,
        thermal_steps: steps,
        thermal_time_step_s: dt_th,
        thermal_step_bound_s: bound,
        links: m.links,
        link_conductance_w_per_k: m.link_g,
        isolated_particles: isolated,
        layers: lay,
        solve_time_s: solve_time,
        link_time_s: link_time,
        porosity,
        gas_gap_model: sim.world.get_resource::<GasGap>().map(|g| format!("{:?}", g.model)),
        mean_free_path_m: sim
            .world
            .resource::<ThermalTable>()
            .rarefaction
            .map(|r| r.mean_free_path(0.5 * (hot + cold))),
        jump_distance_m: sim
            .world
            .resource::<ThermalTable>()
            .rarefaction
            .map(|r| 2.0 * r.jump_distance(0.5 * (hot + cold))),
    })
}

/// What the measurement at the final temperatures gives (fields as in [`ThermalResults`]).
struct Measurement {
    etc: f64,
    etc_gradient: f64,
    etc_hot_layer: f64,
    kf: f64,
    path_fractions: serde_json::Map<String, serde_json::Value>,
    q_mid: f64,
    energy_imbalance: f64,
    out_hot: f64,
    into_cold: f64,
    links: serde_json::Map<String, serde_json::Value>,
    link_g: serde_json::Map<String, serde_json::Value>,
}

/// `f` of the world's snapshot [`Bodies`] with its poses filled in index order, and of the world:
/// the snapshot is taken out and put back (a copy would be a bed's worth of memory).
fn with_snapshot<R>(world: &mut World, f: impl FnOnce(&Bodies, &World) -> R) -> R {
    let mut b = std::mem::take(&mut *world.resource_mut::<Bodies>());
    let kept = std::mem::replace(&mut b.poses, thermobed_systems::bodies::poses_of(world).into_owned());
    let r = f(&b, world);
    b.poses = kept;
    *world.resource_mut::<Bodies>() = b;
    r
}

/// The ETC (mid-plane, bulk gradient, hot layer), the path shares, the balance across planes and
/// the links of the bed `b` (with its poses) at its final temperatures; writes `profile.csv` when
/// asked.
#[allow(clippy::too_many_arguments)]
fn measure(
    b: &Bodies,
    world: &World,
    lay: &Layers,
    fixed: &[Option<f64>],
    hot: f64,
    cold: f64,
    layers_d: f64,
    profile: Option<&Path>,
) -> Result<Measurement> {
    let links = world.resource::<HeatLinks>();
    let t = &b.temperature;
    let names = set_names(links);
    let z_mid = 0.5 * (lay.z_hot + lay.z_cold);
    // Every plane the measurement and the profile need, in one pass over the links.
    let zs: Vec<f64> = (0..=20).map(|k| lay.z_hot + (lay.z_cold - lay.z_hot) * k as f64 / 20.0).collect();
    let centres = profile.map(|_| profile_centres(lay)).unwrap_or_default();
    let mut all: Vec<(f64, usize)> =
        std::iter::once(z_mid).chain(zs.iter().copied()).chain(centres.iter().copied()).zip(0..).collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let sorted: Vec<f64> = all.iter().map(|p| p.0).collect();
    let mut flows = vec![Vec::new(); all.len()];
    for (f, (_, k)) in plane_flows_at(b, links, t, &sorted).into_iter().zip(&all) {
        flows[*k] = f;
    }
    let centre_flows = flows.split_off(1 + zs.len());
    let mid = &flows[0];
    let q_mid: f64 = mid.iter().sum();
    let mut path_fractions = serde_json::Map::new();
    for (name, q) in names.iter().zip(mid) {
        path_fractions.insert(name.clone(), serde_json::json!(if q_mid != 0.0 { q / q_mid } else { 0.0 }));
    }
    let planes: Vec<f64> = flows[1..].iter().map(|f| f.iter().sum()).collect();
    let (qmin, qmax) = planes.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, c), &q| (a.min(q), c.max(q)));
    let qmean = planes.iter().sum::<f64>() / planes.len() as f64;
    let energy_imbalance = if qmean != 0.0 { (qmax - qmin) / qmean.abs() } else { 0.0 };
    // Heat out of the hot layer / into the cold layer: flows across the layer boundaries (links
    // between a fixed and a free or other-layer particle).
    let (out_hot, into_cold) = layer_flows(links, t, fixed, hot, cold);
    let domain = world.resource::<Domain>().clone();
    let area = domain.size.x * domain.size.y;
    let h_span = lay.z_max - lay.z_min - 2.0 * layers_d * lay.diameter;
    let etc = q_mid * h_span / (area * (hot - cold));
    // Gradient in the central half of the free region.
    let (za, zb) = (lay.z_hot + 0.25 * (lay.z_cold - lay.z_hot), lay.z_cold - 0.25 * (lay.z_cold - lay.z_hot));
    let pts: Vec<(f64, f64)> = (0..b.len())
        .filter(|&i| fixed[i].is_none() && b.poses[i].position.z >= za && b.poses[i].position.z <= zb)
        .map(|i| (b.poses[i].position.z, t[i]))
        .collect();
    let slope = linear_slope(&pts);
    // The bulk value needs a free region deep enough for a gradient (hot below: T falls with z).
    let free_d = (lay.z_cold - lay.z_hot) / lay.diameter;
    let etc_grad = if slope < 0.0 && free_d >= 2.0 && pts.len() >= 3 {
        -q_mid / area / slope
    } else {
        eprintln!(
            "warning: Thermal: no bulk ETC (etc_gradient_w_per_m_k is null): the central half of the free region \
             ({free_d:.2} diameters between the layers, {} free particles in it) gives no falling temperature; \
             a free region of several diameters is needed",
            pts.len()
        );
        f64::NAN
    };
    let kf = world.resource::<ThermalTable>().gas.at(0.5 * (hot + cold));
    let mut link_info = serde_json::Map::new();
    let mut link_g = serde_json::Map::new();
    for s in links.sets.iter().chain(links.radiation.iter()) {
        link_info.insert(s.name.clone(), serde_json::json!(s.len()));
    }
    for s in &links.sets {
        link_g.insert(s.name.clone(), serde_json::json!(s.g.iter().sum::<f64>()));
    }
    if let Some(s) = &links.radiation {
        let g: f64 =
            (0..s.len()).map(|k| 4.0 * s.g[k] * (0.5 * (t[s.i[k] as usize] + t[s.j[k] as usize])).powi(3)).sum();
        link_g.insert(s.name.clone(), serde_json::json!(g));
    }
    if let Some(path) = profile {
        write_profile(path, b, links, fixed, lay, &centre_flows)?;
    }
    Ok(Measurement {
        etc,
        etc_gradient: etc_grad,
        etc_hot_layer: out_hot * h_span / (area * (hot - cold)),
        kf,
        path_fractions,
        q_mid,
        energy_imbalance,
        out_hot,
        into_cold,
        links: link_info,
        link_g,
    })
}

/// Fix every free particle of a connected component (over links with g > 0) that holds no fixed
/// particle at its value in `t`; returns how many.
fn pin_isolated(links: &HeatLinks, fixed: &mut [Option<f64>], t: &[f64]) -> usize {
    let n = fixed.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    for s in links.sets.iter().chain(links.radiation.iter()) {
        for k in 0..s.len() {
            if s.g[k] > 0.0 {
                let (a, b) = (find(&mut parent, s.i[k] as usize), find(&mut parent, s.j[k] as usize));
                if a != b {
                    parent[a] = b;
                }
            }
        }
    }
    let mut anchored = vec![false; n];
    for i in 0..n {
        if fixed[i].is_some() {
            let r = find(&mut parent, i);
            anchored[r] = true;
        }
    }
    let mut count = 0;
    for i in 0..n {
        let r = find(&mut parent, i);
        if fixed[i].is_none() && !anchored[r] {
            fixed[i] = Some(t[i]);
            count += 1;
        }
    }
    count
}

/// Rebuild every link set at the current temperatures (k_f(T)).
fn rebuild_links(sim: &mut Simulation, schedule: &mut Schedule) {
    let dt = sim.world.resource::<ThermalClock>().dt;
    {
        let mut l = sim.world.resource_mut::<HeatLinks>();
        l.frozen = false;
    }
    sim.world.resource_mut::<ThermalClock>().dt = 0.0;
    // Fixed particles keep their values; a zero step leaves the free ones as they are.
    schedule.run(&mut sim.world);
    sim.world.resource_mut::<ThermalClock>().dt = dt;
    sim.world.resource_mut::<HeatLinks>().frozen = true;
}

fn layer_flows(links: &HeatLinks, t: &[f64], fixed: &[Option<f64>], hot: f64, cold: f64) -> (f64, f64) {
    let is = |i: usize, v: f64| fixed[i] == Some(v);
    let (mut out_hot, mut into_cold) = (0.0, 0.0);
    let mut add = |i: usize, j: usize, q_ij: f64| {
        // q_ij: heat from i to j.
        if is(i, hot) && !is(j, hot) {
            out_hot += q_ij;
        }
        if is(j, hot) && !is(i, hot) {
            out_hot -= q_ij;
        }
        if is(j, cold) && !is(i, cold) {
            into_cold += q_ij;
        }
        if is(i, cold) && !is(j, cold) {
            into_cold -= q_ij;
        }
    };
    for s in &links.sets {
        for k in 0..s.len() {
            let (i, j) = (s.i[k] as usize, s.j[k] as usize);
            add(i, j, s.g[k] * (t[i] - t[j]));
        }
    }
    if let Some(s) = &links.radiation {
        for k in 0..s.len() {
            let (i, j) = (s.i[k] as usize, s.j[k] as usize);
            add(i, j, s.g[k] * (t[i].powi(4) - t[j].powi(4)));
        }
    }
    (out_hot, into_cold)
}

fn linear_slope(pts: &[(f64, f64)]) -> f64 {
    let n = pts.len() as f64;
    if pts.len() < 2 {
        return 0.0;
    }
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    if sxx > 0.0 {
        sxy / sxx
    } else {
        0.0
    }
}

/// Write each particle's temperature (ECS components) from `t` (by particle index).
pub fn set_temperatures(world: &mut World, t: &[f64]) {
    let mut q = world.query::<(&ParticleIndex, &mut Temperature)>();
    for (idx, mut temp) in q.iter_mut(world) {
        if let Some(v) = t.get(idx.0 as usize) {
            temp.0 = *v;
        }
    }
    if let Some(mut b) = world.get_resource_mut::<Bodies>() {
        let b = b.bypass_change_detection();
        for (bt, v) in b.temperature.iter_mut().zip(t) {
            *bt = *v;
        }
    }
}

/// `profile.csv`: by height bins of half a diameter, the mean temperature of the particles with
/// centres in the bin and the heat flow through the bin's mid-plane, per path and in total.
/// The centres of the profile's bins (half a diameter each, from the bottom of the bed).
fn profile_centres(lay: &Layers) -> Vec<f64> {
    let (dz, nb) = profile_bins(lay);
    (0..nb).map(|k| 0.5 * ((lay.z_min + k as f64 * dz) + (lay.z_min + (k + 1) as f64 * dz))).collect()
}

/// Width [m] and number of the profile's bins.
fn profile_bins(lay: &Layers) -> (f64, usize) {
    let dz = 0.5 * lay.diameter;
    (dz, (((lay.z_max - lay.z_min) / dz).ceil() as usize).max(1))
}

/// `profile.csv`: per bin, its particles, the fixed ones, their mean temperature and the heat flow
/// through the bin's centre per path (`all_flows`, as [`plane_flows_at`] gives at
/// [`profile_centres`]).
fn write_profile(
    path: &Path,
    b: &Bodies,
    links: &HeatLinks,
    fixed: &[Option<f64>],
    lay: &Layers,
    all_flows: &[Vec<f64>],
) -> Result<()> {
    let (dz, nb) = profile_bins(lay);
    let names = set_names(links);
    let mut out = String::new();
    write!(out, "z_m,particles,fixed,mean_temperature_k,heat_flow_w").ok();
    for nm in &names {
        write!(out, ",heat_flow_{nm}_w").ok();
    }
    out.push('\n');
    let bounds = |k: usize| (lay.z_min + k as f64 * dz, lay.z_min + (k + 1) as f64 * dz);
    // Particles by bin, in index order (one pass).
    let mut bins: Vec<Vec<usize>> = vec![Vec::new(); nb];
    for i in 0..b.len() {
        let z = b.poses[i].position.z;
        let k = ((z - lay.z_min) / dz).floor();
        if k >= 0.0 && (k as usize) < nb {
            // The bin by the same comparisons as its bounds (floor may land one off at an edge).
            let mut k = k as usize;
            while k > 0 && z < bounds(k).0 {
                k -= 1;
            }
            while k + 1 < nb && z >= bounds(k).1 {
                k += 1;
            }
            if z >= bounds(k).0 && z < bounds(k).1 {
                bins[k].push(i);
            }
        }
    }
    let centres = profile_centres(lay);
    for k in 0..nb {
        let zc = centres[k];
        let idx = &bins[k];
        let nfix = idx.iter().filter(|&&i| fixed[i].is_some()).count();
        let mean = if idx.is_empty() {
            f64::NAN
        } else {
            idx.iter().map(|&i| b.temperature[i]).sum::<f64>() / idx.len() as f64
        };
        let flows = &all_flows[k];
        write!(out, "{zc:.6e},{},{nfix},{mean:.10e},{:.10e}", idx.len(), flows.iter().sum::<f64>()).ok();
        for q in flows {
            write!(out, ",{q:.10e}").ok();
        }
        out.push('\n');
    }
    crate::files::write_atomic(path, out)?;
    Ok(())
}

/// The thermal state: layers, the particles' temperatures, the contact network coloured by its
/// heat flow [W], and the ETC with the path shares as values.
pub fn record_state(world: &mut World, r: &ThermalResults) {
    crate::record::frame(world);
    let lay = r.layers;
    crate::record::with(world, |rec, w| {
        let d = w.resource::<thermobed_systems::walls::Domain>();
        rec.log_layers("bed/layers", (lay.z_min, lay.z_hot), (lay.z_cold, lay.z_max), (d.size.x, d.size.y))?;
        let b = w.resource::<thermobed_systems::bodies::Bodies>();
        let poses = thermobed_systems::bodies::poses_of(w);
        if let Some(links) = w.get_resource::<thermobed_systems::thermal::HeatLinks>() {
            let mut seg = Vec::new();
            let mut q = Vec::new();
            for s in &links.sets {
                for k in 0..s.len() {
                    let (i, j) = (s.i[k] as usize, s.j[k] as usize);
                    let (pi, pj) = (poses[i].position, poses[j].position);
                    let pj = pi + d.min_image(pj - pi);
                    seg.push((pi, pj));
                    q.push((s.g[k] * (b.temperature[i] - b.temperature[j])).abs());
                }
            }
            if !seg.is_empty() {
                let qmax = q.iter().copied().fold(0.0, f64::max).max(1e-300);
                let radius = 0.05 * lay.diameter;
                rec.log_contacts("bed/heat_network", &seg, &q, thermobed_record::ColorScale::new(0.0, qmax), radius)?;
            }
        }
        rec.log_scalar("thermal/etc_w_per_m_k", r.etc_w_per_m_k)?;
        rec.log_scalar("thermal/etc_gradient_w_per_m_k", r.etc_gradient_w_per_m_k)?;
        for (name, v) in &r.path_fractions {
            rec.log_scalar(&format!("thermal/path_fraction/{name}"), v.as_f64().unwrap_or(0.0))?;
        }
        // Mean temperature by height: hot layer, bulk, cold layer.
        let mean = |f: &dyn Fn(f64) -> bool| {
            let v: Vec<f64> = (0..b.len()).filter(|&i| f(poses[i].position.z)).map(|i| b.temperature[i]).collect();
            if v.is_empty() {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        rec.log_scalar("thermal/mean_temperature_k/hot_layer", mean(&|z| z < lay.z_hot))?;
        rec.log_scalar("thermal/mean_temperature_k/bulk", mean(&|z| z >= lay.z_hot && z <= lay.z_cold))?;
        rec.log_scalar("thermal/mean_temperature_k/cold_layer", mean(&|z| z > lay.z_cold))?;
        rec.log_text(
            thermobed_record::Level::Info,
            &format!("thermal: ETC {:.5} W/(m K) ({}), paths {:?}", r.etc_w_per_m_k, r.solver, r.path_fractions),
        )
    });
}

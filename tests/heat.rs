//! Heat transfer at the engine level (PHYSICS.md §3–§5): every check goes through the ECS path
//! systems (`contact_conduction`, `gas_gap_conduction`, `radiation_exchange` writing `HeatLinks`),
//! `heat_rates`/`integrate_temperature` and the `Thermal` phase (`run_thermal`). Reference values
//! are derived here from the formulas (Batchelor–O'Brien, the exact lattice network, the analytic
//! two-body decay) or taken from the correlations module (ZBS) for the bed-level comparisons.
//!
//! The random sphere bed (d = 1 mm soft glass, Pack phase) is settled once and shared by the tests
//! that need it (`settled_bed`).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::OnceLock;
use std::time::Instant;

use thermobed::packing::{import_packing, packing_stats, read_packing, PackingRow};
use thermobed::run::{refresh_contacts, run_scenario, RunOptions};
use thermobed::scenario::{self, Scenario, ThermalMethod};
use thermobed::sim::Simulation;
use thermobed::systems::bevy_ecs::schedule::Schedule;
use thermobed::systems::bodies::{spawn_particle, Bodies};
use thermobed::systems::broadphase::NeighborList;
use thermobed::systems::components::{ParticleIndex, Pose, Shape, Temperature, Velocity};
use thermobed::systems::heat::correlations::{zbs_with_radiation, zehner_bauer_schlunder};
use thermobed::systems::heat::library;
use thermobed::systems::heat::network::LinkSet;
use thermobed::systems::prelude::{DQuat, DVec3};
use thermobed::systems::thermal::{HeatLinks, ThermalClock, ThermalTable, CONTACT, GAS_GAP, RADIATION};
use thermobed::thermal::{install_heat, run_thermal, thermal_schedule, thermal_step_bound_in, ThermalResults};

// ---------------------------------------------------------------------------------------------
// Scenario text and hand-built worlds.

/// A material: soft glass (E = 5e7 as the quickstart) with the given thermal properties.
fn material(name: &str, k: f64, cp: f64, extra: &str) -> String {
    format!(
        "(name: \"{name}\", density: 2500.0, youngs_modulus: 5e7, poisson_ratio: 0.3, conductivity: Some({k:?}), \
         heat_capacity: Some({cp:?}), emissivity: Some(0.9){extra})"
    )
}

fn scenario_text(size: [f64; 3], materials: &[String], particles: &str, heat: &str, phases: &str) -> String {
    format!(
        "Scenario(
    name: \"heat-test\",
    seed: 15485863,
    domain: (size: ({:?}, {:?}, {:?}), periodic: (true, true), lid: false),
    gravity: (0.0, 0.0, -9.81),
    materials: [{}],
    contact: (damping: Restitution(0.3), friction: 0.5, rolling_friction: 0.0),
    time_step: Auto(fraction: 0.2),
    particles: [{particles}],
    heat: {heat},
    phases: {phases},
)",
        size[0],
        size[1],
        size[2],
        materials.join(", ")
    )
}

fn parse(text: &str) -> Scenario {
    scenario::parse(text, "heat-test").unwrap_or_else(|e| panic!("scenario does not parse: {e}\n{text}"))
}

/// `heat:` RON: gas conductivity law, contact conduction (RON or "None"), gas gap, radiation.
fn heat_text(gas_k: &str, contact: &str, gas_gap: &str, radiation: &str) -> String {
    format!(
        "Some((gas: \"air\", gas_conductivity: {gas_k}, contact_conduction: {contact}, gas_gap: {gas_gap}, \
         radiation: {radiation}))"
    )
}

const CONTACT_ON: &str = "Some((stiffness_correction: None))";
const VORONOI: &str = "Some(VoronoiCone())";
const LENS: &str = "Some(FluidLens())";
const RAD_ON: &str = "Some((neighbourhood: 1.5))";

/// One particle of a hand-built world.
#[derive(Clone, Copy, Debug)]
struct Part {
    shape: Shape,
    position: DVec3,
    orientation: DQuat,
    material: u16,
    temperature: f64,
}

fn sphere(r: f64, p: DVec3, material: u16, t: f64) -> Part {
    Part { shape: Shape::Sphere { radius: r }, position: p, orientation: DQuat::IDENTITY, material, temperature: t }
}

fn world(s: &Scenario, parts: &[Part]) -> Simulation {
    let mut sim = Simulation::new(s, false);
    for p in parts {
        let rho = s.materials[p.material as usize].density;
        spawn_particle(
            &mut sim.world,
            p.shape,
            Pose { position: p.position, orientation: p.orientation },
            Velocity::default(),
            p.material,
            rho,
            p.temperature,
        );
    }
    sim.set_time_step(s, 0.0).unwrap();
    sim
}

/// Install heat, record the pairs the paths need, build the links once with
/// a zero step and freeze them; returns the thermal-only step schedule.
fn build_links(sim: &mut Simulation, s: &Scenario, porosity: f64) -> Schedule {
    let models = install_heat(sim, s, porosity).unwrap();
    refresh_contacts(&mut sim.world);
    // Record generously (two largest equivalent radii): each path filters pairs by its own reach,
    // so this does not change any link.
    let gap = 2.0 * sim.world.resource::<Bodies>().shape.iter().map(|s| s.equivalent_radius()).fold(0.0, f64::max);
    {
        let mut l = sim.world.resource_mut::<NeighborList>();
        l.near_gap = l.near_gap.max(gap);
    }
    refresh_contacts(&mut sim.world);
    let mut sch = thermal_schedule(&models);
    sim.world.resource_mut::<ThermalClock>().dt = 0.0;
    sch.run(&mut sim.world);
    sim.world.resource_mut::<HeatLinks>().frozen = true;
    sch
}

/// Particle temperatures (ECS components) by index.
fn temperatures(sim: &mut Simulation) -> Vec<f64> {
    let mut v: Vec<(u32, f64)> =
        sim.world.query::<(&ParticleIndex, &Temperature)>().iter(&sim.world).map(|(i, t)| (i.0, t.0)).collect();
    v.sort_by_key(|x| x.0);
    v.into_iter().map(|x| x.1).collect()
}

/// Heat capacities m c_p [J/K] by index.
fn capacities(sim: &Simulation) -> Vec<f64> {
    let b = sim.world.resource::<Bodies>();
    let t = sim.world.resource::<ThermalTable>();
    (0..b.len()).map(|i| b.mass[i] * t.heat_capacity[b.material[i] as usize]).collect()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// Links of a set as a map (i, j) → g.
fn link_map(s: &LinkSet) -> BTreeMap<(u32, u32), f64> {
    (0..s.len()).map(|k| ((s.i[k].min(s.j[k]), s.i[k].max(s.j[k])), s.g[k])).collect()
}

/// Porosity of the frozen bed as the `Thermal` phase of a scenario measures it.
fn porosity(sim: &mut Simulation) -> f64 {
    refresh_contacts(&mut sim.world);
    1.0 - packing_stats(&mut sim.world).packing_fraction
}

fn thermal(sim: &mut Simulation, s: &Scenario, hot: f64, cold: f64, method: ThermalMethod) -> ThermalResults {
    let eps = porosity(sim);
    run_thermal(sim, s, hot, cold, 2.0, &method, eps, None).unwrap_or_else(|e| panic!("Thermal failed: {e:#}"))
}

/// Deterministic pseudo-random numbers in [0, 1) (SplitMix64).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn sym(&mut self) -> f64 {
        2.0 * self.next() - 1.0
    }
    fn quat(&mut self) -> DQuat {
        DQuat::from_xyzw(self.sym(), self.sym(), self.sym(), self.sym()).normalize()
    }
}

// ---------------------------------------------------------------------------------------------
// Two spheres.

/// Two unequal spheres of different conductivities touching along an oblique axis.
fn two_spheres(contact: &str, extra_b: &str, t: [f64; 2]) -> (Scenario, Simulation, f64, f64) {
    let mats = [material("a", 1.0, 750.0, ""), material("b", 3.0, 900.0, extra_b)];
    let s = parse(&scenario_text([0.02; 3], &mats, "", &heat_text("None", contact, "None", "None"), "[]"));
    let (r1, r2, delta) = (1.0e-3, 0.6e-3, 2.0e-6);
    let n = DVec3::new(1.0, 2.0, 2.0).normalize();
    let x1 = DVec3::new(0.007, 0.006, 0.008);
    let x2 = x1 + n * (r1 + r2 - delta);
    let sim = world(&s, &[sphere(r1, x1, 0, t[0]), sphere(r2, x2, 1, t[1])]);
    // Overlap as the geometry has it (the positions as stored).
    let delta_geom = r1 + r2 - (x2 - x1).length();
    let r_star = r1 * r2 / (r1 + r2);
    (s, sim, r_star, delta_geom)
}

/// Batchelor–O'Brien through the whole system path: G = 4 r_c/(1/k_i + 1/k_j), r_c = √(R* δ); and
/// with the static stiffness correction r_c (E*_sim/E*_real)^{1/3}.
#[test]
fn two_touching_spheres_batchelor_obrien() {
    let (s, mut sim, r_star, delta) = two_spheres(CONTACT_ON, "", [310.0, 300.0]);
    build_links(&mut sim, &s, 0.4);
    let links = sim.world.resource::<HeatLinks>();
    let set = links.set(CONTACT).expect("no contact link set");
    assert_eq!(set.len(), 1, "one contact link expected");
    let expected = 4.0 * (r_star * delta).sqrt() / (1.0 / 1.0 + 1.0 / 3.0);
    let g = set.g[0];
    println!("two spheres: G = {g:.15e} W/K, Batchelor-O'Brien {expected:.15e}, rel {:.2e}", rel(g, expected));
    assert!(rel(g, expected) < 1e-12, "contact conductance {g:e} vs {expected:e}");

    // Static correction with material b's real modulus 7e10 (a's real modulus = its E).
    let (s, mut sim, r_star, delta) =
        two_spheres("Some((stiffness_correction: Static))", ", real_youngs_modulus: Some(7e10)", [310.0, 300.0]);
    build_links(&mut sim, &s, 0.4);
    let g = sim.world.resource::<HeatLinks>().set(CONTACT).unwrap().g[0];
    let es = |ea: f64, eb: f64| 1.0 / ((1.0 - 0.09) / ea + (1.0 - 0.09) / eb);
    let factor = (es(5e7, 5e7) / es(5e7, 7e10)).powf(1.0 / 3.0);
    let expected = 4.0 * (r_star * delta).sqrt() * factor / (1.0 / 1.0 + 1.0 / 3.0);
    println!("two spheres, Static correction (factor {factor:.6}): G = {g:.15e}, expected {expected:.15e}");
    assert!(rel(g, expected) < 1e-12, "corrected contact conductance {g:e} vs {expected:e}");
}

/// Two frozen spheres, contact conduction only: ΔT(t) = ΔT₀ exp(−G t (1/C_i + 1/C_j)), and the heat
/// content is conserved. Forward Euler's relative error is ≈ λt·λΔt/2: λΔt = 2e-5 keeps it below
/// 3e-5 up to λt = 3.
#[test]
fn two_spheres_transient_decay() {
    let (s, mut sim, _, _) = two_spheres(CONTACT_ON, "", [310.0, 300.0]);
    let mut sch = build_links(&mut sim, &s, 0.4);
    let g = sim.world.resource::<HeatLinks>().set(CONTACT).unwrap().g[0];
    let c = capacities(&sim);
    let lambda = g * (1.0 / c[0] + 1.0 / c[1]);
    let dt = 2e-5 / lambda;
    sim.world.resource_mut::<ThermalClock>().dt = dt;
    let t0 = temperatures(&mut sim);
    let (dt0, e0) = (t0[0] - t0[1], c[0] * t0[0] + c[1] * t0[1]);
    let mut steps = 0u64;
    let mut worst: f64 = 0.0;
    for lt in [0.1, 0.5, 1.0, 2.0, 3.0] {
        let target = (lt / (lambda * dt)).round() as u64;
        while steps < target {
            sch.run(&mut sim.world);
            steps += 1;
        }
        let t = temperatures(&mut sim);
        let got = (t[0] - t[1]) / dt0;
        let exact = (-lambda * steps as f64 * dt).exp();
        let e = c[0] * t[0] + c[1] * t[1];
        println!(
            "decay: λt = {lt}: ΔT/ΔT0 = {got:.10}, exp = {exact:.10}, rel {:.2e}; heat content rel change {:.1e}",
            rel(got, exact),
            rel(e, e0)
        );
        worst = worst.max(rel(got, exact));
        assert!(rel(got, exact) < 1e-4, "ΔT/ΔT0 {got} vs {exact} at λt = {lt}");
        assert!(rel(e, e0) < 1e-13, "heat content changed by {:e}", rel(e, e0));
    }
    println!("decay: G = {g:.6e} W/K, C = {:.4e}, {:.4e} J/K, λ = {lambda:.4e} 1/s, worst rel {worst:.2e}", c[0], c[1]);
}

// ---------------------------------------------------------------------------------------------
// Ellipsoid sphere limit.

/// A 4 × 4 × 3 jittered lattice of equal spheres (some touching, some just apart), as spheres or as
/// `Ellipsoid { semi_axes: splat(r) }` with random orientations.
fn jittered_lattice(ellipsoid: bool) -> (Vec<Part>, [f64; 3]) {
    let r = 0.5e-3;
    let sp = 2.0 * r * 0.998;
    let mut rng = Rng(17);
    let (nx, nz) = (4, 3);
    let size = [nx as f64 * sp, nx as f64 * sp, 0.02];
    let mut v = Vec::new();
    for k in 0..nz {
        for j in 0..nx {
            for i in 0..nx {
                let p = DVec3::new((i as f64 + 0.5) * sp, (j as f64 + 0.5) * sp, r * 1.5 + k as f64 * sp)
                    + DVec3::new(rng.sym(), rng.sym(), rng.sym()) * 0.012 * r;
                let q = rng.quat();
                let t = 300.0 + 400.0 * rng.next();
                let shape = if ellipsoid {
                    Shape::Ellipsoid { semi_axes: DVec3::splat(r) }
                } else {
                    Shape::Sphere { radius: r }
                };
                v.push(Part {
                    shape,
                    position: p,
                    orientation: if ellipsoid { q } else { DQuat::IDENTITY },
                    material: 0,
                    temperature: t,
                });
            }
        }
    }
    (v, size)
}

/// Every path (contact, both gas-gap models, radiation) of an ellipsoid bed with equal semi-axes
/// gives the sphere bed's links to round-off, and so does the steady ETC.
#[test]
fn ellipsoid_sphere_limit_every_path() {
    let mut worst: BTreeMap<String, f64> = BTreeMap::new();
    for gas_gap in [VORONOI, LENS] {
        let heat = heat_text("None", CONTACT_ON, gas_gap, RAD_ON);
        let mut maps = Vec::new();
        let mut etcs = Vec::new();
        for ell in [false, true] {
            let (parts, size) = jittered_lattice(ell);
            let s = parse(&scenario_text(size, &[material("glass", 1.0, 750.0, "")], "", &heat, "[]"));
            let mut sim = world(&s, &parts);
            build_links(&mut sim, &s, 0.42);
            let l = sim.world.resource::<HeatLinks>().clone();
            maps.push([
                link_map(l.set(CONTACT).unwrap()),
                link_map(l.set(GAS_GAP).unwrap()),
                link_map(l.radiation.as_ref().unwrap()),
            ]);
            let mut sim = world(&s, &parts);
            let r = run_thermal(&mut sim, &s, 700.0, 300.0, 1.0, &ThermalMethod::Steady, 0.42, None).unwrap();
            etcs.push(r.etc_w_per_m_k);
        }
        for (k, name) in [CONTACT, GAS_GAP, RADIATION].iter().enumerate() {
            let (a, b) = (&maps[0][k], &maps[1][k]);
            assert!(a.len() > 5, "{name}: only {} links in the sphere bed", a.len());
            assert_eq!(
                a.keys().collect::<Vec<_>>(),
                b.keys().collect::<Vec<_>>(),
                "{name} ({gas_gap}): the ellipsoid bed links other pairs than the sphere bed"
            );
            let w = a.iter().map(|(key, g)| rel(b[key], *g)).fold(0.0, f64::max);
            println!("sphere limit {gas_gap} {name}: {} links, max rel diff {w:.2e}", a.len());
            let e = worst.entry(format!("{name} {gas_gap}")).or_insert(0.0);
            *e = e.max(w);
            assert!(w < 1e-9, "{name} ({gas_gap}): ellipsoid vs sphere link differs by {w:e}");
        }
        println!(
            "sphere limit {gas_gap}: ETC sphere {:.12e}, ellipsoid {:.12e} W/mK, rel {:.2e}",
            etcs[0],
            etcs[1],
            rel(etcs[1], etcs[0])
        );
        assert!(rel(etcs[1], etcs[0]) < 1e-9, "ETC of the ellipsoid bed {} vs spheres {}", etcs[1], etcs[0]);
    }
}

// ---------------------------------------------------------------------------------------------
// Isolated ellipsoid bed: conservation.

/// Triaxial ellipsoids (semi-axes 0.6, 0.5, 0.4 mm) on a tilted, jittered 4 × 4 × 4 lattice.
fn ellipsoid_lattice(seed: u64) -> (Vec<Part>, [f64; 3]) {
    let ax = DVec3::new(0.6e-3, 0.5e-3, 0.4e-3);
    let sp = 2.0 * ax * 0.995;
    let mut rng = Rng(seed);
    let n = 4;
    let size = [n as f64 * sp.x, n as f64 * sp.y, 0.02];
    let mut v = Vec::new();
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let p = DVec3::new((i as f64 + 0.5) * sp.x, (j as f64 + 0.5) * sp.y, ax.z * 1.5 + k as f64 * sp.z)
                    + DVec3::new(rng.sym(), rng.sym(), rng.sym()) * 0.01e-3;
                let tilt = DQuat::from_scaled_axis(DVec3::new(rng.sym(), rng.sym(), rng.sym()) * 0.04);
                v.push(Part {
                    shape: Shape::Ellipsoid { semi_axes: ax },
                    position: p,
                    orientation: tilt,
                    material: 0,
                    temperature: 300.0 + 900.0 * rng.next(),
                });
            }
        }
    }
    (v, size)
}

/// No fixed layers, random temperatures 300–1200 K, contact + Voronoi gas gap (k_f(T), links
/// rebuilt every 500 steps) + radiation: Σ m c_p T stays constant within 1e-10 over 10⁴ steps.
#[test]
fn isolated_ellipsoid_bed_conserves_heat() {
    let (parts, size) = ellipsoid_lattice(5);
    let s = parse(&scenario_text(
        size,
        &[material("glass", 1.0, 750.0, "")],
        "",
        &heat_text("None", CONTACT_ON, VORONOI, RAD_ON),
        "[]",
    ));
    let mut sim = world(&s, &parts);
    let mut sch = build_links(&mut sim, &s, 0.4);
    let c = capacities(&sim);
    let (nc, ng, nr) = {
        let l = sim.world.resource::<HeatLinks>();
        (l.set(CONTACT).unwrap().len(), l.set(GAS_GAP).unwrap().len(), l.radiation.as_ref().unwrap().len())
    };
    assert!(nc > 50 && ng > nc && nr > nc, "links: contact {nc}, gas gap {ng}, radiation {nr}");
    let bound = thermal_step_bound_in(&sim.world);
    sim.world.resource_mut::<ThermalClock>().dt = 0.9 * bound;
    let t0 = temperatures(&mut sim);
    let heat = |t: &[f64]| t.iter().zip(&c).map(|(t, c)| t * c).sum::<f64>();
    let spread = |t: &[f64]| {
        t.iter().copied().fold(f64::NEG_INFINITY, f64::max) - t.iter().copied().fold(f64::INFINITY, f64::min)
    };
    let e0 = heat(&t0);
    let mut worst: f64 = 0.0;
    for step in 1..=10_000u32 {
        sch.run(&mut sim.world);
        if step % 500 == 0 {
            // k_f(T) and the radiation links at the new temperatures.
            sim.world.resource_mut::<HeatLinks>().frozen = false;
            sch.run(&mut sim.world);
            sim.world.resource_mut::<HeatLinks>().frozen = true;
            let t = temperatures(&mut sim);
            worst = worst.max(rel(heat(&t), e0));
        }
    }
    let t = temperatures(&mut sim);
    worst = worst.max(rel(heat(&t), e0));
    println!(
        "isolated ellipsoid bed: {} particles, links contact {nc} gas {ng} radiation {nr}, dt {:.3e} s, \
         spread {:.1} K -> {:.3} K, max rel change of Σ m c_p T {worst:.2e}",
        t.len(),
        0.9 * bound,
        spread(&t0),
        spread(&t)
    );
    assert!(spread(&t) < 0.2 * spread(&t0), "the bed did not equilibrate: spread {} K", spread(&t));
    assert!(t.iter().all(|&x| x > 0.0 && x.is_finite()));
    assert!(worst < 1e-10, "heat content changed by {worst:e} (relative)");
}

// ---------------------------------------------------------------------------------------------
// Simple cubic lattice: the exact network.

/// Columns of series chains. With the layer definition (centres below z_min + 2d hot, above
/// z_max − 2d cold) layers 0, 1 are hot and nz−2, nz−1 cold, so each column is a chain of nz − 3
/// links G = 2 k √(R δ/2) between T_hot and T_cold, lateral links carry nothing:
/// ETC = G H / ((nz − 3) s²), H = (nz − 1) s + 2R − 4d, and the gradient ETC is G/s.
#[test]
fn simple_cubic_lattice_exact_network() {
    let (r, k) = (1.0e-3, 1.3);
    let delta = 4.0e-6;
    let sp = 2.0 * r - delta;
    let (nx, nz) = (5usize, 10usize);
    let size = [nx as f64 * sp, nx as f64 * sp, 0.04];
    let mut parts = Vec::new();
    for kz in 0..nz {
        for j in 0..nx {
            for i in 0..nx {
                let p = DVec3::new((i as f64 + 0.5) * sp, (j as f64 + 0.5) * sp, r + 1e-4 + kz as f64 * sp);
                parts.push(sphere(r, p, 0, 300.0));
            }
        }
    }
    let s = parse(&scenario_text(
        size,
        &[material("glass", k, 750.0, "")],
        "",
        &heat_text("None", CONTACT_ON, "None", "None"),
        "[]",
    ));
    // G from the stored geometry (the same subtraction the narrowphase does).
    let g = 2.0 * k * (0.5 * r * (2.0 * r - sp)).sqrt();
    let h = (nz as f64 - 1.0) * sp + 2.0 * r - 8.0 * r;
    let exact = g * h / ((nz as f64 - 3.0) * sp * sp);
    let mut sim = world(&s, &parts);
    let st = thermal(&mut sim, &s, 310.0, 300.0, ThermalMethod::Steady);
    let mut sim = world(&s, &parts);
    let tr =
        thermal(&mut sim, &s, 310.0, 300.0, ThermalMethod::Transient { steps: 20_000, fraction: 0.9, tolerance: 0.0 });
    println!(
        "simple cubic {nx}x{nx}x{nz}: exact ETC {exact:.12e}; steady {:.12e} (rel {:.1e}), gradient {:.12e} vs G/s {:.12e}, \
         hot layer {:.12e}, imbalance {:.1e}, {} contact links; explicit {} steps: {:.12e} (rel to steady {:.1e}); \
         layers hot {} cold {}",
        st.etc_w_per_m_k,
        rel(st.etc_w_per_m_k, exact),
        st.etc_gradient_w_per_m_k,
        g / sp,
        st.etc_hot_layer_w_per_m_k,
        st.energy_imbalance,
        st.links[CONTACT],
        tr.thermal_steps,
        tr.etc_w_per_m_k,
        rel(tr.etc_w_per_m_k, st.etc_w_per_m_k),
        st.layers.hot_particles,
        st.layers.cold_particles,
    );
    assert_eq!(st.layers.hot_particles, 2 * nx * nx);
    assert_eq!(st.layers.cold_particles, 2 * nx * nx);
    assert_eq!(st.links[CONTACT].as_u64(), Some((3 * nx * nx * nz - nx * nx) as u64), "contact links");
    assert!(rel(st.etc_w_per_m_k, exact) < 1e-9, "steady ETC {} vs exact {exact}", st.etc_w_per_m_k);
    assert!(rel(st.etc_hot_layer_w_per_m_k, exact) < 1e-9, "hot-layer ETC {}", st.etc_hot_layer_w_per_m_k);
    assert!(rel(st.etc_gradient_w_per_m_k, g / sp) < 1e-9, "gradient ETC {}", st.etc_gradient_w_per_m_k);
    assert!(st.energy_imbalance < 1e-9, "imbalance {}", st.energy_imbalance);
    assert!(
        rel(tr.etc_w_per_m_k, st.etc_w_per_m_k) < 1e-3,
        "explicit {} vs steady {}",
        tr.etc_w_per_m_k,
        st.etc_w_per_m_k
    );
}

// ---------------------------------------------------------------------------------------------
// The random sphere bed.

/// Bed of the glass tests: 1 mm soft glass (E = 5e7), 1,000 spheres in a 10 × 10 mm column,
/// periodic laterally, poured and settled by a Pack phase (once per test run).
struct Bed {
    rows: Vec<PackingRow>,
    size: [f64; 3],
    settle_s: f64,
}

const BED_D: f64 = 1.0e-3;

fn settled_bed() -> &'static Bed {
    static BED: OnceLock<Bed> = OnceLock::new();
    BED.get_or_init(|| {
        let size = [0.010, 0.010, 0.03];
        let dir = std::env::temp_dir().join(format!("thermobed-heat-bed-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let text = scenario_text(
            size,
            &[material("glass", 1.0, 750.0, "")],
            &format!("(material: \"glass\", shape: Sphere(radius: {:?}), count: 1000, temperature: 300.0)", 0.5 * BED_D),
            "None",
            "[Pack(settle: (kinetic_energy_ratio: 1e-6, min_steps: 2000, max_steps: 80000)), Export(file: \"bed.txt\")]",
        );
        let path = dir.join("bed.ron");
        std::fs::write(&path, &text).unwrap();
        let ls = scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
        let t = Instant::now();
        let out = run_scenario(&ls, &RunOptions { out_dir: dir.clone(), timings: false, bed_only: false }).unwrap();
        let settle_s = t.elapsed().as_secs_f64();
        println!(
            "settled bed: {} spheres d = {BED_D} m, {} steps in {settle_s:.1} s, φ = {:.4}, Z = {:.2}, settled {}",
            out.sim.particle_count(),
            out.sim.steps,
            out.stats.packing_fraction,
            out.stats.coordination_number,
            out.results["phases"][0]["settled"]
        );
        let rows = read_packing(&dir.join("bed.txt")).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        Bed { rows, size, settle_s }
    })
}

/// A simulation holding the settled bed, scaled by `scale` (positions and radii), for scenario `s`.
fn bed_sim(s: &Scenario, scale: f64) -> Simulation {
    let bed = settled_bed();
    let rows: Vec<PackingRow> =
        bed.rows.iter().map(|r| PackingRow { position: r.position * scale, radius: r.radius * scale, ..*r }).collect();
    let mut sim = Simulation::new(s, false);
    import_packing(&mut sim.world, &rows, 0, s.materials[0].density, 300.0, &PathBuf::from("bed")).unwrap();
    sim.set_time_step(s, 0.0).unwrap();
    sim
}

fn bed_scenario(scale: f64, k_s: f64, extra: &str, heat: &str) -> Scenario {
    let b = settled_bed();
    let size = [b.size[0] * scale, b.size[1] * scale, b.size[2] * scale];
    parse(&scenario_text(size, &[material("glass", k_s, 750.0, extra)], "", heat, "[]"))
}

/// Glass (k_s = 1.0) in air at 300 K: the default model (Voronoi cone, Batchelor–O'Brien contacts)
/// and the fluid lens, with and without the static stiffness correction of the softened E; the
/// default model must lie inside 0.12–0.22 W/mK. Then the sweep κ = 10, 38, 100, 1000 (k_f = 0.026
/// constant, k_s = κ k_f): the default model within ±25 % of ZBS (φ = 0.0077) at the bed's porosity.
#[test]
fn random_bed_glass_in_air_and_kappa_sweep() {
    let t = Instant::now();
    let b = settled_bed();
    println!("bed: {} spheres (settled in {:.1} s)", b.rows.len(), b.settle_s);
    let mut default_etc = f64::NAN;
    for (label, contact, extra) in [
        ("no stiffness correction", CONTACT_ON, ""),
        (
            "Static correction, E_real = 70 GPa",
            "Some((stiffness_correction: Static))",
            ", real_youngs_modulus: Some(7e10)",
        ),
    ] {
        for gg in [VORONOI, LENS] {
            let s = bed_scenario(1.0, 1.0, extra, &heat_text("None", contact, gg, "None"));
            let mut sim = bed_sim(&s, 1.0);
            let r = thermal(&mut sim, &s, 305.0, 295.0, ThermalMethod::Steady);
            println!(
                "glass/air 300 K, {gg}, {label}: ETC {:.4} W/mK (gradient {:.4}, hot layer {:.4}), k_f {:.4}, porosity {:.4}, \
                 fractions {:?}, imbalance {:.1e}, links {:?}",
                r.etc_w_per_m_k,
                r.etc_gradient_w_per_m_k,
                r.etc_hot_layer_w_per_m_k,
                r.k_fluid_w_per_m_k,
                r.porosity,
                r.path_fractions,
                r.energy_imbalance,
                r.links
            );
            if gg == VORONOI && contact == CONTACT_ON {
                default_etc = r.etc_w_per_m_k;
            }
        }
    }
    assert!((0.12..=0.22).contains(&default_etc), "default model ETC {default_etc} outside 0.12–0.22 W/mK");
    let kf = 0.026;
    let mut bad = Vec::new();
    for kappa in [10.0, 38.0, 100.0, 1000.0] {
        let s = bed_scenario(1.0, kappa * kf, "", &heat_text("Some(Constant(0.026))", CONTACT_ON, VORONOI, "None"));
        let mut sim = bed_sim(&s, 1.0);
        let r = thermal(&mut sim, &s, 305.0, 295.0, ThermalMethod::Steady);
        let zbs = zehner_bauer_schlunder(r.porosity, kappa, 0.0077);
        // ZBS is a bulk correlation: compare the bulk (central-gradient) ETC. The layer-based ETC of
        // this shallow bed (free region about 5 d) also carries the looser packing at the layer
        // faces; both are printed.
        let ratio = r.etc_gradient_w_per_m_k / r.k_fluid_w_per_m_k / zbs;
        println!(
            "κ = {kappa}: bulk k_e/k_f = {:.3} (gradient ETC {:.4} W/mK; layer ETC {:.4}, ratio {:.3}), ZBS({:.4}, φ 0.0077) = {zbs:.3}, ratio {ratio:.3}, contact share {:.3}",
            r.etc_gradient_w_per_m_k / r.k_fluid_w_per_m_k,
            r.etc_gradient_w_per_m_k,
            r.etc_w_per_m_k,
            r.etc_over_k_fluid / zbs,
            r.porosity,
            r.path_fractions[CONTACT]
        );
        if !(0.75..=1.25).contains(&ratio) {
            bad.push(format!("κ = {kappa}: ratio {ratio:.3}"));
        }
    }
    println!("glass tests: {:.1} s", t.elapsed().as_secs_f64());
    assert!(bad.is_empty(), "outside ±25 % of ZBS: {bad:?}");
}

/// Radiation on (neighbourhood 1.5 d, ε = 0.9), glass k_s = 1.0 in air (k_f(T) table), 1 mm and
/// 10 mm (the settled 1 mm bed scaled ×10), mean temperature 300, 700, 1100 K (±5 K): ETC rises with
/// T, with size at 700 and 1100 K, and lies within ±30 % of ZBS with radiation.
#[test]
fn radiation_temperature_and_size() {
    let t = Instant::now();
    let air = library::gas("air").unwrap().conductivity;
    let mut table: Vec<(f64, f64, f64, f64)> = Vec::new();
    let mut bad = Vec::new();
    for scale in [1.0, 10.0] {
        for tm in [300.0, 700.0, 1100.0] {
            let s = bed_scenario(scale, 1.0, "", &heat_text("None", CONTACT_ON, VORONOI, RAD_ON));
            let mut sim = bed_sim(&s, scale);
            let r = thermal(&mut sim, &s, tm + 5.0, tm - 5.0, ThermalMethod::Steady);
            let zbs = zbs_with_radiation(r.porosity, 1.0, air.at(tm), 0.0077, tm, BED_D * scale, 0.9);
            let ratio = r.etc_w_per_m_k / zbs;
            println!(
                "radiation d = {} mm, T = {tm} K: ETC {:.4} W/mK, ZBS+rad {zbs:.4}, ratio {ratio:.3}, fractions {:?}, \
                 solver {} ({} outer), imbalance {:.1e}",
                BED_D * scale * 1e3,
                r.etc_w_per_m_k,
                r.path_fractions,
                r.solver,
                r.outer_iterations,
                r.energy_imbalance
            );
            if !(0.7..=1.3).contains(&ratio) {
                bad.push(format!("d = {scale} mm, T = {tm}: ratio {ratio:.3}"));
            }
            table.push((scale, tm, r.etc_w_per_m_k, zbs));
        }
    }
    println!("radiation tests: {:.1} s", t.elapsed().as_secs_f64());
    let etc = |sc: f64, tm: f64| table.iter().find(|x| x.0 == sc && x.1 == tm).unwrap().2;
    for sc in [1.0, 10.0] {
        assert!(
            etc(sc, 300.0) < etc(sc, 700.0) && etc(sc, 700.0) < etc(sc, 1100.0),
            "ETC does not rise with T at {sc} mm"
        );
    }
    for tm in [700.0, 1100.0] {
        assert!(etc(10.0, tm) > etc(1.0, tm), "ETC does not rise with size at {tm} K");
    }
    assert!(bad.is_empty(), "outside ±30 % of ZBS with radiation: {bad:?}");
}

/// Checks of a hard case: converged, absolute temperatures positive and inside [cold, hot]
/// (maximum principle), energy imbalance below 1e-6.
fn check_hard(label: &str, r: &ThermalResults, sim: &Simulation, hot: f64, cold: f64) {
    let t = &sim.world.resource::<Bodies>().temperature;
    let (tmin, tmax) = t.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    println!(
        "hard case {label}: ETC {:.5} W/mK, solver {} ({} iterations, {} outer), residual {:.1e}, imbalance {:.2e}, \
         T in [{tmin:.6}, {tmax:.6}] K, fractions {:?}",
        r.etc_w_per_m_k, r.solver, r.iterations, r.outer_iterations, r.residual, r.energy_imbalance, r.path_fractions
    );
    assert!(r.etc_w_per_m_k.is_finite() && r.etc_w_per_m_k > 0.0, "{label}: ETC {}", r.etc_w_per_m_k);
    assert!(t.iter().all(|x| x.is_finite() && *x > 0.0), "{label}: non-positive or non-finite temperature");
    let tol = 1e-9 * (hot - cold);
    assert!(tmin >= cold - tol && tmax <= hot + tol, "{label}: T in [{tmin}, {tmax}] outside [{cold}, {hot}]");
    assert!(r.energy_imbalance < 1e-6, "{label}: energy imbalance {}", r.energy_imbalance);
}

/// κ = 10⁴ (near-singular network), T_hot = 1500 K with radiation (cold 300 K), and an α = 0.2
/// oblate spheroid bed with every path on.
#[test]
fn hard_cases() {
    let t = Instant::now();
    // κ = 1e4.
    let s = bed_scenario(1.0, 1e4 * 0.026, "", &heat_text("Some(Constant(0.026))", CONTACT_ON, VORONOI, "None"));
    let mut sim = bed_sim(&s, 1.0);
    let r = thermal(&mut sim, &s, 310.0, 300.0, ThermalMethod::Steady);
    check_hard("κ = 1e4", &r, &sim, 310.0, 300.0);
    // 1500 K with radiation.
    let s = bed_scenario(1.0, 1.0, "", &heat_text("None", CONTACT_ON, VORONOI, RAD_ON));
    let mut sim = bed_sim(&s, 1.0);
    let r = thermal(&mut sim, &s, 1500.0, 300.0, ThermalMethod::Steady);
    check_hard("T_hot = 1500 K, radiation", &r, &sim, 1500.0, 300.0);
    // α = 0.2 spheroid bed (equivalent diameter 1 mm), poured and settled.
    let size = [0.007, 0.007, 0.02];
    // Poured under 10 g so that it settles in a few seconds (the bed only has to be a frozen,
    // connected packing of α = 0.2 spheroids).
    let text = scenario_text(
        size,
        &[material("glass", 1.0, 750.0, "")],
        "(material: \"glass\", shape: Spheroid(diameter: 0.001, aspect_ratio: 0.2), count: 300, temperature: 300.0)",
        &heat_text("None", CONTACT_ON, VORONOI, RAD_ON),
        "[Pack(region: Some((min: (0.0, 0.0, 0.0), max: (0.007, 0.007, 0.02))), settle: (kinetic_energy_ratio: 1e-6, \
         min_steps: 2000, max_steps: 60000))]",
    )
    .replace("gravity: (0.0, 0.0, -9.81)", "gravity: (0.0, 0.0, -98.1)");
    let dir = std::env::temp_dir().join(format!("thermobed-heat-oblate-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("oblate.ron"), &text).unwrap();
    let ls = scenario::load(&dir.join("oblate.ron")).unwrap_or_else(|e| panic!("{e}"));
    let t1 = Instant::now();
    let mut out = run_scenario(&ls, &RunOptions { out_dir: dir.clone(), timings: false, bed_only: false }).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    println!(
        "α = 0.2 bed: {} spheroids, {} steps in {:.1} s, φ = {:.4}, Z = {:.2}, settled {}",
        out.sim.particle_count(),
        out.sim.steps,
        t1.elapsed().as_secs_f64(),
        out.stats.packing_fraction,
        out.stats.coordination_number,
        out.results["phases"][0]["settled"]
    );
    let s = &ls.scenario;
    let r = thermal(&mut out.sim, s, 700.0, 300.0, ThermalMethod::Steady);
    check_hard("α = 0.2 spheroids, all paths, 700/300 K", &r, &out.sim, 700.0, 300.0);
    println!("hard cases: {:.1} s", t.elapsed().as_secs_f64());
}

//! The physics that real beds need: the contact radius of the real stiffness after a softened
//! pour, the solid's k_s(T) at the local temperature, and the gas pressure (the temperature jump
//! at the particles' surfaces), each on a poured bed through the public API.
//!
//! `cargo test --release --test real_beds -- --nocapture` prints the figures.

use thermobed::run::{run_scenario, RunOptions};
use thermobed::scenario::{self, LoadedScenario, Scenario, ThermalMethod};
use thermobed::sim::Simulation;
use thermobed::systems::heat::conduction::StiffnessCorrection;
use thermobed::systems::heat::correlations::zbs_rarefied;
use thermobed::systems::heat::library::{self, Conductivity};
use thermobed::systems::thermal::ContactConduction;
use thermobed::thermal::{run_thermal, ThermalResults};

/// A poured bed of `count` glass spheres of radius `r` [m] with Young's modulus `e` [Pa] in a
/// square periodic column of side `side` [m], heat settings `heat` (RON).
fn bed_text(name: &str, e: f64, r: f64, count: usize, side: f64, heat: &str) -> String {
    format!(
        r#"Scenario(
    name: "{name}",
    seed: 11,
    domain: (size: ({side:?}, {side:?}, {h:?}), periodic: (true, true)),
    materials: [(name: "glass", density: 2500.0, youngs_modulus: {e:?}, poisson_ratio: 0.22)],
    contact: (damping: Restitution(0.3), friction: 0.5),
    particles: [(material: "glass", shape: Sphere(radius: {r:?}), count: {count})],
    heat: Some({heat}),
    phases: [
        Pack(settle: (kinetic_energy_ratio: 1e-6, min_steps: 2000, max_steps: 400000)),
        Thermal(hot: 310.0, cold: 300.0),
    ],
)"#,
        // Three times the height of the settled bed (solid fraction 0.6).
        h = 3.0 * count as f64 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3) / (0.6 * side * side),
    )
}

fn load(text: &str, name: &str) -> LoadedScenario {
    let dir = std::env::temp_dir().join(format!("thermobed-real-beds-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.ron"));
    std::fs::write(&path, text).unwrap();
    let ls = scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let _ = std::fs::remove_dir_all(&dir);
    ls
}

/// Pour and run the scenario; the simulation (for more thermal phases), its results.
fn pour(ls: &LoadedScenario) -> (Simulation, serde_json::Map<String, serde_json::Value>) {
    let out = std::env::temp_dir().join(format!("thermobed-real-beds-out-{}-{}", std::process::id(), ls.scenario.name));
    std::fs::create_dir_all(&out).unwrap();
    let o = run_scenario(ls, &RunOptions { out_dir: out.clone(), ..Default::default() }).unwrap();
    let _ = std::fs::remove_dir_all(&out);
    (o.sim, o.results)
}

/// A further steady thermal phase on the poured bed with the heat settings of `s`, at mean
/// temperature `t` [K] (ΔT = 10 K).
fn thermal(sim: &mut Simulation, s: &Scenario, t: f64, porosity: f64) -> ThermalResults {
    run_thermal(sim, s, t + 5.0, t - 5.0, 2.0, &ThermalMethod::Steady, porosity, None).unwrap()
}

fn contact_g(r: &ThermalResults) -> f64 {
    r.link_conductance_w_per_k["contact"].as_f64().unwrap()
}

/// Deliverable: the same bed poured at two stiffnesses 100× apart. With the default static
/// correction the contact paths (Σ of the contact conductances, the contact path's share of the
/// ETC) agree; without it they differ by about (E₂/E₁)^{1/3} = 4.6.
#[test]
fn softened_pour_recovers_the_real_contact_conductance() {
    let heat = r#"(gas: "air")"#;
    let mut runs = Vec::new();
    for e in [5e7, 5e9] {
        let ls = load(&bed_text(&format!("stiffness_{e:e}"), e, 1e-3, 200, 8e-3, heat), "stiffness");
        let (mut sim, results) = pour(&ls);
        // results.json states the moduli and the factor applied.
        let cs = &results["contact_stiffness"];
        assert_eq!(cs["correction"], "Static");
        let m = &cs["materials"][0];
        assert_eq!(m["e_sim_pa"].as_f64().unwrap(), e);
        assert_eq!(m["e_real_pa"].as_f64().unwrap(), 70e9, "library glass");
        let factor = cs["pairs"][0]["radius_factor"].as_f64().unwrap();
        assert!((factor - (e / 70e9f64).cbrt()).abs() < 1e-12 * factor, "factor {factor}");
        let porosity = results["thermal"]["porosity"].as_f64().unwrap();
        let corrected = thermal(&mut sim, &ls.scenario, 305.0, porosity);
        let mut raw = ls.scenario.clone();
        raw.heat.as_mut().unwrap().contact_conduction =
            Some(ContactConduction { stiffness_correction: StiffnessCorrection::None });
        let uncorrected = thermal(&mut sim, &raw, 305.0, porosity);
        let contacts = corrected.links["contact"].as_u64().unwrap();
        println!(
            "E = {e:.0e} Pa: {contacts} contacts, porosity {porosity:.4}; Σ G_contact {:.4e} W/K corrected, {:.4e} uncorrected; ETC {:.4} / {:.4} W/(m K), contact share {:.2} % / {:.2} %",
            contact_g(&corrected),
            contact_g(&uncorrected),
            corrected.etc_w_per_m_k,
            uncorrected.etc_w_per_m_k,
            100.0 * corrected.path_fractions["contact"].as_f64().unwrap(),
            100.0 * uncorrected.path_fractions["contact"].as_f64().unwrap()
        );
        runs.push((corrected, uncorrected));
    }
    let (a, b) = (&runs[0], &runs[1]);
    let ratio = contact_g(&a.0) / contact_g(&b.0);
    let raw_ratio = contact_g(&a.1) / contact_g(&b.1);
    println!("Σ G_contact soft/stiff: {ratio:.3} corrected, {raw_ratio:.3} uncorrected");
    assert!((ratio.ln()).abs() < 0.15f64.ln_1p(), "corrected contact conductances differ: ratio {ratio:.3}");
    assert!(raw_ratio > 3.0, "uncorrected ratio {raw_ratio:.3}: the beds' contacts should differ by ~4.6x");
    let etc_ratio = a.0.etc_w_per_m_k / b.0.etc_w_per_m_k;
    assert!((etc_ratio.ln()).abs() < 0.05f64.ln_1p(), "corrected ETC soft/stiff {etc_ratio:.4}");
}

/// k_s(T): a bed whose solid follows k_s = 2 (T/300 K)^−1 has at 600 K the ETC of a constant
/// k_s = 1 and at 300 K that of k_s = 2 (the ±5 K across the bed moves k_s by under 1 %), with
/// every path (contact, gas gap, radiation through the solids) taking the law.
#[test]
fn solid_conductivity_follows_the_local_temperature() {
    let heat = r#"(gas: "air", radiation: Some(()))"#;
    let ls = load(&bed_text("ks_of_t", 5e7, 0.5e-3, 150, 5e-3, heat), "ks_of_t");
    let (mut sim, results) = pour(&ls);
    let porosity = results["thermal"]["porosity"].as_f64().unwrap();
    let with = |law: Conductivity| {
        let mut s = ls.scenario.clone();
        s.materials[0].conductivity = None;
        s.materials[0].conductivity_law = Some(law);
        s
    };
    let law = with(Conductivity::PowerLaw { k0: 2.0, t0: 300.0, exponent: -1.0 });
    let mut out = Vec::new();
    for (t, k_equal) in [(300.0, 2.0), (600.0, 1.0)] {
        let a = thermal(&mut sim, &law, t, porosity);
        let b = thermal(&mut sim, &with(Conductivity::Constant(k_equal)), t, porosity);
        let c = thermal(&mut sim, &with(Conductivity::Constant(2.0)), t, porosity);
        println!(
            "T = {t} K: ETC with k_s(T) {:.5}, with constant k_s = {k_equal} {:.5}, with k_s = 2 {:.5} W/(m K) ({})",
            a.etc_w_per_m_k, b.etc_w_per_m_k, c.etc_w_per_m_k, a.solver
        );
        out.push((t, a.etc_w_per_m_k, b.etc_w_per_m_k, c.etc_w_per_m_k));
    }
    for (t, a, b, c) in out {
        assert!((a / b - 1.0).abs() < 0.005, "T = {t}: k_s(T) {a} vs the constant at T {b}");
        if t == 600.0 {
            assert!(c / a > 1.05, "at 600 K the law must differ from its 300 K value");
        }
    }
}

/// Gas pressure: ETC against p from 1 Pa to 1 bar in air and in helium is S-shaped: the gas's part
/// is proportional to p at the lowest pressures (free-molecular conduction), so ETC tends to
/// contact conduction as p → 0, and to the continuum as p grows; it falls at the pressures where
/// ZBS with the Knudsen term falls (the pressure of the half-way point within a factor of 3).
#[test]
fn etc_against_gas_pressure() {
    let heat = r#"(gas: "air")"#;
    let ls = load(&bed_text("pressure", 5e7, 0.5e-3, 150, 5e-3, heat), "pressure");
    let (mut sim, results) = pour(&ls);
    let porosity = results["thermal"]["porosity"].as_f64().unwrap();
    for gas in ["air", "helium"] {
        let at = |sim: &mut Simulation, p: f64| {
            let mut s = ls.scenario.clone();
            let h = s.heat.as_mut().unwrap();
            h.gas = gas.to_string();
            h.gas_pressure = p;
            thermal(sim, &s, 300.0, porosity).etc_w_per_m_k
        };
        let ps: Vec<f64> = (0..=10).map(|k| 10f64.powf(0.5 * k as f64)).collect();
        let etc: Vec<f64> = ps.iter().map(|&p| at(&mut sim, p)).collect();
        let continuum = at(&mut sim, 1e12);
        let mut contact_only = ls.scenario.clone();
        contact_only.heat.as_mut().unwrap().gas_gap = None;
        let contact = thermal(&mut sim, &contact_only, 300.0, porosity).etc_w_per_m_k;
        // ZBS with the Knudsen length 2g(p, T) of the same gas, at the bed's porosity, no radiation.
        let g = library::gas(gas).unwrap();
        let kf = g.conductivity.at(300.0);
        let zbs = |p: f64| {
            let r = library::Rarefaction { pressure: p, accommodation: g.molecule.accommodation, molecule: g.molecule };
            zbs_rarefied(porosity, 1.0, kf, 0.0077, 300.0, 1e-3, 1e-12, 2.0 * r.jump_distance(300.0))
        };
        println!("{gas}: contact only {contact:.5}, continuum {continuum:.5} W/(m K)");
        for (p, e) in ps.iter().zip(&etc) {
            println!("{gas}: p = {p:9.1} Pa: ETC {e:.5} W/(m K), ZBS {:.5}", zbs(*p));
        }
        assert!(etc.windows(2).all(|w| w[1] >= w[0] * (1.0 - 1e-9)), "{gas}: not monotone in p: {etc:?}");
        // Towards the continuum as p grows; in air at 1 bar the jump costs under 3 %.
        assert!(
            etc[10] <= continuum * (1.0 + 1e-9) && continuum - etc[10] < continuum - etc[8],
            "{gas}: {etc:?} vs {continuum}"
        );
        if gas == "air" {
            assert!((etc[10] / continuum - 1.0).abs() < 0.03, "air, 1 bar: {} vs continuum {continuum}", etc[10]);
        }
        // Free-molecular limit: the gas's part ∝ p (1 → 3.16 Pa), and nothing is left at 1 mPa.
        let gas_part = |e: f64| e - contact;
        let slope = gas_part(etc[1]) / gas_part(etc[0]);
        assert!((slope / 10f64.sqrt() - 1.0).abs() < 0.05, "{gas}: gas part 1 → 3.16 Pa grows {slope:.3}x, not √10");
        let vacuum = at(&mut sim, 1e-3);
        println!("{gas}: p = 1e-3 Pa: ETC {vacuum:.6} W/(m K)");
        assert!((vacuum / contact - 1.0).abs() < 0.01, "{gas}, 1 mPa: {vacuum} vs contact only {contact}");
        // Half-way pressures on a log scale (linear interpolation in log p).
        let half = |v: &dyn Fn(usize) -> f64| {
            let (lo, hi) = (v(0), v(10));
            let mid = 0.5 * (lo + hi);
            (0..10)
                .find(|&k| v(k) <= mid && v(k + 1) > mid)
                .map(|k| {
                    let f = (mid - v(k)) / (v(k + 1) - v(k));
                    10f64.powf(0.5 * (k as f64 + f))
                })
                .unwrap()
        };
        let p_dem = half(&|k| etc[k]);
        let p_zbs = half(&|k| zbs(ps[k]));
        println!("{gas}: half-way pressure: thermobed {p_dem:.0} Pa, ZBS {p_zbs:.0} Pa");
        assert!((p_dem / p_zbs).ln().abs() < 3f64.ln(), "{gas}: half-way pressures {p_dem:.0} vs {p_zbs:.0} Pa");
    }
}

/// A poured 300-sphere bed whose solid conducts exactly like air at 300 K, without a temperature
/// jump (a very high gas pressure): the bed of the two tests below.
struct GasLikeBed {
    ls: LoadedScenario,
    sim: Simulation,
    porosity: f64,
    /// k_f of air at 300 K [W/(m K)], also the solid's k_s as poured.
    kf: f64,
}

impl GasLikeBed {
    fn pour(name: &str) -> Self {
        let kf = library::gas("air").unwrap().conductivity.at(300.0);
        let heat = r#"(gas: "air", gas_pressure: 1e12)"#;
        let mut text = bed_text(name, 5e7, 0.5e-3, 300, 5e-3, heat);
        text = text.replace("poisson_ratio: 0.22)", &format!("poisson_ratio: 0.22, conductivity: Some({kf:?}))"));
        assert!(text.contains("conductivity:"));
        let ls = load(&text, name);
        let (sim, results) = pour(&ls);
        let porosity = results["thermal"]["porosity"].as_f64().unwrap();
        GasLikeBed { ls, sim, porosity, kf }
    }

    /// Bulk k_e/k_f of the bed with the gas-gap model `gas_gap` (RON) and solid conductivity `ks`.
    fn etc(&mut self, gas_gap: &str, ks: f64) -> f64 {
        let mut s = self.ls.scenario.clone();
        s.materials[0].conductivity = Some(ks);
        s.heat.as_mut().unwrap().gas_gap = Some(ron::from_str(gas_gap).unwrap());
        thermal(&mut self.sim, &s, 300.0, self.porosity).etc_gradient_w_per_m_k / self.kf
    }
}

/// A bed of particles exactly as conductive as the gas is a uniform medium: its ETC is the gas's.
/// The Voronoi prism tubes (the default for spheres) give that on a poured bed (from the
/// temperature gradient in the central half, as `validate` reports it), whatever the spreading
/// constant; the cone's own tubes do not (they give ≈ 1.3 k_f: their tubes shorten towards each
/// face's edge).
#[test]
fn a_bed_as_conductive_as_its_gas_conducts_like_the_gas() {
    let mut bed = GasLikeBed::pour("uniform");
    let mut with = |gas_gap: &str| bed.etc(gas_gap, bed.kf);
    let prism = with("VoronoiCone(tubes: Prism())");
    let plain = with("VoronoiCone(tubes: Prism(spreading: None))");
    let cone = with("VoronoiCone(tubes: Cone)");
    let default = with("VoronoiCone()");
    println!("k_e/k_f at k_s = k_f: prism {prism:.4}, plain prism {plain:.4}, cone {cone:.4}, default {default:.4}");
    assert_eq!(default, prism, "the default tubes of a bed of spheres are the prism's");
    assert!((prism - 1.0).abs() < 0.03, "prism {prism}");
    // Spreading vanishes at k_s = k_f; only k_f(T) across the bed's ±5 K departs from it.
    assert!((plain / prism - 1.0).abs() < 1e-3, "spreading must vanish at k_s = k_f: {plain} vs {prism}");
    assert!(cone > 1.15, "the cone's excess at k_s = k_f is documented as about 30 %: {cone}");
}

/// To first order in the contrast δ = k_s/k_f − 1 the exact ETC of any two-phase medium is
/// k_f (1 + (1 − ε) δ): each particle's solid counts once. The shared prism (the default for
/// spheres) gives that slope on a poured bed; plain prism tubes, whose half-cylinders overlap inside
/// each particle, count the solid about 1.3 times.
#[test]
fn the_prism_is_exact_to_first_order_in_the_contrast() {
    let mut bed = GasLikeBed::pour("first_order");
    let delta = 0.05;
    // The slope from k_s = k_f (which takes out k_f(T) across the bed's ±5 K) to (1 + δ) k_f.
    let mut slope = |gas_gap: &str| (bed.etc(gas_gap, bed.kf * (1.0 + delta)) - bed.etc(gas_gap, bed.kf)) / delta;
    let shared = slope("VoronoiCone()");
    let plain = slope("VoronoiCone(tubes: Prism(shared: false))");
    let solid = 1.0 - bed.porosity;
    println!("dk_e/dk_s at k_s = k_f: shared prism {shared:.4}, unshared {plain:.4}; solid fraction {solid:.4}");
    // Second order: −(1 − ε) ε δ / 3 ≈ −0.7 % of the slope at δ = 0.05; the bed's central half
    // and its whole differ in ε by about as much.
    assert!((shared / solid - 1.0).abs() < 0.03, "shared prism slope {shared} against the solid fraction {solid}");
    assert!(plain / solid > 1.15, "unshared tubes count the solid more than once: {plain} against {solid}");
}

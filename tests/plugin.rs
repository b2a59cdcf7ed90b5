//! A plug-in heat model (examples/volumetric_heating.rs) registered like the built-ins, used from a
//! scenario, and its effect on the steady state: the heat entering the cold layer exceeds the heat
//! leaving the hot layer by exactly the power released in the free particles.

#[path = "../examples/volumetric_heating.rs"]
mod volumetric_heating;

use std::path::Path;

use thermobed::models::ModelRegistry;
use thermobed::run::{run_scenario_with, RunOptions};

fn scenario() -> thermobed::scenario::LoadedScenario {
    thermobed::scenario::load(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/volumetric_heating.ron")))
        .unwrap()
}

#[test]
fn volumetric_heating_plug_in_adds_its_power_to_the_steady_balance() {
    let ls = scenario();
    let dir = std::env::temp_dir().join(format!("thermobed-plugin-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let registry = ModelRegistry::builtin().with(volumetric_heating::registration());
    let o = run_scenario_with(&ls, &RunOptions { out_dir: dir.clone(), timings: false, bed_only: false }, &registry)
        .expect("the plug-in scenario runs");
    let t = &o.results["thermal"];
    let out_hot = t["heat_out_of_hot_w"].as_f64().unwrap();
    let into_cold = t["heat_into_cold_w"].as_f64().unwrap();
    // Power of the free particles: power density × their volume.
    let lay = &t["layers"];
    let (z_hot, z_cold) = (lay["z_hot"].as_f64().unwrap(), lay["z_cold"].as_f64().unwrap());
    let b = thermobed_systems::bodies::with_poses(&o.sim.world);
    let power: f64 = (0..b.len())
        .filter(|&i| b.poses[i].position.z >= z_hot && b.poses[i].position.z <= z_cold)
        .map(|i| 2e5 * b.shape[i].volume())
        .sum();
    println!("out of hot {out_hot:.6e} W, into cold {into_cold:.6e} W, released {power:.6e} W");
    assert!(power > 0.0);
    let rel = ((into_cold - out_hot) - power).abs() / power;
    assert!(
        rel < 1e-6,
        "balance: into cold − out of hot = {:.6e} W, released {power:.6e} W ({rel:.2e})",
        into_cold - out_hot
    );
    // The source really changes the state: the free particles are hotter than the linear profile
    // would make them, so more heat reaches the cold layer than leaves the hot one.
    assert!(into_cold > out_hot * 1.01);
    assert!(o
        .sim
        .world
        .resource::<thermobed_systems::thermal::HeatLinks>()
        .sources
        .iter()
        .any(|s| s.name == "volumetric_heating"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn unknown_plug_in_is_an_error_before_anything_runs() {
    let ls = scenario();
    // The built-in registry does not know the example's model.
    let e = match thermobed::thermal::heat_models(&ls.scenario, &ModelRegistry::builtin()) {
        Err(e) => format!("{e:#}"),
        Ok(_) => panic!("an unregistered model must be rejected"),
    };
    assert!(e.contains("unknown heat model `volumetric_heating`"), "{e}");
    let located = ls.annotate(&e);
    assert_eq!(located.position.map(|p| (p.line, p.col)), Some((16, 17)), "{located}");
    assert!(located.to_string().contains("volumetric_heating.ron:16:17:"), "{located}");
    // Bad parameters are reported by the model's own parser.
    let mut s = ls.scenario.clone();
    let raw = ron::value::RawValue::from_boxed_ron("(power_densty: 1.0)".into()).unwrap();
    s.heat.as_mut().unwrap().models.insert("volumetric_heating".into(), raw);
    let registry = ModelRegistry::builtin().with(volumetric_heating::registration());
    let e = match thermobed::thermal::heat_models(&s, &registry) {
        Err(e) => format!("{e:#}"),
        Ok(_) => panic!("a misspelt parameter must be rejected"),
    };
    assert!(e.contains("power_densty") && e.contains("power_density"), "{e}");
    // A value the parser accepts but the model does not is caught by its `validate`, before the pour.
    let raw = ron::value::RawValue::from_boxed_ron("(power_density: -5.0)".into()).unwrap();
    s.heat.as_mut().unwrap().models.insert("volumetric_heating".into(), raw);
    let e = match thermobed::thermal::heat_models(&s, &registry) {
        Err(e) => format!("{e:#}"),
        Ok(_) => panic!("a negative power density must be rejected"),
    };
    assert!(e.contains("heat.models: `volumetric_heating`: power_density must be ≥ 0 W/m³, got -5"), "{e}");
}

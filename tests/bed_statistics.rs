//! A run's closing bed statistics are those of the bed as it ends: a frozen bed after a thermal
//! phase reuses the statistics taken at the phase's start (no second contact pass), and a bed that
//! moved after them gets new ones. Both are checked against a fresh contact pass.

use thermobed::packing::{bed_statistics, packing_stats};
use thermobed::run::{refresh_contacts, run_scenario, RunOptions};

fn scenario(after_thermal: &str) -> String {
    format!(
        r#"
Scenario(
    name: "bed_statistics",
    seed: 11,
    domain: (size: (0.008, 0.008, 0.02), periodic: (true, true)),
    gravity: (0.0, 0.0, -9.81),
    materials: [(name: "glass", density: 2500.0, youngs_modulus: 5e7, poisson_ratio: 0.3, conductivity: Some(1.0))],
    contact: (damping: Restitution(0.3), friction: 0.5),
    particles: [(material: "glass", shape: Sphere(radius: 0.0005), count: 300, temperature: 300.0)],
    heat: Some((gas: "air", gas_gap: None, radiation: None)),
    phases: [
        Pack(region: Some((min: (0.0, 0.0, 0.0), max: (0.008, 0.008, 0.012))), settle: (max_steps: 30000)),
        Thermal(hot: 310.0, cold: 300.0, layers: 1.5),
        {after_thermal}
    ],
)
"#
    )
}

fn run(tag: &str, after_thermal: &str) -> thermobed::run::RunOutcome {
    let dir = std::env::temp_dir().join(format!("thermobed-bed-statistics-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("scenario.ron");
    std::fs::write(&file, scenario(after_thermal)).unwrap();
    let ls = thermobed::scenario::load(&file).unwrap();
    let out = run_scenario(&ls, &RunOptions { out_dir: dir.clone(), timings: false, bed_only: false }).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    out
}

#[test]
fn closing_statistics_are_those_of_the_final_bed() {
    // Frozen after the thermal phase: the statistics of its start stand, with no new contact pass.
    let mut frozen = run("frozen", "");
    let (again, refreshed) = bed_statistics(&mut frozen.sim.world);
    assert!(!refreshed, "an unchanged bed is looked at again");
    refresh_contacts(&mut frozen.sim.world);
    let fresh = packing_stats(&mut frozen.sim.world);
    assert!(fresh.coordination_number > 3.0, "a settled bed: {fresh:?} {:?}", frozen.results);
    assert_eq!(format!("{:?}", frozen.stats), format!("{fresh:?}"));
    assert_eq!(format!("{again:?}"), format!("{fresh:?}"));
    // Moved after the thermal phase (released and stepped): new statistics, the moved bed's.
    let mut moved = run("moved", "Run(steps: 200),");
    refresh_contacts(&mut moved.sim.world);
    let fresh = packing_stats(&mut moved.sim.world);
    assert_eq!(format!("{:?}", moved.stats), format!("{fresh:?}"));
    let (again, refreshed) = bed_statistics(&mut moved.sim.world);
    assert!(!refreshed);
    assert_eq!(format!("{again:?}"), format!("{fresh:?}"));
}

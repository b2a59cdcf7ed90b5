//! A third particle shape through the one door for shapes: superellipsoids (rounded boxes) take
//! the generic convex-shape narrowphase, wall contact, packing statistics and heat paths. A rounded
//! cube dropped at a tilt comes to rest on a face; a poured bed of rounded boxes settles, conducts,
//! and survives the packing export and import bit for bit.

mod common;

use common::*;
use thermobed::run::{run_scenario, RunOptions};
use thermobed::systems::prelude::DVec3;

/// A scenario of glass (softened) in air with one particle set and the given phases.
fn scenario(name: &str, size: [f64; 3], set: &str, phases: &str) -> String {
    format!(
        "Scenario(
    name: {name:?},
    seed: 5,
    domain: (size: ({:?}, {:?}, {:?}), periodic: (true, true), lid: false),
    materials: [(name: \"glass\", density: 2500.0, youngs_modulus: 5e7, poisson_ratio: 0.25, library: Some(\"glass\"))],
    contact: (damping: Restitution(0.3), friction: 0.4, rolling_friction: 0.01),
    particles: [{set}],
    heat: Some((gas: \"air\")),
    phases: {phases},
)
",
        size[0], size[1], size[2]
    )
}

#[test]
fn a_rounded_cube_dropped_at_a_tilt_comes_to_rest_on_a_face() {
    let a = 1e-3;
    // Tilted 30° about an axis between x and y: it lands on an edge or a corner and must tip over.
    let (s, c) = ((15f64).to_radians().sin(), (15f64).to_radians().cos());
    let (ux, uy) = (0.8f64, 0.6f64);
    let set = format!(
        "(material: \"glass\", shape: Superellipsoid(semi_axes: ({a:?}, {a:?}, {a:?}), exponent: 4.0), count: 1, \
         temperature: 300.0, orientation: Quaternion(({c:?}, {:?}, {:?}, 0.0)))",
        s * ux,
        s * uy
    );
    let size = [0.008, 0.008, 0.012];
    let phases = "[Pack(region: Some((min: (0.0, 0.0, 0.002), max: (0.008, 0.008, 0.007))), \
                  settle: (kinetic_energy_ratio: 1e-9, min_steps: 5000, max_steps: 200000, check_every: 200))]";
    let text = scenario("rounded-cube-drop", size, &set, phases);
    let (ls, dir) = load_text("rounded-cube-drop", &text);
    let mut out = run_scenario(&ls, &RunOptions { out_dir: dir.clone(), timings: false, bed_only: false }).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let settled = out.results["phases"][0]["settled"].as_bool().unwrap();
    let p = bed(&mut out.sim)[0].1;
    // The body axis closest to the vertical, and the height of the centre.
    let up = [DVec3::X, DVec3::Y, DVec3::Z].map(|e| (p.orientation * e).z.abs()).into_iter().fold(0.0, f64::max);
    let tilt = up.min(1.0).acos().to_degrees();
    println!(
        "rounded cube (p = 4): settled {settled} after {} steps; tilt of the nearest body axis {tilt:.3}°, centre height \
         {:.6} mm (semi-axis 1 mm)",
        out.sim.steps,
        p.position.z * 1e3
    );
    assert!(settled, "the cube did not come to rest");
    assert!(tilt < 1.0, "it rests tilted by {tilt}°, not on a face");
    // On a face the centre is one semi-axis up, less the Hertz overlap (capped radius, soft glass):
    // at most a few micrometres.
    assert!((p.position.z - a).abs() < 0.01 * a, "centre at {} m, a face puts it at {a} m", p.position.z);
}

#[test]
fn a_poured_bed_of_rounded_boxes_settles_conducts_and_round_trips() {
    let size = [0.006, 0.006, 0.016];
    let set = "(material: \"glass\", shape: Superellipsoid(semi_axes: (0.0006, 0.0006, 0.00045), exponent: 4.0), \
               count: 150, temperature: 300.0)";
    let phases = "[Pack(settle: (kinetic_energy_ratio: 1e-4, min_steps: 1000, max_steps: 40000, check_every: 100)), \
                  Export(file: \"bed.txt\"), Thermal(hot: 310.0, cold: 300.0, layers: 1.0)]";
    let text = scenario("rounded-boxes", size, set, phases);
    let (ls, dir) = load_text("rounded-boxes", &text);
    let start = std::time::Instant::now();
    let mut out = in_pool(2, || {
        run_scenario(&ls, &RunOptions { out_dir: dir.clone(), timings: false, bed_only: false }).unwrap()
    });
    let secs = start.elapsed().as_secs_f64();
    let st = out.stats.clone();
    let etc = out.results["etc_w_per_m_k"].as_f64().unwrap();
    let settled = out.results["phases"][0]["settled"].as_bool().unwrap();
    let a = bed(&mut out.sim);
    println!(
        "150 rounded boxes (p = 4): {} steps in {secs:.1} s, settled {settled}; φ {:.4}, Z {:.3} ({} particles, {}), max \
         overlap {:.2e}; ETC {etc:.5} W/(m K)",
        out.sim.steps,
        st.packing_fraction,
        st.coordination_number,
        st.region_particles,
        st.region_kind,
        st.max_overlap_ratio
    );
    assert!(settled, "the bed did not settle");
    for (i, p, v, _) in &a {
        assert!(p.position.is_finite() && v.linear.is_finite() && p.orientation.is_finite(), "particle {i}");
        assert!(p.position.z > 0.0 && p.position.z < size[2], "particle {i} left the box: {:?}", p.position);
    }
    // A poured, frictional bed: looser than the densest packings, denser than a suspension.
    assert!((0.45..0.75).contains(&st.packing_fraction), "φ {}", st.packing_fraction);
    assert!(st.coordination_number > 3.0 && st.coordination_number < 12.0, "Z {}", st.coordination_number);
    assert!(st.max_overlap_ratio < 0.02, "max overlap {}", st.max_overlap_ratio);
    // Glass (≈ 1 W/(m K)) in air (≈ 0.026): a bed's ETC lies between the two.
    assert!(etc.is_finite() && etc > 0.03 && etc < 1.0, "ETC {etc}");
    // Export and import: the same bed, bit for bit (positions, orientations, shapes).
    let file = dir.join("bed.txt");
    let import = format!("[Import(file: {:?}, material: \"glass\")]", file.display().to_string());
    let text2 = scenario("rounded-boxes-import", size, "", &import);
    let (ls2, dir2) = load_text("rounded-boxes-import", &text2);
    let mut second =
        run_scenario(&ls2, &RunOptions { out_dir: dir2.clone(), timings: false, bed_only: false }).unwrap();
    let b = bed(&mut second.sim);
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&dir2);
    assert_eq!(a.len(), b.len());
    let bits = |v: DVec3| v.to_array().map(f64::to_bits);
    for (i, p, _, s) in &a {
        let found = b.iter().find(|r| bits(r.1.position) == bits(p.position));
        let Some((_, pb, _, sb)) = found else { panic!("particle {i} at {:?} not found after the import", p.position) };
        assert_eq!(p.orientation.to_array().map(f64::to_bits), pb.orientation.to_array().map(f64::to_bits));
        assert_eq!(s, sb, "particle {i}");
    }
}

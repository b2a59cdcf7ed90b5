//! Write a recording and read it back with rerun's own decoder (`re_log_encoding`).

mod common;

use bevy_ecs::prelude::*;
use common::*;
use thermobed_record::{record_bodies, summarize, RecordSettings, Recorder, TemperatureScale};
use thermobed_systems::timestep::SimClock;

#[test]
fn recording_decodes_with_entities_instances_and_timelines() {
    let path = write_reference("decode.rrd");
    let s = summarize(&path).unwrap();
    assert_eq!(s.application_ids.iter().collect::<Vec<_>>(), ["thermobed_test"]);

    // Both timelines, of the right kinds; no wall-clock timeline.
    assert_eq!(s.timelines.get("step").map(String::as_str), Some("Sequence"), "{:?}", s.timelines);
    assert_eq!(s.timelines.get("sim_time").map(String::as_str), Some("DurationNs"), "{:?}", s.timelines);
    assert!(!s.timelines.contains_key("log_time"), "{:?}", s.timelines);

    // Particles: one row per frame, N instances in every component batch.
    let p = s.entity("bed/particles").unwrap_or_else(|| panic!("no particles in {:?}", s.entities.keys()));
    assert_eq!(p.temporal_rows, FRAMES as usize);
    assert_eq!(p.static_rows, 0);
    for comp in ["Ellipsoids3D:centers", "Ellipsoids3D:half_sizes", "Ellipsoids3D:quaternions", "Ellipsoids3D:colors"] {
        let c = p.components.get(comp).unwrap_or_else(|| panic!("no {comp} in {:?}", p.components.keys()));
        assert_eq!(c.instances, vec![N; FRAMES as usize], "{comp}");
    }
    assert_eq!(p.components["Ellipsoids3D:half_sizes"].component_type, "rerun.components.HalfSize3D");
    let t = &p.components[thermobed_record::TEMPERATURE_FIELD];
    assert_eq!(t.instances, vec![N; FRAMES as usize]);
    let steps: Vec<i64> = p.times["step"].iter().copied().collect();
    assert_eq!(steps, (0..FRAMES as i64).map(|f| f * EVERY as i64).collect::<Vec<_>>());
    let ns: Vec<i64> = p.times["sim_time"].iter().copied().collect();
    assert_eq!(ns, steps.iter().map(|&k| (k as f64 * DT * 1e9).round() as i64).collect::<Vec<_>>());

    // Static geometry.
    let bx = s.entity("domain/box").unwrap();
    assert_eq!((bx.static_rows, bx.temporal_rows), (1, 0));
    assert_eq!(bx.components["Boxes3D:half_sizes"].instances, [1]);
    // Periodic in x, walled in y, floor and lid: 4 walls.
    assert_eq!(s.entity("domain/walls").unwrap().components["Boxes3D:centers"].instances, [4]);
    for layer in ["layers/hot", "layers/cold"] {
        let l = s.entity(layer).unwrap();
        assert_eq!((l.static_rows, l.components["Boxes3D:half_sizes"].instances.as_slice()), (1, &[1][..]));
    }

    // Time series, text and contacts.
    for series in ["stats/heat_flux", "stats/temperature/mean", "stats/temperature/min", "stats/temperature/max"] {
        let e = s.entity(series).unwrap_or_else(|| panic!("no {series}"));
        assert_eq!(e.temporal_rows, FRAMES as usize, "{series}");
        assert_eq!(e.components["Scalars:scalars"].instances, vec![1; FRAMES as usize]);
    }
    let log = s.entity(thermobed_record::TEXT_ENTITY).unwrap();
    assert_eq!(log.components["TextLog:text"].instances, vec![1; FRAMES as usize]);
    assert_eq!(log.components["TextLog:level"].instances.len(), FRAMES as usize);
    let c = s.entity("bed/contacts").unwrap();
    assert_eq!(c.components["LineStrips3D:strips"].instances, [N - 1]);
    assert_eq!(c.components[thermobed_record::VALUE_FIELD].instances, [N - 1]);
}

#[test]
fn ecs_system_logs_every_k_steps() {
    let path = scratch("system.rrd");
    let mut world = World::new();
    world.insert_resource(Recorder::create(&path, "thermobed_test").unwrap());
    world.insert_resource(RecordSettings {
        every: 4,
        entity: "p".into(),
        scale: TemperatureScale::new(300.0, 400.0),
        stats: None,
    });
    world.insert_resource(bodies(3, 4));
    world.insert_resource(SimClock::new(0.5));
    let mut schedule = Schedule::default();
    schedule.add_systems(record_bodies);
    for _ in 0..10 {
        let mut clock = world.resource_mut::<SimClock>();
        clock.step += 1;
        clock.time += clock.dt;
        schedule.run(&mut world);
    }
    world.remove_resource::<Recorder>().unwrap().finish().unwrap();
    let s = summarize(&path).unwrap();
    let p = s.entity("p").unwrap();
    assert_eq!(p.components["Ellipsoids3D:centers"].instances, [7, 7]);
    assert_eq!(p.times["step"].iter().copied().collect::<Vec<_>>(), [4, 8]);
    assert_eq!(p.times["sim_time"].iter().copied().collect::<Vec<_>>(), [2_000_000_000, 4_000_000_000]);
    assert!(s.entity("stats/temperature/mean").is_none());
}

#[test]
fn disabled_recorder_is_a_no_op_and_bad_paths_fail() {
    let mut rec = Recorder::disabled();
    assert!(!rec.is_enabled());
    rec.set_time(3, 1.0);
    rec.log_scalar("x", 1.0).unwrap();
    let b = bodies(2, 2);
    rec.log_bodies("p", &b, &b.poses, TemperatureScale::new(0.0, 1.0)).unwrap();
    rec.finish().unwrap();

    let missing_dir = scratch("no-such-dir").join("x.rrd");
    let err = Recorder::create(&missing_dir, "thermobed_test").unwrap_err();
    assert!(format!("{err:#}").contains("x.rrd"), "{err:#}");
}

#[test]
fn mismatched_lengths_are_errors() {
    let path = scratch("mismatch.rrd");
    let rec = Recorder::create(&path, "thermobed_test").unwrap();
    let b = bodies(2, 2);
    let position: Vec<_> = b.poses.iter().map(|p| p.position).collect();
    let err = rec.log_particles("p", &position, &position[..3], &[], &b.temperature, TemperatureScale::new(0.0, 1.0));
    assert!(err.is_err());
    rec.finish().unwrap();
}

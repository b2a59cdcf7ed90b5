//! A small deterministic bed and a recording of it, shared by the tests.
#![allow(dead_code)]

use std::path::PathBuf;

use glam::{DQuat, DVec3};
use thermobed_record::{Level, RecordSettings, Recorder, TemperatureScale};
use thermobed_systems::bodies::Bodies;
use thermobed_systems::components::Pose;
use thermobed_systems::shape::Shape;
use thermobed_systems::timestep::SimClock;
use thermobed_systems::walls::Domain;

pub const N_SPHERES: usize = 25;
pub const N_ELLIPSOIDS: usize = 25;
pub const N: usize = N_SPHERES + N_ELLIPSOIDS;
pub const FRAMES: u64 = 5;
pub const EVERY: u64 = 10;
pub const DT: f64 = 1e-5;

/// A fresh path in the test's scratch directory.
pub fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("thermobed-record");
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    let _ = std::fs::remove_file(&p);
    p
}

/// `n` particles on a jittered grid in a 10 mm box, spheres first then ellipsoids, temperatures
/// rising with height from 300 K to 400 K.
pub fn bodies(n_spheres: usize, n_ellipsoids: usize) -> Bodies {
    let n = n_spheres + n_ellipsoids;
    let mut b = Bodies::default();
    for i in 0..n {
        let f = i as f64;
        let p = DVec3::new((f * 0.37).fract(), (f * 0.61).fract(), (i as f64 + 0.5) / n as f64) * 0.01;
        let shape = if i < n_spheres {
            Shape::Sphere { radius: 4e-4 + 1e-5 * (i % 7) as f64 }
        } else {
            Shape::Ellipsoid { semi_axes: DVec3::new(6e-4, 4e-4, 3e-4) }
        };
        b.poses.push(Pose {
            position: p,
            orientation: DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 3.0).normalize(), 0.1 * f),
        });
        b.radius.push(shape.bounding_radius());
        b.shape.push(shape);
        b.mass.push(1e-6);
        b.material.push(0);
        b.inv_mass.push(1e6);
        b.inv_inertia.push(1e13);
        b.temperature.push(300.0 + 100.0 * p.z / 0.01);
    }
    b
}

pub fn domain() -> Domain {
    Domain::new(DVec3::splat(0.01), [true, false], true, DVec3::new(0.0, 0.0, -9.81))
}

/// Write the reference recording: domain and layers (static), [`FRAMES`] frames of [`N`]
/// particles every [`EVERY`] steps with temperature statistics, one scalar and one text line per
/// frame, one contact network.
pub fn write_reference(name: &str) -> PathBuf {
    let path = scratch(name);
    let mut rec = Recorder::create(&path, "thermobed_test").unwrap();
    rec.log_domain("domain", &domain()).unwrap();
    rec.log_layers("layers", (0.0, 0.002), (0.008, 0.01), (0.01, 0.01)).unwrap();
    let settings = RecordSettings {
        every: EVERY,
        entity: "bed/particles".into(),
        scale: TemperatureScale::new(300.0, 400.0),
        stats: Some("stats".into()),
    };
    let mut b = bodies(N_SPHERES, N_ELLIPSOIDS);
    let mut clock = SimClock::new(DT);
    for frame in 0..FRAMES {
        clock.step = frame * EVERY;
        clock.time = clock.step as f64 * DT;
        thermobed_record::record_frame(&mut rec, &settings, &b, &b.poses, &clock, None).unwrap();
        rec.log_scalar("stats/heat_flux", 10.0 * frame as f64).unwrap();
        rec.log_text(Level::Info, &format!("frame {frame}")).unwrap();
        for t in &mut b.temperature {
            *t += 1.0;
        }
        for p in &mut b.poses {
            p.position.z -= 1e-5;
        }
    }
    let segs: Vec<(DVec3, DVec3)> = (0..N - 1).map(|i| (b.poses[i].position, b.poses[i + 1].position)).collect();
    let vals: Vec<f64> = (0..N - 1).map(|i| i as f64).collect();
    rec.log_contacts("bed/contacts", &segs, &vals, TemperatureScale::new(0.0, N as f64), 2e-5).unwrap();
    rec.finish().unwrap();
    path
}

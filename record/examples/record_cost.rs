//! Logging cost and file size of particle frames.
//!
//! `cargo run --release -p thermobed-record --example record_cost -- [particles] [frames] [out.rrd]`
//! (defaults 6700, 100, `$TMPDIR/record_cost.rrd`): logs `frames` frames of `particles` particles
//! (half spheres, half ellipsoids, moving and warming a little each frame) and prints the time on
//! the calling thread per particle, the wall time including the final flush, and the file size
//! per particle per frame.

use std::time::Instant;

use glam::{DQuat, DVec3};
use thermobed_record::{Recorder, TemperatureScale};
use thermobed_systems::bodies::Bodies;
use thermobed_systems::components::Pose;
use thermobed_systems::shape::Shape;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(6700);
    let frames: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(100);
    let path = args.next().map(Into::into).unwrap_or_else(|| std::env::temp_dir().join("record_cost.rrd"));

    let mut b = Bodies::default();
    for i in 0..n {
        let f = i as f64;
        b.poses.push(Pose {
            position: DVec3::new((f * 0.37).fract(), (f * 0.61).fract(), f / n as f64) * 0.05,
            orientation: DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 3.0).normalize(), 0.1 * f),
        });
        b.shape.push(if i % 2 == 0 {
            Shape::Sphere { radius: 5e-4 }
        } else {
            Shape::Ellipsoid { semi_axes: DVec3::new(7e-4, 5e-4, 4e-4) }
        });
        b.temperature.push(300.0 + 100.0 * f / n as f64);
    }
    let scale = TemperatureScale::new(300.0, 400.0);

    let wall = Instant::now();
    let mut rec = Recorder::create(&path, "thermobed_record_cost")?;
    let mut logging = std::time::Duration::ZERO;
    for frame in 0..frames {
        rec.set_time(frame * 100, frame as f64 * 1e-3);
        let t = Instant::now();
        rec.log_bodies("bed/particles", &b, &b.poses, scale)?;
        logging += t.elapsed();
        for (k, p) in b.poses.iter_mut().enumerate() {
            p.position.z -= 1e-6 * (k % 5) as f64;
            p.orientation *= DQuat::from_rotation_z(1e-3);
        }
        for t in &mut b.temperature {
            *t += 0.1;
        }
    }
    rec.finish()?;
    let wall = wall.elapsed();
    let size = std::fs::metadata(&path)?.len();
    let per = (n as u64 * frames) as f64;
    println!("{n} particles x {frames} frames -> {} ({size} bytes)", path.display());
    println!(
        "caller thread: {:.3} ms/frame, {:.0} ns/particle",
        logging.as_secs_f64() * 1e3 / frames as f64,
        logging.as_secs_f64() * 1e9 / per
    );
    println!(
        "wall incl. flush: {:.3} ms/frame, {:.0} ns/particle",
        wall.as_secs_f64() * 1e3 / frames as f64,
        wall.as_secs_f64() * 1e9 / per
    );
    println!("file: {:.1} bytes/particle/frame", size as f64 / per);
    Ok(())
}

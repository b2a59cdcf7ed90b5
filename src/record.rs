//! Recording a run to `bed.rrd` (rerun, off-screen) from the application side: the particles every
//! `output.record_every` steps (`thermobed_record::record_bodies` in `StepSet::Record`), kinetic
//! energy and contact counts as time series, the box, and a text log of the phases; the thermal
//! phase logs its state through [`with`] ([`crate::thermal::record_state`]).

use std::path::Path;

use anyhow::Result;
use bevy_ecs::prelude::{IntoScheduleConfigs, Res, ResMut, World};

use thermobed_record::{record_bodies, record_frame, ColorScale, Level, RecordSettings, Recorder};
use thermobed_systems::bodies::Bodies;
use thermobed_systems::observe::BedStats;
use thermobed_systems::schedule::StepSet;
use thermobed_systems::timestep::SimClock;
use thermobed_systems::walls::Domain;

use crate::scenario::{Phase, Scenario};
use crate::sim::Simulation;

/// Name of the recording in the output folder.
pub const RECORDING: &str = "bed.rrd";
/// Name while the run is in progress: renamed to [`RECORDING`] when the run ends well, so a failed
/// run never leaves a recording that looks complete.
pub const PARTIAL: &str = "bed.rrd.partial";

/// Start recording `sim` into `dir/bed.rrd`: resources, the record systems, the static box.
pub fn start(sim: &mut Simulation, s: &Scenario, dir: &Path) -> Result<()> {
    let rec = Recorder::create(&dir.join(PARTIAL), "thermobed")?;
    // A fixed temperature scale for the whole run: from the particles' initial temperatures and
    // every Thermal phase's layer temperatures.
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for p in &s.particles {
        lo = lo.min(p.temperature);
        hi = hi.max(p.temperature);
    }
    for ph in &s.phases {
        match ph {
            Phase::Thermal { hot, cold, .. } => {
                lo = lo.min(*cold);
                hi = hi.max(*hot);
            }
            Phase::Import { temperature, .. } => {
                lo = lo.min(*temperature);
                hi = hi.max(*temperature);
            }
            _ => {}
        }
    }
    if !lo.is_finite() || !hi.is_finite() {
        (lo, hi) = (273.15, 373.15);
    }
    if hi - lo < 1.0 {
        (lo, hi) = (lo - 0.5, hi + 0.5);
    }
    let settings = RecordSettings {
        every: s.output.record_every,
        entity: "bed/particles".into(),
        scale: ColorScale::new(lo, hi),
        stats: Some("stats".into()),
    };
    rec.log_domain("bed", sim.world.resource::<Domain>())?;
    sim.world.insert_resource(rec);
    sim.world.insert_resource(settings);
    sim.schedule.add_systems((record_bodies, record_bed_stats).in_set(StepSet::Record));
    Ok(())
}

/// Kinetic energy and contact counts whenever the bed is observed.
fn record_bed_stats(mut rec: ResMut<Recorder>, stats: Res<BedStats>, clock: Res<SimClock>, bodies: Res<Bodies>) {
    let n = bodies.len();
    if !rec.is_enabled() || stats.step != clock.step {
        return;
    }
    rec.set_time(clock.step, clock.time);
    let r = rec.log_scalar("stats/kinetic_energy_j", stats.kinetic_energy).and_then(|()| {
        rec.log_scalar("stats/touching_pairs", stats.touching_pairs as f64)?;
        // Mean number of particle–particle contacts per particle (whole bed).
        if n > 0 {
            rec.log_scalar("stats/coordination_number", 2.0 * stats.touching_pairs as f64 / n as f64)?;
        }
        rec.log_scalar("stats/max_overlap_ratio", stats.max_overlap_ratio)
    });
    rec.defer_error(r);
}

/// Run `f` on the recorder if the world has one.
/// (The clock's time is set first; `f` may set another.)
pub fn with(world: &mut World, f: impl FnOnce(&mut Recorder, &World) -> Result<()>) {
    if let Some(mut rec) = world.remove_resource::<Recorder>() {
        if rec.is_enabled() {
            {
                let clock = world.resource::<SimClock>();
                rec.set_time(clock.step, clock.time);
            }
            let r = f(&mut rec, world);
            rec.defer_error(r);
        }
        world.insert_resource(rec);
    }
}

/// A line in the recording's text log.
pub fn log(world: &mut World, text: &str) {
    with(world, |rec, _| rec.log_text(Level::Info, text));
}

/// A frame of the particles now (e.g. at the end of a phase).
pub fn frame(world: &mut World) {
    if world.get_resource::<RecordSettings>().is_none() {
        return;
    }
    with(world, |rec, w| {
        let poses = thermobed_systems::bodies::poses_of(w);
        record_frame(rec, w.resource::<RecordSettings>(), w.resource::<Bodies>(), &poses, w.resource::<SimClock>())
    });
}

/// Close the recording (flush and footer) and give it its final name; errors of any logging call
/// surface here.
pub fn finish(world: &mut World, dir: &Path) -> Result<()> {
    match world.remove_resource::<Recorder>() {
        Some(rec) if rec.is_enabled() => {
            rec.finish()?;
            std::fs::rename(dir.join(PARTIAL), dir.join(RECORDING))?;
            Ok(())
        }
        _ => Ok(()),
    }
}

/// Remove the recording of a failed run.
pub fn discard(dir: &Path) {
    let _ = std::fs::remove_file(dir.join(PARTIAL));
}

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
        let contacts = w.get_resource::<thermobed_systems::contacts::ContactList>();
        record_frame(
            rec,
            w.resource::<RecordSettings>(),
            w.resource::<Bodies>(),
            &poses,
            w.resource::<SimClock>(),
            contacts,
        )
    });
}

/// The run's results as a short markdown document (the viewer's "results" panel): the bed, and
/// per thermal phase the effective conductivity and the heat path shares.
pub fn results_markdown(results: &serde_json::Map<String, serde_json::Value>) -> String {
    let f = |k: &str| results.get(k).and_then(|v| v.as_f64());
    let mut md = format!("## {}\n\n", results.get("scenario").and_then(|v| v.as_str()).unwrap_or("thermobed run"));
    if results.get("complete").and_then(|v| v.as_bool()) == Some(false) {
        md.push_str("**Interrupted**: the run did not finish.\n\n");
    }
    let phases = results.get("phases").and_then(|v| v.as_array()).cloned().unwrap_or_default();
    for (k, ph) in phases.iter().enumerate() {
        let Some(etc) = ph.get("etc_w_per_m_k").and_then(|v| v.as_f64()) else { continue };
        md.push_str(&format!("**ETC {etc:.4} W/(m K)**"));
        if let Some(r) = ph.get("etc_over_k_fluid").and_then(|v| v.as_f64()) {
            md.push_str(&format!(" = {r:.2} k_fluid"));
        }
        md.push_str(&format!(" (phase {k})\n\n"));
        if let Some(paths) = ph.get("path_fractions").and_then(|v| v.as_object()) {
            let parts: Vec<String> = paths
                .iter()
                .map(|(name, v)| format!("{} {:.1} %", name.replace('_', " "), 100.0 * v.as_f64().unwrap_or(0.0)))
                .collect();
            md.push_str(&format!("heat by path: {}\n\n", parts.join(", ")));
        }
    }
    let mut bed = Vec::new();
    if let Some(n) = results.get("particles").and_then(|v| v.as_u64()) {
        bed.push(format!("{n} particles"));
    }
    if let Some(p) = f("packing_fraction") {
        bed.push(format!("packing fraction {p:.4}"));
    }
    if let Some(z) = f("coordination_number") {
        bed.push(format!("{z:.2} contacts per particle"));
    }
    if let Some(n) = results.get("steps").and_then(|v| v.as_u64()) {
        bed.push(format!("{n} steps"));
    }
    if !bed.is_empty() {
        md.push_str(&format!("bed: {}\n", bed.join(", ")));
    }
    md
}

/// Log the run's results document (see [`results_markdown`]) at the recording's current time.
pub fn results_document(world: &mut World, results: &serde_json::Map<String, serde_json::Value>) {
    let md = results_markdown(results);
    with(world, |rec, _| rec.log_document(thermobed_record::RESULTS_ENTITY, &md));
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

//! The ECS side: [`RecordSettings`] and the [`record_bodies`] system for `StepSet::Record`.

use anyhow::Result;
use bevy_ecs::prelude::{Res, ResMut, Resource};
use thermobed_systems::bodies::{Bodies, Poses};
use thermobed_systems::components::Pose;
use thermobed_systems::contacts::ContactList;
use thermobed_systems::timestep::SimClock;

use crate::colormap::TemperatureScale;
use crate::recorder::Recorder;

/// What [`record_bodies`] logs and how often (resource).
#[derive(Resource, Clone, Debug, PartialEq)]
pub struct RecordSettings {
    /// Log a frame on the steps that are multiples of `every` (counted by `SimClock::step`, i.e.
    /// after the step's clock advance); 0 never logs.
    pub every: u64,
    /// Entity path of the particles' `Ellipsoids3D` batch.
    pub entity: String,
    /// Colour range of the temperatures [K].
    pub scale: TemperatureScale,
    /// Entity prefix of the temperature statistics time series (`{prefix}/temperature/mean`,
    /// `min`, `max` [K]); `None` logs none.
    pub stats: Option<String>,
}

impl Default for RecordSettings {
    fn default() -> Self {
        RecordSettings {
            every: 100,
            entity: "bed/particles".into(),
            scale: TemperatureScale::new(273.15, 373.15),
            stats: Some("stats".into()),
        }
    }
}

impl RecordSettings {
    /// True if a frame is due at `step`.
    pub fn is_due(&self, step: u64) -> bool {
        self.every != 0 && step.is_multiple_of(self.every)
    }
}

/// Touching contacts per particle (one count per body, as `f64`) of `contacts`.
pub fn contacts_per_particle(contacts: &ContactList, n: usize) -> Vec<f64> {
    let mut c = vec![0.0; n];
    for k in contacts.iter().filter(|k| k.touching()) {
        for b in [k.i as usize, k.j as usize] {
            if let Some(x) = c.get_mut(b) {
                *x += 1.0;
            }
        }
    }
    c
}

/// Log one frame of `bodies` at the clock's time: the particles and, if asked, the temperature
/// statistics. Use it outside the schedule, e.g. for the initial state. With `contacts`, a frame in
/// which every particle has the same temperature is coloured by contacts per particle instead
/// (see [`crate::Colouring`]).
pub fn record_frame(
    rec: &mut Recorder,
    settings: &RecordSettings,
    bodies: &Bodies,
    poses: &[Pose],
    clock: &SimClock,
    contacts: Option<&ContactList>,
) -> Result<()> {
    if !rec.is_enabled() {
        return Ok(());
    }
    rec.set_time(clock.step, clock.time);
    let counts = contacts.map(|c| contacts_per_particle(c, bodies.len()));
    let colouring = rec.log_bodies_coloured(&settings.entity, bodies, poses, settings.scale, counts.as_deref())?;
    rec.note_colouring(colouring, settings.scale)?;
    if let Some(prefix) = &settings.stats {
        let (mut sum, mut n, mut lo, mut hi) = (0.0, 0usize, f64::INFINITY, f64::NEG_INFINITY);
        for &t in bodies.temperature.iter().filter(|t| t.is_finite()) {
            sum += t;
            n += 1;
            lo = lo.min(t);
            hi = hi.max(t);
        }
        if n > 0 {
            rec.log_scalar(&format!("{prefix}/temperature/mean"), sum / n as f64)?;
            rec.log_scalar(&format!("{prefix}/temperature/min"), lo)?;
            rec.log_scalar(&format!("{prefix}/temperature/max"), hi)?;
        }
    }
    Ok(())
}

/// Log the particles every `RecordSettings::every` steps; meant for `StepSet::Record`. Needs the
/// resources [`Recorder`], [`RecordSettings`], `Bodies` and `SimClock` (and the particles' poses). A logging error is kept
/// in the recorder and returned by [`Recorder::finish`].
pub fn record_bodies(
    mut rec: ResMut<Recorder>,
    settings: Res<RecordSettings>,
    bodies: Res<Bodies>,
    poses: Poses,
    clock: Res<SimClock>,
    contacts: Option<Res<ContactList>>,
) {
    if !rec.is_enabled() || !settings.is_due(clock.step) {
        return;
    }
    let r = record_frame(&mut rec, &settings, &bodies, poses.get(), &clock, contacts.as_deref());
    rec.defer_error(r);
}

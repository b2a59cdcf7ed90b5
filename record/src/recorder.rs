//! [`Recorder`]: a rerun `RecordingStream` writing to an `.rrd` file, or a no-op.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use bevy_ecs::prelude::Resource;
use glam::{DQuat, DVec3};
use rerun::external::arrow::array::{ArrayRef, Float64Array};
use rerun::{AnyValues, RecordingStream, RecordingStreamBuilder};
use thermobed_systems::bodies::Bodies;
use thermobed_systems::components::Pose;
use thermobed_systems::geometry::convex::{ConvexShape, Drawing};
use thermobed_systems::shape::Shape;
use thermobed_systems::walls::Domain;

use crate::colormap::ColorScale;

use crate::names::*;

/// Contacts per particle at the bright end of the [`Colouring::Contacts`] scale.
pub const CONTACTS_SCALE_MAX: f64 = 10.0;

/// What the particles' colours show in a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Colouring {
    /// Temperature on the run's fixed scale (inferno: dark = cold, bright = hot).
    Temperature,
    /// Touching contacts per particle, 0 to [`CONTACTS_SCALE_MAX`] (viridis: dark blue = none,
    /// yellow = many): frames in which every particle has the same temperature.
    Contacts,
}

/// Severity of a [`Recorder::log_text`] line (rerun's `TextLogLevel`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    Error,
    Warn,
    Info,
    Debug,
}

impl Level {
    fn as_str(self) -> &'static str {
        match self {
            Level::Error => rerun::TextLogLevel::ERROR,
            Level::Warn => rerun::TextLogLevel::WARN,
            Level::Info => rerun::TextLogLevel::INFO,
            Level::Debug => rerun::TextLogLevel::DEBUG,
        }
    }
}

/// Writes a rerun recording (`.rrd`) of a simulation, off-screen; or does nothing
/// ([`Recorder::disabled`]). A `Resource`, so that ECS systems such as
/// [`record_bodies`](crate::record_bodies) can log.
///
/// Positions and sizes are in metres, times in seconds, temperatures in kelvin. Rerun stores
/// geometry as `f32`, which is ample for beds up to metres across at micrometre detail.
///
/// Every logged row carries the two timelines [`STEP_TIMELINE`] (sequence) and
/// [`SIM_TIME_TIMELINE`] (duration) as last set by [`Recorder::set_time`]; the recorder applies
/// them itself on each call, so logging from any thread sees the same time. Rerun's automatic
/// `log_time` (wall clock) timeline is switched off so that recordings only depend on the run.
///
/// Logging errors of the ECS system are kept and returned by [`Recorder::finish`].
#[derive(Resource)]
pub struct Recorder {
    stream: Option<RecordingStream>,
    path: Option<PathBuf>,
    step: u64,
    sim_time: f64,
    deferred_error: Option<String>,
    /// What the particles' colours showed in the last frame (a log line says when it changes).
    colouring: Option<Colouring>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.path)
            .field("step", &self.step)
            .field("sim_time", &self.sim_time)
            .finish_non_exhaustive()
    }
}

fn f32x3(v: DVec3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn quat_xyzw(q: DQuat) -> rerun::Quaternion {
    rerun::Quaternion::from_xyzw([q.x as f32, q.y as f32, q.z as f32, q.w as f32])
}

/// Half sizes [m] of the ellipsoid that draws a shape, body frame (its `ConvexShape::drawing`).
pub fn half_size(shape: &Shape) -> DVec3 {
    match shape.drawing() {
        Drawing::Ellipsoid { half_size } => half_size,
    }
}

impl Recorder {
    /// Start a recording of application `app_id` saved to the file `path` (created or truncated;
    /// its directory must exist). Errors if the file cannot be created or `app_id` is empty
    /// (rerun replaces characters other than ASCII letters, digits and `_ - [ ] :` or space, e.g.
    /// dots, by `-` and appends a hash).
    pub fn create(path: &Path, app_id: &str) -> Result<Recorder> {
        let app = rerun::ApplicationId::try_new(app_id).with_context(|| format!("application id {app_id:?}"))?;
        let stream = RecordingStreamBuilder::new(app)
            // An explicit file is asked for: ignore the `RERUN=off` environment switch.
            .enabled(true)
            .with_blueprint(crate::layout::thermobed_layout())
            .save(path)
            .with_context(|| format!("creating rerun recording {}", path.display()))?;
        stream.set_log_time_enabled(false);
        Ok(Recorder {
            stream: Some(stream),
            path: Some(path.to_owned()),
            step: 0,
            sim_time: 0.0,
            deferred_error: None,
            colouring: None,
        })
    }

    /// A recorder that logs nothing (every call is a cheap no-op), e.g. for `--no-record`.
    pub fn disabled() -> Recorder {
        Recorder { stream: None, path: None, step: 0, sim_time: 0.0, deferred_error: None, colouring: None }
    }

    /// True when logging goes to a file.
    pub fn is_enabled(&self) -> bool {
        self.stream.is_some()
    }

    /// The file being written, if any.
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    /// The underlying rerun stream, for logging other archetypes. Its thread-local time is not
    /// managed: call [`Recorder::apply_time`] first on the logging thread.
    pub fn stream(&self) -> Option<&RecordingStream> {
        self.stream.as_ref()
    }

    /// Set the time of the rows logged from now on: `step` on the [`STEP_TIMELINE`] and
    /// `sim_time_s` [s] on the [`SIM_TIME_TIMELINE`].
    pub fn set_time(&mut self, step: u64, sim_time_s: f64) {
        self.step = step;
        self.sim_time = sim_time_s;
    }

    /// The time set last: (step, simulated time [s]).
    pub fn time(&self) -> (u64, f64) {
        (self.step, self.sim_time)
    }

    /// Set the stream's time on the calling thread (rerun keeps it per thread).
    pub fn apply_time(&self) {
        if let Some(s) = &self.stream {
            s.set_time_sequence(STEP_TIMELINE, self.step as i64);
            s.set_duration_secs(SIM_TIME_TIMELINE, self.sim_time);
        }
    }

    fn timed(&self) -> Option<&RecordingStream> {
        self.apply_time();
        self.stream.as_ref()
    }

    /// Log particles at `entity` as one `Ellipsoids3D` batch: centres [m], semi-axes [m] in the
    /// body frame, orientations (body → world; empty for all identity), coloured by `temperatures`
    /// [K] on `scale`. The temperatures themselves are logged on the same entity as the
    /// [`TEMPERATURE_FIELD`] component (`f64` per instance). Spheres are ellipsoids with equal
    /// semi-axes.
    pub fn log_particles(
        &self,
        entity: &str,
        centers: &[DVec3],
        half_sizes: &[DVec3],
        rotations: &[DQuat],
        temperatures: &[f64],
        scale: ColorScale,
    ) -> Result<()> {
        let colors: Vec<[u8; 4]> = temperatures.iter().map(|&t| scale.color(t)).collect();
        self.log_particles_coloured(entity, centers, half_sizes, rotations, temperatures, &colors, None)
    }

    /// [`Recorder::log_particles`] with the colours given (sRGBA, one per particle) and, if given,
    /// one more per-particle field `(name, values)` on the entity.
    #[allow(clippy::too_many_arguments)]
    pub fn log_particles_coloured(
        &self,
        entity: &str,
        centers: &[DVec3],
        half_sizes: &[DVec3],
        rotations: &[DQuat],
        temperatures: &[f64],
        colors: &[[u8; 4]],
        field: Option<(&'static str, &[f64])>,
    ) -> Result<()> {
        let Some(rec) = self.timed() else { return Ok(()) };
        let n = centers.len();
        if half_sizes.len() != n
            || temperatures.len() != n
            || colors.len() != n
            || field.is_some_and(|(_, v)| v.len() != n)
            || !(rotations.is_empty() || rotations.len() == n)
        {
            bail!(
                "log_particles({entity}): {n} centres but {} half sizes, {} rotations, {} temperatures, {} colours{}",
                half_sizes.len(),
                rotations.len(),
                temperatures.len(),
                colors.len(),
                field.map(|(f, v)| format!(", {} {f}", v.len())).unwrap_or_default()
            );
        }
        let mut ell = rerun::Ellipsoids3D::from_centers_and_half_sizes(
            centers.iter().map(|&c| f32x3(c)),
            half_sizes.iter().map(|&h| f32x3(h)),
        )
        .with_colors(colors.iter().map(|&c| rerun::Color::from(c)))
        .with_fill_mode(rerun::FillMode::Solid);
        if !rotations.is_empty() {
            ell = ell.with_quaternions(rotations.iter().map(|&q| quat_xyzw(q)));
        }
        let mut values = AnyValues::default().with_component_from_data(
            TEMPERATURE_FIELD,
            Arc::new(Float64Array::from(temperatures.to_vec())) as ArrayRef,
        );
        if let Some((name, v)) = field {
            values = values.with_component_from_data(name, Arc::new(Float64Array::from(v.to_vec())) as ArrayRef);
        }
        rec.log(entity, &[&ell as &dyn rerun::AsComponents, &values])?;
        Ok(())
    }

    /// Log all particles of `bodies` with their `poses` (index order; positions, shapes,
    /// orientations, temperatures) at `entity`, see [`Recorder::log_particles`].
    pub fn log_bodies(&self, entity: &str, bodies: &Bodies, poses: &[Pose], scale: ColorScale) -> Result<()> {
        self.log_bodies_coloured(entity, bodies, poses, scale, None).map(|_| ())
    }

    /// [`Recorder::log_bodies`], coloured by the touching contacts per particle `contacts` (one
    /// count per body) when given and every body has the same temperature, else by temperature.
    /// Returns the colouring used.
    pub fn log_bodies_coloured(
        &self,
        entity: &str,
        bodies: &Bodies,
        poses: &[Pose],
        scale: ColorScale,
        contacts: Option<&[f64]>,
    ) -> Result<Colouring> {
        if !self.is_enabled() {
            return Ok(Colouring::Temperature);
        }
        let half: Vec<DVec3> = bodies.shape.iter().map(half_size).collect();
        let temps: Vec<f64> = if bodies.temperature.len() == bodies.len() {
            bodies.temperature.clone()
        } else {
            vec![f64::NAN; bodies.len()]
        };
        let position: Vec<DVec3> = poses.iter().map(|p| p.position).collect();
        let orientation: Vec<glam::DQuat> = poses.iter().map(|p| p.orientation).collect();
        let (lo, hi) = temps.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &t| (a.min(t), b.max(t)));
        // One temperature (or none known): the temperature scale would paint every particle alike.
        let isothermal = !(hi - lo > 1e-9 * (scale.max - scale.min).abs().max(1e-300));
        match contacts {
            Some(c) if isothermal && c.len() == bodies.len() => {
                let colors: Vec<[u8; 4]> =
                    c.iter().map(|&k| crate::colormap::viridis(k / CONTACTS_SCALE_MAX)).collect();
                self.log_particles_coloured(
                    entity,
                    &position,
                    &half,
                    &orientation,
                    &temps,
                    &colors,
                    Some((CONTACTS_FIELD, c)),
                )?;
                Ok(Colouring::Contacts)
            }
            _ => {
                self.log_particles(entity, &position, &half, &orientation, &temps, scale)?;
                Ok(Colouring::Temperature)
            }
        }
    }

    /// Note what the frame just logged was coloured by; when it changes, a line at
    /// [`COLOUR_NOTE_ENTITY`] (shown in the log view) says what the colours now mean.
    pub fn note_colouring(&mut self, c: Colouring, scale: ColorScale) -> Result<()> {
        if self.colouring == Some(c) {
            return Ok(());
        }
        self.colouring = Some(c);
        let text = match c {
            Colouring::Temperature => {
                format!("particle colour: temperature, {:.1} K (dark) to {:.1} K (bright)", scale.min, scale.max)
            }
            Colouring::Contacts => format!(
                "particle colour: touching contacts per particle, 0 (dark blue) to {CONTACTS_SCALE_MAX:.0} (yellow); \
                 the bed is at one temperature"
            ),
        };
        let Some(rec) = self.timed() else { return Ok(()) };
        rec.log(COLOUR_NOTE_ENTITY, &rerun::TextLog::new(text).with_level(Level::Info.as_str()))?;
        Ok(())
    }

    /// Log a markdown document at `entity` (rerun `TextDocument`), e.g. the run's results at
    /// [`RESULTS_ENTITY`].
    pub fn log_document(&self, entity: &str, markdown: &str) -> Result<()> {
        let Some(rec) = self.timed() else { return Ok(()) };
        rec.log(entity, &rerun::TextDocument::from_markdown(markdown))?;
        Ok(())
    }

    /// Log the simulation box of `domain` (static): its outline as a wireframe box at
    /// `{entity}/box` and its plane walls, clipped to the box, as thin translucent boxes at
    /// `{entity}/walls`. Walls whose normal is not along an axis are left out.
    pub fn log_domain(&self, entity: &str, domain: &Domain) -> Result<()> {
        let Some(rec) = self.timed() else { return Ok(()) };
        let size = domain.size;
        rec.log_static(
            format!("{entity}/box"),
            &rerun::Boxes3D::from_centers_and_half_sizes([f32x3(size * 0.5)], [f32x3(size * 0.5)])
                .with_colors([rerun::Color::from_unmultiplied_rgba(160, 160, 160, 255)])
                .with_fill_mode(rerun::FillMode::MajorWireframe),
        )?;
        let mut centers = Vec::new();
        let mut halves = Vec::new();
        for w in &domain.walls {
            let a = w.normal.abs();
            let axis = if a.x >= a.y && a.x >= a.z {
                0
            } else if a.y >= a.z {
                1
            } else {
                2
            };
            if a[axis] < 1.0 - 1e-9 {
                continue;
            }
            let mut c = size * 0.5;
            c[axis] = w.point[axis];
            let mut h = size * 0.5;
            h[axis] = 0.0;
            centers.push(f32x3(c));
            halves.push(f32x3(h));
        }
        if !centers.is_empty() {
            rec.log_static(
                format!("{entity}/walls"),
                &rerun::Boxes3D::from_centers_and_half_sizes(centers, halves)
                    .with_colors([rerun::Color::from_unmultiplied_rgba(120, 140, 160, 60)])
                    .with_fill_mode(rerun::FillMode::Solid),
            )?;
        }
        Ok(())
    }

    /// Log the hot and the cold layer (static) as translucent boxes over the lateral extent
    /// `lateral` = (Lx, Ly) [m] starting at x = y = 0, between heights `hot` = (z0, z1) and
    /// `cold` = (z0, z1) [m], at `{entity}/hot` (red) and `{entity}/cold` (blue).
    pub fn log_layers(&self, entity: &str, hot: (f64, f64), cold: (f64, f64), lateral: (f64, f64)) -> Result<()> {
        let Some(rec) = self.timed() else { return Ok(()) };
        for (name, (z0, z1), rgba) in [("hot", hot, [230, 60, 40, 50]), ("cold", cold, [40, 90, 230, 50])] {
            let (lo, hi) = (z0.min(z1), z0.max(z1));
            let center = DVec3::new(0.5 * lateral.0, 0.5 * lateral.1, 0.5 * (lo + hi));
            let half = DVec3::new(0.5 * lateral.0, 0.5 * lateral.1, 0.5 * (hi - lo));
            rec.log_static(
                format!("{entity}/{name}"),
                &rerun::Boxes3D::from_centers_and_half_sizes([f32x3(center)], [f32x3(half)])
                    .with_colors([rerun::Color::from(rgba)])
                    .with_fill_mode(rerun::FillMode::Solid)
                    .with_labels([name]),
            )?;
        }
        Ok(())
    }

    /// Log a contact network at `entity` as `LineStrips3D`: one segment (p, q) [m] per contact,
    /// coloured by `values` on `scale` and drawn with line radius `radius` [m]. The values are
    /// also logged per instance as the [`VALUE_FIELD`] component (`f64`).
    pub fn log_contacts(
        &self,
        entity: &str,
        segments: &[(DVec3, DVec3)],
        values: &[f64],
        scale: ColorScale,
        radius: f64,
    ) -> Result<()> {
        let Some(rec) = self.timed() else { return Ok(()) };
        if values.len() != segments.len() {
            bail!("log_contacts({entity}): {} segments but {} values", segments.len(), values.len());
        }
        let strips = rerun::LineStrips3D::new(segments.iter().map(|&(p, q)| [f32x3(p), f32x3(q)]))
            .with_colors(values.iter().map(|&v| rerun::Color::from(scale.color(v))))
            .with_radii([radius as f32]);
        let vals = AnyValues::default()
            .with_component_from_data(VALUE_FIELD, Arc::new(Float64Array::from(values.to_vec())) as ArrayRef);
        rec.log(entity, &[&strips as &dyn rerun::AsComponents, &vals])?;
        Ok(())
    }

    /// Log one point of the time series at `path` (rerun `Scalars`, plotted against the timelines).
    pub fn log_scalar(&self, path: &str, value: f64) -> Result<()> {
        let Some(rec) = self.timed() else { return Ok(()) };
        rec.log(path, &rerun::Scalars::single(value))?;
        Ok(())
    }

    /// Log a line of text with a severity at [`TEXT_ENTITY`] (rerun `TextLog`).
    pub fn log_text(&self, level: Level, text: &str) -> Result<()> {
        let Some(rec) = self.timed() else { return Ok(()) };
        rec.log(TEXT_ENTITY, &rerun::TextLog::new(text).with_level(level.as_str()))?;
        Ok(())
    }

    /// Keep the first error of a logging call that cannot return it (ECS systems); reported by
    /// [`Recorder::finish`].
    pub fn defer_error(&mut self, r: Result<()>) {
        if let Err(e) = r {
            self.deferred_error.get_or_insert_with(|| format!("{e:#}"));
        }
    }

    /// Flush everything to the file, write rerun's footer and close it. Returns the first error
    /// seen: a deferred logging error, or a failure to write the file.
    pub fn finish(mut self) -> Result<()> {
        let Some(stream) = self.stream.take() else { return Ok(()) };
        let path = self.path.take().unwrap_or_default();
        let flushed = stream.flush_blocking();
        // Drops the file sink: its writer thread appends the footer and closes the file.
        stream.finalize_deferred_sinks();
        drop(stream);
        flushed.with_context(|| format!("writing rerun recording {}", path.display()))?;
        if let Some(e) = self.deferred_error.take() {
            bail!("recording {}: {e}", path.display());
        }
        let len = std::fs::metadata(&path).with_context(|| format!("rerun recording {}", path.display()))?.len();
        if len == 0 {
            bail!("rerun recording {} is empty", path.display());
        }
        Ok(())
    }
}

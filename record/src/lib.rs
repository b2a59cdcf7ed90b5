//! # thermobed-record
//!
//! Off-screen [rerun](https://rerun.io) recordings (`.rrd` files) of thermobed simulations:
//! particles as coloured ellipsoids, the box and the heated/cooled layers, contact networks,
//! scalar time series and text logs, on two timelines, `step` (sequence) and `sim_time`
//! (duration, seconds). Open a file with the rerun viewer (`rerun file.rrd`, PyPI `rerun-sdk`
//! of the same version as the `rerun` crate here) or check it with `rerun rrd verify file.rrd`.
//!
//! The physics crate `thermobed-systems` does not depend on rerun; this crate reads its
//! resources. Units are SI: metres, seconds, kelvin.
//!
//! ```no_run
//! use thermobed_record::{Recorder, TemperatureScale};
//! # fn main() -> anyhow::Result<()> {
//! let mut rec = Recorder::create(std::path::Path::new("out/run.rrd"), "thermobed")?;
//! rec.set_time(0, 0.0);
//! rec.log_scalar("stats/heat_flux", 1.5)?;
//! rec.finish()?;
//! # Ok(()) }
//! ```

mod colormap;
pub mod inspect;
mod layout;
mod names;
mod recorder;
mod system;

pub use colormap::{inferno, viridis, ColorScale, TemperatureScale};
pub use inspect::{summarize, RrdSummary};
pub use layout::thermobed_layout;
pub use names::{
    COLOUR_NOTE_ENTITY, CONTACTS_FIELD, RESULTS_ENTITY, SIM_TIME_TIMELINE, STEP_TIMELINE, TEMPERATURE_FIELD,
    TEXT_ENTITY, VALUE_FIELD,
};
pub use recorder::{half_size, Colouring, Level, Recorder, CONTACTS_SCALE_MAX};
pub use system::{contacts_per_particle, record_bodies, record_frame, RecordSettings};

/// The rerun SDK this crate is built on (for logging other archetypes via [`Recorder::stream`]).
pub use rerun;

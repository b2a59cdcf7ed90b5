//! Names in a recording: its timelines, entities and fields (what the recorder logs under and
//! the viewer's layout shows).

/// Name of the sequence timeline: the simulation step count.
pub const STEP_TIMELINE: &str = "step";
/// Name of the duration timeline: the simulated time [s].
pub const SIM_TIME_TIMELINE: &str = "sim_time";
/// Entity of [`crate::Recorder::log_text`].
pub const TEXT_ENTITY: &str = "log";
/// Entity of the line that says what the particles' colour shows ([`crate::Recorder::note_colouring`]),
/// under [`TEXT_ENTITY`] so that the log view shows it with the run's lines.
pub const COLOUR_NOTE_ENTITY: &str = "log/colour";
/// Field of the per-contact values logged next to a contact network ([`crate::Recorder::log_contacts`]),
/// shown per instance in the viewer's selection panel.
pub const VALUE_FIELD: &str = "value";
/// Field of the per-particle temperatures [K] on the particles' entity.
pub const TEMPERATURE_FIELD: &str = "temperature";
/// Field of the per-particle number of touching contacts on the particles' entity (logged when the
/// particles are coloured by it, see [`crate::Colouring`]).
pub const CONTACTS_FIELD: &str = "contacts";
/// Entity of the run's results document ([`crate::Recorder::log_document`]).
pub const RESULTS_ENTITY: &str = "results";

//! The heat-model registry: name → RON parameters → resources and systems in the Heat set.
//!
//! Every heat path goes through it, the built-in ones included: `contact_conduction`, `gas_gap`
//! and `radiation` are registered here exactly as a user's model is. A scenario enables the
//! built-ins with their own fields of `heat` and any registered model by name under `heat.models`:
//!
//! ```ron
//! heat: Some((
//!     gas: "air",
//!     models: { "volumetric_heating": (power_density: 2e5) },
//! )),
//! ```
//!
//! A plug-in is a type implementing [`HeatModel`] plus a [`Registration`]; a program adds it with
//! [`ModelRegistry::register`] and runs scenarios through [`crate::cli::main_with`] (see
//! `examples/volumetric_heating.rs`). Parameters are parsed with `ron` into the model's own type,
//! so unknown fields and wrong types are reported with their line and column like every other
//! scenario error, before anything runs.

use anyhow::Result;
use bevy_ecs::prelude::*;

use thermobed_systems::schedule::HeatStage;
use thermobed_systems::thermal::*;

/// What a model sees of the bed when it is installed.
#[derive(Clone, Copy, Debug)]
pub struct BedInfo {
    /// Measured porosity of the bed's central region [-].
    pub porosity: f64,
}

/// A heat model with its parameters parsed.
pub trait HeatModel: Send + Sync {
    /// Registered name.
    fn name(&self) -> &str;
    /// Insert the model's resources into the world (called once, before the thermal phase).
    fn install(&self, world: &mut World, bed: &BedInfo) -> Result<()>;
    /// Add the model's systems to a step schedule (normally `.in_set(HeatStage::Paths)`).
    fn add_systems(&self, schedule: &mut Schedule);
    /// Surface gap [m] out to which the model needs pairs in the contact list, given the largest
    /// equivalent radius of the bed. Default 0 (touching pairs only).
    fn record_gap(&self, _r_max: f64) -> f64 {
        0.0
    }
    /// Check the parameters against the scenario before anything runs (`check` and `run` call it;
    /// an error names what is wrong). Default: nothing to check.
    fn validate(&self, _scenario: &crate::scenario::Scenario) -> Result<()> {
        Ok(())
    }
    /// Whether the model's links change with the temperatures (k(T), a T³ term): the steady solve
    /// then rebuilds them at the new temperatures until they settle. Default false.
    fn links_depend_on_temperature(&self, _table: &ThermalTable) -> bool {
        false
    }
}

/// A registered model: its name, a one-line description and its parameter parser.
#[derive(Clone, Copy)]
pub struct Registration {
    pub name: &'static str,
    pub summary: &'static str,
    /// The link set the model's systems write between particles, as `path_fractions` of
    /// `results.json` names its share (`None`: the model adds no links, e.g. a heat source).
    pub path: Option<&'static str>,
    /// Parse the model's parameters from their RON text (errors carry ron's position within the
    /// text) into a ready model.
    pub parse: fn(&str) -> Result<Box<dyn HeatModel>, ron::error::SpannedError>,
}

/// The models a program knows.
#[derive(Clone)]
pub struct ModelRegistry {
    entries: Vec<Registration>,
}

impl Default for ModelRegistry {
    fn default() -> Self {
        Self::builtin()
    }
}

impl ModelRegistry {
    /// The built-in heat paths.
    pub fn builtin() -> Self {
        let mut r = ModelRegistry { entries: Vec::new() };
        r.register(Registration {
            name: "contact_conduction",
            path: Some(CONTACT),
            summary: "Batchelor–O'Brien conduction through contact spots (elliptical contacts for ellipsoids)",
            parse: |t| Ok(Box::new(ContactModel(ron::from_str::<ContactConduction>(t)?))),
        });
        r.register(Registration {
            name: "gas_gap",
            path: Some(GAS_GAP),
            summary: "particle–fluid–particle conduction: VoronoiCone() or FluidLens()",
            parse: |t| Ok(Box::new(GasGapModelEntry(ron::from_str::<GasGapModel>(t)?))),
        });
        r.register(Registration {
            name: "radiation",
            path: Some(RADIATION),
            summary: "local-environment radiation as a pairwise exchange",
            parse: |t| Ok(Box::new(RadiationModel(ron::from_str::<Radiation>(t)?))),
        });
        r
    }

    /// Add a model; a later registration of the same name replaces the earlier one.
    pub fn register(&mut self, r: Registration) -> &mut Self {
        self.entries.retain(|e| e.name != r.name);
        self.entries.push(r);
        self
    }

    /// Builder form of [`ModelRegistry::register`].
    pub fn with(mut self, r: Registration) -> Self {
        self.register(r);
        self
    }

    pub fn get(&self, name: &str) -> Option<&Registration> {
        self.entries.iter().find(|e| e.name == name)
    }

    pub fn names(&self) -> Vec<&'static str> {
        self.entries.iter().map(|e| e.name).collect()
    }

    /// The heat paths of the registered models, in registration order (the built-ins first): the
    /// shares every thermal result lists, 0 for a path the scene does not have.
    pub fn paths(&self) -> Vec<&'static str> {
        self.entries.iter().filter_map(|e| e.path).collect()
    }

    /// The path of the registered model `name`, if it has one.
    pub fn path_of(&self, name: &str) -> Option<&'static str> {
        self.get(name).and_then(|e| e.path)
    }

    pub fn entries(&self) -> &[Registration] {
        &self.entries
    }
}

struct ContactModel(ContactConduction);
struct GasGapModelEntry(GasGapModel);
struct RadiationModel(Radiation);

impl HeatModel for ContactModel {
    fn name(&self) -> &str {
        "contact_conduction"
    }
    fn install(&self, world: &mut World, _bed: &BedInfo) -> Result<()> {
        world.insert_resource(self.0);
        Ok(())
    }
    fn add_systems(&self, schedule: &mut Schedule) {
        schedule.add_systems(contact_conduction.in_set(HeatStage::Paths));
    }
    fn links_depend_on_temperature(&self, table: &ThermalTable) -> bool {
        table.conductivity.iter().any(|k| !k.is_constant())
    }
}

impl HeatModel for GasGapModelEntry {
    fn name(&self) -> &str {
        "gas_gap"
    }
    fn install(&self, world: &mut World, bed: &BedInfo) -> Result<()> {
        let model = self.0.resolved(&world.resource::<thermobed_systems::bodies::Bodies>().shape);
        world.insert_resource(GasGap { model, bed_porosity: bed.porosity });
        Ok(())
    }
    fn add_systems(&self, schedule: &mut Schedule) {
        schedule.add_systems(gas_gap_conduction.in_set(HeatStage::Paths));
    }
    fn record_gap(&self, r_max: f64) -> f64 {
        GasGap { model: self.0, bed_porosity: 0.4 }.cutoff(r_max) * 1.000_001
    }
    fn links_depend_on_temperature(&self, table: &ThermalTable) -> bool {
        // k_s(T), k_f(T), and the mean free path ∝ T.
        table.temperature_dependent() || table.rarefaction.is_some()
    }
}

impl HeatModel for RadiationModel {
    fn name(&self) -> &str {
        "radiation"
    }
    fn install(&self, world: &mut World, _bed: &BedInfo) -> Result<()> {
        world.insert_resource(self.0);
        Ok(())
    }
    fn add_systems(&self, schedule: &mut Schedule) {
        schedule.add_systems(radiation_exchange.in_set(HeatStage::Paths));
    }
    fn record_gap(&self, r_max: f64) -> f64 {
        // Centre distances up to neighbourhood × (sum of equivalent radii).
        self.0.neighbourhood * 2.0 * r_max
    }
    fn links_depend_on_temperature(&self, _table: &ThermalTable) -> bool {
        // The solids' series resistance is linearised at the pair's temperature.
        self.0.solid_resistance
    }
}

//! A plug-in heat model: uniform volumetric heating of every particle (e.g. a catalyst bed with an
//! exothermic reaction, or nuclear heating of pebbles), q = power_density × particle volume [W].
//!
//! It registers itself exactly as the built-in heat paths do and runs scenarios with the normal
//! command line:
//!
//! ```text
//! cargo run --release --example volumetric_heating -- run examples/volumetric_heating.ron
//! ```
//!
//! In the scenario it is enabled by name with its own RON parameters:
//! `heat: Some((gas: "air", models: { "volumetric_heating": (power_density: 2e5) }))`.

use bevy_ecs::prelude::*;
use serde::Deserialize;

use thermobed::models::{BedInfo, HeatModel, ModelRegistry, Registration};
use thermobed_systems::bodies::Bodies;
use thermobed_systems::schedule::HeatStage;
use thermobed_systems::thermal::HeatLinks;

/// Parameters (RON), a resource once installed.
#[derive(Resource, Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VolumetricHeating {
    /// Heat released per unit particle volume [W/m³].
    pub power_density: f64,
}

/// The system: one source per particle, in `HeatStage::Paths` like every heat path.
pub fn volumetric_heating(bodies: Res<Bodies>, p: Res<VolumetricHeating>, mut links: ResMut<HeatLinks>) {
    let Some(q) = links.bypass_change_detection().rebuild_source("volumetric_heating", bodies.len()) else {
        return;
    };
    for (qi, shape) in q.iter_mut().zip(&bodies.shape) {
        *qi = p.power_density * shape.volume();
    }
}

impl HeatModel for VolumetricHeating {
    fn name(&self) -> &str {
        "volumetric_heating"
    }
    fn validate(&self, _scenario: &thermobed::scenario::Scenario) -> anyhow::Result<()> {
        anyhow::ensure!(
            self.power_density.is_finite() && self.power_density >= 0.0,
            "power_density must be ≥ 0 W/m³, got {}",
            self.power_density
        );
        Ok(())
    }
    fn install(&self, world: &mut World, _bed: &BedInfo) -> anyhow::Result<()> {
        world.insert_resource(*self);
        Ok(())
    }
    fn add_systems(&self, schedule: &mut Schedule) {
        schedule.add_systems(volumetric_heating.in_set(HeatStage::Paths));
    }
}

/// The registry entry.
pub fn registration() -> Registration {
    Registration {
        name: "volumetric_heating",
        path: None,
        summary: "uniform heat release per unit particle volume (power_density [W/m³])",
        parse: |text| Ok(Box::new(ron::from_str::<VolumetricHeating>(text)?)),
    }
}

#[allow(dead_code)]
fn main() -> std::process::ExitCode {
    thermobed::cli::main_with(ModelRegistry::builtin().with(registration()))
}

//! `Import`: a packing file as the bed.

use std::path::PathBuf;

use crate::results::PhaseResult;
use anyhow::{Context as _, Result};

use super::{Context, PhaseRun};
use crate::packing::{import_packing, read_packing};
use crate::scenario::LoadedScenario;
use crate::sim::Simulation;

/// Read a packing file (`x y z r [qw qx qy qz a b c]` rows) as the bed.
pub struct Import<'a> {
    pub file: &'a PathBuf,
    pub material: &'a String,
    pub temperature: &'a f64,
}

impl PhaseRun for Import<'_> {
    fn name(&self) -> &'static str {
        "Import"
    }

    fn describe(&self, ls: &LoadedScenario) -> String {
        format!("Import {}", ls.resolve(self.file).display())
    }

    fn builds_bed(&self) -> bool {
        true
    }

    fn run(&self, sim: &mut Simulation, cx: &mut Context) -> Result<PhaseResult> {
        let s = &cx.ls.scenario;
        let path = cx.ls.resolve(self.file);
        let rows = read_packing(&path).with_context(|| format!("phases[{}].Import.file", cx.index))?;
        let mat = s.materials.iter().position(|m| &m.name == self.material).unwrap_or(0);
        import_packing(&mut sim.world, &rows, mat as u16, s.materials[mat].density, *self.temperature, &path)
            .with_context(|| format!("phases[{}].Import.file", cx.index))?;
        sim.set_time_step(s, 0.0)?;
        Ok(PhaseResult::Import { file: path.display().to_string(), particles: rows.len() })
    }
}

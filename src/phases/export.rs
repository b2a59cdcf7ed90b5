//! `Export`: the bed as a packing file.

use std::path::PathBuf;

use crate::results::*;
use anyhow::Result;

use super::{Context, PhaseRun};
use crate::packing::export_packing;
use crate::scenario::LoadedScenario;
use crate::sim::Simulation;

/// Write the bed as a packing file (relative paths: in the output folder).
pub struct Export<'a> {
    pub file: &'a PathBuf,
}

impl PhaseRun for Export<'_> {
    fn name(&self) -> &'static str {
        "Export"
    }

    fn describe(&self, _: &LoadedScenario) -> String {
        format!("Export {}", self.file.display())
    }

    fn run(&self, sim: &mut Simulation, cx: &mut Context) -> Result<PhaseResult> {
        let path = if self.file.is_absolute() { self.file.clone() } else { cx.out_dir.join(self.file) };
        export_packing(&mut sim.world, &path)?;
        Ok(PhaseResult::Export { file: path.display().to_string() })
    }
}

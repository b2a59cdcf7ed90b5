//! Reading, parsing, scaling and validating a scenario file.

use std::path::{Path, PathBuf};

use super::*;

/// A loaded, validated scenario and the folder relative paths are resolved against.
#[derive(Clone, Debug)]
pub struct LoadedScenario {
    pub scenario: Scenario,
    pub path: PathBuf,
    pub base_dir: PathBuf,
}

impl LoadedScenario {
    /// Resolve a path given in the scenario.
    pub fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.base_dir.join(p)
        }
    }

    /// The scenario file's text, for positions in messages.
    fn text(&self) -> String {
        let t = std::fs::read_to_string(&self.path).unwrap_or_default();
        t.strip_prefix('\u{feff}').map(str::to_string).unwrap_or(t)
    }

    /// An error about `field` (a path such as `phases[0].Import.file`), placed at the field's
    /// line:column in the scenario file when it is written there.
    pub fn error_at(&self, field: &str, msg: impl std::fmt::Display) -> ScenarioError {
        let text = self.text();
        ScenarioError::at(ErrorKind::Invalid, &self.path.display().to_string(), &text, field, msg)
    }

    /// Put a run-time error into the scenario's context: `file[:line:column]: message`. A message
    /// that starts with a field path (`time_step.Fixed: ...`) gets the position of that field.
    pub fn annotate(&self, msg: &str) -> ScenarioError {
        let e = ScenarioError::new(ErrorKind::Run, self.path.display().to_string(), msg).with_field_from_message();
        match e.field.as_deref().and_then(|f| locate(&self.text(), f)) {
            Some(p) => e.with_position(p),
            None => ScenarioError::new(ErrorKind::Run, self.path.display().to_string(), msg),
        }
    }
}

/// Parse RON text; errors read `file:line:column: field.path: what is wrong; what is allowed`.
pub fn parse(text: &str, file: &str) -> Result<Scenario, ScenarioError> {
    ron::Options::default().from_str::<Scenario>(text).map_err(|e| describe_ron_error(text, file, &e))
}

/// Parse and validate scenario text (as `load` does, without the file): parse, apply
/// `length_scale` and `Thermal.temperature`, validate. `file` names the source in messages.
pub fn from_text(text: &str, file: &str) -> Result<Scenario, ScenarioError> {
    let mut scenario = parse(text, file)?;
    positive(scenario.length_scale, "length_scale")
        .map_err(|e| ScenarioError::at(ErrorKind::Invalid, file, text, &e.field, &e.msg))?;
    apply_length_scale(&mut scenario);
    check_counts(&scenario).map_err(|e| ScenarioError::at(ErrorKind::Invalid, file, text, &e.field, &e.msg))?;
    resolve_counts(&mut scenario);
    resolve_thermal_temperatures(&mut scenario);
    validate_fields(&scenario).map_err(|e| ScenarioError::at(ErrorKind::Invalid, file, text, &e.field, &e.msg))?;
    Ok(scenario)
}

/// Read, parse and validate a scenario file.
pub fn load(path: &Path) -> Result<LoadedScenario, ScenarioError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path)
        .map_err(|e| ScenarioError::new(ErrorKind::Read, &file, format!("cannot read the scenario file: {e}")))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        let valid = std::str::from_utf8(&e.as_bytes()[..e.utf8_error().valid_up_to()]).unwrap_or("");
        let p = Text::new(valid).end_pos();
        ScenarioError::new(
            ErrorKind::Read,
            &file,
            format!(
                "the file is not UTF-8 text (byte 0x{:02x} here); save it as UTF-8",
                e.as_bytes()[e.utf8_error().valid_up_to()]
            ),
        )
        .with_position(p)
    })?;
    // A byte-order mark (some Windows editors write one) is not part of the text.
    let text = match text.strip_prefix('\u{feff}') {
        Some(t) => t.to_string(),
        None => text,
    };
    let scenario = from_text(&text, &file)?;
    let base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    Ok(LoadedScenario { scenario, path: path.to_path_buf(), base_dir })
}

/// Scale every length by `length_scale` (then 1).
pub fn apply_length_scale(s: &mut Scenario) {
    let f = s.length_scale;
    if f == 1.0 {
        return;
    }
    s.length_scale = 1.0;
    for v in &mut s.domain.size {
        *v *= f;
    }
    s.neighbor.record_gap *= f;
    for p in &mut s.particles {
        if let Some(h) = &mut p.target_height {
            *h *= f;
        }
        match &mut p.shape {
            ShapeSpec::Sphere { radius } => *radius *= f,
            ShapeSpec::Ellipsoid { semi_axes } | ShapeSpec::Superellipsoid { semi_axes, .. } => {
                semi_axes.iter_mut().for_each(|v| *v *= f)
            }
            ShapeSpec::Spheroid { diameter, .. } => *diameter *= f,
        }
    }
    for ph in &mut s.phases {
        if let Phase::Pack { region: Some(r), .. } = ph {
            r.min.iter_mut().chain(r.max.iter_mut()).for_each(|v| *v *= f);
        }
    }
}

/// A set gives `count` or `target_height`, not both.
pub(super) fn check_counts(s: &Scenario) -> Checked {
    for (k, p) in s.particles.iter().enumerate() {
        if let Some(h) = p.target_height {
            check(
                p.count == 0,
                &format!("particles[{k}].target_height"),
                "give either `count` or `target_height`, not both",
            )?;
            positive(h, &format!("particles[{k}].target_height"))?;
        }
    }
    Ok(())
}

/// Sets given by `target_height` get their count (0.6 × box area × height / mean volume).
pub fn resolve_counts(s: &mut Scenario) {
    let area = s.domain.size[0] * s.domain.size[1];
    for p in &mut s.particles {
        if let Some(h) = p.target_height {
            if p.count == 0 && h.is_finite() && h > 0.0 {
                let v = p.shape.volume() * p.size.mean_volume_factor();
                p.count = (0.6 * area * h / v).round().max(1.0) as usize;
            }
        }
    }
}

/// `Thermal(temperature: Some(T))`: hot and cold centred on T.
pub fn resolve_thermal_temperatures(s: &mut Scenario) {
    for ph in &mut s.phases {
        if let Phase::Thermal { hot, cold, temperature: Some(t), .. } = ph {
            let d = *hot - *cold;
            *hot = *t + 0.5 * d;
            *cold = *t - 0.5 * d;
        }
    }
}

/// Check what a run needs from outside the scenario file, before anything runs: every `Import`
/// file can be opened.
pub fn preflight(ls: &LoadedScenario) -> Result<(), ScenarioError> {
    for (k, ph) in ls.scenario.phases.iter().enumerate() {
        if let Phase::Import { file, .. } = ph {
            let path = ls.resolve(file);
            let problem = match std::fs::metadata(&path) {
                Ok(m) if m.is_dir() => Some("it is a folder".to_string()),
                Ok(_) => std::fs::File::open(&path).err().map(|e| e.to_string()),
                Err(e) => Some(e.to_string()),
            };
            if let Some(p) = problem {
                let e = ls.error_at(
                    &format!("phases[{k}].Import.file"),
                    format_args!(
                        "cannot read the packing file {}: {p}{}",
                        path.display(),
                        if file.is_relative() {
                            "; a relative path is relative to the scenario file's folder"
                        } else {
                            ""
                        }
                    ),
                );
                return Err(ScenarioError { kind: ErrorKind::Read, ..e });
            }
        }
    }
    Ok(())
}

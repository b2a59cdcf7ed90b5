//! The one error type of scenario files: where (file, line:column, field path), what kind, what.

use super::locate::{locate, TextPos};

/// What kind of problem a scenario has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorKind {
    /// The file cannot be read (missing, a folder, not UTF-8 text), or a file it names cannot.
    Read,
    /// The text is not a scenario: RON syntax, an unknown field or variant, a value of the wrong type.
    Syntax,
    /// A value is outside its range, or inconsistent with another.
    Invalid,
    /// Found when the scenario is run or expanded (a phase that cannot run, a sweep case), placed
    /// in the scenario's file.
    Run,
}

/// A scenario error. Displayed as one paragraph, `file:line:column: field.path: what is wrong and
/// what is allowed`, the position or the path left out when unknown.
#[derive(Clone, Debug)]
pub struct ScenarioError {
    /// The scenario file as named to the program.
    pub file: String,
    /// Where in the file, when known.
    pub position: Option<TextPos>,
    /// The field path (`phases[0].Import.file`), when the error is about one field.
    pub field: Option<String>,
    pub kind: ErrorKind,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl ScenarioError {
    /// An error about the file as a whole.
    pub fn new(kind: ErrorKind, file: impl Into<String>, message: impl std::fmt::Display) -> Self {
        Self { file: file.into(), position: None, field: None, kind, message: message.to_string() }
    }

    /// An error about `field`, placed at the field (or its nearest enclosing field that is written)
    /// in `text`, the file's text.
    pub fn at(kind: ErrorKind, file: &str, text: &str, field: &str, message: impl std::fmt::Display) -> Self {
        Self {
            file: file.to_string(),
            position: locate(text, field),
            field: (!field.is_empty()).then(|| field.to_string()),
            kind,
            message: message.to_string(),
        }
    }

    /// The same error at `position`.
    pub fn with_position(mut self, position: TextPos) -> Self {
        self.position = Some(position);
        self
    }

    /// Split a message that starts with a field path (`time_step.Fixed: ...`) into the field and
    /// the rest.
    pub fn with_field_from_message(mut self) -> Self {
        if self.field.is_none() {
            if let Some((head, rest)) = self.message.split_once(": ") {
                if is_field_path(head) {
                    self.field = Some(head.to_string());
                    self.message = rest.to_string();
                }
            }
        }
        self
    }

    /// `field: message` (or the message alone): the error without its file and position.
    pub fn what(&self) -> String {
        match &self.field {
            Some(f) => format!("{f}: {}", self.message),
            None => self.message.clone(),
        }
    }
}

/// `phases[0].Import.file`, `heat.gas_gap.VoronoiCone`: letters, digits, `_`, `.`, `[`, `]`,
/// starting with a letter.
pub(super) fn is_field_path(s: &str) -> bool {
    !s.is_empty()
        && s.chars().all(|c| c.is_alphanumeric() || "_.[]".contains(c))
        && s.chars().next().is_some_and(|c| c.is_alphabetic())
}

impl std::fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(p) = self.position {
            write!(f, ":{}:{}", p.line, p.col)?;
        }
        write!(f, ": {}", self.what())
    }
}

impl std::error::Error for ScenarioError {}

//! Parameter sweeps (in progress).

use serde::{Deserialize, Serialize};

/// A sweep: the cartesian product of the values of each parameter.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    pub parameters: Vec<SweepParameter>,
}

/// One swept field: its path in the scenario (as written in the file) and the values (RON).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepParameter {
    pub path: String,
    pub values: Vec<Box<ron::value::RawValue>>,
}

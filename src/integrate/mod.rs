//! Integration backends. The model never learns which one runs it.

pub mod cpu;
pub mod step_size;
pub mod tableau;

use serde::{Deserialize, Serialize};

/// The step: given, or chosen by [`step_size::choose_step`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepSize {
    Auto,
    Fixed(f64),
}

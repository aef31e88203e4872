//! # sweep — parameter sweeps of an automatic-transmission driveline
//!
//! (crate documentation is completed as the pipeline stages land)
#![forbid(unsafe_code)]

pub mod pareto;
pub mod smooth;

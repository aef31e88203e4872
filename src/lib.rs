//! # sweep — parameter sweeps of an automatic-transmission driveline
//!
//! (crate documentation is completed as the pipeline stages land)
#![forbid(unsafe_code)]

pub mod bench;
pub mod error;
pub mod export;
pub mod grid;
pub mod integrate;
pub mod jig;
pub mod metrics;
pub mod model;
pub mod pareto;
pub mod real;
pub mod run;
pub mod scenario;
pub mod smooth;
pub mod trace;

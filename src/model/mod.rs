//! The driveline model (docs/model.md): readable parameters, components, the assembled plant and its
//! equilibrium.

pub mod chain;
pub mod clutch;
pub mod control;
pub mod converter;
pub mod damper;
pub mod engine;
pub mod equilibrium;
pub mod fuel_map;
pub mod params;
pub mod periodic_start;
pub mod plant;
pub mod solve;
pub mod spec;

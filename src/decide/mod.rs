//! The decision stage: a complete results folder → Pareto fronts per window, the slip look-up
//! table with its QP smoothing, and the table closed in the controller (docs/model.md §6).
//!
//! * [`pareto`]: exact non-dominated sorting, hypervolume and the table rules, on points.
//! * [`smooth`]: the QP that smooths a slip column under bounds, rate limits and NVH bounds.
//! * [`window`]: the table's rows ([`window::WindowRow`]), shared by the two below.
//! * [`table`]: `sweep table` — reads the folder through [`crate::results`], computes the
//!   fronts and the table, writes its files.
//! * [`closed_loop`]: re-simulates the table and runs it in the controller on the ramp.
//!
//! The imports go one way: `table` → `closed_loop` → `window` → `smooth`, `pareto`.

pub mod closed_loop;
pub mod closed_loop_tip_in;
pub mod pareto;
pub mod smooth;
pub mod table;
pub mod window;

//! # sweep — parameter sweeps of an automatic-transmission driveline
//!
//! The problem: for a car driveline with a lock-up torque converter (docs/model.md §1), find per
//! engine-speed window the slip setpoint `s_k` that trades the fuel index
//! `F = ∫T_eo ω_p dt / ∫T_ss ω_d dt` against the NVH index `N = rms(α_d − ᾱ_d)/rms(α_p − ᾱ_p)`
//! (docs/model.md §5), by simulating every candidate rather than searching with a genetic algorithm.
//!
//! The pipeline, one stage per module, each borrowing the previous stage's type:
//!
//! 1. **Grid** ([`grid`]): a TOML file → [`grid::SweepPlan`], the validated Cartesian product of
//!    parameter overrides addressed by dotted paths into [`model::params::DrivelineParams`].
//! 2. **Prepare** ([`scenario`]): each parameter set + scenario (`steady`, `ramp`) →
//!    [`scenario::Instance`]: the compiled SI plant ([`model::plant::Plant`]), its equilibrium
//!    start state ([`model::equilibrium`]) and the measurement schedule.
//! 3. **Integrate** ([`integrate`]): classic RK4 with a fixed step for a whole batch, mode switches
//!    (clutch stick/slip, stator lock/free) at step boundaries, on the f64 CPU reference
//!    ([`integrate::cpu`]) or the f32 WGSL device path ([`integrate::gpu`]); the step is given or
//!    chosen from the linearised spectral radius and an accuracy rule ([`integrate::step_size`]).
//! 4. **Measure** ([`metrics`]): integrands at every RK4 stage, summed per crank revolution and per
//!    window with compensated sums → [`metrics::InstanceResult`] (a status and per-window
//!    [`metrics::WindowMetrics`]). No trajectory is stored, except by [`tools::trace`].
//! 5. **Run** ([`run`]): batches, a durable journal, resume and shards → a results folder
//!    (`manifest.json`, `metrics.csv`, `summary.md`) written and read through the typed results
//!    contract ([`results`]; docs/results.md).
//! 6. **Decide** ([`decide`]: [`decide::pareto`], [`decide::smooth`]): exact Pareto fronts per
//!    window, table rules, and a clarabel QP that smooths the slip table under bounds, rate limits
//!    and the NVH bound; [`decide::table`] reads them off a results folder.
//! 7. **Close the loop** ([`decide::closed_loop`]): the table re-simulated at its smoothed slips, and put
//!    into the controller (`controller.table_*`) on the ramp, against locked and constant slip.
//! 8. **Show** ([`plot`]): heatmaps, Pareto fronts, isolation curves, the slip table and traces
//!    as PNG/SVG (plotters, bundled font), into the results folder's `plots/`.
//!
//! As a library call ([`batch`]): instances from base parameters and per-row overrides, one batch,
//! one metrics row each, without a results folder (the Python package is built on it).
//!
//! Beside the pipeline ([`tools`]): the converter alone is exercised by [`tools::jig`] (thesis 3.1)
//! and [`model::converter::characteristic`]; [`tools::bench`] times the backends on the same
//! instances and [`tools::flops`] counts the operations of the cost model.
//!
//! Every parameter is declared once, with unit, default, bound and meaning
//! ([`model::spec`], [`model::params`]); `sweep params` lists them. The host/device contract is
//! generated from Rust ([`integrate::gpu`]); § numbers in comments refer to docs/model.md.
#![forbid(unsafe_code)]

pub mod batch;
pub mod decide;
pub mod error;
pub mod grid;
pub mod integrate;
pub mod metrics;
pub mod metrics_fuel;
pub mod metrics_tip_in;
pub mod model;
pub mod orders;
pub mod plot;
pub mod real;
pub mod results;
pub mod run;
pub mod scenario;
pub mod search;
pub mod tools;
pub mod units;

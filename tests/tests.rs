//! Integration tests, built as one binary (`autotests = false`).
//! Run with `cargo test --release` (the physics cases integrate ~10⁵ RK4 steps each).

mod batch_size;
mod campbell;
mod cases;
mod cli;
mod cli_conventions;
mod control_2d;
mod converter_fit;
mod converter_model;
mod declarations;
mod design;
mod end_to_end;
mod folder_integrity;
mod fuel;
mod full_load;
mod gpu_vs_cpu;
mod hostile_values;
mod inputs;
mod integrity;
mod orders;
mod periodic_start;
mod physics;
mod plot;
mod probes;
mod results;
mod search;
mod shader_profile;
mod slurm;
mod table;
mod tip_in;
mod work_counts;

//! Shared set-up of the criterion benches: the CI-sized quick mode (`SWEEP_BENCH_QUICK=1`), the
//! criterion configuration, the default-model instances and the Mesa environment for the GPU.
#![allow(dead_code)] // each bench target uses part of this module

use std::time::Duration;

use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion, SamplingMode};
use sweep::model::params::DrivelineParams;
use sweep::scenario::{Instance, Scenario, SteadySettings};

/// RK4 step used by every bench, s (the issue's `steady` workload).
pub const DT: f64 = 1e-4;

/// `SWEEP_BENCH_QUICK=1` (or any value but `0` and empty): the CI-sized variant with small sizes,
/// 10 samples, 0.5 s warm-up and 1 s measurement per bench.
pub fn quick() -> bool {
    std::env::var("SWEEP_BENCH_QUICK").is_ok_and(|v| !v.is_empty() && v != "0")
}

/// `full` in the normal mode, `small` in quick mode.
pub fn size<T>(full: T, small: T) -> T {
    if quick() {
        small
    } else {
        full
    }
}

/// The criterion configuration of every bench target: no plots (the `plotters` and
/// `html_reports` features are off), and the short settings in quick mode. Command-line
/// options (`--sample-size`, `--measurement-time`, ...) still apply on top of this.
pub fn criterion() -> Criterion {
    let c = Criterion::default().without_plots();
    if quick() {
        c.sample_size(10)
            .warm_up_time(Duration::from_millis(500))
            .measurement_time(Duration::from_secs(1))
            .nresamples(10_000)
    } else {
        c
    }
}

/// Settings for a group whose iterations take 0.1 s or more: 10 samples of one-or-few iterations
/// each (flat sampling), `measure` seconds of measurement (1 s in quick mode).
pub fn long_group(g: &mut BenchmarkGroup<'_, WallTime>, measure_s: u64) {
    g.sample_size(10).sampling_mode(SamplingMode::Flat);
    if quick() {
        g.warm_up_time(Duration::from_millis(500))
            .measurement_time(Duration::from_secs(1));
    } else {
        g.warm_up_time(Duration::from_secs(3))
            .measurement_time(Duration::from_secs(measure_s));
    }
}

/// The default driveline (`DrivelineParams::default()`) with slip setpoint `slip_rpm`, prepared for
/// the `steady` scenario: its plant and steady equilibrium state. 20 rpm gives a slipping clutch,
/// 0 a locked one.
pub fn default_instance(slip_rpm: f64) -> Instance {
    let mut p = DrivelineParams::default();
    p.controller.slip_rpm = slip_rpm;
    Instance::prepare(&p, &Scenario::Steady(SteadySettings::default()))
        .expect("the default model has a steady equilibrium")
}

/// The two operating cases of the per-instance benches, labelled by the clutch mode the
/// equilibrium actually starts in.
pub fn cases() -> Vec<(String, Instance)> {
    [20.0, 0.0]
        .into_iter()
        .map(|slip| {
            let inst = default_instance(slip);
            let mode = if inst.modes0.stick {
                "locked"
            } else {
                "slipping"
            };
            (format!("slip{slip}rpm-{mode}"), inst)
        })
        .collect()
}

/// Mesa's software drivers (lavapipe) complain on stderr unless `XDG_RUNTIME_DIR` names a private
/// (0700) directory: make one if the variable is unset, as the `sweep` binary does.
pub fn mesa_runtime_dir() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_some() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("sweep-bench-xdg-{}", std::process::id()));
    if std::fs::create_dir_all(&dir).is_ok() {
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
        }
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
    }
}

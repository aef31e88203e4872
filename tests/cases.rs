//! Reference cases: parameters and the scenario that go with a known answer.

use sweep::integrate::cpu;
use sweep::metrics::{InstanceResult, WindowMetrics};
use sweep::model::params::DrivelineParams;
use sweep::scenario::{Instance, RampSettings, Scenario, SteadySettings};

/// The thesis chapter-6 operating point: 1250 rpm, 150 N m mean torque, 5th gear.
pub fn steady_1250(slip_rpm: f64) -> DrivelineParams {
    let mut p = DrivelineParams::default();
    p.controller.slip_rpm = slip_rpm;
    p
}

pub fn run_steady(p: &DrivelineParams, dt: f64) -> InstanceResult {
    let inst = Instance::prepare(p, &Scenario::Steady(SteadySettings::default())).expect("equilibrium");
    cpu::run_instance::<f64>(&inst, dt, |_| {})
}

pub fn steady_window(p: &DrivelineParams, dt: f64) -> WindowMetrics {
    let r = run_steady(p, dt);
    assert_eq!(r.status.label(), "completed", "{:?}", r.status);
    r.windows[0].clone().expect("the window was filled")
}

/// The thesis ramp: flat road, 900 → 1600 rpm in 14 s, 10 rpm windows.
pub fn ramp(slip_rpm: f64) -> (Vec<[f64; 2]>, InstanceResult) {
    let mut p = DrivelineParams::default();
    p.controller.slip_rpm = slip_rpm;
    p.operating.load = sweep::model::params::LoadSpec::Grade;
    p.operating.grade_sin = 0.0;
    let settings = RampSettings::default();
    let inst = Instance::prepare(&p, &Scenario::Ramp(settings.clone())).expect("equilibrium at 900 rpm");
    (settings.windows_rpm(), cpu::run_instance::<f64>(&inst, 1e-4, |_| {}))
}

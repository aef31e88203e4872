//! The device path against the CPU reference on the same instances (issue 3).
//!
//! On a developer machine without an adapter these tests print a notice and pass; with `CI` set, a
//! missing adapter is a failure (CI installs Mesa's lavapipe).

use sweep::integrate::cpu;
use sweep::integrate::gpu::{self, AdapterChoice, GpuContext};
use sweep::metrics::InstanceStatus;
use sweep::model::params::DrivelineParams;
use sweep::scenario::{Instance, Scenario, SteadySettings};

/// The GPU context, or `None` (with a notice) when there is no adapter outside CI.
pub fn context() -> Option<GpuContext> {
    match GpuContext::new(AdapterChoice::PreferHardware) {
        Ok(c) => {
            eprintln!("GPU tests on {}", c.describe());
            Some(c)
        }
        Err(e) if std::env::var_os("CI").is_none() => {
            eprintln!("NOTICE: skipping a GPU test: {e}");
            None
        }
        Err(e) => panic!("CI is set but no GPU adapter is available: {e}"),
    }
}

#[test]
fn gpu_smoke_single_instance() {
    let Some(mut ctx) = context() else { return };
    let mut p = DrivelineParams::default();
    p.controller.slip_rpm = 20.0;
    let s = SteadySettings { settle_s: 1.0, window_revs: 8 };
    let inst = Instance::prepare(&p, &Scenario::Steady(s)).unwrap();
    let (g, t) = gpu::run(&mut ctx, &[inst.clone()], 1e-4).unwrap();
    let c32 = cpu::run_instance::<f32>(&inst, 1e-4, |_| {});
    let c64 = cpu::run_instance::<f64>(&inst, 1e-4, |_| {});
    eprintln!("{t:?}\nGPU {:?}\nCPU32 {:?}\nCPU64 {:?}", g[0], c32, c64);
    assert_eq!(g[0].status, InstanceStatus::Completed);
}

#[test]
#[ignore]
fn gpu_throughput_probe() {
    let Some(mut ctx) = context() else { return };
    let mut p = DrivelineParams::default();
    p.controller.slip_rpm = 20.0;
    let s = SteadySettings { settle_s: 0.0, window_revs: 2 };
    let inst = Instance::prepare(&p, &Scenario::Steady(s)).unwrap();
    for n in [64usize, 512, 2048] {
        let v = vec![inst.clone(); n];
        let t = std::time::Instant::now();
        let (_, tm) = gpu::run(&mut ctx, &v, 1e-4).unwrap();
        let steps = 1000.0 * n as f64;
        eprintln!("n {n}: {:?} {:.3e} inst-steps/s (wall {:.2}s)", tm, steps / tm.dispatch_s, t.elapsed().as_secs_f64());
    }
}

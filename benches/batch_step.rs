//! RK4 steps over a batch of instances, per backend: the CPU reference in f64 and in f32
//! (`sweep::integrate::cpu::run_all`, rayon over instances) and the device path
//! (`sweep::integrate::gpu::run`, f32 WGSL, `AdapterChoice::PreferHardware`).
//!
//! The workload is `sweep::tools::bench::workload(n, steps, 1e-4)`: the default driveline in the
//! `steady` scenario with accumulators on, slips 0–60 rpm so that locked and slipping instances
//! mix, settling for `steps` steps and then measuring one crank revolution. Every iteration runs
//! the whole batch to completion from the equilibrium start.
//!
//! Throughput is in instance-steps (criterion's `elem/s`): the RK4 steps the instances actually
//! take (`InstanceResult::steps`, counted once before measuring; `steps` of settling plus the
//! revolution measured, about 500–1000 more at 1e-4 s), so `time / elements` is the cost of one
//! instance-step.

mod common;

use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use sweep::integrate::cpu;
use sweep::integrate::gpu::{self, AdapterChoice, GpuContext};
use sweep::metrics::InstanceResult;
use sweep::real::Real;
use sweep::tools::bench::workload;

use common::DT;

/// Settling steps per instance: 1000 (100 in quick mode).
fn steps() -> u64 {
    common::size(1000, 100)
}

/// Instance-steps of `workload(n, ..)`, from the per-instance step counts of its 16 distinct
/// instances (`workload` repeats them cyclically).
fn total_steps(per_base: &[InstanceResult], n: usize) -> u64 {
    (0..n).map(|k| per_base[k % per_base.len()].steps).sum()
}

/// The batch sizes, CPU and GPU: every size runs about 1800 steps per instance (about 950 in
/// quick mode), so that one iteration stays under ~10 s on a 2-core machine (a software adapter
/// runs the device path at the CPU's speed).
fn sizes() -> (Vec<usize>, Vec<usize>) {
    common::size((vec![256, 1024], vec![1024, 4096]), (vec![256], vec![512]))
}

/// `batch_step/cpu-{f64,f32}/N`: `cpu::run_all::<T>` over N instances on the rayon pool.
/// Unit: time per batch; throughput in instance-steps/s.
fn cpu_backend<T: Real>(c: &mut Criterion, name: &str) {
    let steps = steps();
    let base = cpu::run_all::<T>(&workload(16, steps, DT), DT);
    let mut g = c.benchmark_group("batch_step");
    common::long_group(&mut g, 30);
    for n in sizes().0 {
        g.throughput(Throughput::Elements(total_steps(&base, n)));
        // Built on first use, so that a filter that skips this bench skips the set-up too.
        let mut insts = None;
        g.bench_function(BenchmarkId::new(name, n), |b| {
            let insts = insts.get_or_insert_with(|| workload(n, steps, DT));
            b.iter(|| cpu::run_all::<T>(insts, DT))
        });
    }
    g.finish();
}

/// `batch_step/gpu-f32/N`: `gpu::run` over N instances, wall time of the whole call (upload,
/// dispatch loop, readback), after one warm-up run that compiles the pipeline (seconds on a
/// software adapter). The mean split per stage is printed after each size. Unit: time per batch;
/// throughput in instance-steps/s, counted by the CPU f32 reference on the same instances (the
/// warm-up checks that the device takes the same steps and says so if not). Skipped, with a
/// notice, when no adapter opens.
fn gpu_backend(c: &mut Criterion) {
    common::mesa_runtime_dir();
    let mut ctx = match GpuContext::new(AdapterChoice::PreferHardware) {
        Ok(ctx) => ctx,
        Err(e) => {
            eprintln!("batch_step/gpu-f32: SKIPPED, no GPU adapter: {e}");
            return;
        }
    };
    let steps = steps();
    let base_insts = workload(16, steps, DT);
    let base = cpu::run_all::<f32>(&base_insts, DT);
    let mut warm = false;
    let mut g = c.benchmark_group("batch_step");
    common::long_group(&mut g, 60);
    for n in sizes().1 {
        g.throughput(Throughput::Elements(total_steps(&base, n)));
        let mut insts = None;
        let mut split = gpu::GpuTimings::default();
        let mut runs = 0u32;
        g.bench_function(BenchmarkId::new("gpu-f32", n), |b| {
            if !warm {
                eprintln!("batch_step/gpu-f32: adapter {}", ctx.describe());
                let (r, _) = gpu::run(&mut ctx, &base_insts, DT).expect("GPU warm-up run");
                let (dev, host) = (total_steps(&r, 16), total_steps(&base, 16));
                if dev != host {
                    eprintln!(
                        "batch_step/gpu-f32: the device took {dev} steps on the 16 base \
                         instances, the CPU f32 reference {host}: throughput is off by {:+.2e}",
                        dev as f64 / host as f64 - 1.0
                    );
                }
                warm = true;
            }
            let insts = insts.get_or_insert_with(|| workload(n, steps, DT));
            b.iter(|| {
                let (r, t) = gpu::run(&mut ctx, insts, DT).expect("GPU run");
                split.upload_s += t.upload_s;
                split.dispatch_s += t.dispatch_s;
                split.readback_s += t.readback_s;
                split.dispatches += t.dispatches;
                runs += 1;
                r
            })
        });
        if runs > 0 {
            let m = |s: f64| Duration::from_secs_f64(s / runs as f64);
            eprintln!(
                "batch_step/gpu-f32/{n}: mean of {runs} runs: upload {:?}, dispatch {:?} \
                 ({} dispatches), readback {:?}",
                m(split.upload_s),
                m(split.dispatch_s),
                split.dispatches / runs as u64,
                m(split.readback_s)
            );
        }
    }
    g.finish();
}

fn benches(c: &mut Criterion) {
    eprintln!(
        "batch_step: rayon pool of {} threads",
        rayon::current_num_threads()
    );
    cpu_backend::<f64>(c, "cpu-f64");
    cpu_backend::<f32>(c, "cpu-f32");
    gpu_backend(c);
}

criterion_group! {
    name = group;
    config = common::criterion();
    targets = benches
}
criterion_main!(group);

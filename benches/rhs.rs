//! Per-instance costs of the default model at its steady equilibrium: one right-hand-side
//! evaluation and one RK4 step, on the CPU in f64 (the reference) and f32 (the device's precision).
//!
//! Cases: `slip20rpm-slipping` (slip setpoint 20 rpm, the clutch slips) and `slip0rpm-locked`
//! (setpoint 0, the clutch is stuck); the label names the mode the equilibrium starts in.

mod common;

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use sweep::integrate::cpu::Integration;
use sweep::metrics::ig;
use sweep::real::Real;
use sweep::scenario::Instance;

use common::DT;

/// `rhs/{f64,f32}/CASE`: one evaluation of `Plant::rhs` (`ẏ = f(t, y)` for fixed modes, with its
/// algebraic quantities) at the equilibrium state, t = 0. Unit: time per evaluation (ns).
fn rhs_eval<T: Real>(c: &mut Criterion, precision: &str, cases: &[(String, Instance)]) {
    let mut g = c.benchmark_group(format!("rhs/{precision}"));
    for (label, inst) in cases {
        let it = Integration::<T>::new(inst, DT);
        let mut dy = vec![T::c(0.0); it.y.len()];
        let t = it.time();
        g.bench_function(BenchmarkId::from_parameter(label), |b| {
            b.iter(|| {
                let aux = it.plant.rhs(
                    black_box(t),
                    black_box(&it.y),
                    black_box(&it.modes),
                    black_box(&mut dy),
                );
                black_box(&dy);
                aux
            })
        });
        assert!(
            dy.iter().all(|v| v.is_finite()),
            "rhs/{precision}/{label}: non-finite ẏ"
        );
    }
    g.finish();
}

/// `rk4_step/{f64,f32}/CASE`: one classic RK4 step of one instance, `Integration::step` (mode
/// switches at the step start, four RHS evaluations, the metric integrands at every stage and
/// their RK4-weighted sum). The instance keeps stepping from its equilibrium across iterations,
/// i.e. along its steady limit cycle, as in a run. Unit: time per step (ns).
fn rk4_step<T: Real>(c: &mut Criterion, precision: &str, cases: &[(String, Instance)]) {
    let mut g = c.benchmark_group(format!("rk4_step/{precision}"));
    for (label, inst) in cases {
        let mut it = Integration::<T>::new(inst, DT);
        let mut weighted = [T::c(0.0); ig::COUNT];
        g.bench_function(BenchmarkId::from_parameter(label), |b| {
            b.iter(|| it.step(black_box(&mut weighted)))
        });
        assert!(
            it.is_finite(),
            "rk4_step/{precision}/{label}: state non-finite after {} steps",
            it.step
        );
    }
    g.finish();
}

fn benches(c: &mut Criterion) {
    let cases = common::cases();
    rhs_eval::<f64>(c, "f64", &cases);
    rhs_eval::<f32>(c, "f32", &cases);
    rk4_step::<f64>(c, "f64", &cases);
    rk4_step::<f32>(c, "f32", &cases);
}

criterion_group! {
    name = group;
    config = common::criterion();
    targets = benches
}
criterion_main!(group);

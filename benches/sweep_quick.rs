//! `grids/quick.toml` end to end through the library, on the CPU reference: plan, step, prepare
//! (equilibria), integrate, journal, and the results folder (`manifest.json`, `metrics.csv`,
//! `summary.md`), i.e. what `sweep run grids/quick.toml --backend cpu` does minus the CLI.
//!
//! Quick mode runs the same 48-instance grid with a shorter steady scenario (`[sweep.steady]
//! settle_s = 0.5, window_revs = 4` appended to the grid text, about 1/7 of the simulated time),
//! under the id `sweep_quick/quick.toml-short`.

mod common;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use sweep::grid::SweepPlan;
use sweep::integrate::Backend;
use sweep::run::{RunOptions, RunState};

/// The plan: `grids/quick.toml` as is, or shortened in quick mode.
fn plan() -> (SweepPlan, &'static str) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("grids/quick.toml");
    if common::quick() {
        let text = std::fs::read_to_string(&path).expect("grids/quick.toml");
        let text = format!("{text}\n[sweep.steady]\nsettle_s = 0.5\nwindow_revs = 4\n");
        let plan = SweepPlan::parse(&text, "grids/quick.toml (shortened by the quick bench)")
            .expect("the shortened quick.toml parses");
        (plan, "quick.toml-short")
    } else {
        (
            SweepPlan::load(&path).expect("grids/quick.toml loads"),
            "quick.toml",
        )
    }
}

/// `sweep_quick/quick.toml`: one `sweep::run::run` of the whole plan into a fresh, empty output
/// folder per iteration (created before and removed after the timed call, both untimed).
/// Unit: seconds per sweep.
fn sweep_quick(c: &mut Criterion) {
    let (plan, id) = plan();
    let root = std::env::temp_dir().join(format!("sweep-bench-quick-{}", std::process::id()));
    let mut g = c.benchmark_group("sweep_quick");
    common::long_group(&mut g, 60);
    let mut k = 0u64;
    g.bench_function(id, |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                k += 1;
                let out: PathBuf = root.join(format!("run-{k}"));
                let _ = std::fs::remove_dir_all(&out);
                let opts = RunOptions {
                    out: out.clone(),
                    backend: Backend::Cpu,
                    resume: false,
                    shard: None,
                    batch: None,
                    format: Default::default(),
                    backend_explicit: true,
                    force: false,
                    stop: None,
                };
                let t0 = Instant::now();
                let report = sweep::run::run(&plan, &opts, &mut |_| {}).expect("sweep run");
                total += t0.elapsed();
                assert_eq!(report.state, RunState::Complete, "the sweep completed");
                let _ = std::fs::remove_dir_all(&out);
            }
            total
        })
    });
    g.finish();
    let _ = std::fs::remove_dir_all(&root);
}

criterion_group! {
    name = group;
    config = common::criterion();
    targets = sweep_quick
}
criterion_main!(group);

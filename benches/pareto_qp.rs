//! The decision stage on synthetic metric rows: Pareto fronts per window, the table rule and the
//! QP smoothing of the slip column, as `sweep table` does it after a sweep (src/decide/table/).
//!
//! Rows: 10^6 random `(F, N)` points (10^5 in quick mode) split into windows, each point a
//! candidate with a slip on the grid 0, 1, …, 50 rpm and other decision axes drawn at random:
//! `F` rises and `N` falls with slip, times log-normal noise, so that every window has a
//! genuine trade-off front. The points are generated once, outside the timing.
//!
//! One iteration, per window: `non_dominated_sort(points, 2)` (ranks 1 and 2), the rule
//! `min_f_subject_to_n(front1, N_max)` for the raw slip, the slip line (least N per slip) and
//! `interpolate_lower_bound` for the NVH bound `s^N`; then one `smooth_table` QP over all
//! windows (weights 1, λ = 1, slips in [0, 50] rpm). Unit: time per whole stage (ms); throughput
//! in metric rows.

mod common;

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use sweep::decide::pareto::{min_f_subject_to_n, non_dominated_sort, Point};
use sweep::decide::smooth::{interpolate_lower_bound, smooth_table, SmoothReport, SmoothSettings};

/// Slip grid of the synthetic rows, rpm: 0, 1, …, 50.
const SLIPS: usize = 51;
/// NVH limit of the table rule.
const N_MAX: f64 = 0.3;

/// SplitMix64, for reproducible rows without a dev-dependency.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// One window's rows: `rows` points, id `i` at slip `i mod 51` rpm. The window index shifts the
/// trade-off so that the raw slips differ between windows.
fn window_rows(rng: &mut Rng, window: usize, rows: usize) -> Vec<Point> {
    let shift = 1.0 + 0.5 * (window as f64 * 0.7).sin();
    (0..rows)
        .map(|i| {
            let s = (i % SLIPS) as f64;
            let noise = |rng: &mut Rng| (0.05 * (rng.unit() - 0.5)).exp();
            Point {
                id: i as u64,
                f: (1.0 + 0.004 * s) * noise(rng),
                n: shift * 0.6 / (1.0 + s / 8.0) * noise(rng),
            }
        })
        .collect()
}

/// The stage on `windows`: fronts, rule and NVH bound per window, then the QP. Returns the QP
/// report (the smoothed column).
fn stage(windows: &[Vec<Point>]) -> SmoothReport {
    let mut targets = Vec::with_capacity(windows.len());
    let mut lower = Vec::with_capacity(windows.len());
    for points in windows {
        let fronts = non_dominated_sort(points, 2);
        let front1 = fronts.fronts.first().map_or(&[][..], |f| f.as_slice());
        let raw_slip = match min_f_subject_to_n(front1, N_MAX) {
            Ok(e) => (e.ids[0] as usize % SLIPS) as f64,
            Err(_) => (SLIPS - 1) as f64,
        };
        // The slip line: least N per slip.
        let mut line = vec![f64::INFINITY; SLIPS];
        for p in points {
            let k = p.id as usize % SLIPS;
            line[k] = line[k].min(p.n);
        }
        let xs: Vec<f64> = (0..SLIPS).map(|k| k as f64).collect();
        targets.push(raw_slip);
        lower.push(interpolate_lower_bound(&xs, &line, N_MAX).expect("valid slip line"));
        black_box(&fronts);
    }
    let weights = vec![1.0; targets.len()];
    let settings = SmoothSettings::new(0.0, (SLIPS - 1) as f64).with_lambda(1.0);
    smooth_table(&targets, &weights, &lower, &settings).expect("valid table")
}

/// `pareto_qp/W x R`: the stage on W windows of R rows (W·R = 10^6, or 10^5 in quick mode).
fn pareto_qp(c: &mut Criterion) {
    let total = common::size(1_000_000, 100_000);
    let mut g = c.benchmark_group("pareto_qp");
    common::long_group(&mut g, 10);
    g.throughput(Throughput::Elements(total as u64));
    for n_windows in [5, 100] {
        let rows = total / n_windows;
        let mut data = None;
        g.bench_function(
            BenchmarkId::from_parameter(format!("{n_windows}x{rows}")),
            |b| {
                let windows = data.get_or_insert_with(|| {
                    let mut rng = Rng(0x5EED_0000 + n_windows as u64);
                    (0..n_windows)
                        .map(|w| window_rows(&mut rng, w, rows))
                        .collect::<Vec<_>>()
                });
                b.iter(|| stage(windows))
            },
        );
        if let Some(windows) = &data {
            let rep = stage(windows);
            let front_sizes: Vec<usize> = windows
                .iter()
                .take(3)
                .map(|p| non_dominated_sort(p, 1).fronts[0].len())
                .collect();
            eprintln!(
                "pareto_qp/{n_windows}x{rows}: QP {:?} in {} iterations; first fronts of sizes {:?}",
                rep.status, rep.iterations, front_sizes
            );
        }
    }
    g.finish();
}

criterion_group! {
    name = group;
    config = common::criterion();
    targets = pareto_qp
}
criterion_main!(group);

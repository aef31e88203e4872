//! The device path against the CPU reference on the same instances (issue 3).
//!
//! On a developer machine without an adapter these tests print a notice and pass; with `CI` set, a
//! missing adapter is a failure (CI installs Mesa's lavapipe).

use sweep::integrate::cpu;
use sweep::integrate::gpu::{self, AdapterChoice, GpuContext};
use sweep::metrics::{InstanceResult, InstanceStatus, WindowMetrics};
use sweep::model::params::DrivelineParams;
use sweep::model::periodic_start::Start;
use sweep::scenario::{Instance, Scenario, SteadySettings};

use crate::cases::random_instances;

/// The GPU context, or `None` (with a notice) when there is no adapter outside CI.
pub fn context() -> Option<GpuContext> {
    match GpuContext::new(AdapterChoice::PreferHardware) {
        Ok(c) => {
            eprintln!("GPU tests on {}", c.describe());
            Some(c)
        }
        Err(e) if std::env::var_os("CI").is_none() => {
            eprintln!("NOTICE: skipping a GPU test (no adapter, CI not set): {e}");
            None
        }
        Err(e) => panic!("CI is set but no GPU adapter is available: {e}"),
    }
}

/// An order-2 level (dB re 1 deg/s) with a resolution floor of 1e-2 deg/s (−40 dB) added to the
/// amplitude. f32 resolves the rim speed (~2700 deg/s) to ~1.6e-4 deg/s per sample; a converter
/// slipping near stall puts the rim's order 2 near −48 dB, where that resolution is worth 0.2 dB
/// (measured; CPU f32 shows the same, so it is precision, not translation). Typical rim levels are
/// −10…+10 dB, where the floor changes nothing that matters at 0.1 dB.
fn floored(level_db: f64) -> f64 {
    20.0 * (10f64.powf(level_db / 20.0) + 1e-2).log10()
}

fn window(r: &InstanceResult) -> &WindowMetrics {
    r.windows[0].as_ref().expect("window filled")
}

/// Differences of one metric between two backends over all instances: (max, rms).
struct Diff {
    max: f64,
    rms: f64,
}

fn diff(a: &[InstanceResult], b: &[InstanceResult], f: impl Fn(&WindowMetrics) -> f64) -> Diff {
    let d: Vec<f64> = a
        .iter()
        .zip(b)
        .map(|(x, y)| (f(window(x)) - f(window(y))).abs())
        .collect();
    Diff {
        max: d.iter().copied().fold(0.0, f64::max),
        rms: (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt(),
    }
}

/// `n` random instances (`cases::random_instances`) measured over 2 revolutions after `settle_s`:
/// short runs for the tests that compare the device with itself.
fn short_instances(n: usize, seed: u64, settle_s: f64) -> Vec<Instance> {
    random_instances(
        n,
        seed,
        SteadySettings {
            settle_s,
            window_revs: 2,
            // The start these tests were written for (the default until 2026-12-24).
            start: Start::Equilibrium,
            ..Default::default()
        },
    )
}

#[test]
fn gpu_matches_the_cpu_reference_on_random_instances() {
    let Some(mut ctx) = context() else { return };
    // Short windows keep CI fast; the backends see identical instances, so transients do not matter.
    let insts = random_instances(
        1000,
        2011,
        SteadySettings {
            settle_s: 0.5,
            window_revs: 4,
            // The start these tests were written for (the default until 2026-12-24).
            start: Start::Equilibrium,
            ..Default::default()
        },
    );
    let dt = 1e-4;
    let (g, timings) = gpu::run(&mut ctx, &insts, dt).expect("GPU run");
    eprintln!("GPU: {timings:?}");
    let c64 = cpu::run_all::<f64>(&insts, dt);
    let c32 = cpu::run_all::<f32>(&insts, dt);
    for (k, ((a, b), c)) in g.iter().zip(&c64).zip(&c32).enumerate() {
        assert_eq!(
            a.status,
            InstanceStatus::Completed,
            "instance {k} on the GPU"
        );
        assert_eq!(
            b.status,
            InstanceStatus::Completed,
            "instance {k} on the CPU"
        );
        assert_eq!(
            c.status,
            InstanceStatus::Completed,
            "instance {k} on the CPU in f32"
        );
    }
    // Mode coverage of the sample (counted on the CPU reference).
    let frac = |f: fn(&WindowMetrics) -> f64, pred: fn(f64) -> bool| {
        c64.iter().filter(|r| pred(f(window(r)))).count()
    };
    let stick_slip = frac(|w| w.stick_fraction, |x| x > 0.0 && x < 1.0);
    let locked = frac(|w| w.stick_fraction, |x| x == 1.0);
    let stator_locked = frac(|w| w.stator_free_fraction, |x| x < 1.0);
    let stator_free = frac(|w| w.stator_free_fraction, |x| x > 0.0);
    let end_stop = frac(|w| w.end_stop_fraction, |x| x > 0.0);
    let stage2 = frac(|w| w.stage2_fraction, |x| x > 0.0);
    eprintln!("coverage: stick-slip {stick_slip}, locked {locked}, stator locked {stator_locked}, free {stator_free}, stage 2 {stage2}, end stop {end_stop}");
    assert!(
        stick_slip > 100
            && locked > 20
            && stator_locked > 10
            && stator_free > 100
            && end_stop > 5
            && stage2 > 10
    );

    // Tolerances GPU (f32) vs CPU (f64). f32 carries 24 bits (6e-8 relative); with Kahan-summed
    // accumulators the energies behind F are good to ~1e-6 relative, so 1e-4 leaves room for the
    // different rounding of sin/tanh on the device; the rms-based N and the order-2 levels accumulate
    // squares and products over ~10⁴ steps, and stick–slip instants may shift by a step, hence 1 % and
    // 0.1 dB; the per-revolution slip error compares means of ~500 f32 samples: 0.05 rpm.
    let checks: [(&str, fn(&WindowMetrics) -> f64, f64, bool); 7] = [
        ("fuel index", |w| w.fuel_index, 1e-4, false),
        ("nvh index (relative)", |w| w.nvh_index.ln(), 0.01, false),
        (
            "level engine dB",
            |w| floored(w.level_engine_db),
            0.1,
            false,
        ),
        (
            "level differential dB",
            |w| floored(w.level_diff_db),
            0.1,
            false,
        ),
        ("level rim dB", |w| floored(w.level_rim_db), 0.1, false),
        ("slip error max rpm", |w| w.slip_err_max_rpm, 0.05, false),
        ("mean slip rpm", |w| w.slip_mean_rpm, 0.05, false),
    ];
    // Instances whose damper hits the hard stop (k_stop = 5.7e5 N m/rad) are impacting systems: an
    // ulp-level difference changes the impact sequence, and CPU f32 already departs from CPU f64 there
    // by as much as the device does. They are checked against their own precision sensitivity;
    // every other instance against the fixed tolerances.
    let impacting: Vec<bool> = c64
        .iter()
        .map(|r| window(r).end_stop_fraction > 0.0)
        .collect();
    let smooth_idx: Vec<usize> = (0..insts.len()).filter(|&k| !impacting[k]).collect();
    let impact_idx: Vec<usize> = (0..insts.len()).filter(|&k| impacting[k]).collect();
    eprintln!(
        "{} smooth instances, {} with end-stop impacts",
        smooth_idx.len(),
        impact_idx.len()
    );
    assert!(smooth_idx.len() > 900);
    let pick =
        |v: &[InstanceResult], idx: &[usize]| idx.iter().map(|&k| v[k].clone()).collect::<Vec<_>>();
    let (gs, c64s, c32s) = (
        pick(&g, &smooth_idx),
        pick(&c64, &smooth_idx),
        pick(&c32, &smooth_idx),
    );
    // Same steps, revolutions and mode counts as the CPU f32 mirror (a revolution boundary or a
    // switch may move by a step where f32 rounding differs: 1 step, 2 counts per window).
    for (&k, (a, c)) in smooth_idx.iter().zip(gs.iter().zip(&c32s)) {
        assert!(
            a.steps.abs_diff(c.steps) <= 1,
            "instance {k}: steps GPU {} CPU32 {}",
            a.steps,
            c.steps
        );
        let (wa, wc) = (window(a), window(c));
        assert_eq!(wa.revolutions, wc.revolutions, "instance {k}: revolutions");
        let window_steps = wc.duration_s / dt;
        for (what, x, y) in [
            ("stick", wa.stick_fraction, wc.stick_fraction),
            (
                "stator free",
                wa.stator_free_fraction,
                wc.stator_free_fraction,
            ),
            ("stage 2", wa.stage2_fraction, wc.stage2_fraction),
            ("full load", wa.full_load_fraction, wc.full_load_fraction),
        ] {
            assert!(
                (x - y).abs() * window_steps <= 2.0,
                "instance {k}: {what} fraction GPU {x} CPU32 {y} over {window_steps} steps"
            );
        }
    }
    for (name, f, tol, _) in checks {
        let d64 = diff(&gs, &c64s, f);
        let d32 = diff(&gs, &c32s, f);
        eprintln!(
            "{name:>24}: GPU−CPU64 max {:.3e} rms {:.3e} | GPU−CPU32 max {:.3e} rms {:.3e}",
            d64.max, d64.rms, d32.max, d32.rms
        );
        assert!(
            d64.max <= tol,
            "{name}: GPU vs CPU f64 differs by {} > {tol}",
            d64.max
        );
        // Same precision, same order of operations: the CPU f32 mirror must sit closer to the device
        // than the f64 reference does (translation bugs would show here).
        assert!(
            d32.rms < d64.rms,
            "{name}: GPU−CPU32 rms {} not below GPU−CPU64 rms {}",
            d32.rms,
            d64.rms
        );
    }
    // The extra orders of the default list (order 2 is the level above, to the bit): the same
    // tolerance as the order-2 levels, for the same reasons (products accumulated over ~10⁴ f32
    // steps, with the same 1e-2 deg/s floor); the device's phasor powers z^n (n ≤ 6 here) add a
    // relative error of a few f32 ulps to cos kθ, sin kθ, far below it.
    let orders = sweep::orders::OrderSet::default();
    let n_orders = orders.len();
    for (i, order) in orders.values().into_iter().enumerate() {
        if order == 2.0 {
            continue;
        }
        for (loc, name) in [(0, "engine"), (2, "differential"), (3, "rim")] {
            let at = loc * n_orders + i;
            let f = |w: &WindowMetrics| floored(w.order_levels_db[at]);
            let (d64, d32) = (diff(&gs, &c64s, f), diff(&gs, &c32s, f));
            let what = format!("order {order} {name} dB");
            eprintln!(
                "{what:>24}: GPU−CPU64 max {:.3e} rms {:.3e} | GPU−CPU32 max {:.3e} rms {:.3e}",
                d64.max, d64.rms, d32.max, d32.rms
            );
            assert!(
                d64.max <= 0.1,
                "{what}: GPU vs CPU f64 differs by {}",
                d64.max
            );
            // Not the rms ordering of the checks above: these levels are small (order 6 at the
            // differential ≈ −30 dB), and both differences are f32 rounding of the same size
            // (measured: GPU−CPU32 rms 4.5e-4 dB against GPU−CPU64 4.3e-4 dB); the mirror within
            // the tolerance too is the check on the translation.
            assert!(
                d32.max <= 0.1,
                "{what}: GPU vs CPU f32 differs by {}",
                d32.max
            );
        }
    }

    // Impacting instances: their own sensitivity is measured by re-running the f64 reference from
    // initial states perturbed by one f32 ulp (ω_p × (1 ± 2⁻²³), ω_t × (1 + 2⁻²³)) and by the CPU f32
    // mirror; the device may depart from f64 by the tolerance plus 3× the largest of those departures.
    let eps = f32::EPSILON as f64;
    let perturbations = [
        (sweep::model::plant::idx::W_P, eps),
        (sweep::model::plant::idx::W_P, -eps),
        (sweep::model::plant::idx::W_T, eps),
    ];
    let runs: Vec<Vec<InstanceResult>> = perturbations
        .iter()
        .map(|&(state, e)| {
            let perturbed: Vec<Instance> = impact_idx
                .iter()
                .map(|&k| {
                    let mut i = insts[k].clone();
                    i.y0[state] *= 1.0 + e;
                    i
                })
                .collect();
            cpu::run_all::<f64>(&perturbed, dt)
        })
        .collect();
    for (j, &k) in impact_idx.iter().enumerate() {
        for (name, f, tol, _) in checks {
            let (gv, v64) = (f(window(&g[k])), f(window(&c64[k])));
            let sensitivity = runs
                .iter()
                .map(|r| (f(window(&r[j])) - v64).abs())
                .fold(0.0, f64::max);
            // A chaotic impact also amplifies f32 rounding along the way, which a perturbed start does
            // not sample: the CPU f32 mirror's own departure from f64 measures it (seen: instance 865,
            // CPU32 − CPU64 = 3.2e-3 in F while the perturbed starts moved F by 7e-6). A translation
            // bug would put the device outside both.
            let f32_departure = (f(window(&c32[k])) - v64).abs();
            let band = tol + 3.0 * sensitivity.max(f32_departure);
            assert!(
                (gv - v64).abs() <= band,
                "{name}, impacting instance {k}: GPU {gv} CPU64 {v64} CPU32 {}, f64 sensitivity {sensitivity}",
                f(window(&c32[k]))
            );
        }
    }
}

#[test]
fn a_non_finite_instance_is_reported_on_the_gpu_like_on_the_cpu() {
    let Some(mut ctx) = context() else { return };
    let s = SteadySettings {
        settle_s: 0.3,
        window_revs: 2,
        // The start these tests were written for (the default until 2026-12-24).
        start: Start::Equilibrium,
        ..Default::default()
    };
    let mut p = DrivelineParams::default();
    p.controller.slip_rpm = 20.0;
    let good = Instance::prepare(&p, &Scenario::Steady(s.clone())).unwrap();
    p.side_shafts.stiffness_each = 1.0e8; // the top of its range, |λ| ≈ 8.8e5 s⁻¹: RK4 diverges at dt = 1e-4
    let bad = Instance::prepare(&p, &Scenario::Steady(s)).unwrap();
    let insts = vec![good.clone(), bad, good];
    let (g, _) = gpu::run(&mut ctx, &insts, 1e-4).unwrap();
    let c = cpu::run_all::<f32>(&insts, 1e-4);
    match (&g[1].status, &c[1].status) {
        (InstanceStatus::NonFinite { t_s: tg }, InstanceStatus::NonFinite { t_s: tc }) => {
            assert!(
                (tg - tc).abs() < 5e-3,
                "GPU blew up at {tg} s, CPU f32 at {tc} s"
            );
        }
        other => panic!("expected non-finite on both: {other:?}"),
    }
    assert!(g[1].windows[0].is_none());
    assert_eq!(g[0].status, InstanceStatus::Completed);
    assert_eq!(
        g[0], g[2],
        "neighbours of a blown-up instance are untouched"
    );
}

#[test]
fn sweeps_larger_than_the_buffer_limits_are_split_into_batches() {
    let Some(mut ctx) = context() else { return };
    let insts = short_instances(40, 7, 0.2);
    let (whole, t1) = gpu::run(&mut ctx, &insts, 1e-4).unwrap();
    assert_eq!(t1.batches, 1);
    let limits = ctx.limits.clone();
    // Pretend the adapter binds at most 7 instances' state per buffer.
    let per_instance =
        sweep::integrate::gpu::layout::DeviceLayout::of(&insts[0]).state_stride() as u64 * 4;
    ctx.limits.max_storage_buffer_binding_size = 7 * per_instance + 3;
    let (split, t2) = gpu::run(&mut ctx, &insts, 1e-4).unwrap();
    assert!(
        t2.batches >= 6,
        "40 instances in batches of at most 7, got {} batches",
        t2.batches
    );
    assert_eq!(whole, split, "batching does not change any result");

    // An allocation failure (here: a memory budget of 5 instances, which fails the way a device's
    // out-of-memory error does) halves the batch and retries, with a message, until it fits.
    ctx.limits = limits;
    let l = sweep::integrate::gpu::layout::DeviceLayout::of(&insts[0]);
    let per_instance = 4 * (l.param_stride + 2 * l.state_stride() + 8) as u64;
    ctx.memory_budget_bytes = Some(5 * per_instance + 32);
    let (retried, t3) = gpu::run(&mut ctx, &insts, 1e-4).unwrap();
    assert!(
        t3.batches >= 8,
        "40 instances in batches of at most 5, got {}",
        t3.batches
    );
    assert_eq!(
        whole, retried,
        "retrying smaller batches does not change any result"
    );
    // Not even one instance fits: a clear error, not a panic.
    ctx.memory_budget_bytes = Some(per_instance / 2);
    let e = gpu::run(&mut ctx, &insts, 1e-4).unwrap_err().to_string();
    assert!(e.contains("above the budget"), "{e}");
    ctx.memory_budget_bytes = None;
}

/// The benchmark's ablation variant (parameters read from the storage buffer at every use) does the
/// same arithmetic as the tuned shader: identical results, so the ablation measures only speed. The
/// chunk length does not change results either.
#[test]
fn shader_variants_give_identical_results() {
    use sweep::integrate::gpu::layout::ShaderVariant;
    let Some(mut ctx) = context() else { return };
    let insts = short_instances(12, 11, 0.2);
    let (tuned, _) = gpu::run(&mut ctx, &insts, 1e-4).unwrap();
    ctx.variant = ShaderVariant::StorageParams;
    let (storage, _) = gpu::run(&mut ctx, &insts, 1e-4).unwrap();
    ctx.variant = ShaderVariant::PrivateParams;
    assert_eq!(tuned, storage);
    // Steady windows with chunks longer than a revolution (a second revolution waits, and the
    // instance may complete at the chunk's end): identical too.
    ctx.chunk_override = Some(1500);
    let (long_chunks, _) = gpu::run(&mut ctx, &insts, 1e-4).unwrap();
    ctx.chunk_override = None;
    assert_eq!(tuned, long_chunks);
}

/// The ramp schedule on the device: every revolution goes to the window of its mean speed. The
/// shader closes a revolution into its window only at a chunk's end, reading and writing that
/// window's block in the storage buffer (a second revolution ending in the same chunk waits), so
/// this checks, window by window, that no revolution is lost, duplicated or misfiled, against the
/// CPU reference in f32 and f64.
#[test]
fn ramp_windows_match_the_cpu_reference() {
    let Some(mut ctx) = context() else { return };
    use sweep::scenario::RampSettings;
    let ramp = RampSettings {
        from_rpm: 1000.0,
        to_rpm: 1200.0,
        duration_s: 2.0,
        hold_s: 0.2,
        window_rpm: 20.0,
        ..Default::default()
    };
    let mut insts = Vec::new();
    for (k, slip) in [0.0, 5.0, 20.0, 40.0, 60.0].iter().enumerate() {
        for (j, phi1) in [10.0, 16.0, 24.0].iter().enumerate() {
            let mut p = DrivelineParams::default();
            p.controller.slip_rpm = *slip;
            p.damper.phi1_deg = *phi1;
            p.operating.grade_sin = 0.01 * ((k + j) % 3) as f64;
            insts.push(Instance::prepare(&p, &Scenario::Ramp(ramp.clone())).expect("equilibrium"));
        }
    }
    let dt = 1e-4;
    let (g, timings) = gpu::run(&mut ctx, &insts, dt).expect("GPU run");
    eprintln!("GPU: {timings:?}");
    let c64 = cpu::run_all::<f64>(&insts, dt);
    let c32 = cpu::run_all::<f32>(&insts, dt);
    let mut worst = [0.0f64; 3];
    for (k, ((a, b), c)) in g.iter().zip(&c64).zip(&c32).enumerate() {
        assert_eq!(
            a.status,
            InstanceStatus::Completed,
            "instance {k} on the GPU"
        );
        assert_eq!(a.steps, b.steps, "instance {k}: same end time");
        assert_eq!(a.windows.len(), 10);
        let revs = |r: &InstanceResult| -> Vec<u32> {
            r.windows
                .iter()
                .map(|w| w.as_ref().map_or(0, |w| w.revolutions))
                .collect()
        };
        // A revolution whose mean speed lies within f32 resolution of a window edge may fall on
        // either side: at most one revolution moves between neighbouring windows.
        let (rg, r64) = (revs(a), revs(b));
        let moved: u32 = rg.iter().zip(&r64).map(|(x, y)| x.abs_diff(*y)).sum();
        assert!(
            moved <= 2,
            "instance {k}: revolutions per window GPU {rg:?} CPU {r64:?}"
        );
        assert!(
            rg.iter().sum::<u32>().abs_diff(r64.iter().sum()) <= 1,
            "instance {k}"
        );
        for (w, ((x, y), z)) in a.windows.iter().zip(&b.windows).zip(&c.windows).enumerate() {
            let (Some(x), Some(y), Some(z)) = (x, y, z) else {
                assert!(
                    x.is_none() && y.is_none(),
                    "instance {k} window {w}: filled on one backend only"
                );
                continue;
            };
            if x.revolutions != y.revolutions {
                continue;
            }
            // Same tolerances as the steady windows above, for the same reasons.
            let d = [
                (x.fuel_index - y.fuel_index).abs(),
                (x.nvh_index.ln() - y.nvh_index.ln()).abs(),
                (x.slip_mean_rpm - y.slip_mean_rpm).abs(),
            ];
            for (m, (dm, tol)) in d.iter().zip([1e-4, 0.01, 0.05]).enumerate() {
                worst[m] = worst[m].max(*dm);
                assert!(
                    *dm <= tol,
                    "instance {k} window {w} metric {m}: GPU−CPU64 {dm} > {tol} (CPU32 F {}, N {})",
                    z.fuel_index,
                    z.nvh_index
                );
            }
        }
    }
    // Chunks longer than a revolution: a second revolution ending in a chunk waits, its invocation
    // idle, and is closed after the first at the chunk's end. Same closes in the same order: the
    // results are identical.
    ctx.chunk_override = Some(1500);
    let (long_chunks, t) = gpu::run(&mut ctx, &insts, dt).expect("GPU run");
    ctx.chunk_override = None;
    eprintln!("GPU, chunks of 1500 iterations: {t:?}");
    assert_eq!(g, long_chunks, "results do not depend on the chunk length");
    eprintln!(
        "ramp windows: GPU−CPU64 max |ΔF| {:.3e}, max |Δln N| {:.3e}, max |Δ mean slip| {:.3e} rpm",
        worst[0], worst[1], worst[2]
    );
}

/// Steps, mode re-evaluations and waiting revolutions cut across dispatch boundaries (2 or 7
/// iterations per dispatch, chunks of 1 or 3): the state the shader persists between dispatches
/// (modes, step phase, window sums, revolution in progress) carries everything, so the results are
/// identical to one long dispatch.
#[test]
fn dispatch_and_chunk_boundaries_do_not_change_results() {
    let Some(mut ctx) = context() else { return };
    let insts = short_instances(16, 5, 0.1);
    let (whole, _) = gpu::run(&mut ctx, &insts, 1e-4).unwrap();
    for (iterations, chunk) in [(7, 3), (2, 1)] {
        ctx.iterations_override = Some(iterations);
        ctx.chunk_override = Some(chunk);
        let (cut, t) = gpu::run(&mut ctx, &insts, 1e-4).unwrap();
        ctx.iterations_override = None;
        ctx.chunk_override = None;
        // ≈ 2500 steps per instance: hundreds of dispatch boundaries.
        assert!(t.dispatches > 300, "{} dispatches", t.dispatches);
        assert_eq!(
            whole, cut,
            "{iterations} iterations per dispatch, chunks of {chunk}"
        );
    }
}

/// The bare tanh clutch law (no stick mode) on the device against the CPU reference. The law is
/// stiff near zero slip (∂T/∂s = 2 u T_max/dV), so dV = 50 rpm keeps RK4 stable at dt = 1e-4 s.
/// Without stick–slip switching these instances are smooth, and GPU and CPU f64 agree to f32
/// rounding accumulated over the run (measured ≤ 6e-7 in F and ln N, 3.1e-4 rpm in mean slip): the
/// tolerances are 6–20× that, far tighter than the random instances'. At that floor the device's and libm's tanh round
/// differently, so CPU f32 is not systematically closer than CPU f64 (seen: ln N 7.6e-7 against
/// 4.1e-7); a translation error of the bare law would be orders larger.
#[test]
fn bare_tanh_clutch_matches_the_cpu_reference() {
    use sweep::model::params::FrictionLaw;
    let Some(mut ctx) = context() else { return };
    let insts: Vec<Instance> = [20.0, 30.0, 45.0, 60.0]
        .iter()
        .flat_map(|&slip| {
            [100.0, 150.0].map(|torque| {
                let mut p = crate::cases::steady_1250(slip);
                p.clutch.friction_law = FrictionLaw::Tanh;
                p.clutch.dv_rpm = 50.0;
                p.operating.torque = torque;
                Instance::prepare(
                    &p,
                    &Scenario::Steady(SteadySettings {
                        settle_s: 0.5,
                        window_revs: 4,
                        // The start these tests were written for (the default until 2026-12-24).
                        start: Start::Equilibrium,
                        ..Default::default()
                    }),
                )
            })
        })
        .filter_map(Result::ok)
        .collect();
    assert!(
        insts.len() >= 6,
        "{} bare-tanh instances prepared",
        insts.len()
    );
    let (g, _) = gpu::run(&mut ctx, &insts, 1e-4).unwrap();
    let c64 = cpu::run_all::<f64>(&insts, 1e-4);
    let c32 = cpu::run_all::<f32>(&insts, 1e-4);
    for (k, r) in g.iter().chain(&c64).enumerate() {
        assert_eq!(r.status, InstanceStatus::Completed, "run {k}");
    }
    for (name, f, tol) in [
        (
            "fuel index",
            (|w| w.fuel_index) as fn(&WindowMetrics) -> f64,
            1e-5,
        ),
        ("nvh index (relative)", |w| w.nvh_index.ln(), 1e-5),
        ("mean slip rpm", |w| w.slip_mean_rpm, 2e-3),
    ] {
        let (d64, d32) = (diff(&g, &c64, f), diff(&g, &c32, f));
        eprintln!(
            "bare tanh {name}: GPU−CPU64 max {:.3e} | GPU−CPU32 max {:.3e}",
            d64.max, d32.max
        );
        assert!(d64.max <= tol, "{name}: GPU−CPU64 {} > {tol}", d64.max);
        assert!(d32.max <= tol, "{name}: GPU−CPU32 {} > {tol}", d32.max);
    }
}

/// The table-driven setpoint on the device (`controller.table_*`, `codegen::slip_setpoint`): ramps
/// whose setpoint is looked up at the governor's mean engine speed, against the CPU reference in
/// f64, window by window, with both feedback laws. Tables: 2 points (held at both ends of the
/// ramp's 1000–1060 rpm, the span its mean speed covers), 3 points inside the ramp (held ends reached from both sides), 5 points
/// through 0 rpm slip, and 300 points (a 512-slot batch with the shorter tables padded to it, so
/// the padding and the 9-step search are exercised on every instance).
#[test]
fn table_driven_ramps_match_the_cpu_reference() {
    let Some(mut ctx) = context() else { return };
    use sweep::model::params::ControlLaw;
    use sweep::scenario::RampSettings;
    let ramp = RampSettings {
        from_rpm: 1000.0,
        to_rpm: 1060.0,
        duration_s: 4.0,
        hold_s: 1.0,
        window_rpm: 6.0,
        ..Default::default()
    };
    let many: (Vec<f64>, Vec<f64>) = (0..300)
        .map(|i| {
            let n = 992.0 + 0.25 * i as f64;
            (n, 30.0 + 10.0 * (n / 10.0).sin())
        })
        .unzip();
    let tables: Vec<(&str, (Vec<f64>, Vec<f64>))> = vec![
        ("2 points", (vec![1008.0, 1050.0], vec![45.0, 15.0])),
        (
            "held ends",
            (vec![1020.0, 1030.0, 1040.0], vec![20.0, 50.0, 30.0]),
        ),
        (
            "through 0 rpm",
            (
                vec![1000.0, 1015.0, 1030.0, 1045.0, 1060.0],
                vec![30.0, 10.0, 0.0, 0.0, 25.0],
            ),
        ),
        ("300 points", many),
    ];
    let mut insts = Vec::new();
    let mut names = Vec::new();
    for law in [ControlLaw::Default, ControlLaw::Thesis] {
        for (name, (ns, ss)) in &tables {
            // The thesis law divides by s_req (e = s̄/s_req − 1): at a 0 rpm setpoint its error is
            // ±∞ on both backends, with the integrator held by anti-windup; the device and the
            // reference agree on that too, but a setpoint near 0 amplifies f32 rounding of s̄ by
            // 1/s_req, so this table runs with the default law only.
            if *name == "through 0 rpm" && law == ControlLaw::Thesis {
                continue;
            }
            let mut p = DrivelineParams::default();
            p.controller.law = law;
            p.controller.table_speed_rpm = ns.clone();
            p.controller.table_slip_rpm = ss.clone();
            insts.push(Instance::prepare(&p, &Scenario::Ramp(ramp.clone())).expect("equilibrium"));
            names.push(format!("{name}, {law:?} law"));
        }
    }
    let dt = 1e-4;
    // A constant-setpoint ramp first, on the same context: its pipeline (same connections and
    // windows) must not be reused for the table layout, whose parameter block is longer.
    let mut p = DrivelineParams::default();
    p.controller.slip_rpm = 30.0;
    let constant = Instance::prepare(&p, &Scenario::Ramp(ramp.clone())).expect("equilibrium");
    let (r, _) = gpu::run(&mut ctx, &[constant], dt).expect("GPU run");
    assert_eq!(r[0].status, InstanceStatus::Completed);
    let (g, timings) = gpu::run(&mut ctx, &insts, dt).expect("GPU run");
    eprintln!("GPU: {timings:?}");
    assert_eq!(
        timings.batches, 1,
        "every table in one batch of the longest table's slots"
    );
    let c64 = cpu::run_all::<f64>(&insts, dt);
    let c32 = cpu::run_all::<f32>(&insts, dt);
    let mut worst = [0.0f64; 5];
    for (k, ((a, b), c)) in g.iter().zip(&c64).zip(&c32).enumerate() {
        let name = &names[k];
        assert_eq!(a.status, InstanceStatus::Completed, "{name} on the GPU");
        assert_eq!(b.status, InstanceStatus::Completed, "{name} on the CPU");
        assert_eq!(a.steps, b.steps, "{name}: same end time");
        let compared = compare_table_windows(name, a, b, c, &mut worst).len();
        let revs = |r: &InstanceResult| -> Vec<u32> {
            r.windows
                .iter()
                .map(|w| w.as_ref().map_or(0, |w| w.revolutions))
                .collect()
        };
        eprintln!("{name}: revolutions GPU {:?} CPU {:?}", revs(a), revs(b));
        assert!(compared >= 5, "{name}: only {compared} windows compared");
    }
    // The setpoint is the table's, not the constant (0 here): the 2-point table's windows report
    // setpoints inside its range [15, 45] rpm, falling along the ramp.
    let sp: Vec<f64> = g[0]
        .windows
        .iter()
        .flatten()
        .map(|m| m.slip_req_rpm)
        .collect();
    assert!(sp.iter().all(|s| (15.0..=45.0).contains(s)), "{sp:?}");
    assert!(sp[0] - sp[sp.len() - 1] > 5.0, "{sp:?}");
    eprintln!(
        "table-driven ramps, device vs CPU f64: max |ΔF| {:.3e}, max |Δln N| {:.3e}, max |Δ mean slip| {:.3e} rpm, \
         max |Δ setpoint| {:.3e} rpm, max |Δ slip error| {:.3e} rpm",
        worst[0], worst[1], worst[2], worst[3], worst[4]
    );
}

/// Compares the windows of one table-driven instance: the device (`a`) against the CPU in f64
/// (`b`), with the CPU in f32 (`c`) for the f32 departure, on F, ln N, the mean slip, the mean
/// setpoint and the mean slip error (tolerances and why below); the largest differences go into
/// `worst`. Returns the CPU f64 windows compared (both backends closed them with equal
/// revolutions). Shared by the 1-D table test here and the 2-D map test (tests/control_2d.rs).
pub fn compare_table_windows<'a>(
    name: &str,
    a: &InstanceResult,
    b: &'a InstanceResult,
    c: &InstanceResult,
    worst: &mut [f64; 5],
) -> Vec<&'a WindowMetrics> {
    let mut compared = Vec::new();
    for (w, ((x, y), z)) in a.windows.iter().zip(&b.windows).zip(&c.windows).enumerate() {
        let (Some(x), Some(y)) = (x, y) else {
            // A revolution whose mean speed is within f32 resolution of a window edge may
            // fall on either side: a window holds at most that one on one backend only.
            let one = |r: &Option<WindowMetrics>| r.as_ref().map_or(0, |m| m.revolutions);
            assert!(
                one(x) + one(y) <= 1,
                "{name} window {w}: filled on one backend only"
            );
            continue;
        };
        // A revolution within f32 resolution of a window edge may move (see the ramp test).
        if x.revolutions != y.revolutions {
            continue;
        }
        compared.push(y);
        // F, ln N, mean slip: the ramp test's tolerances, for the same reasons. The window's
        // mean setpoint Σ∫s_req dt / Σ∫dt: s_req follows the mean speed n̄ (f32 resolves
        // 1050 rpm to 1e-4 rpm; the steepest table slope, 3 rpm/rpm, makes that 3e-4 rpm)
        // and is summed per step in f32 (≤ 500 steps a revolution: ≤ 500 · 2^-24 ≈ 3e-5
        // relative, 1.5e-3 rpm at 50 rpm), plus the trajectory's own f32 departure in n̄
        // (the mean-slip tolerance, 0.05 rpm, bounds the controller's tracking of it): 0.02 rpm.
        // The mean slip error s̄ − s̄_req adds both: 0.07 rpm.
        // Where the clutch sticks and slips by turns (the thesis law chasing a setpoint that
        // swings 3 rpm per rpm), each stick event is a discontinuity that f32 rounding moves
        // by a step: there the CPU reference in f32 departs from f64 too, and, as on the random
        // instances, the device is allowed the tolerance plus 3× that departure (the same
        // arithmetic in f32 departs alike; a device bug would not stay within it).
        let metrics = |m: &WindowMetrics| {
            [
                m.fuel_index,
                m.nvh_index.ln(),
                m.slip_mean_rpm,
                m.slip_req_rpm,
                m.slip_err_mean_rpm,
            ]
        };
        let (mx, my) = (metrics(x), metrics(y));
        let mz = z.as_ref().map(metrics);
        for (m, tol) in [1e-4, 0.01, 0.05, 0.02, 0.07].into_iter().enumerate() {
            let dm = (mx[m] - my[m]).abs();
            let f32_departure = mz.map_or(0.0, |mz| (mz[m] - my[m]).abs());
            let band = tol + 3.0 * f32_departure;
            worst[m] = worst[m].max(dm);
            assert!(
                dm <= band,
                "{name} window {w} metric {m}: GPU−CPU64 {dm} > {band} (CPU32−CPU64 \
                 {f32_departure}; GPU {x:?} CPU {y:?})"
            );
        }
    }
    compared
}

/// The cost of a table-driven setpoint on the device (run by hand: `cargo test --release --
/// --ignored table_setpoint_cost --nocapture`): the same 1024 steady instances with a constant
/// setpoint, a 2-point table (2 slots, 1 halving step), 64 points (6 steps) and 4096 points (12
/// steps): dispatch time of each, best of three.
#[test]
#[ignore]
fn table_setpoint_cost() {
    let Some(mut ctx) = context() else { return };
    let settings = SteadySettings {
        settle_s: 0.3,
        window_revs: 4,
        // The start these tests were written for (the default until 2026-12-24).
        start: Start::Equilibrium,
        ..Default::default()
    };
    let make = |table: Option<usize>| -> Vec<Instance> {
        (0..1024)
            .map(|k| {
                let mut p = DrivelineParams::default();
                p.operating.speed_rpm = 1100.0 + (k % 32) as f64 * 10.0;
                p.controller.slip_rpm = 20.0;
                if let Some(n) = table {
                    p.controller.table_speed_rpm = (0..n)
                        .map(|i| 1000.0 + 500.0 * i as f64 / n as f64)
                        .collect();
                    p.controller.table_slip_rpm = (0..n)
                        .map(|i| 20.0 + 10.0 * (i as f64 / 50.0).sin())
                        .collect();
                }
                Instance::prepare(&p, &Scenario::Steady(settings.clone())).expect("equilibrium")
            })
            .collect()
    };
    for (name, table) in [
        ("constant", None),
        ("2 points", Some(2)),
        ("64 points", Some(64)),
        ("4096 points", Some(4096)),
    ] {
        let insts = make(table);
        let mut best = f64::INFINITY;
        let mut steps = 0;
        for _ in 0..3 {
            let (r, t) = gpu::run(&mut ctx, &insts, 1e-4).expect("GPU run");
            let bad: Vec<_> = r
                .iter()
                .enumerate()
                .filter(|(_, r)| r.status != InstanceStatus::Completed)
                .map(|(k, r)| (k, r.status.clone(), r.steps))
                .take(5)
                .collect();
            assert!(bad.is_empty(), "{name}: {bad:?}");
            steps = r.iter().map(|r| r.steps).sum::<u64>();
            best = best.min(t.dispatch_s);
        }
        eprintln!(
            "table cost: {name}: dispatch {best:.3} s for {steps} instance-steps, {:.3e} instance-steps/s (best of 3)",
            steps as f64 / best
        );
    }
}

/// Adaptive settling on the device against the CPU reference (issue 16, item 2): random instances
/// with M = 2, 4, 8 or 16 revolutions (so that instances of one batch settle at different times,
/// each switching to measuring in its own lane) and a 2.5 s bound (so that some do not settle and
/// are flagged). The device decides in f32 what the CPU decides in f64: a per-revolution mean near
/// its tolerance can fall on the other side, which moves that instance's start by revolutions, so
/// the settling time is held to 1 ms for 90 % of the instances and the flag to 90 %, and F to the
/// 1e-4 of the random-instance test on every instance without end-stop impacts (which that test
/// holds to their own precision sensitivity; measured: one of 64 here, ΔF 2.6e-4 with the same
/// start). Cut into dispatches of 64 iterations and chunks of 3, the device gives the same
/// bits (the detector's state persists in `S_SETTLE`).
#[test]
fn adaptive_settling_matches_the_cpu_reference_with_instances_settling_at_different_times() {
    use sweep::scenario::{AdaptiveSettle, Schedule};
    let Some(mut ctx) = context() else { return };
    let mut insts = random_instances(
        64,
        16,
        SteadySettings {
            settle_s: 2.5,
            window_revs: 4,
            // The start these tests were written for (the default until 2026-12-24).
            start: Start::Equilibrium,
            ..Default::default()
        },
    );
    for (k, inst) in insts.iter_mut().enumerate() {
        if let Schedule::Steady { adaptive, .. } = &mut inst.schedule {
            *adaptive = Some(AdaptiveSettle {
                revs: [2, 4, 8, 16][k % 4],
                ..Default::default()
            });
        }
    }
    let dt = 1e-4;
    let (g, _) = gpu::run(&mut ctx, &insts, dt).expect("GPU run");
    let c = cpu::run_all::<f64>(&insts, dt);
    let n = insts.len();
    let (mut same_time, mut same_flag) = (0, 0);
    let mut times = Vec::new();
    let mut smooth = 0;
    for (k, (a, b)) in g.iter().zip(&c).enumerate() {
        assert_eq!(
            a.status,
            InstanceStatus::Completed,
            "instance {k} on the GPU"
        );
        assert_eq!(
            b.status,
            InstanceStatus::Completed,
            "instance {k} on the CPU"
        );
        let (sa, sb) = (a.settle.unwrap(), b.settle.unwrap());
        assert!(sa.settled.is_some() && sb.settled.is_some());
        assert!(sa.time_s <= 2.6 && sb.time_s <= 2.6, "{sa:?} {sb:?}");
        same_time += usize::from((sa.time_s - sb.time_s).abs() < 1e-3);
        same_flag += usize::from(sa.settled == sb.settled);
        times.push(sb.time_s);
        // End-stop impacts make an instance sensitive to ulps (see the random-instance test):
        // F is held to the tolerance on the others.
        if window(b).end_stop_fraction == 0.0 {
            let f = (window(a).fuel_index - window(b).fuel_index).abs();
            assert!(f <= 1e-4, "instance {k}: ΔF {f:e}, {sa:?} {sb:?}");
            smooth += 1;
        }
    }
    let settled = c
        .iter()
        .filter(|r| r.settle.unwrap().settled == Some(true))
        .count();
    let spread =
        times.iter().copied().fold(0.0, f64::max) - times.iter().copied().fold(9.0, f64::min);
    eprintln!(
        "adaptive settling: {same_time}/{n} times and {same_flag}/{n} flags as on the CPU, {settled} settled, times span {spread:.3} s"
    );
    assert!(same_time * 10 >= 9 * n && same_flag * 10 >= 9 * n);
    assert!(
        smooth * 10 >= 8 * n,
        "{smooth} of {n} without end-stop impacts"
    );
    assert!(
        settled > 0 && settled < n && spread > 0.5,
        "settled {settled}, spread {spread}"
    );
    let few = &insts[..8];
    let (whole, _) = gpu::run(&mut ctx, few, dt).unwrap();
    ctx.iterations_override = Some(64);
    ctx.chunk_override = Some(3);
    let (cut, _) = gpu::run(&mut ctx, few, dt).unwrap();
    ctx.iterations_override = None;
    ctx.chunk_override = None;
    assert_eq!(whole, cut);
}

/// Instances of different schedules in one call share a pipeline (issues 13/16: every distinct
/// layout is a compilation, seconds on a software adapter): a steady instance, a ramp and a
/// tip-in run in one batch padded to the largest window count, and each gets back exactly what it
/// gets alone: its own window count, the same status, steps and metrics to the bit.
#[test]
fn mixed_schedules_share_a_batch_with_the_results_they_get_alone() {
    let Some(mut ctx) = context() else { return };
    use sweep::scenario::{RampSettings, TipInSettings};
    let p = DrivelineParams::default();
    let steady = Instance::prepare(
        &p,
        &Scenario::Steady(SteadySettings {
            settle_s: 0.3,
            window_revs: 4,
            ..Default::default()
        }),
    )
    .expect("equilibrium");
    let ramp = Instance::prepare(
        &p,
        &Scenario::Ramp(RampSettings {
            from_rpm: 1000.0,
            to_rpm: 1060.0,
            duration_s: 1.5,
            hold_s: 0.2,
            window_rpm: 6.0,
            ..Default::default()
        }),
    )
    .expect("equilibrium");
    let tip_in = Instance::prepare(
        &p,
        &Scenario::TipIn(TipInSettings {
            step_s: 0.5,
            after_s: 0.5,
            window_s: 0.3,
            ..Default::default()
        }),
    )
    .expect("equilibrium");
    let all = [steady, ramp, tip_in];
    let counts: Vec<usize> = all.iter().map(|i| i.schedule.window_count()).collect();
    assert!(
        counts[0] < counts[1] && counts[0] < counts[2] && counts[1] != counts[2],
        "three different window counts: {counts:?}"
    );
    let dt = 2e-4;
    let (together, timings) = gpu::run(&mut ctx, &all, dt).expect("GPU run");
    assert_eq!(timings.batches, 1, "one batch, one pipeline for the three");
    // Alone, each in a fresh context (its own, unpadded layout), and again in the first context,
    // whose compiled, wider pipeline holds it (GpuContext::compiled_layout_holding).
    let mut fresh = context().expect("adapter");
    for (k, inst) in all.iter().enumerate() {
        let (alone, _) = gpu::run(&mut fresh, std::slice::from_ref(inst), dt).expect("GPU run");
        let (reused, _) = gpu::run(&mut ctx, std::slice::from_ref(inst), dt).expect("GPU run");
        assert_eq!(
            together[k].status,
            InstanceStatus::Completed,
            "instance {k}"
        );
        assert_eq!(
            together[k].windows.len(),
            counts[k],
            "instance {k}: its own windows"
        );
        assert!(
            together[k].windows.iter().flatten().count() > 0,
            "instance {k}: measured"
        );
        // Debug text: bit-exact where the values are finite, and NaN equal to NaN.
        let text = |r: &InstanceResult| format!("{r:?}");
        assert_eq!(
            text(&together[k]),
            text(&alone[0]),
            "instance {k}: batched vs alone"
        );
        assert_eq!(
            text(&reused[0]),
            text(&alone[0]),
            "instance {k}: reused vs alone"
        );
    }
}

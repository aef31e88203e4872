//! The start on the linear periodic orbit (`model::periodic_start`, docs/model.md §4): against the
//! orbit a long settle reaches, its means, determinism, the fallback, and GPU = CPU.

use nalgebra::Complex;
use sweep::integrate::{cpu, gpu};
use sweep::metrics::{InstanceStatus, WindowMetrics};
use sweep::model::periodic_start::{linear_orbit, NoOrbit, Start, SAMPLES};
use sweep::model::plant::idx;
use sweep::scenario::{Instance, Scenario, SteadySettings};
use sweep::units::{FOUR_PI, RAD_S_TO_RPM, TWO_PI};

use crate::cases::{random_instances, steady_1250};

/// Mean w̄ and the complex amplitudes of orders 2, 4, 6, `(1/T)∫ (w − w̄) e^{−jpθ} dt` (rpm), of
/// ω_p, ω_t and ω_d over each whole crank revolution of a run, in order. The mean is taken out
/// because the samples are uniform in time, not in θ: `∫ ω_p e^{−jpθ} dt = ∫ e^{−jpθ} dθ = 0`, so
/// without it the mean's leakage cancels ω_p's own harmonics.
type Revolution = [(f64, [Complex<f64>; 3]); 3];

fn revolutions(inst: &Instance, dt: f64) -> Vec<Revolution> {
    let mut out = Vec::new();
    let mut acc = [(0.0, [Complex::new(0.0, 0.0); 3]); 3];
    // Σ e^{−jpθ} dt, for the mean's share of each amplitude.
    let mut unit = [Complex::new(0.0, 0.0); 3];
    let (mut time, mut turns, mut last) = (0.0, 0usize, 0.0);
    let mut dy = vec![0.0; inst.y0.len()];
    cpu::run_instance::<f64>(inst, dt, |it| {
        let y = &it.y;
        // θ wraps at 4π: unwrapped crank angle from the wraps seen so far.
        let wrapped = y[idx::THETA];
        if wrapped < last {
            turns += 2;
        }
        last = wrapped;
        let theta = wrapped + TWO_PI * turns as f64;
        let w_d = it.plant.rhs(it.time(), y, &it.modes, &mut dy).w_d;
        // A revolution closes at the first sample past k·2π (sample rule; the two runs compared
        // are sampled alike, and the whole-step closing adds ≈ 1e-4 s/0.048 s to both).
        if theta >= TWO_PI * (out.len() + 1) as f64 {
            out.push(acc.map(|(m, c)| {
                let mean = m / time;
                (mean, [0, 1, 2].map(|j| (c[j] - unit[j] * mean) / time))
            }));
            acc = [(0.0, [Complex::new(0.0, 0.0); 3]); 3];
            unit = [Complex::new(0.0, 0.0); 3];
            time = 0.0;
        }
        for (a, w) in acc.iter_mut().zip([y[idx::W_P], y[idx::W_T], w_d]) {
            let w = w * RAD_S_TO_RPM;
            a.0 += w * dt;
            for (c, p) in a.1.iter_mut().zip([2.0, 4.0, 6.0]) {
                *c += Complex::from_polar(w * dt, -p * theta);
            }
        }
        for (u, p) in unit.iter_mut().zip([2.0, 4.0, 6.0]) {
            *u += Complex::from_polar(dt, -p * theta);
        }
        time += dt;
    });
    out
}

fn steady(slip_rpm: f64, settle_s: f64, revs: u32, start: Start) -> Instance {
    Instance::prepare(
        &steady_1250(slip_rpm),
        &Scenario::Steady(SteadySettings {
            settle_s,
            window_revs: revs,
            start,
            ..Default::default()
        }),
    )
    .expect("equilibrium")
}

/// Largest difference of a revolution from the reference: means (rpm) and harmonic amplitudes
/// relative to the reference's order-2 amplitude of the same speed.
fn departure(r: &Revolution, reference: &Revolution) -> (f64, f64) {
    let mut mean: f64 = 0.0;
    let mut harmonic: f64 = 0.0;
    for (a, b) in r.iter().zip(reference) {
        mean = mean.max((a.0 - b.0).abs());
        for (x, y) in a.1.iter().zip(&b.1) {
            harmonic = harmonic.max((x - y).norm() / b.1[0].norm());
        }
    }
    (mean, harmonic)
}

/// With the clutch locked (1250 rpm, 150 N m, damper in its first stage, end stops far) and with
/// it slipping steadily at 80 rpm (no stick phases: the engine's ripple of ≈ 58 rpm stays below
/// the slip), the first revolutions from the periodic start are the orbit a 10 s settle from the
/// equilibrium reaches (the shuffle decays at ≈ 1 s⁻¹: e⁻¹⁰ of a 50 rpm transient is 0.002 rpm):
/// means of ω_p, ω_t, ω_d within 0.5 rpm and their orders 2, 4, 6 within 4 % of the order-2
/// amplitude (measured: ≤ 0.31 rpm and ≤ 2.1 %, both at the locked point). What is left is second
/// order: the rectified mean shifts and the pulse's dependence on the state, which the linear
/// orbit leaves out. The first revolution from the equilibrium is off by 19 and 54 rpm and by
/// 39–64 % in the harmonics (asserted: > 5 rpm and > 10 %), so the check can fail.
#[test]
fn the_start_is_the_orbit_a_long_settle_reaches() {
    let dt = 1e-4;
    for slip in [0.0, 80.0] {
        let long = revolutions(&steady(slip, 10.0, 1, Start::Equilibrium), dt);
        let reference = long[long.len() - 2];
        let from_orbit = revolutions(&steady(slip, 0.0, 3, Start::Periodic), dt);
        let from_equilibrium = revolutions(&steady(slip, 0.0, 3, Start::Equilibrium), dt);
        for (k, r) in from_orbit.iter().take(3).enumerate() {
            let (mean, harmonic) = departure(r, &reference);
            let (mean_eq, harmonic_eq) = departure(&from_equilibrium[k], &reference);
            eprintln!(
                "slip {slip} rpm, revolution {}: periodic start Δmean {mean:.3} rpm, Δharmonic \
                 {harmonic:.4}; equilibrium start {mean_eq:.3} rpm, {harmonic_eq:.4}",
                k + 1
            );
            assert!(
                mean <= 0.5 && harmonic <= 0.04,
                "slip {slip}, revolution {}",
                k + 1
            );
            if k == 0 {
                assert!(
                    mean_eq > 5.0 && harmonic_eq > 0.1,
                    "the equilibrium start is off by {mean_eq} rpm and {harmonic_eq} only"
                );
            }
        }
    }
}

/// The linear orbit has no mean: over the engine cycle every state's mean is the equilibrium's,
/// the integrators (controller x_I, governor x_g) included, to rounding; their ripple is not zero.
#[test]
fn the_orbit_keeps_the_equilibrium_mean_of_every_state() {
    let inst = steady(30.0, 4.0, 40, Start::Equilibrium);
    let eq = &inst.equilibrium;
    let orbit = linear_orbit(&inst.plant, &eq.y, &eq.modes).expect("orbit");
    let l = inst.plant.layout;
    let n = SAMPLES;
    let mut mean = vec![0.0; eq.y.len()];
    for s in 0..n {
        let y = orbit.state_at(FOUR_PI * s as f64 / n as f64);
        for (m, v) in mean.iter_mut().zip(y) {
            *m += v / n as f64;
        }
    }
    for (i, name) in l.names().iter().enumerate() {
        if i == idx::THETA {
            continue;
        }
        let tol = 1e-12 * eq.y[i].abs().max(1.0);
        assert!(
            (mean[i] - eq.y[i]).abs() <= tol,
            "{name}: mean {} against the equilibrium's {}",
            mean[i],
            eq.y[i]
        );
    }
    for i in [l.slip_integrator(), l.governor_integrator()] {
        assert!(
            orbit.ripple_bound(i) > 0.0,
            "{} has no ripple",
            l.names()[i]
        );
    }
}

/// The equilibrium start is the equilibrium to the bit; the periodic start (a steady run's
/// default) differs from it, is the same on every call, and leaves the crank angle at 0.
#[test]
fn the_start_is_deterministic_and_the_equilibrium_start_is_the_equilibrium() {
    assert_eq!(SteadySettings::default().start, Start::Periodic);
    let at_rest = steady(30.0, 4.0, 40, Start::Equilibrium);
    assert_eq!(at_rest.y0, at_rest.equilibrium.y);
    let a = steady(30.0, 4.0, 40, Start::Periodic);
    let b = steady(30.0, 4.0, 40, Start::Periodic);
    assert!(a.start_fallback.is_none());
    assert_eq!(
        a.y0.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        b.y0.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
    assert_ne!(a.y0, a.equilibrium.y);
    assert_eq!(a.y0[idx::THETA], 0.0);
    // The pulse's ripple of the engine speed is tens of rpm at this point.
    let ripple = (a.y0[idx::W_P] - a.equilibrium.y[idx::W_P]).abs() * RAD_S_TO_RPM;
    assert!(ripple > 1.0 && ripple < 200.0, "{ripple} rpm");
}

/// A response beyond where the linearisation means anything (here the pulse made 12× larger, far
/// above the 20 % ripple bound) is refused with its size, and the start falls back to the
/// equilibrium with the reason.
#[test]
fn an_absurd_response_falls_back_to_the_equilibrium() {
    let inst = steady(0.0, 4.0, 40, Start::Equilibrium);
    let eq = &inst.equilibrium;
    let mut plant = inst.plant.clone();
    plant.engine.amplitude = plant.engine.amplitude.map(|a| 12.0 * a);
    let err = linear_orbit(&plant, &eq.y, &eq.modes).unwrap_err();
    assert!(
        matches!(err, NoOrbit::Resonant { ripple } if ripple > 0.2),
        "{err}"
    );
    let (y, why) = eq.start_state(&plant, Start::Periodic);
    assert_eq!(y, eq.y);
    assert_eq!(why, Some(err));
}

/// GPU (f32) = CPU (f64) on random instances started on the orbit (the steady default), with the tolerances and the
/// reasons of `gpu_vs_cpu::gpu_matches_the_cpu_reference_on_random_instances` (F 1e-4: Kahan-summed
/// f32 energies are good to ~1e-6; N 1 % and levels 0.1 dB: squares over ~10⁴ f32 steps and
/// stick–slip instants that may move by a step; slip 0.05 rpm: means of ~500 f32 samples) on the
/// instances without end-stop impacts (impacting systems amplify ulps; that test treats them).
#[test]
fn gpu_matches_the_cpu_on_instances_started_on_the_orbit() {
    let Some(mut ctx) = crate::gpu_vs_cpu::context() else {
        return;
    };
    // The steady default start (since 2026-12-24), so this is also GPU = CPU on the default.
    assert_eq!(SteadySettings::default().start, Start::Periodic);
    let insts = random_instances(
        128,
        1618,
        SteadySettings {
            settle_s: 0.5,
            window_revs: 4,
            ..Default::default()
        },
    );
    let on_orbit = insts
        .iter()
        .filter(|i| i.start_fallback.is_none() && i.y0 != i.equilibrium.y)
        .count();
    assert!(
        on_orbit * 10 >= 9 * insts.len(),
        "{on_orbit} of {} on the orbit",
        insts.len()
    );
    let dt = 1e-4;
    let (g, _) = gpu::run(&mut ctx, &insts, dt).expect("GPU run");
    let c = cpu::run_all::<f64>(&insts, dt);
    let window = |r: &sweep::metrics::InstanceResult| r.windows[0].clone().expect("window");
    let checks: [(&str, fn(&WindowMetrics) -> f64, f64); 5] = [
        ("fuel index", |w| w.fuel_index, 1e-4),
        ("nvh index (log)", |w| w.nvh_index.ln(), 0.01),
        ("level engine dB", |w| w.level_engine_db, 0.1),
        ("mean slip rpm", |w| w.slip_mean_rpm, 0.05),
        ("slip error max rpm", |w| w.slip_err_max_rpm, 0.05),
    ];
    let mut smooth = 0;
    let mut worst = [0.0f64; 5];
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
        let (wa, wb) = (window(a), window(b));
        if wb.end_stop_fraction > 0.0 {
            continue;
        }
        smooth += 1;
        for (j, (name, f, tol)) in checks.iter().enumerate() {
            let d = (f(&wa) - f(&wb)).abs();
            worst[j] = worst[j].max(d);
            assert!(
                d <= *tol,
                "instance {k}: {name} GPU {} CPU {}",
                f(&wa),
                f(&wb)
            );
        }
    }
    eprintln!("orbit start, {smooth} smooth instances: GPU−CPU max {worst:?}");
    assert!(smooth * 10 >= 8 * insts.len(), "{smooth} smooth instances");
}

/// `start` in `[sweep.steady]` and `[sweep.ramp]`: the value given reaches the scenario; a grid
/// without it takes the scenario's default (steady: "periodic", ramp: "equilibrium") and the ids of
/// that default; another value is an error naming the key and the file's line.
#[test]
fn the_start_setting_is_parsed_with_errors_naming_the_key() {
    use sweep::grid::SweepPlan;
    let grid = |scenario: &str, table: &str| {
        format!("[sweep]\nscenario = \"{scenario}\"\n[sweep.{scenario}]\n{table}\n[axes]\n\"controller.slip_rpm\" = [10, 20]\n")
    };
    let start = |p: &SweepPlan| match &p.scenario {
        Scenario::Steady(s) => Some(s.start),
        Scenario::Ramp(r) => Some(r.start),
        #[allow(unreachable_patterns)]
        _ => None,
    };
    for scenario in ["steady", "ramp"] {
        let periodic = SweepPlan::parse(&grid(scenario, "start = \"periodic\""), "t.toml").unwrap();
        let explicit =
            SweepPlan::parse(&grid(scenario, "start = \"equilibrium\""), "t.toml").unwrap();
        let plain = SweepPlan::parse(&grid(scenario, ""), "t.toml").unwrap();
        assert_eq!(start(&periodic), Some(Start::Periodic));
        assert_eq!(start(&explicit), Some(Start::Equilibrium));
        // The defaults: steady starts on the orbit (since 2026-12-24), the ramp at the equilibrium.
        let (default, other) = if scenario == "steady" {
            (&periodic, &explicit)
        } else {
            (&explicit, &periodic)
        };
        assert_eq!(start(&plain), start(default));
        assert_eq!(default.ids(1e-4), plain.ids(1e-4));
        assert_ne!(other.ids(1e-4), plain.ids(1e-4));
        let e = SweepPlan::parse(&grid(scenario, "start = \"orbit\""), "t.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&format!("[sweep.{scenario}] start"))
                && e.contains("\"equilibrium\" or \"periodic\"")
                && e.contains("t.toml:4"),
            "{e}"
        );
    }
}

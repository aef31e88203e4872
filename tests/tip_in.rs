//! The `tip_in` scenario (docs/model.md §4): a torque step at constant speed, checked against known
//! answers — the steady runs at the torques before and after the step, the speed reference, a
//! locked clutch — and the device against the CPU reference.

use sweep::integrate::{cpu, gpu};
use sweep::metrics::{InstanceResult, InstanceStatus, WindowMetrics};
use sweep::metrics_tip_in::TipInMetrics;
use sweep::model::params::DrivelineParams;
use sweep::scenario::{Instance, Scenario, Schedule, SteadySettings, TipInSettings};

const DT: f64 = 1e-4;

/// The default driveline at 1250 rpm and 150 N m with the slip controller at `slip_rpm`.
fn params(slip_rpm: f64) -> DrivelineParams {
    let mut p = DrivelineParams::default();
    p.controller.slip_rpm = slip_rpm;
    p
}

fn run(p: &DrivelineParams, s: &Scenario) -> (Instance, InstanceResult) {
    let inst = Instance::prepare(p, s).expect("prepares");
    let r = cpu::run_instance::<f64>(&inst, DT, |_| {});
    assert_eq!(r.status, InstanceStatus::Completed, "{s:?}");
    (inst, r)
}

fn steady(p: &DrivelineParams, torque_nm: f64, settle_s: f64) -> WindowMetrics {
    let mut p = p.clone();
    p.operating.torque = torque_nm;
    let s = SteadySettings {
        settle_s,
        // A tip-in starts at the equilibrium; the steady run it is compared with must too (the
        // steady default has been the periodic orbit since 2026-12-24).
        start: sweep::model::periodic_start::Start::Equilibrium,
        ..Default::default()
    };
    let (_, r) = run(&p, &Scenario::Steady(s));
    r.windows[0].clone().expect("steady window")
}

fn tip_in(p: &DrivelineParams, s: TipInSettings) -> (Instance, InstanceResult, TipInMetrics) {
    let (inst, r) = run(p, &Scenario::TipIn(s));
    let m = TipInMetrics::of(&inst, &r).expect("a tip-in");
    (inst, r, m)
}

/// The revolution period at the default 1250 rpm, s.
const REV_S: f64 = 60.0 / 1250.0;

/// Before the step the run is `steady` at the start torque: the same equilibrium, plant and
/// settling (4 s), measured over the 40 revolutions that end before the step (steady: the 40 from
/// the first boundary after 4 s). The windows may differ by the one revolution the boundaries
/// put on either side, whose per-revolution means differ from the window's by the slow drift the
/// steady window still has (≈ 0.01 rpm, 0.01 N m per revolution here), so the tolerances are a few
/// times that, not rounding.
#[test]
fn before_its_step_a_tip_in_is_steady_at_the_start_torque() {
    for slip in [0.0, 40.0] {
        let p = params(slip);
        let s = TipInSettings {
            step_s: 4.0 + 40.5 * REV_S,
            window_s: 40.5 * REV_S,
            after_s: 0.5,
            ..Default::default()
        };
        let (_, _, m) = tip_in(&p, s);
        let b = m.before.expect("before window");
        let st = steady(&p, p.operating.torque, 4.0);
        eprintln!(
            "slip {slip}: before {} revs vs steady {}: ΔF {:.2e}, ΔN {:.2e}, Δslip {:.2e} rpm, ΔT {:.2e} N m, Δn {:.2e} rpm",
            b.revolutions,
            st.revolutions,
            b.fuel_index - st.fuel_index,
            b.nvh_index / st.nvh_index - 1.0,
            b.slip_mean_rpm - st.slip_mean_rpm,
            b.engine_torque_mean - st.engine_torque_mean,
            b.mean_speed_rpm - st.mean_speed_rpm
        );
        assert!(b.revolutions.abs_diff(st.revolutions) <= 1);
        assert!((b.fuel_index - st.fuel_index).abs() <= 1e-5);
        assert!((b.nvh_index / st.nvh_index - 1.0).abs() <= 2e-3);
        assert!((b.slip_mean_rpm - st.slip_mean_rpm).abs() <= 0.02);
        assert!((b.engine_torque_mean - st.engine_torque_mean).abs() <= 0.05);
        assert!((b.mean_speed_rpm - st.mean_speed_rpm).abs() <= 0.02);
    }
}

/// Long after the step the per-revolution means are `steady`'s at `to_torque_nm`. The steady run
/// settles from the pulsation-free equilibrium at that torque, the tip-in from the old operating
/// point; both approach the same periodic state, but the governor's integrator has a slow mode
/// (seconds): 3 s after the step the two still differ by 0.36 N m and 0.3 rpm, after 15 s (both
/// runs) by 0.05–0.07 N m and < 0.01 rpm (measured, CPU f64, slips 0 and 40 rpm). Hence 15 s and
/// tolerances of about twice the measured differences.
#[test]
fn long_after_its_step_a_tip_in_is_steady_at_the_new_torque() {
    for slip in [0.0, 40.0] {
        let p = params(slip);
        let s = TipInSettings {
            after_s: 15.0,
            window_s: 40.0 * REV_S,
            ..Default::default()
        };
        let to = s.to_torque_nm;
        let (_, _, m) = tip_in(&p, s);
        let a = m.after.expect("after window");
        let st = steady(&p, to, 15.0);
        eprintln!(
            "slip {slip}: after vs steady at {to} N m: ΔF {:.2e}, ΔN {:.2e}, Δslip {:.2e} rpm, ΔT {:.2e} N m, Δn {:.2e} rpm",
            a.fuel_index - st.fuel_index,
            a.nvh_index / st.nvh_index - 1.0,
            a.slip_mean_rpm - st.slip_mean_rpm,
            a.engine_torque_mean - st.engine_torque_mean,
            a.mean_speed_rpm - st.mean_speed_rpm
        );
        assert!((a.engine_torque_mean - st.engine_torque_mean).abs() <= 0.15);
        assert!((a.mean_speed_rpm - st.mean_speed_rpm).abs() <= 0.03);
        assert!((a.slip_mean_rpm - st.slip_mean_rpm).abs() <= 0.01);
        assert!((a.fuel_index - st.fuel_index).abs() <= 2e-5);
        assert!((a.nvh_index / st.nvh_index - 1.0).abs() <= 2e-3);
        // And the new torque is the one asked for (the pulsation shifts the mean by ≈ 0.2 N m).
        assert!(
            (a.engine_torque_mean - to).abs() <= 1.0,
            "{}",
            a.engine_torque_mean
        );
    }
}

/// "At constant speed": through the step every revolution's mean engine speed stays within 10 rpm
/// (0.8 %) of the reference. The feedforward gives the engine the new torque as the load rises;
/// what remains is the driveline's own transient (the damper winds up by ΔT/k, the shuffle mode
/// rings), a few rpm. Without the feedforward the governor alone (PI on a doubly lagged speed)
/// lets the speed sag by far more — checked here too, so that the band means something.
#[test]
fn through_the_step_the_mean_engine_speed_stays_at_the_reference() {
    for slip in [0.0, 40.0] {
        let p = params(slip);
        let (inst, _, m) = tip_in(&p, TipInSettings::default());
        eprintln!(
            "slip {slip}: max |n̄_r − n_ref| {:.2} rpm over {} transient revolutions",
            m.speed_dev_max_rpm, m.transient_revolutions
        );
        assert!(m.transient_revolutions > 50);
        assert!(m.speed_dev_max_rpm <= 10.0, "{m:?}");
        assert!(
            m.speed_dev_max_rpm > 0.1,
            "the step must move something: {m:?}"
        );
        let mut bare = inst.clone();
        bare.plant.load_step.d_torque = 0.0;
        let r = cpu::run_instance::<f64>(&bare, DT, |_| {});
        let b = TipInMetrics::of(&bare, &r).unwrap();
        eprintln!(
            "slip {slip}: without feedforward {:.2} rpm",
            b.speed_dev_max_rpm
        );
        assert!(b.speed_dev_max_rpm > 2.0 * m.speed_dev_max_rpm, "{b:?}");
    }
}

/// A locked clutch (s_req = 0, no slip control) stays stuck in every revolution through the tip-in:
/// the clutch slip ω_p − ω_c is zero throughout. The recorded slip ω_p − ω_t is then the damper's
/// twist rate, whose per-revolution mean is the change of the twist over the revolution: the
/// damper winds up by ΔT/k₁ while the torque rises, at ≈ (ΔT/k₁)/rise time on average, and it
/// averages out once the transient is over. The peak overshoots that average (the driveline
/// rings: measured 1.5× on the defaults), so the check is on its order: within [0.5, 2.5]×.
#[test]
fn a_locked_clutch_does_not_slip_through_a_tip_in() {
    let p = params(0.0);
    let s = TipInSettings::default();
    let (_, r, m) = tip_in(&p, s.clone());
    for (k, w) in r.windows.iter().enumerate() {
        if let Some(w) = w {
            assert_eq!(w.stick_fraction, 1.0, "window {k} slipped");
        }
    }
    assert_eq!(m.stick_fraction_max, 1.0);
    let dt_nm = s.to_torque_nm - p.operating.torque;
    let wind_up_rpm = dt_nm / p.damper.k1_nm_per_deg * std::f64::consts::PI / 180.0 / s.rise_s
        * sweep::units::RAD_S_TO_RPM;
    eprintln!(
        "locked: peak ω_p − ω_t {:.3} rpm (wind-up estimate {:.3}), after {:.4}",
        m.slip_err_peak_rpm,
        wind_up_rpm,
        m.after.as_ref().unwrap().slip_mean_rpm
    );
    let ratio = m.slip_err_peak_rpm.abs() / wind_up_rpm;
    assert!((0.5..=2.5).contains(&ratio), "{ratio}");
    assert!(m.after.unwrap().slip_mean_rpm.abs() <= 0.01);
    assert!(m.recovery_s.is_some());
}

/// Every tip-in setting outside its bound is refused, naming the key and the bound.
#[test]
fn tip_in_settings_out_of_bounds_name_the_key_and_the_bound() {
    let p = params(0.0);
    let cases = [
        (
            TipInSettings {
                rise_s: 0.0,
                ..Default::default()
            },
            "tip_in.rise_s = 0 is outside [0.001, 60]",
        ),
        (
            TipInSettings {
                step_s: f64::NAN,
                ..Default::default()
            },
            "tip_in.step_s = NaN is outside [0.1, 600]",
        ),
        (
            TipInSettings {
                window_s: 6.0,
                ..Default::default()
            },
            "tip_in.window_s = 6 must not exceed tip_in.step_s = 5",
        ),
        (
            TipInSettings {
                to_torque_nm: 400.0,
                ..Default::default()
            },
            "tip_in.to_torque_nm = 400 N m at 1250 rpm",
        ),
    ];
    for (s, want) in cases {
        let e = Instance::prepare(&p, &Scenario::TipIn(s))
            .unwrap_err()
            .to_string();
        assert!(e.contains(want), "{e}");
    }
}

/// The device runs the tip-in (its load step and its time windows) as the CPU does. Tolerances as
/// in gpu_vs_cpu's ramp windows (f32 against f64 over the same revolutions: F 1e-4, ln N 0.01, slip
/// 0.05 rpm), and for the transient metrics: the per-revolution slip error and speed to 0.05 rpm
/// (f32 resolves 1250 rpm to 1e-4 rpm; the sums over a revolution of ~500 steps lose ~1e-3), the
/// recovery time to one bin (a revolution whose error lies within f32 noise of 0.5 rpm may fall on
/// either side). A revolution ending within f32 resolution of a window edge could fall on either
/// side; the step times here are not near a boundary, and the test requires the same revolutions.
#[test]
fn tip_in_windows_match_the_cpu_reference() {
    let Some(mut ctx) = crate::gpu_vs_cpu::context() else {
        return;
    };
    let mut insts = Vec::new();
    for slip in [0.0, 20.0, 50.0] {
        for (to, rise) in [(175.0, 0.1), (110.0, 0.3)] {
            let s = TipInSettings {
                to_torque_nm: to,
                rise_s: rise,
                step_s: 2.0,
                after_s: 1.5,
                window_s: 0.5,
            };
            insts.push(Instance::prepare(&params(slip), &Scenario::TipIn(s)).expect("prepares"));
        }
    }
    let (g, _) = gpu::run(&mut ctx, &insts, DT).expect("GPU run");
    let c = cpu::run_all::<f64>(&insts, DT);
    let mut worst = [0.0f64; 4];
    for (k, ((inst, a), b)) in insts.iter().zip(&g).zip(&c).enumerate() {
        assert_eq!(a.status, InstanceStatus::Completed, "instance {k}");
        assert_eq!(a.steps, b.steps, "instance {k}");
        let revs = |r: &InstanceResult| -> Vec<u32> {
            r.windows
                .iter()
                .map(|w| w.as_ref().map_or(0, |w| w.revolutions))
                .collect()
        };
        assert_eq!(
            revs(a),
            revs(b),
            "instance {k}: the same revolutions in the same windows"
        );
        for (w, (x, y)) in a.windows.iter().zip(&b.windows).enumerate() {
            let (Some(x), Some(y)) = (x, y) else { continue };
            let d = [
                (x.fuel_index - y.fuel_index).abs(),
                (x.nvh_index.ln() - y.nvh_index.ln()).abs(),
                (x.slip_mean_rpm - y.slip_mean_rpm).abs(),
                (x.mean_speed_rpm - y.mean_speed_rpm).abs(),
            ];
            for (m, (dm, tol)) in d.iter().zip([1e-4, 0.01, 0.05, 0.05]).enumerate() {
                worst[m] = worst[m].max(*dm);
                assert!(
                    *dm <= tol,
                    "instance {k} window {w} metric {m}: {dm} > {tol}"
                );
            }
        }
        let (mg, mc) = (
            TipInMetrics::of(inst, a).unwrap(),
            TipInMetrics::of(inst, b).unwrap(),
        );
        assert!(
            (mg.slip_err_peak_rpm - mc.slip_err_peak_rpm).abs() <= 0.05,
            "{mg:?} {mc:?}"
        );
        assert!((mg.speed_dev_max_rpm - mc.speed_dev_max_rpm).abs() <= 0.05);
        assert!((mg.slip_min_rpm - mc.slip_min_rpm).abs() <= 0.05);
        let Schedule::TipIn { bin_s, .. } = inst.schedule else {
            unreachable!()
        };
        match (mg.recovery_s, mc.recovery_s) {
            (Some(x), Some(y)) => assert!((x - y).abs() <= bin_s + 1e-12, "{x} {y}"),
            (x, y) => assert_eq!(x, y, "instance {k}: recovered on one backend only"),
        }
    }
    eprintln!(
        "tip-in windows: GPU−CPU64 max |ΔF| {:.2e}, |Δln N| {:.2e}, |Δslip| {:.2e} rpm, |Δn| {:.2e} rpm",
        worst[0], worst[1], worst[2], worst[3]
    );
}

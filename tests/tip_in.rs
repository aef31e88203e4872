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

/// A grid's `[sweep.tip_in]`: each key within its bound, named with file, line and key; the cross
/// check `window_s ≤ step_s`; an unknown key with the nearest one; the settings of another
/// scenario; and `[objectives]`/`[table]`, which the tip-in's rows do not feed (yet).
#[test]
fn tip_in_grid_settings_are_checked_with_file_line_and_key() {
    use sweep::grid::SweepPlan;
    let grid = |tip_in: &str, extra: &str| {
        format!(
            "[sweep]\nscenario = \"tip_in\"\n[sweep.tip_in]\n{tip_in}\n[axes]\n\"controller.slip_rpm\" = [0, 30]\n{extra}"
        )
    };
    let ok = SweepPlan::parse(&grid("to_torque_nm = 170\nafter_s = 2", ""), "t.toml").unwrap();
    let Scenario::TipIn(s) = &ok.scenario else {
        panic!("{:?}", ok.scenario)
    };
    assert_eq!((s.to_torque_nm, s.after_s, s.step_s), (170.0, 2.0, 5.0));
    assert_eq!(ok.window_bounds().len(), 2, "a `before` and an `after` row");
    let cases = [
        (grid("rise_s = 0", ""), "t.toml:4:10: [sweep.tip_in] rise_s", "[0.001, 60] s"),
        (grid("to_torque_nm = 6000", ""), "t.toml:4:16: [sweep.tip_in] to_torque_nm", "[0, 5000] N m"),
        (grid("step_s = 2\nwindow_s = 3", ""), "t.toml:5:12: [sweep.tip_in]", "must not exceed tip_in.step_s = 2"),
        (grid("after = 2", ""), "t.toml:4:1: [sweep.tip_in]", "did you mean `after_s`"),
        (grid("step_s = \"3\"", ""), "t.toml:4:10: [sweep.tip_in] step_s", "number"),
        (
            grid("", "[objectives]\nminimise = [\"fuel_index\", \"nvh_index\"]\n"),
            "[objectives]",
            "not supported with scenario = \"tip_in\"",
        ),
        (
            grid("", "[table]\nminimise = \"fuel_index\"\n"),
            "[table]",
            "not supported with scenario = \"tip_in\"",
        ),
        (
            "[sweep]\nscenario = \"steady\"\n[sweep.tip_in]\nstep_s = 3\n[axes]\n\"controller.slip_rpm\" = [0]\n".to_string(),
            "t.toml:3:1: [sweep.tip_in]",
            "scenario = \"steady\"",
        ),
        (
            "[sweep]\nscenario = \"tipin\"\n[axes]\n\"controller.slip_rpm\" = [0]\n".to_string(),
            "[sweep] scenario",
            "did you mean `tip_in`",
        ),
    ];
    for (text, at, what) in cases {
        let e = SweepPlan::parse(&text, "t.toml").unwrap_err().to_string();
        assert!(e.contains(at) && e.contains(what), "{text}\n→ {e}");
    }
}

/// A grid's batch of tip-ins at several speeds shares the largest transient bin count
/// (`run::tip_in::share_bins`), so it runs as one device group; each instance's windows and
/// transient metrics still match the CPU reference, to the tolerances of
/// `tip_in_windows_match_the_cpu_reference` above (f32 against f64 over the same revolutions).
#[test]
fn a_tip_in_grid_batch_matches_the_cpu_reference_on_the_device() {
    let Some(mut ctx) = crate::gpu_vs_cpu::context() else {
        return;
    };
    let text = "[sweep]\nscenario = \"tip_in\"\nstep = 1e-4\n[sweep.tip_in]\nto_torque_nm = 170\nstep_s = 2\nafter_s = 1.5\nwindow_s = 0.5\n[base]\n\"operating.torque\" = 140\n[axes]\n\"operating.speed_rpm\" = [1100, 1400]\n\"controller.slip_rpm\" = [0, 30]\n";
    let plan = sweep::grid::SweepPlan::parse(text, "t.toml").unwrap();
    let mut prepared: Vec<_> = (0..plan.len())
        .map(|k| Instance::prepare(&plan.params(k).unwrap(), &plan.scenario))
        .collect();
    let own: Vec<usize> = prepared
        .iter()
        .map(|i| i.as_ref().unwrap().schedule.window_count())
        .collect();
    sweep::run::tip_in::share_bins(&mut prepared);
    let frames = sweep::run::tip_in::frames(&prepared);
    let insts: Vec<Instance> = prepared.into_iter().map(Result::unwrap).collect();
    let most = insts[0].schedule.window_count();
    assert!(own.iter().any(|&n| n < most) && own.iter().all(|&n| n <= most));
    let (g, _) = gpu::run(&mut ctx, &insts, DT).expect("GPU run");
    let c = cpu::run_all::<f64>(&insts, DT);
    for (k, ((a, b), frame)) in g.iter().zip(&c).zip(&frames).enumerate() {
        assert_eq!(a.status, InstanceStatus::Completed, "instance {k}");
        assert_eq!(a.steps, b.steps, "instance {k}");
        // The shared bins beyond the instance's own stay empty on both backends.
        for r in [a, b] {
            assert!(
                r.windows[own[k]..].iter().all(Option::is_none),
                "instance {k}"
            );
        }
        let revs = |r: &InstanceResult| -> Vec<u32> {
            r.windows
                .iter()
                .map(|w| w.as_ref().map_or(0, |w| w.revolutions))
                .collect()
        };
        assert_eq!(revs(a), revs(b), "instance {k}");
        for (x, y) in [0, 1].map(|w| {
            (
                a.windows[w].as_ref().unwrap(),
                b.windows[w].as_ref().unwrap(),
            )
        }) {
            assert!((x.fuel_index - y.fuel_index).abs() <= 1e-4, "instance {k}");
            assert!(
                (x.nvh_index.ln() - y.nvh_index.ln()).abs() <= 0.01,
                "instance {k}"
            );
            assert!(
                (x.slip_mean_rpm - y.slip_mean_rpm).abs() <= 0.05,
                "instance {k}"
            );
        }
        let frame = frame.expect("a tip-in");
        let (mg, mc) = (
            TipInMetrics::of_frame(frame, a),
            TipInMetrics::of_frame(frame, b),
        );
        assert_eq!(mg.transient_revolutions, mc.transient_revolutions);
        assert!(
            (mg.slip_err_peak_rpm - mc.slip_err_peak_rpm).abs() <= 0.05,
            "{mg:?} {mc:?}"
        );
        assert!((mg.speed_dev_max_rpm - mc.speed_dev_max_rpm).abs() <= 0.05);
        assert!((mg.slip_min_rpm - mc.slip_min_rpm).abs() <= 0.05);
        assert_eq!(
            mg.stick_fraction_max == 1.0,
            mc.stick_fraction_max == 1.0,
            "instance {k}"
        );
        match (mg.recovery_s, mc.recovery_s) {
            (Some(x), Some(y)) => assert!((x - y).abs() <= frame.bin_s + 1e-12, "{x} {y}"),
            (x, y) => assert_eq!(x, y, "instance {k}: recovered on one backend only"),
        }
    }
}

/// `sweep run grids/tip-in.toml --backend cpu` end to end: two rows (`before`, `after`) per
/// instance with the transient columns; the 1000 rpm instances, whose 170 N m is beyond full load
/// (160 N m), infeasible with the reason and empty metrics (the run exits 2: finished, with
/// instances that did not complete); and the physics: the locked clutch sticks in every
/// revolution, the 30 rpm setpoint never locks in and keeps a larger minimum slip than the locked
/// clutch (whose per-revolution slip is only the damper's wind-up, ≈ −2 rpm), and the mean engine
/// torque is the start equilibrium's before the step and has moved by the step after it. The
/// `after` window starts 2 s after the step, while the governor's PI still corrects the residual
/// (the pulsation's shift of the mean torque; docs/model.md §4): measured 28.9–29.3 N m of the
/// 30 N m step, so the check is 95 % of it, not the equality a long `after_s` gives.
#[test]
fn the_shipped_tip_in_grid_runs_end_to_end() {
    use crate::cases::{col, csv_rows, s, scratch_dir, sweep, text};
    let out = scratch_dir("tip_in", "grid").join("run");
    let o = sweep(&[
        "run",
        "grids/tip-in.toml",
        "--out",
        s(&out),
        "--backend",
        "cpu",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let (h, rows) = csv_rows(&out.join("metrics.csv"));
    assert_eq!(rows.len(), 12, "6 instances × 2 windows");
    for c in sweep::results::schema::TIP_IN_COLUMNS {
        col(&h, c.name);
    }
    let cell = |r: &Vec<String>, name: &str| r[col(&h, name)].clone();
    let num = |r: &Vec<String>, name: &str| -> f64 {
        cell(r, name)
            .parse()
            .unwrap_or_else(|_| panic!("{name} = `{}`", cell(r, name)))
    };
    let mut slip_min = std::collections::BTreeMap::new();
    let mut torque_before = std::collections::BTreeMap::new();
    for r in &rows {
        let (n, slip, w) = (
            num(r, "operating.speed_rpm"),
            num(r, "controller.slip_rpm"),
            cell(r, "window"),
        );
        if n == 1000.0 {
            assert_eq!(cell(r, "status"), "infeasible");
            assert_eq!(cell(r, "fuel_index"), "");
            assert_eq!(cell(r, "slip_min_rpm"), "");
            continue;
        }
        assert_eq!(cell(r, "status"), "completed", "{r:?}");
        let torque = num(r, "engine_torque_mean");
        if w == "0" {
            assert!((torque - 140.0).abs() <= 0.5, "{r:?}");
            torque_before.insert((n as u32, slip as u32), torque);
        } else {
            let moved = torque - torque_before[&(n as u32, slip as u32)];
            assert!(
                (0.95 * 30.0..=30.5).contains(&moved),
                "{n} rpm: {moved} N m"
            );
        }
        if slip == 0.0 {
            assert_eq!(num(r, "stick_fraction"), 1.0, "{r:?}");
            assert_eq!(num(r, "stick_fraction_max"), 1.0, "{r:?}");
        } else {
            assert!(num(r, "stick_fraction_max") < 1.0, "{r:?}");
        }
        assert_eq!(cell(r, "recovered"), "true", "{r:?}");
        slip_min.insert((n as u32, slip as u32), num(r, "slip_min_rpm"));
    }
    for n in [1250, 1500] {
        let (locked, slipping) = (slip_min[&(n, 0)], slip_min[&(n, 30)]);
        eprintln!("{n} rpm: min slip locked {locked:.3} rpm, 30 rpm setpoint {slipping:.3} rpm");
        assert!(
            locked.abs() <= 5.0 && slipping >= 20.0 + locked,
            "{n} rpm: {locked} {slipping}"
        );
    }
    // metrics.parquet follows the declarations: the CSV's columns, the transient ones typed as
    // declared (floats, `recovered` a boolean), one row per CSV row.
    let (columns, declared, prows) = crate::results::read_parquet(&out);
    let names: Vec<&String> = columns.iter().map(|(n, _)| n).collect();
    assert_eq!(names, h.iter().collect::<Vec<_>>());
    assert_eq!(prows.len(), rows.len());
    for c in sweep::results::schema::TIP_IN_COLUMNS {
        let (_, t) = columns.iter().find(|(n, _)| n == c.name).unwrap();
        let d = declared.iter().find(|d| d["name"] == c.name).unwrap();
        assert_eq!(d["unit"], c.unit, "{}", c.name);
        let kind = if c.name == "recovered" {
            "bool"
        } else {
            "float"
        };
        assert_eq!(*t, crate::results::parquet_type_of(kind), "{}", c.name);
    }
    let m = crate::cases::json(&out.join("manifest.json"));
    let problems = m["problems"].to_string();
    assert!(
        problems.contains("tip_in.to_torque_nm = 170 N m at 1000 rpm"),
        "{problems}"
    );
}

/// Sharing a batch's bins (`run::tip_in::share_bins`, what `sweep run` does with a tip-in grid's
/// batch): padding a slow instance's bins to a fast one's changes neither its windows' metrics nor
/// its transient metrics, on the CPU reference: the extra bins stay empty.
#[test]
fn shared_bins_leave_each_tip_in_as_it_was() {
    use sweep::error::SetupError;
    use sweep::run::tip_in::{frames, share_bins};
    let at = |speed_rpm: f64| {
        let mut p = params(20.0);
        p.operating.speed_rpm = speed_rpm;
        let s = TipInSettings {
            // Within full load at 1000 rpm (160 N m).
            to_torque_nm: 158.0,
            step_s: 1.0,
            after_s: 0.5,
            window_s: 0.3,
            ..Default::default()
        };
        Instance::prepare(&p, &Scenario::TipIn(s)).expect("prepares")
    };
    let (slow, fast) = (at(1000.0), at(1600.0));
    let count = |i: &Instance| i.schedule.window_count();
    assert!(count(&fast) > count(&slow));
    let mut batch = vec![
        Ok(slow.clone()),
        Err(SetupError::Settings("not prepared".into())),
        Ok(fast.clone()),
    ];
    share_bins(&mut batch);
    let padded = batch[0].as_ref().unwrap();
    assert_eq!(count(padded), count(&fast));
    let alone = cpu::run_instance::<f64>(&slow, DT, |_| {});
    let shared = cpu::run_instance::<f64>(padded, DT, |_| {});
    assert_eq!(alone.windows[..], shared.windows[..count(&slow)]);
    assert!(shared.windows[count(&slow)..].iter().all(Option::is_none));
    let f = frames(&batch);
    assert!(f[1].is_none());
    assert_eq!(
        TipInMetrics::of(&slow, &alone).unwrap(),
        TipInMetrics::of_frame(f[0].expect("a tip-in"), &shared)
    );
}

/// The closed loop's tip-in replays start their `after` window at 2/σ after the step, σ the slowest
/// decay rate of the governor–vehicle mode `J_v ë + K_P ė + K_I e = 0`
/// (`decide::closed_loop_tip_in::after_s`, docs/model.md §4), checked against the hand-computed
/// answer for the defaults and for the overdamped and integral-free cases: `J_v = (m r_w² + 2 J_w)/i²
/// = (1500 · 0.31² + 2 · 0.9)/2.749² = 19.313 kg m²`; underdamped (5² < 4 · 19.313 · 1.5),
/// `σ = K_P/(2 J_v)`, 2/σ = 4 J_v/K_P = 15.45 s; K_P = 25 is overdamped, `σ = (K_P − √(K_P² −
/// 4 J_v K_I))/(2 J_v)`, 2/σ = 31.7 s (a stiffer P term slows the integral's recovery); K_I = 0 leaves
/// `σ = K_P/J_v`, 2/σ = 7.73 s; a fast mode is held at the tip-in's default 3 s.
/// (Lightening the vehicle alone does not give one: below `J_v = K_P²/(4 K_I)` the mode is
/// overdamped and its slow root, ≈ K_I/K_P, stays.)
#[test]
fn the_closed_loop_replays_wait_two_decay_times_of_the_governor_vehicle_mode() {
    use sweep::decide::closed_loop_tip_in::after_s;
    let p = DrivelineParams::default();
    let j = (1500.0 * 0.31f64.powi(2) + 2.0 * 0.9) / 2.749f64.powi(2);
    assert!(
        (after_s(&p) - 4.0 * j / 5.0).abs() < 1e-9,
        "{}",
        after_s(&p)
    );
    assert!((after_s(&p) - 15.45).abs() < 0.01);
    let mut stiff = p.clone();
    stiff.governor.kp = 25.0;
    let sigma = (25.0 - (625.0 - 4.0 * j * 1.5f64).sqrt()) / (2.0 * j);
    assert!((after_s(&stiff) - 2.0 / sigma).abs() < 1e-9);
    assert!((after_s(&stiff) - 31.7).abs() < 0.1, "{}", after_s(&stiff));
    let mut p_only = p.clone();
    p_only.governor.ki = 0.0;
    assert!((after_s(&p_only) - 2.0 * j / 5.0).abs() < 1e-9);
    // A light vehicle under a P-only governor: 2 J_v/K_P = 0.6 s, held at 3 s.
    let mut light = p_only.clone();
    light.vehicle.mass = 100.0;
    assert_eq!(after_s(&light), TipInSettings::default().after_s);
}

//! The behaviours the model must show (docs/model.md §10; issue 2 "What it must show").
//! Every tolerance below is stated with its reason.

use sweep::integrate::cpu;
use sweep::integrate::step_size::{choose_step, spectral_radius};
use sweep::integrate::tableau::{rk4_step, Rk4Work};
use sweep::metrics::InstanceStatus;
use sweep::model::converter::{characteristic, coupling_point, Converter};
use sweep::model::params::{ControlLaw, DrivelineParams, FrictionLaw};
use sweep::model::plant::Modes;
use sweep::scenario::{Instance, Scenario, SteadySettings};
use sweep::tools::jig::{run_jig, JigSettings};

use crate::cases::{ramp, run_steady, steady_1250, steady_instance, steady_window};

// 1. Converter characteristic -----------------------------------------------------------------

#[test]
fn converter_characteristic_matches_the_data_sheet() {
    let conv = Converter::from_params(&DrivelineParams::default().converter);
    let pts = characteristic(&conv, 1000.0, &[0.0, 0.5, 0.8, 0.95]);
    let stall = pts[0].expect("stall steady state");
    // docs/model.md §8: stall torque ratio ≈ 2.00, capacity factor ≈ 144 rpm/√(N m).
    assert!(
        (stall.torque_ratio - 2.00).abs() <= 0.05,
        "stall TR {}",
        stall.torque_ratio
    );
    assert!(
        (stall.capacity_factor / 144.0 - 1.0).abs() <= 0.04,
        "stall K {}",
        stall.capacity_factor
    );
    assert!(!stall.stator_free);
    // Torque ratio falls monotonically towards 1, efficiency rises in the multiplication range.
    let tr: Vec<f64> = pts.iter().map(|p| p.unwrap().torque_ratio).collect();
    assert!(tr.windows(2).all(|w| w[1] < w[0] + 1e-12), "{tr:?}");
    // Coupling: the stator reaction changes sign near speed ratio 0.89; above it the stator
    // freewheels and the torque ratio is exactly 1 (a free stator carries no torque).
    let sr_c = coupling_point(&conv, 1000.0).expect("a coupling point");
    assert!((sr_c - 0.90).abs() <= 0.03, "coupling at {sr_c}");
    let above = pts[3].unwrap();
    assert!(above.stator_free, "stator free at SR 0.95");
    assert!(
        (above.torque_ratio - 1.0).abs() < 1e-9,
        "TR above coupling {}",
        above.torque_ratio
    );
}

#[test]
fn characteristic_is_independent_of_pump_speed() {
    // Hrovat–Tobler is homogeneous: torques scale with speed², so TR and K do not depend on n_p.
    let conv = Converter::from_params(&DrivelineParams::default().converter);
    let a = characteristic(&conv, 1000.0, &[0.3])[0].unwrap();
    let b = characteristic(&conv, 2500.0, &[0.3])[0].unwrap();
    assert!((a.torque_ratio - b.torque_ratio).abs() < 1e-9);
    assert!((a.capacity_factor - b.capacity_factor).abs() < 1e-6);
}

// 2. Energy law ----------------------------------------------------------------------------------

#[test]
fn converter_energy_law_holds_over_a_transient() {
    // Σ T_ext·ω = d/dt(½ xᵀMx) + |Q|·P_L (docs/model.md §2.2), booked with the RK4 stage weights.
    // The run crosses the 0 → 100 N m step, multiplication, and the stator freeing at coupling.
    let s = JigSettings {
        end_s: 30.0,
        ..Default::default()
    };
    let run = run_jig(&DrivelineParams::default().converter, &s, (4.0, 30.0));
    let e = run.energy;
    assert!(e.work_in > 1e4, "the interval does work: {e:?}");
    assert!(e.dissipated > 0.0 && e.delta_coenergy > 0.0);
    // RK4's local energy error is O(dt⁵) per step; 1e-6 is the bound.
    assert!(
        e.relative_residual() < 1e-6,
        "residual {:e}: {e:?}",
        e.relative_residual()
    );
}

// 3. Jig behaviours --------------------------------------------------------------------------------

#[test]
fn jig_shows_multiplication_coupling_and_reverse_flow() {
    let s = JigSettings::default();
    let run = run_jig(&DrivelineParams::default().converter, &s, (0.0, 0.0));
    let at = |t: f64| run.samples.iter().find(|x| x.t_s >= t).copied().unwrap();
    // Multiplication just after the step: turbine torque above pump torque, stator held.
    let early = at(6.0);
    assert!(early.torque_ratio() > 1.5, "TR {}", early.torque_ratio());
    assert!(!early.stator_free && early.stator_clutch_torque > 10.0);
    // Coupling late in the 100 N m phase: stator free, no stator clutch torque, TR → 1.
    for t in [25.0, 30.0, 34.0] {
        let c = at(t);
        assert!(c.stator_free, "stator free at {t} s");
        assert_eq!(c.stator_clutch_torque, 0.0);
        assert!(c.tau[2].abs() < 0.05, "stator torque {} at {t} s", c.tau[2]);
        assert!(
            (c.torque_ratio() - 1.0).abs() < 1e-3,
            "TR {} at {t} s",
            c.torque_ratio()
        );
    }
    // Overrun (input −20 N m from 60 s): the turbine drives the pump, the flow reverses.
    let overrun: Vec<_> = run
        .samples
        .iter()
        .filter(|x| x.t_s > 60.0 && x.t_s < 85.0 && x.w_turbine > x.w_pump && x.w_pump > 0.0)
        .collect();
    assert!(!overrun.is_empty(), "an overrun phase with 0 < ω_p < ω_t");
    assert!(
        overrun.iter().any(|x| x.flow < 0.0),
        "reverse flow in overrun"
    );
    assert!(
        overrun
            .iter()
            .filter(|x| x.flow < 0.0)
            .all(|x| x.tau[0] > 0.0),
        "the fluid drives the pump in overrun"
    );
    // While driven (input > 0, after the first second of each phase), the turbine stays below the pump.
    for x in run
        .samples
        .iter()
        .filter(|x| x.input_torque > 0.0 && x.t_s > 5.5 && !(85.0..87.0).contains(&x.t_s))
    {
        assert!(
            x.w_turbine < x.w_pump,
            "turbine {} ≥ pump {} at {} s",
            x.w_turbine,
            x.w_pump,
            x.t_s
        );
    }
}

// 4. Clutch open / partial / full ---------------------------------------------------------------

fn fixed_command(u: f64, torque: f64) -> DrivelineParams {
    let mut p = DrivelineParams::default();
    p.controller.law = ControlLaw::Fixed;
    p.controller.command = u;
    p.operating.torque = torque;
    p
}

#[test]
fn open_clutch_sends_all_torque_through_the_converter() {
    // 40 N m: at 1250 rpm the open converter can absorb at most (1250/144)² ≈ 75 N m.
    let w = steady_window(&fixed_command(0.0, 40.0), 1e-4);
    assert_eq!(
        w.lockup_torque_mean, 0.0,
        "no torque through an open clutch"
    );
    assert_eq!(w.stick_fraction, 0.0);
    // All the mean engine torque goes into the pump (to the accuracy of the window's mean).
    assert!(
        (w.pump_torque_mean / w.engine_torque_mean - 1.0).abs() < 0.01,
        "{w:?}"
    );
    assert!(
        w.slip_mean_rpm > 50.0,
        "an open converter slips: {}",
        w.slip_mean_rpm
    );
}

#[test]
fn partially_applied_clutch_splits_torque_and_damps_pulses() {
    let locked = steady_window(&steady_1250(0.0), 1e-4);
    // u = 0.3 carries at most 120 N m of the 150: the clutch slips and the converter takes the rest.
    let part = steady_window(&fixed_command(0.3, 150.0), 1e-4);
    assert!(
        part.lockup_torque_mean > 100.0 && part.lockup_torque_mean < 120.0 + 1e-9,
        "{part:?}"
    );
    assert!(
        part.pump_torque_mean > 20.0,
        "converter share {}",
        part.pump_torque_mean
    );
    assert!(part.slip_mean_rpm > 5.0);
    assert!(
        part.nvh_index < locked.nvh_index,
        "slip damps: N {} vs locked {}",
        part.nvh_index,
        locked.nvh_index
    );
    assert!(part.isolation_rim_db > locked.isolation_rim_db);
}

#[test]
fn fully_applied_clutch_locks_the_converter() {
    let w = steady_window(&steady_1250(0.0), 1e-4);
    assert_eq!(
        w.stick_fraction, 1.0,
        "never slips: the joint torque stays within capacity"
    );
    assert!(
        w.slip_mean_rpm.abs() < 0.05,
        "mean slip {}",
        w.slip_mean_rpm
    );
    assert!(
        w.pump_torque_mean.abs() < 0.05 * w.engine_torque_mean,
        "pump torque {}",
        w.pump_torque_mean
    );
    assert!((w.fuel_index - 1.0).abs() < 5e-3, "F {}", w.fuel_index);
}

#[test]
fn stick_mode_agrees_with_the_bare_tanh_law_at_a_fixed_command() {
    // The bare law is stiff (|λ| ≈ 6.7e5 s⁻¹): integrate it at 2e-6 s; Karnopp at 1e-5 s (converged in dt).
    let mut bare = fixed_command(0.36, 150.0);
    bare.clutch.friction_law = FrictionLaw::Tanh;
    let a = steady_window(&fixed_command(0.36, 150.0), 1e-5);
    let b = steady_window(&bare, 2e-6);
    // The two regularisations of Coulomb friction differ in the micro-slip of a "stuck" tanh clutch
    // (≤ 1 rpm), which shifts the mean slip by ~0.3 rpm and so F by ~2e-4; the vibration metrics agree.
    assert!(
        (a.fuel_index - b.fuel_index).abs() < 5e-4,
        "F {} vs {}",
        a.fuel_index,
        b.fuel_index
    );
    assert!(
        (a.nvh_index / b.nvh_index - 1.0).abs() < 0.01,
        "N {} vs {}",
        a.nvh_index,
        b.nvh_index
    );
    for (x, y) in [
        (a.level_rim_db, b.level_rim_db),
        (a.level_diff_db, b.level_diff_db),
    ] {
        assert!((x - y).abs() < 0.1, "level {x} vs {y}");
    }
}

// 5. Slip control ----------------------------------------------------------------------------------

#[test]
fn slip_controller_holds_each_setpoint_within_half_an_rpm() {
    let mut report = Vec::new();
    for s in [1.0, 5.0, 10.0, 20.0, 40.0, 60.0] {
        let w = steady_window(&steady_1250(s), 1e-4);
        report.push((s, w.slip_err_max_rpm));
        assert!(
            w.slip_err_max_rpm < 0.5,
            "setpoint {s}: per-revolution error up to {} rpm",
            w.slip_err_max_rpm
        );
        assert!(
            (w.slip_mean_rpm - s).abs() < 0.1,
            "setpoint {s}: mean slip {}",
            w.slip_mean_rpm
        );
    }
    eprintln!("max per-revolution slip error (setpoint rpm, error rpm): {report:?}");
}

#[test]
fn per_revolution_slip_error_does_not_depend_on_the_step() {
    // docs/model.md §5, §7: a revolution closes where θ reaches k·2π within its step (RK4's
    // continuous extension). Closed at the end of the crossing step instead (before this change),
    // the per-revolution error at 10 rpm was 0.142 / 0.057 / 0.031 rpm at dt = 1e-4 / 5e-5 /
    // 2.5e-5 s: 0.11 rpm of it came from the step. Measured now: 0.0015 / 0.0016 / 0.0016 rpm.
    let errs: Vec<f64> = [1e-4, 5e-5, 2.5e-5]
        .iter()
        .map(|&dt| steady_window(&steady_1250(10.0), dt).slip_err_max_rpm)
        .collect();
    eprintln!("max per-revolution slip error at dt = 1e-4, 5e-5, 2.5e-5 s: {errs:?} rpm");
    let spread = errs.iter().cloned().fold(f64::MIN, f64::max)
        - errs.iter().cloned().fold(f64::MAX, f64::min);
    // 0.005 rpm: 1/20 of the 0.11 rpm the step boundary used to add, 1/100 of the 0.5 rpm band.
    assert!(spread < 5e-3, "the error still moves with dt: {errs:?}");
    assert!(errs.iter().all(|&e| e < 0.01), "{errs:?}");
}

/// The steady window with the settings before 2026-12-24 (4 s from the equilibrium): the path the
/// convergence-order test below was measured on. (From today's default, the periodic start with a
/// 2 s settle, F at 10 rpm is within 2.1e-8 of its 1.25e-5 s value at every step from 2e-4 s, a
/// residual that no longer falls with dt, so an observed order means nothing there.)
fn old_default_window(
    p: &sweep::model::params::DrivelineParams,
    dt: f64,
) -> sweep::metrics::WindowMetrics {
    let settings = sweep::scenario::SteadySettings::before_orbit_default();
    let inst = sweep::scenario::Instance::prepare(p, &sweep::scenario::Scenario::Steady(settings))
        .expect("equilibrium");
    let r = sweep::integrate::cpu::run_instance::<f64>(&inst, dt, |_| {});
    assert_eq!(r.status.label(), "completed", "{:?}", r.status);
    r.windows[0].clone().expect("the window was filled")
}

#[test]
fn fuel_index_on_a_slipping_clutch_converges_without_first_order_bias() {
    // docs/model.md §7: with stick/slip switches taken at step boundaries F carried a first-order
    // bias, 1.8e-4 at dt = 1e-4 s at 10 rpm (F = 1.01037 / 1.01028 / 1.01023 at 1e-4 / 5e-5 /
    // 2.5e-5, converging towards 1.01018). Located within the step, F is measured (10 rpm) as
    // 1.0101859 / 1.01018530 / 1.01018522 / 1.01018518 / 1.01018518 at dt = 2e-4 … 1.25e-5 s.
    let dts = [2e-4, 1e-4, 5e-5, 2.5e-5, 1.25e-5];
    for slip in [10.0, 30.0] {
        let f: Vec<f64> = dts
            .iter()
            .map(|&dt| old_default_window(&steady_1250(slip), dt).fuel_index)
            .collect();
        let reference = f[4];
        let errors: Vec<f64> = f[..4].iter().map(|v| (v - reference).abs()).collect();
        let orders: Vec<f64> = errors.windows(2).map(|e| (e[0] / e[1]).log2()).collect();
        eprintln!("{slip} rpm: F {f:?}, |F − F(1.25e-5)| {errors:?}, observed orders {orders:?}");
        // 1e-6: a hundredth of MODEL 7's ΔF ≤ 1e-4, which the first-order bias broke at 1e-4 s.
        assert!(
            errors.iter().all(|&e| e < 1e-6),
            "{slip} rpm: F moves with dt: {errors:?}"
        );
        // From 2e-4 to 1e-4 s the error falls at least 4× (order ≥ 2; measured 2.2–2.7: below
        // 1e-7 the window's two boundary steps, split in proportion to time, O(dt²), dominate).
        assert!(
            errors[0] > 4.0 * errors[1],
            "{slip} rpm: order below 2 from 2e-4 to 1e-4 s: {errors:?}"
        );
    }
}

#[test]
fn fuel_index_on_a_slipping_clutch_converges_at_third_order() {
    // With the window's two end steps split at the revolution boundary in proportion to time, F
    // converges at order ≈ 2 only: |F − F(1.25e-5)| = 7.5e-7 / 1.2e-7 / 4.2e-8 / 3.9e-9 (10 rpm) at
    // dt = 2e-4 / 1e-4 / 5e-5 / 2.5e-5 s. With the boundary located (the sub-step ends on it),
    // measured 6.8e-8 / 8e-12 / 3.7e-11 / 1.2e-10 (10 rpm) and 8.8e-8 / 2.4e-9 / 2.1e-10 / 6.0e-11
    // (30 rpm): from 5e-5 s down at a floor of ~1e-10 that no longer falls with dt.
    let dts = [2e-4, 1e-4, 5e-5, 2.5e-5, 1.25e-5];
    for slip in [10.0, 30.0] {
        let f: Vec<f64> = dts
            .iter()
            .map(|&dt| steady_window(&steady_1250(slip), dt).fuel_index)
            .collect();
        let reference = f[4];
        let errors: Vec<f64> = f[..4].iter().map(|v| (v - reference).abs()).collect();
        eprintln!("{slip} rpm: F {f:?}, |F − F(1.25e-5)| {errors:?}");
        // Order ≥ 3 from 2e-4 s down to the floor: every error at most the one at 2e-4 s scaled by
        // (dt/2e-4)³, or the floor. 1e-9: 5× the largest difference measured at dt ≤ 5e-5 s with
        // the boundary located (2.1e-10), 1e-5 of MODEL 7's ΔF. Main fails this at 1e-4 s
        // (1.2e-7 > 7.5e-7/8 at 10 rpm; 3.0e-8 > 1.4e-7/8 at 30 rpm).
        const FLOOR: f64 = 1e-9;
        for (k, &e) in errors.iter().enumerate().skip(1) {
            let third_order = errors[0] * (dts[k] / dts[0]).powi(3);
            assert!(
                e <= third_order.max(FLOOR),
                "{slip} rpm: order below 3 at dt = {}: {errors:?}",
                dts[k]
            );
        }
    }
}

#[test]
fn located_switches_cost_few_extra_iterations() {
    // A located switch costs the iteration that finds it and one more sub-step (docs/model.md §7).
    // At 10 rpm the clutch sticks and slips once per firing (41.7 Hz at 1250 rpm): ≈ 83 switches
    // a second against 1e4 steps at dt = 1e-4 s, so a few percent more iterations, unless the
    // location chattered (a switch found again and again at the same point).
    let inst = steady_instance(10.0);
    let mut it = cpu::Integration::<f64>::new(&inst, 1e-4);
    let mut weighted = [0.0; sweep::metrics::ig::COUNT];
    let (mut iterations, mut located, mut switches) = (0u64, 0u64, 0u64);
    while it.step < 10_000 {
        let stick = it.modes.stick;
        iterations += 1;
        if it.step(&mut weighted).is_none() {
            located += 1;
        }
        switches += u64::from(it.modes.stick != stick);
    }
    eprintln!(
        "10 rpm, 1 s at dt = 1e-4 s: {iterations} iterations for 10000 steps, {located} switches located, {switches} stick/slip changes"
    );
    assert!(located > 50, "switches were located: {located}");
    assert!(
        iterations < 10_000 + 3 * located.max(200) && iterations < 11_000,
        "{iterations} iterations, {located} located"
    );
}

#[test]
fn slip_controller_holds_the_ramp_from_1050_rpm() {
    let (bounds, r) = ramp(50.0);
    assert_eq!(r.status, InstanceStatus::Completed);
    let mut worst_after = 0.0f64;
    let mut worst_before = 0.0f64;
    for (b, w) in bounds.iter().zip(&r.windows) {
        let w = w
            .as_ref()
            .unwrap_or_else(|| panic!("window {b:?} received no revolution"));
        if b[0] >= 1050.0 {
            worst_after = worst_after.max(w.slip_err_max_rpm);
        } else {
            worst_before = worst_before.max(w.slip_err_max_rpm);
        }
    }
    eprintln!("ramp 50 rpm: max per-revolution error {worst_before:.2} rpm below 1050 rpm, {worst_after:.3} rpm from 1050 rpm");
    assert!(worst_after < 0.5, "from 1050 rpm: {worst_after}");
    // The first seconds cross the damper resonance (~910 rpm) while the governor builds torque: the
    // error there is real and reported, and larger than the specification band.
    assert!(
        worst_before > 0.5,
        "the resonance crossing shows ({worst_before})"
    );
}

#[test]
fn thesis_law_is_unstable_on_this_plant() {
    // docs/model.md §3 / errata 1: P = 1, I = 0.5 with the normalised error swings u every firing.
    for s in [1.0, 20.0, 50.0] {
        let mut p = steady_1250(s);
        p.controller.law = ControlLaw::Thesis;
        let w = steady_window(&p, 1e-4);
        assert!(
            w.slip_err_max_rpm > 10.0,
            "setpoint {s}: error only {}",
            w.slip_err_max_rpm
        );
        assert!(
            (w.slip_mean_rpm - s).abs() > 10.0,
            "setpoint {s}: mean slip {}",
            w.slip_mean_rpm
        );
        // P = 0, I = 0.1 s⁻¹ with the same normalised error works (docs/model.md §3).
        p.controller.kp = Some(0.0);
        p.controller.ki = Some(0.1);
        let w = steady_window(&p, 1e-4);
        assert!(
            w.slip_err_max_rpm < 0.5,
            "setpoint {s}, P 0 I 0.1: {}",
            w.slip_err_max_rpm
        );
    }
}

// 6. RK4 order --------------------------------------------------------------------------------------

#[test]
fn rk4_has_observed_order_four() {
    // The driveline linearised at its locked equilibrium, ẋ = A x: smooth and linear, exact solution
    // x(T) = exp(A T) x0, T = 0.02 s.
    let inst = steady_instance(0.0);
    let n = inst.y0.len();
    let modes = Modes {
        stick: true,
        slip_dir: 1.0,
        stator_free: inst.modes0.stator_free,
    };
    let a = sweep::integrate::step_size::jacobian(&inst.plant, &inst.y0, &modes);
    let x0 = nalgebra::DVector::from_fn(n, |i, _| 1e-3 * (1.0 + i as f64).sin());
    let t_end = 0.02;
    let exact = (&a * t_end).exp() * &x0;
    let err = |h: f64| {
        let steps = (t_end / h).round() as usize;
        let mut x: Vec<f64> = x0.iter().copied().collect();
        let mut w = Rk4Work::new(n);
        for k in 0..steps {
            rk4_step(k as f64 * h, h, &mut x, &mut w, |_, y, dy| {
                let v = &a * nalgebra::DVector::from_column_slice(y);
                dy.copy_from_slice(v.as_slice());
            });
        }
        (nalgebra::DVector::from_vec(x) - &exact).norm()
    };
    // Least-squares slope of log e against log h over four halvings, in the asymptotic range
    // (|λ|max h ≤ 0.14; at larger h the 1.09 kHz mesh mode's error is not yet O(h⁴)).
    let hs: [f64; 4] = [2e-5, 1e-5, 5e-6, 2.5e-6];
    let pts: Vec<(f64, f64)> = hs.iter().map(|&h| (h.ln(), err(h).ln())).collect();
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / 4.0,
        pts.iter().map(|p| p.1).sum::<f64>() / 4.0,
    );
    let order = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
        / pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
    eprintln!(
        "RK4 errors {:?}, observed order {order:.3}",
        pts.iter().map(|p| p.1.exp()).collect::<Vec<_>>()
    );
    assert!((3.7..=4.3).contains(&order), "observed order {order}");
}

// 7. Trends ---------------------------------------------------------------------------------------------

#[test]
fn fuel_rises_and_nvh_falls_with_slip_at_1250_rpm() {
    let slips = [0.0, 5.0, 10.0, 20.0, 30.0, 40.0, 50.0];
    let w: Vec<_> = slips
        .iter()
        .map(|&s| steady_window(&steady_1250(s), 1e-4))
        .collect();
    for (s, m) in slips.iter().zip(&w) {
        eprintln!(
            "slip {s:>4} rpm: F = {:.5}, N = {:.4}, isolation rim {:.2} dB",
            m.fuel_index, m.nvh_index, m.isolation_rim_db
        );
    }
    for k in 1..w.len() {
        assert!(
            w[k].fuel_index > w[k - 1].fuel_index,
            "F not rising at {} rpm",
            slips[k]
        );
        assert!(
            w[k].nvh_index < w[k - 1].nvh_index,
            "N not falling at {} rpm",
            slips[k]
        );
    }
}

// 8. Bad input and blow-ups ------------------------------------------------------------------------

#[test]
fn bad_parameters_name_path_value_and_bound() {
    let mut p = DrivelineParams::default();
    p.damper.phi1_deg = 120.0;
    let e = Instance::prepare(&p, &Scenario::Steady(SteadySettings::default()))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("damper.phi1_deg") && e.contains("120") && e.contains("(0, 90)"),
        "{e}"
    );
    let mut p = DrivelineParams::default();
    p.transmission.stages[0].ratio = 0.0;
    let e = Instance::prepare(&p, &Scenario::Steady(SteadySettings::default()))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("transmission.stages.0.ratio") && e.contains("within [0.01, 100]"),
        "{e}"
    );
    // A load beyond full-load torque has no equilibrium, and says so.
    let mut p = DrivelineParams::default();
    p.operating.torque = 400.0;
    let e = Instance::prepare(&p, &Scenario::Steady(SteadySettings::default()))
        .unwrap_err()
        .to_string();
    assert!(e.contains("400") && e.contains("full load"), "{e}");
}

#[test]
fn an_unstable_instance_ends_non_finite_with_its_time_and_spares_its_neighbours() {
    // A side shaft 10⁴ times stiffer (the top of its range) puts |λ| near 7.5e5 s⁻¹: at
    // dt = 1e-4 RK4 diverges.
    let good = steady_instance(20.0);
    let mut p = steady_1250(20.0);
    p.side_shafts.stiffness_each = 1.0e8;
    let bad = Instance::prepare(&p, &Scenario::Steady(SteadySettings::default())).unwrap();
    let results = cpu::run_all::<f64>(&[good.clone(), bad, good], 1e-4);
    match results[1].status {
        InstanceStatus::NonFinite { t_s } => assert!(t_s > 0.0 && t_s < 1.0, "blew up at {t_s}"),
        ref s => panic!("expected non-finite, got {s:?}"),
    }
    assert!(
        results[1].windows[0].is_none(),
        "no metrics from a blown-up window"
    );
    for k in [0, 2] {
        assert_eq!(results[k].status, InstanceStatus::Completed);
        assert!(results[k].windows[0]
            .as_ref()
            .unwrap()
            .fuel_index
            .is_finite());
    }
    assert_eq!(
        results[0], results[2],
        "neighbours are unaffected and deterministic"
    );
}

// Step size -------------------------------------------------------------------------------------------

#[test]
fn automatic_step_is_bound_by_the_mesh_mode_and_the_sixth_order() {
    let inst = steady_instance(20.0);
    let lambda = spectral_radius(&inst).unwrap();
    // docs/model.md §7: |λ|max ≈ 6850 s⁻¹ from the 1.09 kHz mesh mode.
    assert!((lambda / 6850.0 - 1.0).abs() < 0.1, "|λ|max = {lambda}");
    let choice = choose_step(&[inst], 16).unwrap();
    assert!((choice.dt_stability_s - 2.5 / lambda).abs() < 1e-12);
    // 32 steps per period of order 6 at 1250 rpm: 1/(32·125 Hz) = 2.5e-4 s.
    assert!((choice.dt_accuracy_s - 2.5e-4).abs() < 1e-12);
    assert_eq!(choice.dt_s, choice.dt_accuracy_s.min(choice.dt_stability_s));
}

#[test]
fn metrics_converge_in_the_step() {
    // docs/model.md §7: at dt = 1e-4 s F changes < 1e-4 and N < 0.1 % against dt = 5e-5 s.
    let a = steady_window(&steady_1250(20.0), 1e-4);
    let b = steady_window(&steady_1250(20.0), 5e-5);
    assert!(
        (a.fuel_index - b.fuel_index).abs() < 1e-4,
        "F {} vs {}",
        a.fuel_index,
        b.fuel_index
    );
    assert!(
        (a.nvh_index / b.nvh_index - 1.0).abs() < 1e-3,
        "N {} vs {}",
        a.nvh_index,
        b.nvh_index
    );
}

#[test]
fn f32_and_f64_cpu_runs_agree() {
    // Same instance in both precisions. f32 carries 24 bits; with the compensated RK4 state update
    // and Kahan-summed accumulators nothing accumulates rounding over the 6e4 steps, so the metrics
    // agree closely (measured: ΔF 3.1e-7, relative ΔN 2.9e-7, rim level 3.9e-5 dB, slip 1.0e-4 rpm).
    // The bounds below are ~10× those or more; without the compensated update ΔF was
    // 8.5e-4 on instances near the damper resonance.
    let inst = steady_instance(20.0);
    let a = cpu::run_instance::<f64>(&inst, 1e-4, |_| {});
    let b = cpu::run_instance::<f32>(&inst, 1e-4, |_| {});
    let (a, b) = (a.windows[0].clone().unwrap(), b.windows[0].clone().unwrap());
    let d = [
        (a.fuel_index - b.fuel_index).abs(),
        (a.nvh_index / b.nvh_index - 1.0).abs(),
        (a.level_rim_db - b.level_rim_db).abs(),
        (a.slip_mean_rpm - b.slip_mean_rpm).abs(),
    ];
    eprintln!(
        "f32 vs f64: ΔF {:.1e}, ΔN/N {:.1e}, Δrim {:.1e} dB, Δslip {:.1e} rpm",
        d[0], d[1], d[2], d[3]
    );
    assert!(d[0] < 3e-6, "F {} vs {}", a.fuel_index, b.fuel_index);
    assert!(d[1] < 1e-4, "N {} vs {}", a.nvh_index, b.nvh_index);
    assert!(
        d[2] < 0.01,
        "rim level {} vs {}",
        a.level_rim_db,
        b.level_rim_db
    );
    assert!(
        d[3] < 1e-3,
        "mean slip {} vs {}",
        a.slip_mean_rpm,
        b.slip_mean_rpm
    );
}

#[test]
fn a_steady_run_is_deterministic() {
    let a = run_steady(&steady_1250(10.0), 1e-4);
    let b = run_steady(&steady_1250(10.0), 1e-4);
    assert_eq!(a, b);
}

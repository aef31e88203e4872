//! Tip-ins in the closed loop (issue 13 item 4; docs/model.md §4 "tip_in"): the chosen calibration
//! replayed on torque steps at constant speed, against a locked clutch and a constant slip.
//!
//! * **2-D map** (engine speed × mean engine torque): a tip-in from each of the map's torque rows to
//!   the next, at up to three of its speeds (the first, the middle and the last), each as the
//!   map-driven controller (`map`), `locked` and `constant` slip.
//! * **1-D table** (over engine speed): one tip-in at the table's middle speed, from the study's
//!   `operating.torque` by a quarter of it (at most half-way to full load), with the table's
//!   controller (`table`), `locked` and `constant` slip.
//!
//! Each case reports the transient metrics of [`TipInMetrics`]; a case whose torques have no
//! equilibrium at its speed (beyond full load) is listed, not run, with the reason.
//!
//! The `after` window starts when the governor–vehicle mode has settled ([`after_s`]), so that it
//! measures the new operating point (the reference speed at the new torque), not the approach to it.

use serde::Serialize;

use super::closed_loop::LoopError;
use crate::integrate::{integrate, Backend, BackendInfo};
use crate::metrics_tip_in::TipInMetrics;
use crate::model::params::{DrivelineParams, LoadSpec};
use crate::results::calibration::CalibrationTable;
use crate::results::{float_cell, schema};
use crate::scenario::{Instance, Scenario, TipInSettings};

/// One tip-in replay: a setpoint policy at one speed and torque step, and what it did.
#[derive(Clone, Debug, Serialize)]
pub struct TipInCase {
    /// `map`, `table`, `locked` or `constant`.
    pub variant: String,
    pub speed_rpm: f64,
    pub from_torque_nm: f64,
    pub to_torque_nm: f64,
    pub status: String,
    pub metrics: Option<TipInMetrics>,
    pub error: Option<String>,
}

/// The tip-in replays of the closed loop.
#[derive(Clone, Debug, Serialize)]
pub struct TipInReport {
    /// The settings every case shares (its own `to_torque_nm` aside).
    pub settings: TipInSettings,
    pub cases: Vec<TipInCase>,
    pub backend: BackendInfo,
}

/// What the controller is given in a case: a constant setpoint (rpm), or a table
/// `(speeds rpm, setpoints rpm, torques N m)` (no torques: 1-D).
#[derive(Clone)]
enum Policy {
    Constant(f64),
    Table(Vec<f64>, Vec<f64>, Vec<f64>),
}

/// The table-driven variant's name and policy, and the (speed, from, to) of each tip-in.
type Plan = (&'static str, Policy, Vec<(f64, f64, f64)>);

/// The tip-ins of a 2-D map: between consecutive torque rows at its first, middle and last speed.
fn map_plan(map: &CalibrationTable) -> Result<Plan, LoopError> {
    let (y, slips) = super::closed_loop::map_axis_and_slips(map)?;
    let xs = &map.x.points;
    let mut speeds = vec![xs[0], xs[xs.len() / 2], xs[xs.len() - 1]];
    speeds.dedup();
    let steps = speeds
        .iter()
        .flat_map(|&n| y.points.windows(2).map(move |t| (n, t[0], t[1])))
        .collect();
    Ok((
        "map",
        Policy::Table(xs.clone(), slips, y.points.clone()),
        steps,
    ))
}

/// The tip-in of a 1-D table `(speeds, slips)`: at its middle speed, from the study's torque by a
/// quarter of it, at most half-way to full load there.
fn table_plan(base: &DrivelineParams, speeds: &[f64], slips: &[f64]) -> Plan {
    let n = speeds[speeds.len() / 2];
    let from = base.operating.torque;
    let engine = crate::model::engine::Engine::from_params(&base.engine);
    let wot = engine.wot(crate::units::rpm_to_rad_s(n));
    let to = from + (0.25 * from).min(0.5 * (wot - from).max(0.0));
    (
        "table",
        Policy::Table(speeds.to_vec(), slips.to_vec(), vec![]),
        vec![(n, from, to)],
    )
}

/// The equivalent inertia of the vehicle at the engine, kg m²: `J_v = (m r_w² + 2 J_w) / i²`, with
/// `i` the chain's total ratio (the product of the stage ratios). The rotors of the driveline add
/// well under 1 % (0.3 kg m² against 19 kg m² for the default vehicle) and are left out.
fn vehicle_inertia_at_engine(p: &DrivelineParams) -> f64 {
    let i: f64 = p.transmission.stages.iter().map(|s| s.ratio).product();
    let r = p.wheels.radius;
    (p.vehicle.mass * r * r + 2.0 * p.wheels.inertia_each) / (i * i)
}

/// Time after the step that the replays give the transient, s: two time constants of the slowest
/// decay of the governor–vehicle mode, within [3 s (the tip-in's default), 60 s].
///
/// A tip-in at constant engine speed moves the vehicle's speed: the tyres slip more under the new
/// load and, with a map whose setpoint rises with torque, the clutch slips more, so the turbine and
/// the vehicle must slow down (by 7 rpm at the turbine for the slip map's 100 → 150 N m at 1100 rpm).
/// The feedforward gives the engine the new load's torque, not that deceleration: the speed first
/// rises by the slip gained, and the governor (PI on the mean speed, `T_m = x_g + K_P e`,
/// `ẋ_g = K_I e`, `e = ω_ref − ω̄_g`) brings the vehicle's inertia back,
/// `J_v ë + K_P ė + K_I e = 0` (the lags τ_g are short beside it). Its slowest decay rate is
/// `σ = K_P / (2 J_v)` when underdamped (`K_P² < 4 J_v K_I`, the default: 25 < 116),
/// `(K_P − √(K_P² − 4 J_v K_I)) / (2 J_v)` when overdamped, `K_P / J_v` without an integral gain;
/// `1/σ` is 7.7 s for the default vehicle and governor. Three seconds after the step the map case
/// was still 3.7 N m below the new torque and 1.4 rpm above the reference (measured, 1100 rpm,
/// 100 → 150 N m), which moved its setpoint 0.67 rpm off the map's at the new operating point;
/// after `2/σ` the residual is a few tenths of that (tests/control_2d.rs measures it).
pub fn after_s(p: &DrivelineParams) -> f64 {
    let j = vehicle_inertia_at_engine(p);
    let (kp, ki) = (p.governor.kp, p.governor.ki);
    let disc = kp * kp - 4.0 * j * ki;
    let sigma = if ki <= 0.0 {
        kp / j
    } else if disc < 0.0 {
        kp / (2.0 * j)
    } else {
        (kp - disc.sqrt()) / (2.0 * j)
    };
    let default = TipInSettings::default().after_s;
    if sigma > 0.0 {
        (2.0 / sigma).clamp(default, 60.0)
    } else {
        60.0
    }
}

/// Runs the tip-ins of the map (or, without one, of the 1-D table `table`) on `backend`.
pub fn replay(
    base: &DrivelineParams,
    map: Option<&CalibrationTable>,
    table: (&[f64], &[f64]),
    constant_slip_rpm: f64,
    dt_s: f64,
    backend: Backend,
) -> Result<TipInReport, LoopError> {
    let (name, policy, steps) = match map {
        Some(m) => map_plan(m)?,
        None => table_plan(base, table.0, table.1),
    };
    let settings = TipInSettings {
        after_s: after_s(base),
        ..TipInSettings::default()
    };
    let variants = [
        ("locked", Policy::Constant(0.0)),
        ("constant", Policy::Constant(constant_slip_rpm)),
        (name, policy),
    ];
    let mut cases = Vec::new();
    let mut setup = Vec::new();
    for &(n, from, to) in &steps {
        for (variant, policy) in &variants {
            let mut p = base.clone();
            p.operating.speed_rpm = n;
            p.operating.load = LoadSpec::Torque;
            p.operating.torque = from;
            let (slip, (ns, ss, ts)) = match policy.clone() {
                Policy::Constant(s) => (s, Default::default()),
                Policy::Table(ns, ss, ts) => (0.0, (ns, ss, ts)),
            };
            p.controller.slip_rpm = slip;
            p.controller.table_speed_rpm = ns;
            p.controller.table_slip_rpm = ss;
            p.controller.table_torque_nm = ts;
            let s = TipInSettings {
                to_torque_nm: to,
                ..settings.clone()
            };
            setup.push(Instance::prepare(&p, &Scenario::TipIn(s)).map_err(|e| e.to_string()));
            cases.push(TipInCase {
                variant: variant.to_string(),
                speed_rpm: n,
                from_torque_nm: from,
                to_torque_nm: to,
                status: "not run".into(),
                metrics: None,
                error: None,
            });
        }
    }
    let ready: Vec<Instance> = setup
        .iter()
        .filter_map(|r| r.as_ref().ok().cloned())
        .collect();
    let (results, backend) = integrate(&ready, dt_s, backend)?;
    let mut results = ready.iter().zip(results);
    for (c, s) in cases.iter_mut().zip(setup) {
        match s {
            Err(e) => c.error = Some(e),
            Ok(_) => {
                let (inst, r) = results.next().expect("one result per instance");
                c.status = r.status.label().to_string();
                c.metrics = TipInMetrics::of(inst, &r);
            }
        }
    }
    Ok(TipInReport {
        settings,
        cases,
        backend,
    })
}

/// Rows of `closed_loop_tip_in.csv`: one per case.
pub fn csv_rows(r: &TipInReport) -> (Vec<&'static str>, Vec<Vec<String>>) {
    let header = schema::names(&schema::CLOSED_LOOP_TIP_IN_COLUMNS);
    let nan = f64::NAN;
    let rows = r
        .cases
        .iter()
        .map(|c| {
            let m = c.metrics.as_ref();
            let before = m.and_then(|m| m.before.as_ref());
            let after = m.and_then(|m| m.after.as_ref());
            let b =
                |f: fn(&crate::metrics::WindowMetrics) -> f64| float_cell(before.map_or(nan, f));
            let a = |f: fn(&crate::metrics::WindowMetrics) -> f64| float_cell(after.map_or(nan, f));
            let t = |f: fn(&TipInMetrics) -> f64| float_cell(m.map_or(nan, f));
            vec![
                c.variant.clone(),
                float_cell(c.speed_rpm),
                float_cell(c.from_torque_nm),
                float_cell(c.to_torque_nm),
                c.error
                    .as_ref()
                    .map_or(c.status.clone(), |_| "not_run".into()),
                b(|w| w.slip_req_rpm),
                b(|w| w.slip_mean_rpm),
                b(|w| w.engine_torque_mean),
                b(|w| w.fuel_index),
                b(|w| w.nvh_index),
                a(|w| w.slip_req_rpm),
                a(|w| w.slip_mean_rpm),
                a(|w| w.engine_torque_mean),
                a(|w| w.fuel_index),
                a(|w| w.nvh_index),
                t(|m| m.slip_err_peak_rpm),
                t(|m| m.slip_min_rpm),
                t(|m| m.stick_fraction_max),
                t(|m| m.speed_dev_max_rpm),
                m.map_or(String::new(), |m| m.recovery_s.is_some().to_string()),
                t(|m| m.recovery_s.unwrap_or(f64::NAN)),
            ]
        })
        .collect();
    (header, rows)
}

/// The tip-in part of the summary's `### Closed loop`.
pub fn markdown(r: &TipInReport) -> String {
    let s = &r.settings;
    let mut out = format!(
        "\nTip-ins (a torque step at constant speed, docs/model.md §4): the load steps at {} s over {} s \
         from one torque to the next, the governor's feedforward with it; `before` is the {} s before \
         the step, `after` the {} s from {:.1} s after it (two decay times of the governor–vehicle \
         mode, so that it measures the new operating point). Recovered: the per-revolution slip error \
         back within {} rpm for good.\n\n\
         | variant | speed (rpm) | torque (N m) | slip before → after (rpm) | peak slip error (rpm) | min slip (rpm) | max stuck fraction | max speed deviation (rpm) | recovered after |\n\
         |---|---|---|---|---|---|---|---|---|\n",
        s.step_s, s.rise_s, s.window_s, s.window_s, s.after_s, crate::metrics_tip_in::RECOVERED_RPM
    );
    for c in &r.cases {
        let torque = format!("{:.0} → {:.0}", c.from_torque_nm, c.to_torque_nm);
        match (&c.metrics, &c.error) {
            (Some(m), _) => {
                let slip = |w: &Option<crate::metrics::WindowMetrics>| {
                    w.as_ref()
                        .map_or("–".into(), |w| format!("{:.2}", w.slip_mean_rpm))
                };
                out.push_str(&format!(
                    "| {} | {:.0} | {torque} | {} → {} | {:+.2} | {:.2} | {:.2} | {:.2} | {} |\n",
                    c.variant,
                    c.speed_rpm,
                    slip(&m.before),
                    slip(&m.after),
                    m.slip_err_peak_rpm,
                    m.slip_min_rpm,
                    m.stick_fraction_max,
                    m.speed_dev_max_rpm,
                    m.recovery_s
                        .map_or("not recovered".into(), |t| format!("{t:.2} s"))
                ));
            }
            (None, e) => out.push_str(&format!(
                "| {} | {:.0} | {torque} | {} | | | | | |\n",
                c.variant,
                c.speed_rpm,
                e.as_deref().unwrap_or(&c.status)
            )),
        }
    }
    out.push_str("\nPer case: `closed_loop_tip_in.csv`.\n");
    out
}

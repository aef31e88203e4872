//! Closing the loop (issue 5; docs/model.md §6 "then re-simulated on request"): the slip table of
//! `sweep table` put back into the model, in two ways.
//!
//! * **Re-simulation**: every window of a `steady` study is run again at its operating point with
//!   the smoothed slip as the setpoint, so the interpolated `F`, `N` of the table can be compared with
//!   simulated ones (interpolation is linear between swept slips; `N(s)` is not).
//! * **Closed-loop ramp**: the `ramp` scenario (docs/model.md §4: the governor's reference rises, here by
//!   default 900 → 1600 rpm in 14 s) with the controller's setpoint looked up from the table as a
//!   function of the governor's mean engine speed (`controller.table_speed_rpm` /
//!   `controller.table_slip_rpm`, linear, held at the ends), against a fully locked clutch and a
//!   constant slip. Per ramp window: `F`, `N`, the slip held and its error.
//! * **Closed-loop ramps on a 2-D map** (speed × mean engine torque): the chosen map as the
//!   controller's 2-D setpoint map (`controller.table_torque_nm`, bilinear at the governor's mean
//!   speed and torque), for each of the map's torques on the grade at which the locked driveline
//!   holds that torque at the ramp's start ([`grade_for_torque`]), against locked and constant
//!   slip on the same grade (variants `map at T N m`, `locked at T N m`, `constant at T N m`).
//!
//! Both run on the backend the study asked for (`manifest.json`'s `backend_requested`), unless
//! [`LoopOptions::backend`] overrides it, with one exception: a study that asked for `auto` replays
//! on the CPU f64 reference. The replays are a handful of long instances, which a lockstep device
//! cannot fill, and on a software adapter they were 200× slower than on the CPU (grids/slip-map-2d
//! on this project's 2-core VM: the closed loop took 143 s on lavapipe, 0.70 s on the CPU). A
//! study that asked for `gpu` still replays there. The table-driven setpoint runs on the device too
//! (`codegen::slip_setpoint`); what ran is recorded in [`ClosedLoopReport::backend`]. A study that
//! asked for `gpu` on a machine without an adapter gets a note instead of the closed loop
//! ([`LoopError::Integrate`]), as `sweep run --backend gpu` would fail there.

use serde::Serialize;
use serde_json::Value as Json;

use super::closed_loop_tip_in::TipInReport;
use super::window::{f4, WindowRow, SLIP};
use crate::integrate::{integrate, Backend, BackendInfo, IntegrateError};
use crate::metrics::WindowMetrics;
use crate::model::params::{DrivelineParams, LoadSpec};
use crate::results::calibration::CalibrationTable;
use crate::results::{float_cell, schema, Manifest};
use crate::scenario::{Instance, RampSettings, Scenario};

/// Settings of the closed-loop ramp.
#[derive(Clone, Debug, Serialize)]
pub struct LoopOptions {
    /// Setpoint of the constant-slip variant, rpm. Default 50 (the thesis's ramp setpoint).
    pub constant_slip_rpm: f64,
    pub ramp: RampSettings,
    /// Road grade sin χ of the ramp. Default 0 (the thesis ramp is on a flat road).
    pub grade_sin: f64,
    /// Integration step, s (default: the study's).
    pub step_s: Option<f64>,
    /// Backend of the re-simulation and the ramps (default: the study's `backend_requested`;
    /// `auto` replays on the CPU, see the module doc).
    pub backend: Option<Backend>,
}

impl Default for LoopOptions {
    fn default() -> Self {
        Self {
            constant_slip_rpm: 50.0,
            ramp: RampSettings::default(),
            grade_sin: 0.0,
            step_s: None,
            backend: None,
        }
    }
}

/// One window re-simulated at its smoothed slip.
#[derive(Clone, Debug, Serialize)]
pub struct Resimulated {
    pub key: String,
    pub slip_rpm: f64,
    pub f_interp: Option<f64>,
    pub n_interp: Option<f64>,
    /// `None` with `error` set when the instance could not be set up or did not complete.
    pub f_sim: Option<f64>,
    pub n_sim: Option<f64>,
    pub error: Option<String>,
}

/// One ramp run: a setpoint policy and its per-window metrics.
#[derive(Clone, Debug, Serialize)]
pub struct RampVariant {
    /// `locked`, `constant`, `raw table`, `smoothed table`.
    pub name: String,
    /// What the controller was given, in words.
    pub setpoint: String,
    pub status: String,
    /// Index-aligned with [`ClosedLoopReport::windows_rpm`].
    pub windows: Vec<Option<WindowMetrics>>,
    /// Means of `F` and `N` over the comparison windows (those inside the table's speed span that
    /// every variant reached).
    pub f_mean: Option<f64>,
    pub n_mean: Option<f64>,
    pub error: Option<String>,
}

/// Everything the closing stage computed.
#[derive(Clone, Debug, Serialize)]
pub struct ClosedLoopReport {
    pub options: LoopOptions,
    pub step_s: f64,
    /// What integrated the re-simulation and the ramps.
    pub backend: BackendInfo,
    pub windows_rpm: Vec<[f64; 2]>,
    /// Speed span of the table, rpm (first and last table speed, widened by half a ramp window).
    pub span_rpm: [f64; 2],
    /// Ramp windows the means are taken over.
    pub compared_windows: Vec<usize>,
    pub variants: Vec<RampVariant>,
    pub resimulated: Vec<Resimulated>,
    /// Whether the smoothed table's mean `F` and mean `N` both lie between the locked and the
    /// constant-slip variants' (`None` when a variant is missing).
    pub smoothed_between: Option<[bool; 2]>,
    /// The tip-in replays (`closed_loop_tip_in`), or why they could not run.
    pub tip_in: Result<TipInReport, String>,
}

impl ClosedLoopReport {
    /// What the ramp means are taken over, as a phrase: the comparison windows, or why there are
    /// none (a table of one speed point spans one ramp window's width, and a ramp window that is
    /// not aligned with it lies only partly inside).
    pub fn means_phrase(&self) -> String {
        let [lo, hi] = self.span_rpm;
        let width = self.options.ramp.window_rpm;
        match self.compared_windows.len() {
            0 => format!(
                "no means: no ramp window of {width} rpm lies wholly inside the table's span {lo:.0}-{hi:.0} rpm and was reached by every controller"
            ),
            n => format!(
                "means over {n} windows of {width} rpm in {lo:.0}-{hi:.0} rpm (the table's span)"
            ),
        }
    }
}

/// Why the closing stage cannot run.
#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    #[error("manifest.json: missing (the closed loop needs the study's parameters)")]
    NoManifest,
    #[error("manifest.json: `resolved_base` unreadable: {0}")]
    BadBase(serde_json::Error),
    #[error(
        "no window has both an engine speed and a chosen slip: nothing to close the loop with"
    )]
    NoTable,
    #[error("closed loop: {0}")]
    Integrate(#[from] IntegrateError),
    #[error("the 2-D map has cells without a value: the controller needs every cell (fill it, e.g. `fill = \"smooth\"`)")]
    MapHasHoles,
}

fn cell_value(cell: &str) -> Json {
    match cell.parse::<f64>() {
        Ok(x) => serde_json::json!(x),
        Err(_) => Json::String(cell.to_string()),
    }
}

/// Parameters and step of the study, from its manifest.
fn study_base(manifest: Option<&Manifest>) -> Result<(DrivelineParams, f64), LoopError> {
    let m = manifest.ok_or(LoopError::NoManifest)?;
    let base: DrivelineParams =
        serde_json::from_value(m.resolved_base.clone()).map_err(LoopError::BadBase)?;
    Ok((base, m.step.dt_s))
}

/// The table as `(speeds, slips)`, in rpm, from the windows that have a speed and a value.
fn table_points(
    windows: &[WindowRow],
    pick: impl Fn(&WindowRow) -> Option<f64>,
) -> (Vec<f64>, Vec<f64>) {
    let mut pts: Vec<(f64, f64)> = windows
        .iter()
        .filter_map(|w| Some((w.speed_rpm?, pick(w)?)))
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    pts.dedup_by(|b, a| a.0 == b.0);
    pts.into_iter().unzip()
}

/// A ramp variant to run: name, description, constant slip setpoint (rpm), the look-up table
/// `(speeds, slips)` in rpm if the setpoint comes from one (for a 2-D map: speeds, and the
/// setpoints speed-major over [`VariantSpec::torques`]), the map's torques (N m; empty for a 1-D
/// table), and the road grade sin χ of the ramp (`Err`: why no grade gives the variant's torque).
struct VariantSpec {
    name: String,
    setpoint: String,
    slip_rpm: f64,
    table: Option<(Vec<f64>, Vec<f64>)>,
    torques: Vec<f64>,
    grade: Result<f64, String>,
}

impl VariantSpec {
    fn new(
        name: String,
        setpoint: String,
        slip_rpm: f64,
        table: Option<(Vec<f64>, Vec<f64>)>,
        grade: f64,
    ) -> Self {
        Self {
            name,
            setpoint,
            slip_rpm,
            table,
            torques: Vec::new(),
            grade: Ok(grade),
        }
    }
}

/// The road grade sin χ at which the driveline `base` holds the mean engine torque `torque_nm` at
/// `speed_rpm` in equilibrium (clutch locked): the grade of a closed-loop ramp "at" that torque.
/// Along the ramp the torque then follows the road load and the acceleration (the windows'
/// `engine_torque_mean`); the map is read at the governor's actual mean torque throughout.
fn grade_for_torque(base: &DrivelineParams, speed_rpm: f64, torque_nm: f64) -> Result<f64, String> {
    let mut p = base.clone();
    p.controller.slip_rpm = 0.0;
    p.controller.table_speed_rpm.clear();
    p.controller.table_torque_nm.clear();
    p.controller.table_slip_rpm.clear();
    p.operating.speed_rpm = speed_rpm;
    p.operating.load = LoadSpec::Torque;
    p.operating.torque = torque_nm;
    Instance::prepare(&p, &Scenario::Steady(Default::default()))
        .map(|i| i.equilibrium.grade_sin)
        .map_err(|e| e.to_string())
}

/// A 2-D map's torque axis and its slips (speed-major): refused when the map is 1-D
/// ([`LoopError::NoTable`]) or has a cell without a value ([`LoopError::MapHasHoles`]).
pub(super) fn map_axis_and_slips(
    map: &CalibrationTable,
) -> Result<(&crate::results::calibration::CalibrationAxis, Vec<f64>), LoopError> {
    let y = map.y.as_ref().ok_or(LoopError::NoTable)?;
    let slips = map
        .values
        .iter()
        .copied()
        .collect::<Option<_>>()
        .ok_or(LoopError::MapHasHoles)?;
    Ok((y, slips))
}

/// The ramp variants of a 2-D map over speed × torque: for each of the map's torques, locked,
/// constant slip and the map, on the grade that gives that torque at the ramp's start.
fn map_variants(
    base: &DrivelineParams,
    map: &CalibrationTable,
    opts: &LoopOptions,
) -> Result<Vec<VariantSpec>, LoopError> {
    let (y, slips) = map_axis_and_slips(map)?;
    let mut specs = Vec::new();
    for &t in &y.points {
        let grade = grade_for_torque(base, opts.ramp.from_rpm, t);
        let at = format!("at {} N m", float_cell(t));
        let with = |name: &str,
                    setpoint: String,
                    slip: f64,
                    table: Option<(Vec<f64>, Vec<f64>)>,
                    torques: Vec<f64>| VariantSpec {
            name: format!("{name} {at}"),
            setpoint,
            slip_rpm: slip,
            table,
            torques,
            grade: grade.clone(),
        };
        specs.push(with(
            "locked",
            "s_req = 0 (clutch fully applied)".into(),
            0.0,
            None,
            vec![],
        ));
        specs.push(with(
            "constant",
            format!("s_req = {} rpm", opts.constant_slip_rpm),
            opts.constant_slip_rpm,
            None,
            vec![],
        ));
        specs.push(with(
            "map",
            format!(
                "{} × {} points, {:.0}–{:.0} rpm × {:.0}–{:.0} N m",
                map.x.points.len(),
                y.points.len(),
                map.x.points[0],
                map.x.points[map.x.points.len() - 1],
                y.points[0],
                y.points[y.points.len() - 1]
            ),
            0.0,
            Some((map.x.points.clone(), slips.clone())),
            y.points.clone(),
        ));
    }
    Ok(specs)
}

/// Re-simulates every smoothed window (of the table's `windows`) of a steady study and runs the
/// closed-loop ramp.
///
/// With `map` (a 2-D table over engine speed × mean engine torque, `sweep table`'s calibration
/// table) the ramps replay the map instead: at each of its torques ([`map_variants`]).
pub fn close_the_loop(
    windows: &[WindowRow],
    manifest: Option<&Manifest>,
    opts: &LoopOptions,
    map: Option<&CalibrationTable>,
) -> Result<ClosedLoopReport, LoopError> {
    let (base, study_dt) = study_base(manifest)?;
    let dt = opts.step_s.unwrap_or(study_dt);
    let backend = match opts.backend.or(manifest.map(|m| m.backend_requested)) {
        Some(Backend::Auto) | None => Backend::Cpu,
        Some(b) => b,
    };
    let scenario: Option<Scenario> = manifest.map(|m| m.scenario.clone());
    let (raw_n, raw_s) = table_points(windows, |w| w.raw_slip_rpm);
    let (sm_n, sm_s) = table_points(windows, |w| w.smoothed_slip_rpm);
    if raw_n.is_empty() {
        return Err(LoopError::NoTable);
    }
    // The tip-ins replay the map, or the smoothed 1-D table (the raw one without smoothing).
    let tip_in = {
        let (n, s) = if sm_n.is_empty() {
            (&raw_n, &raw_s)
        } else {
            (&sm_n, &sm_s)
        };
        super::closed_loop_tip_in::replay(&base, map, (n, s), opts.constant_slip_rpm, dt, backend)
            .map_err(|e| e.to_string())
    };

    // Re-simulation (steady studies only: a ramp study's windows are not operating points).
    let mut resim_setup: Vec<(usize, Result<Instance, String>)> = Vec::new();
    if let Some(sc @ Scenario::Steady(_)) = &scenario {
        for (k, w) in windows.iter().enumerate() {
            let Some(s) = w.smoothed_slip_rpm else {
                continue;
            };
            let mut p = base.clone();
            let set = (|| {
                for (path, cell) in &w.group {
                    p.set_path(path, cell_value(cell))?;
                }
                for (path, cell) in &w.decision {
                    if path != SLIP {
                        p.set_path(path, cell_value(cell))?;
                    }
                }
                p.set_path(SLIP, serde_json::json!(s))
            })();
            let inst = set
                .map_err(|e| e.to_string())
                .and_then(|_| Instance::prepare(&p, sc).map_err(|e| e.to_string()));
            resim_setup.push((k, inst));
        }
    }

    // Ramp variants. A 2-D map's ramps start two windows below the map's first speed (if the
    // ramp started lower), at the ramp's rate: the torques the map spans are often beyond full
    // load at the thesis ramp's 900 rpm.
    let mut opts = opts.clone();
    if let Some(m) = map {
        let r = &mut opts.ramp;
        let rate = (r.to_rpm - r.from_rpm) / r.duration_s;
        let from = r.from_rpm.max(m.x.points[0] - 2.0 * r.window_rpm);
        if from < r.to_rpm {
            r.duration_s = (r.to_rpm - from) / rate;
            r.from_rpm = from;
        }
    }
    let opts = &opts;
    let ramp = Scenario::Ramp(opts.ramp.clone());
    let windows_rpm = opts.ramp.windows_rpm();
    let half = 0.5 * opts.ramp.window_rpm;
    let span_rpm = match map {
        Some(m) => [
            m.x.points[0] - half,
            m.x.points[m.x.points.len() - 1] + half,
        ],
        None => [raw_n[0] - half, raw_n[raw_n.len() - 1] + half],
    };
    let specs: Vec<VariantSpec> = match map {
        Some(m) => map_variants(&base, m, opts)?,
        None => {
            let mut specs = vec![
                VariantSpec::new(
                    "locked".into(),
                    "s_req = 0 (clutch fully applied)".into(),
                    0.0,
                    None,
                    opts.grade_sin,
                ),
                VariantSpec::new(
                    "constant".into(),
                    format!("s_req = {} rpm", opts.constant_slip_rpm),
                    opts.constant_slip_rpm,
                    None,
                    opts.grade_sin,
                ),
                VariantSpec::new(
                    "raw table".into(),
                    format!(
                        "{} points, {:.0}–{:.0} rpm",
                        raw_n.len(),
                        raw_n[0],
                        raw_n[raw_n.len() - 1]
                    ),
                    0.0,
                    Some((raw_n.clone(), raw_s.clone())),
                    opts.grade_sin,
                ),
            ];
            if !sm_n.is_empty() {
                specs.push(VariantSpec::new(
                    "smoothed table".into(),
                    format!(
                        "{} points, {:.0}–{:.0} rpm",
                        sm_n.len(),
                        sm_n[0],
                        sm_n[sm_n.len() - 1]
                    ),
                    0.0,
                    Some((sm_n, sm_s)),
                    opts.grade_sin,
                ));
            }
            specs
        }
    };
    let ramp_setup: Vec<Result<Instance, String>> = specs
        .iter()
        .map(|v| {
            let mut p = base.clone();
            p.operating.load = LoadSpec::Grade;
            p.operating.grade_sin = v.grade.clone()?;
            p.controller.slip_rpm = v.slip_rpm;
            let (ns, ss) = v.table.clone().unwrap_or_default();
            p.controller.table_speed_rpm = ns;
            p.controller.table_slip_rpm = ss;
            p.controller.table_torque_nm = v.torques.clone();
            Instance::prepare(&p, &ramp).map_err(|e| e.to_string())
        })
        .collect();

    // Integrate everything that could be set up, together (one call: the device batches them by
    // layout, the CPU runs them on rayon).
    let ready: Vec<Instance> = resim_setup
        .iter()
        .filter_map(|(_, r)| r.as_ref().ok().cloned())
        .chain(ramp_setup.iter().filter_map(|r| r.as_ref().ok().cloned()))
        .collect();
    let (results, backend_info) = integrate(&ready, dt, backend)?;
    let mut results = results.into_iter();

    let resimulated = resim_setup
        .into_iter()
        .map(|(k, setup)| {
            let w = &windows[k];
            let mut r = Resimulated {
                key: w.key.clone(),
                slip_rpm: w.smoothed_slip_rpm.unwrap_or(f64::NAN),
                f_interp: w.smoothed_f,
                n_interp: w.smoothed_n,
                f_sim: None,
                n_sim: None,
                error: None,
            };
            match setup {
                Err(e) => r.error = Some(e),
                Ok(_) => {
                    let res = results.next().expect("one result per instance");
                    match res.windows.first().cloned().flatten() {
                        Some(m) if res.status.label() == "completed" => {
                            r.f_sim = Some(m.fuel_index);
                            r.n_sim = Some(m.nvh_index);
                        }
                        _ => r.error = Some(format!("instance ended {}", res.status.label())),
                    }
                }
            }
            r
        })
        .collect();

    let mut variants: Vec<RampVariant> = specs
        .into_iter()
        .zip(ramp_setup)
        .map(|(VariantSpec { name, setpoint, .. }, setup)| match setup {
            Err(e) => RampVariant {
                name,
                setpoint,
                status: "not run".into(),
                windows: vec![None; windows_rpm.len()],
                f_mean: None,
                n_mean: None,
                error: Some(e),
            },
            Ok(_) => {
                let res = results.next().expect("one result per instance");
                RampVariant {
                    name,
                    setpoint,
                    status: res.status.label().to_string(),
                    windows: res.windows,
                    f_mean: None,
                    n_mean: None,
                    error: None,
                }
            }
        })
        .collect();

    // Comparison windows: inside the table span and reached by every variant that ran.
    let compared_windows: Vec<usize> = (0..windows_rpm.len())
        .filter(|&k| {
            let [lo, hi] = windows_rpm[k];
            lo >= span_rpm[0] - 1e-9
                && hi <= span_rpm[1] + 1e-9
                && variants
                    .iter()
                    .filter(|v| v.error.is_none())
                    .all(|v| v.windows[k].is_some())
        })
        .collect();
    for v in &mut variants {
        if v.error.is_some() || compared_windows.is_empty() {
            continue;
        }
        let n = compared_windows.len() as f64;
        let get = |k: usize| v.windows[k].as_ref().expect("compared windows are reached");
        v.f_mean = Some(
            compared_windows
                .iter()
                .map(|&k| get(k).fuel_index)
                .sum::<f64>()
                / n,
        );
        v.n_mean = Some(
            compared_windows
                .iter()
                .map(|&k| get(k).nvh_index)
                .sum::<f64>()
                / n,
        );
    }
    let mean_of = |name: &str| {
        variants
            .iter()
            .find(|v| v.name == name)
            .and_then(|v| v.f_mean.zip(v.n_mean))
    };
    let between = |x: f64, a: f64, b: f64| a.min(b) <= x && x <= a.max(b);
    let smoothed_between = match (
        mean_of("locked"),
        mean_of("constant"),
        mean_of("smoothed table"),
    ) {
        (Some(l), Some(c), Some(s)) => Some([between(s.0, l.0, c.0), between(s.1, l.1, c.1)]),
        _ => None,
    };
    Ok(ClosedLoopReport {
        options: opts.clone(),
        step_s: dt,
        backend: backend_info,
        windows_rpm,
        span_rpm,
        compared_windows,
        variants,
        resimulated,
        smoothed_between,
        tip_in,
    })
}

/// Rows of `closed_loop.csv`: one per variant × ramp window that the run reached.
pub fn csv_rows(r: &ClosedLoopReport) -> (Vec<&'static str>, Vec<Vec<String>>) {
    let header = schema::names(&schema::CLOSED_LOOP_COLUMNS);
    let mut rows = Vec::new();
    for v in &r.variants {
        for (k, m) in v.windows.iter().enumerate() {
            let Some(m) = m else { continue };
            rows.push(vec![
                v.name.replace(' ', "_"),
                float_cell(r.windows_rpm[k][0]),
                float_cell(r.windows_rpm[k][1]),
                r.compared_windows.contains(&k).to_string(),
                float_cell(m.mean_speed_rpm),
                float_cell(m.fuel_index),
                float_cell(m.nvh_index),
                float_cell(m.slip_mean_rpm),
                float_cell(m.slip_req_rpm),
                float_cell(m.slip_err_max_rpm),
                float_cell(m.u_mean),
                float_cell(m.engine_torque_mean),
                float_cell(m.duration_s),
            ]);
        }
    }
    (header, rows)
}

/// The `### Closed loop` part of the summary's slip-table section.
pub fn markdown(r: &ClosedLoopReport) -> String {
    let o = &r.options;
    let mut s = String::from("\n### Closed loop\n\n");
    let two_d = r.variants.iter().any(|v| v.name.contains(" at "));
    if !r.resimulated.is_empty() {
        s.push_str(
            "Re-simulated at the smoothed slips (the study's steady scenario):\n\n\
             | window | slip (rpm) | F interp. | F simulated | N interp. | N simulated | note |\n|---|---|---|---|---|---|---|\n",
        );
        for x in &r.resimulated {
            s.push_str(&format!(
                "| {} | {:.1} | {} | {} | {} | {} | {} |\n",
                x.key,
                x.slip_rpm,
                f4(x.f_interp),
                f4(x.f_sim),
                f4(x.n_interp),
                f4(x.n_sim),
                x.error
                    .as_deref()
                    .map(|e| format!(" {e} |"))
                    .unwrap_or_default()
            ));
        }
        s.push('\n');
    }
    s.push_str(&format!(
        "Ramp {}→{} rpm in {} s on grade sin χ = {}, step {} s, setpoint looked up at the governor's \
         mean engine speed{}; {}:\n\n\
         | variant | setpoint | status | mean F | mean N |\n|---|---|---|---|---|\n",
        o.ramp.from_rpm,
        o.ramp.to_rpm,
        o.ramp.duration_s,
        if two_d {
            "the grade giving each of the map's torques at the start".to_string()
        } else {
            o.grade_sin.to_string()
        },
        r.step_s,
        if two_d {
            " and mean engine torque (a 2-D map)"
        } else {
            ""
        },
        r.means_phrase(),
    ));
    for v in &r.variants {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} |\n",
            v.name,
            v.setpoint,
            v.error.as_deref().unwrap_or(&v.status),
            f4(v.f_mean),
            f4(v.n_mean)
        ));
    }
    if let Some([f, n]) = r.smoothed_between {
        s.push_str(&format!(
            "\nSmoothed table between locked and constant slip: F {}, N {}.\n",
            if f { "yes" } else { "NO" },
            if n { "yes" } else { "NO" }
        ));
    }
    s.push_str(&format!(
        "\nIntegrated on {} ({}). Per window: `closed_loop.csv`.\n",
        r.backend.kind, r.backend.description
    ));
    match &r.tip_in {
        Ok(t) => s.push_str(&super::closed_loop_tip_in::markdown(t)),
        Err(e) => s.push_str(&format!("\nTip-ins not run: {e}\n")),
    }
    s
}

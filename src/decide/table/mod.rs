//! `sweep table`: Pareto fronts per window, the slip look-up table and its QP smoothing (docs/model.md §6),
//! read from a complete results folder of `sweep run`.
//!
//! * **Rows**: `metrics.csv` rows with status `completed` and finite `F` and `N` (the first two
//!   `[objectives] minimise` metrics, default `fuel_index`, `nvh_index`).
//! * **Decision axes**: `[objectives] decision` from the manifest, else those of
//!   `controller.slip_rpm`, `damper.phi1_deg`, `damper.phi2_deg` that are swept.
//! * **Windows**: rows are grouped by the `window` column when it varies (ramp) and by every swept
//!   axis that is not a decision axis (steady: one window per `operating.speed_rpm`), ordered by
//!   window index, then by the grouping values (numerically where both are numbers).
//! * **Fronts**: ranks 1 and 2 of [`non_dominated_sort`] per window → `pareto.csv`.
//! * **Rule**: the command line's `--nvh-max`/`--fuel-max`/`--knee`, else the manifest's
//!   `[table]`, else the knee. It is applied to the rank-1 front; a window where it selects nothing
//!   keeps its [`Infeasible`] reason and no slip.
//! * **Smoothing** (`--smooth LAMBDA` or `[table] smooth`): [`smooth_table`] over the feasible
//!   windows in order (infeasible windows are left out of the QP and listed as skipped), targets
//!   the chosen slips, weights 1, and `s_k^N` from [`interpolate_lower_bound`] when an NVH limit
//!   is in force. The slip line of a window is its rows with the other decision axes at the chosen
//!   point's values, one row per slip (least `N` on duplicates); `F` and `N` at the smoothed slip
//!   are interpolated linearly on that line. `s_min`/`s_max` default to the swept slip range.
//! * **Outputs**: `pareto.csv`, `slip_table.csv`, `slip_table.json`, and a `## Slip table`
//!   section of `summary.md` (replaced on a rerun), all written atomically.
//!
//! [`TableReport::exit_code`]: 0 every window feasible (and the smoothing, if asked, solved);
//! 2 the table was written but some window is infeasible or the QP has no solution.

pub mod calibration;
mod cells;
mod design;
mod fronts;
mod output;
mod read;
mod smoothing;

use std::cmp::Ordering;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::closed_loop::{close_the_loop, ClosedLoopReport, LoopOptions};
use super::pareto::{hypervolume, non_dominated_sort, FrontEntry, Point};
use super::smooth::{ActiveConstraints, SmoothError, SmoothSettings, SmoothStatus};
use crate::grid::Fill;
use crate::results::{float_cell, opt_float_cell, ResultsError};
use cells::cells_of;
use design::design_study;
pub use design::{DesignReport, DesignRow};
use fronts::{window_rows, FrontCtx, Raw};
use output::write_outputs;
use read::{manifest_rule, parse_num, read_study, Study};
use smoothing::smooth_windows;
pub use smoothing::AxisOutcome;

pub use super::window::{HvStep, WindowRow, SLIP};
pub use output::{markdown, text};

/// Default decision axes (those swept).
pub const DEFAULT_DECISION: [&str; 3] = [SLIP, "damper.phi1_deg", "damper.phi2_deg"];
pub use crate::results::schema::DESIGNS_CSV;
/// The table as a matrix (rows one axis, columns the other).
pub const TABLE_MATRIX_CSV: &str = "slip_table_matrix.csv";
/// The table as an ASAM DCM file (KENNLINIE or KENNFELD).
pub const TABLE_DCM: &str = "slip_table.dcm";
/// Files written into the results folder (declared by the results contract).
pub use crate::results::{CLOSED_LOOP_CSV, PARETO_CSV, TABLE_CSV, TABLE_JSON};

/// Why `sweep table` could not make a table.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// A results file that cannot be read or written as the contract says (names file, line,
    /// column).
    #[error(transparent)]
    Results(#[from] ResultsError),
    /// The folder cannot give a table: missing, no usable rows, no slip axis, an unsupported rule.
    #[error("{0}")]
    Study(String),
    /// The NVH bound or the QP of a window could not be set up.
    #[error("{context}: {source}")]
    Smooth {
        /// `window KEY` or `smoothing`.
        context: String,
        source: SmoothError,
    },
    /// A shard folder: only part of the grid, whose table differs from the whole study's.
    #[error("{} holds shard {shard} of its study, not all of it: a table from part of the grid picks other slips than the whole; merge the shards first (`sweep merge`), or pass --allow-partial", dir.display())]
    PartialStudy { dir: PathBuf, shard: String },
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

fn err<T>(s: impl Into<String>) -> Result<T, TableError> {
    Err(TableError::Study(s.into()))
}

/// A table rule.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Rule {
    /// Least F subject to N ≤ limit.
    NvhMax(f64),
    /// Least N subject to F ≤ limit.
    FuelMax(f64),
    /// The knee of the front.
    Knee,
}

impl std::fmt::Display for Rule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Rule::NvhMax(x) => write!(f, "min F subject to N <= {x}"),
            Rule::FuelMax(x) => write!(f, "min N subject to F <= {x}"),
            Rule::Knee => write!(f, "knee of the front"),
        }
    }
}

/// Command-line options of `sweep table`; `None` defers to the manifest's `[table]`.
#[derive(Clone, Debug, Default)]
pub struct TableOptions {
    pub rule: Option<Rule>,
    /// `--smooth LAMBDA`.
    pub lambda: Option<f64>,
    pub max_step: Option<f64>,
    pub s_min: Option<f64>,
    pub s_max: Option<f64>,
    /// Re-simulate the smoothed table and run the closed-loop ramp ([`crate::decide::closed_loop`]); `None`
    /// skips that stage.
    pub closed_loop: Option<LoopOptions>,
    /// `--allow-partial`: make a table from one shard of a study (with a warning) instead of
    /// refusing it.
    pub allow_partial: bool,
}

/// Strides of [`HvStep`].
pub const HV_STRIDES: [usize; 5] = [1, 2, 5, 10, 25];

/// Hypervolume convergence of one window's points `(slip, F, N)` (all decision values) against the
/// grid's reference point (`[objectives] reference`, in the objectives' order) when it gives one,
/// else the window's nadir (worst F, worst N).
fn hv_convergence(
    pts: &[(f64, f64, f64)],
    given_reference: Option<[f64; 2]>,
) -> ([f64; 2], Vec<HvStep>) {
    let reference = given_reference.unwrap_or_else(|| {
        pts.iter().fold([f64::NEG_INFINITY; 2], |r, p| {
            [r[0].max(p.1), r[1].max(p.2)]
        })
    });
    let mut slips: Vec<f64> = pts.iter().map(|p| p.0).collect();
    slips.sort_by(f64::total_cmp);
    slips.dedup();
    let spacing = match slips.as_slice() {
        [a, b, ..] => {
            let d = b - a;
            slips
                .windows(2)
                .all(|w| ((w[1] - w[0]) - d).abs() <= 1e-9 * d.abs().max(1.0))
                .then_some(d)
        }
        _ => None,
    };
    let mut out: Vec<HvStep> = Vec::new();
    for stride in HV_STRIDES {
        let kept: Vec<f64> = slips.iter().copied().step_by(stride).collect();
        if kept.len() < 2 && stride > 1 {
            break;
        }
        let points: Vec<Point> = pts
            .iter()
            .enumerate()
            .filter(|(_, p)| kept.binary_search_by(|s| s.total_cmp(&p.0)).is_ok())
            .map(|(i, p)| Point {
                id: i as u64,
                f: p.1,
                n: p.2,
            })
            .collect();
        let front = non_dominated_sort(&points, 1);
        let front1: &[FrontEntry] = front.fronts.first().map_or(&[], |f| f.as_slice());
        let hv = hypervolume(front1, (reference[0], reference[1]));
        let finest = out.first().map_or(hv, |s| s.hypervolume);
        out.push(HvStep {
            stride,
            slip_step_rpm: spacing.map(|d| d * stride as f64),
            slips: kept.len(),
            front_points: front1.len(),
            hypervolume: hv,
            ratio: if finest > 0.0 { hv / finest } else { f64::NAN },
        });
    }
    (reference, out)
}

/// The smoothing stage's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct SmoothOutcome {
    pub settings: SmoothSettings,
    pub status: SmoothStatus,
    pub solved: bool,
    pub iterations: u32,
    pub objective: Option<f64>,
    pub max_violation: Option<f64>,
    /// Keys of infeasible windows left out of the QP.
    pub skipped: Vec<String>,
    /// Windows (keys) whose NVH bound exceeds s_max.
    pub nvh_above_s_max: Vec<String>,
    /// λ and Δs_max per grid axis (only on a grid of several axes; a 1-D table's are `settings`').
    #[serde(skip_serializing_if = "several_not")]
    pub axes: Vec<AxisOutcome>,
    /// Whether infeasible cells entered the QP.
    #[serde(skip_serializing_if = "Fill::is_none")]
    pub fill: Fill,
    /// Infeasible cells (keys) the QP filled.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub filled: Vec<String>,
}

fn several_not(v: &[AxisOutcome]) -> bool {
    v.len() <= 1
}

/// Wall time of the stages of `sweep table`, s.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct TableTimings {
    /// Reading and parsing metrics.csv and the manifest.
    pub read_s: f64,
    /// Pareto fronts, table rule, slip lines and hypervolume convergence of every window.
    pub fronts_s: f64,
    /// The QP.
    pub smooth_s: f64,
    /// Re-simulation and closed-loop ramp.
    pub closed_loop_s: f64,
    /// Writing the files (not known when they are written, so absent from them).
    pub write_s: f64,
}

/// Everything `sweep table` computed and wrote.
#[derive(Clone, Debug, Serialize)]
pub struct TableReport {
    pub dir: PathBuf,
    pub objectives: [String; 2],
    pub decision: Vec<String>,
    pub grouping: Vec<String>,
    /// The grouping axes that vary: the axes of the table's grid (one for a 1-D table).
    #[serde(skip)]
    pub table_axes: Vec<String>,
    pub rule: Rule,
    /// `command line`, `grid [table]` or `default`.
    pub rule_source: String,
    pub windows: Vec<WindowRow>,
    pub smoothing: Option<SmoothOutcome>,
    /// Set when smoothing was asked for but could not be run (e.g. no feasible window).
    pub smoothing_note: Option<String>,
    /// Re-simulation and closed-loop ramp, when asked for and possible.
    pub closed_loop: Option<ClosedLoopReport>,
    /// Why the closed-loop stage was not run, when it was asked for.
    pub closed_loop_note: Option<String>,
    /// Wall time of each stage, s.
    pub timings: TableTimings,
    pub files: Vec<String>,
    /// Set for a shard folder read with `--allow-partial`: the shard, `K/N`.
    pub partial_shard: Option<String>,
    /// A design study's designs and the chosen one (`[objectives] design`).
    pub design: Option<DesignReport>,
    /// The table for calibration tools (matrix CSV, DCM), or why it is not exported.
    #[serde(skip)]
    pub calibration: Result<calibration::CalibrationTable, String>,
}

impl TableReport {
    /// 0: every window feasible and the QP (if asked) solved; 2 otherwise.
    pub fn exit_code(&self) -> u8 {
        let infeasible = self.windows.iter().any(|w| w.infeasible.is_some());
        let unsolved =
            self.smoothing_note.is_some() || self.smoothing.as_ref().is_some_and(|s| !s.solved);
        // Every closed-loop variant failed: the stage produced nothing to compare.
        let loop_failed = self.closed_loop.as_ref().is_some_and(|c| {
            !c.variants.is_empty() && c.variants.iter().all(|v| v.error.is_some())
        });
        let no_design = self.design.as_ref().is_some_and(|d| d.chosen.is_none());
        if infeasible || unsolved || loop_failed || no_design {
            2
        } else {
            0
        }
    }
}

fn cmp_cell(a: &str, b: &str) -> Ordering {
    match (parse_num(a), parse_num(b)) {
        (Some(x), Some(y)) => x.total_cmp(&y),
        _ => a.cmp(b),
    }
}

/// Linear interpolation on a strictly increasing grid; `None` outside it (beyond rounding).
fn interp(xs: &[f64], ys: &[f64], x: f64) -> Option<f64> {
    let (first, last) = (*xs.first()?, *xs.last()?);
    let tol = 1e-9 * (1.0 + (last - first).abs());
    if x < first - tol || x > last + tol {
        return None;
    }
    if xs.len() == 1 {
        return Some(ys[0]);
    }
    let x = x.clamp(first, last);
    let j = xs.partition_point(|&v| v < x).clamp(1, xs.len() - 1);
    let (x0, x1, y0, y1) = (xs[j - 1], xs[j], ys[j - 1], ys[j]);
    Some(y0 + (y1 - y0) * (x - x0) / (x1 - x0))
}

fn fmt_opt(x: Option<f64>) -> String {
    opt_float_cell(x)
}

/// An axis label back as a CSV cell: a number as a float ([`float_cell`]), text as it is.
fn number_cell(label: &str) -> String {
    match parse_num(label) {
        Some(x) => float_cell(x),
        None => label.to_string(),
    }
}

/// The study's resolved base parameters with the given `(path, cell)` values set (a number cell
/// as a number, else as text).
fn with_values(
    base: &serde_json::Value,
    values: &[(String, String)],
) -> Result<serde_json::Value, TableError> {
    let bad = |e: String| TableError::Study(format!("cannot set the chosen design: {e}"));
    let mut p: crate::model::params::DrivelineParams =
        serde_json::from_value(base.clone()).map_err(|e| bad(e.to_string()))?;
    for (path, cell) in values {
        let v = match parse_num(cell) {
            Some(x) => serde_json::json!(x),
            None => serde_json::Value::String(cell.clone()),
        };
        p.set_path(path, v).map_err(|e| bad(e.to_string()))?;
    }
    serde_json::to_value(&p).map_err(|e| bad(e.to_string()))
}

/// A contract error as a table error (its text names file, line and column).
fn table_err(e: ResultsError) -> TableError {
    TableError::Results(e)
}

/// The active constraints as text: `s_min`, `s_max`, `nvh`, `rate_up`, `rate_down`; on a grid of
/// several axes the rate limits name their axis (`rate_up@operating.torque`).
fn active_text(a: &ActiveConstraints, table_axes: &[String]) -> String {
    let mut v: Vec<String> = Vec::new();
    for (on, name) in [(a.lower, "s_min"), (a.upper, "s_max"), (a.nvh, "nvh")] {
        if on {
            v.push(name.into());
        }
    }
    if table_axes.len() <= 1 {
        for (on, name) in [(a.rate_up, "rate_up"), (a.rate_down, "rate_down")] {
            if on {
                v.push(name.into());
            }
        }
    } else {
        for (i, axis) in table_axes.iter().enumerate() {
            for (up, name) in [(true, "rate_up"), (false, "rate_down")] {
                if a.rate(i, up) {
                    v.push(format!("{name}@{axis}"));
                }
            }
        }
    }
    v.join(";")
}

/// The `infeasible` cell of a window: the reason, and that the QP filled it.
fn infeasible_text(w: &WindowRow) -> String {
    match (&w.infeasible, w.filled) {
        (Some(why), true) => format!("{why}; filled by the QP"),
        (Some(why), false) => why.clone(),
        (None, _) => String::new(),
    }
}

fn csv_safe(s: &str) -> String {
    s.replace([',', '\n', '\r', '"'], " ")
}

/// Reads `dir`, computes fronts, the table and (if asked) the smoothed table, and writes
/// `pareto.csv`, `slip_table.csv`, `slip_table.json` and the `## Slip table` section of
/// `summary.md`.
pub fn table(dir: &Path, opts: &TableOptions) -> Result<TableReport, TableError> {
    let t_read = std::time::Instant::now();
    let mut timings = TableTimings::default();
    if !dir.is_dir() {
        return err(format!("results folder {} does not exist", dir.display()));
    }
    let Study {
        manifest,
        axes,
        objectives,
        decision,
        slip_ix,
        grouping,
        design: design_ix,
        rows,
    } = read_study(dir)?;
    let partial_shard = manifest.as_ref().and_then(|m| m.shard.clone());
    if let (Some(shard), false) = (&partial_shard, opts.allow_partial) {
        return Err(TableError::PartialStudy {
            dir: dir.to_path_buf(),
            shard: shard.clone(),
        });
    }

    // Cells (windows).
    let by_window = rows.iter().any(|r| r.window != rows[0].window);
    let (cells, keys) = cells_of(&rows, &axes, &grouping, by_window);

    // Rule.
    let (rule, rule_source) = match opts.rule {
        Some(r) => (r, "command line"),
        None => match manifest_rule(
            manifest.as_ref().and_then(|m| m.table.as_ref()),
            &objectives,
        )? {
            Some(r) => (r, "grid [table]"),
            None => (Rule::Knee, "default"),
        },
    };
    let nvh_limit = match rule {
        Rule::NvhMax(x) => Some(x),
        _ => None,
    };
    if let Rule::NvhMax(x) | Rule::FuelMax(x) = rule {
        if !x.is_finite() {
            return err(format!("the rule's limit {x} is not finite"));
        }
    }

    timings.read_s = t_read.elapsed().as_secs_f64();
    // Fronts and raw table.
    let t_fronts = std::time::Instant::now();
    let dec_ix: Vec<usize> = decision
        .iter()
        .filter_map(|d| axes.iter().position(|a| a == d))
        .collect();
    let cx = FrontCtx {
        rows: &rows,
        axes: &axes,
        slip_ix,
        dec_ix: &dec_ix,
        rule,
        given_reference: manifest
            .as_ref()
            .and_then(|m| m.objectives.as_ref())
            .and_then(|o| o.reference.as_deref())
            .and_then(|r| <[f64; 2]>::try_from(r).ok()),
    };
    // A design study: every design scored, the table of the chosen one.
    let design_spec = manifest
        .as_ref()
        .and_then(|m| m.objectives.as_ref())
        .map(|o| o.design.clone())
        .unwrap_or_default();
    let mut design = None;
    let members = if design_ix.is_empty() {
        cells.members(&rows, &keys, |_| true)
    } else {
        let (d, design_of) = design_study(&cx, &cells, &keys, &design_ix, &design_spec)?;
        let chosen = d.chosen;
        design = Some(d);
        cells.members(&rows, &keys, |i| Some(design_of[i]) == chosen)
    };
    let Raw {
        mut windows,
        lines,
        pareto_rows,
    } = window_rows(&cx, &cells, &members)?;
    // The chosen design's values, for the re-simulation and the closed loop.
    let mut manifest = manifest;
    if let Some(c) = design.as_ref().and_then(|d| d.chosen_row()) {
        for w in windows.iter_mut() {
            w.decision.extend(c.values.iter().cloned());
        }
        if let Some(m) = manifest.as_mut() {
            m.resolved_base = with_values(&m.resolved_base, &c.values)?;
        }
    }

    timings.fronts_s = t_fronts.elapsed().as_secs_f64();
    // Smoothing.
    let t_smooth = std::time::Instant::now();
    let table_record = manifest.as_ref().and_then(|m| m.table.as_ref());
    let grid_smooth = table_record.and_then(|t| t.smooth.as_ref());
    let fill = table_record.map_or(Fill::None, |t| t.fill);
    let want_smooth = opts.lambda.is_some() || grid_smooth.is_some();
    let mut smoothing = None;
    let mut smoothing_note = None;
    if want_smooth {
        let settings = smoothing::settings(opts, grid_smooth, &rows, slip_ix);
        match smooth_windows(
            &mut windows,
            &lines,
            &cells,
            settings,
            grid_smooth,
            fill,
            nvh_limit,
        )? {
            Ok(o) => smoothing = Some(o),
            Err(note) => smoothing_note = Some(note),
        }
    }

    timings.smooth_s = t_smooth.elapsed().as_secs_f64();
    let smoothed = smoothing.as_ref().is_some_and(|s| s.solved);
    let mut report = TableReport {
        partial_shard: partial_shard.clone(),
        dir: dir.to_path_buf(),
        objectives: objectives.clone(),
        decision: decision.clone(),
        grouping: cells.names.clone(),
        table_axes: cells.dim_names(),
        rule,
        rule_source: rule_source.into(),
        smoothing,
        smoothing_note,
        closed_loop: None,
        closed_loop_note: None,
        timings,
        files: vec![PARETO_CSV.into(), TABLE_CSV.into(), TABLE_JSON.into()],
        calibration: calibration::table_of(&windows, &cells, smoothed),
        windows,
        design,
    };
    if let Ok(t) = &report.calibration {
        report.files.push(TABLE_MATRIX_CSV.into());
        if t.values.iter().all(Option::is_some) {
            report.files.push(TABLE_DCM.into());
        }
    }
    if report.design.is_some() {
        report.files.push(DESIGNS_CSV.into());
    }
    let t_loop = std::time::Instant::now();
    // A 2-D map runs in the controller when it is over engine speed × mean engine torque.
    let map = report.calibration.as_ref().ok().filter(|t| {
        t.y.as_ref()
            .is_some_and(|y| t.x.name == "operating.speed_rpm" && y.name == "operating.torque")
    });
    if let (Some(_), true, None) = (&opts.closed_loop, cells.dims.len() > 1, map) {
        report.closed_loop_note = Some(format!(
            "the closed loop runs a 1-D table over engine speed or a 2-D map over operating.speed_rpm × operating.torque; this table has {} axes ({})",
            cells.dims.len(),
            cells.dim_names().join(", ")
        ));
    } else if let Some(o) = &opts.closed_loop {
        match close_the_loop(&report.windows, manifest.as_ref(), o, map) {
            Ok(c) => {
                if c.tip_in.is_ok() {
                    report
                        .files
                        .push(crate::results::schema::CLOSED_LOOP_TIP_IN_CSV.into());
                }
                report.closed_loop = Some(c);
                report.files.push(CLOSED_LOOP_CSV.into());
            }
            Err(e) => report.closed_loop_note = Some(e.to_string()),
        }
    }
    report.timings.closed_loop_s = t_loop.elapsed().as_secs_f64();
    let t_write = std::time::Instant::now();
    write_outputs(
        &report,
        &pareto_rows,
        &dec_ix.iter().map(|&d| axes[d].as_str()).collect::<Vec<_>>(),
    )?;
    report.timings.write_s = t_write.elapsed().as_secs_f64();
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A report whose closed-loop stage ran the given variants (`true`: that variant failed).
    fn report_with_variants(failed: &[bool]) -> TableReport {
        use super::super::closed_loop::RampVariant;
        TableReport {
            dir: PathBuf::from("x"),
            objectives: ["fuel_index".into(), "nvh_index".into()],
            decision: vec![],
            grouping: vec![],
            table_axes: vec![],
            rule: Rule::Knee,
            rule_source: "default".into(),
            windows: vec![],
            smoothing: None,
            smoothing_note: None,
            closed_loop: Some(ClosedLoopReport {
                options: LoopOptions::default(),
                step_s: 1e-4,
                backend: crate::integrate::BackendInfo {
                    kind: "cpu-f64".into(),
                    description: "test".into(),
                },
                windows_rpm: vec![],
                span_rpm: [900.0, 1600.0],
                compared_windows: vec![],
                variants: failed
                    .iter()
                    .map(|&f| RampVariant {
                        name: "locked".into(),
                        setpoint: "0 rpm".into(),
                        status: if f { "non_finite" } else { "completed" }.into(),
                        windows: vec![],
                        f_mean: None,
                        n_mean: None,
                        error: f.then(|| "non-finite state at 0.1 s".into()),
                    })
                    .collect(),
                resimulated: vec![],
                smoothed_between: None,
                tip_in: Err("not run".into()),
            }),
            closed_loop_note: None,
            timings: TableTimings::default(),
            files: vec![],
            partial_shard: None,
            design: None,
            calibration: Err("test".into()),
        }
    }

    #[test]
    fn closed_loop_variants_that_all_fail_make_the_exit_code_non_zero() {
        assert_eq!(
            report_with_variants(&[true, true, true, true]).exit_code(),
            2
        );
        assert_eq!(
            report_with_variants(&[true, false, true, true]).exit_code(),
            0
        );
    }

    #[test]
    fn interp_is_linear_and_bounded() {
        let xs = [0.0, 10.0, 20.0];
        let ys = [1.0, 3.0, 2.0];
        assert_eq!(interp(&xs, &ys, 5.0), Some(2.0));
        assert_eq!(interp(&xs, &ys, 20.0), Some(2.0));
        assert_eq!(interp(&xs, &ys, 0.0), Some(1.0));
        assert_eq!(interp(&xs, &ys, 21.0), None);
    }

    /// The hypervolume is taken against the grid's reference point when it gives one: the front
    /// {(1, 3), (2, 2), (3, 1)} against (4, 4) covers 3 + 2 + 1 = 6; against its nadir (3, 3)
    /// only (2, 2) lies strictly inside, covering 1.
    #[test]
    fn hypervolume_uses_the_given_reference_point() {
        let pts = [(0.0, 1.0, 3.0), (10.0, 2.0, 2.0), (20.0, 3.0, 1.0)];
        let (r, steps) = hv_convergence(&pts, Some([4.0, 4.0]));
        assert_eq!(r, [4.0, 4.0]);
        assert!((steps[0].hypervolume - 6.0).abs() < 1e-12, "{:?}", steps[0]);
        let (r, steps) = hv_convergence(&pts, None);
        assert_eq!(r, [3.0, 3.0]);
        assert!((steps[0].hypervolume - 1.0).abs() < 1e-12, "{:?}", steps[0]);
    }

    #[test]
    fn cells_order_numerically() {
        assert_eq!(cmp_cell("900", "1250"), Ordering::Less);
        assert_eq!(cmp_cell("a", "b"), Ordering::Less);
    }
}

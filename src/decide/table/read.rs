//! Reading a results folder for the table: the manifest and the usable rows of metrics.csv
//! (completed, finite objectives, a slip), the decision and grouping axes, and the grid's rule.

use crate::results::manifest::TableRecord;
use crate::results::{
    cell_label, CsvReader, FolderState, Manifest, ResultsError, MANIFEST, METRICS,
};

use super::{err, table_err, Rule, TableError, DEFAULT_DECISION, SLIP};

/// A usable row of metrics.csv.
pub(super) struct Row {
    pub(super) id: String,
    /// Cells of the swept axes, in header order, as labels ([`cell_label`]).
    pub(super) axes: Vec<String>,
    pub(super) window: String,
    /// The ramp window's bounds, rpm.
    pub(super) lo: Option<f64>,
    pub(super) hi: Option<f64>,
    /// The two objectives.
    pub(super) f: f64,
    pub(super) n: f64,
    /// The governor was at full load in this window (`full_load_fraction` > 0): the engine could
    /// not hold the operating point, so the row is no candidate ([`super::cells::Cells::members`]).
    /// Folders written before the column existed read `false`.
    pub(super) full_load: bool,
}

/// What the table is computed from.
pub(super) struct Study {
    pub(super) manifest: Option<Manifest>,
    /// The swept paths, in header order.
    pub(super) axes: Vec<String>,
    pub(super) objectives: [String; 2],
    /// The decision axes (a subset of `axes`, with [`SLIP`]).
    pub(super) decision: Vec<String>,
    /// The index of [`SLIP`] in `axes`.
    pub(super) slip_ix: usize,
    /// Indices into `axes` of the axes that group the windows (those not decided on and not
    /// design axes).
    pub(super) grouping: Vec<usize>,
    /// Indices into `axes` of the design axes (`[objectives] design`; empty: not a design study).
    pub(super) design: Vec<usize>,
    pub(super) rows: Vec<Row>,
}

/// A number in a cell (`None` when empty or not a number), by the results contract's parser.
pub(super) fn parse_num(s: &str) -> Option<f64> {
    crate::results::parse_float(s).ok().flatten()
}

/// Reads the manifest (if any) and the usable rows of `dir`'s metrics.csv.
pub(super) fn read_study(dir: &std::path::Path) -> Result<Study, TableError> {
    let metrics_p = dir.join(METRICS);
    let mut csv = CsvReader::open(&metrics_p).map_err(|e| match e {
        ResultsError::Io { source, .. } => TableError::Study(format!(
            "cannot read {} ({source}); is {} a complete results folder of `sweep run`?",
            metrics_p.display(),
            dir.display()
        )),
        e => TableError::Results(e),
    })?;
    let manifest = Manifest::read_if_exists(&dir.join(MANIFEST)).map_err(table_err)?;
    // The rows are the run's only as its manifest recorded them.
    if let Some(m) = manifest
        .as_ref()
        .filter(|m| m.state == FolderState::Complete)
    {
        m.verify_files(dir).map_err(table_err)?;
    }

    // Header.
    let header: Vec<String> = csv.header().to_vec();
    let col = |name: &str| header.iter().position(|h| h == name);
    let (Some(c_window), Some(c_status)) = (col("window"), col("status")) else {
        return err(format!(
            "{} has no `window`/`status` columns: not a metrics.csv of `sweep run`",
            metrics_p.display()
        ));
    };
    let axes: Vec<String> = header[1..c_window].to_vec();
    let (c_lo, c_hi) = (col("window_lo_rpm"), col("window_hi_rpm"));
    let c_full_load = col("full_load_fraction");

    let objectives = Manifest::objective_pair(manifest.as_ref());
    let (Some(c_f), Some(c_n)) = (col(&objectives[0]), col(&objectives[1])) else {
        return err(format!(
            "{} has no `{}`/`{}` columns",
            metrics_p.display(),
            objectives[0],
            objectives[1]
        ));
    };
    let decision_given: &[String] = manifest
        .as_ref()
        .and_then(|m| m.objectives.as_ref())
        .map_or(&[], |o| o.decision.as_slice());
    let decision: Vec<String> = match decision_given {
        a if !a.is_empty() => a.iter().filter(|p| axes.contains(p)).cloned().collect(),
        _ => DEFAULT_DECISION
            .iter()
            .filter(|p| axes.iter().any(|a| a == *p))
            .map(|p| p.to_string())
            .collect(),
    };
    let slip_ix = axes.iter().position(|a| a == SLIP);
    if slip_ix.is_none() || !decision.iter().any(|d| d == SLIP) {
        return err(format!(
            "{SLIP} is not a swept decision axis of this run (axes: {}); the slip table needs it",
            axes.join(", ")
        ));
    }
    let slip_ix = slip_ix.unwrap();
    let design_given: &[String] = manifest
        .as_ref()
        .and_then(|m| m.objectives.as_ref())
        .map_or(&[], |o| o.design.design.as_slice());
    let design: Vec<usize> = design_given
        .iter()
        .filter_map(|p| axes.iter().position(|a| a == p))
        .collect();
    if let Some(&d) = design.iter().find(|&&d| decision.contains(&axes[d])) {
        return err(format!(
            "{} is both a design axis (one value for all windows) and a decision axis of the windows' fronts",
            axes[d]
        ));
    }
    let grouping: Vec<usize> = (0..axes.len())
        .filter(|&i| !decision.contains(&axes[i]) && !design.contains(&i))
        .collect();

    // Rows. Axis cells are kept as labels (`1100.0` → `1100`): the window keys read as the grid
    // spells the values, in folders of every schema version.
    let mut rows = Vec::new();
    while csv.advance().map_err(table_err)? {
        if csv.cell(c_status) != "completed" {
            continue;
        }
        let (Some(f), Some(n)) = (parse_num(csv.cell(c_f)), parse_num(csv.cell(c_n))) else {
            continue;
        };
        if !(f.is_finite() && n.is_finite()) || parse_num(csv.cell(1 + slip_ix)).is_none() {
            continue;
        }
        rows.push(Row {
            id: csv.cell(0).to_string(),
            axes: (1..c_window).map(|i| cell_label(csv.cell(i))).collect(),
            window: csv.cell(c_window).to_string(),
            lo: c_lo.and_then(|i| parse_num(csv.cell(i))),
            hi: c_hi.and_then(|i| parse_num(csv.cell(i))),
            f,
            n,
            full_load: c_full_load
                .and_then(|i| parse_num(csv.cell(i)))
                .is_some_and(|x| x > 0.0),
        });
    }
    if rows.is_empty() {
        return err(format!(
            "{} has no completed rows with finite {} and {}",
            metrics_p.display(),
            objectives[0],
            objectives[1]
        ));
    }
    Ok(Study {
        manifest,
        axes,
        objectives,
        decision,
        slip_ix,
        grouping,
        design,
        rows,
    })
}

/// The rule of the manifest's `[table]`, if it has one.
pub(super) fn manifest_rule(
    t: Option<&TableRecord>,
    objectives: &[String; 2],
) -> Result<Option<Rule>, TableError> {
    let Some(t) = t else {
        return Ok(None);
    };
    match t.rule.as_str() {
        "knee" => Ok(Some(Rule::Knee)),
        "min_subject_to" => {
            let minimise = t.minimise.clone().unwrap_or_else(|| objectives[0].clone());
            let [(metric, limit)] = t.subject_to.as_slice() else {
                return err(format!(
                    "the grid's [table] has {} subject_to constraints; sweep table supports exactly one (use --nvh-max, --fuel-max or --knee)",
                    t.subject_to.len()
                ));
            };
            let limit = *limit;
            if minimise == objectives[0] && *metric == objectives[1] {
                Ok(Some(Rule::NvhMax(limit)))
            } else if minimise == objectives[1] && *metric == objectives[0] {
                Ok(Some(Rule::FuelMax(limit)))
            } else {
                err(format!(
                    "unknown table rule in the grid: minimise {minimise} subject to {metric} (supported: minimise one of {}, {} subject to the other)",
                    objectives[0], objectives[1]
                ))
            }
        }
        other => err(format!(
            "unknown table rule {other:?} in the manifest (expected \"min_subject_to\" or \"knee\")"
        )),
    }
}

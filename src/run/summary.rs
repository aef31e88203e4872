//! `summary.md` of a complete folder: what ran, the status counts, the range of the main metrics
//! over completed rows, the timings and the first problems. `sweep table` appends its section.

use std::collections::BTreeMap;

use serde_json::Value as Json;

use super::step::scenario_text;
use super::MAX_PROBLEMS_LISTED;
use crate::results::manifest::{Problem, Session, WorkCounts, WorkStats};
use crate::results::{parse_float, Manifest};

/// The metrics whose min and max over completed rows the summary lists.
const SUMMARY_METRICS: &[&str] = &[
    "fuel_index",
    "nvh_index",
    "loss_power_w",
    "slip_err_rms_rpm",
    "stick_fraction",
    "end_stop_fraction",
];

/// Completed rows that are not at their operating point or not settled (metrics.csv flags).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct RowFlags {
    /// Rows with the governor at full load (`full_load_fraction` > 0) and their instances.
    pub full_load_rows: usize,
    pub full_load_instances: usize,
    /// Rows of adaptive settling that reached the `settle_s` bound unsettled (`settled` = false)
    /// and their instances.
    pub unsettled_rows: usize,
    pub unsettled_instances: usize,
}

impl RowFlags {
    /// The warning lines of these flags (none when no row is flagged).
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        if self.full_load_rows > 0 {
            w.push(format!(
                "{} rows ({} instances) had the governor at full load (full_load_fraction > 0): the engine could not hold their operating point, their metrics drift with the settle, and a slip table leaves them out",
                self.full_load_rows, self.full_load_instances
            ));
        }
        if self.unsettled_rows > 0 {
            w.push(format!(
                "{} rows ({} instances) reached the settle_s bound unsettled (settled = false)",
                self.unsettled_rows, self.unsettled_instances
            ));
        }
        w
    }
}

/// Status counts, problems and metric ranges, gathered while metrics.csv is written.
pub(crate) struct Stats {
    pub(crate) counts: BTreeMap<String, usize>,
    pub(crate) problems: Vec<Problem>,
    /// Rows of metrics.csv seen.
    pub(crate) rows: usize,
    status_col: usize,
    cols: Vec<(String, usize)>,
    /// Per summary metric: min, max and the number of finite values.
    ranges: Vec<(f64, f64, usize)>,
    /// Instance-steps per instance, and how many instances' records did not carry them.
    work: WorkStats,
    work_missing: usize,
    pub(crate) flags: RowFlags,
    /// Columns of `full_load_fraction` and `settled`, and the last instance flagged by each.
    full_load_col: Option<usize>,
    settled_col: Option<usize>,
    last_flagged: [Option<String>; 2],
}

impl Stats {
    /// Empty statistics for rows of metrics.csv with `header`.
    pub(crate) fn new(header: &[String]) -> Self {
        let cols: Vec<(String, usize)> = SUMMARY_METRICS
            .iter()
            .filter_map(|m| {
                header
                    .iter()
                    .position(|h| h == m)
                    .map(|p| (m.to_string(), p))
            })
            .collect();
        Self {
            counts: BTreeMap::new(),
            problems: Vec::new(),
            rows: 0,
            status_col: header.iter().position(|h| h == "status").unwrap_or(0),
            ranges: vec![(f64::INFINITY, f64::NEG_INFINITY, 0); cols.len()],
            cols,
            work: WorkStats::default(),
            work_missing: 0,
            flags: RowFlags::default(),
            full_load_col: header.iter().position(|h| h == "full_load_fraction"),
            settled_col: header.iter().position(|h| h == "settled"),
            last_flagged: [None, None],
        }
    }

    /// Counts a finished instance (from its journal line), listing it if it did not complete.
    pub(crate) fn instance(&mut self, id: &str, label: &str, status: &Json) {
        if label != "completed" && self.problems.len() < MAX_PROBLEMS_LISTED {
            self.problems.push(Problem {
                id: id.to_string(),
                status: status.clone(),
            });
        }
        *self.counts.entry(label.to_string()).or_insert(0) += 1;
    }

    /// Takes a finished instance's instance-steps (`None`: its journal record is older than the
    /// counts).
    pub(crate) fn work(&mut self, w: Option<WorkCounts>) {
        match w {
            Some(w) => self.work.instance(&w),
            None => self.work_missing += 1,
        }
    }

    /// The instance-steps per instance, if every instance's record carried them.
    pub(crate) fn work_stats(&self) -> Option<WorkStats> {
        (self.work_missing == 0).then_some(self.work)
    }

    /// Counts a merged instance from its first row.
    pub(crate) fn instance_row(&mut self, row: &[String]) {
        let label = row.get(self.status_col).map_or("?", String::as_str);
        *self.counts.entry(label.to_string()).or_insert(0) += 1;
    }

    /// Takes a row's summary metrics into the ranges (completed rows only).
    pub(crate) fn row(&mut self, cells: &[String]) {
        self.rows += 1;
        if cells.get(self.status_col).map(String::as_str) != Some("completed") {
            return;
        }
        for ((_, c), r) in self.cols.iter().zip(self.ranges.iter_mut()) {
            if let Some(Ok(Some(x))) = cells.get(*c).map(|s| parse_float(s)) {
                r.0 = r.0.min(x);
                r.1 = r.1.max(x);
                r.2 += 1;
            }
        }
        let cell = |c: Option<usize>| c.and_then(|c| cells.get(c)).map(String::as_str);
        let full_load =
            matches!(cell(self.full_load_col).map(parse_float), Some(Ok(Some(x))) if x > 0.0);
        let unsettled = cell(self.settled_col) == Some("false");
        // A new instance when its id differs from the last flagged one (an instance's rows are
        // consecutive).
        let id = cells.first().cloned();
        let f = &mut self.flags;
        for (k, (flagged, rows, instances)) in [
            (full_load, &mut f.full_load_rows, &mut f.full_load_instances),
            (unsettled, &mut f.unsettled_rows, &mut f.unsettled_instances),
        ]
        .into_iter()
        .enumerate()
        {
            if flagged {
                *rows += 1;
                if self.last_flagged[k] != id {
                    *instances += 1;
                    self.last_flagged[k] = id.clone();
                }
            }
        }
    }
}

/// The text of summary.md for the folder of manifest `m`.
pub(crate) fn summary_md(m: &Manifest, stats: &Stats) -> String {
    let mut s = format!("# Sweep `{}`\n\n", m.name);
    if let Some(d) = &m.description {
        s.push_str(&format!("{d}\n\n"));
    }
    let inst = &m.instances;
    s.push_str(&format!(
        "Grid `{}`{}, plan {}. {} instances{}.\n\n",
        m.grid_file,
        m.shard
            .as_deref()
            .map(|x| format!(", shard {x}"))
            .unwrap_or_default(),
        m.plan_id,
        inst.selected,
        if inst.selected != inst.plan {
            format!(" of {}", inst.plan)
        } else {
            String::new()
        },
    ));
    // Every backend that produced rows, with its instances (sessions of a resume or of the shards
    // of a merge may differ); the last batch's when no session ran any.
    let mut producers: Vec<(String, usize)> = Vec::new();
    for x in m.sessions.iter().filter(|x| x.ran > 0) {
        let name = format!("{} ({})", x.backend.kind, x.backend.description);
        match producers.iter_mut().find(|(n, _)| *n == name) {
            Some((_, k)) => *k += x.ran,
            None => producers.push((name, x.ran)),
        }
    }
    let backend = match producers.len() {
        0 | 1 => format!("{} ({})", m.backend.kind, m.backend.description),
        _ => producers
            .iter()
            .map(|(n, k)| format!("{n}: {k} instances"))
            .collect::<Vec<_>>()
            .join("; "),
    };
    s.push_str(&format!(
        "- scenario: {}\n- step: {} s ({})\n- backend: {}\n- tool: {}{}\n\n",
        scenario_text(&m.scenario),
        // As JSON writes it (e.g. 1e-5 as `1e-5`), as the summary always did.
        Json::from(m.step.dt_s),
        m.step.source,
        backend,
        m.tool,
        m.git_commit
            .as_deref()
            .map(|c| format!(", commit {c}"))
            .unwrap_or_default(),
    ));
    if !m.inputs.is_empty() {
        // The parameter files and maps the parameters came from (hashes in manifest.json).
        s.push_str("Inputs:\n\n");
        for f in &m.inputs {
            s.push_str(&format!(
                "- `{}` ({}, named by {})\n",
                f.path, f.role, f.named_by
            ));
        }
        s.push('\n');
    }
    s.push_str("| status | instances |\n|---|---|\n");
    for (k, n) in &stats.counts {
        s.push_str(&format!("| {k} | {n} |\n"));
    }
    if stats.ranges.iter().any(|r| r.2 > 0) {
        s.push_str("\n| metric (completed rows) | min | max |\n|---|---|---|\n");
        for ((name, _), r) in stats.cols.iter().zip(&stats.ranges) {
            if r.2 > 0 {
                s.push_str(&format!("| {name} | {:.6} | {:.6} |\n", r.0, r.1));
            }
        }
    }
    let warnings = stats.flags.warnings();
    if !warnings.is_empty() {
        s.push_str("\nCompleted, but not at their operating point or not settled:\n\n");
        for w in warnings {
            s.push_str(&format!("- {w}.\n"));
        }
    }
    work_section(&mut s, m);
    let t = &m.timings_s;
    s.push_str(&format!(
        "\nTimings (s, all sessions): plan {:.3}, step {:.3}, device {:.3} (waited {:.3}), prepare {:.3}, integrate {:.3}, write {:.3}, finalize {:.3}.\n",
        t.plan, t.step, t.device, t.device_wait, t.prepare, t.integrate, t.write, t.finalize,
    ));
    if !stats.problems.is_empty() {
        s.push_str("\nInstances that did not complete (first 20; all in manifest.json):\n\n");
        for p in stats.problems.iter().take(20) {
            s.push_str(&format!("- `{}`: {}\n", p.id, p.status));
        }
    }
    s.push_str("\nRows: `metrics.csv`, one per instance × window; empty cells are metrics a window did not produce.\n");
    s
}

/// The instance-steps of summary.md: per instance (mean, max) for settling and measuring, then
/// each session's total and its rate over its integration time.
fn work_section(s: &mut String, m: &Manifest) {
    match &m.instance_steps {
        Some(w) if w.instances > 0 => {
            let (settle, measure) = w.mean();
            s.push_str(&format!(
                "\nInstance-steps per integrated instance ({} instances; common-grid RK4 steps, a step cut at located events counted once{}):\n\n| per instance | settling | measuring |\n|---|---:|---:|\n| mean | {settle:.1} | {measure:.1} |\n| max | {} | {} |\n",
                w.instances,
                match m.scenario {
                    crate::scenario::Scenario::Ramp(_) => "; a ramp has no settling phase",
                    // A tip-in records no settling phase: all its steps count as measuring.
                    crate::scenario::Scenario::Steady(_) | crate::scenario::Scenario::TipIn(_) => "",
                },
                w.max.settling,
                w.max.measuring,
            ));
        }
        Some(_) => {}
        None => s.push_str(
            "\nInstance-steps per instance: not counted (records written by an earlier sweep).\n",
        ),
    }
    let counted: Vec<&Session> = m
        .sessions
        .iter()
        .filter(|x| x.instance_steps.is_some_and(|w| w.total() > 0))
        .collect();
    if counted.is_empty() {
        return;
    }
    s.push_str("\n| session | instances | settling | measuring | instance-steps/s (integrate) |\n|---|---:|---:|---:|---:|\n");
    for x in counted {
        let w = x.instance_steps.unwrap_or_default();
        let rate = if x.timings_s.integrate > 0.0 {
            format!("{:.3e}", w.total() as f64 / x.timings_s.integrate)
        } else {
            "–".into()
        };
        s.push_str(&format!(
            "| {}{} | {} | {} | {} | {rate} |\n",
            x.command.as_deref().unwrap_or("run"),
            x.from
                .as_ref()
                .and_then(|f| f.shard.as_deref())
                .map(|k| format!(" (shard {k})"))
                .unwrap_or_default(),
            x.ran,
            w.settling,
            w.measuring,
        ));
    }
}

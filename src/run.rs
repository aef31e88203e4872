//! Running a [`SweepPlan`]: batches, the durable journal, `--resume`, `--shard`, the results folder,
//! and merging shard folders.
//!
//! The boundary: [`crate::grid`] turns text into a plan and knows nothing of files besides the grid;
//! this module owns everything on disk and the order of work, and [`crate::integrate::integrate`]
//! does the numerics on whichever backend. Nothing here prints: progress goes to a callback, and
//! `main.rs` decides whether it becomes a terminal line or a log line.
//!
//! A results folder holds, while a run is going on,
//!
//! * `journal.jsonl` — a header line, then one JSON line per finished instance (its id, status and
//!   its rows of metrics.csv). Each batch's lines are appended with one write and `fsync`ed before
//!   the next batch starts, so a SIGKILL loses at most the batch in flight; a torn last line is
//!   dropped on `--resume`.
//! * `manifest.json` — written at the start (`"state": "running"`), on Ctrl-C (`"interrupted"`) and
//!   at the end (`"complete"`).
//!
//! and when the run is complete, `metrics.csv` (rows in plan order), `manifest.json` and
//! `summary.md`, each written to a temporary sibling and renamed into place; the journal is then
//! removed. `metrics.csv` exists only in a complete folder.

#![allow(clippy::result_large_err)] // RunError carries a GridError (see grid.rs)

use std::collections::{BTreeMap, BinaryHeap, HashMap};
use std::fs::{self, File, OpenOptions};
use std::io::{self, BufRead, BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;
use serde_json::{json, Value as Json};

use crate::grid::{human_bytes, GridError, SweepPlan};
use crate::integrate::step_size::{choose_step, StepChoice};
use crate::integrate::{integrate, Backend, BackendInfo, IntegrateError, StepSize};
use crate::metrics::{InstanceResult, InstanceStatus, WindowMetrics};
use crate::scenario::{Instance, Scenario};

pub const MANIFEST: &str = "manifest.json";
pub const METRICS: &str = "metrics.csv";
pub const SUMMARY: &str = "summary.md";
pub const JOURNAL: &str = "journal.jsonl";

/// Instances examined by the automatic step rule (evenly spaced over the plan, plus the fastest).
pub const STEP_SAMPLE: usize = 64;

/// Measured throughput of the CPU f64 reference, RK4 steps of one instance per second per thread:
/// `sweep run grids/quick.toml --backend cpu` (48 instances × 59 600 steps = 2.86e6) took 2.5 s of
/// CPU time on the development VM (2 cores, release build): 1.1e6, rounded down. Used only for
/// estimates; the GPU has no figure yet.
pub const CPU_STEPS_PER_S_PER_THREAD: f64 = 1.0e6;

/// Memory per instance in flight (compiled plant, state, RK4 work, accumulators), bytes; an estimate.
pub const INSTANCE_BYTES: f64 = 16.0 * 1024.0;

/// Most non-completed instances listed in the manifest (all are counted).
pub const MAX_PROBLEMS_LISTED: usize = 1000;

/// `--shard K/N`: the instances whose id is `K − 1` modulo `N`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Shard {
    /// 1-based.
    pub index: u64,
    pub count: u64,
}

impl Shard {
    pub fn contains(&self, id: u64) -> bool {
        id % self.count == self.index - 1
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || {
            format!("`{s}` is not a shard: expected K/N with 1 ≤ K ≤ N (e.g. 2/8, or $SLURM_ARRAY_TASK_ID/$N)")
        };
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (u64, u64) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if index < 1 || index > count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: io::Error },
    #[error("{} already holds results ({what}); pass --resume to continue that run, or choose another --out", path.display())]
    Exists { path: PathBuf, what: String },
    #[error("cannot resume {}: {what}", path.display())]
    Mismatch { path: PathBuf, what: String },
    #[error("{}:{line}: corrupt journal: {reason}", path.display())]
    Corrupt {
        path: PathBuf,
        line: usize,
        reason: String,
    },
    #[error(transparent)]
    Integrate(#[from] IntegrateError),
    #[error("automatic step: none of the {sampled} sampled instances has an equilibrium to start from (first: {reason}); give `step` in seconds in [sweep]")]
    NoFeasibleSample { sampled: usize, reason: String },
    #[error("merge: {0}")]
    Merge(String),
    #[error("instances {first} and {second} of the plan have the same id {id}: a 64-bit hash collision; change the grid slightly (e.g. one value in its last digit)")]
    IdCollision {
        first: usize,
        second: usize,
        id: String,
    },
    #[error(transparent)]
    Grid(#[from] GridError),
}

fn io_err(path: &Path) -> impl FnOnce(io::Error) -> RunError + '_ {
    move |source| RunError::Io {
        path: path.to_path_buf(),
        source,
    }
}

// ---------------------------------------------------------------------------------------------
// Step and estimates
// ---------------------------------------------------------------------------------------------

/// How the step was fixed.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepReport {
    pub dt_s: f64,
    /// "given" or "auto".
    pub source: String,
    /// The automatic rule's choice over the sample (always for "auto"; on request for "given").
    pub choice: Option<StepChoice>,
    /// Instances of the sample, and how many of them had no equilibrium.
    pub sampled: usize,
    pub sample_infeasible: usize,
    pub first_infeasible: Option<String>,
}

/// Plan indices examined by the step rule and the estimates: evenly spaced (first and last
/// included) plus an instance at the highest swept engine speed.
pub fn sample_indices(plan: &SweepPlan, max: usize) -> Vec<usize> {
    let n = plan.len();
    let mut picks: Vec<usize> = if n <= max.max(2) {
        (0..n).collect()
    } else {
        (0..max).map(|k| k * (n - 1) / (max - 1)).collect()
    };
    if let Some((f, j)) = plan.factors.iter().enumerate().find_map(|(f, fac)| {
        fac.paths
            .iter()
            .position(|p| p == "operating.speed_rpm")
            .map(|j| (f, j))
    }) {
        let rows = &plan.factors[f].rows;
        let best = (0..rows.len()).max_by(|&a, &b| {
            rows[a][j]
                .as_f64()
                .unwrap_or(0.0)
                .total_cmp(&rows[b][j].as_f64().unwrap_or(0.0))
        });
        if let Some(best) = best {
            let stride: usize = plan.factors[f + 1..].iter().map(|x| x.rows.len()).product();
            picks.push(best * stride);
        }
    }
    picks.sort_unstable();
    picks.dedup();
    picks
}

fn prepare(plan: &SweepPlan, k: usize) -> Result<Instance, String> {
    let p = plan.params(k).map_err(|e| e.to_string())?;
    Instance::prepare(&p, &plan.scenario).map_err(|e| e.to_string())
}

/// The step of a run: the given one, or the automatic rule (MODEL 7) over the plan's sample, so
/// every shard and every resumed session of a plan integrates with the same step. With `examine`,
/// a given step is reported together with what the rule would choose.
pub fn resolve_step(plan: &SweepPlan, examine: bool) -> Result<StepReport, RunError> {
    let given = match plan.step {
        StepSize::Fixed(dt) => Some(dt),
        StepSize::Auto => None,
    };
    if given.is_some() && !examine || plan.is_empty() {
        return Ok(StepReport {
            dt_s: given.unwrap_or(crate::grid::DEFAULT_STEP_S),
            source: if given.is_some() { "given" } else { "auto" }.into(),
            choice: None,
            sampled: 0,
            sample_infeasible: 0,
            first_infeasible: None,
        });
    }
    let picks = sample_indices(plan, STEP_SAMPLE);
    let prepared: Vec<Result<Instance, String>> =
        picks.par_iter().map(|&k| prepare(plan, k)).collect();
    let first_infeasible = prepared.iter().find_map(|r| r.as_ref().err().cloned());
    let ok: Vec<Instance> = prepared.into_iter().filter_map(Result::ok).collect();
    let infeasible = picks.len() - ok.len();
    let choice = if ok.is_empty() {
        None
    } else {
        Some(choose_step(&ok, ok.len()))
    };
    let dt_s = match (given, &choice) {
        (Some(dt), _) => dt,
        (None, Some(c)) => c.dt_s,
        (None, None) => {
            return Err(RunError::NoFeasibleSample {
                sampled: picks.len(),
                reason: first_infeasible.unwrap_or_default(),
            });
        }
    };
    Ok(StepReport {
        dt_s,
        source: if given.is_some() { "given" } else { "auto" }.into(),
        choice,
        sampled: picks.len(),
        sample_infeasible: infeasible,
        first_infeasible,
    })
}

/// What a run will cost, from the step, the scenario's simulated time and
/// [`CPU_STEPS_PER_S_PER_THREAD`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Estimate {
    pub instances: usize,
    pub steps_per_instance: f64,
    pub instance_steps: f64,
    pub threads: usize,
    /// Wall time on the CPU reference with `threads` threads, s.
    pub cpu_wall_s: f64,
    /// Peak memory of the run (ids, journal index, one batch in flight), bytes.
    pub memory_bytes: f64,
    /// Size of metrics.csv, bytes.
    pub results_bytes: f64,
}

pub fn estimate(plan: &SweepPlan, dt_s: f64, instances: usize, batch: usize) -> Estimate {
    let steps_per_instance = match &plan.scenario {
        Scenario::Ramp(r) => (r.duration_s + r.hold_s) / dt_s,
        Scenario::Steady(s) => {
            let picks = sample_indices(plan, STEP_SAMPLE);
            let speeds: Vec<f64> = picks
                .iter()
                .filter_map(|&k| plan.params(k).ok())
                .map(|p| p.operating.speed_rpm)
                .collect();
            let mean_rev_s =
                speeds.iter().map(|n| 60.0 / n).sum::<f64>() / speeds.len().max(1) as f64;
            (s.settle_s + (s.window_revs as f64 + 1.0) * mean_rev_s) / dt_s
        }
    };
    let threads = rayon::current_num_threads();
    let instance_steps = steps_per_instance * instances as f64;
    let windows = plan.window_bounds().len() as f64;
    let columns = (plan.axes().len() + 5 + WindowMetrics::columns_names().len()) as f64;
    Estimate {
        instances,
        steps_per_instance,
        instance_steps,
        threads,
        cpu_wall_s: instance_steps / (CPU_STEPS_PER_S_PER_THREAD * threads as f64),
        // ids (8 B per instance), the id → index map and the journal index (≈ 80 B per selected).
        memory_bytes: plan.len() as f64 * 8.0
            + instances as f64 * 80.0
            + batch.min(instances.max(1)) as f64 * (INSTANCE_BYTES + windows * columns * 14.0),
        results_bytes: instances as f64 * windows * columns * 14.0,
    }
}

/// `1 h 02 min`, `3.4 s`.
pub fn human_duration(s: f64) -> String {
    if !s.is_finite() {
        return "?".into();
    }
    if s < 60.0 {
        format!("{s:.1} s")
    } else if s < 3600.0 {
        format!("{} min {:02} s", (s / 60.0) as u64, (s % 60.0) as u64)
    } else if s < 86400.0 * 3.0 {
        format!(
            "{} h {:02} min",
            (s / 3600.0) as u64,
            ((s % 3600.0) / 60.0) as u64
        )
    } else {
        format!("{:.1} days", s / 86400.0)
    }
}

/// `sweep plan` / `sweep run --dry-run`: what a run would do.
#[derive(Clone, Debug, Serialize)]
pub struct PlanReport {
    pub name: String,
    pub file: String,
    pub scenario: Scenario,
    /// Per factor: its paths and number of values.
    pub factors: Vec<(Vec<String>, usize)>,
    pub instances: usize,
    pub shard: Option<Shard>,
    pub selected: usize,
    pub step: StepReport,
    pub backend: Backend,
    pub batch_size: usize,
    pub estimate: Estimate,
}

pub fn plan_report(
    plan: &SweepPlan,
    backend: Backend,
    shard: Option<Shard>,
    batch_size: usize,
) -> Result<PlanReport, RunError> {
    let step = resolve_step(plan, true)?;
    let selected = match shard {
        Some(s) => plan
            .ids(step.dt_s)
            .into_iter()
            .filter(|&id| s.contains(id))
            .count(),
        None => plan.len(),
    };
    Ok(PlanReport {
        name: plan.name.clone(),
        file: plan.file.clone(),
        scenario: plan.scenario.clone(),
        factors: plan
            .factors
            .iter()
            .map(|f| (f.paths.clone(), f.rows.len()))
            .collect(),
        instances: plan.len(),
        shard,
        selected,
        estimate: estimate(plan, step.dt_s, selected, batch_size),
        step,
        backend,
        batch_size,
    })
}

fn scenario_text(s: &Scenario) -> String {
    match s {
        Scenario::Steady(s) => format!(
            "steady (settle {} s, window {} crank revolutions)",
            s.settle_s, s.window_revs
        ),
        Scenario::Ramp(r) => format!(
            "ramp ({}→{} rpm in {} s, hold {} s, {} windows of {} rpm)",
            r.from_rpm,
            r.to_rpm,
            r.duration_s,
            r.hold_s,
            r.windows_rpm().len(),
            r.window_rpm
        ),
    }
}

fn step_text(s: &StepReport) -> String {
    let mut t = format!("{:e} s ({})", s.dt_s, s.source);
    if let Some(c) = &s.choice {
        t.push_str(&format!(
            "; the automatic rule gives {:.3e} s (accuracy {:.3e}, stability {:.3e}, |λ|max {:.0} 1/s over {} instances)",
            c.dt_s, c.dt_accuracy_s, c.dt_stability_s, c.lambda_max, c.examined
        ));
    }
    if s.sample_infeasible > 0 {
        t.push_str(&format!(
            "\n        {} of {} sampled instances have no equilibrium (e.g. {})",
            s.sample_infeasible,
            s.sampled,
            s.first_infeasible.as_deref().unwrap_or("?")
        ));
    }
    t
}

impl std::fmt::Display for PlanReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "grid `{}` ({})", self.name, self.file)?;
        writeln!(f, "scenario: {}", scenario_text(&self.scenario))?;
        if self.factors.is_empty() {
            writeln!(f, "axes: none (one instance)")?;
        }
        for (paths, n) in &self.factors {
            let kind = if paths.len() > 1 { "zip " } else { "" };
            writeln!(f, "axis: {kind}{} × {n}", paths.join(" + "))?;
        }
        write!(f, "instances: {}", self.instances)?;
        if let Some(s) = self.shard {
            write!(f, ", shard {s}: {}", self.selected)?;
        }
        writeln!(f)?;
        writeln!(f, "step: {}", step_text(&self.step))?;
        let backend = match self.backend {
            Backend::Auto => "auto",
            Backend::Gpu => "gpu",
            Backend::Cpu => "cpu",
        };
        writeln!(f, "backend: {backend}, batches of {}", self.batch_size)?;
        let e = &self.estimate;
        writeln!(
            f,
            "estimate: {:.0} steps per instance, {:.2e} instance-steps; ≈ {} on the CPU reference ({} threads at {:.1e} instance-steps/s per thread, measured)",
            e.steps_per_instance,
            e.instance_steps,
            human_duration(e.cpu_wall_s),
            e.threads,
            CPU_STEPS_PER_S_PER_THREAD
        )?;
        write!(
            f,
            "memory: ≈ {} peak; metrics.csv ≈ {}",
            human_bytes(e.memory_bytes),
            human_bytes(e.results_bytes)
        )?;
        if e.cpu_wall_s > 86400.0 {
            write!(f, "\nwarning: more than a day on this machine; consider --shard K/N over several machines (docs/running.md)")?;
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Rows
// ---------------------------------------------------------------------------------------------

/// The header of metrics.csv.
pub fn header(plan: &SweepPlan) -> Vec<String> {
    let mut h: Vec<String> = vec!["id".into()];
    h.extend(plan.axes().iter().map(|s| s.to_string()));
    h.extend(["window", "window_lo_rpm", "window_hi_rpm", "status"].map(String::from));
    h.extend(WindowMetrics::columns_names().iter().map(|s| s.to_string()));
    h
}

fn num(x: f64) -> String {
    if x.is_finite() {
        format!("{x}")
    } else {
        String::new()
    }
}

/// A swept value as a CSV cell (numbers shortest round-trip, arrays `[a;b]`).
fn cell(v: &Json) -> String {
    match v {
        Json::Number(n) => n.as_f64().map(num).unwrap_or_else(|| n.to_string()),
        Json::String(s) => s.replace([',', '\n', '\r', '"'], "_"),
        Json::Bool(b) => b.to_string(),
        Json::Null => String::new(),
        Json::Array(a) => format!("[{}]", a.iter().map(cell).collect::<Vec<_>>().join(";")),
        Json::Object(_) => v.to_string().replace(',', ";"),
    }
}

pub fn id_hex(id: u64) -> String {
    format!("{id:016x}")
}

fn instance_rows(
    plan: &SweepPlan,
    k: usize,
    id: u64,
    r: &InstanceResult,
    bounds: &[[f64; 2]],
) -> Vec<String> {
    let ncol = WindowMetrics::columns_names().len();
    let mut prefix = id_hex(id);
    for v in plan.point(k) {
        prefix.push(',');
        prefix.push_str(&cell(v));
    }
    bounds
        .iter()
        .enumerate()
        .map(|(w, b)| {
            let mut row = format!(
                "{prefix},{w},{},{},{}",
                num(b[0]),
                num(b[1]),
                r.status.label()
            );
            match r.windows.get(w).and_then(|m| m.as_ref()) {
                Some(m) => {
                    for (_, v) in m.columns() {
                        row.push(',');
                        row.push_str(&num(v));
                    }
                }
                None => row.push_str(&",".repeat(ncol)),
            }
            row
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Journal
// ---------------------------------------------------------------------------------------------

/// Status labels of [`InstanceStatus::label`], stored as an index (the journal index holds one
/// entry per finished instance, so it is kept small: 16 bytes).
const LABELS: [&str; 5] = [
    "completed",
    "non_finite",
    "step_limit",
    "infeasible",
    "unknown",
];

fn label_code(label: &str) -> u8 {
    LABELS
        .iter()
        .position(|&l| l == label)
        .unwrap_or(LABELS.len() - 1) as u8
}

/// Where a finished instance's line sits in the journal.
#[derive(Clone, Copy, Debug)]
struct Entry {
    offset: u64,
    len: u32,
    label: u8,
}

struct Journal {
    entries: HashMap<u64, Entry>,
    valid_len: u64,
    dropped_tail: bool,
}

fn journal_head(plan_id: &str, shard: Option<Shard>, header: &[String]) -> String {
    let mut s = serde_json::to_string(&json!({
        "journal": 1,
        "plan_id": plan_id,
        "shard": shard.map(|s| s.to_string()),
        "columns": header,
    }))
    .expect("JSON");
    s.push('\n');
    s
}

/// Reads a journal, checking its header against this run; a torn tail (an interrupted append) is
/// reported in `valid_len`, corruption before it is an error.
fn read_journal(
    path: &Path,
    head: &str,
    selected: &HashMap<u64, usize>,
) -> Result<Journal, RunError> {
    let f = File::open(path).map_err(io_err(path))?;
    let mut r = BufReader::new(f);
    let mut entries = HashMap::new();
    let mut offset = 0u64;
    let mut line = Vec::new();
    let mut lineno = 0usize;
    let mut bad: Option<(usize, u64, String)> = None;
    loop {
        line.clear();
        let n = r.read_until(b'\n', &mut line).map_err(io_err(path))?;
        if n == 0 {
            break;
        }
        lineno += 1;
        let complete = line.last() == Some(&b'\n');
        let parsed: Result<Json, String> = if complete {
            serde_json::from_slice(&line).map_err(|e| e.to_string())
        } else {
            Err("incomplete last line".into())
        };
        if lineno == 1 {
            if !complete && head.as_bytes().starts_with(&line) {
                // Killed while writing the header: nothing was journalled yet.
                return Ok(Journal {
                    entries,
                    valid_len: 0,
                    dropped_tail: true,
                });
            }
            if line != head.as_bytes() {
                let what = match parsed {
                    Ok(h) => format!(
                        "its journal belongs to another plan or shard (plan id {}, shard {}); the grid, the step or the parameter defaults changed",
                        h["plan_id"].as_str().unwrap_or("?"),
                        h["shard"].as_str().unwrap_or("none")
                    ),
                    Err(e) => format!("unreadable journal header ({e})"),
                };
                return Err(RunError::Mismatch {
                    path: path.to_path_buf(),
                    what,
                });
            }
            offset += n as u64;
            continue;
        }
        match parsed {
            Ok(v) => {
                if let Some((l, _, reason)) = &bad {
                    return Err(RunError::Corrupt {
                        path: path.to_path_buf(),
                        line: *l,
                        reason: reason.clone(),
                    });
                }
                let id = v["id"]
                    .as_str()
                    .and_then(|s| u64::from_str_radix(s, 16).ok());
                let label = v["label"].as_str().map(label_code);
                match (id, label) {
                    (Some(id), Some(label)) if selected.contains_key(&id) => {
                        entries.entry(id).or_insert(Entry {
                            offset,
                            len: n as u32,
                            label,
                        });
                    }
                    (Some(id), Some(_)) => {
                        return Err(RunError::Corrupt {
                            path: path.to_path_buf(),
                            line: lineno,
                            reason: format!(
                                "instance {} is not part of this plan or shard",
                                id_hex(id)
                            ),
                        })
                    }
                    _ => bad = Some((lineno, offset, "a line without id or label".into())),
                }
            }
            Err(e) => {
                if bad.is_none() {
                    bad = Some((lineno, offset, e));
                }
            }
        }
        offset += n as u64;
    }
    if lineno == 0 {
        return Err(RunError::Mismatch {
            path: path.to_path_buf(),
            what: "the journal is empty (no header)".into(),
        });
    }
    let (valid_len, dropped_tail) = match bad {
        Some((_, off, _)) => (off, true),
        None => (offset, false),
    };
    Ok(Journal {
        entries,
        valid_len,
        dropped_tail,
    })
}

fn append_durably(f: &mut File, path: &Path, bytes: &[u8]) -> Result<(), RunError> {
    f.write_all(bytes).map_err(io_err(path))?;
    f.sync_data().map_err(io_err(path))
}

/// Writes `path` through a temporary sibling and a rename (streaming counterpart of
/// [`crate::export::write_atomic`]).
fn write_streamed(
    path: &Path,
    fill: impl FnOnce(&mut BufWriter<File>) -> Result<(), RunError>,
) -> Result<(), RunError> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let f = File::create(&tmp).map_err(io_err(&tmp))?;
    let mut w = BufWriter::new(f);
    let done = fill(&mut w).and_then(|_| {
        let f = w.into_inner().map_err(|e| RunError::Io {
            path: tmp.clone(),
            source: e.into_error(),
        })?;
        f.sync_all().map_err(io_err(&tmp))?;
        fs::rename(&tmp, path).map_err(io_err(path))
    });
    if done.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    done
}

fn write_json(path: &Path, v: &Json) -> Result<(), RunError> {
    let text = serde_json::to_string_pretty(v).expect("JSON") + "\n";
    crate::export::write_atomic(path, text.as_bytes()).map_err(io_err(path))
}

fn read_json(path: &Path) -> Result<Option<Json>, RunError> {
    match fs::read_to_string(path) {
        Ok(t) => serde_json::from_str(&t)
            .map(Some)
            .map_err(|e| RunError::Mismatch {
                path: path.to_path_buf(),
                what: format!("unreadable: {e}"),
            }),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(RunError::Io {
            path: path.to_path_buf(),
            source: e,
        }),
    }
}

/// Plan id: FNV-1a over all instance ids in plan order.
pub fn plan_id(ids: &[u64]) -> String {
    let mut h = crate::grid::Fnv::new();
    for id in ids {
        h.write(&id.to_le_bytes());
    }
    id_hex(h.0)
}

// ---------------------------------------------------------------------------------------------
// Run
// ---------------------------------------------------------------------------------------------

/// How to run a plan.
#[derive(Clone, Debug)]
pub struct RunOptions {
    pub out: PathBuf,
    pub backend: Backend,
    pub resume: bool,
    pub shard: Option<Shard>,
    pub batch_size: usize,
    /// Set (e.g. by a SIGINT handler) to stop after the batch in flight.
    pub stop: Option<Arc<AtomicBool>>,
}

/// Time per stage, s.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Timings {
    pub plan: f64,
    pub step: f64,
    pub prepare: f64,
    pub integrate: f64,
    pub write: f64,
    pub finalize: f64,
}

impl Timings {
    fn add(&mut self, o: &Timings) {
        self.plan += o.plan;
        self.step += o.step;
        self.prepare += o.prepare;
        self.integrate += o.integrate;
        self.write += o.write;
        self.finalize += o.finalize;
    }
    fn from_json(v: &Json) -> Self {
        let g = |k: &str| v[k].as_f64().unwrap_or(0.0);
        Self {
            plan: g("plan"),
            step: g("step"),
            prepare: g("prepare"),
            integrate: g("integrate"),
            write: g("write"),
            finalize: g("finalize"),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RunState {
    Complete,
    Interrupted,
}

/// Progress of a run, for the caller to show.
#[derive(Debug)]
pub enum Event<'a> {
    Started {
        name: &'a str,
        selected: usize,
        done_before: usize,
        to_run: usize,
        batches: usize,
        batch_size: usize,
        step: &'a StepReport,
        backend: &'a BackendInfo,
        estimate: &'a Estimate,
        dropped_tail: bool,
    },
    Batch {
        batch: usize,
        batches: usize,
        done: usize,
        to_run: usize,
        elapsed_s: f64,
        counts: &'a BTreeMap<String, usize>,
    },
    Stopping {
        done: usize,
        to_run: usize,
    },
    Finalizing,
}

/// The outcome of [`run`] or [`merge`].
#[derive(Clone, Debug, Serialize)]
pub struct RunReport {
    pub out: PathBuf,
    pub state: RunState,
    pub plan_instances: usize,
    /// Instances of this shard (all, unsharded).
    pub selected: usize,
    /// Finished in earlier sessions (`--resume`).
    pub done_before: usize,
    /// Finished in this session.
    pub ran: usize,
    pub counts: BTreeMap<String, usize>,
    pub backend: Option<BackendInfo>,
    pub step: Option<StepReport>,
    pub timings: Timings,
}

impl RunReport {
    /// 0: complete, every instance completed; 2: complete, some did not (non-finite, infeasible,
    /// step limit); 130: interrupted (resumable).
    pub fn exit_code(&self) -> u8 {
        match self.state {
            RunState::Interrupted => 130,
            RunState::Complete if self.counts.iter().all(|(k, &n)| k == "completed" || n == 0) => 0,
            RunState::Complete => 2,
        }
    }
}

fn git_commit() -> Option<String> {
    let dir = env!("CARGO_MANIFEST_DIR");
    let out = std::process::Command::new("git")
        .args(["-C", dir, "rev-parse", "HEAD"])
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    let mut c = String::from_utf8(out.stdout).ok()?.trim().to_string();
    let dirty = std::process::Command::new("git")
        .args(["-C", dir, "status", "--porcelain", "--untracked-files=no"])
        .output()
        .map(|o| !o.stdout.is_empty())
        .unwrap_or(false);
    if dirty {
        c.push_str("-dirty");
    }
    Some(c)
}

fn now_unix() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0)
}

fn tally<'a>(labels: impl Iterator<Item = &'a str>) -> BTreeMap<String, usize> {
    let mut c = BTreeMap::new();
    for l in labels {
        *c.entry(l.to_string()).or_insert(0) += 1;
    }
    c
}

struct ManifestParts<'a> {
    plan: &'a SweepPlan,
    plan_id: &'a str,
    shard: Option<Shard>,
    step: &'a StepReport,
    backend_requested: Backend,
    /// Instances of this shard.
    selected: usize,
    estimate: &'a Estimate,
    commit: &'a Option<String>,
}

fn manifest(
    p: &ManifestParts,
    backend: &BackendInfo,
    state: &str,
    finished: usize,
    counts: &BTreeMap<String, usize>,
    problems: &[Json],
    sessions: &[Json],
) -> Json {
    let mut total = Timings::default();
    for s in sessions {
        total.add(&Timings::from_json(&s["timings_s"]));
    }
    let plan = p.plan;
    json!({
        "tool": format!("sweep {}", env!("CARGO_PKG_VERSION")),
        "git_commit": p.commit,
        "state": state,
        "name": plan.name,
        "description": plan.description,
        "grid_file": plan.file,
        "grid": plan.source,
        "plan_id": p.plan_id,
        "shard": p.shard.map(|s| s.to_string()),
        "scenario": plan.scenario,
        "windows_rpm": match plan.scenario { Scenario::Ramp(_) => json!(plan.window_bounds()), Scenario::Steady(_) => Json::Null },
        "step": p.step,
        "backend_requested": p.backend_requested,
        "backend": backend,
        "axes": plan.factors.iter().map(|f| json!({ "paths": f.paths, "values": f.rows.len(), "zip": f.zip })).collect::<Vec<_>>(),
        "instances": { "plan": plan.len(), "selected": p.selected, "finished": finished },
        "status_counts": counts,
        "problems": problems,
        "problems_truncated": counts.iter().filter(|(k, _)| *k != "completed").map(|(_, n)| n).sum::<usize>() > problems.len(),
        "estimate": p.estimate,
        "timings_s": total,
        "sessions": sessions,
        "objectives": plan.objectives,
        "table": plan.table,
        "resolved_base": plan.base_tree(),
        "files": { "metrics": METRICS, "summary": SUMMARY },
    })
}

/// Runs `plan` into `opts.out`, batch by batch; see the module docs for the folder's life cycle.
pub fn run(
    plan: &SweepPlan,
    opts: &RunOptions,
    on: &mut dyn FnMut(&Event),
) -> Result<RunReport, RunError> {
    let t0 = Instant::now();
    let step = resolve_step(plan, false)?;
    let mut timings = Timings {
        step: t0.elapsed().as_secs_f64(),
        ..Timings::default()
    };
    let t = Instant::now();
    let dt = step.dt_s;
    let ids = plan.ids(dt);
    let pid = plan_id(&ids);
    let selected: Vec<usize> = (0..ids.len())
        .filter(|&k| opts.shard.is_none_or(|s| s.contains(ids[k])))
        .collect();
    let mut position: HashMap<u64, usize> = HashMap::with_capacity(selected.len());
    for &k in &selected {
        if let Some(first) = position.insert(ids[k], k) {
            return Err(RunError::IdCollision {
                first,
                second: k,
                id: id_hex(ids[k]),
            });
        }
    }
    let hdr = header(plan);
    let head = journal_head(&pid, opts.shard, &hdr);
    let bounds = plan.window_bounds();
    timings.plan = t.elapsed().as_secs_f64();

    // Fail on a missing backend before the folder exists, and resolve `auto` once: every batch then
    // runs on what the probe found (no silent fallback halfway through a run).
    // A table-driven setpoint exists only on the CPU reference: `auto` takes the CPU for such a plan
    // and says why; `gpu` fails at the first batch with the reason.
    let uses_table = !plan.base.controller.table_speed_rpm.is_empty()
        || plan
            .factors
            .iter()
            .flat_map(|f| &f.paths)
            .any(|p| p.starts_with("controller.table_"));
    if uses_table && opts.backend == Backend::Gpu {
        return Err(crate::integrate::IntegrateError::Unsupported(
            "the plan's slip setpoint comes from a look-up table (controller.table_*), which only the \
             CPU reference implements; use --backend cpu or auto"
                .into(),
        )
        .into());
    }
    let auto_note = (uses_table && opts.backend == Backend::Auto).then_some(
        " (auto: the plan's slip look-up table (controller.table_*) is only on the CPU reference)",
    );
    let (_, mut backend_info) = match auto_note {
        Some(note) => {
            let (r, mut info) = integrate(&[], dt, Backend::Cpu)?;
            info.description += note;
            (r, info)
        }
        None => integrate(&[], dt, opts.backend)?,
    };
    let backend = match opts.backend {
        Backend::Auto if backend_info.kind.starts_with("cpu") => Backend::Cpu,
        Backend::Auto => Backend::Gpu,
        b => b,
    };
    let batch_size = opts.batch_size.max(1);
    let est = estimate(plan, dt, selected.len(), batch_size);
    let commit = git_commit();
    let parts = ManifestParts {
        plan,
        plan_id: &pid,
        shard: opts.shard,
        step: &step,
        backend_requested: opts.backend,
        selected: selected.len(),
        estimate: &est,
        commit: &commit,
    };

    let dir = &opts.out;
    let manifest_p = dir.join(MANIFEST);
    let journal_p = dir.join(JOURNAL);
    let old = read_json(&manifest_p)?;
    let has_journal = journal_p.exists();
    if (old.is_some() || has_journal || dir.join(METRICS).exists()) && !opts.resume {
        let what = if old.is_some() {
            MANIFEST
        } else if has_journal {
            JOURNAL
        } else {
            METRICS
        };
        return Err(RunError::Exists {
            path: dir.clone(),
            what: what.into(),
        });
    }
    let mut sessions: Vec<Json> = Vec::new();
    if let Some(m) = &old {
        let (their, their_shard) = (
            m["plan_id"].as_str().unwrap_or(""),
            m["shard"].as_str().map(str::to_string),
        );
        if their != pid {
            return Err(RunError::Mismatch {
                path: dir.clone(),
                what: format!("it holds plan {their}, this grid gives plan {pid}: the grid, the step or the parameter defaults changed; use another --out"),
            });
        }
        if their_shard != opts.shard.map(|s| s.to_string()) {
            return Err(RunError::Mismatch {
                path: dir.clone(),
                what: format!(
                    "it was run as shard {}, not {}",
                    their_shard.as_deref().unwrap_or("none"),
                    opts.shard.map_or("none".into(), |s| s.to_string())
                ),
            });
        }
        sessions = m["sessions"].as_array().cloned().unwrap_or_default();
        if m["state"] == "complete" && !has_journal {
            let counts: BTreeMap<String, usize> =
                serde_json::from_value(m["status_counts"].clone()).unwrap_or_default();
            return Ok(RunReport {
                out: dir.clone(),
                state: RunState::Complete,
                plan_instances: plan.len(),
                selected: selected.len(),
                done_before: selected.len(),
                ran: 0,
                counts,
                backend: None,
                step: Some(step),
                timings,
            });
        }
    }
    fs::create_dir_all(dir).map_err(io_err(dir))?;
    let (mut entries, dropped_tail) = if has_journal {
        let j = read_journal(&journal_p, &head, &position)?;
        let f = OpenOptions::new()
            .write(true)
            .open(&journal_p)
            .map_err(io_err(&journal_p))?;
        f.set_len(j.valid_len).map_err(io_err(&journal_p))?;
        f.sync_all().map_err(io_err(&journal_p))?;
        if j.valid_len == 0 {
            let mut f = OpenOptions::new()
                .append(true)
                .open(&journal_p)
                .map_err(io_err(&journal_p))?;
            append_durably(&mut f, &journal_p, head.as_bytes())?;
        }
        (j.entries, j.dropped_tail)
    } else {
        let mut f = File::create(&journal_p).map_err(io_err(&journal_p))?;
        append_durably(&mut f, &journal_p, head.as_bytes())?;
        (HashMap::new(), false)
    };
    let mut journal = OpenOptions::new()
        .append(true)
        .open(&journal_p)
        .map_err(io_err(&journal_p))?;
    let mut journal_len = journal.seek(SeekFrom::End(0)).map_err(io_err(&journal_p))?;

    let done_before = entries.len();
    let pending: Vec<usize> = selected
        .iter()
        .copied()
        .filter(|k| !entries.contains_key(&ids[*k]))
        .collect();
    let batches = pending.len().div_ceil(batch_size);
    let session_start = now_unix();
    let mut counts = tally(entries.values().map(|e| LABELS[e.label as usize]));
    let running = manifest(
        &parts,
        &backend_info,
        "running",
        entries.len(),
        &counts,
        &[],
        &sessions,
    );
    write_json(&manifest_p, &running)?;
    on(&Event::Started {
        name: &plan.name,
        selected: selected.len(),
        done_before,
        to_run: pending.len(),
        batches,
        batch_size,
        step: &step,
        backend: &backend_info,
        estimate: &est,
        dropped_tail,
    });

    let t_loop = Instant::now();
    let mut ran = 0usize;
    let mut interrupted = false;
    for (b, chunk) in pending.chunks(batch_size).enumerate() {
        if opts.stop.as_ref().is_some_and(|s| s.load(Ordering::SeqCst)) {
            interrupted = true;
            on(&Event::Stopping {
                done: ran,
                to_run: pending.len(),
            });
            break;
        }
        let t = Instant::now();
        let prepared: Vec<Result<Instance, String>> =
            chunk.par_iter().map(|&k| prepare(plan, k)).collect();
        let mut ok = Vec::with_capacity(prepared.len());
        let mut slots: Vec<Result<usize, String>> = Vec::with_capacity(prepared.len());
        for r in prepared {
            match r {
                Ok(i) => {
                    slots.push(Ok(ok.len()));
                    ok.push(i);
                }
                Err(e) => slots.push(Err(e)),
            }
        }
        timings.prepare += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let (mut results, info) = integrate(&ok, dt, backend)?;
        backend_info = info;
        if let Some(note) = auto_note {
            backend_info.description += note;
        }
        timings.integrate += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let mut buf = String::new();
        for (&k, slot) in chunk.iter().zip(slots) {
            let r = match slot {
                Ok(i) => std::mem::replace(
                    &mut results[i],
                    InstanceResult {
                        status: InstanceStatus::Completed,
                        windows: vec![],
                        steps: 0,
                    },
                ),
                Err(reason) => InstanceResult {
                    status: InstanceStatus::Infeasible { reason },
                    windows: vec![],
                    steps: 0,
                },
            };
            let line = serde_json::to_string(&json!({
                "id": id_hex(ids[k]),
                "label": r.status.label(),
                "status": r.status,
                "steps": r.steps,
                "rows": instance_rows(plan, k, ids[k], &r, &bounds),
            }))
            .expect("JSON")
                + "\n";
            entries.insert(
                ids[k],
                Entry {
                    offset: journal_len + buf.len() as u64,
                    len: line.len() as u32,
                    label: label_code(r.status.label()),
                },
            );
            *counts.entry(r.status.label().to_string()).or_insert(0) += 1;
            buf.push_str(&line);
        }
        append_durably(&mut journal, &journal_p, buf.as_bytes())?;
        journal_len += buf.len() as u64;
        timings.write += t.elapsed().as_secs_f64();
        ran += chunk.len();
        on(&Event::Batch {
            batch: b + 1,
            batches,
            done: ran,
            to_run: pending.len(),
            elapsed_s: t_loop.elapsed().as_secs_f64(),
            counts: &counts,
        });
    }
    drop(journal);

    let session = |timings: &Timings, interrupted: bool| {
        json!({
            "started_unix": session_start,
            "backend": backend_info,
            "ran": ran,
            "interrupted": interrupted,
            "timings_s": timings,
        })
    };
    if interrupted {
        sessions.push(session(&timings, true));
        write_json(
            &manifest_p,
            &manifest(
                &parts,
                &backend_info,
                "interrupted",
                entries.len(),
                &counts,
                &[],
                &sessions,
            ),
        )?;
        return Ok(RunReport {
            out: dir.clone(),
            state: RunState::Interrupted,
            plan_instances: plan.len(),
            selected: selected.len(),
            done_before,
            ran,
            counts,
            backend: Some(backend_info),
            step: Some(step),
            timings,
        });
    }

    on(&Event::Finalizing);
    let t = Instant::now();
    let mut stats = Stats::new(&hdr);
    let mut src = File::open(&journal_p).map_err(io_err(&journal_p))?;
    write_streamed(&dir.join(METRICS), |w| {
        w.write_all((hdr.join(",") + "\n").as_bytes())
            .map_err(io_err(&dir.join(METRICS)))?;
        let mut line = Vec::new();
        for &k in &selected {
            let e = &entries[&ids[k]];
            src.seek(SeekFrom::Start(e.offset))
                .map_err(io_err(&journal_p))?;
            line.resize(e.len as usize, 0);
            src.read_exact(&mut line).map_err(io_err(&journal_p))?;
            let v: Json = serde_json::from_slice(&line).map_err(|err| RunError::Corrupt {
                path: journal_p.clone(),
                line: 0,
                reason: err.to_string(),
            })?;
            stats.instance(&v);
            for row in v["rows"].as_array().into_iter().flatten() {
                let row = row.as_str().unwrap_or_default();
                stats.row(row);
                w.write_all(row.as_bytes())
                    .and_then(|_| w.write_all(b"\n"))
                    .map_err(io_err(&dir.join(METRICS)))?;
            }
        }
        Ok(())
    })?;
    timings.finalize = t.elapsed().as_secs_f64();
    sessions.push(session(&timings, false));
    let m = manifest(
        &parts,
        &backend_info,
        "complete",
        entries.len(),
        &stats.counts,
        &stats.problems,
        &sessions,
    );
    write_json(&manifest_p, &m)?;
    let summary = summary_md(&m, &stats);
    crate::export::write_atomic(&dir.join(SUMMARY), summary.as_bytes())
        .map_err(io_err(&dir.join(SUMMARY)))?;
    fs::remove_file(&journal_p).map_err(io_err(&journal_p))?;
    Ok(RunReport {
        out: dir.clone(),
        state: RunState::Complete,
        plan_instances: plan.len(),
        selected: selected.len(),
        done_before,
        ran,
        counts: stats.counts,
        backend: Some(backend_info),
        step: Some(step),
        timings,
    })
}

// ---------------------------------------------------------------------------------------------
// Summary
// ---------------------------------------------------------------------------------------------

const SUMMARY_METRICS: &[&str] = &[
    "fuel_index",
    "nvh_index",
    "loss_power_w",
    "slip_err_rms_rpm",
    "stick_fraction",
    "end_stop_fraction",
];

/// Status counts, problems and metric ranges, gathered while metrics.csv is written.
struct Stats {
    counts: BTreeMap<String, usize>,
    problems: Vec<Json>,
    status_col: usize,
    cols: Vec<(String, usize)>,
    ranges: Vec<(f64, f64, usize)>,
}

impl Stats {
    fn new(header: &[String]) -> Self {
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
            status_col: header.iter().position(|h| h == "status").unwrap_or(0),
            ranges: vec![(f64::INFINITY, f64::NEG_INFINITY, 0); cols.len()],
            cols,
        }
    }
    fn instance(&mut self, v: &Json) {
        let label = v["label"].as_str().unwrap_or("?").to_string();
        if label != "completed" && self.problems.len() < MAX_PROBLEMS_LISTED {
            self.problems
                .push(json!({ "id": v["id"], "status": v["status"] }));
        }
        *self.counts.entry(label).or_insert(0) += 1;
    }
    /// Counts a merged instance from its first row.
    fn instance_row(&mut self, row: &str) {
        let label = row
            .split(',')
            .nth(self.status_col)
            .unwrap_or("?")
            .to_string();
        *self.counts.entry(label).or_insert(0) += 1;
    }
    fn row(&mut self, row: &str) {
        let cells: Vec<&str> = row.split(',').collect();
        if cells.get(self.status_col) != Some(&"completed") {
            return;
        }
        for ((_, c), r) in self.cols.iter().zip(self.ranges.iter_mut()) {
            if let Some(x) = cells.get(*c).and_then(|s| s.parse::<f64>().ok()) {
                r.0 = r.0.min(x);
                r.1 = r.1.max(x);
                r.2 += 1;
            }
        }
    }
}

fn summary_md(m: &Json, stats: &Stats) -> String {
    let mut s = format!("# Sweep `{}`\n\n", m["name"].as_str().unwrap_or("?"));
    if let Some(d) = m["description"].as_str() {
        s.push_str(&format!("{d}\n\n"));
    }
    let inst = &m["instances"];
    s.push_str(&format!(
        "Grid `{}`{}, plan {}. {} instances{}.\n\n",
        m["grid_file"].as_str().unwrap_or("?"),
        m["shard"]
            .as_str()
            .map(|x| format!(", shard {x}"))
            .unwrap_or_default(),
        m["plan_id"].as_str().unwrap_or("?"),
        inst["selected"],
        if inst["selected"] != inst["plan"] {
            format!(" of {}", inst["plan"])
        } else {
            String::new()
        },
    ));
    s.push_str(&format!(
        "- scenario: {}\n- step: {} s ({})\n- backend: {} ({})\n- tool: {}{}\n\n",
        serde_json::from_value::<Scenario>(m["scenario"].clone())
            .map_or_else(|_| m["scenario"].to_string(), |sc| scenario_text(&sc)),
        m["step"]["dt_s"],
        m["step"]["source"].as_str().unwrap_or("?"),
        m["backend"]["kind"].as_str().unwrap_or("?"),
        m["backend"]["description"].as_str().unwrap_or("?"),
        m["tool"].as_str().unwrap_or("?"),
        m["git_commit"]
            .as_str()
            .map(|c| format!(", commit {c}"))
            .unwrap_or_default(),
    ));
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
    let t = &m["timings_s"];
    s.push_str(&format!(
        "\nTimings (s, all sessions): plan {:.3}, step {:.3}, prepare {:.3}, integrate {:.3}, write {:.3}, finalize {:.3}.\n",
        t["plan"].as_f64().unwrap_or(0.0),
        t["step"].as_f64().unwrap_or(0.0),
        t["prepare"].as_f64().unwrap_or(0.0),
        t["integrate"].as_f64().unwrap_or(0.0),
        t["write"].as_f64().unwrap_or(0.0),
        t["finalize"].as_f64().unwrap_or(0.0),
    ));
    if !stats.problems.is_empty() {
        s.push_str("\nInstances that did not complete (first 20; all in manifest.json):\n\n");
        for p in stats.problems.iter().take(20) {
            s.push_str(&format!(
                "- `{}`: {}\n",
                p["id"].as_str().unwrap_or("?"),
                p["status"]
            ));
        }
    }
    s.push_str("\nRows: `metrics.csv`, one per instance × window; empty cells are metrics a window did not produce.\n");
    s
}

// ---------------------------------------------------------------------------------------------
// Merge
// ---------------------------------------------------------------------------------------------

/// One shard's metrics.csv, read instance by instance (its rows are in plan order).
struct ShardRows {
    dir: PathBuf,
    lines: io::Lines<BufReader<File>>,
    pending: Option<String>,
}

impl ShardRows {
    /// The next instance's id and rows.
    fn next(&mut self) -> Result<Option<(u64, Vec<String>)>, RunError> {
        let path = self.dir.join(METRICS);
        let first = match self.pending.take() {
            Some(l) => l,
            None => match self.lines.next() {
                Some(l) => l.map_err(io_err(&path))?,
                None => return Ok(None),
            },
        };
        let id_of = |l: &str| {
            l.split(',')
                .next()
                .and_then(|s| u64::from_str_radix(s, 16).ok())
        };
        let id = id_of(&first).ok_or_else(|| {
            RunError::Merge(format!("{}: a row without an instance id", path.display()))
        })?;
        let mut rows = vec![first];
        for l in self.lines.by_ref() {
            let l = l.map_err(io_err(&path))?;
            if id_of(&l) == Some(id) {
                rows.push(l);
            } else {
                self.pending = Some(l);
                break;
            }
        }
        Ok(Some((id, rows)))
    }
}

/// Merges complete shard folders of one plan into `out`; the result equals an unsharded run.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<RunReport, RunError> {
    let t0 = Instant::now();
    if dirs.is_empty() {
        return Err(RunError::Merge("no folders given".into()));
    }
    if out.join(MANIFEST).exists() || out.join(JOURNAL).exists() {
        return Err(RunError::Exists {
            path: out.to_path_buf(),
            what: MANIFEST.into(),
        });
    }
    let mut manifests = Vec::new();
    for d in dirs {
        let m = read_json(&d.join(MANIFEST))?.ok_or_else(|| {
            RunError::Merge(format!(
                "{} has no {MANIFEST}: not a results folder",
                d.display()
            ))
        })?;
        if m["state"] != "complete" {
            return Err(RunError::Merge(format!(
                "{} is not complete (state {}); finish it with `sweep run … --resume` first",
                d.display(),
                m["state"]
            )));
        }
        if m["plan_id"] != manifests.first().map_or(&m, |f: &Json| f)["plan_id"] {
            return Err(RunError::Merge(format!(
                "{} holds plan {}, {} holds plan {}: not shards of one grid",
                d.display(),
                m["plan_id"],
                dirs[0].display(),
                manifests[0]["plan_id"]
            )));
        }
        manifests.push(m);
    }
    let m0 = &manifests[0];
    let pid = m0["plan_id"].as_str().unwrap_or_default().to_string();
    let plan = SweepPlan::parse(
        m0["grid"].as_str().unwrap_or_default(),
        m0["grid_file"].as_str().unwrap_or("grid.toml"),
    )?;
    let dt = m0["step"]["dt_s"]
        .as_f64()
        .ok_or_else(|| RunError::Merge("the manifest has no step".into()))?;
    let ids = plan.ids(dt);
    if plan_id(&ids) != pid {
        return Err(RunError::Merge(format!(
            "the grid in {} gives plan {} with this version of sweep, not {pid}",
            dirs[0].display(),
            plan_id(&ids)
        )));
    }
    let index: HashMap<u64, usize> = ids.iter().enumerate().map(|(k, &id)| (id, k)).collect();
    let hdr = header(&plan);
    let head_line = hdr.join(",");
    let mut readers = Vec::new();
    for d in dirs {
        let path = d.join(METRICS);
        let mut lines = BufReader::new(File::open(&path).map_err(io_err(&path))?).lines();
        let h = lines
            .next()
            .transpose()
            .map_err(io_err(&path))?
            .unwrap_or_default();
        if h != head_line {
            return Err(RunError::Merge(format!(
                "{} has other columns than this plan's",
                path.display()
            )));
        }
        readers.push(ShardRows {
            dir: d.clone(),
            lines,
            pending: None,
        });
    }
    fs::create_dir_all(out).map_err(io_err(out))?;
    let mut stats = Stats::new(&hdr);
    let mut seen = 0usize;
    write_streamed(&out.join(METRICS), |w| {
        let wpath = out.join(METRICS);
        w.write_all((head_line.clone() + "\n").as_bytes()).map_err(io_err(&wpath))?;
        // k-way merge by plan index.
        let mut heap = BinaryHeap::new();
        let mut heads: Vec<Option<(u64, Vec<String>)>> = Vec::new();
        let readers_dir = |r: usize| dirs[r].display().to_string();
        let push = |r: usize, head: &Option<(u64, Vec<String>)>, heap: &mut BinaryHeap<std::cmp::Reverse<(usize, usize)>>| -> Result<(), RunError> {
            if let Some((id, _)) = head {
                let k = *index.get(id).ok_or_else(|| RunError::Merge(format!("{}: instance {} is not part of the plan", readers_dir(r), id_hex(*id))))?;
                heap.push(std::cmp::Reverse((k, r)));
            }
            Ok(())
        };
        for (r, rd) in readers.iter_mut().enumerate() {
            let h = rd.next()?;
            push(r, &h, &mut heap)?;
            heads.push(h);
        }
        let mut last: Option<(usize, Vec<String>)> = None;
        while let Some(std::cmp::Reverse((k, r))) = heap.pop() {
            let (_, rows) = heads[r].take().expect("a head for each heap entry");
            match &last {
                Some((lk, lrows)) if *lk == k => {
                    if *lrows != rows {
                        return Err(RunError::Merge(format!("instance {} appears twice with different rows ({})", id_hex(ids[k]), readers_dir(r))));
                    }
                }
                Some((lk, _)) if *lk > k => return Err(RunError::Merge(format!("{}: rows are not in plan order", readers_dir(r)))),
                _ => {
                    stats.instance_row(&rows[0]);
                    for row in &rows {
                        stats.row(row);
                        w.write_all(row.as_bytes()).and_then(|_| w.write_all(b"\n")).map_err(io_err(&wpath))?;
                    }
                    seen += 1;
                    last = Some((k, rows));
                }
            }
            let h = readers[r].next()?;
            if let Some((_, _)) = &h {
                let id = h.as_ref().map(|x| x.0).unwrap_or_default();
                let nk = index.get(&id).copied().unwrap_or(usize::MAX);
                if nk < k {
                    return Err(RunError::Merge(format!("{}: rows are not in plan order", readers_dir(r))));
                }
            }
            push(r, &h, &mut heap)?;
            heads[r] = h;
        }
        if seen != ids.len() {
            let shards: Vec<String> = manifests.iter().map(|m| m["shard"].as_str().unwrap_or("all").to_string()).collect();
            return Err(RunError::Merge(format!(
                "{} of {} instances are missing (folders hold shards {}); merge every shard of the plan",
                ids.len() - seen,
                ids.len(),
                shards.join(", ")
            )));
        }
        Ok(())
    })
    .inspect_err(|_| {
        let _ = fs::remove_dir(out); // only if this merge created it and it is still empty
    })?;
    let mut problems: Vec<Json> = manifests
        .iter()
        .flat_map(|m| m["problems"].as_array().cloned().unwrap_or_default())
        .collect();
    problems.sort_by_key(|p| {
        p["id"]
            .as_str()
            .and_then(|s| u64::from_str_radix(s, 16).ok())
            .and_then(|id| index.get(&id).copied())
    });
    problems.truncate(MAX_PROBLEMS_LISTED);
    stats.problems = problems.clone();
    let mut sessions = Vec::new();
    for (d, m) in dirs.iter().zip(&manifests) {
        for s in m["sessions"].as_array().into_iter().flatten() {
            let mut s = s.clone();
            s["from"] = json!({ "dir": d.display().to_string(), "shard": m["shard"] });
            sessions.push(s);
        }
    }
    let mut total = Timings::default();
    for s in &sessions {
        total.add(&Timings::from_json(&s["timings_s"]));
    }
    total.finalize += t0.elapsed().as_secs_f64();
    let mut m = m0.clone();
    m["shard"] = Json::Null;
    m["instances"] = json!({ "plan": ids.len(), "selected": ids.len(), "finished": seen });
    m["status_counts"] = json!(stats.counts);
    m["problems"] = json!(problems);
    m["problems_truncated"] = json!(
        stats
            .counts
            .iter()
            .filter(|(k, _)| *k != "completed")
            .map(|(_, n)| n)
            .sum::<usize>()
            > stats.problems.len()
    );
    m["sessions"] = json!(sessions);
    m["timings_s"] = json!(total);
    m["merged_from"] = json!(dirs.iter().zip(&manifests).map(|(d, mm)| json!({ "dir": d.display().to_string(), "shard": mm["shard"], "backend": mm["backend"] })).collect::<Vec<_>>());
    write_json(&out.join(MANIFEST), &m)?;
    crate::export::write_atomic(&out.join(SUMMARY), summary_md(&m, &stats).as_bytes())
        .map_err(io_err(&out.join(SUMMARY)))?;
    Ok(RunReport {
        out: out.to_path_buf(),
        state: RunState::Complete,
        plan_instances: ids.len(),
        selected: ids.len(),
        done_before: seen,
        ran: 0,
        counts: stats.counts,
        backend: None,
        step: None,
        timings: total,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_partition() {
        assert_eq!(
            "2/3".parse::<Shard>().unwrap(),
            Shard { index: 2, count: 3 }
        );
        for bad in ["0/3", "4/3", "x/3", "3", "1/0"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
        let shards: Vec<Shard> = (1..=3).map(|k| Shard { index: k, count: 3 }).collect();
        for id in [0u64, 1, 2, 77, u64::MAX] {
            assert_eq!(shards.iter().filter(|s| s.contains(id)).count(), 1);
        }
    }

    #[test]
    fn cells() {
        assert_eq!(cell(&json!(150.0)), "150");
        assert_eq!(cell(&json!(0.1)), "0.1");
        assert_eq!(cell(&json!("thesis")), "thesis");
        assert_eq!(cell(&json!([1.0, 2.5])), "[1;2.5]");
        assert_eq!(num(f64::NAN), "");
    }

    #[test]
    fn durations() {
        assert_eq!(human_duration(3.25), "3.2 s");
        assert_eq!(human_duration(125.0), "2 min 05 s");
        assert_eq!(human_duration(7260.0), "2 h 01 min");
    }
}

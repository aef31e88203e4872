//! `manifest.json`: what a results folder is (the grid as given, the plan, the step, the backend,
//! the status counts, the sessions that ran it), as one serde struct. It is written by `sweep run`
//! and `sweep merge` (and `sweep plot` adds [`Manifest::plots`]) and read by `sweep table`,
//! the closed loop, `sweep plot`, `--resume` and the merge, always through [`Manifest::read`].
//!
//! **Versions.** [`SCHEMA_VERSION`] is written into every manifest. A manifest without the field
//! was written before the contract existed (version 0): its fields are the same, and its
//! metrics.csv differs only in writing integral floats without a decimal point (`150` for
//! `150.0`), which the readers parse alike, so it is read as it is. A version newer than this
//! build's is refused with [`ResultsError::NewerSchema`].

use std::collections::BTreeMap;
use std::fs;
use std::io;
use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::Value as Json;

use super::atomic::write_atomic;
use super::error::ResultsError;
use crate::integrate::{Backend, BackendInfo};
use crate::scenario::Scenario;

/// The version of the results contract this build writes (manifest fields, CSV schema, number
/// format). 1: the first typed contract (floats always with a decimal point).
pub const SCHEMA_VERSION: u32 = 1;

/// Where a results folder is in its life cycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FolderState {
    /// A run is going on (or was killed): the journal holds the finished instances.
    Running,
    /// Stopped by Ctrl-C after a batch; `sweep run … --resume` continues it.
    Interrupted,
    /// metrics.csv and summary.md are written.
    Complete,
}

impl std::fmt::Display for FolderState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Running => "running",
            Self::Interrupted => "interrupted",
            Self::Complete => "complete",
        })
    }
}

/// How the step was fixed (the run stage's `StepReport` as stored).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// The integration step, s.
    pub dt_s: f64,
    /// "given", "auto", "default" (the automatic rule, the grid naming no step) or
    /// "default-fallback" (1e-4 s where the rule could not run).
    pub source: String,
    /// The automatic rule's numbers (`dt_s`, `dt_stability_s`, `dt_accuracy_s`, `lambda_max` in
    /// 1/s, `examined`), when it ran.
    pub choice: Option<Json>,
    /// Instances the rule sampled, and how many of them had no equilibrium.
    pub sampled: usize,
    pub sample_infeasible: usize,
    pub first_infeasible: Option<String>,
}

/// What ran a batch: `kind` "cpu-f64" or "gpu-f32", and the adapter or thread count.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BackendRecord {
    pub kind: String,
    pub description: String,
}

impl From<&BackendInfo> for BackendRecord {
    fn from(b: &BackendInfo) -> Self {
        Self {
            kind: b.kind.clone(),
            description: b.description.clone(),
        }
    }
}

/// One factor of the grid: its paths (several for a `[[zip]]` group) and number of values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AxisRecord {
    pub paths: Vec<String>,
    pub values: usize,
    pub zip: bool,
}

/// Instances of the plan, of this shard, and finished.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct InstanceCounts {
    pub plan: usize,
    pub selected: usize,
    pub finished: usize,
}

/// An instance that did not complete: its id and status (`{"status": "non_finite", "t_s": …}`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Problem {
    pub id: String,
    pub status: Json,
}

/// What a run will cost, from the step, the scenario's simulated time and the measured CPU
/// throughput.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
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

/// Time per stage, s.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Timings {
    pub plan: f64,
    pub step: f64,
    /// Opening the backend (adapter and device; nothing on the CPU), on a thread of its own while
    /// `step` and `plan` run. The first batch's shader build is part of `integrate`.
    pub device: f64,
    /// How long the run waited for the device after `step` and `plan` (≤ `device`).
    pub device_wait: f64,
    pub prepare: f64,
    pub integrate: f64,
    pub write: f64,
    pub finalize: f64,
}

impl Timings {
    /// Adds `o` stage by stage.
    pub fn add(&mut self, o: &Timings) {
        self.plan += o.plan;
        self.step += o.step;
        self.device += o.device;
        self.device_wait += o.device_wait;
        self.prepare += o.prepare;
        self.integrate += o.integrate;
        self.write += o.write;
        self.finalize += o.finalize;
    }
}

/// Wall time of what `sweep run` does once the folder is complete, s: the grid's `[table]` stage
/// (its own stages, the closed-loop replays among them) and the plots, which run at the same time
/// as the table (the figures that need the table's files wait for it). Set by `sweep run`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct AfterRunTimings {
    /// `sweep table` as a whole, and its stages.
    pub table: f64,
    pub table_read: f64,
    pub table_fronts: f64,
    pub table_smooth: f64,
    pub closed_loop: f64,
    pub table_write: f64,
    /// The plots, from reading metrics.csv to the last figure (overlapping `table`).
    pub plots: f64,
    /// The plots' wait for the table's files.
    pub plots_wait: f64,
    /// From the start of the `sweep run` command to the end of the plots.
    pub total: f64,
}

/// Instance-steps: common-grid RK4 steps, split at each instance's measuring start
/// ([`crate::metrics::Settling::steps`]; the grid step the start falls in counts as settling).
/// A step cut into sub-steps at located events counts once (sub-steps are not counted). A steady
/// instance that never began measuring counts all its steps as settling; a ramp has no settling
/// phase and counts every step as measuring (the stretches between its windows included).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct WorkCounts {
    pub settling: u64,
    pub measuring: u64,
}

impl WorkCounts {
    /// The split of one instance's `steps` (grid steps completed, `InstanceResult::steps`) at
    /// `settle_steps` (`Settling::steps`, `None` before measuring began) of a steady run
    /// (`steady`) or a ramp.
    pub fn of_instance(steps: u64, settle_steps: Option<u64>, steady: bool) -> Self {
        let settling = match settle_steps {
            Some(n) => n.min(steps),
            None if steady => steps,
            None => 0,
        };
        Self {
            settling,
            measuring: steps - settling,
        }
    }

    pub fn total(&self) -> u64 {
        self.settling + self.measuring
    }

    /// Adds `o` phase by phase.
    pub fn add(&mut self, o: &Self) {
        self.settling += o.settling;
        self.measuring += o.measuring;
    }

    /// The larger of each phase.
    pub fn max(&mut self, o: &Self) {
        self.settling = self.settling.max(o.settling);
        self.measuring = self.measuring.max(o.measuring);
    }
}

/// The instance-steps of a folder's finished instances, per instance ([`Manifest::instance_steps`]
/// and summary.md): how many integrated (an infeasible instance takes no step and is left out), the
/// sums and the largest of one instance, each phase on its own.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct WorkStats {
    pub instances: u64,
    pub sum: WorkCounts,
    pub max: WorkCounts,
}

impl WorkStats {
    /// Takes one instance's counts (an instance of zero steps is not counted).
    pub fn instance(&mut self, w: &WorkCounts) {
        if w.total() == 0 {
            return;
        }
        self.instances += 1;
        self.sum.add(w);
        self.max.max(w);
    }

    /// Takes another folder's statistics (a merge of shards).
    pub fn merge(&mut self, o: &Self) {
        self.instances += o.instances;
        self.sum.add(&o.sum);
        self.max.max(&o.max);
    }

    /// The mean per instance of (settling, measuring).
    pub fn mean(&self) -> (f64, f64) {
        let n = self.instances.max(1) as f64;
        (self.sum.settling as f64 / n, self.sum.measuring as f64 / n)
    }
}

/// Which shard folder a merged session came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SessionOrigin {
    pub dir: String,
    pub shard: Option<String>,
}

/// One `sweep run`, `--resume` or `sweep merge` session of the folder: its provenance.
///
/// The fields after `timings_s` came with the lock and the journal checksums (issue 15); a
/// folder written before has them absent, read as `None` / 0.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Session {
    /// Start, seconds since the Unix epoch.
    pub started_unix: u64,
    /// What ran the session's instances (kind and adapter or thread count).
    pub backend: BackendRecord,
    /// Instances finished in this session.
    pub ran: usize,
    pub interrupted: bool,
    pub timings_s: Timings,
    /// Set by the merge: the shard folder the session ran in.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from: Option<SessionOrigin>,
    /// "run", "resume" or "merge".
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub command: Option<String>,
    /// `sweep VERSION` of the binary that ran the session.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tool: Option<String>,
    /// The commit that binary was built from (embedded at build time; `-dirty` with local changes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub git_commit: Option<String>,
    /// End, seconds since the Unix epoch.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ended_unix: Option<u64>,
    /// Rows of metrics.csv the session's instances produced (for a merge: rows it wrote).
    #[serde(default)]
    pub rows: usize,
    /// `pid@host` of the session's process (the folder lock's holder).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub process: Option<String>,
    /// Instance-steps the session's instances integrated, settling and measuring ([`WorkCounts`];
    /// a merge integrates none). Absent in folders written before the counts existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub instance_steps: Option<WorkCounts>,
}

/// The grid's `[objectives]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectivesRecord {
    /// Metric columns minimised.
    pub minimise: Vec<String>,
    /// Swept paths the fronts are taken over (empty: the default decision axes).
    #[serde(default)]
    pub decision: Vec<String>,
    /// Hypervolume reference point, one value per objective.
    #[serde(default)]
    pub reference: Option<Vec<f64>>,
    /// Design and calibration axes, window weights, design rule (absent: not a design study).
    #[serde(flatten, default)]
    pub design: crate::grid::DesignSpec,
}

impl From<&crate::grid::ObjectivesSpec> for ObjectivesRecord {
    fn from(o: &crate::grid::ObjectivesSpec) -> Self {
        Self {
            minimise: o.minimise.clone(),
            decision: o.decision.clone(),
            reference: o.reference.clone(),
            design: o.design.clone(),
        }
    }
}

/// The grid's `[table.smooth]` (slips in rpm, `max_step` in rpm per window).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SmoothRecord {
    pub lambda: Option<f64>,
    pub s_min: Option<f64>,
    pub s_max: Option<f64>,
    pub max_step: Option<f64>,
    /// Per table axis: its own λ and rate limit.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub axes: BTreeMap<String, crate::grid::AxisSmoothing>,
}

/// The grid's `[table]`. The rule is kept as text ("min_subject_to" or "knee") so that `sweep
/// table` can say which rule it does not know.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TableRecord {
    pub rule: String,
    #[serde(default)]
    pub minimise: Option<String>,
    /// `(metric, limit)`: `metric ≤ limit`, in file order.
    #[serde(default)]
    pub subject_to: Vec<(String, f64)>,
    #[serde(default)]
    pub smooth: Option<SmoothRecord>,
    /// Whether the QP fills infeasible cells.
    #[serde(default, skip_serializing_if = "crate::grid::Fill::is_none")]
    pub fill: crate::grid::Fill,
}

impl From<&crate::grid::TableSpec> for TableRecord {
    fn from(t: &crate::grid::TableSpec) -> Self {
        Self {
            rule: match t.rule {
                crate::grid::TableRule::MinSubjectTo => "min_subject_to",
                crate::grid::TableRule::Knee => "knee",
            }
            .into(),
            minimise: t.minimise.clone(),
            subject_to: t.subject_to.clone(),
            smooth: t.smooth.as_ref().map(|s| SmoothRecord {
                lambda: s.lambda,
                s_min: s.s_min,
                s_max: s.s_max,
                max_step: s.max_step,
                axes: s.axes.clone(),
            }),
            fill: t.fill,
        }
    }
}

/// The data files of the folder, by role, and the checksum of each as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FilesRecord {
    /// metrics.csv, or metrics.parquet when the run wrote only Parquet (`--format parquet`).
    pub metrics: String,
    pub summary: String,
    /// metrics.parquet when the run wrote it (`--format both` or `parquet`); absent otherwise and
    /// in folders written before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parquet: Option<String>,
    /// FNV-1a 64 (16 hex digits) of each final file by name, as `sweep run` / `sweep merge` wrote
    /// it: `metrics.csv` is verified by `--resume`, the merge and `sweep table`; `summary.md` is
    /// recorded only (`sweep table` appends its section to it). Empty in folders written before.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub fnv1a64: BTreeMap<String, String>,
}

/// FNV-1a 64 of a file's bytes, as 16 hex digits.
pub fn file_fnv1a64(path: &Path) -> io::Result<String> {
    use std::io::Read;
    let mut f = fs::File::open(path)?;
    let mut h = crate::grid::Fnv::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        h.write(&buf[..n]);
    }
    Ok(format!("{:016x}", h.0))
}

/// A shard folder a merged folder was made from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MergedFrom {
    pub dir: String,
    pub shard: Option<String>,
    pub backend: BackendRecord,
}

/// `manifest.json` (see the module docs and docs/results.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`SCHEMA_VERSION`] when written; 0 when read from a folder older than the contract.
    #[serde(default)]
    pub schema_version: u32,
    /// `sweep VERSION`.
    pub tool: String,
    /// The commit the tool was built from (`-dirty` with local changes), if known.
    pub git_commit: Option<String>,
    pub state: FolderState,
    pub name: String,
    pub description: Option<String>,
    /// The grid file as named on the command line, and its text as given.
    pub grid_file: String,
    pub grid: String,
    /// 16 hex digits identifying the plan (all instance ids in order).
    pub plan_id: String,
    /// `K/N` of a shard; `None` for a whole plan (and after a merge).
    pub shard: Option<String>,
    pub scenario: Scenario,
    /// A ramp's windows `[lo, hi]`, rpm; `None` for a steady scenario.
    pub windows_rpm: Option<Vec<[f64; 2]>>,
    pub step: StepRecord,
    pub backend_requested: Backend,
    /// What ran the last batch.
    pub backend: BackendRecord,
    pub axes: Vec<AxisRecord>,
    pub instances: InstanceCounts,
    /// Finished instances per status label.
    pub status_counts: BTreeMap<String, usize>,
    /// The first [`crate::run::MAX_PROBLEMS_LISTED`] instances that did not complete (complete
    /// folders only).
    pub problems: Vec<Problem>,
    /// Whether more did not complete than are listed.
    pub problems_truncated: bool,
    pub estimate: Estimate,
    /// Sum over the sessions.
    pub timings_s: Timings,
    /// The finished instances' instance-steps, per instance (complete folders; absent while
    /// running, and in folders written before the counts or merged from such).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub instance_steps: Option<WorkStats>,
    pub sessions: Vec<Session>,
    pub objectives: Option<ObjectivesRecord>,
    pub table: Option<TableRecord>,
    /// Every parameter at its default or the grid's `[base]` value, before the axes apply (the
    /// JSON form of `DrivelineParams`).
    pub resolved_base: Json,
    /// The parameter file (`[sweep] vehicle`) and maps (`{ file = … }`) the grid's values came
    /// from: path, where it was named, FNV-1a 64 of its bytes, the values it set. Absent when the
    /// grid names none (and in folders written before parameter files existed).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub inputs: Vec<crate::grid::InputFile>,
    pub files: FilesRecord,
    /// Set by the merge: the shard folders, in the order given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub merged_from: Option<Vec<MergedFrom>>,
    /// Set by `sweep plot`: the figures it drew into `plots/` (see docs/results.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plots: Option<Json>,
    /// Set by `sweep run`: the table and plots stages after the run ([`AfterRunTimings`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub after_run_s: Option<AfterRunTimings>,
}

/// The field read before the rest, to refuse a newer schema with its own message.
#[derive(Deserialize)]
struct VersionProbe {
    #[serde(default)]
    schema_version: u32,
}

fn malformed(path: &Path, e: serde_json::Error) -> ResultsError {
    ResultsError::MalformedManifest {
        path: path.to_path_buf(),
        line: e.line(),
        column: e.column(),
        reason: e.to_string(),
    }
}

impl Manifest {
    /// Parses a manifest's text; `path` names it in errors.
    pub fn parse(path: &Path, text: &str) -> Result<Self, ResultsError> {
        let probe: VersionProbe = serde_json::from_str(text).map_err(|e| malformed(path, e))?;
        if probe.schema_version > SCHEMA_VERSION {
            return Err(ResultsError::NewerSchema {
                path: path.to_path_buf(),
                found: probe.schema_version,
                supported: SCHEMA_VERSION,
            });
        }
        serde_json::from_str(text).map_err(|e| malformed(path, e))
    }

    /// Reads `path`.
    pub fn read(path: &Path) -> Result<Self, ResultsError> {
        let text = fs::read_to_string(path).map_err(|e| ResultsError::Io {
            path: path.to_path_buf(),
            source: e,
        })?;
        Self::parse(path, &text)
    }

    /// Reads `path`; `None` when there is no such file.
    pub fn read_if_exists(path: &Path) -> Result<Option<Self>, ResultsError> {
        match fs::read_to_string(path) {
            Ok(t) => Self::parse(path, &t).map(Some),
            Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(ResultsError::Io {
                path: path.to_path_buf(),
                source: e,
            }),
        }
    }

    /// Writes the manifest to `path` atomically, as pretty JSON. Its `schema_version` is kept as
    /// it is (a new manifest has [`SCHEMA_VERSION`]; an older folder's manifest rewritten by
    /// `sweep plot` keeps saying what its CSV files are).
    pub fn write(&self, path: &Path) -> Result<(), ResultsError> {
        let text = serde_json::to_string_pretty(self).expect("a manifest is JSON") + "\n";
        write_atomic(path, text.as_bytes()).map_err(|e| ResultsError::Io {
            path: path.to_path_buf(),
            source: e,
        })
    }

    /// The objectives `[F, N]`: the grid's `[objectives] minimise` when it names two, else
    /// `fuel_index`, `nvh_index`.
    pub fn objective_pair(manifest: Option<&Self>) -> [String; 2] {
        match manifest.and_then(|m| m.objectives.as_ref()) {
            Some(o) if o.minimise.len() == 2 => [o.minimise[0].clone(), o.minimise[1].clone()],
            _ => ["fuel_index".into(), "nvh_index".into()],
        }
    }

    /// Checks the final files of the complete folder `dir` against the checksums recorded in
    /// [`FilesRecord::fnv1a64`] (metrics.csv must exist even in a folder older than the checksums).
    pub fn verify_files(&self, dir: &Path) -> Result<(), ResultsError> {
        let metrics = dir.join(&self.files.metrics);
        if !metrics.exists() {
            return Err(ResultsError::MissingFile { path: metrics });
        }
        for (name, expected) in &self.files.fnv1a64 {
            if *name == self.files.summary {
                continue; // `sweep table` appends to it
            }
            let path = dir.join(name);
            let found = match file_fnv1a64(&path) {
                Ok(h) => h,
                Err(e) if e.kind() == io::ErrorKind::NotFound => {
                    return Err(ResultsError::MissingFile { path })
                }
                Err(source) => return Err(ResultsError::Io { path, source }),
            };
            if found != *expected {
                return Err(ResultsError::Altered {
                    path,
                    expected: expected.clone(),
                    found,
                });
            }
        }
        Ok(())
    }

    /// The number of instances that did not complete.
    pub fn not_completed(&self) -> usize {
        self.status_counts
            .iter()
            .filter(|(k, _)| *k != "completed")
            .map(|(_, n)| n)
            .sum()
    }
}

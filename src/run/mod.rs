//! The run stage: a [`crate::grid::SweepPlan`] run batch by batch into a results folder, with the durable
//! journal, `--resume`, `--shard`, and the merge of shard folders.
//!
//! The boundary: [`crate::grid`] turns text into a plan and knows nothing of files besides the grid;
//! this stage owns everything on disk and the order of work, and [`crate::integrate::integrate`]
//! does the numerics on whichever backend. What the folder's files hold, and how they are written
//! and read, is the contract of [`crate::results`]. Nothing here prints: progress goes to a
//! callback, and `main.rs` decides whether it becomes a terminal line or a log line.
//!
//! A results folder holds, while a run is going on,
//!
//! * `journal.jsonl` — a header line, then one JSON line per finished instance (its id, status and
//!   its rows of metrics.csv). A batch's lines are appended as soon as it returns, in groups of at
//!   most [`batching::JOURNAL_GROUP`] records, each one write and `fsync`ed before the next, so a
//!   SIGKILL loses at most the batch in flight; a torn last line is dropped on `--resume`.
//! * `manifest.json` — written at the start (`"state": "running"`), on Ctrl-C (`"interrupted"`) and
//!   at the end (`"complete"`).
//!
//! and when the run is complete, `metrics.csv` (rows in plan order), `manifest.json` and
//! `summary.md`, each written to a temporary sibling and renamed into place; the journal is then
//! removed. `metrics.csv` exists only in a complete folder.
//!
//! The stage by concept: [`step`] (the step rule, estimates, `sweep plan`), [`rows`] (an instance's
//! rows of metrics.csv), [`batching`] (how many instances a batch holds), [`journal`] (the durable journal and `--resume`), [`execute`] (the batch
//! loop and the manifest it keeps), [`summary`] (summary.md), [`mod@merge`] (shard folders into one).

#![allow(clippy::result_large_err)] // RunError carries a GridError (see grid.rs)

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use serde::Serialize;

use crate::integrate::{Backend, BackendInfo};

pub mod batching;
pub mod error;
pub mod execute;
pub mod journal;
pub mod lock;
pub mod merge;
pub mod rows;
pub mod step;
pub mod summary;
pub mod tip_in;

pub use crate::results::manifest::{AfterRunTimings, Estimate, Timings};
pub use crate::results::{JOURNAL, MANIFEST, METRICS, SUMMARY};
pub use error::RunError;
pub use execute::run;
pub use journal::plan_id;
pub use merge::merge;
pub use rows::{header, id_hex};
pub use step::{
    check_size, estimate, human_duration, plan_report, resolve_step, sample_indices, PlanReport,
    StepReport, MAX_INSTANCE_STEPS,
};
pub use summary::RowFlags;

/// Instances examined by the automatic step rule (evenly spaced over the plan, plus the fastest).
pub const STEP_SAMPLE: usize = 64;

/// Measured throughput of the CPU f64 reference, RK4 steps of one instance per second per thread:
/// `sweep run grids/quick.toml --backend cpu` (48 instances × 59 600 steps = 2.86e6) took 2.5 s of
/// CPU time on the development VM (2 cores, release build): 1.1e6, rounded down. Used only for
/// estimates; the GPU has no figure yet.
pub const CPU_STEPS_PER_S_PER_THREAD: f64 = 1.0e6;

/// Memory per instance in flight (compiled plant, state, RK4 work, accumulators), bytes; an estimate.
pub const INSTANCE_BYTES: f64 = 16.0 * 1024.0;

/// Seconds between [`Event::Progress`] reports within a batch.
pub const PROGRESS_INTERVAL_S: f64 = 0.25;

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
    /// Whether instance `id` belongs to this shard.
    pub fn contains(&self, id: u64) -> bool {
        id % self.count == self.index - 1
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// A `--shard` value that is not `K/N` with 1 ≤ K ≤ N.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{0}` is not a shard: expected K/N with 1 ≤ K ≤ N (e.g. 2/8, or $SLURM_ARRAY_TASK_ID/$N)")]
pub struct ShardError(pub String);

impl std::str::FromStr for Shard {
    type Err = ShardError;
    fn from_str(s: &str) -> Result<Self, ShardError> {
        let bad = || ShardError(s.to_string());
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

/// Records `after` (the table and plots stages of `sweep run`) in the complete folder `dir`'s
/// manifest ([`crate::results::Manifest::after_run_s`], rewritten atomically).
pub fn record_after_run(dir: &std::path::Path, after: AfterRunTimings) -> Result<(), RunError> {
    let p = dir.join(MANIFEST);
    let mut m = crate::results::Manifest::read(&p)?;
    m.after_run_s = Some(after);
    m.write(&p)?;
    Ok(())
}

/// How to run a plan.
#[derive(Clone, Debug)]
pub struct RunOptions {
    pub out: PathBuf,
    pub backend: Backend,
    /// Whether `backend` was asked for explicitly (`--backend`). A resume without it continues
    /// on the backend the folder's rows were made with; with it, on the one asked for (each
    /// session records its own).
    pub backend_explicit: bool,
    pub resume: bool,
    pub shard: Option<Shard>,
    /// `--batch`; `None`: the grid's `[sweep] batch`, else sized for the backend ([`batching`]).
    pub batch: Option<usize>,
    /// Which files hold the metrics: metrics.csv, metrics.parquet or both.
    pub format: crate::results::TableFormat,
    /// Run a grid above [`step::MAX_INSTANCE_STEPS`] (`--force`).
    pub force: bool,
    /// Set (e.g. by a SIGINT handler) to stop after the batch in flight.
    pub stop: Option<Arc<AtomicBool>>,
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
        batch: &'a batching::BatchChoice,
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
    /// Instances finished so far within the batch in flight (`done` counts this session's
    /// instances, earlier batches included); sent while a batch integrates, at most every
    /// [`PROGRESS_INTERVAL_S`].
    Progress {
        batch: usize,
        batches: usize,
        done: usize,
        to_run: usize,
        elapsed_s: f64,
    },
    /// A resume runs on another backend than the folder's rows were made with (`--backend`).
    BackendSwitch {
        began: &'a str,
        now: &'a str,
    },
    Stopping {
        done: usize,
        to_run: usize,
    },
    Finalizing,
}

/// The outcome of [`run`] or [`merge()`].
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
    /// Completed rows not at their operating point or not settled (counted as metrics.csv is
    /// written: none for a folder that was already complete, whose summary.md has them).
    pub flags: RowFlags,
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
    fn durations() {
        assert_eq!(human_duration(3.25), "3.2 s");
        assert_eq!(human_duration(125.0), "2 min 05 s");
        assert_eq!(human_duration(7260.0), "2 h 01 min");
    }
}

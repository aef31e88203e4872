//! `sweep merge`: complete shard folders of one plan into one folder equal to an unsharded
//! run (rows in plan order, status counts, problems and sessions of all shards).

use std::collections::{BinaryHeap, HashMap};
use std::fs::{self, File};
use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::time::Instant;

use super::error::io_err;
use super::execute::{
    command_line, files_record, git_commit, metrics_file_columns, now_unix, process_tag,
    tool_version,
};
use super::journal::plan_id;
use super::lock::FolderLock;
use super::rows::{header, id_hex};
use super::summary::{summary_md, Stats};
use super::MAX_PROBLEMS_LISTED;
use super::{RunError, RunReport, RunState, Timings, JOURNAL, MANIFEST, METRICS, SUMMARY};
use crate::grid::SweepPlan;
use crate::results::manifest::{BackendRecord, InstanceCounts, MergedFrom, Session, SessionOrigin};
use crate::results::schema::{cell_problem, metrics_types, ColumnType};
use crate::results::{
    write_atomic, CsvReader, FolderState, Manifest, ResultsError, TableFiles, TableFormat,
    METRICS_PARQUET,
};

/// A shard's instance: its id and its rows of metrics.csv as cells.
type InstanceRows = (u64, Vec<Vec<String>>);

/// One shard's metrics.csv, read instance by instance (its rows are in plan order), every cell
/// checked against its column's type.
struct ShardRows {
    rows: CsvReader<BufReader<File>>,
    /// The type of each column.
    types: Vec<ColumnType>,
    /// The first row of the next instance, read ahead.
    pending: Option<Vec<String>>,
}

/// Refuses a file that does not end with a newline (cut mid-row: a full disk, a copy cut short),
/// naming its last line.
fn ends_with_newline(path: &Path) -> Result<(), RunError> {
    let bytes = fs::read(path).map_err(io_err(path))?;
    if bytes.last().is_some_and(|&b| b != b'\n') {
        let line = bytes.iter().filter(|&&b| b == b'\n').count() as u64 + 1;
        return Err(ResultsError::CutShort {
            path: path.to_path_buf(),
            line,
        }
        .into());
    }
    Ok(())
}

impl ShardRows {
    /// Moves to the next row and checks its cells; `false` at the end.
    fn advance(&mut self) -> Result<bool, RunError> {
        if !self.rows.advance()? {
            return Ok(false);
        }
        for (c, kind) in self.types.iter().enumerate() {
            if let Some(reason) = cell_problem(*kind, self.rows.cell(c)) {
                return Err(ResultsError::BadCell {
                    path: self.rows.path().to_path_buf(),
                    line: self.rows.line(),
                    column: self.rows.header()[c].clone(),
                    reason,
                }
                .into());
            }
        }
        Ok(true)
    }

    /// The next instance's id and rows.
    fn next(&mut self) -> Result<Option<InstanceRows>, RunError> {
        let first = match self.pending.take() {
            Some(r) => r,
            None if self.advance()? => self.rows.row(),
            None => return Ok(None),
        };
        let id_of = |r: &[String]| r.first().and_then(|s| u64::from_str_radix(s, 16).ok());
        let id = id_of(&first).ok_or_else(|| {
            RunError::Merge(format!(
                "{}:{}: a row without an instance id",
                self.rows.path().display(),
                self.rows.line()
            ))
        })?;
        let mut rows = vec![first];
        while self.advance()? {
            let r = self.rows.row();
            if id_of(&r) == Some(id) {
                rows.push(r);
            } else {
                self.pending = Some(r);
                break;
            }
        }
        Ok(Some((id, rows)))
    }
}

/// Merges complete shard folders of one plan into `out`, its metrics in `format`; the result
/// equals an unsharded run. The shards are read from their metrics.csv.
pub fn merge(dirs: &[PathBuf], out: &Path, format: TableFormat) -> Result<RunReport, RunError> {
    let t0 = Instant::now();
    if dirs.is_empty() {
        return Err(RunError::Merge("no folders given".into()));
    }
    // As `sweep run` does: a folder holding results (with or without a manifest) is not written.
    let taken = |out: &Path| {
        [MANIFEST, JOURNAL, METRICS, METRICS_PARQUET, SUMMARY]
            .into_iter()
            .find(|f| out.join(f).exists())
    };
    if let Some(what) = taken(out) {
        return Err(RunError::Exists {
            path: out.to_path_buf(),
            what: what.into(),
        });
    }
    let created_out = !out.exists();
    fs::create_dir_all(out).map_err(io_err(out))?;
    let lock = FolderLock::acquire(out, &command_line())?;
    crate::results::remove_temp_siblings(out).map_err(io_err(out))?;
    if let Some(what) = taken(out) {
        return Err(RunError::Exists {
            path: out.to_path_buf(),
            what: what.into(),
        });
    }
    let started = now_unix();
    let merged = merge_locked(dirs, out, format, t0, started);
    drop(lock);
    if merged.is_err() && created_out {
        let _ = fs::remove_dir(out); // only if this merge created it and it is still empty
    }
    merged
}

/// [`merge`] with `out` locked.
fn merge_locked(
    dirs: &[PathBuf],
    out: &Path,
    format: TableFormat,
    t0: Instant,
    started: u64,
) -> Result<RunReport, RunError> {
    let mut manifests: Vec<Manifest> = Vec::new();
    for d in dirs {
        let m = Manifest::read_if_exists(&d.join(MANIFEST))?.ok_or_else(|| {
            RunError::Merge(format!(
                "{} has no {MANIFEST}: not a results folder",
                d.display()
            ))
        })?;
        if m.state != FolderState::Complete {
            return Err(RunError::Merge(format!(
                "{} is not complete (state \"{}\"); finish it with `sweep run … --resume` first",
                d.display(),
                m.state
            )));
        }
        m.verify_files(d)?;
        if m.files.metrics != METRICS {
            return Err(RunError::Merge(format!(
                "{} holds no {METRICS} (written with --format parquet): the merge reads each shard's {METRICS}; run the shards with --format csv or both",
                d.display()
            )));
        }
        if let Some(first) = manifests.first() {
            if m.plan_id != first.plan_id {
                return Err(RunError::Merge(format!(
                    "{} holds plan \"{}\", {} holds plan \"{}\": not shards of one grid",
                    d.display(),
                    m.plan_id,
                    dirs[0].display(),
                    first.plan_id
                )));
            }
        }
        manifests.push(m);
    }
    let m0 = &manifests[0];
    let pid = m0.plan_id.clone();
    let plan = SweepPlan::parse(&m0.grid, &m0.grid_file)?;
    let dt = m0.step.dt_s;
    let ids = plan.ids(dt);
    if plan_id(&ids) != pid {
        return Err(RunError::Merge(format!(
            "the grid in {} gives plan {} with this version of sweep, not {pid}{}",
            dirs[0].display(),
            plan_id(&ids),
            crate::grid::changed_inputs(&m0.grid, &m0.inputs, &plan)
                .map(|c| format!(": {c}"))
                .unwrap_or_default()
        )));
    }
    let index: HashMap<u64, usize> = ids.iter().enumerate().map(|(k, &id)| (id, k)).collect();
    let hdr = header(&plan);
    let mut readers = Vec::new();
    for d in dirs {
        let path = d.join(METRICS);
        ends_with_newline(&path)?;
        let rows = CsvReader::open(&path)?;
        if rows.header() != hdr.as_slice() {
            return Err(RunError::Merge(format!(
                "{} has other columns than this plan's",
                path.display()
            )));
        }
        readers.push(ShardRows {
            rows,
            types: metrics_types(&hdr),
            pending: None,
        });
    }
    let mut stats = Stats::new(&hdr);
    let mut seen = 0usize;
    let mut tables = TableFiles::create(
        format,
        &out.join(METRICS),
        &out.join(METRICS_PARQUET),
        metrics_file_columns(&plan),
    )?;
    {
        // k-way merge by plan index.
        let mut heap = BinaryHeap::new();
        let mut heads: Vec<Option<InstanceRows>> = Vec::new();
        let readers_dir = |r: usize| dirs[r].display().to_string();
        let push = |r: usize,
                    head: &Option<InstanceRows>,
                    heap: &mut BinaryHeap<std::cmp::Reverse<(usize, usize)>>|
         -> Result<(), RunError> {
            if let Some((id, _)) = head {
                let k = *index.get(id).ok_or_else(|| {
                    RunError::Merge(format!(
                        "{}: instance {} is not part of the plan",
                        readers_dir(r),
                        id_hex(*id)
                    ))
                })?;
                heap.push(std::cmp::Reverse((k, r)));
            }
            Ok(())
        };
        for (r, rd) in readers.iter_mut().enumerate() {
            let h = rd.next()?;
            push(r, &h, &mut heap)?;
            heads.push(h);
        }
        let mut last: Option<(usize, Vec<Vec<String>>)> = None;
        while let Some(std::cmp::Reverse((k, r))) = heap.pop() {
            let (_, rows) = heads[r].take().expect("a head for each heap entry");
            match &last {
                Some((lk, lrows)) if *lk == k => {
                    if *lrows != rows {
                        return Err(RunError::Merge(format!(
                            "instance {} appears twice with different rows ({})",
                            id_hex(ids[k]),
                            readers_dir(r)
                        )));
                    }
                }
                Some((lk, _)) if *lk > k => {
                    return Err(RunError::Merge(format!(
                        "{}: rows are not in plan order",
                        readers_dir(r)
                    )))
                }
                _ => {
                    stats.instance_row(&rows[0]);
                    for row in &rows {
                        stats.row(row);
                        tables.push(row)?;
                    }
                    seen += 1;
                    last = Some((k, rows));
                }
            }
            let h = readers[r].next()?;
            if let Some((id, _)) = &h {
                let nk = index.get(id).copied().unwrap_or(usize::MAX);
                if nk < k {
                    return Err(RunError::Merge(format!(
                        "{}: rows are not in plan order",
                        readers_dir(r)
                    )));
                }
            }
            push(r, &h, &mut heap)?;
            heads[r] = h;
        }
        if seen != ids.len() {
            let shards: Vec<String> = manifests
                .iter()
                .map(|m| m.shard.clone().unwrap_or_else(|| "all".into()))
                .collect();
            return Err(RunError::Merge(format!(
                "{} of {} instances are missing (folders hold shards {}); merge every shard of the plan",
                ids.len() - seen,
                ids.len(),
                shards.join(", ")
            )));
        }
    }
    let table_sums = tables.commit()?;
    let mut problems: Vec<_> = manifests.iter().flat_map(|m| m.problems.clone()).collect();
    problems.sort_by_key(|p| {
        u64::from_str_radix(&p.id, 16)
            .ok()
            .and_then(|id| index.get(&id).copied())
    });
    problems.truncate(MAX_PROBLEMS_LISTED);
    stats.problems = problems.clone();
    let mut sessions = Vec::new();
    for (d, m) in dirs.iter().zip(&manifests) {
        for s in &m.sessions {
            let mut s = s.clone();
            s.from = Some(SessionOrigin {
                dir: d.display().to_string(),
                shard: m.shard.clone(),
            });
            sessions.push(s);
        }
    }
    let mut total = Timings::default();
    for s in &sessions {
        total.add(&s.timings_s);
    }
    let merge_timings = Timings {
        finalize: t0.elapsed().as_secs_f64(),
        ..Timings::default()
    };
    total.add(&merge_timings);
    sessions.push(Session {
        started_unix: started,
        backend: BackendRecord {
            kind: "none".into(),
            description: "merge: no instances run".into(),
        },
        ran: 0,
        interrupted: false,
        timings_s: merge_timings,
        from: None,
        command: Some("merge".into()),
        tool: Some(tool_version()),
        git_commit: git_commit(),
        ended_unix: Some(now_unix()),
        rows: stats.rows,
        process: Some(process_tag()),
        instance_steps: None,
    });
    let mut m = m0.clone();
    m.shard = None;
    m.instances = InstanceCounts {
        plan: ids.len(),
        selected: ids.len(),
        finished: seen,
    };
    m.status_counts = stats.counts.clone();
    m.problems = problems;
    m.problems_truncated = m.not_completed() > stats.problems.len();
    m.sessions = sessions;
    m.timings_s = total;
    // Per instance: the shards' statistics combined (unknown if one shard's are).
    m.instance_steps = manifests.iter().try_fold(
        crate::results::manifest::WorkStats::default(),
        |mut acc, mm| {
            acc.merge(mm.instance_steps.as_ref()?);
            Some(acc)
        },
    );
    m.merged_from = Some(
        dirs.iter()
            .zip(&manifests)
            .map(|(d, mm)| MergedFrom {
                dir: d.display().to_string(),
                shard: mm.shard.clone(),
                backend: mm.backend.clone(),
            })
            .collect(),
    );
    m.tool = tool_version();
    m.git_commit = git_commit();
    let summary = summary_md(&m, &stats);
    write_atomic(&out.join(SUMMARY), summary.as_bytes()).map_err(io_err(&out.join(SUMMARY)))?;
    m.files = files_record(format);
    m.files.fnv1a64 = table_sums.into_iter().collect();
    m.files.fnv1a64.insert(
        SUMMARY.to_string(),
        format!("{:016x}", crate::grid::fnv1a64(summary.as_bytes())),
    );
    m.write(&out.join(MANIFEST))?;
    Ok(RunReport {
        out: out.to_path_buf(),
        state: RunState::Complete,
        plan_instances: ids.len(),
        selected: ids.len(),
        done_before: seen,
        ran: 0,
        counts: stats.counts,
        flags: stats.flags,
        backend: None,
        step: None,
        timings: total,
    })
}

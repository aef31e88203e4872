//! The batch loop of `sweep run`: the folder checked (or resumed), instances prepared and
//! integrated batch by batch into the journal, the manifest kept up to date, and at the end
//! metrics.csv (plan order), the complete manifest and summary.md.

use std::collections::{BTreeMap, HashMap};
use std::fs::{self, File, OpenOptions};
use std::io::{Read, Seek, SeekFrom};
use std::sync::atomic::Ordering;
use std::time::Instant;

use rayon::prelude::*;
use serde_json::json;

use super::error::io_err;
use super::journal::{
    append_durably, journal_head, label_code, plan_id, read_journal, sealed_record, verify_record,
    Entry, JournalLine, LABELS,
};
use super::lock::FolderLock;
use super::rows::{header, id_hex, instance_rows};
use super::step::{check_size, estimate, prepare, resolve_step, StepReport};
use super::summary::{summary_md, Stats};
use super::{
    Estimate, Event, RunError, RunOptions, RunReport, RunState, Shard, Timings, JOURNAL, MANIFEST,
    METRICS, SUMMARY,
};
use crate::batch::integrate_prepared;
use crate::error::SetupError;
use crate::grid::SweepPlan;
use crate::integrate::{integrate, Backend, BackendInfo};
use crate::metrics_tip_in::TipInMetrics;
use crate::results::manifest::{
    AxisRecord, BackendRecord, FilesRecord, InstanceCounts, ObjectivesRecord, Problem, Session,
    TableRecord, WorkCounts,
};
use crate::results::schema::{axis_column, metrics_columns, order_columns, FileColumn};
use crate::results::{
    remove_temp_siblings, sync_dir, write_atomic, FolderState, Manifest, TableFiles, TableFormat,
    METRICS_PARQUET,
};
use crate::scenario::{Instance, Scenario};

/// The commit the binary was built from, `-dirty` with local changes; `None` when the build was
/// not in a git checkout. Embedded by build.rs at build time: nothing runs `git` at run time.
pub(crate) fn git_commit() -> Option<String> {
    match env!("SWEEP_GIT_COMMIT") {
        "unknown" | "" => None,
        c => Some(c.to_string()),
    }
}

/// `sweep VERSION`.
pub(crate) fn tool_version() -> String {
    format!("sweep {}", env!("CARGO_PKG_VERSION"))
}

/// `pid@host` of this process.
pub(crate) fn process_tag() -> String {
    format!("{}@{}", std::process::id(), super::lock::host_name())
}

/// This process's command line, for the folder lock.
pub(crate) fn command_line() -> String {
    std::env::args().collect::<Vec<_>>().join(" ")
}

/// Seconds since the Unix epoch.
pub(crate) fn now_unix() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0)
}

/// Counts of each label.
fn tally<'a>(labels: impl Iterator<Item = &'a str>) -> BTreeMap<String, usize> {
    let mut c = BTreeMap::new();
    for l in labels {
        *c.entry(l.to_string()).or_insert(0) += 1;
    }
    c
}

/// What the manifest of a run says that does not change between its writes.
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
    format: TableFormat,
}

/// The columns of metrics.csv / metrics.parquet of `plan`: each swept axis typed by its values in
/// the plan (numbers: float), in the order of [`header`].
pub(crate) fn metrics_file_columns(plan: &SweepPlan) -> Vec<FileColumn> {
    let axes = plan
        .factors
        .iter()
        .flat_map(|f| {
            f.paths
                .iter()
                .enumerate()
                .map(|(j, p)| axis_column(p, f.rows.iter().map(|r| &r[j])))
        })
        .collect();
    let mut c = metrics_columns(axes);
    if crate::metrics_fuel::plan_has_fuel(plan) {
        c.extend(
            crate::results::schema::FUEL_COLUMNS
                .iter()
                .map(FileColumn::from),
        );
    }
    if super::rows::is_tip_in(plan) {
        c.extend(
            crate::results::schema::TIP_IN_COLUMNS
                .iter()
                .map(FileColumn::from),
        );
    }
    c.extend(order_columns(&plan.orders));
    c
}

/// The file names of the metrics table in `format`, for the manifest.
pub(crate) fn files_record(format: TableFormat) -> FilesRecord {
    FilesRecord {
        metrics: if format.csv() {
            METRICS
        } else {
            METRICS_PARQUET
        }
        .into(),
        summary: SUMMARY.into(),
        parquet: format.parquet().then(|| METRICS_PARQUET.into()),
        fnv1a64: BTreeMap::new(),
    }
}

/// The backend `kind` (`cpu-f64`, `gpu-f32`) of [`BackendInfo`] as the choice that runs it again.
fn backend_of_kind(kind: &str) -> Option<Backend> {
    match kind.split('-').next() {
        Some("cpu") => Some(Backend::Cpu),
        Some("gpu") => Some(Backend::Gpu),
        _ => None,
    }
}

/// The backend the rows of folder `m` were made with: its first session that ran instances, else
/// what the manifest says ran (a session killed before it could record itself).
fn began_on(m: &Manifest) -> Option<(Backend, String)> {
    let kind = m
        .sessions
        .iter()
        .find(|s| s.ran > 0)
        .map_or(&m.backend.kind, |s| &s.backend.kind);
    backend_of_kind(kind).map(|b| (b, kind.clone()))
}

/// The manifest of a run in `state`, with `finished` instances of `counts` so far.
fn manifest(
    p: &ManifestParts,
    backend: &BackendInfo,
    state: FolderState,
    finished: usize,
    counts: &BTreeMap<String, usize>,
    problems: &[Problem],
    sessions: &[Session],
) -> Manifest {
    let mut total = Timings::default();
    for s in sessions {
        total.add(&s.timings_s);
    }
    let plan = p.plan;
    let not_completed: usize = counts
        .iter()
        .filter(|(k, _)| *k != "completed")
        .map(|(_, n)| n)
        .sum();
    Manifest {
        schema_version: crate::results::SCHEMA_VERSION,
        tool: tool_version(),
        git_commit: p.commit.clone(),
        state,
        name: plan.name.clone(),
        description: plan.description.clone(),
        grid_file: plan.file.clone(),
        grid: plan.source.clone(),
        plan_id: p.plan_id.to_string(),
        shard: p.shard.map(|s| s.to_string()),
        scenario: plan.scenario.clone(),
        windows_rpm: match plan.scenario {
            Scenario::Ramp(_) => Some(plan.window_bounds()),
            Scenario::Steady(_) | Scenario::TipIn(_) => None,
        },
        step: p.step.into(),
        backend_requested: p.backend_requested,
        backend: backend.into(),
        axes: plan
            .factors
            .iter()
            .map(|f| AxisRecord {
                paths: f.paths.clone(),
                values: f.rows.len(),
                zip: f.zip,
            })
            .collect(),
        instances: InstanceCounts {
            plan: plan.len(),
            selected: p.selected,
            finished,
        },
        status_counts: counts.clone(),
        problems: problems.to_vec(),
        problems_truncated: not_completed > problems.len(),
        estimate: p.estimate.clone(),
        timings_s: total,
        instance_steps: None,
        sessions: sessions.to_vec(),
        objectives: plan.objectives.as_ref().map(ObjectivesRecord::from),
        table: plan.table.as_ref().map(TableRecord::from),
        resolved_base: plan.base_tree().clone(),
        inputs: plan.inputs.clone(),
        files: files_record(p.format),
        merged_from: None,
        plots: None,
        after_run_s: None,
    }
}

/// Runs `plan` into `opts.out`, batch by batch; see the module docs for the folder's life cycle.
pub fn run(
    plan: &SweepPlan,
    opts: &RunOptions,
    on: &mut dyn FnMut(&Event),
) -> Result<RunReport, RunError> {
    // A resume continues on the backend the folder's rows were made with unless `--backend` asks
    // for another (then recorded in its session and named in summary.md). Read here before the
    // lock only to probe the right backend; checked again under the lock below.
    let resumed_on = || -> Result<Option<(Backend, String)>, RunError> {
        let m = Manifest::read_if_exists(&opts.out.join(MANIFEST))?;
        Ok(m.as_ref().and_then(began_on))
    };
    let began = if opts.resume { resumed_on()? } else { None };
    let requested = match &began {
        Some((b, _)) if !opts.backend_explicit => *b,
        _ => opts.backend,
    };
    std::thread::scope(|scope| {
        // The device (adapter, device; seconds on a software adapter) opens on a thread of its own
        // while the step rule and the plan's ids are computed: neither needs it.
        let device = scope.spawn(move || {
            let t = Instant::now();
            let probe = open_backend(requested);
            (probe, t.elapsed().as_secs_f64())
        });
        run_with_device(plan, opts, on, began, requested, || {
            device.join().expect("the device-opening thread panicked")
        })
    })
}

/// Opens the backend `requested` (the process-wide device context on `gpu` or `auto`) and says
/// what runs: `integrate` of no instances.
fn open_backend(requested: Backend) -> Result<BackendInfo, crate::integrate::IntegrateError> {
    // The step is not used without instances.
    integrate(&[], crate::grid::FALLBACK_STEP_S, requested).map(|(_, info)| info)
}

/// [`run`] once the device is opening: `device` waits for it (the probe and its wall time, s).
fn run_with_device(
    plan: &SweepPlan,
    opts: &RunOptions,
    on: &mut dyn FnMut(&Event),
    began: Option<(Backend, String)>,
    requested: Backend,
    device: impl FnOnce() -> (Result<BackendInfo, crate::integrate::IntegrateError>, f64),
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
    // runs on what the probe found (no silent fallback halfway through a run). Every plan the CPU
    // runs, the device runs too (table-driven setpoints included).
    let t = Instant::now();
    let (probe, device_s) = device();
    // The wait is what the run lost to the device; `device` is how long it took to open.
    timings.device_wait = t.elapsed().as_secs_f64();
    timings.device = device_s;
    let mut backend_info = probe.map_err(|e| match &began {
        Some((_, kind)) if !opts.backend_explicit => RunError::Mismatch {
            path: opts.out.clone(),
            what: format!("its rows were made on {kind}, which this machine cannot run ({e}); continue on another backend with an explicit --backend (recorded per session)"),
        },
        _ => e.into(),
    })?;
    let backend = match requested {
        Backend::Auto if backend_info.kind.starts_with("cpu") => Backend::Cpu,
        Backend::Auto => Backend::Gpu,
        b => b,
    };
    let batch = super::batching::for_plan(plan, opts.batch, backend_info.kind.starts_with("gpu"));
    let batch_size = batch.size;
    let est = estimate(plan, dt, selected.len(), batch_size);
    if !opts.force {
        check_size(&est)?;
    }
    let commit = git_commit();
    let parts = ManifestParts {
        plan,
        plan_id: &pid,
        shard: opts.shard,
        step: &step,
        backend_requested: requested,
        selected: selected.len(),
        estimate: &est,
        commit: &commit,
        format: opts.format,
    };

    let dir = &opts.out;
    let manifest_p = dir.join(MANIFEST);
    let journal_p = dir.join(JOURNAL);
    // One writer per folder, for the whole session: taken before the folder's state is looked at,
    // so that no two sessions act on the same view of it.
    fs::create_dir_all(dir).map_err(io_err(dir))?;
    let _lock = FolderLock::acquire(dir, &command_line())?;
    remove_temp_siblings(dir).map_err(io_err(dir))?;
    let old = Manifest::read_if_exists(&manifest_p)?;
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
    let mut sessions: Vec<Session> = Vec::new();
    if let Some(m) = &old {
        let (their, their_shard) = (m.plan_id.as_str(), m.shard.clone());
        // Ids include the step: a folder made at another step (e.g. the 1e-4 s every grid without
        // `step` took before the automatic rule became the default) is refused, never mixed.
        if their != pid && m.step.dt_s != dt {
            return Err(RunError::Mismatch {
                path: dir.clone(),
                what: format!(
                    "it was run at step {:e} s ({}), this grid gives {:e} s ({}); to resume it, give `step = {:e}` in [sweep], or use another --out",
                    m.step.dt_s, m.step.source, dt, step.source, m.step.dt_s
                ),
            });
        }
        if their != pid {
            return Err(RunError::Mismatch {
                path: dir.clone(),
                what: format!(
                    "it holds plan {their}, this grid gives plan {pid}: {}; use another --out",
                    crate::grid::changed_inputs(&m.grid, &m.inputs, plan)
                        .or_else(|| m.scenario.changes_to(&plan.scenario))
                        .unwrap_or_else(|| {
                            "the grid, the step or the parameter defaults changed".into()
                        })
                ),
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
        if began_on(m) != began {
            return Err(RunError::Mismatch {
                path: dir.clone(),
                what: "its manifest changed while this run started; run again".into(),
            });
        }
        sessions = m.sessions.clone();
        if m.state == FolderState::Complete && !has_journal {
            // "Complete" is believed only with its metrics.csv as written; the journal is gone,
            // so a missing or altered file cannot be rebuilt here.
            m.verify_files(dir).map_err(|e| RunError::Damaged {
                path: dir.clone(),
                reason: e.to_string(),
            })?;
            let counts = m.status_counts.clone();
            return Ok(RunReport {
                out: dir.clone(),
                state: RunState::Complete,
                plan_instances: plan.len(),
                selected: selected.len(),
                done_before: selected.len(),
                ran: 0,
                counts,
                flags: Default::default(),
                backend: None,
                step: Some(step),
                timings,
            });
        }
    }
    let resumed = has_journal || old.is_some();
    let mut journal_lines: usize;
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
        journal_lines = j.valid_lines.max(1);
        (j.entries, j.dropped_tail)
    } else {
        let mut f = File::create(&journal_p).map_err(io_err(&journal_p))?;
        append_durably(&mut f, &journal_p, head.as_bytes())?;
        journal_lines = 1;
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
        FolderState::Running,
        entries.len(),
        &counts,
        &[],
        &sessions,
    );
    running.write(&manifest_p)?;
    on(&Event::Started {
        name: &plan.name,
        selected: selected.len(),
        done_before,
        to_run: pending.len(),
        batches,
        batch: &batch,
        step: &step,
        backend: &backend_info,
        estimate: &est,
        dropped_tail,
    });
    if let Some((_, kind)) = &began {
        if *kind != backend_info.kind {
            on(&Event::BackendSwitch {
                began: kind,
                now: &backend_info.kind,
            });
        }
    }

    let t_loop = Instant::now();
    let mut ran = 0usize;
    let mut rows_made = 0usize;
    let steady = matches!(plan.scenario, Scenario::Steady(_));
    let mut work = WorkCounts::default();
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
        let mut prepared: Vec<Result<Instance, SetupError>> =
            chunk.par_iter().map(|&k| prepare(plan, k)).collect();
        // A tip-in's transient bins follow its speed: the batch shares the most (tip_in module).
        super::tip_in::share_bins(&mut prepared);
        let frames = super::tip_in::frames(&prepared);
        timings.prepare += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let (results, info) = integrate_prepared(prepared, dt, backend, &mut |in_batch| {
            on(&Event::Progress {
                batch: b + 1,
                batches,
                done: ran + in_batch.min(chunk.len()),
                to_run: pending.len(),
                elapsed_s: t_loop.elapsed().as_secs_f64(),
            })
        })?;
        backend_info = info;
        timings.integrate += t.elapsed().as_secs_f64();
        let t = Instant::now();
        // Durable per group of finished results (batching::JOURNAL_GROUP): a large device batch
        // is appended and synced group by group as soon as it returns.
        let mut buf = String::new();
        let mut in_group = 0;
        for ((&k, r), frame) in chunk.iter().zip(results).zip(frames) {
            let tip_in = frame
                .filter(|_| r.status == crate::metrics::InstanceStatus::Completed)
                .map(|f| TipInMetrics::of_frame(f, &r));
            let w = WorkCounts::of_instance(r.steps, r.settle.map(|s| s.steps), steady);
            work.add(&w);
            let line = sealed_record(
                &serde_json::to_string(&json!({
                    "id": id_hex(ids[k]),
                    "label": r.status.label(),
                    "status": r.status,
                    "steps": r.steps,
                    "settling_steps": w.settling,
                    "rows": instance_rows(plan, k, ids[k], &r, &bounds, tip_in.as_ref()),
                }))
                .expect("JSON"),
            );
            journal_lines += 1;
            rows_made += bounds.len();
            entries.insert(
                ids[k],
                Entry {
                    offset: journal_len + buf.len() as u64,
                    len: line.len() as u32,
                    line: journal_lines as u32,
                    label: label_code(r.status.label()),
                },
            );
            *counts.entry(r.status.label().to_string()).or_insert(0) += 1;
            buf.push_str(&line);
            in_group += 1;
            if in_group == super::batching::JOURNAL_GROUP {
                append_durably(&mut journal, &journal_p, buf.as_bytes())?;
                journal_len += buf.len() as u64;
                buf.clear();
                in_group = 0;
            }
        }
        if !buf.is_empty() {
            append_durably(&mut journal, &journal_p, buf.as_bytes())?;
            journal_len += buf.len() as u64;
        }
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

    let session = |timings: &Timings, interrupted: bool| Session {
        started_unix: session_start,
        backend: BackendRecord::from(&backend_info),
        ran,
        interrupted,
        timings_s: *timings,
        from: None,
        command: Some(if resumed { "resume" } else { "run" }.into()),
        tool: Some(tool_version()),
        git_commit: commit.clone(),
        ended_unix: Some(now_unix()),
        rows: rows_made,
        process: Some(process_tag()),
        instance_steps: Some(work),
    };
    if interrupted {
        sessions.push(session(&timings, true));
        manifest(
            &parts,
            &backend_info,
            FolderState::Interrupted,
            entries.len(),
            &counts,
            &[],
            &sessions,
        )
        .write(&manifest_p)?;
        return Ok(RunReport {
            out: dir.clone(),
            state: RunState::Interrupted,
            plan_instances: plan.len(),
            selected: selected.len(),
            done_before,
            ran,
            counts,
            flags: Default::default(),
            backend: Some(backend_info),
            step: Some(step),
            timings,
        });
    }

    on(&Event::Finalizing);
    let t = Instant::now();
    let mut stats = Stats::new(&hdr);
    let mut src = File::open(&journal_p).map_err(io_err(&journal_p))?;
    let mut tables = TableFiles::create(
        opts.format,
        &dir.join(METRICS),
        &dir.join(METRICS_PARQUET),
        metrics_file_columns(plan),
    )?;
    let mut line = Vec::new();
    for &k in &selected {
        let e = &entries[&ids[k]];
        src.seek(SeekFrom::Start(e.offset))
            .map_err(io_err(&journal_p))?;
        line.resize(e.len as usize, 0);
        src.read_exact(&mut line).map_err(io_err(&journal_p))?;
        let corrupt = |reason: String| RunError::Corrupt {
            path: journal_p.clone(),
            line: e.line as usize,
            reason,
        };
        verify_record(&line).map_err(corrupt)?;
        let v: JournalLine =
            serde_json::from_slice(&line).map_err(|err| corrupt(err.to_string()))?;
        let want = id_hex(ids[k]);
        if v.id != want {
            return Err(corrupt(format!(
                "the record is of instance {}, the plan has instance {want} at position {k}",
                v.id
            )));
        }
        if v.rows.len() != bounds.len() {
            return Err(corrupt(format!(
                "instance {want} has {} rows, the plan gives {} (one per window)",
                v.rows.len(),
                bounds.len()
            )));
        }
        if let Some(r) = v.rows.iter().find(|r| r.len() != hdr.len() || r[0] != want) {
            return Err(corrupt(format!(
                "a row of instance {want} has {} cells (expected {}) and id `{}`",
                r.len(),
                hdr.len(),
                r.first().map_or("", String::as_str)
            )));
        }
        stats.instance(&v.id, &v.label, &v.status);
        stats.work(v.work());
        for row in &v.rows {
            stats.row(row);
            tables.push(row)?;
        }
    }
    let table_sums = tables.commit()?;
    timings.finalize = t.elapsed().as_secs_f64();
    sessions.push(session(&timings, false));
    let mut m = manifest(
        &parts,
        &backend_info,
        FolderState::Complete,
        entries.len(),
        &stats.counts,
        &stats.problems,
        &sessions,
    );
    m.instance_steps = stats.work_stats();
    // summary.md first, then the manifest that says "complete" with both files' checksums, then
    // the journal goes: a kill anywhere before leaves a resumable folder.
    let summary = summary_md(&m, &stats);
    write_atomic(&dir.join(SUMMARY), summary.as_bytes()).map_err(io_err(&dir.join(SUMMARY)))?;
    m.files.fnv1a64 = table_sums.into_iter().collect();
    m.files.fnv1a64.insert(
        SUMMARY.to_string(),
        format!("{:016x}", crate::grid::fnv1a64(summary.as_bytes())),
    );
    m.write(&manifest_p)?;
    fs::remove_file(&journal_p).map_err(io_err(&journal_p))?;
    sync_dir(dir).map_err(io_err(dir))?;
    Ok(RunReport {
        out: dir.clone(),
        state: RunState::Complete,
        plan_instances: plan.len(),
        selected: selected.len(),
        done_before,
        ran,
        counts: stats.counts,
        flags: stats.flags,
        backend: Some(backend_info),
        step: Some(step),
        timings,
    })
}

//! `sweep plot`: the pictures of a results folder, written into `RESULTS_DIR/plots/` as PNG and/or
//! SVG, and of a `sweep trace` CSV. Also run at the end of `sweep run` ([`after_run`]).
//!
//! | file | from | what |
//! |---|---|---|
//! | `heatmap_<metric>__<x>__<y>` | metrics.csv | a metric over two axes ([`heatmap`]); F and N always, `--metric` adds more |
//! | `isolation__<axis>` | metrics.csv | order-2 level and isolation vs engine speed, one curve per value of an axis ([`isolation`]) |
//! | `campbell` | metrics.csv | every analysed engine order's level vs engine speed: curves and speed × order maps per location ([`campbell`]) |
//! | `fronts` | pareto.csv, slip_table.csv | the rank-1 fronts of every window ([`front`]) |
//! | `front_<k>_<window>` | pareto.csv, slip_table.csv, metrics.csv | one window's front over its instances (thesis fig. 6.11) |
//! | `slip_table` | slip_table.csv | raw and smoothed table with the NVH bound ([`slip_table`]) |
//! | `design_front` | designs.csv | a design study's designs in weighted F vs N, the front and the chosen one ([`design`]) |
//! | `design_heatmap_<score>__<x>__<y>`, `design_scores__<axis>` | designs.csv | weighted F and N over two design axes, or vs the only one ([`design_scores`]) |
//! | `index.json` | | the files written, the notes (plots left out and why), the warnings, timings |
//!
//! The files of `sweep table` are plotted when they exist: run `sweep table DIR`, then
//! `sweep plot DIR`. A trace (`sweep plot --trace trace.csv`, or `sweep trace --plot`) becomes
//! `trace.png` beside its CSV ([`trace`]).
//!
//! Errors: a missing or malformed input CSV is an error naming the file (and line and column); a
//! figure that fails to draw is a warning (the others are still written; exit code 2).
//!
//! Speed: metrics.csv is streamed keeping only the columns plotted; heatmap cells and curve points
//! are aggregated in one pass over the rows; scatter clouds are thinned to one point per 2 × 2 px
//! and traces min/max-decimated per pixel column, so no figure draws more than about 10⁵ elements.

pub mod campbell;
pub mod closed_loop;
pub mod closed_loop_tip_in;
pub mod colormap;
pub mod data;
pub mod decimate;
pub mod design;
pub mod design_scores;
pub mod front;
pub mod heatmap;
pub mod isolation;
pub mod labels;
pub mod raster;
pub mod render;
pub mod slip_table;
pub mod trace;

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;
use serde_json::{json, Value as Json};

use crate::results::{CsvReader, Manifest, MANIFEST, METRICS};
use data::Metrics;
use heatmap::{Aggregate, Grid, Heatmap};
use render::save;

/// The folder of a results folder the plots go into.
pub const PLOTS_DIR: &str = "plots";
/// The index of the plots folder.
pub const INDEX: &str = "index.json";
/// Most per-window front files (a ramp has one window per 10 rpm); more are evenly chosen.
pub const MAX_FRONT_FILES: usize = 100;

/// A plotting error: a missing or malformed input (named), or a figure that could not be drawn.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{0}")]
pub struct PlotError(pub String);

/// Output format(s).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Format {
    #[default]
    Png,
    Svg,
    Both,
}

impl Format {
    pub fn png(self) -> bool {
        matches!(self, Self::Png | Self::Both)
    }
    pub fn svg(self) -> bool {
        matches!(self, Self::Svg | Self::Both)
    }
}

impl std::str::FromStr for Format {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "png" => Ok(Self::Png),
            "svg" => Ok(Self::Svg),
            "both" => Ok(Self::Both),
            o => Err(format!("`{o}`: expected png, svg or both")),
        }
    }
}

/// What `sweep plot` draws.
#[derive(Clone, Debug, Default)]
pub struct PlotOptions {
    pub format: Format,
    /// Metric columns with heatmaps besides the two objectives.
    pub metrics: Vec<String>,
    /// Only the heatmaps over this pair of axes (x, y): full paths or unique suffixes.
    pub axes: Option<(String, String)>,
    /// The axis of the isolation curve family (default: the slip setpoint when swept).
    pub curves: Option<String>,
    pub aggregate: Aggregate,
}

/// What [`plot_results`] wrote.
#[derive(Clone, Debug, Serialize)]
pub struct PlotReport {
    pub dir: PathBuf,
    pub files: Vec<PathBuf>,
    /// Per figure: its kind, files and what it shows (counts of failed cells, colour range, …).
    pub figures: Vec<Json>,
    /// Plots left out, and why (e.g. no pareto.csv yet).
    pub notes: Vec<String>,
    /// Figures that failed to draw.
    pub warnings: Vec<String>,
    pub rows: usize,
    pub load_s: f64,
    pub elapsed_s: f64,
}

impl PlotReport {
    /// 0: every figure written; 2: some failed (see warnings).
    pub fn exit_code(&self) -> u8 {
        if self.warnings.is_empty() {
            0
        } else {
            2
        }
    }
}

/// The objectives of a results folder: pareto.csv's, else the manifest's `[objectives] minimise`,
/// else F and N.
fn objectives(dir: &Path, manifest: Option<&Manifest>) -> [String; 2] {
    front::objectives_of(dir).unwrap_or_else(|| Manifest::objective_pair(manifest))
}

/// Short, unique file-name parts for the axes (`slip_rpm`; the full path where the last segment
/// is shared).
fn file_names(m: &Metrics) -> impl Fn(&str) -> String + '_ {
    move |name: &str| {
        let s = labels::short(name);
        let clash = m
            .axes
            .iter()
            .filter(|a| labels::short(&a.name) == s)
            .count()
            > 1;
        labels::file_safe(if clash { name } else { s })
    }
}

/// Draws every plot of the results folder `dir` into `dir/plots/`.
pub fn plot_results(dir: &Path, opts: &PlotOptions) -> Result<PlotReport, PlotError> {
    plot_staged(dir, opts, None)
}

/// A figure of [`plot_staged`]'s first stage: what it is (for a warning) and how to draw it.
type FigureJob<'a> = (
    String,
    Box<dyn Fn() -> Result<(Vec<PathBuf>, Json), PlotError> + Send + Sync + 'a>,
);

/// [`plot_results`] in two stages: the figures of metrics.csv alone (heatmaps, isolation curves,
/// the Campbell plot; drawn in parallel), then, after `table_pending` returns (the `sweep table`
/// running beside the plots has written its files), those of the table's files. With
/// `table_pending` the objectives are the manifest's (what `sweep table` uses), not read from a
/// pareto.csv that may be being rewritten.
pub(crate) fn plot_staged(
    dir: &Path,
    opts: &PlotOptions,
    table_pending: Option<&mut dyn FnMut()>,
) -> Result<PlotReport, PlotError> {
    let t0 = Instant::now();
    if !dir.is_dir() {
        return Err(PlotError(format!(
            "results folder {} does not exist",
            dir.display()
        )));
    }
    let manifest =
        Manifest::read_if_exists(&dir.join(MANIFEST)).map_err(|e| PlotError(e.to_string()))?;
    let obj = if table_pending.is_some() {
        Manifest::objective_pair(manifest.as_ref())
    } else {
        objectives(dir, manifest.as_ref())
    };
    let metrics_p = dir.join(METRICS);
    // Columns: the objectives, the asked-for metrics, and level/isolation when the file has them.
    let mut wanted: Vec<String> = obj.to_vec();
    for m in &opts.metrics {
        if !wanted.contains(m) {
            wanted.push(m.clone());
        }
    }
    let iso_cols = isolation::columns();
    let has_iso = CsvReader::open(&metrics_p)
        .map(|r| iso_cols.iter().all(|c| r.column(c).is_some()))
        .unwrap_or(false);
    if has_iso {
        for c in &iso_cols {
            if !wanted.contains(c) {
                wanted.push(c.clone());
            }
        }
    }
    // The order levels (`level_<location>_o<k>_db`) of the Campbell plot, when the file has them.
    let order_cols = CsvReader::open(&metrics_p)
        .map(|r| campbell::columns_of(r.header()))
        .unwrap_or_default();
    wanted.extend(order_cols.iter().map(|c| c.1.clone()));
    let m = Metrics::load(&metrics_p, &wanted)?;
    let load_s = t0.elapsed().as_secs_f64();
    let out = dir.join(PLOTS_DIR);
    std::fs::create_dir_all(&out)
        .map_err(|e| PlotError(format!("cannot create {}: {e}", out.display())))?;
    let name = manifest.map(|m| m.name).unwrap_or_default();
    let counts = m
        .status_counts
        .iter()
        .map(|(k, n)| format!("{k} {n}"))
        .collect::<Vec<_>>()
        .join(", ");
    let subtitle = format!(
        "{}{} rows ({counts})",
        if name.is_empty() {
            String::new()
        } else {
            format!("sweep `{name}`: ")
        },
        m.rows
    );
    let mut report = PlotReport {
        dir: dir.to_path_buf(),
        files: Vec::new(),
        figures: Vec::new(),
        notes: Vec::new(),
        warnings: Vec::new(),
        rows: m.rows,
        load_s,
        elapsed_s: 0.0,
    };
    let fname = file_names(&m);
    let keep =
        |r: Result<(Vec<PathBuf>, Json), PlotError>, what: &str, report: &mut PlotReport| match r {
            Ok((files, mut detail)) => {
                detail["files"] = json!(files.iter().map(|f| rel(dir, f)).collect::<Vec<_>>());
                report.figures.push(detail);
                report.files.extend(files);
            }
            Err(e) => report.warnings.push(format!("{what}: {e}")),
        };

    // Heatmaps.
    let pairs: Vec<(&data::Axis, &data::Axis)> = match &opts.axes {
        Some((x, y)) => vec![(m.find_axis(x)?, m.find_axis(y)?)],
        None => heatmap::default_pairs(&m),
    };
    if pairs.is_empty() {
        report.notes.push(format!(
            "no heatmaps: they need two swept axes with two or more values each (this run sweeps {})",
            if m.plot_axes().is_empty() {
                "none".to_string()
            } else {
                m.plot_axes().iter().map(|a| a.name.as_str()).collect::<Vec<_>>().join(", ")
            }
        ));
    }
    let mut heat_metrics: Vec<String> = obj.to_vec();
    heat_metrics.extend(opts.metrics.iter().filter(|x| !obj.contains(x)).cloned());
    // The figures of metrics.csv alone, drawn in parallel below and kept in this order.
    let mut jobs: Vec<FigureJob> = Vec::new();
    let (m, subtitle, out) = (&m, &subtitle, &out);
    for metric in &heat_metrics {
        for &(xa, ya) in &pairs {
            let stem = out.join(format!(
                "heatmap_{}__{}__{}",
                labels::file_safe(metric),
                fname(&xa.name),
                fname(&ya.name)
            ));
            let draw = move || {
                Grid::new(m, metric, xa, ya, opts.aggregate).and_then(|g| {
                    let files = save(
                        &Heatmap {
                            grid: &g,
                            subtitle: subtitle.clone(),
                            overlay: None,
                        },
                        &stem,
                        opts.format,
                    )?;
                    let (failed_cells, empty_cells, failed_rows, rows) = g.counts();
                    let detail = json!({
                        "kind": "heatmap",
                        "metric": metric,
                        "x": g.x.name,
                        "y": g.y.name,
                        "cells": [g.x.len(), g.y.len()],
                        "scale": g.scale().map(|s| [s.lo, s.hi]),
                        "aggregate": g.aggregate,
                        "failed_cells": failed_cells,
                        "empty_cells": empty_cells,
                        "failed_rows": failed_rows,
                        "rows": rows,
                    });
                    Ok((files, detail))
                })
            };
            jobs.push((
                format!("heatmap of {metric} over {} × {}", xa.name, ya.name),
                Box::new(draw),
            ));
        }
    }

    // Isolation curves.
    if !has_iso {
        report.notes.push(format!(
            "no isolation curves: {} lacks the level_*_db/isolation_*_db columns",
            metrics_p.display()
        ));
    } else {
        match m.speed_axis() {
            None => report.notes.push(
                "no isolation curves: they need the engine speed swept (operating.speed_rpm) or a ramp's windows".into(),
            ),
            Some(x) => {
                let family = match &opts.curves {
                    Some(c) => Some(m.find_axis(c)?),
                    None => m
                        .axis(crate::decide::table::SLIP)
                        .filter(|a| a.len() >= 2)
                        .or_else(|| m.plot_axes().into_iter().find(|a| a.name != x.name)),
                };
                let family = family.filter(|f| f.name != x.name);
                let stem = out.join(format!(
                    "isolation__{}",
                    family.map_or("all".to_string(), |f| fname(&f.name))
                ));
                let draw = move || {
                    isolation::Isolation::new(m, x, family).and_then(|d| {
                    let files = save(
                        &isolation::IsolationFigure {
                            data: &d,
                            subtitle: subtitle.clone(),
                        },
                        &stem,
                        opts.format,
                    )?;
                    let detail = json!({
                        "kind": "isolation",
                        "x": d.x_axis,
                        "curves_axis": d.family,
                        "curves": d.curve_labels,
                        "failed_points": d.panels.iter().map(|p| p.failed_points).sum::<usize>(),
                    });
                    Ok((files, detail))
                })
                };
                jobs.push(("isolation curves".into(), Box::new(draw)));
            }
        }
    }

    // The Campbell plot.
    match m.speed_axis() {
        _ if order_cols.is_empty() => report.notes.push(format!(
            "no Campbell plot: {} lacks the level_<location>_o<k>_db columns",
            metrics_p.display()
        )),
        None => report.notes.push(
            "no Campbell plot: it needs the engine speed swept (operating.speed_rpm) or a ramp's windows".into(),
        ),
        Some(x) => {
            let order_cols = &order_cols;
            let draw = move || {
                campbell::Campbell::new(m, x, order_cols).and_then(|d| {
                let files = save(
                    &campbell::CampbellFigure {
                        data: &d,
                        subtitle: subtitle.clone(),
                    },
                    &out.join("campbell"),
                    opts.format,
                )?;
                let detail = json!({
                    "kind": "campbell",
                    "x": d.x_axis,
                    "orders": d.orders,
                    "speeds": d.xs.len(),
                    "scale": d.scale().map(|s| [s.lo, s.hi]),
                });
                Ok((files, detail))
            })
            };
            jobs.push(("Campbell plot".into(), Box::new(draw)));
        }
    }
    {
        use rayon::prelude::*;
        let drawn: Vec<_> = jobs.par_iter().map(|(_, draw)| draw()).collect();
        for ((what, _), r) in jobs.iter().zip(drawn) {
            keep(r, what, &mut report);
        }
    }
    drop(jobs);
    if let Some(wait) = table_pending {
        wait();
    }

    // Fronts and the table, from sweep table's files.
    match front::load(dir, &m)? {
        None => report.notes.push(format!(
            "no Pareto fronts or slip table: {} has no {} yet (run `sweep table {}`, then `sweep plot` again)",
            dir.display(),
            crate::decide::table::PARETO_CSV,
            dir.display()
        )),
        Some(fr) => {
            let r = save(
                &front::Overview {
                    fronts: &fr,
                    subtitle: subtitle.clone(),
                },
                &out.join("fronts"),
                opts.format,
            )
            .map(|f| (f, json!({ "kind": "fronts", "windows": fr.windows.len() })));
            keep(r, "front overview", &mut report);
            let nw = fr.windows.len();
            let picks: Vec<usize> = if nw <= MAX_FRONT_FILES {
                (0..nw).collect()
            } else {
                report.notes.push(format!(
                    "{nw} windows: front files for {MAX_FRONT_FILES} of them, evenly chosen"
                ));
                (0..MAX_FRONT_FILES).map(|k| k * (nw - 1) / (MAX_FRONT_FILES - 1)).collect()
            };
            // Windows are independent: drawn in parallel, kept in window order.
            use rayon::prelude::*;
            let drawn: Vec<_> = picks
                .par_iter()
                .map(|&w| {
                    let win = &fr.windows[w];
                    let key = win
                        .speed_rpm
                        .map(|s| format!("{s}rpm"))
                        .unwrap_or_else(|| labels::file_safe(&win.key));
                    let stem = out.join(format!("front_{:02}_{}", w + 1, labels::file_safe(&key)));
                    let r = save(
                        &front::WindowFigure {
                            fronts: &fr,
                            window: w,
                            subtitle: subtitle.clone(),
                        },
                        &stem,
                        opts.format,
                    )
                    .map(|f| {
                        let d = json!({
                            "kind": "front",
                            "window": win.key,
                            "points": win.all.len(),
                            "failed_rows": win.failed_rows,
                            "front": win.rank1.len(),
                            "chosen": win.chosen.as_ref().map(|c| c.label.clone()),
                        });
                        (f, d)
                    });
                    (r, format!("front of window {}", win.key))
                })
                .collect();
            for (r, what) in drawn {
                keep(r, &what, &mut report);
            }
        }
    }
    if let Some(t) = slip_table::SlipTable::load(dir)? {
        let r = save(
            &slip_table::TableFigure {
                table: &t,
                subtitle: subtitle.clone(),
            },
            &out.join("slip_table"),
            opts.format,
        )
        .map(|f| {
            let d = json!({
                "kind": "slip_table",
                "windows": t.rows.len(),
                "infeasible": t.rows.iter().filter(|r| r.infeasible).count(),
            });
            (f, d)
        });
        keep(r, "slip table", &mut report);
    }
    if let Some(c) = closed_loop::ClosedLoop::load(dir)? {
        let r = save(
            &closed_loop::ClosedLoopFigure {
                data: &c,
                subtitle: subtitle.clone(),
            },
            &out.join("closed_loop"),
            opts.format,
        )
        .map(|f| {
            let d = json!({
                "kind": "closed_loop",
                "variants": c.variants.iter().map(|v| v.name.clone()).collect::<Vec<_>>(),
            });
            (f, d)
        });
        keep(r, "closed-loop ramp", &mut report);
    }
    if let Some(t) = closed_loop_tip_in::TipIns::load(dir)? {
        let r = save(
            &closed_loop_tip_in::TipInFigure {
                data: &t,
                subtitle: subtitle.clone(),
            },
            &out.join("closed_loop_tip_in"),
            opts.format,
        )
        .map(|f| {
            let d = json!({
                "kind": "closed_loop_tip_in",
                "cases": t.cases.iter().map(|c| c.label.clone()).collect::<Vec<_>>(),
                "variants": t.variants,
                "not_run": t.not_run,
            });
            (f, d)
        });
        keep(r, "closed-loop tip-ins", &mut report);
    }
    if let Some(ds) = design::Designs::load(dir, &obj)? {
        design_scores::plot_designs(&ds, &out, &subtitle, opts.format, &mut report, &keep);
    }
    report.elapsed_s = t0.elapsed().as_secs_f64();
    write_index(&out, &report)?;
    Ok(report)
}

fn rel(dir: &Path, p: &Path) -> String {
    p.strip_prefix(dir).unwrap_or(p).display().to_string()
}

fn index_json(r: &PlotReport) -> Json {
    json!({
        "tool": format!("sweep {}", env!("CARGO_PKG_VERSION")),
        "files": r.files.iter().map(|f| rel(&r.dir, f)).collect::<Vec<_>>(),
        "figures": r.figures,
        "notes": r.notes,
        "warnings": r.warnings,
        "rows": r.rows,
        "timings_s": { "load": r.load_s, "total": r.elapsed_s },
    })
}

fn write_index(out: &Path, r: &PlotReport) -> Result<(), PlotError> {
    let p = out.join(INDEX);
    let text = serde_json::to_string_pretty(&index_json(r)).expect("JSON") + "\n";
    crate::results::atomic::write_atomic(&p, text.as_bytes())
        .map_err(|e| PlotError(format!("cannot write {}: {e}", p.display())))
}

/// Plots a `sweep trace` CSV to `stem.png`/`stem.svg` (default stem: the CSV's path without its
/// extension).
pub fn plot_trace(
    csv: &Path,
    stem: Option<&Path>,
    format: Format,
) -> Result<Vec<PathBuf>, PlotError> {
    let fig = trace::TraceFigure::load(csv)?;
    let stem = stem
        .map(Path::to_path_buf)
        .unwrap_or_else(|| csv.with_extension(""));
    save(&fig, &stem, format)
}

/// The lines `sweep plot` prints.
pub fn text(r: &PlotReport) -> String {
    let mut s = format!(
        "plots: {} files in {} ({} rows, {:.2} s; reading metrics.csv {:.2} s)\n",
        r.files.len(),
        r.dir.join(PLOTS_DIR).display(),
        r.rows,
        r.elapsed_s,
        r.load_s
    );
    for n in &r.notes {
        s.push_str(&format!("note: {n}\n"));
    }
    for w in &r.warnings {
        s.push_str(&format!("warning: {w}\n"));
    }
    s
}

/// The end of `sweep run`: plots the complete folder `dir` and records the outcome in its
/// manifest (`"plots"`), never failing the run — errors and panics become a warning. Returns the
/// line to print and whether everything was drawn.
pub fn after_run(dir: &Path, format: Format) -> (String, bool) {
    let (line, ok, (), _) = after_run_alongside(dir, format, || ());
    (line, ok)
}

/// How long [`after_run_alongside`]'s plots took and waited, s.
#[derive(Clone, Copy, Debug, Default)]
pub struct PlotTimes {
    /// From the start of the plots to the last figure (and the index) written.
    pub total_s: f64,
    /// The wait for `table` before the figures of its files.
    pub wait_s: f64,
}

/// [`after_run`] with `table` (the grid's `sweep table` stage) run on a thread of its own at the
/// same time: the figures of metrics.csv are drawn while it runs, those of the table's files
/// (fronts, slip table, closed loop, designs) once it has returned. Returns `table`'s result too;
/// a panic in `table` is raised again here, as if it had run alone.
pub fn after_run_alongside<T: Send>(
    dir: &Path,
    format: Format,
    table: impl FnOnce() -> T + Send,
) -> (String, bool, T, PlotTimes) {
    let opts = PlotOptions {
        format,
        ..Default::default()
    };
    let t0 = Instant::now();
    let mut times = PlotTimes::default();
    let (outcome, table_result) = std::thread::scope(|scope| {
        let handle = scope.spawn(table);
        let mut handle = Some(handle);
        let mut joined = None;
        let mut wait = || {
            if let Some(h) = handle.take() {
                let t = Instant::now();
                joined = Some(h.join());
                times.wait_s = t.elapsed().as_secs_f64();
            }
        };
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            plot_staged(dir, &opts, Some(&mut wait))
        }));
        // A plot error or panic before the table's figures: the table still finishes.
        wait();
        drop(wait);
        (outcome, joined.expect("the table thread was joined"))
    });
    times.total_s = t0.elapsed().as_secs_f64();
    let table_result = match table_result {
        Ok(t) => t,
        Err(panic) => std::panic::resume_unwind(panic),
    };
    let (record, line, ok) = match outcome {
        Ok(Ok(r)) => {
            let ok = r.warnings.is_empty();
            let mut line = format!(
                "plots: {} files in {} ({:.1} s)",
                r.files.len(),
                dir.join(PLOTS_DIR).display(),
                r.elapsed_s
            );
            for w in &r.warnings {
                line.push_str(&format!("\nwarning: plot failed: {w}"));
            }
            (index_json(&r), line, ok)
        }
        Ok(Err(e)) => (
            json!({ "error": e.0 }),
            format!("warning: plotting failed (the results are complete): {e}"),
            false,
        ),
        Err(p) => {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "panic".into());
            (
                json!({ "error": format!("panic: {msg}") }),
                format!("warning: plotting panicked (the results are complete): {msg}"),
                false,
            )
        }
    };
    let line = match record_in_manifest(dir, record) {
        Ok(()) => line,
        Err(e) => format!("{line}\nwarning: {e}"),
    };
    (line, ok, table_result, times)
}

/// Sets [`Manifest::plots`] in `dir/manifest.json` (rewritten atomically).
fn record_in_manifest(dir: &Path, record: Json) -> Result<(), PlotError> {
    let p = dir.join(MANIFEST);
    let mut m = Manifest::read(&p).map_err(|e| PlotError(e.to_string()))?;
    let mut record = record;
    record["dir"] = json!(PLOTS_DIR);
    m.plots = Some(record);
    m.write(&p).map_err(|e| PlotError(e.to_string()))
}

//! A study's results folder: `run` (with its progress display), `plan`, `merge`, `table`, `plot`.

use std::process::ExitCode;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use clap::Args;

use sweep::grid::SweepPlan;
use sweep::integrate::Backend;
use sweep::results::TableFormat;
use sweep::run::{RunOptions, RunState, Shard};

use crate::numbers::*;
use crate::progress::{counts_text, Progress};

/// Run a sweep described by a grid file and write a results folder.
#[derive(Args)]
pub(crate) struct RunArgs {
    /// The grid file (TOML; see docs/running.md).
    pub(crate) grid: PathBuf,
    /// Results folder (default: results/runs/<name>, or results/runs/<name>/shard-K-of-N).
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Backend: auto, gpu or cpu (default: the grid's `backend`, else auto; with --resume, the
    /// backend the folder's rows were made with).
    #[arg(long)]
    pub(crate) backend: Option<Backend>,
    /// Continue an interrupted or killed run in --out, skipping finished instances, on the backend
    /// it began with unless --backend names another (each session records its own).
    #[arg(long)]
    pub(crate) resume: bool,
    /// Run only shard K of N (instances whose id is K−1 modulo N), e.g. `--shard 2/8`.
    #[arg(long, value_name = "K/N")]
    pub(crate) shard: Option<Shard>,
    /// Instances per batch (default: the grid's `batch`, else sized for the backend: the device
    /// adapter's limits, or 256 on the CPU).
    #[arg(long, value_parser = batch_size)]
    pub(crate) batch: Option<usize>,
    /// Print the plan (instances, step, estimates) and stop; writes nothing.
    #[arg(long)]
    pub(crate) dry_run: bool,
    /// Do not draw the plots (RESULTS_DIR/plots/, see `sweep plot`) at the end of the run.
    #[arg(long)]
    pub(crate) no_plots: bool,
    /// The metrics as metrics.csv, metrics.parquet or both (`sweep table` and `sweep plot` read
    /// metrics.csv).
    #[arg(long, default_value = "both", value_parser = ["csv", "parquet", "both"])]
    pub(crate) format: String,
    /// Run a grid above the size limit (more than 1e13 instance-steps, see `sweep plan`).
    #[arg(long)]
    pub(crate) force: bool,
    /// Run every instance of the grid's product even though it has `[sweep] search` (the
    /// exhaustive reference a search is compared with).
    #[arg(long)]
    pub(crate) exhaustive: bool,
}

pub(crate) fn cmd_run(args: RunArgs) -> Result<ExitCode> {
    let RunArgs {
        grid,
        out,
        backend,
        resume,
        shard,
        batch,
        dry_run,
        no_plots,
        format,
        force,
        exhaustive,
    } = args;
    let format: TableFormat = format.parse().map_err(anyhow::Error::msg)?;
    let flags = RunFlags {
        dry_run,
        plots: !no_plots,
        force,
        exhaustive,
    };
    run_grid(&grid, out, backend, resume, shard, batch, format, flags)
}

/// The on/off switches of `sweep run`.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct RunFlags {
    pub(crate) dry_run: bool,
    pub(crate) plots: bool,
    pub(crate) force: bool,
    /// Ignore `[sweep] search`: run the whole product.
    pub(crate) exhaustive: bool,
}

/// `sweep run`: plan, then [`sweep::run::run`] with progress on stderr and Ctrl-C stopping cleanly;
/// the plots of a complete folder at the end (a failure there is a warning, never the run's).
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_grid(
    grid: &Path,
    out: Option<PathBuf>,
    backend: Option<Backend>,
    resume: bool,
    shard: Option<Shard>,
    batch: Option<usize>,
    format: TableFormat,
    flags: RunFlags,
) -> Result<ExitCode> {
    let RunFlags {
        dry_run,
        plots,
        force,
        exhaustive,
    } = flags;
    let t_command = std::time::Instant::now();
    let plan = SweepPlan::load(grid)?;
    let searching = plan.search.is_some() && !exhaustive;
    let backend_explicit = backend.is_some();
    let backend = backend.unwrap_or(plan.backend);
    if dry_run {
        println!("{}", sweep::run::plan_report(&plan, backend, shard, batch)?);
        if searching {
            println!(
                "{}",
                crate::search::search_plan_text(&plan).unwrap_or_default()
            );
        }
        return Ok(ExitCode::SUCCESS);
    }
    let out = out.unwrap_or_else(|| {
        let base = PathBuf::from("results/runs").join(&plan.name);
        match shard {
            Some(s) => base.join(format!("shard-{}-of-{}", s.index, s.count)),
            None => base,
        }
    });
    // First Ctrl-C (or SIGTERM, as Slurm sends at its time limit): stop after the batch in flight.
    // A second one exits at once; the journal still holds every finished batch.
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 130, Arc::clone(&stop))
            .context("installing the signal handler")?;
        signal_hook::flag::register(sig, Arc::clone(&stop))
            .context("installing the signal handler")?;
    }
    if searching {
        if shard.is_some() {
            bail!("a search runs as one process (each generation depends on the last); --shard is for exhaustive runs (--exhaustive)");
        }
        return crate::search::run_search(&plan, grid, &out, backend, resume, stop);
    }
    let opts = RunOptions {
        out: out.clone(),
        backend,
        backend_explicit,
        resume,
        shard,
        batch,
        format,
        force,
        stop: Some(stop),
    };
    let mut progress = Progress::new(std::io::stderr().is_terminal(), crate::quiet());
    let report = sweep::run::run(&plan, &opts, &mut |e| progress.show(e))?;
    match report.state {
        RunState::Interrupted => {
            // The same command again, on the backend this session ran (not `auto`, which could
            // pick another on another node).
            let ran_on = report.backend.as_ref().map_or(backend_flag(backend), |b| {
                if b.kind.starts_with("cpu") {
                    "cpu"
                } else {
                    "gpu"
                }
            });
            eprintln!(
                "interrupted after {} of {} instances; the folder is resumable: sweep run {} --out {}{}{}{}{} --backend {ran_on} --resume",
                report.done_before + report.ran,
                report.selected,
                grid.display(),
                out.display(),
                shard.map(|s| format!(" --shard {s}")).unwrap_or_default(),
                batch.map(|b| format!(" --batch {b}")).unwrap_or_default(),
                if format == TableFormat::Both {
                    String::new()
                } else {
                    format!(" --format {}", format_flag(format))
                },
                if plots { "" } else { " --no-plots" },
            );
        }
        RunState::Complete => {
            if report.ran == 0 && report.done_before == report.selected {
                log!("nothing to do: {} is complete", out.display());
            }
            println!(
                "results: {} ({} instances: {})",
                out.display(),
                report.selected,
                counts_text(&report.counts)
            );
            for w in report.flags.warnings() {
                eprintln!("warning: {w}");
            }
            // A grid with `[table]` gets its fronts, table and closed loop at once (a shard is
            // only part of the study: `sweep table` runs on the merged folder).
            if !format.csv() {
                log!("note: --format parquet wrote no metrics.csv, which `sweep table` and `sweep plot` read: no table, no plots");
            }
            let with_table = format.csv() && plan.table.is_some() && shard.is_none();
            let mut after = sweep::run::AfterRunTimings::default();
            let table_stage = || {
                with_table.then(|| {
                    let t = std::time::Instant::now();
                    let opts = sweep::decide::table::TableOptions {
                        closed_loop: Some(Default::default()),
                        ..Default::default()
                    };
                    let r = sweep::decide::table::table(&out, &opts).map(|t| {
                        let parquet = pareto_parquet(&out);
                        (t, parquet)
                    });
                    (r, t.elapsed().as_secs_f64())
                })
            };
            // The plots draw the figures of metrics.csv while the table (and its closed loop)
            // runs; the plots' folder is a path (stdout), a failed figure a warning (stderr).
            let (table_outcome, plot_lines) = if plots && format.csv() {
                let (lines, _, t, times) =
                    sweep::plot::after_run_alongside(&out, sweep::plot::Format::Png, table_stage);
                after.plots = times.total_s;
                after.plots_wait = times.wait_s;
                (t, Some(lines))
            } else {
                (table_stage(), None)
            };
            if let Some((r, table_s)) = table_outcome {
                after.table = table_s;
                match r {
                    Ok((t, parquet)) => {
                        let tt = &t.timings;
                        after.table_read = tt.read_s;
                        after.table_fronts = tt.fronts_s;
                        after.table_smooth = tt.smooth_s;
                        after.closed_loop = tt.closed_loop_s;
                        after.table_write = tt.write_s;
                        print!("{}", sweep::decide::table::text(&t));
                        parquet?;
                    }
                    Err(e) => eprintln!("warning: the grid's [table] stage failed: {e}"),
                }
            }
            for line in plot_lines.iter().flat_map(|l| l.lines()) {
                if line.starts_with("warning") {
                    eprintln!("{line}");
                } else {
                    println!("{line}");
                }
            }
            after.total = t_command.elapsed().as_secs_f64();
            if let Err(e) = sweep::run::record_after_run(&out, after) {
                eprintln!("warning: {e}");
            }
        }
    }
    Ok(ExitCode::from(report.exit_code()))
}

/// The `--backend` value that asks for `b` again.
pub(crate) fn backend_flag(b: Backend) -> &'static str {
    match b {
        Backend::Auto => "auto",
        Backend::Gpu => "gpu",
        Backend::Cpu => "cpu",
    }
}

/// The `--format` value that asks for `f` again.
pub(crate) fn format_flag(f: TableFormat) -> &'static str {
    match f {
        TableFormat::Csv => "csv",
        TableFormat::Parquet => "parquet",
        TableFormat::Both => "both",
    }
}

/// pareto.parquet and designs.parquet beside the pareto.csv and designs.csv `sweep table` wrote,
/// when the folder has metrics.parquet (its run asked for Parquet).
pub(crate) fn pareto_parquet(dir: &Path) -> Result<()> {
    use sweep::results::parquet::parquet_from_csv;
    use sweep::results::schema::{designs_columns, pareto_columns, DESIGNS_CSV};
    use sweep::results::{DESIGNS_PARQUET, METRICS_PARQUET, PARETO_CSV, PARETO_PARQUET};
    if !dir.join(METRICS_PARQUET).exists() {
        return Ok(());
    }
    let pareto = dir.join(PARETO_CSV);
    if pareto.exists() {
        parquet_from_csv(&pareto, &dir.join(PARETO_PARQUET), |h| pareto_columns(h))?;
    }
    let designs = dir.join(DESIGNS_CSV);
    if designs.exists() {
        parquet_from_csv(&designs, &dir.join(DESIGNS_PARQUET), |h| designs_columns(h))?;
    }
    Ok(())
}

/// Print what a grid would run: instances, step, estimated time and memory.
#[derive(Args)]
pub(crate) struct PlanArgs {
    /// The grid file (TOML; see docs/running.md).
    pub(crate) grid: PathBuf,
    #[arg(long)]
    pub(crate) backend: Option<Backend>,
    #[arg(long, value_name = "K/N")]
    pub(crate) shard: Option<Shard>,
    #[arg(long, value_parser = batch_size)]
    pub(crate) batch: Option<usize>,
    /// Print the plan as JSON (the same fields, machine-readable) instead of text.
    #[arg(long)]
    pub(crate) json: bool,
}

pub(crate) fn cmd_plan(args: PlanArgs) -> Result<ExitCode> {
    let PlanArgs {
        grid,
        backend,
        shard,
        batch,
        json,
    } = args;
    let plan = SweepPlan::load(&grid)?;
    let report = sweep::run::plan_report(&plan, backend.unwrap_or(plan.backend), shard, batch)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!("{report}");
    }
    if let Err(e) = sweep::run::check_size(&report.estimate) {
        log!("note: {e}");
    }
    Ok(ExitCode::SUCCESS)
}

/// Merge complete shard folders of one grid into one results folder.
#[derive(Args)]
pub(crate) struct MergeArgs {
    /// The shard folders.
    #[arg(required = true)]
    pub(crate) dirs: Vec<PathBuf>,
    /// The merged results folder.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// The merged metrics as metrics.csv, metrics.parquet or both.
    #[arg(long, default_value = "both", value_parser = ["csv", "parquet", "both"])]
    pub(crate) format: String,
}

pub(crate) fn cmd_merge(args: MergeArgs) -> Result<ExitCode> {
    let MergeArgs { dirs, out, format } = args;
    let format: TableFormat = format.parse().map_err(anyhow::Error::msg)?;
    let report = sweep::run::merge(&dirs, &out, format)?;
    println!(
        "merged {} folders: {} instances ({}) -> {}",
        dirs.len(),
        report.selected,
        counts_text(&report.counts),
        out.display()
    );
    for w in report.flags.warnings() {
        eprintln!("warning: {w}");
    }
    Ok(ExitCode::from(report.exit_code()))
}

/// Pareto fronts per window and the slip look-up table (optionally QP-smoothed) of a results
/// folder; writes pareto.csv, slip_table.csv, slip_table.json and a summary.md section.
/// Exit 0: every window feasible; 2: some window infeasible or the QP unsolved; 1: error.
#[derive(Args)]
pub(crate) struct TableArgs {
    /// A complete results folder of `sweep run`.
    pub(crate) dir: PathBuf,
    /// Rule: least fuel_index subject to nvh_index <= X.
    #[arg(long, value_name = "X", group = "rule", value_parser = positive, allow_negative_numbers = true)]
    pub(crate) nvh_max: Option<f64>,
    /// Rule: least nvh_index subject to fuel_index <= Y.
    #[arg(long, value_name = "Y", group = "rule", value_parser = positive, allow_negative_numbers = true)]
    pub(crate) fuel_max: Option<f64>,
    /// Rule: the knee of each front (the default when neither the grid nor a flag names one).
    #[arg(long, group = "rule")]
    pub(crate) knee: bool,
    /// Smooth the table with weight LAMBDA on second differences (QP, docs/model.md §6).
    #[arg(long, value_name = "LAMBDA", value_parser = non_negative, allow_negative_numbers = true)]
    pub(crate) smooth: Option<f64>,
    /// Rate limit between neighbouring windows, rpm (default: the grid's, else none).
    #[arg(long, value_name = "DELTA", value_parser = positive, allow_negative_numbers = true)]
    pub(crate) max_step: Option<f64>,
    /// Least slip of the smoothed table, rpm (default: the grid's, else the least swept slip).
    #[arg(long, value_name = "A", value_parser = slip_rpm, allow_negative_numbers = true)]
    pub(crate) s_min: Option<f64>,
    /// Greatest slip of the smoothed table, rpm (default: the grid's, else the greatest swept).
    #[arg(long, value_name = "B", value_parser = slip_rpm, allow_negative_numbers = true)]
    pub(crate) s_max: Option<f64>,
    /// Skip the closing stage (re-simulation at the smoothed slips and the closed-loop ramp).
    #[arg(long)]
    pub(crate) no_closed_loop: bool,
    /// Setpoint of the closed-loop ramp's constant-slip variant, rpm.
    #[arg(long, value_name = "RPM", default_value_t = 50.0, value_parser = slip_rpm, allow_negative_numbers = true)]
    pub(crate) constant_slip: f64,
    /// Road grade sin χ of the closed-loop ramp (0: the thesis's flat road).
    #[arg(long, value_name = "SIN", default_value_t = 0.0, value_parser = grade_sin, allow_negative_numbers = true)]
    pub(crate) ramp_grade: f64,
    /// Make a table from a single shard folder (part of the study) with a warning, instead of
    /// refusing it.
    #[arg(long)]
    pub(crate) allow_partial: bool,
    /// Print the report (windows, rule, smoothing, closed loop, files) as JSON instead of text.
    #[arg(long)]
    pub(crate) json: bool,
}

pub(crate) fn cmd_table(args: TableArgs) -> Result<ExitCode> {
    let TableArgs {
        dir,
        nvh_max,
        fuel_max,
        knee,
        smooth,
        max_step,
        s_min,
        s_max,
        no_closed_loop,
        constant_slip,
        ramp_grade,
        allow_partial,
        json,
    } = args;
    use sweep::decide::table::{Rule, TableOptions};
    let rule = match (nvh_max, fuel_max, knee) {
        (Some(x), _, _) => Some(Rule::NvhMax(x)),
        (_, Some(y), _) => Some(Rule::FuelMax(y)),
        (_, _, true) => Some(Rule::Knee),
        _ => None,
    };
    let opts = TableOptions {
        rule,
        lambda: smooth,
        max_step,
        s_min,
        s_max,
        closed_loop: (!no_closed_loop).then(|| sweep::decide::closed_loop::LoopOptions {
            constant_slip_rpm: constant_slip,
            grade_sin: ramp_grade,
            ..Default::default()
        }),
        allow_partial,
    };
    let report = sweep::decide::table::table(&dir, &opts)?;
    pareto_parquet(&dir)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", sweep::decide::table::text(&report));
    }
    Ok(ExitCode::from(report.exit_code()))
}

/// Pictures of a results folder into RESULTS_DIR/plots/: heatmaps of F, N (and --metric) over
/// pairs of swept axes, order-2 level/isolation vs engine speed, and (after `sweep table`) the
/// Pareto fronts and the slip table. With --trace, a `sweep trace` CSV as stacked time plots.
/// Exit 0: every figure written; 2: some figure failed (warnings); 1: error.
#[derive(Args)]
pub(crate) struct PlotArgs {
    /// A complete results folder of `sweep run`.
    #[arg(required_unless_present = "trace")]
    pub(crate) dir: Option<PathBuf>,
    /// png, svg or both.
    #[arg(long, default_value = "png")]
    pub(crate) format: sweep::plot::Format,
    /// Heatmaps of this metric column of metrics.csv too (repeatable), e.g. loss_power_w.
    #[arg(long = "metric", value_name = "NAME")]
    pub(crate) metrics: Vec<String>,
    /// Only the heatmaps over these two axes (paths or unique suffixes, or `window`), x first.
    #[arg(long, value_name = "X,Y")]
    pub(crate) axes: Option<String>,
    /// The axis with one isolation curve per value (default: controller.slip_rpm if swept).
    #[arg(long, value_name = "AXIS")]
    pub(crate) curves: Option<String>,
    /// How a heatmap cell combines the rows that differ in other axes: mean, min or max.
    #[arg(long, default_value = "mean")]
    pub(crate) aggregate: sweep::plot::heatmap::Aggregate,
    /// Plot this `sweep trace` CSV instead (to its path with the extension .png/.svg, or --out).
    #[arg(long, value_name = "CSV", conflicts_with = "dir")]
    pub(crate) trace: Option<PathBuf>,
    /// With --trace: the output path without extension.
    #[arg(long, requires = "trace")]
    pub(crate) out: Option<PathBuf>,
}

pub(crate) fn cmd_plot(args: PlotArgs) -> Result<ExitCode> {
    let PlotArgs {
        dir,
        format,
        metrics,
        axes,
        curves,
        aggregate,
        trace,
        out,
    } = args;
    if let Some(csv) = trace {
        for f in sweep::plot::plot_trace(&csv, out.as_deref(), format)? {
            println!("plot: {}", f.display());
        }
        return Ok(ExitCode::SUCCESS);
    }
    let axes = match axes.as_deref().map(|a| a.split_once(',')) {
        None => None,
        Some(Some((x, y))) => Some((x.trim().to_string(), y.trim().to_string())),
        Some(None) => bail!("--axes expects two axes, X,Y (e.g. --axes phi1_deg,phi2_deg)"),
    };
    let opts = sweep::plot::PlotOptions {
        format,
        metrics,
        axes,
        curves,
        aggregate,
    };
    let dir = dir.expect("clap requires DIR without --trace");
    let report = sweep::plot::plot_results(&dir, &opts)?;
    // The folder (a path) on stdout; notes are logs and warnings go with the errors (stderr).
    for line in sweep::plot::text(&report).lines() {
        if line.starts_with("warning") {
            eprintln!("{line}");
        } else if line.starts_with("note") {
            log!("{line}");
        } else {
            println!("{line}");
        }
    }
    Ok(ExitCode::from(report.exit_code()))
}

//! `sweep`: command-line front end. Parses arguments, runs, maps outcomes to the exit code.

use std::process::ExitCode;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};

use sweep::grid::SweepPlan;
use sweep::integrate::{cpu, Backend};
use sweep::model::params::DrivelineParams;
use sweep::run::{Event, RunOptions, RunState, Shard};
use sweep::scenario::{Instance, RampSettings, Scenario, SteadySettings};

#[derive(Parser)]
#[command(
    name = "sweep",
    version,
    about = "GPU-batched parameter sweeps of an automatic-transmission driveline"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate one instance and print its metrics as JSON.
    Point(PointArgs),
    /// Run the converter test jig (thesis 3.1) and print sampled CSV.
    Jig(JigArgs),
    /// Print the converter's steady characteristic (torque ratio, capacity factor, efficiency).
    Characteristic(CharacteristicArgs),
    /// Simulate one instance and write a decimated time series as CSV.
    Trace(TraceArgs),
    /// Run a sweep described by a grid file and write a results folder.
    Run(RunArgs),
    /// Print what a grid would run: instances, step, estimated time and memory.
    Plan(PlanArgs),
    /// Time the same instances on every available backend (instance-steps per second, per stage).
    Bench(BenchArgs),
    /// Pareto fronts per window and the slip look-up table (optionally QP-smoothed) of a results
    /// folder; writes pareto.csv, slip_table.csv, slip_table.json and a summary.md section.
    /// Exit 0: every window feasible; 2: some window infeasible or the QP unsolved; 1: error.
    Table(TableArgs),
    /// Pictures of a results folder into RESULTS_DIR/plots/: heatmaps of F, N (and --metric) over
    /// pairs of swept axes, order-2 level/isolation vs engine speed, and (after `sweep table`) the
    /// Pareto fronts and the slip table. With --trace, a `sweep trace` CSV as stacked time plots.
    /// Exit 0: every figure written; 2: some figure failed (warnings); 1: error.
    Plot(PlotArgs),
    /// Merge complete shard folders of one grid into one results folder.
    Merge(MergeArgs),
    /// List the model's parameters: dotted path, unit, default, bounds and meaning (the paths a
    /// grid's `[base]`/`[axes]` and `--set` accept).
    Params(ParamsArgs),
}

/// Simulate one instance and print its metrics as JSON.
#[derive(Args)]
struct PointArgs {
    /// `steady` or `ramp`.
    #[arg(long, default_value = "steady")]
    scenario: String,
    /// Parameter overrides `path=value` (e.g. `controller.slip_rpm=20`).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    set: Vec<String>,
    /// Step size, s (within [1e-7, 1e-2]).
    #[arg(long, default_value_t = 1e-4, value_parser = step_s, allow_negative_numbers = true)]
    dt: f64,
}

/// Run the converter test jig (thesis 3.1) and print sampled CSV.
#[derive(Args)]
struct JigArgs {
    /// Keep every n-th step.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..))]
    every: u64,
}

/// Print the converter's steady characteristic (torque ratio, capacity factor, efficiency).
#[derive(Args)]
struct CharacteristicArgs {
    /// Pump speed, rpm (> 0).
    #[arg(long, default_value_t = 1000.0, value_parser = positive, allow_negative_numbers = true)]
    pump_rpm: f64,
}

/// Simulate one instance and write a decimated time series as CSV.
#[derive(Args)]
struct TraceArgs {
    #[arg(long, default_value = "steady")]
    scenario: String,
    #[arg(long = "set", value_name = "PATH=VALUE")]
    set: Vec<String>,
    /// Step size, s (within [1e-7, 1e-2]).
    #[arg(long, default_value_t = 1e-4, value_parser = step_s, allow_negative_numbers = true)]
    dt: f64,
    /// Keep every n-th step.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    every: u64,
    #[arg(long, default_value = "trace.csv")]
    out: PathBuf,
    /// Also draw the trace as stacked time plots: OUT with the extension .png (see `sweep plot --trace`).
    #[arg(long)]
    plot: bool,
}

/// Run a sweep described by a grid file and write a results folder.
#[derive(Args)]
struct RunArgs {
    /// The grid file (TOML; see docs/running.md).
    grid: PathBuf,
    /// Results folder (default: results/runs/<name>, or results/runs/<name>/shard-K-of-N).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Backend: auto, gpu or cpu (default: the grid's `backend`, else auto).
    #[arg(long)]
    backend: Option<Backend>,
    /// Continue an interrupted or killed run in --out, skipping finished instances.
    #[arg(long)]
    resume: bool,
    /// Run only shard K of N (instances whose id is K−1 modulo N), e.g. `--shard 2/8`.
    #[arg(long, value_name = "K/N")]
    shard: Option<Shard>,
    /// Instances per batch (default: the grid's `batch`, else 256).
    #[arg(long, value_parser = batch_size)]
    batch: Option<usize>,
    /// Print the plan (instances, step, estimates) and stop; writes nothing.
    #[arg(long)]
    dry_run: bool,
    /// Do not draw the plots (RESULTS_DIR/plots/, see `sweep plot`) at the end of the run.
    #[arg(long)]
    no_plots: bool,
}

/// Print what a grid would run: instances, step, estimated time and memory.
#[derive(Args)]
struct PlanArgs {
    /// The grid file (TOML; see docs/running.md).
    grid: PathBuf,
    #[arg(long)]
    backend: Option<Backend>,
    #[arg(long, value_name = "K/N")]
    shard: Option<Shard>,
    #[arg(long, value_parser = batch_size)]
    batch: Option<usize>,
}

/// Time the same instances on every available backend (instance-steps per second, per stage).
#[derive(Args)]
struct BenchArgs {
    /// `auto` (GPU if an adapter exists, and the CPU), `gpu` (GPU required, and the CPU) or `cpu`.
    #[arg(long, default_value = "auto")]
    backend: String,
    /// Instance counts, comma-separated (e.g. 1e3,1e4,1e5).
    #[arg(long, default_value = "1e3,1e4", value_delimiter = ',', value_parser = instance_count, allow_negative_numbers = true)]
    instances: Vec<f64>,
    /// Steps per instance (1 to 1e7).
    #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    steps: u64,
    /// Largest instance count also run on the CPU reference.
    #[arg(long, default_value_t = 100000.0, value_parser = non_negative, allow_negative_numbers = true)]
    cpu_max: f64,
    /// Print the rows as JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// Only count the floating-point operations per RHS and per step (the cost model), no timing.
    #[arg(long)]
    flops: bool,
    /// Also run the GPU rows with the shader the tuned one replaced (parameters read from the
    /// storage buffer at every use), same instances, same run.
    #[arg(long)]
    ablation: bool,
}

/// Pareto fronts per window and the slip look-up table (optionally QP-smoothed) of a results
/// folder; writes pareto.csv, slip_table.csv, slip_table.json and a summary.md section.
/// Exit 0: every window feasible; 2: some window infeasible or the QP unsolved; 1: error.
#[derive(Args)]
struct TableArgs {
    /// A complete results folder of `sweep run`.
    dir: PathBuf,
    /// Rule: least fuel_index subject to nvh_index <= X.
    #[arg(long, value_name = "X", group = "rule", value_parser = positive, allow_negative_numbers = true)]
    nvh_max: Option<f64>,
    /// Rule: least nvh_index subject to fuel_index <= Y.
    #[arg(long, value_name = "Y", group = "rule", value_parser = positive, allow_negative_numbers = true)]
    fuel_max: Option<f64>,
    /// Rule: the knee of each front (the default when neither the grid nor a flag names one).
    #[arg(long, group = "rule")]
    knee: bool,
    /// Smooth the table with weight LAMBDA on second differences (QP, docs/model.md §6).
    #[arg(long, value_name = "LAMBDA", value_parser = non_negative, allow_negative_numbers = true)]
    smooth: Option<f64>,
    /// Rate limit between neighbouring windows, rpm (default: the grid's, else none).
    #[arg(long, value_name = "DELTA", value_parser = positive, allow_negative_numbers = true)]
    max_step: Option<f64>,
    /// Least slip of the smoothed table, rpm (default: the grid's, else the least swept slip).
    #[arg(long, value_name = "A", value_parser = slip_rpm, allow_negative_numbers = true)]
    s_min: Option<f64>,
    /// Greatest slip of the smoothed table, rpm (default: the grid's, else the greatest swept).
    #[arg(long, value_name = "B", value_parser = slip_rpm, allow_negative_numbers = true)]
    s_max: Option<f64>,
    /// Skip the closing stage (re-simulation at the smoothed slips and the closed-loop ramp).
    #[arg(long)]
    no_closed_loop: bool,
    /// Setpoint of the closed-loop ramp's constant-slip variant, rpm.
    #[arg(long, value_name = "RPM", default_value_t = 50.0, value_parser = slip_rpm, allow_negative_numbers = true)]
    constant_slip: f64,
    /// Road grade sin χ of the closed-loop ramp (0: the thesis's flat road).
    #[arg(long, value_name = "SIN", default_value_t = 0.0, value_parser = grade_sin, allow_negative_numbers = true)]
    ramp_grade: f64,
    /// Make a table from a single shard folder (part of the study) with a warning, instead of
    /// refusing it.
    #[arg(long)]
    allow_partial: bool,
}

/// Pictures of a results folder into RESULTS_DIR/plots/: heatmaps of F, N (and --metric) over
/// pairs of swept axes, order-2 level/isolation vs engine speed, and (after `sweep table`) the
/// Pareto fronts and the slip table. With --trace, a `sweep trace` CSV as stacked time plots.
/// Exit 0: every figure written; 2: some figure failed (warnings); 1: error.
#[derive(Args)]
struct PlotArgs {
    /// A complete results folder of `sweep run`.
    #[arg(required_unless_present = "trace")]
    dir: Option<PathBuf>,
    /// png, svg or both.
    #[arg(long, default_value = "png")]
    format: sweep::plot::Format,
    /// Heatmaps of this metric column of metrics.csv too (repeatable), e.g. loss_power_w.
    #[arg(long = "metric", value_name = "NAME")]
    metrics: Vec<String>,
    /// Only the heatmaps over these two axes (paths or unique suffixes, or `window`), x first.
    #[arg(long, value_name = "X,Y")]
    axes: Option<String>,
    /// The axis with one isolation curve per value (default: controller.slip_rpm if swept).
    #[arg(long, value_name = "AXIS")]
    curves: Option<String>,
    /// How a heatmap cell combines the rows that differ in other axes: mean, min or max.
    #[arg(long, default_value = "mean")]
    aggregate: sweep::plot::heatmap::Aggregate,
    /// Plot this `sweep trace` CSV instead (to its path with the extension .png/.svg, or --out).
    #[arg(long, value_name = "CSV", conflicts_with = "dir")]
    trace: Option<PathBuf>,
    /// With --trace: the output path without extension.
    #[arg(long, requires = "trace")]
    out: Option<PathBuf>,
}

/// Merge complete shard folders of one grid into one results folder.
#[derive(Args)]
struct MergeArgs {
    /// The shard folders.
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// The merged results folder.
    #[arg(long)]
    out: PathBuf,
}

// ---------------------------------------------------------------------------------------------
// Numbers on the command line: a non-finite or out-of-range value is a usage error (exit 1),
// never a run that hangs or a fake result.
// ---------------------------------------------------------------------------------------------

fn finite(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("`{s}` is not finite"))
    }
}

fn within(s: &str, ok: impl Fn(f64) -> bool, bound: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if ok(v) {
        Ok(v)
    } else {
        Err(format!("{v} is out of range: must be {bound}"))
    }
}

fn positive(s: &str) -> Result<f64, String> {
    within(s, |v| v > 0.0, "> 0")
}

fn non_negative(s: &str) -> Result<f64, String> {
    within(s, |v| v >= 0.0, ">= 0")
}

/// An integration step, s: within [MIN_STEP_S, MAX_STEP_S] like a grid's `step`.
fn step_s(s: &str) -> Result<f64, String> {
    use sweep::grid::{MAX_STEP_S, MIN_STEP_S};
    within(
        s,
        |v| (MIN_STEP_S..=MAX_STEP_S).contains(&v),
        &format!("within [{MIN_STEP_S:e}, {MAX_STEP_S:e}] s"),
    )
}

/// A slip setpoint, rpm: the bound of `controller.slip_rpm`.
fn slip_rpm(s: &str) -> Result<f64, String> {
    within(s, |v| (0.0..=500.0).contains(&v), "within [0, 500] rpm")
}

/// A road grade sin χ: the bound of `operating.grade_sin`.
fn grade_sin(s: &str) -> Result<f64, String> {
    within(s, |v| v.abs() < 0.5, "within (-0.5, 0.5)")
}

/// Instances of a bench row: a whole number from 1 to the largest grid (MAX_INSTANCES).
fn instance_count(s: &str) -> Result<f64, String> {
    let max = sweep::grid::MAX_INSTANCES as f64;
    within(
        s,
        |v| v >= 1.0 && v <= max && v.fract() == 0.0,
        &format!("a whole number within [1, {max:e}]"),
    )
}

/// Instances per batch: 1 to 1e6, the bound of a grid's `batch`.
fn batch_size(s: &str) -> Result<usize, String> {
    let n: usize = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number"))?;
    if (1..=1_000_000).contains(&n) {
        Ok(n)
    } else {
        Err(format!("{n} is out of range: must be within [1, 1000000]"))
    }
}

/// Applies `path=value` overrides; values parse as JSON (numbers, booleans) or else as strings.
fn apply_overrides(p: &mut DrivelineParams, set: &[String]) -> Result<()> {
    for s in set {
        let Some((path, value)) = s.split_once('=') else {
            bail!("override `{s}` is not of the form PATH=VALUE")
        };
        let v = serde_json::from_str(value)
            .unwrap_or_else(|_| serde_json::Value::String(value.to_string()));
        p.set_path(path.trim(), v)?;
    }
    Ok(())
}

fn scenario_named(name: &str) -> Result<Scenario> {
    Ok(match name {
        "steady" => Scenario::Steady(SteadySettings::default()),
        "ramp" => Scenario::Ramp(RampSettings::default()),
        other => bail!("unknown scenario `{other}` (expected steady or ramp)"),
    })
}

fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Point(a) => cmd_point(a),
        Command::Characteristic(a) => cmd_characteristic(a),
        Command::Trace(a) => cmd_trace(a),
        Command::Run(a) => cmd_run(a),
        Command::Plan(a) => cmd_plan(a),
        Command::Bench(a) => cmd_bench(a),
        Command::Table(a) => cmd_table(a),
        Command::Plot(a) => cmd_plot(a),
        Command::Merge(a) => cmd_merge(a),
        Command::Jig(a) => cmd_jig(a),
        Command::Params(a) => cmd_params(a),
    }
}

fn cmd_point(args: PointArgs) -> Result<ExitCode> {
    let PointArgs { scenario, set, dt } = args;
    let mut p = DrivelineParams::default();
    apply_overrides(&mut p, &set)?;
    let inst =
        Instance::prepare(&p, &scenario_named(&scenario)?).context("preparing the instance")?;
    let eq = &inst.equilibrium;
    eprintln!(
        "equilibrium: T_m {:.2} N m, T_d {:.2} N m, u {:.4}, slip {:.3} rpm, grade {:.5}, stator free {}, stick {}",
        eq.engine_torque, eq.damper_torque, eq.command, sweep::units::rad_s_to_rpm(eq.slip), eq.grade_sin,
        eq.converter.stator_free, eq.modes.stick
    );
    let r = cpu::run_instance::<f64>(&inst, dt, |_| {});
    println!("{}", serde_json::to_string_pretty(&r)?);
    Ok(
        if matches!(r.status, sweep::metrics::InstanceStatus::Completed) {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(2)
        },
    )
}

fn cmd_characteristic(args: CharacteristicArgs) -> Result<ExitCode> {
    let CharacteristicArgs { pump_rpm } = args;
    let conv =
        sweep::model::converter::Converter::from_params(&DrivelineParams::default().converter);
    let srs: Vec<f64> = (0..=19).map(|k| k as f64 * 0.05).collect();
    println!("speed_ratio,torque_ratio,capacity_factor_rpm_per_sqrt_nm,efficiency,pump_torque_nm,flow_m3s,stator_free");
    for p in sweep::model::converter::characteristic(&conv, pump_rpm, &srs)
        .into_iter()
        .flatten()
    {
        println!(
            "{:.2},{:.4},{:.2},{:.4},{:.3},{:.5},{}",
            p.speed_ratio,
            p.torque_ratio,
            p.capacity_factor,
            p.efficiency,
            p.pump_torque,
            p.flow,
            p.stator_free
        );
    }
    if let Some(c) = sweep::model::converter::coupling_point(&conv, pump_rpm) {
        eprintln!("coupling point (stator reaction changes sign): speed ratio {c:.4}");
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_trace(args: TraceArgs) -> Result<ExitCode> {
    let TraceArgs {
        scenario,
        set,
        dt,
        every,
        out,
        plot,
    } = args;
    let mut p = DrivelineParams::default();
    apply_overrides(&mut p, &set)?;
    let inst =
        Instance::prepare(&p, &scenario_named(&scenario)?).context("preparing the instance")?;
    let (r, rows) = sweep::tools::trace::trace(&inst, dt, every);
    let text = sweep::results::csv_text(&sweep::tools::trace::TRACE_COLUMNS, rows);
    sweep::results::atomic::write_atomic(&out, text.as_bytes())
        .with_context(|| format!("writing {}", out.display()))?;
    eprintln!(
        "trace: {} ({}), status {}",
        out.display(),
        r.steps,
        r.status.label()
    );
    if plot {
        for f in sweep::plot::plot_trace(&out, None, sweep::plot::Format::Png)? {
            eprintln!("plot: {}", f.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_run(args: RunArgs) -> Result<ExitCode> {
    let RunArgs {
        grid,
        out,
        backend,
        resume,
        shard,
        batch,
        dry_run,
        no_plots,
    } = args;
    run_grid(
        &grid, out, backend, resume, shard, batch, dry_run, !no_plots,
    )
}

fn cmd_plan(args: PlanArgs) -> Result<ExitCode> {
    let PlanArgs {
        grid,
        backend,
        shard,
        batch,
    } = args;
    let plan = SweepPlan::load(&grid)?;
    let report = sweep::run::plan_report(
        &plan,
        backend.unwrap_or(plan.backend),
        shard,
        batch.unwrap_or(plan.batch_size),
    )?;
    println!("{report}");
    Ok(ExitCode::SUCCESS)
}

fn cmd_bench(args: BenchArgs) -> Result<ExitCode> {
    let BenchArgs {
        backend,
        instances,
        steps,
        cpu_max,
        json,
        flops,
        ablation,
    } = args;
    if flops {
        let rows = sweep::tools::bench::cost_rows(1e-4);
        if json {
            println!("{}", serde_json::to_string_pretty(&rows)?);
        } else {
            print!("{}", sweep::tools::bench::cost_table(&rows));
        }
        return Ok(ExitCode::SUCCESS);
    }
    let backend: sweep::integrate::Backend = backend.parse().map_err(anyhow::Error::msg)?;
    let mut ctx = match backend {
        sweep::integrate::Backend::Cpu => None,
        _ => match sweep::integrate::gpu::GpuContext::new(
            sweep::integrate::gpu::AdapterChoice::PreferHardware,
        ) {
            Ok(c) => {
                eprintln!("bench: GPU {}", c.describe());
                Some(c)
            }
            Err(e) if backend == sweep::integrate::Backend::Auto => {
                eprintln!("bench: no GPU ({e}); CPU only");
                None
            }
            Err(e) => return Err(e.into()),
        },
    };
    let counts: Vec<usize> = instances.iter().map(|&n| n as usize).collect();
    use sweep::integrate::gpu::layout::ShaderVariant;
    let variants: &[ShaderVariant] = if ablation {
        &[ShaderVariant::PrivateParams, ShaderVariant::StorageParams]
    } else {
        &[ShaderVariant::PrivateParams]
    };
    let rows = sweep::tools::bench::run(
        ctx.as_mut(),
        &counts,
        steps,
        1e-4,
        cpu_max as usize,
        variants,
    );
    if json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        print!("{}", sweep::tools::bench::table(&rows));
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_table(args: TableArgs) -> Result<ExitCode> {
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
    print!("{}", sweep::decide::table::text(&report));
    Ok(ExitCode::from(report.exit_code()))
}

fn cmd_plot(args: PlotArgs) -> Result<ExitCode> {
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
    print!("{}", sweep::plot::text(&report));
    Ok(ExitCode::from(report.exit_code()))
}

fn cmd_merge(args: MergeArgs) -> Result<ExitCode> {
    let MergeArgs { dirs, out } = args;
    let report = sweep::run::merge(&dirs, &out)?;
    println!(
        "merged {} folders: {} instances ({}) -> {}",
        dirs.len(),
        report.selected,
        counts_text(&report.counts),
        out.display()
    );
    Ok(ExitCode::from(report.exit_code()))
}

fn cmd_jig(args: JigArgs) -> Result<ExitCode> {
    let JigArgs { every } = args;
    let s = sweep::tools::jig::JigSettings {
        sample_every: every,
        ..Default::default()
    };
    let run = sweep::tools::jig::run_jig(&DrivelineParams::default().converter, &s, (5.0, 30.0));
    println!("t,T_in,w_p,w_t,w_s,Q,tau_p,tau_t,tau_s,stator_clutch,free,SR,TR");
    for x in &run.samples {
        println!(
            "{:.3},{},{:.3},{:.3},{:.3},{:.5},{:.2},{:.2},{:.2},{:.2},{},{:.3},{:.3}",
            x.t_s,
            x.input_torque,
            x.w_pump,
            x.w_turbine,
            x.w_stator,
            x.flow,
            x.tau[0],
            x.tau[1],
            x.tau[2],
            x.stator_clutch_torque,
            x.stator_free,
            x.speed_ratio(),
            x.torque_ratio()
        );
    }
    eprintln!(
        "{:?} residual {:e}",
        run.energy,
        run.energy.relative_residual()
    );
    Ok(ExitCode::SUCCESS)
}

/// List the model's parameters: dotted path, unit, default, bounds and meaning.
#[derive(Args)]
struct ParamsArgs {
    /// Only paths starting with this prefix (e.g. `damper` or `transmission.stages.1`).
    prefix: Option<String>,
    /// Print JSON (an array of {path, kind, unit, default, bounds, choices, meaning, source}).
    #[arg(long)]
    json: bool,
}

fn cmd_params(args: ParamsArgs) -> Result<ExitCode> {
    let prefix = args.prefix.unwrap_or_default();
    let rows: Vec<_> = DrivelineParams::listing()
        .into_iter()
        .filter(|p| {
            prefix.is_empty()
                || p.path == prefix
                || p.path
                    .starts_with(&format!("{}.", prefix.trim_end_matches('.')))
        })
        .collect();
    if rows.is_empty() {
        let all = DrivelineParams::listing();
        // A prefix may be a component (`damper`) or a whole path: suggest among both.
        let prefixes: std::collections::BTreeSet<&str> = all
            .iter()
            .flat_map(|p| {
                p.path
                    .match_indices('.')
                    .map(|(i, _)| &p.path[..i])
                    .chain([p.path.as_str()])
            })
            .collect();
        let suggestion = sweep::model::params::nearest(&prefix, prefixes.into_iter());
        bail!(
            "no parameter path starts with `{prefix}`{}",
            suggestion
                .map(|s| format!(" (did you mean `{s}`?)"))
                .unwrap_or_default()
        );
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(ExitCode::SUCCESS);
    }
    let default_text = |v: &serde_json::Value| match v {
        serde_json::Value::Null => "(law default)".to_string(),
        serde_json::Value::String(s) => s.clone(),
        other => {
            let t = other.to_string();
            if t.len() > 40 {
                format!(
                    "{}…",
                    &t[..t.char_indices().nth(39).map_or(t.len(), |(i, _)| i)]
                )
            } else {
                t
            }
        }
    };
    let cells: Vec<[String; 5]> = rows
        .iter()
        .map(|p| {
            [
                p.path.clone(),
                p.unit.to_string(),
                default_text(&p.default),
                p.bounds.clone(),
                p.meaning.clone(),
            ]
        })
        .collect();
    let header = ["path", "unit", "default", "bounds", "meaning"];
    let width = |k: usize| {
        cells
            .iter()
            .map(|c| c[k].chars().count())
            .chain([header[k].len()])
            .max()
            .unwrap_or(0)
    };
    let w: Vec<usize> = (0..4).map(width).collect();
    let line = |c: [&str; 5]| {
        let pad =
            |s: &str, n: usize| format!("{s}{}", " ".repeat(n.saturating_sub(s.chars().count())));
        format!(
            "{}  {}  {}  {}  {}",
            pad(c[0], w[0]),
            pad(c[1], w[1]),
            pad(c[2], w[2]),
            pad(c[3], w[3]),
            c[4]
        )
        .trim_end()
        .to_string()
    };
    println!("{}", line(header));
    for c in &cells {
        println!("{}", line([&c[0], &c[1], &c[2], &c[3], &c[4]]));
    }
    Ok(ExitCode::SUCCESS)
}

fn counts_text(counts: &std::collections::BTreeMap<String, usize>) -> String {
    counts
        .iter()
        .map(|(k, n)| format!("{k} {n}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// `sweep run`: plan, then [`sweep::run::run`] with progress on stderr and Ctrl-C stopping cleanly;
/// the plots of a complete folder at the end (a failure there is a warning, never the run's).
#[allow(clippy::too_many_arguments)]
fn run_grid(
    grid: &Path,
    out: Option<PathBuf>,
    backend: Option<Backend>,
    resume: bool,
    shard: Option<Shard>,
    batch: Option<usize>,
    dry_run: bool,
    plots: bool,
) -> Result<ExitCode> {
    let plan = SweepPlan::load(grid)?;
    let backend = backend.unwrap_or(plan.backend);
    let batch_size = batch.unwrap_or(plan.batch_size).max(1);
    if dry_run {
        println!(
            "{}",
            sweep::run::plan_report(&plan, backend, shard, batch_size)?
        );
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
    let opts = RunOptions {
        out: out.clone(),
        backend,
        resume,
        shard,
        batch_size,
        stop: Some(stop),
    };
    let tty = std::io::stderr().is_terminal();
    let report = sweep::run::run(&plan, &opts, &mut |e| show(e, tty))?;
    match report.state {
        RunState::Interrupted => {
            eprintln!(
                "interrupted after {} of {} instances; the folder is resumable: sweep run {} --out {}{} --backend {} --resume",
                report.done_before + report.ran,
                report.selected,
                grid.display(),
                out.display(),
                shard.map(|s| format!(" --shard {s}")).unwrap_or_default(),
                backend_flag(backend)
            );
        }
        RunState::Complete => {
            if report.ran == 0 && report.done_before == report.selected {
                eprintln!("nothing to do: {} is complete", out.display());
            }
            println!(
                "results: {} ({} instances: {})",
                out.display(),
                report.selected,
                counts_text(&report.counts)
            );
            // A grid with `[table]` gets its fronts, table and closed loop at once (a shard is
            // only part of the study: `sweep table` runs on the merged folder).
            if plan.table.is_some() && shard.is_none() {
                let opts = sweep::decide::table::TableOptions {
                    closed_loop: Some(Default::default()),
                    ..Default::default()
                };
                match sweep::decide::table::table(&out, &opts) {
                    Ok(t) => print!("{}", sweep::decide::table::text(&t)),
                    Err(e) => eprintln!("warning: the grid's [table] stage failed: {e}"),
                }
            }
            if plots {
                eprintln!(
                    "{}",
                    sweep::plot::after_run(&out, sweep::plot::Format::Png).0
                );
            }
        }
    }
    Ok(ExitCode::from(report.exit_code()))
}

/// The `--backend` value that asks for `b` again.
fn backend_flag(b: Backend) -> &'static str {
    match b {
        Backend::Auto => "auto",
        Backend::Gpu => "gpu",
        Backend::Cpu => "cpu",
    }
}

/// Progress on stderr: one updating line on a terminal, plain log lines otherwise.
fn show(e: &Event, tty: bool) {
    match e {
        Event::Started {
            name,
            selected,
            done_before,
            to_run,
            batches,
            batch_size,
            step,
            backend,
            estimate,
            dropped_tail,
        } => {
            if *dropped_tail {
                eprintln!("note: dropped the incomplete last journal line (the batch in flight when the run was killed)");
            }
            eprintln!(
                "sweep `{name}`: {selected} instances, {done_before} finished before, {to_run} to run in {batches} batch{} of ≤ {batch_size}",
                if *batches == 1 { "" } else { "es" }
            );
            eprintln!(
                "step {:e} s ({}), backend {} ({}); estimate ≈ {} on the CPU reference. Ctrl-C stops after the current batch.",
                step.dt_s,
                step.source,
                backend.kind,
                backend.description,
                sweep::run::human_duration(estimate.cpu_wall_s * *to_run as f64 / (*selected).max(1) as f64)
            );
        }
        Event::Batch {
            batch,
            batches,
            done,
            to_run,
            elapsed_s,
            counts,
        } => {
            let frac = *done as f64 / (*to_run).max(1) as f64;
            let eta = if *done > 0 {
                elapsed_s * (1.0 - frac) / frac
            } else {
                f64::NAN
            };
            let line = format!(
                "[{batch}/{batches}] {done}/{to_run} instances ({:.1} %), {} elapsed, ETA {}; {}",
                100.0 * frac,
                sweep::run::human_duration(*elapsed_s),
                sweep::run::human_duration(eta),
                counts_text(counts)
            );
            if tty {
                eprint!("\r{line}\x1b[K");
                if batch == batches {
                    eprintln!();
                }
            } else {
                eprintln!("{line}");
            }
        }
        Event::Stopping { done, to_run } => {
            if tty {
                eprintln!();
            }
            eprintln!("stopping: {done} of {to_run} instances of this session are finished and journalled");
        }
        Event::Finalizing => {}
    }
}

fn main() -> ExitCode {
    // Mesa's software drivers complain on stderr unless XDG_RUNTIME_DIR names a private directory.
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let dir = std::env::temp_dir().join(format!("sweep-xdg-{}", std::process::id()));
        if std::fs::create_dir_all(&dir).is_ok() {
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt;
                let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
            }
            std::env::set_var("XDG_RUNTIME_DIR", &dir);
        }
    }
    // Usage errors exit 1 (setup error), like every other error before a run starts.
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 1 } else { 0 });
        }
    };
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

//! `sweep`: command-line front end. Parses arguments, runs, maps outcomes to the exit code.

use std::process::ExitCode;

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};

use sweep::integrate::cpu;
use sweep::model::params::DrivelineParams;
use sweep::scenario::{Instance, RampSettings, Scenario, SteadySettings};

#[derive(Parser)]
#[command(name = "sweep", version, about = "GPU-batched parameter sweeps of an automatic-transmission driveline")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate one instance and print its metrics as JSON.
    Point {
        /// `steady` or `ramp`.
        #[arg(long, default_value = "steady")]
        scenario: String,
        /// Parameter overrides `path=value` (e.g. `controller.slip_rpm=20`).
        #[arg(long = "set", value_name = "PATH=VALUE")]
        set: Vec<String>,
        /// Step size, s.
        #[arg(long, default_value_t = 1e-4)]
        dt: f64,
    },
    /// Run the converter test jig (thesis 3.1) and print sampled CSV.
    Jig {
        #[arg(long, default_value_t = 1000)]
        every: u64,
    },
    /// Print the converter's steady characteristic (torque ratio, capacity factor, efficiency).
    Characteristic {
        #[arg(long, default_value_t = 1000.0)]
        pump_rpm: f64,
    },
    /// Simulate one instance and write a decimated time series as CSV.
    Trace {
        #[arg(long, default_value = "steady")]
        scenario: String,
        #[arg(long = "set", value_name = "PATH=VALUE")]
        set: Vec<String>,
        #[arg(long, default_value_t = 1e-4)]
        dt: f64,
        /// Keep every n-th step.
        #[arg(long, default_value_t = 10)]
        every: u64,
        #[arg(long, default_value = "trace.csv")]
        out: PathBuf,
    },
    /// Run a sweep described by a grid file and write a results folder.
    Run {
        grid: PathBuf,
        /// Results folder (default: results/runs/<grid name>).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// Applies `path=value` overrides; values parse as JSON (numbers, booleans) or else as strings.
fn apply_overrides(p: &mut DrivelineParams, set: &[String]) -> Result<()> {
    for s in set {
        let Some((path, value)) = s.split_once('=') else { bail!("override `{s}` is not of the form PATH=VALUE") };
        let v = serde_json::from_str(value).unwrap_or_else(|_| serde_json::Value::String(value.to_string()));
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

fn run() -> Result<ExitCode> {
    let cli = Cli::parse();
    match cli.command {
        Command::Point { scenario, set, dt } => {
            let mut p = DrivelineParams::default();
            apply_overrides(&mut p, &set)?;
            let inst = Instance::prepare(&p, &scenario_named(&scenario)?).context("preparing the instance")?;
            let eq = &inst.equilibrium;
            eprintln!(
                "equilibrium: T_m {:.2} N m, T_d {:.2} N m, u {:.4}, slip {:.3} rpm, grade {:.5}, stator free {}, stick {}",
                eq.engine_torque, eq.damper_torque, eq.command, eq.slip * 30.0 / std::f64::consts::PI, eq.grade_sin,
                eq.converter.stator_free, eq.modes.stick
            );
            let r = cpu::run_instance::<f64>(&inst, dt, |_| {});
            println!("{}", serde_json::to_string_pretty(&r)?);
            Ok(if matches!(r.status, sweep::metrics::InstanceStatus::Completed) { ExitCode::SUCCESS } else { ExitCode::from(2) })
        }
        Command::Characteristic { pump_rpm } => {
            let conv = sweep::model::converter::Converter::from_params(&DrivelineParams::default().converter);
            let srs: Vec<f64> = (0..=19).map(|k| k as f64 * 0.05).collect();
            println!("speed_ratio,torque_ratio,capacity_factor_rpm_per_sqrt_nm,efficiency,pump_torque_nm,flow_m3s,stator_free");
            for p in sweep::model::converter::characteristic(&conv, pump_rpm, &srs).into_iter().flatten() {
                println!("{:.2},{:.4},{:.2},{:.4},{:.3},{:.5},{}", p.speed_ratio, p.torque_ratio, p.capacity_factor, p.efficiency, p.pump_torque, p.flow, p.stator_free);
            }
            if let Some(c) = sweep::model::converter::coupling_point(&conv, pump_rpm) {
                eprintln!("coupling point (stator reaction changes sign): speed ratio {c:.4}");
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Trace { scenario, set, dt, every, out } => {
            let mut p = DrivelineParams::default();
            apply_overrides(&mut p, &set)?;
            let inst = Instance::prepare(&p, &scenario_named(&scenario)?).context("preparing the instance")?;
            let (r, rows) = sweep::trace::trace(&inst, dt, every);
            let text = sweep::export::csv(&sweep::trace::TRACE_COLUMNS, rows);
            sweep::export::write_atomic(&out, text.as_bytes()).with_context(|| format!("writing {}", out.display()))?;
            eprintln!("trace: {} ({}), status {}", out.display(), r.steps, r.status.label());
            Ok(ExitCode::SUCCESS)
        }
        Command::Run { grid, out } => run_grid(&grid, out),
        Command::Jig { every } => {
            let s = sweep::jig::JigSettings { sample_every: every, ..Default::default() };
            let run = sweep::jig::run_jig(&DrivelineParams::default().converter, &s, (5.0, 30.0));
            println!("t,T_in,w_p,w_t,w_s,Q,tau_p,tau_t,tau_s,stator_clutch,free,SR,TR");
            for x in &run.samples {
                println!("{:.3},{},{:.3},{:.3},{:.3},{:.5},{:.2},{:.2},{:.2},{:.2},{},{:.3},{:.3}", x.t_s, x.input_torque, x.w_pump, x.w_turbine, x.w_stator, x.flow, x.tau[0], x.tau[1], x.tau[2], x.stator_clutch_torque, x.stator_free, x.speed_ratio(), x.torque_ratio());
            }
            eprintln!("{:?} residual {:e}", run.energy, run.energy.relative_residual());
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// `sweep run`: plan, prepare, integrate on the CPU reference, write the results folder.
fn run_grid(grid: &std::path::Path, out: Option<PathBuf>) -> Result<ExitCode> {
    use sweep::metrics::{InstanceResult, InstanceStatus};
    let t0 = std::time::Instant::now();
    let plan = sweep::grid::SweepPlan::load(grid)?;
    let out = out.unwrap_or_else(|| PathBuf::from("results/runs").join(&plan.name));
    // Prepare every instance; an impossible operating point is an outcome, not a reason to stop.
    let prepared: Vec<Result<Instance, String>> =
        plan.instances.iter().map(|(_, p)| Instance::prepare(p, &plan.scenario).map_err(|e| e.to_string())).collect();
    let ok: Vec<Instance> = prepared.iter().filter_map(|r| r.as_ref().ok().cloned()).collect();
    let choice = sweep::integrate::step_size::choose_step(&ok, 64);
    let dt = plan.step_s.unwrap_or(choice.dt_s);
    let t_prep = t0.elapsed().as_secs_f64();
    eprintln!("sweep `{}`: {} instances ({} prepared), dt = {dt:e} s, CPU f64 reference on {} threads", plan.name, prepared.len(), ok.len(), rayon::current_num_threads());
    let t1 = std::time::Instant::now();
    let mut done = cpu::run_all::<f64>(&ok, dt).into_iter();
    let t_int = t1.elapsed().as_secs_f64();
    let results: Vec<InstanceResult> = prepared
        .iter()
        .map(|r| match r {
            Ok(_) => done.next().expect("one result per prepared instance"),
            Err(reason) => InstanceResult { status: InstanceStatus::Infeasible { reason: reason.clone() }, windows: vec![None], steps: 0 },
        })
        .collect();
    // metrics.csv: one row per instance × window; missing metrics are empty cells, never NaN.
    let metric_names: Vec<&str> = sweep::metrics::WindowMetrics::columns_names();
    let mut header: Vec<String> = vec!["instance".into()];
    header.extend(plan.axes.iter().cloned());
    header.extend(["window", "window_lo_rpm", "window_hi_rpm", "status"].map(String::from));
    header.extend(metric_names.iter().map(|s| s.to_string()));
    let bounds: Vec<[f64; 2]> = match &plan.scenario {
        sweep::scenario::Scenario::Ramp(r) => r.windows_rpm(),
        sweep::scenario::Scenario::Steady(_) => vec![[f64::NAN, f64::NAN]],
    };
    let mut rows = Vec::new();
    let mut counts = std::collections::BTreeMap::<&str, usize>::new();
    for (k, ((tags, _), r)) in plan.instances.iter().zip(&results).enumerate() {
        *counts.entry(r.status.label()).or_default() += 1;
        for (w, b) in bounds.iter().enumerate() {
            let mut row = vec![k.to_string()];
            row.extend(tags.iter().map(|t| t.to_string().trim_matches('"').to_string()));
            let fmt = |x: f64| if x.is_finite() { format!("{x}") } else { String::new() };
            row.extend([w.to_string(), fmt(b[0]), fmt(b[1]), r.status.label().to_string()]);
            match r.windows.get(w).and_then(|m| m.as_ref()) {
                Some(m) => row.extend(m.columns().iter().map(|(_, v)| fmt(*v))),
                None => row.extend(metric_names.iter().map(|_| String::new())),
            }
            rows.push(row);
        }
    }
    let header_refs: Vec<&str> = header.iter().map(String::as_str).collect();
    sweep::export::write_atomic(&out.join("metrics.csv"), sweep::export::csv(&header_refs, rows).as_bytes())?;
    let manifest = serde_json::json!({
        "tool": format!("sweep {}", env!("CARGO_PKG_VERSION")),
        "grid_file": grid.display().to_string(),
        "grid": plan.source,
        "scenario": plan.scenario,
        "backend": "cpu-f64",
        "threads": rayon::current_num_threads(),
        "step_s": dt,
        "step_choice": choice,
        "instances": prepared.len(),
        "status_counts": counts,
        "statuses": results.iter().map(|r| &r.status).collect::<Vec<_>>(),
        "timings_s": { "prepare": t_prep, "integrate": t_int },
    });
    sweep::export::write_atomic(&out.join("manifest.json"), serde_json::to_string_pretty(&manifest)?.as_bytes())?;
    let summary = format!(
        "# {}\n\n{} instances, dt = {dt:e} s, CPU f64 reference ({} threads).\n\nStatus counts: {counts:?}\n\nPrepare {t_prep:.2} s, integrate {t_int:.2} s.\n",
        plan.name, prepared.len(), rayon::current_num_threads()
    );
    sweep::export::write_atomic(&out.join("summary.md"), summary.as_bytes())?;
    println!("results: {}", out.display());
    let all_ok = results.iter().all(|r| r.status == InstanceStatus::Completed);
    Ok(if all_ok { ExitCode::SUCCESS } else { ExitCode::from(2) })
}

fn main() -> ExitCode {
    match run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

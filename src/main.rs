//! `sweep`: command-line front end. Parses arguments, runs, maps outcomes to the exit code.

use std::process::ExitCode;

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
            let r = cpu::run_instance::<f64>(&inst, dt, |_, _, _, _| {});
            println!("{}", serde_json::to_string_pretty(&r)?);
            Ok(if matches!(r.status, sweep::metrics::InstanceStatus::Completed) { ExitCode::SUCCESS } else { ExitCode::from(2) })
        }
    }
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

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
    /// Run the converter test jig (thesis 3.1) and print sampled CSV.
    Jig {
        #[arg(long, default_value_t = 1000)]
        every: u64,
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
            let r = cpu::run_instance::<f64>(&inst, dt, |_, _, _, _| {});
            println!("{}", serde_json::to_string_pretty(&r)?);
            Ok(if matches!(r.status, sweep::metrics::InstanceStatus::Completed) { ExitCode::SUCCESS } else { ExitCode::from(2) })
        }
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

fn main() -> ExitCode {
    match run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

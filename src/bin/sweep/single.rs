//! One instance or one component, no results folder: `point`, `trace`, `characteristic`, `jig`,
//! and the parameter listing `params`.

use std::process::ExitCode;

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;

use sweep::integrate::cpu;
use sweep::model::params::DrivelineParams;
use sweep::scenario::{Instance, Scenario};

use crate::numbers::*;

/// A parameter file under the command's values (`--params`).
#[derive(Args)]
pub(crate) struct ParamsFileArg {
    /// A parameter file (TOML, the dotted paths of a grid's `[base]`; e.g. `vehicles/thesis-5th.toml`)
    /// applied over the defaults and under `--set`.
    #[arg(long = "params", value_name = "FILE")]
    pub(crate) params: Option<PathBuf>,
}

impl ParamsFileArg {
    /// The defaults with the parameter file applied.
    fn params(&self) -> Result<DrivelineParams> {
        Ok(match &self.params {
            Some(f) => sweep::grid::ParamFile::load(f)?.params,
            None => DrivelineParams::default(),
        })
    }
}

/// The instance `point` and `trace` simulate: a scenario, parameter overrides and a step.
#[derive(Args)]
pub(crate) struct InstanceArgs {
    #[command(flatten)]
    pub(crate) file: ParamsFileArg,
    /// `steady`, `ramp` or `tip_in` (each with its default settings; docs/model.md §4).
    #[arg(long, default_value = "steady")]
    pub(crate) scenario: String,
    /// Parameter overrides `path=value` (e.g. `controller.slip_rpm=20`).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub(crate) set: Vec<String>,
    /// Step size, s (within [1e-7, 1e-2]).
    #[arg(long, default_value_t = 1e-4, value_parser = step_s, allow_negative_numbers = true)]
    pub(crate) dt: f64,
    /// Where the run starts: on the linear periodic orbit around the unpulsed equilibrium, or at
    /// the equilibrium itself (docs/model.md §4; the grid's `start`). Default: the scenario's
    /// (steady: periodic; ramp: equilibrium). A tip-in always starts at the equilibrium.
    #[arg(long, value_parser = ["equilibrium", "periodic"])]
    pub(crate) start: Option<String>,
    /// Settling time of a steady run, s (the grid's `[sweep.steady] settle_s`; default 2).
    #[arg(long = "settle-s", value_name = "S", value_parser = settle_s)]
    pub(crate) settle_s: Option<f64>,
}

/// A steady settling time, s: the grid's bound on `[sweep.steady] settle_s`.
fn settle_s(s: &str) -> Result<f64, String> {
    within(s, |v| (0.0..=3600.0).contains(&v), "within [0, 3600] s")
}

impl InstanceArgs {
    /// The defaults with the overrides applied, prepared for the scenario.
    fn prepare(&self) -> Result<Instance> {
        let mut p = self.file.params()?;
        apply_overrides(&mut p, &self.set)?;
        let mut scenario = scenario_named(&self.scenario)?;
        let start = self.start.as_deref().map(|s| match s {
            "periodic" => sweep::model::periodic_start::Start::Periodic,
            _ => sweep::model::periodic_start::Start::Equilibrium,
        });
        match &mut scenario {
            Scenario::Steady(s) => {
                s.start = start.unwrap_or(s.start);
                s.settle_s = self.settle_s.unwrap_or(s.settle_s);
            }
            Scenario::Ramp(r) => r.start = start.unwrap_or(r.start),
            Scenario::TipIn(_) if start.is_some() => {
                bail!("--start applies to the steady and ramp scenarios (a tip-in starts at the equilibrium)")
            }
            Scenario::TipIn(_) => {}
        }
        if self.settle_s.is_some() && !matches!(scenario, Scenario::Steady(_)) {
            bail!("--settle-s applies to the steady scenario only");
        }
        let inst = Instance::prepare(&p, &scenario).context("preparing the instance")?;
        if let Some(why) = &inst.start_fallback {
            log!("periodic start not built ({why}): starting at the equilibrium");
        }
        Ok(inst)
    }
}

/// Simulate one instance and print its metrics as JSON.
#[derive(Args)]
pub(crate) struct PointArgs {
    #[command(flatten)]
    pub(crate) instance: InstanceArgs,
}

pub(crate) fn cmd_point(args: PointArgs) -> Result<ExitCode> {
    let inst = args.instance.prepare()?;
    let dt = args.instance.dt;
    let eq = &inst.equilibrium;
    log!(
        "equilibrium: T_m {:.2} N m, T_d {:.2} N m, u {:.4}, slip {:.3} rpm, grade {:.5}, stator free {}, stick {}",
        eq.engine_torque, eq.damper_torque, eq.command, sweep::units::rad_s_to_rpm(eq.slip), eq.grade_sin,
        eq.converter.stator_free, eq.modes.stick
    );
    let r = cpu::run_instance::<f64>(&inst, dt, |_| {});
    match sweep::metrics_tip_in::TipInMetrics::of(&inst, &r) {
        // A tip-in: its transient metrics beside the windows (docs/results.md "tip-in").
        Some(tip) => println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({ "result": r, "tip_in": tip }))?
        ),
        None => println!("{}", serde_json::to_string_pretty(&r)?),
    }
    Ok(
        if matches!(r.status, sweep::metrics::InstanceStatus::Completed) {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(2)
        },
    )
}

/// Simulate one instance and write a decimated time series as CSV.
#[derive(Args)]
pub(crate) struct TraceArgs {
    #[command(flatten)]
    pub(crate) instance: InstanceArgs,
    /// Keep every n-th step.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    pub(crate) every: u64,
    #[arg(long, default_value = "trace.csv")]
    pub(crate) out: PathBuf,
    /// Also draw the trace as stacked time plots: OUT with the extension .png (see `sweep plot --trace`).
    #[arg(long)]
    pub(crate) plot: bool,
}

pub(crate) fn cmd_trace(args: TraceArgs) -> Result<ExitCode> {
    let TraceArgs {
        instance,
        every,
        out,
        plot,
    } = args;
    let inst = instance.prepare()?;
    let dt = instance.dt;
    let (r, rows) = sweep::tools::trace::trace(&inst, dt, every);
    let text = sweep::results::csv_text(&sweep::tools::trace::TRACE_COLUMNS, rows);
    sweep::results::atomic::write_atomic(&out, text.as_bytes())
        .with_context(|| format!("writing {}", out.display()))?;
    println!(
        "trace: {} ({} steps), status {}",
        out.display(),
        r.steps,
        r.status.label()
    );
    if plot {
        for f in sweep::plot::plot_trace(&out, None, sweep::plot::Format::Png)? {
            println!("plot: {}", f.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Print the converter's steady characteristic (torque ratio, capacity factor, efficiency).
#[derive(Args)]
pub(crate) struct CharacteristicArgs {
    /// Pump speed, rpm (> 0).
    #[arg(long, default_value_t = 1000.0, value_parser = positive, allow_negative_numbers = true)]
    pub(crate) pump_rpm: f64,
    #[command(flatten)]
    pub(crate) file: ParamsFileArg,
}

pub(crate) fn cmd_characteristic(args: CharacteristicArgs) -> Result<ExitCode> {
    let CharacteristicArgs { pump_rpm, file } = args;
    let conv = sweep::model::converter::Converter::from_params(&file.params()?.converter);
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
        log!("coupling point (stator reaction changes sign): speed ratio {c:.4}");
    }
    Ok(ExitCode::SUCCESS)
}

/// Run the converter test jig (thesis 3.1) and print sampled CSV.
#[derive(Args)]
pub(crate) struct JigArgs {
    /// Keep every n-th step.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..))]
    pub(crate) every: u64,
    #[command(flatten)]
    pub(crate) file: ParamsFileArg,
}

pub(crate) fn cmd_jig(args: JigArgs) -> Result<ExitCode> {
    let JigArgs { every, file } = args;
    let s = sweep::tools::jig::JigSettings {
        sample_every: every,
        ..Default::default()
    };
    let run = sweep::tools::jig::run_jig(&file.params()?.converter, &s, (5.0, 30.0));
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
    log!(
        "{:?} residual {:e}",
        run.energy,
        run.energy.relative_residual()
    );
    Ok(ExitCode::SUCCESS)
}

/// List the model's parameters: dotted path, unit, default, bounds and meaning.
#[derive(Args)]
pub(crate) struct ParamsArgs {
    /// Only paths starting with this prefix (e.g. `damper` or `transmission.stages.1`).
    pub(crate) prefix: Option<String>,
    /// Print JSON (an array of {path, kind, unit, default, bounds, choices, meaning, source}).
    #[arg(long)]
    pub(crate) json: bool,
}

pub(crate) fn cmd_params(args: ParamsArgs) -> Result<ExitCode> {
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

/// Applies `path=value` overrides; values parse as JSON (numbers, booleans) or else as strings.
pub(crate) fn apply_overrides(p: &mut DrivelineParams, set: &[String]) -> Result<()> {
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

pub(crate) fn scenario_named(name: &str) -> Result<Scenario> {
    match name {
        "tip_in" => Ok(Scenario::TipIn(Default::default())),
        "steady" | "ramp" => sweep::batch::scenario_named(name).map_err(anyhow::Error::msg),
        other => anyhow::bail!("unknown scenario `{other}` (expected steady, ramp or tip_in)"),
    }
}

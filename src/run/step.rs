//! The step of a run and what it will cost: the automatic step rule over a sample of the plan, the
//! estimates, and the `sweep plan` report.

use rayon::prelude::*;
use serde::Serialize;

use super::{RunError, Shard, CPU_STEPS_PER_S_PER_THREAD, INSTANCE_BYTES, STEP_SAMPLE};
use crate::error::SetupError;
use crate::grid::{human_bytes, SweepPlan};
use crate::integrate::step_size::{choose_step, StepChoice, StepRuleFailure};
use crate::integrate::{Backend, StepSize};
use crate::metrics::WindowMetrics;
use crate::results::manifest::{Estimate, StepRecord};
use crate::scenario::{Instance, Scenario};

/// How the step was fixed.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepReport {
    pub dt_s: f64,
    /// "given", "auto", "default" (no `step` in the grid: the automatic rule) or
    /// "default-fallback" (the rule could not be evaluated: [`crate::grid::FALLBACK_STEP_S`], the
    /// reason in `first_infeasible`).
    pub source: String,
    /// The automatic rule's choice over the sample (always for "auto"; on request for "given").
    pub choice: Option<StepChoice>,
    /// Instances of the sample, and how many of them had no equilibrium.
    pub sampled: usize,
    pub sample_infeasible: usize,
    pub first_infeasible: Option<String>,
}

/// Plan indices examined by the step rule and the estimates: evenly spaced (first and last
/// included) plus an instance at the highest swept engine speed.
pub fn sample_indices(plan: &SweepPlan, max: usize) -> Vec<usize> {
    let n = plan.len();
    let mut picks: Vec<usize> = if n <= max.max(2) {
        (0..n).collect()
    } else {
        (0..max).map(|k| k * (n - 1) / (max - 1)).collect()
    };
    if let Some((f, j)) = plan.factors.iter().enumerate().find_map(|(f, fac)| {
        fac.paths
            .iter()
            .position(|p| p == "operating.speed_rpm")
            .map(|j| (f, j))
    }) {
        let rows = &plan.factors[f].rows;
        let best = (0..rows.len()).max_by(|&a, &b| {
            rows[a][j]
                .as_f64()
                .unwrap_or(0.0)
                .total_cmp(&rows[b][j].as_f64().unwrap_or(0.0))
        });
        if let Some(best) = best {
            let stride: usize = plan.factors[f + 1..].iter().map(|x| x.rows.len()).product();
            picks.push(best * stride);
        }
    }
    picks.sort_unstable();
    picks.dedup();
    picks
}

/// Instance `k` of `plan`, compiled and at its equilibrium; the error is the instance's
/// `infeasible` reason. A panic on the way (a bug) is caught and becomes that reason too, so the
/// sweep goes on.
pub(crate) fn prepare(plan: &SweepPlan, k: usize) -> Result<Instance, SetupError> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let p = plan.params(k)?;
        let mut inst = Instance::prepare(&p, &plan.scenario)?;
        inst.plant.orders = plan.orders;
        Ok(inst)
    }))
    .unwrap_or_else(|payload| Err(SetupError::Internal(crate::error::panic_message(&*payload))))
}

/// The step of a run: the given one, or the automatic rule (docs/model.md §7) over the plan's sample, so
/// every shard and every resumed session of a plan integrates with the same step. With `examine`,
/// a given step is reported together with what the rule would choose. Without a `step` in the
/// grid ([`StepSize::Default`]) the rule decides as for `"auto"`, but where it cannot be evaluated
/// the run takes [`crate::grid::FALLBACK_STEP_S`] (source `default-fallback`, the reason in
/// `first_infeasible`) rather than failing; a rule's step below [`crate::grid::MIN_STEP_S`] stays an
/// error.
pub fn resolve_step(plan: &SweepPlan, examine: bool) -> Result<StepReport, RunError> {
    let (given, source) = match plan.step {
        StepSize::Fixed(dt) => (Some(dt), "given"),
        StepSize::Auto => (None, "auto"),
        StepSize::Default => (None, "default"),
    };
    let report = |dt_s: f64, source: &str| StepReport {
        dt_s,
        source: source.into(),
        choice: None,
        sampled: 0,
        sample_infeasible: 0,
        first_infeasible: None,
    };
    if given.is_some() && !examine {
        return Ok(report(given.unwrap_or_default(), source));
    }
    if plan.is_empty() {
        return Ok(report(
            given.unwrap_or(crate::grid::FALLBACK_STEP_S),
            source,
        ));
    }
    let fallback = |reason: String, sampled: usize, infeasible: usize| {
        Ok(StepReport {
            first_infeasible: Some(reason),
            sampled,
            sample_infeasible: infeasible,
            ..report(crate::grid::FALLBACK_STEP_S, "default-fallback")
        })
    };
    let picks = sample_indices(plan, STEP_SAMPLE);
    let prepared: Vec<Result<Instance, SetupError>> =
        picks.par_iter().map(|&k| prepare(plan, k)).collect();
    let first_infeasible = prepared
        .iter()
        .find_map(|r| r.as_ref().err().map(|e| e.to_string()));
    // The feasible sample with each instance's index in the plan.
    let (ok_index, ok): (Vec<usize>, Vec<Instance>) = picks
        .iter()
        .zip(prepared)
        .filter_map(|(&k, r)| r.ok().map(|i| (k, i)))
        .unzip();
    let infeasible = picks.len() - ok.len();
    let choice = if ok.is_empty() {
        None
    } else {
        match choose_step(&ok, ok.len()) {
            Ok(c) => Some(c),
            // A given step runs regardless; the report then has no rule to compare with.
            Err(_) if given.is_some() => None,
            Err(failure) => {
                let failure = RunError::StepRule(StepRuleFailure {
                    index: ok_index[failure.index],
                    reason: failure.reason,
                });
                if plan.step == StepSize::Default {
                    return fallback(failure.to_string(), picks.len(), infeasible);
                }
                return Err(failure);
            }
        }
    };
    let dt_s = match (given, &choice) {
        (Some(dt), _) => dt,
        // Below the floor the fallback would be unstable: an error for the default step too.
        (None, Some(c)) if c.dt_s < crate::grid::MIN_STEP_S => {
            return Err(RunError::StepBelowFloor {
                dt_s: c.dt_s,
                lambda_max: c.lambda_max,
            })
        }
        (None, Some(c)) => c.dt_s,
        (None, None) => {
            let none = RunError::NoFeasibleSample {
                sampled: picks.len(),
                reason: first_infeasible.unwrap_or_default(),
            };
            if plan.step == StepSize::Default {
                return fallback(none.to_string(), picks.len(), infeasible);
            }
            return Err(none);
        }
    };
    Ok(StepReport {
        dt_s,
        source: source.into(),
        choice,
        sampled: picks.len(),
        sample_infeasible: infeasible,
        first_infeasible,
    })
}

/// What a run of `instances` instances in batches of `batch` will cost, from the step `dt_s`,
/// the scenario's simulated time and [`CPU_STEPS_PER_S_PER_THREAD`].
/// Most instance-steps a run starts without `--force`: 1e13, 10⁴ × the largest shipped grid; about
/// 3 h at 1e9 instance-steps/s on a data-centre GPU and a year for the 2-core CPU reference. Above
/// it a grid is likelier a typo (an axis a thousand values too long, a step 100× too small) than a
/// study.
pub const MAX_INSTANCE_STEPS: f64 = 1e13;

/// `Ok` if the estimate is within [`MAX_INSTANCE_STEPS`], else the error with the estimate.
pub fn check_size(est: &Estimate) -> Result<(), RunError> {
    if est.instance_steps <= MAX_INSTANCE_STEPS {
        Ok(())
    } else {
        Err(RunError::TooLarge {
            instance_steps: est.instance_steps,
            cpu_wall_s: est.cpu_wall_s,
        })
    }
}

pub fn estimate(plan: &SweepPlan, dt_s: f64, instances: usize, batch: usize) -> Estimate {
    let steps_per_instance = match &plan.scenario {
        Scenario::Ramp(r) => (r.duration_s + r.hold_s) / dt_s,
        Scenario::TipIn(s) => (s.step_s + s.after_s + s.window_s) / dt_s,
        Scenario::Steady(s) => {
            let picks = sample_indices(plan, STEP_SAMPLE);
            let speeds: Vec<f64> = picks
                .iter()
                .filter_map(|&k| plan.params(k).ok())
                .map(|p| p.operating.speed_rpm)
                .collect();
            let mean_rev_s =
                speeds.iter().map(|n| 60.0 / n).sum::<f64>() / speeds.len().max(1) as f64;
            (s.settle_s + (s.window_revs as f64 + 1.0) * mean_rev_s) / dt_s
        }
    };
    let threads = rayon::current_num_threads();
    let instance_steps = steps_per_instance * instances as f64;
    let windows = plan.window_bounds().len() as f64;
    let columns = (plan.axes().len() + 5 + WindowMetrics::columns_names().len()) as f64;
    Estimate {
        instances,
        steps_per_instance,
        instance_steps,
        threads,
        cpu_wall_s: instance_steps / (CPU_STEPS_PER_S_PER_THREAD * threads as f64),
        // ids (8 B per instance), the id → index map and the journal index (≈ 80 B per selected).
        memory_bytes: plan.len() as f64 * 8.0
            + instances as f64 * 80.0
            + batch.min(instances.max(1)) as f64 * (INSTANCE_BYTES + windows * columns * 14.0),
        results_bytes: instances as f64 * windows * columns * 14.0,
    }
}

/// `1 h 02 min`, `3.4 s`.
pub fn human_duration(s: f64) -> String {
    if !s.is_finite() {
        return "?".into();
    }
    if s < 60.0 {
        format!("{s:.1} s")
    } else if s < 3600.0 {
        format!("{} min {:02} s", (s / 60.0) as u64, (s % 60.0) as u64)
    } else if s < 86400.0 * 3.0 {
        format!(
            "{} h {:02} min",
            (s / 3600.0) as u64,
            ((s % 3600.0) / 60.0) as u64
        )
    } else {
        format!("{:.1} days", s / 86400.0)
    }
}

/// `sweep plan` / `sweep run --dry-run`: what a run would do.
#[derive(Clone, Debug, Serialize)]
pub struct PlanReport {
    pub name: String,
    pub file: String,
    pub scenario: Scenario,
    /// Per factor: its paths and number of values.
    pub factors: Vec<(Vec<String>, usize)>,
    pub instances: usize,
    pub shard: Option<Shard>,
    pub selected: usize,
    pub step: StepReport,
    pub backend: Backend,
    /// Instances per batch and where the number came from (`--batch`, the grid, the adapter).
    pub batch: super::batching::BatchChoice,
    pub estimate: Estimate,
}

pub fn plan_report(
    plan: &SweepPlan,
    backend: Backend,
    shard: Option<Shard>,
    batch: Option<usize>,
) -> Result<PlanReport, RunError> {
    let step = resolve_step(plan, true)?;
    // The device batch needs the adapter: opened here as the run would open it (`auto` without
    // one runs on the CPU).
    let on_device = batch.is_none()
        && plan.batch_size.is_none()
        && backend != Backend::Cpu
        && crate::integrate::integrate(&[], step.dt_s, backend)
            .is_ok_and(|(_, b)| b.kind.starts_with("gpu"));
    let batch = super::batching::for_plan(plan, batch, on_device);
    let selected = match shard {
        Some(s) => plan
            .ids(step.dt_s)
            .into_iter()
            .filter(|&id| s.contains(id))
            .count(),
        None => plan.len(),
    };
    Ok(PlanReport {
        name: plan.name.clone(),
        file: plan.file.clone(),
        scenario: plan.scenario.clone(),
        factors: plan
            .factors
            .iter()
            .map(|f| (f.paths.clone(), f.rows.len()))
            .collect(),
        instances: plan.len(),
        shard,
        selected,
        estimate: estimate(plan, step.dt_s, selected, batch.size),
        step,
        backend,
        batch,
    })
}

pub(crate) fn scenario_text(s: &Scenario) -> String {
    match s {
        Scenario::Steady(s) => format!(
            "steady (settle {} s, window {} crank revolutions)",
            s.settle_s, s.window_revs
        ),
        Scenario::Ramp(r) => format!(
            "ramp ({}→{} rpm in {} s, hold {} s, {} windows of {} rpm)",
            r.from_rpm,
            r.to_rpm,
            r.duration_s,
            r.hold_s,
            r.windows_rpm().len(),
            r.window_rpm
        ),
        Scenario::TipIn(s) => format!(
            "tip_in (to {} N m at {} s over {} s, transient {} s, windows of {} s)",
            s.to_torque_nm, s.step_s, s.rise_s, s.after_s, s.window_s
        ),
    }
}

fn step_text(s: &StepReport) -> String {
    // A given step as written (1e-4), a computed one to 4 significant digits.
    let dt = match format!("{:e}", s.dt_s) {
        short if short.len() <= 8 => short,
        _ => format!("{:.3e}", s.dt_s),
    };
    let mut t = format!("{dt} s ({})", s.source);
    if let Some(c) = &s.choice {
        t.push_str(&format!(
            "; the automatic rule gives {:.3e} s (accuracy {:.3e}, stability {:.3e}, |λ|max {:.0} 1/s over {} instances)",
            c.dt_s, c.dt_accuracy_s, c.dt_stability_s, c.lambda_max, c.examined
        ));
    }
    if s.source == "default-fallback" {
        t.push_str(&format!(
            "\n        the automatic rule could not be evaluated ({}): the fallback step",
            s.first_infeasible.as_deref().unwrap_or("?")
        ));
    } else if s.sample_infeasible > 0 {
        t.push_str(&format!(
            "\n        {} of {} sampled instances have no equilibrium (e.g. {})",
            s.sample_infeasible,
            s.sampled,
            s.first_infeasible.as_deref().unwrap_or("?")
        ));
    }
    t
}

impl std::fmt::Display for PlanReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "grid `{}` ({})", self.name, self.file)?;
        writeln!(f, "scenario: {}", scenario_text(&self.scenario))?;
        if self.factors.is_empty() {
            writeln!(f, "axes: none (one instance)")?;
        }
        for (paths, n) in &self.factors {
            let kind = if paths.len() > 1 { "zip " } else { "" };
            writeln!(f, "axis: {kind}{} × {n}", paths.join(" + "))?;
        }
        write!(f, "instances: {}", self.instances)?;
        if let Some(s) = self.shard {
            write!(f, ", shard {s}: {}", self.selected)?;
        }
        writeln!(f)?;
        writeln!(f, "step: {}", step_text(&self.step))?;
        let backend = match self.backend {
            Backend::Auto => "auto",
            Backend::Gpu => "gpu",
            Backend::Cpu => "cpu",
        };
        writeln!(
            f,
            "backend: {backend}, batches of {} (from {})",
            self.batch.size, self.batch
        )?;
        let e = &self.estimate;
        writeln!(
            f,
            "estimate: {:.0} steps per instance, {:.2e} instance-steps; ≈ {} on the CPU reference ({} threads at {:.1e} instance-steps/s per thread, measured)",
            e.steps_per_instance,
            e.instance_steps,
            human_duration(e.cpu_wall_s),
            e.threads,
            CPU_STEPS_PER_S_PER_THREAD
        )?;
        write!(
            f,
            "memory: ≈ {} peak; metrics.csv ≈ {}",
            human_bytes(e.memory_bytes),
            human_bytes(e.results_bytes)
        )?;
        if e.cpu_wall_s > 86400.0 {
            write!(f, "\nwarning: more than a day on this machine; consider --shard K/N over several machines (docs/running.md)")?;
        }
        Ok(())
    }
}

impl From<&StepReport> for StepRecord {
    fn from(s: &StepReport) -> Self {
        Self {
            dt_s: s.dt_s,
            source: s.source.clone(),
            choice: s
                .choice
                .as_ref()
                .map(|c| serde_json::to_value(c).expect("a step choice is JSON")),
            sampled: s.sampled,
            sample_infeasible: s.sample_infeasible,
            first_infeasible: s.first_infeasible.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(sweep_extra: &str, base: &str) -> SweepPlan {
        let text = format!(
            "[sweep]\nscenario = \"steady\"\n{sweep_extra}\n[base]\n{base}\n[axes]\n\"controller.slip_rpm\" = [0, 20]\n\"operating.speed_rpm\" = [1100, 1400]\n"
        );
        SweepPlan::parse(&text, "t.toml").unwrap()
    }

    /// Without `step` the automatic rule decides, exactly as `step = "auto"` does; a given step is
    /// kept (and reported beside the rule's choice on request).
    #[test]
    fn a_grid_without_step_takes_the_automatic_rule() {
        let default = resolve_step(&plan("", ""), false).unwrap();
        let auto = resolve_step(&plan("step = \"auto\"", ""), false).unwrap();
        assert_eq!(default.source, "default");
        assert_eq!(auto.source, "auto");
        assert_eq!(default.dt_s, auto.dt_s);
        assert_eq!(default.choice, auto.choice);
        let c = default.choice.as_ref().expect("the rule ran");
        assert_eq!(default.dt_s, c.dt_s);
        assert!(default.dt_s > crate::grid::FALLBACK_STEP_S, "{default:?}");
        let given = resolve_step(&plan("step = 1e-4", ""), true).unwrap();
        assert_eq!((given.dt_s, given.source.as_str()), (1e-4, "given"));
        assert_eq!(given.choice, default.choice);
    }

    /// Where the rule cannot be evaluated (no sampled instance has an equilibrium), the default
    /// runs at the fallback step with the reason recorded; an explicit "auto" is an error.
    #[test]
    fn the_default_step_falls_back_where_the_rule_cannot_be_evaluated() {
        let impossible = "\"operating.torque\" = 1000";
        let d = resolve_step(&plan("", impossible), false).unwrap();
        assert_eq!(d.source, "default-fallback");
        assert_eq!(d.dt_s, crate::grid::FALLBACK_STEP_S);
        assert_eq!(d.sample_infeasible, d.sampled);
        assert!(
            d.first_infeasible
                .as_deref()
                .unwrap()
                .contains("equilibrium"),
            "{d:?}"
        );
        assert!(step_text(&d).contains("could not be evaluated"));
        assert!(matches!(
            resolve_step(&plan("step = \"auto\"", impossible), false),
            Err(RunError::NoFeasibleSample { .. })
        ));
    }
}

//! The engine as a library call, without a results folder: instances built from base parameters
//! plus per-row overrides, integrated in one batch on the chosen backend, one status and one
//! metrics row per instance. `sweep run` ([`crate::run`]) integrates its batches through
//! [`integrate_prepared`]; the Python package (`python/`, docs/python.md) is built on
//! [`ParamBatch`] and [`scenario_named`].
//!
//! A [`ParamBatch`] is the shape a vectorised optimiser wants: a (n × p) matrix `x` of values for
//! `p` parameter paths gives a (n × m) matrix of metrics, m = windows × (the [`METRIC_COLUMNS`] and
//! the default orders' levels). A row
//! whose parameters are out of bounds or have no equilibrium is `infeasible`, one whose state
//! blows up `non_finite`: its metrics are NaN and the rest of the batch is unaffected.

use std::sync::atomic::Ordering;
use std::time::Duration;

use crate::error::{ParamError, SetupError};
use crate::integrate::{integrate, Backend, BackendInfo, IntegrateError};
use crate::metrics::{InstanceResult, InstanceStatus, METRIC_COLUMNS};
use crate::model::params::DrivelineParams;
use crate::orders::OrderSet;
use crate::scenario::{Instance, Scenario};

/// A scenario by name with its default settings: `steady` or `ramp` (docs/model.md §4).
pub fn scenario_named(name: &str) -> Result<Scenario, String> {
    Scenario::named(name)
        .ok_or_else(|| format!("unknown scenario `{name}` (expected steady or ramp)"))
}

/// Integrates the instances that prepared and returns one result per entry of `prepared`, in order;
/// an entry that failed to prepare is `infeasible` with the reason (no steps, no windows).
/// `progress` is called with the number of this batch's instances finished so far, every
/// [`crate::run::PROGRESS_INTERVAL_S`] while the batch integrates.
pub fn integrate_prepared(
    prepared: Vec<Result<Instance, SetupError>>,
    dt_s: f64,
    backend: Backend,
    progress: &mut dyn FnMut(usize),
) -> Result<(Vec<InstanceResult>, BackendInfo), IntegrateError> {
    let mut ok = Vec::with_capacity(prepared.len());
    let mut slots = Vec::with_capacity(prepared.len());
    for r in prepared {
        slots.push(r.map(|i| {
            ok.push(i);
            ok.len() - 1
        }));
    }
    let (results, info) = integrate_reporting(&ok, dt_s, backend, progress)?;
    let mut results: Vec<Option<InstanceResult>> = results.into_iter().map(Some).collect();
    let all = slots
        .into_iter()
        .map(|slot| match slot {
            Ok(i) => results[i].take().expect("each result is taken once"),
            Err(reason) => InstanceResult {
                status: InstanceStatus::Infeasible {
                    reason: reason.to_string(),
                },
                windows: vec![],
                steps: 0,
                settle: None,
            },
        })
        .collect();
    Ok((all, info))
}

/// [`integrate`] on a thread of its own, calling `progress` with the instances of `instances`
/// finished so far ([`crate::integrate::INSTANCES_DONE`]'s growth) every
/// [`crate::run::PROGRESS_INTERVAL_S`] until it returns.
fn integrate_reporting(
    instances: &[Instance],
    dt: f64,
    backend: Backend,
    progress: &mut dyn FnMut(usize),
) -> Result<(Vec<InstanceResult>, BackendInfo), IntegrateError> {
    use crate::integrate::INSTANCES_DONE;
    let start = INSTANCES_DONE.load(Ordering::Relaxed);
    let every = Duration::from_secs_f64(crate::run::PROGRESS_INTERVAL_S);
    std::thread::scope(|scope| {
        let (tx, rx) = std::sync::mpsc::channel();
        scope.spawn(move || {
            let _ = tx.send(integrate(instances, dt, backend));
        });
        loop {
            match rx.recv_timeout(every) {
                Ok(r) => return r,
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                    let done = INSTANCES_DONE.load(Ordering::Relaxed).saturating_sub(start);
                    progress(done as usize);
                }
                // The thread panicked before sending: the scope re-raises its panic on return.
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(IntegrateError::Device(
                        "the integration thread panicked".into(),
                    ))
                }
            }
        }
    })
}

/// A batch template: base parameters, a scenario, a step, and the parameter paths the columns of
/// an evaluation matrix set.
#[derive(Clone, Debug)]
pub struct ParamBatch {
    base: DrivelineParams,
    scenario: Scenario,
    paths: Vec<String>,
    dt_s: f64,
}

/// One evaluation: per row its result, and the backend that ran the batch.
#[derive(Clone, Debug)]
pub struct BatchOutput {
    pub results: Vec<InstanceResult>,
    pub backend: BackendInfo,
}

/// Why a [`ParamBatch`] cannot be built or evaluated (a bad row is not an error: it is a status).
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    #[error(transparent)]
    Param(#[from] ParamError),
    #[error("parameter `{path}` is {found}, not a number: a batch column sets numbers only")]
    NotANumber { path: String, found: String },
    #[error("the evaluation matrix has {len} values, not a multiple of the {paths} paths")]
    Shape { len: usize, paths: usize },
    #[error("step {0} s is not within [1e-7, 1e-2]")]
    Step(f64),
    #[error(transparent)]
    Integrate(#[from] IntegrateError),
    #[error("a batch runs the steady or the ramp scenario, not tip_in (its per-revolution windows depend on each row's speed: run it with `sweep point --scenario tip_in`)")]
    TipIn,
}

impl ParamBatch {
    /// Checks that every path names a numeric parameter of `base` (an unknown path is an error
    /// naming it, with the nearest valid path) and that the step is within [1e-7, 1e-2] s (the
    /// command line's range).
    pub fn new(
        base: DrivelineParams,
        scenario: Scenario,
        paths: Vec<String>,
        dt_s: f64,
    ) -> Result<Self, BatchError> {
        if !(1e-7..=1e-2).contains(&dt_s) {
            return Err(BatchError::Step(dt_s));
        }
        if matches!(scenario, Scenario::TipIn(_)) {
            return Err(BatchError::TipIn);
        }
        for p in &paths {
            match base.get_path(p)? {
                serde_json::Value::Number(_) | serde_json::Value::Null => {}
                other => {
                    return Err(BatchError::NotANumber {
                        path: p.clone(),
                        found: other.to_string(),
                    })
                }
            }
        }
        Ok(Self {
            base,
            scenario,
            paths,
            dt_s,
        })
    }

    pub fn paths(&self) -> &[String] {
        &self.paths
    }

    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// Measurement windows of the scenario (1 for steady).
    pub fn windows(&self) -> usize {
        match &self.scenario {
            Scenario::Steady(_) => 1,
            Scenario::Ramp(r) => r.windows_rpm().len(),
            Scenario::TipIn(_) => unreachable!("ParamBatch::new refuses tip_in"),
        }
    }

    /// The names of one window's metrics, as metrics.csv's metric columns: [`METRIC_COLUMNS`],
    /// then the order levels of the default orders ([`OrderSet::columns`]).
    fn window_metric_names() -> Vec<String> {
        METRIC_COLUMNS
            .iter()
            .map(|m| m.to_string())
            .chain(OrderSet::default().columns())
            .collect()
    }

    /// The names of the m metric columns: one window's ([`Self::window_metric_names`]) for one
    /// window, else `w{k}.{metric}` window by window.
    pub fn metric_names(&self) -> Vec<String> {
        let w = self.windows();
        let names = Self::window_metric_names();
        (0..w)
            .flat_map(|k| {
                names.iter().map(move |m| match w {
                    1 => m.clone(),
                    _ => format!("w{k}.{m}"),
                })
            })
            .collect()
    }

    /// Base parameters with row `x` (one value per path) applied, prepared for the scenario.
    fn prepare(&self, x: &[f64]) -> Result<Instance, SetupError> {
        let mut p = self.base.clone();
        for (path, &v) in self.paths.iter().zip(x) {
            let value = serde_json::Number::from_f64(v)
                .map(serde_json::Value::Number)
                .ok_or_else(|| ParamError::OutOfRange {
                    path: path.clone(),
                    value: v,
                    bound: "finite".into(),
                })?;
            p.set_path(path, value)?;
        }
        Instance::prepare(&p, &self.scenario)
    }

    /// Evaluates the rows of `x` (row-major, n × paths) in one batch on `backend`.
    pub fn evaluate(&self, x: &[f64], backend: Backend) -> Result<BatchOutput, BatchError> {
        use rayon::prelude::*;
        let p = self.paths.len();
        if (p == 0 && !x.is_empty()) || (p > 0 && x.len() % p != 0) {
            return Err(BatchError::Shape {
                len: x.len(),
                paths: p,
            });
        }
        let prepared: Vec<_> = if p == 0 {
            vec![self.prepare(&[])]
        } else {
            x.par_chunks(p).map(|row| self.prepare(row)).collect()
        };
        let (results, backend) = integrate_prepared(prepared, self.dt_s, backend, &mut |_| {})?;
        Ok(BatchOutput { results, backend })
    }

    /// The metrics row of one result (length [`Self::metric_names`]): NaN throughout unless the
    /// instance completed, and NaN in a window it did not close.
    pub fn metrics_row(&self, r: &InstanceResult) -> Vec<f64> {
        let per_window = Self::window_metric_names().len();
        let mut row = Vec::with_capacity(self.windows() * per_window);
        for k in 0..self.windows() {
            match (&r.status, r.windows.get(k).and_then(Option::as_ref)) {
                (InstanceStatus::Completed, Some(m)) => {
                    row.extend(m.values());
                    row.extend(&m.order_levels_db);
                }
                _ => row.extend(std::iter::repeat_n(f64::NAN, per_window)),
            }
        }
        row
    }
}

/// The reason a result is not completed, in words (empty when it completed).
pub fn status_reason(s: &InstanceStatus) -> String {
    match s {
        InstanceStatus::Completed => String::new(),
        InstanceStatus::NonFinite { t_s } => format!("the state became non-finite at t = {t_s} s"),
        InstanceStatus::StepLimit { t_s } => {
            format!("the run hit its time limit at t = {t_s} s before its windows filled")
        }
        InstanceStatus::Infeasible { reason } => reason.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::SteadySettings;

    fn batch(paths: &[&str]) -> Result<ParamBatch, BatchError> {
        let mut base = DrivelineParams::default();
        base.set_path("operating.torque", serde_json::json!(150.0))
            .unwrap();
        ParamBatch::new(
            base,
            Scenario::Steady(SteadySettings {
                settle_s: 0.5,
                window_revs: 4,
                ..Default::default()
            }),
            paths.iter().map(|s| s.to_string()).collect(),
            1e-4,
        )
    }

    #[test]
    fn an_unknown_path_is_named_with_a_suggestion() {
        let e = batch(&["controller.slip_rmp"]).unwrap_err().to_string();
        assert!(e.contains("controller.slip_rmp"), "{e}");
        assert!(e.contains("controller.slip_rpm"), "{e}");
        // A list is not a column of numbers.
        let e = batch(&["engine.wot_speed_rpm"]).unwrap_err();
        assert!(matches!(e, BatchError::NotANumber { .. }), "{e}");
    }

    #[test]
    fn a_bad_row_is_a_status_and_the_others_run_as_single_instances() {
        let b = batch(&["controller.slip_rpm", "operating.speed_rpm"]).unwrap();
        let x = [20.0, 1250.0, -5.0, 1250.0, 40.0, 1400.0];
        let out = b.evaluate(&x, Backend::Cpu).unwrap();
        assert_eq!(out.results.len(), 3);
        assert_eq!(out.results[1].status.label(), "infeasible");
        assert!(status_reason(&out.results[1].status).contains("controller.slip_rpm"));
        assert!(b.metrics_row(&out.results[1]).iter().all(|v| v.is_nan()));
        // The good rows equal the same instance integrated on its own.
        for (k, row) in [[20.0, 1250.0], [40.0, 1400.0]].iter().enumerate() {
            let alone =
                crate::integrate::cpu::run_instance::<f64>(&b.prepare(row).unwrap(), 1e-4, |_| {});
            let r = &out.results[2 * k];
            assert_eq!(r, &alone);
            let m = b.metrics_row(r);
            assert_eq!(m.len(), b.metric_names().len());
            assert_eq!(
                m.len(),
                METRIC_COLUMNS.len() + 16,
                "the metrics and 4 locations × 4 orders"
            );
            assert!(m.iter().all(|v| v.is_finite()));
        }
    }

    #[test]
    fn a_matrix_that_is_not_rows_of_the_paths_is_refused() {
        let b = batch(&["controller.slip_rpm", "operating.speed_rpm"]).unwrap();
        assert!(matches!(
            b.evaluate(&[1.0, 2.0, 3.0], Backend::Cpu),
            Err(BatchError::Shape { len: 3, paths: 2 })
        ));
    }
}

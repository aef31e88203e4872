//! `sweep._native`: the engine's library API ([`sweep::batch`], [`sweep::run`]) for the Python
//! package `sweep` (python/sweep/__init__.py, docs/python.md). Values cross as JSON text (parameter
//! trees, scenarios, results) and as native-endian f64 bytes (the evaluation matrices), so the
//! module needs neither numpy's C API nor a conversion crate; the Python side wraps them.
//! Every integration runs with the interpreter detached (the GIL released).

use std::path::PathBuf;

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use sweep::batch::{scenario_named, status_reason, BatchError, ParamBatch};
use sweep::grid::SweepPlan;
use sweep::integrate::Backend;
use sweep::model::params::DrivelineParams;
use sweep::results::schema::{declared_metrics_type, ColumnType};
use sweep::run::RunOptions;
use sweep::scenario::Scenario;

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn backend(name: &str) -> PyResult<Backend> {
    name.parse().map_err(value_error)
}

/// The defaults with `overrides` (a JSON object of dotted path → value) applied path by path.
fn params_with(overrides: &str) -> PyResult<DrivelineParams> {
    let tree: serde_json::Map<String, serde_json::Value> =
        serde_json::from_str(overrides).map_err(|e| value_error(format!("parameters: {e}")))?;
    let mut p = DrivelineParams::default();
    for (path, v) in tree {
        p.set_path(&path, v).map_err(value_error)?;
    }
    Ok(p)
}

/// A scenario from JSON: a name (`"steady"`, `"ramp"`) or `{"steady": {...}}` / `{"ramp": {...}}`
/// with the settings of docs/model.md §4.
fn scenario(json: &str) -> PyResult<Scenario> {
    match serde_json::from_str(json).map_err(value_error)? {
        serde_json::Value::String(name) => scenario_named(&name).map_err(value_error),
        // The keys given over the scenario's defaults, as a grid's [sweep.steady] is read.
        v => Scenario::from_user_json(v).map_err(|e| value_error(format!("scenario: {e}"))),
    }
}

fn batch_error(e: BatchError) -> PyErr {
    match e {
        BatchError::Integrate(e) => PyRuntimeError::new_err(e.to_string()),
        other => value_error(other),
    }
}

/// One instance: the defaults with `params` applied, integrated on `backend` with step `dt_s`.
/// Returns `sweep point`'s JSON (status, windows, steps).
#[pyfunction]
fn point(
    py: Python<'_>,
    params: &str,
    scenario_json: &str,
    backend_name: &str,
    dt_s: f64,
) -> PyResult<String> {
    let b = ParamBatch::new(params_with(params)?, scenario(scenario_json)?, vec![], dt_s)
        .map_err(batch_error)?;
    let backend = backend(backend_name)?;
    let out = py
        .detach(|| b.evaluate(&[], backend))
        .map_err(batch_error)?;
    serde_json::to_string(&out.results[0]).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// `sweep run` on a grid given as a file path or as TOML text (`file` names it in errors): the
/// results folder written by the engine, then the grid's `[table]` stage as the command line runs
/// it, and the plots if asked. Returns the report as JSON (`out`, `state`, `counts`, `backend`, …).
#[pyfunction]
#[pyo3(signature = (path, text, out, backend_name, resume, batch_size, plots))]
#[allow(clippy::too_many_arguments)]
fn run(
    py: Python<'_>,
    path: Option<PathBuf>,
    text: Option<String>,
    out: Option<PathBuf>,
    backend_name: Option<&str>,
    resume: bool,
    batch_size: Option<usize>,
    plots: bool,
) -> PyResult<String> {
    let plan = match (&path, text) {
        (Some(p), None) => SweepPlan::load(p),
        (None, Some(t)) => SweepPlan::parse(&t, "<dict>"),
        _ => return Err(value_error("give the grid as a path or as TOML text")),
    }
    .map_err(value_error)?;
    let opts = RunOptions {
        out: out.unwrap_or_else(|| PathBuf::from("results/runs").join(&plan.name)),
        backend: backend_name
            .map(backend)
            .transpose()?
            .unwrap_or(plan.backend),
        backend_explicit: backend_name.is_some(),
        resume,
        shard: None,
        batch: batch_size,
        format: sweep::results::TableFormat::default(),
        force: false,
        stop: None,
    };
    let report = py.detach(|| -> Result<_, String> {
        let report = sweep::run::run(&plan, &opts, &mut |_| {}).map_err(|e| e.to_string())?;
        if report.state == sweep::run::RunState::Complete {
            if plan.table.is_some() {
                let t = sweep::decide::table::TableOptions {
                    closed_loop: Some(Default::default()),
                    ..Default::default()
                };
                sweep::decide::table::table(&opts.out, &t).map_err(|e| e.to_string())?;
            }
            if plots {
                sweep::plot::after_run(&opts.out, sweep::plot::Format::Png);
            }
        }
        Ok(report)
    });
    let report = report.map_err(PyRuntimeError::new_err)?;
    serde_json::to_string(&report).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// The contract's type of each metrics.csv column of `header`: `float`, `integer`, `bool`,
/// `text`, or `axis` (a swept parameter: its values decide).
#[pyfunction]
fn metrics_column_kinds(header: Vec<String>) -> Vec<&'static str> {
    header
        .iter()
        .map(|h| {
            declared_metrics_type(h).map_or("axis", |kind| match kind {
                ColumnType::Float => "float",
                ColumnType::Integer => "integer",
                ColumnType::Bool => "bool",
                // metrics.csv writes the 64-bit id as 16 hex digits (metrics.parquet as uint64).
                ColumnType::Text | ColumnType::Id => "text",
            })
        })
        .collect()
}

/// Every parameter (`sweep params --json`): path, unit, default, bounds, meaning, as JSON.
#[pyfunction]
fn params_listing() -> PyResult<String> {
    serde_json::to_string(&DrivelineParams::listing())
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// A [`ParamBatch`] and the backend its evaluations run on.
#[pyclass(frozen)]
struct NativeBatch {
    batch: ParamBatch,
    backend: Backend,
}

#[pymethods]
impl NativeBatch {
    #[new]
    fn new(
        base_params: &str,
        scenario_json: &str,
        paths: Vec<String>,
        backend_name: &str,
        dt_s: f64,
    ) -> PyResult<Self> {
        Ok(Self {
            batch: ParamBatch::new(
                params_with(base_params)?,
                scenario(scenario_json)?,
                paths,
                dt_s,
            )
            .map_err(batch_error)?,
            backend: backend(backend_name)?,
        })
    }

    #[getter]
    fn metric_names(&self) -> Vec<String> {
        self.batch.metric_names()
    }

    #[getter]
    fn paths(&self) -> Vec<String> {
        self.batch.paths().to_vec()
    }

    /// Evaluates `x` (native-endian f64, row-major n × paths) in one batch. Returns the metrics
    /// (f64 bytes, n × metric_names), each row's status label and reason, and the backend's
    /// description.
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        x: &[u8],
    ) -> PyResult<(Bound<'py, PyBytes>, Vec<&'static str>, Vec<String>, String)> {
        if x.len() % 8 != 0 {
            return Err(value_error(
                "the matrix bytes are not a whole number of f64",
            ));
        }
        let values: Vec<f64> = x
            .chunks_exact(8)
            .map(|b| f64::from_ne_bytes(b.try_into().expect("8 bytes")))
            .collect();
        let out = py
            .detach(|| self.batch.evaluate(&values, self.backend))
            .map_err(batch_error)?;
        let mut bytes = Vec::with_capacity(out.results.len() * self.batch.metric_names().len() * 8);
        for r in &out.results {
            for v in self.batch.metrics_row(r) {
                bytes.extend_from_slice(&v.to_ne_bytes());
            }
        }
        Ok((
            PyBytes::new(py, &bytes),
            out.results.iter().map(|r| r.status.label()).collect(),
            out.results
                .iter()
                .map(|r| status_reason(&r.status))
                .collect(),
            format!("{} ({})", out.backend.kind, out.backend.description),
        ))
    }
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(point, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(metrics_column_kinds, m)?)?;
    m.add_function(wrap_pyfunction!(params_listing, m)?)?;
    m.add_class::<NativeBatch>()?;
    Ok(())
}

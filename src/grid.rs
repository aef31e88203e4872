//! Grid files (first cut of issue 4): `[sweep]` settings, `[base]` overrides and `[axes]` whose
//! Cartesian product is the set of instances. Every key addresses a parameter by its dotted path
//! (see [`DrivelineParams::set_path`]).
//!
//! ```toml
//! [sweep]
//! name = "quick"
//! scenario = "steady"          # or "ramp"
//! step = 1e-4                  # seconds, or "auto"
//! [sweep.steady]               # optional: settle_s, window_revs
//! [base]
//! "operating.torque" = 150
//! [axes]
//! "controller.slip_rpm" = [0, 10, 20, 30, 40, 50]
//! "operating.speed_rpm" = { linspace = [1000, 1500, 6] }
//! ```

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use crate::model::params::DrivelineParams;
use crate::scenario::{RampSettings, Scenario, SteadySettings};

#[derive(Debug, thiserror::Error)]
pub enum GridError {
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    #[error("{file}: {message}")]
    Invalid { file: String, message: String },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GridSpec {
    sweep: SweepSpec,
    #[serde(default)]
    base: BTreeMap<String, toml::Value>,
    #[serde(default)]
    axes: BTreeMap<String, AxisSpec>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepSpec {
    name: String,
    scenario: String,
    #[serde(default)]
    step: Option<toml::Value>,
    #[serde(default)]
    steady: Option<SteadySettings>,
    #[serde(default)]
    ramp: Option<RampSettings>,
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum AxisSpec {
    List(Vec<toml::Value>),
    Linspace { linspace: (f64, f64, usize) },
}

/// A validated grid: the scenario, the step and one parameter set per instance.
#[derive(Debug, Clone)]
pub struct SweepPlan {
    pub name: String,
    pub scenario: Scenario,
    /// `None` = automatic.
    pub step_s: Option<f64>,
    /// Swept paths, in the order of the CSV columns.
    pub axes: Vec<String>,
    /// Per instance: its axis values and its full parameter set.
    pub instances: Vec<(Vec<serde_json::Value>, DrivelineParams)>,
    /// The grid text as given (for the manifest).
    pub source: String,
}

fn to_json(v: &toml::Value) -> serde_json::Value {
    serde_json::to_value(v).unwrap_or(serde_json::Value::Null)
}

impl SweepPlan {
    pub fn load(path: &Path) -> Result<Self, GridError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| GridError::Parse { file: file.clone(), message: format!("cannot read: {e}") })?;
        Self::parse(&text, &file)
    }

    pub fn parse(text: &str, file: &str) -> Result<Self, GridError> {
        let invalid = |message: String| GridError::Invalid { file: file.to_string(), message };
        let spec: GridSpec =
            toml::from_str(text).map_err(|e| GridError::Parse { file: file.to_string(), message: e.to_string() })?;
        let scenario = match spec.sweep.scenario.as_str() {
            "steady" => Scenario::Steady(spec.sweep.steady.unwrap_or_default()),
            "ramp" => Scenario::Ramp(spec.sweep.ramp.unwrap_or_default()),
            other => return Err(invalid(format!("[sweep] scenario = \"{other}\": expected \"steady\" or \"ramp\""))),
        };
        let step_s = match &spec.sweep.step {
            None => Some(1e-4),
            Some(toml::Value::String(s)) if s == "auto" => None,
            Some(v) => match v.as_float().or_else(|| v.as_integer().map(|i| i as f64)) {
                Some(x) if x > 0.0 && x < 1e-2 => Some(x),
                _ => return Err(invalid(format!("[sweep] step = {v}: expected \"auto\" or seconds in (0, 0.01)"))),
            },
        };
        let mut base = DrivelineParams::default();
        for (path, v) in &spec.base {
            base.set_path(path, to_json(v)).map_err(|e| invalid(format!("[base] {e}")))?;
        }
        let mut axes = Vec::new();
        let mut values: Vec<Vec<serde_json::Value>> = Vec::new();
        for (path, a) in &spec.axes {
            let vals: Vec<serde_json::Value> = match a {
                AxisSpec::List(v) => v.iter().map(to_json).collect(),
                AxisSpec::Linspace { linspace: (lo, hi, n) } => {
                    if *n < 2 {
                        return Err(invalid(format!("[axes] {path}: linspace needs at least 2 points")));
                    }
                    (0..*n).map(|k| serde_json::json!(lo + (hi - lo) * k as f64 / (*n - 1) as f64)).collect()
                }
            };
            if vals.is_empty() {
                return Err(invalid(format!("[axes] {path}: empty axis")));
            }
            axes.push(path.clone());
            values.push(vals);
        }
        // Cartesian product, last axis fastest.
        let mut instances = vec![(Vec::new(), base.clone())];
        for (path, vals) in axes.iter().zip(&values) {
            let mut next = Vec::with_capacity(instances.len() * vals.len());
            for (tags, p) in &instances {
                for v in vals {
                    let mut q = p.clone();
                    q.set_path(path, v.clone()).map_err(|e| invalid(format!("[axes] {e}")))?;
                    let mut t = tags.clone();
                    t.push(v.clone());
                    next.push((t, q));
                }
            }
            instances = next;
        }
        for (tags, p) in &instances {
            p.validate().map_err(|e| invalid(format!("instance {tags:?}: {e}")))?;
        }
        Ok(Self { name: spec.sweep.name, scenario, step_s, axes, instances, source: text.to_string() })
    }
}

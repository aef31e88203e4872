//! The search problem a grid defines: its decision axes are the genes, the combinations of its
//! other axes are the windows (each searched on its own), its two `[objectives]` the objectives.
//! A design is a window and a gene vector; with value genes it is exactly one instance of the
//! grid (the same parameters and id as in the exhaustive run), with continuous genes the window's
//! instance with the decision paths set to the genes.

use rayon::prelude::*;
use serde_json::Value as Json;

use super::nsga2::Bounds;
use crate::error::SetupError;
use crate::grid::{GeneKind, SweepPlan};
use crate::integrate::{Backend, BackendInfo, IntegrateError};
use crate::metrics::{InstanceStatus, WindowMetrics, METRIC_COLUMNS};
use crate::metrics_fuel::{instance_fuel, FuelMetrics, FUEL_COLUMNS};
use crate::model::params::DrivelineParams;
use crate::scenario::Instance;

/// Where an objective's value is in an instance's results: a window metric
/// ([`METRIC_COLUMNS`]), an order level (`WindowMetrics::order_levels_db`, in the order of
/// `OrderSet::columns`) or a fuel metric ([`FUEL_COLUMNS`], computed on the host from the
/// instance's fuel map).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ObjectiveColumn {
    Metric(usize),
    Order(usize),
    Fuel(usize),
}

impl ObjectiveColumn {
    /// The column named `name` among `order_columns` and the metric and fuel columns (the grid
    /// parser accepted only these names).
    fn of(name: &str, order_columns: &[String]) -> Self {
        if let Some(k) = METRIC_COLUMNS.iter().position(|c| *c == name) {
            Self::Metric(k)
        } else if let Some(k) = order_columns.iter().position(|c| c == name) {
            Self::Order(k)
        } else if let Some(k) = FUEL_COLUMNS.iter().position(|c| *c == name) {
            Self::Fuel(k)
        } else {
            unreachable!("the grid parser accepts only metric, order and fuel columns: {name}")
        }
    }

    /// The value in window metrics `m` with fuel metrics `fuel`; NaN where there is none.
    fn value(self, m: &WindowMetrics, fuel: Option<&FuelMetrics>) -> f64 {
        match self {
            Self::Metric(k) => m.values()[k],
            Self::Order(k) => m.order_levels_db[k],
            Self::Fuel(k) => fuel.and_then(|f| f.values()[k]).unwrap_or(f64::NAN),
        }
    }
}

/// The genes, windows and objectives of a searched grid.
#[derive(Clone, Debug)]
pub struct Problem {
    /// Decision paths, one gene each, in grid order.
    pub gene_paths: Vec<String>,
    /// Each gene's axis values (numbers).
    pub gene_values: Vec<Vec<f64>>,
    /// The other axes' paths (the window columns), in grid order.
    pub window_paths: Vec<String>,
    /// Each window's values of `window_paths` (as written in metrics.csv).
    pub windows: Vec<Vec<Json>>,
    /// The two objectives (metric columns).
    pub objectives: [String; 2],
    pub genes: GeneKind,
    /// Per factor of the plan: `Some(gene)` for a decision axis, `None` for a window axis.
    factor_gene: Vec<Option<usize>>,
    /// Each window's digit of each window factor.
    window_digits: Vec<Vec<usize>>,
    objective_columns: [ObjectiveColumn; 2],
}

impl Problem {
    /// The problem of `plan` (whose `[sweep] search` and `[objectives]` the grid parser checked).
    pub fn of(plan: &SweepPlan) -> Self {
        let o = plan
            .objectives
            .as_ref()
            .expect("a search grid has [objectives]");
        let search = plan
            .search
            .as_ref()
            .expect("a search grid has [sweep] search");
        let mut gene_paths = Vec::new();
        let mut gene_values = Vec::new();
        let mut window_paths = Vec::new();
        let mut window_sizes = Vec::new();
        let mut factor_gene = Vec::new();
        for f in &plan.factors {
            let path = &f.paths[0];
            if o.decision.contains(path) {
                factor_gene.push(Some(gene_paths.len()));
                gene_paths.push(path.clone());
                gene_values.push(f.rows.iter().map(|r| r[0].as_f64().unwrap()).collect());
            } else {
                factor_gene.push(None);
                window_paths.push(path.clone());
                window_sizes.push(f.rows.len());
            }
        }
        // Window digits, first window axis slowest (the grid's order).
        let count: usize = window_sizes.iter().product();
        let window_digits: Vec<Vec<usize>> = (0..count)
            .map(|mut w| {
                let mut d = vec![0; window_sizes.len()];
                for k in (0..window_sizes.len()).rev() {
                    d[k] = w % window_sizes[k];
                    w /= window_sizes[k];
                }
                d
            })
            .collect();
        let window_factors: Vec<usize> = (0..plan.factors.len())
            .filter(|&k| factor_gene[k].is_none())
            .collect();
        let windows = window_digits
            .iter()
            .map(|d| {
                d.iter()
                    .zip(&window_factors)
                    .map(|(&i, &k)| plan.factors[k].rows[i][0].clone())
                    .collect()
            })
            .collect();
        let order_columns = plan.orders.columns();
        let col = |m: &str| ObjectiveColumn::of(m, &order_columns);
        Self {
            gene_paths,
            gene_values,
            window_paths,
            windows,
            objectives: [o.minimise[0].clone(), o.minimise[1].clone()],
            genes: search.genes,
            factor_gene,
            window_digits,
            objective_columns: [col(&o.minimise[0]), col(&o.minimise[1])],
        }
    }

    /// The genes' bounds: value indices 0 … len − 1, or the axis's smallest and largest value.
    pub fn bounds(&self) -> Bounds {
        let integer = self.genes == GeneKind::Values;
        let (lo, hi) = self
            .gene_values
            .iter()
            .map(|v| match integer {
                true => (0.0, (v.len() - 1) as f64),
                false => (
                    v.iter().copied().fold(f64::INFINITY, f64::min),
                    v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                ),
            })
            .unzip();
        Bounds { lo, hi, integer }
    }

    /// The parameter values a gene vector stands for (the axis value of an index, or the gene).
    pub fn values_of(&self, genes: &[f64]) -> Vec<f64> {
        match self.genes {
            GeneKind::Values => genes
                .iter()
                .zip(&self.gene_values)
                .map(|(&g, v)| v[g as usize])
                .collect(),
            GeneKind::Continuous => genes.to_vec(),
        }
    }

    /// The plan index of window `w` with gene digits `genes` (value genes) or 0 (continuous).
    fn plan_index(&self, plan: &SweepPlan, w: usize, genes: &[f64]) -> usize {
        let mut index = 0;
        let mut window_axis = 0;
        for (k, f) in plan.factors.iter().enumerate() {
            let digit = match self.factor_gene[k] {
                Some(g) if self.genes == GeneKind::Values => genes[g] as usize,
                Some(_) => 0,
                None => {
                    window_axis += 1;
                    self.window_digits[w][window_axis - 1]
                }
            };
            index = index * f.rows.len() + digit;
        }
        index
    }

    /// The parameters of design (window `w`, `genes`).
    fn params(
        &self,
        plan: &SweepPlan,
        w: usize,
        genes: &[f64],
    ) -> Result<DrivelineParams, SetupError> {
        let mut p = plan.params(self.plan_index(plan, w, genes))?;
        if self.genes == GeneKind::Continuous {
            for (path, &v) in self.gene_paths.iter().zip(genes) {
                p.set_path(path, Json::from(v))?;
            }
        }
        Ok(p)
    }

    /// Design (window `w`, `genes`) prepared for the plan's scenario; the error (a panic too) is
    /// its `infeasible` reason.
    fn prepare(&self, plan: &SweepPlan, w: usize, genes: &[f64]) -> Result<Instance, SetupError> {
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            Instance::prepare(&self.params(plan, w, genes)?, &plan.scenario)
        }))
        .unwrap_or_else(|e| Err(SetupError::Internal(crate::error::panic_message(&*e))))
    }

    /// The objectives of each design `(window, genes)`, all in one batch on `backend`; a design
    /// that does not complete, or that ran with the governor at full load
    /// (`full_load_fraction` > 0: not at its window's operating point, as the slip table treats
    /// such rows), gets (+∞, +∞), so that it never reaches a front.
    pub fn evaluate(
        &self,
        plan: &SweepPlan,
        designs: &[(usize, Vec<f64>)],
        dt_s: f64,
        backend: Backend,
        progress: &mut dyn FnMut(usize),
    ) -> Result<(Vec<[f64; 2]>, BackendInfo), IntegrateError> {
        let prepared: Vec<_> = designs
            .par_iter()
            .map(|(w, g)| self.prepare(plan, *w, g))
            .collect();
        let (results, info) = crate::batch::integrate_prepared(prepared, dt_s, backend, progress)?;
        let fuel_needed = self
            .objective_columns
            .iter()
            .any(|c| matches!(c, ObjectiveColumn::Fuel(_)));
        let objectives = results
            .par_iter()
            .zip(designs)
            .map(|(r, (w, g))| {
                let (InstanceStatus::Completed, Some(m)) =
                    (&r.status, r.windows.first().and_then(Option::as_ref))
                else {
                    return [f64::INFINITY; 2];
                };
                if m.full_load_fraction > 0.0 {
                    return [f64::INFINITY; 2];
                }
                let fuel = match fuel_needed {
                    true => self
                        .params(plan, *w, g)
                        .map(|p| instance_fuel(&p, &plan.scenario, &r.windows))
                        .unwrap_or_default(),
                    false => Vec::new(),
                };
                let fuel = fuel.first().and_then(Option::as_ref);
                let o = self.objective_columns.map(|c| c.value(m, fuel));
                if o.iter().all(|x| x.is_finite()) {
                    o
                } else {
                    [f64::INFINITY; 2]
                }
            })
            .collect();
        Ok((objectives, info))
    }
}

//! A search against the exhaustive run of the same grid (`sweep run GRID --exhaustive`): per
//! window the exact front of every completed design, and the hypervolume of the search's front
//! after each generation over the exact front's, both with the objectives normalised by the exact
//! front's ideal and nadir and the reference point (1.1, 1.1) — the measure of the pymoo example
//! (results/2026-12-18-nsga2/), so the two are comparable.

use std::path::Path;

use serde::Serialize;

use super::problem::Problem;
use super::state::read_records;
use crate::decide::pareto::{hypervolume, non_dominated_sort, FrontEntry, Point};
use crate::results::csv_file::{parse_float, CsvTable};
use crate::run::rows::axis_cell;
use crate::run::RunError;

/// Hypervolume ratios whose first crossing is reported (evaluations used).
pub const MILESTONES: [f64; 3] = [0.9, 0.99, 0.999];
/// The reference point in the normalised objectives.
pub const REFERENCE: f64 = 1.1;

/// One window's comparison.
#[derive(Clone, Debug, Serialize)]
pub struct WindowComparison {
    /// `path=value` of the window axes.
    pub window: String,
    /// Completed designs of the exhaustive run in this window, less those at full load.
    pub grid_completed: usize,
    /// Designs (rows) on the exact front.
    pub exact_front_points: usize,
    /// The exact front's hypervolume (normalised objectives).
    pub exact_hypervolume: f64,
    /// (evaluations, hypervolume ratio) after each generation.
    pub trace: Vec<(usize, f64)>,
    /// Evaluations at which the ratio first reached each of [`MILESTONES`].
    pub evaluations_to_reach: Vec<Option<usize>>,
    /// Points of the search's final front, and how many of them have an exact front point's
    /// objectives.
    pub front_points: usize,
    pub front_points_on_exact_front: usize,
}

/// Compares the search in `search_dir` (OUT/search) of `problem` with the exhaustive run's
/// `metrics_csv`.
pub fn against_grid(
    problem: &Problem,
    search_dir: &Path,
    metrics_csv: &Path,
) -> Result<Vec<WindowComparison>, RunError> {
    let records = read_records(search_dir)?;
    let table = CsvTable::read(metrics_csv)?;
    let window_cols: Vec<usize> = problem
        .window_paths
        .iter()
        .map(|p| table.col(p))
        .collect::<Result<_, _>>()?;
    let objective_cols = [
        table.col(&problem.objectives[0])?,
        table.col(&problem.objectives[1])?,
    ];
    // Rows with the governor at full load are not at their window's operating point: the search
    // scores them (+∞, +∞) (`Problem::evaluate`), so the exact front leaves them out too. A
    // metrics file written before the column existed has none to leave out.
    let full_load_col = table.col("full_load_fraction").ok();
    let at_full_load = |r: &Vec<String>| {
        full_load_col.is_some_and(|c| matches!(parse_float(&r[c]), Ok(Some(x)) if x > 0.0))
    };
    let g = problem.gene_paths.len();
    let mut out = Vec::new();
    for (w, values) in problem.windows.iter().enumerate() {
        let cells: Vec<String> = values.iter().map(axis_cell).collect();
        let points: Vec<Point> = table
            .rows
            .iter()
            .filter(|r| window_cols.iter().zip(&cells).all(|(&c, v)| &r[c] == v))
            .filter(|r| !at_full_load(r))
            .enumerate()
            .filter_map(|(k, r)| {
                let f = parse_float(&r[objective_cols[0]]).ok().flatten()?;
                let n = parse_float(&r[objective_cols[1]]).ok().flatten()?;
                Some(Point { id: k as u64, f, n })
            })
            .collect();
        let exact = non_dominated_sort(&points, 1)
            .fronts
            .into_iter()
            .next()
            .unwrap_or_default();
        let fold = |m: fn(f64, f64) -> f64, init: f64, pick: fn(&FrontEntry) -> f64| {
            exact.iter().map(pick).fold(init, m)
        };
        let ideal = [
            fold(f64::min, f64::INFINITY, |e| e.f),
            fold(f64::min, f64::INFINITY, |e| e.n),
        ];
        let nadir = [
            fold(f64::max, f64::NEG_INFINITY, |e| e.f),
            fold(f64::max, f64::NEG_INFINITY, |e| e.n),
        ];
        let scale = [0, 1].map(|m| {
            if nadir[m] > ideal[m] {
                nadir[m] - ideal[m]
            } else {
                1.0
            }
        });
        let normalised = |f: f64, n: f64| FrontEntry {
            f: (f - ideal[0]) / scale[0],
            n: (n - ideal[1]) / scale[1],
            ids: vec![],
        };
        let hv = |entries: &[FrontEntry]| hypervolume(entries, (REFERENCE, REFERENCE));
        let exact_hv = hv(&exact
            .iter()
            .map(|e| normalised(e.f, e.n))
            .collect::<Vec<_>>());
        let trace: Vec<(usize, f64)> = records
            .iter()
            .map(|r| {
                let x = &r.windows[w];
                let e: Vec<FrontEntry> =
                    x.front.iter().map(|m| normalised(m[g], m[g + 1])).collect();
                (x.evaluations, hv(&e) / exact_hv)
            })
            .collect();
        let last = records.last().map(|r| &r.windows[w]);
        let on_exact = last.map_or(0, |x| {
            x.front
                .iter()
                .filter(|m| exact.iter().any(|e| e.f == m[g] && e.n == m[g + 1]))
                .count()
        });
        out.push(WindowComparison {
            window: problem
                .window_paths
                .iter()
                .zip(&cells)
                .map(|(p, v)| format!("{p}={v}"))
                .collect::<Vec<_>>()
                .join(" "),
            grid_completed: points.len(),
            exact_front_points: exact.iter().map(|e| e.ids.len()).sum(),
            exact_hypervolume: exact_hv,
            evaluations_to_reach: MILESTONES
                .iter()
                .map(|&m| trace.iter().find(|t| t.1 >= m).map(|t| t.0))
                .collect(),
            trace,
            front_points: last.map_or(0, |x| x.front.len()),
            front_points_on_exact_front: on_exact,
        });
    }
    Ok(out)
}

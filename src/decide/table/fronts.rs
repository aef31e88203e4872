//! One table row per cell: the cell's Pareto fronts (ranks 1 and 2, the rows of pareto.csv), the
//! rule's point on the rank-1 front, the slip line through it, the NVH bound on that line and
//! the hypervolume convergence.

use std::collections::BTreeMap;

use super::cells::{Cells, Members};
use super::read::{parse_num, Row};
use super::{csv_safe, fmt_opt, hv_convergence, number_cell, Rule, TableError};
use crate::decide::pareto::{
    knee, min_f_subject_to_n, min_n_subject_to_f, non_dominated_sort, FrontEntry, Infeasible, Point,
};
use crate::decide::smooth::interpolate_lower_bound;
use crate::decide::window::WindowRow;
use crate::results::float_cell;

/// A cell's slip line `(slips, F, N)`: its rows with the other decision axes at the chosen
/// point's values, one per slip (least `N` on duplicates), slips ascending.
pub(super) type Line = (Vec<f64>, Vec<f64>, Vec<f64>);

/// What the rows of every cell are read with.
pub(super) struct FrontCtx<'a> {
    pub rows: &'a [Row],
    pub axes: &'a [String],
    pub slip_ix: usize,
    /// The decision axes' indices into `axes`.
    pub dec_ix: &'a [usize],
    pub rule: Rule,
    pub given_reference: Option<[f64; 2]>,
}

impl FrontCtx<'_> {
    pub fn nvh_limit(&self) -> Option<f64> {
        match self.rule {
            Rule::NvhMax(x) => Some(x),
            _ => None,
        }
    }
}

/// What [`window_rows`] computes.
pub(super) struct Raw {
    pub windows: Vec<WindowRow>,
    pub lines: Vec<Line>,
    /// pareto.csv rows (ranks 1 and 2 of every cell).
    pub pareto_rows: Vec<Vec<String>>,
}

/// The reason of a cell that no usable row reached.
pub const NO_ROWS: &str = "no completed row with finite objectives in this window";

/// The reason of a cell whose every row had the governor at full load.
pub fn all_at_full_load(rows: usize) -> String {
    format!(
        "the governor was at full load in all {rows} rows of this window (full_load_fraction > 0): the engine cannot hold this operating point"
    )
}

/// Fronts, the rule's point and the slip line of every cell, from its candidate rows.
pub(super) fn window_rows(
    cx: &FrontCtx,
    cells: &Cells,
    members: &Members,
) -> Result<Raw, TableError> {
    let rows = cx.rows;
    let mut out = Raw {
        windows: Vec::new(),
        lines: Vec::new(),
        pareto_rows: Vec::new(),
    };
    for ((cell, members), &at_full_load) in cells
        .cells
        .iter()
        .zip(&members.rows)
        .zip(&members.at_full_load)
    {
        let key = cell.key.clone();
        let points: Vec<Point> = members
            .iter()
            .map(|&i| Point {
                id: i as u64,
                f: rows[i].f,
                n: rows[i].n,
            })
            .collect();
        let fronts = non_dominated_sort(&points, 2);
        let (hv_reference, hv_steps) = hv_convergence(
            &members
                .iter()
                .map(|&i| {
                    (
                        parse_num(&rows[i].axes[cx.slip_ix]).unwrap(),
                        rows[i].f,
                        rows[i].n,
                    )
                })
                .collect::<Vec<_>>(),
            cx.given_reference,
        );
        for (r, front) in fronts.fronts.iter().enumerate() {
            for e in front {
                let mut row = vec![
                    csv_safe(&key),
                    fmt_opt(cell.speed_rpm),
                    (r + 1).to_string(),
                    float_cell(e.f),
                    float_cell(e.n),
                    e.ids
                        .iter()
                        .map(|&i| rows[i as usize].id.clone())
                        .collect::<Vec<_>>()
                        .join(";"),
                ];
                row.extend(
                    cx.dec_ix
                        .iter()
                        .map(|&d| number_cell(&rows[e.ids[0] as usize].axes[d])),
                );
                out.pareto_rows.push(row);
            }
        }
        let front1: &[FrontEntry] = fronts.fronts.first().map_or(&[], |f| f.as_slice());
        let chosen: Result<&FrontEntry, Infeasible> = match cx.rule {
            Rule::NvhMax(x) => min_f_subject_to_n(front1, x),
            Rule::FuelMax(x) => min_n_subject_to_f(front1, x),
            Rule::Knee => knee(front1).map(|k| k.point),
        };
        let mut w = WindowRow {
            key,
            group: cells
                .names
                .iter()
                .zip(&cell.key_cells)
                .filter(|(n, _)| n.as_str() != "window")
                .map(|(n, v)| (n.clone(), v.clone()))
                .collect(),
            speed_rpm: cell.speed_rpm,
            points: points.len(),
            front_sizes: fronts.fronts.iter().map(|f| f.len()).collect(),
            raw_id: None,
            raw_slip_rpm: None,
            raw_f: None,
            raw_n: None,
            decision: BTreeMap::new(),
            infeasible: None,
            filled: false,
            nvh_lower_bound_rpm: None,
            smoothed_slip_rpm: None,
            smoothed_f: None,
            smoothed_n: None,
            smoothed_meets_limit: None,
            active: None,
            hv_reference,
            hv_convergence: hv_steps,
        };
        let mut line: Vec<(f64, f64, f64)> = Vec::new();
        match chosen {
            Ok(e) => {
                let r = &rows[e.ids[0] as usize];
                w.raw_id = Some(r.id.clone());
                w.raw_slip_rpm = parse_num(&r.axes[cx.slip_ix]);
                w.raw_f = Some(e.f);
                w.raw_n = Some(e.n);
                for &d in cx.dec_ix {
                    w.decision.insert(cx.axes[d].clone(), r.axes[d].clone());
                }
                for &i in members {
                    let q = &rows[i];
                    if cx
                        .dec_ix
                        .iter()
                        .all(|&d| d == cx.slip_ix || q.axes[d] == r.axes[d])
                    {
                        line.push((parse_num(&q.axes[cx.slip_ix]).unwrap(), q.f, q.n));
                    }
                }
            }
            Err(why) => {
                w.infeasible = Some(if members.is_empty() && at_full_load > 0 {
                    all_at_full_load(at_full_load)
                } else if members.is_empty() {
                    NO_ROWS.to_string()
                } else {
                    why.to_string()
                });
                // The line a filled cell is read on: all its rows, least N per slip.
                for &i in members {
                    let q = &rows[i];
                    line.push((parse_num(&q.axes[cx.slip_ix]).unwrap(), q.f, q.n));
                }
            }
        }
        line.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.2.total_cmp(&b.2)));
        line.dedup_by(|b, a| a.0 == b.0);
        let (xs, fs, ns): Line = (
            line.iter().map(|l| l.0).collect(),
            line.iter().map(|l| l.1).collect(),
            line.iter().map(|l| l.2).collect(),
        );
        if let (Some(lim), true) = (cx.nvh_limit(), w.infeasible.is_none()) {
            w.nvh_lower_bound_rpm =
                interpolate_lower_bound(&xs, &ns, lim).map_err(|source| TableError::Smooth {
                    context: format!("window {}", w.key),
                    source,
                })?;
        }
        out.lines.push((xs, fs, ns));
        out.windows.push(w);
    }
    Ok(out)
}

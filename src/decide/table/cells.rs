//! The windows of a table as the cells of a grid: one grid axis per grouping axis that varies
//! (a ramp's `window` index, `operating.speed_rpm`, `operating.torque`, …), the cells in
//! row-major order (the first axis slowest, values ordered numerically where they are numbers),
//! and the [`Lattice`] the QP smooths over.
//!
//! A 1-D study's cells are its windows in today's order; on a grid of several axes a cell that
//! no usable row reaches is still a cell (with no points), so that the map keeps its shape.

use std::collections::BTreeMap;

use super::read::{parse_num, Row};
use super::{cmp_cell, err, TableError};
use crate::decide::smooth::{Lattice, LatticeAxis};
use crate::grid::AxisSmoothing;

/// One cell (window) of the table.
#[derive(Clone, Debug)]
pub(super) struct Cell {
    /// The grouping values, one per [`Cells::names`].
    pub key_cells: Vec<String>,
    /// `name=value` of every grouping axis, `;`-free; `all` without grouping.
    pub key: String,
    pub speed_rpm: Option<f64>,
    /// Position along each grid axis ([`Cells::dims`]).
    pub index: Vec<usize>,
}

/// The rows of each cell ([`Cells::members`]).
pub(super) struct Members {
    /// The candidates of each cell (indices into the rows).
    pub rows: Vec<Vec<usize>>,
    /// How many rows of each cell were left out with the governor at full load.
    pub at_full_load: Vec<usize>,
}

/// The table's cells.
#[derive(Clone, Debug)]
pub(super) struct Cells {
    /// The grouping axes: `window` (ramp) first, then the swept grouping paths.
    pub names: Vec<String>,
    /// The grid axes: the indices into `names` of the grouping axes that vary.
    pub dims: Vec<usize>,
    /// The distinct values along each grid axis, in order.
    pub values: Vec<Vec<String>>,
    pub cells: Vec<Cell>,
}

impl Cells {
    /// The grid axes' names.
    pub fn dim_names(&self) -> Vec<String> {
        self.dims.iter().map(|&d| self.names[d].clone()).collect()
    }

    /// The candidate rows of each cell among those `keep` accepts: a row with the governor at full
    /// load ([`Row::full_load`]) is counted, not a candidate.
    pub fn members(
        &self,
        rows: &[Row],
        keys: &[Vec<String>],
        keep: impl Fn(usize) -> bool,
    ) -> Members {
        let at: BTreeMap<&[String], usize> = self
            .cells
            .iter()
            .enumerate()
            .map(|(i, c)| (c.key_cells.as_slice(), i))
            .collect();
        let mut out = Members {
            rows: vec![Vec::new(); self.cells.len()],
            at_full_load: vec![0; self.cells.len()],
        };
        for (i, k) in keys.iter().enumerate().take(rows.len()) {
            if keep(i) {
                if let Some(&c) = at.get(k.as_slice()) {
                    if rows[i].full_load {
                        out.at_full_load[c] += 1;
                    } else {
                        out.rows[c].push(i);
                    }
                }
            }
        }
        out
    }

    /// The [`Lattice`] over the cells for which `present` holds (the QP's variables, in cell
    /// order; the second value maps each variable to its cell): along each grid axis, one line
    /// per position on the other axes, through the present cells in order. Each axis gets
    /// `λ` and `Δs_max` from `per_axis` (by name), else the given ones.
    pub fn lattice(
        &self,
        present: &[bool],
        lambda: f64,
        max_step: Option<f64>,
        per_axis: &BTreeMap<String, AxisSmoothing>,
    ) -> Result<(Lattice, Vec<usize>), TableError> {
        let dim_names = self.dim_names();
        if let Some(unknown) = per_axis.keys().find(|k| !dim_names.contains(k)) {
            return err(format!(
                "[table.smooth] axes names {unknown}, which is not an axis of the table (its axes: {})",
                if dim_names.is_empty() { "none".to_string() } else { dim_names.join(", ") }
            ));
        }
        let var_cell: Vec<usize> = (0..self.cells.len()).filter(|&c| present[c]).collect();
        let mut var_of = vec![usize::MAX; self.cells.len()];
        for (v, &c) in var_cell.iter().enumerate() {
            var_of[c] = v;
        }
        let mut axes = Vec::new();
        // Zero grid axes (one window): one line through it.
        let n_dims = self.dims.len().max(1);
        for a in 0..n_dims {
            let mut lines: BTreeMap<Vec<usize>, Vec<usize>> = BTreeMap::new();
            for (c, cell) in self.cells.iter().enumerate() {
                if !present[c] {
                    continue;
                }
                let mut rest = cell.index.clone();
                if a < rest.len() {
                    rest.remove(a);
                }
                // Cells are in row-major order, so each line fills in order along axis a.
                lines.entry(rest).or_default().push(var_of[c]);
            }
            let given = dim_names.get(a).and_then(|n| per_axis.get(n));
            axes.push(LatticeAxis {
                lambda: given.and_then(|g| g.lambda).unwrap_or(lambda),
                max_step: given.and_then(|g| g.max_step).or(max_step),
                lines: lines.into_values().collect(),
            });
        }
        Ok((
            Lattice {
                cells: var_cell.len(),
                axes,
            },
            var_cell,
        ))
    }
}

/// The cells of `rows`, grouped by the `window` column when `by_window` and by the `grouping`
/// axes; also each row's key.
pub(super) fn cells_of(
    rows: &[Row],
    axes: &[String],
    grouping: &[usize],
    by_window: bool,
) -> (Cells, Vec<Vec<String>>) {
    let mut names: Vec<String> = Vec::new();
    if by_window {
        names.push("window".into());
    }
    names.extend(grouping.iter().map(|&g| axes[g].clone()));
    let keys: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            let mut k = Vec::new();
            if by_window {
                k.push(r.window.clone());
            }
            k.extend(grouping.iter().map(|&g| r.axes[g].clone()));
            k
        })
        .collect();
    // Distinct values per grouping axis, in order.
    let values: Vec<Vec<String>> = (0..names.len())
        .map(|d| {
            let mut v: Vec<String> = keys.iter().map(|k| k[d].clone()).collect();
            v.sort_by(|a, b| cmp_cell(a, b));
            v.dedup();
            v
        })
        .collect();
    let dims: Vec<usize> = (0..names.len()).filter(|&d| values[d].len() > 1).collect();
    // The first row of each key (its speed).
    let mut first: BTreeMap<&[String], usize> = BTreeMap::new();
    for (i, k) in keys.iter().enumerate() {
        first.entry(k.as_slice()).or_insert(i);
    }
    let speed_ix = axes.iter().position(|a| a == "operating.speed_rpm");
    let speed_dim = speed_ix.and_then(|s| {
        grouping
            .iter()
            .position(|&g| g == s)
            .map(|p| p + by_window as usize)
    });
    // Row-major over the varying axes; the constant ones keep their one value.
    let shape: Vec<usize> = dims.iter().map(|&d| values[d].len()).collect();
    let count: usize = shape.iter().product();
    let mut cells = Vec::with_capacity(count);
    for flat in 0..count {
        let mut index = vec![0; dims.len()];
        let mut r = flat;
        for a in (0..dims.len()).rev() {
            index[a] = r % shape[a];
            r /= shape[a];
        }
        let key_cells: Vec<String> = (0..names.len())
            .map(|d| match dims.iter().position(|&x| x == d) {
                Some(a) => values[d][index[a]].clone(),
                None => values[d][0].clone(),
            })
            .collect();
        let key = names
            .iter()
            .zip(&key_cells)
            .map(|(n, v)| format!("{n}={v}"))
            .collect::<Vec<_>>()
            .join(" ");
        let key = if key.is_empty() { "all".into() } else { key };
        let row = first.get(key_cells.as_slice()).map(|&i| &rows[i]);
        let speed_rpm = match (speed_dim, by_window, row) {
            (Some(d), _, _) => parse_num(&key_cells[d]),
            (None, true, Some(r)) => r.lo.zip(r.hi).map(|(a, b)| 0.5 * (a + b)),
            _ => None,
        };
        cells.push(Cell {
            key_cells,
            key,
            speed_rpm,
            index,
        });
    }
    (
        Cells {
            names,
            values: dims.iter().map(|&d| values[d].clone()).collect(),
            dims,
            cells,
        },
        keys,
    )
}

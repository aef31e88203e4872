//! Reading what the plots show: `metrics.csv` (columnar, only the columns asked for, streamed so
//! that 10⁶ rows cost seconds and tens of MB), and the small CSVs of `sweep table` and
//! `sweep trace`. Every error names the file (and the line and column where there is one).

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

use super::PlotError;
use crate::results::csv_file::NotAFloat;
use crate::results::{cell_label, parse_float, CsvReader, CsvTable, ResultsError};

/// A contract error as a plot error (its text names file, line and column).
fn plot_err(e: ResultsError) -> PlotError {
    PlotError(e.to_string())
}

fn perr<T>(s: impl Into<String>) -> Result<T, PlotError> {
    Err(PlotError(s.into()))
}

/// One swept axis of a results folder (or the `window` column of a ramp): its distinct cells as
/// levels, ordered numerically when all are numbers (else in order of first appearance), and each
/// row's level.
#[derive(Clone, Debug)]
pub struct Axis {
    /// The dotted parameter path, or `window`.
    pub name: String,
    pub levels: Vec<String>,
    /// Each level as a number (`window`: the window's centre in rpm where it has bounds, else its
    /// index); `None` for a level that is not a number.
    pub values: Vec<Option<f64>>,
    /// The level of each row.
    pub of_row: Vec<u32>,
}

impl Axis {
    pub fn len(&self) -> usize {
        self.levels.len()
    }
    pub fn is_empty(&self) -> bool {
        self.levels.is_empty()
    }
    /// Whether every level is a number.
    pub fn numeric(&self) -> bool {
        self.values.iter().all(Option::is_some)
    }
    /// The label of level `k`: its cell, or for `window` the window's centre speed (rpm).
    pub fn label(&self, k: usize) -> String {
        match (self.name.as_str(), self.values[k]) {
            ("window", Some(v)) => format!("{v}"),
            _ => self.levels[k].clone(),
        }
    }
    pub fn level_of(&self, cell: &str) -> Option<u32> {
        self.levels.iter().position(|l| l == cell).map(|k| k as u32)
    }
}

/// Builds an [`Axis`] row by row.
struct AxisBuilder {
    name: String,
    index: HashMap<String, u32>,
    levels: Vec<String>,
    of_row: Vec<u32>,
    last: u32,
}

impl AxisBuilder {
    fn new(name: &str) -> Self {
        Self {
            name: name.to_string(),
            index: HashMap::new(),
            levels: Vec::new(),
            of_row: Vec::new(),
            last: 0,
        }
    }
    /// The level of `cell`. Rows in plan order repeat the slow axes, so the last level is tried
    /// first; a short axis is searched linearly, a long one through the hash map.
    fn level(&mut self, cell: &str) -> u32 {
        if self
            .levels
            .get(self.last as usize)
            .is_some_and(|l| l == cell)
        {
            return self.last;
        }
        let found = if self.levels.len() <= 24 {
            self.levels.iter().position(|l| l == cell).map(|k| k as u32)
        } else {
            self.index.get(cell).copied()
        };
        let k = match found {
            Some(k) => k,
            None => {
                let k = self.levels.len() as u32;
                self.index.insert(cell.to_string(), k);
                self.levels.push(cell.to_string());
                k
            }
        };
        self.last = k;
        k
    }
    fn push(&mut self, cell: &str) {
        let k = self.level(cell);
        self.of_row.push(k);
    }
    /// Sorts the levels (numerically when all are numbers) and renumbers the rows.
    fn finish(self, value_of: impl Fn(&str) -> Option<f64>) -> Axis {
        let values: Vec<Option<f64>> = self.levels.iter().map(|l| value_of(l)).collect();
        let mut order: Vec<usize> = (0..self.levels.len()).collect();
        if values.iter().all(Option::is_some) {
            order.sort_by(|&a, &b| values[a].unwrap().total_cmp(&values[b].unwrap()));
        }
        let mut new_of_old = vec![0u32; order.len()];
        for (new, &old) in order.iter().enumerate() {
            new_of_old[old] = new as u32;
        }
        Axis {
            name: self.name,
            // Labels, not raw cells: `1100.0` and an older folder's `1100` both read `1100`.
            levels: order.iter().map(|&o| cell_label(&self.levels[o])).collect(),
            values: order.iter().map(|&o| values[o]).collect(),
            of_row: self
                .of_row
                .into_iter()
                .map(|k| new_of_old[k as usize])
                .collect(),
        }
    }
}

/// The rows of a `metrics.csv`, column by column.
#[derive(Clone, Debug)]
pub struct Metrics {
    pub path: PathBuf,
    /// The swept axes, in header order.
    pub axes: Vec<Axis>,
    /// The `window` column (one level for a steady run).
    pub window: Axis,
    pub rows: usize,
    /// Whether each row's status is `completed`.
    pub completed: Vec<bool>,
    /// Rows per status label.
    pub status_counts: BTreeMap<String, usize>,
    /// Every metric column of the header.
    pub metric_columns: Vec<String>,
    /// The loaded metric columns: a value is NaN where the cell is empty or not finite, or the
    /// row's status is not `completed` (a failed row).
    values: HashMap<String, Vec<f64>>,
}

#[derive(Clone, Copy)]
enum Role {
    Skip,
    Axis(usize),
    Window,
    Lo,
    Hi,
    Status,
    Metric(usize),
}

impl Metrics {
    /// Reads `path`, keeping the metric columns `wanted` (each must exist).
    pub fn load(path: &Path, wanted: &[String]) -> Result<Self, PlotError> {
        let f = File::open(path).map_err(|e| {
            PlotError(format!(
                "cannot read {} ({e}); is {} a complete results folder of `sweep run`?",
                path.display(),
                path.parent().unwrap_or(Path::new(".")).display()
            ))
        })?;
        Self::from_reader(path, BufReader::with_capacity(1 << 20, f), wanted)
    }

    /// Parses a metrics.csv from `r`; `path` names it in errors.
    pub fn from_reader(path: &Path, r: impl Read, wanted: &[String]) -> Result<Self, PlotError> {
        let p = path.display();
        let mut csv = CsvReader::from_reader(path, r).map_err(plot_err)?;
        let header: Vec<String> = csv.header().to_vec();
        let col = |name: &str| header.iter().position(|h| h == name);
        let (Some(c_window), Some(c_status)) = (col("window"), col("status")) else {
            return perr(format!(
                "{p} has no `window`/`status` columns: not a metrics.csv of `sweep run`"
            ));
        };
        if header.first().map(String::as_str) != Some("id") || c_window > c_status {
            return perr(format!(
                "{p}: unexpected header (expected id, the swept axes, window, window_lo_rpm, window_hi_rpm, status, the metrics)"
            ));
        }
        let metric_columns: Vec<String> = header[c_status + 1..].to_vec();
        let mut roles = vec![Role::Skip; header.len()];
        let mut axes: Vec<AxisBuilder> = Vec::new();
        for (i, h) in header.iter().enumerate().take(c_window).skip(1) {
            roles[i] = Role::Axis(axes.len());
            axes.push(AxisBuilder::new(h));
        }
        roles[c_window] = Role::Window;
        roles[c_status] = Role::Status;
        if let Some(c) = col("window_lo_rpm") {
            roles[c] = Role::Lo;
        }
        if let Some(c) = col("window_hi_rpm") {
            roles[c] = Role::Hi;
        }
        for (j, w) in wanted.iter().enumerate() {
            match header.iter().skip(c_status + 1).position(|h| h == w) {
                Some(c) => roles[c_status + 1 + c] = Role::Metric(j),
                None => {
                    return perr(format!(
                        "{p} has no metric column `{w}` (its metrics: {})",
                        metric_columns.join(", ")
                    ))
                }
            }
        }
        let mut window = AxisBuilder::new("window");
        let mut bounds: HashMap<String, (Option<f64>, Option<f64>)> = HashMap::new();
        let mut values: Vec<Vec<f64>> = vec![Vec::new(); wanted.len()];
        let mut completed = Vec::new();
        let mut status_counts: BTreeMap<String, usize> = BTreeMap::new();
        let mut row_vals = vec![f64::NAN; wanted.len()];
        while csv.advance().map_err(plot_err)? {
            let mut ok = false;
            let (mut lo, mut hi) = (None, None);
            let mut window_cell = "";
            for (i, cell) in csv.cells().enumerate() {
                let Some(&role) = roles.get(i) else { continue };
                match role {
                    Role::Skip => {}
                    Role::Axis(a) => axes[a].push(cell),
                    Role::Window => window_cell = cell,
                    Role::Lo => lo = parse_float(cell).ok().flatten(),
                    Role::Hi => hi = parse_float(cell).ok().flatten(),
                    Role::Status => {
                        ok = cell == "completed";
                        match status_counts.get_mut(cell) {
                            Some(c) => *c += 1,
                            None => {
                                status_counts.insert(cell.to_string(), 1);
                            }
                        }
                    }
                    Role::Metric(j) => {
                        row_vals[j] = match parse_float(cell) {
                            Ok(v) => v.unwrap_or(f64::NAN),
                            Err(NotAFloat) => return Err(plot_err(csv.float(i).unwrap_err())),
                        }
                    }
                }
            }
            if !bounds.contains_key(window_cell) {
                bounds.insert(window_cell.to_string(), (lo, hi));
            }
            window.push(window_cell);
            completed.push(ok);
            for (j, v) in row_vals.iter_mut().enumerate() {
                values[j].push(if ok && v.is_finite() { *v } else { f64::NAN });
                *v = f64::NAN;
            }
        }
        let rows = completed.len();
        let window = window.finish(|cell| match bounds.get(cell) {
            Some((Some(lo), Some(hi))) => Some(0.5 * (lo + hi)),
            _ => cell.parse().ok(),
        });
        Ok(Self {
            path: path.to_path_buf(),
            axes: axes
                .into_iter()
                .map(|a| a.finish(|c| c.parse::<f64>().ok().filter(|v| v.is_finite())))
                .collect(),
            window,
            rows,
            completed,
            status_counts,
            metric_columns,
            values: wanted.iter().cloned().zip(values).collect(),
        })
    }

    /// A loaded metric column (NaN: failed or non-finite).
    pub fn values(&self, metric: &str) -> Option<&[f64]> {
        self.values.get(metric).map(Vec::as_slice)
    }

    /// The swept axis named `name` (or the window axis for `window`).
    pub fn axis(&self, name: &str) -> Option<&Axis> {
        if name == "window" {
            return Some(&self.window);
        }
        self.axes.iter().find(|a| a.name == name)
    }

    /// Axes a plot can span: the swept axes with at least two values, then `window` when a ramp
    /// has several windows.
    pub fn plot_axes(&self) -> Vec<&Axis> {
        let mut v: Vec<&Axis> = self.axes.iter().filter(|a| a.len() >= 2).collect();
        if self.window.len() >= 2 {
            v.push(&self.window);
        }
        v
    }

    /// Finds an axis by its full name or a unique suffix (`slip_rpm`, `phi1_deg`).
    pub fn find_axis(&self, name: &str) -> Result<&Axis, PlotError> {
        if let Some(a) = self.axis(name) {
            return Ok(a);
        }
        let all: Vec<&Axis> = self.axes.iter().chain([&self.window]).collect();
        let hits: Vec<&&Axis> = all
            .iter()
            .filter(|a| a.name.ends_with(&format!(".{name}")))
            .collect();
        match hits.as_slice() {
            [a] => Ok(a),
            _ => perr(format!(
                "`{name}` is not an axis of {} (axes: {})",
                self.path.display(),
                all.iter()
                    .map(|a| a.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )),
        }
    }

    /// The engine-speed axis of curves: `operating.speed_rpm` when swept, else the ramp's windows.
    pub fn speed_axis(&self) -> Option<&Axis> {
        self.axis("operating.speed_rpm")
            .filter(|a| a.len() >= 2 && a.numeric())
            .or_else(|| Some(&self.window).filter(|w| w.len() >= 2 && w.numeric()))
    }
}

/// A small CSV held as text cells (pareto.csv, slip_table.csv).
#[derive(Clone, Debug)]
pub struct Csv {
    pub path: PathBuf,
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
    /// The file line of each row.
    pub lines: Vec<u64>,
}

impl Csv {
    /// Reads `path`; every row must have the header's number of cells.
    pub fn read(path: &Path) -> Result<Self, PlotError> {
        let t = CsvTable::read(path).map_err(plot_err)?;
        Ok(Self {
            path: t.path,
            header: t.header,
            rows: t.rows,
            lines: t.lines,
        })
    }

    /// The index of column `name`.
    pub fn col(&self, name: &str) -> Result<usize, PlotError> {
        self.header.iter().position(|h| h == name).ok_or_else(|| {
            PlotError(format!(
                "{} has no column `{name}` (columns: {})",
                self.path.display(),
                self.header.join(", ")
            ))
        })
    }

    /// The number in row `r`, column `c`; `None` for an empty cell.
    pub fn num(&self, r: usize, c: usize) -> Result<Option<f64>, PlotError> {
        parse_float(&self.rows[r][c]).map_err(|NotAFloat| {
            PlotError(format!(
                "{}:{}: column `{}`: `{}` is not a number",
                self.path.display(),
                self.lines[r],
                self.header[c],
                self.rows[r][c]
            ))
        })
    }
}

/// A numeric CSV read column by column (the output of `sweep trace`).
#[derive(Clone, Debug)]
pub struct NumericCsv {
    pub path: PathBuf,
    pub header: Vec<String>,
    /// One vector per column.
    pub columns: Vec<Vec<f64>>,
}

impl NumericCsv {
    /// Reads `path`; every cell must be a number or empty (NaN).
    pub fn read(path: &Path) -> Result<Self, PlotError> {
        let mut csv = CsvReader::open(path).map_err(plot_err)?;
        let header = csv.header().to_vec();
        let mut columns = vec![Vec::new(); header.len()];
        while csv.advance().map_err(plot_err)? {
            for (i, column) in columns.iter_mut().enumerate() {
                column.push(csv.float(i).map_err(plot_err)?.unwrap_or(f64::NAN));
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
            header,
            columns,
        })
    }

    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.header
            .iter()
            .position(|h| h == name)
            .map(|i| self.columns[i].as_slice())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CSV: &str = "id,operating.speed_rpm,controller.slip_rpm,window,window_lo_rpm,window_hi_rpm,status,fuel_index,nvh_index\n\
a,1250,10,0,,,completed,1.01,0.2\n\
b,1250,5,0,,,completed,1.00,\n\
c,1100,10,0,,,non_finite,1.02,0.1\n\
d,1100,5,0,,,completed,1.03,0.3\n";

    fn load(text: &str) -> Result<Metrics, PlotError> {
        Metrics::from_reader(
            Path::new("m.csv"),
            text.as_bytes(),
            &["fuel_index".to_string(), "nvh_index".to_string()],
        )
    }

    #[test]
    fn levels_sort_numerically_and_failed_rows_are_nan() {
        let m = load(CSV).unwrap();
        assert_eq!(m.rows, 4);
        let speed = m.axis("operating.speed_rpm").unwrap();
        assert_eq!(speed.levels, ["1100", "1250"]);
        assert_eq!(speed.of_row, [1, 1, 0, 0]);
        let slip = m.find_axis("slip_rpm").unwrap();
        assert_eq!(slip.levels, ["5", "10"]);
        assert_eq!(slip.of_row, [1, 0, 1, 0]);
        let f = m.values("fuel_index").unwrap();
        assert!(f[2].is_nan(), "non_finite row is failed");
        assert_eq!(f[3], 1.03);
        assert!(m.values("nvh_index").unwrap()[1].is_nan(), "empty cell");
        assert_eq!(m.status_counts["non_finite"], 1);
        assert_eq!(m.plot_axes().len(), 2, "window has one level");
    }

    #[test]
    fn malformed_files_are_named_with_line_and_column() {
        let e = load("id,a\n1,2\n").unwrap_err().0;
        assert!(e.contains("m.csv has no `window`/`status`"), "{e}");
        let bad = CSV.replace("1.03,0.3", "1.03,x");
        let e = load(&bad).unwrap_err().0;
        assert!(
            e.contains("m.csv:5: column `nvh_index`: `x` is not a number"),
            "{e}"
        );
        let short = CSV.replace("1.03,0.3", "1.03");
        let e = load(&short).unwrap_err().0;
        assert!(e.contains("m.csv:5: 8 cells, expected 9"), "{e}");
        let e = Metrics::from_reader(Path::new("m.csv"), CSV.as_bytes(), &["nope".into()])
            .unwrap_err()
            .0;
        assert!(e.contains("no metric column `nope`"), "{e}");
        assert!(load("").unwrap_err().0.contains("m.csv is empty"));
    }
}

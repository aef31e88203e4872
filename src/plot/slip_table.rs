//! The slip look-up table of `sweep table` (`slip_table.csv`) vs engine speed: the raw choice per
//! window, the QP-smoothed table, and the NVH-limit bound `s_k^N` (the least slip meeting the
//! limit; the region below it is shaded), with infeasible windows marked and counted. A map over
//! engine speed and other operating axes (a 2-D table over speed × torque) is drawn as one curve
//! per value of the other axes, each in its own colour: points of different torques are never
//! joined.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::colormap::VIRIDIS;
use super::data::Csv;
use super::front::padded;
use super::labels::{axis_label, fmt_auto};
use super::render::{Figure, FONT};
use super::PlotError;
use crate::decide::table::TABLE_CSV;

/// Image size, px.
pub const SIZE: (u32, u32) = (900, 600);

/// One window of the table.
#[derive(Clone, Debug, PartialEq)]
pub struct TableRow {
    pub key: String,
    /// The window's operating values other than the engine speed (`operating.torque=150`), the
    /// curve it belongs to; empty for a table over speed alone.
    pub series: String,
    /// The window's engine speed, rpm (or its position when the table has none).
    pub x: f64,
    pub raw: Option<f64>,
    pub smoothed: Option<f64>,
    pub nvh_bound: Option<f64>,
    pub infeasible: bool,
}

/// The table, in window order.
#[derive(Clone, Debug)]
pub struct SlipTable {
    /// Whether `x` is the engine speed (else the window's position).
    pub by_speed: bool,
    pub rows: Vec<TableRow>,
}

impl SlipTable {
    /// Reads `dir/slip_table.csv` (`None` when it does not exist).
    pub fn load(dir: &Path) -> Result<Option<Self>, PlotError> {
        let p = dir.join(TABLE_CSV);
        if !p.exists() {
            return Ok(None);
        }
        let t = Csv::read(&p)?;
        let c = |n: &str| t.col(n);
        let (cw, csp, cr, cs, cb, ci) = (
            c("window")?,
            c("speed_rpm")?,
            c("raw_slip_rpm")?,
            c("smoothed_slip_rpm")?,
            c("nvh_lower_bound_rpm")?,
            c("infeasible")?,
        );
        let mut rows = Vec::new();
        let mut speeds = Vec::new();
        for r in 0..t.rows.len() {
            speeds.push(t.num(r, csp)?);
            let key = t.rows[r][cw].clone();
            rows.push(TableRow {
                series: series_of(&key),
                key,
                x: (r + 1) as f64,
                raw: t.num(r, cr)?,
                smoothed: t.num(r, cs)?,
                nvh_bound: t.num(r, cb)?,
                infeasible: !t.rows[r][ci].trim().is_empty(),
            });
        }
        let by_speed = !speeds.is_empty() && speeds.iter().all(Option::is_some);
        if by_speed {
            for (r, s) in rows.iter_mut().zip(speeds) {
                r.x = s.unwrap();
            }
        }
        Ok(Some(Self { by_speed, rows }))
    }
}

/// The curve of window `key` (`operating.speed_rpm=1100 operating.torque=150`): its `path=value`
/// parts other than the engine speed, joined by spaces.
fn series_of(key: &str) -> String {
    key.split_whitespace()
        .filter(|p| p.contains('=') && !p.starts_with("operating.speed_rpm="))
        .collect::<Vec<_>>()
        .join(" ")
}

/// A curve's legend text: each `path=value` as the parameter's label and the value.
fn series_label(series: &str) -> String {
    series
        .split_whitespace()
        .map(|p| match p.split_once('=') {
            Some((path, v)) => format!("{}: {v}", axis_label(path)),
            None => p.to_string(),
        })
        .collect::<Vec<_>>()
        .join(", ")
}

const RAW: RGBColor = RGBColor(20, 70, 160);
const SMOOTH: RGBColor = RGBColor(20, 140, 60);
const BOUND: RGBColor = RGBColor(210, 30, 40);

/// The figure.
pub struct TableFigure<'a> {
    pub table: &'a SlipTable,
    pub subtitle: String,
}

fn runs(xy: impl Iterator<Item = (f64, Option<f64>)>) -> Vec<Vec<(f64, f64)>> {
    let mut out = vec![Vec::new()];
    for (x, y) in xy {
        match y {
            Some(y) if y.is_finite() => out.last_mut().unwrap().push((x, y)),
            _ => {
                if !out.last().unwrap().is_empty() {
                    out.push(Vec::new());
                }
            }
        }
    }
    out.retain(|r| !r.is_empty());
    out
}

impl Figure for TableFigure<'_> {
    fn size(&self) -> (u32, u32) {
        SIZE
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let t = self.table;
        let x = padded(t.rows.iter().map(|r| r.x));
        let ys = t
            .rows
            .iter()
            .flat_map(|r| [r.raw, r.smoothed, r.nvh_bound])
            .flatten()
            .chain([0.0]);
        let y = padded(ys);
        let rest = super::render::subtitle_strip(root, &self.subtitle, SIZE.0)?;
        let mut chart = ChartBuilder::on(&rest)
            .caption("Slip table: raw, smoothed and the NVH bound", (FONT, 19))
            .margin(14)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(x.0..x.1, y.0..y.1)?;
        chart
            .configure_mesh()
            .x_desc(if t.by_speed {
                "engine speed (rpm)"
            } else {
                "window (position in the table)"
            })
            .y_desc("slip setpoint (rpm)")
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 15))
            .max_light_lines(1)
            .light_line_style(RGBColor(244, 244, 244))
            .bold_line_style(RGBColor(222, 222, 222))
            .x_label_formatter(&|v| fmt_auto(*v, x.1 - x.0))
            .y_label_formatter(&|v| fmt_auto(*v, y.1 - y.0))
            .draw()?;
        let mut series: Vec<&str> = Vec::new();
        for r in &t.rows {
            if !series.contains(&r.series.as_str()) {
                series.push(&r.series);
            }
        }
        let n = series.len();
        for (k, name) in series.iter().enumerate() {
            let rows: Vec<&TableRow> = t.rows.iter().filter(|r| r.series == *name).collect();
            let (raw_c, smooth_c, bound_c) = match n {
                1 => (RAW, SMOOTH, BOUND),
                _ => {
                    let c = VIRIDIS.series(k, n);
                    (c, c, c)
                }
            };
            // One legend entry per style for a single curve; per curve (its colour) for several.
            let first = k == 0 && n == 1;
            let bound = runs(rows.iter().map(|r| (r.x, r.nvh_bound)));
            for (j, b) in bound.iter().enumerate() {
                if n == 1 {
                    let mut poly = b.clone();
                    poly.push((b.last().unwrap().0, y.0));
                    poly.push((b[0].0, y.0));
                    chart.draw_series(std::iter::once(Polygon::new(
                        poly,
                        BOUND.mix(0.10).filled(),
                    )))?;
                }
                let s = chart.draw_series(std::iter::once(
                    plotters::element::DashedPathElement::new(
                        b.clone(),
                        8,
                        5,
                        bound_c.stroke_width(2),
                    ),
                ))?;
                if first && j == 0 {
                    s.label("NVH bound s_N (least slip meeting the limit; below: N over it)")
                        .legend(|(x, y)| {
                            PathElement::new(vec![(x - 8, y), (x + 8, y)], BOUND.stroke_width(2))
                        });
                }
            }
            for (j, r) in runs(rows.iter().map(|r| (r.x, r.raw)))
                .into_iter()
                .enumerate()
            {
                chart.draw_series(std::iter::once(PathElement::new(
                    r.clone(),
                    raw_c.stroke_width(1),
                )))?;
                let s = chart.draw_series(r.iter().map(|&p| Circle::new(p, 5, raw_c.filled())))?;
                if first && j == 0 {
                    s.label("raw (the rule per window)")
                        .legend(|(x, y)| Circle::new((x, y), 5, RAW.filled()));
                }
            }
            for (j, r) in runs(rows.iter().map(|r| (r.x, r.smoothed)))
                .into_iter()
                .enumerate()
            {
                chart.draw_series(std::iter::once(PathElement::new(
                    r.clone(),
                    smooth_c.stroke_width(3),
                )))?;
                let s = chart.draw_series(
                    r.iter()
                        .map(|&p| TriangleMarker::new(p, 7, smooth_c.filled())),
                )?;
                if first && j == 0 {
                    s.label("smoothed (QP)")
                        .legend(|(x, y)| TriangleMarker::new((x, y), 6, SMOOTH.filled()));
                } else if n > 1 && j == 0 {
                    s.label(series_label(name)).legend(move |(x, y)| {
                        PathElement::new(vec![(x - 8, y), (x + 8, y)], smooth_c.stroke_width(3))
                    });
                }
            }
        }
        if n > 1 {
            // The styles once, in black: what each mark of every curve is.
            let ink = RGBColor(40, 40, 40);
            chart
                .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
                .label("dots: raw (the rule per cell); triangles and thick line: smoothed (QP)")
                .legend(move |(x, y)| Circle::new((x, y), 4, ink.filled()));
            chart
                .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
                .label("dashed: NVH bound s_N (least slip meeting the limit)")
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x - 8, y), (x + 8, y)], ink.stroke_width(2))
                });
        }
        let infeasible: Vec<f64> = t
            .rows
            .iter()
            .filter(|r| r.infeasible)
            .map(|r| r.x)
            .collect();
        chart
            .draw_series(
                infeasible.iter().map(|&xi| {
                    Cross::new((xi, y.0 + 0.04 * (y.1 - y.0)), 7, BOUND.stroke_width(3))
                }),
            )?
            .label(format!(
                "infeasible windows: {} of {}",
                infeasible.len(),
                t.rows.len()
            ))
            .legend(|(x, y)| Cross::new((x, y), 5, BOUND.stroke_width(2)));
        super::render::legend(&mut chart, 13)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(key: &str, x: f64, raw: f64) -> TableRow {
        TableRow {
            key: key.into(),
            series: series_of(key),
            x,
            raw: Some(raw),
            smoothed: Some(raw + 1.0),
            nvh_bound: None,
            infeasible: false,
        }
    }

    #[test]
    fn a_map_over_speed_and_torque_is_one_curve_per_torque() {
        assert_eq!(
            series_of("operating.speed_rpm=1100 operating.torque=150"),
            "operating.torque=150"
        );
        assert_eq!(series_of("operating.speed_rpm=1100"), "");
        assert_eq!(series_of("1250-1260"), "");
        let mut rows = Vec::new();
        for (s, speed) in [(0.0, 1100.0), (1.0, 1300.0)] {
            for (k, torque) in [100, 150, 200].into_iter().enumerate() {
                let key = format!("operating.speed_rpm={speed} operating.torque={torque}");
                rows.push(row(&key, speed, 10.0 * k as f64 + s));
            }
        }
        let fig = TableFigure {
            table: &SlipTable {
                by_speed: true,
                rows,
            },
            subtitle: String::new(),
        };
        let svg = super::super::render::svg_string(&fig).unwrap();
        // One legend entry per torque, in its own colour; the style entries once.
        for torque in [100, 150, 200] {
            let label = format!("{}: {torque}", axis_label("operating.torque"));
            assert_eq!(svg.matches(&label).count(), 1, "{label}");
        }
        assert_eq!(svg.matches("dots: raw").count(), 1);
        // Each curve joins its own two speeds only: three thick smoothed paths of two points.
        let thick = svg.matches("stroke-width=\"3\"").count();
        assert!(thick >= 3, "{thick} thick paths");
        // A table over speed alone keeps its single-curve legend.
        let one = TableFigure {
            table: &SlipTable {
                by_speed: true,
                rows: vec![
                    row("operating.speed_rpm=1100", 1100.0, 5.0),
                    row("operating.speed_rpm=1300", 1300.0, 8.0),
                ],
            },
            subtitle: String::new(),
        };
        let svg = super::super::render::svg_string(&one).unwrap();
        assert!(svg.contains("raw (the rule per window)") && svg.contains("smoothed (QP)"));
        assert!(!svg.contains("dots: raw"));
    }
}

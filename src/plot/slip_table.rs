//! The slip look-up table of `sweep table` (`slip_table.csv`) vs engine speed: the raw choice per
//! window, the QP-smoothed table, and the NVH-limit bound `s_k^N` (the least slip meeting the
//! limit; the region below it is shaded), with infeasible windows marked and counted.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::data::Csv;
use super::front::padded;
use super::labels::fmt_auto;
use super::render::{Figure, FONT};
use super::PlotError;
use crate::decide::table::TABLE_CSV;

/// Image size, px.
pub const SIZE: (u32, u32) = (900, 600);

/// One window of the table.
#[derive(Clone, Debug, PartialEq)]
pub struct TableRow {
    pub key: String,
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
            rows.push(TableRow {
                key: t.rows[r][cw].clone(),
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
        let bound = runs(t.rows.iter().map(|r| (r.x, r.nvh_bound)));
        if !bound.is_empty() {
            for (k, b) in bound.iter().enumerate() {
                let mut poly = b.clone();
                poly.push((b.last().unwrap().0, y.0));
                poly.push((b[0].0, y.0));
                chart.draw_series(std::iter::once(Polygon::new(
                    poly,
                    BOUND.mix(0.10).filled(),
                )))?;
                let s = chart.draw_series(std::iter::once(
                    plotters::element::DashedPathElement::new(
                        b.clone(),
                        8,
                        5,
                        BOUND.stroke_width(2),
                    ),
                ))?;
                if k == 0 {
                    s.label("NVH bound s_N (least slip meeting the limit; below: N over it)")
                        .legend(|(x, y)| {
                            PathElement::new(vec![(x - 8, y), (x + 8, y)], BOUND.stroke_width(2))
                        });
                }
            }
        }
        for (k, r) in runs(t.rows.iter().map(|r| (r.x, r.raw)))
            .into_iter()
            .enumerate()
        {
            chart.draw_series(std::iter::once(PathElement::new(
                r.clone(),
                RAW.stroke_width(1),
            )))?;
            let s = chart.draw_series(r.iter().map(|&p| Circle::new(p, 5, RAW.filled())))?;
            if k == 0 {
                s.label("raw (the rule per window)")
                    .legend(|(x, y)| Circle::new((x, y), 5, RAW.filled()));
            }
        }
        for (k, r) in runs(t.rows.iter().map(|r| (r.x, r.smoothed)))
            .into_iter()
            .enumerate()
        {
            chart.draw_series(std::iter::once(PathElement::new(
                r.clone(),
                SMOOTH.stroke_width(3),
            )))?;
            let s = chart.draw_series(
                r.iter()
                    .map(|&p| TriangleMarker::new(p, 7, SMOOTH.filled())),
            )?;
            if k == 0 {
                s.label("smoothed (QP)")
                    .legend(|(x, y)| TriangleMarker::new((x, y), 6, SMOOTH.filled()));
            }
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

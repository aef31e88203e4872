//! The closed-loop ramp of `sweep table` (`closed_loop.csv`, [`crate::decide::closed_loop`]): fuel index F and
//! NVH index N per ramp window against the window's mean engine speed, one curve per setpoint policy
//! (locked, constant slip, raw table, smoothed table; for a 2-D map locked, constant and the map at
//! each of the map's torques, lighter at higher torques), the table's speed span shaded.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::data::Csv;
use super::front::padded;
use super::labels::fmt_auto;
use super::render::{Figure, FONT};
use super::PlotError;
use crate::decide::table::CLOSED_LOOP_CSV;

/// Image size, px.
pub const SIZE: (u32, u32) = (900, 760);

/// One policy's windows: (mean engine speed rpm, F, N, compared).
#[derive(Clone, Debug)]
pub struct Variant {
    pub name: String,
    pub points: Vec<(f64, f64, f64, bool)>,
}

/// The ramp runs of `closed_loop.csv`, in file order.
#[derive(Clone, Debug)]
pub struct ClosedLoop {
    pub variants: Vec<Variant>,
}

impl ClosedLoop {
    /// Reads `dir/closed_loop.csv` (`None` when it does not exist).
    pub fn load(dir: &Path) -> Result<Option<Self>, PlotError> {
        let p = dir.join(CLOSED_LOOP_CSV);
        if !p.exists() {
            return Ok(None);
        }
        let t = Csv::read(&p)?;
        let (cv, cs, cf, cn, cc) = (
            t.col("variant")?,
            t.col("mean_speed_rpm")?,
            t.col("fuel_index")?,
            t.col("nvh_index")?,
            t.col("compared")?,
        );
        let mut variants: Vec<Variant> = Vec::new();
        for r in 0..t.rows.len() {
            let name = t.rows[r][cv].replace('_', " ");
            let (Some(s), Some(f), Some(n)) = (t.num(r, cs)?, t.num(r, cf)?, t.num(r, cn)?) else {
                continue;
            };
            let point = (s, f, n, t.rows[r][cc] == "true");
            match variants.iter_mut().find(|v| v.name == name) {
                Some(v) => v.points.push(point),
                None => variants.push(Variant {
                    name,
                    points: vec![point],
                }),
            }
        }
        Ok(Some(Self { variants }))
    }
}

impl ClosedLoop {
    /// The colour of variant `k`: one per policy (locked, constant, table, map); a 2-D map's ramps
    /// (`… at 100 N m`) take their policy's colour, lighter at each further torque.
    fn colour(&self, k: usize) -> RGBColor {
        let split = |name: &str| -> (String, String) {
            match name.split_once(" at ") {
                Some((p, t)) => (p.to_string(), t.to_string()),
                None => (name.to_string(), String::new()),
            }
        };
        let mut policies: Vec<String> = Vec::new();
        let mut torques: Vec<String> = Vec::new();
        for v in &self.variants {
            let (p, t) = split(&v.name);
            if !policies.contains(&p) {
                policies.push(p);
            }
            if !torques.contains(&t) {
                torques.push(t);
            }
        }
        let (p, t) = split(&self.variants[k].name);
        let pi = policies.iter().position(|x| *x == p).unwrap_or(0);
        let ti = torques.iter().position(|x| *x == t).unwrap_or(0);
        let RGBColor(r, g, b) = COLOURS[pi % COLOURS.len()];
        // Towards white by 30 % per torque step (at most 60 %).
        let w = (0.3 * ti as f64).min(0.6);
        let light = |c: u8| (c as f64 + (255.0 - c as f64) * w).round() as u8;
        RGBColor(light(r), light(g), light(b))
    }
}

/// One colour per setpoint policy (locked, constant, table or map, …), shared with the tip-in
/// replays' figure.
pub(super) const COLOURS: [RGBColor; 4] = [
    RGBColor(90, 90, 90),
    RGBColor(210, 30, 40),
    RGBColor(20, 70, 160),
    RGBColor(20, 140, 60),
];

/// The figure: F above, N below, on one engine-speed axis.
pub struct ClosedLoopFigure<'a> {
    pub data: &'a ClosedLoop,
    pub subtitle: String,
}

impl Figure for ClosedLoopFigure<'_> {
    fn size(&self) -> (u32, u32) {
        SIZE
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let all = || self.data.variants.iter().flat_map(|v| v.points.iter());
        let x = padded(all().map(|p| p.0));
        let span: Vec<f64> = all().filter(|p| p.3).map(|p| p.0).collect();
        let span = (!span.is_empty()).then(|| {
            (
                span.iter().copied().fold(f64::INFINITY, f64::min),
                span.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            )
        });
        let rest = super::render::subtitle_strip(root, &self.subtitle, SIZE.0)?;
        let (upper, lower) = rest.split_vertically((SIZE.1 - super::render::SUBTITLE_PX) / 2);
        for (area, which) in [(upper, 0usize), (lower, 1usize)] {
            let value = |p: &(f64, f64, f64, bool)| if which == 0 { p.1 } else { p.2 };
            let y = padded(all().map(value));
            let mut chart = ChartBuilder::on(&area)
                .caption(
                    if which == 0 {
                        "Closed-loop ramp: fuel index F per window"
                    } else {
                        "Closed-loop ramp: NVH index N per window"
                    },
                    (FONT, 17),
                )
                .margin(12)
                .x_label_area_size(42)
                .y_label_area_size(70)
                .build_cartesian_2d(x.0..x.1, y.0..y.1)?;
            chart
                .configure_mesh()
                .x_desc("mean engine speed of the window (rpm)")
                .y_desc(if which == 0 { "F (1 = lossless)" } else { "N" })
                .label_style((FONT, 12))
                .axis_desc_style((FONT, 14))
                .max_light_lines(1)
                .light_line_style(RGBColor(244, 244, 244))
                .bold_line_style(RGBColor(222, 222, 222))
                .x_label_formatter(&|v| fmt_auto(*v, x.1 - x.0))
                .y_label_formatter(&|v| fmt_auto(*v, y.1 - y.0))
                .draw()?;
            if let Some((lo, hi)) = span {
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(lo, y.0), (hi, y.1)],
                        RGBColor(255, 200, 60).mix(0.15).filled(),
                    )))?
                    .label("the table's speed span (means taken here)")
                    .legend(|(x, y)| {
                        Rectangle::new(
                            [(x - 8, y - 5), (x + 8, y + 5)],
                            RGBColor(255, 200, 60).mix(0.4).filled(),
                        )
                    });
            }
            for (k, v) in self.data.variants.iter().enumerate() {
                let c = self.data.colour(k);
                let pts: Vec<(f64, f64)> = v.points.iter().map(|p| (p.0, value(p))).collect();
                chart
                    .draw_series(std::iter::once(PathElement::new(pts, c.stroke_width(2))))?
                    .label(v.name.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x - 10, y), (x + 10, y)], c.stroke_width(3))
                    });
            }
            super::render::legend(&mut chart, 12)?;
        }
        Ok(())
    }
}

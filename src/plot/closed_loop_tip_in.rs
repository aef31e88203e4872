//! The tip-in replays of the closed loop (`closed_loop_tip_in.csv`,
//! [`crate::decide::closed_loop_tip_in`]): for each tip-in case (a speed and a torque step), one
//! bar per setpoint policy (locked, constant slip, the map or table) of what a calibrator reads
//! first: the peak per-revolution slip error after the step (signed, rpm; for the locked clutch the
//! damper's mean twist rate) above, the time until that error is back within
//! [`crate::metrics_tip_in::RECOVERED_RPM`] for good below (a cross at the top where it never is).
//! Cases that could not run (beyond full load) are left out and counted in the caption.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::data::Csv;
use super::labels::fmt_auto;
use super::render::{Figure, FONT};
use super::PlotError;
use crate::results::schema::CLOSED_LOOP_TIP_IN_CSV;

/// Image size, px.
pub const SIZE: (u32, u32) = (900, 760);

/// One replay that ran: its policy, peak slip error (rpm) and recovery time (s; `None`: not
/// recovered).
#[derive(Clone, Debug, PartialEq)]
pub struct Bar {
    pub variant: String,
    pub slip_err_peak_rpm: f64,
    pub recovery_s: Option<f64>,
}

/// One tip-in case: its label (`1100 rpm, 100 → 150 N m`) and a bar per policy, in file order.
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    pub label: String,
    pub bars: Vec<Bar>,
}

/// The replays of `closed_loop_tip_in.csv` that ran, grouped by case in file order.
#[derive(Clone, Debug, PartialEq)]
pub struct TipIns {
    pub cases: Vec<Case>,
    /// The policies, in order of first appearance (one colour each).
    pub variants: Vec<String>,
    /// Rows that did not run or complete.
    pub not_run: usize,
}

impl TipIns {
    /// Reads `dir/closed_loop_tip_in.csv` (`None` when it does not exist or no case ran).
    pub fn load(dir: &Path) -> Result<Option<Self>, PlotError> {
        let p = dir.join(CLOSED_LOOP_TIP_IN_CSV);
        if !p.exists() {
            return Ok(None);
        }
        let t = Csv::read(&p)?;
        let c = |name: &str| t.col(name);
        let (cv, cn, cf, ct, cs, cp, cr) = (
            c("variant")?,
            c("speed_rpm")?,
            c("from_torque_nm")?,
            c("to_torque_nm")?,
            c("status")?,
            c("slip_err_peak_rpm")?,
            c("recovery_s")?,
        );
        let mut out = TipIns {
            cases: Vec::new(),
            variants: Vec::new(),
            not_run: 0,
        };
        for r in 0..t.rows.len() {
            let (Some(n), Some(from), Some(to)) = (t.num(r, cn)?, t.num(r, cf)?, t.num(r, ct)?)
            else {
                continue;
            };
            let peak = t.num(r, cp)?;
            let Some(peak) = peak.filter(|_| t.rows[r][cs] == "completed") else {
                out.not_run += 1;
                continue;
            };
            let variant = t.rows[r][cv].clone();
            if !out.variants.contains(&variant) {
                out.variants.push(variant.clone());
            }
            let label = format!("{n:.0} rpm, {from:.0} → {to:.0} N m");
            let bar = Bar {
                variant,
                slip_err_peak_rpm: peak,
                recovery_s: t.num(r, cr)?.filter(|x| x.is_finite()),
            };
            match out.cases.iter_mut().find(|k| k.label == label) {
                Some(k) => k.bars.push(bar),
                None => out.cases.push(Case {
                    label,
                    bars: vec![bar],
                }),
            }
        }
        Ok((!out.cases.is_empty()).then_some(out))
    }

    /// The bar of `variant` in case `k` spans `[x − w/2, x + w/2]` around this x (cases at 0, 1, …).
    fn bar_x(&self, k: usize, variant: &str) -> (f64, f64) {
        let m = self.variants.len().max(1) as f64;
        let w = 0.8 / m;
        let j = self.variants.iter().position(|v| v == variant).unwrap_or(0) as f64;
        (k as f64 - 0.4 + (j + 0.5) * w, w)
    }
}

/// The policies' colours of the ramp replays' figure, so a policy looks the same in both.
use super::closed_loop::COLOURS;

/// The figure: peak slip error above, recovery time below, on one axis of cases.
pub struct TipInFigure<'a> {
    pub data: &'a TipIns,
    pub subtitle: String,
}

impl Figure for TipInFigure<'_> {
    fn size(&self) -> (u32, u32) {
        SIZE
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let d = self.data;
        let n = d.cases.len();
        let bars = || d.cases.iter().flat_map(|c| c.bars.iter());
        let rest = super::render::subtitle_strip(root, &self.subtitle, SIZE.0)?;
        let (upper, lower) = rest.split_vertically((SIZE.1 - super::render::SUBTITLE_PX) / 2);
        let x = (-0.5, n as f64 - 0.5);
        let not_run = if d.not_run > 0 {
            format!(" ({} replays not run: beyond full load)", d.not_run)
        } else {
            String::new()
        };
        for (area, which) in [(upper, 0usize), (lower, 1usize)] {
            // Upper: the signed peak error, from 0. Lower: recovery times from 0, with headroom
            // for the "not recovered" crosses.
            let (lo, hi) = if which == 0 {
                let (a, b) = bars().fold((0.0f64, 0.0f64), |(a, b), v| {
                    (a.min(v.slip_err_peak_rpm), b.max(v.slip_err_peak_rpm))
                });
                // Headroom above for the legend.
                let pad = 0.08 * (b - a).max(1e-9);
                (if a < 0.0 { a - pad } else { 0.0 }, b + 4.0 * pad)
            } else {
                let b = bars()
                    .filter_map(|v| v.recovery_s)
                    .fold(0.0f64, f64::max)
                    .max(1e-3);
                (0.0, 1.35 * b)
            };
            let caption = if which == 0 {
                format!("Tip-ins: peak per-revolution slip error after the step{not_run}")
            } else {
                format!(
                    "Tip-ins: time until the slip error stays within {} rpm",
                    crate::metrics_tip_in::RECOVERED_RPM
                )
            };
            let mut chart = ChartBuilder::on(&area)
                .caption(caption, (FONT, 16))
                .margin(12)
                .x_label_area_size(42)
                .y_label_area_size(70)
                .build_cartesian_2d(x.0..x.1, lo..hi)?;
            let labels: Vec<String> = d.cases.iter().map(|c| c.label.clone()).collect();
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(n.max(1) + 1)
                .x_label_formatter(&|v| {
                    let k = v.round();
                    if (v - k).abs() < 1e-6 && k >= 0.0 && (k as usize) < labels.len() {
                        labels[k as usize].clone()
                    } else {
                        String::new()
                    }
                })
                .x_desc("tip-in case (speed, torque step)")
                .y_desc(if which == 0 {
                    "peak slip error (rpm)"
                } else {
                    "recovery time (s)"
                })
                .label_style((FONT, 12))
                .axis_desc_style((FONT, 14))
                .max_light_lines(1)
                .light_line_style(RGBColor(244, 244, 244))
                .bold_line_style(RGBColor(222, 222, 222))
                .y_label_formatter(&|v| fmt_auto(*v, hi - lo))
                .draw()?;
            for (j, variant) in d.variants.iter().enumerate() {
                let colour = COLOURS[j % COLOURS.len()];
                let mut rects = Vec::new();
                for (k, case) in d.cases.iter().enumerate() {
                    for b in case.bars.iter().filter(|b| b.variant == *variant) {
                        let (cx, w) = d.bar_x(k, variant);
                        let value = if which == 0 {
                            Some(b.slip_err_peak_rpm)
                        } else {
                            b.recovery_s
                        };
                        if let Some(v) = value {
                            rects.push(Rectangle::new(
                                [(cx - 0.45 * w, 0.0), (cx + 0.45 * w, v)],
                                colour.filled(),
                            ));
                        }
                    }
                }
                chart
                    .draw_series(rects)?
                    .label(variant.clone())
                    .legend(move |(x, y)| {
                        Rectangle::new([(x - 8, y - 5), (x + 8, y + 5)], colour.filled())
                    });
            }
            if which == 1 {
                let crosses: Vec<(f64, f64)> = d
                    .cases
                    .iter()
                    .enumerate()
                    .flat_map(|(k, c)| {
                        c.bars
                            .iter()
                            .filter(|b| b.recovery_s.is_none())
                            .map(move |b| (d.bar_x(k, &b.variant).0, 0.95 * hi))
                    })
                    .collect();
                if !crosses.is_empty() {
                    chart
                        .draw_series(
                            crosses
                                .into_iter()
                                .map(|p| Cross::new(p, 6, BLACK.stroke_width(2))),
                        )?
                        .label("not recovered")
                        .legend(|(x, y)| Cross::new((x, y), 5, BLACK.stroke_width(2)));
                }
            }
            super::render::legend(&mut chart, 12)?;
        }
        Ok(())
    }
}

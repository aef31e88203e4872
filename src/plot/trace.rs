//! `sweep trace` output ([`crate::tools::trace::TRACE_COLUMNS`]) as stacked time plots sharing the time
//! axis: speeds (pump, clutch plate, turbine), torques (engine, mean, lock-up, damper), slip
//! against its setpoint, and the clutch command. Each series is min/max-decimated onto the panel's
//! pixel columns ([`envelope`]), so a trace of 10⁶ samples draws as a few thousand points and keeps
//! its oscillation envelope.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::data::NumericCsv;
use super::decimate::envelope;
use super::front::padded;
use super::labels::fmt_auto;
use super::render::{title, Figure, FONT};
use super::PlotError;

/// Image size, px.
pub const SIZE: (u32, u32) = (1100, 1000);

/// A panel: title, y label, and its series (column, legend).
pub type Panel = (
    &'static str,
    &'static str,
    &'static [(&'static str, &'static str)],
);

/// The panels, top to bottom.
pub const PANELS: [Panel; 4] = [
    (
        "speeds",
        "speed (rpm)",
        &[
            ("w_pump_rpm", "pump / engine ω_p"),
            ("w_plate_rpm", "clutch plate ω_c"),
            ("w_turbine_rpm", "turbine ω_t"),
        ],
    ),
    (
        "torques",
        "torque (N m)",
        &[
            ("engine_torque", "engine T_e"),
            ("mean_torque", "mean engine torque T_m"),
            ("lockup_torque", "lock-up clutch T_lu"),
            ("damper_torque", "damper T_d"),
        ],
    ),
    (
        "slip vs setpoint",
        "slip (rpm)",
        &[("slip_rpm", "slip ω_p − ω_t"), ("slip_req_rpm", "setpoint")],
    ),
    ("clutch command", "command u (–)", &[("command_u", "u")]),
];

const COLORS: [RGBColor; 4] = [
    RGBColor(20, 70, 160),
    RGBColor(210, 30, 40),
    RGBColor(20, 140, 60),
    RGBColor(230, 140, 30),
];

/// A trace read from its CSV.
pub struct TraceFigure {
    pub csv: NumericCsv,
    pub subtitle: String,
}

impl TraceFigure {
    /// Reads a `sweep trace` CSV; it must hold `t_s` and every column of [`PANELS`].
    pub fn load(path: &Path) -> Result<Self, PlotError> {
        let csv = NumericCsv::read(path)?;
        for name in
            std::iter::once("t_s").chain(PANELS.iter().flat_map(|p| p.2.iter().map(|s| s.0)))
        {
            if csv.column(name).is_none() {
                return Err(PlotError(format!(
                    "{} has no column `{name}`: not a CSV of `sweep trace` (expected {})",
                    path.display(),
                    crate::tools::trace::TRACE_COLUMNS.join(", ")
                )));
            }
        }
        if csv.columns[0].is_empty() {
            return Err(PlotError(format!("{} has no rows", path.display())));
        }
        let n = csv.columns[0].len();
        let subtitle = format!(
            "{} — {n} samples",
            path.file_name().unwrap_or_default().to_string_lossy()
        );
        Ok(Self { csv, subtitle })
    }
}

impl Figure for TraceFigure {
    fn size(&self) -> (u32, u32) {
        SIZE
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError> {
        let t = self.csv.column("t_s").expect("checked in load");
        let tr = (
            t.iter().copied().fold(f64::INFINITY, f64::min),
            t.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        );
        let tr = if tr.1 > tr.0 { tr } else { (tr.0, tr.0 + 1.0) };
        title(root, &format!("Trace: {}", self.subtitle), 18)?;
        let (_, body) = root.split_vertically(36);
        let panels = body.split_evenly((PANELS.len(), 1));
        for (k, ((name, ylab, series), area)) in PANELS.iter().zip(panels.iter()).enumerate() {
            let last = k + 1 == PANELS.len();
            let cols: Vec<&[f64]> = series
                .iter()
                .map(|s| self.csv.column(s.0).expect("checked"))
                .collect();
            let y = padded(cols.iter().flat_map(|c| c.iter().copied()));
            let mut chart = ChartBuilder::on(area)
                .caption(*name, (FONT, 15))
                .margin_left(12)
                .margin_right(18)
                .margin_top(4)
                .margin_bottom(4)
                .x_label_area_size(if last { 44 } else { 22 })
                .y_label_area_size(80)
                .build_cartesian_2d(tr.0..tr.1, y.0..y.1)?;
            let (fx, fy) = (
                |v: &f64| fmt_auto(*v, tr.1 - tr.0),
                |v: &f64| fmt_auto(*v, y.1 - y.0),
            );
            let mut mesh = chart.configure_mesh();
            mesh.y_desc(*ylab)
                .label_style((FONT, 12))
                .axis_desc_style((FONT, 13))
                .y_labels(5)
                .max_light_lines(1)
                .light_line_style(RGBColor(244, 244, 244))
                .bold_line_style(RGBColor(222, 222, 222))
                .x_label_formatter(&fx)
                .y_label_formatter(&fy);
            if last {
                mesh.x_desc("time (s)");
            }
            mesh.draw()?;
            let (pw, _) = chart.plotting_area().dim_in_pixel();
            for (j, ((_, label), col)) in series.iter().zip(&cols).enumerate() {
                let c = COLORS[j % COLORS.len()];
                let runs = envelope(t, col, tr, pw as usize);
                for (r, run) in runs.into_iter().enumerate() {
                    let s = chart
                        .draw_series(std::iter::once(PathElement::new(run, c.stroke_width(1))))?;
                    if r == 0 {
                        s.label(*label).legend(move |(x, y)| {
                            PathElement::new(vec![(x - 8, y), (x + 8, y)], c.stroke_width(2))
                        });
                    }
                }
            }
            super::render::legend(&mut chart, 12)?;
        }
        Ok(())
    }
}

//! A tip-in's transient metrics (docs/model.md §4 "tip_in", docs/results.md), host side, from
//! the run's windows: `before` (window 0) and `after` (window 1) as in metrics.csv, and the
//! transient revolution by revolution (windows 2…, one revolution each; [`Schedule::TipIn`]).
//!
//! With `e_r = s̄_r − s̄_req,r` the per-revolution mean slip minus the revolution's mean setpoint
//! (rpm) and `n̄_r` its mean engine speed, over the revolutions after the step (the transient bins
//! and the `after` window):
//! * `slip_err_peak_rpm`: the `e_r` of largest |e_r| (signed: negative when the slip dips);
//! * `slip_min_rpm`: min s̄_r (0 when the clutch locks in);
//! * `stick_fraction_max`: the largest fraction of a revolution the clutch was stuck (1: it locked
//!   in; a slipping clutch under firing pulses sticks briefly in each revolution when the speed
//!   ripple exceeds the slip, so compare it with `before`'s `stick_fraction`);
//! * `speed_dev_max_rpm`: max |n̄_r − n_ref| (how constant "at constant speed" is);
//! * `recovery_s`: from the step to the end of the last transient bin with |e_r| > 0.5 rpm
//!   ([`RECOVERED_RPM`]; 0 when none exceeds it), resolved to half a revolution; `None` ("not
//!   recovered") when the `after` window still has a revolution beyond it, or was not reached.

use serde::Serialize;

use crate::metrics::{InstanceResult, WindowMetrics};
use crate::scenario::{Instance, Schedule};
use crate::units::rad_s_to_rpm;

/// The per-revolution slip error a tip-in has recovered within, rpm.
pub const RECOVERED_RPM: f64 = 0.5;

/// What a tip-in did (see the module's definitions).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TipInMetrics {
    /// The governor's reference, rpm.
    pub speed_ref_rpm: f64,
    pub before: Option<WindowMetrics>,
    pub after: Option<WindowMetrics>,
    /// Revolutions of the transient (between the step and the `after` window).
    pub transient_revolutions: u32,
    pub slip_err_peak_rpm: f64,
    pub slip_min_rpm: f64,
    pub stick_fraction_max: f64,
    pub speed_dev_max_rpm: f64,
    pub recovery_s: Option<f64>,
}

/// What the transient metrics need of a tip-in instance besides its result: the governor's
/// reference and the width of the transient bins. Taken from the prepared instance, so that a
/// caller that hands the instance to an integrator (`sweep run`'s batches) can keep it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TipInFrame {
    /// The governor's reference, rpm.
    pub speed_ref_rpm: f64,
    /// Width of a transient bin ([`Schedule::TipIn`]'s `bin_s`), s.
    pub bin_s: f64,
}

impl TipInFrame {
    /// The frame of a tip-in instance (`None` for another scenario).
    pub fn of(inst: &Instance) -> Option<Self> {
        let Schedule::TipIn { bin_s, .. } = inst.schedule else {
            return None;
        };
        Some(Self {
            speed_ref_rpm: rad_s_to_rpm(inst.plant.speed_ref.w0),
            bin_s,
        })
    }
}

impl TipInMetrics {
    /// The metrics of a tip-in run (`None` for another scenario).
    pub fn of(inst: &Instance, r: &InstanceResult) -> Option<Self> {
        Some(Self::of_frame(TipInFrame::of(inst)?, r))
    }

    /// The metrics of a tip-in run from its frame and its result.
    pub fn of_frame(frame: TipInFrame, r: &InstanceResult) -> Self {
        let TipInFrame {
            speed_ref_rpm,
            bin_s,
        } = frame;
        let window = |k: usize| r.windows.get(k).cloned().flatten();
        let (before, after) = (window(0), window(1));
        // (bin end after the step s, e_r, s̄_r, stuck, n̄_r) of each transient revolution.
        let revs: Vec<(f64, &WindowMetrics)> = r
            .windows
            .iter()
            .enumerate()
            .skip(2)
            .filter_map(|(k, w)| Some(((k - 1) as f64 * bin_s, w.as_ref()?)))
            .collect();
        let mut peak = 0.0f64;
        let mut slip_min = f64::INFINITY;
        let mut speed_dev = 0.0f64;
        let mut last_out = 0.0;
        for &(end_s, w) in &revs {
            let e = w.slip_err_mean_rpm;
            if e.abs() > peak.abs() {
                peak = e;
            }
            if e.abs() > RECOVERED_RPM {
                last_out = end_s;
            }
            slip_min = slip_min.min(w.slip_mean_rpm);
            speed_dev = speed_dev.max((w.mean_speed_rpm - speed_ref_rpm).abs());
        }
        if let Some(a) = &after {
            // The after window's extremes: max |e_r| (its sign from the window's mean error)
            // and its mean slip (its per-revolution minimum is not kept).
            if a.slip_err_max_rpm > peak.abs() {
                peak = a.slip_err_max_rpm.copysign(a.slip_err_mean_rpm);
            }
            slip_min = slip_min.min(a.slip_mean_rpm);
            speed_dev = speed_dev.max((a.mean_speed_rpm - speed_ref_rpm).abs());
        }
        let recovery_s = after
            .as_ref()
            .filter(|a| a.slip_err_max_rpm <= RECOVERED_RPM)
            .map(|_| last_out);
        let stick_fraction_max = revs
            .iter()
            .map(|(_, w)| w.stick_fraction)
            .chain(after.iter().map(|a| a.stick_fraction))
            .fold(0.0, f64::max);
        Self {
            speed_ref_rpm,
            before,
            after,
            transient_revolutions: revs.len() as u32,
            slip_err_peak_rpm: peak,
            slip_min_rpm: slip_min,
            stick_fraction_max,
            speed_dev_max_rpm: speed_dev,
            recovery_s,
        }
    }
}

impl TipInMetrics {
    /// The transient cells of a metrics.csv row, in the order of
    /// [`crate::results::schema::TIP_IN_COLUMNS`] (empty when `m` is `None`: the instance did not
    /// complete).
    pub fn cells(m: Option<&Self>) -> Vec<String> {
        use crate::results::float_cell;
        let Some(m) = m else {
            return vec![String::new(); crate::results::schema::TIP_IN_COLUMNS.len()];
        };
        vec![
            float_cell(m.transient_revolutions as f64),
            float_cell(m.slip_err_peak_rpm),
            float_cell(m.slip_min_rpm),
            float_cell(m.stick_fraction_max),
            float_cell(m.speed_dev_max_rpm),
            m.recovery_s.is_some().to_string(),
            m.recovery_s.map_or(String::new(), float_cell),
        ]
    }
}

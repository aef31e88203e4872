//! Scenarios (docs/model.md §4): what a run does with a driveline instance, and the prepared [`Instance`] the
//! integrators take. `steady` and `ramp` integrate the full driveline; `jig` and `characteristic`
//! exercise the converter alone (see [`crate::tools::jig`] and [`crate::model::converter::characteristic`]).

use serde::{Deserialize, Serialize};

use crate::error::SetupError;
use crate::model::equilibrium::{equilibrium, Equilibrium, Load};
use crate::model::params::DrivelineParams;
use crate::model::periodic_start::{NoOrbit, Start};
use crate::model::plant::{Modes, Plant, SpeedReference};

use crate::units::RPM_TO_RAD_S as RPM;

/// Steady cruise at the operating point's mean speed and load (docs/model.md §4 "steady").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SteadySettings {
    /// Settling time before measuring, s. Default 4 (the 7.7 Hz shuffle decays at ≈ 1 s⁻¹).
    pub settle_s: f64,
    /// Measurement window, whole crank revolutions. Default 40.
    pub window_revs: u32,
    /// `None` (grid `settle = "fixed"`, the default): measure from the first revolution boundary
    /// after `settle_s`. `Some` (`settle = "adaptive"`): from the first boundary where the
    /// per-revolution means have settled ([`AdaptiveSettle`]), `settle_s` the upper bound. Left out
    /// of the serialised form when fixed, so that the instance ids of fixed runs do not change.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub adaptive: Option<AdaptiveSettle>,
    /// Where the run starts (grid `start`): the equilibrium (default) or on the linear periodic
    /// orbit around it (`model::periodic_start`). Left out of the serialised form when default.
    #[serde(skip_serializing_if = "Start::is_equilibrium")]
    pub start: Start,
}

impl Default for SteadySettings {
    fn default() -> Self {
        Self {
            settle_s: 4.0,
            window_revs: 40,
            adaptive: None,
            start: Start::Equilibrium,
        }
    }
}

/// When an instance's settling ends (docs/model.md §4 "steady", adaptive settling;
/// `integrate::settle`). At every revolution boundary the revolution's means q are compared with
/// those of an anchor revolution: the mean slip ω_p − ω_t and the mean engine speed ω_p (rpm, within
/// `tol_rpm`), the mean clutch command u (within `tol_u`), and, relative (within `tol_rel` of the
/// larger magnitude), the mean engine output power T_eo ω_p and side-shaft power T_ss ω_d (F's
/// integrands) and the variances of α_p and α_d over the revolution (N's). A revolution outside
/// the tolerances becomes the anchor; the instance has settled when `revs` consecutive
/// revolutions after the anchor stay within them, and measures from that boundary on.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdaptiveSettle {
    /// Consecutive revolutions within the tolerances, M. Default 8 (see results/2026-12-18-settle).
    pub revs: u32,
    /// Largest change of the mean slip and the mean engine speed, rpm. Default 0.1 (0.03 never
    /// settles within 4 s on thesis-ch6: the per-revolution means still drift by more).
    pub tol_rpm: f64,
    /// Largest change of the mean clutch command u. Default 1e-4.
    pub tol_u: f64,
    /// Largest relative change of the mean powers and the acceleration variances. Default 1e-3.
    pub tol_rel: f64,
}

impl Default for AdaptiveSettle {
    fn default() -> Self {
        Self {
            revs: 8,
            tol_rpm: 0.1,
            tol_u: 1e-4,
            tol_rel: 1e-3,
        }
    }
}

impl AdaptiveSettle {
    /// Bounds of each setting (what the grid reader enforces): M in [1, 10000], the absolute
    /// tolerances in [0, 100] rpm and [0, 1], the relative one in [0, 1].
    pub const REVS: (u32, u32) = (1, 10_000);
    pub const TOL_RPM: (f64, f64) = (0.0, 100.0);
    pub const TOL_U: (f64, f64) = (0.0, 1.0);
    pub const TOL_REL: (f64, f64) = (0.0, 1.0);

    /// Whether every setting is within its bound.
    pub fn is_valid(&self) -> bool {
        let within = |x: f64, (lo, hi): (f64, f64)| x >= lo && x <= hi;
        (Self::REVS.0..=Self::REVS.1).contains(&self.revs)
            && within(self.tol_rpm, Self::TOL_RPM)
            && within(self.tol_u, Self::TOL_U)
            && within(self.tol_rel, Self::TOL_REL)
    }
}

/// The thesis run: the governor's reference rises linearly (docs/model.md §4 "ramp").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RampSettings {
    /// Start speed, rpm (the run starts at the equilibrium there). Default 900.
    pub from_rpm: f64,
    /// End speed, rpm. Default 1600.
    pub to_rpm: f64,
    /// Ramp duration, s. Default 14.
    pub duration_s: f64,
    /// Time the reference is held at `to_rpm` after the ramp, s. Default 1.
    pub hold_s: f64,
    /// Width of the engine-speed windows, rpm; windows tile [from_rpm, to_rpm). Default 10.
    pub window_rpm: f64,
    /// Where the run starts, as [`SteadySettings::start`] (at `from_rpm`).
    #[serde(skip_serializing_if = "Start::is_equilibrium")]
    pub start: Start,
}

impl Default for RampSettings {
    fn default() -> Self {
        Self {
            from_rpm: 900.0,
            to_rpm: 1600.0,
            duration_s: 14.0,
            hold_s: 1.0,
            window_rpm: 10.0,
            start: Start::Equilibrium,
        }
    }
}

impl RampSettings {
    /// The windows as `[lo, hi)` in rpm.
    pub fn windows_rpm(&self) -> Vec<[f64; 2]> {
        let n = ((self.to_rpm - self.from_rpm) / self.window_rpm)
            .round()
            .max(1.0) as usize;
        (0..n)
            .map(|k| {
                [
                    self.from_rpm + k as f64 * self.window_rpm,
                    self.from_rpm + (k + 1) as f64 * self.window_rpm,
                ]
            })
            .collect()
    }
}

/// A driveline scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scenario {
    Steady(SteadySettings),
    Ramp(RampSettings),
}

/// When and where revolutions are measured.
#[derive(Clone, Debug, PartialEq)]
pub enum Schedule {
    /// Measure `revolutions` whole revolutions starting at the first revolution boundary after
    /// `settle_s`, or (`adaptive`) at the first boundary where the instance has settled, `settle_s`
    /// the upper bound.
    Steady {
        settle_s: f64,
        revolutions: u32,
        max_time_s: f64,
        adaptive: Option<AdaptiveSettle>,
    },
    /// Assign every revolution to the window `k = ⌊(n_rev − lo)/width⌋` (0 ≤ k < count) that contains
    /// its mean speed n_rev; stop at `end_s`.
    Ramp {
        lo_rpm: f64,
        width_rpm: f64,
        count: usize,
        end_s: f64,
    },
}

impl Schedule {
    pub fn window_count(&self) -> usize {
        match self {
            Schedule::Steady { .. } => 1,
            Schedule::Ramp { count, .. } => *count,
        }
    }
    /// Steps of `dt_s` the run may take at most.
    pub fn max_steps(&self, dt_s: f64) -> u64 {
        (self.max_time_s() / dt_s).ceil() as u64
    }
    /// The window a revolution of mean speed `n_rpm` belongs to.
    pub fn window_of(&self, n_rpm: f64) -> Option<usize> {
        match self {
            Schedule::Steady { .. } => Some(0),
            Schedule::Ramp {
                lo_rpm,
                width_rpm,
                count,
                ..
            } => {
                let k = ((n_rpm - lo_rpm) / width_rpm).floor();
                (k >= 0.0 && k < *count as f64).then_some(k as usize)
            }
        }
    }
    /// Upper bound on the simulated time, s.
    pub fn max_time_s(&self) -> f64 {
        match self {
            Schedule::Steady { max_time_s, .. } => *max_time_s,
            Schedule::Ramp { end_s, .. } => *end_s,
        }
    }
}

/// One prepared instance: compiled plant, initial state and schedule. The slip setpoint is the
/// controller's (`plant.controller.slip_req_rpm`, or its table), held in one place.
#[derive(Clone, Debug)]
pub struct Instance {
    pub plant: Plant<f64>,
    pub y0: Vec<f64>,
    pub modes0: Modes<f64>,
    pub schedule: Schedule,
    /// Highest mean engine speed of the run, rpm (for the accuracy rule of the step size).
    pub max_speed_rpm: f64,
    pub equilibrium: Equilibrium,
    /// Why a periodic start fell back to the equilibrium (`None`: it did not, or was not asked for).
    pub start_fallback: Option<NoOrbit>,
}

impl Instance {
    /// Validates the parameters, finds the starting equilibrium and compiles the plant.
    pub fn prepare(p: &DrivelineParams, scenario: &Scenario) -> Result<Self, SetupError> {
        p.validate()?;
        match scenario {
            Scenario::Steady(s) => {
                if s.window_revs == 0 || !(s.settle_s >= 0.0) {
                    return Err(SetupError::Settings(
                        "steady needs settle_s ≥ 0 and window_revs ≥ 1".into(),
                    ));
                }
                if s.adaptive.is_some_and(|a| !a.is_valid()) {
                    return Err(SetupError::Settings(format!(
                        "adaptive settling needs settle_revs within [{}, {}], settle_tol_rpm \
                         within [0, 100], settle_tol_u and settle_tol_rel within [0, 1]: {:?}",
                        AdaptiveSettle::REVS.0,
                        AdaptiveSettle::REVS.1,
                        s.adaptive
                    )));
                }
                let speed = p.operating.speed_rpm;
                let w = speed * RPM;
                let mut plant = Plant::compile(
                    p,
                    SpeedReference {
                        w0: w,
                        rate: 0.0,
                        t_ramp: 0.0,
                    },
                )?;
                let eq = equilibrium(&plant, p, speed, Load::of(p))?;
                plant.vehicle = plant.vehicle.at_grade(eq.grade_sin);
                plant.reference_slip = eq.slip;
                let (y0, start_fallback) = eq.start_state(&plant, s.start);
                // Generous limit: settle plus twice the nominal window duration.
                let window_time = s.window_revs as f64 * 2.0 * std::f64::consts::PI / w;
                Ok(Self {
                    plant,
                    y0,
                    modes0: eq.modes,
                    schedule: Schedule::Steady {
                        settle_s: s.settle_s,
                        revolutions: s.window_revs,
                        max_time_s: s.settle_s + 2.0 * window_time + 1.0,
                        adaptive: s.adaptive,
                    },
                    max_speed_rpm: speed,
                    equilibrium: eq,
                    start_fallback,
                })
            }
            Scenario::Ramp(r) => {
                if !(r.to_rpm > r.from_rpm)
                    || !(r.duration_s > 0.0)
                    || !(r.window_rpm > 0.0)
                    || !(r.hold_s >= 0.0)
                {
                    return Err(SetupError::Settings(
                        "ramp needs to_rpm > from_rpm, duration_s > 0, window_rpm > 0, hold_s ≥ 0"
                            .into(),
                    ));
                }
                let speed_ref = SpeedReference {
                    w0: r.from_rpm * RPM,
                    rate: (r.to_rpm - r.from_rpm) * RPM / r.duration_s,
                    t_ramp: r.duration_s,
                };
                let mut plant = Plant::compile(p, speed_ref)?;
                let eq = equilibrium(&plant, p, r.from_rpm, Load::Grade(p.operating.grade_sin))?;
                plant.vehicle = plant.vehicle.at_grade(eq.grade_sin);
                plant.reference_slip = eq.slip;
                let (y0, start_fallback) = eq.start_state(&plant, r.start);
                Ok(Self {
                    plant,
                    y0,
                    modes0: eq.modes,
                    schedule: Schedule::Ramp {
                        lo_rpm: r.from_rpm,
                        width_rpm: r.window_rpm,
                        count: r.windows_rpm().len(),
                        end_s: r.duration_s + r.hold_s,
                    },
                    max_speed_rpm: r.to_rpm,
                    equilibrium: eq,
                    start_fallback,
                })
            }
        }
    }
}

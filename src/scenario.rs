//! Scenarios (docs/model.md §4): what a run does with a driveline instance, and the prepared [`Instance`] the
//! integrators take. `steady` and `ramp` integrate the full driveline; `jig` and `characteristic`
//! exercise the converter alone (see [`crate::tools::jig`] and [`crate::model::converter::characteristic`]).

use serde::{Deserialize, Serialize};

use crate::error::SetupError;
use crate::model::equilibrium::{equilibrium, Equilibrium, Load};
use crate::model::params::DrivelineParams;
use crate::model::periodic_start::{NoOrbit, Start};
use crate::model::plant::{LoadStep, Modes, Plant, SpeedReference};

use crate::units::RPM_TO_RAD_S as RPM;

/// Steady cruise at the operating point's mean speed and load (docs/model.md §4 "steady").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SteadySettings {
    /// Settling time before measuring, s. Default 2: from the periodic orbit (the default start)
    /// what is left to settle is the orbit's second-order mean shift and, where the clutch
    /// stick-slips, the stick phases' own transient (≈ 0.5 s at 1250 rpm / 30 rpm); 2 s meets the
    /// accuracy targets against a converged 10 s settle on every reproducible instance of
    /// thesis-ch6 and the 10⁴ grid (results/2026-12-24-default-start). It was 4 s from the
    /// equilibrium before (the 7.7 Hz shuffle decays at ≈ 1 s⁻¹).
    pub settle_s: f64,
    /// Measurement window, whole crank revolutions. Default 40.
    pub window_revs: u32,
    /// `None` (grid `settle = "fixed"`, the default): measure from the first revolution boundary
    /// after `settle_s`. `Some` (`settle = "adaptive"`): from the first boundary where the
    /// per-revolution means have settled ([`AdaptiveSettle`]), `settle_s` the upper bound. Left out
    /// of the serialised form when fixed, so that the instance ids of fixed runs do not change.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub adaptive: Option<AdaptiveSettle>,
    /// Where the run starts (grid `start`): on the linear periodic orbit around the equilibrium
    /// (`model::periodic_start`, the default since 2026-12-24) or at the equilibrium itself.
    /// In the serialised form (instance ids, manifests) an absent `start` is the equilibrium, the
    /// only start before the orbit existed: equilibrium runs keep their ids and old manifests read
    /// back as what they ran; a periodic start is always written.
    #[serde(
        default = "Start::when_absent",
        skip_serializing_if = "Start::is_equilibrium"
    )]
    pub start: Start,
}

impl SteadySettings {
    /// The default start of a steady run (see [`SteadySettings::start`]).
    pub const DEFAULT_START: Start = Start::Periodic;
    /// The default fixed settling time, s (see [`SteadySettings::settle_s`]).
    pub const DEFAULT_SETTLE_S: f64 = 2.0;
    /// The defaults before 2026-12-24: 4 s settled from the unpulsed equilibrium (what a grid
    /// writes as `start = "equilibrium"`, `settle_s = 4` to reproduce older results).
    pub fn before_orbit_default() -> Self {
        Self {
            settle_s: 4.0,
            start: Start::Equilibrium,
            ..Self::default()
        }
    }
}

impl Default for SteadySettings {
    fn default() -> Self {
        Self {
            settle_s: Self::DEFAULT_SETTLE_S,
            window_revs: 40,
            adaptive: None,
            start: Self::DEFAULT_START,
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
    /// Where the run starts, as [`SteadySettings::start`] (at `from_rpm`). Default: the
    /// equilibrium (the ramp's default is not changed; absent in the serialised form means the
    /// equilibrium, as for steady).
    #[serde(
        default = "Start::when_absent",
        skip_serializing_if = "Start::is_equilibrium"
    )]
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

/// A tip-in: a torque step at constant speed (docs/model.md §4 "tip_in"). The run starts as
/// `steady` does, cruising at `operating.speed_rpm` under the load of `operating` (the same
/// equilibrium); at `step_s` the road grade moves over `rise_s` to the one at which the driveline
/// holds `to_torque_nm` at the same speed (solved as the start grade is), and the governor's
/// integrator gets the equilibria's torque difference as feedforward, so that the mean speed stays
/// at the reference and the governor corrects only the residual.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TipInSettings {
    /// Mean engine torque after the step, N m. Default 175 (the default operating point's 150 N m
    /// plus 25; full load at its 1250 rpm is 185 N m).
    pub to_torque_nm: f64,
    /// Time of the step, s; also the settling time before the `before` window. Default 5.
    pub step_s: f64,
    /// Rise time of the load step, s (> 0: a linear ramp of the grade). Default 0.1.
    pub rise_s: f64,
    /// Time after the step that the transient is given, s: the `after` window starts there.
    /// Default 3.
    pub after_s: f64,
    /// Length of the `before` and `after` windows, s. Default 1.
    pub window_s: f64,
}

impl Default for TipInSettings {
    fn default() -> Self {
        Self {
            to_torque_nm: 175.0,
            step_s: 5.0,
            rise_s: 0.1,
            after_s: 3.0,
            window_s: 1.0,
        }
    }
}

impl TipInSettings {
    /// Bounds of each setting (what [`Instance::prepare`] enforces), with its key.
    pub const BOUNDS: [(&'static str, f64, f64); 5] = [
        ("to_torque_nm", 0.0, 5000.0),
        ("step_s", 0.1, 600.0),
        ("rise_s", 1e-3, 60.0),
        ("after_s", 0.1, 600.0),
        ("window_s", 0.01, 600.0),
    ];

    fn values(&self) -> [f64; 5] {
        [
            self.to_torque_nm,
            self.step_s,
            self.rise_s,
            self.after_s,
            self.window_s,
        ]
    }

    /// Every setting within its bound and the `before` window after the start (`window_s ≤
    /// step_s`), or the first violation, naming the key and the bound.
    pub fn validate(&self) -> Result<(), String> {
        for ((key, lo, hi), x) in Self::BOUNDS.iter().zip(self.values()) {
            if !(x >= *lo && x <= *hi) {
                return Err(format!("tip_in.{key} = {x} is outside [{lo}, {hi}]"));
            }
        }
        if self.window_s > self.step_s {
            return Err(format!(
                "tip_in.window_s = {} must not exceed tip_in.step_s = {} (the `before` window \
                 lies between the start and the step)",
                self.window_s, self.step_s
            ));
        }
        Ok(())
    }
}

/// A driveline scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scenario {
    Steady(SteadySettings),
    Ramp(RampSettings),
    TipIn(TipInSettings),
}

impl Scenario {
    /// The scenario's settings with defaults: `steady` or `ramp`.
    pub fn named(name: &str) -> Option<Scenario> {
        match name {
            "steady" => Some(Scenario::Steady(SteadySettings::default())),
            "ramp" => Some(Scenario::Ramp(RampSettings::default())),
            _ => None,
        }
    }

    /// A scenario given as JSON by a user (`{"steady": {"settle_s": 3}}`): the keys given over the
    /// scenario's defaults, as a grid's `[sweep.steady]` is read. (The serialised form alone would
    /// read an absent `start` as the equilibrium, its meaning in records: [`Start::when_absent`].)
    pub fn from_user_json(mut v: serde_json::Value) -> Result<Scenario, serde_json::Error> {
        use serde_json::Value;
        if let Some(outer) = v.as_object_mut().filter(|o| o.len() == 1) {
            let name = outer.keys().next().cloned().unwrap_or_default();
            if let (Some(d), Some(Value::Object(given))) =
                (Scenario::named(&name), outer.get_mut(&name))
            {
                if let Ok(Value::Object(mut d)) = serde_json::to_value(d) {
                    if let Some(Value::Object(mut fields)) = d.remove(&name) {
                        fields.extend(std::mem::take(given));
                        *given = fields;
                    }
                }
            }
        }
        serde_json::from_value(v)
    }

    /// What differs between the settings a folder was run with (`self`, from its manifest) and
    /// `now`, key by key (`settle_s 4 then, 2 now`); `None` when they are the same. Names the
    /// change of the steady defaults on 2026-12-24 when that is what differs.
    pub fn changes_to(&self, now: &Scenario) -> Option<String> {
        if self == now {
            return None;
        }
        let (then_j, now_j) = (
            serde_json::to_value(self).ok()?,
            serde_json::to_value(now).ok()?,
        );
        let fields = |j: &serde_json::Value| -> Option<(String, serde_json::Map<String, serde_json::Value>)> {
            let (k, v) = j.as_object()?.iter().next()?;
            Some((k.clone(), v.as_object()?.clone()))
        };
        let ((then_name, then_f), (now_name, now_f)) = (fields(&then_j)?, fields(&now_j)?);
        if then_name != now_name {
            return Some(format!(
                "it ran the {then_name} scenario, this grid gives {now_name}"
            ));
        }
        let mut keys: Vec<&String> = then_f.keys().chain(now_f.keys()).collect();
        keys.sort();
        keys.dedup();
        let show = |f: &serde_json::Map<String, serde_json::Value>, k: &str| match f.get(k) {
            Some(v) => v.to_string(),
            // Absent in the record: the record's meaning (Start::when_absent, no adaptive settle).
            None if k == "start" => "\"equilibrium\"".into(),
            None => "none".into(),
        };
        let diffs: Vec<String> = keys
            .into_iter()
            .filter(|k| show(&then_f, k) != show(&now_f, k))
            .map(|k| format!("{k} {} then, {} now", show(&then_f, k), show(&now_f, k)))
            .collect();
        let mut text = format!(
            "its [sweep.{then_name}] settings differ: {}",
            diffs.join(", ")
        );
        if let (Scenario::Steady(a), Scenario::Steady(_)) = (self, now) {
            if a.start.is_equilibrium() && a.settle_s == 4.0 {
                text.push_str(
                    " (a steady run starts on the periodic orbit and settles 2 s by default since 2026-12-24; to resume it, give start = \"equilibrium\" and settle_s = 4 in [sweep.steady])",
                );
            }
        }
        Some(text)
    }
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
    /// A tip-in's time windows (docs/model.md §4 "tip_in"), by the revolution's start and end
    /// times: window 0 `before` holds the revolutions inside `[step_s − window_s, step_s]`, window 1
    /// `after` those starting at or after `step_s + after_s`, and window `2 + k` the one revolution
    /// ending in `[step_s + k·bin_s, step_s + (k + 1)·bin_s)` before `step_s + after_s` (bins of
    /// half a nominal revolution: one revolution each, so that the transient is seen revolution by
    /// revolution). Stops at `end_s = step_s + after_s + window_s`.
    TipIn {
        step_s: f64,
        after_s: f64,
        window_s: f64,
        bin_s: f64,
        bins: usize,
        end_s: f64,
    },
}

impl Schedule {
    /// The tip-in window of a revolution from `start_s` to `end_s`, if any (see [`Schedule::TipIn`]).
    pub fn tip_in_window(&self, start_s: f64, end_s: f64) -> Option<usize> {
        let Schedule::TipIn {
            step_s,
            after_s,
            window_s,
            bin_s,
            bins,
            ..
        } = *self
        else {
            return None;
        };
        if start_s >= step_s - window_s && end_s <= step_s {
            return Some(0);
        }
        if start_s >= step_s + after_s {
            return Some(1);
        }
        if end_s > step_s && end_s < step_s + after_s {
            let k = ((end_s - step_s) / bin_s).floor() as usize;
            return (k < bins).then_some(2 + k);
        }
        None
    }

    pub fn window_count(&self) -> usize {
        match self {
            Schedule::Steady { .. } => 1,
            Schedule::Ramp { count, .. } => *count,
            Schedule::TipIn { bins, .. } => 2 + *bins,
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
            Schedule::TipIn { .. } => None,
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
            Schedule::Ramp { end_s, .. } | Schedule::TipIn { end_s, .. } => *end_s,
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
                let (plant, eq) = cruise(p)?;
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
            Scenario::TipIn(s) => {
                s.validate().map_err(SetupError::Settings)?;
                let speed = p.operating.speed_rpm;
                let (mut plant, eq) = cruise(p)?;
                // The load after the step: the grade at which the same driveline holds
                // to_torque_nm at the same speed (as the start grade is solved).
                let to = equilibrium(&plant, p, speed, Load::EngineTorque(s.to_torque_nm))
                    .map_err(|e| {
                        SetupError::Settings(format!(
                            "tip_in.to_torque_nm = {} N m at {speed} rpm: {e}",
                            s.to_torque_nm
                        ))
                    })?;
                let x_g = plant.layout.governor_integrator();
                plant.load_step = LoadStep {
                    t_step: s.step_s,
                    inv_rise: 1.0 / s.rise_s,
                    d_grade_force: plant.vehicle.weight * (to.grade_sin - eq.grade_sin),
                    d_torque: to.y[x_g] - eq.y[x_g],
                };
                // Half a nominal revolution: every transient bin holds at most one revolution
                // while the speed stays below twice the reference.
                let bin_s = 0.5 * 2.0 * std::f64::consts::PI / (speed * RPM);
                let end_s = s.step_s + s.after_s + s.window_s;
                Ok(Self {
                    plant,
                    y0: eq.y.clone(),
                    modes0: eq.modes,
                    schedule: Schedule::TipIn {
                        step_s: s.step_s,
                        after_s: s.after_s,
                        window_s: s.window_s,
                        bin_s,
                        bins: (s.after_s / bin_s).ceil() as usize,
                        end_s,
                    },
                    max_speed_rpm: speed,
                    equilibrium: eq,
                    // A tip-in starts on the unpulsed equilibrium (its `before` window follows a
                    // settle like steady's fixed one).
                    start_fallback: None,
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

/// The plant of a cruise at the operating point's speed and load (`steady`, and a tip-in before
/// its step): the governor's reference constant at `operating.speed_rpm`, the road on the grade of
/// the equilibrium there, the downstream locations referred to its slip.
fn cruise(p: &DrivelineParams) -> Result<(Plant<f64>, Equilibrium), SetupError> {
    let speed = p.operating.speed_rpm;
    let mut plant = Plant::compile(
        p,
        SpeedReference {
            w0: speed * RPM,
            rate: 0.0,
            t_ramp: 0.0,
        },
    )?;
    let eq = equilibrium(&plant, p, speed, Load::of(p))?;
    plant.vehicle = plant.vehicle.at_grade(eq.grade_sin);
    plant.reference_slip = eq.slip;
    Ok((plant, eq))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    /// The record's meaning of an absent `start` is the equilibrium (the only start before the
    /// orbit): the old defaults serialise as they did (same instance ids) and every setting reads
    /// back as what it was, whatever today's default.
    #[test]
    fn settings_records_round_trip_and_an_absent_start_is_the_equilibrium() {
        let old = SteadySettings::before_orbit_default();
        let old_j = serde_json::to_value(Scenario::Steady(old.clone())).unwrap();
        assert_eq!(
            old_j,
            json!({ "steady": { "settle_s": 4.0, "window_revs": 40 } })
        );
        let now = Scenario::Steady(SteadySettings::default());
        let now_j = serde_json::to_value(&now).unwrap();
        assert_eq!(
            now_j,
            json!({ "steady": { "settle_s": 2.0, "window_revs": 40, "start": "periodic" } })
        );
        assert_eq!(
            serde_json::from_value::<Scenario>(old_j).unwrap(),
            Scenario::Steady(old)
        );
        assert_eq!(serde_json::from_value::<Scenario>(now_j).unwrap(), now);
        let ramp = serde_json::to_value(Scenario::Ramp(RampSettings::default())).unwrap();
        assert!(ramp["ramp"].get("start").is_none(), "{ramp}");
    }

    /// A user's JSON settings fill in over the scenario's defaults, as a grid's table does.
    #[test]
    fn user_json_settings_take_the_defaults_for_what_they_leave_out() {
        let s = |v| match Scenario::from_user_json(v).unwrap() {
            Scenario::Steady(s) => s,
            other => panic!("{other:?}"),
        };
        let a = s(json!({ "steady": { "window_revs": 4 } }));
        assert_eq!(
            (a.start, a.settle_s, a.window_revs),
            (Start::Periodic, 2.0, 4)
        );
        let b = s(json!({ "steady": { "start": "equilibrium", "settle_s": 4 } }));
        assert_eq!(
            (b.start, b.settle_s, b.window_revs),
            (Start::Equilibrium, 4.0, 40)
        );
        assert!(Scenario::from_user_json(json!({ "steady": { "settle": 1 } })).is_err());
        match Scenario::from_user_json(json!({ "ramp": { "hold_s": 2 } })).unwrap() {
            Scenario::Ramp(r) => assert_eq!((r.start, r.hold_s), (Start::Equilibrium, 2.0)),
            other => panic!("{other:?}"),
        }
    }

    /// The resume refusal names each setting that differs, then and now.
    #[test]
    fn changed_settings_are_named_then_and_now() {
        let old = Scenario::Steady(SteadySettings::before_orbit_default());
        let now = Scenario::Steady(SteadySettings::default());
        let t = old.changes_to(&now).unwrap();
        for want in [
            "settle_s 4.0 then, 2.0 now",
            "start \"equilibrium\" then, \"periodic\" now",
            "give start = \"equilibrium\" and settle_s = 4",
        ] {
            assert!(t.contains(want), "`{want}` in {t}");
        }
        assert!(!t.contains("window_revs"), "{t}");
        assert_eq!(now.changes_to(&now), None);
        let ramp = Scenario::Ramp(RampSettings::default());
        assert!(old
            .changes_to(&ramp)
            .unwrap()
            .contains("steady scenario, this grid gives ramp"));
    }
}

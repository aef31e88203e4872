//! The steady operating point a run starts from (docs/model.md §4, "steady"): the computed equilibrium without
//! pulsation, so that settling takes seconds rather than tens of seconds.
//!
//! At equilibrium every rotor turns at constant speed: the chain speeds follow the ratios, the tyre
//! slip balances the road load, the converter is in its steady state for the slip (docs/model.md §2.2/2.3), the
//! plate turns with the turbine hub, the damper carries `T_d0 = T_hub − τ_t`, the clutch carries the same
//! and the engine delivers `T_m = T_lu − τ_p`. With `load = torque` the grade is solved so that `T_m`
//! equals the target.

use crate::error::SetupError;
use crate::model::clutch::LockupClutch;
use crate::model::control::Law;
use crate::model::converter::SteadyConverter;
use crate::model::params::{DrivelineParams, LoadSpec};
use crate::model::periodic_start::{linear_orbit, NoOrbit, Start};
use crate::model::plant::{idx, Layout, Modes, Plant};
use crate::units::{rad_s_to_rpm, rpm_to_rad_s};

/// The equilibrium state and the quantities it was built from.
#[derive(Clone, Debug)]
pub struct Equilibrium {
    pub y: Vec<f64>,
    pub modes: Modes<f64>,
    /// sin χ of the road.
    pub grade_sin: f64,
    /// Mean engine torque T_m, N m.
    pub engine_torque: f64,
    /// Damper (and clutch) torque T_d0, N m.
    pub damper_torque: f64,
    /// Clutch command u at equilibrium.
    pub command: f64,
    /// Slip ω_p − ω_t, rad/s.
    pub slip: f64,
    pub converter: SteadyConverter,
}

impl Equilibrium {
    /// The start state for `start` on `plant` (compiled with the equilibrium's grade): the
    /// equilibrium itself, or the linear periodic orbit around it at θ = 0
    /// ([`crate::model::periodic_start`]). A periodic start that cannot be built falls back to the
    /// equilibrium and returns why.
    pub fn start_state(&self, plant: &Plant<f64>, start: Start) -> (Vec<f64>, Option<NoOrbit>) {
        match start {
            Start::Equilibrium => (self.y.clone(), None),
            Start::Periodic => match linear_orbit(plant, &self.y, &self.modes) {
                Ok(orbit) => (orbit.state_at(0.0), None),
                Err(why) => (self.y.clone(), Some(why)),
            },
        }
    }
}

/// How the load is fixed for [`equilibrium`].
#[derive(Clone, Copy, Debug)]
pub enum Load {
    EngineTorque(f64),
    Grade(f64),
}

impl Load {
    pub fn of(p: &DrivelineParams) -> Self {
        match p.operating.load {
            LoadSpec::Torque => Load::EngineTorque(p.operating.torque),
            LoadSpec::Grade => Load::Grade(p.operating.grade_sin),
        }
    }
}

/// Everything at engine speed `w_p` and slip `s` for grade `grade`, or `None` if the converter has no
/// forward steady state there.
fn balance(
    k: &Plant<f64>,
    w_p: f64,
    slip: f64,
    grade: f64,
) -> Option<(Vec<f64>, f64, f64, f64, SteadyConverter)> {
    let w_t = w_p - slip;
    let conv = k.converter.steady_state(w_p, w_t)?;
    let veh = k.vehicle.at_grade(grade);
    let ratio = k.chain.total_ratio();
    let w_rim = w_t / ratio;
    let v = veh.steady_speed(w_rim);
    let t_ss = if veh.rigid_tyres {
        veh.wheel_radius * veh.road_force(v)
    } else {
        veh.tyre_torque(w_rim, v)
    };
    // Connection torques from the rim back to the hub: T_{j−1} = T_j / i_j.
    let n = k.chain.connections.len();
    let mut t_conn = vec![0.0; n];
    t_conn[n - 1] = t_ss;
    for j in (0..n - 1).rev() {
        t_conn[j] = t_conn[j + 1] / k.chain.connections[j + 1].ratio;
    }
    let t_hub = t_conn[0] / k.chain.connections[0].ratio;
    let t_d = t_hub - conv.tau[1];
    let t_m = t_d - conv.tau[0];
    // State vector.
    let layout = Layout { connections: n };
    let mut y = vec![0.0; layout.len()];
    y[idx::THETA] = 0.0;
    y[idx::W_P] = w_p;
    y[idx::W_C] = if slip == 0.0 { w_p } else { w_t };
    y[idx::PHI] = k.damper.static_twist(t_d);
    y[idx::W_T] = w_t;
    y[idx::W_S] = conv.w_s;
    y[idx::Q] = conv.q;
    let mut w = w_t;
    for j in 0..n {
        let c = &k.chain.connections[j];
        w /= c.ratio;
        y[layout.twist(j)] = c.static_twist(t_conn[j]);
        y[layout.rotor_speed(j + 1)] = w;
    }
    y[layout.vehicle_speed()] = v;
    y[layout.w_p_filtered()] = w_p;
    y[layout.w_t_filtered()] = w_t;
    y[layout.governor_lag1()] = w_p;
    y[layout.governor_lag2()] = w_p;
    y[layout.governor_integrator()] = t_m;
    Some((y, t_m, t_d, v, conv))
}

/// Clutch command that carries `t_d` at slip `s` in the slip-mode law (docs/model.md §2.4):
/// `u = T_d0 / (T_lu,max·tanh(2·max(s, 2dV)/dV))`.
fn command_for(clutch: &LockupClutch<f64>, t_d: f64, slip: f64) -> f64 {
    t_d / clutch.slip_torque(1.0, slip, 1.0)
}

/// Bisection for the root of an increasing function on [lo, hi]. `None` (no steady state there, as
/// for a load the converter cannot carry) counts as lying above the root; `f(lo)` must exist.
fn bisect(lo: f64, hi: f64, f: impl Fn(f64) -> Option<f64>) -> Option<f64> {
    let above = |x: f64| f(x).is_none_or(|v| v >= 0.0);
    if above(lo) || !above(hi) {
        return None;
    }
    let (lo, hi) = crate::model::solve::bisect(lo, hi, |x| !above(x));
    // Return the side that has a steady state.
    Some(if f(hi).is_some() { hi } else { lo })
}

/// The equilibrium of the compiled `plant` at mean engine speed `speed_rpm` under `load`. The
/// plant's own components are used (nothing is compiled twice); its road grade is ignored, since
/// the equilibrium chooses it (or takes it from `load`). `p` supplies the full-load curve in rpm.
pub fn equilibrium(
    plant: &Plant<f64>,
    p: &DrivelineParams,
    speed_rpm: f64,
    load: Load,
) -> Result<Equilibrium, SetupError> {
    let k = plant;
    let w_p = rpm_to_rad_s(speed_rpm);
    let where_ = format!("{speed_rpm} rpm");

    // The slip at equilibrium for a given grade: set by the controller, or (fixed command) by the
    // balance of friction + turbine torque against the load.
    let slip_for = |grade: f64| -> Option<f64> {
        match k.controller.law {
            Law::Locked => Some(0.0),
            // A table's setpoint at the start speed (the governor's lags start at ω_p). A 2-D map
            // also reads the mean torque, which the balance at that slip sets: the fixed point
            // s = s_req(ω_p, T_m(s)), by iteration (T_m moves by well under 1 N m per rpm of slip,
            // so a few rounds settle it to rounding).
            Law::RpmError | Law::NormalisedError => {
                let mut s = rpm_to_rad_s(k.controller.setpoint_rpm(w_p, 0.0));
                if k.controller.table.as_ref().is_some_and(|t| t.is_2d()) {
                    for _ in 0..20 {
                        let (_, t_m, ..) = balance(k, w_p, s, grade)?;
                        let next = rpm_to_rad_s(k.controller.setpoint_rpm(w_p, t_m));
                        let done = (next - s).abs() <= 1e-12 * (1.0 + s.abs());
                        s = next;
                        if done {
                            break;
                        }
                    }
                }
                Some(s)
            }
            Law::Fixed => {
                let u = k.controller.command;
                let (_, _, t_d_locked, _, _) = balance(k, w_p, 0.0, grade)?;
                if t_d_locked.abs() <= u * k.clutch.capacity {
                    return Some(0.0);
                }
                // Friction at slip s plus what the converter carries must equal the hub load.
                // From 1e-4 rad/s (0.001 rpm): below it the converter's head is lost in rounding.
                bisect(1e-4, w_p * 0.999, |s| {
                    let (_, _, t_d, _, _) = balance(k, w_p, s, grade)?;
                    Some(k.clutch.slip_torque(u, s, 1.0) - t_d)
                })
            }
        }
    };
    let solve_at = |grade: f64| -> Option<(Vec<f64>, f64, f64, f64, SteadyConverter, f64)> {
        let s = slip_for(grade)?;
        let (y, t_m, t_d, v, conv) = balance(k, w_p, s, grade)?;
        Some((y, t_m, t_d, v, conv, s))
    };
    let grade = match load {
        Load::Grade(g) => g,
        Load::EngineTorque(target) => {
            // The lowest grade with a forward steady state below the target brackets the root (an open
            // converter has none for a negative load).
            let f = |g: f64| solve_at(g).map(|r| r.1 - target);
            let lo = (0..=18)
                .map(|k| -0.45 + 0.05 * k as f64)
                .find(|&g| f(g).is_some_and(|v| v < 0.0));
            lo.and_then(|lo| bisect(lo, 0.45, f)).ok_or_else(|| {
            SetupError::NoEquilibrium(format!(
                "no road grade in (−0.45, 0.45) gives a mean engine torque of {target} N m at {where_}"
            ))
            })?
        }
    };
    let (mut y, t_m, t_d, _v, conv, slip) = solve_at(grade).ok_or_else(|| {
        SetupError::NoEquilibrium(format!(
            "the converter has no forward steady state at {where_} (grade {grade})"
        ))
    })?;
    if let Load::EngineTorque(target) = load {
        if (t_m - target).abs() > 1e-6 * target.abs().max(1.0) {
            return Err(SetupError::NoEquilibrium(format!(
                "no road grade gives a mean engine torque of {target} N m at {where_} (closest: {t_m:.2} N m)"
            )));
        }
    }
    let t_wot = p.wot_torque_at(speed_rpm);
    if t_m > t_wot + 1e-9 || t_m < 0.0 {
        return Err(SetupError::NoEquilibrium(format!(
            "the load needs a mean engine torque of {t_m:.1} N m at {where_}, outside [0, {t_wot:.1}] (full load)"
        )));
    }
    let stick = slip == 0.0 && !k.clutch.bare_tanh;
    let command = match k.controller.law {
        Law::Locked => 1.0,
        Law::Fixed => k.controller.command,
        _ => command_for(&k.clutch, t_d, slip),
    };
    if stick && t_d.abs() > command * k.clutch.capacity {
        return Err(SetupError::NoEquilibrium(format!(
            "the damper torque {t_d:.1} N m at {where_} exceeds the clutch capacity {:.1} N m",
            command * k.clutch.capacity
        )));
    }
    if !stick && !(0.0..=1.0).contains(&command) {
        return Err(SetupError::NoEquilibrium(format!(
            "holding {:.1} rpm slip at {where_} needs clutch command {command:.3}, outside [0, 1]",
            rad_s_to_rpm(slip)
        )));
    }
    // Integrator: u(0) carries T_d0 (docs/model.md §3): x_I(0) = u_0 − k_ff T_m0/T_lu,max.
    let layout = Layout {
        connections: k.chain.connections.len(),
    };
    if matches!(k.controller.law, Law::RpmError | Law::NormalisedError) {
        y[layout.slip_integrator()] = command - k.controller.k_ff * t_m * k.controller.inv_capacity;
    }
    Ok(Equilibrium {
        y,
        modes: Modes {
            stick,
            slip_dir: 1.0,
            stator_free: conv.stator_free,
        },
        grade_sin: grade,
        engine_torque: t_m,
        damper_torque: t_d,
        command,
        slip,
        converter: conv,
    })
}

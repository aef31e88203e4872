//! The CPU reference integrator: every instance on its own thread-pool task (rayon), the same fixed
//! step for all (lockstep in time), in f64 — or in f32 to mirror the device's precision.

use rayon::prelude::*;

use crate::integrate::events::{locate_event, EVENT_MIN_FRACTION, MAX_EVENTS_PER_STEP};
use crate::integrate::settle::SettleDetector;
use crate::integrate::tableau::{crossing_fraction, rk4_combine, rk4_stages, Rk4Work, RK4_B};
use crate::metrics::{
    ig, integrand_count, stage_integrands, InstanceResult, InstanceStatus, RevolutionSums,
    Settling, WindowSums,
};
use crate::model::plant::{idx, ModeEvent, Modes, Plant};
use crate::real::Real;
use crate::scenario::{Instance, Schedule};

use crate::units::{rad_s_to_rpm, FOUR_PI, TWO_PI};

/// Integrates all instances with step `dt_s` in precision `T`, in parallel.
pub fn run_all<T: Real>(instances: &[Instance], dt_s: f64) -> Vec<InstanceResult> {
    instances
        .par_iter()
        .map(|inst| {
            // A panic inside one instance is a bug; it becomes that instance's outcome (with the
            // message) and the others run on.
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                run_instance::<T>(inst, dt_s, |_| {})
            }))
            .unwrap_or_else(|payload| InstanceResult {
                status: InstanceStatus::Infeasible {
                    reason: crate::error::internal_error(&crate::error::panic_message(&*payload)),
                },
                windows: vec![],
                steps: 0,
                settle: None,
            });
            super::INSTANCES_DONE.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            r
        })
        .collect()
}

/// The state of one instance between iterations (what the device keeps per invocation).
pub struct Integration<T> {
    pub plant: Plant<T>,
    pub y: Vec<T>,
    pub modes: Modes<T>,
    pub work: Rk4Work<T>,
    /// Steps of the grid completed.
    pub step: u64,
    pub dt: T,
    /// Fraction of the current grid step already integrated (> 0 after a sub-step to an event).
    pub frac: T,
    /// Fraction of dt the next sub-step takes to reach a located event (0: the rest of the step).
    pub sub: T,
    /// The event the pending sub-step ends at, then the switch the next sub-step starts with.
    pub pending: Option<ModeEvent>,
    pub at: Option<ModeEvent>,
    /// Events located in the current grid step.
    pub located: u32,
    /// Length of the last sub-step taken, s.
    pub h: T,
    /// Energy removed by mode switches so far, J.
    pub switch_loss: f64,
}

impl<T: Real> Integration<T> {
    pub fn new(inst: &Instance, dt_s: f64) -> Self {
        let plant: Plant<T> = inst.plant.cast();
        let y: Vec<T> = inst.y0.iter().map(|&v| T::c(v)).collect();
        let n = y.len();
        Self {
            plant,
            y,
            modes: Modes {
                stick: inst.modes0.stick,
                slip_dir: T::c(inst.modes0.slip_dir),
                stator_free: inst.modes0.stator_free,
            },
            work: Rk4Work::new(n),
            step: 0,
            dt: T::c(dt_s),
            frac: T::zero(),
            sub: T::zero(),
            pending: None,
            at: None,
            located: 0,
            h: T::zero(),
            switch_loss: 0.0,
        }
    }

    /// Time at the current (sub-)step start, s (from the step count, so f32 time does not drift).
    pub fn time(&self) -> T {
        T::c(self.step as f64) * self.dt + self.frac * self.dt
    }

    /// Whether the next iteration starts a grid step afresh (no event located in it yet): the
    /// occupancy counts are taken there.
    pub fn at_fresh_step(&self) -> bool {
        self.frac == T::zero() && self.located == 0
    }

    /// One iteration of the step loop (docs/model.md §7): mode switches at the start, the four RK4
    /// stages with the RK4-weighted integrands `Σ_s b_s g_s` in `weighted`, then either the state
    /// update — returning the sub-step's length h (s): the rest of the grid step, or up to a
    /// located event — or, when a mode switch or a revolution boundary lies within the sub-step
    /// (`events::locate_event`), no update (`None`): the next iteration steps to the event.
    #[inline]
    pub fn step(&mut self, weighted: &mut [T; ig::COUNT]) -> Option<T> {
        let t = self.time();
        let fraction = if self.sub > T::zero() {
            self.sub
        } else {
            T::one() - self.frac
        };
        let h = fraction * self.dt;
        let at = self.at.take();
        // A sub-step that starts on a located revolution boundary does not look for it again (in
        // f32, θ may come back a rounding short of 2π).
        let revolutions = at != Some(ModeEvent::Revolution);
        let (aux1, loss) =
            self.plant
                .begin_step(t, &mut self.y, &mut self.modes, &mut self.work.k1, at);
        self.switch_loss += loss.f64();
        let mut g = [T::zero(); ig::COUNT];
        stage_integrands(&self.plant, &self.y, &aux1, &mut g);
        let b0 = T::c(RK4_B[0]);
        let n_ig = integrand_count(&self.plant.orders);
        for k in 0..n_ig {
            weighted[k] = b0 * g[k];
        }
        let plant = &self.plant;
        let modes = self.modes;
        let mut aux4 = aux1;
        rk4_stages(t, h, &self.y, &mut self.work, |s, ts, ys, ks| {
            let aux = plant.rhs(ts, ys, &modes, ks);
            let mut g = [T::zero(); ig::COUNT];
            stage_integrands(plant, ys, &aux, &mut g);
            let b = T::c(RK4_B[s]);
            for k in 0..n_ig {
                weighted[k] += b * g[k];
            }
            aux4 = aux;
        });
        if self.sub == T::zero() && self.located < MAX_EVENTS_PER_STEP {
            if let Some((event, sigma)) = locate_event(
                plant,
                &self.y,
                &modes,
                h,
                &self.work,
                &aux1,
                &aux4,
                revolutions,
            ) {
                self.located += 1;
                if sigma < T::c(EVENT_MIN_FRACTION) {
                    self.at = Some(event);
                } else {
                    self.sub = sigma * fraction;
                    self.pending = Some(event);
                }
                return None;
            }
        }
        let theta0 = self.y[idx::THETA];
        rk4_combine(h, &mut self.y, &mut self.work);
        if self.modes.stick {
            self.y[idx::W_C] = self.y[idx::W_P];
        }
        // A sub-step to a located revolution boundary ends on it: θ is set to the boundary (2π or
        // 4π), from which the RK4 update differs by rounding only. Left a rounding short, the
        // boundary would close in the next sub-step instead, at the time of the grid step's end,
        // and whether a revolution closes before or after a time limit (settle_s) would depend on
        // that rounding: the device and this mirror disagreed by a whole revolution
        // (results/2026-12-24-order3).
        if self.sub > T::zero() && self.pending == Some(ModeEvent::Revolution) {
            self.y[idx::THETA] = T::c(if half_cycle(theta0) { FOUR_PI } else { TWO_PI });
        }
        if self.y[idx::THETA] >= T::c(FOUR_PI) {
            self.y[idx::THETA] -= T::c(FOUR_PI);
        }
        if self.sub > T::zero() {
            self.frac += self.sub;
            self.sub = T::zero();
            self.at = self.pending.take();
        } else {
            self.frac = T::zero();
            self.step += 1;
            self.located = 0;
        }
        self.h = h;
        Some(h)
    }

    /// Where within the sub-step just taken state component `i`, `q0` at its start, reached
    /// `target` (fraction σ of the sub-step; [`crossing_fraction`] on its own stages).
    pub fn crossing_in_step(&self, i: usize, q0: T, target: T) -> T {
        let w = &self.work;
        crossing_fraction(q0, target, self.h, [w.k1[i], w.k2[i], w.k3[i], w.k4[i]])
    }

    pub fn is_finite(&self) -> bool {
        self.y.iter().all(|v| v.is_finite())
    }
}
/// Which half of the 4π cycle θ is in: a change marks a revolution boundary.
#[inline(always)]
fn half_cycle<T: Real>(theta: T) -> bool {
    theta >= T::c(TWO_PI)
}

/// Runs one instance to the end of its schedule. `observe` sees the integration at every point of
/// the step grid (used by traces; a no-op otherwise).
pub fn run_instance<T: Real>(
    inst: &Instance,
    dt_s: f64,
    mut observe: impl FnMut(&Integration<T>),
) -> InstanceResult {
    let mut it = Integration::<T>::new(inst, dt_s);
    let n_windows = inst.schedule.window_count();
    let mut windows: Vec<WindowSums<T>> = vec![WindowSums::default(); n_windows];
    let mut rev = RevolutionSums::<T>::default();
    let slip_req = T::c(inst.plant.controller.slip_req_rpm);
    // A table-driven setpoint varies: the per-revolution error is taken against its mean over the
    // revolution (∫s_req dt / ∫dt, left-point rule; s_req follows the slow mean speed), and a
    // window reports the time-weighted mean setpoint.
    let table = inst.plant.controller.has_table();
    let mut rev_setpoint_dt = T::zero();
    let mut window_setpoint = vec![(0.0f64, 0.0f64); n_windows];
    let max_steps = inst.schedule.max_steps(dt_s);
    let mut measuring = false;
    let mut detector = SettleDetector::<T>::default();
    let mut settle: Option<Settling> = None;
    let mut weighted = [T::zero(); ig::COUNT];
    let status = loop {
        if it.step >= max_steps {
            break match inst.schedule {
                Schedule::Ramp { .. } | Schedule::TipIn { .. } => InstanceStatus::Completed,
                Schedule::Steady { .. } => InstanceStatus::StepLimit {
                    t_s: it.time().f64(),
                },
            };
        }
        if it.at_fresh_step() {
            rev.counts.record(&it.plant, it.time(), &it.y, &it.modes);
        }
        let theta0 = it.y[idx::THETA];
        let before = half_cycle(theta0);
        // The setpoint at the step start (left-point rule), split with the step at a boundary.
        let setpoint_now = if table {
            it.plant.setpoint_rpm(it.time(), &it.y)
        } else {
            T::zero()
        };
        let Some(h) = it.step(&mut weighted) else {
            continue;
        };
        if it.frac == T::zero() {
            observe(&it);
        }
        if !it.is_finite() {
            break InstanceStatus::NonFinite {
                t_s: it.step as f64 * dt_s,
            };
        }
        rev_setpoint_dt += setpoint_now * h;
        if half_cycle(it.y[idx::THETA]) == before {
            rev.add_step(h, &weighted);
            continue;
        }
        // A revolution ended within this sub-step, where θ reached the next multiple of 2π: the
        // sub-step's contributions are split there (σ of each to the ending revolution, the rest to
        // the next; docs/model.md §5). A boundary is located (`events::locate_event`), so the
        // sub-step ends on it and σ is 1 or 0 within rounding; a proportional split of a whole
        // step (first order in its quadrature) is left only where a step already located
        // MAX_EVENTS_PER_STEP events or the boundary lies within EVENT_MIN_FRACTION of its ends.
        // A sub-step that ended on a located boundary (`it.at`, θ set onto it) belongs whole to
        // the ending revolution.
        let target = T::c(if before { FOUR_PI } else { TWO_PI });
        let sigma = if it.at == Some(ModeEvent::Revolution) {
            T::one()
        } else {
            it.crossing_in_step(idx::THETA, theta0, target)
        };
        let rest = T::one() - sigma;
        rev.add_step(sigma * h, &weighted);
        rev_setpoint_dt -= rest * setpoint_now * h;
        let rev_time = rev.sums[ig::TIME];
        let setpoint = if table {
            rev_setpoint_dt / rev_time
        } else {
            slip_req
        };
        let mut close = |k: usize, windows: &mut [WindowSums<T>]| {
            windows[k].add_revolution(&rev, setpoint);
            window_setpoint[k].0 += (setpoint * rev_time).f64();
            window_setpoint[k].1 += rev_time.f64();
        };
        match &inst.schedule {
            Schedule::Steady {
                settle_s,
                revolutions,
                adaptive,
                ..
            } => {
                if measuring {
                    close(0, &mut windows);
                    if windows[0].revolutions >= *revolutions {
                        break InstanceStatus::Completed;
                    }
                } else {
                    // Fixed: the first boundary after settle_s. Adaptive: the first boundary where
                    // the detector says settled, settle_s the bound (integrate::settle).
                    let settled = adaptive.map(|c| detector.revolution(&c, &rev));
                    if settled == Some(true) || it.time().f64() >= *settle_s {
                        measuring = true;
                        settle = Some(Settling {
                            time_s: (it.time() - rest * h).f64(),
                            settled,
                            steps: it.step + u64::from(it.frac > T::zero()),
                        });
                    }
                }
            }
            Schedule::Ramp { .. } => {
                let n_rpm = rad_s_to_rpm(rev.mean_speed().f64());
                if let Some(k) = inst.schedule.window_of(n_rpm) {
                    close(k, &mut windows);
                }
            }
            Schedule::TipIn { .. } => {
                let end = (it.time() - rest * h).f64();
                if let Some(k) = inst.schedule.tip_in_window(end - rev_time.f64(), end) {
                    close(k, &mut windows);
                }
            }
        }
        rev = RevolutionSums::default();
        rev.add_step(rest * h, &weighted);
        rev_setpoint_dt = rest * setpoint_now * h;
    };
    let alpha_ref = inst.plant.alpha_ref;
    InstanceResult {
        status,
        windows: windows
            .iter()
            .zip(&window_setpoint)
            .map(|(w, &(s_dt, time))| {
                let setpoint = if table && time > 0.0 {
                    s_dt / time
                } else {
                    inst.plant.controller.slip_req_rpm
                };
                w.finish(setpoint, alpha_ref, &inst.plant.orders)
            })
            .collect(),
        steps: it.step + u64::from(it.frac > T::zero()),
        settle,
    }
}

#[cfg(test)]
mod panic_tests {
    use super::*;
    use crate::model::params::DrivelineParams;
    use crate::scenario::{Scenario, SteadySettings};

    /// A panic inside one instance (here a start state of the wrong length, which no prepared
    /// instance has) is that instance's outcome with the message; its neighbours run on.
    #[test]
    fn a_panic_inside_one_instance_is_its_status_and_spares_its_neighbours() {
        let settings = SteadySettings {
            settle_s: 0.05,
            window_revs: 1,
            ..Default::default()
        };
        let good = Instance::prepare(&DrivelineParams::default(), &Scenario::Steady(settings))
            .expect("the defaults prepare");
        let mut broken = good.clone();
        broken.y0.truncate(1);
        let r = run_all::<f64>(&[good.clone(), broken, good], 1e-4);
        assert_eq!(r[0].status, InstanceStatus::Completed);
        assert_eq!(r[2].status, InstanceStatus::Completed);
        match &r[1].status {
            InstanceStatus::Infeasible { reason } => {
                assert!(reason.starts_with("internal error"), "{reason}")
            }
            s => panic!("expected the panic as the status, got {s:?}"),
        }
    }

    /// Adaptive settling that never settles (zero tolerances) measures from the first boundary after
    /// the `settle_s` bound, exactly as the fixed settle does, and says it did not settle; with the
    /// default criteria the default instance settles well before 4 s, and its metrics stay within
    /// the accuracy targets of issue 16 (ΔF ≤ 1e-4, ΔN ≤ 0.5 %, 0.05 dB, 0.05 rpm) of the fixed 4 s.
    /// Measured on the settings it was written for, 4 s from the unpulsed equilibrium (the steady
    /// defaults before the start on the periodic orbit), where settling has the most to do.
    #[test]
    fn adaptive_settling_is_bounded_by_settle_s_and_flagged_when_unsettled() {
        use crate::scenario::AdaptiveSettle;
        let prepare = |adaptive| {
            let s = SteadySettings {
                adaptive,
                ..SteadySettings::before_orbit_default()
            };
            Instance::prepare(&DrivelineParams::default(), &Scenario::Steady(s)).unwrap()
        };
        let never = AdaptiveSettle {
            tol_rpm: 0.0,
            tol_u: 0.0,
            tol_rel: 0.0,
            ..Default::default()
        };
        let r = run_all::<f64>(
            &[
                prepare(None),
                prepare(Some(never)),
                prepare(Some(AdaptiveSettle::default())),
            ],
            1e-4,
        );
        let (fixed, unsettled, adaptive) = (&r[0], &r[1], &r[2]);
        let f = fixed.settle.expect("fixed measures");
        assert_eq!(f.settled, None);
        assert!(f.time_s >= 4.0 && f.time_s < 4.05, "{f:?}");
        assert_eq!(unsettled.windows, fixed.windows);
        assert_eq!(unsettled.steps, fixed.steps);
        assert_eq!(unsettled.settle.unwrap().time_s, f.time_s);
        assert_eq!(unsettled.settle.unwrap().settled, Some(false));
        let a = adaptive.settle.unwrap();
        assert_eq!(a.settled, Some(true));
        assert!(a.time_s < f.time_s, "{a:?}");
        assert!(adaptive.steps < fixed.steps);
        let (x, y) = (
            fixed.windows[0].as_ref().unwrap(),
            adaptive.windows[0].as_ref().unwrap(),
        );
        assert!((x.fuel_index - y.fuel_index).abs() <= 1e-4);
        assert!((x.nvh_index / y.nvh_index - 1.0).abs() <= 5e-3);
        assert!((x.level_diff_db - y.level_diff_db).abs() <= 0.05);
        assert!((x.slip_mean_rpm - y.slip_mean_rpm).abs() <= 0.05);
    }
}

//! Mode switches located within the step (docs/model.md §7).
//!
//! A switch checked only at step boundaries is made up to a step late: a slipping clutch whose slip
//! crossed zero merges plate and engine rotor one part-step after the speeds met, which makes F first
//! order in dt. After a step's four stages, and before its state update, [`locate_event`] looks for
//! the earliest switch within the step from what the stages already hold (no extra right-hand
//! side): the clutch slip and the stator speed, linear in the state, by RK4's continuous extension
//! ([`crossing_fraction`]); the stuck joint's torque margin and the locked stator's reaction,
//! algebraic, by linear interpolation between the first and last stages. If one lies inside the step,
//! the step is not taken: the integrator steps to the event (a sub-step of σ·h from the same start),
//! makes that switch there (`Plant::begin_step`'s `at`), and finishes the step from the event, so
//! that the instances stay in lockstep on the step grid. Mirrored in `shaders/step.wgsl`
//! (`locate_event`, the sub-steps of the step loop).
//!
//! A revolution boundary (θ reaching the next multiple of 2π) is located the same way, with no
//! switch to make: the sub-step ends on it, so that the revolution's integrals end there by the
//! step's own fourth-order quadrature. Split inside the step in proportion to time instead, each of
//! a window's two end steps kept an O(h²·ġ) error of its integrals, and F converged at order ≈ 2
//! only (results/2026-12-24-order3).
//!
//! Backlash and end-stop contacts are kinks of the right-hand side, not modes: the torque is
//! continuous across them (the end-stop's contact damping starts at 0), and a step across a kink
//! keeps a local error O(h³), so they need no location for F to converge at order ≥ 2 (the backlash
//! contact's damping torque `c·δ̇` does jump; with the default side shafts the contact stays closed).

use crate::integrate::tableau::{crossing_fraction, dense_value, Rk4Work};
use crate::model::plant::{idx, Aux, ModeEvent, Modes, Plant};
use crate::real::Real;
use crate::units::{FOUR_PI, TWO_PI};

/// An event located within this fraction of a sub-step's start is switched at the start (a
/// sub-step that short carries nothing but rounding); one within it of the end is left to the
/// boundary, where `Plant::begin_step` finds it by its sign test.
pub const EVENT_MIN_FRACTION: f64 = 1e-6;

/// Events located per step at most (revolution boundaries included); further switches in the same
/// step are made at sub-step boundaries, and a further boundary is split in proportion to time, as
/// without location (a chattering contact cannot stall the step loop).
pub const MAX_EVENTS_PER_STEP: u32 = 2;

/// The earliest mode switch within a sub-step of length `h` from `y` in modes `m`, and its fraction
/// σ of the sub-step: `work` holds the stage derivatives, `a1` and `a4` the first and last stages'
/// algebraic quantities. In the order of the checks (ties go to the first):
/// 1. a slipping clutch (positive command) whose directed slip `d·(ω_p − ω_c)` reaches 0;
/// 2. a free stator whose speed ω_s reaches 0;
/// 3. a stuck clutch whose margin `|T_req| − u·T_lu,max` reaches 0;
/// 4. a locked stator whose reaction `ρS_s Q̇ − τ_s` reaches 0;
/// 5. with `revolutions`, the crank angle θ ∈ [0, 4π) reaching the next multiple of 2π (2π or 4π),
///    if at least [`EVENT_MIN_FRACTION`] into the sub-step (one that close to the start is the
///    boundary just located, come back within rounding; its sliver is split in proportion to
///    time).
#[allow(clippy::too_many_arguments)]
pub fn locate_event<T: Real>(
    plant: &Plant<T>,
    y: &[T],
    m: &Modes<T>,
    h: T,
    work: &Rk4Work<T>,
    a1: &Aux<T>,
    a4: &Aux<T>,
    revolutions: bool,
) -> Option<(ModeEvent, T)> {
    let zero = T::zero();
    let rates = |i: usize| [work.k1[i], work.k2[i], work.k3[i], work.k4[i]];
    let mut best: Option<(ModeEvent, T)> = None;
    let mut take = |e: ModeEvent, sigma: T| {
        if best.is_none_or(|(_, b)| sigma < b) {
            best = Some((e, sigma));
        }
    };
    if !plant.clutch.bare_tanh && !m.stick && a4.u > zero {
        let d = m.slip_dir;
        let (rp, rc) = (rates(idx::W_P), rates(idx::W_C));
        let r = [0, 1, 2, 3].map(|s| d * (rp[s] - rc[s]));
        let s0 = d * (y[idx::W_P] - y[idx::W_C]);
        if s0 > zero && dense_value(s0, h, r, T::one()) <= zero {
            take(ModeEvent::Engage, crossing_fraction(s0, zero, h, r));
        }
    }
    if m.stator_free {
        let (w0, r) = (y[idx::W_S], rates(idx::W_S));
        if w0 > zero && dense_value(w0, h, r, T::one()) <= zero {
            take(ModeEvent::StatorLock, crossing_fraction(w0, zero, h, r));
        }
    }
    if m.stick {
        let cap = plant.clutch.capacity;
        let g0 = a1.t_lu.abs() - a1.u * cap;
        let g4 = a4.t_lu.abs() - a4.u * cap;
        if g0 <= zero && g4 > zero {
            take(ModeEvent::Breakaway, g0 / (g0 - g4));
        }
    }
    if !m.stator_free {
        let (r0, r4) = (a1.stator_reaction, a4.stator_reaction);
        if r0 >= zero && r4 < zero {
            take(ModeEvent::StatorFree, r0 / (r0 - r4));
        }
    }
    if revolutions {
        let (th0, r) = (y[idx::THETA], rates(idx::THETA));
        let target = T::c(if th0 >= T::c(TWO_PI) { FOUR_PI } else { TWO_PI });
        if dense_value(th0, h, r, T::one()) >= target {
            let sigma = crossing_fraction(th0, target, h, r);
            if sigma >= T::c(EVENT_MIN_FRACTION) {
                take(ModeEvent::Revolution, sigma);
            }
        }
    }
    best.filter(|&(_, sigma)| sigma < T::one() - T::c(EVENT_MIN_FRACTION))
}

//! A start on the periodic orbit (docs/model.md §4, "Start on the periodic orbit"): the equilibrium
//! plus the linear periodic response to the combustion pulses, so that the pulses do not excite the
//! driveline's modes (the 7.7 Hz shuffle decays at ≈ 1 s⁻¹) when the run begins.
//!
//! **Linearisation.** Around the unpulsed equilibrium `x₀` (same modes: clutch stuck or slipping,
//! stator locked or free) the plant is `ẋ = f(θ, x)`. Split `f = f̄(x) + F(θ, x)` into the
//! pulse-free RHS `f̄` (the plant with `a_k = 0`, `J_osc = 0`) and the pulse `F`, whose mean over θ
//! is zero. To first order in the deviation `δx = x − x₀`:
//!
//! `δẋ = A δx + F(θ, x₀)`,  `A = ∂f̄/∂x (x₀)`
//!
//! (the pulse's own dependence on x, `∂F/∂x·δx`, is a product of two first-order terms and is left
//! out). `A` includes the controller's filters and integrator, the governor's lags and integrator
//! and the vehicle: every state but the crank angle θ, on which `f̄` does not depend.
//!
//! **Harmonics.** `F(θ, x₀)` is sampled at [`SAMPLES`] crank angles over the engine cycle (4π) and
//! its Fourier coefficients `F̂_p = (1/N) Σ_n F(θ_n) e^{−jpθ_n}` taken at the orders p = ½, 1, …,
//! [`MAX_ORDER`]. With the crank at the mean speed ω₀ (θ = ω₀t), order p has angular frequency pω₀
//! and its periodic response solves
//!
//! `(j p ω₀ I − A) X̂_p = F̂_p`
//!
//! (complex LU), giving `δx(θ) = 2 Re Σ_p X̂_p e^{jpθ}`. Orders whose forcing is below
//! [`NEGLIGIBLE`] of the largest are skipped (the I4's pulse has only orders 2, 4 and 6).
//!
//! **What each state gets.** `x(θ₀) = x₀ + δx(θ₀)` for every state but:
//! - θ itself: it stays θ₀. It is the orbit's phase; its own ripple `∫δω_p` would shift the state's
//!   phase by a first-order amount, a second-order change of the other states;
//! - a stuck clutch's plate speed: set to ω_p (the stuck mode ties them; the RHS rows agree);
//! - a locked stator's speed: kept at 0.
//!
//! The integrators (controller x_I, governor x_g) and the filters get their harmonic ripple like any
//! state; no harmonic has a mean (p > 0), so every state's mean over the cycle, integrators included,
//! is the equilibrium's. The orbit's second-order mean shifts (rectified by the nonlinear laws) are
//! not in the start: they are what is left to settle.
//!
//! **Fallback.** If `A` is not finite, a harmonic's matrix is singular, or the response is
//! absurd (a speed ripple above [`MAX_SPEED_RIPPLE`] of ω₀, where the linearisation means nothing,
//! as at a resonance), [`linear_orbit`] returns why and the run starts at the equilibrium.

use nalgebra::{Complex, DMatrix, DVector};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::model::plant::{idx, Modes, Plant};
use crate::units::FOUR_PI;

/// Where a driveline scenario starts (`[sweep.steady] start`, `[sweep.ramp] start`). Each
/// scenario has its own default (`scenario::SteadySettings::DEFAULT_START`: the orbit; the ramp:
/// the equilibrium); in serialised settings an absent `start` is [`Start::when_absent`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Start {
    /// The unpulsed equilibrium (docs/model.md §4 "Starting equilibrium").
    Equilibrium,
    /// The equilibrium plus the linear periodic response to the pulses ([`linear_orbit`]).
    Periodic,
}

impl Start {
    /// Whether this is the equilibrium, the start left out of serialised settings (so the instance
    /// ids of equilibrium runs are those they had before the orbit start existed).
    pub fn is_equilibrium(&self) -> bool {
        *self == Start::Equilibrium
    }

    /// What serialised settings without `start` mean: the equilibrium (see [`Start::is_equilibrium`]).
    pub fn when_absent() -> Start {
        Start::Equilibrium
    }
}

/// Samples of the pulse over the engine cycle (4π): orders below `SAMPLES/4` = 16 are resolved
/// without aliasing; the pulse has none above 6.
pub const SAMPLES: usize = 64;
/// Highest engine order solved for (orders ½, 1, …, 8).
pub const MAX_ORDER: f64 = 8.0;
/// An order whose forcing is below this fraction of the largest order's is skipped (what is left
/// is rounding: the I4's odd and half orders are exactly zero).
pub const NEGLIGIBLE: f64 = 1e-9;
/// Largest speed ripple (engine, plate, turbine) accepted, as a fraction of the mean engine speed.
/// At 1250 rpm, 150 N m the default driveline's engine ripple is ≈ ±5 % (orders 2, 4, 6: 29, 6.5
/// and 1.5 rpm); 20 % means a resonance or a linearisation far outside its range.
pub const MAX_SPEED_RIPPLE: f64 = 0.2;

/// Why no linear orbit was built (the run then starts at the equilibrium).
#[derive(Clone, Debug, Error, PartialEq)]
pub enum NoOrbit {
    #[error("the linearised driveline is not finite at the equilibrium")]
    NonFinite,
    #[error(
        "the linearised driveline is singular at engine order {order} (jpω₀ is an eigenvalue)"
    )]
    Singular { order: f64 },
    #[error("the linear response resonates: a speed ripple of {ripple:.3} × ω₀ (above {MAX_SPEED_RIPPLE})")]
    Resonant { ripple: f64 },
}

/// One engine order's periodic response.
#[derive(Clone, Debug)]
pub struct Harmonic {
    /// Engine order p (per crank revolution).
    pub order: f64,
    /// X̂_p for every state (θ's entry 0).
    pub x: Vec<Complex<f64>>,
}

/// The linear periodic orbit around an equilibrium.
#[derive(Clone, Debug)]
pub struct LinearOrbit {
    pub x0: Vec<f64>,
    pub modes: Modes<f64>,
    pub harmonics: Vec<Harmonic>,
}

impl LinearOrbit {
    /// The state on the orbit at crank angle `theta` (rad): `x₀ + 2 Re Σ_p X̂_p e^{jpθ}`, θ itself
    /// `theta`, a stuck plate at ω_p, a locked stator at 0 (see the module's documentation).
    pub fn state_at(&self, theta: f64) -> Vec<f64> {
        let mut y = self.x0.clone();
        for h in &self.harmonics {
            let e = Complex::from_polar(1.0, h.order * theta);
            for (yi, xi) in y.iter_mut().zip(&h.x) {
                *yi += 2.0 * (xi * e).re;
            }
        }
        y[idx::THETA] = theta;
        if self.modes.stick {
            y[idx::W_C] = y[idx::W_P];
        }
        if !self.modes.stator_free {
            y[idx::W_S] = self.x0[idx::W_S];
        }
        y
    }

    /// Peak-to-mean amplitude bound `2 Σ_p |X̂_p,i|` of state `i`.
    pub fn ripple_bound(&self, i: usize) -> f64 {
        self.harmonics.iter().map(|h| 2.0 * h.x[i].norm()).sum()
    }
}

/// The Jacobian ∂f/∂y of the driveline at `y0` (time 0) for fixed modes, by central differences.
/// Step `h_j = 1e-6·max(|y_j|, 1e-3)`: the truncation error O(h²) ≈ 1e-12 and the rounding error
/// O(ε/h) ≈ 2e-10 (relative) are both far below what the start or the step rule need.
pub fn jacobian(plant: &Plant<f64>, y0: &[f64], modes: &Modes<f64>) -> DMatrix<f64> {
    let n = y0.len();
    let mut jac = DMatrix::<f64>::zeros(n, n);
    let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
    let mut y = y0.to_vec();
    for j in 0..n {
        let h = 1e-6 * y0[j].abs().max(1e-3);
        y[j] = y0[j] + h;
        plant.rhs(0.0, &y, modes, &mut fp);
        y[j] = y0[j] - h;
        plant.rhs(0.0, &y, modes, &mut fm);
        y[j] = y0[j];
        for i in 0..n {
            jac[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    jac
}

/// The linear periodic orbit of `plant` around its equilibrium `x0` in `modes` (see the module's
/// documentation for the equations and what each state gets).
pub fn linear_orbit(
    plant: &Plant<f64>,
    x0: &[f64],
    modes: &Modes<f64>,
) -> Result<LinearOrbit, NoOrbit> {
    let n = x0.len();
    let w0 = x0[idx::W_P];
    let mut unpulsed = plant.clone();
    unpulsed.engine.amplitude = [0.0; 3];
    unpulsed.engine.oscillating_inertia = 0.0;
    let a = jacobian(&unpulsed, x0, modes);
    if a.iter().any(|v| !v.is_finite()) {
        return Err(NoOrbit::NonFinite);
    }
    // The pulse F(θ, x₀) = f(θ, x₀) − f̄(x₀) at the samples.
    let mut mean = vec![0.0; n];
    unpulsed.rhs(0.0, x0, modes, &mut mean);
    let mut y = x0.to_vec();
    let mut f = vec![0.0; n];
    let pulse: Vec<Vec<f64>> = (0..SAMPLES)
        .map(|s| {
            y[idx::THETA] = FOUR_PI * s as f64 / SAMPLES as f64;
            plant.rhs(0.0, &y, modes, &mut f);
            f.iter().zip(&mean).map(|(a, b)| a - b).collect()
        })
        .collect();
    // c_p = (1/S) Σ_s F(θ_s) e^{−jpθ_s}, θ_s = 4π s/S, per state; its weights e^{−jpθ_s}/S.
    let weights = |order: f64| -> Vec<Complex<f64>> {
        (0..SAMPLES)
            .map(|s| {
                let theta = FOUR_PI * s as f64 / SAMPLES as f64;
                Complex::from_polar(1.0 / SAMPLES as f64, -order * theta)
            })
            .collect()
    };
    let coefficient_of = |e: &[Complex<f64>], i: usize| -> Complex<f64> {
        let mut c = Complex::new(0.0, 0.0);
        for (ek, row) in e.iter().zip(&pulse) {
            c += *ek * row[i];
        }
        c
    };
    let orders: Vec<f64> = (1..=(2.0 * MAX_ORDER) as usize)
        .map(|m| 0.5 * m as f64)
        .collect();
    let order_weights: Vec<Vec<Complex<f64>>> = orders.iter().map(|&p| weights(p)).collect();
    // Every row's pulse is the engine torque's times a fixed column (the coupled block is linear),
    // so the engine-acceleration row measures each order's size: it alone decides which orders
    // are solved, and the other rows are summed only for those (the I4 forces 3 of the 16).
    let engine_row: Vec<Complex<f64>> = order_weights
        .iter()
        .map(|e| coefficient_of(e, idx::W_P))
        .collect();
    let largest = engine_row.iter().map(|c| c.norm()).fold(0.0, f64::max);
    // The system without θ: θ is dropped from rows and columns (f̄ does not depend on it).
    let keep: Vec<usize> = (0..n).filter(|&i| i != idx::THETA).collect();
    let mut harmonics = Vec::new();
    for ((&order, e), c_engine) in orders.iter().zip(&order_weights).zip(&engine_row) {
        if largest == 0.0 || c_engine.norm() < NEGLIGIBLE * largest {
            continue;
        }
        let jw = Complex::new(0.0, order * w0);
        let m = DMatrix::<Complex<f64>>::from_fn(keep.len(), keep.len(), |r, k| {
            let d = if r == k { jw } else { Complex::new(0.0, 0.0) };
            d - Complex::new(a[(keep[r], keep[k])], 0.0)
        });
        // The forcing of the kept rows (θ's row, the speed itself, has no pulse).
        let rhs = DVector::<Complex<f64>>::from_fn(keep.len(), |r, _| coefficient_of(e, keep[r]));
        let sol = m.lu().solve(&rhs).ok_or(NoOrbit::Singular { order })?;
        let mut x = vec![Complex::new(0.0, 0.0); n];
        for (r, &i) in keep.iter().enumerate() {
            x[i] = sol[r];
        }
        if x.iter().any(|v| !v.re.is_finite() || !v.im.is_finite()) {
            return Err(NoOrbit::Singular { order });
        }
        harmonics.push(Harmonic { order, x });
    }
    let orbit = LinearOrbit {
        x0: x0.to_vec(),
        modes: *modes,
        harmonics,
    };
    let ripple = [idx::W_P, idx::W_C, idx::W_T]
        .iter()
        .map(|&i| orbit.ripple_bound(i))
        .fold(0.0, f64::max)
        / w0.abs();
    if !(ripple <= MAX_SPEED_RIPPLE) {
        return Err(NoOrbit::Resonant { ripple });
    }
    Ok(orbit)
}

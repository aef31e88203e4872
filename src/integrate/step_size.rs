//! Automatic step size (docs/model.md §7): the smaller of a stability bound from the stiffest instance's
//! linearised spectral radius (`|λ|max·dt ≤ 2.5`, RK4's real-axis stability limit is 2.785) and an
//! accuracy bound (≥ 40 steps per period of the highest engine order at the highest speed).

use serde::Serialize;
use thiserror::Error;

use crate::model::engine::ORDERS;
use crate::model::plant::{idx, Modes};
use crate::scenario::Instance;

/// `|λ|max·dt` allowed (docs/model.md §7).
pub const STABILITY_PRODUCT: f64 = 2.5;
/// Steps per period of the highest engine order (docs/model.md §7): the accuracy bound
/// `dt ≤ 1/(32 · 6 n_max/60)`, 2.5e-4 s at 1250 rpm, 1.95e-4 s at 1600 rpm. This rule is the default
/// step (a grid without `[sweep] step`). Chosen from the accuracy table of the shipped grids and
/// vehicles against a converged reference (results/2026-12-18-step-accuracy/README.md): every grid
/// meets ΔF ≤ 1e-4, ΔN ≤ 0.5 %, 0.05 dB (total and order levels) and 0.05 rpm up to 3.2e-4 s except
/// the ramp's order levels, 0.038 dB at 2e-4 s (31 steps per period of the 6th order at 1600 rpm)
/// and 0.062 dB at 2.5e-4 s (25 steps); instances whose damper hits its end stops miss the targets
/// at every step from 5e-5 s up, the old 1e-4 s included (that table, "end-stop contact").
pub const STEPS_PER_PERIOD: f64 = 32.0;

/// Most QR sweeps the Schur decomposition of one Jacobian may take. A well-posed driveline
/// Jacobian (about 20 × 20) converges in a few sweeps per eigenvalue; the limit only turns a
/// non-converging iteration (absurd parameter magnitudes) into an error instead of a hang.
pub const MAX_SCHUR_ITERATIONS: usize = 10_000;

/// Why the automatic rule could not linearise an instance.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum StepRuleError {
    #[error("its Jacobian is not finite (∂f_{row}/∂y_{col} = {value}): the parameters are outside any scale the model can linearise")]
    NonFiniteJacobian { row: usize, col: usize, value: f64 },
    #[error("the eigenvalue iteration did not converge in {0} sweeps")]
    NoConvergence(usize),
}

/// The automatic rule failed on one examined instance (its index in the slice given to
/// [`choose_step`]).
#[derive(Clone, Debug, Error, PartialEq)]
#[error("the automatic step rule cannot linearise instance {index}: {reason}")]
pub struct StepRuleFailure {
    pub index: usize,
    pub reason: StepRuleError,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepChoice {
    /// The chosen step, s.
    pub dt_s: f64,
    pub dt_stability_s: f64,
    pub dt_accuracy_s: f64,
    /// Largest |λ| of the linearised driveline over the instances examined, 1/s.
    pub lambda_max: f64,
    /// Instances whose Jacobian was examined.
    pub examined: usize,
}

/// The driveline's Jacobian ∂f/∂y for fixed modes (central differences), shared with the
/// periodic start.
pub use crate::model::periodic_start::jacobian;

/// Spectral radius `max |λ_i|` of the Jacobian at the initial state, taken with the clutch stuck
/// and the damper pushed into hard-stop contact by p_95 (so the contact stiffness and damping are
/// included). The eigenvalues come from a real Schur decomposition limited to
/// [`MAX_SCHUR_ITERATIONS`] sweeps.
pub fn spectral_radius(inst: &Instance) -> Result<f64, StepRuleError> {
    let plant = &inst.plant;
    let mut y0 = inst.y0.clone();
    let sign = if y0[idx::PHI] >= 0.0 { 1.0 } else { -1.0 };
    y0[idx::PHI] = sign * (plant.damper.phi2 + 1.83 / plant.damper.damping_ramp);
    y0[idx::W_C] = y0[idx::W_P];
    let modes = Modes {
        stick: true,
        slip_dir: 1.0,
        stator_free: inst.modes0.stator_free,
    };
    let jac = jacobian(plant, &y0, &modes);
    if let Some((k, v)) = jac.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        // Column-major storage: entry k is (k mod n, k div n).
        let n = jac.nrows();
        return Err(StepRuleError::NonFiniteJacobian {
            row: k % n,
            col: k / n,
            value: *v,
        });
    }
    let schur = nalgebra::linalg::Schur::try_new(jac, f64::EPSILON, MAX_SCHUR_ITERATIONS)
        .ok_or(StepRuleError::NoConvergence(MAX_SCHUR_ITERATIONS))?;
    Ok(schur
        .complex_eigenvalues()
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max))
}

/// Chooses the step for a batch. With more than `max_examined` instances an evenly spaced subset is
/// examined (first and last included); the rest share its stiffest value.
pub fn choose_step(
    instances: &[Instance],
    max_examined: usize,
) -> Result<StepChoice, StepRuleFailure> {
    let n = instances.len();
    let picks: Vec<usize> = if n <= max_examined.max(2) {
        (0..n).collect()
    } else {
        (0..max_examined)
            .map(|k| k * (n - 1) / (max_examined - 1))
            .collect()
    };
    let mut lambda_max: f64 = 0.0;
    for &k in &picks {
        let radius = spectral_radius(&instances[k])
            .map_err(|reason| StepRuleFailure { index: k, reason })?;
        lambda_max = lambda_max.max(radius);
    }
    let n_max_rpm = instances
        .iter()
        .map(|i| i.max_speed_rpm)
        .fold(0.0, f64::max);
    let f_max = ORDERS[ORDERS.len() - 1] * n_max_rpm / 60.0;
    let dt_accuracy_s = 1.0 / (STEPS_PER_PERIOD * f_max);
    let dt_stability_s = STABILITY_PRODUCT / lambda_max;
    Ok(StepChoice {
        dt_s: dt_accuracy_s.min(dt_stability_s),
        dt_stability_s,
        dt_accuracy_s,
        lambda_max,
        examined: picks.len(),
    })
}

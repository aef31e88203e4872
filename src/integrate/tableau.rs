//! The classic fourth-order Runge–Kutta method (Kutta 1901), the one scheme of docs/model.md §7:
//!
//! ```text
//!   0  |
//!  1/2 | 1/2
//!  1/2 |  0   1/2
//!   1  |  0    0    1
//! -----+--------------------
//!      | 1/6  1/3  1/3  1/6
//! ```
//! Emitted into the shader header as `RK4_B0..3`, `RK4_C0..3` (`integrate/gpu/contract.rs`) and used
//! by `shaders/step.wgsl`.

use crate::real::Real;

/// Nodes c_s.
pub const RK4_C: [f64; 4] = [0.0, 0.5, 0.5, 1.0];
/// Weights b_s (also the quadrature weights of the metric integrands).
pub const RK4_B: [f64; 4] = [1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0];

/// Work buffers of one RK4 step.
#[derive(Clone, Debug)]
pub struct Rk4Work<T> {
    pub k1: Vec<T>,
    pub k2: Vec<T>,
    pub k3: Vec<T>,
    pub k4: Vec<T>,
    pub stage: Vec<T>,
    /// Low-order bits of y lost in the updates `y += dt/6 (k1 + 2k2 + 2k3 + k4)`, carried into the next
    /// step (compensated summation of the state: in f32 the increments are ~1e-6 of the speeds).
    pub carry: Vec<T>,
}

impl<T: Real> Rk4Work<T> {
    pub fn new(n: usize) -> Self {
        let z = vec![T::zero(); n];
        Self {
            k1: z.clone(),
            k2: z.clone(),
            k3: z.clone(),
            k4: z.clone(),
            stage: z.clone(),
            carry: z,
        }
    }
}

/// Completes one RK4 step whose first stage `work.k1 = f(t, y)` the caller has evaluated (the
/// driveline evaluates it while switching modes). `f(s, t_s, y_s, k_s)` is called for stages s = 1, 2, 3.
#[inline(always)]
pub fn rk4_finish<T: Real>(
    t: T,
    dt: T,
    y: &mut [T],
    w: &mut Rk4Work<T>,
    mut f: impl FnMut(usize, T, &[T], &mut [T]),
) {
    let half = T::c(0.5) * dt;
    for i in 0..y.len() {
        w.stage[i] = y[i] + half * w.k1[i];
    }
    f(1, t + half, &w.stage, &mut w.k2);
    for i in 0..y.len() {
        w.stage[i] = y[i] + half * w.k2[i];
    }
    f(2, t + half, &w.stage, &mut w.k3);
    for i in 0..y.len() {
        w.stage[i] = y[i] + dt * w.k3[i];
    }
    f(3, t + dt, &w.stage, &mut w.k4);
    let sixth = dt / T::c(6.0);
    for i in 0..y.len() {
        let inc = sixth * (w.k1[i] + T::c(2.0) * (w.k2[i] + w.k3[i]) + w.k4[i]) - w.carry[i];
        let next = y[i] + inc;
        w.carry[i] = (next - y[i]) - inc;
        y[i] = next;
    }
}

/// One full RK4 step of `ẏ = f(t, y)`.
pub fn rk4_step<T: Real>(
    t: T,
    dt: T,
    y: &mut [T],
    w: &mut Rk4Work<T>,
    mut f: impl FnMut(T, &[T], &mut [T]),
) {
    f(t, y, &mut w.k1);
    rk4_finish(t, dt, y, w, |_, ts, ys, ks| f(ts, ys, ks));
}

//! Engine: crank, front cover and pump as one rotor, combustion torque of a 4-stroke I4 (docs/model.md §2.1).
//! Mirrored in `shaders/engine.wgsl` (`engine_torque`); the full-load curve `wot_torque` is
//! generated as a select chain by `src/integrate/gpu/codegen.rs`.

use crate::model::params::EngineParams;
use crate::real::Real;
use crate::units::{deg_to_rad, rpm_to_rad_s};

pub use crate::model::params::WOT_POINTS;

/// Engine constants in SI.
#[derive(Clone, Copy, Debug)]
pub struct Engine<T> {
    /// J_e, kg m² (the crank alone; the rotor adds the pump).
    pub inertia: T,
    /// T_f, N m.
    pub friction_torque: T,
    /// J_osc, kg m².
    pub oscillating_inertia: T,
    /// a_2, a_4, a_6.
    pub amplitude: [T; 3],
    /// cos ψ_k and sin ψ_k of the phases ψ_2, ψ_4, ψ_6 (precomputed once).
    pub phase_cos: [T; 3],
    pub phase_sin: [T; 3],
    /// Full-load curve: speeds (rad/s) and torques (N m); entries past `wot_len` repeat the last point.
    pub wot_speed: [T; WOT_POINTS],
    pub wot_torque: [T; WOT_POINTS],
    /// Slope of segment k, `(T_k − T_{k−1})/(ω_k − ω_{k−1})`, N m s/rad (entry 0 unused; 0 past the
    /// last point).
    pub wot_slope: [T; WOT_POINTS],
    pub wot_len: usize,
}

/// The combustion orders of the I4: 2, 4 and 6 per crank revolution.
pub const ORDERS: [f64; 3] = [2.0, 4.0, 6.0];

impl Engine<f64> {
    pub fn from_params(p: &EngineParams) -> Self {
        let n = p.wot_speed_rpm.len().min(WOT_POINTS);
        let mut wot_speed = [0.0; WOT_POINTS];
        let mut wot_torque = [0.0; WOT_POINTS];
        for k in 0..WOT_POINTS {
            let j = k.min(n - 1);
            wot_speed[k] = rpm_to_rad_s(p.wot_speed_rpm[j]);
            wot_torque[k] = p.wot_torque[j];
        }
        let mut wot_slope = [0.0; WOT_POINTS];
        for k in 1..n {
            wot_slope[k] = (wot_torque[k] - wot_torque[k - 1]) / (wot_speed[k] - wot_speed[k - 1]);
        }
        Self {
            inertia: p.inertia,
            friction_torque: p.friction_torque,
            oscillating_inertia: p.oscillating_inertia,
            amplitude: p.order_amplitude,
            phase_cos: p.order_phase_deg.map(|d| deg_to_rad(d).cos()),
            phase_sin: p.order_phase_deg.map(|d| deg_to_rad(d).sin()),
            wot_speed,
            wot_torque,
            wot_slope,
            wot_len: n,
        }
    }

    pub fn cast<T: Real>(&self) -> Engine<T> {
        Engine {
            inertia: T::c(self.inertia),
            friction_torque: T::c(self.friction_torque),
            oscillating_inertia: T::c(self.oscillating_inertia),
            amplitude: self.amplitude.map(T::c),
            phase_cos: self.phase_cos.map(T::c),
            phase_sin: self.phase_sin.map(T::c),
            wot_speed: self.wot_speed.map(T::c),
            wot_torque: self.wot_torque.map(T::c),
            wot_slope: self.wot_slope.map(T::c),
            wot_len: self.wot_len,
        }
    }
}

impl<T: Real> Engine<T> {
    /// Combustion torque `T_e = T_m + (T_m + T_f)·Σ_k a_k sin(kθ − ψ_k) − J_osc ω_p² sin 2θ`,
    /// θ from cylinder-1 firing TDC. Returns `(T_e, sin 2θ, cos 2θ)`; the order-2 pair is reused by the
    /// order analysis.
    #[inline(always)]
    pub fn torque(&self, theta: T, w_p: T, t_m: T) -> (T, T, T) {
        let (s2, c2) = (T::c(2.0) * theta).sin_cos();
        // sin(kθ − ψ) = sin kθ cos ψ − cos kθ sin ψ, with sin/cos of 4θ and 6θ from the double/triple angle.
        let s4 = T::c(2.0) * s2 * c2;
        let c4 = c2 * c2 - s2 * s2;
        let s6 = s4 * c2 + c4 * s2;
        let c6 = c4 * c2 - s4 * s2;
        let [a2, a4, a6] = self.amplitude;
        let [cp2, cp4, cp6] = self.phase_cos;
        let [sp2, sp4, sp6] = self.phase_sin;
        let pulse =
            a2 * (s2 * cp2 - c2 * sp2) + a4 * (s4 * cp4 - c4 * sp4) + a6 * (s6 * cp6 - c6 * sp6);
        let t_e =
            t_m + (t_m + self.friction_torque) * pulse - self.oscillating_inertia * w_p * w_p * s2;
        (t_e, s2, c2)
    }

    /// Full-load torque at speed `w` (rad/s): linear interpolation, held at the ends.
    #[inline(always)]
    pub fn wot(&self, w: T) -> T {
        if w <= self.wot_speed[0] {
            return self.wot_torque[0];
        }
        for k in 1..self.wot_len {
            if w < self.wot_speed[k] {
                return self.wot_torque[k - 1] + (w - self.wot_speed[k - 1]) * self.wot_slope[k];
            }
        }
        self.wot_torque[self.wot_len - 1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pulsation_has_zero_mean_and_the_stated_orders() {
        let e = Engine::from_params(&EngineParams::default());
        let (t_m, w) = (150.0, 130.0);
        let n = 4096;
        let (mut mean, mut c2, mut s2, mut s4) = (0.0, 0.0, 0.0, 0.0);
        for k in 0..n {
            let th = 4.0 * std::f64::consts::PI * k as f64 / n as f64;
            let (t, _, _) = e.torque(th, w, t_m);
            mean += t / n as f64;
            c2 += t * (2.0 * th).cos() * 2.0 / n as f64;
            s2 += t * (2.0 * th).sin() * 2.0 / n as f64;
            s4 += t * (4.0 * th).sin() * 2.0 / n as f64;
        }
        assert!((mean - t_m).abs() < 1e-9, "mean {mean}");
        // Order 2: (T_m + T_f) a_2 sin(2θ − ψ_2) − J_osc ω² sin 2θ.
        let amp = (t_m + 20.0) * 2.3;
        let ps = 6f64.to_radians();
        assert!(
            (s2 - (amp * ps.cos() - 2e-3 * w * w)).abs() < 1e-6,
            "s2 {s2}"
        );
        assert!((c2 + amp * ps.sin()).abs() < 1e-6, "c2 {c2}");
        assert!((s4 - (t_m + 20.0) * 0.85 * 35f64.to_radians().cos()).abs() < 1e-6);
    }

    #[test]
    fn full_load_curve_interpolates() {
        let e = Engine::from_params(&EngineParams::default());
        let rpm = |r: f64| r * std::f64::consts::PI / 30.0;
        assert!((e.wot(rpm(1125.0)) - 172.5).abs() < 1e-9);
        assert_eq!(e.wot(rpm(100.0)), 140.0);
        assert_eq!(e.wot(rpm(7000.0)), 235.0);
    }
}

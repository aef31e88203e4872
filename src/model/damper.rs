//! Two-stage TCC damper with elastic end-stops (docs/model.md §2.5).
//! Mirrored in `shaders/damper.wgsl` (`damper_torque`, `end_stop`).

use crate::model::params::DamperParams;
use crate::real::Real;
use crate::units::{deg_to_rad, per_deg_to_per_rad};

#[derive(Clone, Copy, Debug)]
pub struct Damper<T> {
    /// k_1, N m/rad.
    pub k1: T,
    /// c_1, N m s/rad.
    pub c1: T,
    /// Stage-2 stop: opens at ±φ_1 (rad), stiffness k_2 (N m/rad), contact damping c_2.
    pub phi1: T,
    pub k2: T,
    pub c2: T,
    /// Hard stop: at ±φ_2 (rad), k_stop (N m/rad), c_stop.
    pub phi2: T,
    pub k_stop: T,
    pub c_stop: T,
    /// 1.83/p_95, 1/rad: contact damping `g(p) = tanh(1.83 p/p_95)` reaches 95 % at p_95.
    pub damping_ramp: T,
}

impl Damper<f64> {
    pub fn from_params(p: &DamperParams) -> Self {
        Self {
            k1: per_deg_to_per_rad(p.k1_nm_per_deg),
            c1: p.c1,
            phi1: deg_to_rad(p.phi1_deg),
            k2: per_deg_to_per_rad(p.k2_nm_per_deg),
            c2: p.c2,
            phi2: deg_to_rad(p.phi2_deg),
            k_stop: per_deg_to_per_rad(p.k_stop_nm_per_deg),
            c_stop: p.c_stop,
            damping_ramp: 1.83 / deg_to_rad(p.p95_deg),
        }
    }
    pub fn cast<T: Real>(&self) -> Damper<T> {
        Damper {
            k1: T::c(self.k1),
            c1: T::c(self.c1),
            phi1: T::c(self.phi1),
            k2: T::c(self.k2),
            c2: T::c(self.c2),
            phi2: T::c(self.phi2),
            k_stop: T::c(self.k_stop),
            c_stop: T::c(self.c_stop),
            damping_ramp: T::c(self.damping_ramp),
        }
    }

    /// The static twist φ (rad) at which the damper carries torque `t` (N m): the inverse of the
    /// monotone spring curve, by bisection.
    pub fn static_twist(&self, t: f64) -> f64 {
        let half_pi = std::f64::consts::FRAC_PI_2;
        let (lo, hi) =
            crate::model::solve::bisect(-half_pi, half_pi, |phi| self.torque(phi, 0.0) < t);
        0.5 * (lo + hi)
    }
}

impl<T: Real> Damper<T> {
    /// Elastic end-stop `S(φ, φ̇; a, k, c) = sgn(φ)·k·p + c·g(p)·φ̇`, penetration `p = max(|φ| − a, 0)`,
    /// `g(p) = tanh(1.83 p/p_95)` (zero damping at first contact, 95 % at p_95).
    #[inline(always)]
    pub fn end_stop(&self, phi: T, phi_dot: T, a: T, k: T, c: T) -> T {
        let p = (phi.abs() - a).max(T::zero());
        let sgn = if phi >= T::zero() {
            T::one()
        } else {
            -T::one()
        };
        sgn * k * p + c * (self.damping_ramp * p).tanh() * phi_dot
    }

    /// Damper torque from plate to turbine hub
    /// `T_d = k_1 φ + c_1 φ̇ + S(φ, φ̇; φ_1, k_2, c_2) + S(φ, φ̇; φ_2, k_stop, c_stop)`, φ = θ_c − θ_t.
    #[inline(always)]
    pub fn torque(&self, phi: T, phi_dot: T) -> T {
        self.k1 * phi
            + self.c1 * phi_dot
            + self.end_stop(phi, phi_dot, self.phi1, self.k2, self.c2)
            + self.end_stop(phi, phi_dot, self.phi2, self.k_stop, self.c_stop)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn carries_the_stated_torque_at_the_hard_stop() {
        // docs/model.md §8: 15·16.9 + 60·1.4 = 337.5 N m at φ_2.
        let d = Damper::from_params(&DamperParams::default());
        assert!((d.torque(d.phi2, 0.0) - 337.5).abs() < 1e-9);
        assert!((d.torque(-d.phi2, 0.0) + 337.5).abs() < 1e-9);
        // Stage 1 alone below φ_1; stops independent: with φ_1 > φ_2 the hard stop comes first.
        assert!((d.torque(10f64.to_radians(), 0.0) - 150.0).abs() < 1e-9);
        let mut p = DamperParams::default();
        p.phi1_deg = 25.0;
        let d2 = Damper::from_params(&p);
        assert!((d2.torque(d2.phi2, 0.0) - 15.0 * 16.9).abs() < 1e-9);
        assert!((d.static_twist(150.0) - 10f64.to_radians()).abs() < 1e-12);
    }

    #[test]
    fn contact_damping_ramps_with_penetration() {
        let d = Damper::from_params(&DamperParams::default());
        let w = 1.0;
        let at_contact = d.end_stop(d.phi2, w, d.phi2, d.k_stop, d.c_stop);
        assert_eq!(at_contact, 0.0);
        let p95 = 0.2f64.to_radians();
        let s = d.end_stop(d.phi2 + p95, w, d.phi2, d.k_stop, d.c_stop) - d.k_stop * p95;
        assert!(
            (s / d.c_stop - 0.95).abs() < 2e-3,
            "g(p95) = {}",
            s / d.c_stop
        );
    }
}

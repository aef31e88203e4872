//! Lock-up clutch: tanh friction with a Karnopp stick mode (docs/model.md §2.4).
//! Mirrored in `shaders/clutch.wgsl` (`lockup_slip_torque`).

use crate::model::params::{ClutchParams, FrictionLaw};
use crate::real::Real;
use crate::units::rpm_to_rad_s;

#[derive(Clone, Copy, Debug)]
pub struct LockupClutch<T> {
    /// T_lu,max, N m.
    pub capacity: T,
    /// dV, rad/s.
    pub dv: T,
    /// 2/dV, s/rad (the tanh argument's scale, precomputed).
    pub two_over_dv: T,
    /// J_c, kg m².
    pub plate_inertia: T,
    pub inv_plate_inertia: T,
    /// The bare tanh law without stick mode (reference only).
    pub bare_tanh: bool,
}

impl LockupClutch<f64> {
    pub fn from_params(p: &ClutchParams) -> Self {
        Self {
            capacity: p.capacity,
            dv: rpm_to_rad_s(p.dv_rpm),
            two_over_dv: 2.0 / rpm_to_rad_s(p.dv_rpm),
            plate_inertia: p.plate_inertia,
            inv_plate_inertia: 1.0 / p.plate_inertia,
            bare_tanh: p.friction_law == FrictionLaw::Tanh,
        }
    }
    pub fn cast<T: Real>(&self) -> LockupClutch<T> {
        LockupClutch {
            capacity: T::c(self.capacity),
            dv: T::c(self.dv),
            two_over_dv: T::c(self.two_over_dv),
            plate_inertia: T::c(self.plate_inertia),
            inv_plate_inertia: T::c(self.inv_plate_inertia),
            bare_tanh: self.bare_tanh,
        }
    }
}

impl<T: Real> LockupClutch<T> {
    /// Slip-mode friction `T_lu = d·u·T_lu,max·tanh(2·max(d·s, 2dV)/dV)` with slip `s = ω_p − ω_c` and the
    /// slip direction `d = ±1` latched at breakaway. The floor `2dV` keeps the law off its stiff
    /// near-zero branch; sticking is handled as a mode at step boundaries.
    #[inline(always)]
    pub fn slip_torque(&self, u: T, slip: T, dir: T) -> T {
        if self.bare_tanh {
            return self.bare_torque(u, slip);
        }
        let x = (dir * slip).max(T::c(2.0) * self.dv);
        dir * u * self.capacity * (x * self.two_over_dv).tanh()
    }

    /// The bare law `u·T_lu,max·tanh(2s/dV)` (thesis eq. 2.1): the `tanh` friction law, a reference
    /// for the stick mode (stiff near zero slip, needs dt ≈ 2e-6 s).
    pub fn bare_torque(&self, u: T, slip: T) -> T {
        u * self.capacity * (slip * self.two_over_dv).tanh()
    }
}

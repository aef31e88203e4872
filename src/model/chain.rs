//! Transmission chain, side shafts, tyres and vehicle (docs/model.md §2.6, 2.7).
//! Mirrored in `shaders/chain.wgsl` (`connection_torque`, `tyre_torque`, `road_force`); the chain
//! itself is unrolled per connection by `src/integrate/gpu/codegen.rs` (`chain_rhs`).

use crate::model::params::{DrivelineParams, VehicleParams};
use crate::real::Real;
use crate::units::deg_to_rad;

/// A compliant connection between two rotors: stiffness k and damping c referred to the output side,
/// speed ratio i = ω_in/ω_out and half the total free play.
#[derive(Clone, Copy, Debug)]
pub struct Connection<T> {
    pub stiffness: T,
    pub damping: T,
    pub ratio: T,
    /// 1/i, precomputed: the right-hand side multiplies instead of dividing (a division costs ≈ 10
    /// multiplications on a SIMD CPU, see `crate::tools::flops`).
    pub inv_ratio: T,
    /// b/2, rad (output side).
    pub half_backlash: T,
}

impl<T: Real> Connection<T> {
    /// `T = k·dz(δ, b) + c·δ̇` with the dead zone `dz(δ, b) = δ − sgn(δ)·b/2` outside `|δ| ≤ b/2` and 0
    /// inside, and contact damping only in contact; δ = θ_in/i − θ_out. `T` drives the output rotor and
    /// loads the input rotor with `T/i`.
    #[inline(always)]
    pub fn torque(&self, twist: T, twist_rate: T) -> T {
        let excess = twist.abs() - self.half_backlash;
        if excess <= T::zero() {
            return T::zero();
        }
        let sgn = if twist >= T::zero() {
            T::one()
        } else {
            -T::one()
        };
        self.stiffness * sgn * excess + self.damping * twist_rate
    }

    pub fn in_contact(&self, twist: T) -> bool {
        twist.abs() > self.half_backlash
    }
}

impl Connection<f64> {
    pub fn cast<T: Real>(&self) -> Connection<T> {
        Connection {
            stiffness: T::c(self.stiffness),
            damping: T::c(self.damping),
            ratio: T::c(self.ratio),
            inv_ratio: T::c(self.inv_ratio),
            half_backlash: T::c(self.half_backlash),
        }
    }

    /// The static twist at which the connection carries torque `t` (inverse of the spring law).
    pub fn static_twist(&self, t: f64) -> f64 {
        if t == 0.0 {
            0.0
        } else {
            t / self.stiffness + t.signum() * self.half_backlash
        }
    }
}

/// The rotor chain from the turbine hub to the rim, with rigid stages merged (docs/model.md §2.6).
///
/// Rotor 0 is the turbine hub group `J_0 = I_t + J_in`; connection j joins rotor j to rotor j + 1; the
/// last connection is the side-shaft pair (2 k_ss, 2 c_ss, b_ss) and the last rotor the rim (2 J_w,
/// plus `m r_w²` with rigid tyres).
#[derive(Clone, Debug)]
pub struct Chain<T> {
    pub connections: Vec<Connection<T>>,
    pub inertia: Vec<T>,
    /// 1/J of each rotor, precomputed.
    pub inv_inertia: Vec<T>,
    /// Rotor that carries the differential (input of the side shafts).
    pub diff_rotor: usize,
    /// ω_differential = ω_{diff_rotor} / diff_factor (≠ 1 only when the final stage was rigid).
    pub diff_factor: T,
    pub inv_diff_factor: T,
}

impl Chain<f64> {
    /// Builds the chain, merging rigid stages: a rigid stage's output rotor joins its input rotor with
    /// the reflected inertia `J_out/i²`, and the ratio carries over to the next compliant connection.
    pub fn from_params(p: &DrivelineParams) -> Self {
        let mut inertia = vec![p.converter.i_turbine + p.transmission.input_inertia];
        let mut connections = Vec::new();
        let mut factor = 1.0; // ω_physical = ω_compiled / factor for the current last rotor
        for s in &p.transmission.stages {
            if s.rigid {
                factor *= s.ratio;
                *inertia.last_mut().unwrap() += s.output_inertia / (factor * factor);
            } else {
                connections.push(Connection {
                    stiffness: s.stiffness,
                    damping: s.damping,
                    ratio: factor * s.ratio,
                    inv_ratio: 1.0 / (factor * s.ratio),
                    half_backlash: 0.5 * deg_to_rad(s.backlash_deg),
                });
                inertia.push(s.output_inertia);
                factor = 1.0;
            }
        }
        let diff_rotor = inertia.len() - 1;
        connections.push(Connection {
            stiffness: 2.0 * p.side_shafts.stiffness_each,
            damping: 2.0 * p.side_shafts.damping_each,
            ratio: factor,
            inv_ratio: 1.0 / factor,
            half_backlash: 0.5 * deg_to_rad(p.side_shafts.backlash_deg),
        });
        let mut rim = 2.0 * p.wheels.inertia_each;
        if p.vehicle.rigid_tyres {
            rim += p.vehicle.mass * p.wheels.radius * p.wheels.radius;
        }
        inertia.push(rim);
        Self {
            connections,
            inv_inertia: inertia.iter().map(|j| 1.0 / j).collect(),
            inertia,
            diff_rotor,
            diff_factor: factor,
            inv_diff_factor: 1.0 / factor,
        }
    }

    pub fn cast<T: Real>(&self) -> Chain<T> {
        Chain {
            connections: self.connections.iter().map(Connection::cast).collect(),
            inertia: self.inertia.iter().map(|&j| T::c(j)).collect(),
            inv_inertia: self.inv_inertia.iter().map(|&j| T::c(j)).collect(),
            diff_rotor: self.diff_rotor,
            diff_factor: T::c(self.diff_factor),
            inv_diff_factor: T::c(self.inv_diff_factor),
        }
    }

    /// Total speed ratio from rotor 0 to the rim.
    pub fn total_ratio(&self) -> f64 {
        self.connections.iter().map(|c| c.ratio).product()
    }
}

/// Tyres and vehicle (thesis eq. 1.6–1.10, Pettersson & Nielsen tyre damper).
#[derive(Clone, Copy, Debug)]
pub struct Vehicle<T> {
    pub mass: T,
    pub inv_mass: T,
    /// r_w, m.
    pub wheel_radius: T,
    pub inv_wheel_radius: T,
    /// ½ ρ_a c_d A_f, kg/m.
    pub drag: T,
    /// m g f_r0, N.
    pub rolling0: T,
    /// m g f_r1, N s/m.
    pub rolling1: T,
    /// m g sin χ, N.
    pub grade_force: T,
    /// m g, N (the grade force per unit sin χ).
    pub weight: T,
    /// 2 r_w² C_x, N m² (the tyre damper `c_t = 2 r_w² C_x / max(v, 1 m/s)`).
    pub tyre_coeff: T,
    pub rigid_tyres: bool,
}

impl Vehicle<f64> {
    pub fn from_params(v: &VehicleParams, wheel_radius: f64, grade_sin: f64) -> Self {
        let mg = v.mass * v.gravity;
        Self {
            mass: v.mass,
            inv_mass: 1.0 / v.mass,
            wheel_radius,
            inv_wheel_radius: 1.0 / wheel_radius,
            drag: 0.5 * v.air_density * v.drag_coefficient * v.frontal_area,
            rolling0: mg * v.rolling_f0,
            rolling1: mg * v.rolling_f1,
            grade_force: mg * grade_sin,
            weight: mg,
            tyre_coeff: 2.0 * wheel_radius * wheel_radius * v.tyre_slip_stiffness_each,
            rigid_tyres: v.rigid_tyres,
        }
    }
    /// The same vehicle on the road grade `sin χ = grade_sin`: `F_grade = m g sin χ`.
    pub fn at_grade(&self, grade_sin: f64) -> Self {
        Self {
            grade_force: self.weight * grade_sin,
            ..*self
        }
    }

    pub fn cast<T: Real>(&self) -> Vehicle<T> {
        Vehicle {
            mass: T::c(self.mass),
            inv_mass: T::c(self.inv_mass),
            wheel_radius: T::c(self.wheel_radius),
            inv_wheel_radius: T::c(self.inv_wheel_radius),
            drag: T::c(self.drag),
            rolling0: T::c(self.rolling0),
            rolling1: T::c(self.rolling1),
            grade_force: T::c(self.grade_force),
            weight: T::c(self.weight),
            tyre_coeff: T::c(self.tyre_coeff),
            rigid_tyres: self.rigid_tyres,
        }
    }

    /// Vehicle speed v at which the tyre torque balances the road load for rim speed `w_rim` (rad/s):
    /// `c_t(v)(ω_w − v/r_w) = r_w F_road(v)`, by bisection on v ∈ (0, r_w ω_w].
    pub fn steady_speed(&self, w_rim: f64) -> f64 {
        if self.rigid_tyres {
            return self.wheel_radius * w_rim;
        }
        let g = |v: f64| self.tyre_torque(w_rim, v) - self.wheel_radius * self.road_force(v);
        let (lo, hi) = crate::model::solve::bisect(1e-9, self.wheel_radius * w_rim, |v| g(v) > 0.0);
        0.5 * (lo + hi)
    }
}

impl<T: Real> Vehicle<T> {
    /// Road load `F = ½ρ_a c_d A_f v|v| + m g (f_r0 + f_r1 v)·sgn(v) + m g sin χ`, N.
    #[inline(always)]
    pub fn road_force(&self, v: T) -> T {
        let sgn = if v >= T::zero() { T::one() } else { -T::one() };
        self.drag * v * v.abs() + (self.rolling0 + self.rolling1 * v) * sgn + self.grade_force
    }

    /// Tyre torque on the rim `T_tyre = c_t (ω_w − v/r_w)`, `c_t = 2 r_w² C_x / max(v, 1 m/s)`.
    #[inline(always)]
    pub fn tyre_torque(&self, w_rim: T, v: T) -> T {
        let ct = self.tyre_coeff / v.max(T::one());
        ct * (w_rim - v * self.inv_wheel_radius)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dead_zone_and_contact_damping() {
        let c = Connection::<f64> {
            stiffness: 100.0,
            damping: 2.0,
            ratio: 1.0,
            inv_ratio: 1.0,
            half_backlash: 0.01,
        };
        assert_eq!(c.torque(0.005, 5.0), 0.0);
        assert!((c.torque(0.02, 1.0) - (100.0 * 0.01 + 2.0)).abs() < 1e-12);
        assert!((c.torque(-0.02, -1.0) + (100.0 * 0.01 + 2.0)).abs() < 1e-12);
        assert!((c.static_twist(c.torque(0.03, 0.0)) - 0.03).abs() < 1e-12);
    }

    #[test]
    fn rigid_stages_merge_with_reflected_inertia() {
        let mut p = DrivelineParams::default();
        p.transmission.stages[1].rigid = true;
        let ch = Chain::from_params(&p);
        assert_eq!(ch.connections.len(), 2);
        assert_eq!(ch.inertia.len(), 3);
        let i = 2.749;
        assert!((ch.inertia[1] - (0.02 + 0.06 / (i * i))).abs() < 1e-12);
        assert!((ch.diff_factor - i).abs() < 1e-12);
        assert!((ch.connections[1].ratio - i).abs() < 1e-12);
        assert!((ch.total_ratio() - i).abs() < 1e-12);
    }

    #[test]
    fn road_load_at_the_reference_point() {
        // docs/model.md §4: sin χ = 0.0737 gives 150 N m locked at 53 km/h, 1250 rpm in 5th gear.
        let p = DrivelineParams::default();
        let veh = Vehicle::from_params(&p.vehicle, p.wheels.radius, 0.0737);
        let w_rim = 1250.0 * std::f64::consts::PI / 30.0 / 2.749;
        let v = veh.steady_speed(w_rim);
        let t_engine = veh.wheel_radius * veh.road_force(v) / 2.749;
        assert!((v * 3.6 - 53.0).abs() < 0.3, "v = {} km/h", v * 3.6);
        assert!((t_engine - 150.0).abs() < 1.0, "T = {t_engine}");
    }
}

//! Hrovat–Tobler dynamic torque converter (docs/model.md §2.2) and its stator one-way clutch (docs/model.md §2.3).
//!
//! State `[ω_p, ω_t, ω_s, Q]`, axial torus velocity `v = Q/A`. The converter is one block of a larger
//! mass matrix: in the driveline the pump inertia joins the engine rotor and the turbine inertia the
//! turbine hub, so [`CoupledBlock`] takes the diagonal inertias from its caller.
//! Mirrored in `shaders/converter.wgsl` (`converter_flow`); the block solve is inline in
//! `driveline_rhs` (`shaders/plant.wgsl`) with its coefficients from `block_coeff`
//! (`src/integrate/gpu/codegen.rs`).

use crate::model::params::{ConverterModel, ConverterParams};
use crate::real::Real;
use crate::units::{deg_to_rad, rpm_to_rad_s};

/// Converter constants in SI, in the precision of the integrator.
#[derive(Clone, Copy, Debug)]
pub struct Converter<T> {
    /// ρ, kg/m³.
    pub rho: T,
    /// R_p, R_t, R_s, m.
    pub r: [T; 3],
    /// 1/A, 1/m².
    pub inv_area: T,
    /// tan α_p, tan α_t, tan α_s (exit angles).
    pub tan_exit: [T; 3],
    /// tan α_pi, tan α_ti, tan α_si (inlet angles).
    pub tan_inlet: [T; 3],
    /// S_p, S_t, S_s, m³ (∫ r tan α dl, times area units as in Hrovat–Tobler).
    pub shape: [T; 3],
    /// C_p, C_t, C_s.
    pub shock: [T; 3],
    /// Friction factor f.
    pub friction: T,
    /// ρ L_f / A, kg/m⁴: the fluid-inertance entry of the mass matrix.
    pub fluid_inertance: T,
    /// `false` for `converter.model = "inertias"`: no fluid (see [`Converter::from_params`]).
    pub fluid: bool,
}

/// Hydrodynamic torques and the right-hand side of the flow equation at one state.
#[derive(Clone, Copy, Debug, Default)]
pub struct ConverterFlow<T> {
    /// τ_p, τ_t, τ_s: torques of the fluid on pump, turbine and stator, N m (they sum to zero).
    pub tau: [T; 3],
    /// `ρ[ω_p(R_p c_p − R_s c_s) + ω_t(R_t c_t − R_p c_p) + ω_s(R_s c_s − R_t c_t)] − sgn(Q)·P_L`, Pa.
    pub flow_rhs: T,
    /// Shock + friction pressure loss P_L, Pa (`|Q|·P_L` is the dissipated power).
    pub pressure_loss: T,
}

impl Converter<f64> {
    /// SI constants from the readable parameters (degrees converted here, once).
    ///
    /// `converter.model = "inertias"` (thesis ch. 4, the virtual validation): the converter is its
    /// inertias only. The same equations then carry no fluid: ρ = 0 makes every fluid torque
    /// `τ_i = −ρQ h_i`, the pressure loss and the flow equation's right-hand side zero, and S = 0
    /// decouples the flow row (its inertance is set to 1, any positive value, so the block still
    /// factors); Q stays at its start value 0, so the device runs the dynamic path's code with
    /// these constants, at its cost. The stator inertia joins the turbine hub
    /// ([`crate::model::plant::Plant::compile`]).
    pub fn from_params(p: &ConverterParams) -> Self {
        if p.model == ConverterModel::Inertias {
            return Self {
                rho: 0.0,
                shape: [0.0; 3],
                fluid_inertance: 1.0,
                fluid: false,
                ..Self::from_params(&ConverterParams {
                    model: ConverterModel::Dynamic,
                    ..p.clone()
                })
            };
        }
        let tan = |a: [f64; 3]| a.map(|deg: f64| deg_to_rad(deg).tan());
        Self {
            rho: p.density,
            r: [p.r_pump, p.r_turbine, p.r_stator],
            inv_area: 1.0 / p.flow_area,
            tan_exit: tan(p.exit_angle_deg),
            tan_inlet: tan(p.inlet_angle_deg),
            shape: p.shape,
            shock: p.shock_loss,
            friction: p.friction_factor,
            fluid_inertance: p.density * p.path_length / p.flow_area,
            fluid: true,
        }
    }
}

impl Converter<f64> {
    /// The same constants in another precision.
    pub fn cast<T: Real>(&self) -> Converter<T> {
        let a = |x: [f64; 3]| x.map(T::c);
        Converter {
            rho: T::c(self.rho),
            r: a(self.r),
            inv_area: T::c(self.inv_area),
            tan_exit: a(self.tan_exit),
            tan_inlet: a(self.tan_inlet),
            shape: a(self.shape),
            shock: a(self.shock),
            friction: T::c(self.friction),
            fluid_inertance: T::c(self.fluid_inertance),
            fluid: self.fluid,
        }
    }
}

impl<T: Real> Converter<T> {
    /// Exit tangential velocities, torques and the flow equation's right-hand side (docs/model.md §2.2).
    ///
    /// Forward flow (Q ≥ 0): `c_p = R_p ω_p + v tan α_p`, `c_t = R_t ω_t + v tan α_t`,
    /// `c_s = R_s ω_s + v tan α_s`; reverse flow (Q < 0) each element discharges at its former inlet:
    /// `c_p = R_p ω_t + v tan α_ti`, `c_t = R_t ω_s + v tan α_si`, `c_s = R_s ω_p + v tan α_pi`.
    ///
    /// `τ_p = −ρQ(R_p c_p − R_s c_s)`, `τ_t = −ρQ(R_t c_t − R_p c_p)`, `τ_s = −ρQ(R_s c_s − R_t c_t)`.
    ///
    /// `P_L = (ρ/2)(C_p Δ_p² + C_t Δ_t² + C_s Δ_s²) + (ρ/2) f v²` with the incidence mismatches
    /// Δ (forward) `Δ_p = c_s − (R_s ω_p + v tan α_pi)`, `Δ_t = c_p − (R_p ω_t + v tan α_ti)`,
    /// `Δ_s = c_t − (R_t ω_s + v tan α_si)`; (reverse) `Δ_p = c_p − (R_p ω_p + v tan α_p)`,
    /// `Δ_t = c_t − (R_t ω_t + v tan α_t)`, `Δ_s = c_s − (R_s ω_s + v tan α_s)`.
    #[inline(always)]
    pub fn flow(&self, w_p: T, w_t: T, w_s: T, q: T) -> ConverterFlow<T> {
        let [rp, rt, rs] = self.r;
        let [tp, tt, ts] = self.tan_exit;
        let [tpi, tti, tsi] = self.tan_inlet;
        let v = q * self.inv_area;
        let (cp, ct, cs, dp, dt, ds, sgn) = if q >= T::zero() {
            let cp = rp * w_p + v * tp;
            let ct = rt * w_t + v * tt;
            let cs = rs * w_s + v * ts;
            let dp = cs - (rs * w_p + v * tpi);
            let dt = cp - (rp * w_t + v * tti);
            let ds = ct - (rt * w_s + v * tsi);
            (cp, ct, cs, dp, dt, ds, T::one())
        } else {
            let cp = rp * w_t + v * tti;
            let ct = rt * w_s + v * tsi;
            let cs = rs * w_p + v * tpi;
            let dp = cp - (rp * w_p + v * tp);
            let dt = ct - (rt * w_t + v * tt);
            let ds = cs - (rs * w_s + v * ts);
            (cp, ct, cs, dp, dt, ds, -T::one())
        };
        let half_rho = T::c(0.5) * self.rho;
        let [kp, kt, ks] = self.shock;
        let pressure_loss = half_rho * (kp * dp * dp + kt * dt * dt + ks * ds * ds)
            + half_rho * self.friction * v * v;
        // Moment-of-momentum fluxes through pump, turbine and stator.
        let h_p = rp * cp - rs * cs;
        let h_t = rt * ct - rp * cp;
        let h_s = rs * cs - rt * ct;
        let rho_q = self.rho * q;
        ConverterFlow {
            tau: [-rho_q * h_p, -rho_q * h_t, -rho_q * h_s],
            flow_rhs: self.rho * (w_p * h_p + w_t * h_t + w_s * h_s) - sgn * pressure_loss,
            pressure_loss,
        }
    }

    /// The coupled block `M [ω̇_p, ω̇_t, ω̇_s, Q̇]ᵀ = r` with diagonal inertias `d` (pump row, turbine row,
    /// stator row) supplied by the caller: `M = [[d_p,0,0,ρS_p],[0,d_t,0,ρS_t],[0,0,d_s,ρS_s],
    /// [ρS_p,ρS_t,ρS_s,ρL_f/A]]`.
    pub fn block(&self, d: [T; 3]) -> CoupledBlock<T> {
        CoupledBlock {
            d,
            b: self.shape.map(|s| self.rho * s),
            m: self.fluid_inertance,
        }
    }
}

/// The converter's arrow-shaped mass-matrix block (diagonal rotor inertias bordered by ρS).
#[derive(Clone, Copy, Debug)]
pub struct CoupledBlock<T> {
    pub d: [T; 3],
    pub b: [T; 3],
    pub m: T,
}

/// [`CoupledBlock`] factored once for one stator mode (block LDLᵀ: `1/d_i` and the inverse Schur
/// complement `1/(m − Σ b_i²/d_i)`). With the stator locked its row and column are removed.
#[derive(Clone, Copy, Debug)]
pub struct FactoredBlock<T> {
    pub inv_d: [T; 3],
    pub b: [T; 3],
    pub inv_schur: T,
    pub stator_free: bool,
}

impl<T: Real> CoupledBlock<T> {
    /// Factors the block for one stator mode. Returns `None` if it is not positive definite.
    pub fn factor(&self, stator_free: bool) -> Option<FactoredBlock<T>> {
        let rows = if stator_free { 3 } else { 2 };
        let mut schur = self.m;
        let mut inv_d = [T::zero(); 3];
        for i in 0..3 {
            if self.d[i] <= T::zero() {
                return None;
            }
            inv_d[i] = T::one() / self.d[i];
            if i < rows {
                schur -= self.b[i] * self.b[i] * inv_d[i];
            }
        }
        (schur > T::zero()).then(|| FactoredBlock {
            inv_d,
            b: self.b,
            inv_schur: T::one() / schur,
            stator_free,
        })
    }
}

impl<T: Real> FactoredBlock<T> {
    /// Solves `M [ω̇_p, ω̇_t, ω̇_s, Q̇] = [r_p, r_t, r_s, r_Q]` by the Schur complement on Q̇:
    /// `Q̇ = (r_Q − Σ b_i r_i/d_i) / (m − Σ b_i²/d_i)`, `ω̇_i = (r_i − b_i Q̇)/d_i`; with the stator locked
    /// `ω̇_s = 0` and `r_s` is ignored.
    #[inline(always)]
    pub fn solve(&self, r: [T; 4]) -> [T; 4] {
        let mut rq = r[3] - self.b[0] * r[0] * self.inv_d[0] - self.b[1] * r[1] * self.inv_d[1];
        if self.stator_free {
            rq -= self.b[2] * r[2] * self.inv_d[2];
        }
        let q_dot = rq * self.inv_schur;
        let w_s_dot = if self.stator_free {
            (r[2] - self.b[2] * q_dot) * self.inv_d[2]
        } else {
            T::zero()
        };
        [
            (r[0] - self.b[0] * q_dot) * self.inv_d[0],
            (r[1] - self.b[1] * q_dot) * self.inv_d[1],
            w_s_dot,
            q_dot,
        ]
    }
}

// ---------------------------------------------------------------------------------------------
// Steady states (host side, f64): the characteristic and the equilibria the scenarios start from
// ---------------------------------------------------------------------------------------------

/// A steady state of the converter at held pump and turbine speeds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SteadyConverter {
    /// Torus flow Q, m³/s.
    pub q: f64,
    /// Stator speed, rad/s (0 when locked).
    pub w_s: f64,
    /// Stator freewheeling (coupling range).
    pub stator_free: bool,
    /// τ_p, τ_t, τ_s, N m.
    pub tau: [f64; 3],
}

impl Converter<f64> {
    /// Stator speed at which a free stator carries no torque (`R_s c_s = R_t c_t`, forward flow):
    /// `ω_s = (R_t² ω_t + R_t v tan α_t − R_s v tan α_s) / R_s²`.
    fn free_stator_speed(&self, w_t: f64, q: f64) -> f64 {
        let [_, rt, rs] = self.r;
        let v = q * self.inv_area;
        (rt * rt * w_t + rt * v * self.tan_exit[1] - rs * v * self.tan_exit[2]) / (rs * rs)
    }

    /// Root of the steady flow equation `flow_rhs(Q) = 0` for Q > 0 (forward flow, ω_p > ω_t ≥ 0),
    /// with `w_s` either 0 (locked stator) or the torque-free speed (free stator).
    fn steady_flow(&self, w_p: f64, w_t: f64, stator_free: bool) -> Option<f64> {
        let g = |q: f64| {
            let w_s = if stator_free {
                self.free_stator_speed(w_t, q)
            } else {
                0.0
            };
            self.flow(w_p, w_t, w_s, q).flow_rhs
        };
        let lo = 1e-12;
        if g(lo) <= 0.0 {
            return None;
        }
        let mut hi = 1e-3;
        while g(hi) > 0.0 {
            hi *= 2.0;
            if hi > 10.0 {
                return None;
            }
        }
        let (lo, hi) = crate::model::solve::bisect(lo, hi, |q| g(q) > 0.0);
        Some(0.5 * (lo + hi))
    }

    /// Steady state at held speeds `w_p > w_t ≥ 0` (rad/s), stator mode resolved as in docs/model.md §2.3:
    /// locked while the reaction it must supply (`−τ_s` at steady state) is ≥ 0, free otherwise
    /// (then at the speed where it carries no torque, which must be ≥ 0).
    /// At `w_p == w_t` the steady state is Q = 0 with the stator free at ω_s = ω_t (docs/model.md §4).
    pub fn steady_state(&self, w_p: f64, w_t: f64) -> Option<SteadyConverter> {
        if w_p <= 0.0 || w_t < 0.0 || w_t > w_p {
            return None;
        }
        if !self.fluid {
            // Inertias only: no flow, no torque, the stator at rest (its inertia is on the hub).
            return Some(SteadyConverter {
                q: 0.0,
                w_s: 0.0,
                stator_free: false,
                tau: [0.0; 3],
            });
        }
        if w_t == w_p {
            return Some(SteadyConverter {
                q: 0.0,
                w_s: w_t,
                stator_free: true,
                tau: [0.0; 3],
            });
        }
        // Near coupling a locked stator may have no forward steady state at all (the shock loss at the
        // stator inlet exceeds the pump head): then the stator is free.
        if let Some(q) = self.steady_flow(w_p, w_t, false) {
            let f = self.flow(w_p, w_t, 0.0, q);
            if -f.tau[2] >= 0.0 {
                return Some(SteadyConverter {
                    q,
                    w_s: 0.0,
                    stator_free: false,
                    tau: f.tau,
                });
            }
        }
        match self.steady_flow(w_p, w_t, true) {
            Some(q) => {
                let w_s = self.free_stator_speed(w_t, q);
                let f = self.flow(w_p, w_t, w_s, q);
                (w_s >= 0.0).then_some(SteadyConverter {
                    q,
                    w_s,
                    stator_free: true,
                    tau: f.tau,
                })
            }
            // Within about 1 rpm of coupling the free stator's incidence loss exceeds the head at every
            // Q > 0, so the torque-free stator speed gives no root; the converter then carries
            // (next to) nothing, and the limit state Q = 0 is what a run starts from (it settles).
            None if w_t >= 0.99 * w_p => Some(SteadyConverter {
                q: 0.0,
                w_s: w_t,
                stator_free: true,
                tau: [0.0; 3],
            }),
            None => None,
        }
    }
}

/// One row of the converter's data sheet (scenario `characteristic`, docs/model.md §4).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct CharacteristicPoint {
    /// Speed ratio ω_t/ω_p.
    pub speed_ratio: f64,
    /// Torque ratio τ_t/(−τ_p) (turbine output over pump input).
    pub torque_ratio: f64,
    /// Capacity factor K = n_p/√T_p, rpm/√(N m).
    pub capacity_factor: f64,
    /// Efficiency η = speed ratio × torque ratio.
    pub efficiency: f64,
    /// Pump input torque −τ_p, N m.
    pub pump_torque: f64,
    /// Torus flow Q, m³/s.
    pub flow: f64,
    /// Stator freewheeling.
    pub stator_free: bool,
}

/// The steady characteristic at pump speed `pump_rpm` over the given speed ratios (each in [0, 1)).
pub fn characteristic(
    conv: &Converter<f64>,
    pump_rpm: f64,
    speed_ratios: &[f64],
) -> Vec<Option<CharacteristicPoint>> {
    let w_p = rpm_to_rad_s(pump_rpm);
    speed_ratios
        .iter()
        .map(|&sr| {
            let s = conv.steady_state(w_p, sr * w_p)?;
            let t_pump = -s.tau[0];
            let tr = s.tau[1] / t_pump;
            Some(CharacteristicPoint {
                speed_ratio: sr,
                torque_ratio: tr,
                capacity_factor: pump_rpm / t_pump.sqrt(),
                efficiency: sr * tr,
                pump_torque: t_pump,
                flow: s.q,
                stator_free: s.stator_free,
            })
        })
        .collect()
}

/// The coupling point at pump speed `pump_rpm`: the speed ratio `SR_c = ω_t/ω_p` above which the
/// stator freewheels (docs/model.md §2.3). Below it the locked stator supplies a reaction
/// `−τ_s ≥ 0` and the torque ratio is above 1; at `SR_c` that reaction falls through zero, the
/// one-way clutch releases, and above it the free stator carries no torque (TR = 1).
///
/// Found by bisection on the stator mode of the steady state ([`Converter::steady_state`]) over
/// `[0, 0.999]`, so it needs no locked-stator steady state above `SR_c`, which some fitted
/// geometries lack. `Some(0.0)` if the stator is already free at stall; `None` if it is still
/// locked at 0.999 or the steady state does not exist at stall.
pub fn coupling_point(conv: &Converter<f64>, pump_rpm: f64) -> Option<f64> {
    let w_p = rpm_to_rad_s(pump_rpm);
    let stator_locked = |sr: f64| conv.steady_state(w_p, sr * w_p).map(|s| !s.stator_free);
    match (stator_locked(0.0)?, stator_locked(0.999)) {
        (false, _) => Some(0.0),
        (true, Some(true)) => None,
        _ => {
            let (lo, hi) =
                crate::model::solve::bisect(0.0, 0.999, |sr| stator_locked(sr).unwrap_or(false));
            Some(0.5 * (lo + hi))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn conv() -> Converter<f64> {
        Converter::from_params(&ConverterParams::default())
    }

    /// The coupling point is where the steady state's stator releases: just below it the locked
    /// stator supplies a positive reaction and multiplies torque (TR > 1), just above it the stator
    /// is free and TR = 1 exactly; and it is the zero of the locked-stator reaction (the definition
    /// evaluated independently, where the locked-stator steady flow exists).
    #[test]
    fn the_coupling_point_is_where_the_stator_reaction_changes_sign() {
        let c = conv();
        let pump_rpm = 1500.0;
        let w_p = rpm_to_rad_s(pump_rpm);
        let sr_c = coupling_point(&c, pump_rpm).expect("a coupling point");
        let below = c.steady_state(w_p, (sr_c - 1e-6) * w_p).unwrap();
        let above = c.steady_state(w_p, (sr_c + 1e-6) * w_p).unwrap();
        assert!(!below.stator_free && above.stator_free);
        assert!(below.tau[1] / -below.tau[0] > 1.0);
        assert!((above.tau[1] / -above.tau[0] - 1.0).abs() < 1e-9);
        let reaction = |sr: f64| {
            let q = c.steady_flow(w_p, sr * w_p, false).unwrap();
            -c.flow(w_p, sr * w_p, 0.0, q).tau[2]
        };
        assert!(reaction(sr_c - 1e-6) > 0.0 && reaction(sr_c + 1e-6) < 0.0);
    }

    #[test]
    fn torques_sum_to_zero_in_both_flow_directions() {
        let c = conv();
        for &(wp, wt, ws, q) in &[
            (100.0, 40.0, 0.0, 0.03),
            (50.0, 120.0, 10.0, -0.02),
            (80.0, 80.0, 80.0, 1e-4),
        ] {
            let f = c.flow(wp, wt, ws, q);
            let sum: f64 = f.tau.iter().sum();
            let scale: f64 = f.tau.iter().map(|t| t.abs()).sum::<f64>().max(1e-12);
            assert!(
                sum.abs() < 1e-12 * scale.max(1.0),
                "τ sum {sum} for {:?}",
                f.tau
            );
        }
    }

    #[test]
    fn block_solve_matches_dense_solve() {
        let c = conv();
        let block = c.block([0.2347, 0.0547, 0.0041]);
        for &free in &[false, true] {
            let fb = block.factor(free).unwrap();
            let r = [12.0, -3.0, 0.7, 40.0];
            let x = fb.solve(r);
            let n = if free { 4 } else { 3 };
            let idx: Vec<usize> = if free {
                vec![0, 1, 2, 3]
            } else {
                vec![0, 1, 3]
            };
            let full = nalgebra::Matrix4::new(
                block.d[0], 0.0, 0.0, block.b[0], 0.0, block.d[1], 0.0, block.b[1], 0.0, 0.0,
                block.d[2], block.b[2], block.b[0], block.b[1], block.b[2], block.m,
            );
            let m = nalgebra::DMatrix::from_fn(n, n, |i, j| full[(idx[i], idx[j])]);
            let rhs = nalgebra::DVector::from_fn(n, |i, _| r[idx[i]]);
            let sol = m.lu().solve(&rhs).unwrap();
            for (k, &i) in idx.iter().enumerate() {
                assert!(
                    (sol[k] - x[i]).abs() < 1e-10 * (1.0 + sol[k].abs()),
                    "free={free} row {i}"
                );
            }
            if !free {
                assert_eq!(x[2], 0.0);
            }
        }
    }
}

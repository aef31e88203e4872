//! The converter test jig of thesis 3.1 (docs/model.md §4 "jig"): the pump driven by an input-torque profile,
//! the turbine through a spring-damper to a rotary load with a speed-dependent torque.
//!
//! It verifies the converter on its own: torque multiplication, coupling (stator free, no stator
//! torque), reversed flow in overrun, and the energy law of docs/model.md §2.2
//! `Σ T_ext·ω = d/dt(½ xᵀM x) + |Q|·P_L`. The thesis gives no jig data beyond the torque profile, so the
//! load (inertia, spring, quadratic drag) is chosen here so that each phase of the profile reaches its
//! steady regime: 100 N m settles near 2500 rpm pump speed in the coupling range.

use serde::{Deserialize, Serialize};

use crate::integrate::tableau::{rk4_finish, Rk4Work, RK4_B};
use crate::model::converter::{Converter, FactoredBlock};
use crate::model::params::ConverterParams;

/// The jig (all SI).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JigSettings {
    /// Rotary load inertia, kg m². Default 4.
    pub load_inertia: f64,
    /// Spring between turbine and load, N m/rad. Default 2000.
    pub spring_stiffness: f64,
    /// Damper between turbine and load, N m s/rad. Default 5.
    pub spring_damping: f64,
    /// Load torque `c_L ω_L |ω_L|`, N m s²/rad². Default 1.7e-3 (100 N m at ≈ 2300 rpm).
    pub load_coefficient: f64,
    /// Input torque profile: `[start time s, torque N m]`, piecewise constant. Default thesis 3.1
    /// with an engine-drag overrun: 0 for 5 s, 100 for 30 s, 200 for 25 s, −20 for 25 s, then 100.
    /// (The thesis's −200 N m reverses this converter's pump within a second: its reverse capacity
    /// at 3300 rpm turbine speed is only ≈ 40–90 N m; see docs/model.md §4.)
    pub profile: Vec<[f64; 2]>,
    /// End time, s. Default 120.
    pub end_s: f64,
    /// Step, s. Default 1e-4.
    pub dt_s: f64,
    /// Keep every n-th step in the returned samples. Default 100.
    pub sample_every: u64,
}

impl Default for JigSettings {
    fn default() -> Self {
        Self {
            load_inertia: 4.0,
            spring_stiffness: 2000.0,
            spring_damping: 5.0,
            load_coefficient: 1.7e-3,
            profile: vec![
                [0.0, 0.0],
                [5.0, 100.0],
                [35.0, 200.0],
                [60.0, -20.0],
                [85.0, 100.0],
            ],
            end_s: 120.0,
            dt_s: 1e-4,
            sample_every: 100,
        }
    }
}

impl JigSettings {
    /// Input torque at time t (piecewise constant).
    pub fn input_torque(&self, t: f64) -> f64 {
        self.profile
            .iter()
            .take_while(|p| p[0] <= t)
            .last()
            .map_or(0.0, |p| p[1])
    }
}

/// States: ω_p, ω_t, ω_s, Q, spring twist δ = θ_t − θ_L, ω_L.
const N: usize = 6;

struct JigPlant {
    conv: Converter<f64>,
    /// Converter block factored for stator locked / free.
    blocks: [FactoredBlock<f64>; 2],
    s: JigSettings,
}

/// What one evaluation exposes besides the derivative.
#[derive(Clone, Copy, Debug, Default)]
struct JigAux {
    tau: [f64; 3],
    t_in: f64,
    t_spring: f64,
    stator_reaction: f64,
    pressure_loss: f64,
}

impl JigPlant {
    fn rhs(&self, t: f64, y: &[f64], stator_free: bool, dy: &mut [f64]) -> JigAux {
        let w_s = if stator_free { y[2] } else { 0.0 };
        let f = self.conv.flow(y[0], y[1], w_s, y[3]);
        let t_in = self.s.input_torque(t);
        let t_spring = self.s.spring_stiffness * y[4] + self.s.spring_damping * (y[1] - y[5]);
        let block = &self.blocks[usize::from(stator_free)];
        let [a_p, a_t, a_s, q_dot] =
            block.solve([t_in + f.tau[0], -t_spring + f.tau[1], f.tau[2], f.flow_rhs]);
        dy[0] = a_p;
        dy[1] = a_t;
        dy[2] = a_s;
        dy[3] = q_dot;
        dy[4] = y[1] - y[5];
        dy[5] = (t_spring - self.s.load_coefficient * y[5] * y[5].abs()) / self.s.load_inertia;
        let stator_reaction = if stator_free {
            0.0
        } else {
            block.b[2] * q_dot - f.tau[2]
        };
        JigAux {
            tau: f.tau,
            t_in,
            t_spring,
            stator_reaction,
            pressure_loss: f.pressure_loss,
        }
    }

    /// Kinetic co-energy of the converter block `½ xᵀ M x`, x = [ω_p, ω_t, ω_s, Q].
    fn coenergy(&self, y: &[f64], p: &ConverterParams) -> f64 {
        let rho = p.density;
        let m = self.conv.fluid_inertance;
        let [sp, st, ss] = p.shape;
        0.5 * (p.i_pump * y[0] * y[0]
            + p.i_turbine * y[1] * y[1]
            + p.i_stator * y[2] * y[2]
            + m * y[3] * y[3])
            + rho * y[3] * (sp * y[0] + st * y[1] + ss * y[2])
    }
}

/// One kept sample of the jig run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct JigSample {
    pub t_s: f64,
    pub input_torque: f64,
    pub w_pump: f64,
    pub w_turbine: f64,
    pub w_stator: f64,
    pub flow: f64,
    /// τ_p, τ_t, τ_s.
    pub tau: [f64; 3],
    /// Torque the one-way clutch holds the stator with (0 while free), N m.
    pub stator_clutch_torque: f64,
    pub stator_free: bool,
}

impl JigSample {
    /// Turbine output over pump input torque, τ_t/(−τ_p).
    pub fn torque_ratio(&self) -> f64 {
        self.tau[1] / -self.tau[0]
    }
    pub fn speed_ratio(&self) -> f64 {
        self.w_turbine / self.w_pump
    }
}

/// The energy law over an interval (docs/model.md §2.2), J.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct EnergyBalance {
    /// ∫ Σ T_ext·ω dt (pump input, spring on the turbine; a locked stator does no work).
    pub work_in: f64,
    /// Change of ½ xᵀ M x.
    pub delta_coenergy: f64,
    /// ∫ |Q|·P_L dt.
    pub dissipated: f64,
    /// Energy removed when a free stator's speed is reset to 0 at locking.
    pub switch_loss: f64,
}

impl EnergyBalance {
    /// `work_in − ΔE − dissipated − switch_loss`, relative to the larger of |work_in| and the dissipation.
    pub fn relative_residual(&self) -> f64 {
        let r = self.work_in - self.delta_coenergy - self.dissipated - self.switch_loss;
        r.abs() / self.work_in.abs().max(self.dissipated.abs()).max(1e-300)
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct JigRun {
    pub samples: Vec<JigSample>,
    /// Energy law over `[energy_from_s, end]`.
    pub energy: EnergyBalance,
    pub energy_from_s: f64,
    pub energy_to_s: f64,
}

/// Runs the jig from rest; the energy balance is booked from `energy_window.0` to `energy_window.1`.
pub fn run_jig(conv: &ConverterParams, s: &JigSettings, energy_window: (f64, f64)) -> JigRun {
    let c = Converter::from_params(conv);
    let block = c.block([conv.i_pump, conv.i_turbine, conv.i_stator]);
    let plant = JigPlant {
        conv: c,
        blocks: [
            block.factor(false).expect("positive definite"),
            block.factor(true).expect("positive definite"),
        ],
        s: s.clone(),
    };
    let mut y = [0.0; N];
    let mut free = false;
    let mut w = Rk4Work::<f64>::new(N);
    let steps = (s.end_s / s.dt_s).round() as u64;
    let mut samples = Vec::with_capacity((steps / s.sample_every.max(1)) as usize + 1);
    let mut energy = EnergyBalance::default();
    let mut e_start = None;
    let mut e_end = 0.0;
    for step in 0..steps {
        let t = step as f64 * s.dt_s;
        let booking = t >= energy_window.0 && t < energy_window.1;
        if booking && e_start.is_none() {
            e_start = Some(plant.coenergy(&y, conv));
        }
        // Stator switches at the step boundary (docs/model.md §2.3).
        if free && y[2] <= 0.0 {
            if booking {
                energy.switch_loss += 0.5 * conv.i_stator * y[2] * y[2];
            }
            free = false;
            y[2] = 0.0;
        }
        let mut aux = plant.rhs(t, &y, free, &mut w.k1);
        if !free && aux.stator_reaction < 0.0 {
            free = true;
            aux = plant.rhs(t, &y, free, &mut w.k1);
        }
        if step % s.sample_every.max(1) == 0 {
            samples.push(JigSample {
                t_s: t,
                input_torque: aux.t_in,
                w_pump: y[0],
                w_turbine: y[1],
                w_stator: if free { y[2] } else { 0.0 },
                flow: y[3],
                tau: aux.tau,
                stator_clutch_torque: aux.stator_reaction,
                stator_free: free,
            });
        }
        // External power and dissipation, by the RK4 weights of the stages.
        let power = |y: &[f64], a: &JigAux| {
            (
                a.t_in * y[0] - a.t_spring * y[1],
                y[3].abs() * a.pressure_loss,
            )
        };
        let (p1, d1) = power(&y, &aux);
        let (mut p_sum, mut d_sum) = (RK4_B[0] * p1, RK4_B[0] * d1);
        let f = free;
        rk4_finish(t, s.dt_s, &mut y, &mut w, |k, ts, ys, ks| {
            let a = plant.rhs(ts, ys, f, ks);
            let (p, d) = power(ys, &a);
            p_sum += RK4_B[k] * p;
            d_sum += RK4_B[k] * d;
        });
        if booking {
            energy.work_in += s.dt_s * p_sum;
            energy.dissipated += s.dt_s * d_sum;
            e_end = plant.coenergy(&y, conv);
        }
    }
    energy.delta_coenergy = e_end - e_start.unwrap_or(e_end);
    JigRun {
        samples,
        energy,
        energy_from_s: energy_window.0,
        energy_to_s: energy_window.1.min(s.end_s),
    }
}

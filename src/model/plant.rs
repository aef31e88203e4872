//! The assembled driveline of docs/model.md §1: state layout, right-hand side and mode switches.
//!
//! [`Plant`] is the compiled, SI, integrator-precision form of [`DrivelineParams`] plus the scenario's
//! inputs (speed reference, grade). The RHS is written once, generic over [`Real`], and mirrored
//! one-to-one in `shaders/plant.wgsl` (`driveline_rhs`, `stator_lock`, `engage`, `mode_switch`)
//! and `shaders/step.wgsl` (the step loop).
//!
//! Coupled rotors (docs/model.md §2.1, 2.2): the engine rotor `J_ep = J_e + I_p` is the pump row and the turbine
//! hub `J_0 = I_t + J_in` the turbine row of the converter block; with the clutch stuck the plate joins
//! the pump row (`J_ep + J_c`). The four blocks (stick × stator mode) are factored once here.

use crate::error::ParamError;
use crate::model::chain::{Chain, Vehicle};
use crate::model::clutch::LockupClutch;
use crate::model::control::{Eccc, Governor};
use crate::model::converter::{Converter, FactoredBlock};
use crate::model::damper::Damper;
use crate::model::engine::Engine;
use crate::model::params::{ConverterModel, DrivelineParams};
use crate::real::Real;

/// Indices of the state vector (docs/model.md §1): crank phase, engine rotor, plate, damper twist, turbine hub,
/// stator, torus flow; then one (twist, output speed) pair per chain connection; then vehicle speed,
/// the controller's two filters and integrator, the governor's two lags and integrator.
pub mod idx {
    pub const THETA: usize = 0;
    pub const W_P: usize = 1;
    pub const W_C: usize = 2;
    pub const PHI: usize = 3;
    pub const W_T: usize = 4;
    pub const W_S: usize = 5;
    pub const Q: usize = 6;
    /// First chain entry: connection j has its twist at `CHAIN + 2j` and its output rotor's speed at
    /// `CHAIN + 2j + 1` (rotor j + 1; rotor 0 is the turbine hub at `W_T`).
    pub const CHAIN: usize = 7;
}

/// Positions after the chain, which depend on its length.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    pub connections: usize,
}

impl Layout {
    pub fn twist(&self, j: usize) -> usize {
        idx::CHAIN + 2 * j
    }
    /// Speed of rotor `r` (0 = turbine hub).
    pub fn rotor_speed(&self, r: usize) -> usize {
        if r == 0 {
            idx::W_T
        } else {
            idx::CHAIN + 2 * (r - 1) + 1
        }
    }
    pub fn vehicle_speed(&self) -> usize {
        idx::CHAIN + 2 * self.connections
    }
    pub fn w_p_filtered(&self) -> usize {
        self.vehicle_speed() + 1
    }
    pub fn w_t_filtered(&self) -> usize {
        self.vehicle_speed() + 2
    }
    pub fn slip_integrator(&self) -> usize {
        self.vehicle_speed() + 3
    }
    pub fn governor_lag1(&self) -> usize {
        self.vehicle_speed() + 4
    }
    pub fn governor_lag2(&self) -> usize {
        self.vehicle_speed() + 5
    }
    pub fn governor_integrator(&self) -> usize {
        self.vehicle_speed() + 6
    }
    pub fn len(&self) -> usize {
        self.vehicle_speed() + 7
    }
    pub fn rim(&self) -> usize {
        self.rotor_speed(self.connections)
    }
    /// Names of the states, for traces and diagnostics.
    pub fn names(&self) -> Vec<String> {
        let mut n: Vec<String> = ["theta", "w_p", "w_c", "phi", "w_t", "w_s", "Q"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        for j in 0..self.connections {
            n.push(format!("twist_{j}"));
            n.push(format!("w_rotor{}", j + 1));
        }
        for s in [
            "v", "w_p_filt", "w_t_filt", "x_i", "gov_lag1", "gov_lag2", "x_g",
        ] {
            n.push(s.to_string());
        }
        n
    }
}

/// Per-instance discrete modes, switched at step boundaries and at switches located within a step
/// (docs/model.md §2.3, 2.4, 7).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Modes<T> {
    /// Lock-up clutch stuck (plate part of the engine rotor).
    pub stick: bool,
    /// Slip direction d = ±1 latched at breakaway.
    pub slip_dir: T,
    /// Stator freewheeling.
    pub stator_free: bool,
}

/// A mode switch located within a step (docs/model.md §7, `integrate::events`): the step is cut
/// there, and the next sub-step starts by making it (`Plant::begin_step`'s `at`; a revolution
/// boundary has nothing to make), whatever the sign test at the located point says (within
/// rounding it is on the switching surface). Codes 1–5 are the device's (`shaders/step.wgsl`,
/// `locate_event`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModeEvent {
    /// A slipping clutch's slip reaches 0: it sticks if the command is positive.
    Engage = 1,
    /// A free stator's speed reaches 0: it locks.
    StatorLock = 2,
    /// A stuck clutch's joint torque reaches its capacity: it slips.
    Breakaway = 3,
    /// A locked stator's reaction reaches 0: it frees.
    StatorFree = 4,
    /// θ reaches a multiple of 2π: a revolution boundary (no switch; the sub-step ends there).
    Revolution = 5,
}

/// The engine speed reference of the governor: `ω_ref(t) = ω_0 + rate·min(t, t_ramp)` (rad/s).
#[derive(Clone, Copy, Debug)]
pub struct SpeedReference<T> {
    pub w0: T,
    pub rate: T,
    pub t_ramp: T,
}

impl<T: Real> SpeedReference<T> {
    #[inline(always)]
    pub fn at(&self, t: T) -> T {
        self.w0 + self.rate * t.min(self.t_ramp)
    }
}

/// A tip-in's road-load step (docs/model.md §4 "tip_in"): from `t_step` the grade force and the
/// governor's feedforward move linearly over `1/inv_rise` seconds by `d_grade_force` (N) and
/// `d_torque` (N m), `r(t) = clamp((t − t_step)·inv_rise, 0, 1)`; `F_road += r ΔF_grade`,
/// `T_m = clamp(x_g + r ΔT + K_g,P (ω_ref − ω̄_g), 0, T_wot)`. All zero (no step) outside a tip-in:
/// adding `0·r` leaves the steady and ramp scenarios' arithmetic unchanged.
#[derive(Clone, Copy, Debug, Default)]
pub struct LoadStep<T> {
    pub t_step: T,
    pub inv_rise: T,
    pub d_grade_force: T,
    pub d_torque: T,
}

impl<T: Real> LoadStep<T> {
    /// The step's progress r(t) ∈ [0, 1].
    #[inline(always)]
    pub fn fraction(&self, t: T) -> T {
        ((t - self.t_step) * self.inv_rise)
            .max(T::zero())
            .min(T::one())
    }
}

/// Algebraic quantities of one RHS evaluation, used by mode switches, metrics and traces.
#[derive(Clone, Copy, Debug, Default)]
pub struct Aux<T> {
    /// Combustion torque T_e, N m.
    pub t_e: T,
    /// Mean engine torque T_m (governor output), N m.
    pub t_m: T,
    /// Clutch command u.
    pub u: T,
    /// Torque through the lock-up clutch, N m (slip: the friction law; stick: the joint torque T_req).
    pub t_lu: T,
    /// Damper torque T_d, N m.
    pub t_d: T,
    /// Fluid torques on pump, turbine, stator, N m.
    pub tau: [T; 3],
    /// Torque of both side shafts T_ss, N m.
    pub t_ss: T,
    /// Engine rotor acceleration ω̇_p, rad/s².
    pub alpha_p: T,
    /// Governor speed reference ω_ref(t), rad/s.
    pub w_ref: T,
    /// Differential acceleration, rad/s².
    pub alpha_d: T,
    /// Differential speed ω_d, rad/s.
    pub w_d: T,
    /// sin 2θ, cos 2θ.
    pub sin2: T,
    pub cos2: T,
    /// Reaction a locked stator must supply, `T_s,ext = ρS_s Q̇ − τ_s`, N m (0 when free).
    pub stator_reaction: T,
    /// Pressure loss P_L, Pa.
    pub pressure_loss: T,
    /// Torus flow rate derivative Q̇, m³/s².
    pub q_dot: T,
}

/// The compiled driveline of one instance.
#[derive(Clone, Debug)]
pub struct Plant<T> {
    pub engine: Engine<T>,
    pub converter: Converter<T>,
    pub clutch: LockupClutch<T>,
    pub damper: Damper<T>,
    pub chain: Chain<T>,
    pub vehicle: Vehicle<T>,
    pub controller: Eccc<T>,
    pub governor: Governor<T>,
    pub speed_ref: SpeedReference<T>,
    /// The tip-in's load step (zero outside a tip-in).
    pub load_step: LoadStep<T>,
    /// J_ep = J_e + I_p, kg m².
    pub j_ep: T,
    /// Converter blocks factored per mode, index `2·stick + stator_free`.
    pub blocks: [FactoredBlock<T>; 4],
    pub layout: Layout,
    /// α_ref of N_abs, rad/s².
    pub alpha_ref: T,
    /// Speed ratio of each measurement location (engine, input, differential, rim) to the engine at
    /// zero slip: the order analysis integrates `ω_x − r_x ω_ref`, small in magnitude, so that f32
    /// sums keep the order-2 content of slow locations (metrics::stage_integrands).
    pub location_ratio: [T; 4],
    /// Slip (rad/s) the downstream locations are referred to: `d_x = ω_x − r_x (ω_ref − s_ref)` for the
    /// input, differential and rim. Set by the scenario to the equilibrium slip (0 by default).
    pub reference_slip: T,
    /// The engine orders the metrics analyse (`[sweep] orders`; the default list unless the run sets it).
    pub orders: crate::orders::OrderSet,
}

impl Plant<f64> {
    /// Compiles validated parameters with the scenario's speed reference, on a flat road: the
    /// scenario sets the grade (sin χ) from the equilibrium it finds with this plant
    /// ([`crate::model::equilibrium::equilibrium`], [`Vehicle::at_grade`]).
    ///
    /// Fails only if the converter's mass matrix is not positive definite in floating point:
    /// validation refuses that with its bound ([`crate::model::params::ConverterParams::check_mass_matrix`]),
    /// but within a few ulps of the bound the factorisation's rounding can still decide it.
    pub fn compile(
        p: &DrivelineParams,
        speed_ref: SpeedReference<f64>,
    ) -> Result<Self, ParamError> {
        let converter = Converter::from_params(&p.converter);
        let clutch = LockupClutch::from_params(&p.clutch);
        let chain = Chain::from_params(p);
        let j_ep = p.engine.inertia + p.converter.i_pump;
        // The turbine row; with the converter as inertias only the stator turns with the hub
        // (thesis ch. 4), so its inertia joins it and the total inertia is the dynamic model's.
        let j_0 = chain.inertia[0]
            + match p.converter.model {
                ConverterModel::Dynamic => 0.0,
                ConverterModel::Inertias => p.converter.i_stator,
            };
        let block = |stick: bool| {
            converter.block([
                j_ep + if stick { clutch.plate_inertia } else { 0.0 },
                j_0,
                p.converter.i_stator,
            ])
        };
        let factor = |stick: bool, free: bool| {
            block(stick).factor(free).ok_or_else(|| ParamError::Inconsistent {
                path: "converter.density".into(),
                reason: format!(
                    "the converter's mass matrix is not positive definite (stick {stick}, stator free {free}): \
                     ρ = {} kg/m³ lies within rounding of its bound (see the bound `converter.density` \
                     states when it is clearly above)",
                    p.converter.density
                ),
            })
        };
        let layout = Layout {
            connections: chain.connections.len(),
        };
        let blocks = [
            factor(false, false)?,
            factor(false, true)?,
            factor(true, false)?,
            factor(true, true)?,
        ];
        Ok(Self {
            engine: Engine::from_params(&p.engine),
            converter,
            clutch,
            damper: Damper::from_params(&p.damper),
            vehicle: Vehicle::from_params(&p.vehicle, p.wheels.radius, 0.0),
            controller: Eccc::from_params(&p.controller, p.clutch.capacity),
            governor: Governor::from_params(&p.governor),
            speed_ref,
            load_step: LoadStep::default(),
            j_ep,
            blocks,
            layout,
            location_ratio: [
                1.0,
                1.0,
                1.0 / (ratio_to(&chain, chain.diff_rotor) * chain.diff_factor),
                1.0 / chain.total_ratio(),
            ],
            chain,
            alpha_ref: p.metrics.alpha_ref,
            reference_slip: 0.0,
            orders: crate::orders::OrderSet::default(),
        })
    }

    /// The same plant in another precision (the CPU f32 mirror of the device).
    pub fn cast<T: Real>(&self) -> Plant<T> {
        let fb = |b: &FactoredBlock<f64>| FactoredBlock {
            inv_d: b.inv_d.map(T::c),
            b: b.b.map(T::c),
            inv_schur: T::c(b.inv_schur),
            stator_free: b.stator_free,
        };
        Plant {
            engine: self.engine.cast(),
            converter: self.converter.cast(),
            clutch: self.clutch.cast(),
            damper: self.damper.cast(),
            chain: self.chain.cast(),
            vehicle: self.vehicle.cast(),
            controller: self.controller.cast(),
            governor: self.governor.cast(),
            speed_ref: SpeedReference {
                w0: T::c(self.speed_ref.w0),
                rate: T::c(self.speed_ref.rate),
                t_ramp: T::c(self.speed_ref.t_ramp),
            },
            load_step: LoadStep {
                t_step: T::c(self.load_step.t_step),
                inv_rise: T::c(self.load_step.inv_rise),
                d_grade_force: T::c(self.load_step.d_grade_force),
                d_torque: T::c(self.load_step.d_torque),
            },
            j_ep: T::c(self.j_ep),
            blocks: [
                fb(&self.blocks[0]),
                fb(&self.blocks[1]),
                fb(&self.blocks[2]),
                fb(&self.blocks[3]),
            ],
            layout: self.layout,
            alpha_ref: T::c(self.alpha_ref),
            location_ratio: self.location_ratio.map(T::c),
            reference_slip: T::c(self.reference_slip),
            orders: self.orders,
        }
    }
}

/// Product of the connection ratios from the turbine hub to rotor `r`.
fn ratio_to(chain: &Chain<f64>, r: usize) -> f64 {
    chain.connections[..r].iter().map(|c| c.ratio).product()
}

impl<T: Real> Plant<T> {
    /// Right-hand side `ẏ = f(t, y)` for fixed modes; returns the algebraic quantities.
    pub fn rhs(&self, t: T, y: &[T], m: &Modes<T>, dy: &mut [T]) -> Aux<T> {
        let l = &self.layout;
        let w_p = y[idx::W_P];
        let w_c = if m.stick { w_p } else { y[idx::W_C] };
        let w_t = y[idx::W_T];
        let w_s = if m.stator_free {
            y[idx::W_S]
        } else {
            T::zero()
        };
        let q = y[idx::Q];

        // Governor (docs/model.md §4): two lags on ω_p, PI on the lagged speed. The full-load clamp uses the
        // lagged (mean) speed: the full-load curve is a mean-value map.
        let g = &self.governor;
        let (lag1, lag2) = (y[l.governor_lag1()], y[l.governor_lag2()]);
        let w_ref = self.speed_ref.at(t);
        let tip = self.load_step.fraction(t);
        let (t_m, dx_g) = self.governor_torque(tip, w_ref, y);
        dy[l.governor_lag1()] = (w_p - lag1) * g.inv_tau;
        dy[l.governor_lag2()] = (lag1 - lag2) * g.inv_tau;
        dy[l.governor_integrator()] = dx_g;

        // Engine (docs/model.md §2.1).
        let (t_e, sin2, cos2) = self.engine.torque(y[idx::THETA], w_p, t_m);

        // Slip controller (docs/model.md §3).
        let c = &self.controller;
        let (w_pf, w_tf) = (y[l.w_p_filtered()], y[l.w_t_filtered()]);
        let s_req = c.setpoint_rpm(lag2, t_m);
        let (u, dx_i) = c.command(w_pf, w_tf, y[l.slip_integrator()], t_m, s_req);
        dy[l.w_p_filtered()] = (w_p - w_pf) * c.inv_tau_f;
        dy[l.w_t_filtered()] = (w_t - w_tf) * c.inv_tau_f;
        dy[l.slip_integrator()] = dx_i;

        // Damper (docs/model.md §2.5) and lock-up clutch (docs/model.md §2.4).
        let phi_dot = w_c - w_t;
        let t_d = self.damper.torque(y[idx::PHI], phi_dot);
        let t_slip = if m.stick {
            T::zero()
        } else {
            self.clutch.slip_torque(u, w_p - w_c, m.slip_dir)
        };

        // Converter fluid (docs/model.md §2.2).
        let flow = self.converter.flow(w_p, w_t, w_s, q);

        // Chain (docs/model.md §2.6, 2.7): connection torques, then each rotor's external torque.
        let ch = &self.chain;
        let n = l.connections;
        let mut t_conn_prev = T::zero(); // torque of the connection feeding the current rotor
        let mut hub_load = T::zero();
        let mut t_ss = T::zero();
        let mut alpha_d = T::zero();
        let mut w_d = T::zero();
        for j in 0..n {
            let con = &ch.connections[j];
            let w_in = y[l.rotor_speed(j)];
            let w_out = y[l.rotor_speed(j + 1)];
            let rate = w_in * con.inv_ratio - w_out;
            let t_j = con.torque(y[l.twist(j)], rate);
            dy[l.twist(j)] = rate;
            if j == 0 {
                hub_load = t_j * con.inv_ratio;
            } else {
                // Rotor j (j ≥ 1) is driven by connection j − 1 and loaded by connection j.
                let a = (t_conn_prev - t_j * con.inv_ratio) * ch.inv_inertia[j];
                dy[l.rotor_speed(j)] = a;
                if j == ch.diff_rotor {
                    alpha_d = a * ch.inv_diff_factor;
                    w_d = w_in * ch.inv_diff_factor;
                }
            }
            if j == n - 1 {
                t_ss = t_j;
            }
            t_conn_prev = t_j;
        }
        // Rim and vehicle.
        let veh = &self.vehicle;
        let w_rim = y[l.rim()];
        let v = y[l.vehicle_speed()];
        if veh.rigid_tyres {
            let a_rim = (t_ss
                - veh.wheel_radius
                    * (veh.road_force(veh.wheel_radius * w_rim)
                        + tip * self.load_step.d_grade_force))
                * ch.inv_inertia[n];
            dy[l.rim()] = a_rim;
            dy[l.vehicle_speed()] = veh.wheel_radius * a_rim;
        } else {
            let t_tyre = veh.tyre_torque(w_rim, v);
            dy[l.rim()] = (t_ss - t_tyre) * ch.inv_inertia[n];
            dy[l.vehicle_speed()] = (t_tyre * veh.inv_wheel_radius
                - (veh.road_force(v) + tip * self.load_step.d_grade_force))
                * veh.inv_mass;
        }

        // Coupled block [ω̇_p, ω̇_t, ω̇_s, Q̇] (docs/model.md §2.1–2.3).
        let pump_ext = if m.stick { t_e - t_d } else { t_e - t_slip };
        let block = &self.blocks[2 * usize::from(m.stick) + usize::from(m.stator_free)];
        let [a_p, a_t, a_s, q_dot] = block.solve([
            pump_ext + flow.tau[0],
            t_d - hub_load + flow.tau[1],
            flow.tau[2],
            flow.flow_rhs,
        ]);
        dy[idx::THETA] = w_p;
        dy[idx::W_P] = a_p;
        dy[idx::W_C] = if m.stick {
            a_p
        } else {
            (t_slip - t_d) * self.clutch.inv_plate_inertia
        };
        dy[idx::PHI] = phi_dot;
        dy[idx::W_T] = a_t;
        dy[idx::W_S] = a_s;
        dy[idx::Q] = q_dot;
        if ch.diff_rotor == 0 {
            alpha_d = a_t * ch.inv_diff_factor;
            w_d = w_t * ch.inv_diff_factor;
        }

        let t_lu = if m.stick {
            t_d + self.clutch.plate_inertia * a_p
        } else {
            t_slip
        };
        let stator_reaction = if m.stator_free {
            T::zero()
        } else {
            block.b[2] * q_dot - flow.tau[2]
        };
        Aux {
            t_e,
            t_m,
            u,
            t_lu,
            t_d,
            tau: flow.tau,
            t_ss,
            alpha_p: a_p,
            w_ref,
            alpha_d,
            w_d,
            sin2,
            cos2,
            stator_reaction,
            pressure_loss: flow.pressure_loss,
            q_dot,
        }
    }

    /// Mode switches at a step boundary (docs/model.md §2.3, 2.4), then the first RK4 stage `k1 = f(t, y)` in
    /// the final modes:
    /// 1. a free stator whose speed fell to 0 locks;
    /// 2. a slipping clutch whose slip changed sign (`d·s ≤ 0`) merges plate and engine rotor
    ///    (`ω = (J_ep ω_p + J_c ω_c)/(J_ep + J_c)`) and tentatively sticks;
    /// 3. a stuck clutch whose joint torque `T_req = T_d + J_c ω̇_p` exceeds `u·T_lu,max` slips with
    ///    `d = sgn T_req`;
    /// 4. a locked stator whose reaction `ρS_s Q̇ − τ_s` would be negative frees.
    ///
    /// `at` is a switch located within the previous step (`integrate::events`), made here even if its
    /// sign test fails by rounding.
    ///
    /// Returns the evaluation's algebraic quantities and the energy the switches removed (J), which the
    /// energy balance books as dissipation.
    ///
    /// The shader takes this apart into iterations of its step loop (`stator_lock`, `engage`,
    /// `mode_switch` in `shaders/plant.wgsl`): the same switches in the same order, with the
    /// engagement decided from the step-start RHS's command, which equals `can_transmit`'s.
    pub fn begin_step(
        &self,
        t: T,
        y: &mut [T],
        m: &mut Modes<T>,
        k1: &mut [T],
        at: Option<ModeEvent>,
    ) -> (Aux<T>, T) {
        let located = |e: ModeEvent| at == Some(e);
        let mut switch_loss = T::zero();
        if m.stator_free && (y[idx::W_S] <= T::zero() || located(ModeEvent::StatorLock)) {
            m.stator_free = false;
            switch_loss += T::c(0.5) * self.converter_stator_inertia() * y[idx::W_S] * y[idx::W_S];
            y[idx::W_S] = T::zero();
        }
        let slip = y[idx::W_P] - y[idx::W_C];
        if !self.clutch.bare_tanh
            && !m.stick
            && (m.slip_dir * slip <= T::zero() || located(ModeEvent::Engage))
        {
            if self.can_transmit(t, y) {
                let (jp, jc) = (self.j_ep, self.clutch.plate_inertia);
                let w = (jp * y[idx::W_P] + jc * y[idx::W_C]) / (jp + jc);
                switch_loss += T::c(0.5) * jp * jc / (jp + jc) * slip * slip;
                y[idx::W_P] = w;
                y[idx::W_C] = w;
                m.stick = true;
            } else if slip != T::zero() {
                // An open clutch carries nothing: the direction simply follows the slip.
                m.slip_dir = slip.signum();
            }
        }
        let mut aux = self.rhs(t, y, m, k1);
        for _ in 0..2 {
            if m.stick
                && (aux.t_lu.abs() > aux.u * self.clutch.capacity || located(ModeEvent::Breakaway))
            {
                m.stick = false;
                m.slip_dir = if aux.t_lu >= T::zero() {
                    T::one()
                } else {
                    -T::one()
                };
            } else if !m.stator_free
                && (aux.stator_reaction < T::zero() || located(ModeEvent::StatorFree))
            {
                m.stator_free = true;
                y[idx::W_S] = T::zero();
            } else {
                break;
            }
            aux = self.rhs(t, y, m, k1);
        }
        (aux, switch_loss)
    }

    /// The slip setpoint s_req (rpm) at time `t` in state `y`: the controller's, at the governor's
    /// mean engine speed ω̄_g and mean engine torque T_m (as [`Self::rhs`] evaluates it).
    pub fn setpoint_rpm(&self, t: T, y: &[T]) -> T {
        let (t_m, _) = self.governor_at(t, y);
        self.controller
            .setpoint_rpm(y[self.layout.governor_lag2()], t_m)
    }

    /// Whether the governor is at full load at time `t` in state `y`: its output is clamped at the
    /// full-load curve, `T_m = T_wot(ω̄_g)` (docs/model.md §4). There the engine has no torque left
    /// to hold the speed reference; a steady window measured so is not at its operating point.
    pub fn at_full_load(&self, t: T, y: &[T]) -> bool {
        let (t_m, _) = self.governor_at(t, y);
        t_m >= self.engine.wot(y[self.layout.governor_lag2()])
    }

    /// [`Self::governor_torque`] at time `t`: against the speed reference ω_ref(t) and with the
    /// tip-in's progress r(t), as [`Self::rhs`] evaluates it.
    fn governor_at(&self, t: T, y: &[T]) -> (T, T) {
        self.governor_torque(self.load_step.fraction(t), self.speed_ref.at(t), y)
    }

    /// The governor's mean engine torque T_m and its integrator's rate in state `y` against the
    /// speed reference `w_ref` (rad/s): PI on the lagged speed ω̄_g, clamped by the full-load curve
    /// at ω̄_g (docs/model.md §4); `tip` is the tip-in's progress r(t), whose feedforward
    /// `r ΔT` adds to the integrator ([`LoadStep`]).
    #[inline(always)]
    fn governor_torque(&self, tip: T, w_ref: T, y: &[T]) -> (T, T) {
        let l = &self.layout;
        let lag2 = y[l.governor_lag2()];
        self.governor.torque(
            y[l.governor_integrator()] + tip * self.load_step.d_torque,
            lag2,
            w_ref,
            self.engine.wot(lag2),
        )
    }

    /// Whether the clutch command is positive now (an open clutch never sticks).
    fn can_transmit(&self, t: T, y: &[T]) -> bool {
        let l = &self.layout;
        let lag2 = y[l.governor_lag2()];
        let (t_m, _) = self.governor_at(t, y);
        let (u, _) = self.controller.command(
            y[l.w_p_filtered()],
            y[l.w_t_filtered()],
            y[l.slip_integrator()],
            t_m,
            self.controller.setpoint_rpm(lag2, t_m),
        );
        u > T::zero()
    }

    fn converter_stator_inertia(&self) -> T {
        T::one() / self.blocks[1].inv_d[2]
    }
}

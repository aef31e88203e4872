//! On-line measurements (docs/model.md §5): integrands evaluated at every RK4 stage, summed per crank
//! revolution, then per window with compensated summation. Nothing stores a trajectory.
//!
//! A revolution (θ advancing by 2π from a multiple of 2π) is the unit of measurement: the order
//! analysis and the per-revolution slip error are defined over whole revolutions, and a ramp assigns
//! each revolution to the engine-speed window that contains its mean speed `Θ_rev/T_rev`.
//! Mirrored in `shaders/metrics.wgsl` (`add_integrands`, `close_revolution`); the occupancy counts
//! are declared once (`mode_counts!`) and generated into the shader.

use serde::Serialize;

use crate::model::plant::{idx, Aux, Modes, Plant};
use crate::orders::{OrderSet, SLOTS_PER_ORDER};
use crate::real::{Kahan, Real};
use crate::units::{rad_to_deg, RAD_S_TO_RPM};

/// Integrand indices. Each is accumulated as `∫ g dt` by the RK4 weights of the stages.
pub mod ig {
    /// 1 → elapsed time.
    pub const TIME: usize = 0;
    /// ω_p → crank angle Θ.
    pub const ANGLE: usize = 1;
    /// T_eo ω_p with T_eo = T_e − J_e ω̇_p → engine output energy.
    pub const E_ENGINE: usize = 2;
    /// T_ss ω_d → side-shaft energy.
    pub const E_SIDE_SHAFT: usize = 3;
    /// α_p, α_p², α_d, α_d².
    pub const A_P: usize = 4;
    pub const A_P2: usize = 5;
    pub const A_D: usize = 6;
    pub const A_D2: usize = 7;
    /// d_x ω_p for x = engine, transmission input, differential, rim, with d_x = ω_x − r_x ω_ref the
    /// location's speed less its share of the governor reference → ∫d_x dθ (mean removal).
    pub const W_DTH: usize = 8;
    /// ω_p cos 2θ, ω_p sin 2θ → ∫e^{−j2θ}dθ (mean removal).
    pub const C0: usize = 12;
    pub const S0: usize = 13;
    /// d_x ω_p cos 2θ, d_x ω_p sin 2θ for the four locations (pairs).
    pub const CS: usize = 14;
    /// u, ω_p − ω_t, τ_p, T_lu, T_m, |Q| P_L.
    pub const U: usize = 22;
    pub const SLIP: usize = 23;
    pub const TAU_P: usize = 24;
    pub const T_LU: usize = 25;
    pub const T_M: usize = 26;
    pub const LOSS: usize = 27;
    /// The integrands every run has.
    pub const BASE: usize = 28;
    /// The extra orders' integrands follow, [`crate::orders::SLOTS_PER_ORDER`] per order
    /// ([`super::order_integrands`]).
    pub const ORDERS: usize = BASE;
    /// Capacity of the integrand arrays: room for [`crate::orders::MAX_ORDERS`] extra orders (the
    /// device sizes its arrays to the batch's orders, [`super::integrand_count`]).
    pub const COUNT: usize = BASE + crate::orders::SLOTS_PER_ORDER * crate::orders::MAX_ORDERS;
}

/// Integrands in use with `orders`: the base ones and [`SLOTS_PER_ORDER`] per extra order.
pub fn integrand_count(orders: &OrderSet) -> usize {
    ig::BASE + SLOTS_PER_ORDER * orders.extra().len()
}

/// Measurement locations of the order analysis (thesis fig. 4.5/4.6).
pub const LOCATIONS: [&str; 4] = ["engine", "input", "differential", "rim"];

/// The integrands at one stage.
#[inline(always)]
pub fn stage_integrands<T: Real>(
    plant: &Plant<T>,
    y: &[T],
    aux: &Aux<T>,
    out: &mut [T; ig::COUNT],
) {
    let w_p = y[idx::W_P];
    let t_eo = aux.t_e - plant.engine.inertia * aux.alpha_p;
    // Order analysis on d_x = ω_x − r_x ω_ref: ω_ref has no order-2 content, so X_2 is unchanged, but
    // the integrands are ~100× smaller than ω_x ω_p and f32 sums keep the rim's small order 2.
    let r = &plant.location_ratio;
    let w_down = aux.w_ref - plant.reference_slip;
    let speeds = [
        w_p - r[0] * aux.w_ref,
        y[idx::W_T] - r[1] * w_down,
        aux.w_d - r[2] * w_down,
        y[plant.layout.rim()] - r[3] * w_down,
    ];
    out[ig::TIME] = T::one();
    out[ig::ANGLE] = w_p;
    out[ig::E_ENGINE] = t_eo * w_p;
    out[ig::E_SIDE_SHAFT] = aux.t_ss * aux.w_d;
    out[ig::A_P] = aux.alpha_p;
    out[ig::A_P2] = aux.alpha_p * aux.alpha_p;
    out[ig::A_D] = aux.alpha_d;
    out[ig::A_D2] = aux.alpha_d * aux.alpha_d;
    order_analysis_integrands(
        &plant.orders,
        y[idx::THETA],
        w_p,
        (aux.cos2, aux.sin2),
        &speeds,
        out,
    );
    out[ig::U] = aux.u;
    out[ig::SLIP] = w_p - y[idx::W_T];
    out[ig::TAU_P] = aux.tau[0];
    out[ig::T_LU] = aux.t_lu;
    out[ig::T_M] = aux.t_m;
    out[ig::LOSS] = y[idx::Q].abs() * aux.pressure_loss;
}

/// The order analysis's integrands at crank angle θ (rad) and engine speed ω_p (rad/s), for the
/// location speeds `d` (d_x = ω_x − r_x ω_ref, rad/s) with `(cos 2θ, sin 2θ)` already at hand: the
/// mean removal's `d_x ω_p`, order 2's `ω_p e^{j2θ}` and `d_x ω_p e^{j2θ}`, then every extra order's
/// ([`order_integrands`]).
#[inline(always)]
pub fn order_analysis_integrands<T: Real>(
    orders: &OrderSet,
    theta: T,
    w_p: T,
    (cos2, sin2): (T, T),
    d: &[T; 4],
    out: &mut [T; ig::COUNT],
) {
    let wc = w_p * cos2;
    let ws = w_p * sin2;
    out[ig::C0] = wc;
    out[ig::S0] = ws;
    for (k, &w) in d.iter().enumerate() {
        out[ig::W_DTH + k] = w * w_p;
        out[ig::CS + 2 * k] = w * wc;
        out[ig::CS + 2 * k + 1] = w * ws;
    }
    order_integrands(orders, theta, w_p, d, out);
}

/// The extra orders' integrands (docs/model.md §5): for each order k of [`OrderSet::extra`],
/// `ω_p cos kθ`, `ω_p sin kθ` and, per location, `d_x ω_p cos kθ`, `d_x ω_p sin kθ`.
///
/// `e^{jkθ}` is a whole power of the phasor `z = e^{j·m·θ/2}` (m = [`OrderSet::phasor_step_halves`]):
/// one sine and cosine per stage, then `z^{n+1} = z^n·z` (4 mul + 2 add) up to the highest order,
/// instead of a sine and cosine per order. θ ∈ [0, 4π) is continuous for a half order too
/// (`e^{j(k/2)·4π} = 1` at the wrap). Mirrored by the generated `add_order_integrands` of the device.
#[inline(always)]
pub fn order_integrands<T: Real>(
    orders: &OrderSet,
    theta: T,
    w_p: T,
    d: &[T; 4],
    out: &mut [T; ig::COUNT],
) {
    let extra = orders.extra();
    if extra.is_empty() {
        return;
    }
    let m = orders.phasor_step_halves();
    let (z_s, z_c) = (T::c(0.5 * m as f64) * theta).sin_cos();
    let (mut c, mut s, mut power) = (z_c, z_s, 1u32);
    for (e, &h) in extra.iter().enumerate() {
        while power < h / m {
            (c, s) = (c * z_c - s * z_s, s * z_c + c * z_s);
            power += 1;
        }
        let base = ig::ORDERS + SLOTS_PER_ORDER * e;
        let (wc, ws) = (w_p * c, w_p * s);
        out[base] = wc;
        out[base + 1] = ws;
        for (x, &dx) in d.iter().enumerate() {
            out[base + 2 + 2 * x] = dx * wc;
            out[base + 3 + 2 * x] = dx * ws;
        }
    }
}

/// The level of one order at one location, dB re 1 deg/s, from window sums `s` (by integrand
/// index): `X_k = (2/Θ)∫(d_x − d̄_x) e^{−jkθ} dθ`, `d̄_x = ∫d_x dθ / Θ`, with the order's integrands
/// `∫ω_p e^{jkθ}dt` at `c0`, `s0` and `∫d_x ω_p e^{jkθ}dt` at `cs`, `cs + 1`.
fn order_level(s: &impl Fn(usize) -> f64, loc: usize, c0: usize, s0: usize, cs: usize) -> f64 {
    let theta = s(ig::ANGLE);
    let w_mean = s(ig::W_DTH + loc) / theta;
    let re = s(cs) - w_mean * s(c0);
    let im = s(cs + 1) - w_mean * s(s0);
    let amp = 2.0 / theta * (re * re + im * im).sqrt();
    20.0 * rad_to_deg(amp).log10()
}

/// Declares the occupancy counts once: the [`ModeCounts`] fields, their Rust condition
/// ([`ModeCounts::record`]) and their WGSL condition (the shader's `record_mode_counts`, generated by
/// `integrate::gpu::codegen`), in slot order ([`MODE_COUNT_SLOTS`], the device's count arrays and
/// window blocks). The conditions are evaluated at a step start, with the bindings named in the
/// macro's head: the compiled plant, the modes, `|φ|` (rad), the state and the time (s). In WGSL the
/// same names are `m` (the shader's `Modes`), `phi`, `y`, `t` and the parameters `P(P_*)`.
macro_rules! mode_counts {
    (
        |$plant:ident, $m:ident, $phi:ident, $y:ident, $t:ident| {
            $( $(#[doc = $doc:literal])* $field:ident: $rust:expr => $wgsl:literal, )+
        }
    ) => {
        /// Step counts in each mode, taken at step starts (one field per line of `mode_counts!`).
        #[derive(Clone, Copy, Debug, Default, PartialEq)]
        pub struct ModeCounts {
            $( $(#[doc = $doc])* pub $field: u64, )+
        }

        /// The occupancy counts in slot order: name and WGSL condition (see `mode_counts!`).
        pub const MODE_COUNT_SLOTS: &[(&str, &str)] = &[ $( (stringify!($field), $wgsl), )+ ];

        impl ModeCounts {
            /// Counts this step start in every mode it is in.
            pub fn record<T: Real>(&mut self, plant: &Plant<T>, t: T, y: &[T], m: &Modes<T>) {
                let $plant = plant;
                let $m = m;
                let $phi = y[idx::PHI].abs();
                let ($y, $t) = (y, t);
                $( self.$field += u64::from($rust); )+
            }
            fn add(&mut self, o: &ModeCounts) {
                $( self.$field += o.$field; )+
            }
            /// The counts in slot order.
            pub fn slots(&self) -> [u64; MODE_COUNTS] {
                [ $( self.$field, )+ ]
            }
            /// The counts from their slots (e.g. read back from the device).
            pub fn from_slots(slots: [u64; MODE_COUNTS]) -> Self {
                let mut it = slots.into_iter();
                Self { $( $field: it.next().expect("one slot per count"), )+ }
            }
        }
    };
}

mode_counts! {
    |plant, m, phi, y, t| {
        /// Every step start.
        steps: true => "true",
        /// Lock-up clutch stuck.
        stick: m.stick => "m.stick",
        /// Stator freewheeling.
        stator_free: m.stator_free => "m.stator_free",
        /// |φ| > φ_1: damper stage 2 engaged.
        stage2: phi > plant.damper.phi1 => "phi > P(P_PHI1)",
        /// |φ| > φ_2: damper on its hard stop.
        end_stop: phi > plant.damper.phi2 => "phi > P(P_PHI2)",
        /// The governor clamped at the full-load curve (`Plant::at_full_load`).
        full_load: plant.at_full_load(t, y) => "at_full_load(t)",
    }
}

/// Number of occupancy counts (slots of [`ModeCounts`] per revolution and window, on the device too).
pub const MODE_COUNTS: usize = MODE_COUNT_SLOTS.len();

/// Sums over the revolution in progress (short: plain sums suffice; the window sums are compensated).
#[derive(Clone, Debug)]
pub struct RevolutionSums<T> {
    pub sums: [T; ig::COUNT],
    pub counts: ModeCounts,
}

impl<T: Real> Default for RevolutionSums<T> {
    fn default() -> Self {
        Self {
            sums: [T::zero(); ig::COUNT],
            counts: ModeCounts::default(),
        }
    }
}

impl<T: Real> RevolutionSums<T> {
    /// Adds one step's quadrature `dt·Σ_s b_s g_s`.
    #[inline(always)]
    pub fn add_step(&mut self, dt: T, weighted: &[T; ig::COUNT]) {
        for k in 0..ig::COUNT {
            self.sums[k] += dt * weighted[k];
        }
    }
    /// Mean engine speed over the revolution, rad/s.
    pub fn mean_speed(&self) -> T {
        self.sums[ig::ANGLE] / self.sums[ig::TIME]
    }
}

/// Compensated sums over a window of whole revolutions, plus the per-revolution slip statistics.
#[derive(Clone, Debug)]
pub struct WindowSums<T> {
    pub sums: [Kahan<T>; ig::COUNT],
    pub counts: ModeCounts,
    pub revolutions: u32,
    /// Per-revolution mean slip error e_r = mean(ω_p − ω_t)_r − s_req, rpm: Σe, Σe², max |e|.
    pub err_sum: T,
    pub err_sq: T,
    pub err_max: T,
}

impl<T: Real> Default for WindowSums<T> {
    fn default() -> Self {
        Self {
            sums: [Kahan::default(); ig::COUNT],
            counts: ModeCounts::default(),
            revolutions: 0,
            err_sum: T::zero(),
            err_sq: T::zero(),
            err_max: T::zero(),
        }
    }
}

impl<T: Real> WindowSums<T> {
    /// Closes one revolution into this window.
    pub fn add_revolution(&mut self, rev: &RevolutionSums<T>, slip_req_rpm: T) {
        for k in 0..ig::COUNT {
            self.sums[k].add(rev.sums[k]);
        }
        self.counts.add(&rev.counts);
        self.revolutions += 1;
        let e = rev.sums[ig::SLIP] / rev.sums[ig::TIME] * T::c(RAD_S_TO_RPM) - slip_req_rpm;
        self.err_sum += e;
        self.err_sq += e * e;
        self.err_max = self.err_max.max(e.abs());
    }

    /// The window's metrics (docs/model.md §5), or `None` for a window no revolution fell into.
    pub fn finish(
        &self,
        slip_req_rpm: f64,
        alpha_ref: f64,
        orders: &OrderSet,
    ) -> Option<WindowMetrics> {
        if self.revolutions == 0 {
            return None;
        }
        let s = |k: usize| self.sums[k].sum.f64();
        let time = s(ig::TIME);
        let theta = s(ig::ANGLE);
        let mean = |k: usize| s(k) / time;
        let rms_dev = |k: usize, k2: usize| (mean(k2) - mean(k) * mean(k)).max(0.0).sqrt();
        let (e_eng, e_ss) = (s(ig::E_ENGINE), s(ig::E_SIDE_SHAFT));
        let rms_p = rms_dev(ig::A_P, ig::A_P2);
        let rms_d = rms_dev(ig::A_D, ig::A_D2);
        // X_2 = (2/Θ)∫(d_x − d̄_x) e^{−j2θ} dθ, d̄_x = ∫d_x dθ / Θ (= the same with ω_x, since r_x ω_ref
        // carries no order 2); level re 1 deg/s.
        let level = |k: usize| order_level(&s, k, ig::C0, ig::S0, ig::CS + 2 * k);
        let levels = [level(0), level(1), level(2), level(3)];
        // Every listed order, location by location; order 2 from the same sums as `levels`.
        let order_levels_db = (0..4)
            .flat_map(|loc| {
                (0..orders.len()).map(move |i| match orders.extra_index(i) {
                    None => level(loc),
                    Some(e) => {
                        let b = ig::ORDERS + SLOTS_PER_ORDER * e;
                        order_level(&s, loc, b, b + 1, b + 2 + 2 * loc)
                    }
                })
            })
            .collect();
        let n = self.revolutions as f64;
        let err_mean = self.err_sum.f64() / n;
        let steps = self.counts.steps.max(1) as f64;
        Some(WindowMetrics {
            revolutions: self.revolutions,
            duration_s: time,
            mean_speed_rpm: theta / time * RAD_S_TO_RPM,
            fuel_index: e_eng / e_ss,
            loss_power_w: (e_eng - e_ss) / time,
            converter_loss_w: mean(ig::LOSS),
            nvh_index: rms_d / rms_p,
            nvh_abs: rms_d / alpha_ref,
            alpha_engine_rms: rms_p,
            alpha_diff_rms: rms_d,
            level_engine_db: levels[0],
            level_input_db: levels[1],
            level_diff_db: levels[2],
            level_rim_db: levels[3],
            isolation_input_db: levels[0] - levels[1],
            isolation_diff_db: levels[0] - levels[2],
            isolation_rim_db: levels[0] - levels[3],
            slip_mean_rpm: mean(ig::SLIP) * RAD_S_TO_RPM,
            slip_req_rpm,
            slip_err_mean_rpm: err_mean,
            slip_err_rms_rpm: (self.err_sq.f64() / n).sqrt(),
            slip_err_max_rpm: self.err_max.f64(),
            u_mean: mean(ig::U),
            engine_torque_mean: mean(ig::T_M),
            pump_torque_mean: -mean(ig::TAU_P),
            lockup_torque_mean: mean(ig::T_LU),
            stick_fraction: self.counts.stick as f64 / steps,
            stator_free_fraction: self.counts.stator_free as f64 / steps,
            stage2_fraction: self.counts.stage2 as f64 / steps,
            end_stop_fraction: self.counts.end_stop as f64 / steps,
            full_load_fraction: self.counts.full_load as f64 / steps,
            order_levels_db,
        })
    }
}

/// Metrics of one instance over one window (docs/model.md §5). Units in the names; levels in dB re 1 deg/s.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WindowMetrics {
    pub revolutions: u32,
    pub duration_s: f64,
    pub mean_speed_rpm: f64,
    /// F = ∫T_eo ω_p dt / ∫T_ss ω_d dt (signed energies; 1 = lossless).
    pub fuel_index: f64,
    /// P_eo − P_ss, W.
    pub loss_power_w: f64,
    /// Mean converter dissipation |Q|·P_L, W.
    pub converter_loss_w: f64,
    /// N = rms(α_d − ᾱ_d) / rms(α_p − ᾱ_p).
    pub nvh_index: f64,
    /// N_abs = rms(α_d − ᾱ_d) / α_ref.
    pub nvh_abs: f64,
    pub alpha_engine_rms: f64,
    pub alpha_diff_rms: f64,
    pub level_engine_db: f64,
    pub level_input_db: f64,
    pub level_diff_db: f64,
    pub level_rim_db: f64,
    pub isolation_input_db: f64,
    pub isolation_diff_db: f64,
    pub isolation_rim_db: f64,
    pub slip_mean_rpm: f64,
    pub slip_req_rpm: f64,
    /// Per-revolution mean slip minus setpoint: mean, rms and max |·| over the window's revolutions.
    pub slip_err_mean_rpm: f64,
    pub slip_err_rms_rpm: f64,
    pub slip_err_max_rpm: f64,
    pub u_mean: f64,
    pub engine_torque_mean: f64,
    /// Mean torque the pump takes from the engine rotor, −τ̄_p, N m.
    pub pump_torque_mean: f64,
    /// Mean torque through the lock-up clutch, N m.
    pub lockup_torque_mean: f64,
    pub stick_fraction: f64,
    pub stator_free_fraction: f64,
    /// Fraction of steps with |φ| > φ_1 (stage 2 engaged) and |φ| > φ_2 (hard stop).
    pub stage2_fraction: f64,
    pub end_stop_fraction: f64,
    /// Fraction of steps with the governor clamped at the full-load curve. Above 0 the engine had
    /// no torque left to hold its speed reference: a steady window is then not at its operating
    /// point (the engine lugs down), and the table leaves it out (`decide::table`).
    pub full_load_fraction: f64,
    /// Level of every listed order (`[sweep] orders`) at every location, dB re 1 deg/s: location by
    /// location, each over the orders ascending (the columns of [`OrderSet::columns`], after
    /// [`METRIC_COLUMNS`]).
    pub order_levels_db: Vec<f64>,
}

/// The CSV columns of [`WindowMetrics`], in the order of [`WindowMetrics::values`].
pub const METRIC_COLUMNS: [&str; 31] = [
    "revolutions",
    "duration_s",
    "mean_speed_rpm",
    "fuel_index",
    "loss_power_w",
    "converter_loss_w",
    "nvh_index",
    "nvh_abs",
    "alpha_engine_rms",
    "alpha_diff_rms",
    "level_engine_db",
    "level_input_db",
    "level_diff_db",
    "level_rim_db",
    "isolation_input_db",
    "isolation_diff_db",
    "isolation_rim_db",
    "slip_mean_rpm",
    "slip_req_rpm",
    "slip_err_mean_rpm",
    "slip_err_rms_rpm",
    "slip_err_max_rpm",
    "u_mean",
    "engine_torque_mean",
    "pump_torque_mean",
    "lockup_torque_mean",
    "stick_fraction",
    "stator_free_fraction",
    "stage2_fraction",
    "end_stop_fraction",
    "full_load_fraction",
];

impl WindowMetrics {
    /// The column names of [`WindowMetrics::columns`].
    pub fn columns_names() -> Vec<&'static str> {
        METRIC_COLUMNS.to_vec()
    }

    /// The values in the order of [`METRIC_COLUMNS`].
    pub fn values(&self) -> [f64; 31] {
        [
            self.revolutions as f64,
            self.duration_s,
            self.mean_speed_rpm,
            self.fuel_index,
            self.loss_power_w,
            self.converter_loss_w,
            self.nvh_index,
            self.nvh_abs,
            self.alpha_engine_rms,
            self.alpha_diff_rms,
            self.level_engine_db,
            self.level_input_db,
            self.level_diff_db,
            self.level_rim_db,
            self.isolation_input_db,
            self.isolation_diff_db,
            self.isolation_rim_db,
            self.slip_mean_rpm,
            self.slip_req_rpm,
            self.slip_err_mean_rpm,
            self.slip_err_rms_rpm,
            self.slip_err_max_rpm,
            self.u_mean,
            self.engine_torque_mean,
            self.pump_torque_mean,
            self.lockup_torque_mean,
            self.stick_fraction,
            self.stator_free_fraction,
            self.stage2_fraction,
            self.end_stop_fraction,
            self.full_load_fraction,
        ]
    }

    /// Column names and values in a fixed order (CSV export).
    pub fn columns(&self) -> Vec<(&'static str, f64)> {
        METRIC_COLUMNS.iter().copied().zip(self.values()).collect()
    }
}

/// How an instance ended. A numerical failure is an outcome, recorded and counted, never dropped.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum InstanceStatus {
    Completed,
    /// A state became NaN or infinite at time `t_s`; metrics of windows closed before it are kept.
    NonFinite {
        t_s: f64,
    },
    /// The run hit its time limit before its windows were filled.
    StepLimit {
        t_s: f64,
    },
    /// No equilibrium to start from (e.g. the load exceeds full-load torque).
    Infeasible {
        reason: String,
    },
}

impl InstanceStatus {
    pub fn label(&self) -> &'static str {
        match self {
            Self::Completed => "completed",
            Self::NonFinite { .. } => "non_finite",
            Self::StepLimit { .. } => "step_limit",
            Self::Infeasible { .. } => "infeasible",
        }
    }
}

/// The outcome of one instance: its status and one entry per window (`None`: no revolution in it).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct InstanceResult {
    pub status: InstanceStatus,
    pub windows: Vec<Option<WindowMetrics>>,
    /// Common-grid steps begun: the completed steps, plus one when the run ended inside a step, on
    /// a located event (a revolution boundary ends a window mid-step). Counted as
    /// [`Settling::steps`] is, so the measuring steps are the difference.
    pub steps: u64,
    /// A steady run's measuring start (`None`: a ramp, or the window never began).
    pub settle: Option<Settling>,
}

/// When a steady instance began measuring (`integrate::settle`; metrics.csv `settle_time_s`,
/// `settled`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Settling {
    /// Time of the revolution boundary the window starts at, s.
    pub time_s: f64,
    /// Adaptive settling: whether the instance had settled there (`false`: it reached the
    /// `settle_s` bound unsettled). `None` for a fixed settle.
    pub settled: Option<bool>,
    /// Common-grid steps begun when measuring started: the steps the instance settled for, the
    /// grid step the measuring start falls in counted as settling (`Integration::step` plus one
    /// when the start lies inside a step split at a located event). The manifest's instance-steps
    /// (`results::manifest::WorkCounts`) split there.
    pub steps: u64,
}

#[cfg(test)]
mod order_tests;

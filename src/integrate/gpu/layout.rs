//! Device layout: one list of parameter fields yields both the flat f32 parameter block of each
//! instance and the offsets (`P_*`) the shader header declares ([`DeviceLayout::constants`], emitted
//! by `shader.rs`), so the two sides cannot drift apart. The state block (`S_*`, `W_*`), the state
//! indices (`I_*`) and the integrand indices (`IG_*`) are derived the same way from the Rust
//! definitions. Only layout, offsets and packing live here: the generated WGSL is in `codegen.rs`,
//! the host/device contract in `contract.rs`.
//!
//! Everything on the device is a flat `array<f32>` (or `array<u32>` for counters): no structs, so no
//! WGSL alignment rules to mirror.

use crate::metrics::{ig, integrand_count, ModeCounts, WindowSums, MODE_COUNTS};
use crate::model::engine::WOT_POINTS;
use crate::model::plant::{idx, Layout, Plant};
use crate::orders::OrderSet;
use crate::real::Kahan;
use crate::scenario::{Instance, Schedule};
use crate::units::rpm_to_rad_s;

/// How the shader reads an instance's parameters: the tuned form, or the form it replaced, kept so
/// that `sweep bench --ablation` can measure the difference in one run (issue 7).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ShaderVariant {
    /// Parameters copied into a private array once per dispatch; constant-index reads after that
    /// (on llvmpipe they stay in registers or the stack, not gathers from the storage buffer).
    #[default]
    PrivateParams,
    /// Every parameter read is a storage-buffer load `params[instance·P_STRIDE + k]`.
    StorageParams,
}

/// Threads per workgroup (`WORKGROUP_SIZE` in the shader header).
pub const WORKGROUP_SIZE: u32 = 32;
/// u32 counters per instance: step, status, measuring, loop iterations of the last dispatch, and
/// the steps begun at the measuring start (`metrics::Settling::steps`).
pub const CONTROL_STRIDE: usize = 5;
/// The longest chunk the host sizes: iterations of the shader's inner loop between two chunk ends
/// (`Job::chunk`), where ended revolutions are closed into their windows. On a software adapter every
/// branch executes, masked, and every storage access is a per-lane loop, so the per-step loop touches
/// no storage and closes nothing: an ended revolution waits for the chunk's end. The host makes a
/// chunk at most the shortest revolution long (see `gpu::chunk_iterations`).
pub const CHUNK: usize = 256;
/// The persisted mode block (`S_MODES + M_*` in shaders/step.wgsl): the modes and the state of
/// the step in progress, carried between dispatches.
pub mod mode_slot {
    /// Clutch stuck (1) or slipping (0).
    pub const STICK: usize = 0;
    /// Slip direction d = ±1.
    pub const SLIP_DIR: usize = 1;
    /// Stator free (1) or locked (0).
    pub const STATOR_FREE: usize = 2;
    /// Phase of the step in progress: 0 fresh; 1 + n after its start RHS with n slip/free
    /// switches made.
    pub const PHASE: usize = 3;
    /// Fraction of the grid step done (above 0 inside a step split at a located event).
    pub const FRAC: usize = 4;
    /// Fraction of dt the pending sub-step to a located event takes (0: none).
    pub const SUB: usize = 5;
    /// That event's code (`ModeEvent`).
    pub const PENDING: usize = 6;
    /// The event the next sub-step starts on.
    pub const AT_EVENT: usize = 7;
    /// Events located in this step.
    pub const LOCATED: usize = 8;
    /// WGSL names, in slot order.
    pub const NAMES: [(&str, usize); 9] = [
        ("M_STICK", STICK),
        ("M_SLIP_DIR", SLIP_DIR),
        ("M_STATOR_FREE", STATOR_FREE),
        ("M_PHASE", PHASE),
        ("M_FRAC", FRAC),
        ("M_SUB", SUB),
        ("M_PENDING", PENDING),
        ("M_AT_EVENT", AT_EVENT),
        ("M_LOCATED", LOCATED),
    ];
}
/// Floats of the persisted mode block ([`mode_slot`]).
pub const MODE_BLOCK: usize = mode_slot::NAMES.len();
/// Floats of the settling block (`S_SETTLE`): the anchor revolution's quantities
/// (`integrate::settle::QUANTITIES`), the revolutions within the tolerances since it
/// (`SettleDetector::quiet`), the measuring start, s, and whether the instance had settled there
/// (1) or reached the bound (0).
pub const SETTLE_BLOCK: usize = crate::integrate::settle::QUANTITIES + 3;

/// The named parameter fields of one instance, in device order.
pub fn param_fields(inst: &Instance, dt_s: f64) -> Vec<(&'static str, Vec<f32>)> {
    let p: Plant<f32> = inst.plant.cast();
    let e = &p.engine;
    let c = &p.converter;
    let cl = &p.clutch;
    let d = &p.damper;
    let v = &p.vehicle;
    let ct = &p.controller;
    let g = &p.governor;
    let law = match ct.law {
        crate::model::control::Law::RpmError => 0.0,
        crate::model::control::Law::NormalisedError => 1.0,
        crate::model::control::Law::Fixed => 2.0,
        crate::model::control::Law::Locked => 3.0,
    };
    let mut adaptive = [0.0; 5];
    // A tip-in's `after` start and window length, s (its step is WIN_LO, its bins WIN_WIDTH).
    let mut tip_in = [0.0; 2];
    let (sched, settle, revs, win_lo, win_w, n_win) = match &inst.schedule {
        Schedule::Steady {
            settle_s,
            revolutions,
            adaptive: a,
            ..
        } => {
            if let Some(a) = a {
                adaptive = [1.0, a.revs as f64, a.tol_rpm, a.tol_u, a.tol_rel];
            }
            (0.0, *settle_s, *revolutions as f64, 0.0, 1.0, 1.0)
        }
        Schedule::Ramp {
            lo_rpm,
            width_rpm,
            count,
            ..
        } => (
            1.0,
            0.0,
            0.0,
            rpm_to_rad_s(*lo_rpm),
            rpm_to_rad_s(*width_rpm),
            *count as f64,
        ),
        Schedule::TipIn {
            step_s,
            after_s,
            window_s,
            bin_s,
            ..
        } => {
            tip_in = [step_s + after_s, *window_s];
            (
                2.0,
                0.0,
                0.0,
                *step_s,
                *bin_s,
                inst.schedule.window_count() as f64,
            )
        }
    };
    let max_steps = inst.schedule.max_steps(dt_s);
    let f = |x: f64| vec![x as f32];
    let one = |x: f32| vec![x];
    let mut conn = Vec::new();
    for k in &p.chain.connections {
        conn.extend([k.stiffness, k.damping, k.inv_ratio, k.half_backlash]);
    }
    let mut blocks = Vec::new();
    for b in &p.blocks {
        blocks.extend([
            b.inv_d[0],
            b.inv_d[1],
            b.inv_d[2],
            b.b[0],
            b.b[1],
            b.b[2],
            b.inv_schur,
        ]);
    }
    vec![
        ("J_E", one(e.inertia)),
        ("T_F", one(e.friction_torque)),
        ("J_OSC", one(e.oscillating_inertia)),
        ("A2", one(e.amplitude[0])),
        ("A4", one(e.amplitude[1])),
        ("A6", one(e.amplitude[2])),
        ("CPSI2", one(e.phase_cos[0])),
        ("CPSI4", one(e.phase_cos[1])),
        ("CPSI6", one(e.phase_cos[2])),
        ("SPSI2", one(e.phase_sin[0])),
        ("SPSI4", one(e.phase_sin[1])),
        ("SPSI6", one(e.phase_sin[2])),
        ("WOT_W", e.wot_speed.to_vec()),
        ("WOT_T", e.wot_torque.to_vec()),
        ("WOT_SLOPE", e.wot_slope.to_vec()),
        ("WOT_LEN", one(e.wot_len as f32)),
        ("RHO", one(c.rho)),
        ("RP", one(c.r[0])),
        ("RT", one(c.r[1])),
        ("RS", one(c.r[2])),
        ("INV_AREA", one(c.inv_area)),
        ("TAN_P", one(c.tan_exit[0])),
        ("TAN_T", one(c.tan_exit[1])),
        ("TAN_S", one(c.tan_exit[2])),
        ("TAN_PI", one(c.tan_inlet[0])),
        ("TAN_TI", one(c.tan_inlet[1])),
        ("TAN_SI", one(c.tan_inlet[2])),
        ("SHOCK_P", one(c.shock[0])),
        ("SHOCK_T", one(c.shock[1])),
        ("SHOCK_S", one(c.shock[2])),
        ("FRICTION", one(c.friction)),
        ("BLOCKS", blocks),
        ("J_EP", one(p.j_ep)),
        ("CAP", one(cl.capacity)),
        ("DV", one(cl.dv)),
        ("TWO_OVER_DV", one(cl.two_over_dv)),
        ("J_C", one(cl.plate_inertia)),
        ("INV_J_C", one(cl.inv_plate_inertia)),
        ("BARE_TANH", one(if cl.bare_tanh { 1.0 } else { 0.0 })),
        ("K1", one(d.k1)),
        ("C1", one(d.c1)),
        ("PHI1", one(d.phi1)),
        ("K2", one(d.k2)),
        ("C2", one(d.c2)),
        ("PHI2", one(d.phi2)),
        ("K_STOP", one(d.k_stop)),
        ("C_STOP", one(d.c_stop)),
        ("DAMP_RAMP", one(d.damping_ramp)),
        ("CONN", conn),
        ("INV_INERTIA", p.chain.inv_inertia.clone()),
        ("DIFF_ROTOR", one(p.chain.diff_rotor as f32)),
        ("INV_DIFF_FACTOR", one(p.chain.inv_diff_factor)),
        ("LOC_R", p.location_ratio.to_vec()),
        ("REF_SLIP", one(p.reference_slip)),
        ("INV_MASS", one(v.inv_mass)),
        ("RW", one(v.wheel_radius)),
        ("INV_RW", one(v.inv_wheel_radius)),
        ("DRAG", one(v.drag)),
        ("ROLL0", one(v.rolling0)),
        ("ROLL1", one(v.rolling1)),
        ("GRADE_F", one(v.grade_force)),
        ("TYRE", one(v.tyre_coeff)),
        ("RIGID_TYRES", one(if v.rigid_tyres { 1.0 } else { 0.0 })),
        ("LAW", one(law)),
        ("SLIP_REQ_RPM", one(ct.slip_req_rpm)),
        ("K_FF", one(ct.k_ff)),
        ("KP", one(ct.kp)),
        ("KI", one(ct.ki)),
        ("INV_TAU_F", one(ct.inv_tau_f)),
        ("INV_CAP", one(ct.inv_capacity)),
        ("COMMAND", one(ct.command)),
        ("G_KP", one(g.kp)),
        ("G_KI", one(g.ki)),
        ("G_INV_TAU", one(g.inv_tau)),
        ("W0", one(p.speed_ref.w0)),
        ("RATE", one(p.speed_ref.rate)),
        ("T_RAMP", one(p.speed_ref.t_ramp)),
        // The tip-in's load step (plant::LoadStep; zeros outside a tip-in) and windows.
        ("TIP_T_STEP", one(p.load_step.t_step)),
        ("TIP_INV_RISE", one(p.load_step.inv_rise)),
        ("TIP_D_GRADE_F", one(p.load_step.d_grade_force)),
        ("TIP_D_TORQUE", one(p.load_step.d_torque)),
        ("TIP_AFTER", f(tip_in[0])),
        ("TIP_WINDOW", f(tip_in[1])),
        ("SCHED", f(sched)),
        ("SETTLE", f(settle)),
        // Adaptive settling (integrate::settle): on (1) or fixed (0), M, the tolerances.
        ("SETTLE_ADAPTIVE", f(adaptive[0])),
        ("SETTLE_REVS", f(adaptive[1])),
        ("SETTLE_TOL_RPM", f(adaptive[2])),
        ("SETTLE_TOL_U", f(adaptive[3])),
        ("SETTLE_TOL_REL", f(adaptive[4])),
        ("REVS", f(revs)),
        ("MAX_STEPS", f(max_steps as f64)),
        ("WIN_LO", f(win_lo)),
        ("WIN_WIDTH", f(win_w)),
        ("N_WIN_USED", f(n_win)),
    ]
}

/// Table slots of an instance's slip look-up table (`controller.table_*`) along its speed axis:
/// its point count rounded up to a power of two (at least 2, so that every table has one
/// segment), 0 for a constant setpoint.
pub fn table_slots(inst: &Instance) -> usize {
    match &inst.plant.controller.table {
        Some(t) => t.speed.len().next_power_of_two().max(2),
        None => 0,
    }
}

/// Table slots along the torque axis of a 2-D slip map (as [`table_slots`]), 0 for a 1-D table
/// or a constant setpoint.
pub fn table_torque_slots(inst: &Instance) -> usize {
    match &inst.plant.controller.table {
        Some(t) if t.is_2d() => t.torque.len().next_power_of_two().max(2),
        _ => 0,
    }
}

/// The slip table of `inst` in `slots` speed slots (and `torque_slots` torque slots for a 2-D
/// map), padded by repeating the last point of each axis (empty lists for `slots == 0`):
/// `TABLE_W` the speeds in rad/s, for a 2-D map `TABLE_T` the torques in N m, `TABLE_S` the
/// setpoints in rpm (2-D: speed-major, `TABLE_S[k·torque_slots + l]` at speed slot k, torque
/// slot l, the padded rows and columns repeating the last). A padded point repeats the last
/// axis value, so the device's search (`codegen::slip_setpoint`) never stops in the padding for a
/// point inside the table, and a point past it is held at the last setpoint anyway.
pub fn table_fields(
    inst: &Instance,
    slots: usize,
    torque_slots: usize,
) -> Vec<(&'static str, Vec<f32>)> {
    let mut w = Vec::with_capacity(slots);
    let mut tq = Vec::with_capacity(torque_slots);
    let mut s = Vec::with_capacity(slots * torque_slots.max(1));
    if slots > 0 {
        let t = inst
            .plant
            .controller
            .cast::<f32>()
            .table
            .expect("a table layout holds table-driven instances only");
        assert!(
            t.speed.len() <= slots && t.torque.len() <= torque_slots,
            "the layout's table slots hold the table"
        );
        assert_eq!(
            t.is_2d(),
            torque_slots > 0,
            "a 2-D layout holds 2-D tables only"
        );
        let n = t.speed.len();
        let m = t.torque.len();
        for k in 0..slots {
            w.push(t.speed[k.min(n - 1)]);
        }
        if t.is_2d() {
            for l in 0..torque_slots {
                tq.push(t.torque[l.min(m - 1)]);
            }
            for k in 0..slots {
                for l in 0..torque_slots {
                    s.push(t.slip_rpm[k.min(n - 1) * m + l.min(m - 1)]);
                }
            }
        } else {
            for k in 0..slots {
                s.push(t.slip_rpm[k.min(n - 1)]);
            }
        }
    }
    if torque_slots > 0 {
        vec![("TABLE_W", w), ("TABLE_T", tq), ("TABLE_S", s)]
    } else {
        vec![("TABLE_W", w), ("TABLE_S", s)]
    }
}

/// The device layout shared by every instance of a batch.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct DeviceLayout {
    pub connections: usize,
    pub windows: usize,
    /// Parameter names with their offsets and lengths.
    pub params: Vec<(&'static str, usize, usize)>,
    pub param_stride: usize,
    /// Slots of the slip look-up table (a power of two, [`table_slots`]), 0 when the batch runs a
    /// constant setpoint. The table (`TABLE_W`, `TABLE_S`) ends the parameter block and stays in the
    /// storage buffer: it is not copied into the private parameters ([`Self::param_private`]).
    pub table_points: usize,
    /// The engine orders analysed: each but order 2 adds `SLOTS_PER_ORDER` integrands to every
    /// integrand array and two floats per integrand to every window block ([`Self::integrands`]).
    pub orders: OrderSet,
    /// Torque slots of a 2-D slip map ([`table_torque_slots`]; `TABLE_T`, and `TABLE_S` becomes
    /// the `table_points × table_torque_points` matrix), 0 for a 1-D table or none.
    pub table_torque_points: usize,
}

impl DeviceLayout {
    pub fn of(inst: &Instance) -> Self {
        let mut params = Vec::new();
        let mut off = 0;
        for (name, vals) in param_fields(inst, 1e-4) {
            params.push((name, off, vals.len()));
            off += vals.len();
        }
        Self {
            connections: inst.plant.layout.connections,
            windows: inst.schedule.window_count(),
            params,
            param_stride: off,
            table_points: 0,
            orders: inst.plant.orders,
            table_torque_points: 0,
        }
        .with_table_shape(table_slots(inst), table_torque_slots(inst))
    }

    /// This layout with `slots` table slots (a power of two ≥ 2, or 0 for no table), keeping its
    /// torque slots.
    pub fn with_table_points(self, slots: usize) -> Self {
        let torque = self.table_torque_points;
        self.with_table_shape(slots, torque)
    }

    /// This layout with `slots` speed slots and `torque_slots` torque slots (each a power of two
    /// ≥ 2, or 0: no table, or a 1-D one).
    pub fn with_table_shape(mut self, slots: usize, torque_slots: usize) -> Self {
        let ok = |n: usize| n == 0 || (n >= 2 && n.is_power_of_two());
        assert!(
            ok(slots) && ok(torque_slots) && (slots > 0 || torque_slots == 0),
            "{slots} × {torque_slots} table slots"
        );
        self.params.retain(|p| !p.0.starts_with("TABLE_"));
        self.param_stride = self.params.iter().map(|p| p.1 + p.2).max().unwrap_or(0);
        self.table_points = slots;
        self.table_torque_points = torque_slots;
        if slots > 0 {
            let fields: &[(&'static str, usize)] = if torque_slots > 0 {
                &[
                    ("TABLE_W", slots),
                    ("TABLE_T", torque_slots),
                    ("TABLE_S", slots * torque_slots),
                ]
            } else {
                &[("TABLE_W", slots), ("TABLE_S", slots)]
            };
            for &(name, len) in fields {
                self.params.push((name, self.param_stride, len));
                self.param_stride += len;
            }
        }
        self
    }

    /// Whether `other` runs in the same pipeline once both have the larger table and the larger
    /// window count: equal but for the number of table slots and of windows, both with a table or
    /// both without, both 2-D or both not.
    ///
    /// Window counts differ between schedules (steady 1, a ramp its windows, a tip-in 2 + its bins)
    /// and between tip-ins of different speeds; each distinct layout is a pipeline, and on a
    /// software adapter a pipeline's first dispatch compiles it (≈ 10 s of LLVM on the 2-core
    /// VM, results/2026-12-24-fewlong/). An instance in a batch with more windows than its own
    /// keeps its revolutions in its own windows (a tip-in's by `N_WIN_USED`; a ramp's beyond its
    /// count land in the padding), and the host reads back only its own windows
    /// ([`Schedule::window_count`](crate::scenario::Schedule::window_count)).
    pub fn batches_with(&self, other: &Self) -> bool {
        let shape = |l: &Self| {
            let mut l = l.clone().with_table_shape(0, 0);
            l.windows = 0;
            l
        };
        (self.table_points > 0) == (other.table_points > 0)
            && self.has_2d_table() == other.has_2d_table()
            && shape(self) == shape(other)
    }

    /// This layout widened to hold `other`'s table and windows too (the larger slot count of each
    /// table axis, the larger window count).
    pub fn widened_to(self, other: &Self) -> Self {
        let (s, t) = (
            self.table_points.max(other.table_points),
            self.table_torque_points.max(other.table_torque_points),
        );
        let windows = self.windows.max(other.windows);
        let mut l = self.with_table_shape(s, t);
        l.windows = windows;
        l
    }

    /// Whether a batch of `other`'s instances can run in this layout's pipeline as it is: they
    /// batch together and this one already has at least `other`'s windows and table slots.
    pub fn holds(&self, other: &Self) -> bool {
        self.batches_with(other)
            && self.windows >= other.windows
            && self.table_points >= other.table_points
            && self.table_torque_points >= other.table_torque_points
    }

    /// Floats of the table at the end of the parameter block.
    fn table_floats(&self) -> usize {
        if self.has_2d_table() {
            self.table_points * (1 + self.table_torque_points) + self.table_torque_points
        } else {
            2 * self.table_points
        }
    }

    /// Floats of the parameter block copied into private memory (`P_PRIVATE`): all but the table.
    pub fn param_private(&self) -> usize {
        self.param_stride - self.table_floats()
    }

    /// Whether the batch's setpoint comes from a look-up table.
    pub fn has_table(&self) -> bool {
        self.table_points > 0
    }
    /// Integrands accumulated (`N_IG`): the base ones and those of the extra orders.
    pub fn integrands(&self) -> usize {
        integrand_count(&self.orders)
    }

    /// Whether the batch's table is a 2-D map over speed × torque.
    pub fn has_2d_table(&self) -> bool {
        self.table_torque_points > 0
    }
    pub fn states(&self) -> usize {
        Layout {
            connections: self.connections,
        }
        .len()
    }
    /// Floats per window: Kahan pairs of the integrands, mode counts, revolutions, Σe, Σe², max|e|,
    /// and with a table Σ∫s_req dt over the window's revolutions (rpm·s, `W_SP_DT`).
    pub fn window_stride(&self) -> usize {
        self.w_sp_dt() + usize::from(self.has_table())
    }
    /// The compensation carried by the RK4 state update (Rk4Work::carry).
    pub fn s_carry(&self) -> usize {
        self.states()
    }
    pub fn s_modes(&self) -> usize {
        2 * self.states()
    }
    /// The fraction of the current grid step done (the shader's `frac`, `S_MODES + M_FRAC`): above
    /// 0 when the run ended inside a step, on a located event.
    pub fn s_step_fraction(&self) -> usize {
        self.s_modes() + mode_slot::FRAC
    }
    pub fn s_rev(&self) -> usize {
        self.s_modes() + MODE_BLOCK
    }
    pub fn s_rev_counts(&self) -> usize {
        self.s_rev() + self.integrands()
    }
    /// With a table: ∫s_req dt of the revolution in progress, rpm·s (left-point rule, as
    /// `cpu::run_instance`); a constant setpoint has no slot.
    pub fn s_rev_setpoint(&self) -> usize {
        self.s_rev_counts() + MODE_COUNTS
    }
    /// The settling block ([`SETTLE_BLOCK`]).
    pub fn s_settle(&self) -> usize {
        self.s_rev_setpoint() + usize::from(self.has_table())
    }
    pub fn s_win(&self) -> usize {
        self.s_settle() + SETTLE_BLOCK
    }
    pub fn state_stride(&self) -> usize {
        self.s_win() + self.windows * self.window_stride()
    }
    /// Device bytes per instance (parameters + state + counters).
    pub fn bytes_per_instance(&self) -> usize {
        4 * (self.param_stride + self.state_stride() + CONTROL_STRIDE)
    }

    /// Loop iterations a dispatch of `iterations` inner-loop iterations executes in the shader.
    /// Mesa's software drivers stop a shader after 65,535 loop iterations per invocation, counted
    /// across all loops; the generated code unrolls every loop inside an iteration, so only the inner
    /// loop and the outer chunk loop (chunks of `chunk` iterations) count.
    pub fn loop_iterations(&self, iterations: usize, chunk: usize) -> usize {
        iterations + iterations.div_ceil(chunk.max(1)) + 1
    }

    /// Offset of a named parameter field in the block (`P_<name>` on the device).
    pub fn param_offset(&self, name: &str) -> usize {
        self.params
            .iter()
            .find(|p| p.0 == name)
            .map(|p| p.1)
            .unwrap_or_else(|| panic!("no parameter field {name}"))
    }
    /// Offset of the mode counts in a window block.
    pub fn w_counts(&self) -> usize {
        2 * self.integrands()
    }
    /// Offset of the revolution count in a window block; Σe, Σe², max|e| follow it.
    pub fn w_revs(&self) -> usize {
        self.w_counts() + MODE_COUNTS
    }
    /// Offset of Σ∫s_req dt in a window block of a table-driven batch (after revolutions, Σe, Σe²,
    /// max|e|).
    pub fn w_sp_dt(&self) -> usize {
        self.w_revs() + 4
    }

    /// Every size, offset and index the shader reads, by its WGSL name (emitted as `u32` constants
    /// into the shader header by `shader.rs`).
    pub fn constants(&self) -> Vec<(String, usize)> {
        let l = Layout {
            connections: self.connections,
        };
        let mut c: Vec<(String, usize)> = [
            ("N_CONN", self.connections),
            ("N_STATES", self.states()),
            ("N_WIN", self.windows),
            ("N_IG", self.integrands()),
            ("WORKGROUP_SIZE", WORKGROUP_SIZE as usize),
            ("WOT_POINTS", WOT_POINTS),
            ("P_STRIDE", self.param_stride),
            ("P_PRIVATE", self.param_private()),
            ("TABLE_POINTS", self.table_points),
            ("TABLE_TORQUE_POINTS", self.table_torque_points),
            ("S_STRIDE", self.state_stride()),
            ("C_STRIDE", CONTROL_STRIDE),
        ]
        .iter()
        .map(|&(n, v)| (n.to_string(), v))
        .collect();
        c.extend(
            self.params
                .iter()
                .map(|(name, off, _)| (format!("P_{name}"), *off)),
        );
        for (name, v) in [
            ("S_Y", 0),
            ("S_CARRY", self.s_carry()),
            ("S_MODES", self.s_modes()),
            ("S_REV", self.s_rev()),
            ("S_REV_COUNTS", self.s_rev_counts()),
            ("S_WIN", self.s_win()),
            ("S_WIN_STRIDE", self.window_stride()),
            ("W_COUNTS", self.w_counts()),
            ("W_REVS", self.w_revs()),
            ("W_ERR_SUM", self.w_revs() + 1),
            ("W_ERR_SQ", self.w_revs() + 2),
            ("W_ERR_MAX", self.w_revs() + 3),
            ("W_SP_DT", self.w_sp_dt()),
            ("S_REV_SP", self.s_rev_setpoint()),
            ("S_SETTLE", self.s_settle()),
            ("SETTLE_Q", crate::integrate::settle::QUANTITIES),
            ("I_THETA", idx::THETA),
            ("I_W_P", idx::W_P),
            ("I_W_C", idx::W_C),
            ("I_PHI", idx::PHI),
            ("I_W_T", idx::W_T),
            ("I_W_S", idx::W_S),
            ("I_Q", idx::Q),
            ("I_CHAIN", idx::CHAIN),
            ("I_V", l.vehicle_speed()),
            ("I_RIM", l.rim()),
            ("I_WPF", l.w_p_filtered()),
            ("I_WTF", l.w_t_filtered()),
            ("I_XI", l.slip_integrator()),
            ("I_GOV1", l.governor_lag1()),
            ("I_GOV2", l.governor_lag2()),
            ("I_XG", l.governor_integrator()),
            ("IG_TIME", ig::TIME),
            ("IG_ANGLE", ig::ANGLE),
            ("IG_E_ENGINE", ig::E_ENGINE),
            ("IG_E_SIDE_SHAFT", ig::E_SIDE_SHAFT),
            ("IG_A_P", ig::A_P),
            ("IG_A_P2", ig::A_P2),
            ("IG_A_D", ig::A_D),
            ("IG_A_D2", ig::A_D2),
            ("IG_W_DTH", ig::W_DTH),
            ("IG_C0", ig::C0),
            ("IG_S0", ig::S0),
            ("IG_CS", ig::CS),
            ("IG_U", ig::U),
            ("IG_SLIP", ig::SLIP),
            ("IG_TAU_P", ig::TAU_P),
            ("IG_T_LU", ig::T_LU),
            ("IG_T_M", ig::T_M),
            ("IG_LOSS", ig::LOSS),
        ]
        .into_iter()
        .chain(mode_slot::NAMES)
        {
            c.push((name.to_string(), v));
        }
        c
    }

    /// Initial device state of one instance.
    pub fn initial_state(&self, inst: &Instance) -> Vec<f32> {
        let mut s = vec![0.0f32; self.state_stride()];
        for (k, &v) in inst.y0.iter().enumerate() {
            s[k] = v as f32;
        }
        let m = self.s_modes();
        s[m + mode_slot::STICK] = if inst.modes0.stick { 1.0 } else { 0.0 };
        s[m + mode_slot::SLIP_DIR] = inst.modes0.slip_dir as f32;
        s[m + mode_slot::STATOR_FREE] = if inst.modes0.stator_free { 1.0 } else { 0.0 };
        // A fresh step: phase, sub-step fractions and events 0 (as `s` starts).
        // Settling: before the first revolution boundary, no measuring start yet.
        let q = crate::integrate::settle::QUANTITIES;
        s[self.s_settle() + q] = crate::integrate::settle::BEFORE_FIRST as f32;
        s[self.s_settle() + q + 1] = -1.0;
        s
    }

    /// The measuring start read back from a state block: `None` before it began (a ramp never
    /// begins one). `adaptive` says whether the settled flag is meaningful; `steps` is the control
    /// block's count of steps begun at the measuring start.
    pub fn settling(
        &self,
        state: &[f32],
        adaptive: bool,
        steps: u32,
    ) -> Option<crate::metrics::Settling> {
        let q = crate::integrate::settle::QUANTITIES;
        let t = state[self.s_settle() + q + 1];
        (t >= 0.0).then(|| crate::metrics::Settling {
            time_s: t as f64,
            settled: adaptive.then(|| state[self.s_settle() + q + 2] > 0.5),
            steps: steps as u64,
        })
    }

    /// The mean setpoint of each window, rpm, read back from its state block: with a table the
    /// time-weighted mean Σ∫s_req dt / Σ∫dt over the window's revolutions (as `cpu::run_instance`
    /// reports it), else (or for a window no revolution fell into) `constant_rpm`.
    pub fn window_setpoints(&self, state: &[f32], constant_rpm: f64) -> Vec<f64> {
        (0..self.windows)
            .map(|w| {
                let b = self.s_win() + w * self.window_stride();
                let time = state[b + 2 * ig::TIME] as f64;
                if self.has_table() && time > 0.0 {
                    state[b + self.w_sp_dt()] as f64 / time
                } else {
                    constant_rpm
                }
            })
            .collect()
    }

    /// The window sums of one instance read back from its state block.
    pub fn window_sums(&self, state: &[f32]) -> Vec<WindowSums<f32>> {
        (0..self.windows)
            .map(|w| {
                let b = self.s_win() + w * self.window_stride();
                let mut ws = WindowSums::<f32>::default();
                for k in 0..self.integrands() {
                    ws.sums[k] = Kahan {
                        sum: state[b + 2 * k],
                        compensation: state[b + 2 * k + 1],
                    };
                }
                let counts = b + self.w_counts();
                ws.counts =
                    ModeCounts::from_slots(std::array::from_fn(|i| state[counts + i] as u64));
                let t = self.w_revs();
                ws.revolutions = state[b + t] as u32;
                ws.err_sum = state[b + t + 1];
                ws.err_sq = state[b + t + 2];
                ws.err_max = state[b + t + 3];
                ws
            })
            .collect()
    }
}

/// Packs the parameter blocks of a batch; every instance must share `layout`.
pub fn pack_params(layout: &DeviceLayout, instances: &[Instance], dt_s: f64) -> Vec<f32> {
    let mut out = Vec::with_capacity(layout.param_stride * instances.len());
    for inst in instances {
        for (_, vals) in param_fields(inst, dt_s) {
            out.extend(vals);
        }
        for (_, vals) in table_fields(inst, layout.table_points, layout.table_torque_points) {
            out.extend(vals);
        }
    }
    debug_assert_eq!(out.len(), layout.param_stride * instances.len());
    out
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::model::params::DrivelineParams;
    use crate::scenario::{Scenario, SteadySettings};

    /// The default steady instance at a 20 rpm setpoint (also the fixture of shader.rs's tests).
    pub(crate) fn inst() -> Instance {
        let mut p = DrivelineParams::default();
        p.controller.slip_rpm = 20.0;
        Instance::prepare(&p, &Scenario::Steady(SteadySettings::default())).unwrap()
    }

    #[test]
    fn packed_blocks_have_the_layout_stride() {
        let i = inst();
        let l = DeviceLayout::of(&i);
        let packed = pack_params(&l, &[i.clone(), i], 1e-4);
        assert_eq!(packed.len(), 2 * l.param_stride);
        // Spot-check named offsets against the plant.
        let off = |n: &str| l.param_offset(n);
        assert_eq!(packed[off("CAP")], 400.0);
        assert_eq!(packed[l.param_stride + off("SLIP_REQ_RPM")], 20.0);
        assert_eq!(
            l.params.iter().find(|p| p.0 == "CONN").unwrap().2,
            4 * l.connections
        );
        // The worst case, chunks of one iteration, stays below Mesa's loop limit.
        assert!(l.loop_iterations(8192, 1) < 65_535);
    }

    /// A slip table ends the parameter block, padded to a power of two by repeating its last point;
    /// without one the layout is what it was (no table slots, no setpoint slots in the state).
    #[test]
    fn a_slip_table_is_padded_to_its_slots_at_the_end_of_the_block() {
        let plain = DeviceLayout::of(&inst());
        assert_eq!(plain.table_points, 0);
        assert_eq!(plain.param_private(), plain.param_stride);
        assert!(plain.params.iter().all(|p| !p.0.starts_with("TABLE_")));
        let mut p = DrivelineParams::default();
        p.controller.table_speed_rpm = vec![1000.0, 1200.0, 1500.0];
        p.controller.table_slip_rpm = vec![40.0, 20.0, 10.0];
        let t = Instance::prepare(&p, &Scenario::Steady(SteadySettings::default())).unwrap();
        let l = DeviceLayout::of(&t);
        assert_eq!(l.table_points, 4);
        assert_eq!(l.param_private(), plain.param_stride);
        assert_eq!(l.param_stride, plain.param_stride + 8);
        assert_eq!(l.window_stride(), plain.window_stride() + 1);
        assert_eq!(l.s_win(), plain.s_win() + 1);
        assert!(l.batches_with(&l.clone().with_table_points(64)));
        assert!(!l.batches_with(&plain) && !plain.batches_with(&l));
        let wide = l.clone().with_table_points(8);
        let packed = pack_params(&wide, &[t], 1e-4);
        let (w, s) = (wide.param_offset("TABLE_W"), wide.param_offset("TABLE_S"));
        let rpm = |n: f64| rpm_to_rad_s(n) as f32;
        assert_eq!(&packed[w..w + 3], &[rpm(1000.0), rpm(1200.0), rpm(1500.0)]);
        assert!(packed[w + 3..w + 8].iter().all(|&x| x == rpm(1500.0)));
        assert_eq!(
            &packed[s..s + 8],
            &[40.0, 20.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
        );
    }

    /// A 2-D map ends the block with its speeds, torques and the speed-major matrix, each axis
    /// padded to a power of two by repeating its last point (and the matrix's last row and
    /// column); it batches only with 2-D maps, widened to the larger slots of each axis.
    #[test]
    fn a_2d_slip_map_is_padded_along_both_axes() {
        let plain = DeviceLayout::of(&inst());
        let mut p = DrivelineParams::default();
        p.controller.table_speed_rpm = vec![1000.0, 1200.0, 1500.0];
        p.controller.table_torque_nm = vec![100.0, 200.0, 300.0];
        p.controller.table_slip_rpm = (0..9).map(|k| k as f64).collect();
        let t = Instance::prepare(&p, &Scenario::Steady(SteadySettings::default())).unwrap();
        let l = DeviceLayout::of(&t);
        assert_eq!((l.table_points, l.table_torque_points), (4, 4));
        assert_eq!(l.param_private(), plain.param_stride);
        assert_eq!(l.param_stride, plain.param_stride + 4 + 4 + 16);
        let mut one_d = p.clone();
        one_d.controller.table_torque_nm.clear();
        one_d.controller.table_slip_rpm.truncate(3);
        let l1 = DeviceLayout::of(
            &Instance::prepare(&one_d, &Scenario::Steady(SteadySettings::default())).unwrap(),
        );
        assert!(!l.batches_with(&l1) && !l1.batches_with(&l));
        let wide = l.clone().widened_to(&l.clone().with_table_shape(2, 8));
        assert_eq!((wide.table_points, wide.table_torque_points), (4, 8));
        assert!(l.batches_with(&wide));
        let packed = pack_params(&wide, &[t], 1e-4);
        let (tq, s) = (wide.param_offset("TABLE_T"), wide.param_offset("TABLE_S"));
        assert_eq!(
            &packed[tq..tq + 8],
            &[100.0, 200.0, 300.0, 300.0, 300.0, 300.0, 300.0, 300.0]
        );
        // Row k (speed slot), column l (torque slot): value 3·min(k, 2) + min(l, 2).
        for k in 0..4 {
            for c in 0..8 {
                let want = (3 * k.min(2) + c.min(2)) as f32;
                assert_eq!(packed[s + 8 * k + c], want, "slot ({k}, {c})");
            }
        }
        assert_eq!(wide.param_private(), plain.param_stride);
    }
}

//! Device layout: one list of parameter fields yields both the flat f32 parameter block of each
//! instance and the WGSL constants (`P_*`) prepended to `shaders/driveline.wgsl`, so the two sides
//! cannot drift apart. The state block (`S_*`), the state indices (`I_*`) and the integrand indices
//! (`IG_*`) are generated the same way from the Rust definitions.
//!
//! Everything on the device is a flat `array<f32>` (or `array<u32>` for counters): no structs, so no
//! WGSL alignment rules to mirror.

use crate::metrics::{ig, WindowSums};
use crate::model::engine::WOT_POINTS;
use crate::model::plant::{idx, Layout, Plant};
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
/// Mode counts kept per revolution and window (ModeCounts: steps, stick, stator_free, stage2, end_stop).
pub const MODE_COUNTS: usize = 5;
/// u32 counters per instance: step, status, measuring, loop iterations of the last dispatch.
pub const CONTROL_STRIDE: usize = 4;
/// The longest chunk the host sizes: iterations of the shader's inner loop between two chunk ends
/// (`Job::chunk`), where ended revolutions are closed into their windows. On a software adapter every
/// branch executes, masked, and every storage access is a per-lane loop, so the per-step loop touches
/// no storage and closes nothing: an ended revolution waits for the chunk's end. The host makes a
/// chunk at most the shortest revolution long (see `gpu::chunk_iterations`).
pub const CHUNK: usize = 256;
/// Floats of the persisted mode block: stick, slip direction, stator free, the window held in the
/// private slot, and the phase of the step in progress (0 fresh; 1 + n after its start RHS with n
/// slip/free switches made).
pub const MODE_BLOCK: usize = 5;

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
    let (sched, settle, revs, win_lo, win_w, n_win) = match &inst.schedule {
        Schedule::Steady {
            settle_s,
            revolutions,
            ..
        } => (0.0, *settle_s, *revolutions as f64, 0.0, 1.0, 1.0),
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
        ("SCHED", f(sched)),
        ("SETTLE", f(settle)),
        ("REVS", f(revs)),
        ("MAX_STEPS", f(max_steps as f64)),
        ("WIN_LO", f(win_lo)),
        ("WIN_WIDTH", f(win_w)),
        ("N_WIN_USED", f(n_win)),
    ]
}

/// The device layout shared by every instance of a batch.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct DeviceLayout {
    pub connections: usize,
    pub windows: usize,
    /// Parameter names with their offsets and lengths.
    pub params: Vec<(&'static str, usize, usize)>,
    pub param_stride: usize,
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
        }
    }
    pub fn states(&self) -> usize {
        Layout {
            connections: self.connections,
        }
        .len()
    }
    /// Floats per window: Kahan pairs of the integrands, mode counts, revolutions, Σe, Σe², max|e|.
    pub fn window_stride(&self) -> usize {
        2 * ig::COUNT + MODE_COUNTS + 4
    }
    /// The compensation carried by the RK4 state update (Rk4Work::carry).
    pub fn s_carry(&self) -> usize {
        self.states()
    }
    pub fn s_modes(&self) -> usize {
        2 * self.states()
    }
    pub fn s_rev(&self) -> usize {
        self.s_modes() + MODE_BLOCK
    }
    pub fn s_rev_counts(&self) -> usize {
        self.s_rev() + ig::COUNT
    }
    pub fn s_win(&self) -> usize {
        self.s_rev_counts() + MODE_COUNTS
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

    /// The WGSL header: sizes and every offset.
    pub fn wgsl_header(&self) -> String {
        let l = Layout {
            connections: self.connections,
        };
        let mut h = String::from("// Generated by src/integrate/gpu/layout.rs — do not edit.\n");
        let mut c = |name: &str, v: usize| h.push_str(&format!("const {name}: u32 = {v}u;\n"));
        c("N_CONN", self.connections);
        c("N_STATES", self.states());
        c("N_WIN", self.windows);
        c("N_IG", ig::COUNT);
        c("WORKGROUP_SIZE", WORKGROUP_SIZE as usize);
        c("WOT_POINTS", WOT_POINTS);
        c("P_STRIDE", self.param_stride);
        c("S_STRIDE", self.state_stride());
        c("C_STRIDE", CONTROL_STRIDE);
        for (name, off, _) in &self.params {
            c(&format!("P_{name}"), *off);
        }
        c("S_Y", 0);
        c("S_CARRY", self.s_carry());
        c("S_MODES", self.s_modes());
        c("S_REV", self.s_rev());
        c("S_REV_COUNTS", self.s_rev_counts());
        c("S_WIN", self.s_win());
        c("S_WIN_STRIDE", self.window_stride());
        c("W_COUNTS", 2 * ig::COUNT);
        c("W_REVS", 2 * ig::COUNT + MODE_COUNTS);
        c("W_ERR_SUM", 2 * ig::COUNT + MODE_COUNTS + 1);
        c("W_ERR_SQ", 2 * ig::COUNT + MODE_COUNTS + 2);
        c("W_ERR_MAX", 2 * ig::COUNT + MODE_COUNTS + 3);
        for (name, v) in [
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
        ] {
            c(name, v);
        }
        h.push_str(&self.generated_functions());
        h
    }

    /// Unrolled helpers: with constant indices every private array stays in registers (dynamic
    /// indexing becomes per-lane gathers on software adapters) and no loop counts against Mesa's limit.
    fn generated_functions(&self) -> String {
        let n = self.states();
        let l = Layout {
            connections: self.connections,
        };
        let off = |name: &str| {
            self.params
                .iter()
                .find(|p| p.0 == name)
                .map(|p| p.1)
                .expect("parameter")
        };
        let mut g = String::new();
        let lines = |f: &dyn Fn(usize) -> String| (0..n).map(f).collect::<Vec<_>>().join("\n");
        g.push_str(&format!(
            "fn load_params(base: u32) {{\n{}\n}}\n",
            (0..self.param_stride)
                .map(|k| format!("    prm[{k}] = params[base + {k}u];"))
                .collect::<Vec<_>>()
                .join("\n")
        ));
        g.push_str(&format!(
            "fn load_y(sb: u32) {{\n{}\n}}\n",
            lines(&|i| format!("    y[{i}] = state[sb + {i}u];"))
        ));
        g.push_str(&format!(
            "fn store_y(sb: u32) {{\n{}\n}}\n",
            lines(&|i| format!("    state[sb + {i}u] = y[{i}];"))
        ));
        g.push_str(&format!(
            "fn ys_from_y() {{\n{}\n}}\n",
            lines(&|i| format!("    ys[{i}] = y[{i}];"))
        ));
        for k in ["k1", "k2", "k3"] {
            g.push_str(&format!(
                "fn {k}_from_dy() {{\n{}\n}}\n",
                lines(&|i| format!("    {k}[{i}] = dy[{i}];"))
            ));
            g.push_str(&format!(
                "fn ys_from_{k}(h: f32) {{\n{}\n}}\n",
                lines(&|i| format!("    ys[{i}] = y[{i}] + h * {k}[{i}];"))
            ));
        }
        g.push_str(&format!(
            "fn load_carry(sb: u32) {{\n{}\n}}\n",
            lines(&|i| format!("    carry[{i}] = state[sb + {i}u];"))
        ));
        g.push_str(&format!(
            "fn store_carry(sb: u32) {{\n{}\n}}\n",
            lines(&|i| format!("    state[sb + {i}u] = carry[{i}];"))
        ));
        // y += dt/6 (k1 + 2 k2 + 2 k3 + k4), compensated (tableau::rk4_finish). `job.one` is 1.0 known
        // only at run time: it keeps the shader compiler from simplifying (y + inc) − y to inc, which
        // the SPIR-V → NIR path is otherwise allowed to do (its float ops are not marked exact).
        g.push_str(&format!(
            "fn rk4_combine(sixth: f32) {{\n{}\n}}\n",
            lines(&|i| format!(
                "    {{ let inc = sixth * (k1[{i}] + 2.0 * (k2[{i}] + k3[{i}]) + dy[{i}]) - carry[{i}]; let nx = y[{i}] + inc; carry[{i}] = (nx * job.one - y[{i}]) - inc; y[{i}] = nx; }}"
            ))
        ));
        g.push_str(&format!(
            "fn all_finite() -> bool {{\n    return {};\n}}\n",
            (0..n)
                .map(|i| format!("abs(y[{i}]) <= 3.0e38"))
                .collect::<Vec<_>>()
                .join(" && ")
        ));
        g.push_str(&format!(
            "fn clear_weighted() {{\n{}\n}}\n",
            (0..ig::COUNT)
                .map(|k| format!("    weighted[{k}] = 0.0;"))
                .collect::<Vec<_>>()
                .join("\n")
        ));
        g.push_str(&format!(
            "fn add_weighted_to_rev(dt: f32) {{\n{}\n}}\n",
            (0..ig::COUNT)
                .map(|k| format!("    rev[{k}] += dt * weighted[{k}];"))
                .collect::<Vec<_>>()
                .join("\n")
        ));
        g.push_str(&format!(
            "fn clear_rev() {{\n{}\n{}\n}}\n",
            (0..ig::COUNT)
                .map(|k| format!("    rev[{k}] = 0.0;"))
                .collect::<Vec<_>>()
                .join("\n"),
            (0..MODE_COUNTS)
                .map(|c| format!("    rev_counts[{c}] = 0.0;"))
                .collect::<Vec<_>>()
                .join("\n")
        ));
        g.push_str(&format!(
            "fn rev_to_closed() {{\n{}\n{}\n}}\n",
            (0..ig::COUNT)
                .map(|k| format!("    closed[{k}] = rev[{k}];"))
                .collect::<Vec<_>>()
                .join("\n"),
            (0..MODE_COUNTS)
                .map(|c| format!("    closed_counts[{c}] = rev_counts[{c}];"))
                .collect::<Vec<_>>()
                .join("\n")
        ));
        let ws = self.window_stride();
        g.push_str(&format!(
            "fn load_slot(wb: u32) {{\n{}\n}}\n",
            (0..ws)
                .map(|j| format!("    wsum[{j}] = state[wb + {j}u];"))
                .collect::<Vec<_>>()
                .join("\n")
        ));
        g.push_str(&format!(
            "fn store_slot(wb: u32) {{\n{}\n}}\n",
            (0..ws)
                .map(|j| format!("    state[wb + {j}u] = wsum[{j}];"))
                .collect::<Vec<_>>()
                .join("\n")
        ));
        // WindowSums::add_revolution, sums and counts: a Kahan add per integrand (Kahan::add), with
        // `job.one` keeping (t − s) − y from being simplified to 0 (see rk4_combine).
        g.push_str(&format!(
            "fn add_closed_to_slot() {{\n    let one = job.one;\n{}\n{}\n}}\n",
            (0..ig::COUNT)
                .map(|k| format!(
                    "    {{ let yv = closed[{k}] - wsum[{c}]; let tv = wsum[{s}] + yv; wsum[{c}] = (tv * one - wsum[{s}]) - yv; wsum[{s}] = tv; }}",
                    s = 2 * k,
                    c = 2 * k + 1
                ))
                .collect::<Vec<_>>()
                .join("\n"),
            (0..MODE_COUNTS)
                .map(|c| format!("    wsum[{}] += closed_counts[{c}];", 2 * ig::COUNT + c))
                .collect::<Vec<_>>()
                .join("\n")
        ));
        let (r, rc) = (self.s_rev(), self.s_rev_counts());
        let rev_io = |load: bool| {
            let mut f = format!(
                "fn {}_rev(sb: u32) {{\n",
                if load { "load" } else { "store" }
            );
            for k in 0..ig::COUNT {
                f.push_str(&if load {
                    format!("    rev[{k}] = state[sb + {}u];\n", r + k)
                } else {
                    format!("    state[sb + {}u] = rev[{k}];\n", r + k)
                });
            }
            for k in 0..MODE_COUNTS {
                f.push_str(&if load {
                    format!("    rev_counts[{k}] = state[sb + {}u];\n", rc + k)
                } else {
                    format!("    state[sb + {}u] = rev_counts[{k}];\n", rc + k)
                });
            }
            f + "}\n"
        };
        g.push_str(&rev_io(true));
        g.push_str(&rev_io(false));
        // Full-load curve (Engine::wot), without branches: on a software adapter every branch of an
        // if-chain executes, and its early returns cost more than the arithmetic. The segment of
        // Engine::wot (the first k with w < w_k) is selected from the last point down, then the same
        // t_{k−1} + (w − w_{k−1}) s_k is evaluated once; past the curve s = 0 gives the last torque.
        // Points past wot_len repeat the last one, so w < w_k there implies w < w_{len−1}: a real
        // segment further down the chain wins, and no test of k against wot_len is needed.
        let (w, t, sl) = (off("WOT_W"), off("WOT_T"), off("WOT_SLOPE"));
        let mut wot = format!(
            "fn wot_torque(w: f32) -> f32 {{\n    var t0 = P({}u);\n    var w0 = w;\n    var s = 0.0;\n",
            t + WOT_POINTS - 1
        );
        for k in (1..WOT_POINTS).rev() {
            wot.push_str(&format!(
                "    {{ let c = w < P({}u); t0 = select(t0, P({}u), c); w0 = select(w0, P({}u), c); s = select(s, P({}u), c); }}\n",
                w + k,
                t + k - 1,
                w + k - 1,
                sl + k
            ));
        }
        wot.push_str(&format!(
            "    return select(t0 + (w - w0) * s, P({t}u), w <= P({w}u));\n}}\n"
        ));
        g.push_str(&wot);
        // Converter block coefficients of the current modes (FactoredBlock), selected without indexing.
        let b = off("BLOCKS");
        g.push_str("fn block_coeff(c: u32, stick: bool, free: bool) -> f32 {\n    switch c {\n");
        for c in 0..7 {
            g.push_str(&format!(
                "        case {c}u: {{ return select(select(P({}u), P({}u), free), select(P({}u), P({}u), free), stick); }}\n",
                b + c, b + 7 + c, b + 14 + c, b + 21 + c
            ));
        }
        g.push_str("        default: { return 0.0; }\n    }\n}\n");
        // Chain (Plant::rhs, MODEL 2.6): connections unrolled with their state indices.
        let conn = off("CONN");
        let inv_inertia = off("INV_INERTIA");
        let mut ch = String::from("struct ChainOut { hub_load: f32, t_ss: f32, alpha_d: f32, w_d: f32, }\nfn chain_rhs() -> ChainOut {\n    var o: ChainOut;\n    let diff_rotor = u32(P(P_DIFF_ROTOR));\n    var t_prev = 0.0;\n");
        for j in 0..self.connections {
            let (wi, wo, tw) = (l.rotor_speed(j), l.rotor_speed(j + 1), l.twist(j));
            let c0 = conn + 4 * j;
            ch.push_str(&format!("    {{\n        let inv_ratio = P({}u);\n        let w_in = ys[{wi}];\n        let rate = w_in * inv_ratio - ys[{wo}];\n        let t_j = connection_torque(ys[{tw}], rate, P({c0}u), P({}u), P({}u));\n        dy[{tw}] = rate;\n", c0 + 2, c0 + 1, c0 + 3));
            if j == 0 {
                ch.push_str("        o.hub_load = t_j * inv_ratio;\n");
            } else {
                ch.push_str(&format!("        let acc = (t_prev - t_j * inv_ratio) * P({}u);\n        dy[{wi}] = acc;\n        if (diff_rotor == {j}u) {{ o.alpha_d = acc * P(P_INV_DIFF_FACTOR); o.w_d = w_in * P(P_INV_DIFF_FACTOR); }}\n", inv_inertia + j));
            }
            if j == self.connections - 1 {
                ch.push_str("        o.t_ss = t_j;\n");
            }
            ch.push_str("        t_prev = t_j;\n    }\n");
        }
        ch.push_str("    return o;\n}\n");
        g.push_str(&ch);
        g
    }

    /// The full shader source: header + `shaders/driveline.wgsl`.
    pub fn shader_source(&self) -> String {
        self.shader_source_variant(ShaderVariant::PrivateParams)
    }

    /// The shader in one of its [`ShaderVariant`]s.
    pub fn shader_source_variant(&self, variant: ShaderVariant) -> String {
        let body = include_str!("../../../shaders/driveline.wgsl");
        let header = self.wgsl_header();
        match variant {
            ShaderVariant::PrivateParams => format!("{header}\n{body}"),
            ShaderVariant::StorageParams => {
                let private_read = "fn P(k: u32) -> f32 {\n    return prm[k];\n}";
                assert!(
                    body.contains(private_read),
                    "driveline.wgsl defines P() as expected"
                );
                let copy_start = header
                    .find("fn load_params(")
                    .expect("header has load_params");
                let copy_end = copy_start + header[copy_start..].find("\n}\n").expect("end") + 3;
                format!(
                    "{}var<private> prm_base: u32;\nfn load_params(base: u32) {{\n    prm_base = base;\n}}\n{}\n{}",
                    &header[..copy_start],
                    &header[copy_end..],
                    body.replace(
                        private_read,
                        "fn P(k: u32) -> f32 {\n    return params[prm_base + k];\n}"
                    )
                )
            }
        }
    }

    /// Initial device state of one instance.
    pub fn initial_state(&self, inst: &Instance) -> Vec<f32> {
        let mut s = vec![0.0f32; self.state_stride()];
        for (k, &v) in inst.y0.iter().enumerate() {
            s[k] = v as f32;
        }
        s[self.s_modes()] = if inst.modes0.stick { 1.0 } else { 0.0 };
        s[self.s_modes() + 1] = inst.modes0.slip_dir as f32;
        s[self.s_modes() + 2] = if inst.modes0.stator_free { 1.0 } else { 0.0 };
        // Window 0 in the private slot; a fresh step.
        s[self.s_modes() + 3] = 0.0;
        s[self.s_modes() + 4] = 0.0;
        s
    }

    /// The window sums of one instance read back from its state block.
    pub fn window_sums(&self, state: &[f32]) -> Vec<WindowSums<f32>> {
        (0..self.windows)
            .map(|w| {
                let b = self.s_win() + w * self.window_stride();
                let mut ws = WindowSums::<f32>::default();
                for k in 0..ig::COUNT {
                    ws.sums[k] = Kahan {
                        sum: state[b + 2 * k],
                        compensation: state[b + 2 * k + 1],
                    };
                }
                let cnt = |i: usize| state[b + 2 * ig::COUNT + i] as u64;
                ws.counts.steps = cnt(0);
                ws.counts.stick = cnt(1);
                ws.counts.stator_free = cnt(2);
                ws.counts.stage2 = cnt(3);
                ws.counts.end_stop = cnt(4);
                let t = 2 * ig::COUNT + MODE_COUNTS;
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
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::DrivelineParams;
    use crate::scenario::{Scenario, SteadySettings};

    fn inst() -> Instance {
        let mut p = DrivelineParams::default();
        p.controller.slip_rpm = 20.0;
        Instance::prepare(&p, &Scenario::Steady(SteadySettings::default())).unwrap()
    }

    /// The shader, with its generated header, parses and validates with naga (CPU only, no adapter),
    /// in both variants.
    #[test]
    fn shader_validates_with_naga() {
        let l = DeviceLayout::of(&inst());
        for variant in [ShaderVariant::PrivateParams, ShaderVariant::StorageParams] {
            let src = l.shader_source_variant(variant);
            let module = naga::front::wgsl::parse_str(&src)
                .unwrap_or_else(|e| panic!("{variant:?}: {}", e.emit_to_string(&src)));
            naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::empty(),
            )
            .validate(&module)
            .unwrap_or_else(|e| panic!("{variant:?}: {}", e.emit_to_string(&src)));
            assert!(module.entry_points.iter().any(|e| e.name == "integrate"));
        }
        assert!(l
            .shader_source_variant(ShaderVariant::StorageParams)
            .contains("return params[prm_base + k];"));
    }

    #[test]
    fn packed_blocks_have_the_layout_stride() {
        let i = inst();
        let l = DeviceLayout::of(&i);
        let packed = pack_params(&l, &[i.clone(), i], 1e-4);
        assert_eq!(packed.len(), 2 * l.param_stride);
        // Spot-check named offsets against the plant.
        let off = |n: &str| l.params.iter().find(|p| p.0 == n).unwrap().1;
        assert_eq!(packed[off("CAP")], 400.0);
        assert_eq!(packed[l.param_stride + off("SLIP_REQ_RPM")], 20.0);
        assert_eq!(
            l.params.iter().find(|p| p.0 == "CONN").unwrap().2,
            4 * l.connections
        );
        // The worst case, chunks of one iteration, stays below Mesa's loop limit.
        assert!(l.loop_iterations(8192, 1) < 65_535);
    }
}

// The driveline of MODEL.md in WGSL (f32): one invocation integrates one instance with classic RK4,
// switches modes at step boundaries and accumulates the section-5 metrics on line.
//
// Mirrors src/model/plant.rs (driveline_rhs ↔ Plant::rhs; stator_lock + engage + mode_switch ↔
// Plant::begin_step), the components in src/model/*.rs and src/metrics.rs (stage_integrands,
// WindowSums::add_revolution ↔ close_revolution). Same names, same order of terms, MODEL sections in
// the comments.
//
// Written for software adapters too. Mesa's lavapipe runs 8 invocations in the lanes of one SIMD
// register and executes both sides of every branch, masked; only loops really branch (they run
// while any lane is active), and every storage-buffer access is a per-lane loop. Hence: no
// storage traffic inside the step loop, branch-free select chains where an if-chain with early
// returns would do on a GPU, rare work (mode re-evaluations, closing a revolution into its window)
// moved out of the per-step path. On hardware GPUs these cost nothing extra.
//
// The host prepends a generated header (src/integrate/gpu/layout.rs) with:
//   N_CONN, N_STATES, N_WIN, N_IG, WORKGROUP_SIZE, P_STRIDE, S_STRIDE, C_STRIDE, WOT_POINTS,
//   the parameter offsets P_*, the state offsets S_*, the state indices I_*, and unrolled helpers
//   (load_params, load_y/store_y, the RK4 stage copies, all_finite, wot_torque, block_coeff,
//   chain_rhs, the revolution and window-slot copies and add_closed_to_slot): every loop inside a
//   step is unrolled there, so private arrays are indexed by constants.
// Every parameter lives at params[instance * P_STRIDE + P_NAME].
//
// Bindings:
//   0: params  — per-instance parameters, read only (f32, layout P_*).
//   1: state   — per-instance integration state and accumulators (f32, layout S_*).
//   2: control — per-instance counters (u32: step, status, measuring, loop iterations).
//   3: check   — two atomics per dispatch: [invocations still running that went through fewer
//                loop iterations than asked (must stay 0), running invocations].
//   4: job     — uniform: instance count, loop iterations to take, dt, 1.0, chunk length.

struct Job {
    n_instances: u32,
    iterations: u32,
    dt: f32,
    // Always 1.0, but unknown to the compiler: multiplying by it keeps compensated sums from being
    // algebraically simplified away.
    one: f32,
    // Iterations per chunk (set by the host: at most the steps of the shortest revolution).
    chunk: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
}

@group(0) @binding(0) var<storage, read> params: array<f32>;
@group(0) @binding(1) var<storage, read_write> state: array<f32>;
@group(0) @binding(2) var<storage, read_write> control: array<u32>;
@group(0) @binding(3) var<storage, read_write> check: array<atomic<u32>, 2>;
@group(0) @binding(4) var<uniform> job: Job;

const STATUS_RUNNING: u32 = 0u;
const STATUS_COMPLETED: u32 = 1u;
const STATUS_NON_FINITE: u32 = 2u;
const STATUS_STEP_LIMIT: u32 = 3u;

const TWO_PI: f32 = 6.283185307179586;
const FOUR_PI: f32 = 12.566370614359172;
const RAD_S_TO_RPM: f32 = 9.549296585513721;

// RK4 weights b_s (src/integrate/tableau.rs RK4_B).
const RK4_B0: f32 = 0.16666666666666666;
const RK4_B1: f32 = 0.3333333333333333;

// The instance's parameters, copied once per dispatch (load_params): constant-index reads after that.
var<private> prm: array<f32, P_STRIDE>;

fn P(k: u32) -> f32 {
    return prm[k];
}

struct Modes {
    stick: bool,
    slip_dir: f32,
    stator_free: bool,
}

struct Aux {
    t_e: f32,
    t_m: f32,
    u: f32,
    t_lu: f32,
    t_d: f32,
    tau_p: f32,
    tau_t: f32,
    tau_s: f32,
    t_ss: f32,
    alpha_p: f32,
    w_ref: f32,
    alpha_d: f32,
    w_d: f32,
    sin2: f32,
    cos2: f32,
    stator_reaction: f32,
    pressure_loss: f32,
    q_dot: f32,
}

var<private> y: array<f32, N_STATES>;
var<private> ys: array<f32, N_STATES>;
var<private> k1: array<f32, N_STATES>;
var<private> k2: array<f32, N_STATES>;
var<private> k3: array<f32, N_STATES>;
var<private> k4: array<f32, N_STATES>;
var<private> dy: array<f32, N_STATES>;
// Compensation of the RK4 state update (Rk4Work::carry), persisted in the state block.
var<private> carry: array<f32, N_STATES>;
var<private> weighted: array<f32, N_IG>;
// The revolution in progress (sums and mode counts), kept in private memory during a dispatch and
// stored back at its end: per-step accumulation never touches the storage buffer.
var<private> rev: array<f32, N_IG>;
var<private> rev_counts: array<f32, 5>;
// The window the revolutions currently close into (layout of a storage window block): loaded when
// a dispatch starts, swapped between chunks, stored when the dispatch ends.
var<private> wsum: array<f32, S_WIN_STRIDE>;
// A revolution that ended during the chunk, waiting to be closed into its window at the chunk's end
// (closing it at once would cost its Kahan adds at every step, masked).
var<private> closed: array<f32, N_IG>;
var<private> closed_counts: array<f32, 5>;

fn sgn(x: f32) -> f32 {
    return select(-1.0, 1.0, x >= 0.0);
}

// MODEL 2.1: full-load torque, wot_torque(w): generated (an unrolled Engine::wot).

// MODEL 4: governor, T_m = clamp(x_g + K_gP (ω_ref − ω̄_g), 0, T_wot), ẋ_g = K_gI e (Governor::torque).
// Returns (T_m, ẋ_g).
fn governor_torque(x_g: f32, w_filt: f32, w_ref: f32, t_wot: f32) -> vec2<f32> {
    let e = w_ref - w_filt;
    let raw = x_g + P(P_G_KP) * e;
    let t_m = min(max(raw, 0.0), t_wot);
    let wound = (raw >= t_wot && e > 0.0) || (raw <= 0.0 && e < 0.0);
    return vec2<f32>(t_m, select(P(P_G_KI) * e, 0.0, wound));
}

// MODEL 3: ECCC command (Eccc::command). Laws: 0 rpm error, 1 normalised error, 2 fixed, 3 locked.
// Returns (u, ẋ_I). Written with selects, not early returns (every branch executes on a software
// adapter anyway); a law's unused operands (e.g. e / 0 for law 1 at a 0 rpm setpoint) are never chosen.
fn eccc_command(w_p_filt: f32, w_t_filt: f32, x_i: f32, t_m: f32) -> vec2<f32> {
    let law = u32(P(P_LAW));
    let slip_rpm = (w_p_filt - w_t_filt) * RAD_S_TO_RPM;
    let e = select(slip_rpm / P(P_SLIP_REQ_RPM) - 1.0, slip_rpm - P(P_SLIP_REQ_RPM), law == 0u);
    let raw = P(P_K_FF) * t_m * P(P_INV_CAP) + x_i + P(P_KP) * e;
    let u = min(max(raw, 0.0), 1.0);
    let wound = (raw >= 1.0 && e > 0.0) || (raw <= 0.0 && e < 0.0);
    let pi = vec2<f32>(u, select(P(P_KI) * e, 0.0, wound));
    let fixed = vec2<f32>(select(P(P_COMMAND), 1.0, law == 3u), 0.0);
    return select(pi, fixed, law >= 2u);
}

// MODEL 2.1: T_e = T_m + (T_m + T_f) Σ a_k sin(kθ − ψ_k) − J_osc ω_p² sin 2θ (Engine::torque).
// Returns (T_e, sin 2θ, cos 2θ).
fn engine_torque(theta: f32, w_p: f32, t_m: f32) -> vec3<f32> {
    let s2 = sin(2.0 * theta);
    let c2 = cos(2.0 * theta);
    let s4 = 2.0 * s2 * c2;
    let c4 = c2 * c2 - s2 * s2;
    let s6 = s4 * c2 + c4 * s2;
    let c6 = c4 * c2 - s4 * s2;
    let pulse = P(P_A2) * (s2 * P(P_CPSI2) - c2 * P(P_SPSI2)) + P(P_A4) * (s4 * P(P_CPSI4) - c4 * P(P_SPSI4))
        + P(P_A6) * (s6 * P(P_CPSI6) - c6 * P(P_SPSI6));
    let t_e = t_m + (t_m + P(P_T_F)) * pulse - P(P_J_OSC) * w_p * w_p * s2;
    return vec3<f32>(t_e, s2, c2);
}

// MODEL 2.5: elastic end-stop S(φ, φ̇; a, k, c) = sgn(φ) k p + c tanh(1.83 p/p95) φ̇ (Damper::end_stop).
fn end_stop(phi: f32, phi_dot: f32, a: f32, k: f32, c: f32) -> f32 {
    let p = max(abs(phi) - a, 0.0);
    return sgn(phi) * k * p + c * tanh(P(P_DAMP_RAMP) * p) * phi_dot;
}

// MODEL 2.5: T_d = k1 φ + c1 φ̇ + S(φ1, k2, c2) + S(φ2, k_stop, c_stop) (Damper::torque).
fn damper_torque(phi: f32, phi_dot: f32) -> f32 {
    return P(P_K1) * phi + P(P_C1) * phi_dot + end_stop(phi, phi_dot, P(P_PHI1), P(P_K2), P(P_C2))
        + end_stop(phi, phi_dot, P(P_PHI2), P(P_K_STOP), P(P_C_STOP));
}

// MODEL 2.4: slip-mode friction d u T_max tanh(2 max(d s, 2dV)/dV), or the bare tanh law
// (LockupClutch::slip_torque).
// One tanh for both laws (the bare law is the direction 1 on the raw slip; 1 · u is exact).
fn lockup_slip_torque(u: f32, slip: f32, dir: f32) -> f32 {
    let bare = P(P_BARE_TANH) > 0.5;
    let x = select(max(dir * slip, 2.0 * P(P_DV)), slip, bare);
    return select(dir, 1.0, bare) * u * P(P_CAP) * tanh(x * P(P_TWO_OVER_DV));
}

// MODEL 2.6: T = k dz(δ, b) + c δ̇ in contact (Connection::torque). The chain itself, chain_rhs(),
// is generated with its connections unrolled.
fn connection_torque(twist: f32, rate: f32, k: f32, c: f32, half_backlash: f32) -> f32 {
    let excess = abs(twist) - half_backlash;
    return select(k * sgn(twist) * excess + c * rate, 0.0, excess <= 0.0);
}

// MODEL 2.7: road load and tyre damper (Vehicle::road_force, Vehicle::tyre_torque).
fn road_force(v: f32) -> f32 {
    return P(P_DRAG) * v * abs(v) + (P(P_ROLL0) + P(P_ROLL1) * v) * sgn(v) + P(P_GRADE_F);
}

fn tyre_torque(w_rim: f32, v: f32) -> f32 {
    let ct = P(P_TYRE) / max(v, 1.0);
    return ct * (w_rim - v * P(P_INV_RW));
}

// The right-hand side for fixed modes (Plant::rhs): reads ys, writes dy.
fn driveline_rhs(t: f32, m: Modes) -> Aux {
    var a: Aux;
    let w_p = ys[I_W_P];
    let w_c = select(ys[I_W_C], w_p, m.stick);
    let w_t = ys[I_W_T];
    let w_s = select(0.0, ys[I_W_S], m.stator_free);
    let q = ys[I_Q];

    // Governor (MODEL 4).
    let lag1 = ys[I_GOV1];
    let lag2 = ys[I_GOV2];
    let w_ref = P(P_W0) + P(P_RATE) * min(t, P(P_T_RAMP));
    let gov = governor_torque(ys[I_XG], lag2, w_ref, wot_torque(lag2));
    let t_m = gov.x;
    dy[I_GOV1] = (w_p - lag1) * P(P_G_INV_TAU);
    dy[I_GOV2] = (lag1 - lag2) * P(P_G_INV_TAU);
    dy[I_XG] = gov.y;

    // Engine (MODEL 2.1).
    let eng = engine_torque(ys[I_THETA], w_p, t_m);

    // Slip controller (MODEL 3).
    let w_pf = ys[I_WPF];
    let w_tf = ys[I_WTF];
    let cmd = eccc_command(w_pf, w_tf, ys[I_XI], t_m);
    let u = cmd.x;
    dy[I_WPF] = (w_p - w_pf) * P(P_INV_TAU_F);
    dy[I_WTF] = (w_t - w_tf) * P(P_INV_TAU_F);
    dy[I_XI] = cmd.y;

    // Damper (MODEL 2.5) and lock-up clutch (MODEL 2.4).
    let phi_dot = w_c - w_t;
    let t_d = damper_torque(ys[I_PHI], phi_dot);
    var t_slip = 0.0;
    if (!m.stick) {
        t_slip = lockup_slip_torque(u, w_p - w_c, m.slip_dir);
    }

    // Converter fluid (MODEL 2.2, Converter::flow).
    let v = q * P(P_INV_AREA);
    var cp: f32; var ct: f32; var cs: f32; var dp: f32; var dt: f32; var ds: f32; var sq: f32;
    if (q >= 0.0) {
        cp = P(P_RP) * w_p + v * P(P_TAN_P);
        ct = P(P_RT) * w_t + v * P(P_TAN_T);
        cs = P(P_RS) * w_s + v * P(P_TAN_S);
        dp = cs - (P(P_RS) * w_p + v * P(P_TAN_PI));
        dt = cp - (P(P_RP) * w_t + v * P(P_TAN_TI));
        ds = ct - (P(P_RT) * w_s + v * P(P_TAN_SI));
        sq = 1.0;
    } else {
        cp = P(P_RP) * w_t + v * P(P_TAN_TI);
        ct = P(P_RT) * w_s + v * P(P_TAN_SI);
        cs = P(P_RS) * w_p + v * P(P_TAN_PI);
        dp = cp - (P(P_RP) * w_p + v * P(P_TAN_P));
        dt = ct - (P(P_RT) * w_t + v * P(P_TAN_T));
        ds = cs - (P(P_RS) * w_s + v * P(P_TAN_S));
        sq = -1.0;
    }
    let half_rho = 0.5 * P(P_RHO);
    let pressure_loss = half_rho * (P(P_SHOCK_P) * dp * dp + P(P_SHOCK_T) * dt * dt + P(P_SHOCK_S) * ds * ds)
        + half_rho * P(P_FRICTION) * v * v;
    let h_p = P(P_RP) * cp - P(P_RS) * cs;
    let h_t = P(P_RT) * ct - P(P_RP) * cp;
    let h_s = P(P_RS) * cs - P(P_RT) * ct;
    let rho_q = P(P_RHO) * q;
    let tau_p = -rho_q * h_p;
    let tau_t = -rho_q * h_t;
    let tau_s = -rho_q * h_s;
    let flow_rhs = P(P_RHO) * (w_p * h_p + w_t * h_t + w_s * h_s) - sq * pressure_loss;

    // Chain (MODEL 2.6, 2.7).
    let chain = chain_rhs();
    let hub_load = chain.hub_load;
    let t_ss = chain.t_ss;
    var alpha_d = chain.alpha_d;
    var w_d = chain.w_d;
    let diff_rotor = u32(P(P_DIFF_ROTOR));
    // Rim and vehicle.
    let w_rim = ys[I_RIM];
    let veh_v = ys[I_V];
    if (P(P_RIGID_TYRES) > 0.5) {
        let a_rim = (t_ss - P(P_RW) * road_force(P(P_RW) * w_rim)) * P(P_INV_INERTIA + N_CONN);
        dy[I_RIM] = a_rim;
        dy[I_V] = P(P_RW) * a_rim;
    } else {
        let t_tyre = tyre_torque(w_rim, veh_v);
        dy[I_RIM] = (t_ss - t_tyre) * P(P_INV_INERTIA + N_CONN);
        dy[I_V] = (t_tyre * P(P_INV_RW) - road_force(veh_v)) * P(P_INV_MASS);
    }

    // Coupled block [ω̇_p, ω̇_t, ω̇_s, Q̇] (MODEL 2.1–2.3, FactoredBlock::solve).
    let pump_ext = select(eng.x - t_slip, eng.x - t_d, m.stick);
    let inv_d0 = block_coeff(0u, m.stick, m.stator_free);
    let inv_d1 = block_coeff(1u, m.stick, m.stator_free);
    let inv_d2 = block_coeff(2u, m.stick, m.stator_free);
    let b0 = block_coeff(3u, m.stick, m.stator_free);
    let b1 = block_coeff(4u, m.stick, m.stator_free);
    let b2 = block_coeff(5u, m.stick, m.stator_free);
    let inv_schur = block_coeff(6u, m.stick, m.stator_free);
    let r0 = pump_ext + tau_p;
    let r1 = t_d - hub_load + tau_t;
    let r2 = tau_s;
    var rq = flow_rhs - b0 * r0 * inv_d0 - b1 * r1 * inv_d1;
    if (m.stator_free) {
        rq -= b2 * r2 * inv_d2;
    }
    let q_dot = rq * inv_schur;
    var a_s = 0.0;
    if (m.stator_free) {
        a_s = (r2 - b2 * q_dot) * inv_d2;
    }
    let a_p = (r0 - b0 * q_dot) * inv_d0;
    let a_t = (r1 - b1 * q_dot) * inv_d1;
    dy[I_THETA] = w_p;
    dy[I_W_P] = a_p;
    dy[I_W_C] = select((t_slip - t_d) * P(P_INV_J_C), a_p, m.stick);
    dy[I_PHI] = phi_dot;
    dy[I_W_T] = a_t;
    dy[I_W_S] = a_s;
    dy[I_Q] = q_dot;
    if (diff_rotor == 0u) {
        alpha_d = a_t * P(P_INV_DIFF_FACTOR);
        w_d = w_t * P(P_INV_DIFF_FACTOR);
    }

    a.t_e = eng.x;
    a.t_m = t_m;
    a.u = u;
    a.t_lu = select(t_slip, t_d + P(P_J_C) * a_p, m.stick);
    a.t_d = t_d;
    a.tau_p = tau_p;
    a.tau_t = tau_t;
    a.tau_s = tau_s;
    a.t_ss = t_ss;
    a.alpha_p = a_p;
    a.w_ref = w_ref;
    a.alpha_d = alpha_d;
    a.w_d = w_d;
    a.sin2 = eng.y;
    a.cos2 = eng.z;
    a.stator_reaction = select(b2 * q_dot - tau_s, 0.0, m.stator_free);
    a.pressure_loss = pressure_loss;
    a.q_dot = q_dot;
    return a;
}

// MODEL 5: the integrands at one stage, weighted by b (stage_integrands in src/metrics.rs).
fn add_integrands(b: f32, a: Aux) {
    let w_p = ys[I_W_P];
    let t_eo = a.t_e - P(P_J_E) * a.alpha_p;
    let wc = w_p * a.cos2;
    let ws = w_p * a.sin2;
    weighted[IG_TIME] += b;
    weighted[IG_ANGLE] += b * w_p;
    weighted[IG_E_ENGINE] += b * (t_eo * w_p);
    weighted[IG_E_SIDE_SHAFT] += b * (a.t_ss * a.w_d);
    weighted[IG_A_P] += b * a.alpha_p;
    weighted[IG_A_P2] += b * (a.alpha_p * a.alpha_p);
    weighted[IG_A_D] += b * a.alpha_d;
    weighted[IG_A_D2] += b * (a.alpha_d * a.alpha_d);
    weighted[IG_C0] += b * wc;
    weighted[IG_S0] += b * ws;
    // Locations engine, transmission input, differential, rim (metrics::LOCATIONS), on
    // d_x = ω_x − r_x ω_ref (stage_integrands).
    let w_down = a.w_ref - P(P_REF_SLIP);
    let d_e = w_p - P(P_LOC_R + 0u) * a.w_ref;
    let d_in = ys[I_W_T] - P(P_LOC_R + 1u) * w_down;
    let d_d = a.w_d - P(P_LOC_R + 2u) * w_down;
    let d_rim = ys[I_RIM] - P(P_LOC_R + 3u) * w_down;
    weighted[IG_W_DTH + 0u] += b * (d_e * w_p);
    weighted[IG_CS + 0u] += b * (d_e * wc);
    weighted[IG_CS + 1u] += b * (d_e * ws);
    weighted[IG_W_DTH + 1u] += b * (d_in * w_p);
    weighted[IG_CS + 2u] += b * (d_in * wc);
    weighted[IG_CS + 3u] += b * (d_in * ws);
    weighted[IG_W_DTH + 2u] += b * (d_d * w_p);
    weighted[IG_CS + 4u] += b * (d_d * wc);
    weighted[IG_CS + 5u] += b * (d_d * ws);
    weighted[IG_W_DTH + 3u] += b * (d_rim * w_p);
    weighted[IG_CS + 6u] += b * (d_rim * wc);
    weighted[IG_CS + 7u] += b * (d_rim * ws);
    weighted[IG_U] += b * a.u;
    weighted[IG_SLIP] += b * (w_p - ys[I_W_T]);
    weighted[IG_TAU_P] += b * a.tau_p;
    weighted[IG_T_LU] += b * a.t_lu;
    weighted[IG_T_M] += b * a.t_m;
    weighted[IG_LOSS] += b * (abs(ys[I_Q]) * a.pressure_loss);
}

// Plant::begin_step, taken apart. On a software adapter both sides of every branch execute
// (masked), so begin_step's re-evaluation loop would cost a fifth RHS at every step, and
// can_transmit a second governor and controller evaluation. Instead the RHS at the step start is
// evaluated once in the current modes; a step whose modes switch spends that iteration of the step
// loop without advancing, and the next iteration re-evaluates in the new modes.

// The stator locks at the step start if it turned backwards (before the RHS). Reads/writes y.
fn stator_lock(m: ptr<function, Modes>) {
    if ((*m).stator_free && y[I_W_S] <= 0.0) {
        (*m).stator_free = false;
        y[I_W_S] = 0.0;
    }
}

// Clutch engagement at the step start (Plant::begin_step, can_transmit): a slipping clutch whose
// slip reached zero or reversed sticks if the command is positive. The command at the step start is
// the RHS's `a.u`: the governor and controller states it depends on are the ones can_transmit reads,
// and engagement changes only ω_p and ω_c. Otherwise u = 0 (u is clamped to [0, 1], and the fixed
// law's command is validated to [0, 1]), so the slip torque is ±0 in either direction and turning
// slip_dir needs no re-evaluation. True if the clutch stuck (re-evaluate).
fn engage(a: Aux, m: ptr<function, Modes>) -> bool {
    let slip = y[I_W_P] - y[I_W_C];
    if (P(P_BARE_TANH) < 0.5 && !(*m).stick && (*m).slip_dir * slip <= 0.0) {
        if (a.u > 0.0) {
            let jp = P(P_J_EP);
            let jc = P(P_J_C);
            let w = (jp * y[I_W_P] + jc * y[I_W_C]) / (jp + jc);
            y[I_W_P] = w;
            y[I_W_C] = w;
            (*m).stick = true;
            return true;
        } else if (slip != 0.0) {
            (*m).slip_dir = sign(slip);
        }
    }
    return false;
}

// The switches the RHS at the step start calls for (clutch slips, stator frees); true if one was
// made, and the RHS must be evaluated again in the new modes.
fn mode_switch(a: Aux, m: ptr<function, Modes>) -> bool {
    if ((*m).stick && abs(a.t_lu) > a.u * P(P_CAP)) {
        (*m).stick = false;
        (*m).slip_dir = select(-1.0, 1.0, a.t_lu >= 0.0);
        return true;
    }
    if (!(*m).stator_free && a.stator_reaction < 0.0) {
        (*m).stator_free = true;
        y[I_W_S] = 0.0;
        return true;
    }
    return false;
}

// all_finite(): generated; NaN fails every comparison and ±inf fails the bound |y_i| ≤ 3e38.

// Closes the waiting revolution into the window held in the private slot
// (WindowSums::add_revolution; the sums and counts are the generated add_closed_to_slot).
fn close_revolution() {
    add_closed_to_slot();
    wsum[W_REVS] += 1.0;
    let e = closed[IG_SLIP] / closed[IG_TIME] * RAD_S_TO_RPM - P(P_SLIP_REQ_RPM);
    wsum[W_ERR_SUM] += e;
    wsum[W_ERR_SQ] += e * e;
    wsum[W_ERR_MAX] = max(wsum[W_ERR_MAX], abs(e));
}

// Closes the revolution waiting in `closed` into window w, first swapping the private slot if it
// holds another window (never with a single window: N_WIN is a constant of the pipeline).
fn close_waiting(wins: u32, win: ptr<function, u32>, w: u32) {
    if (N_WIN > 1u && w != *win) {
        store_slot(wins + *win * S_WIN_STRIDE);
        *win = w;
        load_slot(wins + w * S_WIN_STRIDE);
    }
    close_revolution();
}

// The step loop. One iteration either advances the instance by one RK4 step or, when the modes
// switched at the step start, only re-evaluates (see engage, mode_switch). Iterations run in chunks
// of job.chunk; an ended revolution waits in `closed` until the chunk ends, where it is closed into
// its window (swapping the private window slot with the storage buffer if it is another one), the
// only storage traffic of the loop. A second revolution ending in the same chunk (a chunk is
// shorter than a revolution, so only after a speed excursion) waits, its invocation idle, until then.
@compute @workgroup_size(WORKGROUP_SIZE)
fn integrate(@builtin(global_invocation_id) gid: vec3<u32>) {
    let inst = gid.x;
    if (inst >= job.n_instances) {
        return;
    }
    let cb = inst * C_STRIDE;
    if (control[cb + 1u] != STATUS_RUNNING) {
        return;
    }
    atomicAdd(&check[1], 1u);
    load_params(inst * P_STRIDE);
    let sb = inst * S_STRIDE;
    load_y(sb + S_Y);
    load_carry(sb + S_CARRY);
    load_rev(sb);
    var m: Modes;
    m.stick = state[sb + S_MODES + 0u] > 0.5;
    m.slip_dir = state[sb + S_MODES + 1u];
    m.stator_free = state[sb + S_MODES + 2u] > 0.5;
    var win = u32(state[sb + S_MODES + 3u]);
    // 0: a fresh step; 1 + n: the step start's RHS evaluated, engagement checked, n of begin_step's
    // (at most 2) slip/free switches made.
    var phase = u32(state[sb + S_MODES + 4u]);
    let wins = sb + S_WIN;
    load_slot(wins + win * S_WIN_STRIDE);
    var step = control[cb + 0u];
    var status = STATUS_RUNNING;
    var measuring = control[cb + 2u];
    let dt = job.dt;
    let max_steps = u32(P(P_MAX_STEPS));
    let sched = P(P_SCHED) > 0.5;
    // Iterations this invocation went through (idle ones included): a running invocation must
    // reach job.iterations, or the driver cut a loop short.
    var iterations = 0u;
    // A revolution waits in `closed` (for window `closed_win`) / a second one waits in `rev`.
    var waiting = false;
    var closed_win = 0u;
    var stalled = false;
    var stalled_win = 0u;
    // Revolutions closed or waiting in window 0 (steady schedule): completion is known at once.
    var revs = wsum[W_REVS];
    var done = 0u;
    loop {
        if (done >= job.iterations || status != STATUS_RUNNING) {
            break;
        }
        let chunk = min(job.chunk, job.iterations - done);
        for (var it = 0u; it < chunk; it++) {
            iterations += 1u;
            if (stalled) {
                continue;
            }
            if (step >= max_steps) {
                status = select(STATUS_STEP_LIMIT, STATUS_COMPLETED, sched);
                break;
            }
            let t = f32(step) * dt;
            if (phase == 0u) {
                // Mode counts at the step start (ModeCounts::record), then the stator lock.
                let phi = abs(y[I_PHI]);
                rev_counts[0] += 1.0;
                rev_counts[1] += select(0.0, 1.0, m.stick);
                rev_counts[2] += select(0.0, 1.0, m.stator_free);
                rev_counts[3] += select(0.0, 1.0, phi > P(P_PHI1));
                rev_counts[4] += select(0.0, 1.0, phi > P(P_PHI2));
                stator_lock(&m);
            }
            ys_from_y();
            let a1 = driveline_rhs(t, m);
            var switched = false;
            if (phase == 0u) {
                phase = 1u;
                switched = engage(a1, &m);
            }
            if (!switched && phase < 3u) {
                switched = mode_switch(a1, &m);
                if (switched) {
                    phase += 1u;
                }
            }
            if (switched) {
                continue;
            }
            phase = 0u;
            k1_from_dy();
            let before = y[I_THETA] >= TWO_PI;

            // RK4 (src/integrate/tableau.rs rk4_finish) with the stage integrands.
            clear_weighted();
            add_integrands(RK4_B0, a1);
            let half = 0.5 * dt;
            ys_from_k1(half);
            add_integrands(RK4_B1, driveline_rhs(t + half, m));
            k2_from_dy();
            ys_from_k2(half);
            add_integrands(RK4_B1, driveline_rhs(t + half, m));
            k3_from_dy();
            ys_from_k3(dt);
            add_integrands(RK4_B0, driveline_rhs(t + dt, m));
            rk4_combine(dt / 6.0);
            if (m.stick) {
                y[I_W_C] = y[I_W_P];
            }
            if (y[I_THETA] >= FOUR_PI) {
                y[I_THETA] -= FOUR_PI;
            }
            step += 1u;
            if (!all_finite()) {
                status = STATUS_NON_FINITE;
                break;
            }
            add_weighted_to_rev(dt);
            if ((y[I_THETA] >= TWO_PI) == before) {
                continue;
            }
            // A revolution ended at this step: it waits for the chunk's end, or is dropped.
            var keep = false;
            var kw = 0u;
            if (!sched) {
                if (measuring == 1u) {
                    keep = true;
                    revs += 1.0;
                } else if (f32(step) * dt >= P(P_SETTLE)) {
                    measuring = 1u;
                }
            } else {
                let n_rev = rev[IG_ANGLE] / rev[IG_TIME];
                let kwf = floor((n_rev - P(P_WIN_LO)) / P(P_WIN_WIDTH));
                if (kwf >= 0.0 && kwf < f32(N_WIN)) {
                    keep = true;
                    kw = u32(kwf);
                }
            }
            if (keep) {
                if (waiting) {
                    stalled = true;
                    stalled_win = kw;
                    continue;
                }
                rev_to_closed();
                closed_win = kw;
                waiting = true;
            }
            clear_rev();
            if (keep && !sched && revs >= P(P_REVS)) {
                status = STATUS_COMPLETED;
                break;
            }
        }
        done += chunk;
        // The chunk's end: close the waiting revolutions, in order.
        if (waiting) {
            close_waiting(wins, &win, closed_win);
            waiting = false;
        }
        if (stalled) {
            rev_to_closed();
            clear_rev();
            close_waiting(wins, &win, stalled_win);
            stalled = false;
            if (!sched && revs >= P(P_REVS)) {
                status = STATUS_COMPLETED;
            }
        }
    }
    store_slot(wins + win * S_WIN_STRIDE);
    store_y(sb + S_Y);
    store_carry(sb + S_CARRY);
    store_rev(sb);
    state[sb + S_MODES + 0u] = select(0.0, 1.0, m.stick);
    state[sb + S_MODES + 1u] = m.slip_dir;
    state[sb + S_MODES + 2u] = select(0.0, 1.0, m.stator_free);
    state[sb + S_MODES + 3u] = f32(win);
    state[sb + S_MODES + 4u] = f32(phase);
    control[cb + 0u] = step;
    control[cb + 1u] = status;
    control[cb + 2u] = measuring;
    control[cb + 3u] = iterations;
    if (status == STATUS_RUNNING && iterations < job.iterations) {
        atomicAdd(&check[0], 1u);
    }
}

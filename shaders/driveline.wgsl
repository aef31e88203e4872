// The driveline of MODEL.md in WGSL (f32): one invocation integrates one instance with classic RK4,
// switches modes at step boundaries and accumulates the section-5 metrics on line.
//
// Mirrors src/model/plant.rs (driveline_rhs ↔ Plant::rhs, begin_step ↔ Plant::begin_step), the
// components in src/model/*.rs and src/metrics.rs (stage_integrands, close_revolution). Same names,
// same order of terms, MODEL sections in the comments.
//
// The host prepends a generated header (src/integrate/gpu/layout.rs) with:
//   N_CONN, N_STATES, N_WIN, N_IG, WORKGROUP_SIZE, P_STRIDE, S_STRIDE, C_STRIDE, WOT_POINTS,
//   the parameter offsets P_*, the state offsets S_*, the state indices I_*.
// Every parameter lives at params[instance * P_STRIDE + P_NAME].
//
// Bindings:
//   0: params  — per-instance parameters, read only (f32, layout P_*).
//   1: state   — per-instance integration state and accumulators (f32, layout S_*).
//   2: control — per-instance counters (u32: step, status, measuring, executed).
//   3: check   — two atomics per dispatch: [invocations still running that executed fewer steps
//                than asked (must stay 0), running invocations].
//   4: job     — uniform: instance count, steps to take, dt.

struct Job {
    n_instances: u32,
    steps: u32,
    dt: f32,
    _pad: u32,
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

var<private> pbase: u32;

fn P(k: u32) -> f32 {
    return params[pbase + k];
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
var<private> weighted: array<f32, N_IG>;

fn sgn(x: f32) -> f32 {
    return select(-1.0, 1.0, x >= 0.0);
}

// MODEL 2.1: full-load torque, linear interpolation held at the ends (Engine::wot).
fn wot_torque(w: f32) -> f32 {
    if (w <= P(P_WOT_W + 0u)) {
        return P(P_WOT_T + 0u);
    }
    let n = u32(P(P_WOT_LEN));
    for (var k = 1u; k < WOT_POINTS; k++) {
        if (k >= n) {
            break;
        }
        if (w < P(P_WOT_W + k)) {
            let f = (w - P(P_WOT_W + k - 1u)) / (P(P_WOT_W + k) - P(P_WOT_W + k - 1u));
            return P(P_WOT_T + k - 1u) + f * (P(P_WOT_T + k) - P(P_WOT_T + k - 1u));
        }
    }
    return P(P_WOT_T + n - 1u);
}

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
// Returns (u, ẋ_I).
fn eccc_command(w_p_filt: f32, w_t_filt: f32, x_i: f32, t_m: f32) -> vec2<f32> {
    let law = u32(P(P_LAW));
    if (law == 3u) {
        return vec2<f32>(1.0, 0.0);
    }
    if (law == 2u) {
        return vec2<f32>(P(P_COMMAND), 0.0);
    }
    let slip_rpm = (w_p_filt - w_t_filt) * RAD_S_TO_RPM;
    var e: f32;
    if (law == 0u) {
        e = slip_rpm - P(P_SLIP_REQ_RPM);
    } else {
        e = slip_rpm / P(P_SLIP_REQ_RPM) - 1.0;
    }
    let raw = P(P_K_FF) * t_m * P(P_INV_CAP) + x_i + P(P_KP) * e;
    let u = min(max(raw, 0.0), 1.0);
    let wound = (raw >= 1.0 && e > 0.0) || (raw <= 0.0 && e < 0.0);
    return vec2<f32>(u, select(P(P_KI) * e, 0.0, wound));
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
fn lockup_slip_torque(u: f32, slip: f32, dir: f32) -> f32 {
    if (P(P_BARE_TANH) > 0.5) {
        return u * P(P_CAP) * tanh(2.0 * slip / P(P_DV));
    }
    let x = max(dir * slip, 2.0 * P(P_DV));
    return dir * u * P(P_CAP) * tanh(2.0 * x / P(P_DV));
}

// MODEL 2.6: T = k dz(δ, b) + c δ̇ in contact (Connection::torque).
fn connection_torque(j: u32, twist: f32, rate: f32) -> f32 {
    let base = P_CONN + 4u * j;
    let excess = abs(twist) - P(base + 3u);
    if (excess <= 0.0) {
        return 0.0;
    }
    return P(base + 0u) * sgn(twist) * excess + P(base + 1u) * rate;
}

// MODEL 2.7: road load and tyre damper (Vehicle::road_force, Vehicle::tyre_torque).
fn road_force(v: f32) -> f32 {
    return P(P_DRAG) * v * abs(v) + (P(P_ROLL0) + P(P_ROLL1) * v) * sgn(v) + P(P_GRADE_F);
}

fn tyre_torque(w_rim: f32, v: f32) -> f32 {
    let ct = P(P_TYRE) / max(v, 1.0);
    return ct * (w_rim - v / P(P_RW));
}

// Rotor r's speed index in the state vector (Layout::rotor_speed).
fn rotor_index(r: u32) -> u32 {
    if (r == 0u) {
        return I_W_T;
    }
    return I_CHAIN + 2u * (r - 1u) + 1u;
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
    var t_conn_prev = 0.0;
    var hub_load = 0.0;
    var t_ss = 0.0;
    var alpha_d = 0.0;
    var w_d = 0.0;
    let diff_rotor = u32(P(P_DIFF_ROTOR));
    for (var j = 0u; j < N_CONN; j++) {
        let ratio = P(P_CONN + 4u * j + 2u);
        let w_in = ys[rotor_index(j)];
        let w_out = ys[rotor_index(j + 1u)];
        let rate = w_in / ratio - w_out;
        let t_j = connection_torque(j, ys[I_CHAIN + 2u * j], rate);
        dy[I_CHAIN + 2u * j] = rate;
        if (j == 0u) {
            hub_load = t_j / ratio;
        } else {
            let acc = (t_conn_prev - t_j / ratio) / P(P_INERTIA + j);
            dy[rotor_index(j)] = acc;
            if (j == diff_rotor) {
                alpha_d = acc / P(P_DIFF_FACTOR);
                w_d = w_in / P(P_DIFF_FACTOR);
            }
        }
        if (j == N_CONN - 1u) {
            t_ss = t_j;
        }
        t_conn_prev = t_j;
    }
    // Rim and vehicle.
    let w_rim = ys[I_RIM];
    let veh_v = ys[I_V];
    if (P(P_RIGID_TYRES) > 0.5) {
        let a_rim = (t_ss - P(P_RW) * road_force(P(P_RW) * w_rim)) / P(P_INERTIA + N_CONN);
        dy[I_RIM] = a_rim;
        dy[I_V] = P(P_RW) * a_rim;
    } else {
        let t_tyre = tyre_torque(w_rim, veh_v);
        dy[I_RIM] = (t_ss - t_tyre) / P(P_INERTIA + N_CONN);
        dy[I_V] = (t_tyre / P(P_RW) - road_force(veh_v)) / P(P_MASS);
    }

    // Coupled block [ω̇_p, ω̇_t, ω̇_s, Q̇] (MODEL 2.1–2.3, FactoredBlock::solve).
    let pump_ext = select(eng.x - t_slip, eng.x - t_d, m.stick);
    let blk = P_BLOCKS + 7u * (2u * u32(m.stick) + u32(m.stator_free));
    let r0 = pump_ext + tau_p;
    let r1 = t_d - hub_load + tau_t;
    let r2 = tau_s;
    var rq = flow_rhs - P(blk + 3u) * r0 * P(blk + 0u) - P(blk + 4u) * r1 * P(blk + 1u);
    if (m.stator_free) {
        rq -= P(blk + 5u) * r2 * P(blk + 2u);
    }
    let q_dot = rq * P(blk + 6u);
    var a_s = 0.0;
    if (m.stator_free) {
        a_s = (r2 - P(blk + 5u) * q_dot) * P(blk + 2u);
    }
    let a_p = (r0 - P(blk + 3u) * q_dot) * P(blk + 0u);
    let a_t = (r1 - P(blk + 4u) * q_dot) * P(blk + 1u);
    dy[I_THETA] = w_p;
    dy[I_W_P] = a_p;
    dy[I_W_C] = select((t_slip - t_d) / P(P_J_C), a_p, m.stick);
    dy[I_PHI] = phi_dot;
    dy[I_W_T] = a_t;
    dy[I_W_S] = a_s;
    dy[I_Q] = q_dot;
    if (diff_rotor == 0u) {
        alpha_d = a_t / P(P_DIFF_FACTOR);
        w_d = w_t / P(P_DIFF_FACTOR);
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
    a.alpha_d = alpha_d;
    a.w_d = w_d;
    a.sin2 = eng.y;
    a.cos2 = eng.z;
    a.stator_reaction = select(P(blk + 5u) * q_dot - tau_s, 0.0, m.stator_free);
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
    let sp = array<f32, 4>(w_p, ys[I_W_T], a.w_d, ys[I_RIM]);
    for (var k = 0u; k < 4u; k++) {
        weighted[IG_W_DTH + k] += b * (sp[k] * w_p);
        weighted[IG_CS + 2u * k] += b * (sp[k] * wc);
        weighted[IG_CS + 2u * k + 1u] += b * (sp[k] * ws);
    }
    weighted[IG_U] += b * a.u;
    weighted[IG_SLIP] += b * (w_p - ys[I_W_T]);
    weighted[IG_TAU_P] += b * a.tau_p;
    weighted[IG_T_LU] += b * a.t_lu;
    weighted[IG_T_M] += b * a.t_m;
    weighted[IG_LOSS] += b * (abs(ys[I_Q]) * a.pressure_loss);
}

// Mode switches at a step boundary, then k1 in the final modes (Plant::begin_step). Reads/writes y.
fn begin_step(t: f32, m: ptr<function, Modes>) -> Aux {
    if ((*m).stator_free && y[I_W_S] <= 0.0) {
        (*m).stator_free = false;
        y[I_W_S] = 0.0;
    }
    let slip = y[I_W_P] - y[I_W_C];
    if (P(P_BARE_TANH) < 0.5 && !(*m).stick && (*m).slip_dir * slip <= 0.0) {
        // can_transmit: the command now.
        let lag2 = y[I_GOV2];
        let w_ref = P(P_W0) + P(P_RATE) * min(t, P(P_T_RAMP));
        let gov = governor_torque(y[I_XG], lag2, w_ref, wot_torque(lag2));
        let cmd = eccc_command(y[I_WPF], y[I_WTF], y[I_XI], gov.x);
        if (cmd.x > 0.0) {
            let jp = P(P_J_EP);
            let jc = P(P_J_C);
            let w = (jp * y[I_W_P] + jc * y[I_W_C]) / (jp + jc);
            y[I_W_P] = w;
            y[I_W_C] = w;
            (*m).stick = true;
        } else if (slip != 0.0) {
            (*m).slip_dir = sign(slip);
        }
    }
    for (var i = 0u; i < N_STATES; i++) {
        ys[i] = y[i];
    }
    var a = driveline_rhs(t, *m);
    for (var it = 0u; it < 2u; it++) {
        if ((*m).stick && abs(a.t_lu) > a.u * P(P_CAP)) {
            (*m).stick = false;
            (*m).slip_dir = select(-1.0, 1.0, a.t_lu >= 0.0);
        } else if (!(*m).stator_free && a.stator_reaction < 0.0) {
            (*m).stator_free = true;
            y[I_W_S] = 0.0;
            ys[I_W_S] = 0.0;
        } else {
            break;
        }
        a = driveline_rhs(t, *m);
    }
    for (var i = 0u; i < N_STATES; i++) {
        k1[i] = dy[i];
    }
    return a;
}

fn all_finite() -> bool {
    var ok = true;
    for (var i = 0u; i < N_STATES; i++) {
        let v = y[i];
        // NaN fails every comparison; ±inf fails the bound.
        ok = ok && (abs(v) <= 3.0e38);
    }
    return ok;
}

// Kahan add into state[idx] (sum) and state[idx + 1] (compensation), as Kahan::add.
fn kahan_add(idx: u32, x: f32) {
    let yv = x - state[idx + 1u];
    let tv = state[idx] + yv;
    state[idx + 1u] = (tv - state[idx]) - yv;
    state[idx] = tv;
}

// Closes the revolution in progress into window w (WindowSums::add_revolution), then clears it.
fn close_revolution(sb: u32, w: u32) {
    let wb = sb + S_WIN + w * S_WIN_STRIDE;
    for (var k = 0u; k < N_IG; k++) {
        kahan_add(wb + 2u * k, state[sb + S_REV + k]);
    }
    for (var c = 0u; c < 5u; c++) {
        state[wb + W_COUNTS + c] += state[sb + S_REV_COUNTS + c];
    }
    state[wb + W_REVS] += 1.0;
    let e = state[sb + S_REV + IG_SLIP] / state[sb + S_REV + IG_TIME] * RAD_S_TO_RPM - P(P_SLIP_REQ_RPM);
    state[wb + W_ERR_SUM] += e;
    state[wb + W_ERR_SQ] += e * e;
    state[wb + W_ERR_MAX] = max(state[wb + W_ERR_MAX], abs(e));
}

fn clear_revolution(sb: u32) {
    for (var k = 0u; k < N_IG; k++) {
        state[sb + S_REV + k] = 0.0;
    }
    for (var c = 0u; c < 5u; c++) {
        state[sb + S_REV_COUNTS + c] = 0.0;
    }
}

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
    pbase = inst * P_STRIDE;
    let sb = inst * S_STRIDE;
    for (var i = 0u; i < N_STATES; i++) {
        y[i] = state[sb + S_Y + i];
    }
    var m: Modes;
    m.stick = state[sb + S_MODES + 0u] > 0.5;
    m.slip_dir = state[sb + S_MODES + 1u];
    m.stator_free = state[sb + S_MODES + 2u] > 0.5;
    var step = control[cb + 0u];
    var status = STATUS_RUNNING;
    var measuring = control[cb + 2u];
    let dt = job.dt;
    let max_steps = u32(P(P_MAX_STEPS));
    var executed = 0u;
    for (var n = 0u; n < job.steps; n++) {
        if (step >= max_steps) {
            status = select(STATUS_STEP_LIMIT, STATUS_COMPLETED, P(P_SCHED) > 0.5);
            break;
        }
        let t = f32(step) * dt;
        // Mode counts at the step start (ModeCounts::record).
        let phi = abs(y[I_PHI]);
        state[sb + S_REV_COUNTS + 0u] += 1.0;
        state[sb + S_REV_COUNTS + 1u] += select(0.0, 1.0, m.stick);
        state[sb + S_REV_COUNTS + 2u] += select(0.0, 1.0, m.stator_free);
        state[sb + S_REV_COUNTS + 3u] += select(0.0, 1.0, phi > P(P_PHI1));
        state[sb + S_REV_COUNTS + 4u] += select(0.0, 1.0, phi > P(P_PHI2));
        let before = y[I_THETA] >= TWO_PI;

        // RK4 (src/integrate/tableau.rs rk4_finish) with the stage integrands.
        for (var k = 0u; k < N_IG; k++) {
            weighted[k] = 0.0;
        }
        let a1 = begin_step(t, &m);
        add_integrands(RK4_B0, a1);
        let half = 0.5 * dt;
        for (var i = 0u; i < N_STATES; i++) {
            ys[i] = y[i] + half * k1[i];
        }
        add_integrands(RK4_B1, driveline_rhs(t + half, m));
        for (var i = 0u; i < N_STATES; i++) {
            k2[i] = dy[i];
            ys[i] = y[i] + half * k2[i];
        }
        add_integrands(RK4_B1, driveline_rhs(t + half, m));
        for (var i = 0u; i < N_STATES; i++) {
            k3[i] = dy[i];
            ys[i] = y[i] + dt * k3[i];
        }
        add_integrands(RK4_B0, driveline_rhs(t + dt, m));
        let sixth = dt / 6.0;
        for (var i = 0u; i < N_STATES; i++) {
            y[i] += sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + dy[i]);
        }
        if (m.stick) {
            y[I_W_C] = y[I_W_P];
        }
        if (y[I_THETA] >= FOUR_PI) {
            y[I_THETA] -= FOUR_PI;
        }
        step += 1u;
        executed += 1u;
        if (!all_finite()) {
            status = STATUS_NON_FINITE;
            break;
        }
        for (var k = 0u; k < N_IG; k++) {
            state[sb + S_REV + k] += dt * weighted[k];
        }
        if ((y[I_THETA] >= TWO_PI) == before) {
            continue;
        }
        // A revolution ended at this step.
        if (P(P_SCHED) < 0.5) {
            if (measuring == 1u) {
                close_revolution(sb, 0u);
                if (state[sb + S_WIN + W_REVS] >= P(P_REVS)) {
                    clear_revolution(sb);
                    status = STATUS_COMPLETED;
                    break;
                }
            } else if (f32(step) * dt >= P(P_SETTLE)) {
                measuring = 1u;
            }
        } else {
            let n_rev = state[sb + S_REV + IG_ANGLE] / state[sb + S_REV + IG_TIME];
            let kw = floor((n_rev - P(P_WIN_LO)) / P(P_WIN_WIDTH));
            if (kw >= 0.0 && kw < f32(N_WIN)) {
                close_revolution(sb, u32(kw));
            }
        }
        clear_revolution(sb);
    }
    for (var i = 0u; i < N_STATES; i++) {
        state[sb + S_Y + i] = y[i];
    }
    state[sb + S_MODES + 0u] = select(0.0, 1.0, m.stick);
    state[sb + S_MODES + 1u] = m.slip_dir;
    state[sb + S_MODES + 2u] = select(0.0, 1.0, m.stator_free);
    control[cb + 0u] = step;
    control[cb + 1u] = status;
    control[cb + 2u] = measuring;
    control[cb + 3u] = executed;
    if (status == STATUS_RUNNING && executed < job.steps) {
        atomicAdd(&check[0], 1u);
    }
}

// The assembled driveline (src/model/plant.rs, docs/model.md §1): the right-hand side for fixed modes
// (driveline_rhs ↔ Plant::rhs) and the mode switches at a step start (stator_lock + engage +
// mode_switch ↔ Plant::begin_step). Same names, same order of terms as the Rust model.

// Per-instance discrete modes, switched at step boundaries and at switches located within a step
// (Modes, docs/model.md §2.3, 2.4, 7).
struct Modes {
    // Lock-up clutch stuck (plate part of the engine rotor).
    stick: bool,
    // Slip direction d = ±1 latched at breakaway.
    slip_dir: f32,
    // Stator freewheeling.
    stator_free: bool,
}

// Algebraic quantities of one RHS evaluation (Aux), for the mode switches and the metrics.
struct Aux {
    // Combustion torque T_e and mean engine torque T_m (governor output), N m.
    t_e: f32,
    t_m: f32,
    // Clutch command u (0..1).
    u: f32,
    // Torque through the lock-up clutch (slip: the friction law; stick: the joint torque), N m.
    t_lu: f32,
    // Damper torque T_d, N m.
    t_d: f32,
    // Fluid torques on pump, turbine, stator, N m.
    tau_p: f32,
    tau_t: f32,
    tau_s: f32,
    // Torque of both side shafts T_ss, N m.
    t_ss: f32,
    // Engine rotor acceleration ω̇_p, rad/s².
    alpha_p: f32,
    // Governor speed reference ω_ref(t), rad/s.
    w_ref: f32,
    // Slip setpoint s_req at the mean engine speed ω̄_g (and a 2-D map's mean torque T_m), rpm (slip_setpoint).
    s_req: f32,
    // Differential acceleration (rad/s²) and speed (rad/s).
    alpha_d: f32,
    w_d: f32,
    // sin 2θ, cos 2θ (reused by the order analysis).
    sin2: f32,
    cos2: f32,
    // Reaction a locked stator must supply, ρS_s Q̇ − τ_s, N m (0 when free).
    stator_reaction: f32,
    // Pressure loss P_L, Pa.
    pressure_loss: f32,
    // Torus flow rate derivative Q̇, m³/s².
    q_dot: f32,
}

// The state at the step start, the stage state the RHS reads and the derivative it writes.
var<private> y: array<f32, N_STATES>;
var<private> ys: array<f32, N_STATES>;
var<private> dy: array<f32, N_STATES>;

// The governor's speed reference (SpeedReference::at): ω_ref(t) = ω_0 + rate·min(t, t_ramp), rad/s.
fn speed_reference(t: f32) -> f32 {
    return P(P_W0) + P(P_RATE) * min(t, P(P_T_RAMP));
}

// A tip-in's progress (LoadStep::fraction): r(t) = clamp((t − t_step)·inv_rise, 0, 1), feedforward
// r ΔT on the governor and grade r ΔF on the road (0 outside a tip-in).
fn load_step_fraction(t: f32) -> f32 {
    return clamp((t - P(P_TIP_T_STEP)) * P(P_TIP_INV_RISE), 0.0, 1.0);
}

// Whether the governor is clamped at the full-load curve at time t in state y (Plant::at_full_load):
// T_m = T_wot(ω̄_g), the governor's torque as driveline_rhs evaluates it.
fn at_full_load(t: f32) -> bool {
    let lag2 = y[I_GOV2];
    let t_wot = wot_torque(lag2);
    let tip = load_step_fraction(t);
    return governor_torque(y[I_XG] + tip * P(P_TIP_D_TORQUE), lag2, speed_reference(t), t_wot).x >= t_wot;
}

// The right-hand side for fixed modes (Plant::rhs): reads ys, writes dy.
fn driveline_rhs(t: f32, m: Modes) -> Aux {
    var a: Aux;
    let w_p = ys[I_W_P];
    let w_c = select(ys[I_W_C], w_p, m.stick);
    let w_t = ys[I_W_T];
    let w_s = select(0.0, ys[I_W_S], m.stator_free);
    let q = ys[I_Q];

    // Governor (docs/model.md §4).
    let lag1 = ys[I_GOV1];
    let lag2 = ys[I_GOV2];
    let w_ref = speed_reference(t);
    let tip = load_step_fraction(t);
    let gov = governor_torque(ys[I_XG] + tip * P(P_TIP_D_TORQUE), lag2, w_ref, wot_torque(lag2));
    let t_m = gov.x;
    dy[I_GOV1] = (w_p - lag1) * P(P_G_INV_TAU);
    dy[I_GOV2] = (lag1 - lag2) * P(P_G_INV_TAU);
    dy[I_XG] = gov.y;

    // Engine (docs/model.md §2.1).
    let eng = engine_torque(ys[I_THETA], w_p, t_m);

    // Slip controller (docs/model.md §3), its setpoint looked up at the mean engine speed.
    let w_pf = ys[I_WPF];
    let w_tf = ys[I_WTF];
    let s_req = slip_setpoint(lag2, t_m);
    let cmd = eccc_command(w_pf, w_tf, ys[I_XI], t_m, s_req);
    let u = cmd.x;
    dy[I_WPF] = (w_p - w_pf) * P(P_INV_TAU_F);
    dy[I_WTF] = (w_t - w_tf) * P(P_INV_TAU_F);
    dy[I_XI] = cmd.y;

    // Damper (docs/model.md §2.5) and lock-up clutch (docs/model.md §2.4).
    let phi_dot = w_c - w_t;
    let t_d = damper_torque(ys[I_PHI], phi_dot);
    var t_slip = 0.0;
    if (!m.stick) {
        t_slip = lockup_slip_torque(u, w_p - w_c, m.slip_dir);
    }

    // Converter fluid (docs/model.md §2.2, Converter::flow).
    let flow = converter_flow(w_p, w_t, w_s, q);
    let tau_p = flow.tau_p;
    let tau_t = flow.tau_t;
    let tau_s = flow.tau_s;
    let flow_rhs = flow.flow_rhs;
    let pressure_loss = flow.pressure_loss;

    // Chain (docs/model.md §2.6, 2.7).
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
        let a_rim = (t_ss - P(P_RW) * (road_force(P(P_RW) * w_rim) + tip * P(P_TIP_D_GRADE_F))) * P(P_INV_INERTIA + N_CONN);
        dy[I_RIM] = a_rim;
        dy[I_V] = P(P_RW) * a_rim;
    } else {
        let t_tyre = tyre_torque(w_rim, veh_v);
        dy[I_RIM] = (t_ss - t_tyre) * P(P_INV_INERTIA + N_CONN);
        dy[I_V] = (t_tyre * P(P_INV_RW) - (road_force(veh_v) + tip * P(P_TIP_D_GRADE_F))) * P(P_INV_MASS);
    }

    // Coupled block [ω̇_p, ω̇_t, ω̇_s, Q̇] (docs/model.md §2.1–2.3, FactoredBlock::solve).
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
    a.s_req = s_req;
    a.alpha_d = alpha_d;
    a.w_d = w_d;
    a.sin2 = eng.y;
    a.cos2 = eng.z;
    a.stator_reaction = select(b2 * q_dot - tau_s, 0.0, m.stator_free);
    a.pressure_loss = pressure_loss;
    a.q_dot = q_dot;
    return a;
}

// Plant::begin_step, taken apart. On a software adapter both sides of every branch execute
// (masked), so begin_step's re-evaluation loop would cost a fifth RHS at every step, and
// can_transmit a second governor and controller evaluation. Instead the RHS at the step start is
// evaluated once in the current modes; a step whose modes switch spends that iteration of the step
// loop without advancing, and the next iteration re-evaluates in the new modes.

// The stator locks at the step start if it turned backwards (before the RHS), or where its stop
// was located within the last step (`located`). Reads/writes y.
fn stator_lock(m: ptr<function, Modes>, located: bool) {
    if ((*m).stator_free && (y[I_W_S] <= 0.0 || located)) {
        (*m).stator_free = false;
        y[I_W_S] = 0.0;
    }
}

// Clutch engagement at the step start (Plant::begin_step, can_transmit): a slipping clutch whose
// slip reached zero or reversed sticks if the command is positive. The command at the step start is
// the RHS's `a.u`: the governor and controller states it depends on are the ones can_transmit reads,
// and engagement changes only ω_p and ω_c. Otherwise u = 0 (u is clamped to [0, 1], and the fixed
// law's command is validated to [0, 1]), so the slip torque is ±0 in either direction and turning
// slip_dir needs no re-evaluation. `located`: the slip's zero was located within the last step.
// True if the clutch stuck (re-evaluate).
fn engage(a: Aux, m: ptr<function, Modes>, located: bool) -> bool {
    let slip = y[I_W_P] - y[I_W_C];
    if (P(P_BARE_TANH) < 0.5 && !(*m).stick && ((*m).slip_dir * slip <= 0.0 || located)) {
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
// made, and the RHS must be evaluated again in the new modes. `at`: the switch located within the
// last step (ModeEvent code; 3 breakaway, 4 stator free), made whatever its sign test says.
fn mode_switch(a: Aux, m: ptr<function, Modes>, at_event: u32) -> bool {
    if ((*m).stick && (abs(a.t_lu) > a.u * P(P_CAP) || at_event == 3u)) {
        (*m).stick = false;
        (*m).slip_dir = select(-1.0, 1.0, a.t_lu >= 0.0);
        return true;
    }
    if (!(*m).stator_free && (a.stator_reaction < 0.0 || at_event == 4u)) {
        (*m).stator_free = true;
        y[I_W_S] = 0.0;
        return true;
    }
    return false;
}

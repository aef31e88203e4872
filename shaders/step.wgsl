// The step loop of the device (src/integrate/cpu.rs, the RK4 of src/integrate/tableau.rs): one
// invocation integrates one instance with classic RK4, switches modes at step boundaries and
// accumulates the section-5 metrics on line.
//
// The device model is assembled from one WGSL file per Rust module (src/integrate/gpu/shader.rs:
// real, params, engine, converter, clutch, damper, chain, control, plant, metrics, step), after a
// generated header (the host/device contract of src/integrate/gpu/contract.rs: struct Job,
// STATUS_*, MODE_COUNTS, RK4_B*/RK4_C*, the unit constants; the layout of
// src/integrate/gpu/layout.rs: N_CONN, N_STATES, N_WIN, N_IG, WORKGROUP_SIZE, P_STRIDE, P_PRIVATE,
// S_STRIDE, C_STRIDE, WOT_POINTS, TABLE_POINTS, the offsets P_*, S_*, W_*, the mode-block slots M_*,
// the indices I_*, IG_*)
// and followed by the generated functions of src/integrate/gpu/codegen.rs (unrolled copies,
// wot_torque, slip_setpoint and the setpoint metrics, block_coeff, chain_rhs, record_mode_counts:
// every loop inside a step is unrolled there, so private arrays are indexed by constants).
//
// Written for software adapters too. Mesa's lavapipe runs 8 invocations in the lanes of one SIMD
// register and executes both sides of every branch, masked; only loops really branch (they run
// while any lane is active), and every storage-buffer access is a per-lane loop. Hence: no
// storage traffic in the per-step path (only at a chunk's end, where a finished revolution is
// closed into its window's block), branch-free select chains where an if-chain with early returns
// would do on a GPU, rare work (mode re-evaluations, closing a revolution) moved out of the
// per-step path. On hardware GPUs these cost nothing extra.
//
// Bindings:
//   0: params  — per-instance parameters, read only (f32, layout P_*; params.wgsl).
//   1: state   — per-instance integration state and accumulators (f32, layout S_*).
//   2: control — per-instance counters (u32: step, status, measuring, loop iterations,
//                steps begun at the measuring start).
//   3: check   — two atomics per dispatch: [invocations still running that went through fewer
//                loop iterations than asked (must stay 0), running invocations].
//   4: job     — uniform Job (contract.rs): instance count, loop iterations to take, dt, 1.0, chunk.

@group(0) @binding(1) var<storage, read_write> state: array<f32>;
@group(0) @binding(2) var<storage, read_write> control: array<u32>;
@group(0) @binding(3) var<storage, read_write> check: array<atomic<u32>, 2>;
@group(0) @binding(4) var<uniform> job: Job;

// The RK4 stage derivatives k1..k3; the last stage's k4 is dy itself (rk4_combine).
var<private> k1: array<f32, N_STATES>;
var<private> k2: array<f32, N_STATES>;
var<private> k3: array<f32, N_STATES>;
// Compensation of the RK4 state update (Rk4Work::carry), persisted in the state block.
var<private> carry: array<f32, N_STATES>;
// The settling detector (integrate::settle::SettleDetector), persisted in S_SETTLE: the anchor
// revolution's quantities and the revolutions within the tolerances since it (-2 before the first
// boundary, -1 before the first whole revolution).
var<private> settle_anchor: array<f32, SETTLE_Q>;
var<private> settle_quiet: f32;

// The step loop. One iteration either advances the instance by one RK4 step (or sub-step, up to a
// mode switch located within the step, or from it to the step's end), or, when the modes switched
// at the step start, only re-evaluates (see engage, mode_switch), or, when a switch lies within
// the step it just evaluated, only marks it (locate_event). Iterations run in chunks
// of job.chunk; an ended revolution waits in `closed` until the chunk ends, where it is closed into
// its window (the window's block read from the storage buffer into the private slot and written
// back: the only storage traffic of the loop, and the slot is dead in between, so the step loop
// holds no window sums; issue 16 item 4). A second revolution ending in the same chunk (a chunk is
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
    m.stick = state[sb + S_MODES + M_STICK] > 0.5;
    m.slip_dir = state[sb + S_MODES + M_SLIP_DIR];
    m.stator_free = state[sb + S_MODES + M_STATOR_FREE] > 0.5;
    // 0: a fresh step; 1 + n: the step start's RHS evaluated, engagement checked, n of begin_step's
    // (at most 2) slip/free switches made.
    var phase = u32(state[sb + S_MODES + M_PHASE]);
    // The sub-steps of a step with a located mode switch (Integration::step): the fraction of the
    // grid step done, the fraction of dt the pending sub-step to the event takes (0: none), that
    // event's code (ModeEvent), the switch the next sub-step starts with, events located so far.
    var frac = state[sb + S_MODES + M_FRAC];
    var sub = state[sb + S_MODES + M_SUB];
    var pending = u32(state[sb + S_MODES + M_PENDING]);
    var at_event = u32(state[sb + S_MODES + M_AT_EVENT]);
    var located = u32(state[sb + S_MODES + M_LOCATED]);
    let wins = sb + S_WIN;
    var step = control[cb + 0u];
    var status = STATUS_RUNNING;
    var measuring = control[cb + 2u];
    var settle_steps = control[cb + 4u];
    let ss = sb + S_SETTLE;
    settle_anchor = array<f32, SETTLE_Q>(state[ss + 0u], state[ss + 1u], state[ss + 2u],
        state[ss + 3u], state[ss + 4u], state[ss + 5u], state[ss + 6u]);
    settle_quiet = state[ss + SETTLE_Q];
    // The measuring start (s, -1 before it) and whether the instance had settled there.
    var settle_time = state[ss + SETTLE_Q + 1u];
    var settle_flag = state[ss + SETTLE_Q + 2u];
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
    // The part of its last step (s) and the setpoint there that the revolution after it starts with.
    var stalled_rest = 0.0;
    var stalled_s_req = 0.0;
    // Revolutions closed or waiting in window 0 (steady schedule): completion is known at once.
    var revs = state[wins + W_REVS];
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
            // The sub-step: up to a located event (sub > 0), else the rest of the grid step
            // (Integration::step). Time from the step count, as on the host.
            let fraction = select(1.0 - frac, sub, sub > 0.0);
            let h = fraction * dt;
            let t = f32(step) * dt + frac * dt;
            if (phase == 0u) {
                // Mode counts at a fresh step start (ModeCounts::record), then the stator lock.
                if (frac == 0.0 && located == 0u) {
                    record_mode_counts(m, t);
                }
                stator_lock(&m, at_event == 2u);
            }
            ys_from_y();
            let a1 = driveline_rhs(t, m);
            var switched = false;
            if (phase == 0u) {
                phase = 1u;
                switched = engage(a1, &m, at_event == 1u);
            }
            if (!switched && phase < 3u) {
                switched = mode_switch(a1, &m, at_event);
                if (switched) {
                    phase += 1u;
                }
            }
            if (switched) {
                continue;
            }
            phase = 0u;
            // A sub-step that starts on a located revolution boundary does not look for it again
            // (θ may come back a rounding short of 2π; Integration::step).
            let revolutions = at_event != 5u;
            at_event = 0u;
            k1_from_dy();
            let theta0 = y[I_THETA];
            let before = theta0 >= TWO_PI;

            // RK4 (src/integrate/tableau.rs rk4_finish) with the stage integrands.
            clear_weighted();
            // Nodes c = (0, 1/2, 1/2, 1): the stages at t, t + h/2 (twice) and t + h.
            add_integrands(RK4_B0, a1);
            let half = RK4_C1 * h;
            ys_from_k1(half);
            add_integrands(RK4_B1, driveline_rhs(t + half, m));
            k2_from_dy();
            ys_from_k2(half);
            add_integrands(RK4_B2, driveline_rhs(t + half, m));
            k3_from_dy();
            ys_from_k3(h);
            let a4 = driveline_rhs(t + h, m);
            add_integrands(RK4_B3, a4);
            // A mode switch or a revolution boundary within the sub-step (events::locate_event):
            // not taken; the next iteration steps to the event, or (σ below EVENT_MIN_FRACTION)
            // switches at once.
            if (sub == 0.0 && located < MAX_EVENTS_PER_STEP) {
                let ev = locate_event(m, h, a1, a4, revolutions);
                if (ev.x > 0.5) {
                    located += 1u;
                    if (ev.y < EVENT_MIN_FRACTION) {
                        at_event = u32(ev.x);
                    } else {
                        sub = ev.y * fraction;
                        pending = u32(ev.x);
                    }
                    continue;
                }
            }
            // ∫s_req dt of the revolution, left-point rule (a table-driven setpoint only; codegen).
            track_setpoint(a1.s_req, h);
            rk4_combine(h / 6.0);
            if (m.stick) {
                y[I_W_C] = y[I_W_P];
            }
            // A sub-step to a located revolution boundary ends on it: θ set to 2π or 4π, so that
            // rounding cannot leave the boundary to the next sub-step (Integration::step).
            if (sub > 0.0 && pending == 5u) {
                y[I_THETA] = select(TWO_PI, FOUR_PI, before);
            }
            if (y[I_THETA] >= FOUR_PI) {
                y[I_THETA] -= FOUR_PI;
            }
            if (sub > 0.0) {
                frac += sub;
                sub = 0.0;
                at_event = pending;
            } else {
                frac = 0.0;
                step += 1u;
                located = 0u;
            }
            if (!all_finite()) {
                status = STATUS_NON_FINITE;
                break;
            }
            // Whether a revolution ended within this sub-step, where θ reached the next multiple
            // of 2π (cpu::run_instance): then σ of the sub-step's contributions close it and the
            // rest starts the next. Located (locate_event), the sub-step ends on the boundary and σ
            // is 0 or 1 within rounding; a sub-step that ended on a located boundary (at_event 5)
            // belongs whole to the ending revolution. Without a crossing σ = 1, and the one add
            // below serves both cases (σh = h exactly): lavapipe executes every branch masked, so
            // an add on each side would cost both on every step.
            let crossed = (y[I_THETA] >= TWO_PI) != before;
            var sigma = 1.0;
            if (crossed && at_event != 5u) {
                sigma = crossing_fraction(theta0, select(TWO_PI, FOUR_PI, before), h,
                    vec4<f32>(k1[I_THETA], k2[I_THETA], k3[I_THETA], dy[I_THETA]));
            }
            add_weighted_to_rev(sigma * h);
            if (!crossed) {
                continue;
            }
            let rest = (1.0 - sigma) * h;
            track_setpoint(a1.s_req, -rest);
            // The ended revolution waits for the chunk's end, or is dropped.
            var keep = false;
            var kw = 0u;
            if (!sched) {
                if (measuring == 1u) {
                    keep = true;
                    revs += 1.0;
                } else {
                    // Fixed: the first boundary after settle_s; adaptive: the first where the
                    // detector says settled, settle_s the bound (cpu::run_instance). An instance
                    // switches in its own lane; its neighbours go on settling.
                    var settled = false;
                    if (P(P_SETTLE_ADAPTIVE) > 0.5) {
                        settled = settle_check();
                    }
                    let t_end = f32(step) * dt + frac * dt;
                    if (settled || t_end >= P(P_SETTLE)) {
                        measuring = 1u;
                        settle_time = t_end - rest;
                        settle_flag = select(0.0, 1.0, settled);
                        settle_steps = step + select(0u, 1u, frac > 0.0);
                    }
                }
            } else if (P(P_SCHED) > 1.5) {
                // A tip-in's time windows (Schedule::tip_in_window), by the revolution's start
                // and end times: 0 before the step, 1 after the transient, 2 + k its bins.
                let t_end = f32(step) * dt + frac * dt - rest;
                let t_start = t_end - rev[IG_TIME];
                let t_step = P(P_WIN_LO);
                let kb = floor((t_end - t_step) / P(P_WIN_WIDTH));
                if (t_start >= t_step - P(P_TIP_WINDOW) && t_end <= t_step) {
                    keep = true;
                    kw = 0u;
                } else if (t_start >= P(P_TIP_AFTER)) {
                    keep = true;
                    kw = 1u;
                } else if (t_end > t_step && t_end < P(P_TIP_AFTER) && kb + 2.0 < P(P_N_WIN_USED)) {
                    keep = true;
                    kw = 2u + u32(kb);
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
                    stalled_rest = rest;
                    stalled_s_req = a1.s_req;
                    continue;
                }
                rev_to_closed();
                closed_win = kw;
                waiting = true;
            }
            start_rev(rest, a1.s_req);
            if (keep && !sched && revs >= P(P_REVS)) {
                status = STATUS_COMPLETED;
                break;
            }
        }
        done += chunk;
        // The chunk's end: close the waiting revolutions, in order.
        if (waiting) {
            close_waiting(wins, closed_win);
            waiting = false;
        }
        if (stalled) {
            rev_to_closed();
            start_rev(stalled_rest, stalled_s_req);
            close_waiting(wins, stalled_win);
            stalled = false;
            if (!sched && revs >= P(P_REVS)) {
                status = STATUS_COMPLETED;
            }
        }
    }
    store_y(sb + S_Y);
    store_carry(sb + S_CARRY);
    store_rev(sb);
    state[ss + 0u] = settle_anchor[0];
    state[ss + 1u] = settle_anchor[1];
    state[ss + 2u] = settle_anchor[2];
    state[ss + 3u] = settle_anchor[3];
    state[ss + 4u] = settle_anchor[4];
    state[ss + 5u] = settle_anchor[5];
    state[ss + 6u] = settle_anchor[6];
    state[ss + SETTLE_Q] = settle_quiet;
    state[ss + SETTLE_Q + 1u] = settle_time;
    state[ss + SETTLE_Q + 2u] = settle_flag;
    state[sb + S_MODES + M_STICK] = select(0.0, 1.0, m.stick);
    state[sb + S_MODES + M_SLIP_DIR] = m.slip_dir;
    state[sb + S_MODES + M_STATOR_FREE] = select(0.0, 1.0, m.stator_free);
    state[sb + S_MODES + M_PHASE] = f32(phase);
    state[sb + S_MODES + M_FRAC] = frac;
    state[sb + S_MODES + M_SUB] = sub;
    state[sb + S_MODES + M_PENDING] = f32(pending);
    state[sb + S_MODES + M_AT_EVENT] = f32(at_event);
    state[sb + S_MODES + M_LOCATED] = f32(located);
    control[cb + 0u] = step;
    control[cb + 1u] = status;
    control[cb + 2u] = measuring;
    control[cb + 3u] = iterations;
    control[cb + 4u] = settle_steps;
    if (status == STATUS_RUNNING && iterations < job.iterations) {
        atomicAdd(&check[0], 1u);
    }
}

// The ended revolution's quantities the settling detector compares (integrate::settle::quantities):
// mean slip and engine speed (rpm), mean clutch command, mean engine output and side-shaft powers,
// and the variances of α_p and α_d over the revolution.
fn settle_quantities() -> array<f32, SETTLE_Q> {
    let inv_t = 1.0 / rev[IG_TIME];
    let ap = rev[IG_A_P] * inv_t;
    let ad = rev[IG_A_D] * inv_t;
    return array<f32, SETTLE_Q>(
        rev[IG_SLIP] * inv_t * RAD_S_TO_RPM,
        rev[IG_ANGLE] * inv_t * RAD_S_TO_RPM,
        rev[IG_U] * inv_t,
        rev[IG_E_ENGINE] * inv_t,
        rev[IG_E_SIDE_SHAFT] * inv_t,
        rev[IG_A_P2] * inv_t - ap * ap,
        rev[IG_A_D2] * inv_t - ad * ad);
}

// |q − a| within tol_rel of the larger magnitude (settle::within).
fn settle_relative(q: f32, a: f32) -> bool {
    return abs(q - a) <= P(P_SETTLE_TOL_REL) * max(abs(q), abs(a));
}

// SettleDetector::revolution on the revolution that just ended (in `rev`): whether the instance
// has now settled (SETTLE_REVS consecutive revolutions within the tolerances of the anchor).
fn settle_check() -> bool {
    let q = settle_quantities();
    let a = settle_anchor;
    let inside = settle_quiet >= 0.0
        && abs(q[0] - a[0]) <= P(P_SETTLE_TOL_RPM)
        && abs(q[1] - a[1]) <= P(P_SETTLE_TOL_RPM)
        && abs(q[2] - a[2]) <= P(P_SETTLE_TOL_U)
        && settle_relative(q[3], a[3]) && settle_relative(q[4], a[4])
        && settle_relative(q[5], a[5]) && settle_relative(q[6], a[6]);
    if (inside) {
        settle_quiet += 1.0;
    } else if (settle_quiet == -2.0) {
        settle_quiet = -1.0;
    } else {
        settle_anchor = q;
        settle_quiet = 0.0;
    }
    return settle_quiet >= P(P_SETTLE_REVS);
}

// Where within a step of length h a state component q (q0 at the step start, stage rates r)
// reached `goal`: the root σ ∈ [0, 1] of RK4's continuous extension, Newton from the linear guess
// (tableau::crossing_fraction, tableau::dense_weights).
fn dense_at(q0: f32, h: f32, r: vec4<f32>, s: f32) -> vec2<f32> {
    let s2 = s * s;
    let s3 = s2 * s;
    let b = vec3<f32>(s - 1.5 * s2 + (2.0 / 3.0) * s3, s2 - (2.0 / 3.0) * s3, (2.0 / 3.0) * s3 - 0.5 * s2);
    let db = vec3<f32>(1.0 - 3.0 * s + 2.0 * s2, 2.0 * (s - s2), 2.0 * s2 - s);
    let rr = vec3<f32>(r.x, r.y + r.z, r.w);
    return vec2<f32>(q0 + h * dot(b, rr), h * dot(db, rr));
}

fn crossing_fraction(q0: f32, goal: f32, h: f32, r: vec4<f32>) -> f32 {
    let span = dense_at(q0, h, r, 1.0).x - q0;
    var sigma = select(1.0, clamp((goal - q0) / span, 0.0, 1.0), span != 0.0);
    let f1 = dense_at(q0, h, r, sigma);
    sigma = select(sigma, clamp(sigma - (f1.x - goal) / f1.y, 0.0, 1.0), f1.y != 0.0);
    let f2 = dense_at(q0, h, r, sigma);
    return select(sigma, clamp(sigma - (f2.x - goal) / f2.y, 0.0, 1.0), f2.y != 0.0);
}

// The earliest mode switch within a sub-step of length h (events::locate_event; the stage
// derivatives in k1, k2, k3 and dy, the first and last stages' quantities a1, a4): (code, σ), code
// 0 if none (ModeEvent: 1 engage, 2 stator lock, 3 breakaway, 4 stator free, 5 revolution
// boundary, looked for with `revolutions`).
fn locate_event(m: Modes, h: f32, a1: Aux, a4: Aux, revolutions: bool) -> vec2<f32> {
    var best = vec2<f32>(0.0, 2.0);
    if (P(P_BARE_TANH) < 0.5 && !m.stick && a4.u > 0.0) {
        let d = m.slip_dir;
        let r = d * (vec4<f32>(k1[I_W_P], k2[I_W_P], k3[I_W_P], dy[I_W_P])
            - vec4<f32>(k1[I_W_C], k2[I_W_C], k3[I_W_C], dy[I_W_C]));
        let s0 = d * (y[I_W_P] - y[I_W_C]);
        if (s0 > 0.0 && dense_at(s0, h, r, 1.0).x <= 0.0) {
            best = vec2<f32>(1.0, crossing_fraction(s0, 0.0, h, r));
        }
    }
    if (m.stator_free) {
        let r = vec4<f32>(k1[I_W_S], k2[I_W_S], k3[I_W_S], dy[I_W_S]);
        let w0 = y[I_W_S];
        if (w0 > 0.0 && dense_at(w0, h, r, 1.0).x <= 0.0) {
            let s = crossing_fraction(w0, 0.0, h, r);
            if (best.x == 0.0 || s < best.y) {
                best = vec2<f32>(2.0, s);
            }
        }
    }
    if (m.stick) {
        let g0 = abs(a1.t_lu) - a1.u * P(P_CAP);
        let g4 = abs(a4.t_lu) - a4.u * P(P_CAP);
        if (g0 <= 0.0 && g4 > 0.0) {
            let s = g0 / (g0 - g4);
            if (best.x == 0.0 || s < best.y) {
                best = vec2<f32>(3.0, s);
            }
        }
    }
    if (!m.stator_free) {
        let r0 = a1.stator_reaction;
        let r4 = a4.stator_reaction;
        if (r0 >= 0.0 && r4 < 0.0) {
            let s = r0 / (r0 - r4);
            if (best.x == 0.0 || s < best.y) {
                best = vec2<f32>(4.0, s);
            }
        }
    }
    if (revolutions) {
        let r = vec4<f32>(k1[I_THETA], k2[I_THETA], k3[I_THETA], dy[I_THETA]);
        let th0 = y[I_THETA];
        let goal = select(TWO_PI, FOUR_PI, th0 >= TWO_PI);
        if (dense_at(th0, h, r, 1.0).x >= goal) {
            let s = crossing_fraction(th0, goal, h, r);
            if (s >= EVENT_MIN_FRACTION && (best.x == 0.0 || s < best.y)) {
                best = vec2<f32>(5.0, s);
            }
        }
    }
    if (best.y >= 1.0 - EVENT_MIN_FRACTION) {
        best = vec2<f32>(0.0, 2.0);
    }
    return best;
}

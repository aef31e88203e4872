// The step loop of the device (src/integrate/cpu.rs, the RK4 of src/integrate/tableau.rs): one
// invocation integrates one instance with classic RK4, switches modes at step boundaries and
// accumulates the section-5 metrics on line.
//
// The device model is assembled from one WGSL file per Rust module (src/integrate/gpu/shader.rs:
// real, params, engine, converter, clutch, damper, chain, control, plant, metrics, step), after a
// generated header (the host/device contract of src/integrate/gpu/contract.rs: struct Job,
// STATUS_*, MODE_COUNTS, RK4_B*/RK4_C*, the unit constants; the layout of
// src/integrate/gpu/layout.rs: N_CONN, N_STATES, N_WIN, N_IG, WORKGROUP_SIZE, P_STRIDE, P_PRIVATE,
// S_STRIDE, C_STRIDE, WOT_POINTS, TABLE_POINTS, the offsets P_*, S_*, W_*, the indices I_*, IG_*)
// and followed by the generated functions of src/integrate/gpu/codegen.rs (unrolled copies,
// wot_torque, slip_setpoint and the setpoint metrics, block_coeff, chain_rhs, record_mode_counts:
// every loop inside a step is unrolled there, so private arrays are indexed by constants).
//
// Written for software adapters too. Mesa's lavapipe runs 8 invocations in the lanes of one SIMD
// register and executes both sides of every branch, masked; only loops really branch (they run
// while any lane is active), and every storage-buffer access is a per-lane loop. Hence: no
// storage traffic inside the step loop, branch-free select chains where an if-chain with early
// returns would do on a GPU, rare work (mode re-evaluations, closing a revolution into its window)
// moved out of the per-step path. On hardware GPUs these cost nothing extra.
//
// Bindings:
//   0: params  — per-instance parameters, read only (f32, layout P_*; params.wgsl).
//   1: state   — per-instance integration state and accumulators (f32, layout S_*).
//   2: control — per-instance counters (u32: step, status, measuring, loop iterations).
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
                record_mode_counts(m);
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
            // ∫s_req dt of the revolution, left-point rule (a table-driven setpoint only; codegen).
            track_setpoint(a1.s_req, dt);
            k1_from_dy();
            let before = y[I_THETA] >= TWO_PI;

            // RK4 (src/integrate/tableau.rs rk4_finish) with the stage integrands.
            clear_weighted();
            // Nodes c = (0, 1/2, 1/2, 1): the stages at t, t + dt/2 (twice) and t + dt.
            add_integrands(RK4_B0, a1);
            let half = RK4_C1 * dt;
            ys_from_k1(half);
            add_integrands(RK4_B1, driveline_rhs(t + half, m));
            k2_from_dy();
            ys_from_k2(half);
            add_integrands(RK4_B2, driveline_rhs(t + half, m));
            k3_from_dy();
            ys_from_k3(dt);
            add_integrands(RK4_B3, driveline_rhs(t + dt, m));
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

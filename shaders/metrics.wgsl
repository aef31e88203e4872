// On-line measurements (src/metrics.rs, docs/model.md §5): the integrands at every RK4 stage, summed per
// revolution in private memory, closed into their window with compensated sums. The per-step
// copies and sums over the integrands, the occupancy counts (record_mode_counts, from the one list
// in src/metrics.rs) and the Kahan adds are generated (src/integrate/gpu/codegen.rs).

// The integrands of one step, weighted by the RK4 weights b_s.
var<private> weighted: array<f32, N_IG>;
// The revolution in progress (sums and mode counts), kept in private memory during a dispatch and
// stored back at its end: per-step accumulation never touches the storage buffer.
var<private> rev: array<f32, N_IG>;
var<private> rev_counts: array<f32, MODE_COUNTS>;
// The window a revolution closes into (layout of a storage window block): read from the storage
// buffer, added to and written back by close_waiting at a chunk's end, dead everywhere else.
var<private> wsum: array<f32, S_WIN_STRIDE>;
// A revolution that ended during the chunk, waiting to be closed into its window at the chunk's end
// (closing it at once would cost its Kahan adds at every step, masked).
var<private> closed: array<f32, N_IG>;
var<private> closed_counts: array<f32, MODE_COUNTS>;

// docs/model.md §5: the integrands at one stage, weighted by b (stage_integrands in src/metrics.rs).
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
    // The extra orders of `[sweep] orders` (order_integrands; generated, add_order_integrands).
    add_order_integrands(b, w_p, d_e, d_in, d_d, d_rim);
    weighted[IG_U] += b * a.u;
    weighted[IG_SLIP] += b * (w_p - ys[I_W_T]);
    weighted[IG_TAU_P] += b * a.tau_p;
    weighted[IG_T_LU] += b * a.t_lu;
    weighted[IG_T_M] += b * a.t_m;
    weighted[IG_LOSS] += b * (abs(ys[I_Q]) * a.pressure_loss);
}

// Closes the waiting revolution into the window close_waiting loaded into the private slot
// (WindowSums::add_revolution; the sums and counts are the generated add_closed_to_slot).
fn close_revolution() {
    add_closed_to_slot();
    wsum[W_REVS] += 1.0;
    // Against the revolution's mean setpoint (closed_setpoint_rpm: the constant, or with a table
    // ∫s_req dt / ∫dt; generated, setpoint_metrics).
    let e = closed[IG_SLIP] / closed[IG_TIME] * RAD_S_TO_RPM - closed_setpoint_rpm();
    add_closed_setpoint_to_slot();
    wsum[W_ERR_SUM] += e;
    wsum[W_ERR_SQ] += e * e;
    wsum[W_ERR_MAX] = max(wsum[W_ERR_MAX], abs(e));
}

// Closes the revolution waiting in `closed` into window w of the storage block at `wins`: the
// window's sums read into the private slot, added to, written back. The slot is loaded per close,
// not held for the dispatch, so that its S_WIN_STRIDE values are not live through the step loop
// (registers on a hardware GPU; results/2026-12-25-window-slot).
fn close_waiting(wins: u32, w: u32) {
    let wb = wins + w * S_WIN_STRIDE;
    load_slot(wb);
    close_revolution();
    store_slot(wb);
}

//! The WGSL the host generates: every device function that is not plain WGSL in `shaders/`, each
//! for a stated reason. Appended to the module after the WGSL files (`shader.rs`).
//!
//! Two facts of the software adapters (Mesa's lavapipe/llvmpipe) the device path is written for
//! drive most of it:
//! - **Constant indices keep private arrays in registers.** A private array indexed by a loop
//!   variable or any run-time value is spilled to scratch memory and read by per-lane gathers
//!   (8 invocations share one SIMD register); indexed by constants it stays in registers.
//! - **Mesa stops a shader after 65,535 loop iterations per invocation, counted across all its
//!   loops.** The step loop takes thousands of iterations per dispatch; a loop inside an iteration
//!   (over the states, the integrands, the window slots) would multiply the count.
//!
//! Hence, generated (per device layout: connection count, window count, parameter offsets):
//! - [`parameter_access`] — `prm`, `P(k)` and `load_params`: the parameter block copied once per
//!   dispatch into a private array with P_STRIDE constant-index loads (a loop would be dynamic
//!   indexing and P_STRIDE loop iterations); in the `StorageParams` variant (the ablation of
//!   `sweep bench --ablation`) `P(k)` reads the storage buffer instead.
//! - [`state_copies`] — `load_y`/`store_y`, `ys_from_y`, `k*_from_dy`, `ys_from_k*`, `load_carry`/
//!   `store_carry`, `rk4_combine`, `all_finite`: loops over the N_STATES states unrolled (constant
//!   indices, no loop iterations). `rk4_combine` is the compensated update of `tableau::rk4_finish`.
//! - [`metric_copies`] — `clear_weighted`, `add_weighted_to_rev`, `start_rev`, `rev_to_closed`,
//!   `load_slot`/`store_slot`, `add_closed_to_slot` (Kahan adds), `load_rev`/`store_rev`: loops
//!   over the N_IG integrands, the MODE_COUNTS counts and the window slots unrolled, likewise.
//! - [`order_integrands`] — `add_order_integrands`: the extra orders' integrands
//!   (`metrics::order_integrands`), per batch's order list: the phasor powers `z^n` as a chain of
//!   `let`s up to the highest order and 10 constant-index adds per order (a loop over the orders
//!   would index `weighted` dynamically and count loop iterations).
//! - [`mode_counts`] — `record_mode_counts`: one line per occupancy count of
//!   `crate::metrics::MODE_COUNT_SLOTS`, the single list the Rust `ModeCounts` is declared from
//!   (a new count is one line there, not a WGSL edit).
//! - [`wot_torque`] — the full-load curve (`Engine::wot`) over WOT_POINTS points as a branch-free
//!   select chain with constant parameter offsets: plain WGSL would be a loop with early returns,
//!   dynamic indexing of `prm`, WOT_POINTS loop iterations per call, and on a software adapter
//!   every branch of an if-chain executes anyway.
//! - [`slip_setpoint`] — the ECCC setpoint `s_req(n̄)` (`Eccc::setpoint_rpm`): the constant
//!   `P_SLIP_REQ_RPM`, or with a look-up table (`controller.table_*`) a binary search of fixed depth
//!   log2(TABLE_POINTS), unrolled into selects, over the table padded to TABLE_POINTS (a power of
//!   two) by repeating its last point. A loop would cost log2 or TABLE_POINTS loop iterations per
//!   RHS evaluation (against Mesa's limit) and an if-chain executes every branch on a software
//!   adapter; the table stays in the storage buffer (up to 2 × 4096 floats would not fit the
//!   private copy of the parameters), read by log2(TABLE_POINTS) + 8 loads per evaluation.
//!   [`setpoint_metrics`] carries ∫s_req dt per revolution for the slip error (as
//!   `cpu::run_instance`). Without a table both are the constant and nothing, as before.
//! - [`block_coeff`] — the converter block coefficient of the current modes: a select between the
//!   four factored blocks (`Plant::blocks`, index 2·stick + stator_free) at constant offsets, where
//!   `P(P_BLOCKS + 7·mode + c)` would index `prm` dynamically.
//! - [`chain_rhs`] — the chain (`Plant::rhs`, docs/model.md §2.6) with its N_CONN connections unrolled:
//!   each connection reads and writes the state indices of its rotors and twist, which depend on
//!   the layout; a loop would index `ys`/`dy` dynamically.
//!
//! The arithmetic of each generated function is the Rust model's, term for term.

use crate::integrate::gpu::layout::{DeviceLayout, ShaderVariant};
use crate::metrics::{MODE_COUNTS, MODE_COUNT_SLOTS};
use crate::model::engine::WOT_POINTS;
use crate::model::plant::Layout;

mod orders;
use orders::order_integrands;

/// Every generated function for `layout`, in the given shader variant.
pub fn generated_functions(layout: &DeviceLayout, variant: ShaderVariant) -> String {
    [
        parameter_access(layout, variant),
        state_copies(layout),
        metric_copies(layout),
        mode_counts(),
        order_integrands(layout),
        wot_torque(layout),
        slip_setpoint(layout),
        setpoint_metrics(layout),
        block_coeff(layout),
        chain_rhs(layout),
    ]
    .concat()
}

/// `n` lines from `f`, joined by newlines.
fn lines(n: usize, f: impl Fn(usize) -> String) -> String {
    (0..n).map(f).collect::<Vec<_>>().join("\n")
}

/// `fn name(args) {` + body + `}`.
fn function(signature: &str, body: &str) -> String {
    format!("fn {signature} {{\n{body}\n}}\n")
}

/// The parameter read `P(k)` and `load_params(base)` of the variant.
///
/// With a slip table the private copy stops before the table (`P_PRIVATE` floats), and `PT(k)`
/// reads the table from the storage buffer at the instance's block.
pub fn parameter_access(layout: &DeviceLayout, variant: ShaderVariant) -> String {
    let table = layout.has_table();
    let access = match variant {
        ShaderVariant::PrivateParams => format!(
            "// The instance's parameters, copied once per dispatch (load_params): constant-index reads after that.\n\
             var<private> prm: array<f32, {}>;\n{}\
             fn P(k: u32) -> f32 {{\n    return prm[k];\n}}\n{}",
            if table { "P_PRIVATE" } else { "P_STRIDE" },
            if table { "var<private> prm_base: u32;\n" } else { "" },
            function(
                "load_params(base: u32)",
                &format!(
                    "{}{}",
                    if table { "    prm_base = base;\n" } else { "" },
                    lines(layout.param_private(), |k| format!("    prm[{k}] = params[base + {k}u];"))
                )
            )
        ),
        ShaderVariant::StorageParams => String::from(
            "// Every parameter read is a storage-buffer load (ShaderVariant::StorageParams).\n\
             var<private> prm_base: u32;\n\
             fn P(k: u32) -> f32 {\n    return params[prm_base + k];\n}\n\
             fn load_params(base: u32) {\n    prm_base = base;\n}\n",
        ),
    };
    if table {
        format!(
            "{access}// The slip table (TABLE_W, TABLE_S), read from the storage buffer.\n\
             fn PT(k: u32) -> f32 {{\n    return params[prm_base + k];\n}}\n"
        )
    } else {
        access
    }
}

/// Copies and updates of the state arrays `y`, `ys`, `k1..k3`, `dy`, `carry`.
pub fn state_copies(layout: &DeviceLayout) -> String {
    let n = layout.states();
    let mut g = String::new();
    g += &function(
        "load_y(sb: u32)",
        &lines(n, |i| format!("    y[{i}] = state[sb + {i}u];")),
    );
    g += &function(
        "store_y(sb: u32)",
        &lines(n, |i| format!("    state[sb + {i}u] = y[{i}];")),
    );
    g += &function(
        "ys_from_y()",
        &lines(n, |i| format!("    ys[{i}] = y[{i}];")),
    );
    for k in ["k1", "k2", "k3"] {
        g += &function(
            &format!("{k}_from_dy()"),
            &lines(n, |i| format!("    {k}[{i}] = dy[{i}];")),
        );
        g += &function(
            &format!("ys_from_{k}(h: f32)"),
            &lines(n, |i| format!("    ys[{i}] = y[{i}] + h * {k}[{i}];")),
        );
    }
    g += &function(
        "load_carry(sb: u32)",
        &lines(n, |i| format!("    carry[{i}] = state[sb + {i}u];")),
    );
    g += &function(
        "store_carry(sb: u32)",
        &lines(n, |i| format!("    state[sb + {i}u] = carry[{i}];")),
    );
    // y += dt/6 (k1 + 2 k2 + 2 k3 + k4), compensated (tableau::rk4_finish). `job.one` is 1.0 known
    // only at run time: it keeps the shader compiler from simplifying (y + inc) − y to inc, which
    // the SPIR-V → NIR path is otherwise allowed to do (its float ops are not marked exact).
    g += &function(
        "rk4_combine(sixth: f32)",
        &lines(n, |i| {
            format!(
            "    {{ let inc = sixth * (k1[{i}] + 2.0 * (k2[{i}] + k3[{i}]) + dy[{i}]) - carry[{i}]; let nx = y[{i}] + inc; carry[{i}] = (nx * job.one - y[{i}]) - inc; y[{i}] = nx; }}"
        )
        }),
    );
    // NaN fails every comparison and ±inf fails the bound |y_i| ≤ 3e38.
    g += &format!(
        "fn all_finite() -> bool {{\n    return {};\n}}\n",
        (0..n)
            .map(|i| format!("abs(y[{i}]) <= 3.0e38"))
            .collect::<Vec<_>>()
            .join(" && ")
    );
    g
}

/// Copies and sums of the metric arrays `weighted`, `rev`, `rev_counts`, `closed`, `wsum`.
pub fn metric_copies(layout: &DeviceLayout) -> String {
    let mut g = String::new();
    g += &function(
        "clear_weighted()",
        &lines(layout.integrands(), |k| format!("    weighted[{k}] = 0.0;")),
    );
    g += &function(
        "add_weighted_to_rev(dt: f32)",
        &lines(layout.integrands(), |k| {
            format!("    rev[{k}] += dt * weighted[{k}];")
        }),
    );
    // With a table, the revolution's ∫s_req dt (setpoint_metrics) goes along with `rev`.
    let sp = |line: &str| {
        if layout.has_table() {
            format!("\n    {line}")
        } else {
            String::new()
        }
    };
    // A new revolution that starts with the part `h` (s) of the step in which the last one ended
    // (cpu::run_instance): its integrands and, with a table, its ∫s_req dt; no counts yet.
    g += &function(
        "start_rev(h: f32, s_req: f32)",
        &format!(
            "{}\n{}{}",
            lines(layout.integrands(), |k| format!(
                "    rev[{k}] = h * weighted[{k}];"
            )),
            lines(MODE_COUNTS, |c| format!("    rev_counts[{c}] = 0.0;")),
            sp("rev_sp = s_req * h;")
        ),
    );
    g += &function(
        "rev_to_closed()",
        &format!(
            "{}\n{}{}",
            lines(layout.integrands(), |k| format!(
                "    closed[{k}] = rev[{k}];"
            )),
            lines(MODE_COUNTS, |c| format!(
                "    closed_counts[{c}] = rev_counts[{c}];"
            )),
            sp("closed_sp = rev_sp;")
        ),
    );
    let ws = layout.window_stride();
    g += &function(
        "load_slot(wb: u32)",
        &lines(ws, |j| format!("    wsum[{j}] = state[wb + {j}u];")),
    );
    g += &function(
        "store_slot(wb: u32)",
        &lines(ws, |j| format!("    state[wb + {j}u] = wsum[{j}];")),
    );
    // WindowSums::add_revolution, sums and counts: a Kahan add per integrand (Kahan::add), with
    // `job.one` keeping (t − s) − y from being simplified to 0 (see rk4_combine).
    g += &function(
        "add_closed_to_slot()",
        &format!(
            "    let one = job.one;\n{}\n{}",
            lines(layout.integrands(), |k| {
                format!(
                "    {{ let yv = closed[{k}] - wsum[{c}]; let tv = wsum[{s}] + yv; wsum[{c}] = (tv * one - wsum[{s}]) - yv; wsum[{s}] = tv; }}",
                s = 2 * k,
                c = 2 * k + 1
            )
            }),
            lines(MODE_COUNTS, |c| format!(
                "    wsum[{}] += closed_counts[{c}];",
                layout.w_counts() + c
            ))
        ),
    );
    let (r, rc) = (layout.s_rev(), layout.s_rev_counts());
    for (name, load) in [("load_rev", true), ("store_rev", false)] {
        let copy = |dst: &str, k: usize, off: usize| {
            if load {
                format!("    {dst}[{k}] = state[sb + {off}u];")
            } else {
                format!("    state[sb + {off}u] = {dst}[{k}];")
            }
        };
        g += &function(
            &format!("{name}(sb: u32)"),
            &format!(
                "{}\n{}{}",
                lines(layout.integrands(), |k| copy("rev", k, r + k)),
                lines(MODE_COUNTS, |k| copy("rev_counts", k, rc + k)),
                sp(if load {
                    "rev_sp = state[sb + S_REV_SP];"
                } else {
                    "state[sb + S_REV_SP] = rev_sp;"
                })
            ),
        );
    }
    g
}

/// `record_mode_counts(m, t)`: ModeCounts::record at a step start, one line per slot of
/// `MODE_COUNT_SLOTS` (a count whose condition is `true` adds 1.0 unconditionally).
pub fn mode_counts() -> String {
    let body = MODE_COUNT_SLOTS
        .iter()
        .enumerate()
        .map(|(k, (name, condition))| {
            let add = if *condition == "true" {
                "1.0".to_string()
            } else {
                format!("select(0.0, 1.0, {condition})")
            };
            format!("    rev_counts[{k}] += {add}; // {name}")
        })
        .collect::<Vec<_>>()
        .join("\n");
    format!(
        "// The occupancy counts at a step start (ModeCounts::record), from metrics::MODE_COUNT_SLOTS.\n{}",
        function("record_mode_counts(m: Modes, t: f32)", &format!("    let phi = abs(y[I_PHI]);\n{body}"))
    )
}

/// The full-load curve `wot_torque(w)` (Engine::wot), without branches.
///
/// On a software adapter every branch of an if-chain executes, and its early returns cost more than
/// the arithmetic. The segment of Engine::wot (the first k with w < w_k) is selected from the last
/// point down, then the same `t_{k−1} + (w − w_{k−1}) s_k` is evaluated once; past the curve s = 0
/// gives the last torque. Points past wot_len repeat the last one, so w < w_k there implies
/// w < w_{len−1}: a real segment further down the chain wins, and no test of k against wot_len is
/// needed.
pub fn wot_torque(layout: &DeviceLayout) -> String {
    let (w, t, sl) = (
        layout.param_offset("WOT_W"),
        layout.param_offset("WOT_T"),
        layout.param_offset("WOT_SLOPE"),
    );
    let mut wot = format!(
        "// docs/model.md §2.1: full-load torque (Engine::wot), linear interpolation held at the ends.\n\
         fn wot_torque(w: f32) -> f32 {{\n    var t0 = P({}u);\n    var w0 = w;\n    var s = 0.0;\n",
        t + WOT_POINTS - 1
    );
    for k in (1..WOT_POINTS).rev() {
        wot += &format!(
            "    {{ let c = w < P({}u); t0 = select(t0, P({}u), c); w0 = select(w0, P({}u), c); s = select(s, P({}u), c); }}\n",
            w + k,
            t + k - 1,
            w + k - 1,
            sl + k
        );
    }
    wot += &format!("    return select(t0 + (w - w0) * s, P({t}u), w <= P({w}u));\n}}\n");
    wot
}

/// `slip_setpoint(w_mean, t_mean)`: the ECCC setpoint s_req in rpm at the governor's mean engine
/// speed `w_mean` (rad/s) and mean engine torque `t_mean` (N m, read by a 2-D map only),
/// `Eccc::setpoint_rpm`. Without a table, the constant `P_SLIP_REQ_RPM`.
///
/// With a table of TABLE_POINTS = M = 2^d slots (`layout::table_fields`: n points, padded by
/// repeating the last), `s_req(n̄) = s_i + (n̄ − n_i)(s_{i+1} − s_i)/(n_{i+1} − n_i)` on
/// `[n_i, n_{i+1}]`, `s_0` for `n̄ ≤ n_0`, `s_{n−1}` for `n̄ ≥ n_{n−1}` (`params::interp_held`).
/// The segment `i` — the last point with `n_i ≤ n̄`, 0 below the table — comes from d halving
/// steps `i += h if n_{i+h} ≤ n̄` (h = M/2 … 1), each a select: the padded points equal
/// `n_{n−1}`, so inside the table the search never enters the padding, and `min(i, M − 2)` keeps the
/// interpolation's reads in the table at the held ends (whose value the selects take instead; the
/// interpolation of a padded segment, 0/0, is never chosen).
///
/// A 2-D map ([`slip_setpoint_2d`]) searches both axes so and interpolates bilinearly.
pub fn slip_setpoint(layout: &DeviceLayout) -> String {
    let head = "// docs/model.md §3: the ECCC setpoint s_req(n̄), rpm (Eccc::setpoint_rpm).\n";
    let signature = "slip_setpoint(w_mean: f32, t_mean: f32) -> f32";
    if !layout.has_table() {
        return format!(
            "{head}{}",
            function(signature, "    return P(P_SLIP_REQ_RPM);")
        );
    }
    if layout.has_2d_table() {
        return slip_setpoint_2d(layout);
    }
    let m = layout.table_points;
    let mut body = halving("i", "P_TABLE_W", "w_mean", m);
    body += &format!(
        "    let k = min(i, {}u);\n    let w0 = PT(P_TABLE_W + k);\n    let w1 = PT(P_TABLE_W + k + 1u);\n    let s0 = PT(P_TABLE_S + k);\n    let s1 = PT(P_TABLE_S + k + 1u);\n    let f = (w_mean - w0) / (w1 - w0);\n    let inner = s0 + f * (s1 - s0);\n    let upper = select(inner, PT(P_TABLE_S + {last}u), w_mean >= PT(P_TABLE_W + {last}u));\n    return select(upper, PT(P_TABLE_S), w_mean <= PT(P_TABLE_W));",
        m - 2,
        last = m - 1
    );
    format!(
        "{head}// Table of TABLE_POINTS slots: {} halving steps (codegen::slip_setpoint).\n{}",
        m.trailing_zeros(),
        function(signature, &body)
    )
}

/// The unrolled binary search of `slip_setpoint` over the `slots` points of the axis at `axis`
/// for `x`: `var {index} = 0u;` then the halving steps.
fn halving(index: &str, axis: &str, x: &str, slots: usize) -> String {
    let mut body = format!("    var {index} = 0u;\n");
    let mut h = slots / 2;
    while h >= 1 {
        body += &format!(
            "    {{ let j = {index} + {h}u; {index} = select({index}, j, PT({axis} + j) <= {x}); }}\n"
        );
        h /= 2;
    }
    body
}

/// The 2-D map of `slip_setpoint` (`SlipTable::at`): the cell `(k, l)` by a halving search on
/// each axis (speeds TABLE_W in TABLE_POINTS slots, torques TABLE_T in TABLE_TORQUE_POINTS = L
/// slots, both padded by repeating their last point), `k = min(i, M − 2)`, `l = min(q, L − 2)`;
/// the fractions `f = (n̄ − n_k)/(n_{k+1} − n_k)` and `g = (T̄ − T_l)/(T_{l+1} − T_l)`, each
/// selected to 0 at or below its axis' first point and to 1 at or past its last (held edges; the
/// padded 0/0 is never chosen, and at a padded index both points read the last value); then
/// `a = s_{k,l} + f(s_{k+1,l} − s_{k,l})`, `b = s_{k,l+1} + f(s_{k+1,l+1} − s_{k,l+1})`,
/// `s_req = a + g(b − a)` from TABLE_S, speed-major with row stride L: four reads.
fn slip_setpoint_2d(layout: &DeviceLayout) -> String {
    let (m, slots_t) = (layout.table_points, layout.table_torque_points);
    let frac = |name: &str, axis: &str, x: &str, idx: &str, slots: usize| {
        format!(
            "    let {name}0 = PT({axis} + {idx});\n    let {name}1 = PT({axis} + {idx} + 1u);\n    let {name} = select(select(({x} - {name}0) / ({name}1 - {name}0), 1.0, {x} >= PT({axis} + {last}u)), 0.0, {x} <= PT({axis}));\n",
            last = slots - 1
        )
    };
    let mut body = halving("i", "P_TABLE_W", "w_mean", m);
    body += &halving("q", "P_TABLE_T", "t_mean", slots_t);
    body += &format!(
        "    let k = min(i, {}u);\n    let l = min(q, {}u);\n",
        m - 2,
        slots_t - 2
    );
    body += &frac("f", "P_TABLE_W", "w_mean", "k", m);
    body += &frac("g", "P_TABLE_T", "t_mean", "l", slots_t);
    body += &format!(
        "    let r = P_TABLE_S + k * {slots_t}u + l;\n    let s00 = PT(r);\n    let s01 = PT(r + 1u);\n    let s10 = PT(r + {slots_t}u);\n    let s11 = PT(r + {slots_t}u + 1u);\n    let a = s00 + f * (s10 - s00);\n    let b = s01 + f * (s11 - s01);\n    return a + g * (b - a);"
    );
    format!(
        "// docs/model.md §3: the ECCC setpoint s_req(n̄, T̄_m), rpm, a 2-D map (Eccc::setpoint_rpm).\n// TABLE_POINTS × TABLE_TORQUE_POINTS slots: {} + {} halving steps (codegen::slip_setpoint_2d).\n{}",
        m.trailing_zeros(),
        slots_t.trailing_zeros(),
        function("slip_setpoint(w_mean: f32, t_mean: f32) -> f32", &body)
    )
}

/// The setpoint the per-revolution slip error is measured against (`cpu::run_instance`,
/// `WindowSums::add_revolution`): with a table its mean over the revolution,
/// `s̄_req = ∫s_req dt / ∫dt` (left-point rule: s_req at each step start times dt), and a window
/// reports `Σ∫s_req dt / Σ∫dt` over its revolutions (`W_SP_DT`, host `window_setpoints`); else the
/// constant. `track_setpoint(s, dt)` adds a step, `closed_setpoint_rpm()` is the waiting
/// revolution's s̄_req, `add_closed_setpoint_to_slot()` closes its ∫s_req dt into the window.
/// The revolution's integral follows `rev` (cleared, moved to `closed`, loaded and stored with it:
/// `metric_copies`).
pub fn setpoint_metrics(layout: &DeviceLayout) -> String {
    if !layout.has_table() {
        return [
            function("track_setpoint(s_req: f32, dt: f32)", ""),
            function(
                "closed_setpoint_rpm() -> f32",
                "    return P(P_SLIP_REQ_RPM);",
            ),
            function("add_closed_setpoint_to_slot()", ""),
        ]
        .concat();
    }
    [
        String::from(
            "// ∫s_req dt (rpm·s) of the revolution in progress and of the one waiting in `closed`.\n             var<private> rev_sp: f32;\nvar<private> closed_sp: f32;\n",
        ),
        function(
            "track_setpoint(s_req: f32, dt: f32)",
            "    rev_sp += s_req * dt;",
        ),
        function(
            "closed_setpoint_rpm() -> f32",
            "    return closed_sp / closed[IG_TIME];",
        ),
        function(
            "add_closed_setpoint_to_slot()",
            "    wsum[W_SP_DT] += closed_sp;",
        ),
    ]
    .concat()
}

/// `block_coeff(c, stick, free)`: coefficient c of the factored converter block of the current
/// modes (FactoredBlock: 1/d_0, 1/d_1, 1/d_2, b_0, b_1, b_2, 1/Schur), selected without indexing.
pub fn block_coeff(layout: &DeviceLayout) -> String {
    let b = layout.param_offset("BLOCKS");
    let mut g = String::from(
        "// The converter block of the current modes (Plant::blocks[2 stick + free], FactoredBlock).\n\
         fn block_coeff(c: u32, stick: bool, free: bool) -> f32 {\n    switch c {\n",
    );
    for c in 0..7 {
        g += &format!(
            "        case {c}u: {{ return select(select(P({}u), P({}u), free), select(P({}u), P({}u), free), stick); }}\n",
            b + c,
            b + 7 + c,
            b + 14 + c,
            b + 21 + c
        );
    }
    g += "        default: { return 0.0; }\n    }\n}\n";
    g
}

/// `chain_rhs()` (Plant::rhs, docs/model.md §2.6): for each connection j, the twist rate
/// `δ̇_j = ω_j / i_j − ω_{j+1}`, its torque `T_j = connection_torque(δ_j, δ̇_j)` (chain.wgsl) and
/// the acceleration of its input rotor `ω̇_j = (T_{j−1} − T_j / i_j) / J_j` (rotor 0, the turbine
/// hub, is loaded with `T_0 / i_0` in the converter block instead).
pub fn chain_rhs(layout: &DeviceLayout) -> String {
    let l = Layout {
        connections: layout.connections,
    };
    let conn = layout.param_offset("CONN");
    let inv_inertia = layout.param_offset("INV_INERTIA");
    let mut ch = String::from("struct ChainOut { hub_load: f32, t_ss: f32, alpha_d: f32, w_d: f32, }\nfn chain_rhs() -> ChainOut {\n    var o: ChainOut;\n    let diff_rotor = u32(P(P_DIFF_ROTOR));\n    var t_prev = 0.0;\n");
    for j in 0..layout.connections {
        let (wi, wo, tw) = (l.rotor_speed(j), l.rotor_speed(j + 1), l.twist(j));
        let c0 = conn + 4 * j;
        ch += &format!("    {{\n        let inv_ratio = P({}u);\n        let w_in = ys[{wi}];\n        let rate = w_in * inv_ratio - ys[{wo}];\n        let t_j = connection_torque(ys[{tw}], rate, P({c0}u), P({}u), P({}u));\n        dy[{tw}] = rate;\n", c0 + 2, c0 + 1, c0 + 3);
        if j == 0 {
            ch += "        o.hub_load = t_j * inv_ratio;\n";
        } else {
            ch += &format!("        let acc = (t_prev - t_j * inv_ratio) * P({}u);\n        dy[{wi}] = acc;\n        if (diff_rotor == {j}u) {{ o.alpha_d = acc * P(P_INV_DIFF_FACTOR); o.w_d = w_in * P(P_INV_DIFF_FACTOR); }}\n", inv_inertia + j);
        }
        if j == layout.connections - 1 {
            ch += "        o.t_ss = t_j;\n";
        }
        ch += "        t_prev = t_j;\n    }\n";
    }
    ch += "    return o;\n}\n";
    ch
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::DrivelineParams;
    use crate::scenario::{Instance, Scenario, SteadySettings};

    /// The occupancy counts reach the device from their one list: a generated line per slot, and
    /// the count arrays, window blocks and read-back sized by `MODE_COUNTS`.
    #[test]
    fn occupancy_counts_come_from_the_one_list_in_metrics() {
        let g = mode_counts();
        // Whether each WGSL condition means what its Rust twin does is checked by running them:
        // the device's per-window mode counts are compared with the CPU's in tests/gpu_vs_cpu.rs.
        for (k, (name, _)) in MODE_COUNT_SLOTS.iter().enumerate() {
            assert!(g.contains(&format!("rev_counts[{k}] +=")), "slot {k}");
            assert!(g.contains(&format!("// {name}")), "{name}");
        }
        assert_eq!(g.matches("rev_counts[").count(), MODE_COUNTS);
        let inst = Instance::prepare(
            &DrivelineParams::default(),
            &Scenario::Steady(SteadySettings::default()),
        )
        .unwrap();
        let l = DeviceLayout::of(&inst);
        assert_eq!(l.window_stride(), 2 * l.integrands() + MODE_COUNTS + 4);
        let m = metric_copies(&l);
        assert_eq!(m.matches("closed_counts[").count(), 2 * MODE_COUNTS);
        // Read back through the slots: every count lands in its field.
        let mut state = vec![0.0f32; l.state_stride()];
        for k in 0..MODE_COUNTS {
            state[l.s_win() + l.w_counts() + k] = (10 + k) as f32;
        }
        let counts = l.window_sums(&state)[0].counts;
        assert_eq!(
            counts.slots().to_vec(),
            (10..10 + MODE_COUNTS as u64).collect::<Vec<_>>()
        );
        assert_eq!(counts.stick, 11);
    }
}

// Slip controller and governor (src/model/control.rs, docs/model.md §3 and 4).

// docs/model.md §4: governor, T_m = clamp(x_g + K_gP (ω_ref − ω̄_g), 0, T_wot), ẋ_g = K_gI e (Governor::torque).
// Returns (T_m, ẋ_g).
fn governor_torque(x_g: f32, w_filt: f32, w_ref: f32, t_wot: f32) -> vec2<f32> {
    let e = w_ref - w_filt;
    let raw = x_g + P(P_G_KP) * e;
    let t_m = min(max(raw, 0.0), t_wot);
    let wound = (raw >= t_wot && e > 0.0) || (raw <= 0.0 && e < 0.0);
    return vec2<f32>(t_m, select(P(P_G_KI) * e, 0.0, wound));
}

// docs/model.md §3: ECCC command (Eccc::command) for the setpoint s_req (rpm; slip_setpoint, generated
// by src/integrate/gpu/codegen.rs: the constant or the look-up table at the mean engine speed).
// Laws: 0 rpm error, 1 normalised error, 2 fixed, 3 locked. Returns (u, ẋ_I). Written with selects, not early returns (every branch executes on a software
// adapter anyway); a law's unused operands (e.g. e / 0 for law 1 at a 0 rpm setpoint) are never chosen.
fn eccc_command(w_p_filt: f32, w_t_filt: f32, x_i: f32, t_m: f32, s_req: f32) -> vec2<f32> {
    let law = u32(P(P_LAW));
    let slip_rpm = (w_p_filt - w_t_filt) * RAD_S_TO_RPM;
    let e = select(slip_rpm / s_req - 1.0, slip_rpm - s_req, law == 0u);
    let raw = P(P_K_FF) * t_m * P(P_INV_CAP) + x_i + P(P_KP) * e;
    let u = min(max(raw, 0.0), 1.0);
    let wound = (raw >= 1.0 && e > 0.0) || (raw <= 0.0 && e < 0.0);
    let pi = vec2<f32>(u, select(P(P_KI) * e, 0.0, wound));
    let fixed = vec2<f32>(select(P(P_COMMAND), 1.0, law == 3u), 0.0);
    return select(pi, fixed, law >= 2u);
}

// Hrovat–Tobler dynamic torque converter (src/model/converter.rs, docs/model.md §2.2). The coupled block's
// factored coefficients (FactoredBlock) are selected by the generated block_coeff
// (src/integrate/gpu/codegen.rs) and solved in driveline_rhs (plant.wgsl).

// Fluid torques and the flow equation's right-hand side at one state (Converter::flow).
struct ConverterFlow {
    // τ_p, τ_t, τ_s: torques of the fluid on pump, turbine and stator, N m.
    tau_p: f32,
    tau_t: f32,
    tau_s: f32,
    // ρ[ω_p(R_p c_p − R_s c_s) + ω_t(R_t c_t − R_p c_p) + ω_s(R_s c_s − R_t c_t)] − sgn(Q) P_L, Pa.
    flow_rhs: f32,
    // Shock + friction pressure loss P_L, Pa.
    pressure_loss: f32,
}

// docs/model.md §2.2 (Converter::flow), v = Q/A:
//   forward flow (Q ≥ 0): c_p = R_p ω_p + v tan α_p, c_t = R_t ω_t + v tan α_t, c_s = R_s ω_s + v tan α_s;
//   reverse flow (Q < 0): c_p = R_p ω_t + v tan α_ti, c_t = R_t ω_s + v tan α_si, c_s = R_s ω_p + v tan α_pi;
//   τ_p = −ρQ(R_p c_p − R_s c_s), τ_t = −ρQ(R_t c_t − R_p c_p), τ_s = −ρQ(R_s c_s − R_t c_t);
//   P_L = (ρ/2)(C_p Δ_p² + C_t Δ_t² + C_s Δ_s²) + (ρ/2) f v², Δ the incidence mismatches.
fn converter_flow(w_p: f32, w_t: f32, w_s: f32, q: f32) -> ConverterFlow {
    var o: ConverterFlow;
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
    o.tau_p = tau_p;
    o.tau_t = tau_t;
    o.tau_s = tau_s;
    o.flow_rhs = flow_rhs;
    o.pressure_loss = pressure_loss;
    return o;
}

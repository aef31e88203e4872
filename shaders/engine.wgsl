// Engine (src/model/engine.rs, docs/model.md §2.1). The full-load curve wot_torque(w) is generated (an
// unrolled Engine::wot, src/integrate/gpu/codegen.rs).

// docs/model.md §2.1: T_e = T_m + (T_m + T_f) Σ a_k sin(kθ − ψ_k) − J_osc ω_p² sin 2θ (Engine::torque).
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

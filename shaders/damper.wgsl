// Two-stage TCC damper with elastic end-stops (src/model/damper.rs, docs/model.md §2.5).

// docs/model.md §2.5: elastic end-stop S(φ, φ̇; a, k, c) = sgn(φ) k p + c tanh(1.83 p/p95) φ̇ (Damper::end_stop).
fn end_stop(phi: f32, phi_dot: f32, a: f32, k: f32, c: f32) -> f32 {
    let p = max(abs(phi) - a, 0.0);
    return sgn(phi) * k * p + c * tanh(P(P_DAMP_RAMP) * p) * phi_dot;
}

// docs/model.md §2.5: T_d = k1 φ + c1 φ̇ + S(φ1, k2, c2) + S(φ2, k_stop, c_stop) (Damper::torque).
fn damper_torque(phi: f32, phi_dot: f32) -> f32 {
    return P(P_K1) * phi + P(P_C1) * phi_dot + end_stop(phi, phi_dot, P(P_PHI1), P(P_K2), P(P_C2))
        + end_stop(phi, phi_dot, P(P_PHI2), P(P_K_STOP), P(P_C_STOP));
}

// Transmission chain, tyres and vehicle (src/model/chain.rs, docs/model.md §2.6, 2.7). The chain's
// right-hand side, chain_rhs(), is generated with its connections unrolled
// (src/integrate/gpu/codegen.rs).

// docs/model.md §2.6: T = k dz(δ, b) + c δ̇ in contact, 0 inside the free play |δ| ≤ b/2 (Connection::torque).
fn connection_torque(twist: f32, rate: f32, k: f32, c: f32, half_backlash: f32) -> f32 {
    let excess = abs(twist) - half_backlash;
    return select(k * sgn(twist) * excess + c * rate, 0.0, excess <= 0.0);
}

// docs/model.md §2.7: road load and tyre damper (Vehicle::road_force, Vehicle::tyre_torque).
fn road_force(v: f32) -> f32 {
    return P(P_DRAG) * v * abs(v) + (P(P_ROLL0) + P(P_ROLL1) * v) * sgn(v) + P(P_GRADE_F);
}

fn tyre_torque(w_rim: f32, v: f32) -> f32 {
    let ct = P(P_TYRE) / max(v, 1.0);
    return ct * (w_rim - v * P(P_INV_RW));
}

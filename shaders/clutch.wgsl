// Lock-up clutch (src/model/clutch.rs, docs/model.md §2.4).

// docs/model.md §2.4: slip-mode friction d u T_max tanh(2 max(d s, 2dV)/dV), or the bare tanh law
// (LockupClutch::slip_torque).
// One tanh for both laws (the bare law is the direction 1 on the raw slip; 1 · u is exact).
fn lockup_slip_torque(u: f32, slip: f32, dir: f32) -> f32 {
    let bare = P(P_BARE_TANH) > 0.5;
    let x = select(max(dir * slip, 2.0 * P(P_DV)), slip, bare);
    return select(dir, 1.0, bare) * u * P(P_CAP) * tanh(x * P(P_TWO_OVER_DV));
}

// Scalar helpers of the device model (the WGSL side of src/real.rs).

// sgn(x) = 1 for x ≥ 0, −1 otherwise (the model's sign convention: sgn(0) = 1, unlike WGSL's sign()).
fn sgn(x: f32) -> f32 {
    return select(-1.0, 1.0, x >= 0.0);
}

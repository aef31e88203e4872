//! Unit conversions at the edges of the model.
//!
//! Everything inside the model is SI: angles in rad, speeds in rad/s, stiffnesses in N m/rad.
//! Engineers type engine speeds in rpm and damper angles in degrees, so those enter (parameters
//! whose names end in `_rpm`, `_deg`, `_nm_per_deg`) and leave (reports, CSV columns named so)
//! through this module only. The device shader gets the same constants in its generated header
//! ([`wgsl_constants`]), never a retyped literal.
//!
//! The conversion functions keep the arithmetic the model always used (`n · π / 30`, a product
//! then a division). That is not always the same f64 as a product with the constant
//! (`n · RPM_TO_RAD_S` rounds once less); each call site keeps the form it had, so results are
//! unchanged by this module.

use std::f64::consts::PI;

/// rad/s per rpm: `ω = n · π/30`.
pub const RPM_TO_RAD_S: f64 = PI / 30.0;
/// rpm per rad/s: `n = ω · 30/π`.
pub const RAD_S_TO_RPM: f64 = 30.0 / PI;
/// One crank revolution, rad.
pub const TWO_PI: f64 = 2.0 * PI;
/// One four-stroke engine cycle (two revolutions), rad: the crank angle wraps at 4π.
pub const FOUR_PI: f64 = 4.0 * PI;
/// Degrees per radian: `180/π`.
pub const DEG_PER_RAD: f64 = 180.0 / PI;

/// Engine speed n (rpm) → angular speed ω = n π / 30 (rad/s).
#[inline]
pub fn rpm_to_rad_s(n_rpm: f64) -> f64 {
    n_rpm * PI / 30.0
}

/// Angular speed ω (rad/s) → n = ω · 30 / π (rpm).
#[inline]
pub fn rad_s_to_rpm(w_rad_s: f64) -> f64 {
    w_rad_s * 30.0 / PI
}

/// Angle in degrees → rad.
#[inline]
pub fn deg_to_rad(deg: f64) -> f64 {
    deg.to_radians()
}

/// Angle in rad → degrees.
#[inline]
pub fn rad_to_deg(rad: f64) -> f64 {
    rad.to_degrees()
}

/// Stiffness per degree (N m/deg) → per radian: `k [N m/rad] = k [N m/deg] · 180/π`.
#[inline]
pub fn per_deg_to_per_rad(k_per_deg: f64) -> f64 {
    k_per_deg * DEG_PER_RAD
}

/// The unit constants as WGSL `const` declarations (f32), for the device shader's header.
pub fn wgsl_constants() -> String {
    [
        ("TWO_PI", TWO_PI),
        ("FOUR_PI", FOUR_PI),
        ("RAD_S_TO_RPM", RAD_S_TO_RPM),
        ("RPM_TO_RAD_S", RPM_TO_RAD_S),
    ]
    .iter()
    .map(|(name, v)| format!("const {name}: f32 = {v:?};\n"))
    .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions_invert_and_hit_known_values() {
        // 60 rpm is one revolution per second.
        assert!((rpm_to_rad_s(60.0) - TWO_PI).abs() < 1e-15);
        assert!((rad_s_to_rpm(TWO_PI) - 60.0).abs() < 1e-12);
        assert!((deg_to_rad(180.0) - PI).abs() < 1e-15);
        assert!((rad_to_deg(PI) - 180.0).abs() < 1e-12);
        assert!((per_deg_to_per_rad(1.0) - 57.29577951308232).abs() < 1e-12);
        assert!((RPM_TO_RAD_S * RAD_S_TO_RPM - 1.0).abs() < 1e-15);
    }

    #[test]
    fn wgsl_constants_are_the_f64_values_rounded_to_f32() {
        let src = wgsl_constants();
        for line in src.lines() {
            let v: f64 = line
                .split('=')
                .nth(1)
                .unwrap()
                .trim()
                .trim_end_matches(';')
                .parse()
                .unwrap();
            assert!(v.is_finite() && v > 0.0, "{line}");
        }
        assert!(src.contains(&format!("const RAD_S_TO_RPM: f32 = {:?};", RAD_S_TO_RPM)));
    }
}

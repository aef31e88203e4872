//! Axis and metric labels with units, and number formatting for ticks.
//!
//! Parameters are labelled by their declaration (meaning and unit, [`crate::model::spec`]);
//! metrics carry their unit in the column name (METRIC_COLUMNS); levels are dB re 1 deg/s.

use crate::model::params::DrivelineParams;

/// The label of a swept axis: a dotted parameter path gets the short label and unit its component
/// declares ([`DrivelineParams::label`]); `window` is a ramp's speed windows.
pub fn axis_label(path: &str) -> String {
    if path == "window" {
        return "engine speed, window centre (rpm)".into();
    }
    if let Some(label) = DrivelineParams::label(path) {
        return label;
    }
    let last = path.rsplit('.').next().unwrap_or(path);
    match unit_of(last) {
        Some(u) => format!("{path} ({u})"),
        // Parameters without a unit suffix are SI.
        None => format!("{path} (SI)"),
    }
}

/// The label of a metric column of metrics.csv.
pub fn metric_label(name: &str) -> String {
    let loc = |l: &str| {
        match l {
            "engine" => "engine",
            "input" => "transmission input",
            "diff" => "differential",
            "rim" => "rim",
            other => other,
        }
        .to_string()
    };
    if let Some((l, order)) = crate::orders::OrderSet::parse_column(name) {
        let tag = crate::orders::COLUMN_TAGS[l];
        return format!("order-{order} level, {} (dB re 1 deg/s)", loc(tag));
    }
    if let Some(l) = name
        .strip_prefix("level_")
        .and_then(|s| s.strip_suffix("_db"))
    {
        return format!("order-2 level, {} (dB re 1 deg/s)", loc(l));
    }
    if let Some(l) = name
        .strip_prefix("isolation_")
        .and_then(|s| s.strip_suffix("_db"))
    {
        return format!("order-2 isolation, engine → {} (dB)", loc(l));
    }
    let known = match name {
        "fuel_index" => "fuel index F (–)",
        "nvh_index" => "NVH index N (–)",
        "nvh_abs" => "NVH index N_abs (–)",
        "loss_power_w" => "driveline loss power (W)",
        "converter_loss_w" => "converter loss (W)",
        "alpha_engine_rms" => "engine acceleration rms (rad/s²)",
        "alpha_diff_rms" => "differential acceleration rms (rad/s²)",
        "revolutions" => "revolutions (–)",
        "u_mean" => "mean clutch command u (–)",
        "engine_torque_mean" => "mean engine torque (N m)",
        "pump_torque_mean" => "mean pump torque (N m)",
        "lockup_torque_mean" => "mean lock-up torque (N m)",
        _ => "",
    };
    if !known.is_empty() {
        return known.into();
    }
    match unit_of(name) {
        Some(u) => format!("{name} ({u})"),
        None if name.ends_with("_fraction") => format!("{name} (–)"),
        None => name.to_string(),
    }
}

/// The unit a name's suffix says.
fn unit_of(name: &str) -> Option<&'static str> {
    [
        ("_nm_per_deg", "N m/deg"),
        ("_rpm", "rpm"),
        ("_deg", "deg"),
        ("_db", "dB"),
        ("_nm", "N m"),
        ("_w", "W"),
        ("_s", "s"),
        ("_m3s", "m³/s"),
    ]
    .iter()
    .find(|(s, _)| name.ends_with(s))
    .map(|(_, u)| *u)
}

/// The last segment of a dotted path (file names, legends).
pub fn short(path: &str) -> &str {
    path.rsplit('.').next().unwrap_or(path)
}

/// A file-name-safe form of `s`.
pub fn file_safe(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '-'
            }
        })
        .collect()
}

/// `v` with as many decimals as a tick spacing of `step` needs (at most 6), or in exponent form
/// for very large or small magnitudes.
pub fn fmt_tick(v: f64, step: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let mag = v.abs().max(step.abs());
    if mag != 0.0 && !(1e-3..1e6).contains(&mag) {
        return format!("{v:.2e}");
    }
    let d = if step > 0.0 && step.is_finite() {
        (-step.log10().floor()).clamp(0.0, 6.0) as usize
    } else {
        3
    };
    let s = format!("{v:.d$}");
    if s.starts_with('-') && s.trim_start_matches(['-', '0', '.']).is_empty() {
        s[1..].to_string()
    } else {
        s
    }
}

/// A tick value chosen by plotters on an axis spanning `span`: the shortest decimal form after
/// rounding away float noise (plotters picks round values, so `0.5`, `1250`, `1.005` come back).
pub fn fmt_auto(v: f64, span: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let span = if span > 0.0 && span.is_finite() {
        span
    } else {
        v.abs().max(1.0)
    };
    let mag = v.abs().max(span);
    if !(1e-3..1e6).contains(&mag) {
        return format!("{v:.3e}");
    }
    let d = (6.0 - span.log10().floor()).clamp(0.0, 12.0) as usize;
    let s = format!("{v:.d$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

/// About `n` round tick values spanning `[lo, hi]` (1, 2, 5 × 10^k spacing) and the spacing.
pub fn nice_ticks(lo: f64, hi: f64, n: usize) -> (Vec<f64>, f64) {
    if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater)
        || !lo.is_finite()
        || !hi.is_finite()
    {
        return (vec![lo], 0.0);
    }
    let n = n.max(2);
    let raw = (hi - lo) / n as f64;
    let p = 10f64.powf(raw.log10().floor());
    let count = |s: f64| ((hi / s).floor() - (lo / s).ceil() + 1.0).max(0.0);
    // The spacing whose tick count is nearest `n` (ties: the coarser).
    let step = [0.5, 1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * p)
        .min_by(|a, b| {
            let (ea, eb) = ((count(*a) - n as f64).abs(), (count(*b) - n as f64).abs());
            ea.total_cmp(&eb).then(b.total_cmp(a))
        })
        .unwrap_or(p);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    let ticks = (first..=last).map(|k| k as f64 * step).collect();
    (ticks, step)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_carry_units() {
        assert_eq!(
            axis_label("controller.slip_rpm"),
            "slip setpoint s_req (rpm)"
        );
        assert_eq!(
            axis_label("damper.k_stop_nm_per_deg"),
            "damper hard-stop contact stiffness k_stop (N m/deg)"
        );
        assert_eq!(
            axis_label("damper.c1"),
            "damper stage-1 viscous damping c_1 (N m s/rad)"
        );
        assert_eq!(
            axis_label("transmission.stages.1.ratio"),
            "stage speed ratio i = ω_in/ω_out [1] (–)"
        );
        assert_eq!(
            axis_label("engine.order_phase_deg.2"),
            "phases ψ_2, ψ_4, ψ_6 of the combustion orders [2] (deg)"
        );
        assert_eq!(axis_label("window"), "engine speed, window centre (rpm)");
        // Not a declared parameter: the unit its suffix says.
        assert_eq!(axis_label("generated.gap_deg"), "generated.gap_deg (deg)");
        assert_eq!(
            metric_label("level_diff_db"),
            "order-2 level, differential (dB re 1 deg/s)"
        );
        assert_eq!(
            metric_label("level_rim_o4_db"),
            "order-4 level, rim (dB re 1 deg/s)"
        );
        assert_eq!(
            metric_label("level_engine_o1_5_db"),
            "order-1.5 level, engine (dB re 1 deg/s)"
        );
        assert_eq!(
            metric_label("isolation_rim_db"),
            "order-2 isolation, engine → rim (dB)"
        );
        assert_eq!(metric_label("slip_err_rms_rpm"), "slip_err_rms_rpm (rpm)");
        assert_eq!(metric_label("stick_fraction"), "stick_fraction (–)");
    }

    #[test]
    fn ticks_are_round_and_formatted_to_their_spacing() {
        let (t, s) = nice_ticks(1.0012, 1.0398, 5);
        assert!((s - 0.01).abs() < 1e-12, "{s}");
        assert_eq!(t.len(), 3);
        assert_eq!(fmt_tick(t[0], s), "1.01");
        let (t, s) = nice_ticks(0.02, 0.55, 5);
        assert!((s - 0.1).abs() < 1e-12, "{s}");
        assert_eq!(t.len(), 5);
        assert_eq!(fmt_tick(1250.0, 50.0), "1250");
        assert_eq!(fmt_tick(-0.0001, 0.01), "0.00");
        assert_eq!(fmt_tick(2.5e-5, 1e-5), "2.50e-5");
        assert_eq!(fmt_auto(0.5, 6.0), "0.5");
        assert_eq!(fmt_auto(1250.0000000002, 300.0), "1250");
        assert_eq!(fmt_auto(1.0050000000001, 0.08), "1.005");
        assert_eq!(fmt_auto(-1e-17, 0.2), "0");
    }
}

//! Numbers on the command line: a non-finite or out-of-range value is a usage error (exit 1),
//! never a run that hangs or a fake result. Bounds follow the parameters' and the grid's.

pub(crate) fn finite(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("`{s}` is not finite"))
    }
}

pub(crate) fn within(s: &str, ok: impl Fn(f64) -> bool, bound: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if ok(v) {
        Ok(v)
    } else {
        Err(format!("{v} is out of range: must be {bound}"))
    }
}

pub(crate) fn positive(s: &str) -> Result<f64, String> {
    within(s, |v| v > 0.0, "> 0")
}

pub(crate) fn non_negative(s: &str) -> Result<f64, String> {
    within(s, |v| v >= 0.0, ">= 0")
}

/// An integration step, s: within [MIN_STEP_S, MAX_STEP_S] like a grid's `step`.
pub(crate) fn step_s(s: &str) -> Result<f64, String> {
    use sweep::grid::{MAX_STEP_S, MIN_STEP_S};
    within(
        s,
        |v| (MIN_STEP_S..=MAX_STEP_S).contains(&v),
        &format!("within [{MIN_STEP_S:e}, {MAX_STEP_S:e}] s"),
    )
}

/// A slip setpoint, rpm: the bound of `controller.slip_rpm`.
pub(crate) fn slip_rpm(s: &str) -> Result<f64, String> {
    within(s, |v| (0.0..=500.0).contains(&v), "within [0, 500] rpm")
}

/// A road grade sin χ: the bound of `operating.grade_sin`.
pub(crate) fn grade_sin(s: &str) -> Result<f64, String> {
    within(s, |v| v.abs() < 0.5, "within (-0.5, 0.5)")
}

/// Instances of a bench row: a whole number from 1 to the largest grid (MAX_INSTANCES).
pub(crate) fn instance_count(s: &str) -> Result<f64, String> {
    let max = sweep::grid::MAX_INSTANCES as f64;
    within(
        s,
        |v| v >= 1.0 && v <= max && v.fract() == 0.0,
        &format!("a whole number within [1, {max:e}]"),
    )
}

/// Instances per batch: 1 to 1e6, the bound of a grid's `batch`.
pub(crate) fn batch_size(s: &str) -> Result<usize, String> {
    let n: usize = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number"))?;
    if (1..=1_000_000).contains(&n) {
        Ok(n)
    } else {
        Err(format!("{n} is out of range: must be within [1, 1000000]"))
    }
}

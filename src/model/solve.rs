//! The one root finder of the host-side steady-state solves (converter flow, tyre slip, damper
//! twist, equilibrium slip and grade).

/// Bisection on `[lo, hi]` for the boundary of the predicate `below(x)` (true left of the root,
/// false right of it). Stops when the bracket is within 1e-15 relative (or 1e-300 absolute) or
/// after 200 halvings, and returns the final bracket `(lo, hi)`.
pub fn bisect(mut lo: f64, mut hi: f64, below: impl Fn(f64) -> bool) -> (f64, f64) {
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if below(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-15 * lo.abs().max(hi.abs()).max(1e-300) {
            break;
        }
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    #[test]
    fn finds_a_square_root() {
        let (lo, hi) = super::bisect(0.0, 2.0, |x| x * x < 2.0);
        assert!(lo <= 2f64.sqrt() && 2f64.sqrt() <= hi && hi - lo < 1e-14);
    }
}

//! The scalar type of the integrators: `f64` for the CPU reference, `f32` to mirror the device.
//!
//! The model code is generic over [`Real`] so that a CPU run in f32 can separate precision effects
//! (CPU f32 vs CPU f64) from translation bugs (CPU f32 vs the WGSL shader).

use std::fmt::Debug;
use std::ops::{AddAssign, MulAssign, SubAssign};

use num_traits::{Float, FloatConst, FromPrimitive, ToPrimitive};

/// A floating-point scalar the model can be evaluated in.
pub trait Real:
    Float
    + FloatConst
    + FromPrimitive
    + ToPrimitive
    + AddAssign
    + SubAssign
    + MulAssign
    + Debug
    + Default
    + Send
    + Sync
    + 'static
{
    /// Converts a host constant (f64) to this precision.
    #[inline(always)]
    fn c(x: f64) -> Self {
        Self::from_f64(x).expect("f64 converts to every Real")
    }
    /// Converts back to f64 for reporting.
    #[inline(always)]
    fn f64(self) -> f64 {
        self.to_f64().expect("Real converts to f64")
    }
}

impl Real for f32 {}
impl Real for f64 {}

/// Compensated (Kahan) running sum: the metric accumulators add tens of thousands of small
/// increments, which plain f32 summation would round away (docs/model.md §5).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Kahan<T> {
    pub sum: T,
    pub compensation: T,
}

impl<T: Real> Kahan<T> {
    /// `sum += x`, carrying the low-order bits lost in the addition into the next one.
    #[inline(always)]
    pub fn add(&mut self, x: T) {
        let y = x - self.compensation;
        let t = self.sum + y;
        self.compensation = (t - self.sum) - y;
        self.sum = t;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kahan_keeps_small_increments_in_f32() {
        let mut k = Kahan::<f32>::default();
        let mut plain = 0.0f32;
        for _ in 0..1_000_000 {
            k.add(1e-4);
            plain += 1e-4;
        }
        assert!((k.sum - 100.0).abs() < 1e-4, "kahan {}", k.sum);
        assert!(
            (plain - 100.0).abs() > 1e-2,
            "plain f32 sum unexpectedly exact: {plain}"
        );
    }
}

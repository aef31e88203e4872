//! Floating-point operations counted from the code (issue 7's cost model): the model is generic
//! over [`Real`], so running it in [`Counted`] — an f64 that tallies every arithmetic operation,
//! comparison and elementary function it performs — gives the exact dynamic operation mix of one
//! RHS evaluation or one RK4 step, mode branches included, without instruction counters (which this
//! VM does not expose) and without reading the shader by hand.
//!
//! Conversions of constants (`Real::c`) are not counted: on the device they are literals.
//! `sin_cos` counts as one `sin` and one `cos`, as in WGSL. The count is of the CPU reference's
//! operations, which the shader mirrors term by term (`shaders/*.wgsl`, one file per model module).

use std::cell::Cell;
use std::cmp::Ordering;
use std::num::FpCategory;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Rem, Sub, SubAssign};

use num_traits::{Float, FloatConst, FromPrimitive, Num, NumCast, One, ToPrimitive, Zero};
use serde::Serialize;

use crate::integrate::cpu::{run_instance, Integration};
use crate::real::Real;
use crate::scenario::Instance;

/// Operation counts by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct OpCounts {
    /// `+`, `−` (binary), and their assignment forms.
    pub add: u64,
    pub mul: u64,
    /// Division and reciprocal.
    pub div: u64,
    pub sqrt: u64,
    /// sin, cos, tan, exp, ln, tanh, powf and the other elementary functions.
    pub transcendental: u64,
    /// Comparisons, min, max, abs, sign tests, negation, floor/round (no arithmetic result rounding).
    pub compare: u64,
}

impl OpCounts {
    /// add + mul + div + sqrt: the floating-point operations proper.
    pub fn flops(&self) -> u64 {
        self.add + self.mul + self.div + self.sqrt
    }

    /// A cost in "FMA-slot equivalents" for a SIMD machine without hardware transcendentals (such
    /// as llvmpipe, which expands them to polynomials): add, mul, compare 1; div, sqrt
    /// [`DIV_WEIGHT`]; elementary functions [`TRANSCENDENTAL_WEIGHT`].
    pub fn weighted(&self) -> f64 {
        (self.add + self.mul + self.compare) as f64
            + DIV_WEIGHT * (self.div + self.sqrt) as f64
            + TRANSCENDENTAL_WEIGHT * self.transcendental as f64
    }

    fn scaled(&self, k: f64) -> OpCountsPer {
        OpCountsPer {
            add: self.add as f64 * k,
            mul: self.mul as f64 * k,
            div: self.div as f64 * k,
            sqrt: self.sqrt as f64 * k,
            transcendental: self.transcendental as f64 * k,
            compare: self.compare as f64 * k,
            flops: self.flops() as f64 * k,
            weighted: self.weighted() * k,
        }
    }
}

/// Weight of a division or square root in [`OpCounts::weighted`]: AVX2 `vdivps`/`vsqrtps` issue
/// about once per 5 cycles against two FMAs per cycle, i.e. ≈ 10 FMA slots.
pub const DIV_WEIGHT: f64 = 10.0;
/// Weight of an elementary function: a range reduction plus a degree 6–9 polynomial, ≈ 20 operations
/// (LLVM's/Mesa's expansions of sin, cos, exp, log).
pub const TRANSCENDENTAL_WEIGHT: f64 = 20.0;

/// Average counts per unit (per RHS evaluation, per step).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct OpCountsPer {
    pub add: f64,
    pub mul: f64,
    pub div: f64,
    pub sqrt: f64,
    pub transcendental: f64,
    pub compare: f64,
    pub flops: f64,
    pub weighted: f64,
}

thread_local! {
    static COUNTS: Cell<OpCounts> = const { Cell::new(OpCounts {
        add: 0, mul: 0, div: 0, sqrt: 0, transcendental: 0, compare: 0,
    }) };
}

fn tally(f: impl FnOnce(&mut OpCounts)) {
    COUNTS.with(|c| {
        let mut v = c.get();
        f(&mut v);
        c.set(v);
    });
}

/// Runs `f` and returns the operations [`Counted`] values performed in it on this thread.
pub fn count<R>(f: impl FnOnce() -> R) -> (R, OpCounts) {
    let before = COUNTS.with(|c| c.replace(OpCounts::default()));
    let r = f();
    let got = COUNTS.with(|c| c.replace(before));
    (r, got)
}

/// An f64 that counts the operations done with it (see the module doc).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Counted(pub f64);

impl PartialOrd for Counted {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        tally(|c| c.compare += 1);
        self.0.partial_cmp(&o.0)
    }
}

macro_rules! binop {
    ($tr:ident, $m:ident, $op:tt, $field:ident) => {
        impl $tr for Counted {
            type Output = Counted;
            #[inline]
            fn $m(self, o: Counted) -> Counted {
                tally(|c| c.$field += 1);
                Counted(self.0 $op o.0)
            }
        }
    };
}
binop!(Add, add, +, add);
binop!(Sub, sub, -, add);
binop!(Mul, mul, *, mul);
binop!(Div, div, /, div);
binop!(Rem, rem, %, div);

impl AddAssign for Counted {
    fn add_assign(&mut self, o: Counted) {
        *self = *self + o;
    }
}
impl SubAssign for Counted {
    fn sub_assign(&mut self, o: Counted) {
        *self = *self - o;
    }
}
impl MulAssign for Counted {
    fn mul_assign(&mut self, o: Counted) {
        *self = *self * o;
    }
}
impl Neg for Counted {
    type Output = Counted;
    fn neg(self) -> Counted {
        tally(|c| c.compare += 1);
        Counted(-self.0)
    }
}
impl Zero for Counted {
    fn zero() -> Self {
        Counted(0.0)
    }
    fn is_zero(&self) -> bool {
        self.0 == 0.0
    }
}
impl One for Counted {
    fn one() -> Self {
        Counted(1.0)
    }
}
impl Num for Counted {
    type FromStrRadixErr = <f64 as Num>::FromStrRadixErr;
    fn from_str_radix(s: &str, r: u32) -> Result<Self, Self::FromStrRadixErr> {
        f64::from_str_radix(s, r).map(Counted)
    }
}
impl ToPrimitive for Counted {
    fn to_i64(&self) -> Option<i64> {
        self.0.to_i64()
    }
    fn to_u64(&self) -> Option<u64> {
        self.0.to_u64()
    }
    fn to_f64(&self) -> Option<f64> {
        Some(self.0)
    }
}
impl FromPrimitive for Counted {
    fn from_i64(n: i64) -> Option<Self> {
        Some(Counted(n as f64))
    }
    fn from_u64(n: u64) -> Option<Self> {
        Some(Counted(n as f64))
    }
    fn from_f64(n: f64) -> Option<Self> {
        Some(Counted(n))
    }
}
impl NumCast for Counted {
    fn from<N: ToPrimitive>(n: N) -> Option<Self> {
        n.to_f64().map(Counted)
    }
}

macro_rules! consts {
    ($($name:ident),*) => {
        $(fn $name() -> Self { Counted(<f64 as FloatConst>::$name()) })*
    };
}
impl FloatConst for Counted {
    consts!(
        E,
        FRAC_1_PI,
        FRAC_1_SQRT_2,
        FRAC_2_PI,
        FRAC_2_SQRT_PI,
        FRAC_PI_2,
        FRAC_PI_3,
        FRAC_PI_4,
        FRAC_PI_6,
        FRAC_PI_8,
        LN_10,
        LN_2,
        LOG10_E,
        LOG2_E,
        PI,
        SQRT_2
    );
}

macro_rules! unary {
    ($field:ident: $($m:ident),*) => {
        $(fn $m(self) -> Self { tally(|c| c.$field += 1); Counted(self.0.$m()) })*
    };
}
macro_rules! plain {
    ($($m:ident -> $t:ty),*) => {
        $(fn $m(self) -> $t { self.0.$m() })*
    };
}
macro_rules! constant {
    ($($m:ident),*) => {
        $(fn $m() -> Self { Counted(<f64 as Float>::$m()) })*
    };
}

impl Float for Counted {
    constant!(
        nan,
        infinity,
        neg_infinity,
        neg_zero,
        min_value,
        min_positive_value,
        max_value
    );
    plain!(is_nan -> bool, is_infinite -> bool, is_finite -> bool, is_normal -> bool,
        classify -> FpCategory, is_sign_positive -> bool, is_sign_negative -> bool,
        integer_decode -> (u64, i16, i8));
    unary!(compare: floor, ceil, round, trunc, abs, signum);
    unary!(add: fract);
    unary!(div: recip);
    unary!(sqrt: sqrt, cbrt);
    unary!(transcendental: exp, exp2, ln, log2, log10, sin, cos, tan, asin, acos, atan, exp_m1,
        ln_1p, sinh, cosh, tanh, asinh, acosh, atanh);
    fn mul_add(self, a: Self, b: Self) -> Self {
        tally(|c| {
            c.mul += 1;
            c.add += 1;
        });
        Counted(self.0.mul_add(a.0, b.0))
    }
    fn powi(self, n: i32) -> Self {
        tally(|c| c.mul += n.unsigned_abs().max(1) as u64);
        Counted(self.0.powi(n))
    }
    fn powf(self, n: Self) -> Self {
        tally(|c| c.transcendental += 1);
        Counted(self.0.powf(n.0))
    }
    fn log(self, b: Self) -> Self {
        tally(|c| c.transcendental += 1);
        Counted(self.0.log(b.0))
    }
    fn max(self, o: Self) -> Self {
        tally(|c| c.compare += 1);
        Counted(self.0.max(o.0))
    }
    fn min(self, o: Self) -> Self {
        tally(|c| c.compare += 1);
        Counted(self.0.min(o.0))
    }
    fn abs_sub(self, o: Self) -> Self {
        tally(|c| c.add += 1);
        Counted((self.0 - o.0).max(0.0))
    }
    fn hypot(self, o: Self) -> Self {
        tally(|c| {
            c.mul += 2;
            c.add += 1;
            c.sqrt += 1;
        });
        Counted(self.0.hypot(o.0))
    }
    fn atan2(self, o: Self) -> Self {
        tally(|c| c.transcendental += 1);
        Counted(self.0.atan2(o.0))
    }
    fn sin_cos(self) -> (Self, Self) {
        tally(|c| c.transcendental += 2);
        let (s, c) = self.0.sin_cos();
        (Counted(s), Counted(c))
    }
}

impl Real for Counted {}

/// Operation counts of one instance: per RHS evaluation (at the start state, its modes) and per
/// whole step of the integrator loop (4 RHS stages, mode logic, metric integrands, compensated
/// per-revolution sums), averaged over the instance's run.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct CostModel {
    pub steps: u64,
    pub per_rhs: OpCountsPer,
    pub per_step: OpCountsPer,
}

/// Counts the operations of `inst` run to the end of its schedule with step `dt_s`.
pub fn cost_model(inst: &Instance, dt_s: f64) -> CostModel {
    let it = Integration::<Counted>::new(inst, dt_s);
    let mut dy = vec![Counted(0.0); it.y.len()];
    let (_, rhs) = count(|| it.plant.rhs(Counted(0.0), &it.y, &it.modes, &mut dy));
    let (res, step) = count(|| run_instance::<Counted>(inst, dt_s, |_| {}));
    let steps = res.steps.max(1);
    CostModel {
        steps: res.steps,
        per_rhs: rhs.scaled(1.0),
        per_step: step.scaled(1.0 / steps as f64),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_each_operation_once() {
        let (v, c) = count(|| {
            let (a, b) = (Counted(2.0), Counted(3.0));
            let x = a * b + a / b - b.sqrt();
            let y = x.max(a).sin() + x.tanh();
            (x, y)
        });
        assert!((v.0 .0 - (6.0 + 2.0 / 3.0 - 3f64.sqrt())).abs() < 1e-12);
        assert_eq!(
            c,
            OpCounts {
                add: 3,
                mul: 1,
                div: 1,
                sqrt: 1,
                transcendental: 2,
                compare: 1,
            }
        );
        // Counting is per thread and restored after `count`.
        let (_, outer) = count(|| {
            let _ = Counted(1.0) + Counted(1.0);
            let (_, inner) = count(|| Counted(1.0) * Counted(1.0));
            assert_eq!(inner.mul, 1);
        });
        assert_eq!((outer.add, outer.mul), (1, 0));
    }
}

//! The floating-point types ylm computes in: exactly `f32` and `f64`.

use num_traits::Float;
use std::fmt::Debug;

/// A real scalar that ylm supports (`f32` or `f64`).
pub trait Real: Float + Debug + Send + Sync + Default + 'static {
    /// Machine epsilon.
    const EPS: f64;
    /// Values whose magnitude is below this are flushed to zero in the
    /// `(x + i y)^m` recurrence so that no subnormal arithmetic happens.
    /// The error this causes is below `FLUSH * max|Q̄|` and is documented in
    /// `sh.rs` (it is far below the rounding error of the result).
    const FLUSH: Self;
    /// Largest `l_max` evaluated natively in this type with the unscaled polynomial
    /// recurrence. Above it, f32 computes in f64 and rounds the result; f64 switches to
    /// the scaled recurrence (see `legendre.rs`, "Stable range").
    const NATIVE_MAX: usize;
    fn of(v: f64) -> Self;
    fn f64(self) -> f64;
}

impl Real for f64 {
    const EPS: f64 = f64::EPSILON;
    const FLUSH: f64 = 1e-290;
    const NATIVE_MAX: usize = 1024;
    #[inline(always)]
    fn of(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn f64(self) -> f64 {
        self
    }
}

impl Real for f32 {
    const EPS: f64 = f32::EPSILON as f64;
    const FLUSH: f32 = 1e-30;
    const NATIVE_MAX: usize = 16;
    #[inline(always)]
    fn of(v: f64) -> Self {
        v as f32
    }
    #[inline(always)]
    fn f64(self) -> f64 {
        self as f64
    }
}

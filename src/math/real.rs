//! The scalar type the math is generic over: `f32` (the device's precision) and `f64` (the
//! reference precision).

use core::fmt::{Debug, Display};

/// A floating-point scalar the ASG math runs in: implemented for `f32` and `f64`.
pub trait Real:
    num_traits::Float + num_traits::FloatConst + Debug + Display + Default + Send + Sync + 'static
{
    /// Machine epsilon of the type, as `f64`.
    const EPSILON_F64: f64;
    /// Converts an `f64` constant into this type (rounding to nearest).
    fn of(x: f64) -> Self;
    /// Widens (or keeps) this value as `f64`.
    fn f64(self) -> f64;
}

impl Real for f32 {
    const EPSILON_F64: f64 = f32::EPSILON as f64;
    #[inline]
    fn of(x: f64) -> Self {
        x as f32
    }
    #[inline]
    fn f64(self) -> f64 {
        self as f64
    }
}

impl Real for f64 {
    const EPSILON_F64: f64 = f64::EPSILON;
    #[inline]
    fn of(x: f64) -> Self {
        x
    }
    #[inline]
    fn f64(self) -> f64 {
        self
    }
}

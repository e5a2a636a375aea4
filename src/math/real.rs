//! The scalar and vector types the math is generic over: `f32` (the device's precision) and `f64`
//! (the reference precision), and a small 3-vector over either.

use core::fmt::{Debug, Display};
use core::ops::{Add, Mul, Neg, Sub};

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

/// A 3-vector over a [`Real`] scalar. Converts to and from `glam::Vec3` / `glam::DVec3` and arrays.
/// `repr(C)`: a slice of them is the components `x, y, z, x, …` (what `asg::bulk` reads as such).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct Vec3<T> {
    /// First component.
    pub x: T,
    /// Second component.
    pub y: T,
    /// Third component.
    pub z: T,
}

impl<T: Real> Vec3<T> {
    /// A vector from its three components.
    #[inline]
    pub const fn new(x: T, y: T, z: T) -> Self {
        Self { x, y, z }
    }
    /// The vector from an array `[x, y, z]`.
    #[inline]
    pub fn from_array(a: [T; 3]) -> Self {
        Self::new(a[0], a[1], a[2])
    }
    /// The components as an array `[x, y, z]`.
    #[inline]
    pub fn to_array(self) -> [T; 3] {
        [self.x, self.y, self.z]
    }
    /// Dot product.
    #[inline]
    pub fn dot(self, o: Self) -> T {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    /// Cross product `self × o`.
    #[inline]
    pub fn cross(self, o: Self) -> Self {
        Self::new(
            self.y * o.z - self.z * o.y,
            self.z * o.x - self.x * o.z,
            self.x * o.y - self.y * o.x,
        )
    }
    /// Squared Euclidean length.
    #[inline]
    pub fn length_squared(self) -> T {
        self.dot(self)
    }
    /// Euclidean length.
    #[inline]
    pub fn length(self) -> T {
        self.length_squared().sqrt()
    }
    /// The vector scaled to unit length (NaN components for the zero vector; callers check).
    #[inline]
    pub fn normalize(self) -> Self {
        self * (T::one() / self.length())
    }
    /// True when every component is finite.
    #[inline]
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.z.is_finite()
    }
    /// Converts the components to another [`Real`] type.
    #[inline]
    pub fn cast<U: Real>(self) -> Vec3<U> {
        Vec3::new(
            U::of(self.x.f64()),
            U::of(self.y.f64()),
            U::of(self.z.f64()),
        )
    }
}

impl<T: Real> Add for Vec3<T> {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}
impl<T: Real> Sub for Vec3<T> {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}
impl<T: Real> Neg for Vec3<T> {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        Self::new(-self.x, -self.y, -self.z)
    }
}
impl<T: Real> Mul<T> for Vec3<T> {
    type Output = Self;
    #[inline]
    fn mul(self, s: T) -> Self {
        Self::new(self.x * s, self.y * s, self.z * s)
    }
}

/// Conversions both ways between `Vec3<$t>` and glam's vector of the same precision.
macro_rules! glam_conversions {
    ($t:ty, $glam:ty) => {
        impl From<$glam> for Vec3<$t> {
            fn from(v: $glam) -> Self {
                Self::new(v.x, v.y, v.z)
            }
        }
        impl From<Vec3<$t>> for $glam {
            fn from(v: Vec3<$t>) -> Self {
                <$glam>::new(v.x, v.y, v.z)
            }
        }
    };
}
glam_conversions!(f32, glam::Vec3);
glam_conversions!(f64, glam::DVec3);
impl<T: Real> From<[T; 3]> for Vec3<T> {
    fn from(a: [T; 3]) -> Self {
        Self::from_array(a)
    }
}

//! A small 3-vector over either [`Real`]. The crate keeps its own type rather than glam's because
//! the math is generic over the scalar (glam has one type per precision); it converts to and from
//! `glam::Vec3` / `glam::DVec3` for hosts that use glam.

use core::ops::{Add, Mul, Neg, Sub};

use super::real::Real;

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

/// The golden angle `π (3 − √5)` in radians: the azimuth step of the spherical Fibonacci
/// lattice ([`fibonacci_direction`]).
pub const GOLDEN_ANGLE: f64 = 2.399_963_229_728_653;

/// Direction `k` of the `n` of the spherical Fibonacci lattice, `n` points spread evenly over
/// the sphere: height `z = 1 − (2k + 1)/n`, azimuth `k ·` [`GOLDEN_ANGLE`].
///
/// ```
/// use asg::math::vec3::fibonacci_direction;
/// let d = fibonacci_direction(0, 4);
/// assert!((d.z - 0.75).abs() < 1e-15 && (d.length() - 1.0).abs() < 1e-15);
/// ```
pub fn fibonacci_direction(k: usize, n: usize) -> Vec3<f64> {
    let z = 1.0 - (2 * k + 1) as f64 / n as f64;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = GOLDEN_ANGLE * k as f64;
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn golden_angle_is_pi_times_three_minus_root_five() {
        let exact = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        assert!((GOLDEN_ANGLE - exact).abs() <= 2.0 * f64::EPSILON * exact);
        // Consecutive lattice points step by the golden angle in azimuth.
        let (a, b) = (fibonacci_direction(3, 50), fibonacci_direction(4, 50));
        let step = (b.y.atan2(b.x) - a.y.atan2(a.x)).rem_euclid(std::f64::consts::TAU);
        assert!((step - GOLDEN_ANGLE).abs() < 1e-12, "{step}");
    }
}

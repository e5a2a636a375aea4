//! Orthonormal frames `[x, y, z]`: `z` is a lobe's axis, `x` and `y` its tangent axes
//! (docs/math.md §1.1).

use super::real::Real;
use super::vec3::Vec3;
use crate::error::{Error, Result};

/// How far from unit length and from orthogonal an input frame or direction may be
/// (absolute, on lengths and on dot products). Accepted inputs are re-orthonormalised.
pub const FRAME_TOLERANCE: f64 = 1e-4;

/// An orthonormal frame. `x × y` is `+z` (right-handed) or `−z` (left-handed); both are accepted,
/// and evaluation does not care, but operators that build a frame build right-handed ones.
///
/// ```
/// use asg::{Frame, Vec3};
///
/// // A right-handed frame around an axis (tangents chosen branch-free).
/// let z = Vec3::new(0.0, 0.6, 0.8);
/// let f = Frame::from_axis(z)?;
/// assert!((f.x().cross(f.y()) - f.z()).length() < 1e-15);
/// assert_eq!(f.handedness(), 1.0);
/// let local = f.to_local(z);
/// assert!((local - Vec3::new(0.0, 0.0, 1.0)).length() < 1e-15);
///
/// // Three axes are validated: unit length and mutually orthogonal within 1e-4.
/// let skew = Frame::new(
///     Vec3::new(1.0, 0.0, 0.0),
///     Vec3::new(0.6, 0.8, 0.0),
///     Vec3::new(0.0, 0.0, 1.0),
/// );
/// assert!(skew.unwrap_err().to_string().contains("orthogonal"));
/// # Ok::<(), asg::Error>(())
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)] // the axes x, y, z in this order (read as such by `asg::bulk`)
pub struct Frame<T> {
    x: Vec3<T>,
    y: Vec3<T>,
    z: Vec3<T>,
}

/// Checks that `v` is finite and of unit length within [`FRAME_TOLERANCE`].
pub fn unit<T: Real>(what: &'static str, v: Vec3<T>) -> Result<Vec3<T>> {
    if !v.is_finite() {
        return Err(Error::invalid(what, format!("{v:?} is not finite")));
    }
    let len = v.length().f64();
    if (len - 1.0).abs() > FRAME_TOLERANCE {
        return Err(Error::invalid(
            what,
            format!("{v:?} has length {len}, not 1 (tolerance {FRAME_TOLERANCE})"),
        ));
    }
    Ok(v.normalize())
}

impl<T: Real> Frame<T> {
    /// A frame from three axes, validated: each of unit length and the three mutually
    /// orthogonal within [`FRAME_TOLERANCE`]. The axes are then re-orthonormalised exactly
    /// (Gram–Schmidt keeping `z`, then `x`; `y` keeps its handedness).
    pub fn new(x: Vec3<T>, y: Vec3<T>, z: Vec3<T>) -> Result<Self> {
        let (x, y, z) = (
            unit("frame.x", x)?,
            unit("frame.y", y)?,
            unit("frame.z", z)?,
        );
        for (name, d) in [("x·y", x.dot(y)), ("y·z", y.dot(z)), ("z·x", z.dot(x))] {
            if d.f64().abs() > FRAME_TOLERANCE {
                return Err(Error::invalid(
                    "frame",
                    format!("axes not orthogonal: {name} = {d} (tolerance {FRAME_TOLERANCE})"),
                ));
            }
        }
        let x = (x - z * x.dot(z)).normalize();
        let yr = z.cross(x);
        let y = if yr.dot(y) >= T::zero() { yr } else { -yr };
        Ok(Self { x, y, z })
    }

    /// A right-handed frame around the unit axis `z`, with tangents from the branch-free
    /// orthonormal basis of Duff et al. 2017 ("Building an Orthonormal Basis, Revisited").
    pub fn from_axis(z: Vec3<T>) -> Result<Self> {
        let z = unit("axis", z)?;
        Ok(Self::from_unit_axis(z))
    }

    /// As [`Frame::from_axis`] for an axis already known to be unit length (not checked).
    pub fn from_unit_axis(z: Vec3<T>) -> Self {
        let one = T::one();
        let sign = one.copysign(z.z);
        let a = -one / (sign + z.z);
        let b = z.x * z.y * a;
        let x = Vec3::new(one + sign * z.x * z.x * a, sign * b, -sign * z.x);
        let y = Vec3::new(b, sign + z.y * z.y * a, -z.y);
        Self { x, y, z }
    }

    /// A frame from axes already known to be orthonormal (not checked; for operators that built
    /// them so).
    pub(crate) fn from_orthonormal(x: Vec3<T>, y: Vec3<T>, z: Vec3<T>) -> Self {
        Self { x, y, z }
    }

    /// First tangent axis (bandwidth λ).
    pub fn x(&self) -> Vec3<T> {
        self.x
    }
    /// Second tangent axis (bandwidth μ).
    pub fn y(&self) -> Vec3<T> {
        self.y
    }
    /// The lobe axis.
    pub fn z(&self) -> Vec3<T> {
        self.z
    }
    /// `+1` for a right-handed frame (`x × y = z`), `−1` for a left-handed one.
    pub fn handedness(&self) -> T {
        T::one().copysign(self.x.cross(self.y).dot(self.z))
    }
    /// The frame `[y, −x, z]`: the same handedness, tangents rotated by 90° (used to swap λ and μ,
    /// docs/math.md §1.1).
    pub fn swapped(&self) -> Self {
        Self {
            x: self.y,
            y: -self.x,
            z: self.z,
        }
    }
    /// Coordinates of `v` in this frame: `(v·x, v·y, v·z)`.
    pub fn to_local(&self, v: Vec3<T>) -> Vec3<T> {
        Vec3::new(v.dot(self.x), v.dot(self.y), v.dot(self.z))
    }
    /// The world vector with local coordinates `l`.
    pub fn from_local(&self, l: Vec3<T>) -> Vec3<T> {
        self.x * l.x + self.y * l.y + self.z * l.z
    }
    /// The frame in another precision (re-orthonormalised there).
    pub fn cast<U: Real>(&self) -> Frame<U> {
        let (x, y, z) = (self.x.cast::<U>(), self.y.cast::<U>(), self.z.cast::<U>());
        let z = z.normalize();
        let x = (x - z * x.dot(z)).normalize();
        let yr = z.cross(x);
        let y = if yr.dot(y) >= U::zero() { yr } else { -yr };
        Frame { x, y, z }
    }
}

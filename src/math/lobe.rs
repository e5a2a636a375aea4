//! The two lobe types and their evaluation: the ASG of paper Eq. 1 / docs/math.md §1.1 and the SG
//! (von Mises–Fisher) of the supplemental §1, with the mappings between them (docs/math.md §1.2).
//!
//! Amplitudes are kept as natural logarithms, so amplitudes from `1e-30` to `1e30` (and the
//! `e^{−e3}` factors of products) neither overflow nor underflow in `f32`; a zero amplitude is
//! `log c = −∞` (the zero lobe, what a product of disjoint lobes gives).

use super::frame::{unit, Frame};
use super::real::Real;
use super::vec3::Vec3;
use crate::error::{Error, Result};

/// An anisotropic spherical Gaussian
/// `G(v) = c · max(v·z, 0) · exp(−λ (v·x)² − μ (v·y)²)` (paper Eq. 1, docs/math.md §1.1),
/// with `λ, μ ≥ 0` and `c ≥ 0` stored as `log c`.
///
/// ```
/// use asg::{Asg, Frame, Vec3};
///
/// // Around +z, narrow along x (λ = 40), broader along y (μ = 10), peak value 2.
/// let frame: Frame<f64> = Frame::new(
///     Vec3::new(1.0, 0.0, 0.0),
///     Vec3::new(0.0, 1.0, 0.0),
///     Vec3::new(0.0, 0.0, 1.0),
/// )?;
/// let g = Asg::new(frame, 40.0, 10.0, 2.0)?;
/// assert!((g.eval(Vec3::new(0.0, 0.0, 1.0)) - 2.0).abs() < 1e-15); // the peak, c
///
/// // 0.1 rad towards x: c · cos θ · exp(−λ sin²θ).
/// let t = 0.1f64;
/// let v = Vec3::new(t.sin(), 0.0, t.cos());
/// let expected = 2.0 * t.cos() * (-40.0 * t.sin().powi(2)).exp();
/// assert!((g.eval(v) / expected - 1.0).abs() < 1e-14);
/// // Behind the lobe (v·z ≤ 0) it is exactly zero.
/// assert_eq!(g.eval(Vec3::new(0.0, 0.6, -0.8)), 0.0);
///
/// // Bad input is a typed error that says what and why, never a NaN later.
/// let e = Asg::new(frame, -1.0, 10.0, 2.0).unwrap_err();
/// assert!(e.to_string().contains("lambda"));
/// # Ok::<(), asg::Error>(())
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)] // frame, λ, μ, log c in this order (read as such by `asg::bulk`)
pub struct Asg<T> {
    frame: Frame<T>,
    lambda: T,
    mu: T,
    log_c: T,
}

/// A spherical Gaussian in the supplemental's convention `G(v) = c · exp(2ν (v·p − 1))`
/// (supplemental §1; the usual graphics sharpness is `s = 2ν`).
///
/// ```
/// use asg::math::lobe::sg_to_asg;
/// use asg::{Sg, Vec3};
///
/// let sg = Sg::new(Vec3::new(0.0, 0.0, 1.0), 10.0, 1.0)?;
/// // c · exp(2ν (v·p − 1)): at 60° from the axis, e^{−ν}.
/// let v = Vec3::new(0.75f64.sqrt(), 0.0, 0.5);
/// assert!((sg.eval(v) / (-10.0f64).exp() - 1.0).abs() < 1e-12);
///
/// // The supplemental's ASG with equal bandwidths [ν, ν] is close: the largest difference over
/// // θ is 1.2e-2 at ν = 10 (docs/math.md §1.2).
/// let a = sg_to_asg(&sg);
/// assert_eq!((a.lambda(), a.mu()), (10.0, 10.0));
/// let worst = (0..=2000)
///     .map(|k| {
///         let t = std::f64::consts::PI * k as f64 / 2000.0;
///         let v = Vec3::new(t.sin(), 0.0, t.cos());
///         (sg.eval(v) - a.eval(v)).abs()
///     })
///     .fold(0.0, f64::max);
/// assert!(worst > 1.1e-2 && worst < 1.3e-2, "{worst}");
/// # Ok::<(), asg::Error>(())
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sg<T> {
    axis: Vec3<T>,
    nu: T,
    log_c: T,
}

/// The largest bandwidth a constructor accepts in precision `T`: `√MAX / 4` (4.6e18 in `f32`,
/// 3.4e153 in `f64`), so that the squares and sums of bandwidths that the operators form (the
/// product's quadratic form and its Jacobi eigen-solve square matrix entries) stay finite.
/// Without it, a bandwidth near the type's maximum (which the math fuzzer found: λ = `f64::MAX`)
/// gave the paper product an infinite bandwidth. A product may hand out lobes beyond it (it adds
/// bandwidths); those stay finite, since the ceiling leaves that much headroom. The warp, which
/// scales them by up to 2.5e7 at grazing views, refuses a lobe beyond it (`math::warp`'s check).
pub fn max_bandwidth<T: Real>() -> T {
    T::max_value().sqrt() * T::of(0.25)
}

/// `x` where it is finite and `≥ 0`; else the typed error naming `what`, `x` and `kind`
/// (e.g. "a bandwidth").
pub(crate) fn finite_non_negative<T: Real>(what: &'static str, x: T, kind: &str) -> Result<T> {
    if !x.is_finite() || x < T::zero() {
        return Err(Error::invalid(
            what,
            format!("{x} ({kind} must be finite and >= 0)"),
        ));
    }
    Ok(x)
}

fn bandwidth<T: Real>(what: &'static str, b: T) -> Result<T> {
    let b = finite_non_negative(what, b, "a bandwidth")?;
    let max = max_bandwidth::<T>();
    if b > max {
        return Err(Error::invalid(
            what,
            format!(
                "{b} (a bandwidth must be <= {:e} in this precision, math::lobe::max_bandwidth)",
                max.to_f64().unwrap_or(f64::MAX)
            ),
        ));
    }
    Ok(b)
}

/// Validates an amplitude `c ≥ 0` and returns `log c` (`−∞` for zero).
pub fn log_amplitude<T: Real>(c: T) -> Result<T> {
    if !c.is_finite() || c < T::zero() {
        return Err(Error::invalid(
            "amplitude",
            format!("{c} (an amplitude must be finite and >= 0)"),
        ));
    }
    Ok(c.ln())
}

fn check_log_c<T: Real>(log_c: T) -> Result<T> {
    if log_c.is_nan() || log_c == T::infinity() {
        return Err(Error::invalid(
            "log amplitude",
            format!("{log_c} (must be finite or -inf)"),
        ));
    }
    Ok(log_c)
}

impl<T: Real> Asg<T> {
    /// An ASG with amplitude `c`, validated: bandwidths `0 ≤ λ, μ ≤` [`max_bandwidth`] and `c ≥ 0`.
    pub fn new(frame: Frame<T>, lambda: T, mu: T, c: T) -> Result<Self> {
        Self::with_log_amplitude(frame, lambda, mu, log_amplitude(c)?)
    }

    /// An ASG given `log c` (finite, or `−∞` for the zero lobe).
    pub fn with_log_amplitude(frame: Frame<T>, lambda: T, mu: T, log_c: T) -> Result<Self> {
        Ok(Self {
            frame,
            lambda: bandwidth("lambda", lambda)?,
            mu: bandwidth("mu", mu)?,
            log_c: check_log_c(log_c)?,
        })
    }

    /// Builds from parts an operator has already made valid. Bandwidths are clamped at 0 and a NaN
    /// amplitude (only possible from a bug) turns into the zero lobe, so an operator can never
    /// hand out an invalid lobe.
    pub(crate) fn from_parts(frame: Frame<T>, lambda: T, mu: T, log_c: T) -> Self {
        let log_c = if log_c.is_nan() {
            T::neg_infinity()
        } else {
            log_c
        };
        Self {
            frame,
            lambda: lambda.max(T::zero()),
            mu: mu.max(T::zero()),
            log_c,
        }
    }

    /// The zero lobe around `frame` (`c = 0`).
    pub fn zero(frame: Frame<T>) -> Self {
        Self::from_parts(frame, T::zero(), T::zero(), T::neg_infinity())
    }

    /// The lobe's frame `[x, y, z]`.
    pub fn frame(&self) -> &Frame<T> {
        &self.frame
    }
    /// Bandwidth λ along `x`.
    pub fn lambda(&self) -> T {
        self.lambda
    }
    /// Bandwidth μ along `y`.
    pub fn mu(&self) -> T {
        self.mu
    }
    /// `log c`, the natural log of the amplitude (`−∞` for the zero lobe).
    pub fn log_c(&self) -> T {
        self.log_c
    }
    /// The amplitude `c` (may overflow to `+∞` in `f32` for `log c > 88.7`; use [`Asg::log_c`]).
    pub fn c(&self) -> T {
        self.log_c.exp()
    }
    /// True for the zero lobe.
    pub fn is_zero(&self) -> bool {
        self.log_c == T::neg_infinity()
    }

    /// The same function with `λ ≥ μ`, by the handedness-preserving swap
    /// `G(v; [x,y,z], [λ,μ]) = G(v; [y,−x,z], [μ,λ])` (docs/math.md §1.1, 8.10).
    pub fn sorted(&self) -> Self {
        if self.lambda >= self.mu {
            *self
        } else {
            Self {
                frame: self.frame.swapped(),
                lambda: self.mu,
                mu: self.lambda,
                log_c: self.log_c,
            }
        }
    }

    /// The lobe in another precision.
    pub fn cast<U: Real>(&self) -> Asg<U> {
        Asg::from_parts(
            self.frame.cast(),
            U::of(self.lambda.f64()),
            U::of(self.mu.f64()),
            U::of(self.log_c.f64()),
        )
    }

    /// `G(v)` for a unit direction `v` (paper Eq. 1) in the stable form of docs/math.md §8.4–8.5:
    /// one `exp` of `log c − λ (v·x)² − μ (v·y)²` (which underflows safely to 0 for huge
    /// bandwidths), times the smooth term `max(v·z, 0)`; never `sin²θ = 1 − (v·z)²`. Where
    /// `G(v)` itself is beyond the precision's range (in `f32`, `ln G(v) > 88.7`: an amplitude
    /// that only the log form holds) the value is `+∞`, the correctly rounded answer; use
    /// [`Asg::log_eval`] there.
    pub fn eval(&self, v: Vec3<T>) -> T {
        asg_eval(self, v)
    }

    /// `ln G(v)` (`−∞` where `G(v) = 0`), for lobes whose values leave the `f32` range.
    pub fn log_eval(&self, v: Vec3<T>) -> T {
        let l = self.frame.to_local(v);
        let s = l.z.max(T::zero());
        self.log_c - self.lambda * l.x * l.x - self.mu * l.y * l.y + s.ln()
    }
}

/// `G(v)` of an ASG (paper Eq. 1; see [`Asg::eval`]). GLSL twin: `asg_eval` in `glsl/asg.glsl`.
pub fn asg_eval<T: Real>(g: &Asg<T>, v: Vec3<T>) -> T {
    let l = g.frame.to_local(v);
    let smooth = l.z.max(T::zero());
    if smooth == T::zero() {
        return T::zero();
    }
    let e = g.log_c - g.lambda * l.x * l.x - g.mu * l.y * l.y;
    let value = e.exp() * smooth;
    if value.is_infinite() {
        // exp(e) alone overflowed (log c at the edge of the range, e.g. 88.72 in f32): the value
        // may still be finite, so the smooth term goes into the exponent (docs/math.md §8.4).
        (e + smooth.ln()).exp()
    } else {
        value
    }
}

impl<T: Real> Sg<T> {
    /// An SG `c · exp(2ν (v·p − 1))`, validated: unit axis, `0 ≤ ν ≤` [`max_bandwidth`], `c ≥ 0`.
    pub fn new(axis: Vec3<T>, nu: T, c: T) -> Result<Self> {
        Self::with_log_amplitude(axis, nu, log_amplitude(c)?)
    }
    /// An SG given `log c`.
    pub fn with_log_amplitude(axis: Vec3<T>, nu: T, log_c: T) -> Result<Self> {
        Ok(Self {
            axis: unit("sg.p", axis)?,
            nu: bandwidth("nu", nu)?,
            log_c: check_log_c(log_c)?,
        })
    }
    /// The lobe axis `p`.
    pub fn axis(&self) -> Vec3<T> {
        self.axis
    }
    /// Bandwidth ν (sharpness `2ν`).
    pub fn nu(&self) -> T {
        self.nu
    }
    /// `log c`.
    pub fn log_c(&self) -> T {
        self.log_c
    }
    /// The amplitude `c`.
    pub fn c(&self) -> T {
        self.log_c.exp()
    }
    /// The SG in another precision.
    pub fn cast<U: Real>(&self) -> Sg<U> {
        Sg {
            axis: self.axis.cast::<U>().normalize(),
            nu: U::of(self.nu.f64()),
            log_c: U::of(self.log_c.f64()),
        }
    }
    /// `c · exp(2ν (v·p − 1))` in the stable form `exp(log c − ν |v − p|²)`
    /// (docs/math.md §8.5: `2(1 − v·p) = |v − p|²`, exact to f32 rounding even at ν = 1e6).
    pub fn eval(&self, v: Vec3<T>) -> T {
        sg_eval(self, v)
    }
}

/// `c · exp(2ν (v·p − 1))` of an SG (supplemental §1; see [`Sg::eval`]). GLSL twin: `sg_eval`.
pub fn sg_eval<T: Real>(g: &Sg<T>, v: Vec3<T>) -> T {
    (g.log_c - g.nu * (v - g.axis).length_squared()).exp()
}

/// The supplemental §1 approximation of an SG by an ASG with equal bandwidths:
/// `G_iso(v; p, ν) ≈ G(v; [x, y, p], [ν, ν], c)` (docs/math.md §1.2), tangents from
/// [`Frame::from_unit_axis`].
pub fn sg_to_asg<T: Real>(sg: &Sg<T>) -> Asg<T> {
    Asg::from_parts(Frame::from_unit_axis(sg.axis), sg.nu, sg.nu, sg.log_c)
}

/// The isotropic fallback of an ASG: the SG with the same axis, amplitude and large-bandwidth
/// integral, `ν = √(λμ)` (sharpness `2√(λμ)`, docs/math.md §1.2).
pub fn asg_to_sg<T: Real>(asg: &Asg<T>) -> Sg<T> {
    Sg {
        axis: asg.frame.z(),
        nu: (asg.lambda * asg.mu).sqrt(),
        log_c: asg.log_c,
    }
}

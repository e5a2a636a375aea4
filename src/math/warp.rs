//! The spherical warp of an NDF lobe from half-vector space to incident-light space
//! (paper Eq. 25; supplemental §6 Eq. 9–11; docs/math.md §6.2).
//!
//! For a view `o` the exact warped NDF is `W(i) = D(h(i))`, `h(i) = normalize(i + o)`; the warp
//! approximates it, for one ASG lobe `D`, by the ASG centred on the mirror direction
//! `z_i = 2(o·z_h) z_h − o` whose quadratic form matches `W`'s exponent at `z_i` (Eq. 9–11).
//!
//! **What the lobe is.** `Ŵ(i) ≈ D(h(i))`: the NDF's *value* at the half vector of `i`, with the
//! NDF's amplitude unchanged. It is not a density over `i`; the Jacobian `dh/di = 1/(4 (o·h))` is
//! **not** applied (its frozen value is [`warp_jacobian`]). Which shading formula needs it:
//! - a microfacet BRDF `D F G / (4 (n·i)(n·o))` (Beckmann, GGX) evaluates `D` at `h(i)`:
//!   `∫ L f (n·i) di ≈ [F G / (4 (n·o))] ∫ L Ŵ di` — use `Ŵ` as is, no Jacobian;
//! - Ashikhmin–Shirley's `D F / (4 (h·i) max(n·i, n·o))`: its `1/(4 (h·i))` *is* the Jacobian
//!   (`h·i = h·o`); the shading code applies it, frozen at the lobe centre as [`warp_jacobian`];
//! - to use the lobe as the density of reflected directions (sampling, energy), multiply by
//!   [`warp_jacobian`]: then `∫ Ŵ · warp_jacobian di ≈ ∫ D dh`, since `∫ Ŵ ≈ 4 (o·z_h) ∫ D`.
//!
//! **Views.** Back-facing microfacets (`o·z_h ≤ 0`: the lobe's axis faces away from the viewer,
//! no reflection through it reaches `o`) give the zero lobe. Near grazing, `A ∝ 1/(o·z_h)²` and
//! `B ∝ 1/(o·z_h)` blow up (the lobe degenerates to a line, its integral `∝ o·z_h → 0`); `o·z_h` is
//! clamped at [`GRAZING_EPSILON`] in Eq. 9–10 (docs/math.md §8.7). At normal view (`o ≈ z_h`) the
//! incidence plane is undefined and `x' = x_h` is used (8.6): the Jacobian is isotropic there.
//!
//! ```
//! use asg::math::warp::{warp, warp_jacobian, WarpMethod};
//! use asg::{reference, Asg, Frame, Vec3};
//!
//! let ndf = Asg::new(Frame::from_axis(Vec3::new(0.0, 0.0, 1.0))?, 1e4, 2e3, 1.0)?;
//! let t = 40f64.to_radians();
//! let o = Vec3::new(t.sin(), 0.0, t.cos());
//! let w = warp(&ndf, o, WarpMethod::Full)?;
//! // Centred on the mirror direction of o, the NDF's amplitude unchanged.
//! assert!((w.frame().z() - Vec3::new(-t.sin(), 0.0, t.cos())).length() < 1e-12);
//! assert_eq!(w.log_c(), ndf.log_c());
//! // With the Jacobian 1/(4 o·z_h) the warped lobe keeps the NDF's integral
//! // (docs/math.md §6.2; both integrals by sphere quadrature).
//! let ratio = reference::integral(&w).value * warp_jacobian(&ndf, o)?
//!     / reference::integral(&ndf).value;
//! assert!((ratio - 1.0).abs() < 1e-6, "{ratio}");
//! // A back-facing microfacet lobe reflects nothing towards o.
//! assert!(warp(&ndf, Vec3::new(0.0, 0.0, -1.0), WarpMethod::Full)?.is_zero());
//! # Ok::<(), asg::Error>(())
//! ```

use super::frame::{unit, Frame};
use super::lobe::{max_bandwidth, Asg};
use super::product::sym2_eigen;
use super::real::Real;
use super::vec3::Vec3;
use crate::error::{Error, Result};

/// How to warp.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum WarpMethod {
    /// The full quadratic form, supplemental Eq. 9–11 (the default).
    Full,
    /// Eq. 10 (the cross term `B`) dropped: what isotropic-only code does. Exact when the NDF's
    /// axes are aligned with the incidence plane (or the NDF is isotropic), 0.5–0.84 relative L2
    /// error once they are rotated against it (docs/math.md §6.2).
    NoCross,
}

impl WarpMethod {
    /// Both methods, the default first.
    pub const ALL: [WarpMethod; 2] = [WarpMethod::Full, WarpMethod::NoCross];
    /// The method's name in `asg eval` requests.
    pub fn name(self) -> &'static str {
        match self {
            WarpMethod::Full => "full",
            WarpMethod::NoCross => "no-cross",
        }
    }
    /// The method with the given name (see [`WarpMethod::name`]).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// The smallest `o·z_h` used in Eq. 9–10 (docs/math.md §8.7). Between `0` and this the lobe
/// keeps the bandwidths of `o·z_h = ε`: across the incidence plane it is then `ε/(o·z_h)` times
/// wider than the exact warp, its integral `∝ ε` instead of `∝ o·z_h` — an error confined to
/// views within 1e-4 rad of the microfacet's horizon. In exchange, bandwidths stay below
/// `λ/(4ε²) = 2.5e7 λ` (2.5e13 for λ = 1e6), whose squares downstream operators can still form
/// in `f32`.
pub const GRAZING_EPSILON: f64 = 1e-4;

/// Below this `|z_h × o|` the view is taken as normal and `x' = x_h` (docs/math.md §8.6). There
/// `o·z_h = 1 − O(1e-12)`: Eq. 9–11 are rotation invariant to that order, so any tangent serves.
pub const NORMAL_VIEW_EPSILON: f64 = 1e-6;

/// `o·z_h` of a view and an NDF lobe, after checking that `o` is a unit vector.
fn facing<T: Real>(ndf: &Asg<T>, o: Vec3<T>) -> Result<(Vec3<T>, T)> {
    let o = unit("view direction o", o)?;
    Ok((o, o.dot(ndf.frame().z())))
}

/// The NDF lobe `ndf = G(h; [x_h, y_h, z_h], [λ, μ], c)` warped to incident-light space for the
/// unit view `o` (pointing away from the surface): paper Eq. 25 with the supplemental's Eq. 9–11
/// (docs/math.md §6.2).
///
/// `z_i = 2(o·z_h) z_h − o`, `x' = normalize(z_h × o)` (`x_h` at normal view, below
/// [`NORMAL_VIEW_EPSILON`]), `y'_i = z_i × x'`, `a = x_h·x'`, `b = ŷ_h·x'` with
/// `ŷ_h = z_h × x_h` (the right-handed `y_h`: `b` flips for a left-handed NDF frame, whose lobe is
/// the same function), then with `d = max(o·z_h, ε)` ([`GRAZING_EPSILON`])
/// `A = (λa² + μb²)/(4d²)` (Eq. 9), `B = (μ − λ)ab/(4d)` (Eq. 10; `0` for
/// [`WarpMethod::NoCross`]), `C = (μa² + λb²)/4` (Eq. 11), the coefficients of the warped exponent
/// `Aα² + 2Bαβ + Cβ²` at `i = z_i + αx' + βy'_i`. The new bandwidths and axes are the
/// eigen-decomposition of `[[A, B], [B, C]]` ([`sym2_eigen`]; `λ_i ≥ μ_i`, right-handed frame).
/// The amplitude is unchanged and the Jacobian is not applied (module docs, [`warp_jacobian`]).
///
/// Back-facing (`o·z_h ≤ 0`): the zero lobe. Errors when `o` is not a finite unit vector, and
/// [`Error::Invariant`] for a lobe that would break the warped lobe's limits (non-finite, a
/// bandwidth above [`max_bandwidth`], an energy off the form's by more than
/// [`WARP_ENERGY_FACTOR`]: `check_warped`). GLSL twin: `warp` (which does not check).
pub fn warp<T: Real>(ndf: &Asg<T>, o: Vec3<T>, method: WarpMethod) -> Result<Asg<T>> {
    let (o, oz) = facing(ndf, o)?;
    let f = ndf.frame();
    let (xh, zh) = (f.x(), f.z());
    let zi = (zh * (T::of(2.0) * oz) - o).normalize();
    // `oz` is finite: `o` was checked and the frame is orthonormal.
    if oz <= T::zero() || ndf.is_zero() {
        return Ok(Asg::zero(Frame::from_unit_axis(zi)));
    }
    let yh = zh.cross(xh);
    let c = zh.cross(o);
    let xp = if c.length() < T::of(NORMAL_VIEW_EPSILON) {
        xh
    } else {
        c
    };
    // Orthogonal to z_i exactly (z_h × o already is, up to rounding; x_h only at normal view).
    let xp = (xp - zi * xp.dot(zi)).normalize();
    let yp = zi.cross(xp);
    let (a, b) = (xh.dot(xp), yh.dot(xp));
    let (l, m) = (ndf.lambda(), ndf.mu());
    let d = oz.max(T::of(GRAZING_EPSILON));
    let four = T::of(4.0);
    let big_a = (l * a * a + m * b * b) / (four * d * d);
    let big_b = match method {
        WarpMethod::Full => (m - l) * a * b / (four * d),
        WarpMethod::NoCross => T::zero(),
    };
    let big_c = (m * a * a + l * b * b) / four;
    let (e1, e2, psi) = sym2_eigen(big_a, big_b, big_c);
    // The determinant of the form, in closed form (`a² + b² = 1` but at normal view).
    let det = match method {
        WarpMethod::Full => {
            let s = a * a + b * b;
            l * m * s * s / (T::of(16.0) * d * d)
        }
        WarpMethod::NoCross => big_a * big_c,
    };
    check_warped(ndf, o, e1, e2, det)?;
    let (s, co) = psi.sin_cos();
    let xi = xp * co + yp * s;
    let yi = zi.cross(xi);
    Ok(Asg::from_parts(
        Frame::from_orthonormal(xi, yi, zi),
        e1,
        e2,
        ndf.log_c(),
    ))
}

/// The warped lobe's energy, by its Laplace estimate `π c / √(λ_i μ_i)`, is within this factor
/// of the one its quadratic form (Eq. 9–11, docs/math.md §6.2) gives, `π c / √det` with `det = AC − B²` in closed
/// form: `λμ/(16 d²)` for [`WarpMethod::Full`] (so that, with [`warp_jacobian`], the lobe keeps
/// the NDF's Laplace energy) and `AC` for [`WarpMethod::NoCross`]. Checked where the form's
/// smaller bandwidth `det/λ_i` is at least [`WARP_ENERGY_MIN_BANDWIDTH`]. The eigen-solve keeps
/// the determinant to rounding except where it cancels: `μ_i` loses about `ε_T λ/μ` of itself
/// (`ε_T` the precision's), so in `f32` an NDF lobe with `λ/μ ≳ 1e7` rotated against the
/// incidence plane breaks it.
pub const WARP_ENERGY_FACTOR: f64 = 2.0;

/// Below this smaller bandwidth of the warped form the lobe is nearly flat across its minor axis
/// and the Laplace estimate is not its energy: [`WARP_ENERGY_FACTOR`] is not checked there.
pub const WARP_ENERGY_MIN_BANDWIDTH: f64 = 1.0;

/// The warped lobe's limits, checked on every lobe [`warp`] makes (an [`Error::Invariant`] naming
/// the NDF lobe and the view otherwise): finite bandwidths, at most
/// [`max_bandwidth`] of the precision (every lobe a constructor accepts is, so that the
/// operators downstream stay finite), and the energy within [`WARP_ENERGY_FACTOR`] of the form's.
fn check_warped<T: Real>(ndf: &Asg<T>, o: Vec3<T>, e1: T, e2: T, det: T) -> Result<()> {
    let finite = e1.is_finite() && e2.is_finite();
    let sharp = finite && e1 > max_bandwidth::<T>();
    // (Laplace energy / the form's)² = det / (λ_i μ_i), compared without a division.
    let checked = det.is_finite() && det >= e1 * T::of(WARP_ENERGY_MIN_BANDWIDTH);
    let f2 = T::of(WARP_ENERGY_FACTOR * WARP_ENERGY_FACTOR);
    let p = e1 * e2;
    let energy_off = checked && !(e2 > T::zero() && det <= f2 * p && p <= f2 * det);
    if finite && !sharp && !energy_off {
        return Ok(());
    }
    Err(warp_failure(ndf, o, e1, e2, det))
}

/// The [`Error::Invariant`] of a warped lobe that broke its limits ([`check_warped`]).
#[cold]
#[inline(never)]
fn warp_failure<T: Real>(ndf: &Asg<T>, o: Vec3<T>, e1: T, e2: T, det: T) -> Error {
    let (e1, e2, det, max) = (e1.f64(), e2.f64(), det.f64(), max_bandwidth::<T>().f64());
    let why = if !(e1.is_finite() && e2.is_finite()) {
        format!("bandwidths {e1}, {e2} overflow (not finite)")
    } else if e1 > max {
        format!("bandwidth {e1:e} above the maximum {max:e} (math::lobe::max_bandwidth)")
    } else {
        format!(
            "energy {:e} times the form's (bandwidths {e1:e}, {e2:e}; the form's determinant \
             {det:e}; limit a factor {WARP_ENERGY_FACTOR})",
            (det / e1 / e2).sqrt()
        )
    };
    Error::Invariant {
        what: "warped lobe",
        input: format!(
            "the NDF lobe lambda={}, mu={}, axis {:?} at the view o={o:?}",
            ndf.lambda(),
            ndf.mu(),
            ndf.frame().z()
        ),
        why,
    }
}

/// The Jacobian `dh/di = 1/(4 (o·h))` of the half-vector map, frozen at the lobe centre
/// `h = z_h`: `1/(4 max(o·z_h, ε))` ([`GRAZING_EPSILON`], as in [`warp`]), and `0` for a
/// back-facing lobe (`o·z_h ≤ 0`, whose warp is the zero lobe). Multiply [`warp`]'s lobe by it to
/// turn `D(h(i))` into the density of reflected directions `D(h) /(4 (o·h))`, or use it as
/// Ashikhmin–Shirley's `1/(4 (h·i))` (module docs). Errors when `o` is not a finite unit vector.
/// GLSL twin: `warp_jacobian`.
pub fn warp_jacobian<T: Real>(ndf: &Asg<T>, o: Vec3<T>) -> Result<T> {
    let (_, oz) = facing(ndf, o)?;
    if oz <= T::zero() {
        return Ok(T::zero());
    }
    Ok(T::one() / (T::of(4.0) * oz.max(T::of(GRAZING_EPSILON))))
}

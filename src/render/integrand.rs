//! The point being shaded and the exact specular integrand `L(i) f_s(i, o) (n·i)⁺` under one SG
//! light, in the point's local frame: what the per-point methods ([`super::point`]) and the
//! cubature rule ([`super::cubature`]) both evaluate (docs/math.md §6.3).

use crate::math::brdf::specular_brdf;
use crate::math::{Frame, Vec3};

use super::shade::Prepared;

/// A point to shade: its frame `[t, b, n]`, the view `o` (unit, away from the surface) and the
/// prepared material, with `o` and every light taken to local coordinates.
#[derive(Clone, Copy, Debug)]
pub struct Point<'a> {
    /// The material.
    pub mat: &'a Prepared,
    /// `o` in local coordinates `(o·t, o·b, o·n)`.
    pub o: Vec3<f64>,
}

/// The identity frame of local coordinates.
pub(crate) fn identity() -> Frame<f64> {
    super::shade::local_frame()
}

/// The specular integrand `L(i) f_s(i, o) (n·i)` at `i` (local), and `o·h`.
pub(crate) fn specular_integrand(
    pt: &Point<'_>,
    p: Vec3<f64>,
    nu: f64,
    i: Vec3<f64>,
) -> (f64, f64) {
    let m = &pt.mat.material;
    let (fs, oh) = specular_brdf(&pt.mat.model, &identity(), i, pt.o, m.shadowing);
    if fs == 0.0 {
        return (0.0, oh);
    }
    // exp(2ν(i·p − 1)) = exp(−ν|i − p|²) (docs/math.md §8.5).
    (fs * i.z * (-nu * (i - p).length_squared()).exp(), oh)
}

/// `(1 − o·h)⁵`, the Fresnel weight of `1 − F0`.
pub(crate) fn schlick_weight(oh: f64) -> f64 {
    (1.0 - oh.clamp(0.0, 1.0)).powi(5)
}

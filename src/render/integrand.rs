//! The point being shaded under one SG light, in the point's local frame, and what every
//! per-light shading method shares (docs/math.md §6.3): the exact specular integrand
//! `L(i) f_s(i, o) (n·i)⁺`, the light's terms split for Fresnel ([`LightTerms`]), the checks of
//! the view and the light, and the diffuse integral of one SG light ([`diffuse_integral`]).

use std::f64::consts::PI;

use crate::error::{Error, Result};
use crate::math::brdf::specular_brdf;
use crate::math::special::one_minus_exp_over;
use crate::math::{Frame, Vec3};

use super::material::Prepared;

/// A point to shade: its frame `[t, b, n]`, the view `o` (unit, away from the surface) and the
/// prepared material, with `o` and every light taken to local coordinates.
#[derive(Clone, Copy, Debug)]
pub struct Point<'a> {
    /// The material.
    pub mat: &'a Prepared,
    /// `o` in local coordinates `(o·t, o·b, o·n)`.
    pub o: Vec3<f64>,
}

impl Point<'_> {
    /// The diffuse integral of the unit SG light `exp(2ν(v·p − 1))` (`p` local) at the point,
    /// [`diffuse_integral`], or 0 where the material has no diffuse term.
    pub fn diffuse(&self, p: Vec3<f64>, nu: f64) -> f64 {
        if self.mat.material.diffuse.iter().any(|&d| d > 0.0) {
            diffuse_integral(p.z, nu)
        } else {
            0.0
        }
    }
}

/// The identity frame of local coordinates.
pub(crate) fn identity() -> Frame<f64> {
    super::material::local_frame()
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

/// One unit-amplitude SG light's contribution at a point, split for Fresnel: the specular part
/// is `k_s (F0·a + (1 − F0)·b)` (`a` alone without Fresnel), the diffuse part `k_d/π · diffuse`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LightTerms {
    /// `∫ L f_s (n·i)⁺ di` without Fresnel (`f_s` the BRDF without `k_s` and Fresnel).
    pub a: f64,
    /// `∫ L f_s m(o·h) (n·i)⁺ di`, `m = (1 − o·h)⁵`.
    pub b: f64,
    /// `∫ L (n·i)⁺ di`.
    pub diffuse: f64,
}

/// The view [`super::point::shade_point`] accepts: finite and non-zero ([`Error::InvalidInput`] naming the
/// "view o" otherwise). The GPU twin checks the same.
pub fn check_view(o: Vec3<f64>) -> Result<()> {
    if !o.is_finite() || o.length_squared() == 0.0 {
        return Err(Error::invalid(
            "view o",
            format!("{o:?} (finite, non-zero)"),
        ));
    }
    Ok(())
}

/// The light a per-light method accepts: a unit axis `p` (within 1e-6) and a finite `ν > 0`
/// ([`Error::InvalidInput`] naming the "SG light" otherwise). The GPU twin checks the same.
pub fn check_sg_light(p: Vec3<f64>, nu: f64) -> Result<()> {
    if !(nu.is_finite() && nu > 0.0 && p.is_finite()) || (p.length() - 1.0).abs() > 1e-6 {
        return Err(Error::invalid(
            "SG light",
            format!("axis {p:?}, nu {nu} (a unit axis and a finite nu > 0)"),
        ));
    }
    Ok(())
}

/// 8-point Gauss–Legendre nodes and weights on [0, 1].
pub(crate) fn gl8_unit() -> [(f64, f64); 8] {
    const X: [f64; 4] = [
        0.183_434_642_495_65,
        0.525_532_409_916_329,
        0.796_666_477_413_626_7,
        0.960_289_856_497_536_3,
    ];
    const W: [f64; 4] = [
        0.362_683_783_378_362,
        0.313_706_645_877_887_3,
        0.222_381_034_453_374_5,
        0.101_228_536_290_376_3,
    ];
    let mut out = [(0.0, 0.0); 8];
    for k in 0..4 {
        out[2 * k] = (0.5 - 0.5 * X[k], 0.5 * W[k]);
        out[2 * k + 1] = (0.5 + 0.5 * X[k], 0.5 * W[k]);
    }
    out
}

/// The 8-point Gauss–Legendre rule on `[0, 1]` under the cosine map `t = (1 − cos πy)/2`:
/// `(t, w·dt/dy)` (nodes crowded at both ends, where `A` has √-type behaviour at a kink:
/// `A − a ∝ ε^{3/2}`, and `√(u(2 − u))` at `γ = 90°`). GLSL twin: `ASG_DIFFUSE_GL8_T`, `_W`.
pub(crate) fn cosine_gl8() -> [(f64, f64); 8] {
    gl8_unit().map(|(y, w)| (0.5 * (1.0 - (PI * y).cos()), w * 0.5 * PI * (PI * y).sin()))
}

/// The azimuthal mean of the clamped cosine on the circle at `u = 1 − cos θ` around an axis at
/// `γ` from `n` (`cg = cos γ`, `sg = sin γ`; `a = cg cos θ`, `b = sg sin θ`): `a` for `a ≥ |b|`,
/// 0 for `a ≤ −|b|`, else `(a acos(−a/|b|) + √(b² − a²))/π` (the `A` of
/// [`diffuse_integral`]). GLSL twin: `asg_diffuse_mean`.
pub(crate) fn diffuse_mean(cg: f64, sg: f64, u: f64) -> f64 {
    let a = cg * (1.0 - u);
    let b = sg * (u * (2.0 - u)).max(0.0).sqrt();
    if a >= b {
        a
    } else if a <= -b {
        0.0
    } else {
        (a * (-a / b).clamp(-1.0, 1.0).acos() + (b * b - a * a).max(0.0).sqrt()) / PI
    }
}

/// `∫_{u0}^{u1} e^{−su} A(u) du` by one panel of [`cosine_gl8`] after taking the exponential
/// out (`t ∝ 1 − e^{−s(u − u0)}`).
pub(crate) fn diffuse_panel(cg: f64, sg: f64, s: f64, u0: f64, u1: f64) -> f64 {
    let du = u1 - u0;
    let k = one_minus_exp_over(s * du);
    let t_span = s * du * k;
    let inner: f64 = cosine_gl8()
        .iter()
        .map(|&(t, w)| w * diffuse_mean(cg, sg, (u0 - (-(t * t_span)).ln_1p() / s).min(u1)))
        .sum();
    (-s * u0).exp() * du * k * inner
}

/// `∫ exp(2ν(v·p − 1)) max(v·n, 0) dv` for a unit SG with `p·n = cos γ` (our diffuse term):
/// around `p`, with `u = 1 − cos θ`, it is `2π ∫_0^2 e^{−2νu} A(u) du` where `A` is the azimuthal
/// mean of the clamped cosine on the circle `θ` (`a = cos γ cos θ`, `b = sin γ sin θ`: `a` for
/// `a ≥ |b|`, `0` for `a ≤ −|b|`, else `(a·acos(−a/|b|) + √(b² − a²))/π`). Each of the three
/// pieces between A's kinks `θ = |π/2 − γ|`, `π − |π/2 − γ|` is cut into panels of width `1/ν`
/// (12 at most, then one for the rest), and on each the exponential is taken out by the
/// substitution `t ∝ 1 − e^{−2ν(u − u0)}` and `A` integrated by 8-point Gauss–Legendre.
/// Within 4.3e-5 of quadrature (`tests/shade_point.rs`). GLSL twin: `asg_diffuse_integral`.
pub fn diffuse_integral(cos_gamma: f64, nu: f64) -> f64 {
    let c = cos_gamma.clamp(-1.0, 1.0);
    let (sg, cg) = ((1.0 - c * c).max(0.0).sqrt(), c);
    let gamma = cg.acos();
    let s = 2.0 * nu;
    // The kinks of A: θ = |π/2 − γ| and π − |π/2 − γ| (where |a| = |b|).
    let k1 = (PI / 2.0 - gamma).abs();
    let edges = [0.0, 1.0 - k1.cos(), 1.0 - (PI - k1).cos(), 2.0];
    let mut sum = 0.0;
    for piece in edges.windows(2) {
        let (mut u, end) = (piece[0], piece[1]);
        // Panels of sΔ = 2 (the substitution's singularity stays 0.16 widths beyond each
        // panel), 12 of them, then the rest (below e^{−24} of the piece's start) in one.
        for _ in 0..12 {
            if u >= end {
                break;
            }
            let next = (u + 2.0 / s).min(end);
            sum += diffuse_panel(cg, sg, s, u, next);
            u = next;
        }
        if u < end {
            sum += diffuse_panel(cg, sg, s, u, end);
        }
    }
    2.0 * PI * sum
}

#[cfg(test)]
mod tests {
    use super::cosine_gl8;

    /// The GLSL twin's tables `ASG_DIFFUSE_GL8_T` and `_W` (glsl/shading.glsl) are
    /// [`cosine_gl8`]'s nodes and weights.
    #[test]
    fn glsl_diffuse_nodes_are_the_rust_rule() {
        let glsl = include_str!("../../glsl/shading.glsl");
        let table = |name: &str| -> Vec<f64> {
            let start = glsl.find(name).expect(name) + name.len();
            let body = &glsl[start..];
            let (open, close) = (body.find('(').unwrap(), body.find(')').unwrap());
            body[open + 1..close]
                .split(',')
                .map(|v| v.trim().parse().expect(v))
                .collect()
        };
        let (t, w) = (
            table("ASG_DIFFUSE_GL8_T[8] = float[8]"),
            table("ASG_DIFFUSE_GL8_W[8] = float[8]"),
        );
        let rule = cosine_gl8();
        assert_eq!((t.len(), w.len()), (8, 8));
        for (j, &(tr, wr)) in rule.iter().enumerate() {
            assert!(
                (t[j] - tr).abs() < 1e-15 && (w[j] - wr).abs() < 1e-15,
                "{j}"
            );
        }
    }
}

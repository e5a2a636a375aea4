//! Shading one point under SG lights, light by light (docs/math.md §6.3): the radiance leaving
//! towards `o` from a point with shading frame `[t, b, n]`,
//! `∫ L(i) f(i, o) (n·i)⁺ di` over the SG lights plus the directional lights, by one of four
//! methods ([`PointMethod`]):
//!
//! - `reference`: ground truth — the true BRDF times the true SG light, integrated over the
//!   sphere by the adaptive quadrature of [`crate::reference::sphere`] (hints only steer it);
//! - `paper`: the paper's pipeline, [`super::shade::shade_asg`] itself (the renderer's code);
//! - `tok24`: Tokuyoshi et al. 2024 for GGX (docs/math.md §6.3b), determinant corrected;
//! - `cubature` (the default): half-vector cubature of the true BRDF ([`super::cubature`]).
//!
//! Every method but `paper` splits a light's specular part by Schlick's Fresnel,
//! `F = F0 + (1 − F0) m(o·h)` with `m = (1 − o·h)⁵`, into `F0·A + (1 − F0)·B` ([`LightTerms`]), so
//! the three channels cost one integration; the diffuse part is `k_d/π · ∫ L (n·i)⁺ di`.

use std::f64::consts::PI;

use crate::error::{Error, Result};
use crate::math::brdf::smith_g1;
use crate::math::inner::laplace_sg_peak;
use crate::math::ndf::NdfModel;
use crate::math::warp::{warp, WarpMethod};
use crate::math::{Frame, Sg, Vec3};
use crate::reference;
use crate::reference::sphere::{find_peak, integrate, width_of_bandwidth, Hint, Tolerance};

use super::cubature;
pub use super::integrand::Point;
use super::integrand::{identity, schlick_weight, specular_integrand};
use super::scene::Light;
use super::sgfit::RgbSg;
use super::shade::{add_lights, shade_asg, Prepared, Rgb};

/// How [`shade_point`] integrates the SG lights.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum PointMethod {
    /// Ground truth by adaptive sphere quadrature (f64, CPU only).
    Reference,
    /// The paper's pipeline (warped ASG lobes, ASG·SG inner products, factors frozen at the lobe
    /// centre): the renderer's [`shade_asg`] with the full warp.
    Paper,
    /// Tokuyoshi et al. 2024 (docs/math.md §6.3b) with the corrected `det S`: GGX with Smith
    /// shadowing only (other models and GGX without shadowing are refused with
    /// [`Error::OutOfDomain`]: its lobe is the GGX visible-normal pdf).
    Tok24,
    /// Half-vector cubature of the true BRDF·cosine against each light ([`super::cubature`]).
    #[default]
    Cubature,
    /// The paper's warped lobes with the Laplace ASG·SG inner product
    /// ([`crate::math::inner::laplace_sg_peak`]) and the factors (Fresnel, shadowing, the BRDF
    /// denominator, the cosine) at the peak of each product of a warped lobe and the light
    /// instead of at the lobe centre; diffuse by [`diffuse_integral`].
    PaperPeak,
}

impl PointMethod {
    /// Every method, the default first.
    pub const ALL: [PointMethod; 5] = [
        PointMethod::Cubature,
        PointMethod::PaperPeak,
        PointMethod::Tok24,
        PointMethod::Paper,
        PointMethod::Reference,
    ];
    /// The method's name in `asg eval` requests.
    pub fn name(self) -> &'static str {
        match self {
            PointMethod::Reference => "reference",
            PointMethod::Paper => "paper",
            PointMethod::Tok24 => "tok24",
            PointMethod::Cubature => "cubature",
            PointMethod::PaperPeak => "paper-peak",
        }
    }
    /// The method with the given name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }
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

/// The radiance leaving towards `o` (module docs) under the SG lights `sgs` (contract convention
/// `c·exp(2ν(v·p − 1))`) and the directional `lights`, by `method`.
///
/// Errors: a zero or non-finite `o`, `tok24` on a model it does not hold, an invalid light lobe
/// ([`Error::InvalidInput`] or [`Error::OutOfDomain`]). `o` below the surface (`n·o ≤ 0`) gives
/// black (plus nothing: directional lights need `n·o > 0` too).
pub fn shade_point(
    method: PointMethod,
    frame: &Frame<f64>,
    o: Vec3<f64>,
    mat: &Prepared,
    sgs: &[RgbSg],
    lights: &[Light],
) -> Result<Rgb> {
    check_view(o)?;
    let o = o.normalize();
    if method == PointMethod::Paper {
        return Ok(shade_asg(frame, o, mat, sgs, lights, WarpMethod::Full));
    }
    let mut out = [0.0; 3];
    let local_o = frame.to_local(o);
    if local_o.z > 0.0 {
        let point = Point { mat, o: local_o };
        let m = &mat.material;
        for sg in sgs {
            let p = frame.to_local(sg.axis);
            let t = light_terms(method, &point, p, sg.nu)?;
            for k in 0..3 {
                let spec = match m.fresnel {
                    Some(f0) => f0[k] * t.a + (1.0 - f0[k]) * t.b,
                    None => t.a,
                };
                out[k] += sg.c[k] * (m.specular[k] * spec + m.diffuse[k] / PI * t.diffuse);
            }
        }
    }
    add_lights(&mut out, frame, o, mat, lights);
    Ok(out)
}

/// [`LightTerms`] of the unit SG light `exp(2ν(v·p − 1))` (`p` local, unit) at a point, by
/// `method` (not `paper`, which has no such split: it errors).
pub fn light_terms(
    method: PointMethod,
    pt: &Point<'_>,
    p: Vec3<f64>,
    nu: f64,
) -> Result<LightTerms> {
    check_sg_light(p, nu)?;
    let with_diffuse = pt.mat.material.diffuse.iter().any(|&d| d > 0.0);
    let with_b = pt.mat.material.fresnel.is_some();
    match method {
        PointMethod::Reference => Ok(reference_terms(pt, p, nu, with_b, with_diffuse)),
        PointMethod::Paper => Err(Error::invalid(
            "method",
            "paper has no per-light split (shade_point runs it whole)",
        )),
        PointMethod::Cubature | PointMethod::PaperPeak | PointMethod::Tok24 => {
            let (a, b) = match method {
                PointMethod::Cubature => cubature::specular(pt, p, nu, &cubature::Rule::default()),
                PointMethod::PaperPeak => paper_peak(pt, p, nu)?,
                _ => tok24(pt, p, nu)?,
            };
            let diffuse = if with_diffuse {
                diffuse_integral(p.z, nu)
            } else {
                0.0
            };
            Ok(LightTerms { a, b, diffuse })
        }
    }
}

/// The view [`shade_point`] accepts: finite and non-zero ([`Error::InvalidInput`] naming the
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

/// The light [`light_terms`] accepts: a unit axis `p` (within 1e-6) and a finite `ν > 0`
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

/// Ground truth: [`LightTerms`] by [`integrate`] over the sphere, steered by hints at the light,
/// at the warped NDF lobes (peak, band), at the horizon and at the integrand's own peak.
fn reference_terms(
    pt: &Point<'_>,
    p: Vec3<f64>,
    nu: f64,
    with_b: bool,
    with_diffuse: bool,
) -> LightTerms {
    let n = Vec3::new(0.0, 0.0, 1.0);
    let sg = Sg::new(p, nu, 1.0).expect("checked light");
    let mut hints = Hint::of_sg(&sg);
    hints.push(Hint::Kink { normal: n });
    let mut starts = vec![p];
    let mut frame = Frame::from_unit_axis(p);
    let mut sharpest = width_of_bandwidth(2.0 * nu);
    for lobe in pt.mat.lobes_at(&identity()) {
        if let Ok(w) = warp(&lobe, pt.o, WarpMethod::Full) {
            if w.is_zero() {
                continue;
            }
            hints.extend(Hint::of_asg(&w));
            starts.push(w.frame().z());
            let width = width_of_bandwidth(w.lambda().max(w.mu()));
            if width < sharpest {
                sharpest = width;
                frame = *w.frame();
            }
        }
    }
    let mirror = Vec3::new(-pt.o.x, -pt.o.y, pt.o.z);
    starts.push(mirror);
    let spec = |i: Vec3<f64>| specular_integrand(pt, p, nu, i);
    let log_f = |i: Vec3<f64>| spec(i).0.ln();
    if let Some(peak) = find_peak(log_f, &starts, sharpest) {
        hints.push(Hint::Point {
            axis: peak,
            width: sharpest,
        });
    }
    let tol = Tolerance {
        rel: 1e-8,
        abs: 0.0,
    };
    let a = integrate(|i| spec(i).0, &frame, &hints, tol).value;
    let b = if with_b {
        integrate(
            |i| {
                let (v, oh) = spec(i);
                v * schlick_weight(oh)
            },
            &frame,
            &hints,
            tol,
        )
        .value
    } else {
        0.0
    };
    let diffuse = if with_diffuse {
        reference::sg_clamped_cosine(&sg, n, tol).value
    } else {
        0.0
    };
    LightTerms { a, b, diffuse }
}

/// 8-point Gauss–Legendre nodes and weights on [0, 1].
fn gl8_unit() -> [(f64, f64); 8] {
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

/// `∫ exp(2ν(v·p − 1)) max(v·n, 0) dv` for a unit SG with `p·n = cos γ` (our diffuse term):
/// around `p`, with `u = 1 − cos θ`, it is `2π ∫_0^2 e^{−2νu} A(u) du` where `A` is the azimuthal
/// mean of the clamped cosine on the circle `θ` (`a = cos γ cos θ`, `b = sin γ sin θ`: `a` for
/// `a ≥ |b|`, `0` for `a ≤ −|b|`, else `(a·acos(−a/|b|) + √(b² − a²))/π`). Each of the three
/// pieces between A's kinks `θ = |π/2 − γ|`, `π − |π/2 − γ|` is cut into panels of width `1/ν`
/// (12 at most, then one for the rest), and on each the exponential is taken out by the
/// substitution `t ∝ 1 − e^{−2ν(u − u0)}` and `A` integrated by 8-point Gauss–Legendre.
/// Within 4.3e-5 of quadrature (`tests/shade_point.rs`).
pub fn diffuse_integral(cos_gamma: f64, nu: f64) -> f64 {
    let c = cos_gamma.clamp(-1.0, 1.0);
    let (sg, cg) = ((1.0 - c * c).max(0.0).sqrt(), c);
    let gamma = cg.acos();
    let s = 2.0 * nu;
    let mean = |u: f64| {
        let ct = 1.0 - u;
        let st = (u * (2.0 - u)).max(0.0).sqrt();
        let (a, b) = (cg * ct, sg * st);
        if a >= b {
            a
        } else if a <= -b {
            0.0
        } else {
            (a * (-a / b).clamp(-1.0, 1.0).acos() + (b * b - a * a).max(0.0).sqrt()) / PI
        }
    };
    // ∫_{u0}^{u1} e^{−su} A du = e^{−s u0} (T/s) ∫_0^1 A(u0 − ln(1 − tT)/s) dt, T = 1 − e^{−sΔ}.
    let panel = |u0: f64, u1: f64| {
        let t_span = -(-s * (u1 - u0)).exp_m1();
        // The cosine map t = (1 − cos πy)/2 crowds the nodes at the panel's ends, where A has
        // √-type behaviour at a kink (A − a ∝ ε^{3/2}, and √(u(2 − u)) at γ = 90°).
        let inner: f64 = gl8_unit()
            .iter()
            .map(|&(y, w)| {
                let t = 0.5 * (1.0 - (PI * y).cos());
                let dt = 0.5 * PI * (PI * y).sin();
                w * dt * mean((u0 - (-(t * t_span)).ln_1p() / s).min(u1))
            })
            .sum();
        (-s * u0).exp() * t_span / s * inner
    };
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
            sum += panel(u, next);
            u = next;
        }
        if u < end {
            sum += panel(u, end);
        }
    }
    2.0 * PI * sum
}

/// The error function to 1.2e-7 absolute (Numerical Recipes' `erfc` by Chebyshev fit).
fn erf(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87
                                        + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 {
        1.0 - r
    } else {
        r - 1.0
    }
}

/// The vMF hemispherical integral fraction of docs/math.md §6.3b step 4: the share of a vMF of
/// sharpness `s` whose axis makes `cos θ` with the pole that lies above the horizon.
fn vmf_hemispherical(cos: f64, s: f64) -> f64 {
    let steep = s * ((0.5 * s + 0.6517) / ((s + 1.3418) * s + 7.2217)).sqrt();
    let lerp = if steep > 0.0 {
        0.5 + 0.5 * erf(steep * cos) / erf(steep)
    } else {
        0.5 + 0.5 * cos
    };
    let e = (-s).exp();
    (e + (1.0 - e) * lerp) / (e + 1.0)
}

/// Tokuyoshi et al. 2024 (docs/math.md §6.3b) for GGX with Smith shadowing, the determinant of
/// `S` corrected (`P_x j22 + P_y j11`); Fresnel (not in the paper) at `h = normalize(o + p)`.
/// Returns `(a, b)` of [`LightTerms`].
fn tok24(pt: &Point<'_>, p: Vec3<f64>, nu: f64) -> Result<(f64, f64)> {
    let (ax, ay) = match pt.mat.model {
        NdfModel::Ggx { ax, ay } if ax < 1.0 && ay < 1.0 && pt.mat.material.shadowing => (ax, ay),
        _ => {
            return Err(Error::OutOfDomain {
                method: "tok24",
                why: format!(
                    "{:?} (shadowing {}): tok24 holds GGX with Smith shadowing and roughness < 1 \
                     only (its lobe is the GGX visible-normal pdf)",
                    pt.mat.model, pt.mat.material.shadowing
                ),
            })
        }
    };
    let o = pt.o;
    let s = 2.0 * nu;
    let (px, py) = (ax * ax / (1.0 - ax * ax), ay * ay / (1.0 - ay * ay));
    // J = R(φ_o) diag(1/2, 1/(2 o_z)); JJᵀ = R diag(1/4, 1/(4 o_z²)) Rᵀ.
    let vl = o.x.hypot(o.y);
    let (c, sn) = if vl > 0.0 {
        (o.x / vl, o.y / vl)
    } else {
        (1.0, 0.0)
    };
    let (d1, d2) = (0.25, 0.25 / (o.z * o.z));
    let j11 = c * c * d1 + sn * sn * d2;
    let j22 = sn * sn * d1 + c * c * d2;
    let j12 = c * sn * (d1 - d2);
    let var = 1.0 / s;
    let (s11, s12, s22) = (px + 2.0 * var * j11, 2.0 * var * j12, py + 2.0 * var * j22);
    let det = px * py + 2.0 * var * (px * j22 + py * j11) + var * var / (4.0 * o.z * o.z);
    let tr = s11 + s22;
    let den = 1.0 + tr + det;
    let (a11, a12, a22) = ((s11 + det) / den, s12 / den, (s22 + det) / den);
    let h = (o + p).normalize();
    if h.z.is_nan() || h.z <= 0.0 {
        return Ok((0.0, 0.0));
    }
    // Symmetric GGX with the α² matrix A: D = 1/(π √det A (h_xyᵀ A⁻¹ h_xy + h_z²)²).
    let det_a = a11 * a22 - a12 * a12;
    let q = (h.x * h.x * a22 - 2.0 * h.x * h.y * a12 + h.y * h.y * a11) / det_a + h.z * h.z;
    let d = 1.0 / (PI * det_a.sqrt() * q * q);
    let sigma = (o.x * o.x * a11 + 2.0 * o.x * o.y * a12 + o.y * o.y * a22 + o.z * o.z).sqrt();
    let lobe = d / (4.0 * sigma);
    let amax = (ax * ax).max(ay * ay);
    let refl = (1.0 - amax) / (2.0 * amax);
    let mirror = Vec3::new(-o.x, -o.y, o.z);
    let prod = mirror * refl + p * s;
    let ps = prod.length();
    let vis = vmf_hemispherical(prod.z / ps, ps);
    // The SG's integral 2π(1 − e^{−2s})/s.
    let sg_int = 2.0 * PI * -(-2.0 * s).exp_m1() / s;
    let a = vis * lobe * sg_int;
    Ok((a, a * schlick_weight(o.dot(h))))
}

/// `(a, b)` of [`LightTerms`] by the paper's warped lobes, each against the light by the Laplace
/// inner product, with the factors at the product's peak `i = v*`, `h = normalize(i + o)`:
/// `G1(i) G1(o)/(4 n·o)` (Beckmann, GGX; 1 without shadowing) or Ashikhmin–Shirley's
/// `(n·i)/(4 (o·h) max(n·i, n·o))`, and the Fresnel weight `m(o·h)`; a peak below the horizon
/// contributes nothing.
fn paper_peak(pt: &Point<'_>, p: Vec3<f64>, nu: f64) -> Result<(f64, f64)> {
    let sg = Sg::new(p, nu, 1.0)?;
    let (o, id) = (pt.o, identity());
    let (mut a, mut b) = (0.0, 0.0);
    for lobe in pt.mat.lobes_at(&id) {
        let w = warp(&lobe, o, WarpMethod::Full)?;
        if w.is_zero() {
            continue;
        }
        let Some((i, value)) = laplace_sg_peak(&w, &sg)? else {
            continue;
        };
        if i.z <= 0.0 {
            continue;
        }
        let h = (i + o).normalize();
        let oh = o.dot(h);
        if oh <= 0.0 {
            continue;
        }
        let factor = match pt.mat.model {
            NdfModel::AshikhminShirley { .. } => i.z / (4.0 * oh * i.z.max(o.z)),
            model => {
                let g = if pt.mat.material.shadowing {
                    smith_g1(&model, &id, i) * smith_g1(&model, &id, o)
                } else {
                    1.0
                };
                g / (4.0 * o.z)
            }
        };
        a += value * factor;
        b += value * factor * schlick_weight(oh);
    }
    Ok((a, b))
}

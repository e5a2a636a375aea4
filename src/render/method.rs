//! The renderer's shading methods ([`ShadeMethod`]): `paper` (Xu et al. 2013's pipeline,
//! [`super::shade::shade_asg`]) and `cubature` (the default: the half-vector cubature of
//! [`super::cubature`] per SG light lobe, docs/math.md §6.3), on the CPU in f64 — the twins of
//! `glsl/shading.glsl` `shade_asg` specialised on its `METHOD` constant.
//!
//! Per SG lobe `k` (contract convention `c_k exp(2ν(v·p − 1))`), `cubature` adds
//! `c_k · k_s · (F0·a + (1 − F0)·b)` with `(a, b)` from [`super::cubature::specular`] (Schlick's
//! Fresnel split, [`super::point::LightTerms`]) and the diffuse `c_k · k_d/π ·`
//! [`diffuse_sg_fitted`]; directional lights take the true BRDF ([`add_lights`]).

use std::f64::consts::PI;

use crate::math::brdf::smith_g1;
use crate::math::ndf::NdfModel;
use crate::math::special::one_minus_exp_over;
use crate::math::warp::WarpMethod;
use crate::math::{Frame, Vec3};

use super::cubature::{self, Rule};
use super::integrand::Point;
use super::scene::Light;
use super::sgfit::RgbSg;
use super::shade::{add_lights, shade_asg, Prepared, Rgb};
use super::trace::Hit;

/// How the renderer shades a hit (specialization constant 12 of `glsl/shade.comp`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum ShadeMethod {
    /// Xu et al. 2013: warped ASG lobes, ASG·SG inner products, factors frozen at the lobe
    /// centre, diffuse by the cosine SG ([`shade_asg`]).
    Paper,
    /// Half-vector cubature of the true BRDF·cosine per SG lobe, diffuse by
    /// [`diffuse_sg_fitted`] (module docs).
    #[default]
    Cubature,
}

impl ShadeMethod {
    /// Every method, the default first.
    pub const ALL: [ShadeMethod; 2] = [ShadeMethod::Cubature, ShadeMethod::Paper];

    /// The method's name (`asg render --method`).
    pub fn name(self) -> &'static str {
        match self {
            ShadeMethod::Paper => "paper",
            ShadeMethod::Cubature => "cubature",
        }
    }

    /// The method with the given name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// Below this sharpness `λ = 2ν` [`diffuse_sg_fitted`] takes its series (Hill's fit fails there:
/// its `scale` turns negative below `λ ≈ 0.65`).
pub const DIFFUSE_SERIES_BELOW: f64 = 1.5;

/// `∫ exp(2ν(v·p − 1)) (n·v)⁺ dv` for a unit SG with `p·n = cos_pn`. For wide lobes
/// (`λ = 2ν <` [`DIFFUSE_SERIES_BELOW`]) the Taylor series of `e^{λ p·v}` to order 4 with its
/// moments against the clamped cosine in closed form (`π`, `2π/3 c`, `π/4 (1 + c²)`, `2π/5 c`,
/// `π (s⁴/8 + s²c²/2 + c⁴/3)`, `c = cos_pn`, `s² = 1 − c²`); otherwise Hill's fitted
/// approximation of the SG irradiance (S. Hill, in M. Pettineo, "SG Series Part 3: Diffuse
/// Lighting From an SG Light Source", 2016; sharpness `λ = 2ν`): with `e = e^{−λ}`,
/// `scale = 1 + 2e² − 1/λ`, `bias = (e − e²)/λ − e²`, `x = √(1 − scale)`, `x0 = 0.36 cos`,
/// `x1 = x/(4·0.36)`, `y = (x0 + x1)²/x` where `|x0| ≤ x1`, else `max(cos, 0)`; the value is
/// `(scale·y + bias) · 2π(1 − e^{−2λ})/λ`, clamped at 0. Against adaptive quadrature
/// (`tests/render.rs` `diffuse_fit_against_quadrature`, ν 0.05–1000, angles 0–180°): within
/// 2.3 % of the lobe's head-on value (0.14 % for ν ≤ 0.5, 1.6 % for ν ≥ 1), where the paper's
/// cosine-SG route is 17 % off. About as cheap as that route. GLSL twin:
/// `diffuse_sg_fitted`.
pub fn diffuse_sg_fitted(cos_pn: f64, nu: f64) -> f64 {
    let lambda = 2.0 * nu;
    if lambda < DIFFUSE_SERIES_BELOW {
        // e^{−λ} Σ_k λ^k/k! ∫ (p·v)^k (n·v)⁺ dv, the moments for k = 0..4 in closed form.
        let c = cos_pn.clamp(-1.0, 1.0);
        let (c2, s2) = (c * c, 1.0 - c * c);
        let m = [
            PI,
            2.0 * PI / 3.0 * c,
            PI / 4.0 * (1.0 + c2),
            2.0 * PI / 5.0 * c,
            PI * (s2 * s2 / 8.0 + s2 * c2 / 2.0 + c2 * c2 / 3.0),
        ];
        let (mut sum, mut term) = (0.0, 1.0);
        for (k, mk) in m.iter().enumerate() {
            sum += term * mk;
            term *= lambda / (k + 1) as f64;
        }
        return ((-lambda).exp() * sum).max(0.0);
    }
    let (c0, c1) = (0.36, 1.0 / (4.0 * 0.36));
    let eml = (-lambda).exp();
    let em2l = eml * eml;
    let rl = 1.0 / lambda;
    let scale = 1.0 + 2.0 * em2l - rl;
    let bias = (eml - em2l) * rl - em2l;
    let x = (1.0 - scale).max(0.0).sqrt();
    let (x0, x1) = (c0 * cos_pn, c1 * x);
    let y = if x0.abs() <= x1 {
        (x0 + x1) * (x0 + x1) / x
    } else {
        cos_pn.clamp(0.0, 1.0)
    };
    let integral = 4.0 * PI * one_minus_exp_over(2.0 * lambda);
    ((scale * y + bias) * integral).max(0.0)
}

/// The radiance leaving a hit towards `o` (unit, towards the eye) by `method`, with per-pixel
/// culling of SG lobes at `fraction` (`cubature` only, [`shade_cubature_culled`]; `paper`
/// ignores it; 0 culls nothing): the renderer's CPU twin of `glsl/shading.glsl` `shade_asg`
/// (`warp` is the paper's warp; `cubature` does not use it).
#[allow(clippy::too_many_arguments)]
pub fn shade_method_culled(
    method: ShadeMethod,
    hit: &Hit,
    o: Vec3<f64>,
    mat: &Prepared,
    sgs: &[RgbSg],
    lights: &[Light],
    warp: WarpMethod,
    fraction: f64,
) -> Rgb {
    match method {
        ShadeMethod::Paper => shade_asg(&hit.frame, o, mat, sgs, lights, warp),
        ShadeMethod::Cubature => shade_cubature_culled(&hit.frame, o, mat, sgs, lights, fraction),
    }
}

/// The `cubature` method (module docs) at a shading frame `[t, b, n]`.
pub fn shade_cubature_at(
    f: &Frame<f64>,
    o: Vec3<f64>,
    mat: &Prepared,
    sgs: &[RgbSg],
    lights: &[Light],
) -> Rgb {
    shade_cubature_culled(f, o, mat, sgs, lights, 0.0)
}

/// An upper bound of the NDF, `max_h D(h)`: GGX `max(1, α_max)⁴/(π α_x α_y)`, Beckmann
/// `max(1, 4a⁴ e^{−(2a² − 1)/a²})/(π α_x α_y)` (`a = α_max`; the maximum leaves `h = n` above
/// `a = 1/√2`), Ashikhmin–Shirley `√((n_u + 1)(n_v + 1))/(2π)`. GLSL twin: `ndf_max`.
pub fn ndf_max(model: &NdfModel<f64>) -> f64 {
    match *model {
        NdfModel::Ggx { ax, ay } => ax.max(ay).max(1.0).powi(4) / (PI * ax * ay),
        NdfModel::Beckmann { ax, ay } => {
            let a2 = ax.max(ay).powi(2);
            (4.0 * a2 * a2 * (-(2.0 * a2 - 1.0) / a2).exp()).max(1.0) / (PI * ax * ay)
        }
        NdfModel::AshikhminShirley { nu, nv } => ((nu + 1.0) * (nv + 1.0)).sqrt() / (2.0 * PI),
    }
}

/// An upper bound of one SG lobe's contribution to a point, summed over the channels:
/// `Σ_k c_k (k_s,k · min(M·U, S·A) + k_d,k/π · U)`, with
/// - `U` a bound of the lobe's integral over the upper hemisphere,
///   `min(4π(1 − e^{−4ν})/(4ν), 2π S)`, and `S = e^{2ν(cos δ − 1)}` the lobe's largest value
///   there (`δ = max(0, γ − π/2)` the least angle from `p` to the hemisphere, `cos γ = p_z`);
/// - `M ≥ f_s(i, o)(n·i)` for every `i`: `D_max/(4 n·o)` for Beckmann and GGX (`G ≤ 1`),
///   `D_max/(2 n·o)` for Ashikhmin–Shirley (`n·i ≤ 2(o·h)(n·h)`);
/// - `A ≥ ∫ f_s(i, o)(n·i) di`, the directional albedo without Fresnel: 1 for Beckmann and GGX
///   with Smith shadowing (`G ≤ G1(o)` and `∫ D (o·h)⁺ dh = (n·o)/G1(o)`), `1/G1(o)` without,
///   `1/(n·o)` for Ashikhmin–Shirley (`n·h ≥ (n·i + n·o)/2` gives
///   `(n·i)/max(n·i, n·o) ≤ (n·h)/(n·o)`, and `∫ D (n·h) dh = 1`); the microfacet ones times
///   1.05 for Walter's rational `Λ` of Beckmann;
///
/// Fresnel ≤ 1. `o_z = n·o > 0`, `p_z` local. GLSL twin: `lobe_bound`.
pub fn lobe_bound(mat: &Prepared, o_z: f64, p_z: f64, sg: &RgbSg) -> f64 {
    let m = &mat.material;
    let d = ndf_max(&mat.model);
    let (big_m, albedo) = match mat.model {
        NdfModel::AshikhminShirley { .. } => (d / (2.0 * o_z), 1.0 / o_z),
        model => {
            let o = Vec3::new((1.0 - o_z * o_z).max(0.0).sqrt(), 0.0, o_z);
            let g1 = smith_g1_bound(&model, o);
            (d / (4.0 * o_z), if m.shadowing { 1.05 } else { 1.05 / g1 })
        }
    };
    let cos_delta = if p_z >= 0.0 {
        1.0
    } else {
        (1.0 - p_z * p_z).max(0.0).sqrt()
    };
    let peak = (2.0 * sg.nu * (cos_delta - 1.0)).exp();
    let u = (4.0 * PI * one_minus_exp_over(4.0 * sg.nu)).min(2.0 * PI * peak);
    let spec = (big_m * u).min(peak * albedo);
    (0..3)
        .map(|k| sg.c[k] * (m.specular[k] * spec + m.diffuse[k] / PI * u))
        .sum()
}

/// The smallest Smith `G1(o)` over the azimuth of `o` (`o = (sin θ, 0, cos θ)`): `G1` falls as
/// the roughness along `o` grows, so `o` taken along the rougher axis.
fn smith_g1_bound(model: &NdfModel<f64>, o: Vec3<f64>) -> f64 {
    let rough = match *model {
        NdfModel::Ggx { ax, ay } => NdfModel::Ggx {
            ax: ax.max(ay),
            ay: ax.max(ay),
        },
        NdfModel::Beckmann { ax, ay } => NdfModel::Beckmann {
            ax: ax.max(ay),
            ay: ax.max(ay),
        },
        m => m,
    };
    smith_g1(&rough, &super::shade::local_frame(), o).max(1e-6)
}

/// [`shade_cubature_at`] with per-pixel culling: in the given lobe order, a lobe whose
/// [`lobe_bound`] is at most `fraction` of the contribution (summed over channels) of the lobes
/// taken so far is skipped. Each skipped lobe adds at most `fraction` of the pixel's total to
/// the error, so `s` skipped lobes at most `s·fraction`; order the lobes brightest first
/// ([`order_for_culling`]) so the running total grows early. `fraction = 0` culls nothing.
/// GLSL twin: `shade_asg` with `PIXEL_CULL` (specialization constant 13).
pub fn shade_cubature_culled(
    f: &Frame<f64>,
    o: Vec3<f64>,
    mat: &Prepared,
    sgs: &[RgbSg],
    lights: &[Light],
    fraction: f64,
) -> Rgb {
    let mut out = [0.0; 3];
    let local_o = f.to_local(o);
    if local_o.z <= 0.0 {
        return out;
    }
    let m = &mat.material;
    let pt = Point { mat, o: local_o };
    let rule = Rule::default();
    let with_diffuse = m.diffuse.iter().any(|&d| d > 0.0);
    let mut total = 0.0;
    for sg in sgs {
        let p = f.to_local(sg.axis);
        if fraction > 0.0 && lobe_bound(mat, local_o.z, p.z, sg) <= fraction * total {
            continue;
        }
        let (a, b) = cubature::specular(&pt, p, sg.nu, &rule);
        let diffuse = if with_diffuse {
            diffuse_sg_fitted(p.z, sg.nu)
        } else {
            0.0
        };
        for k in 0..3 {
            let spec = match m.fresnel {
                Some(f0) => f0[k] * a + (1.0 - f0[k]) * b,
                None => a,
            };
            let v = sg.c[k] * (m.specular[k] * spec + m.diffuse[k] / PI * diffuse);
            out[k] += v;
            total += v;
        }
    }
    add_lights(&mut out, f, o, mat, lights);
    out
}

/// The lobes brightest first (by their integral summed over the channels), the order in which
/// per-pixel culling ([`shade_cubature_culled`]) works best.
pub fn order_for_culling(sgs: &[RgbSg]) -> Vec<RgbSg> {
    let energy = |s: &RgbSg| s.c.iter().sum::<f64>() * one_minus_exp_over(4.0 * s.nu);
    let mut v = sgs.to_vec();
    v.sort_by(|a, b| energy(b).total_cmp(&energy(a)));
    v
}

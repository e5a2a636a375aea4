//! Shading a hit point, two ways (docs/math.md §6.3):
//!
//! - [`shade_asg`]: the paper's method, on the CPU in f64 — the twin of the GPU kernel
//!   `glsl/shade.comp`: each NDF lobe warped to incident space (6.2), its inner products with the
//!   environment's SG lobes (5), Fresnel, shadowing and the BRDF denominator frozen at the lobe
//!   centre; diffuse from the SG lobes against a cosine SG; directional lights with the true BRDF.
//! - [`shade_reference`]: ground truth in f64 — the true BRDF integrated against the true
//!   (unfitted) environment map by composite Gauss–Legendre quadrature in half-vector space.
//!
//! [`shade_asg`] takes a bare shading frame: it is the `paper` method's Rust twin
//! ([`super::method::ShadingMethod::Paper`]), run by the renderer and the per-point op alike; every
//! method takes the directional lights from [`add_lights`]. [`Prepared`] lives in
//! [`super::material`] (re-exported here).

use crate::math::brdf::{smith_g1, specular_brdf, COSINE_SG};
use crate::math::inner::{inner_asg_sg_paper, inner_sg_sg};
use crate::math::ndf::NdfModel;
use crate::math::warp::{warp, WarpMethod};
use crate::math::{Frame, Sg, Vec3};

use super::scene::Light;
use super::sgfit::RgbSg;
use super::trace::Hit;
use super::truth::{irradiance, TruthLight};

pub use super::envmap::Rgb;
pub use super::material::{local_frame, model_lobes, ndf_model, Prepared};

/// The per-channel SG of an RGB lobe (`None` for an invalid one).
fn channel(sg: &RgbSg, k: usize) -> Option<Sg<f64>> {
    sg.channel(k).ok()
}

/// Outgoing radiance towards `o` (unit, from the surface towards the eye) at the shading frame
/// `f = [t, b, n]` (a hit's [`Hit::frame`]) by the ASG method (module docs): the one
/// implementation of the paper's pipeline, run by the renderer and by the per-point shading op
/// ([`super::method::ShadingMethod::Paper`]). `warp_method` selects the full warp or the one
/// without the cross term.
///
/// Each lobe's factors are frozen at its own centre: `h = z_h` (its axis: `n` for on-axis lobes,
/// anywhere on the hemisphere for [`Prepared::with_lobes`] ones) and `i = z_i` (the warped axis):
/// `F(o·z_h)`, `G(z_i, o)` (Smith, in the shading frame), Ashikhmin–Shirley's
/// `4 (o·z_h) max(n·z_i, n·o)`, and no contribution unless `n·z_i > 0` and `o·z_h > 0`.
pub fn shade_asg(
    f: &Frame<f64>,
    o: Vec3<f64>,
    mat: &Prepared,
    sgs: &[RgbSg],
    lights: &[Light],
    warp_method: WarpMethod,
) -> Rgb {
    let n = f.z();
    let no = n.dot(o);
    let mut out = [0.0; 3];
    if no <= 0.0 {
        return out;
    }
    let m = &mat.material;
    // Specular: Σ_j [F(o·z_h) G(z_i, o) / (4 (n·o))] Σ_k ⟨Ŵ_j, SG_k⟩ (docs/math.md §6.3), with
    // z_h each lobe's own axis (the normal n for on-axis lobes) and z_i its warped axis.
    for lobe in mat.lobes_at(f) {
        let Ok(w) = warp(&lobe, o, warp_method) else {
            continue;
        };
        if w.is_zero() {
            continue;
        }
        let (zh, zi) = (lobe.frame().z(), w.frame().z());
        let ni = n.dot(zi);
        if ni <= 0.0 {
            continue;
        }
        let oh = o.dot(zh);
        let frozen = match mat.model {
            NdfModel::AshikhminShirley { .. } => ni / (4.0 * oh * ni.max(no)),
            _ => {
                let g = if m.shadowing {
                    smith_g1(&mat.model, f, zi) * smith_g1(&mat.model, f, o)
                } else {
                    1.0
                };
                g / (4.0 * no)
            }
        };
        let fr = mat.fresnel(oh);
        for sg in sgs {
            for k in 0..3 {
                if let Some(s) = channel(sg, k) {
                    let v = inner_asg_sg_paper(&w, &s).unwrap_or(0.0);
                    out[k] += m.specular[k] * fr[k] * frozen * v;
                }
            }
        }
    }
    // Diffuse: (k_d/π) Σ_k ⟨SG_k, cosine SG⟩.
    if m.diffuse.iter().any(|&d| d > 0.0) {
        let cos = Sg::new(n, COSINE_SG.0, COSINE_SG.1).expect("unit normal");
        for sg in sgs {
            for (k, (o, kd)) in out.iter_mut().zip(m.diffuse).enumerate() {
                if let Some(s) = channel(sg, k) {
                    *o += kd / std::f64::consts::PI * inner_sg_sg(&s, &cos).unwrap_or(0.0);
                }
            }
        }
    }
    add_lights(&mut out, f, o, mat, lights);
    out
}

/// Adds the directional lights with the true BRDF: `f(l, o) (n·l) E` (every method shares it).
pub fn add_lights(out: &mut Rgb, f: &Frame<f64>, o: Vec3<f64>, mat: &Prepared, lights: &[Light]) {
    let n = f.z();
    let m = &mat.material;
    for light in lights {
        let l = Vec3::from_array(light.direction).normalize();
        let nl = n.dot(l);
        if nl <= 0.0 {
            continue;
        }
        let (spec, oh) = specular_brdf(&mat.model, f, l, o, m.shadowing);
        let fr = mat.fresnel(oh);
        for k in 0..3 {
            let brdf = m.diffuse[k] / std::f64::consts::PI + m.specular[k] * fr[k] * spec;
            out[k] += brdf * nl * light.radiance[k];
        }
    }
}

/// Gauss–Legendre panels per axis and nodes per panel of the reference quadrature.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Grid {
    /// Panels per axis.
    pub panels: usize,
    /// Gauss–Legendre nodes per panel.
    pub nodes: usize,
}

impl Default for Grid {
    /// 16 panels × 8 nodes = 128 nodes per axis, 16384 BRDF × environment evaluations per pixel.
    fn default() -> Self {
        Self {
            panels: 16,
            nodes: 8,
        }
    }
}

pub use crate::reference::quad::gauss_legendre;

/// Composite Gauss–Legendre nodes on `[a, b]`: `panels` panels of `nodes` points.
fn composite(a: f64, b: f64, grid: Grid) -> Vec<(f64, f64)> {
    let gl = gauss_legendre(grid.nodes);
    let h = (b - a) / grid.panels as f64;
    (0..grid.panels)
        .flat_map(|p| {
            let mid = a + (p as f64 + 0.5) * h;
            gl.iter()
                .map(move |&(x, w)| (mid + 0.5 * h * x, 0.5 * h * w))
                .collect::<Vec<_>>()
        })
        .collect()
}

/// A node of the half-vector quadrature: the slopes `(a, b)` of `h = (n + a t + b b) / √q`,
/// `√q` (`q = 1 + a² + b²`) and the weight `da db / q^{3/2}` (the measure `dω_h`).
pub(crate) struct SlopeNode {
    /// Slope along the tangent `t`.
    pub a: f64,
    /// Slope along the bitangent `b`.
    pub b: f64,
    /// `√(1 + a² + b²)`.
    pub sqrt_q: f64,
    /// `da db / q^{3/2}`.
    pub w: f64,
}

/// `tan θ` the half-vector quadrature reaches along each tangent (88.6°).
pub(crate) const SLOPE_REACH: f64 = 40.0;

/// Calls `f` on every node of the half-vector quadrature for an NDF lobe of bandwidths
/// `(λ, μ)`: `a = σ_t sinh(s)`, `b = σ_b sinh(r)` with `σ_t = 1/√(λ + ½)`, `σ_b = 1/√(μ + ½)`
/// (nodes crowd where the NDF is and still reach [`SLOPE_REACH`] for heavy tails), composite
/// Gauss–Legendre on `grid` in `s` and `r`; `s` is the outer loop.
pub(crate) fn slope_quadrature(l: f64, mu: f64, grid: Grid, mut f: impl FnMut(SlopeNode)) {
    let (sa, sb) = (1.0 / (l + 0.5).sqrt(), 1.0 / (mu + 0.5).sqrt());
    let (smax, rmax) = ((SLOPE_REACH / sa).asinh(), (SLOPE_REACH / sb).asinh());
    let (ns, nr) = (composite(-smax, smax, grid), composite(-rmax, rmax, grid));
    for &(s, ws) in &ns {
        let a = sa * s.sinh();
        let da = sa * s.cosh() * ws;
        for &(r, wr) in &nr {
            let b = sb * r.sinh();
            let db = sb * r.cosh() * wr;
            let q = 1.0 + a * a + b * b;
            let sqrt_q = q.sqrt();
            f(SlopeNode {
                a,
                b,
                sqrt_q,
                w: da * db / (q * sqrt_q),
            });
        }
    }
}

/// Ground-truth outgoing radiance (module docs) under `light`: the specular part against its
/// smooth part
/// `∫ L(i) f_s(i, o) (n·i) di` over the half vector `h = normalize(n + a t + b b)`,
/// `i = 2(o·h)h − o`, `di = 4 (o·h) dh`, `dh = da db / (1 + a² + b²)^{3/2}`, with
/// `a = σ_t sinh(s)`, `b = σ_b sinh(r)` (σ the NDF lobe's widths, so nodes crowd where the NDF is
/// and still reach 88° for heavy tails), composite Gauss–Legendre in `s` and `r`; plus the
/// hot part as its `(direction, L dω)` nodes ([`TruthLight`]); plus the diffuse irradiance
/// `∫ L (n·i)⁺ di` from the light's samples times `k_d/π`; plus the directional lights.
pub fn shade_reference(
    hit: &Hit,
    o: Vec3<f64>,
    mat: &Prepared,
    light: &TruthLight<'_>,
    lights: &[Light],
    grid: Grid,
) -> Rgb {
    let env = &light.background;
    let hot = &light.hot[..];
    let f = &hit.frame;
    let (t, b, n) = (f.x(), f.y(), f.z());
    let mut out = [0.0; 3];
    if n.dot(o) <= 0.0 {
        return out;
    }
    let m = &mat.material;
    // Lobe widths from the first NDF lobe: e^{−λ a²} falls to e^{−1} at a = 1/√λ.
    let (l, mu) = mat.quadrature_bandwidths();
    let mut spec = [0.0; 3];
    slope_quadrature(l, mu, grid, |node| {
        let h = (n + t * node.a + b * node.b) * (1.0 / node.sqrt_q);
        let oh = o.dot(h);
        if oh <= 0.0 {
            return;
        }
        let i = h * (2.0 * oh) - o;
        let ni = n.dot(i);
        if ni <= 0.0 {
            return;
        }
        let (fs, _) = specular_brdf(&mat.model, f, i, o, m.shadowing);
        if fs == 0.0 {
            return;
        }
        let weight = fs * ni * 4.0 * oh * node.w;
        let fr = mat.fresnel(oh);
        let li = env(i);
        for k in 0..3 {
            spec[k] += weight * fr[k] * li[k];
        }
    });
    // The hot part: `Σ_nodes f_s(i, o) F (n·i) · L_hot dω` over the hot texels' own nodes.
    for &(i, l) in hot {
        let (fs, oh) = specular_brdf(&mat.model, f, i, o, m.shadowing);
        if fs == 0.0 {
            continue;
        }
        let w = fs * n.dot(i);
        let fr = mat.fresnel(oh);
        for k in 0..3 {
            spec[k] += w * fr[k] * l[k];
        }
    }
    let diffuse_irradiance = if m.diffuse.iter().any(|&d| d > 0.0) {
        irradiance(&light.irradiance, n)
    } else {
        [0.0; 3]
    };
    for k in 0..3 {
        out[k] =
            m.specular[k] * spec[k] + m.diffuse[k] / std::f64::consts::PI * diffuse_irradiance[k];
    }
    add_lights(&mut out, f, o, mat, lights);
    out
}

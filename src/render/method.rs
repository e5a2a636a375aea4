//! The shading methods: one type, [`ShadingMethod`], for every place that shades — the renderer
//! on the CPU ([`super::render_cpu_with`]) and on the GPU (`render::raytrace::render_gpu`, the
//! G-buffer pass `render::gbuffer`), the per-point op ([`super::point::shade_point`], `asg eval`'s
//! `shade`), its GPU twin (`render::point_gpu::ShadePoints`), `asg render --method` and the
//! bench's shading grid.
//!
//! Each method is one row of the table [`ShadingMethod::info`]: its name, its Rust twin (the f64
//! function, [`Kernel`]), its GLSL function in `glsl/shading.glsl` and its value of the
//! specialization constant `ASG_METHOD` (`ASG_METHOD_<NAME>` in `glsl/shading_layout.glsl`), or
//! none: CPU only. Every list of methods is derived from [`ShadingMethod::ALL`] and the table; no
//! other code matches on the method. One default per purpose: [`ShadingMethod::ACCURATE`] and
//! [`ShadingMethod::ENGINE`]. `docs/adding-a-shading-method.md`: how to add one.
//!
//! Every method but `paper` shades light by light ([`Kernel::PerLight`]): per SG lobe `k`
//! (contract convention `c_k exp(2ν(v·p − 1))`) it adds `c_k (k_s (F0·a + (1 − F0)·b) + k_d/π ·
//! diffuse)` with the method's [`LightTerms`] `(a, b, diffuse)` (Schlick's Fresnel split, so the
//! three channels cost one integration), optionally culling lobes per pixel ([`lobe_bound`]);
//! directional lights take the true BRDF ([`add_lights`]) in every method.

use std::f64::consts::PI;

use crate::error::{Error, Result};
use crate::math::brdf::smith_g1;
use crate::math::ndf::NdfModel;
use crate::math::special::one_minus_exp_over;
use crate::math::warp::WarpMethod;
use crate::math::{Frame, Vec3};

use super::integrand::{check_sg_light, LightTerms, Point};
use super::material::Prepared;
use super::scene::Light;
use super::sgfit::RgbSg;
use super::shade::{add_lights, shade_asg, Rgb};
use super::{cubature, fast, paper_peak, reference_terms, tok24};

/// A shading method (the table: [`ShadingMethod::info`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ShadingMethod {
    /// The NDF as a scale mixture of Gaussians blurred by each SG light ([`super::fast`];
    /// GLSL in `glsl/fast.glsl`).
    Fast,
    /// Half-vector cubature of the true BRDF·cosine against each SG light
    /// ([`super::cubature`]).
    Cubature,
    /// The paper's warped lobes with the Laplace ASG·SG inner product and the factors at the
    /// peak of each product ([`super::paper_peak`]).
    PaperPeak,
    /// Tokuyoshi et al. 2024 (docs/math.md §6.3b) with the corrected `det S`: GGX with Smith
    /// shadowing and roughness < 1 only (others are refused with [`Error::OutOfDomain`])
    /// ([`super::tok24`]).
    Tok24,
    /// Xu et al. 2013: warped ASG lobes, ASG·SG inner products, factors frozen at the lobe
    /// centre, diffuse by the cosine SG ([`shade_asg`]).
    Paper,
    /// Ground truth by adaptive sphere quadrature (f64, CPU only; [`super::reference_terms`]).
    Reference,
}

/// A per-light method's Rust twin ([`Kernel::PerLight`]).
pub type LightTermsFn = fn(&Point<'_>, Vec3<f64>, f64) -> Result<LightTerms>;

/// A whole-point method's Rust twin ([`Kernel::Whole`]):
/// `f(frame, o, material, SG lights, lights, warp)`.
pub type WholePointFn =
    fn(&Frame<f64>, Vec3<f64>, &Prepared, &[RgbSg], &[Light], WarpMethod) -> Rgb;

/// How a method's Rust twin shades a point.
#[derive(Clone, Copy, Debug)]
pub enum Kernel {
    /// Light by light: the [`LightTerms`] of one unit SG light `exp(2ν(v·p − 1))` at a point
    /// (`p` local and unit, `ν > 0`: checked before the call), summed over the lights by
    /// [`Shading::shade`].
    PerLight(LightTermsFn),
    /// The whole point at once: `f(frame, o, material, SG lights, lights, warp)`.
    Whole(WholePointFn),
}

/// A method's GPU form: its function in `glsl/shading.glsl` (or a file it includes, as
/// `glsl/fast.glsl`) and its value of `ASG_METHOD`
/// (`ASG_METHOD_<NAME>` in `glsl/shading_layout.glsl`, the name upper-cased, `-` as `_`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Glsl {
    /// The GLSL function (`asg_<twin>`).
    pub function: &'static str,
    /// The specialization constant's value.
    pub value: u32,
}

/// One row of the methods' table.
#[derive(Clone, Copy, Debug)]
pub struct MethodInfo {
    /// The name (`asg eval`'s `"method"`, `asg render --method`, the bench's rows).
    pub name: &'static str,
    /// What it does, in a few words (help texts).
    pub about: &'static str,
    /// The Rust twin's path (for messages and docs; [`MethodInfo::kernel`] is the function).
    pub twin: &'static str,
    /// The Rust twin.
    pub kernel: Kernel,
    /// The GPU form; `None`: CPU only.
    pub glsl: Option<Glsl>,
}

impl ShadingMethod {
    /// Every method, the default ([`ShadingMethod::ACCURATE`]) first.
    pub const ALL: [ShadingMethod; 6] = [
        ShadingMethod::Cubature,
        ShadingMethod::Fast,
        ShadingMethod::PaperPeak,
        ShadingMethod::Tok24,
        ShadingMethod::Paper,
        ShadingMethod::Reference,
    ];

    /// The most accurate method with a GPU kernel: the default of the per-point op
    /// (`asg eval`'s `shade`) and the first of `asg render`.
    pub const ACCURATE: ShadingMethod = ShadingMethod::Cubature;

    /// The engine's method: the default of the G-buffer pass, of [`super::features::Features`]
    /// and of the GLSL entry point (`ASG_METHOD`'s default in `ASG_SHADING_CONSTANTS`).
    pub const ENGINE: ShadingMethod = ShadingMethod::Paper;

    /// The method's row of the table.
    pub const fn info(self) -> MethodInfo {
        match self {
            ShadingMethod::Fast => MethodInfo {
                name: "fast",
                about: "the NDF as a scale mixture of Gaussians blurred by each light lobe",
                twin: "render::fast::light_terms",
                kernel: Kernel::PerLight(fast::light_terms),
                glsl: Some(Glsl {
                    function: "asg_fast_light_terms",
                    value: 2,
                }),
            },
            ShadingMethod::Cubature => MethodInfo {
                name: "cubature",
                about: "half-vector cubature of the true BRDF·cosine against each light lobe",
                twin: "render::cubature::light_terms",
                kernel: Kernel::PerLight(cubature::light_terms),
                glsl: Some(Glsl {
                    function: "asg_cubature_light_terms",
                    value: 1,
                }),
            },
            ShadingMethod::PaperPeak => MethodInfo {
                name: "paper-peak",
                about: "warped lobes, Laplace ASG·SG inner products, factors at the peak of \
                        each product",
                twin: "render::paper_peak::light_terms",
                kernel: Kernel::PerLight(paper_peak::light_terms),
                glsl: None,
            },
            ShadingMethod::Tok24 => MethodInfo {
                name: "tok24",
                about: "Tokuyoshi et al. 2024's SG lighting; GGX with Smith only",
                twin: "render::tok24::light_terms",
                kernel: Kernel::PerLight(tok24::light_terms),
                glsl: None,
            },
            ShadingMethod::Paper => MethodInfo {
                name: "paper",
                about: "warped lobes, ASG·SG inner products, factors frozen at the lobe centre",
                twin: "render::shade::shade_asg",
                kernel: Kernel::Whole(shade_asg),
                glsl: Some(Glsl {
                    function: "asg_shade_asg",
                    value: 0,
                }),
            },
            ShadingMethod::Reference => MethodInfo {
                name: "reference",
                about: "f64 quadrature of the true BRDF against the SG light",
                twin: "render::reference_terms::light_terms",
                kernel: Kernel::PerLight(reference_terms::light_terms),
                glsl: None,
            },
        }
    }

    /// The method's name.
    pub fn name(self) -> &'static str {
        self.info().name
    }

    /// The method with the given name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }

    /// The value of `ASG_METHOD` (`None`: CPU only).
    pub fn gpu_value(self) -> Option<u32> {
        self.info().glsl.map(|g| g.value)
    }

    /// The methods with a GPU kernel, in [`ShadingMethod::ALL`]'s order.
    pub fn on_gpu() -> Vec<ShadingMethod> {
        Self::ALL
            .into_iter()
            .filter(|m| m.gpu_value().is_some())
            .collect()
    }

    /// True for a method that shades light by light ([`Kernel::PerLight`]: per-pixel culling
    /// applies, the lights are checked one by one).
    pub fn per_light(self) -> bool {
        matches!(self.info().kernel, Kernel::PerLight(_))
    }

    /// True for a method that takes the paper's warp ([`Kernel::Whole`]).
    pub fn uses_warp(self) -> bool {
        !self.per_light()
    }

    /// The names of `methods`, comma-separated (help texts and errors).
    pub fn names(methods: &[ShadingMethod]) -> String {
        methods
            .iter()
            .map(|m| m.name())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// What a point is shaded with: the method, the paper's warp (`paper` only), the SG lights
/// (contract convention `c·exp(2ν(v·p − 1))`), the directional lights, and the per-pixel
/// culling fraction of per-light methods (0 culls nothing; [`Shading::shade`]).
///
/// ```
/// use asg::math::{Frame, Vec3};
/// use asg::render::material::Prepared;
/// use asg::render::method::{Shading, ShadingMethod};
/// use asg::render::scene::Scene;
/// use asg::render::sgfit::RgbSg;
///
/// let mat = Prepared::new(&Scene::default_scene(1, 1).materials[0])?;
/// let sgs = [RgbSg::new(Vec3::new(0.0, 0.6, 0.8), 20.0, [1.0, 0.9, 0.8])?];
/// let frame = Frame::from_unit_axis(Vec3::new(0.0, 0.0, 1.0));
/// let o = Vec3::new(0.0, -0.6, 0.8);
/// let rgb = Shading::new(ShadingMethod::ACCURATE, &sgs, &[]).shade(&frame, o, &mat)?;
/// assert!(rgb.iter().all(|&c| c > 0.0));
/// # Ok::<(), asg::Error>(())
/// ```
#[derive(Clone, Copy, Debug)]
pub struct Shading<'a> {
    /// The method.
    pub method: ShadingMethod,
    /// The paper's warp (methods with [`ShadingMethod::uses_warp`]).
    pub warp: WarpMethod,
    /// The SG lights.
    pub sgs: &'a [RgbSg],
    /// The directional lights.
    pub lights: &'a [Light],
    /// Per-pixel culling of SG lobes (per-light methods): a lobe whose [`lobe_bound`] is at
    /// most this fraction of the contribution of the lobes taken so far is skipped.
    pub pixel_cull: f64,
}

impl<'a> Shading<'a> {
    /// `method` under `sgs` and `lights`, with the full warp and no culling.
    pub fn new(method: ShadingMethod, sgs: &'a [RgbSg], lights: &'a [Light]) -> Self {
        Self {
            method,
            warp: WarpMethod::Full,
            sgs,
            lights,
            pixel_cull: 0.0,
        }
    }

    /// The same with the warp `warp`.
    pub fn with_warp(self, warp: WarpMethod) -> Self {
        Self { warp, ..self }
    }

    /// The same with the per-pixel culling fraction `fraction`.
    pub fn with_pixel_cull(self, fraction: f64) -> Self {
        Self {
            pixel_cull: fraction,
            ..self
        }
    }

    /// The radiance leaving the point with shading frame `f = [t, b, n]` towards `o` (unit,
    /// away from the surface) by the method's Rust twin (module docs): the CPU twin of
    /// `asg_shade_asg` in `glsl/shading.glsl` specialised on `ASG_METHOD` (and
    /// `ASG_PIXEL_CULL`). Per-light methods with culling: in the given lobe order, a lobe whose
    /// [`lobe_bound`] is at most `pixel_cull` of the contribution (summed over channels) of the
    /// lobes taken so far is skipped, so `s` skipped lobes add at most `s·pixel_cull` of the
    /// pixel's total to the error; order the lobes brightest first ([`order_for_culling`]).
    /// `o` below the surface (`n·o ≤ 0`) gives black.
    ///
    /// Errors (per-light methods, `o` above the surface): a light that is not a unit axis with
    /// a finite `ν > 0` ([`Error::InvalidInput`]), and the method's own (`tok24` on a model it
    /// does not hold, [`Error::OutOfDomain`]).
    pub fn shade(&self, f: &Frame<f64>, o: Vec3<f64>, mat: &Prepared) -> Result<Rgb> {
        match self.method.info().kernel {
            Kernel::Whole(shade) => Ok(shade(f, o, mat, self.sgs, self.lights, self.warp)),
            Kernel::PerLight(terms) => self.shade_per_light(terms, f, o, mat),
        }
    }

    fn shade_per_light(
        &self,
        terms: LightTermsFn,
        f: &Frame<f64>,
        o: Vec3<f64>,
        mat: &Prepared,
    ) -> Result<Rgb> {
        let mut out = [0.0; 3];
        let local_o = f.to_local(o);
        if local_o.z <= 0.0 {
            // Below the surface: black, directional lights included (as `shade_asg`).
            return Ok(out);
        }
        let m = &mat.material;
        let pt = Point { mat, o: local_o };
        let fraction = self.pixel_cull;
        let mut total = 0.0;
        for sg in self.sgs {
            let p = f.to_local(sg.axis);
            if fraction > 0.0 && lobe_bound(mat, local_o.z, p.z, sg) <= fraction * total {
                continue;
            }
            check_sg_light(p, sg.nu)?;
            let t = terms(&pt, p, sg.nu)?;
            for k in 0..3 {
                let spec = match m.fresnel {
                    Some(f0) => f0[k] * t.a + (1.0 - f0[k]) * t.b,
                    None => t.a,
                };
                let v = sg.c[k] * (m.specular[k] * spec + m.diffuse[k] / PI * t.diffuse);
                out[k] += v;
                total += v;
            }
        }
        add_lights(&mut out, f, o, mat, self.lights);
        Ok(out)
    }
}

/// [`LightTerms`] of the unit SG light `exp(2ν(v·p − 1))` (`p` local, unit) at a point by a
/// per-light `method`, the light checked first ([`Error::InvalidInput`] for a non-unit axis or
/// `ν` not finite and > 0). A whole-point method (`paper`) has no such split: an error.
pub fn light_terms(
    method: ShadingMethod,
    pt: &Point<'_>,
    p: Vec3<f64>,
    nu: f64,
) -> Result<LightTerms> {
    check_sg_light(p, nu)?;
    match method.info().kernel {
        Kernel::PerLight(terms) => terms(pt, p, nu),
        Kernel::Whole(_) => Err(Error::invalid(
            "method",
            format!(
                "{} has no per-light split (shade_point runs it whole)",
                method.name()
            ),
        )),
    }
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
    smith_g1(&rough, &super::material::local_frame(), o).max(1e-6)
}

/// The lobes brightest first (by their integral summed over the channels), the order in which
/// per-pixel culling ([`Shading::shade`]) works best.
pub fn order_for_culling(sgs: &[RgbSg]) -> Vec<RgbSg> {
    let energy = |s: &RgbSg| s.c.iter().sum::<f64>() * one_minus_exp_over(4.0 * s.nu);
    let mut v = sgs.to_vec();
    v.sort_by(|a, b| energy(b).total_cmp(&energy(a)));
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    const LAYOUT: &str = include_str!("../../glsl/shading_layout.glsl");
    const SHADING: &str = include_str!("../../glsl/shading.glsl");
    /// The files with the methods' GLSL functions: shading.glsl and what it includes for them.
    const METHOD_FILES: [&str; 2] = [SHADING, include_str!("../../glsl/fast.glsl")];

    /// `ASG_METHOD_<NAME>` of a method.
    fn glsl_constant(m: ShadingMethod) -> String {
        format!("ASG_METHOD_{}", m.name().to_uppercase().replace('-', "_"))
    }

    /// Names are unique and round-trip; the defaults have GPU kernels.
    #[test]
    fn names_and_defaults() {
        for m in ShadingMethod::ALL {
            assert_eq!(ShadingMethod::from_name(m.name()), Some(m));
        }
        let mut names: Vec<_> = ShadingMethod::ALL.iter().map(|m| m.name()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), ShadingMethod::ALL.len());
        assert_eq!(ShadingMethod::ALL[0], ShadingMethod::ACCURATE);
        assert!(ShadingMethod::ACCURATE.gpu_value().is_some());
        assert!(ShadingMethod::ENGINE.gpu_value().is_some());
        assert_eq!(ShadingMethod::from_name("fresnel"), None);
    }

    /// The table's GPU values are the GLSL constants `ASG_METHOD_<NAME>` of
    /// `glsl/shading_layout.glsl` (each once, distinct), a method without a GPU kernel has none,
    /// `ASG_METHOD`'s default is [`ShadingMethod::ENGINE`]'s, and each GPU method's function is
    /// defined in `glsl/shading.glsl` or `glsl/fast.glsl`, a per-light one dispatched by
    /// `asg_light_terms`.
    #[test]
    fn glsl_constants_and_functions_match_the_table() {
        let mut values = Vec::new();
        for m in ShadingMethod::ALL {
            let name = glsl_constant(m);
            let lines: Vec<&str> = LAYOUT
                .lines()
                .filter(|l| l.starts_with(&format!("const uint {name} ")))
                .collect();
            match m.info().glsl {
                Some(g) => {
                    assert_eq!(
                        lines,
                        [format!("const uint {name} = {}u;", g.value)],
                        "{name}"
                    );
                    values.push(g.value);
                    let def = format!("{}(", g.function);
                    assert!(
                        METHOD_FILES
                            .iter()
                            .flat_map(|f| f.lines())
                            .any(|l| !l.starts_with(' ') && l.contains(&def)),
                        "{} is not defined in shading.glsl or fast.glsl",
                        g.function
                    );
                    if m.per_light() {
                        let arm = format!(
                            "if (ASG_METHOD == {name}) {{\n        return {}(c, diffuse);",
                            g.function
                        );
                        assert!(SHADING.contains(&arm), "asg_light_terms lacks {name}");
                    }
                }
                None => assert!(lines.is_empty(), "{name} defined for a CPU-only method"),
            }
        }
        let n = values.len();
        values.sort_unstable();
        values.dedup();
        assert_eq!(values.len(), n, "two methods share a value");
        let default = format!(
            "layout(constant_id = 12) const uint ASG_METHOD = {}; \\",
            glsl_constant(ShadingMethod::ENGINE)
        );
        assert!(
            LAYOUT.contains(&default),
            "ASG_METHOD's default is not ENGINE's"
        );
    }
}

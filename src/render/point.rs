//! Shading one point under SG lights, light by light (docs/math.md §6.3): the radiance leaving
//! towards `o` from a point with shading frame `[t, b, n]`,
//! `∫ L(i) f(i, o) (n·i)⁺ di` over the SG lights plus the directional lights, by any
//! [`ShadingMethod`] ([`shade_point`], `asg eval`'s `shade`; its GPU twin is
//! `render::point_gpu::ShadePoints`).
//!
//! The per-light methods split a light's specular part by Schlick's Fresnel,
//! `F = F0 + (1 − F0) m(o·h)` with `m = (1 − o·h)⁵`, into `F0·A + (1 − F0)·B` ([`LightTerms`], by
//! [`light_terms`]), so the three channels cost one integration; the diffuse part is
//! `k_d/π · ∫ L (n·i)⁺ di`.

use crate::error::Result;
use crate::math::{Frame, Vec3};

pub use super::integrand::{check_sg_light, check_view, diffuse_integral, LightTerms, Point};
use super::material::Prepared;
pub use super::method::light_terms;
use super::method::{Shading, ShadingMethod};
use super::scene::Light;
use super::sgfit::RgbSg;
use super::shade::Rgb;

/// The radiance leaving towards `o` (module docs) under the SG lights `sgs` (contract convention
/// `c·exp(2ν(v·p − 1))`) and the directional `lights`, by `method` ([`Shading::shade`], `paper`
/// with the full warp); `o` is normalised first.
///
/// Errors: a zero or non-finite `o`, `tok24` on a model it does not hold, an invalid light lobe
/// ([`crate::Error::InvalidInput`] or [`crate::Error::OutOfDomain`]). `o` below the surface
/// (`n·o ≤ 0`) gives black (plus nothing: directional lights need `n·o > 0` too).
///
/// ```
/// use asg::math::{Frame, Vec3};
/// use asg::render::material::Prepared;
/// use asg::render::method::ShadingMethod;
/// use asg::render::point::shade_point;
/// use asg::render::scene::Scene;
/// use asg::render::sgfit::RgbSg;
///
/// let mat = Prepared::new(&Scene::default_scene(1, 1).materials[0])?;
/// let sgs = [RgbSg::new(Vec3::new(0.0, 0.6, 0.8), 20.0, [1.0; 3])?];
/// let f = Frame::from_unit_axis(Vec3::new(0.0, 0.0, 1.0));
/// let o = Vec3::new(0.0, -0.6, 0.8);
/// let truth = shade_point(ShadingMethod::Reference, &f, o, &mat, &sgs, &[])?;
/// let ours = shade_point(ShadingMethod::ACCURATE, &f, o, &mat, &sgs, &[])?;
/// assert!((ours[0] / truth[0] - 1.0).abs() < 1e-2);
/// # Ok::<(), asg::Error>(())
/// ```
pub fn shade_point(
    method: ShadingMethod,
    frame: &Frame<f64>,
    o: Vec3<f64>,
    mat: &Prepared,
    sgs: &[RgbSg],
    lights: &[Light],
) -> Result<Rgb> {
    check_view(o)?;
    Shading::new(method, sgs, lights).shade(frame, o.normalize(), mat)
}

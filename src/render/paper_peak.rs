//! The `paper-peak` shading method: the paper's warped lobes with the Laplace ASG·SG inner product
//! ([`crate::math::inner::laplace_sg_peak`]) and the factors (Fresnel, shadowing, the BRDF
//! denominator, the cosine) at the peak of each product of a warped lobe and the light instead
//! of at the lobe centre, light by light ([`light_terms`]); its diffuse is [`diffuse_integral`](super::integrand::diffuse_integral).
//! CPU only.

use crate::error::Result;
use crate::math::brdf::smith_g1;
use crate::math::inner::laplace_sg_peak;
use crate::math::ndf::NdfModel;
use crate::math::warp::{warp, WarpMethod};
use crate::math::{Sg, Vec3};

use super::integrand::{identity, schlick_weight, LightTerms, Point};

/// [`LightTerms`] of the unit SG light `exp(2ν(v·p − 1))` (`p` local, unit) by `paper-peak`:
/// `(a, b)` by [`specular`], the diffuse by [`diffuse_integral`](super::integrand::diffuse_integral) (where the material has one).
pub fn light_terms(pt: &Point<'_>, p: Vec3<f64>, nu: f64) -> Result<LightTerms> {
    let (a, b) = specular(pt, p, nu)?;
    Ok(LightTerms {
        a,
        b,
        diffuse: pt.diffuse(p, nu),
    })
}

/// `(a, b)` of [`LightTerms`] by the paper's warped lobes, each against the light by the Laplace
/// inner product, with the factors at the product's peak `i = v*`, `h = normalize(i + o)`:
/// `G1(i) G1(o)/(4 n·o)` (Beckmann, GGX; 1 without shadowing) or Ashikhmin–Shirley's
/// `(n·i)/(4 (o·h) max(n·i, n·o))`, and the Fresnel weight `m(o·h)`; a peak below the horizon
/// contributes nothing.
pub fn specular(pt: &Point<'_>, p: Vec3<f64>, nu: f64) -> Result<(f64, f64)> {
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

//! The `tok24` shading method: Tokuyoshi et al. 2024's SG lighting for GGX (docs/math.md §6.3b),
//! the determinant of `S` corrected, light by light ([`light_terms`]); its diffuse is
//! [`diffuse_integral`](super::integrand::diffuse_integral). CPU only.

use std::f64::consts::PI;

use crate::error::{Error, Result};
use crate::math::ndf::NdfModel;
use crate::math::Vec3;

use super::integrand::{schlick_weight, LightTerms, Point};

/// [`LightTerms`] of the unit SG light `exp(2ν(v·p − 1))` (`p` local, unit) by `tok24`:
/// `(a, b)` by [`specular`], the diffuse by [`diffuse_integral`](super::integrand::diffuse_integral) (where the material has one).
/// Errors: [`Error::OutOfDomain`] for a model `tok24` does not hold.
pub fn light_terms(pt: &Point<'_>, p: Vec3<f64>, nu: f64) -> Result<LightTerms> {
    let (a, b) = specular(pt, p, nu)?;
    Ok(LightTerms {
        a,
        b,
        diffuse: pt.diffuse(p, nu),
    })
}

/// The vMF hemispherical integral fraction of docs/math.md §6.3b step 4: the share of a vMF of
/// sharpness `s` whose axis makes `cos θ` with the pole that lies above the horizon.
fn vmf_hemispherical(cos: f64, s: f64) -> f64 {
    let steep = s * ((0.5 * s + 0.6517) / ((s + 1.3418) * s + 7.2217)).sqrt();
    let lerp = if steep > 0.0 {
        0.5 + 0.5 * libm::erf(steep * cos) / libm::erf(steep)
    } else {
        0.5 + 0.5 * cos
    };
    let e = (-s).exp();
    (e + (1.0 - e) * lerp) / (e + 1.0)
}

/// Tokuyoshi et al. 2024 (docs/math.md §6.3b) for GGX with Smith shadowing, the determinant of
/// `S` corrected (`P_x j22 + P_y j11`); Fresnel (not in the paper) at `h = normalize(o + p)`.
/// Returns `(a, b)` of [`LightTerms`].
pub fn specular(pt: &Point<'_>, p: Vec3<f64>, nu: f64) -> Result<(f64, f64)> {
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

//! The `reference` shading method: ground truth for one point under one SG light, the true BRDF
//! times the true SG light integrated over the sphere by the adaptive quadrature of
//! [`crate::reference::sphere`] (hints only steer it), f64, CPU only ([`light_terms`]).

use crate::error::Result;
use crate::math::warp::{warp, WarpMethod};
use crate::math::{Frame, Sg, Vec3};
use crate::reference;
use crate::reference::sphere::{find_peak, integrate, width_of_bandwidth, Hint, Tolerance};

use super::integrand::{identity, schlick_weight, specular_integrand, LightTerms, Point};

/// [`LightTerms`] of the unit SG light `exp(2ν(v·p − 1))` (`p` local, unit) by quadrature
/// ([`reference_terms`]). Errors: an invalid light ([`Error::InvalidInput`]).
///
/// [`Error::InvalidInput`]: crate::error::Error::InvalidInput
pub fn light_terms(pt: &Point<'_>, p: Vec3<f64>, nu: f64) -> Result<LightTerms> {
    let with_diffuse = pt.mat.material.diffuse.iter().any(|&d| d > 0.0);
    let with_b = pt.mat.material.fresnel.is_some();
    reference_terms(pt, p, nu, with_b, with_diffuse)
}

/// Ground truth: [`LightTerms`] by [`integrate`] over the sphere, steered by hints at the light,
/// at the warped NDF lobes (peak, band), at the horizon and at the integrand's own peak.
pub fn reference_terms(
    pt: &Point<'_>,
    p: Vec3<f64>,
    nu: f64,
    with_b: bool,
    with_diffuse: bool,
) -> Result<LightTerms> {
    let n = Vec3::new(0.0, 0.0, 1.0);
    let sg = Sg::new(p, nu, 1.0)?;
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
    Ok(LightTerms { a, b, diffuse })
}

//! Inner products `∫ f(v) g(v) dv` of ASGs and SGs (docs/math.md §5).
//!
//! ```
//! use asg::math::inner::{inner_asg_sg, inner_sg_sg};
//! use asg::{reference, Asg, Frame, Sg, Vec3};
//!
//! let z = Vec3::new(0.0, 0.0, 1.0);
//! // SG·SG is exact, also for sharp lobes (no sinh(r), no e^{s}).
//! let t = 0.01f64;
//! let a = Sg::new(z, 5e3, 1.0)?;
//! let b = Sg::new(Vec3::new(0.0, t.sin(), t.cos()), 4e3, 2.0)?;
//! let truth = reference::inner_sg_sg(&a, &b).value;
//! assert!((inner_sg_sg(&a, &b)? / truth - 1.0).abs() < 1e-8);
//!
//! // ASG·SG: the convolution evaluated at the SG's axis; close near the lobe for sharp lights…
//! let g = Asg::new(Frame::from_axis(z)?, 10.0, 1.0, 1.0)?;
//! let near = Sg::new(z, 100.0, 1.0)?;
//! let truth = reference::inner_asg_sg(&g, &near).value;
//! assert!((inner_asg_sg(&g, &near)? / truth - 1.0).abs() < 6e-3); // measured 4.5e-3
//! // …and exactly 0 behind it, where the truth is not (docs/math.md §5).
//! let s = 95f64.to_radians();
//! let behind = Sg::new(Vec3::new(s.sin(), 0.0, s.cos()), 1.0, 1.0)?;
//! assert_eq!(inner_asg_sg(&g, &behind)?, 0.0);
//! assert!((0.10..0.11).contains(&reference::inner_asg_sg(&g, &behind).value)); // 0.107
//! # Ok::<(), asg::Error>(())
//! ```

use super::convolve::convolve;
use super::integral::{integral, IntegralMethod};
use super::lobe::{Asg, Sg};
use super::product::{product, ProductMethod};
use super::real::{Real, Vec3};
use crate::error::{Error, Result};

/// `⟨G, H⟩ ≈ (G ⋆ H)(p)`: the convolution of docs/math.md §4 evaluated at the SG's axis
/// (docs/math.md §5). Within 1–2 % near the ASG axis for ν ≥ 10; exactly 0 for `p·z ≤ 0` where the
/// true value is small but not 0 (documented limitation of the operator).
/// GLSL twin: `asg_inner_sg`.
pub fn inner_asg_sg<T: Real>(asg: &Asg<T>, sg: &Sg<T>) -> Result<T> {
    finite("inner/asg-sg", convolve(asg, sg)?.eval(sg.axis()))
}

/// Passes a finite value on; a value that overflowed the type becomes [`Error::OutOfDomain`].
fn finite<T: Real>(method: &'static str, x: T) -> Result<T> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(Error::OutOfDomain {
            method,
            why: format!("the inner product is {x}: it exceeds the range of the precision"),
        })
    }
}

/// `⟨G1, G2⟩ ≈ ∫ (G1·G2)`: the integral (2) of the product lobe (3) (docs/math.md §5; what the
/// public HLSL implementation does). GLSL twin: `asg_inner_asg`.
pub fn inner_asg_asg<T: Real>(
    a: &Asg<T>,
    b: &Asg<T>,
    product_method: ProductMethod,
    integral_method: IntegralMethod,
) -> Result<T> {
    integral(&product(a, b, product_method), integral_method)
}

/// The exact inner product of two SGs (docs/math.md §5 and 8.9), with sharpness `s_k = 2ν_k` and
/// `r = |s1 p1 + s2 p2|`: `2π c1 c2 e^{r − s1 − s2} (1 − e^{−2r})/r`, in the stable form
/// `r − s1 − s2 = −2 s1 s2 (1 − p1·p2)/(r + s1 + s2)`, `1 − p1·p2 = ½|p1 − p2|²`, and
/// `(1 − e^{−2r})/r = 2·one_minus_exp_over(2r)` (never `sinh(r)` or `e^{s}`).
/// Errors only when the value overflows the precision. GLSL twin: `sg_inner_sg`.
pub fn inner_sg_sg<T: Real>(a: &Sg<T>, b: &Sg<T>) -> Result<T> {
    let (scale, exponent) = inner_sg_sg_terms(a.axis(), a.nu(), b.axis(), b.nu());
    finite(
        "inner/sg-sg",
        scale * (a.log_c() + b.log_c() + exponent).exp(),
    )
}

/// The amplitude-independent part of [`inner_sg_sg`] (docs/math.md §5, 8.9): with `s_k = 2ν_k`
/// and `r = |s1 p1 + s2 p2|`, returns `(4π (1 − e^{−2r})/(2r), r − s1 − s2)`, the exponent in the
/// stable form `−2 s1 s2 (1 − p1·p2)/(r + s1 + s2)`, `1 − p1·p2 = ½|p1 − p2|²`. The shading kernel
/// computes it once for the three channels of an RGB light lobe. GLSL twin: `inner_sg_sg_terms`.
pub fn inner_sg_sg_terms<T: Real>(pa: Vec3<T>, nua: T, pb: Vec3<T>, nub: T) -> (T, T) {
    let two = T::of(2.0);
    let (s1, s2) = (two * nua, two * nub);
    let one_minus_dot = T::of(0.5) * (pa - pb).length_squared();
    let r = (pa * s1 + pb * s2).length();
    let den = r + s1 + s2;
    let exponent = if den > T::zero() {
        -two * s1 * s2 * one_minus_dot / den
    } else {
        T::zero()
    };
    let scale = T::of(4.0) * T::PI() * super::special::one_minus_exp_over(two * r);
    (scale, exponent)
}

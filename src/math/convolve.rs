//! The convolution of an ASG with an SG kernel, approximated by one ASG (docs/math.md §4; the
//! paper's convolution operator, as in BakingLab's `ConvolveASG_SG`).
//!
//! ```
//! use asg::math::convolve::convolve;
//! use asg::{reference, Asg, Frame, Sg, Vec3};
//!
//! let z: Vec3<f64> = Vec3::new(0.0, 0.0, 1.0);
//! let g = Asg::new(Frame::from_axis(z)?, 100.0, 10.0, 1.0)?;
//! let kernel = Sg::new(z, 100.0, 1.0)?; // its axis is ignored: a rotation-invariant kernel
//! let c = convolve(&g, &kernel)?;
//! // Same frame, harmonic bandwidths λν/(λ+ν), μν/(μ+ν).
//! assert_eq!(c.frame(), g.frame());
//! assert!((c.lambda() - 50.0).abs() < 1e-12 && (c.mu() - 1000.0 / 110.0).abs() < 1e-12);
//! // Against the convolution integral by quadrature, at the peak: 2.6e-3 for this
//! // supplemental Fig. 6 triple (docs/math.md §4).
//! let truth = reference::convolve_at(&g, &kernel, z).value;
//! let err = c.eval(z) / truth - 1.0;
//! assert!(err.abs() < 3.2e-3 && err.abs() > 2e-3, "{err}");
//! # Ok::<(), asg::Error>(())
//! ```

use super::lobe::{Asg, Sg};
use super::real::Real;
use crate::error::{Error, Result};

/// `(G ⋆ H)(v) = ∫ G(u) · c_H exp(2ν(u·v − 1)) du ≈ c c_H π/√((λ+ν)(μ+ν)) · G(v; [x,y,z],
/// [λν/(λ+ν), μν/(μ+ν)], 1)` (docs/math.md §4: the tangent-plane Gaussian convolution). The SG is
/// an unnormalised rotation-invariant kernel: its axis is ignored. Reliable (≤ 3 %) for ν ≳ 10.
///
/// Errors with [`Error::OutOfDomain`] when the scale is not finite (ν = 0 with a zero bandwidth).
/// GLSL twin: `asg_convolve_sg`.
pub fn convolve<T: Real>(asg: &Asg<T>, sg: &Sg<T>) -> Result<Asg<T>> {
    let (l, m, nu) = (asg.lambda(), asg.mu(), sg.nu());
    let (ln, mn) = (l + nu, m + nu);
    let log_scale = T::PI().ln() - T::of(0.5) * (ln.ln() + mn.ln());
    if !log_scale.is_finite() {
        return Err(Error::OutOfDomain {
            method: "convolve",
            why: format!("lambda={l}, mu={m}, nu={nu}: (lambda+nu)(mu+nu) = 0 has no finite scale"),
        });
    }
    // b ν / (b + ν) as min · (max / sum): the ratio is in [1/2, 1], so no product overflows
    // (b ν does for b, ν near the type's maximum, which the fuzzer found).
    let harmonic = |b: T, bn: T| {
        if bn > T::zero() {
            b.min(nu) * (b.max(nu) / bn)
        } else {
            T::zero()
        }
    };
    Ok(Asg::from_parts(
        *asg.frame(),
        harmonic(l, ln),
        harmonic(m, mn),
        asg.log_c() + sg.log_c() + log_scale,
    ))
}

//! The diffuse term of `fast` ([`diffuse`]; GLSL twins in `glsl/fast.glsl`): the integral of
//! [`crate::render::integrand::diffuse_integral`] with its pieces where the light's circles lie
//! wholly above or below the horizon in closed form and two panels across it.

use std::f64::consts::PI;

use super::mixture::exp_minus_linear;
use crate::math::special::one_minus_exp_over;
use crate::render::integrand::diffuse_panel;

/// `∫_{u0}^{u1} e^{−su} c(1 − u) du` exactly:
/// `c e^{−s u0} Δ (Δ (e^{−x} − 1 + x)/x² + k (1 − u1))`, `x = sΔ`, `k = (1 − e^{−x})/x`.
fn diffuse_linear(c: f64, s: f64, u0: f64, u1: f64) -> f64 {
    let du = u1 - u0;
    if du.is_nan() || du <= 0.0 {
        return 0.0;
    }
    let x = s * du;
    let k = one_minus_exp_over(x);
    c * (-s * u0).exp() * du * (du * exp_minus_linear(-x) / (x * x) + k * (1.0 - u1))
}

/// The diffuse term of `fast`, `∫ exp(2ν(v·p − 1)) max(n·v, 0) dv` (`p·n = cos γ`; what
/// [`crate::render::integrand::diffuse_integral`] computes to 4e-5): `2π ∫_0^2 e^{−su} A(u) du`
/// (`s = 2ν`, `A` the azimuthal mean of the clamped cosine on the circle `θ` around `p`) in
/// three pieces between `A`'s kinks `u = 1 ∓ sin γ`: where the circle is wholly above the
/// horizon `A = cos γ (1 − u)` exactly (`diffuse_linear`), wholly below it 0, and where it
/// crosses the horizon [`DIFFUSE_PANELS`] panels of `diffuse_panel` (each `sΔ = 4` but the last).
///
/// ```
/// use asg::render::fast::diffuse;
/// use asg::render::integrand::diffuse_integral;
///
/// for (c, nu) in [(0.9, 50.0), (0.1, 5.0), (-0.05, 500.0)] {
///     let (a, b) = (diffuse(c, nu), diffuse_integral(c, nu));
///     assert!((a / b - 1.0).abs() < 1e-3, "{c} {nu}: {a} {b}");
/// }
/// ```
pub fn diffuse(cos_gamma: f64, nu: f64) -> f64 {
    diffuse_with(cos_gamma, nu, DIFFUSE_PANELS)
}

/// Panels of [`diffuse`] across the horizon.
pub const DIFFUSE_PANELS: usize = 2;

fn diffuse_with(cos_gamma: f64, nu: f64, panels: usize) -> f64 {
    let c = cos_gamma.clamp(-1.0, 1.0);
    let sg = (1.0 - c * c).max(0.0).sqrt();
    let s = 2.0 * nu;
    let (ua, ub) = (1.0 - sg, 1.0 + sg);
    let mut sum = if c > 0.0 {
        diffuse_linear(c, s, 0.0, ua)
    } else {
        diffuse_linear(c, s, ub, 2.0)
    };
    let mut u = ua;
    for j in 0..panels {
        if u >= ub {
            break;
        }
        let next = if j + 1 == panels {
            ub
        } else {
            (u + 4.0 / s).min(ub)
        };
        sum += diffuse_panel(c, sg, s, u, next);
        u = next;
    }
    2.0 * PI * sum
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`diffuse`] against [`crate::render::integrand::diffuse_integral`] (itself within 4.3e-5
    /// of quadrature) over `cos γ ∈ [−1, 1]` (401 values) and `ν` from 0.05 to 5e4 (31): measured
    /// worst 1.12e-4 with two panels (at `cos γ = −0.865`, `ν = 2`), 2.1e-3 with one.
    #[test]
    fn diffuse_against_the_integral() {
        use crate::render::integrand::diffuse_integral;
        let worst = |panels| {
            let mut worst = 0.0f64;
            for i in 0..=400 {
                let c = -1.0 + f64::from(i) / 200.0;
                for j in 0..=30 {
                    let nu = 0.05 * 10f64.powf(f64::from(j) / 5.0);
                    let (a, b) = (diffuse_with(c, nu, panels), diffuse_integral(c, nu));
                    if b > 1e-300 {
                        worst = worst.max((a / b - 1.0).abs());
                    }
                }
            }
            worst
        };
        let (two, one) = (worst(DIFFUSE_PANELS), worst(1));
        assert!(two < 2e-4 && two > 5e-5, "{two}");
        assert!(one > 1e-3, "one panel: {one}");
    }

    /// [`diffuse`] against ground truth, the sphere quadrature
    /// `crate::reference::sg_clamped_cosine` (tolerance 1e-9), over `cos γ ∈ [−1, 1]` (41 values)
    /// and `ν` from 0.05 to 5e4 (11), values below 1e-30 left out (sharp lights far below the
    /// horizon, 1e-95 and less, where `diffuse_integral` is as far off): measured worst 7.9e-5 of
    /// 367.
    #[test]
    fn diffuse_against_ground_truth() {
        use crate::math::{Sg, Vec3};
        use crate::reference::{sg_clamped_cosine, Tolerance};
        let tol = Tolerance {
            rel: 1e-9,
            abs: 0.0,
        };
        let n = Vec3::new(0.0, 0.0, 1.0);
        let (mut worst, mut count) = (0.0f64, 0);
        for i in 0..=40 {
            let c = -1.0 + f64::from(i) / 20.0;
            let p = Vec3::new((1.0 - c * c).max(0.0).sqrt(), 0.0, c);
            for j in 0..=10 {
                let nu = 0.05 * 10f64.powf(f64::from(j) * 0.6);
                let truth = sg_clamped_cosine(&Sg::new(p, nu, 1.0).unwrap(), n, tol).value;
                if truth > 1e-30 {
                    worst = worst.max((diffuse(c, nu) / truth - 1.0).abs());
                    count += 1;
                }
            }
        }
        println!("fast::diffuse against ground truth: worst {worst:e} of {count}");
        assert!(
            count > 360 && worst < 2e-4 && worst > 2e-5,
            "{worst} of {count}"
        );
    }
}

//! Small special functions the closed forms need, each in the form that stays accurate in `f32`
//! (docs/math.md §8).

use super::real::Real;

/// `(1 − e^{−k}) / k` for `k ≥ 0`, via `−expm1(−k)/k`, with the limit 1 at `k = 0`
/// (docs/math.md §8.1: the naive form is 4.6 % off in f32 at k = 1e-6).
/// GLSL twin: `one_minus_exp_over` (GLSL has no expm1: a longer series below 0.5, the direct form
/// above, the same function to f32 rounding).
///
/// ```
/// use asg::math::special::one_minus_exp_over;
///
/// // In f32 at k = 1e-6 the naive (1 − e^{−k})/k loses most of its digits to cancellation
/// // (1.3 % off with a correctly rounded `exp`, 4.6 % with numpy's, docs/math.md §8.1).
/// let k = 1e-6f32;
/// let truth = -(-1e-6f64).exp_m1() / 1e-6;
/// let naive = (1.0 - (-k).exp()) / k;
/// assert!((naive as f64 / truth - 1.0).abs() > 1e-2);
/// assert!((one_minus_exp_over(k) as f64 / truth - 1.0).abs() < 2e-7);
/// assert_eq!(one_minus_exp_over(0.0f32), 1.0);
/// ```
pub fn one_minus_exp_over<T: Real>(k: T) -> T {
    if k < T::of(1e-3) {
        // 1 − k/2 + k²/6 − k³/24: the error term k⁴/120 < 1e-14 here.
        T::one() - k * (T::of(0.5) - k * (T::of(1.0 / 6.0) - k * T::of(1.0 / 24.0)))
    } else {
        -(-k).exp_m1() / k
    }
}

/// Exponentially scaled modified Bessel function `i0e(x) = e^{−x} I0(x)` for `x ≥ 0`, by the
/// Abramowitz–Stegun 9.8.1 / 9.8.2 polynomials (max. relative error 4.7e-7, docs/math.md §2.3).
/// GLSL twin: `bessel_i0e`.
pub fn bessel_i0e<T: Real>(x: T) -> T {
    let x = x.abs();
    if x < T::of(3.75) {
        let t = x / T::of(3.75);
        let t2 = t * t;
        let p = T::one()
            + t2 * (T::of(3.5156229)
                + t2 * (T::of(3.0899424)
                    + t2 * (T::of(1.2067492)
                        + t2 * (T::of(0.2659732)
                            + t2 * (T::of(0.0360768) + t2 * T::of(0.0045813))))));
        p * (-x).exp()
    } else {
        let t = T::of(3.75) / x;
        let p = T::of(0.39894228)
            + t * (T::of(0.01328592)
                + t * (T::of(0.00225319)
                    + t * (T::of(-0.00157565)
                        + t * (T::of(0.00916281)
                            + t * (T::of(-0.02057706)
                                + t * (T::of(0.02635537)
                                    + t * (T::of(-0.01647633) + t * T::of(0.00392377))))))));
        p / x.sqrt()
    }
}

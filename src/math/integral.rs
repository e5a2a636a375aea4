//! The integral of an ASG over the sphere (docs/math.md §2; paper Eq. 5, 8, 9; supplemental §2–4).
//!
//! Every method computes `c · I(λ, μ)` where `I` is the integral of the unit-amplitude lobe:
//!
//! | method | formula | worst relative error, λ, μ ∈ [1e-3, 1e6] |
//! |---|---|---|
//! | [`IntegralMethod::Exact`] | hybrid: [`integral_quadrature`] for μ < 8, else [`integral_closed`] with exact F and k3 = λ/μ | ≤ 1e-4 (tested) |
//! | [`IntegralMethod::Closed`] | paper Eq. 9 with exact `F = 2π·i0e(a/2)`, either k3 | large for μ ≪ 1 (invalid there) |
//! | [`IntegralMethod::Paper`] | paper Eq. 9 with the supplemental's printed rational F and k3 | printed F is off by up to 4× (docs/math.md §2.3) |
//! | [`IntegralMethod::Refit`] | Eq. 9 with the same rational form refitted to the exact F, k3 = λ/μ | as Closed, plus 3.5e-4 on F |
//! | [`IntegralMethod::Simple`] | `π/√(λμ)` (large-bandwidth limit) | ≤ e^{−μ}/(1 − e^{−μ}) |
//!
//! The measured numbers are in the README and in `tests/integral.rs`, against `reference`.
//!
//! ```
//! use asg::math::integral::{integral, IntegralMethod};
//! use asg::{reference, Asg, Frame, Vec3};
//!
//! let frame = Frame::from_axis(Vec3::new(0.0, 0.0, 1.0))?;
//! // A sharp lobe integrates to π/√(λμ) up to e^{−μ} (docs/math.md §2.4).
//! let sharp = Asg::new(frame, 1e4, 100.0, 1.0)?;
//! let exact = integral(&sharp, IntegralMethod::Exact)?;
//! assert!((exact / (std::f64::consts::PI / (1e4f64 * 100.0).sqrt()) - 1.0).abs() < 1e-9);
//!
//! // A broad one, against the ground truth (the exact 1-D reduction, docs/math.md §2.1):
//! let broad = Asg::new(frame, 5.0, 1.0, 1.0)?;
//! let truth = reference::integral_1d(5.0, 1.0).value;
//! let err = |m| integral(&broad, m).unwrap() / truth - 1.0;
//! assert!(err(IntegralMethod::Exact).abs() < 1e-4);
//! // The supplemental's printed rational F is 15 % off here (docs/math.md §2.3, 2.5).
//! assert!((0.13..0.17).contains(&err(IntegralMethod::Paper)));
//! # Ok::<(), asg::Error>(())
//! ```

use super::lobe::Asg;
use super::real::Real;
use super::special::{bessel_i0e, one_minus_exp_over};
use crate::error::{Error, Result};

/// The choice of `k3` in the supplemental's Eq. 7 fit `1/k(φ) ≈ k1 + k2 e^{−k3 cos²φ}`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum K3 {
    /// `k3 = (λ − μ)/μ`, as printed in the supplemental §3 (and used by every public implementation).
    Printed,
    /// `k3 = λ/μ`, what the supplemental's own condition (preserve the second derivative of `1/k`
    /// at φ = π/2) actually gives (docs/math.md §2.2, "Surprise 1"); slightly better.
    Curvature,
}

/// How to integrate an ASG; see the module table.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum IntegralMethod {
    /// The hybrid of docs/math.md §2.5: accurate to 1e-4 for every λ, μ (the default).
    Exact,
    /// Paper Eq. 9 with the exact F and the given k3. Invalid for μ ≪ 1.
    Closed(K3),
    /// Paper Eq. 9 with the supplemental's printed rational F (Eq. 8) and printed k3, kept to
    /// reproduce the paper. The printed constants do not approximate F: the ratio to the exact F
    /// falls to 0.64 at a = 2 and to 1/4 as a → ∞, giving +15 % integral error at (λ, μ) = (5, 1).
    Paper,
    /// Paper Eq. 9 with the rational form refitted to the exact F (docs/math.md §2.3) and k3 = λ/μ:
    /// no Bessel function, accuracy close to [`IntegralMethod::Closed`].
    Refit,
    /// `π / √(λμ)` (docs/math.md §2.4).
    Simple,
}

impl IntegralMethod {
    /// Every method, for listings and sweeps.
    pub const ALL: [IntegralMethod; 6] = [
        IntegralMethod::Exact,
        IntegralMethod::Closed(K3::Printed),
        IntegralMethod::Closed(K3::Curvature),
        IntegralMethod::Paper,
        IntegralMethod::Refit,
        IntegralMethod::Simple,
    ];
    /// The method's name in `asg eval` requests.
    pub fn name(self) -> &'static str {
        match self {
            IntegralMethod::Exact => "exact",
            IntegralMethod::Closed(K3::Printed) => "closed",
            IntegralMethod::Closed(K3::Curvature) => "closed-k3",
            IntegralMethod::Paper => "paper",
            IntegralMethod::Refit => "refit",
            IntegralMethod::Simple => "simple",
        }
    }
    /// The method with the given name (see [`IntegralMethod::name`]).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// The supplemental's printed constants of Eq. 8 (p1..p4, q1..q4).
pub const F_PAPER: [f64; 8] = [0.7846, 3.185, 8.775, 51.51, 0.2126, 0.808, 1.523, 1.305];
/// The same rational form refitted to the exact F (docs/math.md §2.3: max. rel. error 3.5e-4).
pub const F_REFIT: [f64; 8] = [
    12.566, 32.571, 107.86, 529.53, 2.0344, 9.039, 16.059, 13.415,
];

/// `F(a) = ∫_0^{2π} exp(−a cos²φ) dφ = 2π · i0e(a/2)` (supplemental §4 definition; the identity is
/// docs/math.md §2.2). GLSL twin: `f_exact`.
pub fn f_exact<T: Real>(a: T) -> T {
    T::of(2.0) * T::PI() * bessel_i0e(a * T::of(0.5))
}

/// The rational form of supplemental Eq. 8, `sqrt((p1a³+p2a²+p3a+p4)/(a⁴+q1a³+q2a²+q3a+q4))`,
/// evaluated in `t = 1/a` for `a ≥ 1` so that `a⁴` never overflows (docs/math.md §8.3).
pub fn f_rational<T: Real>(a: T, c: &[f64; 8]) -> T {
    let [p1, p2, p3, p4, q1, q2, q3, q4] = c.map(T::of);
    if a < T::one() {
        let num = ((p1 * a + p2) * a + p3) * a + p4;
        let den = (((a + q1) * a + q2) * a + q3) * a + q4;
        (num / den).sqrt()
    } else {
        let t = T::one() / a;
        let num = t * (p1 + t * (p2 + t * (p3 + t * p4)));
        let den = T::one() + t * (q1 + t * (q2 + t * (q3 + t * q4)));
        (num / den).sqrt()
    }
}

/// The printed rational F of supplemental Eq. 8 ([`F_PAPER`]). GLSL twin: `f_paper`.
pub fn f_paper<T: Real>(a: T) -> T {
    f_rational(a, &F_PAPER)
}

/// The refitted rational F ([`F_REFIT`]). GLSL twin: `f_refit`.
pub fn f_refit<T: Real>(a: T) -> T {
    f_rational(a, &F_REFIT)
}

/// `π / √(λμ)`, the unit-amplitude integral for large bandwidths (docs/math.md §2.4).
/// GLSL twin: `integral_simple`.
pub fn integral_simple<T: Real>(lambda: T, mu: T) -> T {
    T::PI() / (lambda * mu).sqrt()
}

/// Paper Eq. 9 (docs/math.md §2.2) for unit amplitude, with bandwidths sorted so that λ ≥ μ:
/// `π/√(λμ) − e^{−μ}/(2λ) · [F(λ−μ) + ((λ−μ)/μ) · F(λ−μ+k3)]`. Invalid for μ ≪ 1 (2.5).
/// GLSL twin: `integral_closed`.
pub fn integral_closed<T: Real>(lambda: T, mu: T, k3: K3, f: impl Fn(T) -> T) -> T {
    let (l, m) = (lambda.max(mu), lambda.min(mu));
    let a = l - m;
    let k3 = match k3 {
        K3::Printed => a / m,
        K3::Curvature => l / m,
    };
    T::PI() / (l * m).sqrt() - (-m).exp() / (T::of(2.0) * l) * (f(a) + (a / m) * f(a + k3))
}

/// 8-point Gauss–Legendre nodes on [−1, 1] (positive half) and weights.
const GL8: [(f64, f64); 4] = [
    (0.183_434_642_495_65, 0.362_683_783_378_362),
    (0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_5),
    (0.960_289_856_497_536_3, 0.101_228_536_290_376_3),
];

/// The fallback quadrature of docs/math.md §2.5 (from the exact form of 2.1):
/// `I = π ∫_0^1 e^{−μ t} i0e(β t) dt`, β = (λ−μ)/2 (λ ≥ μ), split at `t1 = min(1, 16/β)`,
/// `t = s²` on each piece, 8-point Gauss–Legendre per piece. Exact in the limits μ → 0 (the Bessel
/// form) and λ = μ. GLSL twin: `integral_quadrature`.
pub fn integral_quadrature<T: Real>(lambda: T, mu: T) -> T {
    let (l, m) = (lambda.max(mu), lambda.min(mu));
    let beta = T::of(0.5) * (l - m);
    let t1 = if beta * T::of(1.0 / 16.0) > T::one() {
        T::of(16.0) / beta
    } else {
        T::one()
    };
    let gauss = |s0: T, s1: T| -> T {
        let (mid, half) = (T::of(0.5) * (s0 + s1), T::of(0.5) * (s1 - s0));
        let g = |s: T| {
            let t = s * s;
            T::of(2.0) * s * (-m * t).exp() * bessel_i0e(beta * t)
        };
        let mut sum = T::zero();
        for (x, w) in GL8 {
            let (x, w) = (T::of(x), T::of(w));
            sum = sum + w * (g(mid - half * x) + g(mid + half * x));
        }
        sum * half
    };
    let piece = |t0: T, t1: T| -> T {
        let (s0, s1) = (t0.sqrt(), t1.sqrt());
        let sm = T::of(0.5) * (s0 + s1);
        gauss(s0, sm) + gauss(sm, s1)
    };
    let mut total = piece(T::zero(), t1);
    if t1 < T::one() {
        total = total + piece(t1, T::one());
    }
    T::PI() * total
}

/// Below this μ the hybrid uses the quadrature; above it, the closed form (docs/math.md §2.5 uses
/// 5 with a coarser quadrature; measured here: the closed form with k3 = λ/μ is within 2.3e-6 for
/// μ ≥ 8, the quadrature within 4e-5 for μ ≤ 10).
pub const HYBRID_MU: f64 = 8.0;

/// The hybrid "exact" unit-amplitude integral of docs/math.md §2.5: [`integral_quadrature`] for
/// μ < [`HYBRID_MU`], else [`integral_closed`] with the exact F and k3 = λ/μ. GLSL twin: `integral_exact`.
pub fn integral_exact<T: Real>(lambda: T, mu: T) -> T {
    if lambda.min(mu) < T::of(HYBRID_MU) {
        integral_quadrature(lambda, mu)
    } else {
        integral_closed(lambda, mu, K3::Curvature, f_exact)
    }
}

/// The unit-amplitude integral `I(λ, μ)` by the given method (no domain checks).
pub fn unit_integral<T: Real>(lambda: T, mu: T, method: IntegralMethod) -> T {
    match method {
        IntegralMethod::Exact => integral_exact(lambda, mu),
        IntegralMethod::Closed(k3) => integral_closed(lambda, mu, k3, f_exact),
        IntegralMethod::Paper => integral_closed(lambda, mu, K3::Printed, f_paper),
        IntegralMethod::Refit => integral_closed(lambda, mu, K3::Curvature, f_refit),
        IntegralMethod::Simple => integral_simple(lambda, mu),
    }
}

/// `∫_{S²} G(v) dv` of an ASG by the given method (paper Eq. 5/9, docs/math.md §2).
///
/// Errors with [`Error::OutOfDomain`] when the method's formula has no finite value there (the
/// closed forms and `simple` at μ = 0) or the result overflows; the zero lobe integrates to 0.
pub fn integral<T: Real>(asg: &Asg<T>, method: IntegralMethod) -> Result<T> {
    if asg.is_zero() {
        return Ok(T::zero());
    }
    let unit = unit_integral(asg.lambda(), asg.mu(), method);
    if !unit.is_finite() || unit < T::zero() {
        return Err(Error::OutOfDomain {
            method: method.name(),
            why: format!(
                "no finite integral for lambda={}, mu={}: the closed forms need mu > 0 (and are \
                 invalid for mu << 1); use method \"exact\"",
                asg.lambda(),
                asg.mu()
            ),
        });
    }
    let value = unit * asg.c();
    if !value.is_finite() {
        return Err(Error::OutOfDomain {
            method: method.name(),
            why: format!(
                "the integral (log c = {}) exceeds the range of the precision",
                asg.log_c()
            ),
        });
    }
    Ok(value)
}

/// The exact integral of an SG, `c · π (1 − e^{−4ν})/ν` (docs/math.md §1.2), stable for ν → 0.
/// GLSL twin: `sg_integral`.
pub fn sg_integral<T: Real>(sg: &super::lobe::Sg<T>) -> T {
    T::of(4.0) * T::PI() * one_minus_exp_over(T::of(4.0) * sg.nu()) * sg.c()
}

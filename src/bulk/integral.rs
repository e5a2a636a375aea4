//! Bulk ASG integrals (docs/math.md §2): lane twins of the functions of
//! [`crate::math::integral`], the same operations in the same order, with the vectorised `exp`
//! and FMA in the polynomials where the CPU has it. Branches become selects; a branch is computed
//! only when some lane of the block takes it.

use core::mem::MaybeUninit;

use super::eval::LobeLanes;
use super::exp::exp;
use super::lanes::{block, lanes_of, F};
use super::{same_len, Bulk, Kernel};
use crate::error::Result;
use crate::math::integral::{integral, IntegralMethod, F_PAPER, F_REFIT, HYBRID_MU, K3};
use crate::math::Asg;

const PI: f32 = core::f32::consts::PI;

/// Lane twin of [`crate::math::special::bessel_i0e`] (Abramowitz–Stegun 9.8.1 / 9.8.2), for
/// `x ≥ 0`.
#[allow(clippy::excessive_precision)] // the constants of math::special, digit for digit
#[inline(always)]
fn bessel_i0e<const N: usize, const FMA: bool>(x: F<N>) -> F<N> {
    // Both branches in every lane (straight-line code vectorises; behind an `if any` LLVM left
    // the far branch scalar inside the quadrature loop), each on a harmless input in the other
    // branch's lanes (an `exp` that underflows costs a microcode assist for the whole vector).
    let small = x.lt(3.75);
    let xs = small.select(x, 0.0);
    let t = xs / 3.75;
    let t2 = t * t;
    let p = F::splat(0.0045813)
        .mul_add::<FMA>(t2, 0.0360768)
        .mul_add::<FMA>(t2, 0.2659732)
        .mul_add::<FMA>(t2, 1.2067492)
        .mul_add::<FMA>(t2, 3.0899424)
        .mul_add::<FMA>(t2, 3.5156229)
        .mul_add::<FMA>(t2, 1.0);
    let near = p * exp::<N, FMA>(-xs);
    let xl = small.select(F::splat(3.75), x);
    let t = F::splat(3.75) / xl;
    let p = F::splat(0.00392377)
        .mul_add::<FMA>(t, -0.01647633)
        .mul_add::<FMA>(t, 0.02635537)
        .mul_add::<FMA>(t, -0.02057706)
        .mul_add::<FMA>(t, 0.00916281)
        .mul_add::<FMA>(t, -0.00157565)
        .mul_add::<FMA>(t, 0.00225319)
        .mul_add::<FMA>(t, 0.01328592)
        .mul_add::<FMA>(t, 0.39894228);
    let far = p / xl.sqrt();
    small.select(near, far)
}

/// Lane twin of [`crate::math::integral::f_exact`]: `2π · i0e(a/2)`.
#[inline(always)]
fn f_exact<const N: usize, const FMA: bool>(a: F<N>) -> F<N> {
    bessel_i0e::<N, FMA>(a * 0.5) * (2.0 * PI)
}

/// Lane twin of [`crate::math::integral::f_rational`] (both branches, selected on `a < 1`).
#[inline(always)]
fn f_rational<const N: usize, const FMA: bool>(a: F<N>, c: &[f64; 8]) -> F<N> {
    let [p1, p2, p3, p4, q1, q2, q3, q4] = c.map(|x| x as f32);
    let num = a
        .mul_add::<FMA>(p1, p2)
        .mul_add::<FMA>(a, p3)
        .mul_add::<FMA>(a, p4);
    let den = (a + q1)
        .mul_add::<FMA>(a, q2)
        .mul_add::<FMA>(a, q3)
        .mul_add::<FMA>(a, q4);
    let below = (num / den).sqrt();
    let t = F::splat(1.0) / a;
    let num = t
        .mul_add::<FMA>(p4, p3)
        .mul_add::<FMA>(t, p2)
        .mul_add::<FMA>(t, p1)
        * t;
    let den = t
        .mul_add::<FMA>(q4, q3)
        .mul_add::<FMA>(t, q2)
        .mul_add::<FMA>(t, q1)
        .mul_add::<FMA>(t, 1.0);
    let above = (num / den).sqrt();
    a.lt(1.0).select(below, above)
}

/// Which F the closed form uses.
#[derive(Clone, Copy)]
enum Fk {
    Exact,
    Rational(&'static [f64; 8]),
}

/// Lane twin of [`crate::math::integral::integral_closed`] (paper Eq. 9, bandwidths sorted).
#[inline(always)]
fn integral_closed<const N: usize, const FMA: bool>(lambda: F<N>, mu: F<N>, k3: K3, f: Fk) -> F<N> {
    let sorted = lambda.ge(mu);
    let (l, m) = (sorted.select(lambda, mu), sorted.select(mu, lambda));
    let a = l - m;
    let k3 = match k3 {
        K3::Printed => a / m,
        K3::Curvature => l / m,
    };
    let (fa, fk) = match f {
        Fk::Exact => (f_exact::<N, FMA>(a), f_exact::<N, FMA>(a + k3)),
        Fk::Rational(c) => (f_rational::<N, FMA>(a, c), f_rational::<N, FMA>(a + k3, c)),
    };
    F::splat(PI) / (l * m).sqrt() - exp::<N, FMA>(-m) / (l * 2.0) * (fa + (a / m) * fk)
}

/// The 8-point Gauss–Legendre rule of [`crate::math::integral::integral_quadrature`] (positive
/// nodes, weights; the same f64 constants, rounded to f32 where used).
const GL8: [(f64, f64); 4] = [
    (0.183_434_642_495_65, 0.362_683_783_378_362),
    (0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_5),
    (0.960_289_856_497_536_3, 0.101_228_536_290_376_3),
];

/// The quadrature's integrand in `t = s²`: `2s · e^{−μ t} · i0e(β t)`.
#[inline(always)]
fn integrand<const N: usize, const FMA: bool>(s: F<N>, m: F<N>, beta: F<N>) -> F<N> {
    let t = s * s;
    s * 2.0 * exp::<N, FMA>(-m * t) * bessel_i0e::<N, FMA>(beta * t)
}

/// 8-point Gauss–Legendre of [`integrand`] over `[s0, s1]`.
#[inline(always)]
fn gauss<const N: usize, const FMA: bool>(s0: F<N>, s1: F<N>, m: F<N>, beta: F<N>) -> F<N> {
    let (mid, half) = ((s0 + s1) * 0.5, (s1 - s0) * 0.5);
    let mut sum = F::splat(0.0);
    for (x, w) in GL8 {
        let (x, w) = (x as f32, w as f32);
        let pair = integrand::<N, FMA>(mid - half * x, m, beta)
            + integrand::<N, FMA>(mid + half * x, m, beta);
        sum = sum + pair * w;
    }
    sum * half
}

/// One piece `[t0, t1]` of the quadrature: `s = √t`, two Gauss rules.
#[inline(always)]
fn piece<const N: usize, const FMA: bool>(t0: F<N>, t1: F<N>, m: F<N>, beta: F<N>) -> F<N> {
    let (s0, s1) = (t0.sqrt(), t1.sqrt());
    let sm = (s0 + s1) * 0.5;
    gauss::<N, FMA>(s0, sm, m, beta) + gauss::<N, FMA>(sm, s1, m, beta)
}

/// Lane twin of [`crate::math::integral::integral_quadrature`] (docs/math.md §2.5); the second
/// piece is added where `t1 < 1`.
#[inline(always)]
fn integral_quadrature<const N: usize, const FMA: bool>(lambda: F<N>, mu: F<N>) -> F<N> {
    let sorted = lambda.ge(mu);
    let (l, m) = (sorted.select(lambda, mu), sorted.select(mu, lambda));
    let beta = (l - m) * 0.5;
    let split = (beta * (1.0 / 16.0)).gt(1.0);
    let t1 = split.select(F::splat(16.0) / beta, 1.0);
    let mut total = piece::<N, FMA>(F::splat(0.0), t1, m, beta);
    let second = t1.lt(1.0);
    if second.any() {
        total = second.select(total + piece::<N, FMA>(t1, F::splat(1.0), m, beta), total);
    }
    total * PI
}

/// Lane twin of [`crate::math::integral::unit_integral`].
#[inline(always)]
fn unit_integral<const N: usize, const FMA: bool>(
    lambda: F<N>,
    mu: F<N>,
    method: IntegralMethod,
) -> F<N> {
    match method {
        IntegralMethod::Exact => {
            let quad = lambda.ge(mu).select(mu, lambda).lt(HYBRID_MU as f32);
            // Each branch sees harmless bandwidths in the other branch's lanes (no second
            // quadrature piece, no underflow).
            let q = if quad.any() {
                let one = F::splat(1.0);
                integral_quadrature::<N, FMA>(quad.select(lambda, one), quad.select(mu, one))
            } else {
                F::splat(0.0)
            };
            let c = if quad.not().any() {
                let (l, m) = (
                    quad.select(F::splat(16.0), lambda),
                    quad.select(F::splat(16.0), mu),
                );
                integral_closed::<N, FMA>(l, m, K3::Curvature, Fk::Exact)
            } else {
                F::splat(0.0)
            };
            quad.select(q, c)
        }
        IntegralMethod::Closed(k3) => integral_closed::<N, FMA>(lambda, mu, k3, Fk::Exact),
        IntegralMethod::Paper => {
            integral_closed::<N, FMA>(lambda, mu, K3::Printed, Fk::Rational(&F_PAPER))
        }
        IntegralMethod::Refit => {
            integral_closed::<N, FMA>(lambda, mu, K3::Curvature, Fk::Rational(&F_REFIT))
        }
        IntegralMethod::Simple => F::splat(PI) / (lambda * mu).sqrt(),
    }
}

/// The integrals of `lobes` by `IntegralMethod::ALL[M]`: one kernel per method, so that each is
/// compiled with its method a constant (a `match` on it inside the block loop merged the methods'
/// lanes through the stack).
struct Integral<'a, const M: usize> {
    lobes: &'a [Asg<f32>],
}

impl<const M: usize> Integral<'_, M> {
    const METHOD: IntegralMethod = IntegralMethod::ALL[M];
}

impl<const M: usize> Kernel for Integral<'_, M> {
    // `Simple` is a few instructions per lobe: chunks as large as the eval's.
    const CHUNK: usize = if matches!(Self::METHOD, IntegralMethod::Simple) {
        1 << 14
    } else {
        1 << 10
    };
    const FALLBACK: bool = true;
    #[inline(always)]
    fn block<const N: usize, const FMA: bool>(&self, at: usize) -> F<N> {
        // Measured (one thread, 16,384 lobes, `simple`): on 8 lanes (SSE2, AVX2) the transpose
        // of whole lobes is 2× faster than a load per lane; on 16 (AVX-512) the loads per lane
        // (`vgatherdps`) are 2–3× faster than the transpose.
        let (lambda, mu, log_c) = if N == 16 {
            let mut pad = MaybeUninit::uninit();
            let b = block::<N, _>(self.lobes, at, &mut pad);
            let lane = |f: fn(&Asg<f32>) -> f32| lanes_of(b, f);
            (lane(Asg::lambda), lane(Asg::mu), lane(Asg::log_c))
        } else {
            let g = LobeLanes::<N>::gather::<FMA>(self.lobes, at);
            (g.lambda, g.mu, g.log_c)
        };
        let unit = unit_integral::<N, FMA>(lambda, mu, Self::METHOD);
        let value = unit * exp::<N, FMA>(log_c);
        // Where `unit` is +∞, `value` is +∞ or NaN: `unit ≥ 0` and a finite `value` say `unit` is
        // finite too. (Testing `unit.is_finite()` as well let LLVM fuse the tests into one
        // `is_fpclass`, which AVX-512F without DQ computes lane by lane in scalar code.)
        let ok = unit.ge(0.0).and(value.is_finite());
        let value = ok.select(value, f32::NAN);
        log_c.eq(f32::NEG_INFINITY).select(F::splat(0.0), value)
    }
    fn scalar(&self, i: usize) -> Result<f32> {
        integral(&self.lobes[i], Self::METHOD)
    }
}

impl Bulk {
    /// `out[i] = integral(&lobes[i], method)` ([`crate::math::integral::integral`]) for every
    /// lobe.
    ///
    /// Errors: the scalar function's [`crate::Error::OutOfDomain`] for the first lobe it rejects
    /// (`out` is then only partly written); [`crate::Error::Batch`] when the slices differ in
    /// length.
    pub fn integral(
        &self,
        lobes: &[Asg<f32>],
        method: IntegralMethod,
        out: &mut [f32],
    ) -> Result<()> {
        same_len("bulk integral", &[("lobes", lobes.len())], out.len())?;
        // `ALL` lists every method (`tests/bulk.rs` runs each of them through here).
        let m = IntegralMethod::ALL.iter().position(|x| *x == method);
        match m.expect("IntegralMethod::ALL lists every method") {
            0 => self.run(&Integral::<0> { lobes }, out),
            1 => self.run(&Integral::<1> { lobes }, out),
            2 => self.run(&Integral::<2> { lobes }, out),
            3 => self.run(&Integral::<3> { lobes }, out),
            4 => self.run(&Integral::<4> { lobes }, out),
            5 => self.run(&Integral::<5> { lobes }, out),
            _ => unreachable!("IntegralMethod::ALL has 6 methods"),
        }
    }
}

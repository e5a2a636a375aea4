//! Vectorised `exp` and `ln` for f32 lanes (Cephes-style range reduction and polynomials,
//! S. L. Moshier, *Methods and Programs for Mathematical Functions*, 1989), branch-free, with the
//! special values of the IEEE functions: `exp` underflows through the subnormals to `+0`,
//! overflows to `+∞`, and passes NaN on; `ln(0) = −∞`, `ln(x < 0) = NaN`, `ln(+∞) = +∞`, and
//! subnormal inputs are exact. The measured maximum errors (against `f64`, over the whole f32
//! range) are in `tests/bulk.rs` and the README.
//!
//! (The `exp` that `wide` ships is no substitute: it returns 0 for every `|x| ≥ 87.3`, overflow and
//! NaN included, and has no subnormal results.)

use super::lanes::{F, U};
use super::{Bulk, Kernel};
use crate::error::Result;

/// Inputs above this overflow: `ln(f32::MAX) = 88.7228`; the clamp keeps `2^n` representable
/// as two factors while every lane past `ln(f32::MAX)` still rounds to `+∞`.
const EXP_HI: f32 = 88.8;
/// Inputs below this give `+0` (`exp(−104) < 2^−150`, half the smallest subnormal).
const EXP_LO: f32 = -104.0;
/// `1.5 · 2^23`: adding it rounds to an integer and leaves that integer in the low mantissa bits.
const SHIFTER: f32 = 12_582_912.0;
/// `ln 2 = LN2_HI + LN2_LO`, the high part with 9 significant bits so that `n · LN2_HI` is exact
/// for `|n| < 2^15` (Cody–Waite reduction).
#[allow(clippy::excessive_precision)] // exactly 355/512
const LN2_HI: f32 = 0.693_359_375;
#[allow(clippy::excessive_precision)]
const LN2_LO: f32 = -2.121_944_40e-4;

/// `e^x` lane-wise: `x = n ln 2 + r`, `|r| ≤ ½ ln 2`, `e^r` by the degree-7 Cephes polynomial
/// (`1 + r + r² P(r)`), and `2^n` applied as two exact power-of-two factors so that the one
/// rounding into the subnormal range (or to `+∞`) happens in the last multiplication.
#[inline(always)]
pub(crate) fn exp<const N: usize, const FMA: bool>(x: F<N>) -> F<N> {
    // Lanes below EXP_LO are +0 by a select, not by underflow: an instruction whose result
    // underflows costs a microcode assist (~100 cycles on x86) for the whole vector, so only
    // genuinely subnormal results pay it.
    let zero = x.lt(EXP_LO);
    let x = zero.select(F::splat(0.0), x);
    let x = x.gt(EXP_HI).select(F::splat(EXP_HI), x);
    let (p, n) = reduce::<N, FMA>(x);
    zero.select(F::splat(0.0), pow2(p, n))
}

/// `e^x = p · 2^n` for `|x| < 2^15 ln 2`: `n = round(x / ln 2)` (as i32 lanes) and `p = e^r`,
/// `r = x − n ln 2` (Cody–Waite), `p ∈ [0.7, 1.42]` by the degree-7 Cephes polynomial.
#[allow(clippy::excessive_precision)] // the published constants, digit for digit
#[inline(always)]
fn reduce<const N: usize, const FMA: bool>(x: F<N>) -> (F<N>, U<N>) {
    let t = x.mul_add::<FMA>(core::f32::consts::LOG2_E, SHIFTER);
    let n = t - SHIFTER;
    let r = n.mul_add::<FMA>(-LN2_HI, x);
    let r = n.mul_add::<FMA>(-LN2_LO, r);
    let p = F::splat(1.987_569_15e-4)
        .mul_add::<FMA>(r, 1.398_199_950_7e-3)
        .mul_add::<FMA>(r, 8.333_451_907_3e-3)
        .mul_add::<FMA>(r, 4.166_579_589_4e-2)
        .mul_add::<FMA>(r, 1.666_666_545_9e-1)
        .mul_add::<FMA>(r, 5.000_000_120_1e-1);
    let p = p.mul_add::<FMA>(r * r, r) + 1.0;
    (p, t.bits().sub(F::<N>::splat(SHIFTER).bits()))
}

/// `p · 2^n` for `n ∈ [−152, 130]` (i32 lanes), as `p · 2^{n1} · 2^{n2}` with both factors
/// normal (`n1 = ⌊n/2⌋`), so that for `p · 2^{n1}` normal the only rounding is the last one.
#[inline(always)]
fn pow2<const N: usize>(p: F<N>, n: U<N>) -> F<N> {
    let n1 = n.sar(1);
    let n2 = n.sub(n1);
    let s1 = n1.add(127).shl(23).to_f32();
    let s2 = n2.add(127).shl(23).to_f32();
    p * s1 * s2
}

/// `x` is clamped to this magnitude in [`exp_scaled`]: `n` and `n + k` stay far inside i32 and
/// the Cody–Waite reduction, and every lane beyond it is `+0` or beyond `2^128` whatever `k`.
const EXP_SCALED_X: f32 = 300.0;
/// The smallest `m` of [`exp_scaled`]: `p · m · 2^{n1}` stays normal down to `n = −152`.
pub(crate) const EXP_SCALED_M_MIN: f32 = 1.0 / (1u64 << 40) as f32;

/// `e^x · 2^k · m` lane-wise for `m ∈ [2^−40, 2)` (or `m = 0`) and `|k| < 2^20` (i32 lanes),
/// with one rounding into the subnormal range: `e^x = p · 2^n` by [`exp`]'s reduction, then
/// `(p · m) · 2^{n + k}` as [`pow2`]. `+0` where `n + k < −151` (the value is below half the
/// smallest subnormal, so by a select as in [`exp`]); `+∞` where `n + k > 128`, which includes
/// lanes whose value would still be finite (`m < 1/2`): a caller that needs those recomputes
/// the `+∞` lanes. NaN `x` gives NaN.
#[inline(always)]
pub(crate) fn exp_scaled<const N: usize, const FMA: bool>(x: F<N>, k: U<N>, m: F<N>) -> F<N> {
    let x = x.lt(-EXP_SCALED_X).select(F::splat(-EXP_SCALED_X), x);
    let x = x.gt(EXP_SCALED_X).select(F::splat(EXP_SCALED_X), x);
    let (p, n) = reduce::<N, FMA>(x);
    let n = n.add_lanes(k);
    let nf = n.i32_to_f32();
    let (zero, big) = (nf.lt(-151.5), nf.gt(128.5));
    let n = zero.or(big).select(F::splat(0.0), n.to_f32()).bits();
    let v = pow2(p * m, n);
    let v = big.select(F::splat(f32::INFINITY), v);
    let v = zero.select(F::splat(0.0), v);
    x.is_nan().select(x, v)
}

/// `√½`: the mantissa is reduced to `[√½, √2)`.
const SQRT_HALF: f32 = core::f32::consts::FRAC_1_SQRT_2;

/// `ln x` lane-wise: `x = m · 2^e`, `m ∈ [√½, √2)`, `ln m` by the Cephes polynomial in `m − 1`,
/// plus `e ln 2` in the Cody–Waite split. Subnormal inputs are scaled by `2^23` first.
#[allow(clippy::excessive_precision)] // the published constants, digit for digit
#[inline(always)]
pub(crate) fn ln<const N: usize, const FMA: bool>(x: F<N>) -> F<N> {
    let sub = x.lt(f32::MIN_POSITIVE);
    let xs = sub.select(x * 8_388_608.0, x);
    let bits = xs.bits();
    let e = bits.shr(23).i32_to_f32() - sub.select(F::splat(126.0 + 23.0), 126.0);
    let m = bits.and(0x007f_ffff).or(0x3f00_0000).to_f32(); // in [0.5, 1)
    let low = m.lt(SQRT_HALF);
    let e = e - low.select(F::splat(1.0), 0.0);
    let m = low.select(m + m, m) - 1.0;
    let z = m * m;
    let p = F::splat(7.037_683_629_2e-2)
        .mul_add::<FMA>(m, -1.151_461_031_0e-1)
        .mul_add::<FMA>(m, 1.167_699_874_0e-1)
        .mul_add::<FMA>(m, -1.242_014_084_6e-1)
        .mul_add::<FMA>(m, 1.424_932_278_7e-1)
        .mul_add::<FMA>(m, -1.666_805_766_5e-1)
        .mul_add::<FMA>(m, 2.000_071_476_5e-1)
        .mul_add::<FMA>(m, -2.499_999_399_3e-1)
        .mul_add::<FMA>(m, 3.333_333_117_4e-1);
    let y = p * m * z;
    let y = e.mul_add::<FMA>(LN2_LO, y);
    let y = z.mul_add::<FMA>(-0.5, y);
    let r = e.mul_add::<FMA>(LN2_HI, m + y);
    let r = x.eq(0.0).select(F::splat(f32::NEG_INFINITY), r);
    let r = x.lt(0.0).select(F::splat(f32::NAN), r);
    let r = x.eq(f32::INFINITY).select(F::splat(f32::INFINITY), r);
    x.is_nan().select(x, r)
}

/// `exp` or `ln` of a slice.
struct Elementwise<'a> {
    x: &'a [f32],
    ln: bool,
}

impl Kernel for Elementwise<'_> {
    const CHUNK: usize = 1 << 14;
    #[inline(always)]
    fn block<const N: usize, const FMA: bool>(&self, at: usize) -> F<N> {
        let x = super::lanes::load(self.x, at, 1.0);
        if self.ln {
            ln::<N, FMA>(x)
        } else {
            exp::<N, FMA>(x)
        }
    }
}

impl Bulk {
    /// `out[i] = e^{x[i]}` by the vectorised `exp` of the bulk kernels: measured within 1 ulp of
    /// `f64` `exp` rounded to f32 over the whole f32 range, subnormal results included (max.
    /// relative error 8.2e-8 = 0.69 ε for normal results; `tests/bulk.rs`); `+∞` past
    /// `ln(f32::MAX)`, `+0` below `ln(2^−150)`, NaN passed on.
    ///
    /// Errors: [`crate::Error::Batch`] when `out` and `x` differ in length.
    pub fn exp(&self, x: &[f32], out: &mut [f32]) -> Result<()> {
        super::same_len("bulk exp", &[("x", x.len())], out.len())?;
        self.run(&Elementwise { x, ln: false }, out)
    }

    /// `out[i] = ln x[i]` by the vectorised `ln` of the bulk kernels: measured within 1 ulp of
    /// `f64` `ln` rounded to f32 over the whole f32 range, subnormal inputs included
    /// (`tests/bulk.rs`); `−∞` at ±0, NaN below 0 and for NaN, `+∞` at `+∞`.
    ///
    /// Errors: [`crate::Error::Batch`] when `out` and `x` differ in length.
    pub fn ln(&self, x: &[f32], out: &mut [f32]) -> Result<()> {
        super::same_len("bulk ln", &[("x", x.len())], out.len())?;
        self.run(&Elementwise { x, ln: true }, out)
    }
}

//! Bulk ASG·SG inner products (docs/math.md §4–5) by the paper's convolution route: the lane
//! twin of [`crate::math::inner::inner_asg_sg_paper`] (not of the Laplace default
//! [`crate::math::inner::inner_asg_sg`], which has no lane path), i.e.
//! [`crate::math::convolve::convolve`] followed by [`crate::math::lobe::asg_eval`] at the SG's
//! axis `p`. The scalar path carries the convolution's scale `π / √((λ+ν)(μ+ν))` as a logarithm
//! (two `ln`, then one `exp`); the element-wise kernel here uses the algebraically equal product
//! form of [`convolved_at`], one `exp`, one `sqrt` and no `ln`, with the scale's binary exponent
//! folded into the `exp`'s (so no intermediate overflows or underflows where the value does not).
//! Its accuracy against the scalar function and against the f64 formula is `tests/bulk.rs`'s.

use core::mem::MaybeUninit;

use super::eval::{dot, LobeLanes};
use super::exp::{exp_scaled, ln, EXP_SCALED_M_MIN};
use super::lanes::{block, flat, lanes_of, F};
use super::{same_len, Bulk, Kernel};
use crate::error::Result;
use crate::math::inner::inner_asg_sg_paper;
use crate::math::{Asg, Sg};

/// `b ν / (b + ν)` where `b + ν > 0`, else 0 (the convolved bandwidth of docs/math.md §4), as
/// the scalar `convolve` writes it, `min(b, ν) · (max(b, ν) / (b + ν))` (no overflow near the
/// type's maximum), then `max(·, 0)` as `Asg::from_parts` does. `b, ν ≥ 0` are never NaN here.
#[inline(always)]
fn harmonic<const N: usize>(b: F<N>, bn: F<N>, nu: F<N>) -> F<N> {
    let lt = b.lt(nu);
    let (lo, hi) = (lt.select(b, nu), lt.select(nu, b));
    bn.gt(0.0).select(lo * (hi / bn), 0.0).max0()
}

/// The lane twin of [`crate::math::convolve::convolve`] (docs/math.md §4): the convolved lobes
/// (same frames, harmonic bandwidths, `log c_G + log c_H + log_scale`, a NaN sum as `−∞` as
/// `Asg::from_parts` makes it) and `log_scale = ln π − ½ (ln(λ+ν) + ln(μ+ν))`, which is not
/// finite exactly where the scalar `convolve` returns its error. `ln_pi` is `ln π` by the
/// scalar path's `ln`.
#[inline(always)]
pub(super) fn convolve<const N: usize, const FMA: bool>(
    g: &LobeLanes<N>,
    nu: F<N>,
    sg_log_c: F<N>,
    ln_pi: f32,
) -> (LobeLanes<N>, F<N>) {
    let (l, m) = (g.lambda, g.mu);
    let (lnu, mnu) = (l + nu, m + nu);
    let log_scale = F::splat(ln_pi) - (ln::<N, FMA>(lnu) + ln::<N, FMA>(mnu)) * 0.5;
    let log_c = g.log_c + sg_log_c + log_scale;
    let log_c = log_c.is_nan().select(F::splat(f32::NEG_INFINITY), log_c);
    // `{ ..*g }`: a copy of the lanes (all `Copy`), so a caller can convolve `g` with many SGs.
    let conv = LobeLanes { ..*g }.with(harmonic(l, lnu, nu), harmonic(m, mnu, nu), log_c);
    (conv, log_scale)
}

/// `(G ⋆ H)(p)` in the product form (docs/math.md §4): with `a = λ + ν`, `b = μ + ν` and the harmonic bandwidths
/// `λ' = λν/a`, `μ' = μν/b` of [`convolve`],
///
/// `(G ⋆ H)(p) = e^{log c_G + log c_H − λ' (p·x)² − μ' (p·y)²} · π / √(ab) · max(p·z, 0)`,
///
/// which is the scalar route's `exp(log c_G + log c_H + ln π − ½ (ln a + ln b) − …) · max(p·z, 0)`
/// with the scale `f = π / √(ab)` taken out of the exponent. `f = m_f · 2^{k_f}` (`m_f ∈ [1, 2)`,
/// split from its bits) enters [`exp_scaled`] as `2^{k_f}` and `m_f · max(p·z, 0)`, so the one
/// rounding into the subnormal range is the last. `ab` stays normal for every pair whose
/// bandwidths the constructors accept (`a, b ≤ 2 ·` [`crate::math::lobe::max_bandwidth`] and
/// `ab ≥ 2^−126` unless both bandwidth sums are below `2^−63`).
///
/// NaN (so that [`super::Bulk::run`] asks the scalar function) in the lanes this form does not
/// answer as the scalar path would: `ab` not a normal number (which includes the scalar path's
/// error `ab = 0`), `0 < p·z < 2^−40` (where `m_f · max(p·z, 0)` leaves [`exp_scaled`]'s range),
/// and values above `2^120` (near the scalar path's overflow error).
#[inline(always)]
pub(super) fn convolved_at<const N: usize, const FMA: bool>(
    g: &LobeLanes<N>,
    nu: F<N>,
    sg_log_c: F<N>,
    p: &[F<N>; 3],
) -> F<N> {
    let (l, m) = (g.lambda, g.mu);
    let (a, b) = (l + nu, m + nu);
    let (lc, mc) = (harmonic(l, a, nu), harmonic(m, b, nu));
    let ab = a * b;
    let f = F::splat(core::f32::consts::PI) / ab.sqrt();
    let fb = f.bits();
    let kf = fb.shr(23).add(127u32.wrapping_neg());
    let mf = fb.and(0x007f_ffff).or(0x3f80_0000).to_f32();
    let [x, y, z] = &g.axes;
    let (px, py, pz) = (dot(p, x), dot(p, y), dot(p, z));
    let smooth = pz.max0();
    let arg = (g.log_c + sg_log_c) - lc * px * px - mc * py * py;
    let value = exp_scaled::<N, FMA>(arg, kf, mf * smooth);
    let ok = ab
        .ge(f32::MIN_POSITIVE)
        .and(ab.lt(f32::INFINITY))
        .and(smooth.ge(EXP_SCALED_M_MIN).or(smooth.eq(0.0)))
        .and(value.abs().lt(BIG));
    ok.select(value, f32::NAN)
}

/// Values of [`convolved_at`] above this are the scalar function's (`2^120`).
const BIG: f32 = (1u128 << 120) as f32;

/// `sgs[at ..]` (repeating the last one past the end) as lanes of axis x, y, z, `ν` and
/// `log c`. With FMA at 8 lanes (AVX2), two [`super::lanes::x86::transpose8`] of the 5-f32
/// records (fields 0–3, then 1–4 for `log c`); elsewhere one load per lane and field.
#[inline(always)]
fn sg_lanes<const N: usize, const FMA: bool>(sgs: &[Sg<f32>], at: usize) -> [F<N>; 5] {
    let mut pad = MaybeUninit::uninit();
    let b = block::<N, _>(sgs, at, &mut pad);
    #[cfg(target_arch = "x86_64")]
    if N == 8 && FMA {
        let s = flat(b);
        // SAFETY: `N == 8` with `FMA` is only the AVX2 + FMA instantiation, which runs only
        // where the CPU has them ([`super::dispatch`]); `[F<8>; 5]` is `[F<N>; 5]`.
        return unsafe {
            let [x, y, z, nu] = super::lanes::x86::transpose8::<4>(s, 5, 0);
            let [.., log_c] = super::lanes::x86::transpose8::<4>(s, 5, 1);
            core::mem::transmute_copy::<[F<8>; 5], [F<N>; 5]>(&[x, y, z, nu, log_c])
        };
    }
    [
        lanes_of(b, |s| s.axis().x),
        lanes_of(b, |s| s.axis().y),
        lanes_of(b, |s| s.axis().z),
        lanes_of(b, |s| s.nu()),
        lanes_of(b, |s| s.log_c()),
    ]
}

struct InnerAsgSg<'a> {
    asgs: &'a [Asg<f32>],
    sgs: &'a [Sg<f32>],
}

impl Kernel for InnerAsgSg<'_> {
    const CHUNK: usize = 1 << 12;
    const FALLBACK: bool = true;
    #[inline(always)]
    fn block<const N: usize, const FMA: bool>(&self, at: usize) -> F<N> {
        let g = LobeLanes::<N>::gather::<FMA>(self.asgs, at);
        let [x, y, z, nu, sg_log_c] = sg_lanes::<N, FMA>(self.sgs, at);
        convolved_at::<N, FMA>(&g, nu, sg_log_c, &[x, y, z])
    }
    fn scalar(&self, i: usize) -> Result<f32> {
        inner_asg_sg_paper(&self.asgs[i], &self.sgs[i])
    }
}

impl Bulk {
    /// `out[i] = inner_asg_sg_paper(&asgs[i], &sgs[i])`
    /// ([`crate::math::inner::inner_asg_sg_paper`], the convolution route), element-wise, in
    /// the product form of `convolved_at` (one `exp`, no `ln`): within 1.3 ε per unit of the
    /// f32 condition of the route in `f64` (the scalar f32 route: 1.5), and within 3 ulp per unit
    /// of the exponent's magnitude of the scalar function (`tests/bulk.rs`).
    ///
    /// Errors: the scalar function's [`crate::Error::OutOfDomain`] for the first pair it rejects
    /// (`out` is then only partly written); [`crate::Error::Batch`] when the slices differ in
    /// length.
    pub fn inner_asg_sg(&self, asgs: &[Asg<f32>], sgs: &[Sg<f32>], out: &mut [f32]) -> Result<()> {
        same_len(
            "bulk inner_asg_sg",
            &[("asgs", asgs.len()), ("sgs", sgs.len())],
            out.len(),
        )?;
        self.run(&InnerAsgSg { asgs, sgs }, out)
    }
}

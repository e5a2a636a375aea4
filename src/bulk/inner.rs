//! Bulk ASG·SG inner products (docs/math.md §4–5) by the paper's convolution route: the lane
//! twin of [`crate::math::inner::inner_asg_sg_paper`] (not of the Laplace default
//! [`crate::math::inner::inner_asg_sg`], which has no lane path), i.e.
//! [`crate::math::convolve::convolve`] followed by [`crate::math::lobe::asg_eval`] at the SG's axis, the same operations in the same order with
//! the vectorised `exp` and `ln`.

use core::mem::MaybeUninit;

use super::eval::{asg_eval, LobeLanes};
use super::exp::ln;
use super::lanes::{block, lanes_of, F};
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

struct InnerAsgSg<'a> {
    asgs: &'a [Asg<f32>],
    sgs: &'a [Sg<f32>],
    /// `ln π`, by the same `ln` as the scalar path.
    ln_pi: f32,
}

impl Kernel for InnerAsgSg<'_> {
    const CHUNK: usize = 1 << 12;
    const FALLBACK: bool = true;
    #[inline(always)]
    fn block<const N: usize, const FMA: bool>(&self, at: usize) -> F<N> {
        let g = LobeLanes::<N>::gather::<FMA>(self.asgs, at);
        // One load per lane (on AVX2, one thread, 4 × 4 transposes of the 5-f32 SGs were
        // slower), each component by its own field access.
        let mut pad = MaybeUninit::uninit();
        let b = block::<N, _>(self.sgs, at, &mut pad);
        let axis = [
            lanes_of(b, |s| s.axis().x),
            lanes_of(b, |s| s.axis().y),
            lanes_of(b, |s| s.axis().z),
        ];
        let nu = lanes_of(b, |s| s.nu());
        let sg_log_c = lanes_of(b, |s| s.log_c());
        let (conv, log_scale) = convolve::<N, FMA>(&g, nu, sg_log_c, self.ln_pi);
        let value = asg_eval::<N, FMA>(&conv, &axis);
        let ok = log_scale.is_finite().and(value.is_finite());
        ok.select(value, f32::NAN)
    }
    fn scalar(&self, i: usize) -> Result<f32> {
        inner_asg_sg_paper(&self.asgs[i], &self.sgs[i])
    }
}

impl Bulk {
    /// `out[i] = inner_asg_sg_paper(&asgs[i], &sgs[i])`
    /// ([`crate::math::inner::inner_asg_sg_paper`], the convolution route), element-wise.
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
        self.run(
            &InnerAsgSg {
                asgs,
                sgs,
                ln_pi: core::f32::consts::PI.ln(),
            },
            out,
        )
    }
}

//! The bulk light loop of the ASG shading (docs/math.md §5, §6.3): every lobe against the same
//! RGB SG lights, `out_c = Σ_k ⟨G, H_{k,c}⟩`, the lane twin of
//! [`crate::math::inner::inner_asg_rgb_sgs`]. Lanes run over the lobes (pixels); the lights are
//! the loop, each splatted into every lane.
//!
//! A light whose three channels share axis and bandwidth (a fitted environment light) costs one
//! convolution for the three: its channels differ only in amplitude, so the lobe is convolved with
//! the channel of the largest amplitude `c_max` (the scalar path's operations for that channel)
//! and the others are that value times `c / c_max ≤ 1`. That moves the rounding of their exponent
//! from `log c_G + log c` to `log c_G + log c_max`, within the inner product's own f32 error (the
//! bound of `tests/bulk_shade.rs`); a light whose channels differ in axis or bandwidth is three
//! convolutions.

use super::eval::{asg_eval, splat3, LobeLanes};
use super::inner::convolve;
use super::lanes::F;
use super::{same_len, Bulk, Kernel};
use crate::error::Result;
use crate::math::inner::{channels_share_lobe, inner_asg_rgb_sgs};
use crate::math::{Asg, Sg, Vec3};

/// One convolution of the light loop: an SG (axis, bandwidth, `log c`) and the weight of its
/// value in each channel.
struct Pass {
    axis: Vec3<f32>,
    nu: f32,
    log_c: f32,
    rgb: [f32; 3],
}

/// The convolutions `lights` cost, in light order: one per light whose channels share axis and
/// bandwidth (`log c = log c_max`, weights `c / c_max`), else one per channel (weight 1 in its
/// own channel, 0 in the others, which adds exactly 0 to them).
fn passes(lights: &[[Sg<f32>; 3]]) -> Vec<Pass> {
    let mut out = Vec::with_capacity(lights.len());
    for l in lights {
        if channels_share_lobe(l) {
            let max = l
                .iter()
                .map(|s| s.log_c())
                .fold(f32::NEG_INFINITY, f32::max);
            let rgb = l.map(|s| {
                if max == f32::NEG_INFINITY {
                    0.0
                } else {
                    // exp(log c − log c_max) in f64, rounded once (1 exactly for the largest).
                    (f64::from(s.log_c()) - f64::from(max)).exp() as f32
                }
            });
            out.push(Pass {
                axis: l[0].axis(),
                nu: l[0].nu(),
                log_c: max,
                rgb,
            });
        } else {
            for (k, s) in l.iter().enumerate() {
                let mut rgb = [0.0; 3];
                rgb[k] = 1.0;
                out.push(Pass {
                    axis: s.axis(),
                    nu: s.nu(),
                    log_c: s.log_c(),
                    rgb,
                });
            }
        }
    }
    out
}

struct Shade<'a> {
    asgs: &'a [Asg<f32>],
    lights: &'a [[Sg<f32>; 3]],
    passes: Vec<Pass>,
    /// `ln π`, by the same `ln` as the scalar path.
    ln_pi: f32,
}

impl Kernel<[f32; 3]> for Shade<'_> {
    /// Lobes per task for one convolution per lobe (about the element-wise inner product's).
    const CHUNK: usize = 1 << 12;
    const FALLBACK: bool = true;
    fn chunk(&self) -> usize {
        (Self::CHUNK / self.passes.len().max(1)).next_multiple_of(16)
    }
    #[inline(always)]
    fn block<const N: usize, const FMA: bool>(&self, at: usize) -> [F<N>; 3] {
        let g = LobeLanes::<N>::gather::<FMA>(self.asgs, at);
        let mut sum = [F::splat(0.0); 3];
        for p in &self.passes {
            let (conv, log_scale) =
                convolve::<N, FMA>(&g, F::splat(p.nu), F::splat(p.log_c), self.ln_pi);
            let value = asg_eval::<N, FMA>(&conv, &splat3(p.axis));
            // A lane the scalar path may answer otherwise (an error, an overflow) turns NaN in
            // every channel (NaN · 0 is NaN), so `run` recomputes it.
            let ok = log_scale.is_finite().and(value.is_finite());
            let value = ok.select(value, f32::NAN);
            for (s, w) in sum.iter_mut().zip(p.rgb) {
                *s = *s + value * w;
            }
            // The sums go through memory once per light: their 16 consecutive stores are what
            // LLVM's SLP vectoriser builds full-width vectors from. Kept in registers across the
            // loop, the light's arithmetic came out mostly 4 lanes wide (1,900 instructions per
            // light and 16 lobes on AVX-512 instead of 300; half the throughput, measured).
            std::hint::black_box(&mut sum);
        }
        sum
    }
    fn scalar(&self, i: usize) -> Result<[f32; 3]> {
        inner_asg_rgb_sgs(&self.asgs[i], self.lights)
    }
}

impl Bulk {
    /// `out[i] = inner_asg_rgb_sgs(&asgs[i], lights)`
    /// ([`crate::math::inner::inner_asg_rgb_sgs`]): every lobe against every RGB SG light, the
    /// per-channel sums `Σ_k ⟨asgs[i], lights[k][c]⟩` by the convolution route (the shading's
    /// light loop: the lobes are a frame's warped BRDF lobes, the lights its fitted environment).
    /// Within a few ulps per unit of the exponent's size of the scalar sums
    /// (`tests/bulk_shade.rs`); a light that shares axis and bandwidth over its channels costs
    /// one convolution, not three (module docs).
    ///
    /// Errors: the scalar function's [`crate::Error::OutOfDomain`] for the first lobe it rejects
    /// (`out` is then only partly written); [`crate::Error::Batch`] when `asgs` and `out` differ
    /// in length.
    ///
    /// ```
    /// use asg::bulk::Bulk;
    /// use asg::math::inner::inner_asg_rgb_sgs;
    /// use asg::{Asg, Frame, Sg, Vec3};
    ///
    /// // A frame's warped BRDF lobes (here 1000 of them) against two fitted lights.
    /// let lobes: Vec<Asg<f32>> = (0..1000)
    ///     .map(|i| {
    ///         let t = i as f32 * 1e-3;
    ///         let z = Vec3::new(t.sin(), 0.0, t.cos());
    ///         Asg::new(Frame::from_unit_axis(z), 30.0, 8.0, 1.0).unwrap()
    ///     })
    ///     .collect();
    /// let light = |axis: Vec3<f32>, rgb: [f32; 3]| rgb.map(|c| Sg::new(axis, 40.0, c).unwrap());
    /// let lights = [
    ///     light(Vec3::new(0.0, 0.0, 1.0), [1.0, 0.9, 0.8]),
    ///     light(Vec3::new(0.6, 0.0, 0.8), [0.2, 0.3, 0.5]),
    /// ];
    /// let mut rgb = vec![[0.0f32; 3]; lobes.len()];
    /// Bulk::new().inner_asg_rgb_sgs(&lobes, &lights, &mut rgb)?;
    /// // The scalar twin, within a few ulps.
    /// let one = inner_asg_rgb_sgs(&lobes[500], &lights)?;
    /// assert!((0..3).all(|c| (rgb[500][c] - one[c]).abs() <= 1e-5 * one[c]));
    /// # Ok::<(), asg::Error>(())
    /// ```
    pub fn inner_asg_rgb_sgs(
        &self,
        asgs: &[Asg<f32>],
        lights: &[[Sg<f32>; 3]],
        out: &mut [[f32; 3]],
    ) -> Result<()> {
        same_len("bulk inner_asg_rgb_sgs", &[("asgs", asgs.len())], out.len())?;
        self.run(
            &Shade {
                asgs,
                lights,
                passes: passes(lights),
                ln_pi: core::f32::consts::PI.ln(),
            },
            out,
        )
    }
}

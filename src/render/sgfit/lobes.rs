//! The fit's shared vocabulary: the RGB lobe, the options, the lobe sum and the texel grid.
//! A leaf: the fitting stages (the sibling modules) and `mod.rs` import it, it imports none of them.

use crate::error::{Error, Result};
use crate::math::integral::sg_integral;
use crate::math::{Sg, Vec3};

/// An RGB spherical Gaussian `c_k · exp(2ν (v·p − 1))` per channel `k`, the three channels
/// sharing the axis `p` and the bandwidth ν (the supplemental's convention; sharpness `2ν`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RgbSg {
    /// Unit axis `p`.
    pub axis: Vec3<f64>,
    /// Bandwidth ν (the usual sharpness is `2ν`).
    pub nu: f64,
    /// Per-channel amplitudes `c ≥ 0` (R, G, B).
    pub c: [f64; 3],
}

impl RgbSg {
    /// A validated lobe: unit axis (within the frame tolerance, then normalised), finite `ν ≥ 0`,
    /// finite amplitudes `≥ 0`.
    pub fn new(axis: Vec3<f64>, nu: f64, c: [f64; 3]) -> Result<Self> {
        let s = Sg::new(axis, nu, 0.0)?;
        for (k, &ck) in c.iter().enumerate() {
            if !ck.is_finite() || ck < 0.0 {
                return Err(Error::invalid(
                    "amplitude",
                    format!("channel {k} is {ck} (an amplitude must be finite and >= 0)"),
                ));
            }
        }
        Ok(Self {
            axis: s.axis(),
            nu,
            c,
        })
    }

    /// The lobe of channel `k` (0, 1, 2 = R, G, B) as an [`Sg`]; errors if the public fields
    /// were set to invalid values or `k > 2`.
    pub fn channel(&self, k: usize) -> Result<Sg<f64>> {
        let c = *self.c.get(k).ok_or_else(|| {
            Error::invalid("channel", format!("{k} (an RGB lobe has channels 0, 1, 2)"))
        })?;
        Sg::new(self.axis, self.nu, c)
    }

    /// `[c_R, c_G, c_B] · exp(−ν |v − p|²)` (= `exp(2ν (v·p − 1))` for unit `v`, in the stable
    /// form of docs/math.md §8.5).
    pub fn eval(&self, v: Vec3<f64>) -> [f64; 3] {
        let g = (-self.nu * (v - self.axis).length_squared()).exp();
        rgb::scale(self.c, g)
    }

    /// `∫ G dω` per channel, in closed form ([`sg_integral`]).
    pub fn integral(&self) -> [f64; 3] {
        let mut out = [0.0; 3];
        for (k, o) in out.iter_mut().enumerate() {
            *o = match self.channel(k) {
                Ok(sg) => sg_integral(&sg),
                Err(_) => f64::NAN,
            };
        }
        out
    }
}

/// Options of [`fit_sgs`](super::fit_sgs). `FitOptions::default()` is what the numbers in the
/// tests and docs were measured with.
#[derive(Clone, Debug, PartialEq)]
pub struct FitOptions {
    /// Height (in blocks) of the root grid of background fitting samples (default 32: 64 × 32
    /// blocks, ≈ 5.6° each, before adaptive refinement).
    pub fit_height: usize,
    /// A block is split while its radiance variance `Σ Ω |L − L̄|²` exceeds this fraction of the
    /// background's `∫ |L|² dω` (default `1e-5`).
    pub refine_tolerance: f64,
    /// Joint Levenberg–Marquardt iterations after each greedy addition (default 2).
    pub greedy_iterations: usize,
    /// Joint Levenberg–Marquardt iterations at the end (default 40).
    pub iterations: usize,
    /// At most this many lobes are given to hot spots (default 4; 0 turns the stage off).
    pub max_hot_spots: usize,
    /// A texel is hot when its luminance (channel mean) exceeds this multiple of the map's mean
    /// luminance (default 100).
    pub hot_spot_factor: f64,
    /// A connected hot region larger than this (steradians) is not a hot spot (default 0.01 sr,
    /// a disc of radius ≈ 3.2°).
    pub hot_spot_max_solid_angle: f64,
    /// A hot region carrying less than this fraction of the map's energy (luminance) is not a
    /// hot spot (default 0.01), so specks do not take lobes.
    pub hot_spot_min_energy: f64,
    /// Tie each hot-spot lobe's amplitudes to the hot spot's energy and fit only its axis and ν
    /// (default true). Without it the amplitudes are free least-squares parameters, which on a
    /// map where the sun is smaller than a texel can miss the sun's energy by a large factor
    /// (measured: +80 % at 256 × 128 for the 1° default sun), since only texel centres are seen.
    pub preserve_hot_spot_energy: bool,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            fit_height: 32,
            refine_tolerance: 1e-5,
            greedy_iterations: 2,
            iterations: 40,
            max_hot_spots: 4,
            hot_spot_factor: 100.0,
            hot_spot_max_solid_angle: 0.01,
            hot_spot_min_energy: 0.01,
            preserve_hot_spot_energy: true,
        }
    }
}

/// `Σ lobes` in direction `v` (unit), each lobe cut off where `exp(−t)` is below [`CUTOFF`].
pub(super) fn eval_lobes(lobes: &[RgbSg], v: Vec3<f64>) -> [f64; 3] {
    let mut out = [0.0; 3];
    for l in lobes {
        let t = l.nu * (v - l.axis).length_squared();
        if t < CUTOFF {
            out = rgb::add(out, rgb::scale(l.c, (-t).exp()));
        }
    }
    out
}

/// Per-channel arithmetic on `[f64; 3]` (R, G, B), so the fit reads without channel indices.
pub(super) mod rgb {
    /// `a + b`.
    pub(crate) fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
        [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
    }
    /// `a − b`.
    pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
        [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
    }
    /// `a · s`.
    pub(crate) fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
        [a[0] * s, a[1] * s, a[2] * s]
    }
    /// `|a|²`.
    pub(crate) fn norm2(a: [f64; 3]) -> f64 {
        a[0] * a[0] + a[1] * a[1] + a[2] * a[2]
    }
    /// `f` applied to each channel.
    pub(crate) fn map(a: [f64; 3], f: impl Fn(f64) -> f64) -> [f64; 3] {
        [f(a[0]), f(a[1]), f(a[2])]
    }
    /// The largest channel.
    pub(crate) fn max(a: [f64; 3]) -> f64 {
        a[0].max(a[1]).max(a[2])
    }
}

/// `exp(−t)` is treated as 0 beyond this (`e^{−50} ≈ 2e-22`, far below any radiance ratio a map
/// in `f32` can hold).
pub(super) const CUTOFF: f64 = 50.0;
/// The broadest lobe any fit produces: `ν ≥ NU_MIN` (a lobe that falls to `e^{−0.04}` at the
/// antipode, nearly constant).
pub const NU_MIN: f64 = 1e-2;
/// The sharpest lobe any fit produces (`ν ≤ NU_MAX`, about 0.02° across): the limit of hot-spot
/// lobes, whose energy is tied to the hot spot's. Background lobes are held to
/// [`nu_max_background`] of the map's resolution.
pub const NU_MAX: f64 = 1e7;
/// A background lobe's amplitude is at most this multiple of the background's brightest texel
/// channel (a mixture of non-negative lobes that fits a map has no reason for a peak above the
/// map's; the margin leaves room for overlapping lobes that dip between them).
pub const AMPLITUDE_FACTOR: f64 = 4.0;

/// The sharpest background lobe on a map `height` texels high: `ν = 4 (height/π)²`, a lobe whose
/// width `1/√ν` is half a texel's angle `π/height`, clamped to `[16, NU_MAX]`. Sharper lobes
/// would fall between the fitting samples.
pub fn nu_max_background(height: usize) -> f64 {
    ((height as f64 / std::f64::consts::PI).powi(2) * 4.0).clamp(16.0, NU_MAX)
}

/// The full-resolution texel grid of the map: per-row solid angles and texel directions.
pub(super) struct Grid<'a> {
    pub(super) w: usize,
    pub(super) h: usize,
    pub(super) omega: &'a [f64],
    pub(super) dirs: &'a [Vec3<f64>],
}

impl Grid<'_> {
    pub(super) fn om(&self, k: usize) -> f64 {
        self.omega[k / self.w]
    }
    /// Texels within Chebyshev distance `r` of `k` (wrapping in x, clamped in y).
    pub(super) fn neighbours(&self, k: usize, r: usize, mut f: impl FnMut(usize)) {
        let (i, j) = ((k % self.w) as i64, (k / self.w) as i64);
        let r = r as i64;
        for dj in -r..=r {
            let jj = j + dj;
            if jj < 0 || jj >= self.h as i64 {
                continue;
            }
            let span = (2 * r + 1).min(self.w as i64);
            for s in 0..span {
                let ii = (i - r + s).rem_euclid(self.w as i64);
                f(jj as usize * self.w + ii as usize);
            }
        }
    }
}

/// Luminance as the channel mean.
pub(super) fn lum(t: &[f64; 3]) -> f64 {
    (t[0] + t[1] + t[2]) / 3.0
}

/// The result of [`fit_sgs`](super::fit_sgs).
#[derive(Clone, Debug, PartialEq)]
pub struct SgFit {
    /// The lobes: first the hot-spot lobes, then the background lobes.
    pub lobes: Vec<RgbSg>,
    /// How many of the first [`SgFit::lobes`] belong to hot spots.
    pub hot_spot_lobes: usize,
    /// `√(∫ |L_fit − L|² dω / ∫ |L|² dω)` over the whole full-resolution map, all channels
    /// (midpoint rule over texels; 0 for a black map).
    pub rel_l2: f64,
    /// The same error of the fit before the joint refinement (hot spots and greedy background
    /// lobes): the fit the refinement started from. `rel_l2 ≤ rel_l2_start` always (a refinement
    /// that would raise it is not kept).
    pub rel_l2_start: f64,
    /// Whether the joint refinement was kept (false where it would have raised the
    /// full-resolution error, or where there was none).
    pub refined: bool,
    /// The same error of the background lobes alone against the map with its hot spots
    /// removed (what the sky, not the sun, is fitted to). Equal to `rel_l2` when there are no
    /// hot spots.
    pub rel_l2_background: f64,
    /// Per channel `∫ L_fit / ∫ L` (the fit's integral in closed form, the map's by the
    /// midpoint rule; 1 where both are 0).
    pub energy_ratio: [f64; 3],
    /// Per channel `∫ L dω` of the map.
    pub map_energy: [f64; 3],
    /// Per channel `∫ L_fit dω` (closed form).
    pub fit_energy: [f64; 3],
    /// How many background fitting samples the adaptive grid produced.
    pub samples: usize,
    /// Wall time of the fit in seconds (the check included).
    pub seconds: f64,
}

impl SgFit {
    /// The fitted radiance `Σ lobes` in direction `v` (unit).
    pub fn eval(&self, v: Vec3<f64>) -> [f64; 3] {
        eval_lobes(&self.lobes, v)
    }
}

//! Fitting an environment map by a mixture of RGB spherical Gaussians.
//!
//! # Method
//!
//! [`fit_sgs`] minimises the solid-angle weighted squared radiance error
//! `Σ_texels Ω_t Σ_ch (L_fit(d_t) − L_t)²` (all three channels) in three stages:
//!
//! 1. **Hot spots.** Compact, very bright regions (a sun) dominate a squared error so completely
//!    that a plain least-squares fit would spend every lobe on the shape of the sun's disc and
//!    none on the sky. So they are found first — connected regions of texels brighter than
//!    [`FitOptions::hot_spot_factor`] × the map's mean luminance, together no larger than
//!    [`FitOptions::hot_spot_max_solid_angle`] and carrying at least
//!    [`FitOptions::hot_spot_min_energy`] of the map's energy — and each gets one lobe of its own (brightest
//!    first, at most [`FitOptions::max_hot_spots`], at most `n`). Each region (grown by two
//!    texels) is split off the map: inside it the background is the mean of a ring around it,
//!    and the excess over that is the hot spot. Its lobe starts at the excess's centroid with
//!    `ν = 1 / E[θ²]` (for `exp(−ν θ²)` the mean squared angle is `1/ν`) and the excess's energy,
//!    and is refined by Levenberg–Marquardt on the full-resolution texels around it. Then (by
//!    default, [`FitOptions::preserve_hot_spot_energy`]) its amplitudes are tied to the hot
//!    spot's energy and only ν is searched again (golden section in `log ν`): the sun is the
//!    main light of a scene, and a sun smaller than a texel is seen only at texel centres,
//!    which do not pin down its energy.
//! 2. **Background, greedy.** The rest of the map (the hot spots replaced by their ring means)
//!    is reduced to an adaptive set of samples: a grid of about `2·fit_height × fit_height`
//!    blocks of texels, each split in four while the radiance variance inside it exceeds
//!    [`FitOptions::refine_tolerance`] × the background's `∫ L² dω`; a sample is a block's
//!    solid angle, mean direction and mean radiance. The remaining lobes are placed one at a
//!    time: for candidate axes (the brightest residual samples, kept apart by 8°, and 14 fixed
//!    directions) and candidate bandwidths (`ν = 0.25 · 2^k`) the best non-negative RGB
//!    amplitudes of the residual are solved in closed form (a matched filter), and the
//!    candidate that removes the most squared error is taken. The new lobe is refined alone by
//!    Levenberg–Marquardt, then all amplitudes are re-solved jointly (non-negative least
//!    squares by projected coordinate descent), then a few joint iterations follow.
//! 3. **Background, joint refinement.** Levenberg–Marquardt on all background lobes at once, on
//!    `(axis in the tangent plane, log ν, log c_R, log c_G, log c_B)` per lobe (log amplitudes
//!    keep them positive), with Marquardt's diagonal damping; only steps that lower the error
//!    are taken, so the error never increases.
//!
//! Everything is sequential and deterministic. The reported [`SgFit::rel_l2`] is measured on the
//! full-resolution map (every texel, midpoint rule), not on the fitting samples.

// Per-channel loops index several parallel `[f64; 3]` arrays at once; indices read clearest.
#![allow(clippy::needless_range_loop)]

mod greedy;
mod hot_spots;
mod levenberg_marquardt;
mod linalg;
mod lobes;
mod nnls;
mod samples;

use crate::error::{Error, Result};
use crate::math::Vec3;
use crate::render::envmap::EnvMap;

use greedy::{greedy_candidate, nnls_amplitudes};
use hot_spots::{find_hot_spots, fit_hot_spot, split_hot_spot};
use levenberg_marquardt::{lm, Lm};
pub(crate) use levenberg_marquardt::{Damping, Step};
pub(crate) use linalg::{add_outer_upper, mirror_upper, nnls_descent};
use lobes::{eval_lobes, Grid, NU_MAX};
pub use lobes::{FitOptions, RgbSg};
pub use nnls::{fibonacci_directions, fit_sgs_nnls, fixed_sharpness};
use samples::build_samples;

/// The stage a [`FitProgress`] report comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FitStage {
    /// Fitting the lobe of one hot spot.
    HotSpots,
    /// Adding one background lobe.
    Greedy,
    /// One joint refinement iteration.
    Refine,
}

/// A progress report of [`fit_sgs_with_progress`]; the caller decides how to show it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitProgress {
    /// The stage.
    pub stage: FitStage,
    /// Steps done so far, all stages together (1-based after the first step).
    pub step: usize,
    /// Steps in all (an upper bound: refinement may stop early, then the last report jumps
    /// to `total`).
    pub total: usize,
    /// The current relative squared error of the background on its fitting samples
    /// (`Σ w |F − L|² / Σ w |L|²`; 1 before any background lobe).
    pub rel_err2: f64,
}

/// The result of [`fit_sgs`].
#[derive(Clone, Debug, PartialEq)]
pub struct SgFit {
    /// The lobes: first the hot-spot lobes, then the background lobes.
    pub lobes: Vec<RgbSg>,
    /// How many of the first [`SgFit::lobes`] belong to hot spots.
    pub hot_spot_lobes: usize,
    /// `√(∫ |L_fit − L|² dω / ∫ |L|² dω)` over the whole full-resolution map, all channels
    /// (midpoint rule over texels; 0 for a black map).
    pub rel_l2: f64,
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
}

impl SgFit {
    /// The fitted radiance `Σ lobes` in direction `v` (unit).
    pub fn eval(&self, v: Vec3<f64>) -> [f64; 3] {
        eval_lobes(&self.lobes, v)
    }
}

/// Fits `n ≥ 1` RGB SG lobes to `env` (see the module docs for the method). Deterministic.
/// Cost (measured, `opt-level = 2`, one core): `n = 16` on a 512 × 256 map ≈ 0.6–0.8 s,
/// on 1024 × 512 ≈ 1 s; `n = 32` ≈ 3 s (the joint refinement grows like `n²` per sample).
pub fn fit_sgs(env: &EnvMap, n: usize, opts: &FitOptions) -> Result<SgFit> {
    fit_sgs_with_progress(env, n, opts, &mut |_| {})
}

/// [`fit_sgs`] with a progress hook, called once per hot spot, per greedy lobe and per
/// refinement iteration.
pub fn fit_sgs_with_progress(
    env: &EnvMap,
    n: usize,
    opts: &FitOptions,
    progress: &mut dyn FnMut(&FitProgress),
) -> Result<SgFit> {
    if n == 0 {
        return Err(Error::invalid(
            "lobe count",
            "0 (a fit needs at least 1 lobe)",
        ));
    }
    if opts.fit_height == 0 {
        return Err(Error::invalid("fit_height", "0 (must be at least 1)"));
    }
    let finite_pos = |what: &'static str, x: f64| -> Result<()> {
        if !(x.is_finite() && x >= 0.0) {
            return Err(Error::invalid(
                what,
                format!("{x} (must be finite and >= 0)"),
            ));
        }
        Ok(())
    };
    finite_pos("refine_tolerance", opts.refine_tolerance)?;
    finite_pos("hot_spot_factor", opts.hot_spot_factor)?;
    finite_pos("hot_spot_max_solid_angle", opts.hot_spot_max_solid_angle)?;
    finite_pos("hot_spot_min_energy", opts.hot_spot_min_energy)?;

    let (w, h) = (env.width(), env.height());
    let omega: Vec<f64> = (0..h).map(|j| env.texel_solid_angle(j)).collect();
    let dirs: Vec<Vec3<f64>> = (0..w * h).map(|k| env.texel_dir(k % w, k / w)).collect();
    let full: Vec<[f64; 3]> = env
        .texels()
        .iter()
        .map(|t| [t[0] as f64, t[1] as f64, t[2] as f64])
        .collect();
    let grid = Grid {
        w,
        h,
        omega: &omega,
        dirs: &dirs,
    };

    // Stage 1: hot spots.
    let spots = find_hot_spots(&grid, &full, opts, n.min(opts.max_hot_spots));
    let mut background = full.clone();
    let mut hot_values: Vec<Vec<(usize, [f64; 3])>> = Vec::new();
    for spot in &spots {
        hot_values.push(split_hot_spot(&grid, &mut background, spot));
    }
    let max_val = full
        .iter()
        .flat_map(|t| t.iter().copied())
        .fold(0.0f64, f64::max);
    let floor = (max_val * 1e-12).max(f64::MIN_POSITIVE);
    let n_bg = n - spots.len();
    let total = spots.len() + n_bg + if n_bg > 0 { opts.iterations } else { 0 };
    let mut step = 0usize;
    let mut lobes: Vec<RgbSg> = Vec::with_capacity(n);
    for (spot, hot) in spots.iter().zip(&hot_values) {
        lobes.push(fit_hot_spot(
            &grid,
            spot,
            hot,
            floor,
            opts.preserve_hot_spot_energy,
        ));
        step += 1;
        progress(&FitProgress {
            stage: FitStage::HotSpots,
            step,
            total,
            rel_err2: 1.0,
        });
    }

    // Stage 2: background samples and greedy placement.
    let samples = build_samples(&grid, &background, opts);
    let e2: f64 = samples.energy2();
    let nu_cap = ((h as f64 / std::f64::consts::PI).powi(2) * 4.0).clamp(16.0, NU_MAX);
    let mut bg: Vec<RgbSg> = Vec::with_capacity(n_bg);
    let mut model = vec![[0.0f64; 3]; samples.len()];
    let rel = |m: &[[f64; 3]]| -> f64 {
        if e2 > 0.0 {
            samples.error2(m) / e2
        } else {
            0.0
        }
    };
    for _ in 0..n_bg {
        let mut lobe = greedy_candidate(&samples, &model, nu_cap, floor);
        // Refine the new lobe alone against the residual of the others.
        {
            let mut one = [lobe];
            lm(&samples, &model, &mut one, 8, floor);
            lobe = one[0];
        }
        bg.push(lobe);
        nnls_amplitudes(&samples, &mut bg, floor);
        if opts.greedy_iterations > 0 {
            let zero = vec![[0.0f64; 3]; samples.len()];
            lm(&samples, &zero, &mut bg, opts.greedy_iterations, floor);
        }
        model = samples.model(&bg);
        step += 1;
        progress(&FitProgress {
            stage: FitStage::Greedy,
            step,
            total,
            rel_err2: rel(&model),
        });
    }

    // Stage 3: joint refinement.
    if !bg.is_empty() && opts.iterations > 0 {
        let zero = vec![[0.0f64; 3]; samples.len()];
        let mut state = Lm::new(&samples, &zero, &bg, floor);
        for _ in 0..opts.iterations {
            let more = state.iterate(&mut bg);
            step += 1;
            progress(&FitProgress {
                stage: FitStage::Refine,
                step,
                total,
                rel_err2: if e2 > 0.0 { state.f() / e2 } else { 0.0 },
            });
            if !more {
                break;
            }
        }
        if step < total {
            step = total;
            progress(&FitProgress {
                stage: FitStage::Refine,
                step,
                total,
                rel_err2: if e2 > 0.0 { state.f() / e2 } else { 0.0 },
            });
        }
    }
    let hot_spot_lobes = lobes.len();
    lobes.extend(bg);
    // Amplitudes at the floor (kept only so that log c exists during the fit) are zero.
    for l in &mut lobes {
        for c in &mut l.c {
            if *c <= floor * (1.0 + 1e-9) {
                *c = 0.0;
            }
        }
    }

    // Report on the full-resolution map.
    let (mut err, mut ref2, mut err_bg, mut ref2_bg) = (0.0, 0.0, 0.0, 0.0);
    for j in 0..h {
        let om = omega[j];
        let (mut er, mut rr, mut eb, mut rb) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..w {
            let k = j * w + i;
            let d = dirs[k];
            let hot = eval_lobes(&lobes[..hot_spot_lobes], d);
            let back = eval_lobes(&lobes[hot_spot_lobes..], d);
            for ch in 0..3 {
                let f = hot[ch] + back[ch];
                er += (f - full[k][ch]).powi(2);
                rr += full[k][ch].powi(2);
                eb += (back[ch] - background[k][ch]).powi(2);
                rb += background[k][ch].powi(2);
            }
        }
        err += er * om;
        ref2 += rr * om;
        err_bg += eb * om;
        ref2_bg += rb * om;
    }
    let ratio = |e: f64, r: f64| if r > 0.0 { (e / r).sqrt() } else { 0.0 };
    let map_energy = env.integral();
    let mut fit_energy = [0.0; 3];
    for l in &lobes {
        let e = l.integral();
        for ch in 0..3 {
            fit_energy[ch] += e[ch];
        }
    }
    let mut energy_ratio = [1.0; 3];
    for ch in 0..3 {
        if map_energy[ch] > 0.0 || fit_energy[ch] > 0.0 {
            energy_ratio[ch] = fit_energy[ch] / map_energy[ch];
        }
    }
    Ok(SgFit {
        lobes,
        hot_spot_lobes,
        rel_l2: ratio(err, ref2),
        rel_l2_background: ratio(err_bg, ref2_bg),
        energy_ratio,
        map_energy,
        fit_energy,
        samples: samples.len(),
    })
}

/// `√(∫ |Σ lobes − L|² dω / ∫ |L|² dω)` of any RGB SG mixture against a map, all channels,
/// midpoint rule over the texels (the [`SgFit::rel_l2`] measure; 0 for a black map).
pub fn rel_l2_error(env: &EnvMap, lobes: &[RgbSg]) -> f64 {
    let (w, h) = (env.width(), env.height());
    let (mut err, mut r2) = (0.0, 0.0);
    for j in 0..h {
        let om = env.texel_solid_angle(j);
        for i in 0..w {
            let t = env.texel(i, j);
            let f = eval_lobes(lobes, env.texel_dir(i, j));
            for ch in 0..3 {
                err += om * (f[ch] - t[ch] as f64).powi(2);
                r2 += om * (t[ch] as f64).powi(2);
            }
        }
    }
    if r2 > 0.0 {
        (err / r2).sqrt()
    } else {
        0.0
    }
}

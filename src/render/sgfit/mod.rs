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
//!    Levenberg–Marquardt, then all amplitudes are re-solved jointly (bounded least squares by
//!    projected coordinate descent), then a few joint iterations follow. Beyond 48 background
//!    lobes the re-solve and the iterations work on the new lobe's neighbourhood (the 16 lobes
//!    overlapping it most) with the others held fixed, so one addition costs the same at any
//!    count.
//! 3. **Background, joint refinement.** Levenberg–Marquardt on all background lobes at once, on
//!    `(axis in the tangent plane, log ν, log c_R, log c_G, log c_B)` per lobe (log amplitudes
//!    keep them positive), with Marquardt's diagonal damping; beyond 48 background lobes, two
//!    sweeps of three iterations on every lobe's neighbourhood instead.
//!
//! # Limits and checks
//!
//! Every Levenberg–Marquardt step, every amplitude re-solve and every greedy addition keeps the
//! objective on the fitting samples from rising (a step that raises it is rolled back). The
//! fitting samples are block means, so the full-resolution map is the judge: the joint
//! refinement is kept only if it does not raise the full-resolution error of the fit it started
//! from ([`SgFit::rel_l2_start`]). Every lobe stays inside stated limits: `NU_MIN ≤ ν ≤ NU_MAX`;
//! a background lobe's `ν ≤` [`nu_max_background`] of the map's height and its amplitudes
//! `≤` [`AMPLITUDE_FACTOR`] × the background's brightest channel; a hot-spot lobe's energy is the
//! hot spot's (or, with free amplitudes, its amplitudes `≤ AMPLITUDE_FACTOR` × the hot spot's
//! brightest channel). The result is checked before it is returned: every lobe finite and within
//! its limits, the energy per channel at most [`ENERGY_FACTOR`] × the map's, and the error not
//! above the fit it started from (nor above the empty mixture's, 1). A fit that fails is an
//! [`Error::Fit`] naming the map ([`EnvMap::describe`]), the lobe count and the broken limit.
//!
//! Everything is sequential and deterministic. The reported [`SgFit::rel_l2`] is measured on the
//! full-resolution map (every texel, midpoint rule), not on the fitting samples.

mod check;
mod greedy;
mod hot_spots;
mod levenberg_marquardt;
mod linalg;
mod lobes;
mod neighbourhood;
mod nnls;
mod samples;

use std::time::Instant;

use crate::error::{Error, Result};
use crate::math::Vec3;
use crate::render::envmap::EnvMap;

pub use check::{check_fit, ENERGY_FACTOR};
use check::{Checker, LobeKind};
use greedy::{greedy_candidate, nnls_amplitudes, Amplitudes};
use hot_spots::{find_hot_spots, fit_hot_spot, split_hot_spot};
use levenberg_marquardt::{lm, SgProblem};
pub(crate) use levenberg_marquardt::{tilted_axis, Lm, Problem};
pub(crate) use linalg::{add_outer_upper, mirror_upper, nnls_descent};
use lobes::{eval_lobes, rgb, Grid};
pub use lobes::{nu_max_background, FitOptions, RgbSg, SgFit, AMPLITUDE_FACTOR, NU_MAX, NU_MIN};
use neighbourhood::{neighbourhood, refine_local, JOINT_LOBES};
pub use nnls::{fibonacci_directions, fit_sgs_nnls, fixed_sharpness};
use samples::build_samples;

/// The most lobes [`fit_sgs`] fits.
pub const MAX_FIT_LOBES: usize = 1024;
/// Sweeps over the neighbourhoods in the refinement of more than `JOINT_LOBES` background lobes.
const LOCAL_SWEEPS: usize = 2;
/// Levenberg–Marquardt iterations per neighbourhood in those sweeps.
const LOCAL_ITERATIONS: usize = 3;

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

/// Fits `n` RGB SG lobes (`1 ≤ n ≤` [`MAX_FIT_LOBES`]) to `env` (see the module docs for the
/// method, the limits and the check). Deterministic. Cost: up to 48 background lobes the joint
/// refinement grows like `n²` per sample and `n³` per solve; beyond, each lobe costs about the
/// same (its neighbourhood's solves). `asg bench --fits` measures it per map and count
/// ([`SgFit::seconds`]).
///
/// Errors: `n` out of range or invalid options ([`Error::InvalidInput`]); a fit that breaks its
/// limits ([`Error::Fit`]).
///
/// ```
/// use asg::render::envmap::EnvMap;
/// use asg::render::sgfit::{fit_sgs, FitOptions};
///
/// let env = EnvMap::from_fn(32, |d| [(1.0 + d.z) as f32; 3]).unwrap();
/// let fit = fit_sgs(&env, 4, &FitOptions::default()).unwrap();
/// assert!(fit.rel_l2 < 0.1 && fit.rel_l2 <= fit.rel_l2_start);
/// ```
pub fn fit_sgs(env: &EnvMap, n: usize, opts: &FitOptions) -> Result<SgFit> {
    fit_sgs_with_progress(env, n, opts, &mut |_| {})
}

/// The fit's step counter: each step done is reported to the hook.
struct Steps<'p> {
    done: usize,
    total: usize,
    progress: &'p mut dyn FnMut(&FitProgress),
}

impl Steps<'_> {
    /// One more step of `stage` done, the relative squared error now `rel_err2`.
    fn next(&mut self, stage: FitStage, rel_err2: f64) {
        self.done += 1;
        (self.progress)(&FitProgress {
            stage,
            step: self.done,
            total: self.total,
            rel_err2,
        });
    }
}

/// [`fit_sgs`] with a progress hook, called once per hot spot, per greedy lobe and per
/// refinement iteration.
pub fn fit_sgs_with_progress(
    env: &EnvMap,
    n: usize,
    opts: &FitOptions,
    progress: &mut dyn FnMut(&FitProgress),
) -> Result<SgFit> {
    let started = Instant::now();
    validate(n, opts)?;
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
    let max_val = full.iter().map(|t| rgb::max(*t)).fold(0.0f64, f64::max);
    let floor = (max_val * 1e-12).max(f64::MIN_POSITIVE);
    let amp = Amplitudes {
        floor,
        c_max: (AMPLITUDE_FACTOR * background.iter().map(|t| rgb::max(*t)).fold(0.0, f64::max))
            .max(floor),
    };
    let nu_cap = nu_max_background(h);
    let checker = Checker {
        env,
        n,
        nu_cap,
        amp,
        hot_energy: hot_values
            .iter()
            .map(|hot| {
                hot.iter().fold([0.0; 3], |e, &(k, ex)| {
                    rgb::add(e, rgb::scale(ex, grid.om(k)))
                })
            })
            .collect(),
    };
    let n_bg = n - spots.len();
    let local_sweeps = if opts.iterations > 0 { LOCAL_SWEEPS } else { 0 };
    let refine_steps = match n_bg {
        0 => 0,
        n if n > JOINT_LOBES => local_sweeps * n,
        _ => opts.iterations,
    };
    let mut steps = Steps {
        done: 0,
        total: spots.len() + n_bg + refine_steps,
        progress,
    };
    let mut lobes: Vec<RgbSg> = Vec::with_capacity(n);
    for (k, (spot, hot)) in spots.iter().zip(&hot_values).enumerate() {
        let lobe = fit_hot_spot(&grid, spot, hot, floor, opts.preserve_hot_spot_energy);
        checker.lobe(&lobe, LobeKind::HotSpot(k), "after its hot-spot fit")?;
        lobes.push(lobe);
        steps.next(FitStage::HotSpots, 1.0);
    }

    // Stage 2: background samples and greedy placement.
    let samples = build_samples(&grid, &background, opts);
    let e2: f64 = samples.energy2();
    let rel = |err2: f64| if e2 > 0.0 { err2 / e2 } else { 0.0 };
    let zero = vec![[0.0f64; 3]; samples.len()];
    let joint = SgProblem {
        s: &samples,
        base: &zero,
        floor,
        nu_max: nu_cap,
        c_max: amp.c_max,
    };
    let mut bg: Vec<RgbSg> = Vec::with_capacity(n_bg);
    let mut model = zero.clone();
    for _ in 0..n_bg {
        let mut lobe = [greedy_candidate(&samples, &model, nu_cap, amp)];
        // Refine the new lobe alone against the residual of the others.
        let alone = SgProblem {
            base: &model,
            ..joint
        };
        lm(&alone, &mut lobe, 8);
        bg.push(lobe[0]);
        for (m, &d) in model.iter_mut().zip(&samples.dir) {
            *m = rgb::add(*m, lobe[0].eval(d));
        }
        if bg.len() <= JOINT_LOBES {
            let kept = bg.clone();
            nnls_amplitudes(&samples, &zero, &mut bg, amp);
            if opts.greedy_iterations > 0 {
                lm(&joint, &mut bg, opts.greedy_iterations);
            }
            let next = samples.model(&bg);
            if samples.error2(&next) <= samples.error2(&model) {
                model = next;
            } else {
                // The joint re-solve raised the error: roll it back to the lobe added alone.
                bg = kept;
            }
        } else {
            let idx = neighbourhood(&bg, bg.len() - 1);
            refine_local(
                &joint,
                &mut model,
                &mut bg,
                &idx,
                true,
                opts.greedy_iterations,
            );
        }
        for (k, l) in bg.iter().enumerate() {
            checker.lobe(l, LobeKind::Background(k), "after a greedy addition")?;
        }
        steps.next(FitStage::Greedy, rel(samples.error2(&model)));
    }
    let start: Vec<RgbSg> = lobes.iter().chain(&bg).copied().collect();
    let hot_spot_lobes = lobes.len();
    let start_err = full_res_errors(&grid, &full, &background, &start, hot_spot_lobes);

    // Stage 3: joint refinement (or sweeps over neighbourhoods for many lobes).
    let mut refined_bg = bg.clone();
    if n_bg > JOINT_LOBES {
        for _ in 0..local_sweeps {
            let mut model = samples.model(&refined_bg);
            for i in 0..n_bg {
                let idx = neighbourhood(&refined_bg, i);
                refine_local(
                    &joint,
                    &mut model,
                    &mut refined_bg,
                    &idx,
                    false,
                    LOCAL_ITERATIONS,
                );
                steps.next(FitStage::Refine, rel(samples.error2(&model)));
            }
        }
    } else if !bg.is_empty() && opts.iterations > 0 {
        let mut state = Lm::new(&joint, &refined_bg);
        state.run(&joint, &mut refined_bg, opts.iterations, 1e-12, &mut |f| {
            steps.next(FitStage::Refine, rel(f));
        });
    }
    for (k, l) in refined_bg.iter().enumerate() {
        checker.lobe(l, LobeKind::Background(k), "after the refinement")?;
    }
    if steps.done < steps.total {
        steps.done = steps.total - 1;
        steps.next(
            FitStage::Refine,
            rel(samples.error2(&samples.model(&refined_bg))),
        );
    }
    let mut candidate = lobes.clone();
    candidate.extend(&refined_bg);
    let refined_err = full_res_errors(&grid, &full, &background, &candidate, hot_spot_lobes);
    let (mut lobes, errs, refined) = if refined_bg != bg && refined_err.0 <= start_err.0 {
        (candidate, refined_err, true)
    } else {
        (start, start_err, false)
    };
    // Amplitudes at the floor (kept only so that log c exists during the fit) are zero.
    for l in &mut lobes {
        l.c = rgb::map(l.c, |c| if c <= floor * (1.0 + 1e-9) { 0.0 } else { c });
    }
    let map_energy = env.integral();
    let fit_energy = lobes
        .iter()
        .fold([0.0; 3], |e, l| rgb::add(e, l.integral()));
    let energy_ratio: [f64; 3] = std::array::from_fn(|ch| {
        if map_energy[ch] > 0.0 || fit_energy[ch] > 0.0 {
            fit_energy[ch] / map_energy[ch]
        } else {
            1.0
        }
    });
    let fit = SgFit {
        lobes,
        hot_spot_lobes,
        rel_l2: errs.0,
        rel_l2_start: start_err.0,
        refined,
        rel_l2_background: errs.1,
        energy_ratio,
        map_energy,
        fit_energy,
        samples: samples.len(),
        seconds: 0.0,
    };
    checker.fit(&fit)?;
    Ok(SgFit {
        seconds: started.elapsed().as_secs_f64(),
        ..fit
    })
}

fn validate(n: usize, opts: &FitOptions) -> Result<()> {
    if n == 0 || n > MAX_FIT_LOBES {
        return Err(Error::invalid(
            "lobe count",
            format!("{n} not in 1..={MAX_FIT_LOBES}"),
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
    finite_pos("hot_spot_min_energy", opts.hot_spot_min_energy)
}

/// `(rel L2 of all lobes against the map, rel L2 of the background lobes against the
/// background)` over every full-resolution texel (midpoint rule).
fn full_res_errors(
    grid: &Grid,
    full: &[[f64; 3]],
    background: &[[f64; 3]],
    lobes: &[RgbSg],
    hot_spot_lobes: usize,
) -> (f64, f64) {
    let (mut err, mut ref2, mut err_bg, mut ref2_bg) = (0.0, 0.0, 0.0, 0.0);
    for j in 0..grid.h {
        let om = grid.omega[j];
        let (mut er, mut rr, mut eb, mut rb) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..grid.w {
            let k = j * grid.w + i;
            let d = grid.dirs[k];
            let hot = eval_lobes(&lobes[..hot_spot_lobes], d);
            let back = eval_lobes(&lobes[hot_spot_lobes..], d);
            er += rgb::norm2(rgb::sub(rgb::add(hot, back), full[k]));
            rr += rgb::norm2(full[k]);
            eb += rgb::norm2(rgb::sub(back, background[k]));
            rb += rgb::norm2(background[k]);
        }
        err += er * om;
        ref2 += rr * om;
        err_bg += eb * om;
        ref2_bg += rb * om;
    }
    let ratio = |e: f64, r: f64| if r > 0.0 { (e / r).sqrt() } else { 0.0 };
    (ratio(err, ref2), ratio(err_bg, ref2_bg))
}

/// `√(∫ |Σ lobes − L|² dω / ∫ |L|² dω)` of any RGB SG mixture against a map, all channels,
/// midpoint rule over the texels (the [`SgFit::rel_l2`] measure; 0 for a black map).
pub fn rel_l2_error(env: &EnvMap, lobes: &[RgbSg]) -> f64 {
    let (w, h) = (env.width(), env.height());
    let (mut err, mut r2) = (0.0, 0.0);
    for j in 0..h {
        let om = env.texel_solid_angle(j);
        for i in 0..w {
            let t = env.texel(i, j).map(f64::from);
            let f = eval_lobes(lobes, env.texel_dir(i, j));
            err += om * rgb::norm2(rgb::sub(f, t));
            r2 += om * rgb::norm2(t);
        }
    }
    if r2 > 0.0 {
        (err / r2).sqrt()
    } else {
        0.0
    }
}

//! Stage 1 of the fit (module docs of [`super`]): hot spots found, split off the map and fitted
//! one lobe each.

use super::levenberg_marquardt::{lm, SgProblem};
use super::lobes::{lum, rgb, FitOptions, Grid, RgbSg, AMPLITUDE_FACTOR, NU_MAX, NU_MIN};
use super::samples::Samples;
use crate::math::Vec3;

pub(super) struct HotSpot {
    /// The connected hot texels.
    pub(super) texels: Vec<usize>,
}

pub(super) fn find_hot_spots(
    grid: &Grid,
    full: &[[f64; 3]],
    opts: &FitOptions,
    max: usize,
) -> Vec<HotSpot> {
    if max == 0 {
        return Vec::new();
    }
    let total: f64 = full
        .iter()
        .enumerate()
        .map(|(k, t)| lum(t) * grid.om(k))
        .sum::<f64>();
    let mean = total / (4.0 * std::f64::consts::PI);
    let threshold = opts.hot_spot_factor * mean;
    if threshold <= 0.0 {
        return Vec::new();
    }
    let hot: Vec<bool> = full.iter().map(|t| lum(t) > threshold).collect();
    let mut seen = vec![false; full.len()];
    let mut spots: Vec<(f64, HotSpot)> = Vec::new();
    for start in 0..full.len() {
        if !hot[start] || seen[start] {
            continue;
        }
        seen[start] = true;
        let mut stack = vec![start];
        let mut texels = Vec::new();
        while let Some(k) = stack.pop() {
            texels.push(k);
            grid.neighbours(k, 1, |m| {
                if hot[m] && !seen[m] {
                    seen[m] = true;
                    stack.push(m);
                }
            });
        }
        let area: f64 = texels.iter().map(|&k| grid.om(k)).sum();
        let energy: f64 = texels.iter().map(|&k| lum(&full[k]) * grid.om(k)).sum();
        if area <= opts.hot_spot_max_solid_angle && energy >= opts.hot_spot_min_energy * total {
            texels.sort_unstable();
            spots.push((energy, HotSpot { texels }));
        }
    }
    spots.sort_by(|a, b| b.0.total_cmp(&a.0));
    spots.truncate(max);
    spots.into_iter().map(|(_, s)| s).collect()
}

const HOT_MARGIN: usize = 2;

/// Replaces the hot spot's region (grown by [`HOT_MARGIN`]) in `background` by the mean of a
/// ring around it and returns the excess `(texel, max(L − ring mean, 0))` over the region.
pub(super) fn split_hot_spot(
    grid: &Grid,
    background: &mut [[f64; 3]],
    spot: &HotSpot,
) -> Vec<(usize, [f64; 3])> {
    let mut region = std::collections::BTreeSet::new();
    for &k in &spot.texels {
        grid.neighbours(k, HOT_MARGIN, |m| {
            region.insert(m);
        });
    }
    let mut ring = std::collections::BTreeSet::new();
    for &k in &spot.texels {
        grid.neighbours(k, HOT_MARGIN + 2, |m| {
            if !region.contains(&m) {
                ring.insert(m);
            }
        });
    }
    let mut mean = [0.0; 3];
    let mut wsum = 0.0;
    for &k in &ring {
        let om = grid.om(k);
        mean = rgb::add(mean, rgb::scale(background[k], om));
        wsum += om;
    }
    if wsum > 0.0 {
        mean = rgb::scale(mean, 1.0 / wsum);
    }
    region
        .into_iter()
        .map(|k| {
            let ex = rgb::map(rgb::sub(background[k], mean), |x| x.max(0.0));
            background[k] = mean;
            (k, ex)
        })
        .collect()
}

pub(super) fn fit_hot_spot(
    grid: &Grid,
    spot: &HotSpot,
    hot: &[(usize, [f64; 3])],
    floor: f64,
    preserve_energy: bool,
) -> RgbSg {
    // Initial lobe from moments of the excess.
    let mut sum_d = Vec3::new(0.0, 0.0, 0.0);
    let mut energy = [0.0; 3];
    let mut ysum = 0.0;
    for &(k, ex) in hot {
        let y = lum(&ex) * grid.om(k);
        sum_d = sum_d + grid.dirs[k] * y;
        ysum += y;
        energy = rgb::add(energy, rgb::scale(ex, grid.om(k)));
    }
    let axis = if sum_d.length() > 0.0 {
        sum_d.normalize()
    } else {
        grid.dirs[spot.texels[0]]
    };
    let mut m2 = 0.0;
    for &(k, ex) in hot {
        m2 += lum(&ex) * grid.om(k) * (grid.dirs[k] - axis).length_squared();
    }
    let nu = if m2 > 0.0 && ysum > 0.0 {
        (ysum / m2).clamp(NU_MIN, NU_MAX)
    } else {
        NU_MAX
    };
    // The free amplitudes stay within AMPLITUDE_FACTOR × the excess's brightest channel.
    let c_max =
        (AMPLITUDE_FACTOR * hot.iter().map(|(_, ex)| rgb::max(*ex)).fold(0.0, f64::max)).max(floor);
    let c = rgb::map(energy, |e| {
        (e * nu / std::f64::consts::PI).clamp(floor, c_max)
    });
    let mut lobe = [RgbSg { axis, nu, c }];
    // Samples: the region and a margin as wide as the region around it, excess 0 outside.
    let radius = ((spot.texels.len() as f64).sqrt().ceil() as usize).max(2) + HOT_MARGIN;
    let mut window = std::collections::BTreeSet::new();
    for &(k, _) in hot {
        grid.neighbours(k, radius, |m| {
            window.insert(m);
        });
    }
    let lookup: std::collections::BTreeMap<usize, [f64; 3]> = hot.iter().copied().collect();
    let mut s = Samples::default();
    for k in window {
        s.push(
            grid.dirs[k],
            grid.om(k),
            lookup.get(&k).copied().unwrap_or([0.0; 3]),
        );
    }
    let zero = vec![[0.0; 3]; s.len()];
    let problem = SgProblem {
        s: &s,
        base: &zero,
        floor,
        nu_max: NU_MAX,
        c_max,
    };
    lm(&problem, &mut lobe, 40);
    if !preserve_energy {
        return lobe[0];
    }
    // Keep the hot spot's energy: with the axis found, search ν (golden section in log ν) with
    // the amplitudes tied to the energy, `c = E / ∫ exp(2ν (v·p − 1)) dω`. A free amplitude
    // would let a lobe narrower than a texel take any energy between the texel centres.
    let axis = lobe[0].axis;
    let tied = |ln_nu: f64| -> RgbSg {
        let nu = ln_nu.exp();
        // ∫ exp(2ν (v·p − 1)) dω = π (1 − e^{−4ν}) / ν, in the expm1 form.
        let unit = -std::f64::consts::PI * (-4.0 * nu).exp_m1() / nu;
        RgbSg {
            axis,
            nu,
            c: rgb::map(energy, |e| (e / unit).max(floor)),
        }
    };
    let err = |ln_nu: f64| s.error2(&s.model(&[tied(ln_nu)]));
    let centre = lobe[0].nu.ln();
    let (mut a, mut b) = (
        (centre - 30f64.ln()).max(NU_MIN.ln()),
        (centre + 30f64.ln()).min(NU_MAX.ln()),
    );
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut x1, mut x2) = (b - g * (b - a), a + g * (b - a));
    let (mut f1, mut f2) = (err(x1), err(x2));
    for _ in 0..60 {
        if f1 < f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - g * (b - a);
            f1 = err(x1);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + g * (b - a);
            f2 = err(x2);
        }
    }
    tied(0.5 * (a + b))
}

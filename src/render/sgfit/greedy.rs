//! Greedy placement of background lobes (stage 2 of the fit, module docs of [`super`]): the best
//! single new lobe for the residual, and the joint non-negative amplitudes.

// Per-channel loops index several parallel `[f64; 3]` arrays at once; indices read clearest.
#![allow(clippy::needless_range_loop)]

use super::linalg::{add_outer_upper, mirror_upper, nnls_descent};
use super::lobes::{lum, RgbSg, CUTOFF};
use super::samples::Samples;
use crate::math::Vec3;

const FIXED_DIRS: [[f64; 3]; 14] = [
    [1.0, 0.0, 0.0],
    [-1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.0, 0.0, -1.0],
    [1.0, 1.0, 1.0],
    [1.0, 1.0, -1.0],
    [1.0, -1.0, 1.0],
    [1.0, -1.0, -1.0],
    [-1.0, 1.0, 1.0],
    [-1.0, 1.0, -1.0],
    [-1.0, -1.0, 1.0],
    [-1.0, -1.0, -1.0],
];

/// The best single new lobe for the residual `val − model` (module docs, stage 2).
pub(super) fn greedy_candidate(s: &Samples, model: &[[f64; 3]], nu_cap: f64, floor: f64) -> RgbSg {
    let resid: Vec<[f64; 3]> = (0..s.len())
        .map(|k| {
            [
                s.val[k][0] - model[k][0],
                s.val[k][1] - model[k][1],
                s.val[k][2] - model[k][2],
            ]
        })
        .collect();
    // Candidate axes: the brightest residual samples, at least 8° apart, then fixed ones.
    let mut order: Vec<usize> = (0..s.len()).collect();
    order.sort_by(|&a, &b| lum(&resid[b]).total_cmp(&lum(&resid[a])).then(a.cmp(&b)));
    let min_dot = 8f64.to_radians().cos();
    let mut axes: Vec<Vec3<f64>> = Vec::new();
    for &k in &order {
        if axes.len() >= 12 || lum(&resid[k]) <= 0.0 {
            break;
        }
        if axes.iter().all(|a| a.dot(s.dir[k]) < min_dot) {
            axes.push(s.dir[k]);
        }
    }
    axes.extend(FIXED_DIRS.iter().map(|a| Vec3::from_array(*a).normalize()));
    let mut nus = Vec::new();
    let mut nu = 0.25;
    while nu <= nu_cap {
        nus.push(nu);
        nu *= 2.0;
    }
    let mut best = (
        0.0f64,
        RgbSg {
            axis: axes[0],
            nu: 1.0,
            c: [floor; 3],
        },
    );
    let mut q = vec![0.0; s.len()];
    for &p in &axes {
        for (k, qk) in q.iter_mut().enumerate() {
            *qk = (s.dir[k] - p).length_squared();
        }
        for &nu in &nus {
            let mut num = [0.0; 3];
            let mut den = 0.0;
            for k in 0..s.len() {
                let t = nu * q[k];
                if t >= CUTOFF {
                    continue;
                }
                let g = (-t).exp();
                let wg = s.w[k] * g;
                den += wg * g;
                for ch in 0..3 {
                    num[ch] += wg * resid[k][ch];
                }
            }
            if den <= 0.0 {
                continue;
            }
            let gain: f64 = num.iter().map(|&x| x.max(0.0).powi(2)).sum::<f64>() / den;
            if gain > best.0 {
                best = (
                    gain,
                    RgbSg {
                        axis: p,
                        nu,
                        c: [
                            (num[0] / den).max(floor),
                            (num[1] / den).max(floor),
                            (num[2] / den).max(floor),
                        ],
                    },
                );
            }
        }
    }
    best.1
}

/// Re-solves all amplitudes for fixed axes and bandwidths: per channel, non-negative least
/// squares on the Gram matrix by projected coordinate descent.
pub(super) fn nnls_amplitudes(s: &Samples, lobes: &mut [RgbSg], floor: f64) {
    let n = lobes.len();
    let mut gram = vec![0.0; n * n];
    let mut rhs = vec![[0.0; 3]; n];
    let mut g = vec![0.0; n];
    for k in 0..s.len() {
        for (l, lobe) in lobes.iter().enumerate() {
            let t = lobe.nu * (s.dir[k] - lobe.axis).length_squared();
            g[l] = if t < CUTOFF { (-t).exp() } else { 0.0 };
        }
        let w = s.w[k];
        add_outer_upper(&mut gram, &g, w);
        for a in 0..n {
            if g[a] == 0.0 {
                continue;
            }
            let wa = w * g[a];
            for ch in 0..3 {
                rhs[a][ch] += wa * s.val[k][ch];
            }
        }
    }
    mirror_upper(&mut gram, n);
    for ch in 0..3 {
        let mut c: Vec<f64> = lobes.iter().map(|l| l.c[ch]).collect();
        let rhs_ch: Vec<f64> = rhs.iter().map(|r| r[ch]).collect();
        nnls_descent(&gram, &rhs_ch, &mut c, 500, 1e-12, floor);
        for (l, lobe) in lobes.iter_mut().enumerate() {
            lobe.c[ch] = c[l].max(floor);
        }
    }
}

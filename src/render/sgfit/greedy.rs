//! Greedy placement of background lobes (stage 2 of the fit, module docs of [`super`]): the best
//! single new lobe for the residual, and the joint non-negative amplitudes.

use super::linalg::{add_outer_upper, mirror_upper, nnls_descent};
use super::lobes::{lum, rgb, RgbSg, CUTOFF};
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

/// The amplitude limits of the fit's lobes: `[floor, c_max]`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Amplitudes {
    pub(super) floor: f64,
    pub(super) c_max: f64,
}

/// The best single new lobe for the residual `val − model` (module docs, stage 2), `ν ≤ nu_cap`,
/// amplitudes within `amp`.
pub(super) fn greedy_candidate(
    s: &Samples,
    model: &[[f64; 3]],
    nu_cap: f64,
    amp: Amplitudes,
) -> RgbSg {
    let resid: Vec<[f64; 3]> = (0..s.len()).map(|k| rgb::sub(s.val[k], model[k])).collect();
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
            c: [amp.floor; 3],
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
            for ((&qk, &w), r) in q.iter().zip(&s.w).zip(&resid) {
                let t = nu * qk;
                if t >= CUTOFF {
                    continue;
                }
                let g = (-t).exp();
                let wg = w * g;
                den += wg * g;
                num = rgb::add(num, rgb::scale(*r, wg));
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
                        c: rgb::map(num, |x| (x / den).clamp(amp.floor, amp.c_max)),
                    },
                );
            }
        }
    }
    best.1
}

/// Re-solves all amplitudes of `lobes` against `val − base` for fixed axes and bandwidths: per
/// channel, least squares with the amplitudes in `[0, amp.c_max]` on the Gram matrix by
/// projected coordinate descent (then floored at `amp.floor`).
pub(super) fn nnls_amplitudes(
    s: &Samples,
    base: &[[f64; 3]],
    lobes: &mut [RgbSg],
    amp: Amplitudes,
) {
    let n = lobes.len();
    let mut gram = vec![0.0; n * n];
    let mut rhs = vec![[0.0; 3]; n];
    let mut g = vec![0.0; n];
    for (((&d, &w), &val), &b) in s.dir.iter().zip(&s.w).zip(&s.val).zip(base) {
        for (gl, lobe) in g.iter_mut().zip(lobes.iter()) {
            let t = lobe.nu * (d - lobe.axis).length_squared();
            *gl = if t < CUTOFF { (-t).exp() } else { 0.0 };
        }
        add_outer_upper(&mut gram, &g, w);
        let target = rgb::sub(val, b);
        for (r, &ga) in rhs.iter_mut().zip(&g) {
            if ga != 0.0 {
                *r = rgb::add(*r, rgb::scale(target, w * ga));
            }
        }
    }
    mirror_upper(&mut gram, n);
    for ch in 0..3 {
        let mut c: Vec<f64> = lobes.iter().map(|l| l.c[ch]).collect();
        let rhs_ch: Vec<f64> = rhs.iter().map(|r| r[ch]).collect();
        nnls_descent(&gram, &rhs_ch, &mut c, amp.c_max, 500, 1e-12, amp.floor);
        for (lobe, ck) in lobes.iter_mut().zip(c) {
            lobe.c[ch] = ck.max(amp.floor);
        }
    }
}

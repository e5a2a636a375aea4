//! The fitting samples: directions, solid-angle weights and radiance values, and the adaptive
//! block samples of the background (stage 2 of the fit, module docs of [`super`]).

// Per-channel loops index several parallel `[f64; 3]` arrays at once; indices read clearest.
#![allow(clippy::needless_range_loop)]

use super::lobes::{eval_lobes, FitOptions, Grid, RgbSg};
use crate::math::Vec3;

#[derive(Default)]
pub(super) struct Samples {
    pub(super) dir: Vec<Vec3<f64>>,
    pub(super) w: Vec<f64>,
    pub(super) val: Vec<[f64; 3]>,
}

impl Samples {
    pub(super) fn push(&mut self, d: Vec3<f64>, w: f64, v: [f64; 3]) {
        self.dir.push(d);
        self.w.push(w);
        self.val.push(v);
    }
    pub(super) fn len(&self) -> usize {
        self.dir.len()
    }
    pub(super) fn energy2(&self) -> f64 {
        self.val
            .iter()
            .zip(&self.w)
            .map(|(v, w)| w * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]))
            .sum()
    }
    pub(super) fn model(&self, lobes: &[RgbSg]) -> Vec<[f64; 3]> {
        self.dir.iter().map(|&d| eval_lobes(lobes, d)).collect()
    }
    pub(super) fn error2(&self, model: &[[f64; 3]]) -> f64 {
        let mut e = 0.0;
        for s in 0..self.len() {
            for ch in 0..3 {
                e += self.w[s] * (model[s][ch] - self.val[s][ch]).powi(2);
            }
        }
        e
    }
}

/// The adaptive block samples of the background (see the module docs).
pub(super) fn build_samples(grid: &Grid, l: &[[f64; 3]], opts: &FitOptions) -> Samples {
    let e2: f64 = l
        .iter()
        .enumerate()
        .map(|(k, t)| grid.om(k) * (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]))
        .sum();
    let limit = opts.refine_tolerance * e2;
    let f = grid.h.div_ceil(opts.fit_height).max(1);
    let mut out = Samples::default();
    let mut stack = Vec::new();
    for by in (0..grid.h).step_by(f).rev() {
        for bx in (0..grid.w).step_by(f).rev() {
            stack.push((bx, (bx + f).min(grid.w), by, (by + f).min(grid.h)));
        }
    }
    while let Some((x0, x1, y0, y1)) = stack.pop() {
        let mut om = 0.0;
        let mut d = Vec3::new(0.0, 0.0, 0.0);
        let mut s1 = [0.0; 3];
        let mut s2 = 0.0;
        for y in y0..y1 {
            let o = grid.omega[y];
            for x in x0..x1 {
                let k = y * grid.w + x;
                om += o;
                d = d + grid.dirs[k] * o;
                for ch in 0..3 {
                    s1[ch] += o * l[k][ch];
                    s2 += o * l[k][ch] * l[k][ch];
                }
            }
        }
        let var = s2 - (s1[0] * s1[0] + s1[1] * s1[1] + s1[2] * s1[2]) / om;
        let splittable = x1 - x0 > 1 || y1 - y0 > 1;
        if var > limit && splittable {
            let xm = if x1 - x0 > 1 { (x0 + x1) / 2 } else { x1 };
            let ym = if y1 - y0 > 1 { (y0 + y1) / 2 } else { y1 };
            for &(a, b) in &[(y0, ym), (ym, y1)] {
                for &(c, e) in &[(x0, xm), (xm, x1)] {
                    if b > a && e > c {
                        stack.push((c, e, a, b));
                    }
                }
            }
        } else {
            out.push(d.normalize(), om, [s1[0] / om, s1[1] / om, s1[2] / om]);
        }
    }
    out
}

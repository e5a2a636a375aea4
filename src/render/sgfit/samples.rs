//! The fitting samples: directions, solid-angle weights and radiance values, and the adaptive
//! block samples of the background (stage 2 of the fit, module docs of [`super`]).

use super::lobes::{eval_lobes, rgb, FitOptions, Grid, RgbSg};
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
            .map(|(v, w)| w * rgb::norm2(*v))
            .sum()
    }
    pub(super) fn model(&self, lobes: &[RgbSg]) -> Vec<[f64; 3]> {
        self.dir.iter().map(|&d| eval_lobes(lobes, d)).collect()
    }
    /// `Σ w |model − val|²`.
    pub(super) fn error2(&self, model: &[[f64; 3]]) -> f64 {
        (0..self.len())
            .map(|s| self.w[s] * rgb::norm2(rgb::sub(model[s], self.val[s])))
            .sum()
    }
    /// `Σ w |base + model − val|²`.
    pub(super) fn error2_with_base(&self, model: &[[f64; 3]], base: &[[f64; 3]]) -> f64 {
        (0..self.len())
            .map(|s| {
                let m = rgb::add(base[s], model[s]);
                self.w[s] * rgb::norm2(rgb::sub(m, self.val[s]))
            })
            .sum()
    }
}

/// The adaptive block samples of the background (see the module docs).
pub(super) fn build_samples(grid: &Grid, l: &[[f64; 3]], opts: &FitOptions) -> Samples {
    let e2: f64 = l
        .iter()
        .enumerate()
        .map(|(k, t)| grid.om(k) * rgb::norm2(*t))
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
                s1 = rgb::add(s1, rgb::scale(l[k], o));
                s2 += o * rgb::norm2(l[k]);
            }
        }
        let var = s2 - rgb::norm2(s1) / om;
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
            out.push(d.normalize(), om, rgb::scale(s1, 1.0 / om));
        }
    }
    out
}

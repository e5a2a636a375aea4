//! Levenberg–Marquardt on `(tangent-plane axis, log ν, log c_R, log c_G, log c_B)` per lobe
//! (stages 1–3 of the fit, module docs of [`super`]), and the damped step it shares with the SG fits
//! of NDFs.

// Per-channel loops index several parallel `[f64; 3]` arrays at once; indices read clearest.
#![allow(clippy::needless_range_loop)]

use super::linalg::{cholesky_solve, mirror_upper};
use super::samples::Samples;
use super::{eval_lobes, RgbSg, CUTOFF, NU_MAX, NU_MIN};
use crate::math::Frame;

const PER: usize = 6;

pub(super) struct Lm<'a> {
    s: &'a Samples,
    base: &'a [[f64; 3]],
    floor: f64,
    lambda: f64,
    /// Current objective `Σ w |base + model − val|²`.
    pub(super) f: f64,
}

pub(super) fn lm(s: &Samples, base: &[[f64; 3]], lobes: &mut [RgbSg], iters: usize, floor: f64) {
    let mut state = Lm::new(s, base, lobes, floor);
    for _ in 0..iters {
        if !state.iterate(lobes) {
            break;
        }
    }
}

impl<'a> Lm<'a> {
    pub(super) fn new(s: &'a Samples, base: &'a [[f64; 3]], lobes: &[RgbSg], floor: f64) -> Self {
        let mut st = Self {
            s,
            base,
            floor,
            lambda: 1e-3,
            f: 0.0,
        };
        st.f = st.objective(lobes);
        st
    }

    fn objective(&self, lobes: &[RgbSg]) -> f64 {
        let mut e = 0.0;
        for k in 0..self.s.len() {
            let m = eval_lobes(lobes, self.s.dir[k]);
            for ch in 0..3 {
                e += self.s.w[k] * (self.base[k][ch] + m[ch] - self.s.val[k][ch]).powi(2);
            }
        }
        e
    }

    /// One iteration; false when converged (no step lowers the error).
    pub(super) fn iterate(&mut self, lobes: &mut [RgbSg]) -> bool {
        if self.f <= 0.0 {
            return false;
        }
        let n = lobes.len();
        let p = n * PER;
        let frames: Vec<Frame<f64>> = lobes
            .iter()
            .map(|l| Frame::from_unit_axis(l.axis))
            .collect();
        let mut a = vec![0.0; p * p];
        let mut grad = vec![0.0; p];
        let mut act: Vec<(usize, f64, f64, f64, f64)> = Vec::with_capacity(n);
        let mut idx = Vec::with_capacity(4 * n);
        let mut val = Vec::with_capacity(4 * n);
        for k in 0..self.s.len() {
            let d = self.s.dir[k];
            act.clear();
            let mut m = self.base[k];
            for (l, lobe) in lobes.iter().enumerate() {
                let t = lobe.nu * (d - lobe.axis).length_squared();
                if t >= CUTOFF {
                    continue;
                }
                let g = (-t).exp();
                for ch in 0..3 {
                    m[ch] += lobe.c[ch] * g;
                }
                let two_nu = 2.0 * lobe.nu;
                act.push((
                    l,
                    g,
                    two_nu * d.dot(frames[l].x()),
                    two_nu * d.dot(frames[l].y()),
                    -t,
                ));
            }
            let w = self.s.w[k];
            for ch in 0..3 {
                let r = m[ch] - self.s.val[k][ch];
                idx.clear();
                val.clear();
                for &(l, g, da, db, dn) in &act {
                    let b = lobes[l].c[ch] * g;
                    idx.extend_from_slice(&[l * PER, l * PER + 1, l * PER + 2, l * PER + 3 + ch]);
                    val.extend_from_slice(&[b * da, b * db, b * dn, b]);
                }
                for u in 0..idx.len() {
                    let wu = w * val[u];
                    grad[idx[u]] += wu * r;
                    let row = idx[u] * p;
                    for v in u..idx.len() {
                        a[row + idx[v]] += wu * val[v];
                    }
                }
            }
        }
        let (mut damping, mut f) = (self.lambda, self.f);
        let step = damped_step(
            &mut a,
            &grad,
            p,
            10,
            &mut damping,
            &mut f,
            lobes,
            |delta, lobes| {
                lobes
                    .iter()
                    .enumerate()
                    .map(|(l, lobe)| self.apply(lobe, &frames[l], &delta[l * PER..(l + 1) * PER]))
                    .collect()
            },
            |trial| self.objective(trial),
        );
        (self.lambda, self.f) = (damping, f);
        matches!(step, Step::Accepted { improvement } if improvement > 1e-12)
    }

    fn apply(&self, lobe: &RgbSg, frame: &Frame<f64>, d: &[f64]) -> RgbSg {
        let (mut da, mut db) = (d[0], d[1]);
        let len = (da * da + db * db).sqrt();
        if len > 0.5 {
            da *= 0.5 / len;
            db *= 0.5 / len;
        }
        let axis = (lobe.axis + frame.x() * da + frame.y() * db).normalize();
        let nu = (lobe.nu * d[2].clamp(-3.0, 3.0).exp()).clamp(NU_MIN, NU_MAX);
        let mut c = lobe.c;
        for ch in 0..3 {
            c[ch] = (c[ch] * d[3 + ch].clamp(-5.0, 5.0).exp()).max(self.floor);
        }
        RgbSg { axis, nu, c }
    }
}

/// The outcome of [`damped_step`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Step {
    /// The normal matrix is zero: no parameter moves the objective.
    Flat,
    /// No damping gave a step that lowers the objective.
    Rejected,
    /// A step was taken; `improvement` is the relative decrease of the objective.
    Accepted {
        /// `(f_old − f_new) / f_old`.
        improvement: f64,
    },
}

/// One Levenberg–Marquardt step with Marquardt's diagonal damping, shared by the environment fit
/// and the SG fits of NDFs. `a` holds the upper triangle of the Gauss–Newton matrix `JᵀWJ`
/// (`p × p`, row-major; mirrored here) and `grad` the gradient `JᵀW r`. For up to `tries`
/// dampings it solves `(A + damping · max(diag A, 1e-9 max diag A) + 1e-15 max diag A) δ = −grad`
/// (a failed factorisation multiplies `damping` by 10), builds `trial(δ, lobes)` and takes it when
/// `objective` falls below `*f` (then `damping` shrinks by 0.3, floored at 1e-12), else
/// multiplies `damping` by 8 and stops beyond 1e12. Only steps that lower the objective are taken.
#[allow(clippy::too_many_arguments)]
pub(crate) fn damped_step<L: Copy>(
    a: &mut [f64],
    grad: &[f64],
    p: usize,
    tries: usize,
    damping: &mut f64,
    f: &mut f64,
    lobes: &mut [L],
    trial: impl Fn(&[f64], &[L]) -> Vec<L>,
    objective: impl Fn(&[L]) -> f64,
) -> Step {
    mirror_upper(a, p);
    let dmax = (0..p).map(|i| a[i * p + i]).fold(0.0f64, f64::max);
    if dmax <= 0.0 {
        return Step::Flat;
    }
    for _ in 0..tries {
        let mut m = a.to_vec();
        for i in 0..p {
            m[i * p + i] += *damping * a[i * p + i].max(dmax * 1e-9) + dmax * 1e-15;
        }
        let mut delta: Vec<f64> = grad.iter().map(|g| -g).collect();
        if !cholesky_solve(&mut m, &mut delta, p) {
            *damping *= 10.0;
            continue;
        }
        let candidate = trial(&delta, lobes);
        let ft = objective(&candidate);
        if ft < *f {
            let improvement = (*f - ft) / *f;
            *f = ft;
            lobes.copy_from_slice(&candidate);
            *damping = (*damping * 0.3).max(1e-12);
            return Step::Accepted { improvement };
        }
        *damping *= 8.0;
        if *damping > 1e12 {
            break;
        }
    }
    Step::Rejected
}

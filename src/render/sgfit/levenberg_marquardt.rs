//! Levenberg–Marquardt on `(tangent-plane axis, log ν, log c_R, log c_G, log c_B)` per lobe
//! (stages 1–3 of the fit, module docs of [`super`]), and the damped step it shares with the SG fits
//! of NDFs.

// Per-channel loops index several parallel `[f64; 3]` arrays at once; indices read clearest.
#![allow(clippy::needless_range_loop)]

use super::linalg::{cholesky_solve, mirror_upper};
use super::lobes::{eval_lobes, RgbSg, CUTOFF, NU_MAX, NU_MIN};
use super::samples::Samples;
use crate::math::Frame;

const PER: usize = 6;

pub(super) struct Lm<'a> {
    s: &'a Samples,
    base: &'a [[f64; 3]],
    floor: f64,
    /// Marquardt's damping and the current objective `Σ w |base + model − val|²`.
    damping: Damping,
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
            damping: Damping {
                lambda: 1e-3,
                f: 0.0,
                tries: 10,
            },
        };
        st.damping.f = st.objective(lobes);
        st
    }

    /// The current objective `Σ w |base + model − val|²`.
    pub(super) fn f(&self) -> f64 {
        self.damping.f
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
        if self.damping.f <= 0.0 {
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
        let mut damping = self.damping;
        let trial = |delta: &[f64], lobes: &[RgbSg]| -> Vec<RgbSg> {
            let at = |l: usize| &delta[l * PER..(l + 1) * PER];
            lobes
                .iter()
                .enumerate()
                .map(|(l, lobe)| self.apply(lobe, &frames[l], at(l)))
                .collect()
        };
        let step = damping.step(&mut a, &grad, lobes, |t| self.objective(t), trial);
        self.damping = damping;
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

/// The outcome of [`Damping::step`].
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

/// The state of a Levenberg–Marquardt descent with Marquardt's diagonal damping, shared by the
/// environment fit and the SG fits of NDFs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Damping {
    /// The damping factor.
    pub(crate) lambda: f64,
    /// The current value of the objective.
    pub(crate) f: f64,
    /// How many dampings one [`Damping::step`] tries.
    pub(crate) tries: usize,
}

impl Damping {
    /// One step. `a` holds the upper triangle of the Gauss–Newton matrix `JᵀWJ` (`p × p`,
    /// row-major, `p = grad.len()`; mirrored here) and `grad` the gradient `JᵀW r`. For up to
    /// `tries` dampings it solves `(A + λ · max(diag A, 1e-9 max diag A) + 1e-15 max diag A) δ =
    /// −grad` (a failed factorisation multiplies λ by 10), builds `trial(δ, lobes)` and takes it
    /// when `objective` falls below `f` (then λ shrinks by 0.3, floored at 1e-12), else multiplies
    /// λ by 8 and stops beyond 1e12. Only steps that lower the objective are taken.
    pub(crate) fn step<L: Copy>(
        &mut self,
        a: &mut [f64],
        grad: &[f64],
        lobes: &mut [L],
        objective: impl Fn(&[L]) -> f64,
        trial: impl Fn(&[f64], &[L]) -> Vec<L>,
    ) -> Step {
        let p = grad.len();
        mirror_upper(a, p);
        let dmax = (0..p).map(|i| a[i * p + i]).fold(0.0f64, f64::max);
        if dmax <= 0.0 {
            return Step::Flat;
        }
        for _ in 0..self.tries {
            let mut m = a.to_vec();
            for i in 0..p {
                m[i * p + i] += self.lambda * a[i * p + i].max(dmax * 1e-9) + dmax * 1e-15;
            }
            let mut delta: Vec<f64> = grad.iter().map(|g| -g).collect();
            if !cholesky_solve(&mut m, &mut delta, p) {
                self.lambda *= 10.0;
                continue;
            }
            let candidate = trial(&delta, lobes);
            let ft = objective(&candidate);
            if ft < self.f {
                let improvement = (self.f - ft) / self.f;
                self.f = ft;
                lobes.copy_from_slice(&candidate);
                self.lambda = (self.lambda * 0.3).max(1e-12);
                return Step::Accepted { improvement };
            }
            self.lambda *= 8.0;
            if self.lambda > 1e12 {
                break;
            }
        }
        Step::Rejected
    }
}

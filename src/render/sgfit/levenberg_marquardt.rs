//! Levenberg–Marquardt with Marquardt's diagonal damping, one loop for every lobe fit of the
//! crate (the environment fit's stages and the SG fits of NDFs, [`crate::render::sgndf`]), and the
//! environment fit's problem on `(tangent-plane axis, log ν, log c_R, log c_G, log c_B)` per lobe.
//!
//! A [`Problem`] states a weighted least-squares objective `f(x) = Σ w r(x)²` over blocks of
//! parameters, its Gauss–Newton normal equations `JᵀWJ δ = −JᵀW r`, and how a step moves a block
//! (inside the problem's stated limits). [`Lm::iterate`] solves the damped system for up to
//! [`Lm::tries`] dampings and takes the first step whose objective is finite and lower than the
//! current one; a step that raises the objective (or makes it non-finite) is rolled back and the
//! damping raised, so the objective never rises from one accepted step to the next.

use super::linalg::{cholesky_solve, mirror_upper};
use super::lobes::{RgbSg, CUTOFF, NU_MIN};
use super::samples::Samples;
use crate::math::{Frame, Vec3};

/// A weighted least-squares problem over blocks of [`Problem::PER`] parameters each.
pub(crate) trait Problem {
    /// One block (a lobe).
    type Block: Copy;
    /// Parameters per block.
    const PER: usize;
    /// The objective `Σ w r²` at `blocks`.
    fn objective(&self, blocks: &[Self::Block]) -> f64;
    /// Adds the upper triangle of `JᵀWJ` to `a` (`p × p`, row-major, `p = PER · blocks.len()`)
    /// and `JᵀW r` to `grad` (both zero on entry).
    fn normal_equations(&self, blocks: &[Self::Block], a: &mut [f64], grad: &mut [f64]);
    /// The blocks moved by the step `delta` (`PER` entries per block), inside the limits.
    fn moved(&self, blocks: &[Self::Block], delta: &[f64]) -> Vec<Self::Block>;
}

/// The outcome of one [`Lm::iterate`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Step {
    /// The normal matrix is zero: no parameter moves the objective.
    Flat,
    /// No damping gave a step that lowers the objective; nothing moved.
    Rejected,
    /// A step was taken; `improvement` is the relative decrease of the objective.
    Accepted {
        /// `(f_old − f_new) / f_old`.
        improvement: f64,
    },
}

/// The state of one descent: Marquardt's damping factor and the current objective.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Lm {
    /// The damping factor λ.
    lambda: f64,
    /// The current value of the objective.
    f: f64,
    /// How many dampings one [`Lm::iterate`] tries.
    pub(crate) tries: usize,
}

impl Lm {
    /// A descent from `blocks` (λ = 1e-3, 10 tries per iteration).
    pub(crate) fn new<P: Problem>(problem: &P, blocks: &[P::Block]) -> Self {
        Self {
            lambda: 1e-3,
            f: problem.objective(blocks),
            tries: 10,
        }
    }

    /// One iteration. For up to `tries` dampings it solves `(A + λ · max(diag A, 1e-9 max diag
    /// A) + 1e-15 max diag A) δ = −grad` (`A = JᵀWJ`; a failed factorisation multiplies λ by 10),
    /// moves the blocks by δ and keeps the result when its objective is finite and below the
    /// current one (then λ shrinks by 0.3, floored at 1e-12); otherwise the step is rolled back,
    /// λ is multiplied by 8, and the search stops beyond 1e12.
    pub(crate) fn iterate<P: Problem>(&mut self, problem: &P, blocks: &mut [P::Block]) -> Step {
        if !(self.f > 0.0 && self.f.is_finite()) {
            return Step::Flat;
        }
        let p = blocks.len() * P::PER;
        let mut a = vec![0.0; p * p];
        let mut grad = vec![0.0; p];
        problem.normal_equations(blocks, &mut a, &mut grad);
        mirror_upper(&mut a, p);
        let dmax = (0..p).map(|i| a[i * p + i]).fold(0.0f64, f64::max);
        if !(dmax > 0.0 && dmax.is_finite()) {
            return Step::Flat;
        }
        for _ in 0..self.tries {
            let mut m = a.clone();
            for i in 0..p {
                m[i * p + i] += self.lambda * a[i * p + i].max(dmax * 1e-9) + dmax * 1e-15;
            }
            let mut delta: Vec<f64> = grad.iter().map(|g| -g).collect();
            if !cholesky_solve(&mut m, &mut delta, p) {
                self.lambda *= 10.0;
                continue;
            }
            let candidate = problem.moved(blocks, &delta);
            let ft = problem.objective(&candidate);
            if ft.is_finite() && ft < self.f {
                let improvement = (self.f - ft) / self.f;
                self.f = ft;
                blocks.copy_from_slice(&candidate);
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

    /// Iterates until a step lowers the objective by at most `tol` (relative), no step lowers it,
    /// or after `iterations`; `each` sees the objective after every iteration. Returns the
    /// iterations taken.
    pub(crate) fn run<P: Problem>(
        &mut self,
        problem: &P,
        blocks: &mut [P::Block],
        iterations: usize,
        tol: f64,
        each: &mut dyn FnMut(f64),
    ) -> usize {
        for it in 0..iterations {
            let step = self.iterate(problem, blocks);
            if step == Step::Flat {
                return it;
            }
            each(self.f);
            if !matches!(step, Step::Accepted { improvement } if improvement > tol) {
                return it + 1;
            }
        }
        iterations
    }
}

/// Parameters per lobe of [`SgProblem`]: two axis steps, `log ν`, three `log c`.
const SG_PER: usize = 6;

/// The environment fit's problem: lobes against `s.val − base` on the samples `s`, each lobe on
/// `(axis step along its frame's x and y, log ν, log c_R, log c_G, log c_B)`, with ν kept in
/// `[NU_MIN, nu_max]` and the amplitudes in `[floor, c_max]`.
pub(super) struct SgProblem<'a> {
    pub(super) s: &'a Samples,
    pub(super) base: &'a [[f64; 3]],
    pub(super) floor: f64,
    pub(super) nu_max: f64,
    pub(super) c_max: f64,
}

impl Problem for SgProblem<'_> {
    type Block = RgbSg;
    const PER: usize = SG_PER;

    fn objective(&self, lobes: &[RgbSg]) -> f64 {
        let model = self.s.model(lobes);
        self.s.error2_with_base(&model, self.base)
    }

    fn normal_equations(&self, lobes: &[RgbSg], a: &mut [f64], grad: &mut [f64]) {
        const PER: usize = SG_PER;
        let p = grad.len();
        let frames: Vec<Frame<f64>> = lobes
            .iter()
            .map(|l| Frame::from_unit_axis(l.axis))
            .collect();
        let mut act: Vec<(usize, f64, f64, f64, f64)> = Vec::with_capacity(lobes.len());
        let mut idx = Vec::with_capacity(4 * lobes.len());
        let mut val = Vec::with_capacity(4 * lobes.len());
        let s = self.s;
        for (((&d, &w), &target), &base) in s.dir.iter().zip(&s.w).zip(&s.val).zip(self.base) {
            act.clear();
            let mut m = base;
            for (l, lobe) in lobes.iter().enumerate() {
                let t = lobe.nu * (d - lobe.axis).length_squared();
                if t >= CUTOFF {
                    continue;
                }
                let g = (-t).exp();
                for (mc, cc) in m.iter_mut().zip(lobe.c) {
                    *mc += cc * g;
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
            for (ch, (mc, vc)) in m.iter().zip(target).enumerate() {
                let r = mc - vc;
                idx.clear();
                val.clear();
                for &(l, g, da, db, dn) in &act {
                    let b = lobes[l].c[ch] * g;
                    idx.extend_from_slice(&[l * PER, l * PER + 1, l * PER + 2, l * PER + 3 + ch]);
                    val.extend_from_slice(&[b * da, b * db, b * dn, b]);
                }
                for (u, (&iu, &vu)) in idx.iter().zip(&val).enumerate() {
                    let wu = w * vu;
                    grad[iu] += wu * r;
                    let row = iu * p;
                    for (&iv, &vv) in idx[u..].iter().zip(&val[u..]) {
                        a[row + iv] += wu * vv;
                    }
                }
            }
        }
    }

    /// Axis steps clamped to 0.5 (tangent plane), `log ν` steps to ±3, `log c` steps to ±5; then
    /// ν into `[NU_MIN, nu_max]` and every amplitude into `[floor, c_max]`.
    fn moved(&self, lobes: &[RgbSg], delta: &[f64]) -> Vec<RgbSg> {
        lobes
            .iter()
            .zip(delta.chunks_exact(Self::PER))
            .map(|(lobe, d)| {
                let axis = tilted_axis(lobe.axis, [d[0], d[1]], 0.5);
                let nu = (lobe.nu * d[2].clamp(-3.0, 3.0).exp()).clamp(NU_MIN, self.nu_max);
                let c = std::array::from_fn(|ch| {
                    (lobe.c[ch] * d[3 + ch].clamp(-5.0, 5.0).exp()).clamp(self.floor, self.c_max)
                });
                RgbSg { axis, nu, c }
            })
            .collect()
    }
}

/// The unit `axis` moved by the tangent step `d` (in the axis's frame [`Frame::from_unit_axis`],
/// `axis + d₀ x + d₁ y`, normalised), the step's length clamped to `max`: the axis update of
/// both fits (a trust region on the step's angle, about `max` radians).
pub(crate) fn tilted_axis(axis: Vec3<f64>, d: [f64; 2], max: f64) -> Vec3<f64> {
    let frame = Frame::from_unit_axis(axis);
    let len = d[0].hypot(d[1]);
    let k = if len > max { max / len } else { 1.0 };
    (axis + frame.x() * (k * d[0]) + frame.y() * (k * d[1])).normalize()
}

/// Levenberg–Marquardt on `lobes` against `s.val − base` for at most `iters` iterations (stops
/// when no step lowers the error by more than 1e-12, relative).
pub(super) fn lm(problem: &SgProblem, lobes: &mut [RgbSg], iters: usize) {
    Lm::new(problem, lobes).run(problem, lobes, iters, 1e-12, &mut |_| {});
}

#[cfg(test)]
mod tests {
    use super::{Lm, Problem, Step};

    /// `f(x) = (x − 1)²` on one parameter, with a `moved` that overshoots by `gain` (a step the
    /// Gauss–Newton model trusts too much): the loop must roll back every step that raises `f`.
    struct Overshoot {
        gain: f64,
    }

    impl Problem for Overshoot {
        type Block = f64;
        const PER: usize = 1;
        fn objective(&self, x: &[f64]) -> f64 {
            (x[0] - 1.0).powi(2)
        }
        fn normal_equations(&self, x: &[f64], a: &mut [f64], grad: &mut [f64]) {
            a[0] += 1.0;
            grad[0] += x[0] - 1.0;
        }
        fn moved(&self, x: &[f64], delta: &[f64]) -> Vec<f64> {
            vec![x[0] + self.gain * delta[0]]
        }
    }

    #[test]
    fn a_step_that_raises_the_objective_is_rolled_back() {
        // A step three times too long raises f at small damping; only damped steps are taken.
        let p = Overshoot { gain: 3.0 };
        let mut x = [0.0];
        let mut lm = Lm::new(&p, &x);
        let mut last = lm.f;
        for _ in 0..30 {
            let before = x;
            match lm.iterate(&p, &mut x) {
                Step::Accepted { improvement } => {
                    assert!(improvement > 0.0 && lm.f < last, "{} after {last}", lm.f);
                }
                Step::Rejected | Step::Flat => assert_eq!(x, before, "a rejected step moved x"),
            }
            assert_eq!(lm.f, p.objective(&x));
            last = lm.f;
        }
        assert!(last < 1e-6, "{last}");
        // A step that makes the objective non-finite is never taken.
        let p = Overshoot { gain: f64::NAN };
        let mut x = [0.0];
        let mut lm = Lm::new(&p, &x);
        assert_eq!(lm.iterate(&p, &mut x), Step::Rejected);
        assert_eq!(x, [0.0]);
    }
}

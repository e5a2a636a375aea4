//! Local re-solves for many lobes (module docs of [`super`], stages 2 and 3): above
//! [`JOINT_LOBES`] background lobes, the amplitude re-solve and the Levenberg–Marquardt steps
//! work on one lobe's neighbourhood — the [`NEIGHBOURHOOD`] lobes that overlap it most, by the
//! normalised inner product `⟨G_a, G_b⟩ / (‖G_a‖ ‖G_b‖)` — with every other lobe held fixed in
//! the base model. Each re-solve keeps the objective from rising, as the joint ones do.

use super::greedy::{nnls_amplitudes, Amplitudes};
use super::levenberg_marquardt::{lm, SgProblem};
use super::lobes::{rgb, RgbSg};

/// Up to this many background lobes every re-solve is joint (all lobes at once).
pub(super) const JOINT_LOBES: usize = 48;
/// Lobes in one neighbourhood (the lobe itself included).
pub(super) const NEIGHBOURHOOD: usize = 16;

/// `ln ∫ exp(2ν_a(v·p_a − 1)) exp(2ν_b(v·p_b − 1)) dω − ln 4π` (unit amplitudes), in closed
/// form: `−2ν_a − 2ν_b + r + ln((1 − e^{−2r}) / 2r)`, `r = |2ν_a p_a + 2ν_b p_b|`.
fn ln_inner(a: &RgbSg, b: &RgbSg) -> f64 {
    let r = (a.axis * (2.0 * a.nu) + b.axis * (2.0 * b.nu)).length();
    let shape = if r > 1e-12 {
        (-(-2.0 * r).exp_m1() / (2.0 * r)).ln()
    } else {
        0.0
    };
    -2.0 * (a.nu + b.nu) + r + shape
}

/// The normalised inner product of two lobes' shapes, in `[0, 1]`.
pub(super) fn overlap(a: &RgbSg, b: &RgbSg) -> f64 {
    (ln_inner(a, b) - 0.5 * (ln_inner(a, a) + ln_inner(b, b))).exp()
}

/// Lobe `i` and the `NEIGHBOURHOOD − 1` lobes overlapping it most (ties by index), sorted.
pub(super) fn neighbourhood(lobes: &[RgbSg], i: usize) -> Vec<usize> {
    let mut others: Vec<(f64, usize)> = (0..lobes.len())
        .filter(|&j| j != i)
        .map(|j| (overlap(&lobes[i], &lobes[j]), j))
        .collect();
    others.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)));
    let mut out: Vec<usize> = std::iter::once(i)
        .chain(others.into_iter().take(NEIGHBOURHOOD - 1).map(|o| o.1))
        .collect();
    out.sort_unstable();
    out
}

/// Re-solves the lobes `idx` of `lobes` against the samples `limits.s` (within the limits of
/// `limits`, its base ignored) with every other lobe fixed:
/// amplitudes (bounded least squares) when `amplitudes`, then `iters` Levenberg–Marquardt
/// iterations; `model` (the sum of all lobes at the samples) is kept up to date. Rolled back
/// when the error on the samples would rise.
pub(super) fn refine_local(
    limits: &SgProblem,
    model: &mut [[f64; 3]],
    lobes: &mut [RgbSg],
    idx: &[usize],
    amplitudes: bool,
    iters: usize,
) {
    let s = limits.s;
    let amp = Amplitudes {
        floor: limits.floor,
        c_max: limits.c_max,
    };
    let mut local: Vec<RgbSg> = idx.iter().map(|&j| lobes[j]).collect();
    let own = s.model(&local);
    let base: Vec<[f64; 3]> = model
        .iter()
        .zip(&own)
        .map(|(m, o)| rgb::sub(*m, *o))
        .collect();
    let before = s.error2_with_base(&own, &base);
    if amplitudes {
        nnls_amplitudes(s, &base, &mut local, amp);
    }
    let problem = SgProblem {
        base: &base,
        ..*limits
    };
    lm(&problem, &mut local, iters);
    let after_model = s.model(&local);
    let after = s.error2_with_base(&after_model, &base);
    if after.is_nan() || after > before {
        return;
    }
    for (&j, l) in idx.iter().zip(&local) {
        lobes[j] = *l;
    }
    for ((m, b), o) in model.iter_mut().zip(&base).zip(&after_model) {
        *m = rgb::add(*b, *o);
    }
}

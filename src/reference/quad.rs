//! One-dimensional globally adaptive Gauss–Kronrod quadrature (7-point Gauss / 15-point Kronrod),
//! the building block of the sphere quadrature in [`super::sphere`].
//!
//! The interval is first cut at caller-given breakpoints (where the integrand has kinks or narrow
//! features), then the panel with the largest error estimate is bisected until the summed estimate
//! meets `max(abs_tol, rel_tol · |I|)` or a cap on bisections is reached. The per-panel estimate is
//! QUADPACK's (`qk15`): `resasc · min(1, (200 |K15 − G7| / resasc)^{3/2})`, floored at
//! `50 ε ∫|f|`. Nothing here knows about lobes.

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::f64::consts::PI;

/// A numerical integral with its estimated absolute error.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Estimate {
    /// The value of the integral.
    pub value: f64,
    /// Estimated absolute error (an estimate, not a bound; conservative on smooth panels).
    pub error: f64,
}

impl Estimate {
    /// The estimated relative error `error / |value|` (`+∞` or NaN for a zero value).
    pub fn rel_error(&self) -> f64 {
        self.error / self.value.abs()
    }
}

/// Stopping rule of [`integrate`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Absolute error target.
    pub abs_tol: f64,
    /// Relative error target (relative to the running `|I|`).
    pub rel_tol: f64,
    /// At most this many bisections (each costs 30 evaluations) after the initial panels.
    pub max_splits: usize,
}

impl Default for Options {
    /// `abs_tol = 0`, `rel_tol = 1e-12`, `max_splits = 2000`.
    fn default() -> Self {
        Self {
            abs_tol: 0.0,
            rel_tol: 1e-12,
            max_splits: 2000,
        }
    }
}

/// Kronrod abscissae on [−1, 1] (positive half, descending; the last is the centre). The odd
/// indices 1, 3, 5 and the centre are the 7-point Gauss nodes. (QUADPACK `qk15`.)
#[allow(clippy::excessive_precision)] // the published digits (QUADPACK)
const XGK: [f64; 8] = [
    0.991_455_371_120_812_639_206_854_697_526_329,
    0.949_107_912_342_758_524_526_189_684_047_851,
    0.864_864_423_359_769_072_789_712_788_640_926,
    0.741_531_185_599_394_439_863_864_773_280_788,
    0.586_087_235_467_691_130_294_144_845_693_013,
    0.405_845_151_377_397_166_906_606_412_076_961,
    0.207_784_955_007_898_467_600_689_403_773_245,
    0.0,
];
/// Kronrod weights for [`XGK`].
#[allow(clippy::excessive_precision)] // the published digits (QUADPACK)
const WGK: [f64; 8] = [
    0.022_935_322_010_529_224_963_732_008_058_970,
    0.063_092_092_629_978_553_290_700_663_189_204,
    0.104_790_010_322_250_183_839_876_322_541_518,
    0.140_653_259_715_525_918_745_189_590_510_238,
    0.169_004_726_639_267_902_826_583_426_598_550,
    0.190_350_578_064_785_409_913_256_402_421_014,
    0.204_432_940_075_298_892_414_161_999_234_649,
    0.209_482_141_084_727_828_012_999_174_891_714,
];
/// Gauss weights for the nodes `XGK[1], XGK[3], XGK[5]` and the centre.
#[allow(clippy::excessive_precision)] // the published digits (QUADPACK)
const WG: [f64; 4] = [
    0.129_484_966_168_869_693_270_611_432_679_082,
    0.279_705_391_489_276_667_901_467_771_423_780,
    0.381_830_050_505_118_944_950_369_775_488_975,
    0.417_959_183_673_469_387_755_102_040_816_327,
];

/// One panel of the adaptive rule.
#[derive(Clone, Copy, Debug)]
struct Panel {
    a: f64,
    b: f64,
    value: f64,
    error: f64,
    /// Kronrod integral of the auxiliary component (see [`integrate_aux`]).
    aux: f64,
}

impl PartialEq for Panel {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Panel {}
impl PartialOrd for Panel {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Panel {
    /// By error estimate (NaN sorts above everything, so a NaN panel is split first and the NaN
    /// reaches the result).
    fn cmp(&self, o: &Self) -> Ordering {
        self.error.abs().total_cmp(&o.error.abs())
    }
}

/// The G7/K15 pair on `[a, b]` for an integrand returning `(f, aux)`.
fn gk15<F: FnMut(f64) -> (f64, f64)>(f: &mut F, a: f64, b: f64) -> Panel {
    let c = 0.5 * (a + b);
    let h = 0.5 * (b - a);
    let mut fv = [0.0f64; 15];
    let mut aux_k = 0.0;
    let (fc, ac) = f(c);
    fv[7] = fc;
    let mut resk = WGK[7] * fc;
    let mut resg = WG[3] * fc;
    aux_k += WGK[7] * ac;
    for j in 0..7 {
        let dx = h * XGK[j];
        let (f1, a1) = f(c - dx);
        let (f2, a2) = f(c + dx);
        fv[j] = f1;
        fv[14 - j] = f2;
        resk += WGK[j] * (f1 + f2);
        aux_k += WGK[j] * (a1 + a2);
        if j % 2 == 1 {
            resg += WG[j / 2] * (f1 + f2);
        }
    }
    let mean = 0.5 * resk;
    let mut resabs = 0.0;
    let mut resasc = 0.0;
    for (j, &v) in fv.iter().enumerate() {
        let w = WGK[if j <= 7 { j } else { 14 - j }];
        resabs += w * v.abs();
        resasc += w * (v - mean).abs();
    }
    let ah = h.abs();
    let value = resk * h;
    resabs *= ah;
    resasc *= ah;
    let mut error = ((resk - resg) * h).abs();
    if resasc != 0.0 && error != 0.0 {
        error = resasc * (200.0 * error / resasc).powf(1.5).min(1.0);
    }
    if resabs > f64::MIN_POSITIVE / (50.0 * f64::EPSILON) {
        error = error.max(50.0 * f64::EPSILON * resabs);
    }
    if !value.is_finite() {
        error = f64::NAN;
    }
    Panel {
        a,
        b,
        value,
        error,
        aux: aux_k * h,
    }
}

/// Sorts `points`, keeps those strictly inside `(a, b)`, drops near-duplicates and adds the ends:
/// the panel edges for an integral over `[a, b]` (`a < b`).
pub fn panel_edges(a: f64, b: f64, points: &[f64]) -> Vec<f64> {
    let mut p: Vec<f64> = points
        .iter()
        .copied()
        .filter(|x| x.is_finite() && *x > a && *x < b)
        .collect();
    p.sort_by(f64::total_cmp);
    let min_gap = 1e-13 * (b - a).abs().max(a.abs()).max(b.abs());
    let mut out = Vec::with_capacity(p.len() + 2);
    out.push(a);
    for x in p {
        if x - out[out.len() - 1] > min_gap && b - x > min_gap {
            out.push(x);
        }
    }
    out.push(b);
    out
}

/// Integrates `f` over `[a, b]` (`a < b`) to `max(abs_tol, rel_tol · |I|)`, starting from panels cut
/// at `breakpoints` (any order; those outside `(a, b)` are ignored).
pub fn integrate(
    mut f: impl FnMut(f64) -> f64,
    a: f64,
    b: f64,
    breakpoints: &[f64],
    opts: &Options,
) -> Estimate {
    integrate_aux(|x| (f(x), 0.0), a, b, breakpoints, opts, |_| {}).0
}

/// As [`integrate`] for an integrand returning `(f, aux)`: `f` drives the adaptivity; `aux` is
/// integrated alongside with the same Kronrod weights and returned as the second value. The
/// nested sphere quadrature passes the inner integral's error estimate as `aux`, so the outer
/// result can add the propagated inner error to its own. `after_initial` is called once, with the
/// estimate from the initial panels, before any bisection (the sphere quadrature sets its inner
/// absolute tolerance from it).
pub(crate) fn integrate_aux(
    mut f: impl FnMut(f64) -> (f64, f64),
    a: f64,
    b: f64,
    breakpoints: &[f64],
    opts: &Options,
    after_initial: impl FnOnce(Estimate),
) -> (Estimate, f64) {
    let edges = panel_edges(a, b, breakpoints);
    let mut heap = BinaryHeap::with_capacity(edges.len() + 2 * opts.max_splits.min(1 << 16));
    for w in edges.windows(2) {
        heap.push(gk15(&mut f, w[0], w[1]));
    }
    let mut frozen: Vec<Panel> = Vec::new();
    let (mut value, mut error) = sums(&heap, &frozen);
    after_initial(Estimate { value, error });
    let mut splits = 0usize;
    loop {
        let target = opts.abs_tol.max(opts.rel_tol * value.abs());
        if error <= target {
            // The running sums drift; confirm with exact sums before stopping.
            let (v, e) = sums(&heap, &frozen);
            value = v;
            error = e;
            if error <= opts.abs_tol.max(opts.rel_tol * value.abs()) {
                break;
            }
        }
        if splits >= opts.max_splits {
            break;
        }
        let Some(p) = heap.pop() else { break };
        let m = 0.5 * (p.a + p.b);
        if !(m > p.a && m < p.b) || (p.b - p.a) < 1e-15 * p.a.abs().max(p.b.abs()) {
            // Too narrow to split in f64: keep it as it is.
            frozen.push(p);
            if heap.is_empty() {
                break;
            }
            continue;
        }
        let l = gk15(&mut f, p.a, m);
        let r = gk15(&mut f, m, p.b);
        value += l.value + r.value - p.value;
        error += l.error + r.error - p.error;
        heap.push(l);
        heap.push(r);
        splits += 1;
        if !error.is_finite() || !value.is_finite() {
            // Resynchronise (a NaN panel poisons the running sums; inf − inf is NaN).
            let (v, e) = sums(&heap, &frozen);
            value = v;
            error = e;
        }
    }
    let (value, error) = sums(&heap, &frozen);
    let aux = neumaier(heap.iter().chain(frozen.iter()).map(|p| p.aux));
    (Estimate { value, error }, aux)
}

/// Compensated sums of the panels' values and errors.
fn sums(heap: &BinaryHeap<Panel>, frozen: &[Panel]) -> (f64, f64) {
    let all = || heap.iter().chain(frozen.iter());
    (
        neumaier(all().map(|p| p.value)),
        neumaier(all().map(|p| p.error)),
    )
}

/// Neumaier's compensated summation.
fn neumaier(xs: impl Iterator<Item = f64>) -> f64 {
    let mut s = 0.0f64;
    let mut c = 0.0f64;
    for x in xs {
        let t = s + x;
        if s.abs() >= x.abs() {
            c += (s - t) + x;
        } else {
            c += (x - t) + s;
        }
        s = t;
    }
    s + c
}

/// Ratio of successive offsets in [`graded`]. 4 rather than 2: it halves the breakpoints (the
/// initial panels dominate the cost of the sphere quadrature) and measured no loss of accuracy,
/// the bisection taking over where a panel is too coarse.
pub const GRADING_RATIO: f64 = 4.0;

/// Appends breakpoints graded geometrically around `c`: `c ± w·r^j` for `j = 0, 1, …`
/// (`r =` [`GRADING_RATIO`]) while the point lies inside `[a, b]` (`w > 0`), and `c` itself. Every
/// panel they make near `c` is no wider than `r − 1` times its distance from `c` (or `2w`), so a
/// feature at `c` of any scale from `w` to `b − a` is bracketed.
pub fn graded(c: f64, w: f64, a: f64, b: f64, out: &mut Vec<f64>) {
    graded_within(c, w, f64::INFINITY, a, b, out);
}

/// As [`graded`], but only up to the first offset `w·r^j ≥ reach`: for a feature known to be
/// confined to `reach` around `c`.
pub fn graded_within(c: f64, w: f64, reach: f64, a: f64, b: f64, out: &mut Vec<f64>) {
    if w.is_nan() || w <= 0.0 || !c.is_finite() {
        return;
    }
    let mut d = w;
    loop {
        let lo = c - d;
        let hi = c + d;
        if lo > a && lo < b {
            out.push(lo);
        }
        if hi > a && hi < b {
            out.push(hi);
        }
        if (lo <= a && hi >= b) || !d.is_finite() || d >= reach {
            break;
        }
        d *= GRADING_RATIO;
    }
    if c > a && c < b {
        out.push(c);
    }
}

/// Wraps an angle into `[−π, π]`.
pub fn wrap_angle(x: f64) -> f64 {
    let t = 2.0 * PI;
    x - t * (x / t).round()
}

/// As [`graded`] on the circle: breakpoints `c ± w·r^j` for `w·r^j < π`, plus `c` and `c + π`,
/// wrapped into `[−π, π]` (for periodic integrands integrated over one period `[−π, π]`).
pub fn graded_periodic(c: f64, w: f64, out: &mut Vec<f64>) {
    graded_periodic_within(c, w, PI, out);
}

/// As [`graded_periodic`], but only up to the first offset `w·r^j ≥ reach` (and without `c + π`
/// unless the grading reaches it).
pub fn graded_periodic_within(c: f64, w: f64, reach: f64, out: &mut Vec<f64>) {
    if !c.is_finite() {
        return;
    }
    out.push(wrap_angle(c));
    if reach >= PI {
        out.push(wrap_angle(c + PI));
    }
    if w.is_nan() || w <= 0.0 {
        return;
    }
    let mut d = w;
    while d < PI {
        out.push(wrap_angle(c - d));
        out.push(wrap_angle(c + d));
        if d >= reach {
            break;
        }
        d *= GRADING_RATIO;
    }
}

/// `n`-point Gauss–Legendre nodes and weights on [−1, 1], by Newton's method on the Legendre
/// polynomial (accurate to rounding for the small `n` used here).
pub fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    (0..n)
        .map(|k| {
            let mut x = (std::f64::consts::PI * (k as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, x);
                for j in 2..=n {
                    let p2 = ((2 * j - 1) as f64 * x * p1 - (j - 1) as f64 * p0) / j as f64;
                    p0 = p1;
                    p1 = p2;
                }
                let pn = if n == 0 { 1.0 } else { p1 };
                dp = n as f64 * (x * pn - p0) / (x * x - 1.0);
                let dx = pn / dp;
                x -= dx;
                if dx.abs() < 1e-15 {
                    break;
                }
            }
            (x, 2.0 / ((1.0 - x * x) * dp * dp))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tight() -> Options {
        Options {
            abs_tol: 0.0,
            rel_tol: 1e-13,
            max_splits: 5000,
        }
    }

    /// `∫_0^1 f` with `breaks` at the tight tolerance, and how many times `f` was called.
    fn counted(f: impl Fn(f64) -> f64, breaks: &[f64]) -> (Estimate, usize) {
        let mut n = 0;
        let e = integrate(
            |x| {
                n += 1;
                f(x)
            },
            0.0,
            1.0,
            breaks,
            &tight(),
        );
        (e, n)
    }

    #[test]
    fn polynomials_are_exact_on_one_panel() {
        // K15 integrates degree ≤ 22 exactly; a degree-13 polynomial needs no split.
        let (e, n) = counted(|x| x.powi(13) + 3.0 * x.powi(6), &[]);
        assert!((e.value - (1.0 / 14.0 + 3.0 / 7.0)).abs() < 1e-15, "{e:?}");
        assert_eq!(n, 15);
    }

    #[test]
    fn endpoint_singularity_converges() {
        let e = integrate(|x| x.sqrt(), 0.0, 1.0, &[], &tight());
        assert!((e.value - 2.0 / 3.0).abs() < 1e-13, "{e:?}");
        assert!(e.error < 1e-12);
        let e = integrate(|x| 1.0 / x.sqrt(), 0.0, 1.0, &[], &tight());
        assert!((e.value - 2.0).abs() < 1e-11, "{e:?}");
    }

    #[test]
    fn kink_at_a_breakpoint_costs_one_panel_per_side() {
        let (e, n) = counted(|x| (x - 0.3).abs(), &[0.3, 5.0, -1.0, 0.3]);
        assert!((e.value - (0.045 + 0.245)).abs() < 1e-15, "{e:?}");
        assert_eq!(n, 30);
    }

    #[test]
    fn narrow_gaussian_is_found_with_graded_breakpoints() {
        // A feature of width 1e-7 at an arbitrary place: invisible to a plain rule, found once
        // breakpoints are graded around it.
        let (c, w) = (0.123_456_789, 1e-7);
        let f = |x: f64| (-((x - c) / w).powi(2)).exp();
        let exact = w * PI.sqrt();
        let blind = integrate(f, 0.0, 1.0, &[], &tight());
        assert!(
            blind.value < 0.5 * exact,
            "plain rule should miss it: {blind:?}"
        );
        let mut bp = Vec::new();
        graded(c, w, 0.0, 1.0, &mut bp);
        assert!(bp.len() < 60);
        let e = integrate(f, 0.0, 1.0, &bp, &tight());
        // The f64 spacing near c is 1.4e-10 of the width: positions limit the accuracy here.
        assert!((e.value / exact - 1.0).abs() < 1e-10, "{e:?}");
        assert!(e.error <= 1e-12 * exact);
    }

    #[test]
    fn graded_brackets_every_scale() {
        let mut bp = Vec::new();
        graded(0.0, 1e-3, -1.0, 1.0, &mut bp);
        let e = panel_edges(-1.0, 1.0, &bp);
        for w in e.windows(2) {
            let dist = w[0].abs().min(w[1].abs());
            assert!(
                w[1] - w[0] <= (GRADING_RATIO - 1.0) * dist + 1e-3 + 1e-15,
                "{w:?}"
            );
        }
        let mut bp = Vec::new();
        graded_periodic(3.1, 1e-3, &mut bp);
        assert!(bp.iter().all(|x| x.abs() <= PI));
    }

    #[test]
    fn cap_reports_unconverged_error() {
        let opts = Options {
            max_splits: 3,
            ..tight()
        };
        let e = integrate(|x| 1.0 / x.sqrt(), 0.0, 1.0, &[], &opts);
        assert!(e.error > 1e-6, "{e:?}");
    }

    #[test]
    fn nan_propagates() {
        let e = integrate(|_| f64::NAN, 0.0, 1.0, &[], &Options::default());
        assert!(e.value.is_nan());
    }
}

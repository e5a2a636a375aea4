//! Parity of the bulk operator kernels (`glsl/integral.comp`, `product.comp`, `convolve.comp`,
//! `inner_sg.comp`, `inner_asg.comp`) with their CPU twins in f64, on lavapipe (or `ASG_DEVICE`),
//! validation on and every validation message an error. Skip/require rules as tests/gpu_eval.rs.
//!
//! Inputs are stiff: bandwidths log-uniform in 1e-3..1e6 (ratios to 1e9), random frames of both
//! handednesses, amplitudes 1e-30..1e30, zero lobes, grazing (≈90°), 135° and antipodal pairs;
//! over 10^6 elements in all. Every GPU output must be finite (the blocking calls refuse NaN/Inf,
//! so an `Ok` is already that check). The f64 reference runs on the f32 inputs widened, so input
//! rounding is not counted; the bounds are stated at each test.
#![cfg(feature = "loader")]

mod common;
mod common_gpu;

use asg::gpu::ops::{Convolve, InnerAsgAsg, InnerAsgSg, Integral, Ndf, Product, Warp};
use asg::gpu::{Buffer, Context, GpuAsg, GpuSg, MemoryUse, Op, Timed};
use asg::math::convolve::convolve;
use asg::math::inner::{inner_asg_asg, inner_asg_sg_paper, InnerSgMethod};
use asg::math::integral::{integral, IntegralMethod, K3};
use asg::math::product::{product, product_form, sym3_eigen, ProductMethod};
use asg::{Asg, Error, Frame, Sg, Vec3};
use common::{log_uniform, near_peak, random_frame, rng, unit_vec, Rotation};
use common_gpu::{bound, filled, host_submit, inner_sg_bound, with_context};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

const EPS: f64 = f32::EPSILON as f64;
const LN_1E30: f64 = 69.077_552_789_821_37;

/// A random frame with either handedness.
fn frame(r: &mut ChaCha8Rng) -> Frame<f64> {
    let f = random_frame(r);
    if r.random_bool(0.5) {
        f
    } else {
        Frame::new(f.x(), -f.y(), f.z()).unwrap()
    }
}

/// A stiff lobe: bandwidths log-uniform in `lo..1e6`, log c uniform in `±log_c`, every 50th the
/// zero lobe (when `zeros`).
fn lobe(r: &mut ChaCha8Rng, lo: f64, log_c: f64, zeros: bool) -> Asg<f64> {
    let l = log_uniform(r, lo, 1e6);
    let m = log_uniform(r, lo, 1e6);
    let c = if zeros && r.random_range(0..50) == 0 {
        f64::NEG_INFINITY
    } else {
        r.random_range(-log_c..log_c)
    };
    Asg::with_log_amplitude(frame(r), l, m, c).unwrap()
}

/// Every lobe a recorded kernel wrote into `b` (each checked as a lobe).
fn read_lobes(b: &Buffer<GpuAsg>) -> Vec<Asg<f32>> {
    b.read(0, b.len())
        .unwrap()
        .iter()
        .map(|p| p.to_asg().unwrap())
        .collect()
}

/// `n` stiff f32 lobes ([`lobe`] with bandwidths from `lo`, log c in ±69, zero lobes included).
fn stiff_lobes(r: &mut ChaCha8Rng, n: usize, lo: f64) -> Vec<Asg<f32>> {
    (0..n)
        .map(|_| lobe(r, lo, LN_1E30, true).cast::<f32>())
        .collect()
}

/// A partner lobe of `a`: its axis rotated away from `a`'s by `angle`.
fn partner(r: &mut ChaCha8Rng, a: &Asg<f64>, angle: f64, log_c: f64) -> Asg<f64> {
    let fa = a.frame();
    let t = unit_vec(r);
    let tangent = (t - fa.z() * t.dot(fa.z())).normalize();
    let fb = Rotation::about(tangent, angle).frame(fa);
    let fb = if r.random_bool(0.5) {
        fb
    } else {
        Frame::new(fb.x(), -fb.y(), fb.z()).unwrap()
    };
    let g = lobe(r, 1e-3, log_c, false);
    Asg::with_log_amplitude(fb, g.lambda(), g.mu(), g.log_c()).unwrap()
}

/// The angle class of pair `i`: mostly near (0..0.5 rad), some grazing, 135° and antipodal.
fn pair_angle(r: &mut ChaCha8Rng, i: usize) -> (f64, bool) {
    match i % 20 {
        0 => (std::f64::consts::PI, true),
        1 => (135f64.to_radians(), false),
        2 | 3 => (
            std::f64::consts::FRAC_PI_2 + r.random_range(-0.05..0.05),
            false,
        ),
        _ => (r.random_range(0.0..0.5), false),
    }
}

/// Pairs for the product kernels, in f32 (antipodal ones flagged).
fn product_pairs(n: usize, seed: u64, log_c: f64) -> (Vec<Asg<f32>>, Vec<Asg<f32>>, Vec<bool>) {
    let r = &mut rng(seed);
    let (mut a, mut b, mut anti) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..n {
        let x = lobe(r, 1e-3, log_c, true);
        let (angle, antipodal) = pair_angle(r, i);
        let y = if antipodal {
            let f = x.frame();
            let g = lobe(r, 1e-3, log_c, false);
            let flipped = Frame::new(f.x(), -f.y(), -f.z()).unwrap();
            Asg::with_log_amplitude(flipped, g.lambda(), g.mu(), g.log_c()).unwrap()
        } else {
            partner(r, &x, angle, log_c)
        };
        a.push(x.cast::<f32>());
        b.push(y.cast::<f32>());
        anti.push(antipodal);
    }
    (a, b, anti)
}

/// As tests/stiff.rs: the paper's axis is only defined to f32 rounding when the smallest
/// eigenvalue gap of `M` exceeds 1e-4 ‖M‖ (else the f32 and f64 axes legitimately differ).
fn well_conditioned_paper(a: &Asg<f64>, b: &Asg<f64>) -> bool {
    let e = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]].map(Vec3::from_array);
    let m = e.map(|u| e.map(|w| product_form(a, b, u, w)));
    let (ev, _) = sym3_eigen(m);
    ev[1] - ev[2] > 1e-4 * ev[0]
}

/// Why a pair is left out of a product comparison (each reason counted and printed).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Skip {
    /// The geometric factor `e^{log c' − log c_a − log c_b}` (f64) below e^-80 (the rule of
    /// tests/stiff.rs): the factors barely overlap, `Φ` at the peak is large and so is the f32
    /// rounding of `log c'` (`ε Σ|terms|` of `vᵀMv`); also where the f64 product is zero.
    Tiny,
    /// Paper method: the smallest eigenvalue gap of `M` below 1e-4 ‖M‖ (tests/stiff.rs): the
    /// paper's axis is not defined to f32 rounding.
    IllConditioned,
    /// [`grazing`].
    Grazing,
    /// [`bimodal`].
    Bimodal,
}

/// Grazing: the product axis `z'` (f64) within `GRAZING_*` of a factor's hemisphere boundary,
/// `min(z'·z_a, z'·z_b) < t`. Laplace: the peak curvature has the term `1/(z'·z_k)²` (≥ 1e4 below
/// t = 1e-2), so position and curvature hang on the f32 rounding of `z'·z_k`; measured, the f32
/// CPU twin itself is then off by up to 3e-2 ([`lobe_deviation`]), the device by up to 4e-2 (and
/// within 2e-3 + 2 × the CPU's deviation above t). Paper: the frozen `ln(z'·z_k)` only, harmless
/// down to t = 1e-4.
const GRAZING_LAPLACE: f64 = 1e-2;
const GRAZING_PAPER: f64 = 1e-4;

fn grazing(a: &Asg<f64>, b: &Asg<f64>, p: &Asg<f64>, m: ProductMethod) -> bool {
    let z = p.frame().z();
    let t = match m {
        ProductMethod::Laplace => GRAZING_LAPLACE,
        ProductMethod::Paper => GRAZING_PAPER,
    };
    z.dot(a.frame().z()).min(z.dot(b.frame().z())) < t
}

/// Bimodal (Laplace only): the true product `a(v) b(v)` has a second local maximum, more than
/// three of the f64 product lobe's broad widths `1/√(2μ'+1)` away from the f64 peak `z'`, whose
/// log value is within 1 (a factor e) of the value at `z'` (or above it: the f64 descent, too,
/// finds a local peak). One ASG cannot be "the" product there, and which peak a descent reaches
/// depends on rounding (f64, the f32 CPU twin and the device each pick their own). Maxima are
/// climbed by `asg::reference::find_peak` (f64, finite differences, independent of the product
/// code) on `ln a + ln b` from `−z'`, both signs of the paper's axis, `z_a`, `z_b`, their bisector
/// and the axes the f32 CPU twin and the device returned (these last two find the peak each
/// one chose, whatever it is).
fn bimodal(a: &Asg<f64>, b: &Asg<f64>, p: &Asg<f64>, device: Vec3<f64>, cpu: Vec3<f64>) -> bool {
    let log_f = |v: Vec3<f64>| a.log_eval(v) + b.log_eval(v);
    let z = p.frame().z();
    let peak = log_f(z);
    let paper = product(a, b, ProductMethod::Paper).frame().z();
    let (za, zb) = (a.frame().z(), b.frame().z());
    let widest = [a.lambda(), a.mu(), b.lambda(), b.mu(), p.lambda(), p.mu()]
        .into_iter()
        .fold(0.0, f64::max);
    let scale = 1.0 / (2.0 * widest + 1.0).sqrt();
    let apart = 3.0 / (2.0 * p.mu().min(p.lambda()) + 1.0).sqrt();
    [
        -z,
        -paper,
        paper,
        za,
        zb,
        (za + zb).normalize(),
        device,
        cpu,
    ]
    .into_iter()
    .filter(|s| s.is_finite())
    .filter_map(|s| asg::reference::find_peak(log_f, &[s], scale))
    .any(|v| (v - z).length() > apart && log_f(v) > peak - 1.0)
}

/// Classifies a pair of non-zero lobes with a non-zero f64 product (f32 inputs widened): `None`
/// to check it.
fn product_skip(
    a: &Asg<f64>,
    b: &Asg<f64>,
    p: &Asg<f64>,
    m: ProductMethod,
    device: &Asg<f64>,
    cpu: &Asg<f64>,
) -> Option<Skip> {
    if p.log_c() - a.log_c() - b.log_c() < -80.0 {
        Some(Skip::Tiny)
    } else if m == ProductMethod::Paper && !well_conditioned_paper(a, b) {
        Some(Skip::IllConditioned)
    } else if grazing(a, b, p, m) {
        Some(Skip::Grazing)
    } else if m == ProductMethod::Laplace && bimodal(a, b, p, device.frame().z(), cpu.frame().z()) {
        Some(Skip::Bimodal)
    } else {
        None
    }
}

/// Where the f64 product is zero (disjoint lobes) the device must give the zero lobe too, but for
/// a lobe that is negligible ([`Skip::Tiny`] by its own geometric factor), an axis at a hemisphere
/// boundary (min(z'·z_a, z'·z_b) < [`GRAZING_LAPLACE`], where the f32 sign test may go either
/// way; [`Skip::Grazing`]), or (paper) an ill-conditioned eigenproblem, whose f32 axis decides
/// the zero test. `Err` for a device lobe none of that excuses.
fn zero_skip(
    a: &Asg<f64>,
    b: &Asg<f64>,
    m: ProductMethod,
    device: &Asg<f64>,
) -> Result<Option<Skip>, String> {
    let z = device.frame().z();
    if device.is_zero() {
        Ok(None)
    } else if device.log_c() - a.log_c() - b.log_c() < -80.0 {
        Ok(Some(Skip::Tiny))
    } else if z.dot(a.frame().z()).min(z.dot(b.frame().z())) < GRAZING_LAPLACE {
        Ok(Some(Skip::Grazing))
    } else if m == ProductMethod::Paper && !well_conditioned_paper(a, b) {
        Ok(Some(Skip::IllConditioned))
    } else {
        Err(format!(
            "f64 product zero, device {device:?}\n a {a:?}\n b {b:?}"
        ))
    }
}

/// Counts of skipped pairs per reason, printed as fractions of all pairs considered.
#[derive(Default)]
struct Skips {
    pairs: usize,
    counts: [usize; 4],
}

impl Skips {
    fn add(&mut self, s: Option<Skip>) {
        self.pairs += 1;
        if let Some(s) = s {
            self.counts[s as usize] += 1;
        }
    }
    fn finish(&self, what: &str) {
        let f = |k: usize| 100.0 * self.counts[k] as f64 / self.pairs.max(1) as f64;
        let total: usize = self.counts.iter().sum();
        eprintln!(
            "{what}: of {} pairs skipped {:.2} % tiny, {:.2} % ill-conditioned, {:.2} % \
             grazing, {:.2} % bimodal ({:.2} % in all)",
            self.pairs,
            f(0),
            f(1),
            f(2),
            f(3),
            100.0 * total as f64 / self.pairs.max(1) as f64
        );
        assert!(
            4 * total < self.pairs,
            "{what}: skipping {total} of {} pairs is not a minority",
            self.pairs
        );
    }
}

/// max over six directions within two widths of the f64 lobe's peak of
/// `|q(v) − p(v)| / c_p`, evaluated in the log domain (amplitudes leave f32's range).
fn lobe_deviation(p: &Asg<f64>, q: &Asg<f64>) -> f64 {
    let mut worst = 0.0f64;
    for v in near_peak(p) {
        let pv = (p.log_eval(v) - p.log_c()).exp();
        let qv = (q.log_eval(v) - p.log_c()).exp();
        worst = worst.max((qv - pv).abs());
    }
    worst
}

struct Worst {
    what: String,
    ratio: f64,
    err: f64,
    at: usize,
    checked: usize,
    failures: Vec<String>,
}

impl Worst {
    fn new(what: impl Into<String>) -> Self {
        Self {
            what: what.into(),
            ratio: 0.0,
            err: 0.0,
            at: 0,
            checked: 0,
            failures: Vec::new(),
        }
    }
    fn add(&mut self, i: usize, err: f64, tol: f64, detail: impl FnOnce() -> String) {
        self.checked += 1;
        let ratio = err / tol;
        if ratio > self.ratio || ratio.is_nan() {
            self.ratio = ratio;
            self.err = err;
            self.at = i;
        }
        if (err.is_nan() || err > tol) && self.failures.len() < 20 {
            self.failures
                .push(format!("element {i}: err {err:e} > {tol:e}: {}", detail()));
        }
    }
    fn finish(self) {
        eprintln!(
            "{}: {} checked, worst err {:.3e} (= {:.3} x bound) at element {}",
            self.what, self.checked, self.err, self.ratio, self.at
        );
        assert!(
            self.failures.is_empty(),
            "{}: elements outside the bound:\n{}",
            self.what,
            self.failures.join("\n")
        );
    }
}

/// Device lobes against f64 ones: bandwidths within `bandwidth_eps` eps relative, `log c`
/// within a bound given per element, frames within 1e-6.
struct LobeWorst {
    bandwidths: Worst,
    log_c: Worst,
    frame: Worst,
    bandwidth_eps: f64,
}

impl LobeWorst {
    fn new(what: &str, bandwidth_eps: f64, log_c_bound: &str) -> Self {
        Self {
            bandwidths: Worst::new(format!("{what} bandwidths (bound {bandwidth_eps} eps rel)")),
            log_c: Worst::new(format!("{what} log c (bound {log_c_bound})")),
            frame: Worst::new(format!("{what} frame (bound 1e-6)")),
            bandwidth_eps,
        }
    }
    /// Element `i`: the device's lobe `q` against the f64 twin's `p`, `|Δ log c| ≤ log_c_tol`.
    fn add(&mut self, i: usize, q: &Asg<f64>, p: &Asg<f64>, log_c_tol: f64) {
        for (x, y) in [(q.lambda(), p.lambda()), (q.mu(), p.mu())] {
            let tol = self.bandwidth_eps * EPS * y + 1e-44;
            self.bandwidths
                .add(i, (x - y).abs(), tol, || format!("{x} vs {y}"));
        }
        self.log_c
            .add(i, (q.log_c() - p.log_c()).abs(), log_c_tol, || {
                format!("{} vs {}", q.log_c(), p.log_c())
            });
        let (fq, fp) = (q.frame(), p.frame());
        let d = [(fq.x(), fp.x()), (fq.y(), fp.y()), (fq.z(), fp.z())]
            .iter()
            .map(|(u, v)| (*u - *v).length())
            .fold(0.0, f64::max);
        self.frame.add(i, d, 1e-6, || format!("{fq:?} vs {fp:?}"));
    }
    fn finish(self) {
        self.bandwidths.finish();
        self.log_c.finish();
        self.frame.finish();
    }
}

fn timed_note(what: &str, n: usize, device: Option<std::time::Duration>, cpu: std::time::Duration) {
    eprintln!(
        "{what}: {n} elements, device {:?}, CPU f64 reference {:?}",
        device, cpu
    );
}

/// Runs `op` on `input` on the device, then collects its f64 twin `want` (an iterator over the
/// elements) on the CPU; notes both times (information only: no test times anything).
fn run_with_twin<O: Op, T>(
    ctx: &Context,
    what: &str,
    op: &O,
    input: O::Input<'_>,
    want: impl Iterator<Item = T>,
) -> (Timed<Vec<O::Output>>, Vec<T>) {
    let t = ctx
        .run_timed(op, input)
        .unwrap_or_else(|e| panic!("gpu {what}: {e}"));
    let start = std::time::Instant::now();
    let want: Vec<T> = want.collect();
    timed_note(what, want.len(), t.device_time, start.elapsed());
    (t, want)
}

/// [`run_with_twin`] of a two-input operator on the pairs `(a[i], b[i])`, the twin `twin(a[i], b[i])`.
fn run_pairs<O, A, B, T>(
    ctx: &Context,
    what: &str,
    op: &O,
    a: &[A],
    b: &[B],
    twin: impl Fn(&A, &B) -> T,
) -> (Timed<Vec<O::Output>>, Vec<T>)
where
    O: for<'x> Op<Input<'x> = (&'x [A], &'x [B])>,
{
    run_with_twin(
        ctx,
        what,
        op,
        (a, b),
        a.iter().zip(b).map(|(x, y)| twin(x, y)),
    )
}

/// Integral, every method. Bound: `|gpu − cpu64| ≤ 2e-5 · cpu64` (relative to the f64 twin of the
/// same method on the same f32 lobe). The closed forms (closed, closed-k3, paper, refit) are only
/// valid for μ ≳ 1 (docs/math.md §2.5) and cancel in f32 below, so they are swept with bandwidths
/// in 1..1e6; exact and simple over 1e-3..1e6. 300k exact + 5 × 60k others. Values below 1e-35
/// (f32 subnormals) are held to an absolute 1e-40 instead.
#[test]
fn integral_matches_f64_twin() {
    with_context(|ctx| {
        for (k, method) in IntegralMethod::ALL.into_iter().enumerate() {
            let (n, lo) = match method {
                IntegralMethod::Exact => (300_000, 1e-3),
                IntegralMethod::Simple => (60_000, 1e-3),
                _ => (60_000, 1.0),
            };
            let r = &mut rng(100 + k as u64);
            let lobes = stiff_lobes(r, n, lo);
            let (t, want) = run_with_twin(
                ctx,
                &format!("integral/{}", method.name()),
                &Integral { method },
                &lobes,
                lobes
                    .iter()
                    .map(|g| integral(&g.cast::<f64>(), method).expect("f64 integral")),
            );
            // Relative 2e-5 where the value is a normal f32 with room to spare (the device's `exp` of
            // log c up to ±69 alone is allowed 3 + 2|x| ulp ≈ 8e-6, Vulkan spec); below 1e-35
            // (amplitudes to 1e-30 times small integrals reach f32's subnormals) an absolute 1e-40.
            let mut w = Worst::new(format!("integral/{} (bound 2e-5 rel)", method.name()));
            let mut tiny = Worst::new(format!(
                "integral/{} below 1e-35 (bound 1e-40 abs)",
                method.name()
            ));
            for (i, (&got, &want)) in t.value.iter().zip(&want).enumerate() {
                assert!(got.is_finite());
                let err = (f64::from(got) - want).abs();
                let detail = || format!("gpu {got:e} f64 {want:e} {:?}", lobes[i]);
                if want > 1e-35 {
                    w.add(i, err / want, 2e-5, detail);
                } else {
                    tiny.add(i, err, 1e-40, detail);
                }
            }
            w.finish();
            tiny.finish();
        }
    });
}

/// The GPU lobe with λ' × 1.01: a deliberately wrong answer, which the bound must reject on most
/// checked pairs (else it could not fail).
fn perturbed(q: &Asg<f64>) -> Asg<f64> {
    Asg::with_log_amplitude(*q.frame(), q.lambda() * 1.01, q.mu(), q.log_c()).unwrap()
}

/// Counts how often the bound would reject a [`perturbed`] answer.
#[derive(Default)]
struct Power {
    checked: usize,
    rejected: usize,
}

impl Power {
    fn add(&mut self, err: f64, tol: f64) {
        self.checked += 1;
        self.rejected += usize::from(err.is_nan() || err > tol);
    }
    fn finish(&self, what: &str) {
        eprintln!(
            "{what}: lambda' x 1.01 would fail the bound on {} of {} checked pairs",
            self.rejected, self.checked
        );
        assert!(
            2 * self.rejected > self.checked,
            "{what}: the bound is too loose to catch a 1 % bandwidth error"
        );
    }
}

/// Products, both methods, 100k stiff pairs each (1 in 20 antipodal, 1 in 10 grazing, 1 in 20 at
/// 135°, the rest 0..0.5 rad apart; log c ±69). Antipodal pairs must give the zero lobe. Pairs not
/// [`product_defined`], [`grazing`] or (Laplace) [`bimodal`] are skipped, counted per reason
/// (< 25 % in all). Bound on the rest: [`lobe_deviation`] ≤ 2e-3 + 2 d32, with d32 the f32 CPU
/// twin's own deviation from f64 (f32 conditioning of the pair: the device is held to 2e-3 beyond
/// twice that). A λ' 1 % off fails this bound on most pairs (checked).
#[test]
fn product_matches_f64_twin() {
    with_context(|ctx| {
        for (k, method) in ProductMethod::ALL.into_iter().enumerate() {
            let n = 100_000;
            let (a, b, anti) = product_pairs(n, 200 + k as u64, LN_1E30);
            let what = format!("product/{}", method.name());
            let (t, want) = run_pairs(ctx, &what, &Product { method }, &a, &b, |x, y| {
                product(&x.cast::<f64>(), &y.cast::<f64>(), method)
            });
            let mut w = Worst::new(format!("{what} (bound 2e-3 + 2 d32 of peak)"));
            let (mut skips, mut power) = (Skips::default(), Power::default());
            let mut zeros = 0;
            for i in 0..n {
                let q = t.value[i].cast::<f64>();
                if anti[i] {
                    assert!(
                        q.is_zero(),
                        "{method:?} element {i}: antipodal product {q:?}"
                    );
                    continue;
                }
                let (a64, b64) = (a[i].cast::<f64>(), b[i].cast::<f64>());
                if a64.is_zero() || b64.is_zero() {
                    assert!(
                        q.is_zero(),
                        "{method:?} element {i}: zero factor, product {q:?}"
                    );
                    continue;
                }
                if want[i].is_zero() {
                    let skip = zero_skip(&a64, &b64, method, &q)
                        .unwrap_or_else(|e| panic!("{method:?} element {i}: {e}"));
                    skips.add(skip);
                    zeros += usize::from(skip.is_none());
                    continue;
                }
                let cpu32 = product(&a[i], &b[i], method).cast::<f64>();
                let skip = product_skip(&a64, &b64, &want[i], method, &q, &cpu32);
                skips.add(skip);
                if skip.is_some() {
                    continue;
                }
                let d = lobe_deviation(&want[i], &q);
                let d32 = lobe_deviation(&want[i], &cpu32);
                let tol = 2e-3 + 2.0 * d32;
                power.add(lobe_deviation(&want[i], &perturbed(&q)), tol);
                w.add(i, d, tol, || {
                    format!(
                        "cpu f32 dev {d32:e}\n a {:?}\n b {:?}\n f64 {:?}\n gpu {:?}\n c32 {:?}",
                        a[i], b[i], want[i], q, cpu32
                    )
                });
            }
            let what = format!("product/{}", method.name());
            eprintln!("{what}: {zeros} disjoint pairs zero on the device as in f64");
            skips.finish(&what);
            power.finish(&what);
            w.finish();
        }
    });
}

/// Random SG kernels: ν log-uniform 1e-3..1e6, log c in `lo..hi`.
fn sgs(r: &mut ChaCha8Rng, n: usize, lo: f64, hi: f64) -> Vec<Sg<f32>> {
    (0..n)
        .map(|_| {
            Sg::with_log_amplitude(
                unit_vec(r),
                log_uniform(r, 1e-3, 1e6),
                r.random_range(lo..hi),
            )
            .unwrap()
            .cast::<f32>()
        })
        .collect()
}

/// 200k stiff ASGs (log c ±69, bandwidths from 1e-3) and SGs (log c from −69 to `sg_log_c_max`),
/// drawn from `seed`; the generator is returned for further draws.
fn stiff_asg_sg_pairs(seed: u64, sg_log_c_max: f64) -> (ChaCha8Rng, Vec<Asg<f32>>, Vec<Sg<f32>>) {
    let (n, mut r) = (200_000, rng(seed));
    let asgs = stiff_lobes(&mut r, n, 1e-3);
    let kernels = sgs(&mut r, n, -LN_1E30, sg_log_c_max);
    (r, asgs, kernels)
}

/// Convolution, 200k stiff pairs (log c ±69 on both). Bounds, against the f64 twin: bandwidths
/// relative 8 eps; log c absolute 8 eps (|log c| + |log c_H| + |ln(λ+ν)| + |ln(μ+ν)| + 2); frame axes within 1e-6 (the device lobe is
/// re-orthonormalised on unpacking).
#[test]
fn convolve_matches_f64_twin() {
    with_context(|ctx| {
        let (_, asgs, kernels) = stiff_asg_sg_pairs(300, LN_1E30);
        let n = asgs.len();
        let (t, want) = run_pairs(ctx, "convolve", &Convolve, &asgs, &kernels, |g, s| {
            convolve(&g.cast::<f64>(), &s.cast::<f64>()).unwrap()
        });
        let mut worst = LobeWorst::new("convolve", 8.0, "8 eps x sum of |terms|");
        for i in 0..n {
            let (q, p) = (t.value[i].cast::<f64>(), &want[i]);
            if p.is_zero() {
                assert!(q.is_zero(), "element {i}: {q:?} for the zero lobe");
                continue;
            }
            // log c' = log c + log c_H + ln pi - (ln(l+nu) + ln(m+nu))/2: rounding of each term.
            let (g, k) = (asgs[i].cast::<f64>(), kernels[i].cast::<f64>());
            let terms = g.log_c().abs()
                + k.log_c().abs()
                + (g.lambda() + k.nu()).ln().abs()
                + (g.mu() + k.nu()).ln().abs()
                + 2.0;
            worst.add(i, &q, p, 8.0 * EPS * terms);
        }
        worst.finish();
    });
}

/// The convolution route on the device (the twin of `inner_asg_sg_paper`); the Laplace default's
/// parity is `tests/gpu_inner.rs`.
const PAPER_INNER_SG: InnerAsgSg = InnerAsgSg {
    method: InnerSgMethod::Paper,
};

/// ASG·SG inner products, 200k stiff pairs (ASG log c ±69, SG log c in -69..5, so every value
/// fits f32). Bound: [`inner_sg_bound`].
#[test]
fn inner_asg_sg_matches_f64_twin() {
    with_context(|ctx| {
        let (mut r, asgs, mut kernels) = stiff_asg_sg_pairs(400, 5.0);
        let (n, r) = (asgs.len(), &mut r);
        // Half the SG axes near the ASG axis, where the values are not all 0.
        for (i, k) in kernels.iter_mut().enumerate().filter(|(i, _)| i % 2 == 0) {
            let g = asgs[i].cast::<f64>();
            let f = g.frame();
            let (sa, sb): (f64, f64) = (r.random_range(-2.0..2.0), r.random_range(-2.0..2.0));
            let p = (f.z()
                + f.x() * (sa / (g.lambda() + 1.0).sqrt())
                + f.y() * (sb / (g.mu() + 1.0).sqrt()))
            .normalize();
            *k = Sg::with_log_amplitude(p.cast::<f32>().normalize(), k.nu(), k.log_c()).unwrap();
        }
        let (t, want) = run_pairs(
            ctx,
            "inner_asg_sg",
            &PAPER_INNER_SG,
            &asgs,
            &kernels,
            |g, s| inner_asg_sg_paper(&g.cast::<f64>(), &s.cast::<f64>()).unwrap(),
        );
        let mut w = Worst::new("inner_asg_sg (bound: eval bound x16 at p)");
        let mut nonzero = 0;
        for i in 0..n {
            let (g, s) = (asgs[i].cast::<f64>(), kernels[i].cast::<f64>());
            let tol = inner_sg_bound(&g, &s);
            if want[i] > 1e-30 {
                nonzero += 1;
            }
            let got = t.value[i];
            w.add(i, (f64::from(got) - want[i]).abs(), tol, || {
                format!("gpu {got:e} f64 {:e}", want[i])
            });
        }
        eprintln!("inner_asg_sg: {nonzero}/{n} reference values > 1e-30");
        assert!(nonzero > n / 5, "batch too sparse: {nonzero}");
        w.finish();
    });
}

/// Relative bound of the ASG·ASG inner product test (beyond twice the f32 CPU twin's error).
const INNER_REL: f64 = 2e-3;

/// ASG·ASG inner products: 60k stiff pairs with (laplace, exact), 30k (paper, exact), 5k for each
/// other integral method with laplace; log c ±40 per lobe (values within f32). Where the f64
/// product is zero the device value must be 0 ([`zero_skip`]). Pairs whose product is skipped by
/// the rules of [`product_matches_f64_twin`] ([`product_skip`], the device's product lobe from
/// the product kernel) or whose f64 value is below 1e-30 are skipped and counted (< 25 %).
/// Bound on the rest: `|gpu − f64| ≤ INNER_REL · f64 + 2 d32`, d32 the f32 CPU twin's error. An
/// integral 0.5 % off (λ' × 1.01) fails it on most pairs (checked).
#[test]
fn inner_asg_asg_matches_f64_twin() {
    with_context(|ctx| {
        let mut runs = vec![
            (ProductMethod::Laplace, IntegralMethod::Exact, 60_000),
            (ProductMethod::Paper, IntegralMethod::Exact, 30_000),
        ];
        for m in IntegralMethod::ALL.into_iter().skip(1) {
            runs.push((ProductMethod::Laplace, m, 5_000));
        }
        for (k, (pm, im, n)) in runs.into_iter().enumerate() {
            let (mut a, mut b, _) = product_pairs(n, 500 + k as u64, 40.0);
            // Closed forms at a product with μ' ≈ 0 have no finite value: the device says which
            // element; the CPU twin must err there too; the element is dropped and the batch rerun.
            let mut dropped = 0;
            let t = loop {
                match ctx.run_timed(
                    &InnerAsgAsg {
                        product: pm,
                        integral: im,
                    },
                    (&a, &b),
                ) {
                    Ok(t) => break t,
                    Err(Error::OutOfDomain { why, .. }) if im != IntegralMethod::Exact => {
                        let i: usize = why
                            .strip_prefix("element ")
                            .and_then(|s| s.split(':').next())
                            .and_then(|s| s.parse().ok())
                            .expect("element index in the message");
                        let cpu = inner_asg_asg(&a[i].cast::<f64>(), &b[i].cast::<f64>(), pm, im);
                        let cpu32 = inner_asg_asg(&a[i], &b[i], pm, im);
                        assert!(
                            cpu.is_err() || cpu32.is_err(),
                            "{pm:?}/{im:?}: device out of domain ({why}) but CPU f64 {cpu:?}, f32 \
                             {cpu32:?}"
                        );
                        a.remove(i);
                        b.remove(i);
                        dropped += 1;
                        assert!(dropped <= n / 100, "{pm:?}/{im:?}: too many out of domain");
                    }
                    Err(e) => panic!("gpu inner asg.asg {pm:?} {im:?}: {e}"),
                }
            };
            let n = a.len();
            if dropped > 0 {
                eprintln!(
                    "inner_asg_asg/{}/{}: {dropped} pairs out of domain on device and CPU (dropped)",
                    pm.name(),
                    im.name()
                );
            }
            // The device's product lobes, for the bimodal rule (the kernel runs the same product).
            let lobes = ctx.product(&a, &b, pm).expect("gpu product");
            let start = std::time::Instant::now();
            let what = format!("inner_asg_asg/{}/{}", pm.name(), im.name());
            let mut w = Worst::new(format!("{what} (bound {INNER_REL:e} rel + 2 d32)"));
            let (mut skips, mut power) = (Skips::default(), Power::default());
            for i in 0..n {
                let (a64, b64) = (a[i].cast::<f64>(), b[i].cast::<f64>());
                let p = product(&a64, &b64, pm);
                let want = inner_asg_asg(&a64, &b64, pm, im);
                let got = f64::from(t.value[i]);
                let q = lobes[i].cast::<f64>();
                if a64.is_zero() || b64.is_zero() {
                    assert_eq!((want.ok(), got), (Some(0.0), 0.0), "{what} element {i}");
                    continue;
                }
                if p.is_zero() {
                    assert_eq!(want.ok(), Some(0.0), "{what} element {i}");
                    let skip = zero_skip(&a64, &b64, pm, &q)
                        .unwrap_or_else(|e| panic!("{what} element {i}: {e}"));
                    assert!(
                        skip.is_some() || got == 0.0,
                        "{what} element {i}: {got:e} for 0"
                    );
                    skips.add(skip);
                    continue;
                }
                let want = want.expect("f64 inner product of a non-zero product");
                let cpu32 = product(&a[i], &b[i], pm).cast::<f64>();
                let skip = product_skip(&a64, &b64, &p, pm, &q, &cpu32)
                    .or((want < 1e-30).then_some(Skip::Tiny));
                skips.add(skip);
                if skip.is_some() {
                    continue;
                }
                let d32 = inner_asg_asg(&a[i], &b[i], pm, im)
                    .map_or(f64::INFINITY, |x| (f64::from(x) - want).abs());
                let tol = INNER_REL * want + 2.0 * d32;
                // λ' × 1.01 scales the integral by about 1/√1.01.
                power.add((got / 1.01f64.sqrt() - want).abs(), tol);
                w.add(i, (got - want).abs(), tol, || {
                    format!(
                        "gpu {got:e} f64 {want:e} d32 {d32:e}\n a {:?}\n b {:?}",
                        a[i], b[i]
                    )
                });
            }
            timed_note(&what, n, t.device_time, start.elapsed());
            skips.finish(&what);
            power.finish(&what);
            w.finish();
        }
    });
}

/// The `record_*` forms, into a host command buffer in two ranges (base 0 and 333), equal the
/// blocking calls bit for bit; bindings of another kernel are refused.
#[test]
fn record_forms_equal_blocking_calls() {
    with_context(|ctx| {
        let n = 1000usize;
        let (a, b, _) = product_pairs(n, 600, 10.0);
        let r = &mut rng(601);
        let kernels = sgs(r, n, -10.0, 10.0);
        let pa: Vec<GpuAsg> = a.iter().map(GpuAsg::from).collect();
        let pb: Vec<GpuAsg> = b.iter().map(GpuAsg::from).collect();
        let ps: Vec<GpuSg> = kernels.iter().map(GpuSg::from).collect();
        let ba = filled(ctx, MemoryUse::Upload, &pa, "test.a");
        let bb = filled(ctx, MemoryUse::Upload, &pb, "test.b");
        let bs = filled(ctx, MemoryUse::Upload, &ps, "test.sg");
        let out_lobes = Buffer::<GpuAsg>::readback(&ctx, n, "test.lobes").unwrap();
        let out_conv = Buffer::<GpuAsg>::readback(&ctx, n, "test.conv").unwrap();
        let out_int = Buffer::<f32>::readback(&ctx, n, "test.int").unwrap();
        let out_isg = Buffer::<f32>::readback(&ctx, n, "test.isg").unwrap();
        let out_iasg = Buffer::<f32>::readback(&ctx, n, "test.iasg").unwrap();
        let (pm, im) = (ProductMethod::Laplace, IntegralMethod::Exact);
        let bp = bound(
            ctx,
            &Product { method: pm },
            &[ba.range(), bb.range(), out_lobes.range()],
        );
        let bc = bound(ctx, &Convolve, &[ba.range(), bs.range(), out_conv.range()]);
        let bi = bound(
            ctx,
            &Integral { method: im },
            &[ba.range(), out_int.range()],
        );
        let bis = bound(
            ctx,
            &InnerAsgSg::default(),
            &[ba.range(), bs.range(), out_isg.range()],
        );
        let bia = bound(
            ctx,
            &InnerAsgAsg {
                product: pm,
                integral: im,
            },
            &[ba.range(), bb.range(), out_iasg.range()],
        );
        host_submit(ctx, true, |cmd| unsafe {
            // SAFETY: recording; buffers and bindings outlive the wait in host_submit.
            assert!(matches!(
                ctx.record(cmd, &bi, 900, 101),
                Err(Error::Batch(_))
            ));
            for (base, count) in [(0u32, 333u32), (333, n as u32 - 333)] {
                ctx.record(cmd, &bp, base, count).unwrap();
                ctx.record(cmd, &bc, base, count).unwrap();
                ctx.record(cmd, &bi, base, count).unwrap();
                ctx.record(cmd, &bis, base, count).unwrap();
                ctx.record(cmd, &bia, base, count).unwrap();
            }
        });
        assert_eq!(read_lobes(&out_lobes), ctx.product(&a, &b, pm).unwrap());
        assert_eq!(read_lobes(&out_conv), ctx.convolve(&a, &kernels).unwrap());
        assert_eq!(out_int.read(0, n).unwrap(), ctx.integral(&a, im).unwrap());
        assert_eq!(
            out_isg.read(0, n).unwrap(),
            ctx.inner_asg_sg(&a, &kernels).unwrap()
        );
        assert_eq!(
            out_iasg.read(0, n).unwrap(),
            ctx.inner_asg_asg(&a, &b, pm, im).unwrap()
        );
        drop((bp, bc, bi, bis, bia));
    });
}

/// Empty and mismatched batches are [`Error::Batch`]; inputs without a finite value are the
/// CPU twin's [`Error::OutOfDomain`], never a NaN.
#[test]
fn ops_reject_bad_batches_and_out_of_domain_inputs() {
    with_context(|ctx| {
        let (a, b, _) = product_pairs(4, 700, 1.0);
        let r = &mut rng(701);
        let s = sgs(r, 4, -1.0, 1.0);
        let batch = |res: asg::Result<()>, what: &str, needle: &str| match res {
            Err(Error::Batch(why)) => assert!(why.contains(needle), "{what}: {why}"),
            other => panic!("{what}: expected Error::Batch, got {other:?}"),
        };
        let pm = ProductMethod::Laplace;
        let im = IntegralMethod::Exact;
        batch(ctx.integral(&[], im).map(drop), "integral empty", "empty");
        batch(
            ctx.product(&[], &[], pm).map(drop),
            "product empty",
            "empty",
        );
        batch(
            ctx.product(&a, &b[..3], pm).map(drop),
            "product mismatch",
            "4 lobes a but 3 lobes b",
        );
        batch(
            ctx.convolve(&a[..2], &s).map(drop),
            "convolve mismatch",
            "2 ASGs but 4 SGs",
        );
        batch(
            ctx.inner_asg_sg(&[], &[]).map(drop),
            "inner sg empty",
            "empty",
        );
        batch(
            ctx.inner_asg_asg(&a, &b[..1], pm, im).map(drop),
            "inner asg mismatch",
            "4 lobes a but 1 lobes b",
        );
        // mu = 0: the closed forms and simple have no finite value (CPU: OutOfDomain), exact has.
        let flat = Asg::new(
            Frame::from_unit_axis(Vec3::new(0.0, 0.0, 1.0)),
            5.0f32,
            0.0,
            1.0,
        )
        .unwrap();
        let lobes = [a[0], flat, a[1]];
        for m in IntegralMethod::ALL {
            let cpu = integral(&flat, m);
            match ctx.integral(&lobes, m) {
                Ok(v) => {
                    assert!(cpu.is_ok(), "{m:?}: gpu {v:?} but cpu {cpu:?}");
                    assert!(v.iter().all(|x| x.is_finite()));
                }
                Err(Error::OutOfDomain { why, .. }) => {
                    assert!(cpu.is_err(), "{m:?}: gpu error {why} but cpu {cpu:?}");
                    assert!(why.starts_with("element 1:"), "{why}");
                }
                Err(e) => panic!("{m:?}: {e}"),
            }
        }
        // λ = μ = ν = 0: no finite convolution scale.
        let z = Vec3::new(0.0f32, 0.0, 1.0);
        let bare = Asg::new(Frame::from_unit_axis(z), 0.0f32, 0.0, 1.0).unwrap();
        let flat_sg = Sg::new(z, 0.0f32, 1.0).unwrap();
        assert!(convolve(&bare, &flat_sg).is_err());
        assert!(matches!(
            ctx.convolve(&[a[0], bare], &[s[0], flat_sg]),
            Err(Error::OutOfDomain { .. })
        ));
        assert!(matches!(
            ctx.run(&PAPER_INNER_SG, (&[bare], &[flat_sg])),
            Err(Error::OutOfDomain { .. })
        ));
        // Zero lobes: products are zero, integrals 0.
        let zero = Asg::zero(Frame::from_unit_axis(z));
        for m in ProductMethod::ALL {
            assert!(ctx.product(&[zero], &[a[0]], m).unwrap()[0].is_zero());
        }
        assert_eq!(ctx.integral(&[zero], im).unwrap(), vec![0.0]);
        let _ = K3::Printed;
    });
}

// ---------------------------------------------------------------- warp and ndf

/// The tangent-plane quadratic form `λ x xᵀ + μ y yᵀ` of a lobe: the function up to the
/// amplitude, independent of the eigen-decomposition's choices (axis order at λ ≈ μ, the sign of
/// the axes, the frame's handedness).
fn quadratic_form(g: &Asg<f64>) -> [[f64; 3]; 3] {
    let f = g.frame();
    let (x, y) = (f.x().to_array(), f.y().to_array());
    let mut q = [[0.0; 3]; 3];
    for (i, row) in q.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = g.lambda() * x[i] * x[j] + g.mu() * y[i] * y[j];
        }
    }
    q
}

fn form_distance(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> f64 {
    let mut s = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            s += (a[i][j] - b[i][j]).powi(2);
        }
    }
    s.sqrt()
}

/// Below this `|z_h × o|` the no-cross warp is not compared ([`warp_matches_f64_twin`]).
const NO_CROSS_NORMAL: f64 = 1e-5;

/// A view for NDF lobe `z` of class `i % 10`: 0–3 uniform on the sphere (half back-facing),
/// 4–5 grazing within 1e-3 rad of the lobe's horizon on either side, 6 back-facing (below the
/// horizon by more than 1e-3), 7 the normal view `o = z`, 8 near-normal (1e-8..1e-4 rad off,
/// across `NORMAL_VIEW_EPSILON`), 9 front-facing uniform.
fn warp_view(r: &mut ChaCha8Rng, z: Vec3<f64>, i: usize) -> Vec3<f64> {
    let tangent = |r: &mut ChaCha8Rng| {
        let t = unit_vec(r);
        (t - z * t.dot(z)).normalize()
    };
    let at = |t: Vec3<f64>, elevation: f64| (t * elevation.cos() + z * elevation.sin()).normalize();
    match i % 10 {
        0..=3 => unit_vec(r),
        4 | 5 => {
            let t = tangent(r);
            at(t, r.random_range(-1e-3..1e-3))
        }
        6 => {
            let t = tangent(r);
            at(t, -r.random_range(1e-3..std::f64::consts::FRAC_PI_2))
        }
        7 => z,
        8 => {
            let t = tangent(r);
            at(t, std::f64::consts::FRAC_PI_2 - log_uniform(r, 1e-8, 1e-4))
        }
        _ => {
            let v = unit_vec(r);
            if v.dot(z) < 0.0 {
                -v
            } else {
                v
            }
        }
    }
}

/// NDF lobes and views for the warp kernel, in f32: bandwidths log-uniform in 1e-3..1e6 (every
/// 50th the zero lobe), log c ±69, frames of both handednesses, views of [`warp_view`].
fn warp_inputs(n: usize, seed: u64) -> (Vec<Asg<f32>>, Vec<Vec3<f32>>) {
    let r = &mut rng(seed);
    (0..n)
        .map(|i| {
            let g = lobe(r, 1e-3, LN_1E30, true).cast::<f32>();
            let z = g.cast::<f64>().frame().z();
            let o = warp_view(r, z, i);
            (g, Vec3::new(o.x as f32, o.y as f32, o.z as f32))
        })
        .unzip()
}

/// Warp, both methods, 200k NDF lobes × views of every class ([`warp_inputs`]) against the f64
/// twin on the f32 inputs widened. Bounds:
/// - the quadratic forms `λ x xᵀ + μ y yᵀ` ([`quadratic_form`]) within
///   `16 eps (λ + μ) / (4 d²) · (1 + 1/d)` (Frobenius), `d = max(o·z_h, ε)` (f64, ε =
///   `GRAZING_EPSILON`): the f32 rounding of `d = o·z_h` (absolute ~eps) is relative `eps/d` in
///   `A ∝ 1/d²` and `B ∝ 1/d`; Weyl's bound puts both bandwidths within the same distance, and
///   the form does not depend on the (ill-defined) tangent `x'` at normal view;
/// - the lobe axis `z_i` within 16 eps; `log c` equal (the amplitude is copied);
/// - no-cross only: plus `16 eps |λ − μ| / (4 d) / |z_h × o|` (f64), the f32 direction error
///   `~eps/|z_h × o|` of the incidence-plane tangent `x'` times the dropped cross term's scale
///   (no-cross is not rotation invariant); views with `0 < |z_h × o| < 1e-5` are not compared for
///   no-cross (there `x'` has no f32 direction, and below `NORMAL_VIEW_EPSILON` f32 and f64 may
///   pick `x_h` and `z_h × o` differently: counted, under 10 %);
/// - the zero lobe exactly where the f64 twin gives one (back-facing views, zero lobes), except
///   views with `|o·z_h| ≤ 4 eps` (f64), where the f32 rounding of `o·z_h` decides the side
///   (counted, a tiny minority).
#[test]
fn warp_matches_f64_twin() {
    use asg::math::warp::{warp, WarpMethod, GRAZING_EPSILON};
    with_context(|ctx| {
        let n = 200_000;
        let (ndfs, views) = warp_inputs(n, 800);
        for method in WarpMethod::ALL {
            let what = format!("warp/{}", method.name());
            let (t, want) = run_pairs(ctx, &what, &Warp { method }, &ndfs, &views, |g, o| {
                warp(&g.cast::<f64>(), o.cast::<f64>(), method).unwrap()
            });
            let mut wq = Worst::new(format!(
                "warp/{} quadratic form (bound 16 eps (l+m)/(4d^2) (1+1/d) [+ no-cross term])",
                method.name()
            ));
            let mut wz = Worst::new(format!("warp/{} axis z_i (bound 16 eps)", method.name()));
            let (mut sided, mut zeros, mut normal) = (0usize, 0usize, 0usize);
            for i in 0..n {
                let (q, p) = (t.value[i].cast::<f64>(), &want[i]);
                let g = ndfs[i].cast::<f64>();
                let o = views[i].cast::<f64>().normalize();
                let oz = o.dot(g.frame().z());
                assert!(
                    q.lambda().is_finite() && q.mu().is_finite() && !q.log_c().is_nan(),
                    "element {i}: {q:?}"
                );
                if oz.abs() <= 4.0 * EPS && q.is_zero() != p.is_zero() {
                    sided += 1;
                    continue;
                }
                assert_eq!(
                    q.is_zero(),
                    p.is_zero(),
                    "element {i}: device {q:?} vs f64 {p:?} (o.z_h = {oz:e})"
                );
                wz.add(
                    i,
                    (q.frame().z() - p.frame().z()).length(),
                    16.0 * EPS,
                    || format!("{:?} vs {:?}", q.frame().z(), p.frame().z()),
                );
                if p.is_zero() {
                    zeros += 1;
                    continue;
                }
                assert_eq!(q.log_c(), p.log_c(), "element {i}: log c");
                let d = oz.max(GRAZING_EPSILON);
                let mut scale = (g.lambda() + g.mu()) / (4.0 * d * d) * (1.0 + 1.0 / d);
                if method == WarpMethod::NoCross {
                    // Dropping B is not rotation invariant: the result depends on x' =
                    // normalize(z_h × o), whose f32 direction is off by ~eps/|z_h × o|.
                    let s = g.frame().z().cross(o).length();
                    if s > 0.0 && s < NO_CROSS_NORMAL {
                        normal += 1;
                        continue;
                    }
                    scale += (g.lambda() - g.mu()).abs() / (4.0 * d) / s;
                }
                let err = form_distance(&quadratic_form(&q), &quadratic_form(p));
                wq.add(i, err, 16.0 * EPS * scale, || {
                    format!("device {q:?}\n f64 {p:?}\n ndf {g:?}, o {o:?}, o.z_h {oz:e}")
                });
            }
            eprintln!(
                "warp/{}: {zeros} zero lobes matched, {sided} views within 4 eps of the horizon on \
                 different sides, {normal} near-normal views not compared (no-cross, |z_h x o| < {})",
                method.name(),
                NO_CROSS_NORMAL
            );
            assert!(normal * 10 < n, "{normal} near-normal views skipped");
            assert!(sided * 1000 < n, "{sided} side disagreements");
            wq.finish();
            wz.finish();
        }
    });
}

/// NDF lobes, Ashikhmin–Shirley (`n_u, n_v` log-uniform in 1e-3..1e6, every 20th 0) and
/// Beckmann (`α` log-uniform in 1e-3..2), 100k each, frames of both handednesses, against the
/// f64 twins on the f32 inputs widened. Bounds: bandwidths relative 4 eps; `log c` absolute
/// `16 eps (Σ|terms| + 1)` (`ln1p n_u`, `ln1p n_v`, `ln 2π`; `ln π`, `ln α_x`, `ln α_y`); axes
/// within 1e-6 (the frame passes through, re-orthonormalised on unpacking).
#[test]
fn ndf_matches_f64_twin() {
    use asg::math::ndf::NdfModel;
    with_context(|ctx| {
        let n = 100_000;
        let r = &mut rng(900);
        let frames: Vec<Frame<f32>> = (0..n).map(|_| frame(r).cast::<f32>()).collect();
        let exponent = |r: &mut ChaCha8Rng, i: usize| {
            if i % 20 == 0 {
                0.0
            } else {
                log_uniform(r, 1e-3, 1e6) as f32
            }
        };
        let as_models: Vec<NdfModel<f32>> = (0..n)
            .map(|i| NdfModel::AshikhminShirley {
                nu: exponent(r, i),
                nv: exponent(r, i + 7),
            })
            .collect();
        let beckmann_models: Vec<NdfModel<f32>> = (0..n)
            .map(|_| NdfModel::Beckmann {
                ax: log_uniform(r, 1e-3, 2.0) as f32,
                ay: log_uniform(r, 1e-3, 2.0) as f32,
            })
            .collect();
        for models in [as_models, beckmann_models] {
            let name = models[0].name();
            let what = format!("ndf/{name}");
            let op = Ndf::of_batch(&models);
            let (t, want) = run_pairs(ctx, &what, &op, &frames, &models, |f, m| {
                let f = f.cast::<f64>();
                match *m {
                    NdfModel::AshikhminShirley { nu, nv } => {
                        let (nu, nv) = (f64::from(nu), f64::from(nv));
                        let terms = nu.ln_1p() + nv.ln_1p() + (2.0 * std::f64::consts::PI).ln();
                        (
                            asg::math::ndf::ashikhmin_shirley(&f, nu, nv).unwrap(),
                            terms,
                        )
                    }
                    NdfModel::Beckmann { ax, ay } => {
                        let (ax, ay) = (f64::from(ax), f64::from(ay));
                        let terms = std::f64::consts::PI.ln() + ax.ln().abs() + ay.ln().abs();
                        (asg::math::ndf::beckmann(&f, ax, ay).unwrap(), terms)
                    }
                    NdfModel::Ggx { .. } => unreachable!(),
                }
            });
            let mut worst = LobeWorst::new(&what, 4.0, "16 eps (sum |terms| + 1)");
            for (i, (g, (p, terms))) in t.value.iter().zip(&want).enumerate() {
                worst.add(i, &g.cast::<f64>(), p, 16.0 * EPS * (terms + 1.0));
            }
            worst.finish();
        }
    });
}

/// Warp and ndf: the `record_*` forms equal the blocking calls bit for bit; bad batches are
/// [`Error::Batch`], non-unit views and bad parameters [`Error::InvalidInput`] naming the
/// element, a Beckmann bandwidth beyond f32 [`Error::OutOfDomain`].
#[test]
fn warp_and_ndf_record_forms_and_errors() {
    use asg::gpu::ops::NdfKind;
    use asg::gpu::{GpuDir, GpuNdf};
    use asg::math::ndf::NdfModel;
    use asg::math::warp::WarpMethod;
    with_context(|ctx| {
        let n = 1000usize;
        let (ndfs, views) = warp_inputs(n, 1000);
        let r = &mut rng(1001);
        let frames: Vec<Frame<f32>> = (0..n).map(|_| frame(r).cast::<f32>()).collect();
        let models: Vec<NdfModel<f32>> = (0..n)
            .map(|_| NdfModel::Beckmann {
                ax: log_uniform(r, 1e-2, 1.0) as f32,
                ay: log_uniform(r, 1e-2, 1.0) as f32,
            })
            .collect();
        let pl: Vec<GpuAsg> = ndfs.iter().map(GpuAsg::from).collect();
        let pv: Vec<GpuDir> = views.iter().map(|v| GpuDir::from(&v.normalize())).collect();
        let pn: Vec<GpuNdf> = frames
            .iter()
            .zip(&models)
            .map(|(f, m)| match *m {
                NdfModel::Beckmann { ax, ay } => GpuNdf::new(f, ax, ay),
                _ => unreachable!(),
            })
            .collect();
        let bl = filled(ctx, MemoryUse::Upload, &pl, "test.ndf");
        let bv = filled(ctx, MemoryUse::Upload, &pv, "test.o");
        let bn = filled(ctx, MemoryUse::Upload, &pn, "test.ndfreq");
        let out_w = Buffer::<GpuAsg>::readback(&ctx, n, "test.warp").unwrap();
        let out_n = Buffer::<GpuAsg>::readback(&ctx, n, "test.ndfout").unwrap();
        let wm = WarpMethod::Full;
        let bw = bound(
            ctx,
            &Warp { method: wm },
            &[bl.range(), bv.range(), out_w.range()],
        );
        let bd = bound(
            ctx,
            &Ndf {
                kind: NdfKind::Beckmann,
            },
            &[bn.range(), out_n.range()],
        );
        host_submit(ctx, true, |cmd| unsafe {
            // SAFETY: recording; buffers and bindings outlive the wait in host_submit.
            for (base, count) in [(0u32, 333u32), (333, n as u32 - 333)] {
                ctx.record(cmd, &bw, base, count).unwrap();
                ctx.record(cmd, &bd, base, count).unwrap();
            }
        });
        assert_eq!(read_lobes(&out_w), ctx.warp(&ndfs, &views, wm).unwrap());
        assert_eq!(read_lobes(&out_n), ctx.ndf(&frames, &models).unwrap());
        drop((bw, bd));

        let batch = |res: asg::Result<Vec<Asg<f32>>>, what: &str, needle: &str| match res {
            Err(Error::Batch(why)) => assert!(why.contains(needle), "{what}: {why}"),
            other => panic!("{what}: expected Error::Batch, got {other:?}"),
        };
        let invalid = |res: asg::Result<Vec<Asg<f32>>>, what: &str, needle: &str| match res {
            Err(e @ Error::InvalidInput { .. }) => {
                assert!(e.to_string().contains(needle), "{what}: {e}")
            }
            other => panic!("{what}: expected Error::InvalidInput, got {other:?}"),
        };
        batch(ctx.warp(&[], &[], wm), "warp empty", "empty");
        batch(
            ctx.warp(&ndfs[..3], &views[..2], wm),
            "warp mismatch",
            "3 NDF lobes but 2 views",
        );
        let mut bad_views = views[..4].to_vec();
        bad_views[2] = Vec3::new(0.0, 0.0, 2.0);
        invalid(
            ctx.warp(&ndfs[..4], &bad_views, wm),
            "warp non-unit",
            "element 2",
        );
        bad_views[2] = Vec3::new(f32::NAN, 0.0, 1.0);
        invalid(
            ctx.warp(&ndfs[..4], &bad_views, wm),
            "warp NaN view",
            "element 2",
        );
        batch(ctx.ndf(&[], &[]), "ndf empty", "empty");
        let mut mixed = models[..3].to_vec();
        mixed[1] = NdfModel::AshikhminShirley { nu: 1.0, nv: 2.0 };
        batch(
            ctx.ndf(&frames[..3], &mixed),
            "ndf mixed",
            "one model per batch",
        );
        mixed[1] = NdfModel::Ggx { ax: 0.1, ay: 0.2 };
        batch(ctx.ndf(&frames[..3], &mixed), "ndf ggx", "no GPU kernel");
        mixed[1] = NdfModel::Beckmann { ax: -0.1, ay: 0.2 };
        invalid(ctx.ndf(&frames[..3], &mixed), "ndf negative", "element 1");
        mixed[1] = NdfModel::Beckmann { ax: 1e-25, ay: 0.2 };
        match ctx.ndf(&frames[..3], &mixed) {
            Err(Error::OutOfDomain { why, .. }) => assert!(why.contains("element 1"), "{why}"),
            other => panic!("ndf tiny alpha: expected Error::OutOfDomain, got {other:?}"),
        }
    });
}

//! `asg bench`: error against run time for every operator, method and backend.
//!
//! For each operator and method (eval; integral: exact, closed, closed-k3, paper, refit, simple;
//! product: laplace, paper; convolve; inner products asg·sg and asg·asg (with either product
//! method and the exact integral); warp: full, no-cross) on each backend (`cpu-f64` and
//! `cpu-f32`, both on all cores through [`std::thread::scope`], and `gpu-f32` through Vulkan —
//! lavapipe on the CI machines), the harness
//! measures
//!
//! - **error** against the f64 ground truth of [`asg::reference`] (never against the formulas
//!   under test) on a fixed-seed sample of inputs, median and maximum;
//! - **throughput** (elements per second) on a large batch, warm (one untimed run first), the
//!   best and the median of `runs` timed runs, from host wall time and, on the device, from the
//!   GPU timestamps of the dispatches.
//!
//! ## The inputs (fixed seed, `--seed`)
//! Element `i` of every sample is of class `i mod 10`: 0–5 *ordinary* (bandwidths log-uniform in
//! [0.5, 200]), 6–8 *sharp* ([200, 1e4]), 9 *extreme* (each bandwidth log-uniform in
//! [1e-3, 1e6], so belts, near-zero bandwidths and 1e-3 rad lobes). Amplitudes are log-uniform in
//! [0.1, 10], frames uniformly random (20 % left-handed). Inputs are drawn in f64 and rounded
//! to f32 once, so every backend and the reference see the same numbers.
//! The throughput batch is drawn the same way from the ordinary and sharp classes only (there
//! every method has a finite value on every backend).
//!
//! ## The errors
//! | operator | error of one element | ground truth |
//! |---|---|---|
//! | eval | `|G(v) − G₆₄(v)| / G₆₄(v)`, `v` within ~1.5 widths of the axis | the definition (paper Eq. 1) in f64 |
//! | integral | relative | [`asg::reference::integral_1d`] |
//! | product | relative L2 of the lobe against the pointwise product (on half the sample: the slowest reference) | as [`asg::reference::product_l2`] |
//! | convolve | `max_v |(G⋆H)(v) − ref(v)| / ref(z)` at the axis `z` and one width off it | [`asg::reference::convolve_at`] |
//! | inner asg.sg, asg.asg | relative | [`asg::reference::inner_asg_sg`], [`asg::reference::inner_asg_asg`] |
//! | warp | relative L2 of the lobe against `D(h(i))` | [`asg::reference::l2_rel`] |
//!
//! Elements for which a backend gives no finite answer (an out-of-domain error, a NaN) are
//! counted in the `fail` column and left out of the median and maximum.
//!
//! ## Outputs (in `--out`, default `out/bench`)
//! `bench.md` (the table, also on stdout), `bench.csv` (one row per operator–method–backend) and
//! `bench.png` (log-log: median error against time per element, colour = operator, mark =
//! backend, each mark labelled with its method). Besides, the ratios of GPU to CPU-f32
//! throughput per kernel, and the bulk eval's bandwidth against a memcpy measured in the same run.
//!
//! `--fig1` runs the paper's Fig. 1 experiment instead ([`fig1`]: 1 ASG against 1, 3, …, 15 SGs,
//! image error and render time; `fig1.md`, `fig1.csv`).
//!
//! A hidden `--inject-wrong F` adds an `integral` method `injected` = exact × F, to check that
//! the harness measures against the reference (its median error must be |F − 1|).

use std::hint::black_box;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result};
use asg::gpu::ops::{Convolve, Eval, InnerAsgAsg, InnerAsgSg, Integral, Product, Warp};
use asg::gpu::{Context, Timed};
use asg::math::convolve::convolve;
use asg::math::inner::{inner_asg_asg, inner_asg_sg};
use asg::math::integral::{integral, IntegralMethod};
use asg::math::ndf::ashikhmin_shirley;
use asg::math::product::{product, ProductMethod};
use asg::math::warp::{warp, WarpMethod};
use asg::math::{Asg, Frame, Sg, Vec3};
use asg::reference::{self, Hint, Tolerance};
use indicatif::{ProgressBar, ProgressStyle};

pub mod fig1;

/// Options of `asg bench`.
#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {
    /// Small samples and batches: about half a minute on 2 cores.
    #[arg(long)]
    pub quick: bool,
    /// Output folder for bench.md, bench.csv and bench.png.
    #[arg(long, default_value = "out/bench")]
    pub out: PathBuf,
    /// Skip the Vulkan device (CPU rows only).
    #[arg(long)]
    pub no_gpu: bool,
    /// Seed of the input sample.
    #[arg(long, default_value_t = 2013)]
    pub seed: u64,
    /// Inputs per operator for the error measurement (default 48 with --quick, else 200).
    #[arg(long)]
    pub samples: Option<usize>,
    /// Elements per throughput batch (default 2^15 with --quick, else 2^20).
    #[arg(long)]
    pub batch: Option<usize>,
    /// Timed runs per throughput measurement, after one warm-up run (default 3 with --quick,
    /// else 7).
    #[arg(long)]
    pub runs: Option<usize>,
    /// Check of the harness itself: add an integral method "injected" = exact × this factor.
    #[arg(long, hide = true)]
    pub inject_wrong: Option<f64>,
    /// Run the paper's Fig. 1 experiment instead (1 ASG against 1, 3, …, 15 SGs for the
    /// Ashikhmin-Shirley (88.9, 900) sphere: image error against the ground truth and render
    /// time); writes fig1.md, fig1.csv and fig1-*.png. About 10 s on 2 cores at the default
    /// size; a mode of its own, not part of --quick or the operator table.
    #[arg(long)]
    pub fig1: bool,
    /// Image side in pixels of --fig1.
    #[arg(long, default_value_t = 96)]
    pub fig1_size: u32,
}

impl Default for BenchArgs {
    fn default() -> Self {
        Self {
            quick: true,
            out: PathBuf::from("out/bench"),
            no_gpu: false,
            seed: 2013,
            samples: None,
            batch: None,
            runs: None,
            inject_wrong: None,
            fig1: false,
            fig1_size: 96,
        }
    }
}

/// A backend of the table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    /// The Rust math in f64 on all cores.
    CpuF64,
    /// The Rust math in f32 on all cores.
    CpuF32,
    /// The Vulkan kernels (f32).
    Gpu,
}

impl Backend {
    /// The backend's name in the table and the CSV.
    pub fn name(self) -> &'static str {
        match self {
            Backend::CpuF64 => "cpu-f64",
            Backend::CpuF32 => "cpu-f32",
            Backend::Gpu => "gpu-f32",
        }
    }
}

/// Throughput of one batch: best and median of the timed runs, elements per second.
#[derive(Clone, Copy, Debug, Default)]
pub struct Throughput {
    /// Best run.
    pub best: f64,
    /// Median run.
    pub median: f64,
}

impl Throughput {
    fn of(n: usize, times: &[Duration]) -> Option<Self> {
        let mut eps: Vec<f64> = times
            .iter()
            .map(|t| n as f64 / t.as_secs_f64().max(1e-12))
            .collect();
        if eps.is_empty() {
            return None;
        }
        eps.sort_by(f64::total_cmp);
        Some(Self {
            best: eps[eps.len() - 1],
            median: eps[eps.len() / 2],
        })
    }
}

/// One row of the table: an operator, method and backend.
#[derive(Clone, Debug)]
pub struct Row {
    /// The operator.
    pub op: &'static str,
    /// The method ("-" where the operator has one).
    pub method: String,
    /// The backend.
    pub backend: Backend,
    /// Inputs of the error sample.
    pub samples: usize,
    /// Inputs without a finite answer.
    pub failed: usize,
    /// Median error over the finite answers (NaN when there is none).
    pub median_err: f64,
    /// Maximum error over the finite answers.
    pub max_err: f64,
    /// Elements of the throughput batch.
    pub batch: usize,
    /// Host wall time throughput (for the GPU: the whole blocking call, upload and readback
    /// included).
    pub host: Option<Throughput>,
    /// Device throughput from the GPU timestamps (GPU rows only).
    pub device: Option<Throughput>,
    /// GPU (device time) over CPU f32 throughput of the same kernel (GPU rows only).
    pub gpu_over_cpu: Option<f64>,
}

impl Row {
    /// Nanoseconds per element: device time where there is one, else host time (best run).
    pub fn ns_per_element(&self) -> Option<f64> {
        self.device
            .or(self.host)
            .map(|t| 1e9 / t.best)
            .filter(|x| x.is_finite())
    }
}

/// The sizes of one run.
struct Config {
    samples: usize,
    batch: usize,
    runs: usize,
    threads: usize,
}

// ------------------------------------------------------------------------------- inputs

/// SplitMix64: a small, fixed, portable generator (the sample must not change with a crate).
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.uniform()
    }
    fn log_range(&mut self, a: f64, b: f64) -> f64 {
        (a.ln() + (b.ln() - a.ln()) * self.uniform()).exp()
    }
    fn unit(&mut self) -> Vec3<f64> {
        let z = self.range(-1.0, 1.0);
        let phi = self.range(0.0, std::f64::consts::TAU);
        let r = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new(r * phi.cos(), r * phi.sin(), z)
    }
    /// A unit vector orthogonal to the unit `z`.
    fn perpendicular(&mut self, z: Vec3<f64>) -> Vec3<f64> {
        loop {
            let t = self.unit();
            let p = t - z * t.dot(z);
            if p.length() > 0.1 {
                return p.normalize();
            }
        }
    }
    /// A random frame around the unit `z`, 20 % left-handed.
    fn frame_around(&mut self, z: Vec3<f64>) -> Frame<f64> {
        let x = self.perpendicular(z);
        let y = z.cross(x);
        let y = if self.uniform() < 0.2 { -y } else { y };
        Frame::new(x, y, z).expect("orthonormal by construction")
    }
    fn frame(&mut self) -> Frame<f64> {
        let z = self.unit();
        self.frame_around(z)
    }
}

/// The class of sample element `i` (module docs).
#[derive(Clone, Copy, PartialEq, Eq)]
enum Class {
    Ordinary,
    Sharp,
    Extreme,
}

fn class_of(i: usize, throughput: bool) -> Class {
    match (i % 10, throughput) {
        (0..=5, _) | (9, true) => Class::Ordinary,
        (6..=8, _) => Class::Sharp,
        _ => Class::Extreme,
    }
}

fn bandwidth(rng: &mut Rng, class: Class) -> f64 {
    match class {
        Class::Ordinary => rng.log_range(0.5, 200.0),
        Class::Sharp => rng.log_range(200.0, 1e4),
        Class::Extreme => rng.log_range(1e-3, 1e6),
    }
}

/// Rounds an f64 lobe to f32 and back: the one input every backend sees.
fn round(a: &Asg<f64>) -> (Asg<f64>, Asg<f32>) {
    let a32 = a.cast::<f32>();
    (a32.cast::<f64>(), a32)
}

fn round_sg(s: &Sg<f64>) -> (Sg<f64>, Sg<f32>) {
    let s32 = s.cast::<f32>();
    (s32.cast::<f64>(), s32)
}

fn round_v(v: Vec3<f64>) -> (Vec3<f64>, Vec3<f32>) {
    let v32 = v.cast::<f32>();
    (v32.cast::<f64>(), v32)
}

fn lobe(rng: &mut Rng, class: Class) -> Asg<f64> {
    let frame = rng.frame();
    let (l, m) = (bandwidth(rng, class), bandwidth(rng, class));
    let c = rng.log_range(0.1, 10.0);
    Asg::new(frame, l, m, c).expect("valid lobe")
}

/// The angular width of a lobe's broader axis.
fn width(a: &Asg<f64>) -> f64 {
    reference::sphere::width_of_bandwidth(a.lambda().min(a.mu()))
}

/// A direction `v` within ~1.5 widths of the lobe's axis.
fn near(rng: &mut Rng, a: &Asg<f64>) -> Vec3<f64> {
    let f = a.frame();
    let (u, w) = (rng.range(-1.5, 1.5), rng.range(-1.5, 1.5));
    let dx = u / (1.0 + a.lambda()).sqrt();
    let dy = w / (1.0 + a.mu()).sqrt();
    (f.z() + f.x() * dx + f.y() * dy).normalize()
}

/// A second lobe whose axis is within the two lobes' widths of the first's (so their product
/// is not negligible).
fn partner(rng: &mut Rng, a: &Asg<f64>, class: Class) -> Asg<f64> {
    let b = lobe(rng, class);
    let theta = rng.uniform() * (width(a) + width(&b)).min(1.5);
    let z = a.frame().z();
    let zb = (z * theta.cos() + rng.perpendicular(z) * theta.sin()).normalize();
    let frame = rng.frame_around(zb);
    Asg::with_log_amplitude(frame, b.lambda(), b.mu(), b.log_c()).expect("valid lobe")
}

fn sg_bandwidth(rng: &mut Rng, class: Class) -> f64 {
    match class {
        Class::Ordinary => rng.log_range(10.0, 1e3),
        Class::Sharp => rng.log_range(1e3, 1e5),
        Class::Extreme => rng.log_range(0.1, 1e6),
    }
}

/// The inputs of one operator: the error sample and the throughput batch, in both precisions.
struct Inputs<I64, I32> {
    err64: Vec<I64>,
    err32: Vec<I32>,
    thr64: Vec<I64>,
    thr32: Vec<I32>,
}

fn draw<I64, I32>(
    cfg: &Config,
    seed: u64,
    mut one: impl FnMut(&mut Rng, Class) -> (I64, I32),
) -> Inputs<I64, I32> {
    let mut rng = Rng(seed);
    let (err64, err32) = (0..cfg.samples)
        .map(|i| one(&mut rng, class_of(i, false)))
        .unzip();
    let mut rng = Rng(seed ^ 0x5eed_0fba_7c40);
    let (thr64, thr32) = (0..cfg.batch)
        .map(|i| one(&mut rng, class_of(i, true)))
        .unzip();
    Inputs {
        err64,
        err32,
        thr64,
        thr32,
    }
}

type Lobe2 = (Asg<f64>, Asg<f32>);

/// A lobe and a direction (eval), or an NDF lobe and a view (warp), in both precisions.
type WarpInputs = ((Asg<f64>, Vec3<f64>), (Asg<f32>, Vec3<f32>));

fn eval_inputs(rng: &mut Rng, class: Class) -> WarpInputs {
    let (a64, a32) = round(&lobe(rng, class));
    let (v64, v32) = round_v(near(rng, &a64));
    ((a64, v64), (a32, v32))
}

fn lobe_inputs(rng: &mut Rng, class: Class) -> Lobe2 {
    round(&lobe(rng, class))
}

type PairInputs = ((Asg<f64>, Asg<f64>), (Asg<f32>, Asg<f32>));

fn pair_inputs(rng: &mut Rng, class: Class) -> PairInputs {
    let a = lobe(rng, class);
    let b = partner(rng, &a, class);
    let ((a64, a32), (b64, b32)) = (round(&a), round(&b));
    ((a64, b64), (a32, b32))
}

type SgInputs = ((Asg<f64>, Sg<f64>), (Asg<f32>, Sg<f32>));

fn convolve_inputs(rng: &mut Rng, class: Class) -> SgInputs {
    let a = lobe(rng, class);
    let nu = sg_bandwidth(rng, class);
    let s = Sg::new(a.frame().z(), nu, rng.log_range(0.1, 10.0)).expect("valid SG");
    let ((a64, a32), (s64, s32)) = (round(&a), round_sg(&s));
    ((a64, s64), (a32, s32))
}

fn inner_sg_inputs(rng: &mut Rng, class: Class) -> SgInputs {
    let a = lobe(rng, class);
    let nu = sg_bandwidth(rng, class);
    let f = a.frame();
    let (u, w) = (rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
    let p = (f.z()
        + f.x() * (u / (1.0 + a.lambda() + nu).sqrt())
        + f.y() * (w / (1.0 + a.mu() + nu).sqrt()))
    .normalize();
    let s = Sg::new(p, nu, rng.log_range(0.1, 10.0)).expect("valid SG");
    let ((a64, a32), (s64, s32)) = (round(&a), round_sg(&s));
    ((a64, s64), (a32, s32))
}

fn warp_inputs(rng: &mut Rng, class: Class) -> WarpInputs {
    let frame = rng.frame();
    let (nu, nv, cos_o) = match class {
        Class::Ordinary => (
            rng.log_range(10.0, 1e3),
            rng.log_range(10.0, 1e3),
            rng.range(0.2, 1.0),
        ),
        Class::Sharp => (
            rng.log_range(1e3, 1e4),
            rng.log_range(1e3, 1e4),
            rng.range(0.2, 1.0),
        ),
        Class::Extreme => (
            rng.log_range(1.0, 10.0),
            rng.log_range(1e3, 1e4),
            rng.range(0.05, 0.2),
        ),
    };
    let ndf = ashikhmin_shirley(&frame, nu, nv).expect("valid NDF");
    let z = frame.z();
    let o = z * cos_o + rng.perpendicular(z) * (1.0 - cos_o * cos_o).sqrt();
    let (n64, n32) = round(&ndf);
    let (o64, o32) = round_v(o.normalize());
    // The f32 rounding of o may leave it off unit length by ~1e-7: renormalise in each precision.
    ((n64, o64.normalize()), (n32, o32.normalize()))
}

// ------------------------------------------------------------------------------- parallel

/// `f` over `items` on `threads` threads, in contiguous chunks (the throughput form).
fn par_map<I: Sync, O: Send>(items: &[I], threads: usize, f: &(impl Fn(&I) -> O + Sync)) -> Vec<O> {
    if items.is_empty() {
        return Vec::new();
    }
    let chunk = items.len().div_ceil(threads.max(1));
    std::thread::scope(|s| {
        let handles: Vec<_> = items
            .chunks(chunk)
            .map(|c| s.spawn(move || c.iter().map(f).collect::<Vec<O>>()))
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("bench worker panicked"))
            .collect()
    })
}

/// `f(i)` for `i` in `0..n` on `threads` threads, one index at a time (for the uneven cost of
/// reference quadratures), ticking `pb`.
fn par_indexed<O: Send>(
    n: usize,
    threads: usize,
    pb: &ProgressBar,
    f: &(impl Fn(usize) -> O + Sync),
) -> Vec<O> {
    let next = AtomicUsize::new(0);
    let out: Mutex<Vec<(usize, O)>> = Mutex::new(Vec::with_capacity(n));
    std::thread::scope(|s| {
        for _ in 0..threads.max(1) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= n {
                    break;
                }
                let o = f(i);
                out.lock().expect("bench results").push((i, o));
                pb.inc(1);
            });
        }
    });
    let mut out = out.into_inner().expect("bench results");
    out.sort_by_key(|(i, _)| *i);
    out.into_iter().map(|(_, o)| o).collect()
}

/// Runs `f` once to warm up, then `runs` times, returning the timed durations.
fn time_runs(runs: usize, mut f: impl FnMut()) -> Vec<Duration> {
    f();
    (0..runs)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed()
        })
        .collect()
}

// ------------------------------------------------------------------------------- cases

/// An f32 result as the f64 value the error is measured on.
trait Widen: Send {
    /// The f64 twin.
    type Wide: Send + Sync;
    /// Converts.
    fn widen(self) -> Self::Wide;
}

impl Widen for f32 {
    type Wide = f64;
    fn widen(self) -> f64 {
        f64::from(self)
    }
}

impl Widen for Asg<f32> {
    type Wide = Asg<f64>;
    fn widen(self) -> Asg<f64> {
        self.cast()
    }
}

/// The device side of one case: the error sample (any sub-range of it, results widened) and the
/// throughput batch (device time).
struct GpuCase<'a, O> {
    err: Box<dyn Fn(Range<usize>) -> asg::Result<Vec<O>> + 'a>,
    thr: Box<dyn Fn() -> asg::Result<Option<Duration>> + 'a>,
}

/// Widens a timed device result.
fn widened<T: Widen>(r: asg::Result<Timed<Vec<T>>>) -> asg::Result<Vec<T::Wide>> {
    r.map(|t| t.value.into_iter().map(Widen::widen).collect())
}

/// The state of one run: sizes, device, progress, rows so far.
struct Harness {
    cfg: Config,
    gpu: Option<Context>,
    pb: ProgressBar,
    rows: Vec<Row>,
}

fn stats(errs: &[Option<f64>]) -> (usize, f64, f64) {
    let mut ok: Vec<f64> = errs
        .iter()
        .flatten()
        .copied()
        .filter(|e| e.is_finite())
        .collect();
    let failed = errs.len() - ok.len();
    if ok.is_empty() {
        return (failed, f64::NAN, f64::NAN);
    }
    ok.sort_by(f64::total_cmp);
    let n = ok.len();
    let median = if n % 2 == 1 {
        ok[n / 2]
    } else {
        0.5 * (ok[n / 2 - 1] + ok[n / 2])
    };
    (failed, median, ok[n - 1])
}

impl Harness {
    /// Measures one operator–method on every backend: errors of the sample against `err` (which
    /// holds the reference), throughput of the batch.
    #[allow(clippy::too_many_arguments)]
    fn case<I64: Sync, I32: Sync, O: Send + Sync, N32: Widen<Wide = O>>(
        &mut self,
        op: &'static str,
        method: &str,
        inputs: &Inputs<I64, I32>,
        cpu64: impl Fn(&I64) -> Option<O> + Sync,
        cpu32: impl Fn(&I32) -> Option<N32> + Sync,
        gpu: Option<GpuCase<'_, O>>,
        err: impl Fn(usize, &O) -> Option<f64> + Sync,
    ) {
        let threads = self.cfg.threads;
        let (n, batch, runs) = (inputs.err64.len(), inputs.thr64.len(), self.cfg.runs);
        let pb = self.pb.clone();
        pb.set_message(format!("{op} {method}"));
        let mut rows = Vec::new();
        let measure = |outs: Vec<Option<O>>, pb: &ProgressBar| -> Vec<Option<f64>> {
            par_indexed(n, threads, pb, &|i| {
                outs[i].as_ref().and_then(|o| err(i, o))
            })
        };
        let mut push = |backend, errs: &[Option<f64>], host, device| {
            let (failed, median_err, max_err) = stats(errs);
            rows.push(Row {
                op,
                method: method.to_string(),
                backend,
                samples: n,
                failed,
                median_err,
                max_err,
                batch,
                host,
                device,
                gpu_over_cpu: None,
            });
        };

        let outs = par_map(&inputs.err64, threads, &cpu64);
        let errs = measure(outs, &pb);
        let times = time_runs(runs, || {
            black_box(par_map(&inputs.thr64, threads, &cpu64));
        });
        push(Backend::CpuF64, &errs, Throughput::of(batch, &times), None);

        let outs = par_map(&inputs.err32, threads, &|x: &I32| {
            cpu32(x).map(Widen::widen)
        });
        let errs = measure(outs, &pb);
        let times = time_runs(runs, || {
            black_box(par_map(&inputs.thr32, threads, &cpu32));
        });
        let cpu_f32 = Throughput::of(batch, &times);
        push(Backend::CpuF32, &errs, cpu_f32, None);

        if let Some(g) = gpu {
            let outs: Vec<Option<O>> = match (g.err)(0..n) {
                Ok(v) => v.into_iter().map(Some).collect(),
                // A batch with an element out of the device's domain fails as a whole: find the
                // elements one by one.
                Err(_) => (0..n)
                    .map(|i| (g.err)(i..i + 1).ok().and_then(|mut v| v.pop()))
                    .collect(),
            };
            let errs = measure(outs, &pb);
            let mut device = Vec::new();
            let mut failed = None;
            let host = time_runs(runs, || match (g.thr)() {
                Ok(d) => device.extend(d),
                Err(e) => failed = Some(e),
            });
            // The warm-up run's device time is the first one.
            if device.len() > runs {
                device.remove(0);
            }
            let (host, device) = match failed {
                Some(e) => {
                    pb.println(format!("{op} {method}: device batch failed: {e}"));
                    (None, None)
                }
                None => (Throughput::of(batch, &host), Throughput::of(batch, &device)),
            };
            push(Backend::Gpu, &errs, host, device);
            let ratio = device.zip(cpu_f32).map(|(d, c)| d.best / c.best);
            if let Some(row) = rows.last_mut() {
                row.gpu_over_cpu = ratio;
            }
        }
        self.rows.extend(rows);
        pb.inc(1);
    }
}

fn rel(approx: f64, truth: f64) -> Option<f64> {
    let e = (approx - truth).abs() / truth.abs();
    e.is_finite().then_some(e)
}

/// Splits pairs into two vectors (the device calls take structure-of-arrays).
fn unzip2<A: Copy, B: Copy>(v: &[(A, B)]) -> (Vec<A>, Vec<B>) {
    v.iter().copied().unzip()
}

// ------------------------------------------------------------------------------- operators

fn bench_eval(h: &mut Harness, seed: u64) -> Option<f64> {
    let inputs = draw(&h.cfg, seed, eval_inputs);
    let truth: Vec<f64> = inputs.err64.iter().map(|(a, v)| a.eval(*v)).collect();
    let (el, ed) = unzip2(&inputs.err32);
    let (tl, td) = unzip2(&inputs.thr32);
    let ctx = h.gpu.take();
    let gpu = ctx.as_ref().map(|ctx| GpuCase {
        err: Box::new(|r: Range<usize>| widened(ctx.run_timed(&Eval, (&el[r.clone()], &ed[r])))),
        thr: Box::new(|| ctx.run_timed(&Eval, (&tl, &td)).map(|t| t.device_time)),
    });
    h.case(
        "eval",
        "-",
        &inputs,
        |(a, v)| Some(a.eval(*v)),
        |(a, v)| Some(a.eval(*v)),
        gpu,
        |i, o| (truth[i] > 1e-300).then(|| rel(*o, truth[i])).flatten(),
    );
    h.gpu = ctx;
    // Bytes the bulk eval moves per element: a 48-byte lobe and a 16-byte direction in, one f32
    // out.
    h.rows
        .last()
        .filter(|r| r.backend == Backend::Gpu)
        .and_then(|r| r.device)
        .map(|t| t.best * 68.0)
}

fn bench_integral(h: &mut Harness, seed: u64, inject: Option<f64>) {
    let inputs = draw(&h.cfg, seed, lobe_inputs);
    let pb = h.pb.clone();
    let truth = par_indexed(inputs.err64.len(), h.cfg.threads, &pb, &|i| {
        let a = &inputs.err64[i];
        reference::integral_1d(a.lambda(), a.mu()).value * a.c()
    });
    let ctx = h.gpu.take();
    let mut methods: Vec<(String, IntegralMethod, f64)> = IntegralMethod::ALL
        .iter()
        .map(|m| (m.name().to_string(), *m, 1.0))
        .collect();
    if let Some(f) = inject {
        methods.push(("injected".into(), IntegralMethod::Exact, f));
    }
    for (name, m, f) in methods {
        let (e32, t32) = (&inputs.err32, &inputs.thr32);
        let gpu = ctx.as_ref().map(|ctx| GpuCase {
            err: Box::new(move |r: Range<usize>| {
                widened(ctx.run_timed(&Integral { method: m }, &e32[r]))
                    .map(|v| v.into_iter().map(|x| x * f).collect())
            }),
            thr: Box::new(move || {
                ctx.run_timed(&Integral { method: m }, t32)
                    .map(|t| t.device_time)
            }),
        });
        let f32_ = f as f32;
        h.case(
            "integral",
            &name,
            &inputs,
            |a| integral(a, m).ok().map(|x| x * f),
            |a| integral(a, m).ok().map(|x| x * f32_),
            gpu,
            |i, o| rel(*o, truth[i]),
        );
    }
    h.gpu = ctx;
}

/// The ground truth of a product: the integration plan of the true pointwise product `a·b`
/// (the sharper factor's frame; both factors' hints and the product's peak, found by
/// [`reference::find_peak`]) and `∫(a·b)²` on it.
struct ProductTruth {
    frame: Frame<f64>,
    hints: Vec<Hint>,
    true_sq: f64,
}

/// `ln(a(v)·b(v))`, summed in the log domain so that no factor underflows against the other.
fn log_product(a: &Asg<f64>, b: &Asg<f64>, v: Vec3<f64>) -> f64 {
    a.log_eval(v) + b.log_eval(v)
}

fn product_truth(a: &Asg<f64>, b: &Asg<f64>) -> ProductTruth {
    let sharpness = |g: &Asg<f64>| g.lambda().max(g.mu());
    let frame = if sharpness(a) >= sharpness(b) {
        *a.frame()
    } else {
        *b.frame()
    };
    let mut hints = Hint::of_asg(a);
    hints.extend(Hint::of_asg(b));
    let w = Hint::min_width(&hints);
    let (za, zb) = (a.frame().z(), b.frame().z());
    let mut starts = vec![za, zb];
    if (za + zb).length() > 1e-12 {
        starts.push((za + zb).normalize());
    }
    if let Some(p) = reference::find_peak(|v| log_product(a, b, v), &starts, w) {
        hints.push(Hint::Point {
            axis: p,
            width: w * std::f64::consts::FRAC_1_SQRT_2,
        });
    }
    let true_sq = reference::sphere::integrate(
        |v| (2.0 * log_product(a, b, v)).exp(),
        &frame,
        &hints,
        Tolerance::rel(1e-6),
    )
    .value;
    ProductTruth {
        frame,
        hints,
        true_sq,
    }
}

/// The relative L2 error `√(∫(approx − a·b)² / ∫(a·b)²)` of a product lobe (as
/// [`reference::product_l2`], with the true product's plan and norm computed once per input and
/// the error norm to 1e-2 relative (so the error to 0.5 % of itself) or 1e-10 of the true
/// norm (an error floor of 1e-5): enough for a table, and several times cheaper).
fn product_error(a: &Asg<f64>, b: &Asg<f64>, t: &ProductTruth, approx: &Asg<f64>) -> Option<f64> {
    let mut hints = t.hints.clone();
    hints.extend(Hint::of_asg(approx));
    let err_sq = reference::sphere::integrate(
        |v| (approx.eval(v) - log_product(a, b, v).exp()).powi(2),
        &t.frame,
        &hints,
        Tolerance {
            rel: 1e-2,
            abs: 1e-10 * t.true_sq,
        },
    )
    .value;
    let e = (err_sq / t.true_sq).sqrt();
    e.is_finite().then_some(e)
}

fn bench_product(h: &mut Harness, seed: u64) {
    let mut inputs = draw(&h.cfg, seed, pair_inputs);
    // Half the sample: the L2 reference is the slowest of all (~50 ms an element).
    let n = inputs.err64.len().div_ceil(2);
    inputs.err64.truncate(n);
    inputs.err32.truncate(n);
    let pb = h.pb.clone();
    let truth = par_indexed(inputs.err64.len(), h.cfg.threads, &pb, &|i| {
        let (a, b) = &inputs.err64[i];
        product_truth(a, b)
    });
    let (ea, eb) = unzip2(&inputs.err32);
    let (ta, tb) = unzip2(&inputs.thr32);
    let ctx = h.gpu.take();
    for m in ProductMethod::ALL {
        let gpu = ctx.as_ref().map(|ctx| GpuCase {
            err: Box::new(|r: Range<usize>| {
                widened(ctx.run_timed(&Product { method: m }, (&ea[r.clone()], &eb[r])))
            }),
            thr: Box::new(|| {
                ctx.run_timed(&Product { method: m }, (&ta, &tb))
                    .map(|t| t.device_time)
            }),
        });
        let e64 = &inputs.err64;
        h.case(
            "product",
            m.name(),
            &inputs,
            |(a, b)| Some(product(a, b, m)),
            |(a, b)| Some(product(a, b, m)),
            gpu,
            |i, o| {
                let (a, b) = &e64[i];
                product_error(a, b, &truth[i], o)
            },
        );
    }
    h.gpu = ctx;
}

fn bench_convolve(h: &mut Harness, seed: u64) {
    let inputs = draw(&h.cfg, seed, convolve_inputs);
    let pb = h.pb.clone();
    // The reference at the axis and one width of the result off it along x.
    let truth = par_indexed(inputs.err64.len(), h.cfg.threads, &pb, &|i| {
        let (a, s) = &inputs.err64[i];
        let f = a.frame();
        let lc = a.lambda() * s.nu() / (a.lambda() + s.nu());
        let v1 = (f.z() + f.x() * (1.0 / (1.0 + lc).sqrt())).normalize();
        let dirs = [f.z(), v1];
        dirs.map(|v| (v, reference::convolve_at(a, s, v).value))
    });
    let (ea, es) = unzip2(&inputs.err32);
    let (ta, ts) = unzip2(&inputs.thr32);
    let ctx = h.gpu.take();
    let gpu = ctx.as_ref().map(|ctx| GpuCase {
        err: Box::new(|r: Range<usize>| {
            widened(ctx.run_timed(&Convolve, (&ea[r.clone()], &es[r])))
        }),
        thr: Box::new(|| ctx.run_timed(&Convolve, (&ta, &ts)).map(|t| t.device_time)),
    });
    h.case(
        "convolve",
        "-",
        &inputs,
        |(a, s)| convolve(a, s).ok(),
        |(a, s)| convolve(a, s).ok(),
        gpu,
        |i, o| {
            let t = &truth[i];
            let e = t
                .iter()
                .map(|(v, r)| (o.eval(*v) - r).abs() / t[0].1)
                .fold(0.0, f64::max);
            e.is_finite().then_some(e)
        },
    );
    h.gpu = ctx;
}

fn bench_inner_sg(h: &mut Harness, seed: u64) {
    let inputs = draw(&h.cfg, seed, inner_sg_inputs);
    let pb = h.pb.clone();
    let truth = par_indexed(inputs.err64.len(), h.cfg.threads, &pb, &|i| {
        let (a, s) = &inputs.err64[i];
        reference::inner_asg_sg(a, s).value
    });
    let (ea, es) = unzip2(&inputs.err32);
    let (ta, ts) = unzip2(&inputs.thr32);
    let ctx = h.gpu.take();
    let gpu = ctx.as_ref().map(|ctx| GpuCase {
        err: Box::new(|r: Range<usize>| {
            widened(ctx.run_timed(&InnerAsgSg, (&ea[r.clone()], &es[r])))
        }),
        thr: Box::new(|| {
            ctx.run_timed(&InnerAsgSg, (&ta, &ts))
                .map(|t| t.device_time)
        }),
    });
    h.case(
        "inner asg.sg",
        "-",
        &inputs,
        |(a, s)| inner_asg_sg(a, s).ok(),
        |(a, s)| inner_asg_sg(a, s).ok(),
        gpu,
        |i, o| rel(*o, truth[i]),
    );
    h.gpu = ctx;
}

fn bench_inner_asg(h: &mut Harness, seed: u64) {
    let inputs = draw(&h.cfg, seed, pair_inputs);
    let pb = h.pb.clone();
    let truth = par_indexed(inputs.err64.len(), h.cfg.threads, &pb, &|i| {
        let (a, b) = &inputs.err64[i];
        reference::inner_asg_asg(a, b).value
    });
    let (ea, eb) = unzip2(&inputs.err32);
    let (ta, tb) = unzip2(&inputs.thr32);
    let ctx = h.gpu.take();
    let im = IntegralMethod::Exact;
    for m in ProductMethod::ALL {
        let gpu = ctx.as_ref().map(|ctx| GpuCase {
            err: Box::new(|r: Range<usize>| {
                widened(ctx.run_timed(
                    &InnerAsgAsg {
                        product: m,
                        integral: im,
                    },
                    (&ea[r.clone()], &eb[r]),
                ))
            }),
            thr: Box::new(|| {
                ctx.run_timed(
                    &InnerAsgAsg {
                        product: m,
                        integral: im,
                    },
                    (&ta, &tb),
                )
                .map(|t| t.device_time)
            }),
        });
        h.case(
            "inner asg.asg",
            &format!("{}+{}", m.name(), im.name()),
            &inputs,
            |(a, b)| inner_asg_asg(a, b, m, im).ok(),
            |(a, b)| inner_asg_asg(a, b, m, im).ok(),
            gpu,
            |i, o| rel(*o, truth[i]),
        );
    }
    h.gpu = ctx;
}

fn bench_warp(h: &mut Harness, seed: u64) {
    let inputs = draw(&h.cfg, seed, warp_inputs);
    let e64 = &inputs.err64;
    let (en, eo) = unzip2(&inputs.err32);
    let (tn, to) = unzip2(&inputs.thr32);
    let ctx = h.gpu.take();
    for m in WarpMethod::ALL {
        let gpu = ctx.as_ref().map(|ctx| GpuCase {
            err: Box::new(|r: Range<usize>| {
                widened(ctx.run_timed(&Warp { method: m }, (&en[r.clone()], &eo[r])))
            }),
            thr: Box::new(|| {
                ctx.run_timed(&Warp { method: m }, (&tn, &to))
                    .map(|t| t.device_time)
            }),
        });
        h.case(
            "warp",
            m.name(),
            &inputs,
            |(n, o)| warp(n, *o, m).ok(),
            |(n, o)| warp(n, *o, m).ok(),
            gpu,
            |i, w| {
                let (ndf, o) = &e64[i];
                if w.is_zero() {
                    return None;
                }
                let truth = |v: Vec3<f64>| {
                    let hv = v + *o;
                    if hv.length() == 0.0 {
                        0.0
                    } else {
                        ndf.eval(hv.normalize())
                    }
                };
                let e = reference::l2_rel(truth, |v| w.eval(v), w.frame(), &Hint::of_asg(w)).rel;
                e.is_finite().then_some(e)
            },
        );
    }
    h.gpu = ctx;
}

/// Shading (docs/math.md §6.3): the built-in three-sphere scene, small, under its sky's fitted SG
/// light, rendered by the ASG method with the full warp and without its cross term, on the CPU
/// (f64 twin) and the GPU, against the ground truth under the same SG light (the method's own
/// error, apart from the light fit). One error sample per row: `median err` is the image's
/// relative L2 error, `max err` the largest per-pixel error relative to the reference's brightest
/// pixel. Throughput is pixels per second (host time for the CPU, device time for the GPU).
fn bench_shading(h: &mut Harness, quick: bool) -> Result<()> {
    use asg::render::{self, features::Features, image::Image, scene::Scene, shade::Grid};
    h.pb.set_message("shading (fit + reference)");
    let (w, hgt) = if quick { (72, 24) } else { (144, 48) };
    let scene = Scene::default_scene(w, hgt);
    let env = render::environment(&scene)?;
    let fit = asg::render::sgfit::fit_sgs(&env, scene.sg_lobes, &Default::default())?;
    let sgs = render::features::cull(&fit.lobes);
    let prepared = render::prepare(&scene)?;
    let light = render::TruthLight::of_sgs(&sgs)?;
    let grid = Grid {
        panels: 12,
        nodes: 8,
    };
    let truth = render::render_reference(&scene, &light, &prepared, grid, &|_, _| {});
    let peak = truth.pixels.iter().flatten().fold(0.0f32, |m, &x| m.max(x)) as f64;
    let errors = |img: &Image| -> (f64, f64) {
        let l2 = img.rel_l2(&truth).unwrap_or(f64::NAN);
        let worst = img
            .pixels
            .iter()
            .zip(&truth.pixels)
            .flat_map(|(a, b)| (0..3).map(move |k| (a[k] as f64 - b[k] as f64).abs()))
            .fold(0.0, f64::max);
        (l2, worst / peak)
    };
    let pixels = (w * hgt) as usize;
    for m in WarpMethod::ALL {
        h.pb.set_message(format!("shading {}", m.name()));
        let img = render::render_cpu(&scene, &prepared, &sgs, m);
        let (l2, worst) = errors(&img);
        let times = time_runs(h.cfg.runs, || {
            black_box(render::render_cpu(&scene, &prepared, &sgs, m));
        });
        let cpu = Throughput::of(pixels, &times);
        h.rows.push(Row {
            op: "shading",
            method: m.name().to_string(),
            backend: Backend::CpuF64,
            samples: 1,
            failed: 0,
            median_err: l2,
            max_err: worst,
            batch: pixels,
            host: cpu,
            device: None,
            gpu_over_cpu: None,
        });
        if let Some(ctx) = &h.gpu {
            let features = Features::of_scene(&scene, &prepared, &sgs, m);
            let first = render::gpu::render_gpu(ctx, &scene, &prepared, &sgs, &features)?;
            let mut img = Image::new(w as usize, hgt as usize);
            for (d, p) in img.pixels.iter_mut().zip(&first.value) {
                *d = [p[0], p[1], p[2]];
            }
            let (l2, worst) = errors(&img);
            let mut device = Vec::new();
            let host = time_runs(h.cfg.runs, || {
                if let Ok(t) = render::gpu::render_gpu(ctx, &scene, &prepared, &sgs, &features) {
                    device.extend(t.device_time);
                }
            });
            let device = Throughput::of(pixels, &device);
            h.rows.push(Row {
                op: "shading",
                method: m.name().to_string(),
                backend: Backend::Gpu,
                samples: 1,
                failed: 0,
                median_err: l2,
                max_err: worst,
                batch: pixels,
                host: Throughput::of(pixels, &host),
                device,
                // The shading twin on the CPU is f64 only: the ratio is against it.
                gpu_over_cpu: device.zip(cpu).map(|(g, c)| g.best / c.best),
            });
        }
    }
    Ok(())
}

/// One row of the bulk-evaluation bandwidth section: values per second (device time) of a
/// large batch, and the bytes each value moves.
struct BulkRow {
    label: String,
    bytes_per_value: f64,
    rate: Option<Throughput>,
}

/// Bulk evaluation at bandwidth-test sizes, on the device (device time): the element-wise
/// [`Context::eval_asg`] (48-byte lobe + 16-byte direction in, 4 bytes out = 68 B per value) on
/// `n_elementwise` pairs, and [`Context::eval_lobes_directions_timed`] (directions as three f32
/// arrays) for 1 and 4 lobes against `n_dirs` directions (12 + 4·L bytes per direction). The
/// variants are interleaved: each round runs every variant once, after one warm-up round, so
/// machine noise hits them alike.
fn bulk_eval(ctx: &Context, n_elementwise: usize, n_dirs: usize, runs: usize) -> Vec<BulkRow> {
    let mut rng = Rng(0x5eed_b01c);
    let draw_lobe = |rng: &mut Rng| -> Asg<f32> {
        let a = lobe(rng, Class::Ordinary);
        round(&a).1
    };
    let dirs: Vec<Vec3<f32>> = (0..n_dirs).map(|_| round_v(rng.unit()).1).collect();
    let lobes4: Vec<Asg<f32>> = (0..4).map(|_| draw_lobe(&mut rng)).collect();
    let pair_lobes: Vec<Asg<f32>> = (0..n_elementwise).map(|i| lobes4[i % 4]).collect();
    let pair_dirs = &dirs[..n_elementwise.min(n_dirs)];
    let pair_lobes = &pair_lobes[..pair_dirs.len()];
    type Variant<'a> = (
        String,
        f64,
        usize,
        Box<dyn Fn() -> asg::Result<Option<Duration>> + 'a>,
    );
    let variants: Vec<Variant<'_>> = vec![
        (
            format!("eval element-wise ({} pairs)", pair_dirs.len()),
            68.0,
            pair_dirs.len(),
            Box::new(|| {
                ctx.run_timed(&Eval, (pair_lobes, pair_dirs))
                    .map(|t| t.device_time)
            }),
        ),
        (
            format!("eval_directions 1 lobe × {n_dirs} dirs (SoA)"),
            16.0,
            n_dirs,
            Box::new(|| {
                ctx.eval_directions_timed(&lobes4[..1], &dirs)
                    .map(|t| t.device_time)
            }),
        ),
        (
            format!("eval_directions 4 lobes × {n_dirs} dirs (SoA)"),
            (12.0 + 16.0) / 4.0,
            4 * n_dirs,
            Box::new(|| {
                ctx.eval_directions_timed(&lobes4, &dirs)
                    .map(|t| t.device_time)
            }),
        ),
    ];
    let mut times: Vec<Vec<Duration>> = vec![Vec::new(); variants.len()];
    let mut failed = vec![false; variants.len()];
    for round in 0..=runs {
        for (k, (_, _, _, f)) in variants.iter().enumerate() {
            match f() {
                Ok(Some(d)) if round > 0 => times[k].push(d),
                Ok(_) => {}
                Err(_) => failed[k] = true,
            }
        }
    }
    variants
        .iter()
        .zip(times)
        .zip(failed)
        .map(|(((label, bytes, values, _), t), failed)| BulkRow {
            label: label.clone(),
            bytes_per_value: *bytes,
            rate: if failed {
                None
            } else {
                Throughput::of(*values, &t)
            },
        })
        .collect()
}

/// Bytes per second of a plain copy of a large buffer (read + write counted), best of `runs`.
fn memcpy_bandwidth(bytes: usize, runs: usize) -> f64 {
    let n = bytes / 8;
    let src: Vec<u64> = (0..n as u64).collect();
    let mut dst = vec![0u64; n];
    let times = time_runs(runs, || {
        dst.copy_from_slice(black_box(&src));
        black_box(&mut dst);
    });
    let best = times.iter().min().copied().unwrap_or_default();
    2.0 * (n * 8) as f64 / best.as_secs_f64().max(1e-12)
}

// ------------------------------------------------------------------------------- output

fn fmt_err(x: f64) -> String {
    if x.is_nan() {
        "—".into()
    } else {
        format!("{x:.2e}")
    }
}

fn fmt_rate(t: Option<Throughput>) -> String {
    t.map_or("—".into(), |t| format!("{:.3}", t.best / 1e6))
}

/// The Markdown table of the rows.
pub fn markdown(rows: &[Row]) -> String {
    let mut s = String::from(
        "| operator | method | backend | n | fail | median err | max err | Melem/s host | Melem/s device | ns/elem | GPU/CPU-f32 |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.op,
            r.method,
            r.backend.name(),
            r.samples,
            r.failed,
            fmt_err(r.median_err),
            fmt_err(r.max_err),
            fmt_rate(r.host),
            fmt_rate(r.device),
            r.ns_per_element().map_or("—".into(), |x| format!("{x:.1}")),
            r.gpu_over_cpu.map_or("—".into(), |x| format!("{x:.2}")),
        );
    }
    s
}

/// The CSV of the rows (header, then one line per operator–method–backend).
pub fn csv(rows: &[Row]) -> String {
    let mut s = String::from(
        "op,method,backend,samples,failed,median_err,max_err,batch,host_eps_best,host_eps_median,\
         device_eps_best,device_eps_median,ns_per_elem,gpu_over_cpu_f32\n",
    );
    let opt = |x: Option<f64>| x.map_or(String::new(), |x| format!("{x:e}"));
    for r in rows {
        s += &format!(
            "{},{},{},{},{},{:e},{:e},{},{},{},{},{},{},{}\n",
            r.op,
            r.method,
            r.backend.name(),
            r.samples,
            r.failed,
            r.median_err,
            r.max_err,
            r.batch,
            opt(r.host.map(|t| t.best)),
            opt(r.host.map(|t| t.median)),
            opt(r.device.map(|t| t.best)),
            opt(r.device.map(|t| t.median)),
            opt(r.ns_per_element()),
            opt(r.gpu_over_cpu),
        );
    }
    s
}

// ------------------------------------------------------------------------------- run

/// Runs `asg bench` (or, with `--fig1`, the Fig. 1 experiment of [`fig1`]).
pub fn run(args: &BenchArgs) -> Result<()> {
    if args.fig1 {
        fig1::run(&fig1::Fig1Options {
            size: args.fig1_size.max(1),
            runs: args.runs.unwrap_or(3).max(1),
            no_gpu: args.no_gpu,
            out: &args.out,
        })?;
        return Ok(());
    }
    let started = Instant::now();
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    let cfg = Config {
        samples: args
            .samples
            .unwrap_or(if args.quick { 48 } else { 200 })
            .max(1),
        batch: args
            .batch
            .unwrap_or(if args.quick { 1 << 15 } else { 1 << 20 })
            .max(1),
        runs: args.runs.unwrap_or(if args.quick { 3 } else { 7 }).max(1),
        threads,
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create the output folder {}", args.out.display()))?;
    println!(
        "asg bench{}: {} inputs per operator (seed {}), batches of {} elements, best of {} warm runs, {} threads; results into {}/",
        if args.quick { " --quick" } else { "" },
        cfg.samples,
        args.seed,
        cfg.batch,
        cfg.runs,
        threads,
        args.out.display()
    );
    let gpu = if args.no_gpu {
        println!("device: skipped (--no-gpu): GPU rows omitted");
        None
    } else {
        match Context::new() {
            Ok(c) => {
                println!(
                    "device: {} (Vulkan {})",
                    c.info().name,
                    c.info().api_version_string()
                );
                Some(c)
            }
            Err(e) => {
                println!("device: none ({e}): GPU rows omitted");
                None
            }
        }
    };

    // Progress: one tick per case and per reference or error evaluation.
    let cases = 1
        + IntegralMethod::ALL.len()
        + usize::from(args.inject_wrong.is_some())
        + 2
        + 1
        + 1
        + 2
        + 2;
    let backends = if gpu.is_some() { 3 } else { 2 };
    let per_case = backends * cfg.samples;
    let total = cases + cases * per_case + 3 * cfg.samples;
    let pb = ProgressBar::new(total as u64);
    pb.set_style(
        ProgressStyle::with_template("{msg:<24} [{bar:40}] {percent:>3}% ({elapsed})")
            .expect("template")
            .progress_chars("=> "),
    );
    let mut h = Harness {
        cfg,
        gpu,
        pb,
        rows: Vec::new(),
    };
    let seed = args.seed;
    let eval_bps = bench_eval(&mut h, seed);
    bench_integral(&mut h, seed.wrapping_add(1), args.inject_wrong);
    bench_product(&mut h, seed.wrapping_add(2));
    bench_convolve(&mut h, seed.wrapping_add(3));
    bench_inner_sg(&mut h, seed.wrapping_add(4));
    bench_inner_asg(&mut h, seed.wrapping_add(5));
    bench_warp(&mut h, seed.wrapping_add(6));
    bench_shading(&mut h, args.quick)?;
    h.pb.set_message("memcpy bandwidth");
    let copy_bytes = if args.quick { 64 << 20 } else { 256 << 20 };
    let copy_bps = memcpy_bandwidth(copy_bytes, h.cfg.runs);
    h.pb.set_message("bulk eval bandwidth");
    let bulk = h.gpu.as_ref().map(|ctx| {
        let (pairs, dirs) = if args.quick {
            (1 << 20, 1 << 22)
        } else {
            (1 << 22, 1 << 24)
        };
        bulk_eval(ctx, pairs, dirs, h.cfg.runs)
    });
    h.pb.finish_and_clear();

    let h_gpu_wg = h.gpu.as_ref().map(|c| c.workgroup_size());
    let rows = h.rows;
    let table = markdown(&rows);
    let mut summary = String::new();
    summary += &format!(
        "\nmemcpy ({} MiB, read + write): {:.2} GB/s\n",
        copy_bytes >> 20,
        copy_bps / 1e9
    );
    let cpu_eval = rows
        .iter()
        .find(|r| r.op == "eval" && r.backend == Backend::CpuF32)
        .and_then(|r| r.host);
    if let Some(t) = cpu_eval {
        summary += &format!(
            "eval cpu-f32 (68 B/elem): {:.2} GB/s = {:.1} % of memcpy\n",
            t.best * 68.0 / 1e9,
            100.0 * t.best * 68.0 / copy_bps
        );
    }
    if let Some(bps) = eval_bps {
        summary += &format!(
            "eval gpu (68 B/elem, device time): {:.2} GB/s = {:.1} % of memcpy\n",
            bps / 1e9,
            100.0 * bps / copy_bps
        );
    }
    if let Some(ctx) = &h_gpu_wg {
        summary += &format!(
            "bulk eval on the device (workgroup size {ctx}, device time; best / median of the \
             interleaved runs):\n"
        );
    }
    for b in bulk.iter().flatten() {
        match b.rate {
            Some(t) => {
                summary += &format!(
                    "  {}: {:.0} / {:.0} M values/s, {:.0} B/value → {:.2} GB/s = {:.1} % of memcpy\n",
                    b.label,
                    t.best / 1e6,
                    t.median / 1e6,
                    b.bytes_per_value,
                    t.best * b.bytes_per_value / 1e9,
                    100.0 * t.best * b.bytes_per_value / copy_bps
                );
            }
            None => summary += &format!("  {}: failed\n", b.label),
        }
    }
    let ratios: Vec<String> = rows
        .iter()
        .filter_map(|r| {
            r.gpu_over_cpu
                .map(|x| format!("{} {}: {x:.2}", r.op, r.method))
        })
        .collect();
    if !ratios.is_empty() {
        summary += &format!(
            "GPU (device time) / CPU-f32 ({} threads) throughput: {}\n",
            threads,
            ratios.join(", ")
        );
    }
    if !rows.iter().any(|r| r.backend == Backend::Gpu) {
        summary += "no GPU rows: no Vulkan device (install mesa-vulkan-drivers for lavapipe)\n";
    }
    summary += "Errors against asg::reference (f64 quadrature); 'fail' = inputs without a \
                finite answer.\n";
    print!("\n{table}{summary}");

    let md = args.out.join("bench.md");
    std::fs::write(&md, format!("{table}{summary}"))
        .with_context(|| format!("writing {}", md.display()))?;
    let csv_path = args.out.join("bench.csv");
    std::fs::write(&csv_path, csv(&rows))
        .with_context(|| format!("writing {}", csv_path.display()))?;
    let png = args.out.join("bench.png");
    plot::plot(&rows, &png).with_context(|| format!("writing {}", png.display()))?;
    println!(
        "wrote {}, {} and {} in {:.1} s",
        md.display(),
        csv_path.display(),
        png.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The PNG plot: plotters' bitmap backend, with a small built-in pixel font (the crate's
/// plotters has no font backend).
mod plot {
    use super::{Backend, Path, Row};
    use anyhow::{anyhow, Result};
    use plotters::prelude::*;

    const W: u32 = 1100;
    const H: u32 = 720;
    const LEFT: i32 = 80;
    const RIGHT: i32 = 840;
    const TOP: i32 = 40;
    const BOTTOM: i32 = 660;

    /// 5×7 glyphs, one 5-bit row each, most significant bit left.
    fn glyph(c: char) -> [u8; 7] {
        match c.to_ascii_uppercase() {
            '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
            '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
            '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
            '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
            '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
            '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
            '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
            '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
            '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
            '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
            'A' => [0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
            'B' => [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E],
            'C' => [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E],
            'D' => [0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C],
            'E' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F],
            'F' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10],
            'G' => [0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F],
            'H' => [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
            'I' => [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
            'J' => [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C],
            'K' => [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11],
            'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F],
            'M' => [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11],
            'N' => [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11],
            'O' => [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
            'P' => [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10],
            'Q' => [0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D],
            'R' => [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11],
            'S' => [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E],
            'T' => [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
            'U' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
            'V' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04],
            'W' => [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A],
            'X' => [0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11],
            'Y' => [0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04],
            'Z' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F],
            '.' => [0, 0, 0, 0, 0, 0x0C, 0x0C],
            '-' => [0, 0, 0, 0x1F, 0, 0, 0],
            '/' => [0, 0x01, 0x02, 0x04, 0x08, 0x10, 0],
            '+' => [0, 0x04, 0x04, 0x1F, 0x04, 0x04, 0],
            '(' => [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02],
            ')' => [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08],
            ':' => [0, 0x0C, 0x0C, 0, 0x0C, 0x0C, 0],
            '=' => [0, 0, 0x1F, 0, 0x1F, 0, 0],
            ',' => [0, 0, 0, 0, 0x0C, 0x04, 0x08],
            _ => [0; 7],
        }
    }

    type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

    fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
        anyhow!("plot: {e}")
    }

    /// Writes `text` with its top-left corner at `(x, y)`, `scale` pixels per font pixel.
    fn text(area: &Area<'_>, s: &str, x: i32, y: i32, scale: i32, color: RGBColor) -> Result<()> {
        for (k, c) in s.chars().enumerate() {
            let x0 = x + k as i32 * 6 * scale;
            for (row, bits) in glyph(c).iter().enumerate() {
                for col in 0..5 {
                    if bits & (0x10 >> col) != 0 {
                        let (px, py) = (x0 + col * scale, y + row as i32 * scale);
                        area.draw(&Rectangle::new(
                            [(px, py), (px + scale, py + scale)],
                            color.filled(),
                        ))
                        .map_err(err)?;
                    }
                }
            }
        }
        Ok(())
    }

    fn text_width(s: &str, scale: i32) -> i32 {
        s.chars().count() as i32 * 6 * scale
    }

    const PALETTE: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(80, 80, 80),
    ];

    fn mark(area: &Area<'_>, backend: Backend, x: i32, y: i32, c: RGBColor) -> Result<()> {
        match backend {
            Backend::CpuF64 => area.draw(&Circle::new((x, y), 5, c.filled())),
            Backend::CpuF32 => area.draw(&Rectangle::new(
                [(x - 4, y - 4), (x + 4, y + 4)],
                c.filled(),
            )),
            Backend::Gpu => area.draw(&Polygon::new(
                vec![(x, y - 6), (x - 6, y + 5), (x + 6, y + 5)],
                c.filled(),
            )),
        }
        .map_err(err)
    }

    /// Writes the log-log plot of median error against time per element.
    pub fn plot(rows: &[Row], path: &Path) -> Result<()> {
        // Exact answers (error 0, e.g. the f64 eval against its own definition) sit on the floor.
        const FLOOR: f64 = 1e-17;
        let pts: Vec<(&Row, f64, f64)> = rows
            .iter()
            .filter_map(|r| {
                let t = r.ns_per_element()?;
                let e = r.median_err;
                (e.is_finite() && t > 0.0).then_some((r, t, e.max(FLOOR)))
            })
            .collect();
        let root = BitMapBackend::new(path, (W, H)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let lg = |v: f64| v.log10();
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for (_, t, e) in &pts {
            x0 = x0.min(lg(*t));
            x1 = x1.max(lg(*t));
            y0 = y0.min(lg(*e));
            y1 = y1.max(lg(*e));
        }
        if pts.is_empty() {
            (x0, x1, y0, y1) = (0.0, 3.0, -8.0, 0.0);
        }
        let (x0, x1) = (x0.floor(), x1.ceil().max(x0.floor() + 1.0));
        let (y0, y1) = (y0.floor(), y1.ceil().max(y0.floor() + 1.0));
        let px = |t: f64| LEFT + ((lg(t) - x0) / (x1 - x0) * f64::from(RIGHT - LEFT)) as i32;
        let py = |e: f64| BOTTOM - ((lg(e) - y0) / (y1 - y0) * f64::from(BOTTOM - TOP)) as i32;
        let grid = RGBColor(225, 225, 225);
        let ink = RGBColor(30, 30, 30);
        for d in x0 as i32..=x1 as i32 {
            let x = px(10f64.powi(d));
            root.draw(&PathElement::new(vec![(x, TOP), (x, BOTTOM)], grid))
                .map_err(err)?;
            let label = format!("1E{d}");
            text(
                &root,
                &label,
                x - text_width(&label, 2) / 2,
                BOTTOM + 8,
                2,
                ink,
            )?;
        }
        for d in y0 as i32..=y1 as i32 {
            let y = py(10f64.powi(d));
            root.draw(&PathElement::new(vec![(LEFT, y), (RIGHT, y)], grid))
                .map_err(err)?;
            let label = format!("1E{d}");
            text(
                &root,
                &label,
                LEFT - 6 - text_width(&label, 2),
                y - 7,
                2,
                ink,
            )?;
        }
        root.draw(&Rectangle::new([(LEFT, TOP), (RIGHT, BOTTOM)], ink))
            .map_err(err)?;
        text(
            &root,
            "MEDIAN ERROR VS TIME PER ELEMENT (NS), LOG-LOG",
            LEFT,
            12,
            2,
            ink,
        )?;
        text(
            &root,
            "NS PER ELEMENT",
            (LEFT + RIGHT) / 2 - 40,
            BOTTOM + 30,
            2,
            ink,
        )?;

        let mut ops: Vec<&str> = Vec::new();
        for (r, _, _) in &pts {
            if !ops.contains(&r.op) {
                ops.push(r.op);
            }
        }
        let color =
            |op: &str| PALETTE[ops.iter().position(|o| *o == op).unwrap_or(0) % PALETTE.len()];
        // Marks first, then labels where they do not overlap one already written (tried at the
        // mark and a few rows below).
        let mut taken: Vec<(i32, i32, i32, i32)> = Vec::new();
        for (r, t, e) in &pts {
            mark(&root, r.backend, px(*t), py(*e), color(r.op))?;
        }
        for (r, t, e) in &pts {
            if r.method == "-" {
                continue;
            }
            let (x, y) = (px(*t) + 8, py(*e) - 3);
            let w = text_width(&r.method, 1);
            let free = (0..4).map(|k| y + 9 * k).find(|&y| {
                taken
                    .iter()
                    .all(|&(a, b, c, d)| x + w < a || x > c || y + 8 < b || y > d)
            });
            if let Some(y) = free {
                taken.push((x, y, x + w, y + 8));
                text(&root, &r.method, x, y, 1, color(r.op))?;
            }
        }
        // Legend: operators by colour, backends by mark.
        let lx = RIGHT + 20;
        let mut ly = TOP + 10;
        for op in &ops {
            root.draw(&Rectangle::new(
                [(lx, ly), (lx + 12, ly + 12)],
                color(op).filled(),
            ))
            .map_err(err)?;
            text(&root, op, lx + 20, ly, 2, ink)?;
            ly += 24;
        }
        ly += 16;
        for b in [Backend::CpuF64, Backend::CpuF32, Backend::Gpu] {
            mark(&root, b, lx + 6, ly + 6, ink)?;
            text(&root, b.name(), lx + 20, ly, 2, ink)?;
            ly += 24;
        }
        ly += 16;
        text(&root, "ERROR 0 PLOTTED AT 1E-17", lx, ly, 1, ink)?;
        text(&root, "GPU: DEVICE TIME", lx, ly + 12, 1, ink)?;
        root.present().map_err(err)?;
        Ok(())
    }
}

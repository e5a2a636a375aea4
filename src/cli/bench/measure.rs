//! The one generic measurement of `asg bench`: an [`Operator`] describes an operator–method once
//! (its f64 and f32 CPU code, its device call, its error against the reference); [`measure`]
//! turns it into one row per backend: errors on the sample, throughput on the batch.

use std::ops::Range;

use asg::bulk::Bulk;
use asg::gpu::Context;
use asg::math::Asg;

use super::gpu::Device;
use super::harness::{Backend, Harness, Row};
use super::inputs::Inputs;
use super::timing::{time_runs, GpuTimes, Throughput};

/// An f32 result as the f64 value the error is measured on.
pub trait Widen: Send {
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

impl Widen for [f32; 3] {
    type Wide = [f64; 3];
    fn widen(self) -> [f64; 3] {
        self.map(f64::from)
    }
}

impl Widen for Asg<f32> {
    type Wide = Asg<f64>;
    fn widen(self) -> Asg<f64> {
        self.cast()
    }
}

/// The inputs one measurement reads: the error sample (f64 for the reference and the f64 path,
/// f32 for the rest) and the throughput batch.
pub struct Sample<'a, I64, I32> {
    /// The error sample, f64.
    pub err64: &'a [I64],
    /// The error sample, f32 (element `i` is `err64[i]` rounded, or a peer's copy of it).
    pub err32: &'a [I32],
    /// The throughput batch, f64.
    pub thr64: &'a [I64],
    /// The throughput batch, f32.
    pub thr32: &'a [I32],
}

impl<I64, I32> Inputs<I64, I32> {
    /// All four parts.
    pub fn sample(&self) -> Sample<'_, I64, I32> {
        Sample {
            err64: &self.err64,
            err32: &self.err32,
            thr64: &self.thr64,
            thr32: &self.thr32,
        }
    }
}

/// One operator–method, described once.
pub trait Operator: Sync {
    /// An f64 input element.
    type In64: Sync;
    /// An f32 input element.
    type In32: Sync;
    /// A result, f64.
    type Out: Send + Sync;
    /// A result, f32.
    type Out32: Widen<Wide = Self::Out> + Sync;
    /// The f32 inputs as the device call takes them (structure of arrays), split before timing.
    type Soa: Sync;
    /// The operator's name in the table.
    const OP: &'static str;

    /// The method's name in the table (`-` where the operator has one).
    fn method(&self) -> String {
        "-".into()
    }
    /// The backends this description runs on.
    fn backends(&self) -> &'static [Backend] {
        &[
            Backend::CpuF64,
            Backend::CpuF32,
            Backend::CpuBulk,
            Backend::Gpu,
        ]
    }
    /// The f64 CPU code (`None`: no finite answer). Plain-loop peers have none.
    fn cpu64(&self, _x: &Self::In64) -> Option<Self::Out> {
        None
    }
    /// The f32 CPU code (the library's, or for a peer the plain loop).
    fn cpu32(&self, x: &Self::In32) -> Option<Self::Out32>;
    /// **The library's bulk CPU path** (`cpu-bulk-f32` rows, `asg::bulk` on `bulk`'s
    /// instruction set): on the inputs as [`Operator::split`] lays them out (split before timing,
    /// as for the device), writes `out` and returns `true`; `false` (and `out` untouched) where
    /// the operator has no bulk path. Eval, integral, inner ASG·SG and the shading light loop
    /// have one.
    fn bulk(&self, _bulk: &Bulk, _xs: &Self::Soa, _out: &mut [Option<Self::Out32>]) -> bool {
        false
    }
    /// Splits f32 inputs for [`Operator::gpu`] and [`Operator::bulk`].
    fn split(&self, xs: &[Self::In32]) -> Self::Soa;
    /// The device call on `range` of the split inputs (`None`: no kernel).
    fn gpu(
        &self,
        _ctx: &Context,
        _xs: &Self::Soa,
        _range: Range<usize>,
    ) -> Option<Device<Self::Out32>> {
        None
    }
    /// The error of the result for sample element `i` against the reference.
    fn error(&self, i: usize, out: &Self::Out) -> Option<f64>;
}

/// Failed count, median and maximum of the finite errors.
pub fn stats(errs: &[Option<f64>]) -> (usize, f64, f64) {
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

/// `|approx − truth| / |truth|` where finite.
pub fn rel(approx: f64, truth: f64) -> Option<f64> {
    let e = (approx - truth).abs() / truth.abs();
    e.is_finite().then_some(e)
}

/// Splits pairs into two vectors (the device calls take structure of arrays).
pub fn unzip2<A: Copy, B: Copy>(v: &[(A, B)]) -> (Vec<A>, Vec<B>) {
    v.iter().copied().unzip()
}

/// A row of `op` on `backend` from its errors and times.
fn row<O: Operator>(
    op: &O,
    backend: Backend,
    errs: &[Option<f64>],
    batch: usize,
    wall: Option<Throughput>,
    device: Option<Throughput>,
) -> Row {
    let (failed, median_err, max_err) = stats(errs);
    Row {
        op: O::OP.to_string(),
        method: op.method(),
        backend,
        samples: errs.len(),
        failed,
        median_err,
        max_err,
        batch,
        wall,
        device,
    }
}

/// The errors of `outs` (one per sample element) against the reference.
fn errors<O: Operator>(h: &Harness, op: &O, outs: &[Option<O::Out>]) -> Vec<Option<f64>> {
    h.pool.indexed(outs.len(), &h.pb, &|i| {
        outs[i].as_ref().and_then(|o| op.error(i, o))
    })
}

/// The row of the CPU code `f` (its results as `O::Out` through `wide`): errors on `err`, wall
/// time of passes over `thr` into an output allocated before timing.
fn cpu_row<O: Operator, X: Sync, Y: Send>(
    h: &Harness,
    op: &O,
    backend: Backend,
    (err, thr): (&[X], &[X]),
    f: &(impl Fn(&X) -> Option<Y> + Sync),
    wide: impl Fn(Y) -> O::Out,
) -> Row {
    let outs: Vec<Option<O::Out>> = h
        .pool
        .map(err, f)
        .into_iter()
        .map(|o| o.map(&wide))
        .collect();
    let errs = errors(h, op, &outs);
    let mut out: Vec<Option<Y>> = (0..thr.len()).map(|_| None).collect();
    let t = time_runs(h.cfg.runs, || h.pool.map_into(thr, &mut out, f));
    row(
        op,
        backend,
        &errs,
        thr.len(),
        Throughput::of(thr.len(), &t),
        None,
    )
}

/// Measures `op` on each of its backends: errors of the sample, throughput of the batch.
pub fn measure<O: Operator>(h: &mut Harness, s: &Sample<'_, O::In64, O::In32>, op: &O) {
    h.pb.set_message(format!("{} {}", O::OP, op.method()));
    let mut rows = Vec::new();
    for &backend in op.backends() {
        let r = match backend {
            Backend::CpuF64 => Some(cpu_row(
                h,
                op,
                backend,
                (s.err64, s.thr64),
                &|x| op.cpu64(x),
                |y| y,
            )),
            Backend::CpuF32 | Backend::Plain => Some(cpu_row(
                h,
                op,
                backend,
                (s.err32, s.thr32),
                &|x| op.cpu32(x),
                Widen::widen,
            )),
            Backend::CpuBulk => bulk_row(h, s, op),
            Backend::Gpu => h.gpu.as_ref().and_then(|ctx| gpu_row(h, ctx, s, op)),
        };
        rows.extend(r);
        h.pb.inc(1);
    }
    h.rows.extend(rows);
}

/// The row of the library's bulk CPU path of `op` (`None` where it has none).
fn bulk_row<O: Operator>(h: &Harness, s: &Sample<'_, O::In64, O::In32>, op: &O) -> Option<Row> {
    let fresh = |n: usize| -> Vec<Option<O::Out32>> { (0..n).map(|_| None).collect() };
    let (err_in, thr_in) = (op.split(s.err32), op.split(s.thr32));
    let mut outs = fresh(s.err32.len());
    if !op.bulk(&h.bulk, &err_in, &mut outs) {
        return None;
    }
    let outs: Vec<Option<O::Out>> = outs.into_iter().map(|o| o.map(Widen::widen)).collect();
    let errs = errors(h, op, &outs);
    let mut out = fresh(s.thr32.len());
    let t = time_runs(h.cfg.runs, || {
        op.bulk(&h.bulk, &thr_in, &mut out);
    });
    let batch = s.thr32.len();
    Some(row(
        op,
        Backend::CpuBulk,
        &errs,
        batch,
        Throughput::of(batch, &t),
        None,
    ))
}

/// The device row of `op` (`None` where it has no kernel).
fn gpu_row<O: Operator>(
    h: &Harness,
    ctx: &Context,
    s: &Sample<'_, O::In64, O::In32>,
    op: &O,
) -> Option<Row> {
    let (n, batch) = (s.err32.len(), s.thr32.len());
    let err_in = op.split(s.err32);
    let call = |r: Range<usize>| -> Option<asg::Result<Vec<O::Out>>> {
        op.gpu(ctx, &err_in, r)
            .map(|res| res.map(|t| t.value.into_iter().map(Widen::widen).collect()))
    };
    let outs: Vec<Option<O::Out>> = match call(0..n)? {
        Ok(v) => v.into_iter().map(Some).collect(),
        // A batch with an element out of the device's domain fails as a whole: find the
        // elements one by one.
        Err(_) => (0..n)
            .map(|i| {
                call(i..i + 1)
                    .and_then(|r| r.ok())
                    .and_then(|mut v| v.pop())
            })
            .collect(),
    };
    let errs = errors(h, op, &outs);
    let thr_in = op.split(s.thr32);
    let times = GpuTimes::measure(h.cfg.runs, || {
        op.gpu(ctx, &thr_in, 0..batch)
            .expect("the kernel ran on the sample")
    });
    let (wall, device) = match times {
        Ok(t) => (
            Throughput::of(batch, &t.wall),
            Throughput::of(batch, &t.device),
        ),
        Err(e) => {
            h.pb.println(format!(
                "{} {}: device batch failed: {e}",
                O::OP,
                op.method()
            ));
            (None, None)
        }
    };
    Some(row(op, Backend::Gpu, &errs, batch, wall, device))
}

//! Dispatch: a validated [`Request`] → its [`Answer`], on the CPU ([`compute`], one request at a
//! time, in the request's precision) or on the GPU ([`gpu_batch`]: the requests of one
//! [`BatchKey`] in one bulk call of [`crate::gpu::Context`], f32).

use crate::error::Error;
use crate::math::inner::InnerSgMethod;
use crate::math::integral::{integral, IntegralMethod};
use crate::math::ndf::NdfModel;
use crate::math::product::{product, ProductMethod};
use crate::math::warp::{warp, WarpMethod};
use crate::math::{convolve::convolve, inner, Real};

use super::answer::{Answer, Lobe};
use super::request::{Ndf, Request};

/// Answers one request with the library's math in precision `T` (the CPU backend).
pub fn compute<T: Real>(r: &Request<T>) -> Result<Answer, String> {
    let fail = |e: Error| format!("op \"{}\": {e}", r.op());
    Ok(match r {
        Request::Eval { asg, v } => Answer::value(asg.eval(*v)),
        Request::Integral { asg, method } => Answer::value(integral(asg, *method).map_err(fail)?),
        Request::Product { a, b, method } => Answer::asg(&product(a, b, *method)),
        Request::Convolve { asg, sg } => Answer::asg(&convolve(asg, sg).map_err(fail)?),
        Request::InnerSg { asg, sg, method } => {
            Answer::value(inner::inner_asg_sg_with(asg, sg, *method).map_err(fail)?)
        }
        Request::InnerAsg {
            a,
            b,
            method,
            integral_method,
        } => Answer::value(inner::inner_asg_asg(a, b, *method, *integral_method).map_err(fail)?),
        Request::Ndf(Ndf { model, frame }) => {
            let lobes = model.lobes(frame).map_err(fail)?;
            match (model, lobes.as_slice()) {
                // A sum of lobes is a list, even where it has one lobe.
                (NdfModel::Ggx { .. }, _) => Answer::Asgs(lobes.iter().map(Lobe::from).collect()),
                (_, [g]) => Answer::asg(g),
                (_, gs) => {
                    return Err(format!(
                        "internal error: model \"{}\" gave {} lobes, not 1",
                        model.name(),
                        gs.len()
                    ))
                }
            }
        }
        Request::Warp { ndf, o, method } => Answer::asg(&warp(ndf, *o, *method).map_err(fail)?),
        #[cfg(feature = "render")]
        Request::Shade(s) => Answer::rgb(s.compute().map_err(fail)?),
    })
}

/// What one GPU batch holds: requests of one op with the same methods (each method is a
/// different kernel or specialisation), or of an op the GPU has no kernel for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BatchKey {
    /// `eval`.
    Eval,
    /// `integral` with this method.
    Integral(IntegralMethod),
    /// `product` with this method.
    Product(ProductMethod),
    /// `convolve`.
    Convolve,
    /// `inner` of an ASG and an SG with this method.
    InnerSg(InnerSgMethod),
    /// `inner` of two ASGs with these product and integral methods.
    InnerAsg(ProductMethod, IntegralMethod),
    /// `ndf` of this one-lobe model (one pipeline per model).
    Ndf(&'static str),
    /// `warp` with this method.
    Warp(WarpMethod),
    /// `shade` with this method (those with a GPU kernel run
    /// [`crate::render::point_gpu::ShadePoints`]; the others are refused, naming them).
    #[cfg(feature = "render")]
    Shade(crate::render::method::ShadingMethod),
    /// An op (by name) without a GPU kernel: answered with an error that says so, no device
    /// needed. (The GGX `ndf`: its fit is 1-4 lobes per element.)
    NoKernel(&'static str),
}

impl BatchKey {
    /// The GPU batch request `r` belongs to.
    pub fn of<T: crate::math::Real>(r: &Request<T>) -> Self {
        match r {
            Request::Eval { .. } => BatchKey::Eval,
            Request::Integral { method, .. } => BatchKey::Integral(*method),
            Request::Product { method, .. } => BatchKey::Product(*method),
            Request::Convolve { .. } => BatchKey::Convolve,
            Request::InnerSg { method, .. } => BatchKey::InnerSg(*method),
            Request::InnerAsg {
                method,
                integral_method,
                ..
            } => BatchKey::InnerAsg(*method, *integral_method),
            Request::Ndf(Ndf {
                model: NdfModel::Ggx { .. },
                ..
            }) => BatchKey::NoKernel(r.op()),
            Request::Ndf(Ndf { model, .. }) => BatchKey::Ndf(model.name()),
            Request::Warp { method, .. } => BatchKey::Warp(*method),
            #[cfg(feature = "render")]
            Request::Shade(s) => BatchKey::Shade(s.method),
        }
    }

    /// The error every request of a batch without a GPU kernel gets (an op, or a method of
    /// `shade`, the GPU does not have), `None` where [`gpu_batch`] answers it.
    #[cfg(feature = "gpu")]
    pub fn refusal(self) -> Option<String> {
        match self {
            BatchKey::NoKernel(op) => Some(no_gpu_kernel(op)),
            #[cfg(feature = "render")]
            BatchKey::Shade(m) => crate::render::point_gpu::ShadePoints::of(m)
                .err()
                .map(|e| format!("op \"shade\": {e}; use --backend cpu for it")),
            _ => None,
        }
    }
}

/// The error of every request of an op without a GPU kernel.
pub fn no_gpu_kernel(op: &str) -> String {
    format!("the GPU backend has no GPU kernel for op {op}; use --backend cpu for \"op\":\"{op}\"")
}

/// Answers a batch of requests with the same [`BatchKey`] on the GPU, one result per request, in
/// order, with one bulk call of [`crate::gpu::Context`] (which chunks where the device needs it).
///
/// A blocking call fails the whole batch with [`Error::OutOfDomain`] when some element has no
/// finite value (where the CPU twin errs too); the batch is then split in halves and retried
/// (`bisect`), so only the requests without a finite answer get that error.
#[cfg(feature = "gpu")]
pub fn gpu_batch(
    ctx: &crate::gpu::Context,
    key: BatchKey,
    jobs: &[&Request<f32>],
) -> Vec<Result<Answer, String>> {
    use crate::gpu::ops::InnerAsgSg;
    use crate::math::{Asg, Frame, Sg, Vec3};
    let value = |v: f32| Answer::value(v);
    let lobe = |g: Asg<f32>| Answer::asg(&g);
    // The inputs a request of the batch carries (every job has the batch's op).
    macro_rules! pick {
        ($request:pat => $inputs:expr) => {
            |r: &Request<f32>| match r {
                $request => Some($inputs),
                _ => None,
            }
        };
    }
    let b = Batch { jobs, key };
    // Each arm picks the batch's inputs once, then answers sub-ranges of them.
    match key {
        BatchKey::Eval => b.run(
            value,
            pick!(Request::Eval { asg, v } => (*asg, *v)),
            |a: &[Asg<f32>], v: &[Vec3<f32>]| ctx.eval(a, v),
        ),
        BatchKey::Integral(m) => b.run(
            value,
            pick!(Request::Integral { asg, .. } => (*asg, ())),
            |a: &[Asg<f32>], _: &[()]| ctx.integral(a, m),
        ),
        BatchKey::Product(m) => b.run(
            lobe,
            pick!(Request::Product { a, b, .. } => (*a, *b)),
            |a: &[Asg<f32>], b: &[Asg<f32>]| ctx.product(a, b, m),
        ),
        BatchKey::Convolve => b.run(
            lobe,
            pick!(Request::Convolve { asg, sg } => (*asg, *sg)),
            |a: &[Asg<f32>], s: &[Sg<f32>]| ctx.convolve(a, s),
        ),
        BatchKey::InnerSg(method) => b.run(
            value,
            pick!(Request::InnerSg { asg, sg, .. } => (*asg, *sg)),
            |a: &[Asg<f32>], s: &[Sg<f32>]| ctx.run(&InnerAsgSg { method }, (a, s)),
        ),
        BatchKey::InnerAsg(p, i) => b.run(
            value,
            pick!(Request::InnerAsg { a, b, .. } => (*a, *b)),
            |a: &[Asg<f32>], b: &[Asg<f32>]| ctx.inner_asg_asg(a, b, p, i),
        ),
        BatchKey::Ndf(_) => b.run(
            lobe,
            pick!(Request::Ndf(Ndf { model, frame }) => (*frame, *model)),
            |f: &[Frame<f32>], m: &[NdfModel<f32>]| ctx.ndf(f, m),
        ),
        BatchKey::Warp(m) => b.run(
            lobe,
            pick!(Request::Warp { ndf, o, .. } => (*ndf, *o)),
            |n: &[Asg<f32>], o: &[Vec3<f32>]| ctx.warp(n, o, m),
        ),
        #[cfg(feature = "render")]
        BatchKey::Shade(m) => match crate::render::point_gpu::ShadePoints::of(m) {
            Ok(op) => shade_batch(ctx, op, jobs),
            Err(_) => refused(key, jobs),
        },
        BatchKey::NoKernel(_) => refused(key, jobs),
    }
}

/// Every request of a batch without a kernel, answered with [`BatchKey::refusal`].
#[cfg(feature = "gpu")]
fn refused(key: BatchKey, jobs: &[&Request<f32>]) -> Vec<Result<Answer, String>> {
    let why = key
        .refusal()
        .unwrap_or_else(|| format!("internal error: {key:?} has a GPU kernel"));
    jobs.iter().map(|_| Err(why.clone())).collect()
}

/// A batch of `shade` requests on [`crate::render::point_gpu::ShadePoints`]: each request is
/// checked first as the CPU checks it ([`crate::render::point_gpu::ShadePoints::check`], the
/// CPU's error text), the valid ones shaded in one bulk call ([`bisect`] on a point without a
/// finite value).
#[cfg(all(feature = "gpu", feature = "render"))]
fn shade_batch(
    ctx: &crate::gpu::Context,
    op: crate::render::point_gpu::ShadePoints,
    jobs: &[&Request<f32>],
) -> Vec<Result<Answer, String>> {
    let fail = |e: Error| format!("op \"shade\": {e}");
    let checked: Vec<Result<_, String>> = jobs
        .iter()
        .map(|r| match r {
            Request::Shade(s) => {
                let q = s.query();
                op.check(&q).map(|()| q).map_err(fail)
            }
            _ => Err(format!(
                "internal error: a GPU batch of shade holds op {}",
                r.op()
            )),
        })
        .collect();
    let valid: Vec<_> = checked
        .iter()
        .filter_map(|c| c.as_ref().ok().copied())
        .collect();
    let rgb = |c: [f32; 3]| Answer::rgb(c.map(f64::from));
    let mut shaded = bisect("shade", valid.len(), rgb, &|r| ctx.run(&op, &valid[r])).into_iter();
    checked
        .into_iter()
        .map(|c| match c {
            Ok(_) => shaded.next().unwrap_or_else(|| {
                Err("internal error: the GPU batch returned no answer for this request".into())
            }),
            Err(e) => Err(e),
        })
        .collect()
}

/// One GPU batch: requests of one [`BatchKey`].
#[cfg(feature = "gpu")]
struct Batch<'a, 'r> {
    /// The requests, in order.
    jobs: &'a [&'r Request<f32>],
    /// Their op and methods.
    key: BatchKey,
}

#[cfg(feature = "gpu")]
impl Batch<'_, '_> {
    /// Answers the batch: the inputs `pick` takes from each request (all of them, or the batch
    /// is malformed), answered by [`bisect`] over `call`, each result through `answer`.
    fn run<A: Copy, B: Copy, R>(
        &self,
        answer: impl Fn(R) -> Answer + Copy,
        pick: impl Fn(&Request<f32>) -> Option<(A, B)>,
        call: impl Fn(&[A], &[B]) -> crate::Result<Vec<R>>,
    ) -> Vec<Result<Answer, String>> {
        let (jobs, key) = (self.jobs, self.key);
        let op = jobs.first().map_or("?", |r| r.op());
        let Some((a, b)): Option<(Vec<A>, Vec<B>)> = jobs.iter().map(|r| pick(r)).collect() else {
            let why = format!("internal error: a GPU batch of {key:?} holds another op");
            return jobs.iter().map(|_| Err(why.clone())).collect();
        };
        bisect(op, jobs.len(), answer, &|r| call(&a[r.clone()], &b[r]))
    }
}

/// Answers elements `0..n` with `call` on the whole range; where it fails with
/// [`Error::OutOfDomain`] (some element without a finite value), answers each half on its own,
/// down to single requests, so the error lands only on the requests it is about (a batch with `k`
/// such requests costs about `2 k log2 n` extra calls). Other errors fail the range they hit.
#[cfg(feature = "gpu")]
fn bisect<R>(
    op: &str,
    n: usize,
    answer: impl Fn(R) -> Answer + Copy,
    call: &dyn Fn(std::ops::Range<usize>) -> crate::Result<Vec<R>>,
) -> Vec<Result<Answer, String>> {
    fn go<R>(
        op: &str,
        range: std::ops::Range<usize>,
        answer: impl Fn(R) -> Answer + Copy,
        call: &dyn Fn(std::ops::Range<usize>) -> crate::Result<Vec<R>>,
        out: &mut Vec<Result<Answer, String>>,
    ) {
        let len = range.len();
        match call(range.clone()) {
            Ok(values) if values.len() == len => {
                out.extend(values.into_iter().map(|v| Ok(answer(v))))
            }
            Ok(values) => out.extend(range.map(|_| {
                Err(format!(
                    "op \"{op}\": the GPU batch returned {} answers for {len} requests",
                    values.len()
                ))
            })),
            Err(Error::OutOfDomain { .. }) if len > 1 => {
                let mid = range.start + len / 2;
                go(op, range.start..mid, answer, call, out);
                go(op, mid..range.end, answer, call, out);
            }
            Err(e @ Error::OutOfDomain { .. }) => {
                out.push(Err(format!("op \"{op}\" on the GPU: {e}")))
            }
            Err(e) => out.extend(range.map(|_| {
                Err(format!(
                    "op \"{op}\": the GPU batch of {len} request(s) failed: {e}"
                ))
            })),
        }
    }
    let mut out = Vec::with_capacity(n);
    if n > 0 {
        go(op, 0..n, answer, call, &mut out);
    }
    out
}

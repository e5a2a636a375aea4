//! The operators of `asg bench`, each described once as an [`Operator`] (its CPU code in both
//! precisions, its device call, its error against [`asg::reference`]) and measured by the one
//! generic [`measure`]. The error metric of each is in the module docs of `bench`.

use std::ops::Range;

use asg::bulk::{Bulk, Dirs};
use asg::gpu::Context;
use asg::math::convolve::convolve;
use asg::math::inner::{inner_asg_asg, inner_asg_sg_paper};
use asg::math::integral::{integral, IntegralMethod};
use asg::math::product::{product, ProductMethod};
use asg::math::warp::{warp, WarpMethod};
use asg::math::{Asg, Frame, Sg, Vec3};
use asg::reference::{self, Hint, Tolerance};

use super::gpu::{self, Device};
use super::harness::Harness;
use super::inputs::{
    convolve_inputs, draw, eval_inputs, inner_sg_inputs, lobe_inputs, pair_inputs, warp_inputs,
    EvalInputs, Inputs, SgSample,
};
use super::measure::{measure, rel, unzip2, Operator};
use super::peers::{
    self, arr, plain_eval, plain_inner_sg, plain_integral, PlainLobe, PlainSg, PLAIN,
};

type Pairs<A, B> = (Vec<A>, Vec<B>);

/// Runs a bulk CPU call into `out`. The bulk paths stop at the first element they reject (the
/// closed integral forms reject μ ≪ 1, which the sample holds), so where the call fails every
/// element is answered by `scalar` instead: the row's errors stay per element; its time then
/// includes that fallback.
fn bulk_into(
    out: &mut [Option<f32>],
    call: impl FnOnce(&mut [f32]) -> asg::Result<()>,
    scalar: impl Fn(usize) -> Option<f32>,
) {
    let mut values = vec![0.0f32; out.len()];
    let ok = call(&mut values).is_ok();
    for (i, (o, v)) in out.iter_mut().zip(values).enumerate() {
        *o = if ok {
            v.is_finite().then_some(v)
        } else {
            scalar(i)
        };
    }
}

/// `G(v)` of a lobe at a direction near its axis, relative to the f64 definition.
pub struct Eval<'a> {
    /// `G₆₄(v)` of each sample element.
    pub truth: &'a [f64],
}

impl Operator for Eval<'_> {
    type In64 = (Asg<f64>, Vec3<f64>);
    type In32 = (Asg<f32>, Vec3<f32>);
    type Out = f64;
    type Out32 = f32;
    type Soa = Pairs<Asg<f32>, Vec3<f32>>;
    const OP: &'static str = "eval";
    fn cpu64(&self, (a, v): &Self::In64) -> Option<f64> {
        Some(a.eval(*v))
    }
    fn cpu32(&self, (a, v): &Self::In32) -> Option<f32> {
        Some(a.eval(*v))
    }
    fn bulk(&self, b: &Bulk, (l, d): &Self::Soa, out: &mut [Option<f32>]) -> bool {
        bulk_into(
            out,
            |o| b.eval_each(l, Dirs::Vec3(d), o),
            |i| Some(l[i].eval(d[i])),
        );
        true
    }
    fn split(&self, xs: &[Self::In32]) -> Self::Soa {
        unzip2(xs)
    }
    fn gpu(&self, ctx: &Context, (l, d): &Self::Soa, r: Range<usize>) -> Option<Device<f32>> {
        Some(gpu::eval(ctx, &l[r.clone()], &d[r]))
    }
    fn error(&self, i: usize, o: &f64) -> Option<f64> {
        (self.truth[i] > 1e-300)
            .then(|| rel(*o, self.truth[i]))
            .flatten()
    }
}

/// `∫G` by one method (times `factor`: the harness's self-check injects a wrong one).
pub struct Integral<'a> {
    /// The method's name in the table.
    pub name: String,
    /// The method.
    pub method: IntegralMethod,
    /// A factor on the result (1 but for the injected check).
    pub factor: f64,
    /// The reference integral of each sample element.
    pub truth: &'a [f64],
}

impl Operator for Integral<'_> {
    type In64 = Asg<f64>;
    type In32 = Asg<f32>;
    type Out = f64;
    type Out32 = f32;
    type Soa = Vec<Asg<f32>>;
    const OP: &'static str = "integral";
    fn method(&self) -> String {
        self.name.clone()
    }
    fn cpu64(&self, a: &Asg<f64>) -> Option<f64> {
        integral(a, self.method).ok().map(|x| x * self.factor)
    }
    fn cpu32(&self, a: &Asg<f32>) -> Option<f32> {
        integral(a, self.method)
            .ok()
            .map(|x| x * self.factor as f32)
    }
    fn bulk(&self, b: &Bulk, l: &Self::Soa, out: &mut [Option<f32>]) -> bool {
        let f = self.factor as f32;
        bulk_into(
            out,
            |o| {
                b.integral(l, self.method, o)?;
                o.iter_mut().for_each(|x| *x *= f);
                Ok(())
            },
            |i| self.cpu32(&l[i]),
        );
        true
    }
    fn split(&self, xs: &[Asg<f32>]) -> Self::Soa {
        xs.to_vec()
    }
    fn gpu(&self, ctx: &Context, l: &Self::Soa, r: Range<usize>) -> Option<Device<f32>> {
        let f = self.factor as f32;
        Some(gpu::integral(ctx, &l[r], self.method).map(|mut t| {
            t.value.iter_mut().for_each(|x| *x *= f);
            t
        }))
    }
    fn error(&self, i: usize, o: &f64) -> Option<f64> {
        rel(*o, self.truth[i])
    }
}

/// The product lobe of two ASGs by one method, relative L2 against the pointwise product.
pub struct Product<'a> {
    /// The method.
    pub method: ProductMethod,
    /// The f64 sample (the factors the error integrates).
    pub e64: &'a [(Asg<f64>, Asg<f64>)],
    /// The true product's plan and norm per sample element.
    pub truth: &'a [ProductTruth],
}

impl Operator for Product<'_> {
    type In64 = (Asg<f64>, Asg<f64>);
    type In32 = (Asg<f32>, Asg<f32>);
    type Out = Asg<f64>;
    type Out32 = Asg<f32>;
    type Soa = Pairs<Asg<f32>, Asg<f32>>;
    const OP: &'static str = "product";
    fn method(&self) -> String {
        self.method.name().into()
    }
    fn cpu64(&self, (a, b): &Self::In64) -> Option<Asg<f64>> {
        Some(product(a, b, self.method))
    }
    fn cpu32(&self, (a, b): &Self::In32) -> Option<Asg<f32>> {
        Some(product(a, b, self.method))
    }
    fn split(&self, xs: &[Self::In32]) -> Self::Soa {
        unzip2(xs)
    }
    fn gpu(&self, ctx: &Context, (a, b): &Self::Soa, r: Range<usize>) -> Option<Device<Asg<f32>>> {
        Some(gpu::product(ctx, &a[r.clone()], &b[r], self.method))
    }
    fn error(&self, i: usize, o: &Asg<f64>) -> Option<f64> {
        let (a, b) = &self.e64[i];
        product_error(a, b, &self.truth[i], o)
    }
}

/// `G ⋆ H` of an ASG and an SG: the largest deviation at the axis and one width off it,
/// relative to the reference at the axis.
pub struct Convolve<'a> {
    /// `(v, (G⋆H)₆₄(v))` at the axis and one width off it.
    pub truth: &'a [[(Vec3<f64>, f64); 2]],
}

impl Operator for Convolve<'_> {
    type In64 = (Asg<f64>, Sg<f64>);
    type In32 = (Asg<f32>, Sg<f32>);
    type Out = Asg<f64>;
    type Out32 = Asg<f32>;
    type Soa = Pairs<Asg<f32>, Sg<f32>>;
    const OP: &'static str = "convolve";
    fn cpu64(&self, (a, s): &Self::In64) -> Option<Asg<f64>> {
        convolve(a, s).ok()
    }
    fn cpu32(&self, (a, s): &Self::In32) -> Option<Asg<f32>> {
        convolve(a, s).ok()
    }
    fn split(&self, xs: &[Self::In32]) -> Self::Soa {
        unzip2(xs)
    }
    fn gpu(&self, ctx: &Context, (a, s): &Self::Soa, r: Range<usize>) -> Option<Device<Asg<f32>>> {
        Some(gpu::convolve(ctx, &a[r.clone()], &s[r]))
    }
    fn error(&self, i: usize, o: &Asg<f64>) -> Option<f64> {
        let t = &self.truth[i];
        let e = t
            .iter()
            .map(|(v, r)| (o.eval(*v) - r).abs() / t[0].1)
            .fold(0.0, f64::max);
        e.is_finite().then_some(e)
    }
}

/// `⟨G, H⟩` of an ASG and an SG, relative to the reference.
pub struct InnerSg<'a> {
    /// The reference inner product per sample element.
    pub truth: &'a [f64],
}

impl Operator for InnerSg<'_> {
    type In64 = (Asg<f64>, Sg<f64>);
    type In32 = (Asg<f32>, Sg<f32>);
    type Out = f64;
    type Out32 = f32;
    type Soa = Pairs<Asg<f32>, Sg<f32>>;
    const OP: &'static str = "inner asg.sg";
    fn cpu64(&self, (a, s): &Self::In64) -> Option<f64> {
        inner_asg_sg_paper(a, s).ok()
    }
    fn cpu32(&self, (a, s): &Self::In32) -> Option<f32> {
        inner_asg_sg_paper(a, s).ok()
    }
    fn bulk(&self, b: &Bulk, (a, s): &Self::Soa, out: &mut [Option<f32>]) -> bool {
        bulk_into(
            out,
            |o| b.inner_asg_sg(a, s, o),
            |i| inner_asg_sg_paper(&a[i], &s[i]).ok(),
        );
        true
    }
    fn split(&self, xs: &[Self::In32]) -> Self::Soa {
        unzip2(xs)
    }
    fn gpu(&self, ctx: &Context, (a, s): &Self::Soa, r: Range<usize>) -> Option<Device<f32>> {
        Some(gpu::inner_asg_sg(ctx, &a[r.clone()], &s[r]))
    }
    fn error(&self, i: usize, o: &f64) -> Option<f64> {
        rel(*o, self.truth[i])
    }
}

/// `⟨G1, G2⟩` of two ASGs (a product method and the exact integral), relative to the reference.
pub struct InnerAsg<'a> {
    /// The product method.
    pub method: ProductMethod,
    /// The reference inner product per sample element.
    pub truth: &'a [f64],
}

/// The integral the ASG·ASG inner products use.
const INNER_INTEGRAL: IntegralMethod = IntegralMethod::Exact;

impl Operator for InnerAsg<'_> {
    type In64 = (Asg<f64>, Asg<f64>);
    type In32 = (Asg<f32>, Asg<f32>);
    type Out = f64;
    type Out32 = f32;
    type Soa = Pairs<Asg<f32>, Asg<f32>>;
    const OP: &'static str = "inner asg.asg";
    fn method(&self) -> String {
        format!("{}+{}", self.method.name(), INNER_INTEGRAL.name())
    }
    fn cpu64(&self, (a, b): &Self::In64) -> Option<f64> {
        inner_asg_asg(a, b, self.method, INNER_INTEGRAL).ok()
    }
    fn cpu32(&self, (a, b): &Self::In32) -> Option<f32> {
        inner_asg_asg(a, b, self.method, INNER_INTEGRAL).ok()
    }
    fn split(&self, xs: &[Self::In32]) -> Self::Soa {
        unzip2(xs)
    }
    fn gpu(&self, ctx: &Context, (a, b): &Self::Soa, r: Range<usize>) -> Option<Device<f32>> {
        Some(gpu::inner_asg_asg(
            ctx,
            &a[r.clone()],
            &b[r],
            self.method,
            INNER_INTEGRAL,
        ))
    }
    fn error(&self, i: usize, o: &f64) -> Option<f64> {
        rel(*o, self.truth[i])
    }
}

/// The warp of an NDF lobe for a view, by one method: relative L2 of the lobe against
/// `D(h(i))`.
pub struct Warp<'a> {
    /// The method.
    pub method: WarpMethod,
    /// The f64 sample (NDF lobe and view).
    pub e64: &'a [(Asg<f64>, Vec3<f64>)],
}

impl Operator for Warp<'_> {
    type In64 = (Asg<f64>, Vec3<f64>);
    type In32 = (Asg<f32>, Vec3<f32>);
    type Out = Asg<f64>;
    type Out32 = Asg<f32>;
    type Soa = Pairs<Asg<f32>, Vec3<f32>>;
    const OP: &'static str = "warp";
    fn method(&self) -> String {
        self.method.name().into()
    }
    fn cpu64(&self, (n, o): &Self::In64) -> Option<Asg<f64>> {
        warp(n, *o, self.method).ok()
    }
    fn cpu32(&self, (n, o): &Self::In32) -> Option<Asg<f32>> {
        warp(n, *o, self.method).ok()
    }
    fn split(&self, xs: &[Self::In32]) -> Self::Soa {
        unzip2(xs)
    }
    fn gpu(&self, ctx: &Context, (n, o): &Self::Soa, r: Range<usize>) -> Option<Device<Asg<f32>>> {
        Some(gpu::warp(ctx, &n[r.clone()], &o[r], self.method))
    }
    fn error(&self, i: usize, w: &Asg<f64>) -> Option<f64> {
        let (ndf, o) = &self.e64[i];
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
    }
}

// ------------------------------------------------------------------------------- the table

/// Every operator–method of the table, with the plain-loop peers beside eval, the integral and
/// the ASG·SG inner product. Seeds: `seed + k` for the k-th operator.
pub fn run_all(h: &mut Harness, seed: u64, inject: Option<f64>) {
    let pb = h.pb.clone();

    let inputs = draw(&h.cfg, seed, eval_inputs);
    let truth: Vec<f64> = inputs.err64.iter().map(|(a, v)| a.eval(*v)).collect();
    let op = Eval { truth: &truth };
    measure(h, &inputs.sample(), &op);
    eval_peer(h, &inputs, &op);

    let inputs = draw(&h.cfg, seed.wrapping_add(1), lobe_inputs);
    let truth = h.pool.indexed(inputs.err64.len(), &pb, &|i| {
        let a = &inputs.err64[i];
        reference::integral_1d(a.lambda(), a.mu()).value * a.c()
    });
    let mut methods: Vec<(String, IntegralMethod, f64)> = IntegralMethod::ALL
        .iter()
        .map(|m| (m.name().to_string(), *m, 1.0))
        .collect();
    if let Some(f) = inject {
        methods.push(("injected".into(), IntegralMethod::Exact, f));
    }
    for (name, method, factor) in methods {
        let op = Integral {
            name,
            method,
            factor,
            truth: &truth,
        };
        measure(h, &inputs.sample(), &op);
    }
    integral_peer(h, &inputs, &truth);

    let mut inputs = draw(&h.cfg, seed.wrapping_add(2), pair_inputs);
    // Half the sample: the L2 reference is the slowest of all (~50 ms an element).
    let n = inputs.err64.len().div_ceil(2);
    inputs.err64.truncate(n);
    inputs.err32.truncate(n);
    let truth = h.pool.indexed(n, &pb, &|i| {
        let (a, b) = &inputs.err64[i];
        product_truth(a, b)
    });
    for method in ProductMethod::ALL {
        let op = Product {
            method,
            e64: &inputs.err64,
            truth: &truth,
        };
        measure(h, &inputs.sample(), &op);
    }

    let inputs = draw(&h.cfg, seed.wrapping_add(3), convolve_inputs);
    // The reference at the axis and one width of the result off it along x.
    let truth = h.pool.indexed(inputs.err64.len(), &pb, &|i| {
        let (a, s) = &inputs.err64[i];
        let f = a.frame();
        let lc = a.lambda() * s.nu() / (a.lambda() + s.nu());
        let v1 = (f.z() + f.x() * (1.0 / (1.0 + lc).sqrt())).normalize();
        [f.z(), v1].map(|v| (v, reference::convolve_at(a, s, v).value))
    });
    measure(h, &inputs.sample(), &Convolve { truth: &truth });

    let inputs = draw(&h.cfg, seed.wrapping_add(4), inner_sg_inputs);
    let truth = h.pool.indexed(inputs.err64.len(), &pb, &|i| {
        let (a, s) = &inputs.err64[i];
        reference::inner_asg_sg(a, s).value
    });
    let op = InnerSg { truth: &truth };
    measure(h, &inputs.sample(), &op);
    inner_sg_peer(h, &inputs, &op);

    let inputs = draw(&h.cfg, seed.wrapping_add(5), pair_inputs);
    let truth = h.pool.indexed(inputs.err64.len(), &pb, &|i| {
        let (a, b) = &inputs.err64[i];
        reference::inner_asg_asg(a, b).value
    });
    for method in ProductMethod::ALL {
        measure(
            h,
            &inputs.sample(),
            &InnerAsg {
                method,
                truth: &truth,
            },
        );
    }

    let inputs: Inputs<_, _> = draw(&h.cfg, seed.wrapping_add(6), warp_inputs);
    for method in WarpMethod::ALL {
        measure(
            h,
            &inputs.sample(),
            &Warp {
                method,
                e64: &inputs.err64,
            },
        );
    }
}

// ------------------------------------------------------------------------------- product truth

/// The ground truth of a product: the integration plan of the true pointwise product `a·b`
/// (the sharper factor's frame; both factors' hints and the product's peak, found by
/// [`reference::find_peak`]) and `∫(a·b)²` on it.
pub struct ProductTruth {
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

// ------------------------------------------------------------------------------- plain-loop peers
// (here, not in peers.rs, so that peers.rs knows no operator of this file)

/// The eval peer on the table's sample.
fn eval_peer(h: &mut Harness, inputs: &EvalInputs, of: &Eval<'_>) {
    peers::peer(
        h,
        inputs,
        of,
        |(a, v)| (PlainLobe::of(a), arr(*v)),
        &|(l, v)| Some(plain_eval(l, *v)),
    );
}

/// The integral peer (its error against the same reference as every integral row).
fn integral_peer(h: &mut Harness, inputs: &Inputs<Asg<f64>, Asg<f32>>, truth: &[f64]) {
    let of = Integral {
        name: PLAIN.into(),
        method: IntegralMethod::Simple,
        factor: 1.0,
        truth,
    };
    peers::peer(h, inputs, &of, PlainLobe::of, &|l| Some(plain_integral(l)));
}

/// The ASG·SG inner product peer.
fn inner_sg_peer(h: &mut Harness, inputs: &SgSample, of: &InnerSg<'_>) {
    let conv = |(a, s): &(Asg<f32>, Sg<f32>)| {
        let sg = PlainSg {
            p: arr(s.axis()),
            nu: s.nu(),
            c: s.c(),
        };
        (PlainLobe::of(a), sg)
    };
    peers::peer(h, inputs, of, conv, &|(l, s)| Some(plain_inner_sg(l, s)));
}

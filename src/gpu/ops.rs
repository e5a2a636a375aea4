//! The bulk operators on the device, each described once as an [`Op`] (the twins of the CPU
//! operators in [`crate::math`]), with a one-line blocking shorthand on [`Context`]:
//!
//! | operator | shorthand | kernel | element `i` | CPU twin |
//! |---|---|---|---|---|
//! | [`Eval`] | [`Context::eval`] | `glsl/eval.comp` | `lobes[i](dirs[i])` | [`crate::math::lobe::asg_eval`] |
//! | [`Integral`] | [`Context::integral`] | `glsl/integral.comp` | `∫ lobes[i]` | [`crate::math::integral::integral`] |
//! | [`Product`] | [`Context::product`] | `glsl/product.comp` | `a[i] · b[i]` as one ASG | [`crate::math::product::product`] |
//! | [`Convolve`] | [`Context::convolve`] | `glsl/convolve.comp` | `asgs[i] ⋆ sgs[i]` | [`crate::math::convolve::convolve`] |
//! | [`InnerAsgSg`] | [`Context::inner_asg_sg`] | `glsl/inner_sg.comp` | `⟨asgs[i], sgs[i]⟩` | [`crate::math::inner::inner_asg_sg_with`] |
//! | [`InnerAsgAsg`] | [`Context::inner_asg_asg`] | `glsl/inner_asg.comp` | `⟨a[i], b[i]⟩` | [`crate::math::inner::inner_asg_asg`] |
//! | [`Warp`] | [`Context::warp`] | `glsl/warp.comp` | `ndfs[i]` warped for the view `views[i]` | [`crate::math::warp::warp`] |
//! | [`Ndf`] | [`Context::ndf`] | `glsl/ndf.comp` | the one lobe of `models[i]` around `frames[i]` | [`crate::math::ndf::ashikhmin_shirley`], [`crate::math::ndf::beckmann`] |
//!
//! Every other form is generic (see [`super::op`]): `ctx.run_timed(&Integral { method }, lobes)`
//! for the device and wall time, `ctx.bindings(&Integral { method }, &[lobes, values])` and
//! `ctx.record(cmd, &bindings, base, count)` to record into a command buffer the host owns.
//! Methods and models are specialization constants (constant 1, and 2 for [`InnerAsgAsg`]), so
//! each is its own pipeline. Bindings: the inputs in the order of the operator's fields in
//! [`Op::Input`], then the output; layouts [`GpuAsg`] (48 bytes), [`GpuSg`] (32), [`GpuDir`]
//! (16), [`GpuNdf`] (48) or `f32`. [`Eval`] reads its inputs as uniform texel buffers: a
//! host's buffers for them need `UNIFORM_TEXEL_BUFFER` usage and texel-aligned offsets (see
//! [`Eval`], [`Context::bindings`]).
//!
//! The shading application's per-point operator (`asg eval`'s `shade` on the GPU) is an [`Op`]
//! on the same path too, `render::point_gpu::ShadePoints` (feature `render`): it lives with the
//! shading, whose materials and lights it packs, as this layer does not depend on `render`.
//!
//! **Non-finite results.** Where the CPU twin returns [`Error::OutOfDomain`] (an integral method
//! with no finite value, e.g. the closed forms at μ = 0; a value beyond f32; a convolution without
//! a finite scale) the kernel writes NaN, and the blocking forms return that
//! [`Error::OutOfDomain`] for the whole batch, naming the first such element. A lobe that fails
//! validation ([`GpuAsg::to_asg`]; the CPU twins never produce one) is a device bug and returns
//! [`Error::Batch`]. So a blocking call never hands out a NaN or Inf. The `record` form writes
//! the raw values, NaN marks included: a host reading them itself must check.

use super::context::Context;
use super::kernel::KernelSpec;
use super::layout::{packed, GpuAsg, GpuDir, GpuNdf, GpuSg};
use super::op::{
    check_elementwise, finite_values, lobes_from_device, nan_lobe, one, two, Op, Sources,
};
use super::shaders;
use crate::error::{Error, Result};
use crate::math::frame::unit;
use crate::math::inner::InnerSgMethod;
use crate::math::integral::{IntegralMethod, K3};
use crate::math::ndf::NdfModel;
use crate::math::product::ProductMethod;
use crate::math::warp::WarpMethod;
use crate::math::{Asg, Frame, Sg, Vec3};

const ASG: u32 = core::mem::size_of::<GpuAsg>() as u32;
const SG: u32 = core::mem::size_of::<GpuSg>() as u32;
const F32: u32 = core::mem::size_of::<f32>() as u32;
const DIR: u32 = core::mem::size_of::<GpuDir>() as u32;
const NDF: u32 = core::mem::size_of::<GpuNdf>() as u32;

/// Elements per invocation of `glsl/eval.comp` (its `EVAL_PER_INVOCATION`).
const EVAL_PER_INVOCATION: u32 = 8;

/// `values[i] = asg_eval(lobes[i], dirs[i])`: bindings 0 = [`GpuAsg`] lobes, 1 = [`GpuDir`]
/// directions, 2 = `f32` values. Input `(lobes, dirs)`.
///
/// The kernel reads the lobes and directions as uniform texel buffers of
/// [`super::TEXEL_FORMAT`] ([`KernelSpec::texels`]: three texels per lobe, one per direction;
/// on lavapipe a texel fetch is not the per-lane loop a storage-buffer load is), eight elements
/// per invocation. So buffers a host binds itself ([`Context::bindings`]) for bindings 0 and 1
/// need `UNIFORM_TEXEL_BUFFER | STORAGE_BUFFER` usage (as every [`super::Buffer`] constructor
/// gives) and offsets that are multiples of `minTexelBufferOffsetAlignment` as well as
/// `minStorageBufferOffsetAlignment`; a misaligned offset or a size of more than
/// `maxTexelBufferElements` texels is [`Error::Batch`] naming the binding.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Eval;

impl Op for Eval {
    type Input<'a> = (&'a [Asg<f32>], &'a [Vec3<f32>]);
    type Output = f32;
    type Raw = f32;
    const KERNEL: KernelSpec = KernelSpec::new("eval", shaders::EVAL, &[ASG, DIR, F32])
        .with_texels(&[0, 1])
        .with_per_invocation(EVAL_PER_INVOCATION);
    fn sources<'a>(&self, (lobes, dirs): Self::Input<'a>) -> Sources<'a> {
        two::<_, GpuAsg, _, GpuDir>(Self::KERNEL.name, ["lobes", "directions"], lobes, dirs)
    }
    fn outputs(&self, _: Self::Input<'_>, raw: Vec<f32>) -> Result<Vec<f32>> {
        Ok(raw)
    }
}

/// `values[i] = ∫ lobes[i]` by `method` (the zero lobe integrates to 0): bindings 0 =
/// [`GpuAsg`] lobes, 1 = `f32` values; constant 1 = method. Input `lobes`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Integral {
    /// The integral's method.
    pub method: IntegralMethod,
}

impl Op for Integral {
    type Input<'a> = &'a [Asg<f32>];
    type Output = f32;
    type Raw = f32;
    const KERNEL: KernelSpec = KernelSpec::new("integral", shaders::INTEGRAL, &[ASG, F32]);
    fn constants(&self) -> Vec<u32> {
        vec![integral_constant(self.method)]
    }
    fn sources<'a>(&self, lobes: Self::Input<'a>) -> Sources<'a> {
        one::<_, GpuAsg>(Self::KERNEL.name, "lobes", lobes)
    }
    fn outputs(&self, _: Self::Input<'_>, raw: Vec<f32>) -> Result<Vec<f32>> {
        finite_values(self.method.name(), raw)
    }
}

/// `out[i] = a[i] · b[i]` approximated by one ASG, by `method` (disjoint / antipodal pairs give
/// the zero lobe): bindings 0, 1 = [`GpuAsg`] factors, 2 = [`GpuAsg`] products; constant 1 =
/// method. Input `(a, b)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Product {
    /// The product's method.
    pub method: ProductMethod,
}

impl Op for Product {
    type Input<'a> = (&'a [Asg<f32>], &'a [Asg<f32>]);
    type Output = Asg<f32>;
    type Raw = GpuAsg;
    const KERNEL: KernelSpec = KernelSpec::new("product", shaders::PRODUCT, &[ASG, ASG, ASG]);
    fn constants(&self) -> Vec<u32> {
        vec![product_constant(self.method)]
    }
    fn sources<'a>(&self, (a, b): Self::Input<'a>) -> Sources<'a> {
        two::<_, GpuAsg, _, GpuAsg>(Self::KERNEL.name, ["lobes a", "lobes b"], a, b)
    }
    fn outputs(&self, _: Self::Input<'_>, raw: Vec<GpuAsg>) -> Result<Vec<Asg<f32>>> {
        lobes_from_device(Self::KERNEL.name, raw)
    }
}

/// `out[i] = asgs[i] ⋆ sgs[i]` approximated by one ASG: bindings 0 = [`GpuAsg`], 1 =
/// [`GpuSg`], 2 = [`GpuAsg`] results (a NaN `log c` marks an element without a finite scale).
/// Input `(asgs, sgs)`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Convolve;

impl Op for Convolve {
    type Input<'a> = (&'a [Asg<f32>], &'a [Sg<f32>]);
    type Output = Asg<f32>;
    type Raw = GpuAsg;
    const KERNEL: KernelSpec = KernelSpec::new("convolve", shaders::CONVOLVE, &[ASG, SG, ASG]);
    fn sources<'a>(&self, (asgs, sgs): Self::Input<'a>) -> Sources<'a> {
        two::<_, GpuAsg, _, GpuSg>(Self::KERNEL.name, ["ASGs", "SGs"], asgs, sgs)
    }
    fn outputs(&self, (asgs, sgs): Self::Input<'_>, raw: Vec<GpuAsg>) -> Result<Vec<Asg<f32>>> {
        if let Some(i) = nan_lobe(&raw) {
            return Err(Error::OutOfDomain {
                method: "convolve",
                why: format!(
                    "element {i}: (lambda+nu)(mu+nu) = 0 has no finite scale (lambda={}, mu={}, \
                     nu={})",
                    asgs[i].lambda(),
                    asgs[i].mu(),
                    sgs[i].nu()
                ),
            });
        }
        lobes_from_device(Self::KERNEL.name, raw)
    }
}

/// `values[i] = ⟨asgs[i], sgs[i]⟩` by `method`: bindings 0 = [`GpuAsg`], 1 = [`GpuSg`], 2 =
/// `f32` values (`glsl/inner_sg.comp`); constant 1 = the method (default
/// [`InnerSgMethod::Laplace`], as [`crate::math::inner::inner_asg_sg`]). Input `(asgs, sgs)`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct InnerAsgSg {
    /// The method.
    pub method: InnerSgMethod,
}

/// The value of `glsl/inner_sg.comp`'s method constant.
pub(crate) fn inner_sg_constant(method: InnerSgMethod) -> u32 {
    match method {
        InnerSgMethod::Paper => 0,
        InnerSgMethod::Laplace => 1,
    }
}

impl Op for InnerAsgSg {
    type Input<'a> = (&'a [Asg<f32>], &'a [Sg<f32>]);
    type Output = f32;
    type Raw = f32;
    const KERNEL: KernelSpec = KernelSpec::new("inner_asg_sg", shaders::INNER_SG, &[ASG, SG, F32]);
    fn constants(&self) -> Vec<u32> {
        vec![inner_sg_constant(self.method)]
    }
    fn sources<'a>(&self, (asgs, sgs): Self::Input<'a>) -> Sources<'a> {
        two::<_, GpuAsg, _, GpuSg>(Self::KERNEL.name, ["ASGs", "SGs"], asgs, sgs)
    }
    fn outputs(&self, _: Self::Input<'_>, raw: Vec<f32>) -> Result<Vec<f32>> {
        finite_values("inner/asg-sg", raw)
    }
}

/// `values[i] = ⟨a[i], b[i]⟩ ≈ ∫ product(a[i], b[i])`: bindings 0, 1 = [`GpuAsg`], 2 = `f32`
/// values (`glsl/inner_asg.comp`); constant 1 = product method, 2 = integral method. Input
/// `(a, b)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InnerAsgAsg {
    /// The product's method.
    pub product: ProductMethod,
    /// The integral's method.
    pub integral: IntegralMethod,
}

impl Op for InnerAsgAsg {
    type Input<'a> = (&'a [Asg<f32>], &'a [Asg<f32>]);
    type Output = f32;
    type Raw = f32;
    const KERNEL: KernelSpec =
        KernelSpec::new("inner_asg_asg", shaders::INNER_ASG, &[ASG, ASG, F32]);
    fn constants(&self) -> Vec<u32> {
        vec![
            product_constant(self.product),
            integral_constant(self.integral),
        ]
    }
    fn sources<'a>(&self, (a, b): Self::Input<'a>) -> Sources<'a> {
        two::<_, GpuAsg, _, GpuAsg>(Self::KERNEL.name, ["lobes a", "lobes b"], a, b)
    }
    fn outputs(&self, _: Self::Input<'_>, raw: Vec<f32>) -> Result<Vec<f32>> {
        finite_values(self.integral.name(), raw)
    }
}

/// Every NDF lobe `ndfs[i]` (half-vector space) warped to incident-light space for the unit
/// view `views[i]`, by `method` (supplemental Eq. 9–11, amplitude unchanged, no Jacobian;
/// back-facing views and zero lobes give the zero lobe): bindings 0 = [`GpuAsg`] NDF lobes, 1 =
/// [`GpuDir`] views (unit vectors: the kernel does not check them), 2 = [`GpuAsg`] warped
/// lobes; constant 1 = method. Input `(ndfs, views)`; the blocking forms check and normalise
/// the views as the CPU twin does ([`Error::InvalidInput`] naming the element).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Warp {
    /// The warp's method.
    pub method: WarpMethod,
}

impl Op for Warp {
    type Input<'a> = (&'a [Asg<f32>], &'a [Vec3<f32>]);
    type Output = Asg<f32>;
    type Raw = GpuAsg;
    const KERNEL: KernelSpec = KernelSpec::new("warp", shaders::WARP, &[ASG, DIR, ASG]);
    fn constants(&self) -> Vec<u32> {
        vec![warp_constant(self.method)]
    }
    fn sources<'a>(&self, (ndfs, views): Self::Input<'a>) -> Sources<'a> {
        check_elementwise(
            Self::KERNEL.name,
            &["NDF lobes", "views"],
            &[ndfs.len(), views.len()],
        )?;
        let views = views
            .iter()
            .enumerate()
            .map(|(i, &o)| {
                unit("view direction o", o)
                    .map(|v| GpuDir::from(&v))
                    .map_err(|e| at_element(i, e))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(vec![Box::new(packed::<_, GpuAsg>(ndfs)), Box::new(views)])
    }
    fn outputs(&self, _: Self::Input<'_>, raw: Vec<GpuAsg>) -> Result<Vec<Asg<f32>>> {
        lobes_from_device(Self::KERNEL.name, raw)
    }
}

/// The one ASG lobe of `models[i]` around the tangent frame `frames[i] = [t, b, n]`, every
/// model of the batch of one [`NdfKind`] (each is its own pipeline): bindings 0 = [`GpuNdf`]
/// requests (validated parameters and orthonormal frames: the kernel checks neither), 1 =
/// [`GpuAsg`] lobes (a NaN `log c` marks a bandwidth beyond f32); constant 1 = model. Input
/// `(frames, models)`. GGX has no device kernel (its fit has 1–4 lobes per element).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Ndf {
    /// The model of every element.
    pub kind: NdfKind,
}

impl Op for Ndf {
    type Input<'a> = (&'a [Frame<f32>], &'a [NdfModel<f32>]);
    type Output = Asg<f32>;
    type Raw = GpuAsg;
    const KERNEL: KernelSpec = KernelSpec::new("ndf", shaders::NDF, &[NDF, ASG]);
    fn constants(&self) -> Vec<u32> {
        vec![ndf_constant(self.kind)]
    }
    fn sources<'a>(&self, (frames, models): Self::Input<'a>) -> Sources<'a> {
        check_elementwise(
            Self::KERNEL.name,
            &["frames", "models"],
            &[frames.len(), models.len()],
        )?;
        let mut requests = Vec::with_capacity(frames.len());
        for (i, (frame, model)) in frames.iter().zip(models).enumerate() {
            let k = model_kind(i, model)?;
            if k != self.kind {
                return Err(Error::Batch(format!(
                    "ndf: element {i} is model \"{}\" but element 0 is \"{}\" (one model \
                     per batch: each is its own pipeline)",
                    k.name(),
                    self.kind.name()
                )));
            }
            model.validate().map_err(|e| at_element(i, e))?;
            let (_, p, q) = NdfKind::of(model).unwrap_or((k, 0.0, 0.0));
            requests.push(GpuNdf::new(frame, p, q));
        }
        Ok(vec![Box::new(requests)])
    }
    fn outputs(&self, (_, models): Self::Input<'_>, raw: Vec<GpuAsg>) -> Result<Vec<Asg<f32>>> {
        if let Some(i) = nan_lobe(&raw) {
            return Err(Error::OutOfDomain {
                method: "ndf",
                why: format!(
                    "element {i}: a bandwidth of the {} lobe is beyond f32 ({:?})",
                    self.kind.name(),
                    models[i]
                ),
            });
        }
        lobes_from_device(Self::KERNEL.name, raw)
    }
}

/// The [`NdfKind`] of element `i`'s model, or [`Error::Batch`] for GGX (no kernel).
fn model_kind(i: usize, model: &NdfModel<f32>) -> Result<NdfKind> {
    NdfKind::of(model).map(|(k, _, _)| k).ok_or_else(|| {
        Error::Batch(format!(
            "ndf: element {i} is model \"{}\", which has no GPU kernel (its fit is 1 to 4 \
             lobes per element); use math::ndf::ggx on the CPU",
            model.name()
        ))
    })
}

/// An input error of element `i`, naming it.
pub(crate) fn at_element(i: usize, e: Error) -> Error {
    match e {
        Error::InvalidInput { what, why } => Error::InvalidInput {
            what,
            why: format!("element {i}: {why}"),
        },
        other => other,
    }
}

/// The NDF models with a one-lobe device kernel (`glsl/ndf.comp`). GGX's fit (1–4 lobes per
/// element, [`crate::math::ndf::ggx`]) stays on the CPU.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NdfKind {
    /// [`crate::math::ndf::ashikhmin_shirley`]: parameters `(n_u, n_v)`.
    AshikhminShirley,
    /// [`crate::math::ndf::beckmann`]: parameters `(α_x, α_y)`.
    Beckmann,
}

impl NdfKind {
    /// The kind of `model` and its two parameters; `None` for GGX (no device kernel).
    pub fn of<T: Copy>(model: &NdfModel<T>) -> Option<(Self, T, T)> {
        match *model {
            NdfModel::AshikhminShirley { nu, nv } => Some((NdfKind::AshikhminShirley, nu, nv)),
            NdfModel::Beckmann { ax, ay } => Some((NdfKind::Beckmann, ax, ay)),
            NdfModel::Ggx { .. } => None,
        }
    }
    /// The model name, as in [`NdfModel::name`].
    pub fn name(self) -> &'static str {
        match self {
            NdfKind::AshikhminShirley => "ashikhmin-shirley",
            NdfKind::Beckmann => "beckmann",
        }
    }
}

/// The specialization constant of a warp method (`WARP_*` in `glsl/warp.glsl`).
pub(crate) fn warp_constant(method: WarpMethod) -> u32 {
    match method {
        WarpMethod::Full => 0,
        WarpMethod::NoCross => 1,
    }
}

/// The specialization constant of an NDF model (`NDF_*` in `glsl/ndf.comp`).
pub(crate) fn ndf_constant(kind: NdfKind) -> u32 {
    match kind {
        NdfKind::AshikhminShirley => 0,
        NdfKind::Beckmann => 1,
    }
}

/// The specialization constant of an integral method (`INTEGRAL_*` in `glsl/integral.glsl`).
pub(crate) fn integral_constant(method: IntegralMethod) -> u32 {
    match method {
        IntegralMethod::Exact => 0,
        IntegralMethod::Closed(K3::Printed) => 1,
        IntegralMethod::Closed(K3::Curvature) => 2,
        IntegralMethod::Paper => 3,
        IntegralMethod::Refit => 4,
        IntegralMethod::Simple => 5,
    }
}

/// The specialization constant of a product method (`PRODUCT_*` in `glsl/product.glsl`).
pub(crate) fn product_constant(method: ProductMethod) -> u32 {
    match method {
        ProductMethod::Paper => 0,
        ProductMethod::Laplace => 1,
    }
}

impl Context {
    /// `G_i(v_i)` for every pair `(lobes[i], dirs[i])`, in f32: [`Eval`].
    pub fn eval(&self, lobes: &[Asg<f32>], dirs: &[Vec3<f32>]) -> Result<Vec<f32>> {
        self.run(&Eval, (lobes, dirs))
    }
    /// `∫ lobes[i]` for every lobe, by `method`: [`Integral`].
    pub fn integral(&self, lobes: &[Asg<f32>], method: IntegralMethod) -> Result<Vec<f32>> {
        self.run(&Integral { method }, lobes)
    }
    /// `a[i] · b[i]` as one ASG, by `method`: [`Product`].
    pub fn product(
        &self,
        a: &[Asg<f32>],
        b: &[Asg<f32>],
        method: ProductMethod,
    ) -> Result<Vec<Asg<f32>>> {
        self.run(&Product { method }, (a, b))
    }
    /// `asgs[i] ⋆ sgs[i]` as one ASG: [`Convolve`].
    pub fn convolve(&self, asgs: &[Asg<f32>], sgs: &[Sg<f32>]) -> Result<Vec<Asg<f32>>> {
        self.run(&Convolve, (asgs, sgs))
    }
    /// `⟨asgs[i], sgs[i]⟩` by the default method ([`InnerSgMethod::Laplace`]): [`InnerAsgSg`].
    pub fn inner_asg_sg(&self, asgs: &[Asg<f32>], sgs: &[Sg<f32>]) -> Result<Vec<f32>> {
        self.run(&InnerAsgSg::default(), (asgs, sgs))
    }
    /// `⟨a[i], b[i]⟩` by the product and integral methods: [`InnerAsgAsg`].
    pub fn inner_asg_asg(
        &self,
        a: &[Asg<f32>],
        b: &[Asg<f32>],
        product: ProductMethod,
        integral: IntegralMethod,
    ) -> Result<Vec<f32>> {
        self.run(&InnerAsgAsg { product, integral }, (a, b))
    }
    /// `ndfs[i]` warped for the view `views[i]`, by `method`: [`Warp`].
    pub fn warp(
        &self,
        ndfs: &[Asg<f32>],
        views: &[Vec3<f32>],
        method: WarpMethod,
    ) -> Result<Vec<Asg<f32>>> {
        self.run(&Warp { method }, (ndfs, views))
    }
    /// The one lobe of `models[i]` around `frames[i]`: [`Ndf`] of the batch's kind
    /// ([`Ndf::of_batch`]).
    pub fn ndf(&self, frames: &[Frame<f32>], models: &[NdfModel<f32>]) -> Result<Vec<Asg<f32>>> {
        self.run(&Ndf::of_batch(models), (frames, models))
    }
}

impl Ndf {
    /// The operator for a batch of `models`: the kind of its first model. An empty batch, or
    /// one that starts with GGX, gets Ashikhmin–Shirley, and [`Context::run`] then reports the
    /// empty batch or the GGX element ([`Error::Batch`]).
    pub fn of_batch(models: &[NdfModel<f32>]) -> Self {
        let kind = models
            .first()
            .and_then(NdfKind::of)
            .map_or(NdfKind::AshikhminShirley, |(k, _, _)| k);
        Self { kind }
    }
}

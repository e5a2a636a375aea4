//! Bulk element-wise operators on the device, the twins of the CPU operators in [`crate::math`]:
//!
//! | call | kernel | element `i` | CPU twin |
//! |---|---|---|---|
//! | [`Context::integral`] | `glsl/integral.comp` | `∫ lobes[i]` | [`crate::math::integral::integral`] |
//! | [`Context::product`] | `glsl/product.comp` | `a[i] · b[i]` as one ASG | [`crate::math::product::product`] |
//! | [`Context::convolve`] | `glsl/convolve.comp` | `asgs[i] ⋆ sgs[i]` | [`crate::math::convolve::convolve`] |
//! | [`Context::inner_asg_sg`] | `glsl/inner_sg.comp` | `⟨asgs[i], sgs[i]⟩` | [`crate::math::inner::inner_asg_sg`] |
//! | [`Context::inner_asg_asg`] | `glsl/inner_asg.comp` | `⟨a[i], b[i]⟩` | [`crate::math::inner::inner_asg_asg`] |
//! | [`Context::warp`] | `glsl/warp.comp` | `ndfs[i]` warped for the view `views[i]` | [`crate::math::warp::warp`] |
//! | [`Context::ndf`] | `glsl/ndf.comp` | the one lobe of `models[i]` around `frames[i]` | [`crate::math::ndf::ashikhmin_shirley`], [`crate::math::ndf::beckmann`] |
//!
//! Each has a blocking call (pack, upload, dispatch, read back, chunked like
//! [`Context::eval_asg`]), a `_timed` variant with the device time, and a `*_bindings` +
//! `record_*` pair that records into a command buffer the host owns. Methods are
//! specialization constants (1, and 2 for `inner_asg`; the warp method and the NDF model are
//! constant 1 too), so each method is its own pipeline.
//!
//! **Non-finite results.** Where the CPU twin returns [`Error::OutOfDomain`] (an integral method
//! with no finite value, e.g. the closed forms at μ = 0; a value beyond f32; a convolution without
//! a finite scale) the kernel writes NaN, and the blocking call returns that
//! [`Error::OutOfDomain`] for the whole batch, naming the first such element. A product lobe that
//! fails validation ([`GpuAsg::to_asg`]; the CPU product never fails) is a device bug and returns
//! [`Error::Batch`]. So a blocking call never hands out a NaN or Inf. The `record_*` forms write
//! the raw values, NaN marks included: a host reading them itself must check.

use ash::vk;

use super::buffer::BufferRange;
use super::context::Context;
use super::elementwise::{check_elementwise, finite_values, packed};
use super::eval::{Timed, MAX_CHUNK_ELEMENTS};
use super::kernel::{Bindings, KernelSpec};
use super::layout::{GpuAsg, GpuDir, GpuNdf, GpuSg};
use super::shaders;
use crate::error::{Error, Result};
use crate::math::frame::unit;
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

/// `glsl/integral.comp`: bindings 0 = [`GpuAsg`] lobes, 1 = `f32` values; constant 1 = method
/// ([`integral_constant`]).
pub const INTEGRAL_KERNEL: KernelSpec = KernelSpec {
    name: "integral",
    spirv: shaders::INTEGRAL,
    strides: &[ASG, F32],
};
/// `glsl/product.comp`: bindings 0, 1 = [`GpuAsg`] factors, 2 = [`GpuAsg`] products; constant 1 =
/// method ([`product_constant`]).
pub const PRODUCT_KERNEL: KernelSpec = KernelSpec {
    name: "product",
    spirv: shaders::PRODUCT,
    strides: &[ASG, ASG, ASG],
};
/// `glsl/convolve.comp`: bindings 0 = [`GpuAsg`], 1 = [`GpuSg`], 2 = [`GpuAsg`] results.
pub const CONVOLVE_KERNEL: KernelSpec = KernelSpec {
    name: "convolve",
    spirv: shaders::CONVOLVE,
    strides: &[ASG, SG, ASG],
};
/// `glsl/inner_sg.comp`: bindings 0 = [`GpuAsg`], 1 = [`GpuSg`], 2 = `f32` values.
pub const INNER_SG_KERNEL: KernelSpec = KernelSpec {
    name: "inner_sg",
    spirv: shaders::INNER_SG,
    strides: &[ASG, SG, F32],
};
/// `glsl/inner_asg.comp`: bindings 0, 1 = [`GpuAsg`], 2 = `f32` values; constant 1 = product
/// method, 2 = integral method.
pub const INNER_ASG_KERNEL: KernelSpec = KernelSpec {
    name: "inner_asg",
    spirv: shaders::INNER_ASG,
    strides: &[ASG, ASG, F32],
};

/// `glsl/warp.comp`: bindings 0 = [`GpuAsg`] NDF lobes, 1 = [`GpuDir`] views, 2 = [`GpuAsg`]
/// warped lobes; constant 1 = method ([`warp_constant`]).
pub const WARP_KERNEL: KernelSpec = KernelSpec {
    name: "warp",
    spirv: shaders::WARP,
    strides: &[ASG, DIR, ASG],
};
/// `glsl/ndf.comp`: bindings 0 = [`GpuNdf`] requests, 1 = [`GpuAsg`] lobes; constant 1 = model
/// ([`ndf_constant`]).
pub const NDF_KERNEL: KernelSpec = KernelSpec {
    name: "ndf",
    spirv: shaders::NDF,
    strides: &[NDF, ASG],
};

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
pub fn warp_constant(method: WarpMethod) -> u32 {
    match method {
        WarpMethod::Full => 0,
        WarpMethod::NoCross => 1,
    }
}

/// The specialization constant of an NDF model (`NDF_*` in `glsl/ndf.comp`).
pub fn ndf_constant(kind: NdfKind) -> u32 {
    match kind {
        NdfKind::AshikhminShirley => 0,
        NdfKind::Beckmann => 1,
    }
}

/// The specialization constant of an integral method (`INTEGRAL_*` in `glsl/integral.glsl`).
pub fn integral_constant(method: IntegralMethod) -> u32 {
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
pub fn product_constant(method: ProductMethod) -> u32 {
    match method {
        ProductMethod::Paper => 0,
        ProductMethod::Laplace => 1,
    }
}

fn lobes_from_device(op: &str, packed: Vec<GpuAsg>) -> Result<Vec<Asg<f32>>> {
    packed
        .iter()
        .enumerate()
        .map(|(i, p)| {
            p.to_asg().map_err(|e| {
                Error::Batch(format!(
                    "{op}: the device returned an invalid lobe at element {i} ({e}): {p:?}"
                ))
            })
        })
        .collect()
}

/// Checks that `bindings` were made for `spec` (by the matching `*_bindings` call).
fn check_kernel(op: &str, bindings: &Bindings<'_>, spec: &KernelSpec) -> Result<()> {
    if bindings.kernel().spec().name != spec.name {
        return Err(Error::Batch(format!(
            "record_{op} needs bindings from {op}_bindings, got kernel {}",
            bindings.kernel().spec().name
        )));
    }
    Ok(())
}

// The `record_*` forms all record the same way; their docs point here.
//
// Records only: bind pipeline, bind descriptor set, push constants and dispatches (several if
// `count` exceeds one dispatch's workgroup limit; they write disjoint elements). No barriers are
// recorded; the caller provides them:
// - before: writes of the input ranges must be visible to COMPUTE_SHADER / SHADER_READ, and
//   earlier reads of the output range finished (an execution dependency → COMPUTE_SHADER);
// - after: outputs are written at COMPUTE_SHADER / SHADER_WRITE; make them visible to their
//   consumer (HOST / HOST_READ before mapping, COMPUTE_SHADER / SHADER_READ for a following
//   kernel, TRANSFER_READ for a copy).

impl Context {
    // ---------------------------------------------------------------- integral

    /// `∫ lobes[i]` for every lobe, on the device in f32, by `method` (the twin of
    /// [`crate::math::integral::integral`]; the zero lobe integrates to 0).
    ///
    /// Errors: [`Error::Batch`] for an empty batch; [`Error::OutOfDomain`] where the CPU twin errs
    /// (see the module docs); device errors.
    pub fn integral(&self, lobes: &[Asg<f32>], method: IntegralMethod) -> Result<Vec<f32>> {
        self.integral_timed(lobes, method).map(|t| t.value)
    }

    /// As [`Context::integral`], with the device time of the dispatches.
    pub fn integral_timed(
        &self,
        lobes: &[Asg<f32>],
        method: IntegralMethod,
    ) -> Result<Timed<Vec<f32>>> {
        check_elementwise("integral", &["lobes"], &[lobes.len()])?;
        let kernel = self.kernel(
            INTEGRAL_KERNEL,
            &[self.workgroup_size(), integral_constant(method)],
        )?;
        let lobes = packed::<_, GpuAsg>(lobes);
        let t = self.run_elementwise::<f32>(kernel, &[&lobes], MAX_CHUNK_ELEMENTS)?;
        Ok(Timed {
            value: finite_values(method.name(), t.value)?,
            device_time: t.device_time,
        })
    }

    /// Binds buffers for [`Context::record_integral`]: `lobes` of [`GpuAsg`], `values` of `f32`
    /// (offsets multiples of `minStorageBufferOffsetAlignment`, sizes ≤ `maxStorageBufferRange`).
    pub fn integral_bindings(
        &self,
        method: IntegralMethod,
        lobes: BufferRange,
        values: BufferRange,
    ) -> Result<Bindings<'_>> {
        let kernel = self.kernel(
            INTEGRAL_KERNEL,
            &[self.workgroup_size(), integral_constant(method)],
        )?;
        self.bind(kernel, &[lobes, values])
    }

    /// Records `values[i] = integral(lobes[i])` for `i` in `[base, base + count)` into `cmd`.
    /// Barriers: as [`Context::record_eval`] (inputs visible to `COMPUTE_SHADER`/`SHADER_READ`
    /// before; outputs written at `COMPUTE_SHADER`/`SHADER_WRITE`, made visible by the caller).
    /// NaN marks elements without a finite value.
    ///
    /// # Safety
    /// As [`Context::record_eval`].
    pub unsafe fn record_integral(
        &self,
        cmd: vk::CommandBuffer,
        bindings: &Bindings<'_>,
        base: u32,
        count: u32,
    ) -> Result<()> {
        check_kernel("integral", bindings, &INTEGRAL_KERNEL)?;
        // SAFETY: forwarded caller contract.
        unsafe { bindings.record(cmd, base, count) }
    }

    // ---------------------------------------------------------------- product

    /// `a[i] · b[i]` approximated by one ASG, for every pair, by `method` (the twin of
    /// [`crate::math::product::product`]; disjoint / antipodal pairs give the zero lobe).
    ///
    /// Errors: [`Error::Batch`] for an empty batch, different lengths, or a lobe from the device
    /// that fails validation; device errors.
    pub fn product(
        &self,
        a: &[Asg<f32>],
        b: &[Asg<f32>],
        method: ProductMethod,
    ) -> Result<Vec<Asg<f32>>> {
        self.product_timed(a, b, method).map(|t| t.value)
    }

    /// As [`Context::product`], with the device time of the dispatches.
    pub fn product_timed(
        &self,
        a: &[Asg<f32>],
        b: &[Asg<f32>],
        method: ProductMethod,
    ) -> Result<Timed<Vec<Asg<f32>>>> {
        check_elementwise("product", &["lobes a", "lobes b"], &[a.len(), b.len()])?;
        let kernel = self.kernel(
            PRODUCT_KERNEL,
            &[self.workgroup_size(), product_constant(method)],
        )?;
        let (a, b) = (packed::<_, GpuAsg>(a), packed::<_, GpuAsg>(b));
        let t = self.run_elementwise::<GpuAsg>(kernel, &[&a, &b], MAX_CHUNK_ELEMENTS)?;
        Ok(Timed {
            value: lobes_from_device("product", t.value)?,
            device_time: t.device_time,
        })
    }

    /// Binds buffers for [`Context::record_product`]: `a`, `b` and `out` of [`GpuAsg`].
    pub fn product_bindings(
        &self,
        method: ProductMethod,
        a: BufferRange,
        b: BufferRange,
        out: BufferRange,
    ) -> Result<Bindings<'_>> {
        let kernel = self.kernel(
            PRODUCT_KERNEL,
            &[self.workgroup_size(), product_constant(method)],
        )?;
        self.bind(kernel, &[a, b, out])
    }

    /// Records `out[i] = product(a[i], b[i])` for `i` in `[base, base + count)` into `cmd`.
    /// Barriers: as [`Context::record_eval`]. The host must validate lobes it reads itself
    /// ([`GpuAsg::to_asg`]).
    ///
    /// # Safety
    /// As [`Context::record_eval`].
    pub unsafe fn record_product(
        &self,
        cmd: vk::CommandBuffer,
        bindings: &Bindings<'_>,
        base: u32,
        count: u32,
    ) -> Result<()> {
        check_kernel("product", bindings, &PRODUCT_KERNEL)?;
        // SAFETY: forwarded caller contract.
        unsafe { bindings.record(cmd, base, count) }
    }

    // ---------------------------------------------------------------- convolve

    /// `asgs[i] ⋆ sgs[i]` approximated by one ASG, for every pair (the twin of
    /// [`crate::math::convolve::convolve`]).
    ///
    /// Errors: [`Error::Batch`] for an empty batch or different lengths;
    /// [`Error::OutOfDomain`] where the CPU twin errs (no finite scale); device errors.
    pub fn convolve(&self, asgs: &[Asg<f32>], sgs: &[Sg<f32>]) -> Result<Vec<Asg<f32>>> {
        self.convolve_timed(asgs, sgs).map(|t| t.value)
    }

    /// As [`Context::convolve`], with the device time of the dispatches.
    pub fn convolve_timed(
        &self,
        asgs: &[Asg<f32>],
        sgs: &[Sg<f32>],
    ) -> Result<Timed<Vec<Asg<f32>>>> {
        check_elementwise("convolve", &["ASGs", "SGs"], &[asgs.len(), sgs.len()])?;
        let kernel = self.kernel(CONVOLVE_KERNEL, &[self.workgroup_size()])?;
        let (a, s) = (packed::<_, GpuAsg>(asgs), packed::<_, GpuSg>(sgs));
        let t = self.run_elementwise::<GpuAsg>(kernel, &[&a, &s], MAX_CHUNK_ELEMENTS)?;
        if let Some(i) = t.value.iter().position(|p| p.z_log_c[3].is_nan()) {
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
        Ok(Timed {
            value: lobes_from_device("convolve", t.value)?,
            device_time: t.device_time,
        })
    }

    /// Binds buffers for [`Context::record_convolve`]: `asgs` of [`GpuAsg`], `sgs` of [`GpuSg`],
    /// `out` of [`GpuAsg`].
    pub fn convolve_bindings(
        &self,
        asgs: BufferRange,
        sgs: BufferRange,
        out: BufferRange,
    ) -> Result<Bindings<'_>> {
        let kernel = self.kernel(CONVOLVE_KERNEL, &[self.workgroup_size()])?;
        self.bind(kernel, &[asgs, sgs, out])
    }

    /// Records `out[i] = convolve(asgs[i], sgs[i])` for `i` in `[base, base + count)` into `cmd`.
    /// Barriers: as [`Context::record_eval`]. A NaN `log c` marks an element without a finite
    /// scale.
    ///
    /// # Safety
    /// As [`Context::record_eval`].
    pub unsafe fn record_convolve(
        &self,
        cmd: vk::CommandBuffer,
        bindings: &Bindings<'_>,
        base: u32,
        count: u32,
    ) -> Result<()> {
        check_kernel("convolve", bindings, &CONVOLVE_KERNEL)?;
        // SAFETY: forwarded caller contract.
        unsafe { bindings.record(cmd, base, count) }
    }

    // ---------------------------------------------------------------- inner ASG·SG

    /// `⟨asgs[i], sgs[i]⟩` for every pair (the twin of [`crate::math::inner::inner_asg_sg`]).
    ///
    /// Errors: [`Error::Batch`] for an empty batch or different lengths;
    /// [`Error::OutOfDomain`] where the CPU twin errs; device errors.
    pub fn inner_asg_sg(&self, asgs: &[Asg<f32>], sgs: &[Sg<f32>]) -> Result<Vec<f32>> {
        self.inner_asg_sg_timed(asgs, sgs).map(|t| t.value)
    }

    /// As [`Context::inner_asg_sg`], with the device time of the dispatches.
    pub fn inner_asg_sg_timed(
        &self,
        asgs: &[Asg<f32>],
        sgs: &[Sg<f32>],
    ) -> Result<Timed<Vec<f32>>> {
        check_elementwise("inner_asg_sg", &["ASGs", "SGs"], &[asgs.len(), sgs.len()])?;
        let kernel = self.kernel(INNER_SG_KERNEL, &[self.workgroup_size()])?;
        let (a, s) = (packed::<_, GpuAsg>(asgs), packed::<_, GpuSg>(sgs));
        let t = self.run_elementwise::<f32>(kernel, &[&a, &s], MAX_CHUNK_ELEMENTS)?;
        Ok(Timed {
            value: finite_values("inner/asg-sg", t.value)?,
            device_time: t.device_time,
        })
    }

    /// Binds buffers for [`Context::record_inner_asg_sg`]: `asgs` of [`GpuAsg`], `sgs` of
    /// [`GpuSg`], `values` of `f32`.
    pub fn inner_asg_sg_bindings(
        &self,
        asgs: BufferRange,
        sgs: BufferRange,
        values: BufferRange,
    ) -> Result<Bindings<'_>> {
        let kernel = self.kernel(INNER_SG_KERNEL, &[self.workgroup_size()])?;
        self.bind(kernel, &[asgs, sgs, values])
    }

    /// Records `values[i] = inner_asg_sg(asgs[i], sgs[i])` for `i` in `[base, base + count)`.
    /// Barriers: as [`Context::record_eval`]. NaN marks elements without a finite value.
    ///
    /// # Safety
    /// As [`Context::record_eval`].
    pub unsafe fn record_inner_asg_sg(
        &self,
        cmd: vk::CommandBuffer,
        bindings: &Bindings<'_>,
        base: u32,
        count: u32,
    ) -> Result<()> {
        check_kernel("inner_asg_sg", bindings, &INNER_SG_KERNEL)?;
        // SAFETY: forwarded caller contract.
        unsafe { bindings.record(cmd, base, count) }
    }

    // ---------------------------------------------------------------- inner ASG·ASG

    /// `⟨a[i], b[i]⟩ ≈ ∫ product(a[i], b[i])` for every pair (the twin of
    /// [`crate::math::inner::inner_asg_asg`]).
    ///
    /// Errors: [`Error::Batch`] for an empty batch or different lengths;
    /// [`Error::OutOfDomain`] where the CPU twin errs; device errors.
    pub fn inner_asg_asg(
        &self,
        a: &[Asg<f32>],
        b: &[Asg<f32>],
        product_method: ProductMethod,
        integral_method: IntegralMethod,
    ) -> Result<Vec<f32>> {
        self.inner_asg_asg_timed(a, b, product_method, integral_method)
            .map(|t| t.value)
    }

    /// As [`Context::inner_asg_asg`], with the device time of the dispatches.
    pub fn inner_asg_asg_timed(
        &self,
        a: &[Asg<f32>],
        b: &[Asg<f32>],
        product_method: ProductMethod,
        integral_method: IntegralMethod,
    ) -> Result<Timed<Vec<f32>>> {
        check_elementwise(
            "inner_asg_asg",
            &["lobes a", "lobes b"],
            &[a.len(), b.len()],
        )?;
        let kernel = self.kernel(
            INNER_ASG_KERNEL,
            &[
                self.workgroup_size(),
                product_constant(product_method),
                integral_constant(integral_method),
            ],
        )?;
        let (a, b) = (packed::<_, GpuAsg>(a), packed::<_, GpuAsg>(b));
        let t = self.run_elementwise::<f32>(kernel, &[&a, &b], MAX_CHUNK_ELEMENTS)?;
        Ok(Timed {
            value: finite_values(integral_method.name(), t.value)?,
            device_time: t.device_time,
        })
    }

    /// Binds buffers for [`Context::record_inner_asg_asg`]: `a`, `b` of [`GpuAsg`], `values` of
    /// `f32`.
    pub fn inner_asg_asg_bindings(
        &self,
        product_method: ProductMethod,
        integral_method: IntegralMethod,
        a: BufferRange,
        b: BufferRange,
        values: BufferRange,
    ) -> Result<Bindings<'_>> {
        let kernel = self.kernel(
            INNER_ASG_KERNEL,
            &[
                self.workgroup_size(),
                product_constant(product_method),
                integral_constant(integral_method),
            ],
        )?;
        self.bind(kernel, &[a, b, values])
    }

    /// Records `values[i] = inner_asg_asg(a[i], b[i])` for `i` in `[base, base + count)`.
    /// Barriers: as [`Context::record_eval`]. NaN marks elements without a finite value.
    ///
    /// # Safety
    /// As [`Context::record_eval`].
    pub unsafe fn record_inner_asg_asg(
        &self,
        cmd: vk::CommandBuffer,
        bindings: &Bindings<'_>,
        base: u32,
        count: u32,
    ) -> Result<()> {
        check_kernel("inner_asg_asg", bindings, &INNER_ASG_KERNEL)?;
        // SAFETY: forwarded caller contract.
        unsafe { bindings.record(cmd, base, count) }
    }
    // ---------------------------------------------------------------- warp

    /// Every NDF lobe `ndfs[i]` (half-vector space) warped to incident-light space for the unit
    /// view `views[i]`, by `method` (the twin of [`crate::math::warp::warp`]: supplemental
    /// Eq. 9–11, amplitude unchanged, no Jacobian; back-facing views and zero lobes give the zero
    /// lobe).
    ///
    /// Errors: [`Error::Batch`] for an empty batch, different lengths, or a lobe from the device
    /// that fails validation; [`Error::InvalidInput`] for a view that is not a finite unit vector
    /// (as the CPU twin, naming the element; views are normalised as there); device errors.
    pub fn warp(
        &self,
        ndfs: &[Asg<f32>],
        views: &[Vec3<f32>],
        method: WarpMethod,
    ) -> Result<Vec<Asg<f32>>> {
        self.warp_timed(ndfs, views, method).map(|t| t.value)
    }

    /// As [`Context::warp`], with the device time of the dispatches.
    pub fn warp_timed(
        &self,
        ndfs: &[Asg<f32>],
        views: &[Vec3<f32>],
        method: WarpMethod,
    ) -> Result<Timed<Vec<Asg<f32>>>> {
        check_elementwise("warp", &["NDF lobes", "views"], &[ndfs.len(), views.len()])?;
        let views = views
            .iter()
            .enumerate()
            .map(|(i, &o)| {
                unit("view direction o", o).map_err(|e| match e {
                    Error::InvalidInput { what, why } => Error::InvalidInput {
                        what,
                        why: format!("element {i}: {why}"),
                    },
                    other => other,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let kernel = self.kernel(WARP_KERNEL, &[self.workgroup_size(), warp_constant(method)])?;
        let (l, v) = (packed::<_, GpuAsg>(ndfs), packed::<_, GpuDir>(&views));
        let t = self.run_elementwise::<GpuAsg>(kernel, &[&l, &v], MAX_CHUNK_ELEMENTS)?;
        Ok(Timed {
            value: lobes_from_device("warp", t.value)?,
            device_time: t.device_time,
        })
    }

    /// Binds buffers for [`Context::record_warp`]: `ndfs` of [`GpuAsg`], `views` of [`GpuDir`]
    /// (unit vectors: the kernel does not check them), `out` of [`GpuAsg`].
    pub fn warp_bindings(
        &self,
        method: WarpMethod,
        ndfs: BufferRange,
        views: BufferRange,
        out: BufferRange,
    ) -> Result<Bindings<'_>> {
        let kernel = self.kernel(WARP_KERNEL, &[self.workgroup_size(), warp_constant(method)])?;
        self.bind(kernel, &[ndfs, views, out])
    }

    /// Records `out[i] = warp(ndfs[i], views[i])` for `i` in `[base, base + count)` into `cmd`.
    /// Barriers: as [`Context::record_eval`]. The host must validate lobes it reads itself
    /// ([`GpuAsg::to_asg`]).
    ///
    /// # Safety
    /// As [`Context::record_eval`].
    pub unsafe fn record_warp(
        &self,
        cmd: vk::CommandBuffer,
        bindings: &Bindings<'_>,
        base: u32,
        count: u32,
    ) -> Result<()> {
        check_kernel("warp", bindings, &WARP_KERNEL)?;
        // SAFETY: forwarded caller contract.
        unsafe { bindings.record(cmd, base, count) }
    }

    // ---------------------------------------------------------------- ndf

    /// The one ASG lobe of `models[i]` around the tangent frame `frames[i] = [t, b, n]`, for
    /// every element (the twins of [`crate::math::ndf::ashikhmin_shirley`] and
    /// [`crate::math::ndf::beckmann`]). All models of a batch must be of one [`NdfKind`] (each
    /// is its own pipeline); GGX has no device kernel (its fit has 1–4 lobes per element).
    ///
    /// Errors: [`Error::Batch`] for an empty batch, different lengths, mixed models, a GGX model,
    /// or a lobe from the device that fails validation; [`Error::InvalidInput`] for parameters
    /// the CPU twin rejects ([`NdfModel::validate`], naming the element);
    /// [`Error::OutOfDomain`] where a bandwidth is beyond f32 (`1/α²` for `α` below about
    /// 1e-19); device errors.
    pub fn ndf(&self, frames: &[Frame<f32>], models: &[NdfModel<f32>]) -> Result<Vec<Asg<f32>>> {
        self.ndf_timed(frames, models).map(|t| t.value)
    }

    /// As [`Context::ndf`], with the device time of the dispatches.
    pub fn ndf_timed(
        &self,
        frames: &[Frame<f32>],
        models: &[NdfModel<f32>],
    ) -> Result<Timed<Vec<Asg<f32>>>> {
        check_elementwise("ndf", &["frames", "models"], &[frames.len(), models.len()])?;
        let mut kind = None;
        let mut requests = Vec::with_capacity(frames.len());
        for (i, (frame, model)) in frames.iter().zip(models).enumerate() {
            let Some((k, p, q)) = NdfKind::of(model) else {
                return Err(Error::Batch(format!(
                    "ndf: element {i} is model \"{}\", which has no GPU kernel (its fit is 1 to \
                     4 lobes per element); use math::ndf::ggx on the CPU",
                    model.name()
                )));
            };
            match kind {
                None => kind = Some(k),
                Some(first) if first != k => {
                    return Err(Error::Batch(format!(
                        "ndf: element {i} is model \"{}\" but element 0 is \"{}\" (one model \
                         per batch: each is its own pipeline)",
                        k.name(),
                        first.name()
                    )))
                }
                Some(_) => {}
            }
            model.validate().map_err(|e| match e {
                Error::InvalidInput { what, why } => Error::InvalidInput {
                    what,
                    why: format!("element {i}: {why}"),
                },
                other => other,
            })?;
            requests.push(GpuNdf::new(frame, p, q));
        }
        let kind = kind.unwrap_or(NdfKind::AshikhminShirley);
        let kernel = self.kernel(NDF_KERNEL, &[self.workgroup_size(), ndf_constant(kind)])?;
        let r = packed::<_, GpuNdf>(&requests);
        let t = self.run_elementwise::<GpuAsg>(kernel, &[&r], MAX_CHUNK_ELEMENTS)?;
        if let Some(i) = t.value.iter().position(|p| p.z_log_c[3].is_nan()) {
            return Err(Error::OutOfDomain {
                method: "ndf",
                why: format!(
                    "element {i}: a bandwidth of the {} lobe is beyond f32 ({:?})",
                    kind.name(),
                    models[i]
                ),
            });
        }
        Ok(Timed {
            value: lobes_from_device("ndf", t.value)?,
            device_time: t.device_time,
        })
    }

    /// Binds buffers for [`Context::record_ndf`]: `ndfs` of [`GpuNdf`] (validated parameters and
    /// orthonormal frames: the kernel checks neither), `out` of [`GpuAsg`].
    pub fn ndf_bindings(
        &self,
        kind: NdfKind,
        ndfs: BufferRange,
        out: BufferRange,
    ) -> Result<Bindings<'_>> {
        let kernel = self.kernel(NDF_KERNEL, &[self.workgroup_size(), ndf_constant(kind)])?;
        self.bind(kernel, &[ndfs, out])
    }

    /// Records `out[i] = ndf lobe of ndfs[i]` for `i` in `[base, base + count)` into `cmd`.
    /// Barriers: as [`Context::record_eval`]. A NaN `log c` marks a bandwidth beyond f32; the
    /// host must validate lobes it reads itself ([`GpuAsg::to_asg`]).
    ///
    /// # Safety
    /// As [`Context::record_eval`].
    pub unsafe fn record_ndf(
        &self,
        cmd: vk::CommandBuffer,
        bindings: &Bindings<'_>,
        base: u32,
        count: u32,
    ) -> Result<()> {
        check_kernel("ndf", bindings, &NDF_KERNEL)?;
        // SAFETY: forwarded caller contract.
        unsafe { bindings.record(cmd, base, count) }
    }
}

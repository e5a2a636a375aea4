//! Bulk element-wise operators on the device, the twins of the CPU operators in [`crate::math`]:
//!
//! | call | kernel | element `i` | CPU twin |
//! |---|---|---|---|
//! | [`Context::integral`] | `glsl/integral.comp` | `∫ lobes[i]` | [`crate::math::integral::integral`] |
//! | [`Context::product`] | `glsl/product.comp` | `a[i] · b[i]` as one ASG | [`crate::math::product::product`] |
//! | [`Context::convolve`] | `glsl/convolve.comp` | `asgs[i] ⋆ sgs[i]` | [`crate::math::convolve::convolve`] |
//! | [`Context::inner_asg_sg`] | `glsl/inner_sg.comp` | `⟨asgs[i], sgs[i]⟩` | [`crate::math::inner::inner_asg_sg`] |
//! | [`Context::inner_asg_asg`] | `glsl/inner_asg.comp` | `⟨a[i], b[i]⟩` | [`crate::math::inner::inner_asg_asg`] |
//!
//! Each has a blocking call (pack, upload, dispatch, read back, chunked like
//! [`Context::eval_asg`]), a `_timed` variant with the device time, and a `*_bindings` +
//! `record_*` pair that records into a command buffer the host owns. Methods are
//! specialization constants (1, and 2 for `inner_asg`), so each method is its own pipeline.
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
use super::kernel::{Bindings, KernelSpec, DEFAULT_WORKGROUP_SIZE};
use super::layout::{GpuAsg, GpuSg};
use super::shaders;
use crate::error::{Error, Result};
use crate::math::integral::{IntegralMethod, K3};
use crate::math::product::ProductMethod;
use crate::math::{Asg, Sg};

const ASG: u32 = core::mem::size_of::<GpuAsg>() as u32;
const SG: u32 = core::mem::size_of::<GpuSg>() as u32;
const F32: u32 = core::mem::size_of::<f32>() as u32;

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
            &[DEFAULT_WORKGROUP_SIZE, integral_constant(method)],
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
            &[DEFAULT_WORKGROUP_SIZE, integral_constant(method)],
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
            &[DEFAULT_WORKGROUP_SIZE, product_constant(method)],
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
            &[DEFAULT_WORKGROUP_SIZE, product_constant(method)],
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
        let kernel = self.kernel(CONVOLVE_KERNEL, &[DEFAULT_WORKGROUP_SIZE])?;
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
        let kernel = self.kernel(CONVOLVE_KERNEL, &[DEFAULT_WORKGROUP_SIZE])?;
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
        let kernel = self.kernel(INNER_SG_KERNEL, &[DEFAULT_WORKGROUP_SIZE])?;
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
        let kernel = self.kernel(INNER_SG_KERNEL, &[DEFAULT_WORKGROUP_SIZE])?;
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
                DEFAULT_WORKGROUP_SIZE,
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
                DEFAULT_WORKGROUP_SIZE,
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
}

//! Bulk ASG evaluation, element-wise: `values[i] = asg_eval(lobes[i], dirs[i])`
//! (`glsl/eval.comp`, the device twin of [`crate::math::lobe::asg_eval`]).
//!
//! Two forms: the blocking [`Context::eval_asg`] (pack, upload, dispatch, read back; chunked so
//! any batch fits the device's buffer limits) and [`Context::record_eval`], which records into
//! a command buffer the host owns, against the host's buffers.

use std::time::Duration;

use ash::vk;

use super::buffer::BufferRange;
use super::context::{vk_error, Context};
use super::elementwise::packed;
use super::kernel::{Bindings, KernelSpec};
use super::layout::{GpuAsg, GpuDir};
use super::shaders;
use crate::error::{Error, Result};
use crate::math::{Asg, Vec3};

/// `glsl/eval.comp`: bindings 0 = [`GpuAsg`] lobes, 1 = [`GpuDir`] directions, 2 = `f32` values.
pub const EVAL_KERNEL: KernelSpec = KernelSpec {
    name: "eval",
    spirv: shaders::EVAL,
    strides: &[
        core::mem::size_of::<GpuAsg>() as u32,
        core::mem::size_of::<GpuDir>() as u32,
        core::mem::size_of::<f32>() as u32,
    ],
};

/// Upper bound on the elements one blocking chunk uploads (48 MiB of lobes), so a huge batch
/// does not need one huge allocation.
pub const MAX_CHUNK_ELEMENTS: usize = 1 << 20;

/// A result with the device time its dispatches took.
#[derive(Clone, Debug, PartialEq)]
pub struct Timed<T> {
    /// The result.
    pub value: T,
    /// Time between the timestamps written before and after the dispatches, summed over
    /// chunks; `None` where the queue has no timestamps. Host packing and reading are not
    /// included; on the staging path the start timestamp (`TOP_OF_PIPE`) may precede the end of
    /// the upload copies, so part of them can be counted.
    pub device_time: Option<Duration>,
}

fn check_batch(lobes: usize, dirs: usize) -> Result<()> {
    if lobes == 0 {
        return Err(Error::Batch(
            "empty batch: no lobes and directions to evaluate".into(),
        ));
    }
    if lobes != dirs {
        return Err(Error::Batch(format!(
            "{lobes} lobes but {dirs} directions (eval is element-wise: one direction per lobe)"
        )));
    }
    if lobes > u32::MAX as usize {
        return Err(Error::Batch(format!(
            "{lobes} elements exceed the u32 index range"
        )));
    }
    Ok(())
}

impl Context {
    /// `G_i(v_i)` for every pair `(lobes[i], dirs[i])`, on the device, in f32.
    ///
    /// Errors: [`Error::Batch`] for an empty batch or different lengths; device errors as
    /// [`Error::Vulkan`] / [`Error::Memory`].
    pub fn eval_asg(&self, lobes: &[Asg<f32>], dirs: &[Vec3<f32>]) -> Result<Vec<f32>> {
        self.eval_asg_timed(lobes, dirs).map(|t| t.value)
    }

    /// As [`Context::eval_asg`], with the device time of the dispatches.
    pub fn eval_asg_timed(
        &self,
        lobes: &[Asg<f32>],
        dirs: &[Vec3<f32>],
    ) -> Result<Timed<Vec<f32>>> {
        self.eval_asg_chunked(lobes, dirs, MAX_CHUNK_ELEMENTS)
    }

    /// The blocking eval in chunks of at most `max_chunk` elements (and what one storage
    /// buffer binding may hold): one upload, submission and readback per chunk.
    fn eval_asg_chunked(
        &self,
        lobes: &[Asg<f32>],
        dirs: &[Vec3<f32>],
        max_chunk: usize,
    ) -> Result<Timed<Vec<f32>>> {
        check_batch(lobes.len(), dirs.len())?;
        let kernel = self.kernel(EVAL_KERNEL, &[self.workgroup_size()])?;
        let lobes = packed::<_, GpuAsg>(lobes);
        let dirs = packed::<_, GpuDir>(dirs);
        self.run_elementwise(kernel, &[&lobes, &dirs], max_chunk)
    }

    /// Binds buffers for [`Context::record_eval`]: `lobes` holds [`GpuAsg`] (48 bytes each),
    /// `dirs` [`GpuDir`] (16 bytes), `values` `f32`; each range must start at a multiple of
    /// `minStorageBufferOffsetAlignment` and be at most `maxStorageBufferRange` bytes. Uses the
    /// eval kernel with [`Context::workgroup_size`], built on first use.
    pub fn eval_bindings(
        &self,
        lobes: BufferRange,
        dirs: BufferRange,
        values: BufferRange,
    ) -> Result<Bindings<'_>> {
        let kernel = self.kernel(EVAL_KERNEL, &[self.workgroup_size()])?;
        self.bind(kernel, &[lobes, dirs, values])
    }

    /// Records `values[i] = asg_eval(lobes[i], dirs[i])` for `i` in `[base, base + count)`
    /// (indices into the bound ranges) into the host's command buffer `cmd`.
    ///
    /// Records only: bind pipeline, bind descriptor set, push constants and dispatches (several
    /// if `count` exceeds one dispatch's workgroup limit; they write disjoint elements). No
    /// barriers are recorded; the caller provides them:
    /// - **before**: writes of the lobe and direction ranges must be made visible to
    ///   `COMPUTE_SHADER` / `SHADER_READ` (e.g. a `TRANSFER → COMPUTE_SHADER`,
    ///   `TRANSFER_WRITE → SHADER_READ` barrier after a copy; host writes done before
    ///   `vkQueueSubmit` need none), and earlier reads of the value range must be finished
    ///   (`→ COMPUTE_SHADER`, `SHADER_WRITE`, an execution dependency);
    /// - **after**: the values are written at `COMPUTE_SHADER` / `SHADER_WRITE`; make them
    ///   visible to their consumer (`HOST` / `HOST_READ` before mapping them,
    ///   `COMPUTE_SHADER` / `SHADER_READ` for a following kernel, `TRANSFER_READ` for a copy).
    ///
    /// Errors: [`Error::Batch`] when the element range exceeds the bound buffers or `count` is 0.
    ///
    /// # Safety
    /// `cmd` must be in the recording state, allocated on this context's device for a queue
    /// family with compute; the bound buffers must stay valid and `bindings` alive until the
    /// command buffer has finished executing.
    pub unsafe fn record_eval(
        &self,
        cmd: vk::CommandBuffer,
        bindings: &Bindings<'_>,
        base: u32,
        count: u32,
    ) -> Result<()> {
        if bindings.kernel().spec().name != EVAL_KERNEL.name {
            return Err(Error::Batch(format!(
                "record_eval needs bindings from eval_bindings, got kernel {}",
                bindings.kernel().spec().name
            )));
        }
        // SAFETY: forwarded caller contract.
        unsafe { bindings.record(cmd, base, count) }
    }
}

/// Makes compute-shader writes visible to host reads (after the fence wait).
pub(crate) fn host_read_barrier(ctx: &Context, cmd: vk::CommandBuffer) {
    let barrier = [vk::MemoryBarrier::default()
        .src_access_mask(vk::AccessFlags::SHADER_WRITE)
        .dst_access_mask(vk::AccessFlags::HOST_READ)];
    // SAFETY: `cmd` is recording (called from inside `submit_and_wait`).
    unsafe {
        ctx.device().cmd_pipeline_barrier(
            cmd,
            vk::PipelineStageFlags::COMPUTE_SHADER,
            vk::PipelineStageFlags::HOST,
            vk::DependencyFlags::empty(),
            &barrier,
            &[],
            &[],
        );
    }
}

/// Two timestamp queries around a blocking call's dispatches.
pub(crate) struct Timer<'a> {
    ctx: &'a Context,
    pool: vk::QueryPool,
}

impl<'a> Timer<'a> {
    /// `None` where the queue has no timestamps.
    pub(crate) fn new(ctx: &'a Context) -> Result<Option<Self>> {
        if ctx.info().timestamp_valid_bits == 0 {
            return Ok(None);
        }
        let info = vk::QueryPoolCreateInfo::default()
            .query_type(vk::QueryType::TIMESTAMP)
            .query_count(2);
        // SAFETY: valid device; destroyed in Drop.
        let pool = unsafe { ctx.device().create_query_pool(&info, None) }
            .map_err(vk_error("vkCreateQueryPool"))?;
        Ok(Some(Self { ctx, pool }))
    }

    pub(crate) fn begin(&self, ctx: &Context, cmd: vk::CommandBuffer) {
        // SAFETY: `cmd` is recording; the pool has 2 queries, reset before they are written.
        unsafe {
            ctx.device().cmd_reset_query_pool(cmd, self.pool, 0, 2);
            ctx.device().cmd_write_timestamp(
                cmd,
                vk::PipelineStageFlags::TOP_OF_PIPE,
                self.pool,
                0,
            );
        }
    }

    pub(crate) fn end(&self, ctx: &Context, cmd: vk::CommandBuffer) {
        // SAFETY: as in `begin`.
        unsafe {
            ctx.device().cmd_write_timestamp(
                cmd,
                vk::PipelineStageFlags::BOTTOM_OF_PIPE,
                self.pool,
                1,
            );
        }
    }

    /// The time between the two timestamps (the submission must have completed).
    pub(crate) fn elapsed(&self, ctx: &Context) -> Result<Duration> {
        let mut ticks = [0u64; 2];
        // SAFETY: both queries were written by a completed submission.
        unsafe {
            ctx.device().get_query_pool_results(
                self.pool,
                0,
                &mut ticks,
                vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
            )
        }
        .map_err(vk_error("vkGetQueryPoolResults"))?;
        let bits = ctx.info().timestamp_valid_bits;
        let mask = if bits >= 64 {
            u64::MAX
        } else {
            (1u64 << bits) - 1
        };
        let dt = (ticks[1] & mask).wrapping_sub(ticks[0] & mask) & mask;
        let ns = dt as f64 * f64::from(ctx.info().timestamp_period_ns);
        Ok(Duration::from_nanos(ns as u64))
    }
}

impl Drop for Timer<'_> {
    fn drop(&mut self) {
        // SAFETY: created in `new`; every submission using it has completed.
        unsafe { self.ctx.device().destroy_query_pool(self.pool, None) };
    }
}

#[cfg(all(test, feature = "loader"))]
mod tests {
    use super::*;
    use crate::math::Frame;

    #[test]
    fn chunked_blocking_eval_equals_one_chunk() {
        let Some(ctx) = crate::gpu::context::test_context("chunked_blocking_eval_equals_one_chunk")
        else {
            return;
        };
        let lobes: Vec<Asg<f32>> = (0..1000)
            .map(|i| {
                let t = i as f32 * 0.01;
                let z = Vec3::new(t.sin() * 0.6, t.cos() * 0.6, 0.8);
                let frame = Frame::from_axis(z).unwrap();
                Asg::new(frame, 1.0 + i as f32, 0.5 + 0.3 * i as f32, 2.0).unwrap()
            })
            .collect();
        let dirs: Vec<Vec3<f32>> = (0..1000)
            .map(|i| {
                let t = i as f32 * 0.013;
                Vec3::new(t.cos() * 0.3, t.sin() * 0.3, 1.0).normalize()
            })
            .collect();
        let whole = ctx.eval_asg_chunked(&lobes, &dirs, usize::MAX).unwrap();
        let chunked = ctx.eval_asg_chunked(&lobes, &dirs, 97).unwrap();
        assert_eq!(whole.value, chunked.value);
        assert!(whole.value.iter().any(|&v| v > 0.1));
        assert!(
            ctx.validation_log().is_empty(),
            "{:?}",
            ctx.validation_log().messages()
        );
    }
}

//! Bulk ASG evaluation of few lobes against many directions:
//! `values[l * n + i] = asg_eval(lobes[l], dirs[i])` (`glsl/eval_dirs.comp`, the device twin of
//! [`crate::math::lobe::asg_eval`], the same GLSL function as [`Context::eval_asg`]).
//!
//! Fewer bytes and memory operations per element than the element-wise eval: the lobes are bound
//! once per chunk and stay in cache, the directions travel as three `f32` arrays (structure of
//! arrays, 12 bytes per direction instead of a 16-byte `vec4`), read and written four at a time
//! as `vec4`s (on lavapipe that alone gave 2.2–2.7× the values per second of one direction per
//! invocation), so one lobe against `n` directions moves 16 bytes per value (12 in, 4 out)
//! instead of 68. Exactly the same f32 inputs reach `asg_eval`, so the
//! values are bitwise those of [`Context::eval_asg`] with each lobe repeated.

use std::time::Duration;

use super::buffer::{
    memory_barrier, Buffer, HOST_READ, SHADER_READ, SHADER_WRITE, TRANSFER_READ, TRANSFER_WRITE,
};
use super::context::Context;
use super::eval::{Timed, Timer, MAX_CHUNK_ELEMENTS};
use super::kernel::KernelSpec;
use super::layout::{GpuAsg, Range};
use super::shaders;
use crate::error::{Error, Result};
use crate::math::{Asg, Vec3};

/// `glsl/eval_dirs.comp`: bindings 0 = [`GpuAsg`] lobes (all of them), 1/2/3 = x, y, z of the
/// directions as `vec4`s of four directions, 4 = values (`vec4`s, lobe-major). Dispatched with
/// [`super::Bindings::record_groups`]: one invocation per four directions.
pub const EVAL_DIRS_KERNEL: KernelSpec = KernelSpec {
    name: "eval_dirs",
    spirv: shaders::EVAL_DIRS,
    strides: &[core::mem::size_of::<GpuAsg>() as u32, 16, 16, 16, 16],
};

impl Context {
    /// `G(v_i)` of one lobe for every direction, on the device, in f32 (the probe case: one
    /// lobe, millions of directions). Same values as [`Context::eval_asg`] with `lobe` repeated.
    ///
    /// Errors: [`Error::Batch`] for no directions; device errors as [`Error::Vulkan`] /
    /// [`Error::Memory`].
    pub fn eval_directions(&self, lobe: &Asg<f32>, dirs: &[Vec3<f32>]) -> Result<Vec<f32>> {
        self.eval_lobes_directions_timed(std::slice::from_ref(lobe), dirs)
            .map(|t| t.value)
    }

    /// Every lobe at every direction: `values[l * dirs.len() + i] = G_l(dirs[i])` (lobe-major),
    /// with the device time of the dispatches. Meant for few lobes (each invocation loops over
    /// all of them); at most `maxStorageBufferRange / 64` lobes.
    ///
    /// Errors: [`Error::Batch`] for no lobes or no directions, or more values than `u32`
    /// indices; device errors as [`Error::Vulkan`] / [`Error::Memory`].
    pub fn eval_lobes_directions_timed(
        &self,
        lobes: &[Asg<f32>],
        dirs: &[Vec3<f32>],
    ) -> Result<Timed<Vec<f32>>> {
        self.eval_dirs_chunked(lobes, dirs, MAX_CHUNK_ELEMENTS)
    }

    fn eval_dirs_chunked(
        &self,
        lobes: &[Asg<f32>],
        dirs: &[Vec3<f32>],
        max_chunk: usize,
    ) -> Result<Timed<Vec<f32>>> {
        let name = EVAL_DIRS_KERNEL.name;
        let (nl, n) = (lobes.len(), dirs.len());
        if nl == 0 || n == 0 {
            return Err(Error::Batch(format!(
                "{name}: empty batch ({nl} lobes, {n} directions)"
            )));
        }
        let range = self.info().max_storage_buffer_range as usize;
        if nl > range / 64 {
            return Err(Error::Batch(format!(
                "{name}: {nl} lobes exceed one storage-buffer binding (maxStorageBufferRange = \
                 {range} bytes)"
            )));
        }
        if n.checked_mul(nl).is_none_or(|t| t > u32::MAX as usize) {
            return Err(Error::Batch(format!(
                "{name}: {n} directions × {nl} lobes exceed the u32 index range"
            )));
        }
        let wg = self.workgroup_size() as usize;
        let max_groups = self.info().max_compute_work_group_count[0] as usize;
        let kernel = self.kernel(EVAL_DIRS_KERNEL, &[self.workgroup_size()])?;
        // Directions per chunk: a multiple of 4 (one vec4 per invocation), every binding within
        // maxStorageBufferRange, the groups within maxComputeWorkGroupCount[0].
        let chunk = n
            .min(max_chunk)
            .min(range / 4 / nl)
            .min(max_groups.saturating_mul(wg).saturating_mul(4))
            .next_multiple_of(4)
            .min((range / 4 / nl) & !3)
            .max(4);

        let packed: Vec<GpuAsg> = lobes.iter().map(GpuAsg::from).collect();
        let mut lobe_buf = Buffer::<GpuAsg>::storage(self, nl, name)?;
        let mut lobe_stage = lobe_buf
            .is_staged()
            .then(|| Buffer::<GpuAsg>::upload(self, nl, name))
            .transpose()?;
        lobe_stage
            .as_mut()
            .unwrap_or(&mut lobe_buf)
            .write(0, &packed)?;
        let mut xyz = (0..3)
            .map(|_| Buffer::<f32>::storage(self, chunk, name))
            .collect::<Result<Vec<_>>>()?;
        let mut xyz_stage = xyz
            .iter()
            .map(|b| {
                b.is_staged()
                    .then(|| Buffer::<f32>::upload(self, chunk, name))
                    .transpose()
            })
            .collect::<Result<Vec<_>>>()?;
        let out_buf = Buffer::<f32>::storage(self, chunk * nl, name)?;
        let out_stage = out_buf
            .is_staged()
            .then(|| Buffer::<f32>::readback(self, chunk * nl, name))
            .transpose()?;
        let ranges = [
            lobe_buf.range(),
            xyz[0].range(),
            xyz[1].range(),
            xyz[2].range(),
            out_buf.range(),
        ];
        let bindings = self.bind(kernel, &ranges)?;
        let timer = Timer::new(self)?;

        let mut values = vec![0.0f32; n * nl];
        let mut total = timer.as_ref().map(|_| Duration::ZERO);
        let mut column = Vec::with_capacity(chunk);
        for start in (0..n).step_by(chunk) {
            let end = (start + chunk).min(n);
            let count = end - start;
            // Padded to whole vec4s with (0, 0, 0), whose value is 0 and discarded.
            let count4 = count.div_ceil(4);
            for (axis, (buffer, stage)) in xyz.iter_mut().zip(&mut xyz_stage).enumerate() {
                column.clear();
                column.extend(dirs[start..end].iter().map(|v| match axis {
                    0 => v.x,
                    1 => v.y,
                    _ => v.z,
                }));
                column.resize(4 * count4, 0.0);
                stage.as_mut().unwrap_or(buffer).write(0, &column)?;
            }
            let first = start == 0;
            self.submit_and_wait(|cmd| {
                let mut uploaded = false;
                if let (true, Some(stage)) = (first, &lobe_stage) {
                    // SAFETY: `cmd` is recording; both buffers outlive the wait.
                    unsafe { stage.record_copy(cmd, 0, &lobe_buf, 0, nl) }?;
                    uploaded = true;
                }
                for (buffer, stage) in xyz.iter().zip(&xyz_stage) {
                    if let Some(stage) = stage {
                        // SAFETY: as above; the previous chunk's reads finished before its fence
                        // was waited on.
                        unsafe { stage.record_copy(cmd, 0, buffer, 0, 4 * count4) }?;
                        uploaded = true;
                    }
                }
                if uploaded {
                    memory_barrier(self, cmd, TRANSFER_WRITE, SHADER_READ);
                }
                if let Some(t) = &timer {
                    t.begin(self, cmd);
                }
                let groups = count4.div_ceil(wg) as u32;
                let range = Range {
                    count: count4 as u32,
                    base: 0,
                };
                // SAFETY: `cmd` is recording on this device; buffers and bindings outlive the
                // wait; the kernel writes vec4s [0, count4 * nl) of the chunk-sized output.
                unsafe { bindings.record_groups(cmd, [groups, 1, 1], range) }?;
                if let Some(t) = &timer {
                    t.end(self, cmd);
                }
                match &out_stage {
                    Some(stage) => {
                        memory_barrier(self, cmd, SHADER_WRITE, TRANSFER_READ);
                        // SAFETY: as above.
                        unsafe { out_buf.record_copy(cmd, 0, stage, 0, 4 * count4 * nl) }?;
                        memory_barrier(self, cmd, TRANSFER_WRITE, HOST_READ);
                    }
                    None => memory_barrier(self, cmd, SHADER_WRITE, HOST_READ),
                }
                Ok(())
            })?;
            if let (Some(t), Some(total)) = (&timer, total.as_mut()) {
                *total += t.elapsed(self)?;
            }
            let out = out_stage
                .as_ref()
                .unwrap_or(&out_buf)
                .read(0, 4 * count4 * nl)?;
            for (l, row) in out.chunks_exact(4 * count4).enumerate() {
                values[l * n + start..l * n + end].copy_from_slice(&row[..count]);
            }
        }
        drop(bindings);
        Ok(Timed {
            value: values,
            device_time: total,
        })
    }
}

#[cfg(all(test, feature = "loader"))]
mod tests {
    use super::*;
    use crate::math::Frame;

    #[test]
    fn chunked_eval_dirs_equals_one_chunk() {
        let Some(ctx) = crate::gpu::context::test_context("chunked_eval_dirs_equals_one_chunk")
        else {
            return;
        };
        let lobes: Vec<Asg<f32>> = (0..3)
            .map(|i| {
                let z = Vec3::new(0.1 * i as f32, 0.2, 0.9).normalize();
                let frame = Frame::from_axis(z).unwrap();
                Asg::new(frame, 2.0 + i as f32, 5.0, 1.5).unwrap()
            })
            .collect();
        let dirs: Vec<Vec3<f32>> = (0..1000)
            .map(|i| {
                let t = i as f32 * 0.013;
                Vec3::new(t.cos() * 0.4, t.sin() * 0.4, 1.0).normalize()
            })
            .collect();
        let whole = ctx.eval_dirs_chunked(&lobes, &dirs, usize::MAX).unwrap();
        // 97 rounds up to 100 directions per chunk: 10 chunks, the last one padded.
        let chunked = ctx.eval_dirs_chunked(&lobes, &dirs, 97).unwrap();
        assert_eq!(whole.value, chunked.value);
        assert_eq!(whole.value.len(), 3000);
        assert!(whole.value.iter().any(|&v| v > 0.1));
        assert!(
            ctx.validation_log().is_empty(),
            "{:?}",
            ctx.validation_log().messages()
        );
    }
}

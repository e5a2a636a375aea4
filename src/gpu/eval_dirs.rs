//! Bulk ASG evaluation of few lobes against many directions:
//! `values[l * n + i] = asg_eval(lobes[l], dirs[i])` (`glsl/eval_dirs.comp`, the device twin of
//! [`crate::math::lobe::asg_eval`], the same GLSL function as [`super::ops::Eval`]).
//!
//! Fewer bytes and memory operations per element than the element-wise eval: the lobes are bound
//! once and stay in cache, the directions travel as three `f32` arrays (structure of arrays, 12
//! bytes per direction instead of a 16-byte `vec4`), read four at a time as `rgba32f` texels
//! of uniform texel buffers ([`KernelSpec::texels`]: on lavapipe a texel fetch is one gather, a
//! storage-buffer load at a per-invocation address a loop over the SIMD lanes) and written as
//! `vec4`s, sixteen directions per invocation, one dispatch per lobe with the lobe's index in
//! the push constants (a uniform load). One lobe against `n` directions moves 16 bytes per
//! value (12 in, 4 out) instead of 68. Exactly the same f32 inputs reach `asg_eval`, so the
//! values are bitwise those of [`Context::eval`] with each lobe repeated.
//!
//! It runs on the same chunked dispatch as the operators ([`super::run`]) but is not an
//! [`super::Op`]: it is not element-wise (one input is bound whole, the output is lobes ×
//! directions, one invocation covers sixteen directions), so it has no `bindings`/`record`
//! form.

use ash::vk;

use super::context::Context;
use super::kernel::{Bindings, KernelSpec};
use super::layout::{packed, DispatchRange, GpuAsg, Source};
use super::run::{timed, Chunk, Chunks, Grid, Input, MAX_CHUNK_ELEMENTS};
use super::shaders;
use super::timing::Timed;
use crate::error::{Error, Result};
use crate::math::{Asg, Vec3};

/// `glsl/eval_dirs.comp`: bindings 0 = [`GpuAsg`] lobes (all of them), 1/2/3 = x, y, z of the
/// directions as texels of four directions (uniform texel buffers), 4 = values (`vec4`s,
/// lobe-major). Dispatched with [`Bindings::record_groups`], once per lobe: one invocation per
/// sixteen directions.
pub const EVAL_DIRS_KERNEL: KernelSpec = KernelSpec::new(
    "eval_dirs",
    shaders::EVAL_DIRS,
    &[core::mem::size_of::<GpuAsg>() as u32, 16, 16, 16, 16],
)
.with_texels(&[1, 2, 3]);

/// Directions per invocation of the kernel (four texels of four).
const PER_INVOCATION: usize = 16;

/// One coordinate of the directions as an `f32` array, padded to a whole number of
/// [`PER_INVOCATION`] with 0 (the direction (0, 0, 0), whose value is 0 and discarded).
struct Axis<'s> {
    dirs: &'s [Vec3<f32>],
    axis: usize,
}

impl Source for Axis<'_> {
    fn len(&self) -> usize {
        self.dirs.len()
    }
    fn stride(&self) -> usize {
        4
    }
    fn pack(&self, start: usize, end: usize, out: &mut Vec<u8>) {
        out.clear();
        for v in &self.dirs[start..end] {
            let c = match self.axis {
                0 => v.x,
                1 => v.y,
                _ => v.z,
            };
            out.extend_from_slice(&c.to_ne_bytes());
        }
        out.resize(4 * (end - start).next_multiple_of(PER_INVOCATION), 0);
    }
}

/// Directions in chunks of a multiple of [`PER_INVOCATION`], `lobes` values each, one
/// invocation per [`PER_INVOCATION`] directions, one dispatch per lobe.
struct Directions {
    lobes: usize,
    workgroup: usize,
}

impl Grid for Directions {
    fn output_len(&self, units: usize) -> usize {
        units.next_multiple_of(PER_INVOCATION) * self.lobes
    }
    unsafe fn record(&self, b: &Bindings, cmd: vk::CommandBuffer, at: Chunk) -> Result<()> {
        let invocations = at.units.div_ceil(PER_INVOCATION);
        let groups = invocations.div_ceil(self.workgroup) as u32;
        for l in 0..self.lobes {
            let range = DispatchRange {
                count: invocations as u32,
                base: l as u32,
            };
            // SAFETY: forwarded caller contract; lobe l's dispatch writes the vec4s
            // [4 l invocations, 4 (l + 1) invocations) of the chunk-sized output.
            unsafe { b.record_groups(cmd, [groups, 1, 1], range) }?;
        }
        Ok(())
    }
}

impl Context {
    /// Every lobe at every direction: `values[l * dirs.len() + i] = G_l(dirs[i])` (lobe-major),
    /// on the device, in f32 (the probe case: few lobes, millions of directions). Meant for few
    /// lobes (each invocation loops over all of them); at most `maxStorageBufferRange / 64`.
    /// Same values as [`Context::eval`] with each lobe repeated.
    ///
    /// Errors: [`Error::Batch`] for no lobes or no directions, or more values than `u32`
    /// indices; device errors.
    pub fn eval_directions(&self, lobes: &[Asg<f32>], dirs: &[Vec3<f32>]) -> Result<Vec<f32>> {
        self.eval_directions_timed(lobes, dirs).map(|t| t.value)
    }

    /// As [`Context::eval_directions`], with the device time of the dispatches and the wall
    /// time of the whole call.
    pub fn eval_directions_timed(
        &self,
        lobes: &[Asg<f32>],
        dirs: &[Vec3<f32>],
    ) -> Result<Timed<Vec<f32>>> {
        self.eval_directions_chunked(lobes, dirs, MAX_CHUNK_ELEMENTS)
    }

    fn eval_directions_chunked(
        &self,
        lobes: &[Asg<f32>],
        dirs: &[Vec3<f32>],
        max_chunk: usize,
    ) -> Result<Timed<Vec<f32>>> {
        timed(self.device(), |d| {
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
            // Directions per chunk: a multiple of PER_INVOCATION, the output within
            // maxStorageBufferRange, the texels within maxTexelBufferElements, the groups within
            // maxComputeWorkGroupCount[0].
            let per = PER_INVOCATION;
            let limit = (range / 4 / nl)
                .min(4 * self.info().max_texel_buffer_elements as usize)
                .min(max_groups.saturating_mul(wg).saturating_mul(per));
            let chunk = n
                .min(max_chunk)
                .min(limit)
                .next_multiple_of(per)
                .min(limit / per * per)
                .max(per);
            let grid = Directions {
                lobes: nl,
                workgroup: wg,
            };
            let chunks = Chunks {
                units: n,
                size: chunk,
            };
            let lobe_source = packed::<_, GpuAsg>(lobes);
            let axes = [0, 1, 2].map(|axis| Axis { dirs, axis });
            let inputs = [
                Input::Whole(&lobe_source),
                Input::Chunked(&axes[0]),
                Input::Chunked(&axes[1]),
                Input::Chunked(&axes[2]),
            ];
            let mut values = vec![0.0f32; n * nl];
            d.run::<f32>(kernel, &inputs, chunks, &grid, &mut |first, count, out| {
                for (l, row) in out
                    .chunks_exact(count.next_multiple_of(PER_INVOCATION))
                    .enumerate()
                {
                    values[l * n + first..l * n + first + count].copy_from_slice(&row[..count]);
                }
                Ok(())
            })?;
            Ok(values)
        })
    }
}

#[cfg(all(test, feature = "loader"))]
mod tests {
    use super::*;
    use crate::gpu::ops::Eval;
    use crate::math::Frame;

    /// The element-wise eval ([`Context::run`]'s chunking) and eval over directions give the
    /// same values in one chunk and in many (97 elements; 97 rounds up to 112 directions: 9
    /// chunks, the last one padded).
    #[test]
    fn chunked_evals_equal_one_chunk() {
        let Some(ctx) = crate::gpu::test_context("chunked_evals_equal_one_chunk") else {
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
        let whole = ctx.run_chunks(&Eval, (&lobes, &dirs), usize::MAX).unwrap();
        let chunked = ctx.run_chunks(&Eval, (&lobes, &dirs), 97).unwrap();
        assert_eq!(whole.value, chunked.value);
        assert!(whole.value.iter().any(|&v| v > 0.1));

        let few = &lobes[..3];
        let whole = ctx.eval_directions_chunked(few, &dirs, usize::MAX).unwrap();
        let chunked = ctx.eval_directions_chunked(few, &dirs, 97).unwrap();
        assert_eq!(whole.value, chunked.value);
        assert_eq!(whole.value.len(), 3000);
        assert!(whole.value.iter().any(|&v| v > 0.1));
        crate::gpu::assert_validation_clean(&ctx);
    }
}

//! The light loop of the ASG shading on the device: `Σ_k ⟨G_i, H_{k,c}⟩` per colour channel `c`
//! for many lobes `G_i` against a few lights bound whole (`glsl/light_loop.comp`, the device
//! twin of [`crate::math::inner::inner_asg_rgb_sgs`]: [`crate::math::inner::inner_asg_sg_paper`]
//! summed per channel in light order, as the CPU shading's light loop does). Lobes and lights travel as `rgba32f` texels of uniform texel
//! buffers ([`KernelSpec::texels`]): on lavapipe the lights' loop index is a per-invocation
//! address to its storage-buffer loads (a loop over the SIMD lanes), not to a texel fetch.
//!
//! Like [`Context::eval_directions`] it runs on the chunked dispatch ([`super::run`]) but is not
//! an [`super::Op`]: one input is bound whole.

use ash::vk;

use super::context::Context;
use super::kernel::{Bindings, KernelSpec};
use super::layout::{packed, DispatchRange, GpuAsg};
use super::op::check_elementwise;
use super::run::{timed, Chunk, Chunks, Grid, Input, MAX_CHUNK_ELEMENTS};
use super::shaders;
use super::timing::Timed;
use crate::error::{Error, Result};
use crate::math::inner::channels_share_lobe;
use crate::math::{Asg, Sg};

/// `glsl/light_loop.comp`: bindings 0 = [`GpuAsg`] lobes (texels), 1 = [`GpuLight`] lights
/// (texels, bound whole), 2 = `[f32; 4]` RGB0 per lobe; constant 1 = 1 where every
/// light's SGs share axis and bandwidth.
pub const LIGHT_LOOP_KERNEL: KernelSpec = KernelSpec::new(
    "light_loop",
    shaders::LIGHT_LOOP,
    &[
        core::mem::size_of::<GpuAsg>() as u32,
        core::mem::size_of::<GpuLight>() as u32,
        16,
    ],
)
.with_texels(&[0, 1]);

/// One light as the kernel reads it (4 rgba32f texels, 64 bytes): the red SG's axis and
/// bandwidth, the three channels' `log c`, then the green and blue SGs' axes and bandwidths. A
/// light whose channels share axis and bandwidth (a fitted light) is read from its first two
/// texels only.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuLight {
    /// Red: axis `p` and bandwidth `ν`.
    pub p_nu_r: [f32; 4],
    /// `[log c_r, log c_g, log c_b, 0]`.
    pub log_c: [f32; 4],
    /// Green: axis and bandwidth.
    pub p_nu_g: [f32; 4],
    /// Blue: axis and bandwidth.
    pub p_nu_b: [f32; 4],
}

impl From<&[Sg<f32>; 3]> for GpuLight {
    fn from([r, g, b]: &[Sg<f32>; 3]) -> Self {
        let p_nu = |s: &Sg<f32>| {
            let p = s.axis();
            [p.x, p.y, p.z, s.nu()]
        };
        Self {
            p_nu_r: p_nu(r),
            log_c: [r.log_c(), g.log_c(), b.log_c(), 0.0],
            p_nu_g: p_nu(g),
            p_nu_b: p_nu(b),
        }
    }
}

/// Texels per light.
const LIGHT_TEXELS: usize = core::mem::size_of::<GpuLight>() / 16;

/// One invocation per lobe, dispatched with [`Bindings::record_groups`] (the lights' binding
/// holds fewer elements than a chunk, so not [`Bindings::record`]'s capacity check).
struct PerLobe {
    workgroup: usize,
}

impl Grid for PerLobe {
    fn output_len(&self, units: usize) -> usize {
        units
    }
    unsafe fn record(&self, b: &Bindings, cmd: vk::CommandBuffer, at: Chunk) -> Result<()> {
        let groups = at.units.div_ceil(self.workgroup) as u32;
        let range = DispatchRange {
            count: at.units as u32,
            base: 0,
        };
        // SAFETY: forwarded caller contract; the kernel writes elements [0, units) of the
        // chunk-sized output.
        unsafe { b.record_groups(cmd, [groups, 1, 1], range) }
    }
}

impl Context {
    /// `Σ_k ⟨lobes[i], lights[k][c]⟩` per channel `c` (RGB) for every lobe, on the device, in
    /// f32, by the paper's route ([`crate::math::inner::inner_asg_sg_paper`] per light and
    /// channel, summed in light order): the shading's light loop. A light is one SG per channel.
    ///
    /// Errors: [`Error::Batch`] for no lobes or no lights, or more lights than one texel-buffer
    /// binding holds; [`Error::OutOfDomain`] naming the first lobe where a channel has no
    /// finite value (as the CPU twin errs); device errors.
    ///
    /// The GLSL function's Rust twin is [`crate::math::inner::inner_asg_rgb_sgs`];
    /// [`crate::bulk::Bulk::inner_asg_rgb_sgs`] is the same loop on the CPU's vector units.
    ///
    /// ```no_run
    /// use asg::gpu::Context;
    /// use asg::{Asg, Frame, Sg, Vec3};
    ///
    /// let ctx = Context::new()?;
    /// let z = Vec3::new(0.0, 0.0, 1.0);
    /// let lobes = vec![Asg::new(Frame::from_unit_axis(z), 30.0, 8.0, 1.0)?; 4096];
    /// let sky = [1.0, 0.9, 0.8].map(|c| Sg::new(z, 40.0, c).unwrap());
    /// let rgb: Vec<[f32; 3]> = ctx.inner_asg_rgb_sgs(&lobes, &[sky])?;
    /// assert_eq!(rgb.len(), 4096);
    /// # Ok::<(), asg::Error>(())
    /// ```
    pub fn inner_asg_rgb_sgs(
        &self,
        lobes: &[Asg<f32>],
        lights: &[[Sg<f32>; 3]],
    ) -> Result<Vec<[f32; 3]>> {
        self.inner_asg_rgb_sgs_timed(lobes, lights).map(|t| t.value)
    }

    /// As [`Context::inner_asg_rgb_sgs`], with the device time of the dispatches and the wall
    /// time of the whole call.
    pub fn inner_asg_rgb_sgs_timed(
        &self,
        lobes: &[Asg<f32>],
        lights: &[[Sg<f32>; 3]],
    ) -> Result<Timed<Vec<[f32; 3]>>> {
        self.inner_asg_rgb_sgs_chunked(lobes, lights, MAX_CHUNK_ELEMENTS)
    }

    fn inner_asg_rgb_sgs_chunked(
        &self,
        lobes: &[Asg<f32>],
        lights: &[[Sg<f32>; 3]],
        max_chunk: usize,
    ) -> Result<Timed<Vec<[f32; 3]>>> {
        timed(self.device(), |d| {
            let name = LIGHT_LOOP_KERNEL.name;
            let n = check_elementwise(name, &["lobes"], &[lobes.len()])?;
            let texels = self.info().max_texel_buffer_elements as usize;
            if lights.is_empty() || lights.len() > texels / LIGHT_TEXELS {
                return Err(Error::Batch(format!(
                    "{name}: {} lights outside 1..={} ({LIGHT_TEXELS} texels each, \
                 maxTexelBufferElements = {texels})",
                    lights.len(),
                    texels / LIGHT_TEXELS
                )));
            }
            let wg = self.workgroup_size() as usize;
            let max_groups = self.info().max_compute_work_group_count[0] as usize;
            // Fitted lights share axis and bandwidth over the channels: the kernel's SHARED_AXES
            // form, the same values with the convolution's shared part computed once per light.
            let shared = lights.iter().all(channels_share_lobe);
            let kernel = self.kernel(
                LIGHT_LOOP_KERNEL,
                &[self.workgroup_size(), u32::from(shared)],
            )?;
            let range = self.info().max_storage_buffer_range as usize;
            let chunk = n
                .min(max_chunk)
                .min(texels / 3)
                .min(range / 16)
                .min(max_groups.saturating_mul(wg))
                .max(1);
            let lobe_source = packed::<_, GpuAsg>(lobes);
            let light_source = packed::<_, GpuLight>(lights);
            let inputs = [Input::Chunked(&lobe_source), Input::Whole(&light_source)];
            let mut values = Vec::with_capacity(n);
            let mut bad = None;
            d.run::<[f32; 4]>(
                kernel,
                &inputs,
                Chunks {
                    units: n,
                    size: chunk,
                },
                &PerLobe { workgroup: wg },
                &mut |first, count, out| {
                    for (k, v) in out[..count].iter().enumerate() {
                        if bad.is_none() && !v[..3].iter().all(|x| x.is_finite()) {
                            bad = Some((first + k, *v));
                        }
                        values.push([v[0], v[1], v[2]]);
                    }
                    Ok(())
                },
            )?;
            if let Some((i, v)) = bad {
                return Err(Error::OutOfDomain {
                    method: "inner/asg-rgb-sgs",
                    why: format!(
                    "lobe {i}: the device found no finite value ({:?}); the CPU twin errs there \
                     too",
                    &v[..3]
                ),
                });
            }
            Ok(values)
        })
    }
}

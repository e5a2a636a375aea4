//! The G-buffer pass ([`GbufferPass`]) under fault injection: its set-up (the three tables, the
//! set and pipeline layouts, the descriptor pool and set, the pipeline), a frame recorded into
//! the library's own command buffer, an update that builds a second pipeline (another SG count)
//! and grows the SG table, and a second frame — every creation of them failing in turn
//! ([`super::fail_each_creation`]), with the pass's objects in [`Context::usage`] while it
//! lives. The test's own images, their memory and views and its two transfer buffers are made
//! before counting starts (the host's objects in an engine).

use ash::vk;

use super::{fail_each_creation, held, Call};
use crate::gpu::{assert_validation_clean, test_context, Buffer, Context, Usage};
use crate::math::warp::WarpMethod;
use crate::math::Vec3;
use crate::render::gbuffer::{GbufferImages, GbufferPass, GBUFFER_FORMAT};
use crate::render::prepare;
use crate::render::scene::{Light, Scene};
use crate::render::sgfit::RgbSg;

const W: u32 = 12;
const H: u32 = 8;
const TEXELS: usize = (W * H) as usize;

fn color_range() -> vk::ImageSubresourceRange {
    vk::ImageSubresourceRange {
        aspect_mask: vk::ImageAspectFlags::COLOR,
        base_mip_level: 0,
        level_count: 1,
        base_array_layer: 0,
        layer_count: 1,
    }
}

/// Four `W × H` storage images of [`GBUFFER_FORMAT`] (normal and material, tangent, position,
/// radiance) with their memory and views, made on the raw device.
struct Images<'a> {
    d: &'a ash::Device,
    parts: Vec<(vk::Image, vk::DeviceMemory, vk::ImageView)>,
}

impl<'a> Images<'a> {
    fn new(ctx: &'a Context) -> Self {
        let dev = ctx.device();
        let d = dev.raw();
        // SAFETY: a valid instance and physical device.
        let props = unsafe {
            dev.instance()
                .get_physical_device_memory_properties(dev.physical_device())
        };
        let mut images = Self {
            d,
            parts: Vec::new(),
        };
        for _ in 0..4 {
            let info = vk::ImageCreateInfo::default()
                .image_type(vk::ImageType::TYPE_2D)
                .format(GBUFFER_FORMAT)
                .extent(vk::Extent3D {
                    width: W,
                    height: H,
                    depth: 1,
                })
                .mip_levels(1)
                .array_layers(1)
                .samples(vk::SampleCountFlags::TYPE_1)
                .tiling(vk::ImageTiling::OPTIMAL)
                .usage(
                    vk::ImageUsageFlags::STORAGE
                        | vk::ImageUsageFlags::TRANSFER_SRC
                        | vk::ImageUsageFlags::TRANSFER_DST,
                )
                .initial_layout(vk::ImageLayout::UNDEFINED);
            // SAFETY: valid device and create infos; destroyed in Drop.
            unsafe {
                let image = d.create_image(&info, None).unwrap();
                let req = d.get_image_memory_requirements(image);
                let ty = (0..props.memory_type_count)
                    .find(|&i| {
                        req.memory_type_bits & (1 << i) != 0
                            && props.memory_types[i as usize]
                                .property_flags
                                .contains(vk::MemoryPropertyFlags::DEVICE_LOCAL)
                    })
                    .unwrap();
                let alloc = vk::MemoryAllocateInfo::default()
                    .allocation_size(req.size)
                    .memory_type_index(ty);
                let memory = d.allocate_memory(&alloc, None).unwrap();
                d.bind_image_memory(image, memory, 0).unwrap();
                let view_info = vk::ImageViewCreateInfo::default()
                    .image(image)
                    .view_type(vk::ImageViewType::TYPE_2D)
                    .format(GBUFFER_FORMAT)
                    .subresource_range(color_range());
                let view = d.create_image_view(&view_info, None).unwrap();
                images.parts.push((image, memory, view));
            }
        }
        images
    }

    fn views(&self) -> GbufferImages {
        let v = |i: usize| self.parts[i].2;
        GbufferImages {
            normal_material: v(0),
            tangent: v(1),
            position: v(2),
            radiance: v(3),
            width: W,
            height: H,
        }
    }
}

impl Drop for Images<'_> {
    fn drop(&mut self) {
        for &(image, memory, view) in &self.parts {
            // SAFETY: made in `new`; every frame using them was waited for.
            unsafe {
                self.d.destroy_image_view(view, None);
                self.d.destroy_image(image, None);
                self.d.free_memory(memory, None);
            }
        }
    }
}

/// The G-buffer's three input images, texel by texel: normals tilted over the image, material
/// indices 0–2 with a pixel of no surface (−1) and one beyond the table (3), tangents along x,
/// positions on the plane z = 0.
fn texels() -> Vec<[f32; 4]> {
    let mut out = vec![[0.0; 4]; 3 * TEXELS];
    for y in 0..H {
        for x in 0..W {
            let i = (y * W + x) as usize;
            let (u, v) = (x as f32 / W as f32 - 0.5, y as f32 / H as f32 - 0.5);
            let m = match i % 11 {
                5 => -1.0,
                7 => 3.0,
                k => (k % 3) as f32,
            };
            out[i] = [0.6 * u, 0.6 * v, 1.0, m];
            out[TEXELS + i] = [1.0, 0.0, 0.3 * u, 0.0];
            out[2 * TEXELS + i] = [2.0 * u, 2.0 * v, 0.0, 1.0];
        }
    }
    out
}

/// A barrier on the images `which` (indices), each from layout `old` to `new`, from (`src`,
/// `src_access`) to (`dst`, `dst_access`).
///
/// # Safety
/// `cmd` is recording on the images' device.
unsafe fn barrier(
    d: &ash::Device,
    cmd: vk::CommandBuffer,
    images: &Images,
    which: &[(usize, vk::ImageLayout, vk::ImageLayout)],
    (src, src_access): (vk::PipelineStageFlags, vk::AccessFlags),
    (dst, dst_access): (vk::PipelineStageFlags, vk::AccessFlags),
) {
    let barriers: Vec<_> = which
        .iter()
        .map(|&(k, old, new)| {
            vk::ImageMemoryBarrier::default()
                .src_access_mask(src_access)
                .dst_access_mask(dst_access)
                .old_layout(old)
                .new_layout(new)
                .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .image(images.parts[k].0)
                .subresource_range(color_range())
        })
        .collect();
    // SAFETY: per the caller contract.
    unsafe {
        d.cmd_pipeline_barrier(
            cmd,
            src,
            dst,
            vk::DependencyFlags::empty(),
            &[],
            &[],
            &barriers,
        )
    };
}

/// One frame on the library's submission path (a command buffer and a fence: two counted
/// creations): the inputs copied in from `input`, the pass recorded, the radiance copied to
/// `out`; the radiance as bits.
fn frame(
    ctx: &Context,
    pass: &GbufferPass,
    images: &Images,
    input: &Buffer<[f32; 4]>,
    out: &Buffer<[f32; 4]>,
) -> crate::Result<Vec<u32>> {
    use vk::{AccessFlags as A, PipelineStageFlags as S};
    let d = ctx.device().raw();
    let region = |texel: usize| {
        vk::BufferImageCopy::default()
            .buffer_offset((texel * 16) as u64)
            .image_subresource(vk::ImageSubresourceLayers {
                aspect_mask: vk::ImageAspectFlags::COLOR,
                mip_level: 0,
                base_array_layer: 0,
                layer_count: 1,
            })
            .image_extent(vk::Extent3D {
                width: W,
                height: H,
                depth: 1,
            })
    };
    use vk::ImageLayout as L;
    let inputs = |old, new| [(0, old, new), (1, old, new), (2, old, new)];
    ctx.device()
        .submit_and_wait(&|| "a G-buffer test frame".into(), |cmd| {
            // SAFETY: `cmd` is recording; the images, buffers and pass are alive until the
            // wait ends; the barriers order the copies, the pass and the readback.
            unsafe {
                let top = (S::TOP_OF_PIPE, A::empty());
                let copy_in = (S::TRANSFER, A::TRANSFER_WRITE);
                let to_copy = inputs(L::UNDEFINED, L::TRANSFER_DST_OPTIMAL);
                barrier(d, cmd, images, &to_copy, top, copy_in);
                for k in 0..3 {
                    let (image, r) = (images.parts[k].0, [region(k * TEXELS)]);
                    let dst = L::TRANSFER_DST_OPTIMAL;
                    d.cmd_copy_buffer_to_image(cmd, input.raw(), image, dst, &r);
                }
                let shade = (S::COMPUTE_SHADER, A::SHADER_READ | A::SHADER_WRITE);
                let to_shade = inputs(L::TRANSFER_DST_OPTIMAL, L::GENERAL);
                barrier(d, cmd, images, &to_shade, copy_in, shade);
                barrier(d, cmd, images, &[(3, L::UNDEFINED, L::GENERAL)], top, shade);
                pass.record(cmd, [0.3, -2.0, 3.0])?;
                let copy_out = (S::TRANSFER, A::TRANSFER_READ);
                let to_read = [(3, L::GENERAL, L::TRANSFER_SRC_OPTIMAL)];
                barrier(d, cmd, images, &to_read, shade, copy_out);
                let (src, r) = (L::TRANSFER_SRC_OPTIMAL, [region(0)]);
                d.cmd_copy_image_to_buffer(cmd, images.parts[3].0, src, out.raw(), &r);
                let host = [vk::MemoryBarrier::default()
                    .src_access_mask(A::TRANSFER_WRITE)
                    .dst_access_mask(A::HOST_READ)];
                let flags = vk::DependencyFlags::empty();
                d.cmd_pipeline_barrier(cmd, S::TRANSFER, S::HOST, flags, &host, &[], &[]);
            }
            Ok(())
        })?;
    Ok(out
        .read(0, TEXELS)?
        .into_iter()
        .flatten()
        .map(f32::to_bits)
        .collect())
}

#[test]
fn every_creation_of_the_gbuffer_pass_and_a_frame_can_fail_without_a_leak() {
    let Some(ctx) =
        test_context("every_creation_of_the_gbuffer_pass_and_a_frame_can_fail_without_a_leak")
    else {
        return;
    };
    let images = Images::new(&ctx);
    let mut input = Buffer::upload(&ctx, 3 * TEXELS, "test G-buffer texels").unwrap();
    input.write(0, &texels()).unwrap();
    let out = Buffer::readback(&ctx, TEXELS, "test radiance").unwrap();
    let prepared = prepare(&Scene::default_scene(1, 1)).unwrap();
    let sg = |x: f64, nu: f64| RgbSg::new(Vec3::new(x, 0.3, 1.0).normalize(), nu, [0.9, 0.8, 0.7]);
    let sgs = [sg(0.0, 2.0), sg(0.5, 40.0), sg(-0.4, 300.0), sg(0.1, 9.0)].map(Result::unwrap);
    let lights = [Light {
        direction: [0.0, 0.6, 0.8],
        radiance: [2.0, 1.5, 1.0],
    }];
    let views = images.views();

    // What the pass holds while it lives: its 3 tables, 1 pool, 2 layouts, 1 pipeline.
    let (base, bytes) = held(&ctx);
    let pass = GbufferPass::new(
        &ctx,
        &views,
        &prepared,
        &sgs[..2],
        &lights,
        WarpMethod::Full,
    );
    let (alive, _) = held(&ctx);
    let grown = |u: &Usage| {
        (
            u.buffers - base.buffers,
            u.allocations - base.allocations,
            u.descriptor_pools - base.descriptor_pools,
            u.descriptor_set_layouts - base.descriptor_set_layouts,
            u.pipeline_layouts - base.pipeline_layouts,
            u.pipelines - base.pipelines,
        )
    };
    assert_eq!(
        grown(&alive),
        (3, 3, 1, 1, 1, 1),
        "{alive:?} against {base:?}"
    );
    drop(pass.unwrap());
    assert_eq!(held(&ctx), (base, bytes), "the pass dropped");

    let call: Call = Box::new(|c| {
        let mut pass =
            GbufferPass::new(c, &views, &prepared, &sgs[..2], &lights, WarpMethod::Full)?;
        let mut bits = frame(c, &pass, &images, &input, &out)?;
        // Four SG lobes instead of two: another specialisation and a larger SG table.
        pass.update_lights(&sgs, &lights)?;
        assert_eq!(pass.pipelines_created(), 2);
        bits.extend(frame(c, &pass, &images, &input, &out)?);
        Ok(bits)
    });
    let n = fail_each_creation(&ctx, "G-buffer pass", &call);
    // The pass's own 8 (3 tables, 2 layouts, pool, set, pipeline), the frames' 2 each (a
    // command buffer, a fence), the update's 2 (a pipeline, a table); where the tables are
    // staged their writes add their own.
    assert!(n >= 14, "only {n} creations counted");
    let shaded = call(&ctx).unwrap();
    let lit = shaded.chunks(4).filter(|t| f32::from_bits(t[3]) == 1.0);
    assert!(lit.count() > TEXELS, "both frames shade most texels");
    eprintln!("G-buffer pass, a frame, an update, a frame: failed creations k = 1..={n}; 0 leaks");
    drop(call);
    drop((input, out, images));
    assert_validation_clean(&ctx);
}

//! The Vulkan objects of the G-buffer pass and the gpu layer's buffers it uses: the descriptor
//! set and pipeline layouts, the compute pipeline of `glsl/gbuffer.comp`, and the host-visible
//! buffers behind the material, SG and light tables.

use ash::vk;
use bytemuck::Pod;

use super::layout::{GbufferPush, BUFFER_BINDINGS, IMAGE_BINDINGS};
use crate::error::{vk_error, Result};
use crate::gpu::{compute_pipeline, pipeline_layout, shaders, Buffer, Context};

/// A host-visible storage buffer holding `items` (one zeroed placeholder when there are none:
/// the kernel's loop bound is then 0 and never reads it).
pub(super) fn filled<'a, T: Pod>(
    ctx: &'a Context,
    items: &[T],
    name: &str,
) -> Result<Buffer<'a, T>> {
    let mut buf = Buffer::upload(ctx, items.len().max(1), name)?;
    fill(ctx, &mut buf, items, name)?;
    Ok(buf)
}

/// Writes `items` into `buf` in place, or into a new, larger buffer when they do not fit.
pub(super) fn fill<'a, T: Pod>(
    ctx: &'a Context,
    buf: &mut Buffer<'a, T>,
    items: &[T],
    name: &str,
) -> Result<()> {
    if items.len() > buf.len() {
        *buf = Buffer::upload(ctx, items.len(), name)?;
    }
    if items.is_empty() {
        buf.write(0, &[T::zeroed()])
    } else {
        buf.write(0, items)
    }
}

pub(super) type Layouts = (
    vk::DescriptorSetLayout,
    vk::PipelineLayout,
    vk::DescriptorPool,
    vk::DescriptorSet,
);

/// The set layout (bindings 0–3 storage images, 4–6 storage buffers), the pipeline layout (push
/// constants [`GbufferPush`]) and one set in its own pool.
pub(super) fn create_layouts(ctx: &Context) -> Result<Layouts> {
    let d = ctx.device().raw();
    let binding = |b: u32, ty| {
        vk::DescriptorSetLayoutBinding::default()
            .binding(b)
            .descriptor_type(ty)
            .descriptor_count(1)
            .stage_flags(vk::ShaderStageFlags::COMPUTE)
    };
    let bindings: Vec<_> = (0..IMAGE_BINDINGS)
        .map(|b| binding(b, vk::DescriptorType::STORAGE_IMAGE))
        .chain(
            (IMAGE_BINDINGS..IMAGE_BINDINGS + BUFFER_BINDINGS)
                .map(|b| binding(b, vk::DescriptorType::STORAGE_BUFFER)),
        )
        .collect();
    let set_info = vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings);
    // SAFETY: valid device, create infos referring to locals; each object is destroyed on the
    // error paths below or by the pass.
    let set_layout = unsafe { d.create_descriptor_set_layout(&set_info, None) }
        .map_err(vk_error("vkCreateDescriptorSetLayout"))?;
    let pipeline_layout = match pipeline_layout(d, set_layout, size_of::<GbufferPush>()) {
        Ok(l) => l,
        Err(e) => {
            // SAFETY: unused.
            unsafe { d.destroy_descriptor_set_layout(set_layout, None) };
            return Err(e);
        }
    };
    let sizes = [
        vk::DescriptorPoolSize {
            ty: vk::DescriptorType::STORAGE_IMAGE,
            descriptor_count: IMAGE_BINDINGS,
        },
        vk::DescriptorPoolSize {
            ty: vk::DescriptorType::STORAGE_BUFFER,
            descriptor_count: BUFFER_BINDINGS,
        },
    ];
    let pool_info = vk::DescriptorPoolCreateInfo::default()
        .max_sets(1)
        .pool_sizes(&sizes);
    let destroy_layouts = || {
        // SAFETY: unused.
        unsafe {
            d.destroy_pipeline_layout(pipeline_layout, None);
            d.destroy_descriptor_set_layout(set_layout, None);
        }
    };
    // SAFETY: as above.
    let pool = match unsafe { d.create_descriptor_pool(&pool_info, None) } {
        Ok(p) => p,
        Err(r) => {
            destroy_layouts();
            return Err(vk_error("vkCreateDescriptorPool")(r));
        }
    };
    let set_layouts = [set_layout];
    let alloc = vk::DescriptorSetAllocateInfo::default()
        .descriptor_pool(pool)
        .set_layouts(&set_layouts);
    // SAFETY: the pool has room for exactly this set.
    match unsafe { d.allocate_descriptor_sets(&alloc) } {
        Ok(s) => Ok((set_layout, pipeline_layout, pool, s[0])),
        Err(r) => {
            // SAFETY: unused.
            unsafe { d.destroy_descriptor_pool(pool, None) };
            destroy_layouts();
            Err(vk_error("vkAllocateDescriptorSets")(r))
        }
    }
}

/// The compute pipeline of `glsl/gbuffer.comp` with `constants` (ids 0..), through the
/// context's pipeline cache.
pub(super) fn create_pipeline(
    ctx: &Context,
    layout: vk::PipelineLayout,
    constants: &[u32],
) -> Result<vk::Pipeline> {
    compute_pipeline(ctx.device(), shaders::GBUFFER, layout, constants)
}

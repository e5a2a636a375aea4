//! The Vulkan objects of the G-buffer pass and the gpu layer's buffers it uses: the descriptor
//! set and pipeline layouts, the compute pipeline of `glsl/gbuffer.comp` ([`PassObjects`],
//! counted in the device's [`crate::gpu::Usage`]), and the host-visible buffers behind the
//! material, SG and light tables.

use ash::vk;
use bytemuck::Pod;

use super::layout::{GbufferPush, BUFFER_BINDINGS, IMAGE_BINDINGS};
use crate::error::{vk_error, Result};
use crate::gpu::{compute_pipeline, pipeline_layout, shaders, Buffer, Context, Device, Kind};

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

/// The pass's own Vulkan objects: the set layout (bindings 0–3 storage images, 4–6 storage
/// buffers), the pipeline layout (push constants [`GbufferPush`]), one descriptor set in its own
/// pool, and the compute pipeline of `glsl/gbuffer.comp`. Each is made through the device's
/// counted creations (`Device::fault`, the unit tests' injection point) and counted in
/// [`crate::gpu::Usage`] while it lives; dropping destroys what exists (null handles are
/// skipped) and uncounts it. Dropped only when no pending command buffer uses them (the pass's
/// contract).
pub(super) struct PassObjects<'a> {
    dev: &'a Device,
    pub(super) set_layout: vk::DescriptorSetLayout,
    pub(super) pipeline_layout: vk::PipelineLayout,
    pub(super) pool: vk::DescriptorPool,
    pub(super) set: vk::DescriptorSet,
    pub(super) pipeline: vk::Pipeline,
}

impl<'a> PassObjects<'a> {
    /// The layouts and the set; the pipeline is null until [`PassObjects::set_pipeline`].
    pub(super) fn new(ctx: &'a Context) -> Result<Self> {
        let dev = ctx.device();
        let d = dev.raw();
        // From here on `Drop` destroys what exists.
        let mut objects = Self {
            dev,
            set_layout: vk::DescriptorSetLayout::null(),
            pipeline_layout: vk::PipelineLayout::null(),
            pool: vk::DescriptorPool::null(),
            set: vk::DescriptorSet::null(),
            pipeline: vk::Pipeline::null(),
        };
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
        dev.fault("vkCreateDescriptorSetLayout")?;
        // SAFETY: valid device, create infos referring to locals; each object is destroyed by
        // `Drop`.
        objects.set_layout = unsafe { d.create_descriptor_set_layout(&set_info, None) }
            .map_err(vk_error("vkCreateDescriptorSetLayout"))?;
        dev.count_live(Kind::SetLayout);
        dev.fault("vkCreatePipelineLayout")?;
        objects.pipeline_layout = pipeline_layout(d, objects.set_layout, size_of::<GbufferPush>())?;
        dev.count_live(Kind::PipelineLayout);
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
        dev.fault("vkCreateDescriptorPool")?;
        // SAFETY: as above.
        objects.pool = unsafe { d.create_descriptor_pool(&pool_info, None) }
            .map_err(vk_error("vkCreateDescriptorPool"))?;
        dev.count_live(Kind::DescriptorPool);
        let set_layouts = [objects.set_layout];
        let alloc = vk::DescriptorSetAllocateInfo::default()
            .descriptor_pool(objects.pool)
            .set_layouts(&set_layouts);
        dev.fault("vkAllocateDescriptorSets")?;
        // SAFETY: the pool has room for exactly this set (freed with the pool).
        objects.set = unsafe { d.allocate_descriptor_sets(&alloc) }
            .map_err(vk_error("vkAllocateDescriptorSets"))?[0];
        Ok(objects)
    }

    /// Builds the compute pipeline of `glsl/gbuffer.comp` with `constants` (ids 0..) through
    /// the context's pipeline cache and puts it in place of the current one (destroyed), which
    /// stays on an error.
    pub(super) fn set_pipeline(&mut self, constants: &[u32]) -> Result<()> {
        self.dev.fault("vkCreateComputePipelines")?;
        let pipeline =
            compute_pipeline(self.dev, shaders::GBUFFER, self.pipeline_layout, constants)?;
        self.dev.count_live(Kind::Pipeline);
        self.destroy_pipeline();
        self.pipeline = pipeline;
        Ok(())
    }

    fn destroy_pipeline(&mut self) {
        if self.pipeline != vk::Pipeline::null() {
            // SAFETY: created here; no pending command buffer uses it (the pass's contract).
            unsafe { self.dev.raw().destroy_pipeline(self.pipeline, None) };
            self.dev.count_destroyed(Kind::Pipeline);
            self.pipeline = vk::Pipeline::null();
        }
    }
}

impl Drop for PassObjects<'_> {
    fn drop(&mut self) {
        self.destroy_pipeline();
        let (dev, d) = (self.dev, self.dev.raw());
        // SAFETY: created here; no pending command buffer uses them (the pass's contract);
        // destroying the pool frees the set.
        unsafe {
            if self.pool != vk::DescriptorPool::null() {
                d.destroy_descriptor_pool(self.pool, None);
                dev.count_destroyed(Kind::DescriptorPool);
            }
            if self.pipeline_layout != vk::PipelineLayout::null() {
                d.destroy_pipeline_layout(self.pipeline_layout, None);
                dev.count_destroyed(Kind::PipelineLayout);
            }
            if self.set_layout != vk::DescriptorSetLayout::null() {
                d.destroy_descriptor_set_layout(self.set_layout, None);
                dev.count_destroyed(Kind::SetLayout);
            }
        }
    }
}

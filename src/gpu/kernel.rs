//! Compute kernels: a pipeline built from embedded SPIR-V with specialization constants
//! (constant 0 is always the workgroup size), a descriptor set layout of N storage buffers (some
//! of which a kernel may read as uniform texel buffers instead: [`KernelSpec::texels`]), and
//! the [`DispatchRange`] push constants. Kernels are created lazily on first use, through the
//! device's `VkPipelineCache`, kept in a [`KernelCache`] and live as long as the context that
//! owns the cache; [`Bindings`] bind buffers to one and record its dispatches.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use ash::vk;

use super::buffer::BufferRange;
use super::device::Device;
use super::layout::DispatchRange;
use super::pending::Retired;
use super::usage::Kind;
use crate::error::{vk_error, Error, Result};

/// Static description of one `glsl/*.comp` kernel.
#[derive(Clone, Copy, Debug)]
pub struct KernelSpec {
    /// The kernel's file stem (`"eval"` for `glsl/eval.comp`).
    pub name: &'static str,
    /// Its SPIR-V (from [`super::shaders`]).
    pub spirv: &'static [u32],
    /// Byte stride of the element in each storage-buffer binding `0..N`, in binding order.
    pub strides: &'static [u32],
    /// The bindings (indices into `strides`, stride 16) the kernel reads as uniform texel
    /// buffers of [`TEXEL_FORMAT`] texels (`samplerBuffer` + `texelFetch`, one `vec4` per
    /// texel) instead of storage buffers; the others are storage buffers. On lavapipe a
    /// storage-buffer load at a per-invocation address is a loop over the SIMD lanes, a texel
    /// fetch is not (`glsl/eval_dirs.comp`).
    pub texels: &'static [u32],
    /// Elements each invocation of [`Bindings::record`]'s dispatches covers (1 unless the
    /// kernel says otherwise): a dispatch of `count` elements has `⌈count / per_invocation⌉`
    /// invocations, invocation `k` taking elements `k + j ⌈count / per_invocation⌉`.
    pub per_invocation: u32,
}

/// The format of every texel-buffer binding ([`KernelSpec::texels`]): four `f32` per texel.
pub const TEXEL_FORMAT: vk::Format = vk::Format::R32G32B32A32_SFLOAT;

/// Bytes per texel of [`TEXEL_FORMAT`].
const TEXEL_BYTES: u64 = 16;

impl KernelSpec {
    /// The kernel `name` (its name in errors and in the kernel cache) of `spirv`, with the
    /// element strides of its bindings in binding order, all of them storage buffers.
    pub const fn new(name: &'static str, spirv: &'static [u32], strides: &'static [u32]) -> Self {
        Self {
            name,
            spirv,
            strides,
            texels: &[],
            per_invocation: 1,
        }
    }

    /// The same kernel with the bindings `texels` read as uniform texel buffers.
    pub const fn with_texels(self, texels: &'static [u32]) -> Self {
        Self { texels, ..self }
    }

    /// The same kernel with `n` elements per invocation of [`Bindings::record`]'s dispatches
    /// ([`KernelSpec::per_invocation`]).
    pub const fn with_per_invocation(self, n: u32) -> Self {
        Self {
            per_invocation: n,
            ..self
        }
    }

    /// The descriptor type of binding `b`.
    fn descriptor_type(&self, b: u32) -> vk::DescriptorType {
        if self.texels.contains(&b) {
            vk::DescriptorType::UNIFORM_TEXEL_BUFFER
        } else {
            vk::DescriptorType::STORAGE_BUFFER
        }
    }
}

/// Identifies a built pipeline: kernel name and specialization constants.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub(crate) struct KernelKey {
    name: &'static str,
    constants: Vec<u32>,
}

/// A built compute pipeline and its layouts. Owned by the context's kernel cache, which
/// destroys it with the context.
#[derive(Debug)]
pub struct Kernel {
    spec: KernelSpec,
    constants: Vec<u32>,
    set_layout: vk::DescriptorSetLayout,
    pipeline_layout: vk::PipelineLayout,
    pipeline: vk::Pipeline,
}

impl Kernel {
    /// The kernel's description.
    pub fn spec(&self) -> &KernelSpec {
        &self.spec
    }
    /// Its workgroup size (specialization constant 0).
    pub fn workgroup_size(&self) -> u32 {
        self.constants[0]
    }
    /// Its specialization constants, by constant id.
    pub fn constants(&self) -> &[u32] {
        &self.constants
    }
    /// The pipeline (for hosts that record it themselves).
    pub fn pipeline(&self) -> vk::Pipeline {
        self.pipeline
    }
    /// The pipeline layout: set 0 = the buffers, push constants = [`DispatchRange`].
    pub fn pipeline_layout(&self) -> vk::PipelineLayout {
        self.pipeline_layout
    }

    /// Destroys the Vulkan objects. Only the cache calls this, once, when the device is idle.
    unsafe fn destroy(&self, device: &ash::Device) {
        // SAFETY: per the caller contract, nothing uses these objects any more.
        unsafe {
            device.destroy_pipeline(self.pipeline, None);
            device.destroy_pipeline_layout(self.pipeline_layout, None);
            device.destroy_descriptor_set_layout(self.set_layout, None);
        }
    }

    fn build(dev: &Device, spec: KernelSpec, constants: Vec<u32>) -> Result<Self> {
        let device = dev.raw();
        let bindings: Vec<_> = (0..spec.strides.len() as u32)
            .map(|b| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(b)
                    .descriptor_type(spec.descriptor_type(b))
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::COMPUTE)
            })
            .collect();
        let set_info = vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings);
        // Objects are destroyed by `Guard` unless the build gets to the end.
        let mut guard = Guard {
            device,
            set_layout: None,
            pipeline_layout: None,
        };
        // SAFETY: valid device and create info referring to locals.
        let set_layout = unsafe { device.create_descriptor_set_layout(&set_info, None) }
            .map_err(vk_error("vkCreateDescriptorSetLayout"))?;
        guard.set_layout = Some(set_layout);

        let pipeline_layout =
            pipeline_layout(device, set_layout, core::mem::size_of::<DispatchRange>())?;
        guard.pipeline_layout = Some(pipeline_layout);

        let pipeline = compute_pipeline(dev, spec.spirv, pipeline_layout, &constants)?;
        guard.set_layout = None;
        guard.pipeline_layout = None;
        drop(guard);
        Ok(Self {
            spec,
            constants,
            set_layout,
            pipeline_layout,
            pipeline,
        })
    }
}

/// Destroys the layouts of a failed kernel build.
struct Guard<'d> {
    device: &'d ash::Device,
    set_layout: Option<vk::DescriptorSetLayout>,
    pipeline_layout: Option<vk::PipelineLayout>,
}

impl Drop for Guard<'_> {
    fn drop(&mut self) {
        // SAFETY: each object was created in `Kernel::build` and is used by nothing alive.
        unsafe {
            if let Some(l) = self.pipeline_layout.take() {
                self.device.destroy_pipeline_layout(l, None);
            }
            if let Some(l) = self.set_layout.take() {
                self.device.destroy_descriptor_set_layout(l, None);
            }
        }
    }
}

/// A compute pipeline layout of one descriptor set layout and `push_bytes` of push constants
/// (the layout of every kernel here and of the G-buffer pass).
pub(crate) fn pipeline_layout(
    device: &ash::Device,
    set_layout: vk::DescriptorSetLayout,
    push_bytes: usize,
) -> Result<vk::PipelineLayout> {
    let push = [vk::PushConstantRange::default()
        .stage_flags(vk::ShaderStageFlags::COMPUTE)
        .offset(0)
        .size(push_bytes as u32)];
    let set_layouts = [set_layout];
    let info = vk::PipelineLayoutCreateInfo::default()
        .set_layouts(&set_layouts)
        .push_constant_ranges(&push);
    // SAFETY: valid device, a live set layout, the create info refers to locals.
    unsafe { device.create_pipeline_layout(&info, None) }
        .map_err(vk_error("vkCreatePipelineLayout"))
}

/// The compute pipeline of `spirv` (entry point `main`) with the specialization `constants`
/// (ids 0..) and `layout`, through the device's `VkPipelineCache`; the shader module is
/// destroyed again. For [`Kernel`]s and for passes with their own layouts
/// ([`crate::render::gbuffer`]: storage images).
pub(crate) fn compute_pipeline(
    dev: &Device,
    spirv: &[u32],
    layout: vk::PipelineLayout,
    constants: &[u32],
) -> Result<vk::Pipeline> {
    let device = dev.raw();
    let module_info = vk::ShaderModuleCreateInfo::default().code(spirv);
    // SAFETY: `spirv` is a complete SPIR-V module compiled by build.rs; destroyed below.
    let module = unsafe { device.create_shader_module(&module_info, None) }
        .map_err(vk_error("vkCreateShaderModule"))?;
    let entries: Vec<_> = (0..constants.len() as u32)
        .map(|id| vk::SpecializationMapEntry {
            constant_id: id,
            offset: id * 4,
            size: 4,
        })
        .collect();
    let specialization = vk::SpecializationInfo::default()
        .map_entries(&entries)
        .data(bytemuck::cast_slice(constants));
    let stage = vk::PipelineShaderStageCreateInfo::default()
        .stage(vk::ShaderStageFlags::COMPUTE)
        .module(module)
        .name(c"main")
        .specialization_info(&specialization);
    let info = [vk::ComputePipelineCreateInfo::default()
        .stage(stage)
        .layout(layout)];
    // SAFETY: all referenced objects are alive; the cache belongs to this device.
    let result = unsafe { device.create_compute_pipelines(dev.pipeline_cache(), &info, None) };
    // SAFETY: a module may be destroyed once its pipelines are created (or failed).
    unsafe { device.destroy_shader_module(module, None) };
    result
        .map(|p| p[0])
        .map_err(|(_, r)| Error::from_vk("vkCreateComputePipelines", r))
}

/// The built kernels of one context, by kernel name and specialization constants.
#[derive(Default)]
pub(crate) struct KernelCache(Mutex<HashMap<KernelKey, Arc<Kernel>>>);

impl KernelCache {
    /// The kernel `spec` specialised with `constants`, built on `dev` on first use. The caller
    /// checks constant 0 (the workgroup size) against the device first.
    pub(crate) fn get(
        &self,
        dev: &Device,
        spec: KernelSpec,
        constants: &[u32],
    ) -> Result<Arc<Kernel>> {
        let key = KernelKey {
            name: spec.name,
            constants: constants.to_vec(),
        };
        // Held while building, so two threads never build the same kernel twice.
        let mut cache = self.0.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(k) = cache.get(&key) {
            return Ok(Arc::clone(k));
        }
        let kernel = Arc::new(Kernel::build(dev, spec, constants.to_vec())?);
        cache.insert(key, Arc::clone(&kernel));
        Ok(kernel)
    }

    /// The number of kernels (compute pipelines) built.
    pub(crate) fn len(&self) -> usize {
        self.0.lock().unwrap_or_else(|p| p.into_inner()).len()
    }

    /// Destroys every kernel.
    ///
    /// # Safety
    /// `dev` is the device they were built on, idle, and no [`Bindings`] of them is alive.
    pub(crate) unsafe fn destroy(&mut self, dev: &Device) {
        for (_, kernel) in self.0.get_mut().unwrap_or_else(|p| p.into_inner()).drain() {
            // SAFETY: per the caller contract.
            unsafe { kernel.destroy(dev.raw()) };
        }
    }
}

/// A kernel with its buffers bound (a descriptor set in its own small pool, and a buffer view
/// per texel binding). It must stay alive until every command buffer that recorded it has
/// finished executing.
pub struct Bindings<'a> {
    dev: &'a Device,
    kernel: Arc<Kernel>,
    pool: vk::DescriptorPool,
    set: vk::DescriptorSet,
    /// Alive as long as the set that refers to them (dropped after the pool).
    _views: Views<'a>,
    capacity: u64,
}

/// The buffer views of one [`Bindings`], destroyed with it (or when its construction fails).
struct Views<'a> {
    dev: &'a Device,
    list: Vec<vk::BufferView>,
}

impl Drop for Views<'_> {
    fn drop(&mut self) {
        for v in self.list.drain(..) {
            // Created on this device in `Bindings::new`; the owner guarantees that no command
            // buffer of its own still uses it (work of a timed-out call keeps it alive).
            self.dev.retire(Retired::BufferView(v));
        }
    }
}

impl<'a> Bindings<'a> {
    /// Binds `buffers` (one per binding of `kernel`, in order) into a descriptor set owned by
    /// the returned value. Checks offsets against `minStorageBufferOffsetAlignment`, sizes
    /// against `maxStorageBufferRange` (texel bindings: `minTexelBufferOffsetAlignment`, whole
    /// texels, at most `maxTexelBufferElements`) and that each range holds whole elements.
    pub(crate) fn new(
        dev: &'a Device,
        kernel: Arc<Kernel>,
        buffers: &[BufferRange],
    ) -> Result<Self> {
        let strides = kernel.spec.strides;
        if buffers.len() != strides.len() {
            return Err(Error::Batch(format!(
                "kernel {} takes {} buffers, got {}",
                kernel.spec.name,
                strides.len(),
                buffers.len()
            )));
        }
        if let Some(t) = kernel
            .spec
            .texels
            .iter()
            .find(|&&t| t as usize >= strides.len())
        {
            return Err(Error::Batch(format!(
                "kernel {}: texel binding {t} of {} bindings",
                kernel.spec.name,
                strides.len()
            )));
        }
        let info = dev.info();
        let mut capacity = u64::MAX;
        let texel = TEXEL_BYTES;
        for (i, (b, &stride)) in buffers.iter().zip(strides).enumerate() {
            let name = kernel.spec.name;
            let is_texel = kernel.spec.texels.contains(&(i as u32));
            let (align, align_name) = if is_texel {
                (
                    info.min_texel_buffer_offset_alignment,
                    "minTexelBufferOffsetAlignment",
                )
            } else {
                (
                    info.min_storage_buffer_offset_alignment,
                    "minStorageBufferOffsetAlignment",
                )
            };
            if b.offset % align.max(1) != 0 {
                return Err(Error::Batch(format!(
                    "kernel {name} binding {i}: offset {} is not a multiple of {align_name} = \
                     {align}",
                    b.offset
                )));
            }
            if is_texel {
                let max = u64::from(info.max_texel_buffer_elements);
                if b.size == 0 || b.size % texel != 0 || b.size / texel > max {
                    return Err(Error::Batch(format!(
                        "kernel {name} binding {i}: size {} is not 1..=maxTexelBufferElements = \
                         {max} texels of {texel} bytes",
                        b.size
                    )));
                }
            } else if b.size == 0 || b.size > u64::from(info.max_storage_buffer_range) {
                return Err(Error::Batch(format!(
                    "kernel {name} binding {i}: size {} outside 1..=maxStorageBufferRange = {}",
                    b.size, info.max_storage_buffer_range
                )));
            }
            capacity = capacity.min(b.size / u64::from(stride));
        }

        let device = dev.raw();
        let spec = kernel.spec;
        let mut views = Views {
            dev,
            list: Vec::new(),
        };
        // One view per texel binding, in binding order.
        for &t in spec.texels {
            let b = &buffers[t as usize];
            let info = vk::BufferViewCreateInfo::default()
                .buffer(b.buffer)
                .format(TEXEL_FORMAT)
                .offset(b.offset)
                .range(b.size);
            dev.fault("vkCreateBufferView")?;
            // SAFETY: valid device and buffer (checked range above); destroyed by `Views`.
            let view = unsafe { device.create_buffer_view(&info, None) }
                .map_err(vk_error("vkCreateBufferView"))?;
            dev.count_live(Kind::BufferView);
            views.list.push(view);
        }
        let n_texels = spec.texels.len() as u32;
        let sizes = [
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::STORAGE_BUFFER,
                descriptor_count: strides.len() as u32 - n_texels,
            },
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::UNIFORM_TEXEL_BUFFER,
                descriptor_count: n_texels,
            },
        ];
        let sizes: Vec<_> = sizes
            .into_iter()
            .filter(|s| s.descriptor_count > 0)
            .collect();
        let pool_info = vk::DescriptorPoolCreateInfo::default()
            .max_sets(1)
            .pool_sizes(&sizes);
        dev.fault("vkCreateDescriptorPool")?;
        // SAFETY: valid device; the pool is destroyed by `Bindings::drop` (or below).
        let pool = unsafe { device.create_descriptor_pool(&pool_info, None) }
            .map_err(vk_error("vkCreateDescriptorPool"))?;
        dev.count_live(Kind::DescriptorPool);
        let layouts = [kernel.set_layout];
        let alloc = vk::DescriptorSetAllocateInfo::default()
            .descriptor_pool(pool)
            .set_layouts(&layouts);
        // SAFETY: the pool has room for exactly this set.
        let set = match unsafe { device.allocate_descriptor_sets(&alloc) } {
            Ok(s) => s[0],
            Err(r) => {
                // The pool is unused.
                dev.retire(Retired::DescriptorPool(pool));
                return Err(Error::from_vk("vkAllocateDescriptorSets", r));
            }
        };
        let infos: Vec<[vk::DescriptorBufferInfo; 1]> = buffers
            .iter()
            .map(|b| {
                [vk::DescriptorBufferInfo {
                    buffer: b.buffer,
                    offset: b.offset,
                    range: b.size,
                }]
            })
            .collect();
        let texel_views: Vec<[vk::BufferView; 1]> = views.list.iter().map(|&v| [v]).collect();
        let writes: Vec<_> = infos
            .iter()
            .enumerate()
            .map(|(i, info)| {
                let b = i as u32;
                let write = vk::WriteDescriptorSet::default()
                    .dst_set(set)
                    .dst_binding(b)
                    .descriptor_type(spec.descriptor_type(b));
                match spec.texels.iter().position(|&t| t == b) {
                    Some(k) => write.texel_buffer_view(&texel_views[k]),
                    None => write.buffer_info(info),
                }
            })
            .collect();
        // SAFETY: the set is not in use; the buffers are valid (caller's responsibility for
        // host buffers, checked sizes above).
        unsafe { device.update_descriptor_sets(&writes, &[]) };
        Ok(Bindings {
            dev,
            kernel,
            pool,
            set,
            _views: views,
            capacity,
        })
    }

    /// The bound kernel.
    pub fn kernel(&self) -> &Kernel {
        &self.kernel
    }
    /// Binds the kernel's pipeline and this descriptor set on `cmd`.
    ///
    /// # Safety
    /// `cmd` is recording on this context's device (as for [`Bindings::record`]).
    unsafe fn bind_pipeline_and_set(&self, cmd: vk::CommandBuffer) {
        let device = self.dev.raw();
        // SAFETY: per the caller contract; pipeline, layout and set are alive.
        unsafe {
            device.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, self.kernel.pipeline);
            device.cmd_bind_descriptor_sets(
                cmd,
                vk::PipelineBindPoint::COMPUTE,
                self.kernel.pipeline_layout,
                0,
                &[self.set],
                &[],
            );
        }
    }

    /// Pushes `range` as the kernel's push constants (the layout's only push range).
    ///
    /// # Safety
    /// As for [`Bindings::bind_pipeline_and_set`].
    unsafe fn push_range(&self, cmd: vk::CommandBuffer, range: DispatchRange) {
        // SAFETY: per the caller contract; the push range matches the layout's.
        unsafe {
            self.dev.raw().cmd_push_constants(
                cmd,
                self.kernel.pipeline_layout,
                vk::ShaderStageFlags::COMPUTE,
                0,
                bytemuck::bytes_of(&range),
            );
        }
    }

    /// How many elements every bound range holds (the smallest over the bindings).
    pub fn capacity(&self) -> u64 {
        self.capacity
    }

    /// Records the kernel over elements `[base, base + count)` into `cmd`: binds the pipeline
    /// and the set, then one dispatch per at most `maxComputeWorkGroupCount[0]` workgroups (of
    /// [`KernelSpec::per_invocation`] elements per invocation), each with its own
    /// [`DispatchRange`] push constants. The dispatches write disjoint elements, so no barrier is
    /// recorded between them, nor before or after (the caller's job).
    ///
    /// # Safety
    /// `cmd` must be a primary or secondary command buffer of this context's device in the
    /// recording state, for a queue family with compute; the bound buffers must be valid when
    /// it executes, and `self` must outlive its execution.
    pub unsafe fn record(&self, cmd: vk::CommandBuffer, base: u32, count: u32) -> Result<()> {
        let end = u64::from(base) + u64::from(count);
        if count == 0 || end > self.capacity {
            return Err(Error::Batch(format!(
                "kernel {}: elements {base}..{end} outside the bound buffers' 0..{}",
                self.kernel.spec.name, self.capacity
            )));
        }
        let device = self.dev.raw();
        let wg = u64::from(self.kernel.workgroup_size());
        let per = u64::from(self.kernel.spec.per_invocation.max(1));
        let max_groups = u64::from(self.dev.info().max_compute_work_group_count[0]);
        let per_dispatch = (max_groups * wg * per).min(u64::from(u32::MAX)) as u32;
        // SAFETY: per the caller contract.
        unsafe { self.bind_pipeline_and_set(cmd) };
        let mut done = 0u32;
        while done < count {
            let n = (count - done).min(per_dispatch);
            let range = DispatchRange {
                count: n,
                base: base + done,
            };
            let groups = u64::from(n).div_ceil(per).div_ceil(wg) as u32;
            // SAFETY: as above.
            unsafe {
                self.push_range(cmd, range);
                device.cmd_dispatch(cmd, groups, 1, 1);
            }
            done += n;
        }
        Ok(())
    }

    /// Records one dispatch of `groups = [x, y, z]` workgroups with `range` as the push
    /// constants into `cmd` (binds the pipeline and the set first), for kernels whose
    /// invocations are not one per bound element, e.g. a 2-D grid over an image whose rows are
    /// `range`. The kernel itself maps invocations to elements and must keep its writes within
    /// the bound buffers: unlike [`Bindings::record`] there is no capacity check. No barrier is
    /// recorded before or after (the caller's job).
    ///
    /// Errors: [`Error::Batch`] when a group count is 0 or above `maxComputeWorkGroupCount`.
    ///
    /// # Safety
    /// As for [`Bindings::record`].
    pub unsafe fn record_groups(
        &self,
        cmd: vk::CommandBuffer,
        groups: [u32; 3],
        range: DispatchRange,
    ) -> Result<()> {
        let max = self.dev.info().max_compute_work_group_count;
        if groups.iter().zip(max).any(|(&g, m)| g == 0 || g > m) {
            return Err(Error::Batch(format!(
                "kernel {}: {groups:?} workgroups outside 1..={max:?}",
                self.kernel.spec.name
            )));
        }
        let device = self.dev.raw();
        // SAFETY: per the caller contract.
        unsafe {
            self.bind_pipeline_and_set(cmd);
            self.push_range(cmd, range);
            device.cmd_dispatch(cmd, groups[0], groups[1], groups[2]);
        }
        Ok(())
    }
}

impl Drop for Bindings<'_> {
    fn drop(&mut self) {
        // Created in `Bindings::new`; destroying the pool frees the set. The caller guarantees
        // that no command buffer of its own still uses it (work of a timed-out call keeps it
        // alive). The views go with `self.views`.
        self.dev.retire(Retired::DescriptorPool(self.pool));
    }
}

//! Embedding `asg` in a Vulkan engine: the host owns everything, the library only records.
//!
//! What an engine does, in order:
//! 1. loads Vulkan itself (`ash::Entry::load`), creates its own instance (with
//!    `VK_LAYER_KHRONOS_validation` and a debug messenger that records every message when
//!    `ASG_VALIDATION=1`), picks a physical device (`ASG_DEVICE`: `lavapipe`/`cpu` or a
//!    substring of the device name), creates its own device, queue and command pool;
//! 2. hands them to [`asg::gpu::Context::import`];
//! 3. creates its own buffers and memory (inputs in host-visible memory at aligned offsets of one
//!    buffer, the values in device-local memory, a host-visible readback buffer);
//! 4. records into its own command buffer: a `vkCmdFillBuffer` of the value range (NaN, so an
//!    element the kernel missed shows), the barrier `Context::record` asks for, the library's eval
//!    (in two ranges), a barrier, a copy to the readback buffer, a barrier to the host;
//! 5. submits on its own queue, waits on its own fence, checks the values against the CPU
//!    (`asg::math::lobe::asg_eval` in f64 on the same f32 lobes);
//! 6. drops the library context first, then shows its own objects are alive (another fill, copy
//!    and submit), then destroys them.
//!
//! `cargo run --example embed --features loader` (the default features include it);
//! `tests/embed.rs` drives [`run`] with the validation layer on.

use anyhow::{anyhow, bail, ensure, Context as _, Result};
use asg::gpu::ash::{self, vk};
use asg::gpu::ops::Eval;
use asg::gpu::{
    Context, GpuAsg, GpuDir, HostDevice, ImportOptions, ValidationLog, ValidationSetup,
};
use asg::math::lobe::asg_eval;
use asg::{Asg, Frame, Vec3};

#[path = "common/eval_bound.rs"]
mod eval_bound;
use eval_bound::eval_bound;

/// Number of lobes the example evaluates.
pub const LOBES: usize = 4096;

/// No Vulkan loader, driver or device: the caller may skip (the other errors are failures).
#[derive(Debug)]
pub struct NoDevice(pub String);

impl std::fmt::Display for NoDevice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "no Vulkan device: {} (install e.g. `apt-get install mesa-vulkan-drivers libvulkan1`)",
            self.0
        )
    }
}

impl std::error::Error for NoDevice {}

/// What [`run`] did and saw.
#[derive(Debug, Clone)]
pub struct Summary {
    /// The physical device's name.
    pub device: String,
    /// Whether the host's instance had the validation layer on.
    pub validation: bool,
    /// Every validation message the host's messenger recorded, destruction included.
    pub validation_messages: Vec<String>,
    /// Lobes evaluated.
    pub lobes: usize,
    /// Largest `|gpu - cpu| / bound` over the batch (at most 1 when every value is in bound).
    pub worst_ratio: f64,
    /// Elements outside the bound (want 0).
    pub out_of_bound: usize,
    /// Values that are not zero (the batch is not trivially zero).
    pub nonzero: usize,
    /// After the library context was dropped, the host's device, queue, pool, fence and
    /// buffers still ran a fill and a copy and gave the expected bytes.
    pub host_usable_after_drop: bool,
}

/// A host-owned buffer with its own memory, mapped when host-visible.
struct HostBuffer {
    buffer: vk::Buffer,
    memory: vk::DeviceMemory,
    size: vk::DeviceSize,
    mapped: Option<*mut u8>,
}

/// The host's instance-level objects; destroys the messenger and the instance on drop.
pub(crate) struct HostInstance {
    entry: ash::Entry,
    pub(crate) instance: ash::Instance,
    debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    pub(crate) log: ValidationLog,
    pub(crate) validation: bool,
}

impl Drop for HostInstance {
    fn drop(&mut self) {
        // SAFETY: created by the host; every device of this instance is destroyed already
        // (`Host` drops its device before this field).
        unsafe {
            if let Some((du, m)) = self.debug.take() {
                du.destroy_debug_utils_messenger(m, None);
            }
            self.instance.destroy_instance(None);
        }
    }
}

/// The chosen physical device.
pub(crate) struct Picked {
    pub(crate) physical_device: vk::PhysicalDevice,
    pub(crate) queue_family_index: u32,
    pub(crate) name: String,
    pub(crate) memory_props: vk::PhysicalDeviceMemoryProperties,
    pub(crate) limits: vk::PhysicalDeviceLimits,
}

/// The engine: every object here is created and destroyed by the host, never by the library.
/// Fields drop after `Drop::drop`, so `inst` (messenger, instance) goes last.
pub(crate) struct Host {
    pub(crate) device: ash::Device,
    pub(crate) queue: vk::Queue,
    pub(crate) pool: vk::CommandPool,
    pub(crate) fence: vk::Fence,
    buffers: Vec<HostBuffer>,
    pub(crate) picked: Picked,
    pub(crate) inst: HostInstance,
}

fn env_flag(name: &str) -> bool {
    std::env::var(name).is_ok_and(|v| matches!(v.trim(), "1" | "true" | "yes" | "on"))
}

impl HostInstance {
    /// Loads Vulkan and creates the instance (+ a recording messenger when `ASG_VALIDATION=1`).
    fn new() -> Result<Self> {
        // SAFETY: loading the system Vulkan loader runs its initialisers, nothing else.
        let entry = unsafe { ash::Entry::load() }
            .map_err(|e| NoDevice(format!("cannot load the Vulkan loader ({e})")))?;
        let validation = env_flag("ASG_VALIDATION");
        let log = ValidationLog::default();
        // The layers and extensions validation needs, as the library enables them for its own
        // instances, and a messenger that feeds the host's log.
        let setup = if validation {
            ValidationSetup::query(&entry)?
        } else {
            ValidationSetup::default()
        };
        let mut messenger_info = log.messenger_info();
        let mut features = setup.features();
        let app = vk::ApplicationInfo::default()
            .application_name(c"asg-embed-example")
            .engine_name(c"example-engine")
            .api_version(vk::API_VERSION_1_1);
        let mut instance_info = vk::InstanceCreateInfo::default()
            .application_info(&app)
            .enabled_layer_names(&setup.layers)
            .enabled_extension_names(&setup.extensions);
        if validation {
            // Chained: also reports on vkCreateInstance / vkDestroyInstance.
            instance_info = instance_info.push_next(&mut messenger_info);
            if setup.synchronization {
                instance_info = instance_info.push_next(&mut features);
            }
        }
        // SAFETY: the create info refers to locals alive across the call; the messenger's user
        // data (`log`) outlives the instance (it is moved into the returned value).
        let instance = unsafe { entry.create_instance(&instance_info, None) }.map_err(|r| {
            if r == vk::Result::ERROR_INCOMPATIBLE_DRIVER {
                anyhow!(NoDevice(format!(
                    "no Vulkan driver (vkCreateInstance: {r:?})"
                )))
            } else {
                anyhow!("vkCreateInstance: {r:?}")
            }
        })?;
        // From here on `Drop` destroys the instance if a later step fails.
        let mut inst = HostInstance {
            entry,
            instance,
            debug: None,
            log,
            validation,
        };
        if validation {
            let du = ash::ext::debug_utils::Instance::new(&inst.entry, &inst.instance);
            // SAFETY: valid instance with VK_EXT_debug_utils enabled; user data as above.
            let messenger = unsafe { du.create_debug_utils_messenger(&messenger_info, None) }?;
            inst.debug = Some((du, messenger));
        }
        Ok(inst)
    }

    /// The first compute-capable Vulkan 1.1 device, preferring discrete, integrated, virtual,
    /// then CPU; `ASG_DEVICE` (`lavapipe`/`llvmpipe`/`cpu` or a name substring) narrows it.
    fn pick_device(&self) -> Result<Picked> {
        let wanted = std::env::var("ASG_DEVICE")
            .ok()
            .map(|w| w.trim().to_lowercase())
            .filter(|w| !w.is_empty());
        // SAFETY: enumeration on a valid instance.
        let devices = unsafe { self.instance.enumerate_physical_devices() }?;
        let rank = |t| match t {
            vk::PhysicalDeviceType::DISCRETE_GPU => 4,
            vk::PhysicalDeviceType::INTEGRATED_GPU => 3,
            vk::PhysicalDeviceType::VIRTUAL_GPU => 2,
            vk::PhysicalDeviceType::CPU => 1,
            _ => 0,
        };
        let mut best: Option<(u32, vk::PhysicalDevice, u32, String)> = None;
        let mut seen = Vec::new();
        for pd in devices {
            // SAFETY: `pd` comes from this instance.
            let props = unsafe { self.instance.get_physical_device_properties(pd) };
            let name = props
                .device_name_as_c_str()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            seen.push(name.clone());
            // SAFETY: as above.
            let families = unsafe {
                self.instance
                    .get_physical_device_queue_family_properties(pd)
            };
            let Some(family) = families
                .iter()
                .position(|f| f.queue_flags.contains(vk::QueueFlags::COMPUTE) && f.queue_count > 0)
            else {
                continue;
            };
            if props.api_version < vk::API_VERSION_1_1 {
                continue;
            }
            if let Some(w) = &wanted {
                let hit = if matches!(w.as_str(), "lavapipe" | "llvmpipe" | "cpu") {
                    props.device_type == vk::PhysicalDeviceType::CPU
                } else {
                    name.to_lowercase().contains(w.as_str())
                };
                if !hit {
                    continue;
                }
            }
            let r = rank(props.device_type);
            if best.as_ref().is_none_or(|b| r > b.0) {
                best = Some((r, pd, family as u32, name));
            }
        }
        let (_, physical_device, queue_family_index, name) = best.ok_or_else(|| {
            NoDevice(format!(
                "no Vulkan 1.1 compute device{} (found: {})",
                wanted
                    .as_ref()
                    .map(|w| format!(" matching ASG_DEVICE={w:?}"))
                    .unwrap_or_default(),
                if seen.is_empty() {
                    "none".into()
                } else {
                    seen.join(", ")
                }
            ))
        })?;
        // SAFETY: queries on a device of this instance.
        let (memory_props, limits) = unsafe {
            (
                self.instance
                    .get_physical_device_memory_properties(physical_device),
                self.instance
                    .get_physical_device_properties(physical_device)
                    .limits,
            )
        };
        Ok(Picked {
            physical_device,
            queue_family_index,
            name,
            memory_props,
            limits,
        })
    }
}

impl Host {
    /// Destroys the host's own objects, device and instance, and returns the device's name,
    /// whether the validation layer was on, and every validation message (those of the
    /// destruction included).
    pub(crate) fn close(self) -> (String, bool, Vec<String>) {
        let device = self.picked.name.clone();
        let validation = self.inst.validation;
        let log = self.inst.log.clone();
        drop(self);
        (device, validation, log.messages())
    }

    /// Instance, device, one compute queue, a command pool and a fence.
    pub(crate) fn new() -> Result<Self> {
        let inst = HostInstance::new()?;
        let picked = inst.pick_device()?;
        let priorities = [1.0f32];
        let queues = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(picked.queue_family_index)
            .queue_priorities(&priorities)];
        let info = vk::DeviceCreateInfo::default().queue_create_infos(&queues);
        // SAFETY: the physical device belongs to this instance; the info refers to locals.
        let device = unsafe {
            inst.instance
                .create_device(picked.physical_device, &info, None)
        }?;
        // From here on `Host::drop` destroys the device (and `inst` the instance).
        let mut host = Host {
            // SAFETY: one queue of this family was requested.
            queue: unsafe { device.get_device_queue(picked.queue_family_index, 0) },
            device,
            pool: vk::CommandPool::null(),
            fence: vk::Fence::null(),
            buffers: Vec::new(),
            picked,
            inst,
        };
        // SAFETY: pool and fence on a valid device, destroyed in Drop.
        unsafe {
            host.pool = host.device.create_command_pool(
                &vk::CommandPoolCreateInfo::default()
                    .queue_family_index(host.picked.queue_family_index),
                None,
            )?;
            host.fence = host
                .device
                .create_fence(&vk::FenceCreateInfo::default(), None)?;
        }
        Ok(host)
    }

    /// The handles the library needs; the host keeps ownership.
    pub(crate) fn lend(&self) -> HostDevice {
        HostDevice {
            instance: self.inst.instance.clone(),
            physical_device: self.picked.physical_device,
            device: self.device.clone(),
            queue_family_index: self.picked.queue_family_index,
            queue: self.queue,
        }
    }

    /// A buffer of `size` bytes in memory with `want` (falling back to any memory type the
    /// buffer accepts if `want` is only a preference); mapped when host-visible. Returns its
    /// index in `self.buffers`.
    fn buffer(
        &mut self,
        size: vk::DeviceSize,
        usage: vk::BufferUsageFlags,
        want: vk::MemoryPropertyFlags,
        required: bool,
    ) -> Result<usize> {
        let d = &self.device;
        // SAFETY: valid device and create info; the buffer is destroyed in Drop.
        let buffer = unsafe {
            d.create_buffer(
                &vk::BufferCreateInfo::default()
                    .size(size)
                    .usage(usage)
                    .sharing_mode(vk::SharingMode::EXCLUSIVE),
                None,
            )
        }?;
        // SAFETY: `buffer` was just created on this device.
        let req = unsafe { d.get_buffer_memory_requirements(buffer) };
        let mp = &self.picked.memory_props;
        let types = &mp.memory_types[..mp.memory_type_count as usize];
        let fits = |i: usize, flags: vk::MemoryPropertyFlags| {
            req.memory_type_bits & (1 << i) != 0 && types[i].property_flags.contains(flags)
        };
        let index = (0..types.len()).find(|&i| fits(i, want)).or_else(|| {
            (!required)
                .then(|| (0..types.len()).find(|&i| fits(i, vk::MemoryPropertyFlags::empty())))
                .flatten()
        });
        let Some(index) = index else {
            // SAFETY: unbound, unused buffer created above.
            unsafe { d.destroy_buffer(buffer, None) };
            bail!("no memory type with {want:?} for a buffer of {size} bytes");
        };
        // SAFETY: allocation of a type the buffer accepts; bound once, freed in Drop.
        let memory = unsafe {
            d.allocate_memory(
                &vk::MemoryAllocateInfo::default()
                    .allocation_size(req.size)
                    .memory_type_index(index as u32),
                None,
            )
        };
        let memory = match memory {
            Ok(m) => m,
            Err(r) => {
                // SAFETY: as above.
                unsafe { d.destroy_buffer(buffer, None) };
                bail!("vkAllocateMemory ({} bytes): {r:?}", req.size);
            }
        };
        self.buffers.push(HostBuffer {
            buffer,
            memory,
            size,
            mapped: None,
        });
        let hb = self.buffers.last_mut().expect("just pushed");
        // SAFETY: fresh memory bound at offset 0 (`req` satisfied); mapped once, whole, and
        // only when host-visible; unmapped implicitly by vkFreeMemory in Drop.
        unsafe {
            d.bind_buffer_memory(buffer, memory, 0)?;
            if types[index].property_flags.contains(
                vk::MemoryPropertyFlags::HOST_VISIBLE | vk::MemoryPropertyFlags::HOST_COHERENT,
            ) {
                let p = d.map_memory(memory, 0, vk::WHOLE_SIZE, vk::MemoryMapFlags::empty())?;
                hb.mapped = Some(p.cast::<u8>());
            }
        }
        Ok(self.buffers.len() - 1)
    }

    /// Copies `data` to byte `offset` of host-visible buffer `b`.
    fn write<T: bytemuck::Pod>(&self, b: usize, offset: u64, data: &[T]) -> Result<()> {
        let hb = &self.buffers[b];
        let bytes: &[u8] = bytemuck::cast_slice(data);
        ensure!(
            offset + bytes.len() as u64 <= hb.size,
            "write past the buffer"
        );
        let p = hb.mapped.context("buffer is not host-visible")?;
        // SAFETY: the mapping covers the whole buffer (checked range), the memory is coherent,
        // and no GPU work uses it now (the host writes before submitting).
        unsafe {
            std::ptr::copy_nonoverlapping(bytes.as_ptr(), p.add(offset as usize), bytes.len())
        };
        Ok(())
    }

    /// Reads `count` `f32` from host-visible buffer `b` (after a `HOST_READ` barrier and a
    /// fence wait).
    fn read_f32(&self, b: usize, count: usize) -> Result<Vec<f32>> {
        let hb = &self.buffers[b];
        ensure!(count as u64 * 4 <= hb.size, "read past the buffer");
        let p = hb.mapped.context("buffer is not host-visible")?;
        let mut out = vec![0f32; count];
        // SAFETY: the range is inside the coherent mapping and the device's writes finished and
        // were made visible to the host (barrier + fence wait by the caller).
        unsafe { std::ptr::copy_nonoverlapping(p, out.as_mut_ptr().cast::<u8>(), count * 4) };
        Ok(out)
    }

    /// One primary command buffer from the host's pool (freed with the pool).
    pub(crate) fn command_buffer(&self) -> Result<vk::CommandBuffer> {
        // SAFETY: the pool is the host's and used from this thread only.
        Ok(unsafe {
            self.device.allocate_command_buffers(
                &vk::CommandBufferAllocateInfo::default()
                    .command_pool(self.pool)
                    .level(vk::CommandBufferLevel::PRIMARY)
                    .command_buffer_count(1),
            )
        }?[0])
    }

    /// Submits the recorded `cmd` on the host's queue with the host's (unsignalled) fence,
    /// waits for it and resets the fence; returns the seconds from the submission to the end
    /// of the wait.
    ///
    /// # Safety
    /// `cmd` is a recorded command buffer of the host's device, every object it uses alive.
    pub(crate) unsafe fn submit_and_wait(&self, cmd: vk::CommandBuffer) -> Result<f64> {
        let d = &self.device;
        let cmds = [cmd];
        let start = std::time::Instant::now();
        // SAFETY: per the caller contract; the fence is the host's, unsignalled.
        unsafe {
            d.queue_submit(
                self.queue,
                &[vk::SubmitInfo::default().command_buffers(&cmds)],
                self.fence,
            )?;
            d.wait_for_fences(&[self.fence], true, u64::MAX)?;
            let seconds = start.elapsed().as_secs_f64();
            d.reset_fences(&[self.fence])?;
            Ok(seconds)
        }
    }

    /// Allocates a one-time command buffer, records it with `record`, submits it on the host's
    /// queue with the host's fence, waits and frees it.
    fn submit(&self, record: impl FnOnce(vk::CommandBuffer) -> Result<()>) -> Result<()> {
        let d = &self.device;
        let cmd = self.command_buffer()?;
        let result = (|| {
            // SAFETY: `cmd` is fresh; recording, then submission on the host's queue with the
            // host's (unsignalled) fence, then a wait and a reset of the fence.
            unsafe {
                d.begin_command_buffer(
                    cmd,
                    &vk::CommandBufferBeginInfo::default()
                        .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
                )?;
                record(cmd)?;
                d.end_command_buffer(cmd)?;
                self.submit_and_wait(cmd)?;
            }
            Ok(())
        })();
        // SAFETY: the submission finished (or never happened).
        unsafe { d.free_command_buffers(self.pool, &[cmd]) };
        result
    }

    /// Records a copy of the first `size` bytes of `src` into `dst`, after earlier transfer
    /// writes and made visible to host reads (`TRANSFER_WRITE → TRANSFER_READ`, the copy,
    /// `TRANSFER_WRITE → HOST_READ`).
    fn copy_for_host(
        &self,
        cmd: vk::CommandBuffer,
        src: vk::Buffer,
        dst: vk::Buffer,
        size: vk::DeviceSize,
    ) {
        let transfer_write = (
            vk::PipelineStageFlags::TRANSFER,
            vk::AccessFlags::TRANSFER_WRITE,
        );
        let transfer_read = (
            vk::PipelineStageFlags::TRANSFER,
            vk::AccessFlags::TRANSFER_READ,
        );
        self.barrier(cmd, transfer_write, transfer_read);
        let region = [vk::BufferCopy {
            src_offset: 0,
            dst_offset: 0,
            size,
        }];
        // SAFETY: `cmd` is recording (only called inside `submit`); both buffers have the
        // transfer usages and hold `size` bytes.
        unsafe { self.device.cmd_copy_buffer(cmd, src, dst, &region) };
        self.barrier(
            cmd,
            transfer_write,
            (vk::PipelineStageFlags::HOST, vk::AccessFlags::HOST_READ),
        );
    }

    /// A global memory barrier from `src` to `dst` (stage, access).
    fn barrier(
        &self,
        cmd: vk::CommandBuffer,
        src: (vk::PipelineStageFlags, vk::AccessFlags),
        dst: (vk::PipelineStageFlags, vk::AccessFlags),
    ) {
        let b = [vk::MemoryBarrier::default()
            .src_access_mask(src.1)
            .dst_access_mask(dst.1)];
        // SAFETY: `cmd` is recording (only called inside `submit`).
        unsafe {
            self.device.cmd_pipeline_barrier(
                cmd,
                src.0,
                dst.0,
                vk::DependencyFlags::empty(),
                &b,
                &[],
                &[],
            )
        };
    }
}

impl Drop for Host {
    fn drop(&mut self) {
        // SAFETY: every object was created by the host, the library context is gone (it
        // borrows nothing, but `run` drops it first), and the device is idle first; reverse
        // creation order. `inst` (messenger, instance) is dropped after this.
        unsafe {
            let _ = self.device.device_wait_idle();
            for b in self.buffers.drain(..) {
                self.device.destroy_buffer(b.buffer, None);
                self.device.free_memory(b.memory, None);
            }
            if self.fence != vk::Fence::null() {
                self.device.destroy_fence(self.fence, None);
            }
            if self.pool != vk::CommandPool::null() {
                self.device.destroy_command_pool(self.pool, None);
            }
            self.device.destroy_device(None);
        }
    }
}

/// Lobes and one direction per lobe.
type Batch = (Vec<Asg<f32>>, Vec<Vec3<f32>>);

/// Deterministic test lobes (bandwidths 0.5..~500, both handednesses, a zero lobe every 64th)
/// and directions near each lobe's axis, where the values are not all zero.
fn batch(n: usize) -> Result<Batch> {
    let mut lobes = Vec::with_capacity(n);
    let mut dirs = Vec::with_capacity(n);
    for i in 0..n {
        let t = i as f64;
        // Axes spread over the sphere (the Fibonacci lattice).
        let frame = Frame::from_axis(asg::math::vec3::fibonacci_direction(i, n))?;
        let frame = if i % 2 == 0 {
            frame
        } else {
            Frame::new(frame.x(), -frame.y(), frame.z())?
        };
        let lambda = 0.5 * 1000f64.powf((t * 0.618_034).fract());
        let mu = 0.5 * 1000f64.powf((t * 0.414_214).fract());
        let log_c = if i % 64 == 0 {
            f64::NEG_INFINITY
        } else {
            (t * 0.732_051).fract() * 4.0 - 2.0
        };
        let lobe = Asg::with_log_amplitude(frame, lambda, mu, log_c)?;
        let (a, b) = (
            (t * 0.236_068).fract() * 4.0 - 2.0,
            (t * 0.317_837).fract() * 4.0 - 2.0,
        );
        let v = frame
            .from_local(Vec3::new(a / lambda.sqrt(), b / mu.sqrt(), 1.0))
            .normalize();
        lobes.push(lobe.cast::<f32>());
        dirs.push(v.cast::<f32>());
    }
    Ok((lobes, dirs))
}

/// Byte offset `x` rounded up to a multiple of `align`.
fn align_up(x: u64, align: u64) -> u64 {
    x.div_ceil(align.max(1)) * align.max(1)
}

/// The whole embedding round trip; see the module docs.
pub fn run() -> Result<Summary> {
    let mut host = Host::new()?;
    let n = LOBES;
    let (lobes, dirs) = batch(n)?;
    let packed_lobes: Vec<GpuAsg> = lobes.iter().map(GpuAsg::from).collect();
    let packed_dirs: Vec<GpuDir> = dirs.iter().map(GpuDir::from).collect();

    // One host-visible input buffer: lobes at 0, directions at the next aligned offset. The
    // eval kernel reads both as uniform texel buffers (`ops::Eval`): the buffer needs that
    // usage too, and the offset both alignments.
    let limits = &host.picked.limits;
    let align = limits
        .min_storage_buffer_offset_alignment
        .max(limits.min_texel_buffer_offset_alignment);
    let lobe_bytes = (n * std::mem::size_of::<GpuAsg>()) as u64;
    let dir_bytes = (n * std::mem::size_of::<GpuDir>()) as u64;
    let value_bytes = (n * 4) as u64;
    let dir_offset = align_up(lobe_bytes, align);
    let host_mem = vk::MemoryPropertyFlags::HOST_VISIBLE | vk::MemoryPropertyFlags::HOST_COHERENT;
    let input = host.buffer(
        dir_offset + dir_bytes,
        vk::BufferUsageFlags::STORAGE_BUFFER | vk::BufferUsageFlags::UNIFORM_TEXEL_BUFFER,
        host_mem,
        true,
    )?;
    let values = host.buffer(
        value_bytes,
        vk::BufferUsageFlags::STORAGE_BUFFER
            | vk::BufferUsageFlags::TRANSFER_DST
            | vk::BufferUsageFlags::TRANSFER_SRC,
        vk::MemoryPropertyFlags::DEVICE_LOCAL,
        false,
    )?;
    let readback = host.buffer(
        value_bytes,
        vk::BufferUsageFlags::TRANSFER_DST,
        host_mem,
        true,
    )?;
    host.write(input, 0, &packed_lobes)?;
    host.write(input, dir_offset, &packed_dirs)?;
    let (input_buf, values_buf, readback_buf) = (
        host.buffers[input].buffer,
        host.buffers[values].buffer,
        host.buffers[readback].buffer,
    );

    // SAFETY: the handles are the host's, valid, created together, and outlive `lib` (dropped
    // below, before the host destroys anything); the host submits to the queue only from this
    // thread and never during the library's blocking calls (none are made here).
    let lib = unsafe { Context::import(host.lend(), &ImportOptions::default()) }?;
    ensure!(
        !lib.device().is_owned(),
        "an imported context must not own the device"
    );
    let bindings = lib.bindings(
        &Eval,
        &[
            asg::gpu::BufferRange {
                buffer: input_buf,
                offset: 0,
                size: lobe_bytes,
            },
            asg::gpu::BufferRange {
                buffer: input_buf,
                offset: dir_offset,
                size: dir_bytes,
            },
            asg::gpu::BufferRange {
                buffer: values_buf,
                offset: 0,
                size: value_bytes,
            },
        ],
    )?;

    let transfer_write = (
        vk::PipelineStageFlags::TRANSFER,
        vk::AccessFlags::TRANSFER_WRITE,
    );
    let split = (n / 3) as u32 | 1; // not a multiple of the workgroup size
    host.submit(|cmd| {
        let d = &host.device;
        // Host work before: poison the value range with NaN (0x7fc00000).
        // SAFETY: `cmd` is recording; `values` has TRANSFER_DST usage, size a multiple of 4.
        unsafe { d.cmd_fill_buffer(cmd, values_buf, 0, value_bytes, 0x7fc0_0000) };
        // record's "before" rule: the fill (a write) must finish before the kernel writes.
        host.barrier(
            cmd,
            transfer_write,
            (
                vk::PipelineStageFlags::COMPUTE_SHADER,
                vk::AccessFlags::SHADER_WRITE,
            ),
        );
        // The library's work, in two ranges. Host writes of the inputs happened before
        // vkQueueSubmit, so they need no barrier.
        // SAFETY: `cmd` is recording on the device the context was imported from, for a compute
        // family; buffers and `bindings` live until after the fence wait inside `submit`.
        unsafe {
            lib.record(cmd, &bindings, 0, split)?;
            lib.record(cmd, &bindings, split, n as u32 - split)?;
        }
        // record's "after" rule: values written at COMPUTE_SHADER / SHADER_WRITE, read by
        // a copy.
        host.barrier(
            cmd,
            (
                vk::PipelineStageFlags::COMPUTE_SHADER,
                vk::AccessFlags::SHADER_WRITE,
            ),
            (
                vk::PipelineStageFlags::TRANSFER,
                vk::AccessFlags::TRANSFER_READ,
            ),
        );
        host.copy_for_host(cmd, values_buf, readback_buf, value_bytes);
        Ok(())
    })?;
    let gpu = host.read_f32(readback, n)?;

    let mut worst_ratio = 0.0f64;
    let mut out_of_bound = 0;
    let mut nonzero = 0;
    for ((g, v), &got) in lobes.iter().zip(&dirs).zip(&gpu) {
        let (g64, v64) = (g.cast::<f64>(), v.cast::<f64>());
        let want = asg_eval(&g64, v64);
        let tol = eval_bound(&g64, v64, want);
        let err = (f64::from(got) - want).abs();
        if got != 0.0 {
            nonzero += 1;
        }
        // NaN (an element the kernel missed) fails here too.
        if err.is_nan() || err > tol {
            out_of_bound += 1;
        }
        worst_ratio = worst_ratio.max(if err.is_nan() {
            f64::INFINITY
        } else {
            err / tol
        });
    }

    // The library goes first: its kernels, pool, cache and allocator are destroyed; the host's
    // device, queue, pool, fence and buffers must be untouched.
    drop(bindings);
    drop(lib);

    // Host work after the library is gone: fill the value buffer with 1.0f, copy, read.
    host.submit(|cmd| {
        let d = &host.device;
        // SAFETY: as for the first submission.
        unsafe { d.cmd_fill_buffer(cmd, values_buf, 0, value_bytes, 1.0f32.to_bits()) };
        host.copy_for_host(cmd, values_buf, readback_buf, value_bytes);
        Ok(())
    })?;
    let host_usable_after_drop = host.read_f32(readback, n)?.iter().all(|&x| x == 1.0);

    let (device, validation, validation_messages) = host.close();
    Ok(Summary {
        device,
        validation,
        validation_messages,
        lobes: n,
        worst_ratio,
        out_of_bound,
        nonzero,
        host_usable_after_drop,
    })
}

#[allow(dead_code)] // `tests/embed.rs` includes this file and calls `run` instead.
fn main() -> Result<()> {
    let s = run()?;
    println!("device: {}", s.device);
    println!(
        "evaluated {} lobes through the host's command buffer: {} non-zero, worst |err|/bound \
         {:.3}, {} out of bound",
        s.lobes, s.nonzero, s.worst_ratio, s.out_of_bound
    );
    println!(
        "host objects usable after the library context was dropped: {}",
        s.host_usable_after_drop
    );
    println!(
        "validation: {}",
        if s.validation {
            format!("{} message(s)", s.validation_messages.len())
        } else {
            "off (ASG_VALIDATION=1 turns it on)".into()
        }
    );
    ensure!(
        s.out_of_bound == 0 && s.host_usable_after_drop && s.validation_messages.is_empty(),
        "embedding check failed"
    );
    Ok(())
}

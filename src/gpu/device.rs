//! The bottom layer: a Vulkan [`Device`] with one compute queue, the allocator, a command pool
//! and a pipeline cache, owned (the library creates and destroys everything, feature `loader`
//! or [`Device`] from an `ash::Entry`) or imported from a host engine (the library creates and
//! destroys only its own objects). Also the one submission path ([`Device::submit_and_wait`])
//! and the memory budget. Knows nothing of buffers or kernels.

use std::mem::ManuallyDrop;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};

use ash::vk;
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};
use gpu_allocator::{AllocationSizes, AllocatorDebugSettings};

use super::options::{resolve_staging, ContextOptions, Staging, INSTALL_HINT};
use super::physical::{device_info, pick_physical_device, DeviceInfo};
use super::validation::{ValidationLog, ValidationSetup};
use crate::error::{vk_error, Error, Result};

/// A Vulkan device supplied by a host engine, for [`super::Context::import`]. The host keeps
/// ownership: the library never destroys any of these.
#[derive(Clone)]
pub struct HostDevice {
    /// The host's instance (Vulkan 1.1 or later).
    pub instance: ash::Instance,
    /// The physical device `device` was created from.
    pub physical_device: vk::PhysicalDevice,
    /// The host's logical device.
    pub device: ash::Device,
    /// A queue family of `device` that supports compute.
    pub queue_family_index: u32,
    /// A queue of that family. The blocking calls submit to it; the host must not use it from
    /// another thread during those calls (Vulkan requires external synchronisation).
    pub queue: vk::Queue,
}

/// Objects that exist only in an owned device.
struct Owned {
    debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    /// Keeps the loader library loaded until after `vkDestroyInstance`.
    _entry: ash::Entry,
}

/// A Vulkan device as the library uses it: the instance, physical and logical device, one
/// compute queue, the allocator, a command pool and a pipeline cache. A [`super::Context`] is
/// one of these plus its kernels (and dereferences to it), so every method here is also a
/// method of the context.
///
/// Dropping it waits for the device to go idle and destroys what the library created, in
/// reverse order; an imported device leaves the host's device and instance alone.
pub struct Device {
    pipeline_cache: vk::PipelineCache,
    /// The command pool; its lock also serialises submissions to `queue`.
    command_pool: Mutex<vk::CommandPool>,
    allocator: ManuallyDrop<Mutex<Allocator>>,
    queue: vk::Queue,
    queue_family_index: u32,
    physical_device: vk::PhysicalDevice,
    device: ash::Device,
    instance: ash::Instance,
    info: DeviceInfo,
    owned: Option<Owned>,
    validation: ValidationLog,
    staging: Staging,
    memory_budget: Option<u64>,
    memory_in_use: AtomicU64,
}

impl Device {
    /// An owned device from a loaded `entry`, as `options` (already resolved) say.
    pub(crate) fn create(entry: ash::Entry, options: &ContextOptions) -> Result<Self> {
        let validation = ValidationLog::default();

        let setup = if options.validation {
            ValidationSetup::query(&entry)?
        } else {
            ValidationSetup::default()
        };
        let mut messenger_info = validation.messenger_info();

        let app = vk::ApplicationInfo::default()
            .application_name(c"asg")
            .engine_name(c"asg")
            .api_version(vk::API_VERSION_1_1);
        let mut instance_info = vk::InstanceCreateInfo::default()
            .application_info(&app)
            .enabled_layer_names(&setup.layers)
            .enabled_extension_names(&setup.extensions);
        let mut features = setup.features();
        if options.validation {
            // Also reports on vkCreateInstance / vkDestroyInstance themselves.
            instance_info = instance_info.push_next(&mut messenger_info);
            if setup.synchronization {
                instance_info = instance_info.push_next(&mut features);
            }
        }
        // SAFETY: every pointer in `instance_info` refers to locals alive across the call; the
        // chained messenger's user data outlives the instance (it is `validation`, kept in self).
        let instance = unsafe { entry.create_instance(&instance_info, None) }.map_err(|r| {
            if r == vk::Result::ERROR_INCOMPATIBLE_DRIVER {
                Error::NoDevice(format!(
                    "no Vulkan driver (vkCreateInstance: {r:?}); {INSTALL_HINT}"
                ))
            } else {
                Error::from_vk("vkCreateInstance", r)
            }
        })?;

        // From here on, `partial` destroys what exists if a later step fails.
        let mut partial = Partial {
            device: None,
            instance: Some(instance.clone()),
            debug: None,
        };
        if options.validation {
            let du = ash::ext::debug_utils::Instance::new(&entry, &instance);
            // SAFETY: valid instance with VK_EXT_debug_utils enabled; user data as above.
            let messenger = unsafe { du.create_debug_utils_messenger(&messenger_info, None) }
                .map_err(vk_error("vkCreateDebugUtilsMessengerEXT"))?;
            partial.debug = Some((du, messenger));
        }

        let (physical_device, queue_family_index) =
            pick_physical_device(&instance, options.device.as_deref())?;

        let priorities = [1.0f32];
        let queue_info = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(queue_family_index)
            .queue_priorities(&priorities)];
        let device_info = vk::DeviceCreateInfo::default().queue_create_infos(&queue_info);
        // SAFETY: `physical_device` comes from this instance; the create info refers to locals.
        let device = unsafe { instance.create_device(physical_device, &device_info, None) }
            .map_err(vk_error("vkCreateDevice"))?;
        partial.device = Some(device.clone());
        // SAFETY: the family was requested with one queue at index 0.
        let queue = unsafe { device.get_device_queue(queue_family_index, 0) };

        let parts = LibraryParts::new(&instance, physical_device, &device, queue_family_index)?;
        // Success: the context owns everything from here on.
        let owned = Owned {
            debug: partial.debug.take(),
            _entry: entry,
        };
        partial.device = None;
        partial.instance = None;
        let mut device = Self::assemble(
            parts,
            HostDevice {
                instance,
                physical_device,
                device,
                queue_family_index,
                queue,
            },
            Some(owned),
            validation,
            options.staging,
        );
        device.memory_budget = options.memory_budget;
        Ok(device)
    }

    /// A device on a host engine's handles (see [`super::Context::import`] for the contract).
    ///
    /// # Safety
    /// As [`super::Context::import`].
    pub(crate) unsafe fn import(host: HostDevice) -> Result<Self> {
        let parts = LibraryParts::new(
            &host.instance,
            host.physical_device,
            &host.device,
            host.queue_family_index,
        )?;
        Ok(Self::assemble(
            parts,
            host,
            None,
            ValidationLog::default(),
            resolve_staging(Staging::Auto),
        ))
    }

    fn assemble(
        parts: LibraryParts,
        host: HostDevice,
        owned: Option<Owned>,
        validation: ValidationLog,
        staging: Staging,
    ) -> Self {
        let info = device_info(
            &host.instance,
            host.physical_device,
            host.queue_family_index,
        );
        Self {
            pipeline_cache: parts.pipeline_cache,
            command_pool: Mutex::new(parts.command_pool),
            allocator: ManuallyDrop::new(Mutex::new(parts.allocator)),
            queue: host.queue,
            queue_family_index: host.queue_family_index,
            physical_device: host.physical_device,
            device: host.device,
            instance: host.instance,
            info,
            owned,
            validation,
            staging,
            memory_budget: None,
            memory_in_use: AtomicU64::new(0),
        }
    }

    /// The chosen device's properties and limits.
    pub fn info(&self) -> &DeviceInfo {
        &self.info
    }
    /// True when the library created the instance and device (and will destroy them).
    pub fn is_owned(&self) -> bool {
        self.owned.is_some()
    }
    /// The validation messages collected so far (always empty without validation and for
    /// imported contexts, whose host owns the messengers).
    pub fn validation_log(&self) -> ValidationLog {
        self.validation.clone()
    }
    /// Whether device-local buffers are staged even where they could be mapped (see
    /// [`ContextOptions::staging`]; an imported context is [`Staging::Auto`] unless
    /// `ASG_FORCE_STAGING=1`).
    pub fn staging(&self) -> Staging {
        self.staging
    }
    /// The logical device (for hosts recording the `record` forms).
    pub fn device(&self) -> &ash::Device {
        &self.device
    }
    /// The instance.
    pub fn instance(&self) -> &ash::Instance {
        &self.instance
    }
    /// The physical device.
    pub fn physical_device(&self) -> vk::PhysicalDevice {
        self.physical_device
    }
    /// The compute queue's family.
    pub fn queue_family_index(&self) -> u32 {
        self.queue_family_index
    }
    /// The compute queue the blocking calls submit to.
    pub fn queue(&self) -> vk::Queue {
        self.queue
    }
    /// Bytes of memory the library's buffers hold right now (0 between blocking calls: they
    /// free what they allocate, on success and on error alike).
    pub fn memory_in_use(&self) -> u64 {
        self.memory_in_use.load(Ordering::Relaxed)
    }
    /// The budget of [`ContextOptions::memory_budget`] (`None`: no limit).
    pub fn memory_budget(&self) -> Option<u64> {
        self.memory_budget
    }

    /// Accounts `bytes` more of buffer memory for `name`, or fails with [`Error::OutOfMemory`]
    /// (accounting nothing) where that would pass the budget.
    pub(crate) fn reserve(&self, bytes: u64, name: &str) -> Result<()> {
        let budget = self.memory_budget.unwrap_or(u64::MAX);
        self.memory_in_use
            .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |used| {
                used.checked_add(bytes).filter(|&t| t <= budget)
            })
            .map(drop)
            .map_err(|used| {
                Error::OutOfMemory(format!(
                    "buffer {name} ({bytes} bytes) would pass the memory budget of {budget} \
                     bytes ({used} in use); use smaller batches or images, or raise \
                     ContextOptions::memory_budget (the context stays usable)"
                ))
            })
    }
    /// Returns `bytes` reserved by [`Device::reserve`].
    pub(crate) fn release(&self, bytes: u64) {
        self.memory_in_use.fetch_sub(bytes, Ordering::Relaxed);
    }

    pub(crate) fn allocator(&self) -> MutexGuard<'_, Allocator> {
        self.allocator.lock().unwrap_or_else(|p| p.into_inner())
    }
    pub(crate) fn pipeline_cache(&self) -> vk::PipelineCache {
        self.pipeline_cache
    }

    /// Records commands with `record` into a fresh primary command buffer, submits it to the
    /// queue and waits for it to finish. Submissions are serialised by the command-pool lock.
    pub(crate) fn submit_and_wait<R>(
        &self,
        record: impl FnOnce(vk::CommandBuffer) -> Result<R>,
    ) -> Result<R> {
        let pool = self.command_pool.lock().unwrap_or_else(|p| p.into_inner());
        let alloc = vk::CommandBufferAllocateInfo::default()
            .command_pool(*pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: the pool is ours and locked.
        let cmd = unsafe { self.device.allocate_command_buffers(&alloc) }
            .map_err(vk_error("vkAllocateCommandBuffers"))?[0];
        // SAFETY: creating a fence on a valid device.
        let fence = match unsafe {
            self.device
                .create_fence(&vk::FenceCreateInfo::default(), None)
        } {
            Ok(f) => f,
            Err(r) => {
                // SAFETY: `cmd` was never submitted.
                unsafe { self.device.free_command_buffers(*pool, &[cmd]) };
                return Err(Error::from_vk("vkCreateFence", r));
            }
        };
        let result = (|| {
            let begin = vk::CommandBufferBeginInfo::default()
                .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
            // SAFETY: `cmd` is freshly allocated from the locked pool.
            unsafe { self.device.begin_command_buffer(cmd, &begin) }
                .map_err(vk_error("vkBeginCommandBuffer"))?;
            let out = record(cmd)?;
            // SAFETY: `cmd` is recording.
            unsafe { self.device.end_command_buffer(cmd) }
                .map_err(vk_error("vkEndCommandBuffer"))?;
            let cmds = [cmd];
            let submit = [vk::SubmitInfo::default().command_buffers(&cmds)];
            // SAFETY: the queue is externally synchronised by the pool lock held here.
            unsafe { self.device.queue_submit(self.queue, &submit, fence) }
                .map_err(vk_error("vkQueueSubmit"))?;
            // SAFETY: the fence belongs to this device.
            unsafe { self.device.wait_for_fences(&[fence], true, u64::MAX) }
                .map_err(vk_error("vkWaitForFences"))?;
            Ok(out)
        })();
        // SAFETY: the work finished (or was never submitted); on a failed wait the device is
        // lost and destroying is still allowed.
        unsafe {
            self.device.destroy_fence(fence, None);
            self.device.free_command_buffers(*pool, &[cmd]);
        }
        result
    }
}

// The device is shared between threads: allocator and queue are behind locks.
const _: () = {
    const fn send_sync<T: Send + Sync>() {}
    send_sync::<Device>();
};

impl Drop for Device {
    fn drop(&mut self) {
        // SAFETY: everything destroyed here was created by this device (or, when owned, the
        // device, messenger and instance), no other thread can use `self` any more, and the
        // device is idle first (the context destroyed its kernels before). Order: cache, pool,
        // allocator (frees its memory), then for an owned device the device, the messenger
        // and the instance.
        unsafe {
            let _ = self.device.device_wait_idle();
            self.device
                .destroy_pipeline_cache(self.pipeline_cache, None);
            let pool = *self
                .command_pool
                .get_mut()
                .unwrap_or_else(|p| p.into_inner());
            self.device.destroy_command_pool(pool, None);
            ManuallyDrop::drop(&mut self.allocator);
            if let Some(owned) = self.owned.take() {
                self.device.destroy_device(None);
                if let Some((du, messenger)) = owned.debug {
                    du.destroy_debug_utils_messenger(messenger, None);
                }
                self.instance.destroy_instance(None);
                // `owned._entry` (the loader) is dropped here, after the instance.
            }
        }
    }
}

/// What the library creates on any device, owned or imported.
struct LibraryParts {
    allocator: Allocator,
    command_pool: vk::CommandPool,
    pipeline_cache: vk::PipelineCache,
}

impl LibraryParts {
    fn new(
        instance: &ash::Instance,
        physical_device: vk::PhysicalDevice,
        device: &ash::Device,
        queue_family_index: u32,
    ) -> Result<Self> {
        let allocator = Allocator::new(&AllocatorCreateDesc {
            instance: instance.clone(),
            device: device.clone(),
            physical_device,
            debug_settings: AllocatorDebugSettings::default(),
            buffer_device_address: false,
            allocation_sizes: AllocationSizes::default(),
        })
        .map_err(|e| Error::Memory(format!("cannot create the allocator: {e}")))?;

        let pool_info = vk::CommandPoolCreateInfo::default()
            .flags(
                vk::CommandPoolCreateFlags::TRANSIENT
                    | vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER,
            )
            .queue_family_index(queue_family_index);
        // SAFETY: valid device; the pool is destroyed in Drop (or below on failure).
        let command_pool = unsafe { device.create_command_pool(&pool_info, None) }
            .map_err(vk_error("vkCreateCommandPool"))?;
        // SAFETY: as above.
        let pipeline_cache = match unsafe {
            device.create_pipeline_cache(&vk::PipelineCacheCreateInfo::default(), None)
        } {
            Ok(c) => c,
            Err(r) => {
                // SAFETY: the pool was just created and is unused.
                unsafe { device.destroy_command_pool(command_pool, None) };
                return Err(Error::from_vk("vkCreatePipelineCache", r));
            }
        };

        Ok(Self {
            allocator,
            command_pool,
            pipeline_cache,
        })
    }
}

/// Destroys a half-built owned context's device, messenger and instance if creation fails.
struct Partial {
    device: Option<ash::Device>,
    instance: Option<ash::Instance>,
    debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
}

impl Drop for Partial {
    fn drop(&mut self) {
        // SAFETY: only reached on an error path, with handles created in `with_entry` and
        // not owned by anything else.
        unsafe {
            if let Some(device) = self.device.take() {
                device.destroy_device(None);
            }
            if let Some((du, m)) = self.debug.take() {
                du.destroy_debug_utils_messenger(m, None);
            }
            if let Some(instance) = self.instance.take() {
                instance.destroy_instance(None);
            }
        }
    }
}

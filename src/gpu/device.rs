//! The bottom layer: a Vulkan [`Device`] with one compute queue, the allocator, a command pool
//! and a pipeline cache, owned (the library creates and destroys everything, feature `loader`
//! or [`Device`] from an `ash::Entry`) or imported from a host engine (the library creates and
//! destroys only its own objects). Also the one submission path ([`Device::submit_and_wait`])
//! and the memory budget. Knows nothing of buffers or kernels.

use std::mem::ManuallyDrop;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use ash::vk;
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};
use gpu_allocator::{AllocationSizes, AllocatorDebugSettings};

use super::options::{ContextOptions, ImportOptions, Staging, INSTALL_HINT};
use super::pending::{Pending, Retired, Submission};
use super::physical::{device_info, pick_physical_device, DeviceInfo};
use super::usage::{Kind, LiveCounts, Usage};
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
    /// another thread during those calls (Vulkan requires external synchronisation), unless
    /// both hold the lock of [`super::ImportOptions::queue_lock`].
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
/// one of these plus its kernels ([`super::Context::device`] lends it).
///
/// Dropping it waits (up to the fence timeout) for work a timed-out call left running, then
/// destroys what the library created, in reverse order; an owned device is first waited idle,
/// an imported one is not (its queues are the host's) and its device and instance are left
/// alone. Where left-over work still runs after the fence timeout, nothing is destroyed (the
/// objects leak, with an error logged) rather than pulled from under the device.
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
    /// The fence timeout in nanoseconds.
    fence_timeout_ns: AtomicU64,
    /// The host's queue lock (imported devices only).
    queue_lock: Option<Arc<Mutex<()>>>,
    /// Submissions that outlived their call, and the objects they may use.
    pending: Mutex<Pending>,
    /// Live library objects by kind, for [`Device::usage`].
    live: LiveCounts,
    /// Fault injection of the unit tests: the creation number that fails (0: none).
    #[cfg(test)]
    pub(crate) fail_creation: AtomicU64,
    #[cfg(test)]
    creations: AtomicU64,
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
            &options.import_options(),
        );
        device.memory_budget = options.memory_budget;
        Ok(device)
    }

    /// A device on a host engine's handles (see [`super::Context::import`] for the contract).
    ///
    /// # Safety
    /// As [`super::Context::import`].
    pub(crate) unsafe fn import(host: HostDevice, options: &ImportOptions) -> Result<Self> {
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
            options,
        ))
    }

    fn assemble(
        parts: LibraryParts,
        host: HostDevice,
        owned: Option<Owned>,
        validation: ValidationLog,
        options: &ImportOptions,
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
            staging: options.staging,
            memory_budget: options.memory_budget,
            memory_in_use: AtomicU64::new(0),
            fence_timeout_ns: AtomicU64::new(duration_ns(options.fence_timeout)),
            queue_lock: options.queue_lock.clone(),
            pending: Mutex::new(Pending::default()),
            live: LiveCounts::default(),
            #[cfg(test)]
            fail_creation: AtomicU64::new(0),
            #[cfg(test)]
            creations: AtomicU64::new(0),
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
    /// [`ContextOptions::staging`] and [`ImportOptions::staging`]).
    pub fn staging(&self) -> Staging {
        self.staging
    }
    /// The `ash` logical device, for raw Vulkan calls (hosts recording the `record` forms).
    pub fn raw(&self) -> &ash::Device {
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
    /// How long each fence wait of a blocking call may take ([`ContextOptions::fence_timeout`]).
    pub fn fence_timeout(&self) -> Duration {
        Duration::from_nanos(self.fence_timeout_ns.load(Ordering::Relaxed))
    }
    /// Changes the fence timeout for the calls that start from now on (e.g. a long bake after
    /// interactive use).
    ///
    /// ```no_run
    /// let ctx = asg::gpu::Context::new()?;
    /// ctx.device().set_fence_timeout(std::time::Duration::from_secs(60));
    /// assert_eq!(ctx.device().fence_timeout().as_secs(), 60);
    /// # Ok::<(), asg::Error>(())
    /// ```
    pub fn set_fence_timeout(&self, timeout: Duration) {
        self.fence_timeout_ns
            .store(duration_ns(timeout), Ordering::Relaxed);
    }

    /// The allocator's report and the library's live objects (see [`Usage`]).
    pub fn usage(&self) -> Usage {
        let report = self.allocator().generate_report();
        let pending = self.pending().submissions.len();
        Usage {
            allocations: report.allocations.len(),
            allocated_bytes: report.total_allocated_bytes,
            memory_blocks: report.blocks.len(),
            block_bytes: report.total_capacity_bytes,
            buffers: self.live.buffers.load(Ordering::Relaxed),
            descriptor_pools: self.live.descriptor_pools.load(Ordering::Relaxed),
            buffer_views: self.live.buffer_views.load(Ordering::Relaxed),
            query_pools: self.live.query_pools.load(Ordering::Relaxed),
            descriptor_set_layouts: self.live.set_layouts.load(Ordering::Relaxed),
            pipeline_layouts: self.live.pipeline_layouts.load(Ordering::Relaxed),
            pipelines: self.live.pipelines.load(Ordering::Relaxed),
            pending_submissions: pending,
        }
    }

    /// In the unit tests, fails with [`Error::OutOfMemory`] where this creation (of a buffer,
    /// descriptor pool or set, buffer view, query pool, fence, command buffer, or a pass's set
    /// layout, pipeline layout or pipeline) is the one [`Device::inject_failure_at`] names; `Ok`
    /// everywhere else.
    pub(crate) fn fault(&self, what: &str) -> Result<()> {
        #[cfg(test)]
        {
            let k = self.creations.fetch_add(1, Ordering::Relaxed) + 1;
            if k == self.fail_creation.load(Ordering::Relaxed) {
                return Err(Error::OutOfMemory(format!(
                    "{what}: injected failure of creation {k} (the context stays usable)"
                )));
            }
        }
        #[cfg(not(test))]
        let _ = what;
        Ok(())
    }

    /// Counts one more live object of `kind` (destroyed through [`Device::retire`], or by its
    /// owner with [`Device::count_destroyed`]).
    pub(crate) fn count_live(&self, kind: Kind) {
        self.counter(kind).fetch_add(1, Ordering::Relaxed);
    }
    /// Counts one live object of `kind` fewer: its owner destroyed it (the G-buffer pass,
    /// feature `render`).
    #[cfg_attr(not(feature = "render"), allow(dead_code))]
    pub(crate) fn count_destroyed(&self, kind: Kind) {
        self.counter(kind).fetch_sub(1, Ordering::Relaxed);
    }

    /// Resets the unit tests' creation counter and makes creation `k` fail (0: none).
    #[cfg(test)]
    pub(crate) fn inject_failure_at(&self, k: u64) {
        self.creations.store(0, Ordering::Relaxed);
        self.fail_creation.store(k, Ordering::Relaxed);
    }
    /// Creations counted since [`Device::inject_failure_at`].
    #[cfg(test)]
    pub(crate) fn creations(&self) -> u64 {
        self.creations.load(Ordering::Relaxed)
    }

    fn counter(&self, kind: Kind) -> &AtomicUsize {
        match kind {
            Kind::Buffer => &self.live.buffers,
            Kind::DescriptorPool => &self.live.descriptor_pools,
            Kind::BufferView => &self.live.buffer_views,
            Kind::QueryPool => &self.live.query_pools,
            Kind::SetLayout => &self.live.set_layouts,
            Kind::PipelineLayout => &self.live.pipeline_layouts,
            Kind::Pipeline => &self.live.pipelines,
        }
    }

    fn pending(&self) -> MutexGuard<'_, Pending> {
        self.pending.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Destroys `obj` (dropped by its owner), or keeps it until no submission is pending when
    /// one is ([`super::pending`]).
    pub(crate) fn retire(&self, obj: Retired) {
        let mut pending = self.pending();
        if pending.submissions.is_empty() {
            drop(pending);
            // SAFETY: created by this device's library objects; no pending work uses it (every
            // submission not pending has been waited for).
            unsafe { self.destroy(obj) };
        } else {
            pending.retired.push(obj);
        }
    }

    /// # Safety
    /// `obj` was created on this device and no pending work uses it.
    unsafe fn destroy(&self, obj: Retired) {
        let d = &self.device;
        // SAFETY: forwarded caller contract.
        let kind = unsafe {
            match obj {
                Retired::Buffer {
                    raw,
                    allocation,
                    reserved,
                } => {
                    d.destroy_buffer(raw, None);
                    if let Some(a) = allocation {
                        let _ = self.allocator().free(a);
                    }
                    self.release(reserved);
                    Kind::Buffer
                }
                Retired::DescriptorPool(p) => {
                    d.destroy_descriptor_pool(p, None);
                    Kind::DescriptorPool
                }
                Retired::BufferView(v) => {
                    d.destroy_buffer_view(v, None);
                    Kind::BufferView
                }
                Retired::QueryPool(q) => {
                    d.destroy_query_pool(q, None);
                    Kind::QueryPool
                }
            }
        };
        self.counter(kind).fetch_sub(1, Ordering::Relaxed);
    }

    /// Waits up to the fence timeout for the submissions that outlived their calls, then frees
    /// them and what they used; [`Error::Timeout`] if they are still running. `pool` is the
    /// locked command pool.
    fn settle(&self, pool: vk::CommandPool) -> Result<()> {
        let mut pending = self.pending();
        if pending.submissions.is_empty() {
            return Ok(());
        }
        let fences: Vec<vk::Fence> = pending.submissions.iter().map(|s| s.fence).collect();
        let timeout = self.fence_timeout();
        // SAFETY: the fences belong to this device.
        match unsafe {
            self.device
                .wait_for_fences(&fences, true, duration_ns(timeout))
        } {
            Ok(()) => {}
            Err(vk::Result::TIMEOUT) => {
                return Err(Error::Timeout {
                    what: format!("{} (still running from an earlier call)", pending.what()),
                    waited: timeout,
                })
            }
            Err(r) => return Err(Error::from_vk("vkWaitForFences", r)),
        }
        let done = std::mem::take(&mut *pending);
        drop(pending);
        for s in done.submissions {
            // SAFETY: the submission finished; fence and command buffer are ours, the pool is
            // locked by the caller.
            unsafe {
                self.device.destroy_fence(s.fence, None);
                self.device.free_command_buffers(pool, &[s.cmd]);
            }
        }
        for obj in done.retired {
            // SAFETY: every submission that could use it finished.
            unsafe { self.destroy(obj) };
        }
        Ok(())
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
    /// queue and waits for it to finish, at most the fence timeout: past it [`Error::Timeout`]
    /// naming `what()` (the work: kernel and elements), and the submission with every library
    /// object dropped from then on is kept until it finishes ([`super::pending`]). Submissions
    /// are serialised by the command-pool lock; each first settles the earlier ones that timed
    /// out (or fails with [`Error::Timeout`] if they still run).
    pub(crate) fn submit_and_wait<R>(
        &self,
        what: &dyn Fn() -> String,
        record: impl FnOnce(vk::CommandBuffer) -> Result<R>,
    ) -> Result<R> {
        let pool = self.command_pool.lock().unwrap_or_else(|p| p.into_inner());
        self.settle(*pool)?;
        self.fault("vkAllocateCommandBuffers")?;
        let alloc = vk::CommandBufferAllocateInfo::default()
            .command_pool(*pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: the pool is ours and locked.
        let cmd = unsafe { self.device.allocate_command_buffers(&alloc) }
            .map_err(vk_error("vkAllocateCommandBuffers"))?[0];
        let fence = self.fault("vkCreateFence").and_then(|()| {
            // SAFETY: creating a fence on a valid device.
            unsafe {
                self.device
                    .create_fence(&vk::FenceCreateInfo::default(), None)
            }
            .map_err(vk_error("vkCreateFence"))
        });
        let fence = match fence {
            Ok(f) => f,
            Err(e) => {
                // SAFETY: `cmd` was never submitted.
                unsafe { self.device.free_command_buffers(*pool, &[cmd]) };
                return Err(e);
            }
        };
        let mut timed_out = false;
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
            {
                // The host's own submissions to a lent queue hold its lock too.
                let _host = self
                    .queue_lock
                    .as_ref()
                    .map(|l| l.lock().unwrap_or_else(|p| p.into_inner()));
                // SAFETY: the queue is externally synchronised by the pool lock held here (and
                // the host's lock where it shares the queue).
                unsafe { self.device.queue_submit(self.queue, &submit, fence) }
                    .map_err(vk_error("vkQueueSubmit"))?;
            }
            let timeout = self.fence_timeout();
            // SAFETY: the fence belongs to this device.
            match unsafe {
                self.device
                    .wait_for_fences(&[fence], true, duration_ns(timeout))
            } {
                Ok(()) => Ok(out),
                Err(vk::Result::TIMEOUT) => {
                    timed_out = true;
                    Err(Error::Timeout {
                        what: what(),
                        waited: timeout,
                    })
                }
                Err(r) => Err(Error::from_vk("vkWaitForFences", r)),
            }
        })();
        if timed_out {
            // Still running: kept, with what it uses, until it finishes.
            self.pending().submissions.push(Submission {
                fence,
                cmd,
                what: what(),
            });
        } else {
            // SAFETY: the work finished (or was never submitted); on a failed wait the device
            // is lost and destroying is still allowed.
            unsafe {
                self.device.destroy_fence(fence, None);
                self.device.free_command_buffers(*pool, &[cmd]);
            }
        }
        result
    }

    /// Settles the submissions that outlived their calls before the device is dropped: true
    /// when none runs any more (everything can be destroyed), false when one still runs after
    /// the fence timeout (then nothing may be destroyed).
    pub(crate) fn quiesce(&self) -> bool {
        let pool = self.command_pool.lock().unwrap_or_else(|p| p.into_inner());
        match self.settle(*pool) {
            Ok(()) => true,
            Err(e) => {
                log::error!(
                    "dropping a context whose device still runs work ({e}): its Vulkan objects \
                     are leaked rather than destroyed under the running work"
                );
                false
            }
        }
    }
}

// The device is shared between threads: allocator and queue are behind locks.
const _: () = {
    const fn send_sync<T: Send + Sync>() {}
    send_sync::<Device>();
};

impl Drop for Device {
    fn drop(&mut self) {
        // What is destroyed below was created by this device (or, when owned, the device,
        // messenger and instance), no other thread can use `self` any more, and no library work
        // runs (the context destroyed its kernels before). Order: cache, pool,
        // allocator (frees its memory), then for an owned device the device, the messenger
        // and the instance.
        if !self.quiesce() {
            // Work still runs on the device: destroying anything it may use (the device and
            // the loader above all) is undefined; leak it all.
            if let Some(owned) = self.owned.take() {
                // Without the `loader` feature `ash::Entry` unloads nothing; with it, forgetting
                // keeps the loader library mapped.
                #[allow(clippy::forget_non_drop)]
                std::mem::forget(owned);
            }
            return;
        }
        // SAFETY: as above. Every submission of the library has finished (each was waited for,
        // or settled just now), so no wait for the device is needed: an imported device's
        // queues, which the host may be using, are not touched (vkDeviceWaitIdle would need all
        // of them locked).
        unsafe {
            if self.owned.is_some() {
                // Our own device: also covers host work recorded into `record` forms.
                let _ = self.device.device_wait_idle();
            }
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

/// `d` in nanoseconds, saturating at `u64::MAX` (no limit).
fn duration_ns(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

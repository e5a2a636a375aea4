//! The Vulkan context: instance, device, queue, allocator, command pool, pipeline cache and the
//! lazily created kernels. Either owned (the library creates and destroys everything) or imported
//! from a host engine (the library creates and destroys only its own objects).

use std::collections::HashMap;
use std::ffi::{c_void, CStr};
use std::mem::ManuallyDrop;
use std::sync::{Arc, Mutex, MutexGuard};

use ash::vk;
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};
use gpu_allocator::{AllocationSizes, AllocatorDebugSettings};

use super::buffer::Staging;
use super::kernel::{Kernel, KernelKey, DEFAULT_WORKGROUP_SIZE};
use crate::error::{Error, Result};

/// What to install when no Vulkan loader or device is found (Debian / Ubuntu).
pub const INSTALL_HINT: &str =
    "install a Vulkan loader and driver, e.g. `apt-get install mesa-vulkan-drivers libvulkan1` \
     (lavapipe, Mesa's CPU device)";

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

/// Maps a failed Vulkan call to [`Error::Vulkan`].
pub(crate) fn vk_error(call: &'static str) -> impl Fn(vk::Result) -> Error {
    move |r| Error::Vulkan {
        call,
        result: format!("{r:?}"),
    }
}

fn env_flag(name: &str) -> bool {
    std::env::var(name).is_ok_and(|v| matches!(v.trim(), "1" | "true" | "yes" | "on"))
}

/// How an owned [`Context`] is created.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ContextOptions {
    /// Enable `VK_LAYER_KHRONOS_validation` and collect its messages (see
    /// [`Context::validation_log`]). Also switched on by the environment variable
    /// `ASG_VALIDATION=1`. Creation fails if the layer is not installed
    /// (`apt-get install vulkan-validationlayers`).
    pub validation: bool,
    /// Which device to use: `"lavapipe"` (also `"llvmpipe"` or `"cpu"`) for Mesa's CPU device,
    /// otherwise a case-insensitive substring of the device name. `None` reads the environment
    /// variable `ASG_DEVICE`; if that is unset too, a discrete GPU is preferred, then an
    /// integrated one, a virtual one, and a CPU device last.
    pub device: Option<String>,
    /// How the blocking calls reach device-local buffers: [`Staging::Auto`] (the default) maps
    /// them where their memory is host-visible and coherent and stages through copies where not;
    /// [`Staging::Always`] stages everywhere, which runs the discrete-GPU path on lavapipe. Also
    /// forced by the environment variable `ASG_FORCE_STAGING=1`. See [`super::buffer`].
    pub staging: Staging,
    /// Workgroup size (invocations, specialization constant 0) of every element-wise kernel.
    /// `None` reads the environment variable `ASG_WORKGROUP_SIZE`; if that is unset too,
    /// [`DEFAULT_WORKGROUP_SIZE`]. Creation fails with [`Error::InvalidInput`] when it is 0 or
    /// above the device's `maxComputeWorkGroupInvocations` / `maxComputeWorkGroupSize[0]`.
    pub workgroup_size: Option<u32>,
}

impl ContextOptions {
    /// The options with the environment applied: `ASG_VALIDATION=1` turns validation on,
    /// `ASG_DEVICE` picks the device unless [`ContextOptions::device`] is already set,
    /// `ASG_FORCE_STAGING=1` makes staging [`Staging::Always`].
    pub fn resolved(&self) -> Self {
        Self {
            validation: self.validation || env_flag("ASG_VALIDATION"),
            staging: resolve_staging(self.staging),
            workgroup_size: self.workgroup_size.or_else(env_workgroup_size),
            device: self.device.clone().or_else(|| {
                std::env::var("ASG_DEVICE")
                    .ok()
                    .filter(|s| !s.trim().is_empty())
            }),
        }
    }
}

/// `ASG_WORKGROUP_SIZE` as a number; unset or blank is `None`, anything else not a `u32` is
/// `Some(0)`, which creation rejects.
fn env_workgroup_size() -> Option<u32> {
    let v = std::env::var("ASG_WORKGROUP_SIZE").ok()?;
    let v = v.trim();
    (!v.is_empty()).then(|| v.parse().unwrap_or(0))
}

/// Checks a workgroup size against the device's limits.
fn check_workgroup_size(wg: u32, info: &DeviceInfo) -> Result<u32> {
    let max = info.max_compute_work_group_size[0].min(info.max_compute_work_group_invocations);
    if wg == 0 || wg > max {
        return Err(Error::InvalidInput {
            what: "workgroup_size",
            why: format!(
                "{wg} outside 1..={max} (maxComputeWorkGroupInvocations / \
                 maxComputeWorkGroupSize[0] of {}); set by ContextOptions::workgroup_size or \
                 ASG_WORKGROUP_SIZE (0 = not a number)",
                info.name
            ),
        });
    }
    Ok(wg)
}

fn resolve_staging(staging: Staging) -> Staging {
    if env_flag("ASG_FORCE_STAGING") {
        Staging::Always
    } else {
        staging
    }
}

/// What the kernels and their callers need to know about the chosen device.
#[derive(Clone, Debug, PartialEq)]
pub struct DeviceInfo {
    /// `VkPhysicalDeviceProperties::deviceName` (lavapipe: `llvmpipe (LLVM …)`).
    pub name: String,
    /// Discrete, integrated, virtual or CPU.
    pub device_type: vk::PhysicalDeviceType,
    /// The device's Vulkan version (`vk::api_version_major(..)` etc. decode it).
    pub api_version: u32,
    /// Largest range one storage-buffer descriptor may cover, in bytes (lavapipe: 128 MiB).
    pub max_storage_buffer_range: u32,
    /// Required alignment of storage-buffer descriptor offsets, in bytes.
    pub min_storage_buffer_offset_alignment: u64,
    /// Largest workgroup count per dispatch, per dimension.
    pub max_compute_work_group_count: [u32; 3],
    /// Largest workgroup size (invocations).
    pub max_compute_work_group_invocations: u32,
    /// Largest workgroup size per dimension.
    pub max_compute_work_group_size: [u32; 3],
    /// Push-constant space, in bytes (at least 128).
    pub max_push_constants_size: u32,
    /// The default subgroup size (lavapipe: 8 on AVX2 hosts).
    pub subgroup_size: u32,
    /// Nanoseconds per timestamp tick.
    pub timestamp_period_ns: f32,
    /// Valid bits of timestamps on the compute queue (0: no timestamps).
    pub timestamp_valid_bits: u32,
    /// The property flags of each memory type, in index order.
    pub memory_types: Vec<vk::MemoryPropertyFlags>,
    /// The size of each memory heap, in bytes.
    pub memory_heaps: Vec<u64>,
}

impl DeviceInfo {
    /// True for a CPU device (lavapipe).
    pub fn is_cpu(&self) -> bool {
        self.device_type == vk::PhysicalDeviceType::CPU
    }
    /// The device's Vulkan version as `major.minor.patch`.
    pub fn api_version_string(&self) -> String {
        let v = self.api_version;
        format!(
            "{}.{}.{}",
            vk::api_version_major(v),
            vk::api_version_minor(v),
            vk::api_version_patch(v)
        )
    }
}

/// The messages the validation layer (and loader) reported, warnings and errors, in order.
/// Cheap to clone; clones share the log, so it can be read after the [`Context`] is gone
/// (messages from device and instance destruction included).
#[derive(Clone, Debug, Default)]
pub struct ValidationLog(Arc<Mutex<Vec<String>>>);

impl ValidationLog {
    /// A copy of every message so far.
    pub fn messages(&self) -> Vec<String> {
        self.lock().clone()
    }
    /// Removes and returns every message so far.
    pub fn take(&self) -> Vec<String> {
        std::mem::take(&mut *self.lock())
    }
    /// True when nothing was reported.
    pub fn is_empty(&self) -> bool {
        self.lock().is_empty()
    }
    fn lock(&self) -> MutexGuard<'_, Vec<String>> {
        // A poisoned log still holds valid strings.
        self.0.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// Receives every validation message; `user` is the `Mutex<Vec<String>>` inside a
/// [`ValidationLog`] that outlives the messenger (and the instance).
unsafe extern "system" fn debug_callback(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user: *mut c_void,
) -> vk::Bool32 {
    // SAFETY: the layer passes a valid callback-data pointer (or null) for the call's duration,
    // and its strings are NUL-terminated or null, which `*_as_c_str` handle.
    let (id, text) = unsafe {
        match data.as_ref() {
            Some(d) => (
                d.message_id_name_as_c_str()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default(),
                d.message_as_c_str()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default(),
            ),
            None => (String::new(), String::new()),
        }
    };
    let line = format!("[{severity:?} {types:?}] {id}: {text}");
    eprintln!("vulkan: {line}");
    // SAFETY: `user` is `Arc::as_ptr` of the log's mutex, kept alive by the Context (and the
    // instance-creation chain) until after the messenger and the instance are destroyed.
    if let Some(log) = unsafe { (user as *const Mutex<Vec<String>>).as_ref() } {
        log.lock().unwrap_or_else(|p| p.into_inner()).push(line);
    }
    vk::FALSE
}

/// A Vulkan device supplied by a host engine, for [`Context::import`]. The host keeps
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

/// Objects that exist only in an owned context.
struct Owned {
    debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    /// Keeps the loader library loaded until after `vkDestroyInstance`.
    _entry: ash::Entry,
}

/// The Vulkan backend's context: a device, one compute queue, memory, and the kernels.
///
/// **Memory.** The blocking calls ([`Context::eval_asg`], [`Context::integral`], …) keep their
/// kernels' buffers in device-local memory ([`super::Buffer::storage`]) and reach them one of two
/// ways, per buffer, by the memory type it got (details and costs in [`super::buffer`]):
/// - *direct mapping* where device-local memory is also host-visible and coherent (lavapipe,
///   unified-memory and resizable-BAR GPUs): inputs are packed straight into the buffers, outputs
///   read from them; each chunk is one submission of the dispatch and a `SHADER_WRITE →
///   HOST_READ` barrier;
/// - *staging* where it is not (most discrete GPUs) or when [`ContextOptions::staging`] is
///   [`Staging::Always`] (`ASG_FORCE_STAGING=1`): inputs are packed into host-visible upload
///   buffers, and each chunk is one command buffer of upload copies, `TRANSFER_WRITE →
///   SHADER_READ`, the dispatch, `SHADER_WRITE → TRANSFER_READ`, the readback copy and
///   `TRANSFER_WRITE → HOST_READ`. It costs a device-side copy of every input and output
///   (over PCIe on a discrete GPU) and twice the chunk buffers' memory, and keeps the kernels
///   on the fast memory.
///
/// Both paths give bitwise the same results.
///
/// Dropping it waits for the device to go idle and destroys what the library created, in
/// reverse order; an imported context leaves the host's device and instance alone.
pub struct Context {
    kernels: Mutex<HashMap<KernelKey, Arc<Kernel>>>,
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
    workgroup_size: u32,
}

impl Context {
    /// An owned context with default options and the environment applied
    /// (`ASG_VALIDATION`, `ASG_DEVICE`, see [`ContextOptions`]).
    ///
    /// Fails with [`Error::NoDevice`] (saying what to install) when there is no Vulkan loader or
    /// no device with a compute queue.
    #[cfg(feature = "loader")]
    pub fn new() -> Result<Self> {
        Self::with_options(&ContextOptions::default())
    }

    /// An owned context: loads the Vulkan loader (`libvulkan.so.1`), creates an instance and a
    /// device as `options` (with the environment applied, see [`ContextOptions::resolved`]) say.
    #[cfg(feature = "loader")]
    pub fn with_options(options: &ContextOptions) -> Result<Self> {
        // SAFETY: loading the system loader runs its initialisers; it is the documented way to
        // use a dynamically loaded Vulkan and nothing else in the process is touched.
        let entry = unsafe { ash::Entry::load() }.map_err(|e| {
            Error::NoDevice(format!(
                "cannot load the Vulkan loader ({e}); {INSTALL_HINT}"
            ))
        })?;
        Self::with_entry(entry, options)
    }

    /// An owned context from an already loaded `entry` (e.g. a statically linked loader).
    pub fn with_entry(entry: ash::Entry, options: &ContextOptions) -> Result<Self> {
        let options = options.resolved();
        let validation = ValidationLog::default();

        let mut layers = Vec::new();
        let mut extensions = Vec::new();
        // Synchronization validation also checks the barriers (where the layer offers it).
        let mut sync_validation = false;
        if options.validation {
            // SAFETY: plain enumeration calls on a loaded entry.
            let available = unsafe { entry.enumerate_instance_layer_properties() }
                .map_err(vk_error("vkEnumerateInstanceLayerProperties"))?;
            if !available
                .iter()
                .any(|l| l.layer_name_as_c_str() == Ok(VALIDATION_LAYER))
            {
                return Err(Error::NoDevice(
                    "validation was requested (ASG_VALIDATION=1 or ContextOptions::validation) \
                     but VK_LAYER_KHRONOS_validation is not installed; install it with \
                     `apt-get install vulkan-validationlayers`"
                        .into(),
                ));
            }
            layers.push(VALIDATION_LAYER.as_ptr());
            extensions.push(ash::ext::debug_utils::NAME.as_ptr());
            // SAFETY: as above, for the layer's own extensions.
            let layer_ext =
                unsafe { entry.enumerate_instance_extension_properties(Some(VALIDATION_LAYER)) }
                    .unwrap_or_default();
            sync_validation = layer_ext
                .iter()
                .any(|e| e.extension_name_as_c_str() == Ok(ash::ext::validation_features::NAME));
            if sync_validation {
                extensions.push(ash::ext::validation_features::NAME.as_ptr());
            }
        }

        let log_ptr = Arc::as_ptr(&validation.0) as *mut c_void;
        let mut messenger_info = vk::DebugUtilsMessengerCreateInfoEXT::default()
            .message_severity(
                vk::DebugUtilsMessageSeverityFlagsEXT::WARNING
                    | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR,
            )
            .message_type(
                vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                    | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                    | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
            )
            .pfn_user_callback(Some(debug_callback))
            .user_data(log_ptr);

        let app = vk::ApplicationInfo::default()
            .application_name(c"asg")
            .engine_name(c"asg")
            .api_version(vk::API_VERSION_1_1);
        let mut instance_info = vk::InstanceCreateInfo::default()
            .application_info(&app)
            .enabled_layer_names(&layers)
            .enabled_extension_names(&extensions);
        let enables = [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];
        let mut features =
            vk::ValidationFeaturesEXT::default().enabled_validation_features(&enables);
        if options.validation {
            // Also reports on vkCreateInstance / vkDestroyInstance themselves.
            instance_info = instance_info.push_next(&mut messenger_info);
            if sync_validation {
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
                vk_error("vkCreateInstance")(r)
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
        Self::assemble(
            parts,
            instance,
            physical_device,
            device,
            queue_family_index,
            queue,
            Some(owned),
            validation,
            options.staging,
        )
        .with_workgroup_size(options.workgroup_size)
    }

    /// A context on a host engine's device (the embedding case). The library creates only its
    /// own allocator, command pool, pipeline cache and kernels, and destroys only those.
    ///
    /// # Safety
    /// All handles in `host` must be valid, belong together, and outlive the returned context;
    /// the device must have been created with Vulkan 1.1 or later, and the host must not use
    /// `host.queue` concurrently with this context's blocking calls.
    pub unsafe fn import(host: HostDevice) -> Result<Self> {
        let parts = LibraryParts::new(
            &host.instance,
            host.physical_device,
            &host.device,
            host.queue_family_index,
        )?;
        Self::assemble(
            parts,
            host.instance,
            host.physical_device,
            host.device,
            host.queue_family_index,
            host.queue,
            None,
            ValidationLog::default(),
            resolve_staging(Staging::Auto),
        )
        .with_workgroup_size(env_workgroup_size())
    }

    #[allow(clippy::too_many_arguments)]
    fn assemble(
        parts: LibraryParts,
        instance: ash::Instance,
        physical_device: vk::PhysicalDevice,
        device: ash::Device,
        queue_family_index: u32,
        queue: vk::Queue,
        owned: Option<Owned>,
        validation: ValidationLog,
        staging: Staging,
    ) -> Self {
        let info = device_info(&instance, physical_device, queue_family_index);
        Self {
            kernels: Mutex::new(HashMap::new()),
            pipeline_cache: parts.pipeline_cache,
            command_pool: Mutex::new(parts.command_pool),
            allocator: ManuallyDrop::new(Mutex::new(parts.allocator)),
            queue,
            queue_family_index,
            physical_device,
            device,
            instance,
            info,
            owned,
            validation,
            staging,
            workgroup_size: DEFAULT_WORKGROUP_SIZE,
        }
    }

    /// Sets the element-wise kernels' workgroup size (`None`: the default), checked against the
    /// device; on error the context is dropped (destroying what it owns).
    fn with_workgroup_size(mut self, wg: Option<u32>) -> Result<Self> {
        self.workgroup_size =
            check_workgroup_size(wg.unwrap_or(DEFAULT_WORKGROUP_SIZE), &self.info)?;
        Ok(self)
    }

    /// The workgroup size every element-wise kernel is built with
    /// ([`ContextOptions::workgroup_size`], `ASG_WORKGROUP_SIZE`, else
    /// [`DEFAULT_WORKGROUP_SIZE`]).
    pub fn workgroup_size(&self) -> u32 {
        self.workgroup_size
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
    /// The logical device (for hosts recording the `record_*` forms).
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

    pub(crate) fn allocator(&self) -> MutexGuard<'_, Allocator> {
        self.allocator.lock().unwrap_or_else(|p| p.into_inner())
    }
    pub(crate) fn pipeline_cache(&self) -> vk::PipelineCache {
        self.pipeline_cache
    }
    pub(crate) fn kernel_cache(&self) -> MutexGuard<'_, HashMap<KernelKey, Arc<Kernel>>> {
        self.kernels.lock().unwrap_or_else(|p| p.into_inner())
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
                return Err(vk_error("vkCreateFence")(r));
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

// The context is shared between threads: kernels, allocator and queue are behind locks.
const _: () = {
    const fn send_sync<T: Send + Sync>() {}
    send_sync::<Context>();
};

impl Drop for Context {
    fn drop(&mut self) {
        // SAFETY: everything destroyed here was created by this context (or, when owned, the
        // device, messenger and instance), no other thread can use `self` any more, and the
        // device is idle first. Order: kernels, cache, pool, allocator (frees its memory),
        // then for an owned context the device, the messenger and the instance.
        unsafe {
            let _ = self.device.device_wait_idle();
            for (_, kernel) in self
                .kernels
                .get_mut()
                .unwrap_or_else(|p| p.into_inner())
                .drain()
            {
                kernel.destroy(&self.device);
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
                return Err(vk_error("vkCreatePipelineCache")(r));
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

fn is_lavapipe_alias(wanted: &str) -> bool {
    matches!(wanted, "lavapipe" | "llvmpipe" | "cpu")
}

fn type_rank(t: vk::PhysicalDeviceType) -> u32 {
    match t {
        vk::PhysicalDeviceType::DISCRETE_GPU => 4,
        vk::PhysicalDeviceType::INTEGRATED_GPU => 3,
        vk::PhysicalDeviceType::VIRTUAL_GPU => 2,
        vk::PhysicalDeviceType::CPU => 1,
        _ => 0,
    }
}

/// Picks the physical device and its first compute-capable queue family.
fn pick_physical_device(
    instance: &ash::Instance,
    wanted: Option<&str>,
) -> Result<(vk::PhysicalDevice, u32)> {
    // SAFETY: plain enumeration on a valid instance.
    let devices = unsafe { instance.enumerate_physical_devices() }
        .map_err(vk_error("vkEnumeratePhysicalDevices"))?;
    let mut seen = Vec::new();
    let mut best: Option<(u32, vk::PhysicalDevice, u32)> = None;
    let wanted = wanted.map(|w| w.trim().to_lowercase());
    for pd in devices {
        // SAFETY: `pd` was enumerated from this instance.
        let props = unsafe { instance.get_physical_device_properties(pd) };
        let name = props
            .device_name_as_c_str()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        // SAFETY: as above.
        let families = unsafe { instance.get_physical_device_queue_family_properties(pd) };
        let family = families
            .iter()
            .position(|f| f.queue_flags.contains(vk::QueueFlags::COMPUTE) && f.queue_count > 0);
        let api_ok = props.api_version >= vk::API_VERSION_1_1;
        seen.push(format!(
            "{name} ({:?}, Vulkan {}.{}{})",
            props.device_type,
            vk::api_version_major(props.api_version),
            vk::api_version_minor(props.api_version),
            if family.is_none() {
                ", no compute queue"
            } else {
                ""
            }
        ));
        let (Some(family), true) = (family, api_ok) else {
            continue;
        };
        if let Some(w) = &wanted {
            let hit = if is_lavapipe_alias(w) {
                props.device_type == vk::PhysicalDeviceType::CPU
                    || name.to_lowercase().contains("llvmpipe")
            } else {
                name.to_lowercase().contains(w.as_str())
            };
            if !hit {
                continue;
            }
        }
        let rank = type_rank(props.device_type);
        if best.is_none_or(|(r, _, _)| rank > r) {
            best = Some((rank, pd, family as u32));
        }
    }
    match best {
        Some((_, pd, family)) => Ok((pd, family)),
        None => {
            let found = if seen.is_empty() {
                "none".to_string()
            } else {
                seen.join("; ")
            };
            Err(Error::NoDevice(match wanted {
                Some(w) => format!(
                    "no Vulkan 1.1 compute device matches ASG_DEVICE / ContextOptions::device \
                     = {w:?} (devices found: {found}); for lavapipe {INSTALL_HINT}"
                ),
                None => format!(
                    "no Vulkan 1.1 device with a compute queue (devices found: {found}); \
                     {INSTALL_HINT}"
                ),
            }))
        }
    }
}

fn device_info(instance: &ash::Instance, pd: vk::PhysicalDevice, family: u32) -> DeviceInfo {
    let mut subgroup = vk::PhysicalDeviceSubgroupProperties::default();
    let mut props2 = vk::PhysicalDeviceProperties2::default().push_next(&mut subgroup);
    // SAFETY: Vulkan 1.1 core query on a device of this instance; the chain refers to locals.
    unsafe { instance.get_physical_device_properties2(pd, &mut props2) };
    let props = props2.properties;
    // SAFETY: as above.
    let families = unsafe { instance.get_physical_device_queue_family_properties(pd) };
    // SAFETY: as above.
    let mem = unsafe { instance.get_physical_device_memory_properties(pd) };
    let limits = props.limits;
    DeviceInfo {
        name: props
            .device_name_as_c_str()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        device_type: props.device_type,
        api_version: props.api_version,
        max_storage_buffer_range: limits.max_storage_buffer_range,
        min_storage_buffer_offset_alignment: limits.min_storage_buffer_offset_alignment,
        max_compute_work_group_count: limits.max_compute_work_group_count,
        max_compute_work_group_invocations: limits.max_compute_work_group_invocations,
        max_compute_work_group_size: limits.max_compute_work_group_size,
        max_push_constants_size: limits.max_push_constants_size,
        subgroup_size: subgroup.subgroup_size,
        timestamp_period_ns: limits.timestamp_period,
        timestamp_valid_bits: if limits.timestamp_compute_and_graphics == vk::TRUE {
            families
                .get(family as usize)
                .map_or(0, |f| f.timestamp_valid_bits)
        } else {
            0
        },
        memory_types: mem
            .memory_types_as_slice()
            .iter()
            .map(|t| t.property_flags)
            .collect(),
        memory_heaps: mem.memory_heaps_as_slice().iter().map(|h| h.size).collect(),
    }
}

/// The unit tests' device: a validated context on lavapipe (or `ASG_DEVICE`), or `None` with a
/// SKIP line when there is none — unless `CI` is set or `ASG_REQUIRE_GPU=1`, then it panics
/// (CI must never skip the GPU tests silently).
#[cfg(all(test, feature = "loader"))]
pub(crate) fn test_context(test: &str) -> Option<Context> {
    let options = ContextOptions {
        validation: true,
        device: Some(std::env::var("ASG_DEVICE").unwrap_or_else(|_| "lavapipe".into())),
        ..Default::default()
    };
    match Context::with_options(&options) {
        Ok(c) => Some(c),
        Err(Error::NoDevice(why))
            if std::env::var_os("CI").is_none()
                && std::env::var("ASG_REQUIRE_GPU").as_deref() != Ok("1") =>
        {
            eprintln!("SKIP {test}: {why}");
            None
        }
        Err(e) => panic!("{test}: a Vulkan device is required: {e}"),
    }
}

//! The [`Context`]: a [`Device`] and the kernels built on it, with the workgroup size they are
//! built with. Owned ([`Context::new`], [`Context::with_options`], [`Context::with_entry`]) or
//! imported from a host engine ([`Context::import`]).

use std::sync::Arc;

use super::buffer::BufferRange;
use super::device::{Device, HostDevice};
use super::kernel::{Bindings, Kernel, KernelCache, KernelSpec};
use super::options::{ContextOptions, ImportOptions};
use super::usage::Usage;
use crate::error::Result;

/// The Vulkan backend's context: a [`Device`] (one compute queue, memory) and the kernels. The
/// device's own methods ([`Device::raw`], [`Device::validation_log`], …) are reached through
/// [`Context::device`].
///
/// **Memory.** The blocking calls ([`Context::eval`], [`Context::integral`], …, and
/// [`Context::run`] for any [`super::Op`]) keep their kernels' buffers in device-local memory
/// ([`super::Buffer::storage`]) and reach them one of two ways, per buffer, by the memory type
/// it got (details and costs in [`super::buffer`]):
/// - *direct mapping* where device-local memory is also host-visible and coherent (lavapipe,
///   unified-memory and resizable-BAR GPUs): inputs are packed straight into the buffers, outputs
///   read from them; each chunk is one submission of the dispatch and a `SHADER_WRITE →
///   HOST_READ` barrier;
/// - *staging* where it is not (most discrete GPUs) or when [`ContextOptions::staging`] is
///   [`super::Staging::Always`]: inputs are packed into host-visible
///   upload buffers, and each chunk is one command buffer of upload copies, `TRANSFER_WRITE →
///   SHADER_READ`, the dispatch, `SHADER_WRITE → TRANSFER_READ`, the readback copy and
///   `TRANSFER_WRITE → HOST_READ`. It costs a device-side copy of every input and output
///   (over PCIe on a discrete GPU) and twice the chunk buffers' memory, and keeps the kernels
///   on the fast memory.
///
/// Both paths give bitwise the same results. Running out of memory (the device's, or
/// [`ContextOptions::memory_budget`]) is [`crate::Error::OutOfMemory`] and leaves the context usable.
///
/// **Threads.** A context is `Send + Sync`: any number of threads may share one (`&Context`,
/// or an `Arc`) and call every blocking operator at once; each call packs, allocates and reads
/// back on its own thread, and the submissions are serialised by the context's command-pool
/// lock (one chunk's submit and fence wait at a time), so results are bitwise those of the same
/// calls made one after another. The host may meanwhile record the `record` forms into its
/// own command buffers on any thread, and use every queue but the one the context submits to
/// ([`Device::queue`]). An owned context's queue is its own. An imported context submits to
/// [`HostDevice::queue`]: either the host leaves that queue alone during the blocking calls
/// (the [`Context::import`] contract), or it passes its queue lock in
/// [`ImportOptions::queue_lock`] and holds it around its own use of the queue; the library
/// holds it only around each `vkQueueSubmit`, never while it waits for the fence.
///
/// **Waiting.** Every blocking call waits at most [`ContextOptions::fence_timeout`] (by default
/// [`super::DEFAULT_FENCE_TIMEOUT`]) for each submission; past it the call fails with
/// [`crate::Error::Timeout`], naming the kernel and the elements, and the context stays usable
/// once that work ends (what it holds meanwhile: [`crate::Error::Timeout`]).
///
/// Dropping it destroys its kernels, then the device as [`Device`] says.
pub struct Context {
    kernels: KernelCache,
    workgroup_size: u32,
    device: Device,
}

impl Context {
    /// An owned context with default options ([`ContextOptions::default`]: no validation, the
    /// best device, automatic staging, …). The environment is not read (a program that wants
    /// `ASG_DEVICE` and the like: `Context::with_options(&ContextOptions::default().with_env())`).
    ///
    /// Fails with [`crate::Error::NoDevice`] (saying what to install) when there is no Vulkan loader or
    /// no device with a compute queue.
    ///
    /// ```no_run
    /// use asg::gpu::Context;
    /// use asg::math::{Asg, Frame, Vec3};
    ///
    /// let ctx = Context::new()?;
    /// let lobe = Asg::new(Frame::from_axis(Vec3::new(0.0, 0.0, 1.0))?, 4.0, 2.0, 1.0)?;
    /// let values = ctx.eval(&[lobe, lobe], &[Vec3::new(0.0, 0.0, 1.0), Vec3::new(0.0, 0.6, 0.8)])?;
    /// assert_eq!(values[0], 1.0);
    /// # Ok::<(), asg::Error>(())
    /// ```
    #[cfg(feature = "loader")]
    pub fn new() -> Result<Self> {
        Self::with_options(&ContextOptions::default())
    }

    /// An owned context: loads the Vulkan loader (`libvulkan.so.1`), creates an instance and a
    /// device as `options` say.
    #[cfg(feature = "loader")]
    pub fn with_options(options: &ContextOptions) -> Result<Self> {
        // SAFETY: loading the system loader runs its initialisers; it is the documented way to
        // use a dynamically loaded Vulkan and nothing else in the process is touched.
        let entry = unsafe { ash::Entry::load() }.map_err(|e| {
            crate::Error::NoDevice(format!(
                "cannot load the Vulkan loader ({e}); {}",
                super::INSTALL_HINT
            ))
        })?;
        Self::with_entry(entry, options)
    }

    /// An owned context from an already loaded `entry` (e.g. a statically linked loader).
    pub fn with_entry(entry: ash::Entry, options: &ContextOptions) -> Result<Self> {
        let device = Device::create(entry, options)?;
        Self::on(
            device,
            options.workgroup_size_or_default(),
            "set by ContextOptions::workgroup_size",
        )
    }

    /// A context on a host engine's device (the embedding case), made as `options` say
    /// (workgroup size, staging, memory budget, fence timeout, the host's queue lock). The
    /// library creates only its own allocator, command pool, pipeline cache and kernels, and
    /// destroys only those.
    ///
    /// ```no_run
    /// use asg::gpu::{Context, HostDevice, ImportOptions};
    /// # fn host_handles() -> HostDevice { unimplemented!() }
    /// // The engine's own instance, physical device, device and a compute queue.
    /// let host: HostDevice = host_handles();
    /// let options = ImportOptions { workgroup_size: Some(128), ..Default::default() };
    /// // SAFETY: the handles are valid, belong together and outlive `ctx`; the engine does not
    /// // use `host.queue` during the library's blocking calls (no queue lock is shared).
    /// let ctx = unsafe { Context::import(host.clone(), &options) }?;
    /// assert_eq!(ctx.workgroup_size(), 128);
    /// assert!(!ctx.device().is_owned());
    /// drop(ctx); // destroys the library's objects only; the engine's device lives on
    /// # Ok::<(), asg::Error>(())
    /// ```
    ///
    /// # Safety
    /// All handles in `host` must be valid, belong together, and outlive the returned context;
    /// the device must have been created with Vulkan 1.1 or later, and the host must not use
    /// `host.queue` concurrently with this context's blocking calls unless it holds
    /// [`ImportOptions::queue_lock`] around each use.
    pub unsafe fn import(host: HostDevice, options: &ImportOptions) -> Result<Self> {
        // SAFETY: forwarded caller contract.
        let device = unsafe { Device::import(host, options) }?;
        Self::on(
            device,
            options
                .workgroup_size
                .unwrap_or(super::DEFAULT_WORKGROUP_SIZE),
            "set by ImportOptions::workgroup_size",
        )
    }

    /// The context on `device` with element-wise kernels of workgroup size `wg`, checked
    /// against the device (`source` says where it came from); on error the device is dropped.
    fn on(device: Device, wg: u32, source: &str) -> Result<Self> {
        let workgroup_size = device.info().check_workgroup_size(wg, source)?;
        Ok(Self {
            kernels: KernelCache::default(),
            workgroup_size,
            device,
        })
    }

    /// The Vulkan device the context runs on: its [`Device::info`], buffers, staging and
    /// submissions (the layer below the operators).
    ///
    /// ```no_run
    /// let ctx = asg::gpu::Context::new()?;
    /// println!("{}", ctx.device().info().name);
    /// # Ok::<(), asg::Error>(())
    /// ```
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// What the device is and can do (the same as `self.device().info()`).
    pub fn info(&self) -> &super::DeviceInfo {
        self.device.info()
    }

    /// The workgroup size every element-wise kernel is built with
    /// ([`ContextOptions::workgroup_size`] / [`ImportOptions::workgroup_size`], else
    /// [`super::DEFAULT_WORKGROUP_SIZE`]).
    pub fn workgroup_size(&self) -> u32 {
        self.workgroup_size
    }

    /// What the context holds right now: the device's [`Usage`] (the allocator's report, live
    /// buffers, descriptor pools, buffer views, query pools, pending submissions, the live
    /// G-buffer passes' layouts and pipelines) and the kernels built so far (a set layout, a
    /// pipeline layout and a pipeline each). Between blocking calls, with no pass alive, the
    /// allocations, buffers, descriptor pools, views and query pools are 0; layouts and
    /// pipelines grow only with new (kernel, constants) pairs.
    ///
    /// ```no_run
    /// use asg::gpu::Context;
    /// let ctx = Context::new()?;
    /// let z = asg::Vec3::new(0.0, 0.0, 1.0);
    /// let lobe = asg::Asg::new(asg::Frame::from_axis(z)?, 4.0, 2.0, 1.0)?;
    /// ctx.eval(&[lobe], &[asg::Vec3::new(0.0, 0.0, 1.0)])?;
    /// let usage = ctx.usage();
    /// assert_eq!((usage.allocations, usage.buffers, usage.descriptor_pools), (0, 0, 0));
    /// assert_eq!(usage.pipelines, 1);
    /// # Ok::<(), asg::Error>(())
    /// ```
    pub fn usage(&self) -> Usage {
        let (device, kernels) = (self.device.usage(), self.kernels.len());
        Usage {
            descriptor_set_layouts: device.descriptor_set_layouts + kernels,
            pipeline_layouts: device.pipeline_layouts + kernels,
            pipelines: device.pipelines + kernels,
            ..device
        }
    }

    /// The kernel `spec` specialised with `constants` (constant 0 = workgroup size, which must
    /// be between 1 and the device's `maxComputeWorkGroupSize[0]`), built on first use.
    ///
    /// Errors: [`crate::Error::InvalidInput`] for a workgroup size outside the device's limits; device
    /// errors.
    pub fn kernel(&self, spec: KernelSpec, constants: &[u32]) -> Result<Arc<Kernel>> {
        let wg = constants.first().copied().unwrap_or(0);
        self.info()
            .check_workgroup_size(wg, &format!("constant 0 of kernel {}", spec.name))?;
        self.kernels.get(&self.device, spec, constants)
    }

    /// Binds `buffers` (one per binding of `kernel`, in order) into a descriptor set owned by the
    /// returned [`Bindings`]. Checks offsets against `minStorageBufferOffsetAlignment`, sizes
    /// against `maxStorageBufferRange` and that each range holds whole elements.
    ///
    /// Errors: [`crate::Error::Batch`] for a wrong number of buffers or a range the device cannot bind.
    pub fn bind(&self, kernel: Arc<Kernel>, buffers: &[BufferRange]) -> Result<Bindings<'_>> {
        Bindings::new(&self.device, kernel, buffers)
    }
}

impl AsRef<Device> for Context {
    fn as_ref(&self) -> &Device {
        &self.device
    }
}

impl AsRef<Device> for Device {
    fn as_ref(&self) -> &Device {
        self
    }
}

impl Drop for Context {
    fn drop(&mut self) {
        // Work a timed-out call left running may still use the kernels: settle it first, and
        // where it still runs leave them (and, as the device's drop then does, everything).
        if !self.device.quiesce() {
            return;
        }
        // SAFETY: no Bindings can outlive the context (they borrow it), and no submission of
        // the library runs (each was waited for or settled). The device itself is destroyed
        // after this, when the field drops.
        unsafe { self.kernels.destroy(&self.device) };
    }
}

/// The unit tests' device: a validated context on lavapipe (or `ASG_DEVICE`, the rest of the
/// environment applied by [`ContextOptions::with_env`]), or `None` with a SKIP line when there
/// is none — unless `CI` is set or `ASG_REQUIRE_GPU=1`, then it panics (CI must never skip the
/// GPU tests silently).
#[cfg(all(test, feature = "loader"))]
pub(crate) fn test_context(test: &str) -> Option<Context> {
    test_context_with(test, ContextOptions::default())
}

/// As [`test_context`], with `options` for the rest (validation is always on).
#[cfg(all(test, feature = "loader"))]
pub(crate) fn test_context_with(test: &str, options: ContextOptions) -> Option<Context> {
    let mut options = options.with_env();
    options.validation = true;
    options.device.get_or_insert_with(|| "lavapipe".into());
    match Context::with_options(&options) {
        Ok(c) => Some(c),
        Err(crate::Error::NoDevice(why))
            if std::env::var_os("CI").is_none()
                && std::env::var("ASG_REQUIRE_GPU").as_deref() != Ok("1") =>
        {
            eprintln!("SKIP {test}: {why}");
            None
        }
        Err(e) => panic!("{test}: a Vulkan device is required: {e}"),
    }
}

/// Fails a unit test if the validation layer reported anything on `ctx`.
#[cfg(all(test, feature = "loader"))]
pub(crate) fn assert_validation_clean(ctx: &Context) {
    let messages = ctx.device().validation_log().messages();
    assert!(messages.is_empty(), "{messages:?}");
}

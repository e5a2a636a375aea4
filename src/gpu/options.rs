//! How an owned context is created ([`ContextOptions`]) and the environment variables that
//! override it; [`Staging`], the host-access mode of device-local buffers.

/// What to install when no Vulkan loader or device is found (Debian / Ubuntu).
pub const INSTALL_HINT: &str =
    "install a Vulkan loader and driver, e.g. `apt-get install mesa-vulkan-drivers libvulkan1` \
     (lavapipe, Mesa's CPU device)";

/// The workgroup size of the element-wise kernels unless [`ContextOptions::workgroup_size`]
/// (or `ASG_WORKGROUP_SIZE`) asks for another (specialization constant 0).
pub const DEFAULT_WORKGROUP_SIZE: u32 = 64;

/// Whether [`super::Buffer::write`] / [`super::Buffer::read`] (and the blocking bulk calls) may
/// map device-local memory directly, or always copy through staging buffers. Set with
/// [`ContextOptions::staging`] or the environment variable `ASG_FORCE_STAGING=1`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Staging {
    /// Map device-local memory where it is host-visible and host-coherent, stage where not.
    #[default]
    Auto,
    /// Always stage, even where the memory could be mapped: exercises (and measures) the
    /// discrete-GPU path on lavapipe.
    Always,
}

/// How an owned [`super::Context`] is created.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ContextOptions {
    /// Enable `VK_LAYER_KHRONOS_validation` and collect its messages (see
    /// [`super::Device::validation_log`]). Also switched on by the environment variable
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
    /// forced by the environment variable `ASG_FORCE_STAGING=1`. See [`super::Buffer`].
    pub staging: Staging,
    /// Workgroup size (invocations, specialization constant 0) of every element-wise kernel.
    /// `None` reads the environment variable `ASG_WORKGROUP_SIZE`; if that is unset too,
    /// [`DEFAULT_WORKGROUP_SIZE`]. Creation fails with [`crate::Error::InvalidInput`] when it is
    /// 0 or above the device's `maxComputeWorkGroupInvocations` / `maxComputeWorkGroupSize[0]`.
    pub workgroup_size: Option<u32>,
    /// The most bytes of buffers the library keeps allocated at once (`None`: no limit beyond
    /// the device's). A buffer that would pass it fails with [`crate::Error::OutOfMemory`], as
    /// an allocation the device refuses does, and the context stays usable: a way to keep the
    /// library inside a share of a host's memory, and to test the out-of-memory path cheaply.
    pub memory_budget: Option<u64>,
}

impl ContextOptions {
    /// The options with the environment applied: `ASG_VALIDATION=1` turns validation on,
    /// `ASG_DEVICE` picks the device unless [`ContextOptions::device`] is already set,
    /// `ASG_FORCE_STAGING=1` makes staging [`Staging::Always`], `ASG_WORKGROUP_SIZE` sets the
    /// workgroup size unless [`ContextOptions::workgroup_size`] is already set.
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
            memory_budget: self.memory_budget,
        }
    }

    /// The workgroup size to build kernels with (before the device's limits are checked).
    pub(crate) fn workgroup_size_or_default(&self) -> u32 {
        self.workgroup_size.unwrap_or(DEFAULT_WORKGROUP_SIZE)
    }
}

fn env_flag(name: &str) -> bool {
    std::env::var(name).is_ok_and(|v| matches!(v.trim(), "1" | "true" | "yes" | "on"))
}

/// `ASG_WORKGROUP_SIZE` as a number; unset or blank is `None`, anything else not a `u32` is
/// `Some(0)`, which creation rejects.
pub(crate) fn env_workgroup_size() -> Option<u32> {
    let v = std::env::var("ASG_WORKGROUP_SIZE").ok()?;
    let v = v.trim();
    (!v.is_empty()).then(|| v.parse().unwrap_or(0))
}

/// `staging`, or [`Staging::Always`] when `ASG_FORCE_STAGING=1`.
pub(crate) fn resolve_staging(staging: Staging) -> Staging {
    if env_flag("ASG_FORCE_STAGING") {
        Staging::Always
    } else {
        staging
    }
}

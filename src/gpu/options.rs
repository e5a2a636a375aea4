//! How a [`super::Context`] is made: [`ContextOptions`] for an owned one, [`ImportOptions`] for
//! one on a host engine's device, [`Staging`], the host-access mode of device-local buffers, and
//! [`ContextOptions::with_env`], the environment variables of the `asg` binary and the test
//! suites (the library itself reads no environment).

use std::sync::{Arc, Mutex};
use std::time::Duration;

/// What to install when no Vulkan loader or device is found (Debian / Ubuntu).
pub const INSTALL_HINT: &str =
    "install a Vulkan loader and driver, e.g. `apt-get install mesa-vulkan-drivers libvulkan1` \
     (lavapipe, Mesa's CPU device)";

/// The workgroup size of the element-wise kernels unless [`ContextOptions::workgroup_size`] /
/// [`ImportOptions::workgroup_size`] asks for another (specialization constant 0).
pub const DEFAULT_WORKGROUP_SIZE: u32 = 64;

/// How long a blocking call waits for one submission's fence before it gives up with
/// [`crate::Error::Timeout`], unless [`ContextOptions::fence_timeout`] /
/// [`ImportOptions::fence_timeout`] says otherwise: 10 s, far above any chunk the library
/// submits (at most [`super::MAX_CHUNK_ELEMENTS`] elements, milliseconds on a GPU, well under
/// a second on lavapipe).
pub const DEFAULT_FENCE_TIMEOUT: Duration = Duration::from_secs(10);

/// Whether [`super::Buffer::write`] / [`super::Buffer::read`] (and the blocking bulk calls) may
/// map device-local memory directly, or always copy through staging buffers. Set with
/// [`ContextOptions::staging`] / [`ImportOptions::staging`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Staging {
    /// Map device-local memory where it is host-visible and host-coherent, stage where not.
    #[default]
    Auto,
    /// Always stage, even where the memory could be mapped: exercises (and measures) the
    /// discrete-GPU path on lavapipe.
    Always,
}

/// How an owned [`super::Context`] is created ([`super::Context::with_options`]). Every option
/// the library has is a field here (and, for an imported context, in [`ImportOptions`]); the
/// library reads no environment variable.
///
/// ```
/// use std::time::Duration;
/// use asg::gpu::{ContextOptions, Staging};
///
/// let options = ContextOptions {
///     device: Some("lavapipe".into()),
///     staging: Staging::Always,
///     fence_timeout: Duration::from_secs(2),
///     ..Default::default()
/// };
/// assert_eq!(options.import_options().staging, Staging::Always);
/// assert_eq!(ContextOptions::default().fence_timeout, asg::gpu::DEFAULT_FENCE_TIMEOUT);
/// ```
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ContextOptions {
    /// Enable `VK_LAYER_KHRONOS_validation` (synchronization validation included where the
    /// layer has it) and collect its messages (see [`super::Device::validation_log`]).
    /// Creation fails if the layer is not installed (`apt-get install vulkan-validationlayers`).
    pub validation: bool,
    /// Which device to use: `"lavapipe"` (also `"llvmpipe"` or `"cpu"`) for Mesa's CPU device,
    /// otherwise a case-insensitive substring of the device name. `None`: a discrete GPU is
    /// preferred, then an integrated one, a virtual one, and a CPU device last.
    pub device: Option<String>,
    /// How the blocking calls reach device-local buffers: [`Staging::Auto`] (the default) maps
    /// them where their memory is host-visible and coherent and stages through copies where not;
    /// [`Staging::Always`] stages everywhere, which runs the discrete-GPU path on lavapipe. See
    /// [`super::Buffer`].
    pub staging: Staging,
    /// Workgroup size (invocations, specialization constant 0) of every element-wise kernel;
    /// `None`: [`DEFAULT_WORKGROUP_SIZE`]. Creation fails with [`crate::Error::InvalidInput`]
    /// when it is 0 or above the device's `maxComputeWorkGroupInvocations` /
    /// `maxComputeWorkGroupSize[0]`.
    pub workgroup_size: Option<u32>,
    /// The most bytes of buffers the library keeps allocated at once (`None`: no limit beyond
    /// the device's). A buffer that would pass it fails with [`crate::Error::OutOfMemory`], as
    /// an allocation the device refuses does, and the context stays usable: a way to keep the
    /// library inside a share of a host's memory, and to test the out-of-memory path cheaply.
    pub memory_budget: Option<u64>,
    /// How long a blocking call waits for each submission to finish ([`DEFAULT_FENCE_TIMEOUT`]
    /// by default); past it the call fails with [`crate::Error::Timeout`]. Changeable later
    /// with [`super::Device::set_fence_timeout`]. What the context can do afterwards:
    /// [`crate::Error::Timeout`].
    pub fence_timeout: Duration,
}

impl Default for ContextOptions {
    fn default() -> Self {
        Self {
            validation: false,
            device: None,
            staging: Staging::Auto,
            workgroup_size: None,
            memory_budget: None,
            fence_timeout: DEFAULT_FENCE_TIMEOUT,
        }
    }
}

/// How a [`super::Context`] on a host engine's device is created ([`super::Context::import`]):
/// the options of [`ContextOptions`] that do not create the instance or pick the device, and the
/// host's queue lock.
///
/// ```
/// use std::sync::{Arc, Mutex};
/// use asg::gpu::ImportOptions;
///
/// // The engine submits to the same queue from its own threads: it shares its lock.
/// let queue_lock = Arc::new(Mutex::new(()));
/// let options = ImportOptions {
///     workgroup_size: Some(128),
///     queue_lock: Some(queue_lock.clone()),
///     ..Default::default()
/// };
/// assert_eq!(options.fence_timeout, asg::gpu::DEFAULT_FENCE_TIMEOUT);
/// ```
#[derive(Clone, Debug)]
pub struct ImportOptions {
    /// As [`ContextOptions::staging`].
    pub staging: Staging,
    /// As [`ContextOptions::workgroup_size`].
    pub workgroup_size: Option<u32>,
    /// As [`ContextOptions::memory_budget`].
    pub memory_budget: Option<u64>,
    /// As [`ContextOptions::fence_timeout`].
    pub fence_timeout: Duration,
    /// The host's lock of the queue it lends ([`super::HostDevice::queue`]), where the host
    /// submits to that queue itself while the library's blocking calls run: the library holds
    /// it around each of its `vkQueueSubmit`s (never while it waits for a fence), and the host
    /// holds it around each of its own uses of the queue. `None`: the host promises not to use
    /// the queue during the library's blocking calls (see [`super::Context::import`]).
    pub queue_lock: Option<Arc<Mutex<()>>>,
}

impl Default for ImportOptions {
    fn default() -> Self {
        ContextOptions::default().import_options()
    }
}

impl PartialEq for ImportOptions {
    /// Equal options, the queue lock compared by identity.
    fn eq(&self, other: &Self) -> bool {
        let same_lock = match (&self.queue_lock, &other.queue_lock) {
            (None, None) => true,
            (Some(a), Some(b)) => Arc::ptr_eq(a, b),
            _ => false,
        };
        same_lock
            && self.staging == other.staging
            && self.workgroup_size == other.workgroup_size
            && self.memory_budget == other.memory_budget
            && self.fence_timeout == other.fence_timeout
    }
}

impl ContextOptions {
    /// The options of these that apply to an imported context, with no queue lock.
    pub fn import_options(&self) -> ImportOptions {
        ImportOptions {
            staging: self.staging,
            workgroup_size: self.workgroup_size,
            memory_budget: self.memory_budget,
            fence_timeout: self.fence_timeout,
            queue_lock: None,
        }
    }

    /// These options with the environment of the `asg` binary and the test suites filled in
    /// where an option is still at its default; an option set explicitly is never changed:
    ///
    /// | variable | option | applies when |
    /// |---|---|---|
    /// | `ASG_VALIDATION=1` | [`ContextOptions::validation`] on | it is off |
    /// | `ASG_DEVICE=NAME` | [`ContextOptions::device`] | it is `None` |
    /// | `ASG_FORCE_STAGING=1` | [`ContextOptions::staging`] = [`Staging::Always`] | it is [`Staging::Auto`] |
    /// | `ASG_WORKGROUP_SIZE=N` | [`ContextOptions::workgroup_size`] (not a number: 0, which creation rejects) | it is `None` |
    /// | `ASG_FENCE_TIMEOUT=SECONDS` | [`ContextOptions::fence_timeout`] (a positive number of seconds; anything else is ignored) | it is [`DEFAULT_FENCE_TIMEOUT`] |
    ///
    /// The library never calls this: a program that wants its users to set these variables
    /// calls it (`asg` does, for every context it makes).
    ///
    /// ```
    /// use asg::gpu::ContextOptions;
    /// let explicit = ContextOptions { device: Some("lavapipe".into()), ..Default::default() };
    /// assert_eq!(explicit.clone().with_env().device, explicit.device);
    /// ```
    pub fn with_env(self) -> Self {
        let staging = match self.staging {
            Staging::Auto if env_flag("ASG_FORCE_STAGING") => Staging::Always,
            s => s,
        };
        Self {
            validation: self.validation || env_flag("ASG_VALIDATION"),
            device: self.device.or_else(|| {
                std::env::var("ASG_DEVICE")
                    .ok()
                    .filter(|s| !s.trim().is_empty())
            }),
            staging,
            workgroup_size: self.workgroup_size.or_else(env_workgroup_size),
            fence_timeout: match self.fence_timeout {
                DEFAULT_FENCE_TIMEOUT => {
                    env_seconds("ASG_FENCE_TIMEOUT").unwrap_or(DEFAULT_FENCE_TIMEOUT)
                }
                t => t,
            },
            ..self
        }
    }

    /// The workgroup size to build kernels with (before the device's limits are checked).
    pub(crate) fn workgroup_size_or_default(&self) -> u32 {
        self.workgroup_size.unwrap_or(DEFAULT_WORKGROUP_SIZE)
    }
}

/// Whether the environment variable `name` is set to `1`, `true`, `yes` or `on`.
fn env_flag(name: &str) -> bool {
    std::env::var(name).is_ok_and(|v| matches!(v.trim(), "1" | "true" | "yes" | "on"))
}

/// The environment variable `name` as a positive, finite number of seconds (else `None`).
fn env_seconds(name: &str) -> Option<Duration> {
    let v: f64 = std::env::var(name).ok()?.trim().parse().ok()?;
    (v.is_finite() && v > 0.0)
        .then(|| Duration::try_from_secs_f64(v).ok())
        .flatten()
}

/// `ASG_WORKGROUP_SIZE` as a number; unset or blank is `None`, anything else not a `u32` is
/// `Some(0)`, which creation rejects.
fn env_workgroup_size() -> Option<u32> {
    let v = std::env::var("ASG_WORKGROUP_SIZE").ok()?;
    let v = v.trim();
    (!v.is_empty()).then(|| v.parse().unwrap_or(0))
}

//! Vulkan compute backend (feature `gpu`): knows buffers and kernels, no ASG math.
//!
//! Layers, each file importing only the ones below it:
//!
//! | layer | file | what |
//! |---|---|---|
//! | device | `options.rs`, `validation.rs`, `physical.rs`, `pending.rs`, `usage.rs`, `device.rs` | [`ContextOptions`] and [`ImportOptions`], [`ValidationLog`], [`DeviceInfo`], the work a timed-out call left running, [`Device`]: instance, device, queue, allocator, the one submission path with its fence timeout, the memory budget, [`Usage`] |
//! | memory, kernels, timing | `buffer.rs`, `layout.rs`, `kernel.rs`, `timing.rs` | [`Buffer`], [`BufferRange`], the std430 twins ([`GpuAsg`], …) and [`Source`], [`Kernel`] and [`Bindings`], [`Timed`] |
//! | context | `context.rs` | [`Context`]: a [`Device`] plus its kernels |
//! | dispatch | `run.rs` | the one chunked dispatch every blocking call runs on |
//! | operators | `op.rs`, `ops.rs`, `eval_dirs.rs`, `light_loop.rs` | [`Op`] and its generic forms; the operators; eval over directions; the shading's light loop |
//!
//! Unit tests only: `parity.rs` runs the scalar special functions of the GLSL library on the
//! device for their parity tests; `faults.rs` fails every creation of a call in turn.
//!
//! `impl Context` blocks, one per concern, in the file that owns it: `context.rs` (creation,
//! [`Context::kernel`], [`Context::bind`]), `op.rs` (the generic forms [`Context::run`],
//! [`Context::run_timed`], [`Context::bindings`], [`Context::record`]), `ops.rs` (one blocking
//! shorthand per operator: [`Context::eval`], [`Context::integral`], …), `eval_dirs.rs`
//! ([`Context::eval_directions`] and its timed form), `light_loop.rs`
//! ([`Context::inner_asg_rgb_sgs`] and its timed form).
//! Everything about the device itself is `impl Device` in `device.rs`, reached from a context
//! through [`Context::device`].
//!
//! - [`Context`]: owned ([`Context::new`], feature `loader`) or imported from a host engine
//!   ([`Context::import`]); picks a real GPU, or lavapipe ([`ContextOptions::device`]); optional
//!   validation with the messages collected ([`ValidationLog`]) and logged through the `log`
//!   crate; an optional memory budget ([`ContextOptions::memory_budget`]); a fence timeout
//!   ([`ContextOptions::fence_timeout`]). Every option is a field of [`ContextOptions`] /
//!   [`ImportOptions`]: the library reads no environment variable
//!   ([`ContextOptions::with_env`] is the `asg` binary's and the tests').
//! - [`Buffer`]: typed buffers on gpu-allocator, device-local for the kernels, reached by direct
//!   mapping where that memory is host-visible and by staging copies where not
//!   ([`Staging`]); [`BufferRange`]: what kernels bind.
//! - [`Kernel`]: compute pipelines from the SPIR-V that `build.rs` compiles from `glsl/*.comp`,
//!   created lazily with specialization constants (0 = workgroup size).
//! - [`layout`]: the `#[repr(C)]` twins of the kernels' std430 structs.
//! - [`ops`]: the bulk operators, each an [`Op`] with the blocking, timed, bindings and record
//!   forms derived by one generic path ([`op`]); [`Context::eval_directions`] (few lobes × many
//!   directions) and the shading kernel ([`crate::render::raytrace`]) run on the same chunked
//!   dispatch.

pub mod buffer;
mod context;
mod device;
mod eval_dirs;
#[cfg(all(test, feature = "loader"))]
mod faults;
mod kernel;
pub mod layout;
mod light_loop;
pub mod op;
pub mod ops;
mod options;
#[cfg(all(test, feature = "loader"))]
mod parity;
mod pending;
mod physical;
pub(crate) mod run;
pub mod shaders;
mod timing;
mod usage;
mod validation;

pub use ash;
pub use buffer::{Buffer, BufferRange, MemoryUse};
pub use context::Context;
pub use device::{Device, HostDevice};
#[cfg(feature = "render")]
pub(crate) use kernel::{compute_pipeline, pipeline_layout};
pub use kernel::{Bindings, Kernel, KernelSpec, TEXEL_FORMAT};
pub use layout::{DispatchRange, GpuAsg, GpuDir, GpuNdf, GpuSg, Source};
pub use op::{Op, OpBindings};
pub use options::{
    ContextOptions, ImportOptions, Staging, DEFAULT_FENCE_TIMEOUT, DEFAULT_WORKGROUP_SIZE,
    INSTALL_HINT,
};
pub use physical::DeviceInfo;
pub use run::MAX_CHUNK_ELEMENTS;
pub use timing::Timed;
#[cfg(feature = "render")]
pub(crate) use usage::Kind;
pub use usage::Usage;
pub use validation::{ValidationLog, ValidationSetup, VALIDATION_LAYER};

#[cfg(all(test, feature = "loader"))]
pub(crate) use context::{assert_validation_clean, test_context};

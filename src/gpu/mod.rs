//! Vulkan compute backend (feature `gpu`): knows buffers and kernels, no ASG math.
//!
//! - [`Context`]: owned ([`Context::new`], feature `loader`) or imported from a host engine
//!   ([`Context::import`]); picks a real GPU, or lavapipe (`ASG_DEVICE=lavapipe`); optional
//!   validation with the messages collected ([`ValidationLog`], `ASG_VALIDATION=1`).
//! - [`Buffer`]: typed buffers on gpu-allocator, device-local for the kernels, reached by direct
//!   mapping where that memory is host-visible and by staging copies where not ([`Staging`],
//!   `ASG_FORCE_STAGING=1`); [`BufferRange`]: what kernels bind.
//! - [`Kernel`]: compute pipelines from the SPIR-V that `build.rs` compiles from `glsl/*.comp`,
//!   created lazily with specialization constants (0 = workgroup size).
//! - [`layout`]: the `#[repr(C)]` twins of the kernels' std430 structs.
//! - Bulk operations, each as a blocking call and a `record_*` form:
//!   [`Context::eval_asg`] / [`Context::record_eval`], [`Context::eval_directions`] (few lobes ×
//!   many directions, structure-of-arrays directions), and in [`ops`] [`Context::integral`],
//!   [`Context::product`], [`Context::convolve`], [`Context::inner_asg_sg`],
//!   [`Context::inner_asg_asg`], [`Context::warp`], [`Context::ndf`] with their `record_*`
//!   forms; all share one generic chunked element-wise dispatch.

pub mod buffer;
pub mod context;
mod elementwise;
pub mod eval;
pub mod eval_dirs;
pub mod kernel;
pub mod layout;
pub mod ops;
pub mod parity;
pub mod shaders;

pub use ash;
pub use buffer::{Buffer, BufferRange, MemoryUse, Staging};
pub use context::{Context, ContextOptions, DeviceInfo, HostDevice, ValidationLog, INSTALL_HINT};
pub use eval::{Timed, EVAL_KERNEL};
pub use eval_dirs::EVAL_DIRS_KERNEL;
pub use kernel::{Bindings, Kernel, KernelSpec, DEFAULT_WORKGROUP_SIZE};
pub use layout::{GpuAsg, GpuDir, GpuNdf, GpuSg, Range};
pub use ops::{
    integral_constant, ndf_constant, product_constant, warp_constant, NdfKind, CONVOLVE_KERNEL,
    INNER_ASG_KERNEL, INNER_SG_KERNEL, INTEGRAL_KERNEL, NDF_KERNEL, PRODUCT_KERNEL, WARP_KERNEL,
};
pub use parity::ScalarFn;

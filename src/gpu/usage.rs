//! What a device holds: [`Usage`] (the allocator's report and the library's live Vulkan
//! objects, [`super::Device::usage`] and [`super::Context::usage`]) and the counters behind it.

use std::sync::atomic::AtomicUsize;

/// Live library objects of a device, by kind.
#[derive(Default)]
pub(crate) struct LiveCounts {
    pub buffers: AtomicUsize,
    pub descriptor_pools: AtomicUsize,
    pub buffer_views: AtomicUsize,
    pub query_pools: AtomicUsize,
    pub set_layouts: AtomicUsize,
    pub pipeline_layouts: AtomicUsize,
    pub pipelines: AtomicUsize,
}

/// What a device holds right now ([`super::Device::usage`]; [`super::Context::usage`] adds the
/// kernels' layouts and pipelines): the allocator's report and the library's live Vulkan
/// objects. Between blocking calls every count but the allocator's memory blocks (kept for
/// reuse), the kernels' and the live passes' objects is 0 — whatever a call creates it
/// destroys, on success and on error alike. A G-buffer pass
/// (`render::gbuffer::GbufferPass`) holds, while it lives, 3 buffers (its tables), 1
/// descriptor pool, 1 descriptor set layout, 1 pipeline layout and 1 pipeline.
///
/// ```no_run
/// let ctx = asg::gpu::Context::new()?;
/// let before = ctx.usage();
/// let z = asg::Vec3::new(0.0, 0.0, 1.0);
/// let lobe = asg::Asg::new(asg::Frame::from_axis(z)?, 4.0, 2.0, 1.0)?;
/// ctx.integral(&[lobe; 100], asg::math::integral::IntegralMethod::Exact)?;
/// let after = ctx.usage();
/// assert_eq!((after.allocations, after.allocated_bytes), (0, 0));
/// assert_eq!(after.descriptor_pools, before.descriptor_pools);
/// # Ok::<(), asg::Error>(())
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Usage {
    /// Live allocations of the allocator (one per library buffer).
    pub allocations: usize,
    /// Bytes those allocations hold.
    pub allocated_bytes: u64,
    /// Memory blocks the allocator holds (`vkAllocateMemory`s, kept for reuse).
    pub memory_blocks: usize,
    /// Bytes of those blocks.
    pub block_bytes: u64,
    /// Live library buffers ([`super::Buffer`]).
    pub buffers: usize,
    /// Live descriptor pools (one per [`super::Bindings`] and per G-buffer pass).
    pub descriptor_pools: usize,
    /// Live buffer views (texel bindings of [`super::Bindings`]).
    pub buffer_views: usize,
    /// Live timestamp query pools.
    pub query_pools: usize,
    /// Live descriptor set layouts: one per kernel built ([`super::Context::usage`] only) and
    /// per G-buffer pass.
    pub descriptor_set_layouts: usize,
    /// Live pipeline layouts: one per kernel built ([`super::Context::usage`] only) and per
    /// G-buffer pass.
    pub pipeline_layouts: usize,
    /// Live compute pipelines: the kernels built ([`super::Context::usage`] only) and the
    /// G-buffer passes' (one each).
    pub pipelines: usize,
    /// Submissions still running after their call timed out ([`crate::Error::Timeout`]).
    pub pending_submissions: usize,
}

/// Kinds of library object counted by [`Usage`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kind {
    Buffer,
    DescriptorPool,
    BufferView,
    QueryPool,
    /// The G-buffer pass's objects (feature `render`).
    #[cfg_attr(not(feature = "render"), allow(dead_code))]
    SetLayout,
    #[cfg_attr(not(feature = "render"), allow(dead_code))]
    PipelineLayout,
    #[cfg_attr(not(feature = "render"), allow(dead_code))]
    Pipeline,
}

//! Work that outlived its call: a submission whose fence wait timed out
//! ([`crate::Error::Timeout`]) may still run on the device and use the buffers, descriptor sets,
//! buffer views and query pools of the call that gave up on it. Those objects are not destroyed
//! when the call unwinds: [`Pending`] keeps them, and the submission's fence and command
//! buffer, until the fence signals ([`super::Device`] checks at the start of every submission
//! and when it is dropped). Knows Vulkan handles only.

use ash::vk;
use gpu_allocator::vulkan::Allocation;

/// A library object whose owner dropped it; destroyed now, or once no submission is pending.
pub(crate) enum Retired {
    /// A buffer, its memory and the bytes it holds of the memory budget.
    Buffer {
        raw: vk::Buffer,
        allocation: Option<Allocation>,
        reserved: u64,
    },
    /// A descriptor pool (and the sets allocated from it).
    DescriptorPool(vk::DescriptorPool),
    /// A buffer view.
    BufferView(vk::BufferView),
    /// A timestamp query pool.
    QueryPool(vk::QueryPool),
}

/// A submission the host stopped waiting for: its fence, its command buffer, and what it runs
/// (for the error of a later call that finds it still running).
pub(crate) struct Submission {
    pub fence: vk::Fence,
    pub cmd: vk::CommandBuffer,
    pub what: String,
}

/// The submissions still running after their call timed out, and every object dropped since
/// the first of them.
#[derive(Default)]
pub(crate) struct Pending {
    pub submissions: Vec<Submission>,
    pub retired: Vec<Retired>,
}

impl Pending {
    /// What the pending submissions run, for an error message.
    pub(crate) fn what(&self) -> String {
        let list: Vec<&str> = self.submissions.iter().map(|s| s.what.as_str()).collect();
        list.join("; ")
    }
}

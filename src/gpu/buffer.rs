//! Typed device buffers on gpu-allocator, and [`BufferRange`], the (buffer, offset, size) triple
//! that kernels bind — the host engine's own buffers as well as ours.
//!
//! # Which path the host's reads and writes take
//!
//! The buffers kernels read and write ([`Buffer::storage`], [`MemoryUse::DeviceOnly`]) live in
//! device-local memory. [`Buffer::write`] and [`Buffer::read`] reach them one of two ways, chosen
//! per buffer by the memory type the allocator actually gave it ([`Buffer::memory_properties`]):
//!
//! - **Direct mapping**, where that memory is also `HOST_VISIBLE | HOST_COHERENT`: lavapipe
//!   (whose only memory type is device-local, host-visible, coherent and cached), unified-memory
//!   GPUs, discrete GPUs with resizable BAR. A write or read is one `memcpy` through the
//!   persistent mapping; no command is recorded. Costs: on lavapipe and UMA nothing beyond the
//!   copy; through a BAR, host reads are uncached and slow (writes are fine).
//! - **Staging**, where it is not (most discrete GPUs), or when the context forces it
//!   ([`Staging::Always`]): a write fills a host-visible
//!   [`MemoryUse::Upload`] buffer and records `vkCmdCopyBuffer` into the device-local one, a
//!   read copies into a [`MemoryUse::Readback`] buffer and maps that. Costs: one extra copy each
//!   way on the device (PCIe bandwidth on a discrete GPU), the staging buffer's memory, and for
//!   the stand-alone [`Buffer::write`] / [`Buffer::read`] one allocation, one submission and one
//!   fence wait per call. The blocking bulk calls avoid the last part: they keep their staging
//!   buffers for the whole batch and record upload copies, dispatch and readback copy into one
//!   command buffer per chunk.
//!
//! The barriers of the staging path (global `VkMemoryBarrier`s):
//! `TRANSFER_WRITE → SHADER_READ` between the upload copy and the dispatch, `SHADER_WRITE →
//! TRANSFER_READ` between the dispatch and the readback copy, and `TRANSFER_WRITE → HOST_READ`
//! before the host maps the readback buffer. The direct path needs only `SHADER_WRITE →
//! HOST_READ` after the dispatch (host writes before `vkQueueSubmit` are visible to it).
//!
//! [`MemoryUse::Upload`] and [`MemoryUse::Readback`] buffers are host memory by role (always
//! host-visible and coherent): they are always mapped directly; they are what staging goes
//! through, and what a host may bind itself for the `record_*` forms.

use std::marker::PhantomData;

use ash::vk;
use ash::vk::{AccessFlags as Flags, PipelineStageFlags as Stage};
use bytemuck::Pod;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;

use super::device::Device;
use super::options::Staging;
use super::pending::Retired;
use super::usage::Kind;
use crate::error::{Error, Result};

/// Where a buffer's memory lives, by how it is used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MemoryUse {
    /// Written by the host, read by the device (host-visible and coherent, device-local where
    /// possible): kernel inputs a host binds itself, and upload staging buffers.
    Upload,
    /// Written by the device, read back by the host (host-visible and coherent, cached where
    /// possible): kernel outputs a host binds itself, and readback staging buffers.
    Readback,
    /// Device-local memory, what the blocking calls' kernels read and write (fastest on discrete
    /// GPUs). The host reaches it by mapping where it is host-visible, by staging otherwise (see
    /// the module docs).
    DeviceOnly,
}

impl MemoryUse {
    fn location(self) -> MemoryLocation {
        match self {
            MemoryUse::Upload => MemoryLocation::CpuToGpu,
            MemoryUse::Readback => MemoryLocation::GpuToCpu,
            MemoryUse::DeviceOnly => MemoryLocation::GpuOnly,
        }
    }
}

/// A pipeline stage and the memory accesses made there: one side of a [`memory_barrier`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Access {
    stage: vk::PipelineStageFlags,
    access: vk::AccessFlags,
}

impl Access {
    const fn new(stage: vk::PipelineStageFlags, access: vk::AccessFlags) -> Self {
        Self { stage, access }
    }
}

/// Kernel reads of storage buffers.
pub(crate) const SHADER_READ: Access = Access::new(Stage::COMPUTE_SHADER, Flags::SHADER_READ);
/// Kernel writes of storage buffers.
pub(crate) const SHADER_WRITE: Access = Access::new(Stage::COMPUTE_SHADER, Flags::SHADER_WRITE);
/// The source side of `vkCmdCopyBuffer`.
pub(crate) const TRANSFER_READ: Access = Access::new(Stage::TRANSFER, Flags::TRANSFER_READ);
/// The destination side of `vkCmdCopyBuffer`.
pub(crate) const TRANSFER_WRITE: Access = Access::new(Stage::TRANSFER, Flags::TRANSFER_WRITE);
/// Host reads through a mapping (after the fence wait).
pub(crate) const HOST_READ: Access = Access::new(Stage::HOST, Flags::HOST_READ);
/// Any earlier device write of a buffer (kernel or copy): what a stand-alone copy waits for.
const DEVICE_WRITES: Access = Access {
    stage: vk::PipelineStageFlags::from_raw(
        vk::PipelineStageFlags::COMPUTE_SHADER.as_raw() | vk::PipelineStageFlags::TRANSFER.as_raw(),
    ),
    access: vk::AccessFlags::from_raw(
        vk::AccessFlags::SHADER_WRITE.as_raw() | vk::AccessFlags::TRANSFER_WRITE.as_raw(),
    ),
};
/// Any later device access of a buffer (kernel or copy): what a stand-alone upload is made
/// visible to.
const DEVICE_ACCESSES: Access = Access {
    stage: vk::PipelineStageFlags::from_raw(
        vk::PipelineStageFlags::COMPUTE_SHADER.as_raw() | vk::PipelineStageFlags::TRANSFER.as_raw(),
    ),
    access: vk::AccessFlags::from_raw(
        vk::AccessFlags::SHADER_READ.as_raw()
            | vk::AccessFlags::SHADER_WRITE.as_raw()
            | vk::AccessFlags::TRANSFER_READ.as_raw()
            | vk::AccessFlags::TRANSFER_WRITE.as_raw(),
    ),
};

/// Records a global memory barrier: the `src` accesses of earlier commands happen before, and
/// are visible to, the `dst` accesses of later ones (in submission order, across submissions).
pub(crate) fn memory_barrier(dev: &Device, cmd: vk::CommandBuffer, src: Access, dst: Access) {
    let barrier = [vk::MemoryBarrier::default()
        .src_access_mask(src.access)
        .dst_access_mask(dst.access)];
    // SAFETY: callers pass a command buffer of this device in the recording state (all of them
    // record inside `Device::submit_and_wait`).
    unsafe {
        dev.raw().cmd_pipeline_barrier(
            cmd,
            src.stage,
            dst.stage,
            vk::DependencyFlags::empty(),
            &barrier,
            &[],
            &[],
        );
    }
}

/// A byte range of a `VkBuffer`, as bound to one storage-buffer (or uniform texel buffer) slot
/// of a kernel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BufferRange {
    /// The buffer (created with `STORAGE_BUFFER` usage, and `UNIFORM_TEXEL_BUFFER` for a texel
    /// slot).
    pub buffer: vk::Buffer,
    /// Start, in bytes (a multiple of `minStorageBufferOffsetAlignment`, of
    /// `minTexelBufferOffsetAlignment` for a texel slot).
    pub offset: vk::DeviceSize,
    /// Length, in bytes (at most `maxStorageBufferRange`; whole texels, at most
    /// `maxTexelBufferElements` of them, for a texel slot).
    pub size: vk::DeviceSize,
}

/// A buffer of `len` elements of `T`, created and freed by the library; it borrows the device
/// (a [`super::Context`] or its [`Device`]) so it cannot outlive it.
pub struct Buffer<'a, T: Pod> {
    ctx: &'a Device,
    raw: vk::Buffer,
    /// Bytes accounted against the device's memory budget.
    reserved: u64,
    allocation: Option<Allocation>,
    memory: MemoryUse,
    len: usize,
    _elements: PhantomData<T>,
}

impl<'a, T: Pod> Buffer<'a, T> {
    /// A buffer of `len` elements (`len > 0`) for `usage`, in memory for `memory`. `name` shows up
    /// in allocator reports. The staging path copies from and into [`MemoryUse::DeviceOnly`]
    /// buffers, so give those `TRANSFER_SRC | TRANSFER_DST` usage (as [`Buffer::storage`] does)
    /// to use [`Buffer::write`] / [`Buffer::read`] on them.
    pub fn new<D: AsRef<Device> + ?Sized>(
        ctx: &'a D,
        len: usize,
        usage: vk::BufferUsageFlags,
        memory: MemoryUse,
        name: &str,
    ) -> Result<Self> {
        let ctx: &'a Device = ctx.as_ref();
        let size = (len as u64)
            .checked_mul(core::mem::size_of::<T>() as u64)
            .filter(|&s| s > 0)
            .ok_or_else(|| {
                Error::Batch(format!("buffer {name}: {len} elements is not a valid size"))
            })?;
        ctx.fault(&format!("buffer {name}"))?;
        let device = ctx.raw();
        let info = vk::BufferCreateInfo::default()
            .size(size)
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: valid device and create info; the buffer is destroyed in Drop or below.
        let raw =
            unsafe { device.create_buffer(&info, None) }.map_err(|r| {
                match Error::from_vk("vkCreateBuffer", r) {
                    Error::OutOfMemory(why) => {
                        Error::OutOfMemory(format!("buffer {name} ({size} bytes): {why}"))
                    }
                    other => other,
                }
            })?;
        // SAFETY: `raw` was just created on this device.
        let requirements = unsafe { device.get_buffer_memory_requirements(raw) };
        if let Err(e) = ctx.reserve(requirements.size, name) {
            // SAFETY: unbound, unused buffer created above.
            unsafe { device.destroy_buffer(raw, None) };
            return Err(e);
        }
        let allocation = ctx
            .allocator()
            .allocate(&AllocationCreateDesc {
                name,
                requirements,
                location: memory.location(),
                linear: true,
                allocation_scheme: AllocationScheme::GpuAllocatorManaged,
            })
            .map_err(|e| allocation_error(name, size, e));
        let allocation = match allocation {
            Ok(a) => a,
            Err(e) => {
                ctx.release(requirements.size);
                // SAFETY: unbound, unused buffer created above.
                unsafe { device.destroy_buffer(raw, None) };
                return Err(e);
            }
        };
        let bound =
            // SAFETY: the allocation satisfies `requirements` and is not bound to anything else.
            unsafe { device.bind_buffer_memory(raw, allocation.memory(), allocation.offset()) };
        if let Err(r) = bound {
            // SAFETY: unused buffer; the allocation is returned to the allocator.
            unsafe { device.destroy_buffer(raw, None) };
            let _ = ctx.allocator().free(allocation);
            ctx.release(requirements.size);
            return Err(Error::from_vk("vkBindBufferMemory", r));
        }
        ctx.count_live(Kind::Buffer);
        Ok(Self {
            ctx,
            raw,
            reserved: requirements.size,
            allocation: Some(allocation),
            memory,
            len,
            _elements: PhantomData,
        })
    }

    /// A storage buffer in device-local memory ([`MemoryUse::DeviceOnly`]), what the blocking
    /// calls' kernels read and write (also usable as a uniform texel buffer, for kernels that
    /// read a binding through `texelFetch`: [`super::KernelSpec::texels`]).
    /// [`Buffer::write`] / [`Buffer::read`] map it directly or stage, as the module docs say
    /// ([`Buffer::is_staged`] tells which).
    pub fn storage<D: AsRef<Device> + ?Sized>(ctx: &'a D, len: usize, name: &str) -> Result<Self> {
        Self::new(
            ctx,
            len,
            vk::BufferUsageFlags::STORAGE_BUFFER
                | vk::BufferUsageFlags::UNIFORM_TEXEL_BUFFER
                | vk::BufferUsageFlags::TRANSFER_SRC
                | vk::BufferUsageFlags::TRANSFER_DST,
            MemoryUse::DeviceOnly,
            name,
        )
    }

    /// A storage buffer in host-visible memory ([`MemoryUse::Upload`]), for kernel inputs written
    /// by the host (also usable as a uniform texel buffer: [`super::KernelSpec::texels`]); also
    /// the source of upload copies.
    pub fn upload<D: AsRef<Device> + ?Sized>(ctx: &'a D, len: usize, name: &str) -> Result<Self> {
        Self::new(
            ctx,
            len,
            vk::BufferUsageFlags::STORAGE_BUFFER
                | vk::BufferUsageFlags::UNIFORM_TEXEL_BUFFER
                | vk::BufferUsageFlags::TRANSFER_SRC,
            MemoryUse::Upload,
            name,
        )
    }

    /// A storage buffer in host-visible memory ([`MemoryUse::Readback`]), for kernel outputs read
    /// back by the host; also the destination of readback copies.
    pub fn readback<D: AsRef<Device> + ?Sized>(ctx: &'a D, len: usize, name: &str) -> Result<Self> {
        Self::new(
            ctx,
            len,
            vk::BufferUsageFlags::STORAGE_BUFFER | vk::BufferUsageFlags::TRANSFER_DST,
            MemoryUse::Readback,
            name,
        )
    }

    /// The `VkBuffer`.
    pub fn raw(&self) -> vk::Buffer {
        self.raw
    }
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.len
    }
    /// True for a buffer of no elements (never: [`Buffer::new`] rejects those).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// Size in bytes.
    pub fn size_bytes(&self) -> vk::DeviceSize {
        (self.len * core::mem::size_of::<T>()) as vk::DeviceSize
    }
    /// The whole buffer as a [`BufferRange`].
    pub fn range(&self) -> BufferRange {
        BufferRange {
            buffer: self.raw,
            offset: 0,
            size: self.size_bytes(),
        }
    }
    /// What the buffer was created for.
    pub fn memory_use(&self) -> MemoryUse {
        self.memory
    }
    /// The property flags of the memory type the allocator chose (lavapipe: `DEVICE_LOCAL |
    /// HOST_VISIBLE | HOST_COHERENT | HOST_CACHED` for every buffer).
    pub fn memory_properties(&self) -> vk::MemoryPropertyFlags {
        self.allocation
            .as_ref()
            .map_or(vk::MemoryPropertyFlags::empty(), |a| a.memory_properties())
    }
    /// True when the memory is mapped into the host's address space (host-visible).
    pub fn is_mapped(&self) -> bool {
        self.allocation
            .as_ref()
            .is_some_and(|a| a.mapped_ptr().is_some())
    }
    /// True when [`Buffer::write`] / [`Buffer::read`] go through staging copies: a
    /// [`MemoryUse::DeviceOnly`] buffer whose memory is not both host-visible and host-coherent,
    /// or any `DeviceOnly` buffer of a context with [`Staging::Always`]. False for `Upload` and
    /// `Readback` buffers (always mapped).
    pub fn is_staged(&self) -> bool {
        let coherent = self.memory_properties().contains(
            vk::MemoryPropertyFlags::HOST_VISIBLE | vk::MemoryPropertyFlags::HOST_COHERENT,
        );
        self.memory == MemoryUse::DeviceOnly
            && (self.ctx.staging() == Staging::Always || !coherent || !self.is_mapped())
    }

    fn mapped(&self) -> Result<&[T]> {
        let bytes = self
            .allocation
            .as_ref()
            .and_then(|a| a.mapped_slice())
            .ok_or_else(|| Error::Memory("buffer is not host-visible".into()))?;
        bytemuck::try_cast_slice(&bytes[..self.len * core::mem::size_of::<T>()])
            .map_err(|e| Error::Memory(format!("mapped buffer: {e}")))
    }

    fn mapped_mut(&mut self) -> Result<&mut [T]> {
        let n = self.len * core::mem::size_of::<T>();
        let bytes = self
            .allocation
            .as_mut()
            .and_then(|a| a.mapped_slice_mut())
            .ok_or_else(|| Error::Memory("buffer is not host-visible".into()))?;
        bytemuck::try_cast_slice_mut(&mut bytes[..n])
            .map_err(|e| Error::Memory(format!("mapped buffer: {e}")))
    }

    /// The end of elements `[first, first + count)`, if within the buffer.
    fn span(&self, what: &str, first: usize, count: usize) -> Result<usize> {
        first
            .checked_add(count)
            .filter(|&e| e <= self.len)
            .ok_or_else(|| {
                Error::Batch(format!(
                    "{what} of {count} at {first} exceeds buffer length {}",
                    self.len
                ))
            })
    }

    /// Copies `data` into elements `[first, first + data.len())`.
    ///
    /// - Mapped directly (not [`Buffer::is_staged`]): a `memcpy` into the coherent mapping; the
    ///   device sees it once a later `vkQueueSubmit` happens, and no GPU work may be using the
    ///   range meanwhile.
    /// - Staged: fills a new [`MemoryUse::Upload`] buffer and submits a copy into this one,
    ///   between barriers that order it after earlier kernel and copy accesses and make it
    ///   visible to later ones (`TRANSFER_WRITE → SHADER_READ | SHADER_WRITE | TRANSFER_*`);
    ///   blocks until the copy is done.
    pub fn write(&mut self, first: usize, data: &[T]) -> Result<()> {
        let end = self.span("write", first, data.len())?;
        if data.is_empty() {
            return Ok(());
        }
        if !self.is_staged() {
            self.mapped_mut()?[first..end].copy_from_slice(data);
            return Ok(());
        }
        let ctx = self.ctx;
        let mut stage = Buffer::<T>::upload(ctx, data.len(), "staging upload")?;
        stage.write(0, data)?;
        let what = || {
            format!(
                "the upload of {} elements to buffer {:?}",
                data.len(),
                self.raw
            )
        };
        ctx.submit_and_wait(&what, |cmd| {
            memory_barrier(ctx, cmd, DEVICE_WRITES, TRANSFER_WRITE);
            // SAFETY: `cmd` is recording; both buffers outlive the wait in `submit_and_wait`.
            unsafe { stage.record_copy(cmd, 0, self, first, data.len()) }?;
            memory_barrier(ctx, cmd, TRANSFER_WRITE, DEVICE_ACCESSES);
            Ok(())
        })
    }

    /// Reads elements `[first, first + count)`.
    ///
    /// - Mapped directly: the device's writes must have been made visible to the host first
    ///   (a `HOST_READ` barrier, then a fence wait).
    /// - Staged: submits a copy into a new [`MemoryUse::Readback`] buffer (after a barrier on
    ///   earlier kernel and copy writes, `→ TRANSFER_READ`; then `TRANSFER_WRITE → HOST_READ`),
    ///   waits for it and reads that; earlier device work must have been submitted first.
    pub fn read(&self, first: usize, count: usize) -> Result<Vec<T>> {
        let end = self.span("read", first, count)?;
        if count == 0 {
            return Ok(Vec::new());
        }
        if !self.is_staged() {
            return Ok(self.mapped()?[first..end].to_vec());
        }
        let ctx = self.ctx;
        let stage = Buffer::<T>::readback(ctx, count, "staging readback")?;
        let what = || format!("the readback of {count} elements of buffer {:?}", self.raw);
        ctx.submit_and_wait(&what, |cmd| {
            memory_barrier(ctx, cmd, DEVICE_WRITES, TRANSFER_READ);
            // SAFETY: `cmd` is recording; both buffers outlive the wait in `submit_and_wait`.
            unsafe { self.record_copy(cmd, first, &stage, 0, count) }?;
            memory_barrier(ctx, cmd, TRANSFER_WRITE, HOST_READ);
            Ok(())
        })?;
        stage.read(0, count)
    }

    /// Records `vkCmdCopyBuffer` of elements `[first, first + count)` of `self` to elements
    /// `[dst_first, dst_first + count)` of `dst`. Records no barrier: the caller orders it
    /// (`TRANSFER_READ` of `self`, `TRANSFER_WRITE` of `dst`).
    ///
    /// # Safety
    /// `cmd` must be recording, on this context's device; both buffers must outlive its
    /// execution.
    pub(crate) unsafe fn record_copy(
        &self,
        cmd: vk::CommandBuffer,
        first: usize,
        dst: &Buffer<'_, T>,
        dst_first: usize,
        count: usize,
    ) -> Result<()> {
        if count == 0 {
            return Err(Error::Batch("copy of 0 elements".into()));
        }
        self.span("copy", first, count)?;
        dst.span("copy", dst_first, count)?;
        let size = core::mem::size_of::<T>() as vk::DeviceSize;
        let region = [vk::BufferCopy {
            src_offset: first as vk::DeviceSize * size,
            dst_offset: dst_first as vk::DeviceSize * size,
            size: count as vk::DeviceSize * size,
        }];
        // SAFETY: per the caller contract; the region lies within both buffers (checked above).
        unsafe {
            self.ctx
                .raw()
                .cmd_copy_buffer(cmd, self.raw, dst.raw, &region)
        };
        Ok(())
    }
}

impl<T: Pod> Drop for Buffer<'_, T> {
    fn drop(&mut self) {
        // The caller must not drop it while its own GPU work using it is pending (the blocking
        // calls wait before returning); work a timed-out call left running keeps it alive.
        self.ctx.retire(Retired::Buffer {
            raw: self.raw,
            allocation: self.allocation.take(),
            reserved: self.reserved,
        });
    }
}

/// The error of a failed allocation: the allocator's out-of-memory is [`Error::OutOfMemory`],
/// with what to do; anything else [`Error::Memory`].
fn allocation_error(name: &str, size: u64, e: gpu_allocator::AllocationError) -> Error {
    match e {
        gpu_allocator::AllocationError::OutOfMemory => Error::OutOfMemory(format!(
            "buffer {name} ({size} bytes): the device has no memory block left for it; use \
             smaller batches or images, or free buffers (the context stays usable)"
        )),
        other => Error::Memory(format!("buffer {name} ({size} bytes): {other}")),
    }
}

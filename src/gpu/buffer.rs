//! Typed device buffers on gpu-allocator, and [`BufferRange`], the (buffer, offset, size) triple
//! that kernels bind — the host engine's own buffers as well as ours.
//!
//! Today every buffer is host-visible (lavapipe's only memory is device-local *and*
//! host-visible, and `Upload`/`Readback` memory exists on every device); a staging path for
//! [`MemoryUse::DeviceOnly`] buffers will copy through `Upload`/`Readback` buffers.

use std::marker::PhantomData;

use ash::vk;
use bytemuck::Pod;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;

use super::context::{vk_error, Context};
use crate::error::{Error, Result};

/// Where a buffer's memory lives, by how it is used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MemoryUse {
    /// Written by the host, read by kernels (host-visible, device-local where possible).
    Upload,
    /// Written by kernels, read back by the host (host-visible, cached where possible).
    Readback,
    /// Only touched by the device (fastest on discrete GPUs; may not be host-visible).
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

/// A byte range of a `VkBuffer`, as bound to one storage-buffer slot of a kernel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BufferRange {
    /// The buffer (created with `STORAGE_BUFFER` usage).
    pub buffer: vk::Buffer,
    /// Start, in bytes (a multiple of `minStorageBufferOffsetAlignment`).
    pub offset: vk::DeviceSize,
    /// Length, in bytes (at most `maxStorageBufferRange`).
    pub size: vk::DeviceSize,
}

/// A buffer of `len` elements of `T`, created and freed by the library; it borrows the
/// [`Context`] so it cannot outlive it.
pub struct Buffer<'a, T: Pod> {
    ctx: &'a Context,
    raw: vk::Buffer,
    allocation: Option<Allocation>,
    len: usize,
    _elements: PhantomData<T>,
}

impl<'a, T: Pod> Buffer<'a, T> {
    /// A buffer of `len` elements (`len > 0`) for `usage`, in memory for `memory`. `name` shows up
    /// in allocator reports.
    pub fn new(
        ctx: &'a Context,
        len: usize,
        usage: vk::BufferUsageFlags,
        memory: MemoryUse,
        name: &str,
    ) -> Result<Self> {
        let size = (len as u64)
            .checked_mul(core::mem::size_of::<T>() as u64)
            .filter(|&s| s > 0)
            .ok_or_else(|| {
                Error::Batch(format!("buffer {name}: {len} elements is not a valid size"))
            })?;
        let device = ctx.device();
        let info = vk::BufferCreateInfo::default()
            .size(size)
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: valid device and create info; the buffer is destroyed in Drop or below.
        let raw =
            unsafe { device.create_buffer(&info, None) }.map_err(vk_error("vkCreateBuffer"))?;
        // SAFETY: `raw` was just created on this device.
        let requirements = unsafe { device.get_buffer_memory_requirements(raw) };
        let allocation = ctx
            .allocator()
            .allocate(&AllocationCreateDesc {
                name,
                requirements,
                location: memory.location(),
                linear: true,
                allocation_scheme: AllocationScheme::GpuAllocatorManaged,
            })
            .map_err(|e| Error::Memory(format!("buffer {name} ({size} bytes): {e}")));
        let allocation = match allocation {
            Ok(a) => a,
            Err(e) => {
                // SAFETY: unbound, unused buffer created above.
                unsafe { device.destroy_buffer(raw, None) };
                return Err(e);
            }
        };
        // SAFETY: the allocation satisfies `requirements` and is not bound to anything else.
        if let Err(r) =
            unsafe { device.bind_buffer_memory(raw, allocation.memory(), allocation.offset()) }
        {
            // SAFETY: unused buffer; the allocation is returned to the allocator.
            unsafe { device.destroy_buffer(raw, None) };
            let _ = ctx.allocator().free(allocation);
            return Err(vk_error("vkBindBufferMemory")(r));
        }
        Ok(Self {
            ctx,
            raw,
            allocation: Some(allocation),
            len,
            _elements: PhantomData,
        })
    }

    /// A storage buffer in host-visible memory, for kernel inputs written by the host.
    pub fn upload(ctx: &'a Context, len: usize, name: &str) -> Result<Self> {
        Self::new(
            ctx,
            len,
            vk::BufferUsageFlags::STORAGE_BUFFER,
            MemoryUse::Upload,
            name,
        )
    }

    /// A storage buffer in host-visible memory, for kernel outputs read back by the host.
    pub fn readback(ctx: &'a Context, len: usize, name: &str) -> Result<Self> {
        Self::new(
            ctx,
            len,
            vk::BufferUsageFlags::STORAGE_BUFFER,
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
    /// True when the host can read and write the buffer directly (coherent mapping).
    pub fn is_mapped(&self) -> bool {
        self.allocation
            .as_ref()
            .is_some_and(|a| a.mapped_ptr().is_some())
    }

    fn mapped(&self) -> Result<&[T]> {
        let bytes = self
            .allocation
            .as_ref()
            .and_then(|a| a.mapped_slice())
            .ok_or_else(|| {
                Error::Memory("buffer is not host-visible (staging is not implemented yet)".into())
            })?;
        bytemuck::try_cast_slice(&bytes[..self.len * core::mem::size_of::<T>()])
            .map_err(|e| Error::Memory(format!("mapped buffer: {e}")))
    }

    fn mapped_mut(&mut self) -> Result<&mut [T]> {
        let n = self.len * core::mem::size_of::<T>();
        let bytes = self
            .allocation
            .as_mut()
            .and_then(|a| a.mapped_slice_mut())
            .ok_or_else(|| {
                Error::Memory("buffer is not host-visible (staging is not implemented yet)".into())
            })?;
        bytemuck::try_cast_slice_mut(&mut bytes[..n])
            .map_err(|e| Error::Memory(format!("mapped buffer: {e}")))
    }

    /// Copies `data` into elements `[first, first + data.len())`. The memory is host-coherent;
    /// the device sees the write once a later `vkQueueSubmit` happens (no GPU work may be using
    /// the range meanwhile).
    pub fn write(&mut self, first: usize, data: &[T]) -> Result<()> {
        let len = self.len;
        let dst = self.mapped_mut()?;
        let end = first
            .checked_add(data.len())
            .filter(|&e| e <= len)
            .ok_or_else(|| {
                Error::Batch(format!(
                    "write of {} at {first} exceeds buffer length {len}",
                    data.len()
                ))
            })?;
        dst[first..end].copy_from_slice(data);
        Ok(())
    }

    /// Reads elements `[first, first + count)`. The device's writes must have been made
    /// visible to the host first (a `HOST_READ` barrier, then a fence wait).
    pub fn read(&self, first: usize, count: usize) -> Result<Vec<T>> {
        let src = self.mapped()?;
        let end = first
            .checked_add(count)
            .filter(|&e| e <= self.len)
            .ok_or_else(|| {
                Error::Batch(format!(
                    "read of {count} at {first} exceeds buffer length {}",
                    self.len
                ))
            })?;
        Ok(src[first..end].to_vec())
    }
}

impl<T: Pod> Drop for Buffer<'_, T> {
    fn drop(&mut self) {
        // SAFETY: the buffer and its allocation were created by this object; the caller must not
        // drop it while GPU work using it is pending (the blocking calls wait before returning).
        unsafe { self.ctx.device().destroy_buffer(self.raw, None) };
        if let Some(a) = self.allocation.take() {
            let _ = self.ctx.allocator().free(a);
        }
    }
}

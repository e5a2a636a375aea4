//! The one chunked dispatch every blocking call runs on ([`run_chunked`]): the kernel's buffers
//! in device-local memory, each chunk packed into them (directly, or through upload staging
//! buffers and copies), dispatched, and read back (directly, or through a readback copy), one
//! command buffer and one fence wait per chunk, with device timestamps around the dispatches.
//! What differs between callers is only the [`Grid`]: how many units of work (elements,
//! directions, image rows) there are, how many fit one chunk, what a chunk writes and how it
//! is dispatched. Knows buffers, kernels and timing, no ASG math.
//!
//! Every blocking call is one [`timed`] body: the one place a call's wall time starts and its
//! [`Timed`] is made, with the device time of every [`Dispatcher::run`] inside it summed. The
//! element-wise operators ([`super::Op`], [`Elementwise`] grid) and the calls with a grid of
//! their own (few × many: [`super::Context::eval_directions`], the light loop, the shading
//! kernel's image rows) differ only in their [`Grid`] and inputs.

use std::sync::Arc;
use std::time::{Duration, Instant};

use ash::vk;
use bytemuck::Pod;

use super::buffer::{
    memory_barrier, Buffer, HOST_READ, SHADER_READ, SHADER_WRITE, TRANSFER_READ, TRANSFER_WRITE,
};
use super::device::Device;
use super::kernel::{Bindings, Kernel};
use super::layout::Source;
use super::timing::{Timed, Timer};
use crate::error::{Error, Result};

/// Upper bound on the units (elements) one blocking chunk uploads (48 MiB of lobes), so a huge
/// batch does not need one huge allocation.
pub const MAX_CHUNK_ELEMENTS: usize = 1 << 20;

/// One input binding of a chunked run.
#[derive(Clone, Copy)]
pub(crate) enum Input<'s> {
    /// Uploaded once before the first chunk and bound whole (a scene, the lobes of
    /// `eval_directions`).
    Whole(&'s dyn Source),
    /// Packed a chunk at a time: units `start..end` of the run are its elements `start..end`.
    Chunked(&'s dyn Source),
}

/// How many units of work a run has, and how many one chunk takes (the chunked inputs'
/// buffers hold that many elements).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Chunks {
    /// Units of work in all.
    pub units: usize,
    /// Units per chunk.
    pub size: usize,
}

/// One chunk of a run: `units` units of work from unit `start` on.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Chunk {
    /// The first unit (read by grids that place chunks themselves, e.g. the shading kernel's).
    #[cfg_attr(not(feature = "render"), allow(dead_code))]
    pub start: usize,
    /// How many units.
    pub units: usize,
}

/// What a chunk of a run writes and how it is dispatched.
pub(crate) trait Grid {
    /// Output elements a chunk of `units` units writes, from the start of the output buffer.
    fn output_len(&self, units: usize) -> usize;
    /// Records the dispatches of the chunk `at`.
    ///
    /// # Safety
    /// `cmd` is recording on the bindings' device; the bound buffers and `bindings` outlive
    /// its execution.
    unsafe fn record(&self, b: &Bindings, cmd: vk::CommandBuffer, at: Chunk) -> Result<()>;
}

/// The [`Grid`] of an element-wise kernel: unit `i` is element `i` of every input and of the
/// output, dispatched with [`Bindings::record`].
pub(crate) struct Elementwise;

impl Elementwise {
    /// `n` elements in chunks of at most `max_chunk` that keep every binding (the widest
    /// element `widest` bytes) within `maxStorageBufferRange`, and where the kernel has texel
    /// bindings (`texels`) within `maxTexelBufferElements` texels of 16 bytes too.
    pub(crate) fn chunks(
        dev: &Device,
        n: usize,
        widest: usize,
        texels: bool,
        max_chunk: usize,
    ) -> Chunks {
        let info = dev.info();
        let texel_range = (info.max_texel_buffer_elements as usize).saturating_mul(16);
        let range = match texels {
            true => (info.max_storage_buffer_range as usize).min(texel_range),
            false => info.max_storage_buffer_range as usize,
        };
        let size = n.min(max_chunk).min(range / widest.max(1)).max(1);
        Chunks { units: n, size }
    }
}

impl Grid for Elementwise {
    fn output_len(&self, units: usize) -> usize {
        units
    }
    unsafe fn record(&self, b: &Bindings, cmd: vk::CommandBuffer, at: Chunk) -> Result<()> {
        // SAFETY: forwarded caller contract; the chunk's elements sit at 0..units.
        unsafe { b.record(cmd, 0, at.units as u32) }
    }
}

/// The device buffer of one binding and, where the host cannot map it, its staging buffer.
struct Staged<'a, T: Pod> {
    buffer: Buffer<'a, T>,
    stage: Option<Buffer<'a, T>>,
}

impl<'a, T: Pod> Staged<'a, T> {
    fn new(dev: &'a Device, len: usize, name: &str, upload: bool) -> Result<Self> {
        let buffer = Buffer::<T>::storage(dev, len, name)?;
        let stage = buffer
            .is_staged()
            .then(|| {
                if upload {
                    Buffer::<T>::upload(dev, len, name)
                } else {
                    Buffer::<T>::readback(dev, len, name)
                }
            })
            .transpose()?;
        Ok(Self { buffer, stage })
    }
    /// The buffer the host maps: the staging buffer, or the buffer itself.
    fn host(&mut self) -> &mut Buffer<'a, T> {
        self.stage.as_mut().unwrap_or(&mut self.buffer)
    }
}

/// The dispatches of one blocking call (see [`timed`]): runs kernels on the chunked path and
/// sums their device time.
pub(crate) struct Dispatcher<'d> {
    dev: &'d Device,
    device_time: Option<Duration>,
}

impl Dispatcher<'_> {
    /// [`run_chunked`] on the call's device, its device time added to the call's.
    pub(crate) fn run<O: Pod>(
        &mut self,
        kernel: Arc<Kernel>,
        inputs: &[Input<'_>],
        chunks: Chunks,
        grid: &dyn Grid,
        sink: &mut dyn FnMut(usize, usize, Vec<O>) -> Result<()>,
    ) -> Result<()> {
        if let Some(t) = run_chunked(self.dev, kernel, inputs, chunks, grid, sink)? {
            *self.device_time.get_or_insert(Duration::ZERO) += t;
        }
        Ok(())
    }
}

/// Runs one blocking call, `body` (checking and packing its inputs, its dispatches through the
/// [`Dispatcher`], checking its outputs), and returns its value with the device time of the
/// dispatches and the wall time of the whole body: the one producer of [`Timed`].
///
/// A call with a grid of its own (rows of an image, lobes × directions) is
/// `timed(dev, |d| { check; let kernel = …; d.run(kernel, &inputs, chunks, &grid, &mut sink)?;
/// Ok(value) })`.
pub(crate) fn timed<T>(
    dev: &Device,
    body: impl FnOnce(&mut Dispatcher<'_>) -> Result<T>,
) -> Result<Timed<T>> {
    let start = Instant::now();
    let mut dispatcher = Dispatcher {
        dev,
        device_time: None,
    };
    let value = body(&mut dispatcher)?;
    Ok(Timed {
        value,
        device_time: dispatcher.device_time,
        wall_time: start.elapsed(),
    })
}

/// Runs `kernel` (bindings: `inputs` in order, then one output of `O`) over every unit of
/// `chunks`, one submission per chunk dispatched as `grid` says, handing each chunk's output (its
/// [`Grid::output_len`] elements) to `sink(start, units, values)`. Where the host cannot map
/// the buffers (or the device forces staging) each input has an upload staging buffer and the
/// output a readback one, and the chunk's command buffer records the upload copies,
/// `TRANSFER_WRITE → SHADER_READ`, the dispatches, `SHADER_WRITE → TRANSFER_READ`, the
/// readback copy and `TRANSFER_WRITE → HOST_READ`; mapped directly, just the dispatches and
/// `SHADER_WRITE → HOST_READ` (host writes before `vkQueueSubmit` need no barrier).
///
/// Returns the device time of the dispatches (`None` without timestamps). Every buffer is
/// freed before it returns, on error too.
pub(crate) fn run_chunked<O: Pod>(
    dev: &Device,
    kernel: Arc<Kernel>,
    inputs: &[Input<'_>],
    chunks: Chunks,
    grid: &dyn Grid,
    sink: &mut dyn FnMut(usize, usize, Vec<O>) -> Result<()>,
) -> Result<Option<Duration>> {
    let name = kernel.spec().name;
    let (n, chunk) = (chunks.units, chunks.size);
    if n == 0 || chunk == 0 {
        return Err(Error::Batch(format!("{name}: empty batch")));
    }
    let mut in_bufs = inputs
        .iter()
        .map(|input| {
            let (source, len) = match *input {
                Input::Whole(s) => (s, s.len()),
                Input::Chunked(s) => (s, chunk),
            };
            Staged::<u8>::new(dev, len * source.stride(), name, true)
        })
        .collect::<Result<Vec<_>>>()?;
    let out_len = grid.output_len(chunk);
    let mut out = Staged::<O>::new(dev, out_len, name, false)?;
    let ranges: Vec<_> = in_bufs
        .iter()
        .map(|b| b.buffer.range())
        .chain([out.buffer.range()])
        .collect();
    let bindings = Bindings::new(dev, kernel, &ranges)?;
    let mut timer = Timer::new(dev)?;

    let mut bytes = Vec::new();
    // Bytes to copy per input this chunk (0: nothing to upload).
    let mut upload = vec![0usize; inputs.len()];
    for start in (0..n).step_by(chunk) {
        let end = (start + chunk).min(n);
        let units = end - start;
        for ((input, buf), size) in inputs.iter().zip(&mut in_bufs).zip(&mut upload) {
            *size = 0;
            let (source, first, last) = match *input {
                Input::Whole(s) if start == 0 => (s, 0, s.len()),
                Input::Whole(_) => continue,
                Input::Chunked(s) => (s, start, end),
            };
            source.pack(first, last, &mut bytes);
            // Mapped memory (the buffer's own or its staging buffer's): a plain memcpy.
            buf.host().write(0, &bytes)?;
            *size = bytes.len();
        }
        let written = grid.output_len(units);
        let what = || format!("kernel {name} on units {start}..{end} of {n}");
        dev.submit_and_wait(&what, |cmd| {
            let mut uploaded = false;
            for (buf, &size) in in_bufs.iter().zip(&upload) {
                if let (Some(stage), true) = (&buf.stage, size > 0) {
                    // SAFETY: `cmd` is recording; the buffers outlive the wait in
                    // `submit_and_wait`, and the previous chunk's reads of `buffer` finished
                    // before its fence was waited on.
                    unsafe { stage.record_copy(cmd, 0, &buf.buffer, 0, size) }?;
                    uploaded = true;
                }
            }
            if uploaded {
                memory_barrier(dev, cmd, TRANSFER_WRITE, SHADER_READ);
            }
            if let Some(t) = &timer {
                t.begin(cmd);
            }
            // SAFETY: `cmd` is recording on this device; buffers and bindings outlive the wait
            // inside `submit_and_wait`.
            unsafe { grid.record(&bindings, cmd, Chunk { start, units }) }?;
            if let Some(t) = &timer {
                t.end(cmd);
            }
            match &out.stage {
                Some(stage) => {
                    memory_barrier(dev, cmd, SHADER_WRITE, TRANSFER_READ);
                    // SAFETY: as above.
                    unsafe { out.buffer.record_copy(cmd, 0, stage, 0, written) }?;
                    memory_barrier(dev, cmd, TRANSFER_WRITE, HOST_READ);
                }
                None => memory_barrier(dev, cmd, SHADER_WRITE, HOST_READ),
            }
            Ok(())
        })?;
        if let Some(t) = &mut timer {
            t.add()?;
        }
        // Mapped memory again: the readback buffer, or the output itself.
        sink(start, units, out.host().read(0, written)?)?;
    }
    Ok(timer.map(|t| t.total()))
}

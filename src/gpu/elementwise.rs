//! The generic element-wise dispatch every blocking bulk call uses: pack each input chunk into
//! device-local buffers (directly, or through upload staging buffers and copies), dispatch the
//! kernel over the chunk, read the outputs back (directly, or through a readback copy); one
//! command buffer per chunk. Chunks are at most
//! [`super::eval::MAX_CHUNK_ELEMENTS`] elements and what one storage-buffer binding may hold, so a batch of any
//! size fits the device's limits. Knows layouts (strides) and kernels, no ASG math.

use std::marker::PhantomData;
use std::sync::Arc;
use std::time::Duration;

use bytemuck::Pod;

use super::buffer::{
    memory_barrier, Buffer, HOST_READ, SHADER_READ, SHADER_WRITE, TRANSFER_READ, TRANSFER_WRITE,
};
use super::context::Context;
use super::eval::{Timed, Timer};
use super::kernel::Kernel;
use crate::error::{Error, Result};

/// One input binding of an element-wise kernel: `len` elements, packed `stride` bytes each.
pub(crate) trait Source {
    /// Number of elements.
    fn len(&self) -> usize;
    /// Bytes per packed element (the binding's std430 stride).
    fn stride(&self) -> usize;
    /// Appends the packed bytes of elements `start..end` to `out` (cleared first).
    fn pack(&self, start: usize, end: usize, out: &mut Vec<u8>);
}

/// A slice of host values `S` packed into the layout struct `P` on the fly, chunk by chunk.
pub(crate) struct Packed<'s, S, P> {
    items: &'s [S],
    _layout: PhantomData<P>,
}

/// `items` as an input binding of layout `P`.
pub(crate) fn packed<S, P>(items: &[S]) -> Packed<'_, S, P> {
    Packed {
        items,
        _layout: PhantomData,
    }
}

impl<S, P> Source for Packed<'_, S, P>
where
    P: Pod + for<'x> From<&'x S>,
{
    fn len(&self) -> usize {
        self.items.len()
    }
    fn stride(&self) -> usize {
        core::mem::size_of::<P>()
    }
    fn pack(&self, start: usize, end: usize, out: &mut Vec<u8>) {
        out.clear();
        for item in &self.items[start..end] {
            out.extend_from_slice(bytemuck::bytes_of(&P::from(item)));
        }
    }
}

/// Checks an element-wise batch: non-empty, every input the same length, indices within `u32`.
/// `names` name the inputs in error messages (`"lobes"`, `"SGs"`).
pub(crate) fn check_elementwise(op: &str, names: &[&str], lens: &[usize]) -> Result<usize> {
    let n = lens.first().copied().unwrap_or(0);
    if n == 0 {
        return Err(Error::Batch(format!("{op}: empty batch")));
    }
    if let Some(k) = lens.iter().position(|&l| l != n) {
        return Err(Error::Batch(format!(
            "{op}: {n} {} but {} {} ({op} is element-wise: equal lengths)",
            names[0], lens[k], names[k]
        )));
    }
    if n > u32::MAX as usize {
        return Err(Error::Batch(format!(
            "{op}: {n} elements exceed the u32 index range"
        )));
    }
    Ok(n)
}

impl Context {
    /// Runs `kernel` (bindings: the `inputs` in order, then one output of `O`) over every element,
    /// in chunks of at most `max_chunk` elements, one submission per chunk. The kernel's buffers
    /// are device-local ([`Buffer::storage`]); where the host cannot map them (or the context
    /// forces staging) each input has an upload staging buffer and the output a readback one, and
    /// the chunk's command buffer records upload copies, `TRANSFER_WRITE → SHADER_READ`, the
    /// dispatch, `SHADER_WRITE → TRANSFER_READ`, the readback copy and `TRANSFER_WRITE →
    /// HOST_READ`; mapped directly, just the dispatch and `SHADER_WRITE → HOST_READ`.
    /// The inputs must have equal, non-zero lengths (callers check with [`check_elementwise`]).
    pub(crate) fn run_elementwise<O: Pod>(
        &self,
        kernel: Arc<Kernel>,
        inputs: &[&dyn Source],
        max_chunk: usize,
    ) -> Result<Timed<Vec<O>>> {
        let name = kernel.spec().name;
        let n = inputs.first().map_or(0, |s| s.len());
        if n == 0 || inputs.iter().any(|s| s.len() != n) {
            return Err(Error::Batch(format!(
                "{name}: inputs must be non-empty and of equal length"
            )));
        }
        let widest = inputs
            .iter()
            .map(|s| s.stride())
            .chain([core::mem::size_of::<O>()])
            .max()
            .unwrap_or(1)
            .max(1);
        let range = self.info().max_storage_buffer_range as usize;
        let chunk = n.min(max_chunk).min(range / widest).max(1);

        // The kernel's buffers, and a staging buffer beside each one the host cannot map.
        let mut in_bufs = inputs
            .iter()
            .map(|s| Buffer::<u8>::storage(self, chunk * s.stride(), name))
            .collect::<Result<Vec<_>>>()?;
        let mut in_stages = in_bufs
            .iter()
            .map(|b| {
                b.is_staged()
                    .then(|| Buffer::<u8>::upload(self, b.len(), name))
                    .transpose()
            })
            .collect::<Result<Vec<_>>>()?;
        let out_buf = Buffer::<O>::storage(self, chunk, name)?;
        let out_stage = out_buf
            .is_staged()
            .then(|| Buffer::<O>::readback(self, chunk, name))
            .transpose()?;
        let ranges: Vec<_> = in_bufs
            .iter()
            .map(|b| b.range())
            .chain([out_buf.range()])
            .collect();
        let bindings = self.bind(kernel, &ranges)?;
        let timer = Timer::new(self)?;

        let mut values = Vec::with_capacity(n);
        let mut total = timer.as_ref().map(|_| Duration::ZERO);
        let mut bytes = Vec::new();
        for start in (0..n).step_by(chunk) {
            let end = (start + chunk).min(n);
            let count = end - start;
            for ((source, buffer), stage) in inputs.iter().zip(&mut in_bufs).zip(&mut in_stages) {
                source.pack(start, end, &mut bytes);
                // Mapped memory (the buffer's own or its staging buffer's): a plain memcpy.
                stage.as_mut().unwrap_or(buffer).write(0, &bytes)?;
            }
            self.submit_and_wait(|cmd| {
                let mut uploaded = false;
                for ((source, buffer), stage) in inputs.iter().zip(&in_bufs).zip(&in_stages) {
                    if let Some(stage) = stage {
                        // SAFETY: `cmd` is recording; the buffers outlive the wait in
                        // `submit_and_wait`, and the previous chunk's reads of `buffer` finished
                        // before its fence was waited on.
                        unsafe { stage.record_copy(cmd, 0, buffer, 0, count * source.stride()) }?;
                        uploaded = true;
                    }
                }
                if uploaded {
                    memory_barrier(self, cmd, TRANSFER_WRITE, SHADER_READ);
                }
                if let Some(t) = &timer {
                    t.begin(self, cmd);
                }
                // SAFETY: `cmd` is recording on this device; buffers and bindings outlive the
                // wait inside `submit_and_wait`. Host writes before vkQueueSubmit need no barrier.
                unsafe { bindings.record(cmd, 0, count as u32) }?;
                if let Some(t) = &timer {
                    t.end(self, cmd);
                }
                match &out_stage {
                    Some(stage) => {
                        memory_barrier(self, cmd, SHADER_WRITE, TRANSFER_READ);
                        // SAFETY: as above.
                        unsafe { out_buf.record_copy(cmd, 0, stage, 0, count) }?;
                        memory_barrier(self, cmd, TRANSFER_WRITE, HOST_READ);
                    }
                    None => memory_barrier(self, cmd, SHADER_WRITE, HOST_READ),
                }
                Ok(())
            })?;
            if let (Some(t), Some(total)) = (&timer, total.as_mut()) {
                *total += t.elapsed(self)?;
            }
            // Mapped memory again: the readback buffer, or the output itself.
            values.extend(out_stage.as_ref().unwrap_or(&out_buf).read(0, count)?);
        }
        drop(bindings);
        Ok(Timed {
            value: values,
            device_time: total,
        })
    }
}

/// Passes device values on if all are finite; the first NaN/Inf (a kernel's "no finite value"
/// mark, where the CPU twin returns [`Error::OutOfDomain`]) becomes that error, naming the element.
pub(crate) fn finite_values(method: &'static str, values: Vec<f32>) -> Result<Vec<f32>> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(values),
        Some(i) => Err(Error::OutOfDomain {
            method,
            why: format!(
                "element {i}: the device found no finite value ({}); the CPU twin errs there too",
                values[i]
            ),
        }),
    }
}

//! One way to run a kernel: an operator is described once ([`Op`]: its kernel, its
//! specialization constants, how its host inputs are checked and packed, how the kernel's
//! output is checked), and one generic path gives every form of it:
//!
//! | form | call | what it does |
//! |---|---|---|
//! | blocking | [`Context::run`] | check, pack, upload, dispatch, read back, check; chunked so any batch fits |
//! | timed | [`Context::run_timed`] | the same, with device time and end-to-end wall time ([`Timed`]) |
//! | bindings | [`Context::bindings`] | the kernel bound to buffers the host owns ([`OpBindings`]) |
//! | record | [`Context::record`] | its dispatches recorded into a command buffer the host owns |
//!
//! The operators themselves are in [`super::ops`], each with a one-line blocking shorthand
//! ([`Context::eval`], [`Context::integral`], …).

use std::marker::PhantomData;

use ash::vk;
use bytemuck::Pod;

use super::buffer::BufferRange;
use super::context::Context;
use super::kernel::{Bindings, KernelSpec};
use super::layout::{packed, GpuAsg, Source};
use super::run::{timed, Elementwise, Input, MAX_CHUNK_ELEMENTS};
use super::timing::Timed;
use crate::error::{Error, Result};
use crate::math::Asg;

/// A bulk element-wise operator on the device: element `i` of the output is a function of
/// element `i` of every input. Described once; [`Context::run`], [`Context::run_timed`],
/// [`Context::bindings`] and [`Context::record`] derive every form from it.
pub trait Op {
    /// The host inputs of one batch (slices, one per input binding, of equal length).
    type Input<'a>: Copy;
    /// One element of the result, as the blocking forms return it.
    type Output;
    /// One element of the kernel's output binding (its last binding), as the device writes it.
    type Raw: Pod;
    /// The kernel: bindings `0..N-1` the inputs, `N` the output of [`Op::Raw`]; its name is the
    /// operator's in errors (e.g. `"integral"`).
    const KERNEL: KernelSpec;

    /// Specialization constants from id 1 on (constant 0 is the context's workgroup size):
    /// the method, the model, … (empty where the kernel has none).
    fn constants(&self) -> Vec<u32> {
        Vec::new()
    }
    /// Checks a batch (non-empty, equal lengths, valid values) and returns one packed source
    /// per input binding, in binding order.
    fn sources<'a>(&self, input: Self::Input<'a>) -> Sources<'a>;
    /// Turns the kernel's raw output into results, checking it: a NaN mark becomes the CPU
    /// twin's [`Error::OutOfDomain`], a lobe is validated, so no NaN or Inf leaves a blocking
    /// call.
    fn outputs(&self, input: Self::Input<'_>, raw: Vec<Self::Raw>) -> Result<Vec<Self::Output>>;
}

/// The kernel of an [`Op`] bound to buffers the host owns, for [`Context::record`]: typed by
/// the operator, so bindings of one operator cannot be recorded as another's. It must stay
/// alive until every command buffer that recorded it has finished executing.
pub struct OpBindings<'a, O: Op> {
    bindings: Bindings<'a>,
    _op: PhantomData<fn() -> O>,
}

impl<'a, O: Op> OpBindings<'a, O> {
    /// The untyped bindings (kernel, capacity).
    pub fn bindings(&self) -> &Bindings<'a> {
        &self.bindings
    }
}

impl Context {
    /// Runs `op` over a batch on the device: checks and packs the inputs, uploads, dispatches,
    /// reads back and checks the outputs, in chunks of at most [`MAX_CHUNK_ELEMENTS`] elements
    /// (and what one storage-buffer binding may hold), so a batch of any size fits the device.
    ///
    /// ```no_run
    /// use asg::gpu::{ops::Integral, Context};
    /// use asg::math::integral::IntegralMethod;
    /// use asg::math::{Asg, Frame, Vec3};
    ///
    /// let ctx = Context::new()?;
    /// let lobe = Asg::new(Frame::from_axis(Vec3::new(0.0, 0.0, 1.0))?, 8.0, 2.0, 1.0)?;
    /// let op = Integral { method: IntegralMethod::Exact };
    /// let values = ctx.run(&op, &[lobe; 4])?; // the same as ctx.integral(&[lobe; 4], method)
    /// let timed = ctx.run_timed(&op, &[lobe; 4])?;
    /// assert_eq!(values, timed.value);
    /// println!("device {:?}, end to end {:?}", timed.device_time, timed.wall_time);
    /// # Ok::<(), asg::Error>(())
    /// ```
    ///
    /// Errors: the operator's ([`Error::Batch`] for an empty batch or different lengths,
    /// [`Error::InvalidInput`], [`Error::OutOfDomain`]); device errors ([`Error::OutOfMemory`],
    /// [`Error::DeviceLost`], [`Error::Vulkan`]).
    pub fn run<O: Op>(&self, op: &O, input: O::Input<'_>) -> Result<Vec<O::Output>> {
        self.run_timed(op, input).map(|t| t.value)
    }

    /// As [`Context::run`], with the device time of the dispatches and the wall time of the
    /// whole call.
    pub fn run_timed<O: Op>(&self, op: &O, input: O::Input<'_>) -> Result<Timed<Vec<O::Output>>> {
        self.run_chunks(op, input, MAX_CHUNK_ELEMENTS)
    }

    /// [`Context::run_timed`] in chunks of at most `max_chunk` elements.
    pub(crate) fn run_chunks<O: Op>(
        &self,
        op: &O,
        input: O::Input<'_>,
        max_chunk: usize,
    ) -> Result<Timed<Vec<O::Output>>> {
        timed(self.device(), |d| {
            let sources = op.sources(input)?;
            let n = sources.first().map_or(0, |s| s.len());
            let widest = sources
                .iter()
                .map(|s| s.stride())
                .chain([core::mem::size_of::<O::Raw>()])
                .max()
                .unwrap_or(1);
            let texels = !O::KERNEL.texels.is_empty();
            let chunks = Elementwise::chunks(self.device(), n, widest, texels, max_chunk);
            let inputs: Vec<_> = sources.iter().map(|s| Input::Chunked(&**s)).collect();
            let kernel = self.kernel(O::KERNEL, &self.op_constants(op))?;
            let mut raw = Vec::with_capacity(n);
            d.run::<O::Raw>(kernel, &inputs, chunks, &Elementwise, &mut |_, _, v| {
                raw.extend(v);
                Ok(())
            })?;
            op.outputs(input, raw)
        })
    }

    /// Binds `op`'s kernel to buffers the host owns, for [`Context::record`]: one range per
    /// binding of [`Op::KERNEL`], inputs then output, each holding that binding's layout
    /// (offsets multiples of `minStorageBufferOffsetAlignment`, sizes at most
    /// `maxStorageBufferRange`). The kernel is built with [`Context::workgroup_size`] on first
    /// use.
    ///
    /// Bindings the kernel reads as uniform texel buffers ([`KernelSpec::texels`]; e.g. the
    /// lobes and directions of [`super::ops::Eval`]) are bound through a buffer view of
    /// [`super::TEXEL_FORMAT`]: their buffers need `UNIFORM_TEXEL_BUFFER | STORAGE_BUFFER`
    /// usage (every [`super::Buffer`] constructor gives both), their offsets must be multiples
    /// of `minTexelBufferOffsetAlignment`, their sizes whole 16-byte texels, at most
    /// `maxTexelBufferElements` of them.
    ///
    /// Errors: [`Error::Batch`] for a wrong number of ranges or a range the device cannot bind
    /// (a misaligned offset or a size out of range, naming the kernel and the binding).
    pub fn bindings<O: Op>(&self, op: &O, buffers: &[BufferRange]) -> Result<OpBindings<'_, O>> {
        let kernel = self.kernel(O::KERNEL, &self.op_constants(op))?;
        Ok(OpBindings {
            bindings: self.bind(kernel, buffers)?,
            _op: PhantomData,
        })
    }

    /// Records the operator over elements `[base, base + count)` of the bound ranges into the
    /// host's command buffer `cmd`.
    ///
    /// Records only: bind pipeline, bind descriptor set, push constants and dispatches (several
    /// if `count` exceeds one dispatch's workgroup limit; they write disjoint elements). No
    /// barriers are recorded; the caller provides them:
    /// - **before**: writes of the input ranges must be made visible to `COMPUTE_SHADER` /
    ///   `SHADER_READ` (e.g. a `TRANSFER → COMPUTE_SHADER`, `TRANSFER_WRITE → SHADER_READ`
    ///   barrier after a copy; host writes done before `vkQueueSubmit` need none), and earlier
    ///   reads of the output range must be finished (`→ COMPUTE_SHADER`, `SHADER_WRITE`, an
    ///   execution dependency);
    /// - **after**: the outputs are written at `COMPUTE_SHADER` / `SHADER_WRITE`; make them
    ///   visible to their consumer (`HOST` / `HOST_READ` before mapping them,
    ///   `COMPUTE_SHADER` / `SHADER_READ` for a following kernel, `TRANSFER_READ` for a copy).
    ///
    /// The outputs are the raw [`Op::Raw`] values, NaN marks included (see [`super::ops`]): a
    /// host reading them itself must check them (e.g. [`GpuAsg::to_asg`]).
    ///
    /// ```no_run
    /// use asg::gpu::ash::vk;
    /// use asg::gpu::{ops::Eval, Buffer, Context, GpuAsg, GpuDir};
    ///
    /// # fn host_command_buffer() -> vk::CommandBuffer { unimplemented!() }
    /// let ctx = Context::new()?;
    /// let n = 1024;
    /// let lobes = Buffer::<GpuAsg>::upload(&ctx, n, "lobes")?;
    /// let dirs = Buffer::<GpuDir>::upload(&ctx, n, "dirs")?;
    /// let values = Buffer::<f32>::readback(&ctx, n, "values")?;
    /// let bindings = ctx.bindings(&Eval, &[lobes.range(), dirs.range(), values.range()])?;
    /// let cmd = host_command_buffer(); // recording, on ctx's device
    /// // SAFETY: `cmd` is recording on this device; the buffers and `bindings` outlive its
    /// // execution; the host adds the barriers above.
    /// unsafe { ctx.record(cmd, &bindings, 0, n as u32) }?;
    /// # Ok::<(), asg::Error>(())
    /// ```
    ///
    /// Bindings of one operator cannot be recorded as another's (they are typed):
    ///
    /// ```compile_fail
    /// use asg::gpu::ash::vk;
    /// use asg::gpu::{ops::{Eval, Integral}, Context, OpBindings};
    /// fn wrong(ctx: &Context, b: &OpBindings<'_, Eval>, cmd: vk::CommandBuffer) {
    ///     let _ = unsafe { ctx.record::<Integral>(cmd, b, 0, 1) };
    /// }
    /// ```
    ///
    /// Errors: [`Error::Batch`] when the element range exceeds the bound ranges or `count` is 0.
    ///
    /// # Safety
    /// `cmd` must be in the recording state, allocated on this context's device for a queue
    /// family with compute; the bound buffers must stay valid and `bindings` alive until the
    /// command buffer has finished executing.
    pub unsafe fn record<O: Op>(
        &self,
        cmd: vk::CommandBuffer,
        bindings: &OpBindings<'_, O>,
        base: u32,
        count: u32,
    ) -> Result<()> {
        // SAFETY: forwarded caller contract.
        unsafe { bindings.bindings.record(cmd, base, count) }
    }

    fn op_constants<O: Op>(&self, op: &O) -> Vec<u32> {
        let mut constants = vec![self.workgroup_size()];
        constants.extend(op.constants());
        constants
    }
}

/// Packed sources of a batch, as [`Op::sources`] returns them.
pub(crate) type Sources<'a> = Result<Vec<Box<dyn Source + 'a>>>;

/// The one input of an element-wise operator `op`, checked and packed as `P`.
pub(crate) fn one<'a, S, P>(op: &str, name: &str, items: &'a [S]) -> Sources<'a>
where
    P: Pod + for<'x> From<&'x S>,
    S: 'a,
{
    check_elementwise(op, &[name], &[items.len()])?;
    Ok(vec![Box::new(packed::<S, P>(items))])
}

/// The two inputs of an element-wise operator `op`, checked (equal lengths) and packed as `P`
/// and `Q`.
pub(crate) fn two<'a, S, P, T, Q>(op: &str, names: [&str; 2], a: &'a [S], b: &'a [T]) -> Sources<'a>
where
    P: Pod + for<'x> From<&'x S>,
    Q: Pod + for<'x> From<&'x T>,
    S: 'a,
    T: 'a,
{
    check_elementwise(op, &names, &[a.len(), b.len()])?;
    Ok(vec![
        Box::new(packed::<S, P>(a)),
        Box::new(packed::<T, Q>(b)),
    ])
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

/// The lobes a kernel wrote, each validated ([`GpuAsg::to_asg`]); an invalid one is a device
/// bug and [`Error::Batch`] naming the element.
pub(crate) fn lobes_from_device(op: &str, packed: Vec<GpuAsg>) -> Result<Vec<Asg<f32>>> {
    packed
        .iter()
        .enumerate()
        .map(|(i, p)| {
            p.to_asg().map_err(|e| {
                Error::Batch(format!(
                    "{op}: the device returned an invalid lobe at element {i} ({e}): {p:?}"
                ))
            })
        })
        .collect()
}

/// The first element whose lobe carries the kernel's NaN `log c` mark (no finite result).
pub(crate) fn nan_lobe(packed: &[GpuAsg]) -> Option<usize> {
    packed.iter().position(|p| p.z_log_c[3].is_nan())
}

//! Device evaluation of the scalar special functions of `glsl/asg.glsl`
//! (`glsl/parity.comp`), for parity tests against their Rust twins in
//! [`crate::math::special`].

use super::buffer::Buffer;
use super::context::Context;
use super::eval::host_read_barrier;
use super::kernel::KernelSpec;
use super::shaders;
use crate::error::{Error, Result};

/// `glsl/parity.comp`: bindings 0 = `f32` inputs, 1 = `f32` outputs.
pub const PARITY_KERNEL: KernelSpec = KernelSpec {
    name: "parity",
    spirv: shaders::PARITY,
    strides: &[4, 4],
};

/// A scalar GLSL function (specialization constant 1 of `glsl/parity.comp`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum ScalarFn {
    /// `one_minus_exp_over(k)`, twin of [`crate::math::special::one_minus_exp_over`].
    OneMinusExpOver = 0,
    /// `bessel_i0e(x)`, twin of [`crate::math::special::bessel_i0e`].
    BesselI0e = 1,
}

impl Context {
    /// `f(x)` for every `x` on the device (one chunk: at most `maxStorageBufferRange / 4`
    /// inputs). Errors: [`Error::Batch`] for an empty or oversized input.
    pub fn eval_scalar(&self, f: ScalarFn, xs: &[f32]) -> Result<Vec<f32>> {
        let limit = self.info().max_storage_buffer_range as usize / 4;
        if xs.is_empty() || xs.len() > limit {
            return Err(Error::Batch(format!(
                "eval_scalar takes 1..={limit} inputs, got {}",
                xs.len()
            )));
        }
        let kernel = self.kernel(PARITY_KERNEL, &[self.workgroup_size(), f as u32])?;
        let mut input = Buffer::<f32>::upload(self, xs.len(), "parity.in")?;
        let output = Buffer::<f32>::readback(self, xs.len(), "parity.out")?;
        input.write(0, xs)?;
        let bindings = self.bind(kernel, &[input.range(), output.range()])?;
        self.submit_and_wait(|cmd| {
            // SAFETY: `cmd` is recording; buffers and bindings outlive the wait.
            unsafe { bindings.record(cmd, 0, xs.len() as u32) }?;
            host_read_barrier(self, cmd);
            Ok(())
        })?;
        output.read(0, xs.len())
    }
}

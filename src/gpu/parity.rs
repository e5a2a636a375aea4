//! A test hook, not part of the operator API: device evaluation of the scalar special functions
//! of `glsl/asg.glsl` (`glsl/parity.comp`), for parity tests against their Rust twins in
//! [`crate::math::special`]. An [`Op`] like the operators, so it runs on the same path.

use super::context::Context;
use super::kernel::KernelSpec;
use super::op::{check_elementwise, Op, Sources};
use super::shaders;
use crate::error::Result;

/// A scalar GLSL function (specialization constant 1 of `glsl/parity.comp`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum ScalarFn {
    /// `one_minus_exp_over(k)`, twin of [`crate::math::special::one_minus_exp_over`].
    OneMinusExpOver = 0,
    /// `bessel_i0e(x)`, twin of [`crate::math::special::bessel_i0e`].
    BesselI0e = 1,
}

/// `values[i] = f(xs[i])`: bindings 0 = `f32` inputs, 1 = `f32` outputs; constant 1 = `f`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Scalar {
    /// The function.
    pub f: ScalarFn,
}

impl Op for Scalar {
    type Input<'a> = &'a [f32];
    type Output = f32;
    type Raw = f32;
    const KERNEL: KernelSpec = KernelSpec::new("eval_scalar", shaders::PARITY, &[4, 4]);
    fn constants(&self) -> Vec<u32> {
        vec![self.f as u32]
    }
    fn sources<'a>(&self, xs: Self::Input<'a>) -> Sources<'a> {
        check_elementwise(Self::KERNEL.name, &["inputs"], &[xs.len()])?;
        Ok(vec![Box::new(xs)])
    }
    fn outputs(&self, _: Self::Input<'_>, raw: Vec<f32>) -> Result<Vec<f32>> {
        Ok(raw)
    }
}

impl Context {
    /// `f(x)` for every `x` on the device: [`Scalar`]. Errors: [`crate::Error::Batch`] for an
    /// empty input.
    pub fn eval_scalar(&self, f: ScalarFn, xs: &[f32]) -> Result<Vec<f32>> {
        self.run(&Scalar { f }, xs)
    }
}

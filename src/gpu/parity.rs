//! The parity tests of the scalar special functions of `glsl/asg.glsl` against their Rust twins
//! in [`crate::math::special`]: device evaluation (`glsl/parity.comp`) as an [`Op`] like the
//! operators, so it runs on the same path. Compiled for the unit tests only: not part of the
//! library's API.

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
    pub(crate) fn eval_scalar(&self, f: ScalarFn, xs: &[f32]) -> Result<Vec<f32>> {
        self.run(&Scalar { f }, xs)
    }
}

mod tests {
    use super::*;
    use crate::math::special::{bessel_i0e, one_minus_exp_over};
    use crate::Error;

    const EPS: f64 = f32::EPSILON as f64;

    #[test]
    fn special_functions_match_rust_twins() {
        let Some(ctx) = crate::gpu::test_context("special_functions_match_rust_twins") else {
            return;
        };
        // 0, then log-spaced 1e-9 .. 1e4 (both branches of each function and their joins).
        let mut xs = vec![0.0f32, 1e-3, 0.5, 3.75];
        xs.extend((0..=520).map(|i| 10f64.powf(-9.0 + 13.0 * f64::from(i) / 520.0) as f32));
        for (f, name, rel) in [
            (ScalarFn::OneMinusExpOver, "one_minus_exp_over", 8.0 * EPS),
            (ScalarFn::BesselI0e, "bessel_i0e", 8.0 * EPS),
        ] {
            let gpu = ctx.eval_scalar(f, &xs).expect("gpu scalar");
            let mut worst = 0.0f64;
            for (&x, &got) in xs.iter().zip(&gpu) {
                let x64 = f64::from(x);
                let want = match f {
                    ScalarFn::OneMinusExpOver => one_minus_exp_over(x64),
                    ScalarFn::BesselI0e => bessel_i0e(x64),
                };
                let err = (f64::from(got) - want).abs() / want;
                worst = worst.max(err);
                assert!(
                    err <= rel,
                    "{name}({x:e}): gpu {got:e} vs f64 twin {want:e}, relative error {err:e} > \
                     {rel:e}"
                );
            }
            eprintln!("{name}: worst relative error vs f64 twin {worst:.2e} (bound {rel:.2e})");
        }
        match ctx.eval_scalar(ScalarFn::BesselI0e, &[]) {
            Err(Error::Batch(_)) => {}
            other => panic!("empty scalar batch: expected Error::Batch, got {other:?}"),
        }
        crate::gpu::assert_validation_clean(&ctx);
    }
}

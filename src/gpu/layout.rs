//! Buffer layouts: the `#[repr(C)]` twins of the std430 structs in `glsl/layout.glsl`, the
//! conversions from the math types into them, and [`Source`], one input binding packed chunk by
//! chunk. Data layout only, no math.

use std::marker::PhantomData;

use bytemuck::{Pod, Zeroable};

use crate::error::{Error, Result};
use crate::math::{Asg, Frame, Sg, Vec3};

/// One ASG as the kernels read it (std430 `AsgPacked`, 48 bytes, stride 48):
/// `x_lambda = (x, λ)`, `y_mu = (y, μ)`, `z_log_c = (z, log c)`; `log c = −∞` is the zero lobe.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuAsg {
    /// Tangent axis `x` and bandwidth `λ`.
    pub x_lambda: [f32; 4],
    /// Tangent axis `y` and bandwidth `μ`.
    pub y_mu: [f32; 4],
    /// Lobe axis `z` and `log c`.
    pub z_log_c: [f32; 4],
}

impl From<&Asg<f32>> for GpuAsg {
    fn from(g: &Asg<f32>) -> Self {
        let f = g.frame();
        let (x, y, z) = (f.x(), f.y(), f.z());
        Self {
            x_lambda: [x.x, x.y, x.z, g.lambda()],
            y_mu: [y.x, y.y, y.z, g.mu()],
            z_log_c: [z.x, z.y, z.z, g.log_c()],
        }
    }
}

impl GpuAsg {
    /// The lobe a kernel wrote, validated so that no NaN or Inf can leave the library: every
    /// component finite (`log c` may be `−∞`, the zero lobe), bandwidths `≥ 0`, the frame
    /// orthonormal within [`crate::math::frame::FRAME_TOLERANCE`] (it is re-orthonormalised in
    /// f32). The zero lobe's frame is only required to have a finite, non-zero `z`.
    ///
    /// Errors: [`Error::InvalidInput`] naming the offending component.
    pub fn to_asg(&self) -> Result<Asg<f32>> {
        let v = |a: &[f32; 4]| Vec3::new(a[0], a[1], a[2]);
        let (x, y, z) = (v(&self.x_lambda), v(&self.y_mu), v(&self.z_log_c));
        let (lambda, mu, log_c) = (self.x_lambda[3], self.y_mu[3], self.z_log_c[3]);
        if log_c == f32::NEG_INFINITY {
            let len = z.length();
            if !z.is_finite() || len == 0.0 || !len.is_finite() {
                return Err(Error::invalid("lobe.z", format!("{z:?} of a zero lobe")));
            }
            return Ok(Asg::zero(Frame::from_unit_axis(z * (1.0 / len))));
        }
        Asg::with_log_amplitude(Frame::new(x, y, z)?, lambda, mu, log_c)
    }
}

/// One SG as the kernels read it (std430 `SgPacked`, 32 bytes): `p_nu = (p, ν)`,
/// `log_c[0] = log c` (the other three unused, zero).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuSg {
    /// Axis `p` and bandwidth `ν`.
    pub p_nu: [f32; 4],
    /// `[log c, 0, 0, 0]`.
    pub log_c: [f32; 4],
}

impl From<&Sg<f32>> for GpuSg {
    fn from(g: &Sg<f32>) -> Self {
        let p = g.axis();
        Self {
            p_nu: [p.x, p.y, p.z, g.nu()],
            log_c: [g.log_c(), 0.0, 0.0, 0.0],
        }
    }
}

/// A direction as the kernels read it (std430 `vec4`, 16 bytes): `[x, y, z, 0]`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuDir(pub [f32; 4]);

impl From<&Vec3<f32>> for GpuDir {
    fn from(v: &Vec3<f32>) -> Self {
        Self([v.x, v.y, v.z, 0.0])
    }
}

/// One NDF request as `glsl/ndf.comp` reads it (std430 `NdfPacked`, 48 bytes): `t_p = (t, p)`,
/// `b_q = (b, q)`, `n = (n, 0)` for the tangent frame `[t, b, n]` and the model's two parameters
/// (`(n_u, n_v)` for Ashikhmin–Shirley, `(α_x, α_y)` for Beckmann).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuNdf {
    /// Tangent `t` and the first parameter.
    pub t_p: [f32; 4],
    /// Bitangent `b` and the second parameter.
    pub b_q: [f32; 4],
    /// Normal `n` (w unused, zero).
    pub n: [f32; 4],
}

impl GpuNdf {
    /// The request for the frame `[t, b, n]` and parameters `(p, q)`.
    pub fn new(frame: &Frame<f32>, p: f32, q: f32) -> Self {
        let (t, b, n) = (frame.x(), frame.y(), frame.z());
        Self {
            t_p: [t.x, t.y, t.z, p],
            b_q: [b.x, b.y, b.z, q],
            n: [n.x, n.y, n.z, 0.0],
        }
    }
}

/// Every kernel's push constants (`Range` in `glsl/layout.glsl`, 8 bytes; named so as not to
/// shadow [`std::ops::Range`]): the dispatch
/// processes elements `[base, base + count)` of its buffers.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct DispatchRange {
    /// Number of elements this dispatch processes.
    pub count: u32,
    /// Index of the first element, in every bound buffer.
    pub base: u32,
}

/// One input binding of a kernel, as the blocking calls upload it: `len` elements, packed
/// `stride` bytes each, packed a chunk at a time (so a huge batch is never packed whole).
pub trait Source {
    /// Number of elements.
    fn len(&self) -> usize;
    /// True when there are no elements.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Bytes per packed element (the binding's std430 stride).
    fn stride(&self) -> usize;
    /// Replaces the contents of `out` with the packed bytes of elements `start..end`.
    fn pack(&self, start: usize, end: usize, out: &mut Vec<u8>);
}

/// A slice of host values `S` packed into the layout struct `P` on the fly, chunk by chunk.
pub struct Packed<'s, S, P> {
    items: &'s [S],
    _layout: PhantomData<P>,
}

/// `items` as an input binding of layout `P` (e.g. `packed::<_, GpuAsg>(&lobes)`).
pub fn packed<S, P>(items: &[S]) -> Packed<'_, S, P> {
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

/// Values already in their layout.
impl<P: Pod> Source for &[P] {
    fn len(&self) -> usize {
        <[P]>::len(self)
    }
    fn stride(&self) -> usize {
        core::mem::size_of::<P>()
    }
    fn pack(&self, start: usize, end: usize, out: &mut Vec<u8>) {
        out.clear();
        out.extend_from_slice(bytemuck::cast_slice(&self[start..end]));
    }
}

/// Values already in their layout, owned.
impl<P: Pod> Source for Vec<P> {
    fn len(&self) -> usize {
        self.as_slice().len()
    }
    fn stride(&self) -> usize {
        core::mem::size_of::<P>()
    }
    fn pack(&self, start: usize, end: usize, out: &mut Vec<u8>) {
        self.as_slice().pack(start, end, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_match_std430() {
        assert_eq!(core::mem::size_of::<GpuAsg>(), 48);
        assert_eq!(core::mem::size_of::<GpuSg>(), 32);
        assert_eq!(core::mem::size_of::<GpuDir>(), 16);
        assert_eq!(core::mem::size_of::<GpuNdf>(), 48);
        assert_eq!(core::mem::size_of::<DispatchRange>(), 8);
    }
}

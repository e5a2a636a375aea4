//! What a kernel writes per element: one `f32` (eval, integral, inner product) or an RGB triple
//! (the light loop of [`super::Bulk::inner_asg_rgb_sgs`]), with its lanes and how they are stored.

use super::lanes::{store, F};

/// An output element of a [`super::Kernel`].
pub(crate) trait Out: Copy + Send + Sync {
    /// `N` consecutive outputs as lanes.
    type Lanes<const N: usize>;
    /// A value the scalar fallback never keeps (what a kernel without one returns).
    const NAN: Self;
    /// Writes the first `out.len() ≤ N` outputs; a whole block (`out.len() == N`) is stored with a
    /// fixed length (a store of a variable length is a `memcpy` call per block).
    fn put<const N: usize>(v: &Self::Lanes<N>, out: &mut [Self]);
    /// Whether every component is finite (else the scalar path recomputes the element).
    fn is_finite(&self) -> bool;
}

impl Out for f32 {
    type Lanes<const N: usize> = F<N>;
    const NAN: f32 = f32::NAN;
    #[inline(always)]
    fn put<const N: usize>(v: &F<N>, out: &mut [f32]) {
        match <&mut [f32; N]>::try_from(&mut *out) {
            Ok(whole) => *whole = v.0,
            Err(_) => store(*v, out),
        }
    }
    #[inline(always)]
    fn is_finite(&self) -> bool {
        f32::is_finite(*self)
    }
}

impl Out for [f32; 3] {
    type Lanes<const N: usize> = [F<N>; 3];
    const NAN: [f32; 3] = [f32::NAN; 3];
    #[inline(always)]
    fn put<const N: usize>(v: &[F<N>; 3], out: &mut [[f32; 3]]) {
        for (i, o) in out.iter_mut().take(N).enumerate() {
            *o = [v[0].0[i], v[1].0[i], v[2].0[i]];
        }
    }
    #[inline(always)]
    fn is_finite(&self) -> bool {
        self.iter().all(|x| x.is_finite())
    }
}

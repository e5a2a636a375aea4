//! Bulk CPU paths: the ASG operators over slices, vectorised (SSE2, AVX2 + FMA or AVX-512, picked
//! at run time) and spread over all cores with `rayon`. The scalar API of [`crate::math`] stays
//! the one for single calls; these are for millions of values at once.
//!
//! | entry point | what |
//! |---|---|
//! | [`Bulk::eval`] | one lobe at many directions ([`Dirs`]: `[Vec3]` or structure of arrays) |
//! | [`Bulk::eval_each`] | `lobes[i]` at `dirs[i]` |
//! | [`Bulk::integral`] | [`crate::math::integral::integral`] of every lobe, any [`IntegralMethod`](crate::math::integral::IntegralMethod) |
//! | [`Bulk::inner_asg_sg`] | [`crate::math::inner::inner_asg_sg_paper`] (the convolution route) of `asgs[i]` with `sgs[i]` |
//! | [`Bulk::inner_asg_rgb_sgs`] | [`crate::math::inner::inner_asg_rgb_sgs`]: `asgs[i]` against every RGB SG light (the shading's light loop) |
//! | [`Bulk::exp`], [`Bulk::ln`] | the vectorised `exp` and `ln` the kernels use |
//!
//! **Same results as the scalar path**, operation for operation, except that `exp` and `ln` are
//! the vectorised ones of this module, the polynomials use FMA where the CPU has it, and
//! [`Bulk::inner_asg_sg`] computes the convolution route in an algebraically equal form with one
//! `exp` and no `ln` (its module `inner`); the differences are bounded in ulps in
//! `tests/bulk.rs`, the inner product's also against the route in `f64`. Where the scalar function returns an error
//! (or the bulk value is not finite), the element is recomputed by the scalar function, so errors
//! and special values are exactly the scalar path's: the call returns the error of the first
//! failing element (lowest index), and `out` is then only partly written.
//!
//! Inputs are f32 (the device precision). Slices of any length are fine, empty ones included;
//! the outputs and inputs must agree in length ([`crate::Error::Batch`] otherwise). The work is
//! split into chunks of a few thousand elements, so a short slice runs on the calling thread;
//! a longer one runs on rayon's current pool (`pool.install(|| ...)` picks another).

mod eval;
mod exp;
mod inner;
mod integral;
mod lanes;
mod out;
mod shade;

pub use eval::Dirs;

use rayon::prelude::*;

use crate::error::{Error, Result};
use out::Out;

/// The instruction set a [`Bulk`] runs its kernels on. The same Rust source is compiled for
/// each; which one runs is decided at run time, so a build without `-C target-cpu` still uses
/// AVX2 or AVX-512 where the CPU has them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Isa {
    /// What every x86-64 (SSE2) or other target has: 8 lanes as two 4-wide registers, no FMA.
    Baseline,
    /// AVX2 and FMA (x86-64): 8 lanes in one register, fused multiply-adds.
    Avx2Fma,
    /// AVX-512F (x86-64): 16 lanes in one register, fused multiply-adds.
    Avx512,
}

impl Isa {
    /// Every instruction set, slowest first.
    pub const ALL: [Isa; 3] = [Isa::Baseline, Isa::Avx2Fma, Isa::Avx512];

    /// A short name for tables (`"baseline"`, `"avx2+fma"`, `"avx512"`).
    pub fn name(self) -> &'static str {
        match self {
            Isa::Baseline => "baseline",
            Isa::Avx2Fma => "avx2+fma",
            Isa::Avx512 => "avx512",
        }
    }

    /// Whether this CPU can run it (detected once, then cached by `std`).
    pub fn is_available(self) -> bool {
        match self {
            Isa::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2Fma => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => {
                std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The fastest available one (measured: see the README's "Bulk CPU paths").
    pub fn best() -> Isa {
        [Isa::Avx512, Isa::Avx2Fma]
            .into_iter()
            .find(|i| i.is_available())
            .unwrap_or(Isa::Baseline)
    }
}

impl std::str::FromStr for Isa {
    type Err = Error;

    /// The instruction set of a [`Isa::name`], or `"avx2"` for [`Isa::Avx2Fma`] (whether this
    /// CPU has it is [`Bulk::with_isa`]'s question).
    ///
    /// Errors: [`Error::InvalidInput`] for any other name.
    ///
    /// ```
    /// use asg::bulk::Isa;
    ///
    /// assert_eq!("avx2".parse::<Isa>()?, Isa::Avx2Fma);
    /// assert_eq!(Isa::Avx512.name().parse::<Isa>()?, Isa::Avx512);
    /// assert!("neon".parse::<Isa>().is_err());
    /// # Ok::<(), asg::Error>(())
    /// ```
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "avx2" => Ok(Isa::Avx2Fma),
            _ => Isa::ALL.into_iter().find(|i| i.name() == s).ok_or_else(|| {
                let names: Vec<&str> = Isa::ALL.iter().map(|i| i.name()).collect();
                Error::invalid(
                    "isa",
                    format!("unknown instruction set {s:?}; one of {names:?} or \"avx2\""),
                )
            }),
        }
    }
}

/// Runs the bulk kernels on one instruction set. `Bulk::default()` picks [`Isa::best`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Bulk {
    isa: Isa,
}

impl Default for Bulk {
    fn default() -> Self {
        Self { isa: Isa::best() }
    }
}

impl Bulk {
    /// The bulk kernels on [`Isa::best`].
    pub fn new() -> Self {
        Self::default()
    }

    /// The bulk kernels on a chosen instruction set (to compare them, or to get the same bits on
    /// every machine with [`Isa::Baseline`]).
    ///
    /// Errors: [`Error::InvalidInput`] when this CPU lacks it.
    pub fn with_isa(isa: Isa) -> Result<Self> {
        if isa.is_available() {
            Ok(Self { isa })
        } else {
            Err(Error::invalid(
                "isa",
                format!("{} is not supported by this CPU", isa.name()),
            ))
        }
    }

    /// The instruction set the kernels run on.
    pub fn isa(&self) -> Isa {
        self.isa
    }

    /// Fills `out` with `k`'s values, in parallel chunks, then replaces every non-finite value by
    /// the scalar path's result (for kernels with [`Kernel::FALLBACK`]); returns the error of the
    /// first element whose scalar result is an error.
    fn run<O: Out, K: Kernel<O>>(&self, k: &K, out: &mut [O]) -> Result<()> {
        let isa = self.isa;
        let task = |start: usize, chunk: &mut [O]| -> Option<(usize, Error)> {
            dispatch(isa, k, start, chunk);
            // The whole chunk checked first without an early exit (which vectorises).
            if K::FALLBACK && !chunk.iter().fold(true, |ok, v| ok & v.is_finite()) {
                for (j, v) in chunk.iter_mut().enumerate() {
                    if !v.is_finite() {
                        match k.scalar(start + j) {
                            Ok(x) => *v = x,
                            Err(e) => return Some((start + j, e)),
                        }
                    }
                }
            }
            None
        };
        let size = k.chunk();
        let first = if out.len() <= size {
            task(0, out)
        } else {
            out.par_chunks_mut(size)
                .enumerate()
                .filter_map(|(c, chunk)| task(c * size, chunk))
                .min_by_key(|(i, _)| *i)
        };
        first.map_or(Ok(()), |(_, e)| Err(e))
    }
}

/// One bulk operator: how to compute `N` consecutive outputs (of type `O`) as lanes.
trait Kernel<O: Out = f32>: Sync {
    /// Elements per parallel task (a few tens of microseconds of work, so that rayon's overhead
    /// stays small and a short slice stays on the calling thread).
    const CHUNK: usize;
    /// Whether [`drive`] computes two blocks per step (two independent dependency chains in
    /// flight, for kernels short enough that this spills nothing).
    const PAIRS: bool = false;
    /// Whether non-finite values are recomputed by [`Kernel::scalar`] (operators that return
    /// errors); the others pass them on as the scalar path does.
    const FALLBACK: bool = false;
    /// Elements per parallel task for this call ([`Kernel::CHUNK`] unless the work per element
    /// depends on the call's inputs).
    fn chunk(&self) -> usize {
        Self::CHUNK
    }
    /// Outputs `at .. at + N` (lanes past the end of the inputs are computed from padding and
    /// dropped).
    fn block<const N: usize, const FMA: bool>(&self, at: usize) -> O::Lanes<N>;
    /// The scalar path's result for element `i`.
    fn scalar(&self, _i: usize) -> Result<O> {
        Ok(O::NAN)
    }
}

/// Runs `k` over `out` (outputs `start ..`) in blocks of `N` lanes: whole blocks stored with a
/// fixed length ([`Out::put`]), then the rest.
#[inline(always)]
fn drive<O: Out, K: Kernel<O>, const N: usize, const FMA: bool>(
    k: &K,
    start: usize,
    out: &mut [O],
) {
    let whole = out.len() / N * N;
    let (head, rest) = out.split_at_mut(whole);
    let pairs = if K::PAIRS { whole / (2 * N) * 2 * N } else { 0 };
    let (two, one) = head.split_at_mut(pairs);
    for (b, o) in two.chunks_exact_mut(2 * N).enumerate() {
        let at = start + b * 2 * N;
        let (v0, v1) = (k.block::<N, FMA>(at), k.block::<N, FMA>(at + N));
        let (o0, o1) = o.split_at_mut(N);
        O::put(&v0, o0);
        O::put(&v1, o1);
    }
    for (b, o) in one.chunks_exact_mut(N).enumerate() {
        O::put(&k.block::<N, FMA>(start + pairs + b * N), o);
    }
    if !rest.is_empty() {
        O::put(&k.block::<N, FMA>(start + whole), rest);
    }
}

fn dispatch<O: Out, K: Kernel<O>>(isa: Isa, k: &K, start: usize, out: &mut [O]) {
    match isa {
        Isa::Baseline => drive::<O, K, 8, false>(k, start, out),
        // SAFETY: a `Bulk` holds `Avx2Fma` / `Avx512` only after `Isa::is_available` said yes.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2Fma => unsafe { x86::avx2(k, start, out) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as above, `Avx512` only after `Isa::is_available` said yes.
        Isa::Avx512 => unsafe { x86::avx512(k, start, out) },
        #[cfg(not(target_arch = "x86_64"))]
        _ => drive::<O, K, 8, false>(k, start, out),
    }
}

/// The kernels compiled for AVX2 + FMA and AVX-512: `drive` inlined into a function with those
/// target features, so LLVM vectorises the lane loops for them.
#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{drive, Kernel, Out};

    #[target_feature(enable = "avx2,fma")]
    pub(super) fn avx2<O: Out, K: Kernel<O>>(k: &K, start: usize, out: &mut [O]) {
        drive::<O, K, 8, true>(k, start, out)
    }

    #[target_feature(enable = "avx512f,avx2,fma")]
    pub(super) fn avx512<O: Out, K: Kernel<O>>(k: &K, start: usize, out: &mut [O]) {
        drive::<O, K, 16, true>(k, start, out)
    }
}

/// Checks that every input has `out`'s length.
fn same_len(op: &str, inputs: &[(&str, usize)], out: usize) -> Result<()> {
    match inputs.iter().find(|(_, n)| *n != out) {
        None => Ok(()),
        Some((name, n)) => Err(Error::Batch(format!(
            "{op}: {name} has {n} elements but out has {out}; the slices must have equal lengths"
        ))),
    }
}

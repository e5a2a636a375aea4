//! Bulk ASG evaluation (paper Eq. 1, docs/math.md §1.1, §8.4–8.5): the lane twin of
//! [`crate::math::lobe::asg_eval`], the same operations in the same order with the vectorised
//! `exp`.

use super::exp::{exp, ln};
use core::mem::MaybeUninit;

use super::lanes::{block, deinterleave3, flat, load, transpose, F};
use super::{same_len, Bulk, Kernel};
use crate::error::Result;
use crate::math::{Asg, Vec3};

/// Directions for [`Bulk::eval`] and [`Bulk::eval_each`]: unit vectors as an array of
/// [`Vec3`], or as a structure of arrays (three slices of equal length, which load 8 or 16
/// lanes at a time instead of gathering them).
#[derive(Clone, Copy, Debug)]
pub enum Dirs<'a> {
    /// An array of vectors.
    Vec3(&'a [Vec3<f32>]),
    /// A structure of arrays: direction `i` is `(x[i], y[i], z[i])`.
    Soa {
        /// The x components.
        x: &'a [f32],
        /// The y components.
        y: &'a [f32],
        /// The z components.
        z: &'a [f32],
    },
}

impl<'a> From<&'a [Vec3<f32>]> for Dirs<'a> {
    fn from(d: &'a [Vec3<f32>]) -> Self {
        Dirs::Vec3(d)
    }
}

impl<'a> Dirs<'a> {
    /// The structure of arrays `(x[i], y[i], z[i])` ([`Dirs::Soa`]).
    pub fn soa(x: &'a [f32], y: &'a [f32], z: &'a [f32]) -> Self {
        Dirs::Soa { x, y, z }
    }

    /// Checks the component slices against each other and the directions against `out`.
    fn check(&self, op: &str, out: usize) -> Result<()> {
        match *self {
            Dirs::Vec3(d) => same_len(op, &[("dirs", d.len())], out),
            Dirs::Soa { x, y, z } => same_len(
                op,
                &[
                    ("dirs.x", x.len()),
                    ("dirs.y", y.len()),
                    ("dirs.z", z.len()),
                ],
                out,
            ),
        }
    }
}

/// A source of direction lanes (one type per layout, so that each kernel is compiled for one
/// layout: a `match` on [`Dirs`] inside the block loop merged the two layouts' lanes into scalars
/// rebuilt through the stack).
trait DirLanes: Sync {
    /// Directions `at .. at + N` (repeating or padding past the end), for the kernels of `FMA`.
    fn lanes<const N: usize, const FMA: bool>(&self, at: usize) -> [F<N>; 3];
}

/// [`Dirs::Vec3`].
struct Aos<'a>(&'a [Vec3<f32>]);

impl DirLanes for Aos<'_> {
    /// With FMA at 8 lanes (AVX2), [`super::lanes::x86::deinterleave3`]'s AVX shuffles.
    #[inline(always)]
    fn lanes<const N: usize, const FMA: bool>(&self, at: usize) -> [F<N>; 3] {
        let mut pad = MaybeUninit::uninit();
        let s = flat::<_, N>(block(self.0, at, &mut pad));
        #[cfg(target_arch = "x86_64")]
        if N == 8 && FMA {
            // SAFETY: `N == 8` with `FMA` is only the AVX2 + FMA instantiation, which runs only
            // where the CPU has them ([`super::dispatch`]); `[F<8>; 3]` is `[F<N>; 3]`.
            return unsafe {
                core::mem::transmute_copy::<[F<8>; 3], [F<N>; 3]>(
                    &super::lanes::x86::deinterleave3(s),
                )
            };
        }
        deinterleave3(s)
    }
}

/// [`Dirs::Soa`].
struct Soa<'a>([&'a [f32]; 3]);

impl DirLanes for Soa<'_> {
    #[inline(always)]
    fn lanes<const N: usize, const FMA: bool>(&self, at: usize) -> [F<N>; 3] {
        self.0.map(|c| load(c, at, 0.0))
    }
}

/// The lanes of `N` ASGs: frame axes, bandwidths and `log c`.
pub(crate) struct LobeLanes<const N: usize> {
    pub axes: [[F<N>; 3]; 3],
    pub lambda: F<N>,
    pub mu: F<N>,
    pub log_c: F<N>,
}

impl<const N: usize> LobeLanes<N> {
    /// The same lobe in every lane.
    #[inline(always)]
    pub fn splat(g: &Asg<f32>) -> Self {
        let f = g.frame();
        Self {
            axes: [splat3(f.x()), splat3(f.y()), splat3(f.z())],
            lambda: F::splat(g.lambda()),
            mu: F::splat(g.mu()),
            log_c: F::splat(g.log_c()),
        }
    }

    /// `lobes[at ..]` (repeating the last one past the end), for the kernels of `FMA`.
    ///
    /// With FMA at 8 lanes (AVX2: the one such instantiation), the transpose is
    /// [`super::lanes::x86::transpose8`]'s AVX shuffles: the generic one came out as scalar
    /// loads and inserts through the stack there (one core, element-wise eval: 5.8 ns per
    /// element with SSE shuffles, 4.4 with these). The SSE2 baseline keeps the generic one (SSE
    /// shuffles made its integral `simple` 3.2 → 11.6 ns per element, through the stack).
    #[inline(always)]
    pub fn gather<const FMA: bool>(lobes: &[Asg<f32>], at: usize) -> Self {
        let mut pad = MaybeUninit::uninit();
        let s = flat(block::<N, _>(lobes, at, &mut pad));
        #[cfg(target_arch = "x86_64")]
        let t = if N == 8 && FMA {
            // SAFETY: `N == 8` with `FMA` is only the AVX2 + FMA instantiation, which runs only
            // where the CPU has them ([`super::dispatch`]); `[F<8>; 12]` is `[F<N>; 12]`.
            unsafe {
                let t = super::lanes::x86::transpose8::<12>(s, 12, 0);
                core::mem::transmute_copy::<[F<8>; 12], [F<N>; 12]>(&t)
            }
        } else {
            transpose::<N, 12>(s)
        };
        #[cfg(not(target_arch = "x86_64"))]
        let t = transpose::<N, 12>(s);
        let [xx, xy, xz, yx, yy, yz, zx, zy, zz, lambda, mu, log_c] = t;
        Self {
            axes: [[xx, xy, xz], [yx, yy, yz], [zx, zy, zz]],
            lambda,
            mu,
            log_c,
        }
    }

    /// The same lobes with other bandwidths and `log c` (what an operator makes of them).
    #[inline(always)]
    pub fn with(self, lambda: F<N>, mu: F<N>, log_c: F<N>) -> Self {
        Self {
            lambda,
            mu,
            log_c,
            ..self
        }
    }
}

/// A vector in every lane.
#[inline(always)]
pub(crate) fn splat3<const N: usize>(a: Vec3<f32>) -> [F<N>; 3] {
    [F::splat(a.x), F::splat(a.y), F::splat(a.z)]
}

/// `v · a` in the order of [`Vec3::dot`].
#[inline(always)]
pub(crate) fn dot<const N: usize>(v: &[F<N>; 3], a: &[F<N>; 3]) -> F<N> {
    v[0] * a[0] + v[1] * a[1] + v[2] * a[2]
}

/// The lane twin of [`crate::math::lobe::asg_eval`]: `exp(log c − λ (v·x)² − μ (v·y)²) ·
/// max(v·z, 0)`, exactly 0 where `max(v·z, 0) = 0` (NaN directions included, as there).
#[inline(always)]
pub(crate) fn asg_eval<const N: usize, const FMA: bool>(g: &LobeLanes<N>, v: &[F<N>; 3]) -> F<N> {
    let [x, y, z] = &g.axes;
    let (lx, ly, lz) = (dot(v, x), dot(v, y), dot(v, z));
    let smooth = lz.max0();
    let arg = g.log_c - g.lambda * lx * lx - g.mu * ly * ly;
    let value = smooth.gt(0.0).select(exp::<N, FMA>(arg) * smooth, 0.0);
    // The scalar twin's fallback where exp(arg) alone overflowed: exp(arg + ln smooth).
    let inf = value.abs().eq(f32::INFINITY);
    if inf.any() {
        inf.select(exp::<N, FMA>(arg + ln::<N, FMA>(smooth)), value)
    } else {
        value
    }
}

/// A source of lobe lanes (one type per source, as [`DirLanes`]).
trait LobeSource: Sync {
    /// Lobes `at .. at + N`, for the kernels of `FMA`.
    fn lanes<const N: usize, const FMA: bool>(&self, at: usize) -> LobeLanes<N>;
}

/// One lobe for every direction.
struct One<'a>(&'a Asg<f32>);

impl LobeSource for One<'_> {
    #[inline(always)]
    fn lanes<const N: usize, const FMA: bool>(&self, _at: usize) -> LobeLanes<N> {
        LobeLanes::splat(self.0)
    }
}

/// One lobe per direction.
struct Each<'a>(&'a [Asg<f32>]);

impl LobeSource for Each<'_> {
    #[inline(always)]
    fn lanes<const N: usize, const FMA: bool>(&self, at: usize) -> LobeLanes<N> {
        LobeLanes::gather::<FMA>(self.0, at)
    }
}

struct Eval<L, D> {
    lobes: L,
    dirs: D,
}

impl<L: LobeSource, D: DirLanes> Kernel for Eval<L, D> {
    const CHUNK: usize = 1 << 14;
    /// Two blocks per step.
    const PAIRS: bool = true;
    #[inline(always)]
    fn block<const N: usize, const FMA: bool>(&self, at: usize) -> F<N> {
        asg_eval::<N, FMA>(
            &self.lobes.lanes::<N, FMA>(at),
            &self.dirs.lanes::<N, FMA>(at),
        )
    }
}

impl Bulk {
    /// [`Eval`] of `lobes` at `dirs`, compiled for `dirs`' layout.
    fn eval_from<L: LobeSource>(&self, lobes: L, dirs: Dirs<'_>, out: &mut [f32]) -> Result<()> {
        match dirs {
            Dirs::Vec3(d) => self.run(
                &Eval {
                    lobes,
                    dirs: Aos(d),
                },
                out,
            ),
            Dirs::Soa { x, y, z } => self.run(
                &Eval {
                    lobes,
                    dirs: Soa([x, y, z]),
                },
                out,
            ),
        }
    }

    /// `out[i] = lobe.eval(dirs[i])` ([`Asg::eval`]) for every direction.
    ///
    /// Errors: [`crate::Error::Batch`] when the slices differ in length.
    pub fn eval(&self, lobe: &Asg<f32>, dirs: Dirs<'_>, out: &mut [f32]) -> Result<()> {
        dirs.check("bulk eval", out.len())?;
        self.eval_from(One(lobe), dirs, out)
    }

    /// `out[i] = lobes[i].eval(dirs[i])` ([`Asg::eval`]), element-wise.
    ///
    /// Errors: [`crate::Error::Batch`] when the slices differ in length.
    pub fn eval_each(&self, lobes: &[Asg<f32>], dirs: Dirs<'_>, out: &mut [f32]) -> Result<()> {
        dirs.check("bulk eval_each", out.len())?;
        same_len("bulk eval_each", &[("lobes", lobes.len())], out.len())?;
        self.eval_from(Each(lobes), dirs, out)
    }
}

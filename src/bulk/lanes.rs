//! `N` f32 lanes as plain arrays, with the handful of element-wise operations the bulk kernels
//! need. Every operation is a fixed-length loop over `[f32; N]` with no branches and no calls,
//! which LLVM turns into vector instructions of whatever width the enclosing function is compiled
//! for: SSE2 in the x86-64 baseline, AVX2 + FMA or AVX-512 inside the `#[target_feature]`
//! entry points of [`super::dispatch`]. (An intrinsics crate such as `wide` fixes the width when
//! *it* is compiled, from `-C target-cpu`, so a build without that flag would stay on SSE2.)
//!
//! Masks are all-ones / all-zeros lanes; selects replace branches, so NaN lanes follow IEEE comparisons
//! (every comparison with NaN is false).

use core::mem::MaybeUninit;
use core::ops::{Add, Div, Mul, Neg, Sub};

/// `N` f32 lanes.
#[derive(Clone, Copy, Debug)]
pub(crate) struct F<const N: usize>(pub [f32; N]);

/// `N` u32 lanes (the bit patterns of [`F`], for the exponent tricks of `exp` and `ln`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct U<const N: usize>(pub [u32; N]);

/// `N` lane conditions, each all ones (true) or all zeros (false) as in a vector compare (a
/// `[bool; N]` kept across the kernels' `if mask.any()` branches was rebuilt lane by lane).
#[derive(Clone, Copy, Debug)]
pub(crate) struct M<const N: usize>(pub [u32; N]);

/// The mask lane of a condition.
#[inline(always)]
fn lane(c: bool) -> u32 {
    (c as u32).wrapping_neg()
}

macro_rules! lanewise {
    ($n:ident, |$i:ident| $e:expr) => {{
        let mut r = [Default::default(); $n];
        for $i in 0..$n {
            r[$i] = $e;
        }
        r
    }};
}

macro_rules! binary {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const N: usize> $tr for F<N> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                F(lanewise!(N, |i| self.0[i] $op o.0[i]))
            }
        }
        impl<const N: usize> $tr<f32> for F<N> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: f32) -> Self {
                F(lanewise!(N, |i| self.0[i] $op o))
            }
        }
    };
}
binary!(Add, add, +);
binary!(Sub, sub, -);
binary!(Mul, mul, *);
binary!(Div, div, /);

impl<const N: usize> Neg for F<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        F(lanewise!(N, |i| -self.0[i]))
    }
}

macro_rules! compare {
    ($f:ident, $op:tt) => {
        #[doc = concat!("Lane-wise `self ", stringify!($op), " o` (false on NaN).")]
        #[inline(always)]
        pub fn $f(self, o: impl Into<F<N>>) -> M<N> {
            let o = o.into();
            M(lanewise!(N, |i| lane(self.0[i] $op o.0[i])))
        }
    };
}

impl<const N: usize> From<f32> for F<N> {
    #[inline(always)]
    fn from(x: f32) -> Self {
        F([x; N])
    }
}

impl<const N: usize> F<N> {
    /// Every lane `x`.
    #[inline(always)]
    pub fn splat(x: f32) -> Self {
        F([x; N])
    }
    compare!(lt, <);
    compare!(gt, >);
    compare!(ge, >=);
    compare!(eq, ==);

    /// `self · m + a`, fused (one rounding) when `FMA` (only instantiated where the target has
    /// FMA instructions; elsewhere `mul_add` would be a libm call), else two roundings.
    #[inline(always)]
    pub fn mul_add<const FMA: bool>(self, m: impl Into<F<N>>, a: impl Into<F<N>>) -> Self {
        let (m, a) = (m.into(), a.into());
        if FMA {
            F(lanewise!(N, |i| self.0[i].mul_add(m.0[i], a.0[i])))
        } else {
            self * m + a
        }
    }
    /// Lane-wise square root (correctly rounded, as `f32::sqrt`).
    #[inline(always)]
    pub fn sqrt(self) -> Self {
        F(lanewise!(N, |i| self.0[i].sqrt()))
    }
    /// Lane-wise `|x|`.
    #[inline(always)]
    pub fn abs(self) -> Self {
        self.bits().and(0x7fff_ffff).to_f32()
    }
    /// `f32::max(self, 0)`: NaN and `−0` lanes give `+0`, as the scalar code's `x.max(0)`.
    #[inline(always)]
    pub fn max0(self) -> Self {
        self.gt(0.0).select(self, F::splat(0.0))
    }
    /// NaN lanes.
    #[inline(always)]
    pub fn is_nan(self) -> M<N> {
        M(lanewise!(N, |i| lane(self.0[i].is_nan())))
    }
    /// Finite lanes (not NaN, not ±∞).
    #[inline(always)]
    pub fn is_finite(self) -> M<N> {
        self.abs().lt(f32::INFINITY)
    }
    /// The bit patterns.
    #[inline(always)]
    pub fn bits(self) -> U<N> {
        U(lanewise!(N, |i| self.0[i].to_bits()))
    }
}

impl<const N: usize> U<N> {
    /// The f32 values with these bit patterns.
    #[inline(always)]
    pub fn to_f32(self) -> F<N> {
        F(lanewise!(N, |i| f32::from_bits(self.0[i])))
    }
    /// Wrapping `self + o` (as `i32` or `u32`: the same bits).
    #[inline(always)]
    pub fn add(self, o: u32) -> Self {
        U(lanewise!(N, |i| self.0[i].wrapping_add(o)))
    }
    /// Wrapping `self + o`, lane by lane.
    #[inline(always)]
    pub fn add_lanes(self, o: Self) -> Self {
        U(lanewise!(N, |i| self.0[i].wrapping_add(o.0[i])))
    }
    /// Wrapping `self − o`.
    #[inline(always)]
    pub fn sub(self, o: Self) -> Self {
        U(lanewise!(N, |i| self.0[i].wrapping_sub(o.0[i])))
    }
    /// `self & m`.
    #[inline(always)]
    pub fn and(self, m: u32) -> Self {
        U(lanewise!(N, |i| self.0[i] & m))
    }
    /// `self | m`.
    #[inline(always)]
    pub fn or(self, m: u32) -> Self {
        U(lanewise!(N, |i| self.0[i] | m))
    }
    /// Logical shift left by `s < 32`.
    #[inline(always)]
    pub fn shl(self, s: u32) -> Self {
        U(lanewise!(N, |i| self.0[i] << s))
    }
    /// Arithmetic (sign-extending) shift right by `s < 32`, reading the lanes as `i32`.
    #[inline(always)]
    pub fn sar(self, s: u32) -> Self {
        U(lanewise!(N, |i| ((self.0[i] as i32) >> s) as u32))
    }
    /// Logical shift right by `s < 32`.
    #[inline(always)]
    pub fn shr(self, s: u32) -> Self {
        U(lanewise!(N, |i| self.0[i] >> s))
    }
    /// The lanes as `i32`, converted to f32 (exact for `|x| < 2^24`).
    #[inline(always)]
    pub fn i32_to_f32(self) -> F<N> {
        F(lanewise!(N, |i| self.0[i] as i32 as f32))
    }
}

impl<const N: usize> M<N> {
    /// Lane-wise `if self { a } else { b }`.
    #[inline(always)]
    pub fn select<V: Into<F<N>>>(self, a: F<N>, b: V) -> F<N> {
        let b = b.into();
        F(lanewise!(N, |i| f32::from_bits(
            (self.0[i] & a.0[i].to_bits()) | (!self.0[i] & b.0[i].to_bits())
        )))
    }
    /// Lane-wise `self && o`.
    #[inline(always)]
    pub fn and(self, o: Self) -> Self {
        M(lanewise!(N, |i| self.0[i] & o.0[i]))
    }
    /// Lane-wise `self || o`.
    #[inline(always)]
    pub fn or(self, o: Self) -> Self {
        M(lanewise!(N, |i| self.0[i] | o.0[i]))
    }
    /// Lane-wise `!self`.
    #[inline(always)]
    pub fn not(self) -> Self {
        M(lanewise!(N, |i| !self.0[i]))
    }
    /// True when any lane is set.
    #[inline(always)]
    pub fn any(self) -> bool {
        let mut r = 0;
        for i in 0..N {
            r |= self.0[i];
        }
        r != 0
    }
}

/// Reads `N` consecutive values from `src[at..]`, padding past the end with `pad`.
#[inline(always)]
pub(crate) fn load<const N: usize>(src: &[f32], at: usize, pad: f32) -> F<N> {
    let s = &src[at.min(src.len())..];
    if s.len() >= N {
        let mut r = [0.0; N];
        r.copy_from_slice(&s[..N]);
        F(r)
    } else {
        let mut r = [pad; N];
        r[..s.len()].copy_from_slice(s);
        F(r)
    }
}

/// `src[at .. at + N]`, or where fewer are left, `pad` filled with them and then the last one
/// repeated (`src` not empty). One path for the lanes that follow (a kernel that computed its lanes on two paths,
/// whole block and tail, had them merged lane by lane through the stack).
#[inline(always)]
pub(crate) fn block<'a, const N: usize, T: Copy>(
    src: &'a [T],
    at: usize,
    pad: &'a mut MaybeUninit<[T; N]>,
) -> &'a [T; N] {
    match src.get(at..at + N) {
        Some(s) => s.try_into().expect("a slice of N"),
        None => {
            let last = src.len() - 1;
            pad.write(core::array::from_fn(|i| src[(at + i).min(last)]))
        }
    }
}

/// `f(&b[i])` for `N` lanes.
#[inline(always)]
pub(crate) fn lanes_of<const N: usize, T>(b: &[T; N], f: impl Fn(&T) -> f32) -> F<N> {
    F(lanewise!(N, |i| f(&b[i])))
}

/// Types whose values are `K` f32 and nothing else, in the order of [`flat`]'s reads.
///
/// # Safety
/// The type must be `repr(C)` (or `repr(transparent)`) over exactly `K` f32 fields (nested
/// `repr(C)` structs of f32 included) with no padding, so that `size_of` is `4 K` and its
/// alignment is f32's.
pub(crate) unsafe trait Flat: Copy {
    /// The number of f32 in one value.
    const K: usize;
}

// SAFETY: `Vec3<f32>` is `repr(C)` over `x, y, z: f32`.
unsafe impl Flat for crate::math::Vec3<f32> {
    const K: usize = 3;
}

// SAFETY: `Asg<f32>` is `repr(C)` over a `repr(C)` `Frame<f32>` (three `repr(C)` `Vec3<f32>`)
// and `lambda, mu, log_c: f32`.
unsafe impl Flat for crate::math::Asg<f32> {
    const K: usize = 12;
}

// SAFETY: `Sg<f32>` is `repr(C)` over a `repr(C)` `Vec3<f32>` and `nu, log_c: f32`.
unsafe impl Flat for crate::math::Sg<f32> {
    const K: usize = 5;
}

/// The f32 of `b` in memory order (`T::K · N` of them).
#[inline(always)]
pub(crate) fn flat<T: Flat, const N: usize>(b: &[T; N]) -> &[f32] {
    const { assert!(size_of::<T>() == 4 * T::K && align_of::<T>() == 4) };
    // SAFETY: `T: Flat` is `T::K` f32 with no padding (size and alignment asserted above), so
    // `b` is `T::K · N` initialised f32 at the same address, borrowed for the same lifetime.
    unsafe { core::slice::from_raw_parts(b.as_ptr().cast::<f32>(), T::K * N) }
}

/// `s = [x0, y0, z0, x1, …]` (`3N` values) as lanes of x, y and z, without a load per lane.
///
/// 16 lanes (AVX-512): three contiguous loads, then lanes picked at constant indices, which
/// LLVM turns into two-source permutes (`vpermt2ps`, two per component). 4 or 8 lanes (SSE2,
/// AVX2): each group of 4 lanes deinterleaves its own 12 values, read as three 16-byte loads
/// (`vinsertf128` pairs them into 8-lane registers), by five in-lane two-source shuffles
/// (`shufps` / `vshufps`); the 16-lane picks compile on AVX2 to a cross-lane `vpermps` per
/// source register and component plus blends, twice the shuffles.
#[inline(always)]
pub(crate) fn deinterleave3<const N: usize>(s: &[f32]) -> [F<N>; 3] {
    if N % 4 != 0 || N > 8 {
        let v: [F<N>; 3] = [load(s, 0, 0.0), load(s, N, 0.0), load(s, 2 * N, 0.0)];
        let pick = |k: usize| v[k / N].0[k % N];
        return core::array::from_fn(|c| F(core::array::from_fn(|i| pick(3 * i + c))));
    }
    let s = &s[..3 * N];
    // Lane 4g + t of m[k]: value 4k + t of group g (values 12g .. 12g + 12).
    let m: [F<N>; 3] =
        core::array::from_fn(|k| F(core::array::from_fn(|l| s[12 * (l / 4) + 4 * k + l % 4])));
    // Within each group of 4 lanes, [a[i], a[j], b[k], b[l]] (a `shufps` of a and b).
    let shuf = |a: F<N>, b: F<N>, [i, j, k, l]: [usize; 4]| {
        F(lanewise!(N, |q| {
            let g = q - q % 4;
            match q % 4 {
                0 => a.0[g + i],
                1 => a.0[g + j],
                2 => b.0[g + k],
                _ => b.0[g + l],
            }
        }))
    };
    // Per group: m0 = x0 y0 z0 x1, m1 = y1 z1 x2 y2, m2 = z2 x3 y3 z3.
    let xy = shuf(m[1], m[2], [2, 3, 1, 2]); // x2 y2 x3 y3
    let yz = shuf(m[0], m[1], [1, 2, 0, 1]); // y0 z0 y1 z1
    [
        shuf(m[0], xy, [0, 3, 0, 2]), // x0 x1 x2 x3
        shuf(yz, xy, [0, 2, 1, 3]),   // y0 y1 y2 y3
        shuf(yz, m[2], [1, 3, 0, 3]), // z0 z1 z2 z3
    ]
}

/// `s = N` records of `W` f32 (`W` and `N` multiples of 4) as `W` lanes of their fields: each
/// 4-lane group of a register is one 16-byte load (`vinsertf128` / `vinsertf32x4`), then a
/// 4 × 4 transpose within each group by two-source shuffles (`vunpcklps`, `vunpckhps`,
/// `vmovlhps`, `vmovhlps` or their 256/512-bit forms), instead of one load per lane.
#[inline(always)]
pub(crate) fn transpose<const N: usize, const W: usize>(s: &[f32]) -> [F<N>; W] {
    const { assert!(N % 4 == 0 && W % 4 == 0) };
    let s = &s[..W * N];
    // Lane 4k + t of z(q, j): field 4q + t of record j + 4k.
    let z = |q: usize, j: usize| -> F<N> {
        F(core::array::from_fn(|l| {
            s[W * (j + 4 * (l / 4)) + 4 * q + l % 4]
        }))
    };
    // Within each group of 4 lanes: [a0 b0 a1 b1], [a2 b2 a3 b3], [a0 a1 b0 b1], [a2 a3 b2 b3].
    let lo = |a: F<N>, b: F<N>| {
        F(lanewise!(N, |l| if l % 2 == 0 {
            a.0[l - l % 4 + l % 4 / 2]
        } else {
            b.0[l - l % 4 + l % 4 / 2]
        }))
    };
    let hi = |a: F<N>, b: F<N>| {
        F(lanewise!(N, |l| if l % 2 == 0 {
            a.0[l - l % 4 + 2 + l % 4 / 2]
        } else {
            b.0[l - l % 4 + 2 + l % 4 / 2]
        }))
    };
    let lo64 = |a: F<N>, b: F<N>| {
        F(lanewise!(N, |l| if l % 4 < 2 {
            a.0[l]
        } else {
            b.0[l - 2]
        }))
    };
    let hi64 = |a: F<N>, b: F<N>| {
        F(lanewise!(N, |l| if l % 4 < 2 {
            a.0[l + 2]
        } else {
            b.0[l]
        }))
    };
    let mut out = [F::splat(0.0); W];
    for q in 0..W / 4 {
        let [a, b, c, d] = [z(q, 0), z(q, 1), z(q, 2), z(q, 3)];
        let (t0, t1, t2, t3) = (lo(a, b), lo(c, d), hi(a, b), hi(c, d));
        out[4 * q] = lo64(t0, t1);
        out[4 * q + 1] = hi64(t0, t1);
        out[4 * q + 2] = lo64(t2, t3);
        out[4 * q + 3] = hi64(t2, t3);
    }
    out
}

/// Writes the first `out.len() ≤ N` lanes.
#[inline(always)]
pub(crate) fn store<const N: usize>(v: F<N>, out: &mut [f32]) {
    let n = out.len();
    out.copy_from_slice(&v.0[..n]);
}

/// The 8-lane shuffles of the AVX2 kernels, written with AVX intrinsics: for 8 lanes the
/// generic lane code of [`deinterleave3`] and [`transpose`] came out as 128-bit halves,
/// `vinsertps` chains and scalar loads through the stack (one core, one lobe × `[Vec3]`
/// directions and element-wise eval). Each 8-lane register is two 16-byte loads
/// (`vinsertf128`), then in-lane two-source shuffles. The kernels pick them where `N == 8` and
/// `FMA` (the AVX2 instantiation, [`super::dispatch`]'s one with 8 lanes and FMA).
#[cfg(target_arch = "x86_64")]
pub(crate) mod x86 {
    use super::F;
    use core::arch::x86_64::{
        __m256, _mm256_castps128_ps256, _mm256_insertf128_ps, _mm256_shuffle_ps,
        _mm256_unpackhi_ps, _mm256_unpacklo_ps, _mm_loadu_ps,
    };

    /// The lanes of an AVX register.
    #[inline(always)]
    fn lanes(v: __m256) -> F<8> {
        // SAFETY: `__m256` is 8 f32, as `[f32; 8]`; a by-value transmute.
        F(unsafe { core::mem::transmute::<__m256, [f32; 8]>(v) })
    }

    /// `s[lo .. lo + 4]` in the low half and `s[hi .. hi + 4]` in the high half.
    ///
    /// # Safety
    /// The CPU has AVX.
    #[inline]
    #[target_feature(enable = "avx")]
    unsafe fn pair(s: &[f32], lo: usize, hi: usize) -> __m256 {
        let (a, b): (&[f32; 4], &[f32; 4]) = (
            s[lo..lo + 4].try_into().expect("4 values"),
            s[hi..hi + 4].try_into().expect("4 values"),
        );
        // SAFETY: `a` and `b` are 4 readable f32 each (unaligned loads); AVX by the contract.
        unsafe {
            _mm256_insertf128_ps(
                _mm256_castps128_ps256(_mm_loadu_ps(a.as_ptr())),
                _mm_loadu_ps(b.as_ptr()),
                1,
            )
        }
    }

    /// [`super::deinterleave3`] for 8 lanes: `s = [x0, y0, z0, x1, …]` (24 values) as lanes of
    /// x, y and z, by six 16-byte loads and five `vshufps`.
    ///
    /// # Safety
    /// The CPU has AVX.
    #[inline]
    #[target_feature(enable = "avx")]
    pub(crate) unsafe fn deinterleave3(s: &[f32]) -> [F<8>; 3] {
        // SAFETY: AVX by the contract (`pair` and the shuffles).
        unsafe {
            // Per half: m0 = x0 y0 z0 x1, m1 = y1 z1 x2 y2, m2 = z2 x3 y3 z3.
            let (m0, m1, m2) = (pair(s, 0, 12), pair(s, 4, 16), pair(s, 8, 20));
            // `_mm256_shuffle_ps(a, b, [i, j, k, l])` = a[i] a[j] b[k] b[l] per half.
            let xy = _mm256_shuffle_ps::<0b10_01_11_10>(m1, m2); // x2 y2 x3 y3
            let yz = _mm256_shuffle_ps::<0b01_00_10_01>(m0, m1); // y0 z0 y1 z1
            [
                lanes(_mm256_shuffle_ps::<0b10_00_11_00>(m0, xy)), // x0 x1 x2 x3
                lanes(_mm256_shuffle_ps::<0b11_01_10_00>(yz, xy)), // y0 y1 y2 y3
                lanes(_mm256_shuffle_ps::<0b11_00_11_01>(yz, m2)), // z0 z1 z2 z3
            ]
        }
    }

    /// Fields `offset .. offset + W` (`W` a multiple of 4) of 8 records of `stride` f32 at `s`,
    /// as 8 lanes each: per 4 fields, records `r` and `r + 4` paired in one register, then a
    /// 4 × 4 transpose within each half (`vunpcklps`, `vunpckhps`, two `vshufps`).
    ///
    /// # Safety
    /// The CPU has AVX.
    #[inline]
    #[target_feature(enable = "avx")]
    pub(crate) unsafe fn transpose8<const W: usize>(
        s: &[f32],
        stride: usize,
        offset: usize,
    ) -> [F<8>; W] {
        assert!(W % 4 == 0 && offset + W <= stride && s.len() >= 8 * stride);
        let mut out = [F([0.0; 8]); W];
        for q in 0..W / 4 {
            let at = |r: usize| stride * r + offset + 4 * q;
            // SAFETY: AVX by the contract.
            unsafe {
                let (a, b) = (pair(s, at(0), at(4)), pair(s, at(1), at(5)));
                let (c, d) = (pair(s, at(2), at(6)), pair(s, at(3), at(7)));
                let (t0, t1) = (_mm256_unpacklo_ps(a, b), _mm256_unpacklo_ps(c, d));
                let (t2, t3) = (_mm256_unpackhi_ps(a, b), _mm256_unpackhi_ps(c, d));
                out[4 * q] = lanes(_mm256_shuffle_ps::<0b01_00_01_00>(t0, t1));
                out[4 * q + 1] = lanes(_mm256_shuffle_ps::<0b11_10_11_10>(t0, t1));
                out[4 * q + 2] = lanes(_mm256_shuffle_ps::<0b01_00_01_00>(t2, t3));
                out[4 * q + 3] = lanes(_mm256_shuffle_ps::<0b11_10_11_10>(t2, t3));
            }
        }
        out
    }
}

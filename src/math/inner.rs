//! Inner products `∫ f(v) g(v) dv` of ASGs and SGs (docs/math.md §5).
//!
//! ```
//! use asg::math::inner::{inner_asg_sg, inner_asg_sg_paper, inner_sg_sg};
//! use asg::{reference, Asg, Frame, Sg, Vec3};
//!
//! let z = Vec3::new(0.0, 0.0, 1.0);
//! // SG·SG is exact, also for sharp lobes (no sinh(r), no e^{s}).
//! let t = 0.01f64;
//! let a = Sg::new(z, 5e3, 1.0)?;
//! let b = Sg::new(Vec3::new(0.0, t.sin(), t.cos()), 4e3, 2.0)?;
//! let truth = reference::inner_sg_sg(&a, &b).value;
//! assert!((inner_sg_sg(&a, &b)? / truth - 1.0).abs() < 1e-8);
//!
//! // ASG·SG by the default, the Laplace route: close near the lobe and behind it…
//! let g = Asg::new(Frame::from_axis(z)?, 10.0, 1.0, 1.0)?;
//! let near = Sg::new(z, 100.0, 1.0)?;
//! let near_truth = reference::inner_asg_sg(&g, &near).value;
//! assert!((inner_asg_sg(&g, &near)? / near_truth - 1.0).abs() < 6e-3); // 4.5e-3
//! let s = 95f64.to_radians();
//! let behind = Sg::new(Vec3::new(s.sin(), 0.0, s.cos()), 1.0, 1.0)?;
//! let behind_truth = reference::inner_asg_sg(&g, &behind).value;
//! assert!((0.10..0.11).contains(&behind_truth)); // 0.107
//! assert!((inner_asg_sg(&g, &behind)? / behind_truth - 1.0).abs() < 1e-2);
//! // …the paper's convolution route close near the lobe for sharp lights, 0 behind it.
//! assert!((inner_asg_sg_paper(&g, &near)? / near_truth - 1.0).abs() < 6e-3); // 4.5e-3
//! assert_eq!(inner_asg_sg_paper(&g, &behind)?, 0.0);
//! # Ok::<(), asg::Error>(())
//! ```

use super::convolve::convolve;
use super::frame::Frame;
use super::integral::{integral, IntegralMethod};
use super::lobe::{Asg, Sg};
use super::product::{product, ProductMethod};
use super::real::Real;
use super::vec3::Vec3;
use crate::error::{Error, Result};

/// `⟨G, H⟩` of an ASG and an SG by the default method, [`InnerSgMethod::Laplace`]
/// ([`inner_asg_sg_laplace`]): accurate for wide and off-axis SGs and behind the ASG's
/// hemisphere (`tests/inner.rs`). GLSL twin: `inner_asg_sg_laplace` (the default of
/// `glsl/inner_sg.comp`).
pub fn inner_asg_sg<T: Real>(asg: &Asg<T>, sg: &Sg<T>) -> Result<T> {
    inner_asg_sg_with(asg, sg, InnerSgMethod::default())
}

/// `⟨G, H⟩ ≈ (G ⋆ H)(p)`, the paper's route ([`InnerSgMethod::Paper`]): the convolution of
/// docs/math.md §4 evaluated at the SG's axis (docs/math.md §5). Within 1–2 % near the ASG axis
/// for ν ≥ 10; far too small for wide SGs off the axis, and exactly 0 for `p·z ≤ 0` where the
/// true value is small but not 0. The shading's `paper` pipeline uses it.
/// GLSL twin: `asg_inner_sg`.
pub fn inner_asg_sg_paper<T: Real>(asg: &Asg<T>, sg: &Sg<T>) -> Result<T> {
    finite("inner/asg-sg", convolve(asg, sg)?.eval(sg.axis()))
}

/// Whether a light's three channel SGs share axis and bandwidth (a fitted environment light,
/// whose channels differ only in amplitude): then the light loop's convolution is the same for
/// the three but for the amplitude.
pub fn channels_share_lobe<T: Real>(light: &[Sg<T>; 3]) -> bool {
    light[1..]
        .iter()
        .all(|s| s.axis() == light[0].axis() && s.nu() == light[0].nu())
}

/// `Σ_k ⟨G, H_k⟩` per colour channel by the paper's route: the light loop of the ASG shading
/// (docs/math.md §5, §6.3), `out_c = Σ_k (G ⋆ H_{k,c})(p_{k,c})` with [`inner_asg_sg_paper`] for
/// every light `k` and channel `c`, summed in light order. A light is one SG per channel
/// `[H_R, H_G, H_B]` (a fitted environment light shares its axis and bandwidth over the channels
/// and differs only in amplitude; that is not required). No lights give `[0, 0, 0]`.
/// [`crate::bulk::Bulk::inner_asg_rgb_sgs`] is its bulk twin.
///
/// Errors: the first error of [`inner_asg_sg_paper`] (in light order, then channel), or
/// [`Error::OutOfDomain`] when a channel's sum overflows the precision.
///
/// ```
/// use asg::math::inner::inner_asg_rgb_sgs;
/// use asg::{Asg, Frame, Sg, Vec3};
///
/// let z = Vec3::new(0.0, 0.0, 1.0);
/// let lobe: Asg<f64> = Asg::new(Frame::from_unit_axis(z), 20.0, 5.0, 1.0)?;
/// // A light above the lobe: white, twice as bright in red.
/// let light = [2.0, 1.0, 1.0].map(|c| Sg::new(z, 50.0, c).unwrap());
/// let rgb = inner_asg_rgb_sgs(&lobe, &[light])?;
/// assert!((rgb[0] / rgb[1] - 2.0).abs() < 1e-12 && rgb[1] > 0.0);
/// // A light below the lobe's hemisphere adds 0 on this route.
/// let below = [1.0; 3].map(|c| Sg::new(-z, 50.0, c).unwrap());
/// assert_eq!(inner_asg_rgb_sgs(&lobe, &[light, below])?, rgb);
/// # Ok::<(), asg::Error>(())
/// ```
pub fn inner_asg_rgb_sgs<T: Real>(asg: &Asg<T>, lights: &[[Sg<T>; 3]]) -> Result<[T; 3]> {
    let mut out = [T::zero(); 3];
    for light in lights {
        for (o, sg) in out.iter_mut().zip(light) {
            *o = *o + inner_asg_sg_paper(asg, sg)?;
        }
    }
    for o in out {
        finite("inner/asg-rgb-sgs", o)?;
    }
    Ok(out)
}

/// Passes a finite value on; a value that overflowed the type becomes [`Error::OutOfDomain`].
fn finite<T: Real>(method: &'static str, x: T) -> Result<T> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(Error::OutOfDomain {
            method,
            why: format!("the inner product is {x}: it exceeds the range of the precision"),
        })
    }
}

/// `⟨G1, G2⟩ ≈ ∫ (G1·G2)`: the integral (2) of the product lobe (3) (docs/math.md §5; what the
/// public HLSL implementation does). GLSL twin: `asg_inner_asg`.
pub fn inner_asg_asg<T: Real>(
    a: &Asg<T>,
    b: &Asg<T>,
    product_method: ProductMethod,
    integral_method: IntegralMethod,
) -> Result<T> {
    integral(&product(a, b, product_method), integral_method)
}

/// The exact inner product of two SGs (docs/math.md §5 and 8.9), with sharpness `s_k = 2ν_k` and
/// `r = |s1 p1 + s2 p2|`: `2π c1 c2 e^{r − s1 − s2} (1 − e^{−2r})/r`, in the stable form
/// `r − s1 − s2 = −2 s1 s2 (1 − p1·p2)/(r + s1 + s2)`, `1 − p1·p2 = ½|p1 − p2|²`, and
/// `(1 − e^{−2r})/r = 2·one_minus_exp_over(2r)` (never `sinh(r)` or `e^{s}`).
/// Errors only when the value overflows the precision. GLSL twin: `sg_inner_sg`.
pub fn inner_sg_sg<T: Real>(a: &Sg<T>, b: &Sg<T>) -> Result<T> {
    let (scale, exponent) = inner_sg_sg_terms(a.axis(), a.nu(), b.axis(), b.nu());
    finite(
        "inner/sg-sg",
        scale * (a.log_c() + b.log_c() + exponent).exp(),
    )
}

/// The amplitude-independent part of [`inner_sg_sg`] (docs/math.md §5, 8.9): with `s_k = 2ν_k`
/// and `r = |s1 p1 + s2 p2|`, returns `(4π (1 − e^{−2r})/(2r), r − s1 − s2)`, the exponent in the
/// stable form `−2 s1 s2 (1 − p1·p2)/(r + s1 + s2)`, `1 − p1·p2 = ½|p1 − p2|²`. The shading kernel
/// computes it once for the three channels of an RGB light lobe. GLSL twin: `inner_sg_sg_terms`.
pub fn inner_sg_sg_terms<T: Real>(pa: Vec3<T>, nua: T, pb: Vec3<T>, nub: T) -> (T, T) {
    let two = T::of(2.0);
    let (s1, s2) = (two * nua, two * nub);
    let one_minus_dot = T::of(0.5) * (pa - pb).length_squared();
    let r = (pa * s1 + pb * s2).length();
    let den = r + s1 + s2;
    let exponent = if den > T::zero() {
        -two * s1 * s2 * one_minus_dot / den
    } else {
        T::zero()
    };
    let scale = T::of(4.0) * T::PI() * super::special::one_minus_exp_over(two * r);
    (scale, exponent)
}

/// How [`inner_asg_sg_with`] computes `⟨G, H⟩` of an ASG and an SG.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum InnerSgMethod {
    /// The true product `G·H` fitted by one ASG at its peak, then integrated exactly
    /// ([`inner_asg_sg_laplace`]): accurate for wide and off-axis SGs, also behind the ASG's
    /// hemisphere. The default.
    #[default]
    Laplace,
    /// The convolution route of the public implementations ([`inner_asg_sg_paper`]): 0 once the
    /// SG axis is behind the ASG's hemisphere.
    Paper,
}

impl InnerSgMethod {
    /// Both methods, the default first.
    pub const ALL: [InnerSgMethod; 2] = [InnerSgMethod::Laplace, InnerSgMethod::Paper];
    /// The method's name in `asg eval` requests.
    pub fn name(self) -> &'static str {
        match self {
            InnerSgMethod::Laplace => "laplace",
            InnerSgMethod::Paper => "paper",
        }
    }
    /// The method with the given name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// `⟨G, H⟩` of an ASG and an SG by the given method.
pub fn inner_asg_sg_with<T: Real>(asg: &Asg<T>, sg: &Sg<T>, method: InnerSgMethod) -> Result<T> {
    match method {
        InnerSgMethod::Laplace => inner_asg_sg_laplace(asg, sg),
        InnerSgMethod::Paper => inner_asg_sg_paper(asg, sg),
    }
}

/// Most Newton steps of [`inner_asg_sg_laplace`] (it stops once the step is below rounding).
pub const INNER_LAPLACE_ITERATIONS: usize = 40;

/// `Φ(v) = λ v_x² + μ v_y² − ln v_z − 2ν (p·v − 1)` in the ASG's local coordinates (the negative
/// log of `G·H` up to the amplitudes), `+∞` outside the ASG's hemisphere, with its tangent
/// gradient and tangent Hessian in the basis `t1, t2` at `v`:
/// `g_k = 2 t_kᵀ M v − t_k·z / v_z − 2ν t_k·p`,
/// `H_kl = 2 t_kᵀ M t_l − 2 vᵀMv δ_kl + (t_k·z)(t_l·z)/v_z² + δ_kl + 2ν (p·v) δ_kl`
/// (the Riemannian Hessian on the sphere: Euclidean Hessian minus `(∇Φ·v) I`).
/// GLSL twin: `laplace_sg_terms`.
pub fn laplace_sg_terms<T: Real>(
    lambda: T,
    mu: T,
    nu: T,
    p: Vec3<T>,
    v: Vec3<T>,
    t1: Vec3<T>,
    t2: Vec3<T>,
) -> (T, [T; 2], [T; 3]) {
    let two = T::of(2.0);
    let form = |a: Vec3<T>, b: Vec3<T>| lambda * a.x * b.x + mu * a.y * b.y;
    let vmv = form(v, v);
    // 1 − p·v = ½|p − v|², stable for sharp SGs (docs/math.md §8.5).
    let phi = if v.z > T::zero() {
        vmv - v.z.ln() + nu * (p - v).length_squared()
    } else {
        T::infinity()
    };
    let vz = v.z.max(T::of(1e-30));
    let g = [t1, t2].map(|t| two * form(t, v) - t.z / vz - two * nu * t.dot(p));
    let diag = -two * vmv + T::one() + two * nu * p.dot(v);
    let h11 = two * form(t1, t1) + t1.z * t1.z / (vz * vz) + diag;
    let h12 = two * form(t1, t2) + t1.z * t2.z / (vz * vz);
    let h22 = two * form(t2, t2) + t2.z * t2.z / (vz * vz) + diag;
    (phi, g, [h11, h12, h22])
}

/// `⟨G, H⟩` by the Laplace product of the ASG with the *true* SG (our method, docs/math.md §5):
/// minimise `Φ` of [`laplace_sg_terms`] over the ASG's hemisphere by safeguarded Newton steps
/// (start: the better of the ASG axis and the SG axis; Newton where the tangent Hessian is
/// positive definite, else a step of 0.25 rad downhill; steps clamped to 0.5 rad and halved until
/// `Φ` decreases), then one ASG at the peak `v*`: bandwidths `(eig(H) − 1)/2` (the `−1` is the new
/// lobe's own smooth term; clamped at 0), `log c' = log c_G + log c_H − Φ(v*)`, integrated by the
/// exact integral of docs/math.md §2.5 — or, for a product wider than 0.125 rad every way
/// ([`LAPLACE_WIDE`]), by the fixed [`hemisphere_rule`]. Unlike the convolution route it is not 0 for SG axes behind
/// the ASG's hemisphere (e.g. ASG (44, 450) with an SG of ν = 0.5 at 91–120° from the axis),
/// and it holds for wide SGs (accuracy in `tests/inner.rs`). GLSL twin: `inner_asg_sg_laplace`.
pub fn inner_asg_sg_laplace<T: Real>(asg: &Asg<T>, sg: &Sg<T>) -> Result<T> {
    Ok(laplace_sg_peak(asg, sg)?.map_or(T::zero(), |(_, v)| v))
}

/// The peak `v*` (world coordinates) of `G·H` and `⟨G, H⟩` by [`inner_asg_sg_laplace`]; `None`
/// for the zero lobe or a product without a peak in the ASG's hemisphere. Shading evaluates its
/// slowly varying factors at `v*` ([`crate::render::point`]'s `paper-peak`).
pub fn laplace_sg_peak<T: Real>(asg: &Asg<T>, sg: &Sg<T>) -> Result<Option<(Vec3<T>, T)>> {
    if asg.is_zero() {
        return Ok(None);
    }
    let (l, m, nu) = (asg.lambda(), asg.mu(), sg.nu());
    let p = asg.frame().to_local(sg.axis());
    let z = Vec3::new(T::zero(), T::zero(), T::one());
    let phi_at = |v: Vec3<T>| {
        let f = Frame::from_unit_axis(v);
        laplace_sg_terms(l, m, nu, p, v, f.x(), f.y())
    };
    let mut v = z;
    let mut cur = phi_at(z);
    if p.z > T::zero() {
        let at_p = phi_at(p);
        if at_p.0 < cur.0 {
            v = p;
            cur = at_p;
        }
    }
    let (half, quarter) = (T::of(0.5), T::of(0.25));
    for _ in 0..INNER_LAPLACE_ITERATIONS {
        let f = Frame::from_unit_axis(v);
        let (phi, g, [h11, h12, h22]) = cur;
        let det = h11 * h22 - h12 * h12;
        let (mut s1, mut s2) = if h11 > T::zero() && det > T::zero() {
            (
                -(h22 * g[0] - h12 * g[1]) / det,
                -(h11 * g[1] - h12 * g[0]) / det,
            )
        } else {
            let gn = g[0].hypot(g[1]);
            if gn == T::zero() {
                break;
            }
            (-g[0] / gn * quarter, -g[1] / gn * quarter)
        };
        let len = s1.hypot(s2);
        if !len.is_finite() || len <= T::of(4.0) * T::epsilon() {
            break;
        }
        if len > half {
            s1 = s1 * half / len;
            s2 = s2 * half / len;
        }
        let mut moved = false;
        for _ in 0..30 {
            let c = (v + f.x() * s1 + f.y() * s2).normalize();
            let next = phi_at(c);
            if next.0 <= phi {
                v = c;
                cur = next;
                moved = true;
                break;
            }
            s1 = s1 * half;
            s2 = s2 * half;
        }
        if !moved {
            break;
        }
    }
    let (phi, _, [h11, h12, h22]) = cur;
    if !phi.is_finite() {
        return Ok(None);
    }
    let (e1, e2, _) = super::product::sym2_eigen(h11, h12, h22);
    let (bl, bm) = (
        ((e1 - T::one()) * half).max(T::zero()),
        ((e2 - T::one()) * half).max(T::zero()),
    );
    let value = if bl.max(bm) < T::of(LAPLACE_WIDE) {
        hemisphere_rule(l, m, nu, p) * (asg.log_c() + sg.log_c()).exp()
    } else {
        let unit = super::integral::unit_integral(bl, bm, IntegralMethod::Exact);
        unit * (asg.log_c() + sg.log_c() - phi).exp()
    };
    let value = finite("inner/asg-sg-laplace", value)?;
    Ok(Some((asg.frame().from_local(v), value)))
}

/// Below this largest fitted bandwidth (a product wider than 0.125 rad every way) the one-lobe fit
/// of [`inner_asg_sg_laplace`] is replaced by [`hemisphere_rule`]: there the fitted lobe's
/// hemisphere is not the ASG's (up to 73 % off at (10, 1) with ν = 10 near 90°; 5e-6 with the rule).
pub const LAPLACE_WIDE: f64 = 64.0;

/// 16-point Gauss–Legendre nodes on [−1, 1] (positive half) and weights.
const GL16: [(f64, f64); 8] = [
    (0.095_012_509_837_637_44, 0.189_450_610_455_068_5),
    (0.281_603_550_779_258_9, 0.182_603_415_044_923_6),
    (0.458_016_777_657_227_4, 0.169_156_519_395_002_5),
    (0.617_876_244_402_643_8, 0.149_595_988_816_576_7),
    (0.755_404_408_355_003, 0.124_628_971_255_533_9),
    (0.865_631_202_387_831_7, 0.095_158_511_682_492_78),
    (0.944_575_023_073_232_6, 0.062_253_523_938_647_89),
    (0.989_400_934_991_649_9, 0.027_152_459_411_754_09),
];

/// `∫_{v_z > 0} v_z exp(−λ v_x² − μ v_y² − ν|p − v|²) dv` (unit amplitudes, ASG-local `p`) by a
/// fixed product rule: 16-point Gauss–Legendre in the polar angle `θ ∈ [0, π/2]` times 32 equally
/// spaced azimuths, `dv = sin θ dθ dφ`. For wide products only ([`LAPLACE_WIDE`]).
/// GLSL twin: `hemisphere_rule`.
pub fn hemisphere_rule<T: Real>(lambda: T, mu: T, nu: T, p: Vec3<T>) -> T {
    let half_pi = T::FRAC_PI_2();
    let mut sum = T::zero();
    for (x, w) in GL16 {
        for sign in [-T::one(), T::one()] {
            let theta = half_pi * T::of(0.5) * (T::one() + sign * T::of(x));
            let (st, ct) = theta.sin_cos();
            let mut ring = T::zero();
            for k in 0..32 {
                let phi = T::of((k as f64 + 0.5) * std::f64::consts::TAU / 32.0);
                let (sp, cp) = phi.sin_cos();
                let v = Vec3::new(st * cp, st * sp, ct);
                let e = -lambda * v.x * v.x - mu * v.y * v.y - nu * (p - v).length_squared();
                ring = ring + ct * e.exp();
            }
            sum = sum + T::of(w) * st * ring;
        }
    }
    // θ weights: (π/4)·w; φ weights: 2π/32.
    sum * half_pi * T::of(0.5) * T::of(std::f64::consts::TAU / 32.0)
}

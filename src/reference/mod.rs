//! Ground truth in `f64`: brute-force numerical integration on the sphere, against which every
//! approximation in [`crate::math`] (and on the device) is measured.
//!
//! **What is ground truth here.** Each function below computes its quantity from its definition:
//! an integral over the sphere (or, for [`integral_1d`], over the azimuth) of lobes evaluated
//! *pointwise* (paper Eq. 1 and the SG definition, products in the log domain),
//! by adaptive Gauss–Kronrod quadrature ([`quad`], [`sphere`]) with an error estimate.
//!
//! **Why it is independent.** No closed form, special function, eigen-solve, fitted constant or
//! operator of [`crate::math`] is used: only the lobes' definitions and generic numerics. A test that
//! compares a closed form with these functions therefore compares two computations that share
//! nothing but the definition, so it can not pass by repeating a formula's mistake. The reference
//! itself is proven against exact, independently derived forms in its tests (isotropic and SG
//! integrals, SG·SG inner products, the μ = 0 Bessel form, the 1-D reduction, rotation invariance).
//!
//! **Accuracy.** The default target is `1e-11` relative ([`Tolerance::default`]); the tests find
//! the achieved error at or below `1e-12` for bandwidths from `1e-3` to `1e6` (widths down to 1e-3 rad,
//! belts `λ = 1e6, μ = 1e-3`). The returned [`Estimate::error`] is an estimate, not a bound.
//!
//! **Hints.** Lobes of 1e-3 rad are invisible to a blind rule; the quadrature is steered by
//! [`Hint`]s (peak, band, hemisphere boundary of each lobe, and the peak of a product found by
//! [`find_peak`]). The functions here build them; callers of [`sphere::integrate`] with their own
//! integrands must pass hints for every feature narrower than about a tenth of the sphere.
//! The integration frame is the sharpest lobe's, which makes that lobe separable in the
//! coordinates of [`sphere`].

pub mod quad;
pub mod sphere;

use std::f64::consts::PI;

pub use quad::Estimate;
pub use sphere::{find_peak, Hint, Tolerance};

use crate::math::{Asg, Frame, Sg, Vec3};

/// `∫_{S²} G(v) dω` of an ASG (docs/math.md §2), by sphere quadrature in the lobe's own frame.
///
/// ```
/// use asg::{reference, Asg, Frame, Vec3};
///
/// // An isotropic lobe has the exact integral c π (1 − e^{−ν})/ν (docs/math.md §2.1).
/// let g = Asg::new(Frame::from_axis(Vec3::new(0.6, 0.0, 0.8))?, 3.0, 3.0, 2.0)?;
/// let est = reference::integral(&g);
/// let exact = 2.0 * std::f64::consts::PI * -(-3.0f64).exp_m1() / 3.0;
/// assert!((est.value / exact - 1.0).abs() < 1e-11);
/// assert!(est.rel_error() < 1e-9); // the quadrature's own error estimate
/// # Ok::<(), asg::Error>(())
/// ```
pub fn integral(g: &Asg<f64>) -> Estimate {
    sphere::integrate(
        |v| g.eval(v),
        g.frame(),
        &Hint::of_asg(g),
        Tolerance::default(),
    )
}

/// `(1 − e^{−k}) / (2k)` as `−expm1(−k) / (2k)`, `1/2` at `k = 0`.
fn half_one_minus_exp_over(k: f64) -> f64 {
    if k > 0.0 {
        -(-k).exp_m1() / (2.0 * k)
    } else {
        0.5
    }
}

/// `∫G / c` for bandwidths `λ, μ ≥ 0` by the exact 1-D reduction of docs/math.md §2.1,
/// `∫_0^{2π} (1 − e^{−k(φ)}) / (2k(φ)) dφ` with `k(φ) = λ cos²φ + μ sin²φ`, integrated adaptively
/// (target 1e-13 relative) with breakpoints graded at `φ = 0, π/2, π, 3π/2, 2π`, where `1/k` peaks
/// (width `√(max(μ, 1)/λ)` for `λ ≥ μ`, and the mirror image otherwise).
///
/// An independent second route to the ASG integral (one dimension instead of two; the reduction
/// is exact, the supplemental's Eq. 1–6, and no part of the closed forms), used to check
/// [`integral`] and as a fast reference for integral sweeps (~0.05 ms a call).
///
/// ```
/// use asg::{reference, Asg, Frame, Vec3};
///
/// // The same number as the 2-D sphere quadrature, for a lobe in any frame.
/// let g = Asg::new(Frame::from_axis(Vec3::new(0.0, 0.8, -0.6))?, 50.0, 1.0, 1.0)?;
/// let (one_d, two_d) = (reference::integral_1d(50.0, 1.0), reference::integral(&g));
/// assert!((one_d.value / two_d.value - 1.0).abs() < 1e-11);
/// // μ = 0 has the exact Bessel form π (i0e(λ/2) + i1e(λ/2)) (docs/math.md §2.1); at λ = 10:
/// assert!((reference::integral_1d(10.0, 0.0).value - 1.091745).abs() < 1e-6);
/// # Ok::<(), asg::Error>(())
/// ```
pub fn integral_1d(lambda: f64, mu: f64) -> Estimate {
    let (hi, lo) = (lambda.max(mu), lambda.min(mu));
    let w = if hi > 0.0 {
        (lo.max(1.0) / hi).sqrt().min(1.0)
    } else {
        1.0
    };
    let mut bp = Vec::new();
    for j in 0..5 {
        quad::graded(0.5 * PI * j as f64, w, 0.0, 2.0 * PI, &mut bp);
    }
    let k = |phi: f64| {
        let (s, c) = phi.sin_cos();
        lambda * c * c + mu * s * s
    };
    quad::integrate(
        |phi| half_one_minus_exp_over(k(phi)),
        0.0,
        2.0 * PI,
        &bp,
        &quad::Options {
            abs_tol: 0.0,
            rel_tol: 1e-13,
            max_splits: 4000,
        },
    )
}

/// A lobe taking part in an integrand: its value, hints, sharpness and axis.
enum Lobe<'a> {
    A(&'a Asg<f64>),
    S(&'a Sg<f64>),
}

impl Lobe<'_> {
    /// The lobe's value as `(exponent, smooth)` with value `= e^{exponent} · smooth`: for an ASG
    /// `(log c − λ(v·x)² − μ(v·y)², max(v·z, 0))` (paper Eq. 1), for an SG
    /// `(log c − ν|v − p|², 1)` (the stable form of `log c + 2ν(v·p − 1)`). A product of lobes
    /// is then one `exp` of the summed exponents, so no factor underflows against another.
    fn parts(&self, v: Vec3<f64>) -> (f64, f64) {
        match self {
            Lobe::A(g) => {
                let l = g.frame().to_local(v);
                (
                    g.log_c() - g.lambda() * l.x * l.x - g.mu() * l.y * l.y,
                    l.z.max(0.0),
                )
            }
            Lobe::S(s) => (s.log_c() - s.nu() * (v - s.axis()).length_squared(), 1.0),
        }
    }
    /// `ln` of the value (`−∞` outside an ASG's hemisphere).
    fn log(&self, v: Vec3<f64>) -> f64 {
        let (e, s) = self.parts(v);
        e + s.ln()
    }
    fn hints(&self) -> Vec<Hint> {
        match self {
            Lobe::A(g) => Hint::of_asg(g),
            Lobe::S(s) => Hint::of_sg(s),
        }
    }
    fn sharpness(&self) -> f64 {
        match self {
            Lobe::A(g) => g.lambda().max(g.mu()),
            Lobe::S(s) => s.nu(),
        }
    }
    fn axis(&self) -> Vec3<f64> {
        match self {
            Lobe::A(g) => g.frame().z(),
            Lobe::S(s) => s.axis(),
        }
    }
    fn frame(&self) -> Frame<f64> {
        match self {
            Lobe::A(g) => *g.frame(),
            Lobe::S(s) => Frame::from_unit_axis(s.axis()),
        }
    }
}

/// The integration frame (the sharpest lobe's) and the hints for the product of `lobes`: each
/// lobe's own hints plus a point at the product's peak (found numerically on the pointwise log
/// product) with the narrowest width over √2, unless the sharpest lobe's own point already
/// lies within its width of that peak.
fn product_plan(lobes: &[Lobe]) -> (Frame<f64>, Vec<Hint>) {
    let sharpest = lobes
        .iter()
        .max_by(|a, b| a.sharpness().total_cmp(&b.sharpness()))
        .map(Lobe::frame)
        .unwrap_or_else(|| Frame::from_unit_axis(Vec3::new(0.0, 0.0, 1.0)));
    let mut hints: Vec<Hint> = lobes.iter().flat_map(Lobe::hints).collect();
    if lobes.len() > 1 {
        let w = Hint::min_width(&hints);
        let axes: Vec<Vec3<f64>> = lobes.iter().map(Lobe::axis).collect();
        let mut starts = axes.clone();
        for i in 0..axes.len() {
            for j in i + 1..axes.len() {
                let s = axes[i] + axes[j];
                if s.length() > 1e-12 {
                    starts.push(s.normalize());
                }
            }
        }
        let log_f = |v: Vec3<f64>| lobes.iter().map(|l| l.log(v)).sum::<f64>();
        if let Some(p) = find_peak(log_f, &starts, w) {
            // Not needed when the sharpest lobe's own grading already brackets the peak.
            let covered = hints.iter().any(|h| match *h {
                Hint::Point { axis, width } => width <= w && (axis - p).length() <= width,
                _ => false,
            });
            if !covered {
                hints.push(Hint::Point {
                    axis: p,
                    width: w * std::f64::consts::FRAC_1_SQRT_2,
                });
            }
        }
    }
    (sharpest, hints)
}

/// `∫` of the pointwise product of `lobes` ([`product_value`]) in the frame and with the hints of
/// [`product_plan`].
fn integrate_product(lobes: &[Lobe], tol: Tolerance) -> Estimate {
    let (frame, hints) = product_plan(lobes);
    sphere::integrate(|v| product_value(lobes, v), &frame, &hints, tol)
}

/// The pointwise product of `lobes` at `v`: `exp(Σ exponents) · Π smooth terms`.
fn product_value(lobes: &[Lobe], v: Vec3<f64>) -> f64 {
    let (mut e, mut s) = (0.0, 1.0);
    for l in lobes {
        let (el, sl) = l.parts(v);
        e += el;
        s *= sl;
    }
    if s == 0.0 {
        0.0
    } else {
        e.exp() * s
    }
}

/// `⟨G, H⟩ = ∫ G(v) H(v) dω` of an ASG and an SG (docs/math.md §5).
pub fn inner_asg_sg(a: &Asg<f64>, s: &Sg<f64>) -> Estimate {
    integrate_product(&[Lobe::A(a), Lobe::S(s)], Tolerance::default())
}

/// `⟨G1, G2⟩ = ∫ G1(v) G2(v) dω` of two ASGs (docs/math.md §5).
pub fn inner_asg_asg(a: &Asg<f64>, b: &Asg<f64>) -> Estimate {
    integrate_product(&[Lobe::A(a), Lobe::A(b)], Tolerance::default())
}

/// `⟨H1, H2⟩ = ∫ H1(v) H2(v) dω` of two SGs (exact form in docs/math.md §5, not used here).
///
/// ```
/// use asg::{reference, Sg, Vec3};
///
/// let (p1, p2) = (Vec3::new(0.0, 0.0, 1.0), Vec3::new(0.0, 0.6, 0.8));
/// let (a, b) = (Sg::new(p1, 3.0, 1.5)?, Sg::new(p2, 20.0, 0.5)?);
/// // The exact form, with sharpness s = 2ν and r = |s1 p1 + s2 p2|:
/// // 2π c1 c2 e^{r − s1 − s2} (1 − e^{−2r}) / r.
/// let (s1, s2) = (6.0f64, 40.0f64);
/// let r = (p1 * s1 + p2 * s2).length();
/// let exact = 2.0 * std::f64::consts::PI * 0.75 * (r - s1 - s2).exp() * -(-2.0 * r).exp_m1() / r;
/// assert!((reference::inner_sg_sg(&a, &b).value / exact - 1.0).abs() < 1e-10);
/// # Ok::<(), asg::Error>(())
/// ```
pub fn inner_sg_sg(a: &Sg<f64>, b: &Sg<f64>) -> Estimate {
    integrate_product(&[Lobe::S(a), Lobe::S(b)], Tolerance::default())
}

/// `∫ H(v) max(v·n, 0) dω` of an SG against the clamped cosine about the unit normal `n` (the
/// diffuse term an SG light gives), by sphere quadrature steered at the lobe and the horizon.
pub fn sg_clamped_cosine(s: &Sg<f64>, n: Vec3<f64>, tol: Tolerance) -> Estimate {
    let mut hints = Hint::of_sg(s);
    hints.push(Hint::Kink { normal: n });
    sphere::integrate(
        |v| v.dot(n).max(0.0) * s.eval(v),
        &Frame::from_unit_axis(s.axis()),
        &hints,
        tol,
    )
}

/// The convolution of an ASG with an SG kernel at the direction `v` (docs/math.md §4):
/// `∫ G(u) · c_s exp(2ν(u·v − 1)) du`, the kernel centred at `v` (the SG's own axis is ignored).
/// `v` is normalised first; a zero or non-finite `v` gives a NaN estimate.
///
/// ```
/// use asg::{reference, Asg, Frame, Sg, Vec3};
///
/// // A very sharp kernel normalised to unit integral reproduces the lobe (to O(λ/ν)).
/// let g = Asg::new(Frame::from_axis(Vec3::new(0.0, 0.0, 1.0))?, 10.0, 5.0, 1.0)?;
/// let nu = 1e5;
/// let kernel = Sg::new(Vec3::new(0.0, 0.0, 1.0), nu, nu / std::f64::consts::PI)?;
/// let v = Vec3::new(0.1f64.sin(), 0.0, 0.1f64.cos());
/// let smoothed = reference::convolve_at(&g, &kernel, v).value;
/// assert!((smoothed / g.eval(v) - 1.0).abs() < 1e-4); // measured 6.8e-5
/// # Ok::<(), asg::Error>(())
/// ```
pub fn convolve_at(a: &Asg<f64>, s: &Sg<f64>, v: Vec3<f64>) -> Estimate {
    match Sg::with_log_amplitude(v.normalize(), s.nu(), s.log_c()) {
        Ok(kernel) => inner_asg_sg(a, &kernel),
        Err(_) => Estimate {
            value: f64::NAN,
            error: f64::NAN,
        },
    }
}

/// The relative L2 error of an approximation against a true function on the sphere, with the
/// squared norms it was formed from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct L2Error {
    /// `√(∫(f_approx − f_true)² / ∫ f_true²)`.
    pub rel: f64,
    /// `∫ (f_approx − f_true)²` (target 1e-6 relative, or 1e-24 of `∫ f_true²`: `rel` resolves
    /// down to 1e-12).
    pub err_sq: Estimate,
    /// `∫ f_true²` (target 1e-8 relative).
    pub true_sq: Estimate,
}

/// The relative L2 error `√(∫(f_approx − f_true)² / ∫ f_true²)` on the sphere, integrated in `frame`
/// with `hints` for the features of both functions (see [`sphere::integrate`]). `∫ f_true²` runs to
/// 1e-8 relative, `∫(f_approx − f_true)²` to 1e-6 relative or 1e-24 of `∫ f_true²` (so an exact
/// approximation, whose error is rounding noise, stops early): `rel` is good to ~1e-6 of itself,
/// down to 1e-12.
///
/// ```
/// use asg::reference::{l2_rel, Hint};
/// use asg::{Asg, Frame, Vec3};
///
/// let g = Asg::new(Frame::from_axis(Vec3::new(0.0, 0.0, 1.0))?, 1e3, 20.0, 1.0)?;
/// // 1 % too bright everywhere is a relative L2 error of 1e-2.
/// let e = l2_rel(|v| g.eval(v), |v| 1.01 * g.eval(v), g.frame(), &Hint::of_asg(&g));
/// assert!((e.rel - 1e-2).abs() < 1e-8);
/// # Ok::<(), asg::Error>(())
/// ```
pub fn l2_rel(
    f_true: impl Fn(Vec3<f64>) -> f64,
    f_approx: impl Fn(Vec3<f64>) -> f64,
    frame: &Frame<f64>,
    hints: &[Hint],
) -> L2Error {
    let true_sq = sphere::integrate(|v| f_true(v).powi(2), frame, hints, Tolerance::rel(1e-8));
    let err_sq = sphere::integrate(
        |v| (f_approx(v) - f_true(v)).powi(2),
        frame,
        hints,
        Tolerance {
            rel: 1e-6,
            abs: 1e-24 * true_sq.value.abs(),
        },
    );
    L2Error {
        rel: (err_sq.value / true_sq.value).sqrt(),
        err_sq,
        true_sq,
    }
}

/// How well an approximate product lobe matches the true pointwise product of two ASGs
/// (docs/math.md §3.3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProductL2 {
    /// Relative L2 error `√(∫(approx − a·b)² / ∫(a·b)²)`.
    pub rel_l2: f64,
    /// `∫ a·b` (= [`inner_asg_asg`]).
    pub integral_true: Estimate,
    /// `∫ approx` (= [`integral`] of the approximation).
    pub integral_approx: Estimate,
}

/// Measures an approximate product lobe `approx ≈ a·b` against the true pointwise product:
/// relative L2 error and both integrals. Integrated in the sharper factor's frame with hints for
/// `a`, `b`, `approx` and the true product's peak. When `a·b` vanishes everywhere in `f64`
/// (disjoint sharp lobes), `rel_l2` is `+∞` (or NaN if `approx` vanishes too): compare integrals
/// or log amplitudes there instead.
pub fn product_l2(a: &Asg<f64>, b: &Asg<f64>, approx: &Asg<f64>) -> ProductL2 {
    let lobes = [Lobe::A(a), Lobe::A(b)];
    let (frame, mut hints) = product_plan(&lobes);
    hints.extend(Hint::of_asg(approx));
    let f_true = |v: Vec3<f64>| product_value(&lobes, v);
    let l2 = l2_rel(f_true, |v| approx.eval(v), &frame, &hints);
    ProductL2 {
        rel_l2: l2.rel,
        integral_true: sphere::integrate(f_true, &frame, &hints, Tolerance::default()),
        integral_approx: integral(approx),
    }
}

#[cfg(test)]
mod tests;

//! Microfacet normal distribution functions (NDFs) as ASG lobes in half-vector space
//! (docs/math.md §6.1).
//!
//! Three models, each with its true `D(h)` (stable forms, `0` for `h·n ≤ 0`) and its ASG lobes:
//!
//! | model | true `D` | lobes | normalisation of the true `D` |
//! |---|---|---|---|
//! | Ashikhmin–Shirley `(n_u, n_v)` | [`ashikhmin_shirley_ndf`] | 1: [`ashikhmin_shirley`] | `∫ D dω_h = 1` ([`Normalization::SolidAngle`]) |
//! | Beckmann `(α_x, α_y)` | [`beckmann_ndf`] | 1: [`beckmann`] | `∫ D (h·n) dω_h = 1` ([`Normalization::ProjectedArea`]) |
//! | GGX / Trowbridge–Reitz `(α_x, α_y)` | [`ggx_ndf`] | 1–4 (default 3): [`ggx`] | `∫ D (h·n) dω_h = 1` ([`Normalization::ProjectedArea`]) |
//!
//! Ashikhmin–Shirley's `D` is the density of half vectors of its own sampling scheme, so it
//! integrates to one against plain solid angle (the AS BRDF's `1/(4 (h·i))` turns it into the
//! density of `i`); Beckmann's and GGX's are microfacet densities per unit *projected* area, the
//! usual convention of `D F G / (4 (n·i)(n·o))`. Ward's anisotropic BRDF has Beckmann's exponent
//! `−tan²θ (cos²φ/α_x² + sin²φ/α_y²)` with a different cosine power: its lobe is [`beckmann`]'s.
//!
//! Relative L2 errors of the lobes against the true `D` (measured by `reference` quadrature in
//! `tests/ndf.rs`): Ashikhmin–Shirley 4.1e-2, 5.0e-3, 5.5e-4, 2.2e-3 at (10, 100), (88.9, 900),
//! (20000, 800), (20000, 200); Beckmann 2.3e-3 at α = 0.05, 2.4e-2 at (0.05, 0.2), 3.7e-2 at 0.2,
//! 5.4e-2 at (0.1, 0.3), 0.22 at (0.3, 0.6) and 0.5; GGX (3 lobes) 1.2e-2 for α ≤ 0.2, 2.1e-2 at
//! (0.1, 0.3), 0.13–0.14 at (0.3, 0.6) and 0.5. All three are leading-order (small-α) matches and get worse as the
//! lobes broaden.
//!
//! ```
//! use asg::math::ndf::{ashikhmin_shirley, ashikhmin_shirley_ndf};
//! use asg::{Frame, Vec3};
//!
//! // The supplemental's Fig. 4 material as one lobe around the tangent frame [t, b, n].
//! let tbn = Frame::from_axis(Vec3::new(0.0, 0.0, 1.0))?;
//! let lobe = ashikhmin_shirley(&tbn, 88.9, 900.0)?;
//! assert_eq!((lobe.lambda(), lobe.mu()), (44.45, 450.0));
//! // The same peak as the true D, and within 0.2 % of it near the peak.
//! let d = |h: Vec3<f64>| ashikhmin_shirley_ndf(h, &tbn, 88.9, 900.0);
//! let n = tbn.z();
//! assert!((lobe.eval(n) / d(n) - 1.0).abs() < 1e-12);
//! let h = Vec3::new(0.05, 0.01, 1.0).normalize();
//! assert!((lobe.eval(h) / d(h) - 1.0).abs() < 2e-3);
//! # Ok::<(), asg::Error>(())
//! ```

use super::frame::Frame;
use super::lobe::{finite_non_negative, Asg};
use super::real::Real;
use super::vec3::Vec3;
use crate::error::{Error, Result};

/// How a model's true `D` is normalised over the hemisphere of `n`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Normalization {
    /// `∫ D(h) dω_h = 1`: `D` is a density of half vectors (Ashikhmin–Shirley).
    SolidAngle,
    /// `∫ D(h) (h·n) dω_h = 1`: `D` is a microfacet density per unit projected area (Beckmann, GGX).
    ProjectedArea,
}

/// A microfacet NDF model and its parameters. The variants may be built directly; every method
/// that uses the parameters validates them first ([`NdfModel::validate`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NdfModel<T> {
    /// Ashikhmin–Shirley with exponents `n_u` (along the tangent `t`) and `n_v` (along `b`),
    /// finite and `≥ 0`.
    AshikhminShirley {
        /// Exponent along `t`.
        nu: T,
        /// Exponent along `b`.
        nv: T,
    },
    /// Anisotropic Beckmann with roughnesses `α_x` (along `t`) and `α_y` (along `b`), finite, `> 0`.
    Beckmann {
        /// Roughness along `t`.
        ax: T,
        /// Roughness along `b`.
        ay: T,
    },
    /// Anisotropic GGX (Trowbridge–Reitz) with roughnesses `α_x`, `α_y`: finite and `> 0` for the
    /// true `D`, and `≤ 1` for its lobes ([`ggx`]).
    Ggx {
        /// Roughness along `t`.
        ax: T,
        /// Roughness along `b`.
        ay: T,
    },
}

impl<T: Real> NdfModel<T> {
    /// The model names, as in `asg eval`'s `"model"` field.
    pub const NAMES: [&'static str; 3] = ["ashikhmin-shirley", "beckmann", "ggx"];

    /// The model's name (one of [`NdfModel::NAMES`]).
    pub fn name(&self) -> &'static str {
        match self {
            NdfModel::AshikhminShirley { .. } => "ashikhmin-shirley",
            NdfModel::Beckmann { .. } => "beckmann",
            NdfModel::Ggx { .. } => "ggx",
        }
    }

    /// Checks the parameters: exponents finite and `≥ 0`, roughnesses finite and `> 0`.
    pub fn validate(&self) -> Result<()> {
        match *self {
            NdfModel::AshikhminShirley { nu, nv } => {
                exponent("nu", nu)?;
                exponent("nv", nv)?;
            }
            NdfModel::Beckmann { ax, ay } | NdfModel::Ggx { ax, ay } => {
                roughness("ax", ax)?;
                roughness("ay", ay)?;
            }
        }
        Ok(())
    }

    /// Which integral of the model's true `D` is one.
    pub fn normalization(&self) -> Normalization {
        match self {
            NdfModel::AshikhminShirley { .. } => Normalization::SolidAngle,
            _ => Normalization::ProjectedArea,
        }
    }

    /// The ASG lobes whose sum approximates the true `D` around the tangent frame `[t, b, n]`:
    /// one for Ashikhmin–Shirley ([`ashikhmin_shirley`]) and Beckmann ([`beckmann`]),
    /// [`GGX_DEFAULT_LOBES`] for GGX ([`ggx`]). All lobes share the frame's axes.
    pub fn lobes(&self, frame: &Frame<T>) -> Result<Vec<Asg<T>>> {
        match *self {
            NdfModel::AshikhminShirley { nu, nv } => Ok(vec![ashikhmin_shirley(frame, nu, nv)?]),
            NdfModel::Beckmann { ax, ay } => Ok(vec![beckmann(frame, ax, ay)?]),
            NdfModel::Ggx { ax, ay } => ggx(frame, ax, ay, GGX_DEFAULT_LOBES),
        }
    }

    /// The true `D(h)` of the model around the tangent frame `[t, b, n]` (the model's own
    /// formula, not its lobes), after validating the parameters and `h` (finite, non-zero; it is
    /// normalised). `0` for `h·n ≤ 0`.
    pub fn eval(&self, frame: &Frame<T>, h: Vec3<T>) -> Result<T> {
        self.validate()?;
        if !h.is_finite() || !h.length_squared().is_finite() || h.length_squared() <= T::zero() {
            return Err(Error::invalid(
                "half vector",
                format!("{h:?} (must be finite and non-zero)"),
            ));
        }
        Ok(match *self {
            NdfModel::AshikhminShirley { nu, nv } => ashikhmin_shirley_ndf(h, frame, nu, nv),
            NdfModel::Beckmann { ax, ay } => beckmann_ndf(h, frame, ax, ay),
            NdfModel::Ggx { ax, ay } => ggx_ndf(h, frame, ax, ay),
        })
    }
}

fn exponent<T: Real>(what: &'static str, n: T) -> Result<T> {
    finite_non_negative(what, n, "an Ashikhmin-Shirley exponent")
}

fn roughness<T: Real>(what: &'static str, a: T) -> Result<T> {
    if !a.is_finite() || a <= T::zero() {
        return Err(Error::invalid(
            what,
            format!("{a} (a roughness must be finite and > 0)"),
        ));
    }
    Ok(a)
}

/// `h` in the frame's local coordinates `(h·t, h·b, h·n)`, normalised; `None` for a zero or
/// non-finite `h` or for `h·n ≤ 0`.
fn local_upper<T: Real>(h: Vec3<T>, frame: &Frame<T>) -> Option<Vec3<T>> {
    let l = frame.to_local(h);
    let len2 = l.length_squared();
    if !len2.is_finite() || len2 <= T::zero() {
        return None;
    }
    let l = l * (T::one() / len2.sqrt());
    if l.z > T::zero() {
        Some(l)
    } else {
        None
    }
}

/// `ln √((n_u + 1)(n_v + 1)) / (2π)`, the log of the Ashikhmin–Shirley normalisation.
fn ashikhmin_shirley_log_c<T: Real>(nu: T, nv: T) -> T {
    T::of(0.5) * (nu.ln_1p() + nv.ln_1p()) - (T::of(2.0) * T::PI()).ln()
}

/// The Ashikhmin–Shirley NDF as one ASG (docs/math.md §6.1):
/// `G(h; [t, b, n], [n_u/2, n_v/2], √((n_u+1)(n_v+1))/(2π))`, from `ln cos θ ≈ −½ sin²θ` in the
/// exponent of [`ashikhmin_shirley_ndf`] (the ASG's own `max(h·n, 0)` is left as the extra
/// factor; absorbing it with `(n − 1)/2` is about 2× worse, 6.1). Same normalisation as the true
/// `D` to leading order. Errors for exponents that are not finite and `≥ 0`.
pub fn ashikhmin_shirley<T: Real>(frame: &Frame<T>, nu: T, nv: T) -> Result<Asg<T>> {
    exponent("nu", nu)?;
    exponent("nv", nv)?;
    let half = T::of(0.5);
    Asg::with_log_amplitude(
        *frame,
        nu * half,
        nv * half,
        ashikhmin_shirley_log_c(nu, nv),
    )
}

/// The true Ashikhmin–Shirley NDF (docs/math.md §6.1; Ashikhmin & Shirley 2000)
/// `D_AS(h) = √((n_u+1)(n_v+1))/(2π) · (h·n)^{(n_u (h·t)² + n_v (h·b)²)/(1 − (h·n)²)}`
/// around `frame = [t, b, n]`, normalised as `∫ D dω_h = 1` ([`Normalization::SolidAngle`]).
///
/// Stable form: in local coordinates `(x, y, z)` of the normalised `h`, with `s = x² + y²`
/// (never `1 − z²`), `D = exp(ln c + k ln z)` with `k = n_u x²/s + n_v y²/s ∈ [n_u, n_v]` and
/// `ln z = ½ ln1p(−s)` for `s ≤ ½` (else `ln z`); at `h = n` (`s = 0`) the exponent's limit `0`
/// gives `D = c`. `0` for `h·n ≤ 0` and for a zero `h`. Unchecked: the exponents must be finite
/// and `≥ 0` (use [`NdfModel::eval`] for a checked call).
pub fn ashikhmin_shirley_ndf<T: Real>(h: Vec3<T>, frame: &Frame<T>, nu: T, nv: T) -> T {
    let Some(l) = local_upper(h, frame) else {
        return T::zero();
    };
    let log_c = ashikhmin_shirley_log_c(nu, nv);
    let (x2, y2) = (l.x * l.x, l.y * l.y);
    let s = x2 + y2;
    if s == T::zero() {
        return log_c.exp();
    }
    let k = nu * (x2 / s) + nv * (y2 / s);
    let ln_z = if s <= T::of(0.5) {
        T::of(0.5) * (-s).ln_1p()
    } else {
        l.z.ln()
    };
    (log_c + k * ln_z).exp()
}

/// `−ln(π α_x α_y)`, the log of the Beckmann / GGX peak normalisation.
fn microfacet_log_c<T: Real>(ax: T, ay: T) -> T {
    -(T::PI().ln() + ax.ln() + ay.ln())
}

/// The anisotropic Beckmann NDF as one ASG (docs/math.md §6.1, leading-order match):
/// `G(h; [t, b, n], [1/α_x², 1/α_y²], 1/(π α_x α_y))`. (Matching the peak curvature instead,
/// `λ = 1/α_x² − 5/2`, measures worse in L2 for α ≤ 0.5, so the leading order is kept.)
/// Errors for roughnesses that are not finite and `> 0`.
pub fn beckmann<T: Real>(frame: &Frame<T>, ax: T, ay: T) -> Result<Asg<T>> {
    roughness("ax", ax)?;
    roughness("ay", ay)?;
    Asg::with_log_amplitude(
        *frame,
        T::one() / (ax * ax),
        T::one() / (ay * ay),
        microfacet_log_c(ax, ay),
    )
}

/// The true anisotropic Beckmann NDF around `frame = [t, b, n]`:
/// `D(h) = exp(−((h·t)²/α_x² + (h·b)²/α_y²)/(h·n)²) / (π α_x α_y (h·n)⁴)`
/// (= `exp(−tan²θ (cos²φ/α_x² + sin²φ/α_y²)) / (π α_x α_y cos⁴θ)`), normalised as
/// `∫ D (h·n) dω_h = 1` ([`Normalization::ProjectedArea`]). Evaluated as one `exp` of the summed
/// logarithms (no `1/cos⁴θ` overflow next to the vanishing exponential at grazing `h`); `0` for
/// `h·n ≤ 0` and for a zero `h`. Unchecked: the roughnesses must be finite and `> 0`.
pub fn beckmann_ndf<T: Real>(h: Vec3<T>, frame: &Frame<T>, ax: T, ay: T) -> T {
    let Some(l) = local_upper(h, frame) else {
        return T::zero();
    };
    let (tx, ty) = (l.x / ax, l.y / ay);
    let e = -(tx * tx + ty * ty) / (l.z * l.z);
    if e == T::neg_infinity() {
        return T::zero();
    }
    (microfacet_log_c(ax, ay) + e - T::of(4.0) * l.z.ln()).exp()
}

/// The true anisotropic GGX (Trowbridge–Reitz) NDF around `frame = [t, b, n]`:
/// `D(h) = 1 / (π α_x α_y ((h·t)²/α_x² + (h·b)²/α_y² + (h·n)²)²)`, normalised as
/// `∫ D (h·n) dω_h = 1` ([`Normalization::ProjectedArea`]). Evaluated as `c / q / q` (no `q²`
/// overflow in `f32`); `0` for `h·n ≤ 0` and for a zero `h`. Unchecked: the roughnesses must be
/// finite and `> 0`.
pub fn ggx_ndf<T: Real>(h: Vec3<T>, frame: &Frame<T>, ax: T, ay: T) -> T {
    let Some(l) = local_upper(h, frame) else {
        return T::zero();
    };
    let (tx, ty) = (l.x / ax, l.y / ay);
    let q = tx * tx + ty * ty + l.z * l.z;
    microfacet_log_c(ax, ay).exp() / q / q
}

/// The number of lobes [`NdfModel::lobes`] uses for GGX.
pub const GGX_DEFAULT_LOBES: usize = 3;

/// Fitted `(s_k, w_k)` of `1/(1 + t)² ≈ Σ_k w_k e^{−s_k t}` for 1, 2, 3 and 4 lobes (see [`ggx`]).
///
/// Fitted once offline (scipy `least_squares`, 30 random starts, 400-node Gauss–Legendre in
/// `u = t/(1+t)`) by minimising `∫_0^∞ (1/(1+t)² − Σ w_k e^{−s_k t})² dt` — the squared L2 error
/// on the sphere in the small-α limit, where `t = r²` and `dω ∝ r dr dφ` — under the constraint
/// `Σ w_k / s_k = 1` (the lobes keep GGX's unit projected area in that limit). Relative L2 error
/// of the fit in that variable: 1 lobe 0.233, 2 lobes 4.53e-2, 3 lobes 1.18e-2, 4 lobes 3.63e-3
/// (unconstrained fits would give 0.140, 3.08e-2, 8.5e-3, 2.7e-3 but lose 24 %, 8 %, 3.3 %, 1.5 %
/// of the energy to GGX's `t⁻²` tail).
pub const GGX_FITS: [&[(f64, f64)]; 4] = [
    &[(0.80683671, 0.80683667)],
    &[(1.77216372, 0.81541516), (0.26515665, 0.1431517)],
    &[
        (2.53417992, 0.61482932),
        (0.68278511, 0.34805496),
        (0.10457832, 0.02589648),
    ],
    &[
        (3.20086499, 0.43322986),
        (1.08942342, 0.45976243),
        (0.30008988, 0.09815469),
        (0.04617352, 0.00533509),
    ],
];

/// Anisotropic GGX as `count` ASG lobes (1 to 4) sharing the frame `[t, b, n]`
/// (docs/math.md §6.1: "heavy tails need several lobes").
///
/// With `(x, y, z)` the local coordinates of `h`, GGX is exactly
/// `D = f(λ' x² + μ' y²) / (π α_x α_y)` with `f(t) = 1/(1 + t)²`, `λ' = 1/α_x² − 1`,
/// `μ' = 1/α_y² − 1` (substitute `z² = 1 − x² − y²` in [`ggx_ndf`]). `f` is fitted once by a
/// sum of exponentials ([`GGX_FITS`]), and the ASG's own smooth term `z ≈ e^{−(x²+y²)/2}` is
/// compensated in the exponent, so lobe `k` is
/// `G(h; [t, b, n], [s_k λ' − ½, s_k μ' − ½]⁺, w_k/(π α_x α_y))`.
/// Measured relative L2 error against [`ggx_ndf`] (3 lobes, `tests/ndf.rs`): 1.2e-2 for
/// α ≤ 0.2, 2.1e-2 at (0.1, 0.3), 0.13–0.14 at α = 0.3–0.6; it tends to the fit's 1.18e-2 as α → 0.
///
/// Errors: roughnesses not finite, not `> 0` or `> 1` (where `λ' < 0`: GGX is then flatter than
/// uniform and no ASG sum fits it), or `count` not in `1..=4`.
pub fn ggx<T: Real>(frame: &Frame<T>, ax: T, ay: T, count: usize) -> Result<Vec<Asg<T>>> {
    roughness("ax", ax)?;
    roughness("ay", ay)?;
    for (what, a) in [("ax", ax), ("ay", ay)] {
        if a > T::one() {
            return Err(Error::OutOfDomain {
                method: "ndf/ggx",
                why: format!("{what} = {a}: the ASG fit needs a roughness <= 1"),
            });
        }
    }
    let fit = match count.checked_sub(1).and_then(|i| GGX_FITS.get(i)) {
        Some(fit) => *fit,
        None => {
            return Err(Error::invalid(
                "lobe count",
                format!("{count} (GGX fits exist for 1 to {} lobes)", GGX_FITS.len()),
            ))
        }
    };
    let lp = T::one() / (ax * ax) - T::one();
    let mp = T::one() / (ay * ay) - T::one();
    let (half, log_c) = (T::of(0.5), microfacet_log_c(ax, ay));
    fit.iter()
        .map(|&(s, w)| {
            let s = T::of(s);
            Asg::with_log_amplitude(
                *frame,
                (s * lp - half).max(T::zero()),
                (s * mp - half).max(T::zero()),
                log_c + T::of(w).ln(),
            )
        })
        .collect()
}

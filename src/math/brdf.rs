//! The BRDF factors that the shading integral (docs/math.md §6.3) freezes at a lobe's centre, and
//! the full specular BRDFs that the reference renderer and direct lights evaluate:
//! Schlick's Fresnel, Smith shadowing–masking, and `D·G/(4 (n·i)(n·o))` (Beckmann, GGX) or
//! Ashikhmin–Shirley's `D/(4 (h·i) max(n·i, n·o))`.
//!
//! ```
//! use asg::math::brdf::{fresnel_schlick, COSINE_SG};
//! use asg::math::integral::sg_integral;
//! use asg::{Sg, Vec3};
//!
//! // Schlick: F0 at normal incidence, 1 at grazing.
//! assert_eq!(fresnel_schlick(0.04, 1.0), 0.04);
//! assert!((fresnel_schlick(0.04f64, 0.0) - 1.0).abs() < 1e-15);
//! // The cosine SG integrates to 8 % more than the clamped cosine it stands for (∫ = π).
//! let cosine = Sg::new(Vec3::new(0.0, 0.0, 1.0), COSINE_SG.0, COSINE_SG.1)?;
//! let excess = sg_integral(&cosine) / std::f64::consts::PI - 1.0;
//! assert!((0.07..0.09).contains(&excess), "{excess}");
//! # Ok::<(), asg::Error>(())
//! ```

use super::frame::Frame;
use super::ndf::NdfModel;
use super::real::Real;
use super::vec3::Vec3;

/// Schlick's approximation `F = F0 + (1 − F0)(1 − cos θ)⁵` with `cos θ = o·h` clamped to
/// [0, 1]. GLSL twin: `fresnel_schlick`.
pub fn fresnel_schlick<T: Real>(f0: T, cos_theta: T) -> T {
    let m = (T::one() - cos_theta.max(T::zero()).min(T::one())).powi(5);
    f0 + (T::one() - f0) * m
}

/// Smith's masking `G1(v) = 1/(1 + Λ(v))` for the anisotropic microfacet models in the frame
/// `[t, b, n]`, with `a = (v·n)/√(α_x²(v·t)² + α_y²(v·b)²)` (the inverse of `α tan θ` along `v`):
/// GGX `Λ = (√(1 + 1/a²) − 1)/2` (exact), Beckmann Walter et al. 2007's rational fit
/// `Λ ≈ (1 − 1.259a + 0.396a²)/(3.535a + 2.181a²)` for `a < 1.6`, else 0. Ashikhmin–Shirley has no
/// `G` (it is 1). `0` for `v·n ≤ 0`. GLSL twin: `smith_g1`.
pub fn smith_g1<T: Real>(model: &NdfModel<T>, frame: &Frame<T>, v: Vec3<T>) -> T {
    let l = frame.to_local(v);
    if l.z <= T::zero() {
        return T::zero();
    }
    let (ax, ay) = match *model {
        NdfModel::AshikhminShirley { .. } => return T::one(),
        NdfModel::Beckmann { ax, ay } | NdfModel::Ggx { ax, ay } => (ax, ay),
    };
    let proj = ((ax * l.x).powi(2) + (ay * l.y).powi(2)).sqrt();
    if proj == T::zero() {
        return T::one();
    }
    let a = l.z / proj;
    let lambda = match model {
        NdfModel::Ggx { .. } => T::of(0.5) * ((T::one() + T::one() / (a * a)).sqrt() - T::one()),
        _ if a < T::of(1.6) => {
            (T::one() - T::of(1.259) * a + T::of(0.396) * a * a)
                / (T::of(3.535) * a + T::of(2.181) * a * a)
        }
        _ => T::zero(),
    };
    T::one() / (T::one() + lambda)
}

/// The specular BRDF without Fresnel, for incident `i` and view `o` (unit, away from the surface)
/// in the frame `[t, b, n]`, with `h = normalize(i + o)`:
/// Beckmann/GGX `D(h) · G / (4 (n·i)(n·o))` with `G = G1(i) G1(o)` when `shadowing` (else 1),
/// Ashikhmin–Shirley `D(h) / (4 (h·i) max(n·i, n·o))`. Returns `(value, o·h)` (`o·h` for the
/// Fresnel term); `(0, 0)` below either horizon. GLSL twin: `specular_brdf`.
pub fn specular_brdf<T: Real>(
    model: &NdfModel<T>,
    frame: &Frame<T>,
    i: Vec3<T>,
    o: Vec3<T>,
    shadowing: bool,
) -> (T, T) {
    let n = frame.z();
    let (ni, no) = (n.dot(i), n.dot(o));
    if ni <= T::zero() || no <= T::zero() {
        return (T::zero(), T::zero());
    }
    let h = (i + o).normalize();
    let oh = o.dot(h);
    let d = model.eval(frame, h).unwrap_or(T::zero());
    let four = T::of(4.0);
    let value = match model {
        NdfModel::AshikhminShirley { .. } => d / (four * oh * ni.max(no)),
        _ => {
            let g = if shadowing {
                smith_g1(model, frame, i) * smith_g1(model, frame, o)
            } else {
                T::one()
            };
            d * g / (four * ni * no)
        }
    };
    (value, oh)
}

/// The clamped cosine `max(n·i, 0)` as an SG, `1.17 · exp(2.133 (n·i − 1))` in the usual
/// sharpness convention (MJP, "SG Series" part 3): `(ν, c) = (1.0665, 1.17)` here. Used for the
/// diffuse term `∫ L(i) max(n·i, 0) di ≈ Σ_k ⟨SG_k, cos⟩`; its error against the true cosine is
/// measured in `tests/brdf.rs`.
pub const COSINE_SG: (f64, f64) = (1.0665, 1.17);

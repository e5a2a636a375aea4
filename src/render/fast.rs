//! `fast`: one SG light against the true microfacet BRDF by blurring the NDF's slope density
//! with the light, the NDF taken as a scale mixture of Gaussians (our method; docs/math.md §6.5).
//!
//! With `h ∝ (x, y, 1)` (slope `x`), `i = 2(o·h)h − o`, `di = 4(o·h) dω_h` and
//! `dω_h = (h·n)³ dx`, the specular integral under one unit SG light `L(i) = exp(s(i·p − 1))`
//! (`s = 2ν`) is `a = ∫ L(i(x)) P(x) K(x) dx`, with `P` the NDF's slope density (`∫ P dx = 1`)
//! and `K` the rest of the BRDF·cosine: `K = G2(i, o) (o·h)/((n·o)(n·h))` for Beckmann and GGX
//! (`G2 = G1(i) G1(o)`, 1 without shadowing), `K = min(1, n·i/n·o)` for Ashikhmin–Shirley; `b`
//! has the extra Fresnel weight `(1 − o·h)⁵`.
//!
//! 1. **The NDF as Gaussians**: `P(x) = E_W[N(x; 0, B/(2W))]`, `B = diag(b_x, b_y)`. Beckmann
//!    is one Gaussian (`W ≡ 1`, `B = diag(α_x², α_y²)`); GGX is the Student-t of 2 degrees of
//!    freedom, `W ~ Gamma(1)`, `B = diag(α_x², α_y²)` (exact); Ashikhmin–Shirley's slope density
//!    `∝ (1 + r²)^{−(e(φ)+3)/2}`, `e(φ) = n_u cos²φ + n_v sin²φ`, is taken as the Student-t of
//!    `m − 2` degrees of freedom, `W ~ Gamma(m/2 − 1)`, `B = m·diag(1/(n_u + 3), 1/(n_v + 3))`
//!    (the same curvature at `h = n`; exact when `n_u = n_v`), with `m = e(φ*) + 3` in the
//!    direction `φ*` of the product's peak `x*` (step 2; [`as_tail`] while that peak is sought,
//!    and continuously towards it where `|x*|` is within 1e-3 of the NDF's width). So
//!    `ln P = −(k + 1) ln(1 + xᵀB⁻¹x)` (`W ~ Gamma(k)`), or `−xᵀB⁻¹x`.
//! 2. **The product's peak**: `ln L = s(2(o·v)(p·v)/|v|² − o·p − 1)`, `v = (x, y, 1)`, exactly, so
//!    its gradient and Hessian are closed forms; damped Newton steps ([`Settings::newton`]) on
//!    `ln L + ln P` from the better of `h = n` and the light's half vector `normalize(o + p)`
//!    find the peak `x*` inside the horizon (`i_z > 0`: beyond it the BRDF is 0, and a light below
//!    the horizon would draw the search out to where `i` points at it).
//! 3. **The light as a quadratic in slope space** at `x*` (`LightQuad`): `ln L ≈ l + gᵀδ − ½ δᵀHδ`,
//!    `δ = x − x*`, with the exact Hessian (Gauss–Newton's `s JᵀJ`, `J = ∂i/∂x`, where it is not
//!    positive definite or where the quadratic's peak would exceed `ln L ≤ 0` by more than 1,
//!    blended linearly from [`PRECISION_BLEND`] of that headroom: no jump between the two).
//!    `H` is singular where `J` is (a peak at `o·h = 0`, as for a light at the antipode of the
//!    normal), so nothing below inverts it.
//! 4. **The blur is exact per Gaussian**, in precision form (`blur`): for the NDF Gaussian
//!    `N(x; 0, Q⁻¹)`, `Q = 2w B⁻¹`, with `A = H + Q` and `b = g − Q x*`,
//!    `ln ∫ L N(x; 0, Q⁻¹) dx = l − ½ x*ᵀQx* + ½ bᵀA⁻¹b + ½ ln(|Q|/|A|)`.
//!    The expectation over `W ~ Gamma(k)` is taken in `τ = ln(W/k)`: the integrand
//!    `e^{−k(e^τ − 1 − τ)} I(w)` (`w = k e^τ`, `I` the blur above) is found at its peak `τ*`
//!    (Newton on its exact derivatives, `mixture_log_integrand`) with its curvature `c`, and
//!    integrated by [`Settings::nodes`]-point Gauss–Hermite around `τ*` with spread `1/√c`
//!    ([`hermite`]), Gamma(k)'s normaliser as [`ln_gamma_gap`] (no large terms cancel for large
//!    `k`).
//! 5. **Per node** `w` the product lobe `N(x; 0, Q⁻¹) · L` is the Gaussian of covariance `A⁻¹`
//!    and mean `m_w = x* + A⁻¹b`; its share above the horizon (the disc
//!    `|x − o_xy/o_z| < 1/o_z`, taken as the half-plane tangent at the point nearest `m_w`) is
//!    `Φ(d/σ)` (as `ln Φ`, into one exponent with the blur's log), and `K` and the Fresnel weight
//!    are averaged over three sigma points (an equilateral triangle of radius
//!    [`SIGMA_SCALE`]`·√2` in `A⁻¹`'s whitened coordinates around the mean of the lobe cut by
//!    that half-plane, shrunk as a whole to [`SIGMA_SCALE`] of the scale at which its first
//!    point would reach the horizon where that is nearer: continuous, no jump where rounding
//!    moves a point across the horizon). So a light behind the lobe or below the horizon keeps
//!    its share: no hard zero.
//!
//! Diffuse: [`diffuse`], the integral of [`super::integrand::diffuse_integral`] with its pieces
//! where the light's circles lie wholly above or below the horizon in closed form and two
//! panels across it (within 1.2e-4 of it over `cos γ ∈ [−1, 1]`, `ν` 0.05 to 5e4, and 7.9e-5
//! of ground truth).
//!
//! GLSL twin: `glsl/fast.glsl`, function by function (`asg_fast_<name>` is `<name>` here or in
//! the submodules `mixture` (step 4) and `sym` (`Sym::<op>` for `asg_fast_sym_<op>`);
//! `asg_fast_light_terms`, the `fast` row's, is [`light_terms`]) at [`Settings::default`],
//! in f32 forms that do not cancel: `ln L = −ν|i − p|²`, and the mixture in `τ` as here.
//!
//! ```
//! use asg::render::fast::specular;
//! use asg::render::integrand::Point;
//! use asg::render::scene::{Material, Ndf};
//! use asg::render::shade::Prepared;
//! use asg::Vec3;
//!
//! let mat = Prepared::new(&Material {
//!     diffuse: [0.0; 3],
//!     specular: [1.0; 3],
//!     ndf: Ndf::Ggx { ax: 0.2, ay: 0.2 },
//!     fresnel: None,
//!     shadowing: true,
//! })?;
//! let o = Vec3::new(0.5f64.sin(), 0.0, 0.5f64.cos());
//! let mirror = Vec3::new(-o.x, -o.y, o.z);
//! let (a, b) = specular(&Point { mat: &mat, o }, mirror, 50.0);
//! assert!(a > 0.0 && b > 0.0 && b < a);
//! # Ok::<(), asg::Error>(())
//! ```

use std::f64::consts::PI;

use crate::math::brdf::smith_g1;
use crate::math::ndf::NdfModel;
use crate::math::product::sym2_eigen;
use crate::math::Vec3;

use super::integrand::{identity, schlick_weight, LightTerms, Point};

mod diffuse;
mod mixture;
mod sym;
use crate::error::Result;
pub use diffuse::{diffuse, DIFFUSE_PANELS};
use mixture::{blur, gamma_nodes, LightQuad};
pub use mixture::{exp_minus_linear, hermite, ln_gamma, ln_gamma_gap, MAX_NODES};
use sym::Sym;

/// The method's sizes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Settings {
    /// Gauss–Hermite nodes of the mixture integral (1 to [`MAX_NODES`]).
    pub nodes: usize,
    /// Most Newton steps of the product's peak (and of the mixture integrand's peak).
    pub newton: usize,
}

impl Default for Settings {
    /// 4 nodes, at most 4 Newton steps.
    fn default() -> Self {
        Self {
            nodes: 4,
            newton: 4,
        }
    }
}

/// Ashikhmin–Shirley's slope density as a Student-t while the product's peak is sought:
/// `m = ν_t + 2 = √((n_u + 3)(n_v + 3))` (`n + 3`, exact, when the exponents are equal).
///
/// ```
/// assert!((asg::render::fast::as_tail(10.0, 10.0) - 13.0).abs() < 1e-12);
/// ```
pub fn as_tail(nu: f64, nv: f64) -> f64 {
    (nu + 3.0).sqrt() * (nv + 3.0).sqrt()
}

/// The NDF's slope density as a mixture (module docs, step 1).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Mixture {
    /// One Gaussian `N(0, B/2)` (Beckmann).
    Gauss,
    /// `W ~ Gamma(k)`.
    Gamma(f64),
}

/// `B` and the mixture of the model (module docs, step 1).
fn mixture(model: &NdfModel<f64>, at: Option<[f64; 2]>) -> ((f64, f64), Mixture) {
    match *model {
        NdfModel::Beckmann { ax, ay } => ((ax * ax, ay * ay), Mixture::Gauss),
        NdfModel::Ggx { ax, ay } => ((ax * ax, ay * ay), Mixture::Gamma(1.0)),
        NdfModel::AshikhminShirley { nu, nv } => {
            let m = match at {
                // e(φ*) + 3, going over to as_tail continuously within 1e-3 of the NDF's width
                // of h = n (where φ* is rounding noise).
                Some([x, y]) => {
                    let eps = 1e-6 * (1.0 / (nu + 3.0) + 1.0 / (nv + 3.0));
                    (nu * x * x + nv * y * y + eps * (as_tail(nu, nv) - 3.0))
                        / (x * x + y * y + eps)
                        + 3.0
                }
                None => as_tail(nu, nv),
            };
            (
                (m / (nu + 3.0), m / (nv + 3.0)),
                Mixture::Gamma(0.5 * m - 1.0),
            )
        }
    }
}

/// `i(x)` and `∂i/∂x` (columns) at the slope `x`.
fn incident(o: Vec3<f64>, x: [f64; 2]) -> (Vec3<f64>, Vec3<f64>, Vec3<f64>, Vec3<f64>) {
    let rho = (1.0 + x[0] * x[0] + x[1] * x[1]).sqrt();
    let h = Vec3::new(x[0], x[1], 1.0) * (1.0 / rho);
    let oh = o.dot(h);
    let i = h * (2.0 * oh) - o;
    let dh = |e: Vec3<f64>, ha: f64| (e - h * ha) * (1.0 / rho);
    let dhx = dh(Vec3::new(1.0, 0.0, 0.0), h.x);
    let dhy = dh(Vec3::new(0.0, 1.0, 0.0), h.y);
    let di = |d: Vec3<f64>| h * (2.0 * o.dot(d)) + d * (2.0 * oh);
    (i, di(dhx), di(dhy), h)
}

/// `ln L`, its gradient and its Hessian at the slope `x` exactly (module docs, step 2), and
/// the Gauss–Newton Hessian `−s JᵀJ` (both of `ln L`, negative definite where they are).
fn light_derivs(o: Vec3<f64>, p: Vec3<f64>, s: f64, x: [f64; 2]) -> (f64, [f64; 2], Sym, Sym) {
    let (i, jx, jy, _) = incident(o, x);
    let gn = Sym {
        a: -s * jx.dot(jx),
        b: -s * jx.dot(jy),
        c: -s * jy.dot(jy),
    };
    let g = [s * jx.dot(p), s * jy.dot(p)];
    // ln L = s(2AB/R − o·p − 1), A = o·v, B = p·v, R = 1 + |x|².
    let r = 1.0 + x[0] * x[0] + x[1] * x[1];
    let aa = o.x * x[0] + o.y * x[1] + o.z;
    let bb = p.x * x[0] + p.y * x[1] + p.z;
    let (ov, pv) = ([o.x, o.y], [p.x, p.y]);
    let u = [bb * ov[0] + aa * pv[0], bb * ov[1] + aa * pv[1]];
    let ab = aa * bb;
    let hess = |a: usize, b: usize| {
        let delta = if a == b { 1.0 } else { 0.0 };
        let v = (ov[a] * pv[b] + pv[a] * ov[b]) / r
            - 2.0 * (u[a] * x[b] + x[a] * u[b]) / (r * r)
            - 2.0 * ab * delta / (r * r)
            + 8.0 * ab * x[a] * x[b] / (r * r * r);
        2.0 * s * v
    };
    let ex = Sym {
        a: hess(0, 0),
        b: hess(0, 1),
        c: hess(1, 1),
    };
    (s * (i.dot(p) - 1.0), g, ex, gn)
}

/// The exact Hessian of `ln L` where it is negative definite, else Gauss–Newton's.
fn concave(ex: Sym, gn: Sym) -> Sym {
    if ex.a < 0.0 && ex.det() > 0.0 {
        ex
    } else {
        gn
    }
}

/// `ln P` (up to a constant), its gradient, and a negative definite Hessian (the Student-t's
/// without its positive rank-one part).
fn ndf_derivs(model: &NdfModel<f64>, x: [f64; 2]) -> (f64, [f64; 2], Sym) {
    let ((bx, by), mix) = mixture(model, None);
    let (gx, gy) = (x[0] / bx, x[1] / by);
    let q = x[0] * gx + x[1] * gy;
    match mix {
        Mixture::Gauss => (-q, [-2.0 * gx, -2.0 * gy], Sym::diag(-2.0 / bx, -2.0 / by)),
        Mixture::Gamma(k) => {
            let c = 2.0 * (k + 1.0) / (1.0 + q);
            (
                -(k + 1.0) * q.ln_1p(),
                [-c * gx, -c * gy],
                Sym::diag(-c / bx, -c / by),
            )
        }
    }
}

/// `ln L + ln P` (up to a constant) at the slope `x` (module docs, step 2); `−∞` beyond the
/// horizon.
fn ln_product(pt: &Point<'_>, p: Vec3<f64>, s: f64, x: [f64; 2]) -> f64 {
    if !above_horizon(pt.o, x) {
        return f64::NEG_INFINITY;
    }
    light_derivs(pt.o, p, s, x).0 + ndf_derivs(&pt.mat.model, x).0
}

/// Whether the slope `x` reflects `o` above the horizon: `i_z > 0`, i.e.
/// `2(o_xy·x + o_z) > o_z(1 + |x|²)` (the disc `|x − o_xy/o_z| < 1/o_z`). The product's peak is
/// sought inside it: beyond it the BRDF is 0, and a light below the horizon would draw the
/// search out to where `i` points at it.
fn above_horizon(o: Vec3<f64>, x: [f64; 2]) -> bool {
    2.0 * (o.x * x[0] + o.y * x[1] + o.z) > o.z * (1.0 + x[0] * x[0] + x[1] * x[1])
}

/// Damped Newton on `ln L + ln P` (module docs, step 2) from the better of `h = n` and `start`,
/// inside the horizon ([`ln_product`] is `−∞` beyond it).
fn product_peak(pt: &Point<'_>, p: Vec3<f64>, s: f64, start: [f64; 2], steps: usize) -> [f64; 2] {
    let o = pt.o;
    let model = pt.mat.model;
    let f = |x: [f64; 2]| ln_product(pt, p, s, x);
    let mut x = [0.0, 0.0];
    let mut fx = f(x);
    let fs = f(start);
    if fs > fx {
        (x, fx) = (start, fs);
    }
    for _ in 0..steps {
        let (_, gl, ex, gn) = light_derivs(o, p, s, x);
        let (_, gp, hp) = ndf_derivs(&model, x);
        let h = concave(ex, gn).add(&hp);
        let g = [gl[0] + gp[0], gl[1] + gp[1]];
        let step = h.inv().mul(g);
        let mut d = [-step[0], -step[1]];
        let mut moved = false;
        for _ in 0..6 {
            let xn = [x[0] + d[0], x[1] + d[1]];
            let fnew = f(xn);
            if fnew > fx {
                (x, fx) = (xn, fnew);
                moved = true;
                break;
            }
            d = [0.5 * d[0], 0.5 * d[1]];
        }
        if !moved || d[0].hypot(d[1]) < 1e-9 * (1.0 + x[0].hypot(x[1])) {
            break;
        }
    }
    x
}

/// Where the light's precision (module docs, step 3) starts to blend the exact Hessian into
/// Gauss–Newton's: the share of the headroom `1 − l` that the exact quadratic's peak excess may
/// take before it does.
pub const PRECISION_BLEND: f64 = 0.75;

/// The light's precision at a slope from `ln L`'s value `l`, gradient `g`, exact Hessian `ex` and
/// Gauss–Newton's `gn` there. The exact `H = −ex` where it is positive definite and its
/// quadratic's peak excess `½gᵀH⁻¹g` is at most [`PRECISION_BLEND`] of the headroom `1 − l`
/// above `ln L ≤ 0`; `−gn` (whose peak never exceeds it) where `H` is not positive definite or
/// the excess reaches the headroom; linearly blended between, in the excess ratio
/// `ρ = ½gᵀadj(H)g / ((1 − l)|H|)`. Continuous: a ratio that rounding moves (f32 against f64)
/// moves the precision by as little.
fn light_precision(l: f64, g: [f64; 2], ex: Sym, gn: Sym) -> Sym {
    let (h, hg) = (ex.scale(-1.0), gn.scale(-1.0));
    if !(h.a > 0.0 && h.det() > 0.0) {
        return hg;
    }
    let adj = Sym {
        a: h.c,
        b: -h.b,
        c: h.a,
    };
    let rho = 0.5 * adj.quad(g) / ((1.0 - l) * h.det());
    let t = ((rho - PRECISION_BLEND) / (1.0 - PRECISION_BLEND)).clamp(0.0, 1.0);
    h.scale(1.0 - t).add(&hg.scale(t))
}

/// The standard normal's `ln Φ(z)` and `φ(z)/Φ(z)`, in logs so that a lobe far beyond the
/// horizon (a tiny `Φ` times a huge Gaussian value) is a sum of logs, not an overflow times an
/// underflow (in f32 the product is out of range long before it is small).
fn ln_normal_cdf_ratio(z: f64) -> (f64, f64) {
    let ln_pdf = -0.5 * z * z - 0.5 * (2.0 * PI).ln();
    if z < -6.0 {
        let z2 = 1.0 / (z * z);
        let ratio = -z / (1.0 - z2 + 3.0 * z2 * z2 - 15.0 * z2 * z2 * z2);
        return (ln_pdf - ratio.ln(), ratio);
    }
    let cdf = 0.5 * libm::erfc(-z / std::f64::consts::SQRT_2);
    (cdf.ln(), ln_pdf.exp() / cdf)
}

/// `K` and the Fresnel weight at the slope `x` (module docs), with `G1(o) = g1o` given; `x` is
/// above the horizon.
fn factors(pt: &Point<'_>, x: [f64; 2], g1o: f64) -> (f64, f64) {
    let o = pt.o;
    let (i, _, _, h) = incident(o, x);
    let oh = o.dot(h).max(0.0);
    let iz = i.z.max(1e-9);
    let k = match pt.mat.model {
        NdfModel::AshikhminShirley { .. } => (iz / o.z).min(1.0),
        model => {
            let g = if pt.mat.material.shadowing {
                let id = identity();
                let i = Vec3::new(i.x, i.y, iz).normalize();
                smith_g1(&model, &id, i) * g1o
            } else {
                1.0
            };
            g * oh / (o.z * h.z)
        }
    };
    (k, schlick_weight(oh))
}

/// The sigma points' scale: they lie at `SIGMA_SCALE · √2` in the product lobe's whitened
/// coordinates, or at `SIGMA_SCALE` of the scale at which the first would reach the horizon where
/// that is nearer. Measured (`examples/fast_accuracy --step 23 --domain 400 --seed 11`), grid
/// median / p90 / max and domain median / p90: 0.55 / 5.4 / 30.1 % and 0.96 / 20.9 % at 0.7;
/// 0.76 / 7.5 / 57.7 % and 0.95 / 22.1 % at 1 (the covariance-matching triangle); 0.72 / 11.4 /
/// 30.0 % and 1.20 / 25.6 % at 0 (the mean alone).
pub const SIGMA_SCALE: f64 = 0.7;

/// `K` and the Fresnel weight of the product lobe of mean `at` and covariance `c` (module docs,
/// step 5): averaged over three sigma points, an equilateral triangle in `c`'s whitened
/// coordinates scaled by [`SIGMA_SCALE`] and shrunk as a whole where needed to stay inside the
/// horizon (the disc of centre `cxy`, radius `r`): continuous in its inputs, so that rounding
/// (f32 against f64) moves the value by as little. The triangle's orientation is fixed by the
/// larger axis taken at an angle in `(0.3 − π/2, 0.3 + π/2]` (not at `±π/2`, where rounding
/// would turn it by π in a symmetric view).
fn lobe_factors(
    pt: &Point<'_>,
    at: [f64; 2],
    c: &Sym,
    cxy: [f64; 2],
    r: f64,
    g1o: f64,
) -> (f64, f64) {
    let (e1, e2, psi) = sym2_eigen(c.a, c.b, c.c);
    // The larger axis at an angle in (0.3 − π/2, 0.3 + π/2]: a vector along a coordinate axis
    // (a symmetric view) keeps its sign under rounding, and the triangle its orientation.
    let (cp, sp) = match (psi.cos(), psi.sin()) {
        (c, s) if s <= -(0.3f64.cos()) => (-c, -s),
        v => v,
    };
    let (s1, s2) = (e1.max(0.0).sqrt(), e2.max(0.0).sqrt());
    // The triangle's offsets from `at` at whitened radius √2.
    let offsets: [[f64; 2]; 3] = std::array::from_fn(|j| {
        let ang = 0.5 + j as f64 * 2.0 * PI / 3.0;
        let (z1, z2) = (2f64.sqrt() * ang.cos(), 2f64.sqrt() * ang.sin());
        [s1 * z1 * cp - s2 * z2 * sp, s1 * z1 * sp + s2 * z2 * cp]
    });
    // The scale ρ ≤ 1 at which the first point reaches the horizon: the positive root of
    // |q + ρu|² = r², q = at − cxy (0 where `at` itself is not inside).
    let q = [at[0] - cxy[0], at[1] - cxy[1]];
    let cq = q[0] * q[0] + q[1] * q[1] - r * r;
    let rho = match cq < 0.0 {
        false => 0.0,
        true => offsets
            .iter()
            .map(|u| {
                let (uu, uq) = (u[0] * u[0] + u[1] * u[1], u[0] * q[0] + u[1] * q[1]);
                -cq / (uq + (uq * uq - uu * cq).sqrt())
            })
            .fold(1.0f64, f64::min),
    };
    let scale = SIGMA_SCALE * rho;
    let (mut ka, mut kb) = (0.0, 0.0);
    for u in offsets {
        let (k, fw) = factors(pt, [at[0] + scale * u[0], at[1] + scale * u[1]], g1o);
        ka += k / 3.0;
        kb += k * fw / 3.0;
    }
    (ka, kb)
}

/// The [`LightTerms`] of the unit SG light `exp(2ν(v·p − 1))` (`p` local) at a point by the
/// method of the module docs: `(a, b)` of [`specular`], and [`diffuse`] where the material has a
/// diffuse albedo (the `fast` row of [`super::method::ShadingMethod`]).
pub fn light_terms(pt: &Point<'_>, p: Vec3<f64>, nu: f64) -> Result<LightTerms> {
    let (a, b) = specular(pt, p, nu);
    Ok(LightTerms {
        a,
        b,
        diffuse: if pt.mat.material.diffuse.iter().any(|&d| d > 0.0) {
            diffuse(p.z, nu)
        } else {
            0.0
        },
    })
}

/// `(a, b)` of [`LightTerms`] for the unit SG light `exp(2ν(v·p − 1))` (`p`
/// local, `pt.o` above the surface) by the method of the module docs with
/// [`Settings::default`].
pub fn specular(pt: &Point<'_>, p: Vec3<f64>, nu: f64) -> (f64, f64) {
    specular_with(pt, p, nu, &Settings::default())
}

/// [`specular`] with the given [`Settings`].
pub fn specular_with(pt: &Point<'_>, p: Vec3<f64>, nu: f64, set: &Settings) -> (f64, f64) {
    let o = pt.o;
    if o.z.is_nan() || o.z <= 0.0 {
        return (0.0, 0.0);
    }
    let s = 2.0 * nu;
    let hl = o + p;
    let start = if hl.z > 1e-3 * hl.length() {
        [hl.x / hl.z, hl.y / hl.z]
    } else {
        [0.0, 0.0]
    };
    let xs = product_peak(pt, p, s, start, set.newton);
    // The light's quadratic at the peak (step 3).
    let (l, g, ex, gn) = light_derivs(o, p, s, xs);
    let q = LightQuad {
        l,
        g,
        h: light_precision(l, g, ex, gn),
        xs,
    };
    // The mixture's nodes (step 4).
    let ((bx, by), mix) = mixture(&pt.mat.model, Some(xs));
    let d = (2.0 / bx, 2.0 / by);
    let mut nodes = [(0.0, 1.0); MAX_NODES];
    let count = match mix {
        Mixture::Gauss => 1,
        Mixture::Gamma(k) => gamma_nodes(k, &q, d, (set.nodes, set.newton), &mut nodes),
    };
    // Per node the product lobe, its horizon share and its factors (step 5).
    let (cxy, r) = ([o.x / o.z, o.y / o.z], 1.0 / o.z);
    let g1o = match pt.mat.model {
        NdfModel::AshikhminShirley { .. } => 1.0,
        _ if !pt.mat.material.shadowing => 1.0,
        model => smith_g1(&model, &identity(), o),
    };
    let (mut a, mut b) = (0.0, 0.0);
    for &(lw, w) in &nodes[..count] {
        let (ln_blur, m, c, _, _) = blur(&q, d, w);
        let (dx, dy) = (m[0] - cxy[0], m[1] - cxy[1]);
        let dist = dx.hypot(dy);
        let (ln_frac, at) = if dist > 1e-12 * r {
            let u = [dx / dist, dy / dist];
            let sd = c.quad(u).sqrt();
            let (ln_cdf, ratio) = ln_normal_cdf_ratio((r - dist) / sd);
            let shift = -sd * ratio;
            (ln_cdf, [m[0] + u[0] * shift, m[1] + u[1] * shift])
        } else {
            (0.0, m)
        };
        // The lobe's value above the horizon: its weight, blur and share as one exponent.
        let weight = (lw + ln_blur + ln_frac).exp();
        if !(weight.is_finite() && weight > 0.0) {
            continue;
        }
        let (ka, kb) = lobe_factors(pt, at, &c, cxy, r, g1o);
        a += weight * ka;
        b += weight * kb;
    }
    if a.is_finite() && b.is_finite() {
        (a, b)
    } else {
        (0.0, 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GLSL: &str = include_str!("../../glsl/fast.glsl");

    /// The GLSL twin's sizes are [`Settings::default`]'s.
    #[test]
    fn glsl_settings_are_the_default() {
        let set = Settings::default();
        for (name, value) in [
            ("NODES", set.nodes),
            ("NEWTON", set.newton),
            ("DIFFUSE_PANELS", diffuse::DIFFUSE_PANELS),
        ] {
            let line = format!("const int ASG_FAST_{name} = {value};");
            assert!(GLSL.contains(&line), "fast.glsl lacks {line}");
        }
        for (name, value) in [
            ("SIGMA_SCALE", SIGMA_SCALE),
            ("PRECISION_BLEND", PRECISION_BLEND),
        ] {
            let line = format!("const float ASG_FAST_{name} = {value};");
            assert!(GLSL.contains(&line), "fast.glsl lacks {line}");
        }
    }
}

//! The `cubature` shading method: cubature of the true BRDF·cosine against one SG light in
//! half-vector slope space (our method; docs/math.md §6.3), light by light ([`light_terms`]); its
//! diffuse is [`diffuse_integral`](super::integrand::diffuse_integral). GLSL twin: `asg_cubature_light_terms` (`glsl/shading.glsl`).
//!
//! With `h ∝ (x, y, 1)` in the local frame, `i = 2(o·h)h − o` and `di = 4(o·h) dω_h`,
//! `dω_h = dx dy / (1 + x² + y²)^{3/2}`, the specular integral is
//! `∫∫ J(x, y) dx dy`, `J = L(i) f_s(i, o) (n·i) 4(o·h) / (1 + x² + y²)^{3/2}`, and `n·i > 0` is the
//! disc `|(x, y) − o_xy/o_z| < 1/o_z` (the horizon, cut exactly on every ray).
//!
//! 1. **Guide**: from the best of the starts `h = n`, the half vector of the light's axis and,
//!    for an axis at or below the horizon, that of the light's brightest direction above it
//!    ([`horizon_start`]), a few
//!    damped Newton steps on `−ln J` (finite differences; Ashikhmin–Shirley's `min(1, n·i/n·o)`
//!    kink is left out of the guide) find the peak `x*` and the Hessian `H`.
//! 2. **Rule**: in the whitened coordinates `w` (`x = x* + H^{−1/2} w`) a polar rule: `N_φ`
//!    equally spaced rays, and on each `N_r`-point Gauss–Legendre in `u = 1 − (1 + r²/4)^{−1}`,
//!    the radial CDF of the Student-t(2) profile `g(r) = (1 + r²/4)^{−2}` of unit curvature, so
//!    the rule is exact for a pure GGX lobe (GGX's slope density is that profile) and keeps its
//!    heavy tails; each ray stops where it leaves the horizon disc.
//!
//! Cost: at most `9·newton + N_r·N_φ` evaluations of the true BRDF and the light per light.

use super::integrand::{schlick_weight, specular_integrand, LightTerms, Point};
use crate::error::Result;
use crate::math::ndf::NdfModel;
use crate::math::Vec3;

/// [`LightTerms`] of the unit SG light `exp(2ν(v·p − 1))` (`p` local, unit) by the cubature:
/// `(a, b)` by [`specular`] with the default [`Rule`], the diffuse by [`diffuse_integral`](super::integrand::diffuse_integral) (where
/// the material has one). Never fails (a `Result` as every method's terms). GLSL twin:
/// `asg_cubature_light_terms`.
pub fn light_terms(pt: &Point<'_>, p: Vec3<f64>, nu: f64) -> Result<LightTerms> {
    let (a, b) = specular(pt, p, nu, &Rule::default());
    Ok(LightTerms {
        a,
        b,
        diffuse: pt.diffuse(p, nu),
    })
}

thread_local! {
    /// Evaluations of the integrand on this thread (for cost reports, [`evaluations`]).
    static EVALUATIONS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// How many times this thread has evaluated the BRDF·light integrand so far (cost reports).
pub fn evaluations() -> usize {
    EVALUATIONS.with(|c| c.get())
}

/// Whitened distance from the guide's peak to the horizon below which the polar rule doubles
/// its rays and adds two radial nodes.
pub const HORIZON_BULK: f64 = 4.0;

/// The cubature's sizes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rule {
    /// Radial Gauss–Legendre nodes per ray.
    pub radial: usize,
    /// Rays.
    pub rays: usize,
    /// Most Newton steps of the guide.
    pub newton: usize,
}

impl Default for Rule {
    /// 6 radial nodes × 10 rays, at most 4 Newton steps.
    fn default() -> Self {
        Self {
            radial: 6,
            rays: 10,
            newton: 4,
        }
    }
}

/// The local half vector's slope `(x, y)` → the integrand `J` of the module docs, and `o·h`.
fn eval(pt: &Point<'_>, p: Vec3<f64>, nu: f64, x: f64, y: f64) -> (f64, f64) {
    EVALUATIONS.with(|c| c.set(c.get() + 1));
    let q = 1.0 + x * x + y * y;
    let h = Vec3::new(x, y, 1.0) * (1.0 / q.sqrt());
    let oh = pt.o.dot(h);
    if oh <= 0.0 {
        return (0.0, 0.0);
    }
    let i = h * (2.0 * oh) - pt.o;
    if i.z <= 0.0 {
        return (0.0, oh);
    }
    let (v, _) = specular_integrand(pt, p, nu, i);
    (v * 4.0 * oh / (q * q.sqrt()), oh)
}

/// `−ln` of the guide: `J` without Ashikhmin–Shirley's kink factor `min(1, n·i/n·o)`.
fn guide(pt: &Point<'_>, p: Vec3<f64>, nu: f64, x: f64, y: f64) -> f64 {
    let (v, oh) = eval(pt, p, nu, x, y);
    if v.is_nan() || v <= 0.0 {
        return f64::INFINITY;
    }
    let mut g = -v.ln();
    if let NdfModel::AshikhminShirley { .. } = pt.mat.model {
        let ni = 2.0 * oh / (1.0 + x * x + y * y).sqrt() - pt.o.z;
        let ni = ni.max(1e-300);
        if ni < pt.o.z {
            g -= (pt.o.z / ni).ln();
        }
    }
    g
}

/// A first slope-space width of the integrand: the narrower of the NDF's and the light's.
fn first_width(pt: &Point<'_>, nu: f64) -> f64 {
    let alpha = match pt.mat.model {
        NdfModel::AshikhminShirley { nu: a, nv: b } => (2.0 / (a.max(b) + 2.0)).sqrt(),
        NdfModel::Beckmann { ax, ay } | NdfModel::Ggx { ax, ay } => ax.min(ay),
    };
    (0.5 * alpha)
        .min(0.5 / (2.0 * nu).sqrt() * pt.o.z.max(0.05))
        .max(1e-6)
}

/// The slope of the half vector toward the direction `i*` where the light times the cosine,
/// `exp(2ν(i·p − 1)) (n·i)`, peaks: in the light's azimuth at the elevation `e*` where
/// `2ν sin(e − e_p) = cot e`, to first order `e* = (e_p + √(e_p² + 2/ν))/2` (`e_p` the
/// axis's elevation, negative below the horizon). For a sharp light well above the horizon
/// `i* ≈ p`; for one at or below it `i*` lies just above the horizon, where the integrand's
/// mass is when the BRDF's lobe is elsewhere. `None` for a light whose axis is above the
/// horizon (the axis is a start of its own there: a start at `i*` can pull the guide onto the
/// light's side of a two-peaked integrand, away from most of its mass), one at the zenith, or a
/// half vector below the horizon. GLSL twin: `asg_cubature_horizon_start`.
///
/// ```
/// use asg::math::Vec3;
/// use asg::render::cubature::horizon_start;
/// // Seen from the zenith, a light 4° below the horizon: the start's direction lies above it
/// // in the light's azimuth, so the half vector leans toward +x.
/// let (o, e) = (Vec3::new(0.0, 0.0, 1.0), -4f64.to_radians());
/// let p = Vec3::new(e.cos(), 0.0, e.sin());
/// let (x, y) = horizon_start(o, p, 100.0).unwrap();
/// assert!(x > 0.5 && y == 0.0);
/// ```
pub fn horizon_start(o: Vec3<f64>, p: Vec3<f64>, nu: f64) -> Option<(f64, f64)> {
    let horizontal = p.x.hypot(p.y);
    if horizontal < 1e-9 {
        return None;
    }
    let ep = p.z.clamp(-1.0, 1.0).asin();
    if ep > 0.0 {
        // Above the horizon the light's axis itself is a start.
        return None;
    }
    let e = (0.5 * (ep + (ep * ep + 2.0 / nu).sqrt())).clamp(1e-4, 0.5 * std::f64::consts::PI);
    let i = Vec3::new(
        e.cos() * p.x / horizontal,
        e.cos() * p.y / horizontal,
        e.sin(),
    );
    let h = o + i;
    (h.z > 1e-6).then(|| (h.x / h.z, h.y / h.z))
}

/// Distance from `(x, y)` to the horizon circle (negative outside).
fn to_horizon(pt: &Point<'_>, x: f64, y: f64) -> f64 {
    let (cx, cy) = (pt.o.x / pt.o.z, pt.o.y / pt.o.z);
    1.0 / pt.o.z - (x - cx).hypot(y - cy)
}

/// Gradient and Hessian of `f` at `(x, y)` by central differences with step `d`.
fn derivatives(
    f: &impl Fn(f64, f64) -> f64,
    x: f64,
    y: f64,
    f0: f64,
    d: f64,
) -> ([f64; 2], [f64; 3]) {
    let (px, mx, py, my) = (f(x + d, y), f(x - d, y), f(x, y + d), f(x, y - d));
    let (pp, pm, mp, mm) = (
        f(x + d, y + d),
        f(x + d, y - d),
        f(x - d, y + d),
        f(x - d, y - d),
    );
    let g = [(px - mx) / (2.0 * d), (py - my) / (2.0 * d)];
    let h = [
        (px - 2.0 * f0 + mx) / (d * d),
        (pp - pm - mp + mm) / (4.0 * d * d),
        (py - 2.0 * f0 + my) / (d * d),
    ];
    (g, h)
}

/// `(a, b)` of [`super::point::LightTerms`] for the unit SG light `exp(2ν(v·p − 1))` (`p` local)
/// by the cubature of the module docs.
pub fn specular(pt: &Point<'_>, p: Vec3<f64>, nu: f64, rule: &Rule) -> (f64, f64) {
    let f = |x: f64, y: f64| guide(pt, p, nu, x, y);
    // Starts: h = n, the half vector of the light's axis and that of the light's brightest
    // direction above the horizon.
    let mut best = (f(0.0, 0.0), 0.0, 0.0);
    let hl = pt.o + p;
    if hl.z > 1e-6 {
        let (x, y) = (hl.x / hl.z, hl.y / hl.z);
        let v = f(x, y);
        if v < best.0 {
            best = (v, x, y);
        }
    }
    if let Some((x, y)) = horizon_start(pt.o, p, nu) {
        let v = f(x, y);
        if v < best.0 {
            best = (v, x, y);
        }
    }
    let (mut fx, mut x, mut y) = best;
    if !fx.is_finite() {
        return (0.0, 0.0);
    }
    let mut width = first_width(pt, nu);
    let mut hess = [1.0 / (width * width), 0.0, 1.0 / (width * width)];
    for step in 0..=rule.newton {
        let room = to_horizon(pt, x, y);
        let d = (0.25 * width).min(0.3 * room).max(1e-9);
        let (g, h) = derivatives(&f, x, y, fx, d);
        if !(g.iter().chain(h.iter()).all(|v| v.is_finite())) {
            break;
        }
        let det = h[0] * h[2] - h[1] * h[1];
        let pd = h[0] > 0.0 && det > 0.0;
        if pd {
            hess = h;
            let lmax = 0.5 * (h[0] + h[2]) + (0.25 * (h[0] - h[2]).powi(2) + h[1] * h[1]).sqrt();
            width = 1.0 / lmax.sqrt();
        }
        if step == rule.newton {
            break;
        }
        let (mut sx, mut sy) = if pd {
            (
                -(h[2] * g[0] - h[1] * g[1]) / det,
                -(h[0] * g[1] - h[1] * g[0]) / det,
            )
        } else {
            let gn = g[0].hypot(g[1]).max(1e-300);
            (-g[0] / gn * width, -g[1] / gn * width)
        };
        let len = sx.hypot(sy);
        let cap = 0.5 * room;
        if len > cap {
            sx *= cap / len;
            sy *= cap / len;
        }
        let mut moved = false;
        for _ in 0..8 {
            let v = f(x + sx, y + sy);
            if v < fx {
                x += sx;
                y += sy;
                fx = v;
                moved = true;
                break;
            }
            sx *= 0.5;
            sy *= 0.5;
        }
        if !moved || sx.hypot(sy) < 1e-3 * width {
            // Converged: one more pass for the Hessian at the final point.
            if moved {
                continue;
            }
            break;
        }
    }
    polar_rule(pt, p, nu, rule, (x, y), hess)
}

/// The polar Student-t(2) rule of the module docs around `centre` with the Hessian `hess` of
/// `−ln J` (made positive definite).
fn polar_rule(
    pt: &Point<'_>,
    p: Vec3<f64>,
    nu: f64,
    rule: &Rule,
    centre: (f64, f64),
    hess: [f64; 3],
) -> (f64, f64) {
    let (e1, e2, psi) = crate::math::product::sym2_eigen(hess[0], hess[1], hess[2]);
    let floor = 1e-6 * e1.abs().max(1e-12);
    let (e1, e2) = (e1.abs().max(floor), e2.abs().max(floor));
    let (c, s) = (psi.cos(), psi.sin());
    // Columns of H^{-1/2}: u1/√e1, u2/√e2.
    let (a1, a2) = (
        [c / e1.sqrt(), s / e1.sqrt()],
        [-s / e2.sqrt(), c / e2.sqrt()],
    );
    let jac = 1.0 / (e1 * e2).sqrt();
    let (ox, oy) = (pt.o.x / pt.o.z, pt.o.y / pt.o.z);
    let r0 = 1.0 / pt.o.z;
    // Where the ray centre + r d(φ) leaves the horizon disc (centre inside): r_max(φ).
    let (qx, qy) = (centre.0 - ox, centre.1 - oy);
    let cc = qx * qx + qy * qy - r0 * r0;
    let exit = |phi: f64| {
        let (cp, sp) = (phi.cos(), phi.sin());
        let d = [a1[0] * cp + a2[0] * sp, a1[1] * cp + a2[1] * sp];
        let aa = d[0] * d[0] + d[1] * d[1];
        let bb = 2.0 * (d[0] * qx + d[1] * qy);
        let rmax = if cc < 0.0 {
            -2.0 * cc / (bb + (bb * bb - 4.0 * aa * cc).sqrt())
        } else {
            0.0
        };
        (d, rmax)
    };
    // A horizon through the bulk of the lobe (within HORIZON_BULK whitened widths) makes the ray
    // integrals a rough function of φ: twice the rays and two more radial nodes there.
    let near = (0..32)
        .map(|k| exit(k as f64 * std::f64::consts::TAU / 32.0).1)
        .fold(f64::INFINITY, f64::min);
    let (rays, radial) = if near < HORIZON_BULK {
        (2 * rule.rays, rule.radial + 2)
    } else {
        (rule.rays, rule.radial)
    };
    let gl = super::shade::gauss_legendre(radial);
    let (mut a, mut b) = (0.0, 0.0);
    for k in 0..rays {
        let phi = (k as f64 + 0.5) * std::f64::consts::TAU / rays as f64;
        let (d, rmax) = exit(phi);
        let umax = if cc < 0.0 {
            let t = rmax * rmax / 4.0;
            t / (1.0 + t)
        } else {
            1.0
        };
        for &(xg, wg) in &gl {
            let u = 0.5 * umax * (xg + 1.0);
            let w = 0.5 * umax * wg;
            // r² = 4u/(1 − u); g(r) = (1 − u)²; ∫ F r dr = ∫ F/g · 2 du.
            let r = (4.0 * u / (1.0 - u)).sqrt();
            let g = (1.0 - u) * (1.0 - u);
            let (v, oh) = eval(pt, p, nu, centre.0 + r * d[0], centre.1 + r * d[1]);
            if v == 0.0 {
                continue;
            }
            let wt = w * 2.0 / g * jac * std::f64::consts::TAU / rays as f64;
            a += wt * v;
            b += wt * v * schlick_weight(oh);
        }
    }
    (a, b)
}

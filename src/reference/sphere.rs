//! Nested adaptive quadrature over the unit sphere, steered by hints about where the integrand's
//! features are.
//!
//! Coordinates are attached to a chosen frame `[x, y, z]` (normally the sharpest lobe's):
//!
//! ```text
//! v(α, β) = sin α · x + cos α sin β · y + cos α cos β · z,   α ∈ [−π/2, π/2],  β ∈ [−π, π],
//! dω = cos α dα dβ.
//! ```
//!
//! The frame's own lobe then separates: `G = c · e^{−λ sin²α} · e^{−μ cos²α sin²β} · max(cos α cos β, 0)`,
//! its narrow direction is the outer variable α and its kink (`β = ±π/2`) sits at fixed breakpoints.
//! The poles of the coordinates (`±x`) lie on the frame lobe's "equator", where the smooth term of a
//! sharp lobe has long vanished.
//!
//! The outer integral over α and, at every outer node, the inner integral over β are adaptive
//! Gauss–Kronrod ([`super::quad`]). Breakpoints come from [`Hint`]s: for every lobe the location of
//! its peak (graded geometrically from the lobe's width up to 12 widths, so features of every
//! scale in between are bracketed), of its long narrow band if it is elongated, and of its
//! hemisphere boundary (`max(v·z, 0)` has a kink there). On each inner circle `α = const` these
//! become the β where the circle passes closest to the peak, where it crosses the band (graded at
//! the band's width along the circle), and where it crosses the boundary; in α, the latitudes of
//! the peaks and the latitudes where the circles become tangent to bands and boundaries (graded).
//! Where a band meets another band or a boundary, a point is added (the integrand has a feature of
//! the band's width in both coordinates there).
//!
//! Inner integrals on the initial outer panels run to a relative tolerance (a tenth of the outer
//! one); those panels give the integral's scale, and every later inner integral may also stop at an
//! absolute tolerance of 5 % of the final target, so circles where the integrand is negligible (but
//! not zero) cost a few panels, not a full relative-accuracy integration.
//!
//! **What a hint is needed for.** The adaptivity refines where its error estimates are large; it
//! cannot see a feature much narrower than the panel that contains it and which falls between that
//! panel's 15 nodes. Every feature narrower than about 1/10 of the sphere must therefore be near a
//! hint: lobes ([`Hint::of_asg`], [`Hint::of_sg`]) and, for products of lobes, the product's peak,
//! which can lie far from every factor's axis in units of their widths ([`find_peak`]).

use std::cell::Cell;
use std::f64::consts::{FRAC_PI_2, PI};

use super::quad::{
    self, graded, graded_periodic_within, graded_within, wrap_angle, Estimate, Options,
};
use crate::math::{Asg, Frame, Sg, Vec3};

/// Error targets of [`integrate`]: the result aims at `|error| ≤ max(abs, rel · |I|)`.
///
/// Give an `abs` for integrands that may be rounding noise (squared differences of nearly equal
/// functions): a relative target can not be met on noise, and the quadrature then runs to its
/// bisection caps (slow, though still finite).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    /// Relative error target.
    pub rel: f64,
    /// Absolute error target.
    pub abs: f64,
}

impl Default for Tolerance {
    /// `rel = 1e-11`, `abs = 0`: the reference accuracy.
    fn default() -> Self {
        Self {
            rel: 1e-11,
            abs: 0.0,
        }
    }
}

impl Tolerance {
    /// A relative tolerance only.
    pub fn rel(rel: f64) -> Self {
        Self { rel, abs: 0.0 }
    }
}

/// Where an integrand has a feature the quadrature must not miss (unit vectors in world space).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Hint {
    /// A feature centred on the unit direction `axis` with angular scale `width` (radians; its
    /// narrowest, for an anisotropic feature), negligible beyond 12 widths: breakpoints are graded
    /// from `width` up to 12 widths, and circles farther than that ignore the hint. Gaussian lobes
    /// `e^{−b θ²}` qualify with `width = 1/√(1 + b)` ([`width_of_bandwidth`]); a feature elongated
    /// more than about 2:1 also needs a [`Hint::Band`] along its long direction.
    Point {
        /// Where the feature is centred.
        axis: Vec3<f64>,
        /// Its angular scale (its narrowest, for an anisotropic feature).
        width: f64,
    },
    /// Mass concentrated near the great circle `v·normal = 0`, within the angular half-width
    /// `width` (the long narrow band of an elongated lobe).
    Band {
        /// Unit normal of the great circle.
        normal: Vec3<f64>,
        /// Angular half-width of the band.
        width: f64,
    },
    /// A kink (derivative jump) on the great circle `v·normal = 0`: the hemisphere boundary of an
    /// ASG's smooth term `max(v·z, 0)`.
    Kink {
        /// Unit normal of the great circle.
        normal: Vec3<f64>,
    },
}

/// How far (in widths) a point's or a band's breakpoints reach: a Gaussian lobe is below
/// `e^{−144}` of its peak there.
const REACH: f64 = 12.0;
/// Inner integrals run this much tighter than the outer one (relative).
const INNER_REL_FACTOR: f64 = 0.1;
/// Share of the final target left to all inner integrals together (absolute).
const INNER_ABS_SHARE: f64 = 0.05;
/// Tangencies closer to a pole than this need no grading: the region where the inner integral
/// changes character has radius ~d0 around the pole, and its quadrature error scales like d0³.
const POLE_SCALE: f64 = 1e-4;
/// Bisection caps of the outer and of each inner integral.
const OUTER_SPLITS: usize = 3000;
const INNER_SPLITS: usize = 3000;

/// The angular scale `1/√(1 + b)` of a lobe with bandwidth `b` (`e^{−b θ²}` falls to `1/e` at
/// `θ = 1/√b`; the `+1` keeps broad lobes at the scale of the sphere).
pub fn width_of_bandwidth(b: f64) -> f64 {
    1.0 / (1.0 + b.max(0.0)).sqrt()
}

impl Hint {
    /// The hints of an ASG: its peak (at the width of its larger bandwidth), its band (the great
    /// circle `v·x = 0` of the larger-bandwidth axis) when it is elongated more than 2:1, and its
    /// hemisphere boundary.
    pub fn of_asg(g: &Asg<f64>) -> Vec<Hint> {
        let g = g.sorted();
        let (l, m) = (g.lambda(), g.mu());
        let w = width_of_bandwidth(l);
        let mut h = vec![Hint::Point {
            axis: g.frame().z(),
            width: w,
        }];
        if 1.0 + l > 4.0 * (1.0 + m) {
            h.push(Hint::Band {
                normal: g.frame().x(),
                width: w,
            });
        }
        // Always, even when the lobe is negligible at its boundary relative to its peak: in a
        // product the other factor can make that boundary region the whole integrand.
        h.push(Hint::Kink {
            normal: g.frame().z(),
        });
        h
    }

    /// The hint of an SG: its peak at the width `1/√(1 + ν)`.
    pub fn of_sg(s: &Sg<f64>) -> Vec<Hint> {
        vec![Hint::Point {
            axis: s.axis(),
            width: width_of_bandwidth(s.nu()),
        }]
    }

    /// The narrowest width among `hints` (1 when there is none with a width).
    pub fn min_width(hints: &[Hint]) -> f64 {
        hints
            .iter()
            .filter_map(|h| match *h {
                Hint::Point { width, .. } | Hint::Band { width, .. } => Some(width),
                Hint::Kink { .. } => None,
            })
            .fold(1.0, f64::min)
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Point,
    Band,
    Kink,
}

/// A hint in the integration frame's coordinates.
#[derive(Clone, Copy, Debug)]
struct Local {
    kind: Kind,
    /// Component along the frame's `x` (the α direction).
    lx: f64,
    /// `hypot(l·y, l·z)`.
    r: f64,
    /// `atan2(l·y, l·z)`: the azimuth β of the vector.
    beta: f64,
    /// `asin(l·x)`: the latitude α of the vector.
    alpha: f64,
    width: f64,
}

/// `hints` plus a point at both intersections of every band's great circle with every other band's
/// or kink's (at the band's width): where a band is cut by a hemisphere boundary or crosses another
/// band, the integrand has a feature of the band's width in *both* coordinates, which no single hint
/// locates in α.
fn with_crossings(hints: &[Hint]) -> Vec<Hint> {
    let mut out: Vec<Hint> = Vec::with_capacity(hints.len());
    for h in hints {
        if !out.contains(h) {
            out.push(*h);
        }
    }
    let hints = out.clone();
    for (i, h) in hints.iter().enumerate() {
        let Hint::Band { normal: n1, width } = *h else {
            continue;
        };
        for (j, o) in hints.iter().enumerate() {
            let (n2, w) = match *o {
                Hint::Band { normal, width: w2 } if j > i => (normal, width.min(w2)),
                Hint::Kink { normal } => (normal, width),
                _ => continue,
            };
            let c = n1.cross(n2);
            if c.length() > 1e-9 {
                let p = c.normalize();
                out.push(Hint::Point { axis: p, width: w });
                out.push(Hint::Point { axis: -p, width: w });
            }
        }
    }
    out
}

struct Plan {
    x: Vec3<f64>,
    y: Vec3<f64>,
    z: Vec3<f64>,
    hints: Vec<Local>,
    outer: Vec<f64>,
}

impl Plan {
    fn new(frame: &Frame<f64>, hints: &[Hint]) -> Self {
        let hints: Vec<Local> = with_crossings(hints)
            .iter()
            .filter_map(|h| {
                let (kind, v, width) = match *h {
                    Hint::Point { axis, width } => (Kind::Point, axis, width),
                    Hint::Band { normal, width } => (Kind::Band, normal, width),
                    Hint::Kink { normal } => (Kind::Kink, normal, 0.0),
                };
                let n = v.length();
                if n.is_nan() || n <= 0.0 || !v.is_finite() || width.is_nan() || width < 0.0 {
                    return None;
                }
                let l = frame.to_local(v * (1.0 / n));
                let lx = l.x.clamp(-1.0, 1.0);
                Some(Local {
                    kind,
                    lx,
                    r: l.y.hypot(l.z),
                    beta: l.y.atan2(l.z),
                    alpha: lx.asin(),
                    width: width.min(PI),
                })
            })
            .collect();
        let (a, b) = (-FRAC_PI_2, FRAC_PI_2);
        let mut outer = Vec::new();
        for h in &hints {
            match h.kind {
                Kind::Point => graded_within(h.alpha, h.width, REACH * h.width, a, b, &mut outer),
                Kind::Band | Kind::Kink => {
                    // The great circle reaches latitudes ±t, t = acos|n·x|, where the circles
                    // α = const become tangent to it. The inner integral changes character there
                    // (a (t − α)^{3/2} term for a kink) over a range of α as wide as the circle's
                    // distance d0 = π/2 − t from the pole: grade from min(width, d0/2).
                    // Closer to a pole than POLE_SCALE, that range is too small to matter.
                    let t = h.lx.abs().acos();
                    let d0 = FRAC_PI_2 - t;
                    let d0 = if d0 > POLE_SCALE {
                        0.5 * d0
                    } else {
                        f64::INFINITY
                    };
                    let s = match h.kind {
                        Kind::Band => h.width.min(d0),
                        _ => d0,
                    };
                    outer.push(t);
                    outer.push(-t);
                    if s.is_finite() {
                        graded(t, s, a, b, &mut outer);
                        graded(-t, s, a, b, &mut outer);
                    }
                }
            }
        }
        Self {
            x: frame.x(),
            y: frame.y(),
            z: frame.z(),
            hints,
            outer,
        }
    }

    /// Breakpoints in β on the circle of latitude α.
    fn inner_breakpoints(&self, alpha: f64, sa: f64, ca: f64, out: &mut Vec<f64>) {
        out.clear();
        for h in &self.hints {
            // On this circle, v·l = sa·lx + ca·r·cos(β − β_l).
            let off = sa * h.lx;
            let rc = ca * h.r;
            match h.kind {
                Kind::Point => {
                    if (alpha - h.alpha).abs() > REACH * h.width {
                        continue;
                    }
                    let s = if ca > 0.0 { (h.width / ca).min(PI) } else { PI };
                    graded_periodic_within(h.beta, s, REACH * s, out);
                }
                Kind::Band | Kind::Kink => {
                    if rc.is_nan() || rc <= 1e-300 {
                        continue;
                    }
                    // Where the circle crosses the band's or kink's great circle.
                    let q = -off / rc;
                    let crossing = (q.abs() <= 1.0).then(|| q.acos());
                    if h.kind == Kind::Kink {
                        if let Some(d) = crossing {
                            out.push(wrap_angle(h.beta + d));
                            out.push(wrap_angle(h.beta - d));
                        }
                        continue;
                    }
                    if let Some(d) = crossing {
                        // The band's width in β grows as 1/sin(crossing angle).
                        let sin = (1.0 - q * q).sqrt();
                        let s = (h.width / (rc * sin)).min(PI);
                        graded_periodic_within(h.beta + d, s, REACH * s, out);
                        graded_periodic_within(h.beta - d, s, REACH * s, out);
                    }
                    // Near tangency the band lies around the circle's closest approach.
                    let gap = off.abs() - rc;
                    if gap.abs() <= REACH * h.width {
                        let be = if off > 0.0 { h.beta + PI } else { h.beta };
                        // There it spans ~√(width/rc) in β.
                        let s = (h.width / rc).min(PI);
                        graded_periodic_within(be, s, REACH * s.sqrt(), out);
                    }
                }
            }
        }
    }

    fn run<F: Fn(Vec3<f64>) -> f64>(&self, f: &F, tol: Tolerance) -> Estimate {
        let inner_abs = Cell::new(INNER_ABS_SHARE * tol.abs);
        let inner_rel = tol.rel * INNER_REL_FACTOR;
        let mut bp = Vec::new();
        let g = |alpha: f64| -> (f64, f64) {
            let (sa, ca) = alpha.sin_cos();
            self.inner_breakpoints(alpha, sa, ca, &mut bp);
            let px = self.x * sa;
            let e = quad::integrate(
                |beta: f64| {
                    let (sb, cb) = beta.sin_cos();
                    f(px + self.y * (ca * sb) + self.z * (ca * cb))
                },
                -PI,
                PI,
                &bp,
                &Options {
                    abs_tol: inner_abs.get(),
                    rel_tol: inner_rel,
                    max_splits: INNER_SPLITS,
                },
            );
            (ca * e.value, ca * e.error)
        };
        let outer = Options {
            abs_tol: tol.abs,
            rel_tol: tol.rel,
            max_splits: OUTER_SPLITS,
        };
        // The initial outer panels run with relative inner tolerances only; once they have given
        // the integral's scale, later inner integrals may stop at a share of the final target.
        let (e, inner_err) =
            quad::integrate_aux(g, -FRAC_PI_2, FRAC_PI_2, &self.outer, &outer, |first| {
                if first.value.is_finite() {
                    let target = tol.abs.max(tol.rel * first.value.abs());
                    inner_abs.set(INNER_ABS_SHARE * target);
                }
            });
        Estimate {
            value: e.value,
            error: e.error + inner_err.abs(),
        }
    }
}

/// `∫_{S²} f(v) dω` by nested adaptive Gauss–Kronrod in the coordinates of `frame` (module docs),
/// with breakpoints from `hints`. The error estimate adds the outer estimate and the integrated
/// inner estimates.
pub fn integrate<F: Fn(Vec3<f64>) -> f64>(
    f: F,
    frame: &Frame<f64>,
    hints: &[Hint],
    tol: Tolerance,
) -> Estimate {
    Plan::new(frame, hints).run(&f, tol)
}

/// A local maximum of `log_f` on the sphere, by damped Newton in the tangent plane with
/// finite-difference derivatives (step `10⁻³ · scale`), started from each of `starts` (those where
/// `log_f` is not finite are skipped); the best of them, or `None` when no start is usable.
///
/// Used to put a [`Hint::Point`] on the peak of a product of lobes, which can sit many widths away
/// from every factor's axis. `scale` is the narrowest angular width involved.
pub fn find_peak(
    log_f: impl Fn(Vec3<f64>) -> f64,
    starts: &[Vec3<f64>],
    scale: f64,
) -> Option<Vec3<f64>> {
    let scale = scale.clamp(1e-9, 1.0);
    let h = 1e-3 * scale;
    let mut best: Option<(f64, Vec3<f64>)> = None;
    for &s0 in starts {
        let mut v = s0.normalize();
        let mut phi = log_f(v);
        if !phi.is_finite() {
            continue;
        }
        for _ in 0..100 {
            let fr = Frame::from_unit_axis(v);
            let (t1, t2) = (fr.x(), fr.y());
            let at = |a: f64, b: f64| log_f((v + t1 * a + t2 * b).normalize());
            let (p1, m1, p2, m2) = (at(h, 0.0), at(-h, 0.0), at(0.0, h), at(0.0, -h));
            let (pp, pm, mp, mm) = (at(h, h), at(h, -h), at(-h, h), at(-h, -h));
            if ![p1, m1, p2, m2, pp, pm, mp, mm]
                .iter()
                .all(|x| x.is_finite())
            {
                break;
            }
            let g = [(p1 - m1) / (2.0 * h), (p2 - m2) / (2.0 * h)];
            let h11 = (p1 - 2.0 * phi + m1) / (h * h);
            let h22 = (p2 - 2.0 * phi + m2) / (h * h);
            let h12 = (pp - pm - mp + mm) / (4.0 * h * h);
            let det = h11 * h22 - h12 * h12;
            let gn = g[0].hypot(g[1]);
            if gn == 0.0 {
                break;
            }
            let mut s = if h11 < 0.0 && det > 0.0 {
                [
                    -(h22 * g[0] - h12 * g[1]) / det,
                    -(h11 * g[1] - h12 * g[0]) / det,
                ]
            } else {
                [g[0] / gn * scale, g[1] / gn * scale]
            };
            let len = s[0].hypot(s[1]);
            if len > 0.5 {
                s = [s[0] * 0.5 / len, s[1] * 0.5 / len];
            }
            let mut moved = None;
            for _ in 0..40 {
                let c = (v + t1 * s[0] + t2 * s[1]).normalize();
                let pc = log_f(c);
                if pc > phi {
                    moved = Some((c, pc));
                    break;
                }
                s = [0.5 * s[0], 0.5 * s[1]];
            }
            let Some((c, pc)) = moved else { break };
            v = c;
            phi = pc;
            if s[0].hypot(s[1]) < 1e-4 * scale {
                break;
            }
        }
        if best.is_none_or(|(b, _)| phi > b) {
            best = Some((phi, v));
        }
    }
    best.map(|(_, v)| v)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn world() -> Frame<f64> {
        Frame::from_unit_axis(Vec3::new(0.0, 0.0, 1.0))
    }

    #[test]
    fn constant_and_polynomial() {
        let e = integrate(|_| 1.0, &world(), &[], Tolerance::default());
        assert!((e.value / (4.0 * PI) - 1.0).abs() < 1e-14, "{e:?}");
        // ∫ (v·a)² = 4π/3 for any unit a.
        let a = Vec3::new(0.3, -0.4, 0.5).normalize();
        let e = integrate(|v| v.dot(a).powi(2), &world(), &[], Tolerance::default());
        assert!((e.value / (4.0 * PI / 3.0) - 1.0).abs() < 1e-13, "{e:?}");
    }

    #[test]
    fn clamped_cosine_needs_only_its_kink() {
        // ∫ max(v·n, 0) = π, with n anywhere.
        let n = Vec3::new(0.6, 0.0, 0.8);
        let e = integrate(
            |v| v.dot(n).max(0.0),
            &world(),
            &[Hint::Kink { normal: n }],
            Tolerance::default(),
        );
        assert!((e.value / PI - 1.0).abs() < 1e-12, "{e:?}");
    }

    #[test]
    fn find_peak_of_two_sgs() {
        let (p1, p2) = (
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(0.3f64.sin(), 0.0, 0.3f64.cos()),
        );
        let (n1, n2) = (1e4, 3e3);
        let lf = |v: Vec3<f64>| -n1 * (v - p1).length_squared() - n2 * (v - p2).length_squared();
        let pk = find_peak(lf, &[p1, p2], 0.01).unwrap();
        let exact = (p1 * n1 + p2 * n2).normalize();
        assert!((pk - exact).length() < 1e-7, "{pk:?} vs {exact:?}");
    }
}

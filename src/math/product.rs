//! The product of two ASGs approximated by one ASG (docs/math.md §3; the paper's product operator).
//!
//! The exponents add exactly: `−vᵀ(M1 + M2)v` with `M_k = λ_k x_k x_kᵀ + μ_k y_k y_kᵀ` (3.1); on the
//! sphere that is again one ASG exponent up to the factor `e^{−e3}`. What no single ASG can hold is
//! the product of the two smooth terms `S(v;z1) S(v;z2)`: [`ProductMethod::Paper`] freezes it at the
//! new axis (3.2, the public implementations), [`ProductMethod::Laplace`] moves the axis to the true
//! peak and matches the curvature there (our refinement, 3.2).
//!
//! Disjoint or antipodal lobes, whose product has no positive peak, give the zero lobe, never NaN.
//!
//! ```
//! use asg::math::product::{product, ProductMethod};
//! use asg::{reference, Asg, Frame, Vec3};
//!
//! // Two lobes whose axes are 0.2 rad apart.
//! let t = 0.2f64;
//! let a = Asg::new(Frame::from_axis(Vec3::new(0.0, 0.0, 1.0))?, 100.0, 10.0, 1.0)?;
//! let b = Asg::new(Frame::from_axis(Vec3::new(0.0, t.sin(), t.cos()))?, 100.0, 10.0, 1.0)?;
//! let laplace = product(&a, &b, ProductMethod::Laplace);
//! let paper = product(&a, &b, ProductMethod::Paper);
//! // Relative L2 error against the true pointwise product a(v)·b(v), by sphere quadrature.
//! let err_laplace = reference::product_l2(&a, &b, &laplace).rel_l2;
//! let err_paper = reference::product_l2(&a, &b, &paper).rel_l2;
//! // Measured: 4.5e-4 and 1.2e-2 (the smooth terms move the true peak off the paper's axis).
//! assert!(err_laplace < 6e-4 && err_paper > 1e-2, "{err_laplace} {err_paper}");
//!
//! // Antipodal lobes have no common support: the zero lobe, not NaN.
//! let c = Asg::new(Frame::from_axis(Vec3::new(0.0, 0.0, -1.0))?, 100.0, 10.0, 1.0)?;
//! assert!(product(&a, &c, ProductMethod::Laplace).is_zero());
//! # Ok::<(), asg::Error>(())
//! ```

use super::frame::Frame;
use super::lobe::Asg;
use super::real::Real;
use super::vec3::Vec3;

/// How to approximate the product lobe.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ProductMethod {
    /// Exact exponent by a stable eigen-solve, smooth terms frozen at the new axis (docs/math.md
    /// 3.1–3.2, what the paper's public implementations do).
    Paper,
    /// Newton on the true log-product to its peak, then the curvature there (docs/math.md §3.2):
    /// typically 5–50× smaller L2 error than [`ProductMethod::Paper`] (3.3). The default.
    Laplace,
}

impl ProductMethod {
    /// Both methods.
    pub const ALL: [ProductMethod; 2] = [ProductMethod::Laplace, ProductMethod::Paper];
    /// The method's name in `asg eval` requests.
    pub fn name(self) -> &'static str {
        match self {
            ProductMethod::Paper => "paper",
            ProductMethod::Laplace => "laplace",
        }
    }
    /// The method with the given name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// The product lobe `≈ a(v) · b(v)` by the given method.
pub fn product<T: Real>(a: &Asg<T>, b: &Asg<T>, method: ProductMethod) -> Asg<T> {
    match method {
        ProductMethod::Paper => product_paper(a, b),
        ProductMethod::Laplace => product_laplace(a, b),
    }
}

/// The quadratic form `vᵀ(M_a + M_b)w = Σ_k λ_k (v·x_k)(w·x_k) + μ_k (v·y_k)(w·y_k)`, evaluated from
/// the lobes rather than from a rounded matrix, so that small bandwidths survive next to huge ones
/// in `f32` (docs/math.md §8.8). GLSL twin: `product_form`.
pub fn product_form<T: Real>(a: &Asg<T>, b: &Asg<T>, v: Vec3<T>, w: Vec3<T>) -> T {
    let one = |g: &Asg<T>| {
        let f = g.frame();
        g.lambda() * v.dot(f.x()) * w.dot(f.x()) + g.mu() * v.dot(f.y()) * w.dot(f.y())
    };
    one(a) + one(b)
}

/// Eigen-decomposition of a symmetric 3×3 matrix by cyclic Jacobi rotations (docs/math.md §8.8:
/// well defined at repeated eigenvalues, unlike the trigonometric closed form). Returns the
/// eigenvalues in descending order and the matching unit eigenvectors. GLSL twin: `sym3_eigen`.
pub fn sym3_eigen<T: Real>(m: [[T; 3]; 3]) -> ([T; 3], [Vec3<T>; 3]) {
    let mut a = m;
    let mut v = [[T::zero(); 3]; 3];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = T::one();
    }
    for _sweep in 0..12 {
        let off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        let diag = a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2];
        if off <= T::epsilon() * T::epsilon() * diag * T::of(1e-2) || off == T::zero() {
            break;
        }
        for (p, q) in [(0usize, 1usize), (0, 2), (1, 2)] {
            let apq = a[p][q];
            if apq == T::zero() {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (T::of(2.0) * apq);
            let t = if theta.abs() > T::of(1e15) {
                T::of(0.5) / theta
            } else {
                T::one().copysign(theta) / (theta.abs() + (theta * theta + T::one()).sqrt())
            };
            let c = T::one() / (t * t + T::one()).sqrt();
            let s = t * c;
            for row in a.iter_mut() {
                let (arp, arq) = (row[p], row[q]);
                row[p] = c * arp - s * arq;
                row[q] = s * arp + c * arq;
            }
            let (rp, rq) = (a[p], a[q]);
            for r in 0..3 {
                a[p][r] = c * rp[r] - s * rq[r];
                a[q][r] = s * rp[r] + c * rq[r];
            }
            for row in v.iter_mut() {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&i, &j| {
        a[j][j]
            .partial_cmp(&a[i][i])
            .unwrap_or(core::cmp::Ordering::Equal)
    });
    let col = |j: usize| Vec3::new(v[0][j], v[1][j], v[2][j]).normalize();
    (
        [a[idx[0]][idx[0]], a[idx[1]][idx[1]], a[idx[2]][idx[2]]],
        [col(idx[0]), col(idx[1]), col(idx[2])],
    )
}

/// Eigen-decomposition of the symmetric 2×2 matrix `[[p, q], [q, r]]` (docs/math.md §6.2/8.8) in
/// a cancellation-free form: with `d = |p − r|/2` and `ρ = √(d² + q²)`, the eigenvalues are
/// `max(p, r) + q²/(ρ + d)` and `min(p, r) − q²/(ρ + d)` (the textbook `(p+r)/2 ± ρ` loses the
/// small eigenvalue next to a large one in f32); angle `½ atan2(2q, p − r)`, well defined at
/// `p = r, q = 0`. Returns `(larger, smaller, angle of the larger's eigenvector)`.
/// GLSL twin: `sym2_eigen`.
///
/// ```
/// use asg::math::product::sym2_eigen;
///
/// // A small eigenvalue next to a huge one, in f32 (docs/math.md §8.8): the eigenvalues of
/// // [[1e6, 1], [1, 1e-2]] are 1e6 + 1e-6 and 1e-2 − 1e-6.
/// let (p, q, r) = (1e6f32, 1.0f32, 1e-2f32);
/// let (big, small, _) = sym2_eigen(p, q, r);
/// assert!((small / (1e-2 - 1e-6) - 1.0).abs() < 1e-6 && big == 1e6);
/// // The textbook (p + r)/2 − √(((p − r)/2)² + q²) has no digit of it left.
/// let textbook = 0.5 * (p + r) - (0.25 * (p - r) * (p - r) + q * q).sqrt();
/// assert!((textbook / small - 1.0).abs() > 0.5);
/// // Well defined at repeated eigenvalues.
/// assert_eq!(sym2_eigen(2.0f32, 0.0, 2.0), (2.0, 2.0, 0.0));
/// ```
pub fn sym2_eigen<T: Real>(p: T, q: T, r: T) -> (T, T, T) {
    let d = T::of(0.5) * (p - r).abs();
    let rho = d.hypot(q);
    let corr = if rho + d > T::zero() {
        q * q / (rho + d)
    } else {
        T::zero()
    };
    let psi = T::of(0.5) * (T::of(2.0) * q).atan2(p - r);
    (p.max(r) + corr, p.min(r) - corr, psi)
}

/// A symmetric bilinear form on the tangent plane of an axis, eigen-decomposed.
#[derive(Clone, Copy, Debug)]
struct TangentEigen<T> {
    /// Unit eigenvector of the larger eigenvalue.
    x: Vec3<T>,
    /// Unit eigenvector of the smaller eigenvalue (`z × x`).
    y: Vec3<T>,
    e1: T,
    e2: T,
}

/// Eigen-decomposes the tangent-plane form `form(u, w)` at the unit axis `z` in two passes: the
/// first finds the eigen-directions, the second re-evaluates the form in that rotated basis, where
/// it is diagonal up to rounding, so a small eigenvalue next to a huge one keeps its own relative
/// accuracy (docs/math.md §8.8: in f32 a single pass loses it). GLSL twin: `tangent_eigen`.
fn tangent_eigen<T: Real>(z: Vec3<T>, form: impl Fn(Vec3<T>, Vec3<T>) -> T) -> TangentEigen<T> {
    let rotated = |t1: Vec3<T>, t2: Vec3<T>| {
        let (_, _, psi) = sym2_eigen(form(t1, t1), form(t1, t2), form(t2, t2));
        let u = t1 * psi.cos() + t2 * psi.sin();
        (u, z.cross(u))
    };
    let t = Frame::from_unit_axis(z);
    let (u, w) = rotated(t.x(), t.y());
    let (e1, e2, psi) = sym2_eigen(form(u, u), form(u, w), form(w, w));
    let x = u * psi.cos() + w * psi.sin();
    TangentEigen {
        x,
        y: z.cross(x),
        e1,
        e2,
    }
}

/// Halvings of a step before [`descend`] gives up (the minimum is reached to rounding).
const LINE_SEARCH_HALVINGS: usize = 12;

/// The change of the descent's objective for a step `d` from `z`, as a difference, not as two
/// values subtracted. The objective is `Q(v) = vᵀMv / |v|²` (equal to `vᵀMv` on the sphere, and
/// degree-0 homogeneous, so `|z + d| ≠ 1` and the rounding of `normalize` do not count) for the
/// paper's axis polish, and for `laplace` its extension `Φ(v) = Q(v) − ln(v·z_a) − ln(v·z_b) +
/// ln|v|²` (= Φ of docs/math.md §3.2 on the sphere; `+∞` outside either hemisphere). With
/// `zz = z·z`, `e = 2 z·d + d·d`: `ΔQ = [(2 dᵀMz + dᵀMd) zz − zᵀMz e] / ((zz + e) zz)` and
/// `ΔΦ = ΔQ − ln1p(d·z_a / z·z_a) − ln1p(d·z_b / z·z_b) + ln1p(e / zz)`, every term proportional
/// to `d`. In f32, `vᵀMv` itself carries a rounding of `ε Σ|terms|` (≈1e-4 at `vᵀMv` ≈ 1e2 with
/// 5e5 bandwidths), far above the decrease of the last Newton steps, so comparing two values
/// stops the descent early at random. GLSL twin: `product_decrease`.
fn product_decrease<T: Real>(a: &Asg<T>, b: &Asg<T>, laplace: bool, z: Vec3<T>, d: Vec3<T>) -> T {
    let two = T::of(2.0);
    let zz = z.dot(z);
    let e = two * z.dot(d) + d.dot(d);
    let num = (two * product_form(a, b, d, z) + product_form(a, b, d, d)) * zz
        - product_form(a, b, z, z) * e;
    let dq = num / ((zz + e) * zz);
    if !laplace {
        return dq;
    }
    let (za, zb, c) = (a.frame().z(), b.frame().z(), z + d);
    if !(c.dot(za) > T::zero() && c.dot(zb) > T::zero()) {
        return T::infinity();
    }
    dq - (d.dot(za) / z.dot(za)).ln_1p() - (d.dot(zb) / z.dot(zb)).ln_1p() + (e / zz).ln_1p()
}

/// One safeguarded Newton step of a minimisation on the sphere from `z`: Newton along the
/// eigen-directions of the tangent Hessian `h` with positive curvature, a downhill step of 0.25
/// along any other (`+0.25` where the gradient is 0 there: a saddle), the whole clamped to length
/// 0.5, then halved until the objective decreases:
/// `decrease(z, d)` is `φ(z + d) − φ(z)` computed as a difference ([`product_decrease`]), `+∞`
/// outside the domain. `None` when converged (the predicted decrease ½ gᵀH⁻¹g is below 16ε²)
/// or when no decrease is found: `z` is the minimum to rounding.
/// GLSL twin: `descend`.
fn descend<T: Real>(
    z: Vec3<T>,
    h: &TangentEigen<T>,
    grad: impl Fn(Vec3<T>) -> T,
    decrease: impl Fn(Vec3<T>, Vec3<T>) -> T,
) -> Option<Vec3<T>> {
    let tiny = T::epsilon() * h.e1.abs().max(T::one());
    let (g1, g2) = (grad(h.x), grad(h.y));
    // Converged: the predicted decrease ½ gᵀH⁻¹g puts the axis within 4ε of the lobe's width
    // along every direction (quadratic convergence: at most one step short).
    if h.e2 > tiny
        && T::of(0.5) * (g1 * g1 / h.e1 + g2 * g2 / h.e2)
            <= T::of(16.0) * T::epsilon() * T::epsilon()
    {
        return None;
    }
    let along = |e: T, g: T| {
        if e > tiny {
            -g / e
        } else if g != T::zero() {
            -T::of(0.25).copysign(g)
        } else {
            // Zero gradient without positive curvature: a saddle (e.g. between the two peaks of
            // a bimodal product, where a start on the bisector lands exactly; found by the math
            // fuzz target). Step along it; the line search keeps the step only if Φ decreases.
            T::of(0.25)
        }
    };
    let (s1, s2) = (along(h.e1, g1), along(h.e2, g2));
    let len = s1.hypot(s2);
    let mut f = if len > T::of(0.5) {
        T::of(0.5) / len
    } else {
        T::one()
    };
    if len.is_nan() || len <= T::zero() {
        return None;
    }
    for _ in 0..LINE_SEARCH_HALVINGS {
        let d = h.x * (s1 * f) + h.y * (s2 * f);
        if decrease(z, d) < T::zero() {
            return Some((z + d).normalize());
        }
        f = f * T::of(0.5);
    }
    None
}

/// Newton steps that polish the paper's axis (the minimiser of `vᵀMv` on the sphere): a 3×3
/// eigen-solve in f32 resolves the two small eigenvectors only to `ε‖M‖/gap`, up to 0.1 rad for a
/// 1e6 bandwidth; Newton steps on the lobe-evaluated form restore them.
pub const PAPER_REFINEMENT: usize = 3;

/// The paper's product (docs/math.md §3.1–3.2): the new axis is the eigenvector `u3` of the
/// smallest eigenvalue `e3` of `M = M_a + M_b` (sign: the larger `S(z';z_a) S(z';z_b)`), the
/// bandwidths are the tangent-plane form at `u3` minus `e3` (exact for the exponent), and
/// `log c' = log c_a + log c_b − e3 + ln S(z';z_a) + ln S(z';z_b)` (smooth terms frozen).
/// The eigen-solve is Jacobi on `M`, polished by at most [`PAPER_REFINEMENT`] safeguarded Newton
/// steps on the form evaluated from the lobes. GLSL twin: `product_paper`.
pub fn product_paper<T: Real>(a: &Asg<T>, b: &Asg<T>) -> Asg<T> {
    let (za, zb) = (a.frame().z(), b.frame().z());
    let (o, n) = (T::one(), T::zero());
    let axes = [Vec3::new(o, n, n), Vec3::new(n, o, n), Vec3::new(n, n, o)];
    let m = axes.map(|u| axes.map(|w| product_form(a, b, u, w)));
    let (_, u) = sym3_eigen(m);
    let u3 = u[2];
    let s_plus = u3.dot(za).max(n) * u3.dot(zb).max(n);
    let s_minus = (-u3.dot(za)).max(n) * (-u3.dot(zb)).max(n);
    let mut z = if s_plus >= s_minus { u3 } else { -u3 };
    if a.is_zero() || b.is_zero() || s_plus.max(s_minus) <= n {
        return Asg::zero(Frame::from_unit_axis(z));
    }
    let form = |u: Vec3<T>, w: Vec3<T>| product_form(a, b, u, w);
    let two = T::of(2.0);
    for _ in 0..PAPER_REFINEMENT {
        let zmz = form(z, z);
        let h = tangent_eigen(z, |u, w| two * form(u, w) - two * zmz * u.dot(w));
        match descend(
            z,
            &h,
            |u| two * form(u, z),
            |z, d| product_decrease(a, b, false, z, d),
        ) {
            Some(next) => z = next,
            None => break,
        }
    }
    let smooth = z.dot(za).max(n) * z.dot(zb).max(n);
    if smooth <= n {
        return Asg::zero(Frame::from_unit_axis(z));
    }
    let e3 = form(z, z);
    let h = tangent_eigen(z, form);
    let log_c = a.log_c() + b.log_c() - e3 + smooth.ln();
    Asg::from_parts(
        Frame::from_orthonormal(h.x, h.y, z),
        h.e1 - e3,
        h.e2 - e3,
        log_c,
    )
}

/// Most Newton iterations of the Laplace product (it stops earlier once Φ no longer decreases).
pub const LAPLACE_ITERATIONS: usize = 64;

/// The Laplace product (docs/math.md §3.2, our refinement): minimise
/// `Φ(v) = vᵀMv − ln(v·z_a) − ln(v·z_b)` over the sphere by at most [`LAPLACE_ITERATIONS`]
/// safeguarded Newton steps in the tangent plane (start: the least Φ of the paper's axis, `z_a`,
/// `z_b` and their bisector; steps clamped to 0.5 and halved until Φ decreases), then
/// `(λ', μ') = (eig(H) − 1)/2` with `H` the tangent Hessian of Φ at the peak (the −1 removes the new
/// lobe's own smooth-term curvature) and `log c' = log c_a c_b − Φ(z)`.
/// GLSL twin: `product_laplace`.
pub fn product_laplace<T: Real>(a: &Asg<T>, b: &Asg<T>) -> Asg<T> {
    let (za, zb) = (a.frame().z(), b.frame().z());
    let (two, floor) = (T::of(2.0), T::of(1e-9));
    let form = |u: Vec3<T>, w: Vec3<T>| product_form(a, b, u, w);
    // Start: the candidate of least Φ among the paper's axis, both lobe axes and their bisector
    // (the paper's axis alone can lie outside both hemispheres when a belt meets a broad lobe).
    let phi = |v: Vec3<T>| {
        let (ca, cb) = (v.dot(za), v.dot(zb));
        if ca > T::zero() && cb > T::zero() {
            form(v, v) - ca.ln() - cb.ln()
        } else {
            T::infinity()
        }
    };
    let paper = product_paper(a, b).frame().z();
    let mut best = (T::infinity(), paper);
    for v in [paper, za, zb, (za + zb).normalize()] {
        let f = phi(v);
        if f < best.0 {
            best = (f, v);
        }
    }
    if a.is_zero() || b.is_zero() || best.0 == T::infinity() {
        return Asg::zero(Frame::from_unit_axis(paper));
    }
    // Tangent Hessian of Φ at z: 2 uᵀMw − 2 zᵀMz (u·w) + Σ_k [(u·z_k)(w·z_k)/(z·z_k)² + u·w].
    let hessian = |z: Vec3<T>| {
        let zmz = form(z, z);
        let (sa, sb) = (z.dot(za).max(floor), z.dot(zb).max(floor));
        tangent_eigen(z, move |u, w| {
            two * form(u, w) - two * zmz * u.dot(w)
                + u.dot(za) * w.dot(za) / (sa * sa)
                + u.dot(zb) * w.dot(zb) / (sb * sb)
                + two * u.dot(w)
        })
    };
    let decrease = |z: Vec3<T>, d: Vec3<T>| product_decrease(a, b, true, z, d);
    let mut z = best.1;
    for _ in 0..LAPLACE_ITERATIONS {
        let (sa, sb) = (z.dot(za).max(floor), z.dot(zb).max(floor));
        let grad = |u: Vec3<T>| two * form(u, z) - u.dot(za) / sa - u.dot(zb) / sb;
        match descend(z, &hessian(z), grad, decrease) {
            Some(next) => z = next,
            None => break,
        }
    }
    let (ca, cb) = (z.dot(za), z.dot(zb));
    if ca <= T::zero() || cb <= T::zero() {
        return Asg::zero(Frame::from_unit_axis(z));
    }
    let h = hessian(z);
    let log_c = a.log_c() + b.log_c() - form(z, z) + ca.ln() + cb.ln();
    let half = T::of(0.5);
    Asg::from_parts(
        Frame::from_orthonormal(h.x, h.y, z),
        (h.e1 - T::one()) * half,
        (h.e2 - T::one()) * half,
        log_c,
    )
}

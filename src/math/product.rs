//! The product of two ASGs approximated by one ASG (ASG-REFERENCE 3; the paper's product operator).
//!
//! The exponents add exactly: `−vᵀ(M1 + M2)v` with `M_k = λ_k x_k x_kᵀ + μ_k y_k y_kᵀ` (3.1); on the
//! sphere that is again one ASG exponent up to the factor `e^{−e3}`. What no single ASG can hold is
//! the product of the two smooth terms `S(v;z1) S(v;z2)`: [`ProductMethod::Paper`] freezes it at the
//! new axis (3.2, the public implementations), [`ProductMethod::Laplace`] moves the axis to the true
//! peak and matches the curvature there (our refinement, 3.2).
//!
//! Disjoint or antipodal lobes, whose product has no positive peak, give the zero lobe, never NaN.

use super::frame::Frame;
use super::lobe::Asg;
use super::real::{Real, Vec3};

/// How to approximate the product lobe.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ProductMethod {
    /// Exact exponent by a stable eigen-solve, smooth terms frozen at the new axis (ASG-REFERENCE
    /// 3.1–3.2, what the paper's public implementations do).
    Paper,
    /// Newton on the true log-product to its peak, then the curvature there (ASG-REFERENCE 3.2):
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
/// in `f32` (ASG-REFERENCE 8.8). GLSL twin: `product_form`.
pub fn product_form<T: Real>(a: &Asg<T>, b: &Asg<T>, v: Vec3<T>, w: Vec3<T>) -> T {
    let one = |g: &Asg<T>| {
        let f = g.frame();
        g.lambda() * v.dot(f.x()) * w.dot(f.x()) + g.mu() * v.dot(f.y()) * w.dot(f.y())
    };
    one(a) + one(b)
}

/// Eigen-decomposition of a symmetric 3×3 matrix by cyclic Jacobi rotations (ASG-REFERENCE 8.8:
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
            for r in 0..3 {
                let (arp, arq) = (a[r][p], a[r][q]);
                a[r][p] = c * arp - s * arq;
                a[r][q] = s * arp + c * arq;
            }
            for r in 0..3 {
                let (apr, aqr) = (a[p][r], a[q][r]);
                a[p][r] = c * apr - s * aqr;
                a[q][r] = s * apr + c * aqr;
            }
            for row in v.iter_mut() {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&i, &j| a[j][j].partial_cmp(&a[i][i]).unwrap_or(core::cmp::Ordering::Equal));
    let col = |j: usize| Vec3::new(v[0][j], v[1][j], v[2][j]).normalize();
    (
        [a[idx[0]][idx[0]], a[idx[1]][idx[1]], a[idx[2]][idx[2]]],
        [col(idx[0]), col(idx[1]), col(idx[2])],
    )
}

/// Eigen-decomposition of the symmetric 2×2 matrix `[[p, q], [q, r]]` (ASG-REFERENCE 6.2/8.8:
/// `(p+r)/2 ± √(((p−r)/2)² + q²)`, angle `½ atan2(2q, p − r)`, well defined at p = r, q = 0).
/// Returns `(larger, smaller, angle of the larger's eigenvector)`. GLSL twin: `sym2_eigen`.
pub fn sym2_eigen<T: Real>(p: T, q: T, r: T) -> (T, T, T) {
    let mean = T::of(0.5) * (p + r);
    let rad = (T::of(0.5) * (p - r)).hypot(q);
    let psi = T::of(0.5) * (T::of(2.0) * q).atan2(p - r);
    (mean + rad, mean - rad, psi)
}

/// The lobe with axis `z`, bandwidths and orientation from the tangent-plane 2×2 form
/// `[[p, q], [q, r]]` in the basis `(t1, t2)` of `z`, minus `shift` on both eigenvalues, and
/// scaled by `(eigenvalue − shift)·scale`.
fn lobe_from_tangent_form<T: Real>(
    z: Vec3<T>,
    t: &Frame<T>,
    (p, q, r): (T, T, T),
    shift: T,
    scale: T,
    log_c: T,
) -> Asg<T> {
    let (e1, e2, psi) = sym2_eigen(p, q, r);
    let x = t.x() * psi.cos() + t.y() * psi.sin();
    let y = z.cross(x);
    Asg::from_parts(
        Frame::from_orthonormal(x, y, z),
        (e1 - shift) * scale,
        (e2 - shift) * scale,
        log_c,
    )
}

/// The paper's product (ASG-REFERENCE 3.1–3.2): the new axis is the eigenvector `u3` of the
/// smallest eigenvalue `e3` of `M = M_a + M_b` (sign: the larger `S(z';z_a) S(z';z_b)`), the
/// bandwidths are the tangent-plane form at `u3` minus `e3` (exact for the exponent), and
/// `log c' = log c_a + log c_b − e3 + ln S(z';z_a) + ln S(z';z_b)` (smooth terms frozen).
/// GLSL twin: `product_paper`.
pub fn product_paper<T: Real>(a: &Asg<T>, b: &Asg<T>) -> Asg<T> {
    let (za, zb) = (a.frame().z(), b.frame().z());
    let axes = [Vec3::new(T::one(), T::zero(), T::zero()), Vec3::new(T::zero(), T::one(), T::zero()), Vec3::new(T::zero(), T::zero(), T::one())];
    let mut m = [[T::zero(); 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = product_form(a, b, axes[i], axes[j]);
        }
    }
    let (_, u) = sym3_eigen(m);
    let u3 = u[2];
    let s_plus = u3.dot(za).max(T::zero()) * u3.dot(zb).max(T::zero());
    let s_minus = (-u3.dot(za)).max(T::zero()) * (-u3.dot(zb)).max(T::zero());
    let z = if s_plus >= s_minus { u3 } else { -u3 };
    let smooth = s_plus.max(s_minus);
    if a.is_zero() || b.is_zero() || smooth <= T::zero() {
        return Asg::zero(Frame::from_unit_axis(z));
    }
    let t = Frame::from_unit_axis(z);
    let e3 = product_form(a, b, z, z);
    let form = (
        product_form(a, b, t.x(), t.x()),
        product_form(a, b, t.x(), t.y()),
        product_form(a, b, t.y(), t.y()),
    );
    let log_c = a.log_c() + b.log_c() - e3 + smooth.ln();
    lobe_from_tangent_form(z, &t, form, e3, T::one(), log_c)
}

/// Newton iterations of the Laplace product (fixed, so the GLSL twin runs the same steps).
pub const LAPLACE_ITERATIONS: usize = 6;

/// The Laplace product (ASG-REFERENCE 3.2, our refinement): minimise
/// `Φ(v) = vᵀMv − ln(v·z_a) − ln(v·z_b)` over the sphere by Newton steps in the tangent plane
/// (start: the paper's axis; step clamped to 0.5), then `(λ', μ') = (eig(H) − 1)/2` with `H` the
/// tangent Hessian of Φ at the peak and `log c' = log c_a c_b − Φ(z)`. GLSL twin: `product_laplace`.
pub fn product_laplace<T: Real>(a: &Asg<T>, b: &Asg<T>) -> Asg<T> {
    let start = product_paper(a, b);
    if start.is_zero() {
        return start;
    }
    let (za, zb) = (a.frame().z(), b.frame().z());
    let floor = T::of(1e-9);
    let two = T::of(2.0);
    let mut z = start.frame().z();
    let mut k = 0;
    loop {
        let t = Frame::from_unit_axis(z);
        let zmz = product_form(a, b, z, z);
        let (sa, sb) = (z.dot(za).max(floor), z.dot(zb).max(floor));
        let qa = (t.x().dot(za) / sa, t.y().dot(za) / sa);
        let qb = (t.x().dot(zb) / sb, t.y().dot(zb) / sb);
        let h11 = two * product_form(a, b, t.x(), t.x()) - two * zmz + qa.0 * qa.0 + qb.0 * qb.0 + two;
        let h12 = two * product_form(a, b, t.x(), t.y()) + qa.0 * qa.1 + qb.0 * qb.1;
        let h22 = two * product_form(a, b, t.y(), t.y()) - two * zmz + qa.1 * qa.1 + qb.1 * qb.1 + two;
        if k == LAPLACE_ITERATIONS {
            let (ca, cb) = (z.dot(za), z.dot(zb));
            if ca <= T::zero() || cb <= T::zero() {
                return Asg::zero(t);
            }
            let log_c = a.log_c() + b.log_c() - zmz + ca.ln() + cb.ln();
            // (eig(H) − 1)/2: shift 1, scale ½.
            return lobe_from_tangent_form(z, &t, (h11, h12, h22), T::one(), T::of(0.5), log_c);
        }
        let g1 = two * product_form(a, b, t.x(), z) - qa.0 - qb.0;
        let g2 = two * product_form(a, b, t.y(), z) - qa.1 - qb.1;
        let det = h11 * h22 - h12 * h12;
        if !(det > T::zero()) || !(h11 > T::zero()) {
            // Not a local minimum yet (should not happen from the paper's start): stop here.
            k = LAPLACE_ITERATIONS;
            continue;
        }
        let mut s1 = -(h22 * g1 - h12 * g2) / det;
        let mut s2 = -(h11 * g2 - h12 * g1) / det;
        let len = s1.hypot(s2);
        if len > T::of(0.5) {
            let f = T::of(0.5) / len;
            s1 = s1 * f;
            s2 = s2 * f;
        }
        z = (z + t.x() * s1 + t.y() * s2).normalize();
        k += 1;
    }
}

// Device twins of src/math/product.rs: the product of two ASGs approximated by one ASG
// (docs/math.md §3, 8.8, 8.9). Included by asg.glsl. Names: GLSL asg_<name> = Rust <name>
// (asg_library.glsl).
#ifndef ASG_PRODUCT_GLSL
#define ASG_PRODUCT_GLSL

// Product methods, as the specialization constant of product.comp / inner_asg.comp.
const uint ASG_PRODUCT_PAPER = 0u;
const uint ASG_PRODUCT_LAPLACE = 1u;

// v^T (M_a + M_b) w from the lobes, not from a rounded matrix (docs/math.md §8.8).
// Rust twin: product_form.
float asg_product_form(Asg a, Asg b, vec3 v, vec3 w) {
    float fa = a.lambda * dot(v, a.x) * dot(w, a.x) + a.mu * dot(v, a.y) * dot(w, a.y);
    float fb = b.lambda * dot(v, b.x) * dot(w, b.x) + b.mu * dot(v, b.y) * dot(w, b.y);
    return fa + fb;
}

// Eigen-decomposition of a symmetric 3x3 matrix by cyclic Jacobi rotations (docs/math.md §8.8),
// at most 12 sweeps: eigenvalues descending in `values`, unit eigenvectors in `vectors`.
// m[i][j] = row i, column j (symmetric). Rust twin: sym3_eigen.
void asg_sym3_eigen(float m[3][3], out vec3 values, out vec3 vectors[3]) {
    float a[3][3] = m;
    float v[3][3] = float[3][3](float[3](1.0, 0.0, 0.0), float[3](0.0, 1.0, 0.0),
                                float[3](0.0, 0.0, 1.0));
    const float EPS = 1.1920929e-7;
    for (int sweep = 0; sweep < 12; sweep++) {
        float off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        float diag = a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2];
        if (off <= EPS * EPS * diag * 1e-2 || off == 0.0) {
            break;
        }
        for (int k = 0; k < 3; k++) {
            int p = k == 2 ? 1 : 0;
            int q = k == 0 ? 1 : 2;
            float apq = a[p][q];
            if (apq == 0.0) {
                continue;
            }
            float theta = (a[q][q] - a[p][p]) / (2.0 * apq);
            float t = abs(theta) > 1e15
                ? 0.5 / theta
                : asg_copysign_one(theta) / (abs(theta) + sqrt(theta * theta + 1.0));
            float c = 1.0 / sqrt(t * t + 1.0);
            float s = t * c;
            for (int r = 0; r < 3; r++) {
                float arp = a[r][p];
                float arq = a[r][q];
                a[r][p] = c * arp - s * arq;
                a[r][q] = s * arp + c * arq;
            }
            for (int r = 0; r < 3; r++) {
                float apr = a[p][r];
                float aqr = a[q][r];
                a[p][r] = c * apr - s * aqr;
                a[q][r] = s * apr + c * aqr;
            }
            for (int r = 0; r < 3; r++) {
                float vp = v[r][p];
                float vq = v[r][q];
                v[r][p] = c * vp - s * vq;
                v[r][q] = s * vp + c * vq;
            }
        }
    }
    // Stable descending sort of the three indices (Rust: sort_by, stable; NaN compares equal).
    int idx[3] = int[3](0, 1, 2);
    for (int i = 1; i < 3; i++) {
        for (int j = i; j > 0; j--) {
            if (a[idx[j - 1]][idx[j - 1]] < a[idx[j]][idx[j]]) {
                int tmp = idx[j];
                idx[j] = idx[j - 1];
                idx[j - 1] = tmp;
            }
        }
    }
    for (int i = 0; i < 3; i++) {
        int j = idx[i];
        values[i] = a[j][j];
        vectors[i] = normalize(vec3(v[0][j], v[1][j], v[2][j]));
    }
}

// The symmetric 2x2 [[p, q], [q, r]] in the cancellation-free form (docs/math.md §6.2/8.8):
// d = |p - r|/2, rho = hypot(d, q), eigenvalues max(p, r) + q^2/(rho + d) and
// min(p, r) - q^2/(rho + d); the larger one's eigenvector at angle psi = atan2(2q, p - r)/2.
// Returns (larger, smaller, cos psi, sin psi). Rust twin: sym2_eigen, which returns psi itself.
// Here cos psi and sin psi come from the half-angle formulas on (cos 2psi, sin 2psi) =
// (p - r, 2q)/hypot(p - r, 2q) without trigonometry: Vulkan allows atan 4096 ulp and sin/cos an
// absolute 2^-11, far too coarse for the axes of a 1e6-bandwidth product (and lavapipe's were
// measurably off), while these are accurate to a few ulp. At p = r, q = 0 the angle is 0 (any
// direction is an eigenvector); the signed zeros of 2q pick +-pi/2 at 2psi = +-pi like atan2.
vec4 asg_sym2_eigen(float p, float q, float r) {
    float d = 0.5 * abs(p - r);
    float rho = asg_hypot(d, q);
    float corr = rho + d > 0.0 ? q * q / (rho + d) : 0.0;
    float dx = p - r;
    float dy = 2.0 * q;
    float h = asg_hypot(dx, dy);
    float c = 1.0;
    float s = 0.0;
    if (h > 0.0) {
        float c2 = dx / h;
        float s2 = dy / h;
        if (c2 >= 0.0) {
            c = sqrt(0.5 * (1.0 + c2));
            s = s2 / (2.0 * c);
        } else {
            s = asg_copysign_one(s2) * sqrt(0.5 * (1.0 - c2));
            c = s2 / (2.0 * s);
        }
    }
    return vec4(max(p, r) + corr, min(p, r) - corr, c, s);
}

// A symmetric bilinear form on a tangent plane, eigen-decomposed (Rust: TangentEigen).
struct AsgTangentEigen {
    vec3 x;   // unit eigenvector of the larger eigenvalue
    vec3 y;   // z x x
    float e1;
    float e2;
};

// The tangent-plane forms the products need (Rust passes closures; GLSL has none):
//   alpha form(u, w) - beta (u.w)                                      (beta = 2 zMz or 0)
//   [+ (u.za)(w.za)/sa^2 + (u.zb)(w.zb)/sb^2 + 2 (u.w)   when laplace]   (Hessian of Phi)
// in the same order of operations as the Rust closures.
struct AsgTangentForm {
    float alpha;
    float beta;
    bool laplace;
    float sa;
    float sb;
};

float asg_tangent_form(Asg a, Asg b, AsgTangentForm f, vec3 u, vec3 w) {
    float uw = dot(u, w);
    float t = f.alpha * asg_product_form(a, b, u, w) - f.beta * uw;
    if (f.laplace) {
        t = t + dot(u, a.z) * dot(w, a.z) / (f.sa * f.sa) + dot(u, b.z) * dot(w, b.z) / (f.sb * f.sb)
            + 2.0 * uw;
    }
    return t;
}

// Two-pass eigen-decomposition of the tangent form at the unit axis z: the first pass finds the
// eigen-directions, the second re-evaluates the form in that rotated basis, where it is diagonal
// up to rounding (docs/math.md §8.8). Rust twin: tangent_eigen (private; parity through the
// products).
AsgTangentEigen asg_tangent_eigen(Asg a, Asg b, AsgTangentForm f, vec3 z) {
    mat3 t = asg_frame_from_unit_axis(z);
    vec3 t1 = t[0];
    vec3 t2 = t[1];
    vec4 first = asg_sym2_eigen(asg_tangent_form(a, b, f, t1, t1),
                                asg_tangent_form(a, b, f, t1, t2),
                                asg_tangent_form(a, b, f, t2, t2));
    vec3 u = t1 * first.z + t2 * first.w;
    vec3 w = cross(z, u);
    vec4 second = asg_sym2_eigen(asg_tangent_form(a, b, f, u, u), asg_tangent_form(a, b, f, u, w),
                             asg_tangent_form(a, b, f, w, w));
    vec3 x = u * second.z + w * second.w;
    return AsgTangentEigen(x, cross(z, x), second.x, second.y);
}

// Phi(v) = v^T M v - ln(v.za) - ln(v.zb), the negative log of the unit-amplitude product
// (docs/math.md §3.2); outside both hemispheres PHI_OUTSIDE, where Rust has +inf (a finite
// stand-in, so that no compiler assumption about infinities can change a comparison; real values
// are capped at 1e38 below it). Part of product_laplace (a closure in Rust); picks the start.
const float ASG_PHI_OUTSIDE = 3.0e38;

float asg_product_laplace_phi(Asg a, Asg b, vec3 v) {
    float ca = dot(v, a.z);
    float cb = dot(v, b.z);
    if (ca > 0.0 && cb > 0.0) {
        return min(asg_product_form(a, b, v, v) - log(ca) - log(cb), 1.0e38);
    }
    return ASG_PHI_OUTSIDE;
}

// The decrease phi(z + d) - phi(z) of the objective of a descent step d from z (d in z's tangent
// plane), computed as a difference, not as two values subtracted: in f32, v^T M v and Phi carry
// rounding of eps * (sum of |terms|), far above the decrease of the last Newton steps near a
// stiff peak (v^T M v ~ 1e2 with bandwidths ~5e5: noise ~1e-4, decrease ~1e-6), so comparing two
// values stops the descent early at random; and |z + d| != 1 and the rounding of normalize()
// (inversesqrt on the device) must not count either. So phi is extended to a degree-0
// homogeneous function (equal to it on the sphere):
//   Q(v) = v^T M v / |v|^2,  Phi(v) = Q(v) - ln(v.za) - ln(v.zb) + ln |v|^2,
// with c = z + d, zz = z.z, cc = |c|^2 = zz + 2 z.d + d.d:
//   Q(c) - Q(z) = [(2 d^T M z + d^T M d) zz - z^T M z (2 z.d + d.d)] / (cc zz)
//   Phi(c) - Phi(z) = Q(c) - Q(z) - ln1p(d.za / z.za) - ln1p(d.zb / z.zb)
//                     + ln1p((2 z.d + d.d) / zz)
// (every term proportional to d, with relative accuracy). laplace = false: Q, the paper polish
// (v^T M v); true: Phi, PHI_OUTSIDE when c leaves either hemisphere.
// Rust twin: math::product::product_decrease (private; parity through the products).
float asg_product_decrease(Asg a, Asg b, bool laplace, vec3 z, vec3 d) {
    float zz = dot(z, z);
    float zd2 = 2.0 * dot(z, d) + dot(d, d);
    float num = (2.0 * asg_product_form(a, b, d, z) + asg_product_form(a, b, d, d)) * zz
        - asg_product_form(a, b, z, z) * zd2;
    float dq = num / ((zz + zd2) * zz);
    if (!laplace) {
        return dq;
    }
    vec3 c = z + d;
    float sa = dot(z, a.z);
    float sb = dot(z, b.z);
    if (!(dot(c, a.z) > 0.0 && dot(c, b.z) > 0.0)) {
        return ASG_PHI_OUTSIDE;
    }
    return dq - asg_log1p(dot(d, a.z) / sa) - asg_log1p(dot(d, b.z) / sb) + asg_log1p(zd2 / zz);
}

// One safeguarded Newton step of a minimisation on the sphere from z: Newton along the
// eigen-directions of the tangent Hessian h with positive curvature, a downhill step of 0.25
// along any other (+0.25 where the gradient is 0 there: a saddle), the whole clamped to length
// 0.5, then halved (LINE_SEARCH_HALVINGS = 12)
// until product_decrease is negative. g1 = grad(h.x), g2 = grad(h.y). The objective is v^T M v
// (laplace = false, the paper polish) or Phi (true). Updates z and returns true on a decrease;
// false (Rust: None) when none is found: z is the minimum to rounding. Rust twin: descend
// (private; parity through the products).
bool asg_descend(Asg a, Asg b, bool laplace, inout vec3 z, AsgTangentEigen h, float g1, float g2) {
    float tiny = 1.1920929e-7 * max(abs(h.e1), 1.0);
    // Converged: predicted decrease 1/2 g^T H^-1 g below 16 eps^2 (Rust: the same test).
    if (h.e2 > tiny && 0.5 * (g1 * g1 / h.e1 + g2 * g2 / h.e2) <= 16.0 * 1.1920929e-7 * 1.1920929e-7) {
        return false;
    }
    // Zero gradient without positive curvature (a saddle, e.g. between the two peaks of a
    // bimodal product): step +0.25 along it; the line search keeps it only if it decreases.
    float s1 = h.e1 > tiny ? -g1 / h.e1 : (g1 != 0.0 ? -0.25 * asg_copysign_one(g1) : 0.25);
    float s2 = h.e2 > tiny ? -g2 / h.e2 : (g2 != 0.0 ? -0.25 * asg_copysign_one(g2) : 0.25);
    float len = asg_hypot(s1, s2);
    float f = len > 0.5 ? 0.5 / len : 1.0;
    if (!(len > 0.0)) {
        return false;
    }
    for (int k = 0; k < 12; k++) {
        vec3 d = h.x * (s1 * f) + h.y * (s2 * f);
        if (asg_product_decrease(a, b, laplace, z, d) < 0.0) {
            z = normalize(z + d);
            return true;
        }
        f = f * 0.5;
    }
    return false;
}

// The paper's product (docs/math.md §3.1-3.2): axis = eigenvector of the smallest eigenvalue of
// M = M_a + M_b by Jacobi (sign: the larger S(z'; za) S(z'; zb)), polished by at most
// PAPER_REFINEMENT = 3 safeguarded Newton steps (descend) on the lobe-evaluated form; bandwidths = tangent form at z minus e3; log c' =
// log c_a + log c_b - e3 + ln S(z'; za) + ln S(z'; zb). Disjoint/antipodal/zero lobes give the zero
// lobe. Rust twin: product_paper.
Asg asg_product_paper(Asg a, Asg b) {
    vec3 za = a.z;
    vec3 zb = b.z;
    vec3 axes[3] = vec3[3](vec3(1.0, 0.0, 0.0), vec3(0.0, 1.0, 0.0), vec3(0.0, 0.0, 1.0));
    float m[3][3];
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            m[i][j] = asg_product_form(a, b, axes[i], axes[j]);
        }
    }
    vec3 values;
    vec3 vectors[3];
    asg_sym3_eigen(m, values, vectors);
    vec3 u3 = vectors[2];
    float s_plus = max(dot(u3, za), 0.0) * max(dot(u3, zb), 0.0);
    float s_minus = max(-dot(u3, za), 0.0) * max(-dot(u3, zb), 0.0);
    vec3 z = s_plus >= s_minus ? u3 : -u3;
    if (asg_is_zero(a) || asg_is_zero(b) || max(s_plus, s_minus) <= 0.0) {
        return asg_zero(z);
    }
    for (int k = 0; k < 3; k++) {
        float zmz = asg_product_form(a, b, z, z);
        AsgTangentForm form = AsgTangentForm(2.0, 2.0 * zmz, false, 1.0, 1.0);
        AsgTangentEigen h = asg_tangent_eigen(a, b, form, z);
        float g1 = 2.0 * asg_product_form(a, b, h.x, z);
        float g2 = 2.0 * asg_product_form(a, b, h.y, z);
        if (!asg_descend(a, b, false, z, h, g1, g2)) {
            break;
        }
    }
    float smooth_term = max(dot(z, za), 0.0) * max(dot(z, zb), 0.0);
    if (smooth_term <= 0.0) {
        return asg_zero(z);
    }
    float e3 = asg_product_form(a, b, z, z);
    AsgTangentEigen h = asg_tangent_eigen(a, b, AsgTangentForm(1.0, 0.0, false, 1.0, 1.0), z);
    float log_c = a.log_c + b.log_c - e3 + log(smooth_term);
    return asg_from_parts(h.x, h.y, z, h.e1 - e3, h.e2 - e3, log_c);
}

// The tangent Hessian of Phi at z (a closure in the Rust product_laplace).
AsgTangentEigen asg_product_laplace_hessian(Asg a, Asg b, vec3 z) {
    float zmz = asg_product_form(a, b, z, z);
    float sa = max(dot(z, a.z), 1e-9);
    float sb = max(dot(z, b.z), 1e-9);
    return asg_tangent_eigen(a, b, AsgTangentForm(2.0, 2.0 * zmz, true, sa, sb), z);
}

// The Laplace product (docs/math.md §3.2): at most LAPLACE_ITERATIONS = 64 safeguarded Newton
// steps (descend) on Phi from the
// least-Phi start among the paper's axis, za, zb and their bisector; (lambda', mu') =
// (eig(H) - 1)/2 of the tangent Hessian at the peak, log c' = log c_a c_b - Phi(z).
// Rust twin: product_laplace.
Asg asg_product_laplace(Asg a, Asg b) {
    vec3 za = a.z;
    vec3 zb = b.z;
    vec3 paper = asg_product_paper(a, b).z;
    float best_phi = ASG_PHI_OUTSIDE;
    vec3 best = paper;
    vec3 bisector = za + zb;
    // Rust normalises the zero bisector of antipodal axes to NaN, whose Phi is never the least;
    // GLSL's normalize(0) is undefined, so that candidate is skipped instead.
    bool has_bisector = dot(bisector, bisector) > 0.0;
    vec3 candidates[4] = vec3[4](paper, za, zb, has_bisector ? normalize(bisector) : paper);
    for (int k = 0; k < 4; k++) {
        float f = asg_product_laplace_phi(a, b, candidates[k]);
        if (f < best_phi) {
            best_phi = f;
            best = candidates[k];
        }
    }
    if (asg_is_zero(a) || asg_is_zero(b) || !(best_phi < ASG_PHI_OUTSIDE)) {
        return asg_zero(paper);
    }
    vec3 z = best;
    for (int k = 0; k < 64; k++) {
        float sa = max(dot(z, za), 1e-9);
        float sb = max(dot(z, zb), 1e-9);
        AsgTangentEigen h = asg_product_laplace_hessian(a, b, z);
        float g1 = 2.0 * asg_product_form(a, b, h.x, z) - dot(h.x, za) / sa - dot(h.x, zb) / sb;
        float g2 = 2.0 * asg_product_form(a, b, h.y, z) - dot(h.y, za) / sa - dot(h.y, zb) / sb;
        if (!asg_descend(a, b, true, z, h, g1, g2)) {
            break;
        }
    }
    float ca = dot(z, za);
    float cb = dot(z, zb);
    if (ca <= 0.0 || cb <= 0.0) {
        return asg_zero(z);
    }
    AsgTangentEigen h = asg_product_laplace_hessian(a, b, z);
    float log_c = a.log_c + b.log_c - asg_product_form(a, b, z, z) + log(ca) + log(cb);
    return asg_from_parts(h.x, h.y, z, (h.e1 - 1.0) * 0.5, (h.e2 - 1.0) * 0.5, log_c);
}

// The product by method (PRODUCT_*). Rust twin: product.
Asg asg_product(Asg a, Asg b, uint method) {
    if (method == ASG_PRODUCT_PAPER) {
        return asg_product_paper(a, b);
    }
    return asg_product_laplace(a, b);
}

#endif

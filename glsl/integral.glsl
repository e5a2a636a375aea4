// Device twins of src/math/integral.rs: the integral of an ASG over the sphere (docs/math.md §2;
// paper Eq. 5, 8, 9; supplemental sections 2-4), in the f32-stable forms of docs/math.md §8.2-8.3.
// Included by asg.glsl. Names: GLSL asg_<name> = Rust <name>, ASG_<NAME> = <NAME>
// (asg_library.glsl).
#ifndef ASG_INTEGRAL_GLSL
#define ASG_INTEGRAL_GLSL

// Integral methods, as the specialization constant of integral.comp / inner_asg.comp
// (src/gpu/ops.rs maps math::integral::IntegralMethod onto them).
const uint ASG_INTEGRAL_EXACT = 0u;
const uint ASG_INTEGRAL_CLOSED = 1u;    // Closed(K3::Printed)
const uint ASG_INTEGRAL_CLOSED_K3 = 2u; // Closed(K3::Curvature)
const uint ASG_INTEGRAL_PAPER = 3u;
const uint ASG_INTEGRAL_REFIT = 4u;
const uint ASG_INTEGRAL_SIMPLE = 5u;

// Which F the closed form uses.
const uint ASG_F_EXACT = 0u;
const uint ASG_F_PAPER = 1u;
const uint ASG_F_REFIT = 2u;

// F(a) = 2 pi i0e(a/2) (supplemental section 4; docs/math.md §2.2). Rust twin: f_exact.
float asg_f_exact(float a) {
    return 2.0 * 3.14159265358979 * asg_bessel_i0e(a * 0.5);
}

// The rational form of supplemental Eq. 8 in t = 1/a for a >= 1, so a^4 never overflows
// (docs/math.md §8.3). c = (p1..p4, q1..q4). Rust twin: f_rational.
float asg_f_rational(float a, float c[8]) {
    if (a < 1.0) {
        float num = ((c[0] * a + c[1]) * a + c[2]) * a + c[3];
        float den = (((a + c[4]) * a + c[5]) * a + c[6]) * a + c[7];
        return sqrt(num / den);
    }
    float t = 1.0 / a;
    float num = t * (c[0] + t * (c[1] + t * (c[2] + t * c[3])));
    float den = 1.0 + t * (c[4] + t * (c[5] + t * (c[6] + t * c[7])));
    return sqrt(num / den);
}

// The supplemental's printed constants of Eq. 8 (Rust: F_PAPER). Rust twin: f_paper.
float asg_f_paper(float a) {
    float c[8] = float[8](0.7846, 3.185, 8.775, 51.51, 0.2126, 0.808, 1.523, 1.305);
    return asg_f_rational(a, c);
}

// The refitted constants (docs/math.md §2.3; Rust: F_REFIT). Rust twin: f_refit.
float asg_f_refit(float a) {
    float c[8] = float[8](12.566, 32.571, 107.86, 529.53, 2.0344, 9.039, 16.059, 13.415);
    return asg_f_rational(a, c);
}

float asg_integral_f(uint which, float a) {
    if (which == ASG_F_PAPER) {
        return asg_f_paper(a);
    }
    if (which == ASG_F_REFIT) {
        return asg_f_refit(a);
    }
    return asg_f_exact(a);
}

// pi / sqrt(lambda mu), the large-bandwidth limit (docs/math.md §2.4). Rust twin: integral_simple.
float asg_integral_simple(float lambda, float mu) {
    return 3.14159265358979 / sqrt(lambda * mu);
}

// Paper Eq. 9 (docs/math.md §2.2), unit amplitude, bandwidths sorted so lambda >= mu:
// pi/sqrt(lm) - e^-m/(2l) [F(l-m) + ((l-m)/m) F(l-m+k3)], k3 = (l-m)/m (printed) or l/m
// (curvature). Invalid for mu << 1 (2.5). Rust twin: integral_closed (f chosen by `which`).
float asg_integral_closed(float lambda, float mu, bool curvature, uint which) {
    float l = max(lambda, mu);
    float m = min(lambda, mu);
    float a = l - m;
    float k3 = curvature ? l / m : a / m;
    return 3.14159265358979 / sqrt(l * m)
        - exp(-m) / (2.0 * l)
              * (asg_integral_f(which, a) + (a / m) * asg_integral_f(which, a + k3));
}

// 8-point Gauss-Legendre on [s0, s1] of 2 s e^{-m s^2} i0e(beta s^2) (the t = s^2 substitution).
float asg_integral_quadrature_gauss(float m, float beta, float s0, float s1) {
    const float X[4] = float[4](0.1834346424956498, 0.5255324099163290, 0.7966664774136267,
                                0.9602898564975363);
    const float W[4] = float[4](0.3626837833783620, 0.3137066458778873, 0.2223810344533745,
                                0.1012285362903763);
    float mid = 0.5 * (s0 + s1);
    float half_width = 0.5 * (s1 - s0);
    float sum = 0.0;
    for (int k = 0; k < 4; k++) {
        float sa = mid - half_width * X[k];
        float sb = mid + half_width * X[k];
        float ta = sa * sa;
        float tb = sb * sb;
        float ga = 2.0 * sa * exp(-m * ta) * asg_bessel_i0e(beta * ta);
        float gb = 2.0 * sb * exp(-m * tb) * asg_bessel_i0e(beta * tb);
        sum = sum + W[k] * (ga + gb);
    }
    return sum * half_width;
}

// One piece [t0, t1] of the quadrature: s = sqrt(t), two halves in s.
float asg_integral_quadrature_piece(float m, float beta, float t0, float t1) {
    float s0 = sqrt(t0);
    float s1 = sqrt(t1);
    float sm = 0.5 * (s0 + s1);
    return asg_integral_quadrature_gauss(m, beta, s0, sm)
         + asg_integral_quadrature_gauss(m, beta, sm, s1);
}

// The fallback quadrature of docs/math.md §2.5: I = pi int_0^1 e^{-mu t} i0e(beta t) dt,
// beta = (l - m)/2, split at t1 = min(1, 16/beta), t = s^2, 2 x 2 x 8-point Gauss-Legendre (32 nodes).
// Rust twin: integral_quadrature.
float asg_integral_quadrature(float lambda, float mu) {
    float l = max(lambda, mu);
    float m = min(lambda, mu);
    float beta = 0.5 * (l - m);
    float t1 = beta * (1.0 / 16.0) > 1.0 ? 16.0 / beta : 1.0;
    float total = asg_integral_quadrature_piece(m, beta, 0.0, t1);
    if (t1 < 1.0) {
        total = total + asg_integral_quadrature_piece(m, beta, t1, 1.0);
    }
    return 3.14159265358979 * total;
}

// The hybrid of docs/math.md §2.5: quadrature for min(l, m) < HYBRID_MU = 8, else the closed form
// with exact F and k3 = l/m. Rust twin: integral_exact.
float asg_integral_exact(float lambda, float mu) {
    if (min(lambda, mu) < 8.0) {
        return asg_integral_quadrature(lambda, mu);
    }
    return asg_integral_closed(lambda, mu, true, ASG_F_EXACT);
}

// The unit-amplitude integral by method (INTEGRAL_*). Rust twin: unit_integral.
float asg_unit_integral(float lambda, float mu, uint method) {
    if (method == ASG_INTEGRAL_CLOSED) {
        return asg_integral_closed(lambda, mu, false, ASG_F_EXACT);
    }
    if (method == ASG_INTEGRAL_CLOSED_K3) {
        return asg_integral_closed(lambda, mu, true, ASG_F_EXACT);
    }
    if (method == ASG_INTEGRAL_PAPER) {
        return asg_integral_closed(lambda, mu, false, ASG_F_PAPER);
    }
    if (method == ASG_INTEGRAL_REFIT) {
        return asg_integral_closed(lambda, mu, true, ASG_F_REFIT);
    }
    if (method == ASG_INTEGRAL_SIMPLE) {
        return asg_integral_simple(lambda, mu);
    }
    return asg_integral_exact(lambda, mu);
}

// c I(lambda, mu) of an ASG (paper Eq. 5/9). The zero lobe integrates to 0 (its log c never
// reaches exp). Where the Rust twin returns Error::OutOfDomain (no finite unit integral, a
// negative one, or a value that overflows) this returns NaN, which the host turns into that
// error. Rust twin: integral.
float asg_integral(Asg g, uint method) {
    if (asg_is_zero(g)) {
        return 0.0;
    }
    float unit = asg_unit_integral(g.lambda, g.mu, method);
    // Written so that NaN fails it too.
    if (!(unit >= 0.0 && unit <= ASG_F32_MAX)) {
        return asg_nan();
    }
    float value = unit * exp(min(g.log_c, 88.75));
    if (!(value <= ASG_F32_MAX)) {
        return asg_nan();
    }
    return value;
}

#endif

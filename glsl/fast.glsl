// The per-light method `fast` (src/render/fast.rs; docs/math.md section 6.5): one SG light
// against the true microfacet BRDF by blurring the NDF's slope density, taken as a scale mixture
// of Gaussians, with the light. Function by function: GLSL asg_fast_<name> is the Rust
// render::fast::<name> (Sym::<op> for asg_fast_sym_<op>), with Settings::default()
// (ASG_FAST_NODES, ASG_FAST_NEWTON). In the local frame [t, b, n] = identity: o and the light
// axis p local, the SG exp(2 nu (v.p - 1)) of unit amplitude; a symmetric 2x2 matrix [a, b; b, c]
// is the vec3 (a, b, c), a slope the vec2 x = (h.x, h.y)/h.z.
//
// f32 forms where the f64 twin's would cancel: ln L = -nu |i - p|^2 (exact for a unit p, and
// insensitive to the rounding of p's length), the mixture integral in tau = ln(W/k) with
// Gamma(k)'s log density -k(e^tau - 1 - tau) - (ln Gamma(k) - k ln k + k) (no large terms for
// Ashikhmin-Shirley's k up to 5e4), and exact derivatives of its log integrand.
//
// Part of shading.glsl (it uses AsgLightPoint, asg_smith_g1 and asg_diffuse_integral from there),
// which includes it before its dispatch asg_light_terms.
#ifndef ASG_FAST_GLSL
#define ASG_FAST_GLSL

#ifndef ASG_SHADING_GLSL
#error "fast.glsl is part of shading.glsl: include shading.glsl or asg_library.glsl"
#endif

// Settings::default(): Gauss-Hermite nodes of the mixture integral, most Newton steps.
const int ASG_FAST_NODES = 4;
const int ASG_FAST_NEWTON = 4;

const float ASG_FAST_LN_2PI = 1.8378770664093453;

// Sym::det, Sym::inv, Sym::mul, Sym::quad.
float asg_fast_sym_det(vec3 m) {
    return m.x * m.z - m.y * m.y;
}

vec3 asg_fast_sym_inv(vec3 m) {
    return vec3(m.z, -m.y, m.x) / asg_fast_sym_det(m);
}

vec2 asg_fast_sym_mul(vec3 m, vec2 v) {
    return vec2(m.x * v.x + m.y * v.y, m.y * v.x + m.z * v.y);
}

float asg_fast_sym_quad(vec3 m, vec2 v) {
    return dot(v, asg_fast_sym_mul(m, v));
}

// Node j of the n-point probabilists' Gauss-Hermite rule: (z, weight), weights summing to 1.
// Rust twin: render::fast::hermite (n from 1 to 5).
vec2 asg_fast_hermite(int j, int n) {
    if (n <= 1) {
        return vec2(0.0, 1.0);
    }
    if (n == 2) {
        return vec2(j == 0 ? -1.0 : 1.0, 0.5);
    }
    if (n == 3) {
        return j == 1 ? vec2(0.0, 2.0 / 3.0) : vec2(j == 0 ? -1.7320508075688772 : 1.7320508075688772,
                                                     1.0 / 6.0);
    }
    if (n == 4) {
        // sqrt(3 -+ sqrt 6), (3 +- sqrt 6)/12.
        vec2 inner = vec2(0.741963784302726, 0.4541241452319315);
        vec2 outer = vec2(2.3344142183389773, 0.04587585476806851);
        vec2 v = (j == 1 || j == 2) ? inner : outer;
        return vec2(j < 2 ? -v.x : v.x, v.y);
    }
    // sqrt(5 -+ sqrt 10), (7 +- 2 sqrt 10)/60, 8/15.
    if (j == 2) {
        return vec2(0.0, 8.0 / 15.0);
    }
    vec2 inner = vec2(1.3556261799742659, 0.2220759220056126);
    vec2 outer = vec2(2.8569700138728056, 0.0112574113277207);
    vec2 v = (j == 1 || j == 3) ? inner : outer;
    return vec2(j < 2 ? -v.x : v.x, v.y);
}

// ln Gamma(x) - (x ln x - x) for x >= 8 by Stirling's series. Rust twin: stirling_remainder.
float asg_fast_stirling_remainder(float x) {
    float z = 1.0 / (x * x);
    return -0.5 * log(x) + 0.5 * ASG_FAST_LN_2PI
        + (1.0 / 12.0 - z * (1.0 / 360.0 - z * (1.0 / 1260.0 - z / 1680.0))) / x;
}

// ln Gamma(x) for x > 0 (Stirling's series after shifting to x >= 8). Rust twin: ln_gamma.
float asg_fast_ln_gamma(float x) {
    float shift = 0.0;
    for (int k = 0; k < 8 && x < 8.0; ++k) {
        shift -= log(x);
        x += 1.0;
    }
    return shift + x * log(x) - x + asg_fast_stirling_remainder(x);
}

// ln Gamma(k) - k ln k + k (1 at GGX's k = 1). Rust twin: ln_gamma_gap.
float asg_fast_ln_gamma_gap(float k) {
    if (k == 1.0) {
        return 1.0;
    }
    if (k < 8.0) {
        return asg_fast_ln_gamma(k) - k * log(k) + k;
    }
    return asg_fast_stirling_remainder(k);
}

// e^t - 1 - t (its series to t^9 for |t| < 1/4). Rust twin: exp_minus_linear.
float asg_fast_exp_minus_linear(float t) {
    if (abs(t) < 0.25) {
        float term = 0.5 * t * t;
        float sum = term;
        for (int n = 3; n <= 9; ++n) {
            term *= t / float(n);
            sum += term;
        }
        return sum;
    }
    return exp(t) - 1.0 - t;
}

// Ashikhmin-Shirley's slope density as a Student-t while the product's peak is sought:
// m = sqrt((nu + 3)(nv + 3)). Rust twin: as_tail.
float asg_fast_as_tail(float nu, float nv) {
    return sqrt(nu + 3.0) * sqrt(nv + 3.0);
}

// B = (bx, by) and the mixture W ~ Gamma(k) as (bx, by, k); k = 0 for Beckmann's one Gaussian
// N(0, B/2). Ashikhmin-Shirley's m in the direction of x where at_peak (going over to as_tail
// within 1e-3 of the NDF's width of x = 0), else as_tail. Rust twin: mixture (Mixture::Gauss as
// k = 0).
vec3 asg_fast_mixture(uint model, vec2 params, bool at_peak, vec2 x) {
    if (model == ASG_NDF_BECKMANN) {
        return vec3(params * params, 0.0);
    }
    if (model == ASG_NDF_GGX) {
        return vec3(params * params, 1.0);
    }
    float tail = asg_fast_as_tail(params.x, params.y);
    float eps = 1e-6 * (1.0 / (params.x + 3.0) + 1.0 / (params.y + 3.0));
    float m = at_peak
        ? (params.x * x.x * x.x + params.y * x.y * x.y + eps * (tail - 3.0)) / (dot(x, x) + eps)
            + 3.0
        : tail;
    return vec3(m / (params.x + 3.0), m / (params.y + 3.0), 0.5 * m - 1.0);
}

// ln L at the slope x, its gradient and Hessian exactly, and Gauss-Newton's -s J^T J.
struct AsgFastLight {
    float l;
    vec2 g;
    vec3 ex;
    vec3 gn;
};

// ln L, its gradient, its exact Hessian and Gauss-Newton's at the slope x (s = 2 nu); with
// i(x) = 2(o.h)h - o, h = (x, 1)/rho, J = di/dx. Rust twin: light_derivs (with incident).
AsgFastLight asg_fast_light_derivs(vec3 o, vec3 p, float s, vec2 x) {
    float r = 1.0 + dot(x, x);
    float rho = sqrt(r);
    vec3 h = vec3(x, 1.0) / rho;
    float oh = dot(o, h);
    vec3 i = h * (2.0 * oh) - o;
    vec3 dhx = (vec3(1.0, 0.0, 0.0) - h * h.x) / rho;
    vec3 dhy = (vec3(0.0, 1.0, 0.0) - h * h.y) / rho;
    vec3 jx = h * (2.0 * dot(o, dhx)) + dhx * (2.0 * oh);
    vec3 jy = h * (2.0 * dot(o, dhy)) + dhy * (2.0 * oh);
    vec3 gn = -s * vec3(dot(jx, jx), dot(jx, jy), dot(jy, jy));
    vec2 g = s * vec2(dot(jx, p), dot(jy, p));
    // ln L = s(2AB/R - o.p - 1), A = o.v, B = p.v, R = 1 + |x|^2.
    float aa = dot(o.xy, x) + o.z;
    float bb = dot(p.xy, x) + p.z;
    vec2 u = bb * o.xy + aa * p.xy;
    float ab = aa * bb;
    float r2 = r * r;
    float r3 = r2 * r;
    float h00 = 2.0 * o.x * p.x / r - 4.0 * u.x * x.x / r2 - 2.0 * ab / r2
        + 8.0 * ab * x.x * x.x / r3;
    float h01 = (o.x * p.y + p.x * o.y) / r - 2.0 * (u.x * x.y + x.x * u.y) / r2
        + 8.0 * ab * x.x * x.y / r3;
    float h11 = 2.0 * o.y * p.y / r - 4.0 * u.y * x.y / r2 - 2.0 * ab / r2
        + 8.0 * ab * x.y * x.y / r3;
    vec3 d = i - p;
    return AsgFastLight(-0.5 * s * dot(d, d), g, 2.0 * s * vec3(h00, h01, h11), gn);
}

// The exact Hessian where it is negative definite, else Gauss-Newton's. Rust twin: concave.
vec3 asg_fast_concave(vec3 ex, vec3 gn) {
    return ex.x < 0.0 && asg_fast_sym_det(ex) > 0.0 ? ex : gn;
}

// ln P (up to a constant), its gradient, and a negative definite Hessian.
struct AsgFastNdf {
    float f;
    vec2 g;
    vec3 h;
};

// ln P at the slope x with its gradient and the Student-t's Hessian without its positive
// rank-one part. Rust twin: ndf_derivs.
AsgFastNdf asg_fast_ndf_derivs(uint model, vec2 params, vec2 x) {
    vec3 mix = asg_fast_mixture(model, params, false, x);
    vec2 gx = x / mix.xy;
    float q = dot(x, gx);
    if (mix.z == 0.0) {
        return AsgFastNdf(-q, -2.0 * gx, vec3(-2.0 / mix.x, 0.0, -2.0 / mix.y));
    }
    float k = mix.z;
    float c = 2.0 * (k + 1.0) / (1.0 + q);
    return AsgFastNdf(-(k + 1.0) * asg_log1p(q), -c * gx, vec3(-c / mix.x, 0.0, -c / mix.y));
}

// Whether the slope x reflects o above the horizon: 2(o_xy.x + o_z) > o_z(1 + |x|^2).
// Rust twin: above_horizon.
bool asg_fast_above_horizon(vec3 o, vec2 x) {
    return 2.0 * (dot(o.xy, x) + o.z) > o.z * (1.0 + dot(x, x));
}

// ln L + ln P (up to a constant) at the slope x, -inf beyond the horizon. Rust twin: ln_product.
float asg_fast_ln_product(AsgLightPoint c, float s, vec2 x) {
    if (!asg_fast_above_horizon(c.o, x)) {
        return -1.0 / 0.0;
    }
    vec3 h = vec3(x, 1.0) * inversesqrt(1.0 + dot(x, x));
    vec3 d = h * (2.0 * dot(c.o, h)) - c.o - c.p;
    return -0.5 * s * dot(d, d) + asg_fast_ndf_derivs(c.model, c.params, x).f;
}

// Damped Newton on ln L + ln P from the better of h = n and `start`, inside the horizon.
// Rust twin: product_peak.
vec2 asg_fast_product_peak(AsgLightPoint c, float s, vec2 start) {
    vec2 x = vec2(0.0);
    float fx = asg_fast_ln_product(c, s, x);
    float fs = asg_fast_ln_product(c, s, start);
    if (fs > fx) {
        x = start;
        fx = fs;
    }
    for (int it = 0; it < ASG_FAST_NEWTON; ++it) {
        AsgFastLight l = asg_fast_light_derivs(c.o, c.p, s, x);
        AsgFastNdf n = asg_fast_ndf_derivs(c.model, c.params, x);
        vec3 h = asg_fast_concave(l.ex, l.gn) + n.h;
        vec2 d = -asg_fast_sym_mul(asg_fast_sym_inv(h), l.g + n.g);
        bool moved = false;
        for (int k = 0; k < 6; ++k) {
            vec2 xn = x + d;
            float fnew = asg_fast_ln_product(c, s, xn);
            if (fnew > fx) {
                x = xn;
                fx = fnew;
                moved = true;
                break;
            }
            d *= 0.5;
        }
        if (!moved || length(d) < 1e-9 * (1.0 + length(x))) {
            break;
        }
    }
    return x;
}

// The light's quadratic at the product's peak xs: ln L ~ l + g.d - d.H.d/2, d = x - xs, H positive
// semi-definite (singular where i(x) is, at o.h = 0; never inverted). Rust twin: LightQuad.
struct AsgFastLightQuad {
    float l;
    vec2 g;
    vec3 h;
    vec2 xs;
};

// The light's precision: -ex where positive definite with its quadratic's peak excess
// g.H^-1.g/2 at most ASG_FAST_PRECISION_BLEND of the headroom 1 - l above ln L <= 0, -gn where
// not positive definite or the excess reaches the headroom, blended linearly in the excess ratio
// between (continuous). Rust twin: light_precision (PRECISION_BLEND).
const float ASG_FAST_PRECISION_BLEND = 0.75;

vec3 asg_fast_light_precision(float l, vec2 g, vec3 ex, vec3 gn) {
    vec3 h = -ex;
    float det = asg_fast_sym_det(h);
    if (!(h.x > 0.0 && det > 0.0)) {
        return -gn;
    }
    float rho = 0.5 * asg_fast_sym_quad(vec3(h.z, -h.y, h.x), g) / ((1.0 - l) * det);
    float t = clamp((rho - ASG_FAST_PRECISION_BLEND) / (1.0 - ASG_FAST_PRECISION_BLEND), 0.0, 1.0);
    return (1.0 - t) * h - t * gn;
}

// One NDF Gaussian N(x; 0, (wD)^-1), D = diag(2/b), blurred by the light's quadratic, in
// precision form (Q = wD, A = H + Q, b = g - Q xs): the log of the blur
// l - xs.Q.xs/2 + b.A^-1.b/2 + ln(|Q|/|A|)/2, the product lobe's mean m = xs + A^-1 b and
// covariance A^-1, and the log's first two derivatives in ln w. Rust twin: blur.
struct AsgFastBlur {
    float ln;
    vec2 m;
    vec3 cov;
    float d1;
    float d2;
};

AsgFastBlur asg_fast_blur(AsgFastLightQuad q, vec2 d, float w) {
    vec2 qd = w * d;
    vec3 a = q.h + vec3(qd.x, 0.0, qd.y);
    vec3 ai = asg_fast_sym_inv(a);
    vec2 b = q.g - qd * q.xs;
    vec2 u = asg_fast_sym_mul(ai, b);
    vec2 m = q.xs + u;
    float ln = q.l - 0.5 * dot(qd * q.xs, q.xs) + 0.5 * dot(b, u)
        + 0.5 * log(qd.x * qd.y / asg_fast_sym_det(a));
    vec2 qm = qd * m;
    float tr1 = ai.x * qd.x + ai.z * qd.y;
    float ma = ai.x * qd.x;
    float mc = ai.z * qd.y;
    float tr2 = ma * ma + 2.0 * ai.y * ai.y * qd.x * qd.y + mc * mc;
    float d1 = -0.5 * dot(m, qm) + 1.0 - 0.5 * tr1;
    float d2 = asg_fast_sym_quad(ai, qm) - 1.0 + 0.5 * tr2;
    return AsgFastBlur(ln, m, ai, d1, d2);
}

// The mixture's log integrand in tau = ln(W/k) and its first two derivatives, exactly:
// f = -k(e^tau - 1 - tau) + ln I(w), w = k e^tau, ln I of asg_fast_blur.
// Rust twin: mixture_log_integrand.
vec3 asg_fast_mixture_log_integrand(float k, AsgFastLightQuad q, vec2 d, float tau) {
    float e = exp(tau);
    AsgFastBlur bl = asg_fast_blur(q, d, k * e);
    float em = asg_fast_exp_minus_linear(tau);
    return vec3(-k * em + bl.ln, -k * (em + tau) + bl.d1, -k * e + bl.d1 + bl.d2);
}

// The mixture integral over W ~ Gamma(k) in tau = ln(W/k): per node (ln weight, w) in lw[j],
// ws[j]; returns the count. Rust twin: gamma_nodes.
int asg_fast_gamma_nodes(float k, AsgFastLightQuad q, vec2 d, out float lw[5], out float ws[5]) {
    float q0 = 0.5 * dot(d * q.xs, q.xs);
    float t1 = log((k + 1.0) / (k * (1.0 + q0)));
    float t = asg_fast_mixture_log_integrand(k, q, d, t1).x
        > asg_fast_mixture_log_integrand(k, q, d, 0.0).x ? t1 : 0.0;
    float curv = max(k, 1e-3);
    for (int it = 0; it < ASG_FAST_NEWTON; ++it) {
        vec3 hd = asg_fast_mixture_log_integrand(k, q, d, t);
        float g = hd.y;
        float cv = -hd.z;
        if (isnan(g) || isinf(g) || isnan(cv) || isinf(cv)) {
            break;
        }
        if (cv > 1e-6) {
            curv = cv;
            float step = clamp(g / cv, -2.0, 2.0);
            t += step;
            if (abs(step) < 1e-4) {
                break;
            }
        } else {
            t += 0.5 * sign(g);
        }
    }
    float sd = inversesqrt(curv);
    float gap = asg_fast_ln_gamma_gap(k);
    for (int j = 0; j < ASG_FAST_NODES; ++j) {
        vec2 zw = asg_fast_hermite(j, ASG_FAST_NODES);
        float tj = t + sd * zw.x;
        lw[j] = log(sd * 2.5066282746310002 * zw.y) + 0.5 * zw.x * zw.x
            - k * asg_fast_exp_minus_linear(tj) - gap;
        ws[j] = k * exp(tj);
    }
    return ASG_FAST_NODES;
}

// The standard normal's (ln Phi(z), phi(z)/Phi(z)), in logs (a lobe far beyond the horizon is a
// tiny Phi times a Gaussian value out of f32's range): the asymptotic ratio below z = -6, else
// erfc by the rational Chebyshev form of Numerical Recipes' erfcc (relative error < 1.2e-7; the
// Rust twin takes libm's). Rust twin: ln_normal_cdf_ratio.
vec2 asg_fast_ln_normal_cdf_ratio(float z) {
    float ln_pdf = -0.5 * z * z - 0.5 * ASG_FAST_LN_2PI;
    if (z < -6.0) {
        float z2 = 1.0 / (z * z);
        float ratio = -z / (1.0 - z2 + 3.0 * z2 * z2 - 15.0 * z2 * z2 * z2);
        return vec2(ln_pdf - log(ratio), ratio);
    }
    float x = -z * 0.7071067811865476;
    float ax = abs(x);
    float t = 1.0 / (1.0 + 0.5 * ax);
    float e = t * exp(-ax * ax - 1.26551223 + t * (1.00002368 + t * (0.37409196
        + t * (0.09678418 + t * (-0.18628806 + t * (0.27886807 + t * (-1.13520398
        + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277)))))))));
    float cdf = 0.5 * (x >= 0.0 ? e : 2.0 - e);
    return vec2(log(cdf), exp(ln_pdf) / cdf);
}

// K and the Fresnel weight (1 - o.h)^5 at the slope x (above the horizon): Ashikhmin-Shirley
// K = min(1, n.i/n.o), the others G2(i, o) (o.h)/((n.o)(n.h)) with G1(o) = g1o given.
// Rust twin: factors.
vec2 asg_fast_factors(AsgLightPoint c, vec2 x, float g1o) {
    vec3 h = vec3(x, 1.0) * inversesqrt(1.0 + dot(x, x));
    float ohr = dot(c.o, h);
    vec3 i = h * (2.0 * ohr) - c.o;
    float oh = max(ohr, 0.0);
    float iz = max(i.z, 1e-9);
    float k;
    if (c.model == ASG_NDF_ASHIKHMIN_SHIRLEY) {
        k = min(iz / c.o.z, 1.0);
    } else {
        float g = c.shadowing
            ? asg_smith_g1(c.model, c.params, mat3(1.0), normalize(vec3(i.xy, iz))) * g1o
            : 1.0;
        k = g * oh / (c.o.z * h.z);
    }
    float t = 1.0 - clamp(oh, 0.0, 1.0);
    float t2 = t * t;
    return vec2(k, t2 * t2 * t);
}

// The sigma points: sqrt 2 (cos a, sin a), a = 0.5 + 2 pi j/3.
const vec2 ASG_FAST_SIGMA[3] = vec2[3](vec2(1.2410891611274912, 0.6780100988420897),
    vec2(-1.2077185501833934, 0.7358096924768811),
    vec2(-0.033370610944098315, -1.4138197913189707));

// (K, K times the Fresnel weight) of the product lobe of mean `at` and covariance cc: averaged
// over three sigma points, the triangle ASG_FAST_SIGMA scaled by ASG_FAST_SIGMA_SCALE in cc's
// whitened coordinates and shrunk as a whole to ASG_FAST_SIGMA_SCALE of the scale at which its
// first point would reach the horizon (the disc of centre cxy, radius r) where that is nearer
// (continuous in the inputs). Rust twin: lobe_factors (SIGMA_SCALE).
const float ASG_FAST_SIGMA_SCALE = 0.7;

vec2 asg_fast_lobe_factors(AsgLightPoint c, vec2 at, vec3 cc, vec2 cxy, float r, float g1o) {
    vec4 e = asg_sym2_eigen(cc.x, cc.y, cc.z);
    // The larger axis at an angle in (0.3 - pi/2, 0.3 + pi/2]: no sign flip by rounding where
    // it lies along a coordinate axis (a symmetric view).
    vec2 v1 = e.w <= -0.9553364891256060 ? -e.zw : e.zw;
    vec2 a1 = sqrt(max(e.x, 0.0)) * v1;
    vec2 a2 = sqrt(max(e.y, 0.0)) * vec2(-v1.y, v1.x);
    // The scale rho <= 1 at which the first point reaches the horizon: the positive root of
    // |q + rho u|^2 = r^2, q = at - cxy (0 where `at` itself is not inside).
    vec2 u[3];
    for (int j = 0; j < 3; ++j) {
        u[j] = ASG_FAST_SIGMA[j].x * a1 + ASG_FAST_SIGMA[j].y * a2;
    }
    vec2 q = at - cxy;
    float cq = dot(q, q) - r * r;
    float rho = cq < 0.0 ? 1.0 : 0.0;
    for (int j = 0; j < 3 && cq < 0.0; ++j) {
        float uq = dot(u[j], q);
        rho = min(rho, -cq / (uq + sqrt(uq * uq - dot(u[j], u[j]) * cq)));
    }
    float scale = ASG_FAST_SIGMA_SCALE * rho;
    vec2 acc = vec2(0.0);
    for (int j = 0; j < 3; ++j) {
        vec2 f = asg_fast_factors(c, at + scale * u[j], g1o);
        acc += vec2(f.x, f.x * f.y) / 3.0;
    }
    return acc;
}

// (a, b) of LightTerms for the unit SG light by `fast` (o above the surface; (0, 0) where the
// sum is not finite). Rust twin: specular (specular_with at Settings::default()).
vec2 asg_fast_specular(AsgLightPoint c) {
    vec3 o = c.o;
    if (!(o.z > 0.0)) {
        return vec2(0.0);
    }
    float s = 2.0 * c.nu;
    vec3 hl = o + c.p;
    vec2 start = hl.z > 1e-3 * length(hl) ? hl.xy / hl.z : vec2(0.0);
    vec2 xs = asg_fast_product_peak(c, s, start);
    // The light's quadratic at the peak.
    AsgFastLight ld = asg_fast_light_derivs(o, c.p, s, xs);
    AsgFastLightQuad q = AsgFastLightQuad(ld.l, ld.g,
                                          asg_fast_light_precision(ld.l, ld.g, ld.ex, ld.gn), xs);
    // The mixture's nodes.
    vec3 mix = asg_fast_mixture(c.model, c.params, true, xs);
    vec2 d = 2.0 / mix.xy;
    float lw[5];
    float ws[5];
    int count = 1;
    lw[0] = 0.0;
    ws[0] = 1.0;
    if (mix.z > 0.0) {
        count = asg_fast_gamma_nodes(mix.z, q, d, lw, ws);
    }
    // Per node the product lobe, its horizon share and its factors.
    vec2 cxy = o.xy / o.z;
    float r = 1.0 / o.z;
    float g1o = c.shadowing && c.model != ASG_NDF_ASHIKHMIN_SHIRLEY
        ? asg_smith_g1(c.model, c.params, mat3(1.0), o) : 1.0;
    vec2 ab = vec2(0.0);
    for (int j = 0; j < count; ++j) {
        AsgFastBlur bl = asg_fast_blur(q, d, ws[j]);
        vec2 dxy = bl.m - cxy;
        float dist = length(dxy);
        float ln_frac = 0.0;
        vec2 at = bl.m;
        if (dist > 1e-12 * r) {
            vec2 u = dxy / dist;
            float sd = sqrt(asg_fast_sym_quad(bl.cov, u));
            vec2 cr = asg_fast_ln_normal_cdf_ratio((r - dist) / sd);
            ln_frac = cr.x;
            at = bl.m - u * (sd * cr.y);
        }
        // The lobe's value above the horizon: its weight, blur and share as one exponent.
        float weight = exp(lw[j] + bl.ln + ln_frac);
        if (!(weight > 0.0 && weight <= ASG_F32_MAX)) {
            continue;
        }
        ab += weight * asg_fast_lobe_factors(c, at, bl.cov, cxy, r, g1o);
    }
    if (any(isnan(ab)) || any(isinf(ab))) {
        return vec2(0.0);
    }
    return ab;
}

float asg_fast_diffuse_linear(float c, float s, float u0, float u1) {
    float du = u1 - u0;
    if (!(du > 0.0)) {
        return 0.0;
    }
    float x = s * du;
    float k = asg_one_minus_exp_over(x);
    return c * exp(max(-s * u0, ASG_EXP_FLOOR)) * du
        * (du * asg_fast_exp_minus_linear(-x) / (x * x) + k * (1.0 - u1));
}

// The diffuse term of `fast` (p.n = cos gamma): the piece where the circle around p is wholly
// above the horizon exactly, the one where it crosses it by 2 panels (ASG_FAST_DIFFUSE_PANELS).
// Rust twin: diffuse (DIFFUSE_PANELS).
const int ASG_FAST_DIFFUSE_PANELS = 2;

float asg_fast_diffuse(float cos_gamma, float nu) {
    float c = clamp(cos_gamma, -1.0, 1.0);
    float sg = sqrt(max(1.0 - c * c, 0.0));
    float s = 2.0 * nu;
    float ua = 1.0 - sg;
    float ub = 1.0 + sg;
    float sum = c > 0.0 ? asg_fast_diffuse_linear(c, s, 0.0, ua)
                        : asg_fast_diffuse_linear(c, s, ub, 2.0);
    float u = ua;
    for (int j = 0; j < ASG_FAST_DIFFUSE_PANELS; ++j) {
        if (u >= ub) {
            break;
        }
        float next = j + 1 == ASG_FAST_DIFFUSE_PANELS ? ub : min(u + 4.0 / s, ub);
        sum += asg_diffuse_panel(c, sg, s, u, next);
        u = next;
    }
    return 2.0 * ASG_SHADE_PI * sum;
}

// (a, b, diffuse) of LightTerms by `fast`: asg_fast_specular and, where `diffuse`,
// asg_fast_diffuse. Rust twin: light_terms.
vec3 asg_fast_light_terms(AsgLightPoint c, bool diffuse) {
    vec2 ab = asg_fast_specular(c);
    return vec3(ab, diffuse ? asg_fast_diffuse(c.p.z, c.nu) : 0.0);
}

#endif

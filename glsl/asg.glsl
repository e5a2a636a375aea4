// Device twins of the Rust math (src/math/*), function by function: GLSL asg_<name> is the Rust
// <name> its comment names (asg_eval, already prefixed, is math::lobe::asg_eval), types Asg<Name>
// the Rust <Name> (AsgSg: math::lobe::Sg), constants ASG_<NAME> (the rule: asg_library.glsl).
// Pure functions, no buffers or declarations needed: a host may include this file alone.
// f32 numerics follow docs/math.md section 8; every function names the equation it implements.
#ifndef ASG_GLSL
#define ASG_GLSL

// An ASG G(v) = c * max(v.z, 0) * exp(-lambda (v.x)^2 - mu (v.y)^2) with frame [x, y, z] and the
// amplitude as log c (src/math/lobe.rs `Asg`).
struct Asg {
    vec3 x;
    vec3 y;
    vec3 z;
    float lambda;
    float mu;
    float log_c;
};

// An SG c * exp(2 nu (v.p - 1)) in the supplemental's convention (src/math/lobe.rs `Sg`).
struct AsgSg {
    vec3 p;
    float nu;
    float log_c;
};

// Below this exp() is 0 in f32 (e^-103.3 is the smallest subnormal). Exponent arguments are
// clamped here so that log c = -inf (the zero lobe) never reaches exp(): GLSL leaves exp(-inf)
// unspecified, the clamp gives the same 0 the Rust twin gets.
const float ASG_EXP_FLOOR = -128.0;

// The largest finite f32 (Rust's f32::MAX; src/glsl.rs checks it): a value above it has
// overflowed.
const float ASG_F32_MAX = 3.4028235e38;

// 2^126 and log2(e) for asg_eval's exponent.
const float ASG_TWO_126 = 8.507059e37;
const float ASG_LOG2_E = 1.44269504;

// G(v) of an ASG: paper Eq. 1 / docs/math.md §1.1, in the stable form of docs/math.md §8.4-8.5:
// one exp of log c - lambda (v.x)^2 - mu (v.y)^2 (underflows safely to 0 for huge bandwidths), times
// the smooth term max(v.z, 0); never sin^2 = 1 - (v.z)^2. Rust twin: math::lobe::asg_eval, which
// computes exp(e) * smooth and, where exp(e) alone overflows (log c at the edge of the range),
// exp(e + ln smooth) (docs/math.md §8.4). Here the same function without a branch or a second
// exp (lavapipe runs both sides of every branch, so the fallback cost a log and an exp per value):
// exp(e) = 2^y with y = e log2(e); where 2^y would overflow (y > 126), 2^126 moves from the exp
// into the smooth term (an exact power-of-two scaling), so the value is finite exactly where
// y + log2(smooth) < 128, for every normal smooth term. Elsewhere the result is the
// exp2(y) * smooth that GLSL's exp computes.
float asg_eval(Asg g, vec3 v) {
    float lx = dot(v, g.x);
    float ly = dot(v, g.y);
    float smooth_term = max(dot(v, g.z), 0.0);
    float y = max(g.log_c - g.lambda * lx * lx - g.mu * ly * ly, ASG_EXP_FLOOR) * ASG_LOG2_E;
    bool high = y > 126.0;
    float value = exp2(high ? y - 126.0 : y) * (high ? smooth_term * ASG_TWO_126 : smooth_term);
    return smooth_term == 0.0 ? 0.0 : value;
}

// c * exp(2 nu (v.p - 1)) of an SG (supplemental section 1) in the stable form
// exp(log c - nu |v - p|^2) (docs/math.md §8.5: 2 (1 - v.p) = |v - p|^2, exact to f32 rounding even
// at nu = 1e6). Rust twin: math::lobe::sg_eval.
float asg_sg_eval(AsgSg g, vec3 v) {
    vec3 d = v - g.p;
    float e = g.log_c - g.nu * dot(d, d);
    return exp(max(e, ASG_EXP_FLOOR));
}

// (1 - e^-k) / k for k >= 0, with the limit 1 at k = 0 (docs/math.md §8.1: the naive form is
// 4.6 % off in f32 at k = 1e-6). GLSL has no expm1, so below k = 0.5 the Taylor series
// sum_n (-k)^n / (n+1)! to n = 8 (truncation < 5e-10), above it the direct form, whose
// cancellation costs at most ~1.5 eps there. Rust twin: math::special::one_minus_exp_over (which
// uses expm1 above 1e-3; both are the same function to f32 rounding).
float asg_one_minus_exp_over(float k) {
    if (k < 0.5) {
        return 1.0 - k * (1.0 / 2.0
                 - k * (1.0 / 6.0
                 - k * (1.0 / 24.0
                 - k * (1.0 / 120.0
                 - k * (1.0 / 720.0
                 - k * (1.0 / 5040.0
                 - k * (1.0 / 40320.0
                 - k * (1.0 / 362880.0))))))));
    }
    return (1.0 - exp(-k)) / k;
}

// Exponentially scaled modified Bessel function i0e(x) = e^-x I0(x), by the Abramowitz-Stegun
// 9.8.1 / 9.8.2 polynomials (max. relative error 4.7e-7, docs/math.md §2.3).
// Rust twin: math::special::bessel_i0e.
float asg_bessel_i0e(float x) {
    x = abs(x);
    if (x < 3.75) {
        float t = x / 3.75;
        float t2 = t * t;
        float p = 1.0
            + t2 * (3.5156229
            + t2 * (3.0899424
            + t2 * (1.2067492
            + t2 * (0.2659732
            + t2 * (0.0360768
            + t2 * 0.0045813)))));
        return p * exp(-x);
    }
    float t = 3.75 / x;
    float p = 0.39894228
        + t * (0.01328592
        + t * (0.00225319
        + t * (-0.00157565
        + t * (0.00916281
        + t * (-0.02057706
        + t * (0.02635537
        + t * (-0.01647633
        + t * 0.00392377)))))));
    return p * inversesqrt(x);
}

// -inf, the log c of the zero lobe, built from its bits (GLSL has no infinity literal).
float asg_neg_inf() {
    return uintBitsToFloat(0xff800000u);
}

// A quiet NaN, written by kernels to flag "no finite value" (the host turns it into an error).
float asg_nan() {
    return uintBitsToFloat(0x7fc00000u);
}

// True for the zero lobe (log c = -inf). Written as a comparison, not isinf(), so that a compiler
// assuming no infinities cannot drop it; finite log c below -3e38 counts as zero too (it is).
bool asg_is_zero(Asg g) {
    return g.log_c < -3.0e38;
}

// copysign(1, x) by the sign bit, as Rust's f32::copysign (sign(x) is 0 at x = 0, and -0.0 >= 0
// is true, so neither matches Rust for signed zeros).
float asg_copysign_one(float x) {
    return uintBitsToFloat((floatBitsToUint(x) & 0x80000000u) | 0x3f800000u);
}

// sqrt(x^2 + y^2) without overflow or underflow of the squares (Rust f32::hypot).
float asg_hypot(float x, float y) {
    float ax = abs(x);
    float ay = abs(y);
    float m = max(ax, ay);
    if (m == 0.0) {
        return 0.0;
    }
    float s = min(ax, ay) / m;
    return m * sqrt(1.0 + s * s);
}

// ln(1 + x) for x > -1, accurate for small |x| (Rust f32::ln_1p). Below |x| = 0.25 the series
// 2 atanh(t) = 2 (t + t^3/3 + ... + t^9/9) with t = x / (2 + x) (|t| <= 1/7, truncation < 1e-9
// relative), so no log() of a number near 1 is taken: Vulkan allows log an absolute 2^-21 error
// on [0.5, 2], i.e. no relative accuracy at all for ln(1 + 1e-6). Above, log(1 + x) (relative
// error a few ulp there).
float asg_log1p(float x) {
    if (abs(x) < 0.25) {
        float t = x / (2.0 + x);
        float t2 = t * t;
        return 2.0 * t
            * (1.0 + t2 * (1.0 / 3.0 + t2 * (1.0 / 5.0 + t2 * (1.0 / 7.0 + t2 * (1.0 / 9.0)))));
    }
    return log(1.0 + x);
}

// The right-handed frame around the unit axis z with the branch-free tangents of Duff et al. 2017.
// Rust twin: math::frame::Frame::from_unit_axis. Returns the frame as the columns x, y, z.
mat3 asg_frame_from_unit_axis(vec3 z) {
    float sgn = asg_copysign_one(z.z);
    float a = -1.0 / (sgn + z.z);
    float b = z.x * z.y * a;
    vec3 x = vec3(1.0 + sgn * z.x * z.x * a, sgn * b, -sgn * z.x);
    vec3 y = vec3(b, sgn + z.y * z.y * a, -z.y);
    return mat3(x, y, z);
}

// The zero lobe around the unit axis z (Rust twin: math::lobe::Asg::zero with
// Frame::from_unit_axis).
Asg asg_zero(vec3 z) {
    mat3 f = asg_frame_from_unit_axis(z);
    return Asg(f[0], f[1], f[2], 0.0, 0.0, asg_neg_inf());
}

// An operator's result with bandwidths clamped at 0 (Rust twin: math::lobe::Asg::from_parts; a NaN
// log c cannot be detected reliably here: the host's unpacking rejects it).
Asg asg_from_parts(vec3 x, vec3 y, vec3 z, float lambda, float mu, float log_c) {
    return Asg(x, y, z, max(lambda, 0.0), max(mu, 0.0), log_c);
}

#include "integral.glsl"
#include "product.glsl"
#include "inner.glsl"

#endif

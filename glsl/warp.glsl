// Device twins of src/math/warp.rs: asg_warp, asg_warp_jacobian (+ asg_warp_isotropic, the
// isotropic-only fast path) and their constants (GLSL asg_<name> / ASG_<NAME> is the Rust
// math::warp::<name>; names: see asg_library.glsl). Pure functions, no buffers or declarations:
// included by shading.glsl (the shading) and warp.comp (the bulk warp), includable by a host.
// f32 numerics follow docs/math.md section 8.
#ifndef ASG_WARP_GLSL
#define ASG_WARP_GLSL

#include "asg.glsl"

// Rust twins: math::warp::GRAZING_EPSILON, NORMAL_VIEW_EPSILON.
const float ASG_GRAZING_EPSILON = 1e-4;
const float ASG_NORMAL_VIEW_EPSILON = 1e-6;

// Rust twin: math::warp::WarpMethod (Full, NoCross).
const uint ASG_WARP_FULL = 0u;
const uint ASG_WARP_NO_CROSS = 1u;

// What asg_warp and asg_warp_isotropic share (docs/math.md §6.2): the warped lobe's axis
// zi = normalize(2 (o.z_h) z_h - o) and (x', d): its first tangent x' = normalize(z_h x o)
// projected into z_i's plane (x_h at normal view, |z_h x o| < ASG_NORMAL_VIEW_EPSILON) and
// d = max(o.z_h, ASG_GRAZING_EPSILON) > 0; (0, 0, 0, 0) for a back-facing (o.z_h <= 0) or zero
// lobe, whose warp is the zero lobe around z_i. Rust: the first lines of math::warp::warp.
vec4 asg_warp_axes(Asg ndf, vec3 o, out vec3 zi) {
    vec3 zh = ndf.z;
    float oz = dot(o, zh);
    zi = normalize(zh * (2.0 * oz) - o);
    if (oz <= 0.0 || asg_is_zero(ndf)) {
        return vec4(0.0);
    }
    vec3 c = cross(zh, o);
    vec3 xp = length(c) < ASG_NORMAL_VIEW_EPSILON ? ndf.x : c;
    return vec4(normalize(xp - zi * dot(xp, zi)), max(oz, ASG_GRAZING_EPSILON));
}

// The NDF lobe warped from half-vector space to incident-light space for the unit view o: paper
// Eq. 25 with supplemental Eq. 9 (A), Eq. 10 (B, 0 for WARP_NO_CROSS) and Eq. 11 (C)
// (docs/math.md §6.2): z_i = 2 (o.z_h) z_h - o, x' = normalize(z_h x o) (x_h at normal view),
// y'_i = z_i x x', a = x_h.x', b = y^_h.x' with the right-handed y^_h = z_h x x_h,
// d = max(o.z_h, GRAZING_EPSILON); the new lobe is the eigen-decomposition of [[A, B], [B, C]]
// (sym2_eigen, product.glsl). Amplitude unchanged, no Jacobian. Back-facing (o.z_h <= 0) or zero
// lobe: the zero lobe. Rust twin: math::warp::warp.
Asg asg_warp(Asg ndf, vec3 o, uint method) {
    vec3 zi;
    vec4 xp_d = asg_warp_axes(ndf, o, zi);
    if (xp_d.w == 0.0) {
        return asg_zero(zi);
    }
    vec3 xp = xp_d.xyz;
    float d = xp_d.w;
    vec3 xh = ndf.x;
    vec3 yh = cross(ndf.z, xh);
    vec3 yp = cross(zi, xp);
    float a = dot(xh, xp);
    float b = dot(yh, xp);
    float l = ndf.lambda;
    float m = ndf.mu;
    float big_a = (l * a * a + m * b * b) / (4.0 * d * d);
    float big_b = method == ASG_WARP_FULL ? (m - l) * a * b / (4.0 * d) : 0.0;
    float big_c = (m * a * a + l * b * b) / 4.0;
    vec4 e = asg_sym2_eigen(big_a, big_b, big_c);
    vec3 xi = xp * e.z + yp * e.w;
    vec3 yi = cross(zi, xi);
    return asg_from_parts(xi, yi, zi, e.x, e.y, ndf.log_c);
}

// warp for an isotropic lobe (lambda = mu, the isotropic-only kernel): with a^2 + b^2 = 1
// (x' is a unit vector in the plane of x_h, y_h up to rounding) Eq. 9-11 reduce to
// A = lambda / (4 d^2), B = 0, C = lambda / 4, already diagonal in [x', y'_i]: no projection onto
// the NDF frame and no eigen-solve (the BakingLab / VSGL isotropic warp, docs/math.md §6.2).
// The same lobe as warp() to f32 rounding (where rounding gives A < C, warp() returns the
// axis-swapped form of the same function). Rust twin: math::warp::warp with lambda = mu.
Asg asg_warp_isotropic(Asg ndf, vec3 o) {
    vec3 zi;
    vec4 xp_d = asg_warp_axes(ndf, o, zi);
    if (xp_d.w == 0.0) {
        return asg_zero(zi);
    }
    return asg_from_parts(xp_d.xyz, cross(zi, xp_d.xyz), zi, ndf.lambda / (4.0 * xp_d.w * xp_d.w),
                          ndf.lambda / 4.0, ndf.log_c);
}

// dh/di = 1/(4 (o.h)) frozen at h = z_h: 1/(4 max(o.z_h, GRAZING_EPSILON)), 0 for o.z_h <= 0
// (docs/math.md §6.2). Rust twin: math::warp::warp_jacobian.
float asg_warp_jacobian(Asg ndf, vec3 o) {
    float oz = dot(o, ndf.z);
    if (oz <= 0.0) {
        return 0.0;
    }
    return 1.0 / (4.0 * max(oz, ASG_GRAZING_EPSILON));
}

#endif

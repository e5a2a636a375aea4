// Device twins of the shading application, function by function: GLSL asg_<name> is the Rust
// <name> of (names: see asg_library.glsl)
//   src/math/warp.rs    warp, warp_jacobian (+ warp_isotropic): in warp.glsl, included here
//   src/math/brdf.rs    fresnel_schlick, smith_g1, specular_brdf
//   src/math/ndf.rs     ashikhmin_shirley_ndf, beckmann_ndf, ggx_ndf (the true D, for lights)
//   src/math/inner.rs   inner_sg_sg, inner_sg_sg_terms (+ inner_asg_rgb_sg / inner_sg_rgb_sg:
//                       three channels at once)
//   src/render/trace.rs tangent_frame (camera_ray, intersect: trace.glsl)
//   src/render/shade.rs shade_asg; src/render/mod.rs background
//   src/render/cubature.rs (asg_cubature_*); src/render/fast.rs (asg_fast_*: in fast.glsl,
//                       included here)
// f32 numerics follow docs/math.md section 8. Included by gbuffer.glsl (asg_library.glsl, the
// entry point) and by the cubature's parity kernel (shade_point.comp).
//
// asg_background and asg_shade_asg read the tables asg_materials[], asg_sgs[], asg_lights[] (the
// structs of shading_layout.glsl) and the specialization constants of ASG_SHADING_CONSTANTS,
// which the includer declares first: asg_library.glsl does both.
#ifndef ASG_SHADING_GLSL
#define ASG_SHADING_GLSL

#include "asg.glsl"
#include "warp.glsl"

#include "shading_layout.glsl"

// ---------------------------------------------------------------------------------------------
// Pure functions.

const float ASG_SHADE_PI = 3.14159265358979;

// Schlick: F = F0 + (1 - F0)(1 - cos)^5 with cos clamped to [0, 1]. Rust twin:
// math::brdf::fresnel_schlick.
float asg_fresnel_schlick(float f0, float cos_theta) {
    float t = 1.0 - clamp(cos_theta, 0.0, 1.0);
    float t2 = t * t;
    return f0 + (1.0 - f0) * (t2 * t2 * t);
}

// v in the local coordinates (v.t, v.b, v.n) of the frame (columns t, b, n).
vec3 asg_to_local(mat3 frame, vec3 v) {
    return vec3(dot(v, frame[0]), dot(v, frame[1]), dot(v, frame[2]));
}

// Smith masking G1(v) = 1/(1 + Lambda(v)), a = (v.n)/sqrt(ax^2 (v.t)^2 + ay^2 (v.b)^2):
// GGX Lambda = (sqrt(1 + 1/a^2) - 1)/2 exactly, evaluated as G1 = 2a/(a + sqrt(a^2 + 1)) (the
// same value without 1/a^2 overflowing at grazing v); Beckmann Walter et al. 2007's rational
// Lambda = (1 - 1.259a + 0.396a^2)/(3.535a + 2.181a^2) for a < 1.6, else 0; Ashikhmin-Shirley 1.
// 0 for v.n <= 0. Rust twin: math::brdf::smith_g1.
float asg_smith_g1(uint model, vec2 alpha, mat3 frame, vec3 v) {
    vec3 l = asg_to_local(frame, v);
    if (l.z <= 0.0) {
        return 0.0;
    }
    if (model == ASG_NDF_ASHIKHMIN_SHIRLEY) {
        return 1.0;
    }
    float px = alpha.x * l.x;
    float py = alpha.y * l.y;
    float proj = sqrt(px * px + py * py);
    if (proj == 0.0) {
        return 1.0;
    }
    float a = l.z / proj;
    if (model == ASG_NDF_GGX) {
        return 2.0 * a / (a + sqrt(a * a + 1.0));
    }
    float lambda = a < 1.6 ? (1.0 - 1.259 * a + 0.396 * a * a) / (3.535 * a + 2.181 * a * a) : 0.0;
    return 1.0 / (1.0 + lambda);
}

// h in local coordinates, normalised; z <= 0 (below the surface or zero h) flags "D = 0".
vec3 asg_local_upper(vec3 h, mat3 frame) {
    vec3 l = asg_to_local(frame, h);
    float len2 = dot(l, l);
    if (!(len2 > 0.0)) {
        return vec3(0.0);
    }
    return l * inversesqrt(len2);
}

// The true Ashikhmin-Shirley NDF (docs/math.md §6.1):
// sqrt((nu+1)(nv+1))/(2 pi) (h.n)^((nu (h.t)^2 + nv (h.b)^2)/(1 - (h.n)^2)), in the stable form
// exp(log c + k ln z), k = (nu x^2 + nv y^2)/s, s = x^2 + y^2 (never 1 - z^2),
// ln z = log1p(-s)/2 for s <= 1/2. Rust twin: math::ndf::ashikhmin_shirley_ndf.
float asg_ashikhmin_shirley_ndf(vec3 h, mat3 frame, float nu, float nv) {
    vec3 l = asg_local_upper(h, frame);
    if (l.z <= 0.0) {
        return 0.0;
    }
    float log_c = 0.5 * (asg_log1p(nu) + asg_log1p(nv)) - log(2.0 * ASG_SHADE_PI);
    float x2 = l.x * l.x;
    float y2 = l.y * l.y;
    float s = x2 + y2;
    if (s == 0.0) {
        return exp(log_c);
    }
    float k = nu * (x2 / s) + nv * (y2 / s);
    float ln_z = s <= 0.5 ? 0.5 * asg_log1p(-s) : log(l.z);
    return exp(max(log_c + k * ln_z, ASG_EXP_FLOOR));
}

// (h.t / ax, h.b / ay, h.n) of h normalised in the frame: the roughness-scaled slopes both
// microfacet NDFs are built from; z <= 0 (below the surface or zero h) flags "D = 0". Rust: the
// first lines of math::ndf::beckmann_ndf and ggx_ndf (local_upper, then l.x / ax, l.y / ay).
vec3 asg_microfacet_slopes(vec3 h, mat3 frame, float ax, float ay) {
    vec3 l = asg_local_upper(h, frame);
    return vec3(l.x / ax, l.y / ay, l.z);
}

// The true anisotropic Beckmann NDF exp(-((h.t/ax)^2 + (h.b/ay)^2)/(h.n)^2)/(pi ax ay (h.n)^4),
// as one exp of the summed logarithms. Rust twin: math::ndf::beckmann_ndf.
float asg_beckmann_ndf(vec3 h, mat3 frame, float ax, float ay) {
    vec3 s = asg_microfacet_slopes(h, frame, ax, ay);
    if (s.z <= 0.0) {
        return 0.0;
    }
    float e = -dot(s.xy, s.xy) / (s.z * s.z);
    float log_c = -(log(ASG_SHADE_PI) + log(ax) + log(ay));
    return exp(max(log_c + e - 4.0 * log(s.z), ASG_EXP_FLOOR));
}

// The true anisotropic GGX NDF 1/(pi ax ay ((h.t/ax)^2 + (h.b/ay)^2 + (h.n)^2)^2), as c / q / q.
// Rust twin: math::ndf::ggx_ndf.
float asg_ggx_ndf(vec3 h, mat3 frame, float ax, float ay) {
    vec3 s = asg_microfacet_slopes(h, frame, ax, ay);
    if (s.z <= 0.0) {
        return 0.0;
    }
    float q = dot(s, s);
    return 1.0 / (ASG_SHADE_PI * ax * ay) / q / q;
}

// The specular BRDF without Fresnel, h = normalize(i + o): Beckmann/GGX D G/(4 (n.i)(n.o)) with
// G = G1(i) G1(o) when shadowing (else 1), Ashikhmin-Shirley D/(4 (h.i) max(n.i, n.o)). Returns
// (value, o.h); (0, 0) below either horizon. Rust twin: math::brdf::specular_brdf.
vec2 asg_specular_brdf(uint model, vec2 params, mat3 frame, vec3 i, vec3 o, bool shadowing) {
    vec3 n = frame[2];
    float ni = dot(n, i);
    float no = dot(n, o);
    if (ni <= 0.0 || no <= 0.0) {
        return vec2(0.0);
    }
    vec3 h = normalize(i + o);
    float oh = dot(o, h);
    if (model == ASG_NDF_ASHIKHMIN_SHIRLEY) {
        float d = asg_ashikhmin_shirley_ndf(h, frame, params.x, params.y);
        return vec2(d / (4.0 * oh * max(ni, no)), oh);
    }
    float d = model == ASG_NDF_GGX ? asg_ggx_ndf(h, frame, params.x, params.y)
                               : asg_beckmann_ndf(h, frame, params.x, params.y);
    float g = shadowing
        ? asg_smith_g1(model, params, frame, i) * asg_smith_g1(model, params, frame, o)
        : 1.0;
    return vec2(d * g / (4.0 * ni * no), oh);
}

// Three SGs sharing axis p and bandwidth nu (an RGB lobe), log amplitudes per channel.
struct AsgRgbSg {
    vec3 p;
    float nu;
    vec3 log_c;
};

AsgRgbSg asg_rgb_sg_unpack(AsgRgbSgPacked s) {
    return AsgRgbSg(s.p_nu.xyz, s.p_nu.w, s.log_c.xyz);
}

// <G, H_k> for the three channels k of an RGB SG: inner_asg_sg (inner.glsl: the convolution of
// docs/math.md §4 evaluated at the SG's axis, docs/math.md §5) with the channel-independent part
// (log scale, convolved bandwidths, projections of p) computed once. Where inner_asg_sg is NaN
// (the Rust twin errs and shade_asg takes 0) the value is 0. Rust twin: math::inner::inner_asg_sg
// per channel.
vec3 asg_inner_asg_rgb_sg(Asg g, AsgRgbSg h) {
    float ln = g.lambda + h.nu;
    float mn = g.mu + h.nu;
    float pz = dot(h.p, g.z);
    if (!(ln > 0.0 && mn > 0.0) || pz <= 0.0) {
        return vec3(0.0);
    }
    float log_scale = 1.1447298858494002 - 0.5 * (log(ln) + log(mn));
    float lh = max(g.lambda * h.nu / ln, 0.0);
    float mh = max(g.mu * h.nu / mn, 0.0);
    float lx = dot(h.p, g.x);
    float ly = dot(h.p, g.y);
    float quad = lh * lx * lx + mh * ly * ly;
    vec3 e = (vec3(g.log_c) + h.log_c + log_scale) - quad;
    vec3 v = exp(max(e, vec3(ASG_EXP_FLOOR))) * pz;
    return mix(v, vec3(0.0), greaterThan(v, vec3(ASG_F32_MAX)));
}

// The amplitude-independent part of the exact SG inner product (docs/math.md §5, 8.9): with
// s_k = 2 nu_k and r = |s1 p1 + s2 p2|, returns (4 pi (1 - e^(-2r))/(2r), r - s1 - s2), the
// exponent in the stable form -2 s1 s2 (1 - p1.p2)/(r + s1 + s2), 1 - p1.p2 = |p1 - p2|^2/2.
// Rust twin: math::inner::inner_sg_sg_terms.
vec2 asg_inner_sg_sg_terms(vec3 pa, float nua, vec3 pb, float nub) {
    float s1 = 2.0 * nua;
    float s2 = 2.0 * nub;
    vec3 dp = pa - pb;
    float one_minus_dot = 0.5 * dot(dp, dp);
    float r = length(pa * s1 + pb * s2);
    float den = r + s1 + s2;
    float exponent = den > 0.0 ? -2.0 * s1 * s2 * one_minus_dot / den : 0.0;
    return vec2(4.0 * ASG_SHADE_PI * asg_one_minus_exp_over(2.0 * r), exponent);
}

// The exact SG inner product 2 pi c1 c2 e^(r - s1 - s2) (1 - e^(-2r))/r.
// Rust twin: math::inner::inner_sg_sg.
float asg_inner_sg_sg(AsgSg a, AsgSg b) {
    vec2 t = asg_inner_sg_sg_terms(a.p, a.nu, b.p, b.nu);
    return t.x * exp(max(a.log_c + b.log_c + t.y, ASG_EXP_FLOOR));
}

// inner_sg_sg of the three channels of an RGB SG with one SG b (the terms computed once).
// Rust twin: inner_sg_sg per channel.
vec3 asg_inner_sg_rgb_sg(AsgRgbSg a, AsgSg b) {
    vec2 t = asg_inner_sg_sg_terms(a.p, a.nu, b.p, b.nu);
    return t.x * exp(max((a.log_c + b.log_c) + t.y, vec3(ASG_EXP_FLOOR)));
}

// The clamped cosine as an SG (nu, c) = (1.0665, 1.17). Rust twin: math::brdf::COSINE_SG.
const float ASG_COSINE_SG_NU = 1.0665;
const float ASG_COSINE_SG_C = 1.17;

// The frame [t, b, n] (columns) with t the projection of `tangent` into the plane of n, any
// tangent (frame_from_unit_axis) where it vanishes. Rust twin: render::trace::tangent_frame.
mat3 asg_tangent_frame(vec3 n, vec3 tangent) {
    vec3 t = tangent - n * dot(tangent, n);
    if (length(t) < 1e-9) {
        return asg_frame_from_unit_axis(n);
    }
    t = normalize(t);
    return mat3(t, cross(n, t), n);
}

// What a ray hit (render::trace::Hit); found = false for a miss.
struct AsgHit {
    bool found;
    float t;
    vec3 point;
    mat3 frame;
    uint material;
};

// The SG mixture's radiance in direction dir: sum_k c_k exp(-nu |dir - p|^2).
// Rust twin: render::background.
vec3 asg_background(vec3 dir) {
    vec3 out_rgb = vec3(0.0);
    for (uint k = 0u; k < ASG_SG_COUNT; ++k) {
        AsgRgbSg s = asg_rgb_sg_unpack(asg_sgs[k]);
        vec3 d = dir - s.p;
        out_rgb += exp(max(s.log_c - s.nu * dot(d, d), vec3(ASG_EXP_FLOOR)));
    }
    return out_rgb;
}

// max_h D(h) of the model. Rust twin: render::method::ndf_max.
float asg_ndf_max(uint model, vec2 params) {
    if (model == ASG_NDF_ASHIKHMIN_SHIRLEY) {
        return sqrt((params.x + 1.0) * (params.y + 1.0)) / (2.0 * ASG_SHADE_PI);
    }
    float a = max(params.x, params.y);
    float base = 1.0 / (ASG_SHADE_PI * params.x * params.y);
    if (model == ASG_NDF_GGX) {
        float m = max(a, 1.0);
        return base * m * m * m * m;
    }
    float a2 = a * a;
    return base * max(4.0 * a2 * a2 * exp(-(2.0 * a2 - 1.0) / a2), 1.0);
}

// A bound of one SG lobe's contribution summed over the channels (o_z = n.o > 0, p_z local):
// sum_k c_k (k_s min(M U, S A) + k_d/pi U). For Ashikhmin-Shirley the albedo bound A = 1/(n.o):
// with n.h >= (n.i + n.o)/2 the factor (n.i)/max(n.i, n.o) <= (n.h)/(n.o) per unit of D dh.
// Rust twin: render::method::lobe_bound.
float asg_lobe_bound(uint model, vec2 params, bool shadowing, vec3 ks, vec3 kd, float o_z,
                 float p_z, float nu, vec3 c) {
    float d = asg_ndf_max(model, params);
    float big_m;
    float albedo;
    if (model == ASG_NDF_ASHIKHMIN_SHIRLEY) {
        big_m = d / (2.0 * o_z);
        albedo = 1.0 / o_z;
    } else {
        big_m = d / (4.0 * o_z);
        float a = max(params.x, params.y);
        vec3 o = vec3(sqrt(max(1.0 - o_z * o_z, 0.0)), 0.0, o_z);
        float g1 = max(asg_smith_g1(model, vec2(a), mat3(1.0), o), 1e-6);
        albedo = shadowing ? 1.05 : 1.05 / g1;
    }
    float cos_delta = p_z >= 0.0 ? 1.0 : sqrt(max(1.0 - p_z * p_z, 0.0));
    float peak = exp(max(2.0 * nu * (cos_delta - 1.0), ASG_EXP_FLOOR));
    float u = min(4.0 * ASG_SHADE_PI * asg_one_minus_exp_over(4.0 * nu), 2.0 * ASG_SHADE_PI * peak);
    float spec = min(big_m * u, peak * albedo);
    return dot(c, ks * spec + kd / ASG_SHADE_PI * u);
}

// The point and the unit SG light exp(2 nu (v.p - 1)) a per-light method integrates, in the local
// frame (Rust: render::integrand::Point plus the light's p and nu).
struct AsgLightPoint {
    uint model;
    vec2 params;
    bool shadowing;
    vec3 o;
    vec3 p;
    float nu;
};

// Outgoing radiance towards o (unit, towards the eye) by the method ASG_METHOD (docs/math.md
// §6.3; the methods: render::method::ShadingMethod). ASG_METHOD_PAPER: specular
// sum_j [F(o.z_h) G(z_i, o) / (4 n.o)] sum_k <W_j, SG_k> (Ashikhmin-Shirley: its own
// (n.i)/(4 (o.z_h) max(n.i, n.o)) frozen at the lobe centre), diffuse (k_d/pi) sum_k <SG_k, cos>.
// Every other method light by light: per SG lobe k, c_k (k_s (F0 a + (1 - F0) b) + k_d/pi d) with
// (a, b, d) = asg_light_terms, lobes culled by ASG_PIXEL_CULL. All: directional lights with the
// true BRDF. A feature whose specialization constant is off is compiled out. Rust twin:
// render::method::Shading::shade.
vec3 asg_light_terms(AsgLightPoint c, bool diffuse);

vec3 asg_shade_asg(AsgHit hit, vec3 o) {
    mat3 f = hit.frame;
    vec3 n = f[2];
    float no = dot(n, o);
    vec3 out_rgb = vec3(0.0);
    if (no <= 0.0) {
        return out_rgb;
    }
    AsgMaterialPacked m = asg_materials[hit.material];
    uint model = m.info.x;
    bool is_as = ASG_HAS_AS && (!ASG_HAS_MICROFACET || model == ASG_NDF_ASHIKHMIN_SHIRLEY);
    bool fresnel = ASG_FRESNEL && (m.info.y & ASG_MATERIAL_FRESNEL) != 0u;
    bool shadowing = ASG_SHADOWING && !is_as && (m.info.y & ASG_MATERIAL_SHADOWING) != 0u;
    uint lobes = min(m.info.z, uint(ASG_LOBE_COUNT_MAX));
    bool per_light = ASG_METHOD != ASG_METHOD_PAPER;
    if (per_light) {
        vec3 lo = asg_to_local(f, o);
        uint cm = is_as ? ASG_NDF_ASHIKHMIN_SHIRLEY : model;
        bool diffuse = ASG_DIFFUSE && any(greaterThan(m.diffuse.rgb, vec3(0.0)));
        vec3 kd = diffuse ? m.diffuse.rgb : vec3(0.0);
        float total = 0.0;
        for (uint k = 0u; k < ASG_SG_COUNT; ++k) {
            AsgRgbSg s = asg_rgb_sg_unpack(asg_sgs[k]);
            vec3 pl = asg_to_local(f, s.p);
            vec3 c = exp(max(s.log_c, vec3(ASG_EXP_FLOOR)));
            if (ASG_PIXEL_CULL > 0.0
                && asg_lobe_bound(cm, m.params.xy, shadowing, m.specular.rgb, kd, lo.z, pl.z, s.nu,
                                  c) <= ASG_PIXEL_CULL * total) {
                continue;
            }
            AsgLightPoint point = AsgLightPoint(cm, m.params.xy, shadowing, lo, pl, s.nu);
            vec3 t = asg_light_terms(point, diffuse);
            vec3 spec = fresnel ? m.fresnel.rgb * t.x + (1.0 - m.fresnel.rgb) * t.y
                                : vec3(t.x);
            vec3 v = c * (m.specular.rgb * spec + kd / ASG_SHADE_PI * t.z);
            out_rgb += v;
            total += v.x + v.y + v.z;
        }
    }
    for (uint j = 0u; j < (per_light ? 0u : ASG_LOBE_COUNT); ++j) {
        if (j >= lobes) {
            break;
        }
        vec4 p = m.lobes[j];
        Asg lobe = Asg(f[0], f[1], n, p.x, p.y, p.z);
        Asg w = ASG_ANISOTROPIC
            ? asg_warp(lobe, o, ASG_WARP_CROSS ? ASG_WARP_FULL : ASG_WARP_NO_CROSS)
            : asg_warp_isotropic(lobe, o);
        if (asg_is_zero(w)) {
            continue;
        }
        float ni = dot(n, w.z);
        if (ni <= 0.0) {
            continue;
        }
        float oh = dot(o, n);
        float frozen;
        if (is_as) {
            frozen = ni / (4.0 * oh * max(ni, no));
        } else {
            float g = shadowing ? asg_smith_g1(model, m.params.xy, f, w.z)
                                      * asg_smith_g1(model, m.params.xy, f, o)
                                : 1.0;
            frozen = g / (4.0 * no);
        }
        vec3 fr = vec3(1.0);
        if (fresnel) {
            fr = vec3(asg_fresnel_schlick(m.fresnel.x, oh), asg_fresnel_schlick(m.fresnel.y, oh),
                      asg_fresnel_schlick(m.fresnel.z, oh));
        }
        vec3 acc = vec3(0.0);
        for (uint k = 0u; k < ASG_SG_COUNT; ++k) {
            acc += asg_inner_asg_rgb_sg(w, asg_rgb_sg_unpack(asg_sgs[k]));
        }
        out_rgb += m.specular.rgb * fr * frozen * acc;
    }
    if (ASG_METHOD == ASG_METHOD_PAPER && ASG_DIFFUSE
        && any(greaterThan(m.diffuse.rgb, vec3(0.0)))) {
        AsgSg cosine = AsgSg(n, ASG_COSINE_SG_NU, log(ASG_COSINE_SG_C));
        vec3 acc = vec3(0.0);
        for (uint k = 0u; k < ASG_SG_COUNT; ++k) {
            acc += asg_inner_sg_rgb_sg(asg_rgb_sg_unpack(asg_sgs[k]), cosine);
        }
        out_rgb += m.diffuse.rgb / ASG_SHADE_PI * acc;
    }
    for (uint k = 0u; k < ASG_LIGHT_COUNT; ++k) {
        vec3 l = asg_lights[k].direction.xyz;
        float nl = dot(n, l);
        if (nl <= 0.0) {
            continue;
        }
        vec2 s = asg_specular_brdf(is_as ? ASG_NDF_ASHIKHMIN_SHIRLEY : model, m.params.xy, f, l, o,
                               shadowing);
        vec3 fr = vec3(1.0);
        if (fresnel) {
            fr = vec3(asg_fresnel_schlick(m.fresnel.x, s.y), asg_fresnel_schlick(m.fresnel.y, s.y),
                      asg_fresnel_schlick(m.fresnel.z, s.y));
        }
        vec3 brdf = m.specular.rgb * fr * s.x;
        if (ASG_DIFFUSE) {
            brdf += m.diffuse.rgb / ASG_SHADE_PI;
        }
        out_rgb += brdf * nl * asg_lights[k].radiance.rgb;
    }
    return out_rgb;
}

// ---------------------------------------------------------------------------------------------
// The per-light half-vector cubature (src/render/cubature.rs), in the local frame [t, b, n] =
// identity: o and the light axis p local, the SG exp(2 nu (v.p - 1)) of unit amplitude.


// The integrand J = L(i) f_s(i, o) (n.i) 4 (o.h) / (1 + x^2 + y^2)^(3/2) at the half-vector slope
// (x, y), and o.h. Rust twin: render::cubature::eval (with point::specular_integrand).
vec2 asg_cubature_eval(AsgLightPoint c, float x, float y) {
    float q = 1.0 + x * x + y * y;
    vec3 h = vec3(x, y, 1.0) / sqrt(q);
    float oh = dot(c.o, h);
    if (oh <= 0.0) {
        return vec2(0.0);
    }
    vec3 i = h * (2.0 * oh) - c.o;
    if (i.z <= 0.0) {
        return vec2(0.0, oh);
    }
    vec2 f = asg_specular_brdf(c.model, c.params, mat3(1.0), i, c.o, c.shadowing);
    if (f.x == 0.0) {
        return vec2(0.0, oh);
    }
    vec3 d = i - c.p;
    float v = f.x * i.z * exp(max(-c.nu * dot(d, d), ASG_EXP_FLOOR));
    return vec2(v * 4.0 * oh / (q * sqrt(q)), oh);
}

// -ln of the guide: J without Ashikhmin-Shirley's min(1, n.i/n.o). Rust twin: cubature::guide.
float asg_cubature_guide(AsgLightPoint c, float x, float y) {
    vec2 e = asg_cubature_eval(c, x, y);
    if (!(e.x > 0.0)) {
        return 1.0 / 0.0;
    }
    float g = -log(e.x);
    if (c.model == ASG_NDF_ASHIKHMIN_SHIRLEY) {
        float ni = max(2.0 * e.y / sqrt(1.0 + x * x + y * y) - c.o.z, 1e-30);
        if (ni < c.o.z) {
            g -= log(c.o.z / ni);
        }
    }
    return g;
}

// Radial Gauss-Legendre nodes (positive half) and weights for 6 and 8 points.
const float ASG_CUB_GL6_X[3] = float[3](0.2386191860831969, 0.6612093864662645, 0.9324695142031521);
const float ASG_CUB_GL6_W[3] = float[3](0.4679139345726910, 0.3607615730481386, 0.1713244923791704);
const float ASG_CUB_GL8_X[4] = float[4](0.1834346424956498, 0.5255324099163290, 0.7966664774136267,
    0.9602898564975363);
const float ASG_CUB_GL8_W[4] = float[4](0.3626837833783620, 0.3137066458778873, 0.2223810344533745,
    0.1012285362903763);

// The slope (xy) of the half vector toward the direction where the light times the cosine peaks:
// in the light's azimuth at elevation e* = (e_p + sqrt(e_p^2 + 2/nu))/2 (e_p the axis's
// elevation); false for a light whose axis is above the horizon (the axis is a start of its own),
// one at the zenith, or a half vector below the horizon.
// Rust twin: render::cubature::horizon_start.
bool asg_cubature_horizon_start(vec3 o, vec3 p, float nu, out vec3 slope) {
    slope = vec3(0.0);
    float horizontal = length(p.xy);
    if (horizontal < 1e-9) {
        return false;
    }
    float ep = asin(clamp(p.z, -1.0, 1.0));
    if (ep > 0.0) {
        return false;
    }
    float e = clamp(0.5 * (ep + sqrt(ep * ep + 2.0 / nu)), 1e-4, 1.5707963267948966);
    vec3 h = o + vec3(cos(e) * p.xy / horizontal, sin(e));
    if (h.z <= 1e-6) {
        return false;
    }
    slope = vec3(h.xy / h.z, 0.0);
    return true;
}

// (a, b) of point::LightTerms by the cubature (default rule: 6 radial nodes x 10 rays, 4 Newton
// steps; 8 x 20 where the horizon passes within 4 whitened widths of the peak).
// Rust twin: render::cubature::specular with Rule::default().
vec2 asg_cubature_specular(AsgLightPoint c) {
    float fx = asg_cubature_guide(c, 0.0, 0.0);
    float x = 0.0;
    float y = 0.0;
    vec3 hl = c.o + c.p;
    if (hl.z > 1e-6) {
        float v = asg_cubature_guide(c, hl.x / hl.z, hl.y / hl.z);
        if (v < fx) {
            fx = v;
            x = hl.x / hl.z;
            y = hl.y / hl.z;
        }
    }
    vec3 hs;
    if (asg_cubature_horizon_start(c.o, c.p, c.nu, hs)) {
        float v = asg_cubature_guide(c, hs.x, hs.y);
        if (v < fx) {
            fx = v;
            x = hs.x;
            y = hs.y;
        }
    }
    if (!(fx <= ASG_F32_MAX)) {
        return vec2(0.0);
    }
    float alpha = c.model == ASG_NDF_ASHIKHMIN_SHIRLEY
        ? sqrt(2.0 / (max(c.params.x, c.params.y) + 2.0)) : min(c.params.x, c.params.y);
    float width = max(min(0.5 * alpha, 0.5 / sqrt(2.0 * c.nu) * max(c.o.z, 0.05)), 1e-6);
    vec3 hess = vec3(1.0 / (width * width), 0.0, 1.0 / (width * width));
    vec2 oc = c.o.xy / c.o.z;
    float r0 = 1.0 / c.o.z;
    const int NEWTON = 4;
    for (int step = 0; step <= NEWTON; ++step) {
        float room = r0 - length(vec2(x, y) - oc);
        float d = max(min(0.25 * width, 0.3 * room), 1e-9);
        float px = asg_cubature_guide(c, x + d, y);
        float mx = asg_cubature_guide(c, x - d, y);
        float py = asg_cubature_guide(c, x, y + d);
        float my = asg_cubature_guide(c, x, y - d);
        float pp = asg_cubature_guide(c, x + d, y + d);
        float pm = asg_cubature_guide(c, x + d, y - d);
        float mp = asg_cubature_guide(c, x - d, y + d);
        float mm = asg_cubature_guide(c, x - d, y - d);
        vec2 g = vec2(px - mx, py - my) / (2.0 * d);
        vec3 h = vec3((px - 2.0 * fx + mx) / (d * d), (pp - pm - mp + mm) / (4.0 * d * d),
            (py - 2.0 * fx + my) / (d * d));
        if (any(isinf(g)) || any(isnan(g)) || any(isinf(h)) || any(isnan(h))) {
            break;
        }
        float det = h.x * h.z - h.y * h.y;
        bool pd = h.x > 0.0 && det > 0.0;
        if (pd) {
            hess = h;
            float lmax = 0.5 * (h.x + h.z) + sqrt(0.25 * (h.x - h.z) * (h.x - h.z) + h.y * h.y);
            width = 1.0 / sqrt(lmax);
        }
        if (step == NEWTON) {
            break;
        }
        vec2 s = pd ? vec2(-(h.z * g.x - h.y * g.y), -(h.x * g.y - h.y * g.x)) / det
                    : -g / max(length(g), 1e-30) * width;
        float len = length(s);
        float cap = 0.5 * room;
        if (len > cap) {
            s *= cap / len;
        }
        bool moved = false;
        for (int k = 0; k < 8; ++k) {
            float v = asg_cubature_guide(c, x + s.x, y + s.y);
            if (v < fx) {
                x += s.x;
                y += s.y;
                fx = v;
                moved = true;
                break;
            }
            s *= 0.5;
        }
        if (!moved) {
            break;
        }
    }
    // The polar Student-t(2) rule around (x, y) in Hessian-whitened coordinates.
    vec4 e = asg_sym2_eigen(hess.x, hess.y, hess.z);
    float floor_e = 1e-6 * max(abs(e.x), 1e-12);
    float e1 = max(abs(e.x), floor_e);
    float e2 = max(abs(e.y), floor_e);
    vec2 a1 = vec2(e.z, e.w) / sqrt(e1);
    vec2 a2 = vec2(-e.w, e.z) / sqrt(e2);
    float jac = 1.0 / sqrt(e1 * e2);
    vec2 q = vec2(x, y) - oc;
    float cc = dot(q, q) - r0 * r0;
    float near = 1.0 / 0.0;
    for (int k = 0; k < 32; ++k) {
        float phi = float(k) * 0.19634954084936207;
        vec2 dir = a1 * cos(phi) + a2 * sin(phi);
        float aa = dot(dir, dir);
        float bb = 2.0 * dot(dir, q);
        near = min(near, cc < 0.0 ? -2.0 * cc / (bb + sqrt(bb * bb - 4.0 * aa * cc)) : 0.0);
    }
    bool bulk = near < 4.0;
    int rays = bulk ? 20 : 10;
    int half_nodes = bulk ? 4 : 3;
    vec2 sum = vec2(0.0);
    for (int k = 0; k < rays; ++k) {
        float phi = (float(k) + 0.5) * 6.283185307179586 / float(rays);
        vec2 dir = a1 * cos(phi) + a2 * sin(phi);
        float aa = dot(dir, dir);
        float bb = 2.0 * dot(dir, q);
        float umax = 1.0;
        if (cc < 0.0) {
            float rmax = -2.0 * cc / (bb + sqrt(bb * bb - 4.0 * aa * cc));
            float t = rmax * rmax / 4.0;
            umax = t / (1.0 + t);
        }
        for (int j = 0; j < 2 * half_nodes; ++j) {
            int m = j < half_nodes ? j : j - half_nodes;
            float xg = bulk ? ASG_CUB_GL8_X[m] : ASG_CUB_GL6_X[m];
            float wg = bulk ? ASG_CUB_GL8_W[m] : ASG_CUB_GL6_W[m];
            xg = j < half_nodes ? -xg : xg;
            float u = 0.5 * umax * (xg + 1.0);
            float w = 0.5 * umax * wg;
            float r = sqrt(4.0 * u / (1.0 - u));
            float gu = (1.0 - u) * (1.0 - u);
            vec2 ev = asg_cubature_eval(c, x + r * dir.x, y + r * dir.y);
            if (ev.x == 0.0) {
                continue;
            }
            float wt = w * 2.0 / gu * jac * 6.283185307179586 / float(rays);
            float m5 = pow(1.0 - clamp(ev.y, 0.0, 1.0), 5.0);
            sum += wt * ev.x * vec2(1.0, m5);
        }
    }
    return sum;
}

// The azimuthal mean of the clamped cosine on the circle at angle theta (u = 1 - cos theta) around
// an axis at gamma from n (cg = cos gamma, sg = sin gamma): a = cg cos theta, b = sg sin theta;
// a for a >= |b|, 0 for a <= -|b|, else (a acos(-a/|b|) + sqrt(b^2 - a^2))/pi. Rust twin:
// render::integrand::diffuse_mean.
float asg_diffuse_mean(float cg, float sg, float u) {
    float a = cg * (1.0 - u);
    float b = sg * sqrt(max(u * (2.0 - u), 0.0));
    if (a >= b) {
        return a;
    }
    if (a <= -b) {
        return 0.0;
    }
    return (a * acos(clamp(-a / b, -1.0, 1.0)) + sqrt(max(b * b - a * a, 0.0))) / ASG_SHADE_PI;
}

// The 8-point Gauss-Legendre rule on [0, 1] under the cosine map t = (1 - cos pi y)/2: t and
// w dt/dy. Rust twin: render::integrand::cosine_gl8.
const float ASG_DIFFUSE_GL8_T[8] = float[8](0.3579160380490354, 0.6420839619509645,
    0.1325550306222838, 0.8674449693777162, 0.02528730785059058, 0.9747126921494094,
    0.0009723930747466136, 0.9990276069252535);
const float ASG_DIFFUSE_GL8_W[8] = float[8](0.27310805245210346, 0.27310805245210346,
    0.16709469807274444, 0.16709469807274446, 0.05484123566760759, 0.05484123566760764,
    0.0049560138075432775, 0.0049560138075432575);

// One panel [u0, u1] of the diffuse integral: e^(-s u0) (T/s) sum_nodes w A(u0 - ln(1 - t T)/s),
// T = 1 - e^(-s (u1 - u0)), on ASG_DIFFUSE_GL8. Rust twin: render::integrand::diffuse_panel.
float asg_diffuse_panel(float cg, float sg, float s, float u0, float u1) {
    float du = u1 - u0;
    float k = asg_one_minus_exp_over(s * du);
    float t_span = s * du * k;
    float inner = 0.0;
    for (int j = 0; j < 8; ++j) {
        float u = min(u0 - asg_log1p(-(ASG_DIFFUSE_GL8_T[j] * t_span)) / s, u1);
        inner += ASG_DIFFUSE_GL8_W[j] * asg_diffuse_mean(cg, sg, u);
    }
    return exp(max(-s * u0, ASG_EXP_FLOOR)) * du * k * inner;
}

// The integral of exp(2 nu (v.p - 1)) max(n.v, 0) over the sphere, p.n = cos gamma: around p,
// 2 pi int_0^2 e^(-2 nu u) A(u) du with A the clamped cosine's azimuthal mean (asg_diffuse_mean),
// each of the three pieces between A's kinks cut into panels of width 1/nu (12 at most, then one
// for the rest). Rust twin: render::integrand::diffuse_integral.
float asg_diffuse_integral(float cos_gamma, float nu) {
    float c = clamp(cos_gamma, -1.0, 1.0);
    float sg = sqrt(max(1.0 - c * c, 0.0));
    float gamma = acos(c);
    float s = 2.0 * nu;
    float k1 = abs(0.5 * ASG_SHADE_PI - gamma);
    float edges[4] = float[4](0.0, 1.0 - cos(k1), 1.0 - cos(ASG_SHADE_PI - k1), 2.0);
    float sum = 0.0;
    for (int piece = 0; piece < 3; ++piece) {
        float u = edges[piece];
        float end = edges[piece + 1];
        for (int i = 0; i < 12; ++i) {
            if (u >= end) {
                break;
            }
            float next = min(u + 2.0 / s, end);
            sum += asg_diffuse_panel(c, sg, s, u, next);
            u = next;
        }
        if (u < end) {
            sum += asg_diffuse_panel(c, sg, s, u, end);
        }
    }
    return 2.0 * ASG_SHADE_PI * sum;
}

// (a, b, diffuse) of point::LightTerms by the cubature: asg_cubature_specular and, where
// `diffuse`, asg_diffuse_integral. Rust twin: render::cubature::light_terms.
vec3 asg_cubature_light_terms(AsgLightPoint c, bool diffuse) {
    vec2 ab = asg_cubature_specular(c);
    return vec3(ab, diffuse ? asg_diffuse_integral(c.p.z, c.nu) : 0.0);
}

#include "fast.glsl"

// The per-light terms (a, b, diffuse) of the per-light method ASG_METHOD: one line per method
// with a GPU kernel (render::method::ShadingMethod's table names the function).
vec3 asg_light_terms(AsgLightPoint c, bool diffuse) {
    if (ASG_METHOD == ASG_METHOD_CUBATURE) {
        return asg_cubature_light_terms(c, diffuse);
    }
    if (ASG_METHOD == ASG_METHOD_FAST) {
        return asg_fast_light_terms(c, diffuse);
    }
    return vec3(0.0);
}

#endif

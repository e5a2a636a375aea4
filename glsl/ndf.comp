#version 450
// Bulk NDF lobes, element-wise: out[i] = the one ASG of model MODEL around the tangent frame
// [t, b, n] of ndf[i] with parameters (p, q) (Rust twins math::ndf::ashikhmin_shirley,
// math::ndf::beckmann; docs/math.md §6.1). Host side: src/gpu/ops.rs (which validates the
// frames and parameters first). A NaN log c marks a lobe whose bandwidth is not finite in f32.
//
// Bindings (set 0, std430): 0: NdfPacked ndf[] (48 B)   1: AsgPacked out[]
// Specialization constants: 0: workgroup size x; 1: MODEL (NDF_ASHIKHMIN_SHIRLEY, NDF_BECKMANN).
// Push constants: Range { uint count; uint base; }.

#include "layout.glsl"

// Rust twin: gpu::ops::NdfKind (ndf_constant).
const uint ASG_NDF_ASHIKHMIN_SHIRLEY = 0u;
const uint ASG_NDF_BECKMANN = 1u;

const float NDF_PI = 3.14159265358979;

layout(local_size_x_id = 0, local_size_y = 1, local_size_z = 1) in;
layout(constant_id = 1) const uint MODEL = ASG_NDF_ASHIKHMIN_SHIRLEY;

// One NDF request (src/gpu/layout.rs GpuNdf): t_p = (t, p), b_q = (b, q), n = (n, unused);
// (p, q) = (n_u, n_v) for Ashikhmin-Shirley, (alpha_x, alpha_y) for Beckmann.
struct NdfPacked {
    vec4 t_p;
    vec4 b_q;
    vec4 n;
};

layout(std430, set = 0, binding = 0) readonly buffer Ndfs { NdfPacked ndfs[]; };
layout(std430, set = 0, binding = 1) writeonly buffer Out { AsgPacked lobes_out[]; };

ASG_PUSH_RANGE

// G(h; [t, b, n], [n_u/2, n_v/2], sqrt((n_u+1)(n_v+1))/(2 pi)). Rust twin:
// math::ndf::ashikhmin_shirley.
Asg ashikhmin_shirley(vec3 t, vec3 b, vec3 n, float nu, float nv) {
    float log_c = 0.5 * (asg_log1p(nu) + asg_log1p(nv)) - log(2.0 * NDF_PI);
    return Asg(t, b, n, nu * 0.5, nv * 0.5, log_c);
}

// G(h; [t, b, n], [1/alpha_x^2, 1/alpha_y^2], 1/(pi alpha_x alpha_y)). Rust twin:
// math::ndf::beckmann.
Asg beckmann(vec3 t, vec3 b, vec3 n, float ax, float ay) {
    float log_c = -(log(NDF_PI) + log(ax) + log(ay));
    return Asg(t, b, n, 1.0 / (ax * ax), 1.0 / (ay * ay), log_c);
}

void main() {
    uint k = gl_GlobalInvocationID.x;
    if (k >= range.count) {
        return;
    }
    uint i = range.base + k;
    NdfPacked p = ndfs[i];
    Asg g = MODEL == ASG_NDF_BECKMANN ? beckmann(p.t_p.xyz, p.b_q.xyz, p.n.xyz, p.t_p.w, p.b_q.w)
                                  : ashikhmin_shirley(p.t_p.xyz, p.b_q.xyz, p.n.xyz, p.t_p.w, p.b_q.w);
    // Not finite in f32 (1/alpha^2 beyond f32 for alpha below about 1e-19): flag it. Written as
    // comparisons (a compiler may assume no infinities for isinf).
    if (!(g.lambda <= ASG_F32_MAX) || !(g.mu <= ASG_F32_MAX)) {
        g.log_c = asg_nan();
    }
    lobes_out[i] = asg_pack(g);
}

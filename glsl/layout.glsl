// Buffer layouts shared by the kernels: the std430 twins of the `#[repr(C)]` structs in
// src/gpu/layout.rs (AsgPacked = GpuAsg, AsgSgPacked = GpuSg). Data layout only; the math is in
// asg.glsl. For the bulk kernels (glsl/*.comp), not part of the host library (asg_library.glsl).
#ifndef ASG_LAYOUT_GLSL
#define ASG_LAYOUT_GLSL

#include "asg.glsl"

// One ASG in a storage buffer (48 bytes, std430 stride 48): src/gpu/layout.rs `GpuAsg`.
//   x_lambda = (x, lambda), y_mu = (y, mu), z_log_c = (z, log c); log c = -inf is the zero lobe.
struct AsgPacked {
    vec4 x_lambda;
    vec4 y_mu;
    vec4 z_log_c;
};

Asg asg_unpack(AsgPacked p) {
    return Asg(p.x_lambda.xyz, p.y_mu.xyz, p.z_log_c.xyz, p.x_lambda.w, p.y_mu.w, p.z_log_c.w);
}

AsgPacked asg_pack(Asg g) {
    return AsgPacked(vec4(g.x, g.lambda), vec4(g.y, g.mu), vec4(g.z, g.log_c));
}

// One SG in a storage buffer (32 bytes): src/gpu/layout.rs `GpuSg`.
//   p_nu = (p, nu), log_c.x = log c (yzw unused).
struct AsgSgPacked {
    vec4 p_nu;
    vec4 log_c;
};

AsgSg asg_sg_unpack(AsgSgPacked p) {
    return AsgSg(p.p_nu.xyz, p.p_nu.w, p.log_c.x);
}

// Directions are vec4 (xyz = unit direction, w unused): src/gpu/layout.rs `GpuDir`.

// Every kernel's push constants: process elements [base, base + count) of its buffers.
// src/gpu/layout.rs `Range`.
#define ASG_PUSH_RANGE layout(push_constant) uniform Range { uint count; uint base; } range;

#endif

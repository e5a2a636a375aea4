#version 450
// Bulk ASG integrals, element-wise: values[i] = integral(lobes[i], METHOD) (integral.glsl).
// Host side: src/gpu/ops.rs. NaN marks an element without a finite value (the host's error).
//
// Bindings (set 0, std430): 0: AsgPacked lobes[] (48 B)   1: float values[]
// Specialization constants: 0 = workgroup size x (default 64); 1 = METHOD (INTEGRAL_*:
//   0 exact, 1 closed, 2 closed-k3, 3 paper, 4 refit, 5 simple).
// Push constants: Range { uint count; uint base; }.

#include "layout.glsl"

layout(local_size_x_id = 0, local_size_y = 1, local_size_z = 1) in;
layout(constant_id = 1) const uint METHOD = 0;

layout(std430, set = 0, binding = 0) readonly buffer Lobes { AsgPacked lobes[]; };
layout(std430, set = 0, binding = 1) writeonly buffer Values { float values[]; };

ASG_PUSH_RANGE

void main() {
    uint k = gl_GlobalInvocationID.x;
    if (k >= range.count) {
        return;
    }
    uint i = range.base + k;
    values[i] = asg_integral(asg_unpack(lobes[i]), METHOD);
}

#version 450
// Bulk ASG-ASG inner products, element-wise:
// values[i] = inner_asg_asg(a[i], b[i], PRODUCT_METHOD, INTEGRAL_METHOD) (inner.glsl).
// Host side: src/gpu/ops.rs. NaN marks an element without a finite value (the host's error).
//
// Bindings (set 0, std430): 0: AsgPacked a[]   1: AsgPacked b[]   2: float values[]
// Specialization constants: 0 = workgroup size x; 1 = PRODUCT_METHOD (0 paper, 1 laplace);
//   2 = INTEGRAL_METHOD (0 exact, 1 closed, 2 closed-k3, 3 paper, 4 refit, 5 simple).
// Push constants: Range { uint count; uint base; }.

#include "layout.glsl"

layout(local_size_x_id = 0, local_size_y = 1, local_size_z = 1) in;
layout(constant_id = 1) const uint PRODUCT_METHOD = 1;
layout(constant_id = 2) const uint INTEGRAL_METHOD = 0;

layout(std430, set = 0, binding = 0) readonly buffer A { AsgPacked lobes_a[]; };
layout(std430, set = 0, binding = 1) readonly buffer B { AsgPacked lobes_b[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Values { float values[]; };

ASG_PUSH_RANGE

void main() {
    uint k = gl_GlobalInvocationID.x;
    if (k >= range.count) {
        return;
    }
    uint i = range.base + k;
    values[i] = asg_inner_asg_asg(asg_unpack(lobes_a[i]), asg_unpack(lobes_b[i]), PRODUCT_METHOD,
                              INTEGRAL_METHOD);
}

#version 450
// Bulk ASG products, element-wise: out[i] = product(a[i], b[i], METHOD) (product.glsl).
// Host side: src/gpu/ops.rs. log c = -inf is the zero lobe (disjoint / antipodal inputs).
//
// Bindings (set 0, std430): 0: AsgPacked a[]   1: AsgPacked b[]   2: AsgPacked out[] (48 B each)
// Specialization constants: 0 = workgroup size x; 1 = METHOD (0 paper, 1 laplace).
// Push constants: Range { uint count; uint base; }.

#include "layout.glsl"

layout(local_size_x_id = 0, local_size_y = 1, local_size_z = 1) in;
layout(constant_id = 1) const uint METHOD = 1;

layout(std430, set = 0, binding = 0) readonly buffer A { AsgPacked lobes_a[]; };
layout(std430, set = 0, binding = 1) readonly buffer B { AsgPacked lobes_b[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Out { AsgPacked lobes_out[]; };

ASG_PUSH_RANGE

void main() {
    uint k = gl_GlobalInvocationID.x;
    if (k >= range.count) {
        return;
    }
    uint i = range.base + k;
    lobes_out[i] = asg_pack(asg_product(asg_unpack(lobes_a[i]), asg_unpack(lobes_b[i]), METHOD));
}

#version 450
// Bulk ASG-SG convolutions, element-wise: out[i] = convolve(asg[i], sg[i]) (inner.glsl).
// Host side: src/gpu/ops.rs. A NaN log c marks an element without a finite scale.
//
// Bindings (set 0, std430): 0: AsgPacked asg[] (48 B)   1: SgPacked sg[] (32 B)   2: AsgPacked out[]
// Specialization constant 0: workgroup size x. Push constants: Range { uint count; uint base; }.

#include "layout.glsl"

layout(local_size_x_id = 0, local_size_y = 1, local_size_z = 1) in;

layout(std430, set = 0, binding = 0) readonly buffer Lobes { AsgPacked lobes[]; };
layout(std430, set = 0, binding = 1) readonly buffer Kernels { AsgSgPacked sgs[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Out { AsgPacked lobes_out[]; };

ASG_PUSH_RANGE

void main() {
    uint k = gl_GlobalInvocationID.x;
    if (k >= range.count) {
        return;
    }
    uint i = range.base + k;
    lobes_out[i] = asg_pack(asg_convolve(asg_unpack(lobes[i]), asg_sg_unpack(sgs[i])));
}

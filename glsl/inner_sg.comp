#version 450
// Bulk ASG-SG inner products, element-wise: values[i] = inner_asg_sg(asg[i], sg[i]) (inner.glsl).
// Host side: src/gpu/ops.rs. NaN marks an element without a finite value (the host's error).
//
// Bindings (set 0, std430): 0: AsgPacked asg[] (48 B)   1: SgPacked sg[] (32 B)   2: float values[]
// Specialization constant 0: workgroup size x; 1: the method (0: paper = inner_asg_sg, the
// convolution route; 1: laplace = inner_asg_sg_laplace). Push constants: Range { uint count; uint base; }.

#include "layout.glsl"

layout(local_size_x_id = 0, local_size_y = 1, local_size_z = 1) in;
layout(constant_id = 1) const uint INNER_SG_METHOD = 0;

layout(std430, set = 0, binding = 0) readonly buffer Lobes { AsgPacked lobes[]; };
layout(std430, set = 0, binding = 1) readonly buffer Kernels { AsgSgPacked sgs[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Values { float values[]; };

ASG_PUSH_RANGE

void main() {
    uint k = gl_GlobalInvocationID.x;
    if (k >= range.count) {
        return;
    }
    uint i = range.base + k;
    Asg g = asg_unpack(lobes[i]);
    AsgSg h = asg_sg_unpack(sgs[i]);
    values[i] = INNER_SG_METHOD == 1u ? asg_inner_asg_sg_laplace(g, h) : asg_inner_asg_sg(g, h);
}

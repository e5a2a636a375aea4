#version 450
// Bulk ASG evaluation, element-wise: out[i] = asg_eval(lobes[i], dirs[i]) for
// i in [range.base, range.base + range.count). Host side: src/gpu/eval.rs.
//
// Bindings (set 0, all std430 storage buffers):
//   0: AsgPacked lobes[] (48 B each)   1: vec4 dirs[] (xyz used)   2: float values[]
// Specialization constant 0: workgroup size x (default 64).
// Push constants: Range { uint count; uint base; } (8 bytes).

#include "layout.glsl"

layout(local_size_x_id = 0, local_size_y = 1, local_size_z = 1) in;

layout(std430, set = 0, binding = 0) readonly buffer Lobes { AsgPacked lobes[]; };
layout(std430, set = 0, binding = 1) readonly buffer Dirs { vec4 dirs[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Values { float values[]; };

ASG_PUSH_RANGE

void main() {
    uint k = gl_GlobalInvocationID.x;
    if (k >= range.count) {
        return;
    }
    uint i = range.base + k;
    values[i] = asg_eval(asg_unpack(lobes[i]), dirs[i].xyz);
}

#version 450
// Bulk NDF warps, element-wise: out[i] = warp(ndf[i], o[i], METHOD) (warp.glsl; Rust twin
// math::warp::warp). Host side: src/gpu/ops.rs (which checks that every o is a finite unit vector
// first, as the CPU twin does). Back-facing views and zero lobes give the zero lobe.
//
// Bindings (set 0, std430): 0: AsgPacked ndf[] (48 B)   1: vec4 o[] (xyz = unit view, 16 B)
//                           2: AsgPacked out[]
// Specialization constants: 0: workgroup size x; 1: METHOD (WARP_FULL, WARP_NO_CROSS).
// Push constants: Range { uint count; uint base; }.

#include "layout.glsl"
#include "warp.glsl"

layout(local_size_x_id = 0, local_size_y = 1, local_size_z = 1) in;
layout(constant_id = 1) const uint METHOD = ASG_WARP_FULL;

layout(std430, set = 0, binding = 0) readonly buffer Lobes { AsgPacked lobes[]; };
layout(std430, set = 0, binding = 1) readonly buffer Views { vec4 views[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Out { AsgPacked lobes_out[]; };

ASG_PUSH_RANGE

void main() {
    uint k = gl_GlobalInvocationID.x;
    if (k >= range.count) {
        return;
    }
    uint i = range.base + k;
    lobes_out[i] = asg_pack(asg_warp(asg_unpack(lobes[i]), views[i].xyz, METHOD));
}

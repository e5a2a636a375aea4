#version 450
// Bulk ASG evaluation, few lobes x many directions, four directions per invocation:
// values[l * count + k] (a vec4: directions 4k..4k+3) = asg_eval(lobes[l], v) for each of the four
// v = (xs[k][j], ys[k][j], zs[k][j]), k in [range.base, range.base + range.count), l in [0, L),
// L = lobes.length(). Directions are structure-of-arrays (12 bytes each instead of the 16-byte
// vec4 of eval.comp), read and written as vec4s (on lavapipe every divergent load is a per-lane
// gather, so four values per load cut the memory operations per value by 4); the lobes are the
// same for every invocation and stay in cache. The host pads the last vec4 (with (0,0,0), whose
// value is 0, discarded). Host side: src/gpu/eval_dirs.rs.
//
// Bindings (set 0, all std430 storage buffers):
//   0: AsgPacked lobes[L] (48 B each)   1: vec4 xs[]   2: vec4 ys[]   3: vec4 zs[]
//   4: vec4 values[] (lobe-major: L rows of range.count vec4s)
// Specialization constant 0: workgroup size x.
// Push constants: Range { uint count; uint base; } (8 bytes).

#include "layout.glsl"

layout(local_size_x_id = 0, local_size_y = 1, local_size_z = 1) in;

layout(std430, set = 0, binding = 0) readonly buffer Lobes { AsgPacked lobes[]; };
layout(std430, set = 0, binding = 1) readonly buffer Xs { vec4 xs[]; };
layout(std430, set = 0, binding = 2) readonly buffer Ys { vec4 ys[]; };
layout(std430, set = 0, binding = 3) readonly buffer Zs { vec4 zs[]; };
layout(std430, set = 0, binding = 4) writeonly buffer Values { vec4 values[]; };

ASG_PUSH_RANGE

void main() {
    uint k = gl_GlobalInvocationID.x;
    if (k >= range.count) {
        return;
    }
    uint i = range.base + k;
    vec4 x = xs[i];
    vec4 y = ys[i];
    vec4 z = zs[i];
    uint n = uint(lobes.length());
    for (uint l = 0u; l < n; ++l) {
        Asg g = asg_unpack(lobes[l]);
        values[l * range.count + i] = vec4(asg_eval(g, vec3(x.x, y.x, z.x)),
                                           asg_eval(g, vec3(x.y, y.y, z.y)),
                                           asg_eval(g, vec3(x.z, y.z, z.z)),
                                           asg_eval(g, vec3(x.w, y.w, z.w)));
    }
}

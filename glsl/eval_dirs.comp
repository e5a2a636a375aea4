#version 450
// Bulk ASG evaluation, few lobes x many directions, sixteen directions per invocation, one
// dispatch per lobe: values[l * 4Q + t] (a vec4: directions 4t..4t+3) = asg_eval(lobes[l], v) for
// each of the four v = (xs[t][j], ys[t][j], zs[t][j]), t = k + i Q for i in 0..4 and invocation
// k in [0, Q), Q = range.count, l = range.base. Directions are structure-of-arrays (12 bytes
// each), read as rgba32f texels of four directions through uniform texel buffers. On lavapipe
// (Mesa 22.3 llvmpipe) a storage-buffer load at a per-invocation address is a loop over the SIMD
// lanes with a bounds check per component; a texel fetch is not: texel fetches gave 1.3-1.4x the
// values per second of vec4 storage loads, and sixteen directions per invocation 1.5x four (8:
// 1.3x, 32 and 64: slower again). The lobe index is a push constant, so the lobe is one uniform
// load instead of a per-lane loop (a loop over the lobes inside the kernel cost ~22 %). Storage
// images for the output, buffer device addresses (GL_EXT_buffer_reference) for the loads and
// workgroup sizes 32-1024 were slower or the same. The host pads each chunk to 16 directions
// with (0,0,0), whose value is 0, discarded. Host side: src/gpu/eval_dirs.rs.
//
// Bindings (set 0):
//   0: std430 storage AsgPacked lobes[L] (48 B each)
//   1, 2, 3: uniform texel buffers (rgba32f) xs, ys, zs: 4Q texels of four directions
//   4: std430 storage vec4 values[] (lobe-major: L rows of 4Q vec4s)
// Specialization constant 0: workgroup size x.
// Push constants: Range { uint count; uint base; } (8 bytes): count = Q, base = the lobe l.

#include "layout.glsl"

layout(local_size_x_id = 0, local_size_y = 1, local_size_z = 1) in;

layout(std430, set = 0, binding = 0) readonly buffer Lobes { AsgPacked lobes[]; };
layout(set = 0, binding = 1) uniform samplerBuffer xs;
layout(set = 0, binding = 2) uniform samplerBuffer ys;
layout(set = 0, binding = 3) uniform samplerBuffer zs;
layout(std430, set = 0, binding = 4) writeonly buffer Values { vec4 values[]; };

ASG_PUSH_RANGE

void main() {
    uint k = gl_GlobalInvocationID.x;
    uint q = range.count;
    if (k >= q) {
        return;
    }
    Asg g = asg_unpack(lobes[range.base]);
    uint row = range.base * 4u * q;
    for (uint i = 0u; i < 4u; ++i) {
        uint t = k + i * q;
        vec4 x = texelFetch(xs, int(t));
        vec4 y = texelFetch(ys, int(t));
        vec4 z = texelFetch(zs, int(t));
        values[row + t] = vec4(asg_eval(g, vec3(x.x, y.x, z.x)),
                               asg_eval(g, vec3(x.y, y.y, z.y)),
                               asg_eval(g, vec3(x.z, y.z, z.z)),
                               asg_eval(g, vec3(x.w, y.w, z.w)));
    }
}

#version 450
// Bulk ASG evaluation, element-wise: values[i] = asg_eval(lobes[i], dirs[i]) for i in
// [range.base, range.base + range.count), EVAL_PER_INVOCATION elements per invocation:
// invocation k of the Q = ceil(count / EVAL_PER_INVOCATION) takes the elements base + k + j Q.
// Lobes and directions are read as rgba32f texels of uniform texel buffers (three texels per
// 48-byte lobe, one per 16-byte direction: the same bytes as the storage layouts, so the same
// f32 values reach asg_eval). On lavapipe (Mesa llvmpipe) a storage-buffer load at a
// per-invocation address is a loop over the SIMD lanes with a bounds check per component, a
// texel fetch is not (glsl/eval_dirs.comp). On lavapipe (2 threads, `asg bench --quick
// --bulk-only`, eval 1048576 pairs, device time) the storage-buffer kernel with one element per
// invocation gave 36-111 M/s; texels with 2 elements per invocation 88-102 M/s, 4: 111-219,
// 8: 100-197 (alternating runs: 8 about 5 % above 4 in most). Host side: src/gpu/ops.rs `Eval`.
//
// Bindings (set 0):
//   0: uniform texel buffer (rgba32f) lobes: AsgPacked i = texels 3i, 3i+1, 3i+2
//   1: uniform texel buffer (rgba32f) dirs: texel i = direction i (xyz used)
//   2: std430 storage float values[]
// Specialization constant 0: workgroup size x (default 64).
// Push constants: Range { uint count; uint base; } (8 bytes).

#include "layout.glsl"

// Elements per invocation: src/gpu/ops.rs `EVAL_PER_INVOCATION`.
#define EVAL_PER_INVOCATION 8u

layout(local_size_x_id = 0, local_size_y = 1, local_size_z = 1) in;

layout(set = 0, binding = 0) uniform samplerBuffer lobes;
layout(set = 0, binding = 1) uniform samplerBuffer dirs;
layout(std430, set = 0, binding = 2) writeonly buffer Values { float values[]; };

ASG_PUSH_RANGE

void main() {
    uint k = gl_GlobalInvocationID.x;
    uint q = (range.count + EVAL_PER_INVOCATION - 1u) / EVAL_PER_INVOCATION;
    if (k >= q) {
        return;
    }
    for (uint j = 0u; j < EVAL_PER_INVOCATION; ++j) {
        uint e = k + j * q;
        if (e < range.count) {
            uint i = range.base + e;
            int t = int(3u * i);
            AsgPacked p = AsgPacked(texelFetch(lobes, t), texelFetch(lobes, t + 1),
                                    texelFetch(lobes, t + 2));
            values[i] = asg_eval(asg_unpack(p), texelFetch(dirs, int(i)).xyz);
        }
    }
}

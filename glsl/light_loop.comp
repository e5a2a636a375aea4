#version 450
// The light loop of the ASG shading, element-wise over lobes against lights bound whole:
// rgb[i].xyz = asg_inner_asg_rgb_sgs(lobes[i]) = sum over the lights k, in order, of
// <lobes[i], light k's SG of channel c> per channel c (docs/math.md §5, §6.3), NaN in a channel
// where the Rust twin errs (an inner product without a finite value, or a sum that overflows
// f32). Lobes and lights are read as rgba32f texels of uniform texel buffers (on lavapipe a
// storage-buffer load at a per-invocation address, and the loop index over the lights is one, is
// a loop over the SIMD lanes; a texel fetch is one gather). Host side: src/gpu/light_loop.rs.
//
// Bindings (set 0):
//   0: uniform texel buffer (rgba32f) lobes: 3 texels per lobe (AsgPacked: x_lambda, y_mu,
//      z_log_c), elements [0, range.count)
//   1: uniform texel buffer (rgba32f) lights: 4 texels per light (GpuLight: red p_nu, the three
//      channels' log c, green p_nu, blue p_nu); the light count is the view's size / 4
//   2: std430 storage vec4 rgb[] (w = 0)
// Specialization constants: 0 = workgroup size x; 1 = SHARED_AXES, 1 where every light's three
// SGs share axis and bandwidth (fitted lights, which differ per channel only in amplitude): the
// kernel then reads two texels per light instead of four and takes red's axis and bandwidth for
// all three, so the compiler also computes the convolution's bandwidths and scale (two logs, two
// divisions) once per light instead of once per channel: the same operations on the same values,
// so the same bits. (Six texels per light, two per channel's SG, ran at 0.94-1.16x the plain CPU
// loop in device time; texel gathers are most of this kernel's cost on lavapipe.)
// Push constants: Range { uint count; uint base; } (8 bytes), base unused (0).

#include "layout.glsl"

layout(local_size_x_id = 0, local_size_y = 1, local_size_z = 1) in;
layout(constant_id = 1) const uint SHARED_AXES = 0u;

layout(set = 0, binding = 0) uniform samplerBuffer lobes;
layout(set = 0, binding = 1) uniform samplerBuffer lights;
layout(std430, set = 0, binding = 2) writeonly buffer Rgb { vec4 rgb[]; };

ASG_PUSH_RANGE

// Sum_k <g, H_{k,c}> per channel c over the bound lights, in light order, by asg_inner_asg_sg
// (the paper's route); NaN in a channel where a term has no finite value or the sum overflows.
// Rust twin: math::inner::inner_asg_rgb_sgs.
vec3 asg_inner_asg_rgb_sgs(Asg g) {
    int n = textureSize(lights) / 4;
    vec3 sum = vec3(0.0);
    for (int k = 0; k < n; ++k) {
        int t = 4 * k;
        vec4 p_nu = texelFetch(lights, t);
        vec4 log_c = texelFetch(lights, t + 1);
        vec4 p_nu_g = p_nu;
        vec4 p_nu_b = p_nu;
        if (SHARED_AXES == 0u) {
            p_nu_g = texelFetch(lights, t + 2);
            p_nu_b = texelFetch(lights, t + 3);
        }
        AsgSg r = AsgSg(p_nu.xyz, p_nu.w, log_c.x);
        AsgSg gr = AsgSg(p_nu_g.xyz, p_nu_g.w, log_c.y);
        AsgSg b = AsgSg(p_nu_b.xyz, p_nu_b.w, log_c.z);
        sum += vec3(asg_inner_asg_sg(g, r), asg_inner_asg_sg(g, gr), asg_inner_asg_sg(g, b));
    }
    // Overflow to +-inf is the Rust twin's error (a comparison, not isinf(): see asg_is_zero).
    return mix(sum, vec3(asg_nan()), greaterThan(abs(sum), vec3(ASG_F32_MAX)));
}

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= range.count) {
        return;
    }
    int t = 3 * int(i);
    AsgPacked p = AsgPacked(texelFetch(lobes, t), texelFetch(lobes, t + 1),
                            texelFetch(lobes, t + 2));
    rgb[i] = vec4(asg_inner_asg_rgb_sgs(asg_unpack(p)), 0.0);
}

#version 450
// The per-point shading operator (src/render/point_gpu.rs ShadePoints, `asg eval` op `shade` on
// the GPU): out[i] = asg_shade_asg (shading.glsl, the render path's very function) at term i, a
// surface point with at most one SG light and at most one directional light; the host sums a
// point's terms (every term of the shading is a sum over the lights).
// Bindings (set 0, std430): 0: AsgShadeTerm terms[] (288 B)   1: vec4 values[] (RGB, 0; 16 B).
// Specialization constants: 0 workgroup size x, 1 ASG_METHOD (an ASG_METHOD_* of
// shading_layout.glsl, as the render path's; always specialised by the host). Push constants: Range (layout.glsl).
//
// shading.glsl reads the tables asg_materials[], asg_sgs[], asg_lights[] and the loop bounds
// ASG_SG_COUNT, ASG_LIGHT_COUNT: here one-element private tables and per-invocation counts
// (0 or 1), filled from the term before the call. Every feature constant is on (the material's
// flags decide, as in the render path's general kernel); no culling.

layout(local_size_x_id = 0, local_size_y = 1, local_size_z = 1) in;

const bool ASG_ANISOTROPIC = true;
const bool ASG_WARP_CROSS = true;
const bool ASG_FRESNEL = true;
const bool ASG_SHADOWING = true;
const bool ASG_DIFFUSE = true;
const bool ASG_HAS_AS = true;
const bool ASG_HAS_MICROFACET = true;
uint ASG_SG_COUNT = 0u;
uint ASG_LIGHT_COUNT = 0u;

#include "shading_layout.glsl"

const uint ASG_LOBE_COUNT = ASG_LOBE_COUNT_MAX;
layout(constant_id = 1) const uint ASG_METHOD = ASG_METHOD_CUBATURE;
const float ASG_PIXEL_CULL = 0.0;

AsgMaterialPacked asg_materials[1];
AsgRgbSgPacked asg_sgs[1];
AsgLightPacked asg_lights[1];

// The frame [t, b, n] (xyz; orthonormal), the unit view o (xyz), (SG count, light count, 0, 0)
// of the term, its material, SG light and directional light (src/render/point_gpu.rs
// GpuShadeTerm).
struct AsgShadeTerm {
    vec4 frame[3];  // t, b, n (xyz)
    vec4 o;
    uvec4 counts;
    AsgMaterialPacked material;
    AsgRgbSgPacked sg;
    AsgLightPacked light;
};

layout(std430, set = 0, binding = 0) readonly buffer Terms { AsgShadeTerm terms[]; };
layout(std430, set = 0, binding = 1) writeonly buffer Values { vec4 values[]; };

layout(push_constant) uniform Range {
    uint count;
    uint base;
} range;

#include "shading.glsl"

void main() {
    uint k = gl_GlobalInvocationID.x;
    if (k >= range.count) {
        return;
    }
    uint i = range.base + k;
    AsgShadeTerm term = terms[i];
    asg_materials[0] = term.material;
    asg_sgs[0] = term.sg;
    asg_lights[0] = term.light;
    ASG_SG_COUNT = min(term.counts.x, 1u);
    ASG_LIGHT_COUNT = min(term.counts.y, 1u);
    AsgHit hit = AsgHit(true, 0.0, vec3(0.0), mat3(term.frame[0].xyz, term.frame[1].xyz, term.frame[2].xyz), 0u);
    values[i] = vec4(asg_shade_asg(hit, term.o.xyz), 0.0);
}

#version 450
// Parity kernel of the per-light shading cubature (shading.glsl `asg_cubature_specular`) against
// its Rust twin render::cubature::specular (tests/gpu_shade_point.rs): out[i] = (a, b) of case i.
// Bindings (set 0, std430): 0: CubatureCase cases[] (48 B)   1: vec2 values[] (8 B).
// Specialization constant 0: workgroup size x. Push constants: Range (see layout.glsl).
//
// shading.glsl's shading functions read the tables and constants of asg_library.glsl: plain
// globals stand in for them here (this kernel never calls those functions).

layout(local_size_x_id = 0, local_size_y = 1, local_size_z = 1) in;

const bool ASG_ANISOTROPIC = true;
const bool ASG_WARP_CROSS = true;
const bool ASG_FRESNEL = true;
const bool ASG_SHADOWING = true;
const bool ASG_DIFFUSE = true;
const bool ASG_HAS_AS = true;
const bool ASG_HAS_MICROFACET = true;
const uint ASG_SG_COUNT = 1u;
const uint ASG_LIGHT_COUNT = 0u;
const uint ASG_LOBE_COUNT = 1u;

#include "shading_layout.glsl"

const uint ASG_METHOD = ASG_METHOD_CUBATURE;
const float ASG_PIXEL_CULL = 0.0;

AsgMaterialPacked asg_materials[1];
AsgRgbSgPacked asg_sgs[1];
AsgLightPacked asg_lights[1];

// (model, ax or nu, ay or nv, shadowing), (o, nu), (p, unused).
struct CubatureCase {
    vec4 material;
    vec4 o_nu;
    vec4 p;
};

layout(std430, set = 0, binding = 0) readonly buffer Cases { CubatureCase cases[]; };
layout(std430, set = 0, binding = 1) writeonly buffer Values { vec2 values[]; };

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
    CubatureCase cs = cases[i];
    AsgLightPoint c = AsgLightPoint(uint(cs.material.x), cs.material.yz, cs.material.w > 0.5,
        cs.o_nu.xyz, cs.p.xyz, cs.o_nu.w);
    values[i] = asg_cubature_specular(c);
}

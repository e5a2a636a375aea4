#version 450
// The engine example's forward path (examples/engine.rs): a host fragment shader that includes
// the library's GLSL and shades its material directly, with the library's material, SG and
// light tables (GbufferPass::tables) bound as storage buffers and the pass's specialization
// constants (GbufferPass::specialization). It calls shade_gbuffer (gbuffer.glsl) on exactly what
// the G-buffer pass would store for this fragment, so it can be compared pixel by pixel with the
// library's compute pass.

layout(constant_id = 2) const bool ANISOTROPIC = true;
layout(constant_id = 3) const bool WARP_CROSS = true;
layout(constant_id = 4) const bool FRESNEL = true;
layout(constant_id = 5) const bool SHADOWING = true;
layout(constant_id = 6) const bool DIFFUSE = true;
layout(constant_id = 7) const bool HAS_AS = true;
layout(constant_id = 8) const bool HAS_MICROFACET = true;
layout(constant_id = 9) const uint SG_COUNT = 1u;
layout(constant_id = 10) const uint LIGHT_COUNT = 0u;
layout(constant_id = 11) const uint LOBE_COUNT = 1u;
// 12, 13: the shading method and its per-pixel culling (src/render/gpu.rs shade_constants, as for
// the ray-traced kernel).
layout(constant_id = 12) const uint METHOD = 0u;
layout(constant_id = 13) const float PIXEL_CULL = 0.0;
#define SHADE_HAS_METHOD

#include "asg.glsl"
#include "shading_layout.glsl"

layout(std430, set = 0, binding = 0) readonly buffer Materials { MaterialPacked materials[]; };
layout(std430, set = 0, binding = 1) readonly buffer Sgs { RgbSgPacked sgs[]; };
layout(std430, set = 0, binding = 2) readonly buffer Lights { LightPacked lights[]; };

// As in gbuffer.comp: intersect() is never called here.
ShadeHeader header;
ObjectPacked objects[1];

#include "shading.glsl"
#include "gbuffer.glsl"

layout(location = 0) in vec3 world_position;
layout(location = 1) in vec3 world_normal;
layout(location = 2) in vec3 world_tangent;

// The vertex stage's Draw block, plus the eye and the material table's length.
layout(push_constant) uniform Draw {
    mat4 view_proj;
    vec4 material;
    vec4 eye;
    uvec4 info;
} draw;

layout(location = 0) out vec4 out_radiance;

void main() {
    // What engine_gbuffer.frag stores, shaded as the G-buffer pass shades it.
    out_radiance = shade_gbuffer(vec4(normalize(world_normal), draw.material.x),
                                 vec4(world_tangent, 0.0), vec4(world_position, 1.0), draw.eye.xyz,
                                 draw.info.x);
}

#version 450
// The engine example's forward path (examples/engine.rs): a host fragment shader that includes
// the library's GLSL (its entry point asg_library.glsl) and shades its material directly, with
// the library's material, SG and light tables (GbufferPass::tables) bound as storage buffers and
// the pass's specialization constants (GbufferPass::specialization). It calls asg_shade_gbuffer
// (gbuffer.glsl) on exactly what the G-buffer pass would store for this fragment, so it can be
// compared pixel by pixel with the library's compute pass.

// The library's entry point, its tables at bindings 0, 1, 2 of set 0.
#define ASG_TABLES_SET 0
#define ASG_TABLES_BINDING 0
#include "asg_library.glsl"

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
    out_radiance = asg_shade_gbuffer(vec4(normalize(world_normal), draw.material.x),
                                     vec4(world_tangent, 0.0), vec4(world_position, 1.0),
                                     draw.eye.xyz, draw.info.x);
}

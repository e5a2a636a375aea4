#version 450
// The engine example's G-buffer pass (examples/engine.rs), fragment stage: writes the three
// attachments the library's shading pass reads (src/render/gbuffer.rs): (unit normal, material
// index), (tangent, 0), (world position, 1). The clear value of the first has w = -1: no surface.

layout(location = 0) in vec3 world_position;
layout(location = 1) in vec3 world_normal;
layout(location = 2) in vec3 world_tangent;

layout(push_constant) uniform Draw {
    mat4 view_proj;
    vec4 material;
} draw;

layout(location = 0) out vec4 out_normal_material;
layout(location = 1) out vec4 out_tangent;
layout(location = 2) out vec4 out_position;

void main() {
    out_normal_material = vec4(normalize(world_normal), draw.material.x);
    out_tangent = vec4(world_tangent, 0.0);
    out_position = vec4(world_position, 1.0);
}

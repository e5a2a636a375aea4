#version 450
// The engine example's G-buffer pass (examples/engine.rs), vertex stage: meshes given in world
// space (interleaved position, normal, tangent), projected by the frame's view-projection matrix.

layout(location = 0) in vec3 in_position;
layout(location = 1) in vec3 in_normal;
layout(location = 2) in vec3 in_tangent;

// view_proj: world to Vulkan clip space; material.x: the draw's material index.
layout(push_constant) uniform Draw {
    mat4 view_proj;
    vec4 material;
} draw;

layout(location = 0) out vec3 world_position;
layout(location = 1) out vec3 world_normal;
layout(location = 2) out vec3 world_tangent;

void main() {
    world_position = in_position;
    world_normal = in_normal;
    world_tangent = in_tangent;
    gl_Position = draw.view_proj * vec4(in_position, 1.0);
}

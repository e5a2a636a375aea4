#version 450
// The G-buffer shading pass (src/render/gbuffer.rs): a host engine's G-buffer in, radiance out.
// One invocation per pixel of a tile; the shading is asg_shade_gbuffer (gbuffer.glsl, through the
// host library's entry point asg_library.glsl), the same entry the ray-traced kernel (shade.comp)
// calls on its traced hit and a host's own shaders call.
//
// Bindings (set 0):
//   0: rgba32f image normal_material  (world-space normal xyz, material index as a float in w;
//                                      w < 0: no surface)
//   1: rgba32f image tangent          (world-space tangent xyz, projected into the normal's plane)
//   2: rgba32f image position         (world-space position xyz)
//   3: rgba32f image radiance         (written: RGB, alpha 1 = shaded, 0 = no surface,
//                                      -1 = material index out of range)
//   4: AsgMaterialPacked asg_materials[]   5: AsgRgbSgPacked asg_sgs[]
//   6: AsgLightPacked asg_lights[]  (std430, declared by asg_library.glsl)
// Push constants: GbufferPush (the eye, the tile, the material count).
// Specialization constants: 0, 1 the workgroup size, 2 to 13 those of ASG_SHADING_CONSTANTS
// (shading_layout.glsl; render::features::ShadeConstant).

layout(local_size_x_id = 0, local_size_y_id = 1, local_size_z = 1) in;

// The tables at bindings 4, 5, 6; the specialization constants ids 2 to 13.
#define ASG_TABLES_SET 0
#define ASG_TABLES_BINDING 4
#include "asg_library.glsl"

layout(set = 0, binding = 0, rgba32f) uniform readonly image2D gbuffer_normal_material;
layout(set = 0, binding = 1, rgba32f) uniform readonly image2D gbuffer_tangent;
layout(set = 0, binding = 2, rgba32f) uniform readonly image2D gbuffer_position;
layout(set = 0, binding = 3, rgba32f) uniform writeonly image2D radiance;

// eye = (camera position, 0); tile = (x0, y0, width, height) in pixels; info = (materials, 0, 0, 0).
layout(push_constant) uniform GbufferPush {
    vec4 eye;
    uvec4 tile;
    uvec4 info;
} pc;

void main() {
    uvec2 local = gl_GlobalInvocationID.xy;
    if (local.x >= pc.tile.z || local.y >= pc.tile.w) {
        return;
    }
    ivec2 p = ivec2(pc.tile.xy + local);
    vec4 value = asg_shade_gbuffer(imageLoad(gbuffer_normal_material, p),
                                   imageLoad(gbuffer_tangent, p), imageLoad(gbuffer_position, p),
                                   pc.eye.xyz, pc.info.x);
    imageStore(radiance, p, value);
}

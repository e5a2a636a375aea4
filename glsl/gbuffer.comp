#version 450
// The G-buffer shading pass (src/render/gbuffer.rs): a host engine's G-buffer in, radiance out.
// One invocation per pixel of a tile; the shading is shade_gbuffer (gbuffer.glsl), i.e. shade_asg
// of shading.glsl, the same function the ray-traced kernel (shade.comp) calls, with the hit taken
// from the G-buffer instead of a ray.
//
// Bindings (set 0):
//   0: rgba32f image normal_material  (world-space normal xyz, material index as a float in w;
//                                      w < 0: no surface)
//   1: rgba32f image tangent          (world-space tangent xyz, projected into the normal's plane)
//   2: rgba32f image position         (world-space position xyz)
//   3: rgba32f image radiance         (written: RGB, alpha 1 = shaded, 0 = no surface,
//                                      -1 = material index out of range)
//   4: MaterialPacked materials[]   5: RgbSgPacked sgs[]   6: LightPacked lights[]  (std430)
// Push constants: GbufferPush (the eye, the tile, the material count).
// Specialization constants: those of shade.comp (src/render/gpu.rs shade_constants).

layout(local_size_x_id = 0, local_size_y_id = 1, local_size_z = 1) in;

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

layout(set = 0, binding = 0, rgba32f) uniform readonly image2D gbuffer_normal_material;
layout(set = 0, binding = 1, rgba32f) uniform readonly image2D gbuffer_tangent;
layout(set = 0, binding = 2, rgba32f) uniform readonly image2D gbuffer_position;
layout(set = 0, binding = 3, rgba32f) uniform writeonly image2D radiance;
layout(std430, set = 0, binding = 4) readonly buffer Materials { MaterialPacked materials[]; };
layout(std430, set = 0, binding = 5) readonly buffer Sgs { RgbSgPacked sgs[]; };
layout(std430, set = 0, binding = 6) readonly buffer Lights { LightPacked lights[]; };

// eye = (camera position, 0); tile = (x0, y0, width, height) in pixels; info = (materials, 0, 0, 0).
layout(push_constant) uniform GbufferPush {
    vec4 eye;
    uvec4 tile;
    uvec4 info;
} pc;

// shading.glsl's intersect() reads the ray tracer's scene (`header`, `objects[]`); this pass
// never calls it, so they are private placeholders here, not bindings.
ShadeHeader header;
ObjectPacked objects[1];

#include "shading.glsl"

#include "gbuffer.glsl"

void main() {
    uvec2 local = gl_GlobalInvocationID.xy;
    if (local.x >= pc.tile.z || local.y >= pc.tile.w) {
        return;
    }
    ivec2 p = ivec2(pc.tile.xy + local);
    vec4 value = shade_gbuffer(imageLoad(gbuffer_normal_material, p), imageLoad(gbuffer_tangent, p),
                               imageLoad(gbuffer_position, p), pc.eye.xyz, pc.info.x);
    imageStore(radiance, p, value);
}

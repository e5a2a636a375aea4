#version 450
// The shading application on the device: one invocation per pixel on a 2-D grid, a camera ray
// against the scene's spheres and planes (intersect), shading by the ASG method (shade_asg,
// docs/math.md §6.3), RGBA32F out (alpha 1 = hit; a miss gets the SG mixture's radiance and
// alpha 0). Host side and the #[repr(C)] twins of the buffers: src/render/gpu.rs.
//
// Bindings (set 0, std430 storage buffers):
//   0: ShadeHeader header (camera basis, image size, object count)
//   1: ObjectPacked objects[]   2: MaterialPacked materials[]   3: RgbSgPacked sgs[]
//   4: LightPacked lights[]     5: vec4 pixels[] (the rows [range.base, range.base + range.count)
//                                  of the image, row-major from row range.base)
// Push constants: Range { count, base } = the rows of this dispatch.
// Specialization constants (src/render/gpu.rs shade_constants, from render::features::Features):
//   0, 1: workgroup size x, y;  2 ANISOTROPIC;  3 WARP_CROSS (full warp, else no Eq. 10);
//   4 FRESNEL;  5 SHADOWING;  6 DIFFUSE;  7 HAS_AS;  8 HAS_MICROFACET;
//   9 SG_COUNT;  10 LIGHT_COUNT;  11 LOBE_COUNT (loop bounds);
//   12 METHOD (0 paper, 1 cubature: src/render/method.rs ShadeMethod);
//   13 PIXEL_CULL (cubature: skip a lobe whose bound is at most this fraction of the running
//      total; 0 = off).
// A feature that is off is folded away when the pipeline is specialised.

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
layout(constant_id = 12) const uint METHOD = 0u;
layout(constant_id = 13) const float PIXEL_CULL = 0.0;
#define SHADE_HAS_METHOD

#include "asg.glsl"

// The structs first: the buffers below are declared with them, and shading.glsl's functions read
// the buffers.
#include "shading_layout.glsl"

layout(std430, set = 0, binding = 0) readonly buffer Header { ShadeHeader header; };
layout(std430, set = 0, binding = 1) readonly buffer Objects { ObjectPacked objects[]; };
layout(std430, set = 0, binding = 2) readonly buffer Materials { MaterialPacked materials[]; };
layout(std430, set = 0, binding = 3) readonly buffer Sgs { RgbSgPacked sgs[]; };
layout(std430, set = 0, binding = 4) readonly buffer Lights { LightPacked lights[]; };
layout(std430, set = 0, binding = 5) writeonly buffer Pixels { vec4 pixels[]; };

layout(push_constant) uniform Range {
    uint count;
    uint base;
} range;

#include "shading.glsl"

void main() {
    uint x = gl_GlobalInvocationID.x;
    uint row = gl_GlobalInvocationID.y;
    uint width = header.size.x;
    if (x >= width || row >= range.count) {
        return;
    }
    uint y = range.base + row;
    vec3 dir = camera_ray(header, float(x) + 0.5, float(y) + 0.5);
    Hit hit = intersect(header.eye.xyz, dir);
    vec4 value = hit.found ? vec4(shade_asg(hit, -dir), 1.0) : vec4(background(dir), 0.0);
    pixels[row * width + x] = value;
}

#version 450
// The shading application on the device (the main job): one invocation per pixel on a 2-D grid,
// a camera ray against the scene's spheres and planes (asg_intersect, trace.glsl), and the hit
// shaded as a G-buffer texel by asg_shade_gbuffer (gbuffer.glsl): the very entry the G-buffer
// pass (gbuffer.comp) runs on a host's G-buffer, so the main job and the engine path share the
// shading code. RGBA32F out (alpha 1 = hit; a miss gets the SG mixture's radiance and alpha 0).
// Host side and the #[repr(C)] twins of the buffers: src/render/raytrace.rs.
//
// Bindings (set 0, std430 storage buffers):
//   0: AsgShadeHeader asg_header (camera basis, image size, object count)
//   1: AsgObjectPacked asg_objects[]   (trace.glsl)
//   2: AsgMaterialPacked asg_materials[]   3: AsgRgbSgPacked asg_sgs[]
//   4: AsgLightPacked asg_lights[]   (asg_library.glsl)
//   5: vec4 pixels[] (the rows [range.base, range.base + range.count) of the image, row-major
//      from row range.base)
// Push constants: Range { count, base } = the rows of this dispatch.
// Specialization constants (render::features::ShadeConstant, from render::features::Features):
//   0, 1: workgroup size x, y; 2 to 13: ASG_SHADING_CONSTANTS (shading_layout.glsl).

layout(local_size_x_id = 0, local_size_y_id = 1, local_size_z = 1) in;

#define ASG_TABLES_SET 0
#define ASG_TABLES_BINDING 2
#include "asg_library.glsl"

#define ASG_TRACE_SET 0
#define ASG_TRACE_BINDING 0
#include "trace.glsl"

layout(std430, set = 0, binding = 5) writeonly buffer Pixels { vec4 pixels[]; };

layout(push_constant) uniform Range {
    uint count;
    uint base;
} range;

void main() {
    uint x = gl_GlobalInvocationID.x;
    uint row = gl_GlobalInvocationID.y;
    uint width = asg_header.size.x;
    if (x >= width || row >= range.count) {
        return;
    }
    uint y = range.base + row;
    vec3 eye = asg_header.eye.xyz;
    vec3 dir = asg_camera_ray(asg_header, float(x) + 0.5, float(y) + 0.5);
    AsgHit hit = asg_intersect(eye, dir);
    // The hit as the G-buffer texel a raster engine would store (the pass's binding 0-2).
    vec4 value = hit.found
        ? asg_shade_gbuffer(vec4(hit.frame[2], float(hit.material)), vec4(hit.frame[0], 0.0),
                            vec4(hit.point, 1.0), eye, uint(asg_materials.length()))
        : vec4(asg_background(dir), 0.0);
    pixels[row * width + x] = value;
}

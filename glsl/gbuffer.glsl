// asg_shade_gbuffer: one G-buffer texel shaded by asg_shade_asg (shading.glsl), the one entry of
// the library's G-buffer pass (gbuffer.comp), of the ray-traced main job (shade.comp, on the
// traced hit) and of a host's own shaders (engine_forward.frag). Included through
// asg_library.glsl, which declares what shading.glsl reads. Names: see asg_library.glsl.
#ifndef ASG_GBUFFER_GLSL
#define ASG_GBUFFER_GLSL

#include "shading.glsl"

// One G-buffer texel shaded for the eye at `eye`: asg_shade_asg at the stored position with the
// frame asg_tangent_frame(normalize(n), tangent) and o = normalize(eye - position). Returns
// (RGB, 1), or (0, 0, 0, 0) for no surface (w < 0) and (0, 0, 0, -1) for a material index
// >= materials. Rust twin: render::gbuffer::shade_gbuffer.
vec4 asg_shade_gbuffer(vec4 normal_material, vec4 tangent, vec4 position, vec3 eye,
                       uint materials) {
    float m = normal_material.w;
    if (!(m >= 0.0)) {
        return vec4(0.0);
    }
    if (m >= float(materials)) {
        return vec4(0.0, 0.0, 0.0, -1.0);
    }
    vec3 n = normalize(normal_material.xyz);
    vec3 o = normalize(eye - position.xyz);
    AsgHit hit = AsgHit(true, 0.0, position.xyz, asg_tangent_frame(n, tangent.xyz), uint(m));
    return vec4(asg_shade_asg(hit, o), 1.0);
}

#endif

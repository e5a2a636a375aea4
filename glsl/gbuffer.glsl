// shade_gbuffer: one G-buffer texel shaded by shade_asg (shading.glsl), shared by the library's
// G-buffer pass (gbuffer.comp) and a host's forward fragment shader (engine_forward.frag). Include
// after shading.glsl (whose buffers and constants the includer declares, see gbuffer.comp).
#ifndef ASG_GBUFFER_GLSL
#define ASG_GBUFFER_GLSL

// One G-buffer texel shaded for the eye at `eye`: shade_asg at the stored position with the frame
// tangent_frame(normalize(n), tangent) and o = normalize(eye - position). Returns (RGB, 1), or
// (0, 0, 0, 0) for no surface (w < 0) and (0, 0, 0, -1) for a material index >= materials.
// Rust twin: render::gbuffer::shade_gbuffer.
vec4 shade_gbuffer(vec4 normal_material, vec4 tangent, vec4 position, vec3 eye, uint materials) {
    float m = normal_material.w;
    if (!(m >= 0.0)) {
        return vec4(0.0);
    }
    if (m >= float(materials)) {
        return vec4(0.0, 0.0, 0.0, -1.0);
    }
    vec3 n = normalize(normal_material.xyz);
    vec3 o = normalize(eye - position.xyz);
    Hit hit = Hit(true, 0.0, position.xyz, tangent_frame(n, tangent.xyz), uint(m));
    return vec4(shade_asg(hit, o), 1.0);
}

#endif

// Buffer layouts of the shading (std430): the twins of the #[repr(C)] structs in
// src/render/raytrace.rs, the shading methods, and the declarations a shader that shades makes
// (ASG_SHADING_CONSTANTS, used by asg_library.glsl). Data layout only; the functions are in
// shading.glsl. Names: types Asg<Name>, constants and macros ASG_<NAME> (asg_library.glsl).
#ifndef ASG_SHADING_LAYOUT_GLSL
#define ASG_SHADING_LAYOUT_GLSL

// The most NDF lobes per material (GGX fits have 1 to 4): src/render/raytrace.rs LOBE_COUNT_MAX.
#define ASG_LOBE_COUNT_MAX 4

// Camera basis (src/render/trace.rs CameraBasis; xyz used) and (width, height, objects, 0).
struct AsgShadeHeader {
    vec4 eye;
    vec4 forward;
    vec4 right;
    vec4 up;
    uvec4 size;
};

const uint ASG_OBJECT_SPHERE = 0u;
const uint ASG_OBJECT_PLANE = 1u;

// info = (kind, material, 0, 0); sphere: a = (center, radius), b = (tangent axis, 0);
// plane: a = (point, 0), b = (unit normal, 0), c = (tangent or 0, 0).
struct AsgObjectPacked {
    uvec4 info;
    vec4 a;
    vec4 b;
    vec4 c;
};

const uint ASG_NDF_ASHIKHMIN_SHIRLEY = 0u;
const uint ASG_NDF_BECKMANN = 1u;
const uint ASG_NDF_GGX = 2u;

const uint ASG_MATERIAL_FRESNEL = 1u;
const uint ASG_MATERIAL_SHADOWING = 2u;

// diffuse/specular/fresnel: RGB (fresnel = Schlick F0); params = the model's (n_u, n_v) or
// (alpha_x, alpha_y); info = (model, flags, lobe count, 0); lobes[j] = (lambda, mu, log c, 0) in
// the local frame [t, b, n] (src/render/shade.rs Prepared::lobes).
struct AsgMaterialPacked {
    vec4 diffuse;
    vec4 specular;
    vec4 fresnel;
    vec4 params;
    uvec4 info;
    vec4 lobes[ASG_LOBE_COUNT_MAX];
};

// An RGB SG c_k exp(2 nu (v.p - 1)): p_nu = (p, nu), log_c = (log c_R, log c_G, log c_B, 0)
// (src/render/sgfit.rs RgbSg; a zero channel is packed as a huge negative log c).
struct AsgRgbSgPacked {
    vec4 p_nu;
    vec4 log_c;
};

// A directional light (src/render/scene.rs Light): unit direction towards it, RGB radiance.
struct AsgLightPacked {
    vec4 direction;
    vec4 radiance;
};

// The shading methods with a GPU kernel, the values of ASG_METHOD: ASG_METHOD_<NAME> is the value
// in the table of src/render/method.rs ShadingMethod (tests/render.rs checks them).
const uint ASG_METHOD_PAPER = 0u;
const uint ASG_METHOD_CUBATURE = 1u;
const uint ASG_METHOD_FAST = 2u;

// The specialization constants of the shading, by constant id (render::features::ShadeConstant, render::gbuffer::GbufferPass::specialization; ids 0 and 1 are a compute
// kernel's workgroup size): 2 ASG_ANISOTROPIC, 3 ASG_WARP_CROSS (full warp, else no Eq. 10),
// 4 ASG_FRESNEL, 5 ASG_SHADOWING, 6 ASG_DIFFUSE, 7 ASG_HAS_AS, 8 ASG_HAS_MICROFACET,
// 9 ASG_SG_COUNT, 10 ASG_LIGHT_COUNT, 11 ASG_LOBE_COUNT (loop bounds), 12 ASG_METHOD,
// 13 ASG_PIXEL_CULL (cubature: skip a lobe whose bound is at most this fraction of the running
// total; 0 = off). A feature that is off is folded away when the pipeline is specialised.
#define ASG_SHADING_CONSTANTS \
    layout(constant_id = 2) const bool ASG_ANISOTROPIC = true; \
    layout(constant_id = 3) const bool ASG_WARP_CROSS = true; \
    layout(constant_id = 4) const bool ASG_FRESNEL = true; \
    layout(constant_id = 5) const bool ASG_SHADOWING = true; \
    layout(constant_id = 6) const bool ASG_DIFFUSE = true; \
    layout(constant_id = 7) const bool ASG_HAS_AS = true; \
    layout(constant_id = 8) const bool ASG_HAS_MICROFACET = true; \
    layout(constant_id = 9) const uint ASG_SG_COUNT = 1u; \
    layout(constant_id = 10) const uint ASG_LIGHT_COUNT = 0u; \
    layout(constant_id = 11) const uint ASG_LOBE_COUNT = 1u; \
    layout(constant_id = 12) const uint ASG_METHOD = ASG_METHOD_PAPER; \
    layout(constant_id = 13) const float ASG_PIXEL_CULL = 0.0;

#endif

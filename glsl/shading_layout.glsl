// Buffer layouts of the shading kernel (std430): the twins of the #[repr(C)] structs in
// src/render/gpu.rs. Data layout only; the functions are in shading.glsl.
#ifndef ASG_SHADING_LAYOUT_GLSL
#define ASG_SHADING_LAYOUT_GLSL

// The most NDF lobes per material (GGX fits have 1 to 4): src/render/gpu.rs LOBE_COUNT_MAX.
#define LOBE_COUNT_MAX 4

// Camera basis (src/render/trace.rs CameraBasis; xyz used) and (width, height, objects, 0).
struct ShadeHeader {
    vec4 eye;
    vec4 forward;
    vec4 right;
    vec4 up;
    uvec4 size;
};

const uint OBJECT_SPHERE = 0u;
const uint OBJECT_PLANE = 1u;

// info = (kind, material, 0, 0); sphere: a = (center, radius), b = (tangent axis, 0);
// plane: a = (point, 0), b = (unit normal, 0), c = (tangent or 0, 0).
struct ObjectPacked {
    uvec4 info;
    vec4 a;
    vec4 b;
    vec4 c;
};

const uint NDF_ASHIKHMIN_SHIRLEY = 0u;
const uint NDF_BECKMANN = 1u;
const uint NDF_GGX = 2u;

const uint MATERIAL_FRESNEL = 1u;
const uint MATERIAL_SHADOWING = 2u;

// diffuse/specular/fresnel: RGB (fresnel = Schlick F0); params = the model's (n_u, n_v) or
// (alpha_x, alpha_y); info = (model, flags, lobe count, 0); lobes[j] = (lambda, mu, log c, 0) in
// the local frame [t, b, n] (src/render/shade.rs Prepared::lobes).
struct MaterialPacked {
    vec4 diffuse;
    vec4 specular;
    vec4 fresnel;
    vec4 params;
    uvec4 info;
    vec4 lobes[LOBE_COUNT_MAX];
};

// An RGB SG c_k exp(2 nu (v.p - 1)): p_nu = (p, nu), log_c = (log c_R, log c_G, log c_B, 0)
// (src/render/sgfit.rs RgbSg; a zero channel is packed as a huge negative log c).
struct RgbSgPacked {
    vec4 p_nu;
    vec4 log_c;
};

// A directional light (src/render/scene.rs Light): unit direction towards it, RGB radiance.
struct LightPacked {
    vec4 direction;
    vec4 radiance;
};

#endif

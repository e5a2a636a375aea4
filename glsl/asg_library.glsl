// The ASG library for a host's own shaders (fragment, compute, ...): the entry point.
//
// Define where the library's three tables are bound, then include this file:
//
//     #define ASG_TABLES_SET 0      // the descriptor set of the tables
//     #define ASG_TABLES_BINDING 0  // bindings ASG_TABLES_BINDING, + 1, + 2 of that set
//     #include "asg_library.glsl"
//
// It declares the shading's specialization constants (ASG_SHADING_CONSTANTS, shading_layout.glsl:
// constant ids 2 to 13) and the std430 tables, readonly: AsgMaterialPacked asg_materials[],
// AsgRgbSgPacked asg_sgs[] and AsgLightPacked asg_lights[] (blocks AsgMaterials, AsgSgs,
// AsgLights). The host binds render::gbuffer::GbufferPass::tables() there and specialises its
// pipeline with GbufferPass::specialization(). Then
//
//     vec4 asg_shade_gbuffer(vec4 normal_material, vec4 tangent, vec4 position, vec3 eye,
//                            uint material_count)
//
// (gbuffer.glsl) shades one surface point as the library's G-buffer pass (gbuffer.comp) does,
// bit for bit on lavapipe; the shading function asg_shade_asg (shading.glsl) and every operator
// (asg.glsl, warp.glsl: asg_eval, asg_product, asg_convolve, asg_inner_asg_sg, asg_integral,
// asg_warp, ...) are there too. A shader that wants only the operators, without tables or
// constants, includes "asg.glsl" and "warp.glsl" instead: they need no declarations.
//
// Finding the files: the Rust crate's asg::glsl::DIR (an include path) or asg::glsl::source(name)
// (the text, for shaderc's include callback); includes are by bare file name.
//
// Names, in every file of the library: functions asg_<name>, whose Rust twin is the
// <module>::<name> that the function's comment names (a Rust name that already begins with asg
// keeps it: asg_eval is math::lobe::asg_eval, asg_zero is math::lobe::Asg::zero); types
// Asg<Name> for the Rust type <Name> (AsgSg is math::lobe::Sg, AsgRgbSg render::sgfit::RgbSg,
// AsgHit render::trace::Hit; Asg itself is math::lobe::Asg); constants and macros ASG_<NAME>
// (ASG_GRAZING_EPSILON is math::warp::GRAZING_EPSILON). Every file is include-guarded
// (#ifndef ASG_<FILE>_GLSL), so a shader may include several, in any order, more than once.
// Every other name is the host's.
#ifndef ASG_LIBRARY_GLSL
#define ASG_LIBRARY_GLSL

#if !defined(ASG_TABLES_SET) || !defined(ASG_TABLES_BINDING)
#error "asg_library.glsl: define ASG_TABLES_SET and ASG_TABLES_BINDING (the tables) first"
#endif

#include "shading_layout.glsl"

ASG_SHADING_CONSTANTS

layout(std430, set = ASG_TABLES_SET, binding = ASG_TABLES_BINDING) readonly buffer AsgMaterials {
    AsgMaterialPacked asg_materials[];
};
layout(std430, set = ASG_TABLES_SET, binding = ASG_TABLES_BINDING + 1) readonly buffer AsgSgs {
    AsgRgbSgPacked asg_sgs[];
};
layout(std430, set = ASG_TABLES_SET, binding = ASG_TABLES_BINDING + 2) readonly buffer AsgLights {
    AsgLightPacked asg_lights[];
};

#include "gbuffer.glsl"

#endif

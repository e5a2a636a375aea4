//! The crate's GLSL as a library for a host's own shaders: the ASG operators, the NDF lobes, the
//! warp, the inner products and the shading function, as includable files (the sources of the
//! crate's own kernels, not copies).
//!
//! # The entry point
//!
//! A host shader (fragment, compute, ...) defines where the library's three tables are bound and
//! includes `asg_library.glsl`:
//!
//! ```glsl
//! #define ASG_TABLES_SET 0      // the descriptor set of the tables
//! #define ASG_TABLES_BINDING 0  // bindings 0, 1, 2: materials, SG lobes, lights
//! #include "asg_library.glsl"
//! ```
//!
//! That declares the shading's specialization constants (ids 2 to 13, `ASG_SHADING_CONSTANTS`
//! in `shading_layout.glsl`) and the std430 tables `asg_materials[]`, `asg_sgs[]`,
//! `asg_lights[]`. The host binds the pass's tables there
//! (`render::gbuffer::GbufferPass::write_tables`, feature `render`) and specialises its pipeline
//! with `GbufferPass::specialization`; then
//! `vec4 asg_shade_gbuffer(vec4 normal_material, vec4 tangent, vec4 position, vec3 eye, uint
//! material_count)` shades a surface point exactly as the library's G-buffer pass does
//! (`examples/engine.rs`'s forward path: bit for bit on lavapipe). A shader that needs only the
//! operators (`asg_eval`, `asg_product`, `asg_convolve`, `asg_inner_asg_sg`, `asg_integral`,
//! `asg_warp`, ...) includes `asg.glsl` and `warp.glsl`, which need no declarations. Each file's
//! header says what it holds.
//!
//! # Names
//!
//! Every name the library defines carries its prefix, so that it cannot clash with the host's:
//! functions `asg_<name>`, types `Asg<Name>`, constants and macros `ASG_<NAME>`, the tables'
//! blocks `AsgMaterials`, `AsgSgs`, `AsgLights`. A function's Rust twin is the `<name>` without
//! the prefix, in the module its comment names (`asg_warp` is [`crate::math::warp::warp`],
//! `asg_shade_gbuffer` is `render::gbuffer::shade_gbuffer`); a Rust name that already begins
//! with `asg` keeps it (`asg_eval` is [`crate::math::lobe::asg_eval`], `asg_zero` is
//! `Asg::zero`). Types likewise (`AsgSg` is [`crate::math::Sg`], `AsgRgbSg` is
//! `render::sgfit::RgbSg`; `Asg` is [`crate::math::Asg`]). Every file is include-guarded
//! (`#ifndef ASG_<FILE>_GLSL`): a shader may include several, in any order, more than once.
//!
//! # Finding the files
//!
//! Includes are by bare file name (`#include "asg_library.glsl"`). A host's build either adds
//! [`DIR`] to its compiler's include path (`glslc -I`), or serves [`source`] from shaderc's
//! include callback (no file system access; what `tests/glsl_library.rs` does at test time):
//!
//! ```
//! let host_shader = r#"#version 450
//! #define ASG_TABLES_SET 0
//! #define ASG_TABLES_BINDING 0
//! #include "asg_library.glsl"
//! layout(location = 0) in vec3 position;
//! layout(location = 1) in vec3 normal;
//! layout(location = 2) in vec3 tangent;
//! layout(push_constant) uniform Frame { vec4 eye; uvec4 info; } frame;
//! layout(location = 0) out vec4 radiance;
//! void main() {
//!     radiance = asg_shade_gbuffer(vec4(normal, float(frame.info.y)), vec4(tangent, 0.0),
//!                                  vec4(position, 1.0), frame.eye.xyz, frame.info.x);
//! }
//! "#;
//! let compiler = shaderc::Compiler::new().unwrap();
//! let mut options = shaderc::CompileOptions::new().unwrap();
//! options.set_target_env(shaderc::TargetEnv::Vulkan, shaderc::EnvVersion::Vulkan1_1 as u32);
//! options.set_include_callback(|name, _, _, _| {
//!     let content = asg::glsl::source(name).ok_or(format!("no library file {name}"))?;
//!     Ok(shaderc::ResolvedInclude {
//!         resolved_name: name.to_string(),
//!         content: content.to_string(),
//!     })
//! });
//! let spirv = compiler
//!     .compile_into_spirv(host_shader, shaderc::ShaderKind::Fragment, "host.frag", "main",
//!                         Some(&options))
//!     .unwrap();
//! assert!(spirv.len() > 1000);
//! ```

/// The absolute path of the crate's `glsl/` directory (an include path for a host's shader
/// compiler). Valid where the crate's sources are, e.g. in a host's `build.rs` with `asg` as a
/// build-dependency; a binary shipped elsewhere uses [`source`] instead.
pub const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/glsl");

/// The entry point a host's shader includes (module docs).
pub const ENTRY: &str = "asg_library.glsl";

/// Every includable file, `(file name, text)`: the host library (`asg_library.glsl` and what it
/// includes), the bulk kernels' buffer layouts (`layout.glsl`) and the ray tracer of the main job
/// (`trace.glsl`). The kernels themselves (`*.comp`, `*.frag`, `*.vert`) are not includes.
pub const FILES: &[(&str, &str)] = &[
    ("asg.glsl", include_str!("../glsl/asg.glsl")),
    ("asg_library.glsl", include_str!("../glsl/asg_library.glsl")),
    ("fast.glsl", include_str!("../glsl/fast.glsl")),
    ("gbuffer.glsl", include_str!("../glsl/gbuffer.glsl")),
    ("inner.glsl", include_str!("../glsl/inner.glsl")),
    ("integral.glsl", include_str!("../glsl/integral.glsl")),
    ("layout.glsl", include_str!("../glsl/layout.glsl")),
    ("product.glsl", include_str!("../glsl/product.glsl")),
    ("shading.glsl", include_str!("../glsl/shading.glsl")),
    (
        "shading_layout.glsl",
        include_str!("../glsl/shading_layout.glsl"),
    ),
    ("trace.glsl", include_str!("../glsl/trace.glsl")),
    ("warp.glsl", include_str!("../glsl/warp.glsl")),
];

/// The text of the include `name` (a bare file name as in `#include "asg.glsl"`, as [`FILES`]
/// lists them), or `None` for a name the library does not have.
pub fn source(name: &str) -> Option<&'static str> {
    FILES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, text)| *text)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`FILES`] is the directory's includes, each with the text on disk, and every include
    /// named in a file is one of them.
    #[test]
    fn files_are_every_include_in_the_directory() {
        let mut on_disk: Vec<String> = std::fs::read_dir(DIR)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .filter(|n| n.ends_with(".glsl"))
            .collect();
        on_disk.sort();
        let listed: Vec<&str> = FILES.iter().map(|(n, _)| *n).collect();
        assert_eq!(on_disk, listed);
        for (name, text) in FILES {
            let disk = std::fs::read_to_string(format!("{DIR}/{name}")).unwrap();
            assert_eq!(&disk, text, "{name}");
            let stem = name.trim_end_matches(".glsl");
            let stem = stem.strip_prefix("asg_").unwrap_or(stem).to_uppercase();
            let guard = match stem.as_str() {
                "ASG" => "#ifndef ASG_GLSL".to_string(),
                _ => format!("#ifndef ASG_{stem}_GLSL"),
            };
            assert!(text.contains(&guard), "{name} has no include guard {guard}");
            for line in text.lines().filter(|l| l.starts_with("#include")) {
                let inc = line.split('"').nth(1).unwrap();
                assert!(source(inc).is_some(), "{name} includes {inc}, not in FILES");
            }
        }
        assert!(source(ENTRY).is_some());
        assert!(source("shade.comp").is_none() && source("nope.glsl").is_none());
    }

    /// `ASG_F32_MAX` of `asg.glsl` is Rust's `f32::MAX`, and no kernel or include writes the
    /// maximum as a literal of its own.
    #[test]
    fn f32_max_is_named_once() {
        let decl = "const float ASG_F32_MAX = ";
        let text = source("asg.glsl").unwrap();
        let line = text.lines().find(|l| l.starts_with(decl)).unwrap();
        let value: f32 = line[decl.len()..].trim_end_matches(';').parse().unwrap();
        assert_eq!(value, f32::MAX);
        for e in std::fs::read_dir(DIR).unwrap() {
            let path = e.unwrap().path();
            let text = std::fs::read_to_string(&path).unwrap();
            for literal in ["3.4e38", "3.40282e38", "3.4028235e38"] {
                let n = text.matches(literal).count();
                let own = usize::from(path.ends_with("asg.glsl") && literal == "3.4028235e38");
                assert_eq!(n, own, "{} writes {literal}", path.display());
            }
        }
    }
}

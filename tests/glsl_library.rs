//! The GLSL library for a host's own shaders (`asg::glsl`): a host-style fragment shader,
//! compiled here at test time by shaderc with the include callback serving
//! [`asg::glsl::source`] (not by build.rs, not from the file system), shades the engine
//! example's sphere (`examples/engine.rs`, its forward path) and is compared on the same pixels
//! with the library's compute pass (`render::gbuffer::GbufferPass`).
//!
//! The host shader first declares its own names, the very ones the library used before its
//! `asg_` / `Asg` / `ASG_` prefix (`Sg`, `Hit`, `warp`, `integral`, `background`, `materials`,
//! `FRESNEL`, ...): a name the library still defined unprefixed would be a compile error. It
//! includes the entry point and, again, two of its files (include guards).
//!
//! Without a Vulkan device the device test prints `SKIP: ...` and passes, unless `CI` is set or
//! `ASG_REQUIRE_GPU=1`; the compile tests need no device.
#![cfg(all(feature = "loader", feature = "render"))]

use std::cell::RefCell;
use std::rc::Rc;

#[allow(dead_code)] // the example's `main` is not called here
#[path = "../examples/engine.rs"]
mod engine;

mod common_gpu;
use common_gpu::{gpu_required, require_host_validation};

/// The host's shader: its own names, then the library, then its forward shading. `EYE_OFFSET`
/// is replaced by the eye's offset (zero, or a nudge for the check that the comparison can fail).
const HOST_SHADER: &str = r#"#version 450
// A host's names first: common unprefixed names the library must not define.
struct Sg { vec3 axis; float sharpness; };
struct RgbSg { vec3 axis; };
struct Hit { float t; };
struct MaterialPacked { vec4 albedo; };
const bool FRESNEL = false;
const uint METHOD = 7u;
const uint SG_COUNT = 3u;
const float GRAZING_EPSILON = 0.5;
vec4 materials[2];
float lights = 1.0;
uint sgs = 0u;
float warp(float x) { return 2.0 * x; }
float integral(float x) { return x; }
float product(float a, float b) { return a * b; }
vec3 background(vec3 d) { return d; }
float hypot(float a) { return a; }
float log1p(float x) { return x; }
vec3 tangent_frame(vec3 n) { return n; }
vec4 shade_gbuffer(vec4 a) { return a; }
vec3 shade_asg(vec3 a) { return a; }

// The library: its tables at bindings 0, 1, 2 of set 0, then two of its files again.
#define ASG_TABLES_SET 0
#define ASG_TABLES_BINDING 0
#include "asg_library.glsl"
#include "asg.glsl"
#include "warp.glsl"

layout(location = 0) in vec3 world_position;
layout(location = 1) in vec3 world_normal;
layout(location = 2) in vec3 world_tangent;
layout(push_constant) uniform Draw {
    mat4 view_proj;
    vec4 material;
    vec4 eye;
    uvec4 info;
} draw;
layout(location = 0) out vec4 out_radiance;

void main() {
    Hit hit = Hit(lights);
    vec3 eye = draw.eye.xyz + EYE_OFFSET;
    out_radiance = asg_shade_gbuffer(vec4(normalize(world_normal), draw.material.x),
                                     vec4(world_tangent, 0.0), vec4(world_position, 1.0), eye,
                                     draw.info.x) * hit.t;
}
"#;

/// Compiles `source` as a fragment or compute shader with the library served from
/// [`asg::glsl::source`]; returns the SPIR-V and the names the include callback was asked for.
fn compile(
    source: &str,
    kind: shaderc::ShaderKind,
) -> Result<(Vec<u32>, Vec<String>), shaderc::Error> {
    let compiler = shaderc::Compiler::new().expect("shaderc compiler");
    let mut options = shaderc::CompileOptions::new().expect("shaderc options");
    options.set_target_env(
        shaderc::TargetEnv::Vulkan,
        shaderc::EnvVersion::Vulkan1_1 as u32,
    );
    options.set_warnings_as_errors();
    let asked = Rc::new(RefCell::new(Vec::new()));
    let log = Rc::clone(&asked);
    options.set_include_callback(move |name, _, includer, _| {
        log.borrow_mut().push(name.to_string());
        let content = asg::glsl::source(name)
            .ok_or_else(|| format!("{includer}: the library has no {name}"))?;
        Ok(shaderc::ResolvedInclude {
            resolved_name: name.to_string(),
            content: content.to_string(),
        })
    });
    let artifact =
        compiler.compile_into_spirv(source, kind, "host.glsl", "main", Some(&options))?;
    drop(options);
    let names = asked.borrow().clone();
    Ok((artifact.as_binary().to_vec(), names))
}

fn host_shader(eye_offset: [f32; 3]) -> Vec<u32> {
    let offset = format!(
        "vec3({:?}, {:?}, {:?})",
        eye_offset[0], eye_offset[1], eye_offset[2]
    );
    let source = HOST_SHADER.replace("EYE_OFFSET", &offset);
    let (spirv, asked) = compile(&source, shaderc::ShaderKind::Fragment)
        .unwrap_or_else(|e| panic!("the host shader does not compile: {e}"));
    for file in [
        "asg_library.glsl",
        "gbuffer.glsl",
        "shading.glsl",
        "fast.glsl",
        "warp.glsl",
    ] {
        assert!(
            asked.iter().any(|a| a == file),
            "{file} not included: {asked:?}"
        );
    }
    spirv
}

/// Runs the engine with the host's shader as its forward path, or `None` (skip) without a
/// device unless one is required.
fn run(name: &str, frames: usize, forward_frag: Vec<u32>) -> Option<engine::Summary> {
    let opts = engine::Options {
        frames,
        forward_frag: Some(forward_frag),
        ..engine::Options::default()
    };
    match engine::run(&opts) {
        Ok(s) => Some(s),
        Err(e) if !gpu_required() && e.downcast_ref::<engine::NoDevice>().is_some() => {
            eprintln!("SKIP {name}: {e} (set CI=true or ASG_REQUIRE_GPU=1 to fail)");
            None
        }
        Err(e) => panic!("{name}: engine failed: {e:#}"),
    }
}

/// The host's shader, compiled here, against the library's compute pass on the pixels both
/// shade, over three frames (the light and material update before frame 2 included: the
/// host's pipeline is built once, the tables rebound). Measured on lavapipe: equal bit for bit
/// on every pixel (5083, 5109, 5109 pixels; relative difference 0); the bound 1e-6 allows a
/// driver to compile the fragment stage's float code differently. From below: the same shader
/// with the eye nudged by 0.05 (about 1 % of its distance) differs by far more than the bound
/// (measured 6.8e-2, 1 of 5083 pixels identical), so the comparison sees a shader that does not
/// compute what the pass computes.
#[test]
fn host_shader_compiled_at_test_time_matches_the_compute_pass() {
    let Some(s) = run("host shader", 3, host_shader([0.0; 3])) else {
        return;
    };
    require_host_validation(s.validation, &s.validation_messages);
    for (k, f) in s.frames.iter().enumerate() {
        let fw = &f.forward;
        eprintln!("frame {k}: host shader vs compute pass {fw:?}");
        assert!(fw.pixels > 1000, "frame {k}: {fw:?}");
        assert_eq!(fw.mismatches, 0, "frame {k}: {fw:?}");
        assert!(fw.rel <= 1e-6, "frame {k}: {fw:?}");
        assert!(
            fw.identical * 10 >= fw.pixels * 9,
            "frame {k}: fewer than 90 % identical: {fw:?}"
        );
        assert_eq!(f.pipelines_created, 1, "frame {k}");
    }
    let Some(nudged) = run("nudged host shader", 1, host_shader([0.0, 0.05, 0.0])) else {
        return;
    };
    require_host_validation(nudged.validation, &nudged.validation_messages);
    let fw = &nudged.frames[0].forward;
    eprintln!("nudged eye: {fw:?}");
    assert!(fw.rel > 1e-3, "a nudged eye went unnoticed: {fw:?}");
}

/// A compute shader that uses only the operators includes `asg.glsl` and `warp.glsl` without
/// any declaration; the entry point without its defines fails with a message that says what to
/// define; a name the library does not have fails in the callback.
#[test]
fn operators_need_no_declarations_and_the_entry_point_says_what_it_needs() {
    let ops = r#"#version 450
layout(local_size_x = 1) in;
#include "asg.glsl"
#include "warp.glsl"
layout(std430, binding = 0) buffer Out { float values[]; };
void main() {
    Asg g = Asg(vec3(1, 0, 0), vec3(0, 1, 0), vec3(0, 0, 1), 4.0, 2.0, 0.0);
    Asg w = asg_warp(g, normalize(vec3(0.3, 0.0, 1.0)), ASG_WARP_FULL);
    values[0] = asg_eval(w, w.z) + asg_integral(g, ASG_INTEGRAL_EXACT);
}
"#;
    let (spirv, asked) = compile(ops, shaderc::ShaderKind::Compute).expect("operators compile");
    assert!(spirv.len() > 100);
    assert!(!asked.iter().any(|a| a == "shading.glsl"), "{asked:?}");

    let bare = "#version 450\n#include \"asg_library.glsl\"\nvoid main() {}\n";
    let e = compile(bare, shaderc::ShaderKind::Fragment)
        .expect_err("the entry point without its defines compiled");
    assert!(e.to_string().contains("define ASG_TABLES_SET"), "{e}");

    let missing = "#version 450\n#include \"no_such.glsl\"\nvoid main() {}\n";
    let e =
        compile(missing, shaderc::ShaderKind::Fragment).expect_err("a missing include compiled");
    assert!(e.to_string().contains("no no_such.glsl"), "{e}");
}

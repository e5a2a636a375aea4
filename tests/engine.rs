//! The engine example (`examples/engine.rs`) as a test: a host with its own instance and device
//! rasterises a G-buffer, records the library's shading pass (`render::gbuffer`) and a tonemap
//! into its own command buffer, frame after frame, with the validation and synchronization
//! validation layers on (`ASG_VALIDATION=1`).
//!
//! Asserts: zero validation messages (destruction included: a leaked object would be reported
//! when the host destroys its device); every frame's radiance within the parity bound of the f64
//! CPU shading of the same G-buffer read back; the light and material update between frames 1
//! and 2 (same camera, same G-buffer) changes the image as the CPU twin with the new inputs
//! predicts, not as with the old ones, with no new pipeline; a resized G-buffer is rebound
//! without a new pipeline; small tiles give the same image bit for bit; bad updates are rejected
//! with typed errors and leave the pass as it was; a forward fragment shader that includes the
//! library's GLSL gives the compute pass's values on the same pixels; the pass shading by the
//! cubature method stays within its (measured, wide: see PARITY_CUBATURE) bound of the CPU twin.
//!
//! Without a Vulkan device the tests print `SKIP: ...` and pass, unless `CI` is set or
//! `ASG_REQUIRE_GPU=1`: then a missing device fails them.
#![cfg(all(feature = "loader", feature = "render"))]

use asg::render::method::ShadingMethod;
use std::sync::OnceLock;

#[allow(dead_code)] // the example's `main` is not called here
#[path = "../examples/engine.rs"]
mod engine;

mod common_gpu;
use common_gpu::{gpu_required, require_host_validation};

/// Parity bound of the device's radiance against the CPU twin, relative, per channel above 1e-3
/// of the frame's brightest value, at 256 × 192. Measured on lavapipe: at most 4.9e-6 over the
/// four frames (f32 warp, inner products and normalisations against f64 on the same f32
/// G-buffer; the sharpest lobe is the sun's SG, ν = 200), 2.4e-6 on grazing pixels
/// (`n·o < engine::GRAZING`). Against a target of 1e-4: At 1920 × 1080 the non-grazing
/// pixels stay at 8.3e-6 but the 1.4M covered pixels include silhouette texels with
/// `n·o ≈ 4e-5`, where the `1/(n·o)` factors turn the f32 rounding of `n` and `o` into 1.7e-3:
/// the conditioning of the shading there, not a difference between the two codes.
const PARITY_REL: f64 = 2e-5;
/// The worst error over every channel of covered pixels, relative to the brightest value:
/// measured at most 2.0e-6.
const PARITY_ABS: f64 = 1e-5;
/// Below this the comparison would be of the device with itself (f32 against f64 always
/// differs somewhere).
const PARITY_FLOOR: f64 = 1e-8;
/// Parity bound of the cubature method on the G-buffer path (same measure as PARITY_REL),
/// and on grazing pixels: measured on lavapipe at 256 × 192 1.64e-3 (9.7e-2 grazing, 4.7e-3 of
/// the brightest value absolute), far above the paper method's 4.9e-6. Not the rounding of the
/// G-buffer: the f64 twin moves by at most 1.5e-5 when each input is moved by up to 4 f32 ulps.
/// It is the f32 search of the cubature (`asg_cubature_specular`: Newton steps on
/// finite differences of the guide, whose slopes reach `1/(n·o)` at grazing views) placing its
/// nodes elsewhere, where the rule is not converged: at the worst pixels the f64 cubature itself
/// is 0.9 % (non-grazing) and 11 % (grazing, GGX 0.12 × 0.4 under the ν = 200 sun) off the
/// reference. A regression beyond it fails.
const PARITY_CUBATURE: f64 = 4e-3;
const PARITY_CUBATURE_GRAZING: f64 = 0.15;

fn require_validation(s: &engine::Summary) {
    require_host_validation(s.validation, &s.validation_messages);
}

/// Runs the engine, or `None` (skip) without a device unless one is required.
fn run(name: &str, opts: &engine::Options) -> Option<engine::Summary> {
    match engine::run(opts) {
        Ok(s) => Some(s),
        Err(e) if !gpu_required() && e.downcast_ref::<engine::NoDevice>().is_some() => {
            eprintln!("SKIP {name}: {e} (set CI=true or ASG_REQUIRE_GPU=1 to fail)");
            None
        }
        Err(e) => panic!("{name}: engine failed: {e:#}"),
    }
}

/// The default run (4 frames at 256 × 192, the last one resized to 200 × 150), shared by the
/// tests below.
fn default_run() -> Option<&'static engine::Summary> {
    static RUN: OnceLock<Option<engine::Summary>> = OnceLock::new();
    RUN.get_or_init(|| {
        let opts = engine::Options {
            resize_last: Some((200, 150)),
            out_dir: Some(std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("engine")),
            ray_traced_baseline: true,
            ..engine::Options::default()
        };
        let s = run("engine default run", &opts)?;
        for (k, f) in s.frames.iter().enumerate() {
            eprintln!("engine frame {k}: {f:?}");
        }
        Some(s)
    })
    .as_ref()
}

/// The example's command line: with no arguments the options are [`engine::Options::default`]'s
/// (but for the output folder); each flag lands in its option; a method the pass cannot run and
/// a bad size are refused with messages that say why. (No device needed.)
#[test]
fn command_line_sets_the_options_and_refuses_with_reasons() {
    use clap::Parser;
    let parse = |args: &[&str]| {
        engine::Args::try_parse_from(std::iter::once("engine").chain(args.iter().copied()))
            .map(engine::Options::from)
    };
    let (o, d) = (parse(&[]).unwrap(), engine::Options::default());
    assert_eq!(
        (
            o.width,
            o.height,
            o.frames,
            o.max_tile,
            o.exposure,
            o.method,
            o.vary_every
        ),
        (
            d.width,
            d.height,
            d.frames,
            d.max_tile,
            d.exposure,
            d.method,
            d.vary_every
        )
    );
    assert!(!o.ray_traced_baseline);
    let o = parse(&[
        "--size",
        "1920x1080",
        "--frames",
        "7",
        "--method",
        "cubature",
        "--vary",
        "5",
        "--ray-traced",
        "--max-tile",
        "64",
    ])
    .unwrap();
    assert_eq!(
        (
            o.width,
            o.height,
            o.frames,
            o.method,
            o.vary_every,
            o.max_tile
        ),
        (1920, 1080, 7, ShadingMethod::Cubature, 5, 64)
    );
    assert!(o.ray_traced_baseline);
    for (args, want) in [
        (
            &["--method", "reference"][..],
            "not a method of the G-buffer pass (known: ",
        ),
        (&["--method", "nope"][..], "nope: not a method"),
        (&["--size", "0x10"][..], "two positive integers"),
        (&["--size", "1920"][..], "want WxH"),
        (&["--frames", "many"][..], "many"),
    ] {
        let e = parse(args).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(e.contains(want), "{args:?}: {e}");
    }
}

#[test]
fn engine_frames_match_the_cpu_twin_with_validation_silent() {
    let Some(s) = default_run() else { return };
    require_validation(s);
    assert_eq!(s.frames.len(), 4);
    for (k, f) in s.frames.iter().enumerate() {
        let px = (f.size.0 * f.size.1) as usize;
        assert!(
            f.covered > px / 4 && f.covered < px * 19 / 20,
            "frame {k}: {} of {px} pixels covered (want meshes and background)",
            f.covered
        );
        let p = &f.parity;
        assert_eq!(p.mask_mismatches, 0, "frame {k}");
        assert!(
            p.rel <= PARITY_REL && p.rel > PARITY_FLOOR,
            "frame {k}: parity {:e} outside ({PARITY_FLOOR:e}, {PARITY_REL:e}]",
            p.rel
        );
        assert!(
            p.rel_grazing <= PARITY_REL,
            "frame {k}: {:e}",
            p.rel_grazing
        );
        assert!(p.abs <= PARITY_ABS, "frame {k}: {:e}", p.abs);
        assert_eq!(f.tonemap_mismatches, 0, "frame {k}: tonemap vs tonemap_u8");
        assert_eq!(f.pipelines_created, 1, "frame {k}");
    }
    // The camera moves between frames 0 and 1 and between 2 and 3.
    assert!(!s.frames[1].gbuffer_as_before && !s.frames[3].gbuffer_as_before);
    assert_ne!(s.first_radiance, s.radiance);
    for name in ["engine.png", "engine.exr"] {
        let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
            .join("engine")
            .join(name);
        let len = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
        assert!(len > 1000, "{} missing or empty", path.display());
    }
}

/// The forward path: a host fragment shader including the library's GLSL (`shading.glsl`,
/// `gbuffer.glsl`) with the pass's tables and specialization shades the sphere directly; on the
/// same pixels it equals the library's compute pass (measured: bit for bit on lavapipe, every
/// frame; the bound allows a driver to compile the two stages' float code differently).
#[test]
fn forward_path_matches_the_compute_pass_on_the_same_pixels() {
    let Some(s) = default_run() else { return };
    require_validation(s);
    for (k, f) in s.frames.iter().enumerate() {
        let fw = &f.forward;
        assert!(fw.pixels > 1000, "frame {k}: {fw:?}");
        assert_eq!(fw.mismatches, 0, "frame {k}: {fw:?}");
        assert!(fw.rel <= 1e-6, "frame {k}: {fw:?}");
        eprintln!("frame {k}: forward {fw:?}");
    }
}

#[test]
fn light_and_material_update_changes_the_image_as_the_cpu_twin_predicts() {
    let Some(s) = default_run() else { return };
    require_validation(s);
    let (before, after) = (
        &s.frames[engine::UPDATE_FRAME - 1],
        &s.frames[engine::UPDATE_FRAME],
    );
    // Same camera: the G-buffer is the same bit for bit, so only the update changes the image.
    assert!(after.gbuffer_as_before);
    assert!(after.parity.rel <= PARITY_REL, "{:e}", after.parity.rel);
    // Against the CPU twin with the old light and material the new image is far off (measured
    // 86 relative): the change is the update's, and the CPU predicts it.
    let stale = after
        .stale_parity
        .expect("the update frame compares with the old inputs");
    assert!(stale > 1e3 * PARITY_REL, "stale parity {stale:e}");
    assert!(before.stale_parity.is_none());
    assert_eq!((before.pipelines_created, after.pipelines_created), (1, 1));
}

#[test]
fn bad_updates_are_rejected_and_leave_the_pass_unchanged() {
    let Some(s) = default_run() else { return };
    assert_eq!(s.rejected.len(), 2);
    for (e, pipelines) in &s.rejected {
        assert!(
            matches!(e, asg::Error::InvalidInput { .. }),
            "not a typed input error: {e}"
        );
        assert_eq!(*pipelines, 1, "{e}");
    }
    let text: Vec<String> = s.rejected.iter().map(|(e, _)| e.to_string()).collect();
    assert!(text[0].contains("light"), "{}", text[0]);
    assert!(text[1].contains("material"), "{}", text[1]);
    // The frame after the rejected updates still matches the CPU twin with the good inputs.
    assert!(s.frames[engine::UPDATE_FRAME].parity.rel <= PARITY_REL);
}

#[test]
fn resized_gbuffer_is_rebound_without_a_new_pipeline() {
    let Some(s) = default_run() else { return };
    require_validation(s);
    let last = s.frames.last().unwrap();
    assert_eq!(last.size, (200, 150));
    assert_eq!(s.radiance.len(), 200 * 150);
    assert_eq!(last.pipelines_created, 1);
    assert!(last.parity.rel <= PARITY_REL && last.parity.mask_mismatches == 0);
}

#[test]
fn tiled_dispatch_gives_the_same_image() {
    let Some(whole) = default_run() else { return };
    let opts = engine::Options {
        frames: 1,
        max_tile: 24,
        ..engine::Options::default()
    };
    let Some(tiled) = run("tiled_dispatch_gives_the_same_image", &opts) else {
        return;
    };
    require_validation(&tiled);
    // 256 × 192 in 24-pixel tiles: 11 × 8 dispatches, the last column partial.
    assert_eq!(tiled.tile, [24, 24]);
    assert!(whole.tile[0] >= 256 && whole.tile[1] >= 192);
    assert_eq!(tiled.first_radiance.len(), whole.first_radiance.len());
    let same = tiled
        .first_radiance
        .iter()
        .zip(&whole.first_radiance)
        .all(|(a, b)| bytemuck::cast_slice::<f32, u32>(a) == bytemuck::cast_slice::<f32, u32>(b));
    assert!(same, "tiled and whole-image dispatches differ");
}

/// The library's timestamps of a render after the host's frames (the ray-traced baseline on the
/// host's device) lie within its wall time, and on lavapipe, where the dispatches run on the
/// host's cores and dominate the call, are most of it (a start timestamp written after the
/// dispatches, as lavapipe does without the barrier of `gpu::timing`, would give 10³–10⁴ times
/// the pixels/s of the wall time).
#[test]
fn ray_traced_device_time_is_within_its_wall_time() {
    let Some(s) = default_run() else { return };
    let (device, wall) = s
        .ray_traced_pixels_per_s
        .expect("the default run times the ray-traced kernel");
    let Some(device) = device else {
        eprintln!("ray_traced_device_time_is_within_its_wall_time: no timestamps");
        return;
    };
    eprintln!("ray-traced: {device:.3e} pixels/s by timestamps, {wall:.3e} by wall time");
    assert!(
        device >= wall,
        "device time above the wall time: {device:.3e} pixels/s by timestamps, {wall:.3e} by wall"
    );
    if s.device.contains("llvmpipe") {
        assert!(
            device < 4.0 * wall,
            "device time under a quarter of the wall time on lavapipe: {device:.3e} pixels/s by \
             timestamps, {wall:.3e} by wall"
        );
    }
}

/// The G-buffer pass shading by a per-light method (specialization constant 12 `ASG_METHOD`;
/// the pass's second pipeline, built by `set_method`) against its CPU twin (`shade_gbuffer` by
/// `render::method::Shading::shade`, f64) on the same read-back G-buffer, within `(rel,
/// grazing)`, and the forward path (specialised alike) against it. The default run shades by
/// `paper`: the methods differ on this frame (the same camera and inputs as the default run's
/// first frame), so the parity is of the method.
fn per_light_gbuffer_matches_the_cpu_twin(
    name: &str,
    method: ShadingMethod,
    (rel, grazing): (f64, f64),
) {
    let opts = engine::Options {
        frames: 1,
        method,
        ..engine::Options::default()
    };
    let Some(s) = run(name, &opts) else {
        return;
    };
    require_validation(&s);
    let f = &s.frames[0];
    eprintln!("{} frame: {f:?}", method.name());
    assert_eq!(f.pipelines_created, 2);
    assert_eq!(f.parity.mask_mismatches, 0);
    assert!(
        f.parity.rel <= rel && f.parity.rel > PARITY_FLOOR,
        "{} parity {:e} outside ({PARITY_FLOOR:e}, {rel:e}]",
        method.name(),
        f.parity.rel
    );
    assert!(
        f.parity.rel_grazing <= grazing,
        "{:e}",
        f.parity.rel_grazing
    );
    assert_eq!(f.forward.mismatches, 0, "{:?}", f.forward);
    assert!(f.forward.rel <= 1e-6, "{:?}", f.forward);
    let Some(paper) = default_run() else { return };
    let differ = paper
        .first_radiance
        .iter()
        .zip(&s.first_radiance)
        .filter(|(a, b)| a != b)
        .count();
    assert!(
        differ > s.first_radiance.len() / 10,
        "{differ} pixels differ"
    );
}

/// `cubature` on the G-buffer pass. Bounds: PARITY_CUBATURE.
#[test]
fn cubature_gbuffer_matches_the_cpu_twin() {
    per_light_gbuffer_matches_the_cpu_twin(
        "cubature_gbuffer_matches_the_cpu_twin",
        ShadingMethod::Cubature,
        (PARITY_CUBATURE, PARITY_CUBATURE_GRAZING),
    );
}

/// `fast` on the G-buffer pass: measured on lavapipe at 256 × 192 2.2e-4 (3.0e-4 grazing),
/// bound 1e-3 both (the ground's bounce light, at the antipode of the normal, is the case
/// `tests/gpu_shade_point.rs` names).
#[test]
fn fast_gbuffer_matches_the_cpu_twin() {
    per_light_gbuffer_matches_the_cpu_twin(
        "fast_gbuffer_matches_the_cpu_twin",
        ShadingMethod::Fast,
        (1e-3, 1e-3),
    );
}

/// Resident memory may grow by at most this much after the warm-up of the frame soak (the
/// driver's and the validation layer's caches settle within it).
const SOAK_RSS_MARGIN: u64 = 8 << 20;

/// Flat over time: many frames at a small size with the lights and materials changing every 5
/// frames through the pass's updates. After [`engine::WARM_UP`] frames the library's `Usage`
/// (allocations and bytes, memory blocks, buffers, descriptor pools, views, query pools,
/// pipelines) is the same after every frame, the pass built one pipeline, the resident memory
/// stays within [`SOAK_RSS_MARGIN`], every frame matches its CPU twin and the validation layer
/// is silent. `ASG_ENGINE_SOAK_FRAMES` sets the count (default 50); the long run, without the
/// layer: `ASG_VALIDATION=0 ASG_ENGINE_SOAK_FRAMES=2000 ASG_REQUIRE_GPU=1 cargo test --test
/// engine many_frames -- --nocapture` (scripts/soak.sh; the example alike:
/// `--frames 2000 --size 32x24 --vary 5`).
#[test]
fn many_frames_leave_device_and_host_memory_flat() {
    let frames = std::env::var("ASG_ENGINE_SOAK_FRAMES")
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(50);
    let opts = engine::Options {
        width: 32,
        height: 24,
        frames,
        vary_every: 5,
        ..engine::Options::default()
    };
    let Some(s) = run("many_frames_leave_device_and_host_memory_flat", &opts) else {
        return;
    };
    require_validation(&s);
    assert_eq!(s.frames.len(), frames);
    let base = &s.frames[engine::WARM_UP];
    assert!(base.usage.allocations >= 3, "{:?}", base.usage);
    for (k, f) in s.frames.iter().enumerate() {
        assert_eq!(f.pipelines_created, 1, "frame {k}");
        assert_eq!(f.parity.mask_mismatches, 0, "frame {k}");
        assert!(f.parity.rel <= PARITY_REL, "frame {k}: {:e}", f.parity.rel);
        if k > engine::WARM_UP {
            assert_eq!(f.usage, base.usage, "frame {k}: usage moved");
        }
        if k > engine::UPDATE_FRAME && k % 5 == 0 {
            // The update changed the image as the CPU twin predicts.
            let stale = f.stale_parity.expect("an update frame");
            assert!(stale > 10.0 * PARITY_REL, "frame {k}: stale {stale:e}");
        }
    }
    if let Some(b) = base.resident {
        let max = s.frames[engine::WARM_UP..]
            .iter()
            .filter_map(|f| f.resident)
            .max()
            .unwrap_or(b);
        eprintln!(
            "engine soak: {frames} frames; usage flat {:?}; resident {:.1} MiB after frame {}, \
             at most {:.1} MiB",
            base.usage,
            b as f64 / 1048576.0,
            engine::WARM_UP,
            max as f64 / 1048576.0
        );
        // Resident memory is the process's: in the suite the other tests of this binary run
        // in parallel threads and allocate meanwhile (seen: +10.7 MiB), so the bound holds only
        // for the long run, which runs this test alone (`ASG_ENGINE_SOAK_FRAMES=2000 cargo test
        // --test engine many_frames`); `Usage` above is checked exactly either way.
        if std::env::var_os("ASG_ENGINE_SOAK_FRAMES").is_some() {
            assert!(
                max <= b + SOAK_RSS_MARGIN,
                "resident grew from {b} to {max}"
            );
        }
    }
}

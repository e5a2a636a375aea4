//! The shading kernel (`glsl/shade.comp`, `asg::render::raytrace::render_gpu`) against its CPU twin
//! (`render::render_cpu`: `trace::intersect` + `shade::shade_asg` in f64), and its
//! specialisations against the general kernel, on lavapipe (or `ASG_DEVICE`) with the validation
//! layer on and every validation message an error.
//!
//! Without a Vulkan device the tests print `SKIP: ...` and pass, unless `CI` is set or
//! `ASG_REQUIRE_GPU=1`: then a missing device fails them.
#![cfg(all(feature = "loader", feature = "render"))]

mod common_gpu;

use asg::gpu::Context;
use asg::math::warp::WarpMethod;
use asg::render::features::Features;
use asg::render::image::Image;
use asg::render::material::Prepared;
use asg::render::method::{Shading, ShadingMethod};
use asg::render::raytrace::{check_inputs, render_gpu, render_gpu_rows, LOBE_COUNT_MAX};
use asg::render::scene::{Camera, Environment, Light, Material, Ndf, Object, Plane, Scene, Sphere};
use asg::render::sgfit::RgbSg;
use asg::render::{object_map, prepare, render_cpu, render_cpu_with};
use asg::{Error, Vec3};

use common_gpu::{assert_clean, context, test_name, with_context};

fn dir(x: f64, y: f64, z: f64) -> Vec3<f64> {
    Vec3::new(x, y, z).normalize()
}

/// A small hand-made environment (+z up): sky, ground, a warm horizon, two patches and a sharp
/// sun (ν = 2000), so the test does not depend on the SG fitter.
fn test_sgs() -> Vec<RgbSg> {
    vec![
        RgbSg {
            axis: dir(0.0, 0.0, 1.0),
            nu: 1.5,
            c: [0.4, 0.55, 0.9],
        },
        RgbSg {
            axis: dir(0.0, 0.0, -1.0),
            nu: 1.0,
            c: [0.25, 0.2, 0.15],
        },
        RgbSg {
            axis: dir(1.0, 0.3, 0.1),
            nu: 8.0,
            c: [1.2, 0.8, 0.4],
        },
        RgbSg {
            axis: dir(-0.5, -0.8, 0.4),
            nu: 30.0,
            c: [0.5, 1.0, 3.0],
        },
        RgbSg {
            axis: dir(-0.3, -0.6, 0.75),
            nu: 150.0,
            c: [20.0, 16.0, 0.0],
        },
        RgbSg {
            axis: dir(0.4, -0.5, 0.77),
            nu: 2000.0,
            c: [3000.0, 2700.0, 2200.0],
        },
    ]
}

/// `count` SG lobes on a spiral over the sphere plus the sun (for the timing scene).
fn spiral_sgs(count: usize) -> Vec<RgbSg> {
    let mut out: Vec<RgbSg> = (0..count - 1)
        .map(|k| {
            let t = k as f64 / count as f64;
            RgbSg {
                axis: asg::math::vec3::fibonacci_direction(k, count - 1),
                nu: 2.0 + 60.0 * t,
                c: [0.5 + t, 0.8 - 0.5 * t, 0.3 + 0.2 * t],
            }
        })
        .collect();
    out.push(test_sgs()[5]);
    out
}

fn sphere(center: [f64; 3], radius: f64, material: usize, axis: [f64; 3]) -> Object {
    Object {
        sphere: Some(Sphere { center, radius }),
        plane: None,
        material,
        tangent_axis: Some(axis),
    }
}

fn material(ndf: Ndf, diffuse: f64, fresnel: Option<[f64; 3]>, shadowing: bool) -> Material {
    Material {
        diffuse: [diffuse, 0.8 * diffuse, 0.6 * diffuse],
        specular: [0.9, 0.85, 0.8],
        ndf,
        fresnel,
        shadowing,
    }
}

fn camera(width: u32, height: u32) -> Camera {
    Camera {
        eye: [0.3, -7.0, 2.6],
        target: [0.0, 0.0, 0.3],
        up: [0.0, 0.0, 1.0],
        fov_deg: 42.0,
        width,
        height,
    }
}

/// Beckmann and GGX (anisotropic and not), Ashikhmin–Shirley, a plane, two lights, Fresnel,
/// shadowing and diffuse: every feature of the kernel.
fn mixed_scene(width: u32, height: u32) -> Scene {
    Scene {
        camera: camera(width, height),
        environment: Environment::default(),
        sg_lobes: 6,
        lights: vec![
            Light {
                direction: [0.5, -0.4, 0.8],
                radiance: [3.0, 2.8, 2.5],
            },
            Light {
                direction: [-0.7, -0.2, 0.4],
                radiance: [0.5, 0.7, 1.2],
            },
        ],
        materials: vec![
            material(
                Ndf::Beckmann { ax: 0.08, ay: 0.25 },
                0.1,
                Some([0.9, 0.7, 0.5]),
                true,
            ),
            material(Ndf::Ggx { ax: 0.15, ay: 0.05 }, 0.0, None, true),
            material(Ndf::Ggx { ax: 0.2, ay: 0.2 }, 0.3, Some([0.04; 3]), false),
            material(Ndf::Beckmann { ax: 0.3, ay: 0.3 }, 0.4, None, false),
            material(
                Ndf::AshikhminShirley {
                    nu: 50.0,
                    nv: 400.0,
                },
                0.05,
                Some([0.95, 0.64, 0.54]),
                true,
            ),
        ],
        objects: vec![
            sphere([-2.3, 0.0, 0.0], 1.0, 0, [0.0, 0.0, 1.0]),
            sphere([0.0, 0.3, 0.0], 1.0, 1, [0.3, 0.2, 1.0]),
            sphere([2.3, 0.0, 0.0], 1.0, 2, [0.0, 1.0, 0.0]),
            sphere([1.0, -1.8, -0.55], 0.45, 4, [1.0, 0.0, 0.3]),
            Object {
                sphere: None,
                plane: Some(Plane {
                    point: [0.0, 0.0, -1.0],
                    normal: [0.0, 0.0, 1.0],
                    tangent: Some([1.0, 1.0, 0.0]),
                }),
                material: 3,
                tangent_axis: None,
            },
        ],
    }
}

/// Isotropic materials, no Fresnel, no lights, no shadowing, no diffuse (the features the
/// specialised kernel leaves out), with Ashikhmin–Shirley and both microfacet models.
fn plain_scene(width: u32, height: u32) -> Scene {
    Scene {
        camera: camera(width, height),
        environment: Environment::default(),
        sg_lobes: 6,
        lights: Vec::new(),
        materials: vec![
            material(Ndf::Ggx { ax: 0.1, ay: 0.1 }, 0.0, None, false),
            material(Ndf::Beckmann { ax: 0.2, ay: 0.2 }, 0.0, None, false),
            material(
                Ndf::AshikhminShirley {
                    nu: 300.0,
                    nv: 300.0,
                },
                0.0,
                None,
                false,
            ),
        ],
        objects: vec![
            sphere([-2.3, 0.0, 0.0], 1.0, 0, [0.0, 0.0, 1.0]),
            sphere([0.0, 0.3, 0.0], 1.0, 1, [0.3, 0.2, 1.0]),
            sphere([2.3, 0.0, 0.0], 1.0, 2, [0.0, 1.0, 0.0]),
            Object {
                sphere: None,
                plane: Some(Plane {
                    point: [0.0, 0.0, -1.0],
                    normal: [0.0, 0.0, 1.0],
                    tangent: None,
                }),
                material: 1,
                tangent_axis: None,
            },
        ],
    }
}

/// The scene's prepared materials and the features they and `sgs` need (full warp): what the
/// kernel is specialised on.
fn prepared_features(scene: &Scene, sgs: &[RgbSg]) -> (Vec<Prepared>, Features) {
    let prepared = prepare(scene).unwrap();
    let features = Features::of_scene(scene, &prepared, sgs, WarpMethod::Full);
    (prepared, features)
}

/// The CPU twin's image (`render::render_cpu` / `render_cpu_with`, f64 shading, the GPU
/// kernel's twin), pixel by pixel: (hit, radiance); a miss has the SG mixture's radiance.
fn twin(scene: &Scene, image: &Image) -> Vec<(bool, [f64; 3])> {
    object_map(scene)
        .iter()
        .zip(&image.pixels)
        .map(|(hit, p)| (hit.is_some(), p.map(f64::from)))
        .collect()
}

/// Parity bound of the GPU image against the f64 twin, per channel of every hit pixel:
/// `|gpu − cpu| ≤ REL · |cpu| + ABS · max(cpu image)`.
///
/// Why this size: the kernel is f32 throughout. Its hit points and normals carry ~1e-6 rad of
/// rounding (eye 7 units away, ε·|t| ≈ 5e-7), and a lobe of bandwidth ν turns a direction error
/// δ at angle θ from its axis into a relative change `2ν θ δ` of `exp(−ν θ²)`: with the sun's
/// ν = 2000 (convolved bandwidths up to ~2000) that is ~4e-4 at θ ≈ 0.1; near silhouettes the
/// warp's `1/(o·n)²` and the discriminant's square root amplify it further, but only where the
/// pixel is dark. 1e-3 of the pixel with a floor of 1e-4 of the brightest pixel covers both
/// with margin; a wrong formula (a lost factor, a swapped axis, a missing cross term) is off by
/// percents to orders of magnitude.
const PARITY_REL: f64 = 1e-3;
const PARITY_ABS: f64 = 1e-4;

/// Compares a GPU image with the CPU twin: the same hit/miss mask and the parity bound on every
/// pixel (misses: the SG mixture). Returns (worst relative error over values above 1e-3 of the
/// max, worst error / image max).
fn compare(name: &str, gpu: &[[f32; 4]], cpu: &[(bool, [f64; 3])]) -> (f64, f64) {
    compare_within(name, gpu, cpu, PARITY_REL, PARITY_ABS)
}

/// [`compare`] with the bound `|gpu − cpu| ≤ rel · |cpu| + abs · max(cpu image)`.
fn compare_within(
    name: &str,
    gpu: &[[f32; 4]],
    cpu: &[(bool, [f64; 3])],
    rel: f64,
    abs: f64,
) -> (f64, f64) {
    assert_eq!(gpu.len(), cpu.len(), "{name}: pixel count");
    let max = cpu
        .iter()
        .flat_map(|p| p.1.iter().copied())
        .fold(0.0f64, f64::max);
    assert!(max > 0.0, "{name}: black image");
    let (mut worst_rel, mut worst_abs) = (0.0f64, 0.0f64);
    let hits = cpu.iter().filter(|p| p.0).count();
    for (i, (g, (hit, c))) in gpu.iter().zip(cpu).enumerate() {
        let alpha = if *hit { 1.0 } else { 0.0 };
        assert_eq!(
            g[3], alpha,
            "{name}: pixel {i}: GPU alpha {} but CPU hit = {hit}",
            g[3]
        );
        for k in 0..3 {
            let (gv, cv) = (f64::from(g[k]), c[k]);
            assert!(gv.is_finite(), "{name}: pixel {i} channel {k} is {gv}");
            let err = (gv - cv).abs();
            assert!(
                err <= rel * cv.abs() + abs * max,
                "{name}: pixel {i} channel {k} (hit {hit}): GPU {gv} vs CPU {cv} \
                 (error {err:.3e}, {:.3e} relative, {:.3e} of the max {max:.4})",
                err / cv.abs(),
                err / max
            );
            worst_abs = worst_abs.max(err / max);
            if cv.abs() > 1e-3 * max {
                worst_rel = worst_rel.max(err / cv.abs());
            }
        }
    }
    assert!(hits > gpu.len() / 10, "{name}: only {hits} hits");
    eprintln!(
        "{name}: {hits}/{} hit pixels, worst relative error {worst_rel:.3e} (values above 1e-3 \
         of the max), worst error / max {worst_abs:.3e}, max {max:.3}",
        gpu.len()
    );
    (worst_rel, worst_abs)
}

fn gpu_vs_cpu(ctx: &Context, name: &str, scene: &Scene, sgs: &[RgbSg], warp: WarpMethod) {
    let prepared = prepare(scene).unwrap();
    let paper = ShadingMethod::Paper;
    let features = Features::of_scene(scene, &prepared, sgs, warp).with_method(paper);
    let gpu = render_gpu(ctx, scene, &prepared, sgs, &features).unwrap();
    let cpu = twin(scene, &render_cpu(scene, &prepared, sgs, warp));
    compare(name, &gpu.value, &cpu);
    // The general kernel renders the same scene to the same bound.
    let general = Features::general(
        warp,
        features.sg_count,
        features.light_count,
        features.lobe_count,
    )
    .with_method(paper);
    let gpu = render_gpu(ctx, scene, &prepared, sgs, &general).unwrap();
    compare(&format!("{name} (general kernel)"), &gpu.value, &cpu);
}

/// Parity bound of the `cubature` kernel against its f64 twin (`render::method::Shading::shade`),
/// per channel of every pixel: `|gpu − cpu| ≤ CUBATURE_REL · |cpu| + CUBATURE_ABS · max`.
/// Measured on lavapipe (printed by the test): worst error / image max 9.0e-5 (mixed scene; the
/// default scene 2.3e-5), worst relative 5.6e-3 on a pixel at 1e-3 of the max, which the
/// absolute part covers; the bounds keep ~60 % margin. Beside
/// the f32 rounding of the paper kernel's bound, the cubature's guide takes finite differences
/// of `−ln J` (steps of a quarter lobe width, in f32) and picks its rule (10 or 20 rays) by a
/// threshold, so f32 and f64 may place the rule differently; the rule's error is small either
/// way. A wrong formula (a lost Fresnel split, a swapped frame) is off by percents.
const CUBATURE_REL: f64 = 1e-3;
const CUBATURE_ABS: f64 = 1.5e-4;

#[test]
fn gpu_matches_cpu_twin_cubature() {
    let Some(ctx) = context() else { return };
    let mut worst = (0.0f64, 0.0f64);
    for (name, scene) in [
        ("default scene", Scene::default_scene(48, 32)),
        ("mixed scene", mixed_scene(48, 32)),
    ] {
        let prepared = prepare(&scene).unwrap();
        let sgs = test_sgs();
        // The twin by the method, with per-pixel culling at `fraction`.
        let cubature = |fraction| {
            let shading = Shading::new(ShadingMethod::Cubature, &sgs, &scene.lights)
                .with_pixel_cull(fraction);
            twin(
                &scene,
                &render_cpu_with(&scene, &prepared, &shading).unwrap(),
            )
        };
        let cpu = cubature(0.0);
        let paper = twin(
            &scene,
            &render_cpu(&scene, &prepared, &sgs, WarpMethod::Full),
        );
        let special = Features::of_scene(&scene, &prepared, &sgs, WarpMethod::Full)
            .with_method(ShadingMethod::Cubature);
        let general = Features::general(
            WarpMethod::Full,
            special.sg_count,
            special.light_count,
            special.lobe_count,
        )
        .with_method(ShadingMethod::Cubature);
        for (kind, f) in [("specialised", special), ("general", general)] {
            let gpu = render_gpu(&ctx, &scene, &prepared, &sgs, &f).unwrap();
            let e = compare_within(
                &format!("cubature, {name}, {kind} kernel"),
                &gpu.value,
                &cpu,
                CUBATURE_REL,
                CUBATURE_ABS,
            );
            worst = (worst.0.max(e.0), worst.1.max(e.1));
        }
        // Culled kernel against the culled twin: a lobe near the threshold may be skipped in f32
        // and kept in f64 (or the other way), which moves a pixel by at most the fraction of its
        // channel sum (≤ 3 · fraction · max).
        let fraction = 1e-3;
        let culled_cpu = cubature(fraction);
        let f = Features {
            pixel_cull_ppm: 1000,
            ..special
        };
        let gpu = render_gpu(&ctx, &scene, &prepared, &sgs, &f).unwrap();
        compare_within(
            &format!("cubature culled {fraction}, {name}"),
            &gpu.value,
            &culled_cpu,
            CUBATURE_REL,
            CUBATURE_ABS + 3.0 * fraction,
        );
        // The method is not paper's: the two twins differ far beyond the parity bound.
        let max = cpu.iter().flat_map(|p| p.1).fold(0.0f64, f64::max);
        let apart = cpu
            .iter()
            .zip(&paper)
            .flat_map(|(a, b)| (0..3).map(move |k| (a.1[k] - b.1[k]).abs()))
            .fold(0.0f64, f64::max);
        assert!(apart > 20.0 * CUBATURE_ABS * max, "{name}: {apart} {max}");
    }
    eprintln!(
        "cubature parity: worst relative {:.3e}, worst / max {:.3e}",
        worst.0, worst.1
    );
    // From below: the bounds are not far above what f32 gives.
    assert!(worst.1 > CUBATURE_ABS / 10.0, "{worst:?}");
    assert_clean(&ctx.device().validation_log());
}

#[test]
fn gpu_matches_cpu_twin_default_scene() {
    let Some(ctx) = context() else { return };
    let scene = Scene::default_scene(48, 32);
    for warp in WarpMethod::ALL {
        let name = format!("default scene, warp {}", warp.name());
        gpu_vs_cpu(&ctx, &name, &scene, &test_sgs(), warp);
    }
    assert_clean(&ctx.device().validation_log());
}

#[test]
fn gpu_matches_cpu_twin_mixed_scene() {
    let Some(ctx) = context() else { return };
    let scene = mixed_scene(48, 32);
    scene.validate().unwrap();
    let (_, f) = prepared_features(&scene, &test_sgs());
    assert!(f.anisotropic && f.fresnel && f.shadowing && f.diffuse);
    assert!(f.ashikhmin_shirley && f.microfacet && f.light_count == 2 && f.lobe_count == 3);
    for warp in WarpMethod::ALL {
        let name = format!("mixed scene, warp {}", warp.name());
        gpu_vs_cpu(&ctx, &name, &scene, &test_sgs(), warp);
    }
    // No environment at all (the SG binding is a placeholder, SG_COUNT = 0): lights only.
    gpu_vs_cpu(
        &ctx,
        "mixed scene, lights only",
        &scene,
        &[],
        WarpMethod::Full,
    );
    assert_clean(&ctx.device().validation_log());
}

/// Bound of the specialised kernel against the general one, per channel:
/// `|a − b| ≤ 1e-5 |b| + 1e-6 max`. The kernels run the same f32 code except the isotropic
/// warp, which drops `a² + b² = 1` (a few ulp of the warped bandwidths); in `exp(−q)` that is a
/// relative change of about `q · 2e-7`, below 1e-5 for the terms (`q ≲ 40`) that are not already
/// below 1e-6 of the image.
const SPECIALISED_REL: f64 = 1e-5;
const SPECIALISED_ABS: f64 = 1e-6;

fn specialised_vs_general(ctx: &Context, name: &str, scene: &Scene, sgs: &[RgbSg]) {
    let prepared = prepare(scene).unwrap();
    for warp in WarpMethod::ALL {
        let special = Features::of_scene(scene, &prepared, sgs, warp);
        let general = Features::general(
            warp,
            special.sg_count,
            special.light_count,
            special.lobe_count,
        );
        assert_ne!(special.spec_constants(), general.spec_constants());
        let a = render_gpu(ctx, scene, &prepared, sgs, &special)
            .unwrap()
            .value;
        let b = render_gpu(ctx, scene, &prepared, sgs, &general)
            .unwrap()
            .value;
        let max = b
            .iter()
            .flat_map(|p| p[..3].iter().map(|&v| f64::from(v)))
            .fold(0.0f64, f64::max);
        assert!(max > 0.0);
        let (mut worst_rel, mut worst_abs, mut identical) = (0.0f64, 0.0f64, 0usize);
        for (i, (pa, pb)) in a.iter().zip(&b).enumerate() {
            assert_eq!(pa[3], pb[3], "{name}: pixel {i} hit/miss differs");
            if pa == pb {
                identical += 1;
            }
            for k in 0..3 {
                let (va, vb) = (f64::from(pa[k]), f64::from(pb[k]));
                let err = (va - vb).abs();
                assert!(
                    err <= SPECIALISED_REL * vb.abs() + SPECIALISED_ABS * max,
                    "{name}, warp {}: pixel {i} channel {k}: specialised {va} vs general {vb}",
                    warp.name()
                );
                worst_abs = worst_abs.max(err / max);
                if vb.abs() > 1e-3 * max {
                    worst_rel = worst_rel.max(err / vb.abs());
                }
            }
        }
        eprintln!(
            "{name}, warp {}: specialised {:?} vs general: {identical}/{} pixels bit-identical, \
             worst relative {worst_rel:.3e}, worst / max {worst_abs:.3e}",
            warp.name(),
            special,
            a.len()
        );
    }
}

#[test]
fn specialised_kernel_equals_general_kernel() {
    let Some(ctx) = context() else { return };
    let sgs = test_sgs();
    // Isotropic, no Fresnel, lights, shadowing or diffuse; both model families.
    specialised_vs_general(&ctx, "plain scene", &plain_scene(48, 32), &sgs);
    // Anisotropic Ashikhmin–Shirley only (no microfacet code), no Fresnel, no diffuse.
    let mut scene = Scene::default_scene(48, 32);
    for m in &mut scene.materials {
        m.fresnel = None;
        m.diffuse = [0.0; 3];
    }
    specialised_vs_general(&ctx, "Ashikhmin-Shirley only", &scene, &sgs);
    assert_clean(&ctx.device().validation_log());
}

/// Prints (does not assert) the device time of the general and the specialised kernel on the
/// plain scene (which needs no anisotropy, Fresnel, shadowing, diffuse or lights), with 24 SG
/// lobes; 160×96 pixels on a CPU device, 1920×1080 on a GPU.
#[test]
fn specialised_kernel_timing() {
    let test = test_name();
    let Some(ctx) = context() else { return };
    let (w, h) = if ctx.info().is_cpu() {
        (160, 96)
    } else {
        (1920, 1080)
    };
    let scene = plain_scene(w, h);
    let sgs = spiral_sgs(24);
    let (prepared, special) = prepared_features(&scene, &sgs);
    let general = Features::general(
        WarpMethod::Full,
        special.sg_count,
        special.light_count,
        special.lobe_count,
    );
    let time = |f: &Features| {
        // The first call builds the pipeline; the minimum of the runs after it is reported.
        render_gpu(&ctx, &scene, &prepared, &sgs, f).unwrap();
        (0..5)
            .filter_map(|_| {
                render_gpu(&ctx, &scene, &prepared, &sgs, f)
                    .unwrap()
                    .device_time
            })
            .min()
    };
    let (tg, ts) = (time(&general), time(&special));
    match (tg, ts) {
        (Some(tg), Some(ts)) => eprintln!(
            "{test}: {w}x{h} px, {} SG lobes, {} NDF lobes max, device {}: general kernel \
             {:.3} ms, specialised {:.3} ms, ratio general/specialised {:.2}",
            sgs.len(),
            special.lobe_count,
            ctx.info().name,
            tg.as_secs_f64() * 1e3,
            ts.as_secs_f64() * 1e3,
            tg.as_secs_f64() / ts.as_secs_f64()
        ),
        _ => eprintln!("{test}: the device has no timestamps"),
    }
    assert_clean(&ctx.device().validation_log());
}

/// The device time of a render lies within its wall time, and on a CPU device (lavapipe, where
/// the dispatches run on the host's cores and dominate a 24-lobe render) it is most of it: a
/// start timestamp written after the dispatches (lavapipe writes timestamps at its next flush)
/// gave device times 10³–10⁴ times shorter than the wall time.
#[test]
fn render_device_time_is_within_its_wall_time() {
    let test = test_name();
    let Some(ctx) = context() else { return };
    let scene = plain_scene(160, 96);
    let sgs = spiral_sgs(24);
    let (prepared, features) = prepared_features(&scene, &sgs);
    // The first call builds the pipeline.
    render_gpu(&ctx, &scene, &prepared, &sgs, &features).unwrap();
    for _ in 0..3 {
        let r = render_gpu(&ctx, &scene, &prepared, &sgs, &features).unwrap();
        let Some(device) = r.device_time else {
            eprintln!("{test}: the device has no timestamps");
            return;
        };
        let ratio = device.as_secs_f64() / r.wall_time.as_secs_f64();
        eprintln!(
            "{test}: device {:?}, wall {:?}, ratio {ratio:.3}",
            device, r.wall_time
        );
        assert!(
            device <= r.wall_time,
            "device time {device:?} above the wall time {:?}",
            r.wall_time
        );
        if ctx.info().is_cpu() {
            assert!(
                ratio > 0.25,
                "device time {device:?} is only {ratio:.2e} of the wall time {:?} on a CPU device",
                r.wall_time
            );
        }
    }
    assert_clean(&ctx.device().validation_log());
}

/// Rows rendered in chunks of 3 (5 submissions for 13 rows, the last one partial) give the image
/// of one dispatch, bit for bit, with hits and misses in it.
#[test]
fn row_chunks_equal_one_dispatch() {
    let Some(ctx) = context() else {
        return;
    };
    let scene = Scene::default_scene(20, 13);
    let sgs = test_sgs();
    let (prepared, features) = prepared_features(&scene, &sgs);
    let whole = render_gpu_rows(&ctx, &scene, &prepared, &sgs, &features, u32::MAX).unwrap();
    let chunked = render_gpu_rows(&ctx, &scene, &prepared, &sgs, &features, 3).unwrap();
    assert_eq!(whole.value.len(), 20 * 13);
    assert_eq!(whole.value, chunked.value);
    assert!(whole.value.iter().any(|p| p[3] == 1.0 && p[0] > 0.0));
    assert!(whole.value.iter().any(|p| p[3] == 0.0));
    assert_clean(&ctx.device().validation_log());
}

#[test]
fn bad_inputs_are_typed_errors() {
    let scene = mixed_scene(8, 8);
    let sgs = test_sgs();
    let (prepared, ok) = prepared_features(&scene, &sgs);
    check_inputs(&scene, &prepared, &sgs, &ok).unwrap();
    let bad =
        |f: Features, sgs: &[RgbSg], what: &str| match check_inputs(&scene, &prepared, sgs, &f) {
            Err(Error::InvalidInput { why, .. }) => {
                assert!(why.contains(what), "{why:?} should mention {what:?}")
            }
            other => panic!("expected an InvalidInput error about {what}, got {other:?}"),
        };
    bad(
        Features {
            lobe_count: LOBE_COUNT_MAX as u32 + 1,
            ..ok
        },
        &sgs,
        "lobe_count",
    );
    bad(
        Features {
            lobe_count: 2,
            ..ok
        },
        &sgs,
        "lobe_count",
    );
    bad(Features { sg_count: 65, ..ok }, &sgs, "sg_count");
    bad(Features { sg_count: 5, ..ok }, &sgs, "sg_count");
    bad(
        Features {
            light_count: 1,
            ..ok
        },
        &sgs,
        "light_count",
    );
    bad(
        Features {
            anisotropic: false,
            ..ok
        },
        &sgs,
        "anisotropic",
    );
    bad(
        Features {
            fresnel: false,
            ..ok
        },
        &sgs,
        "fresnel",
    );
    let mut nan = sgs.clone();
    nan[2].nu = f64::NAN;
    bad(ok, &nan, "lobe 2");
    // An empty scene and mismatched materials.
    let mut empty = scene.clone();
    empty.objects.clear();
    assert!(matches!(
        check_inputs(&empty, &prepared, &sgs, &ok),
        Err(Error::InvalidInput { .. })
    ));
    assert!(matches!(
        check_inputs(&scene, &prepared[..2], &sgs, &ok),
        Err(Error::InvalidInput { .. })
    ));
}

/// Small renders on the device against the ground-truth render (the true BRDF under the same SG
/// light, `render::TruthLight::of_sgs`): relative L2 per variant, stated and asserted. Measured on
/// the 96×32 default scene with the hand-made SG set (printed: 0.067 and 0.74) + ~20 %; no-cross
/// must be clearly worse than the full warp.
#[test]
fn gpu_renders_match_the_reference_within_stated_bounds() {
    with_context(|ctx| {
        let scene = Scene::default_scene(96, 32);
        let prepared = prepare(&scene).unwrap();
        let sgs = test_sgs();
        let light = asg::render::TruthLight::of_sgs(&sgs).unwrap();
        let grid = asg::render::shade::Grid {
            panels: 16,
            nodes: 8,
        };
        let truth = asg::render::render_reference(&scene, &light, &prepared, grid, &|_, _| {});
        let mut errs = Vec::new();
        for (warp, bound) in [
            (WarpMethod::Full, GPU_VS_TRUTH_FULL),
            (WarpMethod::NoCross, GPU_VS_TRUTH_NOCROSS),
        ] {
            let features =
                Features::of_scene(&scene, &prepared, &sgs, warp).with_method(ShadingMethod::Paper);
            let px = render_gpu(ctx, &scene, &prepared, &sgs, &features)
                .unwrap()
                .value;
            let mut img = asg::render::image::Image::new(96, 32);
            for (d, s) in img.pixels.iter_mut().zip(&px) {
                *d = [s[0], s[1], s[2]];
            }
            assert!(img.is_valid());
            let e = img.rel_l2(&truth).unwrap();
            println!(
                "GPU render, warp {}: rel L2 vs reference {e:.4} (bound {bound})",
                warp.name()
            );
            assert!(e <= bound, "{warp:?}: {e}");
            errs.push(e);
        }
        assert!(errs[1] > 2.0 * errs[0], "{errs:?}");
    });
}

const GPU_VS_TRUTH_FULL: f64 = 0.08;
const GPU_VS_TRUTH_NOCROSS: f64 = 0.88;

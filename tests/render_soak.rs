//! Flat over time for the renderer: many successive renders of small scenes in one process on
//! one context (`render::raytrace::render_gpu`, what `asg render` calls for its GPU images). Six
//! scenes in a cycle (three image sizes, two SG fits of the built-in sky, materials and a
//! directional light that change with the scene): after one warm-up cycle (each scene's
//! pipeline built, each render checked against the f64 CPU twin `render::render_cpu`), every
//! render leaves the same [`asg::gpu::Usage`] (no allocation, buffer, descriptor pool, view or
//! query pool alive between calls; memory blocks and pipelines as after the warm-up), gives its
//! scene's warm-up image bit for bit, the process's resident memory stays within
//! [`RSS_MARGIN`] of where it was after the warm-up, and the validation layer is silent.
//!
//! The suite runs 120 renders with validation on. The long run, 1,000 renders, without the
//! layer (whose own bookkeeping grows with every object created):
//! `ASG_VALIDATION=0 ASG_SOAK_RENDERS=1000 ASG_REQUIRE_GPU=1 cargo test --test render_soak -- --nocapture`
//! (scripts/soak.sh).
#![cfg(all(feature = "loader", feature = "render"))]

mod common_gpu;

use asg::gpu::Context;
use asg::math::warp::WarpMethod;
use asg::render::features::{cull, Features};
use asg::render::scene::{Light, Ndf, Scene};
use asg::render::sgfit::{fit_sgs, FitOptions, RgbSg};
use asg::render::{environment, prepare, render_cpu};

/// Resident memory may grow by at most this much after the warm-up (allocator caches of the
/// driver and the validation layer settle within it).
const RSS_MARGIN: u64 = 8 << 20;

/// Scenes in the cycle.
const SCENES: usize = 6;

/// Parity of a warm-up render against the CPU twin, as `tests/render_gpu.rs` bounds it:
/// `|gpu − cpu| ≤ REL · |cpu| + ABS · max(cpu image)`.
const PARITY_REL: f64 = 1e-3;
const PARITY_ABS: f64 = 1e-4;

fn renders() -> usize {
    common_gpu::env_count("ASG_SOAK_RENDERS", 120)
}

/// Scene `v` of the cycle: the default scene at one of three small sizes, its materials'
/// exponents scaled with `v`, a directional light in the second half of the cycle.
fn scene(v: usize) -> Scene {
    let (w, h) = [(16, 8), (24, 12), (12, 8)][v % 3];
    let mut s = Scene::default_scene(w, h);
    let scale = 0.5 + 0.4 * v as f64;
    for m in &mut s.materials {
        if let Ndf::AshikhminShirley { nu, nv } = &mut m.ndf {
            *nu = (*nu * scale).min(20000.0);
            *nv *= scale;
        }
    }
    if v >= SCENES / 2 {
        s.lights.push(Light {
            direction: [0.3 * v as f64, -0.8, 0.6],
            radiance: [1.2, 1.0, 0.8],
        });
    }
    s
}

/// Renders scene `v` with the SG lobes `sgs` on the device.
fn render(ctx: &Context, v: usize, sgs: &[RgbSg]) -> (Scene, Vec<[f32; 4]>) {
    let s = scene(v);
    let prepared = prepare(&s).unwrap();
    let features = Features::of_scene(&s, &prepared, sgs, WarpMethod::Full);
    let img = asg::render::raytrace::render_gpu(ctx, &s, &prepared, sgs, &features)
        .unwrap_or_else(|e| panic!("scene {v}: {e}"))
        .value;
    (s, img)
}

/// The worst `|gpu − cpu| / (REL · |cpu| + ABS · max)` of the device's image against the CPU
/// twin (≤ 1 within the bound).
fn parity(s: &Scene, sgs: &[RgbSg], gpu: &[[f32; 4]]) -> f64 {
    let prepared = prepare(s).unwrap();
    let cpu = render_cpu(s, &prepared, sgs, WarpMethod::Full);
    assert_eq!(cpu.pixels.len(), gpu.len());
    let max = cpu
        .pixels
        .iter()
        .flatten()
        .fold(0.0f64, |m, &x| m.max(f64::from(x)));
    assert!(max > 0.0, "black image");
    let mut worst = 0.0f64;
    for (g, c) in gpu.iter().zip(&cpu.pixels) {
        for k in 0..3 {
            let (gv, cv) = (f64::from(g[k]), f64::from(c[k]));
            assert!(gv.is_finite(), "{gv}");
            worst = worst.max((gv - cv).abs() / (PARITY_REL * cv.abs() + PARITY_ABS * max));
        }
    }
    worst
}

#[test]
fn many_renders_leave_device_and_host_memory_flat() {
    let env = environment(&Scene::default_scene(1, 1)).unwrap();
    let fits: Vec<Vec<RgbSg>> = [2, 4]
        .iter()
        .map(|&n| cull(&fit_sgs(&env, n, &FitOptions::default()).unwrap().lobes))
        .collect();
    let sgs = |v: usize| &fits[v % 2][..];
    // Warm-up: every scene once, checked against the CPU twin, its image kept.
    let warm_up = |ctx: &Context| {
        (0..SCENES)
            .map(|v| {
                let (s, img) = render(ctx, v, sgs(v));
                let p = parity(&s, sgs(v), &img);
                assert!(p <= 1.0, "scene {v}: {p} of the parity bound");
                assert!(img.iter().any(|p| p[3] == 1.0), "scene {v}: no hit");
                img
            })
            .collect::<Vec<_>>()
    };
    let step = |ctx: &Context, first: &Vec<Vec<[f32; 4]>>, r| {
        let v = r % SCENES;
        let (_, img) = render(ctx, v, sgs(v));
        let same = img
            .iter()
            .zip(&first[v])
            .all(|(a, b)| a.map(f32::to_bits) == b.map(f32::to_bits));
        assert!(same, "render {r}: scene {v} differs from its warm-up image");
    };
    let renders = renders();
    if let Some(base) = common_gpu::soak("render soak", renders, RSS_MARGIN, warm_up, step) {
        assert!(base.pipelines >= 2, "{base:?}");
        eprintln!("render soak: {renders} renders of {SCENES} scenes");
    }
}

//! The shading application (feature `render`): anisotropic BRDFs under environment light, the
//! paper's rendering use of ASGs (docs/math.md §6).
//!
//! - [`scene`]: the scene format; [`trace`]: camera rays and intersection;
//! - [`envmap`]: lat-long EXR environments and the built-in sky; [`sgfit`]: their SG mixtures;
//! - [`shade`]: per-pixel shading by the ASG method (CPU twin of the GPU kernel) and by ground
//!   truth; [`method`]: the renderer's methods (`paper`, the default `cubature`);
//!   [`features`]: what a scene needs (the kernel's specialisation);
//! - [`point`]: one point under SG lights, light by light, by `reference`, `paper`, `tok24`,
//!   `paper-peak` and the default [`cubature`]; [`grid`]: their accuracy grid;
//! - [`gpu`]: the shading kernel on the Vulkan device; [`gbuffer`]: the same shading as a pass
//!   over a host engine's G-buffer; [`image`]: images and their error.
//!
//! This module's functions render whole images on the CPU: [`render_reference`] (ground truth,
//! threaded, with progress) and [`render_cpu`] (the ASG method in f64).

pub mod cubature;
pub mod domain;
pub mod envmap;
pub mod fast;
pub mod features;
#[cfg(feature = "gpu")]
pub mod gbuffer;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod grid;
pub mod image;
pub mod integrand;
pub mod method;
pub mod point;
#[cfg(feature = "gpu")]
pub mod point_gpu;
pub mod scene;
pub mod sgfit;
pub mod sgndf;
pub mod shade;
pub mod trace;
pub mod truth;

use std::sync::atomic::{AtomicUsize, Ordering};

use crate::error::Result;
use crate::math::warp::WarpMethod;

use envmap::EnvMap;
use image::Image;
use method::ShadeMethod;
use scene::{Environment, Scene};
use sgfit::RgbSg;
use shade::{shade_reference, Grid, Prepared, Rgb};
use trace::{intersect, CameraBasis};
pub use truth::{background, irradiance, irradiance_samples, split_hot, SplitEnv, TruthLight};

/// Height in texels of the built-in sky when a scene asks for it.
pub const BUILTIN_SKY_HEIGHT: usize = 256;

/// The scene's environment map: the built-in sky or its EXR file.
pub fn environment(scene: &Scene) -> Result<EnvMap> {
    match &scene.environment {
        Environment::Builtin { .. } => EnvMap::default_sky(BUILTIN_SKY_HEIGHT),
        Environment::Exr { exr } => EnvMap::read_exr(exr),
    }
}

/// Every material of the scene, prepared (NDF lobes fitted).
pub fn prepare(scene: &Scene) -> Result<Vec<Prepared>> {
    scene.materials.iter().map(Prepared::new).collect()
}

/// Runs `f(x, y)` for every pixel on all cores (row-interleaved), reporting finished rows to
/// `progress(done, total)`.
fn per_pixel(
    width: usize,
    height: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
    f: &(dyn Fn(usize, usize) -> Rgb + Sync),
) -> Image {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(height.max(1));
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let mut rows: Vec<(usize, Vec<[f32; 3]>)> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| {
                    let mut out = Vec::new();
                    loop {
                        let y = next.fetch_add(1, Ordering::Relaxed);
                        if y >= height {
                            break;
                        }
                        let row = (0..width)
                            .map(|x| f(x, y).map(|c| c as f32))
                            .collect::<Vec<_>>();
                        out.push((y, row));
                        progress(done.fetch_add(1, Ordering::Relaxed) + 1, height);
                    }
                    out
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().expect("render worker panicked"))
            .collect()
    });
    rows.sort_by_key(|r| r.0);
    let mut img = Image::new(width, height);
    for (y, row) in rows {
        img.pixels[y * width..(y + 1) * width].copy_from_slice(&row);
    }
    img
}

/// The ground-truth image: the true BRDF against `light` ([`shade_reference`]: composite
/// Gauss–Legendre in half-vector space with `grid` for the smooth part, the hot part's own nodes,
/// [`TruthLight`]), in f64 on all cores, with `progress(rows done, rows)`.
pub fn render_reference(
    scene: &Scene,
    light: &TruthLight<'_>,
    prepared: &[Prepared],
    grid: Grid,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Image {
    let cam = CameraBasis::new(&scene.camera);
    let (w, h) = (scene.camera.width as usize, scene.camera.height as usize);
    per_pixel(w, h, progress, &|x, y| {
        let dir = cam.ray(x as f64 + 0.5, y as f64 + 0.5);
        match intersect(scene, cam.eye, dir) {
            Some(hit) => shade_reference(
                &hit,
                -dir,
                &prepared[hit.material],
                light,
                &scene.lights,
                grid,
            ),
            None => (light.miss)(dir),
        }
    })
}

/// The paper's method on the CPU in f64 ([`shade::shade_asg`]): [`render_cpu_method`] with `paper`.
pub fn render_cpu(scene: &Scene, prepared: &[Prepared], sgs: &[RgbSg], warp: WarpMethod) -> Image {
    render_cpu_method(scene, prepared, sgs, warp, ShadeMethod::Paper)
}

/// The renderer on the CPU in f64 by `method` ([`method::shade_method_culled`], the GPU kernel's twin);
/// misses show the SG mixture (what the method sees of the environment).
pub fn render_cpu_method(
    scene: &Scene,
    prepared: &[Prepared],
    sgs: &[RgbSg],
    warp: WarpMethod,
    method: ShadeMethod,
) -> Image {
    render_cpu_culled(scene, prepared, sgs, warp, method, 0.0)
}

/// [`render_cpu_method`] with per-pixel culling of SG lobes at `fraction`
/// ([`method::shade_cubature_culled`]; `cubature` only).
pub fn render_cpu_culled(
    scene: &Scene,
    prepared: &[Prepared],
    sgs: &[RgbSg],
    warp: WarpMethod,
    method: ShadeMethod,
    fraction: f64,
) -> Image {
    let cam = CameraBasis::new(&scene.camera);
    let (w, h) = (scene.camera.width as usize, scene.camera.height as usize);
    per_pixel(w, h, &|_, _| {}, &|x, y| {
        let dir = cam.ray(x as f64 + 0.5, y as f64 + 0.5);
        match intersect(scene, cam.eye, dir) {
            Some(hit) => method::shade_method_culled(
                method,
                &hit,
                -dir,
                &prepared[hit.material],
                sgs,
                &scene.lights,
                warp,
                fraction,
            ),
            None => background(sgs, dir),
        }
    })
}

/// Which object each pixel's camera ray hits first (row-major; `None` on the background): the
/// hit mask (alpha of the EXRs) and the pixel sets of the per-object errors.
pub fn object_map(scene: &Scene) -> Vec<Option<usize>> {
    let cam = CameraBasis::new(&scene.camera);
    let (w, h) = (scene.camera.width as usize, scene.camera.height as usize);
    let single: Vec<Scene> = scene
        .objects
        .iter()
        .map(|o| Scene {
            objects: vec![o.clone()],
            ..scene.clone()
        })
        .collect();
    (0..w * h)
        .map(|k| {
            let dir = cam.ray((k % w) as f64 + 0.5, (k / w) as f64 + 0.5);
            single
                .iter()
                .enumerate()
                .filter_map(|(j, s)| intersect(s, cam.eye, dir).map(|hit| (j, hit.t)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(j, _)| j)
        })
        .collect()
}

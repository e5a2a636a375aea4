//! The shading application (feature `render`): anisotropic BRDFs under environment light, the
//! paper's rendering use of ASGs (docs/math.md §6).
//!
//! - [`scene`]: the scene format; [`trace`]: camera rays and intersection;
//! - [`envmap`]: lat-long EXR environments and the built-in sky; [`sgfit`]: their SG mixtures;
//! - [`material`]: a material prepared for shading; [`method`]: the shading methods, one type
//!   for the renderer, the point op, the G-buffer pass and the bench, and their table;
//! - [`shade`]: per-pixel shading by the paper's method and by ground truth; the per-light
//!   methods [`cubature`], [`paper_peak`], [`tok24`] and [`reference_terms`] over [`integrand`];
//!   [`features`]: what a scene needs (the kernel's specialisation);
//! - [`point`]: one point under SG lights by any method; [`grid`]: their accuracy grid;
//! - [`raytrace`]: the ray-traced shading kernel on the Vulkan device; [`gbuffer`]: the same shading as a pass
//!   over a host engine's G-buffer; [`image`]: images and their error.
//!
//! This module's functions render whole images on the CPU, on rayon's pool: [`render_reference`]
//! (ground truth, with progress), [`render_cpu`] (the paper's method in f64) and
//! [`render_cpu_with`] (any method).

pub mod cubature;
pub mod domain;
pub mod envmap;
pub mod fast;
pub mod features;
#[cfg(feature = "gpu")]
pub mod gbuffer;
pub mod grid;
pub mod image;
pub mod integrand;
pub mod material;
pub mod method;
pub mod paper_peak;
pub mod point;
#[cfg(feature = "gpu")]
pub mod point_gpu;
#[cfg(feature = "gpu")]
pub mod raytrace;
pub mod reference_terms;
pub mod scene;
pub mod sgfit;
pub mod sgndf;
pub mod shade;
pub mod tok24;
pub mod trace;
pub mod truth;

use std::convert::Infallible;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use crate::error::Result;
use crate::math::warp::WarpMethod;

use envmap::EnvMap;
use image::Image;
use material::Prepared;
use method::Shading;
use scene::{Environment, Scene};
use sgfit::RgbSg;
use shade::{shade_reference, Grid, Rgb};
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

/// Runs `f(x, y)` for every pixel on rayon's pool (a row per task), reporting finished rows to
/// `progress(done, total)`; the first error of a pixel (in row order) is returned instead.
fn per_pixel<E: Send>(
    width: usize,
    height: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
    f: &(dyn Fn(usize, usize) -> std::result::Result<Rgb, E> + Sync),
) -> std::result::Result<Image, E> {
    let done = AtomicUsize::new(0);
    let rows = (0..height)
        .into_par_iter()
        .map(|y| {
            let row = (0..width)
                .map(|x| f(x, y).map(|c| c.map(|v| v as f32)))
                .collect::<std::result::Result<Vec<_>, E>>()?;
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, height);
            Ok(row)
        })
        .collect::<std::result::Result<Vec<_>, E>>()?;
    let mut img = Image::new(width, height);
    for (y, row) in rows.into_iter().enumerate() {
        img.pixels[y * width..(y + 1) * width].copy_from_slice(&row);
    }
    Ok(img)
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
    let img = per_pixel::<Infallible>(w, h, progress, &|x, y| {
        let dir = cam.ray(x as f64 + 0.5, y as f64 + 0.5);
        Ok(match intersect(scene, cam.eye, dir) {
            Some(hit) => shade_reference(
                &hit,
                -dir,
                &prepared[hit.material],
                light,
                &scene.lights,
                grid,
            ),
            None => (light.miss)(dir),
        })
    });
    img.unwrap_or_else(|e| match e {})
}

/// The paper's method on the CPU in f64 ([`shade::shade_asg`], which cannot fail):
/// [`render_cpu_with`] by `paper` with the warp `warp`.
pub fn render_cpu(scene: &Scene, prepared: &[Prepared], sgs: &[RgbSg], warp: WarpMethod) -> Image {
    let cam = CameraBasis::new(&scene.camera);
    let (w, h) = (scene.camera.width as usize, scene.camera.height as usize);
    let img = per_pixel::<Infallible>(w, h, &|_, _| {}, &|x, y| {
        let dir = cam.ray(x as f64 + 0.5, y as f64 + 0.5);
        Ok(match intersect(scene, cam.eye, dir) {
            Some(hit) => shade::shade_asg(
                &hit.frame,
                -dir,
                &prepared[hit.material],
                sgs,
                &scene.lights,
                warp,
            ),
            None => background(sgs, dir),
        })
    });
    img.unwrap_or_else(|e| match e {})
}

/// The renderer on the CPU in f64 by `shading` ([`Shading::shade`] at each camera ray's hit;
/// its lights are normally the scene's), the twin of `render::raytrace::render_gpu`; misses show
/// the SG mixture (what the methods see of the environment).
///
/// Errors: the first pixel's error of [`Shading::shade`] (e.g. `tok24` on a material it does
/// not hold, or an SG lobe with `ν = 0` under a per-light method).
pub fn render_cpu_with(
    scene: &Scene,
    prepared: &[Prepared],
    shading: &Shading<'_>,
) -> Result<Image> {
    let cam = CameraBasis::new(&scene.camera);
    let (w, h) = (scene.camera.width as usize, scene.camera.height as usize);
    per_pixel(w, h, &|_, _| {}, &|x, y| {
        let dir = cam.ray(x as f64 + 0.5, y as f64 + 0.5);
        match intersect(scene, cam.eye, dir) {
            Some(hit) => shading.shade(&hit.frame, -dir, &prepared[hit.material]),
            None => Ok(background(shading.sgs, dir)),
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

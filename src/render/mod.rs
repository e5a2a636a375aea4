//! The shading application (feature `render`): anisotropic BRDFs under environment light, the
//! paper's rendering use of ASGs (ASG-REFERENCE 6).
//!
//! - [`scene`]: the scene format; [`trace`]: camera rays and intersection;
//! - [`envmap`]: lat-long EXR environments and the built-in sky; [`sgfit`]: their SG mixtures;
//! - [`shade`]: per-pixel shading by the ASG method (CPU twin of the GPU kernel) and by ground
//!   truth; [`features`]: what a scene needs (the kernel's specialisation);
//! - [`gpu`]: the shading kernel on the Vulkan device; [`image`]: images and their error.
//!
//! This module's functions render whole images on the CPU: [`render_reference`] (ground truth,
//! threaded, with progress) and [`render_cpu`] (the ASG method in f64).

pub mod envmap;
pub mod features;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod image;
pub mod scene;
pub mod sgfit;
pub mod shade;
pub mod trace;

use std::sync::atomic::{AtomicUsize, Ordering};

use crate::error::Result;
use crate::math::warp::WarpMethod;
use crate::math::Vec3;

use envmap::EnvMap;
use image::Image;
use scene::{Environment, Scene};
use sgfit::RgbSg;
use shade::{shade_asg, shade_reference, Grid, Prepared, Rgb};
use trace::{intersect, CameraBasis};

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
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).min(height.max(1));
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

/// The environment box-filtered down to `height` rows (solid-angle weighted), as (direction,
/// radiance × solid angle) pairs: the quadrature of the diffuse irradiance `∫ L (n·i)⁺ di`
/// (the clamped cosine is smooth, so a coarse map is accurate to ~1e-3).
pub fn irradiance_samples(env: &EnvMap, height: usize) -> Vec<(Vec3<f64>, Rgb)> {
    let f = (env.height() / height.max(1)).max(1);
    let (w, h) = (env.width() / f, env.height() / f);
    let mut out = Vec::with_capacity(w * h);
    for j in 0..h {
        for i in 0..w {
            let mut sum = [0.0f64; 3];
            let mut dir = Vec3::new(0.0, 0.0, 0.0);
            for jj in j * f..(j + 1) * f {
                let omega = env.texel_solid_angle(jj);
                for ii in i * f..(i + 1) * f {
                    let t = env.texel(ii, jj);
                    for k in 0..3 {
                        sum[k] += t[k] as f64 * omega;
                    }
                    dir = dir + env.texel_dir(ii, jj) * omega;
                }
            }
            out.push((dir.normalize(), sum));
        }
    }
    out
}

/// `∫ L(i) (n·i)⁺ di` from [`irradiance_samples`].
pub fn irradiance(samples: &[(Vec3<f64>, Rgb)], n: Vec3<f64>) -> Rgb {
    let mut e = [0.0; 3];
    for (d, l) in samples {
        let c = n.dot(*d);
        if c > 0.0 {
            for k in 0..3 {
                e[k] += l[k] * c;
            }
        }
    }
    e
}

/// The ground-truth image: the true BRDF against the true environment map
/// ([`shade_reference`], composite Gauss–Legendre in half-vector space with `grid`), in f64 on
/// all cores, with `progress(rows done, rows)`. Misses show the environment.
pub fn render_reference(
    scene: &Scene,
    env: &EnvMap,
    prepared: &[Prepared],
    grid: Grid,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Image {
    let cam = CameraBasis::new(&scene.camera);
    let samples = irradiance_samples(env, 64);
    let lookup = |d: Vec3<f64>| env.lookup(d).map(|x| x as f64);
    let (w, h) = (scene.camera.width as usize, scene.camera.height as usize);
    per_pixel(w, h, progress, &|x, y| {
        let dir = cam.ray(x as f64 + 0.5, y as f64 + 0.5);
        match intersect(scene, cam.eye, dir) {
            Some(hit) => {
                let mat = &prepared[hit.material];
                let e = if mat.material.diffuse.iter().any(|&d| d > 0.0) {
                    irradiance(&samples, hit.frame.z())
                } else {
                    [0.0; 3]
                };
                shade_reference(&hit, -dir, mat, &lookup, e, &scene.lights, grid)
            }
            None => lookup(dir),
        }
    })
}

/// The ASG method on the CPU in f64 ([`shade_asg`], the GPU kernel's twin); misses show the SG
/// mixture (what the method sees of the environment).
pub fn render_cpu(scene: &Scene, prepared: &[Prepared], sgs: &[RgbSg], warp: WarpMethod) -> Image {
    let cam = CameraBasis::new(&scene.camera);
    let (w, h) = (scene.camera.width as usize, scene.camera.height as usize);
    per_pixel(w, h, &|_, _| {}, &|x, y| {
        let dir = cam.ray(x as f64 + 0.5, y as f64 + 0.5);
        match intersect(scene, cam.eye, dir) {
            Some(hit) => shade_asg(&hit, -dir, &prepared[hit.material], sgs, &scene.lights, warp),
            None => background(sgs, dir),
        }
    })
}

/// The SG mixture's radiance in direction `dir`.
pub fn background(sgs: &[RgbSg], dir: Vec3<f64>) -> Rgb {
    let mut out = [0.0; 3];
    for s in sgs {
        let e = (-s.nu * (dir - s.axis).length_squared()).exp();
        for k in 0..3 {
            out[k] += s.c[k] * e;
        }
    }
    out
}

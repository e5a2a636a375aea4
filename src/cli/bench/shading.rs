//! Shading (docs/math.md §6.3) in `asg bench`: the built-in three-sphere scene, small, under its
//! sky's fitted SG light, rendered by the ASG method with the full warp and without its cross
//! term, on the CPU (the f64 twin, [`asg::render::render_cpu`], which splits the image over
//! its own scoped threads on every call: its wall time includes spawning them) and the GPU
//! (device time and end to end), against the ground truth under the same SG light (the method's
//! own error, apart from the light fit). One error sample per row: `median err` is the image's
//! relative L2 error, `max err` the largest per-pixel error relative to the reference's brightest
//! pixel. Throughput is pixels per second.

use std::hint::black_box;

use anyhow::Result;
use asg::math::warp::WarpMethod;
use asg::render::{self, features::Features, image::Image, scene::Scene, shade::Grid};

use super::gpu;
use super::timing::{time_runs, GpuTimes, Throughput};
use super::{Backend, Harness, Row};

/// Image size of the shading rows: (width, height).
pub fn size(quick: bool) -> (u32, u32) {
    if quick {
        (72, 24)
    } else {
        (144, 48)
    }
}

/// Measures the shading rows.
pub fn run(h: &mut Harness, quick: bool) -> Result<()> {
    h.pb.set_message("shading (fit + reference)");
    let (w, hgt) = size(quick);
    let scene = Scene::default_scene(w, hgt);
    let env = render::environment(&scene)?;
    let fit = render::sgfit::fit_sgs(&env, scene.sg_lobes, &Default::default())?;
    let sgs = render::features::cull(&fit.lobes);
    let prepared = render::prepare(&scene)?;
    let light = render::TruthLight::of_sgs(&sgs)?;
    let grid = Grid {
        panels: 12,
        nodes: 8,
    };
    let truth = render::render_reference(&scene, &light, &prepared, grid, &|_, _| {});
    let peak = truth.pixels.iter().flatten().fold(0.0f32, |m, &x| m.max(x)) as f64;
    let errors = |img: &Image| -> Vec<Option<f64>> {
        let l2 = img.rel_l2(&truth).unwrap_or(f64::NAN);
        let worst = img
            .pixels
            .iter()
            .zip(&truth.pixels)
            .flat_map(|(a, b)| (0..3).map(move |k| (a[k] as f64 - b[k] as f64).abs()))
            .fold(0.0, f64::max);
        // median = the image's L2, max = the worst pixel (one sample: both kept as they are).
        vec![Some(l2), Some(worst / peak)]
    };
    let pixels = (w * hgt) as usize;
    let row = |m: WarpMethod, backend, errs: Vec<Option<f64>>, wall, device| Row {
        op: "shading".into(),
        method: m.name().to_string(),
        backend,
        samples: 1,
        failed: errs
            .iter()
            .filter(|e| !e.is_some_and(f64::is_finite))
            .count(),
        median_err: errs[0].unwrap_or(f64::NAN),
        max_err: errs[1].unwrap_or(f64::NAN),
        batch: pixels,
        wall,
        device,
    };
    for m in WarpMethod::ALL {
        h.pb.set_message(format!("shading {}", m.name()));
        let img = render::render_cpu(&scene, &prepared, &sgs, m);
        let times = time_runs(h.cfg.runs, || {
            black_box(render::render_cpu(&scene, &prepared, &sgs, m));
        });
        h.rows.push(row(
            m,
            Backend::CpuF64,
            errors(&img),
            Throughput::of(pixels, &times),
            None,
        ));
        if let Some(ctx) = &h.gpu {
            let features = Features::of_scene(&scene, &prepared, &sgs, m);
            let first = gpu::shade(ctx, &scene, &prepared, &sgs, &features)?;
            let mut img = Image::new(w as usize, hgt as usize);
            for (d, p) in img.pixels.iter_mut().zip(&first.value) {
                *d = [p[0], p[1], p[2]];
            }
            let t = GpuTimes::measure(h.cfg.runs, || {
                gpu::shade(ctx, &scene, &prepared, &sgs, &features)
            })?;
            h.rows.push(row(
                m,
                Backend::Gpu,
                errors(&img),
                Throughput::of(pixels, &t.wall),
                Throughput::of(pixels, &t.device),
            ));
        }
        h.pb.inc(1);
    }
    Ok(())
}

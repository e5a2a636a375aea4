//! Shading (docs/math.md §6.3) in `asg bench`: the built-in three-sphere scene, small, under its
//! sky's fitted SG light, rendered by the paper's method (`paper`) with the full warp and without
//! its cross term, on the CPU (the f64 twin, [`asg::render::render_cpu`], a row per task on
//! rayon's global pool) and the GPU
//! (device time and end to end), against the ground truth under the same SG light (the method's
//! own error, apart from the light fit). One error sample per row: `median err` is the image's
//! relative L2 error, `max err` the largest per-pixel error relative to the reference's brightest
//! pixel. Throughput is pixels per second.
//!
//! Beside it, the shading's light loop as a peer workload ([`light_loop`]): per pixel, one warped
//! lobe against the scene's SG lights, `Σ_k ⟨W, SG_k⟩` per channel, by the library's
//! `inner_asg_rgb_sgs` (`inner_asg_sg_paper` per light and channel, as `shade_asg` does), its
//! bulk twin `Bulk::inner_asg_rgb_sgs` (lanes over the lobes, one convolution per light) and by
//! the plain loop a user would write (the convolution at the light's axis, once per light, times
//! its RGB).

use std::hint::black_box;
use std::ops::Range;

use anyhow::Result;
use asg::bulk::Bulk;
use asg::gpu::Context;
use asg::math::inner::inner_asg_rgb_sgs;
use asg::math::warp::WarpMethod;
use asg::math::{Asg, Real, Sg};
use asg::reference;
use asg::render::method::ShadingMethod;
use asg::render::sgfit::RgbSg;
use asg::render::{self, features::Features, image::Image, scene::Scene, shade::Grid};

use super::gpu;
use super::harness::{Backend, Harness, Row};
use super::inputs::{draw, lobe_inputs};
use super::measure::{measure, Operator};
use super::peers::{peer, plain_light_sum, plain_lights, rgb_error, PlainLobe};
use super::timing::{time_runs, GpuTimes, Throughput};

/// The peer table's name of the light-loop workload.
pub const LIGHT_LOOP: &str = "shading light loop";

/// The light loop: the scene's lights as one SG per channel, in both precisions.
pub struct LightLoop<'a> {
    lights64: Vec<[Sg<f64>; 3]>,
    lights32: Vec<[Sg<f32>; 3]>,
    /// The reference `Σ_k ⟨W, SG_k⟩` (RGB) per sample pixel.
    truth: &'a [[f64; 3]],
}

/// The scene's lights, channel by channel, as SGs in `T`.
fn channels<T: Real>(sgs: &[RgbSg]) -> Vec<[Sg<T>; 3]> {
    sgs.iter()
        .map(|s| [0, 1, 2].map(|k| Sg::new(s.axis, s.nu, s.c[k]).expect("fitted light").cast()))
        .collect()
}

impl Operator for LightLoop<'_> {
    type In64 = Asg<f64>;
    type In32 = Asg<f32>;
    type Out = [f64; 3];
    type Out32 = [f32; 3];
    type Soa = Vec<Asg<f32>>;
    const OP: &'static str = LIGHT_LOOP;
    fn backends(&self) -> &'static [Backend] {
        &[
            Backend::CpuF64,
            Backend::CpuF32,
            Backend::CpuBulk,
            Backend::Gpu,
        ]
    }
    fn cpu64(&self, w: &Asg<f64>) -> Option<[f64; 3]> {
        inner_asg_rgb_sgs(w, &self.lights64).ok()
    }
    fn cpu32(&self, w: &Asg<f32>) -> Option<[f32; 3]> {
        inner_asg_rgb_sgs(w, &self.lights32).ok()
    }
    fn bulk(&self, xs: &Vec<Asg<f32>>, out: &mut [Option<[f32; 3]>]) -> bool {
        let mut values = vec![[0.0; 3]; xs.len()];
        match Bulk::new().inner_asg_rgb_sgs(xs, &self.lights32, &mut values) {
            Ok(()) => out.iter_mut().zip(values).for_each(|(o, v)| *o = Some(v)),
            // A lobe the scalar path rejects fails the call: every lobe answered by it instead.
            Err(_) => out.iter_mut().zip(xs).for_each(|(o, x)| *o = self.cpu32(x)),
        }
        true
    }
    fn split(&self, xs: &[Asg<f32>]) -> Vec<Asg<f32>> {
        xs.to_vec()
    }
    fn gpu(
        &self,
        ctx: &Context,
        xs: &Vec<Asg<f32>>,
        range: Range<usize>,
    ) -> Option<gpu::Device<[f32; 3]>> {
        Some(gpu::light_loop(ctx, &xs[range], &self.lights32))
    }
    /// Relative L2 of the RGB sum.
    fn error(&self, i: usize, o: &[f64; 3]) -> Option<f64> {
        rgb_error(*o, self.truth[i])
    }
}

/// Measures the light loop on drawn lobes (the table's integral classes: ordinary, sharp and
/// extreme lobes, random axes) against `sgs`, library and plain loop. The reference is
/// [`asg::reference::inner_asg_sg`] per light (amplitude 1, scaled per channel) on a sixth of
/// the sample (each pixel costs one quadrature per light); the batch is an eighth of the table's, each element costing one inner product per
/// light.
pub fn light_loop(h: &mut Harness, sgs: &[RgbSg], seed: u64) {
    let mut cfg = h.cfg;
    cfg.samples = cfg.samples.div_ceil(6);
    cfg.batch = cfg.batch.div_ceil(8);
    let inputs = draw(&cfg, seed, lobe_inputs);
    let unit: Vec<Sg<f64>> = sgs
        .iter()
        .map(|s| Sg::new(s.axis, s.nu, 1.0).expect("fitted light"))
        .collect();
    let truth = h.pool.indexed(inputs.err64.len(), &h.pb, &|i| {
        let mut t = [0.0; 3];
        for (s, u) in sgs.iter().zip(&unit) {
            let v = reference::inner_asg_sg(&inputs.err64[i], u).value;
            for (t, c) in t.iter_mut().zip(s.c) {
                *t += c * v;
            }
        }
        t
    });
    let op = LightLoop {
        lights64: channels(sgs),
        lights32: channels(sgs),
        truth: &truth,
    };
    measure(h, &inputs.sample(), &op);
    let plain = plain_lights(&op.lights32);
    let sum = |l: &PlainLobe| Some(plain_light_sum(l, &plain));
    peer(h, &inputs, &op, PlainLobe::of, &sum);
}

/// Image size of the shading rows: (width, height).
pub fn size(quick: bool) -> (u32, u32) {
    if quick {
        (72, 24)
    } else {
        (144, 48)
    }
}

/// Measures the shading rows; returns the scene's SG lights (for [`light_loop`]).
pub fn run(h: &mut Harness, quick: bool) -> Result<Vec<RgbSg>> {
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
            let features =
                Features::of_scene(&scene, &prepared, &sgs, m).with_method(ShadingMethod::Paper);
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
    Ok(sgs.clone())
}

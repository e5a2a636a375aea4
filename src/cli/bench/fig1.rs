//! `asg bench --fig1`: the paper's own experiment (its Fig. 1: one ASG against 1, 3, …, 15 SGs
//! for a highly anisotropic BRDF), on our machinery.
//!
//! - **Scene**: [`asg::render::sgndf::fig1_scene`]: one sphere with the built-in scene's
//!   Ashikhmin–Shirley `(88.9, 900)` material under the built-in sky, `size × size` pixels.
//! - **Light**: the sky's fitted SG mixture (the scene's 24 lobes, culled) for every variant
//!   *and* for the reference, so the comparison isolates the BRDF representation (the paper's
//!   question), not the fit of the environment.
//! - **Reference**: [`asg::render::render_reference`] under [`asg::render::TruthLight::of_sgs`]:
//!   the true BRDF integrated in half-vector space.
//! - **Variants**: 1 ASG (the material's own lobe, [`asg::render::shade::Prepared::new`]) and
//!   N = 1, 3, …, 15 isotropic SGs fitted to the true NDF
//!   ([`asg::render::sgndf::fit_sg_ndf`], [`asg::render::shade::Prepared::with_lobes`]), all
//!   rendered by [`asg::render::render_cpu`] (warp, frozen factors, inner products with the
//!   light's SGs: the same code path for every lobe), plus the 1-ASG variant on the Vulkan device
//!   when there is one (the kernel holds on-axis lobes only).
//! - **Measured**: the NDF fit's relative L2 against the true `D`, the image's relative L2 against
//!   the reference (whole image, the project's metric, and over the sphere's pixels only: misses
//!   show the same SG sky in both images), CPU render time (best and median of `runs`, after
//!   one warm-up run), GPU host and device time (best of `runs`).
//!
//! Writes `fig1.md` (the table, also on stdout) and `fig1.csv` into `--out`.

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result};
use asg::math::warp::WarpMethod;
use asg::render::features::{cull, Features};
use asg::render::image::Image;
use asg::render::sgfit::{fit_sgs, FitOptions};
use asg::render::sgndf::{
    coarse_grid, fig1_scene, fit_on, NdfQuadrature, SgNdfOptions, FIG1_COUNTS, PAPER_FIG1,
};
use asg::render::shade::{local_frame, ndf_model, Grid, Prepared};
use asg::render::trace::{intersect, CameraBasis};
use asg::render::{self, TruthLight};
use indicatif::{ProgressBar, ProgressStyle};

/// One variant of the experiment.
#[derive(Clone, Debug)]
pub struct Fig1Row {
    /// "1 ASG" or "N SGs".
    pub variant: String,
    /// NDF lobes.
    pub lobes: usize,
    /// `asg` (the model's own lobe) or `sg` (fitted isotropic lobes).
    pub kind: &'static str,
    /// Backend: `cpu-f64` or `gpu-f32`.
    pub backend: &'static str,
    /// Relative L2 of the NDF lobes against the true `D`.
    pub ndf_rel_l2: f64,
    /// Relative L2 of the image against the reference (all pixels).
    pub image_rel_l2: f64,
    /// Relative L2 over the sphere's pixels only.
    pub sphere_rel_l2: f64,
    /// Best host time of the render.
    pub best: Duration,
    /// Median host time of the render.
    pub median: Duration,
    /// Best device time (GPU rows).
    pub device: Option<Duration>,
    /// The paper's `(L2, fps)` for this lobe count.
    pub paper: Option<(f64, f64)>,
}

/// Options of the experiment.
pub struct Fig1Options<'a> {
    /// Image side in pixels.
    pub size: u32,
    /// Timed runs per variant.
    pub runs: usize,
    /// Skip the Vulkan device.
    pub no_gpu: bool,
    /// Output folder.
    pub out: &'a Path,
}

fn best_and_median(mut t: Vec<Duration>) -> (Duration, Duration) {
    t.sort();
    (t[0], t[t.len() / 2])
}

/// Relative L2 over the pixels where `mask` is set.
fn masked_rel_l2(a: &Image, reference: &Image, mask: &[bool]) -> f64 {
    let (mut num, mut den) = (0.0f64, 0.0f64);
    for ((x, y), &m) in a.pixels.iter().zip(&reference.pixels).zip(mask) {
        if !m {
            continue;
        }
        for k in 0..3 {
            let (p, q) = (x[k] as f64, y[k] as f64);
            num += (p - q) * (p - q);
            den += q * q;
        }
    }
    (num / den.max(1e-300)).sqrt()
}

fn pct(x: f64) -> String {
    if x >= 0.1 {
        format!("{:.1} %", 100.0 * x)
    } else if x >= 1e-3 {
        format!("{:.2} %", 100.0 * x)
    } else {
        format!("{:.3} %", 100.0 * x)
    }
}

fn ms(d: Duration) -> String {
    format!("{:.1} ms", d.as_secs_f64() * 1e3)
}

/// Runs the experiment; prints and writes its table.
pub fn run(opts: &Fig1Options<'_>) -> Result<Vec<Fig1Row>> {
    let started = Instant::now();
    let scene = fig1_scene(opts.size);
    let runs = opts.runs.max(1);
    println!(
        "asg bench --fig1: the paper's Fig. 1 on one sphere, Ashikhmin-Shirley (88.9, 900), \
         built-in sky as {} SG lobes, {}x{} pixels; CPU times best of {runs} (after a warm-up)",
        scene.sg_lobes, opts.size, opts.size
    );
    let env = render::environment(&scene)?;
    let fit = fit_sgs(&env, scene.sg_lobes, &FitOptions::default())?;
    let sgs = cull(&fit.lobes);
    let light = TruthLight::of_sgs(&sgs)?;
    let asg_prepared = render::prepare(&scene)?;

    let pb = ProgressBar::new(u64::from(scene.camera.height));
    pb.set_style(
        ProgressStyle::with_template("{msg:<28} [{bar:40}] {pos}/{len} ({elapsed})")
            .expect("template")
            .progress_chars("=> "),
    );
    pb.set_message("reference (true BRDF)");
    let t = Instant::now();
    let grid = Grid {
        panels: 16,
        nodes: 8,
    };
    let reference = render::render_reference(&scene, &light, &asg_prepared, grid, &|d, _| {
        pb.set_position(d as u64)
    });
    pb.finish_and_clear();
    let reference_time = t.elapsed();

    // Which pixels see the sphere.
    let cam = CameraBasis::new(&scene.camera);
    let (w, h) = (scene.camera.width as usize, scene.camera.height as usize);
    let mask: Vec<bool> = (0..w * h)
        .map(|k| {
            let dir = cam.ray((k % w) as f64 + 0.5, (k / w) as f64 + 0.5);
            intersect(&scene, cam.eye, dir).is_some()
        })
        .collect();

    let material = &scene.materials[0];
    let model = ndf_model(&material.ndf);
    let fit_opts = SgNdfOptions::default();
    let fine = NdfQuadrature::new(&model, fit_opts.grid)?;
    let coarse = NdfQuadrature::new(&model, coarse_grid(fit_opts.grid))?;
    let own = model.lobes(&local_frame())?;

    let time_cpu = |prepared: &[Prepared]| -> (Image, Duration, Duration) {
        let mut img = render::render_cpu(&scene, prepared, &sgs, WarpMethod::Full);
        let mut times = Vec::with_capacity(runs);
        for _ in 0..runs {
            let t = Instant::now();
            img = render::render_cpu(&scene, prepared, &sgs, WarpMethod::Full);
            times.push(t.elapsed());
        }
        let (b, m) = best_and_median(times);
        (img, b, m)
    };
    let paper = |n: usize| {
        PAPER_FIG1
            .iter()
            .find(|p| p.0 == n)
            .map(|&(_, l2, fps)| (l2, fps))
    };

    // A row: the variant (`kind`, lobe count, backend, its NDF error) and its image's errors
    // against the reference, with the render's times (best, median, device).
    let row = |variant: String,
               (kind, lobes, backend): (&'static str, usize, &'static str),
               ndf_rel_l2: f64,
               img: &Image,
               (best, median, device): (Duration, Duration, Option<Duration>)|
     -> Result<Fig1Row> {
        Ok(Fig1Row {
            variant,
            lobes,
            kind,
            backend,
            ndf_rel_l2,
            image_rel_l2: img.rel_l2(&reference)?,
            sphere_rel_l2: masked_rel_l2(img, &reference, &mask),
            best,
            median,
            device,
            paper: paper(if kind == "asg" { 0 } else { lobes }),
        })
    };

    let mut rows = Vec::new();
    let mut images = Vec::new();
    let (img, best, median) = time_cpu(&asg_prepared);
    let asg_ndf_rel_l2 = fine.rel_l2(&own);
    rows.push(row(
        "1 ASG".into(),
        ("asg", 1, "cpu-f64"),
        asg_ndf_rel_l2,
        &img,
        (best, median, None),
    )?);
    images.push(("fig1-asg".to_string(), img));

    if !opts.no_gpu {
        match super::gpu::open() {
            Ok(ctx) => {
                let features = Features::of_scene(&scene, &asg_prepared, &sgs, WarpMethod::Full);
                super::gpu::shade(&ctx, &scene, &asg_prepared, &sgs, &features)?;
                let (mut host, mut dev) = (Vec::new(), Vec::new());
                let mut last = None;
                for _ in 0..runs {
                    let t = Instant::now();
                    let r = super::gpu::shade(&ctx, &scene, &asg_prepared, &sgs, &features)?;
                    host.push(t.elapsed());
                    if let Some(d) = r.device_time {
                        dev.push(d);
                    }
                    last = Some(r.value);
                }
                let px = last.expect("at least one run");
                let mut img = Image::new(w, h);
                for (d, s) in img.pixels.iter_mut().zip(&px) {
                    *d = [s[0], s[1], s[2]];
                }
                let (best, median) = best_and_median(host);
                rows.push(row(
                    format!("1 ASG ({})", super::gpu::name(&ctx)),
                    ("asg", 1, "gpu-f32"),
                    asg_ndf_rel_l2,
                    &img,
                    (best, median, dev.into_iter().min()),
                )?);
            }
            Err(e) => println!("device: none ({e}): GPU row omitted"),
        }
    }

    for n in FIG1_COUNTS {
        let t = Instant::now();
        let f = fit_on(&coarse, &fine, &model, n, fit_opts.iterations)?;
        let fit_time = t.elapsed();
        let prepared = vec![Prepared::with_lobes(material, &f.lobes)?];
        let (img, best, median) = time_cpu(&prepared);
        let numax = f.lobes.iter().map(|l| l.lambda()).fold(0.0f64, f64::max);
        println!(
            "  {n:>2} SGs: NDF fit rel L2 {:.3e} in {:.2?} ({} refinement steps, max nu {numax:.0})",
            f.rel_l2, fit_time, f.iterations
        );
        rows.push(row(
            format!("{n} SG{}", if n == 1 { "" } else { "s" }),
            ("sg", n, "cpu-f64"),
            f.rel_l2,
            &img,
            (best, median, None),
        )?);
        images.push((format!("fig1-sg{n:02}"), img));
    }

    let table = markdown(&rows);
    let mut summary = String::new();
    let cpu = |kind: &str, n: usize| {
        rows.iter()
            .find(|r| r.kind == kind && r.lobes == n && r.backend == "cpu-f64")
    };
    if let (Some(a), Some(s15)) = (cpu("asg", 1), cpu("sg", 15)) {
        let ratio = s15.best.as_secs_f64() / a.best.as_secs_f64();
        summary += &format!(
            "\nCPU time 15 SGs / 1 ASG: {ratio:.2}x (paper: 125 fps / 17 fps = {:.2}x); \
             image error 15 SGs {} vs 1 ASG {} (paper 0.11 % vs 0.10 %)\n",
            125.0 / 17.0,
            pct(s15.image_rel_l2),
            pct(a.image_rel_l2)
        );
        if let Some(k) = rows
            .iter()
            .filter(|r| r.kind == "sg")
            .find(|r| r.image_rel_l2 <= a.image_rel_l2)
        {
            summary += &format!(
                "fewest SGs whose image error is at most 1 ASG's: {} ({} vs {}), {:.2}x its CPU time\n",
                k.lobes,
                pct(k.image_rel_l2),
                pct(a.image_rel_l2),
                k.best.as_secs_f64() / a.best.as_secs_f64()
            );
        } else {
            summary += "no SG count up to 15 reaches 1 ASG's image error\n";
        }
    }
    summary += &format!(
        "reference: {}x{} half-vector nodes per pixel under the same SG light, {:.1} s; \
         sphere = {} of {} pixels; all CPU rows run render_cpu (warp full) on {} threads\n",
        8 * grid.panels,
        8 * grid.panels,
        reference_time.as_secs_f64(),
        mask.iter().filter(|&&m| m).count(),
        mask.len(),
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    print!("\n{table}{summary}");

    std::fs::create_dir_all(opts.out)
        .with_context(|| format!("cannot create the output folder {}", opts.out.display()))?;
    let md = opts.out.join("fig1.md");
    std::fs::write(&md, format!("{table}{summary}"))
        .with_context(|| format!("writing {}", md.display()))?;
    let csv_path = opts.out.join("fig1.csv");
    std::fs::write(&csv_path, csv(&rows))
        .with_context(|| format!("writing {}", csv_path.display()))?;
    reference.write_png(&opts.out.join("fig1-reference.png"), 0.0)?;
    for (name, img) in &images {
        img.write_png(&opts.out.join(format!("{name}.png")), 0.0)?;
    }
    println!(
        "wrote {}, {} and fig1-*.png in {:.1} s",
        md.display(),
        csv_path.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(rows)
}

/// The Markdown table.
pub fn markdown(rows: &[Fig1Row]) -> String {
    let mut s = String::from(
        "| variant | backend | NDF fit rel. L2 | image rel. L2 (all) | image rel. L2 (sphere) | time best | time median | device | fps (best) | paper L2 | paper fps |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let fps = 1.0 / r.device.unwrap_or(r.best).as_secs_f64().max(1e-12);
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {:.0} | {} | {} |\n",
            r.variant,
            r.backend,
            pct(r.ndf_rel_l2),
            pct(r.image_rel_l2),
            pct(r.sphere_rel_l2),
            ms(r.best),
            ms(r.median),
            r.device.map_or("—".into(), ms),
            fps,
            r.paper.map_or("—".into(), |p| pct(p.0)),
            r.paper.map_or("—".into(), |p| format!("{:.0}", p.1)),
        );
    }
    s
}

/// The CSV (header, one line per variant).
pub fn csv(rows: &[Fig1Row]) -> String {
    let mut s = String::from(
        "variant,kind,lobes,backend,ndf_rel_l2,image_rel_l2,sphere_rel_l2,best_ms,median_ms,device_ms,paper_l2,paper_fps\n",
    );
    let opt = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v}"));
    for r in rows {
        s += &format!(
            "{},{},{},{},{:e},{:e},{:e},{},{},{},{},{}\n",
            r.variant.replace(',', ";"),
            r.kind,
            r.lobes,
            r.backend,
            r.ndf_rel_l2,
            r.image_rel_l2,
            r.sphere_rel_l2,
            r.best.as_secs_f64() * 1e3,
            r.median.as_secs_f64() * 1e3,
            opt(r.device.map(|d| d.as_secs_f64() * 1e3)),
            opt(r.paper.map(|p| p.0)),
            opt(r.paper.map(|p| p.1)),
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masked_error_ignores_unmasked_pixels() {
        let mut a = Image::new(2, 1);
        let mut b = Image::new(2, 1);
        a.pixels = vec![[1.0; 3], [5.0; 3]];
        b.pixels = vec![[2.0; 3], [5.0; 3]];
        assert!((masked_rel_l2(&a, &b, &[true, false]) - 0.5).abs() < 1e-12);
    }
}

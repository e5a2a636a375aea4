//! `asg render` and the main job: render a scene (the built-in default or a scene file) by the
//! shading methods with a GPU kernel (`ShadingMethod::on_gpu`, [`ShadingMethod::ACCURATE`] first;
//! those that take the paper's warp with the full warp and without its cross term, the per-light
//! ones also with per-pixel culling) on the Vulkan device and on the CPU, against two ground-truth renders; write EXR (alpha =
//! hit mask) and PNG images, a false-colour error image per variant and a contact sheet
//! (reference | method | error), and print a table of relative L2 error (whole image, object
//! pixels, per object) and run time.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result};
use asg::math::warp::WarpMethod;
use asg::render;
use asg::render::features::{cull, Features};
use asg::render::image::{error_image, write_sheet, Image};
use asg::render::method::{order_for_culling, Shading, ShadingMethod};
use asg::render::scene::{Scene, MAX_IMAGE_SIDE, MAX_SG_LOBES};
use asg::render::sgfit::{fit_sgs_with_progress, FitOptions, RgbSg};
use asg::render::shade::Grid;
use indicatif::{ProgressBar, ProgressStyle};

/// The most Gauss–Legendre panels per axis of the reference quadrature: 128 panels are
/// (8·128)² ≈ 10⁶ nodes per pixel, hours for the default image; more is a typo, not a request.
pub const MAX_REFERENCE_PANELS: usize = 128;

/// A clap parser for a count in `1..=max` (0 is meaningless; the limit is named in the error).
fn count(max: usize) -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::new().range(1..=max as u64)
}

/// A clap parser for an image side in pixels.
fn side() -> clap::builder::RangedU64ValueParser<u32> {
    clap::builder::RangedU64ValueParser::new().range(1..=u64::from(MAX_IMAGE_SIDE))
}

/// A clap parser for a shading method with a GPU kernel (`asg render --method`).
fn gpu_method() -> impl clap::builder::TypedValueParser<Value = ShadingMethod> {
    use clap::builder::TypedValueParser as _;
    let names: Vec<&'static str> = ShadingMethod::on_gpu().iter().map(|m| m.name()).collect();
    clap::builder::PossibleValuesParser::new(names)
        .try_map(|name| ShadingMethod::from_name(&name).ok_or("not a shading method"))
}

/// Options of `asg render`.
#[derive(clap::Args, Debug, Clone)]
pub struct RenderArgs {
    /// Scene file (JSON, see `asg::render::scene`); default: the built-in three-sphere scene.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Output folder for the images (created; it must be writable).
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Image width, 1..=8192 (the built-in scene only; a scene file sets its own).
    #[arg(long, default_value_t = 288, value_parser = side())]
    pub width: u32,
    /// Image height, 1..=8192 (the built-in scene only).
    #[arg(long, default_value_t = 96, value_parser = side())]
    pub height: u32,
    /// Gauss–Legendre panels per axis of the reference quadrature (8 nodes each), 1..=128.
    #[arg(long, default_value_t = 16, value_parser = count(MAX_REFERENCE_PANELS))]
    pub reference_panels: usize,
    /// Skip the Vulkan device (CPU variants only).
    #[arg(long)]
    pub no_gpu: bool,
    /// Override the scene's SG lobe count, 1..=256.
    #[arg(long, value_parser = count(MAX_SG_LOBES))]
    pub sg_lobes: Option<usize>,
    /// Shading method to render, one with a GPU kernel (default: all of them, the most accurate
    /// first).
    #[arg(long, value_parser = gpu_method())]
    pub method: Option<ShadingMethod>,
    /// Per-pixel culling fraction of the extra `<method>, culled` rows of the per-light methods:
    /// a lobe whose bound is at most this fraction of the pixel's running total is skipped (0: no
    /// such rows).
    #[arg(long, default_value_t = 1e-3)]
    pub pixel_cull: f64,
}

impl Default for RenderArgs {
    fn default() -> Self {
        Self {
            scene: None,
            out: PathBuf::from("out"),
            width: 288,
            height: 96,
            reference_panels: 16,
            no_gpu: false,
            sg_lobes: None,
            method: None,
            pixel_cull: 1e-3,
        }
    }
}

/// One row of the table.
struct Row {
    variant: String,
    rel_l2: Option<f64>,
    rel_l2_sg: Option<f64>,
    /// Against the true-map reference on object pixels: all of them, then per object.
    objects: Option<(f64, Vec<Option<f64>>)>,
    /// Against the SG-light reference on object pixels: all of them, then per object.
    objects_sg: Option<(f64, Vec<Option<f64>>)>,
    time: Duration,
    device_time: Option<Duration>,
}

/// The pixel sets of the errors: the hit mask and each object's pixels.
struct Pixels {
    objects: Vec<Option<usize>>,
    count: usize,
}

impl Pixels {
    fn mask(&self) -> Vec<bool> {
        self.objects.iter().map(Option::is_some).collect()
    }

    fn alpha(&self) -> Vec<f32> {
        self.objects
            .iter()
            .map(|o| o.map_or(0.0, |_| 1.0))
            .collect()
    }

    /// Relative L2 on object pixels, then per object (`None` for an object with no pixels).
    fn errors(&self, img: &Image, reference: &Image) -> Option<(f64, Vec<Option<f64>>)> {
        let all = img
            .rel_l2_where(reference, |k| self.objects[k].is_some())
            .ok()?;
        let per = (0..self.count)
            .map(|j| {
                img.rel_l2_where(reference, |k| self.objects[k] == Some(j))
                    .ok()
            })
            .collect();
        Some((all, per))
    }
}

/// Full scale of the false-colour error images (relative error per pixel).
const ERROR_SCALE: f64 = 0.1;

/// Writes a variant's images: EXR with the hit mask as alpha, PNG, the false-colour error against
/// `reference_sg` and the contact sheet (reference | method | error).
fn save_variant(
    img: &Image,
    reference_sg: &Image,
    px: &Pixels,
    out: &Path,
    name: &str,
) -> Result<()> {
    img.write_exr_alpha(&out.join(format!("{name}.exr")), &px.alpha())?;
    img.write_png(&out.join(format!("{name}.png")), 0.0)?;
    let err = error_image(img, reference_sg, &px.mask(), ERROR_SCALE)?;
    let (w, h) = (img.width, img.height);
    write_sheet(&out.join(format!("{name}-error.png")), w, h, &[&err])?;
    write_sheet(
        &out.join(format!("{name}-sheet.png")),
        w,
        h,
        &[&reference_sg.preview(0.0), &img.preview(0.0), &err],
    )?;
    Ok(())
}

fn bar(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template("{msg:<28} [{bar:40}] {pos}/{len} ({elapsed})")
            .expect("template")
            .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb
}

fn save(img: &Image, px: &Pixels, out: &Path, name: &str) -> Result<()> {
    img.write_exr_alpha(&out.join(format!("{name}.exr")), &px.alpha())?;
    img.write_png(&out.join(format!("{name}.png")), 0.0)?;
    Ok(())
}

/// Runs `asg render` (and, with default options, the main job).
pub fn run(args: &RenderArgs) -> Result<()> {
    let mut scene = match &args.scene {
        Some(p) => Scene::load(p)?,
        None => Scene::default_scene(args.width, args.height),
    };
    if let Some(n) = args.sg_lobes {
        scene.sg_lobes = n;
    }
    scene.validate()?;
    if !(1..=MAX_REFERENCE_PANELS).contains(&args.reference_panels) {
        anyhow::bail!(
            "--reference-panels {} not in 1..={MAX_REFERENCE_PANELS}",
            args.reference_panels
        );
    }
    writable_folder(&args.out)?;
    let out = &args.out;
    println!(
        "asg render: {} ({}x{}, {} objects), images into {}/",
        args.scene
            .as_ref()
            .map_or("built-in scene".into(), |p| p.display().to_string()),
        scene.camera.width,
        scene.camera.height,
        scene.objects.len(),
        out.display()
    );

    let env = render::environment(&scene)?;
    for w in env.warnings() {
        println!("environment: warning: {w}");
    }
    if args.scene.is_none() {
        env.write_exr(out.join("environment.exr"))?;
        env.write_png(out.join("environment.png"), 0.0)?;
    }
    let prepared = render::prepare(&scene)?;

    let t = Instant::now();
    let pb = bar(0, "fitting SG lobes");
    let fit = fit_sgs_with_progress(&env, scene.sg_lobes, &FitOptions::default(), &mut |p| {
        pb.set_length(p.total as u64);
        pb.set_position(p.step as u64);
    })?;
    pb.finish_and_clear();
    // Brightest first: the order in which per-pixel culling works best.
    let sgs: Vec<RgbSg> = order_for_culling(&cull(&fit.lobes));
    println!(
        "environment: {}x{} texels, {} SG lobes (after culling {}) fitted in {:.2?}: rel L2 {:.3e}, energy ratio {:.4}/{:.4}/{:.4}",
        env.width(),
        env.height(),
        fit.lobes.len(),
        sgs.len(),
        t.elapsed(),
        fit.rel_l2,
        fit.energy_ratio[0],
        fit.energy_ratio[1],
        fit.energy_ratio[2]
    );

    let px = Pixels {
        objects: render::object_map(&scene),
        count: scene.objects.len(),
    };
    let grid = Grid {
        panels: args.reference_panels,
        nodes: 8,
    };
    // Two ground truths: under the true map (what a user sees: the fit's error included) and
    // under the fitted SG light (the ASG method's own error: NDF fit, warp, frozen factors,
    // inner products).
    let map_light = render::TruthLight::of_envmap(&env)?;
    let sg_light = render::TruthLight::of_sgs(&sgs)?;
    let mut truth = Vec::new();
    for (name, light) in [("reference", &map_light), ("reference-sg-light", &sg_light)] {
        let pb = bar(
            scene.camera.height as u64,
            &format!("{name} (f64, true BRDF)"),
        );
        let t = Instant::now();
        let img = render::render_reference(&scene, light, &prepared, grid, &|done, _| {
            pb.set_position(done as u64)
        });
        pb.finish_and_clear();
        save(&img, &px, out, name)?;
        truth.push((img, t.elapsed()));
    }
    let (reference, reference_sg) = (&truth[0].0, &truth[1].0);

    let mut rows = vec![
        Row {
            variant: format!("reference, true map ({}² nodes/pixel)", 8 * grid.panels),
            rel_l2: None,
            rel_l2_sg: reference.rel_l2(reference_sg).ok(),
            objects: None,
            objects_sg: px.errors(reference, reference_sg),
            time: truth[0].1,
            device_time: None,
        },
        Row {
            variant: "reference, SG light".into(),
            rel_l2: reference_sg.rel_l2(reference).ok(),
            rel_l2_sg: None,
            objects: px.errors(reference_sg, reference),
            objects_sg: None,
            time: truth[1].1,
            device_time: None,
        },
    ];

    let gpu = if args.no_gpu { None } else { gpu_context() };
    let methods: Vec<ShadingMethod> = match args.method {
        Some(m) => vec![m],
        None => ShadingMethod::on_gpu(),
    };
    if !(args.pixel_cull.is_finite() && (0.0..1.0).contains(&args.pixel_cull)) {
        anyhow::bail!(
            "--pixel-cull {}: needs a fraction in [0, 1)",
            args.pixel_cull
        );
    }
    let cull_ppm = (args.pixel_cull * 1e6).round() as u32;
    let mut names = Vec::new();
    // One row per ASG render: saved with its error images, compared with both ground truths.
    let mut row = |img: &Image, name: String, variant: String, time, device_time| -> Result<()> {
        save_variant(img, reference_sg, &px, out, &name)?;
        names.push(name);
        rows.push(Row {
            variant,
            rel_l2: Some(img.rel_l2(reference)?),
            rel_l2_sg: Some(img.rel_l2(reference_sg)?),
            objects: px.errors(img, reference),
            objects_sg: px.errors(img, reference_sg),
            time,
            device_time,
        });
        Ok(())
    };
    // (method, warp, culling in millionths, label, file name).
    let mut variants = Vec::new();
    for method in methods {
        let name = method.name();
        if method.uses_warp() {
            for warp in WarpMethod::ALL {
                let (label, file) = (
                    format!("{name}, warp {}", warp.name()),
                    format!("{name}-{}", warp.name()),
                );
                variants.push((method, warp, 0, label, file));
            }
            continue;
        }
        variants.push((
            method,
            WarpMethod::Full,
            0,
            name.to_string(),
            name.to_string(),
        ));
        if cull_ppm > 0 {
            let label = format!("{name}, culled {:e}", args.pixel_cull);
            variants.push((
                method,
                WarpMethod::Full,
                cull_ppm,
                label,
                format!("{name}-culled"),
            ));
        }
    }
    for (method, warp, ppm, label, file) in variants {
        {
            if let Some(ctx) = &gpu {
                let features = Features {
                    pixel_cull_ppm: ppm,
                    ..Features::of_scene(&scene, &prepared, &sgs, warp).with_method(method)
                };
                // Warm-up: the first call builds the specialised pipeline.
                render::raytrace::render_gpu(ctx, &scene, &prepared, &sgs, &features)?;
                let t = Instant::now();
                let r = render::raytrace::render_gpu(ctx, &scene, &prepared, &sgs, &features)?;
                let time = t.elapsed();
                let img = rgba_to_image(&r.value, scene.camera.width, scene.camera.height);
                let (name, variant) = (format!("asg-gpu-{file}"), format!("{label}, GPU f32"));
                row(&img, name, variant, time, r.device_time)?;
            }
            let t = Instant::now();
            let shading = Shading::new(method, &sgs, &scene.lights)
                .with_warp(warp)
                .with_pixel_cull(f64::from(ppm) * 1e-6);
            let img = render::render_cpu_with(&scene, &prepared, &shading)?;
            let time = t.elapsed();
            let (name, variant) = (format!("asg-cpu-{file}"), format!("{label}, CPU f64"));
            row(&img, name, variant, time, None)?;
        }
    }
    if gpu.is_none() && !args.no_gpu {
        println!("(no Vulkan device: GPU rows skipped; install mesa-vulkan-drivers libvulkan1)");
    }
    drop(gpu);

    let pct = |x: Option<f64>| x.map_or("—".to_string(), |x| format!("{:.2} %", 100.0 * x));
    let objects = |against: &str| -> String {
        (0..px.count)
            .map(|j| format!("object {j} vs {against}"))
            .collect::<Vec<_>>()
            .join(" | ")
    };
    println!(
        "\n| variant | image vs reference (true map) | image vs reference (SG light) | object \
         pixels vs true map | {} | object pixels vs SG light | {} | time (host) | time (device) |",
        objects("true map"),
        objects("SG light")
    );
    println!(
        "|---|---|---|{}|{}---|---|",
        "---|".repeat(px.count + 1),
        "---|".repeat(px.count)
    );
    let cells = |o: &Option<(f64, Vec<Option<f64>>)>| -> String {
        let (all, per) = match o {
            Some((all, per)) => (Some(*all), per.clone()),
            None => (None, vec![None; px.count]),
        };
        std::iter::once(all)
            .chain(per)
            .map(pct)
            .collect::<Vec<_>>()
            .join(" | ")
    };
    for r in &rows {
        println!(
            "| {} | {} | {} | {} | {} | {:.1} ms | {} |",
            r.variant,
            pct(r.rel_l2),
            pct(r.rel_l2_sg),
            cells(&r.objects),
            cells(&r.objects_sg),
            r.time.as_secs_f64() * 1e3,
            r.device_time
                .map_or("—".into(), |d| format!("{:.2} ms", d.as_secs_f64() * 1e3))
        );
    }
    println!(
        "\nimages in {}/: reference, reference-sg-light, {} (.exr with the hit mask as alpha, .png; \
         -error.png: per-pixel relative error against the SG-light reference, black 0 → blue → green \
         → yellow → red {:.0} %, magenta to {:.0} %, white beyond, background grey; -sheet.png: \
         reference | method | error){}",
        out.display(),
        names.join(", "),
        100.0 * ERROR_SCALE,
        200.0 * ERROR_SCALE,
        if args.scene.is_none() { ", environment" } else { "" }
    );
    Ok(())
}

/// Creates `dir` and checks that a file can be written in it, before any long work is done.
fn writable_folder(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create the output folder {}", dir.display()))?;
    let probe = dir.join(".asg-write-test");
    std::fs::write(&probe, b"")
        .and_then(|()| std::fs::remove_file(&probe))
        .with_context(|| format!("cannot write into the output folder {}", dir.display()))
}

fn gpu_context() -> Option<asg::gpu::Context> {
    match asg::gpu::Context::with_options(&asg::gpu::ContextOptions::default().with_env()) {
        Ok(c) => {
            println!("device: {}", c.info().name);
            Some(c)
        }
        Err(e) => {
            println!("device: none ({e})");
            None
        }
    }
}

fn rgba_to_image(px: &[[f32; 4]], width: u32, height: u32) -> Image {
    let mut img = Image::new(width as usize, height as usize);
    for (d, s) in img.pixels.iter_mut().zip(px) {
        *d = [s[0], s[1], s[2]];
    }
    img
}

/// `asg sky`: writes the built-in environment as a lat-long EXR (and a PNG preview).
pub fn write_sky(path: &Path, height: usize) -> Result<()> {
    let env = asg::render::envmap::EnvMap::default_sky(height)?;
    env.write_exr(path)?;
    let png = path.with_extension("png");
    env.write_png(&png, 0.0)?;
    println!(
        "wrote {} and {} ({}x{})",
        path.display(),
        png.display(),
        env.width(),
        env.height()
    );
    Ok(())
}

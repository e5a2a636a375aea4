//! `asg render` and the main job: render a scene (the built-in default or a scene file) by the
//! ASG method on the Vulkan device and on the CPU, with the full warp and without its cross term,
//! against a ground-truth render; write EXR and PNG images and print a table of relative L2
//! error and run time.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result};
use asg::math::warp::WarpMethod;
use asg::render;
use asg::render::features::{cull, Features};
use asg::render::image::Image;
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
    /// Override the scene's SG lobe count, 1..=64.
    #[arg(long, value_parser = count(MAX_SG_LOBES))]
    pub sg_lobes: Option<usize>,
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
        }
    }
}

/// One row of the table.
struct Row {
    variant: String,
    rel_l2: Option<f64>,
    rel_l2_sg: Option<f64>,
    time: Duration,
    device_time: Option<Duration>,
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

fn save(img: &Image, out: &Path, name: &str) -> Result<()> {
    img.write_exr(&out.join(format!("{name}.exr")))?;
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
    let sgs: Vec<RgbSg> = cull(&fit.lobes);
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
        save(&img, out, name)?;
        truth.push((img, t.elapsed()));
    }
    let (reference, reference_sg) = (&truth[0].0, &truth[1].0);

    let mut rows = vec![
        Row {
            variant: format!("reference, true map ({}² nodes/pixel)", 8 * grid.panels),
            rel_l2: None,
            rel_l2_sg: reference.rel_l2(reference_sg).ok(),
            time: truth[0].1,
            device_time: None,
        },
        Row {
            variant: "reference, SG light".into(),
            rel_l2: reference_sg.rel_l2(reference).ok(),
            rel_l2_sg: None,
            time: truth[1].1,
            device_time: None,
        },
    ];

    let gpu = if args.no_gpu { None } else { gpu_context() };
    // One row per ASG render: saved, and compared with both ground truths.
    let mut row = |img: &Image, file: String, variant: String, time, device_time| -> Result<()> {
        save(img, out, &file)?;
        rows.push(Row {
            variant,
            rel_l2: Some(img.rel_l2(reference)?),
            rel_l2_sg: Some(img.rel_l2(reference_sg)?),
            time,
            device_time,
        });
        Ok(())
    };
    for warp in WarpMethod::ALL {
        let name = warp.name();
        if let Some(ctx) = &gpu {
            let features = Features::of_scene(&scene, &prepared, &sgs, warp);
            // Warm-up: the first call builds the specialised pipeline.
            render::gpu::render_gpu(ctx, &scene, &prepared, &sgs, &features)?;
            let t = Instant::now();
            let r = render::gpu::render_gpu(ctx, &scene, &prepared, &sgs, &features)?;
            let time = t.elapsed();
            let img = rgba_to_image(&r.value, scene.camera.width, scene.camera.height);
            let variant = format!("ASG, warp {name}, GPU f32");
            row(
                &img,
                format!("asg-gpu-{name}"),
                variant,
                time,
                r.device_time,
            )?;
        }
        let t = Instant::now();
        let img = render::render_cpu(&scene, &prepared, &sgs, warp);
        let time = t.elapsed();
        let variant = format!("ASG, warp {name}, CPU f64");
        row(&img, format!("asg-cpu-{name}"), variant, time, None)?;
    }
    if gpu.is_none() && !args.no_gpu {
        println!("(no Vulkan device: GPU rows skipped; install mesa-vulkan-drivers libvulkan1)");
    }
    drop(gpu);

    let pct = |x: Option<f64>| x.map_or("—".to_string(), |x| format!("{:.2} %", 100.0 * x));
    println!(
        "\n| variant | rel. L2 vs reference (true map) | rel. L2 vs reference (SG light) | time (host) | time (device) |"
    );
    println!("|---|---|---|---|---|");
    for r in &rows {
        println!(
            "| {} | {} | {} | {:.1} ms | {} |",
            r.variant,
            pct(r.rel_l2),
            pct(r.rel_l2_sg),
            r.time.as_secs_f64() * 1e3,
            r.device_time
                .map_or("—".into(), |d| format!("{:.2} ms", d.as_secs_f64() * 1e3))
        );
    }
    println!(
        "\nimages in {}/: reference, reference-sg-light, asg-{{gpu,cpu}}-{{full,no-cross}} (.exr and .png){}",
        out.display(),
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
    match asg::gpu::Context::new() {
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

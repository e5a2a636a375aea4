//! `asg bench`: error against run time for every operator, method and backend, beside what a
//! user would write instead (plain loops), with every number saying how it was measured.
//!
//! For each operator and method (eval; integral: exact, closed, closed-k3, paper, refit, simple;
//! product: laplace, paper; convolve; inner products asg·sg and asg·asg (with either product
//! method and the exact integral); warp: full, no-cross; shading) on each backend — `cpu-f64`
//! and `cpu-f32` (the library's Rust math on a warm rayon pool, every core), `plain-f32` (the
//! peers: the straightforward scalar loop a user would write, same pool; [`peers`]),
//! `cpu-bulk-f32` (the library's batch SIMD CPU paths, `asg::bulk`, on the instruction set
//! `--isa` names or the best this CPU has; eval, integral, inner ASG·SG, the shading light loop)
//! and `gpu-f32` (Vulkan, lavapipe on the CI machines) — the harness measures
//!
//! - **error** against the f64 ground truth of [`asg::reference`] (never against the formulas
//!   under test) on a fixed-seed sample of inputs, median and maximum;
//! - **throughput** (elements per second) on a large batch, warm (one untimed run first), the
//!   best and the median of `runs` timed runs: wall time for every row (for the GPU: the
//!   blocking call end to end) and, on the device, the GPU timestamps of the dispatches
//!   ([`output::TIME_COLUMNS`] says exactly what each includes).
//!
//! ## The inputs (fixed seed, `--seed`; [`inputs`])
//! Element `i` of every sample is of class `i mod 10`: 0–5 *ordinary* (bandwidths log-uniform in
//! [0.5, 200]), 6–8 *sharp* ([200, 1e4]), 9 *extreme* (each bandwidth log-uniform in
//! [1e-3, 1e6], so belts, near-zero bandwidths and 1e-3 rad lobes). Amplitudes are log-uniform in
//! [0.1, 10], frames uniformly random (20 % left-handed). Inputs are drawn in f64 and rounded
//! to f32 once, so every backend and the reference see the same numbers.
//! The throughput batch is drawn the same way from the ordinary and sharp classes only (there
//! every method has a finite value on every backend).
//!
//! ## The errors ([`operators`])
//! | operator | error of one element | ground truth |
//! |---|---|---|
//! | eval | `|G(v) − G₆₄(v)| / G₆₄(v)`, `v` within ~1.5 widths of the axis | the definition (paper Eq. 1) in f64 |
//! | integral | relative | [`asg::reference::integral_1d`] |
//! | product | relative L2 of the lobe against the pointwise product (on half the sample: the slowest reference) | as [`asg::reference::product_l2`] |
//! | convolve | `max_v |(G⋆H)(v) − ref(v)| / ref(z)` at the axis `z` and one width off it | [`asg::reference::convolve_at`] |
//! | inner asg.sg, asg.asg | relative | [`asg::reference::inner_asg_sg`], [`asg::reference::inner_asg_asg`] |
//! | warp | relative L2 of the lobe against `D(h(i))` | [`asg::reference::l2_rel`] |
//! | shading | image relative L2 (median column), worst pixel / brightest reference pixel (max column) | [`asg::render::render_reference`] |
//!
//! Elements for which a backend gives no finite answer (an out-of-domain error, a NaN) are
//! counted in the `fail` column and left out of the median and maximum.
//!
//! ## Outputs (in `--out`, default `out/bench`; [`output`], [`plot`])
//! `bench.md` (provenance, the table, the peer table, bulk eval against a multi-threaded
//! memory-bandwidth probe measured in the same run, GPU over CPU; also on stdout), `bench.csv`
//! (`# key: value` provenance lines, then one row per operator–method–backend) and `bench.png`
//! (one log-log panel per operator: median error against time per element, mark = backend,
//! colour = method, the accuracy–cost frontier drawn; the provenance in its caption;
//! `--plot-from bench.csv` redraws it from a saved run). Provenance = commit (`git
//! rev-parse HEAD` at run time, or `unknown`), device, CPU, the exact command, the date.
//!
//! `--fig1` runs the paper's Fig. 1 experiment instead ([`fig1`]: 1 ASG against 1, 3, …, 15 SGs,
//! image error and render time; `fig1.md`, `fig1.csv`).
//!
//! `--shading-grid` runs the shading accuracy grid instead ([`shading_grid`]: every per-point
//! method against the reference on single SG lights; `shading-grid.{md,csv,png}`).
//!
//! A hidden `--inject-wrong F` adds an `integral` method `injected` = exact × F (with
//! `--shading-grid`: scales `cubature` by F), to check that the harness measures against the
//! reference (its median error must be |F − 1|).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context as _, Result};
use asg::bulk::{Bulk, Isa};
use asg::math::integral::IntegralMethod;
use asg::math::product::ProductMethod;
use asg::math::warp::WarpMethod;
use indicatif::{ProgressBar, ProgressStyle};

mod bulk_rows;
pub mod fig1;
pub mod fits;
mod gpu;
mod harness;
mod inputs;
mod measure;
mod operators;
mod output;
mod peers;
mod plot;
mod plot_lines;
mod shading;
mod shading_grid;
mod timing;

use harness::{Backend, Config, Harness};
use timing::{Bandwidth, Pool};

/// Options of `asg bench`.
#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {
    /// Small samples and batches: about half a minute on 2 cores.
    #[arg(long)]
    pub quick: bool,
    /// Output folder for bench.md, bench.csv and bench.png.
    #[arg(long, default_value = "out/bench")]
    pub out: PathBuf,
    /// Skip the Vulkan device (CPU rows only).
    #[arg(long)]
    pub no_gpu: bool,
    /// Seed of the input sample.
    #[arg(long, default_value_t = 2013)]
    pub seed: u64,
    /// Inputs per operator for the error measurement (default 48 with --quick, else 200).
    #[arg(long)]
    pub samples: Option<usize>,
    /// Elements per throughput batch (default 2^15 with --quick, else 2^20).
    #[arg(long)]
    pub batch: Option<usize>,
    /// Timed runs per throughput measurement, after one warm-up run (default 3 with --quick,
    /// else 7).
    #[arg(long)]
    pub runs: Option<usize>,
    /// Check of the harness itself: add an integral method "injected" = exact × this factor.
    #[arg(long, hide = true)]
    pub inject_wrong: Option<f64>,
    /// Run the paper's Fig. 1 experiment instead (1 ASG against 1, 3, …, 15 SGs for the
    /// Ashikhmin-Shirley (88.9, 900) sphere: image error against the ground truth and render
    /// time); writes fig1.md, fig1.csv and fig1-*.png. About 10 s on 2 cores at the default
    /// size; a mode of its own, not part of --quick or the operator table.
    #[arg(long)]
    pub fig1: bool,
    /// Image side in pixels of --fig1.
    #[arg(long, default_value_t = 96)]
    pub fig1_size: u32,
    /// Run the shading accuracy grid instead (single SG lights; every per-point method against
    /// the reference, and its CPU time per point; [`shading_grid`]): writes shading-grid.md,
    /// shading-grid.csv, shading-grid-cases.csv and shading-grid.png. The full grid takes
    /// minutes on 2 cores; --quick runs every 23rd case.
    #[arg(long)]
    pub shading_grid: bool,
    /// Every N-th case of --shading-grid (default 23 with --quick, else 1).
    #[arg(long)]
    pub grid_step: Option<usize>,
    /// Only the bandwidth probe and the bulk-size rows (to measure a kernel change quickly).
    #[arg(long)]
    pub bulk_only: bool,
    /// Measure nothing: redraw bench.png into --out from a saved bench.csv (its provenance kept).
    #[arg(long, value_name = "CSV")]
    pub plot_from: Option<PathBuf>,
    /// The instruction set of the library's bulk CPU rows (`baseline`, `avx2` or `avx2+fma`,
    /// `avx512`; default: the fastest this CPU has, `asg::bulk::Isa::best`).
    #[arg(long, value_parser = parse_isa)]
    pub isa: Option<Isa>,
    /// Run the environment fit table instead ([`fits`]: every map at every lobe count, with the
    /// fit's check); writes fits.md and fits.csv.
    #[arg(long)]
    pub fits: bool,
    /// Maps of --fits: EXR files or folders (default tests/data/hdri and target/real-maps/maps).
    #[arg(long, num_args = 1..)]
    pub fit_maps: Vec<PathBuf>,
    /// Lobe counts of --fits.
    #[arg(long, num_args = 1.., default_values_t = fits::COUNTS)]
    pub fit_lobes: Vec<usize>,
    /// With --fits: the lobe-count curve (error against the true map per sphere, 72 x 24).
    #[arg(long)]
    pub fit_curve: bool,
}

/// `--isa`: a name of [`Isa`] that this CPU runs.
fn parse_isa(s: &str) -> Result<Isa, String> {
    let isa: Isa = s.parse().map_err(|e: asg::Error| e.to_string())?;
    Bulk::with_isa(isa)
        .map(|b| b.isa())
        .map_err(|e| e.to_string())
}

impl Default for BenchArgs {
    fn default() -> Self {
        Self {
            quick: true,
            out: PathBuf::from("out/bench"),
            no_gpu: false,
            seed: 2013,
            samples: None,
            batch: None,
            runs: None,
            inject_wrong: None,
            fig1: false,
            fig1_size: 96,
            shading_grid: false,
            grid_step: None,
            bulk_only: false,
            plot_from: None,
            isa: None,
            fits: false,
            fit_maps: Vec::new(),
            fit_lobes: fits::COUNTS.to_vec(),
            fit_curve: false,
        }
    }
}

/// Runs `asg bench` (or, with `--fig1`, the Fig. 1 experiment of [`fig1`]).
pub fn run(args: &BenchArgs) -> Result<()> {
    if let Some(csv) = &args.plot_from {
        std::fs::create_dir_all(&args.out)
            .with_context(|| format!("cannot create the output folder {}", args.out.display()))?;
        let png = args.out.join("bench.png");
        plot::replot(csv, &png).with_context(|| format!("writing {}", png.display()))?;
        println!("wrote {} from {}", png.display(), csv.display());
        return Ok(());
    }
    if args.fig1 {
        fig1::run(&fig1::Fig1Options {
            size: args.fig1_size.max(1),
            runs: args.runs.unwrap_or(3).max(1),
            no_gpu: args.no_gpu,
            out: &args.out,
        })?;
        return Ok(());
    }
    if args.fits {
        let (maps, lobes, out) = (&args.fit_maps, &args.fit_lobes, &args.out);
        let o = fits::FitsOptions { maps, lobes, out };
        return if args.fit_curve {
            fits::curve(&o, 72, 24).map(|_| ())
        } else {
            fits::run(&o).map(|_| ())
        };
    }
    if args.shading_grid {
        return shading_grid::run(&shading_grid::GridOptions {
            step: args.grid_step.unwrap_or(if args.quick { 23 } else { 1 }),
            runs: args.runs.unwrap_or(if args.quick { 3 } else { 7 }),
            out: &args.out,
            inject: args.inject_wrong,
            gpu_batch: (!args.no_gpu).then_some(if args.quick { 1 << 11 } else { 1 << 14 }),
        });
    }
    let started = Instant::now();
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    let cfg = Config {
        samples: args
            .samples
            .unwrap_or(if args.quick { 48 } else { 200 })
            .max(1),
        batch: args
            .batch
            .unwrap_or(if args.quick { 1 << 15 } else { 1 << 20 })
            .max(1),
        runs: args.runs.unwrap_or(if args.quick { 3 } else { 7 }).max(1),
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create the output folder {}", args.out.display()))?;
    let pool = Pool::new(threads)?;
    println!(
        "asg bench{}: {} inputs per operator (seed {}), batches of {} elements, best of {} warm runs, {} threads; results into {}/",
        if args.quick { " --quick" } else { "" },
        cfg.samples,
        args.seed,
        cfg.batch,
        cfg.runs,
        pool.threads(),
        args.out.display()
    );
    let (gpu, device) = if args.no_gpu {
        (None, "none (--no-gpu): GPU rows omitted".to_string())
    } else {
        match gpu::open() {
            Ok(c) => {
                let d = gpu::describe(&c);
                (Some(c), d)
            }
            Err(e) => (None, format!("none ({e}): GPU rows omitted")),
        }
    };
    println!("device: {device}");
    let bulk = match args.isa {
        Some(isa) => Bulk::with_isa(isa)?,
        None => Bulk::new(),
    };
    let isa = format!(
        "{} ({})",
        bulk.isa().name(),
        if args.isa.is_some() {
            "forced by --isa"
        } else {
            "the best this CPU has"
        }
    );
    println!("bulk CPU kernels: {isa}");
    let prov = output::Provenance::collect(device, pool.threads()).with_isa(isa);

    // Progress: one tick per backend of a case and per reference or error evaluation.
    let cases = 1
        + IntegralMethod::ALL.len()
        + usize::from(args.inject_wrong.is_some())
        + ProductMethod::ALL.len()
        + 1
        + 1
        + ProductMethod::ALL.len()
        + WarpMethod::ALL.len();
    let backends = if gpu.is_some() { 4 } else { 3 };
    let peers = 3;
    let total = (cases + peers) * (backends + backends * cfg.samples) + 3 * cfg.samples + 2;
    let pb = ProgressBar::new(total as u64);
    pb.set_style(
        ProgressStyle::with_template("{msg:<24} [{bar:40}] {percent:>3}% ({elapsed})")
            .expect("template")
            .progress_chars("=> "),
    );
    let mut h = Harness {
        cfg,
        pool,
        gpu,
        bulk,
        pb,
        rows: Vec::new(),
    };
    // Seconds each stage took (wall), for the record.
    let mut stages: Vec<(&str, f64)> = Vec::new();
    let mut stage = |name, t: Instant| stages.push((name, t.elapsed().as_secs_f64()));
    if !args.bulk_only {
        let t = Instant::now();
        operators::run_all(&mut h, args.seed, args.inject_wrong);
        stage("operators and peers", t);
        let t = Instant::now();
        let lights = shading::run(&mut h, args.quick)?;
        stage("shading", t);
        let t = Instant::now();
        shading::light_loop(&mut h, &lights, args.seed.wrapping_add(7));
        stage("shading light loop", t);
    }
    h.pb.set_message("memory bandwidth");
    let t = Instant::now();
    let copy_bytes = if args.quick { 64 << 20 } else { 256 << 20 };
    let bw = Bandwidth::probe(&h.pool, copy_bytes, h.cfg.runs);
    stage("bandwidth probe", t);
    h.pb.set_message("bulk eval");
    let t = Instant::now();
    let (pairs, dirs) = if args.quick {
        (1 << 20, 1 << 22)
    } else {
        (1 << 22, 1 << 24)
    };
    let bulk = bulk_rows::rows(&h, pairs, dirs);
    stage("bulk eval", t);
    h.pb.finish_and_clear();

    let mut rows = h.rows;
    rows.extend(bulk.iter().map(|b| b.row.clone()));
    let table = output::markdown(&rows);
    let mut md = format!(
        "# asg bench{}\n\n{}\n{table}\n{}\n",
        if args.quick { " --quick" } else { "" },
        output::provenance_md(&prov),
        output::TIME_COLUMNS
    );
    md += "Errors against asg::reference (f64 quadrature); 'fail' = inputs without a finite answer.\n";
    if !rows.iter().any(|r| r.backend == Backend::Gpu) {
        md += "No GPU rows: no Vulkan device (install mesa-vulkan-drivers for lavapipe).\n";
    }
    md += &format!(
        "\n## Peers: the plain loop a user would write, beside the library (same run)\n\n\
         Melem/s = best wall (CPU) or device/end-to-end (GPU) throughput; ratios over the plain \
         loop (> 1: faster than it); err = median error against the same reference. The \
         `library bulk CPU` column is `asg::bulk` on the same batch (— where it has no path); the \
         rows named with a size are the bulk section, where a user would call it. The \
         ASG·SG rows are the convolution route on every backend. The `{}` row's \
         GPU columns are its own kernel (`Context::inner_asg_rgb_sgs`), its bulk CPU column \
         `Bulk::inner_asg_rgb_sgs`.\n\n{}",
        shading::LIGHT_LOOP,
        output::peers(&rows)
    );
    md += &format!(
        "\n## Bulk eval against memory bandwidth (same run)\n\n{}",
        output::bandwidth(&bw, &bulk)
    );
    md += &format!(
        "\n## GPU over CPU f32 ({} threads; shading: over the f64 CPU twin)\n\n{}",
        threads,
        output::gpu_over_cpu(&rows)
    );
    md += &format!(
        "\nRun time (wall, s): {}.\n",
        stages
            .iter()
            .map(|(n, s)| format!("{n} {s:.1}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    print!("\n{md}");

    let md_path = args.out.join("bench.md");
    std::fs::write(&md_path, &md).with_context(|| format!("writing {}", md_path.display()))?;
    let csv_path = args.out.join("bench.csv");
    std::fs::write(&csv_path, output::csv(&prov, &rows))
        .with_context(|| format!("writing {}", csv_path.display()))?;
    let png = args.out.join("bench.png");
    plot::plot(&rows, &prov, &png).with_context(|| format!("writing {}", png.display()))?;
    println!(
        "wrote {}, {} and {} in {:.1} s",
        md_path.display(),
        csv_path.display(),
        png.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

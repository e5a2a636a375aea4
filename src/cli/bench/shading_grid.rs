//! `asg bench --shading-grid`: the shading accuracy grid of single SG lights
//! ([`asg::render::grid`]: GGX, Beckmann and Ashikhmin–Shirley, θo 0–85°, SG sharpness
//! `s ∈ {10 … 1e4}`, F0 1 and 0.04, diffuse on and off), every [`ShadingMethod`] against
//! `reference` (the f64 sphere quadrature), and each method's CPU time per shaded point.
//!
//! - **error**: `|value/reference − 1|` of the outgoing radiance per case and variant; median,
//!   p90 and max (and the median signed error) overall and split by model, θo, s and
//!   `(F0, k_d)` ([`grid::splits`]);
//! - **time**: one shaded point = [`shade_point`] of one point under one SG light (material F0
//!   0.04, RGB; specular only, `k_d` 0, and with diffuse, `k_d` 0.2: the plot's), the point's
//!   setup included (`paper`: warping its lobes; the others
//!   have none beyond the light). The grid's points, cycled to a batch of at least
//!   [`MIN_BATCH`], in one pass on the bench's warm rayon pool, every thread; `ns/point` = the
//!   best pass's wall time over the batch (throughput of the whole pool, not one thread's
//!   latency), after one untimed pass. Each method is timed on the points it takes (`tok24`
//!   refuses all but GGX). The materials are prepared before timing.
//! - **GPU** (unless `--no-gpu`; without a device the run says why and goes on): the methods
//!   with a GPU kernel ([`ShadingMethod::on_gpu`]) on `ShadePoints` (`asg eval`'s `shade` on the GPU,
//!   f32): their error against `reference` on every case and variant, and their time per shaded
//!   point on the same points (cycled to the batch: 2048 with `--quick`, else [`MIN_BATCH`]), one
//!   blocking call per pass, best of the timed passes after an untimed one: **device** time (the
//!   GPU timestamps around the dispatches) and **end to end** (the call: checking, packing,
//!   upload, dispatch, readback), each over the batch.
//!
//! Outputs in `--out`: `shading-grid.md` (also on stdout), `shading-grid.csv` (the summary, one
//! row per split and method), `shading-grid-gpu.csv` (the GPU methods' times and errors),
//! `shading-grid-cases.csv` (every case, the reference and each method's value) and
//! `shading-grid.png` (median and p90 error against ns per point, GPU methods at their device
//! time); each headed by the provenance (commit, device, CPU, command, date).
//!
//! The hidden `--inject-wrong F` scales [`ShadingMethod::ACCURATE`]'s values by `F` before the
//! statistics (the harness check of `tests/bench_cli.rs`: its median error must become
//! `|F − 1|`).

use std::fmt::Write as _;
use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context as _, Result};
use asg::gpu::Context;
use asg::render::grid::{self, Case, Record, Stats};
use asg::render::material::{local_frame, Prepared};
use asg::render::method::ShadingMethod;
use asg::render::point::shade_point;
use asg::render::point_gpu::ShadeQuery;
use asg::render::sgfit::RgbSg;
use indicatif::{ProgressBar, ProgressStyle};

use super::gpu;
use super::harness::{Backend, Row};
use super::output::{provenance_csv, provenance_md, Provenance};
use super::plot::{plot_labelled, Labels};
use super::timing::{time_runs, GpuTimes, Pool, Throughput};

/// The methods measured against `reference` (every other one), the default first.
pub fn methods() -> Vec<ShadingMethod> {
    ShadingMethod::ALL
        .into_iter()
        .filter(|&m| m != ShadingMethod::Reference)
        .collect()
}

/// Points per timed pass at least (the grid cycled).
pub const MIN_BATCH: usize = 1 << 14;

/// The options of one run.
pub struct GridOptions<'a> {
    /// Every `step`-th case of the grid (1: all of it).
    pub step: usize,
    /// Timed passes per method, after one untimed pass.
    pub runs: usize,
    /// Output folder.
    pub out: &'a Path,
    /// The harness check: [`ShadingMethod::ACCURATE`]'s values scaled by this factor.
    pub inject: Option<f64>,
    /// Points per timed GPU call (`None`: no GPU, `--no-gpu`).
    pub gpu_batch: Option<usize>,
}

/// One method's time per shaded point, specular only (`k_d` 0) and with diffuse (`k_d` 0.2).
struct Timing {
    method: ShadingMethod,
    points: usize,
    specular: Option<Throughput>,
    full: Option<Throughput>,
}

/// Nanoseconds per point of the best pass.
fn ns(rate: Option<Throughput>) -> Option<f64> {
    rate.map(|t| 1e9 / t.best)
        .filter(|x| x.is_finite() && *x > 0.0)
}

/// Runs the grid, writes the outputs, prints the Markdown.
pub fn run(opts: &GridOptions<'_>) -> Result<()> {
    let started = Instant::now();
    std::fs::create_dir_all(opts.out)
        .with_context(|| format!("cannot create the output folder {}", opts.out.display()))?;
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    let pool = Pool::new(threads)?;
    let step = opts.step.max(1);
    let cases: Vec<Case> = grid::cases().into_iter().step_by(step).collect();
    let methods = methods();
    let ctx = opts.gpu_batch.map(|_| gpu::open());
    let device = match &ctx {
        None => "none: CPU only (--no-gpu)".to_string(),
        Some(Ok(c)) => gpu::describe(c),
        Some(Err(e)) => format!("none: {e}"),
    };
    let prov = Provenance::collect(device, pool.threads());
    println!(
        "asg bench --shading-grid: {} of {} cases (every {step}th) × 4 variants, {} methods \
         against reference, {} threads; results into {}/",
        cases.len(),
        grid::cases().len(),
        methods.len(),
        pool.threads(),
        opts.out.display()
    );
    let perturb = opts.inject.map(|f| (ShadingMethod::ACCURATE, f));
    let pb = ProgressBar::new(cases.len() as u64);
    pb.set_style(
        ProgressStyle::with_template("{msg:<24} [{bar:40}] {percent:>3}% ({elapsed})")
            .expect("template")
            .progress_chars("=> "),
    );
    pb.set_message("grid against reference");
    let t = Instant::now();
    let records = pool
        .indexed(cases.len(), &pb, &|i| {
            grid::run_case(&cases[i], &methods, perturb)
        })
        .into_iter()
        .collect::<asg::Result<Vec<Record>>>()
        .context("a grid case failed")?;
    let grid_secs = t.elapsed().as_secs_f64();
    pb.set_message("timing");
    let timings = time_methods(&pool, &cases, opts.runs.max(1))?;
    let gpu_timings = match (&ctx, opts.gpu_batch) {
        (Some(Ok(ctx)), Some(batch)) => {
            pb.set_message("GPU");
            gpu_methods(ctx, &cases, &records, batch, opts.runs.max(1))?
        }
        _ => Vec::new(),
    };
    pb.finish_and_clear();

    let md = markdown(&prov, &records, &timings, &gpu_timings, opts, grid_secs);
    print!("\n{md}");
    let write = |name: &str, text: &str| -> Result<()> {
        let path = opts.out.join(name);
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))
    };
    write("shading-grid.md", &md)?;
    write("shading-grid.csv", &summary_csv(&prov, &records, &timings))?;
    write("shading-grid-gpu.csv", &gpu_csv(&prov, &gpu_timings))?;
    write(
        "shading-grid-cases.csv",
        &(provenance_csv(&prov) + &grid::csv(&records)),
    )?;
    let png = opts.out.join("shading-grid.png");
    plot_labelled(
        &plot_rows(&records, &timings, &gpu_timings, opts.inject),
        &prov,
        &png,
        &Labels {
            title: "asg bench --shading-grid: error against CPU time per shaded point",
            x: "ns per shaded point (one SG light, F0 0.04, k_d 0.2; warm pool, best pass)",
            y: "|error| against the f64 reference (median, p90)",
        },
    )
    .with_context(|| format!("writing {}", png.display()))?;
    println!(
        "wrote shading-grid.md, shading-grid.csv, shading-grid-gpu.csv, shading-grid-cases.csv \
         and shading-grid.png in {} in {:.1} s",
        opts.out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// One point to shade: its material (F0 0.04), view and light.
struct PointInput {
    mat: Prepared,
    o: asg::math::Vec3<f64>,
    light: [RgbSg; 1],
}

/// The grid's points with F0 0.04 and diffuse albedo `kd`, each with its model index.
fn points(cases: &[Case], kd: f64) -> asg::Result<Vec<(usize, PointInput)>> {
    cases
        .iter()
        .map(|c| {
            let (o, p) = c.geometry();
            Ok((
                c.model,
                PointInput {
                    mat: Prepared::new(&c.material(0.04, kd))?,
                    o,
                    light: [RgbSg::new(p, 0.5 * c.sharpness, [1.0; 3])?],
                },
            ))
        })
        .collect()
}

/// The throughput of `m` on `points` (module docs); `None` where it takes none of them.
fn time_one(
    pool: &Pool,
    m: ShadingMethod,
    points: &[(usize, PointInput)],
    runs: usize,
) -> (usize, Option<Throughput>) {
    let frame = local_frame();
    // The points the method takes (tok24 refuses all but GGX).
    let own: Vec<&PointInput> = points
        .iter()
        .map(|(_, p)| p)
        .filter(|p| shade_point(m, &frame, p.o, &p.mat, &p.light, &[]).is_ok())
        .collect();
    if own.is_empty() {
        return (0, None);
    }
    let n = own.len() * MIN_BATCH.div_ceil(own.len());
    let batch: Vec<&PointInput> = own.iter().cycle().take(n).copied().collect();
    let mut values = vec![0.0f64; n];
    let times = time_runs(runs, || {
        pool.map_into(&batch, &mut values, &|p: &&PointInput| {
            shade_point(m, &frame, p.o, &p.mat, &p.light, &[]).map_or(f64::NAN, |v| v[0])
        });
        black_box(&mut values);
    });
    (own.len(), Throughput::of(n, &times))
}

/// Each method's time per shaded point ([`Timing`]; module docs).
fn time_methods(pool: &Pool, cases: &[Case], runs: usize) -> Result<Vec<Timing>> {
    let (specular, full) = (points(cases, 0.0)?, points(cases, grid::DIFFUSE)?);
    Ok(methods()
        .into_iter()
        .map(|m| {
            let (count, spec) = time_one(pool, m, &specular, runs);
            let (_, with_diffuse) = time_one(pool, m, &full, runs);
            Timing {
                method: m,
                points: count,
                specular: spec,
                full: with_diffuse,
            }
        })
        .collect())
}

/// `median / p90 / max (bias)` in percent, or `refused`.
fn cell(s: &Stats) -> String {
    if s.count == 0 {
        "refused".into()
    } else {
        format!(
            "{} / {} / {} ({:+.2})",
            pct(s.median),
            pct(s.p90),
            pct(s.max),
            100.0 * s.bias
        )
    }
}

/// A percentage with three significant digits at most (two decimals below 10).
fn pct(x: f64) -> String {
    let p = 100.0 * x;
    if p < 10.0 {
        format!("{p:.2}")
    } else {
        format!("{p:.0}")
    }
}

/// The method's name, marked when the harness check scales it.
fn label(m: ShadingMethod, inject: Option<f64>) -> String {
    match inject {
        Some(f) if m == ShadingMethod::ACCURATE => format!("{} × {f} (injected)", m.name()),
        _ => m.name().to_string(),
    }
}

/// `shading-grid.md`: provenance, the error table, the time table, what the numbers mean.
fn markdown(
    prov: &Provenance,
    records: &[Record],
    timings: &[Timing],
    gpu_timings: &[GpuTiming],
    opts: &GridOptions<'_>,
    grid_secs: f64,
) -> String {
    let mut s = format!(
        "# asg bench --shading-grid\n\n{}\n{} cases of the grid (every {}th of {}) × 4 variants \
         (F0 1 / 0.04, k_d 0 / 0.2); `|value/reference − 1|` in percent, median / p90 / max \
         (median signed error), against the f64 sphere quadrature (`reference`).\n",
        provenance_md(prov),
        records.len(),
        opts.step.max(1),
        grid::cases().len()
    );
    if let Some(f) = opts.inject {
        let _ = writeln!(
            s,
            "\n**Harness check: `{}`'s values are scaled by {f} (--inject-wrong).**",
            ShadingMethod::ACCURATE.name()
        );
    }
    let methods = methods();
    s += "\n| split |";
    for &m in &methods {
        let _ = write!(s, " `{}` |", label(m, opts.inject));
    }
    for g in gpu_timings {
        let _ = write!(s, " `{}` GPU |", g.method.name());
    }
    s += "\n|---|";
    s += &"---|".repeat(methods.len() + gpu_timings.len());
    s += "\n";
    for (name, keep) in &grid::splits() {
        let _ = write!(s, "| {name} |");
        for &m in &methods {
            let _ = write!(s, " {} |", cell(&stats(records, m, keep)));
        }
        for g in gpu_timings {
            let _ = write!(s, " {} |", cell(&g.stats(keep)));
        }
        s += "\n";
    }
    s += "\n## CPU time per shaded point\n\n\
          | method | points timed | ns/point, specular (k_d 0) | ns/point, with diffuse (k_d 0.2) | all: median / p90 / max % |\n\
          |---|---|---|---|---|\n";
    for t in timings {
        let show = |x: Option<f64>| x.map_or("—".into(), |x| format!("{x:.0}"));
        let _ = writeln!(
            s,
            "| `{}` | {} | {} | {} | {} |",
            label(t.method, opts.inject),
            t.points,
            show(ns(t.specular)),
            show(ns(t.full)),
            cell(&stats(records, t.method, &|_, _| true))
        );
    }
    let _ = write!(
        s,
        "\nTime: one point under one SG light (F0 0.04, RGB) by `shade_point`, setup of the \
         point included (`paper`: its warp; the others' diffuse term is a 1-D integral per \
         light); the grid's points cycled to a batch of at least \
         {MIN_BATCH}, one pass on the warm rayon pool ({}), best of {} timed passes after an \
         untimed one: throughput of the whole pool, not one thread's latency. `tok24`: GGX points \
         only.\n",
        prov.cpu,
        opts.runs.max(1)
    );
    s += &gpu_markdown(timings, gpu_timings, opts);
    let _ = write!(
        s,
        "\nRun time (wall, s): grid against reference {grid_secs:.1}.\n"
    );
    s
}

/// The statistics of `method` over a split.
fn stats(records: &[Record], method: ShadingMethod, keep: &dyn Fn(&Case, usize) -> bool) -> Stats {
    Stats::of(&grid::errors_where(records, method, keep))
}

/// `shading-grid.csv`: provenance lines, then one row per split and method.
fn summary_csv(prov: &Provenance, records: &[Record], timings: &[Timing]) -> String {
    let mut s = provenance_csv(prov);
    s += "split,method,count,median,p90,max,bias,ns_per_point_specular,ns_per_point_diffuse\n";
    for (name, keep) in &grid::splits() {
        for m in methods() {
            let st = stats(records, m, keep);
            let time = |f: fn(&Timing) -> Option<Throughput>| {
                timings
                    .iter()
                    .find(|t| t.method == m)
                    .and_then(|t| ns(f(t)))
                    .map_or(String::new(), |x| format!("{x:e}"))
            };
            let (spec, full) = (time(|t| t.specular), time(|t| t.full));
            let _ = writeln!(
                s,
                "{name},{},{},{:e},{:e},{:e},{:e},{spec},{full}",
                m.name(),
                st.count,
                st.median,
                st.p90,
                st.max,
                st.bias
            );
        }
    }
    s
}

/// The plot's points: per method, its overall median and p90 error at its time per point.
fn plot_rows(
    records: &[Record],
    timings: &[Timing],
    gpu_timings: &[GpuTiming],
    inject: Option<f64>,
) -> Vec<Row> {
    let mut rows = Vec::new();
    for t in timings {
        let st = stats(records, t.method, &|_, _| true);
        if st.count == 0 {
            continue;
        }
        for (op, err) in [("median |error|", st.median), ("p90 |error|", st.p90)] {
            rows.push(Row {
                op: op.into(),
                method: label(t.method, inject),
                backend: Backend::CpuF64,
                samples: st.count,
                failed: 0,
                median_err: err,
                max_err: st.max,
                batch: t.points,
                wall: t.full,
                device: None,
            });
        }
    }
    for g in gpu_timings {
        let st = g.stats(&|_, _| true);
        for (op, err) in [("median |error|", st.median), ("p90 |error|", st.p90)] {
            rows.push(Row {
                op: op.into(),
                method: format!("{} (GPU)", g.method.name()),
                backend: Backend::Gpu,
                samples: st.count,
                failed: 0,
                median_err: err,
                max_err: st.max,
                batch: g.batch,
                wall: g.full.wall,
                device: g.full.device,
            });
        }
    }
    rows
}

/// Device and end-to-end throughput of one GPU method on one set of points.
#[derive(Clone, Copy, Default)]
struct GpuRate {
    wall: Option<Throughput>,
    device: Option<Throughput>,
}

/// One GPU method: its time per shaded point (specular only and with diffuse, as [`Timing`])
/// and its signed errors against `reference` per case and variant.
struct GpuTiming {
    method: ShadingMethod,
    batch: usize,
    specular: GpuRate,
    full: GpuRate,
    errors: Vec<(Case, [f64; 4])>,
}

impl GpuTiming {
    /// ns per point: device and end to end, specular only, then with diffuse, by `show`.
    fn times(&self, show: impl Fn(Option<f64>) -> String) -> [String; 4] {
        [
            self.specular.device,
            self.specular.wall,
            self.full.device,
            self.full.wall,
        ]
        .map(|t| show(ns(t)))
    }

    /// The statistics of the errors over a split.
    fn stats(&self, keep: &dyn Fn(&Case, usize) -> bool) -> Stats {
        let e: Vec<f64> = self
            .errors
            .iter()
            .flat_map(|(c, e)| (0..4).filter(|&k| keep(c, k)).map(|k| e[k]))
            .collect();
        Stats::of(&e)
    }
}

/// The point of `p` as the GPU operator takes it (the local frame, one SG light).
fn query<'a>(p: &'a PointInput) -> ShadeQuery<'a> {
    ShadeQuery {
        frame: local_frame(),
        o: p.o,
        material: &p.mat,
        sgs: &p.light,
        lights: &[],
    }
}

/// The GPU methods on the grid (module docs): errors on every case and variant, times on the
/// timed points cycled to `batch`.
fn gpu_methods(
    ctx: &Context,
    cases: &[Case],
    records: &[Record],
    batch: usize,
    runs: usize,
) -> Result<Vec<GpuTiming>> {
    let mut every = Vec::new();
    for r in records {
        let (o, p) = r.case.geometry();
        for (f0, kd) in grid::VARIANTS {
            every.push(PointInput {
                mat: Prepared::new(&r.case.material(f0, kd))?,
                o,
                light: [RgbSg::new(p, 0.5 * r.case.sharpness, [1.0; 3])?],
            });
        }
    }
    let (specular, full) = (points(cases, 0.0)?, points(cases, grid::DIFFUSE)?);
    let time = |m: ShadingMethod, pts: &[(usize, PointInput)]| -> Result<GpuRate> {
        let n = batch.max(1);
        let queries: Vec<ShadeQuery<'_>> =
            pts.iter().map(|(_, p)| query(p)).cycle().take(n).collect();
        let t = GpuTimes::measure(runs, || gpu::shade_points(ctx, m, &queries))
            .with_context(|| format!("GPU shading by {}", m.name()))?;
        Ok(GpuRate {
            wall: Throughput::of(n, &t.wall),
            device: (t.device.len() == t.wall.len())
                .then(|| Throughput::of(n, &t.device))
                .flatten(),
        })
    };
    ShadingMethod::on_gpu()
        .into_iter()
        .map(|m| {
            let queries: Vec<ShadeQuery<'_>> = every.iter().map(query).collect();
            let values = gpu::shade_points(ctx, m, &queries)
                .with_context(|| format!("GPU shading of the grid by {}", m.name()))?
                .value;
            let errors = records
                .iter()
                .zip(values.chunks_exact(4))
                .map(|(r, v)| {
                    let e = std::array::from_fn(|k| f64::from(v[k][0]) / r.reference[k] - 1.0);
                    (r.case, e)
                })
                .collect();
            Ok(GpuTiming {
                method: m,
                batch,
                specular: time(m, &specular)?,
                full: time(m, &full)?,
                errors,
            })
        })
        .collect()
}

/// The GPU section of `shading-grid.md`: times per point and the cost ratio of the methods.
fn gpu_markdown(timings: &[Timing], gpu_timings: &[GpuTiming], opts: &GridOptions<'_>) -> String {
    let mut s = String::from("\n## GPU time per shaded point\n\n");
    if gpu_timings.is_empty() {
        s += "Not measured (no device, or `--no-gpu`: see the provenance's device).\n";
        return s;
    }
    s += "| method | points per call | device ns/point, specular | end to end | device ns/point, \
          with diffuse | end to end | all (GPU, f32): median / p90 / max % |\n\
          |---|---|---|---|---|---|---|\n";
    for g in gpu_timings {
        let times = g.times(|x| x.map_or("—".into(), |x| format!("{x:.0}")));
        let _ = writeln!(
            s,
            "| `{}` | {} | {} | {} |",
            g.method.name(),
            g.batch,
            times.join(" | "),
            cell(&g.stats(&|_, _| true))
        );
    }
    // Each GPU method's ns per point over the paper's, specular only and with diffuse.
    let ratio = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) => format!("{:.1}×", a / b),
        _ => "—".into(),
    };
    let gpu_ns = |m: ShadingMethod, diffuse: bool| {
        let g = gpu_timings.iter().find(|g| g.method == m)?;
        ns(if diffuse { g.full } else { g.specular }.device)
    };
    let cpu_ns = |m: ShadingMethod, diffuse: bool| {
        let t = timings.iter().find(|t| t.method == m)?;
        ns(if diffuse { t.full } else { t.specular })
    };
    let base = ShadingMethod::Paper;
    s += "\n";
    for g in gpu_timings.iter().filter(|g| g.method != base) {
        let m = g.method;
        let [gs, gd, cs, cd] = [
            ratio(gpu_ns(m, false), gpu_ns(base, false)),
            ratio(gpu_ns(m, true), gpu_ns(base, true)),
            ratio(cpu_ns(m, false), cpu_ns(base, false)),
            ratio(cpu_ns(m, true), cpu_ns(base, true)),
        ];
        let _ = writeln!(
            s,
            "Cost of `{}` over `{}` per light: GPU (device time) {gs} specular only, {gd} with \
             diffuse; CPU {cs} and {cd}.",
            m.name(),
            base.name()
        );
    }
    let _ = write!(
        s,
        "\nThe GPU runs `asg eval`'s `shade` operator (`ShadePoints`, the render path's \
         `asg_shade_asg`, f32): the points above cycled to {} per blocking call, best of {} timed \
         calls after an untimed one; device = the GPU timestamps around the dispatches, end to \
         end = the whole call (check, pack, upload, dispatch, read back). Errors: every case and \
         variant, against the same reference.\n",
        gpu_timings[0].batch,
        opts.runs.max(1)
    );
    s
}

/// `shading-grid-gpu.csv`: provenance lines, then one row per GPU method (ns per point, the
/// errors over every case and variant).
fn gpu_csv(prov: &Provenance, gpu_timings: &[GpuTiming]) -> String {
    let mut s = provenance_csv(prov);
    s += "method,points_per_call,device_ns_specular,wall_ns_specular,device_ns_diffuse,\
          wall_ns_diffuse,median,p90,max,bias\n";
    for g in gpu_timings {
        let st = g.stats(&|_, _| true);
        let times = g.times(|x| x.map_or(String::new(), |x| format!("{x:e}")));
        let _ = writeln!(
            s,
            "{},{},{},{:e},{:e},{:e},{:e}",
            g.method.name(),
            g.batch,
            times.join(","),
            st.median,
            st.p90,
            st.max,
            st.bias
        );
    }
    s
}

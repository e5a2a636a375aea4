//! `asg bench --fits`: the environment fit ([`asg::render::sgfit::fit_sgs`], default options) of
//! every map at every lobe count, with the fit's own check: the texel error against the map
//! (and of the fit it started from), the energy per channel against the map's, the hot-spot
//! lobes, the wall time of the fit, and the verdict (`ok`, or the [`asg::Error::Fit`] it
//! returned).
//!
//! Maps: the EXR files given with `--fit-maps` (files or folders of `*.exr`), by default the
//! vendored `tests/data/hdri` and, where `scripts/real-maps.sh` has fetched them, the npm set in
//! `target/real-maps/maps`. Counts: `--fit-lobes` (default 8, 16, 24, 32, 48, 64, 128, 256).
//! The fits run one per thread on the rayon pool. Writes `fits.md` (provenance, the table, a
//! summary per count; also on stdout) and `fits.csv` into `--out`.
//!
//! With `--fit-curve` it measures the lobe-count curve instead ([`curve`]): the error a user sees
//! (`cubature` under the fitted light against the reference under the true map, per sphere of
//! the `scripts/real-maps.sh` scene) with fit and shading time; `lobe-curve.md`, `lobe-curve.csv`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result};
use asg::render;
use asg::render::envmap::EnvMap;
use asg::render::features::cull;
use asg::render::method::{Shading, ShadingMethod};
use asg::render::scene::Scene;
use asg::render::sgfit::{fit_sgs, FitOptions, SgFit};
use asg::render::shade::Grid;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use super::output::{csv_table, md_table, provenance_md, Provenance};
use super::plot::Labels;
use super::plot_lines::{plot_lines, Panel, Series};

/// The default lobe counts.
pub const COUNTS: [usize; 8] = [8, 16, 24, 32, 48, 64, 128, 256];

/// Options of `asg bench --fits`.
pub struct FitsOptions<'a> {
    /// EXR files or folders of them (empty: the defaults of the module docs).
    pub maps: &'a [PathBuf],
    /// Lobe counts.
    pub lobes: &'a [usize],
    /// Output folder.
    pub out: &'a Path,
}

/// One fit: the map, the count and the result (or the error's text).
pub struct FitRow {
    /// The map's file stem.
    pub map: String,
    /// `W×H`.
    pub size: String,
    /// Lobes asked for.
    pub lobes: usize,
    /// The fit, or the error's text.
    pub result: std::result::Result<SgFit, String>,
    /// Wall seconds of the call (also for a failed one).
    pub seconds: f64,
}

/// The EXR files of `paths` (folders expanded, sorted), or the default set.
pub fn map_files(paths: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let roots: Vec<PathBuf> = if paths.is_empty() {
        ["tests/data/hdri", "target/real-maps/maps"]
            .iter()
            .map(PathBuf::from)
            .filter(|p| p.is_dir())
            .collect()
    } else {
        paths.to_vec()
    };
    let mut files = Vec::new();
    for r in &roots {
        if r.is_dir() {
            let mut here: Vec<PathBuf> = std::fs::read_dir(r)
                .with_context(|| format!("reading {}", r.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "exr"))
                .collect();
            here.sort();
            files.extend(here);
        } else {
            files.push(r.clone());
        }
    }
    // A map of the same name twice (vendored and fetched) is fitted once.
    let mut seen = std::collections::BTreeSet::new();
    files.retain(|p| seen.insert(p.file_stem().map(|s| s.to_owned())));
    anyhow::ensure!(!files.is_empty(), "no EXR maps found in {roots:?}");
    Ok(files)
}

/// Runs every fit and writes the table.
pub fn run(opts: &FitsOptions) -> Result<Vec<FitRow>> {
    let files = map_files(opts.maps)?;
    let maps: Vec<(String, EnvMap)> = files
        .iter()
        .map(|p| {
            let stem = p
                .file_stem()
                .map_or("map".into(), |s| s.to_string_lossy().into());
            EnvMap::read_exr(p)
                .map(|m| (stem, m))
                .with_context(|| format!("reading {}", p.display()))
        })
        .collect::<Result<_>>()?;
    std::fs::create_dir_all(opts.out)
        .with_context(|| format!("cannot create the output folder {}", opts.out.display()))?;
    let threads = rayon::current_num_threads();
    let prov = Provenance::collect("none (CPU only: the fit runs on the host)".into(), threads);
    println!(
        "asg bench --fits: {} maps × {} lobe counts, one fit per thread ({threads} threads); results into {}/",
        maps.len(),
        opts.lobes.len(),
        opts.out.display()
    );
    let jobs: Vec<(usize, usize)> = (0..maps.len())
        .flat_map(|m| opts.lobes.iter().map(move |&n| (m, n)))
        .collect();
    // Progress in lobe-count units (a fit's cost grows with it).
    let pb = ProgressBar::new(jobs.iter().map(|j| j.1 as u64).sum());
    pb.set_style(
        ProgressStyle::with_template("{msg:<24} [{bar:40}] {percent:>3}% ({elapsed}, eta {eta})")
            .expect("template")
            .progress_chars("=> "),
    );
    pb.set_message("fitting");
    // The largest counts first, so the pool is not left waiting on one long fit at the end.
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(jobs[i].1));
    let mut rows: Vec<(usize, FitRow)> = order
        .par_iter()
        .map(|&i| {
            let (m, n) = jobs[i];
            let (name, env) = &maps[m];
            let t = std::time::Instant::now();
            let result = fit_sgs(env, n, &FitOptions::default()).map_err(|e| e.to_string());
            pb.inc(n as u64);
            let row = FitRow {
                map: name.clone(),
                size: format!("{}x{}", env.width(), env.height()),
                lobes: n,
                result,
                seconds: t.elapsed().as_secs_f64(),
            };
            (i, row)
        })
        .collect();
    pb.finish_and_clear();
    rows.sort_by_key(|r| r.0);
    let rows: Vec<FitRow> = rows.into_iter().map(|r| r.1).collect();
    let md = format!(
        "# asg bench --fits\n\n{}\n{}",
        provenance_md(&prov),
        markdown(&rows, opts.lobes)
    );
    print!("\n{md}");
    let md_path = opts.out.join("fits.md");
    std::fs::write(&md_path, &md).with_context(|| format!("writing {}", md_path.display()))?;
    let csv_path = opts.out.join("fits.csv");
    std::fs::write(&csv_path, csv(&prov, &rows))
        .with_context(|| format!("writing {}", csv_path.display()))?;
    println!("wrote {} and {}", md_path.display(), csv_path.display());
    Ok(rows)
}

/// `lobe-curve.png`: a panel per sphere, a line per map, image error against lobe count.
fn plot_curve(rows: &[CurveRow], prov: &Provenance, path: &Path) -> Result<()> {
    let maps: Vec<&str> = rows.iter().fold(Vec::new(), |mut v, r| {
        if !v.contains(&r.map.as_str()) {
            v.push(&r.map);
        }
        v
    });
    let panels: Vec<Panel> = [
        "Ashikhmin–Shirley (88.9, 900)",
        "GGX (0.1, 0.4)",
        "Beckmann (0.3, 0.05)",
    ]
    .iter()
    .enumerate()
    .map(|(j, title)| Panel {
        title: (*title).into(),
        series: maps
            .iter()
            .map(|&m| Series {
                name: m.into(),
                points: rows
                    .iter()
                    .filter(|r| r.map == m)
                    .map(|r| (r.lobes as f64, r.per_sphere[j]))
                    .collect(),
            })
            .collect(),
    })
    .collect();
    let labels = Labels {
        title: "cubature under the fitted SG light against the true map: image rel. L2 per sphere vs lobe count",
        x: "SG lobes fitted",
        y: "rel. L2 vs true map",
    };
    plot_lines(&panels, prov, path, &labels)
}

/// The column names of a comma-separated header.
fn columns(header: &str) -> Vec<&str> {
    header.split(',').collect()
}

/// `x` with `digits` decimals, or at full precision in exponent form (`precise`).
fn number(x: f64, digits: usize, precise: bool) -> String {
    if precise {
        format!("{x:.6e}")
    } else {
        format!("{x:.digits$}")
    }
}

/// The columns of the fit table, the Markdown's and the CSV's.
const FIT_HEADER: &str = "map,size,lobes,hot_spot_lobes,rel_l2,rel_l2_start,refined,energy_r,energy_g,energy_b,seconds,check";

/// One fit's cells under [`FIT_HEADER`]: rounded for the Markdown table, at full precision for
/// the CSV (`precise`); a failed fit has its error's text in `check` and no numbers.
fn fit_cells(r: &FitRow, precise: bool) -> Vec<String> {
    let num = |x: f64, digits: usize| number(x, digits, precise);
    let mut cells = vec![r.map.clone(), r.size.clone(), r.lobes.to_string()];
    match &r.result {
        Ok(f) => {
            cells.extend([
                f.hot_spot_lobes.to_string(),
                num(f.rel_l2, 4),
                num(f.rel_l2_start, 4),
                f.refined.to_string(),
            ]);
            cells.extend(f.energy_ratio.map(|e| num(e, 3)));
            cells.extend([num(r.seconds, 2), "ok".into()]);
        }
        Err(e) => {
            cells.extend(std::iter::repeat_n(String::new(), 7));
            cells.extend([num(r.seconds, 2), e.clone()]);
        }
    }
    cells
}

fn markdown(rows: &[FitRow], counts: &[usize]) -> String {
    let mut s = String::from(
        "Texel relative L2 against the map (all channels, every texel); `rel_l2_start`: the fit \
         before the joint refinement (the fit never ends above it); energy: `∫ L_fit / ∫ L` per \
         channel; seconds: wall time of one fit on one thread (the check included).\n\n",
    );
    let cells: Vec<Vec<String>> = rows.iter().map(|r| fit_cells(r, false)).collect();
    s += &md_table(&columns(FIT_HEADER), &cells);
    s += "\nPer lobe count over the maps: median and worst texel rel L2, worst energy ratio off 1, \
          median and worst fit time, failed checks.\n\n\
          | lobes | median rel L2 | worst rel L2 | worst energy off 1 | median time (s) | worst time (s) | failed |\n\
          |---|---|---|---|---|---|---|\n";
    for &n in counts {
        let ok: Vec<&SgFit> = rows
            .iter()
            .filter(|r| r.lobes == n)
            .filter_map(|r| r.result.as_ref().ok())
            .collect();
        let failed = rows
            .iter()
            .filter(|r| r.lobes == n && r.result.is_err())
            .count();
        let mut times: Vec<f64> = rows
            .iter()
            .filter(|r| r.lobes == n)
            .map(|r| r.seconds)
            .collect();
        let mut errs: Vec<f64> = ok.iter().map(|f| f.rel_l2).collect();
        let energy = ok
            .iter()
            .flat_map(|f| f.energy_ratio)
            .map(|e| (e - 1.0).abs())
            .fold(0.0f64, f64::max);
        let _ = writeln!(
            s,
            "| {n} | {:.4} | {:.4} | {:.3} | {:.2} | {:.2} | {failed} |",
            median(&mut errs),
            errs.iter().copied().fold(f64::NAN, f64::max),
            energy,
            median(&mut times),
            times.iter().copied().fold(f64::NAN, f64::max),
        );
    }
    s
}

fn median(xs: &mut [f64]) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    xs.sort_by(f64::total_cmp);
    let m = xs.len() / 2;
    if xs.len() % 2 == 1 {
        xs[m]
    } else {
        0.5 * (xs[m - 1] + xs[m])
    }
}

fn csv(prov: &Provenance, rows: &[FitRow]) -> String {
    let cells: Vec<Vec<String>> = rows.iter().map(|r| fit_cells(r, true)).collect();
    csv_table(prov, &columns(FIT_HEADER), &cells)
}

/// The scene of `scripts/real-maps.sh` ([`Scene::real_map_spheres`]) under the map `exr`.
pub fn spheres_scene(exr: &Path, w: u32, h: u32, lobes: usize) -> Result<Scene> {
    let exr = exr.canonicalize().unwrap_or_else(|_| exr.to_path_buf());
    Ok(Scene::real_map_spheres(&exr, w, h, lobes)?)
}

/// One point of the lobe-count curve.
pub struct CurveRow {
    /// The map's file stem.
    pub map: String,
    /// Lobes fitted (before culling).
    pub lobes: usize,
    /// Lobes after culling (what is shaded).
    pub shaded: usize,
    /// Texel rel L2 of the fit.
    pub fit_rel_l2: f64,
    /// Wall seconds of the fit.
    pub fit_seconds: f64,
    /// Wall seconds of the `cubature` CPU render (f64, every pixel).
    pub shade_seconds: f64,
    /// Per sphere (AS, GGX, Beckmann): rel L2 on its pixels against the reference under the true
    /// map.
    pub per_sphere: [f64; 3],
}

/// The columns of the lobe-count curve (the three spheres: Ashikhmin–Shirley, GGX, Beckmann).
const CURVE_HEADER: &str = "map,lobes,shaded,fit_rel_l2,fit_seconds,shade_seconds,as,ggx,beckmann";

/// One curve row's cells under [`CURVE_HEADER`]: rounded, errors in % (Markdown), or at full
/// precision, errors as fractions (CSV, `precise`).
fn curve_cells(r: &CurveRow, precise: bool) -> Vec<String> {
    let num = |x: f64, digits: usize| number(x, digits, precise);
    let mut cells = vec![
        r.map.clone(),
        r.lobes.to_string(),
        r.shaded.to_string(),
        num(r.fit_rel_l2, 4),
        num(r.fit_seconds, 2),
        num(r.shade_seconds, 3),
    ];
    cells.extend(r.per_sphere.map(|e| {
        if precise {
            num(e, 0)
        } else {
            format!("{:.2} %", 100.0 * e)
        }
    }));
    cells
}

/// The lobe-count curve: per map the reference under the true map once (f64 quadrature, 16
/// panels × 8 nodes), then per count the fit, `cubature` on the CPU under the culled fit, and
/// each sphere's error against that reference. Writes `lobe-curve.md` and `lobe-curve.csv`.
pub fn curve(opts: &FitsOptions, w: u32, h: u32) -> Result<Vec<CurveRow>> {
    let files = map_files(opts.maps)?;
    std::fs::create_dir_all(opts.out)
        .with_context(|| format!("cannot create the output folder {}", opts.out.display()))?;
    let threads = rayon::current_num_threads();
    let prov = Provenance::collect("none (CPU only: cubature cpu-f64)".into(), threads);
    let grid = Grid {
        panels: 16,
        nodes: 8,
    };
    let pb = ProgressBar::new((files.len() * (1 + opts.lobes.len())) as u64);
    pb.set_style(
        ProgressStyle::with_template("{msg:<24} [{bar:40}] {percent:>3}% ({elapsed}, eta {eta})")
            .expect("template")
            .progress_chars("=> "),
    );
    let mut rows = Vec::new();
    for file in &files {
        let name: String = file
            .file_stem()
            .map_or("map".into(), |s| s.to_string_lossy().into());
        pb.set_message(format!("{name}: reference"));
        let scene = spheres_scene(file, w, h, 24)?;
        let env = render::environment(&scene)?;
        let prepared = render::prepare(&scene)?;
        let light = render::TruthLight::of_envmap(&env)?;
        let truth = render::render_reference(&scene, &light, &prepared, grid, &|_, _| {});
        let objects = render::object_map(&scene);
        pb.inc(1);
        for &n in opts.lobes {
            pb.set_message(format!("{name}: {n} lobes"));
            let fit = fit_sgs(&env, n, &FitOptions::default())
                .with_context(|| format!("{name}, {n} lobes"))?;
            let sgs = cull(&fit.lobes);
            let t = std::time::Instant::now();
            let img = render::render_cpu_with(
                &scene,
                &prepared,
                &Shading::new(ShadingMethod::Cubature, &sgs, &scene.lights),
            )?;
            let shade_seconds = t.elapsed().as_secs_f64();
            let on = |j| img.rel_l2_where(&truth, |k| objects[k] == Some(j));
            rows.push(CurveRow {
                map: name.clone(),
                lobes: n,
                shaded: sgs.len(),
                fit_rel_l2: fit.rel_l2,
                fit_seconds: fit.seconds,
                shade_seconds,
                per_sphere: [on(0)?, on(1)?, on(2)?],
            });
            pb.inc(1);
        }
    }
    pb.finish_and_clear();
    let mut md = format!(
        "# asg bench --fits --fit-curve\n\n{}\n\
         Image relative L2 per sphere (0 Ashikhmin–Shirley, 1 GGX, 2 Beckmann; the scene of \
         `scripts/real-maps.sh` at {w} × {h}) of `cubature` (CPU, f64) under the fitted SG light \
         (culled) against the reference under the true map (f64 quadrature, 16 × 8): the error a \
         user sees, the fit's and the method's together. Fit: wall seconds of `fit_sgs` on one \
         thread; shade: wall seconds of the CPU render ({threads} threads).\n\n",
        provenance_md(&prov)
    );
    md += &md_table(
        &columns(CURVE_HEADER),
        &rows
            .iter()
            .map(|r| curve_cells(r, false))
            .collect::<Vec<_>>(),
    );
    let csv = csv_table(
        &prov,
        &columns(CURVE_HEADER),
        &rows
            .iter()
            .map(|r| curve_cells(r, true))
            .collect::<Vec<_>>(),
    );
    md += "\nOver maps × spheres, per lobe count (against the true map):\n\n\
           | lobes | median | worst | median fit (s) | median shade (s) |\n|---|---|---|---|---|\n";
    for &n in opts.lobes {
        let at: Vec<&CurveRow> = rows.iter().filter(|r| r.lobes == n).collect();
        let mut errs: Vec<f64> = at.iter().flat_map(|r| r.per_sphere).collect();
        let mut fit: Vec<f64> = at.iter().map(|r| r.fit_seconds).collect();
        let mut shade: Vec<f64> = at.iter().map(|r| r.shade_seconds).collect();
        let worst = errs.iter().copied().fold(f64::NAN, f64::max);
        let _ = writeln!(
            md,
            "| {n} | {:.2} % | {:.2} % | {:.2} | {:.3} |",
            100.0 * median(&mut errs),
            100.0 * worst,
            median(&mut fit),
            median(&mut shade)
        );
    }
    print!("\n{md}");
    let md_path = opts.out.join("lobe-curve.md");
    std::fs::write(&md_path, &md).with_context(|| format!("writing {}", md_path.display()))?;
    let csv_path = opts.out.join("lobe-curve.csv");
    std::fs::write(&csv_path, csv).with_context(|| format!("writing {}", csv_path.display()))?;
    let png_path = opts.out.join("lobe-curve.png");
    plot_curve(&rows, &prov, &png_path)?;
    println!(
        "wrote {}, {} and {}",
        md_path.display(),
        csv_path.display(),
        png_path.display()
    );
    Ok(rows)
}

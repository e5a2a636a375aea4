//! `fast` against ground truth at a large size: the shading grid (`asg::render::grid`, every
//! case or every `--step`-th) and the whole-domain sample (`asg::render::domain`), with
//! `cubature`, `tok24` and `paper` beside it, as median / p90 / max of `|error|` in percent.
//!
//! `cargo run --release --example fast_accuracy -- [--step N] [--domain N] [--seed S]
//! [--threads T] [--nodes N] [--newton N] [--worst N] [--theta DEG] [--time REPS]`
//! (`--time`: CPU ns per shaded point of each method on every grid case, one thread).

use rayon::prelude::*;
use std::f64::consts::PI;

use asg::render::domain;
use asg::render::fast::{self, Settings};
use asg::render::grid::{self, Stats};
use asg::render::integrand::Point;
use asg::render::method::ShadingMethod;
use asg::render::point::light_terms;
use asg::render::shade::Prepared;

fn arg(name: &str, default: usize) -> usize {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|k| args.get(k + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Errors per method name: (label of the bucket, error).
type Rows = Vec<(String, Vec<(String, f64)>)>;

fn fast_terms(pt: &Point<'_>, p: asg::Vec3<f64>, nu: f64, set: &Settings) -> (f64, f64, f64) {
    let (a, b) = fast::specular_with(pt, p, nu, set);
    (a, b, pt.diffuse(p, nu))
}

fn print(rows: &Rows, methods: &[&str]) {
    let mut buckets: Vec<String> = Vec::new();
    for (_, es) in rows {
        for (b, _) in es {
            if !buckets.contains(b) {
                buckets.push(b.clone());
            }
        }
    }
    print!("{:<24}", "bucket");
    for m in methods {
        print!(" | {m:^22}");
    }
    println!();
    for b in &buckets {
        print!("{b:<24}");
        for m in methods {
            let e: Vec<f64> = rows
                .iter()
                .filter(|(name, _)| name == m)
                .flat_map(|(_, es)| es.iter().filter(|(k, _)| k == b).map(|(_, e)| *e))
                .collect();
            let s = Stats::of(&e);
            if s.count == 0 {
                print!(" | {:^22}", "-");
            } else {
                print!(
                    " | {:>6.2} {:>6.2} {:>8.2}",
                    100.0 * s.median,
                    100.0 * s.p90,
                    100.0 * s.max
                );
            }
        }
        println!();
    }
}

fn main() {
    let step = arg("--step", 1);
    let n_domain = arg("--domain", 2000);
    let seed = arg("--seed", 1) as u64;
    let threads = arg("--threads", 2);
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .expect("the thread pool");
    let set = Settings {
        nodes: arg("--nodes", Settings::default().nodes),
        newton: arg("--newton", Settings::default().newton),
    };
    println!("fast settings {set:?}");
    if arg("--time", 0) > 0 {
        time_methods(&set, arg("--time", 0));
    }
    let others = [
        ShadingMethod::Cubature,
        ShadingMethod::Tok24,
        ShadingMethod::Paper,
    ];
    if step > 0 {
        let th = arg("--theta", 999);
        let cases: Vec<_> = grid::cases()
            .into_iter()
            .step_by(step)
            .filter(|c| th == 999 || c.theta_o == th as f64)
            .collect();
        let t = std::time::Instant::now();
        let per_case: Vec<_> = cases
            .par_iter()
            .map(|c| {
                let rec = grid::run_case(c, &others, None).expect("grid case");
                let mat = Prepared::new(&c.material(0.04, grid::DIFFUSE)).expect("material");
                let (o, p) = c.geometry();
                let (a, b, d) = fast_terms(&Point { mat: &mat, o }, p, 0.5 * c.sharpness, &set);
                let fast: [f64; 4] = std::array::from_fn(|k| {
                    let (f0, kd) = grid::VARIANTS[k];
                    (f0 * a + (1.0 - f0) * b + kd / PI * d) / rec.reference[k] - 1.0
                });
                (rec, fast)
            })
            .collect();
        println!("grid: {} cases in {:.1?}", cases.len(), t.elapsed());
        let mut rows: Rows = Vec::new();
        for (rec, fe) in &per_case {
            let c = &rec.case;
            let labels = |k: usize| {
                vec![
                    "all".to_string(),
                    grid::MODELS[c.model].to_string(),
                    format!("theta_o {}", c.theta_o),
                    format!("s {:e}", c.sharpness),
                    format!("F0 {} kd {}", grid::VARIANTS[k].0, grid::VARIANTS[k].1),
                    format!(
                        "{} F0 {} kd {}",
                        grid::MODELS[c.model],
                        grid::VARIANTS[k].0,
                        grid::VARIANTS[k].1
                    ),
                ]
            };
            let mut push = |name: &str, e: [f64; 4]| {
                let mut es = Vec::new();
                for (k, &ek) in e.iter().enumerate() {
                    for l in labels(k) {
                        es.push((l, ek));
                    }
                }
                rows.push((name.to_string(), es));
            };
            push("fast", *fe);
            for m in others {
                if let Some(e) = rec.errors(m) {
                    push(m.name(), e);
                }
            }
        }
        print(&rows, &["fast", "cubature", "tok24", "paper"]);
        let mut worst: Vec<(f64, usize, usize)> = Vec::new();
        for (j, (_, fe)) in per_case.iter().enumerate() {
            for (k, e) in fe.iter().enumerate() {
                worst.push((e.abs(), j, k));
            }
        }
        worst.sort_by(|a, b| b.0.total_cmp(&a.0));
        for &(_, j, k) in worst.iter().take(arg("--worst", 8)) {
            let (rec, fe) = &per_case[j];
            println!(
                "fast {:+.3} variant {k}: {:?} cub {:?}",
                fe[k],
                rec.case,
                rec.errors(ShadingMethod::Cubature).map(|e| e[k])
            );
            if arg("--diag", 0) == 1 {
                let c = &rec.case;
                let mat = Prepared::new(&c.material(0.04, grid::DIFFUSE)).expect("material");
                let (o, p) = c.geometry();
                let r = light_terms(
                    ShadingMethod::Reference,
                    &Point { mat: &mat, o },
                    p,
                    0.5 * c.sharpness,
                )
                .unwrap();
                println!("  reference a {:.4e}", r.a);
            }
        }
    }
    if n_domain > 0 {
        let cases = domain::sample(n_domain, seed);
        let t = std::time::Instant::now();
        let per_case: Vec<_> = cases
            .par_iter()
            .map(|c| {
                let mat = Prepared::new(&c.material).expect("material");
                let pt = Point { mat: &mat, o: c.o };
                let r = light_terms(ShadingMethod::Reference, &pt, c.p, c.nu).expect("reference");
                let reference = c.radiance(r.a, r.b, r.diffuse);
                let (a, b, d) = fast_terms(&pt, c.p, c.nu, &set);
                let mut out = vec![("fast".to_string(), c.radiance(a, b, d) / reference - 1.0)];
                for m in [ShadingMethod::Cubature, ShadingMethod::Tok24] {
                    if let Ok(t) = light_terms(m, &pt, c.p, c.nu) {
                        out.push((
                            m.name().into(),
                            c.radiance(t.a, t.b, t.diffuse) / reference - 1.0,
                        ));
                    }
                }
                (reference, out)
            })
            .collect();
        println!("domain: {} cases in {:.1?}", cases.len(), t.elapsed());
        let mut rows: Rows = Vec::new();
        let mut worst: Vec<(f64, usize)> = Vec::new();
        let mut cub_worst: Vec<(f64, usize)> = Vec::new();
        let zero = per_case
            .iter()
            .filter(|(r, _)| r.is_nan() || *r <= 0.0)
            .count();
        println!("{zero} cases with a zero reference left out");
        for (k, (c, (reference, out))) in cases.iter().zip(&per_case).enumerate() {
            if reference.is_nan() || *reference <= 0.0 {
                continue;
            }
            let model = c.material.ndf;
            let mname = match model {
                asg::render::scene::Ndf::Ggx { .. } => "ggx",
                asg::render::scene::Ndf::Beckmann { .. } => "beckmann",
                asg::render::scene::Ndf::AshikhminShirley { .. } => "ashikhmin-shirley",
            };
            let th = c.o.z.acos().to_degrees();
            let labels = [
                "all".to_string(),
                mname.to_string(),
                if c.near { "near lobe" } else { "horizon" }.to_string(),
                format!("theta_o {}", (th / 30.0).floor() as u32 * 30),
                format!(
                    "light z {}",
                    if c.p.z < 0.0 {
                        "< 0"
                    } else if c.p.z < 0.2 {
                        "0-0.2"
                    } else {
                        ">= 0.2"
                    }
                ),
                format!("s 10^{}", (2.0 * c.nu).log10().floor()),
            ];
            for (name, e) in out {
                if name == "fast" {
                    worst.push((e.abs(), k));
                }
                if name == "cubature" {
                    cub_worst.push((e.abs(), k));
                }
                rows.push((
                    name.clone(),
                    labels.iter().map(|l| (l.clone(), *e)).collect(),
                ));
            }
        }
        cub_worst.sort_by(|a, b| b.0.total_cmp(&a.0));
        for &(e, k) in cub_worst.iter().take(arg("--worst", 8)) {
            let c = &cases[k];
            println!(
                "cubature {:+.3}: {:?} sh {} o {:?} p {:?} nu {:.3} ref {:.3e}",
                e, c.material.ndf, c.material.shadowing, c.o, c.p, c.nu, per_case[k].0
            );
        }
        print(&rows, &["fast", "cubature", "tok24"]);
        worst.sort_by(|a, b| b.0.total_cmp(&a.0));
        for &(e, k) in worst.iter().take(arg("--worst", 8)) {
            let c = &cases[k];
            println!(
                "fast {:+.3}: {:?} sh {} F {:?} kd {:.2} o {:?} p {:?} nu {:.3} ref {:.3e}",
                e,
                c.material.ndf,
                c.material.shadowing,
                c.material.fresnel.map(|f| f[0]),
                c.material.diffuse[0],
                c.o,
                c.p,
                c.nu,
                per_case[k].0
            );
        }
    }
}

/// One shaded point's radiance from `(material, o, p, ν)`.
type PointFn<'a> = dyn Fn(&Prepared, asg::Vec3<f64>, asg::Vec3<f64>, f64) -> f64 + 'a;

/// CPU ns per shaded point (one SG light, F0 0.04, k_d 0.2) of `fast`, `cubature`, `tok24`
/// (GGX cases only) and `paper` on every grid case, `reps` times, one thread.
fn time_methods(set: &Settings, reps: usize) {
    use asg::render::point::shade_point;
    use asg::render::sgfit::RgbSg;
    use asg::render::shade::local_frame;
    let cases = grid::cases();
    let inputs: Vec<_> = cases
        .iter()
        .map(|c| {
            let mat = Prepared::new(&c.material(0.04, grid::DIFFUSE)).expect("material");
            let (o, p) = c.geometry();
            (mat, o, p, 0.5 * c.sharpness, c.model)
        })
        .collect();
    let time = |name: &str, ggx_only: bool, f: &PointFn<'_>| {
        let mut sink = 0.0;
        let mut count = 0usize;
        let t = std::time::Instant::now();
        for _ in 0..reps {
            for (mat, o, p, nu, model) in &inputs {
                if ggx_only && *model != 0 {
                    continue;
                }
                sink += f(mat, *o, *p, *nu);
                count += 1;
            }
        }
        let ns = t.elapsed().as_nanos() as f64 / count as f64;
        println!("{name:<10} {ns:>9.0} ns/point ({count} points, checksum {sink:.3e})");
        ns
    };
    println!("CPU, one thread, test profile (opt-level 2), every grid case x {reps}:");
    let fast: &PointFn<'_> = &|mat, o, p, nu| {
        let (a, b, d) = fast_terms(&Point { mat, o }, p, nu, set);
        0.04 * a + 0.96 * b + 0.2 / PI * d
    };
    let per_light = |method| {
        move |mat: &Prepared, o, p, nu| {
            let t = light_terms(method, &Point { mat, o }, p, nu).unwrap();
            0.04 * t.a + 0.96 * t.b + 0.2 / PI * t.diffuse
        }
    };
    let paper: &PointFn<'_> = &|mat, o, p, nu| {
        let light = RgbSg::new(p, nu, [1.0; 3]).unwrap();
        shade_point(ShadingMethod::Paper, &local_frame(), o, mat, &[light], &[]).unwrap()[0]
    };
    time("fast", false, fast);
    time("cubature", false, &per_light(ShadingMethod::Cubature));
    time("paper", false, paper);
    time("fast ggx", true, fast);
    time("tok24 ggx", true, &per_light(ShadingMethod::Tok24));
    time("paper ggx", true, paper);
}

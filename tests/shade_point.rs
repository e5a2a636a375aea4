//! Per-point shading against ground truth on the single-light grid (`asg::render::grid`), and
//! two failure modes of the paper's pipeline in renders: the night map's wide light off or behind the
//! warped lobe, and Beckmann's bright rim at grazing view.

use std::fmt::Display;

use asg::math::Vec3;
use asg::render::grid::{self, Record, Stats};
use asg::render::material::{local_frame, Prepared};
use asg::render::method::ShadingMethod;
use asg::render::point::{diffuse_integral, light_terms, shade_point, Point};
use asg::render::scene::{Material, Ndf};
use asg::render::sgfit::RgbSg;

const METHODS: [ShadingMethod; 4] = [
    ShadingMethod::Cubature,
    ShadingMethod::PaperPeak,
    ShadingMethod::Tok24,
    ShadingMethod::Paper,
];

/// Runs the grid cases on all cores.
fn run(cases: &[grid::Case], perturb: Option<(ShadingMethod, f64)>) -> Vec<Record> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let chunks: Vec<_> = cases.chunks(cases.len().div_ceil(threads).max(1)).collect();
    std::thread::scope(|s| {
        let hs: Vec<_> = chunks
            .iter()
            .map(|c| {
                s.spawn(move || {
                    c.iter()
                        .map(|c| grid::run_case(c, &METHODS, perturb).expect("grid case"))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        hs.into_iter().flat_map(|h| h.join().unwrap()).collect()
    })
}

/// The full grid's table (every case, every method): the README's numbers.
/// `cargo test --release --features render --test shade_point -- --ignored --nocapture full_grid`
#[test]
#[ignore]
fn full_grid() {
    let cases = grid::cases();
    let t = std::time::Instant::now();
    let records = run(&cases, None);
    println!("{} cases in {:.1?}", cases.len(), t.elapsed());
    println!("{}", grid::table(&records, &METHODS));
    if let Ok(path) = std::env::var("ASG_GRID_CSV") {
        std::fs::write(path, grid::csv(&records)).unwrap();
    }
}

/// Every 23rd case of the grid (all models, views, sharpness values and offsets occur).
fn sample() -> Vec<grid::Case> {
    grid::cases().into_iter().step_by(23).collect()
}

fn stats(records: &[Record], m: ShadingMethod, keep: impl Fn(&grid::Case, usize) -> bool) -> Stats {
    Stats::of(&grid::errors_where(records, m, keep))
}

/// The default method within the measured numbers on a sample of the grid (bounds: measured
/// with a margin, from above and below), better than `tok24` and `paper` in every θo and every
/// s bucket (median and p90), and `tok24` refusing the non-GGX models.
#[test]
fn grid_sample_default_beats_the_anchors() {
    let records = run(&sample(), None);
    println!("{}", grid::table(&records, &METHODS));
    let c = stats(&records, ShadingMethod::Cubature, |_, _| true);
    println!("cubature sample: {c:?}");
    // Measured on this sample: median 7.5e-4, p90 1.2e-3, max 8.8e-3.
    assert!(c.median < 1.0e-3 && c.median > 5e-4, "{c:?}");
    assert!(c.p90 < 1.6e-3 && c.p90 > 8e-4, "{c:?}");
    assert!(c.max < 1.2e-2 && c.max > 5e-3, "{c:?}");
    type Keep = Box<dyn Fn(&grid::Case, usize) -> bool>;
    let mut buckets: Vec<(String, Keep)> = Vec::new();
    for t in grid::THETA_O {
        buckets.push((format!("theta_o {t}"), Box::new(move |c, _| c.theta_o == t)));
    }
    for s in grid::SHARPNESS {
        buckets.push((format!("s {s}"), Box::new(move |c, _| c.sharpness == s)));
    }
    for (name, keep) in &buckets {
        let ours = stats(&records, ShadingMethod::Cubature, keep);
        for other in [ShadingMethod::Tok24, ShadingMethod::Paper] {
            let them = stats(&records, other, keep);
            if them.count == 0 {
                continue;
            }
            assert!(
                ours.median < them.median && ours.p90 < them.p90,
                "{name}: cubature {ours:?} vs {} {them:?}",
                other.name()
            );
        }
    }
    let refused = records
        .iter()
        .filter(|r| r.errors(ShadingMethod::Tok24).is_none())
        .all(|r| r.case.model != 0);
    assert!(refused, "tok24 refuses exactly the non-GGX models");
}

/// The grid's numbers come from the reference: a method scaled by 1.05 shows a 5 % error.
#[test]
fn a_perturbed_method_shows_up_in_the_grid() {
    let cases: Vec<_> = grid::cases().into_iter().step_by(97).collect();
    let records = run(&cases, Some((ShadingMethod::Cubature, 1.05)));
    let s = stats(&records, ShadingMethod::Cubature, |_, _| true);
    println!("perturbed cubature: {s:?}");
    assert!((s.median - 0.05).abs() < 3e-3 && s.bias > 0.045, "{s:?}");
    let t = stats(&records, ShadingMethod::Paper, |_, _| true);
    assert!(t.median > 5e-3, "paper unchanged: {t:?}");
}

/// The diffuse term's 1-D integral against sphere quadrature, light above, at and below the
/// horizon, wide and sharp.
#[test]
fn diffuse_integral_matches_quadrature() {
    let mat = Prepared::new(&Material {
        diffuse: [0.5; 3],
        specular: [1.0; 3],
        ndf: Ndf::Beckmann { ax: 0.3, ay: 0.3 },
        fresnel: None,
        shadowing: true,
    })
    .unwrap();
    let o = Vec3::new(0.0, 0.0, 1.0);
    let mut worst = 0.0f64;
    for nu in [0.05, 0.5, 5.0, 50.0, 5e3] {
        for deg in [0.0f64, 30.0, 80.0, 90.0, 95.0, 120.0, 170.0] {
            let t = deg.to_radians();
            let p = Vec3::new(t.sin(), 0.0, t.cos());
            let truth = light_terms(ShadingMethod::Reference, &Point { mat: &mat, o }, p, nu)
                .unwrap()
                .diffuse;
            let got = diffuse_integral(t.cos(), nu);
            let e = (got - truth).abs() / truth.max(1e-12);
            if truth > 1e-30 {
                worst = worst.max(e);
            }
        }
    }
    println!("diffuse integral worst rel err {worst:.2e}");
    // Measured 4.3e-5 (small ν, light near the horizon).
    assert!(worst < 6e-5 && worst > 1e-6, "{worst}");
}

/// Relative error of `method` at one point under one SG light (contract ν) of colour 1.
fn point_error(mat: &Material, o: Vec3<f64>, p: Vec3<f64>, nu: f64, method: ShadingMethod) -> f64 {
    let prep = Prepared::new(mat).unwrap();
    let light = [RgbSg::new(p, nu, [1.0; 3]).unwrap()];
    let f = local_frame();
    let truth = shade_point(ShadingMethod::Reference, &f, o, &prep, &light, &[]).unwrap()[0];
    let got = shade_point(method, &f, o, &prep, &light, &[]).unwrap()[0];
    got / truth - 1.0
}

/// The default method's and the paper's errors over a set of points, each printed: the default's
/// worst, the paper's best and worst (absolute values).
struct PointErrors {
    cubature: f64,
    paper_best: f64,
    paper_worst: f64,
}

impl PointErrors {
    fn new() -> Self {
        Self {
            cubature: 0.0,
            paper_best: f64::INFINITY,
            paper_worst: 0.0,
        }
    }

    /// Both methods' errors at one point ([`point_error`]), printed under `label`.
    fn add(&mut self, mat: &Material, o: Vec3<f64>, p: Vec3<f64>, nu: f64, label: impl Display) {
        let e = point_error(mat, o, p, nu, ShadingMethod::Cubature);
        let ep = point_error(mat, o, p, nu, ShadingMethod::Paper);
        println!("{label}: cubature {e:+.2e}, paper {ep:+.3}");
        self.cubature = self.cubature.max(e.abs());
        self.paper_best = self.paper_best.min(ep.abs());
        self.paper_worst = self.paper_worst.max(ep.abs());
    }
}

/// The night map's failure: Ashikhmin–Shirley (88.9, 900) (the ASG (44, 450)) under a wide light
/// (contract ν 0.5) 60–120° off the warped lobe's axis. `paper` is far too dark and black once
/// the light is behind the lobe; the default holds.
#[test]
fn night_wide_light_off_and_behind_the_lobe() {
    let mat = Material {
        diffuse: [0.0; 3],
        specular: [1.0; 3],
        ndf: Ndf::AshikhminShirley {
            nu: 88.9,
            nv: 900.0,
        },
        fresnel: None,
        shadowing: false,
    };
    let t = 30f64.to_radians();
    let o = Vec3::new(t.sin(), 0.0, t.cos());
    let mirror = Vec3::new(-o.x, 0.0, o.z);
    let mut errs = PointErrors::new();
    for deg in [60.0f64, 80.0, 91.0, 100.0, 120.0] {
        // The mirror direction turned by `deg` within the plane of incidence, over the normal
        // (120°: on the horizon).
        let d = deg.to_radians();
        let up = Vec3::new(t.cos(), 0.0, t.sin());
        let p = (mirror * d.cos() + up * d.sin()).normalize();
        errs.add(&mat, o, p, 0.5, format_args!("{deg} deg"));
    }
    // Measured: cubature within 3.3e-4, paper 41–100 % too dark.
    let (ours, paper) = (errs.cubature, errs.paper_best);
    assert!(ours < 5e-4 && ours > 1e-4, "cubature worst {ours}");
    assert!(paper > 0.35, "paper's best {paper}");
}

/// Beckmann's bright rim: the real-map scene's Beckmann material (α 0.3, 0.05) at grazing views under wide and medium
/// lights at the mirror direction and overhead.
#[test]
fn grazing_rim_beckmann() {
    let mat = Material {
        diffuse: [0.2; 3],
        specular: [1.0; 3],
        ndf: Ndf::Beckmann { ax: 0.3, ay: 0.05 },
        fresnel: Some([0.04; 3]),
        shadowing: true,
    };
    let mut errs = PointErrors::new();
    for deg in [80.0f64, 85.0, 88.0] {
        for tau in [0.0f64, 90.0] {
            let (t, a) = (deg.to_radians(), tau.to_radians());
            let o = Vec3::new(t.sin() * a.cos(), t.sin() * a.sin(), t.cos());
            let mirror = Vec3::new(-o.x, -o.y, o.z);
            for p in [mirror, Vec3::new(0.0, 0.0, 1.0)] {
                for nu in [5.0, 50.0] {
                    let label = format!("{deg} deg tau {tau} p {p:?} nu {nu}");
                    errs.add(&mat, o, p, nu, label);
                }
            }
        }
    }
    // Measured: cubature within 1.7e-4, paper up to 60 %.
    let (ours, paper) = (errs.cubature, errs.paper_worst);
    assert!(ours < 3e-4 && ours > 5e-5, "cubature worst {ours}");
    assert!(paper > 0.5, "paper worst {paper}");
}

/// `tok24` refuses what it does not hold, with a typed error.
#[test]
fn tok24_refuses_other_models() {
    for ndf in [
        Ndf::Beckmann { ax: 0.2, ay: 0.2 },
        Ndf::AshikhminShirley { nu: 50.0, nv: 50.0 },
    ] {
        let mat = Material {
            diffuse: [0.0; 3],
            specular: [1.0; 3],
            ndf,
            fresnel: None,
            shadowing: true,
        };
        let prep = Prepared::new(&mat).unwrap();
        let light = [RgbSg::new(Vec3::new(0.0, 0.0, 1.0), 5.0, [1.0; 3]).unwrap()];
        let r = shade_point(
            ShadingMethod::Tok24,
            &local_frame(),
            Vec3::new(0.0, 0.0, 1.0),
            &prep,
            &light,
            &[],
        );
        assert!(matches!(r, Err(asg::Error::OutOfDomain { .. })), "{r:?}");
    }
}

/// Accuracy against cost of the cubature's sizes on a sample of the grid (the README's table):
/// `cargo test --release --features render --test shade_point -- --ignored --nocapture rule_sweep`
#[test]
#[ignore]
fn rule_sweep() {
    use asg::render::cubature::{evaluations, specular, Rule};
    let cases: Vec<_> = grid::cases().into_iter().step_by(7).collect();
    let refs: Vec<_> = cases
        .iter()
        .map(|c| grid::terms(c, ShadingMethod::Reference).unwrap())
        .collect();
    for (radial, rays, newton) in [
        (1, 4, 0),
        (2, 4, 0),
        (2, 6, 1),
        (3, 6, 1),
        (4, 6, 3),
        (5, 8, 3),
        (6, 8, 3),
        (6, 10, 3),
        (6, 10, 4),
        (8, 12, 4),
        (12, 24, 6),
    ] {
        let rule = Rule {
            radial,
            rays,
            newton,
        };
        let before = evaluations();
        let mut errs = Vec::new();
        for (c, r) in cases.iter().zip(&refs) {
            let mat = Prepared::new(&c.material(0.04, 0.0)).unwrap();
            let (o, p) = c.geometry();
            let (a, b) = specular(&Point { mat: &mat, o }, p, 0.5 * c.sharpness, &rule);
            errs.push(a / r.a - 1.0);
            if (a / r.a - 1.0).abs() > 0.02 && std::env::var("ASG_SWEEP_WORST").is_ok() {
                println!("  {:+.3} {c:?}", a / r.a - 1.0);
            }
            errs.push((0.04 * a + 0.96 * b) / (0.04 * r.a + 0.96 * r.b) - 1.0);
        }
        let per = (evaluations() - before) as f64 / cases.len() as f64;
        let s = Stats::of(&errs);
        println!(
            "{rule:?}: {per:.0} evaluations/light; median {:.3} % p90 {:.3} % max {:.2} %",
            100.0 * s.median,
            100.0 * s.p90,
            100.0 * s.max
        );
    }
}

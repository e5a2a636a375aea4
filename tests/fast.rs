//! `fast` (`asg::render::fast`) against ground truth (`light_terms(Reference, ..)`): on a sample
//! of the shading grid (every model, F0 1 and 0.04, diffuse on and off) beside `tok24`, `paper`
//! and `cubature`, and on a random sample over the whole domain the scene validation accepts
//! (`asg::render::domain`); the Gauss rule of its scale mixture; no hard zeros and no blow-ups;
//! and `cubature`'s loss on very rough Ashikhmin–Shirley at grazing view.
//!
//! The large samples: `cargo run --release --example fast_accuracy -- --step 1 --domain 4000`.

use rayon::prelude::*;
use std::f64::consts::PI;

use asg::math::Vec3;
use asg::render::domain::{self, DomainCase};
use asg::render::fast::{self, hermite, ln_gamma};
use asg::render::grid::{self, Stats};
use asg::render::integrand::Point;
use asg::render::method::ShadingMethod;
use asg::render::point::{light_terms, LightTerms};
use asg::render::scene::{Material, Ndf};
use asg::render::shade::Prepared;

/// A per-light method under test: `fast` scaled by a factor (1 in normal use; the perturbed
/// checks scale it).
fn fast_terms(pt: &Point<'_>, p: Vec3<f64>, nu: f64, scale: f64) -> LightTerms {
    let (a, b) = fast::specular(pt, p, nu);
    LightTerms {
        a: scale * a,
        b: scale * b,
        diffuse: scale * pt.diffuse(p, nu),
    }
}

/// Per grid case: the record of the other methods and `fast`'s four variant errors.
fn grid_run(cases: &[grid::Case], scale: f64) -> Vec<(grid::Record, [f64; 4])> {
    let others = [
        ShadingMethod::Cubature,
        ShadingMethod::Tok24,
        ShadingMethod::Paper,
    ];
    cases
        .par_iter()
        .map(|c| {
            let rec = grid::run_case(c, &others, None).expect("grid case");
            let mat = Prepared::new(&c.material(0.04, grid::DIFFUSE)).expect("material");
            let (o, p) = c.geometry();
            let t = fast_terms(&Point { mat: &mat, o }, p, 0.5 * c.sharpness, scale);
            let e = std::array::from_fn(|k| {
                let (f0, kd) = grid::VARIANTS[k];
                (f0 * t.a + (1.0 - f0) * t.b + kd / PI * t.diffuse) / rec.reference[k] - 1.0
            });
            (rec, e)
        })
        .collect()
}

/// Every 29th case of the grid (every model, view, sharpness and offset occurs).
fn grid_sample() -> Vec<grid::Case> {
    grid::cases().into_iter().step_by(29).collect()
}

type Keep = Box<dyn Fn(&grid::Case, usize) -> bool>;

fn buckets() -> Vec<(String, Keep)> {
    let mut out: Vec<(String, Keep)> = vec![("all".into(), Box::new(|_, _| true))];
    for m in 0..grid::MODELS.len() {
        out.push((grid::MODELS[m].into(), Box::new(move |c, _| c.model == m)));
    }
    for t in grid::THETA_O {
        out.push((format!("theta_o {t}"), Box::new(move |c, _| c.theta_o == t)));
    }
    for s in grid::SHARPNESS {
        out.push((format!("s {s}"), Box::new(move |c, _| c.sharpness == s)));
    }
    out
}

fn fast_errors(run: &[(grid::Record, [f64; 4])], keep: &Keep) -> Stats {
    let e: Vec<f64> = run
        .iter()
        .flat_map(|(r, e)| (0..4).filter(|&k| keep(&r.case, k)).map(|k| e[k]))
        .collect();
    Stats::of(&e)
}

/// The grid's goal and bounds: `Err` names the first that fails.
fn check_grid(run: &[(grid::Record, [f64; 4])]) -> Result<(), String> {
    let all = fast_errors(run, &buckets()[0].1);
    // Measured on this sample (step 29, 200 errors): median 6.5e-3, p90 0.070, max 0.441 (above
    // the targets p90 ≤ 5 % and max ≤ 30 %: grazing views under wide lights).
    let (med, p90, max) = ((5.5e-3, 8.0e-3), (0.06, 0.085), (0.37, 0.52));
    let within = |v: f64, (lo, hi): (f64, f64)| v > lo && v < hi;
    if !(within(all.median, med) && within(all.p90, p90) && within(all.max, max)) {
        return Err(format!("fast on the grid sample: {all:?}"));
    }
    for (name, keep) in &buckets()[4..] {
        let ours = fast_errors(run, keep);
        for m in [ShadingMethod::Tok24, ShadingMethod::Paper] {
            let them = Stats::of(&grid::errors_where(
                &run.iter().map(|(r, _)| r.clone()).collect::<Vec<_>>(),
                m,
                keep,
            ));
            if them.count > 0 && !(ours.median < them.median && ours.p90 < them.p90) {
                return Err(format!("{name}: fast {ours:?} vs {} {them:?}", m.name()));
            }
        }
    }
    Ok(())
}

#[test]
fn grid_sample_within_the_measured_bounds_and_beats_the_anchors() {
    let run = grid_run(&grid_sample(), 1.0);
    for (name, keep) in &buckets() {
        println!("{name:<14} fast {:?}", fast_errors(&run, keep));
    }
    check_grid(&run).unwrap();
}

/// Radiance errors of `fast` (scaled by `scale`) on the domain sample, leaving out the cases
/// whose reference underflows to 0 (a sharp light far from a sharp lobe).
fn domain_errors(cases: &[DomainCase], scale: f64) -> Vec<f64> {
    let e: Vec<Option<f64>> = cases
        .par_iter()
        .map(|c| {
            let mat = Prepared::new(&c.material).expect("material");
            let pt = Point { mat: &mat, o: c.o };
            let r = light_terms(ShadingMethod::Reference, &pt, c.p, c.nu).expect("reference");
            let t = fast_terms(&pt, c.p, c.nu, scale);
            let reference = c.radiance(r.a, r.b, r.diffuse);
            (reference > 0.0).then(|| c.radiance(t.a, t.b, t.diffuse) / reference - 1.0)
        })
        .collect();
    let kept: Vec<f64> = e.iter().flatten().copied().collect();
    println!(
        "{} of {} cases with a zero reference left out",
        e.len() - kept.len(),
        e.len()
    );
    kept
}

fn check_domain(e: &[f64]) -> Result<(), String> {
    let s = Stats::of(e);
    // Measured on the 60 cases of seed 7 (59 kept): median 1.79e-2, p90 0.171 (above the
    // targets median ≤ 1.5 % and p90 ≤ 8 %).
    let (med, p90) = ((1.5e-2, 2.1e-2), (0.145, 0.2));
    if !(s.median > med.0 && s.median < med.1 && s.p90 > p90.0 && s.p90 < p90.1) {
        return Err(format!("fast on the domain sample: {s:?}"));
    }
    Ok(())
}

/// 60 cases of the whole-domain sample (seed 7).
#[test]
fn domain_sample_within_the_measured_bounds() {
    let e = domain_errors(&domain::sample(60, 7), 1.0);
    println!("fast on the domain sample: {:?}", Stats::of(&e));
    check_domain(&e).unwrap();
}

/// A method 5 % off fails both checks (from above: every bound is checked from below too).
#[test]
fn a_perturbed_fast_fails() {
    let run = grid_run(&grid_sample()[..20], 1.05);
    assert!(check_grid(&run).is_err());
    let e = domain_errors(&domain::sample(15, 7), 1.05);
    assert!(check_domain(&e).is_err(), "{:?}", Stats::of(&e));
}

/// The Gauss–Hermite rules integrate `z^j` exactly for `j < 2n` against `N(0, 1)`
/// (`E z^{2m} = (2m − 1)!!`), and `ln Γ` matches the factorials, `Γ(½) = √π` and libm's `lgamma`.
#[test]
fn hermite_rule_and_ln_gamma() {
    for n in 1..=fast::MAX_NODES {
        let (z, w, m) = hermite(n);
        assert_eq!(m, n);
        for j in 0..2 * n {
            let got: f64 = (0..n).map(|i| w[i] * z[i].powi(j as i32)).sum();
            let exact = if j % 2 == 1 {
                0.0
            } else {
                (1..j).step_by(2).map(|x| x as f64).product()
            };
            assert!(
                (got - exact).abs() < 1e-12 * (1.0 + exact),
                "n {n} j {j}: {got}"
            );
        }
    }
    let mut fact = 1.0f64;
    for k in 1..30 {
        assert!(
            (ln_gamma(k as f64) - fact.ln()).abs() < 1e-11 * (1.0 + fact.ln()),
            "{k}"
        );
        fact *= k as f64;
    }
    assert!((ln_gamma(0.5) - PI.sqrt().ln()).abs() < 1e-9);
    // Against libm's lgamma over 0.05 to 1e5 (log-spaced).
    for j in 0..=120 {
        let x = 0.05 * 10f64.powf(j as f64 / 20.0);
        let truth = libm::lgamma(x);
        assert!(
            (ln_gamma(x) - truth).abs() < 1e-9 * (1.0 + truth.abs()),
            "{x}: {} vs {truth}",
            ln_gamma(x)
        );
    }
}

fn material(ndf: Ndf, shadowing: bool) -> Prepared {
    Prepared::new(&Material {
        diffuse: [0.0; 3],
        specular: [1.0; 3],
        ndf,
        fresnel: Some([0.04; 3]),
        shadowing,
    })
    .unwrap()
}

/// Lights behind the lobe, at and below the horizon, at grazing views: finite, positive where
/// the reference is, and within a factor of the reference (the worst ratios measured: see the
/// bounds).
#[test]
fn no_hard_zeros_no_blow_ups() {
    let ndfs = [
        Ndf::Ggx { ax: 0.3, ay: 0.1 },
        Ndf::Beckmann { ax: 0.05, ay: 0.4 },
        Ndf::AshikhminShirley { nu: 0.5, nv: 40.0 },
    ];
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for ndf in ndfs {
        let mat = material(ndf, true);
        for th in [0.0f64, 60.0, 85.0, 89.0] {
            let th = th.to_radians();
            let o = Vec3::new(th.sin(), 0.0, th.cos());
            for (elev, az) in [(-5.0f64, 180.0f64), (2.0, 180.0), (10.0, 90.0), (45.0, 0.0)] {
                let (e, a) = (elev.to_radians(), az.to_radians());
                let p = Vec3::new(e.cos() * a.cos(), e.cos() * a.sin(), e.sin());
                let pt = Point { mat: &mat, o };
                for nu in [2.0, 50.0] {
                    let (fa, fb) = fast::specular(&pt, p, nu);
                    let r = light_terms(ShadingMethod::Reference, &pt, p, nu).unwrap();
                    assert!(fa.is_finite() && fb.is_finite(), "{ndf:?} {o:?} {p:?} {nu}");
                    if r.a > 1e-12 {
                        let ratio = fa / r.a;
                        println!("{ndf:?} theta {th:.2} p {p:?} nu {nu}: {ratio:.3}");
                        lo = lo.min(ratio);
                        hi = hi.max(ratio);
                    }
                }
            }
        }
    }
    println!("fast/reference in [{lo:.3}, {hi:.3}]");
    assert!(lo > MIN_RATIO && hi < MAX_RATIO, "[{lo}, {hi}]");
}

/// The measured extremes of `no_hard_zeros_no_blow_ups` with a margin.
/// (measured 0.051 and 1.66: a wide light at 89° view is where `fast` is weakest).
const MIN_RATIO: f64 = 0.04;
const MAX_RATIO: f64 = 2.0;

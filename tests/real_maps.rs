//! The shading methods under real environment maps (the three CC0 maps vendored in
//! `tests/data/hdri`, see its LICENSE.md): the scene of `scripts/real-maps.sh` (Ashikhmin–Shirley,
//! GGX and Beckmann spheres, Smith shadowing on the microfacet ones) at 72 × 24, each sphere's
//! method error against the f64 reference under the same fitted SG light (the method's own error,
//! apart from the fit), and against the reference under the true map (the error a user sees). `scripts/real-maps.sh` runs the same at 144 × 48 on eight maps.

use asg::render::features::cull;
use asg::render::method::{Shading, ShadingMethod};
use asg::render::scene::Scene;
use asg::render::sgfit::{fit_sgs, fit_sgs_nnls, rel_l2_error, FitOptions};
use asg::render::shade::Grid;
use asg::render::{self, image::Image};

/// The script's scene at 72 × 24 under `tests/data/hdri/<map>.exr`.
fn scene(map: &str) -> Scene {
    let exr = format!("{}/tests/data/hdri/{map}.exr", env!("CARGO_MANIFEST_DIR"));
    Scene::real_map_spheres(exr.as_ref(), 72, 24, 24).unwrap()
}

/// Per sphere: (cubature, paper) relative L2 against the reference under the fitted SG light, and
/// cubature's against the reference under the true map (the error a user sees: the fit's and
/// the method's together).
fn method_errors(map: &str) -> Vec<(f64, f64, f64)> {
    let scene = scene(map);
    let env = render::environment(&scene).unwrap();
    let prepared = render::prepare(&scene).unwrap();
    let sgs = cull(
        &fit_sgs(&env, scene.sg_lobes, &FitOptions::default())
            .unwrap()
            .lobes,
    );
    let grid = Grid {
        panels: 16,
        nodes: 8,
    };
    let light = render::TruthLight::of_sgs(&sgs).unwrap();
    let truth = render::render_reference(&scene, &light, &prepared, grid, &|_, _| {});
    let map_light = render::TruthLight::of_envmap(&env).unwrap();
    let truth_map = render::render_reference(&scene, &map_light, &prepared, grid, &|_, _| {});
    let by = |method| {
        render::render_cpu_with(
            &scene,
            &prepared,
            &Shading::new(method, &sgs, &scene.lights),
        )
        .unwrap()
    };
    let (cub, paper) = (by(ShadingMethod::Cubature), by(ShadingMethod::Paper));
    assert!(
        cub.is_valid() && paper.is_valid(),
        "{map}: non-finite pixels"
    );
    let objects = render::object_map(&scene);
    let on = |img: &Image, t: &Image, j| img.rel_l2_where(t, |k| objects[k] == Some(j)).unwrap();
    (0..scene.objects.len())
        .map(|j| {
            (
                on(&cub, &truth, j),
                on(&paper, &truth, j),
                on(&cub, &truth_map, j),
            )
        })
        .collect()
}

#[test]
fn cubature_holds_under_real_maps() {
    let mut worst: f64 = 0.0;
    let mut worst_map: f64 = 0.0;
    for map in ["apartment", "studio", "night"] {
        for (j, (c, p, t)) in method_errors(map).into_iter().enumerate() {
            println!(
                "{map}, sphere {j}: against the SG light cubature {c:.4}, paper {p:.4}; \
                 against the true map cubature {t:.4}"
            );
            assert!(c < BOUND_CUBATURE, "{map}, sphere {j}: cubature {c}");
            assert!(
                p > PAPER_OVER_CUBATURE * c,
                "{map}, sphere {j}: {c} vs paper {p}"
            );
            // Against the true map the fit's error comes on top of the method's.
            assert!(t > c && t < BOUND_TRUE_MAP, "{map}, sphere {j}: {t} vs {c}");
            worst = worst.max(c);
            worst_map = worst_map.max(t);
        }
    }
    assert!(worst > WORST_FROM_BELOW, "worst cubature error {worst}");
    assert!(
        worst_map > TRUE_MAP_FROM_BELOW,
        "worst error against the true map {worst_map}"
    );
}

/// Measured at 72 × 24 (printed by the test): cubature per sphere 0.0007–0.0023 (worst: the
/// Beckmann sphere under `night`), paper 0.088–0.50. Bound: the worst + 35 %; from below: half the
/// worst, so a change that moves the worst case either way is seen (the reference's own quadrature
/// moves errors by about 3.5e-4, see tests/render.rs). Paper is at least 20× cubature on every
/// sphere (measured ≥ 38×).
const BOUND_CUBATURE: f64 = 0.0032;
/// Against the true map at 24 lobes (printed; also `asg bench --fits --fit-curve`,
/// benches/results/lobe-curve.md): cubature per sphere (AS, GGX, Beckmann) apartment 9.3 / 5.7 /
/// 3.7 %, night 18.9 / 9.4 / 15.0 %, studio 16.8 / 3.9 / 11.9 %: the fit's error, far above the
/// method's own (under 0.6 %). Bound: the worst + 35 %; from below: half the worst.
const BOUND_TRUE_MAP: f64 = 0.255;
const TRUE_MAP_FROM_BELOW: f64 = 0.094;
const WORST_FROM_BELOW: f64 = 0.0011;
const PAPER_OVER_CUBATURE: f64 = 20.0;

/// The adaptive environment fit (`fit_sgs`) against the plain baseline, NNLS amplitudes on a fixed
/// Fibonacci basis (`fit_sgs_nnls`, its sharpness scale chosen per map and count from 0.5, 1, 2, 4, 8, 16 in
/// its favour), on the vendored maps at 8, 24 and 64 lobes: rel L2 against the map and fit time.
/// `cargo test --release --test real_maps -- --ignored --nocapture fit_against_nnls`
#[test]
#[ignore = "a table for the README (about a minute in release); `sg_fit_beats_nnls` is the check"]
fn fit_against_nnls() {
    println!(
        "| map | lobes | adaptive fit rel L2 (time) | NNLS fixed basis rel L2 (best scale, time) |"
    );
    println!("|---|---|---|---|");
    for map in ["apartment", "studio", "night"] {
        let env = render::environment(&scene(map)).unwrap();
        for n in [8, 24, 64] {
            let ((a, ta), (b, s, tb)) = (adaptive(&env, n), nnls_best(&env, n));
            println!("| {map} | {n} | {a:.3} ({ta:.2} s) | {b:.3} (×{s}, {tb:.2} s) |");
        }
    }
}

/// At 24 lobes the adaptive fit is closer to every vendored map than the best NNLS baseline.
#[test]
fn sg_fit_beats_nnls() {
    for map in ["apartment", "studio", "night"] {
        let env = render::environment(&scene(map)).unwrap();
        let ((a, _), (b, s, _)) = (adaptive(&env, 24), nnls_best(&env, 24));
        println!("{map}: adaptive {a:.4}, NNLS {b:.4} (scale {s})");
        assert!(a < FIT_OVER_NNLS * b, "{map}: adaptive {a} vs NNLS {b}");
        assert!(FIT_RANGE.contains(&a), "{map}: adaptive {a}");
        assert!(b < 1.0, "{map}: NNLS {b} no better than nothing");
    }
}

/// (rel L2, seconds) of `fit_sgs`.
fn adaptive(env: &asg::render::envmap::EnvMap, n: usize) -> (f64, f64) {
    let t = std::time::Instant::now();
    let fit = fit_sgs(env, n, &FitOptions::default()).unwrap();
    (fit.rel_l2, t.elapsed().as_secs_f64())
}

/// (rel L2, scale, seconds of that scale's fit) of the best `fit_sgs_nnls` over six scales.
fn nnls_best(env: &asg::render::envmap::EnvMap, n: usize) -> (f64, f64, f64) {
    [0.5, 1.0, 2.0, 4.0, 8.0, 16.0]
        .into_iter()
        .map(|s| {
            let t = std::time::Instant::now();
            let lobes = fit_sgs_nnls(env, n, s).unwrap();
            (rel_l2_error(env, &lobes), s, t.elapsed().as_secs_f64())
        })
        .min_by(|x, y| x.0.total_cmp(&y.0))
        .unwrap()
}

/// Measured at 24 lobes (printed): adaptive 0.269 / 0.344 / 0.338 (apartment / studio / night),
/// the best NNLS 0.663 / 0.994 / 0.758, ratios 0.41 / 0.35 / 0.45. Bounds: ratio < 0.6; the
/// adaptive error within 0.25..0.40 (below by ~25 %, above by ~15 %), so a changed fit is seen.
const FIT_OVER_NNLS: f64 = 0.6;
const FIT_RANGE: std::ops::Range<f64> = 0.25..0.40;

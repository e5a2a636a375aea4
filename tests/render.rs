//! The shading application on the CPU: the ground-truth renderer converges, the ASG method
//! (f64 twin of the GPU kernel) is within stated bounds of it with the full warp and clearly
//! better than without the cross term, and scene files are validated.

use asg::math::warp::WarpMethod;
use asg::math::Vec3;
use asg::render::envmap::EnvMap;
use asg::render::features::cull;
use asg::render::method::{Shading, ShadingMethod};
use asg::render::scene::Scene;
use asg::render::sgfit::{fit_sgs, FitOptions};
use asg::render::shade::Grid;
use asg::render::{self, image::Image};

/// A smooth test environment (sky gradient and one broad bright blob), so the reference's
/// quadrature converges fast and the comparison measures the ASG method, not the fit.
fn smooth_env() -> EnvMap {
    let p = Vec3::new(0.64, 0.48, 0.6f64).normalize();
    EnvMap::from_fn(128, |d| {
        let sky = 0.3 + 0.7 * d.z.max(0.0);
        let blob = 20.0 * (200.0 * (d.dot(p) - 1.0)).exp();
        [
            (sky + blob) as f32,
            (0.8 * sky + blob) as f32,
            (0.6 * sky + 0.9 * blob) as f32,
        ]
    })
    .unwrap()
}

fn reference(scene: &Scene, env: &EnvMap, panels: usize) -> Image {
    let prepared = render::prepare(scene).unwrap();
    let light = render::TruthLight::of_envmap(env).unwrap();
    render::render_reference(
        scene,
        &light,
        &prepared,
        Grid { panels, nodes: 8 },
        &|_, _| {},
    )
}

#[test]
fn reference_converges_and_asg_method_is_within_bounds() {
    let scene = Scene::default_scene(72, 24);
    let env = smooth_env();
    let (coarse, fine) = (reference(&scene, &env, 12), reference(&scene, &env, 24));
    let conv = coarse.rel_l2(&fine).unwrap();
    println!("reference: 96² vs 192² nodes per pixel: rel L2 {conv:.2e}");
    assert!(conv < 5e-4, "{conv}");
    assert!(fine.is_valid());

    let prepared = render::prepare(&scene).unwrap();
    let fit = fit_sgs(&env, scene.sg_lobes, &FitOptions::default()).unwrap();
    let sgs = cull(&fit.lobes);
    let full = render::render_cpu(&scene, &prepared, &sgs, WarpMethod::Full)
        .rel_l2(&fine)
        .unwrap();
    let nocross = render::render_cpu(&scene, &prepared, &sgs, WarpMethod::NoCross)
        .rel_l2(&fine)
        .unwrap();
    println!(
        "ASG (fit rel L2 {:.2e}): full warp {full:.4}, no cross term {nocross:.4}",
        fit.rel_l2
    );
    // Measured 8.5e-2 and 0.48: bounds +20 %, and the cross term must matter.
    assert!(full < 0.10, "{full}");
    assert!(nocross > 3.0 * full, "{nocross} vs {full}");
}

#[test]
fn scene_files_are_validated_with_clear_errors() {
    let good = r#"{"camera": {"eye": [0, -5, 0], "target": [0, 0, 0], "up": [0, 0, 1], "fov_deg": 30,
        "width": 8, "height": 8},
      "materials": [{"specular": [1, 1, 1], "ndf": {"model": "beckmann", "ax": 0.1, "ay": 0.3}}],
      "objects": [{"sphere": {"center": [0, 0, 0], "radius": 1}, "material": 0}]}"#;
    let s = Scene::from_json(good).unwrap();
    assert_eq!(s.sg_lobes, 24);
    for (bad, needle) in [
        (good.replace("\"radius\": 1", "\"radius\": -1"), "radius"),
        (
            good.replace("\"material\": 0}", "\"material\": 3}"),
            "material",
        ),
        (good.replace("\"ax\": 0.1", "\"ax\": -0.1"), "ax"),
        // GGX's ASG fit holds for a roughness <= 1 (found by the scene fuzz target).
        (
            good.replace("beckmann", "ggx")
                .replace("\"ax\": 0.1", "\"ax\": 1.2"),
            "ndf.ax",
        ),
        (good.replace("\"fov_deg\": 30", "\"fov_deg\": 0"), "fov"),
        (
            good.replace("\"up\": [0, 0, 1]", "\"up\": [0, 1, 0]"),
            "parallel",
        ),
        (good.replace("beckmann", "phong"), "scene"),
        (good.replace("\"width\": 8", "\"widht\": 8"), "widht"),
        (good.replace("{\"sphere\"", "{\"cube\""), "cube"),
        ("{".to_string(), "scene"),
    ] {
        let e = Scene::from_json(&bad).unwrap_err().to_string();
        assert!(e.contains(needle), "{needle}: {e}");
    }
}

#[test]
fn default_sky_sun_is_resolved_and_method_error_is_bounded() {
    // The built-in sky's sun is 1° wide (sub-texel at 512×256): the reference integrates its hot
    // texels by their own nodes, so it converges like a smooth sky; the ASG method is measured
    // against the ground truth under the fitted SG light (its own error, apart from the fit).
    let scene = Scene::default_scene(144, 48);
    let env = render::environment(&scene).unwrap();
    let prepared = render::prepare(&scene).unwrap();
    let map = render::TruthLight::of_envmap(&env).unwrap();
    let (coarse, fine) = (
        render::render_reference(
            &scene,
            &map,
            &prepared,
            Grid {
                panels: 12,
                nodes: 8,
            },
            &|_, _| {},
        ),
        render::render_reference(
            &scene,
            &map,
            &prepared,
            Grid {
                panels: 24,
                nodes: 8,
            },
            &|_, _| {},
        ),
    );
    let conv = coarse.rel_l2(&fine).unwrap();
    let fit = fit_sgs(&env, scene.sg_lobes, &FitOptions::default()).unwrap();
    let sgs = cull(&fit.lobes);
    let sg_light = render::TruthLight::of_sgs(&sgs).unwrap();
    let truth_sg = render::render_reference(
        &scene,
        &sg_light,
        &prepared,
        Grid {
            panels: 16,
            nodes: 8,
        },
        &|_, _| {},
    );
    let full = render::render_cpu(&scene, &prepared, &sgs, WarpMethod::Full);
    let nocross = render::render_cpu(&scene, &prepared, &sgs, WarpMethod::NoCross);
    let (e_full, e_nc) = (
        full.rel_l2(&truth_sg).unwrap(),
        nocross.rel_l2(&truth_sg).unwrap(),
    );
    let e_map = full.rel_l2(&fine).unwrap();
    println!(
        "default sky: reference 96² vs 192²: {conv:.2e}; ASG full vs SG-light truth {e_full:.4}, \
         no-cross {e_nc:.4}; full vs true-map truth {e_map:.4}"
    );
    assert!(conv < 2e-3, "{conv}");
    assert!(
        e_full < BOUND_FULL && e_nc > 2.5 * e_full,
        "{e_full} {e_nc}"
    );
    assert!(e_map < BOUND_MAP, "{e_map}");

    // The default method, cubature, on object pixels (whole and per object), against the same
    // SG-light truth: far below the paper's error on every object.
    let cub = render::render_cpu_with(
        &scene,
        &prepared,
        &Shading::new(ShadingMethod::Cubature, &sgs, &scene.lights),
    )
    .unwrap();
    assert!(cub.is_valid());
    let objects = render::object_map(&scene);
    let on = |img: &Image, j: Option<usize>| {
        img.rel_l2_where(&truth_sg, |k| match j {
            Some(j) => objects[k] == Some(j),
            None => objects[k].is_some(),
        })
        .unwrap()
    };
    let (c_all, p_all) = (on(&cub, None), on(&full, None));
    println!("object pixels vs SG-light truth: cubature {c_all:.4}, paper {p_all:.4}");
    assert!((0.0005..BOUND_CUBATURE).contains(&c_all), "{c_all}");
    for j in 0..scene.objects.len() {
        let (c, p) = (on(&cub, Some(j)), on(&full, Some(j)));
        println!("object {j}: cubature {c:.4}, paper {p:.4}");
        assert!(
            c < BOUND_CUBATURE_OBJECT && p > 4.0 * c,
            "object {j}: {c} {p}"
        );
    }
}

/// Measured on the 144×48 default scene (printed by the test: 0.131 and 0.154) + ~20 %. At
/// 72×24 the same errors are 0.33 and 0.36 (fewer pixels, highlights weigh more): image errors
/// depend on resolution, so the bounds are for this one.
const BOUND_FULL: f64 = 0.16;
const BOUND_MAP: f64 = 0.19;
/// Cubature on the 144×48 default scene, object pixels, against the SG-light truth: measured
/// (printed by the test) 0.0011 on all object pixels and on each sphere (paper: 0.131; per
/// sphere 0.151, 0.0052, 0.289), bounds +35 %; from below 0.0005 (the truth's own quadrature
/// moves it by 3.5e-4 between 96² and 192² nodes).
const BOUND_CUBATURE: f64 = 0.0015;
const BOUND_CUBATURE_OBJECT: f64 = 0.0015;

/// The per-light methods' diffuse per SG lobe (`render::point::diffuse_integral`, the diffuse of
/// `cubature` on the CPU and the GPU) against adaptive sphere quadrature of
/// `exp(2ν(v·p − 1)) (n·v)⁺`, and beside it the paper's route (the SG against the cosine SG
/// `(1.0665, 1.17)`): error as a fraction of the lobe's head-on value (`p = n`), over ν from 0.05
/// to 1000 and angles 0–180°.
#[test]
fn diffuse_integral_against_quadrature() {
    use asg::math::brdf::COSINE_SG;
    use asg::math::inner::inner_sg_sg;
    use asg::math::Sg;
    use asg::reference::sphere::Tolerance;
    let n = Vec3::new(0.0, 0.0, 1.0f64);
    let tol = Tolerance {
        rel: 1e-9,
        abs: 0.0,
    };
    let truth = |p: Vec3<f64>, nu: f64| {
        asg::reference::sg_clamped_cosine(&Sg::new(p, nu, 1.0).unwrap(), n, tol).value
    };
    let cosine = Sg::new(n, COSINE_SG.0, COSINE_SG.1).unwrap();
    let (mut worst_int, mut worst_cos) = (0.0f64, 0.0f64);
    for nu in [
        0.05, 0.1, 0.3, 0.5, 0.7, 0.75, 0.8, 1.0, 1.5, 3.0, 10.0, 100.0, 1000.0,
    ] {
        let head_on = truth(n, nu);
        let (mut row_int, mut row_cos) = (0.0f64, 0.0f64);
        for deg in (0..=180).step_by(10) {
            let g = (deg as f64).to_radians();
            let p = Vec3::new(g.sin(), 0.0, g.cos());
            let t = truth(p, nu);
            let int = asg::render::point::diffuse_integral(g.cos(), nu);
            let cos = inner_sg_sg(&Sg::new(p, nu, 1.0).unwrap(), &cosine).unwrap();
            assert!(int.is_finite() && int >= 0.0, "{nu} {deg}: {int}");
            row_int = row_int.max((int - t).abs() / head_on);
            row_cos = row_cos.max((cos - t).abs() / head_on);
        }
        println!("nu {nu:>7}: integral {row_int:.2e}, cosine SG {row_cos:.4} (of head-on)");
        worst_int = worst_int.max(row_int);
        worst_cos = worst_cos.max(row_cos);
    }
    println!("worst: integral {worst_int:.2e}, cosine SG {worst_cos:.4}");
    // Measured: 1.39e-5 of head-on at its worst (ν = 0.05; ≤ 2e-6 for ν ≥ 1), the cosine SG
    // 0.169 (ν = 1000). (Hill's fitted SG irradiance, measured the same way: 2.3e-2.)
    assert!((5e-6..3e-5).contains(&worst_int), "{worst_int}");
    assert!(worst_cos > 5.0 * worst_int, "{worst_cos} {worst_int}");
}

/// Per-pixel culling (`render::method::Shading::shade`, `pixel_cull`) keeps its guarantee: each pixel
/// (summed over channels) within `s · fraction` of the unculled render, `s` the lobe count, at a
/// fraction of 1e-3 and at an aggressive 0.05, and at 0.05 it does skip lobes (the images differ).
#[test]
fn pixel_culling_keeps_its_bound() {
    let scene = Scene::default_scene(72, 24);
    let env = render::environment(&scene).unwrap();
    let prepared = render::prepare(&scene).unwrap();
    let fit = fit_sgs(&env, scene.sg_lobes, &FitOptions::default()).unwrap();
    let sgs = asg::render::method::order_for_culling(&cull(&fit.lobes));
    let shading = Shading::new(ShadingMethod::Cubature, &sgs, &scene.lights);
    let full = render::render_cpu_with(&scene, &prepared, &shading).unwrap();
    let objects = render::object_map(&scene);
    for fraction in [1e-3, 0.05] {
        let culled =
            render::render_cpu_with(&scene, &prepared, &shading.with_pixel_cull(fraction)).unwrap();
        let (mut worst, mut changed) = (0.0f64, 0usize);
        for (k, (a, b)) in culled.pixels.iter().zip(&full.pixels).enumerate() {
            if objects[k].is_none() {
                continue;
            }
            let sa: f64 = a.iter().map(|&v| v as f64).sum();
            let sb: f64 = b.iter().map(|&v| v as f64).sum();
            // Culling only drops non-negative terms.
            assert!(sa <= sb * (1.0 + 1e-6), "pixel {k}: {sa} > {sb}");
            let rel = (sb - sa) / sb;
            assert!(rel <= sgs.len() as f64 * fraction, "pixel {k}: {rel}");
            worst = worst.max(rel);
            changed += usize::from(rel > 0.0);
        }
        let e = culled
            .rel_l2_where(&full, |k| objects[k].is_some())
            .unwrap();
        println!(
            "fraction {fraction}: {changed} object pixels changed, worst {worst:.2e}, rel L2 {e:.2e}"
        );
        // At 1e-3 the bound (the NDF's peak value over the lobe's upper-hemisphere mass) culls
        // little on this scene's sharp Ashikhmin–Shirley lobes (9 object pixels change); at 0.05
        // it must cull.
        assert!(
            fraction < 0.01 || changed > 0,
            "fraction {fraction}: nothing culled"
        );
    }
}

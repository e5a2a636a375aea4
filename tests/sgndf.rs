//! The paper's Fig. 1 experiment on our machinery (`asg::render::sgndf`): N isotropic SGs fitted
//! to the Ashikhmin–Shirley NDF, the off-axis lobe path of the CPU shading, and the image-level
//! ordering of 1 ASG against N SGs.
#![cfg(feature = "render")]

use asg::math::ndf::NdfModel;
use asg::math::warp::WarpMethod;
use asg::math::{Asg, Frame, Vec3};
use asg::render::features::{cull, Features};
use asg::render::scene::{Light, Material, Ndf, Object, Scene, Sphere};
use asg::render::sgfit::{fit_sgs, FitOptions, RgbSg};
use asg::render::sgndf::{fig1_scene, fit_sg_ndf, NdfQuadrature, SgNdfOptions, FIG1_COUNTS};
use asg::render::shade::{local_frame, ndf_model, shade_asg, Grid, Prepared};
use asg::render::trace::{intersect, CameraBasis};
use asg::render::{self, TruthLight};

const AS_FIG1: NdfModel<f64> = NdfModel::AshikhminShirley {
    nu: 88.9,
    nv: 900.0,
};

/// Fit errors of N = 1, 3, …, 15 SGs against the true AS (88.9, 900) NDF, measured on the fit's
/// 192² quadrature (and on an independent 384² one, within 1.5 %):
/// 0.520, 0.190, 6.27e-2, 1.93e-2, 5.70e-3, 1.69e-3, 5.90e-4, 3.64e-4; the model's own single
/// ASG: 5.02e-3 (about 9 SGs' worth).
const MEASURED_FIT: [f64; 8] = [
    0.520, 0.190, 6.27e-2, 1.93e-2, 5.70e-3, 1.69e-3, 5.90e-4, 3.64e-4,
];

#[test]
fn sg_fit_error_decreases_with_lobe_count() {
    let opts = SgNdfOptions::default();
    let check = NdfQuadrature::new(
        &AS_FIG1,
        Grid {
            panels: 48,
            nodes: 8,
        },
    )
    .unwrap();
    let own = AS_FIG1.lobes(&local_frame()).unwrap();
    let asg_err = check.rel_l2(&own);
    println!("1 ASG: NDF rel L2 {asg_err:.3e}");
    // The quadrature against tests/ndf.rs' adaptive reference (5.0e-3).
    assert!((asg_err / 5.0e-3 - 1.0).abs() < 0.02, "{asg_err}");
    let mut last = f64::INFINITY;
    for (n, measured) in FIG1_COUNTS.into_iter().zip(MEASURED_FIT) {
        let fit = fit_sg_ndf(&AS_FIG1, n, &opts).unwrap();
        let independent = check.rel_l2(&fit.lobes);
        println!(
            "{n:>2} SGs: NDF rel L2 {:.3e} (independent quadrature {independent:.3e}), {} steps",
            fit.rel_l2, fit.iterations
        );
        assert_eq!(fit.lobes.len(), n);
        for g in &fit.lobes {
            assert_eq!(g.lambda(), g.mu(), "isotropic");
            assert!(g.lambda() > 0.0 && g.log_c().is_finite() && g.frame().z().z > 0.0);
        }
        assert!((independent / fit.rel_l2 - 1.0).abs() < 0.02);
        assert!(fit.rel_l2 < last, "{n}: {} after {last}", fit.rel_l2);
        // Within +20 % of the measured error, and not far below it (a changed fit is caught).
        assert!(
            fit.rel_l2 < 1.2 * measured && fit.rel_l2 > 0.5 * measured,
            "{n}: {} vs measured {measured}",
            fit.rel_l2
        );
        last = fit.rel_l2;
    }
    // 15 SGs within the measured error + 20 %, and better than 1 ASG's NDF.
    assert!(last < 1.2 * MEASURED_FIT[7] && last < asg_err);
}

#[test]
fn fit_rejects_bad_inputs() {
    assert!(fit_sg_ndf(&AS_FIG1, 0, &SgNdfOptions::default()).is_err());
    let bad = NdfModel::AshikhminShirley { nu: -1.0, nv: 10.0 };
    assert!(fit_sg_ndf(&bad, 3, &SgNdfOptions::default()).is_err());
    let m = &Scene::default_scene(8, 8).materials[0];
    assert!(Prepared::with_lobes(m, &[]).is_err());
    let below = Frame::from_axis(Vec3::new(0.0, 0.6, -0.8)).unwrap();
    assert!(Prepared::with_lobes(m, &[Asg::new(below, 10.0, 10.0, 1.0).unwrap()]).is_err());
    let zero = Asg::new(local_frame(), 10.0, 10.0, 0.0).unwrap();
    assert!(Prepared::with_lobes(m, &[zero]).is_err());
}

fn test_sgs() -> Vec<RgbSg> {
    let d = |x: f64, y: f64, z: f64| Vec3::new(x, y, z).normalize();
    vec![
        RgbSg::new(d(0.0, 0.0, 1.0), 1.5, [0.4, 0.55, 0.9]).unwrap(),
        RgbSg::new(d(0.0, 0.0, -1.0), 1.0, [0.25, 0.2, 0.15]).unwrap(),
        RgbSg::new(d(1.0, 0.3, 0.1), 8.0, [1.2, 0.8, 0.4]).unwrap(),
        RgbSg::new(d(-0.3, -0.6, 0.75), 150.0, [20.0, 16.0, 0.0]).unwrap(),
        RgbSg::new(d(0.4, -0.5, 0.77), 2000.0, [400.0, 380.0, 300.0]).unwrap(),
    ]
}

/// Every pixel of `scene` shaded by `shade_asg` with materials `a` and `b`: the largest
/// difference relative to the pixel's value (floored at 1e-3 of the brightest pixel).
fn max_pixel_difference(scene: &Scene, a: &[Prepared], b: &[Prepared], sgs: &[RgbSg]) -> f64 {
    let cam = CameraBasis::new(&scene.camera);
    let (w, h) = (scene.camera.width, scene.camera.height);
    let mut pairs = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let dir = cam.ray(x as f64 + 0.5, y as f64 + 0.5);
            if let Some(hit) = intersect(scene, cam.eye, dir) {
                for warp in WarpMethod::ALL {
                    let pa =
                        shade_asg(&hit.frame, -dir, &a[hit.material], sgs, &scene.lights, warp);
                    let pb =
                        shade_asg(&hit.frame, -dir, &b[hit.material], sgs, &scene.lights, warp);
                    pairs.push((pa, pb));
                }
            }
        }
    }
    let peak = pairs
        .iter()
        .flat_map(|p| p.0)
        .fold(0.0f64, f64::max)
        .max(1e-300);
    pairs
        .iter()
        .flat_map(|(pa, pb)| (0..3).map(move |k| (pa[k] - pb[k]).abs() / pa[k].max(1e-3 * peak)))
        .fold(0.0, f64::max)
}

/// Beckmann (shadowing), GGX (3 lobes) and Ashikhmin–Shirley materials with a directional light.
fn mixed_scene() -> Scene {
    let mut scene = Scene::default_scene(36, 12);
    let mat = |ndf, shadowing| Material {
        diffuse: [0.1, 0.08, 0.06],
        specular: [0.9, 0.85, 0.8],
        ndf,
        fresnel: Some([0.9, 0.7, 0.5]),
        shadowing,
    };
    scene.materials = vec![
        mat(Ndf::Beckmann { ax: 0.08, ay: 0.25 }, true),
        mat(Ndf::Ggx { ax: 0.15, ay: 0.05 }, true),
        mat(
            Ndf::AshikhminShirley {
                nu: 88.9,
                nv: 900.0,
            },
            false,
        ),
        mat(Ndf::Ggx { ax: 0.2, ay: 0.2 }, false),
    ];
    scene.objects.push(Object {
        sphere: Some(Sphere {
            center: [0.0, -1.6, -0.6],
            radius: 0.4,
        }),
        plane: None,
        material: 3,
        tangent_axis: Some([1.0, 0.0, 0.2]),
    });
    scene.lights = vec![Light {
        direction: [0.5, -0.4, 0.8],
        radiance: [3.0, 2.8, 2.5],
    }];
    scene.validate().unwrap();
    scene
}

#[test]
fn off_axis_path_equals_on_axis_path_for_on_axis_lobes() {
    let scene = mixed_scene();
    let sgs = test_sgs();
    let on = render::prepare(&scene).unwrap();
    // The same lobes as an explicit list, each with its own (identity) frame: the off-axis path.
    let off: Vec<Prepared> = scene
        .materials
        .iter()
        .map(|m| {
            let lobes = ndf_model(&m.ndf).lobes(&local_frame()).unwrap();
            Prepared::with_lobes(m, &lobes).unwrap()
        })
        .collect();
    assert!(off.iter().all(Prepared::has_off_axis_lobes));
    assert!(!on.iter().any(Prepared::has_off_axis_lobes));
    let d = max_pixel_difference(&scene, &on, &off, &sgs);
    println!("on-axis lobes through the off-axis path: max relative pixel difference {d:e}");
    assert!(d <= 1e-12, "{d}");
    // Bitwise on the Fig. 1 scene (measured: identical images).
    let fig = fig1_scene(24);
    let on1 = render::prepare(&fig).unwrap();
    let own = ndf_model(&fig.materials[0].ndf)
        .lobes(&local_frame())
        .unwrap();
    let off1 = vec![Prepared::with_lobes(&fig.materials[0], &own).unwrap()];
    assert_eq!(
        render::render_cpu(&fig, &on1, &sgs, WarpMethod::Full),
        render::render_cpu(&fig, &off1, &sgs, WarpMethod::Full)
    );

    // An isotropic lobe on the axis with any tangent gives the same shading as the on-axis lobe.
    let iso = Material {
        ndf: Ndf::Ggx { ax: 0.2, ay: 0.2 },
        ..scene.materials[3].clone()
    };
    let mut one = scene.clone();
    one.materials = vec![iso.clone()];
    for o in &mut one.objects {
        o.material = 0;
    }
    let on_iso = render::prepare(&one).unwrap();
    let twist = 0.7f64;
    let frame = Frame::new(
        Vec3::new(twist.cos(), twist.sin(), 0.0),
        Vec3::new(-twist.sin(), twist.cos(), 0.0),
        Vec3::new(0.0, 0.0, 1.0),
    )
    .unwrap();
    let lobes: Vec<Asg<f64>> = on_iso[0]
        .lobes
        .iter()
        .map(|&(l, m, c)| Asg::with_log_amplitude(frame, l, m, c).unwrap())
        .collect();
    let off_iso = vec![Prepared::with_lobes(&iso, &lobes).unwrap()];
    let d = max_pixel_difference(&one, &on_iso, &off_iso, &sgs);
    println!("isotropic lobes with a twisted tangent: max relative pixel difference {d:e}");
    assert!(d <= 1e-12, "{d}");
}

#[cfg(feature = "gpu")]
#[test]
fn gpu_kernel_rejects_off_axis_lobes() {
    let scene = fig1_scene(8);
    let sgs = test_sgs();
    let fit = fit_sg_ndf(&AS_FIG1, 3, &SgNdfOptions::default()).unwrap();
    let prepared = vec![Prepared::with_lobes(&scene.materials[0], &fit.lobes).unwrap()];
    let features = Features::of_scene(&scene, &prepared, &sgs, WarpMethod::Full);
    let e = asg::render::raytrace::check_inputs(&scene, &prepared, &sgs, &features).unwrap_err();
    assert!(
        matches!(e, asg::Error::InvalidInput { .. }) && e.to_string().contains("off-axis"),
        "{e}"
    );
    // The same material with its own lobe passes.
    let own = render::prepare(&scene).unwrap();
    let features = Features::of_scene(&scene, &own, &sgs, WarpMethod::Full);
    asg::render::raytrace::check_inputs(&scene, &own, &sgs, &features).unwrap();
}

/// Measured on the 48 × 48 Fig. 1 scene (reference 96² nodes per pixel under the sky's SG
/// light): 1 ASG 0.205, 1 SG 0.447, 15 SGs 3.0e-2.
#[test]
fn fig1_ordering_on_a_small_render() {
    let scene = fig1_scene(48);
    let env = render::environment(&scene).unwrap();
    let fit = fit_sgs(&env, scene.sg_lobes, &FitOptions::default()).unwrap();
    let sgs = cull(&fit.lobes);
    let light = TruthLight::of_sgs(&sgs).unwrap();
    let asg_mat = render::prepare(&scene).unwrap();
    let reference = render::render_reference(
        &scene,
        &light,
        &asg_mat,
        Grid {
            panels: 12,
            nodes: 8,
        },
        &|_, _| {},
    );
    let err = |p: &[Prepared]| {
        render::render_cpu(&scene, p, &sgs, WarpMethod::Full)
            .rel_l2(&reference)
            .unwrap()
    };
    let sg = |n: usize| {
        let f = fit_sg_ndf(&AS_FIG1, n, &SgNdfOptions::default()).unwrap();
        vec![Prepared::with_lobes(&scene.materials[0], &f.lobes).unwrap()]
    };
    let (e_asg, e_sg1, e_sg15) = (err(&asg_mat), err(&sg(1)), err(&sg(15)));
    println!("Fig. 1 at 48x48: 1 ASG {e_asg:.4}, 1 SG {e_sg1:.4}, 15 SGs {e_sg15:.4}");
    // The paper's ordering at one lobe: the ASG holds the anisotropy, one SG cannot.
    assert!(e_asg < 0.6 * e_sg1, "{e_asg} vs {e_sg1}");
    // Where we differ from the paper (0.10 % vs 0.11 %): 15 SGs beat 1 ASG here, since the
    // error of the anisotropic lobe's warp at oblique views dominates the ASG's image error.
    assert!(e_sg15 < e_asg, "{e_sg15} vs {e_asg}");
    // Bounds: measured + 20 %.
    assert!(e_asg < 1.2 * MEASURED_IMAGE.0, "{e_asg}");
    assert!(e_sg1 < 1.2 * MEASURED_IMAGE.1, "{e_sg1}");
    assert!(e_sg15 < 1.2 * MEASURED_IMAGE.2, "{e_sg15}");
}

/// (1 ASG, 1 SG, 15 SGs) image errors measured by [`fig1_ordering_on_a_small_render`].
const MEASURED_IMAGE: (f64, f64, f64) = (0.205, 0.447, 3.0e-2);

#[test]
fn fig1_scene_is_one_anisotropic_sphere() {
    let s = fig1_scene(16);
    s.validate().unwrap();
    assert_eq!((s.materials.len(), s.objects.len()), (1, 1));
    assert_eq!(
        ndf_model(&s.materials[0].ndf),
        NdfModel::AshikhminShirley {
            nu: 88.9,
            nv: 900.0
        }
    );
    let cam = CameraBasis::new(&s.camera);
    assert!(intersect(&s, cam.eye, cam.ray(8.0, 8.0)).is_some());
}

/// `asg bench --fig1` as a program: it runs and writes its table (no timing asserted).
#[cfg(feature = "cli")]
#[test]
fn bench_fig1_writes_its_table() {
    let out = std::env::temp_dir().join(format!("asg-fig1-{}", std::process::id()));
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_asg"))
        .args([
            "bench",
            "--fig1",
            "--fig1-size",
            "20",
            "--runs",
            "1",
            "--no-gpu",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("| 15 SGs | cpu-f64 |"), "{stdout}");
    let csv = std::fs::read_to_string(out.join("fig1.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 1 + FIG1_COUNTS.len(), "{csv}");
    assert!(rows[0].starts_with("1 ASG,asg,1,cpu-f64,"), "{csv}");
    for r in &rows {
        let image: f64 = r.split(',').nth(5).unwrap().parse().unwrap();
        assert!(image.is_finite() && image > 0.0, "{r}");
    }
    std::fs::remove_dir_all(&out).ok();
}

//! The GLSL twins of the per-light methods against their Rust twins, on lavapipe (or
//! `ASG_DEVICE`), and both against the reference: `cubature_specular` (glsl/shading.glsl, run by
//! glsl/shade_point.comp) against `render::cubature::specular` on a sample of the shading grid;
//! `fast_light_terms` (glsl/fast.glsl, through the per-point op `ShadePoints`) against
//! `render::fast::light_terms` on the whole grid and on the whole-domain sample.

mod common_gpu;

use std::f64::consts::PI;

use asg::gpu::{shaders, Buffer, KernelSpec};
use asg::render::cubature::{specular, Rule};
use asg::render::material::local_frame;
use asg::render::method::{Shading, ShadingMethod};
use asg::render::point::Point;
use asg::render::point_gpu::{ShadePoints, ShadeQuery};
use asg::render::sgfit::RgbSg;
use asg::render::shade::Prepared;
use asg::render::{domain, grid};
use common_gpu::{host_submit, with_context};

/// glsl/shade_point.comp: bindings 0 = cases (3 × vec4), 1 = (a, b) per case.
const SHADE_POINT_KERNEL: KernelSpec =
    KernelSpec::new("shade_point", shaders::SHADE_POINT, &[48, 8]);

#[test]
fn cubature_matches_rust_twin() {
    with_context(|ctx| {
        let cases: Vec<_> = grid::cases().into_iter().step_by(7).collect();
        let n = cases.len();
        let mut packed: Vec<[f32; 12]> = Vec::with_capacity(n);
        for c in &cases {
            let (o, p) = c.geometry();
            // GLSL model ids: 0 Ashikhmin-Shirley, 1 Beckmann, 2 GGX (shading_layout.glsl).
            let (id, a, b) = match c.ndf() {
                asg::render::scene::Ndf::AshikhminShirley { nu, nv } => (0.0, nu, nv),
                asg::render::scene::Ndf::Beckmann { ax, ay } => (1.0, ax, ay),
                asg::render::scene::Ndf::Ggx { ax, ay } => (2.0, ax, ay),
            };
            let nu = 0.5 * c.sharpness;
            packed.push(
                [id, a, b, 1.0, o.x, o.y, o.z, nu, p.x, p.y, p.z, 0.0].map(|v: f64| v as f32),
            );
        }
        let kernel = ctx
            .kernel(SHADE_POINT_KERNEL, &[ctx.workgroup_size()])
            .unwrap();
        let mut input = Buffer::<[f32; 12]>::upload(&ctx, n, "test.cases").unwrap();
        let output = Buffer::<[f32; 2]>::readback(&ctx, n, "test.values").unwrap();
        input.write(0, &packed).unwrap();
        let bindings = ctx.bind(kernel, &[input.range(), output.range()]).unwrap();
        host_submit(ctx, true, |cmd| unsafe {
            // SAFETY: recording; buffers and bindings outlive the wait in host_submit.
            bindings.record(cmd, 0, n as u32).unwrap();
        });
        let got = output.read(0, n).unwrap();
        let (mut twin, mut gpu_ref, mut cpu_ref) = (Vec::new(), Vec::new(), Vec::new());
        for (k, c) in cases.iter().enumerate() {
            let mat = Prepared::new(&c.material(0.04, 0.0)).unwrap();
            let (o, p) = c.geometry();
            let (a, b) = specular(
                &Point { mat: &mat, o },
                p,
                0.5 * c.sharpness,
                &Rule::default(),
            );
            let truth = grid::terms(c, ShadingMethod::Reference).unwrap();
            let (ga, gb) = (f64::from(got[k][0]), f64::from(got[k][1]));
            assert!(ga.is_finite() && gb.is_finite(), "{c:?}: {ga} {gb}");
            twin.push((ga / a - 1.0).abs().max((gb / b - 1.0).abs()));
            gpu_ref.push((ga / truth.a - 1.0).abs());
            cpu_ref.push((a / truth.a - 1.0).abs());
        }
        let worst = (0..twin.len()).max_by(|&i, &j| twin[i].total_cmp(&twin[j]));
        if let Some(k) = worst {
            eprintln!("worst against the twin: {:.2e} at {:?}", twin[k], cases[k]);
        }
        let stats = |v: &[f64]| grid::Stats::of(v);
        let (t, g, c) = (stats(&twin), stats(&gpu_ref), stats(&cpu_ref));
        eprintln!("gpu vs rust twin: {t:?}\ngpu vs reference: {g:?}\ncpu vs reference: {c:?}");
        assert!(t.median < MEDIAN && t.max < MAX && t.max > 1e-6, "{t:?}");
        assert!(g.p90 < 2.0 * c.p90 + 1e-3, "{g:?} vs {c:?}");
    });
}

/// Bounds of the device against the f64 twin (relative; measured on lavapipe on every 5th case:
/// median 5.8e-7, p90 1.7e-5, max 4.4e-4), with a margin.
const MEDIAN: f64 = 5e-6;
const MAX: f64 = 2e-3;

/// One single-light point: the material, the local view and the unit light.
struct LightPoint {
    mat: Prepared,
    o: asg::Vec3<f64>,
    sg: RgbSg,
}

/// The red channel of `method` on the GPU (`ShadePoints`, the render path's `asg_shade_asg`) at
/// each point, in the local frame.
fn on_gpu(ctx: &asg::gpu::Context, method: ShadingMethod, points: &[LightPoint]) -> Vec<f64> {
    let frame = local_frame();
    let queries: Vec<ShadeQuery<'_>> = points
        .iter()
        .map(|q| ShadeQuery {
            frame,
            o: q.o,
            material: &q.mat,
            sgs: std::slice::from_ref(&q.sg),
            lights: &[],
        })
        .collect();
    let op = ShadePoints::of(method).unwrap();
    let got = ctx.run(&op, &queries).unwrap();
    got.iter().map(|v| f64::from(v[0])).collect()
}

/// The red channel of `method`'s f64 twin (`Shading::shade`) at `q`, its light's `ν` scaled by
/// `nu_scale`.
fn twin(method: ShadingMethod, q: &LightPoint, nu_scale: f64) -> f64 {
    let sg = RgbSg {
        nu: nu_scale * q.sg.nu,
        ..q.sg
    };
    Shading::new(method, &[sg], &[])
        .shade(&local_frame(), q.o, &q.mat)
        .unwrap()[0]
}

/// The grid's every case with F0 0.04 and diffuse (a, b and the diffuse term), and F0 1 without
/// (a alone); then `domain` cases of the whole-domain sample (seed 5).
fn fast_points(domain: usize) -> (Vec<LightPoint>, usize) {
    let mut out = Vec::new();
    for c in grid::cases() {
        let (o, p) = c.geometry();
        for (f0, kd) in [(0.04, grid::DIFFUSE), (1.0, 0.0)] {
            out.push(LightPoint {
                mat: Prepared::new(&c.material(f0, kd)).unwrap(),
                o,
                sg: RgbSg::new(p, 0.5 * c.sharpness, [1.0; 3]).unwrap(),
            });
        }
    }
    let on_grid = out.len();
    for c in domain::sample(domain, 5) {
        out.push(LightPoint {
            mat: Prepared::new(&c.material).unwrap(),
            o: c.o,
            sg: RgbSg::new(c.p, c.nu, [1.0; 3]).unwrap(),
        });
    }
    (out, on_grid)
}

/// `fast` on the GPU (`asg_fast_light_terms` of glsl/fast.glsl through `asg_shade_asg`, the
/// render path's function, by `ShadePoints`) against its f64 Rust twin (`Shading::shade` with
/// `render::fast::light_terms`) on the whole grid (two variants per case) and 2000 cases of the
/// whole-domain sample, relative to the twin's radiance; and on every 29th grid case both
/// against the reference.
///
/// From below: the bounds are the measured numbers with a margin and the measured numbers stay
/// above a floor, and the twin on SGs 1 % sharper is off by more than the bounds on most points.
#[test]
fn fast_matches_rust_twin_on_the_grid_and_the_domain() {
    with_context(|ctx| {
        let (points, on_grid) = fast_points(2000);
        let got = on_gpu(ctx, ShadingMethod::Fast, &points);
        let twin = |q: &LightPoint, nu_scale: f64| twin(ShadingMethod::Fast, q, nu_scale);
        // Relative errors where the twin's value is a normal f32 (smaller ones flush).
        let (mut grid_err, mut domain_err, mut wrong) = (Vec::new(), Vec::new(), Vec::new());
        let mut zeros = 0;
        for (k, q) in points.iter().enumerate() {
            let (g, c) = (got[k], twin(q, 1.0));
            assert!(g.is_finite() && g >= 0.0, "point {k}: {g}");
            if c < 1e-30 {
                zeros += 1;
                assert!(g < 1e-20, "point {k}: gpu {g}, twin {c}");
                continue;
            }
            let e = (g / c - 1.0).abs();
            if k < on_grid {
                grid_err.push(e);
            } else {
                domain_err.push(e);
            }
            if k % 5 == 0 {
                wrong.push((g / twin(q, 1.01) - 1.0).abs());
            }
        }
        let (sg, sd, sw) = (
            grid::Stats::of(&grid_err),
            grid::Stats::of(&domain_err),
            grid::Stats::of(&wrong),
        );
        eprintln!(
            "fast gpu vs rust twin: grid {sg:?}\ndomain {sd:?} ({zeros} zero)\n\
             against a twin on 1 % sharper lights {sw:?}"
        );
        for (name, s, [median, p90, max]) in [("grid", sg, FAST_GRID), ("domain", sd, FAST_DOMAIN)]
        {
            assert!(
                s.median < median && s.p90 < p90 && s.max < max,
                "{name}: {s:?} vs {median} {p90} {max}"
            );
            assert!(
                s.median > median / 100.0 && s.max > max / 100.0,
                "{name}: {s:?} far below the bounds"
            );
        }
        assert!(
            sw.median > FAST_GRID[1],
            "a wrong twin went unnoticed: {sw:?}"
        );
        // Against the reference, on every 29th grid case: the GPU's errors are the twin's.
        let (mut gpu_ref, mut cpu_ref) = (Vec::new(), Vec::new());
        for (k, c) in grid::cases().into_iter().enumerate().step_by(29) {
            let truth = grid::terms(&c, ShadingMethod::Reference).unwrap();
            let q = &points[2 * k];
            let value = 0.04 * truth.a + 0.96 * truth.b + grid::DIFFUSE / PI * truth.diffuse;
            gpu_ref.push((got[2 * k] / value - 1.0).abs());
            cpu_ref.push((twin(q, 1.0) / value - 1.0).abs());
        }
        let (g, c) = (grid::Stats::of(&gpu_ref), grid::Stats::of(&cpu_ref));
        eprintln!("fast vs reference: gpu {g:?}\ncpu {c:?}");
        assert!(
            (g.median - c.median).abs() < 1e-3 && (g.p90 - c.p90).abs() < 1e-3,
            "{g:?} vs {c:?}"
        );
    });
}

/// Bounds of `fast` on the device against its f64 twin (relative; median, p90, max), measured on
/// lavapipe with a margin: the grid (2880 points) median 2.7e-7, p90 2.2e-6, max 9.2e-5; the
/// domain sample (1952 points with a twin value above 1e-30) median 6.3e-7, p90 1.3e-5, max
/// 7.0e-4.
const FAST_GRID: [f64; 3] = [2e-6, 2e-5, 5e-4];
const FAST_DOMAIN: [f64; 3] = [4e-6, 1e-4, 3e-3];

/// `cubature` on the GPU (through `ShadePoints`, the render path's `asg_shade_asg`) against its
/// f64 Rust twin where the guide starts above the horizon (`asg_cubature_horizon_start` and
/// `cubature::horizon_start`): the whole-domain sample's lights whose axis is at or below the
/// horizon (seed 11), relative to the twin's radiance where it is above 1e-12 (below, the f32
/// rule's rounding is the value). From below: a twin on a light 1 % sharper must differ by more.
#[test]
fn cubature_matches_rust_twin_for_lights_at_and_below_the_horizon() {
    with_context(|ctx| {
        let cases: Vec<_> = domain::sample(320, 11)
            .into_iter()
            .filter(|c| c.p.z <= 0.0)
            .collect();
        let points: Vec<LightPoint> = cases
            .iter()
            .map(|c| LightPoint {
                mat: Prepared::new(&c.material).unwrap(),
                o: c.o,
                sg: RgbSg::new(c.p, c.nu, [1.0; 3]).unwrap(),
            })
            .collect();
        let got = on_gpu(ctx, ShadingMethod::Cubature, &points);
        let twin = |q: &LightPoint, nu_scale: f64| twin(ShadingMethod::Cubature, q, nu_scale);
        let (mut err, mut wrong) = (Vec::new(), Vec::new());
        for (k, q) in points.iter().enumerate() {
            let (g, c) = (got[k], twin(q, 1.0));
            assert!(g.is_finite() && g >= 0.0, "point {k}: {g}");
            if c < 1e-12 {
                continue;
            }
            err.push((g / c - 1.0).abs());
            wrong.push((g / twin(q, 1.01) - 1.0).abs());
        }
        let (s, sw) = (grid::Stats::of(&err), grid::Stats::of(&wrong));
        eprintln!("cubature below the horizon, gpu vs rust twin: {s:?}\n1 % sharper: {sw:?}");
        assert!(s.count >= 30, "{s:?}");
        let [median, p90] = CUBATURE_HORIZON;
        assert!(s.median < median && s.p90 < p90, "{s:?}");
        assert!(s.median > median / 100.0, "{s:?} far below the bounds");
        let apart = err.iter().filter(|&&e| e > 1e-2).count();
        assert!(apart <= 1, "{apart} points more than 1 % from the twin");
        assert!(sw.median > p90, "a wrong twin went unnoticed: {sw:?}");
    });
}

/// Bounds of the cubature twin where the light's axis is at or below the horizon (median, p90
/// relative): measured on lavapipe on 59 points median 3.1e-6, p90 3.8e-4. One point is 26×
/// apart (the f32 and f64 guides end at different peaks of a two-peaked integrand); the test
/// allows that one and no second.
const CUBATURE_HORIZON: [f64; 2] = [2e-5, 1e-3];

/// `fast` on the GPU against its f64 twin for lights at and near the antipode of the normal
/// (the ground's bounce light in the engine example's frame): the product's peak is then where
/// `o·h ≈ 0`, where `i(x)` is singular and the light's slope-space precision is of rank one.
/// The blur works with precisions only (`asg_fast_blur`, no `H⁻¹`) and the horizon share in logs
/// (`asg_fast_ln_normal_cdf_ratio`): a GLSL twin that inverted `H` returned 0 there (its
/// determinant rounds to ≤ 0 in f32) while the f64 twin's value is finite. Every NDF, views from
/// 5° to 85°, `ν` 0.3 to 30; relative to the twin's value.
#[test]
fn fast_matches_rust_twin_for_lights_at_the_antipode() {
    use asg::render::scene::{Material, Ndf};
    use asg::Vec3;
    with_context(|ctx| {
        let mut points = Vec::new();
        for ndf in [
            Ndf::Beckmann { ax: 0.35, ay: 0.35 },
            Ndf::Ggx { ax: 0.12, ay: 0.4 },
            Ndf::AshikhminShirley {
                nu: 100.0,
                nv: 800.0,
            },
            Ndf::Ggx { ax: 0.8, ay: 0.8 },
        ] {
            let mat = Prepared::new(&Material {
                diffuse: [0.0; 3],
                specular: [1.0; 3],
                ndf,
                fresnel: None,
                shadowing: true,
            })
            .unwrap();
            for deg in [5.0f64, 30.0, 60.0, 77.2, 85.0] {
                let (t, phi) = (deg.to_radians(), 0.3 + deg);
                let o = Vec3::new(t.sin() * phi.cos(), t.sin() * phi.sin(), t.cos());
                for tilt in [0.0, 1e-4, 1e-2] {
                    let p = Vec3::new(tilt, 0.5 * tilt, -1.0).normalize();
                    for nu in [0.3, 1.0, 5.0, 30.0] {
                        points.push(LightPoint {
                            mat: mat.clone(),
                            o,
                            sg: RgbSg::new(p, nu, [1.0; 3]).unwrap(),
                        });
                    }
                }
            }
        }
        let got = on_gpu(ctx, ShadingMethod::Fast, &points);
        let mut err = Vec::new();
        for (k, q) in points.iter().enumerate() {
            let twin = twin(ShadingMethod::Fast, q, 1.0);
            let g = got[k];
            if twin < 1e-30 {
                assert!(g < 1e-20, "point {k}: gpu {g}, twin {twin}");
                continue;
            }
            assert!(
                g > 0.0,
                "point {k} ({:?}, {:?}): gpu 0, twin {twin}",
                q.o,
                q.sg
            );
            err.push((g / twin - 1.0).abs());
        }
        let s = grid::Stats::of(&err);
        eprintln!(
            "fast at the antipode, gpu vs rust twin ({} points): {s:?}",
            err.len()
        );
        assert!(
            err.len() > points.len() / 2,
            "{} of {}",
            err.len(),
            points.len()
        );
        assert!(s.median < ANTIPODE[0] && s.max < ANTIPODE[1], "{s:?}");
        assert!(s.max > ANTIPODE[1] / 100.0, "{s:?}: far below the bound");
    });
}

/// Bound of the test above (median, max) with a margin: measured on lavapipe over 207 points
/// median 6.6e-7, max 2.0e-5.
const ANTIPODE: [f64; 2] = [5e-6, 2e-4];

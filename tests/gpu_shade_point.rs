//! The GLSL twin `cubature_specular` (glsl/shading.glsl, run by glsl/shade_point.comp) against
//! its Rust twin `render::cubature::specular` on a sample of the shading grid, on lavapipe (or
//! `ASG_DEVICE`), and both against the reference.

mod common_gpu;

use asg::gpu::{shaders, Buffer, KernelSpec};
use asg::render::cubature::{specular, Rule};
use asg::render::grid;
use asg::render::method::ShadingMethod;
use asg::render::point::Point;
use asg::render::shade::Prepared;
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

//! The GLSL twin `inner_asg_sg_laplace` (glsl/inner.glsl, selected by specialization constant 1
//! of glsl/inner_sg.comp) against its Rust twin in f32 and f64, on lavapipe (or `ASG_DEVICE`).
//! The kernel is built here from the public kernel API; the host call with a method argument is
//! the lead's to add (src/gpu/ops.rs).

mod common;
mod common_gpu;

use asg::gpu::{shaders, Buffer, GpuAsg, GpuSg, KernelSpec};
use asg::math::inner::inner_asg_sg_laplace;
use asg::{Asg, Sg};
use common::{log_uniform, random_frame, rng, unit_vec};
use common_gpu::{host_submit, with_context};
use rand::Rng;

/// The Laplace method's value of the specialization constant 1 of inner_sg.comp.
const LAPLACE: u32 = 1;

/// glsl/inner_sg.comp: bindings 0 = ASGs, 1 = SGs, 2 = `f32` values.
const INNER_SG_KERNEL: KernelSpec = KernelSpec::new(
    "inner_sg_laplace_test",
    shaders::INNER_SG,
    &[
        std::mem::size_of::<GpuAsg>() as u32,
        std::mem::size_of::<GpuSg>() as u32,
        4,
    ],
);

#[test]
fn inner_asg_sg_laplace_matches_rust_twin() {
    with_context(|ctx| {
        let r = &mut rng(810);
        let n = 4000;
        let mut asgs = Vec::with_capacity(n);
        let mut sgs = Vec::with_capacity(n);
        for k in 0..n {
            let g = Asg::new(
                random_frame(r),
                log_uniform(r, 0.1, 2e3),
                log_uniform(r, 0.1, 2e3),
                log_uniform(r, 1e-3, 1e3),
            )
            .unwrap();
            // Half the SG axes within 120° of the ASG axis, the rest anywhere (behind it too).
            let p = if k % 2 == 0 {
                let f = g.frame();
                let t: f64 = r.random_range(0.0..2.1);
                let w: f64 = r.random_range(0.0..std::f64::consts::TAU);
                (f.z() * t.cos() + (f.x() * w.cos() + f.y() * w.sin()) * t.sin()).normalize()
            } else {
                unit_vec(r)
            };
            let s = Sg::new(p, log_uniform(r, 0.1, 1e3), log_uniform(r, 1e-3, 1e3)).unwrap();
            asgs.push(g.cast::<f32>());
            sgs.push(s.cast::<f32>());
        }
        let kernel = ctx
            .kernel(INNER_SG_KERNEL, &[ctx.workgroup_size(), LAPLACE])
            .unwrap();
        let mut ba = Buffer::<GpuAsg>::upload(&ctx, n, "test.asg").unwrap();
        let mut bs = Buffer::<GpuSg>::upload(&ctx, n, "test.sg").unwrap();
        let out = Buffer::<f32>::readback(&ctx, n, "test.values").unwrap();
        ba.write(0, &asgs.iter().map(GpuAsg::from).collect::<Vec<_>>())
            .unwrap();
        bs.write(0, &sgs.iter().map(GpuSg::from).collect::<Vec<_>>())
            .unwrap();
        let bindings = ctx
            .bind(kernel, &[ba.range(), bs.range(), out.range()])
            .unwrap();
        host_submit(ctx, true, |cmd| unsafe {
            // SAFETY: recording; buffers and bindings outlive the wait in host_submit.
            bindings.record(cmd, 0, n as u32).unwrap();
        });
        let got = out.read(0, n).unwrap();
        let (mut worst, mut worst32, mut counted) = (0.0f64, 0.0f64, 0);
        for i in 0..n {
            let want = inner_asg_sg_laplace(&asgs[i].cast::<f64>(), &sgs[i].cast::<f64>()).unwrap();
            let cpu32 = inner_asg_sg_laplace(&asgs[i], &sgs[i]).unwrap();
            let g = f64::from(got[i]);
            assert!(g.is_finite(), "{i}: gpu {g}");
            if want < 1e-25 {
                assert!(g < 1e-20, "{i}: gpu {g} vs f64 {want:e}");
                continue;
            }
            counted += 1;
            let e = (g / want - 1.0).abs();
            let e32 = (f64::from(cpu32) / want - 1.0).abs();
            worst = worst.max(e);
            worst32 = worst32.max(e32);
        }
        eprintln!(
            "laplace inner: {counted}/{n} values; gpu vs f64 worst {worst:.2e}, f32 cpu {worst32:.2e}"
        );
        assert!(counted > n / 4, "too few non-zero values: {counted}");
        assert!(worst < BOUND && worst > 1e-4, "gpu vs f64 worst {worst}");
    });
}

/// Relative bound of the device against the f64 twin: measured 2.7e-3 on lavapipe (the f32 CPU
/// twin 1.7e-3), with a margin.
const BOUND: f64 = 5e-3;

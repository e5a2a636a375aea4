//! The default ASG·SG inner product on the device (`Context::inner_asg_sg`, the op
//! `InnerAsgSg` with its default method: the GLSL twin `inner_asg_sg_laplace` of glsl/inner.glsl,
//! specialization constant 1 of glsl/inner_sg.comp) against its Rust twin, the default
//! `inner_asg_sg`, in f32 and f64, on lavapipe (or `ASG_DEVICE`). The convolution route's parity
//! (`InnerSgMethod::Paper`) is `tests/gpu_ops.rs`.

mod common;
mod common_gpu;

use asg::gpu::ops::InnerAsgSg;
use asg::math::inner::{inner_asg_sg, InnerSgMethod};
use asg::{reference, Asg, Frame, Sg, Vec3};
use common::{log_uniform, random_frame, rng, unit_vec};
use common_gpu::{assert_clean, context};
use rand::Rng;

#[test]
fn inner_asg_sg_default_matches_rust_twin() {
    let Some(ctx) = context() else {
        return;
    };
    let log = ctx.device().validation_log();
    assert_eq!(InnerAsgSg::default().method, InnerSgMethod::Laplace);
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
    let got = ctx.inner_asg_sg(&asgs, &sgs).unwrap();
    let (mut worst, mut worst32, mut counted) = (0.0f64, 0.0f64, 0);
    for i in 0..n {
        let want = inner_asg_sg(&asgs[i].cast::<f64>(), &sgs[i].cast::<f64>()).unwrap();
        let cpu32 = inner_asg_sg(&asgs[i], &sgs[i]).unwrap();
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
    // The explicit method selects the same pipeline.
    let explicit = ctx
        .run(
            &InnerAsgSg {
                method: InnerSgMethod::Laplace,
            },
            (&asgs[..64], &sgs[..64]),
        )
        .unwrap();
    assert_eq!(explicit, got[..64]);
    assert_clean(&log);
}

/// Relative bound of the device against the f64 twin: measured 2.7e-3 on lavapipe (the f32 CPU
/// twin 1.7e-3), with a margin.
const BOUND: f64 = 5e-3;

/// Where the convolution route has no finite value (λ = μ = ν = 0) the default answers the
/// truth, `∫ max(v·z, 0) dv = π`, on the device as on the CPU.
#[test]
fn inner_asg_sg_default_answers_the_flat_pair() {
    let Some(ctx) = context() else {
        return;
    };
    let log = ctx.device().validation_log();
    let z = Vec3::new(0.0f32, 0.0, 1.0);
    let bare = Asg::new(Frame::from_unit_axis(z), 0.0f32, 0.0, 1.0).unwrap();
    let flat = Sg::new(z, 0.0f32, 1.0).unwrap();
    let truth = reference::inner_asg_sg(&bare.cast::<f64>(), &flat.cast::<f64>()).value;
    let cpu = inner_asg_sg(&bare.cast::<f64>(), &flat.cast::<f64>()).unwrap();
    let gpu = f64::from(ctx.inner_asg_sg(&[bare], &[flat]).unwrap()[0]);
    eprintln!("flat pair: truth {truth} cpu {cpu} gpu {gpu}");
    assert!((truth / std::f64::consts::PI - 1.0).abs() < 1e-6, "{truth}");
    assert!((cpu / truth - 1.0).abs() < 1e-6, "cpu {cpu}");
    assert!((gpu / truth - 1.0).abs() < 1e-5, "gpu {gpu}");
    assert_clean(&log);
}

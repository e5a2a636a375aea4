//! `Context::inner_asg_rgb_sgs` (`glsl/light_loop.comp`: the shading's light loop, many lobes
//! against lights bound whole): bitwise the element-wise device `inner_asg_sg` (the paper's
//! route, whose accuracy tests/gpu_ops.rs checks) summed per channel in light order on the host,
//! within the summed per-term bound of the f64 twin, and the typed errors (empty batches, a
//! channel sum beyond f32 as the CPU twin's). Same skip / require rules and
//! zero-validation-messages rule as tests/gpu_eval.rs (tests/common_gpu).
#![cfg(feature = "loader")]

mod common_gpu;

use asg::gpu::ops::InnerAsgSg;
use asg::gpu::Context;
use asg::math::inner::{inner_asg_rgb_sgs, inner_asg_sg_paper, InnerSgMethod};
use asg::{Asg, Error, Frame, Sg, Vec3};
use common_gpu::{assert_clean, context, inner_sg_bound, log_uniform, unit};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const EPS: f64 = f32::EPSILON as f64;

const PAPER: InnerAsgSg = InnerAsgSg {
    method: InnerSgMethod::Paper,
};

/// `nl` lights (the fitted kind, one axis and bandwidth per light, amplitudes per channel; the
/// last one with a different axis per channel) and `n` lobes (half with their axis near a
/// light's, where the products are not all 0).
fn batch(n: usize, nl: usize, seed: u64) -> (Vec<Asg<f32>>, Vec<[Sg<f32>; 3]>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let lights: Vec<[Sg<f32>; 3]> = (0..nl)
        .map(|k| {
            let axis = unit(&mut rng);
            let nu = log_uniform(&mut rng, 1.0, 1e3);
            [0, 1, 2].map(|_| {
                let p = if k + 1 == nl { unit(&mut rng) } else { axis };
                let log_c: f64 = rng.random_range(-3.0..3.0);
                Sg::with_log_amplitude(p, nu, log_c).unwrap().cast::<f32>()
            })
        })
        .collect();
    let lobes = (0..n)
        .map(|i| {
            let z = if i % 2 == 0 {
                unit(&mut rng)
            } else {
                let p = lights[rng.random_range(0..nl)][0].axis().cast::<f64>();
                (p + unit(&mut rng) * 0.2).normalize()
            };
            let t = unit(&mut rng);
            let x = (t - z * t.dot(z)).normalize();
            let frame = Frame::new(x, z.cross(x), z).unwrap();
            let (l, m) = (
                log_uniform(&mut rng, 1e-2, 1e4),
                log_uniform(&mut rng, 1e-2, 1e4),
            );
            let log_c: f64 = rng.random_range(-5.0..5.0);
            Asg::with_log_amplitude(frame, l, m, log_c)
                .unwrap()
                .cast::<f32>()
        })
        .collect();
    (lobes, lights)
}

fn check(ctx: &Context, lobes: &[Asg<f32>], lights: &[[Sg<f32>; 3]]) {
    let (n, nl) = (lobes.len(), lights.len());
    let got = ctx
        .inner_asg_rgb_sgs_timed(lobes, lights)
        .expect("light loop")
        .value;
    assert_eq!(got.len(), n);
    // The element-wise device inner products, light by light and channel by channel.
    let terms: Vec<[Vec<f32>; 3]> = lights
        .iter()
        .map(|light| {
            light.map(|s| {
                let sgs = vec![s; n];
                ctx.run(&PAPER, (lobes, &sgs[..])).expect("inner_asg_sg")
            })
        })
        .collect();
    let (mut nonzero, mut worst) = (0, 0.0f64);
    let lights64: Vec<[Sg<f64>; 3]> = lights.iter().map(|l| l.map(|s| s.cast())).collect();
    for (i, g) in lobes.iter().enumerate() {
        let g64 = g.cast::<f64>();
        // The GLSL function's Rust twin, in f64.
        let twin = inner_asg_rgb_sgs(&g64, &lights64).expect("f64 twin");
        for c in 0..3 {
            let summed = terms.iter().fold(0.0f32, |acc, t| acc + t[c][i]);
            assert_eq!(
                got[i][c].to_bits(),
                summed.to_bits(),
                "lobe {i} channel {c}: light loop {:e} vs element-wise sum {summed:e}",
                got[i][c]
            );
            let want = twin[c];
            let (mut tol, mut mag) = (0.0, 0.0);
            for light in &lights64 {
                let s = &light[c];
                mag += inner_asg_sg_paper(&g64, s).unwrap().abs();
                tol += inner_sg_bound(&g64, s);
            }
            // f32 summation: at most nl roundings of a partial sum <= the sum of magnitudes.
            tol += nl as f64 * EPS * mag;
            let err = (f64::from(got[i][c]) - want).abs();
            assert!(
                err <= tol,
                "lobe {i} channel {c}: gpu {:e} vs f64 {want:e} (|err| {err:e} > {tol:e})",
                got[i][c]
            );
            worst = worst.max(err / tol);
            nonzero += usize::from(want > 1e-30);
        }
    }
    eprintln!(
        "light loop: {nonzero}/{} channel sums > 1e-30, worst err/bound {worst:.3}",
        3 * n
    );
    assert!(nonzero > n, "too sparse: {nonzero} non-zero sums");
}

#[test]
fn light_loop_equals_elementwise_sum_and_its_f64_twin() {
    let Some(ctx) = context() else { return };
    let log = ctx.device().validation_log();
    let (lobes, lights) = batch(3001, 8, 0x11_9e7);
    // The last light has an axis per channel: the general form.
    check(&ctx, &lobes, &lights);
    // Fitted lights only (one axis and bandwidth per light): the kernel's shared-axes form.
    check(&ctx, &lobes, &lights[..7]);
    // One light.
    check(&ctx, &lobes[..100], &lights[..1]);
    assert_clean(&log);
    drop(ctx);
    assert_clean(&log);
}

#[test]
fn light_loop_errors_are_typed() {
    let Some(ctx) = context() else { return };
    let log = ctx.device().validation_log();
    let (lobes, lights) = batch(10, 2, 3);
    assert!(matches!(
        ctx.inner_asg_rgb_sgs(&[], &lights),
        Err(Error::Batch(_))
    ));
    assert!(matches!(
        ctx.inner_asg_rgb_sgs(&lobes, &[]),
        Err(Error::Batch(_))
    ));
    // Every term finite, the red sum over four lights beyond f32 (e^87 ~ 6e37 per term), as in
    // the CPU twin's f32 sum; lobe 0 of two is the one named.
    let z = Vec3::new(0.0f32, 0.0, 1.0);
    let hot = Asg::with_log_amplitude(Frame::from_axis(z).unwrap(), 1.0, 1.0, 87.0).unwrap();
    let sg = |log_c| Sg::with_log_amplitude(z, 1.0, log_c).unwrap();
    let light = [sg(0.0), sg(-20.0), sg(-20.0)];
    let four = [light; 4];
    let cpu: f32 = four
        .iter()
        .map(|l| inner_asg_sg_paper(&hot, &l[0]).expect("finite term"))
        .sum();
    assert!(cpu.is_infinite(), "the CPU twin's sum {cpu:e}");
    match ctx.inner_asg_rgb_sgs(&[hot, lobes[0]], &four) {
        Err(Error::OutOfDomain { why, .. }) => assert!(why.contains("lobe 0"), "{why}"),
        other => panic!("expected OutOfDomain, got {other:?}"),
    }
    // The context stays usable.
    assert_eq!(ctx.inner_asg_rgb_sgs(&lobes, &lights).unwrap().len(), 10);
    assert_clean(&log);
    drop(ctx);
    assert_clean(&log);
}

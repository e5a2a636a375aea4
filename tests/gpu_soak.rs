//! Flat over time: many successive blocking calls of every kind in one process on one context.
//! After a warm-up round, every round leaves the same [`asg::gpu::Usage`] — no allocation,
//! buffer, descriptor pool, buffer view or query pool alive between calls, the allocator's
//! memory blocks and the pipelines exactly as after the warm-up — and the process's resident
//! memory within 8 MiB of where it was after the warm-up; the validation layer stays silent.
//!
//! The suite runs 40 rounds (440 calls) with validation on. The long run, 2,000 rounds (22,000
//! calls), without the layer, whose own bookkeeping grows with every object created (about
//! 55 KiB a round on lavapipe, measured: 117 → 226 MiB over 2,000 rounds with it, flat at
//! 89.5 MiB without):
//! `ASG_VALIDATION=0 ASG_SOAK_ROUNDS=2000 ASG_REQUIRE_GPU=1 cargo test --test gpu_soak -- --nocapture`.
#![cfg(feature = "loader")]

mod common_gpu;

use asg::gpu::Context;
use asg::math::integral::IntegralMethod;
use asg::math::ndf::NdfModel;
use asg::math::product::ProductMethod;
use asg::math::warp::WarpMethod;
use asg::math::{Asg, Frame, Sg, Vec3};

/// Resident memory may grow by at most this much after the warm-up (allocator caches of the
/// driver and the validation layer settle within it).
const RSS_MARGIN: u64 = 8 << 20;

fn rounds() -> usize {
    common_gpu::env_count("ASG_SOAK_ROUNDS", 40)
}

/// One round: every operator once, on sizes that vary with the round (so buffers of several
/// sizes come and go).
fn round(ctx: &Context, r: usize) -> f64 {
    let n = 200 + 97 * (r % 7);
    let axis = |i: usize, k: f32| {
        let t = (i + r) as f32 * k;
        Vec3::new(t.sin() * 0.6, t.cos() * 0.6, 0.8).normalize()
    };
    let lobes: Vec<Asg<f32>> = (0..n)
        .map(|i| {
            let f = Frame::from_axis(axis(i, 0.01)).unwrap();
            Asg::new(f, 1.0 + (i % 40) as f32, 0.5 + (i % 9) as f32, 1.5).unwrap()
        })
        .collect();
    let dirs: Vec<Vec3<f32>> = (0..n).map(|i| axis(i, 0.013)).collect();
    let sgs: Vec<Sg<f32>> = (0..n)
        .map(|i| Sg::new(axis(i, 0.017), 4.0, 0.7).unwrap())
        .collect();
    let frames: Vec<Frame<f32>> = dirs.iter().map(|&d| Frame::from_axis(d).unwrap()).collect();
    let models = vec![NdfModel::Beckmann { ax: 0.3, ay: 0.1 }; n];
    let lights = [[0.9f32, 0.7, 0.5].map(|c| Sg::new(dirs[0], 8.0, c).unwrap()); 3];
    let mut sum = 0.0f64;
    let mut add = |v: &[f32]| sum += v.iter().map(|&x| f64::from(x)).sum::<f64>();
    add(&ctx.eval(&lobes, &dirs).unwrap());
    add(&ctx.eval_directions(&lobes[..3], &dirs).unwrap());
    add(&ctx.integral(&lobes, IntegralMethod::Exact).unwrap());
    let products = ctx.product(&lobes, &lobes, ProductMethod::Laplace).unwrap();
    add(&ctx.integral(&products, IntegralMethod::Exact).unwrap());
    let convolved = ctx.convolve(&lobes, &sgs).unwrap();
    add(&ctx.eval(&convolved, &dirs).unwrap());
    add(&ctx.inner_asg_sg(&lobes, &sgs).unwrap());
    add(&ctx
        .inner_asg_asg(
            &lobes,
            &lobes,
            ProductMethod::Laplace,
            IntegralMethod::Exact,
        )
        .unwrap());
    let ndfs = ctx.ndf(&frames, &models).unwrap();
    let warped = ctx.warp(&ndfs, &dirs, WarpMethod::Full).unwrap();
    add(&ctx.integral(&warped, IntegralMethod::Exact).unwrap());
    let rgb = ctx.inner_asg_rgb_sgs(&lobes, &lights).unwrap();
    add(&rgb.into_iter().flatten().collect::<Vec<_>>());
    sum
}

#[test]
fn many_calls_leave_device_and_host_memory_flat() {
    let rounds = rounds();
    let warm_up = |ctx: &Context| {
        let warm = round(ctx, 0);
        assert!(warm.is_finite() && warm > 0.0, "{warm}");
        // Every size of the cycle once, so the allocator has seen them all.
        for r in 1..7 {
            round(ctx, r);
        }
    };
    let step = |ctx: &Context, _: &(), r| {
        let sum = round(ctx, r);
        assert!(sum.is_finite(), "round {r}: {sum}");
    };
    if let Some(base) = common_gpu::soak("soak", rounds, RSS_MARGIN, warm_up, step) {
        assert!(base.pipelines >= 9, "{base:?}");
        eprintln!("soak: {rounds} rounds of 11 calls");
    }
}

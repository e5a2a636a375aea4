//! GPU faults: a batch or an image larger than the memory the library may use is a typed
//! [`Error::OutOfMemory`] (never an abort), nothing stays allocated, and the same context
//! computes the next, smaller request correctly; a request larger than the device's memory
//! heap is refused the same way; the Vulkan results for running out of memory and for a lost
//! device map to typed errors that say what to do.
//!
//! The memory budget ([`ContextOptions::memory_budget`]) makes the first case cheap on
//! lavapipe: no real allocation of gigabytes is needed to reach the out-of-memory path.
//!
//! A fence timeout far below a batch's run time ([`ContextOptions::fence_timeout`]) is a typed
//! [`Error::Timeout`] naming the kernel and elements, and the context is usable once the work
//! ends. (Failing every allocation of a call in turn is a unit test, `src/gpu/faults.rs`: its
//! hook is not public.)
#![cfg(all(feature = "loader", feature = "render"))]

mod common_gpu;

use std::time::Duration;

use asg::gpu::ash::vk;
use asg::gpu::{Buffer, Context, ContextOptions};
use asg::math::integral::IntegralMethod;
use asg::math::warp::WarpMethod;
use asg::math::{Asg, Frame, Vec3};
use asg::render::features::Features;
use asg::render::prepare;
use asg::render::raytrace::render_gpu;
use asg::render::scene::Scene;
use asg::render::sgfit::RgbSg;
use asg::Error;

use common_gpu::{context, context_with, drop_clean};

/// One MiB: room for a few thousand eval elements per chunk, far less than 100,000.
const BUDGET: u64 = 1 << 20;

fn batch(n: usize) -> (Vec<Asg<f32>>, Vec<Vec3<f32>>) {
    let lobes = (0..n)
        .map(|i| {
            let t = i as f32 * 0.01;
            let z = Vec3::new(t.sin() * 0.6, t.cos() * 0.6, 0.8);
            Asg::new(
                Frame::from_axis(z).unwrap(),
                1.0 + (i % 50) as f32,
                0.5,
                2.0,
            )
            .unwrap()
        })
        .collect();
    let dirs = (0..n)
        .map(|i| {
            let t = i as f32 * 0.013;
            Vec3::new(t.cos() * 0.3, t.sin() * 0.3, 1.0).normalize()
        })
        .collect();
    (lobes, dirs)
}

/// A validated context with a memory budget of [`BUDGET`].
fn budget_context() -> Option<Context> {
    let options = ContextOptions {
        memory_budget: Some(BUDGET),
        ..Default::default()
    };
    context_with(options)
}

fn out_of_memory<T: std::fmt::Debug>(what: &str, r: Result<T, Error>, needle: &str) {
    match r {
        Err(Error::OutOfMemory(why)) => {
            assert!(why.contains(needle), "{what}: {why}");
            assert!(why.contains("stays usable"), "{what}: {why}");
        }
        other => panic!("{what}: expected Error::OutOfMemory, got {other:?}"),
    }
}

#[test]
fn a_batch_over_the_memory_budget_is_a_typed_error_and_the_context_stays_usable() {
    let Some(ctx) = budget_context() else { return };
    let Some(free) = context() else { return };
    assert_eq!(ctx.device().memory_budget(), Some(BUDGET));
    let (lobes, dirs) = batch(100_000);
    out_of_memory("eval over budget", ctx.eval(&lobes, &dirs), "memory budget");
    assert_eq!(
        ctx.device().memory_in_use(),
        0,
        "the failed call left buffers behind"
    );
    // Eval over directions: 4 lobes × 100,000 directions of output per chunk.
    out_of_memory(
        "eval_directions over budget",
        ctx.eval_directions(&lobes[..4], &dirs),
        "memory budget",
    );
    assert_eq!(ctx.device().memory_in_use(), 0);
    // A buffer of the host's own over the budget.
    out_of_memory(
        "buffer over budget",
        Buffer::<u8>::storage(&ctx, 2 * BUDGET as usize, "too big").map(|_| ()),
        "memory budget",
    );
    // The same context, a batch within the budget: the values of an unlimited context.
    let small = 1000;
    let got = ctx.eval(&lobes[..small], &dirs[..small]).unwrap();
    assert_eq!(got, free.eval(&lobes[..small], &dirs[..small]).unwrap());
    assert!(got.iter().any(|&v| v > 0.1));
    assert_eq!(ctx.device().memory_in_use(), 0);
    drop_clean(ctx);
}

#[test]
fn an_image_over_the_memory_budget_is_a_typed_error_and_the_context_stays_usable() {
    let Some(ctx) = budget_context() else { return };
    let sgs = [RgbSg {
        axis: Vec3::new(0.0, 0.0, 1.0),
        nu: 2.0,
        c: [1.0, 2.0, 3.0],
    }];
    let render = |w: u32, h: u32| {
        let scene = Scene::default_scene(w, h);
        let prepared = prepare(&scene).unwrap();
        let features = Features::of_scene(&scene, &prepared, &sgs, WarpMethod::Full);
        render_gpu(&ctx, &scene, &prepared, &sgs, &features)
    };
    // 512 × 512 pixels of 16 bytes: 4 MiB of output in one chunk.
    out_of_memory("512x512 image", render(512, 512), "memory budget");
    assert_eq!(ctx.device().memory_in_use(), 0);
    let image = render(20, 13).unwrap().value;
    assert_eq!(image.len(), 20 * 13);
    assert!(image.iter().any(|p| p[3] == 1.0 && p[0] > 0.0));
    drop_clean(ctx);
}

#[test]
fn a_buffer_larger_than_the_device_heap_is_a_typed_error() {
    let Some(ctx) = context() else { return };
    let heap = ctx.info().memory_heaps.iter().copied().max().unwrap();
    out_of_memory(
        "buffer beyond the heap",
        Buffer::<u8>::storage(&ctx, (2 * heap) as usize, "beyond the heap").map(|_| ()),
        "beyond the heap",
    );
    assert_eq!(ctx.device().memory_in_use(), 0);
    let (lobes, dirs) = batch(100);
    assert_eq!(ctx.eval(&lobes, &dirs).unwrap().len(), 100);
    drop_clean(ctx);
}

#[test]
fn vulkan_faults_map_to_typed_errors_that_say_what_to_do() {
    for r in [
        vk::Result::ERROR_OUT_OF_DEVICE_MEMORY,
        vk::Result::ERROR_OUT_OF_HOST_MEMORY,
    ] {
        match Error::from_vk("vkAllocateMemory", r) {
            Error::OutOfMemory(why) => {
                assert!(why.contains("vkAllocateMemory"), "{why}");
                assert!(why.contains("smaller batches"), "{why}");
            }
            other => panic!("{r:?}: expected OutOfMemory, got {other:?}"),
        }
    }
    match Error::from_vk("vkQueueSubmit", vk::Result::ERROR_DEVICE_LOST) {
        Error::DeviceLost(why) => {
            assert!(why.contains("vkQueueSubmit"), "{why}");
            assert!(why.contains("create a new one"), "{why}");
        }
        other => panic!("expected DeviceLost, got {other:?}"),
    }
    assert!(matches!(
        Error::from_vk("vkCreateBuffer", vk::Result::ERROR_INITIALIZATION_FAILED),
        Error::Vulkan {
            call: "vkCreateBuffer",
            result: vk::Result::ERROR_INITIALIZATION_FAILED,
        }
    ));
}

/// A fence timeout far below what a batch takes: the call fails with [`Error::Timeout`] naming
/// the kernel and the elements; what the running work uses stays allocated (and counted) until
/// it ends; with a sane timeout the same context then answers as a fresh one, frees
/// everything, and the validation layer (synchronization validation included) saw nothing wrong
/// with the deferred destruction.
#[test]
fn a_fence_timeout_is_a_typed_error_and_the_context_stays_usable() {
    let Some(ctx) = context_with(ContextOptions {
        fence_timeout: Duration::from_nanos(1),
        ..Default::default()
    }) else {
        return;
    };
    let Some(free) = context() else { return };
    assert_eq!(ctx.device().fence_timeout(), Duration::from_nanos(1));
    // The default, or ASG_FENCE_TIMEOUT where the environment sets one.
    assert_eq!(
        free.device().fence_timeout(),
        asg::gpu::ContextOptions::default().with_env().fence_timeout
    );
    // Four chunks of 2^20 elements: the first one's wait gives up at once.
    let n = 4 * asg::gpu::MAX_CHUNK_ELEMENTS;
    let (lobes, dirs) = batch(n);
    match ctx.eval(&lobes, &dirs) {
        Err(Error::Timeout { what, waited }) => {
            assert!(what.contains("kernel eval"), "{what}");
            assert!(what.contains(&format!("units 0..1048576 of {n}")), "{what}");
            assert_eq!(waited, Duration::from_nanos(1));
        }
        other => panic!("expected Error::Timeout, got {:?}", other.map(|v| v.len())),
    }
    // The timed-out submission is kept (until a later call or the drop settles it), with the
    // buffers and descriptor set it may still use.
    let during = ctx.usage();
    assert_eq!(during.pending_submissions, 1, "{during:?}");
    assert!(
        during.buffers > 0 && during.descriptor_pools > 0,
        "{during:?}"
    );
    assert!(ctx.device().memory_in_use() > 0);
    // Still the tiny timeout: the next (small) call waits for the earlier work, then its own;
    // lavapipe may finish both within the nanosecond, else it is the same typed error.
    let want = free.integral(&lobes[..100], IntegralMethod::Exact).unwrap();
    match ctx.integral(&lobes[..100], IntegralMethod::Exact) {
        Ok(got) => assert_eq!(got, want),
        Err(Error::Timeout { .. }) => {}
        Err(other) => panic!("expected Error::Timeout or the answer, got {other:?}"),
    }
    // A sane timeout: the same context answers as a fresh one and holds nothing after.
    ctx.device().set_fence_timeout(Duration::from_secs(30));
    let small = 5000;
    let got = ctx.eval(&lobes[..small], &dirs[..small]).unwrap();
    assert_eq!(got, free.eval(&lobes[..small], &dirs[..small]).unwrap());
    assert!(got.iter().any(|&v| v > 0.1));
    let after = ctx.usage();
    assert_eq!(after.pending_submissions, 0, "{after:?}");
    assert_eq!(
        (
            after.allocations,
            after.buffers,
            after.descriptor_pools,
            after.buffer_views,
            after.query_pools
        ),
        (0, 0, 0, 0, 0),
        "{after:?}"
    );
    assert_eq!(ctx.device().memory_in_use(), 0);
    drop_clean(ctx);
    drop_clean(free);
}

/// Dropping a context right after a timeout waits (up to the fence timeout) for the work still
/// running, then destroys everything: no validation message, no hang.
#[test]
fn a_context_dropped_after_a_timeout_settles_its_work_first() {
    let Some(ctx) = context_with(ContextOptions {
        fence_timeout: Duration::from_nanos(1),
        ..Default::default()
    }) else {
        return;
    };
    let (lobes, dirs) = batch(asg::gpu::MAX_CHUNK_ELEMENTS);
    assert!(matches!(
        ctx.eval(&lobes, &dirs),
        Err(Error::Timeout { .. })
    ));
    ctx.device().set_fence_timeout(Duration::from_secs(30));
    drop_clean(ctx);
}

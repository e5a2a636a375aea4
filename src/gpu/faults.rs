//! Faults at every creation (unit tests only): each representative blocking call is run once to
//! count the Vulkan objects and memory it creates (buffers, descriptor pools, buffer views,
//! query pools, command buffers, fences: [`super::Device::fault`]), then once per `k` with the
//! `k`-th creation failing. Each time: a typed [`Error::OutOfMemory`] naming the injected
//! failure, nothing left allocated (the allocator's report and the live-object counts of
//! [`Context::usage`] back where they were before the call: zero for the blocking calls), and
//! the same context then answering bitwise as before; the validation layer stays silent
//! throughout. The blocking calls on the mapped path (lavapipe's) and the staging path (twice
//! the buffers); a render; the G-buffer pass's set-up, a frame, an update that builds a new
//! pipeline and grows a table, and a second frame (`faults/gbuffer.rs`).

use super::context::Context;
use super::options::{ContextOptions, Staging};
use super::usage::Usage;
use crate::error::Error;
use crate::math::integral::IntegralMethod;
use crate::math::product::ProductMethod;
use crate::math::{Asg, Frame, Sg, Vec3};

/// Lobes, directions and SGs of one batch.
struct Batch {
    lobes: Vec<Asg<f32>>,
    dirs: Vec<Vec3<f32>>,
    sgs: Vec<Sg<f32>>,
}

/// `n` lobes, directions and SGs, varied over the elements.
fn batch(n: usize) -> Batch {
    let axis = |i: usize, k: f32| {
        let t = i as f32 * k;
        Vec3::new(t.sin() * 0.6, t.cos() * 0.6, 0.8).normalize()
    };
    let lobes = (0..n)
        .map(|i| {
            let frame = Frame::from_axis(axis(i, 0.01)).unwrap();
            Asg::new(frame, 1.0 + (i % 50) as f32, 0.5, 2.0).unwrap()
        })
        .collect();
    let dirs = (0..n).map(|i| axis(i, 0.013)).collect();
    let sgs = (0..n)
        .map(|i| Sg::new(axis(i, 0.017), 3.0, 0.5).unwrap())
        .collect();
    Batch { lobes, dirs, sgs }
}

/// A call under test: its result as bits.
type Call<'a> = Box<dyn Fn(&Context) -> crate::Result<Vec<u32>> + 'a>;

fn bits(v: Vec<f32>) -> Vec<u32> {
    v.into_iter().map(f32::to_bits).collect()
}

fn lobe_bits(v: Vec<Asg<f32>>) -> Vec<u32> {
    v.iter()
        .flat_map(|a| {
            let p = super::GpuAsg::from(a);
            bytemuck::cast::<_, [u32; 12]>(p)
        })
        .collect()
}

/// What a failed call must leave as it found: the live objects of [`Context::usage`] (all but
/// the allocator's memory blocks, kept for reuse) and the budget's bytes in use.
fn held(ctx: &Context) -> (Usage, u64) {
    let usage = Usage {
        memory_blocks: 0,
        block_bytes: 0,
        ..ctx.usage()
    };
    (usage, ctx.device().memory_in_use())
}

/// Fails every creation of `call` in turn on `ctx`; returns how many creations it makes. After
/// a first, counting call (which also builds the kernels it needs) what the context holds is
/// the baseline each failing call must return to ([`held`]: 0 allocations, buffers,
/// descriptor pools, views, query pools and pending submissions where the test itself holds
/// nothing).
fn fail_each_creation(ctx: &Context, name: &str, call: &Call) -> u64 {
    ctx.device().inject_failure_at(0);
    let want = call(ctx).unwrap_or_else(|e| panic!("{name}: {e}"));
    let creations = ctx.device().creations();
    assert!(creations >= 4, "{name}: only {creations} creations counted");
    let base = held(ctx);
    for k in 1..=creations {
        ctx.device().inject_failure_at(k);
        match call(ctx) {
            Err(Error::OutOfMemory(why)) => {
                assert!(
                    why.contains(&format!("injected failure of creation {k}")),
                    "{why}"
                );
            }
            other => panic!("{name}, creation {k} failing: expected OutOfMemory, got {other:?}"),
        }
        assert_eq!(
            held(ctx),
            base,
            "{name}, creation {k} failing: left behind (usage, bytes in use)"
        );
        ctx.device().inject_failure_at(0);
        assert_eq!(call(ctx).unwrap(), want, "{name} after creation {k} failed");
    }
    creations
}

fn calls<'a>(
    lobes: &'a [Asg<f32>],
    dirs: &'a [Vec3<f32>],
    sgs: &'a [Sg<f32>],
) -> Vec<(&'static str, Call<'a>)> {
    let lights = [[0.9f32, 0.7, 0.5].map(|c| Sg::new(dirs[3], 8.0, c).unwrap()); 2];
    vec![
        ("eval", Box::new(move |c| c.eval(lobes, dirs).map(bits))),
        (
            "product",
            Box::new(move |c| {
                c.product(lobes, lobes, ProductMethod::Laplace)
                    .map(lobe_bits)
            }),
        ),
        (
            "integral",
            Box::new(move |c| c.integral(lobes, IntegralMethod::Exact).map(bits)),
        ),
        (
            "inner asg·sg",
            Box::new(move |c| c.inner_asg_sg(lobes, sgs).map(bits)),
        ),
        (
            "eval_directions",
            Box::new(move |c| c.eval_directions(&lobes[..3], dirs).map(bits)),
        ),
        (
            "light loop",
            Box::new(move |c| {
                c.inner_asg_rgb_sgs(lobes, &lights)
                    .map(|v| bits(v.into_iter().flatten().collect()))
            }),
        ),
    ]
}

#[test]
fn every_creation_of_a_call_can_fail_without_a_leak() {
    let Batch { lobes, dirs, sgs } = batch(3000);
    for staging in [Staging::Auto, Staging::Always] {
        let Some(ctx) = super::context::test_context_with(
            "every_creation_of_a_call_can_fail_without_a_leak",
            ContextOptions {
                staging,
                ..Default::default()
            },
        ) else {
            return;
        };
        assert_eq!(
            held(&ctx),
            (Usage::default(), 0),
            "a fresh context holds nothing"
        );
        let mut tried = Vec::new();
        for (name, call) in calls(&lobes, &dirs, &sgs) {
            let n = fail_each_creation(&ctx, name, &call);
            tried.push(format!("{name} 1..={n}"));
        }
        eprintln!(
            "staging {staging:?} ({:?}): failed creations k = {}; 0 leaks",
            ctx.device().staging(),
            tried.join(", ")
        );
        super::assert_validation_clean(&ctx);
    }
}

/// The render path (`render::raytrace::render_gpu`, on the same chunked dispatch): every creation
/// failing in turn, as above.
#[cfg(feature = "render")]
#[test]
fn every_creation_of_a_render_can_fail_without_a_leak() {
    use crate::math::warp::WarpMethod;
    use crate::render::features::Features;
    use crate::render::raytrace::render_gpu;
    use crate::render::scene::Scene;
    use crate::render::sgfit::RgbSg;

    let Some(ctx) = super::test_context("every_creation_of_a_render_can_fail_without_a_leak")
    else {
        return;
    };
    let scene = Scene::default_scene(16, 12);
    let prepared = crate::render::prepare(&scene).unwrap();
    let sgs = [RgbSg {
        axis: Vec3::new(0.0, 0.0, 1.0),
        nu: 2.0,
        c: [1.0, 2.0, 3.0],
    }];
    let features = Features::of_scene(&scene, &prepared, &sgs, WarpMethod::Full);
    let call: Call = Box::new(|c| {
        render_gpu(c, &scene, &prepared, &sgs, &features)
            .map(|t| bits(t.value.into_iter().flatten().collect()))
    });
    let n = fail_each_creation(&ctx, "render", &call);
    eprintln!("render: failed creations k = 1..={n}; 0 leaks");
    super::assert_validation_clean(&ctx);
}

#[cfg(feature = "render")]
mod gbuffer;

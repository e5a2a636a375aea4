//! One context, many threads: 8 threads share one [`Context`] and each runs every operator
//! (eval, eval over directions, integral, product, convolve, ASG·SG and ASG·ASG inner products,
//! ndf, warp, the light loop and the shading point op) [`rounds`] times, in an order of its own;
//! every answer is bitwise the serial run's, and the validation layer (synchronization
//! validation included) stays silent. The same with a context imported from a host engine
//! (`examples/embed.rs`'s host) whose own thread submits to the same queue meanwhile, holding
//! the queue lock it shares through [`ImportOptions::queue_lock`].
//!
//! The suite runs 25 rounds per thread and operator (2,200 calls per context; a few seconds on
//! lavapipe); the long run, 200 rounds:
//! `ASG_THREAD_ROUNDS=200 ASG_REQUIRE_GPU=1 ASG_VALIDATION=1 cargo test --test gpu_threads`.
#![cfg(all(feature = "loader", feature = "render"))]

#[allow(dead_code)] // only the host's set-up is used here
#[path = "../examples/embed.rs"]
mod embed;

mod common_gpu;

use std::sync::{Arc, Mutex};

use asg::gpu::ash::vk;
use asg::gpu::{Context, GpuAsg, ImportOptions};
use asg::math::integral::IntegralMethod;
use asg::math::ndf::NdfModel;
use asg::math::product::ProductMethod;
use asg::math::warp::WarpMethod;
use asg::math::{Asg, Frame, Sg, Vec3};
use asg::render::method::ShadingMethod;
use asg::render::point_gpu::{ShadePoints, ShadeQuery};
use asg::render::scene::Scene;
use asg::render::sgfit::RgbSg;
use asg::render::shade::Prepared;
use common_gpu::{assert_clean, context, gpu_required, require_host_validation};

/// Threads sharing the context.
const THREADS: usize = 8;
/// Elements per call.
const N: usize = 96;

/// Rounds per thread and operator: `ASG_THREAD_ROUNDS`, else 25.
fn rounds() -> usize {
    std::env::var("ASG_THREAD_ROUNDS")
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(25)
}

/// The inputs of every operator (fixed, varied over the elements).
struct Inputs {
    lobes: Vec<Asg<f32>>,
    others: Vec<Asg<f32>>,
    dirs: Vec<Vec3<f32>>,
    sgs: Vec<Sg<f32>>,
    frames: Vec<Frame<f32>>,
    models: Vec<NdfModel<f32>>,
    lights: Vec<[Sg<f32>; 3]>,
    prepared: Vec<Prepared>,
    env: Vec<RgbSg>,
    scene: Scene,
}

fn inputs() -> Inputs {
    let axis = |i: usize, k: f32| {
        let t = i as f32 * k;
        Vec3::new(t.sin() * 0.6, t.cos() * 0.6, 0.8).normalize()
    };
    let lobe = |i: usize, k: f32| {
        let frame = Frame::from_axis(axis(i, k)).unwrap();
        Asg::new(
            frame,
            1.0 + (i % 37) as f32,
            0.5 + (i % 11) as f32,
            1.0 + (i % 3) as f32,
        )
        .unwrap()
    };
    let scene = Scene::default_scene(8, 8);
    let prepared = asg::render::prepare(&scene).unwrap();
    Inputs {
        lobes: (0..N).map(|i| lobe(i, 0.01)).collect(),
        others: (0..N).map(|i| lobe(i, 0.023)).collect(),
        dirs: (0..N).map(|i| axis(i, 0.013)).collect(),
        sgs: (0..N)
            .map(|i| Sg::new(axis(i, 0.017), 2.0 + (i % 7) as f32, 0.5).unwrap())
            .collect(),
        frames: (0..N)
            .map(|i| Frame::from_axis(axis(i, 0.029)).unwrap())
            .collect(),
        models: (0..N)
            .map(|i| NdfModel::AshikhminShirley {
                nu: 10.0 + i as f32,
                nv: 100.0 + 3.0 * i as f32,
            })
            .collect(),
        lights: (0..3)
            .map(|k| [0.9, 0.7, 0.5].map(|c| Sg::new(axis(k, 0.4), 8.0, c).unwrap()))
            .collect(),
        prepared,
        env: vec![RgbSg {
            axis: Vec3::new(0.0, 0.0, 1.0),
            nu: 2.0,
            c: [1.0, 2.0, 3.0],
        }],
        scene,
    }
}

/// The bits of a result, for bitwise comparison.
fn value_bits(v: Vec<f32>) -> Vec<u32> {
    v.into_iter().map(f32::to_bits).collect()
}
fn lobe_bits(v: Vec<Asg<f32>>) -> Vec<u32> {
    let packed: Vec<GpuAsg> = v.iter().map(GpuAsg::from).collect();
    bytemuck::cast_slice(&packed).to_vec()
}

/// The operators: a name and the call, which returns the result's bits.
type Call = Box<dyn Fn(&Context) -> Vec<u32> + Sync>;

fn operators(x: Arc<Inputs>) -> Vec<(&'static str, Call)> {
    let mut ops: Vec<(&'static str, Call)> = Vec::new();
    macro_rules! op {
        ($name:expr, |$ctx:ident, $x:ident| $body:expr) => {{
            let $x = x.clone();
            ops.push(($name, Box::new(move |$ctx: &Context| $body)));
        }};
    }
    op!("eval", |c, x| value_bits(
        c.eval(&x.lobes, &x.dirs).unwrap()
    ));
    op!("eval_directions", |c, x| value_bits(
        c.eval_directions(&x.lobes[..4], &x.dirs).unwrap()
    ));
    op!("integral", |c, x| value_bits(
        c.integral(&x.lobes, IntegralMethod::Exact).unwrap()
    ));
    op!("product", |c, x| lobe_bits(
        c.product(&x.lobes, &x.others, ProductMethod::Laplace)
            .unwrap()
    ));
    op!("convolve", |c, x| lobe_bits(
        c.convolve(&x.lobes, &x.sgs).unwrap()
    ));
    op!("inner asg·sg", |c, x| value_bits(
        c.inner_asg_sg(&x.lobes, &x.sgs).unwrap()
    ));
    op!("inner asg·asg", |c, x| value_bits(
        c.inner_asg_asg(
            &x.lobes,
            &x.others,
            ProductMethod::Laplace,
            IntegralMethod::Exact
        )
        .unwrap()
    ));
    op!("ndf", |c, x| lobe_bits(
        c.ndf(&x.frames, &x.models).unwrap()
    ));
    op!("warp", |c, x| {
        let ndfs = c.ndf(&x.frames, &x.models).unwrap();
        lobe_bits(c.warp(&ndfs, &x.dirs, WarpMethod::Full).unwrap())
    });
    op!("light loop", |c, x| {
        let rgb = c.inner_asg_rgb_sgs(&x.lobes, &x.lights).unwrap();
        value_bits(rgb.into_iter().flatten().collect())
    });
    op!("shade points", |c, x| {
        let queries: Vec<ShadeQuery> = (0..N)
            .map(|i| {
                let n = x.dirs[i].cast::<f64>();
                ShadeQuery {
                    frame: Frame::from_axis(n).unwrap(),
                    o: x.dirs[(i * 7) % N].cast::<f64>(),
                    material: &x.prepared[i % x.prepared.len()],
                    sgs: &x.env,
                    lights: &x.scene.lights,
                }
            })
            .collect();
        let rgb = c
            .run(&ShadePoints::of(ShadingMethod::ACCURATE).unwrap(), &queries)
            .unwrap();
        value_bits(rgb.into_iter().flatten().collect())
    });
    ops
}

/// Runs every operator once on `ctx` (the serial answers), then [`THREADS`] threads each run
/// them [`rounds`] times in an order of their own; returns the calls made. Panics on the first
/// answer that differs from the serial one in any bit.
fn hammer(ctx: &Context, while_running: impl FnOnce()) -> usize {
    let ops = operators(Arc::new(inputs()));
    let serial: Vec<Vec<u32>> = ops.iter().map(|(_, call)| call(ctx)).collect();
    for ((name, _), bits) in ops.iter().zip(&serial) {
        assert!(
            bits.iter().any(|&b| b != 0),
            "{name}: the serial answer is all zero"
        );
    }
    let rounds = rounds();
    std::thread::scope(|s| {
        let workers: Vec<_> = (0..THREADS)
            .map(|t| {
                let (ops, serial) = (&ops, &serial);
                s.spawn(move || {
                    let mut calls = 0;
                    for r in 0..rounds {
                        for k in 0..ops.len() {
                            // Each thread, each round, its own order.
                            let i = (k * (2 * t + 1) + r + t) % ops.len();
                            let (name, call) = &ops[i];
                            let got = call(ctx);
                            assert!(
                                got == serial[i],
                                "thread {t} round {r}: {name} differs from the serial run"
                            );
                            calls += 1;
                        }
                    }
                    calls
                })
            })
            .collect();
        while_running();
        workers.into_iter().map(|w| w.join().unwrap()).sum()
    })
}

#[test]
fn eight_threads_share_one_owned_context() {
    let Some(ctx) = context() else { return };
    let log = ctx.device().validation_log();
    let calls = hammer(&ctx, || {});
    eprintln!(
        "owned context on {}: {calls} calls from {THREADS} threads, {} rounds, bitwise the serial \
         answers",
        ctx.info().name,
        rounds()
    );
    assert_eq!(calls, THREADS * rounds() * 11);
    let usage = ctx.usage();
    assert_eq!(
        (usage.allocations, usage.buffers, usage.descriptor_pools),
        (0, 0, 0),
        "{usage:?}"
    );
    drop(ctx);
    assert_clean(&log);
}

/// A host's own submissions (empty command buffers) on the queue it lent, under the shared lock.
fn host_submits(host: &embed::Host, lock: &Mutex<()>, count: usize) {
    let d = &host.device;
    for _ in 0..count {
        let alloc = vk::CommandBufferAllocateInfo::default()
            .command_pool(host.pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: the host's pool and fence, used from this thread only; the queue is used
        // under the lock the library holds around its own submissions.
        unsafe {
            let cmd = d.allocate_command_buffers(&alloc).unwrap()[0];
            d.begin_command_buffer(cmd, &vk::CommandBufferBeginInfo::default())
                .unwrap();
            d.end_command_buffer(cmd).unwrap();
            let cmds = [cmd];
            {
                let _queue = lock.lock().unwrap();
                d.queue_submit(
                    host.queue,
                    &[vk::SubmitInfo::default().command_buffers(&cmds)],
                    host.fence,
                )
                .unwrap();
            }
            d.wait_for_fences(&[host.fence], true, u64::MAX).unwrap();
            d.reset_fences(&[host.fence]).unwrap();
            d.free_command_buffers(host.pool, &cmds);
        }
    }
}

#[test]
fn eight_threads_share_one_imported_context_while_the_host_uses_the_queue() {
    let host = match embed::Host::new() {
        Ok(h) => h,
        Err(e) if !gpu_required() && e.downcast_ref::<embed::NoDevice>().is_some() => {
            eprintln!("SKIP: {e} (set CI=true or ASG_REQUIRE_GPU=1 to fail)");
            return;
        }
        Err(e) => panic!("host set-up failed: {e:#}"),
    };
    let lock = Arc::new(Mutex::new(()));
    let options = ImportOptions {
        queue_lock: Some(lock.clone()),
        ..Default::default()
    };
    // SAFETY: the host's handles are valid, belong together and outlive `lib` (dropped before
    // `host.close()`); the host uses the queue only under `lock`, which the library shares.
    let lib = unsafe { Context::import(host.lend(), &options) }.unwrap();
    let host_calls = 200;
    let calls = hammer(&lib, || host_submits(&host, &lock, host_calls));
    eprintln!(
        "imported context on {}: {calls} calls from {THREADS} threads, {} rounds, {host_calls} \
         host submissions meanwhile, bitwise the serial answers",
        lib.info().name,
        rounds()
    );
    assert_eq!(calls, THREADS * rounds() * 11);
    drop(lib);
    let (_, validation, messages) = host.close();
    require_host_validation(validation, &messages);
}

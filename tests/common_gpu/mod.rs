//! Shared setup of the GPU integration tests: a validated context on lavapipe (or `ASG_DEVICE`),
//! the skip/require rule, the zero-validation-messages assertion, random unit vectors and
//! log-uniform numbers, and the f32 error bounds of `asg_eval` and of the ASG·SG inner product on
//! the device.
#![allow(dead_code)]

use asg::gpu::ash::vk;
use asg::gpu::ops::Eval;
use asg::gpu::{
    Buffer, BufferRange, Context, ContextOptions, GpuAsg, GpuDir, MemoryUse, Op, OpBindings,
    ValidationLog,
};
use asg::math::convolve::convolve;
use asg::math::lobe::asg_eval;
use asg::{Asg, Error, Sg, Vec3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

// tests/embed.rs and tests/engine.rs also load it through the example they drive.
#[allow(clippy::duplicate_mod)]
#[path = "../../examples/common/eval_bound.rs"]
mod bound;

/// A uniformly random unit vector (rejection sampling in the cube).
pub fn unit(rng: &mut ChaCha8Rng) -> Vec3<f64> {
    loop {
        let v: Vec3<f64> = Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let l2 = v.length_squared();
        if l2 > 1e-4 && l2 <= 1.0 {
            return v * (1.0 / l2.sqrt());
        }
    }
}

/// A log-uniform number in `lo..hi`.
pub fn log_uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    (rng.random_range(lo.ln()..hi.ln())).exp()
}

/// The f32 error bound for `asg_eval` at `(g, v)`, from the f64 reference (the formula and its
/// derivation: `examples/common/eval_bound.rs`, shared with the embedding example).
pub fn eval_bound(g: &Asg<f64>, v: Vec3<f64>) -> f64 {
    bound::eval_bound(g, v, asg_eval(g, v))
}

/// The f32 error bound of the device's ASG·SG inner product by the paper's route
/// (`asg_inner_asg_sg`) against the f64 twin: as tests/gpu_eval.rs's for `asg_eval` of the
/// convolved lobe `g'` at `p`, with factor 16: `16 eps (1 + |e| + S) value + 16 eps e^e + 2e-38`,
/// `e` the exponent, `S = |log c'| + λ' lx² + μ' ly² + 2λ'|lx| + 2μ'|ly|`; 2e-38 for the zero
/// lobe.
pub fn inner_sg_bound(g: &Asg<f64>, s: &Sg<f64>) -> f64 {
    const EPS: f64 = f32::EPSILON as f64;
    let c = convolve(g, s).expect("a finite convolution");
    if c.is_zero() {
        return 2e-38;
    }
    let v = s.axis();
    let l = c.frame().to_local(v);
    let e = c.log_c() - c.lambda() * l.x * l.x - c.mu() * l.y * l.y;
    let sum = c.log_c().abs()
        + c.lambda() * l.x * l.x
        + c.mu() * l.y * l.y
        + 2.0 * c.lambda() * l.x.abs()
        + 2.0 * c.mu() * l.y.abs();
    16.0 * EPS * (1.0 + e.abs() + sum) * asg_eval(&c, v) + 16.0 * EPS * e.exp() + 2e-38
}

/// The process's resident memory in bytes (`/proc/self/statm`), `None` where there is none.
pub fn resident() -> Option<u64> {
    let statm = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: u64 = statm.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * 4096)
}

/// Resident memory after a soak (`max`) stays within `margin` bytes of its value after the
/// warm-up (`base`); prints both. Where the platform has no `/proc/self/statm`, nothing is checked.
pub fn assert_resident_flat(what: &str, base: Option<u64>, max: Option<u64>, margin: u64) {
    if let (Some(b), Some(m)) = (base, max) {
        let mib = |x: u64| x as f64 / 1048576.0;
        eprintln!(
            "{what}: resident {:.1} MiB after warm-up, at most {:.1} MiB",
            mib(b),
            mib(m)
        );
        assert!(
            m <= b + margin,
            "{what}: resident grew from {b} to {m} bytes"
        );
    }
}

/// The context of a soak: validated ([`context`]), unless `ASG_VALIDATION=0` asks for none (to
/// tell the layer's own memory from the library's).
pub fn soak_context() -> Option<Context> {
    if std::env::var("ASG_VALIDATION").as_deref() == Ok("0") {
        let options = ContextOptions {
            device: Some(std::env::var("ASG_DEVICE").unwrap_or_else(|_| "lavapipe".into())),
            ..Default::default()
        };
        return Some(Context::with_options(&options).expect("a Vulkan device"));
    }
    context()
}

/// A soak on [`soak_context`] (nothing when it is skipped): `warm_up` once, then `step(r)` for
/// every `r` in `0..steps`, each followed by the context's [`Context::usage`], which must equal
/// the one after the warm-up (which holds no allocation, buffer, descriptor pool, view or query
/// pool); resident memory must stay within `margin` bytes of where it was after the warm-up
/// ([`assert_resident_flat`]) and the validation layer silent. Returns the usage after the
/// warm-up (`None` when skipped).
pub fn soak<W>(
    what: &str,
    steps: usize,
    margin: u64,
    warm_up: impl FnOnce(&Context) -> W,
    mut step: impl FnMut(&Context, &W, usize),
) -> Option<asg::gpu::Usage> {
    let ctx = soak_context()?;
    let log = ctx.device().validation_log();
    let warm = warm_up(&ctx);
    let base = ctx.usage();
    let rss_base = resident();
    assert_eq!(
        (
            base.allocations,
            base.buffers,
            base.descriptor_pools,
            base.buffer_views,
            base.query_pools
        ),
        (0, 0, 0, 0, 0),
        "{what}: after the warm-up {base:?}"
    );
    let mut rss_max = rss_base;
    for r in 0..steps {
        step(&ctx, &warm, r);
        let usage = ctx.usage();
        assert_eq!(usage, base, "{what}, step {r}: usage moved from {base:?}");
        rss_max = rss_max.max(resident());
    }
    eprintln!(
        "{what}: {steps} steps; usage flat ({} blocks, {} bytes, {} pipelines)",
        base.memory_blocks, base.block_bytes, base.pipelines,
    );
    assert_resident_flat(what, rss_base, rss_max, margin);
    drop(ctx);
    assert_clean_as(what, &log);
    Some(base)
}

/// A count from the environment variable `name` (a long run's size), else `default`.
pub fn env_count(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(default)
}

/// True when a missing device must fail the test (`CI` or `ASG_REQUIRE_GPU` set and not "0").
pub fn gpu_required() -> bool {
    let set = |name: &str| {
        std::env::var(name).is_ok_and(|v| {
            let v = v.trim().to_ascii_lowercase();
            !v.is_empty() && v != "0" && v != "false" && v != "no"
        })
    };
    set("CI") || set("ASG_REQUIRE_GPU")
}

/// The running test's name: the test harness runs each test on a thread named after it.
pub fn test_name() -> String {
    std::thread::current()
        .name()
        .unwrap_or("unnamed test")
        .to_string()
}

/// A validated context on lavapipe (unless `ASG_DEVICE` says otherwise), or `None` (skip); the
/// messages name the running test.
pub fn context() -> Option<Context> {
    context_with(ContextOptions::default())
}

/// Runs `body` on a validated [`context`] (nothing when it is skipped), then fails the test if
/// the validation layer reported anything.
pub fn with_context(body: impl FnOnce(&Context)) {
    let Some(ctx) = context() else { return };
    let log = ctx.device().validation_log();
    body(&ctx);
    assert_clean(&log);
}

/// As [`context`], with `options` for the rest (e.g. `staging`); validation is always on, the
/// device is lavapipe / `ASG_DEVICE` unless `options.device` names one, and the rest of the
/// test environment (`ASG_FORCE_STAGING`, `ASG_WORKGROUP_SIZE`) applies where `options` leaves
/// the default ([`ContextOptions::with_env`]).
pub fn context_with(options: ContextOptions) -> Option<Context> {
    let test = test_name();
    let mut options = ContextOptions {
        validation: true,
        ..options
    }
    .with_env();
    options.device.get_or_insert_with(|| "lavapipe".into());
    match Context::with_options(&options) {
        Ok(ctx) => {
            eprintln!(
                "{test}: device {} ({:?}, Vulkan {}, staging {:?})",
                ctx.info().name,
                ctx.info().device_type,
                ctx.info().api_version_string(),
                ctx.device().staging()
            );
            Some(ctx)
        }
        Err(Error::NoDevice(why)) if !gpu_required() => {
            eprintln!(
                "SKIP {test}: no Vulkan device: {why} (set CI=true or ASG_REQUIRE_GPU=1 to fail)"
            );
            None
        }
        Err(e) => {
            panic!("{test}: a Vulkan device is required (CI or ASG_REQUIRE_GPU is set) but: {e}")
        }
    }
}

/// Fails the running test if the validation layer reported anything.
pub fn assert_clean(log: &ValidationLog) {
    assert_clean_as(&test_name(), log);
}

/// [`assert_clean`] with the failure message naming `what`.
pub fn assert_clean_as(what: &str, log: &ValidationLog) {
    let messages = log.messages();
    assert!(
        messages.is_empty(),
        "{what}: {} validation message(s):\n{}",
        messages.len(),
        messages.join("\n")
    );
}

/// Fails the test unless `a` and `b` are equal bit for bit (`what` names the comparison, e.g.
/// "eval (direct vs staged)").
pub fn assert_bitwise_equal(what: &str, a: &[f32], b: &[f32]) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    let bad: Vec<usize> = (0..a.len())
        .filter(|&i| a[i].to_bits() != b[i].to_bits())
        .collect();
    assert!(
        bad.is_empty(),
        "{what}: {} of {} values differ; first at {}: {:e} vs {:e}",
        bad.len(),
        a.len(),
        bad[0],
        a[bad[0]],
        b[bad[0]]
    );
}

/// Fails the test if a host that embeds the library (the examples) reported validation
/// messages, or ran without the layer while `ASG_VALIDATION=1` asks for it (which would make the
/// zero-message check vacuous).
pub fn require_host_validation(validation: bool, messages: &[String]) {
    if std::env::var("ASG_VALIDATION").as_deref() == Ok("1") {
        // Guards the zero-message assertion below against a host that ran without the layer.
        assert!(
            validation,
            "ASG_VALIDATION=1 but the host ran without the layer"
        );
    }
    assert!(
        messages.is_empty(),
        "{} validation message(s):\n{}",
        messages.len(),
        messages.join("\n")
    );
}

/// `op` bound to `buffers` (in the op's binding order), which the tests expect to succeed.
pub fn bound<'a, O: Op>(ctx: &'a Context, op: &O, buffers: &[BufferRange]) -> OpBindings<'a, O> {
    ctx.bindings(op, buffers).unwrap()
}

/// A buffer the test (as a host) fills with `items`: host-visible ([`MemoryUse::Upload`]) or
/// device-local ([`MemoryUse::DeviceOnly`], written through staging where it is not mappable).
pub fn filled<'a, P: bytemuck::Pod>(
    ctx: &'a Context,
    memory: MemoryUse,
    items: &[P],
    name: &str,
) -> Buffer<'a, P> {
    let mut buffer = match memory {
        MemoryUse::DeviceOnly => Buffer::storage(ctx, items.len(), name),
        _ => Buffer::upload(ctx, items.len(), name),
    }
    .unwrap();
    buffer.write(0, items).unwrap();
    buffer
}

/// The host-engine path of the eval: the test binds buffers it fills itself (`memory`: host
/// memory, or device-local written and read through staging), records two ranges (base 0 and
/// base 333, the second not a multiple of the workgroup size; an out-of-range one is refused
/// first) into a command buffer it owns, with a COMPUTE → HOST barrier when `host_barrier`,
/// and reads the values back.
pub fn record_eval(
    ctx: &Context,
    lobes: &[Asg<f32>],
    dirs: &[Vec3<f32>],
    memory: MemoryUse,
    host_barrier: bool,
) -> Vec<f32> {
    let n = lobes.len();
    let packed: Vec<GpuAsg> = lobes.iter().map(GpuAsg::from).collect();
    let lobe_buf = filled(ctx, memory, &packed, "test.lobes");
    let packed: Vec<GpuDir> = dirs.iter().map(GpuDir::from).collect();
    let dir_buf = filled(ctx, memory, &packed, "test.dirs");
    let out_buf = match memory {
        MemoryUse::DeviceOnly => Buffer::<f32>::storage(ctx, n, "test.values"),
        _ => Buffer::<f32>::readback(ctx, n, "test.values"),
    }
    .unwrap();
    let bindings = ctx
        .bindings(&Eval, &[lobe_buf.range(), dir_buf.range(), out_buf.range()])
        .unwrap();
    host_submit(ctx, host_barrier, |cmd| {
        // SAFETY: `cmd` is recording on the context's device; the bindings outlive the wait.
        unsafe {
            assert!(matches!(
                ctx.record(cmd, &bindings, n as u32 - 100, 101),
                Err(Error::Batch(_))
            ));
            ctx.record(cmd, &bindings, 0, 333).unwrap();
            ctx.record(cmd, &bindings, 333, (n - 333) as u32).unwrap();
        }
    });
    out_buf.read(0, n).unwrap()
}

/// Drops `ctx` (destroying its device) and fails the test if the validation layer reported
/// anything, destruction included.
pub fn drop_clean(ctx: Context) {
    let log = ctx.device().validation_log();
    drop(ctx);
    assert_clean(&log);
}

/// Runs `record` into a command buffer the test owns (as a host engine would), followed by a
/// COMPUTE → HOST barrier when `host_barrier` is set, submits it on the context's queue and waits.
pub fn host_submit(ctx: &Context, host_barrier: bool, record: impl FnOnce(vk::CommandBuffer)) {
    let device = ctx.device().raw();
    // SAFETY (test as host): plain object creation / recording / submission on the context's
    // device and queue, each object destroyed after the fence wait.
    unsafe {
        let pool = device
            .create_command_pool(
                &vk::CommandPoolCreateInfo::default()
                    .queue_family_index(ctx.device().queue_family_index()),
                None,
            )
            .unwrap();
        let cmd = device
            .allocate_command_buffers(
                &vk::CommandBufferAllocateInfo::default()
                    .command_pool(pool)
                    .level(vk::CommandBufferLevel::PRIMARY)
                    .command_buffer_count(1),
            )
            .unwrap()[0];
        device
            .begin_command_buffer(cmd, &vk::CommandBufferBeginInfo::default())
            .unwrap();
        record(cmd);
        if host_barrier {
            let barrier = [vk::MemoryBarrier::default()
                .src_access_mask(vk::AccessFlags::SHADER_WRITE)
                .dst_access_mask(vk::AccessFlags::HOST_READ)];
            device.cmd_pipeline_barrier(
                cmd,
                vk::PipelineStageFlags::COMPUTE_SHADER,
                vk::PipelineStageFlags::HOST,
                vk::DependencyFlags::empty(),
                &barrier,
                &[],
                &[],
            );
        }
        device.end_command_buffer(cmd).unwrap();
        let fence = device
            .create_fence(&vk::FenceCreateInfo::default(), None)
            .unwrap();
        let cmds = [cmd];
        device
            .queue_submit(
                ctx.device().queue(),
                &[vk::SubmitInfo::default().command_buffers(&cmds)],
                fence,
            )
            .unwrap();
        device.wait_for_fences(&[fence], true, u64::MAX).unwrap();
        device.destroy_fence(fence, None);
        device.destroy_command_pool(pool, None);
    }
}

//! GPU evaluation against the Rust math in f64: `glsl/eval.comp` (`asg_eval`) and the scalar
//! twins of `glsl/asg.glsl`, on lavapipe (or `ASG_DEVICE`), with the validation layer on and
//! every validation message an error.
//!
//! Without a Vulkan device the tests print `SKIP: ...` and pass, unless `CI` is set or
//! `ASG_REQUIRE_GPU=1`: then a missing device fails them (CI must never skip silently).
#![cfg(feature = "loader")]

mod common_gpu;

use asg::gpu::ash::vk;
use asg::gpu::ops::Eval;
use std::time::Duration;

use asg::gpu::{
    Buffer, BufferRange, Context, GpuAsg, GpuDir, HostDevice, ImportOptions, MemoryUse, Staging,
};
use asg::math::lobe::asg_eval;
use asg::{Asg, Error, Frame, Vec3};
use common_gpu::{assert_clean, context, eval_bound, log_uniform, record_eval, unit, with_context};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_frame(rng: &mut ChaCha8Rng) -> Frame<f64> {
    let z = unit(rng);
    let t = unit(rng);
    let x = (t - z * t.dot(z)).normalize();
    let y = z.cross(x);
    // Both handednesses occur in the wild.
    let y = if rng.random_bool(0.5) { y } else { -y };
    Frame::new(x, y, z).expect("orthonormal by construction")
}

/// Random lobes (bandwidths log-uniform in 1e-3..1e6, log c in -20..20, a few zero and
/// underflowing lobes) and directions: half uniform on the sphere, half within a few
/// bandwidth-widths of the lobe axis, where the values are not all zero.
fn random_batch(n: usize, seed: u64) -> (Vec<Asg<f32>>, Vec<Vec3<f32>>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut lobes = Vec::with_capacity(n);
    let mut dirs = Vec::with_capacity(n);
    for i in 0..n {
        let frame = random_frame(&mut rng);
        let lambda = log_uniform(&mut rng, 1e-3, 1e6);
        let mu = log_uniform(&mut rng, 1e-3, 1e6);
        let log_c = match i % 50 {
            0 => f64::NEG_INFINITY,
            1 => -95.0,
            _ => rng.random_range(-20.0..20.0),
        };
        let lobe = Asg::with_log_amplitude(frame, lambda, mu, log_c).expect("valid lobe");
        let v = if rng.random_bool(0.5) {
            unit(&mut rng)
        } else {
            let a: f64 = rng.random_range(-2.5..2.5);
            let b: f64 = rng.random_range(-2.5..2.5);
            frame
                .from_local(Vec3::new(a / lambda.sqrt(), b / mu.sqrt(), 1.0))
                .normalize()
        };
        lobes.push(lobe.cast::<f32>());
        dirs.push(v.cast::<f32>());
    }
    (lobes, dirs)
}

#[test]
fn eval_matches_f64_reference() {
    let Some(ctx) = context() else { return };
    let log = ctx.device().validation_log();
    let n = 4096;
    let (lobes, dirs) = random_batch(n, 0x5eed_a5a5);
    let timed = ctx.run_timed(&Eval, (&lobes, &dirs)).expect("gpu eval");
    let gpu = timed.value;
    assert_eq!(gpu.len(), n);
    eprintln!("eval: {n} lobes, device time {:?}", timed.device_time);

    let mut worst = (0.0f64, 0usize);
    let mut nonzero = 0;
    let mut failures = Vec::new();
    for (i, ((g, v), &got)) in lobes.iter().zip(&dirs).zip(&gpu).enumerate() {
        assert!(
            got.is_finite(),
            "element {i}: GPU value {got} is not finite"
        );
        let (g64, v64) = (g.cast::<f64>(), v.cast::<f64>());
        let want = asg_eval(&g64, v64);
        if want > 1e-30 {
            nonzero += 1;
        }
        let err = (f64::from(got) - want).abs();
        let tol = eval_bound(&g64, v64);
        let ratio = err / tol;
        if ratio > worst.0 {
            worst = (ratio, i);
        }
        if err > tol {
            failures.push(format!(
                "element {i}: gpu {got:e} vs f64 {want:e} (|err| {err:e} > bound {tol:e}); \
                 lambda {} mu {} log_c {} v {:?}",
                g.lambda(),
                g.mu(),
                g.log_c(),
                v
            ));
        }
    }
    eprintln!(
        "eval: {nonzero}/{n} reference values > 1e-30; worst |err|/bound = {:.3} at element {}",
        worst.0, worst.1
    );
    assert!(
        failures.is_empty(),
        "{} of {n} elements outside the bound:\n{}",
        failures.len(),
        failures
            .iter()
            .take(20)
            .cloned()
            .collect::<Vec<_>>()
            .join("\n")
    );
    assert!(
        nonzero > n / 4,
        "test batch too sparse: {nonzero} non-zero values"
    );
    assert_clean(&log);
    drop(ctx);
    // Messages from device and instance destruction count too.
    assert_clean(&log);
}

#[test]
fn record_eval_into_host_command_buffer() {
    with_context(|ctx| {
        // The host-engine path: the test owns the command pool, command buffer, fence and
        // barriers, and records two ranges (base 0 and base 333, the second not a multiple of the
        // workgroup size) against buffers it binds itself. The result must equal the blocking call.
        let n = 1000usize;
        let (lobes, dirs) = random_batch(n, 7);
        let whole = ctx.eval(&lobes, &dirs).expect("blocking eval");

        let recorded = record_eval(ctx, &lobes, &dirs, MemoryUse::Upload, true);
        assert_eq!(whole, recorded);
    });
}

#[test]
fn eval_rejects_bad_batches() {
    with_context(|ctx| {
        let (lobes, dirs) = random_batch(4, 1);
        match ctx.eval(&[], &[]) {
            Err(Error::Batch(why)) => assert!(why.contains("empty"), "{why}"),
            other => panic!("empty batch: expected Error::Batch, got {other:?}"),
        }
        match ctx.eval(&lobes, &dirs[..3]) {
            Err(Error::Batch(why)) => assert!(why.contains("4 lobes but 3 directions"), "{why}"),
            other => panic!("mismatched lengths: expected Error::Batch, got {other:?}"),
        }
    });
}

#[test]
fn eval_bindings_refuse_ranges_a_texel_buffer_cannot_bind() {
    // The eval kernel reads lobes and directions as uniform texel buffers: a host's range must
    // start at a multiple of minTexelBufferOffsetAlignment and hold whole 16-byte texels, else
    // a typed error naming the kernel and the binding (before any Vulkan object is made).
    with_context(|ctx| {
        let n = 64;
        let lobes = Buffer::<GpuAsg>::upload(ctx, n + 1, "test.lobes").unwrap();
        let dirs = Buffer::<GpuDir>::upload(ctx, n + 1, "test.dirs").unwrap();
        let values = Buffer::<f32>::readback(ctx, n, "test.values").unwrap();
        let lobe_bytes = (n * std::mem::size_of::<GpuAsg>()) as u64;
        let dir_bytes = (n * std::mem::size_of::<GpuDir>()) as u64;
        let range = |buffer, offset, size| BufferRange {
            buffer,
            offset,
            size,
        };
        let refused = |ranges: [BufferRange; 3], want: &[&str]| match ctx.bindings(&Eval, &ranges) {
            Err(Error::Batch(why)) => {
                for w in want {
                    assert!(why.contains(w), "expected {w:?} in: {why}");
                }
            }
            Err(other) => panic!("expected Error::Batch, got {other:?}"),
            Ok(_) => panic!("bound {ranges:?}"),
        };
        let whole = [
            range(lobes.raw(), 0, lobe_bytes),
            range(dirs.raw(), 0, dir_bytes),
            values.range(),
        ];
        assert!(ctx.bindings(&Eval, &whole).is_ok());
        let align = ctx.info().min_texel_buffer_offset_alignment;
        if align > 1 {
            let mut r = whole;
            r[0].offset = align / 2;
            refused(r, &["eval binding 0", "minTexelBufferOffsetAlignment"]);
            let mut r = whole;
            r[1].offset = align / 2;
            refused(r, &["eval binding 1", "minTexelBufferOffsetAlignment"]);
        }
        let mut r = whole;
        r[0].size = lobe_bytes - 4;
        refused(r, &["eval binding 0", "texels of 16 bytes"]);
        let mut r = whole;
        r[1].size = dir_bytes + 8;
        refused(r, &["eval binding 1", "texels of 16 bytes"]);
    });
}

#[test]
fn validation_layer_is_active() {
    // Guards the zero-message assertions above against a silently missing layer: an invalid
    // (but harmless) call must be reported. Buffer usage 0 violates
    // VUID-VkBufferCreateInfo-usage-requiredbitmask; drivers ignore the usage of an unbound buffer.
    let Some(ctx) = context() else { return };
    let log = ctx.device().validation_log();
    let info = vk::BufferCreateInfo::default()
        .size(16)
        .usage(vk::BufferUsageFlags::empty());
    // SAFETY (test): deliberately invalid usage flags on an otherwise valid create call; the
    // buffer is destroyed right away.
    unsafe {
        if let Ok(b) = ctx.device().raw().create_buffer(&info, None) {
            ctx.device().raw().destroy_buffer(b, None);
        }
    }
    let messages = log.take();
    assert!(
        messages.iter().any(|m| m.contains("usage")),
        "expected a validation error for usage 0, got {messages:?}"
    );
    assert_clean(&log);
}

#[test]
fn imported_context_leaves_host_objects_alone() {
    // The embedding case: a "host" (here an owned context) lends its device; the imported
    // context evaluates, is dropped, and the host's device must still work.
    with_context(|host| {
        let (lobes, dirs) = random_batch(256, 11);
        let expected = host.eval(&lobes, &dirs).expect("host eval");
        {
            let lent = HostDevice {
                instance: host.device().instance().clone(),
                physical_device: host.device().physical_device(),
                device: host.device().raw().clone(),
                queue_family_index: host.device().queue_family_index(),
                queue: host.device().queue(),
            };
            // The import options are the context's, as given (the environment plays no part).
            let options = ImportOptions {
                staging: Staging::Always,
                workgroup_size: Some(32),
                fence_timeout: Duration::from_secs(5),
                ..Default::default()
            };
            // SAFETY: the handles belong together and outlive `guest` (dropped in this block);
            // nothing else submits to the queue meanwhile.
            let guest = unsafe { Context::import(lent, &options) }.expect("import");
            assert!(!guest.device().is_owned());
            assert_eq!(guest.workgroup_size(), 32);
            assert_eq!(guest.device().staging(), Staging::Always);
            assert_eq!(guest.device().fence_timeout(), Duration::from_secs(5));
            assert_eq!(guest.eval(&lobes, &dirs).expect("guest eval"), expected);
        }
        assert_eq!(
            host.eval(&lobes, &dirs).expect("host eval after guest"),
            expected
        );
    });
}

/// At the edge of the f32 range (`log c` just above `ln f32::MAX` = 88.7228), `exp(e)` alone
/// overflows while `G(v)` is finite: the kernel falls back to `exp(e + ln max(v·z, 0))` as its
/// Rust twin does (found by the `math` fuzz target); beyond the range both give `+∞`.
#[test]
fn eval_holds_at_the_edge_of_the_f32_range() {
    with_context(|ctx| {
        let frame = Frame::new(
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
        )
        .unwrap();
        let (mut lobes, mut dirs) = (Vec::new(), Vec::new());
        for log_c in [88.72284f32, 88.9, 90.0] {
            for z in [0.99f32, 0.5, 1.0] {
                lobes.push(Asg::with_log_amplitude(frame, 0.0, 0.0, log_c).unwrap());
                dirs.push(Vec3::new((1.0 - z * z).sqrt(), 0.0, z));
            }
        }
        let gpu = ctx.eval(&lobes, &dirs).expect("eval");
        let mut finite = 0;
        for ((g, v), got) in lobes.iter().zip(&dirs).zip(&gpu) {
            let want = g.eval(*v);
            let ln = g.cast::<f64>().log_eval(v.cast());
            assert_eq!(
                want.is_finite(),
                ln < f64::from(f32::MAX).ln(),
                "CPU {want} at ln {ln}"
            );
            if want.is_finite() {
                finite += 1;
                assert!((got / want - 1.0).abs() < 1e-4, "GPU {got} vs CPU {want}");
            } else {
                assert_eq!(*got, f32::INFINITY, "GPU {got} where ln G = {ln}");
            }
        }
        assert!(
            finite >= 2,
            "{finite} finite values: the edge is not probed"
        );
    });
}

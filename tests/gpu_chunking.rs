//! Batches larger than one storage-buffer binding may hold: `Context::eval_asg` on 3.2 M lobes
//! (48 B each: 153.6 MB of lobes, more than lavapipe's `maxStorageBufferRange` of 128 MiB) must
//! give bitwise the same f32 values as the same work done in pieces of about 1 M (blocking calls
//! of their own, boundaries not aligned to the library's chunks or the workgroup size), with the
//! process's peak memory bounded and no validation message.
//!
//! Without a Vulkan device the test prints `SKIP: ...` and passes, unless `CI` is set or
//! `ASG_REQUIRE_GPU=1`: then a missing device fails it.
#![cfg(feature = "loader")]

use asg::gpu::GpuAsg;
use asg::math::lobe::asg_eval;
use asg::{Asg, Frame, Vec3};
use common_gpu::{assert_bitwise_equal, context, test_name};

mod common_gpu;

/// Lobes in the big batch.
const N: usize = 3_200_000;
/// Piece size of the reference run: not a multiple of 64 (workgroup) nor of 2^20 (the
/// library's chunk).
const PIECE: usize = 1_000_003;
/// Peak resident memory allowed for the whole test process. The inputs are 154 MB of lobes and
/// 38 MB of directions, the two outputs 13 MB each, the library's chunk buffers 68 MB (lavapipe's
/// device memory is host memory); the rest is the driver, the validation layer and slack.
const PEAK_RSS_LIMIT: u64 = 1 << 30;

/// Peak resident set size of this process in bytes (Linux `VmHWM`), if known.
fn peak_rss() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Deterministic lobes (axes on a golden-angle spiral, bandwidths 0.5..500, amplitudes
/// e^-2..e^2, both handednesses) and directions within a few widths of each axis.
fn batch(n: usize) -> (Vec<Asg<f32>>, Vec<Vec3<f32>>) {
    let mut lobes = Vec::with_capacity(n);
    let mut dirs = Vec::with_capacity(n);
    for i in 0..n {
        let axis = asg::math::vec3::fibonacci_direction(i, n);
        let frame = Frame::from_axis(axis.cast::<f32>().normalize()).expect("unit axis");
        let frame = if i % 2 == 0 {
            frame
        } else {
            Frame::new(frame.x(), -frame.y(), frame.z()).expect("swapped frame")
        };
        let frac = |k: f64| (i as f64 * k).fract() as f32;
        let lambda = 0.5 * 1000f32.powf(frac(0.618_034));
        let mu = 0.5 * 1000f32.powf(frac(0.414_214));
        let lobe = Asg::with_log_amplitude(frame, lambda, mu, frac(0.732_051) * 4.0 - 2.0)
            .expect("valid lobe");
        let (a, b) = (frac(0.236_068) * 4.0 - 2.0, frac(0.317_837) * 4.0 - 2.0);
        let v = frame
            .from_local(Vec3::new(a / lambda.sqrt(), b / mu.sqrt(), 1.0))
            .normalize();
        lobes.push(lobe);
        dirs.push(v);
    }
    (lobes, dirs)
}

#[test]
fn a_batch_larger_than_one_binding_equals_the_same_work_in_pieces() {
    let test = test_name();
    let Some(ctx) = context() else { return };
    let log = ctx.device().validation_log();
    let lobe_bytes = (N * std::mem::size_of::<GpuAsg>()) as u64;
    let range = u64::from(ctx.info().max_storage_buffer_range);
    eprintln!(
        "{test}: device {}, {N} lobes = {lobe_bytes} B of lobes, maxStorageBufferRange {range} B",
        ctx.info().name
    );
    if ctx.info().is_cpu() {
        // On lavapipe the batch must really exceed one binding, or the test proves nothing.
        assert!(
            lobe_bytes > range,
            "{lobe_bytes} B of lobes fit one binding of {range} B: make N larger"
        );
    }

    let (lobes, dirs) = batch(N);
    let whole = ctx.eval(&lobes, &dirs).expect("one blocking call");
    assert_eq!(whole.len(), N);

    let mut pieces = Vec::with_capacity(N);
    for start in (0..N).step_by(PIECE) {
        let end = (start + PIECE).min(N);
        pieces.extend(
            ctx.eval(&lobes[start..end], &dirs[start..end])
                .expect("one piece"),
        );
    }
    assert_eq!(pieces.len(), N);
    assert_bitwise_equal("the whole batch vs the pieces", &whole, &pieces);

    // Not garbage: a sample against the f64 CPU evaluation of the same f32 lobes (relative
    // 1e-4: the exponents here are at most ~10 in size, so f32 errors are ~1e-6), and most
    // values non-zero (in particular across the library's chunk boundaries at multiples of 2^20).
    let mut checked = 0;
    for i in (0..N)
        .step_by(997)
        .chain([(1 << 20) - 1, 1 << 20, 3 << 20, N - 1])
    {
        let want = asg_eval(&lobes[i].cast::<f64>(), dirs[i].cast::<f64>());
        let got = f64::from(whole[i]);
        assert!(
            (got - want).abs() <= 1e-4 * want + 1e-30,
            "element {i}: gpu {got:e} vs cpu {want:e}"
        );
        checked += 1;
    }
    let nonzero = whole.iter().filter(|&&v| v > 0.0).count();
    assert!(nonzero > N * 9 / 10, "only {nonzero} of {N} values are > 0");

    let peak = peak_rss();
    eprintln!(
        "{test}: bitwise equal; {checked} sampled values match the CPU; {nonzero} > 0; peak RSS {}",
        peak.map_or("unknown".into(), |p| format!("{} MiB", p >> 20))
    );
    if let Some(p) = peak {
        assert!(
            p <= PEAK_RSS_LIMIT,
            "peak resident memory {} MiB > {} MiB",
            p >> 20,
            PEAK_RSS_LIMIT >> 20
        );
    }
    let messages = log.messages();
    assert!(messages.is_empty(), "validation:\n{}", messages.join("\n"));
    drop(ctx);
    let messages = log.messages();
    assert!(
        messages.is_empty(),
        "validation (destruction):\n{}",
        messages.join("\n")
    );
}

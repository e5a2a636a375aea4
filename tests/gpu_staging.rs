//! The staging path (device-local buffers reached through upload / readback copies, what a
//! discrete GPU needs) against direct mapping (what lavapipe, UMA and ReBAR GPUs allow): with
//! `Staging::Always` every blocking operator must give bitwise the same results as with
//! `Staging::Auto` on the same inputs, a chunked eval batch included; `Buffer::write` /
//! `Buffer::read` must round-trip through staging at every size; and the validation layer
//! (synchronization validation too, where the layer offers it) must stay silent.
//!
//! On lavapipe `Auto` maps directly (its only memory type is device-local and host-visible), so
//! the two contexts really take the two paths. With `ASG_FORCE_STAGING=1` (or on a GPU without
//! host-visible device memory) both contexts stage, and the comparison still holds.
//!
//! Without a Vulkan device the tests print `SKIP: ...` and pass, unless `CI` is set or
//! `ASG_REQUIRE_GPU=1`: then a missing device fails them.
#![cfg(feature = "loader")]

mod common;
mod common_gpu;

use asg::gpu::{Buffer, Context, ContextOptions, GpuAsg, MemoryUse, Staging};
use asg::math::integral::IntegralMethod;
use asg::math::product::ProductMethod;
use asg::{Asg, Sg, Vec3};
use common::{log_uniform, random_frame, rng, unit_vec};
use common_gpu::{
    assert_bitwise_equal, assert_clean, assert_clean_as, context_with, record_eval, test_name,
};
use rand::Rng;

/// Elements of each operator's batch in the comparison.
const N: usize = 3001;
/// Elements of the chunked eval batch: more than one chunk of 2^20, not a multiple of it.
const N_CHUNKED: usize = (1 << 20) + 4099;

/// A validated context that stages every device-local buffer.
fn staged_context() -> Option<Context> {
    let options = ContextOptions {
        staging: Staging::Always,
        ..Default::default()
    };
    context_with(options)
}

/// Runs `body` on the direct-mapping and the forced-staging context ([`contexts`]; nothing when
/// skipped), then fails the test on any validation message from either.
fn with_contexts(body: impl FnOnce(&Context, &Context)) {
    let Some((direct, staged)) = contexts() else {
        return;
    };
    body(&direct, &staged);
    assert_both_clean(direct, staged);
}

/// No validation message from either context, before and after dropping them.
fn assert_both_clean(direct: Context, staged: Context) {
    let test = test_name();
    let (log_d, log_s) = (
        direct.device().validation_log(),
        staged.device().validation_log(),
    );
    assert_clean_as(&format!("{test} (direct)"), &log_d);
    assert_clean_as(&format!("{test} (staged)"), &log_s);
    drop((direct, staged));
    assert_clean_as(&format!("{test} (direct, after drop)"), &log_d);
    assert_clean_as(&format!("{test} (staged, after drop)"), &log_s);
}

/// The direct-mapping context (`Staging::Auto`) and the forced-staging one, or `None` (skip).
fn contexts() -> Option<(Context, Context)> {
    let test = test_name();
    let direct = context_with(ContextOptions::default())?;
    let staged = staged_context()?;
    assert_eq!(staged.device().staging(), Staging::Always);
    let probe = |ctx: &Context| {
        Buffer::<u32>::storage(ctx, 1, "probe")
            .expect("probe buffer")
            .is_staged()
    };
    assert!(probe(&staged), "Staging::Always must stage");
    let direct_staged = probe(&direct);
    eprintln!(
        "{test}: Auto context {} (device-local memory {:?})",
        if direct_staged {
            "stages too (ASG_FORCE_STAGING or no host-visible device memory)"
        } else {
            "maps directly"
        },
        Buffer::<u32>::storage(&direct, 1, "probe")
            .expect("probe buffer")
            .memory_properties()
    );
    if direct.info().is_cpu() && std::env::var_os("ASG_FORCE_STAGING").is_none() {
        assert!(
            !direct_staged,
            "lavapipe's memory is host-visible: Auto must map it"
        );
    }
    Some((direct, staged))
}

/// Moderate random lobes (bandwidths 0.1..1000, amplitudes 0.1..10, both handednesses), so
/// every operator has a finite answer.
fn lobes(n: usize, seed: u64) -> Vec<Asg<f32>> {
    let r = &mut rng(seed);
    (0..n)
        .map(|_| {
            let f = random_frame(r);
            let f = if r.random_bool(0.5) {
                f
            } else {
                asg::Frame::new(f.x(), -f.y(), f.z()).unwrap()
            };
            Asg::new(
                f,
                log_uniform(r, 0.1, 1e3),
                log_uniform(r, 0.1, 1e3),
                log_uniform(r, 0.1, 10.0),
            )
            .unwrap()
            .cast::<f32>()
        })
        .collect()
}

fn sgs(n: usize, seed: u64) -> Vec<Sg<f32>> {
    let r = &mut rng(seed);
    (0..n)
        .map(|_| {
            Sg::new(
                unit_vec(r),
                log_uniform(r, 0.1, 1e3),
                log_uniform(r, 0.1, 10.0),
            )
            .unwrap()
            .cast::<f32>()
        })
        .collect()
}

/// Directions near each lobe's axis (so most values are not 0).
fn dirs_near(lobes: &[Asg<f32>], seed: u64) -> Vec<Vec3<f32>> {
    let r = &mut rng(seed);
    lobes
        .iter()
        .map(|l| {
            let f = l.frame();
            let (a, b): (f32, f32) = (r.random_range(-2.0..2.0), r.random_range(-2.0..2.0));
            f.from_local(Vec3::new(a / l.lambda().sqrt(), b / l.mu().sqrt(), 1.0))
                .normalize()
        })
        .collect()
}

fn assert_same_values(what: &str, direct: &[f32], staged: &[f32]) {
    assert_bitwise_equal(&format!("{what} (direct vs staged)"), direct, staged);
}

fn assert_same_lobes(what: &str, direct: &[Asg<f32>], staged: &[Asg<f32>]) {
    assert_eq!(direct.len(), staged.len(), "{what}: lengths");
    let bytes = |l: &Asg<f32>| bytemuck::bytes_of(&GpuAsg::from(l)).to_vec();
    let bad: Vec<usize> = (0..direct.len())
        .filter(|&i| bytes(&direct[i]) != bytes(&staged[i]))
        .collect();
    assert!(
        bad.is_empty(),
        "{what}: {} of {} lobes differ; first at {}: {:?} (direct) vs {:?} (staged)",
        bad.len(),
        direct.len(),
        bad[0],
        direct[bad[0]],
        staged[bad[0]]
    );
}

#[test]
fn staged_operators_equal_direct_mapping_bitwise() {
    with_contexts(|direct, staged| {
        let a = lobes(N, 1);
        let b = lobes(N, 2);
        let s = sgs(N, 3);
        let v = dirs_near(&a, 4);

        for ctx in [&direct, &staged] {
            // Not garbage: most eval values near the axes are well above 0.
            let values = ctx.eval(&a, &v).unwrap();
            assert!(values.iter().filter(|&&x| x > 1e-3).count() > N / 2);
        }
        assert_same_values(
            "eval",
            &direct.eval(&a, &v).unwrap(),
            &staged.eval(&a, &v).unwrap(),
        );
        // (The closed forms have no finite value for some of these lobes: exact and simple do.)
        for method in [IntegralMethod::Exact, IntegralMethod::Simple] {
            assert_same_values(
                &format!("integral {}", method.name()),
                &direct.integral(&a, method).unwrap(),
                &staged.integral(&a, method).unwrap(),
            );
        }
        for method in [ProductMethod::Laplace, ProductMethod::Paper] {
            assert_same_lobes(
                &format!("product {method:?}"),
                &direct.product(&a, &b, method).unwrap(),
                &staged.product(&a, &b, method).unwrap(),
            );
            assert_same_values(
                &format!("inner asg-asg {method:?}"),
                &direct
                    .inner_asg_asg(&a, &b, method, IntegralMethod::Exact)
                    .unwrap(),
                &staged
                    .inner_asg_asg(&a, &b, method, IntegralMethod::Exact)
                    .unwrap(),
            );
        }
        assert_same_lobes(
            "convolve",
            &direct.convolve(&a, &s).unwrap(),
            &staged.convolve(&a, &s).unwrap(),
        );
        assert_same_values(
            "inner asg-sg",
            &direct.inner_asg_sg(&a, &s).unwrap(),
            &staged.inner_asg_sg(&a, &s).unwrap(),
        );
        eprintln!(
            "{}: eval, integral, product, inner, convolve: bitwise equal on {N} elements",
            test_name()
        );
    });
}

#[test]
fn staged_chunked_eval_equals_direct_mapping_bitwise() {
    with_contexts(|direct, staged| {
        let a = lobes(N_CHUNKED, 5);
        let v = dirs_near(&a, 6);
        let want = direct.eval(&a, &v).unwrap();
        let got = staged.eval(&a, &v).unwrap();
        assert_same_values("chunked eval", &want, &got);
        // Both chunks hold real values (the second chunk starts at 2^20).
        for range in [0..1 << 20, 1 << 20..N_CHUNKED] {
            let n = range.len();
            let nonzero = got[range].iter().filter(|&&x| x > 1e-3).count();
            assert!(nonzero > n / 2, "only {nonzero} of {n} values > 1e-3");
        }
        eprintln!(
            "{}: bitwise equal on {N_CHUNKED} elements (2 chunks)",
            test_name()
        );
    });
}

#[test]
fn buffer_write_read_round_trip_through_staging() {
    let test = test_name();
    let Some(ctx) = staged_context() else { return };
    let log = ctx.device().validation_log();
    // Host buffers are never staged (they are what staging goes through).
    assert!(!Buffer::<u32>::upload(&ctx, 4, "up").unwrap().is_staged());
    assert!(!Buffer::<u32>::readback(&ctx, 4, "rb").unwrap().is_staged());

    // Small, medium (not a multiple of anything), large (20 MB).
    for n in [1usize, 3, 4099, 5_000_011] {
        let mut buf = Buffer::<u32>::storage(&ctx, n, "round trip").unwrap();
        assert_eq!(buf.memory_use(), MemoryUse::DeviceOnly);
        assert!(buf.is_staged());
        let pattern: Vec<u32> = (0..n as u32)
            .map(|i| i.wrapping_mul(2_654_435_761) ^ 0xA5A5_A5A5)
            .collect();
        buf.write(0, &pattern).unwrap();
        assert_eq!(buf.read(0, n).unwrap(), pattern, "n = {n}: whole buffer");

        // A partial write in the middle, then partial reads across and inside it.
        let (first, count) = (n / 3, (n / 2).max(1).min(n - n / 3));
        let patch: Vec<u32> = (0..count as u32).map(|i| !i).collect();
        buf.write(first, &patch).unwrap();
        let mut want = pattern.clone();
        want[first..first + count].copy_from_slice(&patch);
        assert_eq!(buf.read(0, n).unwrap(), want, "n = {n}: after patch");
        assert_eq!(
            buf.read(first, count).unwrap(),
            patch,
            "n = {n}: the patch alone"
        );
        // Empty reads and writes are no-ops; out-of-range ones are refused.
        buf.write(n, &[]).unwrap();
        assert!(buf.read(n, 0).unwrap().is_empty());
        assert!(buf.write(n, &[1]).is_err());
        assert!(buf.read(n - 1, 2).is_err());
    }
    eprintln!("{test}: round trips at 1, 3, 4099, 5000011 elements");
    assert_clean(&log);
    drop(ctx);
    assert_clean_as(&format!("{test} (after drop)"), &log);
}

#[test]
fn record_eval_on_staged_buffers_needs_no_host_barriers() {
    let test = test_name();
    // The host-engine path on device-local buffers written and read through staging: the staged
    // write ends with a barrier to every later kernel or copy access, and the staged read starts
    // with one after every earlier kernel or copy write, so the host's own submission between
    // them records just the dispatch.
    let Some(ctx) = staged_context() else { return };
    let log = ctx.device().validation_log();
    let n = 1000usize;
    let a = lobes(n, 7);
    let v = dirs_near(&a, 8);
    let whole = ctx.eval(&a, &v).unwrap();

    let recorded = record_eval(&ctx, &a, &v, MemoryUse::DeviceOnly, false);
    assert_same_values("record_eval on staged buffers", &whole, &recorded);
    assert_clean(&log);
    drop(ctx);
    assert_clean_as(&format!("{test} (after drop)"), &log);
}

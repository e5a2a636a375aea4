//! `Context::eval_directions` / `eval_directions_timed` (`glsl/eval_dirs.comp`: few lobes
//! × many structure-of-arrays directions) against the f64 `asg_eval` and, bitwise, against the
//! element-wise `eval_asg`; both staging paths; and the selectable workgroup size
//! (`ContextOptions::workgroup_size`): same values at every size, typed error outside the
//! device's limits. Same skip / require rules and zero-validation-messages rule as
//! tests/gpu_eval.rs (tests/common_gpu).
#![cfg(feature = "loader")]

mod common_gpu;

use asg::gpu::{Context, ContextOptions, Staging};
use asg::math::lobe::asg_eval;
use asg::{Asg, Error, Frame, Vec3};
use common_gpu::{
    assert_clean, context, context_with, eval_bound, gpu_required, log_uniform, unit,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `nl` lobes (bandwidths log-uniform in 1e-3..1e6, log c in -20..20; lobe 0 is the zero lobe
/// when `nl > 2`) and `n` directions: half uniform, half within a few widths of some lobe's axis.
fn batch(nl: usize, n: usize, seed: u64) -> (Vec<Asg<f32>>, Vec<Vec3<f32>>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let lobes64: Vec<Asg<f64>> = (0..nl)
        .map(|i| {
            let z = unit(&mut rng);
            let t = unit(&mut rng);
            let x = (t - z * t.dot(z)).normalize();
            let frame = Frame::new(x, z.cross(x), z).expect("orthonormal");
            let log_c = if i == 0 && nl > 2 {
                f64::NEG_INFINITY
            } else {
                rng.random_range(-20.0..20.0)
            };
            let (l, m) = (
                log_uniform(&mut rng, 1e-3, 1e6),
                log_uniform(&mut rng, 1e-3, 1e6),
            );
            Asg::with_log_amplitude(frame, l, m, log_c).expect("valid lobe")
        })
        .collect();
    let dirs = (0..n)
        .map(|i| {
            let v = if i % 2 == 0 {
                unit(&mut rng)
            } else {
                let g = &lobes64[rng.random_range(0..nl)];
                let a: f64 = rng.random_range(-2.5..2.5);
                let b: f64 = rng.random_range(-2.5..2.5);
                g.frame()
                    .from_local(Vec3::new(a / g.lambda().sqrt(), b / g.mu().sqrt(), 1.0))
                    .normalize()
            };
            v.cast::<f32>()
        })
        .collect();
    (lobes64.iter().map(|g| g.cast::<f32>()).collect(), dirs)
}

/// `eval_directions_timed` checked against f64 and, bitwise, against `eval_asg` with
/// each lobe repeated (the same f32 inputs reach the same `asg_eval`).
fn check(ctx: &Context, lobes: &[Asg<f32>], dirs: &[Vec3<f32>]) -> Vec<f32> {
    let (nl, n) = (lobes.len(), dirs.len());
    let got = ctx
        .eval_directions_timed(lobes, dirs)
        .expect("eval_lobes_directions")
        .value;
    assert_eq!(got.len(), nl * n);
    let mut nonzero = 0;
    for (l, g) in lobes.iter().enumerate() {
        let g64 = g.cast::<f64>();
        let repeated = vec![*g; n];
        let pairwise = ctx.eval(&repeated, dirs).expect("eval_asg");
        for (i, v) in dirs.iter().enumerate() {
            let value = got[l * n + i];
            assert_eq!(
                value.to_bits(),
                pairwise[i].to_bits(),
                "lobe {l} direction {i}: eval_dirs {value:e} vs eval_asg {:e}",
                pairwise[i]
            );
            let want = asg_eval(&g64, v.cast::<f64>());
            nonzero += usize::from(want > 1e-30);
            let err = (f64::from(value) - want).abs();
            let tol = eval_bound(&g64, v.cast::<f64>());
            assert!(
                err <= tol,
                "lobe {l} direction {i}: gpu {value:e} vs f64 {want:e} (|err| {err:e} > {tol:e})"
            );
        }
    }
    assert!(
        nonzero > nl * n / 20,
        "too sparse: {nonzero} non-zero values"
    );
    got
}

#[test]
fn eval_directions_matches_f64_and_elementwise() {
    let Some(ctx) = context() else { return };
    let log = ctx.device().validation_log();
    let (lobes, dirs) = batch(5, 3001, 0xd1_5eed);
    check(&ctx, &lobes, &dirs);
    // The single-lobe form is column 1 of the same call.
    let (one, _) = batch(1, 1, 0xd1_5eed ^ 1);
    let single = ctx
        .eval_directions(&one[..1], &dirs)
        .expect("eval_directions");
    assert_eq!(single, check(&ctx, &one, &dirs));
    // Rejected batches.
    assert!(matches!(
        ctx.eval_directions(&one[..1], &[]),
        Err(Error::Batch(_))
    ));
    assert!(matches!(
        ctx.eval_directions_timed(&[], &dirs),
        Err(Error::Batch(_))
    ));
    assert_clean(&log);
    drop(ctx);
    assert_clean(&log);
}

#[test]
fn eval_directions_staged_equals_mapped() {
    let (lobes, dirs) = batch(3, 2000, 77);
    let Some(mapped) = context() else { return };
    let want = mapped.eval_directions_timed(&lobes, &dirs).unwrap().value;
    assert_clean(&mapped.device().validation_log());
    drop(mapped);
    let staged = context_with(ContextOptions {
        staging: Staging::Always,
        ..Default::default()
    })
    .expect("a device was found above");
    let log = staged.device().validation_log();
    assert_eq!(
        staged.eval_directions_timed(&lobes, &dirs).unwrap().value,
        want
    );
    drop(staged);
    assert_clean(&log);
}

#[test]
fn workgroup_size_changes_no_value() {
    let (lobes, dirs) = batch(2, 1500, 5);
    let pair_lobes: Vec<Asg<f32>> = (0..dirs.len()).map(|i| lobes[i % 2]).collect();
    let mut reference: Option<(Vec<f32>, Vec<f32>)> = None;
    for wg in [None, Some(1), Some(96), Some(1024)] {
        let Some(ctx) = context_with(ContextOptions {
            workgroup_size: wg,
            ..Default::default()
        }) else {
            return;
        };
        let max = ctx.info().max_compute_work_group_invocations;
        if wg.is_some_and(|w| w > max) {
            continue;
        }
        if let Some(w) = wg {
            assert_eq!(ctx.workgroup_size(), w);
        }
        let log = ctx.device().validation_log();
        let pairs = ctx.eval(&pair_lobes, &dirs).unwrap();
        let grid = ctx.eval_directions_timed(&lobes, &dirs).unwrap().value;
        match &reference {
            None => reference = Some((pairs, grid)),
            Some((p, g)) => {
                assert_eq!(&pairs, p, "eval_asg at workgroup size {wg:?}");
                assert_eq!(&grid, g, "eval_dirs at workgroup size {wg:?}");
            }
        }
        drop(ctx);
        assert_clean(&log);
    }
}

#[test]
fn workgroup_size_outside_limits_is_a_typed_error() {
    for wg in [0, u32::MAX] {
        let options = ContextOptions {
            validation: true,
            device: Some(std::env::var("ASG_DEVICE").unwrap_or_else(|_| "lavapipe".into())),
            workgroup_size: Some(wg),
            ..Default::default()
        };
        match Context::with_options(&options) {
            Err(Error::InvalidInput { what, why }) => {
                assert_eq!(what, "workgroup_size");
                assert!(why.contains(&wg.to_string()), "{why}");
            }
            Err(Error::NoDevice(why)) if !gpu_required() => {
                eprintln!("SKIP workgroup_size_outside_limits_is_a_typed_error: {why}");
                return;
            }
            Err(e) => panic!("workgroup size {wg}: expected InvalidInput, got {e}"),
            Ok(_) => panic!("workgroup size {wg} was accepted"),
        }
    }
}

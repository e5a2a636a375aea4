//! Shared setup of the GPU integration tests: a validated context on lavapipe (or `ASG_DEVICE`),
//! the skip/require rule, and the zero-validation-messages assertion (as in tests/gpu_eval.rs).
#![allow(dead_code)]

use asg::gpu::{Context, ContextOptions, ValidationLog};
use asg::Error;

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

/// A validated context on lavapipe (unless `ASG_DEVICE` says otherwise), or `None` (skip).
pub fn context(test: &str) -> Option<Context> {
    context_with(test, ContextOptions::default())
}

/// As [`context`], with `options` for the rest (e.g. `staging`); validation is always on, and
/// the device is lavapipe / `ASG_DEVICE` unless `options.device` names one.
pub fn context_with(test: &str, options: ContextOptions) -> Option<Context> {
    let options = ContextOptions {
        validation: true,
        device: options
            .device
            .clone()
            .or_else(|| Some(std::env::var("ASG_DEVICE").unwrap_or_else(|_| "lavapipe".into()))),
        ..options
    };
    match Context::with_options(&options) {
        Ok(ctx) => {
            eprintln!(
                "{test}: device {} ({:?}, Vulkan {}, staging {:?})",
                ctx.info().name,
                ctx.info().device_type,
                ctx.info().api_version_string(),
                ctx.staging()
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

/// Fails the test if the validation layer reported anything.
pub fn assert_clean(test: &str, log: &ValidationLog) {
    let messages = log.messages();
    assert!(
        messages.is_empty(),
        "{test}: {} validation message(s):\n{}",
        messages.len(),
        messages.join("\n")
    );
}

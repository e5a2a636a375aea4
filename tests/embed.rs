//! The embedding example (`examples/embed.rs`) as a test: a host that loads Vulkan itself, owns
//! instance, device, queue, pool, fence and buffers, imports them into the library, records the
//! library's eval into its own command buffer between its own fill and copy, and destroys the
//! library context before its own objects.
//!
//! Asserts: every value within the f32 error bound of the f64 CPU evaluation of the same f32
//! lobes (no element left at the NaN the host filled in), zero messages from the host's
//! validation messenger (destruction included) when `ASG_VALIDATION=1`, and that the host's
//! device, queue, pool, fence and buffers still work after the library context is dropped.
//!
//! Without a Vulkan device the test prints `SKIP: ...` and passes, unless `CI` is set or
//! `ASG_REQUIRE_GPU=1`: then a missing device fails it.
#![cfg(feature = "loader")]

#[allow(dead_code)] // the example's `main` is not called here
#[path = "../examples/embed.rs"]
mod embed;

mod common_gpu;
use common_gpu::{gpu_required, require_host_validation};

#[test]
fn host_engine_embeds_the_library() {
    let s = match embed::run() {
        Ok(s) => s,
        Err(e) if !gpu_required() && e.downcast_ref::<embed::NoDevice>().is_some() => {
            eprintln!("SKIP host_engine_embeds_the_library: {e} (set CI=true or ASG_REQUIRE_GPU=1 to fail)");
            return;
        }
        Err(e) => panic!("embedding failed: {e:#}"),
    };
    eprintln!(
        "embed: device {}, {} lobes, {} non-zero, worst |err|/bound {:.3}, validation {}",
        s.device, s.lobes, s.nonzero, s.worst_ratio, s.validation
    );
    require_host_validation(s.validation, &s.validation_messages);
    assert_eq!(
        s.out_of_bound, 0,
        "{} of {} values outside the f32 bound (worst |err|/bound {})",
        s.out_of_bound, s.lobes, s.worst_ratio
    );
    assert!(s.worst_ratio <= 1.0);
    assert!(
        s.nonzero > s.lobes / 2,
        "batch too sparse: {} non-zero of {}",
        s.nonzero,
        s.lobes
    );
    assert!(
        s.host_usable_after_drop,
        "the host's objects did not work after the library context was dropped"
    );
}

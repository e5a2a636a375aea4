//! cargo fuzz target `scene`: see [`asg_fuzz::scene`] for what it checks.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Err(why) = asg_fuzz::scene(data) {
        panic!("invariant violated: {why}");
    }
});

//! cargo fuzz target `math`: see [`asg_fuzz::math`] for what it checks.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Err(why) = asg_fuzz::math(data) {
        panic!("invariant violated: {why}");
    }
});

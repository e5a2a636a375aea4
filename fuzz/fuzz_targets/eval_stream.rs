//! cargo fuzz target `eval_stream`: see [`asg_fuzz::eval_stream`] for what it checks.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Err(why) = asg_fuzz::eval_stream(data) {
        panic!("invariant violated: {why}");
    }
});

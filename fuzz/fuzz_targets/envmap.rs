//! cargo fuzz target `envmap`: see [`asg_fuzz::envmap`] for what it checks.
#![no_main]

libfuzzer_sys::fuzz_target!(
    // The loader catches panics of the EXR decoder (a third-party crate) and reports them as
    // errors: that is its contract, so a caught panic is no finding here (libFuzzer's hook would
    // abort on it). A panic that escapes still aborts: libfuzzer-sys checks the unwind itself.
    init: std::panic::set_hook(Box::new(|_| {})),
    |data: &[u8]| {
        if let Err(why) = asg_fuzz::envmap(data) {
            panic!("invariant violated: {why}");
        }
    }
);

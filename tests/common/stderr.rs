//! What the `asg` binary wrote on stderr, for the CLI tests that run it on the GPU.

/// The Vulkan validation messages among `stderr`'s lines (the binary prints each as a
/// `vulkan: ` line, src/main.rs).
pub fn validation_messages(stderr: &str) -> Vec<&str> {
    stderr
        .lines()
        .filter(|l| l.starts_with("vulkan: "))
        .collect()
}

//! The subcommands of the `asg` binary. Each one is a module with its clap arguments and a `run`
//! function; `main.rs` only dispatches.

pub mod bench;
pub mod eval;
pub mod render;

//! `asg`: the command-line tool of the `asg` crate (Anisotropic Spherical Gaussians).
//!
//! - `asg eval`: the JSON Lines interface to every operator (docs/eval.md, "The `asg eval` interface");
//! - `asg render`: render a scene by the ASG method (GPU and CPU) against ground truth;
//! - `asg bench`: error against run time of every operator, method and backend;
//! - `asg sky`: write the built-in environment as EXR;
//! - `asg` with no subcommand: the main job ([`main_job`]), `asg render` on the built-in scene.

#![warn(missing_docs)]
#![deny(unsafe_op_in_unsafe_fn)]
#![warn(clippy::undocumented_unsafe_blocks)]
#![cfg_attr(not(test), warn(clippy::unwrap_used))]

mod cli;

use std::process::ExitCode;

use clap::{CommandFactory, Parser, Subcommand};

/// Anisotropic Spherical Gaussians (Xu et al. 2013): exact math in f64/f32 and bulk evaluation on
/// Vulkan.
#[derive(Parser, Debug)]
#[command(name = "asg", version, about)]
struct Cli {
    /// What to do; with none, the main job runs.
    #[command(subcommand)]
    command: Option<Command>,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
enum Command {
    /// Answer JSON Lines requests on stdin (eval, integral, product, convolve, inner, ...), one
    /// JSON line per request on stdout.
    Eval(cli::eval::EvalArgs),
    /// Render a scene (default: three anisotropic spheres under the built-in sky) by the ASG
    /// method on the Vulkan device and the CPU, against a ground-truth render; write EXR and PNG
    /// images and print a table of error and time.
    Render(cli::render::RenderArgs),
    /// Measure error against run time for every operator, method and backend (CPU f64, CPU
    /// f32, GPU); write a Markdown table (also on stdout), a CSV and a PNG plot.
    Bench(cli::bench::BenchArgs),
    /// Write the built-in environment (sky, sun, bright regions) as a lat-long EXR file.
    Sky {
        /// Output file (.exr); a .png preview is written beside it.
        #[arg(default_value = "sky.exr")]
        path: std::path::PathBuf,
        /// Height in texels (width = 2 × height), 1..=8192.
        #[arg(long, default_value_t = 256,
              value_parser = clap::builder::RangedU64ValueParser::<usize>::new()
                  .range(1..=u64::from(asg::render::scene::MAX_IMAGE_SIDE)))]
        height: usize,
    },
}

/// The main job of `cargo run --release` with no arguments: `asg render` on the built-in
/// default scene (the supplemental's Fig. 4 Ashikhmin–Shirley spheres under the built-in sky),
/// with and without the warp's cross term, images into `out/`, and the table of error and time.
fn main_job() -> anyhow::Result<ExitCode> {
    cli::render::run(&cli::render::RenderArgs::default())?;
    Ok(ExitCode::SUCCESS)
}

/// Runs the chosen subcommand. Errors here are I/O failures (bad requests are answered on stdout).
fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        None => main_job(),
        Some(Command::Render(args)) => {
            cli::render::run(&args)?;
            Ok(ExitCode::SUCCESS)
        }
        Some(Command::Bench(args)) => {
            cli::bench::run(&args)?;
            Ok(ExitCode::SUCCESS)
        }
        Some(Command::Sky { path, height }) => {
            cli::render::write_sky(&path, height)?;
            Ok(ExitCode::SUCCESS)
        }
        Some(Command::Eval(args)) => {
            if let Err(why) = args.mode() {
                let mut cmd = Cli::command();
                cmd.build();
                let kind = clap::error::ErrorKind::ArgumentConflict;
                match cmd.find_subcommand_mut("eval") {
                    Some(eval) => eval.error(kind, why).exit(),
                    None => cmd.error(kind, why).exit(),
                }
            }
            let stdin = std::io::stdin().lock();
            let stdout = std::io::stdout().lock();
            let all_ok = cli::eval::run(&args, stdin, stdout)?;
            Ok(if all_ok {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            })
        }
    }
}

/// The library's diagnostics (the `log` crate) on stderr, warnings and errors: Vulkan validation
/// messages (target `asg::vulkan`) as `vulkan: MESSAGE` lines, which the GPU tests of the CLI
/// look for; anything else as `asg: LEVEL: MESSAGE`.
struct StderrLog;

impl log::Log for StderrLog {
    fn enabled(&self, meta: &log::Metadata<'_>) -> bool {
        meta.level() <= log::Level::Warn
    }
    fn log(&self, record: &log::Record<'_>) {
        if !self.enabled(record.metadata()) {
            return;
        }
        if record.target() == "asg::vulkan" {
            eprintln!("vulkan: {}", record.args());
        } else {
            eprintln!("asg: {}: {}", record.level(), record.args());
        }
    }
    fn flush(&self) {}
}

fn main() -> ExitCode {
    // Only fails if a logger is already set, which nothing here does.
    if log::set_logger(&StderrLog).is_ok() {
        log::set_max_level(log::LevelFilter::Warn);
    }
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            // A reader that went away (`asg eval | head`) is not worth a message.
            let broken_pipe = e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>()
                    .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            });
            if !broken_pipe {
                eprintln!("asg: error: {e:#}");
            }
            ExitCode::from(2)
        }
    }
}

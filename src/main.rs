//! `asg`: the command-line tool of the `asg` crate (Anisotropic Spherical Gaussians).
//!
//! - `asg eval`: the JSON Lines interface to every operator (DESIGN.md, "The `asg eval` interface");
//! - `asg` with no subcommand: the main job ([`main_job`]).

#![warn(missing_docs)]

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
}

/// The main job of `cargo run --release` with no arguments.
///
/// For now it points at `asg eval` and the example requests; the rendering issue replaces it with
/// the default scene's render.
fn main_job() -> anyhow::Result<ExitCode> {
    println!(
        "asg {}: Anisotropic Spherical Gaussians (Xu et al. 2013)\n\n\
         Evaluate every operator through JSON Lines on stdin:\n  \
         asg eval < examples/requests.jsonl\n  \
         cargo run --release -- eval < examples/requests.jsonl\n\n\
         `asg eval --help` lists every op and method; `asg --help` lists the subcommands.",
        env!("CARGO_PKG_VERSION")
    );
    Ok(ExitCode::SUCCESS)
}

/// Runs the chosen subcommand. Errors here are I/O failures (bad requests are answered on stdout).
fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        None => main_job(),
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

fn main() -> ExitCode {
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

//! Replays every file of the fuzz corpus (`fuzz/corpus/<target>/`) through the fuzz targets'
//! own bodies and invariants (`fuzz/src/lib.rs`, included here), on the stable toolchain: CI
//! checks the corpus without nightly or libFuzzer. The `eval_stream` corpus also runs through the
//! GPU backend, which must give the CPU's errors for the lines the request parser rejects.
#![cfg(feature = "cli")]

#[path = "../fuzz/src/lib.rs"]
#[allow(dead_code)]
mod harness;

use std::path::PathBuf;

use anyhow::{ensure, Context, Result};
use asg::gpu::ContextOptions;
use asg::stream::{Evaluator, Mode};

/// The corpus files of `target`, sorted, with their bytes (a target without files fails).
fn corpus(target: &str) -> Result<Vec<(PathBuf, Vec<u8>)>> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz/corpus")
        .join(target);
    let mut files = Vec::new();
    for entry in std::fs::read_dir(&dir).with_context(|| format!("reading {}", dir.display()))? {
        let path = entry?.path();
        if path.is_file() {
            let bytes = std::fs::read(&path)?;
            files.push((path, bytes));
        }
    }
    files.sort();
    ensure!(!files.is_empty(), "no corpus in {}", dir.display());
    Ok(files)
}

/// Runs `body` on every corpus file of `target`; reports every failing file.
fn replay(target: &str, body: fn(&[u8]) -> Result<(), String>) -> Result<()> {
    let files = corpus(target)?;
    let failures: Vec<String> = files
        .iter()
        .filter_map(|(path, bytes)| {
            body(bytes)
                .err()
                .map(|why| format!("{}: {why}", path.display()))
        })
        .collect();
    ensure!(
        failures.is_empty(),
        "{} of {} {target} corpus files fail:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n")
    );
    eprintln!("{target}: {} corpus files replayed", files.len());
    Ok(())
}

/// Every target's corpus through its body: `eval_stream` holds the stream invariants; `scene`
/// and `envmap` load or are rejected, accepted scenes render finite and accepted maps are
/// valid; `math` gives finite answers or typed errors and symmetric products. All four run;
/// every failing target is reported.
#[test]
fn every_corpus_replays_through_its_target() -> Result<()> {
    type Body = fn(&[u8]) -> Result<(), String>;
    let targets: [(&str, Body); 4] = [
        ("eval_stream", harness::eval_stream),
        ("scene", harness::scene),
        ("envmap", harness::envmap),
        ("math", harness::math),
    ];
    let failed: Vec<String> = targets
        .iter()
        .filter_map(|&(target, body)| replay(target, body).err().map(|e| format!("{e:#}")))
        .collect();
    ensure!(failed.is_empty(), "{}", failed.join("\n"));
    Ok(())
}

/// The invariants are not vacuous: a lost, reordered or malformed answer is caught.
#[test]
fn the_stream_invariants_catch_broken_answers() -> Result<()> {
    let input = b"{\"id\":1,\"op\":\"frobnicate\"}\n\n{oops\n";
    let (out, ok) = harness::run_stream(&mut Evaluator::new(Mode::CpuF64), input)
        .map_err(anyhow::Error::msg)?;
    harness::check_stream(input, &out, ok).map_err(anyhow::Error::msg)?;
    let text = String::from_utf8(out)?;
    let lines: Vec<&str> = text.lines().collect();
    let broken = [
        (format!("{}\n", lines[0]), ok),                      // a lost answer
        (format!("{}\n{}\n", lines[1], lines[0]), ok),        // reordered
        (text.clone(), true),                                 // wrong exit status
        (text.replace("\"id\":1,", ""), ok),                  // id not echoed
        (text.replace("line 3", "line 2"), ok),               // wrong line number
        (format!("{text}{{\"value\":1}}\n"), ok),             // an extra answer
        (text.replace("{oops", "{oops\",\"value\":\"1"), ok), // two bodies
    ];
    for (answers, ok) in broken {
        ensure!(
            harness::check_stream(input, answers.as_bytes(), ok).is_err(),
            "not caught: {answers}"
        );
    }
    Ok(())
}

/// Whether a Vulkan device answers; without one the GPU replay is skipped, unless CI or
/// `ASG_REQUIRE_GPU` asks for a device (then it fails).
fn gpu_ready(ev: &mut Evaluator) -> Result<bool> {
    let probe = br#"{"op":"eval","asg":{"x":[1,0,0],"y":[0,1,0],"z":[0,0,1],"lambda":1,"mu":1,"c":1},"v":[0,0,1]}"#;
    let (out, ok) = harness::run_stream(ev, probe).map_err(anyhow::Error::msg)?;
    if ok {
        return Ok(true);
    }
    let required = ["CI", "ASG_REQUIRE_GPU"]
        .iter()
        .any(|v| std::env::var(v).is_ok_and(|s| !matches!(s.trim(), "" | "0" | "false" | "no")));
    let why = String::from_utf8_lossy(&out).into_owned();
    ensure!(!required, "a Vulkan device is required but: {why}");
    eprintln!("SKIP the GPU corpus replay: {why}");
    Ok(false)
}

#[test]
fn eval_stream_corpus_on_the_gpu_gives_the_cpu_request_errors() -> Result<()> {
    let mut gpu = Evaluator::new(Mode::Gpu).with_gpu_options(ContextOptions::default().with_env());
    if !gpu_ready(&mut gpu)? {
        return Ok(());
    }
    let mut cpu = Evaluator::new(Mode::CpuF32);
    let files = corpus("eval_stream")?;
    for (path, bytes) in &files {
        let at = |e: String| anyhow::anyhow!("{}: {e}", path.display());
        let (g, g_ok) = harness::run_stream(&mut gpu, bytes).map_err(at)?;
        let (c, _) = harness::run_stream(&mut cpu, bytes).map_err(at)?;
        harness::check_stream(bytes, &g, g_ok).map_err(at)?;
        harness::check_same_request_errors(bytes, &c, &g).map_err(at)?;
    }
    eprintln!("eval_stream on the GPU: {} corpus files", files.len());
    Ok(())
}

//! Arguments and scene values of `asg render` and `asg sky` are checked before any work: a count
//! of 0 where 0 is meaningless, a huge size (refused with the limit named, never an allocation
//! failure) and an output path that cannot be written each give an error that says so.
#![cfg(feature = "cli")]

use std::process::Command;

use anyhow::{ensure, Context, Result};

/// Runs `asg <args>`; returns the exit code and stderr.
fn asg(args: &[&str]) -> Result<(i32, String)> {
    let out = Command::new(env!("CARGO_BIN_EXE_asg"))
        .args(args)
        .output()
        .context("running asg")?;
    let code = out.status.code().context("killed by a signal")?;
    Ok((code, String::from_utf8_lossy(&out.stderr).into_owned()))
}

/// `asg <args>` fails with exit code 2 and a message holding every one of `words`.
fn refused(args: &[&str], words: &[&str]) -> Result<()> {
    let (code, stderr) = asg(args)?;
    ensure!(code == 2, "asg {args:?}: exit {code}, want 2\n{stderr}");
    for w in words {
        ensure!(stderr.contains(w), "asg {args:?}: no {w:?} in\n{stderr}");
    }
    ensure!(!stderr.contains("panicked"), "asg {args:?}: {stderr}");
    Ok(())
}

fn temp_dir(name: &str) -> Result<std::path::PathBuf> {
    let dir = std::env::temp_dir().join(format!("asg-cli-args-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    Ok(dir)
}

#[test]
fn render_counts_of_zero_are_refused() -> Result<()> {
    refused(
        &["render", "--reference-panels", "0"],
        &["--reference-panels", "1..=128"],
    )?;
    refused(&["render", "--sg-lobes", "0"], &["--sg-lobes", "1..=256"])?;
    refused(&["render", "--width", "0"], &["--width", "1..=8192"])?;
    refused(&["render", "--height", "0"], &["--height", "1..=8192"])
}

#[test]
fn render_huge_values_are_refused_with_the_limit() -> Result<()> {
    refused(&["render", "--reference-panels", "100000"], &["1..=128"])?;
    refused(&["render", "--sg-lobes", "257"], &["1..=256"])?;
    refused(
        &["render", "--width", "1000000", "--height", "1000000"],
        &["1..=8192"],
    )?;
    // A scene file that asks for a 10^6 x 10^6 image is refused by the scene's validation.
    let dir = temp_dir("huge-scene")?;
    let scene = dir.join("huge.json");
    std::fs::write(
        &scene,
        r#"{"camera": {"eye": [0, -5, 0], "target": [0, 0, 0], "up": [0, 0, 1], "fov_deg": 30,
            "width": 1000000, "height": 1000000},
          "materials": [{"specular": [1, 1, 1], "ndf": {"model": "beckmann", "ax": 0.1, "ay": 0.3}}],
          "objects": [{"sphere": {"center": [0, 0, 0], "radius": 1}, "material": 0}]}"#,
    )?;
    let scene = scene.to_string_lossy().into_owned();
    let out = dir.join("out").to_string_lossy().into_owned();
    refused(
        &["render", "--scene", &scene, "--out", &out, "--no-gpu"],
        &["1000000x1000000", "1..=8192"],
    )?;
    // A light so bright that a finite scene would shade to infinity (found by the scene fuzzer).
    let bright = dir.join("bright.json");
    std::fs::write(
        &bright,
        r#"{"camera": {"eye": [0, -5, 0], "target": [0, 0, 0], "up": [0, 0, 1], "fov_deg": 30,
            "width": 8, "height": 8},
          "lights": [{"direction": [0, 0, 1], "radiance": [1e308, 1e308, 1e308]}],
          "materials": [{"specular": [1, 1, 1], "ndf": {"model": "beckmann", "ax": 0.1, "ay": 0.3}}],
          "objects": [{"sphere": {"center": [0, 0, 0], "radius": 1}, "material": 0}]}"#,
    )?;
    let bright = bright.to_string_lossy().into_owned();
    refused(
        &["render", "--scene", &bright, "--out", &out, "--no-gpu"],
        &["light.radiance", "1e6"],
    )?;
    std::fs::remove_dir_all(&dir)?;
    Ok(())
}

#[test]
fn render_output_that_cannot_be_written_says_so_before_rendering() -> Result<()> {
    let dir = temp_dir("unwritable")?;
    let file = dir.join("a-file");
    std::fs::write(&file, b"not a folder")?;
    let out = file.join("images").to_string_lossy().into_owned();
    refused(
        &[
            "render", "--out", &out, "--no-gpu", "--width", "8", "--height", "4",
        ],
        &["cannot create the output folder", &out],
    )?;
    std::fs::remove_dir_all(&dir)?;
    Ok(())
}

#[test]
fn sky_sizes_and_paths_are_checked() -> Result<()> {
    refused(&["sky", "--height", "0"], &["--height", "1..=8192"])?;
    refused(&["sky", "--height", "1000000"], &["1..=8192"])?;
    let dir = temp_dir("sky")?;
    let bad = dir.join("missing-folder").join("sky.exr");
    let bad = bad.to_string_lossy().into_owned();
    refused(&["sky", &bad, "--height", "2"], &["cannot write", &bad])?;
    let good = dir.join("sky.exr").to_string_lossy().into_owned();
    let (code, stderr) = asg(&["sky", &good, "--height", "2"])?;
    ensure!(code == 0, "{stderr}");
    std::fs::remove_dir_all(&dir)?;
    Ok(())
}

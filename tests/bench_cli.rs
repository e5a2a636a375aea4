//! `asg bench` driven as a program: it runs, writes its files, and measures errors against the
//! reference (a deliberately wrong method shows its error). No timing is asserted.
#![cfg(feature = "cli")]

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{ensure, Context, Result};

/// A fresh, empty folder under the system's temporary directory.
fn scratch(name: &str) -> Result<PathBuf> {
    let dir = std::env::temp_dir().join(format!("asg-bench-{}-{name}", std::process::id()));
    if dir.exists() {
        std::fs::remove_dir_all(&dir)?;
    }
    std::fs::create_dir_all(&dir)?;
    Ok(dir)
}

/// Runs `asg bench <args> --out <out>`; returns stdout.
fn bench(args: &[&str], out: &Path) -> Result<String> {
    let o = Command::new(env!("CARGO_BIN_EXE_asg"))
        .arg("bench")
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .context("starting asg bench")?;
    let stdout = String::from_utf8(o.stdout).context("stdout is not UTF-8")?;
    ensure!(
        o.status.success(),
        "asg bench failed ({}):\n{stdout}\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    Ok(stdout)
}

/// Runs `asg bench <args>` once (`--runs 1`) with a method deliberately off by 10 %
/// (`--inject-wrong 1.1`: the integral's `injected` = exact × 1.1, or the shading grid's default
/// method × 1.1), into the fresh folder `name`; returns that folder.
fn bench_injected(name: &str, args: &[&str]) -> Result<PathBuf> {
    let out = scratch(name)?;
    bench(
        &[args, &["--runs", "1", "--inject-wrong", "1.1"]].concat(),
        &out,
    )?;
    Ok(out)
}

/// One parsed CSV row: the key and the numeric columns by name.
struct CsvRow {
    op: String,
    method: String,
    backend: String,
    fields: Vec<(String, String)>,
}

impl CsvRow {
    fn num(&self, name: &str) -> Result<f64> {
        let v = self
            .fields
            .iter()
            .find(|(k, _)| k == name)
            .with_context(|| format!("no column {name}"))?;
        v.1.parse::<f64>()
            .with_context(|| format!("column {name} = {:?} is not a number", v.1))
    }
}

/// The provenance every results file records.
const PROVENANCE: [&str; 4] = ["commit", "device", "command", "date"];

/// A results CSV's text; its `# key: value` provenance lines must name every [`PROVENANCE`] key.
fn read_with_provenance(path: &Path) -> Result<String> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {path:?}"))?;
    let comments: Vec<&str> = text.lines().filter(|l| l.starts_with('#')).collect();
    for key in PROVENANCE {
        ensure!(
            comments.iter().any(|l| l
                .strip_prefix(&format!("# {key}: "))
                .is_some_and(|v| !v.is_empty())),
            "{path:?} records no {key}: {comments:?}"
        );
    }
    Ok(text)
}

/// The CSV's rows, after [`read_with_provenance`].
fn read_csv(path: &Path) -> Result<Vec<CsvRow>> {
    let text = read_with_provenance(path)?;
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<String> = lines
        .next()
        .context("empty CSV")?
        .split(',')
        .map(str::to_owned)
        .collect();
    ensure!(
        header[..3] == ["op", "method", "backend"],
        "header {header:?}"
    );
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            ensure!(
                cells.len() == header.len(),
                "row {l:?}: {} cells",
                cells.len()
            );
            Ok(CsvRow {
                op: cells[0].into(),
                method: cells[1].into(),
                backend: cells[2].into(),
                fields: header
                    .iter()
                    .cloned()
                    .zip(cells.iter().map(|c| c.to_string()))
                    .collect(),
            })
        })
        .collect()
}

/// The operator–method pairs the harness must cover, and whether each has a device kernel.
fn expected() -> Vec<(&'static str, &'static str, bool)> {
    let mut v = vec![("eval", "-", true)];
    for m in ["exact", "closed", "closed-k3", "paper", "refit", "simple"] {
        v.push(("integral", m, true));
    }
    for m in ["laplace", "paper"] {
        v.push(("product", m, true));
    }
    v.push(("convolve", "-", true));
    v.push(("inner asg.sg", "-", true));
    for m in ["laplace+exact", "paper+exact"] {
        v.push(("inner asg.asg", m, true));
    }
    for m in ["full", "no-cross"] {
        v.push(("warp", m, true));
    }
    v
}

/// The plain-loop peers (backend plain-f32 only) of the table's operators.
const PEERS: [&str; 4] = ["eval", "integral", "inner asg.sg", "shading light loop"];

fn gpu_required() -> bool {
    ["CI", "ASG_REQUIRE_GPU"].iter().any(|name| {
        std::env::var(name).is_ok_and(|v| {
            let v = v.trim().to_ascii_lowercase();
            !v.is_empty() && v != "0" && v != "false" && v != "no"
        })
    })
}

#[test]
fn quick_bench_writes_table_csv_and_plot() -> Result<()> {
    let out = scratch("quick")?;
    let stdout = bench(&["--quick"], &out)?;
    let has_gpu = !stdout.contains("GPU rows omitted");
    if !has_gpu {
        ensure!(
            !gpu_required(),
            "CI or ASG_REQUIRE_GPU is set but the bench found no device:\n{stdout}"
        );
        eprintln!("NOTE: no Vulkan device, GPU rows not checked");
    }
    ensure!(
        stdout.contains("| operator | method | backend |"),
        "no table:\n{stdout}"
    );

    let rows = read_csv(&out.join("bench.csv"))?;
    let keys: HashSet<(String, String, String)> = rows
        .iter()
        .map(|r| (r.op.clone(), r.method.clone(), r.backend.clone()))
        .collect();
    ensure!(keys.len() == rows.len(), "duplicate rows");
    for (op, method, on_gpu) in expected() {
        let mut backends = vec!["cpu-f64", "cpu-f32"];
        if on_gpu && has_gpu {
            backends.push("gpu-f32");
        }
        for b in backends {
            ensure!(
                keys.contains(&(op.to_string(), method.to_string(), b.to_string())),
                "no CSV row for {op} / {method} / {b}"
            );
        }
    }
    for op in PEERS {
        ensure!(
            keys.contains(&(
                op.to_string(),
                "plain loop".to_string(),
                "plain-f32".to_string()
            )),
            "no plain-loop peer row for {op}"
        );
        // Every peer workload has a library bulk CPU path.
        ensure!(
            rows.iter()
                .any(|r| r.op == op && r.backend == "cpu-bulk-f32"),
            "no library bulk CPU row for {op}"
        );
    }
    // The bulk eval section: one lobe × many directions and element-wise pairs, each by the
    // plain loop, the library's CPU path and (with a device) the GPU.
    let bulk = [
        |op: &str| op.starts_with("eval 1 lobe × ") && op.ends_with(" dirs"),
        |op: &str| op.starts_with("eval ") && op.ends_with(" pairs"),
    ];
    for is_workload in bulk {
        let mut backends = vec!["plain-f32", "cpu-f32"];
        if has_gpu {
            backends.push("gpu-f32");
        }
        for b in backends {
            ensure!(
                rows.iter().any(|r| is_workload(&r.op) && r.backend == b),
                "no bulk eval row on {b}"
            );
        }
    }
    if !has_gpu {
        ensure!(
            rows.iter().all(|r| r.backend != "gpu-f32"),
            "GPU rows without a device"
        );
    }
    for r in &rows {
        let (samples, failed) = (r.num("samples")?, r.num("failed")?);
        ensure!(
            samples > 0.0 && failed <= samples,
            "{}/{}: counts",
            r.op,
            r.method
        );
        // Every row has some finite answers, and errors that are numbers.
        let med = r.num("median_err")?;
        ensure!(
            med.is_finite() && med >= 0.0,
            "{}/{}/{}: median {med}",
            r.op,
            r.method,
            r.backend
        );
        ensure!(
            r.num("max_err")? >= med,
            "{}/{}: max < median",
            r.op,
            r.method
        );
        ensure!(
            r.num("wall_eps_best")? > 0.0,
            "{}/{}: no throughput",
            r.op,
            r.method
        );
        // GPU rows carry both times: device (timestamps) and end to end (wall).
        if r.backend == "gpu-f32" {
            ensure!(
                r.num("device_eps_best")? > 0.0,
                "{}/{}: no device time",
                r.op,
                r.method
            );
        }
    }
    // The exact integral is exact, the paper's printed F is not (docs/math.md §2.3).
    let err = |op: &str, m: &str| -> Result<f64> {
        rows.iter()
            .find(|r| r.op == op && r.method == m && r.backend == "cpu-f64")
            .context("row")?
            .num("median_err")
    };
    ensure!(err("integral", "exact")? < 1e-5);
    ensure!(err("integral", "paper")? > err("integral", "exact")?);

    let png = std::fs::read(out.join("bench.png"))?;
    ensure!(
        png.starts_with(b"\x89PNG\r\n\x1a\n"),
        "bench.png is not a PNG"
    );
    let md = std::fs::read_to_string(out.join("bench.md"))?;
    ensure!(
        md.contains("| integral | exact | cpu-f64 |"),
        "bench.md lacks rows"
    );
    for key in PROVENANCE {
        ensure!(
            md.contains(&format!("- {key}: `")),
            "bench.md records no {key}"
        );
    }
    ensure!(
        md.contains("- bulk isa: `"),
        "bench.md does not say which instruction set the bulk rows ran on"
    );
    for part in ["Memory bandwidth probe", "| workload | library method |"] {
        ensure!(md.contains(part), "bench.md lacks {part:?}");
    }
    std::fs::remove_dir_all(&out).ok();
    Ok(())
}

/// `--isa` takes only instruction sets of `asg::bulk::Isa`, and says which it knows.
#[test]
fn unknown_instruction_set_is_refused_by_name() -> Result<()> {
    let o = Command::new(env!("CARGO_BIN_EXE_asg"))
        .args(["bench", "--bulk-only", "--isa", "neon"])
        .output()
        .context("starting asg bench")?;
    let stderr = String::from_utf8_lossy(&o.stderr);
    ensure!(!o.status.success(), "--isa neon was accepted");
    ensure!(
        stderr.contains("neon") && stderr.contains("avx2+fma"),
        "the error names neither the value nor the known sets: {stderr}"
    );
    Ok(())
}

/// The harness's errors come from the reference: an integral deliberately off by 10 % measures a
/// median error of 0.1 on every backend, while the exact method's stays small.
#[test]
fn injected_wrong_method_shows_its_error() -> Result<()> {
    let out = bench_injected("inject", &["--no-gpu", "--samples", "10", "--batch", "64"])?;
    let rows = read_csv(&out.join("bench.csv"))?;
    for backend in ["cpu-f64", "cpu-f32"] {
        let row = |m: &str| {
            rows.iter()
                .find(|r| r.op == "integral" && r.method == m && r.backend == backend)
                .with_context(|| format!("no integral/{m}/{backend} row"))
        };
        let wrong = row("injected")?.num("median_err")?;
        ensure!(
            (wrong - 0.1).abs() < 1e-3,
            "{backend}: injected ×1.1 measured {wrong}"
        );
        let exact = row("exact")?.num("median_err")?;
        ensure!(exact < 1e-5, "{backend}: exact measured {exact}");
    }
    std::fs::remove_dir_all(&out).ok();
    Ok(())
}

/// `shading-grid.csv`: its provenance lines, then `(split, method) → (median, p90, max, bias)`.
fn read_grid_csv(path: &Path) -> Result<Vec<(String, String, [f64; 4])>> {
    let text = read_with_provenance(path)?;
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    ensure!(
        lines.next()
            == Some(
                "split,method,count,median,p90,max,bias,ns_per_point_specular,ns_per_point_diffuse"
            ),
        "shading-grid.csv header"
    );
    lines
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            ensure!(c.len() == 9, "row {l:?}");
            let num = |k: usize| c[k].parse::<f64>().with_context(|| format!("{l:?}"));
            Ok((
                c[0].to_string(),
                c[1].to_string(),
                [num(3)?, num(4)?, num(5)?, num(6)?],
            ))
        })
        .collect()
}

/// `asg bench --shading-grid --quick` writes its table, CSVs and plot, and its numbers come
/// from the reference: the default method scaled by 1.1 (`--inject-wrong`) measures a median
/// error of 10 % (+10 % signed), every other method's numbers stay as they were.
#[test]
fn shading_grid_measures_against_the_reference() -> Result<()> {
    let out = scratch("grid")?;
    let stdout = bench(&["--shading-grid", "--quick", "--runs", "1"], &out)?;
    ensure!(stdout.contains("| split |"), "no table:\n{stdout}");
    let md = std::fs::read_to_string(out.join("shading-grid.md"))?;
    for key in PROVENANCE {
        ensure!(
            md.contains(&format!("- {key}: `")),
            "shading-grid.md records no {key}"
        );
    }
    let png = std::fs::read(out.join("shading-grid.png"))?;
    ensure!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "not a PNG");
    let cases = std::fs::read_to_string(out.join("shading-grid-cases.csv"))?;
    ensure!(
        cases.lines().filter(|l| !l.starts_with('#')).count() == 1 + 4 * 63,
        "shading-grid-cases.csv: header and 4 variants of 63 cases"
    );
    let plain = read_grid_csv(&out.join("shading-grid.csv"))?;
    let get = |rows: &[(String, String, [f64; 4])], split: &str, m: &str| {
        rows.iter()
            .find(|r| r.0 == split && r.1 == m)
            .map(|r| r.2)
            .with_context(|| format!("no row {split}/{m}"))
    };
    for m in ["cubature", "paper-peak", "tok24", "paper"] {
        for split in ["all", "ggx", "theta_o 85", "s 1e1"] {
            get(&plain, split, m)?;
        }
    }
    let cubature = get(&plain, "all", "cubature")?;
    ensure!(cubature[0] < 5e-3, "cubature's median {cubature:?}");

    let out2 = bench_injected("grid-inject", &["--shading-grid", "--quick"])?;
    let injected = read_grid_csv(&out2.join("shading-grid.csv"))?;
    let wrong = get(&injected, "all", "cubature")?;
    ensure!(
        (wrong[0] - 0.1).abs() < 5e-3 && (wrong[3] - 0.1).abs() < 5e-3,
        "cubature × 1.1 measured {wrong:?}"
    );
    for m in ["paper-peak", "tok24", "paper"] {
        ensure!(
            get(&injected, "all", m)? == get(&plain, "all", m)?,
            "{m} changed with the injection"
        );
    }
    std::fs::remove_dir_all(&out).ok();
    std::fs::remove_dir_all(&out2).ok();
    Ok(())
}

//! The results of `asg bench`: `bench.md` (also on stdout) and `bench.csv`, each headed by the
//! run's provenance (commit, device, command, date), and the summaries: the peer table (plain
//! loop against the library), the bulk eval against the memory-bandwidth probe, GPU over CPU.

use std::fmt::Write as _;
use std::process::Command;
use std::time::SystemTime;

use super::bulk_rows::BulkRow;
use super::harness::{Backend, Row};
use super::peers::PLAIN;
use super::timing::{Bandwidth, Throughput};

/// Where and how a run was made.
#[derive(Clone, Debug)]
pub struct Provenance {
    /// `git rev-parse HEAD` in the working directory at run time (with a note when the tree
    /// has uncommitted changes to tracked files), or `unknown`.
    pub commit: String,
    /// The Vulkan device (or why there is none).
    pub device: String,
    /// The CPU model and the pool's threads.
    pub cpu: String,
    /// The command line as run.
    pub command: String,
    /// UTC date and time of the start (RFC 3339, `2026-01-31T12:00:00Z`).
    pub date: String,
    /// The instruction set of the bulk CPU rows and how it was picked (runs with such rows).
    pub isa: Option<String>,
}

fn git(args: &[&str]) -> Option<String> {
    let o = Command::new("git").args(args).output().ok()?;
    o.status
        .success()
        .then(|| String::from_utf8_lossy(&o.stdout).trim().to_string())
}

impl Provenance {
    /// Collects the provenance of this run.
    pub fn collect(device: String, threads: usize) -> Self {
        let commit = match git(&["rev-parse", "HEAD"]) {
            Some(c) => match git(&["status", "--porcelain", "--untracked-files=no"]) {
                Some(s) if !s.is_empty() => format!("{c} (with uncommitted changes)"),
                _ => c,
            },
            None => "unknown".into(),
        };
        let model = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split(':').nth(1))
                    .map(|m| m.trim().to_string())
            })
            .unwrap_or_else(|| "unknown CPU".into());
        let command = std::env::args()
            .map(|a| if a.contains(' ') { format!("'{a}'") } else { a })
            .collect::<Vec<_>>()
            .join(" ");
        Self {
            commit,
            device,
            cpu: format!("{model}, {threads} threads"),
            command,
            date: humantime::format_rfc3339_seconds(SystemTime::now()).to_string(),
            isa: None,
        }
    }

    /// The same, recording the bulk rows' instruction set.
    pub fn with_isa(self, isa: String) -> Self {
        Self {
            isa: Some(isa),
            ..self
        }
    }

    /// `(key, value)` pairs, in the order written.
    pub fn fields(&self) -> Vec<(&'static str, &str)> {
        let mut f = vec![
            ("commit", self.commit.as_str()),
            ("device", &self.device),
            ("cpu", &self.cpu),
        ];
        f.extend(self.isa.as_deref().map(|i| ("bulk isa", i)));
        f.extend([("command", self.command.as_str()), ("date", &self.date)]);
        f
    }
}

/// What the time columns include (written under every table).
pub const TIME_COLUMNS: &str = "\
Time columns. **wall**: CPU rows (cpu-f64, cpu-f32, plain-f32) = one pass over the batch on the \
warm thread pool (rayon, every core, started and warmed before the first row) writing into an \
output allocated before timing; shading cpu-f64 = `render_cpu`, which spawns its own scoped \
threads per image; GPU rows = the blocking call end to end: packing into the device layout, \
upload, dispatch, wait, readback and unpacking (the inputs are already split into the call's \
slices). **device**: GPU rows only, the device timestamps around the dispatches (no host work, \
no transfers but what the queue overlaps with them). Best of the timed runs after one untimed \
warm-up; `ns/elem` is 1e9 / the best of device time where there is one, else wall.\n";

fn fmt_err(x: f64) -> String {
    if x.is_nan() {
        "—".into()
    } else {
        format!("{x:.2e}")
    }
}

fn fmt_rate(t: Option<Throughput>) -> String {
    t.map_or("—".into(), |t| format!("{:.3}", t.best / 1e6))
}

fn fmt_ratio(x: Option<f64>) -> String {
    x.map_or("—".into(), |x| format!("{x:.2}"))
}

/// The provenance as a Markdown list.
pub fn provenance_md(p: &Provenance) -> String {
    p.fields()
        .iter()
        .map(|(k, v)| format!("- {k}: `{v}`\n"))
        .collect()
}

/// The provenance as the CSV's `# key: value` lines.
pub fn provenance_csv(p: &Provenance) -> String {
    p.fields()
        .iter()
        .map(|(k, v)| format!("# {k}: {v}\n"))
        .collect()
}

/// A Markdown table: `header`, then one line per row of `cells` (a `|` in a cell becomes `/`).
pub fn md_table(header: &[&str], cells: &[Vec<String>]) -> String {
    let line = |cells: Vec<String>| format!("| {} |\n", cells.join(" | "));
    let mut s = line(header.iter().map(|h| h.to_string()).collect());
    s += &line(vec!["---".into(); header.len()]);
    for row in cells {
        s += &line(row.iter().map(|c| c.replace('|', "/")).collect());
    }
    s
}

/// A CSV: `# key: value` provenance lines, `header`, one record per row of `cells` (fields
/// quoted where RFC 4180 needs it).
pub fn csv_table(p: &Provenance, header: &[&str], cells: &[Vec<String>]) -> String {
    let mut w = csv::Writer::from_writer(Vec::new());
    // Writing into a Vec<u8> cannot fail.
    w.write_record(header).expect("CSV into memory");
    for row in cells {
        w.write_record(row).expect("CSV into memory");
    }
    let body = w.into_inner().expect("CSV into memory");
    provenance_csv(p) + &String::from_utf8_lossy(&body)
}

/// The Markdown table of the rows.
pub fn markdown(rows: &[Row]) -> String {
    let mut s = String::from(
        "| operator | method | backend | n | fail | median err | max err | Melem/s wall | Melem/s device | ns/elem |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let mut cells = key_cells(r);
        cells.extend([
            fmt_err(r.median_err),
            fmt_err(r.max_err),
            fmt_rate(r.wall),
            fmt_rate(r.device),
            r.ns_per_element().map_or("—".into(), |x| format!("{x:.1}")),
        ]);
        let _ = writeln!(s, "| {} |", cells.join(" | "));
    }
    s
}

/// The cells both the table and the CSV start a row with: what was measured, on how many
/// inputs, how many failed.
fn key_cells(r: &Row) -> Vec<String> {
    vec![
        r.op.clone(),
        r.method.clone(),
        r.backend.name().into(),
        r.samples.to_string(),
        r.failed.to_string(),
    ]
}

/// The columns of `bench.csv`, in order ([`csv`] writes them, the plot reads them back).
pub const CSV_HEADER: [&str; 13] = [
    "op",
    "method",
    "backend",
    "samples",
    "failed",
    "median_err",
    "max_err",
    "batch",
    "wall_eps_best",
    "wall_eps_median",
    "device_eps_best",
    "device_eps_median",
    "ns_per_elem",
];

/// The CSV: `# key: value` provenance lines, the header, one line per row (fields quoted where
/// RFC 4180 needs it).
pub fn csv(p: &Provenance, rows: &[Row]) -> String {
    let opt = |x: Option<f64>| x.map_or(String::new(), |x| format!("{x:e}"));
    let cells: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            let mut cells = key_cells(r);
            cells.extend([
                format!("{:e}", r.median_err),
                format!("{:e}", r.max_err),
                r.batch.to_string(),
                opt(r.wall.map(|t| t.best)),
                opt(r.wall.map(|t| t.median)),
                opt(r.device.map(|t| t.best)),
                opt(r.device.map(|t| t.median)),
                opt(r.ns_per_element()),
            ]);
            cells
        })
        .collect();
    csv_table(p, &CSV_HEADER, &cells)
}

fn find<'a>(rows: &'a [Row], op: &str, method: &str, b: Backend) -> Option<&'a Row> {
    rows.iter()
        .find(|r| r.op == op && r.method == method && r.backend == b)
}

fn best(t: Option<Throughput>) -> Option<f64> {
    t.map(|t| t.best)
}

/// The peer table: for every workload with a plain-loop row, each library method beside it.
pub fn peers(rows: &[Row]) -> String {
    let mut s = String::from(
        "| workload | library method | plain loop Melem/s (err) | library CPU f32 | library bulk CPU | GPU device | GPU end to end | CPU / plain | bulk / plain | GPU device / plain | GPU e2e / plain | library err |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for plain in rows.iter().filter(|r| r.backend == Backend::Plain) {
        let methods = rows
            .iter()
            .filter(|r| r.op == plain.op && r.backend == Backend::CpuF32 && r.method != PLAIN);
        for lib in methods {
            let p = best(plain.wall);
            let ratio = |x: Option<f64>| x.zip(p).map(|(x, p)| x / p);
            let bulk =
                find(rows, &lib.op, &lib.method, Backend::CpuBulk).and_then(|r| best(r.wall));
            let gpu = find(rows, &lib.op, &lib.method, Backend::Gpu);
            let (dev, e2e) = (
                gpu.and_then(|g| best(g.device)),
                gpu.and_then(|g| best(g.wall)),
            );
            let m = |x: Option<f64>| x.map_or("—".into(), |x| format!("{:.1}", x / 1e6));
            let _ = writeln!(
                s,
                "| {} | {} | {} ({}) | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                plain.op,
                lib.method,
                m(p),
                fmt_err(plain.median_err),
                m(best(lib.wall)),
                m(bulk),
                m(dev),
                m(e2e),
                fmt_ratio(ratio(best(lib.wall))),
                fmt_ratio(ratio(bulk)),
                fmt_ratio(ratio(dev)),
                fmt_ratio(ratio(e2e)),
                fmt_err(lib.median_err),
            );
        }
    }
    s
}

/// The bulk eval rows against the bandwidth probe.
pub fn bandwidth(bw: &Bandwidth, bulk: &[BulkRow]) -> String {
    let mut s = format!(
        "Memory bandwidth probe (copy of {} MiB, read + write counted, best run): {:.2} GB/s on \
         one thread, **{:.2} GB/s on all threads** (the roofline below).\n\n\
         | workload | method | backend | B/value | M values/s (best) | GB/s | % of the all-thread probe |\n\
         |---|---|---|---|---|---|---|\n",
        bw.bytes >> 20,
        bw.one_thread / 1e9,
        bw.all_threads / 1e9
    );
    for b in bulk {
        let r = &b.row;
        let cols: Vec<(&str, Option<Throughput>)> = match r.backend {
            Backend::Gpu => vec![("gpu device", r.device), ("gpu end to end", r.wall)],
            other => vec![(other.name(), r.wall)],
        };
        for (label, t) in cols {
            let gbs = t.map(|t| t.best * b.bytes_per_value as f64 / 1e9);
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} |",
                r.op,
                r.method,
                label,
                b.bytes_per_value,
                t.map_or("—".into(), |t| format!("{:.0}", t.best / 1e6)),
                gbs.map_or("—".into(), |g| format!("{g:.2}")),
                gbs.map_or("—".into(), |g| format!(
                    "{:.1}",
                    100.0 * g * 1e9 / bw.all_threads
                )),
            );
        }
    }
    s
}

/// GPU over CPU-f32 throughput per kernel (shading: over the f64 CPU twin), device and end to
/// end.
pub fn gpu_over_cpu(rows: &[Row]) -> String {
    let mut s = String::from(
        "| operator | method | GPU device / CPU | GPU end to end / CPU |\n|---|---|---|---|\n",
    );
    for g in rows.iter().filter(|r| r.backend == Backend::Gpu) {
        let cpu = find(rows, &g.op, &g.method, Backend::CpuF32)
            .or_else(|| find(rows, &g.op, &g.method, Backend::CpuF64))
            .and_then(|c| best(c.wall));
        let r = |x: Option<f64>| fmt_ratio(x.zip(cpu).map(|(x, c)| x / c));
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            g.op,
            g.method,
            r(best(g.device)),
            r(best(g.wall))
        );
    }
    s
}

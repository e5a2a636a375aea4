//! The `asg eval` stream (docs/eval.md): JSON Lines requests in, one JSON answer line per
//! request out, in input order (feature `eval`; the GPU backend also needs `gpu`).
//!
//! Each non-blank line of the input is one request; each gets exactly one answer line:
//! `{"value":F}`, `{"asg":ASG}`, `{"asgs":[ASG,..]}` or `{"error":"line N: <what and why>"}`,
//! echoing the request's `"id"` when it has one. A bad line never stops the stream; the result
//! says whether every line was answered without error.
//!
//! Three stages, one module each, so that a bulk backend slots in between them:
//! 1. [`request`]: bytes → JSON → a validated [`Request`] of library types in the working
//!    precision (serde-derived, every error naming its field);
//! 2. [`dispatch`]: [`dispatch::compute`] (the CPU backend, one request at a time, streamed) or
//!    [`dispatch::gpu_batch`] (the GPU backend: the lines are read in windows ([`Window`]: at
//!    most so many lines and bytes), a window's requests are grouped by op and method
//!    ([`dispatch::BatchKey`]), one bulk call per group on one Vulkan context, and the window's
//!    answers are written before the next window is read);
//! 3. [`answer`]: an [`Answer`] (or error) → one JSON line.
//!
//! A panic inside a stage (a bug: nothing here is meant to panic) is caught per line (per batch
//! on the GPU) and answered `{"error":"line N: internal error: …"}`; the stream goes on.
//!
//! ```
//! use asg::stream::{Evaluator, Mode};
//! let input = br#"{"id":1,"op":"integral","asg":{"x":[1,0,0],"y":[0,1,0],"z":[0,0,1],"lambda":4,"mu":1,"c":1}}
//! {"op":"eval","v":[1,0,0]}
//! "#;
//! let mut out = Vec::new();
//! let all_ok = Evaluator::new(Mode::CpuF64).run(&input[..], &mut out)?;
//! let text = String::from_utf8(out)?;
//! let lines: Vec<&str> = text.lines().collect();
//! assert!(lines[0].starts_with(r#"{"id":1,"value":"#));
//! assert!(lines[1].starts_with(r#"{"error":"line 2: missing field \"asg\""#));
//! assert!(!all_ok);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod answer;
mod catalog;
pub mod dispatch;
mod fields;
pub mod request;
#[cfg(feature = "render")]
pub mod shade;

use std::io::{self, BufRead, BufReader, Read, Write};
use std::panic::{catch_unwind, AssertUnwindSafe};

use crate::math::Real;

pub use answer::{Answer, Lobe, Precision};
pub use catalog::{known_ops, OpInfo, ASG_SHAPE, OPS, SG_SHAPE};
pub use fields::Method;
pub use request::{parse_line, Parsed, Request};

/// Which backend answers, in which precision.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// The CPU backend in f32: inputs are validated after rounding to f32.
    CpuF32,
    /// The CPU backend in f64 (the reference precision).
    CpuF64,
    /// The GPU backend (f32): reads the input in windows ([`Window`]), batches the requests of
    /// each op within a window.
    #[cfg(feature = "gpu")]
    Gpu,
}

/// How many requests the GPU backend batches at once: a window ends after `lines` lines or once
/// its lines hold `bytes` bytes, whichever comes first (and at the end of the input); its
/// answers are written, in input order, before the next window is read. Memory is bounded by
/// the window, not by the stream; the answers are the same whatever the window (the kernels
/// are element-wise).
///
/// ```
/// let w = asg::stream::Window::default();
/// assert_eq!((w.lines, w.bytes), (65_536, 16 << 20));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Window {
    /// The most lines (blank ones included) in one window, at least 1.
    pub lines: usize,
    /// The most bytes of input lines in one window (a window holds at least one line).
    pub bytes: usize,
}

impl Default for Window {
    /// 65,536 lines or 16 MiB: about 30 MB resident on top of the Vulkan context, and batches
    /// large enough that the dispatches' fixed cost is small.
    fn default() -> Self {
        Self {
            lines: 65_536,
            bytes: 16 << 20,
        }
    }
}

/// Runs streams in one [`Mode`]; the GPU backend's Vulkan context is made on first need and kept
/// for later streams.
pub struct Evaluator {
    mode: Mode,
    window: Window,
    #[cfg(feature = "gpu")]
    gpu_options: crate::gpu::ContextOptions,
    #[cfg(feature = "gpu")]
    gpu: Option<Result<crate::gpu::Context, String>>,
}

impl Evaluator {
    /// An evaluator in `mode` (no device is touched yet), with the default [`Window`] and, for
    /// the GPU backend, a context of the default [`crate::gpu::ContextOptions`].
    pub fn new(mode: Mode) -> Self {
        Self {
            mode,
            window: Window::default(),
            #[cfg(feature = "gpu")]
            gpu_options: crate::gpu::ContextOptions::default(),
            #[cfg(feature = "gpu")]
            gpu: None,
        }
    }

    /// The same evaluator with the GPU backend's batching window `window` (the CPU backend
    /// answers one line at a time and ignores it).
    ///
    /// ```
    /// use asg::stream::{Evaluator, Mode, Window};
    /// let e = Evaluator::new(Mode::CpuF64).with_window(Window { lines: 1000, bytes: 1 << 20 });
    /// assert_eq!(e.window().lines, 1000);
    /// ```
    pub fn with_window(mut self, window: Window) -> Self {
        self.window = Window {
            lines: window.lines.max(1),
            bytes: window.bytes.max(1),
        };
        self
    }

    /// The GPU backend's batching window.
    pub fn window(&self) -> Window {
        self.window
    }

    /// The same evaluator, its GPU context (made on first need) created with `options` (e.g.
    /// `ContextOptions::default().with_env()`, as `asg eval` does).
    ///
    /// ```
    /// use asg::stream::{Evaluator, Mode};
    /// use asg::gpu::ContextOptions;
    /// let options = ContextOptions { device: Some("lavapipe".into()), ..Default::default() };
    /// let e = Evaluator::new(Mode::Gpu).with_gpu_options(options);
    /// # let _ = e;
    /// ```
    #[cfg(feature = "gpu")]
    pub fn with_gpu_options(mut self, options: crate::gpu::ContextOptions) -> Self {
        self.gpu_options = options;
        self
    }

    /// Answers every request of `input` on `output`. Returns whether every line was answered
    /// without error; `Err` only when reading or writing fails.
    pub fn run(&mut self, input: impl Read, mut output: impl Write) -> io::Result<bool> {
        let mut reader = BufReader::new(input);
        match self.mode {
            Mode::CpuF32 => stream_cpu::<f32>(&mut reader, &mut output, dispatch::compute),
            Mode::CpuF64 => stream_cpu::<f64>(&mut reader, &mut output, dispatch::compute),
            #[cfg(feature = "gpu")]
            Mode::Gpu => {
                let options = &self.gpu_options;
                let make = || gpu::context(options);
                gpu::stream(&mut self.gpu, &make, self.window, &mut reader, &mut output)
            }
        }
    }
}

pub use request::is_blank;

/// Reads the next line into `buf` without its line ending; `false` at the end of input.
fn next_line(reader: &mut impl BufRead, buf: &mut Vec<u8>) -> io::Result<bool> {
    buf.clear();
    let n = reader
        .read_until(b'\n', buf)
        .map_err(|e| io::Error::new(e.kind(), format!("reading requests: {e}")))?;
    while matches!(buf.last(), Some(b'\n' | b'\r')) {
        buf.pop();
    }
    Ok(n > 0)
}

fn write_line(output: &mut impl Write, text: &str) -> io::Result<()> {
    writeln!(output, "{text}")
        .map_err(|e| io::Error::new(e.kind(), format!("writing answers: {e}")))
}

fn flush(output: &mut impl Write) -> io::Result<()> {
    output
        .flush()
        .map_err(|e| io::Error::new(e.kind(), format!("writing answers: {e}")))
}

/// Runs `f`, turning a panic into the error `internal error: <its message>` (the last guard).
pub fn guarded<R>(f: impl FnOnce() -> Result<R, String>) -> Result<R, String> {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|payload| {
        let what = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic without a message".into());
        Err(format!(
            "internal error: {what} (a bug in asg: please report this line)"
        ))
    })
}

/// Parses line `number` under the guard; `None` if blank.
fn parse<T: Real>(number: usize, bytes: &[u8]) -> Option<(usize, Parsed<T>)> {
    match guarded(|| Ok(parse_line::<T>(bytes))) {
        Ok(parsed) => parsed.map(|p| (number, p)),
        Err(why) => Some((number, Parsed::error(why))),
    }
}

/// The CPU backend: streams, one answer per request, computed by `compute` under the guard;
/// flushes whenever no more input is buffered, so an interactive caller sees each answer as soon
/// as its request is complete.
fn stream_cpu<T: Real>(
    reader: &mut BufReader<impl Read>,
    output: &mut impl Write,
    compute: impl Fn(&Request<T>) -> Result<Answer, String>,
) -> io::Result<bool> {
    let mut all_ok = true;
    let mut buf = Vec::new();
    let mut number = 0;
    while next_line(reader, &mut buf)? {
        number += 1;
        if let Some((line, Parsed { id, request })) = parse::<T>(number, &buf) {
            let answer = request.and_then(|r| guarded(|| compute(&r)));
            let (text, ok) = answer::render(line, id.as_ref(), answer, Precision::of::<T>());
            all_ok &= ok;
            write_line(output, &text)?;
        }
        if reader.buffer().is_empty() {
            flush(output)?;
        }
    }
    flush(output)?;
    Ok(all_ok)
}

#[cfg(feature = "gpu")]
mod gpu {
    //! The GPU backend's stream: read a window, validate in f32, batch, answer in input order.

    use super::*;
    use crate::gpu::{Context, ContextOptions};
    use dispatch::{gpu_batch, BatchKey};

    /// Answers `reader` a [`Window`] at a time ([`window`]), writing and flushing each window's
    /// answers before the next one is read. The Vulkan context is made by `make` (once, and only
    /// if some line is a valid request of an op with a kernel).
    pub(super) fn stream(
        ctx: &mut Option<Result<Context, String>>,
        make: &dyn Fn() -> Result<Context, String>,
        limits: Window,
        reader: &mut BufReader<impl Read>,
        output: &mut impl Write,
    ) -> io::Result<bool> {
        let mut all_ok = true;
        let mut buf = Vec::new();
        let mut number = 0;
        let mut lines: Vec<(usize, Parsed<f32>)> = Vec::new();
        loop {
            lines.clear();
            let (mut count, mut bytes, mut more) = (0, 0, true);
            while count < limits.lines && bytes < limits.bytes {
                more = next_line(reader, &mut buf)?;
                if !more {
                    break;
                }
                number += 1;
                count += 1;
                bytes += buf.len() + 1;
                lines.extend(parse::<f32>(number, &buf));
            }
            all_ok &= window(ctx, make, &lines, output)?;
            if !more {
                return Ok(all_ok);
            }
        }
    }

    /// Answers one window: runs one [`gpu_batch`] per [`BatchKey`] (in order of first
    /// appearance), then writes the answers in input order and flushes. Without a device every
    /// request of an op with a kernel is answered with an error saying what to install.
    fn window(
        ctx: &mut Option<Result<Context, String>>,
        make: &dyn Fn() -> Result<Context, String>,
        lines: &[(usize, Parsed<f32>)],
        output: &mut impl Write,
    ) -> io::Result<bool> {
        let mut answers: Vec<Result<Answer, String>> = lines
            .iter()
            .map(|(_, p)| match &p.request {
                Ok(_) => Err("internal error: request was not answered".into()),
                Err(e) => Err(e.clone()),
            })
            .collect();
        // Batches in order of first appearance; each holds the indices of its requests.
        let mut batches: Vec<(BatchKey, Vec<usize>)> = Vec::new();
        for (i, (_, p)) in lines.iter().enumerate() {
            if let Ok(r) = &p.request {
                let key = BatchKey::of(r);
                match batches.iter_mut().find(|(k, _)| *k == key) {
                    Some((_, idx)) => idx.push(i),
                    None => batches.push((key, vec![i])),
                }
            }
        }
        for (key, idx) in batches {
            let jobs: Vec<&Request<f32>> = idx
                .iter()
                .filter_map(|&i| lines[i].1.request.as_ref().ok())
                .collect();
            let results = if let Some(why) = key.refusal() {
                vec![Err(why); jobs.len()]
            } else {
                match ctx.get_or_insert_with(make) {
                    Ok(ctx) => guarded(|| Ok(gpu_batch(ctx, key, &jobs)))
                        .unwrap_or_else(|why| vec![Err(why); jobs.len()]),
                    Err(why) => vec![Err(why.clone()); jobs.len()],
                }
            };
            for (k, i) in idx.into_iter().enumerate() {
                answers[i] = results.get(k).cloned().unwrap_or_else(|| {
                    Err("internal error: the GPU batch returned no answer for this request".into())
                });
            }
        }
        let mut all_ok = true;
        for ((line, p), answer) in lines.iter().zip(answers) {
            let (text, ok) = answer::render(*line, p.id.as_ref(), answer, Precision::F32);
            all_ok &= ok;
            write_line(output, &text)?;
        }
        flush(output)?;
        Ok(all_ok)
    }

    /// The Vulkan context for the GPU backend, made with `options`, or the answer every GPU
    /// request gets without one: what failed and what to install.
    pub(super) fn context(options: &ContextOptions) -> Result<Context, String> {
        Context::with_options(options).map_err(|e| match e {
            // These already say what to install.
            crate::Error::NoDevice(why) => format!("the GPU backend has no Vulkan device: {why}"),
            other => format!(
                "the GPU backend could not create its Vulkan context: {other}; if no Vulkan \
                 driver is installed, {}",
                crate::gpu::INSTALL_HINT
            ),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str =
        r#"{"op":"integral","asg":{"x":[1,0,0],"y":[0,1,0],"z":[0,0,1],"lambda":4,"mu":1,"c":1}}"#;

    /// The last guard: an operator that panics (here a hook standing in for a bug in `eval`)
    /// gives its line an internal error, and the lines after it are answered.
    #[test]
    fn a_panicking_operator_becomes_an_internal_error_and_the_stream_goes_on() {
        let input = format!(
            "{GOOD}\n{}\n{GOOD}\n",
            r#"{"id":"boom","op":"eval","asg":{"x":[1,0,0],"y":[0,1,0],"z":[0,0,1],"lambda":4,"mu":1,"c":1},"v":[0,0,1]}"#
        );
        let compute = |r: &Request<f64>| match r {
            Request::Eval { .. } => panic!("injected operator panic"),
            other => dispatch::compute(other),
        };
        let mut out = Vec::new();
        let ok = stream_cpu(&mut BufReader::new(input.as_bytes()), &mut out, compute)
            .expect("in-memory I/O");
        let text = String::from_utf8(out).expect("UTF-8");
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3, "{text}");
        assert!(lines[0].starts_with(r#"{"value":"#), "{}", lines[0]);
        assert!(
            lines[1].starts_with(
                r#"{"id":"boom","error":"line 2: internal error: injected operator panic"#
            ),
            "{}",
            lines[1]
        );
        assert!(lines[2].starts_with(r#"{"value":"#), "{}", lines[2]);
        assert!(!ok);
    }

    /// A panic payload that is a `String` (from `panic!("{}", ..)`) keeps its text too.
    #[test]
    fn the_guard_keeps_formatted_panic_messages() {
        let r: Result<(), String> = guarded(|| panic!("{} lobes", 3));
        assert!(r.unwrap_err().starts_with("internal error: 3 lobes"));
        assert_eq!(guarded(|| Ok::<_, String>(5)), Ok(5));
    }

    /// Every op of the help table is an op the parser knows.
    #[test]
    fn every_listed_op_parses_as_an_op() {
        // `shade` is listed always but parsed only with the `render` feature (its material).
        for op in OPS
            .iter()
            .filter(|o| cfg!(feature = "render") || o.name != "shade")
        {
            let line = format!(r#"{{"op":"{}"}}"#, op.name);
            let parsed = parse_line::<f64>(line.as_bytes()).expect("not blank");
            let why = parsed.request.expect_err("no fields");
            assert!(!why.contains("unknown op"), "{}: {why}", op.name);
        }
    }
}

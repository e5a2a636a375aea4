//! `asg eval`: the command-line face of [`asg::eval`] (docs/eval.md): flags, `--help`, and the
//! run on stdin and stdout. Parsing, dispatch and answer writing live in the library
//! (`asg::stream::{request, dispatch, answer}`), where the fuzz targets call the same stream.

use std::fmt::Write as _;
use std::io::{Read, Write};

use anyhow::Context as _;
use asg::gpu::ContextOptions;
use asg::math::frame::FRAME_TOLERANCE;
use asg::math::inner::InnerSgMethod;
use asg::math::integral::{IntegralMethod, HYBRID_MU, K3};
use asg::math::ndf::NdfModel;
use asg::math::product::ProductMethod;
use asg::math::warp::WarpMethod;
use asg::render::method::ShadingMethod;
use asg::stream::{Evaluator, Method, Mode, Window, OPS};

/// Which implementation answers the requests.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Backend {
    /// Pure-Rust math on the CPU, one request at a time (answers stream as lines arrive).
    Cpu,
    /// Bulk Vulkan dispatches, f32: reads stdin in windows (--window-lines, --window-bytes),
    /// batches the requests of each op within a window, answers a window before reading the next.
    Gpu,
}

/// The floating-point type the CPU backend computes in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Precision {
    /// Single precision (what the device computes in): inputs are validated after rounding to f32.
    F32,
    /// Double precision (the reference precision).
    F64,
}

/// Arguments of `asg eval`.
#[derive(clap::Args, Debug, Clone)]
#[command(after_help = help_text())]
pub struct EvalArgs {
    /// Which implementation answers.
    #[arg(long, value_enum, default_value_t = Backend::Cpu)]
    pub backend: Backend,
    /// Precision of the CPU backend [default: f64]. The GPU backend always computes in f32, so
    /// `--backend gpu` accepts only `--precision f32`.
    #[arg(long, value_enum)]
    pub precision: Option<Precision>,
    /// --backend gpu: the most requests (lines) batched in one window; a window's answers are
    /// written before the next window is read.
    #[arg(long, default_value_t = Window::default().lines,
          value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    pub window_lines: usize,
    /// --backend gpu: the most bytes of input lines in one window (a window holds at least one
    /// line); with --window-lines it bounds the memory the GPU backend holds.
    #[arg(long, default_value_t = Window::default().bytes,
          value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    pub window_bytes: usize,
}

impl EvalArgs {
    /// Resolves the flags, rejecting combinations that make no sense (clap checks each flag alone).
    pub fn mode(&self) -> Result<Mode, String> {
        match (self.backend, self.precision) {
            (Backend::Cpu, Some(Precision::F32)) => Ok(Mode::CpuF32),
            (Backend::Cpu, None | Some(Precision::F64)) => Ok(Mode::CpuF64),
            (Backend::Gpu, None | Some(Precision::F32)) => Ok(Mode::Gpu),
            (Backend::Gpu, Some(Precision::F64)) => Err(
                "--backend gpu computes in f32 only: drop --precision f64 (or use --backend cpu)"
                    .into(),
            ),
        }
    }
}

/// One line on an integral method, for `--help`. (An exhaustive match: a new method must say what
/// it is before it compiles.)
pub fn integral_method_about(m: IntegralMethod) -> String {
    let line = match m {
        IntegralMethod::Exact => {
            return format!(
                "hybrid: quadrature for min(lambda, mu) < {HYBRID_MU}, else Eq. 9 with exact F; \
                 <= 1e-4 everywhere (ref. 2.5)"
            )
        }
        IntegralMethod::Closed(K3::Printed) => {
            "paper Eq. 9 with the exact F and the printed k3 = (lambda-mu)/mu; invalid for mu << 1"
        }
        IntegralMethod::Closed(K3::Curvature) => {
            "paper Eq. 9 with the exact F and k3 = lambda/mu (ref. 2.2); invalid for mu << 1"
        }
        IntegralMethod::Paper => {
            "paper Eq. 9 with the supplemental's printed rational F (off by up to 4x), as published"
        }
        IntegralMethod::Refit => {
            "Eq. 9 with the rational F refitted to the exact F, k3 = lambda/mu"
        }
        IntegralMethod::Simple => "pi/sqrt(lambda mu), the large-bandwidth limit (ref. 2.4)",
    };
    line.to_string()
}

/// One line on a product method, for `--help`.
pub fn product_method_about(m: ProductMethod) -> &'static str {
    match m {
        ProductMethod::Laplace => {
            "Newton to the true peak, then the curvature there (ref. 3.2); 5-50x smaller L2 error"
        }
        ProductMethod::Paper => {
            "exact exponent by eigen-solve, smooth terms frozen at the new axis (the paper's code)"
        }
    }
}

/// One line on an ASG·SG inner-product method, for `--help`.
pub fn inner_sg_method_about(m: InnerSgMethod) -> &'static str {
    match m {
        InnerSgMethod::Laplace => {
            "the true product fitted by one ASG at its peak, integrated exactly (ref. 5); holds for\n\
             \x20           wide SGs, off-axis and behind the ASG's hemisphere"
        }
        InnerSgMethod::Paper => {
            "the convolution at the SG's axis (ref. 5, the paper's code); 0 behind the hemisphere"
        }
    }
}

/// One line on a warp method, for `--help`.
pub fn warp_method_about(m: WarpMethod) -> &'static str {
    match m {
        WarpMethod::Full => "the full quadratic form, supplemental Eq. 9-11",
        WarpMethod::NoCross => {
            "Eq. 10 (the cross term) dropped, as isotropic-only code does; exact only for NDF axes\n\
             \x20           in and across the incidence plane (ref. 6.2)"
        }
    }
}

/// The text after the options in `asg eval --help`: types, every op, every method, answers, errors.
pub fn help_text() -> String {
    let mut s = String::new();
    // Writing into a String cannot fail; the results are ignored on purpose.
    let _ = writeln!(
        s,
        "Reads JSON Lines requests on stdin and writes one JSON answer line per request on stdout, \
         in order.\n\nTypes:\n  ASG  {{\"x\":[x,y,z],\"y\":[..],\"z\":[..],\"lambda\":L,\"mu\":M,\"c\":C}} \
         = C max(v.z,0) exp(-L (v.x)^2 - M (v.y)^2)\n       x, y, z orthonormal within \
         {FRAME_TOLERANCE} (either handedness), L, M >= 0, C >= 0;\n       \"log_c\" (ln C, null \
         for C = 0) may be given instead of or beside \"c\"\n  SG   {{\"p\":[x,y,z],\"nu\":N,\"c\":C}} \
         = C exp(2N (v.p - 1))\n\nOps:"
    );
    for op in OPS {
        let about = op.about.replace('\n', "\n           ");
        let _ = writeln!(s, "  {:<9}{about}", op.name);
        let _ = writeln!(s, "           {} -> {}", op.request, op.answer);
    }
    let _ = writeln!(
        s,
        "\nNDF models (\"model\" of ndf): {}",
        NdfModel::<f64>::NAMES.join(", ")
    );
    methods(
        &mut s,
        "Integral methods (\"method\" of integral, \"integral_method\" of inner a,b",
        integral_method_about,
    );
    methods(
        &mut s,
        "Product methods (\"method\" of product and of inner a,b",
        |m: ProductMethod| product_method_about(m).to_string(),
    );
    methods(
        &mut s,
        "ASG.SG inner product methods (\"method\" of inner asg,sg",
        |m: InnerSgMethod| inner_sg_method_about(m).to_string(),
    );
    methods(
        &mut s,
        "Warp methods (\"method\" of warp",
        |m: WarpMethod| warp_method_about(m).to_string(),
    );
    methods(
        &mut s,
        "Shade methods (\"method\" of shade",
        |m: ShadingMethod| {
            let on = if m.gpu_value().is_some() {
                "CPU, GPU"
            } else {
                "CPU only"
            };
            format!("{} ({on})", m.info().about)
        },
    );
    let _ = write!(
        s,
        "\nAnswers: {{\"value\":F}}, {{\"asg\":ASG}} or {{\"asgs\":[ASG,..]}}; an answered ASG also carries \"log_c\" (ln c, \
         exact even where\nc underflows to 0; null for the zero lobe). A request's \"id\" (any JSON \
         value) is echoed.\nA bad line is answered {{\"error\":\"line N: <what and why>\"}} and the \
         stream goes on;\nthe exit status is 1 if any line failed, else 0. Blank lines are skipped.\nNumbers are \
         JSON f64; with --precision f32, f32 results are written in their shortest f32 form.\n\
         \"ref. N\" is section N of docs/math.md.\n\n\
         --backend gpu reads the requests in windows of at most --window-lines lines and \
         --window-bytes bytes\n(default {} lines, {} MiB), batches each window's requests of \
         each op and method into bulk\ndispatches (f32) and writes its answers before reading the \
         next window, so memory stays bounded\nwhatever the stream's length. It has kernels for \
         every op except ndf with the ggx model and shade's CPU-only methods,\nwhose lines are answered with an error (use --backend cpu).\n\n\
         Example: asg eval < examples/requests.jsonl",
        Window::default().lines,
        Window::default().bytes >> 20,
    );
    s
}

/// Appends the help's list of the methods of one kind: `title` (an open parenthesis that this
/// closes with the default), then one line per method.
fn methods<M: Method>(s: &mut String, title: &str, about: impl Fn(M) -> String) {
    let _ = writeln!(s, "\n{title}; default {}):", M::default_method().name());
    for &m in M::all() {
        let _ = writeln!(s, "  {:<10}{}", m.name(), about(m));
    }
}

/// Runs `asg eval`: requests from `input`, answers to `output`, the GPU backend's context made
/// with the environment's options (`ASG_DEVICE`, `ASG_VALIDATION`, …:
/// [`ContextOptions::with_env`]). Returns whether every line was answered without error; `Err`
/// only for I/O failures and bad arguments ([`EvalArgs::mode`]).
pub fn run(args: &EvalArgs, input: impl Read, output: impl Write) -> anyhow::Result<bool> {
    let mode = args.mode().map_err(anyhow::Error::msg)?;
    let window = Window {
        lines: args.window_lines,
        bytes: args.window_bytes,
    };
    Evaluator::new(mode)
        .with_window(window)
        .with_gpu_options(ContextOptions::default().with_env())
        .run(input, output)
        .context("asg eval (stdin to stdout)")
}

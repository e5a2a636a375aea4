//! `asg eval`: the JSON Lines interface of docs/eval.md ("The `asg eval` interface (contract)").
//!
//! Each non-blank line of stdin is one request; each gets exactly one answer line on stdout, in
//! input order: `{"value":F}`, `{"asg":ASG}` or `{"error":"line N: <what and why>"}`, echoing the
//! request's `"id"` when it has one. A bad line never stops the stream; the exit status says whether
//! any line failed.
//!
//! The pipeline has three stages, so that a bulk backend can slot in between them:
//! 1. [`parse_line`]: text → JSON → a validated [`Job`] of library types in the working precision
//!    (every structural and domain error is reported here, naming the offending field);
//! 2. an answering stage: [`compute`] (the CPU backend, one job at a time, streamed) or
//!    [`gpu_batch`] (the GPU backend: all lines are read first, jobs are grouped by op and method
//!    ([`BatchKey`]), one bulk call per group on one Vulkan context, answers put back in input
//!    order);
//! 3. [`render`]: an [`Answer`] (or error) → one JSON line; a non-finite number becomes an error
//!    rather than invalid JSON.
//!
//! Adding an op is one [`OPS`] entry, one [`Job`] variant, one arm in [`parse_request`] and one in
//! [`compute`], and one [`BatchKey`] (answered "no GPU kernel yet" until [`gpu_batch`] has an arm
//! for it, as `ndf` with the GGX model is now).

use std::fmt::Write as _;
use std::io::{BufRead, BufReader, Read, Write};

use anyhow::Context as _;
use asg::math::frame::{unit, FRAME_TOLERANCE};
use asg::math::integral::{integral, IntegralMethod, K3};
use asg::math::ndf::NdfModel;
use asg::math::product::{product, ProductMethod};
use asg::math::warp::{warp, WarpMethod};
use asg::math::{convolve::convolve, inner};
use asg::math::{Asg, Frame, Real, Sg, Vec3};
use asg::Error;
use serde_json::{Map, Value};

/// Which implementation answers the requests.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Backend {
    /// Pure-Rust math on the CPU, one request at a time (answers stream as lines arrive).
    Cpu,
    /// Bulk Vulkan dispatches, f32: reads all of stdin first, batches the requests of each op.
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
}

/// What the flags resolve to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// The CPU backend in f32.
    CpuF32,
    /// The CPU backend in f64.
    CpuF64,
    /// The GPU backend (f32).
    Gpu,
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

/// One operator of the interface: its request and answer shapes and what it computes, for
/// `--help` and for the "known ops" of error messages. (`about` may hold line breaks.)
#[derive(Clone, Copy, Debug)]
pub struct OpInfo {
    /// The `"op"` value.
    pub name: &'static str,
    /// The request's shape, as in docs/eval.md.
    pub request: &'static str,
    /// The answer's shape.
    pub answer: &'static str,
    /// One line on what it computes.
    pub about: &'static str,
}

/// Every op of the contract, in the order of docs/eval.md.
pub const OPS: &[OpInfo] = &[
    OpInfo {
        name: "eval",
        request: r#"{"op":"eval","asg":ASG,"v":[x,y,z]}"#,
        answer: r#"{"value":F}"#,
        about: "the ASG's value G(v) at the unit direction v (paper Eq. 1)",
    },
    OpInfo {
        name: "integral",
        request: r#"{"op":"integral","asg":ASG[,"method":M]}"#,
        answer: r#"{"value":F}"#,
        about: "the integral of the ASG over the sphere",
    },
    OpInfo {
        name: "product",
        request: r#"{"op":"product","a":ASG,"b":ASG[,"method":M]}"#,
        answer: r#"{"asg":ASG}"#,
        about: "one ASG approximating a(v)*b(v)",
    },
    OpInfo {
        name: "convolve",
        request: r#"{"op":"convolve","asg":ASG,"sg":SG}"#,
        answer: r#"{"asg":ASG}"#,
        about: "one ASG approximating the ASG convolved with the SG as a kernel (its p ignored)",
    },
    OpInfo {
        name: "inner",
        request: r#"{"op":"inner","asg":ASG,"sg":SG}"#,
        answer: r#"{"value":F}"#,
        about: "the integral of asg(v)*sg(v) over the sphere",
    },
    OpInfo {
        name: "inner",
        request: r#"{"op":"inner","a":ASG,"b":ASG[,"method":M][,"integral_method":M]}"#,
        answer: r#"{"value":F}"#,
        about: "the integral of a(v)*b(v): the integral of the product lobe",
    },
    OpInfo {
        name: "ndf",
        request: r#"{"op":"ndf","model":"ashikhmin-shirley","nu":NU,"nv":NV,"t":[..],"b":[..],"n":[..]}"#,
        answer: r#"{"asg":ASG}"#,
        about: "the Ashikhmin-Shirley NDF as one lobe in half-vector space (ref. 6.1): frame \
                [t,b,n],\nbandwidths [nu/2,nv/2], c = sqrt((nu+1)(nv+1))/(2 pi); nu, nv >= 0; \
                t, b, n orthonormal\n(like an ASG's x, y, z)",
    },
    OpInfo {
        name: "ndf",
        request: r#"{"op":"ndf","model":"beckmann"|"ggx","ax":AX,"ay":AY,"t":[..],"b":[..],"n":[..]}"#,
        answer: r#"{"asg":ASG} (beckmann) | {"asgs":[ASG,ASG,ASG]} (ggx)"#,
        about: "(extension) anisotropic Beckmann as one lobe [1/ax^2,1/ay^2], c = 1/(pi ax ay),\n\
                or GGX as a sum of 3 lobes on the frame [t,b,n] (ref. 6.1); ax, ay > 0, and <= 1 \
                for ggx",
    },
    OpInfo {
        name: "warp",
        request: r#"{"op":"warp","ndf":ASG,"o":[x,y,z][,"method":M]}"#,
        answer: r#"{"asg":ASG}"#,
        about: "the NDF lobe warped to incident-light space for the unit view o (paper Eq. 25, \
                suppl. Eq. 9-11,\nref. 6.2): axis 2(o.z)z - o, amplitude unchanged, no Jacobian \
                applied; a back-facing lobe\n(o.z <= 0) gives the zero lobe (c = 0, log_c null)",
    },
];

/// Ops of the contract that later issues implement, with the issue: answered with an error saying
/// so. None at present.
const NOT_YET: &[(&str, &str)] = &[];

/// The default integral method: the most accurate one.
pub const DEFAULT_INTEGRAL: IntegralMethod = IntegralMethod::Exact;
/// The default product method: the most accurate one.
pub const DEFAULT_PRODUCT: ProductMethod = ProductMethod::Laplace;
/// The default warp method: the most accurate one.
pub const DEFAULT_WARP: WarpMethod = WarpMethod::Full;

/// One line on an integral method, for `--help`. (An exhaustive match: a new method must say what
/// it is before it compiles.)
pub fn integral_method_about(m: IntegralMethod) -> &'static str {
    match m {
        IntegralMethod::Exact => {
            "hybrid: quadrature for mu < 5, else Eq. 9 with exact F; <= 1e-4 everywhere (ref. 2.5)"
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
    }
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
    let _ = writeln!(
        s,
        "\nIntegral methods (\"method\" of integral, \"integral_method\" of inner a,b; default {}):",
        DEFAULT_INTEGRAL.name()
    );
    for m in IntegralMethod::ALL {
        let _ = writeln!(s, "  {:<10}{}", m.name(), integral_method_about(m));
    }
    let _ = writeln!(
        s,
        "\nProduct methods (\"method\" of product and of inner a,b; default {}):",
        DEFAULT_PRODUCT.name()
    );
    for m in ProductMethod::ALL {
        let _ = writeln!(s, "  {:<10}{}", m.name(), product_method_about(m));
    }
    let _ = writeln!(
        s,
        "\nWarp methods (\"method\" of warp; default {}):",
        DEFAULT_WARP.name()
    );
    for m in WarpMethod::ALL {
        let _ = writeln!(s, "  {:<10}{}", m.name(), warp_method_about(m));
    }
    let _ = write!(
        s,
        "\nAnswers: {{\"value\":F}}, {{\"asg\":ASG}} or {{\"asgs\":[ASG,..]}}; an answered ASG also carries \"log_c\" (ln c, \
         exact even where\nc underflows to 0; null for the zero lobe). A request's \"id\" (any JSON \
         value) is echoed.\nA bad line is answered {{\"error\":\"line N: <what and why>\"}} and the \
         stream goes on;\nthe exit status is 1 if any line failed, else 0. Blank lines are skipped.\nNumbers are \
         JSON f64; with --precision f32, f32 results are written in their shortest f32 form.\n\
         \"ref. N\" is section N of docs/math.md.\n\n\
         --backend gpu has no kernel for ndf and warp yet: their lines are answered with an \
         error (use --backend cpu).\n\n\
         Example: asg eval < examples/requests.jsonl"
    );
    s
}

/// A validated request in the working precision `T`.
#[derive(Clone, Debug)]
pub enum Job<T> {
    /// `G(v)`.
    Eval {
        /// The lobe.
        asg: Asg<T>,
        /// The unit direction.
        v: Vec3<T>,
    },
    /// `∫ G`.
    Integral {
        /// The lobe.
        asg: Asg<T>,
        /// How.
        method: IntegralMethod,
    },
    /// `a · b` as one ASG.
    Product {
        /// First factor.
        a: Asg<T>,
        /// Second factor.
        b: Asg<T>,
        /// How.
        method: ProductMethod,
    },
    /// ASG ⋆ SG as one ASG.
    Convolve {
        /// The lobe.
        asg: Asg<T>,
        /// The kernel.
        sg: Sg<T>,
    },
    /// `∫ asg · sg`.
    InnerSg {
        /// The ASG.
        asg: Asg<T>,
        /// The SG.
        sg: Sg<T>,
    },
    /// `∫ a · b`.
    InnerAsg {
        /// First ASG.
        a: Asg<T>,
        /// Second ASG.
        b: Asg<T>,
        /// The product method.
        product: ProductMethod,
        /// The integral method.
        integral: IntegralMethod,
    },
    /// The lobes of a microfacet NDF (validated parameters).
    Ndf {
        /// The model and its parameters.
        model: NdfModel<T>,
        /// The tangent frame `[t, b, n]`.
        frame: Frame<T>,
    },
    /// An NDF lobe warped to incident-light space.
    Warp {
        /// The NDF lobe in half-vector space.
        ndf: Asg<T>,
        /// The unit view direction.
        o: Vec3<T>,
        /// How.
        method: WarpMethod,
    },
}

impl<T> Job<T> {
    /// The `"op"` name (the key GPU batches are grouped by).
    pub fn op(&self) -> &'static str {
        match self {
            Job::Eval { .. } => "eval",
            Job::Integral { .. } => "integral",
            Job::Product { .. } => "product",
            Job::Convolve { .. } => "convolve",
            Job::InnerSg { .. } | Job::InnerAsg { .. } => "inner",
            Job::Ndf { .. } => "ndf",
            Job::Warp { .. } => "warp",
        }
    }
}

/// An answered lobe, in f64 (exactly widened from the working precision), the amplitude as
/// `log c` (`−∞` for the zero lobe).
#[derive(Clone, Debug, PartialEq)]
pub struct Lobe {
    /// Axes x, y, z.
    pub frame: [[f64; 3]; 3],
    /// Bandwidth λ.
    pub lambda: f64,
    /// Bandwidth μ.
    pub mu: f64,
    /// `ln c`.
    pub log_c: f64,
}

impl Lobe {
    fn of<T: Real>(g: &Asg<T>) -> Self {
        let f = g.frame();
        let w = |v: Vec3<T>| [v.x.f64(), v.y.f64(), v.z.f64()];
        Lobe {
            frame: [w(f.x()), w(f.y()), w(f.z())],
            lambda: g.lambda().f64(),
            mu: g.mu().f64(),
            log_c: g.log_c().f64(),
        }
    }
}

/// A successful answer.
#[derive(Clone, Debug, PartialEq)]
pub enum Answer {
    /// `{"value":F}`.
    Value(f64),
    /// `{"asg":ASG}`.
    Asg(Lobe),
    /// `{"asgs":[ASG,..]}`: a sum of lobes (the GGX NDF).
    Asgs(Vec<Lobe>),
}

impl Answer {
    fn of_asg<T: Real>(g: &Asg<T>) -> Self {
        Answer::Asg(Lobe::of(g))
    }
}

/// One input line after parsing: where it was, its id (if it got far enough to have one) and the
/// job or the reason it has none.
#[derive(Clone, Debug)]
pub struct Parsed<T> {
    /// 1-based physical line number.
    pub line: usize,
    /// The request's `"id"`, echoed in the answer.
    pub id: Option<Value>,
    /// The validated job, or what is wrong with the line.
    pub job: Result<Job<T>, String>,
}

/// Runs `asg eval`: requests from `input`, answers to `output`. Returns whether every line was
/// answered without error; `Err` only for I/O failures and bad arguments ([`EvalArgs::mode`]).
pub fn run(args: &EvalArgs, input: impl Read, mut output: impl Write) -> anyhow::Result<bool> {
    let mode = args.mode().map_err(anyhow::Error::msg)?;
    let mut reader = BufReader::new(input);
    match mode {
        Mode::CpuF32 => run_cpu::<f32>(&mut reader, &mut output),
        Mode::CpuF64 => run_cpu::<f64>(&mut reader, &mut output),
        Mode::Gpu => run_gpu(&mut reader, &mut output),
    }
}

/// Reads the next line; `None` at end of input. Strips the line ending.
fn next_line(reader: &mut impl BufRead, buf: &mut Vec<u8>) -> anyhow::Result<Option<()>> {
    buf.clear();
    let n = reader
        .read_until(b'\n', buf)
        .context("reading requests from stdin")?;
    if n == 0 {
        return Ok(None);
    }
    while matches!(buf.last(), Some(b'\n' | b'\r')) {
        buf.pop();
    }
    Ok(Some(()))
}

/// The CPU backend: streams, one answer per request; flushes whenever no more input is buffered,
/// so an interactive caller sees each answer as soon as its request is complete.
fn run_cpu<T: Real>(
    reader: &mut BufReader<impl Read>,
    output: &mut impl Write,
) -> anyhow::Result<bool> {
    let mut all_ok = true;
    let mut buf = Vec::new();
    let mut line = 0;
    while next_line(reader, &mut buf)?.is_some() {
        line += 1;
        if let Some(parsed) = parse_bytes::<T>(line, &buf) {
            let answer = parsed.job.and_then(|job| compute(&job));
            let (text, ok) = render(parsed.line, parsed.id.as_ref(), answer, precision_of::<T>());
            all_ok &= ok;
            writeln!(output, "{text}").context("writing answers to stdout")?;
        }
        if reader.buffer().is_empty() {
            output.flush().context("writing answers to stdout")?;
        }
    }
    output.flush().context("writing answers to stdout")?;
    Ok(all_ok)
}

/// The GPU backend: reads every line, validates in f32, creates the Vulkan context (once, and
/// only if some line is a valid request of an op with a kernel), runs one [`gpu_batch`] per
/// [`BatchKey`] (op and methods, in order of first appearance), then writes the answers in input
/// order. Without a device every request line of an op with a kernel is answered with an error
/// saying what to install; lines of an op without one ([`BatchKey::has_gpu_kernel`]) say so.
fn run_gpu(reader: &mut BufReader<impl Read>, output: &mut impl Write) -> anyhow::Result<bool> {
    let mut parsed: Vec<Parsed<f32>> = Vec::new();
    let mut buf = Vec::new();
    let mut line = 0;
    while next_line(reader, &mut buf)?.is_some() {
        line += 1;
        parsed.extend(parse_bytes::<f32>(line, &buf));
    }
    let mut answers: Vec<Option<Result<Answer, String>>> = parsed
        .iter()
        .map(|p| p.job.as_ref().err().map(|e| Err(e.clone())))
        .collect();
    // Batches in order of first appearance; each holds the indices of its requests.
    let mut batches: Vec<(BatchKey, Vec<usize>)> = Vec::new();
    for (i, p) in parsed.iter().enumerate() {
        if let Ok(job) = &p.job {
            let key = job.batch_key();
            match batches.iter_mut().find(|(k, _)| *k == key) {
                Some((_, idx)) => idx.push(i),
                None => batches.push((key, vec![i])),
            }
        }
    }
    if !batches.is_empty() {
        let ctx = batches
            .iter()
            .any(|(k, _)| k.has_gpu_kernel())
            .then(gpu_context);
        for (key, idx) in batches {
            let jobs: Vec<&Job<f32>> = idx
                .iter()
                .filter_map(|&i| parsed[i].job.as_ref().ok())
                .collect();
            let results = match &ctx {
                _ if !key.has_gpu_kernel() => no_gpu_kernel(key, jobs.len()),
                Some(Ok(ctx)) => gpu_batch(ctx, &jobs),
                Some(Err(why)) => jobs.iter().map(|_| Err(why.clone())).collect(),
                None => jobs
                    .iter()
                    .map(|_| Err("internal: no GPU context was made for this batch".into()))
                    .collect(),
            };
            for (k, i) in idx.into_iter().enumerate() {
                answers[i] = Some(results.get(k).cloned().unwrap_or_else(|| {
                    Err(format!(
                        "op \"{}\": the GPU batch returned no answer for this request",
                        key.op()
                    ))
                }));
            }
        }
    }
    let mut all_ok = true;
    for (p, a) in parsed.iter().zip(answers) {
        let a = a.unwrap_or_else(|| Err("internal: request was not answered".into()));
        let (text, ok) = render(p.line, p.id.as_ref(), a, Precision::F32);
        all_ok &= ok;
        writeln!(output, "{text}").context("writing answers to stdout")?;
    }
    output.flush().context("writing answers to stdout")?;
    Ok(all_ok)
}

/// The Vulkan context for `--backend gpu` (the environment applies: `ASG_DEVICE`,
/// `ASG_VALIDATION`, see [`asg::gpu::ContextOptions`]), or the answer every GPU request gets
/// without one: what failed and what to install.
fn gpu_context() -> Result<asg::gpu::Context, String> {
    asg::gpu::Context::new().map_err(|e| match e {
        // These already say what to install.
        Error::NoDevice(why) => format!("the GPU backend has no Vulkan device: {why}"),
        other => format!(
            "the GPU backend could not create its Vulkan context: {other}; if no Vulkan driver \
             is installed, {}",
            asg::gpu::INSTALL_HINT
        ),
    })
}

/// What one GPU batch holds: requests of one op with the same methods (each method is a
/// different kernel or specialisation).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BatchKey {
    /// `eval`.
    Eval,
    /// `integral` with this method.
    Integral(IntegralMethod),
    /// `product` with this method.
    Product(ProductMethod),
    /// `convolve`.
    Convolve,
    /// `inner` of an ASG and an SG.
    InnerSg,
    /// `inner` of two ASGs with these product and integral methods.
    InnerAsg(ProductMethod, IntegralMethod),
    /// `ndf` of this model (no GPU kernel for `"ggx"` yet: its fit is 1-4 lobes per element).
    Ndf(&'static str),
    /// `warp` with this method.
    Warp(WarpMethod),
}

impl BatchKey {
    /// The `"op"` name.
    pub fn op(self) -> &'static str {
        match self {
            BatchKey::Eval => "eval",
            BatchKey::Integral(_) => "integral",
            BatchKey::Product(_) => "product",
            BatchKey::Convolve => "convolve",
            BatchKey::InnerSg | BatchKey::InnerAsg(..) => "inner",
            BatchKey::Ndf(_) => "ndf",
            BatchKey::Warp(_) => "warp",
        }
    }

    /// Whether [`gpu_batch`] has a kernel for this batch; the others are answered by
    /// [`no_gpu_kernel`] (and need no Vulkan context).
    pub fn has_gpu_kernel(self) -> bool {
        match self {
            BatchKey::Eval
            | BatchKey::Integral(_)
            | BatchKey::Product(_)
            | BatchKey::Convolve
            | BatchKey::InnerSg
            | BatchKey::InnerAsg(..)
            | BatchKey::Warp(_) => true,
            BatchKey::Ndf(model) => model != "ggx",
        }
    }
}

/// The answers of a batch whose op has no GPU kernel yet: one error per request, saying so.
fn no_gpu_kernel(key: BatchKey, n: usize) -> Vec<Result<Answer, String>> {
    let op = key.op();
    let why = format!(
        "the GPU backend has no GPU kernel for op {op} yet; use --backend cpu for \"op\":\"{op}\""
    );
    (0..n).map(|_| Err(why.clone())).collect()
}

impl<T> Job<T> {
    /// The GPU batch this job belongs to.
    pub fn batch_key(&self) -> BatchKey {
        match self {
            Job::Eval { .. } => BatchKey::Eval,
            Job::Integral { method, .. } => BatchKey::Integral(*method),
            Job::Product { method, .. } => BatchKey::Product(*method),
            Job::Convolve { .. } => BatchKey::Convolve,
            Job::InnerSg { .. } => BatchKey::InnerSg,
            Job::InnerAsg {
                product, integral, ..
            } => BatchKey::InnerAsg(*product, *integral),
            Job::Ndf { model, .. } => BatchKey::Ndf(match model {
                NdfModel::AshikhminShirley { .. } => "ashikhmin-shirley",
                NdfModel::Beckmann { .. } => "beckmann",
                NdfModel::Ggx { .. } => "ggx",
            }),
            Job::Warp { method, .. } => BatchKey::Warp(*method),
        }
    }
}

/// Answers one batch of jobs with the same [`BatchKey`] on the GPU, one result per job, in
/// order, with one bulk call of [`asg::gpu::Context`] (which chunks internally where the device
/// needs it): `eval_asg`, `integral`, `product`, `convolve`, `inner_asg_sg`, `inner_asg_asg`,
/// `warp`, `ndf`. Batches without a kernel yet (`ndf` with the GGX model) get
/// [`no_gpu_kernel`]'s errors.
///
/// A blocking call fails the whole batch with [`Error::OutOfDomain`] when some element has no
/// finite value (where the CPU twin errs too); the batch is then split in halves and retried
/// ([`bisect`]), so only the requests without a finite answer get that error.
pub fn gpu_batch(ctx: &asg::gpu::Context, jobs: &[&Job<f32>]) -> Vec<Result<Answer, String>> {
    let Some(first) = jobs.first() else {
        return Vec::new();
    };
    let key = first.batch_key();
    if jobs.iter().any(|j| j.batch_key() != key) {
        return jobs
            .iter()
            .map(|_| Err("internal: a GPU batch mixes ops or methods".into()))
            .collect();
    }
    let op = key.op();
    let value = |v: f32| Answer::Value(f64::from(v));
    let lobe = |g: Asg<f32>| Answer::of_asg(&g);
    // Each arm gathers the batch's inputs once, then answers sub-ranges of them.
    match key {
        BatchKey::Eval => {
            let (lobes, dirs): (Vec<Asg<f32>>, Vec<Vec3<f32>>) = jobs
                .iter()
                .filter_map(|j| match j {
                    Job::Eval { asg, v } => Some((*asg, *v)),
                    _ => None,
                })
                .unzip();
            bisect(op, jobs.len(), value, &|r| {
                ctx.eval(&lobes[r.clone()], &dirs[r])
            })
        }
        BatchKey::Integral(method) => {
            let lobes: Vec<Asg<f32>> = jobs
                .iter()
                .filter_map(|j| match j {
                    Job::Integral { asg, .. } => Some(*asg),
                    _ => None,
                })
                .collect();
            bisect(op, jobs.len(), value, &|r| ctx.integral(&lobes[r], method))
        }
        BatchKey::Product(method) => {
            let (a, b): (Vec<Asg<f32>>, Vec<Asg<f32>>) = jobs
                .iter()
                .filter_map(|j| match j {
                    Job::Product { a, b, .. } => Some((*a, *b)),
                    _ => None,
                })
                .unzip();
            bisect(op, jobs.len(), lobe, &|r| {
                ctx.product(&a[r.clone()], &b[r], method)
            })
        }
        BatchKey::Convolve => {
            let (asgs, sgs): (Vec<Asg<f32>>, Vec<Sg<f32>>) = jobs
                .iter()
                .filter_map(|j| match j {
                    Job::Convolve { asg, sg } => Some((*asg, *sg)),
                    _ => None,
                })
                .unzip();
            bisect(op, jobs.len(), lobe, &|r| {
                ctx.convolve(&asgs[r.clone()], &sgs[r])
            })
        }
        BatchKey::InnerSg => {
            let (asgs, sgs): (Vec<Asg<f32>>, Vec<Sg<f32>>) = jobs
                .iter()
                .filter_map(|j| match j {
                    Job::InnerSg { asg, sg } => Some((*asg, *sg)),
                    _ => None,
                })
                .unzip();
            bisect(op, jobs.len(), value, &|r| {
                ctx.inner_asg_sg(&asgs[r.clone()], &sgs[r])
            })
        }
        BatchKey::InnerAsg(product, integral) => {
            let (a, b): (Vec<Asg<f32>>, Vec<Asg<f32>>) = jobs
                .iter()
                .filter_map(|j| match j {
                    Job::InnerAsg { a, b, .. } => Some((*a, *b)),
                    _ => None,
                })
                .unzip();
            bisect(op, jobs.len(), value, &|r| {
                ctx.inner_asg_asg(&a[r.clone()], &b[r], product, integral)
            })
        }
        BatchKey::Warp(method) => {
            let (ndfs, views): (Vec<Asg<f32>>, Vec<Vec3<f32>>) = jobs
                .iter()
                .filter_map(|j| match j {
                    Job::Warp { ndf, o, .. } => Some((*ndf, *o)),
                    _ => None,
                })
                .unzip();
            bisect(op, jobs.len(), lobe, &|r| {
                ctx.warp(&ndfs[r.clone()], &views[r], method)
            })
        }
        BatchKey::Ndf(_) if !key.has_gpu_kernel() => no_gpu_kernel(key, jobs.len()),
        BatchKey::Ndf(_) => {
            let (frames, models): (Vec<Frame<f32>>, Vec<NdfModel<f32>>) = jobs
                .iter()
                .filter_map(|j| match j {
                    Job::Ndf { model, frame } => Some((*frame, *model)),
                    _ => None,
                })
                .unzip();
            bisect(op, jobs.len(), lobe, &|r| {
                ctx.ndf(&frames[r.clone()], &models[r])
            })
        }
    }
}

/// Answers elements `0..n` with `call` on the whole range; where it fails with
/// [`Error::OutOfDomain`] (some element without a finite value), answers each half on its own,
/// down to single requests, so the error lands only on the requests it is about (a batch with `k`
/// such requests costs about `2 k log2 n` extra calls). Other errors fail the range they hit.
fn bisect<T>(
    op: &str,
    n: usize,
    answer: impl Fn(T) -> Answer + Copy,
    call: &dyn Fn(std::ops::Range<usize>) -> asg::Result<Vec<T>>,
) -> Vec<Result<Answer, String>> {
    fn go<T>(
        op: &str,
        range: std::ops::Range<usize>,
        answer: impl Fn(T) -> Answer + Copy,
        call: &dyn Fn(std::ops::Range<usize>) -> asg::Result<Vec<T>>,
        out: &mut Vec<Result<Answer, String>>,
    ) {
        let len = range.len();
        match call(range.clone()) {
            Ok(values) if values.len() == len => {
                out.extend(values.into_iter().map(|v| Ok(answer(v))))
            }
            Ok(values) => out.extend(range.map(|_| {
                Err(format!(
                    "op \"{op}\": the GPU batch returned {} answers for {len} requests",
                    values.len()
                ))
            })),
            Err(Error::OutOfDomain { .. }) if len > 1 => {
                let mid = range.start + len / 2;
                go(op, range.start..mid, answer, call, out);
                go(op, mid..range.end, answer, call, out);
            }
            Err(e @ Error::OutOfDomain { .. }) => {
                out.push(Err(format!("op \"{op}\" on the GPU: {e}")))
            }
            Err(e) => out.extend(range.map(|_| {
                Err(format!(
                    "op \"{op}\": the GPU batch of {len} request(s) failed: {e}"
                ))
            })),
        }
    }
    let mut out = Vec::with_capacity(n);
    if n > 0 {
        go(op, 0..n, answer, call, &mut out);
    }
    out
}

fn precision_of<T: Real>() -> Precision {
    if T::EPSILON_F64 > 1e-10 {
        Precision::F32
    } else {
        Precision::F64
    }
}

fn type_name<T: Real>() -> &'static str {
    match precision_of::<T>() {
        Precision::F32 => "f32",
        Precision::F64 => "f64",
    }
}

/// Parses one raw line; `None` for a blank line (skipped, no answer).
fn parse_bytes<T: Real>(line: usize, bytes: &[u8]) -> Option<Parsed<T>> {
    match std::str::from_utf8(bytes) {
        Ok(text) => parse_line(line, text),
        Err(e) => Some(Parsed {
            line,
            id: None,
            job: Err(format!("not valid UTF-8 ({e})")),
        }),
    }
}

/// Parses and validates one line of text; `None` for a blank line.
pub fn parse_line<T: Real>(line: usize, text: &str) -> Option<Parsed<T>> {
    if text.trim().is_empty() {
        return None;
    }
    let value: Value = match serde_json::from_str(text) {
        Ok(v) => v,
        Err(e) => {
            return Some(Parsed {
                line,
                id: None,
                job: Err(json_error(text, &e)),
            })
        }
    };
    let Some(obj) = value.as_object() else {
        return Some(Parsed {
            line,
            id: None,
            job: Err(format!(
                "a request must be a JSON object {{\"op\":..}}, got {}",
                kind(&value)
            )),
        });
    };
    Some(Parsed {
        line,
        id: obj.get("id").cloned(),
        job: parse_request(obj),
    })
}

/// Explains a JSON syntax error with the text around it and a hint for the usual causes.
fn json_error(text: &str, e: &serde_json::Error) -> String {
    // serde_json counts columns in bytes from 1; the error is at (or just after) that byte.
    let at = e.column().saturating_sub(1).min(text.len());
    let mut lo = at.saturating_sub(24);
    while !text.is_char_boundary(lo) {
        lo -= 1;
    }
    let mut hi = (at + 12).min(text.len());
    while !text.is_char_boundary(hi) {
        hi += 1;
    }
    let near = &text[lo..hi];
    let mut at_char = at;
    while !text.is_char_boundary(at_char) {
        at_char -= 1;
    }
    let rest = text[at_char..].trim_start_matches([' ', ':', ',', '[']);
    let starts = |w: &str| rest.len() >= w.len() && rest[..w.len()].eq_ignore_ascii_case(w);
    let hint = if ["nan", "-nan", "inf", "-inf", "infinity", "-infinity"]
        .iter()
        .any(|w| starts(w))
    {
        " (JSON has no NaN or Infinity: every number must be finite)"
    } else if e.to_string().contains("number out of range") {
        " (a number beyond the f64 range: every number must be finite)"
    } else {
        ""
    };
    // For a bad number, the field it is the value of: the last `"key":` before the error.
    let before = &text[..at_char];
    let key = before
        .rfind("\":")
        .filter(|_| !hint.is_empty())
        .and_then(|q| before[..q].rfind('"').map(|o| &before[o + 1..q]))
        .map(|k| format!(" in field \"{k}\""))
        .unwrap_or_default();
    format!("not valid JSON{key}: {e}, near `{near}`{hint}")
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

/// Rejects keys outside `allowed` (a typo must not silently fall back to a default).
fn check_keys(
    obj: &Map<String, Value>,
    path: &str,
    allowed: &[&str],
    what: &str,
) -> Result<(), String> {
    match obj.keys().find(|k| !allowed.contains(&k.as_str())) {
        None => Ok(()),
        Some(k) => Err(format!(
            "unknown field \"{}\" ({what} takes: {})",
            join(path, k),
            allowed.join(", ")
        )),
    }
}

fn field<'a>(
    obj: &'a Map<String, Value>,
    path: &str,
    key: &str,
    what: &str,
) -> Result<&'a Value, String> {
    obj.get(key)
        .ok_or_else(|| format!("missing field \"{}\" ({what})", join(path, key)))
}

fn number(v: &Value, name: &str) -> Result<f64, String> {
    v.as_f64()
        .ok_or_else(|| format!("field \"{name}\": expected a number, got {}", kind(v)))
}

/// Rounds an input number to `T`, rejecting what overflows there.
fn to_t<T: Real>(x: f64, name: &str) -> Result<T, String> {
    let t = T::of(x);
    if t.is_finite() {
        Ok(t)
    } else {
        Err(format!(
            "field \"{name}\": {x} overflows {}",
            type_name::<T>()
        ))
    }
}

fn vec3<T: Real>(v: &Value, name: &str) -> Result<Vec3<T>, String> {
    let a = v.as_array().ok_or_else(|| {
        format!(
            "field \"{name}\": expected an array of 3 numbers, got {}",
            kind(v)
        )
    })?;
    if a.len() != 3 {
        return Err(format!(
            "field \"{name}\": expected an array of 3 numbers, got {} elements",
            a.len()
        ));
    }
    let mut c = [T::zero(); 3];
    for (i, (out, x)) in c.iter_mut().zip(a).enumerate() {
        *out = to_t(number(x, &format!("{name}[{i}]"))?, name)?;
    }
    Ok(Vec3::from_array(c))
}

/// A bandwidth: a number `>= 0`.
fn bandwidth<T: Real>(
    obj: &Map<String, Value>,
    path: &str,
    key: &str,
    what: &str,
) -> Result<T, String> {
    let name = join(path, key);
    let x = number(field(obj, path, key, what)?, &name)?;
    if x < 0.0 {
        return Err(format!(
            "field \"{name}\": {x} is negative (a bandwidth must be finite and >= 0)"
        ));
    }
    to_t(x, &name)
}

/// The amplitude of a lobe as `ln c` in f64 (`−∞` for c = 0), from `"c"`, `"log_c"` or both (which
/// must then agree). Kept in the log domain so that tiny or huge c survive f32.
fn log_amplitude(obj: &Map<String, Value>, path: &str, what: &str) -> Result<f64, String> {
    let c_name = join(path, "c");
    let l_name = join(path, "log_c");
    let c = match obj.get("c") {
        None => None,
        Some(v) => {
            let c = number(v, &c_name)?;
            if c < 0.0 {
                return Err(format!(
                    "field \"{c_name}\": {c} is negative (an amplitude must be finite and >= 0)"
                ));
            }
            Some(c)
        }
    };
    let log_c = match obj.get("log_c") {
        None => None,
        Some(Value::Null) => Some(f64::NEG_INFINITY),
        Some(v) => Some(number(v, &l_name)?),
    };
    match (c, log_c) {
        (None, None) => Err(format!("missing field \"{c_name}\" ({what})")),
        (Some(c), None) => Ok(c.ln()),
        (None, Some(l)) => Ok(l),
        (Some(c), Some(l)) => {
            let e = l.exp();
            if (c - e).abs() <= 1e-12 * c.max(e) {
                Ok(l)
            } else {
                Err(format!(
                    "fields \"{c_name}\" = {c} and \"{l_name}\" = {l} disagree (e^log_c = {e}); \
                     give one of them"
                ))
            }
        }
    }
}

/// Names the request field behind a library validation error.
fn lib_error(path: &str, e: Error) -> String {
    match e {
        Error::InvalidInput { what: "frame", why } => {
            format!("field \"{path}\" (its x, y, z): {why}")
        }
        Error::InvalidInput { what, why } => {
            let key = match what {
                "frame.x" => "x",
                "frame.y" => "y",
                "frame.z" => "z",
                "amplitude" => "c",
                "log amplitude" => "log_c",
                "sg.p" => "p",
                other => other,
            };
            format!("field \"{}\": {why}", join(path, key))
        }
        other => format!("field \"{path}\": {other}"),
    }
}

const ASG_KEYS: &[&str] = &["x", "y", "z", "lambda", "mu", "c", "log_c"];
const ASG_WHAT: &str = r#"an ASG is {"x":[..],"y":[..],"z":[..],"lambda":L,"mu":M,"c":C}"#;
const SG_KEYS: &[&str] = &["p", "nu", "c", "log_c"];
const SG_WHAT: &str = r#"an SG is {"p":[..],"nu":N,"c":C}"#;

fn parse_asg<T: Real>(top: &Map<String, Value>, key: &str, op: &str) -> Result<Asg<T>, String> {
    let v = field(top, "", key, &format!("op \"{op}\" needs it; {ASG_WHAT}"))?;
    let obj = v.as_object().ok_or_else(|| {
        format!(
            "field \"{key}\": expected an ASG object, got {}; {ASG_WHAT}",
            kind(v)
        )
    })?;
    check_keys(obj, key, ASG_KEYS, "an ASG")?;
    let axis = |a: &str| vec3::<T>(field(obj, key, a, ASG_WHAT)?, &join(key, a));
    let (x, y, z) = (axis("x")?, axis("y")?, axis("z")?);
    let lambda = bandwidth::<T>(obj, key, "lambda", ASG_WHAT)?;
    let mu = bandwidth::<T>(obj, key, "mu", ASG_WHAT)?;
    let log_c = log_amplitude(obj, key, ASG_WHAT)?;
    let log_c = if log_c == f64::NEG_INFINITY {
        T::neg_infinity()
    } else {
        to_t(log_c, &join(key, "log_c"))?
    };
    let frame = Frame::new(x, y, z).map_err(|e| lib_error(key, e))?;
    Asg::with_log_amplitude(frame, lambda, mu, log_c).map_err(|e| lib_error(key, e))
}

fn parse_sg<T: Real>(top: &Map<String, Value>, key: &str, op: &str) -> Result<Sg<T>, String> {
    let v = field(top, "", key, &format!("op \"{op}\" needs it; {SG_WHAT}"))?;
    let obj = v.as_object().ok_or_else(|| {
        format!(
            "field \"{key}\": expected an SG object, got {}; {SG_WHAT}",
            kind(v)
        )
    })?;
    check_keys(obj, key, SG_KEYS, "an SG")?;
    let p = vec3::<T>(field(obj, key, "p", SG_WHAT)?, &join(key, "p"))?;
    let nu = bandwidth::<T>(obj, key, "nu", SG_WHAT)?;
    let log_c = log_amplitude(obj, key, SG_WHAT)?;
    let log_c = if log_c == f64::NEG_INFINITY {
        T::neg_infinity()
    } else {
        to_t(log_c, &join(key, "log_c"))?
    };
    Sg::with_log_amplitude(p, nu, log_c).map_err(|e| lib_error(key, e))
}

/// A method field: absent → `default`; else a string naming one of `all`.
fn parse_method<M: Copy>(
    obj: &Map<String, Value>,
    key: &str,
    kind_name: &str,
    all: &[M],
    name: fn(M) -> &'static str,
    default: M,
) -> Result<M, String> {
    let Some(v) = obj.get(key) else {
        return Ok(default);
    };
    let known = || all.iter().map(|&m| name(m)).collect::<Vec<_>>().join(", ");
    let s = v.as_str().ok_or_else(|| {
        format!(
            "field \"{key}\": expected a string naming the {kind_name} method (one of: {}), got {}",
            known(),
            kind(v)
        )
    })?;
    all.iter().copied().find(|&m| name(m) == s).ok_or_else(|| {
        format!(
            "field \"{key}\": unknown {kind_name} method \"{s}\" (known: {})",
            known()
        )
    })
}

fn integral_method(obj: &Map<String, Value>, key: &str) -> Result<IntegralMethod, String> {
    parse_method(
        obj,
        key,
        "integral",
        &IntegralMethod::ALL,
        IntegralMethod::name,
        DEFAULT_INTEGRAL,
    )
}

fn product_method(obj: &Map<String, Value>, key: &str) -> Result<ProductMethod, String> {
    parse_method(
        obj,
        key,
        "product",
        &ProductMethod::ALL,
        ProductMethod::name,
        DEFAULT_PRODUCT,
    )
}

fn warp_method(obj: &Map<String, Value>, key: &str) -> Result<WarpMethod, String> {
    parse_method(
        obj,
        key,
        "warp",
        &WarpMethod::ALL,
        WarpMethod::name,
        DEFAULT_WARP,
    )
}

const NDF_WHAT: &str = r#"op "ndf" is {"op":"ndf","model":"ashikhmin-shirley","nu":NU,"nv":NV,"t":[..],"b":[..],"n":[..]} or {"op":"ndf","model":"beckmann"|"ggx","ax":AX,"ay":AY,"t":..,"b":..,"n":..}"#;

/// An `ndf` request: the model and its parameters, validated (GGX's lobes also need `α ≤ 1`), and
/// the tangent frame `[t, b, n]`, validated like an ASG's `[x, y, z]`.
fn parse_ndf<T: Real>(obj: &Map<String, Value>) -> Result<Job<T>, String> {
    let known = NdfModel::<T>::NAMES.join(", ");
    let m = field(obj, "", "model", &format!("one of: {known}"))?;
    let name = m.as_str().ok_or_else(|| {
        format!(
            "field \"model\": expected a string naming the NDF model (one of: {known}), got {}",
            kind(m)
        )
    })?;
    let param = |key: &str| -> Result<T, String> {
        let x = number(field(obj, "", key, NDF_WHAT)?, key)?;
        to_t(x, key)
    };
    let params = |a: &str, b: &str| -> Result<(T, T), String> {
        check_keys(
            obj,
            "",
            &["op", "id", "model", a, b, "t", "b", "n"],
            &format!("op \"ndf\" with model \"{name}\""),
        )?;
        Ok((param(a)?, param(b)?))
    };
    let model = match name {
        "ashikhmin-shirley" => {
            let (nu, nv) = params("nu", "nv")?;
            NdfModel::AshikhminShirley { nu, nv }
        }
        "beckmann" => {
            let (ax, ay) = params("ax", "ay")?;
            NdfModel::Beckmann { ax, ay }
        }
        "ggx" => {
            let (ax, ay) = params("ax", "ay")?;
            NdfModel::Ggx { ax, ay }
        }
        other => {
            return Err(format!(
                "field \"model\": unknown NDF model \"{other}\" (known: {known})"
            ))
        }
    };
    model.validate().map_err(|e| lib_error("", e))?;
    if let NdfModel::Ggx { ax, ay } = model {
        for (key, a) in [("ax", ax), ("ay", ay)] {
            if a > T::one() {
                return Err(format!(
                    "field \"{key}\": {a} > 1 (GGX's ASG lobes need a roughness <= 1: GGX is \
                     then flatter than uniform and no lobe sum fits it)"
                ));
            }
        }
    }
    let axis = |key: &str| {
        vec3::<T>(
            field(obj, "", key, "op \"ndf\" needs the tangent frame t, b, n")?,
            key,
        )
    };
    let (t, b, n) = (axis("t")?, axis("b")?, axis("n")?);
    let frame = Frame::new(t, b, n).map_err(|e| match e {
        Error::InvalidInput { what: "frame", why } => {
            format!("fields \"t\", \"b\", \"n\" (the tangent frame): {why}")
        }
        Error::InvalidInput { what, why } => {
            let key = match what {
                "frame.x" => "t",
                "frame.y" => "b",
                "frame.z" => "n",
                other => other,
            };
            format!("field \"{key}\": {why}")
        }
        other => format!("fields \"t\", \"b\", \"n\": {other}"),
    })?;
    Ok(Job::Ndf { model, frame })
}

fn known_ops() -> String {
    let mut names: Vec<&str> = OPS.iter().map(|o| o.name).collect();
    names.dedup();
    names.join(", ")
}

/// Validates a request object into a [`Job`] in precision `T`. Every error names the field.
pub fn parse_request<T: Real>(obj: &Map<String, Value>) -> Result<Job<T>, String> {
    let op_value = obj
        .get("op")
        .ok_or_else(|| format!("missing field \"op\" (one of: {})", known_ops()))?;
    let op = op_value.as_str().ok_or_else(|| {
        format!(
            "field \"op\": expected a string (one of: {}), got {}",
            known_ops(),
            kind(op_value)
        )
    })?;
    let takes = |keys: &[&str]| check_keys(obj, "", keys, &format!("op \"{op}\""));
    match op {
        "eval" => {
            takes(&["op", "id", "asg", "v"])?;
            let asg = parse_asg(obj, "asg", op)?;
            let v = vec3::<T>(
                field(obj, "", "v", "op \"eval\" needs a unit direction [x,y,z]")?,
                "v",
            )?;
            let v = unit("v", v).map_err(|e| lib_error("", e))?;
            Ok(Job::Eval { asg, v })
        }
        "integral" => {
            takes(&["op", "id", "asg", "method"])?;
            let method = integral_method(obj, "method")?;
            Ok(Job::Integral {
                asg: parse_asg(obj, "asg", op)?,
                method,
            })
        }
        "product" => {
            takes(&["op", "id", "a", "b", "method"])?;
            let method = product_method(obj, "method")?;
            Ok(Job::Product {
                a: parse_asg(obj, "a", op)?,
                b: parse_asg(obj, "b", op)?,
                method,
            })
        }
        "convolve" => {
            takes(&["op", "id", "asg", "sg"])?;
            Ok(Job::Convolve {
                asg: parse_asg(obj, "asg", op)?,
                sg: parse_sg(obj, "sg", op)?,
            })
        }
        "inner" => {
            let with_sg = obj.contains_key("asg") || obj.contains_key("sg");
            let with_asg = obj.contains_key("a") || obj.contains_key("b");
            match (with_sg, with_asg) {
                (true, true) => Err(
                    "op \"inner\" takes either \"asg\" and \"sg\" (ASG·SG) or \"a\" and \
                     \"b\" (ASG·ASG), not both"
                        .into(),
                ),
                (false, false) => Err(
                    "missing fields: op \"inner\" needs \"asg\" and \"sg\" (ASG·SG) \
                     or \"a\" and \"b\" (ASG·ASG)"
                        .into(),
                ),
                (true, false) => {
                    check_keys(
                        obj,
                        "",
                        &["op", "id", "asg", "sg"],
                        "op \"inner\" of an ASG and an SG",
                    )?;
                    Ok(Job::InnerSg {
                        asg: parse_asg(obj, "asg", op)?,
                        sg: parse_sg(obj, "sg", op)?,
                    })
                }
                (false, true) => {
                    check_keys(
                        obj,
                        "",
                        &["op", "id", "a", "b", "method", "integral_method"],
                        "op \"inner\" of two ASGs",
                    )?;
                    let product = product_method(obj, "method")?;
                    let integral = integral_method(obj, "integral_method")?;
                    Ok(Job::InnerAsg {
                        a: parse_asg(obj, "a", op)?,
                        b: parse_asg(obj, "b", op)?,
                        product,
                        integral,
                    })
                }
            }
        }
        "ndf" => parse_ndf(obj),
        "warp" => {
            takes(&["op", "id", "ndf", "o", "method"])?;
            let method = warp_method(obj, "method")?;
            let ndf = parse_asg(obj, "ndf", op)?;
            let o = vec3::<T>(
                field(
                    obj,
                    "",
                    "o",
                    "op \"warp\" needs the unit view direction [x,y,z]",
                )?,
                "o",
            )?;
            let o = unit("o", o).map_err(|e| lib_error("", e))?;
            Ok(Job::Warp { ndf, o, method })
        }
        other => match NOT_YET.iter().find(|(name, _)| *name == other) {
            Some((name, issue)) => Err(format!(
                "op \"{name}\" is not implemented yet (see {issue})"
            )),
            None => Err(format!(
                "field \"op\": unknown op \"{other}\" (known: {})",
                known_ops()
            )),
        },
    }
}

/// Answers one job with the library's math in precision `T` (the CPU backend).
pub fn compute<T: Real>(job: &Job<T>) -> Result<Answer, String> {
    let op = job.op();
    let fail = |e: Error| format!("op \"{op}\": {e}");
    Ok(match job {
        Job::Eval { asg, v } => Answer::Value(asg.eval(*v).f64()),
        Job::Integral { asg, method } => Answer::Value(integral(asg, *method).map_err(fail)?.f64()),
        Job::Product { a, b, method } => Answer::of_asg(&product(a, b, *method)),
        Job::Convolve { asg, sg } => Answer::of_asg(&convolve(asg, sg).map_err(fail)?),
        Job::InnerSg { asg, sg } => {
            Answer::Value(inner::inner_asg_sg(asg, sg).map_err(fail)?.f64())
        }
        Job::InnerAsg {
            a,
            b,
            product,
            integral,
        } => Answer::Value(
            inner::inner_asg_asg(a, b, *product, *integral)
                .map_err(fail)?
                .f64(),
        ),
        Job::Ndf { model, frame } => {
            let lobes = model.lobes(frame).map_err(fail)?;
            match model {
                // The sum of lobes is a list, even where it has one lobe.
                NdfModel::Ggx { .. } => Answer::Asgs(lobes.iter().map(Lobe::of).collect()),
                _ => match lobes.as_slice() {
                    [g] => Answer::of_asg(g),
                    _ => {
                        return Err(format!(
                            "internal: model \"{}\" gave {} lobes, not 1",
                            model.name(),
                            lobes.len()
                        ))
                    }
                },
            }
        }
        Job::Warp { ndf, o, method } => Answer::of_asg(&warp(ndf, *o, *method).map_err(fail)?),
    })
}

/// A JSON number; `None` if not finite. In f32 mode a value that is an f32 is written in f32's
/// shortest form (`0.1`, not `0.10000000149011612`), which reads back to the same f32.
fn json_number(x: f64, p: Precision) -> Option<String> {
    if !x.is_finite() {
        return None;
    }
    if p == Precision::F32 && f64::from(x as f32) == x {
        return serde_json::to_string(&(x as f32)).ok();
    }
    serde_json::Number::from_f64(x).map(|n| n.to_string())
}

/// An answered lobe as a JSON object `{..}`, or why it cannot be written.
fn lobe_json(g: &Lobe, p: Precision) -> Result<String, String> {
    let num = |x: f64, what: &str| {
        json_number(x, p).ok_or_else(|| format!("the result's {what} is {x}, not a finite number"))
    };
    let Lobe {
        frame,
        lambda,
        mu,
        log_c,
    } = g;
    let c = log_c.exp();
    if !c.is_finite() {
        return Err(format!(
            "the result's amplitude c = e^{log_c} overflows f64 (log_c = {log_c})"
        ));
    }
    let mut s = String::from("{");
    for (name, axis) in ["x", "y", "z"].iter().zip(frame) {
        let _ = write!(
            s,
            "\"{name}\":[{},{},{}],",
            num(axis[0], "axis")?,
            num(axis[1], "axis")?,
            num(axis[2], "axis")?
        );
    }
    let log_c_text = if *log_c == f64::NEG_INFINITY {
        "null".to_string()
    } else {
        num(*log_c, "log_c")?
    };
    let _ = write!(
        s,
        "\"lambda\":{},\"mu\":{},\"c\":{},\"log_c\":{log_c_text}}}",
        num(*lambda, "lambda")?,
        num(*mu, "mu")?,
        num(c, "c")?
    );
    Ok(s)
}

/// The body of an answer (`"value":..`, `"asg":{..}` or `"asgs":[..]`), or why it cannot be
/// written.
fn answer_body(a: &Answer, p: Precision) -> Result<String, String> {
    match a {
        Answer::Value(v) => json_number(*v, p)
            .map(|x| format!("\"value\":{x}"))
            .ok_or_else(|| format!("the result's value is {v}, not a finite number")),
        Answer::Asg(g) => Ok(format!("\"asg\":{}", lobe_json(g, p)?)),
        Answer::Asgs(gs) => {
            let lobes = gs
                .iter()
                .map(|g| lobe_json(g, p))
                .collect::<Result<Vec<_>, _>>()?;
            Ok(format!("\"asgs\":[{}]", lobes.join(",")))
        }
    }
}

/// One answer line (without the newline) and whether it is a success.
pub fn render(
    line: usize,
    id: Option<&Value>,
    answer: Result<Answer, String>,
    p: Precision,
) -> (String, bool) {
    let id = id.map(|v| format!("\"id\":{v},")).unwrap_or_default();
    match answer.and_then(|a| answer_body(&a, p)) {
        Ok(body) => (format!("{{{id}{body}}}"), true),
        Err(why) => {
            let msg = Value::String(format!("line {line}: {why}"));
            (format!("{{{id}\"error\":{msg}}}"), false)
        }
    }
}

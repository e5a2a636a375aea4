//! The bodies of asg's fuzz targets and the invariants they check, written once: the cargo-fuzz
//! targets (`fuzz/fuzz_targets/*.rs`, nightly) call these functions, and `tests/fuzz_replay.rs`
//! (stable, in CI) includes this file and replays every corpus file through them.
//!
//! Each function takes the fuzzer's bytes and returns `Err(what was violated)`; a panic anywhere
//! below is a finding too (libFuzzer aborts on it).

use std::io::Write as _;

use asg::math::integral::{integral, IntegralMethod};
use asg::math::ndf::NdfModel;
use asg::math::product::{product, ProductMethod};
use asg::math::warp::{warp, WarpMethod};
use asg::math::{convolve::convolve, inner, Asg, Frame, Real, Sg, Vec3};
use asg::stream::{parse_line, Evaluator, Mode};
use serde_json::Value;

/// `asg eval` on the bytes as a stream, on the CPU in f64 and in f32: [`check_stream`] on each.
pub fn eval_stream(data: &[u8]) -> Result<(), String> {
    for mode in [Mode::CpuF64, Mode::CpuF32] {
        let (answers, all_ok) = run_stream(&mut Evaluator::new(mode), data)?;
        check_stream(data, &answers, all_ok).map_err(|e| format!("{mode:?}: {e}"))?;
    }
    Ok(())
}

/// Runs one stream in memory: the answer bytes and whether every line succeeded.
pub fn run_stream(ev: &mut Evaluator, data: &[u8]) -> Result<(Vec<u8>, bool), String> {
    let mut out = Vec::new();
    let ok = ev
        .run(data, &mut out)
        .map_err(|e| format!("in-memory I/O failed: {e}"))?;
    Ok((out, ok))
}

/// The request lines of a stream as `asg eval` reads them: split at `\n`, line endings (`\r`)
/// stripped, blank lines skipped; with their 1-based physical line numbers.
pub fn request_lines(data: &[u8]) -> Vec<(usize, &[u8])> {
    let mut lines: Vec<&[u8]> = data.split(|&b| b == b'\n').collect();
    if data.last() == Some(&b'\n') || data.is_empty() {
        lines.pop(); // the empty "line" after the last newline
    }
    lines
        .into_iter()
        .enumerate()
        .map(|(i, l)| {
            let end = l.iter().rposition(|&b| b != b'\r').map_or(0, |p| p + 1);
            (i + 1, &l[..end])
        })
        .filter(|(_, l)| !asg::stream::is_blank(l))
        .collect()
}

/// The stream invariants: every request line gets exactly one answer line, in order; an answer
/// is a JSON object with exactly one of `value` (a number), `asg` (a valid lobe), `asgs` (a
/// non-empty list of them) or `error` (`"line N: …"` with N the request's line, never an
/// internal error), plus the request's `id` when it had one; `all_ok` iff no line failed.
pub fn check_stream(input: &[u8], answers: &[u8], all_ok: bool) -> Result<(), String> {
    let text = std::str::from_utf8(answers).map_err(|e| format!("answers not UTF-8: {e}"))?;
    if !(text.is_empty() || text.ends_with('\n')) {
        return Err("the last answer line has no newline".into());
    }
    let requests = request_lines(input);
    let lines: Vec<&str> = text.lines().collect();
    if lines.len() != requests.len() {
        return Err(format!(
            "{} answer lines for {} request lines",
            lines.len(),
            requests.len()
        ));
    }
    let mut failed = false;
    for (&(number, request), line) in requests.iter().zip(&lines) {
        let at =
            |why: String| format!("line {number}: {why}\n  request {request:?}\n  answer  {line}");
        let answer: Value = serde_json::from_str(line).map_err(|e| at(format!("not JSON: {e}")))?;
        let obj = answer
            .as_object()
            .ok_or_else(|| at("not an object".into()))?;
        let want_id = serde_json::from_slice::<Value>(request)
            .ok()
            .and_then(|v| v.get("id").cloned());
        if obj.get("id") != want_id.as_ref() {
            return Err(at(format!("id {:?}, want {want_id:?}", obj.get("id"))));
        }
        let bodies: Vec<&String> = obj.keys().filter(|k| *k != "id").collect();
        match bodies.as_slice() {
            [k] if k.as_str() == "error" => {
                failed = true;
                let why = obj[*k]
                    .as_str()
                    .ok_or_else(|| at("error is not a string".into()))?;
                if !why.starts_with(&format!("line {number}: ")) {
                    return Err(at("the error does not start with its line number".into()));
                }
                if why.contains("internal error") {
                    return Err(at(
                        "an internal error (a panic or a broken invariant)".into()
                    ));
                }
            }
            [k] if k.as_str() == "value" => {
                obj[*k]
                    .as_f64()
                    .ok_or_else(|| at("value is not a number".into()))?;
            }
            [k] if k.as_str() == "asg" => lobe(&obj[*k]).map_err(at)?,
            [k] if k.as_str() == "asgs" => {
                let gs = obj[*k].as_array().filter(|a| !a.is_empty());
                for g in gs.ok_or_else(|| at("asgs is not a non-empty array".into()))? {
                    lobe(g).map_err(at)?;
                }
            }
            _ => {
                return Err(at(format!(
                    "keys {bodies:?}: want one of value/asg/asgs/error"
                )))
            }
        }
    }
    if all_ok == failed {
        return Err(format!("all_ok = {all_ok} but a line failed = {failed}"));
    }
    Ok(())
}

/// An answered lobe: the seven keys, finite numbers, a valid ASG (`log_c` null only with c = 0).
fn lobe(g: &Value) -> Result<(), String> {
    let obj = g.as_object().ok_or("a lobe is not an object")?;
    let keys: Vec<&str> = obj.keys().map(String::as_str).collect();
    let mut sorted = keys.clone();
    sorted.sort_unstable();
    if sorted != ["c", "lambda", "log_c", "mu", "x", "y", "z"] {
        return Err(format!("lobe keys {keys:?}"));
    }
    let num = |k: &str| {
        obj[k]
            .as_f64()
            .ok_or(format!("lobe {k} is not a number: {g}"))
    };
    let axis = |k: &str| -> Result<Vec3<f64>, String> {
        let a = obj[k].as_array().filter(|a| a.len() == 3);
        let a = a.ok_or(format!("lobe {k} is not 3 numbers"))?;
        let c = |i: usize| {
            a[i].as_f64()
                .ok_or(format!("lobe {k}[{i}] is not a number"))
        };
        Ok(Vec3::new(c(0)?, c(1)?, c(2)?))
    };
    let c = num("c")?;
    if obj["log_c"].is_null() != (c == 0.0 && obj["log_c"].is_null()) {
        return Err(format!("log_c null with c = {c}"));
    }
    let frame = Frame::new(axis("x")?, axis("y")?, axis("z")?).map_err(|e| e.to_string())?;
    Asg::new(frame, num("lambda")?, num("mu")?, c).map_err(|e| format!("answer lobe: {e}"))?;
    Ok(())
}

/// The GPU backend against the CPU backend in f32 on the same stream: every line the request
/// parser rejects gets the identical error line from both (one parser); every other line is
/// answered by both (its numbers may differ within the kernels' bounds, and a line may fail on
/// one backend only where its result is at the edge of f32's range).
pub fn check_same_request_errors(input: &[u8], cpu: &[u8], gpu: &[u8]) -> Result<(), String> {
    let (cpu, gpu) = (String::from_utf8_lossy(cpu), String::from_utf8_lossy(gpu));
    let (cpu, gpu): (Vec<&str>, Vec<&str>) = (cpu.lines().collect(), gpu.lines().collect());
    let requests = request_lines(input);
    if cpu.len() != requests.len() || gpu.len() != requests.len() {
        return Err(format!(
            "{} requests, {} CPU and {} GPU answers",
            requests.len(),
            cpu.len(),
            gpu.len()
        ));
    }
    for ((&(number, request), c), g) in requests.iter().zip(&cpu).zip(&gpu) {
        let rejected = parse_line::<f32>(request).is_some_and(|p| p.request.is_err());
        if rejected && c != g {
            return Err(format!("line {number}: CPU says {c}\n  GPU says {g}"));
        }
    }
    Ok(())
}

/// The scene loader: JSON bytes → [`asg::render::scene::Scene::from_json`]. A scene it accepts
/// must validate again, prepare its materials, and render (at 2×2 pixels, under its directional
/// lights and one SG) to finite pixels: an accepted scene gives no silently wrong number.
pub fn scene(data: &[u8]) -> Result<(), String> {
    use asg::render::scene::Scene;
    let Ok(text) = std::str::from_utf8(data) else {
        return Ok(());
    };
    let mut scene = match Scene::from_json(text) {
        Ok(s) => s,
        Err(e) if e.to_string().is_empty() => return Err("an empty error message".into()),
        Err(_) => return Ok(()),
    };
    scene
        .validate()
        .map_err(|e| format!("accepted, then invalid: {e}"))?;
    let prepared =
        asg::render::prepare(&scene).map_err(|e| format!("accepted, not prepared: {e}"))?;
    (scene.camera.width, scene.camera.height) = (2, 2);
    let sky = asg::render::sgfit::RgbSg::new(Vec3::new(0.0, 0.0, 1.0), 4.0, [1.0, 0.8, 0.6])
        .map_err(|e| e.to_string())?;
    let img = asg::render::render_cpu(&scene, &prepared, &[sky], WarpMethod::Full);
    if let Some(p) = img.pixels.iter().find(|p| !p.iter().all(|c| c.is_finite())) {
        return Err(format!("accepted scene renders a pixel {p:?}"));
    }
    Ok(())
}

/// The EXR environment loader: bytes as a file → [`asg::render::envmap::EnvMap::read_exr`]. A map
/// it accepts is lat-long (width = 2 height), within [`asg::render::envmap::MAX_TEXELS`], every
/// texel finite and non-negative.
pub fn envmap(data: &[u8]) -> Result<(), String> {
    use asg::render::envmap::{EnvMap, MAX_TEXELS};
    let dir = if std::path::Path::new("/dev/shm").is_dir() {
        std::path::PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    let path = dir.join(format!(
        "asg-fuzz-{}-{:?}.exr",
        std::process::id(),
        std::thread::current().id()
    ));
    std::fs::File::create(&path)
        .and_then(|mut f| f.write_all(data))
        .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    let map = EnvMap::read_exr(&path);
    let _ = std::fs::remove_file(&path);
    let Ok(map) = map else {
        return Ok(());
    };
    let (w, h) = (map.width(), map.height());
    if w != 2 * h || h == 0 || w * h > MAX_TEXELS || map.texels().len() != w * h {
        return Err(format!(
            "accepted a {w}x{h} map with {} texels",
            map.texels().len()
        ));
    }
    match map
        .texels()
        .iter()
        .find(|t| !t.iter().all(|c| c.is_finite() && *c >= 0.0))
    {
        Some(t) => Err(format!("accepted a texel {t:?}")),
        None => Ok(()),
    }
}

/// Numbers from the fuzzer's bytes: each is a raw f64 bit pattern, a special value (zeros,
/// infinities, NaN, extremes, the methods' switch points), a small multiple of 1/8 or a power
/// of ten, picked by a tag byte, so that both valid and invalid inputs are common.
struct Numbers<'a>(&'a [u8]);

impl Numbers<'_> {
    fn byte(&mut self) -> u8 {
        let (&b, rest) = self.0.split_first().unwrap_or((&0, &[]));
        self.0 = rest;
        b
    }

    fn next(&mut self) -> f64 {
        const SPECIAL: [f64; 16] = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MAX,
            f64::MIN_POSITIVE,
            1e-300,
            1e300,
            8.0,
            f32::MAX as f64,
            1e39,
            1e-45,
            0.5,
        ];
        let tag = self.byte();
        match tag % 4 {
            0 => f64::from_bits(u64::from_le_bytes(std::array::from_fn(|_| self.byte()))),
            1 => SPECIAL[usize::from(tag / 4) % SPECIAL.len()],
            2 => f64::from(self.byte() as i8) / 8.0,
            _ => 10f64.powf(f64::from(self.byte() as i8) / 8.0),
        }
    }

    fn vec(&mut self) -> Vec3<f64> {
        Vec3::new(self.next(), self.next(), self.next())
    }

    /// A frame: most often rotated from a normalised axis (valid), else three raw axes (mostly
    /// invalid: the constructor must say why).
    fn frame(&mut self) -> Result<Frame<f64>, asg::Error> {
        if self.byte() % 8 == 0 {
            return Frame::new(self.vec(), self.vec(), self.vec());
        }
        let f = Frame::from_axis(self.vec().normalize())?;
        let t = self.next();
        let (s, c) = (t.sin(), t.cos());
        Frame::new(f.x() * c + f.y() * s, f.y() * c - f.x() * s, f.z())
    }

    fn asg(&mut self) -> Result<Asg<f64>, asg::Error> {
        let frame = self.frame()?;
        Asg::new(frame, self.next(), self.next(), self.next())
    }
}

/// The math operators on arbitrary inputs: two ASGs, an SG, a direction and NDF parameters from
/// the bytes (finite or not; constructors must reject what is invalid with a typed error), then
/// every operator and method in f64 and f32. Every result is finite (or a typed error), every
/// answered lobe valid, and the symmetric products symmetric.
pub fn math(data: &[u8]) -> Result<(), String> {
    let mut n = Numbers(data);
    let (a, b) = (n.asg(), n.asg());
    let sg = n.frame().and_then(|f| Sg::new(f.z(), n.next(), n.next()));
    let v = n.vec().normalize();
    let ndf = match n.byte() % 3 {
        0 => NdfModel::AshikhminShirley {
            nu: n.next(),
            nv: n.next(),
        },
        1 => NdfModel::Beckmann {
            ax: n.next(),
            ay: n.next(),
        },
        _ => NdfModel::Ggx {
            ax: n.next(),
            ay: n.next(),
        },
    };
    let (Ok(a), Ok(b), true) = (a, b, v.is_finite()) else {
        return Ok(());
    };
    ops::<f64>(&a, &b, sg.as_ref().ok(), v, ndf).map_err(|e| format!("f64: {e}"))?;
    let cast = |g: &Asg<f64>| {
        Frame::new(
            g.frame().x().cast(),
            g.frame().y().cast(),
            g.frame().z().cast(),
        )
        .and_then(|f| {
            Asg::with_log_amplitude(f, g.lambda() as f32, g.mu() as f32, g.log_c() as f32)
        })
    };
    let ndf32 = match ndf {
        NdfModel::AshikhminShirley { nu, nv } => NdfModel::AshikhminShirley {
            nu: nu as f32,
            nv: nv as f32,
        },
        NdfModel::Beckmann { ax, ay } => NdfModel::Beckmann {
            ax: ax as f32,
            ay: ay as f32,
        },
        NdfModel::Ggx { ax, ay } => NdfModel::Ggx {
            ax: ax as f32,
            ay: ay as f32,
        },
    };
    let sg32 = sg.ok().and_then(|s| {
        Sg::with_log_amplitude(s.axis().cast(), s.nu() as f32, s.log_c() as f32).ok()
    });
    if let (Ok(a), Ok(b)) = (cast(&a), cast(&b)) {
        ops::<f32>(&a, &b, sg32.as_ref(), v.cast(), ndf32).map_err(|e| format!("f32: {e}"))?;
    }
    Ok(())
}

/// Every operator and method on valid lobes in precision `T`.
fn ops<T: Real>(
    a: &Asg<T>,
    b: &Asg<T>,
    sg: Option<&Sg<T>>,
    v: Vec3<T>,
    ndf: NdfModel<T>,
) -> Result<(), String> {
    let finite = |x: T, what: &str| {
        if x.is_finite() {
            Ok(())
        } else {
            Err(format!("{what} = {x} for a = {a:?}, b = {b:?}"))
        }
    };
    let value = a.eval(v);
    if !(value == T::infinity() && overflows(a, v)) {
        finite(value, "eval")?;
    }
    if value < T::zero() {
        return Err(format!("eval = {value} < 0 for {a:?}"));
    }
    for m in IntegralMethod::ALL {
        if let Ok(x) = integral(a, m) {
            finite(x, m.name())?;
        }
    }
    for m in ProductMethod::ALL {
        let (ab, ba) = (product(a, b, m), product(b, a, m));
        for g in [&ab, &ba] {
            valid(g).map_err(|e| format!("product {}: {e} for a = {a:?}, b = {b:?}", m.name()))?;
        }
        // a·b = b·a: the same lobe, so the same integral (to the method's own conditioning).
        if let (Ok(x), Ok(y)) = (
            inner::inner_asg_asg(a, b, m, IntegralMethod::Exact),
            inner::inner_asg_asg(b, a, m, IntegralMethod::Exact),
        ) {
            finite(x, "inner a,b")?;
            // The conditioning of a lobe of bandwidth b under the rounding of its directions:
            // exp(−b y²) moves by 2√b·y·δ, i.e. by about 2√b·eps relative across the lobe's width
            // (docs/math.md §8.4); with the frames' and the product's own rounding, 16√b·eps.
            let b_max = [a.lambda(), a.mu(), b.lambda(), b.mu()]
                .into_iter()
                .fold(0.0f64, |m, x| m.max(x.f64()));
            let conditioning = 16.0 * b_max.sqrt() * T::EPSILON_F64;
            let rel = T::of((T::EPSILON_F64 * 1e10).min(1e-2).max(conditioning));
            let tol = rel * x.abs().max(y.abs()) + T::min_positive_value();
            if (x - y).abs() > tol {
                return Err(format!(
                    "inner {}: a·b = {x} but b·a = {y} for a = {a:?}, b = {b:?}",
                    m.name()
                ));
            }
        }
    }
    if let Some(sg) = sg {
        if let Ok(g) = convolve(a, sg) {
            valid(&g).map_err(|e| format!("convolve: {e}"))?;
        }
        if let Ok(x) = inner::inner_asg_sg(a, sg) {
            finite(x, "inner asg,sg")?;
        }
    }
    for m in WarpMethod::ALL {
        if let Ok(g) = warp(a, v, m) {
            valid(&g).map_err(|e| format!("warp {}: {e}", m.name()))?;
        }
    }
    if ndf.validate().is_ok() {
        if let Ok(lobes) = ndf.lobes(a.frame()) {
            for g in &lobes {
                valid(g).map_err(|e| format!("ndf {}: {e}", ndf.name()))?;
            }
        }
    }
    Ok(())
}

/// True when `+∞` is the correctly rounded value of `a.eval(v)`: `ln G(v)`, in f64 from the same
/// lobe, is beyond `ln T::MAX` (an amplitude that only the log form holds, e.g. `log c` = 202 in
/// f32), with a margin for the f32 rounding of the exponent's terms.
fn overflows<T: Real>(a: &Asg<T>, v: Vec3<T>) -> bool {
    let (g, v) = (a.cast::<f64>(), v.cast::<f64>());
    let l = g.frame().to_local(v);
    let (x2, y2) = (g.lambda() * l.x * l.x, g.mu() * l.y * l.y);
    let slack = 1e-5 * (g.log_c().abs() + x2 + y2) + 1e-3;
    g.log_eval(v) > T::max_value().f64().ln() - slack
}

/// A lobe an operator handed out: finite unit axes, finite bandwidths `>= 0`, `log c` finite or
/// `-inf`.
fn valid<T: Real>(g: &Asg<T>) -> Result<(), String> {
    let f = g.frame();
    let unit = |v: Vec3<T>| v.is_finite() && (v.length().f64() - 1.0).abs() < 1e-3;
    if !(unit(f.x()) && unit(f.y()) && unit(f.z())) {
        return Err(format!("axes not unit: {g:?}"));
    }
    let band = |x: T| x.is_finite() && x >= T::zero();
    if !(band(g.lambda()) && band(g.mu())) {
        return Err(format!("bandwidths: {g:?}"));
    }
    if g.log_c().is_nan() || g.log_c() == T::infinity() {
        return Err(format!("log c: {g:?}"));
    }
    Ok(())
}

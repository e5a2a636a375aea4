//! `asg eval` driven as a program, through stdin and stdout: the JSON Lines contract of DESIGN.md.
#![cfg(feature = "cli")]

use std::io::Write;
use std::process::{Command, Stdio};

use anyhow::{anyhow, ensure, Context, Result};
use asg::math::integral::{integral, IntegralMethod};
use asg::math::product::{product, ProductMethod};
use asg::math::{Asg, Frame, Vec3};
use serde_json::{json, Value};

/// Runs `asg <args>` with `input` on stdin; returns stdout's lines parsed as JSON and the exit code.
fn run(args: &[&str], input: &str) -> Result<(Vec<Value>, i32)> {
    let (lines, code, _) = run_env(args, input, &[])?;
    Ok((lines, code))
}

/// As [`run`], with extra environment variables, also returning stderr.
fn run_env(args: &[&str], input: &str, env: &[(&str, &str)]) -> Result<(Vec<Value>, i32, String)> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_asg"))
        .args(args)
        .envs(env.iter().copied())
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .context("starting asg")?;
    let mut stdin = child.stdin.take().context("no stdin")?;
    let input = input.to_owned();
    let writer = std::thread::spawn(move || stdin.write_all(input.as_bytes()));
    let out = child.wait_with_output().context("waiting for asg")?;
    writer
        .join()
        .map_err(|_| anyhow!("stdin writer panicked"))?
        .context("writing stdin")?;
    let stdout = String::from_utf8(out.stdout).context("stdout is not UTF-8")?;
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let lines = stdout
        .lines()
        .map(|l| serde_json::from_str(l).with_context(|| format!("answer is not JSON: {l}")))
        .collect::<Result<Vec<Value>>>()?;
    let code = out.status.code().context("killed by a signal")?;
    Ok((lines, code, stderr))
}

fn eval(input: &str) -> Result<(Vec<Value>, i32)> {
    run(&["eval"], input)
}

fn lines(requests: &[Value]) -> String {
    requests.iter().map(|r| format!("{r}\n")).collect()
}

fn asg_json(z: [f64; 3], x: [f64; 3], lambda: f64, mu: f64, c: f64) -> Value {
    let (zv, xv) = (Vec3::from_array(z), Vec3::from_array(x));
    let y = zv.cross(xv).to_array();
    json!({"x": x, "y": y, "z": z, "lambda": lambda, "mu": mu, "c": c})
}

fn lobe_a() -> Value {
    asg_json([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], 20.0, 5.0, 1.5)
}

fn lobe_b() -> Value {
    asg_json([0.0, 0.6, 0.8], [1.0, 0.0, 0.0], 10.0, 4.0, 0.7)
}

fn sg() -> Value {
    json!({"p": [0.0, 0.6, 0.8], "nu": 30.0, "c": 2.0})
}

fn lib_asg(v: &Value) -> Result<Asg<f64>> {
    let vec = |k: &str| -> Result<Vec3<f64>> {
        let a = v[k].as_array().context("axis")?;
        let c = |i: usize| a[i].as_f64().context("component");
        Ok(Vec3::new(c(0)?, c(1)?, c(2)?))
    };
    let num = |k: &str| v[k].as_f64().with_context(|| format!("field {k}"));
    Ok(Asg::new(
        Frame::new(vec("x")?, vec("y")?, vec("z")?)?,
        num("lambda")?,
        num("mu")?,
        num("c")?,
    )?)
}

fn value(answer: &Value) -> Result<f64> {
    answer["value"]
        .as_f64()
        .with_context(|| format!("no \"value\" in {answer}"))
}

fn error(answer: &Value) -> Result<&str> {
    answer["error"]
        .as_str()
        .with_context(|| format!("no \"error\" in {answer}"))
}

fn close(got: f64, want: f64, rel: f64) -> bool {
    (got - want).abs() <= rel * want.abs().max(1e-300)
}

/// One request per op and method, each with a distinct id.
fn every_request() -> Vec<Value> {
    let mut r = vec![
        json!({"op": "eval", "asg": lobe_a(), "v": [0.0, 0.6, 0.8]}),
        json!({"op": "integral", "asg": lobe_a()}),
        json!({"op": "product", "a": lobe_a(), "b": lobe_b()}),
        json!({"op": "convolve", "asg": lobe_a(), "sg": sg()}),
        json!({"op": "inner", "asg": lobe_a(), "sg": sg()}),
        json!({"op": "inner", "a": lobe_a(), "b": lobe_b()}),
    ];
    for m in IntegralMethod::ALL {
        r.push(json!({"op": "integral", "method": m.name(), "asg": lobe_a()}));
        r.push(json!({"op": "inner", "integral_method": m.name(), "a": lobe_a(), "b": lobe_b()}));
    }
    for m in ProductMethod::ALL {
        r.push(json!({"op": "product", "method": m.name(), "a": lobe_a(), "b": lobe_b()}));
        r.push(json!({"op": "inner", "method": m.name(), "a": lobe_a(), "b": lobe_b()}));
    }
    for (i, req) in r.iter_mut().enumerate() {
        req["id"] = json!(i);
    }
    r
}

fn expect_keys(req: &Value, answer: &Value) -> Result<()> {
    ensure!(
        answer["id"] == req["id"],
        "id not echoed: {req} -> {answer}"
    );
    ensure!(answer.get("error").is_none(), "{req} -> {answer}");
    match req["op"].as_str() {
        Some("product" | "convolve") => {
            let g = &answer["asg"];
            for k in ["x", "y", "z"] {
                ensure!(g[k].as_array().map(Vec::len) == Some(3), "{k} in {answer}");
            }
            for k in ["lambda", "mu", "c", "log_c"] {
                ensure!(g[k].is_number(), "{k} in {answer}");
            }
            lib_asg(g).with_context(|| format!("answer is not a valid ASG: {answer}"))?;
        }
        _ => {
            ensure!(value(answer)?.is_finite(), "{answer}");
        }
    }
    Ok(())
}

#[test]
fn every_op_and_method_is_answered_with_the_right_keys() -> Result<()> {
    let reqs = every_request();
    let (answers, code) = eval(&lines(&reqs))?;
    ensure!(
        answers.len() == reqs.len(),
        "{} answers for {} requests",
        answers.len(),
        reqs.len()
    );
    for (req, answer) in reqs.iter().zip(&answers) {
        expect_keys(req, answer)?;
    }
    ensure!(code == 0, "a clean stream must exit 0, got {code}");
    Ok(())
}

#[test]
fn values_match_the_library() -> Result<()> {
    let (a, b) = (lib_asg(&lobe_a())?, lib_asg(&lobe_b())?);
    let v = Vec3::new(0.0, 0.6, 0.8);
    let reqs = [
        json!({"op": "eval", "asg": lobe_a(), "v": [0.0, 0.6, 0.8]}),
        json!({"op": "integral", "method": "closed", "asg": lobe_a()}),
        json!({"op": "integral", "asg": lobe_b()}),
        json!({"op": "product", "method": "paper", "a": lobe_a(), "b": lobe_b()}),
    ];
    let (answers, code) = eval(&lines(&reqs))?;
    ensure!(code == 0 && answers.len() == 4, "{answers:?}");
    ensure!(
        close(value(&answers[0])?, a.eval(v), 1e-12),
        "{}",
        answers[0]
    );
    let closed = integral(&a, IntegralMethod::from_name("closed").context("closed")?)?;
    ensure!(close(value(&answers[1])?, closed, 1e-12), "{}", answers[1]);
    ensure!(close(
        value(&answers[2])?,
        integral(&b, IntegralMethod::Exact)?,
        1e-12
    ));
    let p = product(&a, &b, ProductMethod::Paper);
    let got = lib_asg(&answers[3]["asg"])?;
    ensure!(close(got.lambda(), p.lambda(), 1e-12) && close(got.mu(), p.mu(), 1e-12));
    ensure!(close(got.c(), p.c(), 1e-12), "{} vs {}", got.c(), p.c());
    let lc = answers[3]["asg"]["log_c"].as_f64().context("log_c")?;
    ensure!(close(lc, p.log_c(), 1e-12));
    for k in 0..40 {
        let t = f64::from(k) * 0.07;
        let w = Vec3::new(t.sin() * 0.3, t.sin() * 0.95, t.cos()).normalize();
        ensure!(close(got.eval(w), p.eval(w), 1e-9) || (got.eval(w) - p.eval(w)).abs() < 1e-15);
    }
    Ok(())
}

/// Independent of the library: for λ = μ = ν the integral is `c π (1 − e^{−ν}) / ν`.
#[test]
fn isotropic_integral_matches_the_closed_form() -> Result<()> {
    let nus = [0.01, 0.5, 3.0, 4.9, 5.1, 20.0, 300.0];
    let reqs: Vec<Value> = nus
        .iter()
        .map(|&nu| json!({"op": "integral", "asg": asg_json([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], nu, nu, 2.5)}))
        .collect();
    let (answers, code) = eval(&lines(&reqs))?;
    ensure!(code == 0 && answers.len() == nus.len(), "{answers:?}");
    for (nu, a) in nus.iter().zip(&answers) {
        let want = 2.5 * std::f64::consts::PI * (-(-nu).exp_m1()) / nu;
        let got = value(a)?;
        ensure!(close(got, want, 1e-4), "nu = {nu}: {got} vs {want}");
    }
    Ok(())
}

#[test]
fn ids_of_any_json_type_are_echoed() -> Result<()> {
    let ids = [
        json!("a string"),
        json!(7),
        json!(-1.5),
        json!(null),
        json!([1, {"k": true}]),
    ];
    let reqs: Vec<Value> = ids
        .iter()
        .map(|id| json!({"id": id, "op": "integral", "asg": lobe_a()}))
        .collect();
    let mut input = lines(&reqs);
    // An id on a bad request is echoed too, and a request without id gets none.
    input.push_str(&format!("{}\n", json!({"id": "bad", "op": "integral"})));
    input.push_str(&format!("{}\n", json!({"op": "integral", "asg": lobe_a()})));
    let (answers, code) = eval(&input)?;
    ensure!(answers.len() == ids.len() + 2);
    for (id, a) in ids.iter().zip(&answers) {
        ensure!(a.get("id") == Some(id), "{a}");
    }
    ensure!(answers[ids.len()]["id"] == json!("bad") && answers[ids.len()].get("error").is_some());
    ensure!(answers[ids.len() + 1].get("id").is_none());
    ensure!(code == 1);
    Ok(())
}

#[test]
fn bad_lines_are_answered_with_errors_that_name_the_field_and_the_stream_goes_on() -> Result<()> {
    let a = lobe_a();
    let mut non_unit = lobe_a();
    non_unit["x"] = json!([1.0, 0.0, 0.1]);
    let mut non_orthogonal = lobe_a();
    non_orthogonal["y"] = json!([0.6, 0.8, 0.0]);
    let mut negative = lobe_a();
    negative["mu"] = json!(-2.0);
    let mut missing = lobe_a();
    if let Some(m) = missing.as_object_mut() {
        m.remove("lambda");
    }
    let nan_line = format!(r#"{{"op":"integral","asg":{}}}"#, a).replace("20.0", "NaN");
    let huge_line = format!(r#"{{"op":"integral","asg":{}}}"#, a).replace("20.0", "1e400");
    // (line, words the error must contain)
    let bad: Vec<(String, Vec<&str>)> = vec![
        ("{not json".into(), vec!["line 1", "not valid JSON"]),
        (nan_line, vec!["lambda", "NaN"]),
        (huge_line, vec!["lambda", "finite"]),
        (
            json!({"op": "integral", "asg": negative}).to_string(),
            vec!["asg.mu", "-2"],
        ),
        (
            json!({"op": "integral", "asg": non_unit}).to_string(),
            vec!["asg.x", "length"],
        ),
        (
            json!({"op": "eval", "asg": non_orthogonal, "v": [0, 0, 1]}).to_string(),
            vec!["asg", "orthogonal"],
        ),
        (
            json!({"op": "eval", "asg": a, "v": [0, 0, 2]}).to_string(),
            vec!["\"v\"", "length"],
        ),
        (
            json!({"op": "frobnicate", "asg": a}).to_string(),
            vec!["op", "frobnicate"],
        ),
        (
            json!({"op": "integral", "method": "magic", "asg": a}).to_string(),
            vec!["method", "magic", "exact"],
        ),
        (
            json!({"op": "product", "method": "magic", "a": a, "b": a}).to_string(),
            vec!["method", "magic", "laplace"],
        ),
        (
            json!({"op": "inner", "integral_method": "x", "a": a, "b": a}).to_string(),
            vec!["integral_method"],
        ),
        (
            json!({"op": "integral", "asg": missing}).to_string(),
            vec!["missing", "asg.lambda"],
        ),
        (
            json!({"op": "product", "a": a}).to_string(),
            vec!["missing", "\"b\""],
        ),
        (json!({"asg": a}).to_string(), vec!["missing", "op"]),
        (
            json!({"op": "integral", "asg": a, "methd": "exact"}).to_string(),
            vec!["unknown field", "methd"],
        ),
        (
            json!({"op": "eval", "asg": a, "v": "up"}).to_string(),
            vec!["\"v\"", "array"],
        ),
        (
            json!({"op": "convolve", "asg": a, "sg": {"p": [0, 0, 1], "nu": "big", "c": 1}})
                .to_string(),
            vec!["sg.nu", "number"],
        ),
        ("[1, 2, 3]".into(), vec!["object"]),
        (
            json!({"op": "ndf", "model": "ashikhmin-shirley"}).to_string(),
            vec!["ndf", "not implemented"],
        ),
        (
            json!({"op": "warp", "o": [0, 0, 1]}).to_string(),
            vec!["warp", "not implemented"],
        ),
    ];
    let good = json!({"op": "integral", "asg": a}).to_string();
    let mut input = String::new();
    for (line, _) in &bad {
        input.push_str(line);
        input.push('\n');
        input.push_str(&good);
        input.push('\n');
    }
    let (answers, code) = eval(&input)?;
    ensure!(answers.len() == 2 * bad.len(), "{} answers", answers.len());
    for (i, (line, words)) in bad.iter().enumerate() {
        let msg = error(&answers[2 * i])?;
        ensure!(msg.starts_with(&format!("line {}: ", 2 * i + 1)), "{msg}");
        for w in words {
            ensure!(
                msg.contains(w),
                "error for {line}\n  is {msg}\n  and does not mention {w}"
            );
        }
        value(&answers[2 * i + 1]).with_context(|| format!("good line after {line}"))?;
    }
    ensure!(code == 1, "exit code {code} after bad lines");
    Ok(())
}

#[test]
fn blank_lines_are_skipped_and_a_clean_stream_exits_zero() -> Result<()> {
    let good = json!({"op": "integral", "asg": lobe_a()}).to_string();
    let (answers, code) = eval(&format!("\n{good}\r\n   \n{good}"))?;
    ensure!(answers.len() == 2 && code == 0, "{answers:?} {code}");
    let (answers, code) = eval("")?;
    ensure!(answers.is_empty() && code == 0);
    Ok(())
}

#[test]
fn non_finite_results_are_error_lines_and_tiny_amplitudes_keep_log_c() -> Result<()> {
    let big = asg_json([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], 8.0, 2.0, 1e300);
    let tiny = asg_json([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], 8.0, 2.0, 1e-200);
    let reqs = [
        json!({"op": "product", "a": big, "b": big}),
        json!({"op": "product", "a": tiny, "b": tiny}),
        json!({"op": "integral", "method": "simple", "asg": asg_json([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], 8.0, 0.0, 1.0)}),
    ];
    let (answers, code) = eval(&lines(&reqs))?;
    ensure!(answers.len() == 3 && code == 1);
    ensure!(error(&answers[0])?.contains("overflows"), "{}", answers[0]);
    let g = &answers[1]["asg"];
    ensure!(g["c"].as_f64() == Some(0.0), "{g}");
    let lc = g["log_c"].as_f64().context("log_c")?;
    ensure!(close(lc, -400.0 * std::f64::consts::LN_10, 1e-9), "{lc}");
    ensure!(error(&answers[2])?.contains("simple"), "{}", answers[2]);
    Ok(())
}

#[test]
fn an_answered_asg_is_a_valid_request_lobe() -> Result<()> {
    let (answers, _) = eval(&lines(&[
        json!({"op": "product", "a": lobe_a(), "b": lobe_b()}),
    ]))?;
    let g = answers[0]["asg"].clone();
    let (again, code) = eval(&lines(&[json!({"op": "integral", "asg": g})]))?;
    ensure!(code == 0 && value(&again[0])? > 0.0, "{again:?}");
    Ok(())
}

#[test]
fn f32_precision_answers_close_to_f64() -> Result<()> {
    let reqs = every_request();
    let input = lines(&reqs);
    let (f64s, c64) = run(&["eval", "--precision", "f64"], &input)?;
    let (f32s, c32) = run(&["eval", "--precision", "f32"], &input)?;
    ensure!(c64 == 0 && c32 == 0 && f32s.len() == reqs.len());
    for ((req, a32), a64) in reqs.iter().zip(&f32s).zip(&f64s) {
        expect_keys(req, a32)?;
        if let (Some(x), Some(y)) = (a32["value"].as_f64(), a64["value"].as_f64()) {
            ensure!(close(x, y, 1e-3), "{req}: f32 {x} vs f64 {y}");
        }
    }
    // Inputs are validated after rounding to f32.
    let huge = asg_json([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], 1e39, 2.0, 1.0);
    let (answers, code) = run(
        &["eval", "--precision", "f32"],
        &lines(&[json!({"op": "integral", "asg": huge})]),
    )?;
    ensure!(
        code == 1
            && error(&answers[0])?.contains("asg.lambda")
            && error(&answers[0])?.contains("f32")
    );
    Ok(())
}

/// True when `CI` or `ASG_REQUIRE_GPU` is set: then a missing Vulkan device fails the GPU tests.
fn gpu_required() -> bool {
    let set = |name: &str| {
        std::env::var(name).is_ok_and(|v| {
            let v = v.trim().to_ascii_lowercase();
            !v.is_empty() && v != "0" && v != "false" && v != "no"
        })
    };
    set("CI") || set("ASG_REQUIRE_GPU")
}

/// Whether `asg eval --backend gpu` finds a Vulkan device. Without one, prints `SKIP` and returns
/// false, unless [`gpu_required`]: then it fails.
fn gpu_available(test: &str) -> Result<bool> {
    let probe = lines(&[json!({"op": "eval", "asg": lobe_a(), "v": [0.0, 0.0, 1.0]})]);
    let (answers, _) = run(&["eval", "--backend", "gpu"], &probe)?;
    let why = answers
        .first()
        .and_then(|a| a["error"].as_str())
        .filter(|e| e.contains("no Vulkan device"));
    match why {
        None => Ok(true),
        Some(why) if !gpu_required() => {
            eprintln!("SKIP {test}: {why} (set CI=true or ASG_REQUIRE_GPU=1 to fail)");
            Ok(false)
        }
        Some(why) => Err(anyhow!(
            "{test}: a Vulkan device is required (CI or ASG_REQUIRE_GPU is set) but: {why}"
        )),
    }
}

/// Validation messages the GPU backend printed (`ASG_VALIDATION=1`): none allowed.
fn ensure_no_validation_messages(stderr: &str) -> Result<()> {
    let messages: Vec<&str> = stderr
        .lines()
        .filter(|l| l.starts_with("vulkan: "))
        .collect();
    ensure!(
        messages.is_empty(),
        "{} validation message(s):\n{}",
        messages.len(),
        messages.join("\n")
    );
    Ok(())
}

#[test]
fn gpu_backend_answers_every_line_in_order_not_a_crash() -> Result<()> {
    if !gpu_available("gpu_backend_answers_every_line_in_order_not_a_crash")? {
        return Ok(());
    }
    let reqs = every_request();
    let mut input = lines(&reqs);
    input.push_str("{oops\n");
    let (answers, code, stderr) = run_env(&["eval", "--backend", "gpu"], &input, &[])?;
    ensure!(answers.len() == reqs.len() + 1, "{answers:?}");
    for (req, a) in reqs.iter().zip(&answers) {
        ensure!(a["id"] == req["id"], "order or id lost: {req} -> {a}");
        match (req["op"].as_str(), a["error"].as_str()) {
            (Some("eval"), _) => expect_keys(req, a)?,
            // An op whose kernel is not wired yet says so; a wired one answers in full.
            (_, Some(why)) => ensure!(why.contains("GPU backend"), "{req} -> {a}"),
            (_, None) => expect_keys(req, a)?,
        }
    }
    ensure!(error(&answers[reqs.len()])?.contains("not valid JSON"));
    ensure!(
        code == 1,
        "a bad line must make the exit code 1, got {code}"
    );
    ensure_no_validation_messages(&stderr)?;
    // GPU is f32 only: asking for f64 is a usage error (exit 2), not a silent downgrade.
    let (answers, code) = run(&["eval", "--backend", "gpu", "--precision", "f64"], "")?;
    ensure!(answers.is_empty() && code == 2, "{code}");
    Ok(())
}

/// Deterministic eval requests: bandwidths 0.1..1000 (log-spaced), amplitudes 0.1..10, frames of
/// both handednesses, directions within a few lobe widths of the axis (so the exponent stays in
/// -20..3 and most values are far from zero) plus a few in the lower hemisphere (exactly 0).
fn eval_requests(n: usize) -> Vec<Value> {
    (0..n)
        .map(|i| {
            let t = i as f64;
            let frac = |k: f64| (t * k).fract();
            let zc = 1.0 - 2.0 * (t + 0.5) / n as f64;
            let r = (1.0 - zc * zc).sqrt();
            let phi = t * 2.399_963_229_728_653;
            let z = Vec3::new(r * phi.cos(), r * phi.sin(), zc);
            let f = Frame::from_axis(z).expect("unit axis");
            let (x, y) = if i % 2 == 0 {
                (f.x(), f.y())
            } else {
                (f.x(), -f.y())
            };
            let lambda = 0.1 * 1e4f64.powf(frac(0.618_034));
            let mu = 0.1 * 1e4f64.powf(frac(0.414_214));
            let c = 0.1 * 100f64.powf(frac(0.732_051));
            let (a, b) = (frac(0.236_068) * 6.0 - 3.0, frac(0.317_837) * 6.0 - 3.0);
            let w = if i % 37 == 5 { -1.0 } else { 1.0 };
            let v =
                (x * (a / (lambda.sqrt() + 1.0)) + y * (b / (mu.sqrt() + 1.0)) + z * w).normalize();
            json!({
                "op": "eval",
                "asg": {"x": x.to_array(), "y": y.to_array(), "z": z.to_array(),
                        "lambda": lambda, "mu": mu, "c": c},
                "v": v.to_array(),
            })
        })
        .collect()
}

/// `--backend gpu` eval answers against `--backend cpu --precision f32`, with other ops and a bad
/// line interleaved, ids of several JSON types.
///
/// Bound: `|gpu - cpu| <= 1e-5 |cpu| + 1e-30`. Both compute the same f32 formula
/// `c max(v.z, 0) exp(-λ (v.x)^2 - μ (v.y)^2)`; they differ in the order of the dot products'
/// roundings (an exponent error of a few eps times λ|v.x| + μ|v.y|, below 1e-6 here) and in the
/// device's `exp`, which GLSL allows `3 + 2|e|` ulp (at most 43 ulp = 5e-6 for |e| <= 20).
#[test]
fn gpu_eval_matches_cpu_f32_in_order_with_ids() -> Result<()> {
    if !gpu_available("gpu_eval_matches_cpu_f32_in_order_with_ids")? {
        return Ok(());
    }
    let mut reqs = Vec::new();
    let evals = eval_requests(600);
    let others = every_request();
    for (i, e) in evals.into_iter().enumerate() {
        reqs.push(e);
        // Interleave the other ops (each with and without a method) between the evals.
        if i % 20 == 3 {
            reqs.push(others[(i / 20) % others.len()].clone());
        }
    }
    for (i, r) in reqs.iter_mut().enumerate() {
        r["id"] = match i % 3 {
            0 => json!(i),
            1 => json!(format!("req-{i}")),
            _ => json!({"n": i}),
        };
    }
    let mut input = lines(&reqs);
    input.push_str("not json\n");
    let (gpu, gpu_code, stderr) = run_env(&["eval", "--backend", "gpu"], &input, &[])?;
    let (cpu, cpu_code) = run(&["eval", "--backend", "cpu", "--precision", "f32"], &input)?;
    ensure!(gpu.len() == reqs.len() + 1 && cpu.len() == reqs.len() + 1);
    ensure!(
        gpu_code == 1 && cpu_code == 1,
        "the bad last line makes both exit 1"
    );
    ensure!(error(&gpu[reqs.len()])?.contains("not valid JSON"));
    let (mut worst, mut evals, mut nonzero) = (0.0f64, 0, 0);
    for ((req, g), c) in reqs.iter().zip(&gpu).zip(&cpu) {
        ensure!(g["id"] == req["id"], "order or id lost: {req} -> {g}");
        ensure!(c["id"] == req["id"], "cpu: order or id lost: {req} -> {c}");
        if req["op"] != "eval" {
            continue;
        }
        let (got, want) = (value(g)?, value(c)?);
        let err = (got - want).abs();
        let tol = 1e-5 * want.abs() + 1e-30;
        ensure!(
            err <= tol,
            "{req}: gpu {got:e} vs cpu f32 {want:e}, |err| {err:e} > {tol:e}"
        );
        worst = worst.max(err / tol);
        evals += 1;
        if want > 1e-6 {
            nonzero += 1;
        }
    }
    eprintln!(
        "gpu eval vs cpu f32: {evals} values, {nonzero} > 1e-6, worst |err|/bound {worst:.3}"
    );
    ensure!(
        nonzero > evals * 3 / 4,
        "test values too sparse: {nonzero} of {evals}"
    );
    ensure_no_validation_messages(&stderr)?;
    Ok(())
}

/// Every other op and method through `--backend gpu` against `--backend cpu --precision f32`,
/// with requests that have no finite answer (the closed-form integral at mu = 0) mixed into the
/// batches: only those lines are errors, the others of the same batch are answered.
///
/// Bounds: values within `1e-4` relative; answered lobes: lambda and mu within `1e-4` relative
/// (+1e-6), log c and the axes within `1e-4` absolute. Both backends evaluate the same f32
/// formulas; they differ in operation order and in the device's `exp`/`log`/`sqrt` (a few ulp,
/// more through the product's Newton iterations and the integral's quadrature), well below 1e-4.
#[test]
fn gpu_ops_match_cpu_f32_and_out_of_domain_lines_stay_local() -> Result<()> {
    if !gpu_available("gpu_ops_match_cpu_f32_and_out_of_domain_lines_stay_local")? {
        return Ok(());
    }
    let flat = asg_json([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], 8.0, 0.0, 1.0);
    let mut reqs = every_request();
    let n = reqs.len();
    reqs.insert(
        3,
        json!({"op": "integral", "method": "closed", "asg": flat.clone()}),
    );
    reqs.push(json!({"op": "integral", "method": "closed", "asg": flat}));
    reqs.extend(every_request());
    for (i, r) in reqs.iter_mut().enumerate() {
        r["id"] = json!(i);
    }
    let bad = [3usize, n + 1];
    let input = lines(&reqs);
    let (gpu, gpu_code, stderr) = run_env(&["eval", "--backend", "gpu"], &input, &[])?;
    let (cpu, cpu_code) = run(&["eval", "--backend", "cpu", "--precision", "f32"], &input)?;
    ensure!(gpu.len() == reqs.len() && cpu.len() == reqs.len());
    ensure!(gpu_code == 1 && cpu_code == 1);
    let near = |a: &Value, b: &Value, rel: f64, abs: f64| -> Result<()> {
        let (x, y) = (a.as_f64().context("number")?, b.as_f64().context("number")?);
        ensure!((x - y).abs() <= rel * y.abs() + abs, "gpu {x} vs cpu {y}");
        Ok(())
    };
    for (i, ((req, g), c)) in reqs.iter().zip(&gpu).zip(&cpu).enumerate() {
        ensure!(g["id"] == req["id"], "order or id lost: {req} -> {g}");
        if bad.contains(&i) {
            ensure!(error(g)?.contains("no finite"), "{req} -> {g}");
            ensure!(c.get("error").is_some(), "cpu answered {req} -> {c}");
            continue;
        }
        expect_keys(req, g)?;
        if let Some(y) = c.get("value") {
            near(&g["value"], y, 1e-4, 1e-30).with_context(|| format!("{req}"))?;
        } else {
            let (ga, ca) = (&g["asg"], &c["asg"]);
            for k in ["lambda", "mu"] {
                near(&ga[k], &ca[k], 1e-4, 1e-6).with_context(|| format!("{k} of {req}"))?;
            }
            near(&ga["log_c"], &ca["log_c"], 0.0, 1e-4).with_context(|| format!("{req}"))?;
            for k in ["x", "y", "z"] {
                for j in 0..3 {
                    near(&ga[k][j], &ca[k][j], 0.0, 1e-4)
                        .with_context(|| format!("{k}[{j}] of {req}"))?;
                }
            }
        }
    }
    ensure_no_validation_messages(&stderr)?;
    Ok(())
}

/// Without a Vulkan device (forced here: a device name that matches nothing, and a loader that
/// finds no driver) every GPU request line is an error that says what to install, the stream goes
/// on, the exit code is 1, and nothing panics. The CPU backend never creates a context, so the
/// same environment does not disturb it; nor does the GPU backend for input with no valid request.
#[test]
fn gpu_backend_without_a_device_says_what_to_install() -> Result<()> {
    let reqs = every_request();
    let mut input = lines(&reqs);
    input.push_str("{oops\n");
    let hint = "apt-get install mesa-vulkan-drivers libvulkan1";
    for env in [
        // (Validation off: the layer need not be installed for this test.)
        [
            ("ASG_DEVICE", "no-such-device-anywhere"),
            ("ASG_VALIDATION", "0"),
        ],
        [
            ("VK_ICD_FILENAMES", "/nonexistent/icd.json"),
            ("VK_DRIVER_FILES", "/nonexistent/icd.json"),
        ],
    ] {
        let (answers, code, stderr) = run_env(&["eval", "--backend", "gpu"], &input, &env)?;
        ensure!(answers.len() == reqs.len() + 1, "{env:?}: {answers:?}");
        for (req, a) in reqs.iter().zip(&answers) {
            ensure!(
                a["id"] == req["id"],
                "{env:?}: order or id lost: {req} -> {a}"
            );
            let why = error(a)?;
            ensure!(
                why.contains(hint) && why.contains("GPU backend"),
                "{env:?}: {a}"
            );
        }
        ensure!(error(&answers[reqs.len()])?.contains("not valid JSON"));
        ensure!(code == 1, "{env:?}: exit code {code}");
        ensure!(!stderr.contains("panicked"), "{env:?}: {stderr}");

        let (answers, code, _) = run_env(&["eval", "--backend", "cpu"], &lines(&reqs), &env)?;
        ensure!(
            code == 0 && answers.len() == reqs.len(),
            "{env:?}: cpu backend disturbed"
        );
        let (answers, code, _) = run_env(&["eval", "--backend", "gpu"], "{oops\n", &env)?;
        ensure!(code == 1 && answers.len() == 1);
        ensure!(
            !error(&answers[0])?.contains(hint),
            "{env:?}: context made for no request"
        );
    }
    Ok(())
}

#[test]
fn the_example_file_is_answered_line_by_line() -> Result<()> {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/requests.jsonl"
    ))?;
    let (answers, code) = eval(&text)?;
    let requests = text.lines().filter(|l| !l.trim().is_empty()).count();
    ensure!(
        answers.len() == requests,
        "{} answers for {requests} requests",
        answers.len()
    );
    let errors = answers.iter().filter(|a| a.get("error").is_some()).count();
    ensure!(errors >= 2 && errors < requests / 2, "{errors} errors");
    ensure!(code == 1, "the example has deliberately bad lines");
    for m in IntegralMethod::ALL {
        ensure!(
            text.contains(&format!("\"method\":\"{}\"", m.name())),
            "example lacks {}",
            m.name()
        );
    }
    for m in ProductMethod::ALL {
        ensure!(
            text.contains(&format!("\"method\":\"{}\"", m.name())),
            "example lacks {}",
            m.name()
        );
    }
    Ok(())
}

#[test]
fn help_lists_every_op_and_method() -> Result<()> {
    let out = Command::new(env!("CARGO_BIN_EXE_asg"))
        .args(["eval", "--help"])
        .output()?;
    ensure!(out.status.success());
    let help = String::from_utf8(out.stdout)?;
    for op in [
        "eval", "integral", "product", "convolve", "inner", "ndf", "warp",
    ] {
        ensure!(
            help.contains(&format!("\"op\":\"{op}\"")),
            "help lacks op {op}"
        );
    }
    for m in IntegralMethod::ALL
        .map(IntegralMethod::name)
        .into_iter()
        .chain(ProductMethod::ALL.map(ProductMethod::name))
    {
        ensure!(
            help.lines()
                .any(|l| l.trim_start().starts_with(&format!("{m} "))),
            "help lacks method {m}"
        );
    }
    ensure!(help.contains("log_c"));
    Ok(())
}

#[test]
fn no_subcommand_points_at_asg_eval() -> Result<()> {
    let out = Command::new(env!("CARGO_BIN_EXE_asg")).output()?;
    ensure!(out.status.success());
    let text = String::from_utf8(out.stdout)?;
    ensure!(
        text.contains("asg eval") && text.contains("examples/requests.jsonl"),
        "{text}"
    );
    Ok(())
}

/// A caller that writes one request and waits for its answer (a co-process) must get it before
/// closing stdin: answers are flushed as soon as no more input is pending.
#[test]
fn answers_stream_before_stdin_closes() -> Result<()> {
    use std::io::BufRead;
    let mut child = Command::new(env!("CARGO_BIN_EXE_asg"))
        .arg("eval")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()?;
    let mut stdin = child.stdin.take().context("no stdin")?;
    let stdout = child.stdout.take().context("no stdout")?;
    let (tx, rx) = std::sync::mpsc::channel();
    let reader = std::thread::spawn(move || {
        for line in std::io::BufReader::new(stdout).lines() {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let timeout = std::time::Duration::from_secs(20);
    for id in 0..3 {
        writeln!(
            stdin,
            "{}",
            json!({"id": id, "op": "integral", "asg": lobe_a()})
        )?;
        stdin.flush()?;
        let line = rx
            .recv_timeout(timeout)
            .context("no answer before stdin closed")??;
        let answer: Value = serde_json::from_str(&line)?;
        ensure!(
            answer["id"] == json!(id) && value(&answer)? > 0.0,
            "{answer}"
        );
    }
    drop(stdin);
    ensure!(child.wait()?.success());
    reader.join().map_err(|_| anyhow!("reader panicked"))?;
    Ok(())
}

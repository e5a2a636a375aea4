//! `asg eval` driven as a program, through stdin and stdout: the JSON Lines contract of docs/eval.md.
#![cfg(feature = "cli")]

use std::io::Write;
use std::process::{Command, Stdio};

use anyhow::{anyhow, ensure, Context, Result};
use asg::math::inner::{inner_asg_sg, inner_asg_sg_paper, InnerSgMethod};
use asg::math::integral::{integral, IntegralMethod};
use asg::math::product::{product, ProductMethod};
use asg::math::warp::WarpMethod;
use asg::math::{Asg, Frame, Sg, Vec3};
use serde_json::{json, Value};

#[path = "common/stderr.rs"]
mod stderr;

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
    for m in InnerSgMethod::ALL {
        r.push(json!({"op": "inner", "method": m.name(), "asg": lobe_a(), "sg": sg()}));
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
    let lobe = |g: &Value| -> Result<()> {
        for k in ["x", "y", "z"] {
            ensure!(g[k].as_array().map(Vec::len) == Some(3), "{k} in {answer}");
        }
        for k in ["lambda", "mu", "c"] {
            ensure!(g[k].is_number(), "{k} in {answer}");
        }
        // log_c is null only for the zero lobe (a back-facing warp).
        ensure!(
            g["log_c"].is_number() || (g["log_c"].is_null() && g["c"] == json!(0.0)),
            "log_c in {answer}"
        );
        lib_asg(g).with_context(|| format!("answer is not a valid ASG: {answer}"))?;
        Ok(())
    };
    match (req["op"].as_str(), req["model"].as_str()) {
        (Some("ndf"), Some("ggx")) => {
            let gs = answer["asgs"].as_array().context("no \"asgs\"")?;
            ensure!(!gs.is_empty(), "{answer}");
            for g in gs {
                lobe(g)?;
            }
        }
        (Some("product" | "convolve" | "ndf" | "warp"), _) => lobe(&answer["asg"])?,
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
        json!({"op": "inner", "asg": lobe_a(), "sg": sg()}),
        json!({"op": "inner", "method": "paper", "asg": lobe_a(), "sg": sg()}),
    ];
    let (answers, code) = eval(&lines(&reqs))?;
    ensure!(code == 0 && answers.len() == 6, "{answers:?}");
    // inner ASG·SG: the Laplace route by default, the convolution route as "paper".
    let s = Sg::new(Vec3::new(0.0, 0.6, 0.8), 30.0, 2.0)?; // sg()
    let (laplace, paper) = (inner_asg_sg(&a, &s)?, inner_asg_sg_paper(&a, &s)?);
    ensure!(close(value(&answers[4])?, laplace, 1e-12), "{}", answers[4]);
    ensure!(close(value(&answers[5])?, paper, 1e-12), "{}", answers[5]);
    ensure!(!close(laplace, paper, 1e-9), "the methods agree: {laplace}");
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
        // Non-ASCII text at a syntax error (this once panicked and lost the rest of the stream).
        (
            r#"{"op":"eval","v":[éé]}"#.into(),
            vec!["not valid JSON", "éé"],
        ),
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
            vec!["missing", "\"nu\""],
        ),
        (
            json!({"op": "warp", "o": [0, 0, 1]}).to_string(),
            vec!["missing", "\"ndf\""],
        ),
    ];
    let mut bad = bad;
    bad.extend(bad_shading_lines());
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

/// Bad `ndf` and `warp` lines and the words their errors must contain (the field, the value).
fn bad_shading_lines() -> Vec<(String, Vec<&'static str>)> {
    let t = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let as_ndf = |nu: f64, nv: f64| {
        json!({"op": "ndf", "model": "ashikhmin-shirley", "nu": nu, "nv": nv,
               "t": t[0], "b": t[1], "n": t[2]})
    };
    let mut no_nv = as_ndf(10.0, 10.0);
    let mut non_orthogonal = as_ndf(10.0, 10.0);
    let mut non_unit_n = as_ndf(10.0, 10.0);
    let mut phong = as_ndf(10.0, 10.0);
    let mut wrong_params = as_ndf(10.0, 10.0);
    if let Some(m) = no_nv.as_object_mut() {
        m.remove("nv");
    }
    non_orthogonal["b"] = json!([0.6, 0.8, 0.0]);
    non_unit_n["n"] = json!([0.0, 0.0, 2.0]);
    phong["model"] = json!("phong");
    wrong_params["ax"] = json!(0.1);
    let rough = |model: &str, ax: f64| json!({"op": "ndf", "model": model, "ax": ax, "ay": 0.2, "t": t[0], "b": t[1], "n": t[2]});
    let warp = |o: [f64; 3]| json!({"op": "warp", "ndf": lobe_a(), "o": o});
    let mut magic = warp([0.0, 0.0, 1.0]);
    magic["method"] = json!("magic");
    vec![
        (as_ndf(-3.0, 10.0).to_string(), vec!["\"nu\"", "-3"]),
        (as_ndf(10.0, -0.5).to_string(), vec!["\"nv\"", "-0.5"]),
        (no_nv.to_string(), vec!["missing", "\"nv\""]),
        (
            non_orthogonal.to_string(),
            vec!["\"t\"", "\"b\"", "orthogonal"],
        ),
        (non_unit_n.to_string(), vec!["\"n\"", "length"]),
        (
            phong.to_string(),
            vec!["model", "phong", "ashikhmin-shirley", "ggx"],
        ),
        (wrong_params.to_string(), vec!["unknown field", "\"ax\""]),
        (rough("ggx", 1.5).to_string(), vec!["\"ax\"", "1.5", "<= 1"]),
        (rough("beckmann", 0.0).to_string(), vec!["\"ax\"", "> 0"]),
        (warp([0.0, 0.0, 1.1]).to_string(), vec!["\"o\"", "length"]),
        (warp([0.0, 0.0, 0.0]).to_string(), vec!["\"o\"", "length"]),
        (
            magic.to_string(),
            vec!["method", "magic", "full", "no-cross"],
        ),
        (
            json!({"op": "warp", "ndf": lobe_a()}).to_string(),
            vec!["missing", "\"o\""],
        ),
        (
            json!({"op": "ndf", "nu": 1, "nv": 1, "t": t[0], "b": t[1], "n": t[2]}).to_string(),
            vec!["missing", "\"model\""],
        ),
    ]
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

/// Each of the clean `reqs` with its answers in f32 and in f64 (both must exit 0 with one answer
/// per request; the f32 answers must have the right keys).
fn in_both_precisions(reqs: &[Value]) -> Result<Vec<(&Value, Value, Value)>> {
    let input = lines(reqs);
    let (f64s, c64) = run(&["eval", "--precision", "f64"], &input)?;
    let (f32s, c32) = run(&["eval", "--precision", "f32"], &input)?;
    ensure!(c64 == 0 && c32 == 0, "{f64s:?}\n{f32s:?}");
    ensure!(f32s.len() == reqs.len() && f64s.len() == reqs.len());
    for (req, a32) in reqs.iter().zip(&f32s) {
        expect_keys(req, a32)?;
    }
    Ok(reqs
        .iter()
        .zip(f32s)
        .zip(f64s)
        .map(|((r, a), b)| (r, a, b))
        .collect())
}

#[test]
fn f32_precision_answers_close_to_f64() -> Result<()> {
    let reqs = every_request();
    for (req, a32, a64) in in_both_precisions(&reqs)? {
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

/// Rotation of `v` about `axis` by `angle` (Rodrigues).
fn rotate(v: Vec3<f64>, axis: Vec3<f64>, angle: f64) -> Vec3<f64> {
    let k = axis.normalize();
    let (s, c) = angle.sin_cos();
    v * c + k.cross(v) * s + k * (k.dot(v) * (1.0 - c))
}

/// A right-handed tangent frame `[t, b, n]` tilted away from the coordinate axes, so that no
/// component is trivially 0 or 1.
fn tilted_frame() -> [Vec3<f64>; 3] {
    let axis = Vec3::new(1.0, 2.0, 3.0);
    [
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(0.0, 0.0, 1.0),
    ]
    .map(|v| rotate(v, axis, 0.7))
}

fn vec_of(v: &Value) -> Result<Vec3<f64>> {
    let a = v.as_array().with_context(|| format!("not an array: {v}"))?;
    ensure!(a.len() == 3, "not 3 components: {v}");
    let c = |i: usize| a[i].as_f64().with_context(|| format!("not a number: {v}"));
    Ok(Vec3::new(c(0)?, c(1)?, c(2)?))
}

fn num(v: &Value, key: &str) -> Result<f64> {
    v[key]
        .as_f64()
        .with_context(|| format!("no number \"{key}\" in {v}"))
}

/// Whether `got` is `want` within `tol` in every component.
fn near_vec(got: Vec3<f64>, want: Vec3<f64>, tol: f64) -> bool {
    (got - want).length() <= tol
}

/// The bandwidth of an answered lobe along the tangent direction `d`: `lambda` if its x axis is
/// (anti)parallel to `d`, `mu` if its y axis is.
fn bandwidth_along(lobe: &Value, d: Vec3<f64>, tol: f64) -> Result<f64> {
    let (x, y) = (vec_of(&lobe["x"])?, vec_of(&lobe["y"])?);
    if (x.dot(d).abs() - 1.0).abs() <= tol {
        num(lobe, "lambda")
    } else if (y.dot(d).abs() - 1.0).abs() <= tol {
        num(lobe, "mu")
    } else {
        Err(anyhow!("no axis of {lobe} is along {d:?}"))
    }
}

fn frame_json(f: &[Vec3<f64>; 3]) -> (Value, Value, Value) {
    (
        json!(f[0].to_array()),
        json!(f[1].to_array()),
        json!(f[2].to_array()),
    )
}

/// An NDF lobe as request JSON on the frame `[t, b, n]`.
fn ndf_lobe(f: &[Vec3<f64>; 3], lambda: f64, mu: f64, c: f64) -> Value {
    let (x, y, z) = frame_json(f);
    json!({"x": x, "y": y, "z": z, "lambda": lambda, "mu": mu, "c": c})
}

/// The view at `theta` from `n`, in the plane of `t` and `n`.
fn view(f: &[Vec3<f64>; 3], theta: f64) -> Vec3<f64> {
    f[0] * theta.sin() + f[2] * theta.cos()
}

/// Checks `ndf` answers against the formulas of docs/math.md §6.1, written out here
/// independently of the library: Ashikhmin-Shirley `(nu, nv)` is the lobe on `[t, b, n]` with
/// bandwidths `[nu/2, nv/2]` and `c = sqrt((nu+1)(nv+1))/(2 pi)`; a left-handed `[t, -b, n]` is
/// kept as given.
#[test]
fn ndf_ashikhmin_shirley_is_the_tangent_frame_with_half_exponents_and_its_normalisation(
) -> Result<()> {
    let f = tilted_frame();
    let left = [f[0], -f[1], f[2]];
    let cases = [
        (100.0, 10.0, f),
        (10.0, 100.0, f),
        (0.0, 0.0, f),
        (20000.0, 800.0, f),
        (88.9, 900.0, left),
    ];
    let reqs: Vec<Value> = cases
        .iter()
        .map(|(nu, nv, fr)| {
            let (t, b, n) = frame_json(fr);
            json!({"op": "ndf", "model": "ashikhmin-shirley", "nu": nu, "nv": nv,
                   "t": t, "b": b, "n": n})
        })
        .collect();
    let (answers, code) = eval(&lines(&reqs))?;
    ensure!(code == 0 && answers.len() == cases.len(), "{answers:?}");
    for ((nu, nv, fr), a) in cases.iter().zip(&answers) {
        let g = &a["asg"];
        for (k, want) in ["x", "y", "z"].iter().zip(fr) {
            ensure!(near_vec(vec_of(&g[k])?, *want, 1e-12), "{k} of {a}");
        }
        ensure!(close(num(g, "lambda")?, nu / 2.0, 1e-12), "{a}");
        ensure!(close(num(g, "mu")?, nv / 2.0, 1e-12), "{a}");
        let c = ((nu + 1.0) * (nv + 1.0)).sqrt() / (2.0 * std::f64::consts::PI);
        ensure!(close(num(g, "c")?, c, 1e-12), "c of {a}: want {c}");
        ensure!((num(g, "log_c")? - c.ln()).abs() < 1e-12, "log_c of {a}");
    }
    Ok(())
}

/// The extension models: Beckmann `(ax, ay)` is one lobe `[1/ax^2, 1/ay^2]`,
/// `c = 1/(pi ax ay)`; GGX is answered as `"asgs"`, several lobes on the same frame whose sum at
/// the normal is GGX's peak `1/(pi ax ay)` to the fit's 1.2 % (the 3-lobe weights sum to 0.989).
#[test]
fn ndf_beckmann_is_one_lobe_and_ggx_a_sum_of_lobes_keeping_the_peak() -> Result<()> {
    let f = tilted_frame();
    let (t, b, n) = frame_json(&f);
    let (ax, ay) = (0.1, 0.3);
    let reqs = [
        json!({"op": "ndf", "model": "beckmann", "ax": ax, "ay": ay, "t": t, "b": b, "n": n}),
        json!({"op": "ndf", "model": "ggx", "ax": ax, "ay": ay, "t": t, "b": b, "n": n}),
    ];
    let (answers, code) = eval(&lines(&reqs))?;
    ensure!(code == 0 && answers.len() == 2, "{answers:?}");
    let peak = 1.0 / (std::f64::consts::PI * ax * ay);
    let g = &answers[0]["asg"];
    ensure!(close(num(g, "lambda")?, 1.0 / (ax * ax), 1e-12), "{g}");
    ensure!(close(num(g, "mu")?, 1.0 / (ay * ay), 1e-12), "{g}");
    ensure!(close(num(g, "c")?, peak, 1e-12), "{g}");
    ensure!(
        answers[1].get("asg").is_none(),
        "ggx answers \"asgs\": {}",
        answers[1]
    );
    let lobes = answers[1]["asgs"]
        .as_array()
        .with_context(|| format!("no \"asgs\" in {}", answers[1]))?;
    ensure!(lobes.len() >= 2, "{}", answers[1]);
    let mut sum = 0.0;
    for g in lobes {
        for (k, want) in ["x", "y", "z"].iter().zip(&f) {
            ensure!(near_vec(vec_of(&g[k])?, *want, 1e-12), "{k} of {g}");
        }
        // Narrower along t (ax < ay).
        ensure!(num(g, "lambda")? >= num(g, "mu")?, "{g}");
        lib_asg(g)?;
        sum += num(g, "c")?;
    }
    ensure!(close(sum, peak, 0.02), "sum of c {sum} vs GGX peak {peak}");
    Ok(())
}

/// At normal view (`o = n`) the warp is the isotropic-Jacobian case. By hand from supplemental
/// Eq. 9-11 with `x' = t`, so `a = 1`, `b = 0`, and `o.n = 1`: `A = lambda/4`, `B = 0`,
/// `C = mu/4`: the lobe keeps its axes, its bandwidths are quartered, its amplitude kept. Both
/// methods agree there (B = 0 anyway), for either order of the bandwidths.
#[test]
fn warp_at_normal_view_quarters_the_bandwidths() -> Result<()> {
    let f = tilted_frame();
    let mut reqs = Vec::new();
    for (lambda, mu) in [(40.0, 10.0), (4.0, 40.0)] {
        for m in WarpMethod::ALL {
            reqs.push(json!({"op": "warp", "method": m.name(),
                             "ndf": ndf_lobe(&f, lambda, mu, 1.5), "o": f[2].to_array()}));
        }
    }
    let (answers, code) = eval(&lines(&reqs))?;
    ensure!(code == 0 && answers.len() == reqs.len(), "{answers:?}");
    for (req, a) in reqs.iter().zip(&answers) {
        let g = &a["asg"];
        let (lambda, mu) = (num(&req["ndf"], "lambda")?, num(&req["ndf"], "mu")?);
        ensure!(near_vec(vec_of(&g["z"])?, f[2], 1e-9), "{req} -> {a}");
        ensure!(
            close(bandwidth_along(g, f[0], 1e-9)?, lambda / 4.0, 1e-9),
            "{a}"
        );
        ensure!(
            close(bandwidth_along(g, f[1], 1e-9)?, mu / 4.0, 1e-9),
            "{a}"
        );
        ensure!(close(num(g, "c")?, 1.5, 1e-12), "{a}");
    }
    Ok(())
}

/// A 60-degree view in the plane of `t` and `n`: the warped lobe's axis is the mirror direction
/// `2(o.n)n - o`. With the NDF's axes in and across the incidence plane, `x' = b`, `a = 0`,
/// `b = 1`, so Eq. 9-11 give `mu/(4 cos^2 60) = mu` along `b` and `lambda/4` across, and both
/// methods agree. A back-facing view (120 degrees) gives the zero lobe: c = 0, log_c null.
#[test]
fn warp_at_60_degrees_centres_the_lobe_on_the_mirror_direction() -> Result<()> {
    let f = tilted_frame();
    let (lambda, mu) = (40.0, 4.0);
    let theta = 60f64.to_radians();
    let o = view(&f, theta);
    let mut reqs: Vec<Value> = WarpMethod::ALL
        .iter()
        .map(|m| {
            json!({"op": "warp", "method": m.name(), "ndf": ndf_lobe(&f, lambda, mu, 0.8),
                   "o": o.to_array()})
        })
        .collect();
    reqs.push(json!({"op": "warp", "ndf": ndf_lobe(&f, lambda, mu, 0.8),
                     "o": view(&f, 120f64.to_radians()).to_array()}));
    let (answers, code) = eval(&lines(&reqs))?;
    ensure!(code == 0 && answers.len() == 3, "{answers:?}");
    let mirror = f[2] * (2.0 * o.dot(f[2])) - o;
    for a in &answers[..2] {
        let g = &a["asg"];
        ensure!(
            near_vec(vec_of(&g["z"])?, mirror, 1e-9),
            "axis of {a}, want {mirror:?}"
        );
        let cos2 = theta.cos().powi(2);
        ensure!(
            close(bandwidth_along(g, f[1], 1e-9)?, mu / (4.0 * cos2), 1e-9),
            "{a}"
        );
        let across = num(g, "lambda")? + num(g, "mu")? - bandwidth_along(g, f[1], 1e-9)?;
        ensure!(close(across, lambda / 4.0, 1e-9), "{a}");
        ensure!(close(num(g, "c")?, 0.8, 1e-12), "{a}");
    }
    let zero = &answers[2]["asg"];
    ensure!(
        zero["c"].as_f64() == Some(0.0) && zero["log_c"].is_null(),
        "back-facing: {zero}"
    );
    lib_asg(zero).context("the zero lobe is a valid ASG")?;
    Ok(())
}

/// The NDF frame rotated 30 degrees about `n` against the 60-degree incidence plane: `x' = b0`
/// (the unrotated `b`), `a = t.x' = sin 30`, `b = b.x' = cos 30`, `d = cos 60`. By hand,
/// `A = (lambda a^2 + mu b^2)/(4 d^2)`, `B = (mu - lambda) a b/(4 d)`, `C = (mu a^2 + lambda b^2)/4`.
/// `no-cross` drops B: bandwidths A along `x'` and C across. `full` keeps it: its bandwidths are
/// the eigenvalues of [[A, B], [B, C]], i.e. sum A + C and product AC - B^2 — a different lobe.
#[test]
fn warp_no_cross_and_full_differ_for_a_frame_rotated_against_the_incidence_plane() -> Result<()> {
    let f = tilted_frame();
    let rot = 30f64.to_radians();
    let r = [rotate(f[0], f[2], rot), rotate(f[1], f[2], rot), f[2]];
    let (lambda, mu) = (40.0, 4.0);
    let theta = 60f64.to_radians();
    let o = view(&f, theta);
    let reqs: Vec<Value> = ["full", "no-cross"]
        .iter()
        .map(|m| {
            json!({"op": "warp", "method": m, "ndf": ndf_lobe(&r, lambda, mu, 1.0),
                   "o": o.to_array()})
        })
        .collect();
    let (answers, code) = eval(&lines(&reqs))?;
    ensure!(code == 0 && answers.len() == 2, "{answers:?}");
    let (a, b, d) = (rot.sin(), rot.cos(), theta.cos());
    let big_a = (lambda * a * a + mu * b * b) / (4.0 * d * d);
    let big_b = (mu - lambda) * a * b / (4.0 * d);
    let big_c = (mu * a * a + lambda * b * b) / 4.0;
    let mirror = f[2] * (2.0 * o.dot(f[2])) - o;
    let (full, no_cross) = (&answers[0]["asg"], &answers[1]["asg"]);
    for g in [full, no_cross] {
        ensure!(near_vec(vec_of(&g["z"])?, mirror, 1e-9), "axis of {g}");
    }
    ensure!(
        close(bandwidth_along(no_cross, f[1], 1e-9)?, big_a, 1e-9),
        "{no_cross}"
    );
    let (l, m) = (num(no_cross, "lambda")?, num(no_cross, "mu")?);
    ensure!(close(l + m - big_a, big_c, 1e-9), "{no_cross}");
    let (l, m) = (num(full, "lambda")?, num(full, "mu")?);
    ensure!(close(l + m, big_a + big_c, 1e-9), "{full}");
    ensure!(close(l * m, big_a * big_c - big_b * big_b, 1e-9), "{full}");
    // A clear difference, not rounding: the largest bandwidths differ by > 10 %.
    let nc_max = num(no_cross, "lambda")?.max(num(no_cross, "mu")?);
    ensure!(
        (l.max(m) - nc_max).abs() > 0.1 * nc_max,
        "{full} vs {no_cross}"
    );
    Ok(())
}

/// One request per NDF model and warp method (and the normal-view and back-facing warps), with
/// ids.
fn shading_requests() -> Vec<Value> {
    let f = tilted_frame();
    let r = [rotate(f[0], f[2], 0.5), rotate(f[1], f[2], 0.5), f[2]];
    let (t, b, n) = frame_json(&f);
    let o = view(&f, 1.0);
    let mut reqs = vec![
        json!({"op": "ndf", "model": "ashikhmin-shirley", "nu": 100, "nv": 10,
               "t": t, "b": b, "n": n}),
        json!({"op": "ndf", "model": "beckmann", "ax": 0.1, "ay": 0.3, "t": t, "b": b, "n": n}),
        json!({"op": "ndf", "model": "ggx", "ax": 0.2, "ay": 0.05, "t": t, "b": b, "n": n}),
        json!({"op": "warp", "ndf": ndf_lobe(&r, 50.0, 5.0, 1.3), "o": o.to_array()}),
        json!({"op": "warp", "ndf": ndf_lobe(&f, 30.0, 300.0, 0.2), "o": f[2].to_array()}),
        json!({"op": "warp", "ndf": ndf_lobe(&r, 50.0, 5.0, 1.3), "o": (-f[2]).to_array()}),
    ];
    for m in WarpMethod::ALL {
        reqs.push(json!({"op": "warp", "method": m.name(),
                         "ndf": ndf_lobe(&r, 200.0, 20.0, 2.0), "o": view(&f, 1.3).to_array()}));
    }
    for (i, r) in reqs.iter_mut().enumerate() {
        r["id"] = json!(format!("shading-{i}"));
    }
    reqs
}

/// All lobes of an answer (`"asg"` or the `"asgs"` list).
fn answer_lobes(a: &Value) -> Result<Vec<&Value>> {
    match (a.get("asg"), a.get("asgs").and_then(Value::as_array)) {
        (Some(g), None) => Ok(vec![g]),
        (None, Some(gs)) => Ok(gs.iter().collect()),
        _ => Err(anyhow!("no \"asg\" or \"asgs\" in {a}")),
    }
}

/// `--precision f32` answers `ndf` and `warp` close to f64: bandwidths within 1e-5 relative,
/// log c and the axes within 1e-5 absolute (single roundings of a few f32 operations); the zero
/// lobe stays the zero lobe.
#[test]
fn ndf_and_warp_in_f32_answer_close_to_f64() -> Result<()> {
    let reqs = shading_requests();
    for (_, a32, a64) in in_both_precisions(&reqs)? {
        let (l32, l64) = (answer_lobes(&a32)?, answer_lobes(&a64)?);
        ensure!(l32.len() == l64.len(), "{a32} vs {a64}");
        for (g32, g64) in l32.iter().zip(&l64) {
            for k in ["lambda", "mu"] {
                let (x, y) = (num(g32, k)?, num(g64, k)?);
                ensure!(
                    (x - y).abs() <= 1e-5 * y.abs() + 1e-6,
                    "{k}: {a32} vs {a64}"
                );
            }
            match (g32["log_c"].as_f64(), g64["log_c"].as_f64()) {
                (Some(x), Some(y)) => ensure!((x - y).abs() <= 1e-5, "log_c: {a32} vs {a64}"),
                (None, None) => ensure!(g32["log_c"].is_null() && g32["c"] == json!(0.0)),
                _ => return Err(anyhow!("zero lobe in one precision only: {a32} vs {a64}")),
            }
            if g64["c"] != json!(0.0) {
                for k in ["x", "y", "z"] {
                    ensure!(
                        near_vec(vec_of(&g32[k])?, vec_of(&g64[k])?, 1e-5),
                        "{k}: {a32} vs {a64}"
                    );
                }
            }
        }
    }
    Ok(())
}

/// `--backend gpu` has no kernel for the GGX `ndf` (1-4 lobes per element): its line gets
/// an error saying so (and pointing at the CPU backend), whether or not a device exists — it never
/// needs one — while the other lines, `ndf` of the other models and `warp` included, are answered
/// as before (here, without a device, with what to install).
#[test]
fn gpu_backend_answers_ggx_ndf_with_a_no_kernel_error() -> Result<()> {
    let shading = shading_requests();
    let mut reqs = shading.clone();
    reqs.insert(
        2,
        json!({"id": "eval", "op": "eval", "asg": lobe_a(), "v": [0.0, 0.0, 1.0]}),
    );
    let env = [
        ("ASG_DEVICE", "no-such-device-anywhere"),
        ("ASG_VALIDATION", "0"),
    ];
    let hint = "apt-get install mesa-vulkan-drivers libvulkan1";
    let (answers, code, stderr) = run_env(&["eval", "--backend", "gpu"], &lines(&reqs), &env)?;
    ensure!(answers.len() == reqs.len() && code == 1, "{answers:?}");
    ensure!(!stderr.contains("panicked"), "{stderr}");
    for (req, a) in reqs.iter().zip(&answers) {
        ensure!(a["id"] == req["id"], "order or id lost: {req} -> {a}");
        let why = error(a)?;
        if req["model"] == "ggx" {
            ensure!(
                why.contains("no GPU kernel for op ndf")
                    && why.contains("--backend cpu")
                    && !why.contains(hint),
                "{req} -> {a}"
            );
        } else {
            ensure!(why.contains(hint), "{req} -> {a}");
        }
    }
    Ok(())
}

/// With a device: the GGX `ndf` lines of a mixed stream get the no-kernel error, every other
/// line (`ndf` of the other models and `warp` included) is answered in full, in order, without
/// validation messages.
#[test]
fn gpu_backend_with_a_device_answers_the_rest_around_ggx() -> Result<()> {
    with_gpu(|| {
        let mut reqs = Vec::new();
        for (s, o) in shading_requests().into_iter().zip(every_request()) {
            reqs.push(s);
            reqs.push(o);
        }
        let (answers, code, stderr) = run_env(&["eval", "--backend", "gpu"], &lines(&reqs), &[])?;
        ensure!(answers.len() == reqs.len() && code == 1, "{answers:?}");
        for (req, a) in reqs.iter().zip(&answers) {
            ensure!(a["id"] == req["id"], "order or id lost: {req} -> {a}");
            if req["model"] == "ggx" {
                ensure!(
                    error(a)?.contains("no GPU kernel for op ndf"),
                    "{req} -> {a}"
                );
            } else {
                expect_keys(req, a)?;
            }
        }
        ensure_no_validation_messages(&stderr)?;
        Ok(())
    })
}

/// `--backend gpu` answers `ndf` (Ashikhmin-Shirley, Beckmann) and `warp` (both methods; normal,
/// tilted, grazing and back-facing views; a bad view) like `--backend cpu --precision f32`:
/// bandwidths within 1e-5 of the larger one (+1e-6), log c and the axes within 1e-5 absolute;
/// zero lobes and errors on the same lines.
#[test]
fn gpu_ndf_and_warp_match_cpu_f32() -> Result<()> {
    with_gpu(|| {
        let f = tilted_frame();
        let r = [rotate(f[0], f[2], 0.7), rotate(f[1], f[2], 0.7), f[2]];
        let (t, b, n) = frame_json(&f);
        let mut reqs: Vec<Value> = shading_requests()
            .into_iter()
            .filter(|q| q["model"] != "ggx")
            .collect();
        for (nu, nv) in [(0.0, 0.0), (1e-3, 5.0), (1e4, 1e6)] {
            reqs.push(
                json!({"op": "ndf", "model": "ashikhmin-shirley", "nu": nu, "nv": nv,
                         "t": t, "b": b, "n": n}),
            );
        }
        for (ax, ay) in [(1e-3, 1.0), (0.5, 0.5)] {
            reqs.push(json!({"op": "ndf", "model": "beckmann", "ax": ax, "ay": ay,
                         "t": t, "b": b, "n": n}));
        }
        for (k, theta) in [0.0, 0.3, 0.9, 1.3, 1.55, 1.5706, 1.6, 3.0]
            .into_iter()
            .enumerate()
        {
            for m in WarpMethod::ALL {
                let (l, mu) = [(50.0, 5.0), (1e4, 10.0), (3.0, 3.0), (1e-2, 1e3)][k % 4];
                reqs.push(json!({"op": "warp", "method": m.name(),
                             "ndf": ndf_lobe(&r, l, mu, 0.5), "o": view(&f, theta).to_array()}));
            }
        }
        reqs.push(json!({"op": "warp", "ndf": ndf_lobe(&r, 5.0, 5.0, 0.5), "o": [0.0, 0.0, 2.0]}));
        for (i, q) in reqs.iter_mut().enumerate() {
            q["id"] = json!(i);
        }
        let input = lines(&reqs);
        let (gpu, gpu_code, stderr) = run_env(&["eval", "--backend", "gpu"], &input, &[])?;
        let (cpu, cpu_code) = run(&["eval", "--backend", "cpu", "--precision", "f32"], &input)?;
        ensure!(gpu.len() == reqs.len() && cpu.len() == reqs.len());
        ensure!(
            gpu_code == 1 && cpu_code == 1,
            "the bad view makes both exit 1"
        );
        let mut worst = 0.0f64;
        for ((req, g), c) in reqs.iter().zip(&gpu).zip(&cpu) {
            ensure!(g["id"] == req["id"], "order or id lost: {req} -> {g}");
            if c.get("error").is_some() {
                ensure!(g.get("error").is_some(), "{req}: cpu {c} but gpu {g}");
                continue;
            }
            expect_keys(req, g)?;
            let (gl, cl) = (answer_lobes(g)?, answer_lobes(c)?);
            ensure!(gl.len() == 1 && cl.len() == 1, "{g} vs {c}");
            let (x, y) = (gl[0], cl[0]);
            // Relative to the larger bandwidth (Weyl: a rounding of the warped form moves both
            // eigenvalues by up to its norm, so the smaller has no relative accuracy of its own).
            let top = num(y, "lambda")?.abs().max(num(y, "mu")?.abs());
            for k in ["lambda", "mu"] {
                let (u, v) = (num(x, k)?, num(y, k)?);
                let tol = 1e-5 * top + 1e-6;
                ensure!((u - v).abs() <= tol, "{k}: gpu {g} vs cpu {c}");
                worst = worst.max((u - v).abs() / tol);
            }
            match (x["log_c"].as_f64(), y["log_c"].as_f64()) {
                (Some(u), Some(v)) => {
                    ensure!((u - v).abs() <= 1e-5, "log_c: gpu {g} vs cpu {c}");
                    for k in ["x", "y", "z"] {
                        ensure!(
                            near_vec(vec_of(&x[k])?, vec_of(&y[k])?, 1e-5),
                            "{k}: gpu {g} vs cpu {c}"
                        );
                    }
                }
                (None, None) => ensure!(x["c"] == json!(0.0), "{g}"),
                _ => return Err(anyhow!("zero lobe on one backend only: gpu {g} vs cpu {c}")),
            }
        }
        eprintln!(
            "gpu ndf/warp vs cpu f32: {} lines, worst bandwidth |err|/bound {worst:.3}",
            reqs.len()
        );
        ensure_no_validation_messages(&stderr)?;
        Ok(())
    })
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

/// Runs the GPU test `body` if [`gpu_available`], else skips it.
fn with_gpu(body: impl FnOnce() -> Result<()>) -> Result<()> {
    if gpu_available()? {
        body()
    } else {
        Ok(())
    }
}

/// Whether `asg eval --backend gpu` finds a Vulkan device. Without one, prints `SKIP` (with the
/// test's name: the test thread's) and returns false, unless [`gpu_required`]: then it fails.
fn gpu_available() -> Result<bool> {
    let thread = std::thread::current();
    let test = thread.name().unwrap_or("a GPU test");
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
    let messages = stderr::validation_messages(stderr);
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
    with_gpu(|| {
        let reqs = every_request();
        let mut input = lines(&reqs);
        input.push_str("{oops\n");
        let (answers, code, stderr) = run_env(&["eval", "--backend", "gpu"], &input, &[])?;
        ensure!(answers.len() == reqs.len() + 1, "{answers:?}");
        for (req, a) in reqs.iter().zip(&answers) {
            ensure!(a["id"] == req["id"], "order or id lost: {req} -> {a}");
            match (req["op"].as_str(), a["error"].as_str()) {
                (Some("eval"), _) => expect_keys(req, a)?,
                // An op without a GPU kernel says so; one with a kernel answers in full.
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
    })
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
    with_gpu(|| {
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
    })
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
    with_gpu(|| {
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
    })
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
    for m in WarpMethod::ALL {
        ensure!(
            text.contains(&format!("\"method\":\"{}\"", m.name())),
            "example lacks warp method {}",
            m.name()
        );
    }
    for model in ["ashikhmin-shirley", "beckmann", "ggx"] {
        ensure!(
            text.contains(&format!("\"model\":\"{model}\"")),
            "example lacks {model}"
        );
    }
    for (a, text_line) in answers
        .iter()
        .zip(text.lines().filter(|l| !l.trim().is_empty()))
    {
        if text_line.contains("\"op\":\"ndf\"") || text_line.contains("\"op\":\"warp\"") {
            let bad = text_line.contains("\"id\":\"bad");
            ensure!(bad == a.get("error").is_some(), "{text_line} -> {a}");
        }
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
        .chain(WarpMethod::ALL.map(WarpMethod::name))
    {
        ensure!(
            help.lines()
                .any(|l| l.trim_start().starts_with(&format!("{m} "))),
            "help lacks method {m}"
        );
    }
    ensure!(help.contains("log_c"));
    for word in [
        "ashikhmin-shirley",
        "beckmann",
        "ggx",
        "\"asgs\"",
        "zero lobe",
        // The GPU has kernels for ndf (one-lobe models) and warp; only GGX's ndf has none.
        "except ndf with the ggx model",
    ] {
        ensure!(help.contains(word), "help lacks {word}");
    }
    ensure!(
        !help.contains("no kernel for ndf and warp"),
        "stale: the GPU has ndf and warp kernels"
    );
    // The hybrid integral switches where the code does.
    let switch = format!(
        "quadrature for min(lambda, mu) < {}",
        asg::math::integral::HYBRID_MU
    );
    ensure!(help.contains(&switch), "help lacks {switch}");
    Ok(())
}

/// `asg --help` lists the `eval` subcommand. (With no subcommand `asg` runs the main job, the
/// default scene's render: not a test of this file.)
#[test]
fn top_level_help_lists_asg_eval() -> Result<()> {
    let out = Command::new(env!("CARGO_BIN_EXE_asg"))
        .arg("--help")
        .output()?;
    ensure!(out.status.success());
    let text = String::from_utf8(out.stdout)?;
    ensure!(
        text.lines()
            .any(|l| l.trim_start().starts_with("eval ") && l.contains("JSON")),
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

/// The scene format's JSON of a material's NDF.
fn ndf_json(ndf: &asg::render::scene::Ndf) -> Value {
    use asg::render::scene::Ndf;
    match *ndf {
        Ndf::AshikhminShirley { nu, nv } => {
            json!({"model": "ashikhmin-shirley", "nu": nu, "nv": nv})
        }
        Ndf::Beckmann { ax, ay } => json!({"model": "beckmann", "ax": ax, "ay": ay}),
        Ndf::Ggx { ax, ay } => json!({"model": "ggx", "ax": ax, "ay": ay}),
    }
}

/// A `shade` request on the tilted frame: GGX (anisotropic, Smith, Fresnel, some diffuse), two
/// RGB SG lobes and one directional light.
fn shade_request(method: &str) -> Value {
    let [t, b, n] = tilted_frame();
    let o = rotate(n, t, 0.9);
    let p = rotate(n, t, -0.7);
    json!({"op": "shade", "method": method,
           "material": {"diffuse": [0.2, 0.1, 0.05], "specular": [1.0, 0.9, 0.8],
                        "ndf": {"model": "ggx", "ax": 0.2, "ay": 0.5},
                        "fresnel": [0.04, 0.05, 0.06], "shadowing": true},
           "t": t.to_array(), "b": b.to_array(), "n": n.to_array(), "o": o.to_array(),
           "sgs": [{"p": p.to_array(), "nu": 40.0, "c": [1.0, 2.0, 3.0]},
                   {"p": n.to_array(), "nu": 0.5, "c": [0.3, 0.2, 0.1]}],
           "lights": [{"direction": rotate(n, b, 0.4).to_array(), "radiance": [2.0, 1.0, 0.5]}]})
}

fn rgb(answer: &Value) -> Result<[f64; 3]> {
    let v = answer["value"]
        .as_array()
        .context(format!("no \"value\" in {answer}"))?;
    ensure!(v.len() == 3, "{answer}");
    let c = |i: usize| v[i].as_f64().context(format!("{answer}"));
    Ok([c(0)?, c(1)?, c(2)?])
}

#[test]
fn shade_answers_equal_shade_point() -> Result<()> {
    use asg::render::method::ShadingMethod;
    use asg::render::point::shade_point;
    use asg::render::scene::{Light, Material, Ndf};
    use asg::render::sgfit::RgbSg;
    use asg::render::shade::Prepared;
    let reqs: Vec<Value> = ShadingMethod::ALL
        .iter()
        .map(|m| shade_request(m.name()))
        .collect();
    let (answers, code) = eval(&lines(&reqs))?;
    ensure!(code == 0, "exit {code}: {answers:?}");
    ensure!(answers.len() == reqs.len());
    let mat = Prepared::new(&Material {
        diffuse: [0.2, 0.1, 0.05],
        specular: [1.0, 0.9, 0.8],
        ndf: Ndf::Ggx { ax: 0.2, ay: 0.5 },
        fresnel: Some([0.04, 0.05, 0.06]),
        shadowing: true,
    })?;
    for (m, (req, answer)) in ShadingMethod::ALL.iter().zip(reqs.iter().zip(&answers)) {
        let v = |k: &str| vec_of(&req[k]);
        let frame = Frame::new(v("t")?, v("b")?, v("n")?)?;
        let sgs = req["sgs"]
            .as_array()
            .context("sgs")?
            .iter()
            .map(|s| {
                let c = &s["c"];
                let c = [0, 1, 2].map(|k| c[k].as_f64().unwrap_or(f64::NAN));
                Ok(RgbSg::new(vec_of(&s["p"])?, num(s, "nu")?, c)?)
            })
            .collect::<Result<Vec<_>>>()?;
        let l = &req["lights"][0];
        let lights = [Light {
            direction: vec_of(&l["direction"])?.normalize().to_array(),
            radiance: [2.0, 1.0, 0.5],
        }];
        let want = shade_point(*m, &frame, v("o")?, &mat, &sgs, &lights)?;
        let got = rgb(answer)?;
        for k in 0..3 {
            ensure!(want[k] > 0.0, "{m:?}: {want:?}");
            // The stream's inputs pass through JSON text; `fast`'s Newton steps move a last-bit
            // difference of the frame to about 1e-12 of the value.
            ensure!(
                close(got[k], want[k], 1e-10),
                "{m:?} channel {k}: eval {} vs shade_point {}",
                got[k],
                want[k]
            );
        }
    }
    // Without "method" the default (cubature) answers.
    let mut plain = shade_request("cubature");
    plain.as_object_mut().context("object")?.remove("method");
    let (default, _) = eval(&lines(&[plain, shade_request("cubature")]))?;
    ensure!(default[0] == default[1], "{default:?}");
    Ok(())
}

#[test]
fn bad_shade_lines_get_typed_errors() -> Result<()> {
    let mut non_unit = shade_request("cubature");
    non_unit["n"] = json!([0.0, 0.0, 1.5]);
    let mut skew = shade_request("cubature");
    skew["t"] = skew["n"].clone();
    let mut unknown = shade_request("cubature");
    unknown["method"] = json!("magic");
    let mut rough = shade_request("cubature");
    rough["material"]["ndf"]["ax"] = json!(-0.1);
    let mut no_ndf = shade_request("cubature");
    no_ndf["material"]
        .as_object_mut()
        .context("object")?
        .remove("ndf");
    let mut fresnel = shade_request("cubature");
    fresnel["material"]["fresnel"] = json!([1.5, 0.0, 0.0]);
    let mut sg_nu = shade_request("cubature");
    sg_nu["sgs"][1]["nu"] = json!(-2.0);
    let mut sg_c = shade_request("cubature");
    sg_c["sgs"][0]["c"] = json!([1.0, -1.0, 0.0]);
    let mut light = shade_request("cubature");
    light["lights"][0]["radiance"] = json!([1.0, -1.0, 0.0]);
    let mut tok = shade_request("tok24");
    tok["material"]["ndf"] = json!({"model": "beckmann", "ax": 0.2, "ay": 0.2});
    let cases: Vec<(Value, Vec<&str>)> = vec![
        (non_unit, vec!["\"n\"", "length"]),
        (skew, vec!["\"t\"", "\"b\"", "\"n\"", "orthogonal"]),
        (unknown, vec!["method", "magic", "cubature", "reference"]),
        (rough, vec!["material", "ax", "-0.1"]),
        (no_ndf, vec!["missing", "ndf"]),
        (fresnel, vec!["material", "fresnel", "1.5"]),
        (sg_nu, vec!["sgs[1].nu", "-2"]),
        (sg_c, vec!["sgs[0]", "-1"]),
        (light, vec!["lights[0].radiance", "-1"]),
        (tok, vec!["shade", "tok24"]),
    ];
    let reqs: Vec<Value> = cases.iter().map(|(r, _)| r.clone()).collect();
    let (answers, code) = eval(&lines(&reqs))?;
    ensure!(code != 0, "bad lines exit {code}");
    ensure!(answers.len() == cases.len(), "{answers:?}");
    for ((req, words), answer) in cases.iter().zip(&answers) {
        let e = error(answer).with_context(|| format!("{req} -> {answer}"))?;
        for w in words {
            ensure!(e.contains(w), "error {e:?} lacks {w:?} (request {req})");
        }
    }
    // The GPU backend says `reference` is CPU only (no device needed for that; its `cubature`
    // and `paper`: tests/gpu_eval_shade.rs).
    let (gpu, _) = run(
        &["eval", "--backend", "gpu"],
        &lines(&[shade_request("reference")]),
    )?;
    let e = error(&gpu[0])?;
    ensure!(
        e.contains("reference is CPU only") && e.contains("--backend cpu"),
        "{e}"
    );
    Ok(())
}

#[test]
fn shade_reference_and_cubature_agree_within_the_grid_bounds() -> Result<()> {
    use asg::render::grid;
    // One case of the grid's sample (tests/shade_point.rs, every 23rd): the cubature's measured
    // max relative error there is 8.8e-3 (bound 1.2e-2).
    let cases = grid::cases();
    let case = cases
        .iter()
        .step_by(23)
        .find(|c| c.model == 0 && c.theta_o == 70.0 && c.offset == 1)
        .context("no GGX case at 70 degrees")?;
    let (o, p) = case.geometry();
    let req = |m: &str| {
        json!({"op": "shade", "method": m,
               "material": {"specular": [1.0, 1.0, 1.0], "ndf": ndf_json(&case.ndf()),
                            "fresnel": [0.04, 0.04, 0.04], "shadowing": true},
               "t": [1.0, 0.0, 0.0], "b": [0.0, 1.0, 0.0], "n": [0.0, 0.0, 1.0],
               "o": o.to_array(),
               "sgs": [{"p": p.to_array(), "nu": case.sharpness / 2.0, "c": [1.0, 1.0, 1.0]}]})
    };
    let (answers, code) = eval(&lines(&[req("reference"), req("cubature")]))?;
    ensure!(code == 0, "{answers:?}");
    let (truth, ours) = (rgb(&answers[0])?, rgb(&answers[1])?);
    let e = (ours[0] - truth[0]).abs() / truth[0];
    ensure!(truth[0] > 0.0, "{truth:?}");
    ensure!(
        e < 1.2e-2,
        "cubature {ours:?} vs reference {truth:?}: {e:.2e} ({case:?})"
    );
    // Two different computations: never identical.
    ensure!(e > 1e-9, "cubature equals the reference exactly: {ours:?}");
    Ok(())
}

/// `--backend gpu` reads in windows: a stream of many windows (3 lines each, or a few hundred
/// bytes each) gets the answers of one window holding everything, in input order, bit for bit
/// (blank and bad lines included); `--help` states the window.
#[test]
fn gpu_backend_answers_window_by_window_in_order_and_bit_for_bit() -> Result<()> {
    with_gpu(|| {
        let mut input = String::new();
        let mut id = 0;
        for round in 0..3 {
            for mut req in every_request().into_iter().chain(shading_requests()) {
                req["id"] = json!(id);
                id += 1;
                input.push_str(&format!("{req}\n"));
            }
            if round == 1 {
                input.push_str("\n{oops\n");
                id += 1;
            }
        }
        let whole = ["eval", "--backend", "gpu", "--window-lines", "100000"];
        let (want, want_code, stderr) = run_env(&whole, &input, &[])?;
        ensure_no_validation_messages(&stderr)?;
        ensure!(want.len() == id, "{} answers for {id} requests", want.len());
        let ids: Vec<&Value> = want.iter().map(|a| &a["id"]).collect();
        let bad = ids
            .iter()
            .position(|v| v.is_null())
            .context("no bad line")?;
        // Line k carries id k (the bad line, which has none, takes its place in the count).
        for (k, v) in ids.iter().enumerate().filter(|&(k, _)| k != bad) {
            ensure!(**v == json!(k), "answer {k} has id {v}");
        }
        ensure!(want.iter().filter(|a| a.get("error").is_none()).count() > id / 2);
        for window in [
            ["--window-lines", "3"],
            ["--window-lines", "1"],
            ["--window-bytes", "700"],
        ] {
            let args = ["eval", "--backend", "gpu", window[0], window[1]];
            let (got, code, stderr) = run_env(&args, &input, &[])?;
            ensure_no_validation_messages(&stderr)?;
            ensure!(
                code == want_code,
                "{window:?}: exit {code}, want {want_code}"
            );
            ensure!(got.len() == want.len(), "{window:?}: {} answers", got.len());
            for (k, (g, w)) in got.iter().zip(&want).enumerate() {
                ensure!(g == w, "{window:?}: answer {k} differs: {g} vs {w}");
            }
        }
        let out = Command::new(env!("CARGO_BIN_EXE_asg"))
            .args(["eval", "--help"])
            .output()?;
        let help = String::from_utf8(out.stdout)?;
        for needle in ["--window-lines", "--window-bytes", "65536 lines, 16 MiB"] {
            ensure!(help.contains(needle), "--help lacks {needle:?}:\n{help}");
        }
        Ok(())
    })
}

/// `--backend gpu` answers a full window before the input ends: a caller writes one window of
/// requests, reads their answers while stdin is still open, then writes one more line and
/// closes it.
#[test]
fn gpu_backend_answers_a_full_window_before_stdin_closes() -> Result<()> {
    use std::io::{BufRead, BufReader};
    use std::sync::mpsc;
    use std::time::Duration;
    with_gpu(|| {
        let window = 4;
        let reqs = eval_requests(window + 1);
        let mut child = Command::new(env!("CARGO_BIN_EXE_asg"))
            .args([
                "eval",
                "--backend",
                "gpu",
                "--window-lines",
                &window.to_string(),
            ])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .context("starting asg")?;
        let mut stdin = child.stdin.take().context("no stdin")?;
        let stdout = child.stdout.take().context("no stdout")?;
        let (tx, rx) = mpsc::channel();
        let reader = std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        stdin.write_all(lines(&reqs[..window]).as_bytes())?;
        stdin.flush()?;
        for k in 0..window {
            let line = rx
                .recv_timeout(Duration::from_secs(120))
                .with_context(|| format!("answer {k} of the first window before stdin closed"))??;
            let a: Value = serde_json::from_str(&line)?;
            ensure!(a.get("value").is_some(), "answer {k}: {a}");
        }
        stdin.write_all(lines(&reqs[window..]).as_bytes())?;
        drop(stdin);
        let last = rx.recv_timeout(Duration::from_secs(120))??;
        ensure!(
            serde_json::from_str::<Value>(&last)?.get("value").is_some(),
            "{last}"
        );
        let status = child.wait()?;
        reader.join().map_err(|_| anyhow!("reader panicked"))?;
        ensure!(rx.try_recv().is_err(), "more answers than requests");
        ensure!(status.success(), "{status}");
        Ok(())
    })
}

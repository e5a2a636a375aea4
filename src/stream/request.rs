//! Request parsing: one line of text → a validated [`Request`] in the working precision `T`.
//!
//! Two stages. The line is parsed as JSON ([`serde_json::Value`]; a syntax error is explained with
//! the text around it); its `"id"` is kept for the answer and its `"op"` picks the [`Request`]
//! variant. The rest is deserialized into that variant by serde through
//! [`serde_path_to_error`]: the field types below validate as they deserialize (a number that
//! fits `T`, a bandwidth `>= 0`, a unit vector, a whole ASG or SG), so every error carries the
//! path of the field it is about (`field "asg.lambda": -1 is negative ...`). Unknown fields are
//! errors at every level (`deny_unknown_fields`): a typo never falls back to a default silently.

use serde::Deserialize;
use serde_json::{Map, Value};

use crate::error::Error;
use crate::math::inner::InnerSgMethod;
use crate::math::integral::IntegralMethod;
use crate::math::ndf::NdfModel;
use crate::math::product::ProductMethod;
use crate::math::warp::WarpMethod;
use crate::math::{Asg, Frame, Real, Sg, Vec3};

use super::catalog::{known_ops, shape_of_op, ASG_SHAPE, SG_SHAPE};
use super::fields::{asg, kind, method, sg, some_number, unit_vec, why, Method};

/// A validated request of one op. Serde derives its parsing: the variant is named by `"op"`,
/// its fields are the request's other fields (validated by their `deserialize_with` types).
///
/// Adding an op: a variant here (and a line in [`super::OPS`] for `--help`), then the arm the
/// compiler asks for in [`super::dispatch::compute`], [`Request::op`] and
/// [`super::dispatch::BatchKey::of`] (`NoKernel` until the GPU has one).
#[derive(Clone, Debug, Deserialize)]
#[serde(
    rename_all = "lowercase",
    deny_unknown_fields,
    bound(deserialize = "T: Real")
)]
pub enum Request<T> {
    /// `G(v)`.
    Eval {
        /// The lobe.
        #[serde(deserialize_with = "asg")]
        asg: Asg<T>,
        /// The unit direction.
        #[serde(deserialize_with = "unit_vec")]
        v: Vec3<T>,
    },
    /// `∫ G`.
    Integral {
        /// The lobe.
        #[serde(deserialize_with = "asg")]
        asg: Asg<T>,
        /// How.
        #[serde(
            default = "IntegralMethod::default_method",
            deserialize_with = "method"
        )]
        method: IntegralMethod,
    },
    /// `a · b` as one ASG.
    Product {
        /// First factor.
        #[serde(deserialize_with = "asg")]
        a: Asg<T>,
        /// Second factor.
        #[serde(deserialize_with = "asg")]
        b: Asg<T>,
        /// How.
        #[serde(default = "ProductMethod::default_method", deserialize_with = "method")]
        method: ProductMethod,
    },
    /// ASG ⋆ SG as one ASG.
    Convolve {
        /// The lobe.
        #[serde(deserialize_with = "asg")]
        asg: Asg<T>,
        /// The kernel.
        #[serde(deserialize_with = "sg")]
        sg: Sg<T>,
    },
    /// `∫ asg · sg` (`"op":"inner"` with `asg` and `sg`).
    #[serde(rename = "inner·sg")]
    InnerSg {
        /// The ASG.
        #[serde(deserialize_with = "asg")]
        asg: Asg<T>,
        /// The SG.
        #[serde(deserialize_with = "sg")]
        sg: Sg<T>,
        /// The method (`laplace`, the default, or `paper`: the convolution route).
        #[serde(default = "InnerSgMethod::default_method", deserialize_with = "method")]
        method: InnerSgMethod,
    },
    /// `∫ a · b`, the integral of the product lobe (`"op":"inner"` with `a` and `b`).
    #[serde(rename = "inner·asg")]
    InnerAsg {
        /// First ASG.
        #[serde(deserialize_with = "asg")]
        a: Asg<T>,
        /// Second ASG.
        #[serde(deserialize_with = "asg")]
        b: Asg<T>,
        /// The product method.
        #[serde(default = "ProductMethod::default_method", deserialize_with = "method")]
        method: ProductMethod,
        /// The integral method.
        #[serde(
            default = "IntegralMethod::default_method",
            deserialize_with = "method"
        )]
        integral_method: IntegralMethod,
    },
    /// The lobes of a microfacet NDF.
    Ndf(Ndf<T>),
    /// An NDF lobe warped to incident-light space.
    Warp {
        /// The NDF lobe in half-vector space.
        #[serde(deserialize_with = "asg")]
        ndf: Asg<T>,
        /// The unit view direction.
        #[serde(deserialize_with = "unit_vec")]
        o: Vec3<T>,
        /// How.
        #[serde(default = "WarpMethod::default_method", deserialize_with = "method")]
        method: WarpMethod,
    },
    /// The radiance leaving a surface point (f64 whatever the working precision: the shading
    /// path is f64).
    #[cfg(feature = "render")]
    Shade(Box<super::shade::Shade>),
}

impl<T> Request<T> {
    /// The `"op"` name.
    pub fn op(&self) -> &'static str {
        match self {
            Request::Eval { .. } => "eval",
            Request::Integral { .. } => "integral",
            Request::Product { .. } => "product",
            Request::Convolve { .. } => "convolve",
            Request::InnerSg { .. } | Request::InnerAsg { .. } => "inner",
            Request::Ndf(_) => "ndf",
            Request::Warp { .. } => "warp",
            #[cfg(feature = "render")]
            Request::Shade(_) => "shade",
        }
    }
}

/// An `ndf` request: the model with validated parameters and the tangent frame `[t, b, n]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(try_from = "NdfFields<T>", bound(deserialize = "T: Real"))]
pub struct Ndf<T> {
    /// The model and its parameters.
    pub model: NdfModel<T>,
    /// The tangent frame `[t, b, n]`.
    pub frame: Frame<T>,
}

/// The NDF models, by their `"model"` names.
#[derive(Clone, Copy, Deserialize)]
#[serde(rename_all = "kebab-case")]
enum ModelName {
    AshikhminShirley,
    Beckmann,
    Ggx,
}

/// Every field some model of `ndf` takes; [`Ndf`]'s `TryFrom` checks they fit the model.
#[derive(Deserialize)]
#[serde(deny_unknown_fields, bound(deserialize = "T: Real"))]
struct NdfFields<T> {
    model: ModelName,
    #[serde(default, deserialize_with = "some_number")]
    nu: Option<T>,
    #[serde(default, deserialize_with = "some_number")]
    nv: Option<T>,
    #[serde(default, deserialize_with = "some_number")]
    ax: Option<T>,
    #[serde(default, deserialize_with = "some_number")]
    ay: Option<T>,
    #[serde(deserialize_with = "unit_vec")]
    t: Vec3<T>,
    #[serde(deserialize_with = "unit_vec")]
    b: Vec3<T>,
    #[serde(deserialize_with = "unit_vec")]
    n: Vec3<T>,
}

impl<T: Real> TryFrom<NdfFields<T>> for Ndf<T> {
    type Error = String;
    fn try_from(f: NdfFields<T>) -> Result<Self, String> {
        let (name, keys, others) = match f.model {
            ModelName::AshikhminShirley => ("ashikhmin-shirley", ["nu", "nv"], ["ax", "ay"]),
            ModelName::Beckmann => ("beckmann", ["ax", "ay"], ["nu", "nv"]),
            ModelName::Ggx => ("ggx", ["ax", "ay"], ["nu", "nv"]),
        };
        let param = |k: &str| match k {
            "nu" => f.nu,
            "nv" => f.nv,
            "ax" => f.ax,
            _ => f.ay,
        };
        if let Some(k) = others.iter().find(|k| param(k).is_some()) {
            return Err(format!(
                "unknown field \"{k}\" (op \"ndf\" with model \"{name}\" takes: model, {}, {}, \
                 t, b, n)",
                keys[0], keys[1]
            ));
        }
        let get = |k: &str| {
            param(k).ok_or_else(|| format!("missing field \"{k}\" (model \"{name}\" needs it)"))
        };
        let (p, q) = (get(keys[0])?, get(keys[1])?);
        let model = match f.model {
            ModelName::AshikhminShirley => NdfModel::AshikhminShirley { nu: p, nv: q },
            ModelName::Beckmann => NdfModel::Beckmann { ax: p, ay: q },
            ModelName::Ggx => {
                if let Some((k, a)) = [("ax", p), ("ay", q)]
                    .into_iter()
                    .find(|(_, a)| *a > T::one())
                {
                    return Err(format!(
                        "field \"{k}\": {a} > 1 (GGX's ASG lobes need a roughness <= 1: GGX is \
                         then flatter than uniform and no lobe sum fits it)"
                    ));
                }
                NdfModel::Ggx { ax: p, ay: q }
            }
        };
        model.validate().map_err(|e| match e {
            Error::InvalidInput { what, why } => format!("field \"{what}\": {why}"),
            other => other.to_string(),
        })?;
        let frame = Frame::new(f.t, f.b, f.n)
            .map_err(|e| format!("fields \"t\", \"b\", \"n\" (the tangent frame): {}", why(e)))?;
        Ok(Ndf { model, frame })
    }
}

/// One non-blank input line, parsed.
#[derive(Clone, Debug)]
pub struct Parsed<T> {
    /// The request's `"id"`, echoed in the answer (if the line got far enough to have one).
    pub id: Option<Value>,
    /// The validated request, or what is wrong with the line.
    pub request: Result<Request<T>, String>,
}

/// Whether a line is blank (skipped, no answer): only whitespace, or nothing.
pub fn is_blank(bytes: &[u8]) -> bool {
    std::str::from_utf8(bytes).is_ok_and(|t| t.trim().is_empty())
}

/// Parses and validates one line; `None` for a blank line (skipped, no answer).
pub fn parse_line<T: Real>(bytes: &[u8]) -> Option<Parsed<T>> {
    if is_blank(bytes) {
        return None;
    }
    let text = match std::str::from_utf8(bytes) {
        Ok(text) => text,
        Err(e) => return Some(Parsed::error(format!("not valid UTF-8 ({e})"))),
    };
    let mut obj = match serde_json::from_str::<Value>(text) {
        Ok(Value::Object(obj)) => obj,
        Ok(other) => {
            return Some(Parsed::error(format!(
                "a request must be a JSON object {{\"op\":..}}, got {}",
                kind(&other)
            )))
        }
        Err(e) => return Some(Parsed::error(json_error(text, &e))),
    };
    let id = obj.remove("id");
    Some(Parsed {
        id,
        request: request(obj),
    })
}

impl<T> Parsed<T> {
    /// A line without a request (and without an id).
    pub fn error(why: String) -> Self {
        Parsed {
            id: None,
            request: Err(why),
        }
    }
}

/// The request of a JSON object (its `"id"` already taken out).
fn request<T: Real>(mut obj: Map<String, Value>) -> Result<Request<T>, String> {
    let op = match obj.remove("op") {
        Some(Value::String(op)) => op,
        Some(other) => {
            return Err(format!(
                "field \"op\": expected a string (one of: {}), got {}",
                known_ops(),
                kind(&other)
            ))
        }
        None => return Err(format!("missing field \"op\" (one of: {})", known_ops())),
    };
    // `inner` has two forms, told apart by their fields (serde's variants `inner·sg`, `inner·asg`).
    let op = if op == "inner" {
        let has = |keys: [&str; 2]| keys.iter().any(|k| obj.contains_key(*k));
        match (has(["asg", "sg"]), has(["a", "b"])) {
            (true, true) => {
                return Err(
                    "op \"inner\" takes either \"asg\" and \"sg\" (ASG·SG) or \"a\" and \
                            \"b\" (ASG·ASG), not both"
                        .into(),
                )
            }
            (false, false) => {
                return Err(
                    "missing fields: op \"inner\" needs \"asg\" and \"sg\" (ASG·SG) or \
                            \"a\" and \"b\" (ASG·ASG)"
                        .into(),
                )
            }
            (true, false) => "inner·sg".to_string(),
            (false, true) => "inner·asg".to_string(),
        }
    } else {
        op
    };
    // `{op: rest}` is serde's external tagging: the variant named `op`, with the other fields.
    let tagged = Value::Object(Map::from_iter([(op, Value::Object(obj))]));
    serde_path_to_error::deserialize(tagged).map_err(|e| explain(&e))
}

/// A deserialization error as `field "PATH": what`, the path without its first segment (the op);
/// serde's backquotes become the double quotes of the rest of the messages, and a missing field
/// is named by its full path.
fn explain(e: &serde_path_to_error::Error<serde_json::Error>) -> String {
    use serde_path_to_error::Segment;
    let mut path = String::new();
    for seg in e.path().iter().skip(1) {
        match seg {
            Segment::Seq { index } => path.push_str(&format!("[{index}]")),
            Segment::Map { key } | Segment::Enum { variant: key } => {
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(key);
            }
            Segment::Unknown => path.push_str(".?"),
        }
    }
    let msg = e.inner().to_string().replace('`', "\"");
    if let Some((key, rest)) = msg
        .strip_prefix("missing field \"")
        .and_then(|m| m.split_once('"'))
    {
        let op = e.path().iter().next().map(ToString::to_string);
        let hint = match (path.as_str(), rest) {
            (_, "") if path.is_empty() => op
                .and_then(|op| shape_of_op(op.split('·').next().unwrap_or(&op)))
                .map(|s| format!(" (a request of this op is {s})")),
            ("asg" | "a" | "b" | "ndf", _) if rest.is_empty() || rest.starts_with(" (or") => {
                Some(format!("{rest} (an ASG is {ASG_SHAPE})"))
            }
            ("sg", _) => Some(format!("{rest} (an SG is {SG_SHAPE})")),
            _ => None,
        };
        return format!(
            "missing field \"{}\"{}",
            join(&path, key),
            hint.unwrap_or_else(|| rest.to_string())
        );
    }
    if let Some((_, rest)) = msg
        .strip_prefix("unknown field \"")
        .and_then(|m| m.split_once('"'))
        .filter(|(key, _)| path == *key || path.ends_with(&format!(".{key}")))
    {
        return format!("unknown field \"{path}\"{rest}");
    }
    if let Some(name) = msg
        .strip_prefix("unknown variant \"")
        .and_then(|m| m.split_once('"'))
        .map(|(name, _)| name)
        .filter(|_| e.path().iter().count() == 0)
    {
        return format!(
            "field \"op\": unknown op \"{name}\" (known: {})",
            known_ops()
        );
    }
    match (path.is_empty(), msg.starts_with('(')) {
        (true, _) => msg,
        (false, true) => format!("field \"{path}\" {msg}"),
        (false, false) => format!("field \"{path}\": {msg}"),
    }
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

/// The largest char boundary of `text` at or before byte `i`.
fn floor_boundary(text: &str, i: usize) -> usize {
    (0..=i.min(text.len()))
        .rev()
        .find(|&j| text.is_char_boundary(j))
        .unwrap_or(0)
}

/// Explains a JSON syntax error with the text around it and a hint for the usual causes (every
/// slice on a char boundary: the text may hold any UTF-8).
fn json_error(text: &str, e: &serde_json::Error) -> String {
    // serde_json counts columns from 1; the error is at (or just after) that byte.
    let at = floor_boundary(text, e.column().saturating_sub(1));
    let lo = floor_boundary(text, at.saturating_sub(24));
    let hi = floor_boundary(text, at + 12);
    let near = &text[lo..hi];
    let rest = text[at..].trim_start_matches([' ', ':', ',', '[']);
    let starts = |w: &str| {
        rest.get(..w.len())
            .is_some_and(|s| s.eq_ignore_ascii_case(w))
    };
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
    let before = &text[..at];
    let key = before
        .rfind("\":")
        .filter(|_| !hint.is_empty())
        .and_then(|q| before[..q].rfind('"').map(|o| &before[o + 1..q]))
        .map(|k| format!(" in field \"{k}\""))
        .unwrap_or_default();
    format!("not valid JSON{key}: {e}, near `{near}`{hint}")
}

//! The field types of a request, each validating as it deserializes (a number that fits `T`, a
//! bandwidth `>= 0`, a unit vector, a whole ASG or SG, a method name), so that a bad value is an
//! error at the path of its field ([`super::request`] assembles them into requests).

use serde::de::{Deserializer, Error as _};
use serde::Deserialize;
use serde_json::Value;

use crate::error::Error;
use crate::math::frame::unit;
use crate::math::inner::InnerSgMethod;
use crate::math::integral::IntegralMethod;
use crate::math::product::ProductMethod;
use crate::math::warp::WarpMethod;
use crate::math::{Asg, Frame, Real, Sg, Vec3};

/// The reason of a library validation error, without its `invalid <what>:` prefix (the field
/// path says what).
pub(super) fn why(e: Error) -> String {
    match e {
        Error::InvalidInput { why, .. } => why,
        other => other.to_string(),
    }
}

/// A JSON number as `f64` (serde_json's `Number` names the expected type "a JSON number").
pub(super) fn json_number<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    serde_json::Number::deserialize(d)?
        .as_f64()
        .ok_or_else(|| D::Error::custom("not representable as f64"))
}

/// `x` rounded to `T`; what overflows there is an error.
pub(super) fn to_t<T: Real>(x: f64) -> Result<T, String> {
    let t = T::of(x);
    if t.is_finite() {
        Ok(t)
    } else {
        Err(format!("{x} overflows {}", type_name::<T>()))
    }
}

/// A JSON number rounded to `T`.
pub(super) fn number<'de, D: Deserializer<'de>, T: Real>(d: D) -> Result<T, D::Error> {
    to_t(json_number(d)?).map_err(D::Error::custom)
}

pub(super) fn some_number<'de, D: Deserializer<'de>, T: Real>(d: D) -> Result<Option<T>, D::Error> {
    number(d).map(Some)
}

/// A bandwidth: a number `>= 0` (checked before rounding, so `-1e-50` is no `-0` in f32).
pub(super) fn bandwidth<'de, D: Deserializer<'de>, T: Real>(d: D) -> Result<T, D::Error> {
    let x = json_number(d)?;
    if x < 0.0 {
        return Err(D::Error::custom(format!(
            "{x} is negative (a bandwidth must be finite and >= 0)"
        )));
    }
    to_t(x).map_err(D::Error::custom)
}

/// `[x, y, z]` of unit length (within the frame tolerance; normalised).
pub(super) fn unit_vec<'de, D: Deserializer<'de>, T: Real>(d: D) -> Result<Vec3<T>, D::Error> {
    let xyz = <[serde_json::Number; 3]>::deserialize(d)?;
    let c = |i: usize| {
        let x = xyz[i]
            .as_f64()
            .ok_or_else(|| D::Error::custom("not representable as f64"))?;
        to_t::<T>(x).map_err(D::Error::custom)
    };
    let (x, y, z) = (c(0)?, c(1)?, c(2)?);
    unit("vector", Vec3::new(x, y, z)).map_err(|e| D::Error::custom(why(e)))
}

pub(super) fn amplitude<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    let c = json_number(d)?;
    if c < 0.0 {
        return Err(D::Error::custom(format!(
            "{c} is negative (an amplitude must be finite and >= 0)"
        )));
    }
    Ok(Some(c))
}

/// `log_c`: a number, or `null` for `−∞` (the zero lobe).
pub(super) fn nullable_log<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    #[derive(Deserialize)]
    struct Log(#[serde(deserialize_with = "json_number")] f64);
    Ok(Some(
        Option::<Log>::deserialize(d)?.map_or(f64::NEG_INFINITY, |l| l.0),
    ))
}

/// A lobe's `ln c` in `T` (`−∞` for c = 0) from its fields `"c"` and `"log_c"` (either or both,
/// which must then agree): kept in the log domain, so that a tiny or huge `c` survives f32.
pub(super) fn log_amplitude<T: Real>(c: Option<f64>, log_c: Option<f64>) -> Result<T, String> {
    let l = match (c, log_c) {
        (None, None) => return Err("missing field \"c\" (or \"log_c\")".into()),
        (Some(c), None) => c.ln(),
        (None, Some(l)) => l,
        (Some(c), Some(l)) => {
            let e = l.exp();
            if (c - e).abs() > 1e-12 * c.max(e) {
                return Err(format!(
                    "fields \"c\" = {c} and \"log_c\" = {l} disagree (e^log_c = {e}); give \
                         one of them"
                ));
            }
            l
        }
    };
    let t = T::of(l);
    if l == f64::NEG_INFINITY || t.is_finite() {
        Ok(t)
    } else {
        Err(format!("\"log_c\" = {l} overflows {}", type_name::<T>()))
    }
}

/// An ASG's fields as a request gives them.
#[derive(Deserialize)]
#[serde(
    deny_unknown_fields,
    bound(deserialize = "T: Real"),
    expecting = r#"an ASG {"x":[..],"y":[..],"z":[..],"lambda":L,"mu":M,"c":C}"#
)]
pub(super) struct AsgFields<T> {
    #[serde(deserialize_with = "unit_vec")]
    x: Vec3<T>,
    #[serde(deserialize_with = "unit_vec")]
    y: Vec3<T>,
    #[serde(deserialize_with = "unit_vec")]
    z: Vec3<T>,
    #[serde(deserialize_with = "bandwidth")]
    lambda: T,
    #[serde(deserialize_with = "bandwidth")]
    mu: T,
    #[serde(default, deserialize_with = "amplitude")]
    c: Option<f64>,
    #[serde(default, deserialize_with = "nullable_log")]
    log_c: Option<f64>,
}

/// An ASG `{"x":..,"y":..,"z":..,"lambda":L,"mu":M,"c":C}`, validated.
pub(super) fn asg<'de, D: Deserializer<'de>, T: Real>(d: D) -> Result<Asg<T>, D::Error> {
    let f = AsgFields::<T>::deserialize(d)?;
    let frame = Frame::new(f.x, f.y, f.z)
        .map_err(|e| D::Error::custom(format!("(its x, y, z): {}", why(e))))?;
    let log_c = log_amplitude(f.c, f.log_c).map_err(D::Error::custom)?;
    Asg::with_log_amplitude(frame, f.lambda, f.mu, log_c).map_err(|e| D::Error::custom(why(e)))
}

/// An SG's fields as a request gives them.
#[derive(Deserialize)]
#[serde(
    deny_unknown_fields,
    bound(deserialize = "T: Real"),
    expecting = r#"an SG {"p":[..],"nu":N,"c":C}"#
)]
pub(super) struct SgFields<T> {
    #[serde(deserialize_with = "unit_vec")]
    p: Vec3<T>,
    #[serde(deserialize_with = "bandwidth")]
    nu: T,
    #[serde(default, deserialize_with = "amplitude")]
    c: Option<f64>,
    #[serde(default, deserialize_with = "nullable_log")]
    log_c: Option<f64>,
}

/// An SG `{"p":[..],"nu":N,"c":C}`, validated.
pub(super) fn sg<'de, D: Deserializer<'de>, T: Real>(d: D) -> Result<Sg<T>, D::Error> {
    let f = SgFields::<T>::deserialize(d)?;
    let log_c = log_amplitude(f.c, f.log_c).map_err(D::Error::custom)?;
    Sg::with_log_amplitude(f.p, f.nu, log_c).map_err(|e| D::Error::custom(why(e)))
}

/// A method enum of the library, named in requests by [`Method::name`].
pub trait Method: Copy + 'static {
    /// What it is a method of (`"integral"`), for messages.
    const OF: &'static str;
    /// Every method.
    fn all() -> &'static [Self];
    /// Its name in requests.
    fn name(self) -> &'static str;
    /// The default: the most accurate method.
    fn default_method() -> Self;
}

/// Implements [`Method`] for a library method enum with `ALL` and `name`.
macro_rules! method {
    ($t:ty, $of:literal, $default:expr) => {
        impl Method for $t {
            const OF: &'static str = $of;
            fn all() -> &'static [Self] {
                &<$t>::ALL
            }
            fn name(self) -> &'static str {
                <$t>::name(self)
            }
            fn default_method() -> Self {
                $default
            }
        }
    };
}

method!(IntegralMethod, "integral", IntegralMethod::Exact);
method!(ProductMethod, "product", ProductMethod::Laplace);
method!(WarpMethod, "warp", WarpMethod::Full);
method!(InnerSgMethod, "inner (ASG·SG)", InnerSgMethod::Laplace);

/// A method field: a string naming one of [`Method::all`].
pub(super) fn method<'de, D: Deserializer<'de>, M: Method>(d: D) -> Result<M, D::Error> {
    let known = || {
        M::all()
            .iter()
            .map(|m| m.name())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let v = Value::deserialize(d)?;
    let s = v.as_str().ok_or_else(|| {
        D::Error::custom(format!(
            "expected a string naming the {} method (one of: {}), got {}",
            M::OF,
            known(),
            kind(&v)
        ))
    })?;
    M::all()
        .iter()
        .copied()
        .find(|m| m.name() == s)
        .ok_or_else(|| {
            D::Error::custom(format!(
                "unknown {} method \"{s}\" (known: {})",
                M::OF,
                known()
            ))
        })
}

/// `"f32"` or `"f64"`.
pub(super) fn type_name<T: Real>() -> &'static str {
    if T::EPSILON_F64 > 1e-10 {
        "f32"
    } else {
        "f64"
    }
}

pub(super) fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

//! Answer writing: an [`Answer`] (or the reason there is none) → one JSON line, by serde_json.
//! A number that is not finite has no JSON form: such a result becomes an error line rather
//! than invalid JSON or a silent `null`.

use serde::ser::{Serialize, SerializeStruct, Serializer};
use serde_json::Value;

use crate::math::{Asg, Real, Vec3};

/// The precision numbers are written in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    /// Single precision: a result that is an f32 is written in f32's shortest form (`0.1`, not
    /// `0.10000000149011612`), which reads back to the same f32.
    F32,
    /// Double precision.
    F64,
}

impl Precision {
    /// The precision `T` computes in.
    pub fn of<T: Real>() -> Self {
        if super::fields::type_name::<T>() == "f32" {
            Precision::F32
        } else {
            Precision::F64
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

impl<T: Real> From<&Asg<T>> for Lobe {
    fn from(g: &Asg<T>) -> Self {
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
    /// `{"value":[r,g,b]}`: a radiance (`shade`).
    Rgb([f64; 3]),
}

impl Answer {
    /// `{"value":F}` of a result in `T`.
    pub fn value<T: Real>(x: T) -> Self {
        Answer::Value(x.f64())
    }
    /// `{"asg":ASG}` of a lobe in `T`.
    pub fn asg<T: Real>(g: &Asg<T>) -> Self {
        Answer::Asg(g.into())
    }
    /// `{"value":[r,g,b]}`.
    pub fn rgb(c: [f64; 3]) -> Self {
        Answer::Rgb(c)
    }
}

/// A finite number in the answer's precision.
#[derive(Clone, Copy)]
struct Num(f64, Precision);

impl Serialize for Num {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let Num(x, p) = *self;
        if p == Precision::F32 && f64::from(x as f32) == x {
            s.serialize_f32(x as f32)
        } else {
            s.serialize_f64(x)
        }
    }
}

/// Checks that `x` is finite (JSON has no other numbers).
fn finite(x: f64, what: &str, p: Precision) -> Result<Num, String> {
    if x.is_finite() {
        Ok(Num(x, p))
    } else {
        Err(format!("the result's {what} is {x}, not a finite number"))
    }
}

/// A lobe ready to write: every number checked finite, `log_c` `null` for the zero lobe.
struct LobeOut {
    axes: [[Num; 3]; 3],
    lambda: Num,
    mu: Num,
    c: Num,
    log_c: Option<Num>,
}

impl LobeOut {
    fn of(g: &Lobe, p: Precision) -> Result<Self, String> {
        let c = g.log_c.exp();
        if !c.is_finite() {
            return Err(format!(
                "the result's amplitude c = e^{} overflows f64 (log_c = {})",
                g.log_c, g.log_c
            ));
        }
        let mut axes = [[Num(0.0, p); 3]; 3];
        for (out, axis) in axes.iter_mut().zip(&g.frame) {
            for (o, &x) in out.iter_mut().zip(axis) {
                *o = finite(x, "axis", p)?;
            }
        }
        Ok(LobeOut {
            axes,
            lambda: finite(g.lambda, "lambda", p)?,
            mu: finite(g.mu, "mu", p)?,
            c: finite(c, "c", p)?,
            log_c: match g.log_c {
                f64::NEG_INFINITY => None,
                l => Some(finite(l, "log_c", p)?),
            },
        })
    }
}

impl Serialize for LobeOut {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("Asg", 7)?;
        st.serialize_field("x", &self.axes[0])?;
        st.serialize_field("y", &self.axes[1])?;
        st.serialize_field("z", &self.axes[2])?;
        st.serialize_field("lambda", &self.lambda)?;
        st.serialize_field("mu", &self.mu)?;
        st.serialize_field("c", &self.c)?;
        st.serialize_field("log_c", &self.log_c)?;
        st.end()
    }
}

/// What an answer line carries besides the id.
#[derive(serde::Serialize)]
#[serde(rename_all = "lowercase")]
enum Body {
    Value(Num),
    Asg(LobeOut),
    Asgs(Vec<LobeOut>),
    #[serde(rename = "value")]
    Rgb([Num; 3]),
    Error(String),
}

/// An answer line: `{"id":..,BODY}` (`id` only when the request had one).
#[derive(serde::Serialize)]
struct Line<'a> {
    #[serde(skip_serializing_if = "Option::is_none")]
    id: Option<&'a Value>,
    #[serde(flatten)]
    body: Body,
}

fn body(a: &Answer, p: Precision) -> Result<Body, String> {
    Ok(match a {
        Answer::Value(v) => Body::Value(finite(*v, "value", p)?),
        Answer::Asg(g) => Body::Asg(LobeOut::of(g, p)?),
        Answer::Asgs(gs) => Body::Asgs(
            gs.iter()
                .map(|g| LobeOut::of(g, p))
                .collect::<Result<_, _>>()?,
        ),
        Answer::Rgb(c) => Body::Rgb([
            finite(c[0], "value", p)?,
            finite(c[1], "value", p)?,
            finite(c[2], "value", p)?,
        ]),
    })
}

/// One answer line (without the newline) for physical line `line`, and whether it is a success.
pub fn render(
    line: usize,
    id: Option<&Value>,
    answer: Result<Answer, String>,
    p: Precision,
) -> (String, bool) {
    let (body, ok) = match answer.and_then(|a| body(&a, p)) {
        Ok(b) => (b, true),
        Err(why) => (Body::Error(format!("line {line}: {why}")), false),
    };
    match serde_json::to_string(&Line { id, body }) {
        Ok(text) => (text, ok),
        // Not reachable with finite numbers and string map keys; still an answer line.
        Err(e) => (
            serde_json::json!({"error": format!("line {line}: internal error: {e}")}).to_string(),
            false,
        ),
    }
}

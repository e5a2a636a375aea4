//! Peers: what a user would write instead of calling the library. Each "plain loop" is the
//! straightforward scalar f32 code of the paper's formula, inline, on the user's own struct, run
//! on the same warm pool (rayon, every core, preallocated output) as the library's CPU rows, and
//! measured by the same [`measure`] (errors against the same reference):
//!
//! - eval: `c·max(v·z, 0)·exp(−λ(v·x)² − μ(v·y)²)` (paper Eq. 1);
//! - integral: `π c / √(λμ)` (the paper's large-bandwidth normalisation);
//! - inner ASG·SG: the convolution of paper Eq. 12 evaluated at the SG's axis, written out.
//!
//! The same plain loops at the sizes a user would call `asg::bulk` or the device for are the rows
//! of [`super::bulk_rows`].

use asg::math::{Asg, Sg, Vec3};

use super::harness::{Backend, Harness};
use super::inputs::Inputs;
use super::measure::{measure, Operator, Sample};

/// The method name of every peer row.
pub const PLAIN: &str = "plain loop";

/// A lobe as a user stores it: three axes, two bandwidths, the amplitude.
#[derive(Clone, Copy, Debug, Default)]
pub struct PlainLobe {
    x: [f32; 3],
    y: [f32; 3],
    z: [f32; 3],
    lambda: f32,
    mu: f32,
    c: f32,
}

/// An SG as a user stores it: axis, bandwidth, amplitude.
#[derive(Clone, Copy, Debug, Default)]
pub struct PlainSg {
    /// Unit axis.
    pub p: [f32; 3],
    /// Bandwidth ν of `c·exp(2ν(v·p − 1))`.
    pub nu: f32,
    /// Amplitude.
    pub c: f32,
}

impl PlainSg {
    /// The user's copy of a library SG (made before timing).
    pub fn of(s: &Sg<f32>) -> Self {
        Self {
            p: arr(s.axis()),
            nu: s.nu(),
            c: s.c(),
        }
    }
}

/// A vector as a user stores it.
pub fn arr(v: Vec3<f32>) -> [f32; 3] {
    [v.x, v.y, v.z]
}

impl PlainLobe {
    /// The user's copy of a library lobe (made before timing).
    pub fn of(a: &Asg<f32>) -> Self {
        let f = a.frame();
        Self {
            x: arr(f.x()),
            y: arr(f.y()),
            z: arr(f.z()),
            lambda: a.lambda(),
            mu: a.mu(),
            c: a.c(),
        }
    }
}

fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The plain eval.
#[inline]
pub fn plain_eval(l: &PlainLobe, v: [f32; 3]) -> f32 {
    let (vx, vy, vz) = (dot(v, l.x), dot(v, l.y), dot(v, l.z));
    l.c * vz.max(0.0) * (-l.lambda * vx * vx - l.mu * vy * vy).exp()
}

/// The plain integral.
pub fn plain_integral(l: &PlainLobe) -> f32 {
    std::f32::consts::PI * l.c / (l.lambda * l.mu).sqrt()
}

/// The plain ASG·SG inner product.
pub fn plain_inner_sg(l: &PlainLobe, s: &PlainSg) -> f32 {
    let (ln, mn) = (l.lambda + s.nu, l.mu + s.nu);
    let (px, py, pz) = (dot(s.p, l.x), dot(s.p, l.y), dot(s.p, l.z));
    let (lc, mc) = (l.lambda * s.nu / ln, l.mu * s.nu / mn);
    l.c * s.c * std::f32::consts::PI / (ln * mn).sqrt()
        * pz.max(0.0)
        * (-lc * px * px - mc * py * py).exp()
}

/// A light as a user stores it: one SG of amplitude 1 and the RGB it scales.
pub type PlainLight = (PlainSg, [f32; 3]);

/// The user's copy of fitted RGB lights (channels sharing axis and bandwidth, as
/// `asg::render::sgfit` makes them): red's axis and bandwidth, the three amplitudes.
pub fn plain_lights(lights: &[[Sg<f32>; 3]]) -> Vec<PlainLight> {
    lights
        .iter()
        .map(|l| {
            let sg = PlainSg {
                p: arr(l[0].axis()),
                nu: l[0].nu(),
                c: 1.0,
            };
            (sg, l.map(|s| s.c()))
        })
        .collect()
}

/// The plain light loop: the convolution at each light's axis once, times its RGB.
pub fn plain_light_sum(l: &PlainLobe, lights: &[PlainLight]) -> [f32; 3] {
    let mut out = [0f32; 3];
    for (s, rgb) in lights {
        let v = plain_inner_sg(l, s);
        for (o, c) in out.iter_mut().zip(rgb) {
            *o += c * v;
        }
    }
    out
}

/// The relative L2 error of an RGB value against its reference (`None` where not finite).
pub fn rgb_error(o: [f64; 3], t: [f64; 3]) -> Option<f64> {
    let norm = |v: [f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let e = norm([0, 1, 2].map(|k| o[k] - t[k])) / norm(t);
    e.is_finite().then_some(e)
}

/// A plain loop `f` measured as the peer of the library operator `of` (same sample, same
/// error).
pub struct Peer<'a, O: Operator, P> {
    of: &'a O,
    f: &'a (dyn Fn(&P) -> Option<O::Out32> + Sync),
}

impl<O: Operator, P: Sync> Operator for Peer<'_, O, P> {
    type In64 = O::In64;
    type In32 = P;
    type Out = O::Out;
    type Out32 = O::Out32;
    type Soa = ();
    const OP: &'static str = O::OP;
    fn method(&self) -> String {
        PLAIN.into()
    }
    fn backends(&self) -> &'static [Backend] {
        &[Backend::Plain]
    }
    fn cpu32(&self, x: &P) -> Option<O::Out32> {
        (self.f)(x)
    }
    fn split(&self, _: &[P]) {}
    fn error(&self, i: usize, out: &O::Out) -> Option<f64> {
        self.of.error(i, out)
    }
}

/// Measures the plain loop `f` on the user's copies (`conv`) of `inputs`' f32 sample and batch.
pub fn peer<O: Operator, P: Sync + Send>(
    h: &mut Harness,
    inputs: &Inputs<O::In64, O::In32>,
    of: &O,
    conv: impl Fn(&O::In32) -> P + Sync,
    f: &(dyn Fn(&P) -> Option<O::Out32> + Sync),
) {
    let err32 = h.pool.map(&inputs.err32, &conv);
    let thr32 = h.pool.map(&inputs.thr32, &conv);
    let s = Sample {
        err64: &inputs.err64,
        err32: &err32,
        thr64: &inputs.thr64,
        thr32: &thr32,
    };
    measure(h, &s, &Peer { of, f });
}

//! Shared helpers of the integration tests: random frames and lobes from a fixed seed, rotations.
#![allow(dead_code)]

use asg::math::{Asg, Frame, Real, Sg, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

// The library's own unit tests (src/reference/tests.rs) load it too.
#[allow(clippy::duplicate_mod)]
mod sample;
pub use sample::unit_vec;

/// A deterministic RNG for a test (fixed seed per test name).
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// The largest error `draw` gives over `draws` draws from `r`; a draw that returns `None` does
/// not count (e.g. a value too small to have a relative error).
pub fn worst_of(
    r: &mut ChaCha8Rng,
    draws: usize,
    mut draw: impl FnMut(&mut ChaCha8Rng) -> Option<f64>,
) -> f64 {
    (0..draws).filter_map(|_| draw(r)).fold(0.0, f64::max)
}

/// A 3×3 rotation (row-major) from a unit quaternion.
#[derive(Clone, Copy, Debug)]
pub struct Rotation(pub [[f64; 3]; 3]);

impl Rotation {
    /// A uniformly random rotation (random unit quaternion).
    pub fn random(r: &mut impl Rng) -> Self {
        let (u1, u2, u3): (f64, f64, f64) = (r.random(), r.random(), r.random());
        let tau = std::f64::consts::TAU;
        let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
        let (w, x, y, z) = (
            a * (tau * u2).sin(),
            a * (tau * u2).cos(),
            b * (tau * u3).sin(),
            b * (tau * u3).cos(),
        );
        Self([
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - w * z),
                2.0 * (x * z + w * y),
            ],
            [
                2.0 * (x * y + w * z),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - w * x),
            ],
            [
                2.0 * (x * z - w * y),
                2.0 * (y * z + w * x),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ])
    }
    /// The rotation by `angle` about the unit `axis` (Rodrigues).
    pub fn about(axis: Vec3<f64>, angle: f64) -> Self {
        let (s, c) = angle.sin_cos();
        let (x, y, z) = (axis.x, axis.y, axis.z);
        let t = 1.0 - c;
        Self([
            [c + x * x * t, x * y * t - z * s, x * z * t + y * s],
            [y * x * t + z * s, c + y * y * t, y * z * t - x * s],
            [z * x * t - y * s, z * y * t + x * s, c + z * z * t],
        ])
    }
    /// `R v`.
    pub fn apply(&self, v: Vec3<f64>) -> Vec3<f64> {
        let m = &self.0;
        Vec3::new(
            m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z,
            m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
            m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z,
        )
    }
    /// The rotated frame.
    pub fn frame(&self, f: &Frame<f64>) -> Frame<f64> {
        Frame::new(self.apply(f.x()), self.apply(f.y()), self.apply(f.z())).expect("rotated frame")
    }
    /// The rotated ASG.
    pub fn asg(&self, g: &Asg<f64>) -> Asg<f64> {
        Asg::with_log_amplitude(self.frame(g.frame()), g.lambda(), g.mu(), g.log_c()).unwrap()
    }
    /// The rotated SG.
    pub fn sg(&self, g: &Sg<f64>) -> Sg<f64> {
        Sg::with_log_amplitude(self.apply(g.axis()), g.nu(), g.log_c()).unwrap()
    }
}

/// `f` tilted by `angle` about a random direction in its tangent plane (the axis moves by
/// exactly `angle`).
pub fn tilted_frame(r: &mut impl Rng, f: &Frame<f64>, angle: f64) -> Frame<f64> {
    let t = unit_vec(r);
    let tangent = (t - f.z() * t.dot(f.z())).normalize();
    Rotation::about(tangent, angle).frame(f)
}

/// An ASG with bandwidths log-uniform in [1e-3, 1e6] and amplitude `c`.
pub fn random_asg(r: &mut impl Rng, frame: Frame<f64>, c: f64) -> Asg<f64> {
    Asg::new(
        frame,
        log_uniform(r, 1e-3, 1e6),
        log_uniform(r, 1e-3, 1e6),
        c,
    )
    .unwrap()
}

/// Every pair `(l, m)` of `values` (the bandwidth grids), `l` the outer loop.
pub fn pairs(values: &[f64]) -> impl Iterator<Item = (f64, f64)> + '_ {
    values
        .iter()
        .flat_map(move |&l| values.iter().map(move |&m| (l, m)))
}

/// The standard frame `[e_x, e_y, e_z]`.
pub fn identity_frame<T: Real>() -> Frame<T> {
    let (o, z) = (T::one(), T::zero());
    Frame::new(Vec3::new(o, z, z), Vec3::new(z, o, z), Vec3::new(z, z, o)).unwrap()
}

/// A random frame (uniformly random rotation of the identity).
pub fn random_frame(r: &mut impl Rng) -> Frame<f64> {
    Rotation::random(r).frame(&identity_frame())
}

/// An ASG with the given frame and bandwidths, amplitude 1.
pub fn asg(frame: Frame<f64>, lambda: f64, mu: f64) -> Asg<f64> {
    Asg::new(frame, lambda, mu, 1.0).unwrap()
}

/// An ASG around the standard frame rotated by `tilt` about the axis (1,1,0)/√2 and twisted by
/// `twist` about its own axis: the "lobe 2 tilted and twisted" setup of docs/math.md §3.3.
pub fn tilted(lambda: f64, mu: f64, tilt_deg: f64, twist_deg: f64) -> Asg<f64> {
    let id = identity_frame::<f64>();
    let tilt = Rotation::about(Vec3::new(1.0, 1.0, 0.0).normalize(), tilt_deg.to_radians());
    let f = tilt.frame(&id);
    let twist = Rotation::about(f.z(), twist_deg.to_radians());
    asg(twist.frame(&f), lambda, mu)
}

/// Six directions within two widths of the lobe's peak: offsets `(s_x, s_y)` from its axis along
/// its tangents in units of `1/√(2λ + 1)` and `1/√(2μ + 1)` (the widths including the smooth
/// term), `(0, 0), (1, 0), (0, 1), (−1, ½), (2, −2), (0.7, 1.4)`.
pub fn near_peak(g: &Asg<f64>) -> [Vec3<f64>; 6] {
    let f = g.frame();
    [
        (0.0, 0.0),
        (1.0, 0.0),
        (0.0, 1.0),
        (-1.0, 0.5),
        (2.0, -2.0),
        (0.7, 1.4),
    ]
    .map(|(sx, sy): (f64, f64)| {
        (f.z()
            + f.x() * (sx / (2.0 * g.lambda() + 1.0).sqrt())
            + f.y() * (sy / (2.0 * g.mu() + 1.0).sqrt()))
        .normalize()
    })
}

/// Log-uniform sample in `[lo, hi]`.
pub fn log_uniform(r: &mut impl Rng, lo: f64, hi: f64) -> f64 {
    (r.random_range(lo.ln()..=hi.ln())).exp()
}

/// Position of `x` on the line of f32 values (`±0` both at 0), for ulp distances.
fn ordinal(x: f32) -> i64 {
    let b = x.to_bits();
    let m = (b & 0x7fff_ffff) as i64;
    if b >> 31 == 1 {
        -m
    } else {
        m
    }
}

/// Distance in ulps between `a` and `b` (0 for two NaNs, `u64::MAX` for one NaN).
pub fn ulps(a: f32, b: f32) -> u64 {
    match (a.is_nan(), b.is_nan()) {
        (true, true) => 0,
        (false, false) => ordinal(a).abs_diff(ordinal(b)),
        _ => u64::MAX,
    }
}

//! The f32 error bound of the device's `asg_eval`, shared by the embedding example and the GPU
//! tests (`tests/common_gpu`): one formula, included by `#[path]` where it is needed.

use asg::{Asg, Vec3};

/// The f32 error bound for `asg_eval` at `(g, v)` whose f64 reference value is `value`.
///
/// The f32 kernel computes `l = (v·x, v·y, v·z)` with an absolute error of a few eps (the
/// inputs themselves are rounded to f32), so the exponent `e = log c − λ lx² − μ ly²` carries an
/// absolute error of about `eps (|log c| + λ lx² + μ ly² + 2λ|lx| + 2μ|ly|)` (rounding of the
/// terms plus `∂e/∂lx · δlx`), and GLSL's `exp` adds `(3 + 2|e|)` ulp. The smooth term
/// `max(lz, 0)` has an absolute error of a few eps. Bound, with a safety factor 8:
/// `|gpu − ref| ≤ 8 eps (1 + |e| + S) G + 8 eps e^e + 2e-38` (the last for f32 subnormals,
/// which a device may flush to zero).
pub fn eval_bound(g: &Asg<f64>, v: Vec3<f64>, value: f64) -> f64 {
    if g.is_zero() {
        return 2e-38;
    }
    let eps = f64::from(f32::EPSILON);
    let l = g.frame().to_local(v);
    let (lam, mu, log_c) = (g.lambda(), g.mu(), g.log_c());
    let e = log_c - lam * l.x * l.x - mu * l.y * l.y;
    let s = log_c.abs()
        + lam * l.x * l.x
        + mu * l.y * l.y
        + 2.0 * lam * l.x.abs()
        + 2.0 * mu * l.y.abs();
    8.0 * eps * (1.0 + e.abs() + s) * value + 8.0 * eps * e.exp() + 2e-38
}

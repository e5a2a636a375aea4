//! The plain baseline for the environment fit: `n` SG lobes on fixed directions (a spherical
//! Fibonacci set, as BakingLab places them) with one fixed sharpness, and only their RGB amplitudes
//! fitted, by non-negative least squares over every texel (weighted by its solid angle). It is what
//! the adaptive fit ([`super::fit_sgs`]: greedy placement, hot spots, Levenberg–Marquardt over
//! axes and sharpness too) is compared with: `tests/real_maps.rs` prints both on real maps.

use crate::error::{Error, Result};
use crate::math::{Sg, Vec3};
use crate::render::envmap::EnvMap;

use crate::math::vec3::fibonacci_direction;

use super::linalg::{add_outer_upper, mirror_upper, nnls_descent};
use super::lobes::rgb;
use super::RgbSg;

/// `n` unit directions spread evenly over the sphere (the spherical Fibonacci lattice,
/// [`crate::math::vec3::fibonacci_direction`]).
pub fn fibonacci_directions(n: usize) -> Vec<Vec3<f64>> {
    (0..n).map(|k| fibonacci_direction(k, n)).collect()
}

/// The sharpness `ν` (contract convention `exp(2ν(v·p − 1))`) at which an SG falls to half its
/// peak at the mean spacing of `n` evenly spread lobes (`θ = √(4π/n)`), times `scale`: neighbours
/// then meet at half height, which is BakingLab's rule of thumb for a fixed basis.
pub fn fixed_sharpness(n: usize, scale: f64) -> f64 {
    let theta = (4.0 * std::f64::consts::PI / n as f64)
        .sqrt()
        .min(std::f64::consts::PI);
    scale * std::f64::consts::LN_2 / (2.0 * (1.0 - theta.cos()))
}

/// Fits `n` SGs on [`fibonacci_directions`] with sharpness [`fixed_sharpness`]`(n, scale)` to
/// `env`: per channel, `min_{c ≥ 0} Σ_texels ω (Σ_a c_a G_a(d) − L(d))²` (projected coordinate
/// descent on the normal equations). Lobes whose three amplitudes are 0 are dropped.
///
/// ```
/// use asg::render::envmap::EnvMap;
/// use asg::render::sgfit::{fit_sgs_nnls, rel_l2_error};
///
/// let env = EnvMap::from_fn(32, |d| [(1.0 + d.z) as f32; 3]).unwrap();
/// let lobes = fit_sgs_nnls(&env, 12, 1.0).unwrap();
/// assert!(rel_l2_error(&env, &lobes) < 0.2);
/// ```
pub fn fit_sgs_nnls(env: &EnvMap, n: usize, scale: f64) -> Result<Vec<RgbSg>> {
    if n == 0 || n > 4096 {
        return Err(Error::invalid("lobes", format!("{n} not in 1..=4096")));
    }
    if !(scale.is_finite() && scale > 0.0) {
        return Err(Error::invalid(
            "scale",
            format!("{scale} must be finite and > 0"),
        ));
    }
    let axes = fibonacci_directions(n);
    let nu = fixed_sharpness(n, scale);
    let basis = axes
        .iter()
        .map(|&p| Sg::new(p, nu, 1.0))
        .collect::<Result<Vec<_>>>()?;
    let mut gram = vec![0.0; n * n];
    let mut rhs = vec![[0.0; 3]; n];
    let mut g = vec![0.0; n];
    for j in 0..env.height() {
        let om = env.texel_solid_angle(j);
        for i in 0..env.width() {
            let d = env.texel_dir(i, j);
            let t = env.texel(i, j);
            for (ga, sg) in g.iter_mut().zip(&basis) {
                *ga = sg.eval(d);
            }
            add_outer_upper(&mut gram, &g, om);
            let t = t.map(f64::from);
            for (r, &ga) in rhs.iter_mut().zip(&g) {
                *r = rgb::add(*r, rgb::scale(t, om * ga));
            }
        }
    }
    mirror_upper(&mut gram, n);
    let mut amps = vec![[0.0; 3]; n];
    for ch in 0..3 {
        let b: Vec<f64> = rhs.iter().map(|r| r[ch]).collect();
        let mut c = vec![0.0; n];
        nnls_descent(&gram, &b, &mut c, f64::INFINITY, 2000, 1e-9, 1e-12);
        for (a, x) in amps.iter_mut().zip(c) {
            a[ch] = x;
        }
    }
    axes.into_iter()
        .zip(amps)
        .filter(|(_, c)| c.iter().any(|&x| x > 0.0))
        .map(|(p, c)| RgbSg::new(p, nu, c))
        .collect()
}

//! The built-in default sky ([`default_sky`]), generated in code.

use super::{dims_ok, row_solid_angle, texel_dir_wh, EnvMap};
use crate::error::Result;
use crate::math::Vec3;

/// Direction of the default sky's sun: elevation `asin 0.6 ≈ 36.87°`, azimuth
/// `atan2(0.48, 0.64) ≈ 36.87°` from `+x` towards `+y`.
pub const DEFAULT_SKY_SUN_DIR: [f64; 3] = [0.64, 0.48, 0.6];
/// Angular radius of the default sky's sun disc, in degrees (a 1° wide disc).
pub const DEFAULT_SKY_SUN_RADIUS_DEG: f64 = 0.5;
/// Limb-darkening coefficient `u` of the sun disc: `I(θ) = I₀ (1 − u (1 − √(1 − (θ/R)²)))`.
pub const DEFAULT_SKY_SUN_LIMB: f64 = 0.6;
/// `∫ L dω` per channel of the sun disc alone (exact by construction: `I₀` is normalised to it).
/// Its peak radiance is about `4.2·10⁴`.
pub const DEFAULT_SKY_SUN_ENERGY: [f64; 3] = [8.0, 7.2, 6.0];
/// `∫ L dω` per channel of the whole continuous default sky (sun included), measured by
/// quadrature at high resolution (5 significant digits). The texel images of
/// [`default_sky`] reproduce it within 0.1 % for `height ≥ 64`.
pub const DEFAULT_SKY_ENERGY: [f64; 3] = [12.778, 12.917, 14.018];

const ZENITH: [f64; 3] = [0.25, 0.45, 1.0];
const HORIZON: [f64; 3] = [1.0, 1.0, 1.05];
const GROUND: [f64; 3] = [0.10, 0.09, 0.07];
/// Width in `z = cos θ` of the haze band where the ground blends into the horizon.
const HAZE: f64 = 0.05;
/// Circumsolar aureole: `A · exp(−θ / θ_a)`.
const AUREOLE: [f64; 3] = [10.0, 8.0, 5.0];
const AUREOLE_DEG: f64 = 2.0;

/// A soft disc light: radiance `c` inside `inner`, smooth falloff to 0 at `outer` (degrees).
struct Blob {
    elevation_deg: f64,
    azimuth_deg: f64,
    inner_deg: f64,
    outer_deg: f64,
    c: [f64; 3],
}

const BLOBS: [Blob; 4] = [
    // A warm white "window".
    Blob {
        elevation_deg: 15.0,
        azimuth_deg: 160.0,
        inner_deg: 5.0,
        outer_deg: 10.0,
        c: [7.0, 6.8, 6.0],
    },
    // An orange lamp low on the horizon.
    Blob {
        elevation_deg: 5.0,
        azimuth_deg: 250.0,
        inner_deg: 2.0,
        outer_deg: 6.0,
        c: [6.0, 2.0, 0.5],
    },
    // A broad cyan panel high in the sky.
    Blob {
        elevation_deg: 65.0,
        azimuth_deg: 290.0,
        inner_deg: 8.0,
        outer_deg: 18.0,
        c: [0.8, 2.4, 3.2],
    },
    // A dim bright patch on the ground (sunlit wall / floor bounce).
    Blob {
        elevation_deg: -30.0,
        azimuth_deg: 80.0,
        inner_deg: 5.0,
        outer_deg: 25.0,
        c: [0.8, 0.75, 0.6],
    },
];

fn dir_deg(elevation_deg: f64, azimuth_deg: f64) -> Vec3<f64> {
    let (se, ce) = elevation_deg.to_radians().sin_cos();
    let (sa, ca) = azimuth_deg.to_radians().sin_cos();
    Vec3::new(ce * ca, ce * sa, se)
}

fn angle_between(a: Vec3<f64>, b: Vec3<f64>) -> f64 {
    // atan2(|a×b|, a·b): accurate at small angles, unlike acos.
    a.cross(b).length().atan2(a.dot(b))
}

fn smootherstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

fn sun_profile(theta: f64) -> f64 {
    let r = DEFAULT_SKY_SUN_RADIUS_DEG.to_radians();
    if theta >= r {
        return 0.0;
    }
    let q = theta / r;
    1.0 - DEFAULT_SKY_SUN_LIMB * (1.0 - (1.0 - q * q).sqrt())
}

/// `∫ profile dω = 2π ∫₀ᴿ p(θ) sin θ dθ` by the midpoint rule in θ with many steps (the
/// integrand is bounded; relative error ≪ 1e-6).
#[cfg(test)]
fn sun_profile_integral() -> f64 {
    let r = DEFAULT_SKY_SUN_RADIUS_DEG.to_radians();
    let n = 20_000;
    let dt = r / n as f64;
    let mut s = 0.0;
    for k in 0..n {
        let t = (k as f64 + 0.5) * dt;
        s += sun_profile(t) * t.sin();
    }
    2.0 * std::f64::consts::PI * s * dt
}

/// The continuous default sky model: one function of direction.
struct SkyModel {
    sun: Vec3<f64>,
    blobs: Vec<(Vec3<f64>, f64, f64, [f64; 3])>,
}

impl SkyModel {
    fn new() -> Self {
        Self {
            sun: Vec3::from_array(DEFAULT_SKY_SUN_DIR).normalize(),
            blobs: BLOBS
                .iter()
                .map(|b| {
                    (
                        dir_deg(b.elevation_deg, b.azimuth_deg),
                        b.inner_deg.to_radians(),
                        b.outer_deg.to_radians(),
                        b.c,
                    )
                })
                .collect(),
        }
    }

    /// Sky, ground and blobs (everything but the sun and its aureole) at `d`.
    fn smooth(&self, d: Vec3<f64>) -> [f64; 3] {
        let z = d.z;
        let mut out = [0.0; 3];
        // Sky gradient above the horizon, haze blend into the ground below it.
        if z >= 0.0 {
            let t = z.sqrt();
            for ch in 0..3 {
                out[ch] = HORIZON[ch] + (ZENITH[ch] - HORIZON[ch]) * t;
            }
        } else {
            let s = smootherstep(-HAZE, 0.0, z);
            for ch in 0..3 {
                out[ch] = GROUND[ch] + (HORIZON[ch] - GROUND[ch]) * s;
            }
        }
        for (axis, inner, outer, c) in &self.blobs {
            let a = angle_between(d, *axis);
            if a < *outer {
                let f = 1.0 - smootherstep(*inner, *outer, a);
                for ch in 0..3 {
                    out[ch] += c[ch] * f;
                }
            }
        }
        out
    }

    /// The sun disc's profile (peak 1) and the aureole's profile (peak 1) at `d`.
    fn sun(&self, d: Vec3<f64>) -> (f64, f64) {
        let a = angle_between(d, self.sun);
        (sun_profile(a), (-a / AUREOLE_DEG.to_radians()).exp())
    }
}

/// The built-in default environment: `2·height × height` texels (`height ≥ 1`), generated in
/// code, deterministic, no file needed. Contents (all radiances linear RGB):
/// - a sky gradient from near-white `[1, 1, 1.05]` at the horizon to blue `[0.25, 0.45, 1]` at
///   the zenith (`mix` by `√cos θ`), a dim ground `[0.10, 0.09, 0.07]`, blended through a haze
///   band `−0.05 < cos θ < 0`;
/// - a sun of angular radius [`DEFAULT_SKY_SUN_RADIUS_DEG`] towards [`DEFAULT_SKY_SUN_DIR`],
///   limb-darkened ([`DEFAULT_SKY_SUN_LIMB`]), carrying exactly [`DEFAULT_SKY_SUN_ENERGY`]
///   (peak ≈ 4.2·10⁴), with a circumsolar aureole `[10, 8, 5] · exp(−θ/2°)`;
/// - four soft disc lights: a warm white window (elevation 15°, azimuth 160°, radius 10°,
///   `[7, 6.8, 6]`), an orange lamp (5°, 250°, 6°, `[6, 2, 0.5]`), a broad cyan panel (65°,
///   290°, 18°, `[0.8, 2.4, 3.2]`) and a dim bounce patch on the ground (−30°, 80°, 25°,
///   `[0.8, 0.75, 0.6]`).
///
/// Texels away from the sun hold the model at their centre; texels near the sun add the disc's
/// average over the texel (supersampled, weighted by `sin θ`), renormalised so that the map's
/// sun carries exactly [`DEFAULT_SKY_SUN_ENERGY`] at any resolution. The whole map's energy is [`DEFAULT_SKY_ENERGY`].
pub fn default_sky(height: usize) -> Result<EnvMap> {
    let width = 2 * height;
    dims_ok(width, height)?;
    let model = SkyModel::new();
    let dt = std::f64::consts::PI / height as f64;
    let dp = 2.0 * std::f64::consts::PI / width as f64;
    let sun_r = DEFAULT_SKY_SUN_RADIUS_DEG.to_radians();
    // A texel whose centre is within this angle of the sun centre may overlap the disc.
    let near = sun_r + 1.5 * dt.max(dp);
    // About 128 subsamples across the sun's diameter.
    let sub = ((64.0 * dt / sun_r).ceil() as usize).clamp(8, 512);
    let mut smooth = Vec::with_capacity(width * height);
    let mut sun: Vec<(usize, [f64; 3])> = Vec::new();
    for j in 0..height {
        for i in 0..width {
            let centre = texel_dir_wh(width, height, i, j);
            smooth.push(model.smooth(centre));
            if angle_between(centre, model.sun) < near {
                // Average of the sun disc (and the aureole's cusp) over the texel.
                let mut acc = [0.0; 3];
                let mut wsum = 0.0;
                for sj in 0..sub {
                    let theta = (j as f64 + (sj as f64 + 0.5) / sub as f64) * dt;
                    let w = theta.sin();
                    for si in 0..sub {
                        let phi = (i as f64 + (si as f64 + 0.5) / sub as f64) * dp;
                        let d = EnvMap::dir(
                            phi / (2.0 * std::f64::consts::PI),
                            theta / std::f64::consts::PI,
                        );
                        let (disc, aureole) = model.sun(d);
                        acc[0] += w * disc;
                        acc[1] += w * aureole;
                        wsum += w;
                    }
                }
                sun.push((j * width + i, [acc[0] / wsum, acc[1] / wsum, 0.0]));
            } else {
                let (_, aureole) = model.sun(centre);
                for ch in 0..3 {
                    smooth[j * width + i][ch] += AUREOLE[ch] * aureole;
                }
            }
        }
    }
    // Renormalise the disc so that its discrete energy is exactly DEFAULT_SKY_SUN_ENERGY (the
    // sampling of a sharp-edged disc is otherwise off by a few 0.1 %).
    let disc_integral: f64 = sun
        .iter()
        .map(|(k, v)| v[0] * row_solid_angle(width, height, k / width))
        .sum();
    let scale = if disc_integral > 0.0 {
        1.0 / disc_integral
    } else {
        0.0
    };
    for (k, v) in &sun {
        for ch in 0..3 {
            smooth[*k][ch] += DEFAULT_SKY_SUN_ENERGY[ch] * v[0] * scale + AUREOLE[ch] * v[1];
        }
    }
    let texels = smooth
        .iter()
        .map(|v| [v[0] as f32, v[1] as f32, v[2] as f32])
        .collect();
    Ok(EnvMap::new(width, height, texels)?.with_name("the built-in sky"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sun_peak_radiance() {
        // The continuous disc's peak, I0 = E / ∫ profile dω, is the documented ≈ 4.2e4.
        let peak = DEFAULT_SKY_SUN_ENERGY[0] / sun_profile_integral();
        assert!((peak / 4.18e4 - 1.0).abs() < 0.01, "{peak}");
    }
}

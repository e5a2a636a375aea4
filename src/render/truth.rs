//! The light of the ground truth: the true environment map with its hot texels split off (so a
//! sub-texel sun is integrated by its own nodes), and the box-filtered irradiance samples of the
//! diffuse term. [`super::render_reference`] and [`super::shade::shade_reference`] integrate
//! against it (docs/math.md §6.3).

use crate::error::Result;
use crate::math::Vec3;
use crate::reference::quad::gauss_legendre;

use super::envmap::{EnvMap, Rgb};
use super::sgfit::RgbSg;

/// The environment box-filtered down to `height` rows (solid-angle weighted), as (direction,
/// radiance × solid angle) pairs: the quadrature of the diffuse irradiance `∫ L (n·i)⁺ di`
/// (the clamped cosine is smooth, so a coarse map is accurate to ~1e-3).
pub fn irradiance_samples(env: &EnvMap, height: usize) -> Vec<(Vec3<f64>, Rgb)> {
    let f = (env.height() / height.max(1)).max(1);
    let (w, h) = (env.width() / f, env.height() / f);
    let mut out = Vec::with_capacity(w * h);
    for j in 0..h {
        for i in 0..w {
            let mut sum = [0.0f64; 3];
            let mut dir = Vec3::new(0.0, 0.0, 0.0);
            for jj in j * f..(j + 1) * f {
                let omega = env.texel_solid_angle(jj);
                for ii in i * f..(i + 1) * f {
                    let t = env.texel(ii, jj);
                    for k in 0..3 {
                        sum[k] += t[k] as f64 * omega;
                    }
                    dir = dir + env.texel_dir(ii, jj) * omega;
                }
            }
            out.push((dir.normalize(), sum));
        }
    }
    out
}

/// `∫ L(i) (n·i)⁺ di` from [`irradiance_samples`].
pub fn irradiance(samples: &[(Vec3<f64>, Rgb)], n: Vec3<f64>) -> Rgb {
    let mut e = [0.0; 3];
    for (d, l) in samples {
        let c = n.dot(*d);
        if c > 0.0 {
            for k in 0..3 {
                e[k] += l[k] * c;
            }
        }
    }
    e
}

/// The environment split for the ground-truth quadrature: `L = L_background + L_hot` exactly,
/// since the bilinear lookup is linear in the texels. Hot texels (luminance above
/// [`HOT_FACTOR`] × the map's mean: the sun) are zeroed in `background` and integrated
/// separately: each hot texel `k` contributes `T_k · hat_k(i)`, its bilinear basis function
/// (support: the 2 × 2 texel cells around its centre), which [`split_hot`] turns into
/// quadrature nodes in `(φ, θ)` once per image. A sun smaller than a texel is then integrated as
/// exactly as a broad sky, at a few thousand BRDF evaluations per pixel.
pub struct SplitEnv {
    /// The map with its hot texels zeroed.
    pub background: EnvMap,
    /// `(direction, L_hot · dω)` quadrature nodes of the hot part.
    pub hot: Vec<(Vec3<f64>, Rgb)>,
}

/// A texel is hot above this multiple of the map's mean luminance (as in `sgfit`).
pub const HOT_FACTOR: f64 = 100.0;
/// Gauss–Legendre nodes per axis over one hot texel's bilinear support.
pub const HOT_NODES: usize = 16;

/// Splits `env` (see [`SplitEnv`]).
pub fn split_hot(env: &EnvMap) -> Result<SplitEnv> {
    let (w, h) = (env.width(), env.height());
    let lum = |t: [f32; 3]| (t[0] as f64 + t[1] as f64 + t[2] as f64) / 3.0;
    let mut total = 0.0;
    for j in 0..h {
        let omega = env.texel_solid_angle(j);
        for i in 0..w {
            total += lum(env.texel(i, j)) * omega;
        }
    }
    let mean = total / (4.0 * std::f64::consts::PI);
    let mut texels = env.texels().to_vec();
    let mut hot = Vec::new();
    let gl = gauss_legendre(HOT_NODES);
    for j in 0..h {
        for i in 0..w {
            let t = env.texel(i, j);
            if lum(t) <= HOT_FACTOR * mean {
                continue;
            }
            texels[j * w + i] = [0.0; 3];
            // The basis function of texel (i, j): a tent over [i − ½, i + 3/2] × [j − ½, j + 3/2]
            // in texel units (centres at half-integers), i.e. ±1 texel around the centre.
            let (du, dv) = (1.0 / w as f64, 1.0 / h as f64);
            let (uc, vc) = ((i as f64 + 0.5) * du, (j as f64 + 0.5) * dv);
            for &(x, wx) in &gl {
                for &(y, wy) in &gl {
                    let (u, v) = (uc + x * du, vc + y * dv);
                    if !(0.0..=1.0).contains(&v) {
                        continue;
                    }
                    let tent = (1.0 - x.abs()) * (1.0 - y.abs());
                    let theta = std::f64::consts::PI * v;
                    // dω = sin θ dθ dφ, dθ = π dv, dφ = 2π du.
                    let domega =
                        theta.sin() * std::f64::consts::PI * dv * 2.0 * std::f64::consts::PI * du;
                    let weight = tent * wx * wy * domega;
                    hot.push((EnvMap::dir(u, v), t.map(|c| c as f64 * weight)));
                }
            }
        }
    }
    Ok(SplitEnv {
        background: EnvMap::new(w, h, texels)?,
        hot,
    })
}

/// A light as the ground-truth renderer sees it: a smooth part looked up per direction, a hot
/// part as `(direction, L dω)` quadrature nodes, and `(direction, L dω)` samples of the whole
/// for the diffuse irradiance.
pub struct TruthLight<'a> {
    /// The smooth part of the radiance.
    pub background: Box<dyn Fn(Vec3<f64>) -> Rgb + Sync + 'a>,
    /// Quadrature nodes of the hot part.
    pub hot: Vec<(Vec3<f64>, Rgb)>,
    /// Samples of the whole light for `∫ L (n·i)⁺ di`.
    pub irradiance: Vec<(Vec3<f64>, Rgb)>,
    /// What a ray that hits nothing sees.
    pub miss: Box<dyn Fn(Vec3<f64>) -> Rgb + Sync + 'a>,
}

/// SG lobes sharper than this are integrated by their own nodes in the ground truth.
pub const SHARP_NU: f64 = 200.0;

impl<'a> TruthLight<'a> {
    /// The true environment map ([`split_hot`]).
    pub fn of_envmap(env: &'a EnvMap) -> Result<Self> {
        let split = split_hot(env)?;
        let mut irradiance = irradiance_samples(&split.background, 64);
        irradiance.extend_from_slice(&split.hot);
        let hot = split.hot.clone();
        let background = split.background;
        Ok(Self {
            background: Box::new(move |d| background.lookup(d).map(|x| x as f64)),
            hot,
            irradiance,
            miss: Box::new(move |d| env.lookup(d).map(|x| x as f64)),
        })
    }

    /// An SG mixture as the light (to measure the ASG method apart from the fit of the
    /// environment): lobes with `ν < SHARP_NU` evaluated directly, sharper ones by a polar
    /// Gauss–Legendre × trapezoid grid around their axis out to `7/√ν` (where `e^{−νθ²} < e^{−49}`).
    pub fn of_sgs(sgs: &'a [RgbSg]) -> Result<Self> {
        let (broad, sharp): (Vec<RgbSg>, Vec<RgbSg>) = sgs.iter().partition(|s| s.nu < SHARP_NU);
        let gl = gauss_legendre(24);
        let mut hot = Vec::new();
        for s in &sharp {
            let frame = crate::math::Frame::from_unit_axis(s.axis);
            let tmax = (7.0 / s.nu.sqrt()).min(std::f64::consts::PI);
            let nphi = 32;
            for &(x, wx) in &gl {
                let theta = 0.5 * tmax * (x + 1.0);
                let (st, ct) = theta.sin_cos();
                for k in 0..nphi {
                    let phi = 2.0 * std::f64::consts::PI * k as f64 / nphi as f64;
                    let d = frame.from_local(Vec3::new(st * phi.cos(), st * phi.sin(), ct));
                    let domega = st * 0.5 * tmax * wx * 2.0 * std::f64::consts::PI / nphi as f64;
                    hot.push((d, s.eval(d).map(|c| c * domega)));
                }
            }
        }
        let broad_map = {
            let b = broad.clone();
            EnvMap::from_fn(64, move |d| background(&b, d).map(|x| x as f32))?
        };
        let mut irradiance = irradiance_samples(&broad_map, 64);
        irradiance.extend_from_slice(&hot);
        Ok(Self {
            background: Box::new(move |d| background(&broad, d)),
            hot,
            irradiance,
            miss: Box::new(move |d| background(sgs, d)),
        })
    }
}

/// The SG mixture's radiance in direction `dir`.
pub fn background(sgs: &[RgbSg], dir: Vec3<f64>) -> Rgb {
    sgs.iter().fold([0.0; 3], |acc, s| {
        let e = s.eval(dir);
        [acc[0] + e[0], acc[1] + e[1], acc[2] + e[2]]
    })
}

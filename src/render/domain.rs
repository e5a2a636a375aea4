//! A random sample of single-SG-light shading cases over the whole domain the scene validation
//! accepts ([`super::scene::Material::validate`]), for the per-light methods against
//! `reference` (the grid of [`super::grid`] stays inside the comfortable part of it).
//!
//! Each case draws, from a seeded SplitMix64 stream:
//! - the model uniformly among GGX, Beckmann, Ashikhmin–Shirley;
//! - a roughness `α` log-uniform in `[1e-3, 1]` (GGX: its limit 1; Beckmann: `[1e-3, 3]`) and an
//!   anisotropy ratio log-uniform in `[1, 30]` on a random axis (the other roughness `α·ratio`,
//!   capped at the limit); Ashikhmin–Shirley exponents log-uniform in `[0.1, 1e5]`, the other
//!   exponent the first times or over a ratio log-uniform in `[1, 100]`;
//! - the view `θ_o` uniform in `[0, 89]°`, azimuth uniform;
//! - the light sharpness `s = 2ν` log-uniform in `[1, 1e4]`;
//! - the light axis: the mirror direction turned by up to 3 lobe widths
//!   `w = min(√(1/s + α²), 0.5)` in a random direction; in half the cases (`near == false`) its
//!   elevation is then replaced by one uniform from `min(2/√s, 15°)` below the horizon to 20°
//!   above it (lights at and below the horizon); an axis more than `min(2/√s, 15°)` below the
//!   horizon (a light whose share above it is below `e^{−4}` of its peak) is drawn again;
//! - Smith shadowing on or off, Fresnel none or `F0` uniform in `[0, 1]`, diffuse albedo `0` or
//!   uniform in `[0, 1]`.
//!
//! ```
//! use asg::render::domain::sample;
//!
//! let cases = sample(8, 1);
//! assert_eq!(cases.len(), 8);
//! assert!(cases.iter().all(|c| c.material.validate().is_ok() && c.o.z > 0.0));
//! ```

use crate::math::Vec3;

use super::scene::{Material, Ndf};

/// One case of the sample.
#[derive(Clone, Debug, PartialEq)]
pub struct DomainCase {
    /// The material (one channel is used: all three are equal).
    pub material: Material,
    /// The view, local.
    pub o: Vec3<f64>,
    /// The light axis, local.
    pub p: Vec3<f64>,
    /// The light's `ν` (contract `exp(2ν(v·p − 1))`).
    pub nu: f64,
    /// Whether the axis was drawn near the lobe (else at or below the horizon).
    pub near: bool,
}

impl DomainCase {
    /// The radiance of the case from a light's terms `(a, b, diffuse)`.
    pub fn radiance(&self, a: f64, b: f64, diffuse: f64) -> f64 {
        let m = &self.material;
        let spec = match m.fresnel {
            Some(f) => f[0] * a + (1.0 - f[0]) * b,
            None => a,
        };
        m.specular[0] * spec + m.diffuse[0] / std::f64::consts::PI * diffuse
    }
}

/// SplitMix64: a small seeded stream of uniform numbers.
struct Stream(u64);

impl Stream {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
    fn log_range(&mut self, lo: f64, hi: f64) -> f64 {
        (lo.ln() + (hi.ln() - lo.ln()) * self.next()).exp()
    }
    fn coin(&mut self) -> bool {
        self.next() < 0.5
    }
}

/// `n` cases of the module docs' distribution from the stream `seed`.
pub fn sample(n: usize, seed: u64) -> Vec<DomainCase> {
    let mut r = Stream(seed.wrapping_mul(0x2545_f491_4f6c_dd1d) ^ 0x5851_f42d);
    (0..n).map(|_| draw(&mut r)).collect()
}

fn draw(r: &mut Stream) -> DomainCase {
    let model = (r.next() * 3.0) as usize;
    let swap = r.coin();
    let (ndf, alpha) = match model {
        0 | 1 => {
            let hi = if model == 0 { 1.0 } else { 3.0 };
            let a = r.log_range(1e-3, hi);
            let b = (a * r.log_range(1.0, 30.0)).min(hi);
            let (ax, ay) = if swap { (b, a) } else { (a, b) };
            let ndf = if model == 0 {
                Ndf::Ggx { ax, ay }
            } else {
                Ndf::Beckmann { ax, ay }
            };
            (ndf, a.max(b))
        }
        _ => {
            let a = r.log_range(0.1, 1e5);
            let b = a / r.log_range(1.0, 100.0);
            let (nu, nv) = if swap { (b, a) } else { (a, b) };
            (Ndf::AshikhminShirley { nu, nv }, (2.0 / (b + 2.0)).sqrt())
        }
    };
    let shadowing = r.coin();
    let fresnel = if r.coin() { None } else { Some([r.next(); 3]) };
    let kd = if r.coin() { 0.0 } else { r.next() };
    let material = Material {
        diffuse: [kd; 3],
        specular: [1.0; 3],
        ndf,
        fresnel,
        shadowing,
    };
    let th = r.range(0.0, 89.0).to_radians();
    let az = r.range(0.0, std::f64::consts::TAU);
    let o = Vec3::new(th.sin() * az.cos(), th.sin() * az.sin(), th.cos());
    let s = r.log_range(1.0, 1e4);
    let near = r.coin();
    let below = (2.0 / s.sqrt()).min(15f64.to_radians());
    let p = loop {
        let p = axis(r, o, s, alpha, near, below);
        if p.z >= -below.sin() {
            break p;
        }
    };
    DomainCase {
        material,
        o,
        p,
        nu: 0.5 * s,
        near,
    }
}

/// A light axis of the module docs' distribution.
fn axis(r: &mut Stream, o: Vec3<f64>, s: f64, alpha: f64, near: bool, below: f64) -> Vec3<f64> {
    let mirror = Vec3::new(-o.x, -o.y, o.z);
    let w = (1.0 / s + alpha * alpha).sqrt().min(0.5);
    let d = r.range(0.0, 3.0) * w;
    let psi = r.range(0.0, std::f64::consts::TAU);
    let u = if mirror.z.abs() < 0.9 {
        Vec3::new(0.0, 0.0, 1.0).cross(mirror).normalize()
    } else {
        Vec3::new(1.0, 0.0, 0.0).cross(mirror).normalize()
    };
    let v = mirror.cross(u);
    let side = u * psi.cos() + v * psi.sin();
    let turned = (mirror * d.cos() + side * d.sin()).normalize();
    if near {
        turned
    } else {
        let e = r.range(-below, 20f64.to_radians());
        let az = turned.y.atan2(turned.x);
        Vec3::new(e.cos() * az.cos(), e.cos() * az.sin(), e.sin())
    }
}

//! Camera rays and ray–object intersection for the shading application (CPU, f64). The GPU
//! kernel `glsl/shade.comp` has the twins `camera_ray` and `intersect`.

use super::scene::{Camera, Scene};
use crate::math::{Frame, Vec3};

/// A pinhole camera basis: eye, forward, right and up scaled to the image plane at distance 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraBasis {
    /// Eye position.
    pub eye: Vec3<f64>,
    /// Unit view direction.
    pub forward: Vec3<f64>,
    /// Right vector, length `tan(fov/2) · aspect`.
    pub right: Vec3<f64>,
    /// Up vector, length `tan(fov/2)`.
    pub up: Vec3<f64>,
    /// Image size.
    pub size: (u32, u32),
}

impl CameraBasis {
    /// The basis of a (validated) camera.
    pub fn new(c: &Camera) -> Self {
        let eye = Vec3::from_array(c.eye);
        let forward = (Vec3::from_array(c.target) - eye).normalize();
        let right = forward.cross(Vec3::from_array(c.up)).normalize();
        let up = right.cross(forward);
        let h = (0.5 * c.fov_deg.to_radians()).tan();
        let aspect = c.width as f64 / c.height as f64;
        Self {
            eye,
            forward,
            right: right * (h * aspect),
            up: up * h,
            size: (c.width, c.height),
        }
    }

    /// The unit direction through the point `(x, y)` of the image in pixels (`(0, 0)` is the top
    /// left corner, `(x + 0.5, y + 0.5)` a pixel centre). GLSL twin: `camera_ray`.
    pub fn ray(&self, x: f64, y: f64) -> Vec3<f64> {
        let (w, h) = (self.size.0 as f64, self.size.1 as f64);
        let sx = 2.0 * x / w - 1.0;
        let sy = 1.0 - 2.0 * y / h;
        (self.forward + self.right * sx + self.up * sy).normalize()
    }
}

/// What a ray hit: the point, the shading frame `[t, b, n]` and the material.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Distance along the ray.
    pub t: f64,
    /// The hit point.
    pub point: Vec3<f64>,
    /// Shading frame: tangent `x` (NDF bandwidth `n_u` / `α_x`), bitangent `y`, normal `z`.
    pub frame: Frame<f64>,
    /// Material index.
    pub material: usize,
}

/// The least ray parameter `t` of a hit (`t > RAY_EPSILON`): a ray does not hit the surface it
/// starts on. GLSL twin: `ASG_RAY_EPSILON` (`glsl/trace.glsl`).
pub const RAY_EPSILON: f64 = 1e-9;

/// The nearest hit of the ray `origin + t·dir` (`t >` [`RAY_EPSILON`]) in the scene, if any.
/// GLSL twin: `intersect`.
pub fn intersect(scene: &Scene, origin: Vec3<f64>, dir: Vec3<f64>) -> Option<Hit> {
    let mut best: Option<Hit> = None;
    for o in &scene.objects {
        let hit = if let Some(s) = &o.sphere {
            let c = Vec3::from_array(s.center);
            let oc = origin - c;
            let b = oc.dot(dir);
            let disc = b * b - (oc.length_squared() - s.radius * s.radius);
            if disc < 0.0 {
                continue;
            }
            let sq = disc.sqrt();
            let t = if -b - sq > RAY_EPSILON {
                -b - sq
            } else {
                -b + sq
            };
            if t <= RAY_EPSILON {
                continue;
            }
            let p = origin + dir * t;
            let n = (p - c) * (1.0 / s.radius);
            let axis = o
                .tangent_axis
                .map_or(Vec3::new(0.0, 1.0, 0.0), Vec3::from_array);
            (t, p, tangent_frame(n, axis.cross(n)))
        } else if let Some(pl) = &o.plane {
            let n = Vec3::from_array(pl.normal).normalize();
            let denom = dir.dot(n);
            if denom.abs() < 1e-12 {
                continue;
            }
            let t = (Vec3::from_array(pl.point) - origin).dot(n) / denom;
            if t <= RAY_EPSILON {
                continue;
            }
            let tangent = pl
                .tangent
                .map_or(Vec3::new(0.0, 0.0, 0.0), Vec3::from_array);
            (t, origin + dir * t, tangent_frame(n, tangent))
        } else {
            continue;
        };
        if best.is_none_or(|b| hit.0 < b.t) {
            best = Some(Hit {
                t: hit.0,
                point: hit.1,
                frame: hit.2,
                material: o.material,
            });
        }
    }
    best
}

/// The frame `[t, b, n]` with `t` the projection of `tangent` into the plane of `n` (any
/// tangent where that projection vanishes, e.g. at a sphere's poles).
pub fn tangent_frame(n: Vec3<f64>, tangent: Vec3<f64>) -> Frame<f64> {
    let t = tangent - n * tangent.dot(n);
    if t.length() < 1e-9 {
        let f = Frame::from_unit_axis(n);
        return f;
    }
    let t = t.normalize();
    let b = n.cross(t);
    Frame::new(t, b, n).unwrap_or_else(|_| Frame::from_unit_axis(n))
}

#[cfg(test)]
mod tests {
    /// The GLSL twin's `ASG_RAY_EPSILON` is [`super::RAY_EPSILON`] (as an f32), and the
    /// intersection uses no other literal.
    #[test]
    fn glsl_ray_epsilon_is_the_rust_one() {
        let glsl = include_str!("../../glsl/trace.glsl");
        let decl = "const float ASG_RAY_EPSILON = ";
        let line = glsl.lines().find(|l| l.starts_with(decl)).unwrap();
        let value: f32 = line[decl.len()..].trim_end_matches(';').parse().unwrap();
        assert_eq!(value, super::RAY_EPSILON as f32);
        assert_eq!(glsl.matches("1e-9").count(), 1);
    }
}

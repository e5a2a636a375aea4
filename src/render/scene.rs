//! Scenes for the shading application: a camera, spheres and planes with anisotropic materials,
//! an environment light and optional directional lights, read from a small JSON format.
//!
//! ```json
//! {
//!   "camera": {"eye": [0, 0.4, 6], "target": [0, 0, 0], "up": [0, 1, 0], "fov_deg": 32,
//!              "width": 192, "height": 64},
//!   "environment": {"builtin": "sky"},          // or {"exr": "path/to/latlong.exr"}
//!   "sg_lobes": 24,                             // SG lobes fitted to the environment
//!   "lights": [{"direction": [0.3, 1, 0.2], "radiance": [2, 2, 2]}],
//!   "materials": [{"diffuse": [0.02, 0.02, 0.02], "specular": [0.9, 0.8, 0.6],
//!                  "ndf": {"model": "ashikhmin-shirley", "nu": 88.9, "nv": 900},
//!                  "fresnel": [0.9, 0.8, 0.6], "shadowing": false}],
//!   "objects": [{"sphere": {"center": [0, 0, 0], "radius": 1}, "material": 0,
//!                "tangent_axis": [0, 1, 0]}]
//! }
//! ```
//!
//! Conventions: right-handed world, the environment's +z is up (see `envmap`), directions need not
//! be unit (they are normalised; zero vectors are errors). A sphere's tangent `t` (the NDF's `x`,
//! bandwidth `n_u`) runs along `normalize(tangent_axis × n)` — around the axis, like a brushed
//! disc's grooves — and `b = n × t`. A plane's tangent is its `tangent` projected into the plane.
//! Unknown fields are errors, so a typo never silently falls back to a default.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::{Error, Result};
use crate::math::Vec3;

/// The camera: a pinhole at `eye` looking at `target`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    /// Eye position.
    pub eye: [f64; 3],
    /// Point looked at.
    pub target: [f64; 3],
    /// Up direction (need not be orthogonal to the view direction, but not parallel).
    pub up: [f64; 3],
    /// Vertical field of view in degrees, in (0, 180).
    pub fov_deg: f64,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

/// Where the environment light comes from.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, untagged)]
pub enum Environment {
    /// A built-in environment generated in code: `"sky"` (sky, sun and a few bright regions).
    Builtin {
        /// The built-in's name.
        builtin: String,
    },
    /// A lat-long (equirectangular) EXR file, width = 2 × height; relative paths are relative
    /// to the scene file.
    Exr {
        /// Path of the EXR file.
        exr: PathBuf,
    },
}

impl Default for Environment {
    fn default() -> Self {
        Environment::Builtin {
            builtin: "sky".into(),
        }
    }
}

/// A directional light, evaluated directly with the true BRDF (no ASG operator needed).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Light {
    /// Direction towards the light.
    pub direction: [f64; 3],
    /// Radiance times solid angle (irradiance on a surface facing the light), RGB.
    pub radiance: [f64; 3],
}

/// The microfacet distribution of a material.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, tag = "model", rename_all = "kebab-case")]
pub enum Ndf {
    /// Ashikhmin–Shirley with exponents `n_u` (along the tangent) and `n_v` (along the bitangent).
    AshikhminShirley {
        /// Exponent along the tangent.
        nu: f64,
        /// Exponent along the bitangent.
        nv: f64,
    },
    /// Anisotropic Beckmann with roughness `α_x`, `α_y`.
    Beckmann {
        /// Roughness along the tangent.
        ax: f64,
        /// Roughness along the bitangent.
        ay: f64,
    },
    /// Anisotropic GGX (Trowbridge–Reitz) with roughness `α_x`, `α_y`.
    Ggx {
        /// Roughness along the tangent.
        ax: f64,
        /// Roughness along the bitangent.
        ay: f64,
    },
}

impl Ndf {
    /// True when the distribution is isotropic (equal parameters): the shader then skips the
    /// anisotropic path.
    pub fn is_isotropic(&self) -> bool {
        match *self {
            Ndf::AshikhminShirley { nu, nv } => nu == nv,
            Ndf::Beckmann { ax, ay } | Ndf::Ggx { ax, ay } => ax == ay,
        }
    }
}

/// A material: Lambertian diffuse plus a microfacet specular lobe.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Diffuse albedo, RGB in [0, 1].
    #[serde(default)]
    pub diffuse: [f64; 3],
    /// Specular scale, RGB (multiplies the microfacet BRDF).
    pub specular: [f64; 3],
    /// The microfacet distribution.
    pub ndf: Ndf,
    /// Schlick Fresnel with this normal-incidence reflectance (RGB); absent = no Fresnel (1).
    #[serde(default)]
    pub fresnel: Option<[f64; 3]>,
    /// Smith shadowing-masking for the Beckmann and GGX models (Ashikhmin–Shirley has its own
    /// `1/max(n·i, n·o)` term instead and ignores this).
    #[serde(default)]
    pub shadowing: bool,
}

/// A sphere.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sphere {
    /// Centre.
    pub center: [f64; 3],
    /// Radius, > 0.
    pub radius: f64,
}

/// An infinite plane.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plane {
    /// A point on the plane.
    pub point: [f64; 3],
    /// Its normal (the side it faces).
    pub normal: [f64; 3],
    /// Tangent direction (projected into the plane); default: any.
    #[serde(default)]
    pub tangent: Option<[f64; 3]>,
}

/// An object: exactly one shape (`sphere` or `plane`) with a material.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Object {
    /// A sphere.
    #[serde(default)]
    pub sphere: Option<Sphere>,
    /// A plane.
    #[serde(default)]
    pub plane: Option<Plane>,
    /// Index into the scene's materials.
    pub material: usize,
    /// For spheres: the axis the tangents run around (default +y).
    #[serde(default)]
    pub tangent_axis: Option<[f64; 3]>,
}

/// A scene (see the module docs for the format).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// The camera.
    pub camera: Camera,
    /// The environment light.
    #[serde(default)]
    pub environment: Environment,
    /// How many SG lobes to fit to the environment (1..=64).
    #[serde(default = "default_sg_lobes")]
    pub sg_lobes: usize,
    /// Directional lights.
    #[serde(default)]
    pub lights: Vec<Light>,
    /// Materials.
    pub materials: Vec<Material>,
    /// Objects.
    pub objects: Vec<Object>,
}

fn default_sg_lobes() -> usize {
    24
}

/// The most SG lobes a scene may ask for (the shading kernel's light loop is specialised on it).
pub const MAX_SG_LOBES: usize = 256;
/// The most directional lights.
pub const MAX_LIGHTS: usize = 16;
/// The largest image side in pixels (a larger image is refused, not allocated).
pub const MAX_IMAGE_SIDE: u32 = 8192;
/// The largest light radiance and specular scale, and the largest coordinate: beyond these a
/// finite scene could shade to infinity (radiance times the sharpest NDF's peak overflows).
pub const MAX_MAGNITUDE: f64 = 1e6;
/// The largest Ashikhmin–Shirley exponent and `1/α` of Beckmann or GGX (sharper lobes are
/// narrower than any pixel can resolve, and their peaks approach overflow).
pub const MAX_SHARPNESS: f64 = 1e6;

/// Checks that every value is finite and at most [`MAX_MAGNITUDE`] in size.
fn bounded(what: &'static str, v: &[f64]) -> Result<()> {
    finite(what, v)?;
    match v.iter().find(|x| x.abs() > MAX_MAGNITUDE) {
        Some(x) => Err(Error::invalid(
            what,
            format!("{x} is beyond the supported magnitude {MAX_MAGNITUDE:e}"),
        )),
        None => Ok(()),
    }
}

fn unit(what: &'static str, v: [f64; 3]) -> Result<Vec3<f64>> {
    let v = Vec3::from_array(v);
    let l = v.length();
    if !(l.is_finite() && l > 1e-12) {
        return Err(Error::invalid(
            what,
            format!("{v:?} is not a usable direction"),
        ));
    }
    Ok(v * (1.0 / l))
}

fn finite(what: &'static str, v: &[f64]) -> Result<()> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(Error::invalid(
            what,
            format!("{v:?} has a non-finite value"),
        ))
    }
}

impl Scene {
    /// Parses and validates a scene from JSON text.
    pub fn from_json(text: &str) -> Result<Self> {
        let scene: Scene = serde_json::from_str(text)
            .map_err(|e| Error::invalid("scene", format!("not a valid scene file: {e}")))?;
        scene.validate()?;
        Ok(scene)
    }

    /// The three-sphere scene of `scripts/real-maps.sh` at `width × height` under the lat-long
    /// map `exr` fitted by `lobes` SG lobes: an Ashikhmin–Shirley sphere (88.9, 900), a tilted
    /// GGX (0.1, 0.4) and a Beckmann (0.3, 0.05) with diffuse, the first two with a copper-ish
    /// Schlick Fresnel.
    ///
    /// ```
    /// let exr = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/hdri/studio.exr");
    /// let scene = asg::render::scene::Scene::real_map_spheres(exr.as_ref(), 72, 24, 24)?;
    /// assert_eq!(scene.materials.len(), 3);
    /// # Ok::<(), asg::Error>(())
    /// ```
    pub fn real_map_spheres(exr: &Path, width: u32, height: u32, lobes: usize) -> Result<Self> {
        let exr = serde_json::to_string(&exr.to_string_lossy())
            .map_err(|e| Error::invalid("scene", format!("map path: {e}")))?;
        let f = "[0.95, 0.64, 0.54]";
        Self::from_json(&format!(
            r#"{{
  "camera": {{"eye": [0, -7.5, 1.2], "target": [0, 0, 0], "up": [0, 0, 1], "fov_deg": 18.92,
             "width": {width}, "height": {height}}},
  "environment": {{"exr": {exr}}},
  "sg_lobes": {lobes},
  "materials": [
    {{"diffuse": [0.02, 0.02, 0.02], "specular": [1, 1, 1], "fresnel": {f}, "shadowing": false,
      "ndf": {{"model": "ashikhmin-shirley", "nu": 88.9, "nv": 900}}}},
    {{"diffuse": [0.02, 0.02, 0.02], "specular": [1, 1, 1], "fresnel": {f}, "shadowing": true,
      "ndf": {{"model": "ggx", "ax": 0.1, "ay": 0.4}}}},
    {{"diffuse": [0.2, 0.2, 0.2], "specular": [1, 1, 1], "fresnel": [0.04, 0.04, 0.04],
      "shadowing": true, "ndf": {{"model": "beckmann", "ax": 0.3, "ay": 0.05}}}}
  ],
  "objects": [
    {{"sphere": {{"center": [-2.2, 0, 0], "radius": 1}}, "material": 0, "tangent_axis": [0, 0, 1]}},
    {{"sphere": {{"center": [0, 0, 0], "radius": 1}}, "material": 1, "tangent_axis": [0.5, 0, 1]}},
    {{"sphere": {{"center": [2.2, 0, 0], "radius": 1}}, "material": 2, "tangent_axis": [0, 0, 1]}}
  ]
}}"#
        ))
    }

    /// Reads a scene file; relative EXR paths are resolved against the file's folder.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::invalid("scene", format!("cannot read {}: {e}", path.display())))?;
        let mut scene = Self::from_json(&text)?;
        if let Environment::Exr { exr } = &mut scene.environment {
            if exr.is_relative() {
                if let Some(dir) = path.parent() {
                    *exr = dir.join(&*exr);
                }
            }
        }
        Ok(scene)
    }

    /// Checks every value: finite numbers, usable directions, positive sizes, valid indices,
    /// parameters in range.
    pub fn validate(&self) -> Result<()> {
        let c = &self.camera;
        bounded("camera", &[c.eye, c.target, c.up].concat())?;
        let view = unit(
            "camera view direction (target - eye)",
            sub(c.target, c.eye).to_array(),
        )?;
        let up = unit("camera.up", c.up)?;
        if view.cross(up).length() < 1e-6 {
            return Err(Error::invalid(
                "camera.up",
                "parallel to the view direction",
            ));
        }
        if !(c.fov_deg > 0.0 && c.fov_deg < 180.0) {
            return Err(Error::invalid(
                "camera.fov_deg",
                format!("{} not in (0, 180)", c.fov_deg),
            ));
        }
        let side = 1..=MAX_IMAGE_SIDE;
        if !(side.contains(&c.width) && side.contains(&c.height)) {
            return Err(Error::invalid(
                "camera",
                format!(
                    "image size {}x{}: each side must be in 1..={MAX_IMAGE_SIDE}",
                    c.width, c.height
                ),
            ));
        }
        if self.sg_lobes == 0 || self.sg_lobes > MAX_SG_LOBES {
            return Err(Error::invalid(
                "sg_lobes",
                format!("{} not in 1..={MAX_SG_LOBES}", self.sg_lobes),
            ));
        }
        if let Environment::Builtin { builtin } = &self.environment {
            if builtin != "sky" {
                return Err(Error::invalid(
                    "environment",
                    format!("unknown built-in {builtin:?} (known: \"sky\")"),
                ));
            }
        }
        if self.lights.len() > MAX_LIGHTS {
            return Err(Error::invalid("lights", format!("at most {MAX_LIGHTS}")));
        }
        for l in &self.lights {
            unit("light.direction", l.direction)?;
            bounded("light.radiance", &l.radiance)?;
            if l.radiance.iter().any(|&x| x < 0.0) {
                return Err(Error::invalid("light.radiance", "negative"));
            }
        }
        if self.materials.is_empty() || self.objects.is_empty() {
            return Err(Error::invalid(
                "scene",
                "needs at least one material and one object",
            ));
        }
        for m in &self.materials {
            m.validate()?;
        }
        for o in &self.objects {
            if o.material >= self.materials.len() {
                return Err(Error::invalid(
                    "object.material",
                    format!(
                        "index {} but {} materials",
                        o.material,
                        self.materials.len()
                    ),
                ));
            }
            match (&o.sphere, &o.plane) {
                (Some(Sphere { center, radius }), None) => {
                    bounded("sphere.center", center)?;
                    bounded("sphere.radius", &[*radius])?;
                    if !(radius.is_finite() && *radius > 0.0) {
                        return Err(Error::invalid(
                            "sphere.radius",
                            format!("{radius} must be > 0"),
                        ));
                    }
                    if let Some(a) = o.tangent_axis {
                        unit("object.tangent_axis", a)?;
                    }
                }
                (
                    None,
                    Some(Plane {
                        point,
                        normal,
                        tangent,
                    }),
                ) => {
                    bounded("plane.point", point)?;
                    let n = unit("plane.normal", *normal)?;
                    if let Some(t) = tangent {
                        let t = unit("plane.tangent", *t)?;
                        if (t - n * t.dot(n)).length() < 1e-6 {
                            return Err(Error::invalid("plane.tangent", "parallel to the normal"));
                        }
                    }
                }
                _ => {
                    return Err(Error::invalid(
                        "object",
                        "needs exactly one of \"sphere\" or \"plane\"",
                    ))
                }
            }
        }
        Ok(())
    }

    /// The built-in default scene: three spheres with the supplemental's Fig. 4
    /// Ashikhmin–Shirley settings, `(n_u, n_v)` = (88.9, 900), (20000, 800), (20000, 200), under
    /// the built-in sky, at `width × height` pixels.
    pub fn default_scene(width: u32, height: u32) -> Self {
        let material = |nu, nv| Material {
            diffuse: [0.02, 0.02, 0.02],
            specular: [1.0, 1.0, 1.0],
            ndf: Ndf::AshikhminShirley { nu, nv },
            fresnel: Some([0.95, 0.64, 0.54]),
            shadowing: false,
        };
        let sphere = |x: f64, m: usize| Object {
            sphere: Some(Sphere {
                center: [x, 0.0, 0.0],
                radius: 1.0,
            }),
            plane: None,
            material: m,
            tangent_axis: Some([0.0, 0.0, 1.0]),
        };
        Scene {
            camera: Camera {
                eye: [0.0, -7.5, 1.2],
                target: [0.0, 0.0, 0.0],
                up: [0.0, 0.0, 1.0],
                fov_deg: 2.0 * (1.25f64 / 7.5).atan().to_degrees(),
                width,
                height,
            },
            environment: Environment::default(),
            sg_lobes: default_sg_lobes(),
            lights: Vec::new(),
            materials: vec![
                material(88.9, 900.0),
                material(20000.0, 800.0),
                material(20000.0, 200.0),
            ],
            objects: vec![sphere(-2.2, 0), sphere(0.0, 1), sphere(2.2, 2)],
        }
    }
}

impl Material {
    /// Checks the material's parameters.
    pub fn validate(&self) -> Result<()> {
        bounded("material.diffuse", &self.diffuse)?;
        bounded("material.specular", &self.specular)?;
        if self.diffuse.iter().chain(&self.specular).any(|&x| x < 0.0) {
            return Err(Error::invalid("material", "negative diffuse or specular"));
        }
        if let Some(f) = self.fresnel {
            if f.iter().any(|&x| !(0.0..=1.0).contains(&x)) {
                return Err(Error::invalid(
                    "material.fresnel",
                    format!("{f:?} not in [0, 1]"),
                ));
            }
        }
        // In (0, max]: an exponent up to the sharpness limit, a roughness from its inverse.
        let within = |what, x: f64, max: f64| {
            if x.is_finite() && x > 0.0 && x <= max {
                Ok(())
            } else {
                Err(Error::invalid(
                    what,
                    format!("{x} must be finite, > 0 and <= {max:e}"),
                ))
            }
        };
        match self.ndf {
            Ndf::AshikhminShirley { nu, nv } => {
                within("ndf.nu", nu, MAX_SHARPNESS)?;
                within("ndf.nv", nv, MAX_SHARPNESS)
            }
            Ndf::Beckmann { ax, ay } | Ndf::Ggx { ax, ay } => {
                // GGX's ASG fit holds for α <= 1 only (math::ndf::ggx; found by the scene fuzzer:
                // α = 1.2 validated, then failed to prepare).
                let hi = match self.ndf {
                    Ndf::Ggx { .. } => 1.0,
                    _ => MAX_MAGNITUDE,
                };
                let lo = 1.0 / MAX_SHARPNESS;
                for (what, a) in [("ndf.ax", ax), ("ndf.ay", ay)] {
                    within(what, a, hi)?;
                    if a < lo {
                        return Err(Error::invalid(what, format!("{a} is below {lo:e}")));
                    }
                }
                Ok(())
            }
        }
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> Vec3<f64> {
    Vec3::from_array(a) - Vec3::from_array(b)
}

//! The `shade` request: the radiance leaving one surface point towards `o`
//! ([`crate::render::point::shade_point`]), with the scene format's material, an RGB SG light and
//! directional lights. Always f64 (the shading path's precision), validated as it deserializes.

use serde::de::Error as _;
use serde::{Deserialize, Deserializer};

use crate::math::{Frame, Vec3};
use crate::render::material::Prepared;
use crate::render::method::ShadingMethod;
use crate::render::point::shade_point;
use crate::render::scene::{Light, Material};
use crate::render::sgfit::RgbSg;
use crate::render::shade::Rgb;

use super::fields::{method, unit_vec, why, Method};

impl Method for ShadingMethod {
    const OF: &'static str = "shade";
    fn all() -> &'static [Self] {
        &ShadingMethod::ALL
    }
    fn name(self) -> &'static str {
        ShadingMethod::name(self)
    }
    fn default_method() -> Self {
        ShadingMethod::ACCURATE
    }
}

/// A validated `shade` request.
#[derive(Clone, Debug)]
pub struct Shade {
    /// How.
    pub method: ShadingMethod,
    /// The material, prepared (its NDF lobes fitted).
    pub material: Prepared,
    /// The shading frame `[t, b, n]`.
    pub frame: Frame<f64>,
    /// The unit view direction (away from the surface).
    pub o: Vec3<f64>,
    /// The SG light (contract convention `c·exp(2ν(v·p − 1))`).
    pub sgs: Vec<RgbSg>,
    /// Directional lights (unit directions).
    pub lights: Vec<Light>,
}

impl Shade {
    /// The radiance leaving towards `o`, RGB.
    pub fn compute(&self) -> crate::Result<Rgb> {
        shade_point(
            self.method,
            &self.frame,
            self.o,
            &self.material,
            &self.sgs,
            &self.lights,
        )
    }

    /// The point as the GPU operator takes it
    /// ([`crate::render::point_gpu::ShadePoints`]).
    #[cfg(feature = "gpu")]
    pub fn query(&self) -> crate::render::point_gpu::ShadeQuery<'_> {
        crate::render::point_gpu::ShadeQuery {
            frame: self.frame,
            o: self.o,
            material: &self.material,
            sgs: &self.sgs,
            lights: &self.lights,
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ShadeFields {
    #[serde(default = "ShadingMethod::default_method", deserialize_with = "method")]
    method: ShadingMethod,
    material: Material,
    #[serde(deserialize_with = "unit_vec")]
    t: Vec3<f64>,
    #[serde(deserialize_with = "unit_vec")]
    b: Vec3<f64>,
    #[serde(deserialize_with = "unit_vec")]
    n: Vec3<f64>,
    #[serde(deserialize_with = "unit_vec")]
    o: Vec3<f64>,
    sgs: Vec<RgbSgFields>,
    #[serde(default)]
    lights: Vec<LightFields>,
}

/// An RGB SG `{"p":[..],"nu":N,"c":[r,g,b]}`.
#[derive(Deserialize)]
#[serde(
    deny_unknown_fields,
    expecting = r#"an RGB SG {"p":[..],"nu":N,"c":[r,g,b]}"#
)]
struct RgbSgFields {
    #[serde(deserialize_with = "unit_vec")]
    p: Vec3<f64>,
    nu: f64,
    c: [f64; 3],
}

/// A directional light `{"direction":[..],"radiance":[r,g,b]}`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LightFields {
    #[serde(deserialize_with = "unit_vec")]
    direction: Vec3<f64>,
    radiance: [f64; 3],
}

impl<'de> Deserialize<'de> for Box<Shade> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let f = ShadeFields::deserialize(d)?;
        f.material
            .validate()
            .map_err(|e| D::Error::custom(format!("field \"material\": {e}")))?;
        let material = Prepared::new(&f.material)
            .map_err(|e| D::Error::custom(format!("field \"material\": {e}")))?;
        let frame = Frame::new(f.t, f.b, f.n).map_err(|e| {
            D::Error::custom(format!(
                "fields \"t\", \"b\", \"n\" (the shading frame): {}",
                why(e)
            ))
        })?;
        let sgs = f
            .sgs
            .iter()
            .enumerate()
            .map(|(i, s)| {
                if !(s.nu.is_finite() && s.nu >= 0.0) {
                    return Err(D::Error::custom(format!(
                        "field \"sgs[{i}].nu\": {} (a bandwidth must be finite and >= 0)",
                        s.nu
                    )));
                }
                RgbSg::new(s.p, s.nu, s.c)
                    .map_err(|e| D::Error::custom(format!("field \"sgs[{i}]\": {}", why(e))))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let lights = f
            .lights
            .iter()
            .enumerate()
            .map(|(i, l)| {
                if l.radiance.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
                    return Err(D::Error::custom(format!(
                        "field \"lights[{i}].radiance\": {:?} (finite and >= 0)",
                        l.radiance
                    )));
                }
                Ok(Light {
                    direction: l.direction.to_array(),
                    radiance: l.radiance,
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Box::new(Shade {
            method: f.method,
            material,
            frame,
            o: f.o,
            sgs,
            lights,
        }))
    }
}

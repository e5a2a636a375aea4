//! Shading points on the device: [`ShadePoints`], an [`Op`] on the generic path of
//! [`crate::gpu::op`] (blocking, timed, bindings, record), the f32 twin of
//! [`super::point::shade_point`] for the methods the render path's GLSL has ([`ShadeMethod`]:
//! `cubature`, the default, and `paper`). `asg eval --backend gpu` answers `shade` with it.
//!
//! The kernel, `glsl/shade_points.comp`, calls `asg_shade_asg` of `glsl/shading.glsl` — the
//! function every pixel of the render path is shaded by (the ray-traced kernel and the G-buffer
//! pass) — so a point shaded here is the render path's pixel by construction (up to the order of
//! the f32 sums). Against the CPU: `paper` is [`super::shade::shade_asg`] in both;
//! `cubature`'s specular is [`super::cubature::specular`] in both, its diffuse the render path's
//! [`super::method::diffuse_sg_fitted`] (the CPU `shade_point` integrates the diffuse term in 1-D
//! instead, [`super::point::diffuse_integral`]: within 2.3 % of a lobe's head-on diffuse value).
//!
//! # Variable-length light lists
//!
//! A point carries any number of SG lights and directional lights. Every part of the shading is
//! a sum over the lights, so a point is split into *terms*, each the point with at most one SG
//! light and at most one directional light (`max(SGs, lights, 1)` terms per point): the kernel is
//! element-wise over terms (fixed 288-byte elements, chunked like every operator), and the
//! blocking forms sum each point's terms on the host (in f64, rounded to f32). The `paper`
//! method's warp is redone per term (it depends on the point only); the `cubature`'s work is per
//! light anyway.
//!
//! Bindings (std430): 0 = [`GpuShadeTerm`] terms, 1 = `[f32; 4]` RGB (alpha 0) per term.
//! Specialization constant 1 = the method (`ASG_METHOD_*` of `glsl/shading_layout.glsl`, as the
//! render path's constant 12).

use bytemuck::{Pod, Zeroable};

use crate::error::{Error, Result};
use crate::gpu::op::{check_elementwise, Op, Sources};
use crate::gpu::ops::at_element;
use crate::gpu::{shaders, KernelSpec};
use crate::math::{Frame, Vec3};

use super::gpu::{
    pack_light, pack_materials, pack_sgs, GpuLight, GpuMaterial, GpuRgbSg, LOBE_COUNT_MAX,
};
use super::method::ShadeMethod;
use super::point::{check_sg_light, check_view, PointMethod};
use super::scene::Light;
use super::sgfit::RgbSg;
use super::shade::Prepared;

/// One term of a point (std430 `AsgShadeTerm` of `glsl/shade_points.comp`, 288 bytes): the
/// point with at most one SG light and one directional light.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuShadeTerm {
    /// The shading frame `[t, b, n]` (xyz each): tangent, bitangent, normal.
    pub frame: [[f32; 4]; 3],
    /// Unit view direction `o` (xyz).
    pub o: [f32; 4],
    /// `(SG lights, directional lights, 0, 0)` of this term, each 0 or 1.
    pub counts: [u32; 4],
    /// The material, as the render path packs it.
    pub material: GpuMaterial,
    /// The SG light (read where `counts[0] = 1`).
    pub sg: GpuRgbSg,
    /// The directional light (read where `counts[1] = 1`).
    pub light: GpuLight,
}

/// One point to shade: what [`super::point::shade_point`] takes.
#[derive(Clone, Copy, Debug)]
pub struct ShadeQuery<'a> {
    /// The shading frame `[t, b, n]`.
    pub frame: Frame<f64>,
    /// The view direction (away from the surface; normalised as `shade_point` does).
    pub o: Vec3<f64>,
    /// The material, prepared (at most [`LOBE_COUNT_MAX`] on-axis lobes).
    pub material: &'a Prepared,
    /// The SG lights (contract convention `c·exp(2ν(v·p − 1))`).
    pub sgs: &'a [RgbSg],
    /// The directional lights.
    pub lights: &'a [Light],
}

/// `rgb[i]` = the radiance leaving `points[i]` towards its `o` by `method` (module docs): binding
/// 0 = [`GpuShadeTerm`] terms, 1 = RGB per term; constant 1 = method. Input `points`; output
/// RGB per point (f32). Errors: [`ShadePoints::check`]'s per point (element named), and
/// [`Error::OutOfDomain`] where the device gave no finite value.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ShadePoints {
    /// The shading method.
    pub method: ShadeMethod,
}

impl ShadePoints {
    /// The operator for a [`PointMethod`]: `cubature` and `paper`; the others are refused with
    /// [`Error::InvalidInput`] naming the methods the GPU has (`reference`: "CPU only").
    pub fn of(method: PointMethod) -> Result<Self> {
        let has = "the GPU shades by cubature or paper, the render path's methods";
        match method {
            PointMethod::Cubature => Ok(Self {
                method: ShadeMethod::Cubature,
            }),
            PointMethod::Paper => Ok(Self {
                method: ShadeMethod::Paper,
            }),
            PointMethod::Reference => Err(Error::invalid(
                "method",
                format!("reference is CPU only (f64 quadrature); {has}"),
            )),
            m => Err(Error::invalid(
                "method",
                format!("{} has no GPU kernel; {has}", m.name()),
            )),
        }
    }

    /// Checks one point as the CPU twin does: `o` finite and non-zero, the material's lobes
    /// on-axis and at most [`LOBE_COUNT_MAX`] (what the packed material holds), and for
    /// `cubature` with `o` above the surface every SG light as [`check_sg_light`] (unit axis,
    /// finite `ν > 0`).
    pub fn check(&self, q: &ShadeQuery<'_>) -> Result<()> {
        check_view(q.o)?;
        if q.material.frames.is_some() || q.material.lobes.len() > LOBE_COUNT_MAX {
            return Err(Error::invalid(
                "material",
                format!(
                    "{} NDF lobes{}: the GPU material holds at most {LOBE_COUNT_MAX} on-axis lobes",
                    q.material.lobes.len(),
                    if q.material.frames.is_some() {
                        " (off-axis)"
                    } else {
                        ""
                    }
                ),
            ));
        }
        // As shade_point: the lights are checked where they are integrated, above the horizon.
        if self.method == ShadeMethod::Cubature && q.frame.to_local(q.o.normalize()).z > 0.0 {
            for sg in q.sgs {
                check_sg_light(q.frame.to_local(sg.axis), sg.nu)?;
            }
        }
        Ok(())
    }

    fn method_name(&self) -> &'static str {
        match self.method {
            ShadeMethod::Paper => "shade/paper",
            ShadeMethod::Cubature => "shade/cubature",
        }
    }
}

/// The number of terms of a point.
fn terms_of(q: &ShadeQuery<'_>) -> usize {
    q.sgs.len().max(q.lights.len()).max(1)
}

/// The terms of one point, packed.
fn pack_terms(q: &ShadeQuery<'_>, out: &mut Vec<GpuShadeTerm>) {
    let f = &q.frame;
    let v4 = |v: Vec3<f64>| [v.x as f32, v.y as f32, v.z as f32, 0.0];
    let material = pack_materials(std::slice::from_ref(q.material))[0];
    let o = q.o.normalize();
    for j in 0..terms_of(q) {
        let sg = q.sgs.get(j);
        let light = q.lights.get(j);
        out.push(GpuShadeTerm {
            frame: [v4(f.x()), v4(f.y()), v4(f.z())],
            o: v4(o),
            counts: [u32::from(sg.is_some()), u32::from(light.is_some()), 0, 0],
            material,
            sg: sg.map_or_else(GpuRgbSg::zeroed, |s| pack_sgs(std::slice::from_ref(s))[0]),
            light: light.map_or_else(GpuLight::zeroed, pack_light),
        });
    }
}

impl Op for ShadePoints {
    type Input<'a> = &'a [ShadeQuery<'a>];
    type Output = [f32; 3];
    type Raw = [f32; 4];
    const KERNEL: KernelSpec = KernelSpec::new(
        "shade_points",
        shaders::SHADE_POINTS,
        &[core::mem::size_of::<GpuShadeTerm>() as u32, 16],
    );
    fn constants(&self) -> Vec<u32> {
        vec![match self.method {
            ShadeMethod::Paper => 0,
            ShadeMethod::Cubature => 1,
        }]
    }
    fn sources<'a>(&self, points: Self::Input<'a>) -> Sources<'a> {
        let mut terms = Vec::with_capacity(points.iter().map(terms_of).sum());
        for (i, q) in points.iter().enumerate() {
            self.check(q).map_err(|e| at_element(i, e))?;
            pack_terms(q, &mut terms);
        }
        check_elementwise(Self::KERNEL.name, &["terms"], &[terms.len()])?;
        Ok(vec![Box::new(terms)])
    }
    fn outputs(&self, points: Self::Input<'_>, raw: Vec<[f32; 4]>) -> Result<Vec<[f32; 3]>> {
        let total: usize = points.iter().map(terms_of).sum();
        if raw.len() != total {
            return Err(Error::Batch(format!(
                "shade_points: the device returned {} terms for {total} ({} points)",
                raw.len(),
                points.len()
            )));
        }
        let mut terms = raw.iter();
        let mut out = Vec::with_capacity(points.len());
        for (i, q) in points.iter().enumerate() {
            let mut sum = [0.0f64; 3];
            for t in terms.by_ref().take(terms_of(q)) {
                for (s, &v) in sum.iter_mut().zip(t) {
                    *s += f64::from(v);
                }
            }
            let rgb = sum.map(|v| v as f32);
            if rgb.iter().any(|v| !v.is_finite()) {
                return Err(Error::OutOfDomain {
                    method: self.method_name(),
                    why: format!("point {i}: the device found no finite value ({rgb:?})"),
                });
            }
            out.push(rgb);
        }
        Ok(out)
    }
}

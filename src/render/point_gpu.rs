//! Shading points on the device: [`ShadePoints`], an [`Op`] on the generic path of
//! [`crate::gpu::op`] (blocking, timed, bindings, record), the f32 twin of
//! [`super::point::shade_point`] for the methods with a GPU kernel ([`ShadingMethod::on_gpu`]).
//! `asg eval --backend gpu` answers `shade` with it.
//!
//! The kernel, `glsl/shade_points.comp`, calls `asg_shade_asg` of `glsl/shading.glsl` — the
//! function every pixel of the render path is shaded by (the ray-traced kernel and the G-buffer
//! pass) — so a point shaded here is the render path's pixel by construction (up to the order of
//! the f32 sums), and the CPU twin of each method is the one [`super::point::shade_point`] runs
//! ([`super::method::Shading::shade`]).
//!
//! # Variable-length light lists
//!
//! A point carries any number of SG lights and directional lights. Every part of the shading is
//! a sum over the lights, so a point is split into *terms*, each the point with at most one SG
//! light and at most one directional light (`max(SGs, lights, 1)` terms per point): the kernel is
//! element-wise over terms (fixed 288-byte elements, chunked like every operator), and the
//! blocking forms sum each point's terms on the host (in f64, rounded to f32). The `paper`
//! method's warp is redone per term (it depends on the point only); a per-light method's work is
//! per light anyway.
//!
//! Bindings (std430): 0 = [`GpuShadeTerm`] terms, 1 = `[f32; 4]` RGB (alpha 0) per term.
//! Specialization constant 1 = the method ([`ShadingMethod::gpu_value`], `ASG_METHOD_*` of
//! `glsl/shading_layout.glsl`, as the render path's `ASG_METHOD`).

use bytemuck::{Pod, Zeroable};

use crate::error::{Error, Result};
use crate::gpu::op::{check_elementwise, Op, Sources};
use crate::gpu::ops::at_element;
use crate::gpu::{shaders, KernelSpec};
use crate::math::{Frame, Vec3};

use super::integrand::{check_sg_light, check_view};
use super::material::Prepared;
use super::method::ShadingMethod;
use super::raytrace::{
    check_gpu_method, pack_light, pack_materials, pack_sgs, GpuDirectionalLight, GpuMaterial,
    GpuRgbSg, LOBE_COUNT_MAX,
};
use super::scene::Light;
use super::sgfit::RgbSg;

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
    pub light: GpuDirectionalLight,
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
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ShadePoints {
    /// The shading method (one with a GPU kernel: [`ShadePoints::of`]).
    pub method: ShadingMethod,
}

impl ShadePoints {
    /// The operator for `method`, one with a GPU kernel ([`ShadingMethod::on_gpu`]); the others
    /// are refused with [`Error::InvalidInput`] naming the methods the GPU has.
    pub fn of(method: ShadingMethod) -> Result<Self> {
        check_gpu_method(method)?;
        Ok(Self { method })
    }

    /// Checks one point as the CPU twin does: `o` finite and non-zero, the material's lobes
    /// on-axis and at most [`LOBE_COUNT_MAX`] (what the packed material holds), and for a
    /// per-light method ([`ShadingMethod::per_light`]) with `o` above the surface every SG light
    /// as [`check_sg_light`] (unit axis, finite `ν > 0`); a method without a GPU kernel is
    /// refused.
    pub fn check(&self, q: &ShadeQuery<'_>) -> Result<()> {
        check_gpu_method(self.method)?;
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
        if self.method.per_light() && q.frame.to_local(q.o.normalize()).z > 0.0 {
            for sg in q.sgs {
                check_sg_light(q.frame.to_local(sg.axis), sg.nu)?;
            }
        }
        Ok(())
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
            light: light.map_or_else(GpuDirectionalLight::zeroed, pack_light),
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
        // `sources` checks every point (check_gpu_method first) before a pipeline is built.
        vec![self.method.gpu_value().unwrap_or(u32::MAX)]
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
                    method: "shade",
                    why: format!(
                        "point {i}: the device found no finite value by {} ({rgb:?})",
                        self.method.name()
                    ),
                });
            }
            out.push(rgb);
        }
        Ok(out)
    }
}

//! What a scene needs: the analysis that decides which shading features the GPU kernel is built
//! with (as specialization constants) and which work is not dispatched at all (DESIGN `scene`).
//!
//! A feature a scene does not use is compiled out: isotropic materials skip the anisotropic warp
//! (`B = 0`, `a, b` need no frame projection), no lights → no light loop, no Fresnel → no Schlick
//! term, no shadowing → no Smith terms, no diffuse → no cosine-SG products, and the light and
//! lobe counts are compile-time loop bounds. Environment SG lobes whose energy is provably below
//! [`CULL_FRACTION`] of the total are dropped before upload.

use crate::math::special::one_minus_exp_over;
use crate::math::warp::WarpMethod;

use super::material::Prepared;
use super::method::ShadingMethod;
use super::scene::Scene;
use super::sgfit::RgbSg;

/// SG lobes with energy (the lobe's integral, summed over the channels) below this fraction of the
/// environment's total are culled: their contribution to any pixel is bounded by the same
/// fraction of the largest possible environment contribution (every BRDF factor is ≤ its value
/// for the whole environment).
pub const CULL_FRACTION: f64 = 1e-6;

/// The shading features (specialization constants of `glsl/shade.comp`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Features {
    /// Some material is anisotropic (the warp's cross term and frame projections).
    pub anisotropic: bool,
    /// The full warp (supplemental Eq. 9–11) or the one without Eq. 10 (methods that warp:
    /// [`ShadingMethod::uses_warp`]).
    pub warp: WarpMethod,
    /// The shading method ([`ShadingMethod::ENGINE`] where a caller does not choose:
    /// [`Features::with_method`]); one with a GPU kernel.
    pub method: ShadingMethod,
    /// Per-pixel culling of SG lobes (per-light methods), in millionths: a lobe whose bound is
    /// at most this fraction of the pixel's running total is skipped (0 = off;
    /// [`super::method::Shading::shade`]).
    pub pixel_cull_ppm: u32,
    /// Some material has Schlick Fresnel.
    pub fresnel: bool,
    /// Some microfacet material has Smith shadowing.
    pub shadowing: bool,
    /// Some material has a diffuse term.
    pub diffuse: bool,
    /// Some material is Ashikhmin–Shirley (its own denominator).
    pub ashikhmin_shirley: bool,
    /// Some material is a microfacet model (Beckmann or GGX).
    pub microfacet: bool,
    /// Environment SG lobes after culling (the light loop's bound).
    pub sg_count: u32,
    /// Directional lights.
    pub light_count: u32,
    /// Most NDF lobes of any material.
    pub lobe_count: u32,
}

impl Features {
    /// Everything on, with the given counts: the general kernel, against which specialised ones
    /// are checked.
    pub fn general(warp: WarpMethod, sg_count: u32, light_count: u32, lobe_count: u32) -> Self {
        Self {
            anisotropic: true,
            warp,
            method: ShadingMethod::ENGINE,
            pixel_cull_ppm: 0,
            fresnel: true,
            shadowing: true,
            diffuse: true,
            ashikhmin_shirley: true,
            microfacet: true,
            sg_count,
            light_count,
            lobe_count,
        }
    }

    /// What `scene` (with its materials prepared and its environment's SG lobes, already
    /// [`cull`]ed) needs.
    pub fn of_scene(scene: &Scene, prepared: &[Prepared], sgs: &[RgbSg], warp: WarpMethod) -> Self {
        let ms = || scene.materials.iter();
        let is_as = |m: &super::scene::Material| {
            matches!(m.ndf, super::scene::Ndf::AshikhminShirley { .. })
        };
        Self {
            anisotropic: ms().any(|m| !m.ndf.is_isotropic()),
            warp,
            method: ShadingMethod::ENGINE,
            pixel_cull_ppm: 0,
            fresnel: ms().any(|m| m.fresnel.is_some()),
            shadowing: ms().any(|m| m.shadowing && !is_as(m)),
            diffuse: ms().any(|m| m.diffuse.iter().any(|&d| d > 0.0)),
            ashikhmin_shirley: ms().any(is_as),
            microfacet: ms().any(|m| !is_as(m)),
            sg_count: sgs.len() as u32,
            light_count: scene.lights.len() as u32,
            lobe_count: prepared.iter().map(|p| p.lobes.len()).max().unwrap_or(0) as u32,
        }
    }

    /// The same features with the shading method `method`.
    pub fn with_method(self, method: ShadingMethod) -> Self {
        Self { method, ..self }
    }

    /// The per-pixel culling fraction (`pixel_cull_ppm` / 1e6).
    pub fn pixel_cull(&self) -> f64 {
        f64::from(self.pixel_cull_ppm) * 1e-6
    }

    /// The kernel's specialization constants for these features, by constant id
    /// ([`ShadeConstant::ALL`] in order: the value of constant `id` at index `id`).
    pub fn spec_constants(&self) -> Vec<u32> {
        ShadeConstant::ALL.iter().map(|c| c.value(self)).collect()
    }
}

/// The shading's specialization constants, by name: variant `X` is `layout(constant_id = id)`
/// of `ASG_X` in `ASG_SHADING_CONSTANTS` (`glsl/shading_layout.glsl`); ids 0 and 1 are a compute
/// kernel's workgroup size (`local_size_x_id = 0, local_size_y_id = 1`). The one list of them:
/// [`Features::spec_constants`] fills them in id order, and `tests/render_gpu.rs` checks the
/// GLSL's ids against [`ShadeConstant::ALL`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ShadeConstant {
    /// Workgroup size x ([`WORKGROUP`]).
    WorkgroupX,
    /// Workgroup size y.
    WorkgroupY,
    /// `ASG_ANISOTROPIC` ([`Features::anisotropic`]).
    Anisotropic,
    /// `ASG_WARP_CROSS`: the full warp ([`Features::warp`]).
    WarpCross,
    /// `ASG_FRESNEL`.
    Fresnel,
    /// `ASG_SHADOWING`.
    Shadowing,
    /// `ASG_DIFFUSE`.
    Diffuse,
    /// `ASG_HAS_AS` ([`Features::ashikhmin_shirley`]).
    HasAs,
    /// `ASG_HAS_MICROFACET`.
    HasMicrofacet,
    /// `ASG_SG_COUNT`.
    SgCount,
    /// `ASG_LIGHT_COUNT`.
    LightCount,
    /// `ASG_LOBE_COUNT`.
    LobeCount,
    /// `ASG_METHOD` ([`ShadingMethod::gpu_value`]).
    Method,
    /// `ASG_PIXEL_CULL` (the f32 bits of [`Features::pixel_cull`]).
    PixelCull,
}

/// The compute kernels' workgroup: 8 × 8 pixels ([`ShadeConstant::WorkgroupX`] and `Y`).
pub const WORKGROUP: [u32; 2] = [8, 8];

impl ShadeConstant {
    /// Every constant, in id order (a constant's id is its index).
    pub const ALL: [ShadeConstant; 14] = [
        ShadeConstant::WorkgroupX,
        ShadeConstant::WorkgroupY,
        ShadeConstant::Anisotropic,
        ShadeConstant::WarpCross,
        ShadeConstant::Fresnel,
        ShadeConstant::Shadowing,
        ShadeConstant::Diffuse,
        ShadeConstant::HasAs,
        ShadeConstant::HasMicrofacet,
        ShadeConstant::SgCount,
        ShadeConstant::LightCount,
        ShadeConstant::LobeCount,
        ShadeConstant::Method,
        ShadeConstant::PixelCull,
    ];

    /// The constant id.
    pub fn id(self) -> u32 {
        self as u32
    }

    /// The GLSL name (`ASG_<NAME>`; the workgroup's have none: `local_size_x_id`, `_y_id`).
    pub fn glsl_name(self) -> Option<&'static str> {
        Some(match self {
            ShadeConstant::WorkgroupX | ShadeConstant::WorkgroupY => return None,
            ShadeConstant::Anisotropic => "ASG_ANISOTROPIC",
            ShadeConstant::WarpCross => "ASG_WARP_CROSS",
            ShadeConstant::Fresnel => "ASG_FRESNEL",
            ShadeConstant::Shadowing => "ASG_SHADOWING",
            ShadeConstant::Diffuse => "ASG_DIFFUSE",
            ShadeConstant::HasAs => "ASG_HAS_AS",
            ShadeConstant::HasMicrofacet => "ASG_HAS_MICROFACET",
            ShadeConstant::SgCount => "ASG_SG_COUNT",
            ShadeConstant::LightCount => "ASG_LIGHT_COUNT",
            ShadeConstant::LobeCount => "ASG_LOBE_COUNT",
            ShadeConstant::Method => "ASG_METHOD",
            ShadeConstant::PixelCull => "ASG_PIXEL_CULL",
        })
    }

    /// The constant's value for `f` (booleans as 0/1). A method without a GPU kernel has none
    /// (`u32::MAX`: `check_inputs` refuses such features before a pipeline is built).
    pub fn value(self, f: &Features) -> u32 {
        let b = u32::from;
        match self {
            ShadeConstant::WorkgroupX => WORKGROUP[0],
            ShadeConstant::WorkgroupY => WORKGROUP[1],
            ShadeConstant::Anisotropic => b(f.anisotropic),
            ShadeConstant::WarpCross => b(f.warp == WarpMethod::Full),
            ShadeConstant::Fresnel => b(f.fresnel),
            ShadeConstant::Shadowing => b(f.shadowing),
            ShadeConstant::Diffuse => b(f.diffuse),
            ShadeConstant::HasAs => b(f.ashikhmin_shirley),
            ShadeConstant::HasMicrofacet => b(f.microfacet),
            ShadeConstant::SgCount => f.sg_count,
            ShadeConstant::LightCount => f.light_count,
            ShadeConstant::LobeCount => f.lobe_count,
            ShadeConstant::Method => f.method.gpu_value().unwrap_or(u32::MAX),
            ShadeConstant::PixelCull => (f.pixel_cull() as f32).to_bits(),
        }
    }
}

/// The SG lobes whose energy is at least [`CULL_FRACTION`] of the total (the rest cannot
/// contribute more than that fraction to any pixel).
pub fn cull(sgs: &[RgbSg]) -> Vec<RgbSg> {
    // ∫ c exp(2ν(v·p − 1)) dv = 4π c (1 − e^{−4ν})/(4ν), summed over the channels.
    let energy = |s: &RgbSg| {
        s.c.iter().sum::<f64>() * 4.0 * std::f64::consts::PI * one_minus_exp_over(4.0 * s.nu)
    };
    let total: f64 = sgs.iter().map(energy).sum();
    sgs.iter()
        .filter(|s| energy(s) >= CULL_FRACTION * total)
        .copied()
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each constant's id is its index, and the GLSL declares every named one with that id
    /// (`ASG_SHADING_CONSTANTS` in `glsl/shading_layout.glsl`), in the same order, and no other;
    /// the kernels that shade take the workgroup from ids 0 and 1.
    #[test]
    fn glsl_constant_ids_are_the_table() {
        for (k, c) in ShadeConstant::ALL.iter().enumerate() {
            assert_eq!(c.id() as usize, k, "{c:?}");
        }
        let layout = include_str!("../../glsl/shading_layout.glsl");
        let declared: Vec<(u32, String)> = layout
            .lines()
            .filter_map(|l| {
                let rest = l.trim().strip_prefix("layout(constant_id = ")?;
                let (id, decl) = rest.split_once(')')?;
                let name = decl.split_whitespace().nth(2)?;
                Some((id.parse().ok()?, name.to_string()))
            })
            .collect();
        let named: Vec<(u32, String)> = ShadeConstant::ALL
            .iter()
            .filter_map(|c| Some((c.id(), c.glsl_name()?.to_string())))
            .collect();
        assert_eq!(declared, named);
        for kernel in [
            include_str!("../../glsl/shade.comp"),
            include_str!("../../glsl/gbuffer.comp"),
        ] {
            assert!(kernel.contains(&format!(
                "layout(local_size_x_id = {}, local_size_y_id = {}, local_size_z = 1) in;",
                ShadeConstant::WorkgroupX.id(),
                ShadeConstant::WorkgroupY.id()
            )));
        }
    }
}

//! The ray-traced shading kernel on the Vulkan device: `glsl/shade.comp`, one invocation per
//! pixel, the f32 twin of [`super::render_cpu_with`]: a camera ray cast with `asg_intersect`
//! (`glsl/trace.glsl`), the hit shaded as a G-buffer texel by `asg_shade_gbuffer`
//! (`glsl/gbuffer.glsl`, the entry of [`super::gbuffer::GbufferPass`] too), i.e. `asg_shade_asg`
//! of `glsl/shading.glsl`, the twin of [`super::method::Shading::shade`]; the method and the
//! culling fraction are [`Features::method`] and [`Features::pixel_cull_ppm`], the kernel's
//! specialization constants [`super::features::ShadeConstant`].
//!
//! [`render_gpu`] packs the scene into the buffers below, builds the kernel specialised on the
//! [`Features`] (lazily; the [`Context`] caches it by its constants), dispatches an 8×8-workgroup
//! grid over the image in row chunks that fit the dispatch and buffer limits, and reads the
//! pixels back, on the same chunked dispatch as the bulk operators (the scene bound whole, a
//! chunk of rows per submission; staged where the device memory is not host-visible). It is
//! not an [`crate::gpu::Op`]: not element-wise (the scene is bound whole, one invocation per
//! pixel of a 2-D grid), so it has no `bindings`/`record` form.
//!
//! Buffer layouts (std430 twins in `glsl/shading_layout.glsl`, all `vec4`-granular):
//!
//! | binding | struct | bytes | contents |
//! |---|---|---|---|
//! | 0 | [`GpuShadeHeader`] | 80 | camera basis (eye, forward, right, up), `(width, height, objects, 0)` |
//! | 1 | [`GpuObject`] × objects | 64 | kind, material, shape parameters, tangent |
//! | 2 | [`GpuMaterial`] × materials | 144 | diffuse, specular, F0, model parameters, model/flags/lobe count, ≤ [`LOBE_COUNT_MAX`] lobes `(λ, μ, log c)` |
//! | 3 | [`GpuRgbSg`] × SG lobes | 32 | axis, ν, per-channel `log c` |
//! | 4 | [`GpuDirectionalLight`] × lights | 32 | unit direction, radiance |
//! | 5 | `[f32; 4]` × pixels of a chunk | 16 | RGBA: alpha 1 where a ray hit, 0 for a miss (RGB = the SG mixture then, as [`super::background`]) |
//!
//! An empty SG or light list binds a one-element placeholder that the kernel never reads (its
//! loop bound, the specialization constant, is 0).

use ash::vk;
use bytemuck::{Pod, Zeroable};

use crate::error::{Error, Result};
use crate::gpu::run::{timed, Chunk, Chunks, Grid, Input};
use crate::gpu::{shaders, Bindings, Context, DispatchRange, KernelSpec, Source, Timed};

use super::features::{Features, WORKGROUP};
use super::material::Prepared;
use super::method::ShadingMethod;
use super::scene::{Ndf, Scene, MAX_LIGHTS, MAX_SG_LOBES};
use super::sgfit::RgbSg;
use super::trace::CameraBasis;

/// The most NDF lobes per material the kernel's material struct holds (GGX fits use 1 to 4).
pub const LOBE_COUNT_MAX: usize = 4;

/// `log c` packed for a zero amplitude: finite (no `−∞` reaches the device), and so negative
/// that every exponent it enters is clamped to `ASG_EXP_FLOOR` and gives exactly 0.
const ZERO_LOG_C: f32 = -1.0e30;

/// Camera and image (std430 `ShadeHeader`, 80 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuShadeHeader {
    /// Eye position (xyz).
    pub eye: [f32; 4],
    /// Unit view direction.
    pub forward: [f32; 4],
    /// Right vector, length `tan(fov/2) · aspect`.
    pub right: [f32; 4],
    /// Up vector, length `tan(fov/2)`.
    pub up: [f32; 4],
    /// `(width, height, object count, 0)`.
    pub size: [u32; 4],
}

/// Object kind `info[0]`: a sphere.
pub const OBJECT_SPHERE: u32 = 0;
/// Object kind `info[0]`: a plane.
pub const OBJECT_PLANE: u32 = 1;

/// One object (std430 `ObjectPacked`, 64 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuObject {
    /// `(kind, material, 0, 0)`: [`OBJECT_SPHERE`] or [`OBJECT_PLANE`].
    pub info: [u32; 4],
    /// Sphere: `(center, radius)`; plane: `(point, 0)`.
    pub a: [f32; 4],
    /// Sphere: `(tangent axis, 0)`; plane: `(unit normal, 0)`.
    pub b: [f32; 4],
    /// Plane: `(tangent or 0, 0)`; sphere: unused.
    pub c: [f32; 4],
}

/// NDF model id `info[0]`: Ashikhmin–Shirley (`params = (n_u, n_v)`).
pub const NDF_ASHIKHMIN_SHIRLEY: u32 = 0;
/// NDF model id: Beckmann (`params = (α_x, α_y)`).
pub const NDF_BECKMANN: u32 = 1;
/// NDF model id: GGX (`params = (α_x, α_y)`).
pub const NDF_GGX: u32 = 2;
/// Material flag `info[1]`: Schlick Fresnel with F0 = `fresnel` (else F = 1).
pub const MATERIAL_FRESNEL: u32 = 1;
/// Material flag: Smith shadowing (microfacet models only).
pub const MATERIAL_SHADOWING: u32 = 2;

/// One material (std430 `MaterialPacked`, 144 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuMaterial {
    /// Diffuse albedo (RGB).
    pub diffuse: [f32; 4],
    /// Specular scale (RGB).
    pub specular: [f32; 4],
    /// Schlick F0 (RGB), used with [`MATERIAL_FRESNEL`].
    pub fresnel: [f32; 4],
    /// The model's parameters `(n_u, n_v)` or `(α_x, α_y)`, for the true `D` of direct lights.
    pub params: [f32; 4],
    /// `(model, flags, lobe count, 0)`.
    pub info: [u32; 4],
    /// NDF lobes `(λ, μ, log c, 0)` in the shading frame `[t, b, n]`.
    pub lobes: [[f32; 4]; LOBE_COUNT_MAX],
}

/// One RGB SG lobe of the environment (std430 `RgbSgPacked`, 32 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuRgbSg {
    /// `(unit axis, ν)`.
    pub p_nu: [f32; 4],
    /// `(log c_R, log c_G, log c_B, 0)`; zero channels as a huge negative finite number.
    pub log_c: [f32; 4],
}

/// One directional light (std430 `LightPacked`, 32 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuDirectionalLight {
    /// `(unit direction towards the light, 0)`.
    pub direction: [f32; 4],
    /// `(radiance RGB, 0)`.
    pub radiance: [f32; 4],
}

const fn size_of<T>() -> u32 {
    core::mem::size_of::<T>() as u32
}

/// `glsl/shade.comp`: bindings as in the module docs.
pub const SHADE_KERNEL: KernelSpec = KernelSpec::new(
    "shade",
    shaders::SHADE,
    &[
        size_of::<GpuShadeHeader>(),
        size_of::<GpuObject>(),
        size_of::<GpuMaterial>(),
        size_of::<GpuRgbSg>(),
        size_of::<GpuDirectionalLight>(),
        size_of::<[f32; 4]>(),
    ],
);

/// `method` has a GPU kernel ([`ShadingMethod::gpu_value`]); else [`Error::InvalidInput`]
/// naming the methods that have one.
pub fn check_gpu_method(method: ShadingMethod) -> Result<()> {
    if method.gpu_value().is_some() {
        return Ok(());
    }
    Err(Error::invalid(
        "method",
        format!(
            "{} is CPU only (it has no GPU kernel); the GPU shades by {}",
            method.name(),
            ShadingMethod::names(&ShadingMethod::on_gpu())
        ),
    ))
}

fn features_error(why: String) -> Error {
    Error::invalid("shading features", why)
}

/// Checks that `features` can render the scene on the kernel: the method has a GPU kernel
/// ([`check_gpu_method`]), the counts match the data and fit
/// the kernel's arrays (SG lobes ≤ [`MAX_SG_LOBES`], lights ≤ [`MAX_LIGHTS`], 1 ≤ lobes ≤
/// [`LOBE_COUNT_MAX`]), every material's lobes on-axis (no [`Prepared::with_lobes`] lists:
/// [`Prepared::has_off_axis_lobes`]), every feature the scene uses is on (a feature that is off
/// is compiled out, so the image would be silently wrong), one prepared material per scene
/// material, and the SG lobes valid (unit axis, finite `ν ≥ 0` and amplitudes `≥ 0`).
///
/// Errors: [`Error::InvalidInput`] naming what does not fit (and the scene's own validation
/// errors, e.g. a scene without objects).
pub fn check_inputs(
    scene: &Scene,
    prepared: &[Prepared],
    sgs: &[RgbSg],
    features: &Features,
) -> Result<()> {
    scene.validate()?;
    check_gpu_method(features.method)?;
    Error::check_count(
        "prepared materials",
        prepared.len(),
        "materials",
        scene.materials.len(),
        "scene materials",
    )?;
    for (k, p) in prepared.iter().enumerate() {
        if p.has_off_axis_lobes() {
            return Err(Error::invalid(
                "prepared materials",
                format!(
                    "material {k} has off-axis NDF lobes (each with its own axis, e.g. an SG fit); \
                     the kernel holds only lobes in the shading frame: render it with render_cpu"
                ),
            ));
        }
        if p.lobes.is_empty() || p.lobes.len() > LOBE_COUNT_MAX {
            return Err(Error::invalid(
                "prepared materials",
                format!(
                    "material {k} has {} NDF lobes; the kernel holds 1 to {LOBE_COUNT_MAX}",
                    p.lobes.len()
                ),
            ));
        }
        if p.material != scene.materials[k] {
            return Err(Error::invalid(
                "prepared materials",
                format!("material {k} was prepared from another material"),
            ));
        }
    }
    if features.sg_count as usize > MAX_SG_LOBES {
        return Err(features_error(format!(
            "sg_count {} exceeds the kernel's maximum {MAX_SG_LOBES}",
            features.sg_count
        )));
    }
    if features.sg_count as usize != sgs.len() {
        return Err(features_error(format!(
            "sg_count {} but {} SG lobes",
            features.sg_count,
            sgs.len()
        )));
    }
    if features.light_count as usize > MAX_LIGHTS {
        return Err(features_error(format!(
            "light_count {} exceeds the kernel's maximum {MAX_LIGHTS}",
            features.light_count
        )));
    }
    if features.light_count as usize != scene.lights.len() {
        return Err(features_error(format!(
            "light_count {} but the scene has {} lights",
            features.light_count,
            scene.lights.len()
        )));
    }
    let most = prepared.iter().map(|p| p.lobes.len()).max().unwrap_or(0);
    if features.lobe_count as usize > LOBE_COUNT_MAX {
        return Err(features_error(format!(
            "lobe_count {} exceeds the kernel's maximum {LOBE_COUNT_MAX}",
            features.lobe_count
        )));
    }
    if (features.lobe_count as usize) < most {
        return Err(features_error(format!(
            "lobe_count {} but a material has {most} NDF lobes",
            features.lobe_count
        )));
    }
    let need = Features::of_scene(scene, prepared, sgs, features.warp);
    for (name, needed, on) in [
        ("anisotropic", need.anisotropic, features.anisotropic),
        ("fresnel", need.fresnel, features.fresnel),
        ("shadowing", need.shadowing, features.shadowing),
        ("diffuse", need.diffuse, features.diffuse),
        (
            "ashikhmin_shirley",
            need.ashikhmin_shirley,
            features.ashikhmin_shirley,
        ),
        ("microfacet", need.microfacet, features.microfacet),
    ] {
        if needed && !on {
            return Err(features_error(format!(
                "the scene needs `{name}` but it is off (it would be compiled out)"
            )));
        }
    }
    for (k, s) in sgs.iter().enumerate() {
        let unit = (s.axis.length() - 1.0).abs() < 1e-6;
        let ok = unit
            && s.nu.is_finite()
            && s.nu >= 0.0
            && s.c.iter().all(|c| c.is_finite() && *c >= 0.0);
        if !ok {
            return Err(Error::invalid(
                "SG lobe",
                format!("lobe {k} {s:?}: needs a unit axis, finite nu >= 0 and amplitudes >= 0"),
            ));
        }
    }
    Ok(())
}

fn v4(v: [f64; 3], w: f32) -> [f32; 4] {
    [v[0] as f32, v[1] as f32, v[2] as f32, w]
}

fn log_c(c: f64) -> f32 {
    if c > 0.0 {
        (c.ln() as f32).max(ZERO_LOG_C)
    } else {
        ZERO_LOG_C
    }
}

/// The header of a scene whose image rows are rendered.
pub fn pack_header(scene: &Scene) -> GpuShadeHeader {
    let cam = CameraBasis::new(&scene.camera);
    GpuShadeHeader {
        eye: v4(cam.eye.to_array(), 0.0),
        forward: v4(cam.forward.to_array(), 0.0),
        right: v4(cam.right.to_array(), 0.0),
        up: v4(cam.up.to_array(), 0.0),
        size: [
            scene.camera.width,
            scene.camera.height,
            scene.objects.len() as u32,
            0,
        ],
    }
}

/// The scene's objects (validated scene: exactly one shape each).
pub fn pack_objects(scene: &Scene) -> Vec<GpuObject> {
    scene
        .objects
        .iter()
        .map(|o| {
            let material = o.material as u32;
            if let Some(s) = &o.sphere {
                GpuObject {
                    info: [OBJECT_SPHERE, material, 0, 0],
                    a: v4(s.center, s.radius as f32),
                    b: v4(o.tangent_axis.unwrap_or([0.0, 1.0, 0.0]), 0.0),
                    c: [0.0; 4],
                }
            } else {
                let p = o.plane.as_ref().expect("a validated object has a shape");
                let n = crate::math::Vec3::from_array(p.normal).normalize();
                GpuObject {
                    info: [OBJECT_PLANE, material, 0, 0],
                    a: v4(p.point, 0.0),
                    b: v4(n.to_array(), 0.0),
                    c: v4(p.tangent.unwrap_or([0.0; 3]), 0.0),
                }
            }
        })
        .collect()
}

/// The prepared materials (at most [`LOBE_COUNT_MAX`] lobes each, see [`check_inputs`]).
pub fn pack_materials(prepared: &[Prepared]) -> Vec<GpuMaterial> {
    prepared
        .iter()
        .map(|p| {
            let m = &p.material;
            let (model, params) = match m.ndf {
                Ndf::AshikhminShirley { nu, nv } => (NDF_ASHIKHMIN_SHIRLEY, [nu, nv]),
                Ndf::Beckmann { ax, ay } => (NDF_BECKMANN, [ax, ay]),
                Ndf::Ggx { ax, ay } => (NDF_GGX, [ax, ay]),
            };
            let mut flags = 0;
            if m.fresnel.is_some() {
                flags |= MATERIAL_FRESNEL;
            }
            if m.shadowing {
                flags |= MATERIAL_SHADOWING;
            }
            let mut lobes = [[0.0f32; 4]; LOBE_COUNT_MAX];
            for (dst, &(l, mu, c)) in lobes.iter_mut().zip(&p.lobes) {
                *dst = [l as f32, mu as f32, (c as f32).max(ZERO_LOG_C), 0.0];
            }
            GpuMaterial {
                diffuse: v4(m.diffuse, 0.0),
                specular: v4(m.specular, 0.0),
                fresnel: v4(m.fresnel.unwrap_or([1.0; 3]), 0.0),
                params: [params[0] as f32, params[1] as f32, 0.0, 0.0],
                info: [model, flags, p.lobes.len().min(LOBE_COUNT_MAX) as u32, 0],
                lobes,
            }
        })
        .collect()
}

/// The environment's SG lobes, amplitudes as `log c`.
pub fn pack_sgs(sgs: &[RgbSg]) -> Vec<GpuRgbSg> {
    sgs.iter()
        .map(|s| GpuRgbSg {
            p_nu: v4(s.axis.to_array(), s.nu as f32),
            log_c: [log_c(s.c[0]), log_c(s.c[1]), log_c(s.c[2]), 0.0],
        })
        .collect()
}

/// The scene's directional lights, directions normalised.
pub fn pack_lights(scene: &Scene) -> Vec<GpuDirectionalLight> {
    scene.lights.iter().map(pack_light).collect()
}

/// One directional light, its direction normalised.
pub fn pack_light(l: &super::scene::Light) -> GpuDirectionalLight {
    let d = crate::math::Vec3::from_array(l.direction).normalize();
    GpuDirectionalLight {
        direction: v4(d.to_array(), 0.0),
        radiance: v4(l.radiance, 0.0),
    }
}

/// `items` as a bound-whole input (one zeroed placeholder element when there are none).
fn whole<T: Pod>(items: Vec<T>) -> Vec<T> {
    if items.is_empty() {
        vec![T::zeroed()]
    } else {
        items
    }
}

/// The image in chunks of rows: an 8×8-workgroup grid per chunk, rows `range.base..` of
/// `range.count`.
struct Rows {
    width: usize,
    groups_x: u32,
}

impl Grid for Rows {
    fn output_len(&self, rows: usize) -> usize {
        rows * self.width
    }
    unsafe fn record(&self, b: &Bindings, cmd: vk::CommandBuffer, at: Chunk) -> Result<()> {
        let rows = at.units as u32;
        let groups = [self.groups_x, rows.div_ceil(WORKGROUP[1]), 1];
        let range = DispatchRange {
            count: rows,
            base: at.start as u32,
        };
        // SAFETY: forwarded caller contract; the kernel writes only rows `0..rows` of the
        // output (it checks `row < range.count` and `x < width`).
        unsafe { b.record_groups(cmd, groups, range) }
    }
}

/// Renders `scene` on the device by [`Features::method`] (`glsl/shade.comp`, the f32 twin of
/// [`super::render_cpu_with`]) with the kernel specialised on `features` (e.g.
/// [`Features::of_scene`], or [`Features::general`] for the everything-on kernel). `prepared` are
/// the scene's materials, `sgs` the environment's SG lobes (already culled).
///
/// Returns the pixels row-major, `width × height`, RGBA: alpha 1 where the ray hit an object,
/// 0 for a miss (RGB then the SG mixture's radiance, as [`super::background`]), with the device
/// time of the dispatches (`None` without timestamps; upload and readback not included) and the
/// wall time of the whole call.
///
/// Rows are rendered in chunks that fit `maxComputeWorkGroupCount[1]` and
/// `maxStorageBufferRange`: one submission and readback per chunk.
///
/// Errors: [`check_inputs`]' ([`Error::InvalidInput`]: counts beyond the kernel's arrays or not
/// matching the data, a feature the scene needs switched off, an invalid or empty scene), and
/// the device's ([`Error::OutOfMemory`] for an image the device memory cannot hold, leaving the
/// context usable; [`Error::DeviceLost`], [`Error::Vulkan`], [`Error::Batch`]).
pub fn render_gpu(
    ctx: &Context,
    scene: &Scene,
    prepared: &[Prepared],
    sgs: &[RgbSg],
    features: &Features,
) -> Result<Timed<Vec<[f32; 4]>>> {
    render_gpu_rows(ctx, scene, prepared, sgs, features, u32::MAX)
}

/// [`render_gpu`] with at most `max_rows` rows per chunk (besides the device's limits): the
/// chunked path on a small image (results do not depend on it; `tests/render_gpu.rs`).
pub fn render_gpu_rows(
    ctx: &Context,
    scene: &Scene,
    prepared: &[Prepared],
    sgs: &[RgbSg],
    features: &Features,
    max_rows: u32,
) -> Result<Timed<Vec<[f32; 4]>>> {
    timed(ctx.device(), |d| {
        check_inputs(scene, prepared, sgs, features)?;
        let (width, height) = (scene.camera.width, scene.camera.height);
        let info = ctx.info();
        if WORKGROUP[1] > info.max_compute_work_group_size[1]
            || WORKGROUP[0] * WORKGROUP[1] > info.max_compute_work_group_invocations
        {
            return Err(Error::invalid(
                "workgroup_size",
                format!(
                    "shade: {}x{} outside the device's maxComputeWorkGroupSize / \
                     maxComputeWorkGroupInvocations",
                    WORKGROUP[0], WORKGROUP[1]
                ),
            ));
        }
        let groups_x = width.div_ceil(WORKGROUP[0]);
        if groups_x > info.max_compute_work_group_count[0] {
            return Err(Error::Batch(format!(
                "shade: {width} pixels per row need {groups_x} workgroups, the device allows {}",
                info.max_compute_work_group_count[0]
            )));
        }
        // Rows per chunk: within the dispatch limit and the output binding's range (the kernel
        // checks `row < range.count`, so the last workgroup row may stick out).
        let row_bytes = u64::from(width) * 16;
        let by_range =
            (u64::from(info.max_storage_buffer_range) / row_bytes).min(u64::from(u32::MAX));
        let by_groups = info.max_compute_work_group_count[1].saturating_mul(WORKGROUP[1]);
        let chunk_rows = height.min(by_groups).min(by_range as u32).min(max_rows);
        if chunk_rows == 0 {
            return Err(Error::Batch(format!(
                "shade: one row of {width} pixels exceeds maxStorageBufferRange"
            )));
        }

        let kernel = ctx.kernel(SHADE_KERNEL, &features.spec_constants())?;
        let header = vec![pack_header(scene)];
        let objects = whole(pack_objects(scene));
        let materials = whole(pack_materials(prepared));
        let sg_lobes = whole(pack_sgs(sgs));
        let lights = whole(pack_lights(scene));
        let inputs: [&dyn Source; 5] = [&header, &objects, &materials, &sg_lobes, &lights];
        let grid = Rows {
            width: width as usize,
            groups_x,
        };
        let chunks = Chunks {
            units: height as usize,
            size: chunk_rows as usize,
        };
        let mut out = Vec::with_capacity(width as usize * height as usize);
        d.run::<[f32; 4]>(
            kernel,
            &inputs.map(Input::Whole),
            chunks,
            &grid,
            &mut |_, _, pixels| {
                out.extend(pixels);
                Ok(())
            },
        )?;
        Ok(out)
    })
}

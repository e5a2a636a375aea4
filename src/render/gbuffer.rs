//! Shading an engine's frame: a host's G-buffer in, radiance out, recorded into the host's own
//! command buffer (`glsl/gbuffer.comp`). The shading is `asg_shade_gbuffer` of
//! `glsl/gbuffer.glsl`, the very entry the ray-traced kernel ([`super::raytrace::render_gpu`]) calls on
//! each traced hit (it is one producer of G-buffer texels) and a host's own shaders call; only
//! where the texel comes from differs. CPU twin of one texel: [`shade_gbuffer`].
//!
//! # What the host owns, what the pass owns
//!
//! The host owns the four images ([`GbufferImages`]), their memory and views, the command
//! buffers, queues and synchronisation. The [`GbufferPass`] owns one compute pipeline (specialised
//! by [`Features`], like the ray-traced kernel), its layouts, one descriptor set in its own pool,
//! and three host-visible storage buffers: the material table ([`GpuMaterial`]), the environment's
//! SG lobes ([`GpuRgbSg`]) and the directional lights ([`GpuDirectionalLight`]). All of them are created in
//! [`GbufferPass::new`]; [`GbufferPass::update_materials`] / [`GbufferPass::update_lights`] write
//! the buffers in place and [`GbufferPass::rebind`] rewrites the descriptor set for new images
//! (a resized G-buffer). [`GbufferPass::record`] allocates nothing. A new pipeline is built only
//! when an update needs other specialization constants (another SG or light count, a feature that
//! was compiled out); [`GbufferPass::pipelines_created`] counts them.
//!
//! The pass may be dropped (and updated or rebound) only when no submitted command buffer that
//! recorded it is still pending (e.g. after the frame's fence wait); it must be dropped before
//! its [`Context`], which must be dropped before the host destroys its device.
//!
//! # The G-buffer (all images `VK_FORMAT_R32G32B32A32_SFLOAT`, usage `STORAGE`, layout `GENERAL`)
//!
//! | binding | image | contents |
//! |---|---|---|
//! | 0 | `normal_material` | world-space normal (xyz, need not be unit: the pass normalises it), material index as a float (w); `w < 0` (e.g. a clear value of −1) = no surface |
//! | 1 | `tangent` | world-space tangent (xyz; projected into the normal's plane, any where it vanishes: `tangent_frame`) |
//! | 2 | `position` | world-space position (xyz); the view direction is `normalize(eye − position)` with the eye given per frame to [`GbufferPass::record`] |
//! | 3 | `radiance` (written) | RGB radiance, alpha 1 = shaded, 0 = no surface (RGB 0), −1 = material index ≥ the table's length (RGB 0) |
//!
//! # Synchronisation the host records around [`GbufferPass::record`]
//!
//! The pass reads bindings 0–2 and the buffers with `imageLoad`/loads in the
//! `COMPUTE_SHADER` stage (`SHADER_READ`) and writes binding 3 with `imageStore` in the
//! `COMPUTE_SHADER` stage (`SHADER_WRITE`). It records no barrier itself. The host records:
//!
//! - **before**: the G-buffer's writes (e.g. its render pass, `COLOR_ATTACHMENT_OUTPUT` /
//!   `COLOR_ATTACHMENT_WRITE`) made available and visible to `COMPUTE_SHADER` / `SHADER_READ`,
//!   with the images in `GENERAL` layout (e.g. `finalLayout = GENERAL` and a subpass dependency
//!   to `VK_SUBPASS_EXTERNAL` with those masks); and the previous accesses of the radiance image
//!   (e.g. last frame's tonemap read, `FRAGMENT_SHADER`, or a copy, `TRANSFER`) ordered before
//!   `COMPUTE_SHADER` / `SHADER_WRITE`, the image in `GENERAL` layout (a barrier with
//!   `oldLayout = newLayout = GENERAL`, or `UNDEFINED → GENERAL`: the pass writes every pixel, so
//!   the old contents may be discarded, as `examples/engine.rs` does every frame);
//! - **after**: `COMPUTE_SHADER` / `SHADER_WRITE` of the radiance image to whatever reads it
//!   (`FRAGMENT_SHADER` / `SHADER_READ` for a tonemap, `TRANSFER_READ` for a copy), and
//!   `COMPUTE_SHADER` (an execution dependency, the reads being done) before the G-buffer is
//!   written again (the next frame's render pass: a subpass dependency from `COMPUTE_SHADER`).
//!
//! The buffers are written by the host in the updates, before the `vkQueueSubmit` that runs the
//! frame (host writes before a submission need no barrier).
//!
//! # The host's own shaders (forward path)
//!
//! `glsl/gbuffer.glsl` holds `asg_shade_gbuffer`, the texel shading this pass runs; a host
//! fragment or compute shader includes the library's entry point `asg_library.glsl` (after
//! defining where the tables go, as `glsl/engine_forward.frag` does; [`crate::glsl`]: the files,
//! the names, the defines), binds the tables with [`GbufferPass::write_tables`] and specialises
//! with [`GbufferPass::specialization`]: it then computes what this pass computes (bit for bit in
//! the engine example on lavapipe, `tests/glsl_library.rs`).
//!
//! # Tiles
//!
//! One dispatch of 8 × 8 workgroups covers at most `maxComputeWorkGroupCount[0..2] · 8` pixels
//! per axis; a larger image is shaded in tiles (one dispatch each, disjoint pixels, so no barrier
//! between them). [`GbufferPass::set_max_tile`] makes the tiles smaller (to test the tiled path).
//!
//! # Calls into the gpu layer
//!
//! `Context::device` (the raw `ash::Device` for recording and destroying), `Context::info`
//! (the dispatch limits, in [`GbufferPass::set_max_tile`]); in the submodule `device`, which
//! builds the Vulkan objects: `compute_pipeline`, `pipeline_layout`, `vk_error`, the device's
//! counted creations (`Device::fault`, `Device::count_live`, `Device::count_destroyed`: each
//! object is in [`crate::gpu::Usage`] while it lives), [`Buffer::upload`], [`Buffer::write`],
//! [`Buffer::len`]; and [`Buffer::raw`] for the descriptors. The pipeline and its layouts are
//! the pass's own (not a [`crate::gpu::Kernel`]: those bind storage buffers only, and the
//! G-buffer is storage images).

use ash::vk;

mod device;
mod layout;
use device::{fill, filled, PassObjects};
pub use layout::GbufferPush;
use layout::IMAGE_BINDINGS;

use crate::error::{Error, Result};
use crate::gpu::{Buffer, Context};
use crate::math::warp::WarpMethod;
use crate::math::Vec3;

use super::features::{Features, WORKGROUP};
use super::material::Prepared;
use super::method::{Shading, ShadingMethod};
use super::raytrace::{
    check_gpu_method, check_inputs, pack_lights, pack_materials, pack_sgs, GpuDirectionalLight,
    GpuMaterial, GpuRgbSg,
};
use super::scene::{Camera, Environment, Light, Object, Scene, Sphere};
use super::sgfit::RgbSg;
use super::trace::tangent_frame;

/// The format of every G-buffer image and of the radiance image.
pub const GBUFFER_FORMAT: vk::Format = vk::Format::R32G32B32A32_SFLOAT;

/// The host's images, as views of `GBUFFER_FORMAT` storage images in `GENERAL` layout, all
/// `width × height` (module docs: what each holds).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GbufferImages {
    /// World-space normal (xyz) and material index (w; `< 0` = no surface).
    pub normal_material: vk::ImageView,
    /// World-space tangent (xyz).
    pub tangent: vk::ImageView,
    /// World-space position (xyz).
    pub position: vk::ImageView,
    /// The output: radiance (RGB) and coverage (alpha).
    pub radiance: vk::ImageView,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
}

/// The Rust twin of `asg_shade_gbuffer` in `glsl/gbuffer.glsl`: one G-buffer texel (as the pass
/// reads it, f32) shaded in f64 by `shading` ([`Shading::shade`]; its culling fraction as given,
/// the pass's is 0) for the eye at `eye`, with `prepared[material]`. Returns `(RGB, 1)`, `[0; 4]`
/// for no surface (`w < 0` or NaN) and `(0, 0, 0, −1)` for a material index beyond `prepared`.
///
/// Errors: those of [`Shading::shade`] (a per-light method's light check, `tok24`'s domain).
pub fn shade_gbuffer(
    normal_material: [f32; 4],
    tangent: [f32; 4],
    position: [f32; 4],
    eye: [f32; 3],
    prepared: &[Prepared],
    shading: &Shading<'_>,
) -> Result<[f64; 4]> {
    let m = normal_material[3];
    if m.is_nan() || m < 0.0 {
        return Ok([0.0; 4]);
    }
    if f64::from(m) >= prepared.len() as f64 {
        return Ok([0.0, 0.0, 0.0, -1.0]);
    }
    let v = |a: [f32; 4]| Vec3::new(f64::from(a[0]), f64::from(a[1]), f64::from(a[2]));
    let n = v(normal_material).normalize();
    let point = v(position);
    let e = Vec3::new(f64::from(eye[0]), f64::from(eye[1]), f64::from(eye[2]));
    let frame = tangent_frame(n, v(tangent));
    let o = (e - point).normalize();
    let c = shading.shade(&frame, o, &prepared[m as usize])?;
    Ok([c[0], c[1], c[2], 1.0])
}

/// A scene holding the pass's materials and lights, so that the ray tracer's checks and feature
/// analysis ([`check_inputs`], [`Features::of_scene`]) apply unchanged; its camera and its one
/// object are placeholders the pass never uses.
fn lighting_scene(prepared: &[Prepared], lights: &[Light]) -> Scene {
    Scene {
        camera: Camera {
            eye: [0.0, 0.0, 1.0],
            target: [0.0; 3],
            up: [0.0, 1.0, 0.0],
            fov_deg: 60.0,
            width: 1,
            height: 1,
        },
        environment: Environment::default(),
        sg_lobes: 1,
        lights: lights.to_vec(),
        materials: prepared.iter().map(|p| p.material.clone()).collect(),
        objects: vec![Object {
            sphere: Some(Sphere {
                center: [0.0; 3],
                radius: 1.0,
            }),
            plane: None,
            material: 0,
            tangent_axis: None,
        }],
    }
}

/// The features `prepared`, `sgs` and `lights` need, checked: [`check_inputs`] with `current`
/// when they fit it (`Ok(None)`: the pipeline stays), else with what they need (`Ok(Some)`: a
/// pipeline specialised on that is built). Errors are those of [`check_inputs`] for the data.
fn needed_features(
    prepared: &[Prepared],
    sgs: &[RgbSg],
    lights: &[Light],
    current: Option<&Features>,
    warp: WarpMethod,
) -> Result<Option<Features>> {
    let scene = lighting_scene(prepared, lights);
    if let Some(f) = current {
        if check_inputs(&scene, prepared, sgs, f).is_ok() {
            return Ok(None);
        }
    }
    let need = Features::of_scene(&scene, prepared, sgs, warp);
    check_inputs(&scene, prepared, sgs, &need)?;
    Ok(Some(need))
}

/// The G-buffer shading pass (module docs): created once, updated in place, recorded once per
/// frame into the host's command buffer.
///
/// A host's frame (its G-buffer images, command buffer and barriers are its own;
/// `examples/engine.rs` is the whole program):
///
/// ```no_run
/// use asg::math::warp::WarpMethod;
/// use asg::render::gbuffer::{GbufferImages, GbufferPass};
/// use asg::render::{features::cull, prepare, scene::Scene, sgfit};
/// # fn frame(ctx: &asg::gpu::Context, images: GbufferImages, cmd: asg::gpu::ash::vk::CommandBuffer)
/// #     -> asg::Result<()> {
/// // Once: materials, the environment's SG light, the pass (pipelines, tables, descriptors).
/// let scene = Scene::default_scene(1, 1);
/// let prepared = prepare(&scene)?;
/// let env = asg::render::environment(&scene)?;
/// let sgs = cull(&sgfit::fit_sgs(&env, 24, &sgfit::FitOptions::default())?.lobes);
/// let mut pass = GbufferPass::new(ctx, &images, &prepared, &sgs, &[], WarpMethod::Full)?;
///
/// // Every frame, between the host's G-buffer pass and its tonemap (with the barriers the
/// // module docs list): one recording, no allocation.
/// // SAFETY: `cmd` is recording on `ctx`'s device; the images are in GENERAL layout.
/// unsafe { pass.record(cmd, [0.0, -7.5, 1.2])? };
///
/// // When the light changes (after the frame's fence): the tables are rewritten in place.
/// pass.update_lights(&sgs[..8], &[])?;
/// # Ok(())
/// # }
/// ```
pub struct GbufferPass<'a> {
    ctx: &'a Context,
    features: Features,
    objects: PassObjects<'a>,
    materials: Buffer<'a, GpuMaterial>,
    sg_buf: Buffer<'a, GpuRgbSg>,
    light_buf: Buffer<'a, GpuDirectionalLight>,
    prepared: Vec<Prepared>,
    sgs: Vec<RgbSg>,
    lights: Vec<Light>,
    images: GbufferImages,
    tile: [u32; 2],
    pipelines_created: u32,
}

impl<'a> GbufferPass<'a> {
    /// The pass for `images` with the material table `prepared` (indexed by the G-buffer's
    /// material index), the environment's SG lobes `sgs` (e.g. [`super::features::cull`]ed) and
    /// the directional `lights`, specialised on what they need ([`Features::of_scene`]) with
    /// the warp `warp`.
    ///
    /// Errors: [`check_inputs`]' for the data (materials with off-axis lobes or more than
    /// [`super::raytrace::LOBE_COUNT_MAX`] lobes, too many SG lobes or lights, invalid lobes,
    /// lights or materials, no material), [`Error::InvalidInput`] for a zero-sized image or a
    /// null view, and the device's.
    pub fn new(
        ctx: &'a Context,
        images: &GbufferImages,
        prepared: &[Prepared],
        sgs: &[RgbSg],
        lights: &[Light],
        warp: WarpMethod,
    ) -> Result<Self> {
        check_images(images)?;
        let features = needed_features(prepared, sgs, lights, None, warp)?
            .expect("no current features: always the needed ones");
        let scene = lighting_scene(prepared, lights);
        let materials = filled(ctx, &pack_materials(prepared), "gbuffer materials")?;
        let sg_buf = filled(ctx, &pack_sgs(sgs), "gbuffer SG lobes")?;
        let light_buf = filled(ctx, &pack_lights(&scene), "gbuffer lights")?;
        let objects = PassObjects::new(ctx)?;
        let mut pass = Self {
            ctx,
            features,
            objects,
            materials,
            sg_buf,
            light_buf,
            prepared: prepared.to_vec(),
            sgs: sgs.to_vec(),
            lights: lights.to_vec(),
            images: *images,
            tile: [0; 2],
            pipelines_created: 0,
        };
        pass.set_max_tile(u32::MAX);
        pass.objects.set_pipeline(&features.spec_constants())?;
        pass.pipelines_created = 1;
        pass.write_descriptors();
        Ok(pass)
    }

    /// The specialization the pipeline was built with.
    pub fn features(&self) -> &Features {
        &self.features
    }

    /// How many pipelines this pass has built (1 after [`GbufferPass::new`]; updates that fit
    /// the specialisation and [`GbufferPass::rebind`] build none).
    pub fn pipelines_created(&self) -> u32 {
        self.pipelines_created
    }

    /// The material, SG-lobe and light tables (std430 storage buffers of [`GpuMaterial`],
    /// [`GpuRgbSg`], [`GpuDirectionalLight`], bindings 4–6 of the pass), for a host's own shaders that
    /// include `glsl/asg_library.glsl` (a forward path; [`GbufferPass::write_tables`]).
    /// Read-only for the host; valid until the next update (which may replace a buffer that has
    /// to grow) or the pass's drop.
    pub fn tables(&self) -> [vk::Buffer; 3] {
        [
            self.materials.raw(),
            self.sg_buf.raw(),
            self.light_buf.raw(),
        ]
    }

    /// The specialization constants of the pass's pipeline, by constant id
    /// ([`Features::spec_constants`] of [`GbufferPass::features`]), for a host's shaders that declare the same constants.
    pub fn specialization(&self) -> Vec<u32> {
        self.features.spec_constants()
    }

    /// The images currently bound.
    pub fn images(&self) -> &GbufferImages {
        &self.images
    }

    /// The tile size in pixels `[x, y]` of one dispatch (the device's limit, or less after
    /// [`GbufferPass::set_max_tile`]).
    pub fn tile(&self) -> [u32; 2] {
        self.tile
    }

    /// Shades by `method` from the next [`GbufferPass::record`] on ([`ShadingMethod::ENGINE`]
    /// after [`GbufferPass::new`]): a pipeline specialised on it when it is another (counted by
    /// [`GbufferPass::pipelines_created`]); updates keep it. Call only while no submitted frame
    /// that recorded the pass is pending.
    ///
    /// Errors: [`Error::InvalidInput`] for a method without a GPU kernel, and the device's (the
    /// pass is then unchanged).
    pub fn set_method(&mut self, method: ShadingMethod) -> Result<()> {
        check_gpu_method(method)?;
        if method == self.features.method {
            return Ok(());
        }
        self.respecialise(Some(self.features.with_method(method)))
    }

    /// Limits the tiles to `max` pixels per axis (rounded down to whole workgroups, at least
    /// one), besides the device's `maxComputeWorkGroupCount`. Results do not depend on it.
    pub fn set_max_tile(&mut self, max: u32) {
        let groups = self.ctx.info().max_compute_work_group_count;
        self.tile = [0, 1].map(|k| {
            let by_device = groups[k].saturating_mul(WORKGROUP[k]);
            let by_caller = (max / WORKGROUP[k]).max(1) * WORKGROUP[k];
            by_device.min(by_caller)
        });
    }

    /// Replaces the material table (the same or another length) in place. When the materials
    /// need features the pipeline was built without, a pipeline specialised on them replaces
    /// it (counted by [`GbufferPass::pipelines_created`]). Call only while no submitted frame
    /// that recorded the pass is pending.
    ///
    /// Errors: as [`GbufferPass::new`] for the data (the pass is then unchanged), and the
    /// device's.
    pub fn update_materials(&mut self, prepared: &[Prepared]) -> Result<()> {
        self.update(Some(prepared), None)
    }

    /// Replaces the environment's SG lobes and the directional lights (e.g. an SG light refitted,
    /// a light moved) in place; a new pipeline only when their counts or features change (as
    /// [`GbufferPass::update_materials`]). Call only while no submitted frame that recorded the
    /// pass is pending.
    ///
    /// Errors: as [`GbufferPass::new`] for the data (the pass is then unchanged), and the
    /// device's.
    pub fn update_lights(&mut self, sgs: &[RgbSg], lights: &[Light]) -> Result<()> {
        self.update(None, Some((sgs, lights)))
    }

    /// The updates: new materials and/or new SG lobes and lights (`None`: the current ones),
    /// checked together, a pipeline for them when they need other features, then the changed
    /// tables written in place. Nothing changes on an error of the data.
    fn update(
        &mut self,
        prepared: Option<&[Prepared]>,
        light: Option<(&[RgbSg], &[Light])>,
    ) -> Result<()> {
        let (sgs, lights) = light.unwrap_or((&self.sgs, &self.lights));
        let need = needed_features(
            prepared.unwrap_or(&self.prepared),
            sgs,
            lights,
            Some(&self.features),
            self.features.warp,
        )?
        .map(|need| need.with_method(self.features.method));
        let (sgs, lights) = (sgs.to_vec(), lights.to_vec());
        self.respecialise(need)?;
        if let Some(prepared) = prepared {
            let packed = pack_materials(prepared);
            fill(self.ctx, &mut self.materials, &packed, "gbuffer materials")?;
            self.prepared = prepared.to_vec();
        }
        if light.is_some() {
            let scene = lighting_scene(&self.prepared, &lights);
            fill(
                self.ctx,
                &mut self.sg_buf,
                &pack_sgs(&sgs),
                "gbuffer SG lobes",
            )?;
            fill(
                self.ctx,
                &mut self.light_buf,
                &pack_lights(&scene),
                "gbuffer lights",
            )?;
            (self.sgs, self.lights) = (sgs, lights);
        }
        self.write_descriptors();
        Ok(())
    }

    /// Binds new images (a resized or re-created G-buffer): rewrites the descriptor set in place,
    /// creating nothing. Call only while no submitted frame that recorded the pass is pending;
    /// the old images may be destroyed after that.
    ///
    /// Errors: [`Error::InvalidInput`] for a zero-sized image or a null view (the old images
    /// stay bound).
    pub fn rebind(&mut self, images: &GbufferImages) -> Result<()> {
        check_images(images)?;
        self.images = *images;
        self.write_descriptors();
        Ok(())
    }

    /// The CPU twin of what [`GbufferPass::record`] writes for one texel, with the pass's
    /// current method, materials, SG lobes, lights and warp ([`shade_gbuffer`]; its errors).
    pub fn shade_cpu(
        &self,
        normal_material: [f32; 4],
        tangent: [f32; 4],
        position: [f32; 4],
        eye: [f32; 3],
    ) -> Result<[f64; 4]> {
        let shading = Shading::new(self.features.method, &self.sgs, &self.lights)
            .with_warp(self.features.warp);
        shade_gbuffer(
            normal_material,
            tangent,
            position,
            eye,
            &self.prepared,
            &shading,
        )
    }

    /// Records the shading of the whole bound G-buffer for the camera at `eye` into `cmd`: binds
    /// the pipeline and the set, then per tile the push constants and one dispatch. Allocates
    /// nothing; records no barrier (module docs: what the host records before and after).
    ///
    /// Errors: [`Error::InvalidInput`] for a non-finite `eye` (nothing is recorded).
    ///
    /// # Safety
    /// `cmd` is a command buffer of the context's device in the recording state, outside a
    /// render pass, for a queue family with compute; the bound images are valid, in `GENERAL`
    /// layout and synchronised as the module docs say when it executes; `self` is neither
    /// dropped, updated nor rebound before that execution has finished.
    pub unsafe fn record(&self, cmd: vk::CommandBuffer, eye: [f32; 3]) -> Result<()> {
        if !eye.iter().all(|x| x.is_finite()) {
            return Err(Error::invalid("eye", format!("{eye:?} is not finite")));
        }
        let device = self.ctx.device().raw();
        let (w, h) = (self.images.width, self.images.height);
        // SAFETY: per the caller contract; pipeline, layout and set are alive.
        unsafe {
            device.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, self.objects.pipeline);
            device.cmd_bind_descriptor_sets(
                cmd,
                vk::PipelineBindPoint::COMPUTE,
                self.objects.pipeline_layout,
                0,
                &[self.objects.set],
                &[],
            );
        }
        let mut y0 = 0;
        while y0 < h {
            let th = self.tile[1].min(h - y0);
            let mut x0 = 0;
            while x0 < w {
                let tw = self.tile[0].min(w - x0);
                let push = GbufferPush {
                    eye: [eye[0], eye[1], eye[2], 0.0],
                    tile: [x0, y0, tw, th],
                    info: [self.prepared.len() as u32, 0, 0, 0],
                };
                // SAFETY: as above; the push range matches the layout's, the group counts are
                // within the device's limits by the tile size.
                unsafe {
                    device.cmd_push_constants(
                        cmd,
                        self.objects.pipeline_layout,
                        vk::ShaderStageFlags::COMPUTE,
                        0,
                        bytemuck::bytes_of(&push),
                    );
                    device.cmd_dispatch(
                        cmd,
                        tw.div_ceil(WORKGROUP[0]),
                        th.div_ceil(WORKGROUP[1]),
                        1,
                    );
                }
                x0 += tw;
            }
            y0 += th;
        }
        Ok(())
    }

    /// Builds the pipeline for `need` (when `Some`) and replaces the current one.
    fn respecialise(&mut self, need: Option<Features>) -> Result<()> {
        let Some(need) = need else {
            return Ok(());
        };
        // Per the update contract no pending command buffer uses the old pipeline.
        self.objects.set_pipeline(&need.spec_constants())?;
        self.features = need;
        self.pipelines_created += 1;
        Ok(())
    }

    /// Points bindings `first_binding`, `first_binding + 1` and `first_binding + 2` (storage
    /// buffers) of the descriptor set `set` at [`GbufferPass::tables`]: what a host shader that
    /// includes `asg_library.glsl` with `ASG_TABLES_BINDING first_binding` reads ([`crate::glsl`]).
    /// Call it again after an update (which may replace a buffer that had to grow).
    ///
    /// # Safety
    /// `set` is a descriptor set of the context's device whose layout has those three bindings
    /// as `STORAGE_BUFFER`, and no pending command buffer uses it.
    pub unsafe fn write_tables(&self, set: vk::DescriptorSet, first_binding: u32) {
        let infos = self.tables().map(|buffer| {
            [vk::DescriptorBufferInfo {
                buffer,
                offset: 0,
                range: vk::WHOLE_SIZE,
            }]
        });
        let writes = descriptor_writes(set, first_binding, &infos, |w, info| {
            w.descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
                .buffer_info(info)
        });
        // SAFETY: per the caller contract; the buffers are the pass's, alive.
        unsafe { self.ctx.device().raw().update_descriptor_sets(&writes, &[]) };
    }

    /// Points the descriptor set at the current images and buffers.
    fn write_descriptors(&self) {
        let i = &self.images;
        let images = [i.normal_material, i.tangent, i.position, i.radiance].map(|view| {
            [vk::DescriptorImageInfo {
                sampler: vk::Sampler::null(),
                image_view: view,
                image_layout: vk::ImageLayout::GENERAL,
            }]
        });
        let writes = descriptor_writes(self.objects.set, 0, &images, |w, info| {
            w.descriptor_type(vk::DescriptorType::STORAGE_IMAGE)
                .image_info(info)
        });
        // SAFETY: the set is not in use (update contract); the views are valid, the set's
        // bindings from IMAGE_BINDINGS on are the tables' storage buffers.
        unsafe {
            self.ctx.device().raw().update_descriptor_sets(&writes, &[]);
            self.write_tables(self.objects.set, IMAGE_BINDINGS);
        }
    }
}

/// One write of `set` per element of `infos`, at bindings `first`, `first + 1`, ..., each
/// completed (descriptor type and info) by `describe`.
fn descriptor_writes<'a, I>(
    set: vk::DescriptorSet,
    first: u32,
    infos: &'a [[I; 1]],
    describe: impl Fn(vk::WriteDescriptorSet<'a>, &'a [I; 1]) -> vk::WriteDescriptorSet<'a>,
) -> Vec<vk::WriteDescriptorSet<'a>> {
    (first..)
        .zip(infos)
        .map(|(b, info)| {
            describe(
                vk::WriteDescriptorSet::default()
                    .dst_set(set)
                    .dst_binding(b),
                info,
            )
        })
        .collect()
}

fn check_images(images: &GbufferImages) -> Result<()> {
    if images.width == 0 || images.height == 0 {
        return Err(Error::invalid(
            "G-buffer",
            format!("{}x{} images", images.width, images.height),
        ));
    }
    let views = [
        images.normal_material,
        images.tangent,
        images.position,
        images.radiance,
    ];
    if views.contains(&vk::ImageView::null()) {
        return Err(Error::invalid("G-buffer", "a null image view"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::shade::shade_asg;
    use crate::render::trace::{intersect, CameraBasis};

    fn f32x4(v: Vec3<f64>, w: f32) -> [f32; 4] {
        [v.x as f32, v.y as f32, v.z as f32, w]
    }

    /// The ray tracer as one producer of a G-buffer: the main job's scene, its hits written as
    /// f32 texels and shaded by `shade_gbuffer`, gives what the ray tracer's shading
    /// (`shade_asg` at the hit, as `render_cpu`) gives, up to the texels' rounding.
    #[test]
    fn ray_traced_hits_as_texels_shade_as_the_ray_tracer() {
        let scene = Scene::default_scene(72, 24);
        let prepared = crate::render::prepare(&scene).unwrap();
        let sgs = [
            RgbSg::new(Vec3::new(0.0, 0.0, 1.0), 2.0, [1.0, 1.2, 1.5]).unwrap(),
            RgbSg::new(Vec3::new(0.6, -0.48, 0.64), 300.0, [50.0, 45.0, 40.0]).unwrap(),
        ];
        let cam = CameraBasis::new(&scene.camera);
        let eye = [cam.eye.x as f32, cam.eye.y as f32, cam.eye.z as f32];
        let (mut worst, mut hits, mut max) = (0.0f64, 0, 0.0f64);
        let mut pairs = Vec::new();
        for y in 0..24 {
            for x in 0..72 {
                let dir = cam.ray(x as f64 + 0.5, y as f64 + 0.5);
                let Some(hit) = intersect(&scene, cam.eye, dir) else {
                    continue;
                };
                hits += 1;
                let want = shade_asg(
                    &hit.frame,
                    -dir,
                    &prepared[hit.material],
                    &sgs,
                    &[],
                    WarpMethod::Full,
                );
                let f = &hit.frame;
                let got = shade_gbuffer(
                    f32x4(f.z(), hit.material as f32),
                    f32x4(f.x(), 0.0),
                    f32x4(hit.point, 1.0),
                    eye,
                    &prepared,
                    &Shading::new(ShadingMethod::Paper, &sgs, &[]),
                )
                .unwrap();
                assert_eq!(got[3], 1.0);
                max = want.iter().fold(max, |m, &v| m.max(v));
                pairs.push((want, got, f.z().dot(-dir)));
            }
        }
        for (want, got, no) in pairs {
            for k in 0..3 {
                if no >= 0.05 && want[k] > 1e-3 * max {
                    worst = worst.max((got[k] - want[k]).abs() / want[k]);
                }
            }
        }
        eprintln!("{hits} hits, worst relative difference {worst:.3e}");
        assert!(hits > 200);
        // Measured 7.7e-7 (lit channels, n·o ≥ 0.05): the f32 rounding of the texels and the
        // eye, seen through lobes up to n_u = 20000. Non-zero: the texels are rounded.
        assert!(worst <= 3e-6 && worst > 0.0, "{worst:e}");
    }

    #[test]
    fn texels_without_a_surface_or_material_are_flagged() {
        let prepared = crate::render::prepare(&Scene::default_scene(1, 1)).unwrap();
        let n = [0.0, 0.0, 1.0];
        let shade = |w: f32| {
            shade_gbuffer(
                [n[0], n[1], n[2], w],
                [1.0, 0.0, 0.0, 0.0],
                [0.0; 4],
                [0.0, 0.0, 5.0],
                &prepared,
                &Shading::new(ShadingMethod::Paper, &[], &[]),
            )
            .unwrap()
        };
        assert_eq!(shade(-1.0), [0.0; 4]);
        assert_eq!(shade(f32::NAN), [0.0; 4]);
        assert_eq!(shade(3.0), [0.0, 0.0, 0.0, -1.0]);
        assert_eq!(shade(2.0)[3], 1.0);
    }
}

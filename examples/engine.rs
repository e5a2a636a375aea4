//! A headless raster engine that shades its frame with the library (`asg::render::gbuffer`).
//!
//! The host (instance, device, queue, pool, fence and the validation messenger: the embedding
//! example's `Host`, `examples/embed.rs`) owns every image, pipeline and command buffer below;
//! the library's context is imported from its device. Once, at start: meshes generated in code
//! (a UV sphere, a torus, a ground plane) in host-visible vertex and index buffers, the G-buffer
//! render pass and graphics pipeline (`glsl/engine_gbuffer.vert/.frag`), the tonemap render pass
//! and pipeline (`glsl/engine_fullscreen.vert`, `glsl/engine_tonemap.frag`), a timestamp query
//! pool, one command buffer, the images, and the library's [`GbufferPass`]. Per frame, one
//! command buffer, re-recorded (nothing is created):
//!
//! 1. the G-buffer render pass: normal + material, tangent and world position into three
//!    `RGBA32F` attachments with a depth buffer, `finalLayout = GENERAL`, a subpass dependency to
//!    `COMPUTE_SHADER` / `SHADER_READ` (and `TRANSFER_READ`, for the readback);
//! 2. a barrier on the radiance image (last frame's tonemap and copy → `COMPUTE_SHADER` /
//!    `SHADER_WRITE`, `GENERAL`), then the library's [`GbufferPass::record`];
//! 3. a barrier `COMPUTE_SHADER` / `SHADER_WRITE` → `FRAGMENT_SHADER` / `SHADER_READ` and
//!    `TRANSFER_READ`, then the tonemap render pass (the radiance as a storage image, an
//!    `RGBA8` attachment);
//! 4. the forward path: the sphere drawn again with a fragment shader that includes the
//!    library's GLSL (`glsl/engine_forward.frag`: `shading.glsl` and `gbuffer.glsl`, with the
//!    pass's tables bound and its specialization constants), into its own attachment;
//! 5. copies of the G-buffer, the radiance, the tonemapped image and the forward path's image
//!    into host-visible buffers, and a barrier to `HOST_READ`.
//!
//! The camera orbits; between frames 1 and 2 (same camera) the directional light moves, the SG
//! sun is "refitted" (moved) and the sphere's material is edited, through the pass's
//! `update_lights` / `update_materials`: the count of pipelines the pass created stays 1.
//! Optionally the G-buffer is re-created at another size before the last frame (`rebind`).
//!
//! After each frame the host reads the G-buffer back and shades it on the CPU
//! ([`asg::render::gbuffer::shade_gbuffer`], f64, the twin of the GLSL) to compare with the
//! device's radiance, checks the tonemap against `asg::render::envmap::tonemap_u8` and the forward
//! path against the compute pass on the pixels both shade. The last
//! frame is written as PNG (the device's tonemap) and EXR (the radiance).
//!
//! `cargo run --release --example engine [-- --size 1920x1080 --frames 4 --method cubature --out DIR]`
//! (`-- --help` lists every option);
//! `tests/engine.rs` runs [`run`] with validation and synchronization validation on.

use std::path::{Path, PathBuf};

use anyhow::{ensure, Context as _, Result};
use asg::gpu::ash::vk;
use asg::gpu::{shaders, Context, ImportOptions};
use asg::math::warp::WarpMethod;
use asg::render::envmap::tonemap_u8;
use asg::render::gbuffer::{shade_gbuffer, GbufferImages, GbufferPass, GBUFFER_FORMAT};
use asg::render::image::Image;
use asg::render::material::Prepared;
use asg::render::method::{Shading, ShadingMethod};
use asg::render::scene::{Light, Material, Ndf};
use asg::render::sgfit::RgbSg;
use glam::{Mat4, Vec3 as V3};

#[allow(dead_code)] // only the host is used here
#[path = "embed.rs"]
mod embed;
use embed::Host;
pub use embed::NoDevice;

/// What [`run`] renders.
#[derive(Clone, Debug)]
pub struct Options {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Frames rendered (the light and material update happens before frame 2 when there are
    /// at least 3).
    pub frames: usize,
    /// Re-create the G-buffer at this size before the last frame (`GbufferPass::rebind`).
    pub resize_last: Option<(u32, u32)>,
    /// Limit the shading pass's tiles to this many pixels per axis (`u32::MAX`: the device's).
    pub max_tile: u32,
    /// Tonemap exposure in stops.
    pub exposure: f32,
    /// Where the last frame's `engine.png` and `engine.exr` go (`None`: not written).
    pub out_dir: Option<PathBuf>,
    /// Also time the ray-traced kernel (`render_gpu`) on the main job's scene at the same size,
    /// on the same device, after the frames.
    pub ray_traced_baseline: bool,
    /// The forward path's fragment shader (SPIR-V), `None`: `glsl/engine_forward.frag` as
    /// build.rs compiled it. Another must have its interface: the inputs of
    /// `glsl/engine_gbuffer.vert`, the push block `Draw` (`ForwardPush`), the library's tables at
    /// bindings 0-2 of set 0, one `vec4` output whose alpha is 1 where it shades
    /// (`tests/glsl_library.rs` compiles one at test time).
    pub forward_frag: Option<Vec<u32>>,
    /// The shading method of the pass (and of the forward path, which takes its
    /// specialization); another than [`ShadingMethod::ENGINE`] builds a second pipeline after
    /// `GbufferPass::new`.
    pub method: ShadingMethod,
    /// Every this many frames after [`UPDATE_FRAME`] the lights and materials change again
    /// (the sun, the directional light and the sphere's specular colour and roughness move with
    /// the frame, [`varied`]) through the pass's updates; 0: only the update before
    /// [`UPDATE_FRAME`].
    pub vary_every: usize,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            width: 256,
            height: 192,
            frames: 4,
            resize_last: None,
            max_tile: u32::MAX,
            exposure: 0.0,
            out_dir: None,
            ray_traced_baseline: false,
            forward_frag: None,
            method: ShadingMethod::ENGINE,
            vary_every: 0,
        }
    }
}

/// Frames after which the library's usage and the resident memory are taken as warmed up
/// (the "over time" line of `main`, `tests/engine.rs`).
pub const WARM_UP: usize = 10;

/// The frame the light and the material are updated before (its camera is the previous one's).
pub const UPDATE_FRAME: usize = 2;

/// What one frame showed.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Its size.
    pub size: (u32, u32),
    /// Covered pixels (G-buffer material index ≥ 0).
    pub covered: usize,
    /// The device's radiance against the CPU shading of the read-back G-buffer.
    pub parity: Parity,
    /// The relative error (non-grazing, lit) against the CPU shading with the previous frame's lights and
    /// materials (only for the frame after an update).
    pub stale_parity: Option<f64>,
    /// True when the G-buffer read back equals the previous frame's bit for bit.
    pub gbuffer_as_before: bool,
    /// Tonemapped 8-bit values more than 1 away from `tonemap_u8` of the radiance.
    pub tonemap_mismatches: usize,
    /// The forward path against the library's pass.
    pub forward: Forward,
    /// Pipelines the shading pass had created after this frame.
    pub pipelines_created: u32,
    /// Device time of the frame and of its shading pass alone, ms (by timestamps, where the
    /// queue has them).
    pub device_ms: Option<(f64, f64)>,
    /// The library context's [`asg::gpu::Usage`] after this frame.
    pub usage: asg::gpu::Usage,
    /// The process's resident memory in bytes after this frame (`None` without
    /// `/proc/self/statm`).
    pub resident: Option<u64>,
}

/// The process's resident memory in bytes (`/proc/self/statm`), `None` where there is none.
pub fn resident() -> Option<u64> {
    let statm = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: u64 = statm.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * 4096)
}

/// What [`run`] did and saw.
#[derive(Clone, Debug)]
pub struct Summary {
    /// The device's name.
    pub device: String,
    /// Whether the host's instance had the validation layer on.
    pub validation: bool,
    /// Every validation message, destruction included.
    pub validation_messages: Vec<String>,
    /// Each frame.
    pub frames: Vec<Frame>,
    /// Median over the frames of a frame's device time (G-buffer, shading, tonemap; not the
    /// readback copies), ms. The median, not the mean: a frame after a new pipeline can carry a
    /// driver's deferred shader compilation (lavapipe's first dispatch of a pipeline does).
    pub frame_ms: Option<f64>,
    /// Median over the frames of the shading pass's device time, ms.
    pub shade_ms: Option<f64>,
    /// Mean host wall time of a frame from `vkQueueSubmit` to the fence (readback copies
    /// included), ms.
    pub frame_wall_ms: f64,
    /// The first frame's radiance (RGBA, row-major).
    pub first_radiance: Vec<[f32; 4]>,
    /// The last frame's radiance.
    pub radiance: Vec<[f32; 4]>,
    /// The shading pass's tile size `[x, y]` in pixels.
    pub tile: [u32; 2],
    /// The errors of two updates with bad data tried before the real update (17 lights, more
    /// than the kernel holds; an empty material table), with the pass's pipeline count after
    /// them.
    pub rejected: Vec<(asg::Error, u32)>,
    /// Pixels/s of the ray-traced kernel on the main job's scene, when asked for: by its device
    /// timestamps and by host wall time of the blocking call.
    pub ray_traced_pixels_per_s: Option<(Option<f64>, f64)>,
}

impl Summary {
    /// The worst parity over the frames (lit, non-grazing channels).
    pub fn parity(&self) -> f64 {
        self.frames.iter().map(|f| f.parity.rel).fold(0.0, f64::max)
    }
    /// The worst parity of grazing pixels over the frames.
    pub fn parity_grazing(&self) -> f64 {
        self.frames
            .iter()
            .map(|f| f.parity.rel_grazing)
            .fold(0.0, f64::max)
    }
}

/// The lights and materials of a frame, as the CPU twin takes them.
#[derive(Clone, Debug)]
struct Inputs {
    prepared: Vec<Prepared>,
    sgs: Vec<RgbSg>,
    lights: Vec<Light>,
}

const WARP: WarpMethod = WarpMethod::Full;

fn material(
    diffuse: [f64; 3],
    specular: [f64; 3],
    ndf: Ndf,
    fresnel: Option<[f64; 3]>,
) -> Material {
    Material {
        diffuse,
        specular,
        ndf,
        fresnel,
        shadowing: true,
    }
}

fn sg(axis: [f64; 3], nu: f64, c: [f64; 3]) -> Result<RgbSg> {
    Ok(RgbSg::new(asg::Vec3::from_array(axis).normalize(), nu, c)?)
}

/// The frame's lighting before (`updated = false`) and after the update: a sky, a ground
/// bounce and a sun as SG lobes, one directional light; ground, sphere and torus materials.
fn inputs(updated: bool) -> Result<Inputs> {
    let (sun, light_dir, sphere_spec) = if updated {
        ([-0.6, 0.5, 0.45], [0.7, 0.5, 0.6], [0.3, 0.9, 0.5])
    } else {
        ([0.5, 0.3, 0.8], [-0.4, 0.6, 0.7], [0.95, 0.64, 0.54])
    };
    let materials = [
        material(
            [0.35, 0.33, 0.3],
            [0.3, 0.3, 0.3],
            Ndf::Beckmann { ax: 0.35, ay: 0.35 },
            None,
        ),
        material(
            [0.05, 0.05, 0.05],
            sphere_spec,
            Ndf::Ggx { ax: 0.12, ay: 0.4 },
            Some([0.9, 0.7, 0.5]),
        ),
        material(
            [0.1, 0.02, 0.02],
            [1.0, 1.0, 1.0],
            Ndf::AshikhminShirley {
                nu: 100.0,
                nv: 800.0,
            },
            Some([0.04, 0.04, 0.04]),
        ),
    ];
    Ok(Inputs {
        prepared: materials
            .iter()
            .map(Prepared::new)
            .collect::<asg::Result<_>>()?,
        sgs: vec![
            sg([0.0, 0.0, 1.0], 1.5, [0.5, 0.7, 1.1])?,
            sg([0.0, 0.0, -1.0], 1.0, [0.25, 0.2, 0.15])?,
            sg(sun, 200.0, [60.0, 54.0, 45.0])?,
        ],
        lights: vec![Light {
            direction: light_dir,
            radiance: [1.5, 1.4, 1.2],
        }],
    })
}

/// The inputs after the update of frame `k` ([`Options::vary_every`]): those of
/// `inputs(true)` with the sun and the directional light turned about the vertical by an angle
/// that grows with `k`, the sphere's specular colour and its GGX roughness moved with it (the
/// same features: the pipeline stays).
fn varied(k: usize) -> Result<Inputs> {
    let mut v = inputs(true)?;
    let a = 0.37 * k as f64;
    let turn = |d: [f64; 3]| {
        [
            d[0] * a.cos() - d[1] * a.sin(),
            d[0] * a.sin() + d[1] * a.cos(),
            d[2],
        ]
    };
    v.sgs[2] = sg(turn([-0.6, 0.5, 0.45]), 200.0, [60.0, 54.0, 45.0])?;
    v.lights[0].direction = turn(v.lights[0].direction);
    let t = 0.5 + 0.5 * (0.71 * k as f64).sin();
    v.prepared[1] = Prepared::new(&material(
        [0.05, 0.05, 0.05],
        [0.3 + 0.6 * t, 0.9 - 0.5 * t, 0.5],
        Ndf::Ggx {
            ax: 0.08 + 0.2 * t,
            ay: 0.4 - 0.2 * t,
        },
        Some([0.9, 0.7, 0.5]),
    ))?;
    Ok(v)
}

/// The eye of frame `k`: an orbit around the scene, frame [`UPDATE_FRAME`] repeating the one
/// before it.
fn eye(k: usize) -> V3 {
    let step = if k >= UPDATE_FRAME { k - 1 } else { k } as f32;
    let a = -1.9 + 0.3 * step;
    V3::new(6.5 * a.cos(), 6.5 * a.sin(), 2.6)
}

/// The view-projection matrix (Vulkan clip space: y down, depth 0..1) of a camera at `eye`.
fn view_proj(eye: V3, width: u32, height: u32) -> Mat4 {
    let view = Mat4::look_at_rh(eye, V3::new(0.8, 0.0, 0.6), V3::Z);
    let mut proj =
        Mat4::perspective_rh(40f32.to_radians(), width as f32 / height as f32, 0.1, 100.0);
    proj.y_axis.y = -proj.y_axis.y;
    proj * view
}

// ---------------------------------------------------------------------------------------------
// Meshes: interleaved (position, normal, tangent), world space.

type Vertex = [f32; 9];

/// One draw: a range of the index buffer and its material.
#[derive(Clone, Copy, Debug)]
struct Draw {
    first_index: u32,
    index_count: u32,
    material: u32,
}

/// A `(nu + 1) × (nv + 1)` grid of vertices from `f(u, v) = (position, normal, tangent)`,
/// `u, v ∈ [0, 1]`, as triangles.
fn grid(
    nu: u32,
    nv: u32,
    f: impl Fn(f32, f32) -> (V3, V3, V3),
    verts: &mut Vec<Vertex>,
    indices: &mut Vec<u32>,
) {
    let base = verts.len() as u32;
    for j in 0..=nv {
        for i in 0..=nu {
            let (p, n, t) = f(i as f32 / nu as f32, j as f32 / nv as f32);
            verts.push([p.x, p.y, p.z, n.x, n.y, n.z, t.x, t.y, t.z]);
        }
    }
    for j in 0..nv {
        for i in 0..nu {
            let a = base + j * (nu + 1) + i;
            let b = a + nu + 1;
            indices.extend_from_slice(&[a, b, a + 1, a + 1, b, b + 1]);
        }
    }
}

/// The ground plane (material 0), a UV sphere (1) and a torus (2).
fn meshes() -> (Vec<Vertex>, Vec<u32>, Vec<Draw>) {
    use std::f32::consts::{PI, TAU};
    let (mut verts, mut indices, mut draws) = (Vec::new(), Vec::new(), Vec::new());
    // One draw of `material` per mesh, each a `grid` of `nu × nv` quads.
    let mut add = |material, nu, nv, f: &dyn Fn(f32, f32) -> (V3, V3, V3)| {
        let first_index = indices.len() as u32;
        grid(nu, nv, f, &mut verts, &mut indices);
        draws.push(Draw {
            first_index,
            index_count: indices.len() as u32 - first_index,
            material,
        });
    };
    add(0, 1, 1, &|u, w| {
        (V3::new(16.0 * u - 8.0, 16.0 * w - 8.0, 0.0), V3::Z, V3::X)
    });
    add(1, 64, 32, &|u, w| {
        let (phi, theta) = (TAU * u, PI * w);
        let n = V3::new(
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            theta.cos(),
        );
        let t = V3::new(-phi.sin(), phi.cos(), 0.0);
        (V3::new(0.0, 0.0, 1.0) + n, n, t)
    });
    add(2, 64, 24, &|u, w| {
        let (a, b) = (TAU * u, TAU * w);
        let radial = V3::new(a.cos(), a.sin(), 0.0);
        let n = radial * b.cos() + V3::Z * b.sin();
        let t = V3::new(-a.sin(), a.cos(), 0.0);
        (V3::new(2.4, 1.2, 0.35) + radial * 0.8 + n * 0.35, n, t)
    });
    (verts, indices, draws)
}

// ---------------------------------------------------------------------------------------------
// The engine's Vulkan objects.

/// Every object the engine creates, destroyed in `Drop` (kinds in dependency order).
struct Objects {
    device: ash::Device,
    memory_props: vk::PhysicalDeviceMemoryProperties,
    framebuffers: Vec<vk::Framebuffer>,
    pipelines: Vec<vk::Pipeline>,
    views: Vec<vk::ImageView>,
    backed: Vec<(Backed, vk::DeviceMemory)>,
    pipeline_layouts: Vec<vk::PipelineLayout>,
    set_layouts: Vec<vk::DescriptorSetLayout>,
    descriptor_pools: Vec<vk::DescriptorPool>,
    render_passes: Vec<vk::RenderPass>,
    query_pools: Vec<vk::QueryPool>,
}

/// An object the engine backs with memory of its own: an image or a buffer.
#[derive(Clone, Copy)]
enum Backed {
    Image(vk::Image),
    Buffer(vk::Buffer),
}

impl Backed {
    /// # Safety
    /// The object is alive on `d`.
    unsafe fn requirements(self, d: &ash::Device) -> vk::MemoryRequirements {
        // SAFETY: the caller's contract.
        unsafe {
            match self {
                Self::Image(i) => d.get_image_memory_requirements(i),
                Self::Buffer(b) => d.get_buffer_memory_requirements(b),
            }
        }
    }

    /// # Safety
    /// The object is alive on `d` and has no memory yet; `memory` fits its requirements.
    unsafe fn bind(self, d: &ash::Device, memory: vk::DeviceMemory) -> ash::prelude::VkResult<()> {
        // SAFETY: the caller's contract.
        unsafe {
            match self {
                Self::Image(i) => d.bind_image_memory(i, memory, 0),
                Self::Buffer(b) => d.bind_buffer_memory(b, memory, 0),
            }
        }
    }

    /// # Safety
    /// The object is alive on `d` and no longer used.
    unsafe fn destroy(self, d: &ash::Device) {
        // SAFETY: the caller's contract.
        unsafe {
            match self {
                Self::Image(i) => d.destroy_image(i, None),
                Self::Buffer(b) => d.destroy_buffer(b, None),
            }
        }
    }
}

/// Calls `f` on each of `objects` (here: one of the device's `destroy_*` functions).
fn each<T: Copy>(objects: &[T], f: impl FnMut(T)) {
    objects.iter().copied().for_each(f);
}

impl Drop for Objects {
    fn drop(&mut self) {
        let d = &self.device;
        // SAFETY: created on this device by the engine; the callers drop this only after the
        // fence wait of the last frame that used them (or before any submission).
        unsafe {
            // One line per kind of object, users before what they use.
            each(&self.framebuffers, |f| d.destroy_framebuffer(f, None));
            each(&self.pipelines, |p| d.destroy_pipeline(p, None));
            each(&self.views, |v| d.destroy_image_view(v, None));
            for &(o, m) in &self.backed {
                o.destroy(d);
                d.free_memory(m, None);
            }
            each(&self.pipeline_layouts, |l| {
                d.destroy_pipeline_layout(l, None)
            });
            each(&self.set_layouts, |l| {
                d.destroy_descriptor_set_layout(l, None)
            });
            each(&self.descriptor_pools, |p| {
                d.destroy_descriptor_pool(p, None)
            });
            each(&self.render_passes, |r| d.destroy_render_pass(r, None));
            each(&self.query_pools, |q| d.destroy_query_pool(q, None));
        }
    }
}

impl Objects {
    fn new(host: &Host) -> Self {
        Self {
            device: host.device.clone(),
            memory_props: host.picked.memory_props,
            framebuffers: Vec::new(),
            pipelines: Vec::new(),
            views: Vec::new(),
            backed: Vec::new(),
            pipeline_layouts: Vec::new(),
            set_layouts: Vec::new(),
            descriptor_pools: Vec::new(),
            render_passes: Vec::new(),
            query_pools: Vec::new(),
        }
    }

    /// Memory of a type in `bits` with `want`, for `req`.
    fn memory(
        &self,
        req: vk::MemoryRequirements,
        want: vk::MemoryPropertyFlags,
    ) -> Result<vk::DeviceMemory> {
        let mp = &self.memory_props;
        let index = (0..mp.memory_type_count)
            .find(|&i| {
                req.memory_type_bits & (1 << i) != 0
                    && mp.memory_types[i as usize].property_flags.contains(want)
            })
            .with_context(|| format!("no memory type with {want:?}"))?;
        let info = vk::MemoryAllocateInfo::default()
            .allocation_size(req.size)
            .memory_type_index(index);
        // SAFETY: valid device and allocation info; freed in Drop (its owner is pushed next).
        Ok(unsafe { self.device.allocate_memory(&info, None) }?)
    }

    /// Memory with `want` for the new `object`, bound to it; both are registered for Drop (the
    /// object is destroyed here if no memory is found).
    ///
    /// # Safety
    /// `object` was just created on this device and has no owner yet.
    unsafe fn back(
        &mut self,
        object: Backed,
        want: vk::MemoryPropertyFlags,
    ) -> Result<vk::DeviceMemory> {
        let d = self.device.clone();
        // SAFETY: `object` is alive and unowned (the caller's contract); once it is registered
        // with its memory, Drop destroys both.
        unsafe {
            let memory = self
                .memory(object.requirements(&d), want)
                .inspect_err(|_| object.destroy(&d))?;
            self.backed.push((object, memory));
            object.bind(&d, memory)?;
            Ok(memory)
        }
    }

    /// A `width × height` 2-D image of `format` in device-local memory, with a view (of the
    /// depth aspect for [`DEPTH_FORMAT`], else of colour).
    fn image(
        &mut self,
        width: u32,
        height: u32,
        format: vk::Format,
        usage: vk::ImageUsageFlags,
    ) -> Result<(vk::Image, vk::ImageView)> {
        let aspect = if format == DEPTH_FORMAT {
            vk::ImageAspectFlags::DEPTH
        } else {
            vk::ImageAspectFlags::COLOR
        };
        let d = self.device.clone();
        let info = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_2D)
            .format(format)
            .extent(vk::Extent3D {
                width,
                height,
                depth: 1,
            })
            .mip_levels(1)
            .array_layers(1)
            .samples(vk::SampleCountFlags::TYPE_1)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        // SAFETY: valid device and create infos; every object is registered for Drop.
        unsafe {
            let image = d.create_image(&info, None)?;
            self.back(Backed::Image(image), vk::MemoryPropertyFlags::DEVICE_LOCAL)?;
            let view = d.create_image_view(
                &vk::ImageViewCreateInfo::default()
                    .image(image)
                    .view_type(vk::ImageViewType::TYPE_2D)
                    .format(format)
                    .subresource_range(subresource(aspect)),
                None,
            )?;
            self.views.push(view);
            Ok((image, view))
        }
    }

    /// A host-visible, coherent buffer of `size` bytes, mapped.
    fn buffer(&mut self, size: u64, usage: vk::BufferUsageFlags) -> Result<(vk::Buffer, *mut u8)> {
        let d = self.device.clone();
        let info = vk::BufferCreateInfo::default()
            .size(size)
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: as for `image`; the mapping lives as long as the memory.
        unsafe {
            let buffer = d.create_buffer(&info, None)?;
            let host =
                vk::MemoryPropertyFlags::HOST_VISIBLE | vk::MemoryPropertyFlags::HOST_COHERENT;
            let memory = self.back(Backed::Buffer(buffer), host)?;
            let p = d.map_memory(memory, 0, vk::WHOLE_SIZE, vk::MemoryMapFlags::empty())?;
            Ok((buffer, p.cast()))
        }
    }

    /// A shader module (destroyed by the caller once its pipeline exists).
    fn module(&self, spirv: &[u32]) -> Result<vk::ShaderModule> {
        // SAFETY: complete SPIR-V from build.rs.
        Ok(unsafe {
            self.device
                .create_shader_module(&vk::ShaderModuleCreateInfo::default().code(spirv), None)
        }?)
    }

    /// A render pass of one subpass writing `colors` colour attachments (the first ones of
    /// `attachments`) and, with `depth`, the depth attachment after them, with the external
    /// dependencies `deps`.
    fn render_pass(
        &mut self,
        attachments: &[vk::AttachmentDescription],
        colors: u32,
        depth: bool,
        deps: &[vk::SubpassDependency],
    ) -> Result<vk::RenderPass> {
        let color_refs: Vec<_> = (0..colors)
            .map(|a| vk::AttachmentReference {
                attachment: a,
                layout: vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
            })
            .collect();
        let depth_ref = vk::AttachmentReference {
            attachment: colors,
            layout: vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
        };
        let mut subpass = vk::SubpassDescription::default()
            .pipeline_bind_point(vk::PipelineBindPoint::GRAPHICS)
            .color_attachments(&color_refs);
        if depth {
            subpass = subpass.depth_stencil_attachment(&depth_ref);
        }
        let subpasses = [subpass];
        let info = vk::RenderPassCreateInfo::default()
            .attachments(attachments)
            .subpasses(&subpasses)
            .dependencies(deps);
        // SAFETY: valid device and create info; registered for Drop.
        let render_pass = unsafe { self.device.create_render_pass(&info, None) }?;
        self.render_passes.push(render_pass);
        Ok(render_pass)
    }

    /// A descriptor set layout of `count` bindings `0..count` of `ty`, read by the fragment
    /// stage.
    fn set_layout(
        &mut self,
        ty: vk::DescriptorType,
        count: u32,
    ) -> Result<vk::DescriptorSetLayout> {
        let bindings: Vec<_> = (0..count)
            .map(|b| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(b)
                    .descriptor_type(ty)
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::FRAGMENT)
            })
            .collect();
        // SAFETY: valid device and create info; registered for Drop.
        let layout = unsafe {
            self.device.create_descriptor_set_layout(
                &vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings),
                None,
            )
        }?;
        self.set_layouts.push(layout);
        Ok(layout)
    }

    /// A pipeline layout of `sets` with one push-constant block of `push_size` bytes for
    /// `push_stages`.
    fn pipeline_layout(
        &mut self,
        sets: &[vk::DescriptorSetLayout],
        push_stages: vk::ShaderStageFlags,
        push_size: usize,
    ) -> Result<vk::PipelineLayout> {
        let push = [vk::PushConstantRange::default()
            .stage_flags(push_stages)
            .size(push_size as u32)];
        // SAFETY: valid device and create info; registered for Drop.
        let layout = unsafe {
            self.device.create_pipeline_layout(
                &vk::PipelineLayoutCreateInfo::default()
                    .set_layouts(sets)
                    .push_constant_ranges(&push),
                None,
            )
        }?;
        self.pipeline_layouts.push(layout);
        Ok(layout)
    }

    /// One set of `layout` from `pool` (which must have room for it; freed with the pool).
    fn allocate_set(
        &self,
        pool: vk::DescriptorPool,
        layout: vk::DescriptorSetLayout,
    ) -> Result<vk::DescriptorSet> {
        let layouts = [layout];
        // SAFETY: valid device, pool and layout.
        Ok(unsafe {
            self.device.allocate_descriptor_sets(
                &vk::DescriptorSetAllocateInfo::default()
                    .descriptor_pool(pool)
                    .set_layouts(&layouts),
            )
        }?[0])
    }
}

fn subresource(aspect: vk::ImageAspectFlags) -> vk::ImageSubresourceRange {
    vk::ImageSubresourceRange {
        aspect_mask: aspect,
        base_mip_level: 0,
        level_count: 1,
        base_array_layer: 0,
        layer_count: 1,
    }
}

/// Copies `data` into a mapped buffer.
fn put<T: bytemuck::Pod>(dst: *mut u8, data: &[T]) {
    let bytes: &[u8] = bytemuck::cast_slice(data);
    // SAFETY: `dst` maps a buffer of at least this size (created for it), coherent, not in use.
    unsafe { std::ptr::copy_nonoverlapping(bytes.as_ptr(), dst, bytes.len()) };
}

/// Reads `count` elements from a mapped buffer (after the frame's `HOST_READ` barrier and fence).
fn get<T: bytemuck::Pod>(src: *const u8, count: usize) -> Vec<T> {
    let mut out = vec![T::zeroed(); count];
    let bytes: &mut [u8] = bytemuck::cast_slice_mut(&mut out);
    // SAFETY: the mapping holds `count` elements written by the device and made visible.
    unsafe { std::ptr::copy_nonoverlapping(src, bytes.as_mut_ptr(), bytes.len()) };
    out
}

const LDR_FORMAT: vk::Format = vk::Format::R8G8B8A8_UNORM;
const DEPTH_FORMAT: vk::Format = vk::Format::D32_SFLOAT;
const GBUFFER_LAYERS: usize = 3;

/// The size-dependent objects: G-buffer, depth, radiance and tonemap images, framebuffers and
/// readback buffers (re-created on resize).
struct Targets {
    width: u32,
    height: u32,
    gbuffer: [(vk::Image, vk::ImageView); GBUFFER_LAYERS],
    radiance: (vk::Image, vk::ImageView),
    ldr: vk::Image,
    gbuffer_fb: vk::Framebuffer,
    tonemap_fb: vk::Framebuffer,
    forward: vk::Image,
    forward_fb: vk::Framebuffer,
    /// Readback: the three G-buffer layers, the radiance (RGBA32F), the tonemap (RGBA8), the
    /// forward path's radiance (RGBA32F).
    readback: [(vk::Buffer, *mut u8); 6],
    /// Owns (and destroys) everything above.
    _objects: Objects,
}

impl Targets {
    fn new(host: &Host, passes: &Passes, width: u32, height: u32) -> Result<Self> {
        let mut o = Objects::new(host);
        let src = vk::ImageUsageFlags::TRANSFER_SRC;
        let storage = vk::ImageUsageFlags::STORAGE | src;
        let attachment = vk::ImageUsageFlags::COLOR_ATTACHMENT | src;
        let g_usage = attachment | storage;
        let gbuffer = [
            o.image(width, height, GBUFFER_FORMAT, g_usage)?,
            o.image(width, height, GBUFFER_FORMAT, g_usage)?,
            o.image(width, height, GBUFFER_FORMAT, g_usage)?,
        ];
        let depth_usage = vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT;
        let depth = o.image(width, height, DEPTH_FORMAT, depth_usage)?;
        let radiance = o.image(width, height, GBUFFER_FORMAT, storage)?;
        let ldr = o.image(width, height, LDR_FORMAT, attachment)?;
        let fb = |o: &mut Objects, rp, views: &[vk::ImageView]| -> Result<vk::Framebuffer> {
            let info = vk::FramebufferCreateInfo::default()
                .render_pass(rp)
                .attachments(views)
                .width(width)
                .height(height)
                .layers(1);
            // SAFETY: views of this size, compatible with the render pass.
            let f = unsafe { o.device.create_framebuffer(&info, None) }?;
            o.framebuffers.push(f);
            Ok(f)
        };
        let gbuffer_fb = fb(
            &mut o,
            passes.gbuffer_rp,
            &[gbuffer[0].1, gbuffer[1].1, gbuffer[2].1, depth.1],
        )?;
        let tonemap_fb = fb(&mut o, passes.tonemap_rp, &[ldr.1])?;
        let forward = o.image(width, height, GBUFFER_FORMAT, attachment)?;
        let forward_fb = fb(&mut o, passes.forward_rp, &[forward.1, depth.1])?;
        let px = u64::from(width) * u64::from(height);
        let dst = vk::BufferUsageFlags::TRANSFER_DST;
        let readback = [
            o.buffer(px * 16, dst)?,
            o.buffer(px * 16, dst)?,
            o.buffer(px * 16, dst)?,
            o.buffer(px * 16, dst)?,
            o.buffer(px * 4, dst)?,
            o.buffer(px * 16, dst)?,
        ];
        Ok(Self {
            width,
            height,
            gbuffer,
            radiance,
            ldr: ldr.0,
            gbuffer_fb,
            tonemap_fb,
            forward: forward.0,
            forward_fb,
            readback,
            _objects: o,
        })
    }

    fn images(&self) -> GbufferImages {
        GbufferImages {
            normal_material: self.gbuffer[0].1,
            tangent: self.gbuffer[1].1,
            position: self.gbuffer[2].1,
            radiance: self.radiance.1,
            width: self.width,
            height: self.height,
        }
    }

    fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }
}

/// The size-independent objects: render passes, pipelines, the tonemap's descriptor set, the
/// meshes and the timestamp queries.
struct Passes {
    gbuffer_rp: vk::RenderPass,
    gbuffer_layout: vk::PipelineLayout,
    gbuffer_pipeline: vk::Pipeline,
    tonemap_rp: vk::RenderPass,
    tonemap_layout: vk::PipelineLayout,
    tonemap_pipeline: vk::Pipeline,
    tonemap_set: vk::DescriptorSet,
    /// The forward path: a render pass of one RGBA32F attachment and depth, the library's tables
    /// bound as storage buffers, and the pipeline (built by `bind_tables`, with the pass's
    /// specialization constants).
    forward_rp: vk::RenderPass,
    forward_layout: vk::PipelineLayout,
    forward_set: vk::DescriptorSet,
    forward_pipeline: vk::Pipeline,
    vertices: vk::Buffer,
    indices: vk::Buffer,
    draws: Vec<Draw>,
    queries: vk::QueryPool,
    objects: Objects,
}

/// The G-buffer pass's push constants (`Draw` in `glsl/engine_gbuffer.*`).
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct DrawPush {
    view_proj: [f32; 16],
    material: [f32; 4],
}

/// The forward pass's push constants (`Draw` in `glsl/engine_forward.frag`).
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct ForwardPush {
    draw: DrawPush,
    eye: [f32; 4],
    info: [u32; 4],
}

/// The material the forward path shades (the sphere's).
const FORWARD_MATERIAL: u32 = 1;

fn attachment(
    format: vk::Format,
    load: vk::AttachmentLoadOp,
    store: vk::AttachmentStoreOp,
    final_layout: vk::ImageLayout,
) -> vk::AttachmentDescription {
    vk::AttachmentDescription::default()
        .format(format)
        .samples(vk::SampleCountFlags::TYPE_1)
        .load_op(load)
        .store_op(store)
        .stencil_load_op(vk::AttachmentLoadOp::DONT_CARE)
        .stencil_store_op(vk::AttachmentStoreOp::DONT_CARE)
        .initial_layout(vk::ImageLayout::UNDEFINED)
        .final_layout(final_layout)
}

/// A dependency between the subpass and `VK_SUBPASS_EXTERNAL` (`into`: external → subpass).
fn dependency(
    into: bool,
    stages: (vk::PipelineStageFlags, vk::PipelineStageFlags),
    access: (vk::AccessFlags, vk::AccessFlags),
) -> vk::SubpassDependency {
    let (src, dst) = if into {
        (vk::SUBPASS_EXTERNAL, 0)
    } else {
        (0, vk::SUBPASS_EXTERNAL)
    };
    vk::SubpassDependency {
        src_subpass: src,
        dst_subpass: dst,
        src_stage_mask: stages.0,
        dst_stage_mask: stages.1,
        src_access_mask: access.0,
        dst_access_mask: access.1,
        dependency_flags: vk::DependencyFlags::empty(),
    }
}

impl Passes {
    fn new(host: &Host) -> Result<Self> {
        use vk::{AccessFlags as A, PipelineStageFlags as S, ShaderStageFlags as Stage};
        let mut o = Objects::new(host);
        let color_out = S::COLOR_ATTACHMENT_OUTPUT;
        let fragment_tests = S::EARLY_FRAGMENT_TESTS | S::LATE_FRAGMENT_TESTS;
        let depth_attachment = attachment(
            DEPTH_FORMAT,
            vk::AttachmentLoadOp::CLEAR,
            vk::AttachmentStoreOp::DONT_CARE,
            vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
        );
        // This frame's colour and depth writes after the depth writes of `before`.
        let writes_after = |before: S| {
            dependency(
                true,
                (before | fragment_tests, color_out | fragment_tests),
                (
                    A::DEPTH_STENCIL_ATTACHMENT_WRITE,
                    A::COLOR_ATTACHMENT_WRITE
                        | A::DEPTH_STENCIL_ATTACHMENT_READ
                        | A::DEPTH_STENCIL_ATTACHMENT_WRITE,
                ),
            )
        };
        // The colour writes visible to the readback copy.
        let copied_after = dependency(
            false,
            (color_out, S::TRANSFER),
            (A::COLOR_ATTACHMENT_WRITE, A::TRANSFER_READ),
        );

        // G-buffer render pass: 3 colour attachments left in GENERAL for the library, depth.
        let mut attachments = vec![
            attachment(
                GBUFFER_FORMAT,
                vk::AttachmentLoadOp::CLEAR,
                vk::AttachmentStoreOp::STORE,
                vk::ImageLayout::GENERAL
            );
            GBUFFER_LAYERS
        ];
        attachments.push(depth_attachment);
        let gbuffer_rp = o.render_pass(
            &attachments,
            GBUFFER_LAYERS as u32,
            true,
            &[
                // Last frame's reads of the G-buffer (the library's pass, the readback copy)
                // and depth writes before this frame's writes.
                writes_after(S::COMPUTE_SHADER | S::TRANSFER),
                // The library's "before" rule: attachment writes visible to its compute reads
                // (and to the readback copy).
                dependency(
                    false,
                    (color_out, S::COMPUTE_SHADER | S::TRANSFER),
                    (A::COLOR_ATTACHMENT_WRITE, A::SHADER_READ | A::TRANSFER_READ),
                ),
            ],
        )?;

        // Tonemap render pass: one RGBA8 attachment, left for the readback copy.
        let ldr = [attachment(
            LDR_FORMAT,
            vk::AttachmentLoadOp::DONT_CARE,
            vk::AttachmentStoreOp::STORE,
            vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
        )];
        let tonemap_rp = o.render_pass(
            &ldr,
            1,
            false,
            &[
                dependency(
                    true,
                    (S::TRANSFER, color_out),
                    (A::empty(), A::COLOR_ATTACHMENT_WRITE),
                ),
                copied_after,
            ],
        )?;

        // Layouts.
        let gbuffer_layout = o.pipeline_layout(
            &[],
            Stage::VERTEX | Stage::FRAGMENT,
            std::mem::size_of::<DrawPush>(),
        )?;
        let set_layout = o.set_layout(vk::DescriptorType::STORAGE_IMAGE, 1)?;
        let tonemap_layout = o.pipeline_layout(&[set_layout], Stage::FRAGMENT, 4)?;
        let sizes = [
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::STORAGE_IMAGE,
                descriptor_count: 1,
            },
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::STORAGE_BUFFER,
                descriptor_count: 3,
            },
        ];
        // SAFETY: valid device and create info; registered for Drop.
        let pool = unsafe {
            o.device.create_descriptor_pool(
                &vk::DescriptorPoolCreateInfo::default()
                    .max_sets(2)
                    .pool_sizes(&sizes),
                None,
            )
        }?;
        o.descriptor_pools.push(pool);
        // The pool has room for this set and the forward path's.
        let tonemap_set = o.allocate_set(pool, set_layout)?;

        // The forward path: the library's three tables in set 0, the longer push block.
        let forward_set_layout = o.set_layout(vk::DescriptorType::STORAGE_BUFFER, 3)?;
        let forward_layout = o.pipeline_layout(
            &[forward_set_layout],
            Stage::VERTEX | Stage::FRAGMENT,
            std::mem::size_of::<ForwardPush>(),
        )?;
        let forward_set = o.allocate_set(pool, forward_set_layout)?;
        let forward_attachments = [
            attachment(
                GBUFFER_FORMAT,
                vk::AttachmentLoadOp::CLEAR,
                vk::AttachmentStoreOp::STORE,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
            ),
            depth_attachment,
        ];
        let forward_rp = o.render_pass(
            &forward_attachments,
            1,
            true,
            &[
                // The G-buffer pass's depth writes and last frame's copy before this pass's
                // writes.
                writes_after(S::TRANSFER),
                copied_after,
            ],
        )?;

        let gbuffer_pipeline = graphics_pipeline(
            &mut o,
            (shaders::ENGINE_GBUFFER_VERT, shaders::ENGINE_GBUFFER_FRAG),
            gbuffer_layout,
            gbuffer_rp,
            GBUFFER_LAYERS,
            true,
            None,
        )?;
        let tonemap_pipeline = graphics_pipeline(
            &mut o,
            (
                shaders::ENGINE_FULLSCREEN_VERT,
                shaders::ENGINE_TONEMAP_FRAG,
            ),
            tonemap_layout,
            tonemap_rp,
            1,
            false,
            None,
        )?;

        let (verts, indices, draws) = meshes();
        let (vertices, vp) = o.buffer(
            (verts.len() * std::mem::size_of::<Vertex>()) as u64,
            vk::BufferUsageFlags::VERTEX_BUFFER,
        )?;
        put(vp, &verts);
        let (index_buf, ip) = o.buffer(
            (indices.len() * 4) as u64,
            vk::BufferUsageFlags::INDEX_BUFFER,
        )?;
        put(ip, &indices);
        // SAFETY: valid device and create info; registered for Drop.
        let queries = unsafe {
            o.device.create_query_pool(
                &vk::QueryPoolCreateInfo::default()
                    .query_type(vk::QueryType::TIMESTAMP)
                    .query_count(4),
                None,
            )
        }?;
        o.query_pools.push(queries);
        Ok(Self {
            gbuffer_rp,
            gbuffer_layout,
            gbuffer_pipeline,
            tonemap_rp,
            tonemap_layout,
            tonemap_pipeline,
            tonemap_set,
            forward_rp,
            forward_layout,
            forward_set,
            forward_pipeline: vk::Pipeline::null(),
            vertices,
            indices: index_buf,
            draws,
            queries,
            objects: o,
        })
    }

    /// Points the forward path's set at the library's tables and builds its pipeline with the
    /// pass's specialization constants the first time (no frame may be pending).
    fn bind_tables(&mut self, pass: &GbufferPass<'_>, forward_frag: &[u32]) -> Result<()> {
        // SAFETY: the set is not in use; its bindings 0-2 are storage buffers.
        unsafe { pass.write_tables(self.forward_set, 0) };
        if self.forward_pipeline == vk::Pipeline::null() {
            self.forward_pipeline = graphics_pipeline(
                &mut self.objects,
                (shaders::ENGINE_GBUFFER_VERT, forward_frag),
                self.forward_layout,
                self.forward_rp,
                1,
                true,
                Some(&pass.specialization()),
            )?;
        }
        Ok(())
    }

    /// Points the tonemap's set at the radiance image of `t` (no frame may be pending).
    fn bind_targets(&self, t: &Targets) {
        let info = [vk::DescriptorImageInfo {
            sampler: vk::Sampler::null(),
            image_view: t.radiance.1,
            image_layout: vk::ImageLayout::GENERAL,
        }];
        let write = [vk::WriteDescriptorSet::default()
            .dst_set(self.tonemap_set)
            .dst_binding(0)
            .descriptor_type(vk::DescriptorType::STORAGE_IMAGE)
            .image_info(&info)];
        // SAFETY: the set is not in use; the view is valid.
        unsafe { self.objects.device.update_descriptor_sets(&write, &[]) };
    }
}

/// A graphics pipeline of `(vertex, fragment)` with `colors` opaque attachments; `meshes`: the
/// interleaved vertex input, back-face culling off, depth test and write on.
fn graphics_pipeline(
    o: &mut Objects,
    stages: (&[u32], &[u32]),
    layout: vk::PipelineLayout,
    render_pass: vk::RenderPass,
    colors: usize,
    meshes: bool,
    specialization: Option<&[u32]>,
) -> Result<vk::Pipeline> {
    let vert = o.module(stages.0)?;
    let frag = match o.module(stages.1) {
        Ok(m) => m,
        Err(e) => {
            // SAFETY: unused module.
            unsafe { o.device.destroy_shader_module(vert, None) };
            return Err(e);
        }
    };
    let stage_info = [
        vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::VERTEX)
            .module(vert)
            .name(c"main"),
        vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::FRAGMENT)
            .module(frag)
            .name(c"main"),
    ];
    // The fragment stage's constants, by id (as the library's kernels take them).
    let constants = specialization.unwrap_or(&[]);
    let entries: Vec<_> = (0..constants.len() as u32)
        .map(|id| vk::SpecializationMapEntry {
            constant_id: id,
            offset: 4 * id,
            size: 4,
        })
        .collect();
    let spec = vk::SpecializationInfo::default()
        .map_entries(&entries)
        .data(bytemuck::cast_slice(constants));
    let mut stage_info = stage_info;
    if specialization.is_some() {
        stage_info[1] = stage_info[1].specialization_info(&spec);
    }
    let bindings = [vk::VertexInputBindingDescription {
        binding: 0,
        stride: std::mem::size_of::<Vertex>() as u32,
        input_rate: vk::VertexInputRate::VERTEX,
    }];
    let attributes: Vec<_> = (0..3)
        .map(|k| vk::VertexInputAttributeDescription {
            location: k,
            binding: 0,
            format: vk::Format::R32G32B32_SFLOAT,
            offset: 12 * k,
        })
        .collect();
    let vertex_input = if meshes {
        vk::PipelineVertexInputStateCreateInfo::default()
            .vertex_binding_descriptions(&bindings)
            .vertex_attribute_descriptions(&attributes)
    } else {
        vk::PipelineVertexInputStateCreateInfo::default()
    };
    let assembly = vk::PipelineInputAssemblyStateCreateInfo::default()
        .topology(vk::PrimitiveTopology::TRIANGLE_LIST);
    let viewport = vk::PipelineViewportStateCreateInfo::default()
        .viewport_count(1)
        .scissor_count(1);
    let raster = vk::PipelineRasterizationStateCreateInfo::default()
        .polygon_mode(vk::PolygonMode::FILL)
        .cull_mode(vk::CullModeFlags::NONE)
        .front_face(vk::FrontFace::COUNTER_CLOCKWISE)
        .line_width(1.0);
    let multisample = vk::PipelineMultisampleStateCreateInfo::default()
        .rasterization_samples(vk::SampleCountFlags::TYPE_1);
    let depth = vk::PipelineDepthStencilStateCreateInfo::default()
        .depth_test_enable(meshes)
        .depth_write_enable(meshes)
        .depth_compare_op(vk::CompareOp::LESS);
    let blend = vec![
        vk::PipelineColorBlendAttachmentState::default()
            .color_write_mask(vk::ColorComponentFlags::RGBA);
        colors
    ];
    let blend_state = vk::PipelineColorBlendStateCreateInfo::default().attachments(&blend);
    let dynamic = [vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR];
    let dynamic_state = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dynamic);
    let mut info = vk::GraphicsPipelineCreateInfo::default()
        .stages(&stage_info)
        .vertex_input_state(&vertex_input)
        .input_assembly_state(&assembly)
        .viewport_state(&viewport)
        .rasterization_state(&raster)
        .multisample_state(&multisample)
        .color_blend_state(&blend_state)
        .dynamic_state(&dynamic_state)
        .layout(layout)
        .render_pass(render_pass)
        .subpass(0);
    if meshes {
        info = info.depth_stencil_state(&depth);
    }
    // SAFETY: every referenced object is alive; the modules are destroyed right after.
    let result = unsafe {
        o.device
            .create_graphics_pipelines(vk::PipelineCache::null(), &[info], None)
    };
    // SAFETY: modules may be destroyed once the pipeline is created (or failed).
    unsafe {
        o.device.destroy_shader_module(vert, None);
        o.device.destroy_shader_module(frag, None);
    }
    let pipeline = result.map_err(|(_, r)| anyhow::anyhow!("vkCreateGraphicsPipelines: {r:?}"))?[0];
    o.pipelines.push(pipeline);
    Ok(pipeline)
}

// ---------------------------------------------------------------------------------------------
// The frame.

/// One barrier on colour images.
fn image_barrier(
    d: &ash::Device,
    cmd: vk::CommandBuffer,
    images: &[vk::Image],
    stages: (vk::PipelineStageFlags, vk::PipelineStageFlags),
    access: (vk::AccessFlags, vk::AccessFlags),
    layouts: (vk::ImageLayout, vk::ImageLayout),
) {
    let b: Vec<_> = images
        .iter()
        .map(|&image| {
            vk::ImageMemoryBarrier::default()
                .src_access_mask(access.0)
                .dst_access_mask(access.1)
                .old_layout(layouts.0)
                .new_layout(layouts.1)
                .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .image(image)
                .subresource_range(subresource(vk::ImageAspectFlags::COLOR))
        })
        .collect();
    // SAFETY: `cmd` is recording, outside a render pass.
    unsafe {
        d.cmd_pipeline_barrier(
            cmd,
            stages.0,
            stages.1,
            vk::DependencyFlags::empty(),
            &[],
            &[],
            &b,
        )
    };
}

/// Records frame `eye` into `cmd` (module docs, steps 1–5); `materials`: the table's length.
///
/// # Safety
/// `cmd` is recording on the host's device; every object is alive until the frame's fence.
unsafe fn record_frame(
    cmd: vk::CommandBuffer,
    p: &Passes,
    t: &Targets,
    pass: &GbufferPass<'_>,
    eye: V3,
    exposure: f32,
    materials: u32,
) -> Result<()> {
    use vk::{AccessFlags as A, ImageLayout as L, PipelineStageFlags as S};
    let d = &p.objects.device;
    let (w, h) = (t.width, t.height);
    let area = vk::Rect2D {
        offset: vk::Offset2D::default(),
        extent: vk::Extent2D {
            width: w,
            height: h,
        },
    };
    let viewport = vk::Viewport {
        x: 0.0,
        y: 0.0,
        width: w as f32,
        height: h as f32,
        min_depth: 0.0,
        max_depth: 1.0,
    };
    let clear = |c: [f32; 4]| vk::ClearValue {
        color: vk::ClearColorValue { float32: c },
    };
    let clears = [
        clear([0.0, 0.0, 0.0, -1.0]),
        clear([0.0; 4]),
        clear([0.0; 4]),
        vk::ClearValue {
            depth_stencil: vk::ClearDepthStencilValue {
                depth: 1.0,
                stencil: 0,
            },
        },
    ];
    let vp = view_proj(eye, w, h).to_cols_array();
    // Begins `render_pass` on `framebuffer` (cleared to `clear_values`) with `pipeline`, the
    // set on `layout` where it has one, the frame's viewport and scissor, and for `meshes` the
    // scene's vertex and index buffers.
    let begin = |(render_pass, framebuffer): (vk::RenderPass, vk::Framebuffer),
                 clear_values: &[vk::ClearValue],
                 pipeline: vk::Pipeline,
                 set: Option<(vk::PipelineLayout, vk::DescriptorSet)>,
                 meshes: bool| {
        // SAFETY: per the caller contract (`cmd` recording outside a render pass, every
        // handle alive and of `d`).
        unsafe {
            d.cmd_begin_render_pass(
                cmd,
                &vk::RenderPassBeginInfo::default()
                    .render_pass(render_pass)
                    .framebuffer(framebuffer)
                    .render_area(area)
                    .clear_values(clear_values),
                vk::SubpassContents::INLINE,
            );
            d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, pipeline);
            if let Some((layout, set)) = set {
                d.cmd_bind_descriptor_sets(
                    cmd,
                    vk::PipelineBindPoint::GRAPHICS,
                    layout,
                    0,
                    &[set],
                    &[],
                );
            }
            d.cmd_set_viewport(cmd, 0, &[viewport]);
            d.cmd_set_scissor(cmd, 0, &[area]);
            if meshes {
                d.cmd_bind_vertex_buffers(cmd, 0, &[p.vertices], &[0]);
                d.cmd_bind_index_buffer(cmd, p.indices, 0, vk::IndexType::UINT32);
            }
        }
    };
    // Draws `draw` with the push block `push` (for both stages of `layout`'s pipeline).
    let draw_mesh = |layout: vk::PipelineLayout, draw: &Draw, push: &[u8]| {
        // SAFETY: per the caller contract, inside a render pass begun by `begin` with meshes.
        unsafe {
            d.cmd_push_constants(
                cmd,
                layout,
                vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT,
                0,
                push,
            );
            d.cmd_draw_indexed(cmd, draw.index_count, 1, draw.first_index, 0, 0);
        }
    };
    let draw_push = |draw: &Draw| DrawPush {
        view_proj: vp,
        material: [draw.material as f32, 0.0, 0.0, 0.0],
    };
    // SAFETY: per the caller contract; all handles are alive and belong to `d`.
    unsafe {
        d.cmd_reset_query_pool(cmd, p.queries, 0, 4);
        d.cmd_write_timestamp(cmd, S::TOP_OF_PIPE, p.queries, 0);
    }
    // 1. G-buffer.
    begin(
        (p.gbuffer_rp, t.gbuffer_fb),
        &clears,
        p.gbuffer_pipeline,
        None,
        true,
    );
    for draw in &p.draws {
        draw_mesh(p.gbuffer_layout, draw, bytemuck::bytes_of(&draw_push(draw)));
    }
    // SAFETY: as above.
    unsafe {
        d.cmd_end_render_pass(cmd);
        d.cmd_write_timestamp(cmd, S::BOTTOM_OF_PIPE, p.queries, 1);
    }
    // 2. The library's pass: the radiance image's earlier readers (last frame's tonemap and
    // copy) first; every pixel is written, so its old contents are discarded (UNDEFINED).
    image_barrier(
        d,
        cmd,
        &[t.radiance.0],
        (S::FRAGMENT_SHADER | S::TRANSFER, S::COMPUTE_SHADER),
        (A::empty(), A::SHADER_WRITE),
        (L::UNDEFINED, L::GENERAL),
    );
    let e = eye.to_array();
    // SAFETY: per the caller contract; the G-buffer is in GENERAL and visible to compute reads
    // (the render pass's dependency), the radiance image in GENERAL (the barrier above).
    unsafe {
        pass.record(cmd, e)?;
        d.cmd_write_timestamp(cmd, S::BOTTOM_OF_PIPE, p.queries, 2);
    }
    // 3. Tonemap, after the library's writes (visible to the tonemap and the copy); the
    // G-buffer, read by the library, goes to TRANSFER_SRC for its readback copy.
    image_barrier(
        d,
        cmd,
        &[t.radiance.0],
        (S::COMPUTE_SHADER, S::FRAGMENT_SHADER | S::TRANSFER),
        (A::SHADER_WRITE, A::SHADER_READ | A::TRANSFER_READ),
        (L::GENERAL, L::GENERAL),
    );
    image_barrier(
        d,
        cmd,
        &t.gbuffer.map(|g| g.0),
        (S::COMPUTE_SHADER, S::TRANSFER),
        (A::empty(), A::TRANSFER_READ),
        (L::GENERAL, L::TRANSFER_SRC_OPTIMAL),
    );
    begin(
        (p.tonemap_rp, t.tonemap_fb),
        &[],
        p.tonemap_pipeline,
        Some((p.tonemap_layout, p.tonemap_set)),
        false,
    );
    // SAFETY: as above.
    unsafe {
        d.cmd_push_constants(
            cmd,
            p.tonemap_layout,
            vk::ShaderStageFlags::FRAGMENT,
            0,
            &exposure.to_ne_bytes(),
        );
        d.cmd_draw(cmd, 3, 1, 0, 0);
        d.cmd_end_render_pass(cmd);
        d.cmd_write_timestamp(cmd, S::BOTTOM_OF_PIPE, p.queries, 3);
    }
    // The forward path (not timed): the sphere again, shaded in the host's fragment shader
    // with the library's GLSL and tables, into its own attachment.
    begin(
        (p.forward_rp, t.forward_fb),
        &[clear([0.0; 4]), clears[3]],
        p.forward_pipeline,
        Some((p.forward_layout, p.forward_set)),
        true,
    );
    for draw in p.draws.iter().filter(|d| d.material == FORWARD_MATERIAL) {
        let push = ForwardPush {
            draw: draw_push(draw),
            eye: [e[0], e[1], e[2], 0.0],
            info: [materials, 0, 0, 0],
        };
        draw_mesh(p.forward_layout, draw, bytemuck::bytes_of(&push));
    }
    // SAFETY: as above.
    unsafe { d.cmd_end_render_pass(cmd) };
    // 4. Readback: the radiance to TRANSFER_SRC after the tonemap's reads.
    image_barrier(
        d,
        cmd,
        &[t.radiance.0],
        (S::FRAGMENT_SHADER, S::TRANSFER),
        (A::empty(), A::TRANSFER_READ),
        (L::GENERAL, L::TRANSFER_SRC_OPTIMAL),
    );
    // SAFETY: as above.
    unsafe {
        let region = [vk::BufferImageCopy {
            buffer_offset: 0,
            buffer_row_length: 0,
            buffer_image_height: 0,
            image_subresource: vk::ImageSubresourceLayers {
                aspect_mask: vk::ImageAspectFlags::COLOR,
                mip_level: 0,
                base_array_layer: 0,
                layer_count: 1,
            },
            image_offset: vk::Offset3D::default(),
            image_extent: vk::Extent3D {
                width: w,
                height: h,
                depth: 1,
            },
        }];
        for (k, (image, _)) in t.gbuffer.iter().enumerate() {
            d.cmd_copy_image_to_buffer(
                cmd,
                *image,
                L::TRANSFER_SRC_OPTIMAL,
                t.readback[k].0,
                &region,
            );
        }
        d.cmd_copy_image_to_buffer(
            cmd,
            t.radiance.0,
            L::TRANSFER_SRC_OPTIMAL,
            t.readback[3].0,
            &region,
        );
        d.cmd_copy_image_to_buffer(
            cmd,
            t.forward,
            L::TRANSFER_SRC_OPTIMAL,
            t.readback[5].0,
            &region,
        );
        d.cmd_copy_image_to_buffer(
            cmd,
            t.ldr,
            L::TRANSFER_SRC_OPTIMAL,
            t.readback[4].0,
            &region,
        );
        let b = [vk::MemoryBarrier::default()
            .src_access_mask(A::TRANSFER_WRITE)
            .dst_access_mask(A::HOST_READ)];
        d.cmd_pipeline_barrier(
            cmd,
            S::TRANSFER,
            S::HOST,
            vk::DependencyFlags::empty(),
            &b,
            &[],
            &[],
        );
    }
    Ok(())
}

/// A frame's read-back images.
struct Readback {
    gbuffer: [Vec<[f32; 4]>; GBUFFER_LAYERS],
    radiance: Vec<[f32; 4]>,
    ldr: Vec<[u8; 4]>,
    forward: Vec<[f32; 4]>,
}

fn read_back(t: &Targets) -> Readback {
    let n = t.pixels();
    Readback {
        gbuffer: [0, 1, 2].map(|k| get(t.readback[k].1, n)),
        radiance: get(t.readback[3].1, n),
        ldr: get(t.readback[4].1, n),
        forward: get(t.readback[5].1, n),
    }
}

/// The CPU shading of the read-back G-buffer (on all cores, rayon's pool).
fn shade_cpu(
    r: &Readback,
    eye: [f32; 3],
    inputs: &Inputs,
    method: ShadingMethod,
) -> Result<Vec<[f64; 4]>> {
    use rayon::prelude::*;
    let shading = Shading::new(method, &inputs.sgs, &inputs.lights).with_warp(WARP);
    let texel = |i: usize| {
        let g = &r.gbuffer;
        shade_gbuffer(g[0][i], g[1][i], g[2][i], eye, &inputs.prepared, &shading)
    };
    Ok((0..r.radiance.len())
        .into_par_iter()
        .map(texel)
        .collect::<asg::Result<Vec<_>>>()?)
}

/// Pixels whose view direction is within this cosine of the tangent plane (`n·o < GRAZING`) are
/// "grazing": the shading's `1/(n·o)` factors amplify the f32 rounding of `n` and `o` (about
/// 1e-7 each) into a relative error of about `1e-7/(n·o)`, so their parity is reported apart.
pub const GRAZING: f64 = 0.05;

/// The device's radiance against the CPU twin over one frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Parity {
    /// Worst relative error over the lit channels (above 1e-3 of the brightest value) of
    /// non-grazing pixels.
    pub rel: f64,
    /// The same over the lit channels of grazing pixels (`n·o < GRAZING`).
    pub rel_grazing: f64,
    /// Worst error over every channel of covered pixels, relative to the brightest value.
    pub abs: f64,
    /// Pixels whose coverage (alpha) differs from the CPU's, whose alpha is −1, or whose error
    /// is not finite.
    pub mask_mismatches: usize,
}

/// Compares the device's radiance with the CPU's for the G-buffer `r` seen from `eye`.
fn compare(r: &Readback, cpu: &[[f64; 4]], eye: [f32; 3]) -> Parity {
    let max = cpu
        .iter()
        .filter(|c| c[3] == 1.0)
        .flat_map(|c| c[..3].iter().copied())
        .fold(0.0f64, f64::max);
    let mut p = Parity::default();
    let v = |a: [f32; 4]| asg::Vec3::new(f64::from(a[0]), f64::from(a[1]), f64::from(a[2]));
    let eye = asg::Vec3::new(f64::from(eye[0]), f64::from(eye[1]), f64::from(eye[2]));
    for (i, (g, c)) in r.radiance.iter().zip(cpu).enumerate() {
        if f64::from(g[3]) != c[3] || g[3] < 0.0 {
            p.mask_mismatches += 1;
            continue;
        }
        if c[3] != 1.0 {
            continue;
        }
        let n = v(r.gbuffer[0][i]).normalize();
        let o = (eye - v(r.gbuffer[2][i])).normalize();
        let grazing = n.dot(o) < GRAZING;
        for k in 0..3 {
            let err = (f64::from(g[k]) - c[k]).abs();
            if !err.is_finite() {
                p.mask_mismatches += 1;
                continue;
            }
            p.abs = p.abs.max(err / max);
            if c[k] > 1e-3 * max {
                let rel = if grazing {
                    &mut p.rel_grazing
                } else {
                    &mut p.rel
                };
                *rel = rel.max(err / c[k]);
            }
        }
    }
    p
}

/// The forward path against the library's compute pass on the same pixels.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Forward {
    /// Pixels the forward pass shaded (alpha 1).
    pub pixels: usize,
    /// Of those, pixels whose G-buffer texel is not the forward material (rasterised
    /// differently), or whose radiance is not finite.
    pub mismatches: usize,
    /// Worst relative difference over their channels above 1e-3 of the brightest.
    pub rel: f64,
    /// Pixels equal bit for bit.
    pub identical: usize,
}

fn compare_forward(r: &Readback) -> Forward {
    let max = r
        .radiance
        .iter()
        .filter(|c| c[3] == 1.0)
        .flat_map(|c| c[..3].iter().copied())
        .fold(0.0f32, f32::max);
    let mut f = Forward::default();
    for (i, fw) in r.forward.iter().enumerate() {
        if fw[3] != 1.0 {
            continue;
        }
        f.pixels += 1;
        let g = r.radiance[i];
        if r.gbuffer[0][i][3] != FORWARD_MATERIAL as f32 || g[3] != 1.0 {
            f.mismatches += 1;
            continue;
        }
        if bytemuck::cast::<[f32; 4], [u32; 4]>(*fw) == bytemuck::cast::<[f32; 4], [u32; 4]>(g) {
            f.identical += 1;
        }
        for k in 0..3 {
            let err = (f64::from(fw[k]) - f64::from(g[k])).abs();
            if !err.is_finite() {
                f.mismatches += 1;
            } else if g[k] > 1e-3 * max {
                f.rel = f.rel.max(err / f64::from(g[k]));
            }
        }
    }
    f
}

/// 8-bit values more than 1 away from `tonemap_u8` of the radiance.
fn tonemap_mismatches(r: &Readback, exposure: f32) -> usize {
    r.radiance
        .iter()
        .zip(&r.ldr)
        .map(|(lin, ldr)| {
            (0..3)
                .filter(|&k| {
                    (i32::from(tonemap_u8(lin[k], exposure)) - i32::from(ldr[k])).abs() > 1
                })
                .count()
        })
        .sum()
}

fn write_outputs(dir: &Path, t: &Targets, r: &Readback) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut img = Image::new(t.width as usize, t.height as usize);
    for (dst, src) in img.pixels.iter_mut().zip(&r.radiance) {
        *dst = [src[0], src[1], src[2]];
    }
    img.write_exr(&dir.join("engine.exr"))?;
    let file = std::fs::File::create(dir.join("engine.png"))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), t.width, t.height);
    enc.set_color(png::ColorType::Rgba);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    let mut writer = enc.write_header()?;
    writer.write_image_data(bytemuck::cast_slice(&r.ldr))?;
    writer.finish()?;
    Ok(())
}

/// Pixels/s of the ray-traced kernel (`render_gpu`, what the main job runs) on the main
/// job's scene at `width × height`, specialised as the main job is: its materials and 24 SG
/// lobes (a fixed spiral of lobes standing in for the fit of the built-in sky, which costs the
/// kernel the same), warp full: by its timestamps (`None` without) and by host wall time.
fn ray_traced(lib: &Context, width: u32, height: u32) -> Result<Option<(Option<f64>, f64)>> {
    let scene = asg::render::scene::Scene::default_scene(width, height);
    let prepared = asg::render::prepare(&scene)?;
    let n = 24;
    let sgs = (0..n)
        .map(|k| {
            let z = 1.0 - 2.0 * (k as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let phi = k as f64 * 2.399_963_229_728_653;
            sg(
                [r * phi.cos(), r * phi.sin(), z],
                2.0 + 8.0 * k as f64,
                [1.0, 0.9, 0.8],
            )
        })
        .collect::<Result<Vec<_>>>()?;
    let features = asg::render::features::Features::of_scene(&scene, &prepared, &sgs, WARP);
    // Once to build the pipeline, then timed.
    asg::render::raytrace::render_gpu(lib, &scene, &prepared, &sgs, &features)?;
    let start = std::time::Instant::now();
    let r = asg::render::raytrace::render_gpu(lib, &scene, &prepared, &sgs, &features)?;
    let wall = start.elapsed().as_secs_f64();
    let px = f64::from(width) * f64::from(height);
    Ok(Some((
        r.device_time.map(|t| px / t.as_secs_f64()),
        px / wall,
    )))
}

/// The whole engine run; see the module docs.
pub fn run(opts: &Options) -> Result<Summary> {
    ensure!(opts.frames >= 1, "at least one frame");
    ensure!(opts.width > 0 && opts.height > 0, "an empty image");
    let host = Host::new()?;
    // SAFETY: queries on the host's physical device.
    let families = unsafe {
        host.inst
            .instance
            .get_physical_device_queue_family_properties(host.picked.physical_device)
    };
    let family = families[host.picked.queue_family_index as usize];
    ensure!(
        family.queue_flags.contains(vk::QueueFlags::GRAPHICS),
        "the host's queue family {} has no graphics",
        host.picked.queue_family_index
    );
    let d = host.device.clone();
    let timestamps = family.timestamp_valid_bits > 0;
    let period = f64::from(host.picked.limits.timestamp_period);

    let mut passes = Passes::new(&host)?;
    let mut targets = Targets::new(&host, &passes, opts.width, opts.height)?;
    passes.bind_targets(&targets);
    // SAFETY: the handles are the host's, valid and created together, and outlive `lib`
    // (dropped below before the host); the host submits only from this thread and the library
    // makes no blocking call while a frame is in flight.
    let lib = unsafe { Context::import(host.lend(), &ImportOptions::default()) }?;
    let mut inputs = inputs(false)?;
    let mut pass = GbufferPass::new(
        &lib,
        &targets.images(),
        &inputs.prepared,
        &inputs.sgs,
        &inputs.lights,
        WARP,
    )?;
    pass.set_max_tile(opts.max_tile);
    pass.set_method(opts.method)?;
    let forward_frag = opts
        .forward_frag
        .as_deref()
        .unwrap_or(shaders::ENGINE_FORWARD_FRAG);
    passes.bind_tables(&pass, forward_frag)?;
    // One command buffer, re-recorded every frame.
    let cmd = host.command_buffer()?;

    let mut frames = Vec::new();
    let mut wall = 0.0f64;
    let mut previous: Option<(Readback, Inputs)> = None;
    let mut last = None;
    let mut first = None;
    let mut rejected = Vec::new();
    for k in 0..opts.frames {
        let mut stale = None;
        if k == UPDATE_FRAME {
            let many = vec![inputs.lights[0].clone(); 17];
            let bad = [
                pass.update_lights(&inputs.sgs, &many).err(),
                pass.update_materials(&[]).err(),
            ];
            for e in bad {
                rejected.push((e.context("bad data accepted")?, pass.pipelines_created()));
            }
            stale = Some(inputs.clone());
            inputs = self::inputs(true)?;
            pass.update_lights(&inputs.sgs, &inputs.lights)?;
            pass.update_materials(&inputs.prepared)?;
            passes.bind_tables(&pass, forward_frag)?;
        } else if opts.vary_every > 0 && k > UPDATE_FRAME && k % opts.vary_every == 0 {
            stale = Some(inputs.clone());
            inputs = varied(k)?;
            pass.update_lights(&inputs.sgs, &inputs.lights)?;
            pass.update_materials(&inputs.prepared)?;
            passes.bind_tables(&pass, forward_frag)?;
        }
        if let (Some((w, h)), true) = (opts.resize_last, k + 1 == opts.frames && k > 0) {
            // The last frame's fence was waited for: nothing uses the old targets.
            let fresh = Targets::new(&host, &passes, w, h)?;
            pass.rebind(&fresh.images())?;
            passes.bind_targets(&fresh);
            targets = fresh;
        }
        let eye = eye(k);
        let mut device_ms = None;
        // SAFETY: the previous submission finished (fence waited), so the pool may be reset
        // and the command buffer re-recorded; submission on the host's queue and fence.
        unsafe {
            d.reset_command_pool(host.pool, vk::CommandPoolResetFlags::empty())?;
            d.begin_command_buffer(
                cmd,
                &vk::CommandBufferBeginInfo::default()
                    .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
            )?;
            record_frame(
                cmd,
                &passes,
                &targets,
                &pass,
                eye,
                opts.exposure,
                inputs.prepared.len() as u32,
            )?;
            d.end_command_buffer(cmd)?;
            wall += host.submit_and_wait(cmd)?;
        }
        if timestamps {
            let mut ts = [0u64; 4];
            // SAFETY: the four queries were written by the finished frame.
            unsafe {
                d.get_query_pool_results(
                    passes.queries,
                    0,
                    &mut ts,
                    vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
                )
            }?;
            device_ms = Some((
                ts[3].wrapping_sub(ts[0]) as f64 * period * 1e-6,
                ts[2].wrapping_sub(ts[1]) as f64 * period * 1e-6,
            ));
        }
        let r = read_back(&targets);
        let e = eye.to_array();
        let cpu = shade_cpu(&r, e, &inputs, opts.method)?;
        let parity = compare(&r, &cpu, e);
        let stale_parity = match stale {
            Some(old) => Some(compare(&r, &shade_cpu(&r, e, &old, opts.method)?, e).rel),
            None => None,
        };
        let gbuffer_as_before = previous.as_ref().is_some_and(|(p, _)| {
            p.gbuffer.iter().zip(&r.gbuffer).all(|(a, b)| {
                bytemuck::cast_slice::<_, u32>(a) == bytemuck::cast_slice::<_, u32>(b)
            })
        });
        frames.push(Frame {
            size: (targets.width, targets.height),
            covered: r.gbuffer[0].iter().filter(|p| p[3] >= 0.0).count(),
            parity,
            stale_parity,
            gbuffer_as_before,
            tonemap_mismatches: tonemap_mismatches(&r, opts.exposure),
            forward: compare_forward(&r),
            pipelines_created: pass.pipelines_created(),
            device_ms,
            usage: lib.usage(),
            resident: resident(),
        });
        if k == 0 {
            first = Some(r.radiance.clone());
        }
        if k + 1 == opts.frames {
            if let Some(dir) = &opts.out_dir {
                write_outputs(dir, &targets, &r)?;
            }
            last = Some(r.radiance.clone());
        }
        previous = Some((r, inputs.clone()));
    }
    let median = |pick: fn((f64, f64)) -> f64| {
        let mut v: Vec<f64> = frames
            .iter()
            .filter_map(|f| f.device_ms.map(pick))
            .collect();
        v.sort_by(f64::total_cmp);
        (!v.is_empty()).then(|| v[v.len() / 2])
    };
    let (frame_ms, shade_ms) = (median(|t| t.0), median(|t| t.1));

    let tile = pass.tile();
    let ray_traced_pixels_per_s = if opts.ray_traced_baseline {
        ray_traced(&lib, opts.width, opts.height)?
    } else {
        None
    };
    // The library goes first, then the engine's objects, then the host (device, instance).
    drop(pass);
    drop(lib);
    drop(targets);
    drop(passes);
    let (device, validation, validation_messages) = host.close();
    Ok(Summary {
        device,
        validation,
        validation_messages,
        frames,
        frame_ms,
        shade_ms,
        frame_wall_ms: wall / opts.frames as f64 * 1e3,
        first_radiance: first.unwrap_or_default(),
        radiance: last.unwrap_or_default(),
        tile,
        rejected,
        ray_traced_pixels_per_s,
    })
}

/// The example's command line (`--help` lists it).
#[derive(clap::Parser, Debug)]
#[command(
    name = "engine",
    about = "A headless raster engine shading its G-buffer with asg"
)]
pub struct Args {
    /// Frame size in pixels.
    #[arg(long, default_value = "256x192", value_parser = parse_size)]
    pub size: (u32, u32),
    /// Frames rendered (the light and material update happens before frame 2).
    #[arg(long, default_value_t = Options::default().frames)]
    pub frames: usize,
    /// Where the last frame's engine.png and engine.exr go.
    #[arg(long, default_value = "target/engine-example")]
    pub out: PathBuf,
    /// Limit the shading pass's tiles to this many pixels per axis.
    #[arg(long, default_value_t = u32::MAX)]
    pub max_tile: u32,
    /// Tonemap exposure in stops.
    #[arg(long, default_value_t = Options::default().exposure)]
    pub exposure: f32,
    /// Also time the ray-traced kernel on the main job's scene at the same size.
    #[arg(long)]
    pub ray_traced: bool,
    /// Change the lights and materials every N frames after the first update (0: once).
    #[arg(long, default_value_t = 0)]
    pub vary: usize,
    /// The pass's shading method (one with a GLSL function).
    #[arg(long, default_value = ShadingMethod::ENGINE.name(), value_parser = parse_method)]
    pub method: ShadingMethod,
}

/// `WxH`, both positive.
pub fn parse_size(v: &str) -> std::result::Result<(u32, u32), String> {
    let (w, h) = v.split_once('x').ok_or(format!("{v}: want WxH"))?;
    let n = |x: &str| x.parse::<u32>().ok().filter(|&n| n > 0);
    n(w).zip(n(h))
        .ok_or(format!("{v}: want WxH, two positive integers"))
}

/// A shading method the G-buffer pass runs (its name, `ShadingMethod::name`).
pub fn parse_method(v: &str) -> std::result::Result<ShadingMethod, String> {
    ShadingMethod::from_name(v)
        .filter(|m| m.gpu_value().is_some())
        .ok_or(format!(
            "{v}: not a method of the G-buffer pass (known: {})",
            ShadingMethod::names(&ShadingMethod::on_gpu())
        ))
}

impl From<Args> for Options {
    fn from(a: Args) -> Self {
        Options {
            width: a.size.0,
            height: a.size.1,
            frames: a.frames,
            out_dir: Some(a.out),
            max_tile: a.max_tile,
            exposure: a.exposure,
            ray_traced_baseline: a.ray_traced,
            vary_every: a.vary,
            method: a.method,
            ..Options::default()
        }
    }
}

#[allow(dead_code)] // `tests/engine.rs` includes this file and calls `run` instead.
fn main() -> Result<()> {
    let opts = Options::from(<Args as clap::Parser>::parse());
    let s = run(&opts)?;
    println!("device: {}", s.device);
    // Long runs (`--frames` above 16) print the first and last frames only.
    let long = s.frames.len() > 16;
    for (k, f) in s.frames.iter().enumerate() {
        if long && k >= 2 && k + 2 < s.frames.len() {
            continue;
        }
        println!(
            "frame {k}: {}x{}, {} covered pixels, parity {:.2e} (lit) / {:.2e} (lit, grazing) / \
             {:.2e} (of max), {} mask mismatches, {} tonemap mismatches, pipelines {}{}{}",
            f.size.0,
            f.size.1,
            f.covered,
            f.parity.rel,
            f.parity.rel_grazing,
            f.parity.abs,
            f.parity.mask_mismatches,
            f.tonemap_mismatches,
            f.pipelines_created,
            f.device_ms
                .map(|(a, b)| format!(", device {a:.3} ms (shading {b:.3} ms)"))
                .unwrap_or_default(),
            f.stale_parity
                .map(|p| format!(", vs the CPU with the old light and material {p:.2e}"))
                .unwrap_or_default()
        );
        println!(
            "  forward path (sphere, host fragment shader with the library's GLSL): {} pixels, \
             {} identical to the compute pass, worst relative difference {:.2e}, {} mismatches",
            f.forward.pixels, f.forward.identical, f.forward.rel, f.forward.mismatches
        );
    }
    if let (Some(f), Some(sh)) = (s.frame_ms, s.shade_ms) {
        let px = f64::from(opts.width) * f64::from(opts.height);
        println!(
            "device time (median over the frames): frame {f:.3} ms, shading pass {sh:.3} ms \
             ({:.3e} pixels/s); host wall time per frame {:.3} ms (mean, readback included)",
            px / (sh * 1e-3),
            s.frame_wall_ms
        );
    }
    if let Some((device, wall)) = s.ray_traced_pixels_per_s {
        println!(
            "ray-traced kernel (main job's scene, 24 SG lobes), same device: {} pixels/s by its \
             timestamps, {wall:.3e} pixels/s by host wall time (upload and readback included)",
            device.map_or("n/a".into(), |d| format!("{d:.3e}"))
        );
    }
    if let Some(w) = s.frames.get(WARM_UP) {
        // After the warm-up: how far the library's usage and the resident memory moved.
        let later = &s.frames[WARM_UP..];
        let moved = later.iter().filter(|f| f.usage != w.usage).count();
        let mib =
            |b: Option<u64>| b.map_or("n/a".into(), |b| format!("{:.1}", b as f64 / 1048576.0));
        let max = later.iter().filter_map(|f| f.resident).max();
        let last = later.last().and_then(|f| f.resident);
        println!(
            "over time: usage after frame {WARM_UP} {:?}; {moved} of {} later frames differ; \
             resident {} MiB after frame {WARM_UP}, at most {} MiB, {} MiB after the last; \
             pipelines of the pass {}",
            w.usage,
            later.len() - 1,
            mib(w.resident),
            mib(max),
            mib(last),
            later.last().map_or(0, |f| f.pipelines_created)
        );
    }
    if let Some(dir) = &opts.out_dir {
        println!("wrote {0}/engine.png and {0}/engine.exr", dir.display());
    }
    println!(
        "engine: {}x{}, {} frames, method {}, device {} ms/frame, parity {:.2e} vs CPU, \
         validation messages {}",
        opts.width,
        opts.height,
        opts.frames,
        opts.method.name(),
        s.frame_ms.map_or("n/a".into(), |m| format!("{m:.3}")),
        s.parity(),
        s.validation_messages.len()
    );
    Ok(())
}

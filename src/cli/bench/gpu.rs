//! Every call `asg bench` makes into the Vulkan backend, in one place (so a change of the
//! `asg::gpu` API is one edit here). Each runs the blocking, timed form of an operator: the
//! caller times the call itself (end to end) and reads the device time from the result.

use asg::gpu::{ops, Context, GpuAsg, GpuDir, Timed};
use asg::math::inner::InnerSgMethod;
use asg::math::integral::IntegralMethod;
use asg::math::product::ProductMethod;
use asg::math::warp::WarpMethod;
use asg::math::{Asg, Sg, Vec3};
use asg::render::{features::Features, scene::Scene, sgfit::RgbSg, shade::Prepared};

/// A device result with its timestamps.
pub type Device<T> = asg::Result<Timed<Vec<T>>>;

/// Opens the default device, the binary's environment applied
/// ([`asg::gpu::ContextOptions::with_env`]); `Err` says why there is none.
pub fn open() -> asg::Result<Context> {
    Context::with_options(&asg::gpu::ContextOptions::default().with_env())
}

/// The device's name.
pub fn name(ctx: &Context) -> String {
    ctx.info().name.clone()
}

/// The device's name and Vulkan version, for the results' provenance.
pub fn describe(ctx: &Context) -> String {
    format!(
        "{} (Vulkan {}, workgroup size {})",
        name(ctx),
        ctx.info().api_version_string(),
        ctx.workgroup_size()
    )
}

/// Bytes of a lobe in the device layout.
pub const LOBE_BYTES: usize = std::mem::size_of::<GpuAsg>();

/// Bytes of an SG in the device layout.
pub const SG_BYTES: usize = std::mem::size_of::<asg::gpu::GpuSg>();

/// Bytes the element-wise eval moves per value on the device: a packed lobe and a packed
/// direction in, one f32 out.
pub fn eval_bytes_per_value() -> usize {
    std::mem::size_of::<GpuAsg>() + std::mem::size_of::<GpuDir>() + 4
}

/// Element-wise `lobes[i](dirs[i])`.
pub fn eval(ctx: &Context, lobes: &[Asg<f32>], dirs: &[Vec3<f32>]) -> Device<f32> {
    ctx.run_timed(&ops::Eval, (lobes, dirs))
}

/// Every lobe at every direction (lobe-major).
pub fn eval_directions(ctx: &Context, lobes: &[Asg<f32>], dirs: &[Vec3<f32>]) -> Device<f32> {
    ctx.eval_directions_timed(lobes, dirs)
}

/// `∫ lobes[i]` by `m`.
pub fn integral(ctx: &Context, lobes: &[Asg<f32>], m: IntegralMethod) -> Device<f32> {
    ctx.run_timed(&ops::Integral { method: m }, lobes)
}

/// `a[i]·b[i]` as a lobe, by `m`.
pub fn product(
    ctx: &Context,
    a: &[Asg<f32>],
    b: &[Asg<f32>],
    m: ProductMethod,
) -> Device<Asg<f32>> {
    ctx.run_timed(&ops::Product { method: m }, (a, b))
}

/// `a[i] ⋆ s[i]`.
pub fn convolve(ctx: &Context, a: &[Asg<f32>], s: &[Sg<f32>]) -> Device<Asg<f32>> {
    ctx.run_timed(&ops::Convolve, (a, s))
}

/// `⟨a[i], s[i]⟩` by the paper's convolution route (the CPU and bulk rows' method).
pub fn inner_asg_sg(ctx: &Context, a: &[Asg<f32>], s: &[Sg<f32>]) -> Device<f32> {
    let op = ops::InnerAsgSg {
        method: InnerSgMethod::Paper,
    };
    ctx.run_timed(&op, (a, s))
}

/// `⟨a[i], b[i]⟩` by the product `m` and the integral `im`.
pub fn inner_asg_asg(
    ctx: &Context,
    a: &[Asg<f32>],
    b: &[Asg<f32>],
    m: ProductMethod,
    im: IntegralMethod,
) -> Device<f32> {
    ctx.run_timed(
        &ops::InnerAsgAsg {
            product: m,
            integral: im,
        },
        (a, b),
    )
}

/// The warp of the NDF lobe `ndf[i]` for the view `o[i]`, by `m`.
pub fn warp(ctx: &Context, ndf: &[Asg<f32>], o: &[Vec3<f32>], m: WarpMethod) -> Device<Asg<f32>> {
    ctx.run_timed(&ops::Warp { method: m }, (ndf, o))
}

/// The shading's light loop: `Σ_k ⟨lobes[i], lights[k][c]⟩` per channel.
pub fn light_loop(ctx: &Context, lobes: &[Asg<f32>], lights: &[[Sg<f32>; 3]]) -> Device<[f32; 3]> {
    ctx.inner_asg_rgb_sgs_timed(lobes, lights)
}

/// The shading pass of a scene (RGBA per pixel).
pub fn shade(
    ctx: &Context,
    scene: &Scene,
    prepared: &[Prepared],
    sgs: &[RgbSg],
    features: &Features,
) -> Device<[f32; 4]> {
    asg::render::raytrace::render_gpu(ctx, scene, prepared, sgs, features)
}

/// Points shaded one by one (`asg eval`'s `shade` on the GPU), RGB per point.
pub fn shade_points(
    ctx: &Context,
    method: asg::render::method::ShadingMethod,
    points: &[asg::render::point_gpu::ShadeQuery<'_>],
) -> Device<[f32; 3]> {
    ctx.run_timed(&asg::render::point_gpu::ShadePoints { method }, points)
}

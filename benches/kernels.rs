//! Criterion benchmarks of every kernel, CPU (f32 and f64, one thread) and GPU (the blocking
//! device calls: pack, upload, dispatch, readback), in elements per second
//! (`Throughput::Elements`), so that regressions show with `cargo bench --bench kernels`.
//!
//! Measurement is kept short (1 s per benchmark after 0.3 s warm-up, 10 samples). Without a
//! Vulkan device the GPU group is skipped with a message. Under `cargo test --all-targets`
//! criterion runs each benchmark once, as a smoke test. Error against time, on all cores, with
//! ratios, is `asg bench`.

use std::hint::black_box;
use std::time::Duration;

use asg::gpu::ops::{Convolve, Eval, InnerAsgAsg, InnerAsgSg, Integral, Product};
use asg::gpu::{Context, Op};
use asg::math::convolve::convolve;
use asg::math::inner::{inner_asg_asg, inner_asg_sg_paper};
use asg::math::integral::{integral, IntegralMethod};
use asg::math::ndf::ashikhmin_shirley;
use asg::math::product::{product, ProductMethod};
use asg::math::warp::{warp, WarpMethod};
use asg::math::{Asg, Frame, Real, Sg, Vec3};
use criterion::{criterion_group, criterion_main, BenchmarkGroup, Criterion, Throughput};

/// Elements per CPU batch.
const CPU_N: usize = 4096;
/// Elements per GPU batch.
const GPU_N: usize = 1 << 16;

/// A deterministic spread of lobes: golden-angle axes, bandwidths log-spaced in [0.5, 1e4]
/// (where every integral method has a finite value), amplitude 1.
fn lobes<T: Real>(n: usize, salt: usize) -> Vec<Asg<T>> {
    (0..n)
        .map(|i| {
            let t = (i as f64 + 0.5) / n as f64;
            let phi = (i + salt) as f64 * asg::math::vec3::GOLDEN_ANGLE;
            let z = 1.0 - 2.0 * t;
            let r = (1.0 - z * z).sqrt();
            let axis = Vec3::new(T::of(r * phi.cos()), T::of(r * phi.sin()), T::of(z));
            let f = Frame::from_unit_axis(axis.normalize());
            let frac = |k: usize| ((i * k + salt) % n) as f64 / n as f64;
            let l = 0.5 * 2e4f64.powf(frac(7919));
            let m = 0.5 * 2e4f64.powf(frac(104_729));
            Asg::new(f, T::of(l), T::of(m), T::one()).expect("valid lobe")
        })
        .collect()
}

/// SGs with bandwidths log-spaced in [10, 1e4], axes those of `lobes`.
fn sgs<T: Real>(lobes: &[Asg<T>]) -> Vec<Sg<T>> {
    let n = lobes.len();
    lobes
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let nu = 10.0 * 1e3f64.powf(((i * 31) % n) as f64 / n as f64);
            Sg::new(a.frame().z(), T::of(nu), T::one()).expect("valid SG")
        })
        .collect()
}

/// Views for the warp: 30° off each lobe's axis.
fn views<T: Real>(lobes: &[Asg<T>]) -> Vec<Vec3<T>> {
    lobes
        .iter()
        .map(|a| {
            let f = a.frame();
            (f.z() * T::of(0.866) + f.x() * T::of(0.5)).normalize()
        })
        .collect()
}

fn cpu_group<T: Real>(g: &mut BenchmarkGroup<'_, criterion::measurement::WallTime>, label: &str) {
    let a = lobes::<T>(CPU_N, 0);
    let b = lobes::<T>(CPU_N, 17);
    let s = sgs(&a);
    let dirs: Vec<Vec3<T>> = a
        .iter()
        .map(|g| (g.frame().z() + g.frame().x() * T::of(0.05)).normalize())
        .collect();
    let ndfs: Vec<Asg<T>> = a
        .iter()
        .map(|g| ashikhmin_shirley(g.frame(), g.lambda(), g.mu()).expect("valid NDF"))
        .collect();
    let o = views(&ndfs);
    g.throughput(Throughput::Elements(CPU_N as u64));
    let none = vec![(); CPU_N];
    pairs(g, format!("{label}/eval"), &a, &dirs, |g, v| {
        Some(g.eval(*v))
    });
    for m in IntegralMethod::ALL {
        let name = format!("{label}/integral/{}", m.name());
        pairs(g, name, &a, &none, |g, _| integral(g, m).ok());
    }
    for m in ProductMethod::ALL {
        let name = format!("{label}/product/{}", m.name());
        pairs(g, name, &a, &b, |x, y| Some(product(x, y, m).lambda()));
        let name = format!("{label}/inner-asg-asg/{}", m.name());
        pairs(g, name, &a, &b, |x, y| {
            inner_asg_asg(x, y, m, IntegralMethod::Exact).ok()
        });
    }
    pairs(g, format!("{label}/convolve"), &a, &s, |x, y| {
        convolve(x, y).ok().map(|g| g.mu())
    });
    pairs(g, format!("{label}/inner-asg-sg"), &a, &s, |x, y| {
        inner_asg_sg_paper(x, y).ok()
    });
    for m in WarpMethod::ALL {
        let name = format!("{label}/warp/{}", m.name());
        pairs(g, name, &ndfs, &o, |n, v| {
            warp(n, *v, m).ok().map(|g| g.lambda())
        });
    }
}

/// Benchmarks `f` over every pair `(a[i], b[i])`, summing the values it gives (so nothing is
/// optimised away).
fn pairs<A, B, T: Real>(
    g: &mut BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: String,
    a: &[A],
    b: &[B],
    f: impl Fn(&A, &B) -> Option<T>,
) {
    g.bench_function(name, |bn| {
        bn.iter(|| {
            a.iter()
                .zip(b)
                .filter_map(|(x, y)| f(x, y))
                .fold(T::zero(), |s, x| s + x)
        })
    });
}

fn cpu(c: &mut Criterion) {
    let mut g = c.benchmark_group("cpu");
    cpu_group::<f32>(&mut g, "f32");
    cpu_group::<f64>(&mut g, "f64");
    g.finish();
}

fn gpu(c: &mut Criterion) {
    let ctx = match asg::gpu::Context::with_options(&asg::gpu::ContextOptions::default().with_env())
    {
        Ok(ctx) => ctx,
        Err(e) => {
            println!("SKIP gpu benchmarks: no Vulkan device ({e})");
            return;
        }
    };
    println!("gpu benchmarks on {}", ctx.info().name);
    let a = lobes::<f32>(GPU_N, 0);
    let b = lobes::<f32>(GPU_N, 17);
    let s = sgs(&a);
    let dirs: Vec<Vec3<f32>> = a
        .iter()
        .map(|g| (g.frame().z() + g.frame().x() * 0.05).normalize())
        .collect();
    let mut g = c.benchmark_group("gpu");
    g.throughput(Throughput::Elements(GPU_N as u64));
    run(&mut g, "eval", &ctx, &Eval, (&a, &dirs));
    for method in IntegralMethod::ALL {
        let name = format!("integral/{}", method.name());
        run(&mut g, &name, &ctx, &Integral { method }, &a);
    }
    for method in ProductMethod::ALL {
        let name = format!("product/{}", method.name());
        run(&mut g, &name, &ctx, &Product { method }, (&a, &b));
        let name = format!("inner-asg-asg/{}", method.name());
        let integral = IntegralMethod::Exact;
        let op = InnerAsgAsg {
            product: method,
            integral,
        };
        run(&mut g, &name, &ctx, &op, (&a, &b));
    }
    run(&mut g, "convolve", &ctx, &Convolve, (&a, &s));
    let paper = InnerAsgSg {
        method: asg::math::inner::InnerSgMethod::Paper,
    };
    run(&mut g, "inner-asg-sg", &ctx, &paper, (&a, &s));
    g.finish();
}

/// Benchmarks the blocking form of `op` on `input` (pack, upload, dispatch, read back, check).
fn run<O: Op>(
    g: &mut BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    ctx: &Context,
    op: &O,
    input: O::Input<'_>,
) {
    g.bench_function(name, |bn| {
        bn.iter(|| black_box(ctx.run(op, input).expect(name)))
    });
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1))
        .sample_size(10)
}

criterion_group! {
    name = kernels;
    config = config();
    targets = cpu, gpu
}
criterion_main!(kernels);

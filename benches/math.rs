//! CPU throughput of the ASG operators (elements per second), f32 and f64, one thread.
//!
//! `cargo bench --bench math` prints a table; the numbers are ratios within one run, not
//! absolutes (these machines are shared). Under `cargo test --all-targets` (no `--bench`
//! argument) it runs each kernel once on a tiny batch, as a smoke test. The GPU kernels and the
//! error-vs-time harness come with `asg bench`.

use std::hint::black_box;
use std::time::Instant;

use asg::math::convolve::convolve;
use asg::math::inner::inner_asg_sg_paper;
use asg::math::integral::{integral, IntegralMethod};
use asg::math::product::{product, ProductMethod};
use asg::math::{Asg, Frame, Real, Sg, Vec3};

/// A deterministic spread of lobes (golden-angle axes, log-spaced bandwidths).
fn lobes<T: Real>(n: usize) -> Vec<Asg<T>> {
    (0..n)
        .map(|i| {
            let t = (i as f64 + 0.5) / n as f64;
            let phi = i as f64 * 2.399_963_229_728_653;
            let z = 1.0 - 2.0 * t;
            let r = (1.0 - z * z).sqrt();
            let axis = Vec3::new(T::of(r * phi.cos()), T::of(r * phi.sin()), T::of(z));
            let f = Frame::from_unit_axis(axis.normalize());
            let l = 10f64.powf(-3.0 + 9.0 * ((i * 7919) % n) as f64 / n as f64);
            let m = 10f64.powf(-3.0 + 9.0 * ((i * 104_729) % n) as f64 / n as f64);
            Asg::new(f, T::of(l), T::of(m), T::one()).expect("valid lobe")
        })
        .collect()
}

fn time<R>(name: &str, n: usize, reps: usize, mut f: impl FnMut() -> R) {
    let start = Instant::now();
    for _ in 0..reps {
        black_box(f());
    }
    let s = start.elapsed().as_secs_f64();
    println!("| {name:<28} | {:>12.3e} |", (n * reps) as f64 / s);
}

fn run<T: Real>(label: &str, n: usize, reps: usize) {
    let a = lobes::<T>(n);
    let b: Vec<_> = a.iter().rev().copied().collect();
    let sg = Sg::new(
        Vec3::new(T::zero(), T::zero(), T::one()),
        T::of(50.0),
        T::one(),
    )
    .unwrap();
    let v = Vec3::new(T::of(0.6), T::zero(), T::of(0.8));
    time(&format!("{label} eval"), n, reps * 10, || {
        a.iter().map(|g| g.eval(v)).fold(T::zero(), |s, x| s + x)
    });
    for m in IntegralMethod::ALL {
        time(&format!("{label} integral/{}", m.name()), n, reps, || {
            a.iter()
                .filter_map(|g| integral(g, m).ok())
                .fold(T::zero(), |s, x| s + x)
        });
    }
    for m in ProductMethod::ALL {
        time(&format!("{label} product/{}", m.name()), n, reps, || {
            a.iter()
                .zip(&b)
                .map(|(x, y)| product(x, y, m).lambda())
                .fold(T::zero(), |s, x| s + x)
        });
    }
    time(&format!("{label} convolve"), n, reps, || {
        a.iter()
            .filter_map(|g| convolve(g, &sg).ok())
            .map(|g| g.mu())
            .fold(T::zero(), |s, x| s + x)
    });
    time(&format!("{label} inner asg.sg"), n, reps, || {
        a.iter()
            .filter_map(|g| inner_asg_sg_paper(g, &sg).ok())
            .fold(T::zero(), |s, x| s + x)
    });
}

fn main() {
    let bench = std::env::args().any(|a| a == "--bench");
    let (n, reps) = if bench { (100_000, 5) } else { (64, 1) };
    println!("| operator (1 thread)          | elements/s   |\n|---|---|");
    run::<f64>("f64", n, reps);
    run::<f32>("f32", n, reps);
}

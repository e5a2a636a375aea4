//! Criterion benchmarks of the bulk CPU paths (`asg::bulk`) on every instruction set this CPU
//! has, beside a plain multi-threaded scalar loop (the formula inline where it is one line, else
//! the library's scalar function per element) and the library's scalar API on the same threads,
//! in elements per second (`Throughput::Elements`), so that a regression of one kernel on one
//! instruction set shows. It prints the instruction sets and the one `Bulk::new` picks.
//!
//! The ratios to the plain loop in one run, with the error of every row and the device beside
//! them, are `asg bench --bulk-only` (`--isa` picks the instruction set).
//!
//! `cargo bench --bench bulk` runs the full sizes (4,194,304 directions); without `--bench` (as
//! under `cargo test --all-targets`) criterion runs every benchmark once on a tiny batch, as a
//! smoke test.

use std::f32::consts::PI;
use std::hint::black_box;
use std::time::Duration;

use asg::bulk::{Bulk, Dirs, Isa};
use asg::math::inner::inner_asg_sg_paper;
use asg::math::integral::{integral, IntegralMethod};
use asg::math::{Asg, Frame, Sg, Vec3};
use criterion::{BenchmarkGroup, Criterion, Throughput};

type Group<'a> = BenchmarkGroup<'a, criterion::measurement::WallTime>;

/// Golden-angle unit vectors (a deterministic, even spread over the sphere).
fn spiral(n: usize) -> Vec<Vec3<f32>> {
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let (r, phi) = ((1.0 - z * z).sqrt(), i as f64 * 2.399_963_229_728_653);
            Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32)
        })
        .collect()
}

/// Lobes around the spiral's axes, bandwidths log-spaced in [1e-3, 1e6], amplitude 1.
fn lobes(n: usize) -> Vec<Asg<f32>> {
    spiral(n)
        .into_iter()
        .enumerate()
        .map(|(i, z)| {
            let b = |k: usize| 10f32.powf(-3.0 + 9.0 * ((i * k) % n) as f32 / n as f32);
            Asg::new(Frame::from_unit_axis(z), b(7919), b(104_729), 1.0).expect("valid lobe")
        })
        .collect()
}

/// `f(i, chunk)` on every core's scoped thread over equal chunks of `out` (the plain loop's
/// threading: what a user writes with `std::thread::scope`).
fn threaded(out: &mut [f32], f: impl Fn(usize, &mut [f32]) + Sync) {
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    let per = out.len().div_ceil(threads).max(1);
    std::thread::scope(|s| {
        for (k, chunk) in out.chunks_mut(per).enumerate() {
            let f = &f;
            s.spawn(move || f(k * per, chunk));
        }
    });
}

/// One benchmark of `g`: `f` writing `n` values into a buffer allocated before timing.
fn bench(g: &mut Group<'_>, name: &str, n: usize, f: impl Fn(&mut [f32])) {
    let mut out = vec![0.0f32; n];
    g.bench_function(name, |b| {
        b.iter(|| {
            f(&mut out);
            black_box(&out);
        })
    });
}

/// A benchmark per instruction set running `f`, named `bulk <what> (<isa>)`.
fn per_isa(g: &mut Group<'_>, n: usize, what: &str, f: impl Fn(&Bulk, &mut [f32])) {
    for isa in Isa::ALL {
        if let Ok(b) = Bulk::with_isa(isa) {
            bench(g, &format!("bulk {what} ({})", isa.name()), n, |o| f(&b, o));
        }
    }
}

fn group<'a>(c: &'a mut Criterion, name: &str, n: usize) -> Group<'a> {
    let mut g = c.benchmark_group(name);
    g.throughput(Throughput::Elements(n as u64));
    g
}

fn eval_dirs(c: &mut Criterion, n: usize) {
    let dirs = spiral(n);
    let [x, y, z] = [0, 1, 2].map(|k| dirs.iter().map(|v| v.to_array()[k]).collect::<Vec<_>>());
    let axis = Vec3::new(0.0, 0.6, 0.8);
    let lobe = Asg::new(Frame::from_axis(axis).expect("axis"), 8.0, 2.0, 1.5).expect("lobe");
    let f = *lobe.frame();
    let (lam, mu, amp) = (lobe.lambda(), lobe.mu(), lobe.c());
    let mut g = group(c, "eval one lobe × many directions", n);
    bench(
        &mut g,
        "plain loop c·max(v·z,0)·exp(−λ(v·x)²−μ(v·y)²)",
        n,
        |o| {
            threaded(o, |at, o| {
                for (v, o) in dirs[at..].iter().zip(o) {
                    let (a, b) = (v.dot(f.x()), v.dot(f.y()));
                    *o = amp * v.dot(f.z()).max(0.0) * (-lam * a * a - mu * b * b).exp();
                }
            })
        },
    );
    bench(&mut g, "scalar library Asg::eval", n, |o| {
        threaded(o, |at, o| {
            for (v, o) in dirs[at..].iter().zip(o) {
                *o = lobe.eval(*v);
            }
        })
    });
    per_isa(&mut g, n, "eval [Vec3]", |b, o| {
        b.eval(&lobe, Dirs::Vec3(&dirs), o).expect("bulk eval")
    });
    per_isa(&mut g, n, "eval SoA", |b, o| {
        b.eval(&lobe, Dirs::soa(&x, &y, &z), o).expect("bulk eval")
    });
    g.finish();
}

fn eval_each(c: &mut Criterion, n: usize) {
    let (each, dirs) = (lobes(n), spiral(n));
    let mut g = group(c, "eval element-wise", n);
    bench(&mut g, "plain loop (formula inline)", n, |o| {
        threaded(o, |at, o| {
            for ((g, v), o) in each[at..].iter().zip(&dirs[at..]).zip(o) {
                let f = g.frame();
                let (a, b) = (v.dot(f.x()), v.dot(f.y()));
                *o = g.c() * v.dot(f.z()).max(0.0) * (-g.lambda() * a * a - g.mu() * b * b).exp();
            }
        })
    });
    bench(&mut g, "scalar library Asg::eval", n, |o| {
        threaded(o, |at, o| {
            for ((g, v), o) in each[at..].iter().zip(&dirs[at..]).zip(o) {
                *o = g.eval(*v);
            }
        })
    });
    per_isa(&mut g, n, "eval_each", |b, o| {
        b.eval_each(&each, Dirs::Vec3(&dirs), o)
            .expect("bulk eval_each")
    });
    g.finish();
}

fn integrals(c: &mut Criterion, n: usize) {
    for (m, n) in [(IntegralMethod::Exact, n / 4), (IntegralMethod::Simple, n)] {
        let l = lobes(n);
        let mut g = group(c, &format!("integral {}", m.name()), n);
        bench(&mut g, "plain loop (scalar library integral)", n, |o| {
            threaded(o, |at, o| {
                for (g, o) in l[at..].iter().zip(o) {
                    *o = integral(g, m).unwrap_or(f32::NAN);
                }
            })
        });
        if m == IntegralMethod::Simple {
            bench(&mut g, "plain loop c·π/√(λμ) inline", n, |o| {
                threaded(o, |at, o| {
                    for (g, o) in l[at..].iter().zip(o) {
                        *o = g.c() * PI / (g.lambda() * g.mu()).sqrt();
                    }
                })
            });
        }
        per_isa(&mut g, n, "integral", |b, o| {
            b.integral(&l, m, o).expect("bulk integral")
        });
        g.finish();
    }
}

fn inner_asg_sg(c: &mut Criterion, n: usize) {
    let asgs = lobes(n);
    let sgs: Vec<Sg<f32>> = spiral(n)
        .into_iter()
        .enumerate()
        .map(|(i, p)| {
            let nu = 10f32.powf(-1.0 + 4.0 * ((i * 31) % n) as f32 / n as f32);
            Sg::new(p, nu, 1.0).expect("valid SG")
        })
        .collect();
    let mut g = group(c, "inner product ASG·SG element-wise", n);
    bench(
        &mut g,
        "plain loop (scalar library inner_asg_sg_paper)",
        n,
        |o| {
            threaded(o, |at, o| {
                for ((g, s), o) in asgs[at..].iter().zip(&sgs[at..]).zip(o) {
                    *o = inner_asg_sg_paper(g, s).unwrap_or(f32::NAN);
                }
            })
        },
    );
    per_isa(&mut g, n, "inner_asg_sg", |b, o| {
        b.inner_asg_sg(&asgs, &sgs, o).expect("bulk inner_asg_sg")
    });
    g.finish();
}

fn main() {
    let full = std::env::args().any(|a| a == "--bench");
    let scale = if full { 1 } else { 1024 };
    let isas: Vec<&str> = Isa::ALL
        .into_iter()
        .filter(|i| i.is_available())
        .map(Isa::name)
        .collect();
    println!(
        "bulk CPU paths: instruction sets on this CPU {isas:?}; Bulk::new picks {}",
        Isa::best().name()
    );
    let mut c = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1))
        .configure_from_args();
    eval_dirs(&mut c, 4_194_304 / scale);
    eval_each(&mut c, 1_048_576 / scale);
    integrals(&mut c, 1_048_576 / scale);
    inner_asg_sg(&mut c, 1_048_576 / scale);
    c.final_summary();
}

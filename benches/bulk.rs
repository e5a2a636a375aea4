//! The bulk CPU paths (`asg::bulk`) beside what a user would write instead, in one run:
//! a plain multi-threaded scalar loop (the formula inline where it is one line, else the
//! library's scalar function per element), the library's scalar API on the same threads, and
//! `Bulk` on each instruction set this CPU has. Values per second, best of 7, the variants
//! interleaved within each repetition so that a busy machine slows them alike; the ratios to
//! the plain loop are the measure (absolute numbers on shared machines vary 2–3× by the hour).
//!
//! `cargo bench --bench bulk` runs the full sizes (4,194,304 directions); without `--bench`
//! (as under `cargo test --all-targets`) it runs every row once on a tiny batch, as a smoke test.

use std::f32::consts::PI;
use std::hint::black_box;
use std::time::Instant;

use asg::bulk::{Bulk, Dirs, Isa};
use asg::math::inner::inner_asg_sg_paper;
use asg::math::integral::{integral, IntegralMethod};
use asg::math::{Asg, Frame, Sg, Vec3};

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
            Asg::new(Frame::from_unit_axis(z), b(7919), b(104_729), 1.0).unwrap()
        })
        .collect()
}

/// `f(i, chunk)` on `threads` scoped threads over equal chunks of `out` (the plain loop's
/// threading: what a user writes with `std::thread::scope`).
fn threaded(threads: usize, out: &mut [f32], f: impl Fn(usize, &mut [f32]) + Sync) {
    let per = out.len().div_ceil(threads).max(1);
    std::thread::scope(|s| {
        for (k, chunk) in out.chunks_mut(per).enumerate() {
            let f = &f;
            s.spawn(move || f(k * per, chunk));
        }
    });
}

/// One row: a name and the work it times (writing into the output slice).
type Row<'a> = (String, Box<dyn Fn(&mut [f32]) + Sync + 'a>);

/// Times every row `reps` times, interleaved, and prints values/s and the ratio to row 0.
fn table(title: &str, n: usize, reps: usize, rows: Vec<Row<'_>>) {
    let mut out = vec![0.0f32; n];
    let mut best = vec![f64::INFINITY; rows.len()];
    for _ in 0..reps {
        for (b, (_, f)) in best.iter_mut().zip(&rows) {
            let t = Instant::now();
            f(&mut out);
            *b = b.min(t.elapsed().as_secs_f64());
            black_box(&out);
        }
    }
    println!("\n{title} ({n} values, best of {reps})");
    println!("| {:<40} | {:>10} | {:>8} |", "variant", "M/s", "× plain");
    println!("|{:-<42}|{:->12}|{:->10}|", "", "", "");
    for ((name, _), t) in rows.iter().zip(&best) {
        println!(
            "| {name:<40} | {:>10.1} | {:>8.2} |",
            n as f64 / t / 1e6,
            best[0] / t
        );
    }
}

/// A row per instruction set running `f`.
fn bulk_rows<'a>(
    rows: &mut Vec<Row<'a>>,
    isas: &[Bulk],
    what: &str,
    f: impl Fn(&Bulk, &mut [f32]) + Sync + Clone + 'a,
) {
    for &b in isas {
        let f = f.clone();
        rows.push((
            format!("bulk {what} ({})", b.isa().name()),
            Box::new(move |o: &mut [f32]| f(&b, o)),
        ));
    }
}

fn main() {
    let full = std::env::args().any(|a| a == "--bench");
    let (scale, reps) = if full { (1, 7) } else { (1024, 1) };
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    let isas: Vec<Bulk> = Isa::ALL
        .into_iter()
        .filter_map(|i| Bulk::with_isa(i).ok())
        .collect();
    println!(
        "bulk CPU paths: {threads} threads (plain loops: std::thread::scope; bulk: rayon), \
         instruction sets {:?}, best {}",
        isas.iter().map(|b| b.isa().name()).collect::<Vec<_>>(),
        Isa::best().name()
    );
    // One lobe × many directions.
    let n = 4_194_304 / scale;
    let dirs = spiral(n);
    let (x, y, z): (Vec<f32>, Vec<f32>, Vec<f32>) = (
        dirs.iter().map(|v| v.x).collect(),
        dirs.iter().map(|v| v.y).collect(),
        dirs.iter().map(|v| v.z).collect(),
    );
    let g = Asg::new(
        Frame::from_axis(Vec3::new(0.0, 0.6, 0.8)).unwrap(),
        8.0,
        2.0,
        1.5,
    )
    .unwrap();
    let (fx, fy, fz, lam, mu, c) = (
        g.frame().x(),
        g.frame().y(),
        g.frame().z(),
        g.lambda(),
        g.mu(),
        g.c(),
    );
    let mut rows: Vec<Row<'_>> = vec![
        (
            "plain loop c·max(v·z,0)·exp(−λ(v·x)²−μ(v·y)²)".into(),
            Box::new(|o: &mut [f32]| {
                threaded(threads, o, |at, o| {
                    for (v, o) in dirs[at..].iter().zip(o) {
                        let (a, b) = (v.dot(fx), v.dot(fy));
                        *o = c * v.dot(fz).max(0.0) * (-lam * a * a - mu * b * b).exp();
                    }
                })
            }),
        ),
        (
            "scalar library Asg::eval".into(),
            Box::new(|o: &mut [f32]| {
                threaded(threads, o, |at, o| {
                    for (v, o) in dirs[at..].iter().zip(o) {
                        *o = g.eval(*v);
                    }
                })
            }),
        ),
    ];
    bulk_rows(&mut rows, &isas, "eval [Vec3]", |b, o| {
        b.eval(&g, Dirs::Vec3(&dirs), o).unwrap()
    });
    bulk_rows(&mut rows, &isas, "eval SoA", |b, o| {
        b.eval(&g, Dirs::soa(&x, &y, &z), o).unwrap()
    });
    table("eval: one lobe × many directions", n, reps, rows);

    // Element-wise: lobes[i] at dirs[i].
    let n = 1_048_576 / scale;
    let each = lobes(n);
    let dirs = &dirs[..n];
    let mut rows: Vec<Row<'_>> = vec![
        (
            "plain loop (formula inline)".into(),
            Box::new(|o: &mut [f32]| {
                threaded(threads, o, |at, o| {
                    for ((g, v), o) in each[at..].iter().zip(&dirs[at..]).zip(o) {
                        let f = g.frame();
                        let (a, b) = (v.dot(f.x()), v.dot(f.y()));
                        *o = g.c()
                            * v.dot(f.z()).max(0.0)
                            * (-g.lambda() * a * a - g.mu() * b * b).exp();
                    }
                })
            }),
        ),
        (
            "scalar library Asg::eval".into(),
            Box::new(|o: &mut [f32]| {
                threaded(threads, o, |at, o| {
                    for ((g, v), o) in each[at..].iter().zip(&dirs[at..]).zip(o) {
                        *o = g.eval(*v);
                    }
                })
            }),
        ),
    ];
    bulk_rows(&mut rows, &isas, "eval_each", |b, o| {
        b.eval_each(&each, Dirs::Vec3(dirs), o).unwrap()
    });
    table("eval element-wise: lobes[i] at dirs[i]", n, reps, rows);

    // Integrals.
    for (m, n) in [
        (IntegralMethod::Exact, 262_144),
        (IntegralMethod::Simple, 1_048_576),
    ] {
        let n = n / scale;
        let l = &each[..n.min(each.len())];
        let mut rows: Vec<Row<'_>> = vec![(
            "plain loop (scalar library integral)".into(),
            Box::new(move |o: &mut [f32]| {
                threaded(threads, o, |at, o| {
                    for (g, o) in l[at..].iter().zip(o) {
                        *o = integral(g, m).unwrap_or(f32::NAN);
                    }
                })
            }),
        )];
        if m == IntegralMethod::Simple {
            rows.push((
                "plain loop c·π/√(λμ) inline".into(),
                Box::new(|o: &mut [f32]| {
                    threaded(threads, o, |at, o| {
                        for (g, o) in l[at..].iter().zip(o) {
                            *o = g.c() * PI / (g.lambda() * g.mu()).sqrt();
                        }
                    })
                }),
            ));
        }
        bulk_rows(&mut rows, &isas, "integral", |b, o| {
            b.integral(l, m, o).unwrap()
        });
        table(&format!("integral/{}", m.name()), l.len(), reps, rows);
    }

    // ASG·SG inner products, element-wise.
    let n = 1_048_576 / scale;
    let sgs: Vec<Sg<f32>> = spiral(n)
        .into_iter()
        .enumerate()
        .map(|(i, p)| {
            Sg::new(
                p,
                10f32.powf(-1.0 + 4.0 * ((i * 31) % n) as f32 / n as f32),
                1.0,
            )
            .unwrap()
        })
        .collect();
    let asgs = &each[..n];
    let mut rows: Vec<Row<'_>> = vec![(
        "plain loop (scalar library inner_asg_sg_paper)".into(),
        Box::new(|o: &mut [f32]| {
            threaded(threads, o, |at, o| {
                for ((g, s), o) in asgs[at..].iter().zip(&sgs[at..]).zip(o) {
                    *o = inner_asg_sg_paper(g, s).unwrap_or(f32::NAN);
                }
            })
        }),
    )];
    bulk_rows(&mut rows, &isas, "inner_asg_sg", |b, o| {
        b.inner_asg_sg(asgs, &sgs, o).unwrap()
    });
    table("inner product ASG·SG, element-wise", n, reps, rows);
}

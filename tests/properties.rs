//! Invariants of the operators, by property tests (deterministic runner): product symmetry,
//! invariance under rotating everything, the λ/μ swap with its frame swap, and convolution with a
//! very sharp normalised SG approaching the identity.

mod common;

use asg::math::convolve::convolve;
use asg::math::inner::{inner_asg_asg, inner_asg_sg_paper};
use asg::math::integral::{integral, IntegralMethod};
use asg::math::product::{product, ProductMethod};
use asg::math::{Asg, Sg, Vec3};
use common::{log_uniform, random_asg, random_frame, rng, tilted_frame, unit_vec, Rotation};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

fn runner(cases: u32) -> TestRunner {
    TestRunner::new_with_rng(
        Config {
            cases,
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::deterministic_rng(RngAlgorithm::ChaCha),
    )
}

/// A random lobe setup: two ASGs (bandwidths log-uniform in [1e-3, 1e6]) whose axes are at most
/// `max_angle` apart, an SG, and directions, all from one seed.
#[derive(Debug, Clone)]
struct Setup {
    a: Asg<f64>,
    b: Asg<f64>,
    sg: Sg<f64>,
    dirs: Vec<Vec3<f64>>,
    rot: Rotation,
}

fn setup(seed: u64, max_angle: f64) -> Setup {
    let r = &mut rng(seed);
    let fa = random_frame(r);
    let a = random_asg(r, fa, 1.0);
    // b: a's frame tilted by up to max_angle about a random tangent direction, then twisted.
    let angle = rand::Rng::random_range(r, 0.0..max_angle);
    let fb = tilted_frame(r, &fa, angle);
    let fb = Rotation::about(fb.z(), rand::Rng::random_range(r, 0.0..6.3)).frame(&fb);
    let b = random_asg(r, fb, 2.5);
    let sg = Sg::new(unit_vec(r), log_uniform(r, 1e-2, 1e5), 0.7).unwrap();
    let mut dirs = vec![a.frame().z(), b.frame().z()];
    dirs.extend((0..16).map(|_| unit_vec(r)));
    Setup {
        a,
        b,
        sg,
        dirs,
        rot: Rotation::random(r),
    }
}

/// |x − y| within `rel` of the larger magnitude (plus a tiny absolute floor for values ≈ 0).
fn close(x: f64, y: f64, rel: f64) -> bool {
    (x - y).abs() <= rel * x.abs().max(y.abs()) + 1e-300
}

/// Runs `check` on 200 random [`Setup`]s (seeds and axis angles up to 3 rad), deterministically.
fn for_setups(check: impl Fn(Setup) -> Result<(), TestCaseError>) {
    runner(200)
        .run(&(any::<u64>(), 0.0..3.0f64), |(seed, angle)| {
            check(setup(seed, angle))
        })
        .unwrap();
}

/// Values of two lobes at the same directions agree; for directions near the lobe, the relative
/// bound; far out where the value is below `1e-12` of the peak, an absolute bound at that level.
fn same_lobe(
    p: &Asg<f64>,
    q: &Asg<f64>,
    dirs: &[Vec3<f64>],
    rel: f64,
) -> Result<(), TestCaseError> {
    let peak = p.c().max(q.c());
    for &v in dirs.iter().chain([p.frame().z(), q.frame().z()].iter()) {
        let (x, y) = (p.eval(v), q.eval(v));
        prop_assert!(
            close(x, y, rel) || (x - y).abs() <= 1e-12 * peak,
            "at {v:?}: {x} vs {y}\n{p:?}\n{q:?}"
        );
    }
    Ok(())
}

/// Every product method gives the same lobe (within 1e-6, [`same_lobe`]) for both pairs.
fn same_products(
    (a, b): (&Asg<f64>, &Asg<f64>),
    (c, d): (&Asg<f64>, &Asg<f64>),
    dirs: &[Vec3<f64>],
) -> Result<(), TestCaseError> {
    for m in ProductMethod::ALL {
        same_lobe(&product(a, b, m), &product(c, d, m), dirs, 1e-6)?;
    }
    Ok(())
}

#[test]
fn product_is_symmetric() {
    for_setups(|s| same_products((&s.a, &s.b), (&s.b, &s.a), &s.dirs));
}

#[test]
fn operators_are_rotation_invariant() {
    for_setups(|s| {
        let r = s.rot;
        let (ra, rb, rsg) = (r.asg(&s.a), r.asg(&s.b), r.sg(&s.sg));
        let rdirs: Vec<_> = s.dirs.iter().map(|&v| r.apply(v)).collect();
        // Evaluation: G_R(R v) = G(v).
        for (&v, &rv) in s.dirs.iter().zip(&rdirs) {
            prop_assert!(close(s.a.eval(v), ra.eval(rv), 1e-8) || s.a.eval(v) < 1e-250);
        }
        for m in ProductMethod::ALL {
            let (p, rp) = (product(&s.a, &s.b, m), product(&ra, &rb, m));
            for (&v, &rv) in s.dirs.iter().zip(&rdirs) {
                let (x, y) = (p.eval(v), rp.eval(rv));
                prop_assert!(
                    close(x, y, 1e-6) || (x - y).abs() <= 1e-12 * p.c().max(rp.c()),
                    "{m:?} at {v:?}: {x} vs {y}"
                );
            }
            let (i, ri) = (
                inner_asg_asg(&s.a, &s.b, m, IntegralMethod::Exact).unwrap(),
                inner_asg_asg(&ra, &rb, m, IntegralMethod::Exact).unwrap(),
            );
            prop_assert!(close(i, ri, 1e-6), "{m:?} inner {i} vs {ri}");
        }
        let (c, rc) = (convolve(&s.a, &s.sg).unwrap(), convolve(&ra, &rsg).unwrap());
        for (&v, &rv) in s.dirs.iter().zip(&rdirs) {
            prop_assert!(close(c.eval(v), rc.eval(rv), 1e-8) || c.eval(v) < 1e-250);
        }
        let (i, ri) = (
            inner_asg_sg_paper(&s.a, &s.sg).unwrap(),
            inner_asg_sg_paper(&ra, &rsg).unwrap(),
        );
        prop_assert!(close(i, ri, 1e-8) || i < 1e-250, "inner asg.sg {i} vs {ri}");
        Ok(())
    });
}

#[test]
fn lambda_mu_swap_with_frame_swap_is_the_same_lobe() {
    for_setups(|s| {
        let swap = |g: &Asg<f64>| {
            Asg::with_log_amplitude(g.frame().swapped(), g.mu(), g.lambda(), g.log_c()).unwrap()
        };
        let (sa, sb) = (swap(&s.a), swap(&s.b));
        same_lobe(&s.a, &sa, &s.dirs, 1e-12)?;
        same_lobe(&s.a, &s.a.sorted(), &s.dirs, 1e-12)?;
        for m in IntegralMethod::ALL {
            if let (Ok(x), Ok(y)) = (integral(&s.a, m), integral(&sa, m)) {
                prop_assert!(close(x, y, 1e-12), "{m:?}: {x} vs {y}");
            }
        }
        same_products((&s.a, &s.b), (&sa, &sb), &s.dirs)
    });
}

#[test]
fn convolution_with_a_sharp_normalised_sg_approaches_the_identity() {
    // A kernel c·exp(2ν(u·v − 1)) with c = ν/π integrates to ≈ 1; as ν grows the convolution
    // tends to the lobe itself, with relative error O(max(λ, μ)/ν).
    runner(100)
        .run(&any::<u64>(), |seed| {
            let r = &mut rng(seed);
            let g = Asg::new(
                random_frame(r),
                log_uniform(r, 1e-3, 1e3),
                log_uniform(r, 1e-3, 1e3),
                1.0,
            )
            .unwrap();
            let mut last = f64::INFINITY;
            for nu in [1e5, 1e7, 1e9] {
                let kernel = Sg::new(g.frame().z(), nu, nu / std::f64::consts::PI).unwrap();
                let c = convolve(&g, &kernel).unwrap();
                let bw = g.lambda().max(g.mu());
                let err = ((c.lambda() - g.lambda()).abs() / bw)
                    .max((c.mu() - g.mu()).abs() / bw)
                    .max((c.log_c() - g.log_c()).abs());
                prop_assert!(err <= 2.0 * bw / nu + 1e-12, "nu={nu}: err {err} for {g:?}");
                prop_assert!(err <= last);
                last = err;
            }
            Ok(())
        })
        .unwrap();
}

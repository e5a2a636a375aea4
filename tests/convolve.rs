//! Convolution of an ASG with an SG against ground truth (`reference::convolve_at`, quadrature of
//! `∫ G(u) exp(2ν(u·v − 1)) du`), on the supplemental's 14 Fig. 6 triples (λ, μ, ν): the relative
//! error at the peak and the largest error along profiles in x, y and the diagonal, relative to the
//! peak (docs/math.md §4).

mod common;

use asg::math::convolve::convolve;
use asg::math::{Sg, Vec3};
use asg::reference;
use common::{asg, random_frame, rng};

/// (λ, μ, ν, bound on |peak rel err|, bound on max |err|/peak). Bounds: measured here (printed)
/// + 20 %; docs/math.md §4 lists the measured numbers.
const TRIPLES: [(f64, f64, f64, f64, f64); 14] = [
    (100.0, 1.0, 1.0, 1.01e-01, 3.19e-01),
    (100.0, 1.0, 10.0, 2.09e-02, 3.32e-02),
    (100.0, 1.0, 100.0, 3.53e-03, 3.53e-03),
    (40.0, 1.0, 1.0, 1.04e-01, 3.20e-01),
    (40.0, 1.0, 10.0, 2.32e-02, 3.36e-02),
    (20.0, 1.0, 10.0, 2.69e-02, 3.41e-02),
    (10.0, 1.0, 100.0, 5.45e-03, 5.45e-03),
    (40.0, 10.0, 1.0, 2.63e-03, 1.85e-01),
    (40.0, 10.0, 20.0, 8.11e-03, 1.66e-02),
    (40.0, 10.0, 100.0, 4.01e-03, 4.19e-03),
    (100.0, 10.0, 100.0, 3.12e-03, 4.19e-03),
    (100.0, 10.0, 10.0, 6.77e-03, 2.65e-02),
    (100.0, 20.0, 50.0, 3.54e-03, 6.95e-03),
    (100.0, 50.0, 20.0, 1.61e-03, 1.05e-02),
];

#[test]
fn fig6_triples_match_ground_truth() {
    let r = &mut rng(6);
    for (l, m, nu, peak_bound, profile_bound) in TRIPLES {
        let g = asg(random_frame(r), l, m);
        let kernel = Sg::new(Vec3::new(0.0, 0.0, 1.0), nu, 1.0).unwrap();
        let c = convolve(&g, &kernel).unwrap();
        let f = g.frame();
        let truth_at = |v: Vec3<f64>| {
            let e = reference::convolve_at(&g, &kernel, v);
            assert!(e.rel_error() < 1e-7, "reference not converged: {e:?}");
            e.value
        };
        let peak = truth_at(f.z());
        let peak_err = c.eval(f.z()) / peak - 1.0;
        let reach = 3.0f64.min(4.0 / c.lambda().min(c.mu()).sqrt());
        let mut worst = 0.0f64;
        for dir in [f.x(), f.y(), (f.x() + f.y()).normalize()] {
            for k in 0..15 {
                let t = reach * k as f64 / 14.0;
                let v = f.z() * t.cos() + dir * t.sin();
                worst = worst.max((c.eval(v) - truth_at(v)).abs() / peak);
            }
        }
        println!(
            "({l},{m})*SG({nu}): bandwidths ({:.3}, {:.3}); peak rel err {peak_err:+.2e}, max |err|/peak {worst:.2e}",
            c.lambda(),
            c.mu()
        );
        assert!(
            peak_err.abs() <= peak_bound,
            "({l},{m},{nu}): peak {peak_err:+.3e} > {peak_bound}"
        );
        assert!(
            worst <= profile_bound,
            "({l},{m},{nu}): profile {worst:.3e} > {profile_bound}"
        );
    }
}

#[test]
fn sharp_kernels_are_reliable() {
    // docs/math.md §4's rule of thumb: within 3 % for ν ≥ 10, on random lobes with λ, μ ≥ 1.
    let r = &mut rng(16);
    for _ in 0..12 {
        let (l, m) = (
            common::log_uniform(r, 1.0, 1e3),
            common::log_uniform(r, 1.0, 1e3),
        );
        let nu = common::log_uniform(r, 10.0, 1e4);
        let g = asg(random_frame(r), l, m);
        let kernel = Sg::new(Vec3::new(0.0, 0.0, 1.0), nu, 2.0).unwrap();
        let c = convolve(&g, &kernel).unwrap();
        let truth = reference::convolve_at(&g, &kernel, g.frame().z()).value;
        let e = c.eval(g.frame().z()) / truth - 1.0;
        assert!(e.abs() < 3e-2, "({l:.2},{m:.2})*SG({nu:.1}): {e:+.3e}");
    }
}

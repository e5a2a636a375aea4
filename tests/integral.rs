//! The integral methods against ground truth: the 2-D sphere quadrature of `reference` (random
//! frames) and its exact 1-D reduction. Also reproduces the error of the supplemental's printed
//! rational F, against F integrated from its definition.

mod common;

use asg::math::integral::{f_exact, f_paper, f_refit, integral, unit_integral, IntegralMethod, K3};
use asg::math::Asg;
use asg::reference::{self, quad};
use common::{pairs, random_frame, rng};

/// docs/math.md §2.5's bandwidth grid.
const GRID: [f64; 16] = [
    1e-3, 0.01, 0.1, 0.3, 1.0, 2.0, 3.0, 5.0, 10.0, 20.0, 50.0, 100.0, 1e3, 1e4, 1e5, 1e6,
];

/// Worst signed relative error of a method over the grid pairs λ ≥ μ with μ ≥ `mu_min`, against
/// the 1-D reduction, as (error, λ, μ).
fn worst(method: IntegralMethod, mu_min: f64) -> (f64, f64, f64) {
    let mut w = (0.0f64, 0.0, 0.0);
    for &l in &GRID {
        for &m in GRID.iter().filter(|&&m| m <= l && m >= mu_min) {
            let truth = reference::integral_1d(l, m).value;
            let e = unit_integral(l, m, method) / truth - 1.0;
            if e.abs() > w.0.abs() {
                w = (e, l, m);
            }
        }
    }
    w
}

/// `F(a) = ∫_0^{2π} exp(−a cos²φ) dφ` from its definition (supplemental §4), adaptively.
fn f_truth(a: f64) -> f64 {
    let w = (1.0 / (1.0 + a)).sqrt();
    let mut bp = Vec::new();
    for c in [std::f64::consts::FRAC_PI_2, 1.5 * std::f64::consts::PI] {
        quad::graded(c, w, 0.0, std::f64::consts::TAU, &mut bp);
    }
    let opts = quad::Options {
        rel_tol: 1e-13,
        ..quad::Options::default()
    };
    quad::integrate(
        |p| (-a * p.cos().powi(2)).exp(),
        0.0,
        std::f64::consts::TAU,
        &bp,
        &opts,
    )
    .value
}

#[test]
fn exact_is_within_1e_4_everywhere_against_sphere_quadrature() {
    // Random frames, the full grid λ, μ ∈ [1e-3, 1e6] (any order), c = 1.7: the 2-D reference.
    let r = &mut rng(1);
    let mut worst = 0.0f64;
    for (l, m) in pairs(&GRID) {
        let g = Asg::new(random_frame(r), l, m, 1.7).unwrap();
        let truth = reference::integral(&g);
        assert!(
            truth.rel_error() < 1e-8,
            "reference not converged at ({l},{m}): {truth:?}"
        );
        for (e, prec) in [
            (
                integral(&g, IntegralMethod::Exact).unwrap() / truth.value - 1.0,
                "f64",
            ),
            (
                integral(&g.cast::<f32>(), IntegralMethod::Exact).unwrap() as f64 / truth.value
                    - 1.0,
                "f32",
            ),
        ] {
            assert!(
                e.abs() <= 1e-4,
                "{prec} exact at ({l},{m}): rel err {e:.3e}"
            );
            worst = worst.max(e.abs());
        }
    }
    println!("exact: worst |rel err| over the 16x16 grid, f64 and f32: {worst:.2e}");
}

#[test]
fn exact_is_within_1e_4_on_a_dense_sweep() {
    // Denser than the grid: 10 points per decade in both, λ ≥ μ, against the 1-D reduction.
    let mut worst = (0.0f64, 0.0, 0.0);
    for i in 0..=90 {
        for j in 0..=i {
            let (l, m) = (
                1e-3 * 10f64.powf(i as f64 / 10.0),
                1e-3 * 10f64.powf(j as f64 / 10.0),
            );
            let e = unit_integral(l, m, IntegralMethod::Exact) / reference::integral_1d(l, m).value
                - 1.0;
            if e.abs() > worst.0.abs() {
                worst = (e, l, m);
            }
        }
    }
    println!(
        "exact, dense sweep: worst {:.2e} at ({:.3e}, {:.3e})",
        worst.0, worst.1, worst.2
    );
    assert!(worst.0.abs() <= 1e-4 && worst.0.abs() > 1e-7, "{worst:?}");
}

#[test]
fn closed_forms_match_the_reference_table() {
    // docs/math.md §2.5 (worst signed relative error per μ range; bounds = table + ~25 %).
    let cases: [(IntegralMethod, f64, f64); 12] = [
        (IntegralMethod::Closed(K3::Printed), 1.0, 5.3e-2),
        (IntegralMethod::Closed(K3::Printed), 3.0, 2.9e-3),
        (IntegralMethod::Closed(K3::Printed), 10.0, 3.3e-7),
        (IntegralMethod::Closed(K3::Curvature), 1.0, 1.6e-2),
        (IntegralMethod::Closed(K3::Curvature), 3.0, 5.4e-4),
        (IntegralMethod::Closed(K3::Curvature), 10.0, 2.7e-8),
        (IntegralMethod::Paper, 1.0, 0.19),
        (IntegralMethod::Paper, 3.0, 1.5e-2),
        (IntegralMethod::Paper, 10.0, 9.8e-6),
        (IntegralMethod::Simple, 1.0, 0.73),
        (IntegralMethod::Simple, 3.0, 6.5e-2),
        (IntegralMethod::Simple, 10.0, 5.7e-5),
    ];
    for (m, mu_min, bound) in cases {
        let (e, l, mu) = worst(m, mu_min);
        println!(
            "{:<10} mu >= {mu_min:<3}: worst {e:+.2e} at ({l}, {mu})",
            m.name()
        );
        assert!(
            e.abs() <= bound,
            "{m:?}, mu >= {mu_min}: {e:+.3e} at ({l},{mu}) > {bound}"
        );
        // ...and not far below it: the table is reproduced, not just bounded.
        assert!(
            e.abs() >= bound / 3.0,
            "{m:?}, mu >= {mu_min}: {e:+.3e} suspiciously small"
        );
    }
    // Refit: as closed with k3 = λ/μ plus the fit's 3.5e-4 on F, damped by e^{−μ}.
    let (e, _, _) = worst(IntegralMethod::Refit, 3.0);
    assert!(e.abs() <= 1e-3, "refit {e}");
    // The closed form is invalid for μ ≪ 1 (docs/math.md §2.5): (1, 1e-4) → 134.9 vs 2.518.
    let (closed, truth) = (
        unit_integral(1.0f64, 1e-4, IntegralMethod::Closed(K3::Printed)),
        reference::integral_1d(1.0, 1e-4).value,
    );
    assert!(
        (closed - 134.9).abs() < 0.1 && (truth - 2.518).abs() < 1e-3,
        "{closed} {truth}"
    );
    // Simple obeys its bound e^{−μ}/(1 − e^{−μ}) (docs/math.md §2.4) for every pair.
    for &l in &GRID {
        for &m in GRID.iter().filter(|&&m| m <= l) {
            let e = unit_integral(l, m, IntegralMethod::Simple)
                / reference::integral_1d(l, m).value
                - 1.0;
            assert!(
                e >= -1e-12 && e <= 1.0001 * (-m).exp() / -(-m).exp_m1() + 1e-12,
                "simple ({l},{m}): {e}"
            );
        }
    }
}

#[test]
fn published_rational_f_is_off_by_up_to_4x() {
    // docs/math.md §2.3 ("Surprise 2"): ratio printed-rational / exact F.
    let expected = [
        (0.0, 0.9999),
        (0.2, 0.9996),
        (0.5, 0.9875),
        (1.0, 0.8982),
        (2.0, 0.6378),
        (10.0, 0.301),
        (100.0, 0.2541),
        (1e4, 0.2499),
    ];
    for (a, ratio) in expected {
        let truth = f_truth(a);
        let got = f_paper(a) / truth;
        println!("F_paper({a}) / F({a}) = {got:.4}");
        assert!(
            (got - ratio).abs() < 6e-4,
            "a={a}: ratio {got} vs published-check {ratio}"
        );
        // The exact F used by `closed` is F itself (A&S i0e: 4.7e-7).
        assert!((f_exact(a) / truth - 1.0).abs() < 5e-7, "f_exact({a})");
    }
    // The paper's own integral values at its μ = 1 bandwidth pairs: +14 … +15 %, exact F
    // +0.6 … +1.2 %, π/√(λμ) +19 … +20 % (docs/math.md §2.5).
    for l in [10.0, 50.0, 100.0, 1000.0] {
        let truth = reference::integral_1d(l, 1.0).value;
        let rel = |m| unit_integral::<f64>(l, 1.0, m) / truth - 1.0;
        let (p, c, s) = (
            rel(IntegralMethod::Paper),
            rel(IntegralMethod::Closed(K3::Printed)),
            rel(IntegralMethod::Simple),
        );
        println!("(λ, μ) = ({l}, 1): paper {p:+.3}, closed {c:+.4}, simple {s:+.3}");
        assert!((0.135..0.155).contains(&p), "paper at ({l},1): {p}");
        assert!((0.005..0.013).contains(&c), "closed at ({l},1): {c}");
        assert!((0.185..0.205).contains(&s), "simple at ({l},1): {s}");
    }
}

#[test]
fn refit_rational_f_is_within_4e_4() {
    let mut worst = 0.0f64;
    for i in 0..=120 {
        let a = if i == 0 {
            0.0
        } else {
            1e-3 * 10f64.powf(i as f64 / 10.0)
        };
        let truth = if a > 1e6 { f_exact(a) } else { f_truth(a) };
        worst = worst.max((f_refit(a) / truth - 1.0).abs());
        // The printed form in f32 must not collapse to 0 at huge a (docs/math.md §8.3).
        assert!(f_paper(a as f32) > 0.0 && f_refit(a as f32) > 0.0);
    }
    println!("refit F: worst relative error on [0, 1e9]: {worst:.2e}");
    assert!(worst < 4e-4, "{worst}");
}

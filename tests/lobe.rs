//! Lobe evaluation and the SG ↔ ASG mapping (supplemental §1, its Fig. 1 cases; docs/math.md §1.2),
//! against the exact SG and ground-truth integrals.

mod common;

use asg::math::integral::{integral, sg_integral, IntegralMethod};
use asg::math::lobe::{asg_to_sg, sg_to_asg};
use asg::math::{Asg, Frame, Sg, Vec3};
use asg::reference;
use common::{random_frame, rng, unit_vec, worst_of, Rotation};

#[test]
fn sg_vs_equal_bandwidth_asg_matches_the_supplemental_cases() {
    // max |SG − ASG[ν,ν]| over θ (peak 1), docs/math.md §1.2 (C1); bounds +10 %, and reproduced
    // to within 10 % below too.
    let cases = [
        (2.0, 6.1e-2),
        (5.0, 2.4e-2),
        (10.0, 1.2e-2),
        (30.0, 3.9e-3),
        (100.0, 1.2e-3),
        (1000.0, 1.2e-4),
    ];
    let r = &mut rng(3);
    for (nu, expected) in cases {
        let axis = unit_vec(r);
        let sg = Sg::new(axis, nu, 1.0).unwrap();
        let a = sg_to_asg(&sg);
        assert_eq!((a.lambda(), a.mu()), (nu, nu));
        let f = a.frame();
        let mut worst = 0.0f64;
        for k in 0..=20000 {
            let t = std::f64::consts::PI * k as f64 / 20000.0;
            let v = f.z() * t.cos() + f.x() * t.sin();
            worst = worst.max((sg.eval(v) - a.eval(v)).abs());
        }
        println!("nu={nu}: max |SG - ASG| = {worst:.2e}");
        assert!(
            worst <= 1.1 * expected && worst >= 0.9 * expected,
            "nu={nu}: {worst:.3e} vs {expected}"
        );
    }
}

#[test]
fn sg_and_asg_integrals_differ_as_measured() {
    // SG: π(1 − e^{−4ν})/ν; ASG[ν,ν]: π(1 − e^{−ν})/ν: −13.5 % (2), −0.67 % (5), −4.5e-5 (10).
    for (nu, expected) in [(2.0, -0.135), (5.0, -6.7e-3), (10.0, -4.5e-5)] {
        let sg = Sg::new(Vec3::new(0.0, 0.0, 1.0), nu, 1.0).unwrap();
        let sg_truth = reference::sphere::integrate(
            |v| sg.eval(v),
            &asg::math::Frame::from_axis(sg.axis()).unwrap(),
            &reference::Hint::of_sg(&sg),
            reference::Tolerance::default(),
        )
        .value;
        let asg_truth = reference::integral(&sg_to_asg(&sg)).value;
        let d = asg_truth / sg_truth - 1.0;
        assert!(
            (d / expected - 1.0).abs() < 0.03,
            "nu={nu}: {d:.3e} vs {expected}"
        );
        // The exact closed forms agree with the quadrature.
        assert!((sg_integral(&sg) / sg_truth - 1.0).abs() < 1e-9);
        let exact = integral(&sg_to_asg(&sg), IntegralMethod::Exact).unwrap();
        assert!((exact / asg_truth - 1.0).abs() < 1e-4);
    }
}

#[test]
fn asg_to_sg_keeps_axis_amplitude_and_large_bandwidth_integral() {
    let r = &mut rng(9);
    for _ in 0..50 {
        let g = Asg::new(
            random_frame(r),
            common::log_uniform(r, 20.0, 1e5),
            common::log_uniform(r, 20.0, 1e5),
            3.0,
        )
        .unwrap();
        let s = asg_to_sg(&g);
        assert_eq!(s.axis(), g.frame().z());
        assert!((s.c() - 3.0).abs() < 1e-12);
        // Both integrals tend to π c/√(λμ) for large bandwidths: within 3 % here (λ, μ ≥ 20).
        let (ia, is) = (reference::integral(&g).value, sg_integral(&s));
        assert!((ia / is - 1.0).abs() < 3e-2, "{ia} vs {is}");
    }
}

#[test]
fn evaluation_is_stable_for_huge_bandwidths_and_amplitudes() {
    // docs/math.md §8.4/8.5: no overflow from e^{+λ}; the SG at ν = 1e6 keeps f32 accuracy
    // (the naive exp(2ν(v·p − 1)) is 10 % off there, C18).
    let r = &mut rng(12);
    let worst = worst_of(r, 2000, |r| {
        let p = unit_vec(r);
        let sg = Sg::new(p, 1e6, 1.0).unwrap();
        let t = unit_vec(r);
        let v = (p + (t - p * t.dot(p)).normalize() * rand::Rng::random_range(r, 0.0..2.5e-3))
            .normalize();
        let exact = sg.eval(v);
        let f32v = sg.cast::<f32>().eval(v.cast::<f32>()) as f64;
        (exact > 1e-30).then(|| (f32v / exact - 1.0).abs())
    });
    println!("f32 SG at nu=1e6: worst rel err {worst:.2e}");
    // f32 rounding of v itself (6e-8 per component) moves ν|v − p|² by up to ~2·ν·|v−p|·6e-8.
    assert!(worst < 1e-3, "{worst}");
    for c in [1e-30f32, 1.0, 1e30] {
        let g = Asg::new(common::identity_frame(), 1e6f32, 1e6, c).unwrap();
        assert_eq!(g.eval(Vec3::new(0.0, 0.0, 1.0)), c);
        assert_eq!(g.eval(Vec3::new(0.6, 0.0, 0.8)), 0.0);
        assert!(g.log_eval(Vec3::new(0.6, 0.0, 0.8)).is_finite());
    }
    // Rotation of a frame keeps the lobe valid.
    let rot = Rotation::random(r);
    let g = Asg::new(random_frame(r), 10.0, 2.0, 1.0).unwrap();
    let v = unit_vec(r);
    assert!((rot.asg(&g).eval(rot.apply(v)) - g.eval(v)).abs() < 1e-12);
}

#[test]
fn bad_lobes_are_rejected_with_what_and_why() {
    let f = common::identity_frame::<f64>();
    for (l, m, c, what) in [
        (-1.0, 1.0, 1.0, "lambda"),
        (1.0, f64::NAN, 1.0, "mu"),
        (1.0, 1.0, -2.0, "amplitude"),
        (f64::INFINITY, 1.0, 1.0, "lambda"),
    ] {
        let e = Asg::new(f, l, m, c).unwrap_err().to_string();
        assert!(e.contains(what), "{e}");
    }
    let e = Sg::new(Vec3::new(0.0, 0.0, 2.0), 1.0, 1.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("length"), "{e}");
    let e = asg::math::Frame::new(
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.6, 0.8, 0.0),
        Vec3::new(0.0, 0.0, 1.0),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("orthogonal"), "{e}");
}

/// Bandwidths above `max_bandwidth` (√MAX / 4) are typed errors (the fuzzer's λ = f64::MAX gave
/// the paper product an infinite bandwidth); the ceiling itself is accepted, in both precisions.
#[test]
fn bandwidth_ceiling_is_a_typed_error() {
    use asg::math::lobe::max_bandwidth;
    let max64 = max_bandwidth::<f64>();
    assert!(max64 > 3.3e153 && max64 < 3.4e153, "{max64}");
    let f = Frame::<f64>::from_axis(Vec3::new(0.0, 0.0, 1.0)).unwrap();
    assert!(Asg::new(f, max64, max64, 1.0).is_ok());
    for big in [max64 * 1.0001, 1e200, f64::MAX] {
        let e = Asg::new(f, big, 1.0, 1.0).unwrap_err().to_string();
        assert!(e.contains("lambda") && e.contains("max_bandwidth"), "{e}");
        assert!(Asg::new(f, 1.0, big, 1.0).is_err());
        assert!(Sg::new(Vec3::new(0.0, 0.0, 1.0), big, 1.0).is_err());
    }
    let max32 = max_bandwidth::<f32>();
    assert!(max32 > 4.5e18 && max32 < 4.7e18, "{max32}");
    let f32f = Frame::<f32>::from_axis(Vec3::new(0.0, 0.0, 1.0)).unwrap();
    assert!(Asg::new(f32f, max32, 1.0, 1.0).is_ok());
    assert!(Asg::new(f32f, max32 * 1.01, 1.0, 1.0).is_err());
}

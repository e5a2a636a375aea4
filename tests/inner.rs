//! Inner products against ground truth (sphere quadrature of the pointwise product,
//! docs/math.md §5).

mod common;

use asg::math::inner::{
    inner_asg_asg, inner_asg_sg, inner_asg_sg_paper, inner_asg_sg_with, inner_sg_sg, InnerSgMethod,
};
use asg::math::integral::IntegralMethod;
use asg::math::product::ProductMethod;
use asg::math::{Asg, Sg, Vec3};
use asg::reference;
use common::{log_uniform, random_frame, rng, tilted, unit_vec, worst_of};

#[test]
fn sg_sg_is_exact_including_antipodal_and_sharp() {
    let r = &mut rng(21);
    let worst = worst_of(r, 40, |r| {
        let p1 = unit_vec(r);
        let (n1, n2) = (log_uniform(r, 1e-3, 1e4), log_uniform(r, 1e-3, 1e4));
        // Partner axes: random, near, antipodal.
        let partners = [unit_vec(r), (p1 + unit_vec(r) * 0.01).normalize(), -p1];
        let errors = partners.map(|p2| {
            let (a, b) = (Sg::new(p1, n1, 1.5).unwrap(), Sg::new(p2, n2, 0.5).unwrap());
            let truth = reference::inner_sg_sg(&a, &b);
            let got = inner_sg_sg(&a, &b).unwrap();
            if truth.value < 1e-280 {
                assert!(got < 1e-270, "{got} vs {truth:?}");
                return 0.0;
            }
            let e = (got / truth.value - 1.0).abs();
            assert!(e < 1e-8, "({n1}, {n2}): {got} vs {truth:?}");
            e
        });
        Some(errors.into_iter().fold(0.0, f64::max))
    });
    println!("sg.sg worst rel err {worst:.1e}");
}

/// The paper's convolution route (`inner_asg_sg_paper`, docs/math.md §5, C7).
#[test]
fn asg_sg_is_within_2_percent_near_the_axis_for_sharp_lights() {
    // docs/math.md §5 (C7): within 1–2 % near the axis for ν ≥ 10; exactly 0 for p·z ≤ 0.
    let r = &mut rng(22);
    let mut worst = 0.0f64;
    for _ in 0..30 {
        let g = Asg::new(
            random_frame(r),
            log_uniform(r, 1.0, 1e3),
            log_uniform(r, 1.0, 1e3),
            2.0,
        )
        .unwrap();
        let nu = log_uniform(r, 10.0, 1e3);
        // Light within a fraction of the lobe's width of its axis.
        let f = g.frame();
        let w = 0.5 / (1.0 + g.lambda().max(g.mu())).sqrt();
        let p = (f.z()
            + f.x() * (w * r.random_range(-1.0..1.0))
            + f.y() * (w * r.random_range(-1.0..1.0)))
        .normalize();
        let sg = Sg::new(p, nu, 3.0).unwrap();
        let truth = reference::inner_asg_sg(&g, &sg).value;
        let e = inner_asg_sg_paper(&g, &sg).unwrap() / truth - 1.0;
        worst = worst.max(e.abs());
        assert!(e.abs() < 2e-2, "{g:?} {sg:?}: {e:+.3e}");
    }
    println!("asg.sg near the axis, nu >= 10: worst {worst:.2e}");
    // The documented limitation: 0 behind the lobe, where the truth is not (λ=10, μ=1, ν=1, 95°).
    let g = Asg::new(common::identity_frame(), 10.0, 1.0, 1.0).unwrap();
    let t = 95f64.to_radians();
    let sg = Sg::new(Vec3::new(t.sin(), 0.0, t.cos()), 1.0, 1.0).unwrap();
    assert_eq!(inner_asg_sg_paper(&g, &sg).unwrap(), 0.0);
    let truth = reference::inner_asg_sg(&g, &sg).value;
    let on_axis =
        reference::inner_asg_sg(&g, &Sg::new(Vec3::new(0.0, 0.0, 1.0), 1.0, 1.0).unwrap()).value;
    println!("asg.sg at 95 deg: truth {truth:.3} (on-axis {on_axis:.3}), operator 0");
    assert!(truth > 0.05 && truth / on_axis > 0.1, "{truth} {on_axis}");
}

#[test]
fn asg_asg_tracks_the_product_integral() {
    // ⟨G1, G2⟩ = ∫ product lobe: accuracy is the product's integral error (docs/math.md §3.3);
    // the Laplace route is the better one. Fig. 5 pairs at tilts 0/15/30°, no twist.
    let mut worst = [0.0f64; 2];
    for (l1, m1, l2, m2) in [
        (3.0, 3.0, 3.0, 3.0),
        (10.0, 1.0, 50.0, 1.0),
        (1000.0, 1.0, 1.0, 1.0),
        (100.0, 10.0, 100.0, 10.0),
    ] {
        let a = common::asg(common::identity_frame(), l1, m1);
        for tilt in [0.0, 15.0, 30.0] {
            let b = tilted(l2, m2, tilt, 0.0);
            let truth = reference::inner_asg_asg(&a, &b).value;
            for (k, m) in [ProductMethod::Paper, ProductMethod::Laplace]
                .into_iter()
                .enumerate()
            {
                let e = inner_asg_asg(&a, &b, m, IntegralMethod::Exact).unwrap() / truth - 1.0;
                worst[k] = worst[k].max(e.abs());
            }
        }
    }
    println!(
        "asg.asg worst |rel err|: paper {:.2e}, laplace {:.2e}",
        worst[0], worst[1]
    );
    assert!(
        worst[1] < 0.09 && worst[0] < 0.28 && worst[1] < worst[0],
        "{worst:?}"
    );
}

use rand::Rng;

/// The default ASG·SG inner product (`inner_asg_sg`, the Laplace route) against quadrature over
/// contract ν from 0.1 to 1e4 and SG axes from 0° to 180° off the ASG axis (tilted in the λ plane,
/// the μ plane and between), beside the convolution route (`paper`): the table this prints is the
/// README's; the bound is the measured worst with a margin, checked from below too.
/// Values below 1e-6 of the on-axis value count absolutely (relative error of a vanishing tail is
/// noise for shading).
#[test]
fn asg_sg_laplace_holds_for_wide_and_off_axis_sgs() {
    let asgs = [(44.45, 450.0), (10.0, 1.0), (1000.0, 100.0), (2.0, 0.5)];
    let nus = [0.1, 0.5, 2.0, 10.0, 100.0, 1e4];
    let angles = [
        0.0, 30.0, 60.0, 80.0, 89.0, 91.0, 100.0, 120.0, 150.0, 180.0,
    ];
    // Worst of laplace on the sharp ASGs (λ, μ ≥ 44), of laplace on the wide ones, of paper.
    let mut worst = [0.0f64; 3];
    for &(l, m) in &asgs {
        let g = Asg::new(common::identity_frame(), l, m, 1.0).unwrap();
        for &nu in &nus {
            let mut row = [String::new(), String::new()];
            for &deg in &angles {
                let mut e_max = [0.0f64; 2];
                for tw in [0.0f64, 45.0, 90.0] {
                    let (t, w) = (f64::to_radians(deg), tw.to_radians());
                    let p = Vec3::new(t.sin() * w.cos(), t.sin() * w.sin(), t.cos());
                    let sg = Sg::new(p, nu, 1.0).unwrap();
                    let on = Sg::new(Vec3::new(0.0, 0.0, 1.0), nu, 1.0).unwrap();
                    let truth = reference::inner_asg_sg(&g, &sg).value;
                    let scale = reference::inner_asg_sg(&g, &on).value;
                    let default = inner_asg_sg(&g, &sg).unwrap();
                    let laplace = inner_asg_sg_with(&g, &sg, InnerSgMethod::Laplace).unwrap();
                    assert_eq!(default, laplace, "the default is the Laplace route");
                    let paper = inner_asg_sg_with(&g, &sg, InnerSgMethod::Paper).unwrap();
                    for (k, got) in [default, paper].into_iter().enumerate() {
                        let e = (got - truth).abs() / truth.max(1e-6 * scale);
                        e_max[k] = e_max[k].max(e);
                    }
                }
                let sharp = l.min(m) >= 44.0;
                worst[if sharp { 0 } else { 1 }] = worst[if sharp { 0 } else { 1 }].max(e_max[0]);
                worst[2] = worst[2].max(e_max[1]);
                for k in 0..2 {
                    row[k] += &format!(" {:8.1e}", e_max[k]);
                }
            }
            println!("({l}, {m}) nu {nu:7}: laplace{}", row[0]);
            println!("({l}, {m}) nu {nu:7}: paper  {}", row[1]);
        }
    }
    println!(
        "angles {angles:?}; worst laplace sharp {:.2e}, wide {:.2e}; paper {:.2e}",
        worst[0], worst[1], worst[2]
    );
    // Measured: 1.2e-3 (sharp), 7.9e-2 (wide: (10, 1), (2, 0.5) under an SG of ν 100 at the
    // ASG's rim, 89–91°; the hemisphere rule takes the wider products), paper 63.
    assert!(
        worst[0] < 1.5e-3 && worst[0] > 8e-4,
        "laplace sharp {}",
        worst[0]
    );
    assert!(
        worst[1] < 0.1 && worst[1] > 0.05,
        "laplace wide {}",
        worst[1]
    );
    assert!(worst[2] > 10.0, "paper {}", worst[2]);
}

/// The night map's case: ASG (44, 450), SG contract ν 0.5 at 91°, 100°, 120° from the ASG
/// axis, where quadrature gives 0.0081, 0.0070, 0.0050 and the convolution route 0; the default
/// holds.
#[test]
fn asg_sg_laplace_is_not_zero_behind_the_lobe() {
    let g = Asg::new(common::identity_frame(), 44.0, 450.0, 1.0).unwrap();
    for (deg, quad) in [(91.0f64, 0.0081), (100.0, 0.0070), (120.0, 0.0050)] {
        let t = deg.to_radians();
        let sg = Sg::new(Vec3::new(t.sin(), 0.0, t.cos()), 0.5, 1.0).unwrap();
        let truth = reference::inner_asg_sg(&g, &sg).value;
        let got = inner_asg_sg(&g, &sg).unwrap();
        let paper = inner_asg_sg_with(&g, &sg, InnerSgMethod::Paper).unwrap();
        println!("{deg} deg: truth {truth:.5} laplace {got:.5} paper {paper:.5}");
        assert!((truth - quad).abs() < 6e-5, "{truth}");
        assert_eq!(paper, 0.0);
        assert!((got / truth - 1.0).abs() < 0.05, "{got} vs {truth}");
    }
}

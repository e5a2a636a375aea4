//! The product operator against the true pointwise product (relative L2 error on the sphere and
//! the product's integral, by `reference` quadrature): the supplemental's Fig. 5 bandwidth pairs
//! and two sharper ones, lobe 2 tilted 0/15/30/60° about (1,1,0) and twisted 0/45/90°
//! (docs/math.md §3.3).

mod common;

use asg::math::inner::inner_asg_asg;
use asg::math::integral::IntegralMethod;
use asg::math::product::{product, ProductMethod};
use asg::reference;
use asg::{Asg, Frame, Vec3};
use common::{asg, identity_frame, tilted};

struct Row {
    pair: (f64, f64, f64, f64),
    /// Bounds (median, worst) of the relative L2 error: freeze (paper), Laplace.
    paper: (f64, Option<f64>),
    laplace: (f64, Option<f64>),
}

/// One row of [`ROWS`], written as a line of the table.
const fn row(
    pair: (f64, f64, f64, f64),
    paper: (f64, Option<f64>),
    laplace: (f64, Option<f64>),
) -> Row {
    Row {
        pair,
        paper,
        laplace,
    }
}

/// Measured here (the test prints it; the numpy study of docs/math.md §3.3 measured the same setup
/// and got medians within a factor 2), bounds = measured + 20 %. A worst-case bound of `None`
/// marks rows where one of the 12 orientations has a product no single ASG of that method
/// represents (the paper's axis falls outside a factor's hemisphere and the freeze gives the zero
/// lobe; for Laplace, two crossing belts): asserting "≤ 1" there could not fail, so only the
/// median is asserted.
#[rustfmt::skip]
const ROWS: [Row; 7] = [
    //   (λ1, μ1, λ2, μ2)               paper (median, worst)  laplace (median, worst)
    row((3.0, 3.0, 3.0, 3.0),           (8.5e-2, Some(0.20)),  (1.35e-2, Some(6.0e-2))),
    row((10.0, 1.0, 50.0, 1.0),         (0.12, None),          (1.5e-2, Some(0.80))),
    row((1000.0, 1.0, 100.0, 1.0),      (3.8e-2, None),        (6.2e-4, None)),
    row((1000.0, 1.0, 1.0, 1.0),        (0.144, Some(0.33)),   (4.2e-2, Some(0.125))),
    row((100.0, 1.0, 5.0, 1.0),         (0.119, None),         (2.6e-2, Some(0.35))),
    row((100.0, 10.0, 100.0, 10.0),     (2.0e-2, None),        (5.7e-4, Some(0.83))),
    row((1000.0, 100.0, 1000.0, 100.0), (4.1e-3, None),        (9.2e-6, Some(0.84))),
];

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

#[test]
fn fig5_pairs_match_ground_truth() {
    for row in &ROWS {
        let (l1, m1, l2, m2) = row.pair;
        let a = asg(identity_frame(), l1, m1);
        let mut errs = [(Vec::new(), Vec::new()), (Vec::new(), Vec::new())];
        for tilt in [0.0, 15.0, 30.0, 60.0] {
            for twist in [0.0, 45.0, 90.0] {
                let b = tilted(l2, m2, tilt, twist);
                for (k, m) in [ProductMethod::Paper, ProductMethod::Laplace]
                    .into_iter()
                    .enumerate()
                {
                    let p = product(&a, &b, m);
                    let e = reference::product_l2(&a, &b, &p);
                    errs[k].0.push(e.rel_l2);
                    errs[k]
                        .1
                        .push((e.integral_approx.value / e.integral_true.value - 1.0).abs());
                }
            }
        }
        let stats = |v: &Vec<f64>| (median(v.clone()), v.iter().copied().fold(0.0, f64::max));
        let (p, l) = (stats(&errs[0].0), stats(&errs[1].0));
        let (pi, li) = (stats(&errs[0].1), stats(&errs[1].1));
        println!(
            "({l1},{m1})x({l2},{m2}): rel L2 median/worst paper {:.2e}/{:.2e} laplace {:.2e}/{:.2e}; integral worst paper {:.2e} laplace {:.2e}",
            p.0, p.1, l.0, l.1, pi.1, li.1
        );
        let within = |got: (f64, f64), bound: (f64, Option<f64>)| {
            got.0 <= bound.0 && bound.1.is_none_or(|w| got.1 <= w)
        };
        assert!(within(p, row.paper), "paper {p:?} > {:?}", row.paper);
        assert!(within(l, row.laplace), "laplace {l:?} > {:?}", row.laplace);
        // ...and near them: the medians are reproduced, not just bounded.
        assert!(
            p.0 >= row.paper.0 / 2.0 && l.0 >= row.laplace.0 / 2.0,
            "{p:?} {l:?}"
        );
        assert!(
            l.0 < p.0,
            "Laplace should beat the freeze on the median: {l:?} vs {p:?}"
        );
    }
}

/// Two isotropic lobes (bandwidth 9.75) whose axes are 132° apart: their product is bimodal (two
/// peaks either side of the axes' midpoint, which is a saddle), and a Laplace start on the
/// bisector lands exactly on it. Found by the `math` fuzz target (`fuzz/corpus/math/
/// laplace-bimodal-saddle`): in f32, `b·a` stopped on the saddle (μ' = 0) and integrated to 4.2×
/// `a·b`. Now both orders leave the saddle for a peak, in f64 and f32, and agree; against
/// quadrature each is one peak's share (about half of the true 9.4e-7).
#[test]
fn laplace_leaves_the_saddle_of_a_bimodal_product() {
    let frame = |x: [f64; 3], y: [f64; 3], z: [f64; 3]| {
        Frame::new(
            Vec3::from_array(x),
            Vec3::from_array(y),
            Vec3::from_array(z),
        )
        .unwrap()
    };
    let a = Asg::with_log_amplitude(
        frame(
            [-0.973134148399488, 0.18535888540942627, -0.1365723720910587],
            [
                0.1341603082128474,
                -0.025554344421494745,
                -0.9906300960406067,
            ],
            [
                -0.1871121078899952,
                -0.9823385664224747,
                -6.211817525634307e-167,
            ],
        ),
        9.75,
        9.75,
        2.277267285009756,
    )
    .unwrap();
    let b = Asg::with_log_amplitude(
        frame(
            [
                -0.6798102788550693,
                -0.05174966849934976,
                0.7315599473544191,
            ],
            [0.4522440175719958, -0.8148549800282712, 0.36261096245627533],
            [0.5773502691896257; 3],
        ),
        9.75,
        9.75,
        2.277267285009756,
    )
    .unwrap();
    // The fuzz target's f32 lobes: the frames cast axis by axis.
    let cast = |g: &Asg<f64>| {
        let f = g.frame();
        let f32_frame = Frame::new(f.x().cast(), f.y().cast(), f.z().cast()).unwrap();
        Asg::with_log_amplitude(f32_frame, 9.75f32, 9.75, g.log_c() as f32).unwrap()
    };
    let (a32, b32) = (cast(&a), cast(&b));
    let lap = |x: &Asg<f64>, y: &Asg<f64>| {
        inner_asg_asg(x, y, ProductMethod::Laplace, IntegralMethod::Exact).unwrap()
    };
    let lap32 = |x: &Asg<f32>, y: &Asg<f32>| {
        f64::from(inner_asg_asg(x, y, ProductMethod::Laplace, IntegralMethod::Exact).unwrap())
    };
    let (ab, ba, ab32, ba32) = (
        lap(&a, &b),
        lap(&b, &a),
        lap32(&a32, &b32),
        lap32(&b32, &a32),
    );
    let truth = reference::inner_asg_asg(&a, &b).value;
    println!("a·b {ab:e}, b·a {ba:e}, f32 {ab32:e} {ba32:e}, quadrature {truth:e}");
    for (what, x) in [("f64 b·a", ba), ("f32 a·b", ab32), ("f32 b·a", ba32)] {
        assert!(
            (x / ab - 1.0).abs() < 1e-4,
            "{what} = {x:e} vs f64 a·b = {ab:e}"
        );
    }
    // One peak of two: measured 0.532 of the quadrature value.
    assert!(
        (0.45..0.6).contains(&(ab / truth)),
        "{ab:e} vs quadrature {truth:e}"
    );
    for p in [
        product(&a32, &b32, ProductMethod::Laplace),
        product(&b32, &a32, ProductMethod::Laplace),
    ] {
        assert!(
            p.mu() > 1.0 && p.lambda() > 1.0,
            "stopped on the saddle: {p:?}"
        );
    }
}

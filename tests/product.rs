//! The product operator against the true pointwise product (relative L2 error on the sphere and
//! the product's integral, by `reference` quadrature): the supplemental's Fig. 5 bandwidth pairs
//! and two sharper ones, lobe 2 tilted 0/15/30/60° about (1,1,0) and twisted 0/45/90°
//! (docs/math.md §3.3).

mod common;

use asg::math::product::{product, ProductMethod};
use asg::reference;
use common::{asg, identity_frame, tilted};

struct Row {
    pair: (f64, f64, f64, f64),
    /// Bounds (median, worst) of the relative L2 error: freeze (paper), Laplace.
    paper: (f64, Option<f64>),
    laplace: (f64, Option<f64>),
}

/// Measured here (the test prints it; the numpy study of docs/math.md §3.3 measured the same setup
/// and got medians within a factor 2), bounds = measured + 20 %. A worst-case bound of `None`
/// marks rows where one of the 12 orientations has a product no single ASG of that method
/// represents (the paper's axis falls outside a factor's hemisphere and the freeze gives the zero
/// lobe; for Laplace, two crossing belts): asserting "≤ 1" there could not fail, so only the
/// median is asserted.
const ROWS: [Row; 7] = [
    Row {
        pair: (3.0, 3.0, 3.0, 3.0),
        paper: (8.5e-2, Some(0.20)),
        laplace: (1.35e-2, Some(6.0e-2)),
    },
    Row {
        pair: (10.0, 1.0, 50.0, 1.0),
        paper: (0.12, None),
        laplace: (1.5e-2, Some(0.80)),
    },
    Row {
        pair: (1000.0, 1.0, 100.0, 1.0),
        paper: (3.8e-2, None),
        laplace: (6.2e-4, None),
    },
    Row {
        pair: (1000.0, 1.0, 1.0, 1.0),
        paper: (0.144, Some(0.33)),
        laplace: (4.2e-2, Some(0.125)),
    },
    Row {
        pair: (100.0, 1.0, 5.0, 1.0),
        paper: (0.119, None),
        laplace: (2.6e-2, Some(0.35)),
    },
    Row {
        pair: (100.0, 10.0, 100.0, 10.0),
        paper: (2.0e-2, None),
        laplace: (5.7e-4, Some(0.83)),
    },
    Row {
        pair: (1000.0, 100.0, 1000.0, 100.0),
        paper: (4.1e-3, None),
        laplace: (9.2e-6, Some(0.84)),
    },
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

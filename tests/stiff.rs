//! Stiff and extreme inputs, in f32 and f64: bandwidths 1e-3 … 1e6 (ratios to 1e9), equal and
//! near-equal bandwidths, random frames, lobes 90–180° apart and antipodal, amplitudes 1e-30 … 1e30.
//! No operator may return NaN or Inf; where a quantity is well defined its f32 value must match
//! the f64 one within a stated bound.

mod common;

use asg::math::convolve::convolve;
use asg::math::inner::{inner_asg_asg, inner_asg_sg_paper, inner_sg_sg};
use asg::math::integral::{integral, IntegralMethod};
use asg::math::product::{product, ProductMethod};
use asg::math::{Asg, Frame, Real, Sg, Vec3};
use common::{
    log_uniform, near_peak, pairs, random_asg, random_frame, rng, tilted_frame, unit_vec,
};
use rand::Rng;

const BANDWIDTHS: [f64; 12] = [
    1e-3,
    1e-2,
    0.1,
    0.5,
    1.0,
    1.0 + 1e-6,
    3.0,
    10.0,
    100.0,
    1e4,
    1e5,
    1e6,
];
const AMPLITUDES: [f64; 5] = [1e-30, 1e-10, 1.0, 1e10, 1e30];

fn all_finite<T: Real>(g: &Asg<T>) -> bool {
    let f = g.frame();
    g.lambda().is_finite()
        && g.mu().is_finite()
        && (g.log_c().is_finite() || g.is_zero())
        && f.x().is_finite()
        && f.y().is_finite()
        && f.z().is_finite()
}

/// Runs every operator on the pair in precision T; panics on a NaN/Inf anywhere.
fn check_finite<T: Real>(a: &Asg<f64>, b: &Asg<f64>, sg: &Sg<f64>, dirs: &[Vec3<f64>]) {
    let (a, b, sg) = (a.cast::<T>(), b.cast::<T>(), sg.cast::<T>());
    for &v in dirs {
        let v = v.cast::<T>();
        assert!(
            a.eval(v).is_finite() && a.eval(v) >= T::zero(),
            "eval {a:?} at {v:?}"
        );
        assert!(sg.eval(v).is_finite());
    }
    // The exact integral is defined everywhere; the closed forms are allowed a typed error where
    // their formula has no finite value (never a NaN).
    let i = integral(&a, IntegralMethod::Exact).expect("exact integral");
    assert!(
        i.is_finite() && i >= T::zero(),
        "exact integral {i} of {a:?}"
    );
    for m in IntegralMethod::ALL {
        if let Ok(i) = integral(&a, m) {
            assert!(i.is_finite(), "{m:?} integral {i} of {a:?}");
        }
    }
    // Values may exceed f32's range (amplitudes 1e30 × 1e30): then a typed error, and only then.
    let overflow_ok = |what: &str, r: asg::Result<T>, log_bound: T| match r {
        Ok(x) => assert!(x.is_finite() && x >= T::zero(), "{what} {x}"),
        Err(e) => assert!(
            log_bound.f64() > T::max_value().f64().ln() - 30.0,
            "{what}: error {e} for a representable value"
        ),
    };
    for m in ProductMethod::ALL {
        let p = product(&a, &b, m);
        assert!(all_finite(&p), "{m:?} product of\n{a:?}\n{b:?}\n= {p:?}");
        let ip = inner_asg_asg(&a, &b, m, IntegralMethod::Exact);
        overflow_ok("inner asg.asg", ip, a.log_c() + b.log_c());
    }
    let c = convolve(&a, &sg).expect("convolve");
    assert!(all_finite(&c), "convolve {a:?} {sg:?} = {c:?}");
    let s2 = Sg::with_log_amplitude(b.frame().z(), b.lambda(), b.log_c()).unwrap();
    overflow_ok(
        "asg.sg",
        inner_asg_sg_paper(&a, &sg),
        a.log_c() + sg.log_c(),
    );
    overflow_ok("sg.sg", inner_sg_sg(&sg, &s2), sg.log_c() + s2.log_c());
}

#[test]
fn no_nan_or_inf_on_the_stiff_grid() {
    let r = &mut rng(7);
    let mut cases = 0;
    for (l, m) in pairs(&BANDWIDTHS) {
        for &c in &AMPLITUDES {
            let fa = random_frame(r);
            let a = Asg::new(fa, l, m, c).unwrap();
            // Partner lobes: coaxial, near, 90°, 135°, 180° (antipodal) away.
            for angle in [
                0.0,
                1e-3,
                0.3,
                90f64.to_radians(),
                135f64.to_radians(),
                std::f64::consts::PI,
            ] {
                let fb = tilted_frame(r, &fa, angle);
                let bl = BANDWIDTHS[r.random_range(0..BANDWIDTHS.len())];
                let bm = BANDWIDTHS[r.random_range(0..BANDWIDTHS.len())];
                let b = Asg::new(fb, bl, bm, AMPLITUDES[r.random_range(0..5)]).unwrap();
                let sg = Sg::new(unit_vec(r), log_uniform(r, 1e-3, 1e6), c).unwrap();
                let dirs = [fa.z(), -fa.z(), fb.z(), unit_vec(r), fa.x()];
                check_finite::<f32>(&a, &b, &sg, &dirs);
                check_finite::<f64>(&a, &b, &sg, &dirs);
                cases += 1;
            }
        }
    }
    assert_eq!(cases, 12 * 12 * 5 * 6);
}

#[test]
fn antipodal_and_disjoint_lobes_give_the_zero_lobe() {
    let r = &mut rng(11);
    for _ in 0..200 {
        let f = random_frame(r);
        let a = random_asg(r, f, 1.0);
        let flipped = Frame::new(f.x(), -f.y(), -f.z()).unwrap();
        let b = random_asg(r, flipped, 1.0);
        for m in ProductMethod::ALL {
            let p = product(&a, &b, m);
            assert!(p.is_zero(), "{m:?}: antipodal product not zero: {p:?}");
            let pf = product(&a.cast::<f32>(), &b.cast::<f32>(), m);
            assert!(
                pf.is_zero(),
                "{m:?} f32: antipodal product not zero: {pf:?}"
            );
            assert_eq!(
                inner_asg_asg(&a, &b, m, IntegralMethod::Exact).unwrap(),
                0.0
            );
        }
    }
}

/// The f32 exact integral matches the f64 one to 1e-4 relative (the method's own accuracy is
/// tested against ground truth in tests/integral.rs; this bounds the f32 rounding on top).
#[test]
fn f32_integral_matches_f64_on_extreme_ratios() {
    let mut worst = 0.0f64;
    for i in 0..=36 {
        for j in 0..=i {
            let l = 1e-3 * 10f64.powf(i as f64 / 4.0);
            let m = 1e-3 * 10f64.powf(j as f64 / 4.0);
            let g = Asg::new(common::identity_frame(), l, m, 1.0).unwrap();
            let x = integral(&g, IntegralMethod::Exact).unwrap();
            let y = integral(&g.cast::<f32>(), IntegralMethod::Exact).unwrap() as f64;
            worst = worst.max((y / x - 1.0).abs());
        }
    }
    println!("worst f32/f64 relative difference of the exact integral: {worst:.2e}");
    assert!(worst < 2e-5, "{worst}");
}

/// f32 products track f64: the f32 product lobe, evaluated at directions within two widths of its
/// peak, stays within 1e-3 of the f64 product's peak value. (Products are formed from the lobes,
/// not from a rounded matrix, docs/math.md §8.8; what remains is f32 rounding of the axis and of
/// the Newton steps, amplified by the bandwidths.)
#[test]
fn f32_products_track_f64() {
    let r = &mut rng(5);
    let (mut worst, mut skipped) = (0.0f64, 0);
    for _ in 0..2000 {
        let fa = random_frame(r);
        let a = random_asg(r, fa, 1.0);
        let angle = r.random_range(0.0..0.5);
        let fb = tilted_frame(r, &fa, angle);
        let b = random_asg(r, fb, 1.0);
        for m in ProductMethod::ALL {
            let p = product(&a, &b, m);
            if p.is_zero() || p.log_c() < -80.0 {
                continue; // below f32's range: not a well-defined f32 quantity
            }
            if m == ProductMethod::Paper && !well_conditioned_paper(&a, &b) {
                skipped += 1;
                continue;
            }
            let q = product(&a.cast::<f32>(), &b.cast::<f32>(), m).cast::<f64>();
            for v in near_peak(&p) {
                let d = (p.eval(v) - q.eval(v)).abs() / p.c();
                worst = worst.max(d);
                assert!(
                    d < 1e-3,
                    "{m:?} at {v:?}: {} vs {} (peak {})\n{a:?}\n{b:?}",
                    p.eval(v),
                    q.eval(v),
                    p.c()
                );
            }
        }
    }
    println!("worst f32 product deviation / peak: {worst:.2e} (paper: {skipped} ill-conditioned pairs skipped)");
    assert!(skipped < 400, "{skipped}");
}

/// The paper's axis is the eigenvector of the smallest eigenvalue of M: well defined in f32 only
/// when the gap to the next eigenvalue is not lost in f32 rounding of M's entries (1e-4 ‖M‖).
fn well_conditioned_paper(a: &Asg<f64>, b: &Asg<f64>) -> bool {
    let e = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]].map(Vec3::from_array);
    let m = e.map(|u| e.map(|w| asg::math::product::product_form(a, b, u, w)));
    let (ev, _) = asg::math::product::sym3_eigen(m);
    ev[1] - ev[2] > 1e-4 * ev[0]
}

//! Proofs of the reference against exact forms derived independently of it (and of `math/`).

use std::f64::consts::PI;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;

// The integration tests' sampling (one definition for both).
#[path = "../../tests/common/sample.rs"]
mod sample;
use sample::unit_vec;

// ---------------------------------------------------------------------------------------------
// Independent helpers (nothing from crate::math::special).

/// `e^{−x} I_n(x)` for n = 0, 1 and x ≥ 0 by the power series (all terms positive).
fn bessel_ie_series(n: u32, x: f64) -> f64 {
    let q = 0.25 * x * x;
    let mut t = if n == 0 { 1.0 } else { 0.5 * x };
    let mut sum = t;
    for k in 1..400 {
        t *= q / (k as f64 * (k + n) as f64);
        sum += t;
        if t < 1e-18 * sum {
            break;
        }
    }
    sum * (-x).exp()
}

/// `e^{−x} I_n(x)` by the asymptotic series, truncated at its smallest term (~e^{−2x}).
fn bessel_ie_asymptotic(n: u32, x: f64) -> f64 {
    let mu = 4.0 * (n * n) as f64;
    let mut t = 1.0;
    let mut sum = 1.0;
    let mut prev = f64::INFINITY;
    for k in 1..400 {
        let kk = k as f64;
        t *= -(mu - (2.0 * kk - 1.0).powi(2)) / (8.0 * kk * x);
        if t.abs() >= prev || t.abs() < 1e-18 {
            break;
        }
        prev = t.abs();
        sum += t;
    }
    sum / (2.0 * PI * x).sqrt()
}

/// `e^{−x} I_n(x)`, n = 0, 1: power series below 25, asymptotic series above.
fn bessel_ie(n: u32, x: f64) -> f64 {
    assert!(x >= 0.0 && n <= 1);
    if x <= 25.0 {
        bessel_ie_series(n, x)
    } else {
        bessel_ie_asymptotic(n, x)
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a / b - 1.0).abs()
}

/// The relative error of `∫ f` by [`sphere::integrate`] in `frame` with `hints` (default
/// tolerance) against `exact`.
fn integral_error(
    f: impl Fn(Vec3<f64>) -> f64,
    frame: &Frame<f64>,
    hints: &[Hint],
    exact: f64,
) -> f64 {
    rel(
        sphere::integrate(f, frame, hints, Tolerance::default()).value,
        exact,
    )
}

fn unit(x: f64, y: f64, z: f64) -> Vec3<f64> {
    Vec3::new(x, y, z).normalize()
}

fn random_frame(rng: &mut ChaCha8Rng) -> Frame<f64> {
    let f = Frame::from_unit_axis(unit_vec(rng));
    let t: f64 = rng.random_range(0.0..2.0 * PI);
    let x = f.x() * t.cos() + f.y() * t.sin();
    Frame::new(x, f.z().cross(x), f.z()).unwrap()
}

fn asg(frame: Frame<f64>, l: f64, m: f64, c: f64) -> Asg<f64> {
    Asg::new(frame, l, m, c).unwrap()
}

fn z_frame() -> Frame<f64> {
    Frame::from_unit_axis(Vec3::new(0.0, 0.0, 1.0))
}

/// The worst of a sweep's relative errors (each case asserts its own bound), printed as `what`'s.
fn worst_of(what: &str, errors: impl Iterator<Item = f64>) {
    let worst = errors.fold(0.0, f64::max);
    eprintln!("{what}: worst rel err {worst:.1e}");
}

// ---------------------------------------------------------------------------------------------

#[test]
fn independent_bessel_helpers() {
    // e^{-1} I0(1), e^{-1} I1(1) to 16 digits, and the two series agree at the switch.
    assert!(rel(bessel_ie(0, 1.0), 0.465_759_607_593_640_44) < 3e-16);
    assert!(rel(bessel_ie(1, 1.0), 0.207_910_415_349_708_45) < 3e-16);
    for n in 0..2 {
        for x in [25.0, 30.0, 40.0] {
            let (a, b) = (bessel_ie_series(n, x), bessel_ie_asymptotic(n, x));
            assert!(rel(a, b) < 1e-14, "n={n} x={x}: {a} vs {b}");
        }
    }
}

/// `∫G` against closed forms (docs/math.md §2.1), on the sphere and by the 1-D reduction (in both
/// orders of `(λ, μ)`): isotropic lobes `λ = μ = ν`, `∫ c S e^{−ν(1−(v·z)²)} = c π (1 − e^{−ν}) / ν`
/// (random frames), and `μ = 0`, `∫G = c π [i0e(λ/2) + i1e(λ/2)]`.
#[test]
fn closed_form_integrals() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    // (case, lobe, exact integral, tolerance of the 1-D reduction)
    let mut cases = Vec::new();
    for nu in [
        1e-3f64, 1e-2, 0.1, 1.0, 3.0, 10.0, 100.0, 1e3, 1e4, 1e5, 1e6,
    ] {
        let exact = 2.5 * PI * -(-nu).exp_m1() / nu;
        let g = asg(random_frame(&mut rng), nu, nu, 2.5);
        cases.push((format!("isotropic nu={nu}"), g, exact, 1e-13));
    }
    for l in [1e-3, 0.1, 1.0, 10.0, 100.0, 1e3, 1e4, 1e6] {
        let x = 0.5 * l;
        let exact = PI * (bessel_ie(0, x) + bessel_ie(1, x));
        let g = asg(Frame::from_unit_axis(unit(1.0, 2.0, 3.0)), l, 0.0, 1.0);
        cases.push((format!("mu = 0 lambda={l}"), g, exact, 1e-12));
    }
    worst_of(
        "closed-form ASG integrals",
        cases.iter().map(|(what, g, exact, tol_1d)| {
            let e = integral(g);
            let r = rel(e.value, *exact);
            assert!(r < 1e-11, "{what}: {e:?} vs {exact} ({r:.1e})");
            assert!(e.error <= 1e-10 * exact, "{what}: {e:?}");
            for (l, m) in [(g.lambda(), g.mu()), (g.mu(), g.lambda())] {
                let e1 = integral_1d(l, m);
                let r1 = rel(g.c() * e1.value, *exact);
                assert!(r1 < *tol_1d, "1-D {what}: {e1:?}");
            }
            r
        }),
    );
}

#[test]
fn sg_integral() {
    // ∫ exp(2ν(v·p − 1)) = π (1 − e^{−4ν}) / ν, in the SG's frame and in an unrelated one.
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut worst: f64 = 0.0;
    for &nu in &[1e-3f64, 0.1, 1.0, 10.0, 1e3, 1e4, 1e6] {
        let p = unit_vec(&mut rng);
        let s = Sg::new(p, nu, 1.0).unwrap();
        let exact = PI * -(-4.0 * nu).exp_m1() / nu;
        for frame in [Frame::from_unit_axis(p), random_frame(&mut rng)] {
            let r = integral_error(|v| s.eval(v), &frame, &Hint::of_sg(&s), exact);
            assert!(r < 1e-11, "nu={nu}: rel err {r:.1e}");
            worst = worst.max(r);
        }
    }
    eprintln!("SG integral: worst rel err {worst:.1e}");
}

#[test]
fn sg_sg_inner_product() {
    // 2π c1 c2 e^{r − s1 − s2} (1 − e^{−2r}) / r, s = 2ν, r = |s1 p1 + s2 p2| (docs/math.md §5).
    let pairs = [
        (1e-3, 1e-3),
        (0.5, 2.0),
        (10.0, 30.0),
        (100.0, 100.0),
        (1e3, 10.0),
        (1e4, 1e4),
        (1e4, 1.0),
    ];
    let angles = [0.0, 1e-3, 0.03, 0.1, 0.3, 1.0, PI / 2.0, 3.0, PI];
    let p1 = unit(0.2, -0.3, 0.9);
    let side = Frame::from_unit_axis(p1).x();
    let (c1, c2) = (1.5, 0.7);
    let mut worst: f64 = 0.0;
    let mut n = 0;
    for &(n1, n2) in &pairs {
        for &ang in &angles {
            let p2 = (p1 * ang.cos() + side * ang.sin()).normalize();
            let (s1, s2) = (2.0 * n1, 2.0 * n2);
            let r = (p1 * s1 + p2 * s2).length();
            let ratio = if r > 0.0 {
                -(-2.0 * r).exp_m1() / r
            } else {
                2.0
            };
            // r − s1 − s2 = −s1 s2 |p1 − p2|² / (r + s1 + s2), without the cancellation.
            let expo = -s1 * s2 * (p1 - p2).length_squared() / (r + s1 + s2);
            let exact = 2.0 * PI * c1 * c2 * expo.exp() * ratio;
            let e = inner_sg_sg(&Sg::new(p1, n1, c1).unwrap(), &Sg::new(p2, n2, c2).unwrap());
            if exact < 1e-280 {
                assert!(e.value <= 1e-270, "{n1},{n2} at {ang}: {e:?} vs {exact:e}");
                continue;
            }
            let re = rel(e.value, exact);
            assert!(
                re < 1e-11,
                "nu=({n1},{n2}) at {ang}: {e:?} vs {exact:e} ({re:.1e})"
            );
            worst = worst.max(re);
            n += 1;
        }
    }
    assert!(n > 50);
    eprintln!("SG·SG inner product: {n} cases, worst rel err {worst:.1e}");
}

#[test]
fn one_d_reduction_matches_sphere_quadrature() {
    let mut worst: f64 = 0.0;
    for &(l, m) in &[
        (0.3, 0.1),
        (10.0, 1.0),
        (1000.0, 1.0),
        (1e6, 1e-3),
        (1e6, 1e6),
        (1e-3, 1e6),
        (5.0, 3.0),
    ] {
        let e1 = integral_1d(l, m);
        let e2 = integral(&asg(z_frame(), l, m, 1.0));
        let r = rel(e2.value, e1.value);
        assert!(r < 1e-11, "({l},{m}): 1-D {e1:?} vs 2-D {e2:?} ({r:.1e})");
        assert!(e1.error < 1e-12 * e1.value && e2.error < 1e-10 * e2.value);
        worst = worst.max(r);
    }
    eprintln!("1-D reduction vs sphere: worst rel diff {worst:.1e}");
}

#[test]
fn rotation_invariance_of_belt_and_tiny_lobe() {
    // The lobe is rotated by random frames and integrated in unrelated random frames, so its
    // features cut the coordinate grid at arbitrary angles: only the hints locate them.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut worst: f64 = 0.0;
    for &(l, m) in &[(1e6, 1e-3), (1e6, 1e6), (1e-3, 1e6), (1e4, 10.0)] {
        let exact = integral_1d(l, m).value;
        for _ in 0..3 {
            let g = asg(random_frame(&mut rng), l, m, 1.0);
            let frame = random_frame(&mut rng);
            let r = integral_error(|v| g.eval(v), &frame, &Hint::of_asg(&g), exact);
            assert!(r < 1e-11, "({l},{m}): rel err {r:.1e}");
            worst = worst.max(r);
        }
    }
    eprintln!("rotated belt / tiny lobe in foreign frames: worst rel err {worst:.1e}");
}

/// `2π ∫_0^1 f(t) dt` for a function of `t = v·z` only, over the upper hemisphere.
fn zonal(f: impl Fn(f64) -> f64) -> f64 {
    let mut bp = Vec::new();
    quad::graded(1.0, 1e-7, 0.0, 1.0, &mut bp);
    2.0 * PI
        * quad::integrate(
            f,
            0.0,
            1.0,
            &bp,
            &quad::Options {
                rel_tol: 1e-14,
                ..Default::default()
            },
        )
        .value
}

#[test]
fn coaxial_asg_sg_and_convolution_match_1d() {
    // Isotropic ASG(ν1) · SG(ν2) on the same axis: 2π ∫_0^1 t e^{−ν1(1−t²)} e^{2ν2(t−1)} dt.
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for &(n1, n2) in &[(1.0, 1.0), (100.0, 3.0), (3.0, 1e4), (1e5, 1e5)] {
        let f = random_frame(&mut rng);
        let a = asg(f, n1, n1, 1.0);
        let s = Sg::new(f.z(), n2, 2.0).unwrap();
        let exact = 2.0 * zonal(|t| t * (-n1 * (1.0 - t * t) + 2.0 * n2 * (t - 1.0)).exp());
        let e = inner_asg_sg(&a, &s);
        assert!(rel(e.value, exact) < 1e-10, "({n1},{n2}): {e:?} vs {exact}");
        // The convolution at v = z is the same integral (kernel centred at v, SG axis ignored).
        let other = Sg::new(unit_vec(&mut rng), n2, 2.0).unwrap();
        let c = convolve_at(&a, &other, f.z());
        assert!(rel(c.value, exact) < 1e-10, "({n1},{n2}): {c:?} vs {exact}");
    }
}

#[test]
fn inner_products_are_symmetric_and_rotation_invariant() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for &(l1, m1, l2, m2, ang) in &[
        (1000.0, 1.0, 100.0, 1.0, 0.2f64),
        (1e6, 1e-3, 10.0, 10.0, 0.7),
        (1e4, 1e4, 3e3, 30.0, 0.03),
        (3.0, 3.0, 3.0, 3.0, 1.0),
    ] {
        let f1 = random_frame(&mut rng);
        let tilt = f1.x() * ang.sin() + f1.z() * ang.cos();
        let f2 = Frame::from_unit_axis(tilt);
        let (a, b) = (asg(f1, l1, m1, 1.0), asg(f2, l2, m2, 3.0));
        let ab = inner_asg_asg(&a, &b);
        let ba = inner_asg_asg(&b, &a);
        assert!(ab.value > 0.0);
        assert!(rel(ab.value, ba.value) < 1e-10, "{ab:?} vs {ba:?}");
        // The same pair integrated in a foreign frame.
        let mut hints = Hint::of_asg(&a);
        hints.extend(Hint::of_asg(&b));
        let lf = |v: Vec3<f64>| a.log_eval(v) + b.log_eval(v);
        let pk = find_peak(lf, &[f1.z(), tilt, (f1.z() + tilt).normalize()], 1e-3).unwrap();
        hints.push(Hint::Point {
            axis: pk,
            width: 0.5 * Hint::min_width(&hints),
        });
        let fe = sphere::integrate(
            |v| lf(v).exp(),
            &random_frame(&mut rng),
            &hints,
            Tolerance::default(),
        );
        assert!(rel(ab.value, fe.value) < 1e-10, "{ab:?} vs {fe:?}");
    }
}

#[test]
fn l2_error_of_known_differences() {
    let g = asg(z_frame(), 300.0, 20.0, 1.0);
    let hints = Hint::of_asg(&g);
    let same = l2_rel(|v| g.eval(v), |v| g.eval(v), g.frame(), &hints);
    assert!(same.rel == 0.0, "{same:?}");
    let scaled = l2_rel(|v| g.eval(v), |v| 1.01 * g.eval(v), g.frame(), &hints);
    assert!((scaled.rel - 0.01).abs() < 1e-8, "{scaled:?}");

    // a · b with b = S(v; z) (zero bandwidths, same frame) approximated by a alone:
    // true t² e^{−ν(1−t²)}, approx t e^{−ν(1−t²)}.
    let nu = 5.0f64;
    let a = asg(z_frame(), nu, nu, 1.0);
    let b = asg(z_frame(), 0.0, 0.0, 1.0);
    let p = product_l2(&a, &b, &a);
    let w = |t: f64| (-2.0 * nu * (1.0 - t * t)).exp();
    let err2 = zonal(|t| (t - t * t).powi(2) * w(t));
    let true2 = zonal(|t| t.powi(4) * w(t));
    let expect = (err2 / true2).sqrt();
    assert!(rel(p.rel_l2, expect) < 1e-6, "{p:?} vs {expect}");
    let it = zonal(|t| t * t * (-nu * (1.0 - t * t)).exp());
    assert!(rel(p.integral_true.value, it) < 1e-10, "{p:?} vs {it}");
    assert!(rel(p.integral_approx.value, PI * -(-nu).exp_m1() / nu) < 1e-11);
}

#[test]
fn two_clamped_cosines() {
    // ∫ max(v·a, 0) max(v·b, 0) dω = (2/3) [(π − γ) cos γ + sin γ], γ = angle(a, b): two kinks
    // crossing at arbitrary angles in an arbitrary frame.
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    for &g in &[0.0, 0.3, 1.0, PI / 2.0, 2.5, 3.1] {
        let fa = random_frame(&mut rng);
        let b_axis = fa.z() * g.cos() + fa.x() * g.sin();
        let a = asg(fa, 0.0, 0.0, 1.0);
        let b = asg(Frame::from_unit_axis(b_axis), 0.0, 0.0, 1.0);
        let exact = 2.0 / 3.0 * ((PI - g) * g.cos() + g.sin());
        let e = inner_asg_asg(&a, &b);
        assert!(rel(e.value, exact) < 1e-11, "gamma={g}: {e:?} vs {exact}");
    }
}

#[test]
fn sharp_lobe_at_the_coordinate_pole() {
    // The coordinates degenerate at ±x of the frame: an SG there (or just off it) is still found.
    let f = z_frame();
    for &(nu, off) in &[(1e4f64, 0.0f64), (1e4, 1e-4), (1e6, 3e-3), (10.0, 0.0)] {
        let p = (f.x() * off.cos() + f.y() * off.sin()).normalize();
        for p in [p, -p] {
            let s = Sg::new(p, nu, 1.0).unwrap();
            let exact = PI * -(-4.0 * nu).exp_m1() / nu;
            let r = integral_error(|v| s.eval(v), &f, &Hint::of_sg(&s), exact);
            assert!(r < 1e-11, "nu={nu} off={off}: rel err {r:.1e}");
        }
    }
}

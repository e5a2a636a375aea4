//! The bulk CPU paths (`asg::bulk`) against the scalar path they vectorise, on every instruction
//! set this CPU has: the vectorised `exp` / `ln` against `f64` over the whole f32 range, then
//! eval, integral and the ASG·SG inner product against `Asg::eval`, `integral` and
//! `inner_asg_sg` on stiff inputs, with NaN directions, failing elements, every slice length
//! around the vector widths and mismatched lengths.
//!
//! Bounds are the measured maxima (printed with `--nocapture`) with a small margin, and each is
//! also checked from below, so a changed formula shows either way.

mod common;

use asg::bulk::{Bulk, Dirs, Isa};
use asg::math::inner::inner_asg_sg_paper as inner_asg_sg; // the bulk path's scalar twin
use asg::math::integral::{integral, IntegralMethod};
use asg::math::{Asg, Sg, Vec3};
use asg::Error;
use common::{log_uniform, random_frame, rng, ulps, unit_vec};
use rand::Rng;

/// One `Bulk` per instruction set this CPU runs.
fn bulks() -> Vec<Bulk> {
    Isa::ALL
        .into_iter()
        .filter(|i| i.is_available())
        .map(|i| Bulk::with_isa(i).unwrap())
        .collect()
}

/// `f64` reference rounded to f32.
fn exact32(x: f64) -> f32 {
    x as f32
}

/// Every `stride`-th f32 bit pattern, plus the neighbours of the given edges.
fn f32_samples(stride: u32, edges: &[f32]) -> Vec<f32> {
    let mut v: Vec<f32> = (0..=u32::MAX / stride)
        .map(|k| f32::from_bits(k * stride))
        .collect();
    for &e in edges {
        let b = e.to_bits() as i64;
        v.extend((b - 2000..b + 2000).map(|k| f32::from_bits(k as u32)));
    }
    v
}

/// Max ulps of `op` on `b` and of libm's `f32` function against the `f64` one rounded to f32
/// over `x`, and the max relative error where the result is normal.
fn measure(
    b: &Bulk,
    x: &[f32],
    op: fn(&Bulk, &[f32], &mut [f32]) -> asg::Result<()>,
    f64_op: fn(f64) -> f64,
    libm_op: fn(f32) -> f32,
) -> (u64, u64, f64) {
    let mut out = vec![0.0; x.len()];
    op(b, x, &mut out).unwrap();
    let (mut worst, mut libm, mut rel) = (0u64, 0u64, 0f64);
    for (&xi, &yi) in x.iter().zip(&out) {
        let exact = f64_op(xi as f64);
        let want = exact32(exact);
        let e = ulps(yi, want);
        assert!(
            e < 100,
            "{}: f({xi:e}) = {yi:e}, want {want:e}",
            b.isa().name()
        );
        worst = worst.max(e);
        if want.is_normal() {
            rel = rel.max((yi as f64 / exact - 1.0).abs());
        }
        libm = libm.max(ulps(libm_op(xi), want));
    }
    (worst, libm, rel)
}

#[test]
fn exp_within_its_stated_ulps_over_the_whole_f32_range() {
    // The edges: overflow, the last normal result, the last subnormal, 0 and 1.
    let x = f32_samples(
        61,
        &[88.722_84, -87.336_54, -103.972_08, -103.278_93, 0.0, 1.0],
    );
    for b in bulks() {
        let (worst, libm, worst_rel) = measure(&b, &x, Bulk::exp, f64::exp, f32::exp);
        println!(
            "exp {}: max {worst} ulp, max rel. error (normal results) {worst_rel:.3e} \
             [libm expf: {libm} ulp], {} samples",
            b.isa().name(),
            x.len()
        );
        assert!((1..=2).contains(&worst), "exp max ulp {worst}");
        assert!(worst_rel > 0.5 * f32::EPSILON as f64 && worst_rel < f32::EPSILON as f64);
        // The special values, exactly.
        let special = [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            88.8,
            89.0,
            -104.0,
            -1e30,
        ];
        let want = [
            f32::NAN,
            f32::INFINITY,
            0.0,
            f32::INFINITY,
            f32::INFINITY,
            0.0,
            0.0,
        ];
        let mut out = [0.0; 7];
        b.exp(&special, &mut out).unwrap();
        for ((x, y), w) in special.iter().zip(out).zip(want) {
            assert!(
                ulps(y, w) == 0 && y.to_bits() >> 31 == 0,
                "exp({x}) = {y}, want {w}"
            );
        }
    }
}

#[test]
fn ln_within_its_stated_ulps_over_the_whole_f32_range() {
    let x = f32_samples(
        61,
        &[1.0, f32::MIN_POSITIVE, core::f32::consts::FRAC_1_SQRT_2],
    );
    for b in bulks() {
        let (worst, libm, _) = measure(&b, &x, Bulk::ln, f64::ln, f32::ln);
        println!(
            "ln {}: max {worst} ulp [libm logf: {libm} ulp], {} samples",
            b.isa().name(),
            x.len()
        );
        assert!((1..=2).contains(&worst), "ln max ulp {worst}");
        let special = [
            0.0,
            -0.0,
            -1.0,
            f32::NEG_INFINITY,
            f32::INFINITY,
            f32::NAN,
            1.0,
        ];
        let want = [
            f32::NEG_INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            f32::NAN,
            f32::INFINITY,
            f32::NAN,
            0.0,
        ];
        let mut out = [0.0; 7];
        b.ln(&special, &mut out).unwrap();
        for ((x, y), w) in special.iter().zip(out).zip(want) {
            assert_eq!(ulps(y, w), 0, "ln({x}) = {y}, want {w}");
        }
    }
}

/// Stiff lobes: bandwidths log-uniform in [1e-3, 1e6] (some exactly 0), amplitudes log-uniform
/// in [1e-30, 1e30], some zero lobes.
fn stiff_lobes(r: &mut impl Rng, n: usize) -> Vec<Asg<f32>> {
    (0..n)
        .map(|i| {
            let f = random_frame(r).cast::<f32>();
            let mut lambda = log_uniform(r, 1e-3, 1e6) as f32;
            let mu = log_uniform(r, 1e-3, 1e6) as f32;
            if i % 19 == 7 {
                lambda = 0.0;
            }
            let log_c = if i % 23 == 5 {
                f32::NEG_INFINITY
            } else {
                r.random_range(-69.0..69.0f32)
            };
            Asg::with_log_amplitude(f, lambda, mu, log_c).unwrap()
        })
        .collect()
}

/// Directions for lobe `g`: half uniform on the sphere, half within a few widths of its axis
/// (where a sharp lobe is not 0), some NaN or not unit.
fn dirs_near(r: &mut impl Rng, g: &Asg<f32>, n: usize) -> Vec<Vec3<f32>> {
    (0..n)
        .map(|i| match i % 37 {
            3 => Vec3::new(f32::NAN, 0.0, 1.0),
            4 => Vec3::new(0.0, 0.0, f32::INFINITY),
            5 => Vec3::new(0.3, -0.2, 2.0),
            _ if i % 2 == 0 => unit_vec(r).cast(),
            _ => {
                let f = g.frame().cast::<f64>();
                let (a, b) = (r.random_range(-3.0..3.0), r.random_range(-3.0..3.0));
                let v = f.z()
                    + f.x() * (a / (g.lambda() as f64).max(1e-3).sqrt())
                    + f.y() * (b / (g.mu() as f64).max(1e-3).sqrt());
                v.normalize().cast()
            }
        })
        .collect()
}

fn soa(d: &[Vec3<f32>]) -> [Vec<f32>; 3] {
    [
        d.iter().map(|v| v.x).collect(),
        d.iter().map(|v| v.y).collect(),
        d.iter().map(|v| v.z).collect(),
    ]
}

/// Max ulps between `got` and `want`, with the index of the worst.
fn max_ulps(got: &[f32], want: &[f32]) -> (u64, usize) {
    assert_eq!(got.len(), want.len());
    got.iter()
        .zip(want)
        .enumerate()
        .map(|(i, (g, w))| (ulps(*g, *w), i))
        .max()
        .unwrap_or((0, 0))
}

/// Stated bound of bulk eval against `Asg::eval`: the argument of `exp` is computed by the same
/// operations, so the difference is the two `exp`s' (≤ 1 ulp each from the correctly rounded
/// value) and the final product's rounding (measured: 2).
const EVAL_ULPS: u64 = 3;

#[test]
fn eval_agrees_with_the_scalar_eval_on_stiff_lobes() {
    let mut r = rng(1201);
    let lobes = stiff_lobes(&mut r, 60);
    for b in bulks() {
        let mut worst = 0;
        for g in &lobes {
            let d = dirs_near(&mut r, g, 1001);
            let want: Vec<f32> = d.iter().map(|v| g.eval(*v)).collect();
            let mut got = vec![0.0; d.len()];
            b.eval(g, Dirs::Vec3(&d), &mut got).unwrap();
            let (e, i) = max_ulps(&got, &want);
            assert!(
                e <= EVAL_ULPS,
                "{}: {g:?} at {:?}: {} vs {}",
                b.isa().name(),
                d[i],
                got[i],
                want[i]
            );
            worst = worst.max(e);
            // Zeros (NaN directions, back hemisphere, zero lobes) and NaNs are the scalar's bits.
            for (x, y) in got.iter().zip(&want) {
                if *y == 0.0 || y.is_nan() {
                    assert_eq!(x.to_bits(), y.to_bits());
                }
            }
            // Structure of arrays and element-wise: the same operations, so the same bits.
            let [x, y, z] = soa(&d);
            let mut got2 = vec![0.0; d.len()];
            b.eval(g, Dirs::soa(&x, &y, &z), &mut got2).unwrap();
            assert!(got
                .iter()
                .zip(&got2)
                .all(|(a, c)| a.to_bits() == c.to_bits()));
            let each = vec![*g; d.len()];
            b.eval_each(&each, Dirs::Vec3(&d), &mut got2).unwrap();
            assert!(got
                .iter()
                .zip(&got2)
                .all(|(a, c)| a.to_bits() == c.to_bits()));
        }
        println!("eval {}: max {worst} ulp against Asg::eval", b.isa().name());
        assert!(
            worst >= 1,
            "bulk eval bitwise equal to libm: the bound is loose"
        );
    }
}

#[test]
fn eval_each_agrees_with_the_scalar_eval() {
    let mut r = rng(1202);
    let lobes = stiff_lobes(&mut r, 5000);
    let d: Vec<Vec3<f32>> = lobes.iter().map(|g| dirs_near(&mut r, g, 2)[1]).collect();
    let want: Vec<f32> = lobes.iter().zip(&d).map(|(g, v)| g.eval(*v)).collect();
    for b in bulks() {
        let mut got = vec![0.0; d.len()];
        b.eval_each(&lobes, Dirs::Vec3(&d), &mut got).unwrap();
        let (e, _) = max_ulps(&got, &want);
        println!("eval_each {}: max {e} ulp", b.isa().name());
        assert!((1..=EVAL_ULPS).contains(&e));
    }
}

/// Integral methods whose formula is well conditioned for the given bandwidths: the closed forms
/// subtract two nearly equal terms for μ ≪ 1 (where they are documented as invalid).
fn well_conditioned(m: IntegralMethod, g: &Asg<f32>) -> bool {
    match m {
        IntegralMethod::Exact | IntegralMethod::Simple => true,
        _ => g.lambda().min(g.mu()) >= 1.0,
    }
}

/// Stated bounds of bulk integrals against `integral` (well-conditioned region), per method.
fn integral_ulps(m: IntegralMethod) -> u64 {
    match m {
        IntegralMethod::Exact => 6,
        _ => 3,
    }
}

#[test]
fn integral_agrees_with_the_scalar_integral_for_every_method() {
    let mut r = rng(1203);
    let lobes = stiff_lobes(&mut r, 20_000);
    for m in IntegralMethod::ALL {
        // Keep the lobes the scalar path integrates (the others are the error test's).
        let ok: Vec<Asg<f32>> = lobes
            .iter()
            .copied()
            .filter(|g| integral(g, m).is_ok())
            .collect();
        assert!(ok.len() > 15_000, "{}", m.name());
        let want: Vec<f32> = ok.iter().map(|g| integral(g, m).unwrap()).collect();
        for b in bulks() {
            let mut got = vec![0.0; ok.len()];
            b.integral(&ok, m, &mut got).unwrap();
            let (mut worst, mut worst_ill) = (0u64, 0f64);
            for ((g, x), y) in ok.iter().zip(&got).zip(&want) {
                if well_conditioned(m, g) {
                    worst = worst.max(ulps(*x, *y));
                } else {
                    // Relative to the leading term π/√(λμ) times the amplitude.
                    let lead = std::f64::consts::PI
                        / ((g.lambda() as f64) * (g.mu() as f64)).sqrt()
                        * (g.log_c() as f64).exp();
                    worst_ill = worst_ill.max((*x as f64 - *y as f64).abs() / lead);
                }
            }
            println!(
                "integral/{} {}: max {worst} ulp (well conditioned), ill conditioned: \
                 max |diff| / (c π/√(λμ)) = {worst_ill:.2e}",
                m.name(),
                b.isa().name()
            );
            assert!(
                worst <= integral_ulps(m),
                "integral/{}: {worst} ulp",
                m.name()
            );
            assert!(worst >= 1);
            // Ill conditioned (closed forms at μ < 1 only): within 3 ε of the leading term.
            let eps = f32::EPSILON as f64;
            let closed = !matches!(m, IntegralMethod::Exact | IntegralMethod::Simple);
            assert!(
                worst_ill <= 3.0 * eps && (worst_ill > 0.5 * eps) == closed,
                "{worst_ill:e}"
            );
        }
    }
}

#[test]
fn integral_errors_are_the_scalar_errors_of_the_first_failing_lobe() {
    let mut r = rng(1204);
    let f = random_frame(&mut r).cast::<f32>();
    let mut lobes = stiff_lobes(&mut r, 6000);
    lobes.retain(|g| g.mu() > 0.0 && g.lambda() > 0.0);
    let overflow = Asg::with_log_amplitude(f, 1e-3, 1e-3, 88.5).unwrap(); // c · I > f32::MAX
    let mu0 = Asg::new(f, 10.0, 0.0, 1.0).unwrap(); // closed forms: no finite value
    for (at, bad) in [(4000, overflow), (2100, mu0), (3, overflow), (5, mu0)] {
        let mut l = lobes.clone();
        l[at] = bad;
        l[at + 1500] = overflow;
        for m in IntegralMethod::ALL {
            let first = l.iter().position(|g| integral(g, m).is_err()).unwrap();
            let want = integral(&l[first], m).unwrap_err();
            for b in bulks() {
                let mut out = vec![0.0; l.len()];
                let got = b.integral(&l, m, &mut out).unwrap_err();
                assert_eq!(got, want, "integral/{} with a bad lobe at {at}", m.name());
                assert!(matches!(got, Error::OutOfDomain { .. }));
            }
        }
    }
}

/// Stiff SGs: ν log-uniform in [1e-3, 1e6], amplitudes in [1e-30, 1e30], axes near the ASG's.
fn stiff_sgs(r: &mut impl Rng, asgs: &[Asg<f32>]) -> Vec<Sg<f32>> {
    asgs.iter()
        .enumerate()
        .map(|(i, g)| {
            let axis: Vec3<f32> = if i % 3 == 0 {
                unit_vec(r).cast()
            } else {
                dirs_near(r, g, 2)[1]
            };
            let nu = log_uniform(r, 1e-3, 1e6) as f32;
            Sg::with_log_amplitude(axis, nu, r.random_range(-69.0..69.0f32)).unwrap()
        })
        .collect()
}

/// The magnitude of the exponent of the inner product (`log c_G + log c_H + ln π − ½ ln(λ+ν) −
/// ½ ln(μ+ν) − λ' (p·x)² − μ' (p·y)²`, term by term): f32 holds it to `ε` times this, so the
/// value to that many `ε`.
fn exponent_size(g: &Asg<f32>, s: &Sg<f32>) -> f64 {
    let (g, s) = (g.cast::<f64>(), s.cast::<f64>());
    let (l, m, nu) = (g.lambda(), g.mu(), s.nu());
    let (px, py) = (s.axis().dot(g.frame().x()), s.axis().dot(g.frame().y()));
    let (lc, mc) = (l * nu / (l + nu), m * nu / (m + nu));
    1.0 + g.log_c().abs()
        + s.log_c().abs()
        + 0.5 * (l + nu).ln().abs()
        + 0.5 * (m + nu).ln().abs()
        + lc * px * px
        + mc * py * py
}

/// Stated bound of the bulk ASG·SG inner product against the scalar one:
/// `INNER_ULPS_PER_EXPONENT` ulps per unit of [`exponent_size`]. The scalar route rounds the
/// scale's logarithm into the exponent and the bulk kernel's product form does not (its
/// accuracy of its own: [`inner_asg_sg_is_within_its_bound_of_the_f64_route`]), so this is
/// the two routes' rounding of an exponent of that magnitude together.
const INNER_ULPS_PER_EXPONENT: f64 = 3.0;

#[test]
fn inner_asg_sg_agrees_with_the_scalar_inner_product() {
    let mut r = rng(1205);
    let asgs: Vec<Asg<f32>> = stiff_lobes(&mut r, 20_000)
        .into_iter()
        .filter(|g| g.log_c() > f32::NEG_INFINITY)
        .collect();
    let sgs = stiff_sgs(&mut r, &asgs);
    let (asgs, sgs): (Vec<_>, Vec<_>) = asgs
        .iter()
        .zip(&sgs)
        .filter(|(g, s)| inner_asg_sg(g, s).is_ok())
        .unzip();
    let want: Vec<f32> = asgs
        .iter()
        .zip(&sgs)
        .map(|(g, s)| inner_asg_sg(g, s).unwrap())
        .collect();
    let nonzero = want.iter().filter(|v| **v > 0.0).count();
    assert!(nonzero > asgs.len() / 3, "{nonzero} of {}", asgs.len());
    for b in bulks() {
        let mut got = vec![0.0; asgs.len()];
        b.inner_asg_sg(&asgs, &sgs, &mut got).unwrap();
        let mut worst = 0f64;
        for (i, (x, y)) in got.iter().zip(&want).enumerate() {
            let e = ulps(*x, *y) as f64 / exponent_size(&asgs[i], &sgs[i]);
            worst = worst.max(e);
        }
        println!(
            "inner_asg_sg {}: max {worst:.3} ulp per unit of exponent",
            b.isa().name()
        );
        assert!(worst <= INNER_ULPS_PER_EXPONENT && worst > 0.5);
    }
}

/// The condition of the ASG·SG inner product in f32, in units of `ε` of relative error: the
/// exponent's magnitude ([`exponent_size`]) and the rounding of the projections of the unit
/// axis `p` (absolute `~1.5 ε` each): `2 λ' |p·x| · 1.5 ε` and `2 μ' |p·y| · 1.5 ε` in the
/// exponent, `1.5 ε / p·z` relative in the smooth term.
fn inner_condition(g: &Asg<f32>, s: &Sg<f32>) -> f64 {
    let (g, s) = (g.cast::<f64>(), s.cast::<f64>());
    let (l, m, nu) = (g.lambda(), g.mu(), s.nu());
    let f = g.frame();
    let p = s.axis();
    let (px, py, pz) = (p.dot(f.x()), p.dot(f.y()), p.dot(f.z()));
    let (lc, mc) = (l * nu / (l + nu), m * nu / (m + nu));
    exponent_size(&g.cast(), &s.cast())
        + 3.0 * (lc * px.abs() + mc * py.abs())
        + 1.5 / pz.max(1e-300)
}

/// Stated bound of the bulk ASG·SG inner product against the convolution route evaluated in
/// `f64` from the same f32 inputs, in `ε` of relative error per unit of [`inner_condition`].
const INNER_F64_EPS_PER_CONDITION: f64 = 1.3;

/// Pairs at the edges of the bulk inner product's product form: bandwidth sums whose product
/// is subnormal or 0 (`λ = 0`, tiny `μ` and `ν`), and SG axes barely in front of the lobe
/// (`p·z` from `1e-30` to `1e-6`, either side of the form's `2^−40`).
fn inner_edge_pairs(r: &mut impl Rng, n: usize) -> Vec<(Asg<f32>, Sg<f32>)> {
    (0..n)
        .map(|i| {
            let f = random_frame(r).cast::<f32>();
            let tiny = |r: &mut _| log_uniform(r, 1e-30, 1e-15) as f32;
            let (lambda, mu, nu) = match i % 3 {
                0 => (0.0, tiny(r), tiny(r)),
                1 => (tiny(r), log_uniform(r, 1e-3, 1e3) as f32, tiny(r)),
                _ => (
                    log_uniform(r, 1e-3, 1e3) as f32,
                    log_uniform(r, 1e-3, 1e3) as f32,
                    log_uniform(r, 1e-3, 1e3) as f32,
                ),
            };
            let pz = log_uniform(r, 1e-30, 1e-6);
            let t = r.random_range(0.0..std::f64::consts::TAU);
            let f64f = f.cast::<f64>();
            let p = (f64f.x() * t.cos() + f64f.y() * t.sin() + f64f.z() * pz).normalize();
            let g = Asg::with_log_amplitude(f, lambda, mu, r.random_range(-40.0..40.0f32));
            let s = Sg::with_log_amplitude(p.cast(), nu, r.random_range(-40.0..40.0f32));
            (g.unwrap(), s.unwrap())
        })
        .collect()
}

/// The stiff pairs of [`stiff_lobes`] and [`stiff_sgs`] and the [`inner_edge_pairs`] for which
/// the scalar function has a value.
fn inner_pairs(r: &mut impl Rng) -> (Vec<Asg<f32>>, Vec<Sg<f32>>) {
    let asgs: Vec<Asg<f32>> = stiff_lobes(r, 20_000);
    let sgs = stiff_sgs(r, &asgs);
    let mut pairs: Vec<(Asg<f32>, Sg<f32>)> = asgs.into_iter().zip(sgs).collect();
    pairs.extend(inner_edge_pairs(r, 3000));
    pairs
        .into_iter()
        .filter(|(g, s)| inner_asg_sg(g, s).is_ok())
        .unzip()
}

#[test]
fn inner_asg_sg_is_within_its_bound_of_the_f64_route() {
    let (a, s) = inner_pairs(&mut rng(1209));
    let want: Vec<f64> = a
        .iter()
        .zip(&s)
        .map(|(g, s)| inner_asg_sg(&g.cast::<f64>(), &s.cast::<f64>()).unwrap())
        .collect();
    let nonzero = want.iter().filter(|v| **v > 0.0).count();
    assert!(nonzero > a.len() / 3, "{nonzero} of {}", a.len());
    // Relative error in units of ε (against the smallest normal f32 where the value is below
    // it: the subnormals' absolute precision) per unit of condition.
    let per_condition = |got: &[f32]| {
        (got.iter().zip(&want).zip(a.iter().zip(&s)))
            .map(|((x, y), (g, s))| {
                let e = (f64::from(*x) - y).abs() / y.abs().max(f32::MIN_POSITIVE as f64);
                e / f64::from(f32::EPSILON) / inner_condition(g, s)
            })
            .fold(0f64, f64::max)
    };
    let scalar: Vec<f32> = a
        .iter()
        .zip(&s)
        .map(|(g, s)| inner_asg_sg(g, s).unwrap())
        .collect();
    for b in bulks() {
        let mut got = vec![0.0; a.len()];
        b.inner_asg_sg(&a, &s, &mut got).unwrap();
        let worst = per_condition(&got);
        println!(
            "inner_asg_sg {} against f64: max {worst:.3} ε per unit of condition \
             [the scalar f32 route: {:.3}], {} pairs",
            b.isa().name(),
            per_condition(&scalar),
            a.len()
        );
        assert!(worst <= INNER_F64_EPS_PER_CONDITION && worst > 0.6);
    }
}

#[test]
fn inner_asg_sg_errors_are_the_scalar_errors_of_the_first_failing_pair() {
    let mut r = rng(1206);
    let asgs = stiff_lobes(&mut r, 9000);
    let sgs = stiff_sgs(&mut r, &asgs);
    let f = random_frame(&mut r).cast::<f32>();
    let z = f.z();
    // λ = ν = 0: the convolution has no finite scale; huge amplitudes at the axis: overflow.
    let flat = (
        Asg::new(f, 0.0, 5.0, 1.0).unwrap(),
        Sg::new(z, 0.0, 1.0).unwrap(),
    );
    let huge = (
        Asg::new(f, 1.0, 1.0, 1e30).unwrap(),
        Sg::new(z, 1e-3, 1e30).unwrap(),
    );
    for (at, bad) in [(7000, flat), (5000, huge), (1, huge), (2, flat)] {
        let (mut a, mut s) = (asgs.clone(), sgs.clone());
        (a[at], s[at]) = bad;
        (a[at + 1000], s[at + 1000]) = huge;
        let first = (0..a.len())
            .find(|&i| inner_asg_sg(&a[i], &s[i]).is_err())
            .unwrap();
        let want = inner_asg_sg(&a[first], &s[first]).unwrap_err();
        for b in bulks() {
            let mut out = vec![0.0; a.len()];
            assert_eq!(b.inner_asg_sg(&a, &s, &mut out).unwrap_err(), want);
        }
    }
}

#[test]
fn every_slice_length_around_the_vector_widths_and_the_chunks() {
    let mut r = rng(1207);
    let lobes = stiff_lobes(&mut r, 40_000);
    let g = Asg::new(random_frame(&mut r).cast(), 3.0, 40.0, 2.0).unwrap();
    let dirs = dirs_near(&mut r, &g, 40_000);
    let sgs = stiff_sgs(&mut r, &lobes);
    // 0, 1, N − 1, N + 1 and 3N + 5 for both widths (8, 16), around the chunks (1024 and 16384
    // elements) and past them: every whole-block path (the deinterleave of `[Vec3]`, the
    // transpose of `[Asg]`) and the padded last block.
    let lengths = [
        0, 1, 2, 7, 8, 9, 15, 16, 17, 29, 31, 33, 53, 1023, 1024, 1025, 4097, 16_383, 16_385,
        40_000,
    ];
    for b in bulks() {
        for &n in &lengths {
            let (d, l, s) = (&dirs[..n], &lobes[..n], &sgs[..n]);
            let mut out = vec![f32::NAN; n];
            b.eval(&g, Dirs::Vec3(d), &mut out).unwrap();
            let want: Vec<f32> = d.iter().map(|v| g.eval(*v)).collect();
            assert!(max_ulps(&out, &want).0 <= EVAL_ULPS, "eval, n = {n}");
            let [x, y, z] = soa(d);
            out.fill(f32::NAN);
            b.eval(&g, Dirs::soa(&x, &y, &z), &mut out).unwrap();
            assert!(max_ulps(&out, &want).0 <= EVAL_ULPS, "eval soa, n = {n}");
            out.fill(f32::NAN);
            b.eval_each(l, Dirs::Vec3(d), &mut out).unwrap();
            let want: Vec<f32> = l.iter().zip(d).map(|(g, v)| g.eval(*v)).collect();
            assert!(max_ulps(&out, &want).0 <= EVAL_ULPS, "eval_each, n = {n}");
            let m = IntegralMethod::Exact;
            out.fill(f32::NAN);
            b.integral(l, m, &mut out).unwrap();
            let want: Vec<f32> = l.iter().map(|g| integral(g, m).unwrap()).collect();
            assert!(
                max_ulps(&out, &want).0 <= integral_ulps(m),
                "integral, n = {n}"
            );
            let ok: Vec<usize> = (0..n)
                .filter(|&i| inner_asg_sg(&l[i], &s[i]).is_ok())
                .collect();
            let (la, sa): (Vec<_>, Vec<_>) = ok.iter().map(|&i| (l[i], s[i])).unzip();
            let mut out = vec![f32::NAN; la.len()];
            b.inner_asg_sg(&la, &sa, &mut out).unwrap();
            for (i, v) in out.iter().enumerate() {
                let w = inner_asg_sg(&la[i], &sa[i]).unwrap();
                let e = ulps(*v, w) as f64 / exponent_size(&la[i], &sa[i]);
                assert!(e <= INNER_ULPS_PER_EXPONENT, "inner, n = {n}");
            }
        }
    }
}

#[test]
fn mismatched_lengths_are_batch_errors() {
    let mut r = rng(1208);
    let lobes = stiff_lobes(&mut r, 10);
    let g = lobes[0];
    let d: Vec<Vec3<f32>> = (0..10).map(|_| unit_vec(&mut r).cast()).collect();
    let sgs = stiff_sgs(&mut r, &lobes);
    let [x, y, z] = soa(&d);
    let b = Bulk::new();
    let batch = |e: asg::Result<()>| matches!(e, Err(Error::Batch(_)));
    let mut out9 = vec![0.0; 9];
    let mut out10 = vec![0.0; 10];
    assert!(batch(b.eval(&g, Dirs::Vec3(&d), &mut out9)));
    assert!(batch(b.eval(&g, Dirs::soa(&x, &y[..9], &z), &mut out10)));
    assert!(batch(b.eval(&g, Dirs::soa(&x, &y, &z[..9]), &mut out10)));
    assert!(batch(b.eval_each(&lobes[..9], Dirs::Vec3(&d), &mut out10)));
    assert!(batch(b.eval_each(&lobes, Dirs::Vec3(&d), &mut out9)));
    assert!(batch(b.integral(&lobes, IntegralMethod::Exact, &mut out9)));
    assert!(batch(b.inner_asg_sg(&lobes[..9], &sgs, &mut out10)));
    assert!(batch(b.inner_asg_sg(&lobes, &sgs[..9], &mut out10)));
    assert!(batch(b.exp(&x, &mut out9)));
    assert!(batch(b.ln(&x[..9], &mut out10)));
    // And the message says which slice.
    let e = b
        .eval(&g, Dirs::soa(&x, &y[..9], &z), &mut out10)
        .unwrap_err();
    assert!(e.to_string().contains("dirs.y has 9"), "{e}");
    // Empty slices are fine.
    assert!(b.eval(&g, Dirs::Vec3(&[]), &mut []).is_ok());
    assert!(b.integral(&[], IntegralMethod::Exact, &mut []).is_ok());
    assert!(b.inner_asg_sg(&[], &[], &mut []).is_ok());
}

#[test]
fn best_isa_is_available_and_unavailable_ones_are_refused() {
    assert!(Isa::best().is_available());
    assert_eq!(Bulk::new().isa(), Isa::best());
    for i in Isa::ALL {
        assert_eq!(Bulk::with_isa(i).is_ok(), i.is_available(), "{}", i.name());
    }
}

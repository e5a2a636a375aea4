//! The bulk light loop (`Bulk::inner_asg_rgb_sgs`) against its scalar twin
//! (`math::inner::inner_asg_rgb_sgs`: `inner_asg_sg_paper` per light and channel, summed) on
//! every instruction set this CPU has: stiff lobes and lights (huge bandwidths, sharp lights,
//! lights behind the lobes), lights whose channels share axis and bandwidth (one convolution for
//! three) and lights whose channels do not, slice lengths and light counts around the vector
//! widths, the scalar path's errors; and the sums against brute-force ground truth
//! (`asg::reference::inner_asg_sg`).
//!
//! Bounds are the measured maxima (printed with `--nocapture`) with a small margin, and each is
//! also checked from below, so a changed formula shows either way.

mod common;

use asg::bulk::{Bulk, Isa};
use asg::math::inner::inner_asg_rgb_sgs;
use asg::math::{Asg, Frame, Sg, Vec3};
use asg::{reference, Error};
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

/// `v` moved from `axis` by `t` radians towards a random tangent.
fn near(r: &mut impl Rng, axis: Vec3<f64>, t: f64) -> Vec3<f64> {
    let u = unit_vec(r);
    let tangent = (u - axis * u.dot(axis)).normalize();
    (axis * t.cos() + tangent * t.sin()).normalize()
}

/// Stiff RGB lights: ν log-uniform in [1e-2, 1e6] (some 1e7: sharp), log amplitudes in
/// [−30, 30] per channel, some channels 0; every fourth light's channels differ in ν and every
/// seventh's in axis (three convolutions instead of one).
fn stiff_lights(r: &mut impl Rng, k: usize) -> Vec<[Sg<f32>; 3]> {
    (0..k)
        .map(|i| {
            let axis = unit_vec(r);
            let nu = if i % 9 == 4 {
                1e7
            } else {
                log_uniform(r, 1e-2, 1e6)
            };
            let base: f64 = r.random_range(-30.0..30.0);
            [0, 1, 2].map(|c| {
                let log_c = if (i + c) % 11 == 3 {
                    f64::NEG_INFINITY
                } else {
                    base + r.random_range(-3.0..3.0)
                };
                let nu = if i % 4 == 1 {
                    nu * (1.0 + c as f64)
                } else {
                    nu
                };
                let p = if i % 7 == 2 && c == 2 {
                    near(r, axis, 0.01)
                } else {
                    axis
                };
                Sg::with_log_amplitude(p, nu, log_c).unwrap().cast()
            })
        })
        .collect()
}

/// Stiff lobes against `lights`: bandwidths log-uniform in [1e-3, 1e6] (some 1e12, what the warp
/// gives at grazing views; some 0), log amplitudes in [−30, 30] (some zero lobes), axes within a
/// few widths of a light's axis (where the sum is not 0) or uniform.
fn stiff_lobes(r: &mut impl Rng, n: usize, lights: &[[Sg<f32>; 3]]) -> Vec<Asg<f32>> {
    (0..n)
        .map(|i| {
            let mut lambda = log_uniform(r, 1e-3, 1e6);
            let mu = if i % 13 == 6 {
                1e12
            } else {
                log_uniform(r, 1e-3, 1e6)
            };
            if i % 19 == 7 {
                lambda = 0.0;
            }
            let log_c = if i % 23 == 5 {
                f64::NEG_INFINITY
            } else {
                r.random_range(-30.0..30.0)
            };
            let z = match (i % 2, lights.is_empty()) {
                (0, false) => {
                    let light = &lights[r.random_range(0..lights.len())][0];
                    let (p, nu) = (light.axis().cast::<f64>(), f64::from(light.nu()));
                    let w = 2.0 / (lambda.min(mu) + nu + 1.0).sqrt();
                    let t = r.random_range(0.0..w);
                    near(r, p, t)
                }
                _ => unit_vec(r),
            };
            let f = Frame::from_unit_axis(z);
            let twist = Frame::new(f.y(), -f.x(), f.z()).unwrap();
            let f = if i % 5 < 2 { f } else { twist };
            Asg::with_log_amplitude(f, lambda, mu, log_c)
                .unwrap()
                .cast()
        })
        .collect()
}

/// The magnitude of the exponents the sum's terms are made of, the largest over the lights and
/// channels: `1 + |log c_G| + |log c_H| + |log c_max| + ½|ln(λ+ν)| + ½|ln(μ+ν)|`, with `c_max`
/// the light's largest channel amplitude (the one its shared convolution uses). f32 holds each
/// exponent to `ε` times this, so each term, and the sum of the positive terms, to that many `ε`.
fn exponent_size(g: &Asg<f32>, lights: &[[Sg<f32>; 3]]) -> f64 {
    let (l, m) = (f64::from(g.lambda()), f64::from(g.mu()));
    let finite = |x: f32| {
        if x.is_finite() {
            f64::from(x).abs()
        } else {
            0.0
        }
    };
    let mut size = 1.0f64;
    for light in lights {
        let max = light
            .iter()
            .map(|s| s.log_c())
            .fold(f32::NEG_INFINITY, f32::max);
        for s in light {
            let nu = f64::from(s.nu());
            size = size.max(
                1.0 + finite(g.log_c())
                    + finite(s.log_c())
                    + finite(max)
                    + 0.5 * (l + nu).ln().abs()
                    + 0.5 * (m + nu).ln().abs(),
            );
        }
    }
    size
}

/// Stated bound of the bulk light loop against its scalar twin, in ulps per unit of
/// [`exponent_size`]: the `ln`s differ from libm's by an ulp (as for the element-wise inner
/// product, `tests/bulk.rs`), plus the shared convolution's rounding of `log c_G + log c_max`
/// instead of `log c_G + log c` (measured: 1.53 on the stiff inputs, 1.79 over the lengths and
/// light counts; 0.52 where a light's channels have equal amplitudes, i.e. the scalar path's
/// operations).
const SHADE_ULPS_PER_EXPONENT: f64 = 2.2;

/// The worst of `got` against the scalar sums, in ulps per unit of [`exponent_size`], over
/// every element and channel; panics on an element the scalar path rejects.
fn worst(lobes: &[Asg<f32>], lights: &[[Sg<f32>; 3]], got: &[[f32; 3]]) -> f64 {
    lobes
        .iter()
        .zip(got)
        .map(|(g, o)| {
            let want = inner_asg_rgb_sgs(g, lights).unwrap();
            let size = exponent_size(g, lights);
            (0..3)
                .map(|c| ulps(o[c], want[c]) as f64 / size)
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

/// The lobes whose scalar sums are answers (not errors).
fn answered(lobes: Vec<Asg<f32>>, lights: &[[Sg<f32>; 3]]) -> Vec<Asg<f32>> {
    lobes
        .into_iter()
        .filter(|g| inner_asg_rgb_sgs(g, lights).is_ok())
        .collect()
}

#[test]
fn light_loop_agrees_with_the_scalar_sums_on_stiff_inputs() {
    let mut r = rng(1301);
    let lights = stiff_lights(&mut r, 32);
    let lobes = answered(stiff_lobes(&mut r, 6000, &lights), &lights);
    assert!(lobes.len() > 5000, "{}", lobes.len());
    let want: Vec<[f32; 3]> = lobes
        .iter()
        .map(|g| inner_asg_rgb_sgs(g, &lights).unwrap())
        .collect();
    // Non-trivial: most sums not 0, some exactly 0 (the zero lobes).
    let nonzero = want.iter().filter(|w| w.iter().any(|x| *x > 0.0)).count();
    let zero = want.iter().filter(|w| w.iter().all(|x| *x == 0.0)).count();
    assert!(nonzero > lobes.len() / 2, "{nonzero} of {}", lobes.len());
    assert!(zero > lobes.len() / 40, "{zero} of {}", lobes.len());
    for b in bulks() {
        let mut got = vec![[f32::NAN; 3]; lobes.len()];
        b.inner_asg_rgb_sgs(&lobes, &lights, &mut got).unwrap();
        for (g, w) in got.iter().zip(&want) {
            if *w == [0.0; 3] {
                assert_eq!(*g, [0.0; 3]);
            }
        }
        let e = worst(&lobes, &lights, &got);
        let raw = got
            .iter()
            .zip(&want)
            .flat_map(|(g, w)| (0..3).map(move |c| ulps(g[c], w[c])))
            .max()
            .unwrap();
        println!(
            "light loop {}: max {e:.3} ulp per unit of exponent ({raw} ulp)",
            b.isa().name()
        );
        assert!(e <= SHADE_ULPS_PER_EXPONENT && e > 1.2, "{e}");
    }
}

#[test]
fn every_slice_length_and_light_count_around_the_vector_widths() {
    let mut r = rng(1302);
    let all = stiff_lights(&mut r, 32);
    let mut most = 0f64;
    for k in [0, 1, 3, 32] {
        let lights = &all[..k];
        let lobes = answered(stiff_lobes(&mut r, 1200, lights), lights);
        for b in bulks() {
            for n in [0, 1, 7, 17, 1000] {
                let l = &lobes[..n];
                let mut got = vec![[f32::NAN; 3]; n];
                b.inner_asg_rgb_sgs(l, lights, &mut got).unwrap();
                if k == 0 {
                    assert!(got.iter().all(|o| *o == [0.0; 3]), "no lights, n = {n}");
                }
                let e = worst(l, lights, &got);
                assert!(e <= SHADE_ULPS_PER_EXPONENT, "{k} lights, n = {n}: {e}");
                most = most.max(e);
            }
        }
    }
    println!("every length and light count: max {most:.3} ulp per unit of exponent");
}

/// `n` unit vectors within `angle` radians of `axis`.
fn cone(r: &mut impl Rng, axis: Vec3<f64>, angle: f64, n: usize) -> Vec<Vec3<f64>> {
    (0..n)
        .map(|_| {
            let t = r.random_range(0.0..angle);
            near(r, axis, t)
        })
        .collect()
}

#[test]
fn lobes_facing_away_from_every_light_give_exactly_zero_and_sharp_ones_agree() {
    let mut r = rng(1303);
    let z = Vec3::new(0.0, 0.0, 1.0);
    // Lights within 60° of +z, wide to sharp.
    let lights: Vec<[Sg<f32>; 3]> = cone(&mut r, z, 1.0, 8)
        .into_iter()
        .zip([0.1, 1.0, 10.0, 1e2, 1e3, 1e4, 1e6, 1e7])
        .map(|(p, nu)| [1.0, 0.5, 0.25].map(|c| Sg::new(p, nu, c).unwrap().cast()))
        .collect();
    let lobe = |axis: Vec3<f64>, lambda: f64, mu: f64| {
        Asg::new(Frame::from_unit_axis(axis), lambda, mu, 2.0)
            .unwrap()
            .cast::<f32>()
    };
    // Axes within 20° of −z: every light axis is behind the lobe (p·z < 0), so every term is 0.
    let away: Vec<Asg<f32>> = cone(&mut r, -z, 0.35, 200)
        .into_iter()
        .enumerate()
        .map(|(i, a)| lobe(a, 10f64.powi(i as i32 % 13 - 3), 1e-3 + i as f64))
        .collect();
    // Sharp lobes (the warp's grazing bandwidths up to the ceiling) at the lights' axes.
    let max = f64::from(asg::math::lobe::max_bandwidth::<f32>());
    let sharp: Vec<Asg<f32>> = lights
        .iter()
        .flat_map(|l| {
            let p = l[0].axis().cast::<f64>();
            [(1e8, 1e12), (1e12, 1e3), (max, max), (max, 1.0)].map(|(a, b)| lobe(p, a, b))
        })
        .collect();
    for b in bulks() {
        let mut got = vec![[f32::NAN; 3]; away.len()];
        b.inner_asg_rgb_sgs(&away, &lights, &mut got).unwrap();
        assert!(got.iter().all(|o| *o == [0.0; 3]));
        let mut got = vec![[f32::NAN; 3]; sharp.len()];
        b.inner_asg_rgb_sgs(&sharp, &lights, &mut got).unwrap();
        let e = worst(&sharp, &lights, &got);
        println!(
            "sharp lobes {}: max {e:.3} ulp per unit of exponent",
            b.isa().name()
        );
        assert!(e <= SHADE_ULPS_PER_EXPONENT && e > 0.5, "{e}");
        assert!(got.iter().all(|o| o[0] > 0.0));
    }
    for g in &away {
        assert_eq!(inner_asg_rgb_sgs(g, &lights).unwrap(), [0.0; 3]);
    }
}

#[test]
fn errors_are_the_scalar_errors_of_the_first_failing_lobe() {
    let mut r = rng(1304);
    let mut lights = stiff_lights(&mut r, 3);
    let p = lights[0][0].axis();
    // ν = 0: no finite scale with a lobe whose λ or μ is 0.
    lights.push([Sg::new(p, 0.0, 1.0).unwrap(); 3]);
    // No zero bandwidths among the others.
    let lobes: Vec<Asg<f32>> = stiff_lobes(&mut r, 3000, &lights)
        .into_iter()
        .map(|g| Asg::with_log_amplitude(*g.frame(), g.lambda().max(1e-3), g.mu(), g.log_c()))
        .collect::<asg::Result<_>>()
        .unwrap();
    let f = Frame::from_unit_axis(p);
    // λ = 0 against the ν = 0 light (ln 0 in the scale); the zero lobe there (−∞ + ∞ = NaN in
    // the lanes); an amplitude that overflows at a light's axis; terms that are finite but
    // whose sum over four copies of one light overflows.
    let flat = Asg::new(f, 0.0, 5.0, 1.0).unwrap();
    let nan = Asg::with_log_amplitude(f, 0.0, 5.0, f32::NEG_INFINITY).unwrap();
    let huge = Asg::with_log_amplitude(f, 1.0, 1.0, 88.0).unwrap();
    let light = [Sg::new(p, 100.0, 1.0).unwrap(); 3];
    let one = Asg::new(f, 1e3, 1e3, 1.0).unwrap();
    let term = asg::math::inner::inner_asg_sg_paper(&one, &light[0]).unwrap();
    let big = Asg::with_log_amplitude(f, 1e3, 1e3, 1e38f32.ln() - term.ln()).unwrap();
    let four = [light; 4];
    assert!(four[0]
        .iter()
        .all(|s| asg::math::inner::inner_asg_sg_paper(&big, s).is_ok()));
    assert!(inner_asg_rgb_sgs(&big, &four).is_err());
    for (ls, at, bad) in [
        (&lights[..], 2500, flat),
        (&lights[..], 1200, nan),
        (&lights[..], 1, huge),
        (&lights[..], 2, flat),
        (&four[..], 17, big),
    ] {
        let mut a = lobes.clone();
        a[at] = bad;
        a[at + 300] = huge;
        let first = (0..a.len())
            .find(|&i| inner_asg_rgb_sgs(&a[i], ls).is_err())
            .unwrap();
        assert_eq!(first, at);
        let want = inner_asg_rgb_sgs(&a[first], ls).unwrap_err();
        assert!(matches!(want, Error::OutOfDomain { .. }));
        for b in bulks() {
            let mut out = vec![[0.0; 3]; a.len()];
            assert_eq!(b.inner_asg_rgb_sgs(&a, ls, &mut out).unwrap_err(), want);
        }
    }
}

/// Stated bounds of the light loop against ground truth on the cases of
/// [`light_loop_is_close_to_ground_truth_near_the_lobes`]: the convolution route's own error
/// (docs/math.md §4–5): the worst relative error of a channel's sum (measured 5.2e-3), with a
/// margin of 20 % either way (a changed formula shows from below too).
const TRUTH_REL: f64 = 5.2e-3;

#[test]
fn light_loop_is_close_to_ground_truth_near_the_lobes() {
    let mut r = rng(1305);
    let mut worst_rel = 0f64;
    for case in 0..6 {
        let frame = random_frame(&mut r);
        let (lambda, mu) = [(10.0, 10.0), (100.0, 30.0), (1e3, 50.0)][case % 3];
        let g = Asg::new(frame, lambda, mu, 1.5).unwrap().cast::<f32>();
        let g64 = g.cast::<f64>();
        // Three lights near the lobe's axis (within about one width), ν from 10 to 1000.
        let lights: Vec<[Sg<f32>; 3]> = [10.0, 100.0, 1000.0]
            .into_iter()
            .map(|nu: f64| {
                let p = near(&mut r, frame.z(), 0.5 / (mu + nu).sqrt());
                [0.8, 1.0, 0.3].map(|c| Sg::new(p, nu, c).unwrap().cast())
            })
            .collect();
        let mut truth = [0.0; 3];
        for l in &lights {
            let unit = Sg::new(l[0].axis().cast(), f64::from(l[0].nu()), 1.0).unwrap();
            let v = reference::inner_asg_sg(&g64, &unit).value;
            for (t, s) in truth.iter_mut().zip(l) {
                *t += f64::from(s.c()) * v;
            }
        }
        for b in bulks() {
            let mut got = [[0.0; 3]];
            b.inner_asg_rgb_sgs(&[g], &lights, &mut got).unwrap();
            for c in 0..3 {
                worst_rel = worst_rel.max((f64::from(got[0][c]) / truth[c] - 1.0).abs());
            }
        }
    }
    println!("light loop against ground truth: max relative error {worst_rel:.3e}");
    assert!(
        (TRUTH_REL * 0.8..=TRUTH_REL * 1.2).contains(&worst_rel),
        "{worst_rel}"
    );
}

#[test]
fn mismatched_lengths_are_batch_errors_and_empty_slices_are_fine() {
    let mut r = rng(1306);
    let lights = stiff_lights(&mut r, 3);
    let lobes = stiff_lobes(&mut r, 10, &lights);
    let b = Bulk::new();
    let e = b
        .inner_asg_rgb_sgs(&lobes, &lights, &mut [[0.0; 3]; 9])
        .unwrap_err();
    assert!(matches!(e, Error::Batch(_)));
    assert!(e.to_string().contains("asgs has 10"), "{e}");
    assert!(b.inner_asg_rgb_sgs(&[], &lights, &mut []).is_ok());
    assert!(b.inner_asg_rgb_sgs(&[], &[], &mut []).is_ok());
}

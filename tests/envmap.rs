//! Environment maps (`asg::render::envmap`) and their SG mixture fits (`asg::render::sgfit`):
//! EXR round trip, every rejected or repaired input, the direction convention, the default sky,
//! and the fit's accuracy against ground truth by construction.

use asg::render::envmap::*;
use asg::render::sgfit::*;
use asg::{Error, Vec3};
use std::f64::consts::PI;
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("asg-envmap-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn why(e: &Error) -> String {
    match e {
        Error::InvalidInput { what, why } => {
            assert_eq!(*what, "environment map", "{e}");
            why.clone()
        }
        other => panic!("expected InvalidInput, got {other:?}"),
    }
}

/// A small map with distinct, deterministic texels.
fn pattern(height: usize) -> EnvMap {
    let w = 2 * height;
    let texels = (0..w * height)
        .map(|k| {
            let x = k as f32;
            [
                x * 0.5 + 0.25,
                (x * 0.37).sin().abs() * 3.0,
                1.0 / (1.0 + x),
            ]
        })
        .collect();
    EnvMap::new(w, height, texels).unwrap()
}

#[test]
fn exr_round_trip_is_bit_exact() {
    let env = EnvMap::default_sky(64).unwrap();
    let p = tmp("round_trip.exr");
    env.write_exr(&p).unwrap();
    let back = EnvMap::read_exr(&p).unwrap();
    assert_eq!(back.width(), 128);
    assert_eq!(back.height(), 64);
    assert!(back.warnings().is_empty());
    for (a, b) in env.texels().iter().zip(back.texels()) {
        for ch in 0..3 {
            assert_eq!(a[ch].to_bits(), b[ch].to_bits());
        }
    }
    assert_eq!(back, env);
}

#[test]
fn general_exr_writer_round_trips_through_the_reader() {
    let env = pattern(8);
    let flat: Vec<f32> = env.texels().iter().flatten().copied().collect();
    let p = tmp("general.exr");
    write_exr_rgb(&p, 16, 8, &flat).unwrap();
    assert_eq!(EnvMap::read_exr(&p).unwrap(), env);
    assert!(write_exr_rgb(tmp("bad_len.exr"), 16, 8, &flat[1..]).is_err());
    assert!(write_exr_rgb(tmp("empty.exr"), 0, 8, &[]).is_err());
}

#[test]
fn missing_file_is_a_clear_error() {
    let p = tmp("does_not_exist.exr");
    let e = EnvMap::read_exr(&p).unwrap_err();
    let w = why(&e);
    assert!(w.contains("file not found"), "{w}");
    assert!(w.contains("does_not_exist.exr"), "{w}");
}

#[test]
fn truncated_file_is_an_error() {
    let p = tmp("full.exr");
    EnvMap::default_sky(32).unwrap().write_exr(&p).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    for keep in [bytes.len() - 1, bytes.len() / 2, 300, 12, 3, 0] {
        let q = tmp(&format!("truncated_{keep}.exr"));
        std::fs::write(&q, &bytes[..keep]).unwrap();
        let e = EnvMap::read_exr(&q).unwrap_err();
        let w = why(&e);
        assert!(w.contains(&format!("truncated_{keep}.exr")), "{w}");
    }
}

#[test]
fn corrupt_files_are_errors_or_clean_never_panics() {
    let p = tmp("good.exr");
    EnvMap::default_sky(32).unwrap().write_exr(&p).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    // Wrong magic number: not an EXR file at all.
    let mut bad = bytes.clone();
    bad[..4].copy_from_slice(b"PNG!");
    let q = tmp("bad_magic.exr");
    std::fs::write(&q, &bad).unwrap();
    let w = why(&EnvMap::read_exr(&q).unwrap_err());
    assert!(w.contains("bad_magic.exr"), "{w}");
    // A text file.
    let q = tmp("text.exr");
    std::fs::write(&q, "this is not an image\n").unwrap();
    assert!(EnvMap::read_exr(&q).is_err());
    // Garbage over the header, the offset table, or the pixel data: an error or a valid map
    // (corrupt compressed pixels may still decode to finite numbers), never a panic.
    for start in [8, 40, bytes.len() / 3, bytes.len() / 2, bytes.len() - 40] {
        let mut bad = bytes.clone();
        for (k, b) in bad[start..(start + 32).min(bytes.len())]
            .iter_mut()
            .enumerate()
        {
            *b ^= 0x5a ^ (k as u8).wrapping_mul(37);
        }
        let q = tmp(&format!("garbage_{start}.exr"));
        std::fs::write(&q, &bad).unwrap();
        if let Ok(env) = EnvMap::read_exr(&q) {
            assert_eq!(env.width(), 2 * env.height());
            assert!(env
                .texels()
                .iter()
                .flatten()
                .all(|v| v.is_finite() && *v >= 0.0));
        }
    }
}

#[test]
fn wrong_aspect_is_an_error_saying_so() {
    for (w, h) in [(30usize, 20usize), (16, 16), (8, 16), (17, 8)] {
        let p = tmp(&format!("aspect_{w}x{h}.exr"));
        write_exr_rgb(&p, w, h, &vec![1.0; 3 * w * h]).unwrap();
        let wy = why(&EnvMap::read_exr(&p).unwrap_err());
        assert!(wy.contains("not a lat-long map"), "{wy}");
        assert!(wy.contains(&format!("{w}x{h}")), "{wy}");
        assert!(EnvMap::new(w, h, vec![[1.0; 3]; w * h]).is_err());
    }
    assert!(EnvMap::new(0, 0, Vec::new()).is_err());
    assert!(EnvMap::new(4, 2, vec![[1.0; 3]; 7]).is_err());
}

#[test]
fn nan_or_infinite_texel_is_an_error_naming_it() {
    for (bad, name) in [
        (f32::NAN, "NaN"),
        (f32::INFINITY, "inf"),
        (f32::NEG_INFINITY, "-inf"),
    ] {
        let (w, h) = (8, 4);
        let mut rgb = vec![0.5f32; 3 * w * h];
        rgb[3 * (w + 3) + 1] = bad; // texel (3, 1), channel G
        rgb[3 * (2 * w + 5)] = bad; // a later one, not reported
        let p = tmp(&format!("nan_{name}.exr"));
        write_exr_rgb(&p, w, h, &rgb).unwrap();
        let wy = why(&EnvMap::read_exr(&p).unwrap_err());
        assert!(wy.contains("texel (3, 1) channel G"), "{wy}");
        assert!(wy.contains(name), "{wy}");
    }
}

#[test]
fn negative_texels_are_clamped_and_reported() {
    let (w, h) = (8, 4);
    let mut rgb = vec![0.5f32; 3 * w * h];
    rgb[3 * (2 * w + 5) + 2] = -0.5; // texel (5, 2), B
    rgb[3 * (3 * w + 1)] = -2.0; // texel (1, 3), R
    rgb[3 * (3 * w + 2)] = -0.0; // negative zero is zero: not counted
    let p = tmp("negative.exr");
    write_exr_rgb(&p, w, h, &rgb).unwrap();
    let env = EnvMap::read_exr(&p).unwrap();
    assert_eq!(env.texel(5, 2), [0.5, 0.5, 0.0]);
    assert_eq!(env.texel(1, 3), [0.0, 0.5, 0.5]);
    assert_eq!(
        env.warnings(),
        &[LoadWarning::NegativeClamped {
            count: 2,
            first: (5, 2),
            min: -2.0
        }]
    );
    assert!(env.warnings()[0].to_string().contains("2 negative"));
}

#[test]
fn direction_convention() {
    let close = |a: Vec3<f64>, b: [f64; 3]| (a - Vec3::from_array(b)).length() < 1e-12;
    assert!(close(EnvMap::dir(0.0, 0.5), [1.0, 0.0, 0.0]));
    assert!(close(EnvMap::dir(0.25, 0.5), [0.0, 1.0, 0.0]));
    assert!(close(EnvMap::dir(0.5, 0.5), [-1.0, 0.0, 0.0]));
    assert!(close(EnvMap::dir(0.3, 0.0), [0.0, 0.0, 1.0]));
    assert!(close(EnvMap::dir(0.3, 1.0), [0.0, 0.0, -1.0]));
    for &(u, v) in &[(0.1, 0.2), (0.7, 0.9), (0.999, 0.5), (0.0, 0.01)] {
        let (u2, v2) = EnvMap::uv(EnvMap::dir(u, v));
        assert!(
            (u2 - u).abs() < 1e-12 && (v2 - v).abs() < 1e-12,
            "{u} {v} -> {u2} {v2}"
        );
    }
    let env = pattern(4);
    // Row 0 touches the zenith; columns grow with φ from +x towards +y.
    assert!(env.texel_dir(0, 0).z > 0.9);
    assert!(env.texel_dir(1, 3).z < -0.9);
    let d = env.texel_dir(1, 2);
    assert!(d.x > 0.0 && d.y > 0.0 && d.z < 0.0);
}

#[test]
fn lookup_at_texel_centres_returns_the_texel() {
    let env = pattern(16);
    for j in 0..env.height() {
        for i in 0..env.width() {
            assert_eq!(
                env.lookup(env.texel_dir(i, j)),
                env.texel(i, j),
                "({i}, {j})"
            );
        }
    }
}

#[test]
fn lookup_is_bilinear_and_wraps_in_phi() {
    let env = pattern(8);
    let (w, h) = (env.width() as f64, env.height() as f64);
    let mean = |a: [f32; 3], b: [f32; 3]| [0, 1, 2].map(|c| 0.5 * (a[c] + b[c]));
    // Halfway between columns 2 and 3 of row 4.
    let got = env.lookup(EnvMap::dir(3.0 / w, 4.5 / h));
    let want = mean(env.texel(2, 4), env.texel(3, 4));
    for c in 0..3 {
        assert!(
            (got[c] - want[c]).abs() <= 1e-5 * want[c].abs().max(1.0),
            "{got:?} {want:?}"
        );
    }
    // Across the seam φ = 0: between the last and the first column.
    let got = env.lookup(EnvMap::dir(0.0, 4.5 / h));
    let want = mean(env.texel(env.width() - 1, 4), env.texel(0, 4));
    for c in 0..3 {
        assert!(
            (got[c] - want[c]).abs() <= 1e-5 * want[c].abs().max(1.0),
            "{got:?} {want:?}"
        );
    }
    // Above the first row's centres: clamped to row 0 (still interpolated in φ).
    assert_eq!(env.lookup(EnvMap::dir(2.5 / w, 0.1 / h)), env.texel(2, 0));
}

#[test]
fn solid_angles_sum_to_four_pi() {
    for h in [1usize, 2, 7, 64, 255, 1000] {
        let env = EnvMap::new(2 * h, h, vec![[1.0; 3]; 2 * h * h]).unwrap();
        let sum: f64 = (0..h).map(|j| env.texel_solid_angle(j)).sum::<f64>() * (2 * h) as f64;
        assert!((sum - 4.0 * PI).abs() < 1e-6, "h={h}: {sum}");
        let e = env.integral();
        assert!((e[0] - 4.0 * PI).abs() < 1e-6);
    }
}

#[test]
fn default_sky_is_deterministic_and_as_documented() {
    let a = EnvMap::default_sky(128).unwrap();
    assert_eq!(a, EnvMap::default_sky(128).unwrap());
    assert!(a.warnings().is_empty());
    for h in [64usize, 128, 256] {
        let e = EnvMap::default_sky(h).unwrap().integral();
        for ch in 0..3 {
            let r = e[ch] / DEFAULT_SKY_ENERGY[ch];
            assert!(
                (r - 1.0).abs() < 1e-3,
                "h={h} ch={ch}: {} vs {}",
                e[ch],
                DEFAULT_SKY_ENERGY[ch]
            );
        }
    }
    // The brightest texel is the sun's, within a texel of the documented direction.
    let (k, _) = a
        .texels()
        .iter()
        .enumerate()
        .max_by(|x, y| x.1[0].total_cmp(&y.1[0]))
        .unwrap();
    let d = a.texel_dir(k % a.width(), k / a.width());
    let sun = Vec3::from_array(DEFAULT_SKY_SUN_DIR);
    assert!(d.cross(sun).length().atan2(d.dot(sun)) < PI / 128.0 * 1.5);
    // Blue zenith, whiter horizon, dim ground.
    let zen = a.texel(0, 0);
    assert!(zen[2] > 2.0 * zen[0]);
    let hor = a.lookup(EnvMap::dir(0.9, 0.49));
    assert!(hor[0] > 0.8 && hor[2] > 0.8);
    let ground = a.lookup(EnvMap::dir(0.5, 0.9));
    assert!(ground.iter().all(|&v| v < 0.2));
    assert!(EnvMap::default_sky(0).is_err());
}

#[test]
fn png_preview_is_written() {
    let p = tmp("preview.png");
    EnvMap::default_sky(16).unwrap().write_png(&p, 0.0).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert!(write_png_rgb(tmp("bad.png"), 4, 2, &[0.0; 5], 0.0).is_err());
    assert_eq!(tonemap_u8(0.0, 0.0), 0);
    assert_eq!(tonemap_u8(1.0, 0.0), 255);
    assert_eq!(tonemap_u8(0.25, 1.0), tonemap_u8(0.5, 0.0));
    assert_eq!(tonemap_u8(f32::NAN, 0.0), 0);
}

// ---------------------------------------------------------------------------------------------
// Fits.

fn angle(a: Vec3<f64>, b: Vec3<f64>) -> f64 {
    a.cross(b).length().atan2(a.dot(b))
}

/// Measured with the default options on the 512 × 256 default sky (test profile): rel_l2 =
/// 0.0453 / 0.0448 / 0.0448 for n = 1 / 4 / 16 (the sun's disc shape dominates the squared
/// error), background-only 1.0 / 0.393 / 0.228, energy ratios within 1.7 % at n = 16.
#[test]
fn default_sky_fit_improves_with_n_and_meets_its_bounds() {
    let env = EnvMap::default_sky(256).unwrap();
    let opts = FitOptions::default();
    let fits: Vec<SgFit> = [1usize, 4, 16]
        .iter()
        .map(|&n| fit_sgs(&env, n, &opts).unwrap())
        .collect();
    for (f, n) in fits.iter().zip([1usize, 4, 16]) {
        assert_eq!(f.lobes.len(), n);
        assert_eq!(f.hot_spot_lobes, 1, "the sun gets a lobe");
        // The sun lobe points at the sun and is about as sharp as a 1° disc.
        let sun = f.lobes[0];
        assert!(angle(sun.axis, Vec3::from_array(DEFAULT_SKY_SUN_DIR)) < 0.1f64.to_radians());
        assert!(sun.nu > 5e3 && sun.nu < 5e4, "{}", sun.nu);
    }
    // The sky's error falls steadily; the whole map's (sun-dominated) never rises by more than
    // 0.1 %.
    assert!(fits[1].rel_l2_background < 0.8 * fits[0].rel_l2_background);
    assert!(fits[2].rel_l2_background < 0.8 * fits[1].rel_l2_background);
    assert!(fits[1].rel_l2 <= fits[0].rel_l2 * 1.001);
    assert!(fits[2].rel_l2 <= fits[1].rel_l2 * 1.001);
    // Bounds: measured + 20 %.
    let f16 = &fits[2];
    assert!(f16.rel_l2 < 0.0448 * 1.2, "{}", f16.rel_l2);
    assert!(
        f16.rel_l2_background < 0.228 * 1.2,
        "{}",
        f16.rel_l2_background
    );
    for ch in 0..3 {
        assert!(
            (f16.energy_ratio[ch] - 1.0).abs() < 0.03,
            "{:?}",
            f16.energy_ratio
        );
        let m = env.integral()[ch];
        assert!((f16.map_energy[ch] - m).abs() < 1e-9 * m);
    }
    // The reported error is the public measure applied to the lobes.
    assert!((rel_l2_error(&env, &f16.lobes) / f16.rel_l2 - 1.0).abs() < 1e-6);
    // eval is the sum of the lobes.
    let d = env.texel_dir(10, 20);
    let sum = f16.lobes.iter().fold([0.0; 3], |acc, l| {
        let e = l.eval(d);
        [acc[0] + e[0], acc[1] + e[1], acc[2] + e[2]]
    });
    assert_eq!(f16.eval(d), sum);
}

fn truth() -> Vec<RgbSg> {
    let n = |x: f64, y: f64, z: f64| Vec3::new(x, y, z).normalize();
    vec![
        RgbSg::new(n(1.0, 0.2, 0.5), 8.0, [2.0, 1.5, 1.0]).unwrap(),
        RgbSg::new(n(-0.3, 0.8, 0.2), 60.0, [0.5, 3.0, 1.0]).unwrap(),
        RgbSg::new(n(0.1, -0.4, -0.9), 300.0, [4.0, 2.0, 6.0]).unwrap(),
    ]
}

#[test]
fn a_sum_of_three_sgs_is_recovered_by_a_three_lobe_fit() {
    let lobes = truth();
    let env = EnvMap::from_fn(128, |d| {
        let mut s = [0.0f64; 3];
        for l in &lobes {
            let e = l.eval(d);
            for c in 0..3 {
                s[c] += e[c];
            }
        }
        [s[0] as f32, s[1] as f32, s[2] as f32]
    })
    .unwrap();
    let fit = fit_sgs(&env, 3, &FitOptions::default()).unwrap();
    assert_eq!(fit.hot_spot_lobes, 0);
    assert!(fit.rel_l2 < 1e-2, "rel_l2 = {}", fit.rel_l2);
    // Each true lobe has a fitted twin.
    for t in &lobes {
        let f = fit
            .lobes
            .iter()
            .min_by(|a, b| angle(a.axis, t.axis).total_cmp(&angle(b.axis, t.axis)))
            .unwrap();
        assert!(
            angle(f.axis, t.axis) < 0.5f64.to_radians(),
            "{f:?} vs {t:?}"
        );
        assert!((f.nu / t.nu - 1.0).abs() < 0.05, "{f:?} vs {t:?}");
        for c in 0..3 {
            assert!((f.c[c] / t.c[c] - 1.0).abs() < 0.05, "{f:?} vs {t:?}");
        }
    }
    for ch in 0..3 {
        assert!(
            (fit.energy_ratio[ch] - 1.0).abs() < 1e-2,
            "{:?}",
            fit.energy_ratio
        );
    }
}

#[test]
fn progress_hook_reports_every_step() {
    let env = EnvMap::default_sky(64).unwrap();
    let mut steps = Vec::new();
    let fit =
        fit_sgs_with_progress(&env, 4, &FitOptions::default(), &mut |p| steps.push(*p)).unwrap();
    assert_eq!(fit.lobes.len(), 4);
    assert_eq!(steps[0].stage, FitStage::HotSpots);
    assert!(steps.iter().any(|p| p.stage == FitStage::Greedy));
    assert!(steps
        .windows(2)
        .all(|w| w[1].step > w[0].step && w[1].total == w[0].total));
    assert_eq!(steps.last().unwrap().step, steps[0].total);
}

#[test]
fn fit_handles_edge_cases() {
    let env = EnvMap::default_sky(32).unwrap();
    assert!(fit_sgs(&env, 0, &FitOptions::default()).is_err());
    let bad = FitOptions {
        fit_height: 0,
        ..FitOptions::default()
    };
    assert!(fit_sgs(&env, 2, &bad).is_err());
    // A black map: zero error, no NaN.
    let black = EnvMap::new(16, 8, vec![[0.0; 3]; 128]).unwrap();
    let fit = fit_sgs(&black, 3, &FitOptions::default()).unwrap();
    assert_eq!(fit.rel_l2, 0.0);
    assert!(fit
        .lobes
        .iter()
        .all(|l| l.c.iter().all(|c| c.is_finite() && *c < 1e-9)));
    assert!(fit.energy_ratio.iter().all(|r| r.is_finite()));
    // A constant map: one broad lobe does well.
    let grey = EnvMap::new(16, 8, vec![[1.0; 3]; 128]).unwrap();
    let fit = fit_sgs(&grey, 1, &FitOptions::default()).unwrap();
    assert!(fit.rel_l2 < 0.2, "{}", fit.rel_l2);
    // A bright speck with under 1 % of the energy takes no lobe of its own; a bright one does.
    for (peak, hot) in [(150.0f32, 0usize), (2000.0, 1)] {
        let mut t = vec![[1.0f32; 3]; 256 * 128];
        t[64 * 256 + 40] = [peak; 3];
        let map = EnvMap::new(256, 128, t).unwrap();
        let fit = fit_sgs(&map, 2, &FitOptions::default()).unwrap();
        assert_eq!(fit.hot_spot_lobes, hot, "peak {peak}");
    }
    // Without hot-spot handling the fit still runs.
    let plain = FitOptions {
        max_hot_spots: 0,
        ..FitOptions::default()
    };
    let fit = fit_sgs(&env, 2, &plain).unwrap();
    assert_eq!(fit.hot_spot_lobes, 0);
    assert_eq!(fit.rel_l2, fit.rel_l2_background);
}

#[test]
fn rgb_sg_validates_and_splits_into_channels() {
    assert!(RgbSg::new(Vec3::new(0.0, 0.0, 2.0), 1.0, [1.0; 3]).is_err());
    assert!(RgbSg::new(Vec3::new(0.0, 0.0, 1.0), -1.0, [1.0; 3]).is_err());
    assert!(RgbSg::new(Vec3::new(0.0, 0.0, 1.0), 1.0, [1.0, -1.0, 0.0]).is_err());
    let l = RgbSg::new(Vec3::new(0.0, 0.0, 1.0), 3.0, [1.0, 2.0, 0.0]).unwrap();
    let v = Vec3::new(0.6, 0.0, 0.8);
    let e = l.eval(v);
    for (k, ek) in e.iter().enumerate() {
        let sg = l.channel(k).unwrap();
        assert!((sg.eval(v) - ek).abs() <= 1e-15 * ek.max(1e-300));
    }
    assert!(l.channel(3).is_err());
    let i = l.integral();
    assert!((i[1] - 2.0 * PI * (1.0 - (-12.0f64).exp()) / 3.0).abs() < 1e-12);
}

// ---------------------------------------------------------------------------------------------
// The fit's limits and checks.

/// An interior-like map, `2h × h`: a dim room (0.05), a bright window larger than a hot spot
/// (radiance 40 over about 0.09 sr), two thin lamp strips one texel high (radiance 300), and a
/// scatter of single bright texels (radiance 20), none of them a hot spot: the features a block
/// sample cannot resolve.
fn interior(h: usize) -> EnvMap {
    let w = 2 * h;
    let mut seed = 2013u64;
    let mut rnd = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 33) as f64 / (1u64 << 31) as f64
    };
    let mut t = vec![[0.05f32, 0.045, 0.04]; w * h];
    for j in h / 3..h / 2 {
        for i in w / 8..w / 8 + w / 12 {
            t[j * w + i] = [40.0, 38.0, 35.0];
        }
    }
    for i in w / 2..w / 2 + w / 6 {
        t[(h / 6) * w + i] = [300.0, 290.0, 260.0];
        t[(h / 5) * w + i + w / 5] = [280.0, 300.0, 310.0];
    }
    for _ in 0..40 {
        let (i, j) = ((rnd() * w as f64) as usize, (rnd() * h as f64) as usize);
        t[j.min(h - 1) * w + i.min(w - 1)] = [20.0, 18.0, 15.0];
    }
    EnvMap::new(w, h, t)
        .unwrap()
        .with_name("generated interior")
}

/// Every invariant of a finished fit that the library states, checked from outside.
fn assert_within_limits(env: &EnvMap, n: usize, fit: &SgFit) {
    let what = format!("{} at {n} lobes", env.describe());
    assert_eq!(fit.lobes.len(), n, "{what}");
    let max_texel = env
        .texels()
        .iter()
        .flat_map(|t| t.iter().copied())
        .fold(0.0f32, f32::max) as f64;
    for (k, l) in fit.lobes.iter().enumerate() {
        assert!(
            l.nu.is_finite() && (NU_MIN..=NU_MAX).contains(&l.nu),
            "{what}: {k} {l:?}"
        );
        assert!(
            l.c.iter().all(|c| c.is_finite() && *c >= 0.0),
            "{what}: {k} {l:?}"
        );
        if k >= fit.hot_spot_lobes {
            assert!(l.nu <= nu_max_background(env.height()), "{what}: {k} {l:?}");
            assert!(
                l.c.iter().all(|&c| c <= AMPLITUDE_FACTOR * max_texel),
                "{what}: {k} {l:?}"
            );
        }
    }
    // The error against the map never above the fit it started from, nor above no light.
    assert!(
        fit.rel_l2 <= fit.rel_l2_start && fit.rel_l2 < 1.0,
        "{what}: {fit:?}"
    );
    // The reported error is the public measure, and the energy within the stated tolerance.
    assert!(
        (rel_l2_error(env, &fit.lobes) / fit.rel_l2 - 1.0).abs() < 1e-9,
        "{what}"
    );
    for r in fit.energy_ratio {
        assert!(r <= ENERGY_FACTOR, "{what}: {:?}", fit.energy_ratio);
    }
    assert!(check_fit(env, n, fit).is_ok(), "{what}");
}

/// Sharp features that block samples cannot resolve: no background lobe becomes sharper than
/// the map's texels or brighter than `AMPLITUDE_FACTOR` × its brightest texel (a lobe that
/// slips between the samples could otherwise grow without bound and carry the energy of the
/// whole map), at counts on both sides of the joint/neighbourhood switch (48 background lobes)
/// (64). Measured (test profile): rel L2 0.311 / 0.0863 / 0.0549 at 8 / 32 / 64 lobes (0.0549 at
/// 128 too); bounds: the 64-lobe error within measured + 20 % and above half of it.
#[test]
fn fits_of_unresolved_features_stay_within_their_limits() {
    let env = interior(32);
    let mut last = 1.0;
    for n in [8, 32, 64] {
        let fit = fit_sgs(&env, n, &FitOptions::default()).unwrap();
        println!(
            "interior {n}: rel L2 {:.4} (start {:.4}, refined {}), energy {:.3?}, {:.2} s",
            fit.rel_l2, fit.rel_l2_start, fit.refined, fit.energy_ratio, fit.seconds
        );
        assert_within_limits(&env, n, &fit);
        // More lobes do not make the fit worse (within 2 %).
        assert!(fit.rel_l2 < last * 1.02, "{n}: {} after {last}", fit.rel_l2);
        last = fit.rel_l2;
    }
    assert!(last < 0.0549 * 1.2 && last > 0.0549 * 0.5, "{last}");
}

/// A fit that breaks a stated limit is an `Error::Fit` naming the map and the lobe count: an
/// amplified lobe (the energy blow-up, whose culled light keeps one lobe), a non-finite lobe, an
/// error above the fit it started from.
#[test]
fn a_fit_that_breaks_its_limits_is_an_error_naming_the_map() {
    let env = interior(16);
    let fit = fit_sgs(&env, 6, &FitOptions::default()).unwrap();
    assert!(check_fit(&env, 6, &fit).is_ok());
    let integral = |lobes: &[RgbSg]| {
        lobes.iter().fold([0.0; 3], |e, l| {
            let i = l.integral();
            [e[0] + i[0], e[1] + i[1], e[2] + i[2]]
        })
    };
    let mut blown = fit.clone();
    blown.lobes[2].c = blown.lobes[2].c.map(|c| c * 1e14);
    blown.fit_energy = integral(&blown.lobes);
    let mut nan = fit.clone();
    nan.lobes[1].nu = f64::NAN;
    let mut worse = fit.clone();
    worse.rel_l2 = worse.rel_l2_start * 1.01;
    for (bad, says) in [(blown, "energy"), (nan, "lobe 1"), (worse, "relative L2")] {
        match check_fit(&env, 6, &bad) {
            Err(Error::Fit { map, lobes, why }) => {
                assert_eq!(map, "generated interior (32x16 texels)");
                assert_eq!(lobes, 6);
                assert!(why.contains(says), "{why}");
                let e = check_fit(&env, 6, &bad).unwrap_err().to_string();
                assert!(
                    e.contains("generated interior") && e.contains("6 lobes"),
                    "{e}"
                );
            }
            other => panic!("{says}: {other:?}"),
        }
    }
    // Counts beyond the stated maximum are rejected up front.
    assert!(fit_sgs(&env, MAX_FIT_LOBES + 1, &FitOptions::default()).is_err());
}

/// A vendored real map at 48 and 64 lobes (the counts where fits of real maps diverged; `night`,
/// where the refinement is kept at both): every invariant holds. Measured (`asg bench --fits`,
/// benches/results/fits.md, the other maps there too): rel L2 0.253 / 0.223.
#[test]
fn vendored_maps_fit_within_their_limits_at_48_and_64_lobes() {
    for map in ["night"] {
        let p = format!("{}/tests/data/hdri/{map}.exr", env!("CARGO_MANIFEST_DIR"));
        let env = EnvMap::read_exr(&p).unwrap();
        assert_eq!(env.name(), p);
        for n in [48, 64] {
            let fit = fit_sgs(&env, n, &FitOptions::default()).unwrap();
            println!(
                "{map} {n}: rel L2 {:.4} (start {:.4}, refined {}), energy {:.3?}, {:.2} s",
                fit.rel_l2, fit.rel_l2_start, fit.refined, fit.energy_ratio, fit.seconds
            );
            assert_within_limits(&env, n, &fit);
        }
    }
}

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

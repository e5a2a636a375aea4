//! Invariant checks on derived data: a warped lobe (`math::warp::warp`) and a prepared material
//! (`render::material::Prepared`) that break their stated limits are an `Error::Invariant`
//! naming the input, where they arise; over the domain the inputs' validation accepts (random
//! samples to its limits) the checks pass, with the measured margins.
#![cfg(feature = "render")]

use asg::math::integral::integral_exact;
use asg::math::lobe::max_bandwidth;
use asg::math::warp::{warp, WarpMethod, WARP_ENERGY_FACTOR};
use asg::math::{Asg, Frame, Real, Vec3};
use asg::render::material::{Prepared, ENERGY_FACTOR};
use asg::render::scene::{Material, Ndf, MAX_MAGNITUDE, MAX_SHARPNESS};
use asg::Error;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// An NDF lobe with `x_h` at `alpha_deg` from X about Z.
fn ndf<T: Real>(lambda: f64, mu: f64, alpha_deg: f64) -> Asg<T> {
    let (s, c) = alpha_deg.to_radians().sin_cos();
    let xh = Vec3::new(c, s, 0.0);
    let z = Vec3::new(0.0, 0.0, 1.0);
    let f = Frame::new(xh, z.cross(xh), z).unwrap();
    Asg::new(f, lambda, mu, 1.0).unwrap().cast()
}

/// The view at polar angle `theta_deg` in the XZ plane.
fn view<T: Real>(theta_deg: f64) -> Vec3<T> {
    let (s, c) = theta_deg.to_radians().sin_cos();
    Vec3::new(s, 0.0, c).cast::<T>().normalize()
}

fn invariant<T: std::fmt::Debug>(r: Result<T, Error>, what: &str, needles: &[&str]) {
    match r {
        Err(Error::Invariant {
            what: w,
            input,
            why,
        }) => {
            assert_eq!(w, what, "{input}: {why}");
            let text = format!("{input}: {why}");
            for n in needles {
                assert!(text.contains(n), "{n:?} not in {text:?}");
            }
        }
        other => panic!("expected Error::Invariant for the {what}, got {other:?}"),
    }
}

/// Near grazing the warp scales a bandwidth by up to `1/(4ε²)` = 2.5e7: an NDF lobe within that
/// of the maximum warps past it, an error naming the lobe and the view; one below it warps.
#[test]
fn a_warped_lobe_above_the_maximum_bandwidth_is_an_error() {
    fn case<T: Real>(lambda: f64) {
        let max = max_bandwidth::<T>().f64();
        let d = ndf::<T>(lambda, lambda, 30.0);
        let o = view::<T>(90.0 - 1e-4);
        for method in WarpMethod::ALL {
            invariant(
                warp(&d, o, method),
                "warped lobe",
                &["above the maximum", &format!("lambda={}", d.lambda())],
            );
            // 1e-5 of it: the warp stays below the maximum, within 100 times of it.
            let w = warp(&ndf::<T>(lambda * 1e-5, lambda * 1e-5, 30.0), o, method).unwrap();
            assert!(
                w.lambda().f64() <= max && w.lambda().f64() > 1e-2 * max,
                "{w:?}"
            );
        }
    }
    case::<f64>(1e150);
    case::<f32>(1e15);
}

/// The eigen-solve of the warped form cancels in its smaller bandwidth for an NDF lobe of large
/// anisotropy rotated against the incidence plane: in `f32` at λ/μ = 1e9 it keeps none of it
/// (the form's is 8), an energy off the form's by more than [`WARP_ENERGY_FACTOR`] — an error.
/// The same lobe in `f64`, and in `f32` at λ/μ = 1e4, keep it.
#[test]
fn a_warped_lobe_that_lost_its_energy_is_an_error() {
    let o = view::<f32>(60.0);
    invariant(
        warp(&ndf::<f32>(2e10, 20.0, 45.0), o, WarpMethod::Full),
        "warped lobe",
        &["energy", "lambda=20000000000"],
    );
    let w = warp(&ndf::<f64>(2e10, 20.0, 45.0), view(60.0), WarpMethod::Full).unwrap();
    // The form's determinant λμ/(16 d²), d = cos 60°: kept to rounding.
    let det = 2e10 * 20.0 / (16.0 * 0.25);
    assert!((w.lambda() * w.mu() / det - 1.0).abs() < 1e-6, "{w:?}");
    let w = warp(&ndf::<f32>(2e4, 2.0, 45.0), o, WarpMethod::Full).unwrap();
    let det = 2e4 * 2.0 / (16.0 * 0.25);
    assert!(
        (f64::from(w.lambda() * w.mu()) / det - 1.0).abs() < 1e-2,
        "{w:?}"
    );
}

/// Over the NDF lobes a scene's materials make (bandwidths from 5e-7 to 1e12), any orientation
/// and any front-facing view, grazing ones included, the f64 warp never breaks its limits, and
/// its energy ratio stays at 1 to rounding where it is checked; in f32 likewise for bandwidths up
/// to 1e11 (whose warps stay below f32's maximum) and anisotropies up to λ/μ = 1e5.
#[test]
fn warped_lobes_over_the_accepted_domain_keep_their_limits() {
    let mut rng = ChaCha8Rng::seed_from_u64(20);
    let mut worst = [0.0f64; 2];
    let mut checked = 0;
    for _ in 0..20_000 {
        let l = 10f64.powf(rng.random_range(-6.3..12.0));
        let aniso = 10f64.powf(rng.random_range(0.0..5.0));
        let m = (l / aniso).max(1e-7);
        let alpha = rng.random_range(0.0..180.0);
        let theta = 90.0 * (1.0 - 10f64.powf(rng.random_range(-7.0..0.0)));
        let det = |lambda: f64, mu: f64| {
            let d = theta.to_radians().cos().max(1e-4);
            lambda * mu / (16.0 * d * d)
        };
        let w = warp(&ndf::<f64>(l, m, alpha), view(theta), WarpMethod::Full)
            .unwrap_or_else(|e| panic!("λ={l} μ={m} α={alpha} θ={theta}: {e}"));
        let (e1, e2) = (w.lambda(), w.mu());
        if det(l, m) / e1 >= 1.0 {
            checked += 1;
            worst[0] = worst[0].max((e1 * e2 / det(l, m) - 1.0).abs());
        }
        let w32 = warp(&ndf::<f32>(l, m, alpha), view(theta), WarpMethod::Full);
        if l > 1e11 {
            continue;
        }
        let w32 = w32.unwrap_or_else(|e| panic!("f32 λ={l} μ={m} α={alpha} θ={theta}: {e}"));
        let (e1, e2) = (f64::from(w32.lambda()), f64::from(w32.mu()));
        if det(l, m) / e1 >= 1.0 {
            worst[1] = worst[1].max((e1 * e2 / det(l, m) - 1.0).abs());
        }
        for method in WarpMethod::ALL {
            warp(&ndf::<f64>(l, m, alpha), view(theta), method).unwrap();
        }
    }
    eprintln!(
        "{checked} of 20000 warps in the energy check's range; worst |λ_i μ_i / det − 1|: f64 \
         {:.2e}, f32 {:.2e}",
        worst[0], worst[1]
    );
    assert!(checked > 5000);
    // Measured: f64 1.7e-11, f32 7.3e-3 (λ/μ up to 1e5; the limit is a factor 2 on the energy,
    // 4 on the determinant). Non-zero: the eigen-solve rounds.
    assert!(worst[0] < 5e-11 && worst[0] > 1e-14, "{worst:?}");
    assert!(worst[1] < 1.5e-2 && worst[1] > 1e-3, "{worst:?}");
    assert_eq!(WARP_ENERGY_FACTOR, 2.0);
}

fn material(ndf: Ndf) -> Material {
    Material {
        diffuse: [0.1; 3],
        specular: [1.0; 3],
        ndf,
        fresnel: None,
        shadowing: false,
    }
}

/// A roughness the scene's limits accept but whose lobe holds a bandwidth beyond `f32`'s
/// maximum (what the GPU tables hold) is an error naming the material; the smallest one the
/// scene accepts prepares.
#[test]
fn a_prepared_material_beyond_the_f32_bandwidth_is_an_error() {
    let ndf = Ndf::Beckmann { ax: 1e-10, ay: 0.1 };
    invariant(
        Prepared::new(&material(ndf)),
        "prepared material",
        &["Beckmann", "lambda = 9.99", "outside [0, 4.61", "f32"],
    );
    let lo = 1.0 / MAX_SHARPNESS;
    let ok = Prepared::new(&material(Ndf::Beckmann { ax: lo, ay: lo })).unwrap();
    assert!(ok.lobes[0].0 >= 1e12 * 0.999, "{ok:?}");
}

/// Explicit lobes whose energy is more than [`ENERGY_FACTOR`] times the NDF's are an error; at
/// just under the factor they prepare.
#[test]
fn a_prepared_material_with_too_much_energy_is_an_error() {
    let m = material(Ndf::AshikhminShirley {
        nu: 100.0,
        nv: 100.0,
    });
    let z = Frame::from_axis(Vec3::new(0.0, 0.0, 1.0)).unwrap();
    let lobe = |energy: f64| {
        let c = energy / integral_exact(50.0, 50.0);
        Asg::new(z, 50.0, 50.0, c).unwrap()
    };
    let p = Prepared::with_lobes(&m, &[lobe(0.99 * ENERGY_FACTOR)]).unwrap();
    assert!(p.check().is_ok());
    invariant(
        Prepared::with_lobes(&m, &[lobe(1.01 * ENERGY_FACTOR)]),
        "prepared material",
        &["AshikhminShirley", "energy 2.02"],
    );
    invariant(
        Prepared::with_lobes(&m, &[lobe(0.5), lobe(0.5), lobe(1.2)]),
        "prepared material",
        &["energy 2.2"],
    );
}

/// A material built by hand with a non-finite lobe, an infinite amplitude or no lobe fails
/// [`Prepared::check`], naming the lobe.
#[test]
fn a_hand_built_material_with_non_finite_lobes_fails_its_check() {
    let good = Prepared::new(&material(Ndf::Ggx { ax: 0.2, ay: 0.3 })).unwrap();
    good.check().unwrap();
    let with = |k: usize, lobe: (f64, f64, f64)| {
        let mut p = good.clone();
        p.lobes[k] = lobe;
        p.check()
    };
    invariant(
        with(1, (f64::NAN, 3.0, 0.0)),
        "prepared material",
        &["lobe 1", "lambda = NaN"],
    );
    invariant(
        with(2, (3.0, f64::INFINITY, 0.0)),
        "prepared material",
        &["lobe 2", "mu = inf"],
    );
    invariant(
        with(0, (3.0, -1.0, 0.0)),
        "prepared material",
        &["lobe 0", "mu = -1"],
    );
    invariant(
        with(0, (3.0, 3.0, f64::INFINITY)),
        "prepared material",
        &["lobe 0", "log c = inf"],
    );
    invariant(
        with(0, (3.0, 3.0, f64::NAN)),
        "prepared material",
        &["lobe 0", "log c = NaN"],
    );
    let mut empty = good.clone();
    empty.lobes.clear();
    invariant(empty.check(), "prepared material", &["no NDF lobe"]);
}

/// Every material the scene's validation accepts (random samples to its limits) prepares, and
/// its lobes' energy against the NDF's lies in the measured range.
#[test]
fn materials_over_the_accepted_domain_prepare_within_their_limits() {
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let mut range = [[f64::INFINITY, 0.0f64]; 3];
    let lo = 1.0 / MAX_SHARPNESS;
    for i in 0..3000 {
        let mut log_uniform = |a: f64, b: f64| 10f64.powf(rng.random_range(a.log10()..=b.log10()));
        let ndf = match i % 3 {
            0 => Ndf::AshikhminShirley {
                nu: log_uniform(1e-6, MAX_SHARPNESS),
                nv: log_uniform(1e-6, MAX_SHARPNESS),
            },
            1 => Ndf::Beckmann {
                ax: log_uniform(lo, MAX_MAGNITUDE),
                ay: log_uniform(lo, MAX_MAGNITUDE),
            },
            _ => Ndf::Ggx {
                ax: log_uniform(lo, 1.0),
                ay: log_uniform(lo, 1.0),
            },
        };
        let m = material(ndf);
        m.validate().unwrap();
        let p = Prepared::new(&m).unwrap_or_else(|e| panic!("{ndf:?}: {e}"));
        let energy: f64 = p
            .lobes
            .iter()
            .map(|&(l, m, c)| c.exp() * integral_exact(l, m))
            .sum();
        let r = &mut range[i % 3];
        *r = [r[0].min(energy), r[1].max(energy)];
    }
    eprintln!("energy of the lobes against the NDF's (AS, Beckmann, GGX): {range:?}");
    // Measured (the check's limit is a factor 2): AS 0.50–1.088, Beckmann 3e-12–1.000, GGX
    // 1.000–1.224.
    for (r, max) in range.iter().zip([1.088, 1.0, 1.224]) {
        assert!(r[1] <= max * 1.01 && r[1] >= max / 1.01, "{range:?}");
        assert!(r[1] < ENERGY_FACTOR);
    }
}

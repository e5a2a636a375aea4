//! The NDF lobes (docs/math.md §6.1) against the true NDFs, by the `reference` sphere quadrature:
//! relative L2 errors of the fits (Ashikhmin–Shirley reproduces K8), the normalisation of each
//! true `D`, stability at `h = n`, `f32`, and bad input.

use asg::math::ndf::{
    ashikhmin_shirley, ashikhmin_shirley_ndf, beckmann, beckmann_ndf, ggx, ggx_ndf, NdfModel,
    Normalization, GGX_DEFAULT_LOBES, GGX_FITS,
};
use asg::math::{Asg, Frame, Vec3};
use asg::reference::{self, sphere, Hint, Tolerance};

fn v(x: f64, y: f64, z: f64) -> Vec3<f64> {
    Vec3::new(x, y, z)
}

/// A tangent frame `[t, b, n]` tilted away from the world axes (so the tests exercise the frame).
fn frame() -> Frame<f64> {
    let n = v(0.3, -0.2, 0.9).normalize();
    let f = Frame::from_unit_axis(n);
    let (s, c) = 0.7f64.sin_cos();
    Frame::new(f.x() * c + f.y() * s, f.y() * c - f.x() * s, n).unwrap()
}

fn hints(lobes: &[Asg<f64>]) -> Vec<Hint> {
    lobes.iter().flat_map(Hint::of_asg).collect()
}

fn sum(lobes: &[Asg<f64>], h: Vec3<f64>) -> f64 {
    lobes.iter().map(|g| g.eval(h)).sum()
}

/// Relative L2 error on the sphere of the lobes against a true `D`.
fn rel_l2(d: impl Fn(Vec3<f64>) -> f64, lobes: &[Asg<f64>], f: &Frame<f64>) -> f64 {
    reference::l2_rel(d, |h| sum(lobes, h), f, &hints(lobes)).rel
}

/// Bounds on a measured error: within 20 % above (a regression) and 20 % below (a changed
/// mapping that would no longer reproduce the measurement).
fn within(what: &str, got: f64, measured: f64) {
    assert!(
        got <= 1.2 * measured && got >= measured / 1.2,
        "{what}: {got:.4e}, measured {measured:.4e} (bounds ±20 %)"
    );
}

/// (n_u, n_v, measured relative L2); docs/math.md §9 (K8): 4.1e-2, 5.0e-3, 5.5e-4, 2.2e-3.
const AS_CASES: [(f64, f64, f64); 4] = [
    (10.0, 100.0, 4.1457e-2),
    (88.9, 900.0, 5.0228e-3),
    (20000.0, 800.0, 5.4852e-4),
    (20000.0, 200.0, 2.1668e-3),
];

#[test]
fn ashikhmin_shirley_fit_reproduces_k8() {
    let f = frame();
    for &(nu, nv, measured) in &AS_CASES {
        let g = ashikhmin_shirley(&f, nu, nv).unwrap();
        assert_eq!((g.lambda(), g.mu()), (nu / 2.0, nv / 2.0));
        let e = rel_l2(|h| ashikhmin_shirley_ndf(h, &f, nu, nv), &[g], &f);
        eprintln!("AS ({nu},{nv}): relL2 {e:.4e}");
        within(&format!("AS ({nu},{nv})"), e, measured);
    }
}

/// (α_x, α_y, measured Beckmann relL2, measured GGX 3-lobe relL2).
const MICROFACET_CASES: [(f64, f64, f64, f64); 6] = [
    (0.05, 0.05, 2.3380e-3, 1.1898e-2),
    (0.05, 0.2, 2.3521e-2, 1.1994e-2),
    (0.1, 0.3, 5.4028e-2, 2.0772e-2),
    (0.2, 0.2, 3.7255e-2, 1.2023e-2),
    (0.3, 0.6, 2.1999e-1, 1.4233e-1),
    (0.5, 0.5, 2.2041e-1, 1.3236e-1),
];

#[test]
fn beckmann_fit_error() {
    let f = frame();
    for &(ax, ay, measured, _) in &MICROFACET_CASES {
        let g = beckmann(&f, ax, ay).unwrap();
        assert_eq!((g.lambda(), g.mu()), (1.0 / (ax * ax), 1.0 / (ay * ay)));
        let e = rel_l2(|h| beckmann_ndf(h, &f, ax, ay), &[g], &f);
        eprintln!("Beckmann ({ax},{ay}): relL2 {e:.4e}");
        within(&format!("Beckmann ({ax},{ay})"), e, measured);
    }
}

#[test]
fn ggx_fit_error() {
    let f = frame();
    for &(ax, ay, _, measured) in &MICROFACET_CASES {
        let lobes = ggx(&f, ax, ay, GGX_DEFAULT_LOBES).unwrap();
        assert_eq!(lobes.len(), 3);
        let e = rel_l2(|h| ggx_ndf(h, &f, ax, ay), &lobes, &f);
        eprintln!("GGX 3 lobes ({ax},{ay}): relL2 {e:.4e}");
        within(&format!("GGX ({ax},{ay})"), e, measured);
    }
}

#[test]
fn ggx_fit_converges_with_lobe_count() {
    // Small α: the error tends to the fit's own error in the normalised variable (GGX_FITS docs:
    // 0.233, 4.53e-2, 1.18e-2, 3.63e-3).
    let f = frame();
    let measured = [2.3313e-1, 4.5344e-2, 1.1816e-2, 3.6353e-3];
    let mut last = f64::INFINITY;
    for (n, &m) in (1..=GGX_FITS.len()).zip(&measured) {
        let lobes = ggx(&f, 0.01, 0.01, n).unwrap();
        let e = rel_l2(|h| ggx_ndf(h, &f, 0.01, 0.01), &lobes, &f);
        eprintln!("GGX {n} lobes (0.01, 0.01): relL2 {e:.4e}");
        within(&format!("GGX {n} lobes"), e, m);
        assert!(e < 0.4 * last);
        last = e;
    }
}

/// `∫ D(h) (h·n)^p dω_h` by quadrature, steered by the hints of `lobes`.
fn moment(d: impl Fn(Vec3<f64>) -> f64, p: i32, lobes: &[Asg<f64>], f: &Frame<f64>) -> f64 {
    let n = f.z();
    sphere::integrate(
        |h| d(h) * h.dot(n).max(0.0).powi(p),
        f,
        &hints(lobes),
        Tolerance::rel(1e-10),
    )
    .value
}

#[test]
fn true_ndfs_are_normalised() {
    let f = frame();
    for (nu, nv) in [
        (0.0, 0.0),
        (1.0, 5.0),
        (10.0, 100.0),
        (88.9, 900.0),
        (20000.0, 200.0),
    ] {
        let g = ashikhmin_shirley(&f, nu, nv).unwrap();
        let m = NdfModel::AshikhminShirley { nu, nv };
        assert_eq!(m.normalization(), Normalization::SolidAngle);
        let i = moment(|h| ashikhmin_shirley_ndf(h, &f, nu, nv), 0, &[g], &f);
        eprintln!("AS ({nu},{nv}): ∫D dω = {i}");
        assert!((i - 1.0).abs() < 1e-6, "AS ({nu},{nv}): {i}");
    }
    for (ax, ay) in [
        (0.01, 0.01),
        (0.05, 0.2),
        (0.3, 0.6),
        (0.5, 0.5),
        (1.0, 1.0),
    ] {
        let b = beckmann(&f, ax, ay).unwrap();
        assert_eq!(
            NdfModel::Beckmann { ax, ay }.normalization(),
            Normalization::ProjectedArea
        );
        let ib = moment(|h| beckmann_ndf(h, &f, ax, ay), 1, &[b], &f);
        let ig = moment(|h| ggx_ndf(h, &f, ax, ay), 1, &[b], &f);
        eprintln!("({ax},{ay}): Beckmann ∫D(h·n) = {ib}, GGX ∫D(h·n) = {ig}");
        assert!((ib - 1.0).abs() < 1e-6, "Beckmann ({ax},{ay}): {ib}");
        assert!((ig - 1.0).abs() < 1e-6, "GGX ({ax},{ay}): {ig}");
    }
    // GGX with α > 1 is still a normalised NDF (only its lobes are out of domain).
    let b = beckmann(&f, 2.0, 1.5).unwrap();
    let ig = moment(|h| ggx_ndf(h, &f, 2.0, 1.5), 1, &[b], &f);
    assert!((ig - 1.0).abs() < 1e-6, "GGX (2, 1.5): {ig}");
}

#[test]
fn lobes_keep_the_normalisation_at_small_roughness() {
    // The fits are leading-order: their projected area (AS: solid angle) tends to 1 as the lobes
    // sharpen. Measured: AS 1.00065, Beckmann 0.99927, GGX (3 lobes) 1.00142.
    let f = frame();
    let g = ashikhmin_shirley(&f, 20000.0, 800.0).unwrap();
    let i = moment(|h| g.eval(h), 0, &[g], &f);
    eprintln!("AS lobe (20000, 800): ∫G dω = {i}");
    assert!((i - 1.0).abs() < 1e-3, "{i}");
    let b = beckmann(&f, 0.02, 0.05).unwrap();
    let i = moment(|h| b.eval(h), 1, &[b], &f);
    eprintln!("Beckmann lobe (0.02, 0.05): ∫G (h·n) dω = {i}");
    assert!((i - 1.0).abs() < 1e-3, "{i}");
    let lobes = ggx(&f, 0.02, 0.05, GGX_DEFAULT_LOBES).unwrap();
    let i = moment(|h| sum(&lobes, h), 1, &lobes, &f);
    eprintln!("GGX lobes (0.02, 0.05): ∫ΣG (h·n) dω = {i}");
    assert!((i - 1.0).abs() < 2e-3, "{i}");
}

#[test]
fn true_ndfs_at_the_peak_and_below_the_horizon() {
    let f = frame();
    let n = f.z();
    let tau = std::f64::consts::TAU;
    let c_as = (101.0f64 * 11.0).sqrt() / tau;
    assert!((ashikhmin_shirley_ndf(n, &f, 10.0, 100.0) / c_as - 1.0).abs() < 1e-15);
    let c = 1.0 / (std::f64::consts::PI * 0.1 * 0.3);
    assert!((beckmann_ndf(n, &f, 0.1, 0.3) / c - 1.0).abs() < 1e-15);
    assert!((ggx_ndf(n, &f, 0.1, 0.3) / c - 1.0).abs() < 1e-15);
    // Continuous into the peak: the AS exponent limit, in f64 and f32, no 0/0.
    for eps in [1e-12, 1e-9, 1e-6, 1e-4] {
        let h = (n + f.x() * eps + f.y() * (0.5 * eps)).normalize();
        let d64 = ashikhmin_shirley_ndf(h, &f, 20000.0, 800.0);
        let s2 = (eps * eps + 0.25 * eps * eps) / (1.0 + 1.25 * eps * eps);
        let k = (20000.0 + 800.0 * 0.25) / 1.25;
        let want = c_as_of(20000.0, 800.0) * (-0.5 * k * s2).exp();
        assert!((d64 / want - 1.0).abs() < 1e-6, "{eps}: {d64} vs {want}");
        let d32 = ashikhmin_shirley_ndf(h.cast::<f32>(), &f.cast::<f32>(), 20000.0, 800.0);
        assert!(
            d32.is_finite() && (d32 as f64 / want - 1.0).abs() < 1e-4,
            "{eps}: {d32}"
        );
    }
    // Below and on the horizon, and for a zero h: 0.
    for h in [-n, f.x(), (f.x() - n * 1e-9).normalize(), v(0.0, 0.0, 0.0)] {
        assert_eq!(ashikhmin_shirley_ndf(h, &f, 10.0, 100.0), 0.0);
        assert_eq!(beckmann_ndf(h, &f, 0.1, 0.3), 0.0);
        assert_eq!(ggx_ndf(h, &f, 0.1, 0.3), 0.0);
    }
    // Just above the horizon: finite, no overflow of 1/cos⁴ against the exponential.
    let h = (f.x() + n * 1e-30).normalize();
    assert_eq!(beckmann_ndf(h, &f, 0.1, 0.3), 0.0);
    assert!(ggx_ndf(h, &f, 0.1, 0.3).is_finite());
    assert!(ashikhmin_shirley_ndf(h, &f, 10.0, 100.0).is_finite());
}

fn c_as_of(nu: f64, nv: f64) -> f64 {
    ((nu + 1.0) * (nv + 1.0)).sqrt() / std::f64::consts::TAU
}

#[test]
fn f32_matches_f64() {
    let f = frame();
    let f32f = f.cast::<f32>();
    let mut worst = [0.0f64; 3];
    for k in 0..400 {
        let t = k as f64 * 0.618;
        let r = 0.2 * (k as f64 / 400.0);
        let h = (f.z() + f.x() * (r * t.cos()) + f.y() * (r * t.sin())).normalize();
        let h32 = h.cast::<f32>();
        let pairs = [
            (
                ashikhmin_shirley_ndf(h, &f, 88.9, 900.0),
                ashikhmin_shirley_ndf(h32, &f32f, 88.9, 900.0) as f64,
            ),
            (
                beckmann_ndf(h, &f, 0.1, 0.3),
                beckmann_ndf(h32, &f32f, 0.1, 0.3) as f64,
            ),
            (
                ggx_ndf(h, &f, 0.1, 0.3),
                ggx_ndf(h32, &f32f, 0.1, 0.3) as f64,
            ),
        ];
        for (w, (a, b)) in worst.iter_mut().zip(pairs) {
            if a > 1e-30 {
                *w = w.max((b - a).abs() / a.max(1e-3));
            }
        }
    }
    eprintln!("f32 vs f64 worst relative differences (AS, Beckmann, GGX): {worst:?}");
    assert!(worst.iter().all(|&w| w < 1e-4), "{worst:?}");
    // The lobes too.
    let l32 = NdfModel::Ggx {
        ax: 0.1f32,
        ay: 0.3,
    }
    .lobes(&f32f)
    .unwrap();
    let l64 = NdfModel::Ggx {
        ax: 0.1f64,
        ay: 0.3,
    }
    .lobes(&f)
    .unwrap();
    for (a, b) in l32.iter().zip(&l64) {
        assert!((a.lambda() as f64 / b.lambda() - 1.0).abs() < 1e-6);
        assert!((a.log_c() as f64 - b.log_c()).abs() < 1e-6);
    }
}

#[test]
fn model_dispatch() {
    let f = frame();
    let h = (f.z() + f.x() * 0.05 - f.y() * 0.02).normalize();
    let models = [
        NdfModel::AshikhminShirley {
            nu: 88.9,
            nv: 900.0,
        },
        NdfModel::Beckmann { ax: 0.1, ay: 0.3 },
        NdfModel::Ggx { ax: 0.1, ay: 0.3 },
    ];
    let direct = [
        ashikhmin_shirley_ndf(h, &f, 88.9, 900.0),
        beckmann_ndf(h, &f, 0.1, 0.3),
        ggx_ndf(h, &f, 0.1, 0.3),
    ];
    for ((m, d), name) in models.iter().zip(direct).zip(NdfModel::<f64>::NAMES) {
        assert_eq!(m.name(), name);
        assert_eq!(m.eval(&f, h).unwrap(), d);
        // Non-unit h is normalised.
        assert!((m.eval(&f, h * 3.0).unwrap() / d - 1.0).abs() < 1e-12);
        let lobes = m.lobes(&f).unwrap();
        assert_eq!(lobes.len(), if name == "ggx" { 3 } else { 1 });
        assert!(lobes.iter().all(|g| g.frame() == &f));
    }
    assert_eq!(
        models[0].lobes(&f).unwrap()[0],
        ashikhmin_shirley(&f, 88.9, 900.0).unwrap()
    );
    assert_eq!(
        models[1].lobes(&f).unwrap()[0],
        beckmann(&f, 0.1, 0.3).unwrap()
    );
    assert_eq!(models[2].lobes(&f).unwrap(), ggx(&f, 0.1, 0.3, 3).unwrap());
}

#[test]
fn bad_parameters_are_errors() {
    let f = frame();
    let nan = f64::NAN;
    for (nu, nv) in [(-1.0, 10.0), (10.0, nan), (f64::INFINITY, 1.0)] {
        assert!(ashikhmin_shirley(&f, nu, nv).is_err());
        let m = NdfModel::AshikhminShirley { nu, nv };
        assert!(m.validate().is_err() && m.lobes(&f).is_err());
        assert!(m.eval(&f, f.z()).is_err());
    }
    for (ax, ay) in [(0.0, 0.1), (0.1, -0.1), (nan, 0.1), (0.1, f64::INFINITY)] {
        assert!(beckmann(&f, ax, ay).is_err());
        assert!(ggx(&f, ax, ay, 3).is_err());
        for m in [NdfModel::Beckmann { ax, ay }, NdfModel::Ggx { ax, ay }] {
            assert!(m.validate().is_err() && m.lobes(&f).is_err());
            assert!(m.eval(&f, f.z()).is_err());
        }
    }
    // GGX lobes need α ≤ 1 and 1..=4 lobes; the true D does not.
    assert!(matches!(
        ggx(&f, 1.5, 0.1, 3),
        Err(asg::Error::OutOfDomain { .. })
    ));
    assert!(ggx(&f, 1.0, 1.0, 3).is_ok());
    assert!(ggx(&f, 0.1, 0.1, 0).is_err() && ggx(&f, 0.1, 0.1, 5).is_err());
    assert!(NdfModel::Ggx { ax: 1.5, ay: 0.1 }.eval(&f, f.z()).is_ok());
    // Bad half vectors.
    let m = NdfModel::Beckmann { ax: 0.1, ay: 0.1 };
    for h in [
        v(0.0, 0.0, 0.0),
        v(nan, 0.0, 1.0),
        v(f64::INFINITY, 0.0, 1.0),
    ] {
        assert!(m.eval(&f, h).is_err(), "{h:?}");
    }
}

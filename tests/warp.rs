//! The spherical warp (supplemental Eq. 9–11, docs/math.md §6.2) against the exact warped NDF
//! `W(i) = D(normalize(i + o))`, integrated by the `reference` sphere quadrature; the quadratic
//! form against a finite-difference Hessian of the true warped exponent (C8); grazing, back-facing
//! and normal views in `f32` and `f64`.

use asg::math::warp::{warp, warp_jacobian, WarpMethod, GRAZING_EPSILON};
use asg::math::{Asg, Frame, Real, Vec3};
use asg::reference::{self, Hint};

fn v(x: f64, y: f64, z: f64) -> Vec3<f64> {
    Vec3::new(x, y, z)
}

/// The NDF lobe of K7/C8: frame `[cos α X + sin α Y, Z × x_h, Z]`, amplitude 1.
fn ndf(lambda: f64, mu: f64, alpha_deg: f64) -> Asg<f64> {
    let (s, c) = alpha_deg.to_radians().sin_cos();
    let xh = v(c, s, 0.0);
    let z = v(0.0, 0.0, 1.0);
    Asg::new(Frame::new(xh, z.cross(xh), z).unwrap(), lambda, mu, 1.0).unwrap()
}

/// The view at polar angle `theta` and azimuth `phi` (degrees) about Z.
fn view(theta_deg: f64, phi_deg: f64) -> Vec3<f64> {
    let (st, ct) = theta_deg.to_radians().sin_cos();
    let (sp, cp) = phi_deg.to_radians().sin_cos();
    v(st * cp, st * sp, ct)
}

/// The exact warped NDF `W(i) = D(normalize(i + o))` (0 where `i = −o`).
fn exact_warp(d: &Asg<f64>, o: Vec3<f64>, i: Vec3<f64>) -> f64 {
    let s = i + o;
    let n = s.length();
    if n < 1e-300 {
        0.0
    } else {
        d.eval(s * (1.0 / n))
    }
}

/// K7's measure: relative L2 over the sphere of the warped lobe (amplitude as warped, i.e. the
/// NDF's) against `W`.
fn warp_l2(d: &Asg<f64>, o: Vec3<f64>, method: WarpMethod) -> f64 {
    let w = warp(d, o, method).unwrap();
    let mut hints = Hint::of_asg(&w);
    hints.push(Hint::Point {
        axis: -o,
        width: 0.05,
    });
    let e = reference::l2_rel(|i| exact_warp(d, o, i), |i| w.eval(i), w.frame(), &hints);
    e.rel
}

/// (λ, μ, α, θ_o, measured full, measured no-cross): K7's cases and this crate's measurements
/// (K7 printed: 5.4e-2/5.4e-2, 7.6e-2/0.51, 0.13/0.51, 0.42/0.55; 0.17/0.17, 0.17/0.84,
/// 0.26/0.84, 0.59/0.84).
const K7: [(f64, f64, f64, f64, f64, f64); 8] = [
    (450.0, 44.45, 0.0, 60.0, 5.3633e-02, 5.3633e-02),
    (450.0, 44.45, 30.0, 30.0, 7.5640e-02, 5.1227e-01),
    (450.0, 44.45, 30.0, 60.0, 1.2678e-01, 5.1280e-01),
    (450.0, 44.45, 60.0, 80.0, 4.2476e-01, 5.4513e-01),
    (10000.0, 100.0, 0.0, 60.0, 1.7202e-01, 1.7202e-01),
    (10000.0, 100.0, 30.0, 30.0, 1.6736e-01, 8.4040e-01),
    (10000.0, 100.0, 30.0, 60.0, 2.5733e-01, 8.4042e-01),
    (10000.0, 100.0, 60.0, 80.0, 5.9364e-01, 8.4066e-01),
];

/// Bounds on a measured error: within 20 % above (a regression) and 20 % below (a changed
/// formula that would no longer reproduce the reference's numbers).
fn within(what: &str, got: f64, measured: f64) {
    assert!(
        got <= 1.2 * measured && got >= measured / 1.2,
        "{what}: {got:.4e}, measured {measured:.4e} (bounds ±20 %)"
    );
}

#[test]
fn k7_shape_errors() {
    for &(l, m, al, th, full_m, nc_m) in &K7 {
        let d = ndf(l, m, al);
        let o = view(th, 0.0);
        let full = warp_l2(&d, o, WarpMethod::Full);
        let nc = warp_l2(&d, o, WarpMethod::NoCross);
        eprintln!("K7 ({l},{m}) alpha={al} theta={th}: full {full:.4e} no-cross {nc:.4e}");
        within(&format!("full ({l},{m}) {al} {th}"), full, full_m);
        within(&format!("no-cross ({l},{m}) {al} {th}"), nc, nc_m);
        if al == 0.0 {
            // Axes aligned with the incidence plane: B = 0, the methods coincide.
            assert!((full - nc).abs() <= 1e-9 * full, "{full} vs {nc}");
        } else {
            assert!(full < 0.8 * nc, "full {full} not clearly better than {nc}");
        }
    }
}

/// The true warped exponent `g(i) = λ (h·x_h)² + μ (h·y_h)²`, `h = normalize(i + o)`.
fn exponent(d: &Asg<f64>, o: Vec3<f64>, i: Vec3<f64>) -> f64 {
    let h = (i + o).normalize();
    let l = d.frame().to_local(h);
    d.lambda() * l.x * l.x + d.mu() * l.y * l.y
}

/// The coefficients `[A, B, C]` of `g(normalize(z_i + αx' + βy'))  ≈ Aα² + 2Bαβ + Cβ²` by central
/// differences (step 1e-4), with `x' = normalize(z_h × o)`, `y' = z_i × x'`.
fn fd_form(d: &Asg<f64>, o: Vec3<f64>) -> ([f64; 3], Vec3<f64>, Vec3<f64>) {
    let zh = d.frame().z();
    let zi = zh * (2.0 * o.dot(zh)) - o;
    let xp = zh.cross(o).normalize();
    let yp = zi.cross(xp);
    let g = |a: f64, b: f64| exponent(d, o, (zi + xp * a + yp * b).normalize());
    let h = 1e-4;
    let g0 = g(0.0, 0.0);
    let gaa = (g(h, 0.0) - 2.0 * g0 + g(-h, 0.0)) / (h * h);
    let gbb = (g(0.0, h) - 2.0 * g0 + g(0.0, -h)) / (h * h);
    let gab = (g(h, h) - g(h, -h) - g(-h, h) + g(-h, -h)) / (4.0 * h * h);
    ([0.5 * gaa, 0.5 * gab, 0.5 * gbb], xp, yp)
}

/// The quadratic form of a lobe's exponent on the tangent vectors `u`, `w`.
fn lobe_form(g: &Asg<f64>, u: Vec3<f64>, w: Vec3<f64>) -> f64 {
    let f = g.frame();
    g.lambda() * u.dot(f.x()) * w.dot(f.x()) + g.mu() * u.dot(f.y()) * w.dot(f.y())
}

#[test]
fn c8_quadratic_form_matches_finite_differences() {
    let d = ndf(300.0, 40.0, 35.0);
    let o = view(55.0, 20.0);
    let (fd, xp, yp) = fd_form(&d, o);
    eprintln!("C8 finite differences: {fd:?}");
    // docs/math.md §9 (C8)'s finite-difference Hessian (half of it), to its printed digits.
    for (got, want) in fd.iter().zip([43.63104, -28.33101, 70.64583]) {
        assert!((got - want).abs() < 2e-5, "FD {got} vs C8 {want}");
    }
    let w = warp(&d, o, WarpMethod::Full).unwrap();
    let form = [
        lobe_form(&w, xp, xp),
        lobe_form(&w, xp, yp),
        lobe_form(&w, yp, yp),
    ];
    eprintln!("C8 warped lobe: {form:?}");
    for (got, want) in form.iter().zip(fd) {
        assert!((got - want).abs() < 1e-5, "lobe {got} vs FD {want}");
    }
    // The lobe's axis is the mirror direction, where the true exponent is 0.
    assert!((w.frame().z() - (d.frame().z() * (2.0 * o.dot(d.frame().z())) - o)).length() < 1e-14);
    assert!(exponent(&d, o, w.frame().z()).abs() < 1e-20);
}

#[test]
fn left_handed_ndf_frame_gives_the_same_lobe() {
    let d = ndf(300.0, 40.0, 35.0);
    let f = d.frame();
    let left = Asg::new(Frame::new(f.x(), -f.y(), f.z()).unwrap(), 300.0, 40.0, 1.0).unwrap();
    assert_eq!(left.frame().handedness(), -1.0);
    for th in [10.0, 55.0, 85.0] {
        let o = view(th, 20.0);
        let (a, b) = (
            warp(&d, o, WarpMethod::Full).unwrap(),
            warp(&left, o, WarpMethod::Full).unwrap(),
        );
        assert!((a.lambda() - b.lambda()).abs() < 1e-9 * a.lambda());
        assert!((a.mu() - b.mu()).abs() < 1e-9 * a.mu());
        for k in 0..50 {
            let t = k as f64 * 0.37;
            let i = (a.frame().z() + v(t.cos(), t.sin(), 0.3 * t.cos()) * 0.05).normalize();
            assert!((a.eval(i) - b.eval(i)).abs() < 1e-12, "{th} {i:?}");
        }
    }
}

#[test]
fn normal_view_uses_the_ndf_tangent() {
    let d = ndf(300.0, 40.0, 35.0);
    let z = d.frame().z();
    let w = warp(&d, z, WarpMethod::Full).unwrap();
    assert!((w.lambda() - 75.0).abs() < 1e-12 && (w.mu() - 10.0).abs() < 1e-12);
    assert!((w.frame().z() - z).length() < 1e-15);
    assert!(w.frame().x().dot(d.frame().x()).abs() > 1.0 - 1e-12);
    // Continuous into the normal view (a view 1e-8 rad off takes the x' = z_h × o branch only
    // above NORMAL_VIEW_EPSILON; both sides agree).
    for off in [1e-8f64, 1e-5, 1e-3] {
        let o = view(off.to_degrees(), 70.0);
        let wo = warp(&d, o, WarpMethod::Full).unwrap();
        assert!(
            (wo.lambda() - 75.0).abs() < 1e3 * off + 1e-9,
            "{off}: {}",
            wo.lambda()
        );
        assert!(
            (wo.mu() - 10.0).abs() < 1e3 * off + 1e-9,
            "{off}: {}",
            wo.mu()
        );
    }
}

/// Grazing and back-facing views in one precision: finite lobes, zero lobes where documented.
fn grazing<T: Real>() {
    let d64 = ndf(1e4, 100.0, 30.0);
    let d: Asg<T> = d64.cast();
    for method in WarpMethod::ALL {
        for oz in [0.5, 1e-2, 1e-3, 2e-4, GRAZING_EPSILON, 5e-5, 1e-6, 1e-9] {
            let o64 = v((1.0 - oz * oz).sqrt(), 0.0, oz);
            let o = o64.cast::<T>().normalize();
            let w = warp(&d, o, method).unwrap();
            let (l, m) = (w.lambda(), w.mu());
            assert!(
                l.is_finite() && m.is_finite() && w.log_c().is_finite(),
                "{oz}: {w:?}"
            );
            assert!(l >= m && m >= T::zero(), "{oz}: {w:?}");
            // Bandwidths capped by the clamp: A ≤ λ/(4ε²).
            assert!(l.f64() <= 1.001 * 1e4 / (4.0 * GRAZING_EPSILON * GRAZING_EPSILON));
            let j = warp_jacobian(&d, o).unwrap();
            assert!(j.is_finite() && j > T::zero(), "{oz}: {j}");
            let f = w.frame();
            for (a, b) in [(f.x(), f.y()), (f.y(), f.z()), (f.z(), f.x())] {
                assert!(a.dot(b).abs().f64() < 1e-5, "{oz}: frame {f:?}");
            }
            assert!(w.eval(f.z()).is_finite());
        }
        // Exactly grazing and back-facing: the zero lobe, Jacobian 0.
        for oz in [0.0f64, -1e-6, -0.5, -1.0] {
            let o = v((1.0 - oz * oz).sqrt(), 0.0, oz).cast::<T>();
            let w = warp(&d, o, method).unwrap();
            assert!(w.is_zero(), "{oz}: {w:?}");
            assert_eq!(w.eval(w.frame().z()), T::zero());
            assert_eq!(warp_jacobian(&d, o).unwrap(), T::zero());
            let f = w.frame();
            assert!(f.x().is_finite() && f.y().is_finite() && f.z().is_finite());
        }
    }
}

#[test]
fn grazing_and_back_facing_f64() {
    grazing::<f64>();
}

#[test]
fn grazing_and_back_facing_f32() {
    grazing::<f32>();
}

#[test]
fn f32_matches_f64() {
    for &(l, m, al, th, _, _) in &K7 {
        let d = ndf(l, m, al);
        for phi in [0.0, 40.0, 135.0] {
            let o = view(th, phi);
            for method in WarpMethod::ALL {
                let w64 = warp(&d, o, method).unwrap();
                let w32 = warp(&d.cast::<f32>(), o.cast::<f32>(), method).unwrap();
                let rel = |a: f32, b: f64| (a as f64 - b).abs() / b;
                assert!(rel(w32.lambda(), w64.lambda()) < 1e-5, "{w32:?} {w64:?}");
                assert!(rel(w32.mu(), w64.mu()) < 1e-5, "{w32:?} {w64:?}");
                let zf = w32.frame().z().cast::<f64>();
                assert!((zf - w64.frame().z()).length() < 1e-6);
                // Same function (the eigenvector sign is free): compare values near the peak.
                for k in 0..20 {
                    let t = k as f64 * 0.71;
                    let r = 0.5 / w64.mu().sqrt();
                    let i = (w64.frame().z() + v(t.cos(), t.sin(), 0.2) * r).normalize();
                    let (a, b) = (w32.eval(i.cast::<f32>()) as f64, w64.eval(i));
                    assert!((a - b).abs() < 1e-4, "{a} vs {b}");
                }
            }
        }
    }
}

#[test]
fn amplitude_unchanged_and_jacobian() {
    let d = Asg::new(*ndf(450.0, 44.45, 30.0).frame(), 450.0, 44.45, 3.5).unwrap();
    let o = view(60.0, 10.0);
    for method in WarpMethod::ALL {
        let w = warp(&d, o, method).unwrap();
        assert_eq!(w.log_c(), d.log_c());
    }
    let oz = o.dot(d.frame().z());
    assert!((warp_jacobian(&d, o).unwrap() - 1.0 / (4.0 * oz)).abs() < 1e-15);
    // ∫Ŵ ≈ 4 (o·z_h) ∫D (docs/math.md §6.2, the invariant λ_i μ_i = λμ/(16 (o·z_h)²)): the warped
    // lobe times the Jacobian keeps a sharp NDF's integral (both integrals by quadrature).
    let d = Asg::new(*ndf(1e4, 2e3, 30.0).frame(), 1e4, 2e3, 1.0).unwrap();
    let o = view(40.0, 0.0);
    let w = warp(&d, o, WarpMethod::Full).unwrap();
    let ratio = reference::integral(&w).value * warp_jacobian(&d, o).unwrap()
        / reference::integral(&d).value;
    eprintln!("integral ratio (1e4, 2e3) at 40°: {ratio}");
    assert!((ratio - 1.0).abs() < 1e-6, "{ratio}");
}

#[test]
fn bad_views_are_errors() {
    let d = ndf(300.0, 40.0, 35.0);
    for o in [
        v(0.0, 0.0, 0.0),
        v(0.0, 0.0, 2.0),
        v(f64::NAN, 0.0, 1.0),
        v(f64::INFINITY, 0.0, 0.0),
    ] {
        assert!(warp(&d, o, WarpMethod::Full).is_err(), "{o:?}");
        assert!(warp_jacobian(&d, o).is_err(), "{o:?}");
    }
}

#[test]
fn method_names() {
    for m in WarpMethod::ALL {
        assert_eq!(WarpMethod::from_name(m.name()), Some(m));
    }
    assert_eq!(WarpMethod::Full.name(), "full");
    assert_eq!(WarpMethod::NoCross.name(), "no-cross");
    assert_eq!(WarpMethod::from_name("paper"), None);
}

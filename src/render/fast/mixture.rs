//! `fast`'s step 4 (docs/math.md §6.5): one NDF Gaussian blurred by the light's quadratic, exactly
//! and in precision form ([`blur`]), and the expectation over the mixture's weight `W ~ Gamma(k)`
//! by Gauss–Hermite in `τ = ln(W/k)` around the integrand's peak (`gamma_nodes`), with the
//! stable forms it needs (`exp_minus_linear`, `ln_gamma_gap`).

use std::f64::consts::PI;

use super::sym::Sym;

/// The most Gauss–Hermite nodes.
pub const MAX_NODES: usize = 5;

/// The probabilists' Gauss–Hermite rule of `n` points (1 to [`MAX_NODES`], clamped): nodes and
/// weights (summing to 1) for `E[f(Z)]`, `Z ~ N(0, 1)`.
///
/// ```
/// let (z, w, n) = asg::render::fast::hermite(3);
/// assert_eq!(n, 3);
/// let var: f64 = (0..n).map(|j| w[j] * z[j] * z[j]).sum();
/// assert!((var - 1.0).abs() < 1e-12);
/// ```
pub fn hermite(n: usize) -> ([f64; MAX_NODES], [f64; MAX_NODES], usize) {
    let s6 = 6f64.sqrt();
    let s10 = 10f64.sqrt();
    let s3 = 3f64.sqrt();
    match n.clamp(1, MAX_NODES) {
        1 => ([0.0; 5], [1.0, 0.0, 0.0, 0.0, 0.0], 1),
        2 => ([-1.0, 1.0, 0.0, 0.0, 0.0], [0.5, 0.5, 0.0, 0.0, 0.0], 2),
        3 => (
            [-s3, 0.0, s3, 0.0, 0.0],
            [1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0, 0.0, 0.0],
            3,
        ),
        4 => {
            let (a, b) = ((3.0 - s6).sqrt(), (3.0 + s6).sqrt());
            let (wa, wb) = ((3.0 + s6) / 12.0, (3.0 - s6) / 12.0);
            ([-b, -a, a, b, 0.0], [wb, wa, wa, wb, 0.0], 4)
        }
        _ => {
            let (a, b) = ((5.0 - s10).sqrt(), (5.0 + s10).sqrt());
            let (wa, wb) = ((7.0 + 2.0 * s10) / 60.0, (7.0 - 2.0 * s10) / 60.0);
            ([-b, -a, 0.0, a, b], [wb, wa, 8.0 / 15.0, wa, wb], 5)
        }
    }
}

/// `ln Γ(x)` for `x > 0` (Stirling's series after shifting to `x ≥ 8`), to 1e-9.
///
/// ```
/// let g = asg::render::fast::ln_gamma(5.0);
/// assert!((g - 24f64.ln()).abs() < 1e-9);
/// ```
pub fn ln_gamma(mut x: f64) -> f64 {
    let mut shift = 0.0;
    while x < 8.0 {
        shift -= x.ln();
        x += 1.0;
    }
    shift + x * x.ln() - x + stirling_remainder(x)
}

/// `ln Γ(x) − (x ln x − x)` for `x ≥ 8` by Stirling's series `½ ln(2π/x) + 1/(12x) − …`, to
/// 1e-9.
fn stirling_remainder(x: f64) -> f64 {
    let z = 1.0 / (x * x);
    -0.5 * x.ln()
        + 0.5 * (2.0 * PI).ln()
        + (1.0 / 12.0 - z * (1.0 / 360.0 - z * (1.0 / 1260.0 - z / 1680.0))) / x
}

/// `e^τ − 1 − τ` without cancellation near `τ = 0` (its series to `τ⁹` for `|τ| < 1/4`).
///
/// ```
/// let v = asg::render::fast::exp_minus_linear(1e-3);
/// assert!((v / 5.001667e-7 - 1.0).abs() < 1e-6);
/// ```
pub fn exp_minus_linear(t: f64) -> f64 {
    if t.abs() < 0.25 {
        // Σ_{n=2}^{9} tⁿ/n! (the rest below 1e-11 of the value).
        let mut term = 0.5 * t * t;
        let mut sum = term;
        for n in 3..=9 {
            term *= t / f64::from(n);
            sum += term;
        }
        sum
    } else {
        t.exp() - 1.0 - t
    }
}

/// `ln Γ(k) − k ln k + k` for `k > 0`: Stirling's remainder `½ ln(2π/k) + …` for `k ≥ 8`
/// (no cancellation of the large terms), else from [`ln_gamma`].
///
/// ```
/// use asg::render::fast::{ln_gamma, ln_gamma_gap};
/// let k = 30.0;
/// assert!((ln_gamma_gap(k) - (ln_gamma(k) - k * f64::ln(k) + k)).abs() < 1e-9);
/// ```
pub fn ln_gamma_gap(k: f64) -> f64 {
    if k == 1.0 {
        // GGX's Gamma(1): ln Γ(1) − 0 + 1.
        return 1.0;
    }
    if k < 8.0 {
        return ln_gamma(k) - k * k.ln() + k;
    }
    stirling_remainder(k)
}

/// The light's quadratic at the product's peak `xs` (module docs, step 3):
/// `ln L ≈ l + gᵀδ − ½ δᵀHδ`, `δ = x − xs`, `H` positive semi-definite. `H` is singular where
/// `i(x)` is (at `o·h = 0`): the step after works with precisions only and never inverts it.
#[derive(Clone, Copy, Debug)]
pub(super) struct LightQuad {
    pub(super) l: f64,
    pub(super) g: [f64; 2],
    pub(super) h: Sym,
    pub(super) xs: [f64; 2],
}

/// One Gaussian of the NDF, `N(x; 0, (wD)⁻¹)` with `D = diag(2/b_x, 2/b_y)`, blurred by the
/// light's quadratic `q` (module docs, step 4) in precision form: with `Q = wD`, `A = H + Q`,
/// `b = g − Q xs`, the product lobe is `N(m, A⁻¹)`, `m = xs + A⁻¹b`, and
/// `ln ∫ e^{quadratic} N(x; 0, Q⁻¹) dx = l − ½ xsᵀQ xs + ½ bᵀA⁻¹b + ½ ln(|Q|/|A|)`.
/// Returns that log, `m`, `A⁻¹`, and its first two derivatives in `ln w` exactly:
/// `w ∂/∂w = w(−½ mᵀDm + 1/w − ½ tr(A⁻¹D))`,
/// `w² ∂²/∂w² = w²((Dm)ᵀA⁻¹(Dm) − 1/w² + ½ tr((A⁻¹D)²))`.
pub(super) fn blur(q: &LightQuad, (dx, dy): (f64, f64), w: f64) -> (f64, [f64; 2], Sym, f64, f64) {
    let (qa, qc) = (w * dx, w * dy);
    let a = q.h.add(&Sym::diag(qa, qc));
    let ai = a.inv();
    let b = [q.g[0] - qa * q.xs[0], q.g[1] - qc * q.xs[1]];
    let u = ai.mul(b);
    let m = [q.xs[0] + u[0], q.xs[1] + u[1]];
    let ln = q.l - 0.5 * (qa * q.xs[0] * q.xs[0] + qc * q.xs[1] * q.xs[1])
        + 0.5 * (b[0] * u[0] + b[1] * u[1])
        + 0.5 * (qa * qc / a.det()).ln();
    // With M = A⁻¹Q (= w A⁻¹D): tr M, tr M², and w² (Dm)ᵀA⁻¹(Dm) = (Qm)ᵀA⁻¹(Qm).
    let qm = [qa * m[0], qc * m[1]];
    let tr1 = ai.a * qa + ai.c * qc;
    let tr2 = (ai.a * qa).powi(2) + 2.0 * ai.b * ai.b * qa * qc + (ai.c * qc).powi(2);
    let mqm = m[0] * qm[0] + m[1] * qm[1];
    let d1 = -0.5 * mqm + 1.0 - 0.5 * tr1;
    let d2 = ai.quad(qm) - 1.0 + 0.5 * tr2;
    (ln, m, ai, d1, d2)
}

/// The log of the mixture integrand in `τ = ln(W/k)` (module docs, step 4) and its first two
/// derivatives, exactly: `f(τ) = −k(e^τ − 1 − τ) + ln I(w)`, `w = k e^τ`, `ln I` of [`blur`].
fn mixture_log_integrand(k: f64, q: &LightQuad, d: (f64, f64), tau: f64) -> (f64, f64, f64) {
    let (ln, _, _, d1, d2) = blur(q, d, k * tau.exp());
    let em = exp_minus_linear(tau);
    (-k * em + ln, -k * (em + tau) + d1, -k * tau.exp() + d1 + d2)
}

/// The mixture integral over `W ~ Gamma(k)` in `τ = ln(W/k)` (module docs, step 4): per node
/// `(ln weight, w)` such that `E_W[φ(W)] ≈ Σ e^{ln weight} φ(w)` by `nodes` points around the
/// peak found by at most `newton` steps; returns the count.
pub(super) fn gamma_nodes(
    k: f64,
    q: &LightQuad,
    d: (f64, f64),
    (nodes, newton): (usize, usize),
    out: &mut [(f64, f64); MAX_NODES],
) -> usize {
    let h = |t: f64| mixture_log_integrand(k, q, d, t);
    let q0 = 0.5 * Sym::diag(d.0, d.1).quad(q.xs);
    // The peak where the NDF dominates (Gamma(k + 1) at rate 1 + xsᵀB⁻¹xs, the weight's
    // posterior at the product's peak) or the light (Gamma(k)).
    let (t1, t2) = (((k + 1.0) / (k * (1.0 + q0))).ln(), 0.0);
    let mut t = if h(t1).0 > h(t2).0 { t1 } else { t2 };
    let mut curv = k.max(1e-3);
    for _ in 0..newton {
        let (_, g, h2) = h(t);
        let c = -h2;
        if !(g.is_finite() && c.is_finite()) {
            break;
        }
        if c > 1e-6 {
            curv = c;
            let step = (g / c).clamp(-2.0, 2.0);
            t += step;
            if step.abs() < 1e-4 {
                break;
            }
        } else {
            t += 0.5 * g.signum();
        }
    }
    let sd = 1.0 / curv.sqrt();
    let (z, om, n) = hermite(nodes);
    let gap = ln_gamma_gap(k);
    for j in 0..n {
        let tj = t + sd * z[j];
        // ln of Gamma(k)'s density in τ: k ln w − w − ln Γ(k) = −k(e^τ − 1 − τ) − gap.
        let lw = (sd * (2.0 * PI).sqrt() * om[j]).ln() + 0.5 * z[j] * z[j]
            - k * exp_minus_linear(tj)
            - gap;
        out[j] = (lw, k * tj.exp());
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`blur`] against a brute-force 2-D quadrature of the light's quadratic times the NDF's
    /// Gaussian, with a positive definite, a nearly singular and a singular light precision, and
    /// its derivatives in `ln w` against central differences of its log.
    #[test]
    fn blur_against_quadrature_and_differences() {
        let cases = [
            (
                Sym {
                    a: 3.0,
                    b: 0.5,
                    c: 1.0,
                },
                [0.8, -0.4],
                [0.2, 0.1],
            ),
            // Rank one up to 1e-9 (the peak at o·h ≈ 0) and exactly rank one.
            (
                Sym {
                    a: 4.544,
                    b: 3.498,
                    c: 3.498 * 3.498 / 4.544 + 1e-9,
                },
                [2.94, 2.26],
                [0.18, 0.14],
            ),
            (
                Sym {
                    a: 1.0,
                    b: 2.0,
                    c: 4.0,
                },
                [1.0, -0.5],
                [-0.3, 0.05],
            ),
            (
                Sym {
                    a: 0.0,
                    b: 0.0,
                    c: 0.0,
                },
                [0.3, 0.2],
                [0.1, -0.2],
            ),
        ];
        for (h, g, xs) in cases {
            let q = LightQuad { l: -0.7, g, h, xs };
            for (d, w) in [((16.0, 9.0), 1.0), ((2.0, 50.0), 0.3), ((8.0, 8.0), 4.0)] {
                let (ln, m, cov, d1, d2) = blur(&q, d, w);
                let (qa, qc) = (w * d.0, w * d.1);
                // Midpoint rule over ±9 standard deviations of the product lobe.
                let (sa, sc) = (cov.a.sqrt() * 9.0, cov.c.sqrt() * 9.0);
                let n = 600;
                let mut sum = 0.0;
                for i in 0..n {
                    for j in 0..n {
                        let x = m[0] + sa * (2.0 * (i as f64 + 0.5) / n as f64 - 1.0);
                        let y = m[1] + sc * (2.0 * (j as f64 + 0.5) / n as f64 - 1.0);
                        let dl = [x - xs[0], y - xs[1]];
                        let light = q.l + g[0] * dl[0] + g[1] * dl[1] - 0.5 * h.quad(dl);
                        let ndf = (qa * qc).sqrt() / (2.0 * PI)
                            * (-0.5 * (qa * x * x + qc * y * y)).exp();
                        sum += light.exp() * ndf;
                    }
                }
                let brute = sum * (2.0 * sa / n as f64) * (2.0 * sc / n as f64);
                assert!(
                    (ln - brute.ln()).abs() < 1e-6,
                    "{h:?} {w}: {ln} vs {}",
                    brute.ln()
                );
                let e = 1e-4;
                let at = |t: f64| blur(&q, d, w * t.exp()).0;
                let (fd1, fd2) = (
                    (at(e) - at(-e)) / (2.0 * e),
                    (at(e) - 2.0 * at(0.0) + at(-e)) / (e * e),
                );
                let fd2_of_d1 =
                    (blur(&q, d, w * e.exp()).3 - blur(&q, d, w * (-e).exp()).3) / (2.0 * e);
                assert!((d1 - fd1).abs() < 1e-6 * (1.0 + d1.abs()), "{d1} vs {fd1}");
                assert!(
                    (d1 + d2 - fd2).abs() < 1e-4 * (1.0 + fd2.abs()),
                    "{} vs {fd2}",
                    d1 + d2
                );
                assert!((d1 + d2 - fd2_of_d1).abs() < 1e-6 * (1.0 + fd2_of_d1.abs()));
            }
        }
    }

    /// The stable forms equal the direct ones where those do not cancel.
    #[test]
    fn stable_forms() {
        for t in [-1.0f64, -0.3, -0.2, -1e-3, 0.0, 1e-3, 0.2, 0.3, 1.0] {
            let direct: f64 = t.exp_m1() - t;
            assert!(
                (exp_minus_linear(t) - direct).abs() <= 1e-10 * direct.abs(),
                "{t}"
            );
        }
        // Against libm's lgamma (independent of the series), up to k = 1e3 where the direct
        // difference still keeps 1e-12.
        for k in [0.6, 1.0, 2.5, 7.9, 8.0, 8.1, 50.0, 333.3, 1e3] {
            let direct = libm::lgamma(k) - k * k.ln() + k;
            assert!((ln_gamma_gap(k) - direct).abs() < 1e-9, "{k}");
        }
    }
}

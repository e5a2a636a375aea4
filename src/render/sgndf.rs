//! N isotropic SGs for an NDF: the paper's own Fig. 1 experiment (one ASG against 1, 3, …, 15
//! SGs for a highly anisotropic BRDF; docs/math.md §6.1 and 7).
//!
//! [`fit_sg_ndf`] fits a model's true `D(h)` ([`NdfModel::eval`], e.g. Ashikhmin–Shirley
//! `(88.9, 900)`) in half-vector space by `N` lobes
//!
//! ```text
//! G_k(h) = c_k · max(h·p_k, 0) · exp(−ν_k (1 − (h·p_k)²))
//! ```
//!
//! — the supplemental's SG as an ASG with `λ = μ = ν` (docs/math.md §1.2), the form the shading
//! code warps and convolves — each with its own axis `p_k` anywhere on the upper hemisphere,
//! `ν_k > 0` and `c_k ≥ 0`. The lobes go into [`super::shade::Prepared::with_lobes`] (off-axis
//! lobes), so the same renderer ([`super::render_cpu`]) draws "N SGs" and "1 ASG" materials.
//!
//! **Objective.** The relative L2 error over the hemisphere of half vectors,
//! `√(∫ (Σ_k G_k − D)² dω_h / ∫ D² dω_h)`, on a fixed quadrature ([`NdfQuadrature`]): composite
//! Gauss–Legendre in sinh-mapped tangent-plane coordinates `h = normalize(n + a t + b b)`,
//! `a = σ_t sinh(s)`, `b = σ_b sinh(r)` (σ the widths of the model's own lobe, so the nodes
//! crowd around `n` and still reach 88.6° from it), `dω_h = da db / (1 + a² + b²)^{3/2}` — the
//! half-vector grid of the ground-truth renderer ([`super::shade::shade_reference`]).
//!
//! **Algorithm** (deterministic). Starts: the lobes evenly spaced along the NDF's broad tangent
//! direction over `±S` of its width (`S` ∈ {1, 1.5, 2}; one lobe at `n` for `N = 1`), all with the
//! same `ν` (the narrow direction's bandwidth, or the geometric mean of both), amplitudes by
//! non-negative least squares. Then Levenberg–Marquardt on (a tangent-plane step of each axis,
//! `log ν_k`, `log c_k`), amplitudes positive by construction; a final NNLS re-solve of the
//! amplitudes is kept when it lowers the error. The best start wins.
//!
//! Measured for Ashikhmin–Shirley `(88.9, 900)` (`tests/sgndf.rs`, also printed by
//! `asg bench --fig1`): relative L2 against the true `D` of 0.520, 0.190, 6.27e-2, 1.93e-2,
//! 5.70e-3, 1.69e-3, 5.90e-4, 3.64e-4 for N = 1, 3, …, 15 SGs (within 1.5 % on an independent
//! 384² quadrature), against 5.02e-3 for the model's single ASG: one ASG holds the NDF about as
//! well as 9 SGs. About 1.8 s for all eight fits on 2 cores.

use super::sgfit::{add_outer_upper, mirror_upper, nnls_descent, tilted_axis, Lm, Problem};
use crate::error::{Error, Result};
use crate::math::ndf::NdfModel;
use crate::math::{Asg, Frame, Vec3};

use super::scene::{Ndf, Scene};
use super::shade::{local_frame, model_lobes, slope_quadrature, Grid};

/// The lobe counts of the paper's Fig. 1: 1, 3, …, 15 SGs.
pub const FIG1_COUNTS: [usize; 8] = [1, 3, 5, 7, 9, 11, 13, 15];

/// The paper's Fig. 1 numbers (docs/math.md §7): `(lobes, L2 error, frames per second)` for
/// 1, 3, …, 15 SGs, then one ASG as `(0, 0.10 %, 125)`.
pub const PAPER_FIG1: [(usize, f64, f64); 9] = [
    (1, 0.092, 180.0),
    (3, 0.060, 76.0),
    (5, 0.034, 55.0),
    (7, 0.020, 36.0),
    (9, 0.011, 27.0),
    (11, 0.0054, 22.0),
    (13, 0.0026, 19.0),
    (15, 0.0011, 17.0),
    (0, 0.0010, 125.0),
];

/// A fixed quadrature of the hemisphere of half vectors around `n` (module docs), in local
/// shading coordinates `[t, b, n] = identity`, with the true `D` at its nodes.
#[derive(Clone, Debug)]
pub struct NdfQuadrature {
    /// Unit half vectors `h` (local coordinates, `h·n > 0`).
    pub dirs: Vec<Vec3<f64>>,
    /// Solid-angle weights `dω_h`.
    pub weights: Vec<f64>,
    /// The true `D(h)` at each node.
    pub truth: Vec<f64>,
    /// `∫ D² dω_h` by the quadrature.
    pub truth_norm2: f64,
}

/// The model's own first lobe `(λ along t, μ along b)`.
fn model_bandwidths(model: &NdfModel<f64>) -> Result<(f64, f64)> {
    let lobes = model_lobes(model)?;
    let &(l, m, _) = lobes
        .first()
        .ok_or_else(|| Error::invalid("NDF model", "it has no lobes"))?;
    Ok((l, m))
}

impl NdfQuadrature {
    /// The quadrature for `model` with `grid` panels × nodes per tangent axis. Errors for an
    /// invalid model, an empty grid, or a `D` that is zero on every node.
    pub fn new(model: &NdfModel<f64>, grid: Grid) -> Result<Self> {
        model.validate()?;
        if grid.panels == 0 || grid.nodes == 0 {
            return Err(Error::invalid(
                "quadrature grid",
                format!("{grid:?} (needs at least one panel and one node)"),
            ));
        }
        let (l, m) = model_bandwidths(model)?;
        let id = local_frame();
        let n = (grid.panels * grid.nodes).pow(2);
        let mut q = Self {
            dirs: Vec::with_capacity(n),
            weights: Vec::with_capacity(n),
            truth: Vec::with_capacity(n),
            truth_norm2: 0.0,
        };
        slope_quadrature(l, m, grid, |node| {
            q.dirs
                .push(Vec3::new(node.a, node.b, 1.0) * (1.0 / node.sqrt_q));
            q.weights.push(node.w);
        });
        for (&h, &w) in q.dirs.iter().zip(&q.weights) {
            let d = model.eval(&id, h)?;
            q.truth.push(d);
            q.truth_norm2 += w * d * d;
        }
        if !(q.truth_norm2 > 0.0 && q.truth_norm2.is_finite()) {
            return Err(Error::invalid(
                "NDF model",
                format!("∫ D² = {} on the quadrature", q.truth_norm2),
            ));
        }
        Ok(q)
    }

    /// The relative L2 error `√(∫ (Σ lobes − D)² / ∫ D²)` of a lobe sum (ASGs in local
    /// coordinates, any frames) against the true `D`.
    pub fn rel_l2(&self, lobes: &[Asg<f64>]) -> f64 {
        let mut e = 0.0;
        for ((h, w), d) in self.dirs.iter().zip(&self.weights).zip(&self.truth) {
            let f: f64 = lobes.iter().map(|g| g.eval(*h)).sum();
            e += w * (f - d) * (f - d);
        }
        (e / self.truth_norm2).sqrt()
    }
}

/// Options of [`fit_sg_ndf`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SgNdfOptions {
    /// Quadrature of the fit (default 24 panels × 8 nodes per axis: 36864 half vectors; the
    /// starts run on half the panels, [`coarse_grid`]).
    pub grid: Grid,
    /// Levenberg–Marquardt iterations of the final refinement, at most (default 200).
    pub iterations: usize,
}

impl Default for SgNdfOptions {
    fn default() -> Self {
        Self {
            grid: Grid {
                panels: 24,
                nodes: 8,
            },
            iterations: 200,
        }
    }
}

/// The result of [`fit_sg_ndf`].
#[derive(Clone, Debug)]
pub struct SgNdfFit {
    /// The lobes in local shading coordinates `[t, b, n] = identity`: ASGs with `λ = μ = ν`
    /// around `Frame::from_unit_axis(p_k)` (any tangent serves an isotropic lobe).
    pub lobes: Vec<Asg<f64>>,
    /// Relative L2 error against the true `D` on the fit's quadrature.
    pub rel_l2: f64,
    /// Levenberg–Marquardt iterations of the final refinement.
    pub iterations: usize,
}

/// One isotropic lobe during the fit: unit axis, `ν`, `c`.
#[derive(Clone, Copy, Debug)]
struct Lobe {
    p: Vec3<f64>,
    nu: f64,
    c: f64,
}

/// Exponents `ν (1 − (h·p)²)` beyond this count as zero (`e^{−40}` ≈ 4e-18 of the peak).
const CUTOFF: f64 = 40.0;
const NU_MIN: f64 = 1e-2;
const NU_MAX: f64 = 1e7;
/// Parameters per lobe: two tangent-plane axis steps, `log ν`, `log c`.
const PER: usize = 4;

impl Lobe {
    /// `(G(h), exp(−t), h·p, t)` or `None` where the lobe is zero (or below the cutoff).
    #[inline]
    fn eval(&self, h: Vec3<f64>) -> Option<(f64, f64, f64, f64)> {
        let s = h.dot(self.p);
        if s <= 0.0 {
            return None;
        }
        let t = self.nu * h.cross(self.p).length_squared();
        if t >= CUTOFF {
            return None;
        }
        let e = (-t).exp();
        Some((self.c * s * e, e, s, t))
    }

    fn asg(&self) -> Asg<f64> {
        Asg::from_parts(Frame::from_unit_axis(self.p), self.nu, self.nu, self.c.ln())
    }
}

fn objective(q: &NdfQuadrature, lobes: &[Lobe]) -> f64 {
    let mut e = 0.0;
    for ((h, w), d) in q.dirs.iter().zip(&q.weights).zip(&q.truth) {
        let f: f64 = lobes.iter().filter_map(|l| l.eval(*h)).map(|v| v.0).sum();
        e += w * (f - d) * (f - d);
    }
    e
}

/// Non-negative least-squares amplitudes for fixed axes and bandwidths (projected coordinate
/// descent on the Gram matrix), floored at `1e-9` of the largest so every lobe stays alive.
fn nnls(q: &NdfQuadrature, lobes: &mut [Lobe]) {
    let n = lobes.len();
    let unit: Vec<Lobe> = lobes.iter().map(|l| Lobe { c: 1.0, ..*l }).collect();
    let mut gram = vec![0.0; n * n];
    let mut rhs = vec![0.0; n];
    let mut g = vec![0.0; n];
    for ((h, w), d) in q.dirs.iter().zip(&q.weights).zip(&q.truth) {
        for (gl, l) in g.iter_mut().zip(&unit) {
            *gl = l.eval(*h).map_or(0.0, |v| v.0);
        }
        add_outer_upper(&mut gram, &g, *w);
        for a in 0..n {
            if g[a] != 0.0 {
                rhs[a] += w * g[a] * d;
            }
        }
    }
    mirror_upper(&mut gram, n);
    let mut c: Vec<f64> = lobes.iter().map(|l| l.c).collect();
    nnls_descent(&gram, &rhs, &mut c, f64::INFINITY, 2000, 1e-13, 1e-300);
    let cmax = c.iter().copied().fold(0.0f64, f64::max).max(1e-300);
    for (l, ck) in lobes.iter_mut().zip(c) {
        l.c = ck.max(1e-9 * cmax);
    }
}

/// The NDF fit as a least-squares problem for the crate's one Levenberg–Marquardt loop
/// ([`Lm`]): the lobe sum against the true `D` on the quadrature `q`, each lobe on (a
/// tangent-plane step of its axis, `log ν`, `log c`).
struct NdfProblem<'a> {
    q: &'a NdfQuadrature,
}

impl Problem for NdfProblem<'_> {
    type Block = Lobe;
    const PER: usize = PER;

    fn objective(&self, lobes: &[Lobe]) -> f64 {
        objective(self.q, lobes)
    }

    fn normal_equations(&self, lobes: &[Lobe], a: &mut [f64], grad: &mut [f64]) {
        let p = grad.len();
        let frames: Vec<Frame<f64>> = lobes.iter().map(|l| Frame::from_unit_axis(l.p)).collect();
        let mut act: Vec<(usize, [f64; PER])> = Vec::with_capacity(lobes.len());
        let q = self.q;
        for ((h, w), d) in q.dirs.iter().zip(&q.weights).zip(&q.truth) {
            act.clear();
            let mut model = 0.0;
            for (k, l) in lobes.iter().enumerate() {
                let Some((g, e, s, t)) = l.eval(*h) else {
                    continue;
                };
                model += g;
                // ∂G/∂s = c e (1 + 2ν s²); ∂s/∂(axis step along x, y) = h·x, h·y.
                let dgds = l.c * e * (1.0 + 2.0 * l.nu * s * s);
                act.push((
                    k,
                    [
                        dgds * h.dot(frames[k].x()),
                        dgds * h.dot(frames[k].y()),
                        -g * t,
                        g,
                    ],
                ));
            }
            if act.is_empty() {
                continue;
            }
            let r = model - d;
            for (u, &(ku, ju)) in act.iter().enumerate() {
                for (iu, &vu) in ju.iter().enumerate() {
                    let row = ku * PER + iu;
                    let wu = w * vu;
                    grad[row] += wu * r;
                    for &(kv, jv) in &act[u..] {
                        for (iv, &vv) in jv.iter().enumerate() {
                            let col = kv * PER + iv;
                            if col >= row {
                                a[row * p + col] += wu * vv;
                            }
                        }
                    }
                }
            }
        }
    }

    /// The axis step along the lobe's frame's `x` and `y`, clamped to 0.2 and kept above the
    /// horizon, then `ln ν` and `ln c` steps clamped to ±2 and ±3; ν stays in
    /// `[NU_MIN, NU_MAX]`.
    fn moved(&self, lobes: &[Lobe], delta: &[f64]) -> Vec<Lobe> {
        lobes
            .iter()
            .zip(delta.chunks_exact(PER))
            .map(|(l, d)| {
                let mut axis = tilted_axis(l.p, [d[0], d[1]], 0.2);
                if axis.z <= 1e-3 {
                    axis = l.p;
                }
                Lobe {
                    p: axis,
                    nu: (l.nu * d[2].clamp(-2.0, 2.0).exp()).clamp(NU_MIN, NU_MAX),
                    c: l.c * d[3].clamp(-3.0, 3.0).exp(),
                }
            })
            .collect()
    }
}

/// Levenberg–Marquardt ([`Lm`], 12 dampings per iteration) from `lobes` until a step lowers
/// the objective by less than `tol` (relative) or after `iterations`; returns the iterations
/// taken.
fn levenberg_marquardt(
    q: &NdfQuadrature,
    lobes: &mut [Lobe],
    iterations: usize,
    tol: f64,
) -> usize {
    let problem = NdfProblem { q };
    let mut lm = Lm::new(&problem, lobes);
    lm.tries = 12;
    lm.run(&problem, lobes, iterations, tol, &mut |_| {})
}

/// Fits the model's true `D` by `n` isotropic SG lobes (module docs) on `opts.grid`.
///
/// Errors: `n = 0`, an invalid model or grid.
pub fn fit_sg_ndf(model: &NdfModel<f64>, n: usize, opts: &SgNdfOptions) -> Result<SgNdfFit> {
    if n == 0 {
        return Err(Error::invalid(
            "lobe count",
            "0 (a fit needs at least 1 lobe)",
        ));
    }
    let fine = NdfQuadrature::new(model, opts.grid)?;
    let coarse = NdfQuadrature::new(model, coarse_grid(opts.grid))?;
    fit_on(&coarse, &fine, model, n, opts.iterations)
}

/// The grid of the multi-start stage: half the panels of the fit's grid (at least 4).
pub fn coarse_grid(grid: Grid) -> Grid {
    Grid {
        panels: (grid.panels / 2).max(4).min(grid.panels),
        nodes: grid.nodes,
    }
}

/// Iterations of each start on the coarse grid.
pub const START_ITERATIONS: usize = 60;

/// [`fit_sg_ndf`] on quadratures already built for `model`: every start on `coarse` (at most
/// [`START_ITERATIONS`] loosely converged steps), then the best one refined on `fine` (at most
/// `iterations` steps); the error is measured on `fine`.
pub fn fit_on(
    coarse: &NdfQuadrature,
    fine: &NdfQuadrature,
    model: &NdfModel<f64>,
    n: usize,
    iterations: usize,
) -> Result<SgNdfFit> {
    if n == 0 {
        return Err(Error::invalid(
            "lobe count",
            "0 (a fit needs at least 1 lobe)",
        ));
    }
    let (l, m) = model_bandwidths(model)?;
    // The broad tangent direction: the smaller bandwidth.
    let (broad_dir, broad, narrow) = if l <= m {
        (Vec3::new(1.0, 0.0, 0.0), l, m)
    } else {
        (Vec3::new(0.0, 1.0, 0.0), m, l)
    };
    let width = 1.0 / broad.max(1e-12).sqrt();
    let nus = [narrow, (narrow * broad).sqrt()];
    let spreads: &[f64] = if n == 1 { &[0.0] } else { &[1.0, 1.5, 2.0] };
    let mut best: Option<(f64, Vec<Lobe>)> = None;
    for &spread in spreads {
        for &nu in &nus {
            let mut lobes: Vec<Lobe> = (0..n)
                .map(|k| {
                    let x = if n == 1 {
                        0.0
                    } else {
                        2.0 * k as f64 / (n - 1) as f64 - 1.0
                    };
                    let a = spread * width * x;
                    Lobe {
                        p: (Vec3::new(0.0, 0.0, 1.0) + broad_dir * a).normalize(),
                        nu: nu.clamp(NU_MIN, NU_MAX),
                        c: 1.0,
                    }
                })
                .collect();
            nnls(coarse, &mut lobes);
            levenberg_marquardt(coarse, &mut lobes, START_ITERATIONS, 1e-6);
            let e = objective(coarse, &lobes);
            if best.as_ref().is_none_or(|b| e < b.0) {
                best = Some((e, lobes));
            }
        }
    }
    let (_, mut lobes) = best.expect("at least one start");
    let its = levenberg_marquardt(fine, &mut lobes, iterations, 1e-9);
    let mut polished = lobes.clone();
    nnls(fine, &mut polished);
    let (e, e2) = (objective(fine, &lobes), objective(fine, &polished));
    let (e, lobes) = if e2 < e { (e2, polished) } else { (e, lobes) };
    Ok(SgNdfFit {
        lobes: lobes.iter().map(Lobe::asg).collect(),
        rel_l2: (e / fine.truth_norm2).sqrt(),
        iterations: its,
    })
}

/// The scene of the Fig. 1 experiment: the built-in scene reduced to its most anisotropic
/// material that N SGs can still hold — one unit sphere at the origin with Ashikhmin–Shirley
/// `(88.9, 900)` (widths 0.15 × 0.047 rad; the other two built-in materials, `(20000, 800)` and
/// `(20000, 200)`, are 0.01 rad across and would need SGs of `ν ≈ 10⁴` strung along 0.2–0.4 rad)
/// — seen by the built-in camera on a square `size × size` image, so the sphere fills 80 % of
/// the frame's height. No direct lights; the built-in sky.
pub fn fig1_scene(size: u32) -> Scene {
    let mut scene = Scene::default_scene(size, size);
    scene.materials.truncate(1);
    scene.objects.truncate(1);
    if let Some(s) = scene.objects[0].sphere.as_mut() {
        s.center = [0.0, 0.0, 0.0];
    }
    debug_assert!(matches!(
        scene.materials[0].ndf,
        Ndf::AshikhminShirley { nu, nv } if nu == 88.9 && nv == 900.0
    ));
    scene
}

//! The shading accuracy grid of single SG lights: every [`ShadingMethod`]
//! against `reference`, case by case, and its summary tables. Shared by `asg bench
//! --shading-grid`, the full table (`cargo test --release --test shade_point -- --ignored
//! --nocapture full_grid`) and the CI sample in `tests/shade_point.rs`.
//!
//! The grid, per model:
//! - roughness `α_x ∈ {0.05, 0.2, 0.5}`, `α_y/α_x ∈ {1, 4}` with `α_y ≤ 0.9`: GGX and Beckmann take
//!   `(α_x, α_y)`, Ashikhmin–Shirley the exponents `n = 2/α²` (its lobe then has Beckmann's
//!   bandwidths, docs/math.md §6.1);
//! - view `θ_o ∈ {0, 45, 70, 85}°`, the tangent at `τ ∈ {0, 45}°` to the plane of incidence
//!   (`o = (sin θ_o cos τ, sin θ_o sin τ, cos θ_o)` in `[t, b, n]`);
//! - SG sharpness `s ∈ {10, 1e2, 1e3, 1e4}` in `exp(s(v·p − 1))` (contract `nu = s/2`), axis at the
//!   mirror direction and `k ∈ {1, 2}` lobe widths off it, sideways (perpendicular to the plane of
//!   incidence), the lobe width `w = min(√(1/s + (α_⊥ cos θ_o)²), 0.5)` with `α_⊥` the roughness
//!   across the plane of incidence (the cap keeps every light axis above the horizon);
//! - `F0 ∈ {1, 0.04}` (Schlick), diffuse albedo `0` or `0.2`, specular 1, Smith shadowing on for
//!   GGX and Beckmann.
//!
//! The relative error of a case is `value/reference − 1` of the outgoing radiance.

use crate::error::Result;
use crate::math::Vec3;

use super::integrand::{LightTerms, Point};
use super::material::{local_frame, Prepared};
use super::method::{light_terms, ShadingMethod};
use super::point::shade_point;
use super::scene::{Material, Ndf};
use super::sgfit::RgbSg;

/// The models of the grid, by name.
pub const MODELS: [&str; 3] = ["ggx", "beckmann", "ashikhmin-shirley"];
/// The view angles (degrees).
pub const THETA_O: [f64; 4] = [0.0, 45.0, 70.0, 85.0];
/// The SG sharpness values `s` (contract `nu = s/2`).
pub const SHARPNESS: [f64; 4] = [10.0, 1e2, 1e3, 1e4];
/// The largest lobe width (radians) of the offsets, so that every light axis stays above the
/// horizon (a sideways turn by `d ≤ 1` keeps `p·n = cos d cos θ_o > 0`).
pub const MAX_WIDTH: f64 = 0.5;
/// The diffuse albedo of the "diffuse on" cases.
pub const DIFFUSE: f64 = 0.2;

/// One geometric case of the grid (F0 and diffuse vary inside a [`Record`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Case {
    /// Index into [`MODELS`].
    pub model: usize,
    /// Roughness along the tangent and the bitangent (before the Ashikhmin–Shirley mapping).
    pub alpha: (f64, f64),
    /// View angle from the normal (degrees).
    pub theta_o: f64,
    /// Angle of the tangent to the plane of incidence (degrees).
    pub tangent: f64,
    /// SG sharpness `s` (contract `nu = s/2`).
    pub sharpness: f64,
    /// Lobe widths off the mirror direction (0, 1, 2).
    pub offset: u32,
}

impl Case {
    /// The scene NDF of the case.
    pub fn ndf(&self) -> Ndf {
        let (ax, ay) = self.alpha;
        match self.model {
            0 => Ndf::Ggx { ax, ay },
            1 => Ndf::Beckmann { ax, ay },
            _ => Ndf::AshikhminShirley {
                nu: 2.0 / (ax * ax),
                nv: 2.0 / (ay * ay),
            },
        }
    }

    /// The material with Fresnel `f0` (`None`: F0 = 1 as no Fresnel) and diffuse albedo `kd`.
    pub fn material(&self, f0: f64, kd: f64) -> Material {
        Material {
            diffuse: [kd; 3],
            specular: [1.0; 3],
            ndf: self.ndf(),
            fresnel: Some([f0; 3]),
            shadowing: true,
        }
    }

    /// The view `o` and the light axis `p`, local.
    pub fn geometry(&self) -> (Vec3<f64>, Vec3<f64>) {
        let (th, tau) = (self.theta_o.to_radians(), self.tangent.to_radians());
        let o = Vec3::new(th.sin() * tau.cos(), th.sin() * tau.sin(), th.cos());
        let mirror = Vec3::new(-o.x, -o.y, o.z);
        let side = Vec3::new(-tau.sin(), tau.cos(), 0.0);
        let (ax, ay) = self.alpha;
        let a_perp = ((ax * tau.sin()).powi(2) + (ay * tau.cos()).powi(2)).sqrt();
        let w = (1.0 / self.sharpness + (a_perp * th.cos()).powi(2))
            .sqrt()
            .min(MAX_WIDTH);
        let d = w * self.offset as f64;
        (o, (mirror * d.cos() + side * d.sin()).normalize())
    }
}

/// Every case of the grid, model by model.
pub fn cases() -> Vec<Case> {
    let mut out = Vec::new();
    for model in 0..MODELS.len() {
        for ax in [0.05, 0.2, 0.5] {
            for ratio in [1.0, 4.0] {
                let ay = ax * ratio;
                if ay > 0.9 {
                    continue;
                }
                for theta_o in THETA_O {
                    for tangent in [0.0, 45.0] {
                        for sharpness in SHARPNESS {
                            for offset in 0..3 {
                                out.push(Case {
                                    model,
                                    alpha: (ax, ay),
                                    theta_o,
                                    tangent,
                                    sharpness,
                                    offset,
                                });
                            }
                        }
                    }
                }
            }
        }
    }
    out
}

/// The four variants of a case: `(F0, diffuse albedo)`.
pub const VARIANTS: [(f64, f64); 4] = [(1.0, 0.0), (0.04, 0.0), (1.0, DIFFUSE), (0.04, DIFFUSE)];

/// One grid case's outgoing radiance by `reference` and by each method, per variant.
#[derive(Clone, Debug, PartialEq)]
pub struct Record {
    /// The case.
    pub case: Case,
    /// The reference radiance of each of [`VARIANTS`].
    pub reference: [f64; 4],
    /// Per method, its radiance of each variant (`None` where the method refuses the model).
    pub values: Vec<(ShadingMethod, Option<[f64; 4]>)>,
}

impl Record {
    /// Relative errors `value/reference − 1` of `method` in the four variants (`None` if refused).
    pub fn errors(&self, method: ShadingMethod) -> Option<[f64; 4]> {
        let (_, v) = self.values.iter().find(|(m, _)| *m == method)?;
        let v = (*v)?;
        Some(std::array::from_fn(|k| v[k] / self.reference[k] - 1.0))
    }
}

/// The radiance of the four variants from one light's terms.
fn combine(t: &LightTerms) -> [f64; 4] {
    VARIANTS.map(|(f0, kd)| f0 * t.a + (1.0 - f0) * t.b + kd / std::f64::consts::PI * t.diffuse)
}

/// [`LightTerms`] of a case by a per-light method (all variants at once).
pub fn terms(case: &Case, method: ShadingMethod) -> Result<LightTerms> {
    let mat = Prepared::new(&case.material(0.04, DIFFUSE))?;
    let (o, p) = case.geometry();
    light_terms(method, &Point { mat: &mat, o }, p, 0.5 * case.sharpness)
}

/// Runs `methods` (and `reference`) on one case. `perturb` scales one method's value (a test hook
/// that shows the numbers come from the reference: `None` in normal use).
pub fn run_case(
    case: &Case,
    methods: &[ShadingMethod],
    perturb: Option<(ShadingMethod, f64)>,
) -> Result<Record> {
    let reference = combine(&terms(case, ShadingMethod::Reference)?);
    let mut values = Vec::new();
    for &m in methods {
        let v = if m.per_light() {
            terms(case, m).ok().map(|t| combine(&t))
        } else {
            // A whole-point method: each variant shaded by itself.
            let (o, p) = case.geometry();
            let light = RgbSg::new(p, 0.5 * case.sharpness, [1.0; 3])?;
            let mut v = [0.0; 4];
            for (k, (f0, kd)) in VARIANTS.into_iter().enumerate() {
                let mat = Prepared::new(&case.material(f0, kd))?;
                v[k] = shade_point(m, &local_frame(), o, &mat, &[light], &[])?[0];
            }
            Some(v)
        };
        let v = match (perturb, v) {
            (Some((pm, f)), Some(v)) if pm == m => Some(v.map(|x| x * f)),
            _ => v,
        };
        values.push((m, v));
    }
    Ok(Record {
        case: *case,
        reference,
        values,
    })
}

/// Median, 90th percentile and maximum of `|error|`, and the count.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stats {
    /// Median of `|error|`.
    pub median: f64,
    /// 90th percentile of `|error|`.
    pub p90: f64,
    /// Maximum of `|error|`.
    pub max: f64,
    /// Median of the signed error (bias).
    pub bias: f64,
    /// Number of errors.
    pub count: usize,
}

impl Stats {
    /// The statistics of a list of signed errors.
    pub fn of(errors: &[f64]) -> Self {
        if errors.is_empty() {
            return Self::default();
        }
        let mut abs: Vec<f64> = errors.iter().map(|e| e.abs()).collect();
        abs.sort_by(f64::total_cmp);
        let mut signed = errors.to_vec();
        signed.sort_by(f64::total_cmp);
        let at = |v: &[f64], q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        Self {
            median: at(&abs, 0.5),
            p90: at(&abs, 0.9),
            max: abs[abs.len() - 1],
            bias: at(&signed, 0.5),
            count: abs.len(),
        }
    }
}

/// The errors of `method` over the records and variants that `keep(case, variant)` selects.
pub fn errors_where(
    records: &[Record],
    method: ShadingMethod,
    keep: impl Fn(&Case, usize) -> bool,
) -> Vec<f64> {
    let mut out = Vec::new();
    for r in records {
        if let Some(e) = r.errors(method) {
            out.extend((0..4).filter(|&k| keep(&r.case, k)).map(|k| e[k]));
        }
    }
    out
}

/// A named selection of `(case, variant)` pairs: one row of the summary tables.
pub type Split = (String, Box<dyn Fn(&Case, usize) -> bool + Sync>);

/// The rows of the summary tables: overall, then split by model, θo, s, and `(F0, k_d)`.
pub fn splits() -> Vec<Split> {
    let mut splits: Vec<Split> = vec![("all".into(), Box::new(|_, _| true))];
    for (m, name) in MODELS.iter().enumerate() {
        splits.push((name.to_string(), Box::new(move |c, _| c.model == m)));
    }
    for t in THETA_O {
        splits.push((format!("theta_o {t}"), Box::new(move |c, _| c.theta_o == t)));
    }
    for s in SHARPNESS {
        splits.push((format!("s {s:e}"), Box::new(move |c, _| c.sharpness == s)));
    }
    for (k, (f0, kd)) in VARIANTS.into_iter().enumerate() {
        splits.push((format!("F0 {f0} kd {kd}"), Box::new(move |_, v| v == k)));
    }
    splits
}

/// The summary table: per method, every row of [`splits`]; median / p90 / max of `|error|` in
/// percent and the median signed error.
pub fn table(records: &[Record], methods: &[ShadingMethod]) -> String {
    let mut out = format!("{:<22}", "split");
    for m in methods {
        out += &format!(" | {:^30}", m.name());
    }
    out += "\n";
    for (name, keep) in &splits() {
        out += &format!("{name:<22}");
        for &m in methods {
            let s = Stats::of(&errors_where(records, m, keep));
            if s.count == 0 {
                out += &format!(" | {:^30}", "refused");
            } else {
                out += &format!(
                    " | {:>6.2} {:>6.2} {:>7.2} {:>+7.2}",
                    100.0 * s.median,
                    100.0 * s.p90,
                    100.0 * s.max,
                    100.0 * s.bias
                );
            }
        }
        out += "\n";
    }
    out
}

/// The records as CSV: the case, then per variant the reference and each method's value.
pub fn csv(records: &[Record]) -> String {
    let mut out = String::from("model,ax,ay,theta_o,tangent,s,offset,f0,kd,reference");
    if let Some(r) = records.first() {
        for (m, _) in &r.values {
            out += &format!(",{}", m.name());
        }
    }
    out += "\n";
    for r in records {
        let c = &r.case;
        for (k, (f0, kd)) in VARIANTS.into_iter().enumerate() {
            out += &format!(
                "{},{},{},{},{},{},{},{},{},{:e}",
                MODELS[c.model],
                c.alpha.0,
                c.alpha.1,
                c.theta_o,
                c.tangent,
                c.sharpness,
                c.offset,
                f0,
                kd,
                r.reference[k]
            );
            for (_, v) in &r.values {
                match v {
                    Some(v) => out += &format!(",{:e}", v[k]),
                    None => out += ",",
                }
            }
            out += "\n";
        }
    }
    out
}

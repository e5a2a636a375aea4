//! A material ready for shading ([`Prepared`]): the scene material, its NDF model and the ASG
//! lobes that stand for its NDF in the local shading frame `[t, b, n]` (docs/math.md §6.1).

use crate::error::{Error, Result};
use crate::math::brdf::fresnel_schlick;
use crate::math::integral::integral_exact;
use crate::math::lobe::max_bandwidth;
use crate::math::ndf::NdfModel;
use crate::math::{Asg, Frame, Vec3};

use super::envmap::Rgb;
use super::scene::{Material, Ndf};

/// A material ready for shading: its NDF model and the ASG lobes that stand for its NDF, in the
/// local shading frame `[t, b, n] = identity` (bandwidths and log amplitudes).
///
/// Two kinds of lobe lists:
/// - **on-axis** (`frames: None`, what [`Prepared::new`] makes and the GPU kernel holds): every
///   lobe has the shading frame `[t, b, n]` itself as its frame (axis `n`, `λ` along `t`);
/// - **off-axis** (`frames: Some`, [`Prepared::with_lobes`], e.g. the isotropic SG fits of
///   [`super::sgndf`]): lobe `j` has its own frame `frames[j]`, given in `[t, b, n]`
///   coordinates, which the hit's shading frame turns into a world frame ([`Prepared::lobes_at`]).
///   The CPU shading ([`shade_asg`](super::shade::shade_asg)) takes each lobe's own axis `z_h` for the frozen factors; the
///   GPU kernel does not hold such lobes (`render_gpu` rejects them).
#[derive(Clone, Debug, PartialEq)]
pub struct Prepared {
    /// The scene material.
    pub material: Material,
    /// The NDF model.
    pub model: NdfModel<f64>,
    /// `(λ, μ, log c)` of each NDF lobe (`λ` along its frame's `x`).
    pub lobes: Vec<(f64, f64, f64)>,
    /// Each lobe's own frame in `[t, b, n]` coordinates (as many as `lobes`); `None` when every
    /// lobe is on-axis (the shading frame itself).
    pub frames: Option<Vec<Frame<f64>>>,
}

/// A prepared material's NDF lobes hold at most this factor of the energy of the NDF they stand
/// for: `Σ_j c_j I(λ_j, μ_j) ≤ ENERGY_FACTOR`, with `I` the lobe's integral over the sphere
/// ([`integral_exact`]), where the model's `D` has `∫ D dω = 1` (Ashikhmin–Shirley) or
/// `∫ D (n·h) dω = 1` (Beckmann, GGX). Over the domain the scene accepts the models' own lobes
/// hold at most 1.09 (Ashikhmin–Shirley), 1.00 (Beckmann), 1.22 (GGX) of it (`tests/invariants.rs`);
/// more is an amplitude gone wrong. Not checked
/// from below: a rough Beckmann material's one lobe holds far less (its true `D` sits at grazing
/// half vectors), the model's limit, not a failure.
pub const ENERGY_FACTOR: f64 = 2.0;

/// The math model of a scene NDF.
pub fn ndf_model(ndf: &Ndf) -> NdfModel<f64> {
    match *ndf {
        Ndf::AshikhminShirley { nu, nv } => NdfModel::AshikhminShirley { nu, nv },
        Ndf::Beckmann { ax, ay } => NdfModel::Beckmann { ax, ay },
        Ndf::Ggx { ax, ay } => NdfModel::Ggx { ax, ay },
    }
}

/// The identity frame `[t, b, n]` of local shading coordinates.
pub fn local_frame() -> Frame<f64> {
    Frame::from_orthonormal(
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(0.0, 0.0, 1.0),
    )
}

/// The model's own (on-axis) ASG lobes as `(λ along t, μ along b, log c)` (docs/math.md §6.1).
pub fn model_lobes(model: &NdfModel<f64>) -> Result<Vec<(f64, f64, f64)>> {
    let id = Frame::new(
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(0.0, 0.0, 1.0),
    )?;
    Ok(model
        .lobes(&id)?
        .iter()
        .map(|g| {
            // The lobes share the frame's axes; keep λ along t even if a fit sorted them.
            let along_t = g.frame().x().x.abs() > 0.5;
            let (l, m) = if along_t {
                (g.lambda(), g.mu())
            } else {
                (g.mu(), g.lambda())
            };
            (l, m, g.log_c())
        })
        .collect())
}

impl Prepared {
    /// Fits the material's NDF by ASG lobes (docs/math.md §6.1).
    ///
    /// Errors: an invalid model, and [`Error::Invariant`] where the lobes break their limits
    /// ([`Prepared::check`]).
    pub fn new(material: &Material) -> Result<Self> {
        let model = ndf_model(&material.ndf);
        let lobes = model_lobes(&model)?;
        let prepared = Self {
            material: material.clone(),
            model,
            lobes,
            frames: None,
        };
        prepared.check()?;
        Ok(prepared)
    }

    /// The limits of a prepared material's lobes (checked by [`Prepared::new`] and
    /// [`Prepared::with_lobes`]; call it on one built by hand): at least one lobe, every
    /// bandwidth finite, `≥ 0` and at most `max_bandwidth::<f32>()` (4.6e18: the GPU kernels and
    /// the G-buffer pass hold the lobes in `f32`), every `log c` finite (or `−∞`, a zero lobe),
    /// every own frame finite, and the energy at most [`ENERGY_FACTOR`] times the NDF's.
    ///
    /// Errors: [`Error::Invariant`] naming the material's NDF, the lobe and the limit.
    ///
    /// ```
    /// use asg::render::material::Prepared;
    /// use asg::render::scene::Scene;
    /// let mut p = Prepared::new(&Scene::default_scene(1, 1).materials[0])?;
    /// assert!(p.check().is_ok());
    /// p.lobes[0].2 += 10.0; // e^10 times the amplitude
    /// assert!(matches!(p.check(), Err(asg::Error::Invariant { .. })));
    /// # Ok::<(), asg::Error>(())
    /// ```
    pub fn check(&self) -> Result<()> {
        let fail = |why: String| Error::Invariant {
            what: "prepared material",
            input: format!("the material with NDF {:?}", self.material.ndf),
            why,
        };
        if self.lobes.is_empty() {
            return Err(fail("no NDF lobe".into()));
        }
        let max = f64::from(max_bandwidth::<f32>());
        let mut energy = 0.0;
        for (k, &(l, m, log_c)) in self.lobes.iter().enumerate() {
            for (name, b) in [("lambda", l), ("mu", m)] {
                if !(0.0..=max).contains(&b) {
                    return Err(fail(format!(
                        "lobe {k}: {name} = {b:e} outside [0, {max:e}] (the GPU's f32 tables)"
                    )));
                }
            }
            if log_c.is_nan() || log_c == f64::INFINITY {
                return Err(fail(format!("lobe {k}: log c = {log_c} is not finite")));
            }
            energy += log_c.exp() * integral_exact(l, m);
        }
        if let Some(frames) = &self.frames {
            let finite =
                |f: &Frame<f64>| f.x().is_finite() && f.y().is_finite() && f.z().is_finite();
            if let Some(k) = frames.iter().position(|f| !finite(f)) {
                return Err(fail(format!(
                    "lobe {k}: frame {:?} is not finite",
                    frames[k]
                )));
            }
        }
        if !(energy.is_finite() && energy <= ENERGY_FACTOR) {
            return Err(fail(format!(
                "the lobes' energy {energy:.4e} against the NDF's 1 (limit a factor \
                 {ENERGY_FACTOR})"
            )));
        }
        Ok(())
    }

    /// A material whose NDF is the given explicit lobe list instead of the model's own lobes
    /// (e.g. the N isotropic SGs of [`super::sgndf::fit_sg_ndf`]): each lobe an ASG in local
    /// shading coordinates `[t, b, n] = identity`, with its own frame (off-axis lobes). The
    /// material's model still gives the true BRDF of direct lights and of the ground truth.
    ///
    /// Errors: an empty list, a zero-amplitude or non-finite lobe, a lobe whose axis is not in
    /// the upper hemisphere (`z ≤ 0` locally), or an invalid material model; and
    /// [`Error::Invariant`] where the lobes break their limits ([`Prepared::check`]).
    pub fn with_lobes(material: &Material, lobes: &[Asg<f64>]) -> Result<Self> {
        let model = ndf_model(&material.ndf);
        model.validate()?;
        if lobes.is_empty() {
            return Err(crate::error::Error::invalid(
                "NDF lobes",
                "an empty lobe list (a material needs at least 1 lobe)",
            ));
        }
        for (k, g) in lobes.iter().enumerate() {
            let finite = g.lambda().is_finite() && g.mu().is_finite() && g.log_c().is_finite();
            if !finite || g.frame().z().z <= 0.0 {
                return Err(crate::error::Error::invalid(
                    "NDF lobes",
                    format!(
                        "lobe {k} {g:?}: needs finite bandwidths, a non-zero finite amplitude \
                         and an axis in the upper hemisphere"
                    ),
                ));
            }
        }
        let prepared = Self {
            material: material.clone(),
            model,
            lobes: lobes
                .iter()
                .map(|g| (g.lambda(), g.mu(), g.log_c()))
                .collect(),
            frames: Some(lobes.iter().map(|g| *g.frame()).collect()),
        };
        prepared.check()?;
        Ok(prepared)
    }

    /// True when some lobe has its own frame (not the shading frame itself): what the GPU
    /// kernel does not hold.
    pub fn has_off_axis_lobes(&self) -> bool {
        self.frames.is_some()
    }

    /// The material's NDF lobes around a shading frame: on-axis lobes take `frame` itself,
    /// off-axis ones their own frame turned into world coordinates by `frame`.
    pub fn lobes_at(&self, frame: &Frame<f64>) -> Vec<Asg<f64>> {
        match &self.frames {
            None => self
                .lobes
                .iter()
                .map(|&(l, m, c)| Asg::from_parts(*frame, l, m, c))
                .collect(),
            Some(frames) => self
                .lobes
                .iter()
                .zip(frames)
                .map(|(&(l, m, c), local)| {
                    let world = Frame::from_orthonormal(
                        frame.from_local(local.x()),
                        frame.from_local(local.y()),
                        frame.from_local(local.z()),
                    );
                    Asg::from_parts(world, l, m, c)
                })
                .collect(),
        }
    }

    /// `(λ, μ)` along `t` and `b` that set the widths of the ground truth's quadrature: the first
    /// lobe for on-axis lobes, the model's own first lobe otherwise.
    pub(crate) fn quadrature_bandwidths(&self) -> (f64, f64) {
        if self.frames.is_none() {
            let (l, m, _) = self.lobes[0];
            return (l, m);
        }
        match model_lobes(&self.model) {
            Ok(v) if !v.is_empty() => (v[0].0, v[0].1),
            _ => (self.lobes[0].0, self.lobes[0].1),
        }
    }

    /// Schlick's Fresnel of the material at `cos = o·h` (1 without Fresnel), per channel.
    pub fn fresnel(&self, cos: f64) -> Rgb {
        match self.material.fresnel {
            Some(f0) => f0.map(|f| fresnel_schlick(f, cos)),
            None => [1.0; 3],
        }
    }
}

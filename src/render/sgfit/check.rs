//! The fit's invariants, checked where each stage produces its lobes and on the result (module
//! docs of [`super`], "Limits and checks"): a broken one is an [`Error::Fit`] naming the map, the
//! lobe count, the lobe and the stage.

use super::greedy::Amplitudes;
use super::lobes::{rgb, RgbSg, SgFit, AMPLITUDE_FACTOR, NU_MAX, NU_MIN};
use crate::error::{Error, Result};
use crate::render::envmap::EnvMap;

/// A fit's energy per channel is at most this factor of the map's: `∫ L_fit / ∫ L ≤
/// ENERGY_FACTOR` (a channel carrying under 1 % of the brightest channel's energy is measured
/// against 1 % of it). A diverged fit is off by orders of magnitude; the fits of the npm set in
/// `asg bench --fits` stay within 1.05 at 8–64 lobes. Energy is not checked from below: a coarse
/// fit of a map whose energy sits in many small lamps holds less of it (measured: ratios down to
/// 0.27 at 8 lobes), which is the count's limit, not a failure.
pub const ENERGY_FACTOR: f64 = 2.0;

/// Checks a finished fit of `n` lobes to `env`: every lobe finite with `NU_MIN ≤ ν ≤ NU_MAX` and
/// amplitudes `≥ 0`, the energy per channel at most [`ENERGY_FACTOR`] × the map's, and
/// `rel_l2` finite, not above `rel_l2_start` and not above 1 (the empty mixture's error). The
/// lobe-specific limits of background and hot-spot lobes are checked inside
/// [`super::fit_sgs`], where they arise.
///
/// ```
/// use asg::render::envmap::EnvMap;
/// use asg::render::sgfit::{check_fit, fit_sgs, FitOptions};
///
/// let env = EnvMap::from_fn(32, |d| [(1.0 + d.z) as f32; 3]).unwrap();
/// let mut fit = fit_sgs(&env, 4, &FitOptions::default()).unwrap();
/// assert!(check_fit(&env, 4, &fit).is_ok());
/// fit.lobes[0].c[1] *= 1e6;
/// fit.fit_energy = fit.lobes.iter().fold([0.0; 3], |e, l| {
///     let i = l.integral();
///     [e[0] + i[0], e[1] + i[1], e[2] + i[2]]
/// });
/// assert!(check_fit(&env, 4, &fit).is_err());
/// ```
pub fn check_fit(env: &EnvMap, n: usize, fit: &SgFit) -> Result<()> {
    let fail = |why: String| Error::Fit {
        map: env.describe(),
        lobes: n,
        why,
    };
    for (k, l) in fit.lobes.iter().enumerate() {
        basic(l).map_err(|why| fail(format!("lobe {k}: {why}")))?;
    }
    let map = env.integral();
    let top = rgb::max(map);
    if top > 0.0 {
        for (ch, (&fe, &me)) in fit.fit_energy.iter().zip(&map).enumerate() {
            let ratio = fe / me.max(0.01 * top);
            if ratio.is_nan() || ratio > ENERGY_FACTOR {
                return Err(fail(format!(
                    "channel {} energy {fe:.4e} against the map's {me:.4e} (ratio {ratio:.4}, \
                     limit {ENERGY_FACTOR})",
                    ["R", "G", "B"][ch],
                )));
            }
        }
    }
    let e = fit.rel_l2;
    if !(e.is_finite() && e <= fit.rel_l2_start * (1.0 + 1e-12) && e <= 1.0 + 1e-12) {
        return Err(fail(format!(
            "relative L2 {e:.4e} (the fit it started from: {:.4e}; no light: 1)",
            fit.rel_l2_start
        )));
    }
    Ok(())
}

/// Finite unit axis, `NU_MIN ≤ ν ≤ NU_MAX`, finite amplitudes `≥ 0`.
fn basic(l: &RgbSg) -> std::result::Result<(), String> {
    let a = l.axis;
    if !(a.x.is_finite() && a.y.is_finite() && a.z.is_finite())
        || (a.length_squared() - 1.0).abs() > 1e-9
    {
        return Err(format!("axis {a:?} is not a finite unit vector"));
    }
    if !(NU_MIN..=NU_MAX).contains(&l.nu) {
        return Err(format!("ν = {:e} outside [{NU_MIN:e}, {NU_MAX:e}]", l.nu));
    }
    if !l.c.iter().all(|c| c.is_finite() && *c >= 0.0) {
        return Err(format!("amplitudes {:?} are not finite and >= 0", l.c));
    }
    Ok(())
}

/// Which lobe is checked (its index among its kind).
#[derive(Clone, Copy, Debug)]
pub(super) enum LobeKind {
    HotSpot(usize),
    Background(usize),
}

/// The limits of one fit, checked as its stages produce lobes.
pub(super) struct Checker<'a> {
    pub(super) env: &'a EnvMap,
    pub(super) n: usize,
    /// The background's sharpness limit.
    pub(super) nu_cap: f64,
    /// The background's amplitude limits.
    pub(super) amp: Amplitudes,
    /// Per hot spot, its excess energy per channel.
    pub(super) hot_energy: Vec<[f64; 3]>,
}

impl Checker<'_> {
    /// Checks one lobe of `kind` as it stands `when` (e.g. "after the joint refinement").
    pub(super) fn lobe(&self, l: &RgbSg, kind: LobeKind, when: &str) -> Result<()> {
        let (name, k) = match kind {
            LobeKind::HotSpot(k) => ("hot-spot lobe", k),
            LobeKind::Background(k) => ("background lobe", k),
        };
        let why = basic(l).and_then(|()| match kind {
            LobeKind::Background(_) => {
                if l.nu > self.nu_cap {
                    Err(format!("ν = {:e} above the limit {:e}", l.nu, self.nu_cap))
                } else if rgb::max(l.c) > self.amp.c_max {
                    Err(format!(
                        "amplitudes {:?} above the limit {:e} ({AMPLITUDE_FACTOR} × the \
                         brightest background channel)",
                        l.c, self.amp.c_max
                    ))
                } else {
                    Ok(())
                }
            }
            LobeKind::HotSpot(s) => {
                let e = rgb::max(self.hot_energy[s]);
                let got = rgb::max(l.integral());
                if got > AMPLITUDE_FACTOR * e + 4.0 * std::f64::consts::PI * self.amp.floor {
                    Err(format!(
                        "energy {got:e} above {AMPLITUDE_FACTOR} × its hot spot's {e:e}"
                    ))
                } else {
                    Ok(())
                }
            }
        });
        why.map_err(|why| Error::Fit {
            map: self.env.describe(),
            lobes: self.n,
            why: format!("{name} {k} {when}: {why}"),
        })
    }

    /// Checks the result ([`check_fit`]).
    pub(super) fn fit(&self, fit: &SgFit) -> Result<()> {
        check_fit(self.env, self.n, fit)
    }
}

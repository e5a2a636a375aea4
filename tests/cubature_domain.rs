//! `cubature` against `reference` on the whole-domain sample (`asg::render::domain`), where
//! the lights sit at and below the horizon (axis elevation below 0.05, drawn away from the
//! lobe): there the integrand's mass lies just above the horizon, far from both the mirror
//! direction and the light's own half vector, and the guide reaches it from its third start,
//! the light's brightest direction above the horizon (`render::cubature`'s module docs).
//! Cases whose reference is below 1e-30 (nothing an f32 image holds) are left out.
#![cfg(feature = "render")]

use asg::render::domain::{self, DomainCase};
use asg::render::grid::Stats;
use asg::render::integrand::Point;
use asg::render::method::ShadingMethod;
use asg::render::point::light_terms;
use asg::render::shade::Prepared;
use rayon::prelude::*;

/// `cubature / reference − 1` of the radiance of each kept case.
fn low_light_errors(cases: &[DomainCase]) -> Vec<f64> {
    cases
        .par_iter()
        .filter(|c| !c.near && c.p.z < 0.05)
        .filter_map(|c| {
            let mat = Prepared::new(&c.material).expect("material");
            let pt = Point { mat: &mat, o: c.o };
            let r = light_terms(ShadingMethod::Reference, &pt, c.p, c.nu).expect("reference");
            let t = light_terms(ShadingMethod::Cubature, &pt, c.p, c.nu).expect("cubature");
            let reference = c.radiance(r.a, r.b, r.diffuse);
            (reference >= 1e-30).then(|| c.radiance(t.a, t.b, t.diffuse) / reference - 1.0)
        })
        .collect()
}

/// Measured on 65 kept cases of 320 (seed 11): median 0.035 %, p90 0.74 %, one case off by more
/// than 50 % (−99.9 %: an axis just above the horizon, where the guide starts from the axis);
/// without the start above the horizon the same cases give p90 68 % and 7 cases off by more
/// than 50 % (the light's share missed: −100 %).
#[test]
fn cubature_holds_lights_at_and_below_the_horizon() {
    let e = low_light_errors(&domain::sample(320, 11));
    let s = Stats::of(&e);
    println!(
        "cubature, lights at and below the horizon: {} cases, {s:?}",
        e.len()
    );
    assert!(e.len() >= 50, "only {} cases", e.len());
    assert!(s.median <= 5e-4 && s.median >= 1e-4, "{s:?}");
    assert!(s.p90 <= 1e-2 && s.p90 >= 2e-3, "{s:?}");
    let far = e.iter().filter(|x| x.abs() > 0.5).count();
    assert!(far <= 1, "{far} cases off by more than 50 %");
}

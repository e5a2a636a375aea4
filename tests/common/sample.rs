//! Random sampling shared by the integration tests (`tests/common`) and the library's unit tests
//! (`src/reference/tests.rs`, by `#[path]`): one definition, so both draw the same streams.

use rand::Rng;

// `Vec3` from the including module: `asg::math::Vec3` in both, named `crate::` inside the library.
use super::Vec3;

/// A uniformly random unit vector (rejection sampling in the cube).
pub fn unit_vec(r: &mut impl Rng) -> Vec3<f64> {
    loop {
        let v = Vec3::new(
            r.random_range(-1.0..1.0),
            r.random_range(-1.0..1.0),
            r.random_range(-1.0..1.0),
        );
        let l = v.length();
        if l > 0.1 && l <= 1.0 {
            return v * (1.0 / l);
        }
    }
}

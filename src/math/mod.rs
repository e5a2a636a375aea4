//! The ASG math in pure Rust, generic over `f32` and `f64`; knows nothing of Vulkan.
//!
//! One module per operator, named after it. Every public function names the equation of the paper,
//! the supplemental or docs/math.md that it implements, and has a GLSL twin of the same name in
//! `glsl/asg.glsl` where the device needs it.

pub mod brdf;
pub mod convolve;
pub mod frame;
pub mod inner;
pub mod integral;
pub mod lobe;
pub mod ndf;
pub mod product;
pub mod real;
pub mod special;
pub mod vec3;
pub mod warp;

pub use frame::Frame;
pub use lobe::{Asg, Sg};
pub use real::Real;
pub use vec3::Vec3;

//! # asg — Anisotropic Spherical Gaussians
//!
//! A reference implementation of Anisotropic Spherical Gaussians (Xu, Sun, Dong, Zhao, Wu, Hu:
//! *Anisotropic Spherical Gaussians*, ACM TOG 32(6), SIGGRAPH Asia 2013):
//!
//! - [`math`]: the ASG operators in pure Rust, generic over `f32` and `f64`, in numerically stable
//!   forms, one module per operator, each function naming the equation it implements;
//! - [`reference`](mod@reference): brute-force ground truth in `f64` (adaptive quadrature on the sphere), sharing no
//!   formula with the closed forms, against which every approximation is tested;
//! - `gpu` (feature `gpu`): bulk evaluation through raw Vulkan (`ash`), owned or embedded in a host
//!   engine's device;
//! - [`glsl`]: the same operators and the shading as GLSL includes for a host's own shaders
//!   (`asg_…` names, one entry point).
//!
//! The formulas, their provenance and their measured accuracy are in the repository's
//! `docs/math.md`; section numbers in the docs (§n.m) refer to it.

#![warn(missing_docs)]
// Every `unsafe` states why it holds; an `unsafe fn` marks each of its own unsafe calls; no
// `unwrap` in library code (tests may).
#![deny(unsafe_op_in_unsafe_fn)]
#![warn(clippy::undocumented_unsafe_blocks)]
#![cfg_attr(not(test), warn(clippy::unwrap_used))]

pub mod bulk;
pub mod error;
pub mod glsl;
pub mod math;
pub mod reference;

#[cfg(feature = "gpu")]
pub mod gpu;

#[cfg(feature = "render")]
pub mod render;

#[cfg(feature = "eval")]
pub mod stream;

pub use error::{Error, Result};

/// The README's library example, compiled and run as a doc test (`cargo test --doc readme`) so
/// that it keeps to the API.
#[cfg(all(doctest, feature = "loader"))]
#[doc = include_str!("../README.md")]
mod readme {}
pub use math::{Asg, Frame, Real, Sg, Vec3};

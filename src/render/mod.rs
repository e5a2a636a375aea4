//! The shading application: environment light, scenes, and images (feature `render`).

pub mod envmap;

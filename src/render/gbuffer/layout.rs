//! The G-buffer pass's data layout shared by the pass and its Vulkan objects: the push constants
//! and how the bindings split into images and buffers (a leaf: it imports neither).

use bytemuck::{Pod, Zeroable};

/// The pass's push constants (std430 `GbufferPush` in `glsl/gbuffer.comp`, 48 bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GbufferPush {
    /// `(eye, 0)`: the camera position of the frame.
    pub eye: [f32; 4],
    /// `(x0, y0, width, height)`: the tile in pixels.
    pub tile: [u32; 4],
    /// `(material count, 0, 0, 0)`.
    pub info: [u32; 4],
}

/// Bindings 0–3 are storage images, 4–6 storage buffers (the table in `render::gbuffer`'s docs).
pub(super) const IMAGE_BINDINGS: u32 = 4;
pub(super) const BUFFER_BINDINGS: u32 = 3;

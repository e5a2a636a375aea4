//! The SPIR-V of every `glsl/*.comp` kernel, compiled by `build.rs` (shaderc, Vulkan 1.1,
//! optimised for performance) and embedded as 32-bit words, so the code is always 4-byte
//! aligned as `vkCreateShaderModule` requires.

include!(concat!(env!("OUT_DIR"), "/shaders.rs"));

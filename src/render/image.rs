//! Rendered images: linear RGB in f32, the error metric of the main job's table, and output as
//! EXR (HDR) and PNG (tone-mapped preview).

use std::path::Path;

use super::envmap::{write_exr_rgb, write_png_rgb};
use crate::error::{Error, Result};

/// A linear-RGB image, row-major, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width · height` RGB pixels.
    pub pixels: Vec<[f32; 3]>,
}

impl Image {
    /// A black image.
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            pixels: vec![[0.0; 3]; width * height],
        }
    }

    /// The relative L2 error `√(Σ |self − reference|² / Σ |reference|²)` over all pixels and
    /// channels — the paper's image metric (its Fig. 1 caption reports "L2 error" in percent).
    pub fn rel_l2(&self, reference: &Image) -> Result<f64> {
        if (self.width, self.height) != (reference.width, reference.height) {
            return Err(Error::invalid(
                "image",
                format!(
                    "{}x{} compared with a {}x{} reference",
                    self.width, self.height, reference.width, reference.height
                ),
            ));
        }
        let (mut num, mut den) = (0.0f64, 0.0f64);
        for (a, b) in self.pixels.iter().zip(&reference.pixels) {
            for k in 0..3 {
                let (x, y) = (a[k] as f64, b[k] as f64);
                num += (x - y) * (x - y);
                den += y * y;
            }
        }
        if den == 0.0 {
            return Err(Error::invalid("image", "the reference image is black"));
        }
        Ok((num / den).sqrt())
    }

    /// True when every value is finite and non-negative.
    pub fn is_valid(&self) -> bool {
        self.pixels
            .iter()
            .flatten()
            .all(|x| x.is_finite() && *x >= 0.0)
    }

    fn flat(&self) -> Vec<f32> {
        self.pixels.iter().flatten().copied().collect()
    }

    /// Writes a 32-bit float OpenEXR file.
    pub fn write_exr(&self, path: &Path) -> Result<()> {
        write_exr_rgb(path, self.width, self.height, &self.flat())
    }

    /// Writes an 8-bit sRGB PNG preview, scaled by `2^exposure`.
    pub fn write_png(&self, path: &Path, exposure: f32) -> Result<()> {
        write_png_rgb(path, self.width, self.height, &self.flat(), exposure)
    }
}

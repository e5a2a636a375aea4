//! Rendered images: linear RGB in f32, the error metric of the main job's table (whole image and
//! on a pixel subset, e.g. one object's pixels), and output as EXR (HDR, optionally with the hit
//! mask as alpha), PNG (tone-mapped preview), false-colour error images and contact sheets.

use std::path::Path;

use super::envmap::{tonemap_u8, write_exr_rgb, write_png_rgb, write_png_u8};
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

    /// [`Image::rel_l2`] over the pixels `k` with `keep(k)` only (row-major index). Errors: a
    /// size mismatch, or a black (or empty) reference on those pixels.
    pub fn rel_l2_where(&self, reference: &Image, keep: impl Fn(usize) -> bool) -> Result<f64> {
        let masked = |img: &Image| Image {
            width: img.width,
            height: img.height,
            pixels: img
                .pixels
                .iter()
                .enumerate()
                .map(|(k, p)| if keep(k) { *p } else { [0.0; 3] })
                .collect(),
        };
        if (self.width, self.height) != (reference.width, reference.height) {
            return self.rel_l2(reference);
        }
        masked(self).rel_l2(&masked(reference))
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

    /// Writes a 32-bit float RGBA OpenEXR file whose alpha is `alpha` (one value per pixel: the
    /// hit mask, 1 on object pixels, 0 on the background).
    pub fn write_exr_alpha(&self, path: &Path, alpha: &[f32]) -> Result<()> {
        use exr::prelude::{
            Encoding, Layer, LayerAttributes, SpecificChannels, Vec2, WritableImage,
        };
        Error::check_count(
            "image",
            alpha.len(),
            "alpha values",
            self.pixels.len(),
            "pixels",
        )?;
        let w = self.width;
        let channels = SpecificChannels::rgba(|Vec2(x, y): Vec2<usize>| {
            let p = self.pixels[y * w + x];
            (p[0], p[1], p[2], alpha[y * w + x])
        });
        let layer = Layer::new(
            (self.width, self.height),
            LayerAttributes::default(),
            Encoding::SMALL_LOSSLESS,
            channels,
        );
        exr::prelude::Image::from_layer(layer)
            .write()
            .to_file(path)
            .map_err(|e| Error::invalid("image", format!("cannot write {}: {e}", path.display())))
    }

    /// The 8-bit sRGB preview of [`Image::write_png`] as bytes (RGB, row-major).
    pub fn preview(&self, exposure: f32) -> Vec<[u8; 3]> {
        self.pixels
            .iter()
            .map(|p| p.map(|v| tonemap_u8(v, exposure)))
            .collect()
    }
}

/// The relative error of one pixel, `|a − r| / (|r| + 1e-3·mean|r|)` (Euclidean over RGB).
fn pixel_error(a: [f32; 3], r: [f32; 3], floor: f64) -> f64 {
    let d: f64 = (0..3).map(|k| (a[k] as f64 - r[k] as f64).powi(2)).sum();
    let n: f64 = (0..3).map(|k| (r[k] as f64).powi(2)).sum();
    d.sqrt() / (n.sqrt() + floor)
}

/// The false-colour ramp: 0 black, then blue, green, yellow, red at `t = 1`, white beyond.
fn ramp(t: f64) -> [u8; 3] {
    const STOPS: [[f64; 3]; 5] = [
        [0.0, 0.0, 0.0],
        [0.0, 0.2, 1.0],
        [0.0, 0.9, 0.2],
        [1.0, 0.9, 0.0],
        [1.0, 0.0, 0.0],
    ];
    if t >= 1.0 {
        return if t >= 2.0 { [255; 3] } else { [255, 0, 255] };
    }
    let x = t.max(0.0) * 4.0;
    let k = (x as usize).min(3);
    let f = x - k as f64;
    let c = |j: usize| STOPS[k][j] + (STOPS[k + 1][j] - STOPS[k][j]) * f;
    [0, 1, 2].map(|j| (c(j) * 255.0 + 0.5) as u8)
}

/// A false-colour image of the per-pixel relative error of `image` against `reference`
/// (`|a − r| / (|r| + 1e-3 · mean |r|)`): black 0, blue, green, yellow, red at `full_scale`
/// (e.g. 0.1 = 10 %), magenta up to twice that, white beyond; pixels with `mask[k] = false`
/// (the background) are dark grey. Errors: size mismatches.
pub fn error_image(
    image: &Image,
    reference: &Image,
    mask: &[bool],
    full_scale: f64,
) -> Result<Vec<[u8; 3]>> {
    let n = reference.pixels.len();
    Error::check_count("image", image.pixels.len(), "pixels", n, "reference pixels")?;
    Error::check_count("image", mask.len(), "mask values", n, "reference pixels")?;
    let mean = reference
        .pixels
        .iter()
        .map(|r| r.iter().map(|&v| (v as f64).powi(2)).sum::<f64>().sqrt())
        .sum::<f64>()
        / n.max(1) as f64;
    let floor = 1e-3 * mean + 1e-30;
    Ok(image
        .pixels
        .iter()
        .zip(&reference.pixels)
        .zip(mask)
        .map(|((&a, &r), &m)| {
            if m {
                ramp(pixel_error(a, r, floor) / full_scale)
            } else {
                [40; 3]
            }
        })
        .collect())
}

/// Writes 8-bit RGB panels of one size side by side (a contact sheet, 4 px gaps) as a PNG.
/// Errors: no panels, panels of other sizes, an unwritable file.
pub fn write_sheet(path: &Path, width: usize, height: usize, panels: &[&[[u8; 3]]]) -> Result<()> {
    if panels.is_empty() || panels.iter().any(|p| p.len() != width * height) {
        return Err(Error::invalid(
            "contact sheet",
            format!("needs panels of {width}x{height} pixels"),
        ));
    }
    let gap = 4;
    let total = panels.len() * width + (panels.len() - 1) * gap;
    let mut bytes = vec![255u8; 3 * total * height];
    for (j, p) in panels.iter().enumerate() {
        for y in 0..height {
            for x in 0..width {
                let at = 3 * (y * total + j * (width + gap) + x);
                bytes[at..at + 3].copy_from_slice(&p[y * width + x]);
            }
        }
    }
    write_png_u8(path, total, height, &bytes, false)
}

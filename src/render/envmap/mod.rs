//! Environment maps: equirectangular (lat-long) RGB radiance images, read from and written to
//! OpenEXR, looked up by direction, and a built-in default sky generated in code.
//!
//! # Direction convention
//!
//! `+z` is up. A direction with polar angle `θ ∈ [0, π]` (from `+z`) and azimuth `φ ∈ [0, 2π)`
//! (from `+x` towards `+y`) is `(sin θ cos φ, sin θ sin φ, cos θ)`. The image has `width = 2 ·
//! height` texels; column `i` spans `φ ∈ [2π i / W, 2π (i + 1) / W)` (so `φ` grows to the
//! right) and row `j` spans `θ ∈ [π j / H, π (j + 1) / H)` (row 0, the top row of the file, touches
//! the zenith `+z`). Normalised image coordinates are `u = φ / 2π`, `v = θ / π`; the centre of
//! texel `(i, j)` is at `u = (i + ½)/W`, `v = (j + ½)/H`.
//!
//! Texel `(i, j)` covers the solid angle `∫∫ sin θ dθ dφ = (2π/W)(cos θ_j − cos θ_{j+1})`
//! exactly, so the texels' solid angles sum to `4π`; integrals over the map
//! ([`EnvMap::integral`]) treat each texel value as the radiance at its centre times that solid
//! angle (midpoint rule).
//!
//! # Bad input
//!
//! Every failure is an [`Error::InvalidInput`] with `what = "environment map"` and a `why` that
//! names the file and the problem: a missing or unreadable file, a file that is not OpenEXR or is
//! truncated or corrupt, a file without `R`, `G`, `B` channels, a cube map, an image whose width
//! is not twice its height, or a texel that is NaN or infinite (the error names the first such
//! texel, scanning rows top to bottom). Negative texel values (which some tools write for
//! out-of-gamut colours) are clamped to 0 and reported in [`EnvMap::warnings`] as one
//! [`LoadWarning::NegativeClamped`]; nothing else is altered silently. A panic inside the EXR
//! decoder (which would be a bug there) is caught and reported as an error too.

use std::io::Cursor;
use std::path::Path;

use crate::error::{Error, Result};
use crate::math::Vec3;

mod sky;

pub use sky::{
    default_sky, DEFAULT_SKY_ENERGY, DEFAULT_SKY_SUN_DIR, DEFAULT_SKY_SUN_ENERGY,
    DEFAULT_SKY_SUN_LIMB, DEFAULT_SKY_SUN_RADIUS_DEG,
};

/// Linear RGB radiance (or any RGB quantity of the shading: irradiance, a BRDF's colour).
pub type Rgb = [f64; 3];

const WHAT: &str = "environment map";

/// The largest image (in texels) [`EnvMap::read_exr`] accepts: 16384 × 8192. Larger headers are
/// rejected before any pixel memory is allocated, so a corrupt size field cannot exhaust memory.
pub const MAX_TEXELS: usize = 16384 * 8192;

/// Something [`EnvMap::read_exr`] (or [`EnvMap::new`]) changed in the data it was given.
#[derive(Clone, Debug, PartialEq)]
pub enum LoadWarning {
    /// Negative channel values were clamped to 0.
    NegativeClamped {
        /// How many channel values (not texels) were negative.
        count: usize,
        /// The first negative texel `(column, row)`, scanning rows top to bottom.
        first: (usize, usize),
        /// The most negative value found.
        min: f32,
    },
}

impl std::fmt::Display for LoadWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LoadWarning::NegativeClamped { count, first, min } => write!(
                f,
                "{count} negative channel value(s) clamped to 0 (first at texel ({}, {}), \
                 most negative {min})",
                first.0, first.1
            ),
        }
    }
}

/// An equirectangular RGB radiance image (`width = 2 · height`, row-major, row 0 at the zenith;
/// see the module docs for the direction convention). Texels are finite and non-negative.
/// Two maps are equal when their sizes, texels and warnings are ([`EnvMap::name`] aside).
#[derive(Clone, Debug)]
pub struct EnvMap {
    width: usize,
    height: usize,
    texels: Vec<[f32; 3]>,
    warnings: Vec<LoadWarning>,
    name: String,
}

impl PartialEq for EnvMap {
    fn eq(&self, other: &Self) -> bool {
        (self.width, self.height) == (other.width, other.height)
            && self.texels == other.texels
            && self.warnings == other.warnings
    }
}

fn invalid(why: impl Into<String>) -> Error {
    Error::invalid(WHAT, why)
}

fn dims_ok(width: usize, height: usize) -> Result<()> {
    if height == 0 || width == 0 {
        return Err(invalid(format!(
            "{width}x{height} texels: an environment map needs at least 2x1 texels"
        )));
    }
    if width != 2 * height {
        return Err(invalid(format!(
            "{width}x{height} texels is not a lat-long map (the width must be twice the height)"
        )));
    }
    Ok(())
}

impl EnvMap {
    /// A map from row-major texels (row 0 at the zenith), validated: `width = 2 · height ≥ 2`,
    /// `texels.len() = width · height`, no NaN or infinite value (error naming the first such
    /// texel). Negative values are clamped to 0 and reported in [`EnvMap::warnings`].
    pub fn new(width: usize, height: usize, texels: Vec<[f32; 3]>) -> Result<Self> {
        dims_ok(width, height)?;
        if texels.len() != width * height {
            return Err(invalid(format!(
                "{} texels given for a {width}x{height} map ({} expected)",
                texels.len(),
                width * height
            )));
        }
        Self::checked(width, height, texels, "")
    }

    fn checked(
        width: usize,
        height: usize,
        mut texels: Vec<[f32; 3]>,
        source: &str,
    ) -> Result<Self> {
        let mut count = 0usize;
        let mut first = (0, 0);
        let mut min = 0.0f32;
        for (k, t) in texels.iter_mut().enumerate() {
            for (ch, v) in t.iter_mut().enumerate() {
                if !v.is_finite() {
                    return Err(invalid(format!(
                        "{source}texel ({}, {}) channel {} is {} (texels must be finite)",
                        k % width,
                        k / width,
                        ["R", "G", "B"][ch],
                        *v
                    )));
                }
                if *v < 0.0 {
                    if count == 0 {
                        first = (k % width, k / width);
                    }
                    count += 1;
                    min = min.min(*v);
                    *v = 0.0;
                }
            }
        }
        let warnings = if count > 0 {
            vec![LoadWarning::NegativeClamped { count, first, min }]
        } else {
            Vec::new()
        };
        Ok(Self {
            width,
            height,
            texels,
            warnings,
            name: String::new(),
        })
    }

    /// The same map with the name `name` (what errors about it, e.g. a failed fit, call it).
    ///
    /// ```
    /// use asg::render::envmap::EnvMap;
    ///
    /// let env = EnvMap::new(4, 2, vec![[1.0; 3]; 8]).unwrap().with_name("grey");
    /// assert_eq!(env.name(), "grey");
    /// assert_eq!(env.describe(), "grey (4x2 texels)");
    /// ```
    pub fn with_name(mut self, name: impl Into<String>) -> Self {
        self.name = name.into();
        self
    }

    /// The map's name: the file [`EnvMap::read_exr`] read it from, the one given by
    /// [`EnvMap::with_name`], or empty.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The name and size as errors show them: `"<name> (WxH texels)"`, or `"a WxH map"` for a
    /// map without a name.
    pub fn describe(&self) -> String {
        if self.name.is_empty() {
            format!("a {}x{} map", self.width, self.height)
        } else {
            format!("{} ({}x{} texels)", self.name, self.width, self.height)
        }
    }

    /// A `2·height × height` map whose texels are `f` at the texel centres (point samples).
    /// The values are validated as in [`EnvMap::new`].
    pub fn from_fn(height: usize, f: impl Fn(Vec3<f64>) -> [f32; 3]) -> Result<Self> {
        let width = 2 * height;
        dims_ok(width, height)?;
        let mut texels = Vec::with_capacity(width * height);
        for j in 0..height {
            for i in 0..width {
                texels.push(f(texel_dir_wh(width, height, i, j)));
            }
        }
        Self::new(width, height, texels)
    }

    /// Width in texels (`2 · height`).
    pub fn width(&self) -> usize {
        self.width
    }
    /// Height in texels.
    pub fn height(&self) -> usize {
        self.height
    }
    /// The texels, row-major, row 0 at the zenith.
    pub fn texels(&self) -> &[[f32; 3]] {
        &self.texels
    }
    /// The texel in column `i`, row `j` (panics if out of range, like slice indexing).
    pub fn texel(&self, i: usize, j: usize) -> [f32; 3] {
        assert!(
            i < self.width && j < self.height,
            "texel ({i}, {j}) out of range"
        );
        self.texels[j * self.width + i]
    }
    /// What was changed on construction or load (negative values clamped); empty for clean
    /// input and for maps generated in code.
    pub fn warnings(&self) -> &[LoadWarning] {
        &self.warnings
    }

    /// The unit direction at normalised image coordinates `(u, v)` (`u = φ/2π`, `v = θ/π`;
    /// any `u` wraps, `v` is clamped to `[0, 1]`).
    pub fn dir(u: f64, v: f64) -> Vec3<f64> {
        let phi = 2.0 * std::f64::consts::PI * u;
        let theta = std::f64::consts::PI * v.clamp(0.0, 1.0);
        let (st, ct) = theta.sin_cos();
        let (sp, cp) = phi.sin_cos();
        Vec3::new(st * cp, st * sp, ct)
    }

    /// The normalised image coordinates `(u, v) ∈ [0, 1)×[0, 1]` of a direction (need not be
    /// unit length; the zero vector maps to the zenith).
    pub fn uv(dir: Vec3<f64>) -> (f64, f64) {
        let rho = (dir.x * dir.x + dir.y * dir.y).sqrt();
        let theta = rho.atan2(dir.z);
        let mut u = dir.y.atan2(dir.x) / (2.0 * std::f64::consts::PI);
        if u < 0.0 {
            u += 1.0;
        }
        if u >= 1.0 {
            u = 0.0;
        }
        (u, theta / std::f64::consts::PI)
    }

    /// The direction of the centre of texel `(i, j)`.
    pub fn texel_dir(&self, i: usize, j: usize) -> Vec3<f64> {
        texel_dir_wh(self.width, self.height, i, j)
    }

    /// The solid angle of a texel in row `j`: `(2π/W)(cos θ_j − cos θ_{j+1})`, computed as
    /// `(2π/W) · 2 sin(θ_mid) sin(Δθ/2)` (no cancellation near the poles).
    pub fn texel_solid_angle(&self, j: usize) -> f64 {
        row_solid_angle(self.width, self.height, j)
    }

    /// The radiance in direction `dir` (need not be unit length), bilinear between the four
    /// nearest texel centres; wraps in `φ`, clamps in `θ` (rows above the first or below the
    /// last centre take the first or last row). At a texel centre it returns that texel.
    pub fn lookup(&self, dir: Vec3<f64>) -> [f32; 3] {
        let (u, v) = Self::uv(dir);
        let (w, h) = (self.width, self.height);
        let fx = u * w as f64 - 0.5;
        let fy = (v * h as f64 - 0.5).clamp(0.0, (h - 1) as f64);
        let x0f = fx.floor();
        let tx = fx - x0f;
        let x0 = (x0f as i64).rem_euclid(w as i64) as usize;
        let x1 = (x0 + 1) % w;
        let y0 = (fy.floor() as usize).min(h - 1);
        let ty = fy - y0 as f64;
        let y1 = (y0 + 1).min(h - 1);
        let t = |i: usize, j: usize| self.texels[j * w + i];
        let (a, b, c, d) = (t(x0, y0), t(x1, y0), t(x0, y1), t(x1, y1));
        let mut out = [0.0f32; 3];
        for ch in 0..3 {
            let top = a[ch] as f64 * (1.0 - tx) + b[ch] as f64 * tx;
            let bot = c[ch] as f64 * (1.0 - tx) + d[ch] as f64 * tx;
            out[ch] = (top * (1.0 - ty) + bot * ty) as f32;
        }
        out
    }

    /// `∫ L dω` per channel over the sphere (midpoint rule: texel value × texel solid angle).
    pub fn integral(&self) -> [f64; 3] {
        let mut sum = [0.0f64; 3];
        for j in 0..self.height {
            let omega = self.texel_solid_angle(j);
            let mut row = [0.0f64; 3];
            for t in &self.texels[j * self.width..(j + 1) * self.width] {
                for ch in 0..3 {
                    row[ch] += t[ch] as f64;
                }
            }
            for ch in 0..3 {
                sum[ch] += row[ch] * omega;
            }
        }
        sum
    }

    /// Reads a lat-long map from an OpenEXR file: the first layer with `R`, `G`, `B` channels
    /// (any sample type, converted to `f32`; alpha and other channels are ignored) at its largest
    /// resolution level. See the module docs for the errors and the handling of negative values.
    pub fn read_exr(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let shown = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| {
            let why = match e.kind() {
                std::io::ErrorKind::NotFound => "file not found".to_string(),
                _ => e.to_string(),
            };
            invalid(format!("cannot read {shown}: {why}"))
        })?;
        let exr_err = |e: exr::error::Error| -> Error {
            let why = match e {
                exr::error::Error::Io(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
                    "the file is truncated".to_string()
                }
                exr::error::Error::Io(io) => io.to_string(),
                exr::error::Error::Invalid(s) => {
                    format!("not a valid OpenEXR file (truncated or corrupt): {s}")
                }
                exr::error::Error::NotSupported(s) => format!("unsupported OpenEXR feature: {s}"),
                exr::error::Error::Aborted => "reading was aborted".to_string(),
            };
            invalid(format!("{shown}: {why}"))
        };
        let caught = |what: &str| invalid(format!("{shown}: the EXR decoder failed ({what})"));

        // Header first: cheap checks with clear messages before any pixel memory is allocated.
        let meta = std::panic::catch_unwind(|| {
            exr::meta::MetaData::read_from_buffered(Cursor::new(&bytes[..]), false)
        })
        .map_err(|_| caught("panic while reading the header"))?
        .map_err(exr_err)?;
        let header = meta
            .headers
            .iter()
            .find(|h| {
                let has = |n: &str| h.channels.list.iter().any(|c| c.name == *n);
                !h.deep && has("R") && has("G") && has("B")
            })
            .ok_or_else(|| {
                let names: Vec<String> = meta
                    .headers
                    .iter()
                    .flat_map(|h| h.channels.list.iter().map(|c| c.name.to_string()))
                    .collect();
                invalid(format!(
                    "{shown}: no layer with R, G and B channels (channels found: {})",
                    if names.is_empty() {
                        "none".to_string()
                    } else {
                        names.join(", ")
                    }
                ))
            })?;
        if header.own_attributes.environment_map == Some(exr::meta::attribute::EnvironmentMap::Cube)
        {
            return Err(invalid(format!(
                "{shown}: the file is a cube map; only lat-long maps are supported"
            )));
        }
        let (w, h) = (header.layer_size.width(), header.layer_size.height());
        dims_ok(w, h).map_err(|e| invalid(format!("{shown}: {}", why_of(&e))))?;
        if w.saturating_mul(h) > MAX_TEXELS {
            return Err(invalid(format!(
                "{shown}: {w}x{h} texels is larger than the supported {MAX_TEXELS}"
            )));
        }

        struct Pixels {
            w: usize,
            h: usize,
            data: Vec<[f32; 3]>,
        }
        let image = std::panic::catch_unwind(|| {
            use exr::prelude::traits::*;
            exr::prelude::read()
                .no_deep_data()
                .largest_resolution_level()
                .rgb_channels(
                    |size, _| {
                        let (w, h) = (size.width(), size.height());
                        let ok = w.saturating_mul(h) <= MAX_TEXELS;
                        Pixels {
                            w,
                            h,
                            data: if ok {
                                vec![[0.0; 3]; w * h]
                            } else {
                                Vec::new()
                            },
                        }
                    },
                    |p: &mut Pixels, pos, (r, g, b): (f32, f32, f32)| {
                        if let Some(t) = p.data.get_mut(pos.y() * p.w + pos.x()) {
                            *t = [r, g, b];
                        }
                    },
                )
                .first_valid_layer()
                .all_attributes()
                .from_buffered(Cursor::new(&bytes[..]))
        })
        .map_err(|_| caught("panic while decoding the pixels"))?
        .map_err(exr_err)?;
        let px = image.layer_data.channel_data.pixels;
        dims_ok(px.w, px.h).map_err(|e| invalid(format!("{shown}: {}", why_of(&e))))?;
        if px.data.len() != px.w * px.h {
            return Err(invalid(format!(
                "{shown}: {}x{} texels is larger than the supported {MAX_TEXELS}",
                px.w, px.h
            )));
        }
        Ok(Self::checked(px.w, px.h, px.data, &format!("{shown}: "))?.with_name(shown))
    }

    /// Writes the map as an OpenEXR file: `R`, `G`, `B` as 32-bit floats (bit-exact round trip
    /// through [`EnvMap::read_exr`]), ZIP compression, tagged as a lat-long environment map.
    pub fn write_exr(&self, path: impl AsRef<Path>) -> Result<()> {
        write_exr_impl(
            path.as_ref(),
            self.width,
            self.height,
            |i| self.texels[i],
            true,
        )
    }

    /// Writes a tone-mapped 8-bit sRGB PNG preview (see [`write_png_rgb`]).
    pub fn write_png(&self, path: impl AsRef<Path>, exposure: f32) -> Result<()> {
        let flat: Vec<f32> = self.texels.iter().flatten().copied().collect();
        write_png_rgb(path, self.width, self.height, &flat, exposure)
    }

    /// The built-in default environment, `2·height × height` texels, generated in code and
    /// deterministic (see [`default_sky`] for what it contains).
    pub fn default_sky(height: usize) -> Result<Self> {
        default_sky(height)
    }
}

fn why_of(e: &Error) -> String {
    match e {
        Error::InvalidInput { why, .. } => why.clone(),
        other => other.to_string(),
    }
}

fn texel_dir_wh(width: usize, height: usize, i: usize, j: usize) -> Vec3<f64> {
    EnvMap::dir(
        (i as f64 + 0.5) / width as f64,
        (j as f64 + 0.5) / height as f64,
    )
}

fn row_solid_angle(width: usize, height: usize, j: usize) -> f64 {
    let dt = std::f64::consts::PI / height as f64;
    let mid = (j as f64 + 0.5) * dt;
    2.0 * std::f64::consts::PI / width as f64 * 2.0 * mid.sin() * (0.5 * dt).sin()
}

fn check_image(what: &str, width: usize, height: usize, len: usize) -> Result<()> {
    if width == 0 || height == 0 {
        return Err(Error::invalid(
            "image",
            format!("{what}: {width}x{height} is empty"),
        ));
    }
    if width.checked_mul(height).and_then(|n| n.checked_mul(3)) != Some(len) {
        return Err(Error::invalid(
            "image",
            format!(
                "{what}: {len} floats given for {width}x{height} RGB ({} expected)",
                width.saturating_mul(height).saturating_mul(3)
            ),
        ));
    }
    Ok(())
}

fn write_exr_impl(
    path: &Path,
    width: usize,
    height: usize,
    texel: impl Fn(usize) -> [f32; 3] + Sync,
    latlong: bool,
) -> Result<()> {
    use exr::prelude::{
        Encoding, Image, Layer, LayerAttributes, SpecificChannels, Vec2, WritableImage,
    };
    let channels = SpecificChannels::rgb(|Vec2(x, y): Vec2<usize>| {
        let t = texel(y * width + x);
        (t[0], t[1], t[2])
    });
    let mut attributes = LayerAttributes::default();
    if latlong {
        attributes.environment_map = Some(exr::meta::attribute::EnvironmentMap::LatitudeLongitude);
    }
    let layer = Layer::new(
        (width, height),
        attributes,
        Encoding::SMALL_LOSSLESS,
        channels,
    );
    Image::from_layer(layer)
        .write()
        .to_file(path)
        .map_err(|e| Error::invalid("image", format!("cannot write {}: {e}", path.display())))
}

/// Writes a row-major RGB `f32` image (`rgb.len() = 3 · width · height`, row 0 at the top) as a
/// 32-bit float OpenEXR file (ZIP compression). Values are written as given (NaN and negative
/// values included), so this is also the general HDR image writer of the renderer.
pub fn write_exr_rgb(
    path: impl AsRef<Path>,
    width: usize,
    height: usize,
    rgb: &[f32],
) -> Result<()> {
    let path = path.as_ref();
    check_image(&path.display().to_string(), width, height, rgb.len())?;
    write_exr_impl(
        path,
        width,
        height,
        |i| [rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2]],
        false,
    )
}

/// The sRGB transfer function (IEC 61966-2-1) of a linear value in `[0, 1]`.
pub fn srgb_encode(linear: f32) -> f32 {
    if linear <= 0.003_130_8 {
        12.92 * linear
    } else {
        1.055 * linear.powf(1.0 / 2.4) - 0.055
    }
}

/// Tone-maps one linear value for an 8-bit preview: scale by `2^exposure` (exposure in stops),
/// clamp to `[0, 1]` (NaN becomes 0), sRGB-encode, round.
pub fn tonemap_u8(linear: f32, exposure: f32) -> u8 {
    let x = linear * exposure.exp2();
    let x = if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) };
    (srgb_encode(x) * 255.0 + 0.5) as u8
}

/// Writes a row-major RGB `f32` image (`rgb.len() = 3 · width · height`, row 0 at the top) as an
/// 8-bit sRGB PNG preview: each value scaled by `2^exposure` (stops), clamped to `[0, 1]` (NaN
/// becomes black), sRGB-encoded ([`tonemap_u8`]). A general helper the renderer reuses.
pub fn write_png_rgb(
    path: impl AsRef<Path>,
    width: usize,
    height: usize,
    rgb: &[f32],
    exposure: f32,
) -> Result<()> {
    let path = path.as_ref();
    let shown = path.display().to_string();
    check_image(&shown, width, height, rgb.len())?;
    let bytes: Vec<u8> = rgb.iter().map(|&v| tonemap_u8(v, exposure)).collect();
    write_png_u8(path, width, height, &bytes, true)
}

/// Writes 8-bit RGB `bytes` (`width × height` pixels, row-major) as a PNG, tagged as sRGB when
/// `srgb`. Errors: a size PNG cannot hold, an unwritable file.
pub(crate) fn write_png_u8(
    path: &Path,
    width: usize,
    height: usize,
    bytes: &[u8],
    srgb: bool,
) -> Result<()> {
    let shown = path.display().to_string();
    let (w32, h32) = match (u32::try_from(width), u32::try_from(height)) {
        (Ok(w), Ok(h)) => (w, h),
        _ => {
            return Err(Error::invalid(
                "image",
                format!("{shown}: {width}x{height} is too large for PNG"),
            ))
        }
    };
    let fail = |e: String| Error::invalid("image", format!("cannot write {shown}: {e}"));
    let file = std::fs::File::create(path).map_err(|e| fail(e.to_string()))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w32, h32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    if srgb {
        enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    }
    let mut writer = enc.write_header().map_err(|e| fail(e.to_string()))?;
    writer
        .write_image_data(bytes)
        .map_err(|e| fail(e.to_string()))?;
    writer.finish().map_err(|e| fail(e.to_string()))
}

//! Image files: 8-bit colour, 16-bit depth in the TUM convention, 8-bit label ids.

use std::path::Path;

use cnnslam_core::{DepthImage, LabelImage};
use image::{DynamicImage, ImageBuffer, Luma, RgbImage};

use crate::error::{DatasetError, Result};

fn open(path: &Path) -> Result<DynamicImage> {
    if !path.is_file() {
        return Err(DatasetError::Image {
            path: path.to_owned(),
            message: "no such image file".into(),
        });
    }
    image::open(path).map_err(|e| DatasetError::Image {
        path: path.to_owned(),
        message: format!("unreadable image: {e}"),
    })
}

fn wrong_kind(path: &Path, expected: &str, found: image::ColorType) -> DatasetError {
    DatasetError::Image {
        path: path.to_owned(),
        message: format!("expected {expected}, found {found:?}"),
    }
}

/// A colour image as 8-bit RGB (grey and RGBA images are converted).
pub fn load_rgb(path: &Path) -> Result<RgbImage> {
    let img = open(path)?;
    match img {
        DynamicImage::ImageRgb8(rgb) => Ok(rgb),
        DynamicImage::ImageRgba8(_)
        | DynamicImage::ImageLuma8(_)
        | DynamicImage::ImageLumaA8(_) => Ok(img.to_rgb8()),
        other => Err(wrong_kind(
            path,
            "an 8-bit colour or grey image",
            other.color(),
        )),
    }
}

/// The raw 16-bit values of a depth PNG.
pub fn load_depth_raw(path: &Path) -> Result<ImageBuffer<Luma<u16>, Vec<u16>>> {
    match open(path)? {
        DynamicImage::ImageLuma16(d) => Ok(d),
        other => Err(wrong_kind(
            path,
            "a 16-bit single-channel depth PNG (TUM convention)",
            other.color(),
        )),
    }
}

/// Converts raw depth units to metres (`0` stays "missing").
#[must_use]
pub fn depth_to_metres(raw: &ImageBuffer<Luma<u16>, Vec<u16>>, depth_scale: f64) -> DepthImage {
    #[expect(clippy::cast_possible_truncation)]
    let inv = (1.0 / depth_scale) as f32;
    DepthImage::from_fn(raw.width(), raw.height(), |x, y| {
        Luma([f32::from(raw.get_pixel(x, y).0[0]) * inv])
    })
}

/// Converts metres to raw depth units, rounding; unknown, non-positive or out-of-range depth
/// becomes 0 (missing), never a wrong value.
#[must_use]
pub fn depth_from_metres(depth: &DepthImage, depth_scale: f64) -> ImageBuffer<Luma<u16>, Vec<u16>> {
    ImageBuffer::from_fn(depth.width(), depth.height(), |x, y| {
        let units = f64::from(depth.get_pixel(x, y).0[0]) * depth_scale;
        #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let v = if units.is_finite() && units >= 0.5 && units <= f64::from(u16::MAX) {
            units.round() as u16
        } else {
            0
        };
        Luma([v])
    })
}

/// A label image: one 8-bit class id per pixel.
pub fn load_labels(path: &Path) -> Result<LabelImage> {
    match open(path)? {
        DynamicImage::ImageLuma8(l) => Ok(l),
        other => Err(wrong_kind(
            path,
            "an 8-bit single-channel label PNG",
            other.color(),
        )),
    }
}

/// Saves an image, naming the file on failure.
pub fn save<P>(image: &ImageBuffer<P, Vec<P::Subpixel>>, path: &Path) -> Result<()>
where
    P: image::PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
{
    let image_error = |message: String| DatasetError::Image {
        path: path.to_owned(),
        message,
    };
    let format = image::ImageFormat::from_path(path)
        .map_err(|e| image_error(format!("cannot write: {e}")))?;
    let mut bytes = std::io::Cursor::new(Vec::new());
    image
        .write_to(&mut bytes, format)
        .map_err(|e| image_error(format!("cannot write: {e}")))?;
    crate::files::write_atomic(path, bytes.get_ref())
}

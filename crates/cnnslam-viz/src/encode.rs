//! Compact encodings of what is logged per frame: viewers get JPEG colour and millimetre depth
//! instead of raw buffers (a 640×480 frame: about 50 kB instead of 900 kB; depth 600 kB
//! instead of 1.2 MB).

use image::codecs::jpeg::JpegEncoder;
use image::RgbImage;

use crate::error::VizError;

/// JPEG quality of logged frames.
const JPEG_QUALITY: u8 = 85;

/// Millimetres per metre of logged depth maps.
pub const DEPTH_UNITS_PER_METRE: f32 = 1000.0;

/// The image as a JPEG file's bytes.
pub fn jpeg(rgb: &RgbImage) -> Result<Vec<u8>, VizError> {
    let mut bytes = Vec::new();
    JpegEncoder::new_with_quality(&mut bytes, JPEG_QUALITY)
        .encode_image(rgb)
        .map_err(|e| VizError::rerun("JPEG encoding", e))?;
    Ok(bytes)
}

/// Metres as little-endian 16-bit millimetres (0 = none; beyond 65.5 m saturates).
#[must_use]
pub fn depth_mm_bytes(metres: &[f32]) -> Vec<u8> {
    metres
        .iter()
        .flat_map(|&d| {
            #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let mm = if d.is_finite() && d > 0.0 {
                (d * DEPTH_UNITS_PER_METRE).round().min(f32::from(u16::MAX)) as u16
            } else {
                0
            };
            mm.to_le_bytes()
        })
        .collect()
}

/// Every `step`-th pixel in x and y (nearest, so that depth edges stay edges): the size a live
/// view needs.
#[must_use]
pub fn subsample<T: Copy>(values: &[T], width: usize, height: usize, step: usize) -> Vec<T> {
    let step = step.max(1);
    (0..height)
        .step_by(step)
        .flat_map(|y| (0..width).step_by(step).map(move |x| values[y * width + x]))
        .collect()
}

#[cfg(test)]
// Test arithmetic on small, known numbers: the casts cannot lose anything.
#[allow(
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_precision_loss,
    clippy::cast_sign_loss
)]
mod tests {
    #[test]
    fn subsampling_keeps_every_other_pixel() {
        let v: Vec<u32> = (0..12).collect(); // 4 × 3
        assert_eq!(super::subsample(&v, 4, 3, 2), vec![0, 2, 8, 10]);
        assert_eq!(super::subsample(&v, 4, 3, 1), v);
    }

    use super::*;

    #[test]
    fn depth_becomes_millimetres_with_zero_for_none() {
        let bytes = depth_mm_bytes(&[1.2345, 0.0, f32::NAN, 100.0, -1.0]);
        let mm: Vec<u16> = bytes
            .chunks(2)
            .map(|b| u16::from_le_bytes([b[0], b[1]]))
            .collect();
        assert_eq!(mm, vec![1235, 0, 0, 65535, 0]);
    }

    #[test]
    fn jpeg_decodes_back_to_the_image() {
        let rgb = RgbImage::from_fn(32, 16, |x, _| image::Rgb([(x * 8) as u8, 100, 50]));
        let back = image::load_from_memory(&jpeg(&rgb).expect("encodes"))
            .expect("decodes")
            .to_rgb8();
        assert_eq!(back.dimensions(), (32, 16));
        let diff = (i32::from(back.get_pixel(20, 8)[0]) - 160).abs();
        assert!(diff < 8, "{diff}");
    }
}

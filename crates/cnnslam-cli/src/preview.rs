//! A side-by-side picture of a rendered frame: colour, depth (near = bright) and labels in the
//! class colours, for documentation and quick inspection.

use cnnslam_core::SemanticClass;
use cnnslam_synth::RenderedFrame;
use image::{Rgb, RgbImage};

/// Colour | depth | labels, each at the frame's size.
pub fn side_by_side(frame: &RenderedFrame) -> RgbImage {
    let (w, h) = frame.rgb.dimensions();
    let max_depth = frame
        .depth
        .pixels()
        .map(|p| p.0[0])
        .fold(0.0f32, f32::max)
        .max(1e-3);
    let mut out = RgbImage::new(w * 3, h);
    for (x, y, p) in frame.rgb.enumerate_pixels() {
        out.put_pixel(x, y, *p);
        let d = frame.depth.get_pixel(x, y).0[0];
        #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let v = if d > 0.0 {
            (255.0 * (1.0 - 0.85 * d / max_depth)) as u8
        } else {
            0
        };
        out.put_pixel(x + w, y, Rgb([v, v, v]));
        let label = frame.labels.get_pixel(x, y).0[0];
        let c = SemanticClass::from_id(label).map_or([0, 0, 0], SemanticClass::color);
        out.put_pixel(x + 2 * w, y, Rgb(c));
    }
    out
}

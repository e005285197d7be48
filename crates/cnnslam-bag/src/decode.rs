//! Message payloads into the pipeline's images and calibration.

use cnnslam_core::{Calibration, DepthImage, Distortion, Intrinsics};
use image::{Luma, RgbImage};

use crate::messages::{CameraInfo, CompressedImage, Image};

/// The colour encodings of `sensor_msgs/msg/Image` that are read.
pub const COLOUR_ENCODINGS: &str = "rgb8, bgr8, mono8";

/// A raw image as RGB.
pub fn colour(msg: &Image) -> Result<RgbImage, String> {
    let w = msg.width as usize;
    let channels = match msg.encoding.as_str() {
        "rgb8" | "bgr8" => 3,
        "mono8" | "8UC1" => 1,
        other => {
            return Err(format!(
                "unsupported image encoding `{other}` (expected {COLOUR_ENCODINGS})"
            ))
        }
    };
    let row = check_layout(msg, w * channels)?;
    let px = |x: usize, y: usize, c: usize| msg.data[y * row + x * channels + c];
    let bgr = msg.encoding == "bgr8";
    Ok(RgbImage::from_fn(msg.width, msg.height, |x, y| {
        let (x, y) = (x as usize, y as usize);
        image::Rgb(match (channels, bgr) {
            (1, _) => [px(x, y, 0); 3],
            (_, true) => [px(x, y, 2), px(x, y, 1), px(x, y, 0)],
            _ => [px(x, y, 0), px(x, y, 1), px(x, y, 2)],
        })
    }))
}

/// A JPEG or PNG as RGB.
pub fn compressed_colour(msg: &CompressedImage) -> Result<RgbImage, String> {
    let format = msg.format.to_ascii_lowercase();
    let kind = if format.contains("jpeg") || format.contains("jpg") {
        image::ImageFormat::Jpeg
    } else if format.contains("png") {
        image::ImageFormat::Png
    } else {
        return Err(format!(
            "unsupported compressed format `{}` (expected jpeg or png)",
            msg.format
        ));
    };
    image::load_from_memory_with_format(&msg.data, kind)
        .map(|i| i.to_rgb8())
        .map_err(|e| format!("cannot decode the {} image: {e}", msg.format))
}

/// A depth image in metres: `16UC1` / `mono16` in millimetres (the ROS convention), `32FC1` in
/// metres; 0 (or NaN) where unknown.
pub fn depth(msg: &Image) -> Result<DepthImage, String> {
    let w = msg.width as usize;
    let (bytes, scale) = match msg.encoding.as_str() {
        "16UC1" | "mono16" => (2, 1e-3),
        "32FC1" => (4, 1.0),
        other => {
            return Err(format!(
                "unsupported depth encoding `{other}` (expected 16UC1 or 32FC1)"
            ))
        }
    };
    let row = check_layout(msg, w * bytes)?;
    let big = msg.is_bigendian != 0;
    Ok(DepthImage::from_fn(msg.width, msg.height, |x, y| {
        let at = y as usize * row + x as usize * bytes;
        let b = &msg.data[at..at + bytes];
        let value = if bytes == 2 {
            let v = if big {
                u16::from_be_bytes([b[0], b[1]])
            } else {
                u16::from_le_bytes([b[0], b[1]])
            };
            f32::from(v) * scale
        } else {
            let raw = [b[0], b[1], b[2], b[3]];
            let v = if big {
                f32::from_be_bytes(raw)
            } else {
                f32::from_le_bytes(raw)
            };
            if v.is_finite() {
                v
            } else {
                0.0
            }
        };
        Luma([value])
    }))
}

/// Row stride, after checking that the data holds `height` rows of at least `row_bytes`.
fn check_layout(msg: &Image, row_bytes: usize) -> Result<usize, String> {
    let step = msg.step as usize;
    if step < row_bytes {
        return Err(format!(
            "step {} is shorter than a {}-pixel row of {}",
            msg.step, msg.width, msg.encoding
        ));
    }
    let needed = step * msg.height as usize;
    if msg.data.len() < needed {
        return Err(format!(
            "{} bytes of data for a {}×{} {} image with step {} ({needed} needed)",
            msg.data.len(),
            msg.width,
            msg.height,
            msg.encoding,
            msg.step
        ));
    }
    Ok(step)
}

/// The camera of a `CameraInfo`: `K` and the `plumb_bob` (or `rational_polynomial`'s first
/// five) coefficients; an empty `D` means undistorted images.
pub fn calibration(msg: &CameraInfo) -> Result<Calibration, String> {
    let k = &msg.k;
    let intrinsics = Intrinsics {
        fx: k[0],
        fy: k[4],
        cx: k[2],
        cy: k[5],
        width: msg.width,
        height: msg.height,
    };
    if !intrinsics.is_valid() {
        return Err(format!(
            "K = {k:?} with size {}×{} is not a valid pinhole camera",
            msg.width, msg.height
        ));
    }
    let distortion = match (msg.distortion_model.as_str(), msg.d.as_slice()) {
        (_, []) => Distortion::default(),
        ("plumb_bob" | "rational_polynomial", d) if d.len() >= 5 => {
            Distortion::from_opencv([d[0], d[1], d[2], d[3], d[4]])
        }
        (model, d) => {
            return Err(format!(
                "unsupported distortion `{model}` with {} coefficients (expected plumb_bob with 5)",
                d.len()
            ))
        }
    };
    Ok(Calibration {
        intrinsics,
        distortion,
        depth_scale: 1000.0,
        rolling_shutter_secs: 0.0,
    })
}

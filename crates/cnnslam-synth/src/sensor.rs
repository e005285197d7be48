//! What a real RGB-D camera does to its images after the optics, applied to rendered frames:
//! auto exposure that follows the scene with a lag and in gain steps, JPEG compression of the
//! colour image, and a structured-light depth sensor's holes, quantisation, noise and
//! misregistration. The motion effects (blur, rolling shutter) are in the renderer
//! ([`crate::render::Shutter`]).

use cnnslam_core::DepthImage;
use image::RgbImage;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

/// Auto exposure: the camera meters the previous frame and moves its exposure towards the one
/// that would bring the mean to `target`, with a first-order lag, in discrete gain steps.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AutoExposure {
    pub enabled: bool,
    /// Mean display value (sRGB, 0–1) the camera aims at.
    pub target: f32,
    /// Time constant of the lag, seconds.
    pub time_constant_secs: f32,
    /// Exposure changes in steps of this many stops (0: continuous).
    pub step_stops: f32,
}

impl Default for AutoExposure {
    fn default() -> Self {
        Self {
            enabled: false,
            target: 0.45,
            time_constant_secs: 0.25,
            step_stops: 1.0 / 6.0,
        }
    }
}

/// The exposure of every frame from the mean linear luminance `metered` each frame's scene has
/// at exposure 1, frames `dt` seconds apart:
///
/// ```text
/// e*_i = decode(target) / L_i,   e_0 = e*_0,
/// log e_i = log e_{i−1} + α (log e*_{i−1} − log e_{i−1}),   α = 1 − exp(−dt / τ)
/// ```
///
/// then rounded to whole steps of `step_stops` (in stops, log₂). The frame meters the one
/// before it, so a change of scene shows one frame late and settles over τ.
#[must_use]
pub fn auto_exposure(metered: &[f32], dt: f32, ae: &AutoExposure) -> Vec<f32> {
    let target = srgb_decode(ae.target);
    let wanted: Vec<f32> = metered.iter().map(|&l| target / l.max(1e-6)).collect();
    let alpha = 1.0 - (-dt / ae.time_constant_secs.max(1e-6)).exp();
    let quantise = |e: f32| {
        if ae.step_stops > 0.0 {
            (ae.step_stops * (e.log2() / ae.step_stops).round()).exp2()
        } else {
            e
        }
    };
    let mut log_e = wanted.first().map_or(0.0, |w| w.log2());
    let mut out = Vec::with_capacity(metered.len());
    for (i, _) in metered.iter().enumerate() {
        if i > 0 {
            log_e += alpha * (wanted[i - 1].log2() - log_e);
        }
        out.push(quantise(log_e.exp2()));
    }
    out
}

/// The sRGB decoding curve (display value to linear light, both in [0, 1]).
#[must_use]
pub fn srgb_decode(value: f32) -> f32 {
    let x = value.clamp(0.0, 1.0);
    if x <= 0.040_45 {
        x / 12.92
    } else {
        ((x + 0.055) / 1.055).powf(2.4)
    }
}

/// `rgb` encoded as a baseline JPEG at `quality` (1–100) and decoded again: the block
/// artefacts and lost detail of a camera that streams JPEG (as USB cameras and many ROS
/// drivers do).
#[must_use]
pub fn jpeg_round_trip(rgb: &RgbImage, quality: u8) -> RgbImage {
    let mut bytes = Vec::new();
    let encoder =
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, quality.clamp(1, 100));
    let encoded = rgb.write_with_encoder(encoder);
    let decoded = encoded
        .ok()
        .and_then(|()| image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg).ok());
    decoded.map_or_else(|| rgb.clone(), |d| d.to_rgb8())
}

/// A structured-light depth sensor (Kinect v1): its disparity and what it cannot see.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KinectDepth {
    pub enabled: bool,
    /// Focal length (pixels, at 640 wide) times projector–camera baseline (m): disparity in
    /// pixels is `focal_baseline / z`.
    pub focal_baseline: f32,
    /// Disparity is measured in steps of this many pixels, with this noise (pixels).
    pub disparity_step: f32,
    pub disparity_sigma: f32,
    /// Depth range outside which there is no measurement, metres.
    pub min_depth: f32,
    pub max_depth: f32,
    /// A pixel next to one whose depth differs by more than this share has no measurement (the
    /// projector's shadow and mixed pixels at depth edges).
    pub edge_ratio: f32,
    /// The depth image is offset from the colour image by this many pixels (a registration
    /// error).
    pub shift_px: [i32; 2],
}

impl Default for KinectDepth {
    fn default() -> Self {
        Self {
            enabled: false,
            focal_baseline: 580.0 * 0.075,
            disparity_step: 0.125,
            disparity_sigma: 0.05,
            min_depth: 0.5,
            max_depth: 4.5,
            edge_ratio: 0.05,
            shift_px: [0, 0],
        }
    }
}

/// The depth a Kinect-like sensor would give for the exact `depth` of an image `width` pixels
/// wide (the disparity scales with the width):
///
/// ```text
/// d = f b / z + n,  n ~ N(0, σ_d²),   z' = f b / (s · round(d / s))
/// ```
///
/// with no measurement (0) outside `[min_depth, max_depth]`, beside depth edges, where the
/// shifted image has no pixel, and on the pixels `blind` marks (row-major; window glass in
/// daylight, [`crate::RenderedFrame::daylit`]; shorter than the image: the rest are seen).
/// Deterministic in `seed`.
#[must_use]
pub fn kinect_depth(
    depth: &DepthImage,
    blind: &[bool],
    sensor: &KinectDepth,
    seed: u64,
) -> DepthImage {
    let (w, h) = (depth.width() as usize, depth.height() as usize);
    #[expect(clippy::cast_precision_loss)]
    let fb = sensor.focal_baseline * w as f32 / 640.0;
    let z = depth.as_raw();
    let edge = |i: usize, j: usize| {
        let (a, b) = (z[i], z[j]);
        a <= 0.0 || b <= 0.0 || (a - b).abs() > sensor.edge_ratio * a.min(b)
    };
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let noise = Normal::new(0.0f32, sensor.disparity_sigma.max(0.0)).ok();
    let [sx, sy] = sensor.shift_px;
    let mut out = vec![0.0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let n = noise.as_ref().map_or(0.0, |n| n.sample(&mut rng));
            #[expect(clippy::cast_possible_wrap)]
            let (from_x, from_y) = (x as i64 - i64::from(sx), y as i64 - i64::from(sy));
            #[expect(clippy::cast_possible_wrap)]
            if from_x < 1 || from_y < 1 || from_x >= w as i64 - 1 || from_y >= h as i64 - 1 {
                continue;
            }
            #[expect(clippy::cast_sign_loss, clippy::cast_possible_truncation)]
            let i = from_y as usize * w + from_x as usize;
            let zi = z[i];
            if blind.get(i).copied().unwrap_or(false)
                || !(sensor.min_depth..=sensor.max_depth).contains(&zi)
                || [i - 1, i + 1, i - w, i + w].iter().any(|&j| edge(i, j))
            {
                continue;
            }
            let disparity = fb / zi + n;
            let step = sensor.disparity_step.max(1e-6);
            let quantised = step * (disparity / step).round();
            if quantised > 0.0 {
                out[y * w + x] = fb / quantised;
            }
        }
    }
    DepthImage::from_raw(depth.width(), depth.height(), out)
        .unwrap_or_else(|| DepthImage::new(depth.width(), depth.height()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A step in the scene's brightness (the camera turns to a window): the exposure keeps the
    /// old value for one frame (it meters the frame before), then moves by α of the gap per
    /// frame in log terms, in sixth-stop steps.
    #[test]
    fn exposure_follows_a_step_one_frame_late_with_the_lag() {
        let ae = AutoExposure {
            enabled: true,
            target: 0.5,
            time_constant_secs: 0.1,
            step_stops: 0.0,
        };
        let dt = 1.0 / 30.0;
        let metered = [0.2, 0.2, 0.8, 0.8, 0.8, 0.8];
        let e = auto_exposure(&metered, dt, &ae);
        let t = srgb_decode(0.5);
        assert!(
            (e[0] - t / 0.2).abs() < 1e-4 && (e[2] - e[0]).abs() < 1e-4,
            "{e:?}"
        );
        let alpha = 1.0 - (-dt / 0.1f32).exp();
        // Frame 3 meters frame 2 (bright): log e moves by α · (log(t/0.8) − log(t/0.2)) = −2α.
        assert!(
            (e[3].log2() - (e[0].log2() - 2.0 * alpha)).abs() < 1e-4,
            "{e:?}"
        );
        assert!(e[5] < e[4] && e[4] < e[3]);
        let stepped = auto_exposure(
            &metered,
            dt,
            &AutoExposure {
                step_stops: 0.5,
                ..ae
            },
        );
        for x in &stepped {
            let stops = x.log2() / 0.5;
            assert!((stops - stops.round()).abs() < 1e-4, "{stepped:?}");
        }
    }

    /// Hand-computed quantisation at 640 wide: 2.00 m is a disparity of 21.75 px, 174 steps,
    /// exact; 2.01 m is 21.642 px, rounded to 173 steps = 21.625 px, read as 2.01156 m. Pixels
    /// beside a depth step and beyond the range have no depth; a shift moves the image.
    #[test]
    fn kinect_depth_quantises_and_has_holes_at_edges() {
        let sensor = KinectDepth {
            enabled: true,
            disparity_sigma: 0.0,
            ..KinectDepth::default()
        };
        let (w, h) = (640u32, 8u32);
        let depth = DepthImage::from_fn(w, h, |x, _| {
            image::Luma([if x < 300 {
                2.0
            } else if x < 600 {
                2.01
            } else {
                6.0
            }])
        });
        let out = kinect_depth(&depth, &[], &sensor, 1);
        let at = |x: u32| out.get_pixel(x, 4).0[0];
        assert!((at(100) - 2.0).abs() < 1e-5, "{}", at(100));
        assert!((at(400) - 43.5 / 21.625).abs() < 1e-5, "{}", at(400));
        assert_eq!(at(299), at(100), "a 0.5 % step is no edge");
        assert_eq!(at(620), 0.0, "beyond the range");
        assert_eq!(at(599), 0.0, "beside the step to 6 m");
        let shifted = kinect_depth(
            &depth,
            &[],
            &KinectDepth {
                shift_px: [3, 0],
                ..sensor
            },
            1,
        );
        let shifted_at = |x: u32| shifted.get_pixel(x, 4).0[0];
        assert_eq!(shifted_at(402), at(399));
        assert!(
            shifted_at(599) > 0.0 && shifted_at(602) == 0.0,
            "the hole moved with it"
        );
        assert_eq!(shifted_at(2), 0.0, "no pixel to come from");
        let mut blind = vec![false; (w * h) as usize];
        blind[(4 * w + 100) as usize] = true;
        let blinded = kinect_depth(&depth, &blind, &sensor, 1);
        assert_eq!(blinded.get_pixel(100, 4).0[0], 0.0, "a blind pixel");
        assert_eq!(
            blinded.get_pixel(101, 4).0[0],
            at(101),
            "its neighbour as before"
        );
    }

    /// A flat grey image and a smooth ramp survive JPEG nearly unchanged; a one-pixel
    /// checkerboard, all high frequency, does not.
    #[test]
    fn jpeg_keeps_smooth_regions_and_loses_fine_detail() {
        let mean_error = |a: &RgbImage, b: &RgbImage| {
            let total: u32 = a
                .pixels()
                .zip(b.pixels())
                .map(|(p, q)| u32::from(p.0[0].abs_diff(q.0[0])))
                .sum();
            f64::from(total) / f64::from(a.width() * a.height())
        };
        let flat = RgbImage::from_pixel(32, 32, image::Rgb([120, 120, 120]));
        assert!(mean_error(&flat, &jpeg_round_trip(&flat, 75)) <= 1.0);
        #[expect(clippy::cast_possible_truncation)]
        let ramp = RgbImage::from_fn(64, 32, |x, _| {
            let v = (60 + 2 * x) as u8;
            image::Rgb([v, v, v])
        });
        assert!(mean_error(&ramp, &jpeg_round_trip(&ramp, 75)) < 2.0);
        let checker = RgbImage::from_fn(32, 32, |x, y| {
            let v = if (x + y) % 2 == 0 { 40 } else { 200 };
            image::Rgb([v, v, v])
        });
        // Measured: 7.1 levels.
        assert!(mean_error(&checker, &jpeg_round_trip(&checker, 50)) > 4.0);
    }
}

//! A keyframe's depth map as 3D points in the keyframe's camera frame, coloured by its image
//! and labelled by its classes: the map as the viewers draw it. Points stay in keyframe
//! coordinates so that a keyframe moved by the pose graph moves its points with it.

use cnnslam_core::{Intrinsics, LABEL_NONE};
use cnnslam_system::KeyframeDepth;

/// Which pixels of a keyframe become map points.
#[derive(Clone, Copy, Debug)]
pub struct PointOptions {
    /// Every `stride`-th pixel in x and in y (4: 19 200 points of a 640×480 keyframe).
    pub stride: usize,
    /// Pixels whose depth is less certain than this (σ / depth) are left out (0.2: about a
    /// fresh prediction's own uncertainty, so unrefined CNN depth is shown too).
    pub max_relative_sigma: f32,
}

impl Default for PointOptions {
    fn default() -> Self {
        Self {
            stride: 4,
            max_relative_sigma: 0.2,
        }
    }
}

/// Map points in one frame: a keyframe's in its camera frame (x right, y down, z forward,
/// metres), or the whole run's fused map in the world frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MapPoints {
    pub positions: Vec<[f32; 3]>,
    pub colors: Vec<[u8; 3]>,
    /// The most probable class of each point (255: none), when the keyframe has labels.
    pub classes: Option<Vec<u8>>,
}

/// Back-projects the keyframe's pixels with depth, `X = d · K⁻¹ (u, v, 1)ᵀ`.
#[must_use]
pub fn keyframe_points(
    d: &KeyframeDepth,
    intrinsics: &Intrinsics,
    options: &PointOptions,
) -> MapPoints {
    let k = if intrinsics.width as usize == d.width && intrinsics.height as usize == d.height {
        *intrinsics
    } else {
        #[expect(clippy::cast_possible_truncation)]
        intrinsics.resized(d.width as u32, d.height as u32)
    };
    let stride = options.stride.max(1);
    let same_image = d.rgb.width() as usize == d.width && d.rgb.height() as usize == d.height;
    let mut points = MapPoints {
        classes: d.labels.as_ref().map(|_| Vec::new()),
        ..MapPoints::default()
    };
    for y in (0..d.height).step_by(stride) {
        for x in (0..d.width).step_by(stride) {
            let i = y * d.width + x;
            let depth = d.depth[i];
            if !(depth > 0.0 && depth.is_finite())
                || d.sigma[i] > options.max_relative_sigma * depth
            {
                continue;
            }
            #[expect(clippy::cast_precision_loss)]
            let p = k.unproject(x as f64, y as f64, f64::from(depth));
            #[expect(clippy::cast_possible_truncation)]
            points.positions.push([p.x as f32, p.y as f32, p.z as f32]);
            #[expect(clippy::cast_possible_truncation)]
            let color = if same_image {
                d.rgb.get_pixel(x as u32, y as u32).0
            } else {
                [200, 200, 200]
            };
            points.colors.push(color);
            if let (Some(classes), Some(labels)) = (points.classes.as_mut(), d.labels.as_ref()) {
                classes.push(labels.get(i).copied().unwrap_or(LABEL_NONE));
            }
        }
    }
    points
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
    use std::sync::Arc;

    use super::*;
    use cnnslam_core::Pose;
    use image::{Rgb, RgbImage};

    fn keyframe(depth: Vec<f32>, sigma: Vec<f32>, labels: Option<Vec<u8>>) -> KeyframeDepth {
        KeyframeDepth {
            id: 0,
            timestamp: 0.0,
            frame_index: 0,
            frame_timestamp: 0.0,
            world_from_keyframe: Pose::identity(),
            rgb: Arc::new(RgbImage::from_fn(4, 2, |x, y| Rgb([x as u8, y as u8, 7]))),
            width: 4,
            height: 2,
            prediction: depth.clone(),
            depth,
            sigma,
            labels,
            predicted_labels: None,
            evidence: None,
            refinements: 0,
            stereo: Default::default(),
        }
    }

    fn camera() -> Intrinsics {
        Intrinsics {
            fx: 2.0,
            fy: 4.0,
            cx: 1.0,
            cy: 1.0,
            width: 4,
            height: 2,
        }
    }

    #[test]
    fn pixels_are_back_projected_with_their_colour_and_class() {
        let d = keyframe(
            vec![2.0, 0.0, 1.0, 4.0, 1.0, 1.0, 1.0, 8.0],
            vec![0.1; 8],
            Some(vec![0, 1, 2, 3, 0, 1, 2, LABEL_NONE]),
        );
        let options = PointOptions {
            stride: 1,
            max_relative_sigma: 0.5,
        };
        let p = keyframe_points(&d, &camera(), &options);
        // Pixel (0, 0) at 2 m: x = 2 · (0 − 1) / 2 = −1, y = 2 · (0 − 1) / 4 = −0.5.
        assert_eq!(p.positions[0], [-1.0, -0.5, 2.0]);
        // (1, 0) has no depth; (3, 0) at 4 m: x = 4 · 2 / 2 = 4, y = −1.
        assert_eq!(p.positions.len(), 7);
        assert_eq!(p.positions[2], [4.0, -1.0, 4.0]);
        assert_eq!(p.colors[2], [3, 0, 7]);
        assert_eq!(p.classes.as_deref(), Some(&[0, 2, 3, 0, 1, 2, 255][..]));
    }

    #[test]
    fn uncertain_pixels_and_skipped_rows_are_left_out() {
        let mut sigma = vec![0.05; 8];
        sigma[2] = 0.5; // 50 % of its 1 m
        let d = keyframe(vec![1.0; 8], sigma, None);
        let p = keyframe_points(&d, &camera(), &PointOptions::default());
        // Stride 4: only (0, 0) of the 4×2 image: x = 1 · (0 − 1) / 2, y = 1 · (0 − 1) / 4.
        assert_eq!(p.positions, vec![[-0.5, -0.25, 1.0]]);
        assert_eq!(p.classes, None);
        let all = keyframe_points(
            &d,
            &camera(),
            &PointOptions {
                stride: 1,
                max_relative_sigma: 0.1,
            },
        );
        assert_eq!(all.positions.len(), 7);
    }
}

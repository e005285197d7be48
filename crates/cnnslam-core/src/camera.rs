//! Pinhole intrinsics and the Brown–Conrady (OpenCV `plumb_bob`) distortion model.

use nalgebra::{Point2, Vector3};
use serde::{Deserialize, Serialize};

/// Pinhole intrinsics of an image of `width` × `height` pixels.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Focal length along x, in pixels.
    pub fx: f64,
    /// Focal length along y, in pixels (positive: y points down in the camera frame).
    pub fy: f64,
    /// Principal point x, in pixels.
    pub cx: f64,
    /// Principal point y, in pixels.
    pub cy: f64,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

impl Intrinsics {
    /// `(fx, fy, cx, cy)` in the f32 that per-pixel loops compute in.
    #[must_use]
    #[expect(clippy::cast_possible_truncation)]
    pub fn f32_parts(&self) -> (f32, f32, f32, f32) {
        (
            self.fx as f32,
            self.fy as f32,
            self.cx as f32,
            self.cy as f32,
        )
    }

    /// Projects a point in the camera frame to pixel coordinates: `(fx·x/z + cx, fy·y/z + cy)`.
    #[must_use]
    pub fn project(&self, point_in_camera: &Vector3<f64>) -> Point2<f64> {
        Point2::new(
            self.fx * point_in_camera.x / point_in_camera.z + self.cx,
            self.fy * point_in_camera.y / point_in_camera.z + self.cy,
        )
    }

    /// Back-projects pixel `(u, v)` at depth `depth` (z, metres) into the camera frame.
    #[must_use]
    pub fn unproject(&self, u: f64, v: f64, depth: f64) -> Vector3<f64> {
        Vector3::new(
            (u - self.cx) / self.fx * depth,
            (v - self.cy) / self.fy * depth,
            depth,
        )
    }

    /// The direction of the ray through pixel `(u, v)` with z = 1.
    #[must_use]
    pub fn ray(&self, u: f64, v: f64) -> Vector3<f64> {
        self.unproject(u, v, 1.0)
    }

    /// Intrinsics of the same camera resampled to `width` × `height` (pixel-centre convention).
    #[must_use]
    pub fn resized(&self, width: u32, height: u32) -> Self {
        let sx = f64::from(width) / f64::from(self.width);
        let sy = f64::from(height) / f64::from(self.height);
        Self {
            fx: self.fx * sx,
            fy: self.fy * sy,
            cx: (self.cx + 0.5) * sx - 0.5,
            cy: (self.cy + 0.5) * sy - 0.5,
            width,
            height,
        }
    }

    /// Whether all values are finite, focal lengths non-zero and the size non-empty.
    #[must_use]
    pub fn is_valid(&self) -> bool {
        [self.fx, self.fy, self.cx, self.cy]
            .iter()
            .all(|v| v.is_finite())
            && self.fx != 0.0
            && self.fy != 0.0
            && self.width > 0
            && self.height > 0
    }
}

/// Radial-tangential lens distortion (OpenCV order `k1 k2 p1 p2 k3`), acting on normalised
/// image coordinates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Distortion {
    pub k1: f64,
    pub k2: f64,
    pub p1: f64,
    pub p2: f64,
    pub k3: f64,
}

impl Distortion {
    /// Builds the model from OpenCV's coefficient order `[k1, k2, p1, p2, k3]`.
    #[must_use]
    pub fn from_opencv(coefficients: [f64; 5]) -> Self {
        let [k1, k2, p1, p2, k3] = coefficients;
        Self { k1, k2, p1, p2, k3 }
    }

    /// `[k1, k2, p1, p2, k3]`.
    #[must_use]
    pub fn to_opencv(&self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    /// Whether every coefficient is zero (an ideal pinhole).
    #[must_use]
    pub fn is_none(&self) -> bool {
        self.to_opencv().iter().all(|c| *c == 0.0)
    }

    /// Maps ideal normalised coordinates to distorted ones (the forward model):
    ///
    /// ```text
    /// r² = x² + y²,  radial = 1 + k1 r² + k2 r⁴ + k3 r⁶
    /// x_d = x·radial + 2 p1 x y + p2 (r² + 2x²)
    /// y_d = y·radial + p1 (r² + 2y²) + 2 p2 x y
    /// ```
    #[must_use]
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        let xd = x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
        (xd, yd)
    }

    /// Inverts [`Self::distort`] by fixed-point iteration (for building tables and tests; the
    /// per-frame undistortion uses a precomputed [`crate::UndistortMap`] instead).
    #[must_use]
    pub fn undistort(&self, xd: f64, yd: f64) -> (f64, f64) {
        let (mut x, mut y) = (xd, yd);
        for _ in 0..50 {
            let (dx, dy) = self.distort(x, y);
            let (ex, ey) = (dx - xd, dy - yd);
            x -= ex;
            y -= ey;
            if ex * ex + ey * ey < 1e-24 {
                break;
            }
        }
        (x, y)
    }
}

/// Everything needed to interpret a sequence's images.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    pub intrinsics: Intrinsics,
    /// Distortion of the raw images; readers undistort, so frames they yield have none.
    pub distortion: Distortion,
    /// Depth PNG units per metre (TUM and ICL-NUIM: 5000).
    pub depth_scale: f64,
    /// A rolling shutter's readout time, first row to last, in seconds (0: a global shutter or
    /// unknown). Rows are read top first; a frame's timestamp is its middle row's.
    #[serde(default)]
    pub rolling_shutter_secs: f64,
}

impl Calibration {
    /// An undistorted camera with TUM's depth scale.
    #[must_use]
    pub fn pinhole(intrinsics: Intrinsics) -> Self {
        Self {
            intrinsics,
            distortion: Distortion::default(),
            depth_scale: 5000.0,
            rolling_shutter_secs: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn icl() -> Intrinsics {
        Intrinsics {
            fx: 481.2,
            fy: 480.0,
            cx: 319.5,
            cy: 239.5,
            width: 640,
            height: 480,
        }
    }

    #[test]
    fn project_inverts_unproject() {
        let k = icl();
        let p = k.unproject(100.25, 400.5, 2.5);
        let uv = k.project(&p);
        assert!((uv.x - 100.25).abs() < 1e-12 && (uv.y - 400.5).abs() < 1e-12);
        assert!((p.z - 2.5).abs() < 1e-15);
    }

    #[test]
    fn resize_keeps_the_image_plane() {
        let k = icl();
        let half = k.resized(320, 240);
        // The corner of the image (-0.5, -0.5) maps to the corner at every resolution.
        let ray_full = k.ray(-0.5, -0.5);
        let ray_half = half.ray(-0.5, -0.5);
        assert!((ray_full - ray_half).norm() < 1e-12);
        assert!((half.fx - 240.6).abs() < 1e-12 && (half.cx - 159.5).abs() < 1e-12);
    }

    #[test]
    fn undistort_inverts_distort_for_tum_fr1() {
        let d = Distortion::from_opencv([0.262383, -0.953104, -0.005358, 0.002628, 1.163314]);
        for &(x, y) in &[(0.0, 0.0), (0.3, -0.2), (-0.55, 0.45), (0.6, 0.48)] {
            let (xd, yd) = d.distort(x, y);
            let (xu, yu) = d.undistort(xd, yd);
            assert!(
                (xu - x).abs() < 1e-9 && (yu - y).abs() < 1e-9,
                "{x} {y} -> {xu} {yu}"
            );
        }
        assert!(!d.is_none());
        assert!(Distortion::default().is_none());
    }
}

//! One frame of a sequence as the pipeline sees it.

use image::{GrayImage, ImageBuffer, Luma, RgbImage};
use nalgebra::Isometry3;

/// A rigid transform; by convention named `a_from_b` (maps points in frame b to frame a).
pub type Pose = Isometry3<f64>;

/// Depth in metres along the optical axis; 0 where unknown.
pub type DepthImage = ImageBuffer<Luma<f32>, Vec<f32>>;

/// Per-pixel semantic class ids (see [`crate::SemanticClass`]); 255 where unknown.
pub type LabelImage = GrayImage;

/// A frame with whatever ground truth its dataset provides. Images are undistorted.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Position in the sequence, from 0.
    pub index: usize,
    /// Capture time in seconds (dataset clock).
    pub timestamp: f64,
    /// The colour image's file name without extension (`1305031102.175304`, `42`), by which
    /// precomputed predictions are matched; empty for frames not read from files.
    pub name: String,
    pub rgb: RgbImage,
    /// Ground-truth depth, registered to `rgb`.
    pub depth: Option<DepthImage>,
    /// Ground-truth semantic labels, registered to `rgb`.
    pub labels: Option<LabelImage>,
    /// Ground-truth camera-to-world pose.
    pub world_from_camera: Option<Pose>,
}

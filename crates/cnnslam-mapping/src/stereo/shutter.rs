//! Rolling-shutter stereo (Kim, Cadena and Reid, "Direct semi-dense SLAM for rolling shutter
//! cameras", ICRA 2016, for LSD-SLAM): a rolling-shutter camera exposes its rows one after
//! another, so each row of the keyframe and of the frame was seen from its own pose. Tracking
//! gives one relative pose per pair (the rows' average); with a constant velocity over both
//! images the rows' offsets cancel for rows seen at the same time, but between a keyframe and a
//! frame the camera's velocity changes (a hand-held camera turns one way, then the other), and
//! the offsets then move each row's epipolar line by up to `f · Δω · readout / 2` pixels, the
//! same way for every point of a row.

use cnnslam_core::{se3, Intrinsics, Pose};
use nalgebra::Vector6;

use super::search::Geometry;

/// How the rows of both images were read out and how each camera moved meanwhile.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RollingShutter {
    /// Time from the first row's exposure to the last row's (0: a global shutter).
    pub readout_secs: f64,
    /// The keyframe camera's and the frame camera's velocities at their timestamps, as body
    /// twists per second `[v; ω]`: `world_from_camera(t) = world_from_camera(0) · exp(ξ t)`.
    pub keyframe_velocity: Vector6<f64>,
    pub frame_velocity: Vector6<f64>,
}

impl RollingShutter {
    /// When row `row` of `rows` was exposed relative to the image's timestamp
    /// ([`cnnslam_tracking::row_time`]).
    #[must_use]
    pub fn row_time(&self, row: usize, rows: usize) -> f64 {
        #[expect(clippy::cast_precision_loss)]
        let row = row as f64;
        cnnslam_tracking::row_time(self.readout_secs, row, rows)
    }
}

/// The pair's geometry row by row: `frame_row_from_keyframe_row` for keyframe row `y` and
/// frame row `y'` is
///
/// ```text
/// exp(−ξ_f τ(y')) · frame_from_keyframe · exp(ξ_k τ(y))
/// ```
///
/// the factors precomputed per row of each image.
pub(super) struct RowGeometry {
    intrinsics: Intrinsics,
    /// `frame_from_keyframe · exp(ξ_k τ(y))` per keyframe row.
    keyframe_rows: Vec<Pose>,
    /// `exp(−ξ_f τ(y'))` per frame row.
    frame_rows: Vec<Pose>,
}

impl RowGeometry {
    pub(super) fn new(
        k: &Intrinsics,
        frame_from_keyframe: &Pose,
        shutter: &RollingShutter,
        keyframe_rows: usize,
        frame_rows: usize,
    ) -> Self {
        let key = (0..keyframe_rows)
            .map(|y| {
                let tau = shutter.row_time(y, keyframe_rows);
                frame_from_keyframe * se3::exp(&(shutter.keyframe_velocity * tau))
            })
            .collect();
        let frame = (0..frame_rows)
            .map(|y| {
                let tau = shutter.row_time(y, frame_rows);
                se3::exp(&(shutter.frame_velocity * -tau))
            })
            .collect();
        Self {
            intrinsics: *k,
            keyframe_rows: key,
            frame_rows: frame,
        }
    }

    /// The geometry of keyframe row `y` against frame row `y'` (clamped to the image).
    pub(super) fn geometry(&self, y: usize, frame_row: usize) -> Geometry {
        let y = y.min(self.keyframe_rows.len() - 1);
        let frame_row = frame_row.min(self.frame_rows.len() - 1);
        Geometry::new(
            &self.intrinsics,
            &(self.frame_rows[frame_row] * self.keyframe_rows[y]),
        )
    }

    pub(super) fn frame_rows(&self) -> usize {
        self.frame_rows.len()
    }
}

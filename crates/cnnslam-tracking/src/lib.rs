//! Direct photometric tracking (dissertation §5.3.1, ALGORITHM.md §2): the pose of every frame
//! relative to its keyframe, by Gauss-Newton / Levenberg-Marquardt on SE(3) over an image
//! pyramid, with Huber weights and residuals weighted by their variance (LSD-SLAM).
//!
//! Poses here are `frame_from_keyframe`: they map points of the keyframe's camera frame into the
//! tracked frame's. No file I/O and no threads live in this crate.

mod config;
mod linearise;
mod plane;
mod pyramid;
mod reference;
mod shutter;
mod tracker;

pub use config::TrackerConfig;
pub use plane::Plane;
pub use pyramid::{Level, Pyramid};
pub use reference::{KeyframeReference, ReferencePoint};
pub use shutter::{row_time, velocity_since, ShutterMotion, Velocity};
pub use tracker::{rotated_starts, track, track_from_starts, track_near, Brightness, TrackResult};

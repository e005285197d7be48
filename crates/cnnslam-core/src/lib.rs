//! Shared types of cnnslam: cameras and lens distortion, frames, poses, semantic classes and the
//! TUM timestamp association rule. No file I/O lives here.
//!
//! Conventions used across the workspace:
//! - camera frame: right-handed, x right, y down, z forward (optical axis);
//! - poses are `world_from_camera` (camera-to-world), as in TUM `groundtruth.txt`;
//! - depth is the z coordinate in the camera frame, in metres (not the distance along the ray);
//! - pixel coordinates: the centre of the top-left pixel is (0, 0).

mod association;
mod camera;
mod cameras;
mod classes;
mod frame;
pub mod se3;
pub mod sim3;
mod undistort;

pub use association::{associate, associate_nearest, Match};
pub use camera::{Calibration, Distortion, Intrinsics};
pub use cameras::{ICL_NUIM, TUM_DEFAULT, TUM_FR1, TUM_FR2, TUM_FR3};
pub use classes::{most_likely, SemanticClass, LABEL_NONE};
pub use frame::{DepthImage, Frame, LabelImage, Pose};
pub use sim3::Sim3;
pub use undistort::UndistortMap;

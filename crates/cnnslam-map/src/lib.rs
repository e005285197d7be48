//! The map's keyframes: what the tracker aligns frames against ([`Keyframe`]) and the database
//! of every finished keyframe with its current pose ([`KeyframeDatabase`]), which the pose
//! graph moves. No threads, no I/O.

mod appearance;
mod database;
mod keyframe;
mod scale;

pub use appearance::{most_alike, Thumbnail};
pub use database::{KeyframeDatabase, StoredKeyframe};
pub use keyframe::{Keyframe, ParentEdge};
pub use scale::{relative_scale, ScaleMeasurement};

//! The map's keyframes: what the tracker aligns frames against ([`Keyframe`]) and the database
//! of every finished keyframe with its current pose ([`KeyframeDatabase`]), which the pose
//! graph moves, and the semantic point map made of their final depth and class evidence
//! ([`PointMap`]). No threads, no I/O.

mod appearance;
mod database;
mod keyframe;
mod point_map;
mod scale;

pub use appearance::{most_alike, Thumbnail};
pub use database::{KeyframeDatabase, StoredKeyframe};
pub use keyframe::{Keyframe, ParentEdge};
pub use point_map::{ExportOptions, KeyframeSurface, MapPoint, PointMap, RevisitOptions};
pub use scale::{relative_scale, ScaleMeasurement};

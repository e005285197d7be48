//! The running system (dissertation §5.3): a reader thread streams frames; the tracking thread
//! aligns each against the current keyframe and decides when a new one is needed; the
//! predictor worker runs the depth predictor on new keyframe images; the mapping thread fuses
//! each prediction with the previous keyframe's depth, refines the current keyframe by stereo
//! with every tracked frame and hands keyframes back; the graph thread takes each finished
//! keyframe into the pose graph and hands the optimised poses to tracking. Threads talk over
//! bounded crossbeam channels (the messages in [`messages`], the reports in [`events`]), data
//! flowing one way around the loop; `deterministic` runs them in lock-step.
//!
//! [`run`] is the facade: sequence and depth source in, per-frame poses and keyframes out.

mod config;
mod error;
pub mod events;
mod graph;
mod keyframe;
mod mapping;
pub mod messages;
mod motion;
mod pair;
mod predictor;
mod system;
mod track_frame;
mod tracking;

pub use cnnslam_map::Keyframe;
pub use config::{GraphConfig, KeyframeConfig, MappingConfig, SlamConfig, DEFAULT_CONFIG};
pub use error::SystemError;
pub use events::{
    EdgeKind, EdgeRecord, Event, FrameResult, GraphReport, KeyframeDepth, KeyframeDepthRecord,
    KeyframeRecord, KeyframeTiming, Refinement,
};
pub use graph::GraphSummary;
pub use keyframe::keyframe_score;
pub use system::{run, Mode, RunOptions, RunOutput, Timings};
pub use tracking::TrackingCounts;

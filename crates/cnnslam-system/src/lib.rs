//! The running system (dissertation §5.3): a reader thread streams frames; the tracking thread
//! aligns each against the current keyframe and decides when a new one is needed; the
//! predictor worker runs the depth predictor on new keyframe images; the mapping thread fuses
//! each prediction with the previous keyframe's depth, refines the current keyframe by stereo
//! with every tracked frame and hands keyframes back. Threads talk over bounded crossbeam
//! channels, data flowing one way around the loop; `deterministic` runs them in lock-step.
//!
//! [`run`] is the facade: sequence and depth source in, per-frame poses and keyframes out.

mod config;
mod error;
mod keyframe;
mod mapping;
mod motion;
mod predictor;
mod system;
mod track_frame;
mod tracking;

pub use config::{KeyframeConfig, MappingConfig, SlamConfig, DEFAULT_CONFIG};
pub use error::SystemError;
pub use keyframe::{keyframe_score, Keyframe, KeyframeDepth, KeyframeDepthRecord, KeyframeRecord};
pub use system::{
    run, Event, FrameResult, KeyframeTiming, Mode, Refinement, RunOptions, RunOutput, Timings,
};
pub use tracking::TrackingCounts;

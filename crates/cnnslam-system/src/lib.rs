//! The running system (dissertation §5.3): a reader thread streams frames, the tracking thread
//! aligns each against the current keyframe and decides when a new one is needed, and the
//! mapping thread builds keyframes (depth from a [`DepthSource`]) and hands them back. Threads
//! talk over bounded crossbeam channels; `deterministic` runs them in lock-step.
//!
//! [`run`] is the facade: sequence and depth source in, per-frame poses and keyframes out.

mod config;
mod depth_source;
mod error;
mod keyframe;
mod mapping;
mod motion;
mod system;
mod tracking;

pub use config::{KeyframeConfig, SlamConfig, DEFAULT_CONFIG};
pub use depth_source::{DepthSource, GroundTruthDepth};
pub use error::SystemError;
pub use keyframe::{keyframe_score, Keyframe, KeyframeRecord};
pub use system::{run, Event, FrameResult, RunOutput, Timings};

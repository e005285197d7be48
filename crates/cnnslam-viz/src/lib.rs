//! What a run shows while it runs and keeps afterwards: a live Rerun stream or `.rrd`
//! recording ([`RerunLog`]) and a Foxglove-ready MCAP file, fed from the system's events on a
//! sink thread of their own ([`Visualiser`]) so that a slow viewer never slows tracking.
//!
//! Data flows one way: the caller hands [`Visualiser`] frames and [`cnnslam_system::Event`]s,
//! the sink thread turns them into each [`Backend`]'s messages.

mod backend;
mod encode;
mod error;
mod foxglove;
mod mcap_log;
mod points;
mod rerun_layout;
mod rerun_log;
mod sink;
mod timeline;

pub use backend::{Backend, RunStart};
pub use error::VizError;
pub use mcap_log::McapLog;
pub use points::{keyframe_points, MapPoints, PointOptions};
pub use rerun_log::{RerunLog, RerunTarget, DEFAULT_CONNECT_URL, DEFAULT_PORT};
pub use sink::{SinkReport, SinkThread, Visualiser};
pub use timeline::TimeStamp;

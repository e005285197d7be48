//! `--rerun` and `--mcap` of `cnnslam run`: the live view and the recordings, fed on their own
//! sink thread (`cnnslam_viz`).

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use cnnslam_dataset::SequenceInfo;
use cnnslam_viz::{
    Backend, MapPoints, McapLog, PointOptions, RerunLog, RerunTarget, RunStart, SinkThread,
    Visualiser,
};

/// Live keyframe depth is reported every this many refinements while visualising.
pub const KEYFRAME_UPDATES: usize = 10;

#[derive(Args, Debug, Clone, Default)]
pub struct VizArgs {
    /// Rerun viewer output, repeatable: `spawn` (start a viewer), `connect[=URL]` (stream to a
    /// running one, default rerun+http://127.0.0.1:9876/proxy), `save=FILE.rrd` (a recording).
    #[arg(long, value_name = "TARGET")]
    pub rerun: Vec<RerunTarget>,
    /// Write the run for Foxglove: poses, transforms, calibration, map points and keyframe
    /// images in an MCAP file (refused if it exists).
    #[arg(long, value_name = "FILE.mcap")]
    pub mcap: Option<PathBuf>,
}

impl VizArgs {
    #[must_use]
    pub fn any(&self) -> bool {
        !self.rerun.is_empty() || self.mcap.is_some()
    }
}

/// Opens the outputs the flags ask for and starts the sink; `None` when none is asked for.
/// `wait`: lock-step runs wait for the sink instead of dropping frames.
pub fn start(
    args: &VizArgs,
    info: &SequenceInfo,
    ground_truth: Vec<(f64, cnnslam_core::Pose)>,
    wait: bool,
) -> Result<Option<(Visualiser, SinkThread)>> {
    if !args.any() {
        return Ok(None);
    }
    let mut backends: Vec<Box<dyn Backend>> = Vec::new();
    if !args.rerun.is_empty() {
        backends.push(Box::new(RerunLog::open(
            &args.rerun,
            PointOptions::default(),
        )?));
    }
    if let Some(path) = &args.mcap {
        backends.push(Box::new(McapLog::create(path, PointOptions::default())?));
    }
    let run = RunStart {
        name: info.root.display().to_string(),
        intrinsics: info.calibration.intrinsics,
        ground_truth,
    };
    Ok(Some(Visualiser::start(backends, &run, wait)?))
}

/// The run's map as the viewers draw it: the image colours, and the classes when labelled.
pub fn map_points(points: &[cnnslam_map::MapPoint]) -> MapPoints {
    let labelled = points.iter().any(|p| p.label != cnnslam_core::LABEL_NONE);
    MapPoints {
        positions: points.iter().map(|p| p.position).collect(),
        colors: points.iter().map(|p| p.colour).collect(),
        classes: labelled.then(|| points.iter().map(|p| p.label).collect()),
    }
}

/// The files the flags ask to write.
pub fn files(args: &VizArgs) -> Vec<&std::path::Path> {
    args.rerun
        .iter()
        .filter_map(|t| match t {
            RerunTarget::Save(p) => Some(p.as_path()),
            RerunTarget::Connect(_) | RerunTarget::Spawn => None,
        })
        .chain(args.mcap.as_deref())
        .collect()
}

/// The recordings written, for the run's last lines.
pub fn written(args: &VizArgs) -> Vec<String> {
    args.rerun
        .iter()
        .filter_map(|t| match t {
            RerunTarget::Save(p) => Some(format!("Rerun recording {}", p.display())),
            RerunTarget::Connect(_) | RerunTarget::Spawn => None,
        })
        .chain(args.mcap.iter().map(|p| format!("MCAP {}", p.display())))
        .collect()
}

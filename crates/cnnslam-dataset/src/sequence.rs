//! The `Sequence` abstraction: frames streamed from disk, one at a time, with the calibration
//! and whatever ground truth the dataset has.

use std::path::{Path, PathBuf};

use cnnslam_core::{Calibration, Frame, Pose, UndistortMap};

use crate::error::{DatasetError, Result};
use crate::images::{depth_to_metres, load_depth_raw, load_labels, load_rgb};

/// The dataset layouts cnnslam reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// TUM RGB-D: `rgb.txt`, `depth.txt`, `groundtruth.txt`.
    Tum,
    /// ICL-NUIM, TUM-compatible release: `associations.txt`, `*.gt.freiburg`.
    Icl,
    /// A folder of images plus a calibration file.
    Folder,
    /// A ROS 2 bag in MCAP (`cnnslam-bag`).
    RosBag,
}

impl Format {
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Tum => "TUM RGB-D",
            Self::Icl => "ICL-NUIM (TUM-compatible)",
            Self::Folder => "image folder",
            Self::RosBag => "ROS 2 bag (MCAP)",
        }
    }
}

/// What a sequence holds, for `cnnslam info` and for the pipeline's set-up.
#[derive(Clone, Debug)]
pub struct SequenceInfo {
    pub format: Format,
    pub root: PathBuf,
    pub frame_count: usize,
    /// From the first to the last frame, seconds.
    pub duration_secs: f64,
    /// The calibration of the frames as yielded (undistorted; ICL's negative fy made positive).
    pub calibration: Calibration,
    /// Where the calibration came from.
    pub calibration_source: String,
    /// The raw images' distortion, removed by the reader with a precomputed table.
    pub undistorting: bool,
    pub has_depth: bool,
    pub has_poses: bool,
    pub has_labels: bool,
    /// Frames that have each kind of ground truth.
    pub depth_frames: usize,
    pub pose_frames: usize,
    pub label_frames: usize,
    /// Notes about the data (for example ICL's axis convention).
    pub notes: Vec<String>,
}

/// A source of frames, in order. File datasets also allow random access (see
/// [`FileSequence::frame`]); streamed sources (bags) only this.
pub trait Sequence: Send {
    fn info(&self) -> &SequenceInfo;
    /// The next frame, `None` at the end.
    fn next_frame(&mut self) -> Option<Result<Frame>>;
    /// Ground-truth camera-to-world poses with their stamps (empty when there are none).
    fn ground_truth(&self) -> Vec<(f64, Pose)> {
        Vec::new()
    }
    /// Chooses which ground-truth images later frames carry (sources without them ignore it).
    fn set_load(&mut self, _load: Load) {}
}

/// Where one frame's files are.
#[derive(Clone, Debug)]
pub(crate) struct FrameFiles {
    pub timestamp: f64,
    pub rgb: PathBuf,
    pub depth: Option<PathBuf>,
    pub labels: Option<PathBuf>,
    pub pose: Option<Pose>,
}

/// A dataset on disk: an index of files, read frame by frame.
pub struct FileSequence {
    info: SequenceInfo,
    frames: Vec<FrameFiles>,
    undistort: Option<UndistortMap>,
    cursor: usize,
    /// Which ground-truth images [`FileSequence::frame`] loads.
    load: Load,
}

/// Which ground-truth images to read with each frame (colour is always read). Skipping what a
/// consumer does not need saves a PNG decode per frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Load {
    pub depth: bool,
    pub labels: bool,
}

impl Default for Load {
    fn default() -> Self {
        Self {
            depth: true,
            labels: true,
        }
    }
}

impl FileSequence {
    pub(crate) fn new(
        mut info: SequenceInfo,
        frames: Vec<FrameFiles>,
        raw: Calibration,
    ) -> Result<Self> {
        if frames.is_empty() {
            return Err(DatasetError::sequence(
                &info.root,
                "the sequence has no frames",
            ));
        }
        info.frame_count = frames.len();
        info.duration_secs = frames[frames.len() - 1].timestamp - frames[0].timestamp;
        info.depth_frames = frames.iter().filter(|f| f.depth.is_some()).count();
        info.pose_frames = frames.iter().filter(|f| f.pose.is_some()).count();
        info.label_frames = frames.iter().filter(|f| f.labels.is_some()).count();
        info.has_depth = info.depth_frames > 0;
        info.has_poses = info.pose_frames > 0;
        info.has_labels = info.label_frames > 0;
        let undistort = (!raw.distortion.is_none()).then(|| UndistortMap::new(&raw));
        info.undistorting = undistort.is_some();
        info.calibration = Calibration {
            distortion: cnnslam_core::Distortion::default(),
            ..info.calibration
        };
        Ok(Self {
            info,
            frames,
            undistort,
            cursor: 0,
            load: Load::default(),
        })
    }

    #[must_use]
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Timestamps of all frames.
    #[must_use]
    pub fn timestamps(&self) -> Vec<f64> {
        self.frames.iter().map(|f| f.timestamp).collect()
    }

    /// The name of every frame: its colour image's file name without extension, by which
    /// predictions are matched (`Frame::name`).
    #[must_use]
    pub fn names(&self) -> Vec<String> {
        self.frames.iter().map(|f| frame_name(&f.rgb)).collect()
    }

    /// The ground-truth poses associated with frames, with their frames' stamps.
    #[must_use]
    pub fn ground_truth(&self) -> Vec<(f64, Pose)> {
        self.frames
            .iter()
            .filter_map(|f| f.pose.map(|p| (f.timestamp, p)))
            .collect()
    }

    /// Chooses which ground-truth images later frames carry.
    pub fn set_load(&mut self, load: Load) {
        self.load = load;
    }

    /// Loads frame `index` from disk.
    pub fn frame(&self, index: usize) -> Result<Frame> {
        let files = self
            .frames
            .get(index)
            .ok_or(DatasetError::FrameOutOfRange {
                index,
                len: self.frames.len(),
            })?;
        let k = &self.info.calibration.intrinsics;
        let rgb = load_rgb(&files.rgb)?;
        check_size(&files.rgb, rgb.dimensions(), (k.width, k.height))?;
        let depth = match files.depth.as_ref().filter(|_| self.load.depth) {
            Some(p) => {
                let raw = load_depth_raw(p)?;
                check_size(p, raw.dimensions(), (k.width, k.height))?;
                let raw = match &self.undistort {
                    Some(map) => map.apply_nearest(&raw, image::Luma([0u16])),
                    None => raw,
                };
                Some(depth_to_metres(&raw, self.info.calibration.depth_scale))
            }
            None => None,
        };
        let labels = match files.labels.as_ref().filter(|_| self.load.labels) {
            Some(p) => {
                let l = load_labels(p)?;
                check_size(p, l.dimensions(), (k.width, k.height))?;
                Some(match &self.undistort {
                    Some(map) => map.apply_nearest(&l, image::Luma([cnnslam_core::LABEL_NONE])),
                    None => l,
                })
            }
            None => None,
        };
        let rgb = match &self.undistort {
            Some(map) => map.apply_bilinear(&rgb),
            None => rgb,
        };
        Ok(Frame {
            index,
            timestamp: files.timestamp,
            name: frame_name(&files.rgb),
            rgb,
            depth,
            labels,
            world_from_camera: files.pose,
        })
    }
}

/// A frame's name: its colour image's file name without extension.
#[must_use]
pub fn frame_name(rgb: &Path) -> String {
    rgb.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

fn check_size(path: &Path, found: (u32, u32), expected: (u32, u32)) -> Result<()> {
    if found == expected {
        Ok(())
    } else {
        Err(DatasetError::Image {
            path: path.to_owned(),
            message: format!(
                "image is {}×{}, but the calibration says {}×{}",
                found.0, found.1, expected.0, expected.1
            ),
        })
    }
}

impl Sequence for FileSequence {
    fn info(&self) -> &SequenceInfo {
        &self.info
    }

    fn next_frame(&mut self) -> Option<Result<Frame>> {
        if self.cursor >= self.frames.len() {
            return None;
        }
        self.cursor += 1;
        Some(self.frame(self.cursor - 1))
    }

    fn ground_truth(&self) -> Vec<(f64, Pose)> {
        FileSequence::ground_truth(self)
    }

    fn set_load(&mut self, load: Load) {
        FileSequence::set_load(self, load);
    }
}

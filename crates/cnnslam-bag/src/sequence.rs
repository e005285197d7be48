//! A ROS 2 bag as a [`Sequence`]: a first pass over the file finds the topics, the calibration,
//! every image's stamp and the ground-truth poses; frames are then decoded one by one from a
//! second, streaming pass.

use std::collections::{HashMap, HashSet, VecDeque};
use std::path::{Path, PathBuf};

use cnnslam_core::{associate, associate_nearest, Calibration, Frame, Pose, UndistortMap};
use cnnslam_dataset::{DatasetError, Format, Load, Sequence, SequenceInfo};
use nalgebra::{Quaternion, Translation3, UnitQuaternion};
use serde::Deserialize;

use crate::decode;
use crate::error::{BagError, BagProblem};
use crate::messages::{decode as cdr, CameraInfo, CompressedImage, Header, Image, PoseStamped};
use crate::reader::{scan, BagMessage, BagReader, TopicInfo};

const IMAGE: &str = "sensor_msgs/msg/Image";
const COMPRESSED: &str = "sensor_msgs/msg/CompressedImage";
const CAMERA_INFO: &str = "sensor_msgs/msg/CameraInfo";
const POSE: &str = "geometry_msgs/msg/PoseStamped";

/// Largest |Δt| between an image and its depth or ground-truth pose (TUM's association window).
const MAX_DT: f64 = 0.02;

/// Which topics make the sequence.
#[derive(Clone, Debug, Default)]
pub struct BagOptions {
    /// `sensor_msgs/msg/Image` or `CompressedImage`.
    pub image_topic: String,
    /// `sensor_msgs/msg/CameraInfo`; when omitted, the bag's only CameraInfo topic.
    pub camera_info_topic: Option<String>,
    /// Registered depth (`16UC1` mm or `32FC1` m), for `--depth gt`.
    pub depth_topic: Option<String>,
    /// Ground-truth camera-to-world poses (`geometry_msgs/msg/PoseStamped`).
    pub pose_topic: Option<String>,
    /// A calibration that overrides (or stands in for) the CameraInfo.
    pub calibration: Option<Calibration>,
}

/// Only the header of a stamped message (the rest is not decoded in the first pass).
#[derive(Deserialize)]
struct Stamped {
    header: Header,
}

/// A frame of the bag: its image message's place and what goes with it.
#[derive(Clone, Debug)]
struct FrameIndex {
    timestamp: f64,
    depth: Option<usize>,
    pose: Option<Pose>,
}

/// What the indexing pass keeps of the messages on the chosen topics.
#[derive(Default)]
struct Gathered {
    image_stamps: Vec<f64>,
    depth_stamps: Vec<f64>,
    poses: Vec<(f64, Pose)>,
    /// The first message of each CameraInfo topic, decoded (the one to use is chosen after).
    cameras: HashMap<String, Result<Calibration, BagError>>,
    /// The first message on a chosen topic that could not be decoded: reported only once the
    /// topics are known to be of the right types (a wrong type has the clearer error).
    error: Option<BagError>,
}

impl Gathered {
    fn take(&mut self, path: &Path, options: &BagOptions, m: &BagMessage) {
        let result = if m.topic == options.image_topic {
            stamp(path, m).map(|t| self.image_stamps.push(t))
        } else if Some(&m.topic) == options.depth_topic.as_ref() {
            stamp(path, m).map(|t| self.depth_stamps.push(t))
        } else if Some(&m.topic) == options.pose_topic.as_ref() {
            cdr::<PoseStamped>(&m.data)
                .map(|p| {
                    self.poses.push((stamp_seconds(&p.header, m), pose_of(&p)));
                })
                .map_err(|e| message_error(path, m, e))
        } else {
            if m.schema == CAMERA_INFO && !self.cameras.contains_key(&m.topic) {
                let camera = cdr::<CameraInfo>(&m.data)
                    .and_then(|c| decode::calibration(&c))
                    .map_err(|e| message_error(path, m, e));
                self.cameras.insert(m.topic.clone(), camera);
            }
            Ok(())
        };
        if let Err(e) = result {
            self.error.get_or_insert(e);
        }
    }
}

/// A ROS 2 bag read as a sequence.
pub struct BagSequence {
    info: SequenceInfo,
    path: PathBuf,
    options: BagOptions,
    frames: Vec<FrameIndex>,
    ground_truth: Vec<(f64, Pose)>,
    undistort: Option<UndistortMap>,
    load: Load,
    /// The second pass: messages in file order.
    stream: Option<BagReader>,
    next: usize,
    /// Images read but waiting for their depth, and depth read before its image.
    waiting: VecDeque<(usize, Frame)>,
    /// The last error was one image message's payload (its frame is lost, the stream goes on).
    bad_image: bool,
    depth_read: HashMap<usize, cnnslam_core::DepthImage>,
    /// The depth messages some frame is matched to.
    depth_used: HashSet<usize>,
}

fn message_error(path: &Path, m: &BagMessage, message: impl Into<String>) -> BagError {
    BagError::new(
        path,
        BagProblem::Message {
            topic: m.topic.clone(),
            index: m.index,
            message: message.into(),
        },
    )
}

fn stamp(path: &Path, m: &BagMessage) -> Result<f64, BagError> {
    let s: Stamped = cdr(&m.data).map_err(|e| message_error(path, m, e))?;
    Ok(stamp_seconds(&s.header, m))
}

/// A message's time: its header stamp, or the bag's log time where the stamp was left unset.
fn stamp_seconds(header: &Header, m: &BagMessage) -> f64 {
    #[expect(clippy::cast_precision_loss)]
    header.stamp.seconds().unwrap_or(m.log_time as f64 * 1e-9)
}

fn pose_of(p: &PoseStamped) -> Pose {
    let (t, q) = (p.pose.position, p.pose.orientation);
    Pose::from_parts(
        Translation3::new(t.x, t.y, t.z),
        UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z)),
    )
}

/// The topic named `name`, of one of `schemas`, or an error listing what the bag has.
fn find_topic<'a>(
    path: &Path,
    topics: &'a [TopicInfo],
    name: &str,
    schemas: &[&str],
    flag: &str,
) -> Result<&'a TopicInfo, BagError> {
    let listing = || {
        topics
            .iter()
            .map(|t| format!("{} ({}, {} messages)", t.topic, t.schema, t.messages))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let topic = topics.iter().find(|t| t.topic == name).ok_or_else(|| {
        BagError::topics(
            path,
            format!("{flag} {name}: no such topic; the bag has {}", listing()),
        )
    })?;
    if !schemas.contains(&topic.schema.as_str()) || topic.encoding != "cdr" {
        return Err(BagError::topics(
            path,
            format!(
                "{flag} {name}: the topic carries {} ({}), expected {} (cdr)",
                topic.schema,
                topic.encoding,
                schemas.join(" or ")
            ),
        ));
    }
    Ok(topic)
}

impl BagSequence {
    /// Reads the bag once to index it (topics, stamps, calibration, ground truth); frames are
    /// decoded later, from a second pass.
    pub fn open(path: &Path, options: BagOptions) -> Result<Self, BagError> {
        let mut found = Gathered::default();
        let topics = scan(path, |m| found.take(path, &options, m))?;
        let image = find_topic(
            path,
            &topics,
            &options.image_topic,
            &[IMAGE, COMPRESSED],
            "--image-topic",
        )?;
        let info_topic = match &options.camera_info_topic {
            Some(t) => Some(find_topic(
                path,
                &topics,
                t,
                &[CAMERA_INFO],
                "--camera-info-topic",
            )?),
            None => {
                let all: Vec<&TopicInfo> =
                    topics.iter().filter(|t| t.schema == CAMERA_INFO).collect();
                if all.len() > 1 && options.calibration.is_none() {
                    let names: Vec<&str> = all.iter().map(|t| t.topic.as_str()).collect();
                    return Err(BagError::topics(
                        path,
                        format!(
                            "several CameraInfo topics ({}); choose one with --camera-info-topic",
                            names.join(", ")
                        ),
                    ));
                }
                all.first().copied()
            }
        };
        if let Some(t) = &options.depth_topic {
            find_topic(path, &topics, t, &[IMAGE], "--depth-topic")?;
        }
        if let Some(t) = &options.pose_topic {
            find_topic(path, &topics, t, &[POSE], "--pose-topic")?;
        }
        let (image_topic, info_name) = (image.topic.clone(), info_topic.map(|t| t.topic.clone()));

        // The topics are right; now what could not be decoded on them.
        if let Some(e) = found.error {
            return Err(e);
        }
        let camera = info_name
            .as_ref()
            .and_then(|t| found.cameras.remove(t))
            .transpose()?;
        let Gathered {
            image_stamps,
            depth_stamps,
            mut poses,
            ..
        } = found;
        let (raw, source) = match (&options.calibration, camera, &info_name) {
            (Some(c), _, _) => (*c, "--calib".to_owned()),
            (None, Some(c), Some(t)) => (c, format!("topic {t}")),
            _ => {
                return Err(BagError::topics(
                    path,
                    "no CameraInfo message in the bag: give --camera-info-topic or --calib",
                ))
            }
        };
        poses.sort_by(|a, b| a.0.total_cmp(&b.0));
        let frames = index_frames(&image_stamps, &depth_stamps, &poses);
        if frames.is_empty() {
            return Err(BagError::topics(
                path,
                format!("{image_topic} has no messages"),
            ));
        }
        let undistort = (!raw.distortion.is_none()).then(|| UndistortMap::new(&raw));
        let depth_used = frames.iter().filter_map(|f| f.depth).collect();
        let count = |f: fn(&FrameIndex) -> bool| frames.iter().filter(|x| f(x)).count();
        let (depth_frames, pose_frames) =
            (count(|f| f.depth.is_some()), count(|f| f.pose.is_some()));
        let info = SequenceInfo {
            format: Format::RosBag,
            root: path.to_owned(),
            frame_count: frames.len(),
            duration_secs: frames[frames.len() - 1].timestamp - frames[0].timestamp,
            calibration: Calibration {
                distortion: cnnslam_core::Distortion::default(),
                ..raw
            },
            calibration_source: source,
            undistorting: undistort.is_some(),
            has_depth: depth_frames > 0,
            has_poses: pose_frames > 0,
            has_labels: false,
            depth_frames,
            pose_frames,
            label_frames: 0,
            notes: vec![format!("images from {image_topic}")],
        };
        Ok(Self {
            info,
            path: path.to_owned(),
            options,
            frames,
            ground_truth: poses,
            undistort,
            load: Load::default(),
            stream: None,
            next: 0,
            waiting: VecDeque::new(),
            bad_image: false,
            depth_read: HashMap::new(),
            depth_used,
        })
    }

    /// The stamps of the frames, in the order they come.
    #[must_use]
    pub fn timestamps(&self) -> Vec<f64> {
        self.frames.iter().map(|f| f.timestamp).collect()
    }

    /// Decodes the next image (and depth) messages until frame `self.next` is complete.
    fn read_frame(&mut self) -> Result<Option<Frame>, BagError> {
        if self.stream.is_none() {
            self.stream = Some(BagReader::open(&self.path)?);
        }
        loop {
            if let Some((index, _)) = self.waiting.front() {
                let wanted = self.frames[*index].depth.filter(|_| self.load.depth);
                let ready = wanted.is_none_or(|d| self.depth_read.contains_key(&d));
                if ready {
                    let Some((index, mut frame)) = self.waiting.pop_front() else {
                        continue;
                    };
                    frame.depth = wanted.and_then(|d| self.depth_read.remove(&d));
                    self.next = index + 1;
                    return Ok(Some(frame));
                }
            }
            let Some(stream) = self.stream.as_mut() else {
                return Ok(None);
            };
            let Some(m) = stream.next_message() else {
                // The end: frames whose depth never came go without it.
                return Ok(self.waiting.pop_front().map(|(i, f)| {
                    self.next = i + 1;
                    f
                }));
            };
            let m = m?;
            if m.topic == self.options.image_topic {
                let index = m.index;
                let rgb = self.decode_colour(&m).inspect_err(|_| {
                    self.bad_image = true;
                    self.next = self.next.max(index + 1);
                })?;
                // A message the first pass did not index (its stamp could not be read) has
                // no frame: a bad image, like one that does not decode.
                let Some(f) = self.frames.get(index) else {
                    self.bad_image = true;
                    self.next = self.next.max(index + 1);
                    return Err(message_error(
                        &self.path,
                        &m,
                        "not indexed when the bag was opened (no readable stamp)",
                    ));
                };
                let frame = Frame {
                    index,
                    timestamp: f.timestamp,
                    name: format!("{:.6}", f.timestamp),
                    rgb,
                    depth: None,
                    labels: None,
                    world_from_camera: f.pose,
                };
                self.waiting.push_back((index, frame));
            } else if self.load.depth
                && Some(&m.topic) == self.options.depth_topic.as_ref()
                && self.depth_used.contains(&m.index)
            {
                let msg: Image = cdr(&m.data).map_err(|e| message_error(&self.path, &m, e))?;
                let d = decode::depth(&msg).map_err(|e| message_error(&self.path, &m, e))?;
                self.check_size(&m, d.dimensions())?;
                let d = match &self.undistort {
                    Some(map) => map.apply_nearest(&d, image::Luma([0.0])),
                    None => d,
                };
                self.depth_read.insert(m.index, d);
            }
        }
    }

    fn decode_colour(&self, m: &BagMessage) -> Result<image::RgbImage, BagError> {
        let rgb = if m.schema == COMPRESSED {
            let msg: CompressedImage = cdr(&m.data).map_err(|e| message_error(&self.path, m, e))?;
            decode::compressed_colour(&msg)
        } else {
            let msg: Image = cdr(&m.data).map_err(|e| message_error(&self.path, m, e))?;
            decode::colour(&msg)
        }
        .map_err(|e| message_error(&self.path, m, e))?;
        self.check_size(m, rgb.dimensions())?;
        Ok(match &self.undistort {
            Some(map) => map.apply_bilinear(&rgb),
            None => rgb,
        })
    }

    fn check_size(&self, m: &BagMessage, found: (u32, u32)) -> Result<(), BagError> {
        let k = &self.info.calibration.intrinsics;
        if found == (k.width, k.height) {
            return Ok(());
        }
        Err(message_error(
            &self.path,
            m,
            format!(
                "{}×{} image, but the calibration ({}) is {}×{}",
                found.0, found.1, self.info.calibration_source, k.width, k.height
            ),
        ))
    }
}

/// Each image with its depth (closest stamp within [`MAX_DT`], each depth used once) and its
/// ground-truth pose (nearest stamp within [`MAX_DT`]).
fn index_frames(images: &[f64], depths: &[f64], poses: &[(f64, Pose)]) -> Vec<FrameIndex> {
    let mut frames: Vec<FrameIndex> = images
        .iter()
        .map(|&timestamp| FrameIndex {
            timestamp,
            depth: None,
            pose: None,
        })
        .collect();
    for m in associate(images, depths, MAX_DT, 0.0) {
        frames[m.first].depth = Some(m.second);
    }
    let stamps: Vec<f64> = poses.iter().map(|p| p.0).collect();
    for m in associate_nearest(&stamps, images, MAX_DT, 0.0) {
        frames[m.second].pose = Some(poses[m.first].1);
    }
    frames
}

impl Sequence for BagSequence {
    fn info(&self) -> &SequenceInfo {
        &self.info
    }

    fn next_frame(&mut self) -> Option<cnnslam_dataset::Result<Frame>> {
        if self.next >= self.frames.len() && self.waiting.is_empty() {
            return None;
        }
        match self.read_frame() {
            Ok(f) => f.map(Ok),
            Err(e) => {
                // A corrupt image payload costs its frame (the reader may skip it); anything
                // else (a corrupt record, a bad depth image) ends the stream.
                if !std::mem::take(&mut self.bad_image) {
                    self.next = self.frames.len();
                    self.waiting.clear();
                }
                Some(Err(DatasetError::from(e)))
            }
        }
    }

    /// The ground-truth poses of the pose topic (all of them, not only those matched to frames).
    fn ground_truth(&self) -> Vec<(f64, Pose)> {
        self.ground_truth.clone()
    }

    fn set_load(&mut self, load: Load) {
        self.load = load;
    }
}

impl From<BagError> for DatasetError {
    fn from(e: BagError) -> Self {
        DatasetError::Sequence {
            path: e.path,
            message: e.problem.to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn images_get_the_nearest_depth_and_pose_within_the_window() {
        let images = [0.0, 0.033, 0.066, 0.1];
        let depths = [0.001, 0.035, 0.2];
        let poses: Vec<(f64, Pose)> = [0.005, 0.06, 0.5]
            .iter()
            .map(|&t| (t, Pose::translation(t, 0.0, 0.0)))
            .collect();
        let f = index_frames(&images, &depths, &poses);
        assert_eq!(
            f.iter().map(|f| f.depth).collect::<Vec<_>>(),
            vec![Some(0), Some(1), None, None]
        );
        let xs: Vec<Option<f64>> = f.iter().map(|f| f.pose.map(|p| p.translation.x)).collect();
        assert_eq!(xs, vec![Some(0.005), None, Some(0.06), None]);
    }
}

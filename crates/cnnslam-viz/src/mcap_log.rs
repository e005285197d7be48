//! The run as a Foxglove-ready MCAP file: camera poses (`foxglove.PoseInFrame` on
//! `/camera/pose`, `foxglove.FrameTransform` on `/tf`), the calibration
//! (`foxglove.CameraCalibration` on `/camera/calibration`), each keyframe's final map points
//! (`foxglove.PointCloud` on `/map`, in the keyframe's frame `keyframe_N`, with RGBA and class
//! fields) and its image (`foxglove.CompressedImage` on `/keyframe/image`), and at the end the
//! run's fused semantic map (`foxglove.PointCloud` on `/map/fused`, in `world`). JSON messages with
//! their JSON schemas, in LZ4-compressed chunks with message and chunk indexes and statistics.
//!
//! As in the Rerun layout, points stay in their keyframe's frame: a new `/tf` message for
//! `world → keyframe_N` (the pose graph moving a keyframe) moves them.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use base64::Engine as _;
use cnnslam_core::{Intrinsics, Pose};
use cnnslam_system::{Event, FrameResult, GraphReport, KeyframeDepth, KeyframeRecord};
use image::RgbImage;
use mcap::records::MessageHeader;
use serde_json::{json, Value};

use crate::backend::{Backend, RunStart};
use crate::encode::jpeg;
use crate::error::VizError;
use crate::foxglove::{schema, time, FLOAT32, UINT8};
use crate::points::{keyframe_points, MapPoints, PointOptions};

/// Bytes per map point: x, y, z (f32), red, green, blue, alpha, class (u8).
const POINT_STRIDE: usize = 17;

/// The topics, each with the Foxglove type it carries.
const TOPICS: [(&str, &str); 6] = [
    ("/camera/pose", "foxglove.PoseInFrame"),
    ("/tf", "foxglove.FrameTransform"),
    ("/camera/calibration", "foxglove.CameraCalibration"),
    ("/map", "foxglove.PointCloud"),
    ("/map/fused", "foxglove.PointCloud"),
    ("/keyframe/image", "foxglove.CompressedImage"),
];

/// The MCAP backend.
pub struct McapLog {
    path: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    channels: BTreeMap<&'static str, u16>,
    sequence: u32,
    intrinsics: Option<Intrinsics>,
    /// Whether the calibration went out (with the first frame).
    calibration_written: bool,
    points: PointOptions,
    /// The last frame's timestamp (when a pose-graph update is stamped).
    last_time: f64,
}

impl McapLog {
    /// Creates `path` (never overwriting a file that exists), written under a temporary name
    /// until [`Backend::finish`].
    pub fn create(path: &Path, points: PointOptions) -> Result<Self, VizError> {
        if path.exists() {
            return Err(VizError::File {
                path: path.display().to_string(),
                message: "exists already; choose a new file (nothing was overwritten)".into(),
            });
        }
        let file = File::create_new(cnnslam_dataset::partial_name(path))
            .map_err(|e| file_error(path, &e))?;
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Lz4))
            .profile("")
            .library(concat!("cnnslam ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|e| file_error(path, &e))?;
        Ok(Self {
            path: path.to_owned(),
            writer: Some(writer),
            channels: BTreeMap::new(),
            sequence: 0,
            intrinsics: None,
            calibration_written: false,
            points,
            last_time: 0.0,
        })
    }

    fn write(&mut self, topic: &str, seconds: f64, message: &Value) -> Result<(), VizError> {
        let (Some(writer), Some(&channel_id)) = (self.writer.as_mut(), self.channels.get(topic))
        else {
            return Ok(());
        };
        let (sec, nsec) = crate::foxglove::split_seconds(seconds);
        let nanos = sec * 1_000_000_000 + u64::from(nsec);
        self.sequence += 1;
        let header = MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: nanos,
            publish_time: nanos,
        };
        let data = serde_json::to_vec(message).map_err(|e| file_error(&self.path, &e))?;
        writer
            .write_to_known_channel(&header, &data)
            .map_err(|e| file_error(&self.path, &e))
    }

    fn frame(&mut self, f: &FrameResult) -> Result<(), VizError> {
        self.last_time = f.timestamp;
        if !self.calibration_written {
            self.calibration_written = true;
            if let Some(k) = self.intrinsics {
                self.write(
                    "/camera/calibration",
                    f.timestamp,
                    &calibration(&k, f.timestamp),
                )?;
            }
        }
        // A lost frame has no pose to send.
        if f.lost {
            return Ok(());
        }
        let pose_msg = json!({
            "timestamp": time(f.timestamp), "frame_id": "world", "pose": pose(&f.world_from_camera),
        });
        self.write("/camera/pose", f.timestamp, &pose_msg)?;
        let tf = frame_transform(f.timestamp, "camera", &f.world_from_camera);
        self.write("/tf", f.timestamp, &tf)
    }

    fn keyframe(&mut self, k: &KeyframeRecord) -> Result<(), VizError> {
        let tf = frame_transform(k.timestamp, &keyframe_frame(k.id), &k.world_from_keyframe);
        self.write("/tf", k.timestamp, &tf)
    }

    /// The pose graph moved the keyframes: a new transform for each keyframe's frame moves
    /// its points in the viewer.
    fn graph(&mut self, g: &GraphReport) -> Result<(), VizError> {
        let t = self.last_time;
        for &(id, pose) in &g.poses {
            self.write("/tf", t, &frame_transform(t, &keyframe_frame(id), &pose))?;
        }
        Ok(())
    }

    fn keyframe_depth(&mut self, d: &KeyframeDepth) -> Result<(), VizError> {
        let Some(intrinsics) = self.intrinsics else {
            return Ok(());
        };
        let t = d.frame_timestamp;
        let frame = keyframe_frame(d.id);
        let points = keyframe_points(d, &intrinsics, &self.points);
        let cloud = point_cloud(&points, t, &frame);
        self.write("/map", t, &cloud)?;
        let engine = base64::engine::general_purpose::STANDARD;
        let image = json!({
            "timestamp": time(t), "frame_id": frame, "format": "jpeg",
            "data": engine.encode(jpeg(&d.rgb)?),
        });
        self.write("/keyframe/image", t, &image)
    }
}

impl Backend for McapLog {
    fn start(&mut self, run: &RunStart) -> Result<(), VizError> {
        self.intrinsics = Some(run.intrinsics);
        let Some(writer) = self.writer.as_mut() else {
            return Ok(());
        };
        for (topic, type_name) in TOPICS {
            let schema_text = schema(type_name).map(|s| s.to_string()).unwrap_or_default();
            let schema_id = writer
                .add_schema(type_name, "jsonschema", schema_text.as_bytes())
                .map_err(|e| file_error(&self.path, &e))?;
            let channel = writer
                .add_channel(schema_id, topic, "json", &BTreeMap::new())
                .map_err(|e| file_error(&self.path, &e))?;
            self.channels.insert(topic, channel);
        }
        let metadata = mcap::records::Metadata {
            name: "cnnslam".into(),
            metadata: BTreeMap::from([("dataset".to_owned(), run.name.clone())]),
        };
        writer
            .write_metadata(&metadata)
            .map_err(|e| file_error(&self.path, &e))
    }

    fn image(&mut self, _: usize, _: f64, _: &Arc<RgbImage>) -> Result<(), VizError> {
        // Only keyframe images go into the file (every frame's would dwarf the rest).
        Ok(())
    }

    fn event(&mut self, event: &Event) -> Result<(), VizError> {
        match event {
            Event::Frame(f) => self.frame(f),
            Event::Keyframe(k) => self.keyframe(k),
            Event::KeyframeDepth(d) => self.keyframe_depth(d),
            Event::Graph(g) => self.graph(g),
            Event::KeyframeUpdate(_) | Event::Refinement(_) | Event::KeyframeTiming(_) => Ok(()),
        }
    }

    fn map(&mut self, map: &MapPoints) -> Result<(), VizError> {
        let cloud = point_cloud(map, self.last_time, "world");
        self.write("/map/fused", self.last_time, &cloud)
    }

    fn finish(&mut self) -> Result<(), VizError> {
        if let Some(mut writer) = self.writer.take() {
            writer.finish().map_err(|e| file_error(&self.path, &e))?;
            // The buffered file is flushed and closed with the writer.
            drop(writer);
            std::fs::rename(cnnslam_dataset::partial_name(&self.path), &self.path)
                .map_err(|e| file_error(&self.path, &e))?;
        }
        Ok(())
    }
}

fn file_error(path: &Path, e: &dyn std::fmt::Display) -> VizError {
    VizError::File {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

fn keyframe_frame(id: usize) -> String {
    format!("keyframe_{id}")
}

/// `p`'s translation as a `foxglove.Vector3` and rotation as a `foxglove.Quaternion`.
fn translation_rotation(p: &Pose) -> (Value, Value) {
    let (t, q) = (p.translation.vector, p.rotation.coords);
    (
        json!({ "x": t.x, "y": t.y, "z": t.z }),
        json!({ "x": q.x, "y": q.y, "z": q.z, "w": q.w }),
    )
}

fn pose(p: &Pose) -> Value {
    let (position, orientation) = translation_rotation(p);
    json!({ "position": position, "orientation": orientation })
}

/// `world → child` at `p` (`world_from_child`).
fn frame_transform(seconds: f64, child: &str, p: &Pose) -> Value {
    let (translation, rotation) = translation_rotation(p);
    json!({
        "timestamp": time(seconds), "parent_frame_id": "world", "child_frame_id": child,
        "translation": translation, "rotation": rotation,
    })
}

/// The pinhole of undistorted images: `D` zero, `R` identity, `P = [K | 0]`.
fn calibration(k: &Intrinsics, seconds: f64) -> Value {
    json!({
        "timestamp": time(seconds), "frame_id": "camera",
        "width": k.width, "height": k.height, "distortion_model": "plumb_bob",
        "D": [0.0, 0.0, 0.0, 0.0, 0.0],
        "K": [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
        "R": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        "P": [k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    })
}

/// `points` as a `foxglove.PointCloud` in `frame`.
fn point_cloud(points: &MapPoints, seconds: f64, frame: &str) -> Value {
    let mut data = Vec::with_capacity(points.positions.len() * POINT_STRIDE);
    for (i, (p, c)) in points.positions.iter().zip(&points.colors).enumerate() {
        for v in p {
            data.extend_from_slice(&v.to_le_bytes());
        }
        data.extend_from_slice(&[c[0], c[1], c[2], 255]);
        data.push(
            points
                .classes
                .as_ref()
                .map_or(cnnslam_core::LABEL_NONE, |classes| classes[i]),
        );
    }
    let field = |name: &str, offset: usize, kind: u8| json!({ "name": name, "offset": offset, "type": kind });
    json!({
        "timestamp": time(seconds), "frame_id": frame, "pose": pose(&Pose::identity()),
        "point_stride": POINT_STRIDE,
        "fields": [
            field("x", 0, FLOAT32), field("y", 4, FLOAT32), field("z", 8, FLOAT32),
            field("red", 12, UINT8), field("green", 13, UINT8), field("blue", 14, UINT8),
            field("alpha", 15, UINT8), field("class", 16, UINT8),
        ],
        "data": base64::engine::general_purpose::STANDARD.encode(data),
    })
}

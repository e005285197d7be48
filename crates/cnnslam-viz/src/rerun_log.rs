//! The run in the Rerun viewer: a live stream (spawned or running viewer) and/or an `.rrd`
//! recording. Entity layout (world = the first camera's frame, right-handed, y down):
//!
//! | entity | what |
//! |---|---|
//! | `world/camera`, `…/image` | tracked pose (`Transform3D`), `Pinhole`, the frame's RGB |
//! | `world/keyframe`, `…/image`, `…/image/depth`, `…/image/segmentation` | the current keyframe at half resolution: pose, RGB, depth (mm), classes |
//! | `keyframe/uncertainty` | its depth's standard deviation (mm), 2D only |
//! | `world/trajectory/estimated`, `…/ground_truth` | the paths (`LineStrips3D`); ground truth aligned to the estimate by SE(3) |
//! | `world/keyframes/kf_NNNN`, `…/frustum`, `…/points`, `…/classes` | each keyframe's pose, frustum and final map points, by colour and by class |
//! | `plots/tracking/*`, `plots/time/*`, `plots/ate/running_m` | scalars |
//!
//! Map points are logged in their keyframe's frame under its transform: when the pose graph
//! moves a keyframe, re-logging its `Transform3D` ([`RerunLog::move_keyframe`]) moves its
//! points.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use cnnslam_core::{Intrinsics, Pose, SemanticClass};
use cnnslam_eval::{ate, AteOptions};
use cnnslam_system::{EdgeKind, Event, FrameResult, GraphReport, KeyframeDepth, KeyframeRecord};
use image::RgbImage;
use re_sdk::sink::LogSink;
use re_sdk::{RecordingStream, RecordingStreamBuilder};
use re_sdk_types::archetypes::{
    AnnotationContext, DepthImage, EncodedImage, LineStrips3D, Pinhole, Points3D, Scalars,
    SegmentationImage, Transform3D, ViewCoordinates,
};
use re_sdk_types::components::{Color, ImageFormat, MediaType};
use re_sdk_types::datatypes::{ChannelDatatype, Quaternion, Rgba32};

use crate::backend::{Backend, RunStart};
use crate::encode::{depth_mm_bytes, jpeg, subsample, DEPTH_UNITS_PER_METRE};
use crate::error::VizError;
use crate::points::{keyframe_points, MapPoints, PointOptions};
use crate::timeline::TimeStamp;

/// Where a running viewer listens by default.
pub const DEFAULT_CONNECT_URL: &str = re_sdk::DEFAULT_CONNECT_URL;

/// The port of [`DEFAULT_CONNECT_URL`] (on 127.0.0.1).
pub const DEFAULT_PORT: u16 = re_sdk::DEFAULT_SERVER_PORT;

/// How long closing waits for a viewer to take what is still queued.
const FLUSH_TIMEOUT: Duration = Duration::from_secs(10);

/// Distance of the drawn image plane of keyframe frustums (m).
const FRUSTUM_DEPTH: f32 = 0.1;

/// The current keyframe is shown at 1/2 resolution (a live view; the full maps are in the run
/// folder and in the final map points).
const KEYFRAME_VIEW_STEP: usize = 2;

/// The path is re-logged whole, at most about this many times per run.
const PATH_UPDATES: usize = 200;

/// Where the stream goes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RerunTarget {
    /// Start a viewer (`rerun` on the PATH) and stream to it.
    Spawn,
    /// Stream to a running viewer (`rerun+http://HOST:PORT/proxy`).
    Connect(String),
    /// Write an `.rrd` recording (refused if the file exists).
    Save(PathBuf),
}

impl std::str::FromStr for RerunTarget {
    type Err = String;

    /// `spawn`, `connect`, `connect=URL`, `save=FILE.rrd`.
    fn from_str(s: &str) -> Result<Self, String> {
        match s.split_once('=') {
            None if s == "spawn" => Ok(Self::Spawn),
            None if s == "connect" => Ok(Self::Connect(DEFAULT_CONNECT_URL.to_owned())),
            Some(("connect", url)) if !url.is_empty() => Ok(Self::Connect(url.to_owned())),
            Some(("save", path)) if !path.is_empty() => Ok(Self::Save(PathBuf::from(path))),
            _ => Err(format!(
                "`{s}`: expected `spawn`, `connect`, `connect=URL` or `save=FILE.rrd`"
            )),
        }
    }
}

/// The Rerun backend.
pub struct RerunLog {
    rec: RecordingStream,
    intrinsics: Option<Intrinsics>,
    ground_truth: Vec<(f64, Pose)>,
    /// Timestamp and pose of every frame so far, by index.
    /// (none for a lost frame)
    estimated: Vec<Option<(f64, Pose)>>,
    path_logged: usize,
    ate_logged: usize,
    keyframe_poses: BTreeMap<usize, Pose>,
    /// The pose graph's loop edges so far (keyframe ids).
    loops: Vec<(usize, usize)>,
    /// The keyframe whose image and classes `world/keyframe` shows.
    shown_keyframe: Option<usize>,
    /// The `.rrd` files (then a failed flush is an error, not a warning), written under
    /// temporary names until `finish`.
    saves: Vec<std::path::PathBuf>,
    points: PointOptions,
}

impl RerunLog {
    /// Opens every target (a viewer is spawned, connected to, files are created) under one
    /// recording named `application_id`.
    pub fn open(targets: &[RerunTarget], points: PointOptions) -> Result<Self, VizError> {
        let mut sinks: Vec<Box<dyn LogSink>> = Vec::new();
        for target in targets {
            sinks.push(open_sink(target)?);
        }
        let rec = RecordingStreamBuilder::new("cnnslam")
            .with_blueprint(crate::rerun_layout::run_layout())
            .set_sinks(sinks)
            .map_err(|e| VizError::rerun("recording", e))?;
        Ok(Self {
            rec,
            intrinsics: None,
            ground_truth: Vec::new(),
            estimated: Vec::new(),
            path_logged: 0,
            ate_logged: 0,
            keyframe_poses: BTreeMap::new(),
            loops: Vec::new(),
            shown_keyframe: None,
            saves: targets
                .iter()
                .filter_map(|t| match t {
                    RerunTarget::Save(path) => Some(path.clone()),
                    RerunTarget::Connect(_) | RerunTarget::Spawn => None,
                })
                .collect(),
            points,
        })
    }

    fn set_time(&self, frame: usize, timestamp: f64) {
        #[expect(clippy::cast_possible_wrap)]
        self.rec.set_time_sequence("frame", frame as i64);
        match TimeStamp::classify(timestamp) {
            TimeStamp::SinceEpoch(s) => self.rec.set_timestamp_secs_since_epoch("time", s),
            TimeStamp::Relative(s) => self.rec.set_duration_secs("time", s),
        }
    }

    /// The last frame with a pose, and its timestamp.
    fn last_frame(&self) -> Option<(usize, f64)> {
        self.estimated
            .iter()
            .enumerate()
            .rev()
            .find_map(|(i, e)| Some((i, e.as_ref()?.0)))
    }

    /// Re-logs keyframe `id` at a new pose (its frustum and points follow).
    pub fn move_keyframe(&mut self, id: usize, world_from_keyframe: Pose) -> Result<(), VizError> {
        self.keyframe_poses.insert(id, world_from_keyframe);
        self.log(&keyframe_path(id), &transform(&world_from_keyframe))
    }

    fn log(&self, path: &str, what: &impl re_sdk::AsComponents) -> Result<(), VizError> {
        self.rec
            .log(path, what)
            .map_err(|e| VizError::rerun(path, e))
    }

    fn scalar(&self, path: &str, value: f64) -> Result<(), VizError> {
        self.log(path, &Scalars::new([value]))
    }

    fn frame(&mut self, f: &FrameResult) -> Result<(), VizError> {
        self.set_time(f.index, f.timestamp);
        if self.estimated.len() <= f.index {
            self.estimated.resize(f.index + 1, None);
        }
        // A lost frame has no pose to show.
        if !f.lost {
            self.estimated[f.index] = Some((f.timestamp, f.world_from_camera));
            self.log("world/camera", &transform(&f.world_from_camera))?;
        }
        self.scalar("plots/tracking/residual", f.residual)?;
        self.scalar("plots/tracking/good_ratio", f.good_ratio)?;
        self.scalar("plots/tracking/good_share", f.good_share)?;
        self.scalar("plots/tracking/usage", f.usage)?;
        self.scalar("plots/time/tracking_ms", 1e3 * f.track_secs)?;
        let n = self.estimated.len();
        if n >= self.path_logged + (n / PATH_UPDATES).max(1) {
            self.log_path()?;
        }
        if !self.ground_truth.is_empty() && n >= self.ate_logged + (n / 50).max(10) {
            self.log_ate()?;
        }
        Ok(())
    }

    fn log_path(&mut self) -> Result<(), VizError> {
        self.path_logged = self.estimated.len();
        let strip: Vec<[f32; 3]> = self
            .estimated
            .iter()
            .flatten()
            .map(|(_, p)| position(p))
            .collect();
        self.log(
            "world/trajectory/estimated",
            &LineStrips3D::new([strip]).with_colors([Color::from_rgb(230, 60, 60)]),
        )
    }

    /// The running ATE (SE(3)) and the ground truth aligned to the estimate so far.
    fn log_ate(&mut self) -> Result<(), VizError> {
        self.ate_logged = self.estimated.len();
        let estimated: Vec<(f64, Pose)> = self.estimated.iter().flatten().copied().collect();
        let Ok(result) = ate(&self.ground_truth, &estimated, &AteOptions::default()) else {
            return Ok(());
        };
        self.scalar("plots/ate/running_m", result.stats.rmse)?;
        // The alignment maps the estimate onto the truth; the truth is drawn in the estimate's
        // frame with its inverse.
        let t = &result.transform;
        let strip: Vec<[f32; 3]> = self
            .ground_truth
            .iter()
            .map(|(_, p)| {
                let x = t.rotation.transpose() * (p.translation.vector - t.translation) / t.scale;
                to_f32(&x)
            })
            .collect();
        self.log(
            "world/trajectory/ground_truth",
            &LineStrips3D::new([strip]).with_colors([Color::from_rgb(60, 200, 90)]),
        )
    }

    fn keyframe(&mut self, k: &KeyframeRecord) -> Result<(), VizError> {
        self.set_time(k.frame_index, k.timestamp);
        self.move_keyframe(k.id, k.world_from_keyframe)?;
        if let Some(intrinsics) = self.intrinsics {
            self.log(
                &format!("{}/frustum", keyframe_path(k.id)),
                &pinhole(&intrinsics).with_image_plane_distance(FRUSTUM_DEPTH),
            )?;
        }
        Ok(())
    }

    /// The current keyframe's image, depth, uncertainty and classes.
    fn keyframe_depth(&mut self, d: &KeyframeDepth) -> Result<(), VizError> {
        self.set_time(d.frame_index, d.frame_timestamp);
        let pose = self
            .keyframe_poses
            .get(&d.id)
            .copied()
            .unwrap_or(d.world_from_keyframe);
        let (w, h) = (
            d.width.div_ceil(KEYFRAME_VIEW_STEP),
            d.height.div_ceil(KEYFRAME_VIEW_STEP),
        );
        #[expect(clippy::cast_possible_truncation)]
        let size = [w as u32, h as u32];
        let small = |v: &[f32]| subsample(v, d.width, d.height, KEYFRAME_VIEW_STEP);
        self.log(
            "world/keyframe/image/depth",
            &depth_image(&small(&d.depth), size),
        )?;
        self.log("keyframe/uncertainty", &depth_image(&small(&d.sigma), size))?;
        if self.shown_keyframe == Some(d.id) {
            return Ok(());
        }
        // Image and classes are the keyframe's own: once per keyframe.
        self.shown_keyframe = Some(d.id);
        self.log("world/keyframe", &transform(&pose))?;
        let rgb = image::imageops::resize(
            d.rgb.as_ref(),
            size[0],
            size[1],
            image::imageops::FilterType::Triangle,
        );
        self.log("world/keyframe/image", &rgb_image(&rgb)?)?;
        if let Some(labels) = &d.labels {
            self.log(
                "world/keyframe/image/segmentation",
                &SegmentationImage::new(
                    subsample(labels, d.width, d.height, KEYFRAME_VIEW_STEP),
                    ImageFormat::segmentation(size, ChannelDatatype::U8),
                ),
            )?;
        }
        Ok(())
    }

    /// A keyframe's final depth: its map points, by colour and by class.
    /// The pose graph moved the keyframes: each keyframe's entity (frustum and points) moves
    /// with one transform; loop edges are drawn between the keyframes they join.
    fn graph(&mut self, g: &GraphReport) -> Result<(), VizError> {
        for &(id, pose) in &g.poses {
            self.move_keyframe(id, pose)?;
        }
        let loops = g.edges.iter().filter(|e| e.kind == EdgeKind::Loop);
        self.loops.extend(loops.map(|e| (e.from, e.to)));
        let at = |id| {
            self.keyframe_poses.get(&id).map(|p| {
                let t = p.translation.vector;
                #[expect(clippy::cast_possible_truncation)]
                [t.x as f32, t.y as f32, t.z as f32]
            })
        };
        let strips: Vec<[[f32; 3]; 2]> = self
            .loops
            .iter()
            .filter_map(|&(a, b)| Some([at(a)?, at(b)?]))
            .collect();
        if strips.is_empty() {
            return Ok(());
        }
        self.log(
            "world/graph/loops",
            &LineStrips3D::new(strips).with_colors([Color::from_rgb(255, 64, 160)]),
        )
    }

    fn map_points(&self, d: &KeyframeDepth) -> Result<(), VizError> {
        let Some(intrinsics) = self.intrinsics else {
            return Ok(());
        };
        let points = keyframe_points(d, &intrinsics, &self.points);
        let base = keyframe_path(d.id);
        let colors = points
            .colors
            .iter()
            .map(|c| Color::from_rgb(c[0], c[1], c[2]));
        self.log(
            &format!("{base}/points"),
            &Points3D::new(points.positions.clone()).with_colors(colors),
        )?;
        if let Some(classes) = &points.classes {
            self.log(
                &format!("{base}/classes"),
                &Points3D::new(points.positions.clone())
                    .with_class_ids(classes.iter().map(|&c| u16::from(c))),
            )?;
        }
        Ok(())
    }
}

impl Backend for RerunLog {
    fn start(&mut self, run: &RunStart) -> Result<(), VizError> {
        self.intrinsics = Some(run.intrinsics);
        self.ground_truth.clone_from(&run.ground_truth);
        self.rec
            .send_recording_name(run.name.clone())
            .map_err(|e| VizError::rerun("recording name", e))?;
        self.rec
            .log_static("world", &ViewCoordinates::RIGHT_HAND_Y_DOWN())
            .map_err(|e| VizError::rerun("world", e))?;
        let classes: Vec<(u16, &str, Rgba32)> = SemanticClass::ALL
            .iter()
            .map(|c| {
                let [r, g, b] = c.color();
                (u16::from(c.id()), c.name(), Rgba32::from_rgb(r, g, b))
            })
            .collect();
        self.rec
            .log_static("world", &AnnotationContext::new(classes.clone()))
            .map_err(|e| VizError::rerun("world", e))?;
        self.rec
            .log_static("keyframe", &AnnotationContext::new(classes))
            .map_err(|e| VizError::rerun("keyframe", e))?;
        self.rec
            .log_static("world/camera/image", &pinhole(&run.intrinsics))
            .map_err(|e| VizError::rerun("world/camera/image", e))?;
        let k = &run.intrinsics;
        #[expect(clippy::cast_possible_truncation)] // a small constant
        let small = k.resized(
            k.width.div_ceil(KEYFRAME_VIEW_STEP as u32),
            k.height.div_ceil(KEYFRAME_VIEW_STEP as u32),
        );
        self.rec
            .log_static("world/keyframe/image", &pinhole(&small))
            .map_err(|e| VizError::rerun("world/keyframe/image", e))?;
        Ok(())
    }

    fn image(&mut self, index: usize, timestamp: f64, rgb: &Arc<RgbImage>) -> Result<(), VizError> {
        self.set_time(index, timestamp);
        self.log("world/camera/image", &rgb_image(rgb)?)
    }

    fn event(&mut self, event: &Event) -> Result<(), VizError> {
        match event {
            Event::Frame(f) => self.frame(f),
            Event::Keyframe(k) => self.keyframe(k),
            Event::KeyframeUpdate(d) => self.keyframe_depth(d),
            Event::KeyframeDepth(d) => {
                self.keyframe_depth(d)?;
                self.map_points(d)
            }
            Event::KeyframeTiming(t) => {
                self.set_time(t.frame_index, t.timestamp);
                self.scalar("plots/time/prediction_ms", 1e3 * t.prediction_secs)?;
                self.scalar("plots/time/keyframe_ms", 1e3 * t.fusion_secs)
            }
            Event::Graph(g) => self.graph(g),
            Event::Refinement(r) => {
                self.set_time(r.frame_index, r.timestamp);
                self.scalar("plots/time/refinement_ms", 1e3 * r.secs)?;
                #[expect(clippy::cast_precision_loss)]
                self.scalar("plots/stereo/fused", r.fused as f64)
            }
        }
    }

    /// The whole run's fused map at the last frame's time, `world/map/points` coloured by the
    /// images and `world/map/classes` by class (the annotation context of `world`).
    fn map(&mut self, map: &MapPoints) -> Result<(), VizError> {
        if let Some((index, t)) = self.last_frame() {
            self.set_time(index, t);
        }
        let colors = map.colors.iter().map(|c| Color::from_rgb(c[0], c[1], c[2]));
        self.log(
            "world/map/points",
            &Points3D::new(map.positions.clone()).with_colors(colors),
        )?;
        if let Some(classes) = &map.classes {
            self.log(
                "world/map/classes",
                &Points3D::new(map.positions.clone())
                    .with_class_ids(classes.iter().map(|&c| u16::from(c))),
            )?;
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<(), VizError> {
        if let Some((index, t)) = self.last_frame() {
            self.set_time(index, t);
            self.log_path()?;
            if !self.ground_truth.is_empty() {
                self.log_ate()?;
            }
        }
        let flushed = self.rec.flush_with_timeout(FLUSH_TIMEOUT);
        // Closing the stream writes the recording's footer (file sinks finish on shutdown);
        // then the complete files get their names.
        self.rec.disconnect();
        for path in &self.saves {
            std::fs::rename(cnnslam_dataset::partial_name(path), path).map_err(|e| {
                VizError::File {
                    path: path.display().to_string(),
                    message: e.to_string(),
                }
            })?;
        }
        match flushed {
            Ok(()) => Ok(()),
            // An absent or unreachable viewer loses the live view only, not the run.
            Err(e) if self.saves.is_empty() => {
                eprintln!("warning: Rerun: {e}; the live stream is incomplete");
                Ok(())
            }
            Err(e) => Err(VizError::rerun("flush", e)),
        }
    }
}

fn open_sink(target: &RerunTarget) -> Result<Box<dyn LogSink>, VizError> {
    use re_sdk::external::re_uri;
    let grpc = |url: &str| -> Result<Box<dyn LogSink>, VizError> {
        let parsed: re_uri::RedapUri = url
            .parse()
            .map_err(|e| VizError::rerun(&format!("connect={url}"), e))?;
        let re_uri::RedapUri::Proxy(uri) = parsed else {
            return Err(VizError::rerun(
                &format!("connect={url}"),
                "not a viewer's proxy address (expected rerun+http://HOST:PORT/proxy)",
            ));
        };
        Ok(Box::new(re_sdk::sink::GrpcSink::new(uri)))
    };
    match target {
        RerunTarget::Connect(url) => {
            warn_if_nobody_listens(url);
            grpc(url)
        }
        RerunTarget::Spawn => {
            let spawned = re_sdk::spawn(&re_sdk::SpawnOptions::default())
                .map_err(|e| VizError::rerun("spawn", e))?;
            grpc(&format!("rerun+http://127.0.0.1:{}/proxy", spawned.port))
        }
        RerunTarget::Save(path) => {
            if path.exists() {
                return Err(VizError::File {
                    path: path.display().to_string(),
                    message: "exists already; choose a new file (nothing was overwritten)".into(),
                });
            }
            // Written under a temporary name, renamed by `finish` when complete.
            let partial = cnnslam_dataset::partial_name(path);
            let sink = re_sdk::sink::FileSink::new(&partial).map_err(|e| VizError::File {
                path: path.display().to_string(),
                message: e.to_string(),
            })?;
            Ok(Box::new(sink))
        }
    }
}

/// Says at once when nothing accepts connections at a viewer's address: the stream would
/// only give up at the end of the run. The run goes on either way (a viewer started later is
/// still connected to).
fn warn_if_nobody_listens(url: &str) {
    let Some(address) = url
        .split_once("://")
        .and_then(|(_, rest)| rest.split('/').next())
    else {
        return;
    };
    let reachable = std::net::ToSocketAddrs::to_socket_addrs(address).is_ok_and(|mut addrs| {
        addrs.any(|a| {
            std::net::TcpStream::connect_timeout(&a, std::time::Duration::from_secs(1)).is_ok()
        })
    });
    if !reachable {
        eprintln!(
            "warning: Rerun: nothing listens at {url}; the run goes on, streaming if a viewer \
             starts there (start `rerun` first, or use --rerun spawn)"
        );
    }
}

fn keyframe_path(id: usize) -> String {
    format!("world/keyframes/kf_{id:04}")
}

fn to_f32(v: &nalgebra::Vector3<f64>) -> [f32; 3] {
    #[expect(clippy::cast_possible_truncation)]
    [v.x as f32, v.y as f32, v.z as f32]
}

fn position(p: &Pose) -> [f32; 3] {
    to_f32(&p.translation.vector)
}

/// `parent_from_child` as Rerun's `Transform3D`.
fn transform(p: &Pose) -> Transform3D {
    let q = p.rotation.coords;
    #[expect(clippy::cast_possible_truncation)]
    let xyzw = [q.x as f32, q.y as f32, q.z as f32, q.w as f32];
    Transform3D::from_translation_rotation(position(p), Quaternion::from_xyzw(xyzw))
}

fn pinhole(k: &Intrinsics) -> Pinhole {
    #[expect(clippy::cast_possible_truncation, clippy::cast_precision_loss)]
    Pinhole::from_focal_length_and_resolution(
        [k.fx as f32, k.fy as f32],
        [k.width as f32, k.height as f32],
    )
    .with_principal_point([k.cx as f32, k.cy as f32])
}

fn rgb_image(rgb: &RgbImage) -> Result<EncodedImage, VizError> {
    Ok(EncodedImage::new(jpeg(rgb)?).with_media_type(MediaType::jpeg()))
}

/// Metres as a millimetre depth image.
fn depth_image(metres: &[f32], size: [u32; 2]) -> DepthImage {
    DepthImage::from_data_type_and_bytes(depth_mm_bytes(metres), size, ChannelDatatype::U16)
        .with_meter(DEPTH_UNITS_PER_METRE)
}

//! `cnnslam run`: the SLAM system on a dataset, with a progress bar, the trajectory and
//! keyframes in TUM format, `run.json`, and the ATE when the dataset has ground truth.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use cnnslam_core::Pose;
use cnnslam_dataset::{open, write_atomic, write_trajectory, Format, Load, OpenOptions, Sequence};
use cnnslam_eval::{ate, rotation_ate, Alignment, AteOptions};
use cnnslam_system::{Event, Mode, RunOptions, RunOutput, SlamConfig};
use serde::Serialize;

use crate::info::FormatArg;
use crate::predictors::{parse_labels, parse_source, Labels, Source};
use cnnslam_predict::DepthPredictor;

#[derive(Args, Debug)]
pub struct RunArgs {
    /// The dataset folder (TUM RGB-D, ICL-NUIM, images).
    #[arg(long, required_unless_present = "mcap_in")]
    pub dataset: Option<PathBuf>,
    /// A ROS 2 bag (MCAP) instead of a dataset folder; needs --image-topic.
    #[arg(
        long,
        value_name = "BAG.mcap",
        conflicts_with_all = ["dataset", "format"],
        requires = "image_topic"
    )]
    pub mcap_in: Option<PathBuf>,
    #[command(flatten)]
    pub topics: crate::bag::TopicArgs,
    /// The layout (detected when omitted).
    #[arg(long, value_enum)]
    pub format: Option<FormatArg>,
    /// Calibration file (YAML or TOML).
    #[arg(long)]
    pub calib: Option<PathBuf>,
    /// Output folder (created; must be empty if it exists, unless --force).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an earlier run in --out (only what `run` writes; a folder holding other files
    /// is refused) and the --rerun save= / --mcap files if they exist.
    #[arg(long)]
    pub force: bool,
    /// Where keyframe depth comes from: `cnn` (the network shipped with cnnslam: monocular
    /// SLAM), `onnx:MODEL.onnx` (your network, its model card `MODEL.toml` beside it),
    /// `files:DIR` (precomputed predictions), `gt` (the dataset's ground-truth depth as it is:
    /// an RGB-D upper bound, not monocular SLAM) or `degraded-gt` (ground truth with a CNN's
    /// errors).
    #[arg(long, default_value = "cnn", value_parser = parse_source)]
    pub depth: Source,
    /// Where keyframe labels come from: `auto` (from the depth predictor, if it gives them;
    /// none with --no-cnn), `none`, or any of the `--depth` sources.
    #[arg(long, default_value = "auto", value_parser = parse_labels)]
    pub labels: Labels,
    /// The raw prediction per keyframe: no fusion, no stereo (the "FCRN" baseline).
    #[arg(long)]
    pub no_refine: bool,
    /// No depth predictor: stereo alone from a random initial depth, its scale fixed from the
    /// first keyframe's ground-truth depth (the "LSD-BS" baseline).
    #[arg(long, conflicts_with_all = ["depth", "no_refine", "no_focal_rescale"])]
    pub no_cnn: bool,
    /// No focal-length rescale of predictions (ablation of eq. 5.5).
    #[arg(long)]
    pub no_focal_rescale: bool,
    /// No pose graph: keyframe odometry, each keyframe's pose as the tracker made it.
    #[arg(long)]
    pub no_graph: bool,
    /// A TOML file overriding any settings of configs/slam.toml.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// How tracking and mapping share the frames: `lock-step` (every frame refines the
    /// keyframe; identical input gives byte-identical output), `realtime` (frames at their
    /// timestamps, as a live camera gives them: a machine that cannot keep up drops the
    /// camera's oldest unread frames rather than refinements) or `free-running`
    /// (frames as fast as they can be read, tracking not waiting for mapping: measures
    /// throughput, not accuracy).
    #[arg(long, value_enum, default_value = "lock-step")]
    pub mode: ModeArg,
    /// Estimate affine brightness changes from the first frame (the config's
    /// `[tracking] auto_exposure` can switch it on at the first exposure change instead).
    #[arg(long)]
    pub affine_brightness: bool,
    /// Stop after this many frames.
    #[arg(long)]
    pub max_frames: Option<usize>,
    /// Go on past frames that cannot be read (a missing or truncated image, a depth image of
    /// the wrong size), listing them in `run.json`; without it the run stops at the first
    /// such frame and keeps what it did before it.
    #[arg(long)]
    pub skip_bad_frames: bool,
    /// No progress bar or progress lines.
    #[arg(long)]
    pub quiet: bool,
    /// Seconds between the progress lines written when stderr is not a terminal (a batch
    /// job's log, a pipe), where no bar is drawn; 0: none.
    #[arg(long, default_value_t = 10.0, value_name = "SECONDS", value_parser = crate::progress::parse_seconds, allow_negative_numbers = true)]
    pub progress_every: f64,
    /// Voxel filter edge (m) of `map.ply`, the semantic point map (0: every point;
    /// `cnnslam map` writes it again with other settings).
    #[arg(long, default_value_t = crate::map::DEFAULT_VOXEL, value_parser = crate::map::parse_voxel, allow_hyphen_values = true)]
    pub map_voxel: f64,
    #[command(flatten)]
    pub viz: crate::visualise::VizArgs,
}

/// `--mode`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ModeArg {
    LockStep,
    Realtime,
    FreeRunning,
}

impl ModeArg {
    pub fn name(self) -> &'static str {
        match self {
            Self::LockStep => "lock-step",
            Self::Realtime => "realtime",
            Self::FreeRunning => "free-running",
        }
    }
}

impl RunArgs {
    /// The keyframe depth source for reports: `none` for the stereo-only baseline.
    pub fn depth_name(&self) -> &'static str {
        if self.no_cnn {
            "none"
        } else {
            self.depth.name()
        }
    }

    /// How the threads are scheduled. Lock-step unless asked otherwise, as LSD-SLAM and DSO
    /// block until a frame is mapped when not paced by a camera: a recorded sequence then gives
    /// the same result on any machine.
    pub fn mode(&self) -> Mode {
        match self.mode {
            ModeArg::LockStep => Mode::Deterministic,
            ModeArg::Realtime => Mode::Realtime,
            ModeArg::FreeRunning => Mode::FreeRunning,
        }
    }
}

/// `run.json`: settings and results; timings unless lock-step (then in `timings.json`).
#[derive(Serialize)]
struct RunReport<'a> {
    dataset: String,
    format: &'static str,
    /// Frames the run took in: tracked (a pose, or lost) or dropped.
    frames: usize,
    depth_source: &'static str,
    /// `lock-step`, `realtime` or `free-running` (`--mode`).
    mode: &'static str,
    config: &'a SlamConfig,
    keyframe_depths: &'a [cnnslam_system::KeyframeDepthRecord],
    tracking_failures: usize,
    mean_good_ratio: f64,
    keyframes: &'a [cnnslam_system::KeyframeRecord],
    tracking: cnnslam_system::TrackingCounts,
    /// The pose graph (absent with `--no-graph`).
    #[serde(skip_serializing_if = "Option::is_none")]
    graph: Option<GraphJson<'a>>,
    /// `map.ply`: its points and how they were made.
    map: crate::map::MapSummary,
    ate_se3_rmse_m: Option<f64>,
    ate_sim3_rmse_m: Option<f64>,
    ate_sim3_scale: Option<f64>,
    /// Rotation error from the first pose (evo's `--pose_relation angle_deg --align_origin`).
    ate_rotation_rmse_deg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    timings: Option<&'a cnnslam_system::Timings>,
    /// An interrupt (Ctrl-C, SIGTERM) ended the run at `last_frame`.
    interrupted: bool,
    /// The error that ended the run at `last_frame` (none when it read the whole sequence).
    stopped_by: Option<String>,
    /// The index of the last frame tracked.
    last_frame: Option<usize>,
    /// Frames that could not be read, skipped with `--skip-bad-frames`.
    skipped_frames: &'a [crate::feed::SkippedFrame],
    /// Frames dropped unread in `--mode realtime` (indices): tracking was `read_ahead` frames
    /// behind the camera.
    dropped_frames: &'a [usize],
}

/// `run.json`'s `graph`: sizes, edges by kind, the loop closures with both keyframes' stamps.
#[derive(Serialize)]
struct GraphJson<'a> {
    /// `"SE(3)"`, or `"Sim(3)"` where depth has no metric scale (`--no-cnn`).
    group: &'static str,
    keyframes: usize,
    edges: usize,
    parent_edges: usize,
    tracked_edges: usize,
    neighbour_edges: usize,
    loop_edges: usize,
    rejected_candidates: usize,
    optimisations: usize,
    loop_closures: Vec<&'a cnnslam_system::EdgeRecord>,
    /// Sim(3) only: the smallest and largest final scale of a keyframe's depth units.
    #[serde(skip_serializing_if = "Option::is_none")]
    scale_range: Option<[f64; 2]>,
}

impl<'a> From<&'a cnnslam_system::GraphSummary> for GraphJson<'a> {
    fn from(g: &'a cnnslam_system::GraphSummary) -> Self {
        use cnnslam_system::EdgeKind;
        let all = g.scales();
        let scales = all.values().copied();
        let scale_range = (!all.is_empty()).then(|| {
            [
                scales.clone().fold(f64::INFINITY, f64::min),
                scales.fold(0.0, f64::max),
            ]
        });
        Self {
            group: g.group,
            scale_range,
            keyframes: g.keyframes,
            edges: g.edges.len(),
            parent_edges: g.count(EdgeKind::Parent),
            tracked_edges: g.count(EdgeKind::Tracked),
            neighbour_edges: g.count(EdgeKind::Neighbour),
            loop_edges: g.count(EdgeKind::Loop),
            rejected_candidates: g.rejected_candidates,
            optimisations: g.optimisations,
            loop_closures: g
                .edges
                .iter()
                .filter(|e| e.kind == EdgeKind::Loop)
                .collect(),
        }
    }
}

/// The shipped configuration, overridden by `args.config` and then by the flags.
pub fn load_config(args: &RunArgs) -> Result<SlamConfig> {
    let mut config = SlamConfig::defaults()?;
    if let Some(p) = &args.config {
        let text =
            std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?;
        config = SlamConfig::from_toml(&text, &p.display().to_string(), &config)?;
    }
    if args.affine_brightness {
        config.tracker.affine_brightness = true;
    }
    config.mapping.refine &= !args.no_refine;
    config.mapping.cnn &= !args.no_cnn;
    config.mapping.focal_rescale &= !args.no_focal_rescale;
    config.graph.enabled &= !args.no_graph;
    Ok(config)
}

/// The predictor the system asks for each keyframe. The stereo-only baseline (`--no-cnn`)
/// takes no depth from one (its mapping reads the first keyframe's ground truth, for scale):
/// the ground truth stands in, its depth unused, and labels come only when asked for.
fn open_predictor(args: &RunArgs, config: &SlamConfig) -> Result<Box<dyn DepthPredictor>> {
    if !args.no_cnn {
        return crate::predictors::open(&args.depth, &args.labels, config);
    }
    let labels = match &args.labels {
        Labels::Auto => Labels::None,
        asked => asked.clone(),
    };
    crate::predictors::open(&Source::Gt, &labels, config)
}

/// What `run` writes in its folder (what `--force` may replace).
fn is_run_output(name: &str) -> bool {
    matches!(
        name,
        "trajectory.txt"
            | "trajectory_odometry.txt"
            | "keyframes.txt"
            | "tracking.txt"
            | "run.json"
            | "timings.json"
            | "map.ply"
            | "keyframes"
    )
}

/// The dataset folder or the bag, and its path.
fn open_input(args: &RunArgs) -> Result<(Box<dyn Sequence>, PathBuf)> {
    if let Some(bag) = &args.mcap_in {
        let sequence = crate::bag::open(bag, &args.topics, args.calib.as_deref())?;
        return Ok((Box::new(sequence), bag.clone()));
    }
    let Some(dataset) = &args.dataset else {
        bail!("give --dataset DIR or --mcap-in BAG.mcap");
    };
    let options = OpenOptions {
        format: args.format.map(Format::from),
        calibration: args.calib.clone(),
        allow_missing: args.skip_bad_frames,
        ..OpenOptions::default()
    };
    Ok((Box::new(open(dataset, &options)?), dataset.clone()))
}

/// Runs the system and writes the run folder; returns the output and the ATE (SE(3)) if known.
pub fn run_to_folder(args: &RunArgs) -> Result<(RunOutput, Option<f64>)> {
    let config = load_config(args)?;
    let predictor = open_predictor(args, &config)?;
    crate::outputs::prepare_folder(&args.out, args.force, is_run_output)?;
    for recording in crate::visualise::files(&args.viz) {
        crate::outputs::prepare_file(recording, args.force)?;
    }
    let (mut sequence, input) = open_input(args)?;
    if sequence.info().calibration_source == cnnslam_dataset::UNKNOWN_TUM_CAMERA {
        eprintln!(
            "warning: {}: no calibration file, and the folder's name names no TUM camera \
             (freiburg1, freiburg2, freiburg3): using TUM's default 525/525/319.5/239.5 without \
             undistortion; give --calib FILE, or keep the dataset's folder name",
            input.display()
        );
    }
    let depth_needs_truth = !args.no_cnn && args.depth.needs_truth();
    let needs_truth = args.no_cnn || depth_needs_truth || args.labels.needs_truth();
    if needs_truth && !sequence.info().has_depth {
        let who = if args.no_cnn {
            "--no-cnn".to_owned()
        } else if depth_needs_truth {
            format!("--depth {}", args.depth.name())
        } else {
            "--labels gt/degraded-gt".to_owned()
        };
        bail!(
            "{}: {who} needs ground-truth depth, and the dataset has none",
            input.display(),
        );
    }
    sequence.set_load(Load {
        depth: needs_truth,
        labels: (depth_needs_truth || args.labels.needs_truth()) && sequence.info().has_labels,
    });
    let keyframe_dir = args.out.join("keyframes");
    std::fs::create_dir_all(&keyframe_dir)
        .with_context(|| format!("cannot create {}", keyframe_dir.display()))?;
    let mut write_error: Option<anyhow::Error> = None;
    let info = sequence.info().clone();
    let ground_truth = sequence.ground_truth();
    let total = args
        .max_frames
        .unwrap_or(usize::MAX)
        .min(sequence.info().frame_count);
    let mut progress =
        crate::progress::Progress::new(total, "frame", args.quiet, args.progress_every);
    let mut keyframes = 0usize;
    let mode = args.mode();
    let deterministic = mode == Mode::Deterministic;
    let viz = crate::visualise::start(&args.viz, &info, ground_truth.clone(), deterministic)?;
    let mut options = RunOptions::new(mode);
    if viz.is_some() {
        options.keyframe_updates = crate::visualise::KEYFRAME_UPDATES;
    }
    let (tap, sink) = viz.unzip();
    let (feed, feed_end) =
        crate::feed::Feed::new(sequence, total, tap.clone(), args.skip_bad_frames);
    let output = cnnslam_system::run(Box::new(feed), predictor, &config, options, |e| {
        if let Some(v) = &tap {
            v.event(e);
        }
        match e {
            Event::Frame(f) => {
                progress.step(&format!(
                    "{keyframes} keyframes, quality {:.2}",
                    f.good_ratio
                ));
            }
            Event::Keyframe(_) => keyframes += 1,
            Event::KeyframeDepth(d) => {
                if write_error.is_none() {
                    write_error = crate::keyframe_maps::write(&keyframe_dir, d).err();
                }
            }
            Event::KeyframeUpdate(_)
            | Event::Refinement(_)
            | Event::KeyframeTiming(_)
            | Event::Graph(_) => {}
        }
    });
    // The semantic map, from the keyframe maps just written, before the viewers close: they
    // show it too.
    let map = output
        .as_ref()
        .ok()
        .filter(|_| write_error.is_none())
        .map(|o| write_map(args, &keyframe_dir, &info, o));
    if let (Some(v), Some(Ok((_, points)))) = (&tap, &map) {
        v.map(crate::visualise::map_points(points));
    }
    // The sink closes when the last handle is gone (the feed's went with the run).
    drop(tap);
    let sink_report = sink.map(cnnslam_viz::SinkThread::finish).transpose();
    let output = output?;
    progress.finish();
    let end = std::mem::take(
        &mut *feed_end
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner),
    );
    // Why the run ended before the sequence did: a thread's error, else a frame not read.
    let stopped_by = match (&output.stopped_by, &end.error) {
        (Some(e), _) => Some(e.to_string()),
        (None, Some((index, e))) => Some(format!("frame {index}: {e}")),
        (None, None) => None,
    };
    if let Some(e) = write_error {
        return Err(e);
    }
    // Made above whenever the run and its keyframe maps were.
    let (map, _) = map.unwrap_or_else(|| Err(anyhow::anyhow!("the map was not made")))?;

    // Lost frames have no pose: they are left out, as evo and the TUM tools expect.
    let poses = |pose: fn(&cnnslam_system::FrameResult) -> Pose| -> Vec<(f64, Pose)> {
        output
            .frames
            .iter()
            .filter(|f| !f.lost)
            .map(|f| (f.timestamp, pose(f)))
            .collect()
    };
    let trajectory = poses(|f| f.world_from_camera);
    let header = format!(
        "cnnslam run on {} ({} frames, depth {})\nestimated trajectory (camera-to-world)",
        info.root.display(),
        output.frames.len(),
        args.depth_name()
    );
    write_trajectory(&args.out.join("trajectory.txt"), &trajectory, &header)?;
    if output.graph.is_some() {
        let odometry = poses(|f| f.odometry);
        write_trajectory(
            &args.out.join("trajectory_odometry.txt"),
            &odometry,
            &format!(
                "{header}
as first estimated, before the pose graph moved any keyframe"
            ),
        )?;
    }
    let kf_poses: Vec<(f64, Pose)> = output
        .keyframes
        .iter()
        .map(|k| (k.timestamp, k.world_from_keyframe))
        .collect();
    write_trajectory(
        &args.out.join("keyframes.txt"),
        &kf_poses,
        &format!("{header}\nkeyframe poses (ids, parents and points in run.json)"),
    )?;

    let mut csv = String::from("# per frame: index timestamp keyframe ok good_ratio good_share usage iterations keyframe_score gain offset inlier_ratio correlation lost intensity_ratio\n");
    for f in &output.frames {
        csv.push_str(&format!(
            "{} {:.6} {} {} {:.4} {:.4} {:.4} {} {:.4} {:.4} {:.3} {:.4} {:.4} {} {:.4}\n",
            f.index,
            f.timestamp,
            f.keyframe,
            u8::from(f.ok),
            f.good_ratio,
            f.good_share,
            f.usage,
            f.iterations,
            f.keyframe_score,
            f.brightness_gain,
            f.brightness_offset,
            f.inlier_ratio,
            f.correlation,
            u8::from(f.lost),
            f.intensity_ratio
        ));
    }
    write_atomic(&args.out.join("tracking.txt"), csv.as_bytes())?;
    let (mut se3, mut sim3) = (None, None);
    if ground_truth.len() >= 3 {
        se3 = ate(&ground_truth, &trajectory, &AteOptions::default()).ok();
        sim3 = ate(
            &ground_truth,
            &trajectory,
            &AteOptions {
                alignment: Alignment::Sim3,
                ..AteOptions::default()
            },
        )
        .ok();
    }
    let rotation = se3
        .as_ref()
        .and_then(|r| rotation_ate(&ground_truth, &trajectory, r));
    let failures = output.frames.iter().filter(|f| !f.ok).count();
    #[expect(clippy::cast_precision_loss)]
    let mean_good_ratio =
        output.frames.iter().map(|f| f.good_ratio).sum::<f64>() / output.frames.len().max(1) as f64;
    let report = RunReport {
        dataset: info.root.display().to_string(),
        format: info.format.name(),
        frames: output.frames.len() + output.dropped_frames.len(),
        depth_source: args.depth_name(),
        mode: args.mode.name(),
        config: &config,
        keyframe_depths: &output.keyframe_depths,
        tracking_failures: failures,
        mean_good_ratio,
        keyframes: &output.keyframes,
        tracking: output.tracking,
        graph: output.graph.as_ref().map(GraphJson::from),
        map: map.clone(),
        ate_se3_rmse_m: se3.as_ref().map(|r| r.stats.rmse),
        ate_sim3_rmse_m: sim3.as_ref().map(|r| r.stats.rmse),
        ate_sim3_scale: sim3.as_ref().map(|r| r.transform.scale),
        ate_rotation_rmse_deg: rotation.map(|r| r.rmse),
        timings: (!deterministic).then_some(&output.timings),
        interrupted: end.interrupted,
        stopped_by: stopped_by.clone(),
        last_frame: output.frames.last().map(|f| f.index),
        skipped_frames: &end.skipped,
        dropped_frames: &output.dropped_frames,
    };
    write_atomic(
        &args.out.join("run.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    if deterministic {
        write_atomic(
            &args.out.join("timings.json"),
            serde_json::to_string_pretty(&output.timings)?.as_bytes(),
        )?;
    }
    if !output.dropped_frames.is_empty() {
        crate::say!(
            "dropped {} camera frames that came while tracking was {} frames behind (run.json: dropped_frames)",
            output.dropped_frames.len(),
            config.read_ahead
        );
    }
    crate::say!(
        "tracked {} frames, {} keyframes, {} tracking failures, mean quality {:.3}; {:.1} frames/s (tracking {:.2} ms/frame)",
        output.frames.len(),
        output.keyframes.len(),
        failures,
        mean_good_ratio,
        output.timings.frames_per_sec,
        output.timings.track_ms_mean
    );
    if let (Some(a), Some(b), Some(r)) = (&se3, &sim3, &rotation) {
        crate::say!(
            "ATE: {:.4} m (SE(3), {} pairs); {:.4} m (Sim(3), scale {:.4}); rotation {:.3}° from the first pose",
            a.stats.rmse,
            a.stats.count,
            b.stats.rmse,
            b.transform.scale,
            r.rmse
        );
    }
    crate::say!(
        "map: {} points ({} m voxels{}) in {}",
        map.points,
        map.voxel_m,
        if map.labelled { ", labelled" } else { "" },
        args.out.join("map.ply").display()
    );
    crate::say!("wrote {}", args.out.display());
    for w in crate::visualise::written(&args.viz) {
        crate::say!("wrote {w}");
    }
    let kept = match output.frames.last() {
        Some(f) => format!(
            "{} has what was done up to frame {} ({} frames tracked)",
            args.out.display(),
            f.index,
            output.frames.len()
        ),
        None => format!("{} has no tracked frame", args.out.display()),
    };
    if let Some(cause) = stopped_by {
        let hint = if output.stopped_by.is_none() {
            "; --skip-bad-frames goes on past frames that cannot be read"
        } else {
            ""
        };
        bail!("{cause}\nthe run stopped there: {kept}{hint}");
    }
    if end.interrupted {
        return Err(cnnslam_interrupt::Interrupted { kept }.into());
    }
    // The run folder is complete whatever happened to the recordings; a failed one fails the
    // command after it.
    match sink_report {
        Ok(Some(r)) => crate::say!(
            "visualisation: {} frame images, {} events; dropped {} images and {} live keyframe updates, waited {} times (the viewer was behind)",
            r.images,
            r.events,
            r.dropped_images,
            r.dropped_updates,
            r.waits
        ),
        Ok(None) => {}
        Err(e) => bail!("{e} (the run folder {} is complete)", args.out.display()),
    }
    Ok((output, se3.map(|r| r.stats.rmse)))
}

/// `keyframes/index.json` and `map.ply`; the map's summary and points.
fn write_map(
    args: &RunArgs,
    keyframe_dir: &Path,
    info: &cnnslam_dataset::SequenceInfo,
    output: &cnnslam_system::RunOutput,
) -> Result<(crate::map::MapSummary, Vec<cnnslam_map::MapPoint>)> {
    write_keyframe_index(keyframe_dir, info, output)?;
    let settings = crate::map::MapSettings {
        voxel: args.map_voxel,
        ..crate::map::MapSettings::default()
    };
    crate::map::export(&args.out, &args.out.join("map.ply"), &settings)
}

/// `keyframes/index.json`: the camera and each keyframe's final pose and scale, what
/// `cnnslam map` needs beside the keyframe maps.
fn write_keyframe_index(
    dir: &Path,
    info: &cnnslam_dataset::SequenceInfo,
    output: &cnnslam_system::RunOutput,
) -> Result<()> {
    use crate::keyframe_maps::{pose_numbers, stem, IndexedKeyframe, KeyframeIndex};
    let scales = output
        .graph
        .as_ref()
        .map(cnnslam_system::GraphSummary::scales)
        .unwrap_or_default();
    let index = KeyframeIndex {
        camera: info.calibration.intrinsics,
        keyframes: output
            .keyframes
            .iter()
            .map(|k| IndexedKeyframe {
                id: k.id,
                timestamp: k.timestamp,
                stem: stem(k.timestamp),
                world_from_keyframe: pose_numbers(&k.world_from_keyframe),
                scale: scales.get(&k.id).copied().unwrap_or(1.0),
            })
            .collect(),
    };
    let path = dir.join("index.json");
    Ok(write_atomic(
        &path,
        serde_json::to_string_pretty(&index)?.as_bytes(),
    )?)
}

pub fn run(args: &RunArgs) -> Result<()> {
    run_to_folder(args).map(|_| ())
}

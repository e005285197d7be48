//! `cnnslam eval`: trajectory, depth and segmentation scores of a run, a trajectory file or a
//! predictor's maps against ground truth (the report itself: `eval_report`).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand, ValueEnum};
use cnnslam_core::{associate, Pose};
use cnnslam_dataset::{
    depth_to_metres, load_depth_raw, load_labels, open, read_trajectory, Load, OpenOptions,
};
use cnnslam_eval::{
    ate, rotation_ate, rpe, Alignment, Association, AteOptions, AteResult, ConfusionMatrix,
    DepthAccumulator, MapAccumulator, RpeDelta,
};
use cnnslam_map::{PointMap, RevisitOptions};

use crate::eval_report::{ate_report, table, Report, SegmentationReport};
use crate::truth::Truth;
use cnnslam_dataset::write_atomic;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum AlignArg {
    /// Rotation and translation (metric-scale estimates).
    Se3,
    /// Rotation, translation and scale (monocular estimates without metric scale).
    Sim3,
    /// No alignment.
    None,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum AssociationArg {
    Tum,
    Evo,
}

#[derive(Args, Debug)]
pub struct EvalArgs {
    #[command(subcommand)]
    pub what: EvalCommand,
}

/// What is scored, against what.
#[derive(Subcommand, Debug)]
pub enum EvalCommand {
    /// ATE and RPE of a trajectory file against a ground-truth trajectory (both TUM format).
    Trajectory {
        /// Ground-truth trajectory (TUM format).
        #[arg(long)]
        gt: PathBuf,
        /// Estimated trajectory (TUM format).
        #[arg(long)]
        est: PathBuf,
        #[command(flatten)]
        scoring: Scoring,
        #[command(flatten)]
        files: ReportFiles,
    },
    /// Every score of a finished run folder: trajectory, keyframe depth and predictions,
    /// labels, the point map, against its dataset folder or bag.
    Run {
        /// The run folder (trajectory.txt, keyframes/<t>_depth.png, <t>_pred.png,
        /// <t>_labels.png, …).
        #[arg(long)]
        run: PathBuf,
        #[command(flatten)]
        truth: TruthArgs,
        #[command(flatten)]
        scoring: Scoring,
        #[command(flatten)]
        files: ReportFiles,
    },
    /// Depth and label scores of a predictor's maps against a dataset's ground truth.
    Predictions {
        /// The predictions as `cnnslam predict` writes them (`<name>.png` depth in the TUM
        /// convention, `<name>_labels.png`, named like the dataset's colour images).
        #[arg(long)]
        predictions: PathBuf,
        /// The dataset folder they were made from.
        #[arg(long)]
        dataset: PathBuf,
        #[command(flatten)]
        files: ReportFiles,
    },
}

/// The ground truth of a run: a dataset folder or a bag.
#[derive(Args, Debug, Clone)]
pub struct TruthArgs {
    /// The dataset folder the run was made from.
    #[arg(long, required_unless_present = "mcap_in")]
    pub dataset: Option<PathBuf>,
    /// The ROS 2 bag (MCAP) the run was made from, with the topics the run was given; its
    /// ground truth from --pose-topic and --depth-topic. Needs --image-topic.
    #[arg(
        long,
        value_name = "BAG.mcap",
        conflicts_with = "dataset",
        requires = "image_topic"
    )]
    pub mcap_in: Option<PathBuf>,
    #[command(flatten)]
    pub topics: crate::bag::TopicArgs,
    /// Calibration file (YAML or TOML) of the dataset or bag: its depth scale, or the camera of
    /// a bag without CameraInfo.
    #[arg(long)]
    pub calib: Option<PathBuf>,
}

/// How a trajectory is scored.
#[derive(Args, Debug, Clone)]
pub struct Scoring {
    /// Alignment of the estimate before the ATE.
    #[arg(long, value_enum, default_value = "se3")]
    pub align: AlignArg,
    /// Pose pairing by timestamp: `tum` (greedy one-to-one, as the TUM scripts) or `evo`
    /// (nearest neighbour of each pose of the sparser trajectory, as evo).
    #[arg(long, value_enum, default_value = "tum")]
    pub association: AssociationArg,
    /// Largest timestamp difference of a matched pose pair, seconds (TUM rule; evo's default is 0.01).
    #[arg(long, default_value_t = 0.02)]
    pub max_dt: f64,
    /// Seconds added to the estimate's timestamps before matching.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub offset: f64,
    /// Interval of the relative pose error, seconds (a per-frame RPE is always reported too).
    #[arg(long, default_value_t = 1.0)]
    pub rpe_delta: f64,
    /// Write plots into this folder (created): ate_trajectory.png (top view, coloured by
    /// error) and ate_error.png (error over time).
    #[arg(long)]
    pub plots: Option<PathBuf>,
}

impl Default for Scoring {
    fn default() -> Self {
        Self {
            align: AlignArg::Se3,
            association: AssociationArg::Tum,
            max_dt: 0.02,
            offset: 0.0,
            rpe_delta: 1.0,
            plots: None,
        }
    }
}

impl Scoring {
    fn check(&self) -> Result<()> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !(positive(self.max_dt) && positive(self.rpe_delta) && self.offset.is_finite()) {
            bail!("--max-dt and --rpe-delta must be positive and --offset finite");
        }
        Ok(())
    }

    fn plot_files(&self) -> impl Iterator<Item = PathBuf> + '_ {
        self.plots
            .iter()
            .flat_map(|d| [d.join("ate_trajectory.png"), d.join("ate_error.png")])
    }
}

/// Where the report is written besides stdout.
#[derive(Args, Debug, Clone)]
pub struct ReportFiles {
    /// Write every figure as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write the report as Markdown here.
    #[arg(long)]
    pub markdown: Option<PathBuf>,
    /// Replace the --json, --markdown and plot files if they exist.
    #[arg(long)]
    pub force: bool,
}

/// Reads a TUM trajectory for evaluation: at least one pose; quaternion warnings collected.
fn read_poses(path: &Path, warnings: &mut Vec<String>) -> Result<Vec<(f64, Pose)>> {
    let poses = read_trajectory(path, warnings)?;
    if poses.is_empty() {
        bail!(
            "{}: no poses (expected lines `timestamp tx ty tz qx qy qz qw`)",
            path.display()
        );
    }
    Ok(poses)
}

fn trajectory_scores(
    gt: &[(f64, Pose)],
    est: &[(f64, Pose)],
    args: &Scoring,
    report: &mut Report,
) -> Result<AteResult> {
    let result = ate_and_rpe(gt, est, args, report)?;
    if let Some(dir) = &args.plots {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let gt_path: Vec<_> = gt.iter().map(|(_, p)| p.translation.vector).collect();
        crate::plots::trajectory(&result, &gt_path, &dir.join("ate_trajectory.png"))?;
        crate::plots::error_over_time(&result, &dir.join("ate_error.png"))?;
    }
    Ok(result)
}

fn ate_and_rpe(
    gt: &[(f64, Pose)],
    est: &[(f64, Pose)],
    args: &Scoring,
    report: &mut Report,
) -> Result<AteResult> {
    let alignment = match args.align {
        AlignArg::Se3 => Alignment::Se3,
        AlignArg::Sim3 => Alignment::Sim3,
        AlignArg::None => Alignment::None,
    };
    let association = match args.association {
        AssociationArg::Tum => Association::Tum,
        AssociationArg::Evo => Association::Evo,
    };
    let options = AteOptions {
        alignment,
        association,
        max_dt: args.max_dt,
        offset: args.offset,
    };
    let result = ate(gt, est, &options)?;
    report.ate = Some(ate_report(
        &result,
        &options,
        rotation_ate(gt, est, &result),
    ));
    for delta in [RpeDelta::Seconds(args.rpe_delta), RpeDelta::Frame] {
        match rpe(gt, est, &result, delta) {
            Ok(r) => report.rpe.push(r),
            Err(e) => report.warnings.push(format!("RPE: {e}")),
        }
    }
    Ok(result)
}

/// Depth and label maps of a run's keyframes, by the stamp in their file names.
fn keyframe_files(run: &Path, suffix: &str) -> Result<Vec<(f64, PathBuf)>> {
    let dir = run.join("keyframes");
    if !dir.is_dir() {
        return Ok(Vec::new());
    }
    let mut out = Vec::new();
    for entry in
        std::fs::read_dir(&dir).with_context(|| format!("cannot read {}", dir.display()))?
    {
        let path = entry?.path();
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        // `<t>_labels_pred.png` ends like `<t>_pred.png` but is another map.
        if let Some(stamp) = name.strip_suffix(suffix).filter(|s| !s.contains('_')) {
            let t: f64 = stamp
                .parse()
                .with_context(|| format!("{}: expected `<timestamp>{suffix}`", path.display()))?;
            out.push((t, path));
        }
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(out)
}

/// The ground truth of `--dataset DIR` or `--mcap-in BAG`, and its name for the report.
fn open_truth(args: &TruthArgs, max_dt: f64) -> Result<(Truth, PathBuf)> {
    if let Some(bag) = &args.mcap_in {
        let sequence = crate::bag::open(bag, &args.topics, args.calib.as_deref())?;
        return Ok((Truth::Bag(Box::new(sequence)), bag.clone()));
    }
    let Some(dataset) = &args.dataset else {
        bail!("give --dataset DIR or --mcap-in BAG.mcap");
    };
    let options = OpenOptions {
        max_dt,
        calibration: args.calib.clone(),
        ..OpenOptions::default()
    };
    Ok((
        Truth::Folder(Box::new(open(dataset, &options)?)),
        dataset.clone(),
    ))
}

/// What a run's keyframe map is, by its file name's suffix.
#[derive(Clone, Copy, PartialEq, Eq)]
enum KeyframeMap {
    Depth,
    Prediction,
    Labels,
    PredictedLabels,
}

fn run_scores(
    truth_args: &TruthArgs,
    args: &Scoring,
    run: &Path,
    report: &mut Report,
) -> Result<()> {
    let (mut truth, source) = open_truth(truth_args, args.max_dt)?;
    let trajectory = run.join("trajectory.txt");
    report.ground_truth = source.display().to_string();
    report.estimate = run.display().to_string();
    let info = truth.info().clone();
    if info.has_poses {
        let est = read_poses(&trajectory, &mut report.warnings)?;
        trajectory_scores(&truth.poses(), &est, args, report)?;
    } else {
        report.warnings.push(format!(
            "{}: no ground-truth poses; no trajectory error",
            source.display()
        ));
    }
    // Each keyframe map goes with the frame of its stamp; the frames are read once, in order.
    let stamps = truth.timestamps();
    let mut maps: BTreeMap<usize, Vec<(KeyframeMap, PathBuf)>> = BTreeMap::new();
    for (suffix, kind, scored) in [
        ("_depth.png", KeyframeMap::Depth, info.has_depth),
        ("_pred.png", KeyframeMap::Prediction, info.has_depth),
        ("_labels.png", KeyframeMap::Labels, info.has_labels),
        (
            "_labels_pred.png",
            KeyframeMap::PredictedLabels,
            info.has_labels,
        ),
    ] {
        let files = keyframe_files(run, suffix)?;
        if !scored {
            if kind == KeyframeMap::Depth && !files.is_empty() {
                report.warnings.push(format!(
                    "{}: no ground-truth depth; the keyframe depth maps are not scored",
                    source.display()
                ));
            }
            continue;
        }
        for (t, path) in files {
            match associate(&[t], &stamps, args.max_dt, 0.0).first() {
                Some(m) => maps.entry(m.second).or_default().push((kind, path)),
                // Labels are not warned about: the frame's depth map already was.
                None if matches!(kind, KeyframeMap::Labels | KeyframeMap::PredictedLabels) => {}
                None => report.warnings.push(format!(
                    "{}: no dataset frame within {} s",
                    path.display(),
                    args.max_dt
                )),
            }
        }
    }
    let has = |kind| maps.values().flatten().any(|(k, _)| *k == kind);
    let (with_depth, with_prediction, with_labels, with_predicted_labels) = (
        has(KeyframeMap::Depth),
        has(KeyframeMap::Prediction),
        has(KeyframeMap::Labels),
        has(KeyframeMap::PredictedLabels),
    );
    // The point map, where the run has one and the truth has depth: its keyframes by frame.
    let mut point_map = PointMap::default();
    let mut surfaces: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    if info.has_depth && run.join("keyframes/index.json").is_file() {
        (point_map, _) = crate::map::load_point_map(run, crate::map::DEFAULT_STRIDE)?;
        for surface in point_map.keyframes.values() {
            match associate(&[surface.timestamp], &stamps, args.max_dt, 0.0).first() {
                Some(m) => surfaces.entry(m.second).or_default().push(surface.id),
                None => report.warnings.push(format!(
                    "keyframe {} ({:.6}): no dataset frame within {} s; its map points are not scored",
                    surface.id, surface.timestamp, args.max_dt
                )),
            }
        }
    }
    let (mut depth, mut prediction) = (DepthAccumulator::default(), DepthAccumulator::default());
    let (mut confusion, mut predicted_confusion) =
        (ConfusionMatrix::default(), ConfusionMatrix::default());
    let mut map_points = MapAccumulator::default();
    // Each scored keyframe's sampled true labels, for the labels seen from other keyframes.
    let mut true_labels: BTreeMap<usize, Vec<u8>> = BTreeMap::new();
    let load = Load {
        depth: with_depth || with_prediction || !surfaces.is_empty(),
        labels: with_labels || with_predicted_labels,
    };
    let wanted: BTreeSet<usize> = maps.keys().chain(surfaces.keys()).copied().collect();
    truth.visit(&wanted, load, |frame| {
        for id in surfaces.get(&frame.index).into_iter().flatten() {
            let surface = &point_map.keyframes[id];
            match crate::eval_map::samples(surface, frame, crate::map::DEFAULT_STRIDE) {
                Ok(samples) => {
                    map_points.add(&samples);
                    true_labels.insert(*id, samples.iter().map(|s| s.truth_label).collect());
                }
                Err(why) => report.warnings.push(format!(
                    "keyframe {}: {why}; its map points are not scored",
                    surface.id
                )),
            }
        }
        for (kind, path) in maps.get(&frame.index).into_iter().flatten() {
            let name = path.display().to_string();
            match (kind, &frame.depth, &frame.labels) {
                (KeyframeMap::Labels, _, Some(truth)) => {
                    confusion.add(&load_labels(path)?, truth, &name)?;
                }
                (KeyframeMap::PredictedLabels, _, Some(truth)) => {
                    predicted_confusion.add(&load_labels(path)?, truth, &name)?;
                }
                (KeyframeMap::Depth | KeyframeMap::Prediction, Some(truth), _) => {
                    // Run folders use the TUM convention whatever the dataset's scale.
                    let map =
                        depth_to_metres(&load_depth_raw(path)?, crate::keyframe_maps::DEPTH_SCALE);
                    let acc = if *kind == KeyframeMap::Depth {
                        &mut depth
                    } else {
                        &mut prediction
                    };
                    acc.add(&map, truth, &name)?;
                }
                _ => {}
            }
        }
        Ok(())
    })?;
    report.depth = with_depth.then(|| depth.metrics());
    report.prediction_depth = with_prediction.then(|| prediction.metrics());
    if with_labels {
        report.segmentation = Some(SegmentationReport {
            metrics: confusion.metrics(),
            confusion,
        });
    }
    if with_predicted_labels {
        report.prediction_segmentation = Some(SegmentationReport {
            metrics: predicted_confusion.metrics(),
            confusion: predicted_confusion,
        });
    }
    // Each pair of keyframes that see the same place, both ways.
    for (&id, surface) in &point_map.keyframes {
        for other in point_map.revisit_candidates(id, &RevisitOptions::default()) {
            let o = &point_map.keyframes[&other];
            for (a, b) in [(surface, o), (o, surface)] {
                if let Some(truth) = true_labels.get(&b.id) {
                    let (checked, right) = crate::eval_map::labels_in_other_view(a, b, truth);
                    map_points.add_other_view(checked, right);
                }
            }
        }
    }
    report.map = map_points.metrics();
    Ok(())
}

/// Depth and labels predicted per frame (`cnnslam predict`), matched to the dataset's frames
/// by name, against its ground truth.
fn prediction_scores(dataset: &Path, dir: &Path, report: &mut Report) -> Result<()> {
    if !dir.is_dir() {
        bail!("{}: not a folder of predictions", dir.display());
    }
    let sequence = open(dataset, &OpenOptions::default())?;
    report.ground_truth = dataset.display().to_string();
    report.estimate = dir.display().to_string();
    let (mut depth, mut confusion) = (DepthAccumulator::default(), ConfusionMatrix::default());
    let (mut depth_maps, mut label_maps) = (0usize, 0usize);
    for (i, name) in sequence.names().iter().enumerate() {
        let (d, l) = (
            dir.join(format!("{name}.png")),
            dir.join(format!("{name}_labels.png")),
        );
        if !d.is_file() && !l.is_file() {
            continue;
        }
        let frame = sequence.frame(i)?;
        if let (true, Some(truth)) = (d.is_file(), &frame.depth) {
            let predicted =
                depth_to_metres(&load_depth_raw(&d)?, crate::keyframe_maps::DEPTH_SCALE);
            depth.add(&predicted, truth, &d.display().to_string())?;
            depth_maps += 1;
        }
        if let (true, Some(truth)) = (l.is_file(), &frame.labels) {
            confusion.add(&load_labels(&l)?, truth, &l.display().to_string())?;
            label_maps += 1;
        }
    }
    if depth_maps + label_maps == 0 {
        bail!(
            "{}: no predictions named like the frames of {} (expected e.g. {}.png)",
            dir.display(),
            dataset.display(),
            sequence.names().first().map_or("NAME", String::as_str)
        );
    }
    if depth_maps > 0 {
        report.prediction_depth = Some(depth.metrics());
    }
    if label_maps > 0 {
        report.segmentation = Some(SegmentationReport {
            metrics: confusion.metrics(),
            confusion,
        });
    }
    Ok(())
}

/// The scores of a run folder against its dataset with the default options (the demo's
/// summary).
pub fn score_run(dataset: &Path, run: &Path) -> Result<Report> {
    let truth = TruthArgs {
        dataset: Some(dataset.to_owned()),
        mcap_in: None,
        topics: crate::bag::TopicArgs::default(),
        calib: None,
    };
    let mut report = Report::default();
    run_scores(&truth, &Scoring::default(), run, &mut report)?;
    Ok(report)
}

pub fn run(args: &EvalArgs) -> Result<()> {
    let (files, scoring) = match &args.what {
        EvalCommand::Trajectory { files, scoring, .. }
        | EvalCommand::Run { files, scoring, .. } => (files, Some(scoring)),
        EvalCommand::Predictions { files, .. } => (files, None),
    };
    if let Some(scoring) = scoring {
        scoring.check()?;
    }
    let plot_files = scoring.into_iter().flat_map(Scoring::plot_files);
    for path in [files.json.clone(), files.markdown.clone()]
        .into_iter()
        .flatten()
        .chain(plot_files)
    {
        crate::outputs::prepare_file(&path, files.force)?;
    }
    let mut report = Report::default();
    match &args.what {
        EvalCommand::Trajectory {
            gt, est, scoring, ..
        } => {
            report.ground_truth = gt.display().to_string();
            report.estimate = est.display().to_string();
            let g = read_poses(gt, &mut report.warnings)?;
            let e = read_poses(est, &mut report.warnings)?;
            trajectory_scores(&g, &e, scoring, &mut report)?;
        }
        EvalCommand::Run {
            run,
            truth,
            scoring,
            ..
        } => run_scores(truth, scoring, run, &mut report)?,
        EvalCommand::Predictions {
            predictions,
            dataset,
            ..
        } => prediction_scores(dataset, predictions, &mut report)?,
    }
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    crate::say!("{}", table(&report, false).trim_end());
    if let Some(path) = &files.json {
        write_atomic(path, serde_json::to_string_pretty(&report)?.as_bytes())?;
    }
    if let Some(path) = &files.markdown {
        write_atomic(path, table(&report, true).as_bytes())?;
    }
    Ok(())
}

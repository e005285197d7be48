//! `cnnslam predict`: a predictor on images or a dataset, writing what it predicts — depth as
//! TUM 16-bit PNGs (5000 = 1 m) and labels as 8-bit PNGs, named like the input — so that a
//! network can be scored alone (`cnnslam eval predictions --dataset D --predictions OUT`) or replayed
//! (`cnnslam run --depth files:OUT`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Result};
use clap::Args;
use cnnslam_core::{Frame, Intrinsics};
use cnnslam_dataset::{
    frame_name, image_files, load_rgb, open, Format, Load, OpenOptions, Sequence,
};
use cnnslam_predict::most_probable;
use cnnslam_system::SlamConfig;

use crate::info::FormatArg;
use crate::keyframe_maps::{depth_png, labels_png, DEPTH_SCALE};
use crate::predictors::{parse_labels, parse_source, Labels, Source};

#[derive(Args, Debug)]
pub struct PredictArgs {
    /// A folder of colour images (PNG or JPEG; or its `rgb/` sub-folder), predicted in the
    /// order `cnnslam run` reads an image folder.
    #[arg(long, required_unless_present = "dataset", conflicts_with = "dataset")]
    pub images: Option<PathBuf>,
    /// A dataset folder (any format `cnnslam info` reads).
    #[arg(long)]
    pub dataset: Option<PathBuf>,
    /// The dataset's layout (detected when omitted).
    #[arg(long, value_enum, requires = "dataset")]
    pub format: Option<FormatArg>,
    /// Output folder (created; must be empty if it exists, unless --force).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace the maps of an earlier `predict` in --out (a folder holding other files is
    /// refused).
    #[arg(long)]
    pub force: bool,
    /// The depth predictor (as `cnnslam run --depth`); gt and degraded-gt need --dataset.
    #[arg(long, default_value = "cnn", value_parser = parse_source)]
    pub depth: Source,
    /// The label predictor (as `cnnslam run --labels`).
    #[arg(long, default_value = "auto", value_parser = parse_labels)]
    pub labels: Labels,
    /// Predict every n-th frame only.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub every: u64,
    /// Stop after this many predictions.
    #[arg(long)]
    pub max_frames: Option<usize>,
    /// No progress bar or progress lines.
    #[arg(long)]
    pub quiet: bool,
    /// Seconds between the progress lines written when stderr is not a terminal; 0: none.
    #[arg(long, default_value_t = 10.0, value_name = "SECONDS", value_parser = crate::progress::parse_seconds, allow_negative_numbers = true)]
    pub progress_every: f64,
}

/// Colour images of a folder as frames named by their file stems.
struct ImageFolder {
    files: Vec<PathBuf>,
    next: usize,
}

impl ImageFolder {
    /// The images in the order `cnnslam run` reads an image folder (`image_files`).
    fn open(dir: &Path) -> Result<Self> {
        let files = image_files(dir)?;
        if files.is_empty() {
            bail!("{}: no PNG or JPEG images", dir.display());
        }
        Ok(Self { files, next: 0 })
    }

    fn next_frame(&mut self) -> Option<Result<Frame>> {
        let path = self.files.get(self.next)?.clone();
        let index = self.next;
        self.next += 1;
        Some(
            load_rgb(&path)
                .map_err(anyhow::Error::from)
                .map(|rgb| Frame {
                    index,
                    #[expect(clippy::cast_precision_loss)]
                    timestamp: index as f64,
                    name: frame_name(&path),
                    rgb,
                    depth: None,
                    labels: None,
                    world_from_camera: None,
                }),
        )
    }
}

pub fn run(args: &PredictArgs) -> Result<()> {
    if args.images.is_some()
        && (args.depth.needs_truth()
            || args.labels.needs_truth()
            || matches!(args.depth, Source::Files(_)))
    {
        bail!(
            "--images has no ground truth or camera: use --depth cnn or onnx:MODEL.onnx, or --dataset"
        );
    }
    let predictor = crate::predictors::open(&args.depth, &args.labels, &SlamConfig::defaults()?)?;
    crate::outputs::prepare_folder(&args.out, args.force, |name| {
        name.ends_with(".png") || name == "prediction.toml"
    })?;

    let mut images = args.images.as_deref().map(ImageFolder::open).transpose()?;
    let mut sequence = match &args.dataset {
        Some(dir) => {
            let options = OpenOptions {
                format: args.format.map(Format::from),
                ..OpenOptions::default()
            };
            let mut s = open(dir, &options)?;
            let truth = args.depth.needs_truth() || args.labels.needs_truth();
            s.set_load(Load {
                depth: truth,
                labels: truth && s.info().has_labels,
            });
            Some(s)
        }
        None => None,
    };
    let total = match (&images, &sequence) {
        (Some(i), _) => i.files.len(),
        (_, Some(s)) => s.len(),
        _ => 0,
    };
    let wanted = total
        .div_ceil(usize::try_from(args.every)?)
        .min(args.max_frames.unwrap_or(usize::MAX));
    let mut progress =
        crate::progress::Progress::new(wanted, "image", args.quiet, args.progress_every);
    let (mut written, mut with_labels, mut seconds, mut f_train) = (0usize, 0usize, 0.0f64, None);
    let mut position = 0u64;
    while written < wanted && !cnnslam_interrupt::requested() {
        let frame = match (&mut images, &mut sequence) {
            (Some(i), _) => i.next_frame(),
            (_, Some(s)) => s.next_frame().map(|f| f.map_err(anyhow::Error::from)),
            _ => None,
        };
        let Some(frame) = frame else { break };
        let frame = frame?;
        position += 1;
        if !(position - 1).is_multiple_of(args.every) {
            continue;
        }
        let k = match &sequence {
            Some(s) => s.info().calibration.intrinsics,
            // Networks do not use the camera; the image size is what they need.
            None => Intrinsics {
                fx: f64::from(frame.rgb.width()),
                fy: f64::from(frame.rgb.width()),
                cx: f64::from(frame.rgb.width()) / 2.0,
                cy: f64::from(frame.rgb.height()) / 2.0,
                width: frame.rgb.width(),
                height: frame.rgb.height(),
            },
        };
        let started = Instant::now();
        let p = predictor.predict(&frame, &k)?;
        seconds += started.elapsed().as_secs_f64();
        if p.values != cnnslam_predict::DepthValues::Metric {
            bail!(
                "--depth {} gives relative depth (inverse depth up to a scale and shift), which has no metres to write as a depth PNG; run it with `cnnslam run`, which aligns each keyframe to the map",
                args.depth.name()
            );
        }
        let stem = if frame.name.is_empty() {
            format!("{:.6}", frame.timestamp)
        } else {
            frame.name.clone()
        };
        depth_png(
            &p.depth,
            p.width,
            p.height,
            &args.out.join(format!("{stem}.png")),
        )?;
        if let Some(classes) = &p.classes {
            labels_png(
                &most_probable(classes),
                p.width,
                p.height,
                &args.out.join(format!("{stem}_labels.png")),
            )?;
            with_labels += 1;
        }
        f_train.get_or_insert(p.f_train);
        written += 1;
        progress.step("");
    }
    progress.finish();
    // So that `--depth files:OUT` replays these predictions with the right eq. 5.5 rescale.
    let settings = format!(
        "# written by cnnslam predict --depth {}\ndepth_scale = {DEPTH_SCALE}\nf_train = {}\n",
        args.depth.name(),
        f_train.unwrap_or(0.0)
    );
    if f_train.is_some() {
        cnnslam_dataset::write_atomic(&args.out.join("prediction.toml"), settings.as_bytes())?;
    }
    #[expect(clippy::cast_precision_loss)]
    let per_image = 1000.0 * seconds / written.max(1) as f64;
    say!(
        "wrote {written} depth maps ({with_labels} with labels) to {}; {per_image:.1} ms per prediction ({})",
        args.out.display(),
        predictor.name()
    );
    if written < wanted && cnnslam_interrupt::requested() {
        return Err(cnnslam_interrupt::Interrupted {
            kept: format!(
                "{} has the first {written} of {wanted} predictions",
                args.out.display()
            ),
        }
        .into());
    }
    Ok(())
}

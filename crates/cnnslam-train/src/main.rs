//! `cnnslam-train`: trains the depth and segmentation network on rooms rendered by
//! `cnnslam synth --rooms N --views M` and scores it on held-out rooms after every epoch.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use burn::prelude::*;
use clap::Parser;
use cnnslam_train::checkpoint;
use cnnslam_train::data::{
    batch, class_frequencies, load_recording, load_views, median_frequency_weights, Augmentation,
    View,
};
use cnnslam_train::evaluate::score;
use cnnslam_train::model::{EncoderKind, FcrnConfig, TrainedNetwork};
use cnnslam_train::plot::{loss_curves, parse_log, EpochScores, LossLog};
use cnnslam_train::pretrained::load_imagenet_encoder;
use cnnslam_train::resume::{self, EpochState};
use cnnslam_train::train::{Trainer, Weights};
use indicatif::{ProgressBar, ProgressStyle};
use rand::seq::SliceRandom;
use rand::SeedableRng;

/// Train the FCRN-style depth and segmentation network on synthetic rooms.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Folders of training rooms (`cnnslam synth --rooms N --views M --out DIR`; use seeds the
    /// evaluation presets do not use), one or more.
    #[arg(long, num_args = 1.., required_unless_present_any = ["replot", "continue_run"])]
    data: Vec<PathBuf>,
    /// Folders of held-out rooms, scored after every epoch.
    #[arg(long, num_args = 1..)]
    holdout: Vec<PathBuf>,
    /// Real recordings with depth (a TUM RGB-D folder, …), scored after every epoch against
    /// their sensor's depth, predictions rescaled by eq. 5.5 (`real.csv`); never trained on.
    #[arg(long, num_args = 1..)]
    real: Vec<PathBuf>,
    /// Score every N-th frame of the `--real` recordings.
    #[arg(long, default_value_t = 10)]
    real_every: usize,
    /// Class weights of the cross-entropy: all 1 (`none`), or median frequency balancing over
    /// the training views (`median-frequency`: rare classes count as much as common ones).
    #[arg(long, value_enum, default_value = "none")]
    class_balance: ClassBalance,
    /// A real camera's faults drawn per crop: motion and lens blur, exposure, vignetting, tone
    /// curve, saturation, noise, JPEG (`camera::CameraEffects`).
    #[arg(long)]
    camera_effects: bool,
    /// Output folder (created; must not exist): checkpoints and the loss log.
    #[arg(long, required_unless_present_any = ["replot", "continue_run"])]
    out: Option<PathBuf>,
    /// Only redraw RUN/losses.png from RUN/losses.csv (a run of an older binary, or resumed).
    #[arg(long, value_name = "RUN", conflicts_with_all = ["data", "out", "resume", "continue_run"])]
    replot: Option<PathBuf>,
    /// Weights to start from: a checkpoint of an earlier run, or (built with `--features onnx`)
    /// a graph written by `cnnslam-export`, such as the shipped `models/fcrn-small.onnx`; a new
    /// run with its own Adam.
    #[arg(long)]
    resume: Option<PathBuf>,
    /// Go on with an interrupted or finished run in its folder, from its last complete epoch,
    /// exactly as if it had not stopped: its own arguments, weights, Adam state, random
    /// generator and loss log (only --epochs may be given, to train for longer).
    #[arg(
        long = "continue",
        value_name = "RUN",
        conflicts_with_all = [
            "data", "holdout", "out", "resume", "batch", "lr", "halve_every", "class_weight",
            "task", "encoder", "pretrained", "freeze_encoder", "base_channels", "crop_width", "crop_height", "seed", "real", "real_every",
            "class_balance", "camera_effects", "gradient_loss"
        ]
    )]
    continue_run: Option<PathBuf>,
    /// Epochs in all (default 10).
    #[arg(long)]
    epochs: Option<usize>,
    #[arg(long, default_value_t = 8)]
    batch: usize,
    /// Adam's learning rate, halved every `--halve-every` epochs.
    #[arg(long, default_value_t = 1e-3)]
    lr: f64,
    #[arg(long, default_value_t = 4)]
    halve_every: usize,
    /// Weight of the class loss against the depth loss.
    #[arg(long, default_value_t = 0.5)]
    class_weight: f32,
    /// Weight of the gradient matching of log depth (`loss::log_gradient_matching`, over four
    /// scales) added to BerHu in the depth loss: the shape of the depth, whatever its scale.
    /// 0 (the default): BerHu alone, as FCRN.
    #[arg(long, default_value_t = 0.0)]
    gradient_loss: f32,
    /// What to train: both heads on the shared network (`both`), or one alone (`depth`,
    /// `labels`: two separate networks, for the comparison of docs/model.md).
    #[arg(long, value_enum, default_value = "both")]
    task: Task,
    /// The encoder: a reduced ResNet from random weights (`resnet`, the shipped network's), or
    /// EfficientNet-Lite0 with skips into the decoder (`efficient-lite0`), which `--pretrained`
    /// starts from ImageNet weights.
    #[arg(long, value_enum, default_value = "resnet")]
    encoder: EncoderKind,
    /// ImageNet weights for the `efficient-lite0` encoder: the PyTorch file that
    /// `datasets-scripts/imagenet_weights.sh` fetches (the decoder starts random).
    #[arg(long, requires = "encoder", conflicts_with = "resume")]
    pretrained: Option<PathBuf>,
    /// Train the decoder and heads only: the encoder (the ImageNet weights of `--pretrained`)
    /// is run as it is, its batch norm on its own statistics.
    #[arg(long)]
    freeze_encoder: bool,
    /// Channels of the first ResNet stage (doubling per stage); with `efficient-lite0` the
    /// decoder starts at 16 × this many.
    #[arg(long, default_value_t = 16)]
    base_channels: usize,
    /// Network input (random crops of the halved views), pixels; multiples of 32.
    #[arg(long, default_value_t = 288)]
    crop_width: usize,
    #[arg(long, default_value_t = 224)]
    crop_height: usize,
    /// Seed of the initial weights, the order of the views and the augmentations.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum ClassBalance {
    None,
    MedianFrequency,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum Task {
    Both,
    Depth,
    Labels,
}

fn main() {
    let args = Args::parse();
    // An interrupt stops training at the next batch; the finished epochs are on disk.
    if let Err(e) = cnnslam_interrupt::install(cnnslam_interrupt::Stop::Graceful) {
        eprintln!("warning: {e}");
    }
    if let Err(e) = run(&args) {
        if e.downcast_ref::<cnnslam_interrupt::Interrupted>().is_some() {
            eprintln!("{e:#}");
            std::process::exit(i32::from(cnnslam_interrupt::EXIT_CODE));
        }
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(args: &Args) -> Result<()> {
    if let Some(run) = &args.replot {
        let log = run.join("losses.csv");
        let text =
            fs::read_to_string(&log).with_context(|| format!("cannot read {}", log.display()))?;
        let curves = parse_log(&text).map_err(|e| anyhow::anyhow!("{}: {e}", log.display()))?;
        let path = run.join("losses.png");
        loss_curves(
            &curves.depth,
            &curves.classes,
            curves.steps_per_epoch,
            &curves.scores,
            &path,
        )?;
        eprintln!("wrote {}", path.display());
        return Ok(());
    }
    if let Some(run) = &args.continue_run {
        let path = run.join(ARGS_FILE);
        let text =
            fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
        let argv: Vec<String> = serde_json::from_str(&text)
            .with_context(|| format!("{}: expected the run's arguments", path.display()))?;
        let mut original = Args::try_parse_from(&argv)
            .with_context(|| format!("{}: not the arguments of a run", path.display()))?;
        if args.epochs.is_some() {
            original.epochs = args.epochs;
        }
        return train(&original, Some(run));
    }
    train(args, None)
}

/// The run's own arguments (JSON), read back by `--continue`.
const ARGS_FILE: &str = "args.json";

/// A new run into `--out`, or `continuing` the run in that folder.
fn train(args: &Args, continuing: Option<&Path>) -> Result<()> {
    let out = continuing.unwrap_or(args.out.as_deref().unwrap_or(Path::new(".")));
    if continuing.is_none() && out.exists() {
        bail!(
            "{} exists; choose a new --out folder (nothing was overwritten)",
            out.display()
        );
    }
    let epochs = args.epochs.unwrap_or(10);
    let stride = cnnslam_train::model::STRIDE;
    if !args.crop_width.is_multiple_of(stride)
        || !args.crop_height.is_multiple_of(stride)
        || args.batch == 0
    {
        bail!("--crop-width and --crop-height must be multiples of 32, --batch at least 1");
    }
    if !(args.gradient_loss.is_finite() && args.gradient_loss >= 0.0) {
        bail!(
            "--gradient-loss must be 0 or more, got {}",
            args.gradient_loss
        );
    }
    let views = load_all(&args.data)?;
    let holdout = load_all(&args.holdout)?;
    let mut real = Vec::new();
    for folder in &args.real {
        real.push((
            folder.clone(),
            load_recording(folder, args.real_every).map_err(anyhow::Error::msg)?,
        ));
    }
    if let Some(v) = views.first() {
        if v.width < args.crop_width || v.height < args.crop_height {
            bail!(
                "views are {}x{} after halving, smaller than the {}x{} crop",
                v.width,
                v.height,
                args.crop_width,
                args.crop_height
            );
        }
    }
    let command: Vec<String> = std::env::args().collect();
    if continuing.is_none() {
        fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
        // The exact command, so that a checkpoint can be reproduced, and the arguments for
        // `--continue`.
        fs::write(out.join("command.txt"), command.join(" ") + "\n")
            .with_context(|| format!("cannot write {}", out.join("command.txt").display()))?;
        fs::write(out.join(ARGS_FILE), serde_json::to_string(&command)?)
            .with_context(|| format!("cannot write {}", out.join(ARGS_FILE).display()))?;
    }
    let config = FcrnConfig::new()
        .with_encoder(args.encoder)
        .with_base_channels(args.base_channels);
    let Some(first) = views.first() else {
        bail!("no training views");
    };
    if let Some(v) = views.iter().find(|v| {
        (v.fx - first.fx).abs() > 1e-9 || (v.width, v.height) != (first.width, first.height)
    }) {
        bail!(
            "the training views mix cameras ({}x{} fx {} and {}x{} fx {}): one network learns one camera's metric depth",
            first.width, first.height, first.fx, v.width, v.height, v.fx
        );
    }
    let trained = TrainedNetwork {
        network: config.clone(),
        f_train: first.fx,
        width: first.width,
        height: first.height,
    };
    let info_path = out.join("network.json");
    trained
        .save(&info_path)
        .with_context(|| format!("cannot write {}", info_path.display()))?;
    let device = Device::flex().autodiff();
    device.seed(args.seed);
    let mut model = config.init(&device);
    if let Some(path) = &args.resume {
        checkpoint::load(&mut model, path).map_err(anyhow::Error::msg)?;
    }
    // A continued run's weights come from its checkpoint, whatever it started from.
    if let (Some(path), None) = (&args.pretrained, continuing) {
        load_imagenet_encoder(&mut model, path).map_err(anyhow::Error::msg)?;
    }
    let weights = match args.task {
        Task::Both => Weights {
            depth: 1.0,
            classes: args.class_weight,
            gradient: args.gradient_loss,
        },
        Task::Depth => Weights {
            depth: 1.0,
            classes: 0.0,
            gradient: args.gradient_loss,
        },
        Task::Labels => Weights {
            depth: 0.0,
            classes: 1.0,
            gradient: 0.0,
        },
    };
    let mut trainer = Trainer::new(model, weights);
    trainer.frozen_encoder = args.freeze_encoder;
    // Where the loop starts: epoch 0 of a new run, or the last complete epoch of the one
    // continued (its weights, Adam state and generator).
    let start = match continuing {
        Some(run) => continue_from(run, &mut trainer, views.len(), epochs, &command)?,
        None => EpochState {
            epoch: 0,
            step: 0,
            rng: rand_pcg::Pcg64Mcg::seed_from_u64(args.seed),
            order: (0..views.len()).collect(),
        },
    };
    let EpochState {
        epoch: done,
        mut step,
        mut rng,
        mut order,
    } = start;
    let class_weights = match args.class_balance {
        ClassBalance::None => [1.0; 4],
        ClassBalance::MedianFrequency => median_frequency_weights(class_frequencies(&views)),
    };
    let aug = Augmentation {
        width: args.crop_width,
        height: args.crop_height,
        random: true,
        max_zoom: 1.5,
        max_rotation_deg: 5.0,
        camera_effects: args.camera_effects,
        class_weights,
    };
    let (mut log, earlier) = open_log(&out.join("losses.csv"), continuing.map(|_| done))?;
    let steps_per_epoch = views.len().div_ceil(args.batch);
    eprintln!(
        "network: {} parameters; {} training views, {} held out, {} real; {} epochs of {steps_per_epoch} batches; class weights {class_weights:?}",
        trainer.model.num_params(),
        views.len(),
        holdout.len(),
        real.iter().map(|(_, v)| v.len()).sum::<usize>(),
        epochs,
    );
    let mut real_log = open_real_log(&out.join(REAL_LOG), continuing.map(|_| done), &real)?;
    let (mut depth_losses, mut class_losses, mut history) =
        (earlier.depth, earlier.classes, earlier.scores);
    for epoch in done + 1..=epochs {
        order.shuffle(&mut rng);
        #[expect(clippy::cast_possible_truncation, clippy::cast_possible_wrap)]
        let lr = args.lr * 0.5f64.powi(((epoch - 1) / args.halve_every.max(1)) as i32);
        let bar = ProgressBar::new(steps_per_epoch as u64).with_style(
            ProgressStyle::with_template(
                "epoch {prefix} {bar:30} {pos}/{len} batches {per_sec} {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar.set_prefix(epoch.to_string());
        for chunk in order.chunks(args.batch) {
            if cnnslam_interrupt::requested() {
                bar.abandon();
                return Err(cnnslam_interrupt::Interrupted {
                    kept: format!(
                        "{} has epochs 1–{} (epoch {epoch} was cut short); `cnnslam-train --continue {}` goes on from there",
                        out.display(),
                        epoch - 1,
                        out.display()
                    ),
                }
                .into());
            }
            let members: Vec<&View> = chunk.iter().map(|&i| &views[i]).collect();
            let b = batch(&members, &aug, &mut rng, &device);
            let l = trainer.step(&b, lr);
            step += 1;
            writeln!(log, "{epoch},{step},{},{},,,,,,", l.depth, l.classes)?;
            depth_losses.push(l.depth);
            class_losses.push(l.classes);
            bar.set_message(format!("depth {:.3} classes {:.3}", l.depth, l.classes));
            bar.inc(1);
        }
        bar.finish();
        let state = EpochState {
            epoch,
            step,
            rng: rng.clone(),
            order: order.clone(),
        };
        resume::save_epoch(out, &trainer, &state).map_err(anyhow::Error::msg)?;
        if !holdout.is_empty() {
            let inference = trainer.model.valid();
            let s = score(&inference, &holdout, trained.f_train, &Device::flex())
                .map_err(anyhow::Error::msg)?;
            let (d, g) = (&s.depth, &s.segmentation);
            eprintln!(
                "epoch {epoch}: held out (depth on {:.1} % of pixels) rel {:.3}, δ1 {:.3}, rmse {:.3} m, {:.1} % within 10 %; pixel accuracy {:.1} %, mean IoU {:.1} %",
                coverage(d),
                d.rel,
                d.delta1,
                d.rmse,
                d.accurate_percent,
                100.0 * g.pixel_accuracy,
                100.0 * g.mean_iou
            );
            writeln!(
                log,
                "{epoch},{step},,,{},{},{},{},{},{}",
                d.rel, d.delta1, d.rmse, d.accurate_percent, g.pixel_accuracy, g.mean_iou
            )?;
            history.push(EpochScores {
                epoch,
                rel: d.rel,
                delta1: d.delta1,
                pixel_accuracy: g.pixel_accuracy,
                mean_iou: g.mean_iou,
            });
        }
        if let Some(log) = &mut real_log {
            let inference = trainer.model.valid();
            for (folder, views) in &real {
                let d = score(&inference, views, trained.f_train, &Device::flex())
                    .map_err(anyhow::Error::msg)?
                    .depth;
                eprintln!(
                    "epoch {epoch}: {} (depth on {:.1} % of pixels) rel {:.3}, δ1 {:.3}, rmse {:.3} m, {:.1} % within 10 %",
                    folder.display(),
                    coverage(&d),
                    d.rel,
                    d.delta1,
                    d.rmse,
                    d.accurate_percent
                );
                writeln!(
                    log,
                    "{epoch},{},{},{},{},{}",
                    folder.display(),
                    d.rel,
                    d.delta1,
                    d.rmse,
                    d.accurate_percent
                )?;
            }
        }
        loss_curves(
            &depth_losses,
            &class_losses,
            steps_per_epoch,
            &history,
            &out.join("losses.png"),
        )?;
    }
    eprintln!("wrote {}", out.display());
    Ok(())
}

/// The last complete epoch of `run`, loaded into `trainer`: where a continued run starts.
fn continue_from(
    run: &Path,
    trainer: &mut Trainer,
    views: usize,
    epochs: usize,
    command: &[String],
) -> Result<EpochState> {
    let Some(epoch) = resume::latest_epoch(run) else {
        bail!(
            "{}: no complete epoch to continue from (model-, optimizer-epoch-NNN.bpk and state-epoch-NNN.json)",
            run.display()
        );
    };
    let state = resume::load_epoch(run, epoch, trainer).map_err(anyhow::Error::msg)?;
    if state.order.len() != views {
        bail!(
            "{}: the run had {} training views, its data folders now hold {views}",
            run.display(),
            state.order.len(),
        );
    }
    if epoch >= epochs {
        bail!(
            "{}: already trained for {epoch} epochs; give --epochs above {epoch} to go on",
            run.display()
        );
    }
    let path = run.join("command.txt");
    let mut file = fs::OpenOptions::new()
        .append(true)
        .open(&path)
        .with_context(|| format!("cannot append to {}", path.display()))?;
    writeln!(
        file,
        "# continued after epoch {epoch}: {}",
        command.join(" ")
    )?;
    eprintln!("continuing {} after epoch {epoch}", run.display());
    Ok(state)
}

/// `losses.csv` opened for appending: new (a header only), or, continuing after epoch `done`,
/// with the rows of the finished epochs, which are returned for the plot (an interrupted
/// epoch's rows are dropped).
fn open_log(path: &Path, done: Option<usize>) -> Result<(fs::File, LossLog)> {
    let (kept, earlier) = match done {
        Some(epoch) => {
            let text = fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            let kept = resume::log_through(&text, epoch);
            let earlier =
                parse_log(&kept).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
            (kept, earlier)
        }
        None => (
            "epoch,step,depth_loss,class_loss,holdout_rel,holdout_delta1,holdout_rmse,holdout_accurate_percent,holdout_pixel_accuracy,holdout_mean_iou\n".to_owned(),
            LossLog::default(),
        ),
    };
    fs::write(path, &kept).with_context(|| format!("cannot write {}", path.display()))?;
    let file = fs::OpenOptions::new()
        .append(true)
        .open(path)
        .with_context(|| format!("cannot append to {}", path.display()))?;
    Ok((file, earlier))
}

/// The real recordings' scores per epoch (`--real`).
const REAL_LOG: &str = "real.csv";

/// `real.csv` opened for appending (none without `--real`): new with its header, or,
/// continuing after epoch `done`, with the rows of the finished epochs.
fn open_real_log(
    path: &Path,
    done: Option<usize>,
    real: &[(PathBuf, Vec<View>)],
) -> Result<Option<fs::File>> {
    if real.is_empty() {
        return Ok(None);
    }
    let header = "epoch,recording,rel,delta1,rmse,accurate_percent\n";
    let kept = match done {
        Some(epoch) => {
            let text = fs::read_to_string(path).unwrap_or_else(|_| header.to_owned());
            resume::log_through(&text, epoch)
        }
        None => header.to_owned(),
    };
    fs::write(path, &kept).with_context(|| format!("cannot write {}", path.display()))?;
    let file = fs::OpenOptions::new()
        .append(true)
        .open(path)
        .with_context(|| format!("cannot append to {}", path.display()))?;
    Ok(Some(file))
}

fn load_all(folders: &[PathBuf]) -> Result<Vec<View>> {
    let mut views = Vec::new();
    for folder in folders {
        views.extend(load_views(folder).map_err(anyhow::Error::msg)?);
    }
    Ok(views)
}

/// The share of ground-truth pixels the network gave a positive depth, %.
fn coverage(d: &cnnslam_eval::DepthMetrics) -> f64 {
    #[expect(clippy::cast_precision_loss)]
    let share = 100.0 * d.valid_pixels as f64 / d.gt_pixels.max(1) as f64;
    share
}

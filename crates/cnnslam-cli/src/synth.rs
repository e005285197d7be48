//! `cnnslam synth`: render a preset of the synthetic suite (or a config file) to disk.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{anyhow, bail, Context, Result};
use clap::{Args, ValueEnum};
use cnnslam_core::{Calibration, Pose};
use cnnslam_dataset::{parse_trajectory, read_calibration, Layout, SequenceWriter};
use cnnslam_synth::{
    check_daylight, check_surface_detail, embedded_trajectory, preset, PathKind, RenderedFrame,
    SynthConfig, Synthesizer, ViewSpread, PRESETS,
};

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum LayoutArg {
    /// TUM RGB-D layout (rgb.txt, depth.txt, groundtruth.txt).
    Tum,
    /// ICL-NUIM TUM-compatible layout (associations.txt, *.gt.freiburg, negative fy).
    Icl,
}

#[derive(Args, Debug)]
pub struct SynthArgs {
    /// A preset of the suite (see --list).
    #[arg(long, conflicts_with = "config")]
    pub preset: Option<String>,
    /// A sequence config file in the presets' TOML format.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output folder (created; must be empty if it exists, unless --force).
    #[arg(long, required_unless_present = "list")]
    pub out: Option<PathBuf>,
    /// Replace an earlier sequence in --out (only what `synth` writes; a folder holding other
    /// files is refused) and the --preview file.
    #[arg(long)]
    pub force: bool,
    /// Render a new room and path of the same kind.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Number of frames.
    #[arg(long)]
    pub frames: Option<usize>,
    /// Image width (intrinsics are rescaled).
    #[arg(long)]
    pub width: Option<u32>,
    /// Image height (intrinsics are rescaled).
    #[arg(long)]
    pub height: Option<u32>,
    /// Intrinsics from a calibration file (YAML or TOML) instead of the preset's camera.
    #[arg(long)]
    pub calib: Option<PathBuf>,
    /// Replay this TUM trajectory file instead of the preset's path.
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
    /// Layout of the written sequence.
    #[arg(long, value_enum, default_value = "tum")]
    pub layout: LayoutArg,
    /// Render this many random views of the room instead of the camera path (training data).
    #[arg(long)]
    pub views: Option<usize>,
    /// With --views: the steepest look down of a view, degrees (default 46).
    #[arg(long, value_name = "DEG", requires = "views")]
    pub view_down: Option<f64>,
    /// With --views: the steepest look up of a view, degrees (default 11).
    #[arg(long, value_name = "DEG", requires = "views")]
    pub view_up: Option<f64>,
    /// With --views: the largest roll of a view either way, degrees (default 5.7; hand-held
    /// cameras roll far more, fr1/rpy ±45°).
    #[arg(long, value_name = "DEG", requires = "views")]
    pub view_roll: Option<f64>,
    /// Render this many rooms (seeds seed, seed+1, …) into OUT/room-000, OUT/room-001, …
    #[arg(long, default_value_t = 1)]
    pub rooms: usize,
    /// Also write frame 0 as colour | depth | labels side by side to this PNG.
    #[arg(long)]
    pub preview: Option<PathBuf>,
    /// Render what a real hand-held RGB-D camera does: motion blur, rolling shutter, auto
    /// exposure, JPEG, Kinect-like depth (docs/real-data.md); on top of the preset's settings.
    #[arg(long)]
    pub realistic: bool,
    /// Clutter and grime on every surface, 0 (the materials alone) to 4; `--realistic` puts 1,
    /// at which the `rpy` preset's image gradients come within reach of fr1/rpy's
    /// (docs/real-data.md).
    #[arg(long, value_name = "AMOUNT")]
    pub surface_detail: Option<f32>,
    /// Radiance of the view out of the windows (0: painted windows, lit by the room);
    /// `--realistic` puts 4, several times the walls, so that auto exposure swings and the
    /// glass clips as in real rooms (docs/real-data.md).
    #[arg(long, value_name = "RADIANCE")]
    pub daylight: Option<f32>,
    /// List the presets and exit.
    #[arg(long)]
    pub list: bool,
}

/// The preset or config file with the command line's overrides applied.
pub fn build_config(args: &SynthArgs) -> Result<SynthConfig> {
    let mut config = match (&args.preset, &args.config) {
        (_, Some(path)) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            SynthConfig::from_toml(&text, &path.display().to_string())?
        }
        (Some(name), None) => preset(name)?,
        (None, None) => bail!("give --preset NAME (see --list) or --config FILE"),
    };
    if let Some(seed) = args.seed {
        config.seed = seed;
    }
    if let Some(frames) = args.frames {
        if frames == 0 {
            bail!("--frames must be at least 1");
        }
        config.frames = frames;
    }
    if let Some(path) = &args.calib {
        let c = read_calibration(path)?;
        if !c.distortion.is_none() {
            eprintln!(
                "warning: {}: distortion is ignored, synthetic images are ideal pinhole images",
                path.display()
            );
        }
        config.intrinsics = Some(c.intrinsics);
    }
    config.width = args.width.or(config.width);
    config.height = args.height.or(config.height);
    if args.trajectory.is_some() {
        config.trajectory.kind = PathKind::Replay;
    }
    if args.realistic {
        config.render = config.render.realistic();
        config.name = format!("{}-realistic", config.name);
    }
    if let Some(amount) = args.surface_detail {
        check_surface_detail(amount).map_err(|why| anyhow!("--surface-detail {why}"))?;
        config.render.surface_detail = amount;
    }
    if let Some(daylight) = args.daylight {
        check_daylight(daylight).map_err(|why| anyhow!("--daylight {why}"))?;
        config.render.daylight = daylight;
    }
    Ok(config)
}

/// The spread of `--views` from `--view-down`, `--view-up` and `--view-roll` (degrees); the
/// default's own radians where a flag is not given, so that earlier training sets render again
/// exactly.
fn view_spread(args: &SynthArgs) -> Result<ViewSpread> {
    let default = ViewSpread::default();
    let spread = ViewSpread {
        max_down: args.view_down.map_or(default.max_down, f64::to_radians),
        max_up: args.view_up.map_or(default.max_up, f64::to_radians),
        max_roll: args.view_roll.map_or(default.max_roll, f64::to_radians),
    };
    spread
        .check()
        .map_err(|why| anyhow!("--view-down/--view-up/--view-roll: {why}"))?;
    Ok(spread)
}

/// The stamped trajectory a replay path follows: `--trajectory`, or the preset's file (embedded
/// in the binary, or a path).
pub fn replay_source(
    config: &SynthConfig,
    override_file: Option<&Path>,
) -> Result<Option<Vec<(f64, Pose)>>> {
    if config.trajectory.kind != PathKind::Replay {
        return Ok(None);
    }
    let mut warnings = Vec::new();
    let poses = if let Some(path) = override_file {
        cnnslam_dataset::read_trajectory(path, &mut warnings)?
    } else {
        let file = config.trajectory.file.as_deref().unwrap_or_default();
        match embedded_trajectory(file) {
            Some(text) => parse_trajectory(text, Path::new(file), &mut warnings)?,
            None => cnnslam_dataset::read_trajectory(Path::new(file), &mut warnings)?,
        }
    };
    for w in warnings {
        eprintln!("warning: {w}");
    }
    Ok(Some(poses))
}

/// Renders every frame of `synth` into `out`, or the frames before an interrupt (then a
/// complete, shorter sequence); frames are encoded on a writer thread while the next one
/// renders. Returns the frames written and the frames per second of the whole run.
pub fn write_sequence(
    synth: &Synthesizer,
    out: &Path,
    layout: Layout,
    quiet: bool,
) -> Result<(usize, f64)> {
    let config = synth.config();
    let header = format!(
        "cnnslam synthetic sequence `{}` (seed {}): {}\nframes {} at {} Hz, {}x{}",
        config.name,
        config.seed,
        config.description,
        config.frames,
        config.fps,
        synth.intrinsics().width,
        synth.intrinsics().height
    );
    let calibration = Calibration {
        // Microseconds: the f32 setting's 0.025 would be written as 0.02500000037.
        rolling_shutter_secs: (f64::from(config.render.rolling_shutter_secs) * 1e6).round() / 1e6,
        ..Calibration::pinhole(synth.intrinsics())
    };
    let mut writer = SequenceWriter::create(out, layout, &config.name, &header, calibration)?;
    let (tx, rx) = crossbeam_channel::bounded::<(usize, RenderedFrame)>(2);
    let poses = synth.poses().to_vec();
    let stamps: Vec<f64> = (0..poses.len()).map(|i| synth.timestamp(i)).collect();
    let writer_thread = std::thread::Builder::new()
        .name("synth-writer".into())
        .spawn(move || -> Result<()> {
            for (i, f) in rx {
                writer.write_frame(i, stamps[i], &f.rgb, &f.depth, &f.labels, &poses[i])?;
            }
            writer.finish()?;
            Ok(())
        })?;
    let start = Instant::now();
    let n = synth.poses().len();
    let mut written = 0;
    for i in 0..n {
        if cnnslam_interrupt::requested() {
            break;
        }
        written += 1;
        if tx.send((i, synth.render_frame(i))).is_err() {
            break; // the writer failed; its error is reported below
        }
        if !quiet && (i + 1) % 30 == 0 {
            #[expect(clippy::cast_precision_loss)]
            let fps = (i + 1) as f64 / start.elapsed().as_secs_f64();
            eprintln!("  rendered {}/{n} frames ({fps:.1} frames/s)", i + 1);
        }
    }
    drop(tx);
    writer_thread
        .join()
        .map_err(|_| anyhow!("the writer thread panicked"))??;
    #[expect(clippy::cast_precision_loss)]
    Ok((written, written as f64 / start.elapsed().as_secs_f64()))
}

/// What `synth` writes in a sequence folder (what `--force` may replace).
fn is_sequence_output(name: &str) -> bool {
    matches!(
        name,
        "rgb"
            | "depth"
            | "labels"
            | "rgb.txt"
            | "depth.txt"
            | "labels.txt"
            | "groundtruth.txt"
            | "calibration.yaml"
            | "associations.txt"
    ) || name.ends_with(".gt.freiburg")
}

pub fn run(args: &SynthArgs) -> Result<()> {
    if args.list {
        for (name, text) in PRESETS {
            let c = SynthConfig::from_toml(text, name)?;
            crate::say!("{name:10} {:4} frames  {}", c.frames, c.description);
        }
        return Ok(());
    }
    let out = args.out.as_deref().context("--out is required")?;
    if args.rooms == 0 || args.views == Some(0) {
        bail!("--rooms and --views must be at least 1");
    }
    let spread = view_spread(args)?;
    let config = build_config(args)?;
    let replay = replay_source(&config, args.trajectory.as_deref())?;
    let layout = match args.layout {
        LayoutArg::Tum => Layout::Tum,
        LayoutArg::Icl => Layout::Icl,
    };
    if let Some(path) = &args.preview {
        crate::outputs::prepare_file(path, args.force)?;
    }
    let ours: fn(&str) -> bool = if args.rooms == 1 {
        is_sequence_output
    } else {
        |name| name.starts_with("room-")
    };
    crate::outputs::prepare_folder(out, args.force, ours)?;
    for room in 0..args.rooms {
        let mut room_config = config.clone();
        room_config.seed = config.seed + room as u64;
        let dir = if args.rooms == 1 {
            out.to_owned()
        } else {
            out.join(format!("room-{room:03}"))
        };
        let mut synth = Synthesizer::new(room_config, replay.as_deref())?;
        if let Some(views) = args.views {
            // The views' own seed differs from the room's so that rooms and views vary independently.
            let views_seed = synth.config().seed ^ 0x005e_ed0f_7e57;
            synth = synth.with_random_views(views, views_seed, &spread);
        }
        let c = synth.config();
        let s = synth.scene();
        eprintln!(
            "rendering `{}` (seed {}): {} {} {}x{}, {} objects, room {:.1}×{:.1}×{:.1} m → {}",
            c.name,
            c.seed,
            c.frames,
            if args.views.is_some() {
                "random views"
            } else {
                "frames"
            },
            synth.intrinsics().width,
            synth.intrinsics().height,
            s.objects.len(),
            s.size.x,
            s.size.y,
            s.size.z,
            dir.display()
        );
        if room == 0 {
            if let Some(path) = &args.preview {
                cnnslam_dataset::save(&crate::preview::side_by_side(&synth.render_frame(0)), path)?;
            }
        }
        let (written, fps) = write_sequence(&synth, &dir, layout, false)?;
        eprintln!(
            "wrote {written} frames to {} ({fps:.1} frames/s including PNG encoding)",
            dir.display()
        );
        if written < c.frames {
            return Err(cnnslam_interrupt::Interrupted {
                kept: format!(
                    "{} has frames 0–{} of {}, a complete sequence of its own",
                    dir.display(),
                    written.saturating_sub(1),
                    c.frames
                ),
            }
            .into());
        }
    }
    Ok(())
}

//! `cnnslam demo`: the main job on an embedded default — render a synthetic sequence, run SLAM
//! on it (keyframe depth from the degraded ground truth until the network lands, fused and
//! refined by stereo) and score the trajectory and the keyframe depth.

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::Args;
use cnnslam_dataset::Layout;
use cnnslam_synth::{preset, Synthesizer};

use crate::predictors::{Labels, Source};
use crate::run::{run_to_folder, RunArgs};

#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Where to write the sequence and the run (default: a new folder under ./out/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Number of frames to render.
    #[arg(long, default_value_t = 150)]
    pub frames: usize,
    /// Preset of the synthetic suite.
    #[arg(long, default_value = "office0")]
    pub preset: String,
}

/// `./out/demo`, or `./out/demo-2`, … — the first that does not exist yet.
fn fresh_folder() -> PathBuf {
    let base = Path::new("out");
    (1..)
        .map(|i| {
            if i == 1 {
                base.join("demo")
            } else {
                base.join(format!("demo-{i}"))
            }
        })
        .find(|p| !p.exists())
        .unwrap_or_else(|| base.join("demo"))
}

pub fn run(args: &DemoArgs) -> Result<()> {
    let out = args.out.clone().unwrap_or_else(fresh_folder);
    let mut config = preset(&args.preset)?;
    config.frames = args.frames.max(2);
    let replay = crate::synth::replay_source(&config, None)?;
    let synth = Synthesizer::new(config, replay.as_deref())?;
    let sequence = out.join("sequence");
    eprintln!(
        "demo: rendering {} frames of `{}` into {}",
        synth.poses().len(),
        args.preset,
        sequence.display()
    );
    crate::synth::write_sequence(&synth, &sequence, Layout::Tum, false)?;
    let run = RunArgs {
        dataset: sequence.clone(),
        format: None,
        calib: None,
        out: out.join("run"),
        depth: Source::DegradedGt,
        labels: Labels::Auto,
        no_refine: false,
        no_cnn: false,
        no_focal_rescale: false,
        config: None,
        // Lock-step, so that every frame refines its keyframe and the figures repeat.
        deterministic: true,
        realtime: false,
        affine_brightness: false,
        max_frames: None,
        quiet: false,
        viz: crate::visualise::VizArgs::default(),
    };
    eprintln!("demo: running SLAM on it into {}", run.out.display());
    run_to_folder(&run)?;
    let report = crate::eval::score_run(&sequence, &run.out)?;
    if let (Some(refined), Some(raw)) = (&report.depth, &report.prediction_depth) {
        crate::say!(
            "demo: keyframe depth {:.1} % within 10 % of the truth (rel {:.3}); the raw predictions {:.1} % (rel {:.3})",
            refined.accurate_percent,
            refined.rel,
            raw.accurate_percent,
            raw.rel
        );
    }
    crate::say!(
        "demo: score it again or plot it with `cnnslam eval --dataset {} --run {} --plots {}`",
        sequence.display(),
        run.out.display(),
        out.join("plots").display()
    );
    Ok(())
}

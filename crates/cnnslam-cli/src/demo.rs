//! `cnnslam demo`: the main job on an embedded default. For now: render a short synthetic
//! sequence, read it back through the dataset reader and check it against what was rendered.
//! (The SLAM run takes this place once tracking lands.)

use std::path::{Path, PathBuf};

use anyhow::{ensure, Result};
use clap::Args;
use cnnslam_dataset::{open, Layout, OpenOptions, Sequence};
use cnnslam_synth::{preset, Synthesizer};

#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Where to write the sequence (default: a new folder under ./out/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Number of frames to render.
    #[arg(long, default_value_t = 60)]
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
    config.frames = args.frames.max(1);
    let replay = crate::synth::replay_source(&config, None)?;
    let synth = Synthesizer::new(config, replay.as_deref())?;
    eprintln!(
        "demo: rendering {} frames of `{}` into {}",
        synth.poses().len(),
        args.preset,
        out.display()
    );
    let fps = crate::synth::write_sequence(&synth, &out, Layout::Tum, false)?;
    let mut sequence = open(&out, &OpenOptions::default())?;
    print!("{}", crate::info::describe(sequence.info()));
    let mut checked = 0;
    while let Some(frame) = sequence.next_frame() {
        let frame = frame?;
        let want = synth.poses()[frame.index];
        let got = frame.world_from_camera.unwrap_or_default();
        ensure!(
            (got.translation.vector - want.translation.vector).norm() < 1e-6,
            "frame {}: pose read back differs",
            frame.index
        );
        ensure!(
            frame.depth.is_some() && frame.labels.is_some(),
            "frame {}: depth or labels missing",
            frame.index
        );
        checked += 1;
    }
    println!("demo: rendered at {fps:.1} frames/s; read back {checked} frames with poses, depth and labels from {}", out.display());
    Ok(())
}

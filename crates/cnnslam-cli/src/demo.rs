//! `cnnslam demo`: the main job on an embedded default — render a synthetic sequence, run SLAM
//! on it (keyframe depth from the shipped network, fused and refined by stereo), record it for
//! Rerun (and stream it live when a viewer is listening) and score the trajectory and the
//! keyframe depth.

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::Args;
use cnnslam_dataset::Layout;
use cnnslam_synth::{preset, Synthesizer};

use crate::predictors::{Labels, Source};
use crate::run::{run_to_folder, RunArgs};
use cnnslam_viz::{RerunTarget, DEFAULT_CONNECT_URL, DEFAULT_PORT};

#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Where to write the sequence and the run (default: a new folder under ./out/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Number of frames to render.
    #[arg(long, default_value_t = 150)]
    pub frames: usize,
    /// Preset of the synthetic suite (default: a synthetic room seen along the real camera path
    /// of TUM fr1/xyz).
    #[arg(long, default_value = "tum-xyz")]
    pub preset: String,
    /// Keyframe depth: the shipped network (default) or any `cnnslam run --depth` source.
    #[arg(long, default_value = "cnn", value_parser = crate::predictors::parse_source)]
    pub depth: Source,
}

/// Whether a Rerun viewer listens at the default address (then the demo streams to it).
fn viewer_listening() -> bool {
    let address = std::net::SocketAddr::from(([127, 0, 0, 1], DEFAULT_PORT));
    std::net::TcpStream::connect_timeout(&address, std::time::Duration::from_millis(200)).is_ok()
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
    let _ = crate::synth::write_sequence(&synth, &sequence, Layout::Tum, false)?;
    let live = viewer_listening();
    let run = RunArgs {
        dataset: Some(sequence.clone()),
        mcap_in: None,
        topics: crate::bag::TopicArgs::default(),
        format: None,
        calib: None,
        out: out.join("run"),
        depth: args.depth.clone(),
        labels: Labels::Auto,
        no_refine: false,
        no_cnn: false,
        no_focal_rescale: false,
        no_graph: false,
        config: None,
        // Lock-step, so that every frame refines its keyframe and the figures repeat.
        mode: crate::run::ModeArg::LockStep,
        affine_brightness: false,
        max_frames: None,
        skip_bad_frames: false,
        force: false,
        quiet: false,
        progress_every: 10.0,
        map_voxel: crate::map::DEFAULT_VOXEL,
        viz: crate::visualise::VizArgs {
            rerun: std::iter::once(RerunTarget::Save(out.join("run.rrd")))
                .chain(live.then(|| RerunTarget::Connect(DEFAULT_CONNECT_URL.to_owned())))
                .collect(),
            mcap: None,
        },
    };
    eprintln!(
        "demo: running SLAM on it into {} (keyframe depth: {}){}",
        run.out.display(),
        args.depth.name(),
        if live {
            ", streaming to the Rerun viewer at 127.0.0.1:9876"
        } else {
            ""
        }
    );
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
        "demo: watch it with `rerun {}`; score it again or plot it with `cnnslam eval run --dataset {} --run {} --plots {}`",
        out.join("run.rrd").display(),
        sequence.display(),
        run.out.display(),
        out.join("plots").display()
    );
    Ok(())
}

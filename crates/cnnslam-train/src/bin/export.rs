//! `cnnslam-export`: a `cnnslam-train` checkpoint as an ONNX graph and its model card, for
//! `cnnslam run --depth onnx:FILE` (and, as `models/fcrn-small.onnx`, for `--depth cnn`).

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use burn::prelude::*;
use clap::Parser;
use cnnslam_train::checkpoint;
use cnnslam_train::export::{model_card, onnx_graph};
use cnnslam_train::model::TrainedNetwork;

#[derive(Parser, Debug)]
#[command(
    name = "cnnslam-export",
    version,
    about = "Export a cnnslam-train checkpoint to ONNX, with its model card beside it"
)]
struct Args {
    /// A checkpoint (`model-epoch-NNN.bpk`); `network.json` of its training run must be beside it.
    #[arg(long)]
    checkpoint: PathBuf,
    /// The ONNX file to write; the card is written beside it as the same name with `.toml`.
    #[arg(long)]
    out: PathBuf,
    /// The graph's input width, pixels (even); default: the training views' width. A smaller
    /// input is faster; the card keeps the training focal length (`f_train`, in the pixels the
    /// network learnt from), so that depth is rescaled for the camera as it sees it (eq. 5.5).
    #[arg(long, requires = "height")]
    width: Option<usize>,
    /// The graph's input height, pixels (even); default: the training views' height.
    #[arg(long, requires = "width")]
    height: Option<usize>,
}

fn main() {
    if let Err(e) = run(&Args::parse()) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(args: &Args) -> Result<()> {
    let card_path = args.out.with_extension("toml");
    if args.out.extension().is_none_or(|e| e != "onnx") {
        bail!("{}: --out must name a .onnx file", args.out.display());
    }
    for path in [&args.out, &card_path] {
        if path.exists() {
            bail!(
                "{} exists; choose another --out (nothing was overwritten)",
                path.display()
            );
        }
    }
    let info_path = args
        .checkpoint
        .parent()
        .unwrap_or_else(|| Path::new("."))
        .join("network.json");
    let mut trained = TrainedNetwork::read(&info_path).map_err(|e| {
        anyhow::anyhow!(
            "{}: cannot read the training run's network.json (written by cnnslam-train beside its checkpoints): {e}",
            info_path.display()
        )
    })?;
    if let (Some(width), Some(height)) = (args.width, args.height) {
        if width < 2 || height < 2 || width % 2 == 1 || height % 2 == 1 {
            bail!("--width and --height must be even and at least 2 (the depth map is half the input); got {width}x{height}");
        }
        trained.width = width;
        trained.height = height;
    }
    let device = Device::flex();
    let mut model = trained.network.init(&device);
    checkpoint::load(&mut model, &args.checkpoint)
        .map_err(|e| anyhow::anyhow!("{e} (network of {})", info_path.display()))?;
    let parameters = model.num_params();
    let graph = onnx_graph(model, trained.width, trained.height).map_err(anyhow::Error::msg)?;
    let file = args
        .out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let provenance = format!(
        "Exported by cnnslam-export from {} ({} parameters)",
        args.checkpoint.display(),
        parameters
    );
    fs::write(&args.out, &graph).with_context(|| format!("cannot write {}", args.out.display()))?;
    fs::write(&card_path, model_card(&trained, &file, &provenance))
        .with_context(|| format!("cannot write {}", card_path.display()))?;
    eprintln!(
        "wrote {} ({} bytes) and {}",
        args.out.display(),
        graph.len(),
        card_path.display()
    );
    Ok(())
}

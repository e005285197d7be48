//! `cnnslam info`: what a dataset folder holds.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, ValueEnum};
use cnnslam_dataset::{open, Format, OpenOptions, Sequence, SequenceInfo};

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum FormatArg {
    Tum,
    Icl,
    Folder,
}

impl From<FormatArg> for Format {
    fn from(f: FormatArg) -> Self {
        match f {
            FormatArg::Tum => Self::Tum,
            FormatArg::Icl => Self::Icl,
            FormatArg::Folder => Self::Folder,
        }
    }
}

#[derive(Args, Debug)]
pub struct InfoArgs {
    /// The dataset folder (TUM RGB-D, ICL-NUIM, images).
    #[arg(long, required_unless_present = "mcap_in")]
    pub dataset: Option<PathBuf>,
    /// A ROS 2 bag (MCAP) instead: its topics with their types, counts and time spans.
    #[arg(long, value_name = "BAG.mcap", conflicts_with_all = ["dataset", "format", "calib"])]
    pub mcap_in: Option<PathBuf>,
    /// The layout (detected when omitted).
    #[arg(long, value_enum)]
    pub format: Option<FormatArg>,
    /// Calibration file (YAML or TOML); overrides the folder's own and the presets.
    #[arg(long)]
    pub calib: Option<PathBuf>,
}

/// The report `cnnslam info` prints.
pub fn describe(info: &SequenceInfo) -> String {
    let k = &info.calibration.intrinsics;
    let yes_no = |has: bool, n: usize| {
        if has {
            format!("yes ({n} of {} frames)", info.frame_count)
        } else {
            "no".into()
        }
    };
    #[expect(clippy::cast_precision_loss)]
    let rate = if info.duration_secs > 0.0 {
        (info.frame_count.saturating_sub(1)) as f64 / info.duration_secs
    } else {
        0.0
    };
    let mut s = format!(
        "dataset      {}\nformat       {}\nframes       {}\nduration     {:.3} s ({rate:.2} frames/s)\nimage size   {}x{}\nintrinsics   fx {} fy {} cx {} cy {}\ncalibration  {}\nundistortion {}\nshutter      {}\ndepth scale  {} per metre\nGT depth     {}\nGT poses     {}\nGT labels    {}\n",
        info.root.display(),
        info.format.name(),
        info.frame_count,
        info.duration_secs,
        k.width,
        k.height,
        k.fx,
        k.fy,
        k.cx,
        k.cy,
        info.calibration_source,
        if info.undistorting { "yes (precomputed remap table)" } else { "no (images are undistorted)" },
        shutter(info.calibration.rolling_shutter_secs),
        info.calibration.depth_scale,
        yes_no(info.has_depth, info.depth_frames),
        yes_no(info.has_poses, info.pose_frames),
        yes_no(info.has_labels, info.label_frames),
    );
    for note in &info.notes {
        s.push_str("note         ");
        s.push_str(note);
        s.push('\n');
    }
    s
}

/// The camera's shutter as `info` describes it.
fn shutter(readout_secs: f64) -> String {
    if readout_secs > 0.0 {
        format!(
            "rolling, rows read out over {:.1} ms (tracking and stereo use each row's pose)",
            readout_secs * 1e3
        )
    } else {
        "global (one pose per image)".into()
    }
}

pub fn run(args: &InfoArgs) -> Result<()> {
    if let Some(bag) = &args.mcap_in {
        crate::say!("{}", crate::bag::describe(bag)?.trim_end());
        return Ok(());
    }
    let Some(dataset) = &args.dataset else {
        anyhow::bail!("give --dataset DIR or --mcap-in BAG.mcap");
    };
    let options = OpenOptions {
        format: args.format.map(Format::from),
        calibration: args.calib.clone(),
        ..OpenOptions::default()
    };
    let sequence = open(dataset, &options)?;
    crate::say!("{}", describe(sequence.info()).trim_end());
    Ok(())
}

//! Writes sequences in the TUM RGB-D or ICL-NUIM layout (used by `cnnslam synth`), plus
//! `labels/` and a calibration file. Refuses to write into a folder that already has files.

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use cnnslam_core::{Calibration, DepthImage, LabelImage, Pose};
use image::RgbImage;

use crate::calibration::calibration_yaml;
use crate::error::{DatasetError, Result};
use crate::images::{depth_from_metres, save};
use crate::readers::flip_y_convention;
use crate::text::{trajectory_line, write_trajectory};

/// The layout to write.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// `rgb/<t>.png`, `depth/<t>.png`, `labels/<t>.png`, `rgb.txt`, `depth.txt`, `labels.txt`,
    /// `groundtruth.txt`, `calibration.yaml`.
    Tum,
    /// `rgb/<i>.png`, `depth/<i>.png`, `labels/<i>.png`, `associations.txt`,
    /// `<name>.gt.freiburg` (stamps are frame indices, poses in ICL's y-up convention) and a
    /// `calibration.yaml` with ICL's negative fy.
    Icl,
}

/// Writes frames as they come, and the index files at [`SequenceWriter::finish`].
pub struct SequenceWriter {
    root: PathBuf,
    layout: Layout,
    name: String,
    header: String,
    calibration: Calibration,
    rgb: String,
    depth: String,
    labels: String,
    poses: Vec<(f64, Pose)>,
}

fn create_dir(p: &Path) -> Result<()> {
    fs::create_dir_all(p).map_err(|e| DatasetError::io(p, e))
}

fn write_text(p: &Path, text: &str) -> Result<()> {
    crate::files::write_atomic(p, text.as_bytes())
}

impl SequenceWriter {
    /// Prepares `root` (created if missing; it must be empty if it exists).
    pub fn create(
        root: &Path,
        layout: Layout,
        name: &str,
        header: &str,
        calibration: Calibration,
    ) -> Result<Self> {
        if root.exists() {
            let mut entries = fs::read_dir(root).map_err(|e| DatasetError::io(root, e))?;
            if entries.next().is_some() {
                return Err(DatasetError::sequence(
                    root,
                    "the output folder is not empty; choose a new folder (nothing was overwritten)",
                ));
            }
        }
        for sub in ["rgb", "depth", "labels"] {
            create_dir(&root.join(sub))?;
        }
        Ok(Self {
            root: root.to_owned(),
            layout,
            name: name.to_owned(),
            header: header.to_owned(),
            calibration,
            rgb: String::new(),
            depth: String::new(),
            labels: String::new(),
            poses: Vec::new(),
        })
    }

    /// Writes one frame's images and records its stamp and pose.
    pub fn write_frame(
        &mut self,
        index: usize,
        timestamp: f64,
        rgb: &RgbImage,
        depth: &DepthImage,
        labels: &LabelImage,
        pose: &Pose,
    ) -> Result<()> {
        let stem = match self.layout {
            Layout::Tum => format!("{timestamp:.6}"),
            Layout::Icl => index.to_string(),
        };
        let file = format!("{stem}.png");
        save(rgb, &self.root.join("rgb").join(&file))?;
        save(
            &depth_from_metres(depth, self.calibration.depth_scale),
            &self.root.join("depth").join(&file),
        )?;
        save(labels, &self.root.join("labels").join(&file))?;
        match self.layout {
            Layout::Tum => {
                let _ = writeln!(self.rgb, "{stem} rgb/{file}");
                let _ = writeln!(self.depth, "{stem} depth/{file}");
                let _ = writeln!(self.labels, "{stem} labels/{file}");
                self.poses.push((timestamp, *pose));
            }
            Layout::Icl => {
                let _ = writeln!(self.rgb, "{index} depth/{file} {index} rgb/{file}");
                #[expect(clippy::cast_precision_loss)]
                self.poses.push((index as f64, flip_y_convention(pose)));
            }
        }
        Ok(())
    }

    /// Writes the index files, the ground truth and the calibration.
    pub fn finish(self) -> Result<()> {
        let r = &self.root;
        let header: String = self.header.lines().map(|l| format!("# {l}\n")).collect();
        match self.layout {
            Layout::Tum => {
                write_text(
                    &r.join("rgb.txt"),
                    &format!("{header}# color images\n# timestamp filename\n{}", self.rgb),
                )?;
                write_text(
                    &r.join("depth.txt"),
                    &format!(
                        "{header}# depth maps (16-bit, {} = 1 m)\n# timestamp filename\n{}",
                        self.calibration.depth_scale, self.depth
                    ),
                )?;
                write_text(&r.join("labels.txt"), &format!("{header}# semantic labels (0 floor, 1 wall, 2 large structure, 3 small structure, 255 none)\n# timestamp filename\n{}", self.labels))?;
                write_trajectory(
                    &r.join("groundtruth.txt"),
                    &self.poses,
                    &format!("{}\nground truth trajectory (camera-to-world)", self.header),
                )?;
                write_text(
                    &r.join("calibration.yaml"),
                    &calibration_yaml(&self.calibration, &self.name),
                )?;
            }
            Layout::Icl => {
                write_text(&r.join("associations.txt"), &self.rgb)?;
                let gt: String = self
                    .poses
                    .iter()
                    .map(|(t, p)| {
                        trajectory_line(*t, p).replacen(&format!("{t:.6}"), &format!("{t}"), 1)
                            + "\n"
                    })
                    .collect();
                write_text(&r.join(format!("{}.gt.freiburg", self.name)), &gt)?;
                let mut icl = self.calibration;
                icl.intrinsics.fy = -icl.intrinsics.fy.abs();
                write_text(
                    &r.join("calibration.yaml"),
                    &calibration_yaml(
                        &icl,
                        &format!("{} (ICL-NUIM convention: negative fy)", self.name),
                    ),
                )?;
            }
        }
        Ok(())
    }
}

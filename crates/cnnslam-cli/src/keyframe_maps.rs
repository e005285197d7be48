//! `RUN_DIR/keyframes/`: each keyframe's final depth, its uncertainty, the raw prediction, its
//! colour image and its labels (fused and predicted) with their class evidence, named by the
//! keyframe's timestamp; depth in the TUM convention (16-bit PNG, 5000 = 1 m, 0 = none) so that
//! any tool can score them (`cnnslam eval run --dataset --run`). `index.json` lists the keyframes
//! with their final poses and the camera, so that the map can be made again from the folder
//! (`cnnslam map`).

use std::path::Path;

use anyhow::{Context, Result};
use cnnslam_core::{DepthImage, Intrinsics, Pose};
use cnnslam_dataset::{depth_from_metres, load_depth_raw, save};
use cnnslam_mapping::semantic::{ClassEvidence, NO_KEYFRAME};
use cnnslam_system::KeyframeDepth;
use image::{GrayImage, ImageBuffer, Luma, Rgba};
use serde::{Deserialize, Serialize};

/// Class evidence units per observation in `<t>_evidence.png` (16-bit: up to 255 keyframes'
/// worth; a larger sum is scaled down as a whole, which keeps its most probable class).
pub const EVIDENCE_SCALE: f32 = 256.0;

/// Depth units per metre of the keyframe maps (the TUM convention).
pub const DEPTH_SCALE: f64 = 5000.0;

/// Writes metres as a 16-bit TUM depth PNG.
pub fn depth_png(values: &[f32], w: usize, h: usize, path: &Path) -> Result<()> {
    let (w32, h32) = (u32::try_from(w)?, u32::try_from(h)?);
    let image = DepthImage::from_fn(w32, h32, |x, y| Luma([values[y as usize * w + x as usize]]));
    save(&depth_from_metres(&image, DEPTH_SCALE), path)?;
    Ok(())
}

/// The file-name stem of a keyframe's maps.
#[must_use]
pub fn stem(timestamp: f64) -> String {
    format!("{timestamp:.6}")
}

/// Writes `<t>_depth.png` (final depth), `<t>_uncertainty.png` (its standard deviation),
/// `<t>_pred.png` (the prediction, after eq. 5.5; none with `--no-cnn`), `<t>_rgb.jpg` (its image) and, when the
/// prediction had labels, `<t>_labels.png` (the fused labels: most probable class under the
/// accumulated evidence), `<t>_labels_pred.png` (the prediction's own most probable class),
/// `<t>_evidence.png` (the evidence, 16-bit RGBA) and `<t>_oldest.png` (the oldest keyframe id
/// in each pixel's evidence, plus one; 0 none).
pub fn write(dir: &Path, d: &KeyframeDepth) -> Result<()> {
    let stem = stem(d.timestamp);
    depth_png(
        &d.depth,
        d.width,
        d.height,
        &dir.join(format!("{stem}_depth.png")),
    )?;
    depth_png(
        &d.sigma,
        d.width,
        d.height,
        &dir.join(format!("{stem}_uncertainty.png")),
    )?;
    // None without a predictor (`--no-cnn`).
    if !d.prediction.is_empty() {
        depth_png(
            &d.prediction,
            d.width,
            d.height,
            &dir.join(format!("{stem}_pred.png")),
        )?;
    }
    let rgb = dir.join(format!("{stem}_rgb.jpg"));
    save(d.rgb.as_ref(), &rgb)?;
    for (labels, suffix) in [(&d.labels, "labels"), (&d.predicted_labels, "labels_pred")] {
        if let Some(labels) = labels {
            let path = dir.join(format!("{stem}_{suffix}.png"));
            labels_png(labels, d.width, d.height, &path)?;
        }
    }
    if let Some(evidence) = &d.evidence {
        evidence_png(evidence, &dir.join(format!("{stem}_evidence.png")))?;
        oldest_png(evidence, &dir.join(format!("{stem}_oldest.png")))?;
    }
    Ok(())
}

/// Writes class evidence as a 16-bit RGBA PNG (floor, wall, large, small structure), in units
/// of [`EVIDENCE_SCALE`].
fn evidence_png(e: &ClassEvidence, path: &Path) -> Result<()> {
    let (w32, h32) = (u32::try_from(e.width)?, u32::try_from(e.height)?);
    let limit = f32::from(u16::MAX);
    let image = ImageBuffer::from_fn(w32, h32, |x, y| {
        let sums = e.sums[y as usize * e.width + x as usize];
        let largest = sums.iter().fold(0.0f32, |a, &b| a.max(b)) * EVIDENCE_SCALE;
        let shrink = if largest > limit {
            limit / largest
        } else {
            1.0
        };
        #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        Rgba(sums.map(|v| (v * EVIDENCE_SCALE * shrink).round().clamp(0.0, limit) as u16))
    });
    save(&image, path)?;
    Ok(())
}

/// Writes each pixel's oldest keyframe id plus one as a 16-bit PNG (0: no evidence; ids
/// past 65 534 are written as 65 534).
fn oldest_png(e: &ClassEvidence, path: &Path) -> Result<()> {
    let (w32, h32) = (u32::try_from(e.width)?, u32::try_from(e.height)?);
    let image = ImageBuffer::from_fn(w32, h32, |x, y| {
        let id = e.oldest[y as usize * e.width + x as usize];
        #[expect(clippy::cast_possible_truncation)]
        let v = if id == NO_KEYFRAME {
            0
        } else {
            (id.min(65_533) + 1) as u16
        };
        Luma([v])
    });
    save(&image, path)?;
    Ok(())
}

/// Reads a keyframe's class evidence back (`<t>_evidence.png` and `<t>_oldest.png`).
pub fn load_evidence(evidence: &Path, oldest: &Path) -> Result<ClassEvidence> {
    let sums =
        image::open(evidence).with_context(|| format!("cannot read {}", evidence.display()))?;
    let image::DynamicImage::ImageRgba16(sums) = sums else {
        anyhow::bail!(
            "{}: expected a 16-bit RGBA PNG of class evidence",
            evidence.display()
        );
    };
    let ids = load_depth_raw(oldest)?;
    if ids.dimensions() != sums.dimensions() {
        anyhow::bail!(
            "{}: {}×{}, but {} is {}×{}",
            oldest.display(),
            ids.width(),
            ids.height(),
            evidence.display(),
            sums.width(),
            sums.height()
        );
    }
    Ok(ClassEvidence {
        width: sums.width() as usize,
        height: sums.height() as usize,
        sums: sums
            .pixels()
            .map(|p| p.0.map(|v| f32::from(v) / EVIDENCE_SCALE))
            .collect(),
        oldest: ids
            .pixels()
            .map(|p| {
                if p.0[0] == 0 {
                    NO_KEYFRAME
                } else {
                    u32::from(p.0[0]) - 1
                }
            })
            .collect(),
    })
}

/// `keyframes/index.json`: the camera and every keyframe with its final pose.
#[derive(Debug, Serialize, Deserialize)]
pub struct KeyframeIndex {
    /// The camera of the sequence (keyframe maps of another size are of it resized).
    pub camera: Intrinsics,
    pub keyframes: Vec<IndexedKeyframe>,
}

/// A keyframe in `index.json`.
#[derive(Debug, Serialize, Deserialize)]
pub struct IndexedKeyframe {
    pub id: usize,
    pub timestamp: f64,
    /// The stem of its files in `keyframes/`.
    pub stem: String,
    /// Its final pose, `tx ty tz qx qy qz qw` (camera to world, as in `keyframes.txt`).
    pub world_from_keyframe: [f64; 7],
    /// World units per unit of its depth maps (1 but for the stereo-only Sim(3) graph).
    pub scale: f64,
}

impl IndexedKeyframe {
    #[must_use]
    pub fn pose(&self) -> Pose {
        let [tx, ty, tz, qx, qy, qz, qw] = self.world_from_keyframe;
        Pose::from_parts(
            nalgebra::Translation3::new(tx, ty, tz),
            nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(qw, qx, qy, qz)),
        )
    }
}

/// The seven numbers of `pose` in TUM order.
#[must_use]
pub fn pose_numbers(pose: &Pose) -> [f64; 7] {
    let (t, q) = (pose.translation.vector, pose.rotation.quaternion());
    [t.x, t.y, t.z, q.i, q.j, q.k, q.w]
}

/// Writes class ids (0–3, 255 none) as an 8-bit PNG.
pub fn labels_png(labels: &[u8], w: usize, h: usize, path: &Path) -> Result<()> {
    let (w32, h32) = (u32::try_from(w)?, u32::try_from(h)?);
    let image = GrayImage::from_fn(w32, h32, |x, y| Luma([labels[y as usize * w + x as usize]]));
    save(&image, path)?;
    Ok(())
}

//! `RUN_DIR/keyframes/`: each keyframe's final depth, its uncertainty, the raw prediction and
//! the predicted labels, named by the keyframe's timestamp, in the TUM convention (16-bit PNG,
//! 5000 = 1 m, 0 = none) so that any tool can score them (`cnnslam eval --dataset --run`).

use std::path::Path;

use anyhow::Result;
use cnnslam_core::DepthImage;
use cnnslam_dataset::{depth_from_metres, save};
use cnnslam_system::KeyframeDepth;
use image::{GrayImage, Luma};

/// Depth units per metre of the keyframe maps (the TUM convention).
pub const DEPTH_SCALE: f64 = 5000.0;

/// Writes metres as a 16-bit TUM depth PNG.
pub fn depth_png(values: &[f32], w: usize, h: usize, path: &Path) -> Result<()> {
    let (w32, h32) = (u32::try_from(w)?, u32::try_from(h)?);
    let image = DepthImage::from_fn(w32, h32, |x, y| Luma([values[y as usize * w + x as usize]]));
    save(&depth_from_metres(&image, DEPTH_SCALE), path)?;
    Ok(())
}

/// Writes `<t>_depth.png` (final depth), `<t>_uncertainty.png` (its standard deviation),
/// `<t>_pred.png` (the prediction, after eq. 5.5) and `<t>_labels.png` (most probable class)
/// when the prediction had labels.
pub fn write(dir: &Path, d: &KeyframeDepth) -> Result<()> {
    let stem = format!("{:.6}", d.timestamp);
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
    depth_png(
        &d.prediction,
        d.width,
        d.height,
        &dir.join(format!("{stem}_pred.png")),
    )?;
    if let Some(labels) = &d.labels {
        labels_png(
            labels,
            d.width,
            d.height,
            &dir.join(format!("{stem}_labels.png")),
        )?;
    }
    Ok(())
}

/// Writes class ids (0–3, 255 none) as an 8-bit PNG.
pub fn labels_png(labels: &[u8], w: usize, h: usize, path: &Path) -> Result<()> {
    let (w32, h32) = (u32::try_from(w)?, u32::try_from(h)?);
    let image = GrayImage::from_fn(w32, h32, |x, y| Luma([labels[y as usize * w + x as usize]]));
    save(&image, path)?;
    Ok(())
}

//! Training views: rooms rendered by `cnnslam synth --rooms N --views M`, read with the
//! project's own dataset reader, halved to the network's working resolution, and made into
//! augmented batches (FCRN's random crops, flips, scale and colour changes).

use std::path::{Path, PathBuf};

use burn::prelude::*;
use cnnslam_dataset::{open, OpenOptions, Sequence};
use cnnslam_predict::model_card::resize_rgb;
use rand::Rng;

use crate::camera::CameraEffects;

/// One view at the working resolution (half the rendered one).
#[derive(Debug, Clone)]
pub struct View {
    pub width: usize,
    pub height: usize,
    /// RGB, row-major, 0–1.
    pub rgb: Vec<[f32; 3]>,
    /// Metres, 0 where unknown.
    pub depth: Vec<f32>,
    /// Class 0–3, 255 where none.
    pub labels: Vec<u8>,
    /// Focal length at this resolution, pixels.
    pub fx: f64,
}

/// Reads every sequence folder below `root` (`root` itself, or its `room-*` sub-folders) with
/// depth and labels, halving each view. Errors name the folder and what is missing.
pub fn load_views(root: &Path) -> Result<Vec<View>, String> {
    let mut folders: Vec<PathBuf> = std::fs::read_dir(root)
        .map_err(|e| format!("{}: {e}", root.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("rgb.txt").is_file())
        .collect();
    folders.sort();
    if root.join("rgb.txt").is_file() {
        folders.insert(0, root.to_path_buf());
    }
    if folders.is_empty() {
        return Err(format!(
            "{}: no sequence folders (expected rgb.txt, depth.txt and labels.txt here or in its sub-folders, as `cnnslam synth --rooms N --views M --out DIR` writes them)",
            root.display()
        ));
    }
    let mut views = Vec::new();
    for folder in folders {
        let mut sequence = open(&folder, &OpenOptions::default())
            .map_err(|e| format!("{}: {e}", folder.display()))?;
        let fx = sequence.info().calibration.intrinsics.fx;
        while let Some(frame) = sequence.next_frame() {
            let frame = frame.map_err(|e| format!("{}: {e}", folder.display()))?;
            let (Some(depth), Some(labels)) = (&frame.depth, &frame.labels) else {
                return Err(format!(
                    "{}: frame {} has no depth or no labels; training needs both",
                    folder.display(),
                    frame.index
                ));
            };
            views.push(halve(&frame.rgb, depth, Some(labels), fx));
        }
    }
    Ok(views)
}

/// Every `every`-th frame with depth of the recording in `folder` (any layout the dataset
/// crate reads: a TUM RGB-D folder with its depth, for example), halved, without labels: real
/// images to score the network on (its depth against the sensor's), never to train on.
pub fn load_recording(folder: &Path, every: usize) -> Result<Vec<View>, String> {
    let mut sequence =
        open(folder, &OpenOptions::default()).map_err(|e| format!("{}: {e}", folder.display()))?;
    let fx = sequence.info().calibration.intrinsics.fx;
    let mut views = Vec::new();
    let mut index = 0usize;
    while let Some(frame) = sequence.next_frame() {
        let frame = frame.map_err(|e| format!("{}: {e}", folder.display()))?;
        if index.is_multiple_of(every.max(1)) {
            if let Some(depth) = &frame.depth {
                views.push(halve(&frame.rgb, depth, None, fx));
            }
        }
        index += 1;
    }
    if views.is_empty() {
        return Err(format!(
            "{}: no frame with depth to score the network against",
            folder.display()
        ));
    }
    Ok(views)
}

/// Colour resized as at inference (`cnnslam_predict::model_card::resize_rgb`); depth the mean
/// of each 2×2 block's known depths; the top-left label of each block (none without labels).
fn halve(
    rgb: &image::RgbImage,
    depth: &cnnslam_core::DepthImage,
    labels: Option<&image::GrayImage>,
    fx: f64,
) -> View {
    let (w, h) = (rgb.width() as usize / 2, rgb.height() as usize / 2);
    #[expect(clippy::cast_possible_truncation)]
    let small = resize_rgb(rgb, w as u32, h as u32);
    let mut view = View {
        width: w,
        height: h,
        rgb: small
            .pixels()
            .map(|p| p.0.map(|v| f32::from(v) / 255.0))
            .collect(),
        depth: Vec::with_capacity(w * h),
        labels: Vec::with_capacity(w * h),
        fx: fx / 2.0,
    };
    for y in 0..h {
        for x in 0..w {
            let (mut d, mut n) = (0.0f32, 0.0f32);
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                #[expect(clippy::cast_possible_truncation)]
                let z = depth.get_pixel((2 * x + dx) as u32, (2 * y + dy) as u32).0[0];
                if z > 0.0 {
                    d += z;
                    n += 1.0;
                }
            }
            view.depth.push(if n > 0.0 { d / n } else { 0.0 });
            #[expect(clippy::cast_possible_truncation)]
            view.labels
                .push(labels.map_or(cnnslam_core::LABEL_NONE, |l| {
                    l.get_pixel((2 * x) as u32, (2 * y) as u32).0[0]
                }));
        }
    }
    view
}

/// How batches are cut and changed.
#[derive(Debug, Clone)]
pub struct Augmentation {
    /// Crop size (the network input), pixels; multiples of the network's stride.
    pub width: usize,
    pub height: usize,
    /// Random changes: horizontal flips, colour gains in 0.8–1.2 per channel, and zoom by
    /// 1–`max_zoom` (the image enlarged, its depth divided by the zoom, as FCRN does: a closer
    /// camera with the same focal length).
    pub random: bool,
    pub max_zoom: f32,
    /// Random in-plane rotation by up to this many degrees either way (FCRN: 5°). Rotating the
    /// camera about its optical axis leaves every depth as it is.
    pub max_rotation_deg: f32,
    /// A real camera's faults drawn per crop ([`CameraEffects::draw`]), with `random`.
    pub camera_effects: bool,
    /// The weight of each class in the cross-entropy ([`median_frequency_weights`], or 1).
    pub class_weights: [f32; 4],
}

/// The share of each class among the labelled pixels of `views`.
#[must_use]
pub fn class_frequencies(views: &[View]) -> [f64; 4] {
    let mut counts = [0u64; 4];
    for l in views.iter().flat_map(|v| &v.labels) {
        if let Some(c) = counts.get_mut(usize::from(*l)) {
            *c += 1;
        }
    }
    let total = counts.iter().sum::<u64>().max(1);
    #[expect(clippy::cast_precision_loss)]
    counts.map(|c| c as f64 / total as f64)
}

/// Median frequency balancing (Eigen & Fergus 2015, used by FCRN's segmentation
/// successors): class `c` weighs `median(f) / f_c`, the median over the classes present, so
/// a rare class (small structure: 3–15 % of the pixels) counts as much in the loss as a
/// common one. A class absent from the data weighs 0.
#[must_use]
pub fn median_frequency_weights(frequencies: [f64; 4]) -> [f32; 4] {
    let mut present: Vec<f64> = frequencies.iter().copied().filter(|&f| f > 0.0).collect();
    present.sort_by(f64::total_cmp);
    let median = match present.len() {
        0 => return [0.0; 4],
        n if n % 2 == 1 => present[n / 2],
        n => 0.5 * (present[n / 2 - 1] + present[n / 2]),
    };
    #[expect(clippy::cast_possible_truncation)]
    frequencies.map(|f| if f > 0.0 { (median / f) as f32 } else { 0.0 })
}

/// The pixel of a view (or crop) whose target a network output pixel `x` (at half resolution)
/// is trained and scored against: the lower-right pixel of its 2×2 block, the pixel under the
/// block's centre `2x + 1` (pixel centres at `i + 0.5`). One rule for batches and held-out scores.
#[must_use]
pub const fn target_pixel(x: usize) -> usize {
    2 * x + 1
}

/// The image normalisation the network expects: `(v − 0.5) / 0.25` per channel, `v` in 0–1.
#[must_use]
pub fn normalise(v: f32) -> f32 {
    (v - 0.5) / 0.25
}

/// A batch of `views` cut and changed by `aug`; targets at half the crop size.
// Image sizes are far below 2²⁴: as f32 they are exact.
#[expect(clippy::cast_precision_loss)]
pub fn batch(
    views: &[&View],
    aug: &Augmentation,
    rng: &mut impl Rng,
    device: &Device,
) -> crate::train::Batch {
    let (w, h) = (aug.width, aug.height);
    let (ow, oh) = (w / 2, h / 2);
    let b = views.len();
    let mut images = vec![0.0f32; b * 3 * h * w];
    let mut depth = vec![0.0f32; b * oh * ow];
    let mut valid = vec![0.0f32; b * oh * ow];
    let mut labels = vec![0i64; b * oh * ow];
    let mut label_weight = vec![0.0f32; b * oh * ow];
    for (n, view) in views.iter().enumerate() {
        let zoom = if aug.random {
            rng.random_range(1.0..=aug.max_zoom.max(1.0))
        } else {
            1.0
        };
        // The crop in the view's pixels: `w / zoom` wide, at a random place.
        let (cw, ch) = (w as f32 / zoom, h as f32 / zoom);
        let (x0, y0) = if aug.random {
            (
                rng.random_range(0.0..=(view.width as f32 - cw).max(0.0)),
                rng.random_range(0.0..=(view.height as f32 - ch).max(0.0)),
            )
        } else {
            (
                ((view.width as f32 - cw) / 2.0).max(0.0),
                ((view.height as f32 - ch) / 2.0).max(0.0),
            )
        };
        let angle = if aug.random && aug.max_rotation_deg > 0.0 {
            rng.random_range(-aug.max_rotation_deg..=aug.max_rotation_deg)
                .to_radians()
        } else {
            0.0
        };
        let (sin, cos) = angle.sin_cos();
        let flip = aug.random && rng.random_bool(0.5);
        let gains: [f32; 3] = if aug.random {
            std::array::from_fn(|_| rng.random_range(0.8..=1.2))
        } else {
            [1.0; 3]
        };
        // Crop pixel (x, y) → view pixel: rotated about the crop's centre, scaled, shifted.
        let sample = |x: f32, y: f32| -> usize {
            let (dx, dy) = (x - w as f32 / 2.0, y - h as f32 / 2.0);
            let (rx, ry) = (cos * dx - sin * dy, sin * dx + cos * dy);
            let sx = (x0 + (rx + w as f32 / 2.0) / zoom).clamp(0.0, view.width as f32 - 1.0);
            let sy = (y0 + (ry + h as f32 / 2.0) / zoom).clamp(0.0, view.height as f32 - 1.0);
            #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let i = sy as usize * view.width + sx as usize;
            i
        };
        let mut crop = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                let xs = if flip { w - 1 - x } else { x };
                #[expect(clippy::cast_precision_loss)]
                let i = sample(xs as f32 + 0.5, y as f32 + 0.5);
                crop.push(std::array::from_fn(|c| {
                    (view.rgb[i][c] * gains[c]).min(1.0)
                }));
            }
        }
        if aug.random && aug.camera_effects {
            CameraEffects::draw(rng).apply(&mut crop, w, h, rng);
        }
        for (p, rgb) in crop.iter().enumerate() {
            for (c, v) in rgb.iter().enumerate() {
                images[(n * 3 + c) * h * w + p] = normalise(*v);
            }
        }
        for y in 0..oh {
            for x in 0..ow {
                let xs = if flip { ow - 1 - x } else { x };
                #[expect(clippy::cast_precision_loss)]
                let i = sample(target_pixel(xs) as f32, target_pixel(y) as f32);
                let o = (n * oh + y) * ow + x;
                let (d, l) = (view.depth[i], view.labels[i]);
                if d > 0.0 {
                    depth[o] = d / zoom;
                    valid[o] = 1.0;
                }
                // A pixel without a class (255) keeps class 0 but weighs nothing in the loss.
                if let Some(&weight) = aug.class_weights.get(usize::from(l)) {
                    labels[o] = i64::from(l);
                    label_weight[o] = weight;
                }
            }
        }
    }
    crate::train::Batch {
        images: Tensor::from_data(TensorData::new(images, [b, 3, h, w]), device),
        depth: Tensor::from_data(TensorData::new(depth, [b, 1, oh, ow]), device),
        valid: Tensor::from_data(TensorData::new(valid, [b, 1, oh, ow]), device),
        labels: Tensor::from_data(TensorData::new(labels, [b, oh, ow]), device),
        label_weight: Tensor::from_data(TensorData::new(label_weight, [b, oh, ow]), device),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Frequencies 0.5, 0.3, 0.15, 0.05: the median is (0.15 + 0.3) / 2 = 0.225, so the
    /// weights are 0.45, 0.75, 1.5 and 4.5; a missing class weighs 0 and leaves the median
    /// to the others.
    #[test]
    fn median_frequency_weights_by_hand() {
        let w = median_frequency_weights([0.5, 0.3, 0.15, 0.05]);
        for (got, want) in w.iter().zip([0.45, 0.75, 1.5, 4.5]) {
            assert!((got - want).abs() < 1e-6, "{w:?}");
        }
        let w = median_frequency_weights([0.6, 0.3, 0.1, 0.0]);
        for (got, want) in w.iter().zip([0.5, 1.0, 3.0, 0.0]) {
            assert!((got - want).abs() < 1e-6, "{w:?}");
        }
        let mut view = two_halves();
        view.labels[0] = cnnslam_core::LABEL_NONE;
        let f = class_frequencies(&[view]);
        // 15 of 40 columns are class 0, less the one pixel without a class.
        assert!(
            (f[0] - 449.0 / 1199.0).abs() < 1e-12 && f[2] == 0.0,
            "{f:?}"
        );
    }

    /// A 40×30 view: left of column 15 red, 1 m away, floor (0); right of it blue, 3 m away,
    /// wall (1).
    fn two_halves() -> View {
        let (w, h) = (40, 30);
        let near = |i: usize| i % w < 15;
        View {
            width: w,
            height: h,
            rgb: (0..w * h)
                .map(|i| {
                    if near(i) {
                        [1.0, 0.0, 0.0]
                    } else {
                        [0.0, 0.0, 1.0]
                    }
                })
                .collect(),
            depth: (0..w * h)
                .map(|i| if near(i) { 1.0 } else { 3.0 })
                .collect(),
            labels: (0..w * h).map(|i| u8::from(!near(i))).collect(),
            fx: 20.0,
        }
    }

    #[test]
    fn augmented_targets_stay_aligned_with_the_image() {
        let device = Device::flex();
        let view = two_halves();
        let aug = Augmentation {
            width: 32,
            height: 16,
            random: true,
            max_zoom: 1.5,
            max_rotation_deg: 5.0,
            camera_effects: false,
            class_weights: [1.0; 4],
        };
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        let (mut flipped, mut straight) = (0, 0);
        for _ in 0..8 {
            let b = batch(&[&view], &aug, &mut rng, &device);
            let image = b.images.into_data().try_to_vec::<f32>().expect("f32");
            let depth = b.depth.into_data().try_to_vec::<f32>().expect("f32");
            let labels = b.labels.into_data().try_to_vec::<i32>().expect("i32");
            let (ow, oh) = (16, 8);
            // The zoom of this crop, from its first target (its label says which depth it has).
            let zoom = if labels[0] == 0 { 1.0 } else { 3.0 } / depth[0];
            assert!((1.0..=1.5 + 1e-4).contains(&zoom), "zoom {zoom}");
            for y in 0..oh {
                for x in 0..ow {
                    let o = y * ow + x;
                    // The 2×2 image pixels the target covers: red (channel 0 high) is near;
                    // where they differ the target lies on the boundary.
                    let reds: Vec<bool> = [(0, 0), (1, 0), (0, 1), (1, 1)]
                        .iter()
                        .map(|(dx, dy)| image[(2 * y + dy) * 32 + 2 * x + dx] > 0.0)
                        .collect();
                    if reds.iter().any(|&r| r != reds[0]) {
                        continue;
                    }
                    let red = reds[0];
                    assert_eq!(labels[o], i32::from(!red), "({x}, {y})");
                    let expected = if red { 1.0 } else { 3.0 } / zoom;
                    assert!(
                        (depth[o] - expected).abs() < 1e-4,
                        "{} vs {expected}",
                        depth[o]
                    );
                }
            }
            // Red on the right of the crop means it was flipped.
            if image[31] > 0.0 && image[0] <= 0.0 {
                flipped += 1;
            } else if image[0] > 0.0 {
                straight += 1;
            }
        }
        assert!(
            flipped > 0 && straight > 0,
            "{flipped} flipped, {straight} not"
        );
    }

    #[test]
    fn pixels_without_a_class_weigh_nothing() {
        let device = Device::flex();
        let mut view = two_halves();
        // The top third has no class.
        for l in &mut view.labels[..40 * 10] {
            *l = cnnslam_core::LABEL_NONE;
        }
        let aug = Augmentation {
            width: 40,
            height: 30,
            random: false,
            max_zoom: 1.0,
            max_rotation_deg: 0.0,
            camera_effects: false,
            class_weights: [1.0, 2.0, 1.0, 1.0],
        };
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
        let b = batch(&[&view], &aug, &mut rng, &device);
        let known = b.label_weight.into_data().try_to_vec::<f32>().expect("f32");
        let labels = b.labels.into_data().try_to_vec::<i32>().expect("i32");
        // Targets at half resolution: rows 0–4 sample view rows 0–9.
        for (o, (&k, &l)) in known.iter().zip(&labels).enumerate() {
            let (x, y) = (o % 20, o / 20);
            if y < 5 {
                assert_eq!((k, l), (0.0, 0), "({x}, {y})");
            } else {
                // Class 1 weighs 2.
                assert!(l == 0 || l == 1, "({x}, {y}): {l}");
                assert_eq!(k, if l == 1 { 2.0 } else { 1.0 }, "({x}, {y})");
            }
        }
    }
}

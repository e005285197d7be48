//! `--depth degraded-gt`: ground truth made to look like a CNN's prediction, so that fusion and
//! refinement can be measured before (and independently of) a trained network.

use cnnslam_core::{Frame, Intrinsics};
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use crate::blur::{blur_valid, gaussian_blur};
use crate::ground_truth::ground_truth_depth;
use crate::{one_hot, ClassProbabilities, DepthPredictor, DepthValues, PredictError, Prediction};

/// The error model (`configs/slam.toml`, section `[degraded_gt]`). Lengths in the image are
/// shares of its width, so that the character does not change with resolution.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DegradedConfig {
    /// Seed of every random choice; with the frame index it fixes each prediction.
    pub seed: u64,
    /// The focal length (pixels at 640 px width) of the camera the imitated network was
    /// trained with; its depth comes out `f_train / f_cur` times the truth, which eq. 5.5 undoes.
    pub f_train: f64,
    /// Standard deviation of the low-pass blur that smears object boundaries.
    pub blur_sigma: f64,
    /// Standard deviation of the log of the smooth multiplicative scale-error field …
    pub scale_field_sigma: f64,
    /// … whose random values sit on a grid this many cells across the image.
    pub scale_field_cells: usize,
    /// Global scale bias of every prediction (1 = none) …
    pub scale_bias: f64,
    /// … and the standard deviation of its log from one keyframe to the next.
    pub scale_jitter: f64,
    /// Standard deviation of the per-pixel multiplicative noise.
    pub noise_sigma: f64,
    /// Standard deviation of the blur of the one-hot labels.
    pub label_blur_sigma: f64,
    /// Regions per prediction where a wrong class dominates …
    pub wrong_regions: usize,
    /// … discs of up to this radius.
    pub wrong_region_radius: f64,
}

/// Ground truth through the error model of [`DegradedConfig`].
#[derive(Clone, Debug)]
pub struct DegradedGroundTruth {
    pub config: DegradedConfig,
}

/// A smooth random field with zero mean and unit variance over the image: a `cells` ×
/// `cells · h / w` grid of standard normal values, interpolated with smoothstep weights (C¹, no
/// creases at the cell borders), then standardised (interpolation lowers the variance).
fn smooth_field(w: usize, h: usize, cells: usize, rng: &mut Pcg64Mcg) -> Vec<f32> {
    let gx = cells.max(1) + 1;
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        clippy::cast_precision_loss
    )]
    let gy = ((cells.max(1) * h) as f64 / w as f64).ceil() as usize + 1;
    let grid: Vec<f32> = (0..gx * gy).map(|_| StandardNormal.sample(rng)).collect();
    #[expect(clippy::cast_precision_loss)]
    let cell = w as f32 / cells.max(1) as f32;
    let smooth = |t: f32| t * t * (3.0 - 2.0 * t);
    let mut out = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            #[expect(clippy::cast_precision_loss)]
            let (fx, fy) = (x as f32 / cell, y as f32 / cell);
            #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let (ix, iy) = ((fx as usize).min(gx - 2), (fy as usize).min(gy - 2));
            #[expect(clippy::cast_precision_loss)]
            let (tx, ty) = (smooth(fx - ix as f32), smooth(fy - iy as f32));
            let at = |i: usize, j: usize| grid[j * gx + i];
            let top = at(ix, iy) * (1.0 - tx) + at(ix + 1, iy) * tx;
            let bottom = at(ix, iy + 1) * (1.0 - tx) + at(ix + 1, iy + 1) * tx;
            out[y * w + x] = top * (1.0 - ty) + bottom * ty;
        }
    }
    #[expect(clippy::cast_precision_loss)]
    let n = out.len().max(1) as f32;
    let mean = out.iter().sum::<f32>() / n;
    let std = (out.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / n).sqrt();
    if std > 1e-6 {
        out.iter_mut().for_each(|v| *v = (*v - mean) / std);
    }
    out
}

impl DegradedGroundTruth {
    fn rng(&self, frame: &Frame, stream: u64) -> Pcg64Mcg {
        let index = u64::try_from(frame.index).unwrap_or(u64::MAX);
        Pcg64Mcg::seed_from_u64(
            self.config
                .seed
                .wrapping_mul(0x9E37_79B9_7F4A_7C15)
                .wrapping_add(index.wrapping_mul(4) + stream),
        )
    }

    /// The degraded depth: truth (holes filled from around them, as a CNN predicts
    /// everywhere), blurred, times the scale field, the bias, the noise and `f_train / f_cur`.
    fn depth(&self, frame: &Frame, k: &Intrinsics, truth: &[f32]) -> Vec<f32> {
        let c = &self.config;
        let (w, h) = (frame.rgb.width() as usize, frame.rgb.height() as usize);
        #[expect(clippy::cast_precision_loss)]
        let width = w as f64;
        let known: Vec<f32> = truth.iter().copied().filter(|&d| d > 0.0).collect();
        #[expect(clippy::cast_precision_loss)]
        let mean = if known.is_empty() {
            2.0
        } else {
            known.iter().sum::<f32>() / known.len() as f32
        };
        // Blur in inverse depth: a smeared boundary then leans towards the nearer surface, as
        // a network's does, and far walls do not dominate the average.
        let inverse: Vec<f32> = truth
            .iter()
            .map(|&d| if d > 0.0 { 1.0 / d } else { 0.0 })
            .collect();
        #[expect(clippy::cast_possible_truncation)]
        let sigma = (c.blur_sigma * width) as f32;
        let blurred = blur_valid(&inverse, w, h, sigma, 1.0 / mean);
        let mut rng = self.rng(frame, 0);
        let field = smooth_field(w, h, c.scale_field_cells, &mut rng);
        let jitter: f64 = StandardNormal.sample(&mut rng);
        // The imitated network's focal length is given at 640 px width.
        let f_train = c.f_train * width / 640.0;
        #[expect(clippy::cast_possible_truncation)]
        let global = (c.scale_bias * (c.scale_jitter * jitter).exp() * f_train / k.fx) as f32;
        #[expect(clippy::cast_possible_truncation)]
        let (field_sigma, noise_sigma) = (c.scale_field_sigma as f32, c.noise_sigma as f32);
        blurred
            .iter()
            .zip(&field)
            .map(|(&rho, &f)| {
                let noise: f32 = StandardNormal.sample(&mut rng);
                global * (field_sigma * f + noise_sigma * noise).exp() / rho.max(1e-3)
            })
            .collect()
    }

    /// Blurred one-hot labels with a few discs where a wrong class takes over.
    fn classes(&self, frame: &Frame) -> Option<Vec<ClassProbabilities>> {
        let labels = frame.labels.as_ref()?;
        let c = &self.config;
        let (w, h) = (labels.width() as usize, labels.height() as usize);
        let mut probabilities = one_hot(labels);
        #[expect(clippy::cast_possible_truncation, clippy::cast_precision_loss)]
        let sigma = (c.label_blur_sigma * w as f64) as f32;
        let mut plane = vec![0.0; w * h];
        for class in 0..4 {
            for (v, p) in plane.iter_mut().zip(&probabilities) {
                *v = p[class];
            }
            gaussian_blur(&mut plane, w, h, sigma);
            for (p, v) in probabilities.iter_mut().zip(&plane) {
                p[class] = *v;
            }
        }
        let mut rng = self.rng(frame, 1);
        for _ in 0..c.wrong_regions {
            let (cx, cy) = (rng.random_range(0..w), rng.random_range(0..h));
            #[expect(clippy::cast_precision_loss)]
            let radius = c.wrong_region_radius * w as f64 * rng.random_range(0.5..1.0);
            let truth = usize::from(
                labels.get_pixel(
                    u32::try_from(cx).unwrap_or(0),
                    u32::try_from(cy).unwrap_or(0),
                )[0],
            );
            let wrong = (truth.min(3) + rng.random_range(1..4)) % 4;
            #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let r = radius.ceil() as usize;
            for y in cy.saturating_sub(r)..(cy + r + 1).min(h) {
                for x in cx.saturating_sub(r)..(cx + r + 1).min(w) {
                    #[expect(clippy::cast_precision_loss)]
                    let d = ((x as f64 - cx as f64).powi(2) + (y as f64 - cy as f64).powi(2))
                        .sqrt()
                        / radius;
                    if d >= 1.0 {
                        continue;
                    }
                    // Full strength inside, fading out over the outer third.
                    #[expect(clippy::cast_possible_truncation)]
                    let strength = (0.8 * ((1.0 - d) * 3.0).min(1.0)) as f32;
                    let p = &mut probabilities[y * w + x];
                    for (class, v) in p.iter_mut().enumerate() {
                        let target = if class == wrong { 1.0 } else { 0.0 };
                        *v = (1.0 - strength) * *v + strength * target;
                    }
                }
            }
        }
        Some(probabilities)
    }
}

impl DepthPredictor for DegradedGroundTruth {
    fn name(&self) -> &str {
        "degraded-gt"
    }

    fn needs_depth(&self) -> bool {
        true
    }

    fn predict(&self, frame: &Frame, k: &Intrinsics) -> Result<Prediction, PredictError> {
        let truth = ground_truth_depth(frame, "degraded-gt")?;
        let f_train = self.config.f_train * f64::from(frame.rgb.width()) / 640.0;
        Ok(Prediction {
            width: frame.rgb.width() as usize,
            height: frame.rgb.height() as usize,
            depth: self.depth(frame, k, &truth),
            classes: self.classes(frame),
            f_train,
            exact_inverse_depth_sigma: None,
            values: DepthValues::Metric,
        })
    }
}

//! Depth accuracy of predicted or estimated depth maps against ground truth: the share of
//! accurate pixels used by CNN-SLAM (§5.4) and the Chapter 4 metrics (Eigen et al.).

use cnnslam_core::DepthImage;
use serde::Serialize;

use crate::error::{check_same_size, EvalError};

/// A pixel is accurate when its depth is within this fraction of the truth.
pub const ACCURATE_RATIO: f64 = 0.10;

/// Pooled over every pixel of every image added.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct DepthMetrics {
    /// % of pixels with ground truth whose prediction is within 10 % of it; a missing
    /// prediction counts as wrong, so density matters.
    pub accurate_percent: f64,
    /// The same share after each image's depth is divided by its own median ratio d / d*
    /// (median scaling, as monocular depth is scored without scale): the map's shape alone.
    /// A monocular map cannot observe its scale, so a network's bias on one room stays in the
    /// refined map; this tells that error apart from the shape that fusion and stereo refine.
    pub scale_free_accurate_percent: f64,
    /// Mean |d − d*| / d* over pixels where both exist.
    pub rel: f64,
    /// sqrt(mean (d − d*)²), metres.
    pub rmse: f64,
    /// sqrt(mean (ln d − ln d*)²).
    pub rmse_log: f64,
    /// Mean |log10 d − log10 d*|.
    pub log10: f64,
    /// Share of pixels with max(d/d*, d*/d) < 1.25, 1.25², 1.25³.
    pub delta1: f64,
    pub delta2: f64,
    pub delta3: f64,
    /// Pixels with ground truth.
    pub gt_pixels: u64,
    /// Pixels with both ground truth and a prediction.
    pub valid_pixels: u64,
    pub images: usize,
}

/// Sums over images, so that metrics pool all pixels.
#[derive(Clone, Debug, Default)]
pub struct DepthAccumulator {
    gt_pixels: u64,
    valid: u64,
    accurate: u64,
    scale_free_accurate: u64,
    abs_rel: f64,
    sq: f64,
    sq_log: f64,
    log10: f64,
    deltas: [u64; 3],
    images: usize,
}

impl DepthAccumulator {
    /// Adds one image pair (depth in metres, 0 or non-finite = none).
    pub fn add(
        &mut self,
        predicted: &DepthImage,
        truth: &DepthImage,
        what: &str,
    ) -> Result<(), EvalError> {
        check_same_size(predicted.dimensions(), truth.dimensions(), what)?;
        let mut ratios = Vec::new();
        for (p, g) in predicted.pixels().zip(truth.pixels()) {
            let (d, t) = (f64::from(p.0[0]), f64::from(g.0[0]));
            if !(t.is_finite() && t > 0.0) {
                continue;
            }
            self.gt_pixels += 1;
            if !(d.is_finite() && d > 0.0) {
                continue;
            }
            self.valid += 1;
            ratios.push(d / t);
            let rel = (d - t).abs() / t;
            if rel <= ACCURATE_RATIO {
                self.accurate += 1;
            }
            self.abs_rel += rel;
            self.sq += (d - t).powi(2);
            self.sq_log += (d.ln() - t.ln()).powi(2);
            self.log10 += (d.log10() - t.log10()).abs();
            let ratio = (d / t).max(t / d);
            for (k, count) in self.deltas.iter_mut().enumerate() {
                if ratio < 1.25f64.powi(i32::try_from(k).unwrap_or(0) + 1) {
                    *count += 1;
                }
            }
        }
        self.scale_free_accurate += scale_free_accurate(&mut ratios);
        self.images += 1;
        Ok(())
    }

    /// The metrics so far (zeros where nothing was valid).
    #[must_use]
    pub fn metrics(&self) -> DepthMetrics {
        #[expect(clippy::cast_precision_loss)]
        let (n, g) = (self.valid.max(1) as f64, self.gt_pixels.max(1) as f64);
        #[expect(clippy::cast_precision_loss)]
        let share = |c: u64| c as f64 / n;
        #[expect(clippy::cast_precision_loss)]
        DepthMetrics {
            accurate_percent: 100.0 * self.accurate as f64 / g,
            scale_free_accurate_percent: 100.0 * self.scale_free_accurate as f64 / g,
            rel: self.abs_rel / n,
            rmse: (self.sq / n).sqrt(),
            rmse_log: (self.sq_log / n).sqrt(),
            log10: self.log10 / n,
            delta1: share(self.deltas[0]),
            delta2: share(self.deltas[1]),
            delta3: share(self.deltas[2]),
            gt_pixels: self.gt_pixels,
            valid_pixels: self.valid,
            images: self.images,
        }
    }
}

/// Of one image's depth ratios d / d*, how many lie within [`ACCURATE_RATIO`] of their median
/// (the image rescaled by its median ratio).
fn scale_free_accurate(ratios: &mut [f64]) -> u64 {
    if ratios.is_empty() {
        return 0;
    }
    let mid = ratios.len() / 2;
    let median = *ratios.select_nth_unstable_by(mid, f64::total_cmp).1;
    let count = ratios
        .iter()
        .filter(|&&r| (r / median - 1.0).abs() <= ACCURATE_RATIO)
        .count();
    u64::try_from(count).unwrap_or(u64::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Luma;

    #[test]
    fn metrics_on_a_constructed_case() {
        // Truth 2 m everywhere on 4 pixels; prediction: exact, +5 %, ×1.5, missing.
        let truth = DepthImage::from_pixel(2, 2, Luma([2.0]));
        let predicted = DepthImage::from_raw(2, 2, vec![2.0, 2.1, 3.0, 0.0]).expect("2x2");
        let mut acc = DepthAccumulator::default();
        acc.add(&predicted, &truth, "test").expect("same size");
        let m = acc.metrics();
        assert_eq!((m.gt_pixels, m.valid_pixels), (4, 3));
        assert!(
            (m.accurate_percent - 50.0).abs() < 1e-12,
            "2 of 4, the missing one counts as wrong"
        );
        assert!((m.rel - (0.0 + 0.05 + 0.5) / 3.0).abs() < 1e-6);
        assert!((m.rmse - ((0.01 + 1.0) / 3.0f64).sqrt()).abs() < 1e-6);
        assert!((m.delta1 - 2.0 / 3.0).abs() < 1e-12 && (m.delta2 - 1.0).abs() < 1e-12);
        // Median ratio 1.05: exact (−4.8 %) and +5 % are within 10 % of it, ×1.5 is not.
        assert!((m.scale_free_accurate_percent - 50.0).abs() < 1e-12);
        // A map 20 % too far everywhere has no accurate pixel but a perfect shape.
        let far = DepthImage::from_pixel(2, 2, Luma([2.4]));
        let mut biased = DepthAccumulator::default();
        biased.add(&far, &truth, "biased").expect("same size");
        let m = biased.metrics();
        assert_eq!(m.accurate_percent, 0.0);
        assert!((m.scale_free_accurate_percent - 100.0).abs() < 1e-12);
        let wrong = DepthImage::new(3, 2);
        assert!(acc.add(&wrong, &truth, "kf 1").is_err());
    }
}

//! The semantic point map against the truth: each map point of a keyframe compared with the
//! ground-truth depth and label of its own pixel in that keyframe's frame.

use cnnslam_core::SemanticClass;
use serde::Serialize;

/// A map point within this distance (m) of the true surface counts as accurate, and a true
/// pixel with such a point as covered.
pub const MAP_TOLERANCE_M: f64 = 0.05;

/// One sampled keyframe pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapSample {
    /// The depth (m) of the map point made from this pixel, if the map has one.
    pub point_depth: Option<f32>,
    /// Its class, if the map is labelled.
    pub point_label: Option<u8>,
    /// The true depth (m, 0 = none) and class (255 = none) of the pixel.
    pub truth_depth: f32,
    pub truth_label: u8,
    /// The length of `K⁻¹ (u, v, 1)ᵀ`: a depth error times this is the distance between the
    /// two points on the pixel's ray.
    pub ray: f32,
}

/// Accumulates map samples over keyframes.
#[derive(Clone, Debug, Default)]
pub struct MapAccumulator {
    /// Per scored point (a map point on a pixel with a true depth): its depth, the true depth
    /// and the ray factor.
    scored: Vec<(f32, f32, f32)>,
    labelled: u64,
    correct: u64,
    truth_pixels: u64,
    covered: u64,
    keyframes: usize,
    other_view_labels: u64,
    other_view_correct: u64,
}

/// What `cnnslam eval` reports of the map.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MapMetrics {
    pub keyframes: usize,
    /// Map points with a true depth to compare with.
    pub points: usize,
    pub median_error_m: f64,
    pub p90_error_m: f64,
    /// Share of those within [`MAP_TOLERANCE_M`] of the true surface.
    pub within_5cm_percent: f64,
    /// The median of point depth / true depth over the scored points: the map's scale error,
    /// which a monocular map cannot observe (its predictor's bias) …
    pub median_scale: f64,
    /// … and the figures after dividing every point's depth by it (one scale for the whole
    /// map, as a Sim(3) alignment of a monocular run would apply).
    pub median_error_scaled_m: f64,
    pub within_5cm_scaled_percent: f64,
    /// Labelled map points on a pixel with a true class, and the share of them right.
    pub labelled_points: u64,
    pub label_accuracy_percent: Option<f64>,
    /// Labelled map points checked in the view of another keyframe that sees the same surface,
    /// against that keyframe's true class, and the share right.
    pub other_view_labels: u64,
    pub other_view_label_accuracy_percent: Option<f64>,
    /// Share of the pixels with a true depth that have a map point within
    /// [`MAP_TOLERANCE_M`].
    pub completeness_percent: f64,
    pub truth_pixels: u64,
}

/// The distance between a point at `depth` and the true surface at `truth` on a pixel's ray
/// (`ray`: the length of `K⁻¹ (u, v, 1)ᵀ`).
fn distance(depth: f32, truth: f32, ray: f32) -> f64 {
    f64::from((depth - truth).abs() * ray)
}

/// The value at share `q` of the sorted, non-empty `sorted` (the nearest rank).
#[expect(
    clippy::cast_precision_loss,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss
)]
fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// How many of `errors` are within [`MAP_TOLERANCE_M`].
fn within_tolerance(errors: &[f64]) -> u64 {
    errors.iter().filter(|&&e| e <= MAP_TOLERANCE_M).count() as u64
}

impl MapAccumulator {
    /// Adds one keyframe's samples.
    pub fn add(&mut self, samples: &[MapSample]) {
        self.keyframes += 1;
        for s in samples {
            let has_truth = s.truth_depth > 0.0 && s.truth_depth.is_finite();
            let error = s
                .point_depth
                .filter(|_| has_truth)
                .map(|d| distance(d, s.truth_depth, s.ray));
            if has_truth {
                self.truth_pixels += 1;
                if error.is_some_and(|e| e <= MAP_TOLERANCE_M) {
                    self.covered += 1;
                }
            }
            if let (Some(_), Some(d)) = (error, s.point_depth) {
                self.scored.push((d, s.truth_depth, s.ray));
            }
            if let (Some(_), Some(label), Some(truth)) = (
                s.point_depth,
                s.point_label,
                SemanticClass::from_id(s.truth_label),
            ) {
                self.labelled += 1;
                self.correct += u64::from(label == truth.id());
            }
        }
    }

    /// Adds labels checked in other keyframes' views: `checked` points, `right` of them with the
    /// true class.
    pub fn add_other_view(&mut self, checked: u64, right: u64) {
        self.other_view_labels += checked;
        self.other_view_correct += right.min(checked);
    }

    /// Each scored point's distance to the true surface on its ray.
    fn distances(&self) -> Vec<f64> {
        self.scored
            .iter()
            .map(|&(d, t, ray)| distance(d, t, ray))
            .collect()
    }

    /// The median depth ratio of the scored points and each point's distance to the truth
    /// after its depth is divided by it.
    fn scaled_errors(&self) -> (f64, Vec<f64>) {
        let mut ratios: Vec<f64> = self
            .scored
            .iter()
            .map(|&(d, t, _)| f64::from(d) / f64::from(t))
            .collect();
        ratios.sort_by(f64::total_cmp);
        let scale = ratios[ratios.len() / 2];
        let errors = self
            .scored
            .iter()
            .map(|&(d, t, ray)| (f64::from(d) / scale - f64::from(t)).abs() * f64::from(ray))
            .collect();
        (scale, errors)
    }

    /// The figures so far; `None` before any map point met a true depth.
    #[must_use]
    pub fn metrics(&self) -> Option<MapMetrics> {
        if self.scored.is_empty() {
            return None;
        }
        let mut sorted = self.distances();
        sorted.sort_by(f64::total_cmp);
        let (median_scale, mut scaled) = self.scaled_errors();
        scaled.sort_by(f64::total_cmp);
        #[expect(clippy::cast_precision_loss)]
        let percent = |a: u64, b: u64| {
            if b == 0 {
                0.0
            } else {
                100.0 * a as f64 / b as f64
            }
        };
        Some(MapMetrics {
            keyframes: self.keyframes,
            points: sorted.len(),
            median_error_m: quantile(&sorted, 0.5),
            p90_error_m: quantile(&sorted, 0.9),
            within_5cm_percent: percent(within_tolerance(&sorted), sorted.len() as u64),
            median_scale,
            median_error_scaled_m: quantile(&scaled, 0.5),
            within_5cm_scaled_percent: percent(within_tolerance(&scaled), scaled.len() as u64),
            labelled_points: self.labelled,
            label_accuracy_percent: (self.labelled > 0)
                .then(|| percent(self.correct, self.labelled)),
            other_view_labels: self.other_view_labels,
            other_view_label_accuracy_percent: (self.other_view_labels > 0)
                .then(|| percent(self.other_view_correct, self.other_view_labels)),
            completeness_percent: percent(self.covered, self.truth_pixels),
            truth_pixels: self.truth_pixels,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(point: Option<f32>, truth: f32, label: Option<u8>, truth_label: u8) -> MapSample {
        MapSample {
            point_depth: point,
            point_label: label,
            truth_depth: truth,
            truth_label,
            ray: 1.0,
        }
    }

    #[test]
    fn figures_by_hand() {
        let mut acc = MapAccumulator::default();
        assert_eq!(acc.metrics(), None);
        acc.add(&[
            // 1 cm off, right label.
            sample(Some(2.01), 2.0, Some(1), 1),
            // 10 cm off, wrong label.
            sample(Some(2.1), 2.0, Some(0), 1),
            // No point: counts against completeness only.
            sample(None, 2.0, None, 1),
            // No true depth: its label still counts; no true class: not counted.
            sample(Some(2.0), 0.0, Some(2), 2),
            sample(Some(2.0), 2.0, Some(3), 255),
        ]);
        let m = acc.metrics().expect("in the test");
        assert_eq!(m.points, 3);
        assert!(
            (m.median_error_m - 0.01).abs() < 1e-6,
            "{}",
            m.median_error_m
        );
        assert!((m.p90_error_m - 0.1).abs() < 1e-6);
        assert!((m.within_5cm_percent - 200.0 / 3.0).abs() < 1e-9);
        assert_eq!(m.labelled_points, 3);
        assert!((m.label_accuracy_percent.expect("in the test") - 200.0 / 3.0).abs() < 1e-9);
        assert_eq!(m.truth_pixels, 4);
        assert!((m.completeness_percent - 50.0).abs() < 1e-9);
        assert_eq!(m.other_view_label_accuracy_percent, None);
        acc.add_other_view(4, 3);
        let m = acc.metrics().expect("metrics");
        assert_eq!(m.other_view_labels, 4);
        assert_eq!(m.other_view_label_accuracy_percent, Some(75.0));
    }

    /// A map 10 % too deep everywhere: far off before the scale is taken out, exact after.
    #[test]
    fn one_global_scale_takes_out_a_predictors_bias() {
        let mut acc = MapAccumulator::default();
        acc.add(&[
            sample(Some(2.2), 2.0, None, 255),
            sample(Some(3.3), 3.0, None, 255),
            sample(Some(1.1), 1.0, None, 255),
        ]);
        let m = acc.metrics().expect("in the test");
        assert!(
            (m.median_error_m - 0.2).abs() < 1e-6,
            "{}",
            m.median_error_m
        );
        assert!((m.median_scale - 1.1).abs() < 1e-6);
        assert!(m.median_error_scaled_m < 1e-6);
        assert!((m.within_5cm_scaled_percent - 100.0).abs() < 1e-9);
        assert!(m.within_5cm_percent < 1e-9);
    }

    #[test]
    fn the_ray_turns_a_depth_error_into_a_distance() {
        let mut acc = MapAccumulator::default();
        let mut s = sample(Some(2.04), 2.0, None, 255);
        s.ray = 1.5;
        acc.add(&[s]);
        let m = acc.metrics().expect("in the test");
        assert!((m.median_error_m - 0.06).abs() < 1e-6);
        assert_eq!(m.within_5cm_percent, 0.0);
    }
}

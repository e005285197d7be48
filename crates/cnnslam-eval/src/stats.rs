//! Summary statistics of an error series, computed as numpy does (population std, median the
//! mean of the two middle values), so that they match evo's.

use serde::Serialize;

/// RMSE, mean, median, standard deviation, min and max of a series, and its length.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Stats {
    pub rmse: f64,
    pub mean: f64,
    pub median: f64,
    pub std: f64,
    pub min: f64,
    pub max: f64,
    pub count: usize,
}

impl Stats {
    /// The statistics of `values`; `None` when empty.
    #[must_use]
    pub fn of(values: &[f64]) -> Option<Self> {
        if values.is_empty() {
            return None;
        }
        #[expect(clippy::cast_precision_loss)]
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let rmse = (values.iter().map(|v| v * v).sum::<f64>() / n).sqrt();
        let std = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        let mid = sorted.len() / 2;
        let median = if sorted.len().is_multiple_of(2) {
            0.5 * (sorted[mid - 1] + sorted[mid])
        } else {
            sorted[mid]
        };
        Some(Self {
            rmse,
            mean,
            median,
            std,
            min: sorted[0],
            max: sorted[sorted.len() - 1],
            count: values.len(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_numpy_on_a_small_series() {
        // numpy: rmse 2.7386127875, mean 2.5, median 2.5, std 1.1180339887 for [1, 2, 3, 4].
        let s = Stats::of(&[4.0, 1.0, 3.0, 2.0]).expect("non-empty");
        assert!((s.rmse - 2.738_612_787_5).abs() < 1e-9);
        assert!((s.mean - 2.5).abs() < 1e-12 && (s.median - 2.5).abs() < 1e-12);
        assert!((s.std - 1.118_033_988_7).abs() < 1e-9);
        assert_eq!((s.min, s.max, s.count), (1.0, 4.0, 4));
        assert_eq!(Stats::of(&[5.0, 1.0, 3.0]).expect("odd").median, 3.0);
        assert!(Stats::of(&[]).is_none());
    }
}

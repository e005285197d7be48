//! A new keyframe's depth: the CNN prediction, rescaled to this camera, fused with the depth
//! propagated from the previous keyframe (dissertation eq. 5.5–5.10, ALGORITHM.md §3).
//!
//! The dissertation writes this step in depth `D` with variances `U` (m²); so does this module.

use serde::{Deserialize, Serialize};

use crate::depth_map::{median, DepthMap};

/// Constants of the fusion (`configs/slam.toml`, section `[fusion]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FusionConfig {
    /// σ_p² of eq. 5.8: white noise added to the propagated uncertainty, m².
    pub propagation_noise: f32,
    /// Where nothing propagates (the first keyframe, newly seen parts) the prediction keeps a
    /// standard deviation of this share of its depth ("a large uncertainty").
    pub unpropagated_sigma: f32,
    /// A floor on the prediction's standard deviation as a share of its depth, so that a
    /// prediction which agrees with the propagated depth by chance (eq. 5.7 then gives 0) does
    /// not claim perfect certainty. Not in the dissertation.
    pub min_prediction_sigma: f32,
    /// Give the map the mean scale of all predictions so far ([`scale_offset`]). Not in the
    /// dissertation.
    pub scale_averaging: bool,
}

/// How much larger, in log scale, a new prediction is than the depth propagated into its
/// keyframe: the median of `ln(D_init / D_kj(p′))` over the pixels where both exist (at least
/// a twentieth of the image), or `None`.
///
/// Monocular stereo cannot observe scale: refined depth keeps the scale of the prediction it
/// started from, and eq. 5.9 hands it on, since refined depth is far more certain than a new
/// prediction. Each prediction's global scale error (a network's bias and per-image jitter)
/// would thus fix the map's scale once and for all. Moving the propagated depth by
/// `offset / k` at the k-th keyframe keeps the map at the mean log scale of the k predictions
/// instead, so that per-keyframe scale errors average out. Not in the dissertation.
#[must_use]
pub fn scale_offset(prediction: &[f32], propagated: &DepthMap) -> Option<f32> {
    let mut logs: Vec<f32> = prediction
        .iter()
        .zip(&propagated.depth)
        .filter(|(&d, &p)| d > 0.0 && p > 0.0)
        .map(|(&d, &p)| (d / p).ln())
        .collect();
    if logs.is_empty() || logs.len() < prediction.len() / 20 {
        return None;
    }
    Some(median(&mut logs))
}

/// `map` (depth and variance) scaled by `exp(log_scale)`.
pub fn rescale(map: &mut DepthMap, log_scale: f32) {
    let factor = log_scale.exp();
    map.depth.iter_mut().for_each(|d| *d *= factor);
    map.variance.iter_mut().for_each(|v| *v *= factor * factor);
}

/// Eq. 5.5: `D_init = (f_cur / f_train) · CNN(I)`. A network trained on a camera of focal
/// length `f_train` predicts the depth at which an object would have the size it has in the
/// image *for that camera*; for a camera of focal length `f_cur` the same image size means a
/// depth `f_cur / f_train` times as large.
#[must_use]
pub fn focal_rescale(predicted_depth: f32, f_current: f64, f_train: f64) -> f32 {
    #[expect(clippy::cast_possible_truncation)]
    let ratio = (f_current / f_train) as f32;
    predicted_depth * ratio
}

/// Eq. 5.7: the prediction's uncertainty is its squared disagreement with the propagated
/// depth, `U_init = (D_init − D_kj(p′))²`.
#[must_use]
pub fn initial_uncertainty(d_init: f32, d_propagated: f32) -> f32 {
    (d_init - d_propagated) * (d_init - d_propagated)
}

/// Eq. 5.8: the propagated uncertainty, `Ũ = (D_kj(p′) / D_init(p)) · U_kj(p′) + σ_p²`.
#[must_use]
pub fn propagated_uncertainty(
    d_propagated: f32,
    u_propagated: f32,
    d_init: f32,
    sigma_p2: f32,
) -> f32 {
    d_propagated / d_init * u_propagated + sigma_p2
}

/// Eq. 5.9–5.10: the uncertainty-weighted fusion of the prediction `(D_init, U_init)` with the
/// propagated depth `(D_kj, Ũ)`:
///
/// ```text
/// D = (Ũ · D_init + U_init · D_kj) / (U_init + Ũ),   U = U_init · Ũ / (U_init + Ũ)
/// ```
///
/// (each value weighted by the other's uncertainty; the fused variance is below both).
#[must_use]
pub fn fuse(d_init: f32, u_init: f32, d_propagated: f32, u_tilde: f32) -> (f32, f32) {
    let total = u_init + u_tilde;
    if total <= 0.0 {
        return (d_init, 0.0);
    }
    (
        (u_tilde * d_init + u_init * d_propagated) / total,
        u_init * u_tilde / total,
    )
}

/// The whole step for one keyframe: `prediction` is `D_init` (already rescaled by eq. 5.5,
/// 0 = no prediction), `propagated` the previous keyframe's depth and uncertainty warped into
/// this keyframe (eq. 5.6, [`crate::propagate`]), if there is a previous keyframe.
#[must_use]
pub fn fuse_keyframe_depth(
    prediction: &[f32],
    width: usize,
    height: usize,
    propagated: Option<&DepthMap>,
    config: &FusionConfig,
) -> DepthMap {
    let n = width * height;
    let mut depth = vec![0.0; n];
    let mut variance = vec![0.0; n];
    for i in 0..n {
        let d_init = prediction[i];
        let prop = propagated.map(|p| (p.depth[i], p.variance[i]));
        match prop {
            Some((d_p, u_p)) if d_p > 0.0 && d_init > 0.0 => {
                let floor = (config.min_prediction_sigma * d_init).powi(2);
                let u_init = initial_uncertainty(d_init, d_p).max(floor);
                let u_tilde = propagated_uncertainty(d_p, u_p, d_init, config.propagation_noise);
                (depth[i], variance[i]) = fuse(d_init, u_init, d_p, u_tilde);
            }
            Some((d_p, u_p)) if d_p > 0.0 => {
                (depth[i], variance[i]) = (d_p, u_p + config.propagation_noise);
            }
            _ if d_init > 0.0 => {
                (depth[i], variance[i]) = (d_init, (config.unpropagated_sigma * d_init).powi(2));
            }
            _ => {}
        }
    }
    DepthMap {
        width,
        height,
        depth,
        variance,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> FusionConfig {
        FusionConfig {
            propagation_noise: 0.0004,
            unpropagated_sigma: 0.2,
            min_prediction_sigma: 0.0,
            scale_averaging: false,
        }
    }

    #[test]
    fn scale_offset_is_the_median_log_ratio_and_rescale_applies_it() {
        let prediction = [1.1, 2.2, 4.4, 1.0, 0.0];
        let mut propagated = DepthMap {
            width: 5,
            height: 1,
            depth: vec![1.0, 2.0, 4.0, 0.0, 3.0],
            variance: vec![0.01, 0.0, 0.0, 0.0, 0.0],
        };
        let offset = scale_offset(&prediction, &propagated).expect("overlap");
        assert!((offset - 1.1f32.ln()).abs() < 1e-6);
        rescale(&mut propagated, offset);
        assert!((propagated.depth[1] - 2.2).abs() < 1e-6);
        assert!((propagated.variance[0] - 0.0121).abs() < 1e-7);
        let empty = DepthMap {
            depth: vec![0.0; 5],
            ..propagated
        };
        assert_eq!(scale_offset(&prediction, &empty), None);
    }

    #[test]
    fn focal_rescale_by_hand() {
        // A network trained at f = 500 px sees an ICL frame (f = 481.2): 2 m becomes 1.9248 m.
        assert!((focal_rescale(2.0, 481.2, 500.0) - 1.9248).abs() < 1e-6);
        assert_eq!(focal_rescale(2.0, 525.0, 525.0), 2.0);
    }

    #[test]
    fn uncertainties_by_hand() {
        assert!((initial_uncertainty(2.0, 2.3) - 0.09).abs() < 1e-6);
        // (2.2 / 2.0) · 0.01 + 0.0004 = 0.0114
        assert!((propagated_uncertainty(2.2, 0.01, 2.0, 0.0004) - 0.0114).abs() < 1e-7);
    }

    #[test]
    fn fusion_by_hand_and_towards_the_more_certain_input() {
        // U_init = 0.09, Ũ = 0.01: D = (0.01 · 2 + 0.09 · 2.3) / 0.1 = 2.27, U = 0.0009 / 0.1.
        let (d, u) = fuse(2.0, 0.09, 2.3, 0.01);
        assert!((d - 2.27).abs() < 1e-6 && (u - 0.009).abs() < 1e-7);
        assert!(
            u < 0.01,
            "fused variance below both inputs' (0.01 and 0.09)"
        );
        // The more certain the propagated depth, the closer the result comes to it.
        let (d_more, _) = fuse(2.0, 0.09, 2.3, 0.001);
        assert!((d_more - 2.3).abs() < (d - 2.3).abs());
        // Equal uncertainties: the mean.
        assert!((fuse(2.0, 0.04, 3.0, 0.04).0 - 2.5).abs() < 1e-6);
    }

    #[test]
    fn keyframe_fusion_covers_every_case() {
        let c = config();
        let prediction = [2.0, 2.0, 0.0, 0.0];
        let propagated = DepthMap {
            width: 4,
            height: 1,
            depth: vec![2.3, 0.0, 1.5, 0.0],
            variance: vec![0.01, 0.0, 0.02, 0.0],
        };
        let f = fuse_keyframe_depth(&prediction, 4, 1, Some(&propagated), &c);
        // Both: eq. 5.7–5.10 with Ũ = 2.3 / 2 · 0.01 + 0.0004 = 0.0119.
        let (d, u) = fuse(2.0, 0.09, 2.3, 0.0119);
        assert!((f.depth[0] - d).abs() < 1e-6 && (f.variance[0] - u).abs() < 1e-7);
        // Prediction only: kept with σ = 20 % of its depth.
        assert!(f.depth[1] == 2.0 && (f.variance[1] - 0.16).abs() < 1e-7);
        // Propagated only: kept, with the white noise added.
        assert!((f.depth[2] - 1.5).abs() < 1e-6 && (f.variance[2] - 0.0204).abs() < 1e-7);
        // Neither: no depth.
        assert_eq!((f.depth[3], f.variance[3]), (0.0, 0.0));
        // No previous keyframe: the prediction everywhere it exists.
        let first = fuse_keyframe_depth(&prediction, 4, 1, None, &c);
        assert_eq!(first.depth, vec![2.0, 2.0, 0.0, 0.0]);
    }
}

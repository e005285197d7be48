//! Relative depth predictions (`affine-inverse`: inverse depth up to an unknown scale and shift,
//! as MiDaS-like networks give) made metric before the fusion of eq. 5.6: each keyframe's
//! values `v` are fitted to a reference depth `z` as `1/z ≈ s·v + t` by a robust fit, then
//! `D_init = 1 / (s·v + t)`. The reference is the depth propagated from the previous keyframe;
//! the first keyframe, with nothing propagated, follows the first keyframe's scale policy
//! (its ground truth when the dataset has it, as the stereo-only baseline does; else a median
//! depth). Not in the dissertation, whose network is metric.
//!
//! The fit must survive what the propagated map gets wrong (occlusions, moving things,
//! pixels the previous keyframe never saw right): RANSAC over pairs of pixels finds the
//! largest set that one affine map explains within a relative tolerance, and least squares on
//! that set gives the answer.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

use crate::depth_map::median;

/// The affine map from a prediction's values to inverse depth, `1/z = scale · v + shift`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AffineFit {
    pub scale: f32,
    pub shift: f32,
    /// Pixels the map explains (within [`INLIER_TOLERANCE`]); 0 for a fit without reference.
    pub inliers: usize,
}

/// A pixel agrees with a candidate map when its inverse depth is within this share of the
/// reference's. Wide enough (10 %) that the consensus is the whole overlap of a network whose
/// scale errors vary smoothly over the image, not one patch of it, whose local scale would
/// then be handed from keyframe to keyframe.
pub const INLIER_TOLERANCE: f32 = 0.1;
/// Pairs of pixels tried; with half the pixels outliers, 200 tries miss an all-inlier pair
/// with probability `0.75^200`.
const RANSAC_TRIES: usize = 200;
/// At most this many pixels take part (an even subsample), which keeps the fit a millisecond.
const MAX_PIXELS: usize = 20_000;

/// The robust fit of `1/reference ≈ scale · values + shift` over the pixels where both are
/// known (reference > 0, value finite). With `reference_variance` (m², the propagated depth's)
/// the final least squares weighs each pixel by its reference's certainty, so that depth
/// refined by stereo counts more than depth only carried over. `None` when fewer than
/// `min_inliers` pixels agree with the best map, or none has a positive scale (the values do
/// not grow with inverse depth).
#[must_use]
pub fn fit_affine_inverse(
    values: &[f32],
    reference: &[f32],
    reference_variance: Option<&[f32]>,
    min_inliers: usize,
) -> Option<AffineFit> {
    let all: Vec<Sample> = values
        .iter()
        .zip(reference)
        .enumerate()
        .filter(|(_, (v, z))| v.is_finite() && **z > 0.0)
        .map(|(i, (&v, &z))| {
            // Relative weights: 1 / (σ_z / z)², or 1 without variances.
            let weight = reference_variance
                .and_then(|var| var.get(i))
                .filter(|var| **var > 0.0 && var.is_finite())
                .map_or(1.0, |var| z * z / var);
            Sample {
                value: v,
                inverse: 1.0 / z,
                weight,
            }
        })
        .collect();
    if all.len() < min_inliers.max(2) {
        return None;
    }
    // Counts on the subsample stand for `step` times as many pixels.
    let step = all.len().div_ceil(MAX_PIXELS).max(1);
    let pairs: Vec<Sample> = all.into_iter().step_by(step).collect();
    // Deterministic: the same keyframe gets the same fit.
    let mut rng = Pcg64Mcg::seed_from_u64(0x5eed);
    let mut best: Option<(usize, f32, f32)> = None;
    for _ in 0..RANSAC_TRIES {
        let (a, b) = (
            pairs[rng.random_range(0..pairs.len())],
            pairs[rng.random_range(0..pairs.len())],
        );
        let dv = a.value - b.value;
        if dv.abs() < 1e-9 {
            continue;
        }
        let scale = (a.inverse - b.inverse) / dv;
        if !(scale > 0.0 && scale.is_finite()) {
            continue;
        }
        let shift = a.inverse - scale * a.value;
        let count = pairs.iter().filter(|&&p| agrees(p, scale, shift)).count();
        if best.is_none_or(|(n, _, _)| count > n) {
            best = Some((count, scale, shift));
        }
    }
    let (_, mut scale, mut shift) = best?;
    // Least squares on the consensus, twice (the set follows the refined map once).
    let mut inliers = 0;
    for _ in 0..2 {
        let set: Vec<Sample> = pairs
            .iter()
            .copied()
            .filter(|&p| agrees(p, scale, shift))
            .collect();
        inliers = set.len();
        if let Some((s, t)) = least_squares(&set) {
            (scale, shift) = (s, t);
        }
    }
    // Least squares in inverse depth leaves the depth ratio's median off 1 by a per cent or
    // two when the values are noisy (E[1/x] ≠ 1/E[x]), and the consensus may be the part of
    // the overlap where the network's scale error happens to be uniform, off the rest by more
    // than the tolerance; a chain of keyframes would add either up. So the map is scaled so
    // that the median ratio over the whole overlap is exactly 1: the median still ignores
    // gross errors up to half the weight. Measured over the suite and three predictor seeds
    // (docs/mapping.md): 32 mm mean ATE instead of 41 mm with the consensus' median.
    let mut ratios: Vec<(f32, f32)> = pairs
        .iter()
        .map(|p| ((scale * p.value + shift) / p.inverse, p.weight))
        .collect();
    if let Some(median) = weighted_median(&mut ratios) {
        scale /= median;
        shift /= median;
    }
    let inliers = inliers * step;
    (inliers >= min_inliers && scale > 0.0).then_some(AffineFit {
        scale,
        shift,
        inliers,
    })
}

/// The value below and above which half the weight lies.
fn weighted_median(items: &mut [(f32, f32)]) -> Option<f32> {
    items.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f32 = items.iter().map(|i| i.1).sum();
    let mut below = 0.0;
    for &(value, weight) in items.iter() {
        below += weight;
        if below >= 0.5 * total {
            return Some(value);
        }
    }
    None
}

/// One pixel of the fit: the prediction's value, the reference's inverse depth and the
/// certainty of that reference (relative).
#[derive(Clone, Copy, Debug)]
struct Sample {
    value: f32,
    inverse: f32,
    weight: f32,
}

/// Whether the sample lies within the relative tolerance of the map.
fn agrees(p: Sample, scale: f32, shift: f32) -> bool {
    (scale * p.value + shift - p.inverse).abs() <= INLIER_TOLERANCE * p.inverse
}

/// The map `y = s·x + t` (`x` the value, `y` the reference's inverse depth) that fits
/// `points`, `None` when the inverse depths do not vary. The prediction is regressed on the
/// reference, `x ≈ α·y + β` by weighted least squares (weights `w / y²`: relative errors), and
/// the line inverted: the error is in the prediction, and regressing the reference on it
/// instead would flatten the map (regression dilution) and set near and far depths apart by a
/// few per cent on every keyframe, a bias a chain of keyframes adds up.
fn least_squares(points: &[Sample]) -> Option<(f32, f32)> {
    let (mut sw, mut sx, mut sy, mut syy, mut sxy) = (0f64, 0f64, 0f64, 0f64, 0f64);
    for p in points {
        let w = f64::from(p.weight) / f64::from(p.inverse * p.inverse);
        let (x, y) = (f64::from(p.value), f64::from(p.inverse));
        sw += w;
        sx += w * x;
        sy += w * y;
        syy += w * y * y;
        sxy += w * x * y;
    }
    let det = sw * syy - sy * sy;
    if det.abs() <= 1e-12 * sw * syy.max(1e-30) {
        return None;
    }
    let alpha = (sw * sxy - sx * sy) / det;
    let beta = (sx - alpha * sy) / sw;
    if alpha.abs() < 1e-30 {
        return None;
    }
    #[expect(clippy::cast_possible_truncation)]
    Some(((1.0 / alpha) as f32, (-beta / alpha) as f32))
}

/// The first keyframe's map without any reference depth: no shift, and the scale that puts
/// the median value at `median_depth` metres. The map's scale is then a guess (report
/// trajectories with a Sim(3) alignment).
#[must_use]
pub fn median_depth_fit(values: &[f32], median_depth: f32) -> Option<AffineFit> {
    let mut positive: Vec<f32> = values.iter().copied().filter(|v| *v > 0.0).collect();
    if positive.is_empty() || median_depth <= 0.0 {
        return None;
    }
    let median = median(&mut positive);
    Some(AffineFit {
        scale: 1.0 / (median * median_depth),
        shift: 0.0,
        inliers: 0,
    })
}

/// `D_init` from the values under `fit`: `1 / (scale · v + shift)`, 0 where that is not a
/// positive finite depth.
#[must_use]
pub fn affine_depth(values: &[f32], fit: &AffineFit) -> Vec<f32> {
    values
        .iter()
        .map(|&v| {
            let inverse = fit.scale * v + fit.shift;
            if inverse > 0.0 && inverse.is_finite() {
                1.0 / inverse
            } else {
                0.0
            }
        })
        .collect()
}

#[cfg(test)]
// Test arithmetic on small, known numbers: the casts cannot lose anything.
#[allow(
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_precision_loss,
    clippy::cast_sign_loss
)]
mod tests {
    use super::*;

    /// Values made from a known depth by `v = (1/z − t) / s`; then 40 % of the reference replaced by
    /// depth off by a factor 1.3–3 (occlusions, stale propagated pixels). The fit finds `s`
    /// and `t` and the depth comes back.
    #[test]
    fn the_fit_recovers_a_known_scale_and_shift_under_outliers() {
        let (s, t) = (0.37f32, -0.12f32);
        // More pixels than the fit takes part, so that the subsample's counts are scaled.
        let n = 50_000;
        #[expect(clippy::cast_precision_loss)]
        let truth: Vec<f32> = (0..n)
            .map(|i| 0.8 + 3.0 * ((i * 7919) % n) as f32 / n as f32)
            .collect();
        let values: Vec<f32> = truth.iter().map(|z| (1.0 / z - t) / s).collect();
        let mut reference = truth.clone();
        let mut rng = Pcg64Mcg::seed_from_u64(11);
        for z in reference.iter_mut() {
            if rng.random_bool(0.4) {
                *z *= rng.random_range(1.3..3.0);
            }
        }
        let fit = fit_affine_inverse(&values, &reference, None, 29_000).expect("fit");
        assert!((fit.scale - s).abs() < 1e-3 * s, "{fit:?}");
        assert!((fit.shift - t).abs() < 1e-3, "{fit:?}");
        assert!(
            (28_000..=32_000).contains(&fit.inliers),
            "{} inliers",
            fit.inliers
        );
        assert!(fit_affine_inverse(&values, &reference, None, 33_000).is_none());
        let depth = affine_depth(&values, &fit);
        for (d, z) in depth.iter().zip(&truth) {
            assert!((d - z).abs() < 1e-3 * z, "{d} against {z}");
        }
    }

    /// Values with 10 % noise of their own against an exact reference: regressing the values
    /// on the reference keeps near and far depths where they are; the other way round would
    /// pull them together (regression dilution), near pixels too far and far ones too near.
    #[test]
    fn noisy_values_do_not_flatten_the_map() {
        let n = 20_000;
        let mut rng = Pcg64Mcg::seed_from_u64(4);
        #[expect(clippy::cast_precision_loss)]
        let truth: Vec<f32> = (0..n).map(|i| 1.0 + 3.0 * i as f32 / n as f32).collect();
        let values: Vec<f32> = truth
            .iter()
            .map(|z| 3.0 * (1.0 / z) * (1.0 + rng.random_range(-0.1..0.1)) + 0.2)
            .collect();
        let fit = fit_affine_inverse(&values, &truth, None, 1000).expect("fit");
        // The noiseless map is scale 1/3, shift −0.2/3.
        assert!((fit.scale * 3.0 - 1.0).abs() < 0.02, "{fit:?}");
        assert!((fit.shift * 3.0 / 0.2 + 1.0).abs() < 0.1, "{fit:?}");
    }

    /// Two thirds of the reference 8 % too far (within the tolerance, so in the consensus) but
    /// 10 times less certain (σ): weighted by certainty the fit follows the certain third,
    /// unweighted the majority.
    #[test]
    fn certain_reference_depth_counts_more() {
        let n = 4000;
        #[expect(clippy::cast_precision_loss)]
        let truth: Vec<f32> = (0..n).map(|i| 1.0 + 2.0 * i as f32 / n as f32).collect();
        let values: Vec<f32> = truth.iter().map(|z| 2.0 / z + 0.1).collect();
        let reference: Vec<f32> = truth
            .iter()
            .enumerate()
            .map(|(i, z)| if i % 3 == 0 { *z } else { 1.08 * z })
            .collect();
        let variance: Vec<f32> = reference
            .iter()
            .enumerate()
            .map(|(i, z)| {
                if i % 3 == 0 {
                    1e-4 * z * z
                } else {
                    1e-2 * z * z
                }
            })
            .collect();
        let fit = fit_affine_inverse(&values, &reference, Some(&variance), 100).expect("fit");
        let depth = affine_depth(&values, &fit);
        for (d, z) in depth.iter().zip(&truth).step_by(3) {
            assert!((d / z - 1.0).abs() < 0.005, "{d} against {z}");
        }
        let unweighted = fit_affine_inverse(&values, &reference, None, 100).expect("fit");
        let d = affine_depth(&values[..1], &unweighted)[0];
        assert!(d / truth[0] > 1.04, "{d} against {}", truth[0]);
    }

    /// A network whose scale error differs across the image by more than the tolerance: the
    /// reference is the truth times 1.0 on 40 % of the pixels, 1.15 on 35 % and 1.3 on 25 %.
    /// Whichever patch the consensus settles on, the map comes out with the whole overlap's
    /// median scale (1.15), not the patch's.
    #[test]
    fn the_map_takes_the_median_scale_of_the_whole_overlap() {
        let n = 20_000;
        #[expect(clippy::cast_precision_loss)]
        let truth: Vec<f32> = (0..n)
            .map(|i| 1.0 + 3.0 * ((i * 7919) % n) as f32 / n as f32)
            .collect();
        let values: Vec<f32> = truth.iter().map(|z| 1.0 / z).collect();
        let factor = |i: usize| match i % 20 {
            0..=7 => 1.0,
            8..=14 => 1.15,
            _ => 1.3,
        };
        let reference: Vec<f32> = truth
            .iter()
            .enumerate()
            .map(|(i, z)| z * factor(i))
            .collect();
        let fit = fit_affine_inverse(&values, &reference, None, 1000).expect("fit");
        let depth = affine_depth(&values, &fit);
        let mut to_reference: Vec<f32> = depth.iter().zip(&reference).map(|(d, r)| d / r).collect();
        let mut to_truth: Vec<f32> = depth.iter().zip(&truth).map(|(d, z)| d / z).collect();
        assert!((median(&mut to_reference) - 1.0).abs() < 0.01);
        assert!((median(&mut to_truth) - 1.15).abs() < 0.03);
    }

    /// A reference without overlap, or values that fall with inverse depth, give no fit; a
    /// value whose map is not a positive depth gives none.
    #[test]
    fn no_fit_without_agreement_and_no_depth_where_the_map_is_negative() {
        assert!(fit_affine_inverse(&[1.0, 2.0, 3.0], &[0.0, 0.0, 0.0], None, 2).is_none());
        let values: Vec<f32> = (1..100).map(|i| i as f32).collect();
        // Depth equal to the values: inverse depth falls as the values rise.
        let falling = values.clone();
        assert!(fit_affine_inverse(&values, &falling, None, 10).is_none());
        let fit = AffineFit {
            scale: 1.0,
            shift: -2.0,
            inliers: 0,
        };
        assert_eq!(
            affine_depth(&[4.0, 1.0, f32::NAN], &fit),
            vec![0.5, 0.0, 0.0]
        );
    }

    #[test]
    fn the_median_fit_puts_the_median_value_at_the_median_depth() {
        let fit = median_depth_fit(&[0.5, 2.0, 1.0, 0.0], 2.0).expect("fit");
        assert_eq!(affine_depth(&[1.0], &fit), vec![2.0]);
        assert!(median_depth_fit(&[0.0], 2.0).is_none());
    }
}

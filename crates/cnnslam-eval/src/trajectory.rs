//! Absolute trajectory error and relative pose error of an estimated trajectory against ground
//! truth, both lists of `(timestamp, world_from_camera)`.

use cnnslam_core::{associate, associate_nearest, Pose};
use nalgebra::{Translation3, Vector3};
use serde::Serialize;

use crate::align::{umeyama, Alignment, Sim3};
use crate::error::EvalError;
use crate::stats::Stats;

/// How estimated and ground-truth poses are paired by timestamp.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Association {
    /// The TUM benchmark rule: greedy one-to-one by smallest |Δt| < max_dt.
    Tum,
    /// evo's rule: each pose of the sparser trajectory takes the nearest of the other
    /// (|Δt| ≤ max_dt), not necessarily one-to-one.
    Evo,
}

/// Settings of the ATE.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AteOptions {
    pub alignment: Alignment,
    pub association: Association,
    /// Largest |Δt| for a pose pair (TUM: 0.02 s; evo's default: 0.01 s).
    pub max_dt: f64,
    /// Seconds added to the estimate's stamps before matching.
    pub offset: f64,
}

impl Default for AteOptions {
    fn default() -> Self {
        Self {
            alignment: Alignment::Se3,
            association: Association::Tum,
            max_dt: 0.02,
            offset: 0.0,
        }
    }
}

/// The ATE and everything needed to report and plot it.
#[derive(Clone, Debug)]
pub struct AteResult {
    pub alignment: Alignment,
    /// The transform applied to the estimate (scale 1 unless Sim(3)).
    pub transform: Sim3,
    /// Translation error statistics, metres.
    pub stats: Stats,
    /// Per matched pair, in ground-truth time order: ground-truth stamp, ground-truth position,
    /// aligned estimated position, error.
    pub stamps: Vec<f64>,
    pub gt_positions: Vec<Vector3<f64>>,
    pub est_positions: Vec<Vector3<f64>>,
    pub errors: Vec<f64>,
    /// Indices into the inputs of each matched pair.
    pub matches: Vec<(usize, usize)>,
}

/// Matches poses by timestamp (TUM or evo rule), then aligns and measures:
///
/// ```text
/// e_i = ‖ p_gt,i − (s R p_est,i + t) ‖,   ATE = sqrt(mean e_i²)
/// ```
///
/// with `(s, R, t)` from [`umeyama`] (s = 1 for SE(3), identity for `None`).
pub fn ate(
    gt: &[(f64, Pose)],
    est: &[(f64, Pose)],
    options: &AteOptions,
) -> Result<AteResult, EvalError> {
    let gt_stamps: Vec<f64> = gt.iter().map(|p| p.0).collect();
    let est_stamps: Vec<f64> = est.iter().map(|p| p.0).collect();
    let pairs = match options.association {
        Association::Tum => associate(&gt_stamps, &est_stamps, options.max_dt, options.offset),
        Association::Evo => {
            associate_nearest(&gt_stamps, &est_stamps, options.max_dt, options.offset)
        }
    };
    let mut matches: Vec<(usize, usize)> = pairs.into_iter().map(|m| (m.first, m.second)).collect();
    matches.sort_unstable();
    if matches.len() < 3 {
        return Err(EvalError::TooFewPairs {
            matched: matches.len(),
            needed: 3,
            max_dt: options.max_dt,
        });
    }
    let gt_positions: Vec<Vector3<f64>> = matches
        .iter()
        .map(|&(g, _)| gt[g].1.translation.vector)
        .collect();
    let raw: Vec<Vector3<f64>> = matches
        .iter()
        .map(|&(_, e)| est[e].1.translation.vector)
        .collect();
    let transform = match options.alignment {
        Alignment::None => Sim3::IDENTITY,
        Alignment::Se3 => umeyama(&raw, &gt_positions, false).ok_or(EvalError::Degenerate)?,
        Alignment::Sim3 => umeyama(&raw, &gt_positions, true).ok_or(EvalError::Degenerate)?,
    };
    let est_positions: Vec<Vector3<f64>> = raw.iter().map(|p| transform.apply(p)).collect();
    let errors: Vec<f64> = gt_positions
        .iter()
        .zip(&est_positions)
        .map(|(g, e)| (g - e).norm())
        .collect();
    let stats = Stats::of(&errors).ok_or(EvalError::TooFewPairs {
        matched: 0,
        needed: 3,
        max_dt: options.max_dt,
    })?;
    Ok(AteResult {
        alignment: options.alignment,
        transform,
        stats,
        stamps: matches.iter().map(|&(g, _)| gt[g].0).collect(),
        gt_positions,
        est_positions,
        errors,
        matches,
    })
}

/// The rotation part of the ATE, with the estimate's first matched pose put on the ground
/// truth's (evo's `evo_ape --pose_relation angle_deg --align_origin`), over the matched pairs of
/// an ATE:
///
/// ```text
/// A = Q_0 P_0⁻¹,   E_i = Q_i⁻¹ (A P_i),   e_i = angle(E_i)  (degrees)
/// ```
///
/// Position-based alignment is ill-conditioned when the camera centre barely moves (a camera
/// turning on the spot), so the rotation is scored from the start instead; it is also blind to
/// the map's scale. `None` when the ATE has no pairs (never, for one that [`ate`] made).
#[must_use]
pub fn rotation_ate(gt: &[(f64, Pose)], est: &[(f64, Pose)], ate: &AteResult) -> Option<Stats> {
    let &(g0, e0) = ate.matches.first()?;
    let align = gt[g0].1.rotation * est[e0].1.rotation.inverse();
    let errors: Vec<f64> = ate
        .matches
        .iter()
        .map(|&(g, e)| {
            (gt[g].1.rotation.inverse() * align * est[e].1.rotation)
                .angle()
                .to_degrees()
        })
        .collect();
    Stats::of(&errors)
}

/// The interval over which relative motion is compared.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum RpeDelta {
    /// Pairs this many seconds apart (the pose closest to `t_i + delta`, within half of it).
    Seconds(f64),
    /// Consecutive matched poses.
    Frame,
}

impl std::fmt::Display for RpeDelta {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Seconds(s) => write!(f, "{s} s"),
            Self::Frame => write!(f, "1 frame"),
        }
    }
}

/// Relative pose error over one interval.
#[derive(Clone, Debug, Serialize)]
pub struct RpeResult {
    pub delta: RpeDelta,
    /// Translational error statistics, metres.
    pub translation: Stats,
    /// Rotational error statistics, degrees.
    pub rotation_deg: Stats,
}

/// Relative pose error (TUM `evaluate_rpe.py`, Sturm et al. 2012, eq. 1) over the matched pairs
/// of an ATE, with the estimate's translations scaled by the ATE's scale:
///
/// ```text
/// E_i = (Q_i⁻¹ Q_j)⁻¹ (P_i⁻¹ P_j)     for pairs i < j, Δt apart
/// ```
///
/// reporting ‖trans(E_i)‖ and the rotation angle of E_i.
pub fn rpe(
    gt: &[(f64, Pose)],
    est: &[(f64, Pose)],
    ate: &AteResult,
    delta: RpeDelta,
) -> Result<RpeResult, EvalError> {
    let scale = ate.transform.scale;
    let scaled =
        |p: &Pose| Pose::from_parts(Translation3::from(p.translation.vector * scale), p.rotation);
    let pairs: Vec<(f64, Pose, Pose)> = ate
        .matches
        .iter()
        .map(|&(g, e)| (gt[g].0, gt[g].1, scaled(&est[e].1)))
        .collect();
    let (mut trans, mut rot) = (Vec::new(), Vec::new());
    for i in 0..pairs.len() {
        let j = match delta {
            RpeDelta::Frame => i + 1,
            RpeDelta::Seconds(d) => {
                let target = pairs[i].0 + d;
                let k = pairs.partition_point(|p| p.0 < target);
                let best = [k.saturating_sub(1), k]
                    .into_iter()
                    .filter(|&k| k < pairs.len())
                    .min_by(|&a, &b| {
                        (pairs[a].0 - target)
                            .abs()
                            .total_cmp(&(pairs[b].0 - target).abs())
                    });
                match best {
                    Some(k) if k > i && (pairs[k].0 - target).abs() <= 0.5 * d => k,
                    _ => continue,
                }
            }
        };
        if j >= pairs.len() {
            continue;
        }
        let gt_rel = pairs[i].1.inverse() * pairs[j].1;
        let est_rel = pairs[i].2.inverse() * pairs[j].2;
        let error = gt_rel.inverse() * est_rel;
        trans.push(error.translation.vector.norm());
        rot.push(error.rotation.angle().to_degrees());
    }
    match (Stats::of(&trans), Stats::of(&rot)) {
        (Some(translation), Some(rotation_deg)) => Ok(RpeResult {
            delta,
            translation,
            rotation_deg,
        }),
        _ => Err(EvalError::NoRpePairs(delta.to_string())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    /// A wavy 20 s path at 100 Hz, camera-to-world.
    fn ground_truth() -> Vec<(f64, Pose)> {
        (0..2000)
            .map(|i| {
                let t = f64::from(i) * 0.01;
                let p = Translation3::new(t.sin(), (0.5 * t).cos() * 2.0, 0.1 * t);
                (
                    1000.0 + t,
                    Pose::from_parts(
                        p,
                        UnitQuaternion::from_euler_angles(0.2 * t.sin(), 0.1 * t, 0.3),
                    ),
                )
            })
            .collect()
    }

    /// The same motion at 30 Hz, seen from another world frame with another scale.
    fn estimate(gt: &[(f64, Pose)], scale: f64, every: usize) -> Vec<(f64, Pose)> {
        let world = Pose::from_parts(
            Translation3::new(3.0, -1.0, 0.5),
            UnitQuaternion::from_euler_angles(0.4, -0.2, 1.3),
        );
        gt.iter()
            .step_by(every)
            .map(|(t, p)| {
                let q = world * p;
                (
                    *t,
                    Pose::from_parts(Translation3::from(q.translation.vector * scale), q.rotation),
                )
            })
            .collect()
    }

    #[test]
    fn exact_recovery_under_se3_and_sim3() {
        let gt = ground_truth();
        let est = estimate(&gt, 1.0, 3);
        let r = ate(&gt, &est, &AteOptions::default()).expect("ate");
        assert!(r.stats.rmse < 1e-9 && r.stats.count == est.len());
        let est = estimate(&gt, 0.25, 3);
        let se3 = ate(&gt, &est, &AteOptions::default()).expect("ate");
        assert!(se3.stats.rmse > 0.1, "a wrong scale must show under SE(3)");
        let sim3 = ate(
            &gt,
            &est,
            &AteOptions {
                alignment: Alignment::Sim3,
                ..AteOptions::default()
            },
        )
        .expect("ate");
        assert!(sim3.stats.rmse < 1e-9 && (sim3.transform.scale - 4.0).abs() < 1e-9);
        let none = ate(
            &gt,
            &estimate(&gt, 1.0, 3),
            &AteOptions {
                alignment: Alignment::None,
                ..AteOptions::default()
            },
        )
        .expect("ate");
        assert!(
            none.stats.rmse > 1.0,
            "without alignment the world frames differ"
        );
        let rel = rpe(&gt, &est, &sim3, RpeDelta::Seconds(1.0)).expect("rpe");
        assert!(rel.translation.rmse < 1e-9 && rel.rotation_deg.rmse < 1e-6);
        let rot = rotation_ate(&gt, &est, &sim3).expect("rotation");
        assert!(rot.rmse < 1e-6 && rot.count == est.len());
    }

    /// A rotation error that starts at frame 100 and stays: seen from the first pose on, with
    /// the angle in degrees; a constant world rotation of the estimate alone is no error.
    #[test]
    fn rotation_error_from_the_origin() {
        let gt = ground_truth();
        let mut est = estimate(&gt, 1.0, 3);
        let tilt = UnitQuaternion::from_euler_angles(0.0, 0.0, 2.0f64.to_radians());
        for (_, p) in est.iter_mut().skip(100) {
            p.rotation *= tilt;
        }
        let r = ate(&gt, &est, &AteOptions::default()).expect("ate");
        let rot = rotation_ate(&gt, &est, &r).expect("rotation");
        assert!((rot.max - 2.0).abs() < 1e-6 && rot.min < 1e-6, "{rot:?}");
        #[expect(clippy::cast_precision_loss)]
        let share = (est.len() - 100) as f64 / est.len() as f64;
        assert!((rot.rmse - 2.0 * share.sqrt()).abs() < 1e-6, "{rot:?}");
    }

    #[test]
    fn noise_time_offsets_and_missing_poses() {
        let gt = ground_truth();
        // Shift the estimate's clock by 0.3 s, drop a block of poses, add ±2 mm noise on x.
        let mut est: Vec<(f64, Pose)> = estimate(&gt, 1.0, 3)
            .into_iter()
            .enumerate()
            .filter(|(i, _)| !(100..200).contains(i))
            .map(|(i, (t, p))| {
                let n = if i % 2 == 0 { 0.002 } else { -0.002 };
                (
                    t - 0.3,
                    Pose::from_parts(
                        Translation3::from(p.translation.vector + Vector3::new(n, 0.0, 0.0)),
                        p.rotation,
                    ),
                )
            })
            .collect();
        let missing = ate(&gt, &est, &AteOptions::default());
        // Without the offset, each estimate matches the wrong ground-truth pose: large error.
        assert!(missing.expect("ate").stats.rmse > 0.05);
        let r = ate(
            &gt,
            &est,
            &AteOptions {
                offset: 0.3,
                ..AteOptions::default()
            },
        )
        .expect("ate");
        assert_eq!(r.stats.count, est.len());
        assert!((r.stats.rmse - 0.002).abs() < 3e-4, "{}", r.stats.rmse);
        let per_frame = rpe(&gt, &est, &r, RpeDelta::Frame).expect("rpe");
        assert!(per_frame.translation.rmse < 0.006);
        est.truncate(2);
        let options = AteOptions {
            offset: 0.3,
            ..AteOptions::default()
        };
        assert_eq!(
            ate(&gt, &est, &options).err(),
            Some(EvalError::TooFewPairs {
                matched: 2,
                needed: 3,
                max_dt: 0.02
            })
        );
    }
}

//! Gauss-Newton / Levenberg-Marquardt photometric alignment on SE(3), coarse to fine.

use cnnslam_core::{se3, Pose};
use nalgebra::{Matrix2, Matrix3, Matrix6, Vector3, Vector6};

use crate::config::TrackerConfig;
use crate::linearise::{linearise, Linearisation, Mat8, Vec8};
use crate::plane::Plane;
use crate::pyramid::Pyramid;
use crate::reference::KeyframeReference;

/// An affine brightness change between keyframe and frame: `I_frame ≈ a · I_keyframe + b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Brightness {
    pub a: f32,
    pub b: f32,
}

impl Default for Brightness {
    fn default() -> Self {
        Self { a: 1.0, b: 0.0 }
    }
}

impl Brightness {
    /// The frame's intensities brought back to the keyframe's exposure, `(I_frame − b) / a`:
    /// what stereo compares with the keyframe, so that the frames of an exposure change
    /// match as those around it do (DSO compares its points across the same affine change).
    /// `None` when there is no change to undo.
    #[must_use]
    pub fn undone(&self, frame: &Plane) -> Option<Plane> {
        if *self == Self::default() || self.a.is_nan() || self.a <= 0.0 {
            return None;
        }
        let mut out = frame.clone();
        for v in &mut out.data {
            *v = (*v - self.b) / self.a;
        }
        Some(out)
    }
}

/// The outcome of tracking one frame.
#[derive(Clone, Debug)]
pub struct TrackResult {
    /// `frame_from_keyframe`.
    pub pose: Pose,
    pub brightness: Brightness,
    /// Good / (good + bad) residuals at the finest level: the share that are not gross errors
    /// (LSD-SLAM's tracking quality).
    pub good_ratio: f64,
    /// Good residuals at the finest level, as a share of that level's pixels.
    pub good_share: f64,
    /// The share of residuals at the finest level inside the Huber threshold: how closely the
    /// frame matches, where `good_ratio` says whether it matches at all.
    pub inlier_ratio: f64,
    /// Normalised cross-correlation of keyframe and frame intensities at the finest level's
    /// points: high for the right pose whatever the blur or exposure, low for an unrelated
    /// view.
    pub correlation: f64,
    /// The frame's mean intensity over the keyframe's at the finest level's points in view,
    /// whatever the brightness model: an exposure change seen without estimating one.
    pub intensity_ratio: f64,
    /// Mean weighted squared residual at the finest level.
    pub error: f64,
    /// Share of the keyframe's finest-level points that land inside the frame (the "usage" of
    /// LSD-SLAM's keyframe criterion).
    pub usage: f64,
    /// Iterations summed over levels.
    pub iterations: usize,
    /// Evaluations of the residuals (one per level, one per trial step, accepted or not), and
    /// how many of them were at the finest level: the tracker's cost.
    pub evaluations: usize,
    pub finest_evaluations: usize,
    /// The information (inverse covariance) of `pose` in its tangent space, `pose ← exp(δ) ·
    /// pose`: the finest level's Gauss-Newton Hessian of the weighted residuals, the brightness
    /// parameters eliminated when they are estimated ([`pose_information`]). Pose-graph edges
    /// are weighted with it.
    pub information: Matrix6<f64>,
    /// Whether the result passed the quality checks ([`TrackerConfig::min_good_share`],
    /// [`TrackerConfig::min_good_ratio`], [`TrackerConfig::min_correlation`]).
    pub ok: bool,
}

/// Solves `(H + λ diag H) δ = −g`; the brightness rows are pinned when it is not estimated.
fn solve(lin: &Linearisation, lambda: f64, free: usize) -> Option<Vec8> {
    let mut h = lin.hessian;
    let mut g = lin.gradient;
    for i in 0..8 {
        h[(i, i)] *= 1.0 + lambda;
    }
    let h = pinned(h, free);
    for v in g.iter_mut().skip(6 + free) {
        *v = 0.0;
    }
    h.cholesky().map(|c| -c.solve(&g))
}

/// `h` with the brightness parameters after the first `free` pinned: their rows and columns
/// zero but for a unit diagonal, so that they neither move nor tie to the others.
fn pinned(mut h: Mat8, free: usize) -> Mat8 {
    for i in 6 + free..8 {
        for j in 0..8 {
            h[(i, j)] = 0.0;
            h[(j, i)] = 0.0;
        }
        h[(i, i)] = 1.0;
    }
    h
}

/// How many brightness parameters an alignment estimates: none, the gain `a`, or the gain and
/// the offset `b` (they come in that order after the pose's six).
fn free_brightness(config: &TrackerConfig) -> usize {
    match (config.affine_brightness, config.brightness_offset) {
        (false, _) => 0,
        (true, false) => 1,
        (true, true) => 2,
    }
}

/// The pose block of the information of an alignment whose Hessian over pose and brightness
/// is `h`, `free` brightness parameters estimated ([`free_brightness`]): the Schur complement
///
/// ```text
/// Λ = H_pp − H_pb H_bb⁻¹ H_bp
/// ```
///
/// (the pose's information once the estimated brightness is free to absorb what it can),
/// over `h` with the parameters not estimated pinned, which adds nothing for them: without
/// brightness it is the pose block `H_pp`.
#[must_use]
fn pose_information(h: &Mat8, free: usize) -> Matrix6<f64> {
    let h = pinned(*h, free);
    let pp: Matrix6<f64> = h.fixed_view::<6, 6>(0, 0).into_owned();
    let pb = h.fixed_view::<6, 2>(0, 6).into_owned();
    let bb: Matrix2<f64> = h.fixed_view::<2, 2>(6, 6).into_owned();
    match bb.try_inverse() {
        Some(inv) => pp - pb * inv * pb.transpose(),
        None => pp,
    }
}

/// The offset's prior weight as a share of the gain's: a gain step of 0.01 changes a
/// mid-grey intensity (~100) by one level, as an offset step of 1 does.
const OFFSET_PRIOR_SHARE: f64 = 1e-4;

/// `lin` with a prior that holds the brightness change near `start` (DSO estimates its affine
/// brightness against a prior too): over the `n` residuals in view, with
/// `λ_a = config.brightness_prior`, `λ_b = λ_a · 10⁻⁴`,
///
/// ```text
/// E += λ_a (a − a₀)² + λ_b (b − b₀)²        (the mean error)
/// H_aa += n λ_a,  g_a += n λ_a (a − a₀),  H_bb += n λ_b,  g_b += n λ_b (b − b₀)
/// ```
///
/// Unchanged without affine brightness or with a zero weight.
fn brightness_prior(
    mut lin: Linearisation,
    brightness: Brightness,
    start: Brightness,
    config: &TrackerConfig,
) -> Linearisation {
    let lambda_a = config.brightness_prior;
    if !config.affine_brightness || lambda_a <= 0.0 {
        return lin;
    }
    let lambda_b = lambda_a * OFFSET_PRIOR_SHARE;
    #[expect(clippy::cast_precision_loss)]
    let n = lin.inside as f64;
    let da = f64::from(brightness.a - start.a);
    let db = f64::from(brightness.b - start.b);
    lin.hessian[(6, 6)] += n * lambda_a;
    lin.hessian[(7, 7)] += n * lambda_b;
    lin.gradient[6] += n * lambda_a * da;
    lin.gradient[7] += n * lambda_b * db;
    lin.error += lambda_a * da * da + lambda_b * db * db;
    lin
}

/// The camera's centre in its keyframe's coordinates, `c = −Rᵀ t` of `pose`
/// (`frame_from_keyframe`): where the frame was taken, whichever way it looks.
fn camera_centre(pose: &Pose) -> Vector3<f64> {
    -(pose.rotation.inverse() * pose.translation.vector)
}

/// `lin` with a prior that holds the camera's centre `c` ([`camera_centre`]) near that of
/// `predicted` (the motion model's prediction), over the `n` residuals in view,
/// `λ = config.motion_prior`:
///
/// ```text
/// E += λ |c − c₀|²,   J = ∂c/∂ξ = [−Rᵀ | 0]   (pose ← exp(ξ) · pose, ξ = [ρ; ω])
/// H_ρρ += n λ I,   g_ρ += −n λ R (c − c₀)
/// ```
///
/// On the centre and not on `t`, which turns with the rotation (`t = −R c`): a prior on `t`
/// also held the rotation to the prediction once the camera was far from its keyframe.
/// Unchanged with a zero weight or without a prediction.
fn motion_prior(
    mut lin: Linearisation,
    pose: &Pose,
    predicted: Option<&Pose>,
    config: &TrackerConfig,
) -> Linearisation {
    let lambda = config.motion_prior;
    let Some(predicted) = predicted.filter(|_| lambda > 0.0) else {
        return lin;
    };
    #[expect(clippy::cast_precision_loss)]
    let n = lin.inside as f64;
    let d = camera_centre(pose) - camera_centre(predicted);
    let mut translation_hessian = lin.hessian.fixed_view_mut::<3, 3>(0, 0);
    translation_hessian += Matrix3::<f64>::identity() * (n * lambda);
    let mut translation_gradient = lin.gradient.fixed_rows_mut::<3>(0);
    translation_gradient -= (pose.rotation * d) * (n * lambda);
    lin.error += lambda * d.norm_squared();
    lin
}

fn apply(step: &Vec8, pose: &Pose, brightness: Brightness) -> (Pose, Brightness) {
    let xi = Vector6::new(step[0], step[1], step[2], step[3], step[4], step[5]);
    #[expect(clippy::cast_possible_truncation)]
    let b = Brightness {
        a: brightness.a + step[6] as f32,
        b: brightness.b + step[7] as f32,
    };
    (se3::renormalized(se3::exp(&xi) * pose), b)
}

/// One level's alignment: the estimate it ended at, its linearisation there, and its cost.
struct LevelAlignment {
    pose: Pose,
    brightness: Brightness,
    lin: Linearisation,
    iterations: usize,
    evaluations: usize,
}

/// Levenberg–Marquardt at one pyramid level from `pose`, with LSD-SLAM's damping schedule: λ
/// starts at 0; after a success λ → 0 if ≤ 0.2, else λ/2; after the k-th failed try of an
/// iteration λ → `lambda_initial` if 0, else λ·2^k. It ends when the error ratio exceeds
/// `convergence_ratio`, the step is below `convergence_step`, or `max_iterations` run out.
fn align_level(
    reference: &KeyframeReference,
    frame: &Pyramid,
    level_index: usize,
    start: (Pose, Brightness),
    prior: Option<&Pose>,
    max_iterations: usize,
    config: &TrackerConfig,
) -> LevelAlignment {
    let level = &frame.levels[level_index];
    let points = &reference.chunks[level_index];
    let (mut pose, mut brightness) = start;
    let shutter = frame.shutter.as_ref();
    let evaluate = |pose: &Pose, b: Brightness| {
        let lin = linearise(points, level, pose, (b, shutter), config);
        let lin = brightness_prior(lin, b, start.1, config);
        motion_prior(lin, pose, prior, config)
    };
    let mut lin = evaluate(&pose, brightness);
    let (mut evaluations, mut iterations) = (1, 0);
    let mut lambda = 0.0;
    for _ in 0..max_iterations {
        iterations += 1;
        let mut tries = 0;
        let converged = loop {
            let Some(step) = solve(&lin, lambda, free_brightness(config)) else {
                break true;
            };
            let (new_pose, new_brightness) = apply(&step, &pose, brightness);
            let new_lin = evaluate(&new_pose, new_brightness);
            evaluations += 1;
            if new_lin.error < lin.error {
                let converged = new_lin.error / lin.error > config.convergence_ratio;
                (pose, brightness, lin) = (new_pose, new_brightness, new_lin);
                lambda = if lambda <= 0.2 { 0.0 } else { lambda * 0.5 };
                break converged;
            }
            if step.norm_squared() < config.convergence_step {
                break true;
            }
            // LSD-SLAM's schedule: λ·2^k at the k-th retry of one iteration, so that a
            // step near the optimum that keeps failing ends in a few tries, not dozens.
            tries += 1;
            lambda = if lambda == 0.0 {
                config.lambda_initial
            } else {
                lambda * f64::from(1u32 << tries.min(20))
            };
        };
        if converged {
            break;
        }
    }
    LevelAlignment {
        pose,
        brightness,
        lin,
        iterations,
        evaluations,
    }
}

/// The finest and coarsest levels tracked for this frame and keyframe.
fn tracked_levels(
    reference: &KeyframeReference,
    frame: &Pyramid,
    config: &TrackerConfig,
) -> (usize, usize) {
    let usable = frame.levels.len().min(reference.levels.len());
    let widths: Vec<usize> = frame.levels[..usable]
        .iter()
        .map(|l| l.image.width)
        .collect();
    config.tracked_levels(&widths)
}

/// Tracks `frame` against `reference` starting from `initial` (`frame_from_keyframe`, e.g.
/// a constant-velocity guess), coarse to fine ([`align_level`] at each level), without a
/// motion prior ([`track_near`]).
#[must_use]
pub fn track(
    reference: &KeyframeReference,
    frame: &Pyramid,
    initial: &Pose,
    initial_brightness: Brightness,
    config: &TrackerConfig,
) -> TrackResult {
    track_near(reference, frame, initial, initial_brightness, None, config)
}

/// [`track`] with `config.motion_prior` holding the camera's centre near that of `predicted`
/// (`frame_from_keyframe`, the motion model's prediction; [`motion_prior`]) where one is
/// given: a frame tracked on from the last, not a keyframe pair or a lost camera, where
/// nothing predicts the pose.
#[must_use]
pub fn track_near(
    reference: &KeyframeReference,
    frame: &Pyramid,
    initial: &Pose,
    initial_brightness: Brightness,
    predicted: Option<&Pose>,
    config: &TrackerConfig,
) -> TrackResult {
    let (finest, coarsest) = tracked_levels(reference, frame, config);
    let mut estimate = (*initial, initial_brightness);
    let (mut iterations, mut evaluations, mut finest_evaluations) = (0, 0, 0);
    let mut last = None;
    for level_index in (finest..=coarsest).rev() {
        let max_iterations = config.iterations_at(level_index, finest);
        let aligned = align_level(
            reference,
            frame,
            level_index,
            estimate,
            predicted,
            max_iterations,
            config,
        );
        iterations += aligned.iterations;
        evaluations += aligned.evaluations;
        if level_index == finest {
            finest_evaluations = aligned.evaluations;
        }
        estimate = (aligned.pose, aligned.brightness);
        last = Some((aligned.lin, level_index));
    }
    let (pose, brightness) = estimate;
    let information = last.as_ref().map_or_else(Matrix6::zeros, |(l, _)| {
        pose_information(&l.hessian, free_brightness(config))
    });
    let intensity_ratio = last.as_ref().map_or(1.0, |(l, _)| l.intensity_ratio);
    let (good, bad, inliers, error, pixels, inside, points, correlation) =
        last.map_or((0, 0, 0, f64::INFINITY, 1, 0, 1, 0.0), |(l, i)| {
            let level = &frame.levels[i].image;
            let points = reference.levels[i].len().max(1);
            (
                l.good,
                l.bad,
                l.inliers,
                l.error,
                level.width * level.height,
                l.inside,
                points,
                l.correlation,
            )
        });
    #[expect(clippy::cast_precision_loss)]
    let share_of_inside = |n: usize| {
        if inside > 0 {
            n as f64 / inside as f64
        } else {
            0.0
        }
    };
    debug_assert_eq!(good + bad, inside);
    let good_ratio = share_of_inside(good);
    let inlier_ratio = share_of_inside(inliers);
    #[expect(clippy::cast_precision_loss)]
    let good_share = good as f64 / pixels as f64;
    #[expect(clippy::cast_precision_loss)]
    let usage = inside as f64 / points as f64;
    TrackResult {
        pose,
        brightness,
        good_ratio,
        good_share,
        inlier_ratio,
        correlation,
        intensity_ratio,
        error,
        usage,
        iterations,
        evaluations,
        finest_evaluations,
        information,
        ok: good_share > config.min_good_share
            && good_ratio > config.min_good_ratio
            && correlation > config.min_correlation
            && error.is_finite(),
    }
}

/// A start is ranked only if at least this share of the most points any start keeps in view
/// stay in view at its coarse-level optimum: a lower mean error with half the keyframe out of
/// sight is not a better fit.
const MIN_RELATIVE_INSIDE: f64 = 0.7;

/// Tracks from the best of several starting guesses (DSO's recovery after a failed frame):
/// each start is aligned at the coarsest level only, the one that ends there with the lowest
/// mean error (among those that keep most points in view) is tracked coarse to fine from where
/// it ended. Earlier starts win ties, so list the likelier first. `None` without starts.
/// `predicted`: as for [`track_near`], one prediction for every start.
///
/// (Tracking the best three to the finest level and taking the lowest error there instead
/// was measured and not kept: the fr1/rpy clip from five start frames 6.1° rotation ATE
/// against 5.3°, docs/real-data.md.)
#[must_use]
pub fn track_from_starts(
    reference: &KeyframeReference,
    frame: &Pyramid,
    starts: &[Pose],
    brightness: Brightness,
    predicted: Option<&Pose>,
    config: &TrackerConfig,
) -> Option<TrackResult> {
    let (finest, coarsest) = tracked_levels(reference, frame, config);
    let max_iterations = config.iterations_at(coarsest, finest);
    let coarse: Vec<LevelAlignment> = starts
        .iter()
        .map(|start| {
            align_level(
                reference,
                frame,
                coarsest,
                (*start, brightness),
                predicted,
                max_iterations,
                config,
            )
        })
        .collect();
    let most_inside = coarse.iter().map(|a| a.lin.inside).max()?;
    #[expect(clippy::cast_precision_loss)]
    let best = coarse
        .iter()
        .filter(|a| a.lin.inside as f64 >= MIN_RELATIVE_INSIDE * most_inside as f64)
        .min_by(|a, b| a.lin.error.total_cmp(&b.lin.error))?;
    let mut result = track_near(
        reference,
        frame,
        &best.pose,
        best.brightness,
        predicted,
        config,
    );
    result.iterations += coarse.iter().map(|a| a.iterations).sum::<usize>();
    result.evaluations += coarse.iter().map(|a| a.evaluations).sum::<usize>();
    Some(result)
}

/// DSO's set of rotated starts: `start` turned by `angle` (radians) about each of the 26
/// directions `(±1 | 0, ±1 | 0, ±1 | 0) ≠ 0` (normalised), in the frame's camera coordinates,
/// for a camera whose rotation the motion model did not foresee.
#[must_use]
pub fn rotated_starts(start: &Pose, angle: f64) -> Vec<Pose> {
    let mut starts = Vec::with_capacity(26);
    for x in -1i8..=1 {
        for y in -1i8..=1 {
            for z in -1i8..=1 {
                if (x, y, z) == (0, 0, 0) {
                    continue;
                }
                let axis = nalgebra::Vector3::new(f64::from(x), f64::from(y), f64::from(z));
                let turn = nalgebra::UnitQuaternion::from_scaled_axis(axis.normalize() * angle);
                starts.push(Pose::from_parts(nalgebra::Translation3::identity(), turn) * start);
            }
        }
    }
    starts
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    /// A frame 1.25× as bright as the keyframe and 8 levels darker, `I_f = 1.25 I_k − 8`,
    /// brought back to the keyframe's exposure; no change gives nothing to undo.
    #[test]
    fn undone_brightness_restores_the_keyframe_exposure() {
        let keyframe = [0.0f32, 40.0, 100.0, 255.0];
        let change = Brightness { a: 1.25, b: -8.0 };
        let frame = Plane {
            width: 2,
            height: 2,
            data: keyframe.iter().map(|v| 1.25 * v - 8.0).collect(),
        };
        let undone = change.undone(&frame).expect("a change to undo");
        assert_eq!((undone.width, undone.height), (2, 2));
        for (u, k) in undone.data.iter().zip(keyframe) {
            assert!((u - k).abs() < 1e-4, "{u} against {k}");
        }
        assert!(Brightness::default().undone(&frame).is_none());
        assert!(Brightness { a: 0.0, b: 1.0 }.undone(&frame).is_none());
    }

    /// A linearisation of 1000 residuals in view with mean error 1 and Hessian `hessian`.
    fn linearisation(hessian: Mat8) -> Linearisation {
        Linearisation {
            hessian,
            gradient: Vec8::zeros(),
            error: 1.0,
            good: 1000,
            bad: 0,
            inliers: 1000,
            correlation: 1.0,
            intensity_ratio: 1.0,
            inside: 1000,
        }
    }

    /// The motion prior on a pose 9 cm from the prediction.
    #[test]
    fn the_motion_prior_pulls_the_camera_centre_back_to_the_prediction() {
        let lin = || linearisation(Mat8::identity() * 1e-6);
        let predicted = Pose::from_parts(
            Translation3::new(0.01, 0.0, -0.02),
            UnitQuaternion::from_euler_angles(0.02, -0.01, 0.03),
        );
        let now = Pose::from_parts(
            Translation3::new(0.09, -0.03, 0.02),
            UnitQuaternion::from_euler_angles(0.05, 0.02, -0.01),
        );
        let config = TrackerConfig {
            motion_prior: 100.0,
            ..TrackerConfig::default()
        };
        let held = motion_prior(lin(), &now, Some(&predicted), &config);
        let energy =
            |pose: &Pose| 100.0 * (camera_centre(pose) - camera_centre(&predicted)).norm_squared();
        assert!((held.error - (1.0 + energy(&now))).abs() < 1e-12);
        // The gradient (n/2 times that of the energy, as for the residuals' mean) checked by
        // central differences: nothing on the rotation, which leaves the centre where it is.
        let eps = 1e-6;
        for i in 0..6 {
            let mut xi = Vector6::zeros();
            xi[i] = eps;
            let up = energy(&(se3::exp(&xi) * now));
            let down = energy(&(se3::exp(&-xi) * now));
            let expected = 1000.0 * 0.5 * (up - down) / (2.0 * eps);
            assert!(
                (held.gradient[i] - expected).abs() < 1e-4 * expected.abs().max(1.0),
                "{i}: {} against {expected}",
                held.gradient[i]
            );
        }
        assert!(held.gradient.fixed_rows::<3>(3).norm() < 1e-12);
        // The step it alone takes brings the centre back to the prediction (9 cm off to
        // under 0.1 mm) and leaves the rotation as it was.
        let d = camera_centre(&now) - camera_centre(&predicted);
        let step = solve(&held, 0.0, 0).expect("positive definite");
        let (back, _) = apply(&step, &now, Brightness::default());
        let left = camera_centre(&back) - camera_centre(&predicted);
        assert!(left.norm() < 1e-3 * d.norm(), "{left:?}");
        assert!(back.rotation.angle_to(&now.rotation) < 1e-9);
        // Off without a weight or without a prediction.
        let off = TrackerConfig {
            motion_prior: 0.0,
            ..config.clone()
        };
        for (predicted, config) in [(Some(&predicted), &off), (None, &config)] {
            let same = motion_prior(lin(), &now, predicted, config);
            assert_eq!(same.hessian, lin().hessian);
            assert!((same.error - 1.0).abs() < 1e-12);
        }
    }

    /// The prior's terms, by hand: 1000 residuals, a gain 0.02 and an offset 3 levels from the
    /// start, `λ_a = 30`.
    #[test]
    fn the_brightness_prior_adds_its_terms() {
        // A pose block of its own, so that the system can be solved.
        let pose_block = Mat8::from_diagonal(&Vec8::from_column_slice(&[
            1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0,
        ]));
        let lin = || linearisation(pose_block);
        let start = Brightness { a: 1.0, b: 0.0 };
        let now = Brightness { a: 1.02, b: 3.0 };
        let config = TrackerConfig {
            affine_brightness: true,
            brightness_prior: 30.0,
            ..TrackerConfig::default()
        };
        let held = brightness_prior(lin(), now, start, &config);
        let da = f64::from(now.a - start.a);
        assert!((held.hessian[(6, 6)] - 30_000.0).abs() < 1e-9);
        assert!((held.hessian[(7, 7)] - 3.0).abs() < 1e-9);
        assert!((held.gradient[6] - 30_000.0 * da).abs() < 1e-6);
        assert!((held.gradient[7] - 9.0).abs() < 1e-9);
        assert!((held.error - (1.0 + 30.0 * da * da + 0.003 * 9.0)).abs() < 1e-9);
        // The step it alone would take goes back to the start.
        let step = solve(&held, 0.0, 2).expect("positive definite");
        assert!(step[6] < 0.0 && step[7] < 0.0);
        // Off without affine brightness or without a weight.
        for config in [
            TrackerConfig {
                affine_brightness: false,
                ..config.clone()
            },
            TrackerConfig {
                brightness_prior: 0.0,
                ..config.clone()
            },
        ] {
            let same = brightness_prior(lin(), now, start, &config);
            assert_eq!(same.hessian, pose_block);
            assert!((same.error - 1.0).abs() < 1e-12);
        }
    }

    /// A gain without an offset (`brightness_offset = false`): the step leaves the offset
    /// alone, and the pose's information is the Schur complement over the gain only, by hand.
    #[test]
    fn a_gain_alone_leaves_the_offset() {
        let mut hessian = Mat8::identity() * 4.0;
        // The gain correlates with the first pose parameter, the offset with the second.
        (hessian[(0, 6)], hessian[(6, 0)]) = (2.0, 2.0);
        (hessian[(1, 7)], hessian[(7, 1)]) = (1.0, 1.0);
        let lin = Linearisation {
            hessian,
            gradient: Vec8::from_element(1.0),
            error: 1.0,
            good: 10,
            bad: 0,
            inliers: 10,
            correlation: 1.0,
            intensity_ratio: 1.0,
            inside: 10,
        };
        let config = |offset| TrackerConfig {
            affine_brightness: true,
            brightness_offset: offset,
            ..TrackerConfig::default()
        };
        assert_eq!(free_brightness(&config(true)), 2);
        assert_eq!(free_brightness(&config(false)), 1);
        assert_eq!(free_brightness(&TrackerConfig::default()), 0);
        let gain_only = solve(&lin, 0.0, 1).expect("positive definite");
        assert!(gain_only[6] != 0.0);
        assert!(gain_only[7] == 0.0);
        assert!(solve(&lin, 0.0, 2).expect("positive definite")[7] != 0.0);
        // Λ_00 = 4 − 2·2/4 = 3 with the gain eliminated; the offset's tie to pose 1 stays out.
        let info = pose_information(&lin.hessian, 1);
        assert!((info[(0, 0)] - 3.0).abs() < 1e-12);
        assert!((info[(1, 1)] - 4.0).abs() < 1e-12);
        let both = pose_information(&lin.hessian, 2);
        assert!((both[(1, 1)] - 3.75).abs() < 1e-12);
    }
}

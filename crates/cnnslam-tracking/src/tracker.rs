//! Gauss-Newton / Levenberg-Marquardt photometric alignment on SE(3), coarse to fine.

use cnnslam_core::{se3, Pose};
use nalgebra::Vector6;

use crate::config::TrackerConfig;
use crate::linearise::{linearise, Linearisation, Vec8};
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

/// The outcome of tracking one frame.
#[derive(Clone, Debug)]
pub struct TrackResult {
    /// `frame_from_keyframe`.
    pub pose: Pose,
    pub brightness: Brightness,
    /// Good / (good + bad) residuals at the finest level.
    pub good_ratio: f64,
    /// Good residuals at the finest level, as a share of that level's pixels.
    pub good_share: f64,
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
    /// Whether the result passed the quality checks ([`TrackerConfig::min_good_share`],
    /// [`TrackerConfig::min_good_ratio`]).
    pub ok: bool,
}

/// Solves `(H + λ diag H) δ = −g`; the brightness rows are pinned when it is not estimated.
fn solve(lin: &Linearisation, lambda: f64, affine: bool) -> Option<Vec8> {
    let mut h = lin.hessian;
    let mut g = lin.gradient;
    for i in 0..8 {
        h[(i, i)] *= 1.0 + lambda;
    }
    if !affine {
        for i in 6..8 {
            for j in 0..8 {
                h[(i, j)] = 0.0;
                h[(j, i)] = 0.0;
            }
            h[(i, i)] = 1.0;
            g[i] = 0.0;
        }
    }
    h.cholesky().map(|c| -c.solve(&g))
}

fn apply(step: &Vec8, pose: &Pose, brightness: Brightness) -> (Pose, Brightness) {
    let xi = Vector6::new(step[0], step[1], step[2], step[3], step[4], step[5]);
    #[allow(clippy::cast_possible_truncation)]
    let b = Brightness {
        a: brightness.a + step[6] as f32,
        b: brightness.b + step[7] as f32,
    };
    (se3::renormalized(se3::exp(&xi) * pose), b)
}

/// Tracks `frame` against `reference` starting from `initial` (`frame_from_keyframe`, e.g.
/// a constant-velocity guess), coarse to fine, with LSD-SLAM's damping schedule: λ starts at 0;
/// after a success λ → 0 if ≤ 0.2, else λ/2; after the k-th failed try of an iteration
/// λ → `lambda_initial` if 0, else λ·2^k.
/// A level ends when the error ratio exceeds `convergence_ratio`, the step is below
/// `convergence_step`, or its iterations run out.
#[must_use]
pub fn track(
    reference: &KeyframeReference,
    frame: &Pyramid,
    initial: &Pose,
    initial_brightness: Brightness,
    config: &TrackerConfig,
) -> TrackResult {
    let mut pose = *initial;
    let mut brightness = initial_brightness;
    let (mut iterations, mut evaluations, mut finest_evaluations) = (0, 0, 0);
    let usable = frame.levels.len().min(reference.levels.len());
    let widths: Vec<usize> = frame.levels[..usable]
        .iter()
        .map(|l| l.image.width)
        .collect();
    let (finest, coarsest) = config.tracked_levels(&widths);
    let mut last = None;
    for level_index in (finest..=coarsest).rev() {
        let level = &frame.levels[level_index];
        let points = &reference.chunks[level_index];
        let mut lin = linearise(points, level, &pose, brightness, config);
        let mut evaluated = 1;
        let mut lambda = 0.0;
        for _ in 0..config.iterations_at(level_index, finest) {
            iterations += 1;
            let mut tries = 0;
            let converged = loop {
                let Some(step) = solve(&lin, lambda, config.affine_brightness) else {
                    break true;
                };
                let (new_pose, new_brightness) = apply(&step, &pose, brightness);
                let new_lin = linearise(points, level, &new_pose, new_brightness, config);
                evaluated += 1;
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
        evaluations += evaluated;
        if level_index == finest {
            finest_evaluations = evaluated;
        }
        last = Some((lin, level_index));
    }
    let (good, bad, error, pixels, inside, points) =
        last.map_or((0, 0, f64::INFINITY, 1, 0, 1), |(l, i)| {
            let level = &frame.levels[i].image;
            let points = reference.levels[i].len().max(1);
            (
                l.good,
                l.bad,
                l.error,
                level.width * level.height,
                l.inside,
                points,
            )
        });
    #[allow(clippy::cast_precision_loss)]
    let good_ratio = if good + bad > 0 {
        good as f64 / (good + bad) as f64
    } else {
        0.0
    };
    #[allow(clippy::cast_precision_loss)]
    let good_share = good as f64 / pixels as f64;
    #[allow(clippy::cast_precision_loss)]
    let usage = inside as f64 / points as f64;
    TrackResult {
        pose,
        brightness,
        good_ratio,
        good_share,
        error,
        usage,
        iterations,
        evaluations,
        finest_evaluations,
        ok: good_share > config.min_good_share
            && good_ratio > config.min_good_ratio
            && error.is_finite(),
    }
}

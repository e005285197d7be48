//! Gauss-Newton / Levenberg-Marquardt photometric alignment on SE(3), coarse to fine.

use cnnslam_core::{se3, Pose};
use nalgebra::{SMatrix, SVector, Vector6};

use crate::config::TrackerConfig;
use crate::pyramid::{Level, Pyramid};
use crate::reference::{KeyframeReference, ReferencePoint};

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
    /// Whether the result passed the quality checks ([`TrackerConfig::min_good_share`],
    /// [`TrackerConfig::min_good_ratio`]).
    pub ok: bool,
}

/// 6 pose + 2 brightness parameters.
type Vec8 = SVector<f64, 8>;
type Mat8 = SMatrix<f64, 8, 8>;

/// The linearised system at one estimate.
struct Linearisation {
    hessian: Mat8,
    gradient: Vec8,
    /// Mean of `w r²` over residuals inside the image.
    error: f64,
    good: usize,
    bad: usize,
    /// Points that projected inside the image.
    inside: usize,
}

/// The Huber weight of a residual `r` of variance `σ²` (ALGORITHM.md §2): 1 when
/// `|r/σ| < k`, `k / |r/σ|` outside; written with squares so that inliers need no square root.
#[inline]
fn huber_weight(residual: f32, sigma2: f32, k: f32) -> f32 {
    let normalised2 = residual * residual / sigma2;
    if normalised2 < k * k {
        1.0
    } else {
        k / normalised2.sqrt()
    }
}

/// Residuals, weights and normal equations of one level at `pose`, `brightness` (eq. of
/// ALGORITHM.md §2):
///
/// ```text
/// X' = T X,  p' = π(K X'),  r = I_t(p') − (a I_k(p) + b)
/// σ² = 2 σ_I² + (∂r/∂ρ)² V_ρ,   w = huber(r / σ) / σ²
/// J  = ∇I_t(p') · ∂π/∂X' · [I | −[X']×]  (left perturbation T ← exp(ξ) T),  ∂r/∂a = −I_k,  ∂r/∂b = −1
/// ```
fn linearise(
    points: &[ReferencePoint],
    level: &Level,
    pose: &Pose,
    brightness: Brightness,
    config: &TrackerConfig,
) -> Linearisation {
    let k = &level.intrinsics;
    #[allow(clippy::cast_possible_truncation)]
    let (fx, fy, cx, cy) = (k.fx as f32, k.fy as f32, k.cx as f32, k.cy as f32);
    let r = pose.rotation.to_rotation_matrix().into_inner().map(|v| {
        #[allow(clippy::cast_possible_truncation)]
        let v = v as f32;
        v
    });
    #[allow(clippy::cast_possible_truncation)]
    let t = pose.translation.vector.map(|v| v as f32);
    #[allow(clippy::cast_precision_loss)]
    let (max_x, max_y) = (
        (level.image.width - 2) as f32,
        (level.image.height - 2) as f32,
    );
    let two_sigma_i2 = 2.0 * config.photometric_variance;
    // Sums are kept in f32 over blocks of points (fast, vectorisable) and flushed into f64 (so
    // that tens of thousands of terms do not lose precision).
    let n = if config.affine_brightness { 8 } else { 6 };
    let mut h = [[0.0f64; 8]; 8];
    let mut g = [0.0f64; 8];
    let mut hb = [[0.0f32; 8]; 8];
    let mut gb = [0.0f32; 8];
    let mut in_block = 0usize;
    let (mut error, mut count, mut good, mut bad) = (0.0f64, 0usize, 0usize, 0usize);
    for p in points {
        let [px, py, pz] = p.point;
        let x = r[(0, 0)] * px + r[(0, 1)] * py + r[(0, 2)] * pz + t.x;
        let y = r[(1, 0)] * px + r[(1, 1)] * py + r[(1, 2)] * pz + t.y;
        let z = r[(2, 0)] * px + r[(2, 1)] * py + r[(2, 2)] * pz + t.z;
        if z <= 1e-4 {
            continue;
        }
        let z_inv = 1.0 / z;
        let u = fx * x * z_inv + cx;
        let v = fy * y * z_inv + cy;
        if !(u >= 1.0 && v >= 1.0 && u < max_x && v < max_y) {
            continue;
        }
        let [intensity, gx, gy] = level.sample(u, v);
        let (gx, gy) = (gx * fx, gy * fy);
        let residual = intensity - (brightness.a * p.intensity + brightness.b);
        // ∂X'/∂ρ = −(X' − t) / ρ = −(X' − t) · z_keyframe; ∂r/∂ρ through the projection.
        let (dx, dy, dz) = (-(x - t.x) * pz, -(y - t.y) * pz, -(z - t.z) * pz);
        let dr_drho = gx * z_inv * (dx - x * z_inv * dz) + gy * z_inv * (dy - y * z_inv * dz);
        let sigma2 = two_sigma_i2 + dr_drho * dr_drho * p.inverse_depth_variance;
        let hw = huber_weight(residual, sigma2, config.huber_threshold);
        let w = hw / sigma2;
        count += 1;
        error += f64::from(w * residual * residual);
        if hw >= 1.0 {
            good += 1;
        } else {
            bad += 1;
        }
        let (xz, yz) = (x * z_inv, y * z_inv);
        let j = [
            gx * z_inv,
            gy * z_inv,
            -(gx * xz + gy * yz) * z_inv,
            -gx * xz * yz - gy * (1.0 + yz * yz),
            gx * (1.0 + xz * xz) + gy * xz * yz,
            -gx * yz + gy * xz,
            -p.intensity,
            -1.0,
        ];
        for a in 0..n {
            let wa = w * j[a];
            gb[a] += wa * residual;
            for b in a..n {
                hb[a][b] += wa * j[b];
            }
        }
        in_block += 1;
        if in_block == 256 {
            flush(&mut h, &mut g, &mut hb, &mut gb);
            in_block = 0;
        }
    }
    flush(&mut h, &mut g, &mut hb, &mut gb);
    let mut hessian = Mat8::zeros();
    for a in 0..8 {
        for b in a..8 {
            hessian[(a, b)] = h[a][b];
            hessian[(b, a)] = h[a][b];
        }
    }
    #[allow(clippy::cast_precision_loss)]
    let mean = if count > 0 {
        error / count as f64
    } else {
        f64::INFINITY
    };
    Linearisation {
        hessian,
        gradient: Vec8::from_column_slice(&g),
        error: mean,
        good,
        bad,
        inside: count,
    }
}

/// Adds the f32 block sums into the f64 totals and clears them.
fn flush(h: &mut [[f64; 8]; 8], g: &mut [f64; 8], hb: &mut [[f32; 8]; 8], gb: &mut [f32; 8]) {
    for a in 0..8 {
        g[a] += f64::from(gb[a]);
        gb[a] = 0.0;
        for b in a..8 {
            h[a][b] += f64::from(hb[a][b]);
            hb[a][b] = 0.0;
        }
    }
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
/// after a success λ → 0 if ≤ 0.2, else λ/2; after a failure λ → `lambda_initial` if 0, else 2λ.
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
    let mut iterations = 0;
    let usable = frame.levels.len().min(reference.levels.len());
    let widths: Vec<usize> = frame.levels[..usable]
        .iter()
        .map(|l| l.image.width)
        .collect();
    let (finest, coarsest) = config.tracked_levels(&widths);
    let mut last = None;
    for level_index in (finest..=coarsest).rev() {
        let level = &frame.levels[level_index];
        let points = &reference.levels[level_index];
        let mut lin = linearise(points, level, &pose, brightness, config);
        let mut lambda = 0.0;
        for _ in 0..config.iterations_at(level_index, finest) {
            iterations += 1;
            let converged = loop {
                let Some(step) = solve(&lin, lambda, config.affine_brightness) else {
                    break true;
                };
                let (new_pose, new_brightness) = apply(&step, &pose, brightness);
                let new_lin = linearise(points, level, &new_pose, new_brightness, config);
                if new_lin.error < lin.error {
                    let converged = new_lin.error / lin.error > config.convergence_ratio;
                    (pose, brightness, lin) = (new_pose, new_brightness, new_lin);
                    lambda = if lambda <= 0.2 { 0.0 } else { lambda * 0.5 };
                    break converged;
                }
                if step.norm_squared() < config.convergence_step {
                    break true;
                }
                lambda = if lambda == 0.0 {
                    config.lambda_initial
                } else {
                    lambda * 2.0
                };
            };
            if converged {
                break;
            }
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
        ok: good_share > config.min_good_share
            && good_ratio > config.min_good_ratio
            && error.is_finite(),
    }
}

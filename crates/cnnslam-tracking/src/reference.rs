//! What a keyframe offers the tracker: at every pyramid level, its pixels with enough gradient
//! and a known inverse depth, as 3-D points with intensity and inverse-depth variance.

use cnnslam_core::Pose;
use nalgebra::Vector3;

use crate::config::TrackerConfig;
use crate::pyramid::Pyramid;
use crate::shutter::{row_time, shift_to_timestamp, ShutterMotion};

/// One keyframe pixel used for tracking.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferencePoint {
    /// The point in the keyframe's camera frame, metres.
    pub point: [f32; 3],
    /// Its inverse depth (1/z) and the variance of that.
    pub inverse_depth: f32,
    pub inverse_depth_variance: f32,
    /// The keyframe's intensity there.
    pub intensity: f32,
}

/// The keyframe's points per pyramid level (index = level).
#[derive(Clone, Debug)]
pub struct KeyframeReference {
    pub levels: Vec<Vec<ReferencePoint>>,
    /// Mean inverse depth of all pixels with a depth (level 0), for the keyframe criterion.
    pub mean_inverse_depth: f64,
    /// The same points in groups of [`LANES`], field by field, as the tracker reads them.
    pub(crate) chunks: Vec<Vec<PointChunk>>,
}

/// Points per [`PointChunk`].
pub(crate) const LANES: usize = 8;

/// Up to [`LANES`] reference points stored field by field; unused lanes have `z = 0`.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct PointChunk {
    pub x: [f32; LANES],
    pub y: [f32; LANES],
    pub z: [f32; LANES],
    pub intensity: [f32; LANES],
    pub variance: [f32; LANES],
}

fn chunked(points: &[ReferencePoint]) -> Vec<PointChunk> {
    points
        .chunks(LANES)
        .map(|group| {
            let mut c = PointChunk::default();
            for (i, p) in group.iter().enumerate() {
                (c.x[i], c.y[i], c.z[i]) = (p.point[0], p.point[1], p.point[2]);
                (c.intensity[i], c.variance[i]) = (p.intensity, p.inverse_depth_variance);
            }
            c
        })
        .collect()
}

/// Inverse depths that differ by more than this factor, and by more than [`EDGE_SIGMAS`] of their
/// combined standard deviation, lie on two sides of a depth edge.
const DEPTH_EDGE_RATIO: f32 = 1.05;

/// How certain a difference must be to count as an edge: with ground truth (tiny variances)
/// the ratio alone decides; uncertain depth (a CNN's, a random start) has no edges it does not
/// know of, so its pixels are not thrown away.
const EDGE_SIGMAS: f32 = 2.0;

/// Whether inverse depths `a` and `b` with variances `va`, `vb` straddle a depth edge.
#[inline]
fn is_edge(a: f32, va: f32, b: f32, vb: f32) -> bool {
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    hi > lo * DEPTH_EDGE_RATIO && (hi - lo) * (hi - lo) > EDGE_SIGMAS * EDGE_SIGMAS * (va + vb)
}

/// Halves an inverse-depth map (and its variance): the mean of the valid values of each 2×2
/// block, with the mean variance divided by their count. Invalid (0) where none is valid, and
/// where the block straddles a depth edge: there the coarse pixel's colour mixes two surfaces
/// and any single depth is wrong for it — exactly where the gradient is high and the tracker
/// would pick it. Together with [`on_depth_edge`] this took the error of tracking `living0`
/// frame 4 against frame 0 (GT depth, half resolution) from 2.26 mm to 0.32 mm.
fn downsample_inverse_depth(
    idepth: &[f32],
    var: &[f32],
    w: usize,
    h: usize,
) -> (Vec<f32>, Vec<f32>) {
    let (w2, h2) = (w / 2, h / 2);
    let (mut d, mut v) = (vec![0.0; w2 * h2], vec![0.0; w2 * h2]);
    for y in 0..h2 {
        for x in 0..w2 {
            let (mut sum, mut sum_var, mut n) = (0.0f32, 0.0f32, 0.0f32);
            let (mut lo, mut hi) = ((f32::INFINITY, 0.0f32), (0.0f32, 0.0f32));
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let i = (2 * y + dy) * w + 2 * x + dx;
                if idepth[i] > 0.0 {
                    sum += idepth[i];
                    sum_var += var[i];
                    n += 1.0;
                    if idepth[i] < lo.0 {
                        lo = (idepth[i], var[i]);
                    }
                    if idepth[i] > hi.0 {
                        hi = (idepth[i], var[i]);
                    }
                }
            }
            if n > 0.0 && !is_edge(lo.0, lo.1, hi.0, hi.1) {
                d[y * w2 + x] = sum / n;
                v[y * w2 + x] = sum_var / (n * n);
            }
        }
    }
    (d, v)
}

/// Whether a 4-neighbour's inverse depth is unknown or across a depth edge ([`is_edge`]): the
/// pixel's colour then mixes two surfaces at different depths.
fn on_depth_edge(idepth: &[f32], var: &[f32], i: usize, w: usize) -> bool {
    [i - 1, i + 1, i - w, i + w]
        .iter()
        .any(|&j| idepth[j] <= 0.0 || is_edge(idepth[i], var[i], idepth[j], var[j]))
}

/// A downsampled level's inverse depth and variance, or level 0's where there is none yet.
fn level_or<'a>(
    coarse: Option<&'a (Vec<f32>, Vec<f32>)>,
    inverse_depth: &'a [f32],
    variance: &'a [f32],
) -> (&'a [f32], &'a [f32]) {
    coarse.map_or((inverse_depth, variance), |(d, v)| (d, v))
}

impl KeyframeReference {
    /// The points moved from the poses of the keyframe's rows to its timestamp's: a
    /// rolling-shutter keyframe's pixel of row `y` is a ray of the camera at `τ(y)`
    /// ([`crate::row_time`]), and the tracker warps points with one pose per keyframe.
    /// `pyramid` is the keyframe's (the levels' intrinsics and heights); its velocity is
    /// `shutter`'s at the keyframe's own pose.
    #[must_use]
    pub fn unrolled(mut self, pyramid: &Pyramid, shutter: &ShutterMotion) -> Self {
        if shutter.readout_secs == 0.0 {
            return self;
        }
        let velocity = shutter.velocity.at(&Pose::identity());
        for (points, level) in self.levels.iter_mut().zip(pyramid.levels.iter()) {
            let k = &level.intrinsics;
            for p in points.iter_mut() {
                let q = Vector3::from(p.point.map(f64::from));
                let row = k.fy * q.y / q.z + k.cy;
                let tau = row_time(shutter.readout_secs, row, level.image.height);
                #[expect(clippy::cast_possible_truncation)]
                let moved = shift_to_timestamp(&q, &velocity, tau).map(|c| c as f32);
                p.point = [moved.x, moved.y, moved.z];
            }
        }
        self.chunks = self.levels.iter().map(|l| chunked(l)).collect();
        self
    }

    /// A copy with each point's depth multiplied by `factor(x/z, y/z)` of its normalised
    /// image coordinates (its inverse depth and that's variance changed to match): depth off
    /// by a smooth field, to see how an alignment against it moves.
    #[must_use]
    pub fn with_depth_scaled(&self, factor: impl Fn(f32, f32) -> f32) -> Self {
        let levels: Vec<Vec<ReferencePoint>> = self
            .levels
            .iter()
            .map(|points| {
                points
                    .iter()
                    .map(|p| {
                        let [x, y, z] = p.point;
                        let f = factor(x / z, y / z);
                        ReferencePoint {
                            point: [x * f, y * f, z * f],
                            inverse_depth: p.inverse_depth / f,
                            inverse_depth_variance: p.inverse_depth_variance / (f * f),
                            intensity: p.intensity,
                        }
                    })
                    .collect()
            })
            .collect();
        Self {
            chunks: levels.iter().map(|l| chunked(l)).collect(),
            levels,
            mean_inverse_depth: self.mean_inverse_depth,
        }
    }

    /// The share of this keyframe's points at `level` that a camera at `frame_from_keyframe`
    /// would see (in front of it and inside its image at that level's intrinsics `k`): the
    /// "usage" of LSD-SLAM's keyframe criterion, predicted without tracking.
    #[must_use]
    pub fn visible_share(
        &self,
        level: usize,
        k: &cnnslam_core::Intrinsics,
        frame_from_keyframe: &Pose,
    ) -> f64 {
        let Some(points) = self.levels.get(level).filter(|p| !p.is_empty()) else {
            return 0.0;
        };
        let (w, h) = (f64::from(k.width), f64::from(k.height));
        let seen = points
            .iter()
            .filter(|p| {
                let [x, y, z] = p.point.map(f64::from);
                let q = frame_from_keyframe * nalgebra::Point3::new(x, y, z);
                if q.z <= 1e-4 {
                    return false;
                }
                let u = k.fx * q.x / q.z + k.cx;
                let v = k.fy * q.y / q.z + k.cy;
                (0.0..w).contains(&u) && (0.0..h).contains(&v)
            })
            .count();
        #[expect(clippy::cast_precision_loss)]
        let share = seen as f64 / points.len() as f64;
        share
    }

    /// Selects, at every level, the pixels with gradient ≥ `config.min_gradient` and a positive
    /// inverse depth. `inverse_depth` and `variance` are at the pyramid's level 0 (row-major).
    #[must_use]
    pub fn new(
        pyramid: &Pyramid,
        inverse_depth: &[f32],
        variance: &[f32],
        config: &TrackerConfig,
    ) -> Self {
        let mut levels = Vec::with_capacity(pyramid.levels.len());
        let (sum, known) = inverse_depth
            .iter()
            .filter(|&&r| r > 0.0)
            .fold((0.0f64, 0usize), |(sum, n), &r| (sum + f64::from(r), n + 1));
        #[expect(clippy::cast_precision_loss)]
        let mean_inverse_depth = if known == 0 { 0.0 } else { sum / known as f64 };
        // Level 0 is the caller's map (not copied); each coarser one is made from the one above.
        let mut coarse: Option<(Vec<f32>, Vec<f32>)> = None;
        for (l, level) in pyramid.levels.iter().enumerate() {
            let (w, h) = (level.image.width, level.image.height);
            if l > 0 {
                let prev = &pyramid.levels[l - 1].image;
                let (finer, finer_var) = level_or(coarse.as_ref(), inverse_depth, variance);
                coarse = Some(downsample_inverse_depth(
                    finer,
                    finer_var,
                    prev.width,
                    prev.height,
                ));
            }
            let (idepth, var) = level_or(coarse.as_ref(), inverse_depth, variance);
            if !level.is_detailed() {
                levels.push(Vec::new());
                continue;
            }
            let k = &level.intrinsics;
            #[expect(clippy::cast_possible_truncation)]
            let (fx_inv, fy_inv, cx, cy) = (
                (1.0 / k.fx) as f32,
                (1.0 / k.fy) as f32,
                k.cx as f32,
                k.cy as f32,
            );
            let min_g2 = config.min_gradient * config.min_gradient;
            let mut points = Vec::new();
            for y in 2..h.saturating_sub(2) {
                for x in 2..w.saturating_sub(2) {
                    let i = y * w + x;
                    let (gx, gy) = level.gradient(i);
                    let rho = idepth[i];
                    if rho <= 0.0 || gx * gx + gy * gy < min_g2 || on_depth_edge(idepth, var, i, w)
                    {
                        continue;
                    }
                    #[expect(clippy::cast_precision_loss)]
                    let (u, v) = (x as f32, y as f32);
                    let z = 1.0 / rho;
                    points.push(ReferencePoint {
                        point: [(u - cx) * fx_inv * z, (v - cy) * fy_inv * z, z],
                        inverse_depth: rho,
                        inverse_depth_variance: var[i],
                        intensity: level.image.data[i],
                    });
                }
            }
            levels.push(points);
        }
        Self {
            chunks: levels.iter().map(|l| chunked(l)).collect(),
            levels,
            mean_inverse_depth,
        }
    }
}

//! Regularisation of a keyframe's inverse depth (LSD-SLAM's `regularizeDepthMap` and
//! `regularizeDepthMapFillHoles`, ALGORITHM.md §4).

use rayon::prelude::*;

use crate::depth_map::InverseDepthMap;

/// Half the window of both steps: 5×5.
const RADIUS: usize = 2;

/// Smoothing ignores neighbours whose variance exceeds the pixel's by more than this factor.
const MAX_VARIANCE_RATIO: f32 = 2.0;

/// Each hypothesis replaced by the inverse-variance weighted mean of the hypotheses in its 5×5
/// window that agree with it (`(ρ_n − ρ)² ≤ σ_n² + σ²`), so that noise is averaged out but
/// depth edges are not blurred. Unlike LSD-SLAM, whose hypotheses all come from stereo, a
/// neighbour counts only if it is not much less certain (`σ_n² ≤ 2σ²`): a refined pixel among
/// unrefined CNN depth keeps its stereo value, while an unrefined one is pulled towards refined
/// neighbours. Variances and validity are kept.
#[must_use]
pub fn smooth(map: &InverseDepthMap) -> InverseDepthMap {
    let (w, h) = (map.width, map.height);
    let mut out = map.clone();
    out.inverse_depth
        .par_chunks_mut(w)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, value) in row.iter_mut().enumerate() {
                let i = y * w + x;
                let (rho, var) = (map.inverse_depth[i], map.variance[i]);
                if rho <= 0.0 {
                    continue;
                }
                let (mut sum, mut weight) = (0.0f32, 0.0f32);
                for ny in y.saturating_sub(RADIUS)..(y + RADIUS + 1).min(h) {
                    for nx in x.saturating_sub(RADIUS)..(x + RADIUS + 1).min(w) {
                        let j = ny * w + nx;
                        let (r, v) = (map.inverse_depth[j], map.variance[j]);
                        if r <= 0.0
                            || v <= 0.0
                            || v > MAX_VARIANCE_RATIO * var
                            || (r - rho) * (r - rho) > v + var
                        {
                            continue;
                        }
                        sum += r / v;
                        weight += 1.0 / v;
                    }
                }
                if weight > 0.0 {
                    *value = sum / weight;
                }
            }
        });
    out
}

/// Pixels without a hypothesis get the inverse-variance weighted mean of the hypotheses in
/// their 5×5 window when at least `min_neighbours` exist there, with the largest of their
/// variances and validity 0.
pub fn fill_holes(map: &mut InverseDepthMap, min_neighbours: usize) -> usize {
    let (w, h) = (map.width, map.height);
    let source = map.clone();
    let mut filled = 0;
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if source.inverse_depth[i] > 0.0 {
                continue;
            }
            let (mut sum, mut weight, mut worst, mut n) = (0.0f32, 0.0f32, 0.0f32, 0usize);
            for ny in y.saturating_sub(RADIUS)..(y + RADIUS + 1).min(h) {
                for nx in x.saturating_sub(RADIUS)..(x + RADIUS + 1).min(w) {
                    let j = ny * w + nx;
                    let (r, v) = (source.inverse_depth[j], source.variance[j]);
                    if r > 0.0 && v > 0.0 {
                        sum += r / v;
                        weight += 1.0 / v;
                        worst = worst.max(v);
                        n += 1;
                    }
                }
            }
            if n >= min_neighbours {
                map.inverse_depth[i] = sum / weight;
                map.variance[i] = worst;
                map.validity[i] = 0;
                filled += 1;
            }
        }
    }
    filled
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(rho: Vec<f32>, var: Vec<f32>, w: usize) -> InverseDepthMap {
        let h = rho.len() / w;
        InverseDepthMap {
            width: w,
            height: h,
            validity: vec![1; rho.len()],
            inverse_depth: rho,
            variance: var,
        }
    }

    #[test]
    fn smoothing_averages_agreeing_neighbours_and_keeps_edges() {
        // Left half at ρ ≈ 0.5 with noise, right half at 1.0: a depth edge.
        let w = 8;
        let mut rho = vec![0.0; 8 * 5];
        for y in 0..5 {
            for x in 0..8 {
                rho[y * w + x] = if x < 4 {
                    0.5 + if (x + y) % 2 == 0 { 0.01 } else { -0.01 }
                } else {
                    1.0
                };
            }
        }
        let m = map(rho, vec![0.001; 40], w);
        let s = smooth(&m);
        // Noise shrinks on the left …
        let spread = |r: &[f32]| {
            (0..4)
                .map(|x| (r[2 * w + x] - 0.5).abs())
                .fold(0.0, f32::max)
        };
        assert!(spread(&s.inverse_depth) < spread(&m.inverse_depth) * 0.5);
        // … and the edge stays: the right half is untouched.
        assert!((s.inverse_depth[2 * w + 4] - 1.0).abs() < 1e-6);
        assert_eq!(s.variance, m.variance);
    }

    #[test]
    fn holes_are_filled_only_with_enough_neighbours() {
        let w = 5;
        let mut rho = vec![0.5; 25];
        let mut var = vec![0.01; 25];
        rho[12] = 0.0;
        var[12] = 0.0;
        // A lone hypothesis in an empty map is not enough to fill its neighbours.
        let mut sparse = map(vec![0.0; 25], vec![0.0; 25], w);
        sparse.inverse_depth[0] = 0.5;
        sparse.variance[0] = 0.01;
        assert_eq!(fill_holes(&mut sparse, 4), 0);
        let mut m = map(rho, var, w);
        assert_eq!(fill_holes(&mut m, 4), 1);
        assert!((m.inverse_depth[12] - 0.5).abs() < 1e-6 && m.variance[12] == 0.01);
        assert_eq!(m.validity[12], 0);
    }
}

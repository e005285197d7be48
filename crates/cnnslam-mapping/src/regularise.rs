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
    // Each hypothesis' terms of the weighted mean, `ρ/σ²` and `1/σ²`, once per pixel rather
    // than once per window it falls in; 0 where there is no hypothesis (or a variance so
    // small that they overflow), so that such a neighbour adds nothing.
    let terms = |(&r, &v): (&f32, &f32)| {
        let (rv, p) = (r / v, 1.0 / v);
        if r > 0.0 && v > 0.0 && rv.is_finite() && p.is_finite() {
            (rv, p)
        } else {
            (0.0, 0.0)
        }
    };
    let (weighted, precision): (Vec<f32>, Vec<f32>) = map
        .inverse_depth
        .par_iter()
        .zip(&map.variance)
        .map(terms)
        .unzip();
    let mut out = map.clone();
    out.inverse_depth
        .par_chunks_mut(w)
        .enumerate()
        .for_each(|(y, out_row)| {
            let centre = y * w..(y + 1) * w;
            let (rho, var) = (&map.inverse_depth[centre.clone()], &map.variance[centre]);
            let (mut sum, mut weight) = (vec![0.0f32; w], vec![0.0f32; w]);
            // Window offset by window offset over the whole row (branch-free, so that it
            // vectorises), in the order a per-pixel loop over the window would add them.
            for ny in y.saturating_sub(RADIUS)..(y + RADIUS + 1).min(h) {
                for dx in -RADIUS.cast_signed()..=RADIUS.cast_signed() {
                    let (x0, x1) = (dx.min(0).unsigned_abs(), w - dx.max(0).unsigned_abs());
                    let n0 = (ny * w + x0).wrapping_add_signed(dx);
                    let n = n0..n0 + (x1 - x0);
                    let len = x1 - x0;
                    let (s, wt) = (&mut sum[x0..x1], &mut weight[x0..x1]);
                    let (c, cv) = (&rho[x0..x1], &var[x0..x1]);
                    let (r, v) = (&map.inverse_depth[n.clone()], &map.variance[n.clone()]);
                    let (rv, p) = (&weighted[n.clone()], &precision[n]);
                    // All of length `len`, said so that the loop needs no bounds checks.
                    let (s, wt, c, cv) = (&mut s[..len], &mut wt[..len], &c[..len], &cv[..len]);
                    let (r, v, rv, p) = (&r[..len], &v[..len], &rv[..len], &p[..len]);
                    for k in 0..len {
                        let d = r[k] - c[k];
                        let agrees = (p[k] > 0.0)
                            & (v[k] <= MAX_VARIANCE_RATIO * cv[k])
                            & (d * d <= v[k] + cv[k]);
                        // 0 or 1 times the terms (exact either way, the terms being
                        // finite): no branch.
                        let take = f32::from(u8::from(agrees));
                        s[k] += take * rv[k];
                        wt[k] += take * p[k];
                    }
                }
            }
            for (x, value) in out_row.iter_mut().enumerate() {
                if rho[x] > 0.0 && weight[x] > 0.0 {
                    *value = sum[x] / weight[x];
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
// Test arithmetic on small, known numbers: the casts cannot lose anything.
#[allow(
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_precision_loss,
    clippy::cast_sign_loss
)]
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

    /// The definition of [`smooth`], pixel by pixel and window by window.
    fn smooth_by_definition(map: &InverseDepthMap) -> Vec<f32> {
        let (w, h) = (map.width, map.height);
        let mut out = map.inverse_depth.clone();
        for y in 0..h {
            for x in 0..w {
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
                        let agrees = r > 0.0
                            && v > 0.0
                            && v <= MAX_VARIANCE_RATIO * var
                            && (r - rho) * (r - rho) <= v + var;
                        if agrees {
                            sum += r / v;
                            weight += 1.0 / v;
                        }
                    }
                }
                if weight > 0.0 {
                    out[i] = sum / weight;
                }
            }
        }
        out
    }

    #[test]
    fn smoothing_is_its_definition_bit_for_bit() {
        // Smooth depth with noise, holes, uncertain pixels and zero variances, on a size that
        // is not a multiple of anything (rows shorter than the window's reach at the edges).
        let (w, h) = (37, 23);
        let mut m = InverseDepthMap::empty(w, h);
        for i in 0..w * h {
            #[expect(clippy::cast_precision_loss)]
            let (x, y, k) = ((i % w) as f32, (i / w) as f32, (i * 7919 % 101) as f32);
            m.inverse_depth[i] = 0.5 + 0.1 * (x * 0.3).sin() + 0.05 * (y * 0.2).cos() + k * 1e-4;
            m.variance[i] = 1e-3 * (1.0 + (i * 104_729 % 13) as f32);
            m.validity[i] = 1;
        }
        for i in (0..w * h).step_by(3) {
            m.inverse_depth[i] = 0.0;
        }
        for i in (0..w * h).step_by(11) {
            m.variance[i] = 0.0;
        }
        let s = smooth(&m);
        let expected = smooth_by_definition(&m);
        let changed = s
            .inverse_depth
            .iter()
            .zip(&m.inverse_depth)
            .filter(|(a, b)| a != b);
        assert!(
            changed.count() > w * h / 3,
            "the case exercises the averaging"
        );
        for (i, (a, b)) in s.inverse_depth.iter().zip(&expected).enumerate() {
            assert_eq!(a.to_bits(), b.to_bits(), "pixel {i}: {a} against {b}");
        }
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

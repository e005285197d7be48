//! Stereo's correction of the keyframe's initial depth carried into the pixels stereo could not
//! observe.
//!
//! A CNN's depth errors are mostly smooth over image regions (a wrong scale for a wall, a
//! table), while stereo only observes pixels with gradient along the epipolar line. Where
//! stereo did observe, the log ratio of the refined to the initial inverse depth measures the
//! local error of the initial depth; its median per image cell, interpolated between cells,
//! corrects the unobserved pixels of that cell.

use serde::{Deserialize, Serialize};

use crate::depth_map::{median, InverseDepthMap};

/// Where and how far stereo's corrections are carried (`[correction]` of `configs/slam.toml`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CorrectionConfig {
    /// How many square cells span the image's width; 0: nothing is carried.
    pub cells_across: usize,
    /// A cell needs this many observed pixels for a correction of its own; a cell with fewer
    /// takes the mean of its neighbouring cells' corrections (none if they have none).
    pub min_samples: usize,
    /// A cell whose observed corrections spread by more than this (median absolute deviation
    /// of the log ratio) has none of its own: stereo then saw several surfaces with different
    /// errors, or outliers, and one value would be wrong for most of them.
    pub max_spread: f32,
}

/// A pixel counts as observed when stereo brought its variance below this share of the
/// initial variance.
const OBSERVED_VARIANCE_SHARE: f32 = 0.5;

/// Multiplies the inverse depth of every pixel of `map` that stereo has not observed (variance
/// not reduced against `initial`) by the interpolated median correction of the observed pixels
/// around it ([`CorrectionConfig`]). Returns how many pixels were corrected.
pub fn carry_correction(
    initial: &InverseDepthMap,
    map: &mut InverseDepthMap,
    config: &CorrectionConfig,
) -> usize {
    let (w, h) = (map.width, map.height);
    if config.cells_across == 0 || w == 0 {
        return 0;
    }
    let cell = w.div_ceil(config.cells_across);
    let (cx, cy) = (w.div_ceil(cell), h.div_ceil(cell));
    let observed: Vec<bool> = (0..w * h)
        .map(|i| {
            initial.inverse_depth[i] > 0.0
                && map.inverse_depth[i] > 0.0
                && map.variance[i] < OBSERVED_VARIANCE_SHARE * initial.variance[i]
        })
        .collect();
    let mut samples: Vec<Vec<f32>> = vec![Vec::new(); cx * cy];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if observed[i] {
                samples[(y / cell) * cx + x / cell]
                    .push((map.inverse_depth[i] / initial.inverse_depth[i]).ln());
            }
        }
    }
    let mut field: Vec<Option<f32>> = samples
        .iter_mut()
        .map(|s| {
            if s.len() < config.min_samples.max(1) {
                return None;
            }
            let m = median(s);
            let mut dev: Vec<f32> = s.iter().map(|v| (v - m).abs()).collect();
            (median(&mut dev) <= config.max_spread).then_some(m)
        })
        .collect();
    fill_from_neighbours(&mut field, cx, cy);
    let mut corrected = 0;
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if map.inverse_depth[i] <= 0.0 || initial.inverse_depth[i] <= 0.0 || observed[i] {
                continue;
            }
            if let Some(c) = interpolate(&field, cx, cy, cell, x, y) {
                map.inverse_depth[i] *= c.exp();
                corrected += 1;
            }
        }
    }
    corrected
}

/// Cells without a value take the mean of their 8 neighbours' values, where any has one.
fn fill_from_neighbours(field: &mut [Option<f32>], cx: usize, cy: usize) {
    let own = field.to_vec();
    for y in 0..cy {
        for x in 0..cx {
            if own[y * cx + x].is_some() {
                continue;
            }
            let (mut sum, mut n) = (0.0, 0u8);
            for ny in y.saturating_sub(1)..(y + 2).min(cy) {
                for nx in x.saturating_sub(1)..(x + 2).min(cx) {
                    if let Some(v) = own[ny * cx + nx] {
                        sum += v;
                        n += 1;
                    }
                }
            }
            if n > 0 {
                field[y * cx + x] = Some(sum / f32::from(n));
            }
        }
    }
}

/// Bilinear interpolation between cell centres.
#[expect(
    clippy::cast_precision_loss,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss
)]
fn interpolate(
    field: &[Option<f32>],
    cx: usize,
    cy: usize,
    cell: usize,
    x: usize,
    y: usize,
) -> Option<f32> {
    let fx = ((x as f32 + 0.5) / cell as f32 - 0.5).clamp(0.0, (cx - 1) as f32);
    let fy = ((y as f32 + 0.5) / cell as f32 - 0.5).clamp(0.0, (cy - 1) as f32);
    let (x0, y0) = (fx as usize, fy as usize);
    let (x1, y1) = ((x0 + 1).min(cx - 1), (y0 + 1).min(cy - 1));
    let (ax, ay) = (fx - x0 as f32, fy - y0 as f32);
    let v = |x: usize, y: usize| field[y * cx + x];
    let top = v(x0, y0)? * (1.0 - ax) + v(x1, y0)? * ax;
    let bottom = v(x0, y1)? * (1.0 - ax) + v(x1, y1)? * ax;
    Some(top * (1.0 - ay) + bottom * ay)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> CorrectionConfig {
        CorrectionConfig {
            cells_across: 4,
            min_samples: 5,
            max_spread: 0.05,
        }
    }

    /// A 40×20 map whose initial inverse depth is 10 % too large everywhere, of which every
    /// fourth column was observed by stereo (true value, small variance).
    fn observed_columns() -> (InverseDepthMap, InverseDepthMap, f32) {
        let (w, h, truth) = (40, 20, 0.5);
        let mut initial = InverseDepthMap::empty(w, h);
        initial.inverse_depth.fill(truth * 1.1);
        initial.variance.fill(0.01);
        let mut map = initial.clone();
        for y in 0..h {
            for x in (0..w).step_by(4) {
                map.inverse_depth[y * w + x] = truth;
                map.variance[y * w + x] = 0.0001;
            }
        }
        (initial, map, truth)
    }

    #[test]
    fn unobserved_pixels_take_the_observed_correction() {
        let (initial, mut map, truth) = observed_columns();
        let corrected = carry_correction(&initial, &mut map, &config());
        assert_eq!(corrected, 40 * 20 * 3 / 4);
        for &rho in &map.inverse_depth {
            assert!((rho - truth).abs() < 1e-5, "{rho}");
        }
    }

    #[test]
    fn cells_without_enough_samples_borrow_from_their_neighbours_only() {
        let (initial, mut map, truth) = observed_columns();
        // Forget the observations of the right half: its cells have no samples of their own.
        for y in 0..20 {
            for x in 20..40 {
                map.inverse_depth[y * 40 + x] = initial.inverse_depth[y * 40 + x];
                map.variance[y * 40 + x] = initial.variance[y * 40 + x];
            }
        }
        carry_correction(&initial, &mut map, &config());
        // Column 21 lies between cell 1 (observed) and cell 2 (its neighbour's value) …
        assert!((map.inverse_depth[5 * 40 + 21] - truth).abs() < 1e-5);
        // … while cell 3 is two cells from any observation and keeps its initial depth.
        assert_eq!(
            map.inverse_depth[5 * 40 + 39],
            initial.inverse_depth[5 * 40 + 39]
        );
    }

    #[test]
    fn outliers_do_not_move_the_median() {
        let (initial, mut map, truth) = observed_columns();
        // One observed pixel in four is a gross stereo outlier.
        for y in (0..20).step_by(4) {
            for x in (0..40).step_by(4) {
                map.inverse_depth[y * 40 + x] = 5.0;
            }
        }
        carry_correction(&initial, &mut map, &config());
        assert!((map.inverse_depth[1] - truth).abs() < 1e-5);
    }

    #[test]
    fn cells_whose_observations_disagree_carry_nothing_of_their_own() {
        let (initial, mut map, _) = observed_columns();
        // Half of the observed pixels say 10 % nearer, half 10 % further: two surfaces.
        for y in (0..20).step_by(2) {
            for x in (0..40).step_by(4) {
                map.inverse_depth[y * 40 + x] = 0.5 * 1.1 * 1.1;
            }
        }
        assert_eq!(carry_correction(&initial, &mut map, &config()), 0);
        assert_eq!(map.inverse_depth[1], initial.inverse_depth[1]);
    }

    #[test]
    fn nothing_changes_without_observations() {
        let (initial, _, _) = observed_columns();
        let mut map = initial.clone();
        assert_eq!(carry_correction(&initial, &mut map, &config()), 0);
        assert_eq!(map, initial);
    }
}

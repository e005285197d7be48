//! Semi-dense small-baseline stereo (ALGORITHM.md §4; Engel et al., ICCV 2013): every tracked
//! frame refines the keyframe's inverse depth along epipolar lines.

use cnnslam_core::{Intrinsics, Pose};
use cnnslam_tracking::Plane;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::depth_map::InverseDepthMap;

mod search;
mod shutter;

use search::{observe, Geometry};
pub use search::{Observation, Rejected};
pub use shutter::RollingShutter;
use shutter::RowGeometry;

/// Constants of the search and the update (`configs/slam.toml`, section `[stereo]`); the
/// defaults are LSD-SLAM's but for the shortest epipolar line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StereoConfig {
    /// A keyframe pixel is searched when its gradient reaches this (0–255 scale) …
    pub min_gradient: f32,
    /// … the epipolar direction vector (pixels × metres of baseline) is at least this long,
    /// squared (no baseline, no stereo: this rejects pure rotation; LSD-SLAM's 1 lets in
    /// baselines of a few millimetres, which tracking noise dominates) …
    pub min_epipolar_length_squared: f32,
    /// … the squared gradient along the epipolar line reaches this …
    pub min_epipolar_gradient_squared: f32,
    /// … and that is at least this share of the squared gradient (the line is not along an
    /// edge).
    pub min_epipolar_angle_squared: f32,
    /// The search segment in the frame is cropped to this many pixels …
    pub max_search_pixels: f32,
    /// … and extended to at least this many.
    pub min_search_pixels: f32,
    /// A match is rejected when its SSD over the 5 samples exceeds this …
    pub max_ssd: f32,
    /// … or when the second-best match (more than one step away) is within this factor of it.
    pub ambiguity_ratio: f32,
    /// Image noise variance σ_I² (intensity units²), for the photometric disparity error.
    pub photometric_variance: f32,
    /// Standard deviation of the epipolar line's position (pixels), from the tracking error,
    /// for the geometric disparity error.
    pub epipolar_line_sigma: f32,
    /// Sub-pixel matching leaves this share of the squared sample spacing as error.
    pub subpixel_error_factor: f32,
    /// A hypothesis' variance grows by this factor before each fusion …
    pub variance_growth: f32,
    /// … and by this factor after an inconsistent observation.
    pub failed_variance_growth: f32,
    /// An observation is consistent when its squared difference from the hypothesis is at most
    /// this factor times the sum of their variances.
    pub consistency_factor: f32,
    /// Inverse depths searched for pixels without a hypothesis, 1/m.
    pub max_inverse_depth: f32,
    /// Largest validity counter.
    pub max_validity: i16,
    /// Compare the five samples with their means removed: the match then ignores a brightness
    /// offset between keyframe and frame (exposure changes). LSD-SLAM compares them as they are.
    pub zero_mean: bool,
    /// An observation with a variance above this factor times the hypothesis' is dropped: it
    /// could move the hypothesis only a little, and such observations come from baselines so
    /// small that the tracking error, which their variance does not include, dominates them.
    pub max_observation_variance_ratio: f32,
    /// Search with each row's own pose when the camera has a rolling shutter (its
    /// calibration's `rolling_shutter_secs`), from the keyframe's and the frame's velocities.
    pub rolling_shutter: bool,
}

impl Default for StereoConfig {
    fn default() -> Self {
        Self {
            min_gradient: 5.0,
            min_epipolar_length_squared: 25.0,
            min_epipolar_gradient_squared: 4.0,
            min_epipolar_angle_squared: 0.09,
            max_search_pixels: 30.0,
            min_search_pixels: 3.0,
            max_ssd: 5200.0,
            ambiguity_ratio: 1.5,
            photometric_variance: 16.0,
            epipolar_line_sigma: 0.5,
            subpixel_error_factor: 0.05,
            variance_growth: 1.01,
            failed_variance_growth: 1.1,
            consistency_factor: 1.0,
            max_inverse_depth: 20.0,
            max_validity: 20,
            max_observation_variance_ratio: f32::INFINITY,
            zero_mean: false,
            rolling_shutter: true,
        }
    }
}

/// What one refinement did, pixel by pixel.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RefineStats {
    /// Pixels that passed the gradient and epipolar checks and were searched.
    pub searched: usize,
    /// Observations fused into an existing hypothesis.
    pub fused: usize,
    /// Hypotheses made from an observation where there was none.
    pub created: usize,
    /// Observations that disagreed with the hypothesis (its variance grew instead).
    pub inconsistent: usize,
    /// Searches without an unambiguous match.
    pub unmatched: usize,
    /// Observations too uncertain to use.
    pub dropped: usize,
}

impl std::ops::AddAssign for RefineStats {
    fn add_assign(&mut self, o: Self) {
        self.searched += o.searched;
        self.fused += o.fused;
        self.created += o.created;
        self.inconsistent += o.inconsistent;
        self.unmatched += o.unmatched;
        self.dropped += o.dropped;
    }
}

/// The keyframe as stereo sees it: its grey image and gradients at the map's resolution.
#[derive(Clone, Debug)]
pub struct StereoKeyframe {
    pub image: Plane,
    gx: Vec<f32>,
    gy: Vec<f32>,
}

impl StereoKeyframe {
    /// The central-difference gradient at pixel index `i`.
    fn gradient(&self, i: usize) -> (f32, f32) {
        (self.gx[i], self.gy[i])
    }

    #[must_use]
    pub fn new(image: Plane) -> Self {
        let (w, h) = (image.width, image.height);
        let (mut gx, mut gy) = (vec![0.0; w * h], vec![0.0; w * h]);
        for y in 1..h.saturating_sub(1) {
            for x in 1..w - 1 {
                let i = y * w + x;
                gx[i] = 0.5 * (image.data[i + 1] - image.data[i - 1]);
                gy[i] = 0.5 * (image.data[i + w] - image.data[i - w]);
            }
        }
        Self { image, gx, gy }
    }
}

/// The uncertainty-weighted update of one hypothesis by one observation (LSD-SLAM's
/// `observeDepthUpdate`, the rule of eq. 5.9–5.10 in inverse depth): the prior's variance grows
/// by `variance_growth`; an observation further than `consistency_factor` combined variances
/// away only grows it by `failed_variance_growth`; otherwise
///
/// ```text
/// ρ = (σ_obs² ρ + σ² ρ_obs) / (σ² + σ_obs²),   σ² ← σ² σ_obs² / (σ² + σ_obs²)
/// ```
/// An observation much less certain than the hypothesis is dropped (see
/// [`StereoConfig::max_observation_variance_ratio`]).
pub fn update_hypothesis(
    rho: &mut f32,
    var: &mut f32,
    validity: &mut i16,
    obs: Observation,
    c: &StereoConfig,
) -> Update {
    let prior_var = *var * c.variance_growth;
    if obs.variance > c.max_observation_variance_ratio * prior_var {
        return Update::Dropped;
    }
    let diff = obs.inverse_depth - *rho;
    if diff * diff > c.consistency_factor * (obs.variance + prior_var) {
        *var *= c.failed_variance_growth;
        *validity = validity.saturating_sub(1);
        return Update::Inconsistent;
    }
    let total = prior_var + obs.variance;
    *rho = (obs.variance * *rho + prior_var * obs.inverse_depth) / total;
    *var = prior_var * obs.variance / total;
    *validity = (*validity + 1).min(c.max_validity);
    Update::Fused
}

/// What [`update_hypothesis`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Update {
    Fused,
    Inconsistent,
    Dropped,
}

/// Refines `map` (the keyframe's hypotheses) with one tracked `frame` at `frame_from_keyframe`,
/// in parallel over rows. Hypotheses are updated by [`update_hypothesis`]; pixels without one
/// get one from a full-range search. With a rolling `shutter`, each pixel is searched with the
/// geometry of its keyframe row and of the frame row it is expected in (from its hypothesis, or
/// the map's typical inverse depth), searched again once if the match lies in another row.
pub fn refine(
    map: &mut InverseDepthMap,
    key: &StereoKeyframe,
    frame: &Plane,
    k: &Intrinsics,
    frame_from_keyframe: &Pose,
    shutter: Option<&RollingShutter>,
    c: &StereoConfig,
) -> RefineStats {
    let g = Geometry::new(k, frame_from_keyframe);
    let (w, h) = (map.width, map.height);
    let rows = shutter
        .filter(|s| s.readout_secs != 0.0)
        .map(|s| RowGeometry::new(k, frame_from_keyframe, s, h, frame.height));
    let typical = mean_inverse_depth(map).unwrap_or(0.5);
    map.inverse_depth
        .par_chunks_mut(w)
        .zip(map.variance.par_chunks_mut(w))
        .zip(map.validity.par_chunks_mut(w))
        .enumerate()
        .map(|(y, ((rho_row, var_row), valid_row))| {
            let mut stats = RefineStats::default();
            if y < 3 || y + 3 >= h {
                return stats;
            }
            let by_rows = rows.as_ref().map(|r| (r, r.geometry(y, y)));
            for x in 3..w - 3 {
                let prior = (rho_row[x] > 0.0).then(|| (rho_row[x], var_row[x]));
                let observed = match &by_rows {
                    Some((rows, same_row)) => {
                        // `observe`'s first test, made before the pixel's own geometry.
                        let (gx, gy) = key.gradient(y * w + x);
                        if gx * gx + gy * gy < c.min_gradient * c.min_gradient {
                            continue;
                        }
                        observe_rolling(key, frame, rows, same_row, (x, y), prior, typical, c)
                    }
                    None => observe(key, frame, &g, x, y, prior, typical, c),
                };
                match observed {
                    Err(Rejected::NotSearchable | Rejected::OutOfImage) => {}
                    Err(Rejected::NoMatch) => {
                        stats.searched += 1;
                        stats.unmatched += 1;
                    }
                    Ok(obs) => {
                        stats.searched += 1;
                        if prior.is_none() {
                            (rho_row[x], var_row[x], valid_row[x]) =
                                (obs.inverse_depth, obs.variance, 1);
                            stats.created += 1;
                        } else {
                            match update_hypothesis(
                                &mut rho_row[x],
                                &mut var_row[x],
                                &mut valid_row[x],
                                obs,
                                c,
                            ) {
                                Update::Fused => stats.fused += 1,
                                Update::Inconsistent => stats.inconsistent += 1,
                                Update::Dropped => stats.dropped += 1,
                            }
                        }
                    }
                }
            }
            stats
        })
        .reduce(RefineStats::default, |mut a, b| {
            a += b;
            a
        })
}

/// [`observe`] with the rows' own geometry: keyframe pixel `(x, y)` is searched in the frame
/// row its hypothesis (or `typical`) places it in, as seen through `same_row` (the geometry of
/// keyframe row `y` against frame row `y`), and searched once more when the match is more than
/// a row away from there.
#[allow(clippy::too_many_arguments)]
fn observe_rolling(
    key: &StereoKeyframe,
    frame: &Plane,
    rows: &RowGeometry,
    same_row: &Geometry,
    (x, y): (usize, usize),
    prior: Option<(f32, f32)>,
    typical: f32,
    c: &StereoConfig,
) -> Result<Observation, Rejected> {
    #[expect(clippy::cast_precision_loss)]
    let (xf, yf) = (x as f32, y as f32);
    let frame_row = |g: &Geometry, rho: f32| {
        g.project(xf, yf, rho).map_or(y, |(_, py)| {
            #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let row = py.round().max(0.0) as usize;
            row.min(rows.frame_rows() - 1)
        })
    };
    let expected = frame_row(same_row, prior.map_or(typical, |p| p.0));
    let g = rows.geometry(y, expected);
    let obs = observe(key, frame, &g, x, y, prior, typical, c)?;
    let matched = frame_row(&g, obs.inverse_depth);
    if matched.abs_diff(expected) <= 1 {
        return Ok(obs);
    }
    observe(
        key,
        frame,
        &rows.geometry(y, matched),
        x,
        y,
        prior,
        typical,
        c,
    )
}

/// The mean of the map's hypotheses, if it has any.
fn mean_inverse_depth(map: &InverseDepthMap) -> Option<f32> {
    let (sum, n) = map
        .inverse_depth
        .iter()
        .filter(|&&r| r > 0.0)
        .fold((0.0f64, 0usize), |(s, n), &r| (s + f64::from(r), n + 1));
    #[expect(clippy::cast_precision_loss, clippy::cast_possible_truncation)]
    (n > 0).then(|| (sum / n as f64) as f32)
}

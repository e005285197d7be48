//! Settings of a run, read from `configs/slam.toml` (embedded as the defaults) and overridden by
//! a user's file and the command line.

use cnnslam_mapping::correction::CorrectionConfig;
use cnnslam_mapping::fusion::FusionConfig;
use cnnslam_mapping::stereo::StereoConfig;
use cnnslam_posegraph::OptimiserConfig;
use cnnslam_predict::DegradedConfig;
use cnnslam_tracking::TrackerConfig;
use serde::{Deserialize, Serialize};

use crate::error::SystemError;

/// The shipped defaults (`configs/slam.toml`), every threshold named and documented there.
pub const DEFAULT_CONFIG: &str = include_str!("../../../configs/slam.toml");

/// When a frame becomes a keyframe (ALGORITHM.md §3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KeyframeConfig {
    /// Weight of the distance term `d = t · mean inverse depth`.
    pub distance_weight: f64,
    /// Weight of the usage term `1 − usage`.
    pub usage_weight: f64,
    /// A new keyframe is made when the score exceeds this …
    pub threshold: f64,
    /// … or this, when the keyframe's depth is exact (ground truth): such depth needs no
    /// refreshing, and fewer keyframes drift less; or when a trusted frame's inlier ratio falls
    /// below this share of the first trusted frame's against the keyframe.
    pub exact_depth_threshold: f64,
    pub quality_ratio: f64,
    /// Before a new keyframe is made, take up an old one instead when its predicted score for
    /// the frame is below `reuse_ratio` of the threshold and the frame tracks well against it.
    pub reuse: bool,
    pub reuse_ratio: f64,
    /// … and the frame's intensities correlate with the old keyframe's at least this share of
    /// how well they correlate with the current keyframe's.
    pub reuse_correlation: f64,
    /// At the end of the input the last trusted frame becomes a keyframe if its score is at
    /// least this share of the threshold (0: never).
    pub final_ratio: f64,
}

/// Ground-truth depth as the keyframe depth source (`--depth gt`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroundTruthDepthConfig {
    /// Standard deviation of the inverse depth, 1/m (a depth error growing with z², as a
    /// structured-light sensor's does: σ_z = σ_ρ · z²).
    pub inverse_depth_sigma: f64,
}

/// What the mapping thread does with keyframes (ALGORITHM.md §3–§4); the switches are the
/// baselines and ablations of Table 5.1 (`--no-refine`, `--no-cnn`, `--no-focal-rescale`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MappingConfig {
    /// Fuse each new keyframe's prediction with the propagated depth and refine it by stereo on
    /// every tracked frame; off: the raw prediction per keyframe (the "FCRN" baseline).
    pub refine: bool,
    /// Take keyframe depth from the predictor; off: stereo only from a random initial depth
    /// whose scale is fixed once from the first keyframe's ground truth (the "LSD-BS"
    /// baseline).
    pub cnn: bool,
    /// Rescale predictions by `f_cur / f_train` (eq. 5.5).
    pub focal_rescale: bool,
    /// Seed of the random initial depth without the CNN.
    pub seed: u64,
    /// Standard deviation of that random initial inverse depth, as a share of its mean.
    pub random_init_sigma: f32,
    /// Hypotheses start with this validity count (LSD-SLAM's counter).
    pub initial_validity: i16,
    /// A pixel without depth is filled from its 5×5 window when that has this many hypotheses.
    pub fill_min_neighbours: usize,
    /// A relative (`affine-inverse`) prediction on a first keyframe without ground-truth
    /// depth: its median is put at this depth, metres (the map's scale is then a guess).
    pub affine_median_depth: f32,
}

/// Checks of each frame's tracking beyond the tracker's own (`[tracking]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackingConfig {
    /// A pose further than this (metres) from the constant-velocity prediction is a wrong
    /// minimum: the frame is tracked again from other starts, or keeps the prediction.
    pub max_jump: f64,
    /// The recovery's starts turn the motion model's guess and the last pose by each of these
    /// angles (degrees) about 26 axes.
    pub recovery_rotations_deg: Vec<f64>,
    /// After this many frames in a row without a trusted pose the track is lost: every frame is
    /// then tried against up to `relocalise_candidates` keyframes (the current one, the newest,
    /// then the most alike by appearance) from the wide set of starts, and tracking resumes on
    /// the first alignment that passes the checks with its intensities correlating at least
    /// `relocalise_correlation`.
    pub relocalise_after: usize,
    pub relocalise_candidates: usize,
    pub relocalise_correlation: f64,
    /// A camera with auto exposure: once a frame that correlates with its keyframe
    /// (`tracker.min_correlation`) has a mean intensity at the tracked points more than this
    /// share off the keyframe's (either way), the tracker estimates an affine brightness change
    /// from that frame on (tracking it again), and stereo matches those frames zero-mean at the
    /// keyframe's exposure. 0: never (only `tracker.affine_brightness`).
    pub auto_exposure: f64,
}

/// The pose graph (`[graph]`, ALGORITHM.md §5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphConfig {
    /// Off (`--no-graph`): keyframe odometry, every keyframe's pose as the tracker made it.
    pub enabled: bool,
    /// A finished keyframe gets edges to at most this many other keyframes besides its parent:
    /// those whose keyframe score for its pose (predicted from the share of their points in
    /// view) is below `max_candidate_score`.
    pub max_candidates: usize,
    pub max_candidate_score: f64,
    /// A candidate more than this many keyframes older than the new one closes a loop (its
    /// estimate is searched around with the recovery's rotated starts).
    pub loop_min_separation: usize,
    /// Besides, up to `appearance_candidates` such old keyframes whose thumbnail correlates
    /// with the new keyframe's at least `appearance_similarity` (at the best shift) are tried
    /// as loop candidates from the same place, turned as the shift says (for drift too large
    /// for the search by pose).
    pub appearance_candidates: usize,
    pub appearance_similarity: f64,
    /// The two alignments of a pair (each keyframe's image against the other's depth) must
    /// agree within this rotation (degrees) and this translation (a share of the mean depth);
    /// what they disagree by is added to the edge's covariance.
    pub max_disagreement_deg: f64,
    pub max_disagreement_ratio: f64,
    /// Along the measured translation they may also differ by this share of its length: each
    /// keyframe's depth has a scale error of its own, and each direction's translation is in
    /// the scale of the depth it was aligned against.
    pub max_scale_disagreement: f64,
    /// The alignment's Hessian times this is an edge's information: neighbouring pixels'
    /// errors are not independent, so the Hessian alone is overconfident.
    pub information_scale: f64,
    /// The relative error of the keyframes' depth that an edge's covariance allows for in
    /// proportion to its baseline (`pair::baseline_covariance`); 0 leaves the Hessian's.
    pub baseline_error: f64,
    /// The tilt of the keyframes' depth (relative error per unit of normalised image
    /// coordinate) by which each edge's alignment is probed (`pair::tilt_covariance`); 0 off.
    pub depth_tilt: f64,
    /// Where depth has no metric scale (`--no-cnn`) the nodes are Sim(3), as in LSD-SLAM.
    pub similarity: SimilarityConfig,
    pub optimiser: OptimiserConfig,
}

/// The Sim(3) graph of the stereo-only baseline (`[graph.similarity]`): an edge's scale is the
/// ratio of the two keyframes' depths where one's points land on the other's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimilarityConfig {
    /// The pyramid level whose tracking points are compared.
    pub level: usize,
    /// Points that must land on the other keyframe's points and agree.
    pub min_points: usize,
    /// The two directions' scales must agree within this (`|ln(s_ab · s_ba)|`).
    pub max_disagreement: f64,
    /// The scale's standard deviation (of `ln s`) for a parent edge whose scale could not be
    /// measured: the child's depth was propagated from the parent's, so about 1.
    pub unmeasured_sigma: f64,
}

/// Everything a run is configured by.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlamConfig {
    pub tracker: TrackerConfig,
    pub tracking: TrackingConfig,
    pub keyframes: KeyframeConfig,
    pub mapping: MappingConfig,
    pub fusion: FusionConfig,
    pub stereo: StereoConfig,
    pub correction: CorrectionConfig,
    pub gt_depth: GroundTruthDepthConfig,
    pub degraded_gt: DegradedConfig,
    pub graph: GraphConfig,
    /// Frames the reader may decode ahead of tracking.
    pub read_ahead: usize,
}

impl SlamConfig {
    /// Parses a configuration; keys missing from `text` keep the values of `base`.
    pub fn from_toml(text: &str, origin: &str, base: &Self) -> Result<Self, SystemError> {
        let fail = |message: String| SystemError::Config {
            origin: origin.to_owned(),
            message,
        };
        let mut merged = toml::Value::try_from(base).map_err(|e| fail(e.to_string()))?;
        let overrides: toml::Value = toml::from_str(text).map_err(|e| fail(e.to_string()))?;
        merge(&mut merged, overrides);
        let config: Self = merged
            .try_into()
            .map_err(|e: toml::de::Error| fail(e.to_string()))?;
        config.validate().map_err(fail)?;
        Ok(config)
    }

    /// The shipped defaults.
    pub fn defaults() -> Result<Self, SystemError> {
        let config: Self = toml::from_str(DEFAULT_CONFIG).map_err(|e| SystemError::Config {
            origin: "configs/slam.toml".into(),
            message: e.to_string(),
        })?;
        config.validate().map_err(|message| SystemError::Config {
            origin: "configs/slam.toml".into(),
            message,
        })?;
        Ok(config)
    }

    fn validate(&self) -> Result<(), String> {
        let t = &self.tracker;
        if t.pyramid_levels == 0 || t.finest_width < t.coarsest_width {
            return Err(format!(
                "tracker.pyramid_levels ({}) must be positive and tracker.finest_width ({}) at least tracker.coarsest_width ({})",
                t.pyramid_levels, t.finest_width, t.coarsest_width
            ));
        }
        if t.max_iterations.is_empty() || t.max_iterations.contains(&0) {
            return Err("tracker.max_iterations must list positive counts".into());
        }
        let positive = [
            (
                "tracker.photometric_variance",
                f64::from(t.photometric_variance),
            ),
            ("tracker.huber_threshold", f64::from(t.huber_threshold)),
            ("keyframes.threshold", self.keyframes.threshold),
            (
                "keyframes.exact_depth_threshold",
                self.keyframes.exact_depth_threshold,
            ),
            (
                "gt_depth.inverse_depth_sigma",
                self.gt_depth.inverse_depth_sigma,
            ),
            (
                "fusion.unpropagated_sigma",
                f64::from(self.fusion.unpropagated_sigma),
            ),
            (
                "mapping.random_init_sigma",
                f64::from(self.mapping.random_init_sigma),
            ),
            (
                "mapping.affine_median_depth",
                f64::from(self.mapping.affine_median_depth),
            ),
            ("degraded_gt.f_train", self.degraded_gt.f_train),
            (
                "stereo.max_inverse_depth",
                f64::from(self.stereo.max_inverse_depth),
            ),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} must be positive, got {v}"));
            }
        }
        for (name, v) in [
            ("keyframes.quality_ratio", self.keyframes.quality_ratio),
            ("keyframes.reuse_ratio", self.keyframes.reuse_ratio),
            (
                "keyframes.reuse_correlation",
                self.keyframes.reuse_correlation,
            ),
            ("keyframes.final_ratio", self.keyframes.final_ratio),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(format!(
                    "{name} must lie in [0, 1] (0 turns it off), got {v}"
                ));
            }
        }
        for (name, share) in [
            ("tracking.auto_exposure", self.tracking.auto_exposure),
            (
                "graph.max_scale_disagreement",
                self.graph.max_scale_disagreement,
            ),
            ("graph.baseline_error", self.graph.baseline_error),
            ("graph.depth_tilt", self.graph.depth_tilt),
        ] {
            if !(share.is_finite() && share >= 0.0) {
                return Err(format!(
                    "{name} must be 0 (off) or a positive share, got {share}"
                ));
            }
        }
        if self.read_ahead == 0 {
            return Err("read_ahead must be at least 1".into());
        }
        Ok(())
    }
}

/// Recursively overlays `top` onto `base` (tables merge, other values replace).
fn merge(base: &mut toml::Value, top: toml::Value) {
    match (base, top) {
        (toml::Value::Table(b), toml::Value::Table(t)) => {
            for (k, v) in t {
                match b.get_mut(&k) {
                    Some(existing) => merge(existing, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (b, t) => *b = t,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_parse_and_overrides_merge() {
        let d = SlamConfig::defaults().expect("shipped config");
        assert_eq!(
            d.tracker,
            TrackerConfig::default(),
            "configs/slam.toml documents the built-in defaults"
        );
        assert_eq!(
            d.stereo,
            StereoConfig::default(),
            "and LSD-SLAM's stereo constants"
        );
        let c =
            SlamConfig::from_toml("[keyframes]\nthreshold = 2.5\n", "test", &d).expect("override");
        assert_eq!(c.keyframes.threshold, 2.5);
        assert_eq!(c.keyframes.usage_weight, d.keyframes.usage_weight);
        let e = SlamConfig::from_toml("[tracker]\nfinest_width = 9\n", "mine.toml", &d)
            .expect_err("invalid");
        assert!(e.to_string().contains("mine.toml") && e.to_string().contains("finest_width"));
        let e = SlamConfig::from_toml("[tracker]\nhuber = 1\n", "mine.toml", &d)
            .expect_err("unknown key");
        assert!(e.to_string().contains("huber"), "{e}");
        for (table, key) in [
            ("tracking", "auto_exposure"),
            ("graph", "max_scale_disagreement"),
            ("graph", "baseline_error"),
            ("graph", "depth_tilt"),
        ] {
            for bad in ["-0.1", "nan", "inf"] {
                let e = SlamConfig::from_toml(&format!("[{table}]\n{key} = {bad}\n"), "c", &d)
                    .expect_err("bad share");
                assert!(e.to_string().contains(&format!("{table}.{key}")), "{e}");
            }
        }
    }
}

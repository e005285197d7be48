//! Semantic label fusion (dissertation §5.3.4, ALGORITHM.md §6): each map point — a keyframe
//! pixel — keeps per-class evidence summed over the keyframes that observe it (temporal
//! averaging of the 4-class predictions), and its label is the most probable class.
//!
//! A new keyframe's evidence is its own prediction plus the previous keyframe's evidence moved
//! by the same warp as its depth (eq. 5.6, [`carry_evidence`]); points of older keyframes seen
//! again (a loop, a revisit) are matched by reprojection with a depth-consistency test
//! ([`merge_seen_again`]).

use cnnslam_core::{most_likely, LABEL_NONE};

use crate::propagate::Warp;

/// Evidence for the four classes (floor, wall, large structure, small structure): a sum of
/// class probabilities, one unit per observing keyframe.
pub type ClassScores = [f32; 4];

/// `oldest` of a pixel that no keyframe observed.
pub const NO_KEYFRAME: u32 = u32::MAX;

/// The class evidence of a keyframe's pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct ClassEvidence {
    pub width: usize,
    pub height: usize,
    /// Per pixel, the summed class probabilities of the keyframes that observed its point.
    pub sums: Vec<ClassScores>,
    /// Per pixel, the id of the oldest keyframe whose prediction is in its sum
    /// ([`NO_KEYFRAME`]: none). Each keyframe carries its predecessor's evidence, so a sum
    /// holds a run of consecutive keyframes ending at its own; evidence of an older keyframe
    /// is added only when that keyframe is older than this, so no prediction is counted twice.
    pub oldest: Vec<u32>,
}

impl ClassEvidence {
    /// No evidence anywhere.
    #[must_use]
    pub fn empty(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            sums: vec![[0.0; 4]; width * height],
            oldest: vec![NO_KEYFRAME; width * height],
        }
    }

    /// The most probable class of every pixel ([`LABEL_NONE`] where there is no evidence).
    #[must_use]
    pub fn labels(&self) -> Vec<u8> {
        self.sums
            .iter()
            .map(|s| most_probable_class(s).map_or(LABEL_NONE, |(c, _)| c))
            .collect()
    }
}

/// §5.3.4's temporal averaging at a new keyframe `id`: its prediction's class probabilities
/// added to the evidence carried from the previous keyframe (`carried`, already warped into
/// this keyframe by [`carry_evidence`]; `None` for the first keyframe).
#[must_use]
pub fn accumulate_class_evidence(
    prediction: &[ClassScores],
    width: usize,
    height: usize,
    carried: Option<&ClassEvidence>,
    id: u32,
) -> ClassEvidence {
    let mut out = ClassEvidence::empty(width, height);
    for (i, p) in prediction.iter().enumerate().take(width * height) {
        let (before, oldest) =
            carried.map_or(([0.0; 4], NO_KEYFRAME), |c| (c.sums[i], c.oldest[i]));
        out.sums[i] = std::array::from_fn(|c| before[c] + p[c]);
        out.oldest[i] = if oldest == NO_KEYFRAME {
            id
        } else {
            oldest.min(id)
        };
    }
    out
}

/// The previous keyframe's evidence moved into the new keyframe by the warp of its depth
/// (eq. 5.6): a pixel keeps the evidence of the point that landed on it.
#[must_use]
pub fn carry_evidence(previous: &ClassEvidence, moved: &Warp) -> ClassEvidence {
    ClassEvidence {
        width: moved.width,
        height: moved.height,
        sums: moved.apply(&previous.sums, [0.0; 4]),
        oldest: moved.apply(&previous.oldest, NO_KEYFRAME),
    }
}

/// Points of an older keyframe `older_id` seen again by `target`: where the warp of the older
/// keyframe's depth into `target` (`moved`) lands within `relative_tolerance` of the target's
/// own depth there (the same surface), and the older keyframe is older than every prediction
/// in the target pixel's sum, the older point's evidence is added to the target's. Returns how
/// many pixels took evidence.
pub fn merge_seen_again(
    target: &mut ClassEvidence,
    target_depth: &[f32],
    older: &ClassEvidence,
    older_id: u32,
    moved: &Warp,
    relative_tolerance: f32,
) -> usize {
    let mut merged = 0;
    for (i, source) in moved.source.iter().enumerate() {
        let Some(j) = source.map(|j| j as usize) else {
            continue;
        };
        let d = target_depth[i];
        let consistent = d > 0.0 && (moved.depth[i] - d).abs() <= relative_tolerance * d;
        if !consistent || older.oldest[j] == NO_KEYFRAME || older_id >= target.oldest[i] {
            continue;
        }
        let add = older.sums[j];
        let sum = &mut target.sums[i];
        *sum = std::array::from_fn(|c| sum[c] + add[c]);
        target.oldest[i] = target.oldest[i].min(older.oldest[j]);
        merged += 1;
    }
    merged
}

/// The most probable class of a point and its probability under the averaged predictions
/// (§5.3.4: the class with the largest summed probability); `None` without evidence.
#[must_use]
pub fn most_probable_class(sums: &ClassScores) -> Option<(u8, f32)> {
    let total: f32 = sums.iter().sum();
    if !(total > 0.0 && total.is_finite()) {
        return None;
    }
    let best = most_likely(sums);
    #[expect(clippy::cast_possible_truncation)]
    Some((best as u8, sums[best] / total))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::propagate::tests::k;
    use crate::propagate::warp;
    use cnnslam_core::Pose;
    use nalgebra::{Translation3, UnitQuaternion};

    fn side(metres: f64) -> Pose {
        Pose::from_parts(
            Translation3::new(metres, 0.0, 0.0),
            UnitQuaternion::identity(),
        )
    }

    const WALL: ClassScores = [0.1, 0.6, 0.2, 0.1];
    const FLOOR_BY_MISTAKE: ClassScores = [0.5, 0.3, 0.1, 0.1];

    #[test]
    fn a_wrong_prediction_is_outvoted_by_the_keyframes_before_it() {
        let depth = vec![2.0; 100];
        let first = accumulate_class_evidence(&[WALL; 100], 10, 10, None, 0);
        let second = accumulate_class_evidence(
            &[WALL; 100],
            10,
            10,
            Some(&carry_evidence(
                &first,
                &warp(&depth, 10, 10, &k(), &side(0.0)),
            )),
            1,
        );
        // The third keyframe, one pixel to the side, predicts floor everywhere.
        let moved = warp(&depth, 10, 10, &k(), &side(0.02));
        let carried = carry_evidence(&second, &moved);
        let third = accumulate_class_evidence(&[FLOOR_BY_MISTAKE; 100], 10, 10, Some(&carried), 2);
        let labels = third.labels();
        // Where the wall was seen twice before, it stays wall; the new column (x = 0, seen
        // only now) is floor.
        assert_eq!(labels[5 * 10 + 5], 1);
        assert_eq!(labels[5 * 10], 0);
        let (class, confidence) = most_probable_class(&third.sums[55]).expect("in the test");
        assert_eq!(class, 1);
        assert!((confidence - 1.5 / 3.0).abs() < 1e-6, "{confidence}");
        assert_eq!(third.oldest[55], 0);
        assert_eq!(third.oldest[50], 2);
    }

    #[test]
    fn an_older_keyframe_is_merged_once_and_only_on_the_same_surface() {
        let depth = vec![2.0; 100];
        let old = accumulate_class_evidence(&[WALL; 100], 10, 10, None, 0);
        // Keyframe 5 sees the same wall, its own evidence from keyframes 4 and 5 only.
        let mut target = accumulate_class_evidence(&[FLOOR_BY_MISTAKE; 100], 10, 10, None, 4);
        target = accumulate_class_evidence(&[FLOOR_BY_MISTAKE; 100], 10, 10, Some(&target), 5);
        let moved = warp(&depth, 10, 10, &k(), &side(0.0));
        // A surface 20 % nearer is another surface: nothing merged.
        let mut nearer = target.clone();
        assert_eq!(
            merge_seen_again(&mut nearer, &[1.6; 100], &old, 0, &moved, 0.05),
            0
        );
        assert_eq!(nearer, target);
        assert_eq!(
            merge_seen_again(&mut target, &depth, &old, 0, &moved, 0.05),
            100
        );
        let expected = [1.1, 1.2, 0.4, 0.3];
        assert!(
            (0..4).all(|c| (target.sums[55][c] - expected[c]).abs() < 1e-6),
            "{:?}",
            target.sums[55]
        );
        assert_eq!(target.oldest[55], 0);
        // Seen again a second time: keyframe 0 is already in the sum.
        let before = target.clone();
        assert_eq!(
            merge_seen_again(&mut target, &depth, &old, 0, &moved, 0.05),
            0
        );
        assert_eq!(target, before);
    }

    #[test]
    fn no_evidence_has_no_class() {
        assert_eq!(most_probable_class(&[0.0; 4]), None);
        assert_eq!(ClassEvidence::empty(2, 1).labels(), vec![LABEL_NONE; 2]);
    }
}

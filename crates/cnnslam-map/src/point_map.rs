//! The global semantic point map: every finished keyframe's trusted pixels as 3-D points, in
//! the keyframe's frame (so that a pose-graph correction moves them with their keyframe), with
//! the class evidence of every keyframe that saw them (§5.3.4).
//!
//! Built from the keyframes' final depth, colour and evidence, and their final poses
//! ([`PointMap::new`]); points of older keyframes seen again are merged into the keyframes
//! that see them ([`PointMap::merge_revisits`]); [`PointMap::points`] gives the world-frame
//! points through a voxel filter.

use std::collections::BTreeMap;

use cnnslam_core::{Intrinsics, Pose, LABEL_NONE};
use cnnslam_mapping::semantic::{merge_seen_again, most_probable_class, ClassEvidence};
use cnnslam_mapping::warp;

/// One keyframe's part of the map, sampled on a grid (every `stride`-th pixel of the
/// keyframe's maps), depth in world units.
#[derive(Clone, Debug)]
pub struct KeyframeSurface {
    pub id: usize,
    pub timestamp: f64,
    /// Of the sampled grid: the keyframe camera's with focal lengths and principal point
    /// divided by the stride (sample `(x, y)` is pixel `(stride·x, stride·y)`).
    pub intrinsics: Intrinsics,
    /// The keyframe's final (rigid) pose.
    pub world_from_keyframe: Pose,
    /// Depth (world units, 0 = none) and its standard deviation, per sample.
    pub depth: Vec<f32>,
    pub sigma: Vec<f32>,
    pub colour: Vec<[u8; 3]>,
    pub evidence: Option<ClassEvidence>,
}

impl KeyframeSurface {
    /// Sample `i`'s depth if it is certain enough to be a map point (σ ≤ `max_relative_sigma`
    /// × depth).
    #[must_use]
    pub fn trusted_depth(&self, i: usize, max_relative_sigma: f32) -> Option<f32> {
        let d = self.depth[i];
        (d > 0.0 && d.is_finite() && self.sigma[i] <= max_relative_sigma * d).then_some(d)
    }

    /// Sample `i`'s most probable class and its probability, if the keyframe has evidence.
    #[must_use]
    pub fn label(&self, i: usize) -> Option<(u8, f32)> {
        self.evidence
            .as_ref()
            .and_then(|e| most_probable_class(&e.sums[i]))
    }

    /// Sample `i`'s point in the keyframe's frame.
    #[must_use]
    pub fn point(&self, i: usize) -> nalgebra::Vector3<f64> {
        let w = self.intrinsics.width as usize;
        #[expect(clippy::cast_precision_loss)]
        self.intrinsics
            .unproject((i % w) as f64, (i / w) as f64, f64::from(self.depth[i]))
    }
}

/// Which keyframes see the same place, and when two depths are the same surface.
#[derive(Clone, Copy, Debug)]
pub struct RevisitOptions {
    /// Older keyframes within this distance (m) and viewing angle (degrees) of a keyframe are
    /// matched against it…
    pub max_distance: f64,
    pub max_angle_deg: f64,
    /// …at most this many, the nearest first.
    pub max_candidates: usize,
    /// Two depths of one pixel within this fraction of each other are one surface.
    pub depth_tolerance: f32,
}

impl Default for RevisitOptions {
    fn default() -> Self {
        Self {
            max_distance: 1.0,
            max_angle_deg: 30.0,
            max_candidates: 8,
            depth_tolerance: 0.05,
        }
    }
}

/// What goes into the exported points.
#[derive(Clone, Copy, Debug)]
pub struct ExportOptions {
    /// Edge of the voxel filter's cubes (m); one point per occupied cube. 0: every point.
    pub voxel: f64,
    /// Samples whose depth is less certain than this (σ / depth) are left out.
    pub max_relative_sigma: f32,
    /// Points whose label is less probable than this are left out.
    pub min_confidence: f32,
}

impl Default for ExportOptions {
    fn default() -> Self {
        Self {
            voxel: 0.01,
            max_relative_sigma: 0.1,
            min_confidence: 0.0,
        }
    }
}

/// A point of the exported map, in the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapPoint {
    pub position: [f32; 3],
    pub colour: [u8; 3],
    /// The most probable class (0–3; `LABEL_NONE` without labels) and its probability.
    pub label: u8,
    pub confidence: f32,
}

/// The keyframes' surfaces, by id.
#[derive(Clone, Debug, Default)]
pub struct PointMap {
    pub keyframes: BTreeMap<usize, KeyframeSurface>,
}

impl PointMap {
    #[must_use]
    pub fn new(surfaces: Vec<KeyframeSurface>) -> Self {
        Self {
            keyframes: surfaces.into_iter().map(|s| (s.id, s)).collect(),
        }
    }

    /// Whether the map has class evidence.
    #[must_use]
    pub fn has_labels(&self) -> bool {
        self.keyframes.values().any(|k| k.evidence.is_some())
    }

    /// The older keyframes (before `id`) that see what keyframe `id` sees, nearest first.
    #[must_use]
    pub fn revisit_candidates(&self, id: usize, options: &RevisitOptions) -> Vec<usize> {
        let Some(target) = self.keyframes.get(&id) else {
            return Vec::new();
        };
        let mut near: Vec<(f64, usize)> = self
            .keyframes
            .range(..id)
            .filter_map(|(&j, k)| {
                let relative = target.world_from_keyframe.inverse() * k.world_from_keyframe;
                let distance = relative.translation.vector.norm();
                let angle = relative.rotation.angle().to_degrees();
                (distance <= options.max_distance && angle <= options.max_angle_deg)
                    .then_some((distance, j))
            })
            .collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        near.into_iter()
            .take(options.max_candidates)
            .map(|(_, j)| j)
            .collect()
    }

    /// Points of older keyframes seen again (after a loop or a revisit) take part in the
    /// evidence of the keyframes that see them ([`merge_seen_again`]), in id order, so that a
    /// keyframe's evidence holds every older keyframe that saw its points. Returns the number
    /// of samples that took evidence.
    pub fn merge_revisits(&mut self, options: &RevisitOptions) -> usize {
        let ids: Vec<usize> = self.keyframes.keys().copied().collect();
        let mut merged = 0;
        for id in ids {
            let candidates = self.revisit_candidates(id, options);
            // Taken out while the older keyframes are read, put back after.
            let Some(mut target) = self.keyframes.remove(&id) else {
                continue;
            };
            if let Some(evidence) = target.evidence.as_mut() {
                for j in candidates {
                    let Some(older) = self.keyframes.get(&j) else {
                        continue;
                    };
                    let Some(older_evidence) = &older.evidence else {
                        continue;
                    };
                    let target_from_older =
                        target.world_from_keyframe.inverse() * older.world_from_keyframe;
                    let k = &target.intrinsics;
                    let moved = warp(
                        &older.depth,
                        k.width as usize,
                        k.height as usize,
                        k,
                        &target_from_older,
                    );
                    #[expect(clippy::cast_possible_truncation)]
                    let older_id = j as u32;
                    merged += merge_seen_again(
                        evidence,
                        &target.depth,
                        older_evidence,
                        older_id,
                        &moved,
                        options.depth_tolerance,
                    );
                }
            }
            self.keyframes.insert(id, target);
        }
        merged
    }

    /// The map's points in the world frame: trusted samples of every keyframe, through a voxel
    /// filter that keeps per occupied cube the mean position and colour and the label of the
    /// point seen by the most keyframes (the largest evidence). In a fixed order.
    #[must_use]
    pub fn points(&self, options: &ExportOptions) -> Vec<MapPoint> {
        let mut cubes: BTreeMap<(i64, i64, i64), Cube> = BTreeMap::new();
        let mut raw = Vec::new();
        for k in self.keyframes.values() {
            for i in 0..k.depth.len() {
                if k.trusted_depth(i, options.max_relative_sigma).is_none() {
                    continue;
                }
                let sums = k.evidence.as_ref().map(|e| e.sums[i]);
                let (label, confidence) = k.label(i).unwrap_or((LABEL_NONE, 0.0));
                if confidence < options.min_confidence {
                    continue;
                }
                let x = k.world_from_keyframe * nalgebra::Point3::from(k.point(i));
                let total = sums.map_or(0.0, |s| s.iter().sum::<f32>());
                let sample = Sample {
                    position: [x.x, x.y, x.z],
                    colour: k.colour[i],
                    label,
                    confidence,
                    total,
                };
                if options.voxel > 0.0 {
                    #[expect(clippy::cast_possible_truncation)]
                    let key = |v: f64| (v / options.voxel).floor() as i64;
                    cubes
                        .entry((key(x.x), key(x.y), key(x.z)))
                        .or_default()
                        .add(&sample);
                } else {
                    raw.push(sample.point());
                }
            }
        }
        if options.voxel > 0.0 {
            cubes.values().map(Cube::point).collect()
        } else {
            raw
        }
    }
}

/// One sample on its way to the map.
struct Sample {
    position: [f64; 3],
    colour: [u8; 3],
    label: u8,
    confidence: f32,
    /// Its evidence's size: how many keyframes saw it.
    total: f32,
}

impl Sample {
    #[expect(clippy::cast_possible_truncation)]
    fn point(&self) -> MapPoint {
        MapPoint {
            position: self.position.map(|v| v as f32),
            colour: self.colour,
            label: self.label,
            confidence: self.confidence,
        }
    }
}

/// A voxel's points so far.
#[derive(Default)]
struct Cube {
    position: [f64; 3],
    colour: [u64; 3],
    count: u64,
    /// The most observed sample's label, confidence and evidence size.
    label: (u8, f32, f32),
}

impl Cube {
    fn add(&mut self, s: &Sample) {
        for a in 0..3 {
            self.position[a] += s.position[a];
            self.colour[a] += u64::from(s.colour[a]);
        }
        if self.count == 0 || s.total > self.label.2 {
            self.label = (s.label, s.confidence, s.total);
        }
        self.count += 1;
    }

    #[expect(clippy::cast_possible_truncation, clippy::cast_precision_loss)]
    fn point(&self) -> MapPoint {
        let n = self.count.max(1);
        MapPoint {
            position: self.position.map(|v| (v / n as f64) as f32),
            colour: self.colour.map(|c| (c / n) as u8),
            label: self.label.0,
            confidence: self.label.1,
        }
    }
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
    use cnnslam_mapping::semantic::accumulate_class_evidence;
    use nalgebra::{Translation3, UnitQuaternion};

    fn camera() -> Intrinsics {
        Intrinsics {
            fx: 20.0,
            fy: 20.0,
            cx: 4.5,
            cy: 4.5,
            width: 10,
            height: 10,
        }
    }

    fn at(x: f64) -> Pose {
        Pose::from_parts(Translation3::new(x, 0.0, 0.0), UnitQuaternion::identity())
    }

    /// A wall 2 m ahead, seen with the given class probabilities.
    fn surface(id: usize, x: f64, classes: [f32; 4]) -> KeyframeSurface {
        #[expect(clippy::cast_possible_truncation)]
        let evidence = accumulate_class_evidence(&[classes; 100], 10, 10, None, id as u32);
        KeyframeSurface {
            id,
            timestamp: id as f64,
            intrinsics: camera(),
            world_from_keyframe: at(x),
            depth: vec![2.0; 100],
            sigma: vec![0.01; 100],
            colour: vec![[10, 20, 30]; 100],
            evidence: Some(evidence),
        }
    }

    const WALL: [f32; 4] = [0.1, 0.7, 0.1, 0.1];
    const FLOOR: [f32; 4] = [0.4, 0.3, 0.2, 0.1];

    #[test]
    fn a_revisit_outvotes_a_wrong_prediction_and_far_keyframes_are_not_matched() {
        // Keyframes 0 and 1 saw the wall as wall; keyframe 9 comes back 1 cm away and
        // predicts floor; keyframe 5 is 3 m away and is not a candidate.
        let mut map = PointMap::new(vec![
            surface(0, 0.0, WALL),
            surface(1, 0.01, WALL),
            surface(5, 3.0, FLOOR),
            surface(9, 0.02, FLOOR),
        ]);
        assert_eq!(
            map.revisit_candidates(9, &RevisitOptions::default()),
            vec![1, 0]
        );
        assert!(map.merge_revisits(&RevisitOptions::default()) > 0);
        let nine = map.keyframes[&9].evidence.as_ref().expect("in the test");
        // The centre sample sees keyframe 1 (which merged keyframe 0) once: wall.
        assert_eq!(nine.labels()[55], 1);
        let total: f32 = nine.sums[55].iter().sum();
        assert!((total - 3.0).abs() < 1e-5, "{total}");
        assert_eq!(
            map.keyframes[&5]
                .evidence
                .as_ref()
                .expect("in the test")
                .labels()[55],
            0
        );
    }

    /// Points live in their keyframe's frame: a keyframe the pose graph moves takes its
    /// points and their evidence with it.
    #[test]
    fn evidence_follows_a_moved_keyframe() {
        let every = ExportOptions {
            voxel: 0.0,
            ..ExportOptions::default()
        };
        let mut map = PointMap::new(vec![surface(0, 0.0, WALL)]);
        let before = map.points(&every);
        let moved = Pose::from_parts(
            Translation3::new(0.3, -0.1, 0.5),
            UnitQuaternion::from_euler_angles(0.1, 0.2, -0.3),
        );
        map.keyframes
            .get_mut(&0)
            .expect("keyframe 0")
            .world_from_keyframe = moved;
        let after = map.points(&every);
        assert_eq!(before.len(), after.len());
        for (b, a) in before.iter().zip(&after) {
            let expected = moved * nalgebra::Point3::from(b.position.map(f64::from));
            let got = nalgebra::Point3::from(a.position.map(f64::from));
            assert!((expected - got).norm() < 1e-5, "{expected} vs {got}");
            assert_eq!(
                (a.label, a.confidence, a.colour),
                (b.label, b.confidence, b.colour)
            );
        }
    }

    #[test]
    fn the_voxel_filter_keeps_one_point_per_cube_with_the_best_seen_label() {
        let mut map = PointMap::new(vec![surface(0, 0.0, WALL), surface(1, 0.0, FLOOR)]);
        let every = map.points(&ExportOptions {
            voxel: 0.0,
            ..ExportOptions::default()
        });
        assert_eq!(every.len(), 200);
        // The two keyframes' points coincide: with a 1 cm voxel they become 100 points.
        map.merge_revisits(&RevisitOptions::default());
        let filtered = map.points(&ExportOptions::default());
        assert_eq!(filtered.len(), 100);
        // Keyframe 1's samples hold both predictions (wall 1.0 against floor 0.5).
        assert!(filtered.iter().all(|p| p.label == 1), "{:?}", filtered[0]);
        let centre = filtered
            .iter()
            .find(|p| p.position[0].abs() < 0.06 && p.position[1].abs() < 0.06)
            .expect("in the test");
        assert!((centre.position[2] - 2.0).abs() < 1e-5);
        assert_eq!(centre.colour, [10, 20, 30]);
        // Uncertain depth and unlikely labels are left out.
        let strict = map.points(&ExportOptions {
            max_relative_sigma: 0.001,
            ..ExportOptions::default()
        });
        assert!(strict.is_empty());
        let confident = map.points(&ExportOptions {
            min_confidence: 0.6,
            voxel: 0.0,
            ..ExportOptions::default()
        });
        // Keyframe 0's points (wall 0.7) stay; keyframe 1's (wall 1.0 of 2.0) go.
        assert_eq!(confident.len(), 100);
    }
}

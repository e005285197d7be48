//! The pose-graph thread (ALGORITHM.md §5, dissertation §5.3.2): every finished keyframe goes
//! into the keyframe database and becomes a node, with edges to its parent and to keyframes of
//! similar viewpoint, each measured by aligning the two keyframes both ways with their final
//! depth; a keyframe far back in the graph that the new one sees closes a loop. After each
//! keyframe the graph is optimised and the poses go back to tracking.
//!
//! Nodes are SE(3) where keyframe depth is metric (the network's, the depth camera's) and
//! Sim(3) where it is not (`--no-cnn`, stereo from a random start: its scale drifts, and an
//! edge also measures the ratio of the two keyframes' depth units, as in LSD-SLAM). Tracking
//! and mapping work in each keyframe's own units around its rigid pose; the scales enter the
//! world poses of the written trajectory.
//!
//! Owns: the keyframe database and the pose graph. Receives finished keyframes (from mapping);
//! sends pose updates (to tracking) and events.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Instant;

use cnnslam_core::sim3::Matrix7;
use cnnslam_core::{Pose, Sim3};
use cnnslam_map::{most_alike, relative_scale, KeyframeDatabase, ScaleMeasurement, StoredKeyframe};
use cnnslam_posegraph::{
    optimise, Edge, GraphError, OptimiserConfig, PoseGraph, Report, SimEdge, SimGraph,
};
use cnnslam_tracking::{rotated_starts, track_from_starts, Brightness, TrackResult};
use crossbeam_channel::{Receiver, Sender};
use nalgebra::Matrix6;
use serde::Serialize;

use crate::config::{GraphConfig, SlamConfig};
use crate::error::SystemError;
use crate::events::{EdgeKind, EdgeRecord, Event, GraphReport};
use crate::keyframe::predicted_score;
use crate::messages::PoseUpdate;

/// The channels of the graph thread.
pub struct GraphChannels {
    pub finished: Receiver<StoredKeyframe>,
    pub updates: Sender<PoseUpdate>,
    pub events: Sender<Event>,
}

/// What the graph holds at the end of a run (`run.json`'s `graph`).
#[derive(Clone, Debug, Default, Serialize)]
pub struct GraphSummary {
    pub keyframes: usize,
    pub edges: Vec<EdgeRecord>,
    /// Candidates aligned both ways and refused.
    pub rejected_candidates: usize,
    pub optimisations: usize,
    /// Seconds spent on the finished keyframes: the two-way alignments and the optimisations.
    pub busy_secs: f64,
    /// `"SE(3)"` or `"Sim(3)"`.
    pub group: &'static str,
    /// The final `world_from_keyframe` by id (scale 1 in SE(3)).
    #[serde(skip)]
    pub poses: BTreeMap<usize, Sim3>,
    /// The final scale of each keyframe's depth units (Sim(3) only), by id.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub scales: BTreeMap<usize, f64>,
}

impl GraphSummary {
    /// Edges of one kind.
    #[must_use]
    pub fn count(&self, kind: EdgeKind) -> usize {
        self.edges.iter().filter(|e| e.kind == kind).count()
    }
}

/// A relative pose measured between two keyframes.
struct Measured {
    /// `S_a⁻¹ S_b` for the edge from `a` to `b` (scale 1 in SE(3)).
    a_from_b: Sim3,
    /// In the tangent space `[ρ; ω; σ]`; SE(3) takes the first six rows and columns.
    information: Matrix7,
}

/// The pose graph in the group the run's depth calls for.
enum Nodes {
    Rigid(PoseGraph),
    Similar(SimGraph),
}

impl Nodes {
    fn new(similarity: bool) -> Self {
        if similarity {
            Self::Similar(SimGraph::new())
        } else {
            Self::Rigid(PoseGraph::new())
        }
    }

    fn is_similarity(&self) -> bool {
        matches!(self, Self::Similar(_))
    }

    fn add_node(&mut self, pose: Sim3) -> usize {
        match self {
            Self::Rigid(g) => g.add_node(pose.rigid),
            Self::Similar(g) => g.add_node(pose),
        }
    }

    fn fix(&mut self, node: usize) {
        match self {
            Self::Rigid(g) => g.fix(node),
            Self::Similar(g) => g.fix(node),
        }
    }

    fn add_edge(&mut self, from: usize, to: usize, m: Measured) -> Result<usize, GraphError> {
        match self {
            Self::Rigid(g) => g.add_edge(Edge {
                from,
                to,
                from_to: m.a_from_b.rigid,
                information: m.information.fixed_view::<6, 6>(0, 0).into_owned(),
            }),
            Self::Similar(g) => g.add_edge(SimEdge {
                from,
                to,
                from_to: m.a_from_b,
                information: m.information,
            }),
        }
    }

    fn optimise(&mut self, config: &OptimiserConfig) -> Report {
        match self {
            Self::Rigid(g) => optimise(g, config),
            Self::Similar(g) => optimise(g, config),
        }
    }

    fn pose(&self, node: usize) -> Option<Sim3> {
        match self {
            Self::Rigid(g) => g.poses().get(node).copied().map(Sim3::from_pose),
            Self::Similar(g) => g.poses().get(node).copied(),
        }
    }
}

struct Graph<'a> {
    config: &'a SlamConfig,
    database: KeyframeDatabase,
    graph: Nodes,
    /// The graph's node of each keyframe id.
    node_of: BTreeMap<usize, usize>,
    summary: GraphSummary,
    channels: GraphChannels,
}

/// Runs until mapping stops sending finished keyframes; returns the final graph.
pub fn run(config: &SlamConfig, channels: GraphChannels) -> Result<GraphSummary, SystemError> {
    let mut g = Graph {
        config,
        database: KeyframeDatabase::new(),
        graph: Nodes::new(!config.mapping.cnn),
        node_of: BTreeMap::new(),
        summary: GraphSummary::default(),
        channels,
    };
    while let Ok(stored) = g.channels.finished.recv() {
        g.insert(stored)?;
    }
    g.summary.keyframes = g.database.len();
    g.summary.poses = g.database.poses().clone();
    if g.graph.is_similarity() {
        g.summary.group = "Sim(3)";
        g.summary.scales = g
            .summary
            .poses
            .iter()
            .map(|(&id, p)| (id, p.scale))
            .collect();
    } else {
        g.summary.group = "SE(3)";
    }
    Ok(g.summary)
}

impl Graph<'_> {
    fn settings(&self) -> &GraphConfig {
        &self.config.graph
    }

    fn insert(&mut self, stored: StoredKeyframe) -> Result<(), SystemError> {
        let started = Instant::now();
        let keyframe = Arc::clone(&stored.keyframe);
        let id = keyframe.id;
        // Placed where its parent is now, as the tracker placed it relative to the parent (in
        // the parent's units: the child's depth was propagated from the parent's).
        let pose = keyframe
            .parent
            .and_then(|p| {
                self.database
                    .pose(p.parent)
                    .map(|at| (at * Sim3::from_pose(p.parent_from_keyframe)).renormalized())
            })
            .unwrap_or(Sim3::from_pose(keyframe.world_from_keyframe));
        let node = self.graph.add_node(pose);
        if node == 0 {
            self.graph.fix(node);
        }
        self.node_of.insert(id, node);
        self.database.insert(stored, pose);

        let (edges, rejected) = self.add_edges(id, pose);
        let mut iterations = 0;
        if !edges.is_empty() {
            let report = self.graph.optimise(&self.config.graph.optimiser);
            iterations = report.iterations;
            self.summary.optimisations += 1;
            for (&node_id, &node) in &self.node_of {
                if let Some(pose) = self.graph.pose(node) {
                    self.database.set_pose(node_id, pose);
                }
            }
        }
        let secs = started.elapsed().as_secs_f64();
        self.summary.busy_secs += secs;
        self.summary.rejected_candidates += rejected;
        self.summary.edges.extend(edges.iter().cloned());
        let poses = self.database.rigid_poses();
        // Tracking may have finished the sequence already (the last keyframes).
        let _ = self.channels.updates.send(PoseUpdate {
            keyframe: id,
            poses: poses.clone(),
        });
        self.channels
            .events
            .send(Event::Graph(Box::new(GraphReport {
                keyframe: id,
                edges,
                rejected,
                poses: poses.into_iter().collect(),
                iterations,
                secs,
            })))
            .map_err(|_| SystemError::Thread("main"))
    }

    /// The new keyframe's edges: to its parent (aligned again, or as tracked when the two-way
    /// check fails), then to the candidates of similar viewpoint; and how many candidates
    /// were refused.
    fn add_edges(&mut self, id: usize, pose: Sim3) -> (Vec<EdgeRecord>, usize) {
        let Some(keyframe) = self.database.get(id).map(|s| Arc::clone(&s.keyframe)) else {
            return (Vec::new(), 0);
        };
        let (mut edges, mut rejected) = (Vec::new(), 0);
        if let Some(parent) = keyframe.parent {
            let guess = parent.parent_from_keyframe;
            let kind = match self.measure(parent.parent, id, guess, false) {
                Some(m) => self.add(parent.parent, id, m, EdgeKind::Parent),
                None => {
                    rejected += 1;
                    let tracked = self.as_tracked(parent.parent, id, guess, &parent.information);
                    self.add(parent.parent, id, tracked, EdgeKind::Tracked)
                }
            };
            edges.extend(kind);
        }
        let near = self.candidates(id, pose);
        for candidate in near.iter().copied() {
            let Some(at) = self.database.pose(candidate) else {
                continue;
            };
            let separation = id.saturating_sub(candidate);
            let kind = if separation > self.settings().loop_min_separation {
                EdgeKind::Loop
            } else {
                EdgeKind::Neighbour
            };
            // A loop's estimate carries the drift since: search around it.
            let guess = (at.inverse() * pose).rigid;
            match self.measure(candidate, id, guess, kind == EdgeKind::Loop) {
                Some(m) => edges.extend(self.add(candidate, id, m, kind)),
                None => rejected += 1,
            }
        }
        // Drift may have moved a revisited place out of reach of the search by pose: old
        // keyframes that look alike are tried as if seen from the same pose.
        for candidate in self.look_alikes(id, &near) {
            match self.measure(candidate, id, Pose::identity(), true) {
                Some(m) => edges.extend(self.add(candidate, id, m, EdgeKind::Loop)),
                None => rejected += 1,
            }
        }
        (edges, rejected)
    }

    /// Keyframes more than `loop_min_separation` older than `id`, not among `near`, whose
    /// thumbnails correlate with its own at least `appearance_similarity`: the best
    /// `appearance_candidates`, most alike first.
    fn look_alikes(&self, id: usize, near: &[usize]) -> Vec<usize> {
        let settings = self.settings();
        let Some(own) = self
            .database
            .get(id)
            .and_then(|s| s.keyframe.thumbnail.as_ref())
        else {
            return Vec::new();
        };
        let old = self
            .database
            .iter()
            .map(|(s, _)| s.keyframe.as_ref())
            .filter(|k| k.id + settings.loop_min_separation < id && !near.contains(&k.id));
        most_alike(own, old)
            .into_iter()
            .filter(|&(similarity, _)| f64::from(similarity) >= settings.appearance_similarity)
            .take(settings.appearance_candidates)
            .map(|(_, id)| id)
            .collect()
    }

    /// [`measure`] between keyframes `a` and `b` of the database.
    fn measure(&self, a: usize, b: usize, a_from_b_guess: Pose, wide: bool) -> Option<Measured> {
        let (ka, kb) = (self.database.get(a)?, self.database.get(b)?);
        let similarity = self.graph.is_similarity();
        measure(self.config, ka, kb, a_from_b_guess, wide, similarity)
    }

    /// The edge from a parent to its child as the tracker placed it (when aligning the pair
    /// again failed): the tracker's information, and in Sim(3) the scale measured at that pose
    /// (or 1, the propagated depth's, with `unmeasured_sigma`).
    fn as_tracked(
        &self,
        parent: usize,
        child: usize,
        parent_from_child: Pose,
        information: &Matrix6<f64>,
    ) -> Measured {
        let settings = self.settings();
        let scale = self
            .graph
            .is_similarity()
            .then(|| {
                let (ka, kb) = (self.database.get(parent)?, self.database.get(child)?);
                depth_scale(self.config, ka, kb, &parent_from_child.inverse())
            })
            .flatten();
        let sigma = settings.similarity.unmeasured_sigma;
        let (s, log_information) = scale.map_or((1.0, sigma.powi(-2)), |m| {
            (m.scale, settings.information_scale / m.log_variance)
        });
        Measured {
            a_from_b: Sim3::new(parent_from_child, s),
            information: similarity_information(
                information * settings.information_scale,
                s,
                log_information,
            ),
        }
    }

    fn add(&mut self, from: usize, to: usize, m: Measured, kind: EdgeKind) -> Option<EdgeRecord> {
        let (a, b) = (*self.node_of.get(&from)?, *self.node_of.get(&to)?);
        self.graph.add_edge(a, b, m).ok()?;
        let stamp = |id| self.database.get(id).map_or(0.0, |s| s.keyframe.timestamp);
        Some(EdgeRecord {
            from,
            to,
            kind,
            from_timestamp: stamp(from),
            to_timestamp: stamp(to),
        })
    }

    /// Keyframes (not the new one's parent) whose keyframe score for a camera at the new
    /// keyframe's pose, predicted from the share of their points in view, is below
    /// `max_candidate_score`: the best `max_candidates`, lowest score first.
    fn candidates(&self, id: usize, pose: Sim3) -> Vec<usize> {
        let settings = self.settings();
        let parent = self.database.get(id).and_then(|s| s.keyframe.parent_id());
        let mut scored: Vec<(f64, usize)> = self
            .database
            .iter()
            .filter(|(s, _)| s.keyframe.id != id && Some(s.keyframe.id) != parent)
            .filter_map(|(s, at)| {
                // In the old keyframe's units, as its points are (the similarity's translation
                // is in the new one's).
                let new_from_old = pose.inverse() * at;
                let mut frame_from_keyframe = new_from_old.rigid;
                frame_from_keyframe.translation.vector /= new_from_old.scale;
                let score = predicted_score(
                    &s.keyframe.reference,
                    &s.pyramid,
                    &frame_from_keyframe,
                    self.config,
                )?;
                (score < settings.max_candidate_score).then_some((score, s.keyframe.id))
            })
            .collect();
        scored.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        scored
            .into_iter()
            .take(settings.max_candidates)
            .map(|(_, id)| id)
            .collect()
    }
}

/// The pose of keyframe `b` relative to keyframe `a`, `T_a⁻¹ T_b`, by aligning `b`'s image
/// against `a`'s depth and `a`'s against `b`'s, from `a_from_b_guess` (and, with `wide`, the
/// best of the rotated starts around it): `None` unless both alignments pass the tracker's
/// checks and agree within `max_disagreement_*`. The information is the forward
/// alignment's, scaled by `information_scale`, with the two directions' disagreement added to
/// its covariance ([`with_disagreement`]).
///
/// With `similarity` (Sim(3) nodes) the edge also carries the scale of `b`'s depth units in
/// `a`'s, measured at both alignments ([`relative_scale`]); the backward alignment, made in
/// `b`'s units, is compared in `a`'s, and the two scales must agree as well.
fn measure(
    config: &SlamConfig,
    ka: &StoredKeyframe,
    kb: &StoredKeyframe,
    a_from_b_guess: Pose,
    wide: bool,
    similarity: bool,
) -> Option<Measured> {
    let settings = &config.graph;
    let align = |reference: &StoredKeyframe, image: &StoredKeyframe, guess: Pose| {
        let mut starts = vec![guess];
        if wide {
            for &degrees in &config.tracking.recovery_rotations_deg {
                starts.extend(rotated_starts(&guess, degrees.to_radians()));
            }
        }
        track_from_starts(
            &reference.keyframe.reference,
            &image.pyramid,
            &starts,
            Brightness::default(),
            &config.tracker,
        )
        .filter(|r: &TrackResult| r.ok)
    };
    // Forward: b's image against a's depth gives b_from_a (in a's units); backward the other
    // way (in b's).
    let forward = align(ka, kb, a_from_b_guess.inverse())?;
    let (scale, log_information) = if similarity {
        let m = depth_scale(config, ka, kb, &forward.pose)?;
        (m.scale, settings.information_scale / m.log_variance)
    } else {
        (1.0, 0.0)
    };
    let in_b_units = |pose: Pose, factor: f64| {
        let mut p = pose;
        p.translation.vector *= factor;
        p
    };
    let backward = align(kb, ka, in_b_units(forward.pose.inverse(), 1.0 / scale))?;
    if similarity {
        let back = depth_scale(config, kb, ka, &backward.pose)?;
        if (scale * back.scale).ln().abs() > settings.similarity.max_disagreement {
            return None;
        }
    }
    let loop_error = forward.pose * in_b_units(backward.pose, scale);
    let depth = 1.0 / ka.keyframe.reference.mean_inverse_depth.max(1e-6);
    let agree = loop_error.rotation.angle().to_degrees() <= settings.max_disagreement_deg
        && loop_error.translation.vector.norm() <= settings.max_disagreement_ratio * depth;
    let rigid_information = with_disagreement(
        &(forward.information * settings.information_scale),
        &loop_error,
    );
    agree.then(|| Measured {
        a_from_b: Sim3::new(forward.pose.inverse(), scale),
        information: similarity_information(rigid_information, scale, log_information),
    })
}

/// The information of a two-way measurement whose directions disagree by `loop_error`
/// (`b_from_a · a_from_b`, the backward estimate as a right perturbation `exp(δ)` of the
/// forward one): the disagreement's components squared are added to the Hessian's covariance,
/// `Ω = (Ω_H⁻¹ + diag(δ²))⁻¹`, so an edge the two alignments do not pin down pulls less.
fn with_disagreement(information: &Matrix6<f64>, loop_error: &Pose) -> Matrix6<f64> {
    let delta = cnnslam_core::se3::log(loop_error);
    let Some(covariance) = information.try_inverse() else {
        return *information;
    };
    let inflated = covariance + Matrix6::from_diagonal(&delta.component_mul(&delta));
    let symmetric = (inflated + inflated.transpose()) * 0.5;
    symmetric
        .try_inverse()
        .map_or(*information, |m| (m + m.transpose()) * 0.5)
}

/// [`relative_scale`] of `b`'s depth to `a`'s with `b_from_a` (in `a`'s units), at the
/// configured level.
fn depth_scale(
    config: &SlamConfig,
    ka: &StoredKeyframe,
    kb: &StoredKeyframe,
    b_from_a: &Pose,
) -> Option<ScaleMeasurement> {
    let s = &config.graph.similarity;
    let level = s.level.min(kb.pyramid.levels.len().saturating_sub(1));
    relative_scale(
        &ka.keyframe.reference,
        &kb.keyframe.reference,
        kb.pyramid.levels.get(level)?,
        level,
        b_from_a,
        s.min_points,
    )
}

/// A Sim(3) edge's information from the rigid alignment's (in the tangent space of the
/// rigid `a_from_b` perturbed on the right, translation in `a`'s units) and the scale's: a
/// right perturbation `ρ` of the similarity of scale `s` moves its translation by `s R ρ`,
/// the rigid one's by `R ρ`, so the translation rows and columns take a factor `s`.
fn similarity_information(rigid: Matrix6<f64>, scale: f64, log_information: f64) -> Matrix7 {
    let mut j = Matrix6::identity();
    for k in 0..3 {
        j[(k, k)] = scale;
    }
    let mut information = Matrix7::zeros();
    information
        .fixed_view_mut::<6, 6>(0, 0)
        .copy_from(&(j * rigid * j));
    information[(6, 6)] = log_information;
    information
}

#[cfg(test)]
mod tests {
    use super::*;
    use cnnslam_map::Keyframe;
    use cnnslam_synth::{preset, Synthesizer};
    use cnnslam_tracking::{KeyframeReference, Plane, Pyramid};

    /// Frame `i` of the render as a finished keyframe with exact depth.
    fn stored(s: &Synthesizer, i: usize, config: &SlamConfig) -> StoredKeyframe {
        stored_in_units(s, i, config, 1.0)
    }

    /// The same with its depth in units `units` times the metre (as a stereo-only map's
    /// keyframe whose scale has drifted).
    fn stored_in_units(
        s: &Synthesizer,
        i: usize,
        config: &SlamConfig,
        units: f32,
    ) -> StoredKeyframe {
        let f = s.render_frame(i);
        let pyramid = Pyramid::new(
            Plane::from_rgb(&f.rgb),
            &s.intrinsics(),
            config.tracker.pyramid_levels,
        );
        let rho: Vec<f32> = f
            .depth
            .pixels()
            .map(|d| if d.0[0] > 0.0 { units / d.0[0] } else { 0.0 })
            .collect();
        let variance = rho.iter().map(|r| (0.01 * r).powi(2)).collect::<Vec<_>>();
        let reference = KeyframeReference::new(&pyramid, &rho, &variance, &config.tracker);
        let keyframe = Keyframe {
            id: i,
            frame_index: i,
            timestamp: s.timestamp(i),
            world_from_keyframe: s.poses()[i],
            parent: None,
            reference,
            exact_depth: true,
            thumbnail: None,
        };
        StoredKeyframe {
            keyframe: Arc::new(keyframe),
            pyramid,
        }
    }

    /// Sim(3): the second keyframe's depth in units 1.2 times the first's. The edge measures
    /// the scale (1.2 within 1 %) and the relative pose in the first's units; the two-way
    /// check compares the backward alignment (in the second's units) in the first's. A wrong
    /// candidate is refused as in SE(3).
    #[test]
    fn similarity_edges_measure_the_scale_between_keyframes() {
        let mut config = SlamConfig::defaults().expect("defaults");
        config.mapping.cnn = false;
        let mut synth = preset("loop").expect("preset");
        synth.frames = 300;
        synth.width = Some(320);
        synth.height = Some(240);
        let s = Synthesizer::new(synth, None).expect("synth");
        let a = stored(&s, 0, &config);
        let b = stored_in_units(&s, 8, &config, 1.2);
        let far = stored_in_units(&s, 150, &config, 1.2);
        let truth = s.poses()[0].inverse() * s.poses()[8];
        let m = measure(&config, &a, &b, truth, false, true).expect("a true pair");
        assert!(
            (m.a_from_b.scale / 1.2 - 1.0).abs() < 0.01,
            "{m:?}",
            m = m.a_from_b
        );
        let error = m.a_from_b.rigid.inverse() * truth;
        assert!(error.translation.vector.norm() < 5e-3, "{error:?}");
        assert!(error.rotation.angle().to_degrees() < 0.2, "{error:?}");
        assert!(m.information[(6, 6)] > 0.0);
        for wide in [false, true] {
            assert!(measure(&config, &a, &far, Pose::identity(), wide, true).is_none());
        }
    }

    /// No disagreement leaves the information as it is; a disagreement of 1 cm along x (where
    /// the Hessian alone says 1 mm) makes that direction about as uncertain as 1 cm and leaves
    /// the others nearly unchanged.
    #[test]
    fn disagreement_widens_an_edges_covariance_where_the_directions_differ() {
        let information =
            Matrix6::from_diagonal(&nalgebra::Vector6::new(1e6, 1e6, 1e6, 1e8, 1e8, 1e8));
        assert_eq!(
            with_disagreement(&information, &Pose::identity()),
            information
        );
        let off = Pose::translation(0.01, 0.0, 0.0);
        let widened = with_disagreement(&information, &off);
        assert!(
            (1.0 / widened[(0, 0)] - (1e-6 + 1e-4)).abs() < 1e-9,
            "{widened}"
        );
        assert!((widened[(1, 1)] / 1e6 - 1.0).abs() < 1e-9);
        assert!((widened[(3, 3)] / 1e8 - 1.0).abs() < 1e-9);
    }

    /// Two keyframes of the same view, from a guess 5 cm and 3° off and from the same pose (as a
    /// candidate found by appearance is tried): the two-way alignment measures their true
    /// relative pose, and their thumbnails clear the appearance bar. A keyframe of another part
    /// of the room, claimed to be where the first is (a wrong loop candidate), is refused even
    /// with the wide search, and its thumbnail does not clear the bar.
    #[test]
    fn two_way_alignment_measures_true_pairs_and_refuses_wrong_ones() {
        let config = SlamConfig::defaults().expect("defaults");
        let mut synth = preset("loop").expect("preset");
        synth.frames = 300;
        synth.width = Some(320);
        synth.height = Some(240);
        let s = Synthesizer::new(synth, None).expect("synth");
        let (a, b, far) = (
            stored(&s, 0, &config),
            stored(&s, 8, &config),
            stored(&s, 150, &config),
        );
        let truth = s.poses()[0].inverse() * s.poses()[8];
        let off = cnnslam_core::se3::exp(&nalgebra::Vector6::new(0.05, 0.0, 0.0, 0.0, 0.05, 0.0));
        let m = measure(&config, &a, &b, truth * off, false, false).expect("a true pair");
        let error = m.a_from_b.rigid.inverse() * truth;
        assert!(error.translation.vector.norm() < 5e-3, "{error:?}");
        assert!(error.rotation.angle().to_degrees() < 0.2, "{error:?}");
        let view_change = (s.poses()[0].inverse() * s.poses()[150]).rotation.angle();
        assert!(
            view_change.to_degrees() > 30.0,
            "the far keyframe must look elsewhere"
        );
        for wide in [false, true] {
            assert!(
                measure(&config, &a, &far, Pose::identity(), wide, false).is_none(),
                "a wrong candidate was accepted (wide {wide})"
            );
        }
        // A candidate found by appearance is aligned from the same pose.
        let alike =
            measure(&config, &a, &b, Pose::identity(), true, false).expect("from the same pose");
        let error = alike.a_from_b.rigid.inverse() * truth;
        assert!(error.translation.vector.norm() < 5e-3, "{error:?}");
        let thumbnail =
            |k: &StoredKeyframe| cnnslam_map::Thumbnail::of(&k.pyramid).expect("thumbnail");
        let (ta, tb, tf) = (thumbnail(&a), thumbnail(&b), thumbnail(&far));
        // 0.94 and 0.67 (the shipped bar is 0.8).
        let bar = config.graph.appearance_similarity;
        assert!(
            f64::from(ta.similarity(&tb)) > bar,
            "{}",
            ta.similarity(&tb)
        );
        assert!(
            f64::from(ta.similarity(&tf)) < bar,
            "{}",
            ta.similarity(&tf)
        );
    }
}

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

use cnnslam_core::{Pose, Sim3};
use cnnslam_map::{most_alike, KeyframeDatabase, StoredKeyframe};
use cnnslam_posegraph::{
    optimise, Edge, GraphError, OptimiserConfig, PoseGraph, Report, SimEdge, SimGraph,
};
use crossbeam_channel::{Receiver, Sender};
use nalgebra::{Matrix6, Vector6};
use serde::Serialize;

use crate::config::{GraphConfig, SlamConfig};
use crate::error::SystemError;
use crate::events::{EdgeKind, EdgeRecord, Event, GraphReport};
use crate::keyframe::predicted_score;
use crate::messages::PoseUpdate;
use crate::pair::{
    depth_scale, edge_covariance, measure, similarity_information, with_covariance, Measured,
};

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
}

impl GraphSummary {
    /// The final scale of each keyframe's depth units by id, in Sim(3); empty in SE(3).
    #[must_use]
    pub fn scales(&self) -> BTreeMap<usize, f64> {
        if self.group != "Sim(3)" {
            return BTreeMap::new();
        }
        self.poses.iter().map(|(&id, p)| (id, p.scale)).collect()
    }

    /// Edges of one kind.
    #[must_use]
    pub fn count(&self, kind: EdgeKind) -> usize {
        self.edges.iter().filter(|e| e.kind == kind).count()
    }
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

    fn add_edge(
        &mut self,
        from: usize,
        to: usize,
        m: Measured,
        robust: bool,
    ) -> Result<usize, GraphError> {
        match self {
            Self::Rigid(g) => g.add_edge(Edge {
                from,
                to,
                from_to: m.a_from_b.rigid,
                information: m.information.fixed_view::<6, 6>(0, 0).into_owned(),
                robust,
            }),
            Self::Similar(g) => g.add_edge(SimEdge {
                from,
                to,
                from_to: m.a_from_b,
                information: m.information,
                robust,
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
    g.summary.group = if g.graph.is_similarity() {
        "Sim(3)"
    } else {
        "SE(3)"
    };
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
                    self.as_tracked(parent.parent, id, guess, &parent.information)
                        .and_then(|tracked| self.add(parent.parent, id, tracked, EdgeKind::Tracked))
                }
            };
            edges.extend(kind);
        }
        let mut joined = Vec::new();
        for candidate in self.candidates(id, pose) {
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
                Some(m) => {
                    edges.extend(self.add(candidate, id, m, kind));
                    joined.push(candidate);
                }
                None => rejected += 1,
            }
        }
        // Drift may have moved a revisited place out of reach of the search by pose: old
        // keyframes that look alike are tried as if seen from the same place, turned as the
        // thumbnails' best shift says. A candidate the search by pose tried and refused is
        // tried again so: the estimate it started from is what drift has spoilt.
        for (candidate, guess) in self.look_alikes(id, &joined) {
            match self.measure(candidate, id, guess, true) {
                Some(m) => edges.extend(self.add(candidate, id, m, EdgeKind::Loop)),
                None => rejected += 1,
            }
        }
        (edges, rejected)
    }

    /// Keyframes more than `loop_min_separation` older than `id`, not yet `joined` to it, whose
    /// thumbnails correlate with its own at least `appearance_similarity` (at their best
    /// shift): the best `appearance_candidates`, most alike first, each with the guess of
    /// `candidate_from_id` the shift gives (a rotation about the camera centre).
    fn look_alikes(&self, id: usize, joined: &[usize]) -> Vec<(usize, Pose)> {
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
            .filter(|k| k.id + settings.loop_min_separation < id && !joined.contains(&k.id));
        most_alike(own, old)
            .into_iter()
            .filter(|(m, _)| f64::from(m.similarity) >= settings.appearance_similarity)
            .take(settings.appearance_candidates)
            .map(|(m, candidate)| (candidate, own.rotation_for(m.shift)))
            .collect()
    }

    /// [`measure`] between keyframes `a` and `b` of the database.
    fn measure(&self, a: usize, b: usize, a_from_b_guess: Pose, wide: bool) -> Option<Measured> {
        let (ka, kb) = (self.database.get(a)?, self.database.get(b)?);
        let similarity = self.graph.is_similarity();
        measure(self.config, ka, kb, a_from_b_guess, wide, similarity)
    }

    /// The edge from a parent to its child as the tracker placed it (when aligning the pair
    /// again failed): the tracker's information with the depth's error added to its
    /// covariance (`pair::edge_covariance`, no disagreement to add), and in Sim(3) the scale
    /// measured at that pose (or 1, the propagated depth's, with `unmeasured_sigma`). `None`
    /// when either keyframe is not in the database.
    fn as_tracked(
        &self,
        parent: usize,
        child: usize,
        parent_from_child: Pose,
        information: &Matrix6<f64>,
    ) -> Option<Measured> {
        let settings = self.settings();
        let (ka, kb) = (self.database.get(parent)?, self.database.get(child)?);
        let child_from_parent = parent_from_child.inverse();
        let scale = self
            .graph
            .is_similarity()
            .then(|| depth_scale(self.config, ka, kb, &child_from_parent))
            .flatten();
        let sigma = settings.similarity.unmeasured_sigma;
        let (s, log_information) = scale.map_or((1.0, sigma.powi(-2)), |m| {
            (m.scale, settings.information_scale / m.log_variance)
        });
        let added = edge_covariance(
            self.config,
            ka,
            kb,
            &parent_from_child,
            &child_from_parent,
            &Vector6::zeros(),
        );
        Some(Measured {
            a_from_b: Sim3::new(parent_from_child, s),
            information: similarity_information(
                with_covariance(&(information * settings.information_scale), &added),
                s,
                log_information,
            ),
        })
    }

    fn add(&mut self, from: usize, to: usize, m: Measured, kind: EdgeKind) -> Option<EdgeRecord> {
        let (a, b) = (*self.node_of.get(&from)?, *self.node_of.get(&to)?);
        // A keyframe's edge to its parent is how the tracker placed it; the others were found
        // by a search and may join the wrong places.
        let robust = !matches!(kind, EdgeKind::Parent | EdgeKind::Tracked);
        self.graph.add_edge(a, b, m, robust).ok()?;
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

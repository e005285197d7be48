//! The graph: keyframe poses as nodes, measured relative poses as edges.

use cnnslam_core::{Pose, Sim3};
use nalgebra::SMatrix;
use thiserror::Error;

use crate::group::Group;

/// A measured relative pose between two nodes, in the group `G` of `D` degrees of freedom.
#[derive(Clone, Debug, PartialEq)]
pub struct GraphEdge<G, const D: usize> {
    pub from: usize,
    pub to: usize,
    /// `T_from⁻¹ · T_to`: the pose of `to` in `from`'s frame.
    pub from_to: G,
    /// The measurement's information (inverse covariance) in the tangent space (`[ρ; ω]`, and
    /// `σ` in Sim(3)) at the measurement: the Hessian of the alignment that made it.
    pub information: SMatrix<f64, D, D>,
    /// Whether the robust kernel weighs it: an edge that may be wrong (a candidate found by a
    /// search, which can join the wrong places). An edge that cannot be (the odometry's own:
    /// how the tracker placed a keyframe) is least squares, so that it takes its share of a
    /// loop's error by its covariance; under the kernel most of it went into the least
    /// confident edge (past the threshold the cost grows linearly, at a slope set by the
    /// information, so a cycle is cheapest with its error on the weakest edges).
    pub robust: bool,
}

/// An SE(3) edge.
pub type Edge = GraphEdge<Pose, 6>;
/// A Sim(3) edge.
pub type SimEdge = GraphEdge<Sim3, 7>;

/// What [`PoseGraph::add_edge`] refuses.
#[derive(Debug, Error, PartialEq)]
pub enum GraphError {
    #[error("edge {from} → {to}: no node {missing} (the graph has {nodes})")]
    MissingNode {
        from: usize,
        to: usize,
        missing: usize,
        nodes: usize,
    },
    #[error("edge {0} → {0} joins a node to itself")]
    SelfLoop(usize),
    #[error("edge {from} → {to}: the information matrix is not symmetric positive definite")]
    Information { from: usize, to: usize },
}

/// Keyframe poses (`world_from_keyframe`) and the edges between them; nodes are numbered in
/// the order they were added.
#[derive(Clone, Debug)]
pub struct Graph<G, const D: usize> {
    pub(crate) poses: Vec<G>,
    pub(crate) fixed: Vec<bool>,
    pub(crate) edges: Vec<GraphEdge<G, D>>,
}

/// A graph of SE(3) keyframe poses.
pub type PoseGraph = Graph<Pose, 6>;
/// A graph of Sim(3) keyframe poses.
pub type SimGraph = Graph<Sim3, 7>;

impl<G: Group<D>, const D: usize> Default for Graph<G, D> {
    fn default() -> Self {
        Self {
            poses: Vec::new(),
            fixed: Vec::new(),
            edges: Vec::new(),
        }
    }
}

impl<G: Group<D>, const D: usize> Graph<G, D> {
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a node at `pose`; returns its number.
    pub fn add_node(&mut self, pose: G) -> usize {
        self.poses.push(pose);
        self.fixed.push(false);
        self.poses.len() - 1
    }

    /// Keeps node `node` where it is during optimisation (the first keyframe: it fixes the
    /// gauge, the world frame).
    pub fn fix(&mut self, node: usize) {
        if let Some(f) = self.fixed.get_mut(node) {
            *f = true;
        }
    }

    /// Adds an edge after checking its nodes and information; returns its number.
    ///
    /// # Errors
    /// A missing node, an edge from a node to itself, or an information matrix that is not
    /// symmetric positive definite (it would make the system singular or push poses away).
    pub fn add_edge(&mut self, edge: GraphEdge<G, D>) -> Result<usize, GraphError> {
        let nodes = self.poses.len();
        for missing in [edge.from, edge.to] {
            if missing >= nodes {
                return Err(GraphError::MissingNode {
                    from: edge.from,
                    to: edge.to,
                    missing,
                    nodes,
                });
            }
        }
        if edge.from == edge.to {
            return Err(GraphError::SelfLoop(edge.from));
        }
        let info = &edge.information;
        let symmetric = (info - info.transpose()).norm() <= 1e-9 * info.norm().max(1.0);
        if !symmetric || info.cholesky().is_none() || info.iter().any(|v| !v.is_finite()) {
            return Err(GraphError::Information {
                from: edge.from,
                to: edge.to,
            });
        }
        self.edges.push(edge);
        Ok(self.edges.len() - 1)
    }

    #[must_use]
    pub fn poses(&self) -> &[G] {
        &self.poses
    }

    #[must_use]
    pub fn edges(&self) -> &[GraphEdge<G, D>] {
        &self.edges
    }

    #[must_use]
    pub fn is_fixed(&self, node: usize) -> bool {
        self.fixed.get(node).copied().unwrap_or(false)
    }

    /// Moves node `node` (before optimising: an estimate from elsewhere).
    pub fn set_pose(&mut self, node: usize, pose: G) {
        if let Some(p) = self.poses.get_mut(node) {
            *p = pose;
        }
    }
}

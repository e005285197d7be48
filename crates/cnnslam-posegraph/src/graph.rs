//! The graph: keyframe poses as nodes, measured relative poses as edges.

use cnnslam_core::Pose;
use nalgebra::Matrix6;
use thiserror::Error;

/// A measured relative pose between two nodes.
#[derive(Clone, Debug, PartialEq)]
pub struct Edge {
    pub from: usize,
    pub to: usize,
    /// `T_from⁻¹ · T_to`: the pose of `to` in `from`'s frame.
    pub from_to: Pose,
    /// The measurement's information (inverse covariance) in the tangent space `[ρ; ω]` at
    /// the measurement: the Hessian of the alignment that made it.
    pub information: Matrix6<f64>,
}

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
#[derive(Clone, Debug, Default)]
pub struct PoseGraph {
    pub(crate) poses: Vec<Pose>,
    pub(crate) fixed: Vec<bool>,
    pub(crate) edges: Vec<Edge>,
}

impl PoseGraph {
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a node at `pose`; returns its number.
    pub fn add_node(&mut self, pose: Pose) -> usize {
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
    pub fn add_edge(&mut self, edge: Edge) -> Result<usize, GraphError> {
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
    pub fn poses(&self) -> &[Pose] {
        &self.poses
    }

    #[must_use]
    pub fn edges(&self) -> &[Edge] {
        &self.edges
    }

    #[must_use]
    pub fn is_fixed(&self, node: usize) -> bool {
        self.fixed.get(node).copied().unwrap_or(false)
    }

    /// Moves node `node` (before optimising: an estimate from elsewhere).
    pub fn set_pose(&mut self, node: usize, pose: Pose) {
        if let Some(p) = self.poses.get_mut(node) {
            *p = pose;
        }
    }
}

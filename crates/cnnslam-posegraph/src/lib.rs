//! The pose-graph optimiser (ALGORITHM.md §5, dissertation §5.3.2): keyframe poses as nodes,
//! relative poses measured by direct alignment as edges weighted by their information, the
//! robust sum of the edge errors minimised by Levenberg–Marquardt over SE(3) (or Sim(3), for
//! keyframes without metric depth) with a sparse Cholesky solver. No threads and no I/O: the
//! system's graph thread owns a [`PoseGraph`].

mod graph;
mod group;
mod optimise;
mod residual;
mod synthetic;

pub use graph::{Edge, Graph, GraphEdge, GraphError, PoseGraph, SimEdge, SimGraph};
pub use group::Group;
pub use optimise::{edge_chi2, optimise, OptimiserConfig, Report};
pub use residual::{edge_jacobian, edge_residual, huber_cost, huber_weight};
pub use synthetic::{position_rmse, synthetic_graph, SyntheticGraph};

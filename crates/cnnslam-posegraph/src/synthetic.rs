//! Graphs with known poses for tests and benchmarks: a camera circling a room several times,
//! edges to its next few poses and to the same place one lap earlier, each measurement the
//! true relative pose with Gaussian noise.

use cnnslam_core::{se3, Pose};
use nalgebra::{Matrix6, Translation3, UnitQuaternion, Vector3, Vector6};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64Mcg;

use crate::graph::{Edge, PoseGraph};

/// The shape and noise of a [`synthetic_graph`].
#[derive(Clone, Debug)]
pub struct SyntheticGraph {
    pub nodes: usize,
    /// Edges in all: sequential ones (to the next `neighbours` poses) first, then one lap
    /// back, then one lap and one pose back, cut at this count.
    pub edges: usize,
    pub neighbours: usize,
    /// Poses per lap of the circle.
    pub lap: usize,
    /// Standard deviation of each measurement's translation (m) and rotation (rad) noise.
    pub sigma_translation: f64,
    pub sigma_rotation: f64,
    pub seed: u64,
}

/// The true poses, and the graph whose edges measure them with noise, its nodes at the poses
/// that chaining the sequential edges gives (odometry: drift grows along the path), the first
/// node fixed at the truth.
#[must_use]
pub fn synthetic_graph(spec: &SyntheticGraph) -> (Vec<Pose>, PoseGraph) {
    #[expect(clippy::cast_precision_loss)]
    let truth: Vec<Pose> = (0..spec.nodes)
        .map(|i| {
            let angle = std::f64::consts::TAU * i as f64 / spec.lap.max(1) as f64;
            let centre = Vector3::new(
                3.0 * angle.cos(),
                0.2 * (3.0 * angle).sin(),
                3.0 * angle.sin(),
            );
            // Looking along the circle, nodding a little.
            let rotation =
                UnitQuaternion::from_euler_angles(0.1 * (5.0 * angle).sin(), -angle, 0.0);
            Pose::from_parts(Translation3::from(centre), rotation)
        })
        .collect();
    let mut pairs = Vec::new();
    for step in 1..=spec.neighbours {
        pairs.extend((0..spec.nodes.saturating_sub(step)).map(|i| (i, i + step)));
    }
    for back in [spec.lap, spec.lap + 1] {
        pairs.extend((0..spec.nodes.saturating_sub(back)).map(|i| (i, i + back)));
    }
    pairs.truncate(spec.edges);
    let mut rng = Pcg64Mcg::seed_from_u64(spec.seed);
    let mut information = Matrix6::zeros();
    for k in 0..3 {
        information[(k, k)] = spec.sigma_translation.powi(-2);
        information[(k + 3, k + 3)] = spec.sigma_rotation.powi(-2);
    }
    let edges: Vec<Edge> = pairs
        .into_iter()
        .map(|(from, to)| {
            let noise = Vector6::from_fn(|k, _| {
                let sigma = if k < 3 {
                    spec.sigma_translation
                } else {
                    spec.sigma_rotation
                };
                sigma * <StandardNormal as Distribution<f64>>::sample(&StandardNormal, &mut rng)
            });
            Edge {
                from,
                to,
                from_to: truth[from].inverse() * truth[to] * se3::exp(&noise),
                information,
                robust: true,
            }
        })
        .collect();
    let mut graph = PoseGraph::new();
    let mut pose = truth.first().copied().unwrap_or_else(Pose::identity);
    for i in 0..spec.nodes {
        if i > 0 {
            if let Some(e) = edges.iter().find(|e| e.from == i - 1 && e.to == i) {
                pose = se3::renormalized(pose * e.from_to);
            }
        }
        graph.add_node(pose);
    }
    graph.fix(0);
    for e in edges {
        // The edges are well formed by construction.
        let _ = graph.add_edge(e);
    }
    (truth, graph)
}

/// Root mean square of the position error of `poses` against `truth`, metres.
#[must_use]
pub fn position_rmse(poses: &[Pose], truth: &[Pose]) -> f64 {
    let n = poses.len().min(truth.len()).max(1);
    let sum: f64 = poses
        .iter()
        .zip(truth)
        .map(|(p, t)| (p.translation.vector - t.translation.vector).norm_squared())
        .sum();
    #[expect(clippy::cast_precision_loss)]
    let mean = sum / n as f64;
    mean.sqrt()
}

//! Pose-graph optimisation speed, one core (`cargo bench -p cnnslam-posegraph`).
//!
//! Issue 19's size: 1000 keyframes and 3000 edges (each keyframe to its next two, and to the
//! same place one lap of 200 keyframes earlier), 1 cm / 0.5° noise, starting from the poses
//! that chaining the sequential edges gives. Reported: the time of one full optimisation (to
//! convergence), its iterations, and the position error before and after.

use std::time::Instant;

use cnnslam_posegraph::{
    optimise, position_rmse, synthetic_graph, OptimiserConfig, SyntheticGraph,
};

fn main() {
    let spec = SyntheticGraph {
        nodes: 1000,
        edges: 3000,
        neighbours: 2,
        lap: 200,
        sigma_translation: 0.01,
        sigma_rotation: 0.5f64.to_radians(),
        seed: 1,
    };
    let (truth, graph) = synthetic_graph(&spec);
    let config = OptimiserConfig::default();
    let rounds = 5;
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..rounds {
        let mut g = graph.clone();
        let started = Instant::now();
        let report = optimise(&mut g, &config);
        times.push(started.elapsed().as_secs_f64() * 1e3);
        last = Some((report, g));
    }
    times.sort_by(f64::total_cmp);
    let Some((report, optimised)) = last else {
        return;
    };
    println!(
        "pose graph: {} nodes, {} edges: optimise {:.1} ms median of {rounds} (min {:.1}, max {:.1}), \
         {} iterations ({} accepted), cost {:.3e} -> {:.3e}, position rmse {:.3} m -> {:.4} m",
        graph.poses().len(),
        graph.edges().len(),
        times[rounds / 2],
        times[0],
        times[rounds - 1],
        report.iterations,
        report.accepted,
        report.initial_cost,
        report.final_cost,
        position_rmse(graph.poses(), &truth),
        position_rmse(optimised.poses(), &truth),
    );
}

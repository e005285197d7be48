//! The optimiser on graphs with known poses.

// Test arithmetic on small, known numbers: the casts cannot lose anything.
#![allow(
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_precision_loss,
    clippy::cast_sign_loss
)]

use cnnslam_core::{se3, Pose};
use cnnslam_posegraph::{
    edge_chi2, optimise, position_rmse, synthetic_graph, Edge, GraphError, OptimiserConfig,
    PoseGraph, SyntheticGraph,
};
use nalgebra::{Matrix6, Vector6};

fn spec(sigma: f64) -> SyntheticGraph {
    SyntheticGraph {
        nodes: 120,
        edges: 400,
        neighbours: 2,
        lap: 40,
        sigma_translation: sigma,
        sigma_rotation: sigma,
        seed: 3,
    }
}

/// With exact measurements the drifted start (odometry of the exact sequential edges is exact,
/// so every free node is pushed off first) goes back to the truth.
#[test]
fn exact_edges_give_the_true_poses() {
    let (truth, mut graph) = synthetic_graph(&spec(1e-3));
    let clean: Vec<Edge> = graph
        .edges()
        .iter()
        .map(|e| Edge {
            from_to: truth[e.from].inverse() * truth[e.to],
            ..e.clone()
        })
        .collect();
    let mut exact = PoseGraph::new();
    for (i, t) in truth.iter().enumerate() {
        let push = Vector6::new(0.05, -0.03, 0.04, 0.02, -0.01, 0.03) * (i as f64 / 40.0);
        exact.add_node(if i == 0 { *t } else { se3::exp(&push) * t });
    }
    exact.fix(0);
    for e in clean {
        exact.add_edge(e).expect("edge");
    }
    graph = exact;
    let before = position_rmse(graph.poses(), &truth);
    let report = optimise(&mut graph, &OptimiserConfig::default());
    let after = position_rmse(graph.poses(), &truth);
    assert!(before > 0.05, "the start is off: {before}");
    assert!(after < 1e-6, "{before} -> {after}, {report:?}");
    assert!(edge_chi2(&graph).iter().all(|&c| c < 1e-6));
}

/// With noisy edges the optimised poses are as far from the truth as the noise allows: the
/// cost ends near its expectation (edges × 6 − free nodes × 6 degrees of freedom) and the
/// error far below the odometry's drift.
#[test]
fn noisy_edges_converge_within_the_noise() {
    let s = spec(0.01);
    let (truth, mut graph) = synthetic_graph(&s);
    let odometry = position_rmse(graph.poses(), &truth);
    let report = optimise(&mut graph, &OptimiserConfig::default());
    let optimised = position_rmse(graph.poses(), &truth);
    let dof = (6 * s.edges - 6 * (s.nodes - 1)) as f64;
    assert!(report.final_cost < report.initial_cost);
    assert!(
        (report.final_cost - dof).abs() < 0.2 * dof,
        "cost {} against {dof} degrees of freedom",
        report.final_cost
    );
    assert!(optimised < 0.25 * odometry, "{odometry} -> {optimised}");
    assert!(optimised < 0.05, "{optimised}");
}

/// A wrong edge (a loop closed to the wrong place, 1 m and 17° off, and ten times as
/// confident as the right ones, as an alignment's Hessian can be) is held back by the robust kernel: the poses stay near the
/// truth and the wrong edge keeps a large error. Least squares lets it pull the graph away.
#[test]
fn one_wrong_edge_is_down_weighted() {
    let s = spec(0.01);
    let (truth, mut graph) = synthetic_graph(&s);
    let mut clean = graph.clone();
    optimise(&mut clean, &OptimiserConfig::default());
    let wrong = Edge {
        from: 10,
        to: 90,
        from_to: truth[10].inverse()
            * truth[90]
            * se3::exp(&Vector6::new(1.0, 0.0, 0.0, 0.0, 0.3, 0.0)),
        information: 10.0 * graph.edges()[0].information,
        robust: true,
    };
    let index = graph.add_edge(wrong).expect("edge");
    let mut least_squares = graph.clone();
    optimise(&mut graph, &OptimiserConfig::default());
    let chi2 = edge_chi2(&graph);
    assert!(
        chi2[index] > 1e4,
        "the wrong edge was fitted: {}",
        chi2[index]
    );
    let without = position_rmse(clean.poses(), &truth);
    let robust = position_rmse(graph.poses(), &truth);
    assert!(robust < without + 0.005, "{without} -> {robust}");
    let plain = OptimiserConfig {
        huber_threshold: f64::INFINITY,
        ..OptimiserConfig::default()
    };
    optimise(&mut least_squares, &plain);
    let pulled = position_rmse(least_squares.poses(), &truth);
    assert!(
        pulled > without + 0.03,
        "least squares: {without} -> {pulled}"
    );
}

#[test]
fn fixed_nodes_do_not_move_and_nothing_to_do_is_no_change() {
    let (_, mut graph) = synthetic_graph(&spec(0.01));
    let first = graph.poses()[0];
    optimise(&mut graph, &OptimiserConfig::default());
    assert_eq!(graph.poses()[0], first);

    let mut lone = PoseGraph::new();
    let p = se3::exp(&Vector6::new(0.1, 0.2, 0.3, 0.0, 0.1, 0.0));
    lone.add_node(p);
    let report = optimise(&mut lone, &OptimiserConfig::default());
    assert_eq!(report.iterations, 0);
    assert_eq!(lone.poses()[0], p);
}

#[test]
fn bad_edges_are_refused_with_the_reason() {
    let mut g = PoseGraph::new();
    g.add_node(Pose::identity());
    g.add_node(Pose::identity());
    let edge = |from, to, information| Edge {
        from,
        to,
        from_to: Pose::identity(),
        information,
        robust: true,
    };
    assert_eq!(
        g.add_edge(edge(0, 2, Matrix6::identity())),
        Err(GraphError::MissingNode {
            from: 0,
            to: 2,
            missing: 2,
            nodes: 2
        })
    );
    assert_eq!(
        g.add_edge(edge(1, 1, Matrix6::identity())),
        Err(GraphError::SelfLoop(1))
    );
    let mut singular = Matrix6::identity();
    singular[(5, 5)] = 0.0;
    assert_eq!(
        g.add_edge(edge(0, 1, singular)),
        Err(GraphError::Information { from: 0, to: 1 })
    );
    assert_eq!(g.add_edge(edge(0, 1, Matrix6::identity())), Ok(0));
}

/// Identical input, identical output (lock-step runs repeat byte for byte).
#[test]
fn optimisation_is_deterministic() {
    let (_, graph) = synthetic_graph(&spec(0.01));
    let (mut a, mut b) = (graph.clone(), graph);
    optimise(&mut a, &OptimiserConfig::default());
    optimise(&mut b, &OptimiserConfig::default());
    assert_eq!(a.poses(), b.poses());
}

/// Sim(3): keyframes whose depth units drift (scale `e^{0.3 sin}` along the path, as a
/// stereo-only map's do), noisy relative similarities (1 cm, 0.01 rad, 1 % scale) on the
/// synthetic graph's pairs. The odometry start (the sequential edges chained) drifts in
/// position and scale; the optimiser brings both back within the noise.
#[test]
fn sim3_edges_recover_scale_drift() {
    use cnnslam_core::sim3::{self, Sim3, Vector7};
    use cnnslam_posegraph::{SimEdge, SimGraph};
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    let s = spec(0.01);
    let (rigid, se3_graph) = synthetic_graph(&s);
    let truth: Vec<Sim3> = rigid
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let phase = std::f64::consts::TAU * i as f64 / s.nodes as f64;
            Sim3::new(*p, (0.3 * phase.sin()).exp())
        })
        .collect();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(11);
    let sigma = 0.01;
    let mut information = sim3::Matrix7::identity() / (sigma * sigma);
    information[(6, 6)] = 1.0 / (sigma * sigma);
    let edges: Vec<SimEdge> = se3_graph
        .edges()
        .iter()
        .map(|e| {
            let noise = Vector7::from_fn(|_, _| {
                sigma * <StandardNormal as Distribution<f64>>::sample(&StandardNormal, &mut rng)
            });
            SimEdge {
                from: e.from,
                to: e.to,
                from_to: truth[e.from].inverse() * truth[e.to] * sim3::exp(&noise),
                information,
                robust: true,
            }
        })
        .collect();
    let mut graph = SimGraph::new();
    let mut at = truth[0];
    for i in 0..s.nodes {
        if i > 0 {
            let step = edges
                .iter()
                .find(|e| e.from == i - 1 && e.to == i)
                .expect("chain");
            at = (at * step.from_to).renormalized();
        }
        graph.add_node(at);
    }
    graph.fix(0);
    for e in edges {
        graph.add_edge(e).expect("edge");
    }
    let errors = |g: &SimGraph| {
        let n = g.poses().len() as f64;
        let (mut position, mut scale) = (0.0, 0.0f64);
        for (p, t) in g.poses().iter().zip(&truth) {
            position += (p.rigid.translation.vector - t.rigid.translation.vector).norm_squared();
            scale = scale.max((p.scale / t.scale).ln().abs());
        }
        ((position / n).sqrt(), scale)
    };
    let (odometry, odometry_scale) = errors(&graph);
    let report = optimise(&mut graph, &OptimiserConfig::default());
    let (optimised, optimised_scale) = errors(&graph);
    assert!(report.final_cost < report.initial_cost);
    let dof = (7 * s.edges - 7 * (s.nodes - 1)) as f64;
    assert!(
        (report.final_cost - dof).abs() < 0.2 * dof,
        "cost {} against {dof} degrees of freedom",
        report.final_cost
    );
    assert!(
        odometry_scale > 0.05,
        "the start drifts in scale: {odometry_scale}"
    );
    assert!(optimised < 0.25 * odometry, "{odometry} -> {optimised}");
    // The largest scale error: about the noise of the few edges between loop edges.
    assert!(
        optimised_scale < 0.03 && optimised_scale < 0.25 * odometry_scale,
        "{odometry_scale} -> {optimised_scale}"
    );
}

/// A ring of odometry edges that each drifted the same small amount (a few standard
/// deviations), with informations that differ by up to four times as the tracker's Hessians
/// do, closed by one exact loop edge: the loop's error must be shared along the ring (least
/// squares on the odometry edges, each taking a part by its covariance), not dumped on the
/// least confident edge, which is where the Huber kernel puts it (past the threshold its cost
/// grows linearly, at a slope set by the information, so the cheapest cycle has its error on
/// the weakest edges). The loop edge, found by a search, stays robust.
#[test]
fn a_loops_error_is_shared_by_the_odometry_edges() {
    let nodes = 24;
    let truth: Vec<Pose> = (0..nodes)
        .map(|i| {
            let angle = std::f64::consts::TAU * i as f64 / nodes as f64;
            let (x, y) = (2.0 * angle.cos(), 2.0 * angle.sin());
            se3::exp(&Vector6::new(x, y, 0.0, 0.0, 0.0, angle))
        })
        .collect();
    let drift = se3::exp(&Vector6::new(0.02, 0.01, 0.0, 0.0, 0.0, 0.01));
    let information =
        |i: usize| Matrix6::identity() * 5e4 * (1.0 + 3.0 * ((7 * i) % 23) as f64 / 22.0);
    let optimised = |odometry_robust: bool| {
        let mut graph = PoseGraph::new();
        let mut pose = truth[0];
        for i in 0..nodes {
            if i > 0 {
                pose = pose * truth[i - 1].inverse() * truth[i] * drift;
            }
            graph.add_node(pose);
        }
        graph.fix(0);
        for i in 1..nodes {
            let edge = Edge {
                from: i - 1,
                to: i,
                from_to: truth[i - 1].inverse() * truth[i] * drift,
                information: information(i),
                robust: odometry_robust,
            };
            graph.add_edge(edge).expect("odometry edge");
        }
        let closing = Edge {
            from: nodes - 1,
            to: 0,
            from_to: truth[nodes - 1].inverse() * truth[0],
            information: information(0),
            robust: true,
        };
        graph.add_edge(closing).expect("loop edge");
        optimise(&mut graph, &OptimiserConfig::default());
        let mut chi2 = edge_chi2(&graph);
        chi2.pop(); // the loop edge's
        let largest = chi2.iter().copied().fold(0.0, f64::max);
        largest / chi2.iter().sum::<f64>()
    };
    // With the kernel on the odometry too, 0.45 of their error was on one of the 23 edges.
    let shared = optimised(false);
    assert!(
        shared < 0.2,
        "least squares: one edge has {shared} of the error"
    );
    let concentrated = optimised(true);
    assert!(
        concentrated > 0.3,
        "Huber: one edge has {concentrated} of the error"
    );
}

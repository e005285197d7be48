//! Levenberg–Marquardt over the free nodes' poses (ALGORITHM.md §5; SE(3) or Sim(3)), robust
//! edges, the normal equations solved by a sparse Cholesky factorisation (faer: fill-reducing
//! ordering, the symbolic factorisation made once per call and reused for every iteration).

use std::collections::BTreeMap;

use faer::prelude::Solve;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{Pair, SparseColMat, SymbolicSparseColMat};
use faer::{Mat, Side};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::graph::{Graph, GraphEdge};
use crate::group::Group;
use crate::residual::{edge_jacobian, edge_residual, huber_cost, huber_weight};

/// How [`optimise`] runs (`configs/slam.toml`, section `[graph.optimiser]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimiserConfig {
    pub max_iterations: usize,
    /// Huber threshold on an edge's Mahalanobis error, in standard deviations.
    pub huber_threshold: f64,
    /// The first damping `λ` of `(H + λ diag H) δ = −g`.
    pub initial_lambda: f64,
    /// Stop when an accepted step lowers the cost by less than this share.
    pub min_relative_decrease: f64,
}

impl Default for OptimiserConfig {
    fn default() -> Self {
        Self {
            max_iterations: 20,
            huber_threshold: 3.0,
            initial_lambda: 1e-4,
            min_relative_decrease: 1e-6,
        }
    }
}

/// What one call of [`optimise`] did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Report {
    /// Linear systems solved (accepted and rejected steps).
    pub iterations: usize,
    pub accepted: usize,
    /// The robust cost before and after.
    pub initial_cost: f64,
    pub final_cost: f64,
}

/// The squared Mahalanobis error `rᵀ Ω r` of every edge at the graph's current poses.
#[must_use]
pub fn edge_chi2<G: Group<D>, const D: usize>(graph: &Graph<G, D>) -> Vec<f64> {
    graph
        .edges
        .iter()
        .map(|e| {
            let r = edge_residual(&graph.poses[e.from], &graph.poses[e.to], &e.from_to);
            r.dot(&(e.information * r))
        })
        .collect()
}

/// The Huber threshold for edge `e`: `threshold` where the kernel weighs it, none (least
/// squares: Huber's cost and weight with an infinite threshold) where it does not.
fn kernel_threshold<G, const D: usize>(e: &GraphEdge<G, D>, threshold: f64) -> f64 {
    if e.robust {
        threshold
    } else {
        f64::INFINITY
    }
}

fn robust_cost<G: Group<D>, const D: usize>(graph: &Graph<G, D>, threshold: f64) -> f64 {
    edge_chi2(graph)
        .into_iter()
        .zip(&graph.edges)
        .map(|(c, e)| huber_cost(c, kernel_threshold(e, threshold)))
        .sum()
}

/// The sparsity of the normal equations over the free nodes: `D × D` blocks, the lower
/// triangle only (faer reads one side).
struct Structure<const D: usize> {
    /// The free node of each variable block, and each node's block.
    block_of: Vec<Option<usize>>,
    blocks: usize,
    /// Offset into the value vector of each stored block `(row, col)`, `row ≥ col`.
    offsets: BTreeMap<(usize, usize), usize>,
    symbolic: SymbolicSparseColMat<usize>,
    argsort: faer::sparse::Argsort<usize>,
    llt: SymbolicLlt<usize>,
    values: usize,
}

/// The lower-triangle entries of block `(row, col)` of `D × D` blocks in a fixed order.
fn block_entries<const D: usize>(row: usize, col: usize) -> impl Iterator<Item = (usize, usize)> {
    (0..D).flat_map(move |i| {
        (0..D)
            .filter(move |&j| row != col || i >= j)
            .map(move |j| (D * row + i, D * col + j))
    })
}

impl<const D: usize> Structure<D> {
    fn new<G: Group<D>>(graph: &Graph<G, D>) -> Option<Self> {
        let mut block_of = vec![None; graph.poses.len()];
        let mut blocks = 0;
        for (node, fixed) in graph.fixed.iter().enumerate() {
            if !fixed {
                block_of[node] = Some(blocks);
                blocks += 1;
            }
        }
        if blocks == 0 {
            return None;
        }
        let mut keys: Vec<(usize, usize)> = (0..blocks).map(|b| (b, b)).collect();
        for e in &graph.edges {
            if let (Some(a), Some(b)) = (block_of[e.from], block_of[e.to]) {
                keys.push((a.max(b), a.min(b)));
            }
        }
        keys.sort_unstable();
        keys.dedup();
        let (mut offsets, mut pairs) = (BTreeMap::new(), Vec::new());
        for &(row, col) in &keys {
            offsets.insert((row, col), pairs.len());
            pairs.extend(block_entries::<D>(row, col).map(|(r, c)| Pair::new(r, c)));
        }
        let n = D * blocks;
        let (symbolic, argsort) = SymbolicSparseColMat::try_new_from_indices(n, n, &pairs).ok()?;
        let llt = SymbolicLlt::try_new(symbolic.as_ref(), Side::Lower).ok()?;
        Some(Self {
            block_of,
            blocks,
            offsets,
            symbolic,
            argsort,
            llt,
            values: pairs.len(),
        })
    }

    /// Adds `m` into block `(row, col)` of the value vector (`m` is that block as a dense
    /// matrix; for `row < col` its transpose is stored).
    fn add(&self, values: &mut [f64], row: usize, col: usize, m: &SMatrix<f64, D, D>) {
        let (r, c, m) = if row >= col {
            (row, col, *m)
        } else {
            (col, row, m.transpose())
        };
        let Some(&offset) = self.offsets.get(&(r, c)) else {
            return;
        };
        for (k, (i, j)) in block_entries::<D>(r, c).enumerate() {
            values[offset + k] += m[(i - D * r, j - D * c)];
        }
    }
}

/// The normal equations `H δ = −g` of the robust (IRLS) cost at the current poses: the value
/// vector of `H`'s lower triangle and `g`.
fn linearise<G: Group<D>, const D: usize>(
    graph: &Graph<G, D>,
    s: &Structure<D>,
    threshold: f64,
) -> (Vec<f64>, Vec<f64>) {
    let mut values = vec![0.0; s.values];
    let mut gradient = vec![0.0; D * s.blocks];
    for e in &graph.edges {
        let (ta, tb) = (&graph.poses[e.from], &graph.poses[e.to]);
        let r = edge_residual(ta, tb, &e.from_to);
        let omega_r = e.information * r;
        let w = huber_weight(r.dot(&omega_r), kernel_threshold(e, threshold));
        let jb = edge_jacobian(tb, &r);
        // ∂r/∂δ_a = −J_b: the a–a and b–b blocks get the same term, the a–b block its negative.
        let m = w * jb.transpose() * e.information * jb;
        let v = w * jb.transpose() * omega_r;
        let (a, b) = (s.block_of[e.from], s.block_of[e.to]);
        for (block, sign) in [(a, -1.0), (b, 1.0)] {
            if let Some(k) = block {
                s.add(&mut values, k, k, &m);
                for i in 0..D {
                    gradient[D * k + i] += sign * v[i];
                }
            }
        }
        if let (Some(a), Some(b)) = (a, b) {
            s.add(&mut values, a, b, &(-m));
        }
    }
    (values, gradient)
}

/// Solves `(H + λ diag H) δ = −g`; `None` when the damped system is not positive definite.
fn solve_damped<const D: usize>(
    s: &Structure<D>,
    values: &[f64],
    gradient: &[f64],
    lambda: f64,
) -> Option<Vec<f64>> {
    let mut damped = values.to_vec();
    for b in 0..s.blocks {
        let offset = s.offsets[&(b, b)];
        for (k, (i, j)) in block_entries::<D>(b, b).enumerate() {
            if i == j {
                // The floor keeps a node that no edge constrains from making H singular.
                damped[offset + k] += lambda * damped[offset + k] + 1e-12;
            }
        }
    }
    let h = SparseColMat::new_from_argsort(s.symbolic.clone(), &s.argsort, &damped).ok()?;
    let llt = Llt::try_new_with_symbolic(s.llt.clone(), h.as_ref(), Side::Lower).ok()?;
    let rhs = Mat::<f64>::from_fn(gradient.len(), 1, |i, _| -gradient[i]);
    let x = llt.solve(&rhs);
    let step: Vec<f64> = (0..gradient.len()).map(|i| x[(i, 0)]).collect();
    step.iter().all(|v| v.is_finite()).then_some(step)
}

/// Moves every free node by its block of `step`: `T ← exp(δ) · T`.
fn apply<G: Group<D>, const D: usize>(graph: &mut Graph<G, D>, s: &Structure<D>, step: &[f64]) {
    for (node, block) in s.block_of.iter().enumerate() {
        if let Some(k) = block {
            let delta = SVector::<f64, D>::from_column_slice(&step[D * k..D * k + D]);
            graph.poses[node] = G::exp(&delta).compose(&graph.poses[node]).renormalized();
        }
    }
}

/// Minimises the robust sum of the edges' Mahalanobis errors over the free nodes' poses by
/// Levenberg–Marquardt: a step that lowers the cost is kept and the damping shrinks; one that
/// does not is undone and the damping grows.
pub fn optimise<G: Group<D>, const D: usize>(
    graph: &mut Graph<G, D>,
    config: &OptimiserConfig,
) -> Report {
    let threshold = config.huber_threshold;
    let mut cost = robust_cost(graph, threshold);
    let mut report = Report {
        initial_cost: cost,
        final_cost: cost,
        ..Report::default()
    };
    let Some(structure) = Structure::new(graph).filter(|_| !graph.edges.is_empty()) else {
        return report;
    };
    let mut lambda = config.initial_lambda;
    let (mut values, mut gradient) = linearise(graph, &structure, threshold);
    while report.iterations < config.max_iterations && cost > 0.0 {
        report.iterations += 1;
        let Some(step) = solve_damped(&structure, &values, &gradient, lambda) else {
            lambda *= 10.0;
            continue;
        };
        let before = graph.poses.clone();
        apply(graph, &structure, &step);
        let new_cost = robust_cost(graph, threshold);
        if new_cost < cost {
            let decrease = (cost - new_cost) / cost;
            cost = new_cost;
            report.accepted += 1;
            lambda = (lambda / 3.0).max(1e-12);
            // Converged, or exactly consistent (a tree of edges fits them all).
            let largest = step.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            if decrease < config.min_relative_decrease || largest < 1e-12 {
                break;
            }
            (values, gradient) = linearise(graph, &structure, threshold);
        } else {
            graph.poses = before;
            lambda *= 4.0;
            if lambda > 1e12 {
                break;
            }
        }
    }
    report.final_cost = cost;
    report
}

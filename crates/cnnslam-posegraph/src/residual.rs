//! The error of one relative-pose edge and its derivatives (ALGORITHM.md §5).
//!
//! Poses (SE(3) or Sim(3), see [`Group`]) are `world_from_keyframe`, perturbed on the left as
//! everywhere in the workspace:
//! `T ← exp(δ) · T`. An edge from `a` to `b` measures `Z ≈ T_a⁻¹ T_b` (the pose of `b` in `a`'s
//! frame, what direct alignment of the two keyframes estimates).

use nalgebra::{SMatrix, SVector};

use crate::group::Group;

/// The edge error in the tangent space at the measurement:
///
/// ```text
/// r = log(Z⁻¹ · T_a⁻¹ · T_b)
/// ```
///
/// zero when the two poses agree with the measurement.
#[must_use]
pub fn edge_residual<G: Group<D>, const D: usize>(
    world_from_a: &G,
    world_from_b: &G,
    a_from_b: &G,
) -> SVector<f64, D> {
    a_from_b
        .inverse()
        .compose(&world_from_a.inverse())
        .compose(world_from_b)
        .log()
}

/// The Jacobian of [`edge_residual`] with respect to `δ_b` (left perturbation of `T_b`); the
/// Jacobian with respect to `δ_a` is its negative:
///
/// ```text
/// Z⁻¹ T_a⁻¹ exp(δ_b) T_b = E · exp(Ad(T_b⁻¹) δ_b),   E = Z⁻¹ T_a⁻¹ T_b = exp(r)
/// Z⁻¹ T_a⁻¹ exp(−δ_a) T_b = E · exp(−Ad(T_b⁻¹) δ_a)
/// log(exp(r) exp(ξ)) ≈ r + J_r⁻¹(r) ξ,   J_r⁻¹(r) ≈ I + ½ ad(r)
/// ∂r/∂δ_b = J_r⁻¹(r) Ad(T_b⁻¹),   ∂r/∂δ_a = −∂r/∂δ_b
/// ```
///
/// The first-order `J_r⁻¹` is exact at `r = 0`, where a converged graph's consistent edges are.
/// The same in SE(3) and Sim(3).
#[must_use]
pub fn edge_jacobian<G: Group<D>, const D: usize>(
    world_from_b: &G,
    residual: &SVector<f64, D>,
) -> SMatrix<f64, D, D> {
    (SMatrix::<f64, D, D>::identity() + G::ad(residual) * 0.5) * world_from_b.inverse().adjoint()
}

/// Huber's weight for an edge whose squared Mahalanobis error is `chi2`: 1 up to `threshold`
/// (in standard deviations), then `threshold / √chi2`, so a wrong edge pulls with a constant
/// force instead of one that grows with its error.
#[must_use]
pub fn huber_weight(chi2: f64, threshold: f64) -> f64 {
    let norm = chi2.sqrt();
    if norm <= threshold {
        1.0
    } else {
        threshold / norm
    }
}

/// Huber's cost for the same: `chi2` up to the threshold, `2 k √chi2 − k²` beyond.
#[must_use]
pub fn huber_cost(chi2: f64, threshold: f64) -> f64 {
    let norm = chi2.sqrt();
    if norm <= threshold {
        chi2
    } else {
        2.0 * threshold * norm - threshold * threshold
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cnnslam_core::sim3::{self, Sim3, Vector7};
    use cnnslam_core::{se3, Pose};
    use nalgebra::Vector6;

    fn pose(v: [f64; 6]) -> Pose {
        se3::exp(&Vector6::from_column_slice(&v))
    }

    #[test]
    fn residual_is_zero_for_a_consistent_edge() {
        let a = pose([0.3, -0.2, 1.0, 0.1, 0.4, -0.2]);
        let b = pose([-0.5, 0.7, 0.2, -0.3, 0.2, 0.6]);
        let z = a.inverse() * b;
        assert!(edge_residual(&a, &b, &z).norm() < 1e-12);
    }

    /// The analytic Jacobians against central differences of the residual: exact (to the
    /// differences' precision) at a consistent edge, off by O(|r|²) at one with error `r`.
    #[test]
    fn jacobians_match_numerical_derivatives() {
        let a = pose([0.3, -0.2, 1.0, 0.1, 0.4, -0.2]);
        let b = pose([-0.5, 0.7, 0.2, -0.3, 0.2, 0.6]);
        let off = pose([0.01, -0.02, 0.015, 0.01, -0.005, 0.02]);
        for (z, tolerance) in [
            (a.inverse() * b, 1e-6),
            (off.inverse() * a.inverse() * b, 2e-3),
        ] {
            let r = edge_residual(&a, &b, &z);
            let jb = edge_jacobian(&b, &r);
            let eps = 1e-6;
            for k in 0..6 {
                let mut d = Vector6::zeros();
                d[k] = eps;
                let (plus, minus) = (se3::exp(&d), se3::exp(&-d));
                let db = (edge_residual(&a, &(plus * b), &z) - edge_residual(&a, &(minus * b), &z))
                    / (2.0 * eps);
                let da = (edge_residual(&(plus * a), &b, &z) - edge_residual(&(minus * a), &b, &z))
                    / (2.0 * eps);
                assert!((db - jb.column(k)).norm() < tolerance, "b, {k}: {db:?}");
                assert!((da + jb.column(k)).norm() < tolerance, "a, {k}: {da:?}");
            }
        }
    }

    /// The same in Sim(3): an edge whose scales disagree as well.
    #[test]
    fn sim3_jacobians_match_numerical_derivatives() {
        let s = |v: [f64; 7]| sim3::exp(&Vector7::from_column_slice(&v));
        let a = s([0.3, -0.2, 1.0, 0.1, 0.4, -0.2, 0.2]);
        let b = s([-0.5, 0.7, 0.2, -0.3, 0.2, 0.6, -0.1]);
        let off = s([0.01, -0.02, 0.015, 0.01, -0.005, 0.02, 0.01]);
        for (z, tolerance) in [
            (a.inverse() * b, 1e-6),
            (off.inverse() * a.inverse() * b, 3e-3),
        ] {
            let r: Vector7 = edge_residual(&a, &b, &z);
            let jb = edge_jacobian(&b, &r);
            let eps = 1e-6;
            for k in 0..7 {
                let mut d = Vector7::zeros();
                d[k] = eps;
                let (plus, minus): (Sim3, Sim3) = (sim3::exp(&d), sim3::exp(&-d));
                let db = (edge_residual(&a, &(plus * b), &z) - edge_residual(&a, &(minus * b), &z))
                    / (2.0 * eps);
                let da = (edge_residual(&(plus * a), &b, &z) - edge_residual(&(minus * a), &b, &z))
                    / (2.0 * eps);
                assert!((db - jb.column(k)).norm() < tolerance, "b, {k}: {db:?}");
                assert!((da + jb.column(k)).norm() < tolerance, "a, {k}: {da:?}");
            }
        }
    }

    #[test]
    fn huber_is_quadratic_then_linear_and_continuous() {
        assert_eq!(huber_weight(4.0, 3.0), 1.0);
        assert!((huber_weight(36.0, 3.0) - 0.5).abs() < 1e-15);
        assert!((huber_cost(9.0, 3.0) - 9.0).abs() < 1e-12);
        assert!((huber_cost(9.0 + 1e-9, 3.0) - 9.0).abs() < 1e-8);
        assert!((huber_cost(36.0, 3.0) - 27.0).abs() < 1e-12);
    }
}

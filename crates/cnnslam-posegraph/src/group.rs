//! The Lie groups a graph's nodes live in: SE(3) for keyframes with metric depth, Sim(3) for
//! those whose depth scale drifts (the stereo-only baseline, as LSD-SLAM).

use cnnslam_core::sim3::{self, Sim3};
use cnnslam_core::{se3, Pose};
use nalgebra::{SMatrix, SVector, Vector6};

/// A matrix Lie group with `D` degrees of freedom, perturbed on the left: `T ← exp(δ) · T`.
pub trait Group<const D: usize>: Copy + std::fmt::Debug {
    fn identity() -> Self;
    fn inverse(&self) -> Self;
    /// `self · other`.
    fn compose(&self, other: &Self) -> Self;
    fn exp(xi: &SVector<f64, D>) -> Self;
    fn log(&self) -> SVector<f64, D>;
    /// `T exp(ξ) T⁻¹ = exp(Ad(T) ξ)`.
    fn adjoint(&self) -> SMatrix<f64, D, D>;
    /// The bracket of the Lie algebra as a matrix: `[ξ, η] = ad(ξ) η`.
    fn ad(xi: &SVector<f64, D>) -> SMatrix<f64, D, D>;
    /// Rounding errors of long compositions taken out.
    #[must_use]
    fn renormalized(self) -> Self;
}

impl Group<6> for Pose {
    fn identity() -> Self {
        Pose::identity()
    }
    fn inverse(&self) -> Self {
        Pose::inverse(self)
    }
    fn compose(&self, other: &Self) -> Self {
        self * other
    }
    fn exp(xi: &Vector6<f64>) -> Self {
        se3::exp(xi)
    }
    fn log(&self) -> Vector6<f64> {
        se3::log(self)
    }
    fn adjoint(&self) -> SMatrix<f64, 6, 6> {
        se3::adjoint(self)
    }
    fn ad(xi: &Vector6<f64>) -> SMatrix<f64, 6, 6> {
        se3::ad(xi)
    }
    fn renormalized(self) -> Self {
        se3::renormalized(self)
    }
}

impl Group<7> for Sim3 {
    fn identity() -> Self {
        Sim3::identity()
    }
    fn inverse(&self) -> Self {
        Sim3::inverse(self)
    }
    fn compose(&self, other: &Self) -> Self {
        *self * *other
    }
    fn exp(xi: &sim3::Vector7) -> Self {
        sim3::exp(xi)
    }
    fn log(&self) -> sim3::Vector7 {
        sim3::log(self)
    }
    fn adjoint(&self) -> sim3::Matrix7 {
        sim3::adjoint(self)
    }
    fn ad(xi: &sim3::Vector7) -> sim3::Matrix7 {
        sim3::ad(xi)
    }
    fn renormalized(self) -> Self {
        Sim3::renormalized(self)
    }
}

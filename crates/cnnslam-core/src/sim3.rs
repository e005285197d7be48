//! The Lie group Sim(3) of similarity transforms `x ↦ s R x + t`: a rigid motion with a
//! scale, what a keyframe pose is when depth has no metric scale (the stereo-only baseline,
//! LSD-SLAM's keyframe graph; ALGORITHM.md §5).
//!
//! Conventions as in [`crate::se3`]: a tangent vector is `ξ = [ρ; ω; σ]` (translation, rotation,
//! log-scale), perturbations are applied on the left (`S ← exp(ξ) · S`).
//!
//! ```text
//! ξ^ = [[[ω]× + σ I, ρ], [0, 0]]        exp(ξ) = (R = exp([ω]×), t = W ρ, s = e^σ)
//! W  = Σₙ ([ω]× + σ I)ⁿ / (n + 1)!      log(S) = [W⁻¹ t; log R; ln s]
//! Ad(S) = [[s R, [t]× R, −t], [0, R, 0], [0, 0, 1]]      S exp(ξ) S⁻¹ = exp(Ad(S) ξ)
//! ad(ξ) = [[[ω]× + σ I, [ρ]×, −ρ], [0, [ω]×, 0], [0, 0, 0]]   [ξ, η] = ad(ξ) η
//! ```
//!
//! `W` is the upper-right block of the exponential of `[[[ω]× + σ I, I], [0, 0]]` (nalgebra's
//! Padé matrix exponential), which has no special cases at small angles or scales.

use std::ops::Mul;

use nalgebra::{Matrix3, Matrix6, SMatrix, SVector, Translation3, UnitQuaternion, Vector3};

use crate::se3::hat;
use crate::Pose;

/// A Sim(3) tangent vector `[ρ; ω; σ]`.
pub type Vector7 = SVector<f64, 7>;
/// A 7 × 7 matrix on Sim(3)'s tangent space.
pub type Matrix7 = SMatrix<f64, 7, 7>;

/// A similarity transform: `rigid` (rotation `R`, translation `t`) and `scale` `s > 0`,
/// acting as `x ↦ s R x + t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sim3 {
    pub rigid: Pose,
    pub scale: f64,
}

impl Sim3 {
    #[must_use]
    pub fn identity() -> Self {
        Self::new(Pose::identity(), 1.0)
    }

    #[must_use]
    pub fn new(rigid: Pose, scale: f64) -> Self {
        Self { rigid, scale }
    }

    /// A rigid motion as a similarity of scale 1.
    #[must_use]
    pub fn from_pose(rigid: Pose) -> Self {
        Self::new(rigid, 1.0)
    }

    #[must_use]
    pub fn inverse(&self) -> Self {
        let r_inv = self.rigid.rotation.inverse();
        let t = -(r_inv * self.rigid.translation.vector) / self.scale;
        Self::new(
            Pose::from_parts(Translation3::from(t), r_inv),
            1.0 / self.scale,
        )
    }

    #[must_use]
    pub fn transform_point(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.scale * (self.rigid.rotation * x) + self.rigid.translation.vector
    }

    /// The camera pose `self ∘ pose` as a rigid motion: a camera placed at `pose` in a frame
    /// whose units are `scale` times the world's (`world_from_keyframe ∘ keyframe_from_frame`
    /// with the keyframe's depth in its own units). Its scale is dropped: a camera has none.
    #[must_use]
    pub fn place(&self, pose: &Pose) -> Pose {
        crate::se3::renormalized((*self * Self::from_pose(*pose)).rigid)
    }

    /// With the quaternion scaled back to unit norm (see [`crate::se3::renormalized`]).
    #[must_use]
    pub fn renormalized(self) -> Self {
        Self::new(crate::se3::renormalized(self.rigid), self.scale)
    }
}

impl Mul for Sim3 {
    type Output = Self;

    /// `(a ∘ b)(x) = a(b(x))`.
    fn mul(self, b: Self) -> Self {
        let translation = self.scale * (self.rigid.rotation * b.rigid.translation.vector)
            + self.rigid.translation.vector;
        Self::new(
            Pose::from_parts(
                Translation3::from(translation),
                self.rigid.rotation * b.rigid.rotation,
            ),
            self.scale * b.scale,
        )
    }
}

/// `W(ω, σ)` of the module docs: the upper-right block of `exp([[[ω]× + σ I, I], [0, 0]])`.
fn w_matrix(omega: &Vector3<f64>, sigma: f64) -> Matrix3<f64> {
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(hat(omega) + Matrix3::identity() * sigma));
    m.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&Matrix3::identity());
    m.exp().fixed_view::<3, 3>(0, 3).into_owned()
}

/// `exp(ξ)` for `ξ = [ρ; ω; σ]`.
#[must_use]
pub fn exp(xi: &Vector7) -> Sim3 {
    let rho = Vector3::new(xi[0], xi[1], xi[2]);
    let omega = Vector3::new(xi[3], xi[4], xi[5]);
    let sigma = xi[6];
    Sim3::new(
        Pose::from_parts(
            Translation3::from(w_matrix(&omega, sigma) * rho),
            UnitQuaternion::from_scaled_axis(omega),
        ),
        sigma.exp(),
    )
}

/// `log(S)` as `[ρ; ω; σ]`, with the rotation angle in `[0, π]`.
#[must_use]
pub fn log(s: &Sim3) -> Vector7 {
    let omega = s.rigid.rotation.scaled_axis();
    let sigma = s.scale.ln();
    let t = s.rigid.translation.vector;
    // W is invertible for every rotation angle below 2π.
    let rho = w_matrix(&omega, sigma)
        .lu()
        .solve(&t)
        .unwrap_or_else(Vector3::zeros);
    Vector7::from_column_slice(&[rho.x, rho.y, rho.z, omega.x, omega.y, omega.z, sigma])
}

/// The adjoint `Ad(S)`: `S exp(ξ) S⁻¹ = exp(Ad(S) ξ)`.
#[must_use]
pub fn adjoint(s: &Sim3) -> Matrix7 {
    let r = s.rigid.rotation.to_rotation_matrix().into_inner();
    let t = s.rigid.translation.vector;
    let mut a = Matrix7::zeros();
    a.fixed_view_mut::<3, 3>(0, 0).copy_from(&(r * s.scale));
    a.fixed_view_mut::<3, 3>(0, 3).copy_from(&(hat(&t) * r));
    a.fixed_view_mut::<3, 1>(0, 6).copy_from(&(-t));
    a.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
    a[(6, 6)] = 1.0;
    a
}

/// The adjoint of the Lie algebra: `[ξ, η] = ad(ξ) η`.
#[must_use]
pub fn ad(xi: &Vector7) -> Matrix7 {
    let rho = Vector3::new(xi[0], xi[1], xi[2]);
    let omega = hat(&Vector3::new(xi[3], xi[4], xi[5]));
    let mut m = Matrix7::zeros();
    m.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(omega + Matrix3::identity() * xi[6]));
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(&hat(&rho));
    m.fixed_view_mut::<3, 1>(0, 6).copy_from(&(-rho));
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&omega);
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix4;

    fn cases() -> Vec<Vector7> {
        [
            [0.0; 7],
            [0.1, -0.2, 0.3, 0.0, 0.0, 0.0, 0.0],
            [0.1, -0.2, 0.3, 0.0, 0.0, 0.0, 0.4],
            [0.5, 0.1, -0.4, 0.2, -0.3, 0.4, -0.2],
            [-1.0, 2.0, 0.5, 1e-7, -2e-7, 3e-8, 1e-9],
            [0.0, 0.0, 1.0, 0.0, 3.0, 0.0, 0.7],
            [0.3, 0.3, 0.3, 2.0, -1.0, 0.5, -1.1],
        ]
        .iter()
        .map(|v| Vector7::from_column_slice(v))
        .collect()
    }

    fn matrix(s: &Sim3) -> Matrix4<f64> {
        let mut m = s.rigid.to_homogeneous();
        let scaled = m.fixed_view::<3, 3>(0, 0) * s.scale;
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&scaled);
        m
    }

    fn twist(xi: &Vector7) -> Matrix4<f64> {
        let mut m = Matrix4::zeros();
        m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(hat(&Vector3::new(xi[3], xi[4], xi[5])) + Matrix3::identity() * xi[6]));
        for k in 0..3 {
            m[(k, 3)] = xi[k];
        }
        m
    }

    #[test]
    fn exp_matches_a_long_taylor_series_and_log_inverts_it() {
        for xi in cases() {
            let (mut term, mut sum) = (Matrix4::identity(), Matrix4::identity());
            for k in 1..60 {
                term = term * twist(&xi) / f64::from(k);
                sum += term;
            }
            assert!((matrix(&exp(&xi)) - sum).norm() < 1e-10, "{xi:?}");
            let back = log(&exp(&xi));
            assert!((back - xi).norm() < 1e-10, "{xi:?} -> {back:?}");
        }
    }

    #[test]
    fn composition_and_inverse_are_those_of_the_4x4_matrices() {
        let (a, b) = (exp(&cases()[3]), exp(&cases()[6]));
        assert!((matrix(&(a * b)) - matrix(&a) * matrix(&b)).norm() < 1e-12);
        assert!((matrix(&(a * a.inverse())) - Matrix4::identity()).norm() < 1e-12);
        let x = Vector3::new(0.3, -1.0, 2.0);
        let h = matrix(&a) * x.push(1.0);
        assert!((a.transform_point(&x) - h.xyz()).norm() < 1e-12);
    }

    #[test]
    fn adjoint_moves_perturbations_across_a_transform() {
        let s = exp(&cases()[6]);
        for xi in cases() {
            let lhs = s * exp(&xi) * s.inverse();
            let rhs = exp(&(adjoint(&s) * xi));
            assert!((matrix(&lhs) - matrix(&rhs)).norm() < 1e-10, "{xi:?}");
        }
    }

    #[test]
    fn ad_is_the_matrix_commutator() {
        let (xi, eta) = (cases()[3], cases()[6]);
        let commutator = twist(&xi) * twist(&eta) - twist(&eta) * twist(&xi);
        assert!((twist(&(ad(&xi) * eta)) - commutator).norm() < 1e-12);
    }

    #[test]
    fn a_scale_one_similarity_is_its_rigid_motion() {
        let xi = cases()[3];
        let mut rigid_xi = nalgebra::Vector6::zeros();
        rigid_xi.copy_from(&xi.fixed_rows::<6>(0));
        let pose = crate::se3::exp(&rigid_xi);
        let s = Sim3::from_pose(pose);
        assert!((log(&s).fixed_rows::<6>(0) - crate::se3::log(&pose)).norm() < 1e-12);
        assert!(log(&s)[6].abs() < 1e-15);
        let moved = Sim3::new(Pose::identity(), 2.0).place(&pose);
        assert!((moved.translation.vector - 2.0 * pose.translation.vector).norm() < 1e-12);
        assert!(moved.rotation.angle_to(&pose.rotation) < 1e-12);
    }
}

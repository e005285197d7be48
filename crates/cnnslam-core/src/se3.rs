//! The Lie group SE(3) of rigid motions: exponential and logarithm maps and the adjoint, on
//! nalgebra's [`Isometry3`](nalgebra::Isometry3) (here [`Pose`]).
//!
//! Conventions: a tangent vector is `ξ = [ρ; ω]` — translation part first, then rotation
//! (radians, axis-angle). Perturbations are applied on the left: `T ← exp(ξ) · T`.
//!
//! ```text
//! exp([ρ; ω]) = (R, V ρ)   with  R = exp([ω]×),  θ = |ω|,
//!   V = I + (1 − cos θ)/θ² [ω]× + (θ − sin θ)/θ³ [ω]×²
//! log(R, t) = [V⁻¹ t; ω]   with  ω = log(R),
//!   V⁻¹ = I − ½ [ω]× + (1/θ²) (1 − θ sin θ / (2 (1 − cos θ))) [ω]×²
//! Ad(T) = [[R, [t]× R], [0, R]]   so that  T exp(ξ) T⁻¹ = exp(Ad(T) ξ)
//! ad([ρ; ω]) = [[[ω]×, [ρ]×], [0, [ω]×]]   so that  [ξ, η] = ad(ξ) η
//! ```
//!
//! Below θ = 1e-5 the Taylor series are used (the closed forms lose all precision there).

use nalgebra::{Matrix3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6};

use crate::Pose;

/// Below this rotation angle the series expansions are used.
const SMALL_ANGLE: f64 = 1e-5;

/// The skew-symmetric matrix `[v]×` with `[v]× w = v × w`.
#[must_use]
pub fn hat(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The left Jacobian of SO(3), `V` above.
fn left_jacobian(omega: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = omega.norm_squared();
    let w = hat(omega);
    let (a, b) = if theta2.sqrt() < SMALL_ANGLE {
        (0.5 - theta2 / 24.0, 1.0 / 6.0 - theta2 / 120.0)
    } else {
        let theta = theta2.sqrt();
        (
            (1.0 - theta.cos()) / theta2,
            (theta - theta.sin()) / (theta2 * theta),
        )
    };
    Matrix3::identity() + w * a + w * w * b
}

/// `V⁻¹` above.
fn left_jacobian_inverse(omega: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = omega.norm_squared();
    let w = hat(omega);
    let c = if theta2.sqrt() < SMALL_ANGLE {
        1.0 / 12.0 + theta2 / 720.0
    } else {
        let theta = theta2.sqrt();
        (1.0 - theta * theta.sin() / (2.0 * (1.0 - theta.cos()))) / theta2
    };
    Matrix3::identity() - w * 0.5 + w * w * c
}

/// `exp(ξ)` for `ξ = [ρ; ω]`.
#[must_use]
pub fn exp(xi: &Vector6<f64>) -> Pose {
    let rho = Vector3::new(xi[0], xi[1], xi[2]);
    let omega = Vector3::new(xi[3], xi[4], xi[5]);
    Pose::from_parts(
        Translation3::from(left_jacobian(&omega) * rho),
        UnitQuaternion::from_scaled_axis(omega),
    )
}

/// `log(T)` as `[ρ; ω]`, with the rotation angle in `[0, π]`.
#[must_use]
pub fn log(pose: &Pose) -> Vector6<f64> {
    let omega = pose.rotation.scaled_axis();
    let rho = left_jacobian_inverse(&omega) * pose.translation.vector;
    Vector6::new(rho.x, rho.y, rho.z, omega.x, omega.y, omega.z)
}

/// `pose`'s rotation matrix and translation in the f32 that per-pixel loops compute in.
#[must_use]
#[expect(clippy::cast_possible_truncation)]
pub fn to_f32(pose: &Pose) -> (Matrix3<f32>, Vector3<f32>) {
    (
        pose.rotation
            .to_rotation_matrix()
            .into_inner()
            .map(|v| v as f32),
        pose.translation.vector.map(|v| v as f32),
    )
}

/// `pose` with its quaternion scaled back to unit norm. Composing poses multiplies the
/// quaternions' rounding errors; a chain such as `b · (a⁻¹ · b)` repeated every frame makes them
/// grow geometrically (seen: norm 11 after 40 frames), so every long-lived composition ends here.
#[must_use]
pub fn renormalized(mut pose: Pose) -> Pose {
    pose.rotation.renormalize();
    pose
}

/// The adjoint `Ad(T)`, mapping tangent vectors at the identity through conjugation by `T`.
#[must_use]
pub fn adjoint(pose: &Pose) -> Matrix6<f64> {
    let r = pose.rotation.to_rotation_matrix().into_inner();
    let tr = hat(&pose.translation.vector) * r;
    let mut ad = Matrix6::zeros();
    ad.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    ad.fixed_view_mut::<3, 3>(0, 3).copy_from(&tr);
    ad.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
    ad
}

/// The adjoint of the Lie algebra, `ad([ρ; ω]) = [[ω×, ρ×], [0, ω×]]`: the matrix of the
/// bracket, `[ξ, η] = ad(ξ) η`.
#[must_use]
pub fn ad(xi: &Vector6<f64>) -> Matrix6<f64> {
    let rho = hat(&Vector3::new(xi[0], xi[1], xi[2]));
    let omega = hat(&Vector3::new(xi[3], xi[4], xi[5]));
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&omega);
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(&rho);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&omega);
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cases() -> Vec<Vector6<f64>> {
        vec![
            Vector6::zeros(),
            Vector6::new(0.1, -0.2, 0.3, 0.0, 0.0, 0.0),
            Vector6::new(0.5, 0.1, -0.4, 0.2, -0.3, 0.4),
            Vector6::new(-1.0, 2.0, 0.5, 1e-7, -2e-7, 3e-8),
            Vector6::new(0.0, 0.0, 1.0, 0.0, 3.0, 0.0),
            Vector6::new(0.3, 0.3, 0.3, 2.0, -1.0, 0.5),
        ]
    }

    #[test]
    fn log_inverts_exp_including_tiny_angles() {
        for xi in cases() {
            let back = log(&exp(&xi));
            assert!((back - xi).norm() < 1e-10, "{xi:?} -> {back:?}");
        }
    }

    #[test]
    fn exp_matches_the_matrix_exponential() {
        // exp of the 4×4 twist matrix by a long Taylor series.
        for xi in cases() {
            let mut m = nalgebra::Matrix4::<f64>::zeros();
            m.fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&hat(&Vector3::new(xi[3], xi[4], xi[5])));
            m[(0, 3)] = xi[0];
            m[(1, 3)] = xi[1];
            m[(2, 3)] = xi[2];
            let (mut term, mut sum) =
                (nalgebra::Matrix4::identity(), nalgebra::Matrix4::identity());
            for k in 1..40 {
                term = term * m / f64::from(k);
                sum += term;
            }
            let t = exp(&xi).to_homogeneous();
            assert!((t - sum).norm() < 1e-10, "{xi:?}");
        }
    }

    #[test]
    fn renormalization_stops_drift_of_the_quaternion_norm() {
        let step = exp(&Vector6::new(0.01, 0.0, 0.02, 0.001, 0.01, -0.002));
        let (mut a, mut b) = (Pose::identity(), step);
        for _ in 0..200 {
            let next = renormalized(b * (a.inverse() * b));
            (a, b) = (b, next);
        }
        assert!((b.rotation.quaternion().norm() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn adjoint_moves_perturbations_across_a_pose() {
        let pose = exp(&Vector6::new(0.3, -0.7, 1.1, 0.4, 0.2, -0.9));
        for xi in cases() {
            let lhs = pose * exp(&xi) * pose.inverse();
            let rhs = exp(&(adjoint(&pose) * xi));
            assert!((lhs.to_homogeneous() - rhs.to_homogeneous()).norm() < 1e-10);
        }
    }

    #[test]
    fn left_jacobian_is_the_derivative_of_exp() {
        // d/dε exp(ξ + ε e_k) exp(ξ)⁻¹ at ε = 0 equals the k-th column of the SE(3) left Jacobian;
        // its rotation block is the SO(3) left Jacobian V.
        let omega = Vector3::new(0.4, -0.3, 0.8);
        let v = left_jacobian(&omega);
        let eps = 1e-6;
        for k in 0..3 {
            let mut d = omega;
            d[k] += eps;
            let delta = (UnitQuaternion::from_scaled_axis(d)
                * UnitQuaternion::from_scaled_axis(omega).inverse())
            .scaled_axis()
                / eps;
            assert!((delta - v.column(k)).norm() < 1e-5, "column {k}");
        }
        assert!((left_jacobian_inverse(&omega) * v - Matrix3::identity()).norm() < 1e-12);
    }

    #[test]
    fn ad_is_the_bracket_of_exp() {
        // exp(ξ) exp(η) exp(−ξ) exp(−η) ≈ exp([ξ, η]) to second order.
        let xi = Vector6::new(1e-3, -2e-3, 0.5e-3, 2e-3, 1e-3, -1e-3);
        let eta = Vector6::new(-1e-3, 0.5e-3, 2e-3, -0.5e-3, 2e-3, 1e-3);
        let commutator = exp(&xi) * exp(&eta) * exp(&-xi) * exp(&-eta);
        let bracket = ad(&xi) * eta;
        assert!((log(&commutator) - bracket).norm() < 1e-8);
    }
}

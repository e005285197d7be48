//! Least-squares similarity alignment of two point sets (Umeyama 1991; Horn 1987 without
//! scale), as the TUM `evaluate_ate.py` and evo's `umeyama_alignment` compute it.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// How the estimate is aligned to the ground truth before errors are measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Alignment {
    /// Compare as they are.
    None,
    /// Rotation and translation (the honest figure for metric-scale SLAM).
    Se3,
    /// Rotation, translation and scale (for monocular methods without metric scale).
    Sim3,
}

/// `p ↦ s · R p + t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sim3 {
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
    pub scale: f64,
}

impl Sim3 {
    pub const IDENTITY: Self = Self {
        rotation: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        translation: Vector3::new(0.0, 0.0, 0.0),
        scale: 1.0,
    };

    #[must_use]
    pub fn apply(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p * self.scale + self.translation
    }
}

/// The similarity `(s, R, t)` minimising `Σ ‖y_i − (s R x_i + t)‖²` (Umeyama, PAMI 1991,
/// eqs. 40–42):
///
/// ```text
/// μx, μy = means;  σx² = (1/n) Σ ‖x_i − μx‖²;  Σxy = (1/n) Σ (y_i − μy)(x_i − μx)ᵀ = U D Vᵀ
/// S = diag(1, 1, det(U)·det(V) < 0 ? −1 : 1)
/// R = U S Vᵀ;  s = tr(D S) / σx² (or 1 without scale);  t = μy − s R μx
/// ```
///
/// `None` if fewer than 3 points or the `x` points coincide.
#[must_use]
pub fn umeyama(x: &[Vector3<f64>], y: &[Vector3<f64>], with_scale: bool) -> Option<Sim3> {
    if x.len() != y.len() || x.len() < 3 {
        return None;
    }
    #[expect(clippy::cast_precision_loss)]
    let n = x.len() as f64;
    let mean_x = x.iter().sum::<Vector3<f64>>() / n;
    let mean_y = y.iter().sum::<Vector3<f64>>() / n;
    let sigma_x = x.iter().map(|p| (p - mean_x).norm_squared()).sum::<f64>() / n;
    if sigma_x <= f64::EPSILON * mean_x.norm_squared().max(1.0) {
        return None;
    }
    let cov = x
        .iter()
        .zip(y)
        .map(|(p, q)| (q - mean_y) * (p - mean_x).transpose())
        .sum::<Matrix3<f64>>()
        / n;
    let svd = cov.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let mut s = Matrix3::identity();
    if u.determinant() * v_t.determinant() < 0.0 {
        s[(2, 2)] = -1.0;
    }
    let rotation = u * s * v_t;
    let scale = if with_scale {
        (Matrix3::from_diagonal(&svd.singular_values) * s).trace() / sigma_x
    } else {
        1.0
    };
    Some(Sim3 {
        rotation,
        translation: mean_y - rotation * mean_x * scale,
        scale,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    fn points() -> Vec<Vector3<f64>> {
        (0..40)
            .map(|i| {
                let t = f64::from(i) * 0.3;
                Vector3::new(t.sin() * 2.0, (t * 0.7).cos(), 0.1 * t)
            })
            .collect()
    }

    #[test]
    fn recovers_a_known_similarity_exactly() {
        let r = Rotation3::from_euler_angles(0.3, -1.1, 2.4).into_inner();
        let (t, s) = (Vector3::new(1.0, -2.0, 0.5), 0.37);
        let x = points();
        let y: Vec<_> = x.iter().map(|p| r * p * s + t).collect();
        let sim = umeyama(&x, &y, true).expect("aligned");
        assert!(
            (sim.rotation - r).norm() < 1e-10
                && (sim.translation - t).norm() < 1e-10
                && (sim.scale - s).abs() < 1e-12
        );
        let se3 =
            umeyama(&x, &x.iter().map(|p| r * p + t).collect::<Vec<_>>(), false).expect("aligned");
        assert!(
            (se3.rotation - r).norm() < 1e-10
                && (se3.translation - t).norm() < 1e-10
                && se3.scale == 1.0
        );
    }

    #[test]
    fn a_reflection_is_never_returned() {
        // y is a mirror image of x: the best proper rotation has det +1.
        let x = points();
        let y: Vec<_> = x.iter().map(|p| Vector3::new(-p.x, p.y, p.z)).collect();
        let sim = umeyama(&x, &y, true).expect("aligned");
        assert!((sim.rotation.determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn noise_and_degenerate_input() {
        let r = Rotation3::from_euler_angles(0.1, 0.2, 0.3).into_inner();
        let x = points();
        // Deterministic zero-mean "noise" of ±1 mm.
        let y: Vec<_> = x
            .iter()
            .enumerate()
            .map(|(i, p)| r * p + Vector3::repeat(if i % 2 == 0 { 1e-3 } else { -1e-3 }))
            .collect();
        let sim = umeyama(&x, &y, false).expect("aligned");
        assert!((sim.rotation - r).norm() < 1e-3);
        assert!(umeyama(&x[..2], &y[..2], false).is_none());
        assert!(umeyama(&[Vector3::zeros(); 5], &y[..5], true).is_none());
    }
}

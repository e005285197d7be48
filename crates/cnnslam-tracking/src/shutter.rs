//! How a rolling-shutter camera moved while its rows were read out (Kim, Cadena and Reid,
//! "Direct semi-dense SLAM for rolling shutter cameras", ICRA 2016): each row was exposed at
//! its own time, so each row's pixels were seen from their own pose. A frame's timestamp is its
//! middle row's.

use nalgebra::{Vector3, Vector6};

/// A camera's readout time and its velocity meanwhile.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShutterMotion {
    /// Time from the first row's exposure to the last row's (0: a global shutter).
    pub readout_secs: f64,
    /// Body twist per second `[v; ω]`: `world_from_camera(t) = world_from_camera(0) · exp(ξ t)`.
    pub velocity: Vector6<f64>,
}

/// When row `row` (fractional) of an image `rows` high was exposed, relative to its timestamp
/// (top row first; the renderer's `Shutter` convention):
///
/// ```text
/// τ(y) = (y / (rows − 1) − ½) · readout
/// ```
#[must_use]
pub fn row_time(readout_secs: f64, row: f64, rows: usize) -> f64 {
    if rows < 2 {
        return 0.0;
    }
    #[expect(clippy::cast_precision_loss)]
    let share = row / (rows - 1) as f64;
    (share - 0.5) * readout_secs
}

impl ShutterMotion {
    /// `exp(ξ τ) · p` to first order, `p + τ (v + ω × p)`: a point seen by the camera at time
    /// `τ` in the camera's coordinates at its timestamp (`τ ω` is a few milliradians).
    #[must_use]
    pub fn shift_to_timestamp(&self, point: &Vector3<f64>, tau: f64) -> Vector3<f64> {
        let v = Vector3::new(self.velocity[0], self.velocity[1], self.velocity[2]);
        let w = Vector3::new(self.velocity[3], self.velocity[4], self.velocity[5]);
        point + (v + w.cross(point)) * tau
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cnnslam_core::se3;

    #[test]
    fn rows_are_timed_from_the_middle_row() {
        assert!((row_time(0.03, 0.0, 101) + 0.015).abs() < 1e-12);
        assert!(row_time(0.03, 50.0, 101).abs() < 1e-12);
        assert!((row_time(0.03, 100.0, 101) - 0.015).abs() < 1e-12);
        assert_eq!(row_time(0.03, 3.0, 1), 0.0);
    }

    #[test]
    fn first_order_motion_matches_the_exponential() {
        let m = ShutterMotion {
            readout_secs: 0.03,
            velocity: Vector6::new(0.3, -0.1, 0.2, 0.5, -0.8, 0.4),
        };
        let p = Vector3::new(0.4, -0.3, 2.0);
        let tau = 0.015;
        let exact = se3::exp(&(m.velocity * tau)) * nalgebra::Point3::from(p);
        let error = (m.shift_to_timestamp(&p, tau) - exact.coords).norm();
        // Second order in τω: (0.015 · 1)² · 2 m ≈ 0.5 mm at most.
        assert!(error < 5e-4, "{error}");
    }
}

//! How a rolling-shutter camera moved while its rows were read out (Kim, Cadena and Reid,
//! "Direct semi-dense SLAM for rolling shutter cameras", ICRA 2016): each row was exposed at
//! its own time, so each row's pixels were seen from their own pose. A frame's timestamp is its
//! middle row's.

use cnnslam_core::{se3, Pose};
use nalgebra::{Vector3, Vector6};

/// A camera's readout time and its velocity meanwhile.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShutterMotion {
    /// Time from the first row's exposure to the last row's (0: a global shutter).
    pub readout_secs: f64,
    pub velocity: Velocity,
}

/// A camera's velocity as a body twist per second `[v; ω]`: `world_from_camera(t) =
/// world_from_camera(0) · exp(ξ t)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Velocity {
    /// Known beforehand (a keyframe's; a frame's once its pose is settled).
    Known(Vector6<f64>),
    /// That of the pose being estimated: the motion to it from an earlier pose of the same
    /// camera, `earlier_from_keyframe`, taken `seconds` before ([`velocity_since`]). A
    /// velocity predicted from the frames before lags a camera that turns back and forth
    /// within a second (fr1/rpy), and moves the rows by the wrong amount.
    Since {
        earlier_from_keyframe: Pose,
        seconds: f64,
    },
}

/// The body twist per second that carries a camera from `earlier_from_keyframe` to
/// `frame_from_keyframe` in `seconds` (both relative to the same keyframe):
///
/// ```text
/// ξ = log(T_earlier,k · T_frame,k⁻¹) / Δt
/// ```
///
/// zero if no time passed.
#[must_use]
pub fn velocity_since(
    earlier_from_keyframe: &Pose,
    frame_from_keyframe: &Pose,
    seconds: f64,
) -> Vector6<f64> {
    if seconds > 0.0 {
        se3::log(&(earlier_from_keyframe * frame_from_keyframe.inverse())) / seconds
    } else {
        Vector6::zeros()
    }
}

impl Velocity {
    /// The velocity of a camera at `frame_from_keyframe`.
    #[must_use]
    pub fn at(&self, frame_from_keyframe: &Pose) -> Vector6<f64> {
        match self {
            Self::Known(v) => *v,
            Self::Since {
                earlier_from_keyframe,
                seconds,
            } => velocity_since(earlier_from_keyframe, frame_from_keyframe, *seconds),
        }
    }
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

/// `exp(ξ τ) · p` to first order, `p + τ (v + ω × p)`: a point seen by a camera moving at
/// `velocity` at time `τ`, in the camera's coordinates at its timestamp (`τ ω` is a few
/// milliradians).
#[must_use]
pub fn shift_to_timestamp(point: &Vector3<f64>, velocity: &Vector6<f64>, tau: f64) -> Vector3<f64> {
    let v = Vector3::new(velocity[0], velocity[1], velocity[2]);
    let w = Vector3::new(velocity[3], velocity[4], velocity[5]);
    point + (v + w.cross(point)) * tau
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_timed_from_the_middle_row() {
        assert!((row_time(0.03, 0.0, 101) + 0.015).abs() < 1e-12);
        assert!(row_time(0.03, 50.0, 101).abs() < 1e-12);
        assert!((row_time(0.03, 100.0, 101) - 0.015).abs() < 1e-12);
        assert_eq!(row_time(0.03, 3.0, 1), 0.0);
    }

    #[test]
    fn first_order_motion_matches_the_exponential() {
        let velocity = Vector6::new(0.3, -0.1, 0.2, 0.5, -0.8, 0.4);
        let p = Vector3::new(0.4, -0.3, 2.0);
        let tau = 0.015;
        let exact = se3::exp(&(velocity * tau)) * nalgebra::Point3::from(p);
        let error = (shift_to_timestamp(&p, &velocity, tau) - exact.coords).norm();
        // Second order in τω: (0.015 · 1)² · 2 m ≈ 0.5 mm at most.
        assert!(error < 5e-4, "{error}");
    }

    #[test]
    fn the_velocity_since_an_earlier_pose_is_that_of_the_estimate() {
        let velocity = Vector6::new(0.2, 0.0, -0.1, 0.4, 1.2, -0.3);
        let keyframe_from_earlier = se3::exp(&Vector6::new(0.1, 0.0, 0.05, 0.0, 0.2, 0.0));
        let earlier_from_keyframe = keyframe_from_earlier.inverse();
        // The camera moved on from the earlier pose at `velocity` for 40 ms.
        let frame_from_keyframe = (keyframe_from_earlier * se3::exp(&(velocity * 0.04))).inverse();
        let since = Velocity::Since {
            earlier_from_keyframe,
            seconds: 0.04,
        };
        assert!((since.at(&frame_from_keyframe) - velocity).norm() < 1e-9);
        // Another estimate, another velocity; a known one stays.
        assert!((since.at(&earlier_from_keyframe)).norm() < 1e-12);
        assert_eq!(
            Velocity::Known(velocity).at(&earlier_from_keyframe),
            velocity
        );
        assert_eq!(
            velocity_since(&earlier_from_keyframe, &frame_from_keyframe, 0.0),
            Vector6::zeros()
        );
    }
}

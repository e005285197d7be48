//! The constant-velocity motion model that gives the tracker its initial guess.

use cnnslam_core::{se3, se3::renormalized, Pose};
use cnnslam_tracking::{ShutterMotion, TrackerConfig, Velocity};
use nalgebra::Vector6;

/// How an image's rows moved for the tracker, with the camera's `velocity` then (zero while
/// unknown), if the camera has a rolling shutter and `[tracker] rolling_shutter` is on: the
/// frames' (from the prediction) and the keyframes' (unrolled once) alike.
#[must_use]
pub fn tracking_shutter(
    config: &TrackerConfig,
    readout_secs: f64,
    velocity: Option<Vector6<f64>>,
) -> Option<ShutterMotion> {
    (config.rolling_shutter && readout_secs > 0.0).then(|| ShutterMotion {
        readout_secs,
        velocity: Velocity::Known(velocity.unwrap_or_else(Vector6::zeros)),
    })
}

/// Remembers the last two trusted camera poses (of frames that passed the tracker's checks) and
/// the timestamps of their frames.
#[derive(Clone, Debug, Default)]
pub struct MotionModel {
    last: Option<(f64, Pose)>,
    before_last: Option<(f64, Pose)>,
}

impl MotionModel {
    /// The last trusted camera pose, `world_from_camera`.
    #[must_use]
    pub fn last(&self) -> Option<Pose> {
        self.last.map(|(_, pose)| pose)
    }

    /// The predicted `world_from_camera` at `time`: the last trusted pose moved on at the
    /// velocity between the last two, `T = T_b · exp(log(T_a⁻¹ · T_b) · (t − t_b) / (t_b − t_a))`;
    /// the last pose when only one is known. Untrusted frames are skipped rather than taken as
    /// poses: a frame held at the last good pose made the next motion look like none and the one
    /// after it like two frames' worth, so that every other frame started from a wrong guess
    /// (`--no-refine` on `living0`: 109 of 300 frames failed). Timestamps rather than frame counts,
    /// as real cameras drop frames.
    #[must_use]
    pub fn predict(&self, time: f64) -> Option<Pose> {
        match (self.before_last, self.last) {
            (Some((ta, a)), Some((tb, b))) if tb > ta => {
                let ratio = (time - tb).max(0.0) / (tb - ta);
                let step = se3::log(&(a.inverse() * b)) * ratio;
                Some(renormalized(b * se3::exp(&step)))
            }
            (_, Some((_, b))) => Some(b),
            _ => None,
        }
    }

    /// The camera's velocity at the last trusted pose, as a body twist per second `[v; ω]`
    /// (`T(t) = T_b · exp(ξ (t − t_b))`): the motion between the last two trusted poses over
    /// their time apart; none when fewer are known.
    #[must_use]
    pub fn velocity(&self) -> Option<Vector6<f64>> {
        match (self.before_last, self.last) {
            (Some((ta, a)), Some((tb, b))) if tb > ta => {
                Some(se3::log(&(a.inverse() * b)) / (tb - ta))
            }
            _ => None,
        }
    }

    /// The velocity of a frame taken at `time` and tracked against a keyframe at
    /// `world_from_keyframe`: that of the pose being estimated, from the last trusted pose
    /// ([`Velocity::Since`]). None before two trusted poses: the first keyframe's velocity is
    /// not known until a frame after it is, and a frame's rows moved against a keyframe's
    /// that stay put would be wrong (on the tests' 16 frames of fr1/rpy the first frame
    /// landed 4.7 cm off).
    #[must_use]
    pub fn velocity_since_last(&self, time: f64, world_from_keyframe: &Pose) -> Option<Velocity> {
        let (last_time, world_from_last) = self.last?;
        self.velocity()?;
        (time > last_time).then(|| Velocity::Since {
            earlier_from_keyframe: world_from_last.inverse() * world_from_keyframe,
            seconds: time - last_time,
        })
    }

    /// Moves both remembered poses by `correction` (`new_world_from_old`), keeping the velocity
    /// between them.
    pub fn rebase(&mut self, correction: &Pose) {
        for (_, pose) in self.last.iter_mut().chain(self.before_last.iter_mut()) {
            *pose = renormalized(correction * *pose);
        }
    }

    /// Records the trusted pose of the frame at `time` (frames are given in order).
    pub fn update(&mut self, time: f64, world_from_camera: Pose) {
        self.before_last = self.last;
        self.last = Some((time, world_from_camera));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn close(a: &Pose, b: &Pose) -> bool {
        (a.translation.vector - b.translation.vector).norm() < 1e-9
            && a.rotation.angle_to(&b.rotation) < 1e-9
    }

    #[test]
    fn extrapolates_constant_motion() {
        let step = Pose::from_parts(
            Translation3::new(0.01, 0.0, 0.02),
            UnitQuaternion::from_euler_angles(0.0, 0.01, 0.0),
        );
        let mut m = MotionModel::default();
        assert!(m.predict(0.0).is_none());
        let (p0, p1) = (Pose::identity(), step);
        m.update(0.0, p0);
        assert_eq!(m.predict(1.0), Some(p0));
        assert_eq!(m.velocity(), None);
        m.update(1.0, p1);
        assert!(close(&m.predict(2.0).expect("two poses"), &(step * step)));
        // One more step half a second later: twice the step's twist per second.
        m.update(1.5, step * step);
        let v = m.velocity().expect("two poses");
        assert!((v - se3::log(&step) * 2.0).norm() < 1e-9, "{v}");
    }

    #[test]
    fn a_frames_velocity_follows_its_estimate_from_the_last_trusted_pose() {
        let step = Pose::from_parts(
            Translation3::new(0.01, 0.0, 0.02),
            UnitQuaternion::from_euler_angles(0.0, 0.02, 0.0),
        );
        let world_from_keyframe = Pose::from_parts(
            Translation3::new(0.3, 0.1, -0.2),
            UnitQuaternion::from_euler_angles(0.1, 0.0, 0.2),
        );
        let mut m = MotionModel::default();
        m.update(0.0, world_from_keyframe);
        // One trusted pose: no velocity, for the frame as for the first keyframe.
        assert_eq!(m.velocity_since_last(1.0, &world_from_keyframe), None);
        m.update(1.0, world_from_keyframe * step);
        assert_eq!(m.velocity_since_last(1.0, &world_from_keyframe), None);
        let since = m
            .velocity_since_last(1.5, &world_from_keyframe)
            .expect("two poses, later time");
        // A frame estimated one step on in half a second moves at twice the step per second,
        // whatever the motion model predicted.
        let frame_from_keyframe = (step * step).inverse();
        let v = since.at(&frame_from_keyframe);
        assert!((v - se3::log(&step) * 2.0).norm() < 1e-9, "{v}");
        let v = since.at(&step.inverse());
        assert!(v.norm() < 1e-9, "{v}");
    }

    #[test]
    fn skipped_frames_keep_the_motion_per_frame() {
        // Constant motion; frames 2 and 3 were not trusted and not recorded.
        let step = Pose::from_parts(
            Translation3::new(0.02, -0.01, 0.0),
            UnitQuaternion::from_euler_angles(0.005, 0.0, 0.01),
        );
        let mut m = MotionModel::default();
        m.update(0.0, Pose::identity());
        m.update(1.0, step);
        // Frame 4 is three steps after frame 1.
        assert!(close(
            &m.predict(4.0).expect("two poses"),
            &(step * step * step * step)
        ));
        // Frame 4 tracked: two poses three frames apart still give one step per frame.
        m.update(4.0, step * step * step * step);
        assert!(close(
            &m.predict(5.0).expect("two poses"),
            &(step * step * step * step * step)
        ));
    }
}

//! The constant-velocity motion model that gives the tracker its initial guess.

use cnnslam_core::{se3::renormalized, Pose};

/// Remembers the last two camera poses.
#[derive(Clone, Debug, Default)]
pub struct MotionModel {
    last: Option<Pose>,
    before_last: Option<Pose>,
}

impl MotionModel {
    /// The last camera pose, `world_from_camera`.
    #[must_use]
    pub fn last(&self) -> Option<Pose> {
        self.last
    }

    /// The predicted `world_from_camera` of the next frame: the last pose moved once more by the
    /// last inter-frame motion, `T_{t} = T_{t−1} · (T_{t−2}⁻¹ · T_{t−1})`; the last pose when
    /// only one is known.
    #[must_use]
    pub fn predict(&self) -> Option<Pose> {
        match (self.before_last, self.last) {
            (Some(a), Some(b)) => Some(renormalized(b * (a.inverse() * b))),
            (None, Some(b)) => Some(b),
            _ => None,
        }
    }

    pub fn update(&mut self, world_from_camera: Pose) {
        self.before_last = self.last;
        self.last = Some(world_from_camera);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn extrapolates_constant_motion() {
        let step = Pose::from_parts(
            Translation3::new(0.01, 0.0, 0.02),
            UnitQuaternion::from_euler_angles(0.0, 0.01, 0.0),
        );
        let mut m = MotionModel::default();
        assert!(m.predict().is_none());
        let (p0, p1) = (Pose::identity(), step);
        m.update(p0);
        assert_eq!(m.predict(), Some(p0));
        m.update(p1);
        let want = step * step;
        let got = m.predict().expect("two poses");
        assert!(
            (got.translation.vector - want.translation.vector).norm() < 1e-12
                && got.rotation.angle_to(&want.rotation) < 1e-12
        );
    }
}

//! Warping the previous keyframe's depth into a new keyframe (eq. 5.6, LSD-SLAM's propagation).

use cnnslam_core::{Intrinsics, Pose};

use crate::depth_map::DepthMap;

/// Where each pixel of a new keyframe `k_i` came from in the previous keyframe `k_j` under the
/// warp of eq. 5.6: the source pixel and the moved point's depth in `k_i`'s frame. Made once
/// and applied to everything the keyframe carries over (depth and its variance, class
/// evidence), so that all of it travels by the same warp.
#[derive(Clone, Debug, PartialEq)]
pub struct Warp {
    pub width: usize,
    pub height: usize,
    /// Per pixel of `k_i`: the index of its source pixel in `k_j`, if one landed on it.
    pub source: Vec<Option<u32>>,
    /// Per pixel of `k_i`: the depth (m) of the point that landed on it, 0 where none did.
    pub depth: Vec<f32>,
}

impl Warp {
    /// Values of the previous keyframe moved to the new one's pixels (`empty` where nothing
    /// landed).
    #[must_use]
    pub fn apply<T: Copy>(&self, previous: &[T], empty: T) -> Vec<T> {
        self.source
            .iter()
            .map(|s| s.map_or(empty, |j| previous[j as usize]))
            .collect()
    }
}

/// Eq. 5.6 in the forward direction: every pixel `p′` of the previous keyframe `k_j` with a
/// depth is moved into the new keyframe `k_i`, `p = π(K · T(ki←kj) · V_kj(p′))`, and lands on
/// the nearest pixel; where several land on one pixel the nearest surface wins (z-buffer).
///
/// The dissertation writes the warp from `k_i` to `k_j` through the *prediction's* depth; going
/// from `k_j` needs no depth of `k_i`, so an error of the prediction cannot pick the wrong
/// pixel.
#[must_use]
pub fn warp(
    previous_depth: &[f32],
    w: usize,
    h: usize,
    k: &Intrinsics,
    new_from_previous: &Pose,
) -> Warp {
    let mut out = Warp {
        width: w,
        height: h,
        source: vec![None; w * h],
        depth: vec![0.0; w * h],
    };
    let m = new_from_previous.to_homogeneous();
    #[expect(clippy::cast_possible_truncation)]
    let r = |i: usize, j: usize| m[(i, j)] as f32;
    let (fx, fy, cx, cy) = k.f32_parts();
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let d = previous_depth[i];
            if d <= 0.0 {
                continue;
            }
            #[expect(clippy::cast_precision_loss)]
            let (px, py) = ((x as f32 - cx) / fx * d, (y as f32 - cy) / fy * d);
            let nx = r(0, 0) * px + r(0, 1) * py + r(0, 2) * d + r(0, 3);
            let ny = r(1, 0) * px + r(1, 1) * py + r(1, 2) * d + r(1, 3);
            let nz = r(2, 0) * px + r(2, 1) * py + r(2, 2) * d + r(2, 3);
            if nz <= 1e-3 {
                continue;
            }
            let (u, v) = ((fx * nx / nz + cx).round(), (fy * ny / nz + cy).round());
            #[expect(clippy::cast_precision_loss)]
            if !(u >= 0.0 && v >= 0.0 && u < w as f32 && v < h as f32) {
                continue;
            }
            #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let j = v as usize * w + u as usize;
            if out.depth[j] == 0.0 || nz < out.depth[j] {
                out.depth[j] = nz;
                #[expect(clippy::cast_possible_truncation)]
                let source = i as u32;
                out.source[j] = Some(source);
            }
        }
    }
    out
}

/// The previous keyframe's depth in the new keyframe (eq. 5.6, by [`warp`]). The propagated
/// depth is that of the moved point in `k_i`'s frame (its z), which is what eq. 5.7 and 5.9
/// compare with `D_init`; the variance travels unchanged (LSD-SLAM's `(d_new/d_old)⁴` growth of
/// the inverse-depth variance is exactly that).
#[must_use]
pub fn propagate(previous: &DepthMap, k: &Intrinsics, new_from_previous: &Pose) -> DepthMap {
    let moved = warp(
        &previous.depth,
        previous.width,
        previous.height,
        k,
        new_from_previous,
    );
    propagate_by(previous, &moved)
}

/// The previous keyframe's depth and variance moved by a warp made from it.
#[must_use]
pub fn propagate_by(previous: &DepthMap, moved: &Warp) -> DepthMap {
    DepthMap {
        width: moved.width,
        height: moved.height,
        variance: moved.apply(&previous.variance, 0.0),
        depth: moved.depth.clone(),
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    /// A 10 × 10 camera of focal length 100 (also the semantic module's tests').
    pub(crate) fn k() -> Intrinsics {
        Intrinsics {
            fx: 100.0,
            fy: 100.0,
            cx: 4.5,
            cy: 4.5,
            width: 10,
            height: 10,
        }
    }

    #[test]
    fn a_forward_step_brings_a_plane_closer_and_shifts_points() {
        let previous = DepthMap {
            width: 10,
            height: 10,
            depth: vec![2.0; 100],
            variance: vec![0.01; 100],
        };
        // The new keyframe is 0.5 m in front of the old one: the plane is at 1.5 m.
        let forward = Pose::from_parts(
            Translation3::new(0.0, 0.0, -0.5),
            UnitQuaternion::identity(),
        );
        let p = propagate(&previous, &k(), &forward);
        assert!((p.depth[5 * 10 + 5] - 1.5).abs() < 1e-6);
        assert_eq!(p.variance[5 * 10 + 5], 0.01);
        // A sideways move of 0.02 m at 2 m shifts by 100 · 0.02 / 2 = 1 pixel.
        let mut one = previous.clone();
        one.depth = vec![0.0; 100];
        one.depth[5 * 10 + 5] = 2.0;
        let side = Pose::from_parts(
            Translation3::new(0.02, 0.0, 0.0),
            UnitQuaternion::identity(),
        );
        let s = propagate(&one, &k(), &side);
        assert!((s.depth[5 * 10 + 6] - 2.0).abs() < 1e-6);
        assert_eq!(s.depth[5 * 10 + 5], 0.0);
    }

    #[test]
    fn the_nearest_surface_wins() {
        let mut previous = DepthMap {
            width: 10,
            height: 10,
            depth: vec![0.0; 100],
            variance: vec![0.0; 100],
        };
        // Two points that land on one pixel after a sideways step of 0.02 m: 10 m at x = 6
        // moves by 0.2 px, 2 m at x = 5 by 1 px; both round to x = 6.
        previous.depth[5 * 10 + 6] = 10.0;
        previous.variance[5 * 10 + 6] = 0.5;
        previous.depth[5 * 10 + 5] = 2.0;
        previous.variance[5 * 10 + 5] = 0.1;
        let side = Pose::from_parts(
            Translation3::new(0.02, 0.0, 0.0),
            UnitQuaternion::identity(),
        );
        let p = propagate(&previous, &k(), &side);
        assert!(
            (p.depth[5 * 10 + 6] - 2.0).abs() < 1e-6,
            "{:?}",
            &p.depth[50..60]
        );
        assert_eq!(p.variance[5 * 10 + 6], 0.1);
    }
}

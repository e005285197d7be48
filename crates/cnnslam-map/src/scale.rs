//! The relative scale of two keyframes' depth maps: what a Sim(3) edge measures beyond the
//! relative pose when depth has no metric scale (the stereo-only baseline; LSD-SLAM compares
//! the two keyframes' depths the same way when it aligns them in Sim(3)).

use cnnslam_core::Pose;
use cnnslam_tracking::{KeyframeReference, Level};

/// How much larger `b`'s depth units are than `a`'s, and how well that is known.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScaleMeasurement {
    /// `s` with `depth in a's units = s · depth in b's units`.
    pub scale: f64,
    /// The variance of `ln s` (of the mean over the points that agree).
    pub log_variance: f64,
    /// Points of `a` that landed on a point of `b` and agreed.
    pub points: usize,
}

/// The relative scale of keyframe `b`'s depth to keyframe `a`'s, from `a`'s tracking points at
/// `level` moved into `b`'s camera by `b_from_a` (in `a`'s units) and compared with the depth of
/// `b`'s own point at the pixel they land on:
///
/// ```text
/// s = exp(mean ln(z_a→b / z_b))   over the points within 3 robust deviations of the median
/// ```
///
/// `None` when fewer than `min_points` points agree (the two keyframes see little in common).
#[must_use]
pub fn relative_scale(
    a: &KeyframeReference,
    b: &KeyframeReference,
    b_level: &Level,
    level: usize,
    b_from_a: &Pose,
    min_points: usize,
) -> Option<ScaleMeasurement> {
    let (width, height) = (b_level.image.width, b_level.image.height);
    let k = &b_level.intrinsics;
    let pixel = |x: f64, y: f64, z: f64| -> Option<usize> {
        if z <= 0.0 {
            return None;
        }
        let (u, v) = ((k.fx * x / z + k.cx).round(), (k.fy * y / z + k.cy).round());
        #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let inside = u >= 0.0 && v >= 0.0 && (u as usize) < width && (v as usize) < height;
        #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        inside.then(|| v as usize * width + u as usize)
    };
    let mut depth_b = vec![0.0f64; width * height];
    for p in b.levels.get(level)? {
        let [x, y, z] = p.point.map(f64::from);
        if let Some(i) = pixel(x, y, z) {
            depth_b[i] = z;
        }
    }
    let mut logs: Vec<f64> = a
        .levels
        .get(level)?
        .iter()
        .filter_map(|p| {
            let x = b_from_a * nalgebra::Point3::from(p.point.map(f64::from));
            let z_b = depth_b[pixel(x.x, x.y, x.z)?];
            (z_b > 0.0).then(|| (x.z / z_b).ln())
        })
        .collect();
    if logs.len() < min_points.max(1) {
        return None;
    }
    let median = median_of(&mut logs);
    let mut deviations: Vec<f64> = logs.iter().map(|l| (l - median).abs()).collect();
    // 1.4826 · MAD estimates a normal distribution's standard deviation.
    let spread = (1.4826 * median_of(&mut deviations)).max(1e-3);
    let agreeing: Vec<f64> = logs
        .into_iter()
        .filter(|l| (l - median).abs() <= 3.0 * spread)
        .collect();
    if agreeing.len() < min_points.max(2) {
        return None;
    }
    #[expect(clippy::cast_precision_loss)]
    let n = agreeing.len() as f64;
    let mean = agreeing.iter().sum::<f64>() / n;
    let variance = agreeing.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / (n - 1.0);
    Some(ScaleMeasurement {
        scale: mean.exp(),
        log_variance: variance.max(1e-8) / n,
        points: agreeing.len(),
    })
}

/// The middle value (the upper one of an even count); `values` is reordered.
fn median_of(values: &mut [f64]) -> f64 {
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, f64::total_cmp);
    *m
}

#[cfg(test)]
// Test arithmetic on small, known numbers: the casts cannot lose anything.
#[allow(
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_precision_loss,
    clippy::cast_sign_loss
)]
mod tests {
    use super::*;
    use cnnslam_core::{se3, Intrinsics};
    use cnnslam_tracking::{KeyframeReference, Plane, Pyramid, TrackerConfig};
    use nalgebra::Vector6;

    /// A textured fronto-parallel wall 2 m away (in `a`'s units) seen by two cameras 10 cm
    /// apart; `b`'s depth is in units `scale` times larger. The measured scale is `scale`,
    /// and a wrong relative pose (the points land on the wrong part of a slanted wall) is
    /// not taken for a right one.
    #[test]
    fn measures_the_scale_between_two_depth_maps() {
        let k = Intrinsics {
            fx: 100.0,
            fy: 100.0,
            cx: 39.5,
            cy: 29.5,
            width: 80,
            height: 60,
        };
        let config = TrackerConfig::default();
        let reference = |wall: &dyn Fn(f64) -> f64, units: f64| {
            let mut image = Plane::new(80, 60);
            let mut rho = vec![0.0f32; 80 * 60];
            for v in 0..60 {
                for u in 0..80 {
                    let i = v * 80 + u;
                    image.data[i] = (((u / 4 + v / 4) % 2) as f32) * 200.0 + 20.0;
                    #[expect(clippy::cast_possible_truncation)]
                    let z = (wall(u as f64) / units) as f32;
                    rho[i] = 1.0 / z;
                }
            }
            let pyramid = Pyramid::new(image, &k, 3);
            let variance = vec![1e-4f32; rho.len()];
            (
                KeyframeReference::new(&pyramid, &rho, &variance, &config),
                pyramid,
            )
        };
        let flat = |_: f64| 2.0;
        let (a, _) = reference(&flat, 1.0);
        let b_from_a = se3::exp(&Vector6::new(-0.1, 0.0, 0.0, 0.0, 0.0, 0.0));
        // b sees the same wall from 10 cm to the side: its depth is the same, 2 m.
        for scale in [1.0, 1.25, 0.8] {
            let (b, pyramid_b) = reference(&flat, scale);
            let m = relative_scale(&a, &b, &pyramid_b.levels[0], 0, &b_from_a, 50)
                .expect("a measurement");
            assert!((m.scale / scale - 1.0).abs() < 1e-3, "{scale}: {m:?}");
            assert!(m.points > 500, "{m:?}");
        }
        let slanted = |u: f64| 1.0 + u / 40.0;
        let (b, pyramid_b) = reference(&slanted, 1.0);
        let m = relative_scale(&a, &b, &pyramid_b.levels[0], 0, &b_from_a, 50).expect("some");
        assert!(
            m.log_variance > 1e-5,
            "a wrong depth map agrees too well: {m:?}"
        );
    }
}

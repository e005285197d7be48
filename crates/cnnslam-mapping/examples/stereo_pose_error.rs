//! How far stereo's refined depth moves when the frames' poses carry a translation error
//! (docs/real-data.md, "The whole suite with the clip's setting"):
//!
//! ```sh
//! cargo run --release -p cnnslam-mapping --example stereo_pose_error
//! ```
//!
//! Frame 0 of `living1` at 640×480 is the keyframe, its prior the true inverse depth with a
//! 15 % standard deviation; frames 1–30 refine it with their true poses, each moved by a
//! translation error drawn uniformly within ±5 mm per axis of the frame's camera (σ 2.9 mm),
//! ten draws (seeds 1–10). Printed: the median of `ln(ρ / ρ_true)` over the pixels stereo
//! changed (negative: the map too far), per draw and their mean; then one frame's observations
//! alone, recovered from the fused value and variance, over twenty draws.

use cnnslam_core::{Intrinsics, Pose};
use cnnslam_mapping::stereo::{refine, StereoConfig, StereoKeyframe};
use cnnslam_mapping::InverseDepthMap;
use cnnslam_synth::{preset, Synthesizer};
use cnnslam_tracking::Plane;
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

/// Half the width of the uniform translation error per axis, m.
const ERROR: f64 = 0.005;

struct Scene {
    key: StereoKeyframe,
    truth: Vec<f32>,
    k: Intrinsics,
    /// Frames 1–30 and their true `frame_from_keyframe`.
    frames: Vec<(Plane, Pose)>,
}

/// The prior: the truth with a 15 % standard deviation.
fn prior(s: &Scene) -> InverseDepthMap {
    let mut m = InverseDepthMap::empty(s.key.image.width, s.key.image.height);
    for (i, &r) in s.truth.iter().enumerate() {
        if r > 0.0 {
            (m.inverse_depth[i], m.variance[i], m.validity[i]) = (r, (0.15 * r).powi(2), 1);
        }
    }
    m
}

/// `pose` moved by a translation error on the `axes` (of the frame's camera) drawn from `rng`.
fn with_error(pose: &Pose, axes: [bool; 3], rng: &mut Pcg64Mcg) -> Pose {
    let e = Vector3::from_fn(|i, _| {
        let v: f64 = rng.random_range(-ERROR..ERROR);
        if axes[i] {
            v
        } else {
            0.0
        }
    });
    Pose::from_parts(Translation3::from(e), UnitQuaternion::identity()) * pose
}

fn median(mut v: Vec<f32>) -> f32 {
    v.sort_by(f32::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f32::NAN)
}

/// The median log ratio to the truth over the pixels that moved.
fn scale_error(before: &InverseDepthMap, after: &InverseDepthMap, truth: &[f32]) -> f32 {
    median(
        (0..truth.len())
            .filter(|&i| truth[i] > 0.0 && after.inverse_depth[i] != before.inverse_depth[i])
            .filter(|&i| after.inverse_depth[i] > 0.0)
            .map(|i| (after.inverse_depth[i] / truth[i]).ln())
            .collect(),
    )
}

/// Ten draws of the error on the frames from `first` on, on `axes`, with stereo `c`.
fn draws(s: &Scene, first: usize, axes: [bool; 3], c: &StereoConfig) -> Vec<f32> {
    (1..=10u64)
        .map(|seed| {
            let mut rng = Pcg64Mcg::seed_from_u64(seed);
            let before = prior(s);
            let mut map = before.clone();
            for (i, (frame, pose)) in s.frames.iter().enumerate() {
                let pose = if i + 1 >= first {
                    with_error(pose, axes, &mut rng)
                } else {
                    *pose
                };
                refine(&mut map, &s.key, frame, &s.k, &pose, None, c);
            }
            scale_error(&before, &map, &s.truth)
        })
        .collect()
}

fn report(what: &str, v: &[f32]) {
    #[expect(clippy::cast_precision_loss)]
    let mean = v.iter().sum::<f32>() / v.len() as f32;
    let each: Vec<String> = v.iter().map(|x| format!("{:+.1}", 100.0 * x)).collect();
    println!(
        "{what}: mean {:+.2} %  ({} %)",
        100.0 * mean,
        each.join(", ")
    );
}

/// One frame's observations under twenty draws of the error: each observation recovered from
/// the fusion (`ρ_o = ρ_p + (ρ − ρ_p)(σ_p² + σ_o²)/σ_p²`, `σ_o² = σ_p² σ² / (σ_p² − σ²)`).
fn single_frame(s: &Scene, index: usize, c: &StereoConfig) -> f32 {
    let (frame, pose) = &s.frames[index - 1];
    let errors: Vec<f32> = (1..=20u64)
        .map(|seed| {
            let mut rng = Pcg64Mcg::seed_from_u64(seed);
            let before = prior(s);
            let mut map = before.clone();
            let noisy = with_error(pose, [true; 3], &mut rng);
            refine(&mut map, &s.key, frame, &s.k, &noisy, None, c);
            median(
                (0..s.truth.len())
                    .filter(|&i| {
                        s.truth[i] > 0.0 && map.inverse_depth[i] != before.inverse_depth[i]
                    })
                    .filter_map(|i| {
                        let vp = before.variance[i] * c.variance_growth;
                        let v = map.variance[i];
                        let vo = vp * v / (vp - v);
                        let rho_p = before.inverse_depth[i];
                        let observed = rho_p + (map.inverse_depth[i] - rho_p) * (vp + vo) / vp;
                        (vp > v && observed > 0.0).then(|| (observed / s.truth[i]).ln())
                    })
                    .collect(),
            )
        })
        .collect();
    #[expect(clippy::cast_precision_loss)]
    let mean = errors.iter().sum::<f32>() / errors.len() as f32;
    mean
}

fn main() {
    let mut c = preset("living1").expect("preset");
    c.frames = 31;
    let synth = Synthesizer::new(c, None).expect("synth");
    let key = synth.render_frame(0);
    let scene = Scene {
        key: StereoKeyframe::new(Plane::from_rgb(&key.rgb)),
        truth: key
            .depth
            .pixels()
            .map(|d| if d.0[0] > 0.0 { 1.0 / d.0[0] } else { 0.0 })
            .collect(),
        k: synth.intrinsics(),
        frames: (1..=30)
            .map(|i| {
                let pose = synth.poses()[i].inverse() * synth.poses()[0];
                (Plane::from_rgb(&synth.render_frame(i).rgb), pose)
            })
            .collect(),
    };
    let shipped = StereoConfig::default();
    let zero_mean = StereoConfig {
        zero_mean: true,
        ..StereoConfig::default()
    };
    report("no error", &draws(&scene, 31, [true; 3], &shipped));
    report("all axes", &draws(&scene, 1, [true; 3], &shipped));
    report(
        "all axes, zero-mean",
        &draws(&scene, 1, [true; 3], &zero_mean),
    );
    for (name, axis) in [("x", 0), ("y", 1), ("z", 2)] {
        let axes = [axis == 0, axis == 1, axis == 2];
        report(&format!("{name} alone"), &draws(&scene, 1, axes, &shipped));
    }
    for first in [11, 21] {
        let baseline = scene.frames[first - 1].1.translation.vector.norm();
        report(
            &format!("from frame {first} ({:.0} mm) on", 1e3 * baseline),
            &draws(&scene, first, [true; 3], &shipped),
        );
    }
    for factor in [4.0, 100.0] {
        let gate = StereoConfig {
            consistency_factor: factor,
            ..StereoConfig::default()
        };
        report(
            &format!("consistency_factor {factor}"),
            &draws(&scene, 1, [true; 3], &gate),
        );
    }
    for index in [3, 5, 10, 20, 30] {
        let baseline = scene.frames[index - 1].1.translation.vector.norm();
        println!(
            "frame {index} alone ({:.0} mm): observations' median log ratio, mean of 20 draws {:+.2} %",
            1e3 * baseline,
            100.0 * single_frame(&scene, index, &shipped)
        );
    }
}

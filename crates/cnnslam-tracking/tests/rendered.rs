//! The tracker on rendered frames with exact depth (`cnnslam-synth`, preset `office0`, seed
//! 1000, and `living0`, seed 2000): exact recovery of known motion, the basin of convergence,
//! and failure on unrelated images.

// Test arithmetic on small, known numbers: the casts cannot lose anything.
#![allow(
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_precision_loss,
    clippy::cast_sign_loss
)]

use cnnslam_core::{se3, DepthImage, Pose};
use cnnslam_synth::{preset, Synthesizer};
use cnnslam_tracking::{
    rotated_starts, track, track_from_starts, Brightness, KeyframeReference, Plane, Pyramid,
    ShutterMotion, TrackerConfig, Velocity,
};
use nalgebra::Vector6;

fn synth(name: &str, frames: usize) -> Synthesizer {
    let mut config = preset(name).expect("preset");
    config.frames = frames;
    Synthesizer::new(config, None).expect("synth")
}

/// Inverse depth with the variance of a 1 mm depth error.
fn inverse_depth(depth: &DepthImage) -> (Vec<f32>, Vec<f32>) {
    let rho: Vec<f32> = depth
        .pixels()
        .map(|d| if d.0[0] > 0.0 { 1.0 / d.0[0] } else { 0.0 })
        .collect();
    let var = rho.iter().map(|r| (0.001 * r * r).powi(2)).collect();
    (rho, var)
}

struct Pair {
    reference: KeyframeReference,
    frame: Pyramid,
    truth: Pose,
}

/// Keyframe = frame `a`, tracked frame = frame `b` of the preset's path.
fn pair(s: &Synthesizer, a: usize, b: usize, config: &TrackerConfig) -> Pair {
    let k = s.intrinsics();
    let (fa, fb) = (s.render_frame(a), s.render_frame(b));
    let key = Pyramid::new(Plane::from_rgb(&fa.rgb), &k, config.pyramid_levels);
    let (rho, var) = inverse_depth(&fa.depth);
    let reference = KeyframeReference::new(&key, &rho, &var, config);
    let frame = Pyramid::new(Plane::from_rgb(&fb.rgb), &k, config.pyramid_levels);
    let truth = s.poses()[b].inverse() * s.poses()[a];
    Pair {
        reference,
        frame,
        truth,
    }
}

fn errors(estimate: &Pose, truth: &Pose) -> (f64, f64) {
    let d = estimate.inverse() * truth;
    (d.translation.vector.norm(), d.rotation.angle().to_degrees())
}

#[test]
fn recovers_known_motion_between_rendered_frames() {
    let config = TrackerConfig::default();
    for (name, a, b) in [("office0", 0, 10), ("living0", 0, 8)] {
        let s = synth(name, b + 1);
        let p = pair(&s, a, b, &config);
        let motion = errors(&Pose::identity(), &p.truth);
        let r = track(
            &p.reference,
            &p.frame,
            &Pose::identity(),
            Brightness::default(),
            &config,
        );
        let (dt, dr) = errors(&r.pose, &p.truth);
        eprintln!("{name} {a}->{b}: motion {:.1} mm {:.2}°, error {:.3} mm {:.4}°, good {:.3}, iterations {}", motion.0 * 1e3, motion.1, dt * 1e3, dr, r.good_ratio, r.iterations);
        assert!(
            motion.0 > 0.01 || motion.1 > 0.5,
            "{name}: the test needs real motion"
        );
        assert!(dt < 1e-3 && dr < 0.05, "{name}: error {dt} m, {dr}°");
        assert!(
            r.ok && r.good_ratio > 0.8,
            "{name}: good ratio {}",
            r.good_ratio
        );
    }
}

#[test]
fn basin_of_convergence() {
    // Perturb the true pose by growing rotations and translations; report the largest that still
    // converges to within 2 mm and 0.1°.
    let config = TrackerConfig::default();
    let s = synth("office0", 6);
    let p = pair(&s, 0, 5, &config);
    let converges = |xi: Vector6<f64>| {
        let start = se3::exp(&xi) * p.truth;
        let r = track(
            &p.reference,
            &p.frame,
            &start,
            Brightness::default(),
            &config,
        );
        let (dt, dr) = errors(&r.pose, &p.truth);
        dt < 2e-3 && dr < 0.1
    };
    let directions = [
        Vector6::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        Vector6::new(0.0, 1.0, 0.0, 0.0, 0.0, 0.0),
        Vector6::new(0.0, 0.0, 1.0, 0.0, 0.0, 0.0),
        Vector6::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0),
        Vector6::new(0.0, 0.0, 0.0, 0.0, 1.0, 0.0),
        Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
    ];
    let mut largest = [0.0f64; 6];
    for (k, d) in directions.iter().enumerate() {
        // Translations in cm steps, rotations in 0.5° steps.
        let unit = if k < 3 { 0.01 } else { 0.5f64.to_radians() };
        for step in 1..=40 {
            let amount = f64::from(step) * unit;
            if !converges(d * amount) || !converges(-d * amount) {
                break;
            }
            largest[k] = amount;
        }
    }
    eprintln!(
        "basin (largest converging ± perturbation): tx {:.0} cm, ty {:.0} cm, tz {:.0} cm, rx {:.1}°, ry {:.1}°, rz {:.1}°",
        largest[0] * 100.0, largest[1] * 100.0, largest[2] * 100.0, largest[3].to_degrees(), largest[4].to_degrees(), largest[5].to_degrees()
    );
    assert!(
        largest[..3].iter().all(|&t| t >= 0.03),
        "at least 3 cm in every direction: {largest:?}"
    );
    assert!(
        largest[3..].iter().all(|&r| r >= 1.5f64.to_radians()),
        "at least 1.5° about every axis: {largest:?}"
    );
}

/// A start turned 12° about the vertical axis from the truth, outside the basin: tracked from
/// there alone the pose is wrong; from the best of it and its turns by 4° and 8° about the 26
/// axes (the system's recovery) the truth is found.
#[test]
fn the_best_of_rotated_starts_recovers_a_wrong_guess() {
    let config = TrackerConfig::default();
    let s = synth("office0", 6);
    let p = pair(&s, 0, 5, &config);
    let off = se3::exp(&Vector6::new(0.0, 0.0, 0.0, 0.0, 12f64.to_radians(), 0.0)) * p.truth;
    let alone = track(&p.reference, &p.frame, &off, Brightness::default(), &config);
    let (_, alone_deg) = errors(&alone.pose, &p.truth);
    let mut starts = vec![off];
    for degrees in [4.0f64, 8.0] {
        starts.extend(rotated_starts(&off, degrees.to_radians()));
    }
    let best = track_from_starts(
        &p.reference,
        &p.frame,
        &starts,
        Brightness::default(),
        None,
        &config,
    )
    .expect("starts");
    let (dt, dr) = errors(&best.pose, &p.truth);
    eprintln!(
        "12° off: alone {alone_deg:.2}°; best of {} starts {:.2} mm {dr:.3}°",
        starts.len(),
        dt * 1e3
    );
    assert!(
        alone_deg > 1.0,
        "the start must lie outside the basin: {alone_deg}°"
    );
    assert!(
        best.ok && dt < 2e-3 && dr < 0.1,
        "{:.2} mm {dr:.3}°",
        dt * 1e3
    );
}

#[test]
fn unrelated_images_fail_the_quality_check() {
    let config = TrackerConfig::default();
    let office = synth("office0", 1);
    let living = synth("living1", 1);
    let k = office.intrinsics();
    let fa = office.render_frame(0);
    let key = Pyramid::new(Plane::from_rgb(&fa.rgb), &k, config.pyramid_levels);
    let (rho, var) = inverse_depth(&fa.depth);
    let reference = KeyframeReference::new(&key, &rho, &var, &config);
    let other = Pyramid::new(
        Plane::from_rgb(&living.render_frame(0).rgb),
        &k,
        config.pyramid_levels,
    );
    let r = track(
        &reference,
        &other,
        &Pose::identity(),
        Brightness::default(),
        &config,
    );
    eprintln!(
        "unrelated: good ratio {:.3}, share {:.3}, inliers {:.3}, correlation {:.3}",
        r.good_ratio, r.good_share, r.inlier_ratio, r.correlation
    );
    // Most residuals of smooth rendered walls are small whatever the pose (good ratio 0.83
    // here); the intensities do not correlate.
    assert!(r.correlation < 0.5, "{}", r.correlation);
    assert!(!r.ok, "tracking another room must be reported as failed");
}

/// An exposure change of ±8 % between keyframe and frame (`office2`, frames 0 and 8): with
/// affine brightness estimation the pose stays within 1.5 mm and the gain follows the exposure.
#[test]
fn affine_brightness_absorbs_exposure_changes() {
    let s = synth("office2", 9);
    let k = s.intrinsics();
    let keyframe = s.render_frame(0);
    let truth = s.poses()[8].inverse() * s.poses()[0];
    for exposure in [0.92f32, 1.08] {
        let frame = cnnslam_synth::render(
            s.scene(),
            &k,
            &s.poses()[8],
            &s.config().render,
            exposure,
            7,
        );
        let mut found = Vec::new();
        // Without, with affine brightness, and with it held by a firm prior where it started.
        for (affine, prior) in [(false, 0.0), (true, 0.0), (true, 1e6)] {
            let config = TrackerConfig {
                affine_brightness: affine,
                brightness_prior: prior,
                ..TrackerConfig::default()
            };
            let key = Pyramid::new(Plane::from_rgb(&keyframe.rgb), &k, config.pyramid_levels);
            let (rho, var) = inverse_depth(&keyframe.depth);
            let reference = KeyframeReference::new(&key, &rho, &var, &config);
            let pyramid = Pyramid::new(Plane::from_rgb(&frame.rgb), &k, config.pyramid_levels);
            let r = track(
                &reference,
                &pyramid,
                &Pose::identity(),
                Brightness::default(),
                &config,
            );
            found.push(errors(&r.pose, &truth).0);
            if affine && prior == 0.0 {
                assert!(
                    (r.brightness.a - exposure).abs() < 0.1,
                    "gain {} for exposure {exposure}",
                    r.brightness.a
                );
            }
            if prior > 0.0 {
                assert!(
                    (r.brightness.a - 1.0).abs() < 0.01,
                    "gain {} held by the prior",
                    r.brightness.a
                );
            }
        }
        eprintln!(
            "exposure {exposure}: error {:.2} mm without, {:.2} mm with affine brightness",
            found[0] * 1e3,
            found[1] * 1e3
        );
        assert!(found[1] < 1.5e-3 && found[1] < found[0], "{found:?}");
    }
}

/// The information the tracker returns predicts the spread of its estimates: a frame tracked
/// under 40 draws of image noise (σ² at the tracked half resolution equal to the residual
/// variance the tracker assumes, `2 σ_I²`) scatters as the inverse information says, per axis
/// within the sampling error of 40 draws and the Huber weights' effect.
#[test]
fn information_predicts_the_scatter_of_estimates() {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let config = TrackerConfig::default();
    let s = synth("office0", 11);
    let k = s.intrinsics();
    let p = pair(&s, 0, 10, &config);
    let clean = Plane::from_rgb(&s.render_frame(10).rgb);
    // Averaging 2 × 2 pixels quarters the variance: add four times as much at full size.
    let sigma = (4.0 * 2.0 * config.photometric_variance).sqrt();
    let noise = Normal::new(0.0f32, sigma).expect("normal");
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(5);
    let mut errors = Vec::new();
    let mut information = nalgebra::Matrix6::zeros();
    for _ in 0..40 {
        let mut noisy = clean.clone();
        noisy
            .data
            .iter_mut()
            .for_each(|v| *v += noise.sample(&mut rng));
        let frame = Pyramid::new(noisy, &k, config.pyramid_levels);
        let r = track(
            &p.reference,
            &frame,
            &p.truth,
            Brightness::default(),
            &config,
        );
        errors.push(se3::log(&(r.pose * p.truth.inverse())));
        information = r.information;
    }
    let covariance = information.try_inverse().expect("invertible information");
    let n = errors.len() as f64;
    let mean: Vector6<f64> = errors.iter().sum::<Vector6<f64>>() / n;
    for axis in 0..6 {
        let spread = errors
            .iter()
            .map(|e| (e[axis] - mean[axis]).powi(2))
            .sum::<f64>()
            / (n - 1.0);
        let ratio = spread / covariance[(axis, axis)];
        eprintln!(
            "axis {axis}: scatter {:.3e}, predicted {:.3e}",
            spread.sqrt(),
            covariance[(axis, axis)].sqrt()
        );
        assert!((0.4..2.5).contains(&ratio), "axis {axis}: ratio {ratio}");
    }
}

/// A rolling shutter read out over 30 ms: the keyframe's points unrolled from their rows'
/// poses and the frame's points warped to the rows they land in track closer to the truth than
/// one pose per image does.
#[test]
fn a_rolling_shutter_is_tracked_row_by_row() {
    const READOUT: f64 = 0.03;
    let mut c = preset("office0").expect("preset");
    c.frames = 32;
    (c.width, c.height) = (Some(320), Some(240));
    // No exposure time: one instant per row is the whole shutter.
    (c.render.rolling_shutter_secs, c.render.shutter_samples) = (READOUT as f32, 1);
    let s = Synthesizer::new(c, None).expect("synth");
    let config = TrackerConfig::default();
    let (mut blind, mut aware) = ((0.0, 0.0), (0.0, 0.0));
    for (a, b) in [(10, 16), (20, 26), (24, 30)] {
        let p = pair(&s, a, b, &config);
        let key_pyramid = Pyramid::new(
            Plane::from_rgb(&s.render_frame(a).rgb),
            &s.intrinsics(),
            config.pyramid_levels,
        );
        let shutter = |i| ShutterMotion {
            readout_secs: READOUT,
            velocity: Velocity::Known(s.velocity_at(i)),
        };
        let unrolled = p.reference.clone().unrolled(&key_pyramid, &shutter(a));
        let mut frame = p.frame.clone();
        frame.shutter = Some(shutter(b));
        let start = Pose::identity();
        let one_pose = track(
            &p.reference,
            &p.frame,
            &start,
            Brightness::default(),
            &config,
        );
        let by_rows = track(&unrolled, &frame, &start, Brightness::default(), &config);
        let (e_blind, e_aware) = (
            errors(&one_pose.pose, &p.truth),
            errors(&by_rows.pose, &p.truth),
        );
        eprintln!(
            "{a}->{b}: one pose {:.2} mm {:.3}°, by rows {:.2} mm {:.3}°",
            e_blind.0 * 1e3,
            e_blind.1,
            e_aware.0 * 1e3,
            e_aware.1
        );
        blind = (blind.0 + e_blind.0, blind.1 + e_blind.1);
        aware = (aware.0 + e_aware.0, aware.1 + e_aware.1);
    }
    assert!(
        aware.0 < 0.7 * blind.0,
        "translation {aware:?} against {blind:?}"
    );
    assert!(
        aware.1 < 0.7 * blind.1,
        "rotation {aware:?} against {blind:?}"
    );
}

//! Stereo refinement on rendered pairs: known depth is recovered, and pure rotation leaves the
//! keyframe untouched.

use cnnslam_core::{Intrinsics, Pose};
use cnnslam_mapping::stereo::{refine, RollingShutter, StereoConfig, StereoKeyframe};
use cnnslam_mapping::{regularise, InverseDepthMap};
use cnnslam_synth::{preset, Synthesizer};
use cnnslam_tracking::Plane;

struct Pair {
    key: StereoKeyframe,
    frames: Vec<Plane>,
    truth: Vec<f32>,
    k: Intrinsics,
    frame_from_key: Vec<Pose>,
}

/// Frame 0 of `name` as keyframe, frames `others` as tracked frames, at 320×240 with true poses.
fn pair(name: &str, others: &[usize]) -> Pair {
    let mut c = preset(name).expect("preset");
    c.frames = others.iter().max().copied().unwrap_or(0) + 1;
    c.width = Some(320);
    c.height = Some(240);
    let s = Synthesizer::new(c, None).expect("synth");
    let key = s.render_frame(0);
    let truth: Vec<f32> = key
        .depth
        .pixels()
        .map(|d| if d.0[0] > 0.0 { 1.0 / d.0[0] } else { 0.0 })
        .collect();
    Pair {
        key: StereoKeyframe::new(Plane::from_rgb(&key.rgb)),
        frames: others
            .iter()
            .map(|&i| Plane::from_rgb(&s.render_frame(i).rgb))
            .collect(),
        truth,
        k: s.intrinsics(),
        frame_from_key: others
            .iter()
            .map(|&i| s.poses()[i].inverse() * s.poses()[0])
            .collect(),
    }
}

/// The truth scaled by `factor`, with a relative standard deviation `sigma` everywhere.
fn prior(truth: &[f32], factor: f32, sigma: f32, w: usize, h: usize) -> InverseDepthMap {
    let mut m = InverseDepthMap::empty(w, h);
    for (i, &r) in truth.iter().enumerate() {
        if r > 0.0 {
            m.inverse_depth[i] = r * factor;
            m.variance[i] = (sigma * r).powi(2);
            m.validity[i] = 1;
        }
    }
    m
}

/// Share of pixels within 5 % of the truth, over the pixels that stereo changed.
fn accurate_among_changed(
    before: &InverseDepthMap,
    after: &InverseDepthMap,
    truth: &[f32],
) -> (usize, f64) {
    let changed: Vec<usize> = (0..truth.len())
        .filter(|&i| truth[i] > 0.0 && after.inverse_depth[i] != before.inverse_depth[i])
        .collect();
    let good = changed
        .iter()
        .filter(|&&i| (after.inverse_depth[i] / truth[i] - 1.0).abs() < 0.05)
        .count();
    #[expect(clippy::cast_precision_loss)]
    let share = good as f64 / changed.len().max(1) as f64;
    (changed.len(), share)
}

#[test]
fn stereo_recovers_known_depth_from_a_wrong_prior() {
    // Baselines of 7 to 27 cm at about 2 m.
    let p = pair("office0", &[10, 20, 30, 40]);
    let (w, h) = (p.key.image.width, p.key.image.height);
    let c = StereoConfig::default();
    // The prior is 10 % too near, with a 15 % standard deviation: stereo has to move it.
    let before = prior(&p.truth, 1.1, 0.15, w, h);
    let mut map = before.clone();
    let mut searched = 0;
    for (frame, pose) in p.frames.iter().zip(&p.frame_from_key) {
        let stats = refine(&mut map, &p.key, frame, &p.k, pose, None, &c);
        searched += stats.searched;
        assert!(stats.fused > 0, "{stats:?}");
    }
    let (changed, share) = accurate_among_changed(&before, &map, &p.truth);
    println!("searched {searched}, changed {changed}, within 5 %: {share:.3}");
    assert!(changed > w * h / 10, "stereo changed only {changed} pixels");
    // Before, none was within 5 %.
    assert!(
        share > 0.6,
        "only {share:.3} of refined pixels within 5 % of the truth"
    );
    // Without any prior, a full-range search creates hypotheses, mostly right.
    let empty = InverseDepthMap::empty(w, h);
    let mut created = empty.clone();
    let stats = refine(
        &mut created,
        &p.key,
        &p.frames[1],
        &p.k,
        &p.frame_from_key[1],
        None,
        &c,
    );
    let (made, share) = accurate_among_changed(&empty, &created, &p.truth);
    println!("{stats:?}: {made} created, within 5 %: {share:.3}");
    assert!(stats.created > 1000 && share > 0.3, "{stats:?}, {share:.3}");
    // Regularisation keeps the refined pixels as good, and spreads them to their neighbours:
    // over all pixels, at least as many are within 5 % as before it.
    let smoothed = regularise::smooth(&map);
    let refined: Vec<usize> = (0..p.truth.len())
        .filter(|&i| p.truth[i] > 0.0 && map.inverse_depth[i] != before.inverse_depth[i])
        .collect();
    let all: Vec<usize> = (0..p.truth.len()).filter(|&i| p.truth[i] > 0.0).collect();
    let (on_refined, overall) = (
        share_within(&smoothed, &p.truth, &refined),
        share_within(&smoothed, &p.truth, &all),
    );
    println!("smoothed: {on_refined:.3} of refined, {overall:.3} of all pixels within 5 %");
    assert!(on_refined > 0.6, "{on_refined}");
    assert!(overall >= share_within(&map, &p.truth, &all), "{overall}");
}

fn share_within(map: &InverseDepthMap, truth: &[f32], pixels: &[usize]) -> f64 {
    let good = pixels
        .iter()
        .filter(|&&i| (map.inverse_depth[i] / truth[i] - 1.0).abs() < 0.05)
        .count();
    #[expect(clippy::cast_precision_loss)]
    let share = good as f64 / pixels.len().max(1) as f64;
    share
}

#[test]
fn pure_rotation_leaves_depth_unchanged() {
    let p = pair("rotation", &[3, 6]);
    let (w, h) = (p.key.image.width, p.key.image.height);
    for pose in &p.frame_from_key {
        assert!(
            pose.translation.vector.norm() < 1e-9,
            "the preset rotates in place"
        );
        assert!(pose.rotation.angle() > 0.01, "and it does rotate");
    }
    let before = prior(&p.truth, 1.1, 0.15, w, h);
    let mut map = before.clone();
    for (frame, pose) in p.frames.iter().zip(&p.frame_from_key) {
        let stats = refine(
            &mut map,
            &p.key,
            frame,
            &p.k,
            pose,
            None,
            &StereoConfig::default(),
        );
        assert_eq!(stats.searched, 0, "{stats:?}");
    }
    assert_eq!(map, before);
}

/// A rolling shutter read out over 30 ms: without the rows' poses, stereo's depth is biased
/// where the camera's velocity at the keyframe and at the frame differ; with them, it is
/// as good as a global shutter's.
#[test]
fn rolling_shutter_stereo_uses_each_rows_pose() {
    let (key_index, others) = (20, [30, 40, 50]);
    let render = |readout: f32| {
        let mut c = preset("office0").expect("preset");
        c.frames = 52;
        (c.width, c.height) = (Some(320), Some(240));
        (c.render.rolling_shutter_secs, c.render.shutter_samples) = (readout, 1);
        Synthesizer::new(c, None).expect("synth")
    };
    let score = |s: &Synthesizer, shutter: Option<f64>| {
        let key = s.render_frame(key_index);
        let truth: Vec<f32> = key
            .depth
            .pixels()
            .map(|d| if d.0[0] > 0.0 { 1.0 / d.0[0] } else { 0.0 })
            .collect();
        let key = StereoKeyframe::new(Plane::from_rgb(&key.rgb));
        let (w, h) = (key.image.width, key.image.height);
        let before = prior(&truth, 1.1, 0.15, w, h);
        let mut map = before.clone();
        for &i in &others {
            let frame = Plane::from_rgb(&s.render_frame(i).rgb);
            let pose = s.poses()[i].inverse() * s.poses()[key_index];
            let rs = shutter.map(|readout_secs| RollingShutter {
                readout_secs,
                keyframe_velocity: s.velocity_at(key_index),
                frame_velocity: s.velocity_at(i),
            });
            refine(
                &mut map,
                &key,
                &frame,
                &s.intrinsics(),
                &pose,
                rs.as_ref(),
                &StereoConfig::default(),
            );
        }
        accurate_among_changed(&before, &map, &truth).1
    };
    let global = score(&render(0.0), None);
    let rolling = render(0.03);
    let (blind, aware) = (score(&rolling, None), score(&rolling, Some(0.03)));
    println!("within 5 %: global shutter {global:.3}, rolling blind {blind:.3}, aware {aware:.3}");
    assert!(aware > blind + 0.05, "{aware:.3} against {blind:.3}");
    assert!(aware > global - 0.05, "{aware:.3} against {global:.3}");
}

/// The median of `ln(ρ / ρ_true)` over the pixels stereo changed: a scale error of the refined
/// map (positive: too near).
fn median_log_ratio(before: &InverseDepthMap, after: &InverseDepthMap, truth: &[f32]) -> f32 {
    let mut logs: Vec<f32> = (0..truth.len())
        .filter(|&i| truth[i] > 0.0 && after.inverse_depth[i] != before.inverse_depth[i])
        .filter(|&i| after.inverse_depth[i] > 0.0)
        .map(|i| (after.inverse_depth[i] / truth[i]).ln())
        .collect();
    assert!(!logs.is_empty(), "stereo changed nothing");
    logs.sort_by(f32::total_cmp);
    logs[logs.len() / 2]
}

/// With true poses, stereo moves a prior 10 % off towards the truth's scale, and as far whether
/// the five samples are compared as they are or with their means removed (`zero_mean`): the
/// matching itself has no scale bias. (With tracked poses the zero-mean setting has lost metric
/// scale on translating renders, docs/real-data.md; this says where that does not come from.)
#[test]
fn zero_mean_matching_takes_the_same_scale() {
    let others: Vec<usize> = (1..=15).map(|i| 2 * i).collect();
    let p = pair("living1", &others);
    let (w, h) = (p.key.image.width, p.key.image.height);
    for factor in [0.9f32, 1.1] {
        let [plain, zero_mean] = [false, true].map(|zero_mean| {
            let c = StereoConfig {
                zero_mean,
                ..StereoConfig::default()
            };
            let before = prior(&p.truth, factor, 0.15, w, h);
            let mut map = before.clone();
            for (frame, pose) in p.frames.iter().zip(&p.frame_from_key) {
                refine(&mut map, &p.key, frame, &p.k, pose, None, &c);
            }
            median_log_ratio(&before, &map, &p.truth)
        });
        println!(
            "prior x{factor}: median log ratio {plain:.4} as they are, {zero_mean:.4} zero-mean"
        );
        for now in [plain, zero_mean] {
            assert!(
                now.abs() < 0.5 * factor.ln().abs(),
                "prior x{factor}: {now:.4}"
            );
        }
        assert!(
            (plain - zero_mean).abs() < 0.01,
            "prior x{factor}: {plain:.4} against {zero_mean:.4}"
        );
    }
}

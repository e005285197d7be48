//! Renderer geometry against analytic answers, the TUM pose convention, determinism, and the
//! properties every preset of the suite promises.

// Test arithmetic on small, known numbers: the casts cannot lose anything.
#![allow(
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_precision_loss,
    clippy::cast_sign_loss
)]

use cnnslam_core::{Intrinsics, SemanticClass};
use cnnslam_synth::{
    look_at, preset, render, Material, Object, RenderConfig, Scene, Shape, Synthesizer, Vec3,
    ViewSpread, PRESETS,
};
use nalgebra::Vector3;

const K: Intrinsics = Intrinsics {
    fx: 120.0,
    fy: 118.0,
    cx: 79.5,
    cy: 59.5,
    width: 160,
    height: 120,
};

/// A 4 × 3 × 2.5 m room with one box of 0.2 × 0.5 × 0.5 m whose front face is at x = 2.9.
fn test_scene() -> Scene {
    let materials = vec![
        Material::Paint {
            color: [0.8, 0.8, 0.8],
        },
        Material::Plain {
            color: [0.5, 0.2, 0.2],
            seed: 1,
        },
    ];
    let object = Object {
        shape: Shape::cuboid(Vec3::new(3.0, 1.5, 1.25), Vec3::new(0.2, 0.5, 0.5), 0.0),
        material: 1,
        class: SemanticClass::SmallStructure,
    };
    let light = cnnslam_synth::Light {
        position: Vec3::new(1.0, 1.0, 2.3),
        intensity: [3.0, 3.0, 3.0],
    };
    Scene::new(
        Vec3::new(4.0, 3.0, 2.5),
        materials,
        [0; 6],
        Vec::new(),
        vec![object],
        vec![light],
        [0.2, 0.2, 0.2],
    )
}

fn quiet() -> RenderConfig {
    RenderConfig {
        noise_sigma: 0.0,
        vignetting: 0.0,
        ..RenderConfig::default()
    }
}

#[test]
fn depth_is_the_analytic_ray_plane_distance_and_labels_are_the_surface_class() {
    let scene = test_scene();
    let eye = Vector3::new(2.0, 1.5, 1.25);
    // Tilted down a little so that floor, box, wall and ceiling are all in view.
    let pose = look_at(eye, Vector3::new(4.0, 1.5, 0.85), 0.0);
    let frame = render(&scene, &K, &pose, &quiet(), 1.0, 0);
    let r = pose.rotation.to_rotation_matrix();
    let mut checked = [0usize; 3];
    for v in 0..K.height {
        for u in 0..K.width {
            let d = r * K.ray(f64::from(u), f64::from(v)); // z-component 1 in the camera frame
            let depth = f64::from(frame.depth.get_pixel(u, v).0[0]);
            let label = frame.labels.get_pixel(u, v).0[0];
            // Analytic candidates: the box's front face x = 2.9, the wall x = 4, floor z = 0, ceiling z = 2.5.
            let t_box = (2.9 - eye.x) / d.x;
            let p_box = eye + d * t_box;
            let on_box =
                (p_box.y - 1.5).abs() < 0.25 - 1e-6 && (p_box.z - 1.25).abs() < 0.25 - 1e-6;
            let t_wall = (4.0 - eye.x) / d.x;
            let p_wall = eye + d * t_wall;
            let (want, class) = if on_box {
                (t_box, SemanticClass::SmallStructure)
            } else if (0.0..2.5).contains(&p_wall.z) && (0.0..3.0).contains(&p_wall.y) {
                (t_wall, SemanticClass::Wall)
            } else if d.z < 0.0 {
                (-eye.z / d.z, SemanticClass::Floor)
            } else {
                ((2.5 - eye.z) / d.z, SemanticClass::Wall)
            };
            // Pixels within a hair of an edge may legitimately go either way.
            let near_edge = ((p_box.y - 1.5).abs() - 0.25).abs() < 0.01
                || ((p_box.z - 1.25).abs() - 0.25).abs() < 0.01
                || p_wall.z.abs() < 0.02
                || (p_wall.z - 2.5).abs() < 0.02;
            if near_edge {
                continue;
            }
            assert!(
                (depth - want).abs() < 1e-4 * want,
                "pixel ({u},{v}): depth {depth}, analytic {want}"
            );
            assert_eq!(label, class.id(), "pixel ({u},{v})");
            checked[usize::from(class.id()).min(2)] += 1;
        }
    }
    assert!(
        checked.iter().all(|&c| c > 100),
        "every kind of surface seen: {checked:?}"
    );
    // The optical axis meets the box face 0.9 m ahead in x: depth 0.9 / cos(tilt).
    let want = 0.9 * (2.0f64.powi(2) + 0.4f64.powi(2)).sqrt() / 2.0;
    let centre = f64::from(frame.depth.get_pixel(80, 60).0[0]);
    // Pixel (80, 60) is half a pixel off the principal point (79.5, 59.5).
    assert!((centre - want).abs() < 2e-3, "{centre} vs {want}");
}

#[test]
fn poses_are_camera_to_world() {
    // Back-projecting a pixel with its depth and mapping it with world_from_camera lands on the
    // surface it shows (here the wall x = 4 or the floor z = 0), for a rotated, raised camera.
    let scene = test_scene();
    let eye = Vector3::new(1.2, 0.8, 1.6);
    let pose = look_at(eye, Vector3::new(4.0, 2.2, 0.7), 0.2);
    let frame = render(&scene, &K, &pose, &quiet(), 1.0, 0);
    let mut wall = 0;
    for v in (0..K.height).step_by(7) {
        for u in (0..K.width).step_by(7) {
            let z = f64::from(frame.depth.get_pixel(u, v).0[0]);
            let world = pose * nalgebra::Point3::from(K.unproject(f64::from(u), f64::from(v), z));
            match SemanticClass::from_id(frame.labels.get_pixel(u, v).0[0]) {
                Some(SemanticClass::Floor) => assert!(world.z.abs() < 1e-3, "{world}"),
                Some(SemanticClass::Wall) => {
                    let on_a_wall = [
                        world.x,
                        4.0 - world.x,
                        world.y,
                        3.0 - world.y,
                        2.5 - world.z,
                    ]
                    .iter()
                    .any(|d| d.abs() < 1e-3);
                    assert!(on_a_wall, "{world}");
                    wall += 1;
                }
                Some(SemanticClass::SmallStructure) => assert!(
                    (world.x - 2.9).abs() < 1e-3
                        || (world.z - 1.5).abs() < 1e-3
                        || (world.y - 1.25).abs() < 1e-3
                        || (world.y - 1.75).abs() < 1e-3,
                    "{world}"
                ),
                other => panic!("unexpected label {other:?}"),
            }
        }
    }
    assert!(wall > 50);
}

#[test]
fn shadows_darken_what_the_box_hides_from_the_light() {
    let scene = test_scene();
    let eye = Vector3::new(0.5, 1.5, 1.0);
    // Look at the floor behind the box as seen from the light at (1, 1, 2.3).
    let pose = look_at(eye, Vector3::new(3.4, 1.6, 0.0), 0.0);
    let lit = render(&scene, &K, &pose, &quiet(), 1.0, 0);
    let unlit = render(
        &scene,
        &K,
        &pose,
        &RenderConfig {
            shadows: false,
            ..quiet()
        },
        1.0,
        0,
    );
    let sum =
        |f: &cnnslam_synth::RenderedFrame| f.rgb.pixels().map(|p| u64::from(p.0[0])).sum::<u64>();
    assert!(sum(&lit) < sum(&unlit), "shadows remove light");
    assert_eq!(lit.depth, unlit.depth);
}

#[test]
fn identical_configs_give_identical_frames_and_seeds_change_them() {
    let mut config = preset("office0").expect("preset");
    config.frames = 3;
    config.width = Some(80);
    config.height = Some(60);
    let a = Synthesizer::new(config.clone(), None).expect("synth");
    let b = Synthesizer::new(config.clone(), None).expect("synth");
    for i in 0..3 {
        let (fa, fb) = (a.render_frame(i), b.render_frame(i));
        assert_eq!(fa.rgb, fb.rgb);
        assert_eq!(fa.depth, fb.depth);
        assert_eq!(fa.labels, fb.labels);
        assert_eq!(a.poses()[i], b.poses()[i]);
    }
    config.seed += 1;
    let c = Synthesizer::new(config, None).expect("synth");
    assert_ne!(c.render_frame(0).rgb, a.render_frame(0).rgb);
}

#[test]
fn every_preset_is_a_full_furnished_sequence_with_clear_camera_paths() {
    for (name, _) in PRESETS {
        let config = preset(name).expect("preset");
        assert!(
            config.frames >= 300 && (config.fps - 30.0).abs() < 1e-9,
            "{name}"
        );
        let replay = config
            .trajectory
            .file
            .as_deref()
            .and_then(cnnslam_synth::embedded_trajectory)
            .map(cnnslam_dataset_free_parse);
        let synth = Synthesizer::new(config, replay.as_deref()).expect("synth");
        let scene = synth.scene();
        assert!(
            scene.objects.len() >= 60,
            "{name}: {} objects",
            scene.objects.len()
        );
        let props = scene
            .objects
            .iter()
            .filter(|o| o.class == SemanticClass::SmallStructure)
            .count();
        assert!(props >= 24, "{name}: {props} props");
        for p in synth.poses() {
            let c = p.translation.vector.map(|v| v as f32);
            assert!(
                !scene.inside_object(&c, 0.2),
                "{name}: camera inside furniture at {c}"
            );
            assert!(
                (0..3).all(|i| c[i] > 0.3 && c[i] < scene.size[i] - 0.3),
                "{name}: camera near the shell at {c}"
            );
        }
        let path: f64 = synth
            .poses()
            .windows(2)
            .map(|w| (w[1].translation.vector - w[0].translation.vector).norm())
            .sum();
        if name == "rotation" {
            assert!(path < 1e-9, "rotation must not translate");
        } else {
            assert!(path > 0.3, "{name}: the camera moves ({path:.2} m)");
        }
    }
}

/// TUM trajectory lines without the dataset crate (the synth crate does not depend on it).
fn cnnslam_dataset_free_parse(text: &str) -> Vec<(f64, cnnslam_core::Pose)> {
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l
                .split_whitespace()
                .map(|t| t.parse().expect("number"))
                .collect();
            let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                v[7], v[4], v[5], v[6],
            ));
            (
                v[0],
                cnnslam_core::Pose::from_parts(nalgebra::Translation3::new(v[1], v[2], v[3]), q),
            )
        })
        .collect()
}

/// The four-ray walk used for sub-samples finds exactly what four single-ray walks find.
#[test]
fn packet_intersection_equals_single_rays() {
    let mut config = preset("living0").expect("preset");
    config.frames = 2;
    let synth = Synthesizer::new(config, None).expect("synth");
    let scene = synth.scene();
    let pose = synth.poses()[1];
    let origin = pose.translation.vector.map(|v| v as f32);
    let k = synth.intrinsics();
    let mut compared = 0;
    for v in (0..k.height).step_by(9) {
        for u in (0..k.width).step_by(9) {
            let rays =
                [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)].map(|(du, dv)| {
                    let d = pose.rotation * k.ray(f64::from(u) + du, f64::from(v) + dv);
                    cnnslam_synth::Ray::new(origin, d.map(|x| x as f32))
                });
            let packet = scene.intersect4(&rays);
            for (ray, hit) in rays.iter().zip(packet) {
                let single = scene.intersect(ray).expect("inside the room");
                let hit = hit.expect("inside the room");
                assert_eq!(
                    (hit.t.to_bits(), hit.class),
                    (single.t.to_bits(), single.class)
                );
                if hit.surface_id != single.surface_id {
                    // Only an exact tie between touching faces may go either way.
                    let other = &scene.objects[(single.surface_id / 8) as usize];
                    let t = other.shape.intersect(ray, f32::INFINITY).expect("tie").t;
                    assert_eq!(t.to_bits(), hit.t.to_bits());
                }
                compared += 1;
            }
        }
    }
    assert!(compared > 10_000);
}

/// Training views: the requested number, inside the room and clear of furniture, nothing closer
/// than 0.6 m on the optical axis, full depth coverage, and reproducible.
#[test]
fn random_views_for_training_data() {
    let mut config = preset("office2").expect("preset");
    config.width = Some(64);
    config.height = Some(48);
    let synth = Synthesizer::new(config.clone(), None)
        .expect("synth")
        .with_random_views(40, 99, &ViewSpread::default());
    assert_eq!(synth.poses().len(), 40);
    assert_eq!(synth.config().frames, 40);
    let again = Synthesizer::new(config, None)
        .expect("synth")
        .with_random_views(40, 99, &ViewSpread::default());
    assert_eq!(synth.poses(), again.poses());
    let scene = synth.scene();
    for (i, pose) in synth.poses().iter().enumerate() {
        let c = pose.translation.vector.map(|v| v as f32);
        assert!(!scene.inside_object(&c, 0.3));
        assert!((0..3).all(|k| c[k] > 0.3 && c[k] < scene.size[k] - 0.3));
        let f = synth.render_frame(i);
        assert!(f.depth.pixels().all(|d| d.0[0] > 0.0), "view {i} has holes");
        assert!(
            f.depth.get_pixel(32, 24).0[0] >= 0.55,
            "view {i} faces a surface too close"
        );
    }
}

/// A wider spread of training views (a hand-held camera's roll and steep looks down): every
/// view's elevation and roll within the spread, and the spread used, views beyond the default's
/// 5.7° of roll and 46° down; the default spread keeps within its own.
#[test]
fn random_views_within_their_spread() {
    let mut config = preset("office2").expect("preset");
    config.width = Some(32);
    config.height = Some(24);
    let elevation_and_roll = |spread: &ViewSpread| -> Vec<(f64, f64)> {
        Synthesizer::new(config.clone(), None)
            .expect("synth")
            .with_random_views(200, 7, spread)
            .poses()
            .iter()
            .map(|p| {
                let axis = p.rotation * Vector3::z();
                let right = p.rotation * Vector3::x();
                (axis.z.asin(), right.z.asin())
            })
            .collect()
    };
    let wide = ViewSpread {
        max_down: 75f64.to_radians(),
        max_up: 0.2,
        max_roll: 45f64.to_radians(),
    };
    for spread in [ViewSpread::default(), wide] {
        let views = elevation_and_roll(&spread);
        assert_eq!(views.len(), 200);
        for &(e, r) in &views {
            assert!(
                e >= -spread.max_down - 1e-9 && e <= spread.max_up + 1e-9,
                "elevation {e}"
            );
            assert!(r.abs() <= spread.max_roll + 1e-9, "roll {r}");
        }
        let (steep, rolled) = (
            views.iter().filter(|v| v.0 < -0.85).count(),
            views.iter().filter(|v| v.1.abs() > 0.15).count(),
        );
        if spread == wide {
            assert!(steep > 10 && rolled > 50, "{steep} steep, {rolled} rolled");
        } else {
            assert_eq!((steep, rolled), (0, 0));
        }
    }
    let bad = ViewSpread {
        max_down: -0.3,
        max_up: -0.4,
        max_roll: 0.1,
    };
    assert!(bad.check().is_err_and(|why| why.contains("empty")));
    assert!(ViewSpread {
        max_roll: 2.0,
        ..wide
    }
    .check()
    .is_err());
    assert!(ViewSpread {
        max_up: 1.6,
        ..wide
    }
    .check()
    .is_err());
}

/// The camera of the moving-shutter tests: at (2, 1.5, 1.25) looking along +x at the box,
/// turning about the vertical at 1 rad/s; its left edge (y = 1.75) is at u ≈ 46.2 at t = 0.
fn turning(t: f64) -> cnnslam_core::Pose {
    let eye = Vector3::new(2.0, 1.5, 1.25);
    look_at(eye, eye + Vector3::new(t.cos(), t.sin(), 0.0), 0.0)
}

/// Where along `row` the green channel, in linear light, crosses `share` of the way from the
/// wall (u = 20) to the box (u = 70), to a tenth of a pixel by linear interpolation.
fn crossing(frame: &cnnslam_synth::RenderedFrame, row: u32, share: f64) -> f64 {
    let linear = |u: u32| {
        let v = f64::from(frame.rgb.get_pixel(u, row).0[1]) / 255.0;
        if v <= 0.040_45 {
            v / 12.92
        } else {
            ((v + 0.055) / 1.055).powf(2.4)
        }
    };
    let (wall, boxed) = (linear(20), linear(70));
    let level = wall + share * (boxed - wall);
    for u in 20..70 {
        let (a, b) = (linear(u), linear(u + 1));
        if (a - level) * (b - level) <= 0.0 && a != b {
            return f64::from(u) + (level - a) / (b - a);
        }
    }
    panic!("no crossing of {share} on row {row}");
}

fn moving(exposure_secs: f64, readout_secs: f64) -> cnnslam_synth::RenderedFrame {
    let shutter = cnnslam_synth::Shutter {
        pose_at: &turning,
        exposure_secs,
        readout_secs,
        samples: 32,
    };
    let config = RenderConfig {
        supersample: false,
        shadows: false,
        ..quiet()
    };
    cnnslam_synth::render_moving(&test_scene(), &K, &shutter, &config, 1.0, 0)
}

/// Motion blur of a moving edge, hand-computed: turning at 1 rad/s for 0.1 s moves the edge
/// (33 px left of the centre, so by f · (1 + (33/f)²) = 129 px per radian) by 12.9 px, and a
/// box blur of that length takes the linear intensity from 10 % to 90 % of the step over
/// 0.8 × 12.9 = 10.3 px, centred on the edge's mid-exposure position.
#[test]
fn motion_blur_spreads_a_moving_edge_over_the_distance_it_moves() {
    let still = moving(0.0, 0.0);
    let sharp = crossing(&still, 59, 0.9) - crossing(&still, 59, 0.1);
    assert!(sharp.abs() < 1.5, "a still edge is sharp: {sharp:.2} px");
    let blurred = moving(0.1, 0.0);
    let width = crossing(&blurred, 59, 0.9) - crossing(&blurred, 59, 0.1);
    assert!(
        (width.abs() - 10.3).abs() < 1.0,
        "10–90 % width {width:.2} px"
    );
    let (middle, edge) = (crossing(&blurred, 59, 0.5), crossing(&still, 59, 0.5));
    assert!(
        (middle - edge).abs() < 0.7,
        "centre {middle:.2} against {edge:.2}"
    );
}

/// A rolling shutter read out over 0.1 s while turning at 1 rad/s: rows 30 and 90 are exposed
/// 60/119 × 0.1 s apart, so the vertical edge is 129 px/rad × 0.0504 rad = 6.5 px further along
/// on one than on the other; with a global shutter it is vertical.
#[test]
fn a_rolling_shutter_slants_a_vertical_edge_while_turning() {
    let global = moving(0.0, 0.0);
    let upright = crossing(&global, 90, 0.5) - crossing(&global, 30, 0.5);
    assert!(upright.abs() < 0.3, "{upright:.2} px");
    let rolling = moving(0.0, 0.1);
    let slant = crossing(&rolling, 90, 0.5) - crossing(&rolling, 30, 0.5);
    assert!((slant.abs() - 6.5).abs() < 0.7, "{slant:.2} px");
}

/// The `rpy` preset turns as fast as TUM's fr1/rpy (54°/s on average over its first 10 s) and
/// barely moves its centre.
#[test]
fn the_rpy_preset_turns_like_fr1_rpy() {
    let config = preset("rpy").expect("preset");
    let synth = Synthesizer::new(config, None).expect("synth");
    let poses = synth.poses();
    let rates: Vec<f64> = poses
        .windows(2)
        .map(|w| {
            (w[0].rotation.inverse() * w[1].rotation)
                .angle()
                .to_degrees()
                * 30.0
        })
        .collect();
    let mean = rates.iter().sum::<f64>() / rates.len() as f64;
    let path: f64 = poses
        .windows(2)
        .map(|w| (w[1].translation.vector - w[0].translation.vector).norm())
        .sum();
    assert!((45.0..65.0).contains(&mean), "{mean:.1}°/s");
    assert!(path < 1.0, "{path:.2} m");
}

/// The `relocalise` preset covers the lens from 4.0 s for 1 s: frames 120–149 (at 30 frames/s)
/// are black, the frames either side are not, and depth and poses go on.
#[test]
fn a_blackout_blacks_out_exactly_its_frames() {
    let mut config = cnnslam_synth::preset("relocalise").expect("preset");
    config.width = Some(64);
    config.height = Some(48);
    config.render.supersample = false;
    let s = cnnslam_synth::Synthesizer::new(config, None).expect("synth");
    let black = |i: usize| s.render_frame(i).rgb.pixels().all(|p| p.0 == [0, 0, 0]);
    assert!(!black(119));
    assert!(black(120));
    assert!(black(149));
    assert!(!black(150));
    assert!(s.render_frame(130).depth.pixels().any(|d| d.0[0] > 0.0));
}

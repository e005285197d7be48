//! Camera paths: smooth hand-held motion, replays of real TUM motion, pure rotation and a
//! closed loop. Poses are `world_from_camera` in the room frame (z up; camera x right, y down,
//! z forward), one per frame.

use cnnslam_core::Pose;
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

/// Which kind of path to generate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PathKind {
    /// A smooth hand-held walk looking at the room's walls and furniture.
    Handheld,
    /// The relative motion of a real TUM ground-truth trajectory, placed in the room.
    Replay,
    /// Pure rotation about the camera centre (no baseline).
    Rotation,
    /// A loop that ends exactly where and as it started.
    Loop,
    /// A hand-held camera turned about all three axes in turn, fast, as in TUM's fr1/rpy.
    Rpy,
    /// A lap along the walls looking out at them, from facing a corner back to it: the start
    /// is seen again only at the end (a loop closure after the whole path's drift).
    Revisit,
}

/// Settings of a path.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectoryConfig {
    pub kind: PathKind,
    /// Speed factor for generated paths (1 = ICL-NUIM-like hand-held pace).
    pub speed: f64,
    /// For `replay`: a TUM trajectory file name (an embedded one, or a path).
    pub file: Option<String>,
    /// For `replay`: seconds to skip from the start of the file.
    pub start_secs: f64,
    /// Camera height above the floor, metres.
    pub height: f64,
    /// For `loop`: how many times round the room (the frames are shared between the laps;
    /// each lap ends where the path began).
    pub laps: u32,
}

impl Default for TrajectoryConfig {
    fn default() -> Self {
        Self {
            kind: PathKind::Handheld,
            speed: 1.0,
            file: None,
            start_secs: 0.0,
            height: 1.35,
            laps: 1,
        }
    }
}

/// `world_from_camera` for a camera at `eye` looking at `target`, with `roll` about the optical
/// axis; the world's up is +z.
#[must_use]
pub fn look_at(eye: Vector3<f64>, target: Vector3<f64>, roll: f64) -> Pose {
    let forward = (target - eye).normalize();
    let right = forward.cross(&Vector3::z()).normalize();
    let down = forward.cross(&right);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[right, down, forward]));
    let rolled = r * Rotation3::from_axis_angle(&Vector3::z_axis(), roll);
    Pose::from_parts(
        Translation3::from(eye),
        UnitQuaternion::from_rotation_matrix(&rolled),
    )
}

/// The unit vector at azimuth `yaw` (from +x towards +y) and elevation `pitch`, radians.
#[must_use]
pub fn direction(yaw: f64, pitch: f64) -> Vector3<f64> {
    Vector3::new(
        yaw.cos() * pitch.cos(),
        yaw.sin() * pitch.cos(),
        pitch.sin(),
    )
}

/// A sum of a few slow sinusoids with random phases: smooth, bounded by `amplitude`.
struct Wobble {
    terms: Vec<(f64, f64, f64)>,
}

impl Wobble {
    fn new(rng: &mut impl Rng, amplitude: f64, min_hz: f64, max_hz: f64) -> Self {
        let weights = [0.55, 0.3, 0.15];
        Self {
            terms: weights
                .iter()
                .map(|w| {
                    (
                        amplitude * w,
                        TAU * rng.random_range(min_hz..max_hz),
                        rng.random_range(0.0..TAU),
                    )
                })
                .collect(),
        }
    }

    fn at(&self, t: f64) -> f64 {
        self.terms
            .iter()
            .map(|(a, w, p)| a * (w * t + p).sin())
            .sum()
    }
}

/// Hand tremor: millimetre and sub-degree jitter at a few hertz.
struct Tremor {
    position: [Wobble; 3],
    angle: [Wobble; 3],
}

impl Tremor {
    fn new(rng: &mut impl Rng) -> Self {
        Self {
            position: [0, 1, 2].map(|_| Wobble::new(rng, 0.002, 1.0, 3.0)),
            angle: [0, 1, 2].map(|_| Wobble::new(rng, 0.15_f64.to_radians(), 1.0, 3.0)),
        }
    }

    fn apply(&self, pose: &Pose, t: f64) -> Pose {
        let dp = Vector3::new(
            self.position[0].at(t),
            self.position[1].at(t),
            self.position[2].at(t),
        );
        let da = Vector3::new(
            self.angle[0].at(t),
            self.angle[1].at(t),
            self.angle[2].at(t),
        );
        let jitter = Pose::from_parts(Translation3::from(dp), UnitQuaternion::from_scaled_axis(da));
        // Jitter in the camera frame, as a hand shakes the camera itself.
        pose * jitter
    }
}

/// The free box in which cameras may move: the room shrunk by `margin` (but never empty).
fn free_region(room: &Vector3<f64>, margin: f64) -> (Vector3<f64>, Vector3<f64>) {
    let centre = room * 0.5;
    let half = room.map(|s| (s * 0.5 - margin).max(0.15));
    (centre, half)
}

/// A smooth hand-held path inside `room`: the camera drifts about the room's middle and pans
/// across the walls and the furniture along them.
pub fn handheld(
    room: &Vector3<f64>,
    frames: usize,
    fps: f64,
    config: &TrajectoryConfig,
    rng: &mut impl Rng,
) -> Vec<Pose> {
    let (centre, half) = free_region(room, 1.1);
    let s = config.speed;
    let px = Wobble::new(rng, half.x * 0.8, 0.03 * s, 0.09 * s);
    let py = Wobble::new(rng, half.y * 0.8, 0.03 * s, 0.09 * s);
    let pz = Wobble::new(rng, 0.12, 0.05 * s, 0.12 * s);
    let yaw0 = rng.random_range(0.0..TAU);
    // A pan of about ±55° at a few hundredths of a hertz: ICL-NUIM's hand-held paths turn by
    // tens of degrees over ten seconds while drifting about a metre.
    let yaw = Wobble::new(rng, 1.0, 0.05 * s, 0.12 * s);
    let pitch = Wobble::new(rng, 0.15, 0.05 * s, 0.15 * s);
    let roll = Wobble::new(rng, 0.04, 0.05 * s, 0.15 * s);
    let tremor = Tremor::new(rng);
    (0..frames)
        .map(|i| {
            #[expect(clippy::cast_precision_loss)]
            let t = i as f64 / fps;
            let eye = Vector3::new(
                centre.x + px.at(t),
                centre.y + py.at(t),
                config.height + pz.at(t),
            );
            let (a, e) = (yaw0 + yaw.at(t), -0.25 + pitch.at(t));
            let dir = direction(a, e);
            tremor.apply(&look_at(eye, eye + dir, roll.at(t)), t)
        })
        .collect()
}

/// Pure rotation about a fixed centre: a slow pan of about ±55° with some tilt.
pub fn rotation(
    room: &Vector3<f64>,
    frames: usize,
    fps: f64,
    config: &TrajectoryConfig,
    rng: &mut impl Rng,
) -> Vec<Pose> {
    let eye = Vector3::new(room.x * 0.5, room.y * 0.5, config.height);
    let yaw0 = rng.random_range(0.0..TAU);
    #[expect(clippy::cast_precision_loss)]
    let duration = frames.max(2) as f64 / fps;
    let pitch = Wobble::new(rng, 0.15, 0.05, 0.15);
    (0..frames)
        .map(|i| {
            #[expect(clippy::cast_precision_loss)]
            let t = i as f64 / fps;
            let a = yaw0 + 0.95 * (TAU * t * config.speed / duration).sin();
            let e = -0.2 + pitch.at(t);
            let dir = direction(a, e);
            look_at(eye, eye + dir, 0.0)
        })
        .collect()
}

/// A hand-held camera swung about all three axes, as in TUM's fr1/rpy: yaw, pitch and roll
/// each a sum of three sinusoids of 0.3–0.7 Hz (times `speed`) with amplitudes of 25°, 19° and
/// 19°, about a view slightly down into the room from its middle, the centre wandering by a
/// few centimetres, with hand tremor. At `speed` 1 the mean angular speed is about 55°/s, as
/// fr1/rpy's first 10 s (54°/s; tests/renderer.rs measures it).
pub fn rpy(
    room: &Vector3<f64>,
    frames: usize,
    fps: f64,
    config: &TrajectoryConfig,
    rng: &mut impl Rng,
) -> Vec<Pose> {
    let eye = Vector3::new(room.x * 0.5, room.y * 0.5, config.height);
    let yaw0 = rng.random_range(0.0..TAU);
    let (lo, hi) = (0.3 * config.speed, 0.7 * config.speed);
    let yaw = Wobble::new(rng, 25f64.to_radians(), lo, hi);
    let pitch = Wobble::new(rng, 19f64.to_radians(), lo, hi);
    let roll = Wobble::new(rng, 19f64.to_radians(), lo, hi);
    let wander = [0, 1, 2].map(|_| Wobble::new(rng, 0.04, 0.1, 0.3));
    let tremor = Tremor::new(rng);
    (0..frames)
        .map(|i| {
            #[expect(clippy::cast_precision_loss)]
            let t = i as f64 / fps;
            let centre = eye + Vector3::new(wander[0].at(t), wander[1].at(t), wander[2].at(t));
            let dir = direction(yaw0 + yaw.at(t), -0.3 + pitch.at(t));
            tremor.apply(&look_at(centre, centre + dir, roll.at(t)), t)
        })
        .collect()
}

/// One lap of an ellipse about the room's middle, looking across the room (at a point that
/// circles the centre, so the view sweeps the far walls and the furniture along them, as when
/// walking round a table); the last frame has exactly the pose of the first.
pub fn closed_loop(
    room: &Vector3<f64>,
    frames: usize,
    config: &TrajectoryConfig,
    rng: &mut impl Rng,
) -> Vec<Pose> {
    let (centre, half) = free_region(room, 1.1);
    let phase0 = rng.random_range(0.0..TAU);
    let look_ahead = rng.random_range(0.4..0.9);
    let laps = f64::from(config.laps.max(1));
    lap(frames, phase0, laps, |a, f| {
        // Height wobble that is periodic over the lap, so that the loop closes exactly.
        let z = config.height + 0.05 * (TAU * f * 2.0).sin();
        let eye = Vector3::new(
            centre.x + half.x * 0.7 * a.cos(),
            centre.y + half.y * 0.7 * a.sin(),
            z,
        );
        // The target runs ahead of the camera on a small circle about the centre.
        let target = Vector3::new(
            centre.x + 0.3 * half.x * (a + look_ahead).cos(),
            centre.y + 0.3 * half.y * (a + look_ahead).sin(),
            config.height - 0.5,
        );
        look_at(eye, target, 0.0)
    })
}

/// `laps` laps in `frames` poses, `pose_at(angle, fraction)` at the angles
/// `phase0 + 2π laps f` for fractions `f` from 0 to 1 of the whole path, `fraction` being the
/// one of the lap (the last pose at the first's angle).
fn lap(frames: usize, phase0: f64, laps: f64, pose_at: impl Fn(f64, f64) -> Pose) -> Vec<Pose> {
    let n = frames.max(2) - 1;
    (0..frames)
        .map(|i| {
            #[expect(clippy::cast_precision_loss)]
            let f = i as f64 / n as f64;
            let turns = laps * f;
            // The path's last pose ends its lap (fraction 1), the others start theirs at 0.
            let within = if i == n { 1.0 } else { turns.fract() };
            pose_at(phase0 + TAU * turns, within)
        })
        .collect()
}

/// [`PathKind::Revisit`]: the camera walks once round the room on an ellipse at 0.6 of the
/// free half-extents, looking out at the walls 30° ahead of its outward direction and 0.3 m
/// down, starting (and ending, with the same pose) facing one of the room's corners.
pub fn revisit(
    room: &Vector3<f64>,
    frames: usize,
    config: &TrajectoryConfig,
    rng: &mut impl Rng,
) -> Vec<Pose> {
    let (centre, half) = free_region(room, 1.1);
    // Facing a corner at the start: the outward direction 30° short of a diagonal.
    let corner = f64::from(rng.random_range(0u8..4));
    let phase0 = std::f64::consts::FRAC_PI_4 + corner * std::f64::consts::FRAC_PI_2 - 0.5;
    lap(frames, phase0, 1.0, |a, f| {
        let z = config.height + 0.05 * (TAU * f * 3.0).sin();
        let eye = Vector3::new(
            centre.x + half.x * 0.6 * a.cos(),
            centre.y + half.y * 0.6 * a.sin(),
            z,
        );
        let target = eye + Vector3::new(1.5 * (a + 0.5).cos(), 1.5 * (a + 0.5).sin(), -0.3);
        look_at(eye, target, 0.0)
    })
}

/// Interpolates a stamped trajectory at time `t` (linear in translation, slerp in rotation);
/// `None` outside its time span.
#[must_use]
pub fn interpolate(stamped: &[(f64, Pose)], t: f64) -> Option<Pose> {
    let i = stamped.partition_point(|(s, _)| *s <= t);
    if i == 0 || i > stamped.len() {
        return None;
    }
    if i == stamped.len() {
        return ((t - stamped[i - 1].0).abs() < 1e-9).then_some(stamped[i - 1].1);
    }
    let ((t0, a), (t1, b)) = (&stamped[i - 1], &stamped[i]);
    let f = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
    let translation = a.translation.vector.lerp(&b.translation.vector, f);
    let rotation = a.rotation.slerp(&b.rotation, f);
    Some(Pose::from_parts(Translation3::from(translation), rotation))
}

/// Samples a real trajectory at `fps` from `start_secs` and re-expresses it relative to its
/// first pose. Fails if the file does not cover `frames` frames.
pub fn relative_replay(
    stamped: &[(f64, Pose)],
    frames: usize,
    fps: f64,
    start_secs: f64,
) -> Result<Vec<Pose>, String> {
    let Some(&(t_first, _)) = stamped.first() else {
        return Err("the trajectory is empty".into());
    };
    let t0 = t_first + start_secs;
    let mut out = Vec::with_capacity(frames);
    let mut first_inv: Option<Pose> = None;
    for i in 0..frames {
        #[expect(clippy::cast_precision_loss)]
        let t = t0 + i as f64 / fps;
        #[expect(clippy::cast_precision_loss)]
        let pose = interpolate(stamped, t).ok_or_else(|| {
            let span = stamped.last().map_or(0.0, |l| l.0 - t_first);
            format!("the trajectory covers {span:.2} s, but {frames} frames at {fps} Hz from {start_secs} s need {:.2} s", start_secs + (frames.max(1) - 1) as f64 / fps)
        })?;
        let inv = *first_inv.get_or_insert_with(|| pose.inverse());
        out.push(inv * pose);
    }
    Ok(out)
}

/// Places a relative motion (poses in the first camera's frame) into the room: the first camera
/// looks level-ish at yaw `yaw`, slightly down, and the path's bounding box is centred in the
/// room at `height`. Returns the poses and the room size needed to keep `margin` to the walls.
#[must_use]
pub fn place_replay(
    relative: &[Pose],
    room: &Vector3<f64>,
    height: f64,
    margin: f64,
    rng: &mut impl Rng,
) -> (Vec<Pose>, Vector3<f64>) {
    let mut best: Option<(f64, Vec<Pose>, Vector3<f64>)> = None;
    let yaw_offset = rng.random_range(0.0..TAU);
    for k in 0..8 {
        let yaw = yaw_offset + f64::from(k) * PI / 4.0;
        let dir = Vector3::new(yaw.cos(), yaw.sin(), -0.35);
        let start = look_at(Vector3::zeros(), dir, 0.0);
        let poses: Vec<Pose> = relative.iter().map(|p| start * p).collect();
        let (mut lo, mut hi) = (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        );
        for p in &poses {
            lo = lo.inf(&p.translation.vector);
            hi = hi.sup(&p.translation.vector);
        }
        let extent = hi - lo;
        let needed = Vector3::new(
            room.x.max(extent.x + 2.0 * margin),
            room.y.max(extent.y + 2.0 * margin),
            room.z.max(extent.z + 1.0),
        );
        let growth = (needed - room).sum();
        if best.as_ref().is_none_or(|b| growth < b.0) {
            let shift = Vector3::new(needed.x * 0.5, needed.y * 0.5, height)
                - Vector3::new(
                    (lo.x + hi.x) * 0.5,
                    (lo.y + hi.y) * 0.5,
                    (lo.z + hi.z) * 0.5,
                );
            let placed = poses
                .iter()
                .map(|p| {
                    Pose::from_parts(Translation3::from(p.translation.vector + shift), p.rotation)
                })
                .collect();
            best = Some((growth, placed, needed));
        }
    }
    let (_, poses, size) = best.unwrap_or((0.0, Vec::new(), *room));
    (poses, size)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_pcg::Pcg64Mcg;

    #[test]
    fn look_at_points_the_optical_axis_at_the_target() {
        let eye = Vector3::new(1.0, 2.0, 1.5);
        let target = Vector3::new(3.0, 2.0, 1.5);
        let pose = look_at(eye, target, 0.0);
        let forward = pose.rotation * Vector3::z();
        assert!((forward - Vector3::x()).norm() < 1e-12);
        // Image "down" is world down for a level camera.
        let down = pose.rotation * Vector3::y();
        assert!((down + Vector3::z()).norm() < 1e-12);
        assert!((pose.rotation.to_rotation_matrix().matrix().determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn the_loop_closes_and_rotation_keeps_the_centre() {
        let room = Vector3::new(5.0, 4.0, 2.7);
        let mut rng = Pcg64Mcg::seed_from_u64(3);
        let cfg = TrajectoryConfig::default();
        let lap = closed_loop(&room, 300, &cfg, &mut rng);
        let (a, b) = (lap[0], lap[299]);
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-9);
        assert!(a.rotation.angle_to(&b.rotation) < 1e-9);
        let rot = rotation(&room, 300, 30.0, &cfg, &mut rng);
        assert!(rot
            .iter()
            .all(|p| (p.translation.vector - rot[0].translation.vector).norm() < 1e-12));
        let angle = rot
            .iter()
            .map(|p| p.rotation.angle_to(&rot[0].rotation))
            .fold(0.0, f64::max);
        assert!(
            angle > 0.5,
            "the rotation preset must actually rotate ({angle} rad)"
        );
    }

    #[test]
    fn three_laps_pass_the_start_three_times_on_one_path() {
        let room = Vector3::new(5.0, 4.0, 2.7);
        let one = closed_loop(&room, 301, &TrajectoryConfig::default(), &mut rng_of(9));
        let cfg = TrajectoryConfig {
            laps: 3,
            ..TrajectoryConfig::default()
        };
        let three = closed_loop(&room, 901, &cfg, &mut rng_of(9));
        // Every lap is the single lap again: frame 300 k + j of three is frame j of one.
        for lap in 0..3 {
            for j in [0, 75, 150, 299] {
                let (a, b) = (one[j], three[300 * lap + j]);
                assert!(
                    (a.translation.vector - b.translation.vector).norm() < 1e-9,
                    "lap {lap} frame {j}"
                );
                assert!(a.rotation.angle_to(&b.rotation) < 1e-9);
            }
        }
        assert!((three[900].translation.vector - three[0].translation.vector).norm() < 1e-9);
    }

    fn rng_of(seed: u64) -> Pcg64Mcg {
        Pcg64Mcg::seed_from_u64(seed)
    }

    #[test]
    fn handheld_stays_inside_the_room_at_a_realistic_pace() {
        let room = Vector3::new(5.0, 4.0, 2.7);
        let mut rng = Pcg64Mcg::seed_from_u64(9);
        let path = handheld(&room, 300, 30.0, &TrajectoryConfig::default(), &mut rng);
        for p in &path {
            let t = p.translation.vector;
            assert!(
                t.x > 0.5
                    && t.y > 0.5
                    && t.x < room.x - 0.5
                    && t.y < room.y - 0.5
                    && t.z > 1.0
                    && t.z < 1.8
            );
        }
        let max_step = path
            .windows(2)
            .map(|w| (w[1].translation.vector - w[0].translation.vector).norm())
            .fold(0.0, f64::max);
        let max_turn = path
            .windows(2)
            .map(|w| w[1].rotation.angle_to(&w[0].rotation))
            .fold(0.0, f64::max);
        // At 30 Hz: below 3 cm and 2° per frame, like a hand-held sensor.
        assert!(
            max_step < 0.03 && max_turn < 2f64.to_radians(),
            "{max_step} {max_turn}"
        );
    }

    #[test]
    fn replay_keeps_relative_motion() {
        let stamped: Vec<(f64, Pose)> = (0..200)
            .map(|i| {
                let t = f64::from(i) * 0.01;
                (
                    100.0 + t,
                    Pose::from_parts(
                        Translation3::new(t, 0.5 * t, 0.0),
                        UnitQuaternion::from_euler_angles(0.1, 0.2 * t, 0.3),
                    ),
                )
            })
            .collect();
        let rel = relative_replay(&stamped, 30, 30.0, 0.5).expect("covered");
        assert!(rel[0].translation.vector.norm() < 1e-12);
        let a = interpolate(&stamped, 100.5).expect("in range");
        let b = interpolate(&stamped, 100.5 + 10.0 / 30.0).expect("in range");
        let want = a.inverse() * b;
        assert!((rel[10].translation.vector - want.translation.vector).norm() < 1e-9);
        assert!(relative_replay(&stamped, 100, 30.0, 0.0).is_err());
    }
}

//! Sequence settings (the presets of `configs/synth/`) and the [`Synthesizer`] that turns them
//! into a room, a camera path and rendered frames.

use cnnslam_core::{Intrinsics, Pose, ICL_NUIM, TUM_FR3};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use crate::geometry::Vec3;
use crate::layout::{self, RoomConfig};
use crate::render::{render, render_moving, RenderConfig, RenderedFrame, Shutter};
use crate::scene::Scene;
use crate::sensor::{auto_exposure, jpeg_round_trip, kinect_depth};
use crate::trajectory::{self, PathKind, TrajectoryConfig};

/// Errors from building a synthetic sequence.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// The preset text is not valid.
    #[error("invalid synthetic-sequence config {source_name}: {message}")]
    Config {
        source_name: String,
        message: String,
    },
    /// The camera path cannot be built as asked.
    #[error("camera path: {0}")]
    Trajectory(String),
}

/// The camera a sequence is rendered with.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CameraModel {
    /// ICL-NUIM: fx 481.2, fy 480.0, cx 319.5, cy 239.5 at 640×480.
    Icl,
    /// TUM RGB-D freiburg3: fx 535.4, fy 539.2, cx 320.1, cy 247.6 at 640×480.
    TumFr3,
}

impl CameraModel {
    #[must_use]
    pub fn intrinsics(self) -> Intrinsics {
        match self {
            // ICL-NUIM publishes fy = −480 for its y-up renderer; these images are y-down.
            Self::Icl => Intrinsics {
                fy: ICL_NUIM.intrinsics.fy.abs(),
                ..ICL_NUIM.intrinsics
            },
            Self::TumFr3 => TUM_FR3.intrinsics,
        }
    }
}

/// Everything that defines a synthetic sequence; identical configs give identical sequences.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SynthConfig {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Seed of the room, the path and the sensor noise.
    pub seed: u64,
    pub frames: usize,
    #[serde(default = "default_fps")]
    pub fps: f64,
    pub camera: CameraModel,
    /// Explicit intrinsics (from a calibration file); replace `camera` when set.
    #[serde(default)]
    pub intrinsics: Option<Intrinsics>,
    /// Output size; the intrinsics are rescaled to it.
    #[serde(default)]
    pub width: Option<u32>,
    #[serde(default)]
    pub height: Option<u32>,
    #[serde(default)]
    pub room: RoomConfig,
    #[serde(default)]
    pub trajectory: TrajectoryConfig,
    #[serde(default)]
    pub render: RenderConfig,
}

fn default_fps() -> f64 {
    30.0
}

impl SynthConfig {
    /// Parses a preset from TOML text; `source_name` is used in error messages.
    pub fn from_toml(text: &str, source_name: &str) -> Result<Self, SynthError> {
        let config: Self = toml::from_str(text).map_err(|e| SynthError::Config {
            source_name: source_name.to_owned(),
            message: e.to_string(),
        })?;
        config.validate(source_name)?;
        Ok(config)
    }

    fn validate(&self, source_name: &str) -> Result<(), SynthError> {
        let fail = |message: String| SynthError::Config {
            source_name: source_name.to_owned(),
            message,
        };
        if self.frames == 0 {
            return Err(fail("frames must be at least 1".into()));
        }
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return Err(fail(format!("fps must be positive, got {}", self.fps)));
        }
        for (name, v) in [("width", self.width), ("height", self.height)] {
            if v == Some(0) || v.is_some_and(|v| v > 8192) {
                return Err(fail(format!("{name} must be between 1 and 8192")));
            }
        }
        if (0..3)
            .any(|i| self.room.size_min[i] < 1.5 || self.room.size_max[i] < self.room.size_min[i])
        {
            return Err(fail(
                "room sizes must be at least 1.5 m and size_max ≥ size_min".into(),
            ));
        }
        if self.trajectory.laps == 0
            || (self.trajectory.laps > 1 && self.trajectory.kind != PathKind::Loop)
        {
            return Err(fail(format!(
                "laps = {}: a `loop` path takes 1 or more laps, other paths 1",
                self.trajectory.laps
            )));
        }
        if self.trajectory.kind == PathKind::Replay && self.trajectory.file.is_none() {
            return Err(fail("a replay trajectory needs `file`".into()));
        }
        crate::render::check_surface_detail(self.render.surface_detail)
            .map_err(|why| fail(format!("render.surface_detail {why}")))?;
        crate::render::check_daylight(self.render.daylight)
            .map_err(|why| fail(format!("render.daylight {why}")))?;
        Ok(())
    }

    /// The intrinsics of the rendered images.
    #[must_use]
    pub fn output_intrinsics(&self) -> Intrinsics {
        let k = self.intrinsics.unwrap_or_else(|| self.camera.intrinsics());
        let (w, h) = (
            self.width.unwrap_or(k.width),
            self.height.unwrap_or(k.height),
        );
        if (w, h) == (k.width, k.height) {
            k
        } else {
            k.resized(w, h)
        }
    }
}

/// How far random training views ([`Synthesizer::random_views`]) turn from a level camera,
/// radians. Hand-held cameras roll and look steeply down at desks (fr1/rpy: roll within ±45°,
/// down to 73°; docs/model.md), which the default spread leaves out.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewSpread {
    /// Steepest look down below the horizon.
    pub max_down: f64,
    /// Steepest look up above it.
    pub max_up: f64,
    /// Largest roll about the optical axis, either way.
    pub max_roll: f64,
}

impl Default for ViewSpread {
    /// The spread of the first training sets: 46° down to 11° up, roll within ±5.7°.
    fn default() -> Self {
        Self {
            max_down: 0.8,
            max_up: 0.2,
            max_roll: 0.1,
        }
    }
}

impl ViewSpread {
    /// `Err` with what is wrong: angles must be finite, at most 85° down or up (the camera
    /// must not look straight along the vertical, where its heading is undefined), the range
    /// of elevations not empty, and the roll at most 90°.
    pub fn check(&self) -> Result<(), String> {
        let limit = 85f64.to_radians();
        if ![self.max_down, self.max_up, self.max_roll]
            .iter()
            .all(|v| v.is_finite())
        {
            return Err("view angles must be finite".into());
        }
        if self.max_down.abs() > limit || self.max_up.abs() > limit {
            return Err("views may look at most 85° down or up".into());
        }
        if -self.max_down >= self.max_up {
            return Err("the views' elevation range is empty (down must lie below up)".into());
        }
        if !(0.0..=std::f64::consts::FRAC_PI_2).contains(&self.max_roll) {
            return Err("the views' roll must be 0° to 90°".into());
        }
        Ok(())
    }
}

/// A generated room and camera path, ready to render frame by frame.
#[derive(Clone, Debug)]
pub struct Synthesizer {
    config: SynthConfig,
    intrinsics: Intrinsics,
    scene: Scene,
    poses: Vec<Pose>,
    /// The exposure of each frame (drift times auto exposure).
    exposures: Vec<f32>,
}

impl Synthesizer {
    /// Builds the room and the path. `replay` is the stamped trajectory a `replay` path follows.
    pub fn new(config: SynthConfig, replay: Option<&[(f64, Pose)]>) -> Result<Self, SynthError> {
        let mut rng = Pcg64Mcg::seed_from_u64(config.seed);
        let mut size = layout::random_size(&config.room, &mut rng).map(f64::from);
        let (frames, fps, t) = (config.frames, config.fps, &config.trajectory);
        let poses = match t.kind {
            PathKind::Handheld => trajectory::handheld(&size, frames, fps, t, &mut rng),
            PathKind::Rotation => trajectory::rotation(&size, frames, fps, t, &mut rng),
            PathKind::Loop => trajectory::closed_loop(&size, frames, t, &mut rng),
            PathKind::Rpy => trajectory::rpy(&size, frames, fps, t, &mut rng),
            PathKind::Revisit => trajectory::revisit(&size, frames, t, &mut rng),
            PathKind::Replay => {
                let stamped = replay.ok_or_else(|| {
                    SynthError::Trajectory("replay path without a trajectory".into())
                })?;
                let relative = trajectory::relative_replay(stamped, frames, fps, t.start_secs)
                    .map_err(SynthError::Trajectory)?;
                let (placed, needed) =
                    trajectory::place_replay(&relative, &size, t.height, 0.9, &mut rng);
                size = needed;
                placed
            }
        };
        #[expect(clippy::cast_possible_truncation)]
        let cameras: Vec<Vec3> = poses
            .iter()
            .map(|p| p.translation.vector.map(|v| v as f32))
            .collect();
        #[expect(clippy::cast_possible_truncation)]
        let scene = layout::generate(&config.room, size.map(|v| v as f32), &cameras, &mut rng);
        let mut synth = Self {
            intrinsics: config.output_intrinsics(),
            config,
            scene,
            poses,
            exposures: Vec::new(),
        };
        synth.exposures = synth.frame_exposures();
        Ok(synth)
    }

    /// The exposure of every frame: the slow drift of the preset, times what auto exposure
    /// makes of each scene's brightness (metered on a 40-pixel-wide render at exposure 1).
    fn frame_exposures(&self) -> Vec<f32> {
        let r = &self.config.render;
        #[expect(clippy::cast_possible_truncation)]
        let drift = |i: usize| {
            let t = self.timestamp(i) as f32;
            1.0 + r.exposure_drift
                * (std::f32::consts::TAU * t / r.exposure_period_secs.max(0.1)).sin()
        };
        let n = self.poses.len();
        if !r.auto_exposure.enabled {
            return (0..n).map(drift).collect();
        }
        let small = self.intrinsics.resized(40, 30);
        // The scene as the frames show it (clutter, daylight, vignetting), without the noise.
        let meter = RenderConfig {
            supersample: false,
            noise_sigma: 0.0,
            ..*r
        };
        let metered: Vec<f32> = (0..n)
            .map(|i| {
                let frame = render(&self.scene, &small, &self.poses[i], &meter, drift(i), 0);
                let sum: f32 = frame
                    .rgb
                    .as_raw()
                    .iter()
                    .map(|&v| crate::sensor::srgb_decode(f32::from(v) / 255.0))
                    .sum();
                #[expect(clippy::cast_precision_loss)]
                let mean = sum / frame.rgb.as_raw().len().max(1) as f32;
                mean
            })
            .collect();
        #[expect(clippy::cast_possible_truncation)]
        let dt = (1.0 / self.config.fps) as f32;
        auto_exposure(&metered, dt, &r.auto_exposure)
            .into_iter()
            .enumerate()
            .map(|(i, e)| e * drift(i))
            .collect()
    }

    /// The camera's velocity at frame `index` (`0 < index < frames − 1`) as a body twist per
    /// second `[v; ω]`: the central difference of the poses either side, which [`Self::pose_at`]
    /// interpolates between.
    #[must_use]
    pub fn velocity_at(&self, index: usize) -> nalgebra::Vector6<f64> {
        let p = &self.poses;
        cnnslam_core::se3::log(&(p[index - 1].inverse() * p[index + 1])) * (self.config.fps / 2.0)
    }

    /// `world_from_camera` `dt` seconds after frame `index`'s timestamp, interpolated along the
    /// path (extrapolated from the last or first step beyond its ends).
    #[must_use]
    pub fn pose_at(&self, index: usize, dt: f64) -> Pose {
        let n = self.poses.len();
        if n < 2 {
            return self
                .poses
                .get(index)
                .copied()
                .unwrap_or_else(Pose::identity);
        }
        let period = 1.0 / self.config.fps;
        #[expect(clippy::cast_precision_loss)]
        let t = index as f64 + dt / period;
        #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let i = (t.floor().max(0.0) as usize).min(n - 2);
        #[expect(clippy::cast_precision_loss)]
        let f = t - i as f64;
        let (a, b) = (&self.poses[i], &self.poses[i + 1]);
        let step = cnnslam_core::se3::log(&(a.inverse() * b));
        cnnslam_core::se3::renormalized(a * cnnslam_core::se3::exp(&(step * f)))
    }

    #[must_use]
    pub fn config(&self) -> &SynthConfig {
        &self.config
    }

    #[must_use]
    pub fn intrinsics(&self) -> Intrinsics {
        self.intrinsics
    }

    #[must_use]
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Ground-truth `world_from_camera` of every frame.
    #[must_use]
    pub fn poses(&self) -> &[Pose] {
        &self.poses
    }

    /// The timestamp of frame `index`, seconds.
    #[must_use]
    pub fn timestamp(&self, index: usize) -> f64 {
        #[expect(clippy::cast_precision_loss)]
        let i = index as f64;
        i / self.config.fps
    }

    /// Renders frame `index` with the preset's camera: its exposure (drift, auto exposure),
    /// motion blur and rolling shutter, sensor noise, JPEG and depth sensor.
    #[must_use]
    pub fn render_frame(&self, index: usize) -> RenderedFrame {
        let r = &self.config.render;
        let exposure = self.exposures.get(index).copied().unwrap_or(1.0);
        let noise_seed = self.config.seed ^ (index as u64 + 1).wrapping_mul(0xa076_1d64_78bd_642f);
        let mut frame = if r.moving_shutter() {
            let pose_at = |dt: f64| self.pose_at(index, dt);
            let shutter = Shutter {
                pose_at: &pose_at,
                exposure_secs: f64::from(r.exposure_secs),
                readout_secs: f64::from(r.rolling_shutter_secs),
                samples: r.shutter_samples,
            };
            render_moving(
                &self.scene,
                &self.intrinsics,
                &shutter,
                r,
                exposure,
                noise_seed,
            )
        } else {
            render(
                &self.scene,
                &self.intrinsics,
                &self.poses[index],
                r,
                exposure,
                noise_seed,
            )
        };
        if r.jpeg_quality > 0 {
            frame.rgb = jpeg_round_trip(&frame.rgb, r.jpeg_quality);
        }
        if r.kinect_depth.enabled {
            frame.depth = kinect_depth(&frame.depth, &frame.daylit, &r.kinect_depth, noise_seed);
        }
        let t = self.timestamp(index);
        if r.blackout_secs > 0.0
            && t >= r.blackout_start_secs
            && t < r.blackout_start_secs + r.blackout_secs
        {
            frame.rgb.pixels_mut().for_each(|p| p.0 = [0, 0, 0]);
        }
        frame
    }

    /// Random camera poses inside the room, for network training data: clear of furniture by
    /// 0.3 m, at 0.6 m to 0.5 m below the ceiling, looking in a random direction within
    /// `spread` (by default between 46° down and 11° up with a little roll), and never at a
    /// surface closer than 0.6 m along the optical axis. Deterministic in `seed`; fewer than
    /// `count` only if the room is too cramped.
    #[must_use]
    pub fn random_views(&self, count: usize, seed: u64, spread: &ViewSpread) -> Vec<Pose> {
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let s = self.scene.size.map(f64::from);
        let mut views = Vec::with_capacity(count);
        let mut tries = 0;
        while views.len() < count && tries < count * 100 {
            tries += 1;
            let eye = Vector3::new(
                rng.random_range(0.4..s.x - 0.4),
                rng.random_range(0.4..s.y - 0.4),
                rng.random_range(0.6..(s.z - 0.5).max(0.7)),
            );
            let (a, e): (f64, f64) = (
                rng.random_range(0.0..std::f64::consts::TAU),
                rng.random_range(-spread.max_down..spread.max_up),
            );
            let dir = trajectory::direction(a, e);
            let roll = rng.random_range(-spread.max_roll..=spread.max_roll);
            let view = trajectory::look_at(eye, eye + dir, roll);
            #[expect(clippy::cast_possible_truncation)]
            let (eye32, axis32) = (
                eye.map(|v| v as f32),
                (view.rotation * Vector3::z()).map(|v| v as f32),
            );
            let clear = !self.scene.inside_object(&eye32, 0.3)
                && self
                    .scene
                    .intersect(&crate::geometry::Ray::new(eye32, axis32))
                    .is_some_and(|h| h.t >= 0.6);
            if clear {
                views.push(view);
            }
        }
        views
    }

    /// Replaces the camera path by `count` random views (see [`Self::random_views`]); frames
    /// are then independent training views, stamped at the preset's rate.
    #[must_use]
    pub fn with_random_views(mut self, count: usize, seed: u64, spread: &ViewSpread) -> Self {
        self.poses = self.random_views(count, seed, spread);
        self.config.frames = self.poses.len();
        self
    }
}

/// The named suite shipped in `configs/synth/`, embedded so the binary works anywhere.
pub const PRESETS: [(&str, &str); 14] = [
    (
        "office0",
        include_str!("../../../configs/synth/office0.toml"),
    ),
    (
        "office1",
        include_str!("../../../configs/synth/office1.toml"),
    ),
    (
        "office2",
        include_str!("../../../configs/synth/office2.toml"),
    ),
    (
        "living0",
        include_str!("../../../configs/synth/living0.toml"),
    ),
    (
        "living1",
        include_str!("../../../configs/synth/living1.toml"),
    ),
    (
        "living2",
        include_str!("../../../configs/synth/living2.toml"),
    ),
    (
        "tum-xyz",
        include_str!("../../../configs/synth/tum-xyz.toml"),
    ),
    (
        "tum-desk",
        include_str!("../../../configs/synth/tum-desk.toml"),
    ),
    (
        "rotation",
        include_str!("../../../configs/synth/rotation.toml"),
    ),
    ("loop", include_str!("../../../configs/synth/loop.toml")),
    (
        "long-loop",
        include_str!("../../../configs/synth/long-loop.toml"),
    ),
    ("rpy", include_str!("../../../configs/synth/rpy.toml")),
    (
        "relocalise",
        include_str!("../../../configs/synth/relocalise.toml"),
    ),
    (
        "revisit",
        include_str!("../../../configs/synth/revisit.toml"),
    ),
];

/// Real TUM ground-truth trajectories (CC BY 4.0) that `replay` presets may name.
pub const TRAJECTORIES: [(&str, &str); 2] = [
    (
        "freiburg1_xyz-groundtruth.txt",
        include_str!("../../../configs/trajectories/freiburg1_xyz-groundtruth.txt"),
    ),
    (
        "fr2_desk_groundtruth.txt",
        include_str!("../../../configs/trajectories/fr2_desk_groundtruth.txt"),
    ),
];

/// A preset of the suite by name.
pub fn preset(name: &str) -> Result<SynthConfig, SynthError> {
    let text = PRESETS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
        .ok_or_else(|| SynthError::Config {
            source_name: name.to_owned(),
            message: format!(
                "no such preset; known: {}",
                PRESETS.map(|(n, _)| n).join(", ")
            ),
        })?;
    SynthConfig::from_toml(text, &format!("configs/synth/{name}.toml"))
}

/// The text of an embedded trajectory by file name.
#[must_use]
pub fn embedded_trajectory(file: &str) -> Option<&'static str> {
    TRAJECTORIES
        .iter()
        .find(|(n, _)| *n == file)
        .map(|(_, t)| *t)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A clutter amount outside 0–4 (or not a number) is a config error naming the key and
    /// the file; the presets' own 0 passes.
    #[test]
    fn surface_detail_out_of_range_is_refused() {
        let mut config = preset("office0").expect("preset");
        assert!(config.validate("office0.toml").is_ok());
        for bad in [-0.1, 4.5, f32::NAN] {
            config.render.surface_detail = bad;
            let err = config.validate("office0.toml").expect_err("refused");
            let text = err.to_string();
            assert!(
                text.contains("surface_detail") && text.contains("office0.toml"),
                "{text}"
            );
        }
    }

    /// So is a daylight below 0, above 100 or not a number.
    #[test]
    fn daylight_out_of_range_is_refused() {
        let mut config = preset("office0").expect("preset");
        for bad in [-1.0, 101.0, f32::INFINITY, f32::NAN] {
            config.render.daylight = bad;
            let err = config.validate("office0.toml").expect_err("refused");
            let text = err.to_string();
            assert!(
                text.contains("daylight") && text.contains("office0.toml"),
                "{text}"
            );
        }
        config.render.daylight = 4.0;
        assert!(config.validate("office0.toml").is_ok());
    }
}

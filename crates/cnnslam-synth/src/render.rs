//! The ray tracer: Lambertian shading under ambient light and point lights with hard shadows,
//! 2×2 supersampling, and the sensor effects of a real camera (vignetting, exposure, noise).
//!
//! Per pixel, four rays at (±¼, ±¼) give the colour; depth and label are those of the pixel
//! centre. Where the four land on one flat face, the centre's inverse depth is their mean (exact:
//! on a plane, inverse depth is affine in pixel coordinates and the samples are symmetric about
//! the centre), and light visibility is traced once from the centre point and shared by the four
//! samples (shadow edges are then resolved per pixel, geometry edges and texture per sample).
//! Elsewhere the centre ray is traced and every sample traces its own shadow rays. This more
//! than halves the rays per frame.

use cnnslam_core::{DepthImage, Intrinsics, LabelImage, Pose, LABEL_NONE};
use image::RgbImage;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::geometry::{Ray, Vec3};
use crate::scene::{Scene, SurfaceHit};
use crate::sensor::{AutoExposure, KinectDepth};
use crate::texture::surface_detail;

/// How frames are rendered.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderConfig {
    /// Average 2×2 samples per pixel for colour (depth and labels are taken at the centre).
    pub supersample: bool,
    /// Trace shadow rays to every light.
    pub shadows: bool,
    /// Standard deviation of additive Gaussian sensor noise, in 8-bit intensity units.
    pub noise_sigma: f32,
    /// Relative brightness loss at the image corners (0 = none).
    pub vignetting: f32,
    /// Amplitude of the slow exposure drift, as a fraction of the nominal exposure.
    pub exposure_drift: f32,
    /// Period of the exposure drift, seconds.
    pub exposure_period_secs: f32,
    /// Shutter open time, seconds: the camera's motion meanwhile blurs the image (0 = none).
    pub exposure_secs: f32,
    /// Time to read the rows out, top row first, seconds (0 = a global shutter).
    pub rolling_shutter_secs: f32,
    /// Instants a moving exposure is rendered at and averaged.
    pub shutter_samples: usize,
    pub auto_exposure: AutoExposure,
    /// Standard deviation of the optics' Gaussian blur, pixels (0: none).
    pub lens_blur_px: f32,
    /// Colour images pass through JPEG at this quality (0: not).
    pub jpeg_quality: u8,
    /// Clutter and grime on every surface, as a real room has ([`crate::texture::surface_detail`]'s
    /// `amount`; 0: the materials alone).
    pub surface_detail: f32,
    /// Radiance of the view out of the windows, as an irradiance on the sky's albedo (the units
    /// of [`crate::scene::Light::intensity`] at 1 m; 0: windows are painted and lit by the
    /// room like any wall). Daylight makes real rooms' brightness range: a window in view is
    /// many times brighter than the walls, so auto exposure swings and the glass clips.
    pub daylight: f32,
    /// Depth as a Kinect-like sensor measures it instead of exact.
    pub kinect_depth: KinectDepth,
    /// The colour images of the frames from this time (seconds) for `blackout_secs` are black,
    /// as if the lens were covered (0 s: none); depth, labels and poses stay (relocalisation).
    pub blackout_start_secs: f64,
    pub blackout_secs: f64,
}

impl Default for RenderConfig {
    fn default() -> Self {
        Self {
            supersample: true,
            shadows: true,
            noise_sigma: 1.0,
            vignetting: 0.2,
            exposure_drift: 0.0,
            exposure_period_secs: 8.0,
            exposure_secs: 0.0,
            rolling_shutter_secs: 0.0,
            shutter_samples: 8,
            auto_exposure: AutoExposure::default(),
            lens_blur_px: 0.0,
            jpeg_quality: 0,
            surface_detail: 0.0,
            daylight: 0.0,
            kinect_depth: KinectDepth::default(),
            blackout_start_secs: 0.0,
            blackout_secs: 0.0,
        }
    }
}

impl RenderConfig {
    /// The effects of a real hand-held RGB-D camera like the Kinect of the TUM benchmark, on
    /// top of this config: 30 ms exposure, a rolling shutter read out over 25 ms, optics
    /// blurring by 0.7 px, auto exposure (by default lag 0.25 s, sixth-stop steps), JPEG at
    /// quality 85, Kinect-like depth, sensor noise of 2 levels, the clutter of a lived-in room
    /// and daylight through the windows ([`REALISTIC_SURFACE_DETAIL`], [`REALISTIC_DAYLIGHT`]
    /// unless this config has its own). The auto exposure and the depth sensor are this
    /// config's own, switched on. Measured against the fr1/rpy clip in docs/real-data.md.
    #[must_use]
    pub fn realistic(self) -> Self {
        Self {
            surface_detail: own_or(self.surface_detail, REALISTIC_SURFACE_DETAIL),
            daylight: own_or(self.daylight, REALISTIC_DAYLIGHT),
            noise_sigma: self.noise_sigma.max(2.0),
            exposure_secs: 0.03,
            rolling_shutter_secs: 0.025,
            lens_blur_px: 0.7,
            auto_exposure: AutoExposure {
                enabled: true,
                ..self.auto_exposure
            },
            jpeg_quality: 85,
            kinect_depth: KinectDepth {
                enabled: true,
                ..self.kinect_depth
            },
            ..self
        }
    }

    /// Whether the camera's motion during a frame is rendered.
    #[must_use]
    pub fn moving_shutter(&self) -> bool {
        self.exposure_secs > 0.0 || self.rolling_shutter_secs > 0.0
    }
}

/// A config's own amount of an effect, or `realistic` where it has none (0).
fn own_or(own: f32, realistic: f32) -> f32 {
    if own > 0.0 {
        own
    } else {
        realistic
    }
}

/// The clutter of `--realistic` renders ([`RenderConfig::surface_detail`]): the share of
/// textured pixels of the `rpy` render comes to fr1/rpy's with it (0.29 against 0.35, 0.07
/// without; docs/real-data.md).
pub const REALISTIC_SURFACE_DETAIL: f32 = 1.0;

/// The daylight of `--realistic` renders ([`RenderConfig::daylight`]).
pub const REALISTIC_DAYLIGHT: f32 = 4.0;

/// Whether `amount` is one [`RenderConfig::surface_detail`] takes: a number from 0 to 4
/// (beyond, most of a surface would clip to black). The one check of the config key and the
/// command-line flag, and its message: `Err("must be between 0 and 4, got …")`.
///
/// # Errors
/// When it is not.
pub fn check_surface_detail(amount: f32) -> Result<(), String> {
    within(amount, 0.0, 4.0)
}

/// Whether `daylight` is one [`RenderConfig::daylight`] takes: a number from 0 to 100 (a
/// hundred times the lamps' irradiance on a near wall is already an open door to the sun),
/// as [`check_surface_detail`] is for the clutter.
///
/// # Errors
/// When it is not.
pub fn check_daylight(daylight: f32) -> Result<(), String> {
    within(daylight, 0.0, 100.0)
}

fn within(value: f32, low: f32, high: f32) -> Result<(), String> {
    if value.is_finite() && (low..=high).contains(&value) {
        Ok(())
    } else {
        Err(format!("must be between {low} and {high}, got {value}"))
    }
}

/// One rendered view with its exact ground truth.
#[derive(Clone, Debug)]
pub struct RenderedFrame {
    pub rgb: RgbImage,
    /// Depth along the optical axis, metres.
    pub depth: DepthImage,
    pub labels: LabelImage,
    /// Row-major, one per pixel: whether the pixel sees daylight through a window pane
    /// ([`RenderConfig::daylight`] above 0). Glass lets a structured-light sensor's pattern
    /// through and sunlight drowns it, so a Kinect-like sensor measures nothing there
    /// ([`crate::kinect_depth`]).
    pub daylit: Vec<bool>,
}

/// How the camera moves while a frame is exposed: a real camera's shutter stays open for
/// `exposure_secs` (motion blur) and reads its rows out one after another over
/// `readout_secs` (rolling shutter, top row first).
#[derive(Clone, Copy)]
pub struct Shutter<'a> {
    /// `world_from_camera` at a time in seconds relative to the frame's timestamp.
    pub pose_at: &'a (dyn Fn(f64) -> Pose + Sync),
    pub exposure_secs: f64,
    pub readout_secs: f64,
    /// Instants the exposure is sampled at (rendered and averaged in linear light).
    pub samples: usize,
}

impl Shutter<'_> {
    /// When row `row` of `rows` is exposed, relative to the frame's timestamp (the middle row's
    /// mid-exposure), and the offsets of its samples within the exposure:
    ///
    /// ```text
    /// t_row = (row / (rows − 1) − ½) · readout,   t_s = t_row + ((s + ½) / S − ½) · exposure
    /// ```
    #[must_use]
    pub fn sample_times(&self, row: usize, rows: usize) -> Vec<f64> {
        #[expect(clippy::cast_precision_loss)]
        let t_row = if rows > 1 {
            (row as f64 / (rows - 1) as f64 - 0.5) * self.readout_secs
        } else {
            0.0
        };
        let n = self.samples.max(1);
        #[expect(clippy::cast_precision_loss)]
        (0..n)
            .map(|s| t_row + ((s as f64 + 0.5) / n as f64 - 0.5) * self.exposure_secs)
            .collect()
    }
}

/// Renders `scene` from `world_from_camera` with intrinsics `k`. `exposure` scales radiance
/// before the tone curve; `noise_seed` makes the sensor noise reproducible per frame.
#[must_use]
pub fn render(
    scene: &Scene,
    k: &Intrinsics,
    world_from_camera: &Pose,
    config: &RenderConfig,
    exposure: f32,
    noise_seed: u64,
) -> RenderedFrame {
    render_frame(
        scene,
        k,
        world_from_camera,
        None,
        config,
        exposure,
        noise_seed,
    )
}

/// [`render`] with the camera moving during the exposure ([`Shutter`]): the colour averages the
/// scene over each row's exposure; depth and labels are those of the frame's own pose (the
/// depth sensor's, as a registered RGB-D camera gives them).
#[must_use]
pub fn render_moving(
    scene: &Scene,
    k: &Intrinsics,
    shutter: &Shutter,
    config: &RenderConfig,
    exposure: f32,
    noise_seed: u64,
) -> RenderedFrame {
    let nominal = (shutter.pose_at)(0.0);
    render_frame(
        scene,
        k,
        &nominal,
        Some(shutter),
        config,
        exposure,
        noise_seed,
    )
}

/// A camera's rays in the world, in the `f32` the tracer works in.
struct Camera {
    r: nalgebra::Matrix3<f32>,
    origin: Vec3,
    fx: f32,
    fy: f32,
    cx: f32,
    cy: f32,
}

impl Camera {
    fn new(k: &Intrinsics, world_from_camera: &Pose) -> Self {
        let (r, origin) = cnnslam_core::se3::to_f32(world_from_camera);
        let (fx, fy, cx, cy) = k.f32_parts();
        Self {
            r,
            origin,
            fx,
            fy,
            cx,
            cy,
        }
    }

    fn ray(&self, u: f32, v: f32) -> Ray {
        Ray::new(
            self.origin,
            self.r * Vec3::new((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0),
        )
    }
}

#[allow(clippy::too_many_arguments)]
fn render_frame(
    scene: &Scene,
    k: &Intrinsics,
    world_from_camera: &Pose,
    shutter: Option<&Shutter>,
    config: &RenderConfig,
    exposure: f32,
    noise_seed: u64,
) -> RenderedFrame {
    let (w, h) = (k.width as usize, k.height as usize);
    let nominal = Camera::new(k, world_from_camera);
    let (cx, cy) = (nominal.cx, nominal.cy);
    let offsets: &[(f32, f32)] = if config.supersample {
        &[(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)]
    } else {
        &[(0.0, 0.0)]
    };
    let max_r2 = cx * cx + cy * cy;

    // Linear light at the sensor (exposure and vignetting applied), then the optics' blur,
    // then the tone curve and the sensor noise.
    let mut light = vec![[0f32; 3]; w * h];
    let mut depth = vec![0f32; w * h];
    let mut labels = vec![LABEL_NONE; w * h];
    let mut daylit = vec![false; w * h];
    light
        .par_chunks_mut(w)
        .zip(depth.par_chunks_mut(w))
        .zip(labels.par_chunks_mut(w))
        .zip(daylit.par_chunks_mut(w))
        .enumerate()
        .for_each(|(row, (((light_row, depth_row), label_row), daylit_row))| {
            let mut blockers = [None; MAX_LIGHTS];
            // The cameras this row is exposed from (the frame's own without a shutter).
            let moving: Vec<Camera> = shutter.map_or_else(Vec::new, |s| {
                s.sample_times(row, h)
                    .into_iter()
                    .map(|t| Camera::new(k, &(s.pose_at)(t)))
                    .collect()
            });
            #[expect(clippy::cast_precision_loss)]
            let v = row as f32;
            for col in 0..w {
                #[expect(clippy::cast_precision_loss)]
                let u = col as f32;
                let (radiance, centre) = if moving.is_empty() {
                    shade_pixel(scene, &nominal, u, v, offsets, config, &mut blockers)
                } else {
                    let mut sum = [0.0f32; 3];
                    for camera in &moving {
                        let (r, _) =
                            shade_pixel(scene, camera, u, v, offsets, config, &mut blockers);
                        for c in 0..3 {
                            sum[c] += r[c];
                        }
                    }
                    #[expect(clippy::cast_precision_loss)]
                    let n = moving.len() as f32;
                    (sum.map(|x| x / n), scene.intersect(&nominal.ray(u, v)))
                };
                if let Some(hit) = &centre {
                    depth_row[col] = hit.t;
                    label_row[col] = hit.class.id();
                    daylit_row[col] = sees_daylight(scene, hit, config.daylight);
                }
                let (du, dv) = (u - cx, v - cy);
                let gain = exposure * (1.0 - config.vignetting * (du * du + dv * dv) / max_r2);
                light_row[col] = radiance.map(|r| r * gain);
            }
        });
    if config.lens_blur_px > 0.0 {
        light = gaussian_blur(&light, w, h, config.lens_blur_px);
    }
    let mut rgb = vec![0u8; w * h * 3];
    rgb.par_chunks_mut(w * 3)
        .zip(light.par_chunks(w))
        .enumerate()
        .for_each(|(row, (rgb_row, light_row))| {
            let mut rng = Pcg64Mcg::seed_from_u64(
                noise_seed ^ (row as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15),
            );
            let noise = Normal::new(0.0f32, config.noise_sigma.max(0.0)).ok();
            for (col, linear) in light_row.iter().enumerate() {
                for c in 0..3 {
                    let mut value = 255.0 * srgb_encode(linear[c]);
                    if let Some(n) = &noise {
                        if config.noise_sigma > 0.0 {
                            value += n.sample(&mut rng);
                        }
                    }
                    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                    {
                        rgb_row[col * 3 + c] = value.round().clamp(0.0, 255.0) as u8;
                    }
                }
            }
        });
    let (wu, hu) = (k.width, k.height);
    RenderedFrame {
        rgb: RgbImage::from_raw(wu, hu, rgb).unwrap_or_else(|| RgbImage::new(wu, hu)),
        depth: DepthImage::from_raw(wu, hu, depth).unwrap_or_else(|| DepthImage::new(wu, hu)),
        labels: LabelImage::from_raw(wu, hu, labels).unwrap_or_else(|| LabelImage::new(wu, hu)),
        daylit,
    }
}

/// The linear radiance of pixel `(u, v)` seen by `camera` (the mean of its supersamples) and
/// the surface at its centre.
fn shade_pixel(
    scene: &Scene,
    camera: &Camera,
    u: f32,
    v: f32,
    offsets: &[(f32, f32)],
    config: &RenderConfig,
    blockers: &mut [Option<usize>; MAX_LIGHTS],
) -> ([f32; 3], Option<SurfaceHit>) {
    #[expect(clippy::cast_precision_loss)]
    let inv_samples = 1.0 / offsets.len() as f32;
    let mut samples = [None; 4];
    if offsets.len() == 4 {
        let rays = [0, 1, 2, 3].map(|i| camera.ray(u + offsets[i].0, v + offsets[i].1));
        let hits = scene.intersect4(&rays);
        for ((s, hit), ray) in samples.iter_mut().zip(hits).zip(&rays) {
            *s = hit.map(|h| (h, ray.direction));
        }
    } else {
        let ray = camera.ray(u, v);
        samples[0] = scene.intersect(&ray).map(|h| (h, ray.direction));
    }
    let samples = &samples[..offsets.len()];
    let centre_ray = camera.ray(u, v);
    let first = samples[0].map(|(h, _)| h);
    let one_flat_face = first.is_some_and(|f| {
        f.planar
            && samples
                .iter()
                .all(|s| s.is_some_and(|(h, _)| h.surface_id == f.surface_id))
    });
    let centre = match first {
        Some(f) if one_flat_face && samples.len() > 1 => {
            #[expect(clippy::cast_precision_loss)]
            let inv_depth = samples
                .iter()
                .flatten()
                .map(|(h, _)| 1.0 / h.t)
                .sum::<f32>()
                / samples.len() as f32;
            let t = 1.0 / inv_depth;
            Some(SurfaceHit {
                t,
                point: centre_ray.at(t),
                ..f
            })
        }
        Some(f) if samples.len() == 1 => Some(f),
        _ => scene.intersect(&centre_ray),
    };
    let shared = one_flat_face
        .then(|| centre.map(|c| lit_by(scene, &c, &centre_ray.direction, config.shadows, blockers)))
        .flatten();
    let mut radiance = [0.0f32; 3];
    for (hit, direction) in samples.iter().flatten() {
        let lights =
            shared.unwrap_or_else(|| lit_by(scene, hit, direction, config.shadows, blockers));
        let sample = shade(
            scene,
            hit,
            direction,
            &lights,
            1.0 / camera.fx,
            config.surface_detail,
            config.daylight,
        );
        for c in 0..3 {
            radiance[c] += sample[c] * inv_samples;
        }
    }
    (radiance, centre)
}

/// A separable Gaussian blur of standard deviation `sigma` pixels (the kernel cut at 3σ,
/// renormalised at the borders): the optics' point-spread function.
#[must_use]
pub fn gaussian_blur(image: &[[f32; 3]], w: usize, h: usize, sigma: f32) -> Vec<[f32; 3]> {
    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let radius = (3.0 * sigma).ceil() as usize;
    #[expect(clippy::cast_precision_loss)]
    let kernel: Vec<f32> = (0..=2 * radius)
        .map(|i| {
            let x = i as f32 - radius as f32;
            (-0.5 * x * x / (sigma * sigma)).exp()
        })
        .collect();
    let pass = |src: &[[f32; 3]], horizontal: bool| -> Vec<[f32; 3]> {
        let mut out = vec![[0f32; 3]; w * h];
        out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            for (x, px) in row.iter_mut().enumerate() {
                let (mut sum, mut weight) = ([0f32; 3], 0f32);
                for (i, kv) in kernel.iter().enumerate() {
                    let (sx, sy) = if horizontal {
                        ((x + i).checked_sub(radius), Some(y))
                    } else {
                        (Some(x), (y + i).checked_sub(radius))
                    };
                    if let (Some(sx), Some(sy)) = (sx, sy) {
                        if sx < w && sy < h {
                            let s = src[sy * w + sx];
                            for c in 0..3 {
                                sum[c] += kv * s[c];
                            }
                            weight += kv;
                        }
                    }
                }
                *px = sum.map(|v| v / weight);
            }
        });
        out
    };
    pass(&pass(image, true), false)
}

/// At most this many lights contribute to a point.
const MAX_LIGHTS: usize = 8;

/// Which lights a surface point sees: `true` where the light is in front of the surface and,
/// with `shadows`, not blocked.
fn lit_by(
    scene: &Scene,
    hit: &SurfaceHit,
    direction: &Vec3,
    shadows: bool,
    blockers: &mut [Option<usize>; MAX_LIGHTS],
) -> [bool; MAX_LIGHTS] {
    let normal = facing(hit, direction);
    let surface = hit.point + normal * 1e-3;
    let mut lit = [false; MAX_LIGHTS];
    for ((l, light), blocker) in lit.iter_mut().zip(&scene.lights).zip(blockers) {
        *l = normal.dot(&(light.position - surface)) > 0.0
            && !(shadows && scene.occluded(surface, light.position, blocker));
    }
    lit
}

/// The normal on the side the ray came from.
fn facing(hit: &SurfaceHit, direction: &Vec3) -> Vec3 {
    if hit.normal.dot(direction) > 0.0 {
        -hit.normal
    } else {
        hit.normal
    }
}

/// Whether `hit` is on a window's glass with `daylight` on: the outside it shows is lit by the
/// daylight ([`shade`]), and a structured-light sensor sees nothing there
/// ([`RenderedFrame::daylit`]).
fn sees_daylight(scene: &Scene, hit: &SurfaceHit, daylight: f32) -> bool {
    daylight > 0.0 && scene.materials[usize::from(hit.material)].shows_daylight(hit.uv)
}

/// Lambertian radiance of a hit: `albedo · (ambient + Σ_lit I · max(0, n·l) / d²)`, the
/// albedo with `detail` of clutter on it ([`surface_detail`]); through a window's glass,
/// `albedo · daylight` when `daylight` is on.
///
/// Texture detail is filtered to the pixel's footprint on the surface,
/// `distance · pixel_angle / |cos incidence|` (the slant capped at 4×).
fn shade(
    scene: &Scene,
    hit: &SurfaceHit,
    direction: &Vec3,
    lit: &[bool; MAX_LIGHTS],
    pixel_angle: f32,
    detail: f32,
    daylight: f32,
) -> [f32; 3] {
    let normal = facing(hit, direction);
    let length = direction.norm();
    let cos = (normal.dot(direction).abs() / length).max(0.25);
    let footprint = hit.t * length * pixel_angle / cos;
    let albedo = scene.materials[usize::from(hit.material)].albedo(hit.uv, footprint);
    if sees_daylight(scene, hit, daylight) {
        return albedo.map(|a| a * daylight);
    }
    let clutter = surface_detail(hit.uv, hit.surface_id, footprint, detail);
    let albedo = albedo.map(|a| a * clutter);
    let mut irradiance = scene.ambient;
    for (light, _) in scene.lights.iter().zip(lit).filter(|(_, l)| **l) {
        let to_light = light.position - hit.point;
        let d2 = to_light.norm_squared();
        let cos = (normal.dot(&to_light) / d2.sqrt()).max(0.0);
        for (e, i) in irradiance.iter_mut().zip(light.intensity) {
            *e += i * cos / d2;
        }
    }
    [
        albedo[0] * irradiance[0],
        albedo[1] * irradiance[1],
        albedo[2] * irradiance[2],
    ]
}

/// The sRGB transfer curve (linear light to display value, both in [0, 1]).
#[inline]
#[must_use]
pub fn srgb_encode(linear: f32) -> f32 {
    let x = linear.clamp(0.0, 1.0);
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `realistic()` adds the clutter and the daylight where the config has none, and keeps a
    /// config's own (a preset file's, or 0 set afterwards by `--surface-detail 0`); it turns
    /// the config's own auto exposure and depth sensor on.
    #[test]
    fn realistic_keeps_a_configs_own_settings() {
        let plain = RenderConfig::default();
        assert_eq!(plain.surface_detail, 0.0);
        assert_eq!(plain.realistic().surface_detail, REALISTIC_SURFACE_DETAIL);
        let own = RenderConfig {
            surface_detail: 0.4,
            ..RenderConfig::default()
        };
        assert_eq!(own.realistic().surface_detail, 0.4);
        assert_eq!(plain.daylight, 0.0);
        assert_eq!(plain.realistic().daylight, REALISTIC_DAYLIGHT);
        let dark = RenderConfig {
            daylight: 1.5,
            ..RenderConfig::default()
        };
        assert_eq!(dark.realistic().daylight, 1.5);
        // A preset's own auto exposure (its lag, its steps) is switched on, not replaced.
        let fine = RenderConfig {
            auto_exposure: AutoExposure {
                step_stops: 0.0,
                time_constant_secs: 0.1,
                ..AutoExposure::default()
            },
            ..RenderConfig::default()
        };
        let on = fine.realistic().auto_exposure;
        assert!(on.enabled && on.step_stops == 0.0 && on.time_constant_secs == 0.1);
        assert_eq!(plain.realistic().auto_exposure.step_stops, 1.0 / 6.0);
        let shifted = RenderConfig {
            kinect_depth: KinectDepth {
                shift_px: [2, 0],
                ..KinectDepth::default()
            },
            ..RenderConfig::default()
        };
        let depth = shifted.realistic().kinect_depth;
        assert!(depth.enabled && depth.shift_px == [2, 0]);
    }

    /// Daylight lights a window's glass alone: on the pane the radiance is the sky's albedo
    /// times the daylight instead of times the room's light, on the frame and on the wall
    /// beside it nothing changes. By hand: no lamps, ambient 0.2, so the frame (albedo 0.8)
    /// gives 0.16 either way and the pane 4 / 0.2 = 20 times more with daylight 4.
    #[test]
    fn daylight_lights_the_glass_alone() {
        use crate::scene::{Decal, ShellSurface};
        use crate::texture::Material;
        use nalgebra::Vector2;
        let scene = Scene::new(
            Vec3::new(4.0, 4.0, 3.0),
            vec![
                Material::Paint {
                    color: [0.5, 0.5, 0.5],
                },
                Material::Window { size: [1.2, 1.2] },
            ],
            [0; 6],
            vec![Decal {
                wall: ShellSurface::WallSouth,
                min: Vector2::new(1.0, 1.0),
                max: Vector2::new(2.2, 2.2),
                material: 1,
            }],
            Vec::new(),
            Vec::new(),
            [0.2, 0.2, 0.2],
        );
        let camera = Vec3::new(2.0, 2.0, 1.6);
        let radiance = |x: f32, daylight: f32| {
            let ray = Ray::new(camera, Vec3::new(x, 0.0, 1.6) - camera);
            let hit = scene.intersect(&ray).expect("the wall");
            let lit = [false; MAX_LIGHTS];
            shade(&scene, &hit, &ray.direction, &lit, 1e-3, 0.0, daylight)
        };
        // Glass at 0.3 m into the window (a quarter of its width), frame at 0.02 m.
        let (pane, pane_lit) = (radiance(1.3, 0.0), radiance(1.3, 4.0));
        for c in 0..3 {
            assert!(
                (pane_lit[c] / pane[c] - 20.0).abs() < 1e-3,
                "{pane:?} {pane_lit:?}"
            );
        }
        let frame = radiance(1.02, 4.0);
        assert!((frame[0] - 0.16).abs() < 1e-6 && (frame[2] - 0.156).abs() < 1e-6);
        assert_eq!(frame, radiance(1.02, 0.0));
        assert_eq!(radiance(0.5, 4.0), radiance(0.5, 0.0));
    }

    /// An impulse spreads into the normalised Gaussian: along an axis the value one pixel off
    /// is `exp(−1 / (2σ²))` of the centre's, the total is kept, and a flat image stays flat
    /// up to its borders.
    #[test]
    fn lens_blur_is_a_normalised_gaussian() {
        let (w, h, sigma) = (21, 21, 0.7f32);
        let mut impulse = vec![[0f32; 3]; w * h];
        impulse[10 * w + 10] = [1.0, 2.0, 0.5];
        let out = gaussian_blur(&impulse, w, h, sigma);
        let ratio = out[10 * w + 11][0] / out[10 * w + 10][0];
        assert!(
            (ratio - (-0.5 / (sigma * sigma)).exp()).abs() < 1e-5,
            "{ratio}"
        );
        let total: f32 = out.iter().map(|p| p[1]).sum();
        assert!((total - 2.0).abs() < 1e-4, "{total}");
        let flat = gaussian_blur(&vec![[0.3f32; 3]; w * h], w, h, sigma);
        assert!(flat.iter().all(|p| (p[2] - 0.3).abs() < 1e-6));
    }
}

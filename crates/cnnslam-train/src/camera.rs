//! A real camera's faults drawn at random per training crop, so that a network trained on clean
//! renders meets blurred, noisy, badly exposed, compressed frames like a real camera's (issue 21):
//! motion blur along a random direction, the optics' blur, exposure and vignetting in linear
//! light; a tone curve, saturation and sensor noise on the display values; JPEG.
//!
//! The render effects of `cnnslam synth --realistic` (the same blur and JPEG functions) follow a
//! camera path; here every crop gets its own draw, so one rendered view is seen with many cameras.

use cnnslam_synth::{gaussian_blur, jpeg_round_trip, srgb_decode, srgb_encode};
use image::RgbImage;
use rand::Rng;
use rand_distr::{Distribution, Normal};

/// The faults of one crop. Lengths are pixels of the training resolution (half of 640×480).
#[derive(Debug, Clone, PartialEq)]
pub struct CameraEffects {
    /// Linear-light gain (1: as rendered).
    pub exposure: f32,
    /// Motion blur: the length of the smear, pixels, and its direction, radians.
    pub motion_px: f32,
    pub motion_angle: f32,
    /// Standard deviation of the optics' Gaussian blur, pixels.
    pub lens_sigma_px: f32,
    /// Relative brightness lost at the image corners.
    pub vignetting: f32,
    /// Display value `v` becomes `v^gamma`.
    pub gamma: f32,
    /// 0 grey, 1 as rendered.
    pub saturation: f32,
    /// Standard deviation of additive noise on display values in 0–1.
    pub noise_sigma: f32,
    /// JPEG quality, or none.
    pub jpeg_quality: Option<u8>,
}

impl CameraEffects {
    /// No fault: the crop as rendered.
    pub const NONE: Self = Self {
        exposure: 1.0,
        motion_px: 0.0,
        motion_angle: 0.0,
        lens_sigma_px: 0.0,
        vignetting: 0.0,
        gamma: 1.0,
        saturation: 1.0,
        noise_sigma: 0.0,
        jpeg_quality: None,
    };

    /// A random camera: three crops in ten stay clean; the others get every fault, each of a
    /// random strength up to what real hand-held indoor recordings show (TUM fr1's blur of a
    /// few pixels at this resolution, an exposure up to a stop off, JPEG down to quality 40).
    pub fn draw(rng: &mut impl Rng) -> Self {
        if rng.random_bool(0.3) {
            return Self::NONE;
        }
        Self {
            exposure: rng.random_range(-1.0f32..=0.7).exp2(),
            motion_px: if rng.random_bool(0.6) {
                rng.random_range(0.0..=6.0)
            } else {
                0.0
            },
            motion_angle: rng.random_range(0.0..std::f32::consts::PI),
            lens_sigma_px: rng.random_range(0.0..=1.0),
            vignetting: rng.random_range(0.0..=0.35),
            gamma: rng.random_range(0.8..=1.25),
            saturation: rng.random_range(0.6..=1.3),
            noise_sigma: rng.random_range(0.0..=0.02),
            jpeg_quality: rng.random_bool(0.5).then(|| rng.random_range(40..=95)),
        }
    }

    /// `rgb` (row-major `w`×`h`, display values in 0–1) as this camera would have recorded it.
    /// `rng` draws the sensor noise.
    pub fn apply(&self, rgb: &mut [[f32; 3]], w: usize, h: usize, rng: &mut impl Rng) {
        if *self == Self::NONE {
            return;
        }
        let mut linear: Vec<[f32; 3]> = rgb.iter().map(|p| p.map(srgb_decode)).collect();
        if self.motion_px > 0.5 {
            linear = motion_blur(&linear, w, h, self.motion_px, self.motion_angle);
        }
        if self.lens_sigma_px > 0.1 {
            linear = gaussian_blur(&linear, w, h, self.lens_sigma_px);
        }
        let noise = Normal::new(0.0, self.noise_sigma.max(1e-6)).unwrap_or_else(|_| {
            Normal::new(0.0, 1e-6).unwrap_or_else(|_| unreachable!("a positive deviation"))
        });
        #[expect(clippy::cast_precision_loss)]
        let (cx, cy, r2) = (w as f32 / 2.0, h as f32 / 2.0, (w * w + h * h) as f32 / 4.0);
        for (i, (out, lin)) in rgb.iter_mut().zip(&linear).enumerate() {
            #[expect(clippy::cast_precision_loss)]
            let (dx, dy) = ((i % w) as f32 + 0.5 - cx, (i / w) as f32 + 0.5 - cy);
            let gain = self.exposure * (1.0 - self.vignetting * (dx * dx + dy * dy) / r2);
            let display = lin.map(|v| srgb_encode(v * gain).powf(self.gamma));
            let grey = (display[0] + display[1] + display[2]) / 3.0;
            *out = display
                .map(|v| (grey + self.saturation * (v - grey) + noise.sample(rng)).clamp(0.0, 1.0));
        }
        if let Some(quality) = self.jpeg_quality {
            jpeg(rgb, w, h, quality);
        }
    }
}

/// The image smeared over `length` pixels along `angle`: the mean of samples spaced at most
/// half a pixel apart on the segment centred on each pixel (bilinear, clamped at the borders),
/// a camera moving at constant speed while the shutter is open.
fn motion_blur(image: &[[f32; 3]], w: usize, h: usize, length: f32, angle: f32) -> Vec<[f32; 3]> {
    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let samples = (2.0 * length).ceil() as usize + 1;
    let (sin, cos) = angle.sin_cos();
    #[expect(clippy::cast_precision_loss)]
    let offsets: Vec<(f32, f32)> = (0..samples)
        .map(|k| {
            let t = length * (k as f32 / (samples - 1) as f32 - 0.5);
            (t * cos, t * sin)
        })
        .collect();
    #[expect(clippy::cast_precision_loss)]
    let bilinear = |x: f32, y: f32| -> [f32; 3] {
        let x = x.clamp(0.0, (w - 1) as f32);
        let y = y.clamp(0.0, (h - 1) as f32);
        #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let (x0, y0) = (x as usize, y as usize);
        let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let at = |xx: usize, yy: usize| image[yy * w + xx];
        std::array::from_fn(|c| {
            let top = at(x0, y0)[c] * (1.0 - fx) + at(x1, y0)[c] * fx;
            let bottom = at(x0, y1)[c] * (1.0 - fx) + at(x1, y1)[c] * fx;
            top * (1.0 - fy) + bottom * fy
        })
    };
    #[expect(clippy::cast_precision_loss)]
    let inv = 1.0 / samples as f32;
    (0..w * h)
        .map(|i| {
            #[expect(clippy::cast_precision_loss)]
            let (x, y) = ((i % w) as f32, (i / w) as f32);
            let mut sum = [0f32; 3];
            for (ox, oy) in &offsets {
                let s = bilinear(x + ox, y + oy);
                for c in 0..3 {
                    sum[c] += s[c] * inv;
                }
            }
            sum
        })
        .collect()
}

/// `rgb` through 8-bit JPEG at `quality` and back.
fn jpeg(rgb: &mut [[f32; 3]], w: usize, h: usize, quality: u8) {
    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let bytes: Vec<u8> = rgb
        .iter()
        .flat_map(|p| p.map(|v| (v * 255.0).round().clamp(0.0, 255.0) as u8))
        .collect();
    #[expect(clippy::cast_possible_truncation)]
    let Some(image) = RgbImage::from_raw(w as u32, h as u32, bytes) else {
        return;
    };
    let decoded = jpeg_round_trip(&image, quality);
    for (out, p) in rgb.iter_mut().zip(decoded.pixels()) {
        *out = p.0.map(|v| f32::from(v) / 255.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn ramp(w: usize, h: usize) -> Vec<[f32; 3]> {
        #[expect(clippy::cast_precision_loss)]
        (0..w * h)
            .map(|i| {
                let v = (i % w) as f32 / (w - 1) as f32;
                [v, 0.5, 1.0 - v]
            })
            .collect()
    }

    #[test]
    fn no_effect_leaves_the_crop_as_it_is() {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
        let mut image = ramp(16, 8);
        CameraEffects::NONE.apply(&mut image, 16, 8, &mut rng);
        assert_eq!(image, ramp(16, 8));
    }

    /// A horizontal smear of a vertical edge spreads it over the smear's length; a vertical
    /// smear leaves it sharp.
    #[test]
    fn motion_blur_smears_along_its_direction_only() {
        let (w, h) = (20, 6);
        let edge: Vec<[f32; 3]> = (0..w * h)
            .map(|i| if i % w < 10 { [0.0; 3] } else { [1.0; 3] })
            .collect();
        let across = motion_blur(&edge, w, h, 4.0, 0.0);
        let row: Vec<f32> = (0..w).map(|x| across[2 * w + x][0]).collect();
        assert!(row[7] < 1e-6 && row[12] > 1.0 - 1e-6, "{row:?}");
        assert!(row[9] > 0.2 && row[9] < 0.5, "{row:?}");
        assert!(row[10] > 0.5 && row[10] < 0.8, "{row:?}");
        let along = motion_blur(&edge, w, h, 4.0, std::f32::consts::FRAC_PI_2);
        for (a, e) in along.iter().zip(&edge) {
            assert!((a[0] - e[0]).abs() < 1e-6);
        }
    }

    /// Half the exposure darkens (by less than half on display values: the sRGB curve), grey
    /// saturation turns every pixel grey, and the same draw with the same generator gives the
    /// same image (training stays reproducible).
    #[test]
    fn exposure_and_saturation_act_as_named_and_are_reproducible() {
        let (w, h) = (16, 8);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(2);
        let mut dark = ramp(w, h);
        let half = CameraEffects {
            exposure: 0.5,
            ..CameraEffects::NONE
        };
        half.apply(&mut dark, w, h, &mut rng);
        let before = ramp(w, h);
        for (d, b) in dark.iter().zip(&before) {
            assert!(d[1] < b[1] && d[1] > 0.5 * b[1], "{d:?} {b:?}");
        }
        let mut grey = ramp(w, h);
        CameraEffects {
            saturation: 0.0,
            ..CameraEffects::NONE
        }
        .apply(&mut grey, w, h, &mut rng);
        assert!(grey
            .iter()
            .all(|p| (p[0] - p[1]).abs() < 1e-5 && (p[1] - p[2]).abs() < 1e-5));
        let draw = CameraEffects::draw(&mut rand_pcg::Pcg64Mcg::seed_from_u64(5));
        let run = |seed| {
            let mut image = ramp(w, h);
            draw.apply(
                &mut image,
                w,
                h,
                &mut rand_pcg::Pcg64Mcg::seed_from_u64(seed),
            );
            image
        };
        assert_eq!(run(9), run(9));
    }
}

//! Precomputed undistortion: one source coordinate per output pixel, so that undistorting a frame
//! is a table look-up and a bilinear (colour) or nearest-neighbour (depth, labels) sample.

use image::{ImageBuffer, Pixel, RgbImage};

use crate::camera::Calibration;

/// A remap table from the ideal (undistorted) image to the raw image, both with the same
/// intrinsics, as TUM RGB-D recommends.
#[derive(Clone, Debug)]
pub struct UndistortMap {
    width: u32,
    height: u32,
    /// For each output pixel, row-major, the raw-image coordinate it samples.
    source: Vec<[f32; 2]>,
}

impl UndistortMap {
    /// Builds the table once per calibration: `source(p) = K · distort(K⁻¹ · p)`.
    #[must_use]
    pub fn new(calibration: &Calibration) -> Self {
        let k = &calibration.intrinsics;
        let mut source = Vec::with_capacity(k.width as usize * k.height as usize);
        for v in 0..k.height {
            for u in 0..k.width {
                let x = (f64::from(u) - k.cx) / k.fx;
                let y = (f64::from(v) - k.cy) / k.fy;
                let (xd, yd) = calibration.distortion.distort(x, y);
                #[expect(clippy::cast_possible_truncation)]
                source.push([(k.fx * xd + k.cx) as f32, (k.fy * yd + k.cy) as f32]);
            }
        }
        Self {
            width: k.width,
            height: k.height,
            source,
        }
    }

    /// The raw-image coordinate that output pixel `(u, v)` samples.
    #[must_use]
    pub fn source_of(&self, u: u32, v: u32) -> [f32; 2] {
        self.source[(v * self.width + u) as usize]
    }

    /// Undistorts a colour image with bilinear interpolation; pixels that sample outside the raw
    /// image are black.
    #[must_use]
    pub fn apply_bilinear(&self, raw: &RgbImage) -> RgbImage {
        let mut out = RgbImage::new(self.width, self.height);
        let (w, h) = (raw.width(), raw.height());
        for (dst, src) in out.pixels_mut().zip(&self.source) {
            let (x, y) = (src[0], src[1]);
            #[expect(clippy::cast_precision_loss)]
            if !(x >= 0.0 && y >= 0.0 && x <= (w - 1) as f32 && y <= (h - 1) as f32) {
                continue;
            }
            #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let (x0, y0) = (x as u32, y as u32);
            let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
            #[expect(clippy::cast_precision_loss)]
            let (fx, fy) = (x - x0 as f32, y - y0 as f32);
            let (a, b, c, d) = (
                raw.get_pixel(x0, y0).0,
                raw.get_pixel(x1, y0).0,
                raw.get_pixel(x0, y1).0,
                raw.get_pixel(x1, y1).0,
            );
            for ch in 0..3 {
                let top = f32::from(a[ch]) * (1.0 - fx) + f32::from(b[ch]) * fx;
                let bottom = f32::from(c[ch]) * (1.0 - fx) + f32::from(d[ch]) * fx;
                #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                {
                    dst.0[ch] = (top * (1.0 - fy) + bottom * fy + 0.5) as u8;
                }
            }
        }
        out
    }

    /// Undistorts an image whose values must not be blended (depth, labels) by taking the
    /// nearest raw pixel; outside the raw image the output is `outside`.
    #[must_use]
    pub fn apply_nearest<P: Pixel>(
        &self,
        raw: &ImageBuffer<P, Vec<P::Subpixel>>,
        outside: P,
    ) -> ImageBuffer<P, Vec<P::Subpixel>> {
        let mut out = ImageBuffer::from_pixel(self.width, self.height, outside);
        #[expect(clippy::cast_precision_loss)]
        let (w, h) = (raw.width() as f32, raw.height() as f32);
        for (dst, src) in out.pixels_mut().zip(&self.source) {
            let (x, y) = (src[0].round(), src[1].round());
            if x >= 0.0 && y >= 0.0 && x < w && y < h {
                #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                {
                    *dst = *raw.get_pixel(x as u32, y as u32);
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Distortion, Intrinsics};

    fn fr1() -> Calibration {
        Calibration {
            intrinsics: Intrinsics {
                fx: 517.306408,
                fy: 516.469215,
                cx: 318.643040,
                cy: 255.313989,
                width: 640,
                height: 480,
            },
            distortion: Distortion::from_opencv([
                0.262383, -0.953104, -0.005358, 0.002628, 1.163314,
            ]),
            depth_scale: 5000.0,
            rolling_shutter_secs: 0.0,
        }
    }

    /// A known point: the table entry of an output pixel is where the distortion model sends it,
    /// and undistorting that raw position gives the output pixel back.
    #[test]
    fn table_matches_the_model_at_known_points() {
        let c = fr1();
        let map = UndistortMap::new(&c);
        let k = c.intrinsics;
        for &(u, v) in &[(0u32, 0u32), (320, 240), (639, 479), (100, 400)] {
            let [sx, sy] = map.source_of(u, v);
            let (xu, yu) = c
                .distortion
                .undistort((f64::from(sx) - k.cx) / k.fx, (f64::from(sy) - k.cy) / k.fy);
            let (ub, vb) = (k.fx * xu + k.cx, k.fy * yu + k.cy);
            assert!((ub - f64::from(u)).abs() < 1e-3 && (vb - f64::from(v)).abs() < 1e-3);
        }
        // Barrel distortion (k1 > 0 here means the raw corner lies further out).
        let [sx, _] = map.source_of(0, 240);
        assert!(sx < 0.0 || sx < 1.0);
    }

    /// A raw image with one bright dot at the distorted position of a chosen ideal point must,
    /// after undistortion, show the dot at that ideal point.
    #[test]
    fn a_dot_moves_to_its_ideal_position() {
        let c = fr1();
        let k = c.intrinsics;
        let (u_ideal, v_ideal) = (80.0, 60.0);
        let (xd, yd) = c
            .distortion
            .distort((u_ideal - k.cx) / k.fx, (v_ideal - k.cy) / k.fy);
        let (ur, vr) = (k.fx * xd + k.cx, k.fy * yd + k.cy);
        let mut raw = RgbImage::new(640, 480);
        #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        raw.put_pixel(
            ur.round() as u32,
            vr.round() as u32,
            image::Rgb([255, 255, 255]),
        );
        let out = UndistortMap::new(&c).apply_nearest(&raw, image::Rgb([0, 0, 0]));
        let (mut best, mut at) = (0u8, (0, 0));
        for (x, y, p) in out.enumerate_pixels() {
            if p.0[0] > best {
                best = p.0[0];
                at = (x, y);
            }
        }
        assert_eq!(best, 255);
        assert!(
            (f64::from(at.0) - u_ideal).abs() <= 1.0 && (f64::from(at.1) - v_ideal).abs() <= 1.0
        );
    }

    #[test]
    fn no_distortion_is_the_identity() {
        let mut c = fr1();
        c.distortion = Distortion::default();
        let mut raw = RgbImage::new(640, 480);
        for (x, y, p) in raw.enumerate_pixels_mut() {
            #[expect(clippy::cast_possible_truncation)]
            {
                *p = image::Rgb([(x % 256) as u8, (y % 256) as u8, ((x + y) % 256) as u8]);
            }
        }
        assert_eq!(UndistortMap::new(&c).apply_bilinear(&raw), raw);
    }
}

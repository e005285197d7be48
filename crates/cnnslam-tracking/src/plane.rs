//! A single-channel float image with bilinear sampling.

use image::RgbImage;

/// Row-major `f32` pixels; intensities on the 0–255 scale.
#[derive(Clone, Debug, PartialEq)]
pub struct Plane {
    pub width: usize,
    pub height: usize,
    pub data: Vec<f32>,
}

impl Plane {
    #[must_use]
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            data: vec![0.0; width * height],
        }
    }

    /// Grey value of a colour image: ITU-R BT.601 luma, `0.299 R + 0.587 G + 0.114 B`.
    #[must_use]
    pub fn from_rgb(rgb: &RgbImage) -> Self {
        let data = rgb
            .pixels()
            .map(|p| {
                0.299 * f32::from(p.0[0]) + 0.587 * f32::from(p.0[1]) + 0.114 * f32::from(p.0[2])
            })
            .collect();
        Self {
            width: rgb.width() as usize,
            height: rgb.height() as usize,
            data,
        }
    }

    #[inline]
    #[must_use]
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// The 2×2 mean of each block (odd last rows/columns are dropped).
    #[must_use]
    pub fn downsample(&self) -> Self {
        let (w, h) = (self.width / 2, self.height / 2);
        let mut out = Self::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let i = 2 * y * self.width + 2 * x;
                out.data[y * w + x] = 0.25
                    * (self.data[i]
                        + self.data[i + 1]
                        + self.data[i + self.width]
                        + self.data[i + self.width + 1]);
            }
        }
        out
    }

    /// Central-difference gradients `(I(x+1) − I(x−1)) / 2`; zero on the border.
    #[must_use]
    pub fn gradients(&self) -> (Self, Self) {
        let (w, h) = (self.width, self.height);
        let (mut gx, mut gy) = (Self::new(w, h), Self::new(w, h));
        for y in 1..h.saturating_sub(1) {
            for x in 1..w.saturating_sub(1) {
                let i = y * w + x;
                gx.data[i] = 0.5 * (self.data[i + 1] - self.data[i - 1]);
                gy.data[i] = 0.5 * (self.data[i + w] - self.data[i - w]);
            }
        }
        (gx, gy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradients_and_downsampling_on_a_linear_ramp() {
        let mut p = Plane::new(8, 6);
        for y in 0..6 {
            for x in 0..8 {
                p.data[y * 8 + x] = 3.0 * x as f32 - 2.0 * y as f32 + 10.0;
            }
        }
        let (gx, gy) = p.gradients();
        assert_eq!((gx.at(3, 3), gy.at(3, 3)), (3.0, -2.0));
        assert_eq!(gx.at(0, 3), 0.0);
        let half = p.downsample();
        assert_eq!((half.width, half.height), (4, 3));
        // The mean of the block at (2..4, 2..4) is the ramp at (2.5, 2.5).
        assert!((half.at(1, 1) - (3.0 * 2.5 - 2.0 * 2.5 + 10.0)).abs() < 1e-5);
    }
}
